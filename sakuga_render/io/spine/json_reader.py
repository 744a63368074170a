"""Reading Spine skeleton JSON (3.7, 3.8, 4.x) into the data model (`sakuga_render.spine.model`).

The reader follows Spine's JSON format (esotericsoftware.com/spine-json-format)
and its runtimes' behaviour; every problem is a one-line `SakugaError` naming
the file and the JSON path. What this importer cannot render (unknown
timelines) is collected as `Issue` values naming
each feature and where it is used: the loader
(`sakuga_render.io.spine.rig.load_spine`) decides which are errors.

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
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ...errors import DuplicateNameError, ReferenceError_, SchemaError, did_you_mean
from ...jsondoc import Node, load_json, one_of
from ...limits import MAX_SEQUENCE_IMAGES
from ...motion import Target
from .binary import is_skel, read_skel
from ...spine.bones import INHERIT_MODES, BoneLocal
from ...spine.curves import (BEZIER, LINEAR_CURVE, STEPPED_CURVE, Curve, SpineChannel,
                             bezier_from_normalised, unwrap_rotations)
from .versions import (CONSTRAINT_FIELDS, CONSTRAINT_FIELDS_43, DIALECTS, Dialect,
                       dialect_of)
from ...spine.model import (ATTACHMENT_TYPES, BLEND_MODES, DARK, DRAW_ORDER, IK_VALUES, MIX_FIELDS,
                            PATH_VALUES, PHYSICS_VALUES, SEQUENCE_MODES, TRANSFORM_PROPERTIES,
                            TRANSFORM_VALUES,
                            AnimationData, AttachmentData, BoneData, ConstraintData, DeformData,
                            IkData, Issue, PathData, PhysicsData, SequenceData, SkeletonData,
                            SkinData, SlotData, TransformData, ik_setup, path_setup,
                            physics_setup, transform_setup)

_T = TypeVar("_T")
_C = TypeVar("_C", bound=ConstraintData)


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
    dialect_of(version, text, file)  # refuses a version without a dialect, naming it
    return version, text


def _dialect(skel: SkeletonData) -> Dialect:
    return DIALECTS[skel.version]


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

#: The top-level fields of a Spine skeleton JSON (3.7 to 4.3).
SPINE_TOP_LEVEL = ("skeleton", "bones", "slots", "ik", "transform", "path", "physics", "skins",
                   "events", "animations", "constraints")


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
    """Parse a Spine skeleton: a JSON file, or a binary ``.skel`` read as the JSON document of
    its version (`binary.read_skel`); its animations are parsed on demand by
    `read_json_animation`, through `sakuga_render.spine.model.read_animation`."""
    path = Path(path)
    doc = Node(read_skel(path) if is_skel(path) else load_json(path), path)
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
    dialect = DIALECTS[version]
    if doc.has("constraints") and not dialect.constraints_list:
        raise doc.node("constraints", "array").error(
            f"is Spine 4.3's list of constraints, but skeleton.spine says {version_text or '?'}; "
            "export the skeleton again")
    if dialect.constraints_list:
        _check_constraints_list(doc, path)
    inherit_key = dialect.inherit_key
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
        dark = None
        if n.has("dark"):
            dark = parse_color(n.get("dark", "string"), f"{n.path}.dark", path)[:3]
        attachment = n.get("attachment", "string", None, nullable=True)
        blend = one_of(n, "blend", list(BLEND_MODES), "normal")
        slots.append(SlotData(name, index[bone], color, attachment, blend, dark))
        slot_index[name] = i

    skins = _read_skins(doc, path, slot_index, index, issues, dialect)
    _report_unknown_fields(doc, dialect, issues)

    iks = _read_iks(doc, path, index, dialect)
    transforms = _read_transforms(doc, path, index, dialect)
    paths = _read_paths(doc, path, index, slot_index, dialect)
    physics = _read_physics(doc, path, index, dialect)
    reference_scale = 100.0
    if doc.has("skeleton"):
        reference_scale = _number(doc.node("skeleton", "object"), "referenceScale", 100.0)

    anims = doc.node("animations", "object", {}) if doc.has("animations") else None
    names = tuple(anims.value) if anims is not None else ()
    return SkeletonData(path, version, version_text, tuple(bones), tuple(slots), tuple(skins),
                        names, images, bounds, tuple(issues), doc.value, iks, transforms, paths,
                        physics, reference_scale, animation_reader=read_json_animation)


def _unknown(n: Node, known: tuple[str, ...], dialect: Dialect, issues: list[Issue]) -> None:
    if not isinstance(n.value, dict):
        return
    for key in n.value:
        if key not in known:
            issues.append(Issue(n.child_path(key), "is a field Spine "
                                f"{dialect.version[0]}.{dialect.version[1]} JSON does not have "
                                "(ignored)", False, "unknown field"))


def _report_unknown_fields(doc: Node, dialect: Dialect, issues: list[Issue]) -> None:
    """An `Issue` (a warning) for every field of the skeleton, its bones, slots, constraints,
    skins and attachments that is not in `versions.FIELDS` (what the runtimes and the editor
    write)."""
    fields = dialect.fields
    if doc.has("skeleton"):
        _unknown(doc.node("skeleton", "object"), fields["skeleton"], dialect, issues)
    for section, kind in (("bones", "bone"), ("slots", "slot")):
        for n in doc.elements(section, []):
            _unknown(n, fields[kind], dialect, issues)
    if dialect.constraints_list:
        for n in doc.elements("constraints", []):
            _unknown(n, CONSTRAINT_FIELDS_43[n.value["type"]], dialect, issues)
    for kind, known in CONSTRAINT_FIELDS.items():
        for n in doc.elements(kind, []):
            _unknown(n, known, dialect, issues)
    if not doc.has("skins"):
        return
    raw = doc.value["skins"]
    skins = ([(n, n.node("attachments", "object") if n.has("attachments") else None)
              for n in doc.elements("skins")] if isinstance(raw, list) else
             [(None, doc.node("skins", "object").node(name, "object")) for name in raw])
    for skin, atts in skins:
        if skin is not None:
            _unknown(skin, fields["skin"], dialect, issues)
        for slot in (atts.value if atts is not None else {}):
            sn = atts.node(slot, "object")  # type: ignore[union-attr]
            for key in sn.value:
                an = sn.node(key, "object")
                att_fields = dialect.attachment_fields.get(an.value.get("type", "region"))
                if att_fields is not None:  # an unknown type is an error of its own
                    _unknown(an, att_fields, dialect, issues)


def _index_of(n: Node, key: str, name: str, index: Mapping[str, _T], what: str,
              file: Path | str) -> _T:
    """``index[name]``: the bone (slot) that field ``key`` of ``n`` names (checked)."""
    if name not in index:
        raise ReferenceError_(f"{n.path}.{key} '{name}' is not a {what}"
                              f"{did_you_mean(name, index)}", file=file)
    return index[name]


def _constraint_nodes(doc: Node, kind: str, dialect: Dialect) -> Iterator[Node]:
    """The constraints of ``kind`` (``ik``, ``transform``, ``path``, ``physics``) in ``doc``;
    in 4.3's one ``constraints`` list, those of that ``type``, each with its place in the list
    as its ``order``."""
    if dialect.constraints_list:
        for i, n in enumerate(doc.elements("constraints", [])):
            if n.value["type"] == kind:
                yield Node({**n.value, "order": i}, n.file, n.path)
        return
    for n in doc.elements(kind, []):
        n.expect("object")
        yield n


#: 4.3 constraint kinds this reader does not pose, and why (named when a skeleton has one)
_NOT_POSED_43 = {
    "slider": "a slider plays an animation by a bone's value, which sakuga-render does not "
              "pose yet",
}


def _check_constraints_list(doc: Node, file: Path) -> None:
    """Refuse what a 4.3 ``constraints`` list holds that this reader cannot pose the way
    spine-core 4.3 poses it: one line naming the constraint and its kind; and the per-kind
    lists of 4.2 beside it."""
    for kind in ("ik", "transform", "path", "physics"):
        if doc.has(kind):
            raise doc.node(kind, "array").error(
                "is a list of the constraints of Spine 4.2 and before, but Spine 4.3 lists "
                "every constraint in 'constraints'; export the skeleton again")
    for n in doc.elements("constraints", []):
        n.expect("object")
        kind = one_of(n, "type", list(CONSTRAINT_FIELDS_43), None)
        name = n.get("name", "string")
        if kind in _NOT_POSED_43:
            raise n.error(f"is the {kind} constraint '{name}': {_NOT_POSED_43[kind]}; remove it "
                          "in Spine or export the skeleton from Spine 4.2")
        if kind == "ik" and one_of(n, "scaleY", ["none", "uniform", "volume"], "none") == \
                "volume":
            raise Node("volume", n.file, n.child_path("scaleY")).error(
                f"is 'volume': the IK constraint '{name}' keeps the bone's volume as it "
                "stretches (Spine 4.3), which sakuga-render does not pose yet; choose 'uniform' "
                "or 'none' in Spine")


def _mappings_43(n: Node) -> tuple:
    """A 4.3 transform constraint's ``properties``: ``((from, offset, ((to, offset, max,
    scale), ...)), ...)`` in the file's order (`TransformData.mappings`), with spine-core
    4.3's defaults (offsets 0, max 1, scale 1); a property without a ``to`` maps nothing."""
    out = []
    props = n.node("properties", "object") if n.has("properties") else Node({}, n.file, n.path)
    for source in props.value:
        if source not in TRANSFORM_PROPERTIES:
            raise props.node(source, "object").error(
                f"is not a property a transform constraint reads (properties: "
                f"{', '.join(TRANSFORM_PROPERTIES)}){did_you_mean(source, TRANSFORM_PROPERTIES)}")
        en = props.node(source, "object")
        to = en.node("to", "object") if en.has("to") else Node({}, en.file, en.path)
        tos = []
        for target in to.value:
            tn = to.node(target, "object")
            if target not in TRANSFORM_PROPERTIES:
                raise tn.error(f"is not a property a transform constraint sets (properties: "
                               f"{', '.join(TRANSFORM_PROPERTIES)})"
                               f"{did_you_mean(target, TRANSFORM_PROPERTIES)}")
            tos.append((target, _number(tn, "offset", 0.0), _number(tn, "max", 1.0),
                        _number(tn, "scale", 1.0)))
        if tos:
            out.append((source, _number(en, "offset", 0.0), tuple(tos)))
    return tuple(out)


def _constraint(cls: type[_C], n: Node, rest: Callable[[Node], dict[str, Any]],
                **read: Any) -> _C:
    """Constraint ``n`` as a ``cls``: ``read`` (fields the caller has read), the fields every
    kind has (`ConstraintData`) and the kind's ``rest(n)``, read after ``name`` and ``order``
    and before ``skin`` (so a file with two errors is told the same first one as ever)."""
    name, order = n.get("name", "string"), int(n.get("order", "integer", 0))
    fields = rest(n)
    return cls(name=name, order=order, **read, **fields,
               skin_required=bool(n.get("skin", "boolean", False)))


def _constraint_bones(n: Node, bone_index: dict[str, int], targets: dict[str, int],
                      file: Path, counts: tuple[int, ...] | None, target_what: str = "bone",
                      target_key: str = "target") -> dict[str, Any]:
    """A constraint's ``bones`` (indices, checked) and ``target`` (an index into ``targets``:
    bones, or a path constraint's slots), as keyword arguments. ``counts``: how many bones it
    may have (``()``: one or more; None: any number)."""
    names = [bn.expect("string") for bn in n.elements("bones")]
    if counts is not None:
        if len(names) not in counts and counts:
            raise n.error(f"has {len(names)} bones; an IK constraint needs 1 or 2 (parent, "
                          "child)")
        if not names:
            raise n.error("has no bones; list the bones the constraint moves")
    bones = tuple(_index_of(n, f"bones[{k}]", b, bone_index, "bone", file)
                  for k, b in enumerate(names))
    target = _index_of(n, target_key, n.get(target_key, "string"), targets, target_what, file)
    return {"bones": bones, "target": target}


def _mixes(n: Node, split: bool, count: int, scale_y_of_x: bool = True) -> tuple[float, ...]:
    """The mixes of a transform (``count`` 6) or path (3) constraint, or of one key of its mix
    timeline: the first ``count`` of `TRANSFORM_VALUES`. ``split`` (4.x, `Dialect.split_mixes`):
    ``mixY`` defaults to ``mixX``, ``mixScaleY`` to ``mixScaleX``; 3.x: one mix for both axes
    of translate and scale."""
    scales = count > 3
    mixes: tuple[float, ...]
    if split:
        x = _number(n, "mixX", 1.0)
        sx = _number(n, "mixScaleX", 1.0) if scales else 1.0
        mixes = (_number(n, "mixRotate", 1.0), x, _number(n, "mixY", x))
        if scales:
            mixes += (sx, _number(n, "mixScaleY", sx if scale_y_of_x else 1.0),
                      _number(n, "mixShearY", 1.0))
        return mixes
    t = _number(n, "translateMix", 1.0)
    sc = _number(n, "scaleMix", 1.0) if scales else 1.0
    mixes = (_number(n, "rotateMix", 1.0), t, t)
    if scales:
        mixes += (sc, sc, _number(n, "shearMix", 1.0))
    return mixes


def _mix_fields(n: Node, split: bool, count: int) -> dict[str, Any]:
    """A transform (``count`` 6) or path (3) constraint's `_mixes` as keyword arguments."""
    return dict(zip(MIX_FIELDS, _mixes(n, split, count)))


def _read_physics(doc: Node, file: Path, bone_index: dict[str, int], dialect: Dialect
                  ) -> tuple[PhysicsData, ...]:
    """The ``physics`` constraints (4.2) with spine-core's defaults."""
    out = []
    inertia, damping = dialect.physics_defaults
    for n in _constraint_nodes(doc, "physics", dialect):
        bone = _index_of(n, "bone", n.get("bone", "string"), bone_index, "bone", file)
        fps, mass = _number(n, "fps", 60.0), _number(n, "mass", 1.0)
        for key, v in (("fps", fps), ("mass", mass)):
            if not (v > 0 and math.isfinite(v)):
                raise SchemaError(f"{n.path}.{key} is {v:g}; a physics constraint needs a "
                                  f"positive {key}", file=file)
        globals_ = frozenset(p for p in PHYSICS_VALUES if n.get(f"{p}Global", "boolean", False))
        more: dict[str, Any] = {}
        if dialect.physics_lag:
            more = dict(lag=True, scale_y_mode=one_of(n, "scaleY", ["none", "uniform", "volume"],
                                                      "none"))
        out.append(_constraint(PhysicsData, n, lambda n: dict(
            x=_number(n, "x", 0.0), y=_number(n, "y", 0.0), rotate=_number(n, "rotate", 0.0),
            scale_x=_number(n, "scaleX", 0.0), shear_x=_number(n, "shearX", 0.0),
            limit=_number(n, "limit", 5000.0), inertia=_number(n, "inertia", inertia),
            strength=_number(n, "strength", 100.0), damping=_number(n, "damping", damping),
            wind=_number(n, "wind", 0.0), gravity=_number(n, "gravity", 0.0),
            mix=_number(n, "mix", 1.0)), bone=bone, step=1 / fps, mass_inverse=1 / mass,
            globals=globals_, **more))
    return tuple(out)


def _read_paths(doc: Node, file: Path, bone_index: dict[str, int], slot_index: dict[str, int],
                dialect: Dialect) -> tuple[PathData, ...]:
    out = []
    for n in _constraint_nodes(doc, "path", dialect):
        bones = _constraint_bones(n, bone_index, slot_index, file, None, "slot",
                                  dialect.target_key("path"))
        mixes = _mix_fields(n, dialect.split_mixes, 3)
        out.append(_constraint(PathData, n, lambda n: dict(
            position_mode=one_of(n, "positionMode", ["percent", "fixed"], "percent"),
            spacing_mode=one_of(n, "spacingMode", ["length", "fixed", "percent", "proportional"],
                                "length"),
            rotate_mode=one_of(n, "rotateMode", ["tangent", "chain", "chainScale"], "tangent"),
            offset_rotation=_number(n, "rotation", 0.0), position=_number(n, "position", 0.0),
            spacing=_number(n, "spacing", 0.0)), **bones, **mixes,
            fixed_position_of_lengths=dialect.fixed_path_position_of_lengths))
    return tuple(out)


def _read_iks(doc: Node, file: Path, bone_index: dict[str, int], dialect: Dialect
              ) -> tuple[IkData, ...]:
    out = []
    parents = {i: p for i, p in enumerate(_parents(doc, bone_index))}
    for n in _constraint_nodes(doc, "ik", dialect):
        bones = _constraint_bones(n, bone_index, bone_index, file, (1, 2))
        first, *second = bones["bones"]
        if parents[first] < 0:
            raise n.error(f"moves the root bone '{n.value['bones'][0]}'; an IK constraint's "
                          "first bone needs a parent")
        if second and parents[second[0]] != first:
            raise n.error(f"bones '{n.value['bones'][1]}' is not a child of "
                          f"'{n.value['bones'][0]}'; a two-bone IK constraint lists a parent "
                          "and its child")
        out.append(_constraint(IkData, n, lambda n: dict(
            mix=_number(n, "mix", 1.0), softness=_number(n, "softness", 0.0),
            bend=1 if n.get("bendPositive", "boolean", True) else -1,
            compress=bool(n.get("compress", "boolean", False)),
            stretch=bool(n.get("stretch", "boolean", False)),
            uniform=(n.get("scaleY", "string", "none") == "uniform" if dialect.constraints_list
                     else bool(n.get("uniform", "boolean", False)))), **bones,
            stretch_keeps_child_y=dialect.is_3x))
    return tuple(out)


def _parents(doc: Node, bone_index: dict[str, int]) -> list[int]:
    out: list[int] = []
    for b in doc.value.get("bones", []):
        parent = b.get("parent") if isinstance(b, dict) else None
        out.append(bone_index.get(parent, -1) if isinstance(parent, str) else -1)
    return out


def _read_transforms(doc: Node, file: Path, bone_index: dict[str, int], dialect: Dialect
                     ) -> tuple[TransformData, ...]:
    out = []
    # 4.3: local is localTarget (localSource apart), relative is additive
    local, relative = ("localTarget", "additive") if dialect.constraints_list else (
        "local", "relative")
    for n in _constraint_nodes(doc, "transform", dialect):
        bones = _constraint_bones(n, bone_index, bone_index, file, (), "bone",
                                  dialect.target_key("transform"))
        mixes = _mix_fields(n, dialect.split_mixes, 6)
        more: dict[str, Any] = {}
        if dialect.constraints_list:  # 4.3: a property it sets nothing to is not mixed
            mappings = _mappings_43(n)
            mapped = {to for _, _, tos in mappings for to, *_ in tos}
            mixes = {f: (m if p in mapped else 0.0)
                     for (f, m), p in zip(mixes.items(), TRANSFORM_PROPERTIES)}
            more = dict(mappings=mappings, clamp=bool(n.get("clamp", "boolean", False)),
                        local_source=bool(n.get("localSource", "boolean", False)))
        out.append(_constraint(TransformData, n, lambda n: dict(
            local=bool(n.get(local, "boolean", False)),
            relative=bool(n.get(relative, "boolean", False)),
            offset_rotation=_number(n, "rotation", 0.0), offset_x=_number(n, "x", 0.0),
            offset_y=_number(n, "y", 0.0), offset_scale_x=_number(n, "scaleX", 0.0),
            offset_scale_y=_number(n, "scaleY", 0.0), offset_shear_y=_number(n, "shearY", 0.0)),
            **bones, **mixes, **more))
    return tuple(out)


def _sequence(n: Node) -> tuple[int, int, int, int] | None:
    """An attachment's ``sequence``: (count, start, digits, setup)."""
    if not n.has("sequence"):
        return None
    sn = n.node("sequence", "object")
    values = {}
    for key, default, lo, hi, meaning in (
            ("count", 0, 1, MAX_SEQUENCE_IMAGES, "a sequence has 1 to {hi} images"),
            ("start", 1, 0, 10**9, "the first image's number is 0 to {hi}"),
            ("digits", 0, 0, 9, "an image number has at most {hi} digits (2: name01)")):
        v = values[key] = int(sn.get(key, "integer", default))
        if not lo <= v <= hi:
            raise Node(v, sn.file, sn.child_path(key)).error(
                f"is {v}; {meaning.format(hi=hi)}")
    return (values["count"], values["start"], values["digits"],
            int(sn.get("setup", "integer", 0)))


def _read_attachment(n: Node, skin: str, slot: int, key: str, file: Path,
                     linked: str = "parent") -> AttachmentData:
    a = _read_attachment_fields(n, skin, slot, key, file, linked)
    if a.kind in ("region", "mesh", "linkedmesh") and a.sequence:
        from dataclasses import replace
        a = replace(a, seq=_sequence(n))
    return a


def _floats(n: Node, key: str, whole: bool = False) -> tuple[float, ...]:
    """The array ``n[key]`` of numbers (whole numbers with ``whole``) as float32 values; a
    number too large for float32 is kept as it is, for `mesh.vertices_problem` to name."""
    values = n.node(key, "array").value
    for i, v in enumerate(values):
        if not (isinstance(v, (int, float)) and not isinstance(v, bool)) or \
                (whole and not (math.isfinite(v) and v == int(v))):
            raise Node(v, n.file, f"{n.path}.{key}[{i}]").error(
                f"is {_json_text(v)}, expected {'a whole number' if whole else 'a number'}; "
                "export it again")
    return tuple(f32(v) if abs(v) <= _F32_MAX else float(v) for v in values)


_F32_MAX = float(np.finfo(np.float32).max)


def _vertex_count(n: Node) -> int:
    """A path's or clipping polygon's ``vertexCount``, at most what its ``vertices`` can hold
    (two numbers a vertex at the least)."""
    count = int(n.get("vertexCount", "integer"))
    held = len(n.value.get("vertices", [])) if isinstance(n.value.get("vertices"), list) else 0
    if not 0 <= count <= held // 2:
        raise Node(count, n.file, f"{n.path}.vertexCount").error(
            f"is {count}, but its {held} vertex numbers cannot hold {count} vertices; export it "
            "again")
    return count


def _read_attachment_fields(n: Node, skin: str, slot: int, key: str, file: Path,
                            linked: str = "parent") -> AttachmentData:
    """One attachment; ``linked``: the field naming a linked mesh's source mesh
    (`Dialect.linked_mesh_key`)."""
    n.expect("object")
    kind = n.get("type", "string", "region")
    if kind == "skinnedmesh" or kind == "weightedmesh":
        kind = "mesh"
    name = n.get("name", "string", key)
    path = n.get("path", "string", name)
    if kind in ("mesh", "linkedmesh"):
        color = parse_color(n.get("color", "string", "FFFFFFFF"), f"{n.path}.color", file)
        if kind == "linkedmesh" or n.has(linked):
            if linked == "source" and n.has("slot"):
                raise n.error(f"is a linked mesh whose source mesh is in the slot "
                              f"'{n.get('slot', 'string')}' (Spine 4.3), which sakuga-render "
                              "does not read yet; link it to a mesh of its own slot")
            return AttachmentData(skin, slot, key, "linkedmesh", name, path, n.path,
                                  color=color, sequence=n.has("sequence"),
                                  parent=n.get(linked, "string"),
                                  parent_skin=n.get("skin", "string", None, nullable=True),
                                  timelines=bool(n.get("timelines", "boolean",
                                                       n.get("deform", "boolean", True))))
        uvs, verts = _floats(n, "uvs"), _floats(n, "vertices")
        tris = tuple(int(v) for v in _floats(n, "triangles", whole=True))
        # how they fit together, and the limits: `mesh.vertices_problem` (for every reader)
        return AttachmentData(skin, slot, key, kind, name, path, n.path, color=color,
                              sequence=n.has("sequence"), uvs=uvs, triangles=tris,
                              vertices=verts)
    if kind == "path":
        count, verts = _vertex_count(n), _floats(n, "vertices")
        lengths = [f32(v) for v in n.node("lengths", "array").value] if n.has("lengths") else []
        lengths += [0.0] * max(0, count // 3 - len(lengths))
        return AttachmentData(skin, slot, key, kind, name, path, n.path, uvs=(0.0,) * (2 * count),
                              vertices=verts, closed=bool(n.get("closed", "boolean", False)),
                              constant_speed=bool(n.get("constantSpeed", "boolean", True)),
                              lengths=tuple(lengths))
    if kind == "clipping":
        if n.get("inverse", "boolean", False):
            raise Node(True, n.file, n.child_path("inverse")).error(
                "is true: the clipping polygon hides what is inside it (Spine 4.3), which "
                "sakuga-render does not draw yet")
        count, verts = _vertex_count(n), _floats(n, "vertices")
        return AttachmentData(skin, slot, key, kind, name, path, n.path, uvs=(0.0,) * (2 * count),
                              vertices=verts, end=n.get("end", "string", None, nullable=True))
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
                issues: list[Issue], dialect: Dialect) -> list[SkinData]:
    if not doc.has("skins"):
        return []
    raw = doc.get("skins", ("array", "object"))
    entries: list[tuple[str, Node, str, list[str]]] = []  # name, slot map, where prefix, bones
    constraints: dict[str, frozenset] = {}
    if isinstance(raw, list):
        for sn in doc.elements("skins"):
            name = sn.get("name", "string")
            att = sn.node("attachments", "object") if sn.has("attachments") else Node(
                {}, file, f"{sn.path}.attachments")
            bones = [bn.expect("string") for bn in sn.elements("bones", [])]
            for b, bn in zip(bones, sn.elements("bones", [])):
                if b not in bone_index:
                    raise ReferenceError_(f"{bn.path} '{b}' is not a bone{did_you_mean(b, bone_index)}",
                                          file=file)
            listed = frozenset((kind, cn.expect("string")) for kind in
                               ("ik", "transform", "path", "physics")
                               for cn in sn.elements(kind, []))
            constraints[name] = listed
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
                                     slot_index[slot_name], key, file, dialect.linked_mesh_key)
                if a.kind not in ATTACHMENT_TYPES:
                    raise SchemaError(f"{a.where}.type is '{a.kind}', expected one of "
                                      f"{', '.join(ATTACHMENT_TYPES)}{did_you_mean(a.kind, ATTACHMENT_TYPES)}",
                                      file=file)
                attachments[(slot_index[slot_name], key)] = a
        skins.append(SkinData(name, attachments, tuple(bone_index[b] for b in bones), prefix,
                              constraints.get(name, frozenset())))
    return skins


# -- animations -----------------------------------------------------------------------------

_PROPERTY_DEFAULTS = {"rotation": 0.0, "x": 0.0, "y": 0.0, "scaleX": 1.0, "scaleY": 1.0,
                      "shearX": 0.0, "shearY": 0.0}


def f32(value: float) -> float:
    """``value`` rounded to the nearest float32, as the runtimes store key times and values
    (a key written as ``0.16666666666666666`` is ``0.16666667``, after frame 4's time).

    >>> f32(0.16666666666666666) > 4 / 24
    True
    """
    return float(np.float32(value))


def _max_time(value: Any) -> float:
    """The largest ``time`` of any key anywhere in an animation (its duration)."""
    best = 0.0
    if isinstance(value, list):
        for v in value:
            if isinstance(v, dict) and isinstance(v.get("time"), (int, float)) and not isinstance(
                    v.get("time"), bool) and math.isfinite(v["time"]):
                best = max(best, f32(v["time"]))
            best = max(best, _max_time(v))
    elif isinstance(value, dict):
        for v in value.values():
            best = max(best, _max_time(v))
    return best


def _of_skeleton(parent: Node, name: str, kind: str, names: Collection[str], what: str) -> Node:
    """Field ``name`` of an animation's ``parent`` (JSON ``kind``): the timelines of ``what``
    (``"a bone"``, ...) ``name``, which must be one of the skeleton's ``names``."""
    node = parent.node(name, kind)
    if name not in names:
        raise ReferenceError_(f"{node.path} is not {what} of the skeleton"
                              f"{did_you_mean(name, names)}", file=parent.file)
    return node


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
            t = f32(kn.get("time", "number", 0.0))
            if last is not None and t < last:
                raise kn.error(f"time {t:g} comes before the previous key's ({last:g}); keys "
                               "need non-decreasing times")
            last = t
            self.times.append(t)
        self.value_keys, self.defaults = value_keys, defaults

    def values(self, j: int) -> list[float]:
        key, default = self.value_keys[j], self.defaults[j]
        return [float(kn.get(key, "number", default)) for kn in self.keys]

    def curves(self, j: int, count: int, values: Sequence[float]) -> tuple[Curve, ...]:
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
            elif not _dialect(self.skel).normalised_curves:
                if not (isinstance(c, list) and len(c) >= 4 * count):
                    raise Node(c, kn.file, where).error(
                        f"expected \"stepped\" or {4 * count} numbers (cx1, cy1, cx2, cy2 for "
                        f"each of the key's {count} value{'s' if count > 1 else ''})")
                pts = [Node(v, kn.file, f"{where}[{k}]").expect("number") for k, v in enumerate(c)]
                q = pts[4 * j:4 * j + 4]
                out.append(Curve(BEZIER, (float(q[0]), float(q[1]), float(q[2]), float(q[3]))))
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


def read_json_animation(skel: SkeletonData, name: str) -> AnimationData:
    """Parse animation ``name`` of ``skel`` into scalar channels (see `AnimationData`)."""
    file = skel.path
    anims = Node(skel.doc, file).node("animations", "object")
    an = anims.node(name, "object")
    issues: list[Issue] = []
    channels: dict[Target, SpineChannel] = {}
    bones = {b.name: (i, b) for i, b in enumerate(skel.bones)}
    slots = {s.name: (i, s) for i, s in enumerate(skel.slots)}
    dialect = _dialect(skel)

    def put(ch: SpineChannel) -> None:
        channels.pop(ch.target, None)  # a later timeline of the same value wins, as when applied
        channels[ch.target] = ch

    for section in an.value:
        if section not in dialect.animation_sections:
            issues.append(Issue(an.child_path(section), f"is not an animation field of Spine "
                                f"{skel.version[0]}.{skel.version[1]} JSON (ignored; the fields are "
                                f"{', '.join(dialect.animation_sections)})", True,
                                "unknown animation field"))
        elif section in dialect.unread_sections:
            issues.append(Issue(an.child_path(section), f"is a Spine {skel.version[0]}."
                                f"{skel.version[1]} {section} timeline, which sakuga-render "
                                "does not read yet (ignored)", True, f"{section} timeline"))
    if an.has("bones"):
        bn_all = an.node("bones", "object")
        table = dialect.bone_timelines or {}
        for bone_name in bn_all.value:
            bnode = _of_skeleton(bn_all, bone_name, "object", bones, "a bone")
            _, bone = bones[bone_name]
            for tl_name in bnode.value:
                tnode = bnode.node(tl_name, "array")
                if tl_name == "inherit" and dialect.inherit_timeline:
                    tl = _Timeline(skel, tnode, ("inherit",), (0.0,))
                    modes = [one_of(kn, "inherit", list(INHERIT_MODES), "normal") for kn in tl.keys]
                    put(_stepped_channel(Target("bone", bone_name, "inherit"), tl.times,
                                         [float(INHERIT_MODES.index(m)) for m in modes],
                                         float(INHERIT_MODES.index(bone.setup.inherit)),
                                         tnode.path))
                    continue
                if tl_name not in table:
                    issues.append(Issue(tnode.path, f"is an unknown bone timeline '{tl_name}' "
                                        "(ignored)", True, "unknown bone timeline"))
                    continue
                props = table[tl_name]
                vkeys: tuple[str, ...]
                if tl_name == "rotate":
                    vkeys = (dialect.rotate_key,)
                elif len(props) == 2:
                    vkeys = ("x", "y")
                else:
                    vkeys = ("value",)
                default = 1.0 if tl_name.startswith("scale") else 0.0
                tl = _Timeline(skel, tnode, vkeys, (default,) * len(vkeys))
                for j, prop in enumerate(props):
                    raw = tl.values(j)
                    if prop == "rotation" and dialect.is_3x:  # the short way round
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
            snode = _of_skeleton(sn_all, slot_name, "object", slots, "a slot")
            si, slot = slots[slot_name]
            for tl_name in snode.value:
                tnode = snode.node(tl_name, "array")
                if tl_name == "attachment":
                    keys = list(tnode.items())
                    if not keys:
                        raise tnode.error("is empty; a timeline needs at least one key")
                    names = [kn.get("name", "string", None, nullable=True) for kn in keys]
                    table_names: list[str | None] = [None]
                    for nm in [slot.attachment, *names]:
                        if nm not in table_names:
                            table_names.append(nm)
                    attachment_names[si] = tuple(table_names)
                    tl = _Timeline(skel, tnode, (), ())
                    put(_stepped_channel(Target("part", slot_name, "attachment"), tl.times,
                                         [float(table_names.index(nm)) for nm in names],
                                         float(table_names.index(slot.attachment)), tnode.path))
                    continue
                colour_layout = (dialect.colour_timelines or {}).get(tl_name)
                if colour_layout is None:
                    what = ("is a sequence timeline (not supported: use an attachment timeline)"
                            if tl_name == "sequence" else
                            f"is an unknown slot timeline '{tl_name}' (ignored)")
                    issues.append(Issue(tnode.path, what, True, f"{tl_name} timeline"))
                    continue
                colour_key, comps, dark, count = colour_layout
                tl = _Timeline(skel, tnode, (), ())
                if dark:  # the dark colour's r, g, b follow the light values in each curve
                    dark_cols: list[list[float]] = [[], [], []]
                    for kn in tl.keys:
                        rgb = parse_color(kn.get("dark", "string"), kn.child_path("dark"), file)
                        for j in range(3):
                            dark_cols[j].append(rgb[j])
                    setup_dark = slot.dark or (0.0, 0.0, 0.0)
                    for j, comp in enumerate(DARK):
                        put(SpineChannel(Target("part", slot_name, comp), tuple(tl.times),
                                         tuple(dark_cols[j]),
                                         tl.curves(len(comps) + j, count, dark_cols[j]),
                                         setup_dark[j], clamp=(0.0, 1.0), where=tnode.path))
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
            times.append(f32(kn.get("time", "number", 0.0)))
            order = _draw_order(kn, skel, slots)
            if order in draw_orders:
                raw.append(float(draw_orders.index(order)))
            else:
                draw_orders.append(order)
                raw.append(float(len(draw_orders) - 1))
        if keys:
            if any(b < a for a, b in zip(times, times[1:])):
                raise dnode.error("keys need non-decreasing times")
            put(_stepped_channel(DRAW_ORDER, times, raw, 0.0, dnode.path))

    _constraint_timelines(skel, an, put)
    sequences: list[SequenceData] = []
    deforms = _deform_timelines(skel, an, issues, sequences)
    duration = _max_time(an.value)
    timed: list[DeformData | SequenceData] = [*deforms, *sequences]
    for d in timed:  # time channels (see DeformData, SequenceData), running
        run = d.times + ((duration,) if duration > d.times[-1] else ())  # to the end
        put(_time_channel(d.target, run, -1.0, d.where))

    resets = _physics_timelines(skel, an, put, issues, duration)
    return AnimationData(name, _max_time(an.value), tuple(channels.values()), attachment_names,
                         tuple(draw_orders), tuple(issues), tuple(deforms), tuple(sequences),
                         resets)


def _sequence_timeline(skel: SkeletonData, tnode: Node, skin: str, slot: int, key: str
                       ) -> SequenceData | None:
    if not tnode.value:
        return None
    tl = _Timeline(skel, tnode, (), ())
    modes, indices, delays = [], [], []
    last_delay = 0.0
    for kn in tl.keys:
        modes.append(SEQUENCE_MODES.index(one_of(kn, "mode", list(SEQUENCE_MODES), "hold")))
        indices.append(int(kn.get("index", "integer", 0)))
        last_delay = f32(kn.get("delay", "number", last_delay))
        delays.append(last_delay)
    return SequenceData(skin, slot, key, tuple(tl.times), tuple(modes), tuple(indices),
                        tuple(delays), tnode.path)


def _deform_timelines(skel: SkeletonData, an: Node, issues: list[Issue],
                      sequences: list | None = None) -> list[DeformData]:
    """Deform timelines: 4.1+ ``attachments.SKIN.SLOT.ATTACHMENT.deform``, 3.x and 4.0
    ``deform.SKIN.SLOT.ATTACHMENT`` (`Dialect.deform_section`); 4.1+ sequence timelines go to
    ``sequences``."""
    sequences = [] if sequences is None else sequences
    out: list[DeformData] = []
    dialect = _dialect(skel)
    key = dialect.deform_section
    nested = key == "attachments"  # 4.1+: ATTACHMENT.deform and ATTACHMENT.sequence
    if not an.has(key):
        return out
    slots = {s.name: i for i, s in enumerate(skel.slots)}
    skins = {s.name for s in skel.skins}
    root = an.node(key, "object")
    for skin in root.value:
        sk = _of_skeleton(root, skin, "object", skins, "a skin")
        for slot in sk.value:
            sn = _of_skeleton(sk, slot, "object", slots, "a slot")
            for att in sn.value:
                if nested:
                    an_ = sn.node(att, "object")
                    for tl_name in an_.value:
                        if tl_name == "sequence":
                            seq = _sequence_timeline(skel, an_.node("sequence", "array"), skin,
                                                     slots[slot], att)
                            if seq is not None:
                                sequences.append(seq)
                        elif tl_name != "deform":
                            issues.append(Issue(an_.child_path(tl_name),
                                                f"is a {tl_name} timeline (not supported)", True,
                                                f"{tl_name} timeline"))
                    if not an_.has("deform"):
                        continue
                    tnode = an_.node("deform", "array")
                else:
                    tnode = sn.node(att, "array")
                if not tnode.value:
                    continue
                tl = _Timeline(skel, tnode, (), ())
                keys = []
                for kn in tl.keys:
                    vals = tuple(f32(v) for v in kn.node("vertices", "array").value) \
                        if kn.has("vertices") else ()
                    keys.append((int(kn.get("offset", "integer", 0)), vals))
                # the curves interpolate the key fraction: values 0 -> 1 on every segment
                curves = tl.curves(0, 1, [0.0 if i % 2 == 0 else 1.0 for i in range(len(keys))])
                if dialect.normalised_curves:
                    curves = tuple(_fraction_curve(c, tl.times, i) for i, c in enumerate(curves))
                out.append(DeformData(skin, slots[slot], att, tuple(tl.times), tuple(keys),
                                      curves, tnode.path))
    return out


def _fraction_curve(c: Curve, times: list[float], i: int) -> Curve:
    """A segment's curve over the fraction 0..1 (3.x curves were made from alternating 0/1
    values, so an odd segment's runs 1 -> 0: turn it back)."""
    if c.kind != BEZIER or i % 2 == 0 or i + 1 >= len(times):
        return c
    cx1, cy1, cx2, cy2 = c.points  # type: ignore[misc]
    return Curve(BEZIER, (cx1, 1.0 - cy1, cx2, 1.0 - cy2))


def _curve_channels(put, tl: _Timeline, kind: str, name: str, props: Sequence[str],
                    columns: Sequence[Sequence[float]], setup: Sequence[float]) -> None:
    """One channel ``Target(kind, name, prop)`` per value of a timeline whose keys each hold
    ``len(props)`` curved values (``columns[j]``: value ``j`` of every key)."""
    times = tuple(tl.times)
    for j, prop in enumerate(props):
        put(SpineChannel(Target(kind, name, prop), times, tuple(columns[j]),
                         tl.curves(j, len(props), columns[j]), setup[j], where=tl.node.path))


def _stepped_channel(target: Target, times: Sequence[float], raw: Sequence[float],
                     setup: float, where: str) -> SpineChannel:
    """A channel that only takes key values (a flag, an attachment, a draw order)."""
    return SpineChannel(target, tuple(times), tuple(raw), tuple(STEPPED_CURVE for _ in raw),
                        setup, step=True, where=where)


def _time_channel(target: Target, run: tuple[float, ...], setup: float,
                  where: str) -> SpineChannel:
    """A channel of the animation time at which something is read (it runs linearly along
    ``run``, so the sakuga stage re-times it)."""
    return SpineChannel(target, run, run, tuple(LINEAR_CURVE for _ in run), setup, where=where)


def _columns(rows: Sequence[Sequence[float]], count: int) -> list[list[float]]:
    """Per-key rows of ``count`` values as ``count`` columns."""
    return [[row[j] for row in rows] for j in range(count)]


def _constraint_timelines(skel: SkeletonData, an: Node, put) -> None:
    """IK and transform constraint timelines as channels ``Target("ik" | "transform", NAME,
    VALUE)`` (`IK_VALUES`, `TRANSFORM_VALUES`); the values are absolute (not offsets from the
    setup pose), flags are stepped: ``bendPositive`` +1/-1, ``compress``/``stretch`` 0/1."""
    dialect = _dialect(skel)
    split = dialect.split_mixes
    for key, table in (("ik", skel.iks), ("transform", skel.transforms), ("path", skel.paths)):
        section = dialect.path_section if key == "path" else key  # 3.7: "paths"
        if not an.has(section):
            continue
        all_tl = an.node(section, "object")
        by_name = {c.name: c for c in table}
        for cname in all_tl.value:
            what = {"ik": "an IK constraint", "transform": "a transform constraint",
                    "path": "a path constraint"}[key]
            tnode = _of_skeleton(all_tl, cname, "object" if key == "path" else "array", by_name,
                                 what)
            if not tnode.value:
                continue  # the runtimes skip an empty constraint timeline
            c = by_name[cname]
            if isinstance(c, PathData):
                _path_timelines(skel, tnode, c, put)
                continue
            tl = _Timeline(skel, tnode, (), ())
            if isinstance(c, TransformData):
                _curve_channels(put, tl, key, cname, TRANSFORM_VALUES,
                                _columns([_mixes(kn, split, 6, dialect.key_mix_scale_y_of_x)
                                          for kn in tl.keys], 6),
                                transform_setup(c))
                continue
            assert isinstance(c, IkData)
            setup = ik_setup(c)
            _curve_channels(put, tl, key, cname, IK_VALUES[:2],
                            [[_number(kn, prop, default) for kn in tl.keys]
                             for prop, default in (("mix", 1.0), ("softness", 0.0))], setup)
            for j, (prop, default) in enumerate((("bendPositive", True), ("compress", False),
                                                 ("stretch", False)), start=2):
                flags = [kn.get(prop, "boolean", default) for kn in tl.keys]
                raw = [(1.0 if f else -1.0) if prop == "bendPositive" else float(f)
                       for f in flags]
                put(_stepped_channel(Target("ik", cname, prop), tl.times, raw, setup[j],
                                     tnode.path))


def _path_timelines(skel: SkeletonData, node: Node, c: PathData, put) -> None:
    """A path constraint's ``position``, ``spacing`` and ``mix`` timelines (absolute)."""
    setup = dict(zip(PATH_VALUES, path_setup(c)))
    dialect = _dialect(skel)
    for tl_name in node.value:
        tnode = node.node(tl_name, "array")
        if not tnode.value:
            continue
        tl = _Timeline(skel, tnode, (), ())
        if tl_name in ("position", "spacing"):
            vkey = dialect.path_value_key or tl_name
            _curve_channels(put, tl, "path", c.name, (tl_name,),
                            [[_number(kn, vkey, 0.0) for kn in tl.keys]], (setup[tl_name],))
        elif tl_name == "mix":
            props = PATH_VALUES[2:]
            _curve_channels(put, tl, "path", c.name, props,
                            _columns([_mixes(kn, dialect.split_mixes, 3) for kn in tl.keys], 3),
                            [setup[p] for p in props])
        else:
            raise tnode.error(f"is an unknown path constraint timeline '{tl_name}' (expected "
                              "position, spacing or mix)")


def _physics_timelines(skel: SkeletonData, an: Node, put, issues: list[Issue],
                       duration: float) -> tuple[tuple[int, tuple[float, ...]], ...]:
    """Physics timelines: ``Target("physics", NAME, VALUE)`` channels of `PHYSICS_VALUES`
    (absolute values; ``mass`` is the mass, not its inverse), a timeline of the constraint
    ``""`` driving every constraint whose ``VALUEGlobal`` flag is set; each constraint's time
    channel ``Target("physics", NAME, "time")`` (the animation time its simulation is read at,
    with the reset keys as its keys); returns the reset timelines."""
    if not skel.physics:
        if an.has("physics"):
            raise an.node("physics", "object").error("names physics constraints, but the "
                                                     "skeleton has none")
        return ()
    by_name = {c.name: j for j, c in enumerate(skel.physics)}
    resets: list[tuple[int, tuple[float, ...]]] = []
    if an.has("physics"):
        root = an.node("physics", "object")
        for cname in root.value:
            cn = (_of_skeleton(root, cname, "object", by_name, "a physics constraint") if cname
                  else root.node(cname, "object"))  # "": a timeline of every constraint
            for tl_name in cn.value:
                tnode = cn.node(tl_name, "array")
                if not tnode.value:
                    continue  # the runtime skips an empty timeline
                default = _dialect(skel).physics_mix_key if tl_name == "mix" else 0.0
                tl = _Timeline(skel, tnode, ("value",), (default,))
                if tl_name == "reset":
                    resets.append((by_name[cname] if cname else -1, tuple(tl.times)))
                    continue
                if tl_name not in PHYSICS_VALUES:
                    issues.append(Issue(tnode.path, f"is an unknown physics timeline '{tl_name}' "
                                        "(ignored, as the runtimes do)", False,
                                        "unknown physics timeline"))
                    continue
                raw = [f32(v) for v in tl.values(0)]  # the runtimes store floats
                curves = tl.curves(0, 1, raw)
                k = PHYSICS_VALUES.index(tl_name)
                for c in skel.physics:
                    if (c.name == cname) or (not cname and tl_name in c.globals):
                        put(SpineChannel(Target("physics", c.name, tl_name), tuple(tl.times),
                                         tuple(raw), curves, physics_setup(c)[k],
                                         where=tnode.path))
    keys = sorted({t for _, ts in resets for t in ts if 0 < t < duration})
    run = (0.0, *keys, duration) if duration > 0 else (0.0,)
    for c in skel.physics:
        put(_time_channel(Target("physics", c.name, "time"), run, 0.0, f"physics.{c.name}"))
    return tuple(resets)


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
        si = _index_of(on, "slot", sname, slots, "slot", kn.file)[0]
        pos = si + on.get("offset", "integer")
        if not 0 <= pos < n or order[pos] is not None or si in moved:
            raise on.error(f"moves slot '{sname}' to position {pos}, which is outside the "
                           f"{n} slots or taken; fix the draw order key")
        order[pos] = si
        moved.add(si)
    rest = iter(i for i in range(n) if i not in moved)
    return tuple(o if o is not None else next(rest) for o in order)
