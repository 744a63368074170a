"""Mouth and eye repaint: three drawings per feature (口パク) and the blink pattern (瞬き).

Pure functions over numpy arrays and immutable values, no I/O. Frames are
integer output frames (24 fps). The model is the Mouth and Eyes sections of
``docs/timing-model.md``:

* **mouth**: speech ranges are where the smooth mouth value leaves its
  minimum; :func:`mouth_holds` lays out the holds (at least ``n_mouth``
  frames each, phrase ends on the grid, pauses held / resting on mid /
  closed by length, optionally on the body's drawing frames) and
  :func:`mouth_track` shows closed / mid / open in them, never the same shape
  twice in a row, a range starting mid or open; elsewhere the mouth is
  closed (``docs/audio.md``, "Mouth timing");
* **eyes**: every closed run is a blink; the closing frames snap to open,
  the eye stays closed, shows the mid drawing for exactly ``n_eye`` frames
  (``n_eye`` from the blink's speed, paper eq. 7) and opens.

A track is a list of :class:`Shape` per frame; :func:`shape_value` turns a
shape into a parameter value from the :func:`levels`.
"""

from __future__ import annotations

import bisect
import enum
import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import SupportsFloat, TypeGuard

import numpy as np

from sakuga_render import checks
from sakuga_render.checks import is_int, is_real, show
from sakuga_render.errors import SettingsError
from sakuga_render.timing import turning_points

__all__ = [
    "Shape",
    "levels",
    "shape_value",
    "speech_ranges",
    "SpeechRange",
    "find_speech",
    "HELD_MOUTH_FRAMES",
    "mouth_track",
    "MOUTH_PHASES",
    "MouthHold",
    "mouth_holds",
    "pause_limits",
    "pause_shape",
    "holds_track",
    "Blink",
    "eye_koma",
    "find_blinks",
    "rest_level",
    "BLINK_GAP_FRAMES",
    "blink_open_level",
    "repaint_eye",
    "merge_blinks",
    "eye_track",
]


class Shape(str, enum.Enum):
    """The three drawings of a mouth (閉じ口/中口/開き口) or an eye (閉じ目/中目/開き目)."""

    CLOSED = "closed"
    MID = "mid"
    OPEN = "open"


# ---------------------------------------------------------------------------
# helpers





def _finite(value: object) -> TypeGuard[SupportsFloat]:
    return is_real(value) and math.isfinite(float(value))


def _check_count(name: str, value: object, minimum: int = 1) -> int:
    if not is_int(value) or int(value) < minimum:
        raise SettingsError(f"{name} must be an integer >= {minimum} (got {show(value)})")
    return int(value)


def _check_fraction(name: str, value: object, low: float, high: float, *, low_open: bool) -> float:
    """Validate ``low < value < high`` (``low <= value`` when not ``low_open``)."""
    f = float(value) if _finite(value) else math.nan
    if not ((f > low if low_open else f >= low) and f < high):
        left = ">" if low_open else ">="
        raise SettingsError(f"{name} must be {left} {low:g} and < {high:g} (got {show(value)})")
    return f


def _curve(v: object, what: str) -> np.ndarray:
    x = np.asarray(v, dtype=np.float64)
    if x.ndim != 1:
        raise SettingsError(f"{what} must be one-dimensional (got shape {x.shape})")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise SettingsError(f"{what}: frame {int(bad[0])} is {x[bad[0]]} (values must be finite)")
    return x


def _check_levels(low: object, high: object) -> tuple[float, float]:
    if _finite(low) and _finite(high) and float(high) > float(low):
        return float(low), float(high)
    raise SettingsError(f"high level must be above low level (low {show(low)}, high {show(high)})")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as inclusive ``(first, last)`` frame pairs."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2])]


# ---------------------------------------------------------------------------
# levels


def levels(
    values: np.ndarray, param_min: float, param_max: float, r_mid: float = 0.5
) -> tuple[float, float, float]:
    """The three parameter values ``(low, mid, high)`` a feature is repainted with.

    ``low``/``high`` are the minimum and maximum of the motion's values
    (``M_min``/``M_max``, ``E_min``/``E_max``). When the motion does not move
    (``max - min <= 1e-6 * (param_max - param_min)``, or no values) they fall
    back to the parameter's range ``param_min``/``param_max``.
    ``mid = low + r_mid * (high - low)``.

    Parameters
    ----------
    values : numpy.ndarray
        The smooth channel sampled per frame (finite).
    param_min, param_max : float
        The rig parameter's range, ``param_min < param_max``.
    r_mid : float
        Where the mid drawing sits between low and high, ``0 < r_mid < 1``.

    Returns
    -------
    tuple of float
        ``(low, mid, high)`` with ``low < mid < high``.

    Raises
    ------
    SettingsError
        ``r_mid must be > 0 and < 1 (got 1.5)``, or an empty parameter range.

    Examples
    --------
    >>> levels(np.array([0.0, 0.2, 0.8, 0.1]), 0.0, 1.0)
    (0.0, 0.4, 0.8)
    >>> levels(np.zeros(5), 0.0, 1.0, r_mid=0.25)
    (0.0, 0.25, 1.0)
    """
    r_mid = _check_fraction("r_mid", r_mid, 0.0, 1.0, low_open=True)
    pmin, pmax = param_min, param_max
    if not (_finite(pmin) and _finite(pmax) and float(pmax) > float(pmin)):
        raise SettingsError(
            f"parameter range must have min < max (got min {show(pmin)}, max {show(pmax)})"
        )
    pmin, pmax = float(pmin), float(pmax)
    x = _curve(np.ravel(values), "values")
    if x.size == 0 or float(x.max() - x.min()) <= 1e-6 * (pmax - pmin):
        low, high = pmin, pmax
    else:
        low, high = float(x.min()), float(x.max())
    return (low, low + r_mid * (high - low), high)


def shape_value(shape: Shape, level: tuple[float, float, float]) -> float:
    """The parameter value of a shape: closed -> low, mid -> mid, open -> high.

    Examples
    --------
    >>> shape_value(Shape.MID, (0.0, 0.4, 0.8))
    0.4
    """
    low, mid, high = level
    return {Shape.CLOSED: low, Shape.MID: mid, Shape.OPEN: high}[Shape(shape)]


# ---------------------------------------------------------------------------
# mouth


#: A mouth that stays within the tolerance for this many frames (half a second) is held, not
#: talking: a held "ah" or a surprised face keeps its own value.
HELD_MOUTH_FRAMES = 12


@dataclass(frozen=True)
class SpeechRange:
    """A stretch of the mouth channel and why it is (or is not) speech.

    Attributes
    ----------
    first, last : int
        Inclusive frames.
    rule : str
        How the range was classified, e.g. ``"moves: the mouth turns 4 times"``
        for speech, ``"held: the mouth stays open without moving for 30
        frames"`` or ``"held: the mouth opens or closes without turning"``.
    """

    first: int
    last: int
    rule: str


def _held_stretches(x: np.ndarray, first: int, last: int, t: float, min_frames: int
                    ) -> list[tuple[int, int]]:
    """Maximal stretches of at least ``min_frames`` frames inside ``first..last`` whose values
    stay within ``t`` of each other (greedy from the left)."""
    out = []
    i = first
    while i <= last:
        lo = hi = float(x[i])
        j = i
        while j < last and max(hi, x[j + 1]) - min(lo, x[j + 1]) <= t:
            j += 1
            lo, hi = min(lo, float(x[j])), max(hi, float(x[j]))
        if j - i + 1 >= min_frames:
            out.append((i, j))
            i = j + 1
        else:
            i += 1
    return out


def find_speech(
    v: np.ndarray, low: float, high: float, tolerance: float = 0.05,
    held_frames: int = HELD_MOUTH_FRAMES,
) -> tuple[list[SpeechRange], list[SpeechRange]]:
    """Speech (where the mouth flaps) and held mouths, found on the smooth mouth channel.

    Speech needs the mouth to **move**: being away from closed is not
    enough. With ``t = tolerance * (high - low)``:

    1. *open runs*: the maximal runs of frames with ``v - low > t``;
    2. inside a run, a *held* stretch is at least ``held_frames`` frames
       (default 12, half a second) whose values stay within ``t`` of each
       other (a held "ah", a surprised face);
    3. the rest of the run is cut at the held stretches; a piece is speech
       when the mouth *turns* inside it (a peak or a trough that comes back
       by at least ``t``: it goes up and down), otherwise it is held (the
       mouth only opens or closes).

    Parameters
    ----------
    v : numpy.ndarray
        The smooth mouth value per frame.
    low, high : float
        ``M_min`` and ``M_max`` (see :func:`levels`), ``low < high``.
    tolerance : float
        Fraction of the range, ``0 <= tolerance < 1`` (default 5 %).
    held_frames : int
        The shortest held stretch, ``>= 1``.

    Returns
    -------
    (list of SpeechRange, list of SpeechRange)
        The speech ranges and the held ranges (open but not speech), each
        in frame order, each with its rule.

    Examples
    --------
    >>> speech, held = find_speech(np.array([0, .5, 1, .2, 0, 0, 1, 1, 1, 1]), 0.0, 1.0, held_frames=4)
    >>> [(r.first, r.last, r.rule) for r in speech]
    [(1, 3, 'moves: the mouth turns 1 time')]
    >>> [(r.first, r.last) for r in held]
    [(6, 9)]
    """
    low, high = _check_levels(low, high)
    tolerance = _check_fraction("tolerance", tolerance, 0.0, 1.0, low_open=False)
    held_frames = _check_count("held_frames", held_frames)
    x = _curve(v, "mouth values")
    t = tolerance * (high - low)
    turns = np.array(turning_points(x, max(t, 1e-6 * (high - low))), dtype=np.int64)
    speech: list[SpeechRange] = []
    held: list[SpeechRange] = []
    for s, e in _runs(x - low > t):
        stretches = _held_stretches(x, s, e, t, held_frames)
        pieces: list[tuple[int, int]] = []
        start = s
        for p, q in stretches:
            if p > start:
                pieces.append((start, p - 1))
            held.append(SpeechRange(p, q, f"held: the mouth stays open without moving for "
                                          f"{q - p + 1} frames"))
            start = q + 1
        if start <= e:
            pieces.append((start, e))
        for p, q in pieces:
            k = int(np.count_nonzero((turns >= p) & (turns <= q)))
            if k:
                speech.append(SpeechRange(p, q, f"moves: the mouth turns {k} "
                                                f"time{'s' if k != 1 else ''}"))
            else:
                held.append(SpeechRange(p, q, "held: the mouth opens or closes without turning"))
    held.sort(key=lambda r: r.first)
    return speech, held


def speech_ranges(
    v: np.ndarray, low: float, high: float, tolerance: float = 0.05
) -> list[tuple[int, int]]:
    """Frames where the character talks: where the mouth moves up and down.

    The ``(first, last)`` pairs of :func:`find_speech`'s speech ranges: a
    mouth held open (constant, or only opening or closing) is not speech.
    ``v``, ``low``, ``high`` and ``tolerance`` are those of :func:`find_speech`
    (its default ``held_frames``).

    Returns
    -------
    list of (int, int)
        Inclusive ``(first, last)`` frame pairs, in order.

    Examples
    --------
    >>> speech_ranges(np.array([0, 0, .5, 1, .2, 0, 0, .9]), 0.0, 1.0)
    [(2, 4)]
    """
    speech, _ = find_speech(v, low, high, tolerance)
    return [(r.first, r.last) for r in speech]


def _pick(seed: int, range_start: int, hold: int, choices: Sequence[Shape]) -> Shape:
    """A uniform pick among ``choices`` determined by the seed and the hold's place.

    ``blake2b(f"{seed}:{range_start}:{hold}")`` (8-byte digest, big-endian)
    modulo ``len(choices)``; the same on every platform and library version.
    """
    digest = hashlib.blake2b(f"{seed}:{range_start}:{hold}".encode("ascii"), digest_size=8).digest()
    return choices[int.from_bytes(digest, "big") % len(choices)]


def _check_ranges(n_frames: int, ranges: Sequence[tuple[int, int]]) -> list[tuple[int, int]]:
    """Validate speech ranges (inclusive, inside the shot, not overlapping); return them sorted."""
    last = n_frames - 1
    checked: list[tuple[int, int]] = []
    for r in ranges:
        try:
            s, e = r
        except (TypeError, ValueError):
            raise SettingsError(f"speech range {show(r)} must be a (first, last) pair of frames") from None
        if not (is_int(s) and is_int(e)):
            raise SettingsError(f"speech range {show(s)}-{show(e)} must be whole frame numbers")
        s, e = int(s), int(e)
        if e < s:
            raise SettingsError(f"speech range {s}-{e} ends before it starts")
        if s < 0 or e > last:
            raise SettingsError(f"speech range {s}-{e} is outside the shot (frames 0-{last})")
        checked.append((s, e))
    checked.sort()
    for (s0, e0), (s1, e1) in zip(checked, checked[1:]):
        if s1 <= e0:
            raise SettingsError(f"speech ranges {s0}-{e0} and {s1}-{e1} overlap")
    return checked


#: Mouth phases: ``speech`` starts the holds on each range's first frame; ``body`` puts the
#: changes on the body's drawing frames where the minimum hold allows (``mouth.phase``).
MOUTH_PHASES = checks.MOUTH_PHASES


@dataclass(frozen=True)
class MouthHold:
    """One hold of the mouth layout (inclusive frames).

    Attributes
    ----------
    first, last : int
        The frames the hold's drawing is shown on.
    kind : str
        ``"speech"``: a new shape (picked at random or from the loudness);
        ``"pause"``: a medium pause, the mouth relaxes (open -> mid, mid and
        closed stay); ``"closed"``: a long pause or the end of a phrase.
    range_index : int
        The speech range the hold belongs to (a pause or closing: the range
        before it).
    index : int
        The hold's number inside its range (0: the onset); -1 for pauses and closings.
    """

    first: int
    last: int
    kind: str
    range_index: int
    index: int

    @property
    def onset(self) -> bool:
        """True for the first speech hold of a range."""
        return self.kind == "speech" and self.index == 0


def pause_limits(n_mouth: int) -> tuple[int, int]:
    """``(short, long)``: a pause of fewer than ``short`` frames holds the shape, one of at
    least ``long`` frames closes the mouth, between the mouth rests on mid.

    ``short = n_mouth`` (a pause shorter than a hold cannot be drawn) and
    ``long = 3 * n_mouth`` (three holds; 9 frames, 0.375 s, on 3s).

    >>> pause_limits(3)
    (3, 9)
    """
    n_mouth = _check_count("n_mouth", n_mouth)
    return n_mouth, 3 * n_mouth


def mouth_holds(
    n_frames: int,
    ranges: Sequence[tuple[int, int]],
    n_mouth: int = 3,
    *,
    body_starts: Sequence[int] | None = None,
) -> list[MouthHold]:
    """Lay out the mouth's holds over speech ranges: minimum hold, phrase ends, pauses, phase.

    The rules (``docs/audio.md``, "Mouth timing"):

    * **Minimum hold**: every hold lasts at least ``n_mouth`` frames; only the
      shot's first and last frames may cut one (the drawing continues in the
      neighbouring cut). Frames outside the returned holds are closed.
    * **Grid**: a range's first hold starts on its first frame ("speech"
      phase) and the mouth changes every ``n_mouth`` frames after it. With
      ``body_starts`` (the "body" phase) the onset moves to a body drawing
      frame one frame earlier or later when the range's own first frame is
      not one, and each next change is the first body drawing frame from
      ``n_mouth`` to ``2 n_mouth - 1`` frames after the previous change
      (``n_mouth`` frames after it when there is none).
    * **Phrase end** (a range followed by a medium or long pause or by the
      shot's end): the mouth changes on the grid, at whichever grid frame is
      nearer to the frame after the speech, the start of the last hold (the
      speech's last frames join the hold before, so it closes early) or the
      next grid frame (the last hold is completed, so it closes late); a tie
      closes late; a range shorter than a hold gets one whole hold.
    * **Pauses** between ranges, of ``g`` frames (:func:`pause_limits`):
      shorter than a hold, the last shape is held over the pause (its hold
      runs to the next onset; when that would leave it shorter than a hold it
      joins the hold before, or, for a range of one hold, the next onset waits
      until the hold is complete); from a hold to under three holds, a
      ``pause`` hold (the mouth rests: open -> mid) from the phrase end to the
      next onset (if that leaves less than a hold, the phrase closes early,
      else the shape is held); three holds or more, ``closed``.

    Parameters
    ----------
    n_frames : int
        Frames in the shot, ``>= 1``.
    ranges : sequence of (int, int)
        Inclusive speech ranges inside the shot, not overlapping, any order
        (touching ranges are one phrase with a pause of 0 frames).
    n_mouth : int
        The mouth's koma, ``>= 1``.
    body_starts : sequence of int, optional
        The frames where a new body drawing starts (the "body" phase).

    Returns
    -------
    list of MouthHold
        In frame order, not overlapping, inside the shot.

    Examples
    --------
    Speech on frames 2-11 on 3s: holds 2-4, 5-7, 8-11 (the one-frame remainder
    joins the hold before), closed from 12:

    >>> [(h.first, h.last, h.kind) for h in mouth_holds(16, [(2, 11)], 3)]
    [(2, 4, 'speech'), (5, 7, 'speech'), (8, 10, 'speech'), (11, 15, 'closed')]
    """
    n_frames = _check_count("n_frames", n_frames)
    koma = _check_count("n_mouth", n_mouth)
    checked = _check_ranges(n_frames, ranges)
    short, long_ = pause_limits(koma)
    starts: list[int] | None = None
    if body_starts is not None:
        starts = sorted({int(f) for f in body_starts if 0 <= int(f) < n_frames})
    start_set = set(starts or ())

    def next_change(c: int) -> int:
        want = c + koma
        if starts is None:
            return want
        i = bisect.bisect_left(starts, want)
        if i < len(starts) and starts[i] <= c + 2 * koma - 1:
            return starts[i]
        return want

    def onset(s: int, earliest: int) -> int:
        t = max(s, earliest)
        if starts is None or t in start_set:
            return t
        for cand in (t - 1, t + 1):
            if cand >= earliest and cand in start_set:
                return cand
        return t

    events: list[tuple[int, str, int, int]] = []  # (frame, kind, range index, hold index)
    for k, (s, e) in enumerate(checked):
        nxt = checked[k + 1][0] if k + 1 < len(checked) else None
        gap = nxt - e - 1 if nxt is not None else None
        free = onset(s, 0)  # where this range's onset goes when nothing is in the way
        index = 0
        if events:
            if (onset(s, events[-1][0] + koma) > free and events[-1][1] == "speech"
                    and events[-1][3] > 0 and onset(s, events[-2][0] + koma) <= free):
                events.pop()  # the hold before runs to the onset (it would be too short)
            if onset(s, events[-1][0] + koma) > free and events[-1][1] == "speech":
                index = 1  # no room for an onset: this range continues the hold before
        if index == 0:
            events.append((onset(s, events[-1][0] + koma if events else 0), "speech", k, 0))
        while next_change(events[-1][0]) <= e:
            events.append((next_change(events[-1][0]), "speech", k, index or 1))
            index = (index or 1) + 1
        if gap is not None and gap < short:
            continue  # a short pause: the last shape is held until the next onset
        c = events[-1][0]
        late = next_change(c)
        early = c if events[-1][1] == "speech" and events[-1][3] > 0 else None
        end = early if early is not None and (e + 1 - early) < (late - (e + 1)) else late
        kind = "pause" if gap is not None and gap < long_ else "closed"
        if kind == "pause" and nxt is not None:
            free_next = onset(nxt, 0)
            if onset(nxt, end + koma) > free_next:
                if end == late and early is not None and onset(nxt, early + koma) <= free_next:
                    end = early
                else:
                    continue  # no room for a rest: hold the shape over the pause
        if end == early:
            events.pop()
        events.append((end, kind, k, -1))

    holds: list[MouthHold] = []
    for j, (first, kind, k, i) in enumerate(events):
        if first >= n_frames:
            break
        stop = events[j + 1][0] if j + 1 < len(events) else n_frames
        last = min(stop, n_frames) - 1
        holds.append(MouthHold(first, last, kind, k, i))
    return holds


def pause_shape(previous: Shape) -> Shape:
    """The shape of a medium pause: the mouth rests, open -> mid; mid and closed stay.

    >>> [pause_shape(s).value for s in Shape]
    ['closed', 'mid', 'mid']
    """
    return Shape.MID if previous is Shape.OPEN else Shape(previous)


def holds_track(n_frames: int, holds: Sequence[MouthHold], shapes: Sequence[Shape]) -> list[Shape]:
    """One shape per frame from holds and their shapes (closed outside the holds)."""
    track = [Shape.CLOSED] * n_frames
    for h, shape in zip(holds, shapes):
        track[h.first:h.last + 1] = [shape] * (h.last - h.first + 1)
    return track


def mouth_track(
    n_frames: int,
    ranges: Sequence[tuple[int, int]],
    n_mouth: int = 3,
    seed: int = 0,
    *,
    body_starts: Sequence[int] | None = None,
) -> list[Shape]:
    """The mouth drawing of every frame: random closed/mid/open holds inside speech.

    The holds are laid out by :func:`mouth_holds` (minimum hold of ``n_mouth``
    frames, phrase ends on the grid, the pause rule, and with ``body_starts``
    the body phase). Speech hold ``h`` of range ``(s, e)`` shows a shape drawn
    uniformly from the allowed ones, by ``blake2b(f"{seed}:{s}:{h}")`` (see
    ``_pick``; allowed shapes in the order closed, mid, open): never the
    previous hold's shape, and an onset (a range's first hold) is mid or open.
    The previous shape is carried over short and medium pauses (so touching
    ranges never show the same shape twice in a row); a medium pause shows
    :func:`pause_shape`, a long one closes the mouth. The track is
    reproducible across platforms and library versions, and a range after a
    long pause does not depend on the ranges before it. Frames outside every
    hold are closed.

    Parameters
    ----------
    n_frames : int
        Frames in the shot, ``>= 1``.
    ranges : sequence of (int, int)
        Inclusive speech ranges inside ``0 .. n_frames - 1``, not overlapping
        (any order).
    n_mouth : int
        Frames per mouth drawing, ``>= 1`` (default 3: on 3s).
    seed : int
        Random seed.
    body_starts : sequence of int, optional
        The body's drawing frames: phase the mouth with the body.

    Returns
    -------
    list of Shape
        One shape per frame.

    Raises
    ------
    SettingsError
        For ``n_mouth < 1``, a non-integer seed, or a range that is reversed,
        outside the shot or overlaps another, e.g. ``speech range 95-110 is
        outside the shot (frames 0-100)``.

    Examples
    --------
    Speech on frames 2-11, on 3s (the one-frame remainder closes early, on the grid):

    >>> [s.value[0] for s in mouth_track(14, [(2, 11)], n_mouth=3)]
    ['c', 'c', 'o', 'o', 'o', 'm', 'm', 'm', 'c', 'c', 'c', 'c', 'c', 'c']
    """
    n_frames = _check_count("n_frames", n_frames)
    n_mouth = _check_count("n_mouth", n_mouth)
    if not is_int(seed):
        raise SettingsError(f"seed must be an integer (got {show(seed)})")
    seed = int(seed)
    checked = _check_ranges(n_frames, ranges)
    holds = mouth_holds(n_frames, checked, n_mouth, body_starts=body_starts)
    shapes: list[Shape] = []
    previous = Shape.CLOSED
    for h in holds:
        if h.kind == "closed":
            shape = Shape.CLOSED
        elif h.kind == "pause":
            shape = pause_shape(previous)
        else:
            banned = {previous, Shape.CLOSED} if h.onset else {previous}
            shape = _pick(seed, checked[h.range_index][0], h.index,
                          [sh for sh in Shape if sh not in banned])
        shapes.append(shape)
        previous = shape
    return holds_track(n_frames, holds, shapes)


# ---------------------------------------------------------------------------
# eyes


def eye_koma(o_term: int) -> int:
    """The eye's koma ``n_eye`` from the blink length ``O_term`` (paper eq. 7).

    ``1`` if ``O_term <= 3``, ``2`` if ``3 < O_term <= 5``, else ``3``: fast
    blinks get a one-frame mid drawing, slow ones a longer one.

    Examples
    --------
    >>> [eye_koma(t) for t in (1, 3, 4, 5, 6, 20)]
    [1, 1, 2, 2, 3, 3]
    """
    o_term = _check_count("o_term", o_term, minimum=0)
    return 1 if o_term <= 3 else 2 if o_term <= 5 else 3


@dataclass(frozen=True)
class Blink:
    """One blink and the frame windows it is repainted with (inclusive frames).

    Build one with :meth:`Blink.from_runs`, which derives every field after
    ``open_frame``.

    Attributes
    ----------
    closing_start : int
        First frame of the closing: the frame after the last open frame
        before ``c_start`` (``c_start`` itself when there is none, i.e. no
        closing frames).
    c_start, c_end : int
        The closed run ``[C_start, C_end]``.
    open_frame : int
        First frame at or after ``c_end + 1`` where the eye is open again
        (``n_frames`` when it never reopens).
    o_semi : int
        ``open_frame - c_end``: frames from the last closed frame until the
        eye is open again (the opening ``c_end+1 .. open_frame - 1`` plus
        the open frame itself).
    o_term : int
        ``(c_end - c_start) + o_semi`` (paper eq. 6).
    n_eye : int
        :func:`eye_koma` of ``o_term`` (paper eq. 7).
    closed_end : int
        Last frame of the closed drawing: ``max(c_end, c_start + n_eye - 1)``,
        clipped to the shot.
    mid_start, mid_end : int
        The mid drawing: the ``n_eye`` frames right after ``closed_end``,
        clipped to the shot (empty, ``mid_start > mid_end``, when the closed
        drawing reaches the last frame).
    end : int
        Last frame of the blink window, ``max(open_frame - 1, mid_end)``;
        after ``mid_end`` the eye is open until ``end``.
    """

    closing_start: int
    c_start: int
    c_end: int
    open_frame: int
    o_semi: int
    o_term: int
    n_eye: int
    closed_end: int
    mid_start: int
    mid_end: int
    end: int

    @classmethod
    def from_runs(cls, closing_start: int, c_start: int, c_end: int, open_frame: int, n_frames: int) -> Blink:
        """Derive a blink's windows from its closing, closed run and reopening.

        Parameters
        ----------
        closing_start, c_start, c_end, open_frame : int
            As in the class attributes; ``0 <= closing_start <= c_start <=
            c_end < open_frame <= n_frames``.
        n_frames : int
            Frames in the shot (windows are clipped to ``n_frames - 1``).

        Examples
        --------
        A blink closed on frames 10-11 that is open again on frame 14:

        >>> b = Blink.from_runs(8, 10, 11, 14, 100)
        >>> (b.o_term, b.n_eye, b.closed_end, b.mid_start, b.mid_end, b.end)
        (4, 2, 11, 12, 13, 13)
        """
        n_frames = _check_count("n_frames", n_frames)
        values = (closing_start, c_start, c_end, open_frame)
        if not all(is_int(v) for v in values):
            raise SettingsError(f"blink frames must be integers (got {', '.join(map(show, values))})")
        closing_start, c_start, c_end, open_frame = (int(v) for v in values)
        if not 0 <= closing_start <= c_start <= c_end < open_frame <= n_frames:
            raise SettingsError(
                f"blink frames must satisfy 0 <= closing_start <= c_start <= c_end < open_frame <= "
                f"n_frames (got {closing_start}, {c_start}, {c_end}, {open_frame}, {n_frames})"
            )
        last = n_frames - 1
        o_semi = open_frame - c_end
        o_term = (c_end - c_start) + o_semi
        n_eye = eye_koma(o_term)
        closed_end = min(max(c_end, c_start + n_eye - 1), last)
        mid_start = closed_end + 1
        mid_end = min(closed_end + n_eye, last)
        end = min(max(open_frame - 1, mid_end), last)
        return cls(
            closing_start, c_start, c_end, open_frame, o_semi, o_term, n_eye,
            closed_end, mid_start, mid_end, end,
        )

    @property
    def span(self) -> tuple[int, int]:
        """The blink window ``(closing_start, end)``, inclusive."""
        return (self.closing_start, self.end)


#: Two closed runs are two blinks when the eye between them is more than half open for at
#: least this many frames (a quarter second), even if it does not reopen fully.
BLINK_GAP_FRAMES = 6


#: Frames a walk along a blink's closing or opening looks ahead over a flat step.
_WALK_LOOKAHEAD = 3


def _walk(x: np.ndarray, i: int, step: int, eps: float) -> int:
    """From frame ``i`` follow the curve in direction ``step`` (+1 or -1) while it rises.

    A flat step (equal within ``eps``) is crossed when the curve rises again
    within :data:`_WALK_LOOKAHEAD` frames (an eased opening that pauses).
    Returns the frame where the rise stops.
    """
    n = len(x)
    while 0 <= i + step < n:
        nxt = x[i + step]
        if nxt > x[i] + eps:
            i += step
            continue
        ahead = x[i + 2 * step: i + step * (_WALK_LOOKAHEAD + 1): step] if step > 0 else \
            x[max(i - _WALK_LOOKAHEAD, 0): max(i - 1, 0)][::-1]
        if nxt >= x[i] - eps and ahead.size and ahead.max() > x[i] + eps:
            i += step
            continue
        break
    return i


def _walk_back(x: np.ndarray, i: int, eps: float) -> int:
    """From frame ``i`` go back while the curve keeps rising backwards (it was descending
    towards ``i``); the frame where that stops, the top of the descent."""
    return _walk(x, i, -1, eps)


def _walk_forward(x: np.ndarray, i: int, eps: float) -> int:
    """From frame ``i`` go forward while the curve keeps rising; the top of the rise."""
    return _walk(x, i, 1, eps)


def rest_level(v: np.ndarray, low: float, high: float) -> float:
    """The eye's resting open level: the median of the frames more than half open.

    Robust to a rare wide-eyed peak (an eye resting at 1.0 that goes to 1.2
    once rests at 1.0), unlike the motion's maximum.

    >>> rest_level(np.array([1.0, 1.0, 1.2, 0.0, 1.0]), 0.0, 1.2)
    1.0
    """
    low, high = _check_levels(low, high)
    x = _curve(np.ravel(v), "eye values")
    upper = x[x >= low + 0.5 * (high - low)]
    if not upper.size:
        return float(high)
    # np.median's value (the mean of the middle one or two), without the numpy.ma import it costs
    ordered = np.sort(upper)
    return float(np.mean(ordered[[(upper.size - 1) // 2, upper.size // 2]]))


def find_blinks(v: np.ndarray, low: float, high: float, tolerance: float = 0.05) -> list[Blink]:
    """Find the blinks of one eye channel, with open levels taken around each blink.

    With ``t = tolerance * (high - low)``, a frame is *closed* when
    ``v <= low + t``. The eye's open level is not the motion's maximum (a
    wide-eyed moment must not make the resting eye count as closed) but the
    level just before and just after each blink:

    * **before**: from the closed run's first frame the curve is followed
      back while it descends towards it (over flat steps of up to two frames); the top of that descent is the
      *pre-blink level* and the last frame within ``t`` of it is the last
      open frame (``closing_start`` is the frame after it, or the closed
      run's start when the motion starts closed);
    * **after**: from the closed run's last frame the curve is followed while
      it rises (over flat steps of up to two frames); the first frame within
      ``t`` of ``min(pre-blink level, top of the rise)`` is ``open_frame``
      (``len(v)`` when the eye never reopens, or is still opening, below the
      pre-blink level, when the motion ends);
    * consecutive closed runs are **one** blink unless the eye between them
      reopens: it reaches within ``t`` of ``min(pre-blink level,`` the
      :func:`rest_level` ``)``, or stays more than half open (above the
      middle of the closed and that level) for :data:`BLINK_GAP_FRAMES`
      frames.

    Blinks whose windows would overlap (the mid drawing of one reaching into
    the closing of the next) are merged as in :func:`merge_blinks`, so the
    result never overlaps.

    Parameters
    ----------
    v : numpy.ndarray
        The smooth eye value per frame (open is high).
    low, high : float
        ``E_min`` and ``E_max`` (see :func:`levels`), ``low < high``.
    tolerance : float
        Fraction of the range, ``0 <= tolerance < 0.5``.

    Returns
    -------
    list of Blink
        In frame order.

    Examples
    --------
    >>> v = np.array([1, 1, .5, 0, 0, .5, 1, 1, 1, 1])
    >>> b, = find_blinks(v, 0.0, 1.0)
    >>> (b.closing_start, b.c_start, b.c_end, b.open_frame, b.o_term, b.n_eye)
    (2, 3, 4, 6, 3, 1)

    A wide-eyed peak (1.2) between two blinks of an eye resting at 1.0
    leaves two blinks:

    >>> v = np.array([1, 1, 0, 0, 1, 1, 1.2, 1.2, 1, 1, 1, 0, 0, 1, 1, 1])
    >>> [(b.c_start, b.open_frame) for b in find_blinks(v, 0.0, 1.2)]
    [(2, 4), (11, 13)]
    """
    low, high = _check_levels(low, high)
    tolerance = _check_fraction("tolerance", tolerance, 0.0, 0.5, low_open=False)
    x = _curve(v, "eye values")
    n = len(x)
    if n == 0:
        return []
    t = tolerance * (high - low)
    eps = 1e-9 * (high - low)
    rest = rest_level(x, low, high)

    def pre_level(s: int) -> float | None:
        return None if s == 0 else float(x[_walk_back(x, s - 1, eps)])

    groups: list[list[int]] = []
    for s, e in _runs(x <= low + t):
        if groups:
            gap = x[groups[-1][1] + 1 : s]
            pre = pre_level(groups[-1][0])
            ref = rest if pre is None else min(pre, rest)
            half = np.count_nonzero(gap > low + 0.5 * (ref - low))
            if not (gap.size and (gap.max() >= ref - t or half >= BLINK_GAP_FRAMES)):
                groups[-1][1] = e
                continue
        groups.append([s, e])
    blinks = []
    for s, e in groups:
        pre = pre_level(s)
        if pre is None:
            closing_start = s
        else:
            top = _walk_back(x, s - 1, eps)
            last_open = top + int(np.flatnonzero(x[top:s] >= pre - t)[-1])
            closing_start = last_open + 1
        if e == n - 1:
            open_frame = n
        else:
            peak = _walk_forward(x, e + 1, eps)
            ref = float(x[peak]) if pre is None else min(pre, float(x[peak]))
            if peak == n - 1 and pre is not None and x[peak] < pre - t:
                open_frame = n  # still opening when the motion ends: not open again
            else:
                hits = np.flatnonzero(x[e + 1 : peak + 1] >= ref - t)
                open_frame = e + 1 + int(hits[0]) if hits.size else n
        blinks.append(Blink.from_runs(closing_start, s, e, open_frame, n))
    return merge_blinks([blinks], n)


def merge_blinks(per_channel: Sequence[Sequence[Blink]], n_frames: int) -> list[Blink]:
    """One list of blinks shared by all eye channels, so left and right stay in sync.

    Blinks (of any channels) whose windows ``[closing_start, end]`` overlap
    form a group (transitively); each group becomes one blink with the
    earliest ``closing_start`` and ``c_start``, the latest ``c_end`` and
    ``open_frame``, and the other fields recomputed
    (:meth:`Blink.from_runs`). A merged blink can have a longer ``n_eye``
    and so a longer window, which may swallow the next blink too; the result
    never overlaps. Use it for every eye channel.

    Parameters
    ----------
    per_channel : sequence of sequence of Blink
        The blinks of each eye channel (e.g. from :func:`find_blinks`).
    n_frames : int
        Frames in the shot.

    Returns
    -------
    list of Blink
        Non-overlapping, in frame order.

    Examples
    --------
    Left eye closed on frames 10-12, right on 11-13 (one frame late):

    >>> left = Blink.from_runs(8, 10, 12, 15, 40)
    >>> right = Blink.from_runs(9, 11, 13, 16, 40)
    >>> b, = merge_blinks([[left], [right]], 40)
    >>> (b.closing_start, b.c_start, b.c_end, b.open_frame)
    (8, 10, 13, 16)
    """
    n_frames = _check_count("n_frames", n_frames)
    rebuilt = []
    for channel in per_channel:
        for b in channel:
            if not isinstance(b, Blink):
                raise SettingsError(f"merge_blinks needs Blink values (got {type(b).__name__})")
            rebuilt.append(Blink.from_runs(b.closing_start, b.c_start, b.c_end, b.open_frame, n_frames))
    rebuilt.sort(key=lambda b: (b.closing_start, b.c_start, b.c_end, b.open_frame))
    # One sweep suffices: a merged blink keeps the group's first closing_start,
    # and its window only grows (its o_term, hence n_eye, is at least each
    # member's), so it is compared with every later blink in turn.
    out: list[Blink] = []
    for b in rebuilt:
        if out and b.closing_start <= out[-1].end:
            a = out[-1]
            out[-1] = Blink.from_runs(
                min(a.closing_start, b.closing_start),
                min(a.c_start, b.c_start),
                max(a.c_end, b.c_end),
                max(a.open_frame, b.open_frame),
                n_frames,
            )
        else:
            out.append(b)
    return out


def eye_track(n_frames: int, blinks: Sequence[Blink]) -> list[Shape | None]:
    """The eye drawing of every frame inside blink windows; ``None`` elsewhere.

    Inside a blink: ``OPEN`` on the closing frames ``closing_start ..
    c_start - 1`` (anime eyes snap shut, no mid drawing on the way down),
    ``CLOSED`` on ``c_start .. closed_end``, ``MID`` on exactly ``n_eye``
    frames ``mid_start .. mid_end`` (fewer only when cut by the shot's end),
    then ``OPEN`` until ``end``. Outside blink windows the value is ``None``:
    the caller samples the eye channel through the body time map there.

    Parameters
    ----------
    n_frames : int
        Frames in the shot.
    blinks : sequence of Blink
        Non-overlapping blinks inside the shot (as :func:`merge_blinks`
        returns).

    Returns
    -------
    list of Shape or None

    Raises
    ------
    SettingsError
        When a blink is outside the shot or two blink windows overlap.

    Examples
    --------
    >>> b = Blink.from_runs(8, 10, 11, 14, 16)
    >>> [s.value[0] if s else "." for s in eye_track(16, [b])]
    ['.', '.', '.', '.', '.', '.', '.', '.', 'o', 'o', 'c', 'c', 'm', 'm', '.', '.']
    """
    n_frames = _check_count("n_frames", n_frames)
    track: list[Shape | None] = [None] * n_frames
    previous: Blink | None = None
    for b in sorted(blinks, key=lambda b: b.closing_start):
        if b.closing_start < 0 or b.end > n_frames - 1:
            raise SettingsError(
                f"blink window {b.closing_start}-{b.end} is outside the shot (frames 0-{n_frames - 1})"
            )
        if previous is not None and b.closing_start <= previous.end:
            raise SettingsError(
                f"blink windows {previous.closing_start}-{previous.end} and {b.closing_start}-{b.end} "
                "overlap; merge them with merge_blinks first"
            )
        for f in range(b.closing_start, b.c_start):
            track[f] = Shape.OPEN
        for f in range(b.c_start, b.closed_end + 1):
            track[f] = Shape.CLOSED
        for f in range(b.mid_start, b.mid_end + 1):
            track[f] = Shape.MID
        for f in range(b.mid_end + 1, b.end + 1):
            track[f] = Shape.OPEN
        previous = b
    return track


def blink_open_level(v: np.ndarray, blink: Blink, high: float) -> float:
    """The open level of one eye for a blink: its level just before the blink.

    The eye's value on the last open frame before the blink (``closing_start
    - 1``, within the tolerance of the top of the descent into the blink);
    for a blink at the motion's start (no frame before), the top of the rise
    after it, or ``high`` when the eye never reopens. The blink's open
    frames show this value, so a reopened eye returns to the level it had
    before the blink, never wider.

    >>> v = np.array([0.9, 1.0, 0.5, 0.0, 0.5, 1.2, 1.2])
    >>> blink_open_level(v, Blink.from_runs(2, 3, 3, 5, 7), 1.2)
    1.0
    """
    x = _curve(v, "eye values")
    eps = 1e-9 * max(1.0, float(np.abs(x).max())) if x.size else 0.0
    if blink.closing_start > 0:
        return float(x[blink.closing_start - 1])
    if blink.open_frame < len(x):
        return float(x[_walk_forward(x, blink.open_frame, eps)])
    return float(high)


def repaint_eye(
    smooth: np.ndarray, at_body: np.ndarray, tau: np.ndarray, blinks: Sequence[Blink],
    low: float, high: float, r_mid: float = 0.5, drawing: np.ndarray | None = None,
) -> tuple[np.ndarray, list[Shape | None]]:
    """One eye channel's sakuga values: three drawings around each blink, the body's holds elsewhere.

    For each blink, with ``open`` its :func:`blink_open_level` (the eye's own
    level before the blink), ``closed = low`` and ``mid = low + r_mid *
    (open - low)``, the frames from the **last open frame** before the blink
    (``closing_start - 1``) to the **first open frame** after it
    (``open_frame``) show only these three values: open on the last open
    frame and the closing frames, closed, ``n_eye`` mid frames, open until
    ``open_frame`` (the :func:`eye_track` pattern, widened by the two open
    frames that frame it; when the previous blink already painted the last
    open frame, its open level is this blink's too). Every other frame shows the eye at the body time ``tau`` (the
    body's holds and spacing), except that a body time falling inside a
    painted window shows that blink's open level, so a held or tsume-shifted
    drawing never shows a half-closed eye; and, given the body ``drawing``
    numbers, each drawing's frames (outside the windows) show the most open
    of those values and of the original eye over its frames, so outside
    blinks the eye is never more closed than the original.

    Parameters
    ----------
    smooth : numpy.ndarray
        The eye channel at the output frames ``0 .. N-1``.
    at_body : numpy.ndarray
        The eye channel at the body times ``tau``.
    tau : numpy.ndarray
        The body time of each output frame.
    blinks : sequence of Blink
        Non-overlapping blinks this eye takes part in.
    low, high : float
        The closed level and the highest value (used when an eye never opens).
    r_mid : float
        Where the mid drawing sits between closed and open.
    drawing : numpy.ndarray, optional
        The body drawing number of each frame (`TimeMap.drawing`).

    Returns
    -------
    (numpy.ndarray, list of Shape or None)
        The values and the shapes (``None`` outside the painted windows).
    """
    r_mid = _check_fraction("r_mid", r_mid, 0.0, 1.0, low_open=True)
    x = _curve(smooth, "eye values")
    n = len(x)
    values = np.array(_curve(at_body, "eye values at body times"), dtype=np.float64, copy=True)
    tau = _curve(tau, "body times")
    track = eye_track(n, blinks)
    shapes: list[Shape | None] = list(track)
    painted = np.zeros(n, dtype=bool)
    level_at = np.zeros(n, dtype=np.float64)
    for b in sorted(blinks, key=lambda b: b.closing_start):
        level = blink_open_level(x, b, high)
        if b.closing_start > 0 and painted[b.closing_start - 1]:
            # the eye reopened for the previous blink and closes again at once: the same open
            # drawing, so the frames between the two blinks show one open value
            level = float(level_at[b.closing_start - 1])
        level_of = {Shape.CLOSED: float(low), Shape.MID: float(low) + r_mid * (level - float(low)),
                    Shape.OPEN: level}
        first = b.closing_start - 1 if b.closing_start > 0 and not painted[b.closing_start - 1] \
            else b.closing_start
        last = b.open_frame if b.mid_end < b.open_frame < n else b.end
        for f in range(first, last + 1):
            shape = track[f] or Shape.OPEN
            shapes[f] = shape
            values[f] = level_of[shape]
        painted[first:last + 1] = True
        level_at[first:last + 1] = level
    lo = np.clip(np.floor(tau).astype(int), 0, n - 1)
    hi = np.clip(np.ceil(tau).astype(int), 0, n - 1)
    for i in range(n):
        if painted[i]:
            continue
        for j in (lo[i], hi[i]):
            if painted[j]:
                values[i] = level_at[j]
                break
    if drawing is not None:
        # each body drawing's eye is its most open value over the frames it is on screen, so a
        # held drawing never shows the eye more closed than the original (an eye widening
        # while the body holds shows the wider pose)
        d = np.asarray(drawing)
        free = ~painted
        cut = np.flatnonzero((d[1:] != d[:-1]) | (free[1:] != free[:-1])) + 1
        for a, b in zip(np.concatenate(([0], cut)), np.concatenate((cut, [n]))):
            if free[a]:
                values[a:b] = max(float(values[a:b].max()), float(x[a:b].max()))
    return values, shapes
