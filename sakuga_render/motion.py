"""Keyframed channels and their curves (linear, bezier, stepped), and the motion loader.

A channel drives one scalar of the rig: a bone property, a part's opacity, or
a parameter. Its value at a source time ``t`` (float frames at 24 fps) is
evaluated by `Channel.evaluate`, vectorised over arrays of times.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Protocol

import numpy as np

from .errors import ReferenceError_, SchemaError, did_you_mean
from .jsondoc import Node, load_json, one_of
from .rig import BoneData, Parameter, PartData
from .timebase import FPS
from .limits import MAX_FRAMES, MAX_KEY_VALUE
from .transform import AFFINE_FIELDS

MOTION_SCHEMA = "sakuga_render.motion"
MOTION_VERSION = 1
BONE_PROPERTIES = AFFINE_FIELDS
PART_PROPERTIES = ("opacity",)
#: A 2D camera's channels (``{"camera": "x", ...}``): pan in canvas px, zoom factor, roll.
CAMERA_PROPERTIES = ("x", "y", "zoom", "rotation_deg")
#: The camera's rest values (the canvas as laid out).
CAMERA_REST = {"x": 0.0, "y": 0.0, "zoom": 1.0, "rotation_deg": 0.0}
#: The zooms a camera key may have (a zoom-out shows ``1/zoom**2`` times the canvas).
MIN_ZOOM, MAX_ZOOM = 0.25, 16.0


class Interp(str, enum.Enum):
    """How the segment leaving a key interpolates."""

    LINEAR = "linear"
    BEZIER = "bezier"
    STEPPED = "stepped"


@dataclass(frozen=True)
class Target:
    """What a channel drives: ``kind`` is ``bone``, ``part``, ``parameter`` or ``camera``.

    A camera target is ``Target("camera", "camera", prop)`` (label ``camera.x``).
    """

    kind: str
    name: str
    prop: str | None = None

    @property
    def label(self) -> str:
        """``arm_l_upper.rotation_deg``, ``mouth_open``, ``blush.opacity``."""
        return f"{self.name}.{self.prop}" if self.prop else self.name


@dataclass(frozen=True)
class Key:
    """A keyframe: time (frames), value, and the interpolation of the segment it starts.

    ``out_handle`` / ``in_handle`` are bezier handles ``(dt_frames, dvalue)``
    relative to the key (None: the default ease).
    """

    frame: float
    value: float
    interp: Interp = Interp.LINEAR
    out_handle: tuple[float, float] | None = None
    in_handle: tuple[float, float] | None = None


def _bezier_controls(k0: Key, k1: Key) -> tuple[float, float, float, float, float, float]:
    """The segment k0 -> k1 as normalised control times ``x1, x2`` and values ``y0..y3``."""
    length = k1.frame - k0.frame
    odt, odv = k0.out_handle if k0.out_handle is not None else (length / 3.0, 0.0)
    idt, idv = k1.in_handle if k1.in_handle is not None else (-length / 3.0, 0.0)
    odt = min(max(odt, 0.0), length)
    idt = max(min(idt, 0.0), -length)
    reach = odt - idt
    if reach > length:  # handles overlap in time: shrink both (keeps x(s) monotonic)
        f = length / reach
        odt, odv, idt, idv = odt * f, odv * f, idt * f, idv * f
    return (odt / length, 1.0 + idt / length,
            k0.value, k0.value + odv, k1.value + idv, k1.value)


def _bezier(u: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Cubic bezier segments at normalised times ``u`` (0..1 inside each segment), one row of
    `_bezier_controls` per time: every segment of a channel solved at once."""
    x1, x2, y0, y1, y2, y3 = controls.T
    # solve x(s) = u by bisection: x is monotonic in s; 52 halvings reach float precision
    lo = np.zeros_like(u)
    hi = np.ones_like(u)
    for _ in range(52):
        s = 0.5 * (lo + hi)
        x = 3 * (1 - s) ** 2 * s * x1 + 3 * (1 - s) * s ** 2 * x2 + s ** 3
        below = x < u
        lo = np.where(below, s, lo)
        hi = np.where(below, hi, s)
    s = np.where(u <= 0.0, 0.0, 0.5 * (lo + hi))  # exactly the key's value on the key
    return (1 - s) ** 3 * y0 + 3 * (1 - s) ** 2 * s * y1 + 3 * (1 - s) * s ** 2 * y2 + s ** 3 * y3


@dataclass(frozen=True)
class Channel:
    """A keyframed scalar channel. Keys are sorted by strictly increasing frame."""

    target: Target
    keys: tuple[Key, ...]

    @property
    def key_frames(self) -> tuple[float, ...]:
        return tuple(k.frame for k in self.keys)

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        """Value at source time(s) ``t``; the first/last value holds outside the keys.

        >>> ch = Channel(Target("parameter", "p"), (Key(0, 0.0), Key(10, 1.0)))
        >>> ch.evaluate(np.array([-1.0, 2.5, 10.0, 12.0])).tolist()
        [0.0, 0.25, 1.0, 1.0]
        """
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        keys = self.keys
        out = np.full(t.shape, keys[-1].value, dtype=np.float64)
        out[t < keys[0].frame] = keys[0].value
        if len(keys) < 2:
            return out
        frames, values, kind, controls = self._segments
        # every time inside a segment at once (numpy over the times, not a pass per segment)
        seg = np.searchsorted(frames, t, side="right") - 1
        inside = np.flatnonzero((seg >= 0) & (seg < len(keys) - 1))
        s = seg[inside]
        ts, k, f0, v0 = t[inside], kind[s], frames[s], values[s]
        f1, v1 = frames[s + 1], values[s + 1]
        stepped, linear, curved = k == _STEPPED, k == _LINEAR, k == _CURVED
        out[inside[stepped]] = v0[stepped]
        out[inside[linear]] = (v0[linear] + (v1[linear] - v0[linear]) * (ts[linear] - f0[linear])
                               / (f1[linear] - f0[linear]))
        if curved.any():
            u = (ts[curved] - f0[curved]) / (f1[curved] - f0[curved])
            out[inside[curved]] = _bezier(u, controls[s[curved]])
        return out

    @cached_property
    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The keys as arrays: frames, values, each segment's interpolation (`_STEPPED`,
        `_LINEAR`, `_CURVED`) and its bezier controls (`_bezier_controls`; zeros if not curved)."""
        keys = self.keys
        kind = np.array([_STEPPED if k.interp is Interp.STEPPED else
                         _LINEAR if k.interp is Interp.LINEAR else _CURVED for k in keys[:-1]],
                        dtype=np.int8)
        controls = np.array([_bezier_controls(k0, k1) if c == _CURVED else (0.0,) * 6
                             for k0, k1, c in zip(keys, keys[1:], kind)],
                            dtype=np.float64).reshape(-1, 6)
        return (np.array([k.frame for k in keys], dtype=np.float64),
                np.array([k.value for k in keys], dtype=np.float64), kind, controls)


#: `Channel._segments` kinds.
_STEPPED, _LINEAR, _CURVED = 0, 1, 2


@dataclass(frozen=True)
class Motion:
    """A validated motion: channels over ``n_frames`` output frames at 24 fps."""

    name: str
    path: Path
    n_frames: int
    channels: tuple[Channel, ...]

    def channel(self, target: Target) -> Channel | None:
        return next((c for c in self.channels if c.target == target), None)


def _read_handle(kn: Node, key: str, sign: int) -> tuple[float, float] | None:
    h = kn.point(key, None)
    if h is None:
        return None
    if sign * h[0] < 0:
        raise Node(h, kn.file, kn.child_path(key)).error(
            f"time {h[0]} points the wrong way; an '{key}' handle needs dt "
            f"{'>= 0' if sign > 0 else '<= 0'}")
    if max(abs(h[0]), abs(h[1])) > MAX_KEY_VALUE:
        raise Node(h, kn.file, kn.child_path(key)).error(
            f"is [{h[0]:g}, {h[1]:g}]; handle times and values must be within "
            f"±{MAX_KEY_VALUE:g}")
    return (float(h[0]), float(h[1]))


class RigNames(Protocol):
    """What a motion is validated against: the rig's file and the names of what it can drive."""

    @property
    def path(self) -> Path: ...

    @property
    def bones(self) -> Sequence[BoneData]: ...

    @property
    def parts(self) -> Sequence[PartData]: ...

    @property
    def parameters(self) -> Sequence[Parameter]: ...


def _read_target(n: Node, rig: RigNames) -> Target:
    kinds = [k for k in ("bone", "part", "parameter", "camera") if n.has(k)]
    if len(kinds) != 1:
        found = ", ".join(kinds) if kinds else "none"
        raise n.error(f"needs exactly one of 'bone', 'part', 'parameter', 'camera' "
                      f"(found: {found})")
    kind = kinds[0]
    if kind == "camera":
        return Target("camera", "camera", one_of(n, "camera", list(CAMERA_PROPERTIES)))
    name = n.get(kind, "string")
    names = {"bone": [b.name for b in rig.bones], "part": [p.name for p in rig.parts],
             "parameter": [p.name for p in rig.parameters]}[kind]
    if name not in names:
        raise ReferenceError_(
            f"{n.child_path(kind)} '{name}' is not a {kind} of the rig {rig.path.name} "
            f"({kind}s: {', '.join(names) or 'none'}){did_you_mean(name, names)}", file=n.file)
    prop = None
    if kind == "bone":
        prop = one_of(n, "property", list(BONE_PROPERTIES))
    elif kind == "part":
        prop = one_of(n, "property", list(PART_PROPERTIES), "opacity")
    return Target(kind, name, prop)


#: Samples per frame at which a camera zoom curve is checked to stay within its range.
ZOOM_SAMPLES_PER_FRAME = 16


def _check_zoom_curve(channel: Channel, node: Node) -> None:
    """Refuse a zoom curve that leaves ``MIN_ZOOM..MAX_ZOOM`` between its keys (bezier handles
    that overshoot: a zoom near 0 would make the camera see an enormous plane)."""
    first, last = channel.keys[0].frame, channel.keys[-1].frame
    n = max(2, min(int((last - first) * ZOOM_SAMPLES_PER_FRAME) + 1, 4 * MAX_FRAMES))
    t = np.linspace(first, last, n)
    v = channel.evaluate(t)
    bad = (v < MIN_ZOOM) | (v > MAX_ZOOM)
    if bad.any():
        i = int(np.argmin(v)) if v.min() < MIN_ZOOM else int(np.argmax(v))
        word = "dips" if v[i] < MIN_ZOOM else "rises"
        raise node.error(f"(camera zoom) {word} to {v[i]:.3g} at frame {t[i]:.4g}, between its "
                         f"keys (the bezier handles overshoot); a camera zoom is a factor from "
                         f"{MIN_ZOOM:g} to {MAX_ZOOM:g}: shorten the handles there, or use "
                         "linear keys")


def load_motion(path: str | Path, rig: RigNames) -> Motion:
    """Load and validate a ``.motion.json`` against ``rig``."""
    path = Path(path)
    doc = Node(load_json(path), path)
    doc.expect("object")
    doc.header(MOTION_SCHEMA, MOTION_VERSION)
    name = doc.get("name", "string", path.name.split(".")[0])
    fps = doc.get("fps", "integer", FPS)
    if fps != FPS:
        raise Node(fps, path, "fps").error(
            f"is {fps}; motion files are at 24 fps (convert other rates when importing)")
    n_frames = doc.get("duration_frames", "integer")
    if n_frames < 1:
        raise Node(n_frames, path, "duration_frames").error(
            f"is {n_frames}, expected a positive number of frames")
    if n_frames > MAX_FRAMES:
        raise Node(n_frames, path, "duration_frames").error(
            f"is {n_frames}, over the limit of {MAX_FRAMES} frames (two hours at 24 fps); "
            "split the motion into shorter shots")
    channels: list[Channel] = []
    seen: dict[Target, str] = {}
    for n in doc.elements("channels"):
        target = _read_target(n, rig)
        if target in seen:
            raise SchemaError(f"{n.path} drives {target.label} again (already {seen[target]}); "
                              "merge the two channels", file=path)
        seen[target] = n.path
        keys: list[Key] = []
        for kn in n.elements("keys"):
            frame = kn.get("frame", "number")
            value = kn.get("value", "number")
            if abs(value) > MAX_KEY_VALUE:
                raise Node(value, kn.file, kn.child_path("value")).error(
                    f"is {value:g}; a key's value must be within ±{MAX_KEY_VALUE:g}")
            interp = Interp(one_of(kn, "interp", [i.value for i in Interp], "linear"))
            out_h = _read_handle(kn, "out", +1)
            in_h = _read_handle(kn, "in", -1)
            if keys and frame <= keys[-1].frame:
                word = "twice" if frame == keys[-1].frame else "out of order"
                raise kn.error(f"frame {frame:g} is {word} (the previous key is at "
                               f"{keys[-1].frame:g}); keys need strictly increasing frames")
            if target == Target("camera", "camera", "zoom") and not \
                    MIN_ZOOM <= value <= MAX_ZOOM:
                raise Node(value, kn.file, kn.child_path("value")).error(
                    f"is {value:g}; a camera zoom is a factor from {MIN_ZOOM:g} to {MAX_ZOOM:g} "
                    "(1 is the canvas as laid out, 2 twice as close)")
            keys.append(Key(float(frame), float(value), interp, out_h, in_h))
            kn.finish()
        if not keys:
            raise n.error("keys is empty; give at least one key")
        n.finish()
        channels.append(Channel(target, tuple(keys)))
        if target == Target("camera", "camera", "zoom"):
            _check_zoom_curve(channels[-1], n)
    doc.finish()
    return Motion(name, path, n_frames, tuple(channels))
