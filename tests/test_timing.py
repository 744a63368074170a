"""Tests of sakuga_render.timing: the model's section 3 (worked sheets, invariants 1-5), keys."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sakuga_render.errors import SettingsError
from sakuga_render.timing import (
    SegmentSpec,
    Spacing,
    TimeMap,
    body_time_map,
    drawings_in_segment,
    identity_time_map,
    normalize_keys,
    segment_holds,
    spacing_chart,
)

PROPS = settings(max_examples=150, deadline=None)


def segment_tau(b: int, spec: SegmentSpec) -> np.ndarray:
    """tau of the frames 0 .. b-1 of a single segment [0, b)."""
    return body_time_map([0, b], b + 1, spec).tau[:b]


# ---------------------------------------------------------------------------
# the model's worked exposure sheets (a = 0)


def test_sheet_b10_on3s_even():
    tm = body_time_map([0, 10], 11, SegmentSpec(koma=3, spacing=Spacing.EVEN))
    expected = [0, 0, 0, 0] + [10 / 3] * 3 + [20 / 3] * 3 + [10]
    np.testing.assert_allclose(tm.tau, expected, rtol=0, atol=1e-12)
    assert tm.holds.tolist() == [4, 3, 3, 1]  # key held 4
    assert tm.drawing.tolist() == [1, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4]
    assert tm.is_key.tolist() == [True] * 4 + [False] * 6 + [True]


def test_sheet_b12_on2s_tame2():
    expected = [0, 0, 0.375, 0.375, 0.75, 0.75, 1.5, 1.5, 3, 3, 6, 6]
    np.testing.assert_allclose(segment_tau(12, SegmentSpec(2, Spacing.TAME, tame=2)), expected, rtol=0, atol=1e-12)


def test_sheet_b12_on2s_tsume2():
    expected = [0, 0, 6, 6, 9, 9, 10.5, 10.5, 11.25, 11.25, 11.625, 11.625]
    np.testing.assert_allclose(segment_tau(12, SegmentSpec(2, Spacing.TSUME, tsume=2)), expected, rtol=0, atol=1e-12)


def test_sheet_b12_on2s_both2():
    expected = [0, 0, 1.5, 1.5, 3, 3, 6, 6, 9, 9, 10.5, 10.5]
    spec = SegmentSpec(2, Spacing.BOTH, tame=2, tsume=2)
    np.testing.assert_allclose(segment_tau(12, spec), expected, rtol=0, atol=1e-12)


def test_sheet_b2_on3s_single_drawing():
    tm = body_time_map([0, 2], 3, SegmentSpec(koma=3))
    assert tm.tau.tolist() == [0.0, 0.0, 2.0]
    assert drawings_in_segment(2, SegmentSpec(koma=3)) == 1
    assert segment_holds(2, SegmentSpec(koma=3)) == [2]


def test_sheets_are_exact_halves():
    # the halving chart is exact in binary: no tolerance needed
    expected = [0, 0, 6, 6, 9, 9, 10.5, 10.5, 11.25, 11.25, 11.625, 11.625]
    assert segment_tau(12, SegmentSpec(2, Spacing.TSUME)).tolist() == expected


def test_paper_experiment_keys_on_3s():
    keys = [0, 10, 25, 35, 50, 60, 75, 85, 100]
    tm = body_time_map(keys, 101, SegmentSpec(koma=3))
    assert tm.keys == tuple(keys)
    for k in keys:
        assert tm.tau[k] == k
    # every hold is 3 frames except the keys' (3 + L mod 3) and the last key's own frame
    assert set(tm.holds[:-1].tolist()) <= {3, 4, 5}
    assert tm.holds[-1] == 1
    assert tm.holds.sum() == 101


# ---------------------------------------------------------------------------
# the spacing chart


def test_spacing_chart_table():
    s = 3.0
    np.testing.assert_allclose(spacing_chart(5, SegmentSpec(spacing="even")), [0, 0.2, 0.4, 0.6, 0.8])
    np.testing.assert_allclose(spacing_chart(4, SegmentSpec(spacing="tame", tame=s)), [0, s**-3, s**-2, s**-1])
    tsume = spacing_chart(4, SegmentSpec(spacing="tsume", tsume=s))
    np.testing.assert_allclose(tsume, [0, 1 - s**-1, 1 - s**-2, 1 - s**-3])
    # odd D with both: symmetric around 0.5 (deviation: the paper duplicates the middle drawing)
    u = spacing_chart(5, SegmentSpec(spacing="both", tame=s, tsume=s))
    np.testing.assert_allclose(u, [0, 0.5 * s**-1.5, 0.5 * s**-0.5, 1 - 0.5 * s**-0.5, 1 - 0.5 * s**-1.5])
    np.testing.assert_allclose(u[1:] + u[1:][::-1], 1.0)
    assert spacing_chart(1, SegmentSpec(spacing="tame")).tolist() == [0.0]
    assert spacing_chart(1, SegmentSpec(spacing="nakanashi")).tolist() == [0.0]
    assert spacing_chart(3, SegmentSpec()).dtype == np.float64


def test_both_with_different_strengths():
    u = spacing_chart(6, SegmentSpec(spacing="both", tame=2, tsume=4))
    np.testing.assert_allclose(u, [0, 0.5 / 4, 0.5 / 2, 0.5, 1 - 0.5 / 4, 1 - 0.5 / 16])


def test_tame_is_tsume_backwards():
    d = 7
    tame = spacing_chart(d, SegmentSpec(spacing="tame", tame=2.5))
    tsume = spacing_chart(d, SegmentSpec(spacing="tsume", tsume=2.5))
    np.testing.assert_allclose(tame[1:], 1 - tsume[1:][::-1], atol=1e-15)


def test_segment_holds_phased_from_key():
    assert segment_holds(10, SegmentSpec(koma=3)) == [4, 3, 3]
    assert segment_holds(11, SegmentSpec(koma=3)) == [5, 3, 3]
    assert segment_holds(9, SegmentSpec(koma=3)) == [3, 3, 3]
    assert segment_holds(15, SegmentSpec(koma=4)) == [7, 4, 4]
    assert segment_holds(3, SegmentSpec(koma=4)) == [3]
    assert segment_holds(7, SegmentSpec(koma=1)) == [1] * 7


# ---------------------------------------------------------------------------
# nakanashi, overrides, identity, edge shots


def test_nakanashi_holds_key_until_next_key():
    tm = body_time_map([0, 10, 25], 26, SegmentSpec(koma=2, spacing=Spacing.NAKANASHI))
    assert tm.tau.tolist() == [0.0] * 10 + [10.0] * 15 + [25.0]
    assert tm.holds.tolist() == [10, 15, 1]
    assert tm.is_key.all()
    assert drawings_in_segment(10, SegmentSpec(spacing="nakanashi")) == 1
    assert segment_holds(10, SegmentSpec(spacing="nakanashi")) == [10]


def test_per_segment_override_applies_to_segment_starting_there():
    default = SegmentSpec(koma=2)
    tm = body_time_map([0, 12, 24], 25, default, {12: SegmentSpec(koma=2, spacing=Spacing.TSUME)})
    np.testing.assert_array_equal(tm.tau[:12], segment_tau(12, default))
    np.testing.assert_array_equal(tm.tau[12:24], 12 + segment_tau(12, SegmentSpec(2, Spacing.TSUME)))
    tm = body_time_map([0, 12, 24], 25, default, {0: SegmentSpec(spacing="nakanashi")})
    assert tm.tau[:12].tolist() == [0.0] * 12
    np.testing.assert_array_equal(tm.tau[12:24], 12 + segment_tau(12, default))


def test_override_frame_may_be_numpy_or_whole_float():
    tm1 = body_time_map([0, 12], 25, SegmentSpec(), {np.int64(12): SegmentSpec(koma=1)})
    tm2 = body_time_map([0, 12], 25, SegmentSpec(), {12.0: SegmentSpec(koma=1)})
    assert tm1 == tm2
    assert tm1.holds[-13:].tolist() == [1] * 13


@pytest.mark.parametrize(
    "frame, keys, n_frames, message",
    [
        (12, [0, 10, 25], 26, "segment override at frame 12 does not start a segment (keys: 0, 10, 25)"),
        (25, [0, 10, 25], 26, "segment override at frame 25 does not start a segment (keys: 0, 10, 25)"),
        (0, [], 1, "segment override at frame 0 does not start a segment (keys: 0)"),
        (10.5, [0, 10], 26, "segment override at frame 10.5 does not start a segment (keys: 0, 10, 25)"),
    ],
)
def test_override_not_at_segment_start(frame, keys, n_frames, message):
    with pytest.raises(SettingsError) as err:
        body_time_map(keys, n_frames, SegmentSpec(), {frame: SegmentSpec(koma=1)})
    assert str(err.value) == message


def test_single_frame_shot():
    tm = body_time_map([], 1, SegmentSpec())
    assert tm.keys == (0,)
    assert tm.tau.tolist() == [0.0]
    assert tm.drawing.tolist() == [1]
    assert tm.starts.tolist() == [True]
    assert tm.is_key.tolist() == [True]
    assert tm.n_frames == 1 and tm.n_drawings == 1
    assert identity_time_map(1) == tm


def test_identity_time_map():
    tm = identity_time_map(50)
    assert tm.tau.tolist() == list(range(50))
    assert tm.drawing.tolist() == list(range(1, 51))
    assert tm.starts.all()
    assert tm == body_time_map([], 50, SegmentSpec(koma=1))


def test_time_map_is_read_only_and_typed():
    tm = body_time_map([0, 10], 20, SegmentSpec())
    assert tm.tau.dtype == np.float64 and tm.drawing.dtype == np.int64
    assert tm.starts.dtype == np.bool_ and tm.is_key.dtype == np.bool_
    with pytest.raises(ValueError):
        tm.tau[0] = 3.0
    assert tm.drawing[0] == 1 and tm.starts[0]
    assert isinstance(tm, TimeMap)


def test_last_key_on_its_own_frame():
    tm = body_time_map([0, 10], 11, SegmentSpec(koma=4, spacing="tsume"))
    assert tm.tau[10] == 10 and tm.starts[10] and tm.is_key[10]
    assert tm.tau[9] < 10


def test_saturated_chart_keeps_its_drawings():
    # on 1s over 200 frames with strength 4, the inbetweens nearest a key are
    # closer to it than float64 resolves (4**-199 of the way): they show the
    # key's pose, but they are still drawings with their exact holds
    tame = body_time_map([0, 10, 210], 211, SegmentSpec(koma=1, spacing="tame", tame=4))
    assert tame.n_drawings == 211 and tame.holds.tolist() == [1] * 211
    assert tame.tau[11] == 10.0 and tame.tau[209] == 60.0
    tsume = body_time_map([0, 10, 210], 211, SegmentSpec(koma=1, spacing="tsume", tsume=4))
    assert tsume.n_drawings == 211
    assert tsume.tau[11] == 160.0 and tsume.tau[209] == 210.0
    for tm in (tame, tsume):
        assert np.all(np.diff(tm.tau) >= 0)


# ---------------------------------------------------------------------------
# invariants 1-5 as properties


strength = st.floats(min_value=1.0, max_value=4.0, exclude_min=True, allow_nan=False)


@st.composite
def key_sets(draw, max_frames=300):
    n = draw(st.integers(1, max_frames))
    interior = draw(st.sets(st.integers(1, n - 2), max_size=12)) if n > 2 else set()
    return n, sorted({0, n - 1} | interior)


@st.composite
def specs(draw):
    spacing = draw(st.sampled_from(list(Spacing)))
    return SegmentSpec(koma=draw(st.integers(1, 4)), spacing=spacing, tame=draw(strength), tsume=draw(strength))


def segments_of(tm: TimeMap):
    keys = tm.keys
    return list(zip(keys, keys[1:]))


def runs_of(tm: TimeMap, a: int, b: int) -> list[int]:
    starts = [f for f in range(a, b) if tm.starts[f]]
    return np.diff(starts + [b]).tolist()


def resolvable(a: int, b: int, spec: SegmentSpec, d: int) -> bool:
    """Whether all drawings of the segment are apart by far more than float64 resolution."""
    u = np.append(spacing_chart(d, spec), 1.0)
    return d == 1 or (b - a) * float(np.min(np.diff(u))) > 1e-6


@PROPS
@given(key_sets(), specs(), st.data())
def test_invariant_1_keys_show_themselves(shot, default, data):
    n, keys = shot
    overrides = {k: data.draw(specs()) for k in keys[:-1] if data.draw(st.booleans())}
    tm = body_time_map(keys, n, default, overrides)
    assert tm.keys == tuple(keys)
    for k in keys:
        assert tm.tau[k] == k
        assert tm.is_key[k] and tm.starts[k]


@PROPS
@given(key_sets(), specs(), st.data())
def test_invariant_2_holds(shot, default, data):
    n, keys = shot
    overrides = {k: data.draw(specs()) for k in keys[:-1] if data.draw(st.booleans())}
    tm = body_time_map(keys, n, default, overrides)
    assert np.all(np.diff(tm.tau) >= 0)
    assert tm.drawing[0] == 1 and np.all(np.diff(tm.drawing) == tm.starts[1:].astype(int))
    assert tm.holds.sum() == n
    for a, b in segments_of(tm):
        spec = overrides.get(a, default)
        n_k, length = spec.koma, b - a
        d = drawings_in_segment(length, spec)
        expected = [length] if d == 1 else [n_k + length % n_k] + [n_k] * (d - 1)
        assert runs_of(tm, a, b) == expected == segment_holds(length, spec)
        if d > 1:
            assert n_k <= expected[0] <= 2 * n_k - 1
        # piecewise constant: one tau per drawing, inside [a, b)
        for frame in range(a, b):
            if not tm.starts[frame]:
                assert tm.tau[frame] == tm.tau[frame - 1]
            assert a <= tm.tau[frame] <= b
        assert tm.is_key[a : b].tolist() == [True] * expected[0] + [False] * (length - expected[0])


@PROPS
@given(key_sets(), specs())
def test_invariant_3_distinct_drawings(shot, spec):
    n, keys = shot
    tm = body_time_map(keys, n, spec)
    for a, b in segments_of(tm):
        d = drawings_in_segment(b - a, spec)
        assert len(set(tm.drawing[a:b].tolist())) == d
        taus = tm.tau[a:b][tm.starts[a:b]]
        np.testing.assert_allclose(taus, a + (b - a) * spacing_chart(d, spec), rtol=0, atol=1e-9)
        if resolvable(a, b, spec, d):
            assert len(set(tm.tau[a:b].tolist())) == d
            assert np.all(np.diff(taus) > 0) and taus[-1] < b


def gaps(tm: TimeMap, a: int, b: int) -> np.ndarray:
    """Source-time gaps between successive drawings of [a, b), including the one to the end key."""
    taus = tm.tau[a:b][tm.starts[a:b]]
    return np.diff(np.append(taus, b))


@PROPS
@given(key_sets(), st.integers(1, 4), strength)
def test_invariant_4_even(shot, koma, s):
    n, keys = shot
    tm = body_time_map(keys, n, SegmentSpec(koma=koma, spacing="even", tame=s))
    for a, b in segments_of(tm):
        g = gaps(tm, a, b)
        np.testing.assert_allclose(g, (b - a) / len(g), rtol=0, atol=1e-9)


@PROPS
@given(key_sets(), st.integers(1, 4), strength)
def test_invariant_4_tame_grows(shot, koma, s):
    n, keys = shot
    tm = body_time_map(keys, n, SegmentSpec(koma=koma, spacing="tame", tame=s))
    for a, b in segments_of(tm):
        g = gaps(tm, a, b)
        d = len(g)
        if d < 2:
            continue
        # from the first inbetween on, each gap is s times the one before: strictly growing
        later = g[1:]
        assert np.all(np.diff(later) >= -1e-9)
        big = later[:-1] * (s - 1) > 1e-6
        assert np.all(np.diff(later)[big] > 0)
        np.testing.assert_allclose(later[1:][big], s * later[:-1][big], rtol=1e-6)
        # the first gap (key -> first inbetween) is what remains of the chart, s**(1-D) of L:
        # smaller than the next only when s > 2 (equal at s = 2, as in the model's sheet)
        np.testing.assert_allclose(g[0], (b - a) * s ** (1 - d), rtol=1e-6, atol=1e-9)
        if g[1] > 1e-6:
            if s > 2 + 1e-6:
                assert g[0] < g[1]
            elif s < 2 - 1e-6:
                assert g[0] > g[1]


@PROPS
@given(key_sets(), st.integers(1, 4), strength)
def test_invariant_4_tsume_shrinks(shot, koma, s):
    n, keys = shot
    tm = body_time_map(keys, n, SegmentSpec(koma=koma, spacing="tsume", tsume=s))
    for a, b in segments_of(tm):
        g = gaps(tm, a, b)
        d = len(g)
        if d < 2:
            continue
        # the gaps between the segment's drawings shrink by 1/s each
        inner = g[:-1]
        assert np.all(np.diff(inner) <= 1e-9)
        big = inner[1:] * (s - 1) > 1e-6
        assert np.all(np.diff(inner)[big] < 0)
        np.testing.assert_allclose(inner[:-1][big] / s, inner[1:][big], rtol=1e-6)
        # the last gap, into the end key, is the remainder s**(1-D) of L
        np.testing.assert_allclose(g[-1], (b - a) * s ** (1 - d), rtol=1e-6, atol=1e-9)


@PROPS
@given(key_sets(), st.integers(1, 4), strength)
def test_invariant_4_both_mirrors(shot, koma, s):
    n, keys = shot
    tm = body_time_map(keys, n, SegmentSpec(koma=koma, spacing="both", tame=s, tsume=s))
    for a, b in segments_of(tm):
        g = gaps(tm, a, b)
        np.testing.assert_allclose(g, g[::-1], rtol=0, atol=1e-9)
        d = len(g)
        if d >= 2 and d % 2 == 0:
            assert abs(tm.tau[a:b][tm.starts[a:b]][d // 2] - (a + b) / 2) < 1e-12


@PROPS
@given(key_sets(), st.data())
def test_invariant_5_on_ones_even_is_the_source(shot, data):
    n, keys = shot
    tm = body_time_map(keys, n, SegmentSpec(koma=1, spacing=Spacing.EVEN))
    assert tm.tau.tolist() == list(range(n))
    assert tm.starts.all()
    assert np.array_equal(tm.tau, identity_time_map(n).tau)
    assert np.array_equal(tm.drawing, identity_time_map(n).drawing)


@PROPS
@given(key_sets(), specs())
def test_time_map_is_deterministic_and_consistent(shot, spec):
    n, keys = shot
    tm = body_time_map(keys, n, spec)
    assert tm == body_time_map(np.array(keys), n, spec)
    assert tm.n_frames == n
    assert tm.n_drawings == tm.drawing[-1] == len(tm.holds)
    assert tm.start_frames.tolist() == np.flatnonzero(tm.starts).tolist()


# ---------------------------------------------------------------------------
# settings errors


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"koma": 0}, "koma must be an integer >= 1 (got 0)"),
        ({"koma": -2}, "koma must be an integer >= 1 (got -2)"),
        ({"koma": 2.5}, "koma must be an integer >= 1 (got 2.5)"),
        ({"koma": 2.0}, "koma must be an integer >= 1 (got 2.0)"),
        ({"koma": True}, "koma must be an integer >= 1 (got True)"),
        ({"koma": "3"}, "koma must be an integer >= 1 (got '3')"),
        (
            {"spacing": "tame", "tame": 1.0},
            "tame strength must be > 1 (got 1.0); use spacing 'even' for evenly spaced inbetweens",
        ),
        (
            {"spacing": "tame", "tame": 1},
            "tame strength must be > 1 (got 1.0); use spacing 'even' for evenly spaced inbetweens",
        ),
        (
            {"spacing": "tsume", "tsume": 0.5},
            "tsume strength must be > 1 (got 0.5); use spacing 'even' for evenly spaced inbetweens",
        ),
        (
            {"spacing": "both", "tame": 3, "tsume": -1},
            "tsume strength must be > 1 (got -1.0); use spacing 'even' for evenly spaced inbetweens",
        ),
        (
            {"spacing": "both", "tame": 1, "tsume": 3},
            "tame strength must be > 1 (got 1.0); use spacing 'even' for evenly spaced inbetweens",
        ),
        ({"spacing": "tame", "tame": float("inf")}, "tame strength must be a finite number > 1 (got inf)"),
        ({"spacing": "tsume", "tsume": float("nan")}, "tsume strength must be a finite number > 1 (got nan)"),
        ({"spacing": "tame", "tame": True}, "tame strength must be a finite number > 1 (got True)"),
        ({"spacing": "fast"}, "spacing must be one of even, tame, tsume, both, nakanashi (got 'fast')"),
        (
            {"spacing": "tme"},
            "spacing must be one of even, tame, tsume, both, nakanashi (got 'tme'); did you mean 'tame'?",
        ),
    ],
)
def test_segment_spec_errors(kwargs, message):
    with pytest.raises(SettingsError) as err:
        SegmentSpec(**kwargs)
    assert str(err.value) == message
    assert err.value.file is None


def test_segment_spec_checks_only_the_strengths_it_uses():
    assert SegmentSpec(spacing="even", tame=0.5, tsume=0.1).tame == 0.5
    assert SegmentSpec(spacing="tame", tsume=0.5).tame == 2.0
    assert SegmentSpec(spacing="tsume", tame=0.5).tsume == 2.0
    assert SegmentSpec(spacing="nakanashi", tame=-1).spacing is Spacing.NAKANASHI


def test_segment_spec_normalises_values():
    spec = SegmentSpec(koma=np.int64(2), spacing="both", tame=np.float64(3), tsume=2)
    assert type(spec.koma) is int and spec.koma == 2
    assert spec.spacing is Spacing.BOTH
    assert type(spec.tame) is float and type(spec.tsume) is float
    assert spec == SegmentSpec(koma=2, spacing=Spacing.BOTH, tame=3.0, tsume=2.0)


@pytest.mark.parametrize(
    "keys, n_frames, message",
    [
        ([0, 12.5, 100], 101, "key 12.5 is not a whole frame number"),
        ([0, float("nan")], 101, "key nan is not a whole frame number"),
        ([0, float("inf")], 101, "key inf is not a whole frame number"),
        ([0, np.float64(3.25)], 101, "key 3.25 is not a whole frame number"),
        ([0, True], 101, "key True is not a whole frame number"),
        ([0, "10"], 101, "key '10' is not a whole frame number"),
        ([0, 50, 120], 101, "key 120 is outside the shot (frames 0-100)"),
        ([-1, 50], 101, "key -1 is outside the shot (frames 0-100)"),
        ([0, 101], 101, "key 101 is outside the shot (frames 0-100)"),
        ([0, 10, 35, 25, 100], 101, "keys must be in increasing order (25 comes after 35)"),
        ([0, 10, 10, 100], 101, "key 10 is listed twice"),
        ([0, 10, 25, 10], 101, "key 10 is listed twice"),
        ([0], 0, "n_frames must be an integer >= 1 (got 0)"),
    ],
)
def test_key_errors(keys, n_frames, message):
    with pytest.raises(SettingsError) as err:
        normalize_keys(keys, n_frames)
    assert str(err.value) == message
    with pytest.raises(SettingsError) as err2:
        body_time_map(keys, n_frames, SegmentSpec())
    assert str(err2.value) == message


def test_normalize_keys_adds_ends_and_accepts_whole_numbers():
    assert normalize_keys([10, 25], 101) == (0, 10, 25, 100)
    assert normalize_keys([0, 10, 100], 101) == (0, 10, 100)
    assert normalize_keys([], 101) == (0, 100)
    assert normalize_keys([], 1) == (0,)
    assert normalize_keys([0], 1) == (0,)
    assert normalize_keys(np.array([10, 20]), 30) == (0, 10, 20, 29)
    assert normalize_keys([10.0, np.int32(20)], 30) == (0, 10, 20, 29)
    assert all(type(k) is int for k in normalize_keys([10.0, np.int32(20)], 30))


def test_other_argument_errors():
    with pytest.raises(SettingsError, match=r"^default must be a SegmentSpec \(got dict\)$"):
        body_time_map([0, 10], 11, {"koma": 3})
    with pytest.raises(SettingsError, match=r"^segment length must be an integer >= 1 \(got 0\)$"):
        drawings_in_segment(0, SegmentSpec())
    with pytest.raises(SettingsError, match=r"^n_drawings must be an integer >= 1 \(got 0\)$"):
        spacing_chart(0, SegmentSpec())
    with pytest.raises(SettingsError, match=r"^nakanashi has one drawing per segment \(got n_drawings 3\)$"):
        spacing_chart(3, SegmentSpec(spacing="nakanashi"))


def test_a_misplaced_override_is_a_typed_error_naming_its_frame():
    from sakuga_render.errors import SegmentOverrideError

    with pytest.raises(SegmentOverrideError) as err:
        body_time_map([0, 10, 25], 26, SegmentSpec(koma=3), {12: SegmentSpec(koma=2)})
    assert err.value.frame == 12 and err.value.field == "segments"
    with pytest.raises(SettingsError) as err:  # not a frame at all: no frame to add to the keys
        body_time_map([0, 10, 25], 26, SegmentSpec(koma=3), {10.5: SegmentSpec(koma=2)})
    assert not isinstance(err.value, SegmentOverrideError)


def test_keys_one_frame_out_of_order_are_refused():
    with pytest.raises(SettingsError, match=r"^keys must be in increasing order \(9 comes after 10\)$"):
        normalize_keys([0, 10, 9], 20)


def test_sampling_a_curve_calls_it_once_per_distinct_time():
    tm = body_time_map([0, 10, 25, 35], 36, SegmentSpec(koma=3, spacing=Spacing.BOTH))
    calls = []

    def curve(t):
        calls.append(np.array(t))
        return np.sin(t) * 1e3 - t

    values = tm.sample(curve)
    assert len(calls) == 1 and len(calls[0]) == len(np.unique(tm.tau)) == tm.n_drawings
    assert np.array_equal(values.view(np.int64), curve(tm.tau).view(np.int64))
    # times told apart by their bits: 0.0 and -0.0 are two times
    signed = TimeMap((0, 2), np.array([0.0, -0.0, 2.0]), np.array([1, 2, 3]),
                     np.ones(3, dtype=bool), np.array([True, False, True]))
    assert np.signbit(signed.sample(lambda t: t)).tolist() == [False, True, False]


def test_keys_next_to_the_shots_first_and_last_frame_are_kept_and_the_ends_added():
    assert normalize_keys([1, 99], 101) == (0, 1, 99, 100)
    assert normalize_keys([0, 100], 101) == (0, 100)
    assert normalize_keys([], 1) == (0,)
    assert normalize_keys([np.float64(3.0)], 5) == (0, 3, 4)
