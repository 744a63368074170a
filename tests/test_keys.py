"""Key selection (sakuga_render.keys): merging point times (significance, fixed keys), the baked
rule and key finding in sampled curves."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sakuga_render.errors import SettingsError
from sakuga_render.keys import (STEPPED_MAX_KOMA, FoundKey, MergedKey, find_keys, is_baked,
                                merge_key_times, turning_points, unstep)


def frames_of(keys):
    return [k.frame for k in keys]


def test_keys_a_koma_apart_are_the_union_unchanged():
    times = {"a": [0, 10, 25, 35], "b": [0, 13, 28, 60]}
    assert frames_of(merge_key_times(times, 61, 3)) == [0, 10, 13, 25, 28, 35, 60]


def test_neighbouring_point_times_merge_at_the_larger_pose_change():
    n = 49
    t = np.arange(n, dtype=np.float64)
    head = np.interp(t, [0, 34, 48], [0, 34, 48])   # keyed at 34, on a straight line
    arm = np.interp(t, [0, 35, 48], [0, 35, 36])    # keyed at 35, where it slows down
    keys = merge_key_times({"head": [0, 34, 48], "arm": [0, 35, 48]}, n, 3,
                           curves={"head": head, "arm": arm})
    assert [(k.frame, k.points) for k in keys] == [(0, (0.0,)), (35, (34.0, 35.0)), (48, (48.0,))]


def test_a_turn_beats_a_pass_through():
    n = 40
    t = np.arange(n, dtype=np.float64)
    a = np.interp(t, [0, 20, 39], [0, 10, 0])        # turns at 20
    b = np.interp(t, [0, 21, 39], [0, 50, 100])      # passes through 21 (a larger swing)
    keys = merge_key_times({"a": [0, 20, 39], "b": [0, 21, 39]}, n, 3, curves={"a": a, "b": b})
    assert frames_of(keys) == [0, 20, 39]


def test_points_near_the_ends_merge_into_the_first_and_last_frame():
    keys = merge_key_times({"a": [0.0, 1.2, 30.0, 58.6, 60.0]}, 61, 3)
    assert [(k.frame, k.points) for k in keys] == [(0, (0.0, 1.2)), (30, (30.0,)),
                                                   (60, (58.6, 60.0))]


def test_fixed_frames_stay_and_a_per_segment_koma_is_used():
    times = {"a": [0, 10, 12, 30, 33, 60]}
    assert frames_of(merge_key_times(times, 61, 3, fixed=[12])) == [0, 12, 30, 33, 60]
    gap = {30: 4}.get
    assert frames_of(merge_key_times(times, 61, lambda f: gap(f, 3))) == [0, 10, 30, 60]


def test_no_points_gives_first_and_last():
    assert merge_key_times({}, 10, 3) == [MergedKey(0, ()), MergedKey(9, ())]
    assert merge_key_times({"a": [0]}, 1, 3) == [MergedKey(0, (0.0,))]
    with pytest.raises(SettingsError, match=r"^n_frames must be an integer >= 1"):
        merge_key_times({}, 0, 3)
    for bad in (10.0, True, "10"):  # a count, not a float, bool or string
        with pytest.raises(SettingsError) as err:
            merge_key_times({}, bad, 3)
        assert str(err.value) == f"n_frames must be an integer >= 1 (got {bad!r})"


def test_unstep_tells_drawings_apart_by_a_billionth_of_the_span():
    """Equal within 1e-9 * span is one drawing, at every scale of the channel (a rotation of
    thousands of degrees, a scale of a few thousandths)."""
    for span in (1e-3, 1.0, 4000.0):
        held = np.repeat([0.0, 1.0, 2.0, 3.0], 4) * span / 3.0  # drawings on 4s
        tiny = 0.5e-9 * span  # noise inside a drawing: still one drawing
        noisy = held + np.tile([0.0, tiny, 0.0, tiny], 4)
        np.testing.assert_allclose(unstep(noisy, span), unstep(held, span), rtol=0, atol=span * 1e-8)
        assert unstep(held, span)[2] == pytest.approx(span / 3.0 * 0.5)  # between the keys 0 and 4
        step = 2e-9 * span  # a step over the tolerance: another drawing (on 1s, kept as is)
        apart = held + np.arange(16) * step
        assert unstep(apart, span).tolist() == apart.tolist()


@settings(max_examples=80, deadline=None)
@given(n=st.integers(2, 150), koma=st.integers(1, 6),
       times=st.lists(st.lists(st.floats(-5, 160, allow_nan=False), max_size=12), max_size=5))
def test_merged_keys_are_a_koma_apart_and_cover_every_point(n, koma, times):
    point_times = {f"c{i}": ts for i, ts in enumerate(times)}
    keys = merge_key_times(point_times, n, koma)
    frames = frames_of(keys)
    assert frames[0] == 0 and frames[-1] == n - 1 and frames == sorted(set(frames))
    assert frames == [0, n - 1] or np.all(np.diff(frames) >= koma)
    inside = sorted({float(t) for ts in times for t in ts if 0 <= round(t) <= n - 1})
    assert sorted(p for k in keys for p in k.points) == inside
    candidates = {round(t) for t in inside}
    assert set(frames) <= candidates | {0, n - 1}
    # every point is merged into its nearest key
    for k in keys:
        for p in k.points:
            assert min(abs(round(p) - f) for f in frames) == abs(round(p) - k.frame)


@settings(max_examples=150, deadline=None)
@given(n=st.integers(2, 120), koma=st.integers(1, 6),
       times=st.lists(st.lists(st.floats(-5, 130, allow_nan=False), max_size=12), max_size=4),
       overrides=st.dictionaries(st.integers(0, 119), st.integers(1, 6), max_size=4))
def test_no_segment_is_shorter_than_its_koma_whatever_the_overrides(n, koma, times, overrides):
    """With per-segment overrides (fixed keys with their own koma), every segment is at least the
    koma of the key it starts at, except a segment between two keys that are fixed anyway."""
    overrides = {f: k for f, k in overrides.items() if 0 < f < n - 1}
    fixed = {0, n - 1} | set(overrides)
    gap = overrides.get
    frames = frames_of(merge_key_times({f"c{i}": ts for i, ts in enumerate(times)}, n,
                                       lambda f: gap(f, koma), fixed=overrides))
    assert set(overrides) <= set(frames)
    for a, b in zip(frames, frames[1:]):
        assert b - a >= gap(a, koma) or (a in fixed and b in fixed), (a, b, frames)


def test_a_turn_beats_a_larger_bend_of_more_channels():
    """Significance: a channel turning comes first, however far other channels bend from their
    straight inbetween (here four channels at 21 that slow down, not turn)."""
    n = 40
    t = np.arange(n, dtype=np.float64)
    curves = {"a": np.interp(t, [0, 20, 39], [0, 5, 4.9])}          # turns at 20
    times = {"a": [0, 20, 39]}
    for name in "bcde":
        curves[name] = np.interp(t, [0, 21, 39], [0, 90, 100])     # bends at 21
        times[name] = [0, 21, 39]
    assert frames_of(merge_key_times(times, n, 3, curves=curves)) == [0, 20, 39]
    del curves["a"], times["a"]
    assert frames_of(merge_key_times(times, n, 3, curves=curves)) == [0, 21, 39]


def test_a_point_halfway_between_two_keys_belongs_to_the_earlier():
    keys = merge_key_times({"a": [0, 5, 10]}, 11, 6)
    assert [(k.frame, k.points) for k in keys] == [(0, (0.0, 5.0)), (10, (10.0,))]


def test_coming_to_rest_is_not_a_turn():
    """A channel that stops at 20 (flat after it) does not turn there: the larger bend wins."""
    n = 40
    t = np.arange(n, dtype=np.float64)
    curves = {"a": np.interp(t, [0, 20, 39], [0, 10, 10])}           # comes to rest at 20
    times = {"a": [0, 20, 39]}
    for name in "bcde":
        curves[name] = np.interp(t, [0, 21, 39], [0, 90, 100])      # bends at 21
        times[name] = [0, 21, 39]
    assert frames_of(merge_key_times(times, n, 3, curves=curves)) == [0, 21, 39]


def test_a_candidate_needs_its_own_segments_koma_before_the_next_key():
    """The segment a candidate starts has the koma of that segment, not of the one before it
    (here an override on 2s at 10, the shot on 6s: 27 is 3 frames from the end, too close)."""
    koma = {10: 2}.get
    keys = merge_key_times({"a": [0, 10, 27, 30]}, 31, lambda f: koma(f, 6), fixed=[10])
    assert frames_of(keys) == [0, 10, 30]


# ---------------------------------------------------------------------------
# is_baked


def test_is_baked_rule():
    assert is_baked([list(range(100))], 100)
    assert is_baked([[0, 50], np.arange(0, 100, 2)], 100)  # 50 keys on 100 frames: half
    assert not is_baked([np.arange(0, 101, 2)[:50]], 101)  # 50 keys on 101 frames: less than half
    assert is_baked([range(9)], 18)  # 9 > 8 keys on half the frames
    assert not is_baked([range(8)], 10)  # only 8 keys: a short hand-keyed shot
    assert not is_baked([[0, 10, 25, 35, 50, 60, 75, 85, 100]], 101)
    assert not is_baked([], 100)
    # sub-frame keys on the same frame count once; keys outside the shot do not count
    assert not is_baked([np.arange(0, 10, 0.1)], 100)
    assert not is_baked([np.arange(100, 200)], 100)


# ---------------------------------------------------------------------------
# find_keys


def smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return 3 * u * u - 2 * u**3


def test_find_keys_sine_extrema():
    t = np.arange(97)
    found = find_keys({"arm_l_upper.rotation_deg": 30 * np.sin(2 * np.pi * t / 48)})
    assert frames_of(found) == [0, 12, 36, 60, 84, 96]
    assert found[0] == FoundKey(0, "start") and found[-1] == FoundKey(96, "end")
    assert all(k.reason == "arm_l_upper.rotation_deg reverses" for k in found[1:-1])


def test_find_keys_sine_with_phase_and_offset():
    t = np.arange(97)
    x = 5 + 3 * np.sin(2 * np.pi * t / 40 + 0.3)  # extrema at t = 8.09 + 20k
    assert frames_of(find_keys({"x": x})) == [0, 8, 28, 48, 68, 88, 96]


@pytest.mark.parametrize("ease", ["smooth", "linear"])
def test_find_keys_move_hold_move_rest_points(ease):
    t = np.arange(81)
    if ease == "smooth":
        x = 40 * (smoothstep(t / 20) - smoothstep((t - 40) / 20))
    else:
        x = np.interp(t, [0, 20, 40, 60, 80], [0, 40, 40, 0, 0])
    found = find_keys({"torso.rotation_deg": x})
    assert found == [
        FoundKey(0, "start"),
        FoundKey(20, "torso.rotation_deg comes to rest"),
        FoundKey(40, "torso.rotation_deg starts to move"),
        FoundKey(60, "torso.rotation_deg comes to rest"),
        FoundKey(80, "end"),
    ]


def test_find_keys_hold_at_start_then_move_same_direction():
    t = np.arange(61)
    x = np.interp(t, [0, 15, 30, 40, 60], [0, 0, 10, 10, 20])
    assert find_keys({"x": x}) == [
        FoundKey(0, "start"),
        FoundKey(15, "x starts to move"),
        FoundKey(30, "x comes to rest"),
        FoundKey(40, "x starts to move"),
        FoundKey(60, "end"),
    ]


def test_find_keys_short_flat_top_is_one_key():
    # a triangle with a 4-frame flat top at 20-23: one reversal in its middle
    x = np.interp(np.arange(50), [0, 20, 23, 49], [0, 10, 10, 0])
    found = find_keys({"x": x})
    assert frames_of(found) == [0, 21, 49]
    assert found[1].reason == "x reverses"


def test_find_keys_noisy_plateau_is_one_rest():
    rng = np.random.default_rng(7)
    t = np.arange(81)
    x = np.interp(t, [0, 20, 40, 60, 80], [0, 10, 10, 0, 0]) + rng.normal(0, 0.01, t.size)
    found = find_keys({"x": x})
    frames = frames_of(found)
    assert len(frames) == 5
    assert all(abs(f - g) <= 2 for f, g in zip(frames, [0, 20, 40, 60, 80]))


def test_find_keys_ignores_constant_channels_and_merges_reasons():
    t = np.arange(97)
    s = np.sin(2 * np.pi * t / 48)
    alone = find_keys({"a": s})
    assert find_keys({"a": s, "flat": np.full(97, 3.0), "zero": np.zeros(97)}) == alone
    both = find_keys({"b": 2 * s, "a": s})
    assert frames_of(both) == frames_of(alone)
    # same relative swing: reasons ordered by channel name
    assert both[1].reason == "a reverses; b reverses"


def test_find_keys_reversal_beats_nearby_rest():
    t = np.arange(61)
    a = np.interp(t, [0, 30, 60], [0, 10, 0])  # reverses at 30
    b = np.interp(t, [0, 27, 60], [0, 10, 10])  # comes to rest at 27 (3 frames away)
    found = find_keys({"a": a, "b": b})
    assert frames_of(found) == [0, 30, 60]
    assert found[1].reason == "a reverses"


def test_find_keys_larger_movement_wins():
    t = np.arange(61)
    a = np.interp(t, [0, 30, 60], [0, 10, 0])  # reverses at 30: swing 100 % of its range
    b = np.interp(t, [0, 15, 27, 45, 60], [0, 10, 8, 10, 0])  # reverses at 15, 27 (swing 20 %), 45
    found = find_keys({"a": a, "b": b})
    assert frames_of(found) == [0, 15, 30, 45, 60]
    assert [k.reason for k in found[1:-1]] == ["b reverses", "a reverses", "b reverses"]


def test_find_keys_earlier_wins_a_tie():
    t = np.arange(61)
    a = np.interp(t, [0, 28, 60], [0, 10, 0])
    b = np.interp(t, [0, 32, 60], [0, 10, 0])
    assert find_keys({"a": a, "b": b}) == [FoundKey(0, "start"), FoundKey(28, "a reverses"), FoundKey(60, "end")]


@pytest.mark.parametrize(
    "min_spacing, expected",
    [
        # the slow turn at each extremum is still for 3 frames (11-13): with
        # min_spacing 1 both its ends can be kept, so it is a rest, not one reversal
        (1, [0, 11, 13, 35, 37, 59, 61, 83, 85, 96]),
        (2, [0, 11, 13, 35, 37, 59, 61, 83, 85, 96]),
        (3, [0, 12, 36, 60, 84, 96]),
        (6, [0, 12, 36, 60, 84, 96]),
        (12, [0, 12, 36, 60, 84, 96]),
        # 12 and 84 are 12 frames from the ends: dropped, the ends always stay
        (13, [0, 36, 60, 96]),
        # equal candidates: earliest first, so 12 (too near 0) then 36, then 60 is too near 36
        (25, [0, 36, 96]),
        (40, [0, 96]),
    ],
)
def test_find_keys_min_spacing(min_spacing, expected):
    t = np.arange(97)
    assert frames_of(find_keys({"a": np.sin(2 * np.pi * t / 48)}, min_spacing=min_spacing)) == expected


def test_find_keys_short_curves():
    assert frames_of(find_keys({"a": np.sin(2 * np.pi * np.arange(10) / 10)})) == [0, 9]
    assert find_keys({"a": np.array([4.0])}) == [FoundKey(0, "start; end")]
    assert find_keys({"a": np.array([1.0, 2.0])}) == [FoundKey(0, "start"), FoundKey(1, "end")]
    assert find_keys({"a": np.array([1.0, 2.0, 1.0])}, min_spacing=1) == [FoundKey(0, "start"), FoundKey(2, "end")]


@settings(max_examples=150, deadline=None)
@given(
    st.integers(1, 300),
    st.integers(1, 12),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["walk", "noise", "sine"]),
)
def test_find_keys_baked_noisy_curves_are_thinned(n, min_spacing, seed, kind):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    curves = {
        "walk": np.cumsum(rng.normal(0, 1, n)),
        "noise": rng.normal(0, 1, n),
        "sine": np.sin(2 * np.pi * t / rng.uniform(5, 80)) + rng.normal(0, 0.05, n),
    }
    found = find_keys({kind: curves[kind], "other": rng.normal(0, 1, n)}, min_spacing=min_spacing)
    frames = frames_of(found)
    assert frames[0] == 0 and frames[-1] == n - 1
    assert found[0].reason == ("start" if n > 1 else "start; end")
    assert found[-1].reason in ("end", "start; end")
    assert frames == sorted(set(frames))
    assert all(b - a >= min_spacing for a, b in zip(frames, frames[1:])) or frames == [0, n - 1]
    assert all(k.reason for k in found)
    # a constant channel alone proposes only the ends
    assert find_keys({"flat": np.ones(n)}, min_spacing=min_spacing) == (
        [FoundKey(0, "start; end")] if n == 1 else [FoundKey(0, "start"), FoundKey(n - 1, "end")]
    )


def test_find_keys_deterministic_and_order_independent():
    rng = np.random.default_rng(3)
    curves = {name: np.cumsum(rng.normal(0, 1, 200)) for name in ("c", "a", "b")}
    first = find_keys(curves)
    assert find_keys(dict(reversed(list(curves.items())))) == first
    assert find_keys(curves) == first
    frames = frames_of(first)
    assert all(b - a >= 6 for a, b in zip(frames, frames[1:]))


@pytest.mark.parametrize(
    "curves, kwargs, message",
    [
        ({}, {}, "find_keys needs at least one curve"),
        ({"a": np.zeros(5), "b": np.zeros(4)}, {}, "curve 'b' has 4 frames but 'a' has 5"),
        ({"a": np.array([0.0, np.nan, 1.0])}, {}, "curve 'a' has a non-finite value at frame 1"),
        ({"a": np.zeros((2, 2))}, {}, "curve 'a' must be one-dimensional (got shape (2, 2))"),
        ({"a": np.zeros(0)}, {}, "curves have no frames"),
        ({"a": np.zeros(5)}, {"min_spacing": 0}, "min_spacing must be an integer >= 1 (got 0)"),
    ],
)
def test_find_keys_errors(curves, kwargs, message):
    with pytest.raises(SettingsError) as err:
        find_keys(curves, **kwargs)
    assert str(err.value) == message


# ---------------------------------------------------------------------------
# find_keys against a reference written from its docstring and docs/timing-model.md
# ("Found keys"), compared on many generated motions: holds (exact and noisy), eased and
# linear moves, sines, motions baked on 2s and 3s, turns on the first and last frames.

REST, REVERSAL = 1, 0  # a reversal sorts before a rest


def ref_turning_points(x, h):
    """Zig-zag turns, one leg at a time: a leg's extreme is confirmed by the first later frame
    that has come back ``h`` from it; the turn is the first frame reaching that extreme."""
    x = [float(v) for v in x]
    n = len(x)
    start = None
    for i in range(n):  # the first leg: the first frame whose range from frame 0 reaches h
        if max(x[:i + 1]) - min(x[:i + 1]) >= h:
            start, up = i, x[i] == max(x[:i + 1])  # the leg ends at frame i, its new extreme
            break
    turns = []
    while start is not None:
        sign = 1.0 if up else -1.0
        best, nxt = start, None
        for k in range(start + 1, n):
            if sign * (x[k] - x[best]) > 0:
                best = k
            elif sign * (x[best] - x[k]) >= h:
                nxt = k
                break
        if nxt is None:
            break
        turns.append(best)
        start, up = nxt, not up
    return [t for t in turns if 0 < t < n - 1]


def ref_still_runs(x, threshold):
    n = len(x)
    still = []
    for i in range(n):
        a, b = max(i - 2, 0), min(i + 2, n - 1)
        speed = abs(x[b] - x[a]) / (b - a)
        both = 0 < i < n - 1 and abs(x[i] - x[i - 1]) <= threshold \
            and abs(x[i + 1] - x[i]) <= threshold
        still.append(speed <= threshold or both)
    wide = list(still)
    for i in range(n):  # widen every run while the one-frame step stays small
        if still[i]:
            p = i
            while p > 0 and abs(x[p] - x[p - 1]) <= threshold:
                p -= 1
                wide[p] = True
            q = i
            while q < n - 1 and abs(x[q + 1] - x[q]) <= threshold:
                q += 1
                wide[q] = True
    runs, i = [], 0
    while i < n:
        if wide[i]:
            j = i
            while j + 1 < n and wide[j + 1]:
                j += 1
            if j - i + 1 >= 3:
                runs.append((i, j))
            i = j + 1
        else:
            i += 1
    return runs


def ref_unstep(x, r):
    """A channel on 3s or more (its drawings: runs of values equal within 1e-9 of its range)
    as the line through its drawings: a drawing's first frame, and a hold's last frame too."""
    runs = [[0, 0]]
    for f in range(1, len(x)):
        if abs(x[f] - x[f - 1]) <= 1e-9 * r:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    lengths = [q - p + 1 for p, q in runs]
    k = min(lengths, key=lambda m: (-lengths.count(m), m))
    if not 3 <= k <= STEPPED_MAX_KOMA or sum(m for m in lengths if m <= k) < len(x) / 2:
        return x
    points = []
    for p, q in runs:
        points += [(p, x[p])] + ([(q, x[p])] if q - p + 1 > k else [])
    return np.interp(np.arange(len(x)), [f for f, _ in points], [v for _, v in points])


def ref_candidates(x, min_spacing):
    """(frame, kind, verb, swing) of one channel."""
    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    if n < 3:
        return []
    r = float(x.max() - x.min())
    if r <= 1e-9 * max(1.0, float(np.abs(x).max())):
        return []
    x = ref_unstep(x, r)
    turns = ref_turning_points(x, 0.05 * r)
    taken, events = set(), []
    for p, q in ref_still_runs(x, 0.005 * r):
        mine = [t for t in turns if p - 1 <= t <= q + 1 and t not in taken]
        taken |= set(mine)
        if mine and q - p < min_spacing:
            t = mine[0]
            extreme = [f for f in range(min(p, t), max(q, t) + 1) if abs(x[f] - x[t]) <= 1e-9 * r]
            events.append((extreme[(len(extreme) - 1) // 2], REVERSAL, "reverses"))
        else:
            if p != 0:
                events.append((p, REST, "comes to rest"))
            if q != n - 1:
                events.append((q, REST, "starts to move"))
    events += [(t, REVERSAL, "reverses") for t in turns if t not in taken]
    events = sorted(e for e in events if e[0] not in (0, n - 1))
    out = []
    for k, (f, kind, verb) in enumerate(events):
        before = events[k - 1][0] if k > 0 else 0
        after = events[k + 1][0] if k + 1 < len(events) else n - 1
        out.append((f, kind, verb, max(abs(x[f] - x[before]), abs(x[after] - x[f])) / r))
    return out


def ref_find_keys(curves, min_spacing=6):
    n = len(next(iter(curves.values())))
    if n == 1:
        return [(0, "start; end")]
    cands = {}
    for name in sorted(curves):
        for f, kind, verb, swing in ref_candidates(curves[name], min_spacing):
            cands.setdefault(f, []).append((kind, -swing, name, f"{name} {verb}"))
    order = sorted(cands, key=lambda f: (min(c[0] for c in cands[f]),
                                         -sum(-c[1] for c in cands[f]), f))
    kept = [0, n - 1]
    for f in order:
        if all(abs(f - k) >= min_spacing for k in kept):
            kept.append(f)
    inner = sorted(set(kept) - {0, n - 1})
    return [(0, "start")] + [(f, "; ".join(c[3] for c in sorted(cands[f]))) for f in inner] \
        + [(n - 1, "end")]


def generated_motion(rng, n):
    """A channel of ``n`` frames made of holds, eased and linear moves, sine stretches, noise."""
    x, value = [], float(rng.uniform(-1, 1))
    while len(x) < n:
        kind = rng.integers(0, 6)
        length = int(rng.integers(1, 14))
        if kind == 0:        # an exact hold
            x += [value] * length
        elif kind == 1:      # a noisy hold
            x += list(value + rng.normal(0, 0.002, length))
        elif kind in (2, 3):  # an eased or a linear move
            to = value + float(rng.choice([-1, 1]) * rng.uniform(0.05, 2))
            s = np.linspace(0, 1, length + 1)[1:]
            s = s * s * (3 - 2 * s) if kind == 2 else s
            x += list(value + (to - value) * s)
            value = to
        elif kind == 4:      # a stretch of sine
            x += list(value + rng.uniform(0.1, 1) * np.sin(np.arange(length) * rng.uniform(0.2, 1.5)))
        else:                # a jump
            value += float(rng.normal(0, 0.5))
            x.append(value)
    x = np.array(x[:n])
    koma = int(rng.choice([1, 1, 2, 3, 4, 6]))  # baked on 2s, 3s ...: each value held
    x = x[(np.arange(n) // koma) * koma]
    return np.round(x, int(rng.choice([3, 6, 12])))


@pytest.mark.parametrize("seed", range(8))
def test_turning_points_match_a_reference_on_generated_motions(seed):
    rng = np.random.default_rng(seed)
    for _ in range(25):
        n = int(rng.integers(1, 60))
        x = generated_motion(rng, n)
        h = float(rng.choice([1e-6, 0.01, 0.05, 0.3]) * (np.ptp(x) if n else 1.0) or 1e-3)
        assert turning_points(x, h) == ref_turning_points(x, h), (list(x), h)


@pytest.mark.parametrize("seed", range(12))
def test_found_keys_match_a_reference_on_generated_motions(seed):
    rng = np.random.default_rng(100 + seed)
    for _ in range(12):
        n = int(rng.integers(1, 70))
        curves = {name: generated_motion(rng, n) for name in "abc"[:int(rng.integers(1, 4))]}
        min_spacing = int(rng.integers(1, 9))
        got = [(k.frame, k.reason) for k in find_keys(curves, min_spacing=min_spacing)]
        assert got == ref_find_keys(curves, min_spacing), ({k: list(v) for k, v in curves.items()},
                                                            min_spacing)


def test_a_still_run_on_the_first_two_frames_is_too_short_to_be_a_rest():
    """Frames 0 and 1 are still, frame 2 is not: a run of 2 frames, no rest; widening stops at
    frame 0 (it does not wrap round to the shot's still last frames)."""
    x = np.array([0, -0.25, 0.75, 1.2, 10, 30, 60, 100, 100, 100])
    assert [(k.frame, k.reason) for k in find_keys({"a": x}, min_spacing=1)] == \
        [(0, "start"), (7, "a comes to rest"), (9, "end")]
    assert ref_find_keys({"a": x}, 1) == [(0, "start"), (7, "a comes to rest"), (9, "end")]


# ---------------------------------------------------------------------------
# merge_key_times against a reference written from its docstring, on generated point times


def ref_merge_key_times(point_times, n, gap, curves=None, fixed=()):
    last = n - 1
    frames_of_channel = {name: sorted({round(t) for t in ts if 0 <= round(t) <= last})
                         for name, ts in point_times.items()}
    significance = {}  # frame -> [extreme, distance, channels]
    for name, frames in frames_of_channel.items():
        x = None if curves is None else curves.get(name)
        for i, f in enumerate(frames):
            s = significance.setdefault(f, [False, 0.0, 0])
            s[2] += 1
            if x is None or np.ptp(x) == 0:
                continue
            a = frames[i - 1] if i else 0
            b = frames[i + 1] if i + 1 < len(frames) else last
            if b != a:
                s[1] += abs(x[f] - (x[a] + (x[b] - x[a]) * (f - a) / (b - a))) / np.ptp(x)
            s[0] = s[0] or (x[f] - x[a]) * (x[b] - x[f]) < 0
    keys = {0, last} | {f for f in fixed if 0 <= f <= last}
    for f in sorted(significance, key=lambda f: (not significance[f][0], -significance[f][1],
                                                  -significance[f][2], f)):
        if f in keys:
            continue
        before = max(k for k in keys if k < f)
        after = min(k for k in keys if k > f)
        if f - before >= gap(before) and after - f >= gap(f):
            keys.add(f)
    keys = sorted(keys)
    points = {k: set() for k in keys}
    for ts in point_times.values():
        for t in ts:
            if 0 <= round(t) <= last:
                f = round(t)
                points[min(keys, key=lambda k: (abs(k - f), k))].add(float(t))
    return [(k, tuple(sorted(points[k]))) for k in keys]


@pytest.mark.parametrize("seed", range(10))
def test_merged_keys_match_a_reference_on_generated_point_times(seed):
    """Channels keyed near the same frames (a pool of poses, each channel a frame or two off,
    some at 30 fps), curves of different ranges, per-segment overrides as fixed keys."""
    rng = np.random.default_rng(200 + seed)
    for _ in range(40):
        n = int(rng.integers(1, 50))
        koma = int(rng.integers(1, 7))
        overrides = {int(f): int(rng.integers(1, 7)) for f in rng.integers(0, n, 2)
                     if 0 < f < n - 1 and rng.random() < 0.4}
        pool = rng.integers(-2, n + 2, int(rng.integers(1, 8)))
        names = ["c%d" % i for i in range(int(rng.integers(0, 5)))]
        times = {}
        for name in names:
            ts = rng.choice(pool, int(rng.integers(0, len(pool) + 1)), replace=False)
            ts = ts + rng.choice([0, 0, 1, -1], len(ts))
            times[name] = list(ts * 1.0 if rng.random() < 0.7 else ts * 0.8)  # or 30 fps points
        curves = None if rng.random() < 0.2 else {
            name: (np.cumsum(rng.normal(0, 1, n)) * 10.0 ** rng.integers(-2, 3)
                   if rng.random() < 0.8 else np.zeros(n)) for name in names}

        def gap(f, overrides=overrides, koma=koma):
            return overrides.get(f, koma)
        got = [(k.frame, k.points) for k in merge_key_times(times, n, gap, curves=curves,
                                                            fixed=overrides)]
        assert got == ref_merge_key_times(times, n, gap, curves, overrides), (times, n, koma,
                                                                              overrides)


def test_a_key_exactly_the_koma_before_the_next_is_kept():
    assert frames_of(merge_key_times({"a": [0, 5, 10]}, 11, 5)) == [0, 5, 10]
    assert frames_of(merge_key_times({"a": [0, 5, 10]}, 11, 6)) == [0, 10]


def test_merge_key_times_takes_the_curves_and_fixed_keys_by_name_only():
    assert frames_of(merge_key_times(point_times={"a": [0, 5]}, n_frames=11, min_gap=3,
                                     fixed=[8])) == [0, 5, 8, 10]
    with pytest.raises(TypeError):
        merge_key_times({"a": [0, 5]}, 11, 3, None)  # type: ignore[misc]


def test_no_turn_on_the_first_frame_even_without_hysteresis():
    assert turning_points(np.array([0.0, 0.0, 1.0, 0.0]), 0.0) == [2]
    assert turning_points(np.array([0.0, 1.0, 0.0]), 0.0) == [1]


def test_a_channel_with_exactly_half_its_frames_on_3s_is_stepped():
    from sakuga_render.keys import unstep

    drawn = [0.0] * 3 + [1.0] * 3 + [2.0] * 3 + [3.0] * 3   # 12 frames on 3s
    x = np.array(drawn + [4.0] * 12)                          # and a hold of 12: half
    assert unstep(x, 4.0).tolist() == pytest.approx([f / 3 for f in range(13)] + [4.0] * 11)
    x = np.array(drawn + [4.0] * 13)                          # less than half: as it is
    assert unstep(x, 4.0).tolist() == x.tolist()


def test_fixed_frames_outside_the_shot_are_no_keys():
    for fixed in ([10], [11], [-1], [-5, 25]):
        assert frames_of(merge_key_times({"a": [0, 5]}, 10, 3, fixed=fixed)) == [0, 5, 9]
    assert frames_of(merge_key_times({}, 10, 3, fixed=[9, 0, 4.0])) == [0, 4, 9]
    assert frames_of(merge_key_times({"a": [3, 4]}, 10, 3, fixed=[2])) == [0, 2, 9]


def test_curves_that_cannot_be_measured_leave_only_the_channel_count():
    """A curve of the wrong length or shape, or a flat one, is no curve: the candidates are
    then ordered by their channels, then the earlier frame; a small curve (range 0.5) is one."""
    times = {"a": [0, 4, 10], "b": [0, 5, 10], "c": [5]}
    t = np.arange(11, dtype=np.float64)
    bent_at_4 = np.interp(t, [0, 4, 10], [0, 0.5, 0])
    for curves in (None, {}, {"a": bent_at_4[:10]}, {"a": np.stack([bent_at_4] * 2)},
                   {"a": np.zeros(11)}, {"b": np.full(11, 3.0)}):
        assert frames_of(merge_key_times(times, 11, 3, curves=curves)) == [0, 5, 10], curves
    assert frames_of(merge_key_times(times, 11, 3, curves={"a": bent_at_4})) == [0, 4, 10]
    # a bend without an extreme: the larger bend wins over more channels
    rising = np.interp(t, [0, 4, 10], [0, 0.45, 0.5])
    assert frames_of(merge_key_times(times, 11, 3, curves={"a": rising})) == [0, 4, 10]


def test_a_central_speed_exactly_at_the_threshold_is_still():
    """Steps of 0.5 and 0 alternating: no frame has both steps small, but the central speed
    ``|x[i+2] - x[i-2]| / 4`` is exactly 0.25 (and 0.5 / 2 at the ends): at most the
    threshold is still, so the whole curve is one run."""
    from sakuga_render.keys import _still_runs

    x = np.array([0, 0.5, 0.5, 1, 1, 1.5, 1.5, 2, 2, 2.5])
    assert _still_runs(x, 0.25) == [(0, 9)]
    assert ref_still_runs(x, 0.25) == [(0, 9)]
    assert _still_runs(x, np.nextafter(0.25, 0)) == []
    # the one-frame steps at the threshold widen a run, above it they do not
    x = np.array([0, 0, 0, 0, 1, 2, 2.25, 2.5, 5, 9])
    assert _still_runs(x, 0.25) == [(0, 3), (5, 7)]  # 2, 2.25, 2.5: both steps at it
    assert _still_runs(x, np.nextafter(0.25, 0)) == [(0, 3)]


def test_a_point_level_with_its_neighbour_is_no_extreme():
    """A channel that holds up to its point at 4, then rises, does not turn there: the larger
    bend (the other channel's, at 5) wins. Turning at 4 instead, it would win."""
    t = np.arange(11, dtype=np.float64)
    times = {"a": [0, 4, 10], "b": [0, 5, 10]}
    held = np.interp(t, [0, 4, 10], [0, 0, 1])        # bend 0.4 at 4, level with frame 0
    bent = np.interp(t, [0, 5, 10], [0, 0.95, 1])     # bend 0.45 at 5
    assert frames_of(merge_key_times(times, 11, 3, curves={"a": held, "b": bent})) == [0, 5, 10]
    turned = np.interp(t, [0, 4, 10], [0.1, 0, 1])     # turns at 4
    assert frames_of(merge_key_times(times, 11, 3, curves={"a": turned, "b": bent})) == [0, 4, 10]


def test_is_baked_counts_only_the_frames_inside_the_shot():
    assert not is_baked([range(10, 19)], 18)   # 10..17 inside: 8 keys
    assert is_baked([range(9, 19)], 18)        # 9..17: 9 keys on half the frames
    assert not is_baked([range(-1, 8)], 18)    # 0..7 inside: 8 keys
    assert is_baked([range(-1, 9)], 18)
    assert not is_baked([[np.nan] * 20 + list(range(8)), [np.inf, -np.inf]], 16)
    # ten times, six frames (half-way times round to even): 9, 9, 8, 6, 6, 4, 4, 2, 2, 0
    assert not is_baked([[9.4, 8.6, 7.5, 6.5, 5.5, 4.5, 3.5, 2.5, 1.5, 0.5]], 10)
    assert is_baked([[t + 0.4 for t in range(9)]], 18)
    with pytest.raises(SettingsError) as err:
        is_baked([[0]], 0)
    assert str(err.value) == "n_frames must be an integer >= 1 (got 0)"


def test_a_turn_that_comes_back_exactly_h_counts():
    assert turning_points(np.array([0.0, 2, 1, 2, 0]), 1.0) == [1, 2, 3]
    assert turning_points(np.array([0.0, 2, 1, 2, 0]), np.nextafter(1.0, 2)) == [1]
    assert turning_points(np.array([0.0, 1, 0]), 1.0) == [1]
    assert turning_points(np.array([0.0, 1, 0]), np.nextafter(1.0, 2)) == []
    assert turning_points(np.array([0.0, -1, 0, -1]), 1.0) == [1, 2]
    # the first frame reaching the extreme is the turn
    assert turning_points(np.array([0.0, 1, 1, 0, 0, 1]), 0.5) == [1, 3]
    assert turning_points(np.array([0.0, -1, -1, 0, 0, -1]), 0.5) == [1, 3]


def test_a_channel_is_constant_below_a_billionth_of_its_magnitude_or_of_one():
    """Constant: a range at most 1e-9 times the larger of 1 and the channel's largest |value|."""
    t = np.arange(97)
    sine = np.sin(2 * np.pi * t / 48)
    moving = [0, 12, 36, 60, 84, 96]
    for offset, amplitude, expected in ((0.0, 0.75e-9, moving), (0.0, 0.4e-9, [0, 96]),
                                        (1000.0, 0.75e-6, moving), (1000.0, 0.75e-9, [0, 96]),
                                        (-1000.0, 0.6e-6, moving), (-1000.0, 0.4e-6, [0, 96])):
        x = offset + amplitude * sine
        assert frames_of(find_keys({"a": x})) == expected, (offset, amplitude)


# ---------------------------------------------------------------------------
# auto_keys: found keys in a baked motion, merged point times in a hand-keyed one


class _Channel:
    def __init__(self, label, key_frames, curve):
        self.target = type("T", (), {"label": label})()
        self.key_frames = key_frames
        self._curve = np.asarray(curve, dtype=np.float64)

    def evaluate(self, t):
        return np.interp(t, np.arange(len(self._curve)), self._curve)


def test_auto_keys_of_a_baked_motion_are_found_a_koma_or_the_spacing_apart():
    from sakuga_render.keys import auto_keys
    from sakuga_render.timing import SegmentTiming

    n = 97
    walk = np.cumsum(np.random.default_rng(321).normal(0, 1, n))  # keys 6, 8, 10 apart differ
    body = [_Channel("arm", list(range(n)), walk), _Channel("head", [0, 96], np.zeros(n))]
    for koma, spacing in ((3, 6), (8, 6), (2, 10), (6, 6)):
        keys, source, found, merged = auto_keys(None, body, n, SegmentTiming(koma=koma,
                                                                            keys_min_spacing=spacing))
        expected = find_keys({"arm": walk, "head": np.zeros(n)}, min_spacing=max(koma, spacing))
        assert (keys, source, found, merged) == (tuple(k.frame for k in expected), "found",
                                                 tuple(expected), ())
    assert auto_keys(None, body, n, SegmentTiming(koma=8))[0] == (0, 8, 19, 29, 38, 49, 57, 71, 79, 96)
    # 40 keys on 97 frames: not baked, the point times are the keys
    body = [_Channel("arm", list(range(0, 97, 24)) + [7.4], SINE_97)]
    keys, source, found, merged = auto_keys(None, body, n, SegmentTiming(koma=3))
    assert (keys, source, found) == ((0, 7, 24, 48, 72, 96), "keyframes", ())
    assert [m.points for m in merged] == [(0.0,), (7.4,), (24.0,), (48.0,), (72.0,), (96.0,)]


def test_auto_keys_of_a_hand_keyed_motion_use_each_segments_koma():
    from sakuga_render.keys import auto_keys
    from sakuga_render.timing import SegmentTiming

    n = 31
    body = [_Channel("arm", [0, 16, 20, 30], np.linspace(0, 1, n))]

    def keys_of(**timing):
        return auto_keys(None, body, n, SegmentTiming(**timing))[0]

    assert keys_of(koma=3) == (0, 16, 20, 30)
    assert keys_of(koma=3, segments=((16, (("koma", 5),)),)) == (0, 16, 30)   # 20 - 16 < 5
    assert keys_of(koma=5, segments=((16, (("koma", 2),)),)) == (0, 16, 20, 30)
    assert keys_of(koma=5) == (0, 16, 30)
    # an override's frame is a key even without a point there
    assert keys_of(koma=3, segments=((8, (("spacing", "tame"),)),)) == (0, 8, 16, 20, 30)
    # no body channel: the first and last frame
    assert auto_keys(None, [], n, SegmentTiming()) == ((0, 30), "keyframes", (),
                                                       (MergedKey(0, ()), MergedKey(30, ())))


SINE_97 = np.sin(2 * np.pi * np.arange(97) / 48)


@pytest.mark.parametrize("n", range(8))
def test_turning_points_match_the_reference_on_every_curve_of_three_levels(n):
    """Every curve of n frames over the values 0, 1, 2 (ties, plateaus, turns that come back
    exactly h), for h = 0.5, 1 and 2."""
    for values in itertools.product((0.0, 1.0, 2.0), repeat=n):
        x = np.array(values)
        for h in (0.5, 1.0, 2.0):
            assert turning_points(x, h) == ref_turning_points(x, h), (values, h)


@pytest.mark.parametrize("n", range(2, 7))
def test_still_runs_match_the_reference_on_every_curve_of_three_levels(n):
    from sakuga_render.keys import _still_runs

    for values in itertools.product((0.0, 1.0, 2.0), repeat=n):
        x = np.array(values)
        for threshold in (0.0, 0.5, 1.0):
            assert _still_runs(x, threshold) == ref_still_runs(x, threshold), (values, threshold)


def test_turning_points_by_hand():
    # the leg from frame 0 to the first turn must be h long: 0 -> 0.5 is not, 0.5 -> -0.6 is
    assert turning_points(np.array([0.0, 0.5, -0.6, 0.5]), 1.0) == [2]
    assert turning_points(np.array([0.0, -0.5, 0.6, -0.5]), 1.0) == [2]
    # h = 0: a frame that does not go on past the extreme confirms it (a flat start is frame 0)
    assert turning_points(np.array([0.0, 0, -1, 0]), 0.0) == [2]
    assert turning_points(np.array([0.0, 0, 0, 1, 0]), 0.0) == [3]
    assert turning_points(np.array([0.0, 1, 1, 0]), 0.0) == [1]
    assert turning_points(np.array([0.0, 0, 0]), 0.0) == []
    assert turning_points(np.array([]), 1.0) == [] and turning_points(np.array([3.0]), 0.0) == []


def _compositions(n):
    """Every way of cutting n frames into runs (run lengths, in order)."""
    for cuts in itertools.product((False, True), repeat=n - 1):
        lengths, run = [], 1
        for cut in cuts:
            if cut:
                lengths.append(run)
                run = 0
            run += 1
        yield lengths + [run]


@pytest.mark.parametrize("n", range(1, 13))
def test_unstep_matches_the_reference_on_every_cut_into_drawings(n):
    """Every way of cutting n frames into held drawings (ties of the commonest length, runs
    one frame longer than it, exactly half the frames in drawings)."""
    from sakuga_render.keys import unstep

    for lengths in _compositions(n):
        x = np.repeat([(7.0 * r) % 5 for r in range(len(lengths))], lengths)
        span = float(np.ptp(x)) or 1.0
        got = unstep(x, span)
        assert np.array_equal(got, ref_unstep(x, span)), lengths


@pytest.mark.parametrize("min_spacing", [1, 2, 3])
def test_found_keys_match_the_reference_on_every_short_curve_of_three_levels(min_spacing):
    for n in range(3, 7):
        for values in itertools.product((0.0, 1.0, 2.0), repeat=n):
            x = np.array(values)
            got = [(k.frame, k.reason) for k in find_keys({"a": x}, min_spacing=min_spacing)]
            assert got == ref_find_keys({"a": x}, min_spacing), values


@pytest.mark.parametrize("seed", range(3))
def test_found_keys_of_two_channels_on_four_levels_match_the_reference(seed):
    """Two channels keyed on the same frames or next to them: merged reasons, summed scores,
    ties between frames and kinds."""
    rng = np.random.default_rng(3210 + seed)
    for _ in range(150):
        n = int(rng.integers(3, 12))
        curves = {name: rng.integers(0, 4, n).astype(np.float64) for name in ("b", "a")}
        min_spacing = int(rng.integers(1, 5))
        got = [(k.frame, k.reason) for k in find_keys(curves, min_spacing=min_spacing)]
        assert got == ref_find_keys(curves, min_spacing), ({k: v.tolist() for k, v in curves.items()},
                                                            min_spacing)


@pytest.mark.parametrize("seed", range(3))
def test_merged_keys_of_short_shots_on_few_levels_match_the_reference(seed):
    """Short shots keyed on most frames, half-frame point times (rounded to even), curves on a
    few levels (equal bends, points level with a neighbour), fixed keys: ties everywhere."""
    rng = np.random.default_rng(3220 + seed)
    for _ in range(300):
        n = int(rng.integers(1, 10))
        names = ["c%d" % i for i in range(int(rng.integers(1, 4)))]
        times = {name: list(rng.integers(-1, 2 * n + 1, int(rng.integers(0, n + 2))) / 2.0)
                 for name in names}
        curves = {name: rng.integers(0, 3, n).astype(np.float64) for name in names
                  if rng.random() < 0.8}
        koma = int(rng.integers(1, 4))
        fixed = [int(f) for f in rng.integers(-1, n + 1, int(rng.integers(0, 3)))]
        gap = (lambda f, koma=koma: koma) if rng.random() < 0.5 else (lambda f, koma=koma: koma + f % 2)
        got = [(k.frame, k.points) for k in merge_key_times(times, n, gap, curves=curves, fixed=fixed)]
        assert got == ref_merge_key_times(times, n, gap, curves, fixed), (times, n, koma, fixed)


def test_found_keys_are_six_frames_apart_by_default():
    walk = np.cumsum(np.random.default_rng(321).normal(0, 1, 97))
    assert frames_of(find_keys({"arm": walk})) == [0, 7, 16, 22, 29, 38, 49, 57, 71, 79, 86, 96]
    assert frames_of(find_keys({"arm": walk}, min_spacing=5)) != frames_of(find_keys({"arm": walk}))
    assert frames_of(find_keys({"arm": walk}, min_spacing=7)) != frames_of(find_keys({"arm": walk}))


def test_a_curve_with_no_range_to_measure_is_not_measured():
    """A curve whose range is not a positive number (a NaN in it) ranks nothing, like a flat one."""
    t = np.arange(11, dtype=np.float64)
    times = {"a": [0, 4, 10], "b": [0, 5, 10]}
    bent = np.interp(t, [0, 5, 10], [0, 0.95, 1])
    broken = np.interp(t, [0, 4, 10], [0, 0.5, 0])
    broken[7] = np.nan
    assert frames_of(merge_key_times(times, 11, 3, curves={"a": broken, "b": bent})) == [0, 5, 10]


def test_find_keys_takes_curves_of_one_long_length():
    """Curves of the same length are one shot's, however long (a length compared by identity
    would pass only under 257 frames, where Python shares its small integers)."""
    t = np.arange(300)
    a, b = np.sin(2 * np.pi * t / 120), np.cos(2 * np.pi * t / 120)
    keys = find_keys({"a": a, "b": b})
    assert keys[0].frame == 0 and keys[-1].frame == 299
    with pytest.raises(SettingsError) as err:
        find_keys({"a": a, "b": b[:299]})
    assert str(err.value) == "curve 'b' has 299 frames but 'a' has 300"
