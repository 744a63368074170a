"""Small skeletons in the JSON of one editor version each, where that version's layout differs,
with reference poses from the official runtime of that version.

``path37.json``
    Spine 3.7: path constraints (open constant-speed and closed weighted
    variable-speed paths; ``rotateMix`` / ``translateMix``) whose timelines
    are under the animation's ``paths`` (3.8 on: ``path``), keys ``position``
    / ``spacing`` / ``rotateMix``, curves as ``[c1, c2, c3, c4]``, skins as a
    dict, rotate keys ``angle``.
``ik37.json``
    Spine 3.7: two-bone IK constraints that stretch (``stretch``), whose
    child bone sits off its parent's axis (a y offset, which 3.x keeps while
    stretching and 4.0 on drop), bending both ways, with mix and
    bendPositive keys.
``deform40.json``
    Spine 4.0: meshes (unweighted, weighted, linked) with deform timelines
    under ``deform.SKIN.SLOT.ATTACHMENT`` (4.1 on: ``attachments...deform``)
    and 4.x curves (absolute control points).
``ik43.json``, ``transform43.json``, ``path43.json``, ``mesh43.json``, ``mapping43.json``
    Spine 4.3: the 4.2 feature rigs ``ik42``, ``transform42``, ``path42`` and
    ``mesh42`` written in 4.3's layout by ``tools/spine_reference/spine43.py``
    (one ``constraints`` list with a ``type`` each, a transform constraint's
    ``source`` and property mappings, a path constraint's ``slot``, IK
    ``scaleY: "uniform"``, a linked mesh's ``source``), posed by spine-core
    4.3.13; ``mapping43`` adds what only 4.3's transform constraints do (one
    property mapped to another, scaled and offset; clamped values; a local
    source with world targets and the other way round); ``shear43``: physics
    turning bones under an unevenly scaled parent, updated before the physics
    moving that parent.

Both use the loose images of ``tests/spine/images`` through ``versions.atlas``
(one page per image, the 3.x atlas syntax every runtime reads), which this
script writes too. References (``tests/spine/reference/NAME_runtime.json``,
committed) are written by ``tools/spine_reference/conformance.mjs`` with the
runtime of the skeleton's version; the 3.7 runtime is the official spine-ts
3.7 build, taken out of a spine-runtimes git directory::

    python tests/spine/make_versions.py --spine-runtimes /path/to/spine-runtimes.git
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
TOOLS = HERE.parent.parent / "tools" / "spine_reference"
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(TOOLS))
from make_rigs import mesh_doc, path_parts  # noqa: E402
from spine43 import to43  # noqa: E402

ATLAS = "versions.atlas"
_IMAGES = ("arm_upper", "torso", "torso_alt", "arm_lower", "hand", "leg", "star")


def path37_doc() -> dict:
    bones = [{"name": "root"}, {"name": "base", "parent": "root", "y": 20, "rotation": 5},
             {"name": "ring", "parent": "root", "x": 120, "y": 80, "rotation": 20},
             {"name": "ring2", "parent": "ring", "x": 30, "rotation": 10}]
    for chain, n in (("a", 4), ("b", 3), ("c", 2)):
        parent = "root"
        for k in range(n):
            bones.append({"name": f"{chain}{k}", "parent": parent, "x": 0 if k == 0 else 25,
                          "length": 25 if k < n - 1 else 20})
            parent = f"{chain}{k}"
    slots, skin = path_parts(bones, "abc")
    for s in slots[2:]:
        skin[s["name"]] = {"arm_upper": {"x": 12, "scaleX": 0.5, "width": 56, "height": 18}}
    paths = [
        {"name": "pa", "order": 0, "bones": ["a0", "a1", "a2", "a3"], "target": "track",
         "position": 0.1, "spacing": 2, "rotateMix": 0.9},
        {"name": "pb", "order": 1, "bones": ["b0", "b1", "b2"], "target": "ring",
         "spacingMode": "percent", "rotateMode": "chainScale", "spacing": 0.3, "rotation": 15},
        {"name": "pc", "order": 2, "bones": ["c0", "c1"], "target": "track",
         "positionMode": "fixed", "spacingMode": "fixed", "rotateMode": "chain",
         "position": 30, "spacing": 40, "translateMix": 0.7},
    ]
    anim = {"bones": {"base": {"rotate": [{"time": 0, "angle": 0}, {"time": 2, "angle": 25}]},
                      "ring2": {"rotate": [{"time": 0, "angle": 0}, {"time": 1, "angle": 40},
                                           {"time": 2, "angle": 0}]}},
            "paths": {"pa": {"position": [{"time": 0, "position": 0.1,
                                           "curve": [0.25, 0, 0.75, 1]},
                                          {"time": 2, "position": 1.2}],
                             "spacing": [{"time": 0, "spacing": 2},
                                         {"time": 1, "spacing": 10}, {"time": 2, "spacing": 0}],
                             "mix": [{"time": 0, "rotateMix": 0.9},
                                     {"time": 1, "rotateMix": 0.3, "translateMix": 0.5},
                                     {"time": 2}]},
                      "pc": {"position": [{"time": 0.5, "position": 30, "curve": "stepped"},
                                          {"time": 1.5, "position": 90}]}}}
    return {"skeleton": {"hash": "path37", "spine": "3.7.94", "images": "./images/"},
            "bones": bones, "slots": slots, "path": paths, "skins": {"default": skin},
            "animations": {"move": anim}}


def ik37_doc() -> dict:
    bones = [{"name": "root"}, {"name": "hip", "parent": "root", "y": 40, "rotation": 10},
             {"name": "t1", "parent": "root", "x": 150, "y": 20},
             {"name": "t2", "parent": "root", "x": -120, "y": -30}]
    for leg, rot in (("a", -80.0), ("b", -100.0)):
        bones += [{"name": f"{leg}1", "parent": "hip", "x": 8, "y": -1.5, "rotation": rot,
                   "length": 60},
                  {"name": f"{leg}2", "parent": f"{leg}1", "x": 60, "y": -2.5, "rotation": -20,
                   "length": 55}]
    slots = [{"name": b["name"], "bone": b["name"], "attachment": "arm_upper"}
             for b in bones[4:]]
    skin = {s["name"]: {"arm_upper": {"x": 25, "rotation": 0, "width": 56, "height": 18}}
            for s in slots}
    ik = [{"name": "ia", "order": 0, "bones": ["a1", "a2"], "target": "t1", "stretch": True,
           "bendPositive": False},
          {"name": "ib", "order": 1, "bones": ["b1", "b2"], "target": "t2", "stretch": True,
           "mix": 0.8}]
    anim = {"bones": {"t1": {"translate": [{"time": 0, "x": 0, "y": 0},
                                           {"time": 1, "x": 120, "y": -60,
                                            "curve": [0.25, 0, 0.75, 1]},
                                           {"time": 2, "x": -90, "y": 10}]},
                      "t2": {"translate": [{"time": 0}, {"time": 2, "x": -100, "y": 80}]},
                      "hip": {"rotate": [{"time": 0, "angle": 0}, {"time": 2, "angle": -30}]}},
            "ik": {"ib": [{"time": 0, "mix": 0.8}, {"time": 1, "mix": 1, "bendPositive": False},
                          {"time": 2, "mix": 0.4}]}}
    return {"skeleton": {"hash": "ik37", "spine": "3.7.94", "images": "./images/"},
            "bones": bones, "slots": slots, "ik": ik, "skins": {"default": skin},
            "animations": {"move": anim}}


def deform40_doc() -> dict:
    """`make_rigs.mesh_doc` in Spine 4.0's layout: deform timelines under ``deform``."""
    doc = mesh_doc()
    doc["skeleton"] = {"hash": "deform40", "spine": "4.0.64", "images": "./images/"}
    anim = doc["animations"]["move"]
    anim["deform"] = {skin: {slot: {att: tl["deform"] for att, tl in atts.items()}
                             for slot, atts in slots.items()}
                      for skin, slots in anim.pop("attachments").items()}
    return doc


def _as43(name: str):
    """The 4.2 feature rig ``name`` (``tests/spine/NAME42.json``) in the Spine 4.3 layout."""
    return lambda: to43(json.loads((HERE / f"{name}42.json").read_text()))


def mapping43_doc() -> dict:
    """``transform43`` with what only 4.3's transform constraints do: a property mapped to
    another (scaled, offset), clamped values, a local source with world targets and a world
    source with local targets."""
    doc = _as43("transform")()
    doc["skeleton"]["hash"] = "mapping43"
    by = {c["name"]: c for c in doc["constraints"]}
    by["aw"]["properties"] = {"rotate": {"to": {"x": {"scale": 0.5}, "rotate": {}}},
                              "x": {"offset": 10, "to": {"y": {"scale": -1, "offset": 5}}},
                              "scaleX": {"to": {"shearY": {"scale": 20}}}}
    by["rw"]["properties"] = {"rotate": {"to": {"rotate": {"offset": -10, "max": 20}}},
                              "y": {"to": {"scaleY": {"offset": 1, "max": 1.3, "scale": 0.01}}}}
    by["rw"]["clamp"] = True
    by["al"]["localTarget"] = False
    by["rl"]["localSource"] = False
    by["follow"]["properties"] = {"shearY": {"to": {"rotate": {"scale": -1}}},
                                  "y": {"to": {"x": {}}}}
    return doc


def shear43_doc() -> dict:
    """Spine 4.3 physics turning bones under a parent scaled unevenly (so the turned bones'
    world transforms are sheared against it), updated before the physics that moves that
    parent: the bones get their local values back as 4.3 computes them (exactly)."""
    bones = [{"name": "root"},
             {"name": "base", "parent": "root", "y": 30, "rotation": 25, "scaleX": 1.6,
              "scaleY": 0.6},
             {"name": "arm", "parent": "base", "x": 10, "y": 4, "rotation": -40, "length": 50},
             {"name": "hand", "parent": "arm", "x": 50, "rotation": 30, "length": 40,
              "shearY": 8}]
    slots = [{"name": n, "bone": n, "attachment": "arm_upper"} for n in ("arm", "hand")]
    skin = {"name": "default", "attachments": {n: {"arm_upper": {"x": 22, "width": 56,
                                                                 "height": 18}}
                                               for n in ("arm", "hand")}}
    constraints = [
        {"type": "physics", "name": "arm", "bone": "arm", "rotate": 1, "inertia": 0.6,
         "strength": 80, "damping": 0.7},
        {"type": "physics", "name": "hand", "bone": "hand", "rotate": 0.8, "scaleX": 0.5,
         "damping": 0.9},
        {"type": "physics", "name": "base", "bone": "base", "x": 1, "y": 1, "strength": 60}]
    anim = {"bones": {"base": {"translate": [{"time": 0, "x": 0, "y": 0},
                                             {"time": 0.5, "x": 90, "y": -40},
                                             {"time": 1.2, "x": -60, "y": 30},
                                             {"time": 2, "x": 0, "y": 0}],
                               "rotate": [{"time": 0, "value": 0}, {"time": 1, "value": 35},
                                          {"time": 2, "value": 0}]}}}
    return {"skeleton": {"hash": "shear43", "spine": "4.3.00", "images": "./images/"},
            "bones": bones, "slots": slots, "constraints": constraints, "skins": [skin],
            "animations": {"move": anim}}


RIGS = {"path37": (path37_doc, "3.7"), "ik37": (ik37_doc, "3.7"),
        "deform40": (deform40_doc, "4.0"),
        **{f"{n}43": (_as43(n), "4.3") for n in ("ik", "transform", "path", "mesh", "physics")},
        "mapping43": (mapping43_doc, "4.3"), "shear43": (shear43_doc, "4.3")}


def _png_size(path: Path) -> tuple[int, int]:
    b = path.read_bytes()
    return int.from_bytes(b[16:20], "big"), int.from_bytes(b[20:24], "big")


def atlas_text() -> str:
    """One page per image (the whole image one region), in the 3.x atlas syntax."""
    out = []
    for name in _IMAGES:
        w, h = _png_size(HERE / "images" / f"{name}.png")
        out += ["", f"images/{name}.png", f"size: {w},{h}", "format: RGBA8888",
                "filter: Linear,Linear", "repeat: none", name, "  rotate: false", "  xy: 0, 0",
                f"  size: {w}, {h}", f"  orig: {w}, {h}", "  offset: 0, 0", "  index: -1"]
    return "\n".join(out) + "\n"


def write(spine_runtimes: Path | None) -> None:
    (HERE / ATLAS).write_text(atlas_text())
    for name, (make, version) in RIGS.items():
        (HERE / f"{name}.json").write_text(json.dumps(make(), indent=1) + "\n")
        if version.startswith("3.") and spine_runtimes is None:
            print(f"make_versions.py: {name}: no --spine-runtimes, reference not written",
                  file=sys.stderr)
            continue
        with tempfile.TemporaryDirectory() as tmp:
            extra = []
            if version.startswith("3."):
                build = Path(tmp) / "spine-core.js"
                build.write_bytes(subprocess.run(
                    ["git", f"--git-dir={spine_runtimes}", "show",
                     f"{version}:spine-ts/build/spine-core.js"], check=True,
                    capture_output=True).stdout)
                extra = ["--spine-ts", str(build)]
            out = HERE / "reference" / f"{name}_runtime.json"
            subprocess.run(["node", str(TOOLS / "conformance.mjs"), str(HERE / f"{name}.json"),
                            str(HERE / ATLAS), str(out), "--runtime", version, *extra],
                           check=True, cwd=TOOLS)
            ref = json.loads(out.read_text())
            if version.startswith("3."):  # the build, not the temporary file, names the runtime
                ref["package"] = f"spine-ts {version} (spine-runtimes {version}:spine-ts/build)"
            out.write_text(json.dumps(ref) + "\n")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--spine-runtimes", type=Path, metavar="GITDIR",
                   help="a spine-runtimes git directory (the 3.7 runtime: spine-ts's build)")
    write(p.parse_args().spine_runtimes)
