"""sakuga_render.face.eyes function by function against reference implementations.

Each reference below is written from the docstrings and docs/timing-model.md ("Eyes"), in plain
Python loops, not from the code; the tests compare them with the module on generated curves (a
fixed random sample, so the fast loop runs the same cases every time) whose values are multiples
of a power of two, so that a frame exactly at a threshold (``low + t``, ``pre - t``, half open)
is exactly there, and on hand-computed boundaries: the first and last frame, blinks touching the
shot's ends or each other, one-frame shots.
"""

from __future__ import annotations

import numpy as np
import pytest

from sakuga_render.errors import SettingsError
from sakuga_render.face.eyes import (
    BLINK_GAP_FRAMES,
    Blink,
    _walk,
    _walk_back,
    _walk_forward,
    blink_open_level,
    eye_koma,
    eye_track,
    find_blinks,
    merge_blinks,
    repaint_eye,
    rest_level,
)
from sakuga_render.shapes import Shape

O, C, M = Shape.OPEN, Shape.CLOSED, Shape.MID

# ---------------------------------------------------------------------------
# the references


def ref_walk(x, i, step, eps):
    """Follow ``x`` from ``i`` in ``step`` while the next frame is not lower (within eps) and
    one of the next three frames (the next one and two more) is higher than ``x[i] + eps``."""
    n = len(x)
    while 0 <= i + step <= n - 1:
        j = i + step
        ahead = [x[k] for k in (j, j + step, j + 2 * step) if 0 <= k <= n - 1]
        if x[j] >= x[i] - eps and max(ahead) > x[i] + eps:
            i = j
        else:
            break
    return i


def ref_rest(x, low, high):
    upper = [v for v in x if v >= low + (high - low) / 2]
    return float(np.median(upper)) if upper else float(high)


def ref_koma(o_term):
    return 1 if o_term <= 3 else (2 if o_term <= 5 else 3)


def ref_fields(closing_start, c_start, c_end, open_frame, n):
    """Every field of a blink (the Blink docstring, paper eqs. 6 and 7), clipped to the shot."""
    o_semi = open_frame - c_end
    o_term = c_end - c_start + o_semi
    n_eye = ref_koma(o_term)
    closed_end = min(n - 1, max(c_end, c_start + n_eye - 1))
    mid_end = min(n - 1, closed_end + n_eye)
    end = min(n - 1, max(open_frame - 1, mid_end))
    return (closing_start, c_start, c_end, open_frame, o_semi, o_term, n_eye,
            closed_end, closed_end + 1, mid_end, end)


def fields(b):
    return (b.closing_start, b.c_start, b.c_end, b.open_frame, b.o_semi, b.o_term, b.n_eye,
            b.closed_end, b.mid_start, b.mid_end, b.end)


def ref_merge(per_channel, n):
    """Merge overlapping windows pairwise until none overlap (the fixed point), in frame order."""
    items = [ref_fields(b.closing_start, b.c_start, b.c_end, b.open_frame, n)
             for channel in per_channel for b in channel]
    changed = True
    while changed:
        changed = False
        for p in range(len(items)):
            for q in range(p + 1, len(items)):
                a, b = items[p], items[q]
                if a[0] <= b[10] and b[0] <= a[10]:
                    items[p] = ref_fields(min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]),
                                          max(a[3], b[3]), n)
                    del items[q]
                    changed = True
                    break
            if changed:
                break
    return sorted(items)


def ref_track(n, blinks):
    track = [None] * n
    for b in blinks:
        for f in range(n):
            if b.closing_start <= f < b.c_start:
                track[f] = O
            elif b.c_start <= f <= b.closed_end:
                track[f] = C
            elif b.closed_end < f <= b.closed_end + b.n_eye and f <= b.end:
                track[f] = M
            elif b.closed_end + b.n_eye < f <= b.end:
                track[f] = O
    return track


def ref_find(v, low, high, tol):
    """find_blinks from its docstring and docs/timing-model.md ("Detection")."""
    x = [float(a) for a in v]
    n = len(x)
    t = tol * (high - low)
    eps = 1e-9 * (high - low)
    rest = ref_rest(x, low, high)
    closed = [a <= low + t for a in x]
    runs = []
    for f in range(n):
        if closed[f] and (f == 0 or not closed[f - 1]):
            runs.append([f, f])
        elif closed[f]:
            runs[-1][1] = f

    def pre_of(s):
        return None if s == 0 else x[ref_walk(x, s - 1, -1, eps)]

    groups = []
    for s, e in runs:
        if groups:
            gs = groups[-1][0]
            between = x[groups[-1][1] + 1:s]
            pre = pre_of(gs)
            ref = rest if pre is None else min(pre, rest)
            reopens = max(between) >= ref - t
            half_open = sum(1 for a in between if a > low + (ref - low) / 2)
            if not reopens and half_open < BLINK_GAP_FRAMES:
                groups[-1][1] = e
                continue
        groups.append([s, e])
    found = []
    for s, e in groups:
        pre = pre_of(s)
        if pre is None:
            closing_start = s
        else:
            top = ref_walk(x, s - 1, -1, eps)
            closing_start = max(f for f in range(top, s) if x[f] >= pre - t) + 1
        if e == n - 1:
            open_frame = n
        else:
            peak = ref_walk(x, e + 1, 1, eps)
            if pre is not None and peak == n - 1 and x[peak] < pre - t:
                open_frame = n
            else:
                ref = x[peak] if pre is None else min(pre, x[peak])
                open_frame = min(f for f in range(e + 1, peak + 1) if x[f] >= ref - t)
        found.append(Blink.from_runs(closing_start, s, e, open_frame, n))
    return ref_merge([found], n)


def ref_open_level(x, b, high):
    if b.closing_start >= 1:
        return float(x[b.closing_start - 1])
    if b.open_frame <= len(x) - 1:
        eps = 1e-9 * max(1.0, max(abs(a) for a in x))
        return float(x[ref_walk(list(x), b.open_frame, 1, eps)])
    return float(high)


def ref_repaint(smooth, at_body, tau, blinks, low, high, r_mid, drawing):
    """repaint_eye from its docstring and docs/timing-model.md ("The blink pattern", "Around a
    blink")."""
    n = len(smooth)
    values = [float(a) for a in at_body]
    shapes = ref_track(n, blinks)
    level_of_frame = [None] * n  # the open level of the window painting each frame
    for b in sorted(blinks, key=lambda b: b.closing_start):
        level = ref_open_level(smooth, b, high)
        if b.closing_start >= 1 and level_of_frame[b.closing_start - 1] is not None:
            level = level_of_frame[b.closing_start - 1]
        frames = list(range(b.closing_start, b.end + 1))
        if b.closing_start >= 1:
            frames.insert(0, b.closing_start - 1)  # the last open frame
        if b.open_frame > b.mid_end and b.open_frame <= n - 1:
            frames.append(b.open_frame)  # the first open frame
        for f in frames:
            s = shapes[f] if shapes[f] is not None else O
            shapes[f] = s
            values[f] = {C: low, M: low + r_mid * (level - low), O: level}[s]
            level_of_frame[f] = level
    for i in range(n):
        if level_of_frame[i] is None:
            for j in (int(np.floor(tau[i])), int(np.ceil(tau[i]))):
                j = min(max(j, 0), n - 1)
                if level_of_frame[j] is not None:
                    values[i] = level_of_frame[j]
                    break
    if drawing is not None:
        i = 0
        while i < n:
            k = i
            while (k + 1 < n and drawing[k + 1] == drawing[i]
                   and (level_of_frame[k + 1] is None) == (level_of_frame[i] is None)):
                k += 1
            if level_of_frame[i] is None:
                top = max(max(values[i:k + 1]), max(float(a) for a in smooth[i:k + 1]))
                values[i:k + 1] = [top] * (k + 1 - i)
            i = k + 1
    return values, shapes


# ---------------------------------------------------------------------------
# generated inputs


def steps_curve(rng, n, grid, top):
    """A curve of ``n`` frames on the multiples of ``grid`` in [0, top]: runs of one value
    (1-8 frames), so that flat steps, ties and long half-open gaps occur."""
    out = []
    while len(out) < n:
        out += [grid * int(rng.integers(0, round(top / grid) + 1))] * int(rng.integers(1, 9))
    return np.array(out[:n], dtype=np.float64)


def blink_curve(rng, n):
    """An eye at rest (1.0, sometimes 0.75 or a wide 1.25) with eased blinks anywhere, including
    at the first and last frames: quarters, so every threshold is hit exactly."""
    v = np.full(n, float(rng.choice([1.0, 1.0, 0.75])))
    f = int(rng.integers(-2, 6))
    while f < n:
        down = int(rng.integers(0, 4))
        closed = int(rng.integers(1, 6))
        up = int(rng.integers(0, 5))
        level = float(rng.choice([1.0, 1.0, 0.75, 1.25, 0.5]))
        ramp_down = np.linspace(1.0, 0.0, down + 2)[1:-1]
        ramp_up = np.linspace(0.0, level, up + 2)[1:-1]
        seg = np.concatenate([np.round(ramp_down * 4) / 4, np.zeros(closed),
                              np.round(ramp_up * 4) / 4, np.full(int(rng.integers(0, 9)), level)])
        lo, hi = max(f, 0), min(f + len(seg), n)
        if hi > lo:
            v[lo:hi] = seg[lo - f:hi - f]
        f += len(seg) + int(rng.integers(0, 3))
    return v


def curves(seed, count):
    rng = np.random.default_rng(seed)
    for k in range(count):
        n = int(rng.integers(1, 13)) if k % 3 == 0 else int(rng.integers(1, 60))
        if k % 2:
            yield steps_curve(rng, n, 0.25, 1.25)
        else:
            yield blink_curve(rng, n)


# ---------------------------------------------------------------------------
# _walk, _walk_back, _walk_forward


def test_walk_against_the_reference_on_a_grid_of_stepped_curves():
    rng = np.random.default_rng(301)
    for _ in range(1500):
        n = int(rng.integers(1, 10))
        x = rng.integers(0, 4, n).astype(np.float64)
        i = int(rng.integers(0, n))
        eps = float(rng.choice([0.0, 1.0]))
        for step in (1, -1):
            assert _walk(x, i, step > 0, eps) == ref_walk(list(x), i, step, eps), (x, i, step, eps)
        assert _walk_back(x, i, eps) == ref_walk(list(x), i, -1, eps)
        assert _walk_forward(x, i, eps) == ref_walk(list(x), i, 1, eps)


@pytest.mark.parametrize(("x", "i", "step", "expected"), [
    ([0, 1, 2, 3], 0, 1, 3),             # rises to the last frame
    ([3, 2, 1, 0], 3, -1, 0),            # backwards to the first frame
    ([0, 1, 2, 3], 3, -1, 3),            # falls backwards: stays
    ([0, 1, 1, 2], 0, 1, 3),             # a one-frame flat step: crossed
    ([0, 1, 1, 1, 2], 0, 1, 4),          # two flat steps: crossed (the rise is 3 frames on)
    ([0, 1, 1, 1, 1, 2], 0, 1, 1),       # three flat steps: not crossed
    ([2, 1, 1, 0], 3, -1, 0),
    ([2, 1, 1, 1, 0], 4, -1, 0),
    ([2, 1, 1, 1, 1, 0], 5, -1, 4),
    ([0, 1, 0.5, 2], 0, 1, 1),           # a dip is not crossed, even when it rises after
    ([2, 0.5, 1, 0], 3, -1, 2),
    ([1.0], 0, 1, 0),                    # one frame: nowhere to go
    ([1.0], 0, -1, 0),
    ([5, 5], 1, -1, 1),                  # flat to the end
    ([5, 5], 0, 1, 0),
    ([0, 1, 1], 0, 1, 1),                # flat on the last frame: the rise stops before it
    ([1, 1, 0], 2, -1, 1),
])
def test_walk_by_hand(x, i, step, expected):
    x = np.array(x, dtype=np.float64)
    assert _walk(x, i, step > 0, 1e-9) == expected
    assert (_walk_forward if step > 0 else _walk_back)(x, i, 1e-9) == expected


def test_walk_eps_is_the_flat_step():
    x = np.array([0.0, 1.0, 1.5, 1.5, 3.0])
    assert _walk_forward(x, 0, 0.5) == 4   # a rise of exactly eps is flat (crossed: 3.0 ahead)
    assert _walk_forward(x, 0, 0.0) == 4
    x = np.array([0.0, 1.0, 0.5, 0.5, 3.0])
    assert _walk_forward(x, 0, 0.5) == 4   # a fall of exactly eps is flat too
    assert _walk_forward(x, 0, 0.25) == 1  # more than eps: the walk stops


def test_walk_forward_reaches_the_last_frame_of_a_long_shot():
    x = np.linspace(0.0, 1.0, 400)
    assert _walk_forward(x, 0, 1e-9) == 399
    assert _walk_back(x[::-1].copy(), 399, 1e-9) == 0
    assert _walk_forward(x, 398, 1e-9) == 399


# ---------------------------------------------------------------------------
# rest_level, eye_koma


def test_rest_level_against_the_reference():
    rng = np.random.default_rng(302)
    for low, high in ((0.0, 1.0), (-1.0, 3.0), (2.0, 4.0)):
        for _ in range(150):
            n = int(rng.integers(0, 9))
            x = low + (high - low) * rng.integers(0, 9, n) / 8  # eighths: half open is exact
            assert rest_level(x, low, high) == ref_rest(list(x), low, high), (x, low, high)


def test_rest_level_by_hand():
    assert rest_level(np.array([0.5, 0.0, 0.0]), 0.0, 1.0) == 0.5   # exactly half open counts
    assert rest_level(np.array([0.49, 0.0]), 0.0, 1.0) == 1.0       # none: the high level
    assert rest_level(np.array([]), -1.0, 3.0) == 3.0
    assert rest_level(np.array([1.0, 3.0, 2.0, 0.0]), -1.0, 3.0) == 2.0   # odd count: middle
    assert rest_level(np.array([1.0, 3.0, 2.0, 2.5]), -1.0, 3.0) == 2.25  # even: mean of two
    assert rest_level(np.array([[1.0, 0.75], [0.25, 1.0]]), 0.0, 1.0) == 1.0  # flattened
    with pytest.raises(SettingsError, match=r"^high level must be above low level "
                                            r"\(low 1.0, high 1.0\)$"):
        rest_level(np.ones(3), 1.0, 1.0)
    with pytest.raises(SettingsError, match=r"^eye values: frame 1 is inf \(values must be "
                                            r"finite\)$"):
        rest_level(np.array([1.0, np.inf]), 0.0, 1.0)


def test_eye_koma_every_length():
    assert [eye_koma(t) for t in range(0, 30)] == [ref_koma(t) for t in range(0, 30)]
    assert eye_koma(np.int64(4)) == 2
    for bad, shown in ((-1, "-1"), (2.0, "2.0"), (True, "True")):
        with pytest.raises(SettingsError) as err:
            eye_koma(bad)
        assert str(err.value) == f"o_term must be an integer >= 0 (got {shown})"


# ---------------------------------------------------------------------------
# Blink.from_runs


def test_from_runs_every_blink_of_short_shots():
    for n in range(1, 11):
        for cs in range(n):
            for c0 in range(cs, n):
                for c1 in range(c0, n):
                    for op in range(c1 + 1, n + 1):
                        b = Blink.from_runs(cs, c0, c1, op, n)
                        assert fields(b) == ref_fields(cs, c0, c1, op, n)
                        assert b.span == (cs, ref_fields(cs, c0, c1, op, n)[10])
                        assert all(type(v) is int for v in fields(b))


def test_from_runs_takes_numpy_integers():
    b = Blink.from_runs(np.int64(8), np.int32(10), np.int64(11), np.int64(14), np.int64(100))
    assert fields(b) == ref_fields(8, 10, 11, 14, 100)
    assert all(type(v) is int for v in fields(b))


@pytest.mark.parametrize("args", [
    (-1, 0, 0, 1, 5),   # closing before the shot
    (1, 0, 0, 1, 5),    # closing after the closed run's start
    (0, 1, 0, 2, 5),    # the closed run backwards
    (0, 0, 1, 1, 5),    # open on the last closed frame
    (0, 0, 3, 2, 5),    # open before the closed run ends
    (0, 2, 4, 1, 5),    # open before the closed run starts
    (0, 0, 0, 6, 5),    # open past the shot's end + 1
])
def test_from_runs_refuses_each_broken_order(args):
    with pytest.raises(SettingsError) as err:
        Blink.from_runs(*args)
    assert str(err.value) == (
        "blink frames must satisfy 0 <= closing_start <= c_start <= c_end < open_frame <= "
        f"n_frames (got {', '.join(map(str, args))})")


def test_from_runs_refuses_non_integers_and_an_empty_shot():
    with pytest.raises(SettingsError) as err:
        Blink.from_runs(1, 2.5, 3, True, 10)
    assert str(err.value) == "blink frames must be integers (got 1, 2.5, 3, True)"
    with pytest.raises(SettingsError) as err:
        Blink.from_runs("1", 2, 3, 4, 10)
    assert str(err.value) == "blink frames must be integers (got '1', 2, 3, 4)"
    with pytest.raises(SettingsError) as err:
        Blink.from_runs(0, 0, 0, 1, 0)
    assert str(err.value) == "n_frames must be an integer >= 1 (got 0)"
    assert fields(Blink.from_runs(0, 0, 0, 1, 1)) == (0, 0, 0, 1, 1, 1, 1, 0, 1, 0, 0)


# ---------------------------------------------------------------------------
# merge_blinks, eye_track


def random_blinks(rng, n, count):
    out = []
    for _ in range(count):
        cs = int(rng.integers(0, n))
        c0 = int(rng.integers(cs, min(n - 1, cs + 3) + 1))
        c1 = int(rng.integers(c0, min(n - 1, c0 + 5) + 1))
        out.append(Blink.from_runs(cs, c0, c1, min(n, c1 + 1 + int(rng.integers(0, 7))), n))
    return out


def test_merge_blinks_against_the_reference():
    rng = np.random.default_rng(303)
    for _ in range(300):
        n = int(rng.integers(1, 40))
        eyes = [random_blinks(rng, n, int(rng.integers(0, 5))) for _ in range(int(rng.integers(1, 4)))]
        merged = merge_blinks(eyes, n)
        assert [fields(b) for b in merged] == ref_merge(eyes, n), (n, eyes)
        for a, b in zip(merged, merged[1:]):
            assert a.end < b.closing_start


def test_merge_blinks_by_hand():
    a = Blink.from_runs(2, 3, 3, 5, 20)             # window 2-4
    touching = Blink.from_runs(5, 5, 5, 7, 20)      # window 5-6: touches a, stays apart
    overlapping = Blink.from_runs(4, 5, 5, 7, 20)   # window 4-6: overlaps a on frame 4
    assert merge_blinks([[a, touching]], 20) == [a, touching]
    (m,) = merge_blinks([[overlapping], [a]], 20)
    assert fields(m) == ref_fields(2, 3, 5, 7, 20)
    assert merge_blinks([], 20) == [] and merge_blinks([[], []], 20) == []
    # blinks of a longer shot are worked out again in this one (clipped to its end)
    long = Blink.from_runs(6, 7, 8, 9, 100)
    assert (long.mid_end, long.end) == (9, 9)
    (short,) = merge_blinks([[long]], 9)
    assert fields(short) == ref_fields(6, 7, 8, 9, 9)
    assert (short.mid_start, short.mid_end, short.end) == (9, 8, 8)
    (clipped,) = merge_blinks([[Blink.from_runs(5, 6, 7, 10, 100)]], 10)
    assert fields(clipped) == ref_fields(5, 6, 7, 10, 10)
    assert clipped.end == 9
    with pytest.raises(SettingsError) as err:
        merge_blinks([[a, (2, 3)]], 20)
    assert str(err.value) == "merge_blinks needs Blink values (got tuple)"
    with pytest.raises(SettingsError) as err:
        merge_blinks([[a]], 0)
    assert str(err.value) == "n_frames must be an integer >= 1 (got 0)"


def test_eye_track_against_the_reference():
    rng = np.random.default_rng(304)
    for _ in range(300):
        n = int(rng.integers(1, 40))
        blinks = merge_blinks([random_blinks(rng, n, int(rng.integers(0, 6)))], n)
        order = list(rng.permutation(len(blinks)))
        assert eye_track(n, [blinks[k] for k in order]) == ref_track(n, blinks)


def test_eye_track_at_the_shots_ends_and_between_touching_blinks():
    letters = lambda track: "".join(s.value[0] if s else "." for s in track)  # noqa: E731
    assert letters(eye_track(1, [Blink.from_runs(0, 0, 0, 1, 1)])) == "c"
    first = Blink.from_runs(0, 1, 1, 3, 8)       # window 0-2, from the first frame
    second = Blink.from_runs(3, 4, 5, 8, 8)      # window 3-7, touches it and ends the shot
    assert letters(eye_track(8, [second, first])) == "ocmoccmm"
    assert eye_track(8, []) == [None] * 8
    with pytest.raises(SettingsError) as err:
        eye_track(8, [first, Blink.from_runs(2, 3, 5, 8, 8)])
    assert str(err.value) == ("blink windows 0-2 and 2-7 overlap; merge them with merge_blinks "
                              "first")
    wide = Blink.from_runs(3, 4, 5, 9, 9)       # ends on frame 8: one past a 8-frame shot
    assert wide.end == 8
    with pytest.raises(SettingsError) as err:
        eye_track(8, [wide])
    assert str(err.value) == "blink window 3-8 is outside the shot (frames 0-7)"
    assert letters(eye_track(9, [wide])) == "...occmmo"
    before = Blink(-1, 0, 0, 2, 2, 2, 1, 0, 1, 1, 1)  # made by hand, before the shot
    with pytest.raises(SettingsError) as err:
        eye_track(8, [before])
    assert str(err.value) == "blink window -1-1 is outside the shot (frames 0-7)"
    with pytest.raises(SettingsError) as err:
        eye_track(0, [])
    assert str(err.value) == "n_frames must be an integer >= 1 (got 0)"


# ---------------------------------------------------------------------------
# find_blinks


@pytest.mark.parametrize("chunk", range(4))
@pytest.mark.parametrize("tolerance", [0.0, 0.25])
def test_find_blinks_against_the_reference(tolerance, chunk):
    for v in curves(3050 + 10 * chunk + int(tolerance * 4), 100):
        for low, high in ((0.0, 1.0), (0.0, 1.25)):
            got = [fields(b) for b in find_blinks(v, low, high, tolerance)]
            assert got == ref_find(v, low, high, tolerance), (v.tolist(), low, high)


def test_find_blinks_on_scaled_levels():
    """The same curves on a range of 4 from -1: every threshold scales with ``high - low``."""
    for v in curves(307, 150):
        got = [fields(b) for b in find_blinks(v * 4 - 1, -1.0, 4.0, 0.25)]
        assert got == ref_find(v * 4 - 1, -1.0, 4.0, 0.25), v.tolist()


@pytest.mark.parametrize(("v", "expected"), [
    ([0.0], [(0, 0, 0, 1)]),                                   # one closed frame
    ([1.0], []),
    ([0.0, 1.0], [(0, 0, 0, 1)]),                              # closed on the first frame
    ([1.0, 0.0], [(1, 1, 1, 2)]),                              # closed on the last frame
    ([1.0, 0.5, 0.0, 0.0, 0.5, 1.0], [(1, 2, 3, 5)]),
    ([0.5, 0.0, 1.0], [(1, 1, 1, 2)]),                         # the first frame is the top
    ([1.0, 0.0, 0.5], [(1, 1, 1, 3)]),                         # still opening at the end
    ([1.0, 0.0, 0.75], [(1, 1, 1, 2)]),                        # within t of the level: open
    ([0.0, 0.25, 0.5], [(0, 0, 1, 2)]),                        # from 0: open at its top
])
def test_find_blinks_at_the_shots_ends(v, expected):
    got = find_blinks(np.array(v), 0.0, 1.0, 0.25)
    assert [(b.closing_start, b.c_start, b.c_end, b.open_frame) for b in got] == expected
    assert [fields(b) for b in got] == ref_find(v, 0.0, 1.0, 0.25)


def test_find_blinks_the_half_open_gap_of_six_frames():
    # closed, then half open (0.75 > 0.5 but below 1 - t) for 5, 6, 7 frames, closed again
    for gap, count in ((5, 1), (6, 2), (7, 2)):
        v = np.array([1.0] * 8 + [0.0] + [0.75] * gap + [0.0] + [1.0] * 8)
        assert len(find_blinks(v, 0.0, 1.0, 0.2)) == count, gap
    # exactly half open is not more than half open
    v = np.array([1.0] * 8 + [0.0] + [0.5] * 8 + [0.0] + [1.0] * 8)
    assert len(find_blinks(v, 0.0, 1.0, 0.2)) == 1


def test_find_blinks_reopening_to_the_pre_blink_or_the_rest_level():
    # the eye reopens to exactly pre - t between the runs: two blinks; just below: one
    assert len(find_blinks(np.array([1.0, 0.0, 0.75, 0.0, 1.0]), 0.0, 1.0, 0.25)) == 2
    assert len(find_blinks(np.array([1.0, 0.0, 0.5, 0.0, 1.0]), 0.0, 1.0, 0.25)) == 1
    # from frame 0 (no pre-blink level) the rest level decides: rest 0.75 here
    v = np.array([0.0, 0.5, 0.0, 0.75, 0.75, 0.75])
    assert [(b.c_start, b.c_end) for b in find_blinks(v, 0.0, 1.0, 0.2)] == [(0, 2)]
    v = np.array([0.0, 0.5, 0.0, 0.5, 0.5, 0.5])  # rest 0.5: 0.5 >= 0.5 - t
    assert [(b.c_start, b.c_end) for b in find_blinks(v, 0.0, 1.0, 0.2)] == [(0, 0), (2, 2)]


def test_find_blinks_flat_steps_are_within_a_billionth_of_the_range():
    """``eps = 1e-9 * (high - low)``: on a range of 4, a rise of 3e-9 is flat, 6e-9 is not."""
    for d, closing_start in ((3e-9, 2), (6e-9, 1)):
        v = np.array([3.0, 3.0 - d, 1.0, -1.0, -1.0, 3.0, 3.0])
        (b,) = find_blinks(v, -1.0, 3.0, 0.0)
        assert (b.closing_start, b.c_start) == (closing_start, 3), d


def test_find_blinks_errors_and_empty():
    assert find_blinks(np.array([]), 0.0, 1.0) == []
    with pytest.raises(SettingsError) as err:
        find_blinks(np.ones(3), 0.0, 1.0, tolerance=-0.01)
    assert str(err.value) == "tolerance must be >= 0 and < 0.5 (got -0.01)"
    assert find_blinks(np.array([1.0, 0.49, 1.0]), 0.0, 1.0, tolerance=0.49) != []


# ---------------------------------------------------------------------------
# blink_open_level


def test_blink_open_level_against_the_reference():
    rng = np.random.default_rng(308)
    for v in curves(308, 200):
        for b in find_blinks(v, 0.0, 1.25, 0.25) + random_blinks(rng, len(v), 2):
            assert blink_open_level(v, b, 7.0) == ref_open_level(v, b, 7.0)


def test_blink_open_level_by_hand():
    v = np.array([0.25, 0.0, 0.5, 0.75, 0.75, 0.5])
    assert blink_open_level(v, Blink.from_runs(1, 1, 1, 2, 6), 9.0) == 0.25  # frame 0 before it
    assert blink_open_level(v, Blink.from_runs(0, 1, 1, 2, 6), 9.0) == 0.75  # the top after it
    assert blink_open_level(v, Blink.from_runs(0, 1, 1, 6, 6), 9.0) == 9.0   # never reopens
    assert blink_open_level(v, Blink.from_runs(0, 1, 1, 5, 6), 9.0) == 0.5   # on the last frame
    # the flat step's eps is a billionth of the largest |value|, at least of 1
    for top, d, level in ((1.0, 1.5e-9, 1.0 + 1.5e-9), (1.0, 0.5e-9, 1.0),
                          (0.5, 7e-10, 0.5), (-4.0, 3e-9, -4.0), (-4.0, 6e-9, -4.0 + 6e-9)):
        v = np.array([0.0, top, top + d, top + d])
        assert blink_open_level(v, Blink.from_runs(0, 0, 0, 1, 4), 9.0) == level, (top, d)
    with pytest.raises(SettingsError, match=r"^eye values: frame 0 is nan"):
        blink_open_level(np.array([np.nan]), Blink.from_runs(0, 0, 0, 1, 1), 1.0)


# ---------------------------------------------------------------------------
# repaint_eye


def repaint_cases(seed, count):
    rng = np.random.default_rng(seed)
    for v in curves(seed, count):
        n = len(v)
        blinks = find_blinks(v, 0.0, 1.25, 0.25)
        if rng.integers(0, 3) == 0:  # windows found elsewhere (the other eye's, merged)
            blinks = merge_blinks([random_blinks(rng, n, int(rng.integers(0, 4)))], n)
        koma = int(rng.integers(1, 4))
        base = (np.arange(n) // koma) * koma + int(rng.integers(-1, 2))
        tau = np.clip(base + rng.choice([0.0, 0.0, 0.5, -0.5, 1.5], n), -1.5, n + 0.5)
        drawing = np.arange(n) // koma if rng.integers(0, 4) else None
        at_body = np.interp(tau, np.arange(n), v)
        yield v, at_body, tau, blinks, drawing


@pytest.mark.parametrize("chunk", range(2))
@pytest.mark.parametrize(("r_mid", "low"), [(0.5, 0.0), (0.25, 0.25)])
def test_repaint_eye_against_the_reference(r_mid, low, chunk):
    for v, at_body, tau, blinks, drawing in repaint_cases(3090 + 10 * chunk + int(r_mid * 4), 125):
        values, shapes = repaint_eye(v, at_body, tau, blinks, low, 1.25, r_mid, drawing)
        ref_values, ref_shapes = ref_repaint(v, at_body, tau, blinks, low, 1.25, r_mid, drawing)
        assert shapes == ref_shapes, (v.tolist(), tau.tolist(), blinks)
        assert values.tolist() == ref_values, (v.tolist(), tau.tolist(), blinks)


def test_repaint_eye_at_the_shots_ends():
    letters = lambda track: "".join(s.value[0] if s else "." for s in track)  # noqa: E731
    # a blink from the first frame to the last: no open frame before it, none after it
    v = np.array([0.0, 0.0, 0.25, 0.5])
    b = Blink.from_runs(0, 0, 1, 4, 4)
    values, shapes = repaint_eye(v, v, np.arange(4.0), [b], 0.0, 1.0)
    assert letters(shapes) == "ccmm"
    assert values.tolist() == [0.0, 0.0, 0.5, 0.5]  # mid of the high level (never reopens)
    # a blink from frame 0 that reopens: the last frame (outside it) keeps its own value
    v = np.array([0.0, 0.5, 1.0, 1.0, 1.0, 0.75])
    b = Blink.from_runs(0, 0, 0, 2, 6)
    values, shapes = repaint_eye(v, v, np.arange(6.0), [b], 0.0, 1.0)
    assert letters(shapes) == "cmo..."
    assert values.tolist() == [0.0, 0.5, 1.0, 1.0, 1.0, 0.75]
    # two blinks touching: the second takes the first one's open level
    v = np.array([0.75, 0.0, 0.5, 1.0, 0.0, 0.5, 1.0, 1.0])
    first, second = Blink.from_runs(1, 1, 1, 3, 8), Blink.from_runs(4, 4, 4, 6, 8)
    values, shapes = repaint_eye(v, v, np.arange(8.0), [first, second], 0.0, 1.0)
    assert letters(shapes) == "ocmocmo."
    assert values.tolist() == [0.75, 0.0, 0.375, 0.75, 0.0, 0.375, 0.75, 1.0]
    # a one-frame shot
    values, shapes = repaint_eye(np.array([0.0]), np.array([0.0]), np.array([0.0]),
                                 [Blink.from_runs(0, 0, 0, 1, 1)], 0.0, 1.0)
    assert (values.tolist(), letters(shapes)) == ([0.0], "c")


def test_repaint_eye_body_times_outside_the_shot_are_clipped():
    v = np.array([1.0, 0.0, 1.0, 1.0, 0.75, 0.75])
    b = Blink.from_runs(1, 1, 1, 2, 6)   # painted 0-2
    tau = np.array([0.0, 1.0, 2.0, -0.5, 5.5, 6.0])
    at_body = np.array([1.0, 0.0, 1.0, 0.25, 0.25, 0.25])
    values, _ = repaint_eye(v, at_body, tau, [b], 0.0, 1.0)
    # frame 3 looks at frame 0 (painted: its level), 4 and 5 at the last frame (not painted)
    assert values.tolist() == [1.0, 0.0, 0.5, 1.0, 0.25, 0.25]
    b = Blink.from_runs(4, 5, 5, 6, 6)   # painted 3-5, to the last frame
    tau = np.array([-1.0, 6.5, 0.0, 3.0, 4.0, 5.0])
    values, _ = repaint_eye(v, np.full(6, 0.25), tau, [b], 0.0, 1.0)
    assert values.tolist() == [0.25, 1.0, 0.25, 1.0, 1.0, 0.0]
    tau = np.array([0.5, 1.0, 2.0, 3.0, 3.5, 5.0])  # 0.5: the ceiling is painted, 3.5 the floor
    b = Blink.from_runs(2, 2, 2, 3, 6)  # painted 1-3
    values, _ = repaint_eye(np.ones(6), np.full(6, 0.25), tau, [b], 0.0, 1.0)
    assert values.tolist() == [1.0, 1.0, 0.0, 0.5, 1.0, 0.25]


def test_repaint_eye_errors():
    v = np.ones(4)
    b = Blink.from_runs(1, 1, 1, 2, 4)
    for r_mid in (0.0, 1.0):
        with pytest.raises(SettingsError) as err:
            repaint_eye(v, v, np.arange(4.0), [b], 0.0, 1.0, r_mid)
        assert str(err.value) == f"r_mid must be > 0 and < 1 (got {r_mid})"
    with pytest.raises(SettingsError) as err:
        repaint_eye(v, np.array([1.0, np.nan, 1.0, 1.0]), np.arange(4.0), [b], 0.0, 1.0)
    assert str(err.value) == "eye values at body times: frame 1 is nan (values must be finite)"
    with pytest.raises(SettingsError) as err:
        repaint_eye(v, v, np.array([0.0, 1.0, np.inf, 3.0]), [b], 0.0, 1.0)
    assert str(err.value) == "body times: frame 2 is inf (values must be finite)"
    values, _ = repaint_eye(v, v, np.arange(4.0), [b], 0.0, 1.0, 0.999)
    assert values[2] == pytest.approx(0.999)


# ---------------------------------------------------------------------------
# the eyes of a shot: _shared_blinks, plan_eyes, motion_blinks, found_blinks


def test_overlap_counts_a_shared_frame_and_not_touching_windows():
    from sakuga_render.face.eyes import _overlap

    a = Blink.from_runs(2, 3, 3, 5, 20)           # window 2-4
    for cs, expected in ((1, True), (4, True), (5, False)):
        b = Blink.from_runs(cs, cs, cs, cs + 2, 20)  # window cs-(cs+1)
        assert _overlap(a, b) is expected and _overlap(b, a) is expected, cs
    assert _overlap(a, Blink.from_runs(0, 0, 0, 1, 20)) is False  # window 0-1 ends before 2


def ref_shared(own, n):
    """docs/timing-model.md, "Merging across eyes" and "winks"."""
    def overlaps(a, b):
        return a.closing_start <= b.end and b.closing_start <= a.end
    out = []
    for m in merge_blinks(own, n):
        per_eye = [[b for b in blinks if overlaps(m, b)] for blinks in own]
        if any(len(mine) >= 2 for mine in per_eye):
            out += sorted(((b, k) for k, mine in enumerate(per_eye) for b in mine),
                          key=lambda item: (item[0].closing_start, item[0].end, item[1]))
        else:
            out.append((m, None))
    return out


def test_shared_blinks_against_the_reference():
    from sakuga_render.face.eyes import _shared_blinks

    rng = np.random.default_rng(310)
    for _ in range(200):
        n = int(rng.integers(1, 50))
        own = [merge_blinks([random_blinks(rng, n, int(rng.integers(0, 5)))], n)
               for _ in range(int(rng.integers(1, 4)))]
        assert _shared_blinks(own, n) == ref_shared(own, n)


def eye_rig_motion(curves, n, extra_params=()):
    """Parameters and a motion whose channels take exactly the given per-frame values (linear
    keys on every frame); a name mapped to None is an eye parameter the motion leaves alone."""
    from sakuga_render.motion import Channel, Key, Motion, Target
    from sakuga_render.rig import Parameter, Role
    from pathlib import Path

    params = [Parameter(name, 0.0, 1.25, 1.0, Role.EYE_OPEN) for name in curves]
    params += list(extra_params)
    channels = tuple(Channel(Target("parameter", name), tuple(Key(f, float(v[f])) for f in range(n)))
                     for name, v in curves.items() if v is not None)
    return params, Motion("m", Path("m"), n, channels)


def stepped_time_map(n, koma, shift):
    from sakuga_render.timing import TimeMap

    tau = np.clip((np.arange(n) // koma) * koma + shift, 0, n - 1).astype(float)
    drawing = np.arange(n) // koma + 1
    starts = np.r_[True, drawing[1:] != drawing[:-1]]
    keys = (0,) if n == 1 else (0, n - 1)
    return TimeMap(keys, tau, drawing, starts, np.zeros(n, dtype=bool))


def ref_plan(params, motion, settings, tm, added):
    """plan_eyes from its docstring and docs/timing-model.md: which eyes, which blinks each
    repaints, and every channel's values through repaint_eye."""
    from sakuga_render.motion import Target
    from sakuga_render.rig import Role
    from sakuga_render.shapes import levels

    n = motion.n_frames
    eyes = []
    for p in params:
        ch = motion.channel(Target("parameter", p.name))
        if p.role == Role.EYE_OPEN and (ch is not None or added):
            v = ch.evaluate(np.arange(n, dtype=float)) if ch is not None else np.full(n, p.default)
            at_body = ch.evaluate(tm.tau) if ch is not None else v
            eyes.append((p.name, v, at_body, levels(v, p.min, p.max, settings.eyes.r_mid)))
    if not eyes:
        return [], ((), (), ())
    own = [find_blinks(v, lv[0], lv[2], settings.eyes.tolerance) for _, v, _, lv in eyes]
    shared = ref_shared(own, n)

    def overlaps(a, b):
        return a.closing_start <= b.end and b.closing_start <= a.end
    extra = [(b, -1) for b, _ in added if not any(overlaps(b, s) for s, _ in shared)]
    every = sorted(shared + extra, key=lambda item: item[0].closing_start)
    out, takes = [], []
    for k, ((name, v, at_body, lv), mine_own) in enumerate(zip(eyes, own)):
        mine = [b for b, owner in every
                if owner in (k, -1) or (owner is None and any(overlaps(b, o) for o in mine_own))]
        values, shapes = repaint_eye(v, at_body, tm.tau, mine, lv[0], lv[2], settings.eyes.r_mid,
                                     tm.drawing)
        out.append((name, values.tolist(), tuple(shapes), lv))
        takes.append((name, mine))
    reasons = dict((b, r) for b, r in added)
    return out, (tuple(b for b, _ in every),
                 tuple(tuple(name for name, mine in takes if b in mine) for b, _ in every),
                 tuple(reasons[b] if owner == -1 else "motion" for b, owner in every))


def plan_cases(seed, count):
    from sakuga_render.rig import Parameter, Role
    from sakuga_render.shot import EyeSettings, SakugaSettings

    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(2, 40))
        left = blink_curve(rng, n)
        lag = int(rng.integers(0, 4))
        right = np.r_[np.full(lag, left[0]), left][:n] if rng.integers(0, 3) else blink_curve(rng, n)
        if rng.integers(0, 3) == 0:  # closed above the parameter's minimum
            left, right = 0.25 + 0.75 * left, 0.25 + 0.75 * right
        curves = {"EyeL": left, "EyeR": right}
        if rng.integers(0, 3) == 0:
            curves["EyeC"] = None if rng.integers(0, 2) else np.ones(n)  # unanimated / still
        mouth = Parameter("Mouth", 0.0, 1.0, 0.0, Role.MOUTH_OPEN)
        params, motion = eye_rig_motion(curves, n, [mouth])
        added = [(b, str(rng.choice(["dart", "turn"])))
                 for b in merge_blinks([random_blinks(rng, n, int(rng.integers(0, 3)))], n)]
        settings = SakugaSettings(eyes=EyeSettings(r_mid=float(rng.choice([0.5, 0.25])),
                                                   tolerance=float(rng.choice([0.05, 0.25]))))
        tm = stepped_time_map(n, int(rng.integers(1, 4)), int(rng.integers(0, 2)))
        yield params, motion, settings, tm, added


@pytest.mark.parametrize("chunk", range(3))
def test_plan_eyes_against_the_reference(chunk):
    from sakuga_render.face.eyes import plan_eyes

    for params, motion, settings, tm, added in plan_cases(311 + chunk, 25):
        channels, eyes = plan_eyes(params, motion, settings, tm, added=added)
        ref_channels, ref_eyes = ref_plan(params, motion, settings, tm, added)
        assert [(c.target.name, c.values.tolist(), c.shapes, c.levels) for c in channels] == \
            ref_channels
        assert all(c.role == "eye" and c.target.kind == "parameter" for c in channels)
        assert (eyes.blinks, eyes.blink_channels, eyes.reasons) == ref_eyes


def test_plan_eyes_by_hand():
    from sakuga_render.face.eyes import EyePlan, found_blinks, motion_blinks, plan_eyes
    from sakuga_render.motion import Target
    from sakuga_render.rig import Parameter, Role
    from sakuga_render.shot import SakugaSettings
    from sakuga_render.timing import identity_time_map

    n = 12
    left = np.array([1.0, 1.0, 0.5, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    params, motion = eye_rig_motion({"EyeL": left, "EyeStill": None}, n)
    tm = identity_time_map(n)
    (b,) = find_blinks(left, 0.0, 1.0, 0.05)
    channels, eyes = plan_eyes(params, motion, SakugaSettings(), tm)
    assert [c.target.name for c in channels] == ["EyeL"]  # the unanimated eye is left alone
    assert eyes == EyePlan((b,), (("EyeL",),), ("motion",))
    assert channels[0].levels == (0.0, 0.5, 1.0)
    assert channels[0].values.tolist() == [1.0, 1.0, 1.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    # a dart's blink at the start that never reopens: both eyes take part, the unanimated one
    # at its default (its levels: the parameter's range, its open level the highest, 1.25)
    dart = Blink.from_runs(0, 2, 3, n, n)
    open_params, open_motion = eye_rig_motion({"EyeL": np.ones(n), "EyeStill": None}, n)
    channels, eyes = plan_eyes(open_params, open_motion, SakugaSettings(), tm,
                               added=[(dart, "dart")])
    assert [c.target.name for c in channels] == ["EyeL", "EyeStill"]
    assert eyes == EyePlan((dart,), (("EyeL", "EyeStill"),), ("dart",))
    for c in channels:
        assert c.levels == (0.0, 0.625, 1.25)
        assert c.values.tolist() == [1.25, 1.25, 0.0, 0.0, 0.0, 0.625, 0.625, 0.625, 1.25, 1.25,
                                     1.25, 1.25]
    # a dart's blink over the motion's own is the motion's
    channels, eyes = plan_eyes(params, motion, SakugaSettings(), tm, added=[(dart, "dart")])
    assert eyes.reasons == ("motion",) and eyes.blink_channels == (("EyeL",),)
    assert [c.target.name for c in channels] == ["EyeL", "EyeStill"]
    # smooth: the animated eyes keep their curves, no shapes, no blinks
    channels, eyes = plan_eyes(params, motion, SakugaSettings(smooth=True), tm,
                               added=[(dart, "dart")])
    assert [(c.target.name, c.values.tolist(), c.shapes, c.levels) for c in channels] == \
        [("EyeL", left.tolist(), None, (0.0, 0.5, 1.0))]
    assert eyes == EyePlan()
    assert motion_blinks(params, motion, SakugaSettings(smooth=True)) == {}
    assert motion_blinks(params, motion, SakugaSettings()) == {Target("parameter", "EyeL"): [b]}
    assert found_blinks(params, motion, SakugaSettings()) == [b]
    assert found_blinks(params, motion, SakugaSettings(), {}) == []
    other = Blink.from_runs(7, 8, 8, 10, n)
    assert found_blinks(params, motion, SakugaSettings(),
                        {Target("parameter", "EyeL"): [other]}) == [other]
    # the blinks given as found are the ones painted
    channels, eyes = plan_eyes(params, motion, SakugaSettings(), tm,
                               found={Target("parameter", "EyeL"): [other]})
    assert eyes.blinks == (other,)
    # no eye parameter, or none animated and no blink asked for: no eye channels
    mouth = Parameter("Mouth", 0.0, 1.0, 0.0, Role.MOUTH_OPEN)
    _, still_motion = eye_rig_motion({"EyeStill": None}, n)
    assert plan_eyes([mouth], motion, SakugaSettings(), tm, added=[(dart, "dart")]) == \
        ([], EyePlan())
    assert plan_eyes(params, still_motion, SakugaSettings(), tm) == ([], EyePlan())


def test_an_eye_takes_the_shared_blink_it_is_part_of_and_no_other():
    from sakuga_render.face.eyes import plan_eyes
    from sakuga_render.timing import identity_time_map

    n = 20
    left = np.ones(n)
    left[3:5] = 0.0                       # both eyes blink on 3-4 ...
    right = left.copy()
    right[12:14] = 0.0                    # ... and the right eye once more (a wink) on 12-13
    params, motion = eye_rig_motion({"EyeL": left, "EyeR": right}, n)
    channels, eyes = plan_eyes(params, motion, SakugaSettings_default(), identity_time_map(n))
    assert [(b.c_start, b.c_end) for b in eyes.blinks] == [(3, 4), (12, 13)]
    assert eyes.blink_channels == (("EyeL", "EyeR"), ("EyeR",))
    assert channels[0].values[10:16].tolist() == [1.0] * 6
    assert channels[1].values[11:16].tolist() == [1.0, 0.0, 0.0, 0.5, 1.0]


def SakugaSettings_default():
    from sakuga_render.shot import SakugaSettings

    return SakugaSettings()


def test_repaint_eye_a_body_time_between_two_windows_takes_the_earlier_one():
    """Frames 1-5 and 6-10 are painted by two blinks with their own open levels (1.0, 0.75); a
    frame whose body time is 5.5 shows the level of frame 5 (the floor), 6.5 that of frame 6."""
    x = np.ones(14)
    x[6] = 0.75
    a, b = Blink.from_runs(2, 3, 3, 5, 14), Blink.from_runs(7, 8, 8, 10, 14)
    tau = np.arange(14.0)
    tau[12], tau[13] = 5.5, 6.5
    at_body = np.full(14, 0.5)
    kept = at_body.copy()
    values, _ = repaint_eye(x, at_body, tau, [b, a], 0.0, 1.0)
    assert values.tolist() == [0.5, 1.0, 1.0, 0.0, 0.5, 1.0, 0.75, 0.75, 0.0, 0.375, 0.75, 0.5,
                               1.0, 0.75]
    assert np.array_equal(at_body, kept)  # the caller's array is not written to


def test_repaint_eye_blinks_one_frame_apart_keep_their_own_levels():
    """The first blink paints 1-5; the second's last open frame is 6, not painted by it: the
    second takes its own open level (0.75), not the first one's."""
    x = np.ones(14)
    x[6] = 0.75
    a, b = Blink.from_runs(2, 3, 3, 5, 14), Blink.from_runs(7, 8, 8, 10, 14)
    values, _ = repaint_eye(x, x, np.arange(14.0), [a, b], 0.0, 1.0)
    assert values[5:11].tolist() == [1.0, 0.75, 0.75, 0.0, 0.375, 0.75]


def test_repaint_eye_a_drawing_number_shown_again_later_is_another_drawing():
    """The body drawings' frames are runs of one number: drawing 1 shown again after drawing 2
    (a timesheet reusing a drawing) is held on its own frames."""
    x = np.array([1.0, 0.5, 0.25, 0.75, 0.5, 0.5])
    values, _ = repaint_eye(x, x, np.arange(6.0), [], 0.0, 1.0, 0.5, np.array([2, 2, 1, 1, 1, 3]))
    assert values.tolist() == [1.0, 1.0, 0.75, 0.75, 0.75, 0.5]
    values, _ = repaint_eye(x, x, np.arange(6.0), [], 0.0, 1.0, 0.5, np.array([1, 1, 2, 2, 1, 1]))
    assert values.tolist() == [1.0, 1.0, 0.75, 0.75, 0.5, 0.5]
