"""Where a shot's keys come from: found in a baked motion's curves, or merged from point times.

One rule for our motions, Live2D curves and Spine timelines (`auto_keys`):
a *baked* motion (:func:`is_baked`: sampled per frame by an exporter, or
motion-captured) has keyframe times that mean nothing, so its keys are found
in the sampled curves (:func:`find_keys`: reversals, rests and starts); a
hand-keyed motion's keys are its point times (:func:`merge_key_times`).
`sakuga_render.timing` then times the segments between the keys (holds and
spacing).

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
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sakuga_render.checks import check_count, show, true_runs
from sakuga_render.errors import SettingsError
from sakuga_render.interfaces import MotionSource
from sakuga_render.timing import SegmentTiming

__all__ = [
    "MergedKey",
    "merge_key_times",
    "FoundKey",
    "is_baked",
    "find_keys",
    "turning_points",
    "auto_keys",
    "REST_SPEED",
    "REVERSAL_RETURN",
    "REST_MIN_FRAMES",
    "BAKED_MIN_KEYS",
]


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
    n_frames = check_count("n_frames", n_frames)
    gap_of = min_gap if callable(min_gap) else (lambda _frame, g=min_gap: g)
    last = n_frames - 1
    kept = sorted({0, last} | {int(f) for f in fixed if 0 <= int(f) <= last})

    per_channel = {name: _point_frames(times, last) for name, times in point_times.items()}
    # significance of each candidate frame: has an extreme, its bends (summed), its channels
    channels: Counter[int] = Counter()
    bends: dict[int, list[float]] = {}
    extremes: set[int] = set()
    for name in sorted(per_channel):
        frames = sorted({f for f, _ in per_channel[name]})
        channels.update(frames)
        x = None if curves is None else np.asarray(curves.get(name), dtype=np.float64)
        if x is None or x.ndim != 1 or len(x) != n_frames or not np.ptp(x) > 0:
            continue  # no curve to measure (or a flat one): the channel only counts
        span = float(np.ptp(x))
        for i, f in enumerate(frames):
            prev_f = frames[i - 1] if i > 0 else 0
            next_f = frames[i + 1] if i + 1 < len(frames) else last
            before, after = x[f] - x[prev_f], x[next_f] - x[f]
            # (next_f > prev_f: both are f only when the shot is one frame, and its curve is flat)
            straight = x[prev_f] + (x[next_f] - x[prev_f]) * (f - prev_f) / (next_f - prev_f)
            bends.setdefault(f, []).append(abs(x[f] - straight) / span)
            if before * after < 0:
                extremes.add(f)

    def order(f: int) -> tuple[bool, float, int, int]:
        return (f not in extremes, -sum(bends.get(f, ())), -channels[f], f)

    for f in sorted((f for f in channels if f not in kept), key=order):
        i = bisect.bisect_left(kept, f)
        before, after = kept[i - 1], kept[i]
        if f - before >= gap_of(before) and after - f >= gap_of(f):
            kept.insert(i, f)

    points: dict[int, set[float]] = {k: set() for k in kept}
    for pts in per_channel.values():
        for f, t in pts:
            # the keys at or before and at or after f (f itself when it is a key)
            lo, hi = kept[bisect.bisect_right(kept, f) - 1], kept[bisect.bisect_left(kept, f)]
            key = lo if f - lo <= hi - f else hi
            points[key].add(t)
    return [MergedKey(k, tuple(sorted(points[k]))) for k in kept]


# ---------------------------------------------------------------------------
# baked motions and key finding

#: A channel is baked when it has more than this many keys ...
BAKED_MIN_KEYS = 8


def is_baked(key_frames: Sequence[Sequence[float]], n_frames: int) -> bool:
    """Whether a motion's keyframe times are useless as sakuga keys.

    Rule: the motion is *baked* (sampled per frame by an exporter, or
    motion-captured) when **some** body channel has keys on at least half of
    the shot's frames *and* more than :data:`BAKED_MIN_KEYS` (8) keys. A
    channel's key count is the number of distinct frames ``round(t)`` inside
    ``0 .. n_frames - 1`` among its key times ``t`` (output frames); keys
    outside the shot and non-finite times are not counted. When baked, use
    :func:`find_keys` on the sampled curves instead of the keyframe times.

    Parameters
    ----------
    key_frames : sequence of sequence of float
        Per body channel, its keyframe times in output frames.
    n_frames : int
        Frames in the shot.

    Returns
    -------
    bool

    Examples
    --------
    >>> is_baked([[0, 10, 25], list(range(60))], 60)
    True
    >>> is_baked([[0, 10, 25, 35, 50]], 60)
    False
    """
    n_frames = check_count("n_frames", n_frames)
    for times in key_frames:
        t = np.asarray(list(times), dtype=np.float64)
        t = t[np.isfinite(t)]
        frames = np.unique(np.rint(t))
        count = int(np.count_nonzero((frames >= 0) & (frames <= n_frames - 1)))
        if count > BAKED_MIN_KEYS and 2 * count >= n_frames:
            return True
    return False


@dataclass(frozen=True)
class FoundKey:
    """A key frame proposed by :func:`find_keys`, with why it was chosen.

    Attributes
    ----------
    frame : int
        Output frame.
    reason : str
        ``"start"``, ``"end"``, or one or more of ``"<channel> reverses"``,
        ``"<channel> comes to rest"``, ``"<channel> starts to move"`` joined
        with ``"; "``.
    """

    frame: int
    reason: str


#: A frame is still when the curve moves at most this fraction of the
#: channel's range per frame.
REST_SPEED = 0.005
#: A turn is a reversal when the curve comes back by at least this fraction
#: of the channel's range (hysteresis against noise).
REVERSAL_RETURN = 0.05
#: A rest (hold) must cover at least this many frames.
REST_MIN_FRAMES = 3
#: Half-width (frames) of the central difference used to find still frames.
_SPEED_RADIUS = 2

#: Longest hold (frames) still read as one drawing of a motion already timed on koma.
STEPPED_MAX_KOMA = 8

_REVERSAL, _REST = False, True  # kinds, in order of priority (only their order matters)


def turning_points(x: np.ndarray, h: float) -> list[int]:
    """Frames of the turning points of ``x`` that reverse by at least ``h``.

    Hysteresis (the "zig-zag" filter): a candidate maximum is confirmed once
    the curve has fallen ``h`` below it (and a minimum once it has risen
    ``h``), so wiggles smaller than ``h`` never count. The candidate is the
    first frame reaching the extreme value. The leg from frame 0 to the first
    turn must itself be at least ``h`` long; the unconfirmed last candidate
    and turns at the first/last frame are not reported.
    """
    n = len(x)
    out: list[int] = []
    hi = lo = 0
    direction = 0
    cand = 0
    for i in range(1, n):
        xi = x[i]
        if direction == 0:
            if xi > x[hi]:
                hi = i
            if xi < x[lo]:
                lo = i
            if x[hi] - x[lo] >= h:
                # the first leg is long enough; its end (frame i, the later of
                # hi and lo) is the first candidate turn, its start is dropped
                direction, cand = (1, hi) if hi > lo else (-1, lo)
        elif direction == 1:
            if xi > x[cand]:
                cand = i
            elif x[cand] - xi >= h:
                out.append(cand)
                direction, cand = -1, i
        else:
            if xi < x[cand]:
                cand = i
            elif xi - x[cand] >= h:
                out.append(cand)
                direction, cand = 1, i
    # a confirmed turn is never the last frame; frame 0 only with h = 0 and a flat start
    return [f for f in out if f > 0]


def _still_runs(x: np.ndarray, threshold: float) -> list[tuple[int, int]]:
    """Inclusive frame runs where ``x`` is at rest (see :func:`find_keys`)."""
    n = len(x)
    idx = np.arange(n)
    lo = np.maximum(idx - _SPEED_RADIUS, 0)  # (each bound can only be passed on one side)
    hi = np.minimum(idx + _SPEED_RADIUS, n - 1)
    speed = np.abs(x[hi] - x[lo]) / (hi - lo)
    step = np.abs(np.diff(x))  # step[i] = |x[i+1] - x[i]|
    flat = np.zeros(n, dtype=bool)  # both one-frame steps are small
    flat[1:-1] = (step[:-1] <= threshold) & (step[1:] <= threshold)
    runs: list[tuple[int, int]] = []
    for p, q in true_runs((speed <= threshold) | flat):
        while p > 0 and step[p - 1] <= threshold:
            p -= 1
        while q < n - 1 and step[q] <= threshold:
            q += 1
        if runs and p <= runs[-1][1] + 1:  # (widened, it ends where the run before it does, or later)
            runs[-1] = (runs[-1][0], q)
        else:
            runs.append((p, q))
    return [(p, q) for p, q in runs if q - p + 1 >= REST_MIN_FRAMES]


def unstep(x: np.ndarray, span: float) -> np.ndarray:
    """A channel already timed on 3s or more, as the line through its drawings.

    Runs of equal values (within ``1e-9 * span``) are the channel's drawings.
    When the most common run length ``k`` (the shorter on a tie) is between 3
    and :data:`STEPPED_MAX_KOMA`, and runs of at most ``k`` frames hold at
    least half the frames, the channel is *stepped*: each run of at most ``k``
    frames becomes one point, its value at its first frame, and a longer run
    (a hold longer than a drawing: a rest) two points, at its first and last
    frame; the curve is the straight line through the points (flat after the
    last). Any other channel (smooth, on 1s or 2s) is returned unchanged.

    >>> unstep(np.array([0.0, 0, 0, 3, 3, 3, 6, 6, 6, 9, 9, 9, 9, 9, 9, 9]), 9.0).tolist()
    [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0]
    >>> unstep(np.array([0.0, 0, 1, 1, 2, 2]), 2.0).tolist()  # on 2s: unchanged
    [0.0, 0.0, 1.0, 1.0, 2.0, 2.0]
    """
    n = len(x)
    starts = np.flatnonzero(np.r_[True, np.abs(np.diff(x)) > 1e-9 * span])
    ends = np.r_[starts[1:] - 1, n - 1]
    lengths = ends - starts + 1
    k = int(np.argmax(np.bincount(lengths)))
    if not 3 <= k <= STEPPED_MAX_KOMA or 2 * int(lengths[lengths <= k].sum()) < n:
        return x
    frames, values = [], []
    for p, q in zip(starts.tolist(), ends.tolist()):
        frames.append(p)
        values.append(x[p])
        if q - p + 1 > k:
            frames.append(q)
            values.append(x[p])
    return np.interp(np.arange(n, dtype=np.float64), frames, values)


def _channel_events(x: np.ndarray, min_spacing: int) -> list[tuple[int, bool, str, float]]:
    """Key candidates of one channel: ``(frame, kind, verb, swing)``.

    ``swing`` is the larger of the moves (as a fraction of the channel's
    range) between this candidate and the channel's neighbouring candidates
    (or the first/last frame).
    """
    n = len(x)  # >= 2 (find_keys answers a 1-frame shot itself); with 2 frames no candidate
    span = float(x.max() - x.min())
    if not span > 1e-9 * max(1.0, float(np.abs(x).max())):
        return []  # a constant channel
    x = unstep(x, span)  # a motion already on 3s or more: keys of the motion, not its drawings
    turns = turning_points(x, REVERSAL_RETURN * span)
    used: set[int] = set()
    events: list[tuple[int, bool, str]] = []
    for p, q in _still_runs(x, REST_SPEED * span):
        # turns in (or one frame off, for noise) this still run belong to it
        inside = [t for t in turns if p - 1 <= t <= q + 1 and t not in used]
        used.update(inside)
        if inside and q - p < min_spacing:
            # a short slow turn: one reversal key, at the middle of the frames
            # that reach the turn's extreme value
            t = inside[0]
            ties = [f for f in range(min(p, t), max(q, t) + 1) if abs(x[f] - x[t]) <= 1e-9 * span]
            events.append((ties[(len(ties) - 1) // 2], _REVERSAL, "reverses"))
            continue
        events.append((p, _REST, "comes to rest"))
        events.append((q, _REST, "starts to move"))
    events += [(t, _REVERSAL, "reverses") for t in turns if t not in used]
    # a candidate on the first or last frame (a rest from frame 0, a move until the end) is
    # never a key: those frames are keys already, and a candidate is kept only min_spacing
    # frames from the kept keys on both sides (`find_keys`)
    events.sort()
    frames = [0] + [e[0] for e in events] + [n - 1]
    out = []
    for k, (frame, kind, verb) in enumerate(events, start=1):
        swing = max(abs(x[frame] - x[frames[k - 1]]), abs(x[frames[k + 1]] - x[frame])) / span
        out.append((frame, kind, verb, float(swing)))
    return out


def find_keys(curves: Mapping[str, np.ndarray], min_spacing: int = 6) -> list[FoundKey]:
    """Propose body keys from smooth (or baked) curves.

    Parameters
    ----------
    curves : mapping of str to numpy.ndarray
        Channel name -> its values sampled at integer frames ``0 .. N-1``
        (all the same length ``N >= 1``, finite).
    min_spacing : int
        Minimum distance (frames) between consecutive keys, ``>= 1``.

    Returns
    -------
    list of FoundKey
        Sorted by frame; always starts with ``0`` (``"start"``) and ends with
        ``N - 1`` (``"end"``; one key ``"start; end"`` when ``N == 1``).

    Notes
    -----
    **Candidates, per channel** ``x`` with range ``R = max(x) - min(x)``
    (channels with ``R`` below ``1e-9`` of their magnitude are constant and
    ignored; so are curves of fewer than 3 frames; a channel already held on
    3s or more is first read as the line through its drawings, see
    :func:`unstep`):

    * *still frames*: the central speed ``|x[i+2] - x[i-2]| / 4`` (clipped at
      the ends) is at most ``REST_SPEED * R`` (0.5 % of the range per frame),
      or both one-frame steps ``|x[i] - x[i-1]|`` and ``|x[i+1] - x[i]|`` are;
      each run of still frames is widened while the raw one-frame step stays
      under the same threshold (so a hold starts exactly where the curve
      stops), and runs of fewer than ``REST_MIN_FRAMES`` (3) frames are
      dropped. The smoothing makes a noisy hold one run, and a flat top held
      several frames is one rest, not many extrema;
    * *reversals*: turning points of a zig-zag filter with hysteresis
      ``REVERSAL_RETURN * R`` (5 % of the range): a turn counts only when the
      curve then comes back by at least that much, so noise is no reversal;
    * a still run ``[p, q]`` that contains a reversal and is shorter than
      ``min_spacing`` (``q - p < min_spacing``) is **one** key, ``"<channel>
      reverses"``, at the middle of its frames that reach the extreme value;
      every other still run gives ``"<channel> comes to rest"`` at ``p`` and
      ``"<channel> starts to move"`` at ``q`` (neither at the shot's first or
      last frame); other reversals give ``"<channel> reverses"`` at the
      turning frame.

    **Merging**: candidates of all channels on the same frame become one key;
    its reasons are joined with ``"; "``, reversals first, then by larger
    swing, then by channel name. A candidate's *swing* is the larger of the
    channel's moves to its neighbouring candidates, as a fraction of the
    channel's range; a frame's score is the sum of its candidates' swings.

    **Thinning** (deterministic): frames 0 and ``N - 1`` are always kept.
    The other frames are taken greedily in the order (1) frames with a
    reversal before frames with only rests/starts, (2) larger score first,
    (3) earlier frame first; a frame is kept when it is at least
    ``min_spacing`` frames from every frame kept so far. So consecutive keys
    are ``>= min_spacing`` apart (except ``0`` and ``N - 1`` themselves when
    the shot is shorter than ``min_spacing``).

    Examples
    --------
    >>> t = np.arange(97)
    >>> [k.frame for k in find_keys({"arm.rotation_deg": np.sin(2 * np.pi * t / 48)})]
    [0, 12, 36, 60, 84, 96]
    >>> find_keys({"arm.rotation_deg": np.sin(2 * np.pi * t / 48)})[1].reason
    'arm.rotation_deg reverses'
    """
    min_spacing = check_count("min_spacing", min_spacing)
    if not curves:
        raise SettingsError("find_keys needs at least one curve")
    arrays: dict[str, np.ndarray] = {}
    n = None
    first = None
    for name, values in curves.items():
        x = np.asarray(values, dtype=np.float64)
        if x.ndim != 1:
            raise SettingsError(f"curve {show(name)} must be one-dimensional (got shape {x.shape})")
        if n is None:
            n, first = len(x), name
        elif len(x) != n:
            raise SettingsError(f"curve {show(name)} has {len(x)} frames but {show(first)} has {n}")
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise SettingsError(f"curve {show(name)} has a non-finite value at frame {int(bad[0])}")
        arrays[str(name)] = x
    assert n is not None
    if n == 0:
        raise SettingsError("curves have no frames")
    last = n - 1
    if last == 0:
        return [FoundKey(0, "start; end")]

    by_frame: dict[int, list[tuple[int, float, str, str]]] = {}
    for name in sorted(arrays):
        for frame, kind, verb, swing in _channel_events(arrays[name], min_spacing):
            by_frame.setdefault(frame, []).append((kind, -swing, name, f"{name} {verb}"))

    def priority(frame: int) -> tuple[int, float, int]:
        cands = by_frame[frame]
        kind = min(c[0] for c in cands)
        score = sum(-c[1] for c in cands)
        return (kind, -score, frame)

    kept = [0, last]
    for frame in sorted(by_frame, key=priority):
        i = bisect.bisect_left(kept, frame)
        if frame - kept[i - 1] >= min_spacing and kept[i] - frame >= min_spacing:
            kept.insert(i, frame)

    out = [FoundKey(0, "start")]
    for frame in kept[1:-1]:
        reasons = [c[3] for c in sorted(by_frame[frame])]
        out.append(FoundKey(frame, "; ".join(reasons)))
    out.append(FoundKey(last, "end"))
    return out


def auto_keys(motion: MotionSource, body: list, n_frames: int,
              settings: SegmentTiming
              ) -> tuple[tuple[int, ...], str, tuple[FoundKey, ...], tuple[MergedKey, ...]]:
    """Keys from the motion: found keys (baked), or the merged point times (hand-keyed).

    On ``n``\\ s no segment is shorter than ``n`` (see `merge_key_times`):
    found keys are at least ``max(keys_min_spacing, koma)`` apart, point times
    closer than the koma are merged into one key. Segment overrides keep their
    keys.
    """
    key_frames = [c.key_frames for c in body]
    frames = np.arange(n_frames, dtype=np.float64)
    if body and is_baked(key_frames, n_frames):
        curves = {c.target.label: c.evaluate(frames) for c in body}
        spacing = max(settings.keys_min_spacing, settings.koma)
        found = tuple(find_keys(curves, min_spacing=spacing))
        return tuple(k.frame for k in found), "found", found, ()
    specs = settings.segment_specs()
    koma = settings.default_spec().koma

    def gap(frame: int) -> int:
        spec = specs.get(frame)
        return spec.koma if spec is not None else koma

    curves = {c.target.label: c.evaluate(frames) for c in body}
    merged = tuple(merge_key_times({c.target.label: c.key_frames for c in body}, n_frames, gap,
                                   curves=curves, fixed=specs))
    return tuple(k.frame for k in merged), "keyframes", (), merged
