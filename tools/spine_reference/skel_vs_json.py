"""Binary against JSON: every ``.skel`` of an export folder against the ``.json`` beside it.

Run (not in CI; the official examples are not in the repository)::

    python tools/spine_reference/skel_vs_json.py DIR|SKELETON.skel ... [--frames N] [--markdown]

For every ``NAME.skel`` (or ``NAME.skel.bytes``) with a ``NAME.json`` beside it, both are read
with `sakuga_render.io.spine` (the binary reader and the JSON reader) and compared:

* **data**: the skeletons (`SkeletonData`: bones, slots, skins and attachments, constraints)
  and every animation (`AnimationData`: channels, their key times, values and curves,
  attachment names, draw orders, deform, sequence and physics timelines) field by field;
  numbers within ``--tol`` (default 0.006, relative above 1: the editor's JSON export
  rounds most values to two decimals, where the binary keeps their float32);
* **poses**: every animation at ``--frames`` frames spread over it (default: every 24 fps
  frame), with the project's pose code (`SpineRig.world` for the bones' world transforms,
  the mesh pose and the region corners for every shown attachment's world vertices):
  the largest difference in pixels.

It prints one line per skeleton, and with ``--markdown`` a table for docs/spine.md.

``--encoder`` instead checks the tests' encoder (``tests/skelkit.py``) against the official
files: each ``.skel`` is decoded, encoded again (with the file's own string table) and decoded
once more; the two decodings must be the same document, and the line says whether the bytes
are the official bytes.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))  # this tree's sakuga_render, not an installed one


def data_differences(a: Any, b: Any, where: str, out: list[str], tol: float) -> None:
    """Append to ``out`` where ``a`` and ``b`` (data classes, tuples, dicts, numbers) differ."""
    if len(out) >= 20:
        return
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        for f in dataclasses.fields(a):  # type: ignore[arg-type]
            if f.name in ("path", "doc", "where", "version_text", "issues"):
                continue  # where it was read from, the editor's patch version, JSON paths
            data_differences(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}", out,
                             tol)
    elif isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            out.append(f"{where}: keys {sorted(map(str, set(a) ^ set(b)))[:4]} in one only")
        for k in set(a) & set(b):
            data_differences(a[k], b[k], f"{where}[{k!r}]", out, tol)
    elif isinstance(a, (tuple, list, frozenset, set)) and isinstance(b, type(a)):
        if len(a) != len(b):
            out.append(f"{where}: {len(a)} vs {len(b)} items")
            return
        if isinstance(a, (frozenset, set)):
            if a != b:
                out.append(f"{where}: {sorted(a ^ b)[:4]} in one only")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            data_differences(x, y, f"{where}[{i}]", out, tol)
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if np.shape(a) != np.shape(b) or not np.allclose(a, b, rtol=tol, atol=tol):
            out.append(f"{where}: arrays differ")
    elif isinstance(a, float) or isinstance(b, float):
        if not (isinstance(a, (int, float)) and isinstance(b, (int, float))):
            out.append(f"{where}: {a!r} vs {b!r}")
        elif not (math.isclose(a, b, rel_tol=tol, abs_tol=tol) or (math.isnan(a) and math.isnan(b))):
            out.append(f"{where}: {a!r} vs {b!r}")
    elif a != b:
        out.append(f"{where}: {a!r} vs {b!r}")


def canonical(ab, aj, tol: float):
    """Two animations (of the .skel, of the .json) with what the two exports may write
    differently but means the same made alike: channels and deform timelines in one order (by
    target); a segment whose two values are equal within ``tol`` in either file linear in
    both (JSON's rounding makes some equal, and the editor then writes linear, where the
    binary keeps a Bezier or stepped curve between nearly equal values); a deform key's
    values within ``tol`` of 0 at its ends left out (JSON leaves out leading and trailing
    zeros, the binary may not)."""
    from sakuga_render.spine.curves import LINEAR_CURVE

    def key(c):
        return (c.target.kind, c.target.name, str(c.target.prop))

    def flat(c, other) -> tuple:
        def near(ch, i: int) -> bool:
            return i + 1 < len(ch.raw) and math.isclose(ch.raw[i], ch.raw[i + 1], rel_tol=tol,
                                                        abs_tol=tol)
        return tuple(LINEAR_CURVE if near(c, i) or (other is not None and len(other.raw) ==
                                                    len(c.raw) and near(other, i)) else cv
                     for i, cv in enumerate(c.curves))

    def dense(d):
        keys = []
        for offset, values in d.keys:
            v = [0.0] * offset + list(values)
            while v and abs(v[-1]) <= tol:
                v.pop()
            keys.append((0, tuple(v)))
        return dataclasses.replace(d, keys=tuple(keys))

    out = []
    for a, b in ((ab, aj), (aj, ab)):
        others = {key(c): c for c in b.channels}
        channels = tuple(dataclasses.replace(c, curves=flat(c, others.get(key(c))))
                         for c in sorted(a.channels, key=key))
        deforms = tuple(dense(d) for d in sorted(a.deforms, key=lambda d: (d.skin, d.slot, d.key)))
        out.append(dataclasses.replace(a, channels=channels, deforms=deforms))
    return out[0], out[1]


def _region_corners(rig, si: int, drawable, world) -> np.ndarray:
    a, b, c, d, wx, wy = world[rig.slots[si].bone]
    m = np.array([[a, b, wx], [c, d, wy], [0, 0, 1]]) @ drawable.local
    r = drawable.region
    w, h = r.original_width or r.width, r.original_height or r.height
    return np.array([(m @ [x, y, 1.0])[:2] for x, y in ((0, 0), (w, 0), (w, h), (0, h))]).ravel()


def pose(imp, values) -> tuple[np.ndarray, dict[int, tuple[str, np.ndarray]]]:
    """Every bone's world transform and every shown attachment's world vertices."""
    rig = imp.rig
    world = rig.world(values)
    deforms = {(d.skin, d.slot, d.key): d for d in rig.deforms}
    shown: dict[int, tuple[str, np.ndarray]] = {}
    for si in range(len(rig.slots)):
        att = rig.attachment_of(si, values)
        di = rig.lookup[si].get(att) if att is not None else None
        if di is None:
            continue
        di = rig.frame_of(si, di, values)
        mine = rig.drawables[si][di]
        if mine.mesh is not None:
            p = rig._mesh_pose(mine.mesh, rig.slots[si].bone, world, values, deforms, np.eye(3))
            shown[si] = (mine.name, p.points.ravel())
        elif mine.region is not None:
            shown[si] = (mine.name, _region_corners(rig, si, mine, world))
    return np.asarray(world, dtype=float), shown


@dataclasses.dataclass
class Result:
    name: str
    version: str = ""
    animations: int = 0
    frames: int = 0
    data: list[str] = dataclasses.field(default_factory=list)
    bone_err: float = 0.0
    vertex_err: float = 0.0
    mismatches: int = 0
    note: str = ""


def check(skel_path: Path, json_path: Path, frames: int, tol: float) -> Result:
    from sakuga_render.errors import SakugaError
    from sakuga_render.io.spine import load_spine
    from sakuga_render.io.spine.rig import atlas_candidates
    from sakuga_render.io.spine import read_animation, read_skeleton

    res = Result(skel_path.name)
    try:
        sb, sj = read_skeleton(skel_path), read_skeleton(json_path)
    except SakugaError as e:
        res.note = f"refused: {e}"
        return res
    res.version = sb.version_text
    # a one-bone IK constraint has no bend direction (the binary export writes -1, JSON +1)
    one_bone = [i for i, c in enumerate(sj.iks) if len(c.bones) == 1]
    sb = dataclasses.replace(sb, iks=tuple(dataclasses.replace(c, bend=sj.iks[i].bend)
                                           if i in one_bone and i < len(sj.iks) else c
                                           for i, c in enumerate(sb.iks)))
    # a skin's bones are a set (the exports list them in different orders)
    sb, sj = (dataclasses.replace(s, skins=tuple(dataclasses.replace(k, bones=tuple(sorted(
        k.bones))) for k in s.skins)) for s in (sb, sj))
    data_differences(sb, sj, "skeleton", res.data, tol)
    atlas = next((c for c in atlas_candidates(json_path) if c.is_file()), None)
    for anim in sb.animation_names:
        data_differences(*canonical(read_animation(sb, anim), read_animation(sj, anim), tol),
                         f"animations.{anim}", res.data, tol)
        try:
            ib = load_spine(skel_path, atlas=atlas, animation=anim, canvas_size=(64, 64),
                            origin=(0, 0), skip_unsupported=True)
            ij = load_spine(json_path, atlas=atlas, animation=anim, canvas_size=(64, 64),
                            origin=(0, 0), skip_unsupported=True)
        except SakugaError as e:
            res.note = f"refused: {str(e)[-160:]}"
            return res
        n = ib.motion.n_frames
        picks = range(n) if frames <= 0 or frames >= n else np.unique(
            np.linspace(0, n - 1, frames).round().astype(int))
        res.animations += 1
        for f in picks:
            vb = {c.target: float(c.at_seconds(f / 24)[0]) for c in ib.motion.channels}
            vj = {c.target: float(c.at_seconds(f / 24)[0]) for c in ij.motion.channels}
            wb, shown_b = pose(ib, vb)
            wj, shown_j = pose(ij, vj)
            res.frames += 1
            res.bone_err = max(res.bone_err, float(np.max(np.abs(wb - wj))))
            for si in set(shown_b) | set(shown_j):
                if si not in shown_b or si not in shown_j or shown_b[si][0] != shown_j[si][0] \
                        or shown_b[si][1].shape != shown_j[si][1].shape:
                    res.mismatches += 1
                    continue
                res.vertex_err = max(res.vertex_err,
                                     float(np.max(np.abs(shown_b[si][1] - shown_j[si][1]))))
    return res


def pairs(paths: list[Path]) -> list[tuple[Path, Path]]:
    from sakuga_render.io.spine.binary import is_skel, skel_stem

    files = [f for p in paths for f in (sorted(p.iterdir()) if p.is_dir() else [p])]
    out = []
    for f in files:
        if is_skel(f):
            j = f.with_name(skel_stem(f) + ".json")
            if j.is_file():
                out.append((f, j))
    return out


def check_encoder(skel_path: Path) -> tuple[bool, bool, str]:
    """(same document, same bytes, note) for one official ``.skel`` (see ``--encoder``)."""
    sys.path.insert(0, str(HERE.parent.parent / "tests"))
    from skelkit import encode, string_table

    from sakuga_render.io.spine.binary import _version_of, read_skel_bytes

    data = skel_path.read_bytes()
    version, _ = _version_of(data, skel_path)
    doc = read_skel_bytes(data, skel_path)
    again = encode(doc, version, string_table(data, version))
    same_doc = read_skel_bytes(again, skel_path) == doc
    first = next((i for i in range(min(len(data), len(again))) if data[i] != again[i]), None)
    note = "" if again == data else f"bytes differ from byte {first} ({len(again)} vs {len(data)})"
    return same_doc, again == data, note


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("paths", type=Path, nargs="+", help="export folders or .skel files")
    p.add_argument("--frames", type=int, default=0,
                   help="frames per animation (spread over it; default: every frame)")
    p.add_argument("--tol", type=float, default=0.006, help="data tolerance (default 0.006)")
    p.add_argument("--markdown", action="store_true", help="print a Markdown table at the end")
    p.add_argument("--encoder", action="store_true",
                   help="check tests/skelkit.py's encoder against the .skel files instead")
    args = p.parse_args(argv)
    if args.encoder:
        from sakuga_render.io.spine.binary import is_skel

        files = [f for q in args.paths for f in (sorted(q.iterdir()) if q.is_dir() else [q])
                 if is_skel(f)]
        ok = 0
        for f in files:
            same_doc, same_bytes, note = check_encoder(f)
            ok += same_doc
            print(f"{f.name:32s} {'same document' if same_doc else 'DIFFERENT DOCUMENT'}, "
                  f"{'the official bytes' if same_bytes else note}")
        print(f"{ok} of {len(files)} decode to the same document after encoding")
        return 0 if ok == len(files) else 1
    found = pairs(args.paths)
    if not found:
        print("skel_vs_json.py: no NAME.skel with a NAME.json beside it", file=sys.stderr)
        return 2
    results = []
    for skel, js in found:
        r = check(skel, js, args.frames, args.tol)
        results.append(r)
        state = r.note or (f"{r.animations} animations, {r.frames} frames: bones {r.bone_err:.1e} px, "
                           f"vertices {r.vertex_err:.1e} px, {r.mismatches} attachment mismatches, "
                           f"{len(r.data)} data differences")
        print(f"{r.name:32s} {r.version:8s} {state}", flush=True)
        for d in r.data[:5]:
            print(f"    {d}")
    if args.markdown:
        print("| skeleton | version | animations | frames | data differences | bones max (px) | "
              "vertices max (px) | attachments differing |")
        print("|---|---|---:|---:|---:|---:|---:|---:|")
        for r in results:
            if r.note:
                print(f"| {r.name} | {r.version} | | | {r.note} | | | |")
            else:
                print(f"| {r.name} | {r.version} | {r.animations} | {r.frames} | {len(r.data)} | "
                      f"{r.bone_err:.1e} | {r.vertex_err:.1e} | {r.mismatches} |")
    bad = [r for r in results if r.note or r.data or r.mismatches]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
