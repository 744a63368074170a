"""Reading Spine skeleton JSON (3.7, 3.8, 4.x): bones, slots, skins, region attachments, animations.

The reader follows Spine's JSON format (esotericsoftware.com/spine-json-format)
and its runtimes' behaviour; every problem is a one-line `SakugaError` naming
the file and the JSON path. What this importer cannot render (meshes,
clipping, constraints, deform and sequence timelines, two-colour tint) is
collected as `Issue` values naming each feature and where it is used: the
loader (`sakuga_render.io.spine.rig.load_spine`) decides which are errors.

Version differences handled here:

* skins: a list ``[{"name", "attachments"}]`` (3.8+) or a dict ``{name:
  {slot: {key: attachment}}}`` (3.7);
* a bone's inheritance: ``"inherit"`` (4.2) or ``"transform"`` (before);
* rotate keys: ``"angle"`` (3.x) or ``"value"`` (4.x); the 3.x runtimes turn
  the short way between keys (see `curves.unwrap_rotations`);
* curves: ``c1..c4`` (3.8), a normalised array (3.7), absolute control
  points per value (4.x);
* timelines: combined ``translate``/``scale``/``shear`` (all versions) and
  per-axis ``translatex``... (4.x); colour ``color``/``twoColor`` (3.x),
  ``rgba``/``rgb``/``alpha``/``rgba2``/``rgb2`` (4.x).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import DuplicateNameError, ReferenceError_, SakugaError, SchemaError, did_you_mean
from ...jsondoc import Node, load_json, one_of
from ...motion import Target
from .bones import INHERIT_MODES, BoneLocal
from .curves import (BEZIER, LINEAR_CURVE, STEPPED_CURVE, Curve, SpineChannel,
                     bezier_from_normalised, unwrap_rotations)

BLEND_MODES = ("normal", "additive", "multiply", "screen")
ATTACHMENT_TYPES = ("region", "mesh", "linkedmesh", "boundingbox", "path", "point", "clipping")
#: Attachments that draw nothing (their absence changes no pixel).
INVISIBLE_TYPES = ("boundingbox", "path", "point")
#: Target of the draw-order channel (its value indexes `AnimationData.draw_orders`).
DRAW_ORDER = Target("drawOrder", "drawOrder", "index")


@dataclass(frozen=True)
class Issue:
    """A feature the importer does not render: where it is, what it is, whether it shows."""

    where: str
    what: str
    visible: bool

    def text(self) -> str:
        return f"{self.where} {self.what}"


@dataclass(frozen=True)
class BoneData:
    """A bone's setup pose (``parent`` is an index into the bones, -1 for a root)."""

    name: str
    parent_index: int
    parent: str | None
    setup: BoneLocal
    skin_required: bool = False
    length: float = 0.0


@dataclass(frozen=True)
class SlotData:
    """A slot in setup draw order: its bone, colour (RGBA 0..1), attachment and blend mode."""

    name: str
    bone: int
    color: tuple[float, float, float, float]
    attachment: str | None
    blend: str


@dataclass(frozen=True)
class AttachmentData:
    """A skin's attachment for one slot (region fields; other types only name and kind)."""

    skin: str
    slot: int
    key: str
    kind: str
    name: str
    path: str
    where: str
    x: float = 0.0
    y: float = 0.0
    rotation: float = 0.0
    scale_x: float = 1.0
    scale_y: float = 1.0
    width: float | None = None
    height: float | None = None
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    sequence: bool = False


@dataclass(frozen=True)
class SkinData:
    name: str
    attachments: dict  # (slot index, key) -> AttachmentData
    bones: tuple[int, ...]
    where: str


@dataclass(frozen=True)
class SkeletonData:
    """A parsed skeleton: setup pose, skins, and its animations (parsed on demand)."""

    path: Path
    version: tuple[int, int]
    version_text: str
    bones: tuple[BoneData, ...]
    slots: tuple[SlotData, ...]
    skins: tuple[SkinData, ...]
    animation_names: tuple[str, ...]
    images: str | None
    bounds: tuple[float, float, float, float] | None  # x, y, width, height (y up)
    issues: tuple[Issue, ...]
    doc: Any = field(repr=False, compare=False, default=None)

    @property
    def is_4x(self) -> bool:
        return self.version[0] >= 4

    def bone_index(self, name: str) -> int:
        return next(i for i, b in enumerate(self.bones) if b.name == name)

    def slot_index(self, name: str) -> int:
        return next(i for i, s in enumerate(self.slots) if s.name == name)

    def skin(self, name: str) -> SkinData | None:
        return next((s for s in self.skins if s.name == name), None)


@dataclass(frozen=True)
class AnimationData:
    """One animation as scalar channels, with the lists its step channels index.

    ``attachment_names[slot]`` lists the names an attachment channel's value
    indexes (index 0 is "no attachment"); ``draw_orders[k]`` is the slot order
    of draw-order key ``k`` (``draw_orders[0]`` the setup order).
    """

    name: str
    duration: float  # seconds: the last key time of any timeline
    channels: tuple[SpineChannel, ...]
    attachment_names: dict  # slot index -> tuple[str | None, ...]
    draw_orders: tuple[tuple[int, ...], ...]
    issues: tuple[Issue, ...]


# -- small readers ---------------------------------------------------------------------------

_HEX = re.compile(r"^[0-9a-fA-F]{6}([0-9a-fA-F]{2})?$")


def parse_color(text: Any, where: str, file: Path) -> tuple[float, float, float, float]:
    """``RRGGBBAA`` (or ``RRGGBB``, alpha 1) -> floats 0..1 as Spine reads them."""
    if not isinstance(text, str) or not _HEX.match(text):
        raise SchemaError(f"{where} is {text!r}, expected a colour 'RRGGBBAA' (hex)", file=file)
    vals = [int(text[i:i + 2], 16) / 255.0 for i in range(0, len(text), 2)]
    if len(vals) == 3:
        vals.append(1.0)
    return tuple(vals)  # type: ignore[return-value]


def _number(n: Node, key: str, default: float) -> float:
    return float(n.get(key, "number", default))


def _version(doc: Node, file: Path) -> tuple[tuple[int, int], str]:
    sk = doc.node("skeleton", "object") if doc.has("skeleton") else None
    text = sk.get("spine", "string", "") if sk is not None else ""
    m = re.match(r"^\s*(\d+)\.(\d+)", text)
    if m:
        version = (int(m.group(1)), int(m.group(2)))
    else:  # no editor version: tell the formats apart by what they contain
        raw = doc.value
        if isinstance(raw.get("skins"), dict):
            version = (3, 7)
        elif any(isinstance(b, dict) and "inherit" in b for b in raw.get("bones", []) or []):
            version = (4, 2)
        elif '"angle"' in _json_text(raw.get("animations")) or '"c2"' in _json_text(
                raw.get("animations")):
            version = (3, 8)
        else:
            version = (4, 1)
        text = ""
    if version < (3, 7) or version[0] >= 5:
        raise SchemaError(f"skeleton.spine '{text}': Spine {version[0]}.{version[1]} files are "
                          "not supported (3.7, 3.8 and 4.x are); export the skeleton again from "
                          "Spine 3.8 or 4.x", file=file)
    return version, text


def _json_text(value: Any) -> str:
    import json
    return json.dumps(value) if value is not None else ""


def _unique_names(nodes: list[Node], what: str, file: Path) -> dict[str, Node]:
    seen: dict[str, Node] = {}
    for n in nodes:
        name = n.get("name", "string")
        if name in seen:
            raise DuplicateNameError(f"{n.path}.name '{name}' is already the name of "
                                     f"{seen[name].path}; give every {what} its own name",
                                     file=file)
        seen[name] = n
    return seen


# -- the skeleton ---------------------------------------------------------------------------

#: The top-level fields of a Spine skeleton JSON (3.7 to 4.2).
SPINE_TOP_LEVEL = ("skeleton", "bones", "slots", "ik", "transform", "path", "physics", "skins",
                   "events", "animations")


def _check_is_spine(doc: Node, path: Path) -> None:
    """Refuse a JSON file that is not a Spine skeleton (e.g. a sakuga_render ``rig.json``)."""
    schema = doc.value.get("schema")
    if isinstance(schema, str) and schema.startswith("sakuga_render."):
        kind = schema.split(".", 1)[1]
        raise SchemaError(f"is a sakuga_render {kind} file (schema '{schema}'), not a Spine "
                          "skeleton; render it with `sakuga-render render`", file=path)
    if not doc.has("bones"):
        raise SchemaError("has no 'bones': this is not a Spine skeleton JSON file (export it from "
                          "Spine with Export > JSON)", file=path)
    other = [k for k in doc.value if k not in SPINE_TOP_LEVEL]
    if other:
        raise SchemaError(f"has the top-level field '{other[0]}', which a Spine skeleton does not "
                          "have: this is not a Spine skeleton JSON file (export it from Spine "
                          "with Export > JSON)", file=path)

def read_skeleton(path: str | Path) -> SkeletonData:
    """Parse a Spine skeleton JSON file (animations are parsed by `read_animation`)."""
    path = Path(path)
    doc = Node(load_json(path), path)
    doc.expect("object")
    _check_is_spine(doc, path)
    version, version_text = _version(doc, path)
    issues: list[Issue] = []

    images = None
    bounds = None
    if doc.has("skeleton"):
        sk = doc.node("skeleton", "object")
        images = sk.get("images", "string", None, nullable=True)
        if all(sk.has(k) for k in ("width", "height")):
            bounds = (_number(sk, "x", 0.0), _number(sk, "y", 0.0), _number(sk, "width", 0.0),
                      _number(sk, "height", 0.0))

    # bones: parents must come first, as the runtimes require
    bone_nodes = list(doc.elements("bones"))
    if not bone_nodes:
        raise SchemaError("bones is empty; a skeleton needs at least a root bone", file=path)
    by_name = _unique_names(bone_nodes, "bone", path)
    index = {name: i for i, name in enumerate(by_name)}
    bones: list[BoneData] = []
    inherit_key = "inherit" if version >= (4, 2) else "transform"
    for i, (name, n) in enumerate(by_name.items()):
        parent = n.get("parent", "string", None, nullable=True)
        pidx = -1
        if parent is not None:
            if parent not in index:
                raise ReferenceError_(f"{n.path}.parent '{parent}' is not a bone (bones: "
                                      f"{', '.join(by_name)}){did_you_mean(parent, by_name)}",
                                      file=path)
            pidx = index[parent]
            if pidx >= i:
                raise SchemaError(f"{n.path}.parent '{parent}' comes after the bone '{name}'; "
                                  "Spine lists parents before their children (export the "
                                  "skeleton again from Spine)", file=path)
        key = inherit_key if n.has(inherit_key) else ("transform" if n.has("transform")
                                                      else "inherit")
        inherit = one_of(n, key, list(INHERIT_MODES), "normal")
        setup = BoneLocal(_number(n, "x", 0.0), _number(n, "y", 0.0), _number(n, "rotation", 0.0),
                          _number(n, "scaleX", 1.0), _number(n, "scaleY", 1.0),
                          _number(n, "shearX", 0.0), _number(n, "shearY", 0.0), inherit)
        bones.append(BoneData(name, pidx, parent, setup, bool(n.get("skin", "boolean", False)),
                              _number(n, "length", 0.0)))

    # slots, in setup draw order
    slots: list[SlotData] = []
    slot_nodes = list(doc.elements("slots", []))
    slot_index: dict[str, int] = {}
    for i, (name, n) in enumerate(_unique_names(slot_nodes, "slot", path).items()):
        bone = n.get("bone", "string")
        if bone not in index:
            raise ReferenceError_(f"{n.path}.bone '{bone}' is not a bone (bones: "
                                  f"{', '.join(by_name)}){did_you_mean(bone, by_name)}", file=path)
        color = parse_color(n.get("color", "string", "FFFFFFFF"), f"{n.path}.color", path)
        if n.has("dark"):
            issues.append(Issue(f"{n.path}.dark", f"is the dark colour of slot '{name}' (two-colour "
                                "tint is not supported: the slot renders with its light colour "
                                "only)", True))
        attachment = n.get("attachment", "string", None, nullable=True)
        blend = one_of(n, "blend", list(BLEND_MODES), "normal")
        slots.append(SlotData(name, index[bone], color, attachment, blend))
        slot_index[name] = i

    skins = _read_skins(doc, path, slot_index, index, issues)

    for key, label in (("ik", "an IK constraint"), ("transform", "a transform constraint"),
                       ("path", "a path constraint"), ("physics", "a physics constraint")):
        for n in doc.elements(key, []):
            cname = n.get("name", "string", "?")
            issues.append(Issue(f"{n.path} '{cname}'",
                                f"is {label} (not supported: bake it into the animation's bone "
                                "keys in Spine, or remove it)", True))

    anims = doc.node("animations", "object", {}) if doc.has("animations") else None
    names = tuple(anims.value) if anims is not None else ()
    return SkeletonData(path, version, version_text, tuple(bones), tuple(slots), tuple(skins),
                        names, images, bounds, tuple(issues), doc.value)


def _read_attachment(n: Node, skin: str, slot: int, key: str, file: Path) -> AttachmentData:
    n.expect("object")
    kind = n.get("type", "string", "region")
    if kind == "skinnedmesh" or kind == "weightedmesh":
        kind = "mesh"
    name = n.get("name", "string", key)
    path = n.get("path", "string", name)
    if kind != "region":
        return AttachmentData(skin, slot, key, kind, name, path, n.path,
                              sequence=n.has("sequence"))
    width = n.get("width", "number", None)
    height = n.get("height", "number", None)
    color = parse_color(n.get("color", "string", "FFFFFFFF"), f"{n.path}.color", file)
    return AttachmentData(skin, slot, key, kind, name, path, n.path, _number(n, "x", 0.0),
                          _number(n, "y", 0.0), _number(n, "rotation", 0.0),
                          _number(n, "scaleX", 1.0), _number(n, "scaleY", 1.0),
                          None if width is None else float(width),
                          None if height is None else float(height), color, n.has("sequence"))


def _read_skins(doc: Node, file: Path, slot_index: dict[str, int], bone_index: dict[str, int],
                issues: list[Issue]) -> list[SkinData]:
    if not doc.has("skins"):
        return []
    raw = doc.get("skins", ("array", "object"))
    entries: list[tuple[str, Node, str, list[str]]] = []  # name, slot map, where prefix, bones
    if isinstance(raw, list):
        for sn in doc.elements("skins"):
            name = sn.get("name", "string")
            att = sn.node("attachments", "object", {}) if sn.has("attachments") else Node(
                {}, file, f"{sn.path}.attachments")
            bones = [bn.expect("string") for bn in sn.elements("bones", [])]
            for b, bn in zip(bones, sn.elements("bones", [])):
                if b not in bone_index:
                    raise ReferenceError_(f"{bn.path} '{b}' is not a bone{did_you_mean(b, bone_index)}",
                                          file=file)
            entries.append((name, att, att.path, bones))
    else:
        sk = doc.node("skins", "object")
        for name in raw:
            entries.append((name, sk.node(name, "object"), f"skins.{name}", []))
    skins = []
    seen: set[str] = set()
    for name, att, prefix, bones in entries:
        if name in seen:
            raise DuplicateNameError(f"{prefix}: a second skin is named '{name}'; give every skin "
                                     "its own name", file=file)
        seen.add(name)
        attachments = {}
        for slot_name, slot_map in att.value.items():
            if slot_name not in slot_index:
                raise ReferenceError_(f"{prefix}.{slot_name} is not a slot (slots: "
                                      f"{', '.join(slot_index)}){did_you_mean(slot_name, slot_index)}",
                                      file=file)
            sn = Node(slot_map, file, f"{prefix}.{slot_name}")
            sn.expect("object")
            for key, value in slot_map.items():
                a = _read_attachment(Node(value, file, f"{sn.path}.{key}"), name,
                                     slot_index[slot_name], key, file)
                if a.kind not in ATTACHMENT_TYPES:
                    raise SchemaError(f"{a.where}.type is '{a.kind}', expected one of "
                                      f"{', '.join(ATTACHMENT_TYPES)}{did_you_mean(a.kind, ATTACHMENT_TYPES)}",
                                      file=file)
                attachments[(slot_index[slot_name], key)] = a
        skins.append(SkinData(name, attachments, tuple(bone_index[b] for b in bones), prefix))
    return skins


def attachment_issue(a: AttachmentData) -> Issue | None:
    """Why an attachment cannot be rendered (None: it is a plain region)."""
    if a.kind == "region":
        if a.sequence:
            return Issue(a.where, "is a region attachment with an image sequence (not supported: "
                         "use one image, or switch attachments with an attachment timeline)", True)
        return None
    article = "an" if a.kind[0] in "aeiou" else "a"
    if a.kind in INVISIBLE_TYPES:
        return Issue(a.where, f"is {article} {a.kind} attachment (draws nothing; ignored)", False)
    fix = ("remove it (clipping is not supported)" if a.kind == "clipping"
           else "render it as a region or remove it")
    return Issue(a.where, f"is {article} {a.kind} attachment (not supported: {fix})", True)


# -- animations -----------------------------------------------------------------------------

_BONE_TIMELINES_3 = {"rotate": ("rotation",), "translate": ("x", "y"), "scale": ("scaleX", "scaleY"),
                     "shear": ("shearX", "shearY")}
_BONE_TIMELINES_4 = {**_BONE_TIMELINES_3, "translatex": ("x",), "translatey": ("y",),
                     "scalex": ("scaleX",), "scaley": ("scaleY",), "shearx": ("shearX",),
                     "sheary": ("shearY",)}
_PROPERTY_DEFAULTS = {"rotation": 0.0, "x": 0.0, "y": 0.0, "scaleX": 1.0, "scaleY": 1.0,
                      "shearX": 0.0, "shearY": 0.0}


def _max_time(value: Any) -> float:
    """The largest ``time`` of any key anywhere in an animation (its duration)."""
    best = 0.0
    if isinstance(value, list):
        for v in value:
            if isinstance(v, dict) and isinstance(v.get("time"), (int, float)) and not isinstance(
                    v.get("time"), bool) and math.isfinite(v["time"]):
                best = max(best, float(v["time"]))
            best = max(best, _max_time(v))
    elif isinstance(value, dict):
        for v in value.values():
            best = max(best, _max_time(v))
    return best


class _Timeline:
    """Reads the keys of one timeline: times, per-value raw numbers and curves."""

    def __init__(self, skel: SkeletonData, node: Node, value_keys: tuple[str, ...],
                 defaults: tuple[float, ...]):
        self.skel, self.node = skel, node
        self.keys = list(node.items())
        if not self.keys:
            raise node.error("is empty; a timeline needs at least one key")
        self.times: list[float] = []
        last = None
        for kn in self.keys:
            kn.expect("object")
            t = float(kn.get("time", "number", 0.0))
            if last is not None and t < last:
                raise kn.error(f"time {t:g} comes before the previous key's ({last:g}); keys "
                               "need non-decreasing times")
            last = t
            self.times.append(t)
        self.value_keys, self.defaults = value_keys, defaults

    def values(self, j: int) -> list[float]:
        key, default = self.value_keys[j], self.defaults[j]
        return [float(kn.get(key, "number", default)) for kn in self.keys]

    def curves(self, j: int, count: int, values: list[float]) -> tuple[Curve, ...]:
        """The curve of value ``j`` (of ``count``) leaving each key."""
        out = []
        for i, kn in enumerate(self.keys):
            if i == len(self.keys) - 1 or not kn.has("curve"):
                out.append(LINEAR_CURVE)
                continue
            c = kn.value["curve"]
            where = kn.child_path("curve")
            if c == "stepped":
                out.append(STEPPED_CURVE)
            elif c == "linear":
                out.append(LINEAR_CURVE)
            elif self.skel.is_4x:
                if not (isinstance(c, list) and len(c) >= 4 * count):
                    raise Node(c, kn.file, where).error(
                        f"expected \"stepped\" or {4 * count} numbers (cx1, cy1, cx2, cy2 for "
                        f"each of the key's {count} value{'s' if count > 1 else ''})")
                pts = [Node(v, kn.file, f"{where}[{k}]").expect("number") for k, v in enumerate(c)]
                out.append(Curve(BEZIER, tuple(float(p) for p in pts[4 * j:4 * j + 4])))
            else:
                if isinstance(c, list):  # 3.7: [c1, c2, c3, c4]
                    if len(c) != 4:
                        raise Node(c, kn.file, where).error(
                            "expected \"stepped\" or 4 numbers (c1, c2, c3, c4)")
                    c1, c2, c3, c4 = (Node(v, kn.file, f"{where}[{k}]").expect("number")
                                      for k, v in enumerate(c))
                else:
                    c1 = Node(c, kn.file, where).expect("number")
                    c2, c3, c4 = (kn.get(k, "number", d) for k, d in (("c2", 0), ("c3", 1),
                                                                       ("c4", 1)))
                out.append(bezier_from_normalised(c1, c2, c3, c4, self.times[i], values[i],
                                                  self.times[i + 1], values[i + 1]))
        return tuple(out)


def read_animation(skel: SkeletonData, name: str) -> AnimationData:
    """Parse animation ``name`` of ``skel`` into scalar channels (see `AnimationData`)."""
    file = skel.path
    anims = Node(skel.doc, file).node("animations", "object")
    an = anims.node(name, "object")
    issues: list[Issue] = []
    channels: dict[Target, SpineChannel] = {}
    bones = {b.name: (i, b) for i, b in enumerate(skel.bones)}
    slots = {s.name: (i, s) for i, s in enumerate(skel.slots)}
    four = skel.is_4x

    def put(ch: SpineChannel) -> None:
        channels.pop(ch.target, None)  # a later timeline of the same value wins, as when applied
        channels[ch.target] = ch

    if an.has("bones"):
        bn_all = an.node("bones", "object")
        table = _BONE_TIMELINES_4 if four else _BONE_TIMELINES_3
        for bone_name in bn_all.value:
            bnode = bn_all.node(bone_name, "object")
            if bone_name not in bones:
                raise ReferenceError_(f"{bnode.path} is not a bone of the skeleton"
                                      f"{did_you_mean(bone_name, bones)}", file=file)
            _, bone = bones[bone_name]
            for tl_name in bnode.value:
                tnode = bnode.node(tl_name, "array")
                if tl_name == "inherit" and four:
                    tl = _Timeline(skel, tnode, ("inherit",), (0.0,))
                    modes = [one_of(kn, "inherit", list(INHERIT_MODES), "normal") for kn in tl.keys]
                    put(SpineChannel(Target("bone", bone_name, "inherit"), tuple(tl.times),
                                     tuple(float(INHERIT_MODES.index(m)) for m in modes),
                                     tuple(STEPPED_CURVE for _ in modes),
                                     float(INHERIT_MODES.index(bone.setup.inherit)), step=True,
                                     where=tnode.path))
                    continue
                if tl_name not in table:
                    issues.append(Issue(tnode.path, f"is an unknown bone timeline '{tl_name}' "
                                        "(ignored)", True))
                    continue
                props = table[tl_name]
                if tl_name == "rotate":
                    vkeys = ("value",) if four else ("angle",)
                elif len(props) == 2:
                    vkeys = ("x", "y")
                else:
                    vkeys = ("value",)
                default = 1.0 if tl_name.startswith("scale") else 0.0
                tl = _Timeline(skel, tnode, vkeys, (default,) * len(vkeys))
                for j, prop in enumerate(props):
                    raw = tl.values(j)
                    if prop == "rotation" and not four:
                        raw = unwrap_rotations(raw)
                    setup = getattr(bone.setup, prop)
                    if prop.startswith("scale"):
                        offset, factor = 0.0, setup
                    else:
                        offset, factor = setup, 1.0
                    put(SpineChannel(Target("bone", bone_name, prop), tuple(tl.times), tuple(raw),
                                     tl.curves(j, len(props), raw), setup, offset, factor,
                                     where=tnode.path))

    attachment_names: dict[int, tuple[str | None, ...]] = {}
    if an.has("slots"):
        sn_all = an.node("slots", "object")
        for slot_name in sn_all.value:
            snode = sn_all.node(slot_name, "object")
            if slot_name not in slots:
                raise ReferenceError_(f"{snode.path} is not a slot of the skeleton"
                                      f"{did_you_mean(slot_name, slots)}", file=file)
            si, slot = slots[slot_name]
            for tl_name in snode.value:
                tnode = snode.node(tl_name, "array")
                if tl_name == "attachment":
                    keys = list(tnode.items())
                    if not keys:
                        raise tnode.error("is empty; a timeline needs at least one key")
                    names = [kn.get("name", "string", None, nullable=True) for kn in keys]
                    table_names = [None]
                    for nm in [slot.attachment, *names]:
                        if nm not in table_names:
                            table_names.append(nm)
                    attachment_names[si] = tuple(table_names)
                    tl = _Timeline(skel, tnode, (), ())
                    put(SpineChannel(Target("part", slot_name, "attachment"), tuple(tl.times),
                                     tuple(float(table_names.index(nm)) for nm in names),
                                     tuple(STEPPED_CURVE for _ in names),
                                     float(table_names.index(slot.attachment)), step=True,
                                     where=tnode.path))
                    continue
                colour_layout = _colour_timeline(tl_name, four)
                if colour_layout is None:
                    what = ("is a sequence timeline (not supported: use an attachment timeline)"
                            if tl_name == "sequence" else
                            f"is an unknown slot timeline '{tl_name}' (ignored)")
                    issues.append(Issue(tnode.path, what, True))
                    continue
                colour_key, comps, dark, count = colour_layout
                if dark:
                    issues.append(Issue(tnode.path, "animates a dark colour (two-colour tint is "
                                        "not supported: only the light colour is rendered)", True))
                tl = _Timeline(skel, tnode, (), ())
                columns: list[list[float]] = [[] for _ in comps]
                for kn in tl.keys:
                    if colour_key == "value":
                        vals: tuple[float, ...] = (float(kn.get("value", "number", 0.0)),)
                    else:
                        text = kn.get(colour_key, "string")
                        rgba = parse_color(text, kn.child_path(colour_key), file)
                        if len(text) == 6 and "a" in comps:
                            raise kn.error(f"{colour_key} '{text}' has no alpha; expected "
                                           "'RRGGBBAA'")
                        vals = tuple(rgba["rgba".index(c)] for c in comps)
                    for j, v in enumerate(vals):
                        columns[j].append(v)
                for j, comp in enumerate(comps):
                    put(SpineChannel(Target("part", slot_name, comp), tuple(tl.times),
                                     tuple(columns[j]), tl.curves(j, count, columns[j]),
                                     slot.color["rgba".index(comp)], clamp=(0.0, 1.0),
                                     where=tnode.path))

    draw_orders: list[tuple[int, ...]] = [tuple(range(len(skel.slots)))]
    dkey = "drawOrder" if an.has("drawOrder") else ("draworder" if an.has("draworder") else None)
    if dkey is not None:
        dnode = an.node(dkey, "array")
        keys = list(dnode.items())
        times, raw = [], []
        for kn in keys:
            kn.expect("object")
            times.append(float(kn.get("time", "number", 0.0)))
            order = _draw_order(kn, skel, slots)
            if order in draw_orders:
                raw.append(float(draw_orders.index(order)))
            else:
                draw_orders.append(order)
                raw.append(float(len(draw_orders) - 1))
        if keys:
            if any(b < a for a, b in zip(times, times[1:])):
                raise dnode.error("keys need non-decreasing times")
            put(SpineChannel(DRAW_ORDER, tuple(times), tuple(raw),
                             tuple(STEPPED_CURVE for _ in raw), 0.0, step=True, where=dnode.path))

    for key, what in (("deform", "a deform timeline (mesh vertices; not supported)"),
                      ("attachments", "a deform or sequence timeline (not supported)"),
                      ("ik", "an IK constraint timeline (not supported)"),
                      ("transform", "a transform constraint timeline (not supported)"),
                      ("path", "a path constraint timeline (not supported)"),
                      ("physics", "a physics timeline (not supported)")):
        if an.has(key):
            issues.append(Issue(an.child_path(key), f"is {what}", True))
    return AnimationData(name, _max_time(an.value), tuple(channels.values()), attachment_names,
                         tuple(draw_orders), tuple(issues))


def _colour_timeline(name: str, four: bool) -> tuple[str, str, bool, int] | None:
    """``(key field, components, has a dark colour, values per key)`` of a colour timeline."""
    if four:
        return {"rgba": ("color", "rgba", False, 4), "rgb": ("color", "rgb", False, 3),
                "alpha": ("value", "a", False, 1), "rgba2": ("light", "rgba", True, 7),
                "rgb2": ("light", "rgb", True, 6)}.get(name)
    return {"color": ("color", "rgba", False, 4), "twoColor": ("light", "rgba", True, 7)}.get(name)


def _draw_order(kn: Node, skel: SkeletonData, slots: dict) -> tuple[int, ...]:
    """The slot order of one draw-order key: listed slots move by ``offset``, the rest
    keep their setup order in the places left free."""
    n = len(skel.slots)
    if not kn.has("offsets"):
        return tuple(range(n))
    order: list[int | None] = [None] * n
    moved: set[int] = set()
    for on in kn.elements("offsets"):
        sname = on.get("slot", "string")
        if sname not in slots:
            raise ReferenceError_(f"{on.path}.slot '{sname}' is not a slot"
                                  f"{did_you_mean(sname, slots)}", file=kn.file)
        si = slots[sname][0]
        pos = si + on.get("offset", "integer")
        if not 0 <= pos < n or order[pos] is not None or si in moved:
            raise on.error(f"moves slot '{sname}' to position {pos}, which is outside the "
                           f"{n} slots or taken; fix the draw order key")
        order[pos] = si
        moved.add(si)
    rest = iter(i for i in range(n) if i not in moved)
    return tuple(o if o is not None else next(rest) for o in order)


def check_animation_name(skel: SkeletonData, name: str | None) -> str | None:
    """The animation to use: ``name`` (checked), else the first one (None: no animations)."""
    if name is None:
        return skel.animation_names[0] if skel.animation_names else None
    if name not in skel.animation_names:
        raise SakugaError(f"--animation '{name}' is not an animation of the skeleton "
                          f"(animations: {', '.join(skel.animation_names) or 'none'})"
                          f"{did_you_mean(name, skel.animation_names)}", file=skel.path)
    return name
