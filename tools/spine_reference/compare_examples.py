"""Compare sakuga_render's bone world transforms with spine-core 4.2 on local Spine skeletons.

A local check (not run in CI: the official example rigs are not in the
repository). It runs ``examples.mjs`` (Node.js, ``npm ci`` done in this
folder) on the given skeletons, plays every animation with
``sakuga_render.io.spine.load_spine`` at every 24 fps frame (the smooth
playback, physics included) and prints, per skeleton and animation, the
largest difference of any bone's world transform ``(a, b, c, d, x, y)``.

Usage (from the repository root)::

    .venv/bin/python tools/spine_reference/compare_examples.py EXAMPLES/sack/export/sack-pro.json ...

``--exports KOMA`` instead exports every animation with sakuga timing (on
KOMA, spacing ``both``), plays each export with spine-core and prints the
largest difference from the plan's poses (the export's physics is baked).
It writes each export for a moment beside its skeleton (the atlas is found
there).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

from sakuga_render.io.spine import load_spine  # noqa: E402
from sakuga_render.io.spine.skeleton import read_skeleton  # noqa: E402


def compare(skeleton: Path, reference: dict) -> list[tuple[str, int, float]]:
    """``(animation, frames, largest error)`` for every animation of ``skeleton``."""
    out = []
    for name, frames in reference["animations"].items():
        imp = load_spine(skeleton, animation=name)
        rig, motion = imp.rig, imp.motion
        assert [b.name for b in rig.bones] == reference["bones"]
        assert motion.n_frames == len(frames), (name, motion.n_frames, len(frames))
        t = np.arange(motion.n_frames, dtype=np.float64)
        curves = {c.target: c.evaluate(t) for c in motion.channels}
        worst = 0.0
        active = np.array(rig.active_bones)
        for f, expected in enumerate(frames):
            world = np.array(rig.world({k: float(v[f]) for k, v in curves.items()}))
            worst = max(worst, float(np.abs(world - np.array(expected))[active].max()))
        out.append((name, len(frames), worst))
    return out


def compare_exports(skeletons: list[Path], koma: int, tmp: Path) -> float:
    """Export every animation with sakuga timing (``koma``, spacing ``both``), play each export
    with spine-core and print the largest difference from the plan's poses."""
    from sakuga_render.io.spine import export_document
    from sakuga_render.plan import build_plan
    from sakuga_render.shot import SakugaSettings
    from sakuga_render.timing import Spacing

    worst = 0.0
    for sk in skeletons:
        for name in read_skeleton(sk).animation_names:
            imp = load_spine(sk, animation=name)
            plan = build_plan(name, imp.rig, imp.motion, SakugaSettings(koma=koma,
                                                                        spacing=Spacing.BOTH))
            doc, new = export_document(imp, plan)
            doc["animations"] = {new: doc["animations"][new]}  # only the export is played
            stem = f"{sk.stem}__{len(list(tmp.iterdir()))}"
            out = sk.parent / f"{stem}.json"  # beside the atlas, found as STEM.atlas
            atlas = next(p for p in (sk.with_suffix(".atlas"), sk.with_name(
                sk.stem.rsplit("-", 1)[0] + ".atlas")) if p.is_file())
            (sk.parent / f"{stem}.atlas").write_text(atlas.read_text())
            out.write_text(json.dumps(doc))
            try:
                subprocess.run(["node", str(HERE / "examples.mjs"), str(tmp), str(out)],
                               check=True, cwd=HERE, capture_output=True)
            finally:
                out.unlink()
                (sk.parent / f"{stem}.atlas").unlink()
            ref = json.loads((tmp / f"{stem}.bones.json").read_text())["animations"][new]
            err = max(float(np.abs(np.array(imp.rig.world(plan.values_at(f))) -
                                   np.array(ref[f]))[np.array(imp.rig.active_bones)].max())
                      for f in range(min(plan.n_frames, len(ref))))  # (ends at its last key)
            worst = max(worst, err)
            print(f"{sk.name}: {new} (koma {koma}, both): spine-core playing the export vs the "
                  f"plan, max bone error {err:.2e}")
    return worst


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("skeletons", nargs="+", type=Path)
    ap.add_argument("--exports", type=int, metavar="KOMA", default=0,
                    help="also export every animation on KOMA (spacing both) and compare the "
                         "runtime playing the export with the plan")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.exports:
            print(f"largest export error: {compare_exports(args.skeletons, args.exports, Path(tmp)):.2e}")
            return 0
        subprocess.run(["node", str(HERE / "examples.mjs"), tmp, *map(str, args.skeletons)],
                       check=True, cwd=HERE)
        worst = 0.0
        for sk in args.skeletons:
            ref = json.loads((Path(tmp) / sk.name.replace(".json", ".bones.json")).read_text())
            n_physics = len(read_skeleton(sk).physics)
            for name, n, err in compare(sk, ref):
                worst = max(worst, err)
                print(f"{sk.name}: {name}: {n} frames, {n_physics} physics constraints, "
                      f"max bone error {err:.2e}")
        print(f"largest error: {worst:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
