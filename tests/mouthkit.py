"""Checks of the mouth timing rules shared by the random and the audio-driven mouth tests."""

from __future__ import annotations

from sakuga_render.face.mouth import MouthHold, pause_limits, pause_shape
from sakuga_render.shapes import Shape

C, M, O = Shape.CLOSED, Shape.MID, Shape.OPEN


def runs(track):
    """(first, last, shape) of the runs of equal shapes."""
    out, f = [], 0
    while f < len(track):
        g = f
        while g + 1 < len(track) and track[g + 1] == track[f]:
            g += 1
        out.append((f, g, track[f]))
        f = g + 1
    return out


def check_minimum_hold(track, koma):
    """No shape is shown for fewer than ``koma`` frames unless the shot's edge cuts it."""
    n = len(track)
    for first, last, shape in runs(track):
        if first > 0 and last < n - 1:
            assert last - first + 1 >= koma, (first, last, shape, koma)


def check_layout(n, ranges, koma, holds: list[MouthHold], body: bool):
    """The layout rules of ``mouth_holds``: order, minimum hold, silence closed, speech covered."""
    assert all(0 <= h.first <= h.last <= n - 1 for h in holds)
    for a, b in zip(holds, holds[1:]):
        assert a.last + 1 == b.first  # holds are contiguous from the first onset
    for h in holds:
        if h.last < n - 1:
            assert h.last - h.first + 1 >= koma, (h, koma)
    ranges = sorted(ranges)
    _, long_ = pause_limits(koma)
    speaking = [h for h in holds if h.kind != "closed"]
    covered = set()
    for h in speaking:
        covered.update(range(h.first, h.last + 1))
    tail = 2 * koma - 1 if body else koma - 1  # the body phase may open a frame late too
    # long silences (and the shot's edges) are closed, but for the grid's rounding
    bounds = [(-10**9, -1)] + ranges + [(n + 10**9, n + 10**9)]
    for (_, e0), (s1, _) in zip(bounds, bounds[1:]):
        if e0 >= 0 and s1 < n and s1 - e0 - 1 < long_:
            continue  # a short or medium pause
        start = 0 if e0 < 0 else e0 + 1 + tail
        for f in range(start, min(s1 - 1, n)):
            assert f not in covered, (f, e0, s1)
    # every range is drawn, but for the snapped onset and an early close (< koma frames)
    for s, e in ranges:
        missing = [f for f in range(s, e + 1) if f not in covered]
        assert len(missing) <= koma, (s, e, missing)


def check_shapes(holds: list[MouthHold], shapes):
    """No repeat between consecutive speech holds; onsets open the mouth; pauses rest."""
    previous = C
    for h, shape in zip(holds, shapes):
        if h.kind == "closed":
            assert shape is C
        elif h.kind == "pause":
            assert shape is pause_shape(previous)
        else:
            assert shape is not previous, (h, shape)
            if h.onset:
                assert shape in (M, O)
        previous = shape
