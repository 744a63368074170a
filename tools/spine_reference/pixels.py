"""Our Spine frames against the official spine-canvaskit renderer: PSNR per frame, and speed.

Run (needs Node.js and ``npm ci`` in this folder; not run in CI)::

    python tools/spine_reference/pixels.py SKELETON.json [--atlas A.atlas | --images DIR]
        [--animation NAME ...] [--frames 0-47] [--step N | --samples N] [--size 1280x720]
        [--background transparent]
        [--keep DIR]   (with --keep: sides.FRAME.png, ours | canvaskit | difference x4, for
                        every frame below 40 dB)

For every animation (default: all of the skeleton's) it renders the frames
twice on the same camera and background: with ``sakuga-render spine render
SKELETON --smooth --canvas WxH --origin OX,OY --format png`` (our pipeline,
PNG files, one job) and with ``render.mjs`` (spine-canvaskit, headless), and
prints one line per animation: min and mean PSNR over the frames, our frames
per second and canvaskit's, and (transparent background) how many pixels the
reference covers that ours leaves transparent (`uncovered`: cracks and holes,
the silhouette's 1 px band not counted). The camera is ours: ``--canvas WxH`` centres the
content's bounds (`sakuga_render.io.spine.rig.content_bounds`), which gives
the origin both renderers are then told.

PSNR is over the four channels of the premultiplied 8-bit RGBA (so a
transparent pixel's colour, which no viewer shows, does not count), peak 255;
identical frames count as 99 dB.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))  # this tree's sakuga_render, not an installed one
RENDER_MJS = HERE / "render.mjs"
IDENTICAL_DB = 99.0


def premultiplied(rgba: np.ndarray) -> np.ndarray:
    """Straight 8-bit RGBA -> premultiplied float RGBA on 0..255."""
    a = rgba[..., 3:4].astype(np.float64) / 255.0
    return np.concatenate([rgba[..., :3].astype(np.float64) * a,
                           rgba[..., 3:4].astype(np.float64)], axis=-1)


def psnr(ours: np.ndarray, reference: np.ndarray) -> float:
    """PSNR (dB, peak 255) of two straight RGBA uint8 images, over premultiplied RGBA."""
    if ours.shape != reference.shape:
        raise ValueError(f"sizes differ: {ours.shape} vs {reference.shape}")
    mse = float(np.mean((premultiplied(ours) - premultiplied(reference)) ** 2))
    return IDENTICAL_DB if mse == 0 else min(IDENTICAL_DB, 10 * math.log10(255.0 ** 2 / mse))


#: A pixel's alpha from which it counts as covered (in the reference), and below which
#: it counts as left transparent (in ours)
COVERED_ALPHA = 128
TRANSPARENT_ALPHA = 64


def uncovered(ours: np.ndarray, reference: np.ndarray, band: int = 1) -> np.ndarray:
    """The pixels (a boolean mask) that the reference covers (alpha >= `COVERED_ALPHA`)
    and ours leaves transparent (alpha < `TRANSPARENT_ALPHA`), except a ``band`` px band
    along the reference's silhouette (where anti-aliasing differs): cracks, holes. Both
    straight RGBA uint8 over a transparent background."""
    import cv2

    covered = (reference[..., 3] >= COVERED_ALPHA).astype(np.uint8)
    inner = cv2.erode(covered, np.ones((2 * band + 1, 2 * band + 1), np.uint8),
                      borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    return inner & (ours[..., 3] < TRANSPARENT_ALPHA)


def read_rgba(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


def node_ready() -> str | None:
    """None when node and the pinned packages are installed, else why not (one line)."""
    if shutil.which("node") is None:
        return "node is not installed"
    for pkg in ("@esotericsoftware/spine-canvaskit", "canvaskit-wasm"):
        if not (HERE / "node_modules" / pkg / "package.json").is_file():
            return f"{pkg} is not installed (cd tools/spine_reference && npm ci)"
    return None


@dataclass(frozen=True)
class Camera:
    width: int
    height: int
    origin: tuple[float, float]


def camera(skeleton: Path, *, atlas: Path | None, images: Path | None, animation: str | None,
           size: tuple[int, int], skin: str | None = None) -> Camera:
    """The camera our ``--canvas WxH`` gives the animation (origin: canvas pixel, y down)."""
    from sakuga_render.io.spine import load_spine

    imp = load_spine(skeleton, atlas=atlas, images=images, animation=animation, skin=skin,
                     canvas_size=size)
    m = imp.rig.to_canvas
    return Camera(size[0], size[1], (float(m[0, 2]), float(m[1, 2])))


def parse_background(text: str) -> tuple[int, int, int, int]:
    """``transparent``, ``#RRGGBB`` or ``#RRGGBBAA`` as RGBA."""
    if text == "transparent":
        return (0, 0, 0, 0)
    h = text.lstrip("#")
    rgba = [int(h[i:i + 2], 16) for i in range(0, len(h), 2)]
    return (rgba[0], rgba[1], rgba[2], rgba[3] if len(rgba) > 3 else 255)


def frames_text(frames: list[int]) -> str:
    return ",".join(str(f) for f in frames)


def render_ours(skeleton: Path, out: Path, cam: Camera, *, atlas: Path | None,
                images: Path | None, animation: str | None, spans: list[tuple[int, int]],
                background: str, skin: str | None = None) -> float:
    """Render the frame ranges ``spans`` with our pipeline (smooth, PNG, one job) into
    ``out``; return the seconds the renders took (opening the skeleton not counted)."""
    from sakuga_render import api
    from sakuga_render.formats import InputOptions
    options = InputOptions(atlas=atlas, images=images, animation=animation, skin=skin,
                           canvas=(cam.width, cam.height), origin=cam.origin)
    shot = api.open_shot(skeleton, options=options, smooth=True)
    bg = parse_background(background)
    t0 = time.perf_counter()
    for span in spans:
        api.render_shot(shot, out, formats=("png",), frames=span, name="frame", background=bg,
                        jobs=1, force=True, durable=False)
    return time.perf_counter() - t0


def render_canvaskit(skeleton: Path, out: Path | None, cam: Camera, *, atlas: Path | None,
                     images: Path | None, animation: str | None, frames: list[int],
                     background: str, skin: str | None = None) -> dict:
    """Render with spine-canvaskit (``render.mjs``) into ``out`` (None: draw only, for timing);
    return its timing line (``frames``, ``seconds``, ``encode_seconds``) and ``wall`` seconds."""
    cmd = ["node", str(RENDER_MJS), str(skeleton.resolve()), "--frames", frames_text(frames),
           "--size", f"{cam.width}x{cam.height}", "--origin", f"{cam.origin[0]!r},{cam.origin[1]!r}",
           "--background", background]
    cmd += ["--atlas", str(atlas.resolve())] if atlas is not None else \
        ["--images", str(Path(images or ".").resolve())]
    if animation:
        cmd += ["--animation", animation]
    if skin:
        cmd += ["--skin", skin]
    if out is not None:
        cmd += ["--out", str(out.resolve()), "--name", "frame"]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=HERE)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(done.stderr.strip() or f"render.mjs exited {done.returncode}")
    return {**json.loads(done.stdout.strip().splitlines()[-1]), "wall": wall}


def compare_folders(ours: Path, reference: Path, frames: list[int]) -> list[float]:
    return [psnr(read_rgba(ours / f"frame.{f:04d}.png"), read_rgba(reference / f"frame.{f:04d}.png"))
            for f in frames]


def spread(lo: int, hi: int, n: int) -> list[int]:
    """``n`` frames from ``lo`` to ``hi`` (both included when n > 1), evenly spaced, no repeats."""
    if n <= 1 or hi <= lo:
        return [lo]
    return sorted({round(lo + (hi - lo) * k / (n - 1)) for k in range(n)})


def side_by_side(ours: np.ndarray, reference: np.ndarray) -> Image.Image:
    """Ours | the reference | their difference (x4), over grey so transparency shows."""
    grey = np.full(ours.shape[:2] + (3,), 128.0)

    def over(im: np.ndarray) -> np.ndarray:
        a = im[..., 3:4] / 255.0
        return im[..., :3] * a + grey * (1 - a)

    diff = np.clip(np.abs(premultiplied(ours) - premultiplied(reference))[..., :3] * 4, 0, 255)
    row = np.concatenate([over(ours.astype(np.float64)), over(reference.astype(np.float64)), diff],
                         axis=1)
    return Image.fromarray(np.round(row).astype(np.uint8))


def animation_frames(skeleton: Path, animation: str | None) -> int:
    """The 24 fps frame count of an animation (ours: 0 .. floor(24 d))."""
    from sakuga_render.io.spine import read_animation, read_skeleton
    from sakuga_render.timebase import n_frames_of

    if animation is None:
        return 1
    return n_frames_of(read_animation(read_skeleton(skeleton), animation).duration)


#: The committed spine-canvaskit frames of tests/test_spine_pixels.py: (case, skeleton,
#: ("atlas" | "images", path), animation, frames), paths relative to tests/spine. kumo42 is
#: drawn from the straight-alpha kumo38.atlas: spine-canvaskit ignores an atlas's ``pma``
#: flag (Skia premultiplies the decoded PNG again).
FIXTURES = [("mesh42", "mesh42.json", ("images", "images"), "move", (0, 24)),
            ("clip42", "clip42.json", ("images", "images"), "move", (12, 36)),
            ("seq42", "seq42.json", ("images", "images"), "move", (10, 40)),
            ("kumo42", "kumo42.json", ("atlas", "kumo38.atlas"), "talk", (6, 30)),
            ("fold42", "fold42.json", ("images", "images"), "fold", (18, 24))]
FIXTURE_BACKGROUNDS = {"opaque": "#e9eef4", "transparent": "transparent"}
FIXTURE_SIZE = (1280, 720)


def write_fixtures(folder: Path) -> None:
    """Render `FIXTURES` with spine-canvaskit into ``folder`` (tests/spine/canvaskit):
    ``CASE.BACKGROUND.FRAME.png`` and ``cases.json`` (camera, versions)."""
    spine = folder.parent
    folder.mkdir(parents=True, exist_ok=True)
    cases = []
    for case, skel_rel, (kind, src), anim, frames in FIXTURES:
        skel = spine / skel_rel
        kw = {"atlas": spine / src, "images": None} if kind == "atlas" else \
            {"atlas": None, "images": spine / src}
        cam = camera(skel, animation=anim, size=FIXTURE_SIZE, **kw)
        for label, bg in FIXTURE_BACKGROUNDS.items():
            with tempfile.TemporaryDirectory() as tmp:
                render_canvaskit(skel, Path(tmp), cam, animation=anim, frames=list(frames),
                                 background=bg, **kw)
                for f in frames:
                    shutil.copy(Path(tmp) / f"frame.{f:04d}.png", folder / f"{case}.{label}.{f:04d}.png")
        cases.append({"case": case, "skeleton": skel_rel, kind: src, "animation": anim,
                      "frames": list(frames), "size": list(FIXTURE_SIZE),
                      "origin": list(cam.origin)})
    versions = {p: json.loads((HERE / "node_modules" / p / "package.json").read_text())["version"]
                for p in ("@esotericsoftware/spine-canvaskit", "canvaskit-wasm")}
    (folder / "cases.json").write_text(json.dumps(
        {"renderer": versions, "backgrounds": FIXTURE_BACKGROUNDS, "cases": cases}, indent=1) + "\n")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("skeleton", type=Path, nargs="?")
    p.add_argument("--fixtures", action="store_true",
                   help="write the committed reference frames tests/spine/canvaskit/ instead")
    p.add_argument("--atlas", type=Path)
    p.add_argument("--images", type=Path)
    p.add_argument("--animation", action="append", help="default: every animation")
    p.add_argument("--skin")
    p.add_argument("--frames", help="A-B (default: every frame of each animation)")
    p.add_argument("--step", type=int, default=1, help="compare every N-th frame (default 1)")
    p.add_argument("--samples", type=int, metavar="N",
                   help="compare N frames spread evenly over each animation (first and last "
                        "included) instead of every --step-th")
    p.add_argument("--size", default="1280x720")
    p.add_argument("--background", action="append",
                   help="transparent or #RRGGBB (repeatable; default: both transparent and #e9eef4)")
    p.add_argument("--keep", type=Path, help="keep both renders under this folder")
    args = p.parse_args(argv)
    why = node_ready()
    if why:
        print(f"pixels.py: {why}", file=sys.stderr)
        return 2
    if args.fixtures:
        write_fixtures(HERE.parent.parent / "tests" / "spine" / "canvaskit")
        return 0
    if args.skeleton is None:
        p.error("give a SKELETON (or --fixtures)")
    from sakuga_render.io.spine.images import atlas_candidates
    from sakuga_render.io.spine.json_reader import read_skeleton

    atlas = args.atlas
    if atlas is None and args.images is None:
        atlas = next((c for c in atlas_candidates(args.skeleton) if c.is_file()), None)
        if atlas is None:
            print(f"pixels.py: {args.skeleton}: no atlas found; pass --atlas or --images",
                  file=sys.stderr)
            return 2
    skel = read_skeleton(args.skeleton)
    names = args.animation or list(skel.animation_names) or [None]
    size = tuple(int(v) for v in args.size.split("x"))
    backgrounds = args.background or ["transparent", "#e9eef4"]
    print(f"{'animation':24s} {'background':12s} {'frames':>6s} {'min dB':>7s} {'mean dB':>7s} "
          f"{'ours fps':>8s} {'ck fps':>7s} {'uncov px':>8s}")
    worst = IDENTICAL_DB
    for name in names:
        n = animation_frames(args.skeleton, name)
        lo, hi = (int(v) for v in args.frames.split("-")) if args.frames else (0, n - 1)
        hi = min(hi, n - 1)
        frames = spread(lo, hi, args.samples) if args.samples else list(range(lo, hi + 1, args.step))
        cam = camera(args.skeleton, atlas=atlas, images=args.images, animation=name,
                     size=size, skin=args.skin)  # type: ignore[arg-type]
        for bg in backgrounds:
            with tempfile.TemporaryDirectory() as tmp:
                root = args.keep / f"{name}_{bg.strip('#')}" if args.keep else Path(tmp)
                kw = dict(atlas=atlas, images=args.images, animation=name, background=bg,
                          skin=args.skin)
                spans = [(lo, hi)] if frames == list(range(lo, hi + 1)) else [(f, f) for f in frames]
                ours_s = render_ours(args.skeleton, root / "ours", cam, spans=spans, **kw)
                ck = render_canvaskit(args.skeleton, root / "canvaskit", cam, frames=frames, **kw)
                dbs = compare_folders(root / "ours", root / "canvaskit", frames)
                holes = [int(uncovered(read_rgba(root / "ours" / f"frame.{f:04d}.png"),
                                       read_rgba(root / "canvaskit" / f"frame.{f:04d}.png")).sum())
                         for f in frames] if bg == "transparent" else []
                for f, db in zip(frames, dbs):
                    if args.keep and db < 40:  # ours | canvaskit | difference, to look at
                        side_by_side(read_rgba(root / "ours" / f"frame.{f:04d}.png"),
                                     read_rgba(root / "canvaskit" / f"frame.{f:04d}.png")).save(
                            root / f"sides.{f:04d}.png")
            worst = min(worst, min(dbs))
            print(f"{str(name):24s} {bg:12s} {len(frames):6d} {min(dbs):7.2f} "
                  f"{sum(dbs) / len(dbs):7.2f} {len(frames) / ours_s:8.1f} "
                  f"{len(frames) / (ck['seconds'] + ck['encode_seconds']):7.1f} "
                  f"{sum(holes) if holes else '-':>8}", flush=True)
            if any(holes):
                print("    uncovered: " + ", ".join(f"frame {f} {n} px"
                                                    for f, n in zip(frames, holes) if n))
            if min(dbs) < 40:
                print("    below 40 dB: " + ", ".join(f"frame {f} {db:.1f}"
                                                       for f, db in zip(frames, dbs) if db < 40))
    return 0 if worst >= 40 else 1


if __name__ == "__main__":
    sys.exit(main())
