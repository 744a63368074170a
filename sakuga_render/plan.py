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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import SettingsError
from .motion import Motion, Target
from .rig import Rig, Role
from .shapes import (Blink, Shape, eye_track, find_blinks, levels, merge_blinks, mouth_track,
                     speech_ranges)
from .shot import SakugaSettings
from .timing import FoundKey, TimeMap, body_time_map, find_keys, identity_time_map, is_baked

if TYPE_CHECKING:
    from .audio import MouthAudio

PLAN_SCHEMA = "sakuga_render.plan"
PLAN_VERSION = 1


@dataclass(frozen=True)
class ChannelPlan:
    """One animated channel over the shot: its role, per-frame values and (mouth/eye) shapes."""

    target: Target
    role: str  # "body", "mouth" or "eye"
    values: np.ndarray
    shapes: tuple[Shape | None, ...] | None = None
    levels: tuple[float, float, float] | None = None  # (low, mid, high) for mouth/eye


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
    speech: tuple[tuple[str, tuple[tuple[int, int], ...]], ...]
    blinks: tuple[Blink, ...]
    blink_channels: tuple[tuple[str, ...], ...]  # the eye parameters taking part in each blink
    audio: MouthAudio | None = None  # the dialogue that drives the mouth, when one is given

    def values_at(self, frame: int) -> dict[Target, float]:
        """Every animated channel's value at output ``frame``."""
        return {c.target: float(c.values[frame]) for c in self.channels}

    def exposure(self, frame: int) -> str:
        """``key`` / ``inbetween`` when a new body drawing starts at ``frame``, else ``held``."""
        tm = self.time_map
        if not tm.starts[frame]:
            return "held"
        return "key" if tm.is_key[frame] else "inbetween"

    # -- reports --------------------------------------------------------------
    def rows(self) -> list[dict[str, Any]]:
        """One row per frame (see the README's "plan output" section)."""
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
            for c in self.channels:
                if c.role == "body":
                    continue
                shape = c.shapes[i] if c.shapes is not None else None
                row[c.target.label] = {"value": round(float(c.values[i]), 6),
                                       "shape": shape.value if shape is not None else None}
            out.append(row)
        return out

    def summary(self) -> dict[str, Any]:
        tm = self.time_map
        starts = np.flatnonzero(tm.starts)
        holds = np.diff(np.append(starts, self.n_frames))
        hist = Counter(int(h) for h in holds)
        found = {k.frame: k.reason for k in self.found_keys}
        return {
            "frames": self.n_frames,
            "drawings": int(len(starts)),
            "hold_histogram": {str(k): hist[k] for k in sorted(hist)},
            "keys": [{"frame": int(k), "source": self.key_source,
                      **({"reason": found[k]} if k in found else {})} for k in tm.keys],
            "speech_ranges": {label: [list(r) for r in ranges] for label, ranges in self.speech},
            "blinks": [{"channels": list(members),
                        "closing_start": b.closing_start, "c_start": b.c_start, "c_end": b.c_end,
                        "open_frame": b.open_frame, "o_semi": b.o_semi, "o_term": b.o_term,
                        "n_eye": b.n_eye, "window": [b.closing_start, b.end]}
                       for b, members in zip(self.blinks, self.blink_channels)],
            **({"audio": self.audio.summary()} if self.audio is not None else {}),
        }

    def to_json(self) -> str:
        doc = {"schema": PLAN_SCHEMA, "version": PLAN_VERSION, "shot": self.name,
               "settings": self.settings.to_json(), "summary": self.summary(),
               "frames": self.rows()}
        return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"

    def to_csv(self) -> str:
        buf = io.StringIO()
        cols = ["frame", "body_time", "drawing", "key", "exposure"]
        extra = [c.target.label for c in self.channels if c.role != "body"]
        header = cols + [f"{label}{suffix}" for label in extra for suffix in (":value", ":shape")]
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for row in self.rows():
            line = [row["frame"], f"{row['body_time']:.6f}", row["drawing"],
                    int(row["key"]), row["exposure"]]
            for label in extra:
                cell = row[label]
                line += [f"{cell['value']:.6f}", cell["shape"] or ""]
            w.writerow(line)
        return buf.getvalue()


def _role(params: dict, target: Target) -> str:
    if target.kind != "parameter" or target.name not in params:
        return "body"
    return {Role.MOUTH_OPEN: "mouth", Role.EYE_OPEN: "eye"}.get(params[target.name].role, "body")


def _auto_keys(motion: Motion, body: list, n_frames: int, min_spacing: int
               ) -> tuple[tuple[int, ...], str, tuple[FoundKey, ...]]:
    key_frames = [c.key_frames for c in body]
    if body and is_baked(key_frames, n_frames):
        frames = np.arange(n_frames, dtype=np.float64)
        curves = {c.target.label: c.evaluate(frames) for c in body}
        found = tuple(find_keys(curves, min_spacing=min_spacing))
        return tuple(k.frame for k in found), "found", found
    keys = {0, n_frames - 1}
    for frames in key_frames:
        keys.update(int(round(f)) for f in frames if 0 <= round(f) <= n_frames - 1)
    return tuple(sorted(keys)), "keyframes", ()


def build_plan(name: str, rig: Rig, motion: Motion, settings: SakugaSettings,
               *, settings_file: str | None = None) -> Plan:
    """Compute the plan of a whole shot (see ``docs/timing-model.md``).

    ``rig`` is anything with ``.parameters`` (a sequence of `Parameter`: name,
    range, default, role): a `Rig`, an imported rig, or just the parameters of
    a motion without a rig. ``motion.channels`` need ``.target``,
    ``.key_frames`` and ``.evaluate(times)``.
    """
    n = motion.n_frames
    frames = np.arange(n, dtype=np.float64)
    params = {p.name: p for p in rig.parameters}
    roles = {c.target: _role(params, c.target) for c in motion.channels}
    body = [c for c in motion.channels if roles[c.target] == "body"]

    def settings_error(where: str, exc: SettingsError) -> SettingsError:
        return SettingsError(f"{where}: {exc.detail}", file=settings_file)

    if settings.smooth:
        tm = identity_time_map(n)
        key_source, found = "smooth", ()
    else:
        if settings.keys is not None:
            keys, key_source, found = settings.keys, "explicit", ()
        else:
            keys, key_source, found = _auto_keys(motion, body, n, settings.keys_min_spacing)
        try:
            tm = body_time_map(keys, n, settings.default_spec(), settings.segment_specs())
        except SettingsError as exc:
            raise settings_error("sakuga.keys" if "segment" not in exc.detail
                                 else "sakuga.segments", exc) from None

    channels: list[ChannelPlan] = [ChannelPlan(c.target, "body", c.evaluate(tm.tau))
                                   for c in body]
    speech: list[tuple[str, tuple[tuple[int, int], ...]]] = []

    # mouth: every mouth_open parameter that is animated (or has cues or audio)
    mouth_params = [p for p in rig.parameters if p.role is Role.MOUTH_OPEN]
    audio = None
    if settings.mouth.audio is not None and not settings.smooth:
        from .audio import mouth_from_audio, read_wav

        try:
            audio = mouth_from_audio(read_wav(settings.mouth.audio), n, settings.mouth.koma,
                                     settings.mouth.audio_offset, settings.mouth.audio_thresholds)
        except SettingsError as exc:
            raise settings_error("sakuga.mouth", exc) from None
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
        else:
            ranges = tuple(speech_ranges(smooth_v, low, high, settings.mouth.tolerance))
        if audio is None:
            shapes = tuple(mouth_track(n, ranges, settings.mouth.koma, settings.seed))
        value_of = {Shape.CLOSED: low, Shape.MID: mid, Shape.OPEN: high}
        values = np.array([value_of[s] for s in shapes], dtype=np.float64)
        channels.append(ChannelPlan(target, "mouth", values, shapes, (low, mid, high)))
        speech.append((p.name, ranges))

    # eyes: blinks found per channel, merged across channels so left and right stay in sync
    eye_targets = [Target("parameter", p.name) for p in rig.parameters
                   if p.role is Role.EYE_OPEN and motion.channel(Target("parameter", p.name))]
    blinks: list[Blink] = []
    blink_members: list[tuple[str, list[Blink]]] = []
    eye_info = []
    for target in eye_targets:
        p = params[target.name]
        smooth_v = motion.channel(target).evaluate(frames)
        lv = levels(smooth_v, p.min, p.max, settings.eyes.r_mid)
        eye_info.append((target, smooth_v, lv))
    if settings.smooth:
        for target, smooth_v, lv in eye_info:
            channels.append(ChannelPlan(target, "eye", smooth_v, None, lv))
    elif eye_info:
        per_channel = [find_blinks(v, lv[0], lv[2], settings.eyes.tolerance)
                       for _, v, lv in eye_info]
        blinks = list(merge_blinks(per_channel, n))
        for (target, _, (low, mid, high)), own in zip(eye_info, per_channel):
            # this eye repaints the shared windows it takes part in (a wink stays one-eyed)
            mine = [b for b in blinks if any(_overlap(b, o) for o in own)]
            channels.append(_eye_channel(motion, target, tm, mine, (low, mid, high), n))
            blink_members.append((target.name, mine))

    members = tuple(tuple(name for name, mine in blink_members if b in mine) for b in blinks)
    return Plan(name, n, settings, tm, key_source, tuple(found), tuple(channels),
                tuple(speech), tuple(blinks), members, audio)


def _overlap(a: Blink, b: Blink) -> bool:
    return a.closing_start <= b.end and b.closing_start <= a.end


def _eye_channel(motion: Motion, target: Target, tm: TimeMap, blinks: list[Blink],
                 lv: tuple[float, float, float], n: int) -> ChannelPlan:
    """An eye channel: the blink pattern inside ``blinks``, the body time map elsewhere.

    Outside blinks the eye is sampled at the body source time; where that time
    falls inside a blink's smooth window (a held drawing, or a tsume drawing
    sampled ahead) the eye shows open, so only the three drawings ever appear
    around a blink.
    """
    low, mid, high = lv
    in_span = np.zeros(n, dtype=bool)
    for b in blinks:
        in_span[b.closing_start:b.end + 1] = True
    tau = tm.tau
    lo = np.clip(np.floor(tau).astype(int), 0, n - 1)
    hi = np.clip(np.ceil(tau).astype(int), 0, n - 1)
    values = np.where(in_span[lo] | in_span[hi], high, motion.channel(target).evaluate(tau))
    value_of = {Shape.CLOSED: low, Shape.MID: mid, Shape.OPEN: high}
    shapes = tuple(eye_track(n, blinks))
    for i, s in enumerate(shapes):
        if s is not None:
            values[i] = value_of[s]
    return ChannelPlan(target, "eye", values, shapes, lv)
