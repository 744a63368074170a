"""Body timing: the frame-time map of limited animation (keys, holds, tame/tsume spacing).

Everything here is pure: plain values in, new immutable values out, no I/O.
Output frames are integers on a 24 fps base; a *source time* ``tau`` is a
float frame number of the smooth motion. The model is the Holds and Spacing sections of
``docs/timing-model.md``:

* a shot is cut into segments by keys ``k_0 = 0 < k_1 < ... < k_m = N - 1``;
* a segment ``[a, b)`` of ``L = b - a`` frames on ``n``\\ s has
  ``D = max(1, L // n)`` drawings (``D = 1`` for nakanashi): the key, held
  ``n + L mod n`` frames (all ``L`` when ``D = 1``), then ``D - 1``
  inbetweens held ``n`` frames each, phased from the key;
* drawing ``j`` shows the source at ``tau_j = a + L * u_j`` where ``u`` is the
  spacing chart (:func:`spacing_chart`);
* the last key ``k_m`` shows ``tau = k_m`` on its own (single) frame.

Holds and spacing only: where the keys come from (found in a baked motion,
or merged from point times) is `sakuga_render.keys`.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from sakuga_render import checks
from sakuga_render.checks import check_count, is_int, is_real, show
from sakuga_render.errors import SegmentOverrideError, SettingsError, did_you_mean

__all__ = [
    "Spacing",
    "SegmentSpec",
    "SegmentTiming",
    "drawings_in_segment",
    "spacing_chart",
    "segment_holds",
    "normalize_keys",
    "TimeMap",
    "body_time_map",
    "identity_time_map",
]


# ---------------------------------------------------------------------------
# small validation helpers





def _whole_frame(value: object) -> int | None:
    """``value`` as an ``int`` frame when it is a whole number, else ``None``.

    Integers and integral finite floats (``12.0``) are whole frames; ``12.5``,
    NaN, infinities, bools and strings are not.
    """
    if is_int(value):
        return int(value)
    if is_real(value):
        f = float(value)
        if f.is_integer():  # False for NaN and the infinities too
            return int(f)
    return None


# ---------------------------------------------------------------------------
# segment settings


class Spacing(str, enum.Enum):
    """How the inbetweens of a segment are spaced in source time.

    ``EVEN`` 均等割り, ``TAME`` タメ (bunched toward the start key: slow out),
    ``TSUME`` ツメ (bunched toward the end key: slow in), ``BOTH`` (tame into
    the middle, tsume out of it), ``NAKANASHI`` 中無し (no inbetweens: the key
    is held until the next key).
    """

    EVEN = "even"
    TAME = "tame"
    TSUME = "tsume"
    BOTH = "both"
    NAKANASHI = "nakanashi"


_SPACING_NAMES = ", ".join(s.value for s in Spacing)


@dataclass(frozen=True)
class SegmentSpec:
    """The timing of one segment between two keys.

    Parameters
    ----------
    koma : int
        ``n``, frames each drawing is held ("on ``n``\\ s", counted at 24 fps);
        an integer ``>= 1`` (``bool`` is refused).
    spacing : Spacing or str
        The spacing chart of the inbetweens; a string is converted to
        :class:`Spacing`.
    tame : float
        ``s_a``, the tame strength used by ``TAME`` and ``BOTH``: each drawing
        toward the start key covers ``1/s_a`` of the way of the one after it.
        Finite and ``> 1`` (only checked when the spacing uses it).
    tsume : float
        ``s_b``, the tsume strength used by ``TSUME`` and ``BOTH``; finite and
        ``> 1`` (only checked when the spacing uses it).

    Raises
    ------
    SettingsError
        With a one-line message naming the bad value, e.g.
        ``koma must be an integer >= 1 (got 0)`` or ``tame strength must be
        > 1 (got 1.0); use spacing 'even' for evenly spaced inbetweens``.

    Examples
    --------
    >>> SegmentSpec(koma=2, spacing="tsume", tsume=3).spacing
    <Spacing.TSUME: 'tsume'>
    >>> SegmentSpec(koma=0)
    Traceback (most recent call last):
    ...
    sakuga_render.errors.SettingsError: koma must be an integer >= 1 (got 0)
    """

    koma: int = 3
    spacing: Spacing = Spacing.EVEN
    tame: float = 2.0
    tsume: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "koma", int(checks.KOMA.check(self.koma)))
        spacing = self.spacing
        if not isinstance(spacing, Spacing):
            try:
                spacing = Spacing(spacing)
            except ValueError:
                hint = did_you_mean(spacing, [s.value for s in Spacing]) if isinstance(spacing, str) else ""
                raise SettingsError(
                    f"spacing must be one of {_SPACING_NAMES} (got {show(spacing)}){hint}"
                ) from None
            object.__setattr__(self, "spacing", spacing)
        uses = {
            Spacing.TAME: ("tame",),
            Spacing.TSUME: ("tsume",),
            Spacing.BOTH: ("tame", "tsume"),
        }.get(spacing, ())
        for name in uses:
            rule = checks.TAME if name == "tame" else checks.TSUME
            object.__setattr__(self, name, float(rule.check(getattr(self, name))))


def _check_spec(spec: object, what: str) -> SegmentSpec:
    if not isinstance(spec, SegmentSpec):
        raise SettingsError(f"{what} must be a SegmentSpec (got {type(spec).__name__})")
    return spec


# ---------------------------------------------------------------------------
# one segment


@dataclass(frozen=True, kw_only=True)
class SegmentTiming:
    """What settings that time segments share (the shot-wide timing and a timing layer).

    The fields and their defaults, given by keyword: ``keys`` (None: automatic,
    the body channels' keyframe times or keys found in a baked motion),
    ``keys_min_spacing``, ``koma``, ``spacing``, ``tame``, ``tsume`` and
    ``segments`` (segment start key -> the fields it overrides, a subset of
    koma/spacing/tame/tsume). A subclass (a frozen dataclass) adds its own
    fields; this turns the timing into `SegmentSpec` values for
    `body_time_map` and renders it for the plan (`timing_json`).
    """

    keys: tuple[int, ...] | None = None
    keys_min_spacing: int = 6
    koma: int = 3
    spacing: Spacing = Spacing.EVEN
    tame: float = 2.0
    tsume: float = 2.0
    segments: tuple[tuple[int, tuple[tuple[str, Any], ...]], ...] = ()

    def timing_json(self) -> dict[str, Any]:
        """The timing fields as the plan reports them (``keys`` ``"auto"`` when automatic)."""
        return {
            "keys": list(self.keys) if self.keys is not None else "auto",
            "keys_min_spacing": self.keys_min_spacing,
            "koma": self.koma, "spacing": self.spacing.value,
            "tame": self.tame, "tsume": self.tsume,
            "segments": [{"key": k, **{f: (v.value if isinstance(v, Spacing) else v)
                                       for f, v in fields}} for k, fields in self.segments],
        }

    def default_spec(self) -> SegmentSpec:
        """The timing of every segment without an override."""
        return SegmentSpec(self.koma, self.spacing, self.tame, self.tsume)

    def segment_specs(self) -> dict[int, SegmentSpec]:
        """The overridden segments' timing, by start key."""
        base = {"koma": self.koma, "spacing": self.spacing, "tame": self.tame, "tsume": self.tsume}
        return {k: SegmentSpec(**{**base, **dict(fields)}) for k, fields in self.segments}


def drawings_in_segment(length: int, spec: SegmentSpec) -> int:
    """Number of drawings ``D`` in a segment of ``length`` frames.

    ``D = max(1, length // n)`` for ``n = spec.koma``, and ``D = 1`` for
    nakanashi. Drawing 0 is the start key; drawings ``1 .. D-1`` are
    inbetweens; the end key belongs to the next segment.

    Parameters
    ----------
    length : int
        ``L = b - a``, the segment's length in frames (``>= 1``).
    spec : SegmentSpec
        The segment's timing.

    Returns
    -------
    int
        ``D >= 1``.

    Examples
    --------
    >>> drawings_in_segment(10, SegmentSpec(koma=3))
    3
    >>> drawings_in_segment(2, SegmentSpec(koma=3))
    1
    >>> drawings_in_segment(10, SegmentSpec(koma=1, spacing="nakanashi"))
    1
    """
    length = check_count("segment length", length)
    spec = _check_spec(spec, "spec")
    if spec.spacing is Spacing.NAKANASHI:
        return 1
    return max(1, length // spec.koma)


def spacing_chart(n_drawings: int, spec: SegmentSpec) -> np.ndarray:
    """The spacing chart ``u_0 .. u_{D-1}`` of a segment with ``D`` drawings.

    ``u_0 = 0`` (the key) and, for the inbetweens ``1 <= j <= D-1``:

    ============  ===============================================================
    spacing       ``u_j``
    ============  ===============================================================
    even          ``j / D``
    tame ``s``    ``s**(j - D)``
    tsume ``s``   ``1 - s**(-j)``
    both          ``c = D/2``: ``0.5 * s_a**(j - c)`` if ``j <= c``,
                  else ``1 - 0.5 * s_b**(c - j)``
    nakanashi     (no inbetweens: ``D`` is 1)
    ============  ===============================================================

    Mathematically ``0 = u_0 < u_1 < ... < u_{D-1} < 1``. Tame is tsume played
    backwards (``u_j^tame = 1 - u_{D-j}^tsume``), and ``both`` with
    ``s_a = s_b`` is symmetric (``u_j + u_{D-j} = 1``) also for odd ``D``,
    where the paper duplicated the middle drawing (model deviation).

    Parameters
    ----------
    n_drawings : int
        ``D >= 1``, e.g. from :func:`drawings_in_segment`.
    spec : SegmentSpec
        Supplies the spacing and the strengths.

    Returns
    -------
    numpy.ndarray
        float64 array of length ``D``.

    Notes
    -----
    With a strength ``s`` and many drawings (on 1s, long segments) the chart
    values nearest a key differ from it by ``s**(-D)``, which can be below
    float64 resolution: they are then *equal* to ``0`` or ``1`` in floating
    point, though the drawings still exist (they show the key's pose).

    Examples
    --------
    The animator's halving chart, 12 frames on 2s with tsume 2:

    >>> spacing_chart(6, SegmentSpec(koma=2, spacing="tsume")).tolist()
    [0.0, 0.5, 0.75, 0.875, 0.9375, 0.96875]
    >>> spacing_chart(6, SegmentSpec(koma=2, spacing="both")).tolist()
    [0.0, 0.125, 0.25, 0.5, 0.75, 0.875]
    """
    d = check_count("n_drawings", n_drawings)
    spec = _check_spec(spec, "spec")
    sp = spec.spacing
    if sp is Spacing.NAKANASHI and d != 1:
        raise SettingsError(f"nakanashi has one drawing per segment (got n_drawings {d})")
    j = np.arange(d, dtype=np.float64)  # D = 1 (nakanashi): u_0 = 0 below, on any branch
    if sp is Spacing.EVEN:
        u = j / d
    elif sp is Spacing.TAME:
        u = spec.tame ** (j - d)
    elif sp is Spacing.TSUME:
        u = 1.0 - spec.tsume ** (-j)
    else:  # BOTH
        # each half on its own elements: the other half's power would overflow (np.where
        # evaluates both), e.g. with a strength of 1e300 or thousands of drawings
        # (both halves give 0.5 at j = c: the middle drawing is in the first)
        c = d / 2.0
        m = d // 2 + 1  # the first half, j <= c
        u = np.empty_like(j)
        u[:m] = 0.5 * spec.tame ** (j[:m] - c)
        u[m:] = 1.0 - 0.5 * spec.tsume ** (c - j[m:])
    u[0] = 0.0
    return u


def segment_holds(length: int, spec: SegmentSpec) -> list[int]:
    """Hold lengths (frames) of the drawings of one segment, key first.

    Every inbetween is held exactly ``n`` frames; the key is held
    ``n + (L - D*n)`` frames, i.e. ``n + L mod n`` (so ``n .. 2n-1``), or all
    ``L`` frames when ``D = 1``. Holds are phased from the key (model
    deviation: the paper's global ``floor(G/n)`` grid gives 1- and 4-frame
    holds where keys fall off the grid). Integer arithmetic; the holds sum to
    ``L``.

    Parameters
    ----------
    length : int
        ``L >= 1`` frames.
    spec : SegmentSpec
        The segment's timing.

    Returns
    -------
    list of int
        ``D`` hold lengths.

    Examples
    --------
    >>> segment_holds(10, SegmentSpec(koma=3))
    [4, 3, 3]
    >>> segment_holds(12, SegmentSpec(koma=2))
    [2, 2, 2, 2, 2, 2]
    >>> segment_holds(2, SegmentSpec(koma=3))
    [2]
    """
    d = drawings_in_segment(length, spec)
    n = spec.koma  # D = 1 (a short segment, nakanashi): the key holds n + (L - n) = L frames
    return [n + (int(length) - d * n)] + [n] * (d - 1)


def _drawing_times(a: int, b: int, d: int, spec: SegmentSpec) -> np.ndarray:
    """Source times ``tau_j = a + L*u_j`` of a segment's ``d`` drawings.

    The same values as ``a + L * spacing_chart(d, spec)`` up to rounding, but
    computed without cancellation: even spacing as ``a + (L*j)/D`` (so on 1s
    ``tau_j`` is exactly ``a + j``), and the drawings near the end key as
    ``b - L*(1 - u_j)``.
    """
    length = b - a
    j = np.arange(d, dtype=np.float64)
    sp = spec.spacing
    if sp is Spacing.NAKANASHI:  # one drawing (so is every segment of D = 1: tau_0 = a below)
        return np.array([float(a)])
    if sp is Spacing.EVEN:
        tau = a + (length * j) / d
    elif sp is Spacing.TAME:
        tau = a + length * spec.tame ** (j - d)
    elif sp is Spacing.TSUME:
        tau = b - length * spec.tsume ** (-j)
    else:  # BOTH
        c = d / 2.0
        m = d // 2 + 1  # the first half, j <= c; each half on its own (see spacing_chart)
        tau = np.empty_like(j)
        tau[:m] = a + length * (0.5 * spec.tame ** (j[:m] - c))
        tau[m:] = b - length * (0.5 * spec.tsume ** (c - j[m:]))
    tau[0] = float(a)
    return tau


# ---------------------------------------------------------------------------
# keys and the whole-shot time map


def normalize_keys(keys: Sequence[int], n_frames: int) -> tuple[int, ...]:
    """Validate key frames and add the shot's first and last frame.

    Parameters
    ----------
    keys : sequence of int
        Key frames in increasing order. Whole-number floats (``12.0``) are
        accepted; 0 and ``n_frames - 1`` may be left out.
    n_frames : int
        Frames in the shot (``>= 1``); frames are ``0 .. n_frames - 1``.

    Returns
    -------
    tuple of int
        ``(0, ..., n_frames - 1)``, strictly increasing.

    Raises
    ------
    SettingsError
        ``key 12.5 is not a whole frame number`` (also NaN, inf, bool,
        strings), ``key 120 is outside the shot (frames 0-100)``,
        ``key 10 is listed twice``, ``keys must be in increasing order
        (25 comes after 35)``; checked in that order.

    Examples
    --------
    >>> normalize_keys([10, 25], 101)
    (0, 10, 25, 100)
    >>> normalize_keys([35, 25], 101)
    Traceback (most recent call last):
    ...
    sakuga_render.errors.SettingsError: keys must be in increasing order (25 comes after 35)
    """
    n_frames = check_count("n_frames", n_frames)
    last = n_frames - 1
    frames: list[int] = []
    for value in list(keys):
        frame = _whole_frame(value)
        if frame is None:
            raise SettingsError(f"key {show(value)} is not a whole frame number", field="keys")
        if not 0 <= frame <= last:
            raise SettingsError(f"key {frame} is outside the shot (frames 0-{last})", field="keys")
        frames.append(frame)
    seen: set[int] = set()
    for frame in frames:
        if frame in seen:
            raise SettingsError(f"key {frame} is listed twice", field="keys")
        seen.add(frame)
    for before, after in zip(frames, frames[1:]):
        if after < before:
            raise SettingsError(f"keys must be in increasing order ({after} comes after {before})",
                                field="keys")
    if not frames or frames[0] != 0:
        frames.insert(0, 0)
    if frames[-1] != last:
        frames.append(last)
    return tuple(frames)


def _frozen(array: np.ndarray, dtype: type) -> np.ndarray:
    out: np.ndarray = np.array(array, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class TimeMap:
    """Which source time every output frame shows, and which drawing it is.

    Attributes
    ----------
    keys : tuple of int
        The key frames, ``0`` first and ``n_frames - 1`` last.
    tau : numpy.ndarray
        float64, length ``n_frames``: the source time (float frame) sampled
        for each output frame.
    drawing : numpy.ndarray
        int64 body drawing number per frame, 1-based; it increments on each
        frame where a new drawing starts.
    starts : numpy.ndarray
        bool: this frame starts a new drawing.
    is_key : numpy.ndarray
        bool: this frame shows a key drawing (every frame of the key's hold).

    The arrays are read-only copies. Two maps are equal when all fields are.
    """

    keys: tuple[int, ...]
    tau: np.ndarray
    drawing: np.ndarray
    starts: np.ndarray
    is_key: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "keys", tuple(int(k) for k in self.keys))
        object.__setattr__(self, "tau", _frozen(self.tau, np.float64))
        object.__setattr__(self, "drawing", _frozen(self.drawing, np.int64))
        object.__setattr__(self, "starts", _frozen(self.starts, np.bool_))
        object.__setattr__(self, "is_key", _frozen(self.is_key, np.bool_))
        n = self.tau.shape
        if len(n) != 1 or any(a.shape != n for a in (self.drawing, self.starts, self.is_key)):
            raise ValueError("TimeMap arrays must be one-dimensional and of equal length")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TimeMap):
            return NotImplemented
        return (
            self.keys == other.keys
            and np.array_equal(self.tau, other.tau)
            and np.array_equal(self.drawing, other.drawing)
            and np.array_equal(self.starts, other.starts)
            and np.array_equal(self.is_key, other.is_key)
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def n_frames(self) -> int:
        """Number of output frames."""
        return int(self.tau.shape[0])

    @property
    def n_drawings(self) -> int:
        """Number of body drawings (the last drawing number)."""
        return int(self.starts.sum())

    @property
    def start_frames(self) -> np.ndarray:
        """int64 frames where a drawing starts (the exposure sheet's marks)."""
        return np.flatnonzero(self.starts).astype(np.int64)

    @property
    def holds(self) -> np.ndarray:
        """int64 hold length (frames) of each drawing, in order."""
        s = self.start_frames
        return np.diff(np.append(s, self.n_frames)).astype(np.int64)

    def sample(self, curve: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """``curve(tau)``: ``curve`` (elementwise, e.g. a channel's ``evaluate``) is called once
        on the distinct source times, as the frames of a held drawing share theirs (on 3s a
        third of the work).

        >>> identity_time_map(3).sample(lambda t: 2 * t).tolist()
        [0.0, 2.0, 4.0]
        """
        times, where = self._distinct_times
        return np.asarray(curve(times))[where]

    @cached_property
    def _distinct_times(self) -> tuple[np.ndarray, np.ndarray]:
        """The distinct values of ``tau`` (told apart by their bits) and where each frame's is."""
        distinct, where = np.unique(self.tau.view(np.int64), return_inverse=True)
        return distinct.view(np.float64), where.reshape(-1)


def body_time_map(
    keys: Sequence[int],
    n_frames: int,
    default: SegmentSpec,
    segments: Mapping[int, SegmentSpec] | None = None,
) -> TimeMap:
    """The body time map ``tau(i)`` of a shot: holds and spacing per segment.

    Parameters
    ----------
    keys : sequence of int
        Key frames (see :func:`normalize_keys`; 0 and ``n_frames - 1`` are
        added when missing).
    n_frames : int
        Frames in the shot, ``>= 1``.
    default : SegmentSpec
        Timing of every segment without an override.
    segments : mapping of int to SegmentSpec, optional
        Overrides for the segment that **starts** at that key frame.

    Returns
    -------
    TimeMap
        For a segment ``[a, b)`` with holds ``h_0 .. h_{D-1}``
        (:func:`segment_holds`), drawing ``j`` covers its ``h_j`` frames with
        ``tau = a + L*u_j``; the last key shows ``tau = k_m`` on its own
        frame.

    Raises
    ------
    SettingsError
        For bad keys (see :func:`normalize_keys`), and
        ``segment override at frame 12 does not start a segment (keys: 0, 10,
        25)`` when an override's frame is not a key or is the last key.

    Examples
    --------
    Twelve frames on 2s with tame 2, then the end key:

    >>> tm = body_time_map([0, 12], 13, SegmentSpec(koma=2, spacing="tame"))
    >>> tm.tau.tolist()
    [0.0, 0.0, 0.375, 0.375, 0.75, 0.75, 1.5, 1.5, 3.0, 3.0, 6.0, 6.0, 12.0]
    >>> tm.drawing.tolist()
    [1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7]
    >>> tm.holds.tolist()
    [2, 2, 2, 2, 2, 2, 1]
    """
    keys = normalize_keys(keys, n_frames)
    default = _check_spec(default, "default")
    overrides: dict[int, SegmentSpec] = {}
    starts_of_segments = set(keys[:-1])
    key_list = ", ".join(str(k) for k in keys)
    for frame, spec in (segments or {}).items():
        whole = _whole_frame(frame)
        if whole is None:  # not a frame at all: nothing to add to the keys
            raise SettingsError(f"segment override at frame {show(frame)} does not start a "
                                f"segment (keys: {key_list})", field="segments")
        if whole not in starts_of_segments:
            raise SegmentOverrideError(
                f"segment override at frame {whole} does not start a segment (keys: {key_list})",
                frame=whole)
        overrides[whole] = _check_spec(spec, f"segment override at frame {whole}")

    n = keys[-1] + 1
    tau = np.empty(n, dtype=np.float64)
    starts = np.zeros(n, dtype=np.bool_)
    is_key = np.zeros(n, dtype=np.bool_)
    for a, b in zip(keys, keys[1:]):
        spec = overrides.get(a, default)
        holds = segment_holds(b - a, spec)
        times = _drawing_times(a, b, len(holds), spec)
        frame = a
        for hold, t in zip(holds, times):
            tau[frame : frame + hold] = t
            starts[frame] = True
            frame += hold
        is_key[a : a + holds[0]] = True
    last = keys[-1]
    tau[last] = float(last)
    starts[last] = True
    is_key[last] = True
    return TimeMap(keys=keys, tau=tau, drawing=np.cumsum(starts), starts=starts, is_key=is_key)


def identity_time_map(n_frames: int) -> TimeMap:
    """The smooth render: ``tau(i) = i`` and every frame is its own drawing.

    Equal to ``body_time_map([], n_frames, SegmentSpec(koma=1))`` (model
    invariant 5): keys are the first and last frame.

    Examples
    --------
    >>> identity_time_map(4).tau.tolist()
    [0.0, 1.0, 2.0, 3.0]
    """
    n_frames = check_count("n_frames", n_frames)
    keys = normalize_keys((), n_frames)
    is_key = np.zeros(n_frames, dtype=np.bool_)
    is_key[list(keys)] = True
    return TimeMap(
        keys=keys,
        tau=np.arange(n_frames, dtype=np.float64),
        drawing=np.arange(1, n_frames + 1, dtype=np.int64),
        starts=np.ones(n_frames, dtype=np.bool_),
        is_key=is_key,
    )
