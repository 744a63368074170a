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
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .channels import ChannelPlan
from .errors import SegmentOverrideError, SettingsError
from .face.brows import BrowPlan, mouth_onsets, plan_brows
from .face.eyes import EyePlan, found_blinks, motion_blinks, plan_eyes
from .face.gaze import GazePlan, plan_gaze
from .face.mouth import MouthPlan, plan_mouth
from .interfaces import HasParameters, MotionSource
from .layers import (BODY_LAYER, LayerPlan, assign_layers, exposure_of, exposures,
                     layer_summary)
from .limits import MAX_FRAMES
from .motion import Target
from .rig import Role
from .shapes import Drawn, Shape, Vowel
from .checks import true_runs
from .shot import SakugaSettings
from .keys import FoundKey, MergedKey, auto_keys
from .timing import TimeMap, body_time_map, identity_time_map

if TYPE_CHECKING:
    from .audio import Wav

__all__ = ["PLAN_SCHEMA", "PLAN_VERSION", "CHUNK_FRAMES", "ChannelPlan", "Plan", "build_plan"]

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
        if self.mouth.shake:  # the shout's shake moves the character on every shaken frame
            same[1:] &= ~self.mouth.shake_changes()
        for c in self.channels:
            bits = np.ascontiguousarray(c.values, dtype=np.float64).view(np.int64)
            same[1:] &= bits[1:] == bits[:-1]
            if c.shapes is not None:
                same[1:] &= np.array([a is b for a, b in zip(c.shapes[1:], c.shapes[:-1])],
                                     dtype=bool)
        same.setflags(write=False)
        return same

    def shapes_at(self, frame: int) -> dict[str, Drawn]:
        """The mouth and eye shapes the plan paints at ``frame`` (parameter name -> `Shape`,
        or for a vowel mouth's speech the `Vowel` whose drawing it shows).

        A rig maps these to its drawings; a channel showing its smooth value
        at ``frame`` (an eye outside a blink) has no shape there.
        """
        out: dict[str, Drawn] = {}
        for c in self.channels:
            if c.shapes is not None:
                s = c.shapes[frame]
                if s is not None:
                    out[c.target.name] = s
        return out

    def exposure(self, frame: int) -> str:
        """``key`` / ``inbetween`` when a new body drawing starts at ``frame``, else ``held``."""
        return exposure_of(self.time_map, frame)

    # -- reports --------------------------------------------------------------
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
            **({"shake": self._shake_summary()} if self.mouth.shake else {}),
            **({"layers": self._layers_summary()} if self.layers else {}),
        }

    def new_image_frames(self) -> np.ndarray:
        """Frames showing a new image: frame 0 and every frame where any channel's value
        differs from the frame before (body, mouth or eyes), a vowel mouth's drawing, or the
        shout's shake."""
        new = np.zeros(self.n_frames, dtype=bool)
        new[0] = True
        if self.mouth.shake:
            new[1:] |= self.mouth.shake_changes()
        for c in self.channels:
            new[1:] |= np.asarray(c.values[1:]) != np.asarray(c.values[:-1])
            if c.role == "mouth":
                new[1:] |= c.vowel_changes()
        return new

    def mouth_summary(self) -> dict[str, Any] | None:
        """How the mouth's changes sit against the body's drawings (None without a mouth).

        ``new_image_frames``: frames where the picture changes (any channel);
        ``body_drawings``: frames where a new body drawing starts; ``mouth_changes``:
        frames where a mouth drawing changes (its value, or a vowel mouth's vowel drawing),
        ``on_body_drawings`` of them on a body drawing frame; ``changes_after_a_change``:
        new-image frames right after another one.
        """
        mouths = [c for c in self.channels if c.role == "mouth" and c.shapes is not None]
        if not mouths:
            return None
        starts = np.asarray(self.time_map.starts, dtype=bool)
        changes = np.zeros(self.n_frames, dtype=bool)
        for c in mouths:
            v = np.asarray(c.values)
            changes[1:] |= v[1:] != v[:-1]
            changes[1:] |= c.vowel_changes()
        new = self.new_image_frames()
        return {"phase": self.settings.mouth.phase,
                "new_image_frames": int(new.sum()),
                "body_drawings": int(starts.sum()),
                "mouth_changes": int(changes.sum()),
                "on_body_drawings": int((changes & starts).sum()),
                "changes_after_a_change": int((new[1:] & new[:-1]).sum())}

    def _shake_summary(self) -> dict[str, Any]:
        """The shout's shake: its pixels and the runs of frames it moves the character on."""
        moved = [dx != 0 or dy != 0 for dx, dy in self.mouth.shake]
        return {"px": self.settings.mouth.shout_shake, "on": "1s",
                "frames": [list(r) for r in true_runs(np.array(moved))]}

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

    def row_fields(self) -> tuple[list[Field], list[Field], list[Field]]:
        """The fields of the plan's rows, as per-frame columns: ``(frame fields, layers,
        channels)``, each a list of ``(name, leaf or sub-fields)``; a leaf is ``(kind,
        per-frame values)``, kind ``int``, ``real`` (written rounded to 6 decimals), ``bool``
        or ``text`` (a string, a `Shape` or None); a mouth channel of a shot with a line also
        has its ``vowel``. One definition of a row for `rows`,
        `json_chunks` and `csv_chunks`; see docs/cli.md, "The plan"."""
        tm = self.time_map
        top: list[Field] = [("frame", ("int", np.arange(self.n_frames))),
                            ("body_time", ("real", tm.tau)), ("drawing", ("int", tm.drawing)),
                            ("key", ("bool", tm.is_key)), ("exposure", ("text", exposures(tm)))]
        if self.mouth.shake:  # the shout's shake: the character's offset, canvas px
            shake = np.asarray(self.mouth.shake, dtype=np.int64)
            top.append(("shake", [("x", ("int", shake[:, 0])), ("y", ("int", shake[:, 1]))]))
        layers: list[Field] = [(name, [("drawing", ("int", ltm.drawing)),
                                       ("exposure", ("text", exposures(ltm)))])
                               for name, ltm in self.layer_time_maps()] if self.layers else []
        none = (None,) * self.n_frames
        said: list[Field] = [("vowel", ("text", self.mouth.sounds))] if self.mouth.sounds else []
        channels: list[Field] = [
            (c.target.label, [("value", ("real", c.values)),
                              ("shape", ("text", c.shapes if c.shapes is not None else none)),
                              *(said if c.role == "mouth" else [])])
            for c in self.channels if c.role != "body"]
        return top, layers, channels

    def _json_fields(self) -> list[Field]:
        top, layers, channels = self.row_fields()
        return top + ([("layers", layers)] if layers else []) + channels

    def rows(self) -> list[dict[str, Any]]:
        """One row per frame, as the plan JSON's ``frames`` holds them (see docs/cli.md,
        "The plan")."""
        return _row_dicts(self._json_fields(), 0, self.n_frames)

    def json_chunks(self) -> Iterator[str]:
        """The plan JSON (`to_json`) in pieces of at most `CHUNK_FRAMES` frames: a long shot is
        written as it goes, holding one piece's text, not the whole document."""
        doc = {"schema": PLAN_SCHEMA, "version": PLAN_VERSION, "shot": self.name,
               "settings": self.settings.to_json(), "summary": self.summary(), "frames": []}
        head = json.dumps(doc, indent=1, ensure_ascii=False)
        assert head.endswith(' "frames": []\n}')
        yield head[:-len("[]\n}")] + "[\n"
        fields = self._json_fields()
        row = "  {\n" + _json_template(fields, 3) + "\n  }"
        leaves = list(_leaves(fields))
        for lo in range(0, self.n_frames, CHUNK_FRAMES):
            hi = min(self.n_frames, lo + CHUNK_FRAMES)
            cells = [_cells(kind, values[lo:hi], "json") for kind, values in leaves]
            yield (",\n" if lo else "") + ",\n".join(row % line for line in zip(*cells))
        yield "\n ]\n}\n"

    def to_json(self) -> str:
        return "".join(self.json_chunks())

    def csv_chunks(self) -> Iterator[str]:
        """The plan CSV (`to_csv`) in pieces of at most `CHUNK_FRAMES` frames: the frame
        fields (a shaking shot's ``shake:x``, ``shake:y`` after them), then each channel's
        (``LABEL:value``, ``LABEL:shape``), then each layer's (``layer:NAME:drawing``,
        ``layer:NAME:exposure``)."""
        top, layers, channels = self.row_fields()
        columns = [(name, node) for name, node in top if not isinstance(node, list)]
        columns += [(f"{name}:{n}", leaf) for name, node in top if isinstance(node, list)
                    for n, leaf in node]
        columns += [(f"{label}:{name}", leaf) for label, sub in channels for name, leaf in sub]
        columns += [(f"layer:{layer}:{name}", leaf) for layer, sub in layers for name, leaf in sub]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([name for name, _ in columns])
        for lo in range(0, self.n_frames, CHUNK_FRAMES):
            hi = min(self.n_frames, lo + CHUNK_FRAMES)
            w.writerows(zip(*[_cells(kind, values[lo:hi], "csv")
                              for _, (kind, values) in columns]))
            yield buf.getvalue()
            buf.seek(0)
            buf.truncate()

    def to_csv(self) -> str:
        return "".join(self.csv_chunks())


#: Frames per piece of the streamed plan (`Plan.json_chunks`, `Plan.csv_chunks`).
CHUNK_FRAMES = 4096

#: A row field: ``(name, (kind, per-frame values))`` or ``(name, [sub-fields])``.
Field = tuple[str, Any]


def _leaves(fields: list[Field]) -> Iterator[tuple[str, Any]]:
    """The leaves of ``fields`` in order (depth first)."""
    for _, node in fields:
        if isinstance(node, list):
            yield from _leaves(node)
        else:
            yield node


def _plain(value: Any) -> Any:
    """A text leaf's value as the row holds it: a `Shape` or `Vowel` as its name, a string,
    or None."""
    return value.value if isinstance(value, (Shape, Vowel)) else value


def _cells(kind: str, values: Any, form: str) -> list[Any]:
    """One leaf's values over some frames as ``form``: ``json`` (JSON text), ``csv`` (the
    CSV cell) or ``row`` (the row's Python value). Each distinct value is formatted once."""
    if kind == "real":  # rounded to 6 decimals; distinct by bits (0.0 and -0.0 apart)
        bits = np.ascontiguousarray(values, dtype=np.float64).view(np.int64)
        distinct, where = np.unique(bits, return_inverse=True)
        rounded = [round(v, 6) for v in distinct.view(np.float64).tolist()]
        text = (rounded if form == "row" else [json.dumps(v) for v in rounded] if form == "json"
                else [f"{v:.6f}" for v in rounded])
        return np.array(text, dtype=object)[where.reshape(-1)].tolist()
    if kind == "int":
        ints = np.asarray(values, dtype=np.int64).tolist()
        return ints if form == "row" else list(map(str, ints))
    if kind == "bool":
        flags = np.asarray(values, dtype=bool).tolist()
        if form == "row":
            return flags
        yes, no = ("true", "false") if form == "json" else ("1", "0")
        return [yes if f else no for f in flags]
    memo = {v: _plain(v) for v in set(values)}
    if form == "json":
        memo = {v: json.dumps(p, ensure_ascii=False) for v, p in memo.items()}
    elif form == "csv":
        memo = {v: p or "" for v, p in memo.items()}
    return [memo[v] for v in values]


def _row_dicts(fields: list[Field], lo: int, hi: int) -> list[dict[str, Any]]:
    """The rows of frames ``lo .. hi - 1`` as dicts (nested fields as nested dicts)."""
    columns = [(name, _row_dicts(node, lo, hi) if isinstance(node, list)
                else _cells(node[0], node[1][lo:hi], "row")) for name, node in fields]
    return [{name: col[i] for name, col in columns} for i in range(hi - lo)]


def _json_template(fields: list[Field], depth: int) -> str:
    """A row's JSON as ``json.dumps(row, indent=1)`` lays it out ``depth`` deep, with ``%s``
    for each leaf's text."""
    pad = " " * depth
    lines = []
    for name, node in fields:
        key = json.dumps(name, ensure_ascii=False).replace("%", "%%")
        if not isinstance(node, list):
            lines.append(f"{pad}{key}: %s")
        elif node:
            lines.append(f"{pad}{key}: {{\n{_json_template(node, depth + 1)}\n{pad}}}")
        else:
            lines.append(f"{pad}{key}: {{}}")
    return ",\n".join(lines)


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

    channels: list[ChannelPlan] = [ChannelPlan(c.target, "body", tm.sample(c.evaluate))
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
        channels += [ChannelPlan(c.target, "body", ltm.sample(c.evaluate), layer=layer.name)
                     for c in timed]
    # the face: each part times its own channels against the body's drawings
    mouth_channels, mouth = plan_mouth(rig.parameters, motion, settings, tm, dialogue=dialogue,
                                       settings_file=settings_file)
    blinked = motion_blinks(rig.parameters, motion, settings)  # found once, for gaze and eyes
    gaze_channels, gaze = plan_gaze(
        rig.parameters, motion, settings, tm,
        blinks=found_blinks(rig.parameters, motion, settings, blinked),
        eyes=any(p.role is Role.EYE_OPEN for p in rig.parameters), settings_file=settings_file)
    eye_channels, eyes = plan_eyes(rig.parameters, motion, settings, tm, added=gaze.blinks,
                                   found=blinked)
    brow_channels, brows = plan_brows(rig.parameters, motion, settings, tm,
                                      onsets=mouth_onsets(mouth_channels))
    channels += mouth_channels + eye_channels + gaze_channels + brow_channels
    return Plan(name, n, settings, tm, key_source, tuple(found), tuple(channels),
                mouth=mouth, eyes=eyes, gaze=gaze, brows=brows, key_points=merged,
                layers=tuple(layer_plans))
