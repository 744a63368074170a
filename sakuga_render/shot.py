"""Shots: a rig, a motion and the sakuga settings, from a ``.shot.json`` file and CLI flags.

The settings are plain frozen values; `apply_overrides` returns new settings
with the CLI's flags applied (a flag replaces the shot-wide value and the
same setting in every per-segment override).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import checks
from .audio import AudioThresholds
from .camera import Background
from .names import is_inside, name_problem
from .errors import ImageError, SettingsError
from .jsondoc import Node, load_json, one_of
from .layers import CAMERA_LAYER, SELECTOR_KINDS, LayerSettings, Selector
from .rig import probe_image, project_folder
from .timing import SegmentTiming, Spacing

SHOT_SCHEMA = "sakuga_render.shot"
SHOT_VERSION = 1
_DEFAULT_TIMING = SegmentTiming()


@dataclass(frozen=True)
class MouthSettings:
    """Three-shape mouth: hold length (frames), mid ratio, speech tolerance, optional cues.

    ``audio`` (a WAV) replaces the speech ranges and random shapes with ones that
    follow the dialogue (see ``sakuga_render.audio`` and ``docs/audio.md``);
    ``audio_offset`` frames the mouth drawing leads the sound by (negative:
    lags); ``audio_thresholds`` the loudness thresholds. ``phase`` is where the
    mouth's changes fall: ``"body"`` (default) on the body's drawing frames where
    the minimum hold allows, so the whole face changes on the same frames;
    ``"speech"`` every ``koma`` frames from each speech range's first frame.
    ``line`` (a line of dialogue, Japanese or English; ``language`` ``auto``,
    ``ja`` or ``en``) times the shapes to its vowels (`sakuga_render.face.vowels`);
    ``phones`` takes the vowels from the ``audio`` itself instead (offline phone
    recognition, `sakuga_render.face.phones`). ``shout_shake``: the pixels a
    shout (`sakuga_render.face.mouth.shout_runs`) shakes the character by on
    every frame (ブレ on 1s; 0: no shake).
    """

    koma: int = 3
    r_mid: float = 0.5
    tolerance: float = 0.05
    cues: tuple[tuple[int, int], ...] | None = None
    audio: Path | None = None
    audio_offset: int = 1
    audio_thresholds: AudioThresholds = field(default_factory=AudioThresholds)
    phase: str = "body"
    line: str | None = None
    language: str = "auto"
    phones: bool = False
    shout_shake: int = 2


@dataclass(frozen=True)
class EyeSettings:
    """Blink repaint: mid ratio and the open/closed tolerance (fraction of the range)."""

    r_mid: float = 0.5
    tolerance: float = 0.05


#: The Live2D and own-rig channels whose turn is the head's (degrees): a wide one gets a blink.
HEAD_CHANNELS = ("ParamAngleX", "ParamAngleY", "PARAM_ANGLE_X", "PARAM_ANGLE_Y",
                 "head.rotation_deg")


@dataclass(frozen=True)
class GazeSettings:
    """Gaze darts (`sakuga_render.face.gaze`): what a dart is and when it gets a blink.

    ``quick``: a move of the gaze taking at most this many frames in the motion
    is a dart (the new pose in one drawing, or two with the cushion);
    ``cushion``: a dart shows one drawing most of the way before the pose;
    ``blink``: a dart at least this wide (a fraction of the gaze parameter's
    range) gets a blink on it; ``turn``: so does a head turn of at least this
    many degrees on one of ``head`` (channel labels); ``looks``: per gaze
    parameter, ``(frame, value)`` poses from the shot that replace its curve.
    """

    quick: int = 12
    cushion: bool = True
    blink: float = 0.5
    turn: float = 20.0
    head: tuple[str, ...] = HEAD_CHANNELS
    looks: tuple[tuple[str, tuple[tuple[int, float], ...]], ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"quick": self.quick, "cushion": self.cushion, "blink": self.blink,
                "turn": self.turn, "head": list(self.head),
                "looks": {name: [[f, v] for f, v in poses] for name, poses in self.looks}}


@dataclass(frozen=True)
class BrowSettings:
    """Brow snaps (`sakuga_render.face.brows`): ``quick`` and ``cushion`` as for the gaze;
    ``lead``: a brow change near the mouth's onset comes this many frames before it."""

    quick: int = 12
    cushion: bool = True
    lead: int = 2

    def to_json(self) -> dict[str, Any]:
        return {"quick": self.quick, "cushion": self.cushion, "lead": self.lead}


@dataclass(frozen=True, kw_only=True)
class SakugaSettings(SegmentTiming):
    """Everything the plan needs besides the rig and the motion.

    The shot-wide timing is the fields of `SegmentTiming` (``keys``,
    ``keys_min_spacing``, ``koma``, ``spacing``, ``tame``, ``tsume``,
    ``segments``); every field is given by keyword.
    """

    mouth: MouthSettings = field(default_factory=MouthSettings)
    eyes: EyeSettings = field(default_factory=EyeSettings)
    gaze: GazeSettings = field(default_factory=GazeSettings)
    brows: BrowSettings = field(default_factory=BrowSettings)
    seed: int = 0
    smooth: bool = False
    #: named timing layers (``sakuga.layers``); the shot-wide fields above time the body
    layers: tuple[LayerSettings, ...] = ()
    #: background paintings (the shot's ``background``), back to front
    backgrounds: tuple[Background, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The resolved settings, as the plan reports them."""
        return {
            **self.timing_json(),
            "mouth": {"koma": self.mouth.koma, "r_mid": self.mouth.r_mid,
                      "tolerance": self.mouth.tolerance,
                      "cues": [list(c) for c in self.mouth.cues] if self.mouth.cues else None,
                      "audio": str(self.mouth.audio) if self.mouth.audio is not None else None,
                      "audio_offset": self.mouth.audio_offset,
                      "audio_thresholds": self.mouth.audio_thresholds.to_json(),
                      "phase": self.mouth.phase, "line": self.mouth.line,
                      "language": self.mouth.language, "phones": self.mouth.phones,
                      # written when set: a plan's summary has the shake it made ("shake")
                      **({"shout_shake": self.mouth.shout_shake}
                         if self.mouth.shout_shake != MouthSettings.shout_shake else {})},
            "eyes": {"r_mid": self.eyes.r_mid, "tolerance": self.eyes.tolerance},
            "gaze": self.gaze.to_json(), "brows": self.brows.to_json(),
            "seed": self.seed, "smooth": self.smooth,
            **({"layers": [layer.to_json() for layer in self.layers]} if self.layers else {}),
            **({"background": [b.to_json() for b in self.backgrounds]}
               if self.backgrounds else {}),
        }


@dataclass(frozen=True)
class Shot:
    """A rig file, a motion file, a name for the frames, and the settings."""

    name: str
    rig_path: Path
    motion_path: Path
    settings: SakugaSettings
    path: Path | None = None


def _ratio(node: Node, key: str, default: float) -> float:
    return float(checks.RATIO.check_field(node, key, node.get(key, "number", default)))


def _strength(node: Node, key: str, default: float) -> float:
    rule = checks.TAME if key == "tame" else checks.TSUME
    return float(rule.check_field(node, key, node.get(key, "number", default)))


def _koma(node: Node, key: str, default: int) -> int:
    return int(checks.KOMA.check_field(node, key, node.get(key, "integer", default)))


def _spacing(node: Node, key: str, default: str) -> Spacing:
    return Spacing(one_of(node, key, [s.value for s in Spacing], default))


def _read_keys(node: Node) -> tuple[int, ...] | None:
    if not node.has("keys"):
        return None
    raw = node.get("keys", ("string", "array"))
    if isinstance(raw, str):
        if raw != "auto":
            raise Node(raw, node.file, node.child_path("keys")).error(
                f"is '{raw}', expected \"auto\" or a list of frame numbers", SettingsError)
        return None
    keys = []
    for kn in node.elements("keys"):
        keys.append(kn.expect("integer"))
    return tuple(keys)


def _audio_offset(mn: Node) -> int:
    return int(checks.AUDIO_OFFSET.check_field(mn, "audio_offset",
                                               mn.get("audio_offset", "integer", 1)))


def _audio_thresholds(mn: Node) -> AudioThresholds:
    tn = mn.node("audio_thresholds", "object", None)
    if tn is None:
        return AudioThresholds()
    d = AudioThresholds()
    values = {k: _ratio(tn, k, getattr(d, k)) for k in ("speech_on", "speech_off", "mid", "open")}
    gap = tn.get("gap", "integer", None, nullable=True)
    if gap is not None and gap < 0:
        raise Node(gap, tn.file, tn.child_path("gap")).error(
            "is negative; give the frames of silence joined into one speech range (>= 0), "
            "or null for none (the pause rule draws the pauses)", SettingsError)
    tn.finish()
    if values["speech_off"] > values["speech_on"]:
        raise tn.error(f"speech_off {values['speech_off']:g} is above speech_on "
                       f"{values['speech_on']:g}; the hysteresis needs speech_off <= speech_on",
                       SettingsError)
    if values["mid"] >= values["open"]:
        raise tn.error(f"mid {values['mid']:g} is not below open {values['open']:g}; give "
                       "mid < open", SettingsError)
    return AudioThresholds(gap=gap, **values)


def load_shot(path: str | Path) -> Shot:
    """Load a ``.shot.json`` file; rig and motion paths are relative to it."""
    path = Path(path)
    doc = Node(load_json(path), path)
    doc.expect("object")
    doc.header(SHOT_SCHEMA, SHOT_VERSION)
    name = doc.get("name", "string", path.name.split(".")[0])
    if doc.has("name") and (problem := name_problem(name)) is not None:
        raise Node(name, path, "name").error(f"'{name}' {problem}")
    rig_rel = doc.get("rig", "string")
    motion_rel = doc.get("motion", "string")
    settings = SakugaSettings()
    sn = doc.node("sakuga", "object", None)
    if sn is not None:
        settings = read_settings(sn)
    if doc.has("background"):
        settings = replace(settings, backgrounds=read_backgrounds(doc, path.parent / rig_rel))
    doc.finish()
    return Shot(name, path.parent / rig_rel, path.parent / motion_rel, settings, path)


def read_settings(sn: Node) -> SakugaSettings:
    """Read the ``sakuga`` object of a shot file."""
    timing = _read_timing(sn)
    layers = _read_layers(sn)
    mouth = MouthSettings()
    mn = sn.node("mouth", "object", None)
    if mn is not None:
        cues: tuple[tuple[int, int], ...] | None = None
        if mn.has("cues"):
            pairs: list[tuple[int, int]] = []
            for cn in mn.elements("cues"):
                pair = cn.expect("array")
                if len(pair) != 2:
                    raise cn.error("expected [first_frame, last_frame]", SettingsError)
                a, b = (Node(v, cn.file, f"{cn.path}[{i}]").expect("integer")
                        for i, v in enumerate(pair))
                if b < a:
                    raise cn.error(f"ends ({b}) before it starts ({a}); give [first, last]",
                                   SettingsError)
                pairs.append((a, b))
            cues = tuple(pairs)
        audio = mn.get("audio", "string", None, nullable=True)
        if audio is not None:
            if not audio.strip():
                raise Node(audio, mn.file, mn.child_path("audio")).error(
                    "is empty; give a WAV file's path, relative to the shot file", SettingsError)
            if cues is not None:
                raise mn.error("has both cues and audio; the speech comes from one of them: "
                               "remove one", SettingsError)
            audio = Path(mn.file).parent / audio
        offset = _audio_offset(mn)
        thresholds = _audio_thresholds(mn)
        phase = one_of(mn, "phase", list(checks.MOUTH_PHASES), "body")
        line = mn.get("line", "string", None, nullable=True)
        if line is not None and not line.strip():
            raise Node(line, mn.file, mn.child_path("line")).error(
                "is empty; give the words the mouth says (kana, kanji or English), or null",
                SettingsError)
        language = one_of(mn, "language", list(checks.MOUTH_LANGUAGES), "auto")
        phones = mn.get("phones", "boolean", False)
        if phones and audio is None:
            raise Node(phones, mn.file, mn.child_path("phones")).error(
                "is true but the mouth has no audio; the vowels are recognised in the "
                "dialogue: give mouth.audio (a WAV), or set phones to false", SettingsError)
        if phones and line is not None:
            raise mn.error("has both a line and phones; the vowels come from one of them: "
                           "remove one", SettingsError)
        shake = int(checks.SHOUT_SHAKE.check_field(
            mn, "shout_shake", mn.get("shout_shake", "integer", MouthSettings.shout_shake)))
        mouth = MouthSettings(_koma(mn, "koma", 3), _ratio(mn, "r_mid", 0.5),
                              _ratio(mn, "tolerance", 0.05), cues, audio, offset, thresholds,
                              phase, line, language, phones, shake)
        mn.finish()
    eyes = EyeSettings()
    en = sn.node("eyes", "object", None)
    if en is not None:
        eyes = EyeSettings(_ratio(en, "r_mid", 0.5), _ratio(en, "tolerance", 0.05))
        en.finish()
    gaze = _read_gaze(sn.node("gaze", "object", None))
    brows = _read_brows(sn.node("brows", "object", None))
    seed = sn.get("seed", "integer", 0)
    smooth = sn.get("smooth", "boolean", False)
    sn.finish()
    return SakugaSettings(**timing, mouth=mouth, eyes=eyes, gaze=gaze, brows=brows, seed=seed,
                          smooth=smooth, layers=layers)


def _quick(node: Node) -> int:
    return int(checks.QUICK.check_field(node, "quick", node.get("quick", "integer", 12)))


def _read_gaze(gn: Node | None) -> GazeSettings:
    """The ``gaze`` object of the sakuga settings."""
    if gn is None:
        return GazeSettings()
    d = GazeSettings()
    blink = float(checks.RATIO.check_field(gn, "blink", gn.get("blink", "number", d.blink)))
    turn = float(checks.TURN_DEG.check_field(gn, "turn", gn.get("turn", "number", d.turn)))
    head = d.head
    if gn.has("head"):
        head = tuple(hn.expect("string") for hn in gn.elements("head"))
    looks: list[tuple[str, tuple[tuple[int, float], ...]]] = []
    ln = gn.node("looks", "object", None)
    if ln is not None:
        for name in ln.expect("object"):
            poses: list[tuple[int, float]] = []
            last = -1
            for pn in ln.elements(name):
                pair = pn.expect("array")
                if len(pair) != 2:
                    raise pn.error("expected [frame, value]", SettingsError)
                frame = Node(pair[0], pn.file, f"{pn.path}[0]").expect("integer")
                value = Node(pair[1], pn.file, f"{pn.path}[1]").expect("number")
                if frame <= last:
                    raise pn.error(f"frame {frame} does not come after {last}; list the looks "
                                   "in frame order", SettingsError)
                last = frame
                poses.append((int(frame), float(value)))
            if not poses:
                raise Node(ln.value[name], ln.file, ln.child_path(name)).error(
                    "is empty; give [frame, value] poses", SettingsError)
            looks.append((name, tuple(poses)))
        ln.finish()
    gaze = GazeSettings(_quick(gn), gn.get("cushion", "boolean", d.cushion), blink, turn, head,
                        tuple(looks))
    gn.finish()
    return gaze


def _read_brows(bn: Node | None) -> BrowSettings:
    """The ``brows`` object of the sakuga settings."""
    if bn is None:
        return BrowSettings()
    d = BrowSettings()
    lead = int(checks.BROW_LEAD.check_field(bn, "lead", bn.get("lead", "integer", d.lead)))
    brows = BrowSettings(_quick(bn), bn.get("cushion", "boolean", d.cushion), lead)
    bn.finish()
    return brows


def _read_timing(node: Node, koma: int | None = None) -> dict[str, Any]:
    """The `SegmentTiming` fields of the ``sakuga`` object or a layer, by keyword.

    An absent field is the `SegmentTiming` default (``koma``: the one given, if any).
    """
    default = _DEFAULT_TIMING
    return {
        "keys": _read_keys(node),
        "keys_min_spacing": checks.KEYS_MIN_SPACING.check_field(
            node, "keys_min_spacing",
            node.get("keys_min_spacing", "integer", default.keys_min_spacing)),
        "koma": _koma(node, "koma", default.koma if koma is None else koma),
        "spacing": _spacing(node, "spacing", default.spacing.value),
        "tame": _strength(node, "tame", default.tame),
        "tsume": _strength(node, "tsume", default.tsume),
        "segments": _read_segments(node),
    }


def _read_segments(node: Node) -> tuple[tuple[int, tuple[tuple[str, Any], ...]], ...]:
    segments = []
    for seg in node.elements("segments", []):
        key = seg.get("key", "integer")
        fields: list[tuple[str, Any]] = []
        if seg.has("koma"):
            fields.append(("koma", _koma(seg, "koma", 3)))
        if seg.has("spacing"):
            fields.append(("spacing", _spacing(seg, "spacing", "even")))
        for f in ("tame", "tsume"):
            if seg.has(f):
                fields.append((f, _strength(seg, f, 2.0)))
        seg.finish()
        segments.append((key, tuple(fields)))
    return tuple(segments)


def _read_selector(cn: Node) -> Selector:
    """A layer's channel: a glob string, or one of ``{"bone"|"part"|"parameter"|"camera"|"glob": name}``."""
    if isinstance(cn.value, str):
        pattern = cn.value
        kind = "glob"
    else:
        cn.expect("object")
        kinds = [k for k in SELECTOR_KINDS if cn.has(k)]
        if len(kinds) != 1:
            raise cn.error(f"needs exactly one of {', '.join(SELECTOR_KINDS)} (found: "
                           f"{', '.join(kinds) or 'none'}), or a glob string like \"hair_*\"",
                           SettingsError)
        kind = kinds[0]
        pattern = cn.get(kind, "string")
        cn.finish()
    if not pattern.strip():
        raise cn.error("is empty; name a channel, or give a glob like \"hair_*\"", SettingsError)
    return Selector(kind, pattern, cn.path)


def _read_layers(sn: Node) -> tuple[LayerSettings, ...]:
    """The ``layers`` of the sakuga settings: each a name, channels and its own timing."""
    layers: list[LayerSettings] = []
    names: dict[str, str] = {}
    for ln in sn.elements("layers", []):
        name = ln.get("name", "string")
        checks.LAYER_NAME.check_field(ln, "name", name)
        if name in names:
            raise Node(name, ln.file, ln.child_path("name")).error(
                f"is '{name}' again (already {names[name]}); give each layer its own name",
                SettingsError)
        names[name] = ln.path
        selectors = tuple(_read_selector(cn) for cn in ln.elements("channels", []))
        if not selectors and name != CAMERA_LAYER:
            raise ln.error("has no channels; list the channels it times (a bone, part, "
                           "parameter, or a glob like \"hair_*\")", SettingsError)
        timing = _read_timing(ln, koma=1 if name == CAMERA_LAYER else None)
        layers.append(LayerSettings(name, selectors, ln.path, **timing))
        ln.finish()
    return tuple(layers)


def read_backgrounds(doc: Node, rig: Path | None = None) -> tuple[Background, ...]:
    """The shot's ``background``: one painting ``{image, x, y, parallax}`` or a list, back to front.

    ``image`` is relative to the shot file, and must stay inside the shot's
    project or its ``rig``'s (`sakuga_render.rig.project_folder`); ``x``, ``y``
    its top-left corner on the canvas (px); ``parallax`` how far it moves with
    the camera (default 1).
    """
    raw = doc.get("background", ("object", "array"))
    nodes = [doc.node("background", "object")] if isinstance(raw, dict) \
        else list(doc.elements("background"))
    out = []
    for bn in nodes:
        bn.expect("object")
        image = bn.get("image", "string")
        if not image.strip():
            raise Node(image, bn.file, bn.child_path("image")).error(
                "is empty; give the painting's PNG, relative to the shot file", SettingsError)
        parallax = float(checks.PARALLAX.check_field(bn, "parallax",
                                                     bn.get("parallax", "number", 1.0)))
        project = project_folder(Path(bn.file))
        projects = [project] + ([project_folder(rig)] if rig is not None else [])
        if not any(is_inside(Path(bn.file).parent / image, p) for p in projects):
            raise Node(image, bn.file, bn.child_path("image")).error(
                f"is '{image}', which leads outside the project {project}; copy the painting "
                "into it (a shot's paintings stay in its project or its rig's, as a rig's "
                "images do)",
                ImageError)
        if not (Path(bn.file).parent / image).is_file():
            raise Node(image, bn.file, bn.child_path("image")).error(
                f"is '{image}', which is not a file; give the painting's PNG, relative to the "
                "shot file", SettingsError)
        # decoded now, as a rig's images are: a painting that loads renders
        probe_image(Path(bn.file).parent / image, Node(image, bn.file, bn.child_path("image")))
        out.append(Background(Path(bn.file).parent / image, float(bn.get("x", "number", 0.0)),
                              float(bn.get("y", "number", 0.0)), parallax))
        bn.finish()
    return tuple(out)


def parse_keys_flag(text: str) -> tuple[int, ...] | None:
    """Parse ``--keys 0,10,25`` (or ``auto``)."""
    if text.strip() == "auto":
        return None
    keys = []
    for item in text.split(","):
        item = item.strip()
        try:
            value = float(item)
        except ValueError:
            raise SettingsError(f"--keys: '{item}' is not a frame number; give a comma-separated "
                                "list like 0,10,25 or 'auto'") from None
        if not math.isfinite(value) or not value.is_integer():
            raise SettingsError(f"--keys: {item} is not a whole frame number")
        keys.append(int(value))
    return tuple(keys)


def apply_overrides(settings: SakugaSettings, *, koma: int | None = None,
                    spacing: Spacing | None = None, tame: float | None = None,
                    tsume: float | None = None, keys: tuple[int, ...] | None | str = "unset",
                    seed: int | None = None, smooth: bool | None = None,
                    audio: str | Path | None = None,
                    audio_offset: int | None = None,
                    mouth_phase: str | None = None) -> SakugaSettings:
    """Return ``settings`` with CLI flags applied.

    ``--audio FILE`` drives the mouth from a dialogue WAV (and replaces the
    shot's cues); ``--audio-offset N`` sets the frames the mouth leads the sound by;
    ``--mouth-phase speech|body`` where the mouth's changes fall.

    ``--tame S`` alone means tame spacing of strength S everywhere, ``--tsume S``
    alone tsume, both together ``both``; ``--spacing`` names a spacing directly.
    A flag also removes the same field from every per-segment override.
    """
    changes: dict[str, Any] = {}
    cleared: set[str] = set()
    if koma is not None:
        changes["koma"] = checks.KOMA.check(koma, flag="--koma")
        cleared.add("koma")
    for flag, value in (("tame", tame), ("tsume", tsume)):
        if value is not None:
            rule = checks.TAME if flag == "tame" else checks.TSUME
            changes[flag] = float(rule.check(value, flag=f"--{flag}"))
            cleared.add(flag)
    if spacing is None and (tame is not None or tsume is not None):
        spacing = (Spacing.BOTH if tame is not None and tsume is not None
                   else Spacing.TAME if tame is not None else Spacing.TSUME)
    if spacing is not None:
        changes["spacing"] = spacing
        cleared.add("spacing")
    if keys != "unset":
        changes["keys"] = keys
    if seed is not None:
        changes["seed"] = seed
    if smooth:
        changes["smooth"] = True
    if audio is not None or audio_offset is not None:
        mouth = settings.mouth
        if audio is not None:
            if not str(audio).strip():
                raise SettingsError("--audio: empty path; give a WAV file")
            mouth = replace(mouth, audio=Path(audio), cues=None)
        if audio_offset is not None:
            checks.AUDIO_OFFSET.check(audio_offset, flag="--audio-offset")
            mouth = replace(mouth, audio_offset=audio_offset)
        changes["mouth"] = mouth
    if mouth_phase is not None:
        checks.MOUTH_PHASE.check(mouth_phase, flag="--mouth-phase")
        changes["mouth"] = replace(changes.get("mouth", settings.mouth), phase=mouth_phase)
    if cleared:
        changes["segments"] = tuple(
            (k, tuple((f, v) for f, v in fields if f not in cleared))
            for k, fields in settings.segments)
    return replace(settings, **changes)
