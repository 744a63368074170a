"""The whole-timeline plan: body time map, mouth and eye repaint, per-frame channel values.

`build_plan` is computed once for the whole shot; rendering any frame range
reads its rows, so a range rendered alone equals those frames of a full render
(chunk invariance). The plan is also what `sakuga-render plan` prints.
"""

from __future__ import annotations

import csv
import io
import json
from collections import Counter
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .channels import ChannelPlan
from .errors import SegmentOverrideError, SettingsError
from .face.brows import BrowPlan, mouth_onsets, plan_brows
from .face.eyes import EyePlan, found_blinks, plan_eyes
from .face.gaze import GazePlan, plan_gaze
from .face.mouth import MouthPlan, plan_mouth
from .interfaces import HasParameters, MotionSource
from .layers import BODY_LAYER, LayerPlan, assign_layers, exposure_of, layer_summary
from .limits import MAX_FRAMES
from .motion import Target
from .rig import Role
from .shapes import Shape
from .shot import SakugaSettings
from .keys import FoundKey, MergedKey, auto_keys
from .timing import TimeMap, body_time_map, identity_time_map

if TYPE_CHECKING:
    from .audio import Wav

__all__ = ["PLAN_SCHEMA", "PLAN_VERSION", "ChannelPlan", "Plan", "build_plan"]

PLAN_SCHEMA = "sakuga_render.plan"
PLAN_VERSION = 1


@dataclass(frozen=True)
class Plan:
    """The sakuga (or smooth) plan of a shot: everything the renderer needs, per frame."""

    name: str
    n_frames: int
    settings: SakugaSettings
    time_map: TimeMap
    key_source: str  # "explicit", "keyframes", "found" or "smooth"
    found_keys: tuple[FoundKey, ...]
    channels: tuple[ChannelPlan, ...]
    mouth: MouthPlan = field(default_factory=MouthPlan)  # speech ranges, rules, dialogue
    eyes: EyePlan = field(default_factory=EyePlan)  # the blinks and their eye channels
    gaze: GazePlan = field(default_factory=GazePlan)
    brows: BrowPlan = field(default_factory=BrowPlan)
    key_points: tuple[MergedKey, ...] = ()  # keys from point times: the point times merged per key
    layers: tuple[LayerPlan, ...] = ()  # the named timing layers (the body is `time_map`)

    @property
    def has_camera(self) -> bool:
        """Whether the frames go through the camera (camera channels or a background painting)."""
        return bool(self.settings.backgrounds) or any(c.target.kind == "camera"
                                                      for c in self.channels)

    def time_map_of(self, layer: str) -> TimeMap:
        """The time map of the layer named ``layer`` (``body``: `time_map`)."""
        return next((lp.time_map for lp in self.layers if lp.name == layer), self.time_map)

    def layer_time_maps(self) -> list[tuple[str, TimeMap]]:
        """``(name, time map)`` of every layer, the body first (only the body without layers)."""
        return [(BODY_LAYER, self.time_map)] + [(lp.name, lp.time_map) for lp in self.layers]

    def values_at(self, frame: int) -> dict[Target, float]:
        """Every animated channel's value at output ``frame``."""
        return {c.target: float(c.values[frame]) for c in self.channels}

    @cached_property
    def repeats_previous(self) -> np.ndarray:
        """Per frame, whether it shows exactly the previous frame's channel values (bit for bit)
        and shapes (frame 0: False).

        A rig's pose is a function of those alone, so such a frame has the previous frame's
        pose: `sakuga_render.frames.FrameSource` does not pose it again (a held drawing costs
        a comparison, not a pose).
        """
        same = np.ones(self.n_frames, dtype=bool)
        same[:1] = False
        for c in self.channels:
            bits = np.ascontiguousarray(c.values, dtype=np.float64).view(np.int64)
            same[1:] &= bits[1:] == bits[:-1]
            if c.shapes is not None:
                same[1:] &= np.array([a is b for a, b in zip(c.shapes[1:], c.shapes[:-1])],
                                     dtype=bool)
        same.setflags(write=False)
        return same

    def shapes_at(self, frame: int) -> dict[str, Shape]:
        """The mouth and eye shapes the plan paints at ``frame`` (parameter name -> `Shape`).

        A rig maps these to its drawings; a channel showing its smooth value
        at ``frame`` (an eye outside a blink) has no shape there.
        """
        out: dict[str, Shape] = {}
        for c in self.channels:
            if c.shapes is not None:
                s = c.shapes[frame]
                if s is not None:
                    out[c.target.name] = s
        return out

    def exposure(self, frame: int) -> str:
        """``key`` / ``inbetween`` when a new body drawing starts at ``frame``, else ``held``."""
        tm = self.time_map
        if not tm.starts[frame]:
            return "held"
        return "key" if tm.is_key[frame] else "inbetween"

    # -- reports --------------------------------------------------------------
    def rows(self) -> list[dict[str, Any]]:
        """One row per frame (see docs/cli.md, "The plan")."""
        tm = self.time_map
        out = []
        for i in range(self.n_frames):
            row: dict[str, Any] = {
                "frame": i,
                "body_time": round(float(tm.tau[i]), 6),
                "drawing": int(tm.drawing[i]),
                "key": bool(tm.is_key[i]),
                "exposure": self.exposure(i),
            }
            if self.layers:
                row["layers"] = {name: {"drawing": int(ltm.drawing[i]),
                                        "exposure": exposure_of(ltm, i)}
                                 for name, ltm in self.layer_time_maps()}
            for c in self.channels:
                if c.role == "body":
                    continue
                shape = c.shapes[i] if c.shapes is not None else None
                row[c.target.label] = {"value": round(float(c.values[i]), 6),
                                       "shape": shape.value if shape is not None else None}
                if c.role == "mouth" and self.mouth.sounds:
                    row[c.target.label]["vowel"] = self.mouth.sounds[i]
            out.append(row)
        return out

    def summary(self) -> dict[str, Any]:
        tm = self.time_map
        starts = np.flatnonzero(tm.starts)
        holds = np.diff(np.append(starts, self.n_frames))
        hist = Counter(int(h) for h in holds)
        found = {k.frame: k.reason for k in self.found_keys}
        points = {k.frame: [round(t, 4) for t in k.points] for k in self.key_points}
        mouth = self.mouth_summary()
        return {
            "frames": self.n_frames,
            "drawings": int(len(starts)),
            "hold_histogram": {str(k): hist[k] for k in sorted(hist)},
            "keys": [{"frame": int(k), "source": self.key_source,
                      **({"reason": found[k]} if k in found else {}),
                      **({"points": points[k]} if k in points else {})} for k in tm.keys],
            "speech_ranges": {label: [list(r) for r in ranges]
                              for label, ranges in self.mouth.speech},
            "speech_rules": {label: [{"range": [a, b], "rule": rule} for a, b, rule in rules]
                             for label, rules in self.mouth.speech_rules},
            "blinks": [{"channels": list(members),
                        "closing_start": b.closing_start, "c_start": b.c_start, "c_end": b.c_end,
                        "open_frame": b.open_frame, "o_semi": b.o_semi, "o_term": b.o_term,
                        "n_eye": b.n_eye, "window": [b.closing_start, b.end],
                        **({"reason": why} if why != "motion" else {})}
                       for b, members, why in zip(self.eyes.blinks, self.eyes.blink_channels,
                                                  self.eyes.reasons)],
            **({"gaze": self.gaze.summary()} if self.gaze.channels else {}),
            **({"brows": self.brows.summary()} if self.brows.channels else {}),
            **({"mouth": mouth} if mouth is not None else {}),
            **({"line": {"sounds": "".join(self.mouth.line),
                         "shouts": [list(r) for r in self.mouth.shouts],
                         "syllables": [[y.text, y.sound, y.first, y.last]
                                       for y in self.mouth.syllables]}}
               if self.mouth.line else {}),
            **({"audio": self.mouth.audio.summary()} if self.mouth.audio is not None else {}),
            **({"layers": self._layers_summary()} if self.layers else {}),
        }

    def new_image_frames(self) -> np.ndarray:
        """Frames showing a new image: frame 0 and every frame where any channel's value
        differs from the frame before (body, mouth or eyes)."""
        new = np.zeros(self.n_frames, dtype=bool)
        new[0] = True
        for c in self.channels:
            new[1:] |= np.asarray(c.values[1:]) != np.asarray(c.values[:-1])
        return new

    def mouth_summary(self) -> dict[str, Any] | None:
        """How the mouth's changes sit against the body's drawings (None without a mouth).

        ``new_image_frames``: frames where the picture changes (any channel);
        ``body_drawings``: frames where a new body drawing starts; ``mouth_changes``:
        frames where a mouth shape changes, ``on_body_drawings`` of them on a body drawing
        frame; ``changes_after_a_change``: new-image frames right after another one.
        """
        mouths = [c for c in self.channels if c.role == "mouth" and c.shapes is not None]
        if not mouths:
            return None
        starts = np.asarray(self.time_map.starts, dtype=bool)
        changes = np.zeros(self.n_frames, dtype=bool)
        for c in mouths:
            v = np.asarray(c.values)
            changes[1:] |= v[1:] != v[:-1]
        new = self.new_image_frames()
        return {"phase": self.settings.mouth.phase,
                "new_image_frames": int(new.sum()),
                "body_drawings": int(starts.sum()),
                "mouth_changes": int(changes.sum()),
                "on_body_drawings": int((changes & starts).sum()),
                "changes_after_a_change": int((new[1:] & new[:-1]).sum())}

    def _layers_summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        body = [c.target.label for c in self.channels if c.role == "body" and c.layer == BODY_LAYER]
        out[BODY_LAYER] = {"channels": body, "koma": self.settings.koma,
                           "spacing": self.settings.spacing.value, "key_source": self.key_source,
                           **layer_summary(self.time_map, self.n_frames)}
        for lp in self.layers:
            out[lp.name] = {"channels": list(lp.labels), "koma": lp.settings.koma,
                            "spacing": lp.settings.spacing.value, "key_source": lp.key_source,
                            **layer_summary(lp.time_map, self.n_frames)}
        return out

    def to_json(self) -> str:
        doc = {"schema": PLAN_SCHEMA, "version": PLAN_VERSION, "shot": self.name,
               "settings": self.settings.to_json(), "summary": self.summary(),
               "frames": self.rows()}
        return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"

    def to_csv(self) -> str:
        buf = io.StringIO()
        cols = ["frame", "body_time", "drawing", "key", "exposure"]
        extra = [c.target.label for c in self.channels if c.role != "body"]
        said = {c.target.label for c in self.channels if c.role == "mouth"} \
            if self.mouth.sounds else set()
        header = cols + [f"{label}{suffix}" for label in extra
                         for suffix in ((":value", ":shape", ":vowel") if label in said
                                        else (":value", ":shape"))]
        names = [name for name, _ in self.layer_time_maps()] if self.layers else []
        header += [f"layer:{name}{suffix}" for name in names for suffix in (":drawing", ":exposure")]
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for row in self.rows():
            line = [row["frame"], f"{row['body_time']:.6f}", row["drawing"],
                    int(row["key"]), row["exposure"]]
            for label in extra:
                cell = row[label]
                line += [f"{cell['value']:.6f}", cell["shape"] or ""]
                if label in said:
                    line.append(cell["vowel"] or "")
            for name in names:
                line += [row["layers"][name]["drawing"], row["layers"][name]["exposure"]]
            w.writerow(line)
        return buf.getvalue()


def _role(params: dict, target: Target) -> str:
    if target.kind != "parameter" or target.name not in params:
        return "body"
    return {Role.MOUTH_OPEN: "mouth", Role.EYE_OPEN: "eye", Role.GAZE: "gaze",
            Role.BROW: "brow"}.get(params[target.name].role, "body")


def build_plan(name: str, rig: HasParameters, motion: MotionSource, settings: SakugaSettings,
               *, settings_file: str | None = None, dialogue: Wav | None = None) -> Plan:
    """Compute the plan of a whole shot (see ``docs/timing-model.md``). Pure: no file is read.

    ``rig`` is anything with ``.parameters`` (a sequence of `Parameter`: name,
    range, default, role): a `Rig`, an imported rig, or just the parameters of
    a motion without a rig. ``motion.channels`` need ``.target``,
    ``.key_frames`` and ``.evaluate(times)`` (see `MotionSource`).
    ``dialogue`` is the decoded WAV that ``settings.mouth.audio`` names
    (`sakuga_render.audio.read_wav`; `sakuga_render.api` reads it for you).
    Errors are `SettingsError` whose message names ``settings_file`` and
    the setting's JSON path.
    """
    n = motion.n_frames
    if not 1 <= n <= MAX_FRAMES:
        raise SettingsError(f"the motion has {n} frames; shots have 1 to {MAX_FRAMES} frames "
                            "(two hours at 24 fps)", file=getattr(motion, "path", None))
    params = {p.name: p for p in rig.parameters}
    roles = {c.target: _role(params, c.target) for c in motion.channels}
    named, layer_of = assign_layers([c.target for c in motion.channels], roles, settings.layers,
                                    file=settings_file)
    body = [c for c in motion.channels if roles[c.target] == "body"
            and layer_of[c.target] == BODY_LAYER]

    def settings_error(where: str, exc: SettingsError) -> SettingsError:
        return SettingsError(f"{where}: {exc.detail}", file=settings_file)

    found: tuple[FoundKey, ...]
    merged: tuple[MergedKey, ...] = ()
    if settings.smooth:
        tm = identity_time_map(n)
        key_source, found = "smooth", ()
    else:
        try:
            if settings.keys is not None:
                keys, key_source, found = settings.keys, "explicit", ()
            else:
                keys, key_source, found, merged = auto_keys(motion, body, n, settings)
            tm = body_time_map(keys, n, settings.default_spec(), settings.segment_specs())
        except SegmentOverrideError as exc:  # name the fix (issue 18)
            fixed = SettingsError(f"{exc.detail}; add {exc.frame} to the keys, or remove the "
                                  f"segment override with \"key\": {exc.frame}", field=exc.field)
            raise settings_error(f"sakuga.{exc.field}", fixed) from None
        except SettingsError as exc:
            raise settings_error(f"sakuga.{exc.field or 'keys'}", exc) from None

    channels: list[ChannelPlan] = [ChannelPlan(c.target, "body", c.evaluate(tm.tau))
                                   for c in body]
    layer_plans: list[LayerPlan] = []
    for layer in named:
        timed = [c for c in motion.channels if layer_of.get(c.target) == layer.name]
        lfound: tuple[FoundKey, ...]
        if settings.smooth:
            ltm, lsource, lfound = identity_time_map(n), "smooth", ()
        else:
            if layer.keys is not None:
                lkeys, lsource, lfound = layer.keys, "explicit", ()
            else:
                lkeys, lsource, lfound, _ = auto_keys(motion, timed, n, layer)
            try:
                ltm = body_time_map(lkeys, n, layer.default_spec(), layer.segment_specs())
            except SettingsError as exc:
                where = f"{layer.path}.{exc.field or 'keys'}" if layer.path \
                    else f"layer {layer.name!r}"
                raise settings_error(where, exc) from None
        layer_plans.append(LayerPlan(layer.name, layer, ltm, lsource, tuple(lfound),
                                     tuple(c.target.label for c in timed)))
        channels += [ChannelPlan(c.target, "body", c.evaluate(ltm.tau), layer=layer.name)
                     for c in timed]
    # the face: each part times its own channels against the body's drawings
    mouth_channels, mouth = plan_mouth(rig.parameters, motion, settings, tm, dialogue=dialogue,
                                       settings_file=settings_file)
    gaze_channels, gaze = plan_gaze(
        rig.parameters, motion, settings, tm, blinks=found_blinks(rig.parameters, motion, settings),
        eyes=any(p.role is Role.EYE_OPEN for p in rig.parameters), settings_file=settings_file)
    eye_channels, eyes = plan_eyes(rig.parameters, motion, settings, tm, added=gaze.blinks)
    brow_channels, brows = plan_brows(rig.parameters, motion, settings, tm,
                                      onsets=mouth_onsets(mouth_channels))
    channels += mouth_channels + eye_channels + gaze_channels + brow_channels
    return Plan(name, n, settings, tm, key_source, tuple(found), tuple(channels),
                mouth=mouth, eyes=eyes, gaze=gaze, brows=brows, key_points=merged,
                layers=tuple(layer_plans))
