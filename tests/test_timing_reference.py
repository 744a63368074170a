"""Reference tests of sakuga_render.timing: whole functions against docs/timing-model.md.

Each rule (drawings per segment, holds, the spacing charts, the time map of a shot) is written
here again from the model's formulas, plainly, and compared with the module on a deterministic
grid: every segment length 1..13, every koma 1..4, every spacing, keys on every frame, the first
and last frame, a one-frame shot. Error messages are compared whole.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sakuga_render.errors import SegmentOverrideError, SettingsError
from sakuga_render.timing import (
    SegmentSpec,
    SegmentTiming,
    Spacing,
    TimeMap,
    body_time_map,
    drawings_in_segment,
    identity_time_map,
    normalize_keys,
    segment_holds,
    spacing_chart,
)

SPACINGS = ("even", "tame", "tsume", "both", "nakanashi")


def ref_drawings(length: int, koma: int, spacing: str) -> int:
    return 1 if spacing == "nakanashi" else max(1, length // koma)


def ref_holds(length: int, koma: int, spacing: str) -> list[int]:
    d = ref_drawings(length, koma, spacing)
    if d == 1:
        return [length]
    return [koma + length % koma] + [koma] * (d - 1)


def ref_chart(d: int, spacing: str, sa: float, sb: float) -> list[float]:
    u = [0.0]
    for j in range(1, d):
        if spacing == "even":
            u.append(j / d)
        elif spacing == "tame":
            u.append(sa ** (j - d))
        elif spacing == "tsume":
            u.append(1 - sb ** (-j))
        else:  # both
            c = d / 2
            u.append(0.5 * sa ** (j - c) if j <= c else 1 - 0.5 * sb ** (c - j))
    return u


def ref_time_map(keys, n_frames, default, overrides):
    """tau, drawing, starts, is_key per frame, from the model's formulas."""
    keys = sorted({0, n_frames - 1, *keys})
    tau, starts, is_key = [], [], []
    for a, b in zip(keys, keys[1:]):
        spec = overrides.get(a, default)
        sp = spec.spacing.value
        holds = ref_holds(b - a, spec.koma, sp)
        u = ref_chart(len(holds), sp, spec.tame, spec.tsume)
        for j, h in enumerate(holds):
            tau += [a + (b - a) * u[j]] * h
            starts += [True] + [False] * (h - 1)
            is_key += [j == 0] * h
    tau.append(float(n_frames - 1))
    starts.append(True)
    is_key.append(True)
    drawing = list(itertools.accumulate(int(s) for s in starts))
    return tau, drawing, starts, is_key


def test_drawings_and_holds_against_the_model_on_a_grid():
    for length in range(1, 14):
        for koma in range(1, 5):
            for sp in SPACINGS:
                spec = SegmentSpec(koma=koma, spacing=sp)
                d = drawings_in_segment(length, spec)
                assert d == ref_drawings(length, koma, sp), (length, koma, sp)
                holds = segment_holds(length, spec)
                assert holds == ref_holds(length, koma, sp), (length, koma, sp)
                assert sum(holds) == length and all(type(h) is int for h in holds)


@pytest.mark.parametrize("strengths", [(2.0, 2.0), (3.0, 1.5), (1.25, 4.0)])
def test_spacing_chart_against_the_model(strengths):
    sa, sb = strengths
    for d in range(1, 14):
        for sp in ("even", "tame", "tsume", "both"):
            spec = SegmentSpec(koma=1, spacing=sp, tame=sa, tsume=sb)
            got = spacing_chart(d, spec)
            assert got.dtype == np.float64 and got.shape == (d,)
            assert got.tolist() == pytest.approx(ref_chart(d, sp, sa, sb), rel=1e-13, abs=0)
            assert got[0] == 0.0
    # exact values by hand: D = 4 and 5, halving
    def chart(d, sp):
        return spacing_chart(d, SegmentSpec(spacing=sp)).tolist()

    assert chart(4, "even") == [0.0, 0.25, 0.5, 0.75]
    assert chart(4, "tame") == [0.0, 0.125, 0.25, 0.5]
    assert chart(4, "tsume") == [0.0, 0.5, 0.75, 0.875]
    assert chart(4, "both") == [0.0, 0.25, 0.5, 0.75]  # c = 2: 0.5 * 2**-1, 0.5, 1 - 0.5 * 2**-1
    assert chart(5, "both") == pytest.approx([0.0, 0.5 * 2 ** -1.5, 0.5 * 2 ** -0.5,
                                              1 - 0.5 * 2 ** -0.5, 1 - 0.5 * 2 ** -1.5], rel=1e-15)
    assert chart(1, "both") == [0.0]
    assert chart(1, "nakanashi") == [0.0]
    assert chart(2, "both") == [0.0, 0.5]


def test_spacing_chart_errors():
    with pytest.raises(SettingsError) as err:
        spacing_chart(2, SegmentSpec(spacing="nakanashi"))
    assert str(err.value) == "nakanashi has one drawing per segment (got n_drawings 2)"
    with pytest.raises(SettingsError) as err:
        spacing_chart(0, SegmentSpec())
    assert str(err.value) == "n_drawings must be an integer >= 1 (got 0)"
    with pytest.raises(SettingsError) as err:
        spacing_chart(3, "even")
    assert str(err.value) == "spec must be a SegmentSpec (got str)"
    with pytest.raises(SettingsError) as err:
        drawings_in_segment(0, SegmentSpec())
    assert str(err.value) == "segment length must be an integer >= 1 (got 0)"
    with pytest.raises(SettingsError) as err:
        segment_holds(3, None)
    assert str(err.value) == "spec must be a SegmentSpec (got NoneType)"
    assert drawings_in_segment(1, SegmentSpec(koma=1)) == 1
    assert segment_holds(1, SegmentSpec(koma=1)) == [1]


def _specs():
    yield SegmentSpec(koma=1)
    yield SegmentSpec(koma=2, spacing="tame", tame=3.0)
    yield SegmentSpec(koma=3, spacing="tsume", tsume=1.5)
    yield SegmentSpec(koma=2, spacing="both", tame=2.5, tsume=1.25)
    yield SegmentSpec(koma=4, spacing="nakanashi")
    yield SegmentSpec(koma=3)


def check_time_map(keys, n_frames, default, overrides=None):
    tm = body_time_map(keys, n_frames, default, overrides)
    tau, drawing, starts, is_key = ref_time_map(keys, n_frames, default, overrides or {})
    assert tm.keys == tuple(sorted({0, n_frames - 1, *keys}))
    assert tm.tau.tolist() == pytest.approx(tau, rel=1e-13, abs=1e-12)
    assert tm.drawing.tolist() == drawing
    assert tm.starts.tolist() == starts
    assert tm.is_key.tolist() == is_key
    assert tm.n_frames == n_frames and tm.n_drawings == drawing[-1]
    assert tm.start_frames.tolist() == [i for i, s in enumerate(starts) if s]
    marks = [i for i, s in enumerate(starts) if s] + [n_frames]
    assert tm.holds.tolist() == [b - a for a, b in zip(marks, marks[1:])]
    # the keys show themselves exactly
    assert all(tm.tau[k] == float(k) for k in tm.keys)
    return tm


def test_body_time_map_against_the_model_on_a_grid():
    specs = list(_specs())
    for n_frames in (1, 2, 3, 4, 5, 7, 10, 14):
        inner = list(range(1, n_frames - 1))
        subsets = [[], inner, inner[1::4], [inner[len(inner) // 2]] if inner else []]
        for keys in subsets:
            for i, default in enumerate(specs):
                check_time_map(keys, n_frames, default)
                # an override on every other segment start
                starts = sorted({0, *keys} - {n_frames - 1})
                overrides = {a: specs[(i + 1 + m) % len(specs)] for m, a in enumerate(starts[::2])}
                check_time_map(keys, n_frames, default, overrides)


def test_body_time_map_exact_values():
    # on 1s, even: the source itself
    tm = body_time_map([4], 9, SegmentSpec(koma=1))
    assert tm.tau.tolist() == [float(i) for i in range(9)]
    assert tm.is_key.tolist() == [i in (0, 4, 8) for i in range(9)]
    # 7 frames on 3s, even: D = 2, holds [4, 3], tau 0, 3.5, then the key 7
    tm = body_time_map([], 8, SegmentSpec(koma=3))
    assert tm.tau.tolist() == [0.0] * 4 + [3.5] * 3 + [7.0]
    assert tm.is_key.tolist() == [True] * 4 + [False] * 3 + [True]
    assert tm.drawing.tolist() == [1, 1, 1, 1, 2, 2, 2, 3]
    # tsume 2 on 2s over 8 frames: D = 4, tau = 8 - 8 * 2**-j
    tm = body_time_map([0, 8], 9, SegmentSpec(koma=2, spacing="tsume"))
    assert tm.tau.tolist() == [0.0, 0.0, 4.0, 4.0, 6.0, 6.0, 7.0, 7.0, 8.0]
    # both on 2s over 8 frames: c = 2, u = 0, 0.25, 0.5, 0.75
    tm = body_time_map([0, 8], 9, SegmentSpec(koma=2, spacing="both"))
    assert tm.tau.tolist() == [0.0, 0.0, 2.0, 2.0, 4.0, 4.0, 6.0, 6.0, 8.0]
    # nakanashi: the key held until the next key; an override on the second segment only
    tm = body_time_map([5], 11, SegmentSpec(koma=2), {5: SegmentSpec(spacing="nakanashi")})
    assert tm.tau.tolist() == [0.0, 0.0, 0.0, 2.5, 2.5] + [5.0] * 5 + [10.0]
    assert tm.is_key.tolist() == [True] * 3 + [False] * 2 + [True] * 6
    assert tm.holds.tolist() == [3, 2, 5, 1]
    # a one-frame shot: its only frame is the key
    tm = body_time_map([], 1, SegmentSpec())
    assert (tm.keys, tm.tau.tolist(), tm.drawing.tolist(), tm.is_key.tolist()) == \
        ((0,), [0.0], [1], [True])


def test_body_time_map_override_errors():
    d = SegmentSpec()
    with pytest.raises(SegmentOverrideError) as err:
        body_time_map([10, 25], 31, d, {12: SegmentSpec()})
    assert str(err.value) == "segment override at frame 12 does not start a segment (keys: 0, 10, 25, 30)"
    assert err.value.frame == 12 and err.value.field == "segments"
    with pytest.raises(SegmentOverrideError) as err:  # the last key starts no segment
        body_time_map([10], 21, d, {20.0: SegmentSpec()})
    assert str(err.value) == "segment override at frame 20 does not start a segment (keys: 0, 10, 20)"
    assert err.value.frame == 20
    for frame, shown in ((10.5, "10.5"), ("10", "'10'"), (True, "True"), (math.nan, "nan")):
        with pytest.raises(SettingsError) as err:
            body_time_map([10], 21, d, {frame: SegmentSpec()})
        assert not isinstance(err.value, SegmentOverrideError)
        assert str(err.value) == (f"segment override at frame {shown} does not start a segment "
                                  "(keys: 0, 10, 20)")
        assert err.value.field == "segments"
    with pytest.raises(SettingsError) as err:
        body_time_map([10], 21, d, {np.int64(10): 3})
    assert str(err.value) == "segment override at frame 10 must be a SegmentSpec (got int)"
    with pytest.raises(SettingsError) as err:
        body_time_map([10], 21, "even")
    assert str(err.value) == "default must be a SegmentSpec (got str)"
    # an override at frame 0 and at a whole float frame apply
    tm = body_time_map([4], 9, SegmentSpec(koma=1), {0: SegmentSpec(koma=4), 4.0: SegmentSpec(koma=2)})
    assert tm.tau.tolist() == [0.0] * 4 + [4.0, 4.0, 6.0, 6.0, 8.0]


@pytest.mark.parametrize("keys, n_frames, message", [
    ([12.5], 20, "key 12.5 is not a whole frame number"),
    ([math.nan], 20, "key nan is not a whole frame number"),
    ([math.inf], 20, "key inf is not a whole frame number"),
    ([True], 20, "key True is not a whole frame number"),
    (["3"], 20, "key '3' is not a whole frame number"),
    ([None], 20, "key None is not a whole frame number"),
    ([20], 20, "key 20 is outside the shot (frames 0-19)"),
    ([-1], 20, "key -1 is outside the shot (frames 0-19)"),
    ([-1.0], 20, "key -1 is outside the shot (frames 0-19)"),
    ([5, 5], 20, "key 5 is listed twice"),
    ([6, 5, 6], 20, "key 6 is listed twice"),
    ([6, 5], 20, "keys must be in increasing order (5 comes after 6)"),
    ([1, 3, 2], 20, "keys must be in increasing order (2 comes after 3)"),
    ([0, 19, 0], 20, "key 0 is listed twice"),
    ([25, 30.5], 20, "key 25 is outside the shot (frames 0-19)"),  # each key in its turn
    ([30.5, 25], 20, "key 30.5 is not a whole frame number"),
    ([25, 3, 3], 20, "key 25 is outside the shot (frames 0-19)"),  # before the order checks
    ([4, 3, 3], 20, "key 3 is listed twice"),
])
def test_normalize_keys_errors(keys, n_frames, message):
    with pytest.raises(SettingsError) as err:
        normalize_keys(keys, n_frames)
    assert str(err.value) == message
    assert err.value.field == "keys"


def test_normalize_keys_values():
    assert normalize_keys([], 1) == (0,)
    assert normalize_keys([0], 1) == (0,)
    assert normalize_keys([], 2) == (0, 1)
    assert normalize_keys([0, 1], 2) == (0, 1)
    assert normalize_keys([1], 3) == (0, 1, 2)
    assert normalize_keys([0], 3) == (0, 2)
    assert normalize_keys([2], 3) == (0, 2)
    got = normalize_keys([np.int64(3), 7.0, np.float64(9.0)], 12)
    assert got == (0, 3, 7, 9, 11) and all(type(k) is int for k in got)
    assert normalize_keys((k for k in [5]), 8) == (0, 5, 7)
    with pytest.raises(SettingsError) as err:
        normalize_keys([], 0)
    assert str(err.value) == "n_frames must be an integer >= 1 (got 0)"


def test_identity_time_map_against_body_time_map():
    for n in range(1, 12):
        tm = identity_time_map(n)
        assert tm == body_time_map([], n, SegmentSpec(koma=1))
        assert tm.keys == ((0,) if n == 1 else (0, n - 1))
        assert tm.is_key.tolist() == [i in (0, n - 1) for i in range(n)]
        assert tm.drawing.tolist() == list(range(1, n + 1))
        assert tm.holds.tolist() == [1] * n and tm.n_drawings == n
    with pytest.raises(SettingsError) as err:
        identity_time_map(0)
    assert str(err.value) == "n_frames must be an integer >= 1 (got 0)"


def test_time_map_equality_reads_every_field():
    base = body_time_map([3], 7, SegmentSpec(koma=2))
    fields = dict(keys=base.keys, tau=base.tau, drawing=base.drawing, starts=base.starts,
                  is_key=base.is_key)
    assert TimeMap(**fields) == base
    assert base.__eq__(3) is NotImplemented and base != 3
    changed = {"keys": (0, 2, 6), "tau": base.tau + 0.5, "drawing": base.drawing + 1,
               "starts": ~base.starts, "is_key": ~base.is_key}
    for name, value in changed.items():
        other = TimeMap(**{**fields, name: value})
        assert other != base and not (other == base), name
    for name in ("tau", "drawing", "starts", "is_key"):
        with pytest.raises(ValueError) as err:
            TimeMap(**{**fields, name: np.zeros(6)})
        assert str(err.value) == "TimeMap arrays must be one-dimensional and of equal length"
    with pytest.raises(ValueError):
        TimeMap(**{**fields, "tau": np.zeros((7, 1)), "drawing": np.zeros((7, 1)),
                   "starts": np.zeros((7, 1)), "is_key": np.zeros((7, 1))})
    tm = TimeMap(**{**fields, "keys": [np.int64(0), 3.0, 6]})
    assert tm.keys == (0, 3, 6) and all(type(k) is int for k in tm.keys)


def test_segment_timing_specs_and_json():
    st = SegmentTiming(keys=(0, 12), keys_min_spacing=4, koma=2, spacing=Spacing.TAME, tame=3.0,
                       tsume=1.5, segments=((12, (("koma", 1), ("spacing", Spacing.BOTH))),
                                            (20, (("tsume", 4.0),))))
    assert st.timing_json() == {
        "keys": [0, 12], "keys_min_spacing": 4, "koma": 2, "spacing": "tame", "tame": 3.0,
        "tsume": 1.5, "segments": [{"key": 12, "koma": 1, "spacing": "both"},
                                   {"key": 20, "tsume": 4.0}]}
    assert SegmentTiming().timing_json()["keys"] == "auto"
    assert st.default_spec() == SegmentSpec(koma=2, spacing="tame", tame=3.0, tsume=1.5)
    assert st.segment_specs() == {
        12: SegmentSpec(koma=1, spacing="both", tame=3.0, tsume=1.5),
        20: SegmentSpec(koma=2, spacing="tame", tame=3.0, tsume=4.0)}
    assert SegmentTiming().default_spec() == SegmentSpec(koma=3, spacing="even", tame=2.0, tsume=2.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"koma": 0}, "koma must be an integer >= 1 (got 0)"),
    ({"koma": True}, "koma must be an integer >= 1 (got True)"),
    ({"koma": 2.0}, "koma must be an integer >= 1 (got 2.0)"),
    ({"spacing": "tsmue"}, "spacing must be one of even, tame, tsume, both, nakanashi (got 'tsmue'); "
                           "did you mean 'tsume'?"),
    ({"spacing": 3}, "spacing must be one of even, tame, tsume, both, nakanashi (got 3)"),
    ({"spacing": "tame", "tame": 1.0}, "tame strength must be > 1 (got 1.0); use spacing 'even' "
                                        "for evenly spaced inbetweens"),
    ({"spacing": "both", "tame": 2, "tsume": 1}, "tsume strength must be > 1 (got 1.0); use spacing "
                                                  "'even' for evenly spaced inbetweens"),
    ({"spacing": "tsume", "tsume": math.nan}, "tsume strength must be a finite number > 1 (got nan)"),
])
def test_segment_spec_errors_exact(kwargs, message):
    with pytest.raises(SettingsError) as err:
        SegmentSpec(**kwargs)
    assert str(err.value) == message


def test_segment_spec_converts_only_what_it_uses():
    s = SegmentSpec(koma=np.int64(2), spacing="both", tame=3, tsume=4)
    assert (type(s.koma), type(s.tame), type(s.tsume)) == (int, float, float)
    assert s.spacing is Spacing.BOTH
    s = SegmentSpec(spacing="tame", tame=3, tsume=0.5)  # tsume not used: not checked, kept
    assert type(s.tame) is float and s.tsume == 0.5
    s = SegmentSpec(spacing="tsume", tame=-1, tsume=3)
    assert s.tame == -1 and type(s.tsume) is float
    s = SegmentSpec(spacing=Spacing.EVEN, tame=0, tsume=0)
    assert (s.tame, s.tsume) == (0, 0) and type(s.tame) is int
    s = SegmentSpec(spacing="nakanashi", tame=0)
    assert s.spacing is Spacing.NAKANASHI


def test_the_documented_defaults():
    s = SegmentSpec()
    assert (s.koma, s.spacing, s.tame, s.tsume) == (3, Spacing.EVEN, 2.0, 2.0)
    assert SegmentTiming().timing_json() == {"keys": "auto", "keys_min_spacing": 6, "koma": 3,
                                             "spacing": "even", "tame": 2.0, "tsume": 2.0,
                                             "segments": []}


def test_time_maps_are_unhashable_and_timings_keyword_only():
    tm = identity_time_map(3)
    with pytest.raises(TypeError, match="unhashable type: 'TimeMap'"):
        hash(tm)
    scalar = np.zeros(())
    with pytest.raises(ValueError, match="^TimeMap arrays must be one-dimensional"):
        TimeMap(keys=(0,), tau=scalar, drawing=scalar, starts=scalar, is_key=scalar)
    with pytest.raises(TypeError):
        SegmentTiming((0, 5))  # type: ignore[misc]
    assert hash(SegmentSpec()) == hash(SegmentSpec(koma=3))
