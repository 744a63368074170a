"""Key selection from point times (sakuga_render.keys): merging, significance, fixed keys."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sakuga_render.errors import SettingsError
from sakuga_render.keys import MergedKey, merge_key_times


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
