"""Mouth and eye repaint: three drawings per feature (口パク) and the blink pattern (瞬き).

Pure functions over numpy arrays and immutable values, no I/O. Frames are
integer output frames (24 fps). The model is the Mouth and Eyes sections of
``docs/timing-model.md``:

* **mouth**: speech ranges are where the smooth mouth value leaves its
  minimum; inside a range, holds of ``n_mouth`` frames show closed / mid /
  open, never the same shape twice in a row, starting mid or open; outside,
  the mouth is closed;
* **eyes**: every closed run is a blink; the closing frames snap to open,
  the eye stays closed, shows the mid drawing for exactly ``n_eye`` frames
  (``n_eye`` from the blink's speed, paper eq. 7) and opens.

A track is a list of :class:`Shape` per frame; :func:`shape_value` turns a
shape into a parameter value from the :func:`levels`.
"""

from __future__ import annotations

import enum
import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import SupportsFloat, TypeGuard

import numpy as np

from sakuga_render.checks import is_int, is_real, show
from sakuga_render.errors import SettingsError

__all__ = [
    "Shape",
    "levels",
    "shape_value",
    "speech_ranges",
    "mouth_track",
    "Blink",
    "eye_koma",
    "find_blinks",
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


def speech_ranges(
    v: np.ndarray, low: float, high: float, tolerance: float = 0.05
) -> list[tuple[int, int]]:
    """Frames where the character talks: where the mouth leaves its minimum.

    The maximal runs of frames with ``v - low > tolerance * (high - low)``.

    Parameters
    ----------
    v : numpy.ndarray
        The smooth mouth value per frame.
    low, high : float
        ``M_min`` and ``M_max`` (see :func:`levels`), ``low < high``.
    tolerance : float
        Fraction of the range, ``0 <= tolerance < 1`` (default 5 %).

    Returns
    -------
    list of (int, int)
        Inclusive ``(first, last)`` frame pairs, in order.

    Examples
    --------
    >>> speech_ranges(np.array([0, 0, .5, 1, .2, 0, 0, .9]), 0.0, 1.0)
    [(2, 4), (7, 7)]
    """
    low, high = _check_levels(low, high)
    tolerance = _check_fraction("tolerance", tolerance, 0.0, 1.0, low_open=False)
    x = _curve(v, "mouth values")
    return _runs(x - low > tolerance * (high - low))


def _pick(seed: int, range_start: int, hold: int, choices: Sequence[Shape]) -> Shape:
    """A uniform pick among ``choices`` determined by the seed and the hold's place.

    ``blake2b(f"{seed}:{range_start}:{hold}")`` (8-byte digest, big-endian)
    modulo ``len(choices)``; the same on every platform and library version.
    """
    digest = hashlib.blake2b(f"{seed}:{range_start}:{hold}".encode("ascii"), digest_size=8).digest()
    return choices[int.from_bytes(digest, "big") % len(choices)]


def mouth_track(
    n_frames: int, ranges: Sequence[tuple[int, int]], n_mouth: int = 3, seed: int = 0
) -> list[Shape]:
    """The mouth drawing of every frame: random closed/mid/open holds inside speech.

    Inside each range ``(s, e)`` the frames are cut into holds of ``n_mouth``
    frames starting at ``s`` (the last one cut short at ``e``). Hold ``h`` of
    the range shows a shape drawn uniformly from the allowed ones: mid or
    open for the first hold, any shape but the previous hold's for the
    others (so two consecutive holds never match). Allowed shapes are taken
    in the order closed, mid, open and one is chosen by
    ``blake2b(f"{seed}:{s}:{h}") mod 2`` (see ``_pick``): the seed and the
    range's own start decide, so the track is reproducible across platforms
    and library versions, and adding another range elsewhere changes nothing
    in this one. Frames outside every range are closed.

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
    Speech on frames 2-11, on 3s (the last hold is cut to one frame):

    >>> [s.value[0] for s in mouth_track(14, [(2, 11)], n_mouth=3)]
    ['c', 'c', 'o', 'o', 'o', 'm', 'm', 'm', 'c', 'c', 'c', 'm', 'c', 'c']
    """
    n_frames = _check_count("n_frames", n_frames)
    n_mouth = _check_count("n_mouth", n_mouth)
    if not is_int(seed):
        raise SettingsError(f"seed must be an integer (got {show(seed)})")
    seed = int(seed)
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

    track = [Shape.CLOSED] * n_frames
    for s, e in checked:
        previous: Shape | None = None
        for hold, first in enumerate(range(s, e + 1, n_mouth)):
            banned = Shape.CLOSED if previous is None else previous
            shape = _pick(seed, s, hold, [sh for sh in Shape if sh is not banned])
            stop = min(first + n_mouth, e + 1)
            track[first:stop] = [shape] * (stop - first)
            previous = shape
    return track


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


def find_blinks(v: np.ndarray, low: float, high: float, tolerance: float = 0.05) -> list[Blink]:
    """Find the blinks of one eye channel.

    With ``t = tolerance * (high - low)``, a frame is *closed* when
    ``v <= low + t`` and *open* when ``v >= high - t``. Each maximal closed
    run ``[c_start, c_end]`` is a blink; closed runs that are not separated
    by an open frame (the eye does not open in between) form **one** blink
    from the first run's start to the last run's end. Its closing starts the
    frame after the last open frame before ``c_start`` and its
    ``open_frame`` is the first open frame after ``c_end`` (``len(v)`` when
    the eye never reopens). Blinks whose windows would overlap (the mid
    drawing of one reaching into the closing of the next) are merged as in
    :func:`merge_blinks`, so the result never overlaps.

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
    """
    low, high = _check_levels(low, high)
    tolerance = _check_fraction("tolerance", tolerance, 0.0, 0.5, low_open=False)
    x = _curve(v, "eye values")
    n = len(x)
    if n == 0:
        return []
    t = tolerance * (high - low)
    closed = x <= low + t
    is_open = x >= high - t
    open_frames = np.flatnonzero(is_open)
    groups: list[list[int]] = []
    for s, e in _runs(closed):
        if groups and not is_open[groups[-1][1] + 1 : s].any():
            groups[-1][1] = e
        else:
            groups.append([s, e])
    blinks = []
    for s, e in groups:
        i = np.searchsorted(open_frames, s)  # open frames before s: open_frames[:i]
        closing_start = int(open_frames[i - 1]) + 1 if i > 0 else s
        j = np.searchsorted(open_frames, e + 1)
        open_frame = int(open_frames[j]) if j < open_frames.size else n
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
