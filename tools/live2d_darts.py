"""Measure how the eye-ball and brow curves of Live2D motions come out of the sakuga stage.

    .venv/bin/python tools/live2d_darts.py [--koma N] MOTION.motion3.json ...

For every ``ParamEyeBall*`` and ``ParamBrow*`` curve of each motion, the
*quick moves* of the original are the pairs of consecutive curve points, at
most 12 frames (24 fps) apart, whose values differ by more than 5 % of the
curve's range (a Live2D eye-ball or brow pose is keyed point to point). Each
motion is converted with `sakuga-render live2d convert --koma N` into a
scratch folder and the curve it wrote is read back (its value on every frame
of the 24 fps timeline; it must equal the plan's, or the motion is reported).
That written curve is then:

* **a dart** at a quick move when it shows at most 2 new drawings from the
  frame after the first point to the koma after the second (or, if sooner,
  to the frame before the one nearest the next move's first point: that
  frame's drawing is the next move's);
* **short** where one of its holds (a run of equal values) is shorter than
  the koma, other than the shot's first and last.

It prints one line per motion with moves, and a total:
``darts D of Q quick moves, H short holds in C channels of M motions``.
The Cubism sample motions are not in this repository (licence); see
docs/live2d.md, "Gaze and brows", for the measured figures.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from sakuga_render.api import open_shot  # noqa: E402
from sakuga_render.cli import main as cli_main  # noqa: E402
from sakuga_render.io import live2d as l2  # noqa: E402

QUICK_FRAMES = 12
MIN_CHANGE = 0.05
FACE_PREFIXES = ("ParamEyeBall", "ParamBrow", "PARAM_EYE_BALL", "PARAM_BROW")


def _runs(v: np.ndarray) -> list[tuple[int, int]]:
    cut = np.flatnonzero(v[1:] != v[:-1]) + 1
    starts = np.concatenate(([0], cut))
    ends = np.concatenate((cut, [len(v)])) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def converted(path: Path, koma: int, n: int) -> dict:
    """Per frame, the value of every curve that ``live2d convert`` writes for ``path``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / path.name
        with contextlib.redirect_stdout(io.StringIO()):
            code = cli_main(["live2d", "convert", str(path), "-o", str(out), "--koma", str(koma)])
        if code != 0:
            raise SystemExit(f"{path}: live2d convert failed (exit {code})")
        motion = l2.motion_of(l2.read_motion3(out))
    frames = np.arange(n, dtype=np.float64)
    return {ch.target: ch.evaluate(frames) for ch in motion.channels}


def measure(path: Path, koma: int) -> tuple[int, int, int, int]:
    """``(quick moves, darts, short holds, channels)`` of one motion."""
    shot = open_shot(path, koma=koma)
    n = shot.plan.n_frames
    planned = converted(path, koma, n)
    for c in shot.plan.channels:
        if c.target in planned and not np.allclose(planned[c.target], c.values, atol=1e-6):
            print(f"{path.name}: the written {c.target.name} differs from the plan's",
                  file=sys.stderr)
    quick = darts = short = channels = 0
    for ch in shot.motion.channels:
        if ch.target.kind != "parameter" or not ch.target.name.startswith(FACE_PREFIXES):
            continue
        v = planned.get(ch.target)
        if v is None:
            continue
        keys = sorted(set(round(k, 6) for k in ch.key_frames))
        at = ch.evaluate(np.array(keys, dtype=np.float64))
        smooth = ch.evaluate(np.arange(n, dtype=np.float64))
        span = max(float(smooth.max() - smooth.min()), float(np.ptp(at)), 1e-9)
        moves = [(a, b) for (a, ya), (b, yb) in zip(zip(keys, at), zip(keys[1:], at[1:]))
                 if abs(yb - ya) > MIN_CHANGE * span]
        channels += 1
        for k, (a, b) in enumerate(moves):
            if b - a > QUICK_FRAMES or a >= n - 1:
                continue
            quick += 1
            first = int(round(a)) + 1
            last = int(np.ceil(b)) + koma
            if k + 1 < len(moves):
                last = min(last, max(int(round(moves[k + 1][0])) - 1, first))
            last = min(last, n - 1)
            changes = int(np.count_nonzero(v[first:last + 1] != v[first - 1:last]))
            darts += changes <= 2
        short += sum(1 for s, e in _runs(np.asarray(v))
                     if s > 0 and e < n - 1 and e - s + 1 < koma)
    return quick, darts, short, channels


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("motions", nargs="+", type=Path)
    ap.add_argument("--koma", type=int, default=3)
    args = ap.parse_args(argv)
    total = [0, 0, 0, 0]
    used = 0
    for path in args.motions:
        q, d, s, c = measure(path, args.koma)
        if c == 0:
            continue
        used += 1
        print(f"{path.name}: darts {d} of {q} quick moves, {s} short holds in {c} channels")
        total = [t + x for t, x in zip(total, (q, d, s, c))]
    q, d, s, c = total
    print(f"darts {d} of {q} quick moves, {s} short holds in {c} channels of {used} motions "
          f"(on {args.koma}s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
