"""Live2D Cubism ``.motion3.json``: reader, curve evaluator (the SDK's rules), sakuga adapter, writer.

A motion3.json holds curves over time in **seconds** (``Meta.Fps`` is usually
30 or 60). The sakuga stage runs on integer output frames at **24 fps**, so
this module is an adapter between the two:

* :func:`read_motion3` reads and validates a file: every segment type
  (0 linear, 1 bezier, 2 stepped, 3 inverse stepped), ``Model`` /
  ``Parameter`` / ``PartOpacity`` targets, fades and ``UserData`` (kept as
  they are), and the ``Meta`` counts, which are **recounted**: real files
  carry wrong counts, so a wrong or missing count is a note, not an error.
  Bad input raises a one-line `SchemaError` naming the file, the JSON path
  and the fix.
* :meth:`Curve.evaluate` evaluates a curve at times in seconds exactly as the
  Cubism SDK's motion player selects and evaluates segments (see its
  docstring): the segment that applies at ``t`` is the first one whose end
  point is *later* than ``t``, so at a point's own time the segment that
  starts there applies; bezier segments use the normalised time as the curve
  parameter when ``Meta.AreBeziersRestricted`` is true and solve the cubic in
  time (Cardano) when it is false.
* :func:`motion_of` and :func:`rig_of` give the sakuga stage what it needs:
  a motion whose channels (`Live2DChannel`: ``target``, ``key_frames`` in
  24 fps frames, ``evaluate(frames)``) are the Parameter and PartOpacity
  curves, and the parameters with their roles (mouth, eyes) from their ids.
* :func:`converted_document` writes a plan back: every Parameter and
  PartOpacity curve becomes a **stepped** curve with one point per change, at
  the start of the 24 fps frame where the new value begins; Model curves are
  copied unchanged; curves are ordered Model, Parameter, PartOpacity; the
  counts are exact and the rest of ``Meta`` is kept. :func:`dumps` formats the
  document (one segment per line).

Conventions (``docs/live2d.md`` has the reasons):

* output frame ``i`` is the interval ``[i/24, (i+1)/24)`` s; the plan's value
  of frame ``i`` is written to start exactly at ``i/24`` and holds until the
  next change, so a runtime shows it at the frame's start instant (the SDK's
  boundary rule) and across the whole frame; the frame centre
  ``(i + 0.5)/24`` is the robust sampling instant (half a frame away from any
  change);
* ``n_frames = floor(Duration * 24 + 1e-6) + 1``: frames ``0 .. N-1`` with the
  last frame at or just before ``Duration``;
* ``Meta.Fps`` is kept (stepped curves play the same at any rate);
* Model curves (``Opacity``, ``EyeBlink``, ``LipSync``) are copied unchanged:
  they are the runtime's effect controls, not drawings.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import FADE
from ..errors import SchemaError, SettingsError, did_you_mean
from ..jsondoc import Node, load_json, one_of
from ..motion import Target
from ..rig import Parameter, Role
from ..timebase import FPS as OUTPUT_FPS
from ..timebase import FRAME_EPSILON, n_frames_of

__all__ = [
    "OUTPUT_FPS",
    "MAX_DURATION_S",
    "LINEAR",
    "BEZIER",
    "STEPPED",
    "INVERSE_STEPPED",
    "SEGMENT_NAMES",
    "TARGETS",
    "DEFAULT_MOUTH_IDS",
    "DEFAULT_EYE_IDS",
    "DEFAULT_GAZE_IDS",
    "DEFAULT_BROW_IDS",
    "RUNTIME_DEFAULT_FADE_S",
    "ModelGroups",
    "read_model3_groups",
    "Curve",
    "Motion3",
    "Live2DChannel",
    "Live2DMotion",
    "Live2DRig",
    "read_motion3",
    "motion_of",
    "rig_of",
    "n_frames_of",
    "stepped_segments",
    "count_segments",
    "converted_document",
    "dumps",
    "is_motion3",
]

#: The fade the Cubism runtimes apply when a motion has no FadeInTime / FadeOutTime (seconds).
RUNTIME_DEFAULT_FADE_S = 1.0

#: Segment type codes of the flat ``Segments`` array.
LINEAR, BEZIER, STEPPED, INVERSE_STEPPED = 0, 1, 2, 3
SEGMENT_NAMES = {LINEAR: "linear", BEZIER: "bezier", STEPPED: "stepped",
                 INVERSE_STEPPED: "inverse stepped"}
#: Curve targets, in the order a file lists (and this writer writes) them.
TARGETS = ("Model", "Parameter", "PartOpacity")
#: Parameter ids repainted as a three-shape mouth unless ``--mouth`` says otherwise (Cubism 3+ and 2).
DEFAULT_MOUTH_IDS = ("ParamMouthOpenY", "PARAM_MOUTH_OPEN_Y")
#: Parameter ids repainted with the anime blink unless ``--eyes`` says otherwise.
DEFAULT_EYE_IDS = ("ParamEyeLOpen", "ParamEyeROpen", "PARAM_EYE_L_OPEN", "PARAM_EYE_R_OPEN")
#: The Cubism standard gaze parameters (`Role.GAZE`: timed as darts, `sakuga_render.face.gaze`).
DEFAULT_GAZE_IDS = ("ParamEyeBallX", "ParamEyeBallY", "ParamEyeBallForm", "PARAM_EYE_BALL_X",
                    "PARAM_EYE_BALL_Y", "PARAM_EYE_BALL_FORM")
#: The Cubism standard brow parameters (`Role.BROW`, `sakuga_render.face.brows`).
DEFAULT_BROW_IDS = tuple(f"ParamBrow{side}{what}" for side in "LR"
                         for what in ("Y", "X", "Angle", "Form")) + tuple(
    f"PARAM_BROW_{side}_{what}" for side in "LR" for what in ("Y", "X", "ANGLE", "FORM"))

_META_COUNTS = ("CurveCount", "TotalSegmentCount", "TotalPointCount")
_USER_DATA_COUNTS = ("UserDataCount", "TotalUserDataSize")
_META_KNOWN = ("Duration", "Fps", "Loop", "AreBeziersRestricted", "FadeInTime", "FadeOutTime",
               *_META_COUNTS, *_USER_DATA_COUNTS)
_CURVE_KNOWN = ("Target", "Id", "FadeInTime", "FadeOutTime", "Segments")
_TOP_KNOWN = ("Version", "Meta", "Curves", "UserData")
#: The longest motion read (seconds): an hour is 86,401 frames at 24 fps.
MAX_DURATION_S = 3600
#: |a| below which the SDK treats the time cubic of a bezier as a quadratic.
_CUBIC_EPSILON = 1e-5
#: Tolerance (frames) of ``floor(Duration * 24)`` against rounding in ``Duration``.
_FRAME_EPSILON = FRAME_EPSILON


# ---------------------------------------------------------------------------
# curves and their evaluation


def _lerp(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    return a + (b - a) * s


def _bezier_value(y0, y1, y2, y3, s):
    """The value of a cubic bezier at parameter ``s`` by de Casteljau (what the SDK computes)."""
    p01, p12, p23 = _lerp(y0, y1, s), _lerp(y1, y2, s), _lerp(y2, y3, s)
    return _lerp(_lerp(p01, p12, s), _lerp(p12, p23, s), s)


def _time_parameter_cardano(x0, x1, x2, x3, t):
    """Solve ``x(s) = t`` for the bezier parameter ``s`` as the SDK does (unrestricted beziers).

    ``x(s) = a s^3 + b s^2 + c s + x0`` with ``a = x3 - 3 x2 + 3 x1 - x0``,
    ``b = 3 x2 - 6 x1 + 3 x0``, ``c = 3 x1 - 3 x0`` (``x1``, ``x2`` the handle
    times). The SDK's choice of root, reproduced here:

    * ``|a| < 1e-5``: the quadratic ``b s^2 + c s + d = 0`` (``d = x0 - t``)
      with the root ``-(c + sqrt(c^2 - 4 b d)) / (2 b)``, or ``-d / c`` when
      ``|b| < 1e-5`` too (``-d`` when also ``|c| < 1e-5``);
    * otherwise Cardano on the depressed cubic: with three real roots
      (negative discriminant, trigonometric form ``k = 0, 1, 2``) the first
      root within 0.51 of 0.5; a double root: ``2u`` first, then ``-u``;
      one real root: that root;

    and the result clamped to ``[0, 1]``. For handles inside the segment (a
    monotonic ``x``) this is the unique root in ``[0, 1]``.
    """
    a = x3 - 3.0 * x2 + 3.0 * x1 - x0
    b = 3.0 * x2 - 6.0 * x1 + 3.0 * x0
    c = 3.0 * x1 - 3.0 * x0
    d = x0 - t
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # |a| small: a quadratic (or linear) equation in s
        lin = np.where(np.abs(c) < _CUBIC_EPSILON, -d, -d / c)
        quad = -(c + np.sqrt(np.maximum(c * c - 4.0 * b * d, 0.0))) / (2.0 * b)
        low_order = np.where(np.abs(b) < _CUBIC_EPSILON, lin, quad)
        # a true cubic
        ba, ca, da = b / a, c / a, d / a
        p = (3.0 * ca - ba * ba) / 3.0
        q = (2.0 * ba ** 3 - 9.0 * ba * ca + 27.0 * da) / 27.0
        q2, p3 = q / 2.0, p / 3.0
        disc = q2 * q2 + p3 * p3 * p3
        shift = ba / 3.0
        # three real roots
        r = np.sqrt(np.maximum(-p3, 0.0) ** 3)
        phi = np.arccos(np.clip(-q / (2.0 * r), -1.0, 1.0))
        amp = 2.0 * np.cbrt(r)
        roots = [amp * np.cos((phi + k * 2.0 * np.pi) / 3.0) - shift for k in range(3)]
        near = [np.abs(x - 0.5) < 0.51 for x in roots]
        three = np.where(near[0], roots[0], np.where(near[1], roots[1], roots[2]))
        # a double root
        u = np.cbrt(-q2)
        double = np.where(np.abs(2.0 * u - shift - 0.5) < 0.51, 2.0 * u - shift, -u - shift)
        # one real root
        sd = np.sqrt(np.maximum(disc, 0.0))
        one = np.cbrt(sd - q2) - np.cbrt(sd + q2) - shift
        cubic = np.where(disc < 0.0, three, np.where(disc == 0.0, double, one))
        s = np.where(np.abs(a) < _CUBIC_EPSILON, low_order, cubic)
    return np.clip(np.nan_to_num(s, nan=0.0), 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class Curve:
    """One track of a motion3.json, parsed: its target, id and segments (times in seconds).

    Attributes
    ----------
    target : str
        ``"Model"``, ``"Parameter"`` or ``"PartOpacity"``.
    id : str
        The parameter, part or model-effect id (``ParamAngleX``, ``PartArmL``, ``Opacity``).
    times, values : numpy.ndarray
        The anchor points (segment ends; bezier handles excluded): time (s) and value,
        ``n_segments + 1`` of each, times non-decreasing.
    kinds : numpy.ndarray
        The type code of each segment (`LINEAR`, `BEZIER`, `STEPPED`, `INVERSE_STEPPED`).
    handles : numpy.ndarray
        ``(n_segments, 4)``: a bezier segment's handles ``P1.t, P1.v, P2.t, P2.v`` (NaN for
        other types).
    restricted : bool
        The file's ``Meta.AreBeziersRestricted``: how bezier segments are evaluated.
    raw : dict
        The curve's JSON object as read (``Segments`` and any other field, kept for output).
    path : str
        Its JSON path in the file, ``Curves[3]``.
    """

    target: str
    id: str
    times: np.ndarray
    values: np.ndarray
    kinds: np.ndarray
    handles: np.ndarray
    restricted: bool
    raw: dict
    path: str

    @property
    def n_segments(self) -> int:
        return int(self.kinds.size)

    @property
    def n_points(self) -> int:
        """Points as the format counts them: the first point, then 3 per bezier and 1 per other segment."""
        return count_segments(self.raw["Segments"])[1]

    def evaluate(self, seconds: float | np.ndarray) -> np.ndarray:
        """The curve's value at time(s) ``seconds``, by the Cubism SDK's rules.

        * The segment that applies at ``t`` is the first whose end point's time
          is later than ``t``: at a point's own time the segment starting there
          applies (a stepped change shows from its point on), and a zero-length
          segment never applies (an instant jump).
        * Before the first point the first segment applies with its parameter
          clamped at 0 (its start value; an inverse-stepped first segment shows
          its end value); from the last point's time on, the last point's value
          holds (a single pass: the looped playback's wrap-around blend after
          the last point is not modelled).
        * linear: ``v0 + (v1 - v0) * u`` with ``u = (t - t0) / (t1 - t0)``; stepped:
          ``v0``; inverse stepped: ``v1``; bezier: de Casteljau on the values at
          parameter ``s``, where ``s = u`` when ``AreBeziersRestricted`` is true and
          ``s`` solves ``x(s) = t`` (see ``_time_parameter_cardano``) when false.

        >>> c = _parse_segments([0.0, 0.0, 0, 1.0, 1.0, 2, 2.0, 0.5, 3, 3.0, 0.0],
        ...                     "<doc>", "Curves[0]", False, "Parameter", "p", {})
        >>> c.evaluate(np.array([-1.0, 0.25, 1.0, 1.5, 2.0, 2.5, 3.0, 9.0])).tolist()
        [0.0, 0.25, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        """
        t = np.atleast_1d(np.asarray(seconds, dtype=np.float64))
        times, values, kinds = self.times, self.values, self.kinds
        out = np.full(t.shape, values[-1], dtype=np.float64)
        seg = np.searchsorted(times[1:], t, side="right")  # first segment ending after t
        inside = seg < kinds.size
        for kind in np.unique(kinds):
            mask = inside & (kinds[np.minimum(seg, kinds.size - 1)] == kind)
            if not mask.any():
                continue
            i = seg[mask]
            ts, t0, t1 = t[mask], times[i], times[i + 1]
            v0, v1 = values[i], values[i + 1]
            if kind == STEPPED:
                out[mask] = v0
                continue
            if kind == INVERSE_STEPPED:
                out[mask] = v1
                continue
            span = t1 - t0
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.where(span > 0.0, (ts - t0) / np.where(span > 0.0, span, 1.0), 0.0)
            u = np.clip(u, 0.0, 1.0)
            if kind == LINEAR:
                out[mask] = v0 + (v1 - v0) * u
                continue
            h = self.handles[i]
            s = u if self.restricted else _time_parameter_cardano(t0, h[:, 0], h[:, 2], t1, ts)
            out[mask] = _bezier_value(v0, h[:, 1], h[:, 3], v1, s)
        return out


def count_segments(segments: Sequence[float]) -> tuple[int, int]:
    """``(segments, points)`` of a valid flat ``Segments`` array, as the format counts them.

    The first point counts 1 point; a bezier adds 1 segment and 3 points, any
    other type 1 segment and 1 point.

    >>> count_segments([0, 0, 0, 1, 1, 1, 1.3, 1, 1.6, 0, 2, 0])
    (2, 5)
    """
    n_seg, n_pts, pos = 0, 1, 2
    while pos < len(segments):
        bezier = int(segments[pos]) == BEZIER
        n_seg += 1
        n_pts += 3 if bezier else 1
        pos += 7 if bezier else 3
    return n_seg, n_pts


def _describe(value: Any) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= 40 else text[:37] + "..."


def _parse_segments(values: list, file: str, path: str, restricted: bool, target: str,
                    curve_id: str, raw: dict) -> Curve:
    """Validate and parse a flat ``Segments`` array (errors name the exact element)."""
    where = f"{path}.Segments"
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SchemaError(f"{where}[{i}] is {_describe(v)}, expected a number", file=file)
        if not math.isfinite(v):
            raise SchemaError(f"{where}[{i}] is {_describe(v)}, expected a finite number "
                              "(a time in seconds, a value or a segment type 0-3)", file=file)
    n = len(values)
    if n < 2:
        raise SchemaError(f"{where} has {n} number{'s' if n != 1 else ''}; a curve starts with "
                          "its first point (time, value) followed by segments", file=file)
    if n == 2:
        raise SchemaError(f"{where} holds only the first point; add a segment, e.g. "
                          f"2, DURATION, {_describe(values[1])} to hold the value (curves can't be "
                          "empty)", file=file)
    times, vals = [float(values[0])], [float(values[1])]
    kinds: list[int] = []
    handles: list[tuple[float, float, float, float]] = []
    pos = 2
    while pos < n:
        code = values[pos]
        if code not in (LINEAR, BEZIER, STEPPED, INVERSE_STEPPED):
            raise SchemaError(
                f"{where}[{pos}] is {_describe(code)}, expected a segment type: 0 linear, 1 bezier, "
                "2 stepped or 3 inverse stepped (each segment is its type followed by its "
                "points)", file=file)
        code = int(code)
        need = 6 if code == BEZIER else 2
        if pos + need >= n:
            raise SchemaError(
                f"{where} ends inside the {SEGMENT_NAMES[code]} segment at [{pos}]: it needs "
                f"{need} numbers after the type, found {n - 1 - pos}; complete the segment or "
                "remove it", file=file)
        end_t, end_v = float(values[pos + need - 1]), float(values[pos + need])
        if end_t < times[-1]:
            raise SchemaError(
                f"{where}[{pos + need - 1}] time {end_t:g} is before the previous point's "
                f"{times[-1]:g}; point times must not decrease", file=file)
        if code == BEZIER:
            h1x, h1y, h2x, h2y = (float(x) for x in values[pos + 1:pos + 5])
            handles.append((h1x, h1y, h2x, h2y))
        else:
            handles.append((math.nan,) * 4)
        kinds.append(code)
        times.append(end_t)
        vals.append(end_v)
        pos += need + 1
    return Curve(target, curve_id, np.array(times), np.array(vals), np.array(kinds, dtype=np.int64),
                 np.array(handles, dtype=np.float64).reshape(-1, 4), restricted, raw, path)


# ---------------------------------------------------------------------------
# the document


@dataclass(frozen=True, eq=False)
class Motion3:
    """A read motion3.json: its curves, metadata and user data, with the reader's notes.

    ``raw`` is the document as read (its ``Meta``, ``UserData`` and any other
    field are written back unchanged but for the counts); ``notes`` are
    one-line warnings (wrong counts that were recounted, unknown fields that
    are kept) for the CLI to print.
    """

    path: Path
    raw: dict
    curves: tuple[Curve, ...]
    duration: float  # Meta.Duration, seconds
    fps: float  # Meta.Fps
    loop: bool
    restricted: bool  # Meta.AreBeziersRestricted
    notes: tuple[str, ...]

    @property
    def name(self) -> str:
        """The file name without ``.motion3.json`` (``idle_01.motion3.json`` -> ``idle_01``)."""
        name = self.path.name
        for suffix in (".motion3.json", ".json"):
            if name.lower().endswith(suffix):
                return name[: -len(suffix)] or name
        return name

    @property
    def n_frames(self) -> int:
        return n_frames_of(self.duration)


def _user_data_size(items: Sequence[dict]) -> int:
    """``Meta.TotalUserDataSize``: the UTF-8 bytes of every ``Value`` (``"hoge"``, ``"fuga"`` -> 8)."""
    return sum(len(str(u.get("Value", "")).encode("utf-8")) for u in items)


def read_motion3(path: str | Path) -> Motion3:
    """Read and validate a ``.motion3.json`` file.

    Raises
    ------
    SakugaError
        One line naming the file, the JSON path and the fix: invalid JSON
        (line and column), a missing ``Segments``, a bad segment type, a
        non-finite number, a truncated segment, decreasing point times, an
        unknown ``Target``, a curve listed twice.

    Wrong or missing ``CurveCount`` / ``TotalSegmentCount`` /
    ``TotalPointCount`` / ``UserDataCount`` / ``TotalUserDataSize`` are
    recounted and reported in ``notes``.
    """
    path = Path(path)
    file = str(path)
    raw = load_json(path)
    doc = Node(raw, path)
    doc.expect("object")
    notes: list[str] = []
    version = doc.get("Version", "number")
    if version != 3:
        raise Node(version, path, "Version").error(
            f"is {version:g}; this reads Cubism motion3.json files, whose Version is 3")
    meta = doc.node("Meta", "object")
    duration = float(meta.get("Duration", "number"))
    if duration <= 0.0:
        raise Node(duration, path, "Meta.Duration").error(
            f"is {duration:g}, expected the motion's length in seconds (> 0)")
    if duration > MAX_DURATION_S:
        raise Node(duration, path, "Meta.Duration").error(
            f"is {duration:g} s; motions up to {MAX_DURATION_S} s (an hour) are supported")
    if meta.has("Fps"):
        fps = float(meta.get("Fps", "number"))
        if fps <= 0.0:
            raise Node(fps, path, "Meta.Fps").error(f"is {fps:g}, expected a frame rate > 0")
    else:
        fps = 30.0
        notes.append("Meta.Fps is missing; assumed 30 (the SDK's default), written as 30.0")
    loop = meta.get("Loop", "boolean", False)
    restricted = meta.get("AreBeziersRestricted", "boolean", False)
    for key in ("FadeInTime", "FadeOutTime"):
        meta.get(key, "number", None)
    for key in meta.value:
        if key not in _META_KNOWN:
            notes.append(f"Meta.{key} is not a motion3.json field; kept as it is"
                         f"{did_you_mean(key, _META_KNOWN)}")
    for key in raw:
        if key not in _TOP_KNOWN:
            notes.append(f"'{key}' is not a motion3.json field; kept as it is"
                         f"{did_you_mean(key, _TOP_KNOWN)}")

    curves: list[Curve] = []
    seen: dict[tuple[str, str], str] = {}
    for cn in doc.elements("Curves"):
        cn.expect("object")
        target = one_of(cn, "Target", list(TARGETS))
        curve_id = cn.get("Id", "string")
        if not curve_id:
            raise Node(curve_id, path, cn.child_path("Id")).error(
                "is empty; give the parameter, part or model id")
        for key in ("FadeInTime", "FadeOutTime"):
            cn.get(key, "number", None)
        unknown = [k for k in cn.value if k not in _CURVE_KNOWN]
        if not cn.has("Segments"):
            typo = next((k for k in unknown if did_you_mean(k, ["Segments"])), None)
            fix = (f"; '{typo}' looks like a typo of it: rename it to 'Segments'" if typo
                   else "; add the flat array of points and segment types")
            raise SchemaError(f"{cn.path}: missing field 'Segments' (an array){fix}", file=file)
        segments = cn.get("Segments", "array")
        for key in unknown:
            notes.append(f"{cn.path}.{key} is not a curve field; kept as it is"
                         f"{did_you_mean(key, _CURVE_KNOWN)}")
        curve_key = (target, curve_id)
        if curve_key in seen:
            raise SchemaError(f"{cn.path} is a second {target} curve for '{curve_id}' (the first is "
                              f"{seen[curve_key]}); keep one of them", file=file)
        seen[curve_key] = cn.path
        curves.append(_parse_segments(segments, file, cn.path, restricted, target, curve_id,
                                      cn.value))

    user_data = []
    if doc.has("UserData"):
        for un in doc.elements("UserData"):
            un.expect("object")
            un.get("Time", "number")
            un.get("Value", "string")
            user_data.append(un.value)

    actual = {"CurveCount": len(curves),
              "TotalSegmentCount": sum(c.n_segments for c in curves),
              "TotalPointCount": sum(c.n_points for c in curves),
              "UserDataCount": len(user_data),
              "TotalUserDataSize": _user_data_size(user_data)}
    for key in _META_COUNTS + _USER_DATA_COUNTS:
        if key not in meta.value:
            if key in _META_COUNTS or user_data:
                notes.append(f"Meta.{key} is missing; counted {actual[key]}")
            continue
        given = meta.value[key]
        if isinstance(given, bool) or not isinstance(given, (int, float)) or given != actual[key]:
            notes.append(f"Meta.{key} is {_describe(given)} but the file has {actual[key]}; "
                         "recounted (the converted file has exact counts)")
    return Motion3(path, raw, tuple(curves), duration, fps, bool(loop), bool(restricted),
                   tuple(notes))


# ---------------------------------------------------------------------------
# the sakuga adapter: channels on the 24 fps timeline, parameters with roles


def _target_of(curve: Curve) -> Target:
    if curve.target == "Parameter":
        return Target("parameter", curve.id)
    if curve.target == "PartOpacity":
        return Target("part", curve.id, "opacity")
    return Target("model", curve.id)


@dataclass(frozen=True, eq=False)
class Live2DChannel:
    """A Parameter or PartOpacity curve as a channel of the sakuga stage.

    ``key_frames`` are the curve's point times in 24 fps frames (``t * 24``),
    and ``evaluate(frames)`` evaluates the original curve by the SDK's rules at
    ``frames / 24`` seconds (vectorised).
    """

    target: Target
    curve: Curve

    @property
    def key_frames(self) -> tuple[float, ...]:
        return tuple(float(t) * OUTPUT_FPS for t in self.curve.times)

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        return self.curve.evaluate(np.asarray(t, dtype=np.float64) / OUTPUT_FPS)


@dataclass(frozen=True, eq=False)
class Live2DMotion:
    """A motion3.json as a motion of the sakuga stage: ``n_frames`` at 24 fps and its channels.

    ``channels`` are the Parameter and PartOpacity curves in file order (Model
    curves are not channels: they are copied unchanged); ``doc`` is the
    file as read.
    """

    name: str
    path: Path
    n_frames: int
    channels: tuple[Live2DChannel, ...]
    doc: Motion3

    def channel(self, target: Target) -> Live2DChannel | None:
        return next((c for c in self.channels if c.target == target), None)

    @property
    def notes(self) -> tuple[str, ...]:
        return self.doc.notes


@dataclass(frozen=True)
class Live2DRig:
    """The parameters of a motion without its model: what the plan needs of a rig.

    ``bones`` and ``parts`` are empty (a motion3.json has no skeleton); the
    motion graphs accept this in place of a `Rig`.
    """

    name: str
    parameters: tuple[Parameter, ...]
    bones: tuple = ()
    parts: tuple = ()
    #: ``(("mouth", source), ("eyes", source))``: where the ids of each role came from
    #: (``--mouth``, ``LipSync of NAME.model3.json``, ``the default ids``)
    role_sources: tuple[tuple[str, str], ...] = ()

    def parameter(self, name: str) -> Parameter:
        return next(p for p in self.parameters if p.name == name)

    def role_ids(self, role: Role) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters if p.role is role)


def motion_of(doc: Motion3) -> Live2DMotion:
    """The sakuga-stage view of a read motion3.json."""
    channels = tuple(Live2DChannel(_target_of(c), c) for c in doc.curves
                     if c.target in ("Parameter", "PartOpacity"))
    return Live2DMotion(doc.name, doc.path, doc.n_frames, channels, doc)


@dataclass(frozen=True)
class ModelGroups:
    """The parameter groups of a ``.model3.json`` that name the mouth and the eyes.

    ``lip_sync`` / ``eye_blink`` are the ``Ids`` of the ``Groups`` entries
    named ``LipSync`` / ``EyeBlink`` (``Target`` ``Parameter``), or ``None``
    when the model has no such group (an empty ``Ids`` list means the model
    has none: no repaint).
    """

    path: Path
    lip_sync: tuple[str, ...] | None
    eye_blink: tuple[str, ...] | None


def read_model3_groups(path: str | Path) -> ModelGroups:
    """Read the ``LipSync`` and ``EyeBlink`` groups of a Cubism ``.model3.json``.

    Only ``Groups`` is read (the model's ``.moc3`` and textures are not
    needed). Raises a one-line `SchemaError` naming the file and the field
    for invalid JSON, a ``Groups`` that is not an array, a group without a
    ``Name`` string or whose ``Ids`` is not an array of strings.
    """
    path = Path(path)
    doc = Node(load_json(path), path)
    doc.expect("object")
    found: dict[str, tuple[str, ...]] = {}
    for g in doc.elements("Groups", []):
        g.expect("object")
        name = g.get("Name", "string")
        target = g.get("Target", "string", "Parameter")
        ids = []
        for node in g.elements("Ids", []):
            ids.append(node.expect("string"))
        if target == "Parameter" and name in ("LipSync", "EyeBlink") and name not in found:
            found[name] = tuple(ids)
    return ModelGroups(path, found.get("LipSync"), found.get("EyeBlink"))


def rig_of(motion: Live2DMotion, mouth_ids: Sequence[str] | None = None,
           eye_ids: Sequence[str] | None = None, *, model: ModelGroups | None = None
           ) -> Live2DRig:
    """The parameters of ``motion`` with their roles, ranges and defaults.

    Roles come from the parameter ids: ``mouth_ids`` are mouths, ``eye_ids``
    eyes; an explicit id must be a Parameter curve of the motion. Without
    them, the ``model``'s ``LipSync`` / ``EyeBlink`` groups (when it has the
    group), else `DEFAULT_MOUTH_IDS` / `DEFAULT_EYE_IDS`; those ids that the
    motion does not animate are not used. ``role_sources`` of the result
    says where each role's ids came from. Mouth and
    eye parameters get the Cubism convention range 0..1 (default 0 for a
    mouth, 1 for an eye), widened to the motion's values when they go
    outside it; the standard eye-ball and brow ids (`DEFAULT_GAZE_IDS`,
    `DEFAULT_BROW_IDS`) are gaze and brow parameters, range -1..1 widened
    likewise (default 0); every other parameter is a body channel whose
    range is its values' range.
    """
    file = str(motion.path)
    params = [c for c in motion.channels if c.target.kind == "parameter"]
    names = [c.target.name for c in params]
    roles: dict[str, Role] = {}
    sources = []
    for ids, role, flag in ((mouth_ids, Role.MOUTH_OPEN, "--mouth"),
                            (eye_ids, Role.EYE_OPEN, "--eyes")):
        mouth = role is Role.MOUTH_OPEN
        default: tuple[str, ...] = DEFAULT_MOUTH_IDS if mouth else DEFAULT_EYE_IDS
        source = "the default ids"
        grouped = None if model is None else model.lip_sync if mouth else model.eye_blink
        if ids is not None:
            source = flag
        elif model is not None and grouped is not None:
            default = grouped
            source = f"{'LipSync' if mouth else 'EyeBlink'} of {model.path.name}"
        sources.append(("mouth" if mouth else "eyes", source))
        for pid in (default if ids is None else ids):
            if pid not in names:
                if ids is None:
                    continue
                parts = [c.target.name for c in motion.channels if c.target.kind == "part"]
                what = " (it is a PartOpacity curve)" if pid in parts else ""
                raise SettingsError(
                    f"{flag}: '{pid}' is not a Parameter curve of {file}{what} (parameters: "
                    f"{', '.join(names) or 'none'}){did_you_mean(pid, names)}")
            if pid in roles and roles[pid] is not role:
                raise SettingsError(f"--mouth and --eyes both name '{pid}'; a parameter has one "
                                    "role")
            roles[pid] = role
    frames = np.arange(motion.n_frames, dtype=np.float64)
    out = []
    for c in params:
        v = np.concatenate([c.evaluate(frames), c.curve.values])
        lo, hi = float(v.min()), float(v.max())
        given = roles.get(c.target.name)
        if given is None and c.target.name in DEFAULT_GAZE_IDS + DEFAULT_BROW_IDS:
            role = Role.GAZE if c.target.name in DEFAULT_GAZE_IDS else Role.BROW
            out.append(Parameter(c.target.name, min(-1.0, lo), max(1.0, hi), 0.0, role))
        elif given is None:
            if hi <= lo:
                lo, hi = lo - 1.0, hi + 1.0
            out.append(Parameter(c.target.name, lo, hi, float(c.evaluate(0.0)[0]), None))
        else:
            setup = 0.0 if given is Role.MOUTH_OPEN else 1.0
            out.append(Parameter(c.target.name, min(0.0, lo), max(1.0, hi), setup, given))
    return Live2DRig(motion.name, tuple(out), role_sources=tuple(sources))


# ---------------------------------------------------------------------------
# the writer


def stepped_segments(values: np.ndarray, duration_s: float) -> list[float]:
    """A flat ``Segments`` array of stepped segments that shows ``values[i]`` over frame ``i``.

    Frame ``i`` is ``[i/24, (i+1)/24)`` s. The curve starts with
    ``(0, values[0])`` and has one stepped segment per change, ending at the
    start ``i/24`` of the frame ``i`` whose value differs from the previous
    frame's (equal consecutive values are merged); by the SDK's rule the new
    value applies from that instant on. A last stepped segment reaches
    ``duration_s`` (so the curve spans the motion, and a looping player holds
    the last value), or is the only segment of a constant curve.

    >>> stepped_segments(np.array([0.0, 0.0, 1.0, 1.0]), 0.125)
    [0.0, 0.0, 2, 0.08333333333333333, 1.0, 2, 0.125, 1.0]
    """
    v = np.asarray(values, dtype=np.float64)
    changes = np.flatnonzero(v[1:] != v[:-1]) + 1
    out: list[float] = [0.0, float(v[0])]
    last_t = 0.0
    for i in changes:
        last_t = float(i) / OUTPUT_FPS
        out += [STEPPED, last_t, float(v[i])]
    if duration_s > last_t or changes.size == 0:
        out += [STEPPED, max(float(duration_s), last_t), float(v[-1])]
    return out


def converted_document(doc: Motion3, plan, *, fade_in: float | None = None,
                       fade_out: float | None = None) -> dict:
    """The output motion3.json (a JSON-ready dict) of ``doc`` converted with ``plan``.

    * Parameter and PartOpacity curves: `stepped_segments` of the plan's
      per-frame values (body curves step at each drawing change, mouth and
      eye curves at each shape change). With a smooth plan (``--smooth``)
      every curve is copied unchanged instead.
    * Model curves: copied unchanged.
    * Curves are ordered Model, Parameter, PartOpacity (file order within a
      target); each keeps its ``FadeInTime`` / ``FadeOutTime`` and other fields.
    * ``Meta`` keeps every field (``Duration``, ``Fps``, ``Loop``,
      ``AreBeziersRestricted``, fades) with exact ``CurveCount``,
      ``TotalSegmentCount``, ``TotalPointCount`` and, when the file has user
      data, ``UserDataCount`` / ``TotalUserDataSize``; ``UserData`` is kept.
    * ``fade_in`` / ``fade_out`` (seconds), when given, set ``Meta.FadeInTime``
      / ``Meta.FadeOutTime`` (per-curve fades are kept). A motion without
      ``FadeInTime`` is cross-faded over the runtime's default 1 s.
    """
    values = {} if plan is None or plan.settings.smooth else {c.target: c.values
                                                              for c in plan.channels}
    curves = []
    for kind in TARGETS:
        for curve in doc.curves:
            if curve.target != kind:
                continue
            entry = dict(curve.raw)
            v = values.get(_target_of(curve))
            entry["Segments"] = (stepped_segments(v, doc.duration) if v is not None
                                 else list(curve.raw["Segments"]))
            curves.append(entry)
    n_seg = n_pts = 0
    for entry in curves:
        s, p = count_segments(entry["Segments"])
        n_seg, n_pts = n_seg + s, n_pts + p
    meta = dict(doc.raw["Meta"])
    meta.setdefault("Fps", doc.fps)
    if fade_in is not None:
        meta["FadeInTime"] = float(FADE.check(fade_in))
    if fade_out is not None:
        meta["FadeOutTime"] = float(FADE.check(fade_out))
    meta.update({"CurveCount": len(curves), "TotalSegmentCount": n_seg, "TotalPointCount": n_pts})
    user_data = doc.raw.get("UserData")
    if user_data is not None or "UserDataCount" in meta or "TotalUserDataSize" in meta:
        items = user_data or []
        meta.update({"UserDataCount": len(items), "TotalUserDataSize": _user_data_size(items)})
    out = {}
    for key, value in doc.raw.items():
        out[key] = meta if key == "Meta" else curves if key == "Curves" else value
    return out


def _is_segments(value: list) -> bool:
    """Whether ``value`` has the layout of a flat ``Segments`` array (point, then typed segments)."""
    if len(value) < 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                 for x in value):
        return False
    pos = 2
    while pos < len(value):
        if value[pos] not in (LINEAR, BEZIER, STEPPED, INVERSE_STEPPED):
            return False
        pos += 7 if value[pos] == BEZIER else 3
    return pos == len(value)


def _segments_text(segments: Sequence[float], pad: str) -> str:
    lines, pos = [_num(segments[0]) + ", " + _num(segments[1])], 2
    while pos < len(segments):
        width = 7 if int(segments[pos]) == BEZIER else 3
        lines.append(", ".join(_num(x) for x in segments[pos:pos + width]))
        pos += width
    inner = pad + "  "
    return "[\n" + ",\n".join(inner + line for line in lines) + "\n" + pad + "]"


def _num(x: Any) -> str:
    if isinstance(x, float) and not math.isfinite(x):
        raise ValueError(f"non-finite number {x} in a motion3.json")
    return json.dumps(x)


def _dump(value: Any, pad: str, key: str | None = None) -> str:
    if isinstance(value, dict):
        if not value:
            return "{}"
        inner = pad + "  "
        items = [f"{inner}{json.dumps(k, ensure_ascii=False)}: {_dump(v, inner, k)}"
                 for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list):
        if key == "Segments" and _is_segments(value):
            return _segments_text(value, pad)
        if not value:
            return "[]"
        inner = pad + "  "
        return "[\n" + ",\n".join(inner + _dump(v, inner) for v in value) + "\n" + pad + "]"
    if isinstance(value, float):
        return _num(value)
    return json.dumps(value, ensure_ascii=False)


def dumps(document: dict) -> str:
    """Format a motion3.json document: 2-space indent, one segment per line of ``Segments``, UTF-8."""
    return _dump(document, "") + "\n"


def is_motion3(path: str | Path) -> bool:
    """True for a ``*.motion3.json`` file name (case-insensitive)."""
    return str(path).lower().endswith(".motion3.json")
