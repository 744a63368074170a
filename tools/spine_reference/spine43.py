"""A Spine 4.2 skeleton JSON in the layout of Spine 4.3, for conformance with spine-core 4.3.

No 4.3 export of the official examples is public (spine-runtimes has no 4.3
branch in the mirror this project checks against), so 4.3 is checked on 4.2
data written as 4.3 writes it, posed by spine-core 4.3.13::

    python tools/spine_reference/spine43.py IN.json OUT.json
    python tools/spine_reference/spine43.py EXAMPLES_4.2 DIR   # every */export/*.json

What changes (spine-core 4.3's ``SkeletonJson`` reads it so):

* ``ik``, ``transform``, ``path`` and ``physics`` become one ``constraints``
  list, in the 4.2 update order (by ``order``; for equal orders IK, transform,
  path, physics), each with its ``type`` and without ``order``;
* an IK constraint's ``uniform: true`` is ``scaleY: "uniform"``;
* a transform constraint names its ``source`` (was ``target``), ``local``
  is ``localSource`` and ``localTarget``, ``relative`` is ``additive``, and
  it maps each of its six properties to itself (``properties``: rotate, x,
  y, scaleX, scaleY, shearY, each ``to`` itself with offset 0 and scale 1);
* a path constraint names its ``slot`` (was ``target``);
* physics ``inertia`` and ``damping`` default to 0.5 and 0.85 in 4.3 (1 and
  1 in 4.2), so the 4.2 defaults are written out; a physics ``mix`` key
  defaults to 1 (4.2: 0), a transform key's ``mixScaleY`` to 1 (4.2: its
  ``mixScaleX``): written out too;
* a linked mesh names its ``source`` (was ``parent``).
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

KINDS = ("ik", "transform", "path", "physics")
PROPERTIES = ("rotate", "x", "y", "scaleX", "scaleY", "shearY")
VERSION = "4.3.00"


def _ik(c: dict) -> dict:
    if c.pop("uniform", False):
        c["scaleY"] = "uniform"
    return c


def _transform(c: dict) -> dict:
    c["source"] = c.pop("target")
    local = c.pop("local", False)
    if local:
        c["localSource"] = c["localTarget"] = True
    if c.pop("relative", False):
        c["additive"] = True
    c["properties"] = {p: {"to": {p: {}}} for p in PROPERTIES}
    return c


def _path(c: dict) -> dict:
    c["slot"] = c.pop("target")
    return c


def _physics(c: dict) -> dict:
    c.setdefault("inertia", 1)
    c.setdefault("damping", 1)
    return c


def constraints(doc: dict) -> list[dict]:
    """The 4.2 constraints as one 4.3 list, in the 4.2 update order."""
    out = []
    for rank, kind in enumerate(KINDS):
        for c in doc.get(kind, []):
            c = copy.deepcopy(c)
            order = c.pop("order", 0)
            c = {"type": kind, **{"ik": _ik, "transform": _transform, "path": _path,
                                  "physics": _physics}[kind](c)}
            out.append((order, rank, len(out), c))
    return [c for *_, c in sorted(out, key=lambda t: t[:3])]


def _skins(doc: dict) -> None:
    for skin in doc.get("skins", []):
        for atts in skin.get("attachments", {}).values():
            for a in atts.values():
                if a.get("type") == "linkedmesh" and "parent" in a:
                    a["source"] = a.pop("parent")


def _animations(doc: dict) -> None:
    for anim in doc.get("animations", {}).values():
        for keys in anim.get("transform", {}).values():
            for key in keys:
                key.setdefault("mixScaleY", key.get("mixScaleX", 1))
        for timelines in anim.get("physics", {}).values():
            for key in timelines.get("mix", []):
                key.setdefault("value", 0)


def to43(doc42: dict) -> dict:
    """``doc42`` (a Spine 4.2 skeleton JSON document) in the Spine 4.3 layout."""
    doc = copy.deepcopy(doc42)
    spine = doc.setdefault("skeleton", {}).get("spine", "")
    if not spine.startswith("4.2"):
        raise ValueError(f"skeleton.spine is {spine!r}; this converts Spine 4.2 JSON")
    doc["skeleton"]["spine"] = VERSION
    listed = constraints(doc)
    for kind in KINDS:
        doc.pop(kind, None)
    out = {}
    for key, value in doc.items():  # the constraints where 4.3 writes them: after the slots
        out[key] = value
        if key == "slots" and listed:
            out["constraints"] = listed
    if listed and "constraints" not in out:
        out["constraints"] = listed
    _skins(out)
    _animations(out)
    return out


def main(argv: list[str]) -> int:
    src, dst = Path(argv[0]), Path(argv[1])
    pairs = ([(src, dst)] if src.is_file() else
             [(f, dst / f.parent.parent.name / "export" / f.name)
              for f in sorted(src.glob("*/export/*.json"))])
    for a, b in pairs:
        b.parent.mkdir(parents=True, exist_ok=True)
        b.write_text(json.dumps(to43(json.loads(a.read_text())), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
