"""Spine timelines as scalar channels: keys, curves and their evaluation under Spine's rules.

A Spine timeline is a list of keys ``(time_s, value)``; the segment leaving a
key interpolates ``linear``, ``stepped`` or along a cubic Bezier. This module
holds one scalar of a timeline (a `SpineChannel`) and evaluates it the way the
Spine runtimes do, so a pose computed here matches the official runtime:

* times are **seconds** in the file; a channel is evaluated at source times
  in **frames at 24 fps** (``t_s = frame / 24``), which is what the sakuga
  plan samples (`SpineChannel.evaluate`, `SpineChannel.key_frames`);
* before the first key the **setup value** holds (not the first key's value),
  at and after the last key its value holds;
* a Bezier segment is **not** evaluated exactly: the runtimes sample the curve
  at the ten parameter steps ``s = 0, 0.1, ..., 1`` and interpolate linearly
  between those eleven points (in time). That polyline is reproduced here.
  4.x files give the control points in absolute units (seconds, value);
  3.8 files give ``c1..c4`` normalised to the segment (``[0, 1]`` of its time
  and of its value change) and 3.7 files the same four numbers as an array;
  `bezier_from_normalised` converts them to absolute points;
* a timeline value maps to the bone's local value affinely: ``value = offset
  + factor * raw`` (rotate, translate and shear add to the setup pose, scale
  multiplies it; see `SpineChannel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..motion import Target
from ..timebase import FPS  # Spine seconds are sampled on the 24 fps output timeline

#: Parameter steps of the runtimes' Bezier polyline.
BEZIER_STEPS = 10

LINEAR = "linear"
STEPPED = "stepped"
BEZIER = "bezier"


@dataclass(frozen=True)
class Curve:
    """How the segment leaving a key interpolates.

    ``kind`` is ``linear``, ``stepped`` or ``bezier``; for a Bezier,
    ``points`` holds the control points ``(cx1, cy1, cx2, cy2)`` in absolute
    units (seconds and raw timeline value).
    """

    kind: str = LINEAR
    points: tuple[float, float, float, float] | None = None


LINEAR_CURVE = Curve()
STEPPED_CURVE = Curve(STEPPED)


def bezier_from_normalised(c1: float, c2: float, c3: float, c4: float, t0: float, v0: float,
                           t1: float, v1: float) -> Curve:
    """A 3.8 / 3.7 curve (``c1..c4`` as fractions of the segment) in absolute units.

    >>> bezier_from_normalised(0.25, 0, 0.75, 1, 0.0, 10.0, 2.0, 20.0).points
    (0.5, 10.0, 1.5, 20.0)
    """
    return Curve(BEZIER, (t0 + c1 * (t1 - t0), v0 + c2 * (v1 - v0),
                          t0 + c3 * (t1 - t0), v0 + c4 * (v1 - v0)))


def bezier_polyline(t0: float, v0: float, curve: Curve, t1: float, v1: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The eleven points ``(x, y)`` at ``s = 0, 0.1, ..., 1`` of a Bezier segment."""
    cx1, cy1, cx2, cy2 = curve.points  # type: ignore[misc]
    s = np.arange(BEZIER_STEPS + 1, dtype=np.float64) / BEZIER_STEPS
    u = 1.0 - s
    b0, b1, b2, b3 = u ** 3, 3 * u * u * s, 3 * u * s * s, s ** 3
    xs = b0 * t0 + b1 * cx1 + b2 * cx2 + b3 * t1
    ys = b0 * v0 + b1 * cy1 + b2 * cy2 + b3 * v1
    xs[0], ys[0], xs[-1], ys[-1] = t0, v0, t1, v1
    return xs, ys


def _polyline_value(t: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Interpolate the polyline at times ``t`` (inside the segment).

    As the runtimes do, the sample used is the first point (after the start)
    whose time is at or past ``t``, which also defines the value when a curve
    with control points outside the segment makes time run backwards.
    """
    ge = xs[None, 1:] >= t[:, None]
    ge[:, -1] = True  # the segment's end point closes the polyline
    i = np.argmax(ge, axis=1) + 1
    x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(x1 != x0, (t - x0) / (x1 - x0), 1.0)
    return y0 + w * (y1 - y0)


@dataclass(frozen=True)
class SpineChannel:
    """One scalar of a Spine timeline, evaluated under the runtime's rules.

    ``times`` are the keys' times in seconds (non-decreasing), ``raw`` their
    values as written in the file, ``curves[i]`` the interpolation of the
    segment leaving key ``i``. The channel's value is ``offset + factor *
    raw(t)`` (e.g. a rotate timeline: ``offset`` = the bone's setup rotation,
    a scale timeline: ``factor`` = the setup scale), clamped into ``clamp``
    when given (colours: 0..1). Before the first key it is ``setup``.
    ``step`` channels (attachments, draw order) only ever take key values.
    """

    target: Target
    times: tuple[float, ...]
    raw: tuple[float, ...]
    curves: tuple[Curve, ...]
    setup: float
    offset: float = 0.0
    factor: float = 1.0
    clamp: tuple[float, float] | None = None
    step: bool = False
    where: str = ""  # the timeline's JSON path, for messages

    @property
    def key_frames(self) -> tuple[float, ...]:
        """Key times in frames at 24 fps (what the plan's automatic keys use)."""
        return tuple(t * FPS for t in self.times)

    def raw_at_seconds(self, t: float | np.ndarray) -> np.ndarray:
        """The timeline's raw value at times ``t`` (seconds); NaN before the first key."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        times = np.asarray(self.times, dtype=np.float64)
        raw = self.raw
        out = np.full(t.shape, raw[-1], dtype=np.float64)
        out[t < times[0]] = np.nan
        seg = np.searchsorted(times, t, side="right") - 1
        for i in range(len(times) - 1):
            mask = seg == i
            if not mask.any():
                continue
            t0, t1, v0, v1 = times[i], times[i + 1], raw[i], raw[i + 1]
            curve = self.curves[i]
            if self.step or curve.kind == STEPPED or t1 <= t0:
                out[mask] = v0
            elif curve.kind == LINEAR:
                out[mask] = v0 + (t[mask] - t0) / (t1 - t0) * (v1 - v0)
            else:
                xs, ys = bezier_polyline(t0, v0, curve, t1, v1)
                out[mask] = _polyline_value(t[mask], xs, ys)
        return out

    def at_seconds(self, t: float | np.ndarray) -> np.ndarray:
        """The channel's value at times ``t`` in seconds."""
        raw = self.raw_at_seconds(t)
        before = np.isnan(raw)
        value = self.offset + self.factor * np.where(before, 0.0, raw)
        if self.clamp is not None:
            value = np.clip(value, *self.clamp)
        return np.where(before, self.setup, value)

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        """The channel's value at source times ``t`` in frames at 24 fps."""
        return self.at_seconds(np.asarray(t, dtype=np.float64) / FPS)


def wrap_degrees(delta: float) -> float:
    """A rotation change wrapped into ``[-180, 180)``, as the 3.8 runtime wraps rotate keys.

    >>> wrap_degrees(-340.0), wrap_degrees(180.0), wrap_degrees(90.0)
    (20.0, -180.0, 90.0)
    """
    return delta - 360.0 * math.floor(delta / 360.0 + 0.5)


def unwrap_rotations(values: list[float]) -> list[float]:
    """3.8 rotate keys made continuous: each step is the wrapped change from the key before.

    The 3.8 runtime turns from one key to the next the short way round
    (``wrap_degrees``); the values returned give the same angles (mod 360)
    with the same turns, as plain linear keys.

    >>> unwrap_rotations([170.0, -170.0, 170.0])
    [170.0, 190.0, 170.0]
    """
    out = list(values[:1])
    for prev, v in zip(values, values[1:]):
        out.append(out[-1] + wrap_degrees(v - prev))
    return out
