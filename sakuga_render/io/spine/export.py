"""Export the sakuga plan back to Spine JSON: one new animation of stepped keys.

`export_document` copies the skeleton JSON as it was read (every section, the
original animations, the version's own syntax) and adds one animation, by
default ``<animation>_sakuga`` (``replace=True`` overwrites the source
animation instead):

* every animated bone value and slot colour gets a key at **each drawing
  start** of the plan (``exposure`` key or inbetween), holding the value the
  plan shows, with ``"curve": "stepped"``; a value the plan never changes gets
  one key at time 0;
* slot attachments, draw order and (4.2) inheritance get a key where they
  change;
* a mouth or eye slot role gets an attachment key wherever the plan's shape
  changes (closed / mid / open); a sequence role a ``hold`` key of its frame
  wherever it changes, and its slot its own attachment keys; a bone role's value
  gets a key wherever it changes;
* event keys are copied unchanged;
* the animation lasts the plan's frames: it ends at the last frame's start
  (`_last_to_the_end`), so it imports again with the plan's frame count.

Key times are ``frame / 24`` seconds, written as the largest float32 value
not above it (the runtimes store key times as float32), so a runtime sampling
exactly at a frame's time shows that frame's drawing. 3.x files get 3.x
timelines (``angle``, combined ``translate``/``scale``/``shear``, ``color``);
4.x files get 4.x per-axis timelines (``translatex``...) and ``rgba``.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import SakugaError
from ...io.atomic import write_text
from ...motion import Target
from ...plan import Plan
from ...spine.bones import BONE_PROPERTIES, INHERIT_MODES
from ...spine.curves import FPS
from ...spine.mesh import deform_vector
from ...spine.model import (DARK, DRAW_ORDER, IK_VALUES, PATH_VALUES, TRANSFORM_VALUES, IkData,
                            ik_setup, path_setup, transform_setup)
from ...spine.physics import local_of
from ...shapes import three_shape
from .rig import ROLE_LEVELS, SHAPE_ORDER, SpineImport
from .versions import DIALECTS

_AXIS_4 = {"rotation": ("rotate", "value"), "x": ("translatex", "value"),
           "y": ("translatey", "value"), "scaleX": ("scalex", "value"),
           "scaleY": ("scaley", "value"), "shearX": ("shearx", "value"),
           "shearY": ("sheary", "value")}
_COMBINED_3 = (("rotate", ("rotation",), ("angle",)), ("translate", ("x", "y"), ("x", "y")),
               ("scale", ("scaleX", "scaleY"), ("x", "y")),
               ("shear", ("shearX", "shearY"), ("x", "y")))


def spine_time(frame: int, *, up: bool = False) -> float:
    """``frame / 24`` as the largest float32 not above it (``up``: the smallest not below it),
    written as the shortest decimal that reads back as that float32 and is on the same side
    of ``frame / 24``.

    >>> spine_time(10), spine_time(12), spine_time(10, up=True), spine_time(12, up=True)
    (0.41666666, 0.5, 0.4166667, 0.5)
    """
    exact = frame / FPS
    t32 = np.float32(exact)
    step = np.float32(np.inf if up else -np.inf)

    def beside(value: float) -> bool:
        return value >= exact if up else value <= exact

    while True:
        if beside(float(t32)):
            value = float(np.format_float_positional(t32, unique=True, trim="-"))
            if beside(value) and beside(float(np.float32(value))):
                return value
        t32 = np.nextafter(t32, step)


def _num(v: float) -> float | int:
    r = round(float(v), 9)
    return int(r) if r.is_integer() and abs(r) < 2 ** 53 else r


def _hex(rgba) -> str:
    return "".join(f"{int(round(min(max(c, 0.0), 1.0) * 255)):02x}" for c in rgba)


def _changes(values: np.ndarray) -> list[int]:
    """Frame 0 and every frame whose value differs from the frame before."""
    return [0] + [int(i) for i in np.flatnonzero(values[1:] != values[:-1]) + 1]


def _stepped(frames: list[int], fields: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Keys at ``frames`` with ``fields``, every segment stepped (the last key has no curve)."""
    out = []
    for i, (f, extra) in enumerate(zip(frames, fields)):
        key: dict[str, Any] = {"time": spine_time(f), **extra}
        if i < len(frames) - 1:
            key["curve"] = "stepped"
        out.append(key)
    return out


def export_document(imp: SpineImport, plan: Plan, *, name: str | None = None,
                    replace: bool = False) -> tuple[dict, str]:
    """The skeleton document with the plan's animation added; returns ``(doc, name)``."""
    rig, skel = imp.rig, imp.skeleton
    source = rig.animation
    if source is None:
        raise SakugaError("the skeleton has no animation to export a sakuga version of",
                          file=skel.path)
    new_name = source if replace else (name or f"{source}_sakuga")
    starts = [int(i) for i in np.flatnonzero(plan.time_map.starts)]
    values = {c.target: np.asarray(c.values, dtype=np.float64) for c in plan.channels}
    shapes_of = {c.target: c.shapes for c in plan.channels if c.shapes is not None}
    four = skel.is_4x

    def frames_of(target: Target, step: bool) -> list[int] | None:
        v = values.get(target)
        if v is None:
            return None
        if step or target.kind == "parameter":
            return _changes(v)
        return [0] if np.all(v == v[0]) else starts

    def present_frames(target: Target, step: bool) -> list[int]:
        """`frames_of` a target that is in ``values``."""
        fr = frames_of(target, step)
        assert fr is not None
        return fr

    # bone values: body channels and bone roles
    bone_frames: dict[tuple[int, str], list[int]] = {}
    bone_values: dict[tuple[int, str], np.ndarray] = {}
    for bi, bone in enumerate(rig.bones):
        for prop in ("rotation", "x", "y", "scaleX", "scaleY", "shearX", "shearY"):
            t = Target("bone", bone.name, prop)
            fr = frames_of(t, False)
            if fr is not None:
                bone_frames[(bi, prop)], bone_values[(bi, prop)] = fr, values[t]
    for r in rig.roles:
        if r.bone is not None:
            assert r.prop is not None  # a bone role names the property it drives
            t = Target("parameter", r.parameter)
            if t in values:
                bone_frames[(r.bone, r.prop)] = _changes(values[t])
                bone_values[(r.bone, r.prop)] = values[t]

    for key, v in _baked_pose(imp, values).items():  # physics: the pose, as keys
        bone_values[key] = v
        bone_frames[key] = [0] if np.all(v == v[0]) else sorted(set(starts) | set(_changes(v)))

    def raw(bi: int, prop: str, f: int) -> float | int:
        """Bone ``bi``'s ``prop`` at frame ``f`` as the timeline writes it."""
        setup = getattr(rig.bones[bi].setup, prop)
        v = bone_values.get((bi, prop))
        if v is None:  # a combined 3.x timeline's other value, not animated: the setup pose
            return 1 if prop.startswith("scale") else 0
        if prop.startswith("scale"):
            return _num(v[f] / setup) if setup != 0 else 1
        return _num(v[f] - setup)

    bones_out: dict[str, dict] = {}
    for bi, bone in enumerate(rig.bones):
        tls: dict[str, list] = {}
        if four:  # per-axis timelines
            for prop, (tl, field) in _AXIS_4.items():
                frames = bone_frames.get((bi, prop))
                if frames is not None:
                    tls[tl] = _stepped(frames, [{field: raw(bi, prop, f)} for f in frames])
        else:  # combined timelines
            for tl, props, fields in _COMBINED_3:
                present = [bone_frames[(bi, p)] for p in props if (bi, p) in bone_frames]
                if present:
                    frames = sorted(set().union(*present))
                    tls[tl] = _stepped(frames, [{fld: raw(bi, p, f) for p, fld in zip(props, fields)}
                                                for f in frames])
        inherit = values.get(Target("bone", bone.name, "inherit"))
        if inherit is not None:
            tls["inherit"] = [{"time": spine_time(f), "inherit": INHERIT_MODES[int(round(
                inherit[f]))]} for f in _changes(inherit)]
        if tls:
            bones_out[bone.name] = tls

    slots_out: dict[str, dict] = {}
    role_slots = {r.slot: r for r in rig.roles if r.slot is not None}
    role_sequences: list[tuple[str, str, str, list]] = []  # sequence roles' frame keys
    for si, slot in enumerate(rig.slots):
        tls = {}
        role = role_slots.get(si)
        if role is not None:
            assert role.attachments is not None  # a slot role has its three drawings
            t = Target("parameter", role.parameter)
            if t in values:  # the plan's shapes (a smooth plan: the nearest of the three levels)
                idx = np.abs(values[t][:, None] - np.array(ROLE_LEVELS)[None, :]).argmin(axis=1)
                shapes = shapes_of.get(t)
                if shapes is not None:
                    idx = np.array([SHAPE_ORDER.index(three_shape(sh)) if sh is not None else k
                                    for sh, k in zip(shapes, idx)])
                if role.frames is not None:  # a sequence role: hold keys of its frames
                    role_sequences.append((role.skin, slot.name, role.attachments[0], [
                        {"time": spine_time(f), "mode": "hold", "index": role.frames[idx[f]]}
                        for f in _changes(idx)]))
                else:  # a vowel mouth's vowel frames show their vowel's attachment
                    shown = np.array([role.vowel_attachment(sh) or role.attachments[k]
                                      for sh, k in zip(shapes or [None] * len(idx), idx)],
                                     dtype=object)
                    tls["attachment"] = [{"time": spine_time(f), "name": shown[f]}
                                         for f in _changes(shown)]
        if role is None or role.frames is not None:  # a sequence role's slot: its own timeline
            t = Target("part", slot.name, "attachment")
            if t in values:
                v = values[t]
                names = rig.attachment_names[si]
                tls["attachment"] = [{"time": spine_time(f), "name": names[int(round(v[f]))]}
                                     for f in _changes(v)]
        colour = {c: values[Target("part", slot.name, c)] for c in (*"rgba", *DARK)
                  if Target("part", slot.name, c) in values}
        if colour:
            frames = sorted(set().union(*(present_frames(Target("part", slot.name, c), False)
                                          for c in colour)))
            setup = (*slot.color, *(slot.dark or (0.0, 0.0, 0.0)))
            fields_at = []
            for f in frames:
                rgba = [colour[c][f] if c in colour else setup[k] for k, c in enumerate("rgba")]
                if any(c in colour for c in DARK):  # two-colour tint: light and dark keys
                    dark = [colour[c][f] if c in colour else setup[4 + k]
                            for k, c in enumerate(DARK)]
                    fields_at.append({"light": _hex(rgba), "dark": _hex(dark)})
                else:
                    fields_at.append({"color": _hex(rgba)})
            if any(c in colour for c in DARK):
                tls["rgba2" if four else "twoColor"] = _stepped(frames, fields_at)
            else:
                tls["rgba" if four else "color"] = _stepped(frames, fields_at)
        if tls:
            slots_out[slot.name] = tls

    anim: dict[str, Any] = {}
    if slots_out:
        anim["slots"] = slots_out
    if bones_out:
        anim["bones"] = bones_out
    order = values.get(DRAW_ORDER)
    if order is not None:
        keys = []
        for f in _changes(order):
            perm = rig.draw_orders[int(round(order[f]))]
            entry: dict[str, Any] = {"time": spine_time(f)}
            offsets = [{"slot": rig.slots[si].name, "offset": pos - si}
                       for si in range(len(perm)) for pos in [perm.index(si)] if pos != si]
            if offsets:
                entry["offsets"] = offsets
            keys.append(entry)
        anim["drawOrder"] = keys
    for key, out in _constraint_timelines(imp, values, frames_of, four).items():
        anim[key] = out
    dialect = DIALECTS[skel.version]
    paths = _path_timelines(imp, values, frames_of, four)
    if paths:
        anim[dialect.path_section] = paths  # 3.7: "paths"
    deform = _deform_timelines(imp, values, frames_of)
    if deform:
        if dialect.deform_section == "attachments":  # 4.1 on; 3.x and 4.0: "deform"
            anim["attachments"] = {skin: {slot: {att: {"deform": keys} for att, keys in atts.items()}
                                          for slot, atts in slots.items()}
                                   for skin, slots in deform.items()}
        else:
            anim["deform"] = deform
    for skin, slot_name, att, seq_keys in _sequence_timelines(imp, values) + role_sequences:
        anim.setdefault("attachments", {}).setdefault(skin, {}).setdefault(
            slot_name, {}).setdefault(att, {})["sequence"] = seq_keys
    if skel.physics:  # the pose baked into the bone keys: every constraint switched off
        anim.update(_constraints_off(skel))
    src_anim = skel.doc["animations"][source]
    if "events" in src_anim:
        anim["events"] = copy.deepcopy(src_anim["events"])
    _last_to_the_end(anim, plan.n_frames, four, rig.bones[0].name)

    doc = copy.deepcopy(skel.doc)
    anims = doc.setdefault("animations", {})
    anims[new_name] = anim
    return doc, new_name


def _key_lists(node: Any) -> list[list[dict]]:
    """Every timeline (a list of keys) in an animation's JSON, in document order."""
    if isinstance(node, list):
        return [node] if node and all(isinstance(k, dict) for k in node) else []
    if isinstance(node, dict):
        return [tl for v in node.values() for tl in _key_lists(v)]
    return []


def _last_to_the_end(anim: dict, n_frames: int, four: bool, root: str) -> None:
    """Make ``anim`` last exactly the plan's ``n_frames``: a Spine animation lasts until its
    latest key (its duration), and our importer plays a duration ``d`` as frames
    ``0 .. floor(24 d)``, so the export must end at the last frame's start, ``(n - 1) / 24``
    (`spine_time` rounded up, so that float32 keeps it there). Unless a key is there already,
    the timeline that ends last (the first of them) gets a copy of its last key at that time:
    it holds the value it already holds, no pose changes (a stepped timeline's last key
    becomes stepped; any other holds an equal value, which every curve interpolates exactly).
    Without any timeline the root bone gets a rotate timeline holding its setup rotation."""
    end_time = spine_time(n_frames - 1, up=True)
    end = np.float32(end_time)

    def last(keys: list[dict]) -> np.float32:
        return np.float32(keys[-1].get("time", 0.0)) if keys else np.float32(-1)

    timelines = [tl for k, v in anim.items() if k != "events" for tl in _key_lists(v)]
    if max(map(last, [*timelines, anim.get("events", [])])) >= end:
        return
    if not timelines:
        field = "value" if four else "angle"
        anim.setdefault("bones", {})[root] = {"rotate": [{"time": 0.0, field: 0},
                                                         {"time": end_time, field: 0}]}
        return
    keys = max(timelines, key=last)
    if any("curve" in k for k in keys):
        keys[-1]["curve"] = "stepped"
    keys.append({**copy.deepcopy({k: v for k, v in keys[-1].items() if k != "curve"}),
                 "time": end_time})


def _moved_bones(rig, kind: str, j: int) -> tuple[int, ...]:
    """The bones update-cache entry ``(kind, j)`` moves (none for a bone entry)."""
    if kind == "physics":
        return (rig.physics.constraints[j].bone,)
    table = {"ik": rig.iks, "transform": rig.transforms, "path": rig.paths}.get(kind)
    return tuple(table[j].bones) if table is not None else ()


def _baked_pose(imp: SpineImport, values: dict) -> dict[tuple[int, str], np.ndarray]:
    """A skeleton with physics: ``{(bone, property): value per frame}`` of every bone a
    constraint moves (physics, IK, transform, path), the local values that give the bone
    exactly its world transform in the plan's pose (`physics.local_of`; other inheritance
    modes: the values the constraints leave it, as the runtime keeps them), per frame of the
    plan. (Only the whole pose can be baked: a constraint before a physics constraint in the
    update order sees the bones without that physics.)"""
    rig = imp.rig
    track = rig.physics
    if track is None or not values:
        return {}
    bones = sorted({b for kind, j in rig.cache for b in _moved_bones(rig, kind, j)})
    n = len(next(iter(values.values())))
    out = {b: np.zeros((n, len(BONE_PROPERTIES))) for b in bones}
    last: tuple | None = None
    rows: dict[int, Any] = {}
    for f in range(n):
        vals = {t: float(v[f]) for t, v in values.items()}
        key = tuple(vals.values())
        if key != last:  # a held drawing is one pose: solve it once
            last = key
            seen: list = []
            on_physics = track.pose(vals, rig.solve_world)

            def record(sk, j: int, on_physics=on_physics, seen=seen) -> None:
                on_physics(sk, j)
                seen[:] = [sk]

            world = rig.solve_world(vals, record)
            locals_ = rig.locals(vals)
            for b in bones:
                p = rig.bones[b].parent_index
                exact = local_of(world[b], world[p] if p >= 0 else None, locals_[b].inherit)
                rows[b] = exact if exact is not None else (
                    list(seen[0].applied[b]) if seen else
                    [getattr(locals_[b], q) for q in BONE_PROPERTIES])
        for b in bones:
            out[b][f] = rows[b]
    return {(b, p): out[b][:, k] for b in bones for k, p in enumerate(BONE_PROPERTIES)}


def _constraints_off(skel) -> dict[str, dict]:
    """Timelines of one key at 0 switching every constraint off (mixes 0): what the export
    of a skeleton with physics plays, its pose baked into the bone keys."""
    out: dict[str, dict] = {}
    if skel.iks:
        out["ik"] = {c.name: [{"time": 0.0, "mix": 0}] for c in skel.iks}
    if skel.transforms:
        out["transform"] = {c.name: [{"time": 0.0, **{p: 0 for p in TRANSFORM_VALUES}}]
                            for c in skel.transforms}
    if skel.paths:
        out["path"] = {c.name: {"mix": [{"time": 0.0, "mixRotate": 0, "mixX": 0, "mixY": 0}]}
                       for c in skel.paths}
    out["physics"] = {c.name: {"mix": [{"time": 0.0, "value": 0}]} for c in skel.physics}
    return out


def _constraint_timelines(imp: SpineImport, values: dict, frames_of, four: bool) -> dict:
    """``{"ik": {...}, "transform": {...}}``: stepped keys of every animated constraint value,
    at the drawings' starts (flags where they change), every value of the constraint in each
    key (3.x files get 3.x names: ``rotateMix``, ``translateMix``...)."""
    skel = imp.skeleton
    out: dict[str, dict] = {}
    tables = (("ik", skel.iks, IK_VALUES), ("transform", skel.transforms, TRANSFORM_VALUES))
    for key, table, props in tables:
        timelines = {}
        for c in table:
            present = {p: values[Target(key, c.name, p)] for p in props
                       if Target(key, c.name, p) in values}
            if not present:
                continue
            flags = ("bendPositive", "compress", "stretch")
            frames = sorted(set().union(*(frames_of(Target(key, c.name, p), p in flags)
                                          for p in present)))
            setup = dict(zip(props, ik_setup(c) if isinstance(c, IkData) else transform_setup(c)))

            def at(p: str, f: int, present=present, setup=setup) -> float:
                return float(present[p][f]) if p in present else setup[p]

            fields = []
            for f in frames:
                if key == "ik":
                    k: dict[str, Any] = {"mix": _num(at("mix", f)),
                                         "bendPositive": at("bendPositive", f) > 0,
                                         "compress": at("compress", f) != 0,
                                         "stretch": at("stretch", f) != 0}
                    if four:
                        k["softness"] = _num(at("softness", f))
                elif four:
                    k = {p: _num(at(p, f)) for p in props}
                else:
                    k = {"rotateMix": _num(at("mixRotate", f)),
                         "translateMix": _num(at("mixX", f)),
                         "scaleMix": _num(at("mixScaleX", f)),
                         "shearMix": _num(at("mixShearY", f))}
                fields.append(k)
            timelines[c.name] = _stepped(frames, fields)
        if timelines:
            out[key] = timelines
    return out


def _deform_timelines(imp: SpineImport, values: dict, frames_of) -> dict:
    """``{skin: {slot: {attachment: keys}}}``: each deform timeline's vertices at the plan's
    drawing starts (stepped), as offsets from the setup vertices."""
    rig = imp.rig
    meshes = {d.mesh.deform_key: d.mesh for ds in rig.drawables for d in ds
              if d.mesh is not None}
    out: dict = {}
    for d in rig.deforms:
        geo = meshes.get((d.skin, d.slot, d.key))
        frames = frames_of(d.target, False)
        if geo is None or frames is None:
            continue
        fields: list[dict[str, Any]] = []
        for f in frames:
            vec = deform_vector(d, geo, float(values[d.target][f]))
            if vec is None:
                fields.append({})
                continue
            if geo.local is not None:
                vec = vec - geo.local.ravel()
            nz = np.flatnonzero(vec)
            if not len(nz):
                fields.append({})
                continue
            lo, hi = int(nz[0]), int(nz[-1]) + 1
            fields.append({"offset": lo, "vertices": [_num(v) for v in vec[lo:hi]]}
                          if lo else {"vertices": [_num(v) for v in vec[lo:hi]]})
        slot = rig.slots[d.slot].name
        out.setdefault(d.skin, {}).setdefault(slot, {})[d.key] = _stepped(frames, fields)
    return out


def _path_timelines(imp: SpineImport, values: dict, frames_of, four: bool) -> dict:
    """Each path constraint's animated values as stepped ``position``, ``spacing`` and
    ``mix`` timelines at the drawings' starts."""
    out: dict = {}
    for c in imp.skeleton.paths:
        setup = dict(zip(PATH_VALUES, path_setup(c)))
        tls: dict = {}
        for group, props in (("position", ("position",)), ("spacing", ("spacing",)),
                             ("mix", ("mixRotate", "mixX", "mixY"))):
            present = [p for p in props if Target("path", c.name, p) in values]
            if not present:
                continue
            frames = sorted(set().union(*(frames_of(Target("path", c.name, p), False)
                                          for p in present)))

            def at(p: str, f: int, c=c, setup=setup) -> float:
                v = values.get(Target("path", c.name, p))
                return float(v[f]) if v is not None else setup[p]

            if group == "mix":
                fields = [({"mixRotate": _num(at("mixRotate", f)), "mixX": _num(at("mixX", f)),
                            "mixY": _num(at("mixY", f))} if four else
                           {"rotateMix": _num(at("mixRotate", f)),
                            "translateMix": _num(at("mixX", f))}) for f in frames]
            else:
                fields = [{("value" if four else group): _num(at(group, f))} for f in frames]
            tls[group] = _stepped(frames, fields)
        if tls:
            out[c.name] = tls
    return out


def _sequence_timelines(imp: SpineImport, values: dict) -> list[tuple[str, str, str, list]]:
    """Each sequence timeline as ``hold`` keys of the frame the plan shows, where it changes."""
    rig = imp.rig
    out = []
    for q in rig.sequences:
        v = values.get(q.target)
        first = next((d for d in rig.drawables[q.slot] if d.frames and d.key == q.key), None)
        if v is None or first is None:
            continue
        count = len(first.frames)
        shown = np.array([q.index_at(float(t), count) for t in v])
        shown = np.where(shown < 0, first.seq_setup, np.minimum(shown, count - 1))
        keys = [{"time": spine_time(f), "mode": "hold", "index": int(shown[f])}
                for f in _changes(shown)]
        out.append((q.skin, rig.slots[q.slot].name, q.key, keys))
    return out


def export_spine(imp: SpineImport, plan: Plan, out: str | Path, *, name: str | None = None,
                 replace: bool = False) -> tuple[Path, str]:
    """Write `export_document` to ``out`` atomically; returns ``(path, animation name)``."""
    doc, new_name = export_document(imp, plan, name=name, replace=replace)
    out = Path(out)
    write_text(out, json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    return out, new_name
