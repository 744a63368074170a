"""Compare sakuga_render's bone world transforms with spine-core 4.2 on local Spine skeletons.

A local check (not run in CI: the official example rigs are not in the
repository). It runs ``examples.mjs`` (Node.js, ``npm ci`` done in this
folder) on the given skeletons, plays every animation with
``sakuga_render.io.spine.load_spine`` at every 24 fps frame (the smooth
playback, physics included) and prints, per skeleton and animation, the
largest difference of any bone's world transform ``(a, b, c, d, x, y)``.

Usage (from the repository root)::

    .venv/bin/python tools/spine_reference/compare_examples.py EXAMPLES/sack/export/sack-pro.json ...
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("skeletons", nargs="+", type=Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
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
