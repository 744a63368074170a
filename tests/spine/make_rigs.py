"""Small synthetic Spine 4.2 skeletons, one per runtime feature, for the conformance tests.

`make_fixtures.py` calls `write_rigs` (``make spine-reference``); each skeleton
uses the loose images of ``tests/spine/images`` and is sampled by the Node.js
script with the official spine-core. What each one exercises:

``ik42.json``
    IK constraints: two-bone chains bending both ways, with softness, with a
    non-uniformly scaled parent (the runtime's ellipse branch), stretching
    (uniform and not); one-bone constraints with compress and stretch, under a
    reflected parent, with ``noRotationOrReflection`` and ``noScale``
    inheritance; a skin-required constraint (only in skin ``alt``); an IK
    timeline changing mix, softness, bend direction, compress and stretch.
``transform42.json``
    Transform constraints in all four modes (world/local x absolute/relative)
    with every offset and mixes below one, one reading a bone another
    constraint moved (update order), children of constrained bones; a
    transform timeline with Bezier curves and the per-key mix defaults.
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
SPINE = "4.2.35"

TIMES = [f / 24 for f in range(0, 49)] + [0.0123, 0.3, 0.777, 1.2345, 1.999, 2.5]


def _slot(name: str, bone: str, image: str) -> dict:
    return {"name": name, "bone": bone, "attachment": image}


_SIZES = {"leg": (56, 18), "arm_upper": (56, 18), "arm_lower": (56, 18), "hand": (22, 22),
          "star": (30, 24), "torso": (70, 110)}


def _region(image: str, **extra) -> dict:
    w, h = _SIZES[image]
    return {"width": w, "height": h, **extra}


def ik_doc() -> dict:
    bones = [
        {"name": "root"},
        {"name": "hip", "parent": "root", "y": 100},
        # two-bone, bend positive, softness
        {"name": "thigh_l", "parent": "hip", "x": -15, "rotation": -100, "length": 50},
        {"name": "shin_l", "parent": "thigh_l", "x": 50, "rotation": 15, "length": 48},
        {"name": "foot_l", "parent": "shin_l", "x": 48, "rotation": -5},
        {"name": "target_l", "parent": "root", "x": -30, "y": 25},
        # two-bone, bend negative, non-uniform parent scale (ellipse branch), child offset in y
        {"name": "thigh_r", "parent": "hip", "x": 15, "rotation": -80, "scaleX": 1.3,
         "scaleY": 0.8, "length": 50},
        {"name": "shin_r", "parent": "thigh_r", "x": 50, "y": 4, "rotation": -10, "length": 48},
        {"name": "target_r", "parent": "root", "x": 45, "y": 15},
        # two-bone with stretch (uniform), reflected child
        {"name": "tail_a", "parent": "hip", "x": -10, "y": 20, "rotation": 200, "length": 30},
        {"name": "tail_b", "parent": "tail_a", "x": 30, "rotation": 20, "scaleX": -1,
         "length": 30},
        {"name": "tail_target", "parent": "root", "x": -120, "y": 60},
        # one-bone: compress + stretch + uniform
        {"name": "arm", "parent": "hip", "y": 80, "rotation": 60, "length": 40},
        {"name": "hand", "parent": "arm", "x": 40},
        {"name": "arm_target", "parent": "root", "x": 60, "y": 150},
        # one-bone under a reflected parent
        {"name": "mirror", "parent": "hip", "x": 30, "y": 60, "scaleX": -1, "rotation": 20},
        {"name": "arm_m", "parent": "mirror", "x": 5, "rotation": 30, "length": 35},
        # one-bone with other inheritance modes
        {"name": "squash", "parent": "hip", "x": -30, "y": 60, "rotation": 30, "scaleX": 1.4,
         "scaleY": 0.6, "shearX": 10},
        {"name": "arm_nr", "parent": "squash", "x": 10, "inherit": "noRotationOrReflection",
         "rotation": 10, "length": 30},
        {"name": "arm_ns", "parent": "squash", "y": 10, "inherit": "noScale", "length": 30},
        {"name": "arm_ot", "parent": "squash", "y": -10, "inherit": "onlyTranslation",
         "length": 30},
        {"name": "look", "parent": "root", "x": -70, "y": 170},
        # skin-required
        {"name": "antenna", "parent": "hip", "y": 110, "rotation": 90, "length": 25},
        {"name": "antenna_target", "parent": "root", "x": 30, "y": 250, "skin": True},
    ]
    iks = [
        {"name": "leg_l", "order": 2, "bones": ["thigh_l", "shin_l"], "target": "target_l",
         "softness": 8},
        {"name": "leg_r", "order": 1, "bones": ["thigh_r", "shin_r"], "target": "target_r",
         "bendPositive": False, "mix": 0.9},
        {"name": "tail", "order": 0, "bones": ["tail_a", "tail_b"], "target": "tail_target",
         "stretch": True, "uniform": True},
        {"name": "reach", "order": 3, "bones": ["arm"], "target": "arm_target",
         "compress": True, "stretch": True, "uniform": True},
        {"name": "reach_m", "order": 4, "bones": ["arm_m"], "target": "arm_target",
         "stretch": True},
        {"name": "look_nr", "order": 5, "bones": ["arm_nr"], "target": "look", "mix": 0.7},
        {"name": "look_ns", "order": 6, "bones": ["arm_ns"], "target": "look", "stretch": True},
        {"name": "look_ot", "order": 7, "bones": ["arm_ot"], "target": "look", "compress": True},
        {"name": "antenna", "order": 8, "bones": ["antenna"], "target": "antenna_target",
         "skin": True},
    ]
    slots = [_slot("thigh_l", "thigh_l", "leg"), _slot("shin_l", "shin_l", "leg"),
             _slot("foot_l", "foot_l", "hand"), _slot("thigh_r", "thigh_r", "leg"),
             _slot("shin_r", "shin_r", "leg"), _slot("tail_a", "tail_a", "arm_upper"),
             _slot("tail_b", "tail_b", "arm_lower"), _slot("arm", "arm", "arm_upper"),
             _slot("hand", "hand", "hand"), _slot("arm_m", "arm_m", "arm_lower"),
             _slot("arm_nr", "arm_nr", "arm_upper"), _slot("arm_ns", "arm_ns", "arm_lower"),
             _slot("arm_ot", "arm_ot", "arm_upper"), _slot("antenna", "antenna", "star")]
    default = {s["name"]: {s["attachment"]: _region(s["attachment"], x=20 if s["attachment"] in
                                                     ("leg", "arm_upper", "arm_lower") else 0)}
               for s in slots}
    skins = [{"name": "default", "attachments": default},
             {"name": "alt", "bones": ["antenna_target"], "ik": ["antenna"], "attachments": {}}]
    curve = [0.25, 0, 0.75, 1]

    def eased(t0, v0, t1, v1):
        return [t0 + curve[0] * (t1 - t0), v0, t0 + curve[2] * (t1 - t0), v1]

    anim = {
        "bones": {
            "target_l": {"translate": [{"x": 0, "y": 0, "curve": eased(0, 0, 1, 40) +
                                        eased(0, 0, 1, 30)},
                                       {"time": 1, "x": 40, "y": 30},
                                       {"time": 2, "x": -10, "y": 60}]},
            "target_r": {"translate": [{"x": 0, "y": 0}, {"time": 1, "x": -30, "y": 45},
                                       {"time": 2, "x": 20, "y": 0}]},
            "tail_target": {"translate": [{"x": 0, "y": 0}, {"time": 1, "x": 90, "y": -20},
                                          {"time": 2, "x": -40, "y": 10}]},
            "arm_target": {"translate": [{"x": 0, "y": 0}, {"time": 0.75, "x": -45, "y": -60},
                                         {"time": 1.5, "x": 40, "y": 30}, {"time": 2}]},
            "look": {"translate": [{"x": 0, "y": 0}, {"time": 2, "x": 120, "y": -90}]},
            "hip": {"rotate": [{"value": 0}, {"time": 1, "value": 12}, {"time": 2, "value": 0}],
                    "scale": [{"x": 1, "y": 1}, {"time": 1, "x": 1.1, "y": 0.9},
                              {"time": 2, "x": 1, "y": 1}]},
            "squash": {"rotate": [{"value": 0}, {"time": 2, "value": -40}]},
            "arm": {"rotate": [{"value": 0}, {"time": 2, "value": 50}]},
        },
        "ik": {
            "leg_l": [{"mix": 1, "softness": 8, "curve": eased(0, 1, 0.5, 0.4) +
                       eased(0, 8, 0.5, 30)},
                      {"time": 0.5, "mix": 0.4, "softness": 30},
                      {"time": 1, "mix": 1, "softness": 0, "bendPositive": False},
                      {"time": 1.5, "mix": 1, "softness": 0, "curve": "stepped"},
                      {"time": 1.75, "mix": 0.6}],
            "reach": [{"compress": True, "stretch": True},
                      {"time": 0.5, "mix": 0.8, "compress": False, "stretch": True},
                      {"time": 1.25, "mix": 1, "compress": True, "stretch": False}],
            "leg_r": [{"time": 0.25, "mix": 0.9, "bendPositive": False},
                      {"time": 1.25, "mix": 0.2, "bendPositive": True}],
        },
    }
    return {"skeleton": {"hash": "ik42", "spine": SPINE, "images": "./images/"},
            "bones": bones, "slots": slots, "ik": iks, "skins": skins,
            "animations": {"move": anim}}


def transform_doc() -> dict:
    bones = [
        {"name": "root"},
        {"name": "body", "parent": "root", "y": 100, "rotation": 5},
        {"name": "target", "parent": "body", "x": 10, "y": 80, "rotation": 30, "scaleX": 1.5,
         "scaleY": 0.7, "shearY": 10, "length": 30},
        {"name": "mirror", "parent": "root", "x": -60, "y": 150, "scaleX": -1.2, "rotation": 15},
        {"name": "mtarget", "parent": "mirror", "x": 10, "rotation": 20, "length": 30},
    ]
    kinds = [("aw", False, False), ("rw", False, True), ("al", True, False), ("rl", True, True)]
    tcs = []
    order = 0
    for k, (name, local, relative) in enumerate(kinds):
        bones.append({"name": f"{name}_parent", "parent": "body", "x": -80 + 50 * k, "y": 20,
                      "rotation": 20 * k - 10, "scaleX": 1.1, "shearX": 5})
        bones.append({"name": name, "parent": f"{name}_parent", "x": 10, "rotation": -15,
                      "scaleX": 0.9, "scaleY": 1.2, "shearY": -8, "length": 40})
        bones.append({"name": f"{name}_child", "parent": name, "x": 40, "rotation": 25,
                      "length": 30})
        tcs.append({"name": name, "order": order, "bones": [name], "target": "target",
                    "local": local, "relative": relative, "rotation": 12, "x": 5, "y": -7,
                    "scaleX": 0.2, "scaleY": -0.1, "shearY": 6, "mixRotate": 0.8,
                    "mixX": 0.6, "mixY": 0.4, "mixScaleX": 0.7, "mixScaleY": 0.5,
                    "mixShearY": 1 if name == "rl" else 0.9})  # rl: see its timeline
        order += 1
        # the same under a reflected target
        bones.append({"name": f"{name}_m", "parent": "body", "x": -80 + 50 * k, "y": -30,
                      "rotation": 10, "length": 30})
        tcs.append({"name": f"{name}_m", "order": order, "bones": [f"{name}_m"],
                    "target": "mtarget", "local": local, "relative": relative,
                    "rotation": -20, "shearY": 4, "mixScaleX": 0.5})
        order += 1
    # a chain: "follow" copies "aw" after the "aw" constraint moved it (update order)
    bones.append({"name": "follow", "parent": "root", "x": 100, "y": 40, "length": 20})
    tcs.append({"name": "follow", "order": order, "bones": ["follow"], "target": "aw",
                "mixScaleX": 0, "mixShearY": 0, "mixRotate": 1, "mixX": 0.5})
    slots = [_slot(b["name"], b["name"], "arm_upper" if "child" not in b["name"] else "hand")
             for b in bones if b["name"] not in ("root", "body") and "parent" not in b["name"]]
    default = {s["name"]: {s["attachment"]: _region(s["attachment"], x=15)} for s in slots}
    anim = {
        "bones": {
            "target": {"rotate": [{"value": 0}, {"time": 1, "value": 90},
                                  {"time": 2, "value": -30}],
                       "translate": [{"x": 0, "y": 0}, {"time": 2, "x": 40, "y": -20}],
                       "scale": [{"x": 1, "y": 1}, {"time": 1, "x": 0.6, "y": 1.3},
                                 {"time": 2, "x": 1, "y": 1}]},
            "mtarget": {"rotate": [{"value": 0}, {"time": 2, "value": 200}]},
            "aw_parent": {"rotate": [{"value": 0}, {"time": 2, "value": -60}]},
            "rl": {"rotate": [{"value": 0}, {"time": 2, "value": 45}]},
        },
        "transform": {
            "aw": [{"mixRotate": 0.8, "mixX": 0.6, "mixY": 0.4, "mixScaleX": 0.7,
                    "mixScaleY": 0.5, "mixShearY": 0.9,
                    "curve": [0.25, 0.8, 0.75, 0.1] + [0.25, 0.6, 0.75, 1] * 4 + [0.25, 0.9, 0.75, 0.9]},
                   {"time": 1, "mixRotate": 0.1, "mixX": 1, "mixScaleX": 0.2, "mixShearY": 0.9},
                   {"time": 2, "mixRotate": 1, "mixX": 0, "mixY": 0, "mixScaleX": 0,
                    "mixScaleY": 0, "mixShearY": 0.9}],
            # mixShearY stays the first key's: spine-ts 4.2 reads every later key's mixShearY
            # as the first one's (its JSON reader; spine-libgdx and binary files read each key)
            "rl": [{"time": 0.5}, {"time": 1.5, "mixRotate": 0.5, "mixX": 0.2, "mixY": 0.9,
                                   "mixScaleX": 0.3, "mixScaleY": 0.6}],
        },
    }
    return {"skeleton": {"hash": "tc42", "spine": SPINE, "images": "./images/"},
            "bones": bones, "slots": slots, "transform": tcs,
            "skins": [{"name": "default", "attachments": default}],
            "animations": {"move": anim}}


RIGS = {"ik42": ik_doc, "transform42": transform_doc}

CASES = [
    {"name": "ik42", "skeleton": "ik42.json", "runtime": "4.2", "images": "images",
     "samples": [{"skin": None, "animation": "move", "times": TIMES},
                 {"skin": "alt", "animation": "move", "times": TIMES[:49:4]}]},
    {"name": "transform42", "skeleton": "transform42.json", "runtime": "4.2", "images": "images",
     "samples": [{"skin": None, "animation": "move", "times": TIMES}]},
]
#: Sakuga exports of these rigs that the runtime plays back (no roles)
EXPORTS = [
    {"name": "ik42_sakuga", "source": "ik42.json", "runtime": "4.2", "images": "images",
     "animation": "move", "koma": 2, "spacing": "both", "roles": False},
    {"name": "transform42_sakuga", "source": "transform42.json", "runtime": "4.2",
     "images": "images", "animation": "move", "koma": 3, "spacing": "tame", "roles": False},
]




def _weighted_strip(bone_a: int, bone_b: int) -> tuple[list, list, list]:
    """UVs, weighted vertices and triangles of a 56 x 18 strip of 2 x 4 vertices over two
    28-long bones, each vertex weighted between them by how far along it is."""
    uvs: list = []
    vertices: list = []
    triangles: list = []
    for i in range(4):
        for j in range(2):
            uvs += [i / 3, j]
            x, y = 56 * i / 3, 9 - 18 * j
            wb = i / 3
            vertices += [2, bone_a, x, y, 1 - wb, bone_b, x - 28, y, wb]
    for i in range(3):
        a = 2 * i
        triangles += [a, a + 2, a + 1, a + 1, a + 2, a + 3]
    return uvs, vertices, triangles


def mesh_doc() -> dict:
    """Meshes: unweighted (a 3 x 3 grid over ``torso``), weighted over two bones (a strip over
    ``arm_upper``), a linked mesh following its parent's deform, deform timelines (offset,
    Bezier, stepped) on both kinds."""
    bones = [{"name": "root"},
             {"name": "body", "parent": "root", "y": 80, "rotation": 10, "scaleX": 1.1},
             {"name": "arm_a", "parent": "body", "x": 30, "y": 40, "rotation": 20, "length": 28},
             {"name": "arm_b", "parent": "arm_a", "x": 28, "rotation": -10, "length": 28},
             {"name": "copy", "parent": "root", "x": -90, "y": 60, "rotation": -15}]
    grid_uv, grid_v = [], []
    for j in range(3):
        for i in range(3):
            grid_uv += [i / 2, j / 2]
            grid_v += [-35 + 35 * i, 55 - 55 * j]
    grid_tris = []
    for j in range(2):
        for i in range(2):
            a = j * 3 + i
            grid_tris += [a, a + 1, a + 3, a + 1, a + 4, a + 3]
    # a strip of 2 x 4 vertices along the arm, weighted between arm_a and arm_b
    strip_uv, strip_v, strip_tris = _weighted_strip(2, 3)
    attachments = {
        "body": {"torso": {"type": "mesh", "uvs": grid_uv, "triangles": grid_tris,
                           "vertices": grid_v, "hull": 8, "width": 70, "height": 110}},
        "arm": {"arm_upper": {"type": "mesh", "uvs": strip_uv, "triangles": strip_tris,
                              "vertices": strip_v, "hull": 8, "width": 56, "height": 18,
                              "color": "ffe0c0ff"}},
        "copy": {"torso": {"type": "linkedmesh", "parent": "torso", "skin": "default",
                           "path": "torso_alt", "width": 70, "height": 110}},
    }
    slots = [{"name": "body", "bone": "body", "attachment": "torso"},
             {"name": "arm", "bone": "arm_a", "attachment": "arm_upper"},
             {"name": "copy", "bone": "copy", "attachment": "torso"}]
    # the linked mesh's slot needs its parent in the same slot: give "copy" its own parent
    attachments["copy"] = {"torso": {"type": "mesh", "uvs": grid_uv, "triangles": grid_tris,
                                     "vertices": grid_v, "hull": 8},
                           "torso_link": {"type": "linkedmesh", "parent": "torso",
                                          "path": "torso_alt", "width": 70, "height": 110}}
    slots[2]["attachment"] = "torso_link"
    anim = {
        "bones": {"arm_a": {"rotate": [{"value": 0}, {"time": 1, "value": 40},
                                       {"time": 2, "value": 0}]},
                  "arm_b": {"rotate": [{"value": 0}, {"time": 1, "value": -50},
                                       {"time": 2, "value": 0}]},
                  "body": {"rotate": [{"value": 0}, {"time": 2, "value": 30}]}},
        "attachments": {"default": {
            "body": {"torso": {"deform": [
                {"time": 0.25, "curve": [0.5, 0, 0.75, 1]},
                {"time": 1, "offset": 8, "vertices": [12, 8, -6, 10, 0, 0, 15, -5]},
                {"time": 1.5, "offset": 2, "vertices": [5, 5], "curve": "stepped"},
                {"time": 1.75}]}},
            "arm": {"arm_upper": {"deform": [
                {}, {"time": 1, "offset": 4, "vertices": [3, 4, 0, 0, -2, 6, 0, 0, 5, 5]},
                {"time": 2}]}},
            "copy": {"torso": {"deform": [
                {}, {"time": 1, "vertices": [10, 0, 0, 10, -10, 0]}, {"time": 2}]}},
        }},
    }
    return {"skeleton": {"hash": "mesh42", "spine": SPINE, "images": "./images/"},
            "bones": bones, "slots": slots,
            "skins": [{"name": "default", "attachments": attachments}],
            "animations": {"move": anim}}


RIGS["mesh42"] = mesh_doc
CASES.append({"name": "mesh42", "skeleton": "mesh42.json", "runtime": "4.2", "images": "images",
              "samples": [{"skin": None, "animation": "move", "times": TIMES}]})
EXPORTS.append({"name": "mesh42_sakuga", "source": "mesh42.json", "runtime": "4.2",
                "images": "images", "animation": "move", "koma": 2, "spacing": "both",
                "roles": False, "meshes": True})


def clip_doc() -> dict:
    """Clipping: a pentagon on a turning bone clips a region and a mesh up to its end slot;
    the slot after the end is not clipped; a deform timeline moves one corner. The last slot
    has a two-colour tint with an rgba2 timeline."""
    bones = [{"name": "root"},
             {"name": "body", "parent": "root", "y": 60},
             {"name": "window", "parent": "body", "x": 10, "y": 10, "rotation": 15}]
    pent = []
    for k in range(5):
        import math
        a = math.pi / 2 + 2 * math.pi * k / 5
        pent += [round(40 * math.cos(a), 3), round(40 * math.sin(a), 3)]
    quad_uv = [0, 0, 1, 0, 1, 1, 0, 1]
    quad_v = [-28, 9, 28, 9, 28, -9, -28, -9]
    slots = [{"name": "clip", "bone": "window", "attachment": "clip"},
             {"name": "torso", "bone": "body", "attachment": "torso"},
             {"name": "arm", "bone": "body", "attachment": "arm_upper"},
             {"name": "hand", "bone": "body", "attachment": "hand", "color": "ffe0c0ff",
              "dark": "203060"}]
    attachments = {
        "clip": {"clip": {"type": "clipping", "end": "arm", "vertexCount": 5, "vertices": pent}},
        "torso": {"torso": _region("torso")},
        "arm": {"arm_upper": {"type": "mesh", "uvs": quad_uv, "triangles": [0, 1, 2, 0, 2, 3],
                              "vertices": quad_v, "hull": 4}},
        "hand": {"hand": _region("hand", x=30, y=30)},
    }
    anim = {"bones": {"window": {"rotate": [{"value": 0}, {"time": 2, "value": 120}],
                                 "translate": [{"x": 0, "y": 0}, {"time": 1, "x": 25, "y": -10},
                                               {"time": 2, "x": 0, "y": 0}]}},
            "slots": {"hand": {"rgba2": [
                {"light": "ffffffff", "dark": "000000",
                 "curve": [0.5, 1, 1.5, 0.2] * 4 + [0.5, 0, 1.5, 0.9] * 3},
                {"time": 1, "light": "80ff80c0", "dark": "c02040"},
                {"time": 2, "light": "ffe0c0ff", "dark": "203060"}]}},
            "attachments": {"default": {"clip": {"clip": {"deform": [
                {}, {"time": 1, "offset": 2, "vertices": [15, 10]}, {"time": 2}]}}}}}
    return {"skeleton": {"hash": "clip42", "spine": SPINE, "images": "./images/"},
            "bones": bones, "slots": slots,
            "skins": [{"name": "default", "attachments": attachments}],
            "animations": {"move": anim}}


RIGS["clip42"] = clip_doc
CASES.append({"name": "clip42", "skeleton": "clip42.json", "runtime": "4.2", "images": "images",
              "samples": [{"skin": None, "animation": "move", "times": TIMES}]})
EXPORTS.append({"name": "clip42_sakuga", "source": "clip42.json", "runtime": "4.2",
                "images": "images", "animation": "move", "koma": 3, "spacing": "even",
                "roles": False, "meshes": True})


def sequence_doc() -> dict:
    """Image sequences: a region (frames ``seq1..seq3`` of different sizes) and a mesh
    (``seq01..seq03``, two digits, setup frame 1) with sequence timelines in every mode."""
    bones = [{"name": "root"}, {"name": "flag", "parent": "root", "y": 40, "rotation": 10}]
    slots = [{"name": "flag", "bone": "flag", "attachment": "seq"},
             {"name": "cloth", "bone": "flag", "attachment": "cloth"}]
    attachments = {
        "flag": {"seq": {"width": 30, "height": 24, "x": 5, "sequence": {"count": 3}}},
        "cloth": {"cloth": {"type": "mesh", "path": "seq", "uvs": [0, 0, 1, 0, 1, 1, 0, 1],
                            "triangles": [0, 1, 2, 0, 2, 3],
                            "vertices": [-20, 30, 20, 30, 20, 5, -20, 5], "hull": 4,
                            "sequence": {"count": 3, "start": 1, "digits": 2, "setup": 1}}},
    }
    modes = ["once", "loop", "pingpong", "onceReverse", "loopReverse", "pingpongReverse"]
    flag_keys = [{"time": 0.1, "mode": "loop", "delay": 0.1}]
    for k, mode in enumerate(modes[1:], start=1):
        flag_keys.append({"time": 0.3 * k + 0.1, "mode": mode, "index": k % 3})
    flag_keys.append({"time": 1.9, "mode": "hold", "index": 2})
    anim = {"attachments": {"default": {
        "flag": {"seq": {"sequence": flag_keys}},
        "cloth": {"cloth": {"sequence": [{"time": 0.5, "mode": "pingpong", "delay": 0.0833},
                                         {"time": 1.5, "mode": "once", "index": 1}]}}}},
        "bones": {"flag": {"rotate": [{"value": 0}, {"time": 2, "value": 30}]}}}
    return {"skeleton": {"hash": "seq42", "spine": SPINE, "images": "./images/"},
            "bones": bones, "slots": slots,
            "skins": [{"name": "default", "attachments": attachments}],
            "animations": {"move": anim}}


#: sequence frames: copies of parts of different sizes
SEQUENCE_IMAGES = {"seq1": "hand", "seq2": "star", "seq3": "eye_open", "seq01": "leg",
                   "seq02": "arm_upper", "seq03": "torso"}

RIGS["seq42"] = sequence_doc
CASES.append({"name": "seq42", "skeleton": "seq42.json", "runtime": "4.2", "images": "images",
              "samples": [{"skin": None, "animation": "move", "times": TIMES}]})


def write_rigs() -> None:
    import shutil
    for frame, source in SEQUENCE_IMAGES.items():
        shutil.copy(HERE / "images" / f"{source}.png", HERE / "images" / f"{frame}.png")
    for name, make in RIGS.items():
        (HERE / f"{name}.json").write_text(json.dumps(make(), indent=1) + "\n")
EXPORTS.append({"name": "seq42_sakuga", "source": "seq42.json", "runtime": "4.2",
                "images": "images", "animation": "move", "koma": 2, "spacing": "both",
                "roles": False, "meshes": True})


def path_parts(bones: list[dict], chains: str) -> tuple[list[dict], dict]:
    """The slots and path attachments of `path_doc` (also `make_versions.path37_doc`): an open
    constant-speed path ``track`` on bone ``base``, a closed weighted variable-speed path
    ``ring`` over ``ring`` and ``ring2``, and a slot per bone of the ``chains``."""
    open_path = {"type": "path", "vertexCount": 9, "lengths": [80.0, 160.0, 250.0],
                 "vertices": [-40, 0, -20, 0, 0, 10, 20, 20, 40, 60, 60, 70, 80, 80, 100, 60,
                              130, 40]}
    ring = []
    for k in range(6):  # a closed path over two bones (weighted), 2 curves
        import math
        a = 2 * math.pi * k / 6
        x, y = round(40 * math.cos(a), 3), round(30 * math.sin(a), 3)
        ring += [2, 2, x, y, 0.6, 3, x - 30, y, 0.4]
    slots = [{"name": "track", "bone": "base", "attachment": "track"},
             {"name": "ring", "bone": "ring", "attachment": "ring"}]
    slots += [{"name": b["name"], "bone": b["name"], "attachment": "arm_upper"}
              for b in bones if b["name"][0] in chains and len(b["name"]) == 2]
    attachments = {"track": {"track": {**open_path, "constantSpeed": True}},
                   "ring": {"ring": {"type": "path", "vertexCount": 6, "closed": True,
                                     "constantSpeed": False, "lengths": [95.0, 190.0],
                                     "vertices": ring}}}
    return slots, attachments


def path_doc() -> dict:
    """Path constraints: a chain along an open constant-speed path (tangent, percent
    position, length spacing), a chain along a closed, weighted, variable-speed path
    (chainScale, proportional), one-bone chains in the fixed/percent/chain modes; path
    timelines for position, spacing and mix."""
    bones = [{"name": "root"}, {"name": "base", "parent": "root", "y": 20, "rotation": 5},
             {"name": "ring", "parent": "root", "x": 120, "y": 80, "rotation": 20},
             {"name": "ring2", "parent": "ring", "x": 30, "rotation": 10}]
    for chain, n in (("a", 4), ("b", 3), ("c", 2), ("d", 2)):
        parent = "root"
        for k in range(n):
            bones.append({"name": f"{chain}{k}", "parent": parent, "x": 0 if k == 0 else 25,
                          "length": 25 if k < n - 1 else 0 if chain == "a" else 20})
            parent = f"{chain}{k}"
    slots, attachments = path_parts(bones, "abcd")
    for s in slots[2:]:
        attachments[s["name"]] = {"arm_upper": _region("arm_upper", x=12, scaleX=0.5)}
    paths = [
        {"name": "pa", "order": 0, "bones": ["a0", "a1", "a2", "a3"], "target": "track",
         "position": 0.1, "spacing": 2, "mixRotate": 0.9},
        {"name": "pb", "order": 1, "bones": ["b0", "b1", "b2"], "target": "ring",
         "spacingMode": "proportional", "rotateMode": "chainScale", "spacing": 0.8,
         "rotation": 15},
        {"name": "pc", "order": 2, "bones": ["c0", "c1"], "target": "track",
         "positionMode": "fixed", "spacingMode": "fixed", "rotateMode": "chain",
         "position": 30, "spacing": 40, "mixX": 0.7},
        {"name": "pd", "order": 3, "bones": ["d0", "d1"], "target": "ring",
         "spacingMode": "percent", "rotateMode": "tangent", "position": 0.9, "spacing": 0.3},
    ]
    anim = {"bones": {"base": {"rotate": [{"value": 0}, {"time": 2, "value": 25}]},
                      "ring2": {"rotate": [{"value": 0}, {"time": 1, "value": 40},
                                           {"time": 2, "value": 0}]}},
            "path": {"pa": {"position": [{"value": 0.1}, {"time": 2, "value": 1.2}],
                            "spacing": [{"value": 2}, {"time": 1, "value": 10}, {"time": 2}],
                            "mix": [{"mixRotate": 0.9}, {"time": 1, "mixRotate": 0.3,
                                                         "mixX": 0.5}, {"time": 2}]},
                     "pd": {"position": [{"time": 0.5, "value": 0.9},
                                         {"time": 1.5, "value": -0.4}]}}}
    return {"skeleton": {"hash": "path42", "spine": SPINE, "images": "./images/"},
            "bones": bones, "slots": slots, "path": paths,
            "skins": [{"name": "default", "attachments": attachments}],
            "animations": {"move": anim}}


RIGS["path42"] = path_doc
CASES.append({"name": "path42", "skeleton": "path42.json", "runtime": "4.2", "images": "images",
              "samples": [{"skin": None, "animation": "move", "times": TIMES}]})
EXPORTS.append({"name": "path42_sakuga", "source": "path42.json", "runtime": "4.2",
                "images": "images", "animation": "move", "koma": 2, "spacing": "both",
                "roles": False})


def physics_doc() -> dict:
    """Physics constraints: a hair chain of four bones turning (one also shearing) with
    inertia/strength/damping/mass timelines and a global wind timeline; a weight moving in x
    and y under gravity with a low limit and reset keys (its own and every constraint's); a
    tail turning and stretching in wind at 30 fps with a mix timeline; a skin-required
    constraint (skin ``alt``); a transform constraint reading a physics bone (update order);
    a weighted mesh over two hair bones; the skeleton's referenceScale."""
    bones = [{"name": "root"},
             {"name": "body", "parent": "root", "y": 90, "rotation": 5, "length": 40}]
    parent = "body"
    for k in range(4):
        bones.append({"name": f"hair{k}", "parent": parent, "x": 40 if k == 0 else 28,
                      "rotation": 150 if k == 0 else -8, "length": 28})
        parent = f"hair{k}"
    bones += [{"name": "bob", "parent": "body", "x": 20, "y": -20, "rotation": -90,
               "length": 30},
              {"name": "tail", "parent": "body", "x": -10, "y": 10, "rotation": 200,
               "scaleY": 0.9, "length": 45},
              {"name": "tail_tip", "parent": "tail", "x": 45, "rotation": 15, "length": 20},
              {"name": "antenna", "parent": "body", "x": 30, "y": 30, "rotation": 80,
               "length": 25},
              {"name": "ornament", "parent": "root", "x": 50, "y": 150}]
    physics = [
        {"name": "hair0", "order": 0, "bone": "hair0", "rotate": 1, "inertia": 0.6,
         "strength": 140, "damping": 0.9, "windGlobal": True},
        {"name": "hair1", "order": 1, "bone": "hair1", "rotate": 0.5, "shearX": 0.5,
         "inertia": 0.7, "strength": 120, "damping": 0.85, "mass": 1.5, "windGlobal": True},
        {"name": "hair2", "order": 2, "bone": "hair2", "rotate": 1, "strength": 90,
         "damping": 0.8, "windGlobal": True, "mixGlobal": True},
        {"name": "hair3", "order": 3, "bone": "hair3", "rotate": 1, "strength": 70,
         "damping": 0.8, "mass": 0.8},
        {"name": "bob", "order": 4, "bone": "bob", "x": 1, "y": 0.8, "limit": 600,
         "inertia": 0.8, "strength": 60, "damping": 0.7, "gravity": 40, "gravityGlobal": True},
        {"name": "tail", "order": 6, "bone": "tail", "rotate": 0.8, "scaleX": 1, "fps": 30,
         "wind": 25, "gravity": 15, "strength": 80, "damping": 0.75, "mix": 0.9},
        {"name": "antenna", "order": 7, "bone": "antenna", "rotate": 1, "x": 0.5,
         "skin": True, "strength": 50},
    ]
    transforms = [{"name": "follow", "order": 5, "bones": ["ornament"], "target": "hair3",
                   "mixRotate": 0.5, "mixX": 0.3, "mixScaleX": 0, "mixShearY": 0}]
    strip_uv, strip_v, strip_tris = _weighted_strip(3, 4)  # over hair1 and hair2
    slots = [_slot("body", "body", "torso"), _slot("hair0", "hair0", "arm_upper"),
             _slot("strip", "hair1", "arm_lower"), _slot("hair3", "hair3", "hand"),
             _slot("bob", "bob", "hand"), _slot("tail", "tail", "leg"),
             _slot("tail_tip", "tail_tip", "star"), _slot("antenna", "antenna", "arm_lower"),
             _slot("ornament", "ornament", "star")]
    attachments = {
        "body": {"torso": _region("torso", x=10, rotation=-90)},
        "hair0": {"arm_upper": _region("arm_upper", x=14)},
        "strip": {"arm_lower": {"type": "mesh", "uvs": strip_uv, "triangles": strip_tris,
                                "vertices": strip_v, "hull": 8, "width": 56, "height": 18}},
        "hair3": {"hand": _region("hand", x=11)},
        "bob": {"hand": _region("hand", x=15)},
        "tail": {"leg": _region("leg", x=22)},
        "tail_tip": {"star": _region("star", x=10)},
        "antenna": {"arm_lower": _region("arm_lower", x=12, scaleX=0.5)},
        "ornament": {"star": _region("star")},
    }
    anim = {
        "bones": {
            "body": {"translate": [{"x": 0, "y": 0}, {"time": 0.5, "x": 60, "y": 10},
                                   {"time": 1, "x": -40, "y": -5},
                                   {"time": 1.5, "x": 30, "y": 40, "curve": "stepped"},
                                   {"time": 1.75, "x": -20, "y": 0}, {"time": 2}],
                     "rotate": [{"value": 0}, {"time": 0.75, "value": 25},
                                {"time": 1.5, "value": -20}, {"time": 2, "value": 0}]},
            "tail": {"rotate": [{"value": 0}, {"time": 1, "value": -30}, {"time": 2}]},
        },
        "physics": {
            "hair0": {"inertia": [{"value": 0.6}, {"time": 1, "value": 0.2},
                                  {"time": 2, "value": 0.9}]},
            "hair1": {"strength": [{"value": 120, "curve": [0.25, 120, 0.75, 40]},
                                   {"time": 1, "value": 40}],
                      "damping": [{"time": 0.5, "value": 0.85}, {"time": 1.5, "value": 0.6}]},
            "hair3": {"mass": [{"value": 0.8}, {"time": 1, "value": 3}]},
            "bob": {"reset": [{"time": 1}]},
            "tail": {"mix": [{"value": 0.9}, {"time": 0.75, "value": 0.3},
                             {"time": 1.25, "value": 1}]},
            "": {"wind": [{"value": 0}, {"time": 1, "value": 60, "curve": [1.25, 60, 1.75, 0]},
                          {"time": 2, "value": 0}],
                 "mix": [{"time": 0.5, "value": 1}, {"time": 1, "value": 0.5},
                         {"time": 1.5, "value": 1}],
                 "gravity": [{"time": 0.25, "value": 40}, {"time": 1.25, "value": -20}],
                 "reset": [{"time": 1.5}]},
        },
    }
    skins = [{"name": "default", "attachments": attachments},
             {"name": "alt", "physics": ["antenna"], "attachments": {}}]
    return {"skeleton": {"hash": "physics42", "spine": SPINE, "images": "./images/",
                         "referenceScale": 80},
            "bones": bones, "slots": slots, "transform": transforms, "physics": physics,
            "skins": skins, "animations": {"move": anim}}


RIGS["physics42"] = physics_doc
#: physics cases are played as a runtime plays them: frame after frame at 24 fps
PLAYED = [f / 24 for f in range(0, 49)] + [0.0123, 0.3, 0.777, 1.2345, 1.999]  # within the animation
CASES.append({"name": "physics42", "skeleton": "physics42.json", "runtime": "4.2",
              "images": "images", "play": True,
              "samples": [{"skin": None, "animation": "move", "times": PLAYED},
                          {"skin": "alt", "animation": "move", "times": PLAYED}]})
EXPORTS.append({"name": "physics42_sakuga", "source": "physics42.json", "runtime": "4.2",
                "images": "images", "animation": "move", "koma": 2, "spacing": "both",
                "roles": False, "meshes": True, "play": True})


def face_doc() -> dict:
    """Mouth and eyes drawn as image sequences (the roles of `--mouth-slot` / `--eye-slots`
    on sequences): a region mouth ``mouthseq1..3`` (closed, mid, open), a region left eye
    and a mesh right eye ``eyeseq0..2`` (closed, half, open; setup frame 2), with sequence
    timelines that talk and blink, and a nodding head."""
    bones = [{"name": "root"}, {"name": "head", "parent": "root", "y": 60}]
    slots = [{"name": "head", "bone": "head", "attachment": "head"},
             {"name": "mouth", "bone": "head", "attachment": "mouth"},
             {"name": "eye_l", "bone": "head", "attachment": "eye"},
             {"name": "eye_r", "bone": "head", "attachment": "eye"}]
    eye_seq = {"count": 3, "start": 0, "setup": 2}
    attachments = {
        "head": {"head": {"width": 90, "height": 90}},
        "mouth": {"mouth": {"path": "mouthseq", "y": -20, "width": 24, "height": 20,
                            "sequence": {"count": 3}}},
        "eye_l": {"eye": {"path": "eyeseq", "x": -18, "y": 8, "width": 20, "height": 16,
                          "sequence": eye_seq}},
        "eye_r": {"eye": {"type": "mesh", "path": "eyeseq", "uvs": [1, 1, 0, 1, 0, 0, 1, 0],
                          "triangles": [0, 1, 2, 0, 2, 3], "hull": 4,
                          "vertices": [28, 0, 8, 0, 8, 16, 28, 16], "width": 20, "height": 16,
                          "sequence": eye_seq}},
    }
    talk = [(0.25, 2), (0.375, 1), (0.5, 2), (0.625, 0), (0.75, 2), (0.875, 1), (1.0, 0)]
    blink = [(1.25, 1), (1.3333, 0), (1.4167, 1), (1.5, 2)]
    anim = {"bones": {"head": {"rotate": [{"value": 0}, {"time": 1, "value": 8},
                                          {"time": 2, "value": 0}]}},
            "attachments": {"default": {
                "mouth": {"mouth": {"sequence": [{"time": t, "mode": "hold", "index": i}
                                                 for t, i in talk]}},
                "eye_l": {"eye": {"sequence": [{"time": t, "mode": "hold", "index": i}
                                               for t, i in blink]}},
                "eye_r": {"eye": {"sequence": [{"time": t, "mode": "hold", "index": i}
                                               for t, i in blink]}}}}}
    return {"skeleton": {"hash": "face42", "spine": SPINE, "images": "./images/"},
            "bones": bones, "slots": slots,
            "skins": [{"name": "default", "attachments": attachments}],
            "animations": {"talk": anim}}


RIGS["face42"] = face_doc
SEQUENCE_IMAGES.update({"mouthseq1": "mouth_closed", "mouthseq2": "mouth_mid",
                        "mouthseq3": "mouth_open", "eyeseq0": "eye_closed", "eyeseq1": "eye_half",
                        "eyeseq2": "eye_open"})


def mask_doc() -> dict:
    """`face_doc`'s face with attachment timelines on its sequence-role slots (what
    `--mouth-frames` / `--eye-frames` must keep): the mouth swaps to another attachment
    (``shout``, a plain region) from 1.0 s to 1.25 s while its sequence timeline talks on,
    the eyes are hidden (``null``) from 0.5 s to 0.75 s; the head's nod ends at 1 s and is
    held to the last key at frame 49 (2.0417 s: an end that float32 keeps only when rounded
    up, and a last drawing the sakuga plan holds)."""
    doc = face_doc()
    doc["skeleton"]["hash"] = "mask42"
    doc["skins"][0]["attachments"]["mouth"]["shout"] = {"path": "mouth_open", "y": -24,
                                                        "width": 30, "height": 26}
    end = 49 / 24
    anim = doc["animations"]["talk"]
    anim["bones"]["head"]["rotate"] = [{"value": 0}, {"time": 1, "value": 8},
                                       {"time": end, "value": 8}]
    anim["attachments"]["default"]["mouth"]["mouth"]["sequence"] += [
        {"time": 1.125, "mode": "hold", "index": 2}, {"time": 1.375, "mode": "hold", "index": 1}]
    anim["slots"] = {"mouth": {"attachment": [{"time": 1.0, "name": "shout"},
                                              {"time": 1.25, "name": "mouth"}]}}
    for eye in ("eye_l", "eye_r"):
        anim["slots"][eye] = {"attachment": [{"time": 0.5, "name": None},
                                             {"time": 0.75, "name": "eye"}]}
    return doc


RIGS["mask42"] = mask_doc
CASES.append({"name": "mask42", "skeleton": "mask42.json", "runtime": "4.2", "images": "images",
              "samples": [{"skin": None, "animation": "talk", "times": TIMES}]})
EXPORTS.append({"name": "mask42_sakuga", "source": "mask42.json", "runtime": "4.2",
                "images": "images", "animation": "talk", "koma": 3, "spacing": "both",
                "mouth_frames": [0, 1, 2], "meshes": True})


def fold_doc() -> dict:
    """A mesh folding over itself (the crack test of issue 25, `tests/test_spine_pixels.py`):
    a strip of five quads over ``hair`` (a half disc, its top corners transparent) whose
    right part a deform timeline folds back over the left, so its triangles turn over
    (the other winding) and their transparent texels lie over the left part's opaque
    ones, drawn after them; the bone turns meanwhile, so no edge stays level."""
    uvs: list = []
    vertices: list = []
    for j in range(2):
        for i in range(6):
            uvs += [i / 5, j]
            vertices += [-50 + 20 * i, 25 - 50 * j]
    triangles: list = []
    for i in range(5):
        a, b, c, d = i, i + 1, 6 + i, 7 + i
        triangles += [a, b, c, b, d, c]
    folded = []  # columns 4 and 5 mirrored about column 3 (x = 10), the tip a little down
    for _ in range(2):
        for i in range(6):
            dx = -2 * (20 * i - 60) if i > 3 else 0
            folded += [dx, -6 if i == 5 else 0]
    anim = {
        "bones": {"strip": {"rotate": [{"value": 0}, {"time": 2, "value": 25}]}},
        "attachments": {"default": {"hair": {"hair": {"deform": [
            {}, {"time": 1, "vertices": folded}, {"time": 2}]}}}},
    }
    return {"skeleton": {"hash": "fold42", "spine": SPINE, "images": "./images/"},
            "bones": [{"name": "root"},
                      {"name": "strip", "parent": "root", "y": 40, "rotation": 12, "scaleX": 2,
                       "scaleY": 2}],
            "slots": [{"name": "hair", "bone": "strip", "attachment": "hair"}],
            "skins": [{"name": "default", "attachments": {"hair": {"hair": {
                "type": "mesh", "uvs": uvs, "triangles": triangles, "vertices": vertices,
                "hull": 12, "width": 100, "height": 50}}}}],
            "animations": {"fold": anim}}


RIGS["fold42"] = fold_doc
