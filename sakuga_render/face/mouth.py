"""The mouth: three-shape lip flaps (口パク) on koma, from the motion, cues or dialogue audio.

Pure functions over numpy arrays and immutable values, no I/O. Frames are
integer output frames (24 fps). The model is the Mouth section of
``docs/timing-model.md`` and ``docs/audio.md``, "Mouth timing":

* **speech** is where the smooth mouth value moves (:func:`find_speech`), the
  shot's cues, or the voiced stretches of its dialogue
  (`sakuga_render.audio.analyse_speech`);
* :func:`mouth_holds` lays out the holds (at least ``n_mouth`` frames each,
  phrase ends on the grid, pauses held / resting on mid / closed by length,
  optionally on the body's drawing frames);
* :func:`mouth_track` shows closed / mid / open in them at random, never the
  same shape twice in a row, a range starting mid or open;
  :func:`mouth_from_audio` picks them from the loudness instead
  (:func:`pick_shape`, :func:`avoid_repeat`, :func:`onset_shape`); elsewhere
  the mouth is closed;
* :func:`plan_mouth` is the mouth's part of `sakuga_render.plan.build_plan`:
  the mouth channels of a shot and its :class:`MouthPlan`.

Audio shapes: each speech hold's loudness is closed below ``mid``, mid below
``open``, else open. A pick equal to the previous hold's shape moves to the
nearest other shape: closed -> mid, open -> mid, mid -> closed or open,
whichever threshold the loudness is closer to (a tie goes to open); a
range's first hold is never closed; a medium pause rests (open -> mid), or
closes when the next syllable's own shape is the rest's. No randomness: the
same audio gives the same frames.
"""

from __future__ import annotations

import bisect
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np

from .. import checks
from ..audio import AudioThresholds, SpeechAnalysis, Wav, analyse_speech
from ..channels import ChannelPlan
from ..checks import is_int, show
from ..errors import SettingsError
from ..interfaces import MotionSource
from ..motion import Target
from ..rig import Parameter, Role
from ..checks import check_count, true_runs
from ..shapes import (Drawn, Shape, Vowel, check_curve, check_fraction, check_levels, levels,
                      three_shape)
from ..shot import SakugaSettings
from ..keys import turning_points
from ..timing import TimeMap
from .phones import heard_sounds, recognise_phones
from .vowels import VOWEL_SHAPES, syllables_of

__all__ = [
    "HELD_MOUTH_FRAMES",
    "SpeechRange",
    "find_speech",
    "speech_ranges",
    "MOUTH_PHASES",
    "MouthHold",
    "pause_limits",
    "mouth_holds",
    "pause_shape",
    "holds_track",
    "mouth_track",
    "pick_shape",
    "avoid_repeat",
    "onset_shape",
    "Hold",
    "MouthAudio",
    "mouth_from_audio",
    "shape_levels",
    "SHOUT_FRAMES",
    "SHOUT_LEVEL",
    "shout_runs",
    "SHAKE_DIRECTIONS",
    "shout_shake",
    "spread_sounds",
    "spread_syllables",
    "Syllable",
    "syllable_times",
    "vowel_holds",
    "heard_holds",
    "heard_syllables",
    "MouthPlan",
    "plan_mouth",
]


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
        while j + 1 <= last and max(hi, x[j + 1]) - min(lo, x[j + 1]) <= t:  # (grows by 1)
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
    low, high = check_levels(low, high)
    tolerance = check_fraction("tolerance", tolerance, 0.0, 1.0, low_open=False)
    held_frames = check_count("held_frames", held_frames)
    x = check_curve(v, "mouth values")
    t = tolerance * (high - low)
    turns = np.array(turning_points(x, max(t, 1e-6 * (high - low))), dtype=np.int64)
    speech: list[SpeechRange] = []
    held: list[SpeechRange] = []
    for s, e in true_runs(x - low > t):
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
        """True for the first speech hold of a range (pauses and closings have index -1)."""
        return self.index == 0


def pause_limits(n_mouth: int) -> tuple[int, int]:
    """``(short, long)``: a pause of fewer than ``short`` frames holds the shape, one of at
    least ``long`` frames closes the mouth, between the mouth rests on mid.

    ``short = n_mouth`` (a pause shorter than a hold cannot be drawn) and
    ``long = 3 * n_mouth`` (three holds; 9 frames, 0.375 s, on 3s).

    >>> pause_limits(3)
    (3, 9)
    """
    n_mouth = check_count("n_mouth", n_mouth)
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
    n_frames = check_count("n_frames", n_frames)
    koma = check_count("n_mouth", n_mouth)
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

    def onset(s: int) -> int:
        # the range's first frame, else the body drawing one frame before it (the mouth
        # leads) or after it, else its first frame (no body drawings: the speech phase)
        for f in (s, s - 1, s + 1):
            if f in start_set:
                return f
        return s

    events: list[tuple[int, str, int, int]] = []  # (frame, kind, range index, hold index)
    following: list[int | None] = [r[0] for r in checked[1:]]
    for k, ((s, e), nxt) in enumerate(zip(checked, following + [None])):
        first = onset(s)
        continues = False
        if events and events[-1][0] + koma > first:  # the hold before would be too short
            if events[-1][3]:  # (a speech hold's index: 0 for its range's onset)
                events.pop()  # its change is dropped: the hold before runs to the onset
            else:
                continues = True  # a range of one hold: this range continues it
        if not continues:
            events.append((first, "speech", k, 0))
        i = 1
        while next_change(events[-1][0]) <= e:
            events.append((next_change(events[-1][0]), "speech", k, i))
            i += 1
        if nxt is not None and nxt - e - 1 < short:
            continue  # a short pause: the last shape is held until the next onset
        c = events[-1][0]
        late = next_change(c)
        if late - (e + 1) > 1:  # the body's next drawing is too far: close on the mouth's own grid
            late = max(c + koma, e + 1)
        # closing early drops the last hold (its speech joins the hold before); never an onset
        can_drop = bool(events[-1][3])  # not its onset
        drop = can_drop and (e + 1 - c) < (late - (e + 1))
        kind = "closed"
        if nxt is not None and nxt - e - 1 < long_:
            kind = "pause"
            if (c if drop else late) + koma > onset(nxt):  # the rest would be too short
                if not can_drop or c + koma > onset(nxt):
                    continue  # no room for a rest: hold the shape over the pause
                drop = True
        if drop:
            events.pop()
        events.append((c if drop else late, kind, k, -1))

    holds: list[MouthHold] = []
    stops = [event[0] for event in events[1:]] + [n_frames]  # each hold ends before the next
    for (first, kind, k, i), stop in zip(events, stops):
        if first >= n_frames:
            break
        holds.append(MouthHold(first, min(stop, n_frames) - 1, kind, k, i))
    return holds


def pause_shape(previous: Shape) -> Shape:
    """The shape of a medium pause: the mouth rests, open -> mid; mid and closed stay.

    >>> [pause_shape(s).value for s in Shape]
    ['closed', 'mid', 'mid']
    """
    return _REST[previous]


_REST = {Shape.CLOSED: Shape.CLOSED, Shape.MID: Shape.MID, Shape.OPEN: Shape.MID}


#: the kinds of hold that show a drawing of their own (a closing shows the closed mouth, as
#: the frames outside every hold do)
_TALKING = ("speech", "pause")


def _quiet_shape(kind: str, previous: Shape) -> Shape | None:
    """The shape of a pause (:func:`pause_shape`) or a closing (closed); None for speech."""
    return {"pause": pause_shape(previous), "closed": Shape.CLOSED}.get(kind)


_Track = TypeVar("_Track", Shape, Drawn)


class _Span(Protocol):
    """Frames ``first..last`` (inclusive): a `MouthHold` or a `Hold`."""

    @property
    def first(self) -> int: ...

    @property
    def last(self) -> int: ...


def holds_track(n_frames: int, holds: Sequence[_Span], shapes: Sequence[_Track]
                ) -> list[_Track]:
    """One shape per frame from holds and their shapes (closed outside the holds)."""
    track: list[_Track] = [Shape.CLOSED] * n_frames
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
    n_frames = check_count("n_frames", n_frames)
    n_mouth = check_count("n_mouth", n_mouth)
    if not is_int(seed):
        raise SettingsError(f"seed must be an integer (got {show(seed)})")
    seed = int(seed)
    checked = _check_ranges(n_frames, ranges)
    holds = mouth_holds(n_frames, checked, n_mouth, body_starts=body_starts)
    shapes: list[Shape] = []
    previous = Shape.CLOSED
    for h in holds:
        shape = _quiet_shape(h.kind, previous)
        if shape is None:
            banned = {previous, Shape.CLOSED} if h.onset else {previous}
            shape = _pick(seed, checked[h.range_index][0], h.index,
                          [sh for sh in Shape if sh not in banned])
        shapes.append(shape)
        previous = shape
    return holds_track(n_frames, holds, shapes)


# ---------------------------------------------------------------------------
# the mouth from dialogue audio


_NAMED = {Shape.CLOSED: 0, Shape.MID: 1, Shape.OPEN: 2}


def pick_shape(loudness: float, mid: float, open_: float) -> Shape:
    """The shape of a hold's loudness: closed below ``mid``, open from ``open_``, else mid.

    >>> [pick_shape(r, 0.3, 0.6).value for r in (0.1, 0.3, 0.59, 0.6, 1.4)]
    ['closed', 'mid', 'mid', 'open', 'open']
    """
    if loudness < mid:
        return Shape.CLOSED
    return Shape.MID if loudness < open_ else Shape.OPEN


def avoid_repeat(shape: Shape, previous: Shape | None, loudness: float, mid: float,
                 open_: float) -> Shape:
    """The no-repeat rule: a pick equal to ``previous`` moves to the nearest other shape.

    closed -> mid and open -> mid; mid -> closed when the loudness is closer
    to the ``mid`` threshold than to ``open_``, else open (a tie goes to open).

    >>> [avoid_repeat(Shape.MID, Shape.MID, r, 0.3, 0.6).value for r in (0.4, 0.45, 0.5)]
    ['closed', 'open', 'open']
    >>> avoid_repeat(Shape.OPEN, Shape.OPEN, 0.9, 0.3, 0.6).value
    'mid'
    >>> avoid_repeat(Shape.OPEN, Shape.MID, 0.9, 0.3, 0.6).value
    'open'
    """
    if shape is not previous:
        return shape
    if shape is not Shape.MID:
        return Shape.MID
    return Shape.CLOSED if (loudness - mid) < (open_ - loudness) else Shape.OPEN


# ---------------------------------------------------------------------------
# the mouth track


@dataclass(frozen=True)
class Hold:
    """One mouth hold: frames, loudness, the threshold pick and the shape shown.

    ``kind`` is ``"speech"`` (the shape follows the loudness) or ``"pause"``
    (a medium pause: the mouth rests, :func:`pause_shape`;
    ``pick`` is then that shape too).
    """

    first: int
    last: int
    loudness: float
    pick: Shape
    shape: Shape
    kind: str = "speech"


@dataclass(frozen=True)
class MouthAudio(SpeechAnalysis):
    """The audio-driven mouth of one shot: what was read and found (`SpeechAnalysis`) and the
    holds and shapes chosen from it (mouth frames; ``shapes`` has one per frame)."""

    koma: int
    holds: tuple[Hold, ...]
    shapes: tuple[Shape, ...]
    phase: str  # "speech" or "body" (the phase its onsets snap to)

    def summary(self) -> dict[str, Any]:
        """The plan summary's ``audio`` entry."""
        short, long_ = pause_limits(self.koma)
        return {
            **super().summary(),
            "pauses": {"held_below": short, "closed_from": long_,
                       "rule": f"a pause of fewer than {short} frames holds the shape, "
                               f"{short}-{long_ - 1} frames rests on mid, {long_} or more "
                               "closes the mouth"},
            "phase": self.phase,
            "speech_ranges_audio": [list(r) for r in self.audio_ranges],
            "speech_ranges": [list(r) for r in self.ranges],
            "holds": [{"frames": [h.first, h.last], "kind": h.kind,
                       "loudness": round(h.loudness, 4),
                       "pick": h.pick.value, "shape": h.shape.value} for h in self.holds],
        }


#: an onset's own shape: a closed pick opens to mid (see :func:`onset_shape`)
_OPENED = {Shape.CLOSED: Shape.MID}


def onset_shape(pick: Shape, previous: Shape, loudness: float, mid: float,
                open_: float) -> Shape:
    """The first hold of a range: :func:`avoid_repeat`, and never closed (a range opens the
    mouth): a closed result becomes mid, or open after a mid rest.

    >>> onset_shape(Shape.CLOSED, Shape.MID, 0.1, 0.3, 0.6).value
    'open'
    """
    shape = avoid_repeat(pick, previous, loudness, mid, open_)
    if shape in (Shape.MID, Shape.OPEN):
        return shape
    return Shape.OPEN if previous is Shape.MID else Shape.MID


def mouth_from_audio(wav: Wav, n_frames: int, koma: int = 3, offset: int = 1,
                     thresholds: AudioThresholds | None = None, *,
                     body_starts: Sequence[int] | None = None) -> MouthAudio:
    """The mouth of a shot of ``n_frames`` frames from a dialogue recording.

    Parameters
    ----------
    wav : Wav
        From `sakuga_render.audio.read_wav`. Its sound after ``n_frames / 24``
        s is ignored; a shorter clip is silence after its end.
    n_frames : int
        Frames in the shot (24 fps), ``>= 1``.
    koma : int
        Frames per mouth drawing (``n_mouth``), ``>= 1``.
    offset : int
        Frames the mouth drawing leads the sound by (negative: lags), at most
        `sakuga_render.audio.MAX_OFFSET` either way.
    thresholds : AudioThresholds, optional
        Default `AudioThresholds` ().
    body_starts : sequence of int, optional
        The body's drawing frames: the mouth's changes go on them where the
        minimum hold allows (the ``body`` phase); None: the ``speech`` phase.

    Returns
    -------
    MouthAudio
        ``shapes`` has one shape per frame: the holds of :func:`mouth_holds`
        over the speech ranges (`sakuga_render.audio.analyse_speech`), shaped
        by their loudness, never twice the same in a row, closed elsewhere.
    """
    n = checks.check_count("n_frames", n_frames)
    koma = int(checks.MOUTH_KOMA.check(koma))
    speech = analyse_speech(wav, n, offset, thresholds)
    th, ranges = speech.thresholds, speech.ranges
    layout = mouth_holds(n, ranges, koma, body_starts=body_starts)
    shouts = shout_runs(speech)

    def hold_loudness(h: MouthHold) -> float:
        # the speech under the hold (not the pause it may be held over)
        s, e = ranges[h.range_index]
        a, b = max(h.first, s), min(h.last, e)
        return speech.loudness(a, b) if b >= a else speech.loudness(h.first, h.last)

    holds: list[Hold] = []
    previous = Shape.CLOSED
    for j, h in enumerate(layout):
        if h.kind not in _TALKING:  # a closing: closed, as outside every hold
            previous = Shape.CLOSED
            continue
        shape = _quiet_shape(h.kind, previous)
        if shape is not None:  # a pause: the mouth rests
            # the next syllable's own shape (a pause always has the next range's onset after
            # it): rest on it and the syllable would have to change shape to be seen; the
            # mouth closes in the pause instead
            own = pick_shape(hold_loudness(layout[j + 1]), th.mid, th.open)
            if _OPENED.get(own, own) is shape:  # (an onset is never closed)
                shape = Shape.CLOSED
            holds.append(Hold(h.first, h.last, speech.loudness(h.first, h.last), shape, shape,
                              "pause"))
            previous = shape
            continue
        r = hold_loudness(h)
        pick = pick_shape(r, th.mid, th.open)
        if h.onset:
            shape = onset_shape(pick, previous, r, th.mid, th.open)
        else:
            shape = avoid_repeat(pick, previous, r, th.mid, th.open)
        if _in_shout(h, shouts):
            shape = Shape.OPEN  # a shout holds the open mouth (no flapping)
        holds.append(Hold(h.first, h.last, r, pick, shape))
        previous = shape
    shapes = holds_track(n, holds, [h.shape for h in holds])
    return MouthAudio(**{f: getattr(speech, f) for f in speech.__dataclass_fields__},
                      koma=koma, holds=tuple(holds), shapes=tuple(shapes),
                      phase="speech" if body_starts is None else "body")


#: A shout: at least this many mouth frames (0.75 s) ...
SHOUT_FRAMES = 18
#: ... each at least this loud (a fraction of the speech level, `SpeechAnalysis.loudness`).
SHOUT_LEVEL = 0.8


def shout_runs(speech: SpeechAnalysis) -> list[tuple[int, int]]:
    """The shouts of a dialogue: runs of at least `SHOUT_FRAMES` mouth frames each at least
    `SHOUT_LEVEL` loud (a loud, long vowel); the mouth holds open over them."""
    loud = np.array([speech.loudness(f, f) >= SHOUT_LEVEL for f in range(speech.n_frames)])
    return [(a, b) for a, b in true_runs(loud) if b - a + 1 >= SHOUT_FRAMES]


def _in_shout(h: MouthHold, shouts: Sequence[tuple[int, int]]) -> bool:
    return any(a <= h.first and h.last <= b + 1 for a, b in shouts)


#: The eight ways the character may stand off its place in a shake (x, y; y down).
SHAKE_DIRECTIONS = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


def shout_shake(holds: Sequence[MouthHold], shouts: Sequence[tuple[int, int]], n_frames: int,
                px: int, seed: int = 0) -> tuple[tuple[int, int], ...]:
    """The shout's shake (ブレ) on 1s: per frame the character's offset ``(dx, dy)`` in canvas
    pixels, ``(0, 0)`` outside a shout (empty when nothing shakes).

    The frames of the speech holds inside a shout (the held open mouth, `_in_shout`) shake:
    on each a new offset of ``px`` pixels (each axis ``-px``, 0 or ``px``, not both 0:
    `SHAKE_DIRECTIONS`), never the previous frame's, the pick among the other seven by
    ``blake2b(f"{seed}:shake:{frame}")`` (8 bytes, big-endian) modulo 7 (the first frame of
    a shake: among all eight). No randomness beyond the seed: the same plan on any machine.

    >>> shout_shake([MouthHold(2, 4, "speech", 0, 0)], [(2, 4)], 6, 1)
    ((0, 0), (0, 0), (0, -1), (0, 1), (1, 1), (0, 0))
    """
    px = check_count("shout_shake", px, 0)
    shaken = np.zeros(n_frames, dtype=bool)
    for h in holds:
        if h.index >= 0 and _in_shout(h, shouts):  # a speech hold (pauses and closings: -1)
            shaken[h.first:h.last + 1] = True
    if not px or not shaken.any():
        return ()
    out: list[tuple[int, int]] = []
    previous: tuple[int, int] | None = None
    for f in range(n_frames):
        if not shaken[f]:
            out.append((0, 0))
            previous = None
            continue
        choices = [(dx * px, dy * px) for dx, dy in SHAKE_DIRECTIONS
                   if (dx * px, dy * px) != previous]
        digest = hashlib.blake2b(f"{seed}:shake:{f}".encode("ascii"), digest_size=8).digest()
        previous = choices[int.from_bytes(digest, "big") % len(choices)]
        out.append(previous)
    return tuple(out)


def shape_levels(shapes: Sequence[Shape]) -> np.ndarray:
    """0 / 1 / 2 for closed / mid / open (how open the mouth is), for statistics."""
    return np.array([_NAMED[s] for s in shapes], dtype=np.int64)


# ---------------------------------------------------------------------------
# the mouth from the words of a line


def spread_syllables(syllables: Sequence[tuple[str, str]], ranges: Sequence[tuple[int, int]]
                     ) -> list[list[tuple[str, str]]]:
    """The ``(text, sound)`` of a line per speech range (:func:`spread_sounds`, with the text).

    A lengthened ``-`` keeps its own text and says the vowel before it.

    >>> spread_syllables([("ほ", "o"), ("ー", "-"), ("、", "|"), ("ら", "a")], [(0, 5), (9, 12)])
    [[('ほ', 'o'), ('ー', 'o')], [('ら', 'a')]]
    """
    held: list[tuple[str, str]] = []
    for text, sound in syllables:
        if sound == "-":  # a lengthened vowel goes on (nothing to lengthen: nothing)
            if held and held[-1][1] != "|":
                held.append((text, held[-1][1]))
        else:
            held.append((text, sound))
    phrases: list[list[tuple[str, str]]] = [[]]
    for item in held:
        if item[1] == "|":
            phrases.append([])
        else:
            phrases[-1].append(item)
    phrases = [p for p in phrases if p]
    if not ranges:
        return []
    if not 1 < len(phrases) <= len(ranges):
        phrases = [[x for p in phrases for x in p]]
    widest = sorted(range(len(ranges) - 1),
                    key=lambda i: (-(ranges[i + 1][0] - ranges[i][1]), i))[:len(phrases) - 1]
    bounds = [0] + sorted(i + 1 for i in widest) + [len(ranges)]
    out: list[list[tuple[str, str]]] = []
    for phrase, (g0, g1) in zip(phrases, zip(bounds, bounds[1:])):
        frames = [b - a + 1 for a, b in ranges[g0:g1]]
        total = sum(frames)
        start = 0
        for k in range(len(frames)):
            end = round(len(phrase) * sum(frames[:k + 1]) / total)
            # a range gets at least one sound (the one where the phrase is at its start)
            out.append(phrase[start:end] or phrase[min(start, len(phrase) - 1):][:1])
            start = end
    return out


def spread_sounds(sounds: Sequence[str], ranges: Sequence[tuple[int, int]]
                  ) -> list[list[str]]:
    """The sounds of a line per speech range.

    The line's phrases (cut at its pauses ``|``) go to groups of ranges cut
    at the widest silences between them (one phrase per group, when there are
    at least as many ranges as phrases; else the whole line over all the
    ranges); inside a group a phrase's sounds are spread by voiced time. A
    lengthened ``-`` goes on with the vowel before it.

    >>> spread_sounds(list("ai|ue"), [(0, 5), (10, 15)])
    [['a', 'i'], ['u', 'e']]
    >>> spread_sounds(list("ai|ueo"), [(0, 5), (20, 25), (27, 32)])
    [['a', 'i'], ['u', 'e'], ['o']]
    """
    return [[sound for _, sound in r] for r in spread_syllables([(x, x) for x in sounds], ranges)]


def _sound_index(t: float, first: int, last: int, count: int) -> int:
    """Which of ``count`` sounds spread evenly over the frames ``first..last`` frame ``t`` is in."""
    return max(min(int((t - first + 0.5) * count / (last - first + 1)), count - 1), 0)


@dataclass(frozen=True)
class Syllable:
    """One sound of a line where it is said: its text (a kana, an English word), its sound
    (``a i u e o n``) and its frames ``first..last`` (inclusive) inside a speech range."""

    text: str
    sound: str
    first: int
    last: int


def syllable_times(syllables: Sequence[tuple[str, str]], ranges: Sequence[tuple[int, int]]
                   ) -> tuple[Syllable, ...]:
    """Where each sound of a line is said: :func:`spread_syllables` over the speech ranges,
    each range's sounds spread evenly over its frames (the frames a mouth hold looks at to
    pick its sound, :func:`vowel_holds`). A sound with no frame of its own (more sounds than
    frames) gets the frame of the one before it.

    >>> [(s.text, s.first, s.last) for s in syllable_times([("a", "a"), ("i", "i")], [(4, 9)])]
    [('a', 4, 6), ('i', 7, 9)]
    """
    out: list[Syllable] = []
    for (first, last), mine in zip(ranges, spread_syllables(syllables, ranges)):
        owner = [_sound_index(f, first, last, len(mine)) for f in range(first, last + 1)]
        at = first
        for k, (text, sound) in enumerate(mine):
            frames = [first + i for i, o in enumerate(owner) if o == k]
            a, b = (frames[0], frames[-1]) if frames else (at, at)
            out.append(Syllable(text, sound, a, b))
            at = b
    return tuple(out)


def heard_syllables(heard: Sequence[tuple[str, str] | None]) -> tuple[Syllable, ...]:
    """Where each heard sound is (``heard``: per frame ``(phone, sound)`` or None): one
    `Syllable` per run of frames hearing the same phone and sound.

    >>> [(y.text, y.sound, y.first, y.last)
    ...  for y in heard_syllables([None, ("AY", "a"), ("AY", "a"), ("AY", "i"), None])]
    [('AY', 'a', 1, 2), ('AY', 'i', 3, 3)]
    """
    out: list[Syllable] = []
    for f, x in enumerate(heard):
        if x is None:
            continue
        if out and out[-1].last == f - 1 and (out[-1].text, out[-1].sound) == x:
            out[-1] = Syllable(x[0], x[1], out[-1].first, f)
        else:
            out.append(Syllable(x[0], x[1], f, f))
    return tuple(out)


def vowel_holds(n_frames: int, ranges: Sequence[tuple[int, int]], sounds: Sequence[str],
                n_mouth: int = 3, *, body_starts: Sequence[int] | None = None,
                shouts: Sequence[tuple[int, int]] = (), vowels: Sequence[str] = ()
                ) -> tuple[list[MouthHold], list[Drawn], list[str | None]]:
    """The mouth saying a line: :func:`mouth_holds` over the speech ranges, each speech hold
    showing the sound at its middle frame (the range's sounds, :func:`spread_sounds`, spread
    evenly over its frames) as its shape (`VOWEL_SHAPES`: a / o open, i / e mid, u / n
    closed). The same vowel on consecutive holds is one held shape, not a flap. A pause
    rests (:func:`pause_shape`), a long pause or the end closes; a hold inside a shout is
    open. On a vowel mouth (``vowels``: the vowels the rig draws, `Parameter.vowels`) a
    speech hold outside a shout shows its vowel's own drawing (a `Vowel`) where the rig has
    one. Returns the holds, their shapes and their sounds (None for pauses and closings).

    >>> holds, shapes, said = vowel_holds(20, [(2, 13)], list("aiuo"), 3)
    >>> said, [s.value for s in shapes]
    (['a', 'i', 'u', 'o', None], ['open', 'mid', 'closed', 'open', 'closed'])
    """
    per_range = spread_sounds(sounds, ranges)

    def sound_of(r: int, middle: float, a: int, b: int) -> str:
        mine = per_range[r]
        return mine[_sound_index(middle, *ranges[r], len(mine))] if mine else "n"

    holds = mouth_holds(n_frames, ranges, n_mouth, body_starts=body_starts)
    return (holds, *_say(holds, ranges, shouts, sound_of, vowels))


def heard_holds(n_frames: int, ranges: Sequence[tuple[int, int]], heard: Sequence[str | None],
                n_mouth: int = 3, *, body_starts: Sequence[int] | None = None,
                shouts: Sequence[tuple[int, int]] = (), vowels: Sequence[str] = ()
                ) -> tuple[list[MouthHold], list[Drawn], list[str | None]]:
    """The mouth saying what is heard (``heard``: per frame a sound or None,
    `sakuga_render.face.phones.heard_sounds`): as :func:`vowel_holds`, each speech hold
    showing the sound heard on its middle frame (the middle of its speech frames, a half
    rounded up); where nothing is heard there, the sound heard most often on its speech
    frames (the earliest of a tie), else on its speech range (the voice is there: the
    recogniser missed it), else closed (``n``). ``vowels`` as for :func:`vowel_holds`.

    >>> holds, shapes, said = heard_holds(12, [(2, 9)], [None] * 3 + list("aaai") + [None] * 5)
    >>> said, [s.value for s in shapes]
    (['a', 'i', 'a', None], ['open', 'mid', 'open', 'closed'])
    """
    def most_heard(a: int, b: int) -> str | None:
        seen = [x for x in heard[a:b + 1] if x is not None]
        return max(seen, key=lambda x: (seen.count(x), -seen.index(x))) if seen else None

    def sound_of(r: int, middle: float, a: int, b: int) -> str:
        f = min(max(int(np.floor(middle + 0.5)), a), b)
        return heard[f] or most_heard(a, b) or most_heard(*ranges[r]) or "n"

    holds = mouth_holds(n_frames, ranges, n_mouth, body_starts=body_starts)
    return (holds, *_say(holds, ranges, shouts, sound_of, vowels))


def _say(holds: Sequence[MouthHold], ranges: Sequence[tuple[int, int]],
         shouts: Sequence[tuple[int, int]], sound_of, vowels: Sequence[str] = ()
         ) -> tuple[list[Drawn], list[str | None]]:
    """The shapes and sounds of the holds of a mouth that says sounds (:func:`vowel_holds`):
    ``sound_of(range_index, middle, first, last)`` is the sound of a speech hold whose speech
    frames are ``first..last`` (``middle`` their middle); a sound in ``vowels`` (outside a
    shout) shows its own drawing."""
    shapes: list[Drawn] = []
    said: list[str | None] = []
    previous: Shape = Shape.CLOSED
    for h in holds:
        sound: str | None = None
        shape: Drawn | None = _quiet_shape(h.kind, previous)
        if shape is None:
            s, e = ranges[h.range_index]
            a, b = max(h.first, s), min(h.last, e)
            middle = (a + b) / 2 if b >= a else (h.first + h.last) / 2
            sound = sound_of(h.range_index, middle, *((a, b) if b >= a else (s, e)))
            shape = (Shape.OPEN if _in_shout(h, shouts) else Vowel(sound) if sound in vowels
                     else VOWEL_SHAPES[sound])
        shapes.append(shape)
        said.append(sound)
        previous = three_shape(shape)
    return shapes, said


# ---------------------------------------------------------------------------
# the mouth of a shot


@dataclass(frozen=True)
class MouthPlan:
    """The mouth of a planned shot, beside its channels (role ``mouth``).

    ``speech``: per mouth parameter, its speech ranges; ``speech_rules``: per
    mouth parameter, ``(first, last, rule)`` of every speech and held range,
    in order; ``audio``: the dialogue that drives the mouth, when one is given.
    """

    speech: tuple[tuple[str, tuple[tuple[int, int], ...]], ...] = ()
    speech_rules: tuple[tuple[str, tuple[tuple[int, int, str], ...]], ...] = ()
    audio: MouthAudio | None = None
    #: with a line of dialogue (``mouth.line``): its sounds, and per frame the sound the mouth
    #: shows (None outside speech holds)
    line: tuple[str, ...] = ()
    sounds: tuple[str | None, ...] = ()
    shouts: tuple[tuple[int, int], ...] = ()
    #: with a line: each of its sounds with its text and the frames it is said on
    #: (:func:`syllable_times`; the mouth's holds show the sound at their middle)
    syllables: tuple[Syllable, ...] = ()
    #: the shout's shake (:func:`shout_shake`): per frame the character's offset ``(dx, dy)``
    #: in canvas px (empty: nothing shakes)
    shake: tuple[tuple[int, int], ...] = ()

    def shake_at(self, frame: int) -> tuple[int, int]:
        """The character's offset at ``frame`` (``(0, 0)`` where it does not shake)."""
        return self.shake[frame] if self.shake else (0, 0)

    def shake_changes(self) -> np.ndarray:
        """Per frame after the first, whether the character's offset differs from the frame
        before (no frames when nothing shakes)."""
        shake = np.asarray(self.shake, dtype=np.int64).reshape(-1, 2)
        return (shake[1:] != shake[:-1]).any(axis=1)


def plan_mouth(parameters: Sequence[Parameter], motion: MotionSource, settings: SakugaSettings,
               tm: TimeMap, *, dialogue: Wav | None = None, settings_file: str | None = None
               ) -> tuple[list[ChannelPlan], MouthPlan]:
    """The mouth channels of a shot: every ``mouth_open`` parameter that is animated (or has
    cues or audio), timed on the mouth's koma and phased with the body's drawings ``tm``.

    Errors are `SettingsError` naming ``settings_file`` and the setting.
    """
    n = motion.n_frames
    frames = np.arange(n, dtype=np.float64)
    mouth_params = [p for p in parameters if p.role is Role.MOUTH_OPEN]
    audio = None
    # the body phase: the mouth changes on the body's drawing frames where it can
    body_starts = (np.flatnonzero(tm.starts).tolist() if settings.mouth.phase == "body"
                   else None)
    if settings.mouth.audio is not None and not settings.smooth:
        if dialogue is None:
            raise SettingsError(f"sakuga.mouth.audio names {settings.mouth.audio} but no decoded "
                                "dialogue was given: pass dialogue=read_wav(path) (or plan the "
                                "shot with sakuga_render.api)", file=settings_file)
        try:
            audio = mouth_from_audio(dialogue, n, settings.mouth.koma,
                                     settings.mouth.audio_offset, settings.mouth.audio_thresholds,
                                     body_starts=body_starts)
        except SettingsError as exc:
            raise SettingsError(f"sakuga.mouth: {exc.detail}", file=settings_file) from None
    line: list[str] | None = None
    said_line: list[tuple[str, str]] = []
    timed: tuple[Syllable, ...] = ()
    if settings.mouth.line is not None and not settings.smooth:
        try:
            said_line = syllables_of(settings.mouth.line, settings.mouth.language)
            line = [sound for _, sound in said_line]
        except SettingsError as exc:
            raise SettingsError(f"sakuga.mouth.line: {exc.detail}", file=settings_file) from None
    heard: list[tuple[str, str] | None] | None = None
    if settings.mouth.phones and audio is not None:
        try:
            heard = heard_sounds(recognise_phones(audio.wav), n, settings.mouth.audio_offset)
        except SettingsError as exc:
            raise SettingsError(f"sakuga.mouth.phones: {exc.detail}", file=settings_file) from None
        timed = heard_syllables(heard)
        line = [y.sound for y in timed]
    shouts = shout_runs(audio) if audio is not None else []
    said_per_frame: list[str | None] = []
    channels: list[ChannelPlan] = []
    speech: list[tuple[str, tuple[tuple[int, int], ...]]] = []
    speech_rules: list[tuple[str, tuple[tuple[int, int, str], ...]]] = []
    shapes: tuple[Drawn, ...]
    for p in mouth_params:
        target = Target("parameter", p.name)
        ch = motion.channel(target)
        if ch is None and settings.mouth.cues is None and audio is None:
            continue
        smooth_v = ch.evaluate(frames) if ch is not None else np.full(n, p.default)
        low, mid, high = levels(smooth_v, p.min, p.max, settings.mouth.r_mid)
        if settings.smooth:
            channels.append(ChannelPlan(target, "mouth", smooth_v, None, (low, mid, high)))
            continue
        if audio is not None:
            ranges, shapes = audio.ranges, audio.shapes
        elif settings.mouth.cues is not None:
            for a, b in settings.mouth.cues:
                if not (0 <= a and b <= n - 1):
                    raise SettingsError(f"sakuga.mouth.cues: [{a}, {b}] is outside the shot "
                                        f"(frames 0-{n - 1})", file=settings_file)
            ranges = tuple(settings.mouth.cues)
        held: list = []
        if audio is not None:
            rules = tuple((a, b, "audio") for a, b in ranges)
        elif settings.mouth.cues is not None:
            rules = tuple((a, b, "cues") for a, b in ranges)
        else:
            found_speech, held = find_speech(smooth_v, low, high, settings.mouth.tolerance)
            ranges = tuple((r.first, r.last) for r in found_speech)
            rules = tuple((r.first, r.last, r.rule) for r in found_speech + held)
        if line is not None:
            if heard is not None:
                holds, hold_shapes, said = heard_holds(
                    n, ranges, [x and x[1] for x in heard], settings.mouth.koma,
                    body_starts=body_starts, shouts=shouts, vowels=p.vowels)
            else:
                holds, hold_shapes, said = vowel_holds(n, ranges, line, settings.mouth.koma,
                                                       body_starts=body_starts, shouts=shouts,
                                                       vowels=p.vowels)
                timed = syllable_times(said_line, ranges)
            shapes = tuple(holds_track(n, holds, hold_shapes))
            said_per_frame = [None] * n
            for h, sound in zip(holds, said):
                said_per_frame[h.first:h.last + 1] = [sound] * (h.last - h.first + 1)
        elif audio is None:
            shapes = tuple(mouth_track(n, ranges, settings.mouth.koma, settings.seed,
                                       body_starts=body_starts))
        value_of = {Shape.CLOSED: low, Shape.MID: mid, Shape.OPEN: high}
        values = np.array([value_of[three_shape(s)] for s in shapes], dtype=np.float64)
        if held:
            # a held mouth is not speech: it keeps the original, on the body's holds
            assert ch is not None  # held ranges are found on the animated channel
            drawn = mouth_holds(n, ranges, settings.mouth.koma, body_starts=body_starts)
            values, shapes = _held_mouth(ch, tm, ranges, drawn, values, shapes, low,
                                         settings.mouth.tolerance * (high - low))
        channels.append(ChannelPlan(target, "mouth", values, shapes, (low, mid, high)))
        speech.append((p.name, ranges))
        speech_rules.append((p.name, tuple(sorted(rules))))
    shake: tuple[tuple[int, int], ...] = ()
    if shouts and audio is not None and channels:
        shake = shout_shake(mouth_holds(n, audio.ranges, settings.mouth.koma,
                                        body_starts=body_starts), shouts, n,
                            settings.mouth.shout_shake, settings.seed)
    return channels, MouthPlan(tuple(speech), tuple(speech_rules), audio,
                               tuple(line or ()), tuple(said_per_frame), tuple(shouts), timed,
                               shake)


def _held_mouth(ch, tm: TimeMap, ranges: tuple, drawn: Sequence[MouthHold], values: np.ndarray,
                shapes: tuple, low: float, t: float) -> tuple[np.ndarray, tuple]:
    """Outside speech, a mouth held open (not talking) keeps the original on the body's holds.

    A frame that no speech or pause hold of the mouth covers (``drawn``: the
    holds of `mouth_holds`, which run on to the grid after a phrase ends) shows
    the mouth at its body time, shape ``None``, where that value is open (more
    than ``t`` above ``low``) and the body time is not inside a speech range;
    elsewhere it stays closed.
    """
    n = len(values)
    speech = np.zeros(n, dtype=bool)
    for a, b in ranges:
        speech[a:b + 1] = True
    talking = speech.copy()
    for h in drawn:
        if h.kind in _TALKING:
            talking[h.first:h.last + 1] = True
    at_body = ch.evaluate(tm.tau)
    # the frames either side of the body time (which lies on 0 .. n - 1: the shot's first
    # and last frames are keys)
    lo, hi = np.floor(tm.tau).astype(int), np.ceil(tm.tau).astype(int)
    held = ~talking & (at_body - low > t) & ~speech[lo] & ~speech[hi]
    values = np.where(held, at_body, values)
    return values, tuple(None if h else s for h, s in zip(held, shapes))
