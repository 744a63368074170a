"""Example-wide conformance: our bones and attachment vertices against spine-core 4.2.119.

Run (needs Node.js and ``npm ci`` in this folder; not run in CI)::

    make spine-conformance EXAMPLES=/path/to/spine-runtimes/examples
    python tools/spine_reference/conformance.py EXAMPLES [--only NAME ...] [--markdown]

For every ``EXAMPLES/*/export/*.json`` skeleton (with its atlas found as
``sakuga-render`` finds it: ``NAME.atlas``, for ``NAME-ess`` / ``NAME-pro`` also
``NAME.atlas``) and every animation, it poses the skeleton at every 24 fps
frame with ``conformance.mjs`` (spine-core 4.2.119) and with
`sakuga_render.io.spine.load_spine` (smooth: channel values at ``f / 24`` s),
and reports the largest difference, in pixels, of every bone's world
transform ``(a, b, c, d, x, y)`` and of every shown attachment's world
vertices (region corners, mesh and clipping vertices), and the frames where
the shown attachment differs. A skeleton we refuse is listed with the reason.
Exit status 1 when an error is over 1e-3 px.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))  # this tree's sakuga_render, not an installed one
TARGET_PX = 1e-3


@dataclass
class Result:
    skeleton: str
    animation: str
    frames: int = 0
    bone_err: float = 0.0
    vertex_err: float = 0.0
    attachment_mismatches: int = 0
    note: str = ""

    @property
    def ok(self) -> bool:
        return (not self.note and self.bone_err <= TARGET_PX and self.vertex_err <= TARGET_PX
                and not self.attachment_mismatches)


def _region_corners(rig, si: int, drawable, world, uvs) -> np.ndarray:
    """Our world corners of a region, in the runtime's vertex order (matched by UV)."""
    a, b, c, d, wx, wy = world[rig.slots[si].bone]
    m = np.array([[a, b, wx], [c, d, wy], [0, 0, 1]]) @ drawable.local
    pw, ph = drawable.region.page.size
    out = []
    for k in range(4):
        dx, dy = drawable.region.page_to_drawing(uvs[2 * k] * pw, uvs[2 * k + 1] * ph)
        out.extend((m @ [dx, dy, 1.0])[:2])
    return np.array(out)


def compare_animation(imp, frames: list[dict], name: str, animation: str) -> Result:
    """Compare one animation's reference frames with our import of it."""
    rig, motion = imp.rig, imp.motion
    res = Result(name, animation, len(frames))
    deforms = {(d.skin, d.slot, d.key): d for d in rig.deforms}
    for f, ref in enumerate(frames):
        values = {c.target: float(c.at_seconds(f / 24)[0]) for c in motion.channels}
        world = rig.world(values)
        for w, active, expected in zip(world, rig.active_bones, ref["bones"]):
            if active and expected is not None:
                res.bone_err = max(res.bone_err, float(np.max(np.abs(np.array(w) - expected))))
        for si, entry in enumerate(ref["slots"]):
            att = rig.attachment_of(si, values)
            di = rig.lookup[si].get(att) if att is not None else None
            if entry is None or entry[1] == "other":
                continue  # nothing drawn, or a path / point / bounding box
            if di is None:
                res.attachment_mismatches += 1
                continue
            di = rig.frame_of(si, di, values)
            mine = rig.drawables[si][di]
            if mine.name != entry[0] and mine.name.split("/")[-1] != entry[0]:
                res.attachment_mismatches += 1
                continue
            if entry[1] in ("mesh", "clip"):
                if mine.mesh is None:
                    res.attachment_mismatches += 1
                    continue
                pose = rig._mesh_pose(mine.mesh, rig.slots[si].bone, world, values, deforms,
                                      np.eye(3))
                ours = pose.points.ravel()
            elif mine.region is not None:
                ours = _region_corners(rig, si, mine, world, entry[3])
            else:
                continue
            ref_v = np.array(entry[2])
            if ours.shape != ref_v.shape:
                res.attachment_mismatches += 1
                continue
            res.vertex_err = max(res.vertex_err, float(np.max(np.abs(ours - ref_v))))
    return res


def examples(root: Path) -> list[Path]:
    return sorted(root.glob("*/export/*.json"))


def check_skeleton(path: Path, skin: str | None = None) -> list[Result]:
    """Every animation of one skeleton (one Result with a note if we, or the runtime, refuse it)."""
    from sakuga_render.errors import SakugaError
    from sakuga_render.io.spine import load_spine
    from sakuga_render.io.spine.rig import atlas_candidates
    from sakuga_render.io.spine.skeleton import read_skeleton

    name = path.stem if skin is None else f"{path.stem} ({skin})"
    atlas = next((c for c in atlas_candidates(path) if c.is_file()), None)
    try:
        skel = read_skeleton(path)
        load_spine(path, atlas=atlas, animation=None, skin=skin) if atlas else load_spine(path)
    except SakugaError as e:
        return [Result(name, "-", note=f"refused: {str(e).split(': ', 1)[-1][:120]}")]
    if atlas is None:
        return [Result(name, "-", note="no atlas: the runtime's loader needs one")]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ref.json"
        done = subprocess.run(["node", str(HERE / "conformance.mjs"), str(path), str(atlas), str(out),
                               *(["--skin", skin] if skin else [])],
                              capture_output=True, text=True, cwd=HERE)
        if done.returncode != 0:
            return [Result(name, "-", note=f"runtime failed: {done.stderr.strip()[-200:]}")]
        ref = json.loads(out.read_text())
    results = []
    for anim in skel.animation_names:
        imp = load_spine(path, atlas=atlas, animation=anim, skin=skin, canvas_size=(64, 64),
                         origin=(0, 0))
        results.append(compare_animation(imp, ref["animations"][anim], name, anim))
    return results


def markdown(results: list[Result]) -> str:
    lines = ["| skeleton | animation | frames | bones max err (px) | vertices max err (px) | "
             "attachment mismatches |", "|---|---|---:|---:|---:|---:|"]
    for r in results:
        if r.note:
            lines.append(f"| {r.skeleton} | {r.animation} | | {r.note} | | |")
        else:
            lines.append(f"| {r.skeleton} | {r.animation} | {r.frames} | {r.bone_err:.1e} | "
                         f"{r.vertex_err:.1e} | {r.attachment_mismatches} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("examples", type=Path, help="the spine-runtimes examples/ folder")
    p.add_argument("--only", action="append", help="skeleton file stem(s) to check")
    p.add_argument("--markdown", action="store_true", help="print a Markdown table at the end")
    p.add_argument("--skin", help="the skin to wear (default: the default skin)")
    args = p.parse_args(argv)
    files = [f for f in examples(args.examples) if not args.only or f.stem in args.only]
    if not files:
        print(f"conformance.py: no */export/*.json under {args.examples}", file=sys.stderr)
        return 2
    results: list[Result] = []
    for f in files:
        for r in check_skeleton(f, args.skin):
            results.append(r)
            state = r.note or (f"bones {r.bone_err:.1e} px, vertices {r.vertex_err:.1e} px, "
                               f"{r.attachment_mismatches} attachment mismatches")
            print(f"{r.skeleton:24s} {r.animation:22s} {r.frames:5d}  {state}", flush=True)
    if args.markdown:
        print(markdown(results))
    return 0 if all(r.ok or r.note for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
