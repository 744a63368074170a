"""Key selection from keyframe times: one rule for our motions, Live2D curves and Spine timelines.

A hand-keyed motion's keys are its channels' point (keyframe) times, but the
channels of a real motion are rarely keyed on the same frames: a head
keyed at 34 and an arm at 35, or a 30 fps point rounded next to a 24 fps
one. Taken as the union they cut the body into 1- and 2-frame segments, and
"on 3s" is full of short holds. :func:`merge_key_times` merges point times
closer than the koma into one key at the most significant pose, so that on
``n``\\ s no hold is shorter than ``n`` (except the shot's last frame).

Pure functions, no I/O. Frames are 24 fps output frames; point times are
float frames (``t * 24`` for a Live2D point at ``t`` s).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sakuga_render.errors import SettingsError

__all__ = ["MergedKey", "merge_key_times"]


@dataclass(frozen=True)
class MergedKey:
    """A key chosen from point times, and the point times it stands for.

    Attributes
    ----------
    frame : int
        The key's output frame.
    points : tuple of float
        The distinct point times (frames, in order) merged into this key:
        every point whose rounded frame is nearer to this key than to any
        other. Empty for the shot's first or last frame when no channel has a
        point there.
    """

    frame: int
    points: tuple[float, ...]


def _point_frames(times: Iterable[float], last: int) -> list[tuple[int, float]]:
    """``(round(t), t)`` of the finite point times inside the shot, in order."""
    out = []
    for t in times:
        t = float(t)
        if math.isfinite(t) and 0 <= round(t) <= last:
            out.append((int(round(t)), t))
    return sorted(out)


def merge_key_times(
    point_times: Mapping[str, Sequence[float]],
    n_frames: int,
    min_gap: int | Callable[[int], int],
    *,
    curves: Mapping[str, np.ndarray] | None = None,
    fixed: Iterable[int] = (),
) -> list[MergedKey]:
    """The keys of a hand-keyed motion: its point times, merged where closer than ``min_gap``.

    Candidates are the frames ``round(t)`` of every channel's point times
    ``t`` inside the shot. Frames ``0``, ``n_frames - 1`` and the ``fixed``
    frames (e.g. frames with a per-segment override) are always keys. The
    other candidates are taken greedily, the most significant first; one is
    kept when it is at least ``min_gap`` frames after the kept key before it
    and the kept key after it is at least ``min_gap`` frames away (so no
    segment is shorter than ``min_gap`` unless two fixed keys make it so).
    When every candidate is already ``min_gap`` apart, the keys are the
    union of the point frames, unchanged.

    **Significance** of a candidate frame ``f``, from the curves sampled at
    integer frames (``curves``): for each channel with a point at ``f``, how
    far the pose at ``f`` is from the straight line between the channel's
    previous and next point frames (what the key adds to the motion), as a
    fraction of the channel's range; a point where the channel turns (its
    value at ``f`` is above or below both neighbours) is an *extreme*.
    Candidates with an extreme come first, then the larger summed distance,
    then more channels keyed there, then the earlier frame. So of a head
    keyed at 34 and an arm keyed at 35, the key is where a channel turns,
    or else where the pose departs most from a straight inbetween.

    Every point is then assigned to the nearest key (the earlier one on a
    tie), which :attr:`MergedKey.points` reports.

    Parameters
    ----------
    point_times : mapping of str to sequence of float
        Channel name -> its point times in output frames.
    n_frames : int
        Frames in the shot, ``>= 1``.
    min_gap : int or callable
        The shortest segment, in frames (the koma). A callable gets the
        frame a segment starts at and returns the koma of that segment (a
        per-segment override).
    curves : mapping of str to numpy.ndarray, optional
        The channels sampled at frames ``0 .. n_frames - 1``, for the
        significance.
    fixed : iterable of int
        Frames that are keys whatever their distance.

    Returns
    -------
    list of MergedKey
        In frame order, starting at 0 and ending at ``n_frames - 1``.

    Examples
    --------
    A head keyed at 34 and an arm at 35 (and both at 0, 12, 48), on 3s:

    >>> keys = merge_key_times({"head": [0, 12, 34, 48], "arm": [0, 12, 35, 48]}, 49, 3)
    >>> [(k.frame, k.points) for k in keys]
    [(0, (0.0,)), (12, (12.0,)), (34, (34.0, 35.0)), (48, (48.0,))]
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, int) or n_frames < 1:
        raise SettingsError(f"n_frames must be an integer >= 1 (got {n_frames!r})")
    gap_of = min_gap if callable(min_gap) else (lambda _frame, g=min_gap: g)
    last = n_frames - 1
    kept = sorted({0, last} | {int(f) for f in fixed if 0 <= int(f) <= last})

    per_channel = {name: _point_frames(times, last) for name, times in point_times.items()}
    # significance of each candidate frame: (has an extreme, summed swing, channels)
    score: dict[int, list[float]] = {}
    for name in sorted(per_channel):
        frames = sorted({f for f, _ in per_channel[name]})
        x = None if curves is None else np.asarray(curves.get(name), dtype=np.float64)
        span = 0.0 if x is None or x.ndim != 1 or len(x) != n_frames else float(np.ptp(x))
        for i, f in enumerate(frames):
            entry = score.setdefault(f, [0.0, 0.0, 0.0])
            entry[2] += 1.0
            if x is not None and span > 0.0:
                prev_f = frames[i - 1] if i > 0 else 0
                next_f = frames[i + 1] if i + 1 < len(frames) else last
                before, after = x[f] - x[prev_f], x[next_f] - x[f]
                if next_f > prev_f:
                    straight = x[prev_f] + (x[next_f] - x[prev_f]) * (f - prev_f) / (next_f - prev_f)
                    entry[1] += abs(x[f] - straight) / span
                if before * after < 0:
                    entry[0] = 1.0

    def order(f: int) -> tuple[float, float, float, int]:
        extreme, swing, count = score[f]
        return (-extreme, -swing, -count, f)

    for f in sorted((f for f in score if f not in kept), key=order):
        i = bisect.bisect_left(kept, f)
        before, after = kept[i - 1], kept[i]
        if f - before >= gap_of(before) and after - f >= gap_of(f):
            kept.insert(i, f)

    points: dict[int, set[float]] = {k: set() for k in kept}
    for pts in per_channel.values():
        for f, t in pts:
            i = bisect.bisect_left(kept, f)
            if i < len(kept) and kept[i] == f:
                key = f
            else:
                lo, hi = kept[i - 1], kept[i]
                key = lo if f - lo <= hi - f else hi
            points[key].add(t)
    return [MergedKey(k, tuple(sorted(points[k]))) for k in kept]
