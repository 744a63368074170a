"""Example-wide conformance: our bones and attachment vertices against the runtime of each version.

Run (needs Node.js and ``npm ci`` in this folder; not run in CI)::

    make spine-conformance EXAMPLES=/path/to/spine-runtimes/examples
    python tools/spine_reference/conformance.py EXAMPLES|SKELETON.json ... [--only NAME ...]
        [--skin NAME] [--exports KOMA] [--markdown]

For every ``EXAMPLES/*/export/*.json`` skeleton (with its atlas found as
``sakuga-render`` finds it: ``NAME.atlas``, for ``NAME-ess`` / ``NAME-pro`` also
``NAME.atlas``) and every animation, it poses the skeleton at every 24 fps
frame with ``conformance.mjs`` (spine-core 4.2.119) and with
`sakuga_render.io.spine.load_spine` (smooth: channel values at ``f / 24`` s;
physics simulated from frame 0),
and reports the largest difference, in pixels, of every bone's world
transform ``(a, b, c, d, x, y)`` and of every shown attachment's world
vertices (region corners, mesh and clipping vertices), and the frames where
the shown attachment differs. A skeleton we refuse is listed with the reason.
The runtime plays every animation from frame 0 as a game plays it
(``Skeleton.update(1 / 24)``, the animation applied from the frame before, so
physics reset keys fire; as ``reference.mjs`` plays ``physics42``).

``--exports KOMA`` instead exports every animation with sakuga timing (on
KOMA, spacing ``both``; `sakuga_render.io.spine.export_document`), plays each
export with spine-core and compares it with the plan's poses, bones and
vertices (the export's physics is baked), and its length in frames (spine-core's
``floor(24 * duration) + 1``) with the plan's.
Exit status 1 when an error is over 1e-3 px or an export's length differs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Callable, Mapping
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
    #: an export: the plan's frames, which the runtime must play (``frames``)
    plan_frames: int | None = None

    @property
    def ok(self) -> bool:
        return (not self.note and self.bone_err <= TARGET_PX and self.vertex_err <= TARGET_PX
                and not self.attachment_mismatches
                and self.plan_frames in (None, self.frames))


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


def compare_animation(imp, frames: list[dict], name: str, animation: str,
                      values_at: Callable[[int], Mapping] | None = None) -> Result:
    """Compare one animation's reference frames with our import of it, posed at frame ``f``
    with ``values_at(f)`` (default: the smooth playback, channel values at ``f / 24`` s)."""
    rig, motion = imp.rig, imp.motion
    if values_at is None:
        def values_at(f: int) -> Mapping:
            return {c.target: float(c.at_seconds(f / 24)[0]) for c in motion.channels}
    res = Result(name, animation, len(frames))
    deforms = {(d.skin, d.slot, d.key): d for d in rig.deforms}
    for f, ref in enumerate(frames):
        values = values_at(f)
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


#: ``--spine-runtimes GITDIR``: a spine-runtimes git directory holding the 3.7 / 3.8 branches,
#: whose ``spine-ts/build/spine-core.js`` is the official runtime of those versions
SPINE_RUNTIMES: list[Path] = []
#: ``--spine-ts FILE``: a spine-ts 3.x build (``spine-ts/build/spine-core.js``) to use instead
SPINE_TS: list[str] = []
#: ``--runtime VERSION``: play every skeleton with that runtime instead of its own version's
RUNTIME_OVERRIDE: list[str] = []


def _spine_ts(version: str, tmp: Path) -> list[str]:
    """``--spine-ts FILE`` for a 3.x runtime: its build taken out of the spine-runtimes git dir."""
    if not version.startswith("3."):
        return []
    if SPINE_TS:
        return ["--spine-ts", SPINE_TS[0]]
    if not SPINE_RUNTIMES:
        raise RuntimeError(f"a Spine {version} skeleton needs --spine-runtimes GITDIR or "
                           f"--spine-ts FILE (the spine-ts {version} build is not on npm)")
    out = tmp / f"spine-core-{version}.js"
    done = subprocess.run(["git", f"--git-dir={SPINE_RUNTIMES[0]}", "show",
                           f"{version}:spine-ts/build/spine-core.js"], capture_output=True)
    if done.returncode != 0:
        raise RuntimeError(done.stderr.decode(errors="replace").strip()[-200:])
    out.write_bytes(done.stdout)
    return ["--spine-ts", str(out)]


def runtime_version(skeleton: Path) -> str:
    """The runtime a skeleton is played with: its own editor version's (``--runtime`` overrides)."""
    if RUNTIME_OVERRIDE:
        return RUNTIME_OVERRIDE[0]
    from sakuga_render.io.spine import read_skeleton
    major, minor = read_skeleton(skeleton).version
    return f"{major}.{minor}"


def runtime_poses(skeleton: Path, atlas: Path, skin: str | None = None,
                  version: str | None = None) -> dict:
    """``conformance.mjs``'s output for ``skeleton``: the runtime of ``version`` (default: the
    skeleton's own, `runtime_version`) playing every animation."""
    version = version or runtime_version(skeleton)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ref.json"
        done = subprocess.run(["node", str(HERE / "conformance.mjs"), str(skeleton), str(atlas),
                               str(out), "--runtime", version, *_spine_ts(version, Path(tmp)),
                               *(["--skin", skin] if skin else [])],
                              capture_output=True, text=True, cwd=HERE)
        if done.returncode != 0:
            raise RuntimeError(done.stderr.strip()[-200:])
        return json.loads(out.read_text())


def check_exports(path: Path, koma: int, skin: str | None = None) -> list[Result]:
    """Export every animation of ``path`` with sakuga timing (on ``koma``, spacing ``both``),
    play each export with spine-core and compare it with the plan's poses (bones and
    vertices; the export's physics is baked)."""
    from sakuga_render.io.spine import export_document, load_spine
    from sakuga_render.io.spine.json_reader import read_skeleton
    from sakuga_render.plan import build_plan
    from sakuga_render.shot import SakugaSettings
    from sakuga_render.timing import Spacing

    name = f"{path.stem} (export on {koma}s)"
    atlas = find_atlas(path)
    if atlas is None:
        return [Result(name, "-", note="no atlas: the runtime's loader needs one")]
    results = []
    for anim in read_skeleton(path).animation_names:
        imp = load_spine(path, atlas=atlas, animation=anim, skin=skin, canvas_size=(64, 64),
                         origin=(0, 0))
        plan = build_plan(anim, imp.rig, imp.motion, SakugaSettings(koma=koma, spacing=Spacing.BOTH))
        doc, new = export_document(imp, plan)
        doc["animations"] = {new: doc["animations"][new]}  # only the export is played
        with tempfile.TemporaryDirectory() as tmp:
            exported = Path(tmp) / f"{path.stem}.json"
            exported.write_text(json.dumps(doc))
            try:
                frames = runtime_poses(exported, atlas, skin)["animations"][new]
            except RuntimeError as e:
                results.append(Result(name, anim, note=f"runtime failed: {e}"))
                continue
        res = compare_animation(imp, frames[:plan.n_frames], name, anim, plan.values_at)
        res.frames, res.plan_frames = len(frames), plan.n_frames  # the export's length
        results.append(res)
    return results


def find_atlas(skeleton: Path) -> Path | None:
    """The atlas ``sakuga-render`` finds (`atlas_candidates`), else the one straight atlas
    beside the skeleton (``stretchyman-stretchy-ik-pro.json`` shares ``stretchyman.atlas``)."""
    from sakuga_render.io.spine.images import atlas_candidates
    found = next((c for c in atlas_candidates(skeleton) if c.is_file()), None)
    if found is None:
        straight = sorted(a for a in skeleton.parent.glob("*.atlas") if "-pma" not in a.stem)
        found = straight[0] if len(straight) == 1 else None
    return found


def examples(root: Path) -> list[Path]:
    return sorted(root.glob("*/export/*.json"))


def check_skeleton(path: Path, skin: str | None = None) -> list[Result]:
    """Every animation of one skeleton (one Result with a note if we, or the runtime, refuse it)."""
    from sakuga_render.errors import SakugaError
    from sakuga_render.io.spine import load_spine
    from sakuga_render.io.spine.json_reader import read_skeleton

    name = path.stem if skin is None else f"{path.stem} ({skin})"
    atlas = find_atlas(path)
    try:
        skel = read_skeleton(path)
        load_spine(path, atlas=atlas, animation=None, skin=skin) if atlas else load_spine(path)
    except SakugaError as e:
        return [Result(name, "-", note=f"refused: {str(e).split(': ', 1)[-1][:120]}")]
    if atlas is None:
        return [Result(name, "-", note="no atlas: the runtime's loader needs one")]
    try:
        ref = runtime_poses(path, atlas, skin)
    except RuntimeError as e:
        return [Result(name, "-", note=f"runtime failed: {e}")]
    results = []
    for anim in skel.animation_names:
        imp = load_spine(path, atlas=atlas, animation=anim, skin=skin, canvas_size=(64, 64),
                         origin=(0, 0))
        results.append(compare_animation(imp, ref["animations"][anim], name, anim))
    return results


def markdown(results: list[Result]) -> str:
    """One row per skeleton: its animations and frames, the largest errors, the frames whose
    shown attachment differs (the table of docs/spine.md)."""
    lines = ["| skeleton | animations | frames | bones max err (px) | vertices max err (px) | "
             "attachments differing |", "|---|---:|---:|---:|---:|---:|"]
    names = list(dict.fromkeys(r.skeleton for r in results))
    for name in names:
        rs = [r for r in results if r.skeleton == name]
        if rs[0].note and len(rs) == 1:
            lines.append(f"| {name} | | | {rs[0].note} | | |")
            continue
        bad = [r for r in rs if r.note]
        note = "".join(f" ({r.animation}: {r.note})" for r in bad)
        lines.append(f"| {name}{note} | {len(rs)} | {sum(r.frames for r in rs)} | "
                     f"{max(r.bone_err for r in rs):.1e} | {max(r.vertex_err for r in rs):.1e} | "
                     f"{sum(r.attachment_mismatches for r in rs)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("paths", type=Path, nargs="+",
                   help="the spine-runtimes examples/ folder (its */export/*.json) or skeleton files")
    p.add_argument("--only", action="append", help="skeleton file stem(s) to check")
    p.add_argument("--markdown", action="store_true", help="print a Markdown table at the end")
    p.add_argument("--skin", help="the skin to wear (default: the default skin)")
    p.add_argument("--exports", type=int, metavar="KOMA", default=0,
                   help="instead export every animation on KOMA (spacing both) and compare "
                        "spine-core playing each export with the plan's poses")
    p.add_argument("--runtime", metavar="VERSION",
                   help="play every skeleton with this runtime (3.7, 3.8, 4.0-4.3; default: the "
                        "skeleton's own version)")
    p.add_argument("--spine-runtimes", type=Path, metavar="GITDIR",
                   help="a spine-runtimes git directory, for the spine-ts 3.7 / 3.8 builds")
    p.add_argument("--spine-ts", type=Path, metavar="FILE",
                   help="instead, the spine-ts build (spine-ts/build/spine-core.js of the "
                        "3.7 or 3.8 branch) to play 3.x skeletons with")
    args = p.parse_args(argv)
    if args.spine_runtimes:
        SPINE_RUNTIMES.append(args.spine_runtimes)
    if args.spine_ts:
        SPINE_TS.append(str(args.spine_ts.resolve()))
    if args.runtime:
        RUNTIME_OVERRIDE.append(args.runtime)
    files = [f for root in args.paths for f in (examples(root) if root.is_dir() else [root])
             if not args.only or f.stem in args.only]
    if not files:
        print(f"conformance.py: no skeleton (no */export/*.json under {args.paths[0]})",
              file=sys.stderr)
        return 2
    results: list[Result] = []
    for f in files:
        found = check_exports(f, args.exports, args.skin) if args.exports else \
            check_skeleton(f, args.skin)
        for r in found:
            results.append(r)
            state = r.note or (f"bones {r.bone_err:.1e} px, vertices {r.vertex_err:.1e} px, "
                               f"{r.attachment_mismatches} attachment mismatches")
            if r.plan_frames not in (None, r.frames):
                state += f"; the runtime plays {r.frames} frames, the plan has {r.plan_frames}"
            print(f"{r.skeleton:24s} {r.animation:22s} {r.frames:5d}  {state}", flush=True)
    if args.markdown:
        print(markdown(results))
    return 0 if all(r.ok or r.note for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
