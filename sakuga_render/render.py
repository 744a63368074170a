"""Rendering a plan to image sequences: pose, composite, encode, write, frame by frame.

Frames are streamed to disk one at a time (memory does not grow with the
shot's length). When a frame's pose equals the previous frame's (a held
drawing) it is not composited or encoded again: the previous frame's bytes
are written under the new frame's name.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import OutputError
from .io.atomic import write_bytes
from .io.images import EXR_COMPRESSIONS, FORMATS, encode_png, ensure_output_folder, frame_path, write_exr
from .plan import Plan
from .pose import evaluate_pose
from .raster import composite, load_sources, to_linear_premultiplied, to_straight_rgba8
from .rig import Rig
from .transform import scale as scale_matrix


@dataclass(frozen=True)
class RenderOptions:
    """Where and how to write frames."""

    out_dir: Path
    formats: tuple[str, ...] = ("png", "exr")
    frames: tuple[int, int] | None = None  # inclusive range; None = the whole shot
    proxy_scale: float = 1.0
    png_level: int = 1
    exr_compression: str = "zip"
    name: str | None = None
    background: tuple[int, int, int, int] | None = None


@dataclass
class RenderSummary:
    frames: int = 0
    drawings: int = 0
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0

    def line(self, out_dir: Path) -> str:
        return (f"rendered {self.frames} frames ({self.drawings} distinct drawings): "
                f"{len(self.files)} files in {out_dir} in {self.seconds:.1f} s")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"png,exr"`` -> ``("png", "exr")``; an unknown format is an `OutputError`."""
    formats = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    for f in formats:
        if f not in FORMATS:
            raise OutputError(f"--format: unknown format '{f}'; choose from {', '.join(FORMATS)}")
    if not formats:
        raise OutputError(f"--format is empty; choose from {', '.join(FORMATS)}")
    return tuple(dict.fromkeys(formats))


def parse_frames(text: str, n_frames: int) -> tuple[int, int]:
    """``"A-B"`` or ``"A"`` -> an inclusive range inside the shot."""
    parts = text.split("-")
    try:
        if len(parts) == 1:
            a = b = int(parts[0])
        elif len(parts) == 2:
            a, b = int(parts[0]), int(parts[1])
        else:
            raise ValueError
    except ValueError:
        raise OutputError(f"--frames '{text}': expected A-B (e.g. 0-100) or one frame") from None
    if not (0 <= a <= b <= n_frames - 1):
        raise OutputError(f"--frames {text} is outside the shot (frames 0-{n_frames - 1}) or "
                          "ends before it starts")
    return a, b


def output_size(rig: Rig, proxy_scale: float) -> tuple[int, int]:
    w, h = rig.canvas.width, rig.canvas.height
    return max(1, round(w * proxy_scale)), max(1, round(h * proxy_scale))


def check_options(opts: RenderOptions) -> None:
    if not 0.0 < opts.proxy_scale <= 1.0:
        raise OutputError(f"--scale {opts.proxy_scale:g}: expected a factor in (0, 1]")
    if not 0 <= opts.png_level <= 9:
        raise OutputError(f"--png-level {opts.png_level}: expected 0 (fastest) to 9 (smallest)")
    if opts.exr_compression not in EXR_COMPRESSIONS:
        raise OutputError(f"--exr-compression: unknown '{opts.exr_compression}'; choose from "
                          f"{', '.join(EXR_COMPRESSIONS)}")


def render(rig: Rig, plan: Plan, opts: RenderOptions, progress=None) -> RenderSummary:
    """Render ``opts.frames`` of ``plan`` into ``opts.out_dir``; return what was written.

    ``progress``, if given, is called with each finished frame number.
    """
    check_options(opts)
    start = time.perf_counter()
    first, last = opts.frames if opts.frames is not None else (0, plan.n_frames - 1)
    size = output_size(rig, opts.proxy_scale)
    root = scale_matrix(size[0] / rig.canvas.width, size[1] / rig.canvas.height)
    sources = load_sources(rig, min(size[0] / rig.canvas.width, size[1] / rig.canvas.height))
    background = opts.background if opts.background is not None else rig.canvas.background
    name = opts.name or plan.name
    out = ensure_output_folder(opts.out_dir)

    summary = RenderSummary()
    prev_fp: bytes | None = None
    prev_files: dict[str, Path] = {}
    prev_png: bytes | None = None
    for i in range(first, last + 1):
        pose = evaluate_pose(rig, plan.values_at(i), root)
        fp = pose.fingerprint()
        files = {ext: frame_path(out, name, i, ext) for ext in opts.formats}
        if fp == prev_fp:
            for ext, path in files.items():
                if ext == "png" and prev_png is not None:
                    write_bytes(path, prev_png)
                else:
                    _copy(prev_files[ext], path)
        else:
            summary.drawings += 1
            rgba8 = to_straight_rgba8(composite(pose, sources, size, background))
            if "png" in files:
                prev_png = encode_png(rgba8, opts.png_level)
                write_bytes(files["png"], prev_png)
            if "exr" in files:
                write_exr(files["exr"], to_linear_premultiplied(rgba8), frame=i,
                          compression=opts.exr_compression, fps=rig.canvas.fps)
        prev_fp, prev_files = fp, files
        summary.frames += 1
        summary.files.extend(files.values())
        if progress is not None:
            progress(i)
    summary.seconds = time.perf_counter() - start
    return summary


def _copy(src: Path, dst: Path) -> None:
    data = src.read_bytes()
    write_bytes(dst, data)


def render_frame(rig: Rig, plan: Plan, frame: int, proxy_scale: float = 1.0,
                 background: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Render one frame in memory as straight-alpha uint8 RGBA (for tests and previews)."""
    size = output_size(rig, proxy_scale)
    root = scale_matrix(size[0] / rig.canvas.width, size[1] / rig.canvas.height)
    sources = load_sources(rig, min(size[0] / rig.canvas.width, size[1] / rig.canvas.height))
    pose = evaluate_pose(rig, plan.values_at(frame), root)
    bg = background if background is not None else rig.canvas.background
    return to_straight_rgba8(composite(pose, sources, size, bg))
