"""The eyes: the blink pattern (瞬き) of the eye-open channels, on three drawings.

Pure functions over numpy arrays and immutable values, no I/O. The model is
the Eyes section of ``docs/timing-model.md``: every closed run of an eye
channel is a blink (:func:`find_blinks`); the blinks of both eyes are merged
so left and right stay in sync (:func:`merge_blinks`); in a blink the closing
frames snap to open, the eye stays closed, shows the mid drawing for exactly
``n_eye`` frames (``n_eye`` from the blink's speed, paper eq. 7) and opens
(:func:`eye_track`, :func:`repaint_eye`). :func:`plan_eyes` is the eyes' part
of `sakuga_render.plan.build_plan`.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..channels import ChannelPlan
from ..errors import SettingsError
from ..interfaces import MotionSource
from ..motion import Target
from ..checks import is_int, show
from ..rig import Parameter, Role
from ..checks import check_count, true_runs
from ..shapes import Shape, check_curve, check_fraction, check_levels, levels
from ..shot import SakugaSettings
from ..timing import TimeMap

__all__ = [
    "eye_koma",
    "Blink",
    "BLINK_GAP_FRAMES",
    "rest_level",
    "find_blinks",
    "merge_blinks",
    "eye_track",
    "blink_open_level",
    "repaint_eye",
    "EyePlan",
    "found_blinks",
    "motion_blinks",
    "plan_eyes",
]


def eye_koma(o_term: int) -> int:
    """The eye's koma ``n_eye`` from the blink length ``O_term`` (paper eq. 7).

    ``1`` if ``O_term <= 3``, ``2`` if ``3 < O_term <= 5``, else ``3``: fast
    blinks get a one-frame mid drawing, slow ones a longer one.

    Examples
    --------
    >>> [eye_koma(t) for t in (1, 3, 4, 5, 6, 20)]
    [1, 1, 2, 2, 3, 3]
    """
    o_term = check_count("o_term", o_term, minimum=0)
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
        n_frames = check_count("n_frames", n_frames)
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


def _walk(x: np.ndarray, i: int, forward: bool, eps: float) -> int:
    """From frame ``i`` follow the curve forward (or back) while it rises.

    The walk steps to the next frame while that frame is not lower (within
    ``eps``) and the curve rises above ``x[i] + eps`` within the next
    :data:`_WALK_LOOKAHEAD` frames: on the next frame itself, or after a flat
    step of up to two frames (an eased opening that pauses). Returns the frame
    where the rise stops.
    """
    for j in range(i + 1, len(x)) if forward else range(i - 1, -1, -1):
        ahead = x[j:j + _WALK_LOOKAHEAD] if forward else x[max(j - _WALK_LOOKAHEAD + 1, 0):i]
        if not (x[j] >= x[i] - eps and ahead.max() > x[i] + eps):
            break
        i = j
    return i


def _walk_back(x: np.ndarray, i: int, eps: float) -> int:
    """From frame ``i`` go back while the curve keeps rising backwards (it was descending
    towards ``i``); the frame where that stops, the top of the descent."""
    return _walk(x, i, False, eps)


def _walk_forward(x: np.ndarray, i: int, eps: float) -> int:
    """From frame ``i`` go forward while the curve keeps rising; the top of the rise."""
    return _walk(x, i, True, eps)


def rest_level(v: np.ndarray, low: float, high: float) -> float:
    """The eye's resting open level: the median of the frames more than half open.

    Robust to a rare wide-eyed peak (an eye resting at 1.0 that goes to 1.2
    once rests at 1.0), unlike the motion's maximum.

    >>> rest_level(np.array([1.0, 1.0, 1.2, 0.0, 1.0]), 0.0, 1.2)
    1.0
    """
    low, high = check_levels(low, high)
    x = check_curve(np.ravel(v), "eye values")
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
    low, high = check_levels(low, high)
    tolerance = check_fraction("tolerance", tolerance, 0.0, 0.5, low_open=False)
    x = check_curve(v, "eye values")
    n = len(x)
    if n == 0:
        return []
    t = tolerance * (high - low)
    eps = 1e-9 * (high - low)
    rest = rest_level(x, low, high)

    def pre_level(s: int) -> float | None:
        return None if s == 0 else float(x[_walk_back(x, s - 1, eps)])

    groups: list[list[int]] = []
    for s, e in true_runs(x <= low + t):
        if groups:
            gap = x[groups[-1][1] + 1 : s]
            pre = pre_level(groups[-1][0])
            ref = rest if pre is None else min(pre, rest)
            half = np.count_nonzero(gap > low + 0.5 * (ref - low))
            if not (gap.max() >= ref - t or half >= BLINK_GAP_FRAMES):  # (runs are apart)
                groups[-1][1] = e
                continue
        groups.append([s, e])
    blinks = []
    for s, e in groups:
        pre = pre_level(s)
        if pre is None:
            closing_start = s
        else:  # the last open frame: the top of the descent is one, so it is the top or after it
            closing_start = int(np.flatnonzero(x[:s] >= pre - t)[-1]) + 1
        if e == n - 1:
            open_frame = n
        else:
            peak = _walk_forward(x, e + 1, eps)
            ref = float(x[peak]) if pre is None else min(pre, float(x[peak]))
            if peak == n - 1 and pre is not None and x[peak] < pre - t:
                open_frame = n  # still opening when the motion ends: not open again
            else:
                # the first open frame (the top of the rise is one: ref <= x[peak])
                open_frame = e + 1 + int(np.flatnonzero(x[e + 1 : peak + 1] >= ref - t)[0])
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
    n_frames = check_count("n_frames", n_frames)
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
    n_frames = check_count("n_frames", n_frames)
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
    x = check_curve(v, "eye values")
    if blink.closing_start > 0:
        return float(x[blink.closing_start - 1])
    if blink.open_frame < len(x):
        eps = 1e-9 * max(1.0, float(np.abs(x).max()))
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
    r_mid = check_fraction("r_mid", r_mid, 0.0, 1.0, low_open=True)
    x = check_curve(smooth, "eye values")
    n = len(x)
    values = np.array(check_curve(at_body, "eye values at body times"), dtype=np.float64, copy=True)
    tau = check_curve(tau, "body times")
    track = eye_track(n, blinks)
    shapes: list[Shape | None] = list(track)
    level_at = np.full(n, np.nan)  # the open level of the window painting each frame (NaN: none)
    for b in sorted(blinks, key=lambda b: b.closing_start):
        # when the previous blink painted the last open frame (the eye reopened for it and
        # closes again at once), its open level is this one's: the frames between the two
        # blinks show one open value
        before = level_at[b.closing_start - 1] if b.closing_start else np.nan
        level = blink_open_level(x, b, high) if np.isnan(before) else float(before)
        level_of = {Shape.CLOSED: float(low), Shape.MID: float(low) + r_mid * (level - float(low)),
                    Shape.OPEN: level}
        # from the last open frame (repainted alike when the previous blink painted it: the
        # same open level and shape)
        # to the first open frame after it when that is after the mid drawing (the window
        # ends on the frame before it) and in the shot, else to the window's end
        first = max(b.closing_start - 1, 0)
        last = max(b.end, min(b.open_frame, n - 1))
        for f in range(first, last + 1):
            shape = track[f] or Shape.OPEN
            shapes[f] = shape
            values[f] = level_of[shape]
        level_at[first:last + 1] = level
    painted = ~np.isnan(level_at)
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
        for run in np.split(np.arange(n), cut):  # each run is free or painted throughout
            if free[run].all():
                values[run] = max(float(values[run].max()), float(x[run].max()))
    return values, shapes


# ---------------------------------------------------------------------------
# the eyes of a shot


@dataclass(frozen=True)
class EyePlan:
    """The eyes of a planned shot, beside their channels (role ``eye``): the blinks, per
    blink the eye parameters taking part in it, and why each blink is there (``motion``: found
    in the eye curves; ``dart``, ``turn``: asked for by the gaze, `sakuga_render.face.gaze`)."""

    blinks: tuple[Blink, ...] = ()
    blink_channels: tuple[tuple[str, ...], ...] = ()
    reasons: tuple[str, ...] = ()


def _eye_curves(parameters: Sequence[Parameter], motion: MotionSource, settings: SakugaSettings,
                every: bool = False) -> list[tuple[Target, np.ndarray, tuple[float, float, float]]]:
    """``(target, smooth values, levels)`` of the animated eye parameters (``every``: of all
    eye parameters, an unanimated one at its default)."""
    n = motion.n_frames
    frames = np.arange(n, dtype=np.float64)
    out = []
    for p in parameters:
        if p.role is not Role.EYE_OPEN:
            continue
        target = Target("parameter", p.name)
        channel = motion.channel(target)
        if channel is None and not every:
            continue
        smooth_v = channel.evaluate(frames) if channel is not None else np.full(n, p.default)
        out.append((target, smooth_v, levels(smooth_v, p.min, p.max, settings.eyes.r_mid)))
    return out


def motion_blinks(parameters: Sequence[Parameter], motion: MotionSource,
                  settings: SakugaSettings) -> dict[Target, list[Blink]]:
    """The blinks :func:`find_blinks` finds in each animated eye curve, by its target (none
    when smooth): found once a plan, for the gaze (`found_blinks`) and the eyes
    (:func:`plan_eyes`)."""
    if settings.smooth:
        return {}
    return {t: find_blinks(v, lv[0], lv[2], settings.eyes.tolerance)
            for t, v, lv in _eye_curves(parameters, motion, settings)}


def found_blinks(parameters: Sequence[Parameter], motion: MotionSource,
                 settings: SakugaSettings, found: Mapping[Target, list[Blink]] | None = None
                 ) -> list[Blink]:
    """The blinks of the motion's eye curves, shared across the eyes (none when smooth);
    ``found``: the blinks of each curve already found (`motion_blinks`)."""
    if settings.smooth:
        return []
    per = motion_blinks(parameters, motion, settings) if found is None else found
    return [b for b, _ in _shared_blinks(list(per.values()), motion.n_frames)]


def plan_eyes(parameters: Sequence[Parameter], motion: MotionSource, settings: SakugaSettings,
              tm: TimeMap, *, added: Sequence[tuple[Blink, str]] = (),
              found: Mapping[Target, list[Blink]] | None = None
              ) -> tuple[list[ChannelPlan], EyePlan]:
    """The eye channels of a shot: blinks found per animated ``eye_open`` parameter, merged
    across channels so left and right stay in sync; the body's time map ``tm`` elsewhere.

    ``added``: blinks (with their reason) both eyes take part in besides the
    motion's, e.g. on a gaze dart or a head turn; an eye parameter the motion
    does not animate then blinks from its default. ``found``: the blinks of each
    animated eye curve already found (`motion_blinks`; else they are found here).
    """
    n = motion.n_frames
    if settings.smooth:
        return [ChannelPlan(t, "eye", v, None, lv)
                for t, v, lv in _eye_curves(parameters, motion, settings)], EyePlan()
    eye_info = _eye_curves(parameters, motion, settings, every=bool(added))
    if not eye_info:
        return [], EyePlan()
    channels: list[ChannelPlan] = []
    blink_members: list[tuple[str, list[Blink]]] = []
    per_channel = [found[t] if found is not None and t in found
                   else find_blinks(v, lv[0], lv[2], settings.eyes.tolerance)
                   for t, v, lv in eye_info]
    shared = _shared_blinks(per_channel, n)
    extra = [b for b, _ in added if not any(_overlap(b, s) for s, _ in shared)]
    why = {b: r for b, r in added}
    shared = sorted(shared + [(b, -1) for b in extra], key=lambda item: item[0].closing_start)
    blinks = [b for b, _ in shared]
    for k, ((target, smooth_v, (low, mid, high)), own) in enumerate(zip(eye_info, per_channel)):
        # this eye repaints the shared windows it takes part in (a wink stays one-eyed)
        windows = [b for b, owner in shared if owner is None]
        hit = {b for b, hits in zip(windows, _overlapping(windows, own)) if hits}
        mine = [b for b, owner in shared if (owner is None and b in hit) or owner in (k, -1)]
        channels.append(_eye_channel(motion, target, tm, mine, (low, mid, high), n,
                                     settings.eyes.r_mid, smooth_v))
        blink_members.append((target.name, mine))
    takes_part = [(name, set(mine)) for name, mine in blink_members]
    members = tuple(tuple(name for name, mine in takes_part if b in mine) for b in blinks)
    reasons = tuple(why.get(b, "motion") if owner == -1 else "motion" for b, owner in shared)
    return channels, EyePlan(tuple(blinks), members, reasons)


def _shared_blinks(per_channel: list[list[Blink]], n: int) -> list[tuple[Blink, int | None]]:
    """The blinks of all eye channels, merged across channels so left and right stay in sync.

    Overlapping blinks of the eyes become one shared window
    (`merge_blinks`), except where one eye blinks twice while the other is
    closed once (one eye winks open in the middle): there each eye keeps its
    own blinks, so an eye is never painted closed while it is open. Each item
    is ``(blink, None)`` for a shared blink or ``(blink, k)`` for one of
    channel ``k`` alone.
    """
    out: list[tuple[Blink, int | None]] = []
    merged = merge_blinks(per_channel, n)
    overlapping = [_overlapping(merged, own) for own in per_channel]
    for i, m in enumerate(merged):
        owns = [per_window[i] for per_window in overlapping]
        if any(len(o) > 1 for o in owns):
            out += sorted(((b, k) for k, o in enumerate(owns) for b in o),
                          key=lambda item: (item[0].closing_start, item[0].end, item[1]))
        else:
            out.append((m, None))
    return out


def _overlap(a: Blink, b: Blink) -> bool:
    return a.closing_start <= b.end and b.closing_start <= a.end


def _overlapping(windows: Sequence[Blink], blinks: Sequence[Blink]) -> list[list[Blink]]:
    """Per window of ``windows`` (in frame order and apart, as `merge_blinks` gives them), the
    blinks of ``blinks`` that `_overlap` it, in their order: one bisection per blink, not a
    test of every pair (a long shot has thousands of blinks)."""
    starts = [w.closing_start for w in windows]
    ends = [w.end for w in windows]
    out: list[list[Blink]] = [[] for _ in windows]
    for b in blinks:
        for i in range(bisect.bisect_left(ends, b.closing_start), bisect.bisect_right(starts, b.end)):
            out[i].append(b)
    return out


def _eye_channel(motion: MotionSource, target: Target, tm: TimeMap, blinks: list[Blink],
                 lv: tuple[float, float, float], n: int, r_mid: float,
                 smooth: np.ndarray) -> ChannelPlan:
    """An eye channel: three drawings around each blink, the body time map elsewhere
    (:func:`repaint_eye`); ``smooth`` is its curve (an unanimated eye's default)."""
    ch = motion.channel(target)
    at_body = ch.evaluate(tm.tau) if ch is not None else smooth  # unanimated: its default
    values, shapes = repaint_eye(smooth, at_body, tm.tau, blinks, lv[0], lv[2], r_mid,
                                 tm.drawing)
    return ChannelPlan(target, "eye", values, tuple(shapes), lv)
