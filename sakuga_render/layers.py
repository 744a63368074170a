"""Timing layers: which channels share a time map, and each layer's own timing.

A shot's ``sakuga.layers`` names groups of channels (by bone, part,
parameter, camera property, or a glob on the channel label), each with its
own koma, spacing, strengths, keys and segment overrides. Channels no layer
names stay in the default layer, ``body``, timed by the shot-wide settings;
the mouth and eyes keep their own tracks. Camera channels
(``camera.x`` ...) that no layer names form the layer ``camera``, on 1s.

Everything here is pure: settings and targets in, assignments and time maps
out (see the Layers section of ``docs/timing-model.md``).
"""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SettingsError
from .motion import Target
from .keys import FoundKey
from .timing import SegmentTiming, TimeMap

__all__ = ["BODY_LAYER", "CAMERA_LAYER", "SELECTOR_KINDS", "Selector", "LayerSettings",
           "LayerPlan", "camera_layer", "assign_layers", "EXPOSURES", "exposure_codes",
           "exposure_of", "exposures", "layer_summary"]

#: The default layer: every channel no layer names (timed by the shot-wide settings).
BODY_LAYER = "body"
#: The layer camera channels are in unless a layer names them (on 1s by default).
CAMERA_LAYER = "camera"
#: How a selector names channels: a bone (all its properties), a part, a parameter,
#: a camera property, or a glob on the channel label (``hair_*.rotation_deg``).
SELECTOR_KINDS = ("bone", "part", "parameter", "camera", "glob")


@dataclass(frozen=True)
class Selector:
    """One entry of a layer's ``channels``: what it names and where it was written."""

    kind: str
    pattern: str
    path: str = ""  # the JSON path, for messages (``sakuga.layers[0].channels[1]``)

    def matches(self, target: Target) -> bool:
        """Whether this selector names ``target``.

        >>> Selector("glob", "hair*").matches(Target("bone", "hair_back", "rotation_deg"))
        True
        >>> Selector("bone", "hand_l").matches(Target("bone", "hand_l", "x"))
        True
        >>> Selector("camera", "x").matches(Target("camera", "camera", "x"))
        True
        """
        if self.kind == "glob":
            return fnmatch.fnmatchcase(target.label, self.pattern)
        if self.kind == "camera":
            return target.kind == "camera" and target.prop == self.pattern
        return target.kind == self.kind and target.name == self.pattern

    def to_json(self) -> dict[str, str]:
        return {self.kind: self.pattern}


@dataclass(frozen=True)
class LayerSettings(SegmentTiming):
    """A named layer's channels and timing (the fields of `SegmentTiming`, by keyword)."""

    name: str
    selectors: tuple[Selector, ...]
    path: str = ""  # the JSON path, for messages (``sakuga.layers[0]``)

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "channels": [s.to_json() for s in self.selectors],
                **self.timing_json()}


def camera_layer(path: str = "") -> LayerSettings:
    """The camera layer a shot gets when it names none: every camera channel, on 1s, even."""
    return LayerSettings(CAMERA_LAYER, (Selector("glob", "camera.*", path),), koma=1, path=path)


@dataclass(frozen=True)
class LayerPlan:
    """One named layer over the shot: its time map, where its keys came from, its channels."""

    name: str
    settings: LayerSettings
    time_map: TimeMap
    key_source: str  # "explicit", "keyframes", "found" or "smooth"
    found_keys: tuple[FoundKey, ...]
    labels: tuple[str, ...]  # the labels of the channels it times


def assign_layers(targets: Sequence[Target], roles: Mapping[Target, str],
                  layers: Sequence[LayerSettings], *, file: str | None = None
                  ) -> tuple[tuple[LayerSettings, ...], dict[Target, str]]:
    """Which layer times each channel; the layers actually used (the camera one added).

    ``targets`` are the motion's channels in order, ``roles`` their roles
    (``body``, ``mouth``, ``eye``). Returns the named layers (a ``camera``
    layer on 1s appended when camera channels are left over and no layer has
    that name) and a map from every body-role target to its layer's name
    (``body`` for the channels no layer names).

    Raises `SettingsError` (naming the JSON path) when a selector names no
    channel of the motion, names the mouth or an eye, or names a channel
    another layer already has.
    """
    owner: dict[Target, tuple[str, str]] = {}
    used: list[LayerSettings] = []
    for layer in layers:
        if layer.name == CAMERA_LAYER and not layer.selectors:
            layer = LayerSettings(**{**layer.__dict__,
                                     "selectors": (Selector("glob", "camera.*", layer.path),)})
        for sel in layer.selectors:
            hits = [t for t in targets if sel.matches(t)]
            if not hits and not (layer.name == CAMERA_LAYER and sel.pattern == "camera.*"):
                names = ", ".join(t.label for t in targets if roles[t] == "body") or "none"
                raise SettingsError(f"{sel.path}: {sel.kind} {sel.pattern!r} names no channel "
                                    f"of the motion (channels: {names})", file=file)
            for t in hits:
                if roles[t] != "body":
                    raise SettingsError(
                        f"{sel.path}: {t.label} is the {roles[t]}; the mouth and eyes keep their "
                        f"own tracks (sakuga.mouth, sakuga.eyes): leave it out of the layer",
                        file=file)
                if t in owner and owner[t][0] != layer.name:
                    raise SettingsError(
                        f"{sel.path}: {t.label} is already in layer {owner[t][0]!r} "
                        f"({owner[t][1]}); a channel is timed by one layer", file=file)
                owner.setdefault(t, (layer.name, sel.path))
        used.append(layer)
    leftover_camera = [t for t in targets if t.kind == "camera" and t not in owner]
    if leftover_camera and not any(layer.name == CAMERA_LAYER for layer in used):
        used.append(camera_layer())
        for t in leftover_camera:
            owner[t] = (CAMERA_LAYER, "")
    out = {t: owner[t][0] if t in owner else BODY_LAYER for t in targets if roles[t] == "body"}
    return tuple(used), out


#: A frame's exposure by its code (`exposure_codes`): 0 held, 1 a new inbetween, 2 a new key.
EXPOSURES = ("held", "inbetween", "key")


def exposure_codes(starts: np.ndarray, is_key: np.ndarray) -> np.ndarray:
    """Per frame, the index in `EXPOSURES` of its exposure: held where no new drawing starts,
    else a key or an inbetween drawing (``starts``, ``is_key``: a `TimeMap`'s, or one frame's)."""
    return np.asarray(starts, dtype=np.int8) * (1 + np.asarray(is_key, dtype=np.int8))


def exposure_of(tm: TimeMap, frame: int) -> str:
    """``key`` / ``inbetween`` when a new drawing of ``tm`` starts at ``frame``, else ``held``."""
    return EXPOSURES[int(exposure_codes(tm.starts[frame], tm.is_key[frame]))]


def exposures(tm: TimeMap) -> np.ndarray:
    """`exposure_of` every frame of ``tm`` at once (an object array of the names)."""
    return np.array(EXPOSURES, dtype=object)[exposure_codes(tm.starts, tm.is_key)]


def layer_summary(tm: TimeMap, n_frames: int) -> dict[str, Any]:
    """Drawings and the hold histogram of one time map (the plan's per-layer summary)."""
    starts = np.flatnonzero(tm.starts)
    holds = np.diff(np.append(starts, n_frames))
    hist: dict[int, int] = {}
    for h in holds:
        hist[int(h)] = hist.get(int(h), 0) + 1
    return {"drawings": int(len(starts)),
            "hold_histogram": {str(k): hist[k] for k in sorted(hist)},
            "keys": [int(k) for k in tm.keys]}
