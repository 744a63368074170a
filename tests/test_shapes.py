"""Tests of sakuga_render.shapes: the model's sections 4 (mouth) and 5 (eyes)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sakuga_render.errors import SettingsError
from sakuga_render.face.eyes import (
    Blink,
    blink_open_level,
    eye_koma,
    eye_track,
    find_blinks,
    merge_blinks,
    repaint_eye,
    rest_level,
)
from sakuga_render.face.mouth import find_speech, holds_track, mouth_holds, mouth_track, speech_ranges
from sakuga_render.shapes import Shape, levels, shape_value

from mouthkit import check_layout, check_minimum_hold, check_shapes, runs

PROPS = settings(max_examples=150, deadline=None)

C, M, O = Shape.CLOSED, Shape.MID, Shape.OPEN


def letters(track) -> str:
    """A track as a string: c/m/o per frame, '.' outside blink windows."""
    return "".join(s.value[0] if s is not None else "." for s in track)


# ---------------------------------------------------------------------------
# levels


def test_levels_from_the_motion():
    assert levels(np.array([0.1, 0.3, 0.9, 0.5]), 0.0, 1.0) == pytest.approx((0.1, 0.5, 0.9))
    assert levels(np.array([0.0, 1.0]), 0.0, 1.0, r_mid=0.25) == (0.0, 0.25, 1.0)
    # M_mid = M_min + r_mid (M_max - M_min), not r_mid * M_max
    assert levels(np.array([0.2, 0.6]), 0.0, 1.0)[1] == pytest.approx(0.4)


def test_levels_fall_back_to_the_parameter_range():
    assert levels(np.zeros(10), 0.0, 1.0) == (0.0, 0.5, 1.0)
    assert levels(np.full(10, 0.7), -1.0, 1.0) == (-1.0, 0.0, 1.0)
    assert levels(np.array([0.5, 0.5 + 1e-9]), 0.0, 1.0) == (0.0, 0.5, 1.0)
    assert levels(np.array([]), 0.0, 2.0, r_mid=0.75) == (0.0, 1.5, 2.0)


@pytest.mark.parametrize(
    "args, message",
    [
        ((np.zeros(3), 0.0, 1.0, 0.0), "r_mid must be > 0 and < 1 (got 0.0)"),
        ((np.zeros(3), 0.0, 1.0, 1), "r_mid must be > 0 and < 1 (got 1)"),
        ((np.zeros(3), 0.0, 1.0, 1.5), "r_mid must be > 0 and < 1 (got 1.5)"),
        ((np.zeros(3), 0.0, 1.0, float("nan")), "r_mid must be > 0 and < 1 (got nan)"),
        ((np.zeros(3), 1.0, 1.0, 0.5), "parameter range must have min < max (got min 1.0, max 1.0)"),
        ((np.array([0.0, np.inf]), 0.0, 1.0, 0.5), "values: frame 1 is inf (values must be finite)"),
    ],
)
def test_levels_errors(args, message):
    with pytest.raises(SettingsError) as err:
        levels(*args)
    assert str(err.value) == message


def test_shape_value():
    lv = (0.0, 0.4, 0.8)
    assert [shape_value(s, lv) for s in (C, M, O)] == [0.0, 0.4, 0.8]


# ---------------------------------------------------------------------------
# speech ranges


def test_speech_ranges():
    v = np.array([0, 0, 0.5, 1, 0.2, 0, 0.04, 0.06, 0, 1])
    # 9 only opens (the motion ends there): no up-and-down, so no speech (issue 13)
    assert speech_ranges(v, 0.0, 1.0) == [(2, 4), (7, 7)]
    assert speech_ranges(v, 0.0, 1.0, tolerance=0.1) == [(2, 4)]
    assert speech_ranges(np.zeros(5), 0.0, 1.0) == []
    # a mouth held open is not speech (issue 13; it was [(0, 4)])
    assert speech_ranges(np.ones(5), 0.0, 1.0) == []


def test_speech_range_errors():
    with pytest.raises(SettingsError, match=r"^tolerance must be >= 0 and < 1 \(got 1.0\)$"):
        speech_ranges(np.zeros(3), 0.0, 1.0, tolerance=1.0)
    with pytest.raises(SettingsError, match=r"^high level must be above low level \(low 1.0, high 1.0\)$"):
        speech_ranges(np.zeros(3), 1.0, 1.0)


# ---------------------------------------------------------------------------
# mouth: invariants as properties


@st.composite
def speech(draw):
    n = draw(st.integers(1, 200))
    cuts = sorted(draw(st.sets(st.integers(0, n), max_size=10)))
    # alternate gaps and ranges from the cut points
    bounds = [0] + cuts + [n]
    ranges = [(a, b - 1) for i, (a, b) in enumerate(zip(bounds, bounds[1:])) if i % 2 == 1 and b > a]
    return n, ranges


def holds_of(track, start, end):
    """(first, length, shape) runs of equal shapes inside [start, end]."""
    out = []
    f = start
    while f <= end:
        g = f
        while g + 1 <= end and track[g + 1] == track[f]:
            g += 1
        out.append((f, g - f + 1, track[f]))
        f = g + 1
    return out


@st.composite
def body_starts(draw, n):
    """Body drawing frames: holds of 1 to 6 frames from frame 0."""
    starts, f = [], 0
    while f < n:
        starts.append(f)
        f += draw(st.integers(1, 6))
    return starts


def check_mouth(n, ranges, n_mouth, seed, starts):
    """The mouth track's invariants for one shot (``starts``: the body phase, or None)."""
    body = starts is not None
    track = mouth_track(n, ranges, n_mouth=n_mouth, seed=seed, body_starts=starts)
    assert len(track) == n and set(track) <= {C, M, O}
    holds = mouth_holds(n, ranges, n_mouth, body_starts=starts)
    check_layout(n, ranges, n_mouth, holds, body)
    assert holds_track(n, holds, [track[h.first] for h in holds]) == track
    check_shapes(holds, [track[h.first] for h in holds])
    check_minimum_hold(track, n_mouth)
    if not body:
        # the speech phase: each range's onset is its first frame, or the range continues
        # the hold before it (a pause too short for a new hold)
        for s, _ in ranges:
            assert any(h.first == s for h in holds) or track[s] is not C or \
                any(h.first <= s <= h.last and h.kind == "speech" for h in holds)
    # same seed, same track
    assert mouth_track(n, list(reversed(ranges)), n_mouth=n_mouth, seed=seed,
                       body_starts=starts) == track


@PROPS
@given(speech(), st.integers(1, 5), st.integers(-(2**40), 2**40), st.booleans(), st.data())
def test_mouth_invariants(shot, n_mouth, seed, body, data):
    n, ranges = shot
    check_mouth(n, ranges, n_mouth, seed, data.draw(body_starts(n)) if body else None)


@pytest.mark.parametrize("sample", range(4))
def test_mouth_invariants_on_a_fixed_sample(sample):
    """`test_mouth_invariants` (a slow test) on a fixed sample of short shots, for the fast loop."""
    rng = np.random.default_rng(sample)
    for _ in range(40):
        n = int(rng.integers(1, 70))
        bounds = [0, *sorted({int(c) for c in rng.integers(0, n + 1, int(rng.integers(0, 9)))}), n]
        ranges = [(a, b - 1) for i, (a, b) in enumerate(zip(bounds, bounds[1:]))
                  if i % 2 == 1 and b > a]
        # the body phase: body drawings of 1 to 6 frames from frame 0
        starts = None if rng.random() < 0.4 else \
            [0, *[int(f) for f in np.cumsum(rng.integers(1, 7, n)) if f < n]]
        check_mouth(n, ranges, int(rng.integers(1, 6)), int(rng.integers(-2**40, 2**40)), starts)


def test_touching_ranges_never_repeat_a_shape():
    # issue 13 item 5: cues [[2, 7], [8, 13]] on 3s used to show mid on 5-7 and again on 8-10
    for seed in range(300):
        track = mouth_track(20, [(2, 7), (8, 13)], n_mouth=3, seed=seed)
        assert [r[1] - r[0] + 1 for r in runs(track[2:14])] == [3, 3, 3, 3], (seed, track)


@pytest.mark.parametrize("gap", range(0, 11))
def test_pauses_hold_rest_or_close(gap):
    """Pauses of 0-10 frames on 3s: < 3 held, 3-8 rest on mid (never open), >= 9 closed."""
    for seed in range(40):
        a, b = (2, 10), (11 + gap, 22 + gap)
        track = mouth_track(40, [a, b], n_mouth=3, seed=seed)
        check_minimum_hold(track, 3)
        pause = track[a[1] + 1:b[0]]
        if gap < 3:
            assert len(set(pause)) <= 1 and (not pause or pause[0] == track[a[1]])
        elif gap < 9:
            assert O not in track[a[1] + 2:b[0] - 1], (gap, seed, letters(track))
        else:
            assert set(track[a[1] + 3:b[0] - 1]) == {C}


def test_phrase_end_closes_on_the_grid():
    # 2-11 on 3s: holds 2, 5, 8; the one-frame remainder closes early (frame 11 closed)
    holds = mouth_holds(16, [(2, 11)], 3)
    assert [(h.first, h.last, h.kind) for h in holds] == [
        (2, 4, "speech"), (5, 7, "speech"), (8, 10, "speech"), (11, 15, "closed")]
    # 2-12: a two-frame remainder completes its hold (closes one frame late, at 14)
    holds = mouth_holds(20, [(2, 12)], 3)
    assert [(h.first, h.last) for h in holds][-2:] == [(11, 13), (14, 19)]
    # a range shorter than a hold gets one whole hold
    assert [(h.first, h.last) for h in mouth_holds(10, [(4, 4)], 3)] == [(4, 6), (7, 9)]
    # the shot's end may cut the last hold
    assert [(h.first, h.last) for h in mouth_holds(6, [(4, 5)], 3)] == [(4, 5)]


def test_body_phase_puts_changes_on_the_body_drawings():
    starts = list(range(0, 60, 3))  # the body on 3s from frame 0
    for s in (10, 11, 12):  # onsets off the grid move by one frame
        holds = mouth_holds(60, [(s, s + 20)], 3, body_starts=starts)
        assert all(h.first in starts for h in holds)
        assert abs(holds[0].first - s) <= 1
    # a long body hold: the mouth keeps flapping every koma inside it
    holds = mouth_holds(60, [(0, 30)], 3, body_starts=[0, 3, 6, 18, 21, 24, 27, 30])
    assert [h.first for h in holds][:6] == [0, 3, 6, 9, 12, 15]
    assert [h.first for h in holds][6:9] == [18, 21, 24]


@PROPS
@given(st.integers(0, 2**32), st.integers(0, 2**32), st.integers(1, 4))
def test_mouth_different_seed_different_track(seed_a, seed_b, n_mouth):
    assume(seed_a != seed_b)
    # 100 frames: at least 25 holds, so two seeds agree with probability <= 2**-25
    a = mouth_track(120, [(10, 109)], n_mouth=n_mouth, seed=seed_a)
    b = mouth_track(120, [(10, 109)], n_mouth=n_mouth, seed=seed_b)
    assert a != b


def test_mouth_fixed_seeds_differ():
    assert mouth_track(100, [(0, 99)], seed=0) != mouth_track(100, [(0, 99)], seed=1)


@PROPS
@given(st.integers(0, 2**20), st.integers(1, 4), st.integers(0, 50), st.integers(1, 60), st.data())
def test_mouth_range_is_independent_of_other_ranges(seed, n_mouth, start, length, data):
    n = 300
    r = (100 + start, 100 + start + length - 1)
    alone = mouth_track(n, [r], n_mouth=n_mouth, seed=seed)
    # at least a long pause (3 holds, 12 frames for koma 4) away: shorter pauses carry the
    # no-repeat rule over, so a range there may change this one's picks
    before = data.draw(st.tuples(st.integers(0, 40), st.integers(41, 87)))
    after = data.draw(st.tuples(st.integers(222, 260), st.integers(261, 299)))
    more = mouth_track(n, [after, r, before], n_mouth=n_mouth, seed=seed)
    assert more[r[0] : r[1] + 1] == alone[r[0] : r[1] + 1]


def test_mouth_picks_are_uniform():
    firsts = [mouth_track(3, [(0, 2)], seed=s)[0] for s in range(4000)]
    share_open = firsts.count(O) / len(firsts)
    assert 0.46 < share_open < 0.54 and C not in firsts
    track = mouth_track(30000, [(0, 29999)], n_mouth=1, seed=5)
    pairs = {}
    for a, b in zip(track, track[1:]):
        pairs[(a, b)] = pairs.get((a, b), 0) + 1
    assert set(pairs) == {(a, b) for a in Shape for b in Shape if a != b}
    for a in Shape:
        out = [pairs[(a, b)] for b in Shape if b != a]
        assert abs(out[0] - out[1]) / sum(out) < 0.05


def test_mouth_exact_track_is_stable():
    # blake2b picks: independent of numpy/python versions, so pinned here
    # (before the minimum hold: "ccooommmcccmcc" and "ccooocccmmmccc"; the lone frame 11 now
    # closes with the phrase, on the grid)
    assert letters(mouth_track(14, [(2, 11)], n_mouth=3, seed=0)) == "ccooommmcccccc"
    assert letters(mouth_track(14, [(2, 11)], n_mouth=3, seed=1)) == "ccooocccmmmccc"
    assert letters(mouth_track(8, [(0, 7)], n_mouth=2, seed=0)) == letters(mouth_track(8, [(0, 7)], n_mouth=2))


def test_mouth_no_ranges_is_closed():
    assert mouth_track(5, []) == [C] * 5


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_frames": 101, "ranges": [(95, 110)]}, "speech range 95-110 is outside the shot (frames 0-100)"),
        ({"n_frames": 101, "ranges": [(-1, 10)]}, "speech range -1-10 is outside the shot (frames 0-100)"),
        ({"n_frames": 101, "ranges": [(20, 10)]}, "speech range 20-10 ends before it starts"),
        ({"n_frames": 101, "ranges": [(10, 20), (15, 30)]}, "speech ranges 10-20 and 15-30 overlap"),
        ({"n_frames": 101, "ranges": [(1.5, 3)]}, "speech range 1.5-3 must be whole frame numbers"),
        ({"n_frames": 101, "ranges": [(1, 2, 3)]}, "speech range (1, 2, 3) must be a (first, last) pair of frames"),
        ({"n_frames": 101, "ranges": [], "n_mouth": 0}, "n_mouth must be an integer >= 1 (got 0)"),
        ({"n_frames": 101, "ranges": [], "n_mouth": 1.5}, "n_mouth must be an integer >= 1 (got 1.5)"),
        ({"n_frames": 101, "ranges": [], "seed": 1.5}, "seed must be an integer (got 1.5)"),
        ({"n_frames": 0, "ranges": []}, "n_frames must be an integer >= 1 (got 0)"),
    ],
)
def test_mouth_errors(kwargs, message):
    with pytest.raises(SettingsError) as err:
        mouth_track(**kwargs)
    assert str(err.value) == message


# ---------------------------------------------------------------------------
# eyes: blink detection


def eye_curve(n, blinks):
    """An eye value curve (1 open, 0 closed) from (close_from, closed_from, closed_to, open_at) tuples.

    Frames close_from .. closed_from-1 ramp down, closed_from .. closed_to are 0,
    closed_to+1 .. open_at-1 ramp up, open_at on is 1 again.
    """
    v = np.ones(n)
    for close_from, c0, c1, open_at in blinks:
        down = c0 - close_from
        for k, f in enumerate(range(close_from, c0)):
            v[f] = 1 - (k + 1) / (down + 1)
        v[c0 : c1 + 1] = 0.0
        up = open_at - c1 - 1
        for k, f in enumerate(range(c1 + 1, min(open_at, n))):
            v[f] = (k + 1) / (up + 1)
    return v


def test_eye_koma_eq7():
    assert [eye_koma(t) for t in range(0, 9)] == [1, 1, 1, 1, 2, 2, 3, 3, 3]
    with pytest.raises(SettingsError, match=r"^o_term must be an integer >= 0 \(got -1\)$"):
        eye_koma(-1)


def test_fast_blink_gets_one_frame_mid():
    v = eye_curve(30, [(9, 11, 11, 13)])  # closed on 11 only, open again at 13
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (9, 11, 11, 13)
    assert (b.o_semi, b.o_term, b.n_eye) == (2, 2, 1)
    assert (b.closed_end, b.mid_start, b.mid_end, b.end) == (11, 12, 12, 12)
    assert letters(eye_track(30, [b]))[8:15] == ".oocm.."


def test_medium_blink_gets_two_frame_mid():
    v = eye_curve(30, [(8, 10, 11, 14)])  # closed 10-11, open again at 14
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.o_semi, b.o_term, b.n_eye) == (3, 4, 2)
    assert letters(eye_track(30, [b]))[7:16] == ".ooccmm.."


def test_slow_blink_gets_three_frame_mid():
    v = eye_curve(40, [(8, 11, 14, 20)])  # closed 11-14, open again at 20
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.o_semi, b.o_term, b.n_eye) == (6, 9, 3)
    assert (b.closed_end, b.mid_start, b.mid_end, b.end) == (14, 15, 17, 19)
    assert letters(eye_track(40, [b]))[7:22] == ".oooccccmmmoo.."


def test_fast_and_slow_blink_in_one_motion_differ():
    v = eye_curve(80, [(9, 11, 11, 13), (48, 51, 55, 62)])
    fast, slow = find_blinks(v, 0.0, 1.0)
    assert (fast.n_eye, slow.n_eye) == (1, 3)


def test_short_closed_run_is_extended_to_n_eye():
    # closed one frame, slow opening: n_eye 3, so the closed drawing covers 3 frames
    v = eye_curve(30, [(9, 10, 10, 16)])
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.o_term, b.n_eye, b.closed_end, b.mid_start, b.mid_end, b.end) == (6, 3, 12, 13, 15, 15)
    assert letters(eye_track(30, [b]))[8:17] == ".occcmmm."


def test_blink_thresholds_use_tolerance():
    v = np.array([1, 1, 0.97, 0.5, 0.04, 0.03, 0.5, 0.96, 1, 1])
    (b,) = find_blinks(v, 0.0, 1.0, tolerance=0.05)
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (3, 4, 5, 7)
    # with no tolerance the eye must reach exactly 0 to count as closed
    assert find_blinks(v, 0.0, 1.0, tolerance=0.0) == []


def test_eye_closed_at_frame_zero():
    v = np.array([0, 0, 0, 0.5, 1, 1, 1, 1])
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (0, 0, 2, 4)
    assert (b.o_semi, b.o_term, b.n_eye) == (2, 4, 2)
    assert letters(eye_track(8, [b])) == "cccmm..."


def test_eye_never_reopens():
    v = np.array([1, 1, 1, 0.5, 0, 0, 0, 0])
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (3, 4, 7, 8)
    assert (b.o_semi, b.o_term, b.n_eye) == (1, 4, 2)
    assert (b.closed_end, b.mid_start, b.mid_end, b.end) == (7, 8, 7, 7)  # no room for the mid drawing
    assert letters(eye_track(8, [b])) == "...occcc"


def test_eye_half_opens_and_stays():
    v = np.array([1, 1, 0, 0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    (b,) = find_blinks(v, 0.0, 1.0)
    # issue 13: the eye is open again where it reaches its new (half-open) level and stops
    # there; it was (2, 3, 10, 7, 3): never reopened, and painted wide open to the end
    assert (b.c_start, b.c_end, b.open_frame, b.o_semi, b.n_eye) == (2, 3, 4, 1, 1)
    assert letters(eye_track(10, [b])) == "..ccm....."


def test_mid_clipped_at_shot_end():
    v = np.array([1, 1, 0, 0, 0, 0.5])
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.o_term, b.n_eye, b.closed_end, b.mid_start, b.mid_end, b.end) == (4, 2, 4, 5, 5, 5)
    assert letters(eye_track(6, [b])) == "..cccm"


def test_never_closed_eye_has_no_blinks():
    assert find_blinks(np.ones(20), 0.0, 1.0) == []
    assert find_blinks(np.linspace(1, 0.5, 20), 0.0, 1.0) == []
    assert eye_track(5, []) == [None] * 5


def test_closed_runs_without_reopening_are_one_blink():
    # closed 5-6, half open 7-8, closed 9-10, open at 13
    v = np.array([1, 1, 1, 1, 0.5, 0, 0, 0.5, 0.6, 0, 0, 0.5, 0.5, 1, 1, 1, 1, 1, 1, 1])
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (4, 5, 10, 13)


def test_blinks_whose_windows_would_overlap_are_merged():
    # closed 10-15 (n_eye 3, mid 16-18) but the eye is open only on 16 and closes again from 17
    v = np.ones(40)
    v[10:16] = 0
    v[16] = 1
    v[17] = 0.5
    v[18:21] = 0
    v[21] = 0.5
    blinks = find_blinks(v, 0.0, 1.0)
    assert len(blinks) == 1
    (b,) = blinks
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (10, 10, 20, 22)
    assert re.fullmatch(r"\.*c+m{3}o*\.*", letters(eye_track(40, blinks)))


def test_find_blinks_errors():
    with pytest.raises(SettingsError, match=r"^tolerance must be >= 0 and < 0.5 \(got 0.5\)$"):
        find_blinks(np.ones(3), 0.0, 1.0, tolerance=0.5)
    with pytest.raises(SettingsError, match=r"^high level must be above low level \(low 1.0, high 0.0\)$"):
        find_blinks(np.ones(3), 1.0, 0.0)
    with pytest.raises(SettingsError, match=r"^eye values: frame 2 is nan \(values must be finite\)$"):
        find_blinks(np.array([1, 1, np.nan]), 0.0, 1.0)


# ---------------------------------------------------------------------------
# eyes: left and right in sync


def test_left_right_offset_by_one_frame_share_windows():
    left = eye_curve(60, [(10, 12, 14, 18)])
    right = eye_curve(60, [(11, 13, 15, 19)])
    bl, br = find_blinks(left, 0.0, 1.0), find_blinks(right, 0.0, 1.0)
    assert bl != br
    merged = merge_blinks([bl, br], 60)
    assert merge_blinks([br, bl], 60) == merged
    (b,) = merged
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (10, 12, 15, 19)
    assert (b.n_eye, b.end) == (3, 18)
    assert letters(eye_track(60, merged))[9:21] == ".ooccccmmm.."


def test_merge_keeps_separate_blinks_apart():
    left = find_blinks(eye_curve(80, [(9, 11, 11, 13), (48, 51, 55, 62)]), 0.0, 1.0)
    right = find_blinks(eye_curve(80, [(10, 12, 12, 14), (49, 52, 56, 63)]), 0.0, 1.0)
    merged = merge_blinks([left, right], 80)
    assert [(b.c_start, b.c_end) for b in merged] == [(11, 12), (51, 56)]
    assert merge_blinks([left], 80) == left


def test_merge_blinks_chain_and_growth():
    # a merged blink's longer n_eye may reach the next blink: merged too
    a = Blink.from_runs(10, 10, 10, 12, 60)  # window 10-11
    b = Blink.from_runs(11, 11, 12, 14, 60)  # window 11-13: overlaps a
    c = Blink.from_runs(14, 14, 14, 15, 60)  # window 14-15: after a and b ...
    assert (a.end, b.end, c.closing_start) == (11, 13, 14)
    assert merge_blinks([[a], [b]], 60)[0].end == 14  # ... but a + b has n_eye 2 and reaches 14
    merged = merge_blinks([[a, c], [b]], 60)
    assert len(merged) == 1
    assert (merged[0].c_start, merged[0].c_end, merged[0].open_frame) == (10, 14, 15)


@st.composite
def some_blinks(draw, n=120):
    """Blinks anywhere in an ``n``-frame shot, in any order, overlapping or not."""
    out = []
    for _ in range(draw(st.integers(0, 12))):
        closing = draw(st.integers(0, n - 1))
        c0 = draw(st.integers(closing, min(n - 1, closing + 4)))
        c1 = draw(st.integers(c0, min(n - 1, c0 + 6)))
        out.append(Blink.from_runs(closing, c0, c1, min(n, c1 + 1 + draw(st.integers(0, 8))), n))
    return out


@PROPS
@given(st.lists(some_blinks(), min_size=1, max_size=3), some_blinks())
def test_the_blinks_overlapping_each_shared_window_are_the_pairs_that_overlap(eyes, other):
    """The one-pass overlap lookup (`_overlapping`) against the test of every pair."""
    from sakuga_render.face.eyes import _overlap, _overlapping

    windows = merge_blinks(eyes, 120)
    for blinks in [*eyes, other]:
        assert _overlapping(windows, blinks) == [[b for b in blinks if _overlap(w, b)]
                                                 for w in windows]


@pytest.mark.parametrize("sample", range(3))
def test_the_blinks_overlapping_each_shared_window_on_a_fixed_sample(sample):
    """The slow test above on a fixed sample, for the fast loop."""
    from sakuga_render.face.eyes import _overlap, _overlapping

    rng = np.random.default_rng(sample)
    n = 120

    def blinks():
        out = []
        for _ in range(int(rng.integers(0, 13))):
            closing = int(rng.integers(0, n))
            c0 = int(rng.integers(closing, min(n - 1, closing + 4) + 1))
            c1 = int(rng.integers(c0, min(n - 1, c0 + 6) + 1))
            out.append(Blink.from_runs(closing, c0, c1, min(n, c1 + 1 + int(rng.integers(0, 9))),
                                       n))
        return out
    for _ in range(20):
        eyes = [blinks() for _ in range(int(rng.integers(1, 4)))]
        windows = merge_blinks(eyes, n)
        for channel in [*eyes, blinks()]:
            assert _overlapping(windows, channel) == [[b for b in channel if _overlap(w, b)]
                                                      for w in windows]


# ---------------------------------------------------------------------------
# eyes: the pattern as a property


@st.composite
def eye_motion(draw):
    n = draw(st.integers(5, 160))
    events = []
    f = draw(st.integers(0, 10))
    while True:
        down = draw(st.integers(0, 4))
        closed = draw(st.integers(1, 6))
        up = draw(st.integers(0, 8))
        gap = draw(st.integers(0, 12))
        close_from, c0 = f, f + down
        c1 = c0 + closed - 1
        open_at = c1 + 1 + up
        if c1 >= n:
            break
        events.append((close_from, c0, c1, open_at))
        f = open_at + 1 + gap
        if f >= n:
            break
    return n, events


@PROPS
@given(eye_motion(), st.integers(0, 3))
def test_eye_pattern_invariants(motion, offset):
    n, events = motion
    left = eye_curve(n, events)
    right = np.concatenate([np.ones(offset), left])[:n]  # the other eye, `offset` frames late
    blinks = merge_blinks([find_blinks(left, 0.0, 1.0), find_blinks(right, 0.0, 1.0)], n)
    track = eye_track(n, blinks)
    assert len(track) == n
    for b in blinks:
        window = letters(track[b.closing_start : b.end + 1])
        # open -> closed -> mid -> open, with the mid run exactly n_eye (unless cut by the shot's end)
        m = re.fullmatch(r"(o*)(c+)(m*)(o*)", window)
        assert m, window
        assert len(m.group(1)) == b.c_start - b.closing_start
        assert len(m.group(2)) == b.closed_end - b.c_start + 1
        assert len(m.group(2)) >= min(b.n_eye, n - b.c_start)
        if b.closed_end + b.n_eye <= n - 1:
            assert len(m.group(3)) == b.n_eye
        else:
            assert len(m.group(3)) == n - 1 - b.closed_end
            assert m.group(4) == ""
        assert b.n_eye == eye_koma(b.o_term) == (1 if b.o_term <= 3 else 2 if b.o_term <= 5 else 3)
        assert b.o_term == (b.c_end - b.c_start) + (b.open_frame - b.c_end)
    # every closed frame of either eye is inside some blink window
    for v in (left, right):
        for f in np.flatnonzero(v <= 0.05):
            assert track[f] is C
    # windows are disjoint and ordered
    for a, b in zip(blinks, blinks[1:]):
        assert a.end < b.closing_start
    # outside windows: None
    inside = {f for b in blinks for f in range(b.closing_start, b.end + 1)}
    assert all((track[f] is None) == (f not in inside) for f in range(n))


# ---------------------------------------------------------------------------
# Blink and eye_track validation


def test_blink_from_runs_validation():
    with pytest.raises(SettingsError) as err:
        Blink.from_runs(12, 10, 11, 14, 100)
    assert str(err.value) == (
        "blink frames must satisfy 0 <= closing_start <= c_start <= c_end < open_frame <= n_frames "
        "(got 12, 10, 11, 14, 100)"
    )
    with pytest.raises(SettingsError):
        Blink.from_runs(8, 10, 11, 101, 100)


def test_eye_track_rejects_overlaps_and_outside():
    a = Blink.from_runs(8, 10, 11, 14, 100)
    b = Blink.from_runs(12, 13, 14, 16, 100)
    with pytest.raises(SettingsError) as err:
        eye_track(100, [a, b])
    assert str(err.value) == "blink windows 8-13 and 12-15 overlap; merge them with merge_blinks first"
    with pytest.raises(SettingsError) as err:
        eye_track(12, [a])
    assert str(err.value) == "blink window 8-13 is outside the shot (frames 0-11)"


# ---------------------------------------------------------------------------
# issue 13: speech needs movement, eye levels per blink


def test_held_mouth_is_held_not_speech():
    # opens, holds 20 frames at 1.0, closes: no flapping
    v = np.concatenate([[0, 0.5], np.ones(20), [0.5, 0, 0]])
    speech, held = find_speech(v, 0.0, 1.0)
    assert speech == []
    assert [(r.first, r.last) for r in held] == [(1, 1), (2, 21), (22, 22)]
    assert held[1].rule == "held: the mouth stays open without moving for 20 frames"
    assert held[0].rule == "held: the mouth opens or closes without turning"


def test_talking_then_holding_then_talking_flaps_only_where_it_moves():
    talk = [0.2, 0.9, 0.3, 1.0, 0.2]
    v = np.array([0] + talk + [0.8] * 15 + talk + [0])
    speech, held = find_speech(v, 0.0, 1.0)
    assert [(r.first, r.last) for r in speech] == [(1, 5), (21, 25)]
    assert speech[0].rule == "moves: the mouth turns 4 times"
    assert [(r.first, r.last) for r in held] == [(6, 20)]


def test_rest_level_ignores_a_rare_wide_peak():
    v = np.concatenate([np.ones(40), [1.2] * 5, np.ones(40), [0.0] * 3])
    assert rest_level(v, 0.0, 1.2) == 1.0


def test_wide_eyed_peak_between_blinks_leaves_two_blinks():
    v = np.ones(60)
    v[10:13] = [0.5, 0, 0.5]
    v[25:35] = 1.2  # wide-eyed
    v[45:48] = [0.5, 0, 0.5]
    a, b = find_blinks(v, 0.0, 1.2)
    assert (a.closing_start, a.c_start, a.c_end, a.open_frame) == (10, 11, 11, 13)
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (45, 46, 46, 48)


def test_eye_reopening_lower_is_open_at_its_new_level():
    v = np.concatenate([np.ones(10), [0.5, 0, 0, 0.4], np.full(20, 0.8)])
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.c_start, b.c_end, b.open_frame) == (11, 12, 14)
    assert blink_open_level(v, b, 1.0) == 1.0


def test_repaint_eye_three_values_from_last_open_to_first_open_frame():
    # the eye eases out of 1.0 (0.975 on the last open frame) and back in (0.952)
    v = np.concatenate([np.ones(8), [0.975, 0.6, 0.0, 0.0, 0.5, 0.952], np.ones(10)])
    (b,) = find_blinks(v, 0.0, 1.0)
    assert (b.closing_start, b.c_start, b.c_end, b.open_frame) == (9, 10, 11, 13)
    tau = np.repeat(np.arange(0, 24, 3), 3).astype(float)  # on 3s
    drawing = np.repeat(np.arange(1, 9), 3)
    at_body = np.interp(tau, np.arange(24), v)
    values, shapes = repaint_eye(v, at_body, tau, [b], 0.0, 1.0, 0.5, drawing)
    assert values[8:14].tolist() == [0.975, 0.975, 0.0, 0.0, 0.4875, 0.975]
    assert letters(shapes)[7:15] == ".ooccmo."
    # outside the window: never more closed than the original (the body's holds, most open)
    outside = np.ones(24, dtype=bool)
    outside[8:14] = False
    assert np.all(values[outside] >= v[outside])
