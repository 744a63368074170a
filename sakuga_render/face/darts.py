"""Darts: a face part's pose changes snapped as anime draws them, not slid through inbetweens.

Pure functions over numpy arrays, no I/O. The gaze (`sakuga_render.face.gaze`)
and the brows (`sakuga_render.face.brows`) share these rules
(``docs/timing-model.md``, Gaze and brows):

* **moves** (:func:`find_moves`): the part's channels, each as a fraction of
  its parameter's range, are *still* where no channel changes by more than
  :data:`STILL` from one frame to the next; a run of moving frames is a move,
  cut where any channel turns (a look left and back is two moves) and on
  the keys of a hand-keyed motion (each key is a pose); a move
  whose channels never leave the pose before it by more than the tolerance
  is no move (the pose holds);
* **darts** (:func:`dart_track`): a *quick* move (at most ``quick`` frames in
  the motion) becomes the new pose in one drawing, or two with the
  **cushion** (a drawing :data:`CUSHION_AT` of the way, held a koma, then the
  pose) when the move is at least :data:`CUSHION_MIN` wide, starts from a
  hold (not straight on from the move before) and the next move leaves room;
  a slower move is drawn on the koma (each drawing shows the part where the
  motion has it at the end of the drawing's koma, the last one the pose);
  every drawing is held at least ``koma`` frames (a change waits until the
  drawing before has been held that long), except that the shot's last
  frames may cut one. A move flagged as blinked shows its pose in one
  drawing (the eyes close on it and open on the new look).
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence, Set
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import true_runs
from ..keys import is_baked, turning_points

__all__ = ["STILL", "CUSHION_AT", "CUSHION_MIN", "Move", "Change", "find_moves", "dart_track",
           "normalised", "channel_moves", "part_summary"]

#: A frame-to-frame change of at most this fraction of the range is still.
STILL = 1e-3
#: The cushion drawing sits this far from the old pose towards the new one.
CUSHION_AT = 0.75
#: Darts narrower than this fraction of the range get no cushion (one drawing).
CUSHION_MIN = 0.15


@dataclass(frozen=True)
class Move:
    """One move of a part in the motion: from the pose on ``first`` to the pose on ``last``.

    ``size`` is the largest departure of any channel from the pose on
    ``first``, as a fraction of its parameter's range; ``frames`` how long the
    move takes: ``last - first``, or from key to key where a key of the motion
    falls within the frame after ``first`` and the frame before ``last``.
    """

    first: int
    last: int
    size: float
    frames: float


@dataclass(frozen=True)
class Change:
    """One new drawing of a part: on ``frame``, of kind ``dart`` (the new pose of a quick
    move), ``cushion`` (the drawing before it), ``blink`` (a dart under a blink), ``step``
    (an inbetween of a slow move) or ``pose`` (a slow move's last drawing), for ``move``."""

    frame: int
    kind: str
    move: int


def normalised(curves: Sequence[np.ndarray], ranges: Sequence[tuple[float, float]]) -> np.ndarray:
    """The channels as one ``(channels, frames)`` array, each as a fraction of its range."""
    rows = [(np.asarray(c, dtype=np.float64) - lo) / (hi - lo) for c, (lo, hi) in
            zip(curves, ranges)]
    return np.array(rows, dtype=np.float64).reshape(len(rows), -1)


def channel_moves(curves: Sequence[np.ndarray], ranges: Sequence[tuple[float, float]],
                  key_frames: Sequence[Sequence[float]], n: int, koma: int,
                  tolerance: float) -> list[list[Move]]:
    """The moves of each channel of a part (:func:`find_moves` on its curve as a fraction of
    its range), cut on its own keys when the motion is hand-keyed (not
    `sakuga_render.keys.is_baked`)."""
    baked = is_baked(key_frames, n)
    return [find_moves(normalised([c], [r]), tolerance, () if baked else keys, koma)
            for c, r, keys in zip(curves, ranges, key_frames)]


def find_moves(x: np.ndarray, tolerance: float, keys: Sequence[float] = (),
               min_frames: int = 1) -> list[Move]:
    """The moves of a part whose channels are the rows of ``x`` (fractions of their ranges).

    ``keys``: the motion's key frames (of hand-keyed curves): a move is cut
    on a key inside it too, as each key is a pose of the animator's, where
    both pieces last at least ``min_frames`` (the koma: a shorter piece
    cannot be drawn; keys of two channels a frame apart are one pose).

    >>> x = np.array([[0, 0, 0, .5, 1, 1, 1, 1, .5, 0, 0]], dtype=float)
    >>> [(m.first, m.last) for m in find_moves(x, 0.05)]
    [(2, 4), (7, 9)]
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] < 2:
        return []
    moving = np.abs(np.diff(x, axis=1)).max(axis=0) > STILL  # index t: from frame t to t + 1
    turns: set[int] = set()
    for row in x:
        turns.update(turning_points(row, tolerance))
    key_frames = sorted({int(round(k)) for k in keys})
    moves = []
    for s, e in true_runs(moving):
        bounds = [s] + sorted(t for t in turns if s < t <= e) + [e + 1]
        for k in key_frames:
            i = bisect.bisect_left(bounds, k)
            if 0 < i < len(bounds) and k - bounds[i - 1] >= min_frames \
                    and bounds[i] - k >= min_frames:
                bounds.insert(i, k)
        for a, b in zip(bounds, bounds[1:]):
            size = float(np.abs(x[:, a:b + 1] - x[:, a:a + 1]).max())
            if size > tolerance:
                start = max((k for k in keys if a <= k < a + 1), default=a)
                end = min((k for k in keys if b - 1 < k <= b), default=b)
                moves.append(Move(a, b, size, float(end - start)))
    return moves


def dart_track(values: np.ndarray, moves: Sequence[Move], koma: int, quick: int, cushion: bool,
               *, spans: np.ndarray | None = None, starts: Mapping[int, int] | None = None,
               blinked: Set[int] = frozenset(), lead: int = 0
               ) -> tuple[np.ndarray, list[Change]]:
    """The part's drawings: ``values`` (``(channels, frames)``, the smooth curves) snapped.

    Move ``j`` starts changing on ``starts[j]`` when given, else on the frame
    after its first frame, ``lead`` frames earlier; never before the frame
    ``koma`` after the previous change (nor on frame 0). Moves in
    ``blinked`` show their pose in one drawing. ``sizes``: per move, how wide
    it is for the cushion (default ``Move.size``).

    Returns the per-frame values (same shape) and the changes, in order.

    >>> v = np.array([[0, 0, 0, 0, .5, 1, 1, 1, 1, 1, 1, 1]], dtype=float)
    >>> out, changes = dart_track(v, find_moves(v, 0.05), 3, 12, True)
    >>> out[0].tolist()
    [0.0, 0.0, 0.0, 0.0, 0.75, 0.75, 0.75, 1.0, 1.0, 1.0, 1.0, 1.0]
    >>> [(c.frame, c.kind) for c in changes]
    [(4, 'cushion'), (7, 'dart')]
    """
    values = np.asarray(values, dtype=np.float64)
    n = values.shape[1]
    spans = np.ones(values.shape[0]) if spans is None else np.asarray(spans, dtype=np.float64)
    cur = values[:, 0].copy()
    last = -(10 ** 9)
    out = np.empty_like(values)
    events: list[tuple[int, np.ndarray]] = []
    changes: list[Change] = []

    def natural(j: int) -> int:
        if starts is not None and j in starts:
            return starts[j]
        return moves[j].first + 1 - lead

    for j, mv in enumerate(moves):
        new = values[:, mv.last]
        f = max(natural(j), last + koma, 1)
        steps: list[tuple[int, np.ndarray, str]]
        if mv.frames <= quick:
            wide = mv.size >= CUSHION_MIN
            room = (j + 1 >= len(moves) or natural(j + 1) >= f + 2 * koma) and f + koma < n
            chained = j > 0 and moves[j - 1].last >= mv.first  # no hold since the move before
            if j in blinked:
                steps = [(f, new, "blink")]
            elif cushion and wide and room and not chained:
                steps = [(f, cur + CUSHION_AT * (new - cur), "cushion"), (f + koma, new, "dart")]
            else:
                steps = [(f, new, "dart")]
        else:
            steps = []
            g = f
            while True:
                at = min(g + koma - 1, mv.last)
                steps.append((g, values[:, at], "pose" if at == mv.last else "step"))
                if at == mv.last:
                    break
                g += koma
        for frame, v, kind in steps:
            if frame >= n:
                break
            # a channel that hardly moves keeps its drawing (no change no one could see)
            moved = np.abs(v - cur) > STILL * spans
            if not moved.any():
                continue
            cur = np.where(moved, v, cur)
            events.append((frame, cur))
            changes.append(Change(frame, kind, j))
            last = frame
    out[:] = values[:, :1]
    for frame, v in events:
        out[:, frame:] = v[:, None]
    return out, changes


def part_summary(channels: Sequence[str], moves: Sequence[Sequence[Move]],
                 changes: Sequence[Sequence[Change]]) -> dict[str, Any]:
    """A part's plan summary: per channel its moves and its new drawings."""
    return {"channels": [
        {"name": name,
         "moves": [{"frames": [m.first, m.last], "size": round(m.size, 4),
                    "quick_frames": round(m.frames, 3)} for m in mine],
         "changes": [{"frame": c.frame, "kind": c.kind, "move": c.move} for c in made]}
        for name, mine, made in zip(channels, moves, changes)]}
