"""Write the binary ``.skel`` fixtures in ``tests/spine/skel/`` from the test rigs' JSON.

Run from the repository root: ``python tests/spine/make_skel.py`` (``tests/test_spine_binary.py``
checks the committed files are what this writes). Each rig is encoded by the test-side encoder
``tests/skelkit.py`` in its own version (``kumo38`` 3.8, ``kumo41`` 4.1, the ``*42`` rigs 4.2),
and some in older versions through `downgrade` (``kumo40``; ``ik``, ``transform``, ``path``,
``mesh`` and ``clip`` as 4.1 and 4.0), so every version's layout of every section has a fixture;
the 4.3 rigs (``*43``, 4.3's one constraints list) as 4.3.

``python tests/spine/make_skel.py --reference`` also has spine-core 4.3.13's own SkeletonBinary
read each 4.3 fixture and pose it (``tools/spine_reference/conformance.mjs``; Node and
``npm ci`` in ``tools/spine_reference``) into ``tests/spine/reference/NAME_skel_runtime.json``
(committed, with the SHA-256 of the bytes it read), which ``tests/test_spine_binary.py``
compares with our reader's poses of the same file.
"""

from __future__ import annotations

import copy
import hashlib
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from skelkit import encode  # noqa: E402

#: fixture -> (source rig, version)
FIXTURES = {
    "kumo38": ("kumo38", (3, 8)), "kumo40": ("kumo41", (4, 0)), "kumo41": ("kumo41", (4, 1)),
    **{f"{n}42": (f"{n}42", (4, 2)) for n in ("kumo", "ik", "transform", "mesh", "clip", "seq",
                                              "path", "physics", "mask")},
    **{f"{n}{v}": (f"{n}42", (4, int(v[1]))) for n in ("ik", "transform", "path", "mesh", "clip")
       for v in ("40", "41")},
    **{f"{n}43": (f"{n}43", (4, 3)) for n in ("ik", "transform", "mapping", "path", "physics",
                                              "mesh", "shear")},
}


def downgrade(doc: dict, version: tuple[int, int]) -> dict:
    """A 4.x skeleton document as the JSON of the older 4.x ``version``: bones' ``inherit`` is
    ``transform`` before 4.2, 4.0 keeps deform timelines as ``deform.SKIN.SLOT.ATTACHMENT`` and
    linked meshes' ``timelines`` as ``deform``."""
    doc = copy.deepcopy(doc)
    doc["skeleton"]["spine"] = f"{version[0]}.{version[1]}.99"
    if version >= (4, 2):
        return doc
    doc["skeleton"].pop("referenceScale", None)
    for b in doc["bones"]:
        if "inherit" in b:
            b["transform"] = b.pop("inherit")
    if version >= (4, 1):
        return doc
    for skin in doc.get("skins", []):
        for atts in skin.get("attachments", {}).values():
            for a in atts.values():
                if "timelines" in a:
                    a["deform"] = a.pop("timelines")
    for an in doc.get("animations", {}).values():
        tree = an.pop("attachments", {})
        for skin, slots in tree.items():
            for slot, atts in slots.items():
                for att, tls in atts.items():
                    if "deform" in tls:
                        an.setdefault("deform", {}).setdefault(skin, {}).setdefault(slot, {})[
                            att] = tls["deform"]
    return doc


def document(name: str) -> tuple[dict, tuple[int, int]]:
    """The JSON document a fixture is encoded from, and its version."""
    source, version = FIXTURES[name]
    doc = json.loads((HERE / f"{source}.json").read_text())
    if source.endswith("42") and version < (4, 2) or source == "kumo41" and version == (4, 0):
        doc = downgrade(doc, version)
    return doc, version


def main(reference: bool = False) -> None:
    out = HERE / "skel"
    out.mkdir(exist_ok=True)
    for name in FIXTURES:
        doc, version = document(name)
        (out / f"{name}.skel").write_bytes(encode(doc, version))
        print(f"wrote {out / name}.skel")
        if reference and version == (4, 3):
            write_reference(name)


def write_reference(name: str) -> None:
    """spine-core 4.3.13's poses of the fixture ``name`` (read by its SkeletonBinary)."""
    skel = HERE / "skel" / f"{name}.skel"
    target = HERE / "reference" / f"{name}_skel_runtime.json"
    tools = HERE.parent.parent / "tools" / "spine_reference"
    subprocess.run(["node", str(tools / "conformance.mjs"), str(skel), str(HERE / "versions.atlas"),
                    str(target), "--runtime", "4.3"], check=True, cwd=tools)
    ref = json.loads(target.read_text())
    ref["skel_sha256"] = hashlib.sha256(skel.read_bytes()).hexdigest()
    target.write_text(json.dumps(ref) + "\n")
    print(f"wrote {target}")


if __name__ == "__main__":
    main(reference="--reference" in sys.argv[1:])
