"""Rendering a plan to image sequences: pose, composite, encode, write.

The renderer pays for drawings, not frames: consecutive frames whose whole
pose (every part's matrix, drawing, opacity and order) is equal form a *run*;
a run is composited and encoded once, and its bytes are written under every
frame name of the run (copied, or hard-linked with ``link=True``). Runs are
rendered in order by ``jobs`` worker processes (``spawn`` start method), at
most a few runs in flight, so memory stays flat whatever the shot's length;
the output is byte-identical whatever ``jobs`` is.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import OutputError
from .io.atomic import atomic_path, write_bytes
from .io.images import (EXR_COMPRESSIONS, FORMATS, encode_png, ensure_output_folder, frame_path,
                        set_exr_frame, write_exr)
from .plan import Plan
from .pose import Pose, evaluate_pose
from .raster import composite, load_sources, to_linear_premultiplied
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
    jobs: int = 1
    link: bool = False


@dataclass
class RenderSummary:
    """What a render did: frames written, distinct drawings rendered, files, time."""

    frames: int = 0
    drawings: int = 0
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0

    def line(self, out_dir: Path) -> str:
        fps = self.frames / self.seconds if self.seconds > 0 else 0.0
        return (f"rendered {self.frames} frames ({self.drawings} distinct drawings): "
                f"{len(self.files)} files in {out_dir} in {self.seconds:.1f} s ({fps:.1f} fps)")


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
    """Frame size in pixels at a proxy scale."""
    w, h = rig.canvas.width, rig.canvas.height
    return max(1, round(w * proxy_scale)), max(1, round(h * proxy_scale))


def check_options(opts: RenderOptions) -> None:
    """Validate render options (raise `OutputError` naming the flag)."""
    if not 0.0 < opts.proxy_scale <= 1.0:
        raise OutputError(f"--scale {opts.proxy_scale:g}: expected a factor in (0, 1]")
    if not 0 <= opts.png_level <= 9:
        raise OutputError(f"--png-level {opts.png_level}: expected 0 (fastest) to 9 (smallest)")
    if opts.exr_compression not in EXR_COMPRESSIONS:
        raise OutputError(f"--exr-compression: unknown '{opts.exr_compression}'; choose from "
                          f"{', '.join(EXR_COMPRESSIONS)}")
    if opts.jobs < 1:
        raise OutputError(f"--jobs {opts.jobs}: expected 1 or more worker processes")


# -- the per-drawing work (runs in a worker process, or inline for jobs=1) ------

@dataclass(frozen=True)
class _Setup:
    rig: Rig
    size: tuple[int, int]
    background: tuple[int, int, int, int]
    png_level: int
    exr_compression: str
    link: bool


_WORKER: dict = {}


def _init_worker(setup: _Setup) -> None:
    """Decode, pad and premultiply every part image once per process."""
    _WORKER["setup"] = setup
    rig, size = setup.rig, setup.size
    _WORKER["sources"] = load_sources(rig, min(size[0] / rig.canvas.width,
                                               size[1] / rig.canvas.height))


def _render_run(pose: Pose, frame: int, paths: list[dict[str, Path]]) -> int:
    """Composite and encode one drawing; write it under every frame name of its run."""
    setup: _Setup = _WORKER["setup"]
    rgba8 = composite(pose, _WORKER["sources"], setup.size, setup.background)
    first = paths[0]
    png = None
    if "png" in first:
        png = encode_png(rgba8, setup.png_level)
        write_bytes(first["png"], png)
    if "exr" in first:
        write_exr(first["exr"], to_linear_premultiplied(rgba8), frame=frame,
                  compression=setup.exr_compression, fps=setup.rig.canvas.fps)
    if len(paths) > 1:
        # a held drawing: the same bytes under the other frames' names (an EXR
        # copy only gets its own frame number patched into the header)
        exr = first["exr"].read_bytes() if "exr" in first and not setup.link else None
        for k, other in enumerate(paths[1:], start=1):
            for ext, path in other.items():
                if setup.link:
                    _link(first[ext], path)
                elif ext == "png":
                    write_bytes(path, png)
                else:
                    write_bytes(path, set_exr_frame(exr, frame + k))
    return len(paths)


def _link(src: Path, dst: Path) -> None:
    with atomic_path(dst) as tmp:
        os.link(src, tmp)


# -- the driver -----------------------------------------------------------------

def _runs(rig: Rig, plan: Plan, root: np.ndarray, first: int, last: int
          ) -> Iterator[tuple[Pose, int, int]]:
    """Consecutive frames with equal poses, as ``(pose, first_frame, last_frame)``."""
    run_pose, run_fp, run_start = None, None, first
    for i in range(first, last + 1):
        pose = evaluate_pose(rig, plan.values_at(i), root)
        fp = pose.fingerprint()
        if fp != run_fp:
            if run_pose is not None:
                yield run_pose, run_start, i - 1
            run_pose, run_fp, run_start = pose, fp, i
    if run_pose is not None:
        yield run_pose, run_start, last


def render(rig: Rig, plan: Plan, opts: RenderOptions,
           progress: Callable[[int], None] | None = None) -> RenderSummary:
    """Render ``opts.frames`` of ``plan`` into ``opts.out_dir``; return what was written.

    ``progress``, if given, is called with the number of frames finished each
    time a run of frames is written.
    """
    check_options(opts)
    start = time.perf_counter()
    first, last = opts.frames if opts.frames is not None else (0, plan.n_frames - 1)
    size = output_size(rig, opts.proxy_scale)
    root = scale_matrix(size[0] / rig.canvas.width, size[1] / rig.canvas.height)
    background = opts.background if opts.background is not None else rig.canvas.background
    setup = _Setup(rig, size, background, opts.png_level, opts.exr_compression, opts.link)
    name = opts.name or plan.name
    out = ensure_output_folder(opts.out_dir)
    summary = RenderSummary()

    def paths_of(a: int, b: int) -> list[dict[str, Path]]:
        return [{ext: frame_path(out, name, i, ext) for ext in opts.formats}
                for i in range(a, b + 1)]

    def done(paths: list[dict[str, Path]]) -> None:
        summary.drawings += 1
        summary.frames += len(paths)
        for p in paths:
            summary.files.extend(p.values())
        if progress is not None:
            progress(len(paths))

    if opts.jobs == 1:
        _init_worker(setup)
        try:
            for pose, a, b in _runs(rig, plan, root, first, last):
                paths = paths_of(a, b)
                _render_run(pose, a, paths)
                done(paths)
        finally:
            _WORKER.clear()
    else:
        ctx = multiprocessing.get_context("spawn")
        window = 2 * opts.jobs  # runs in flight: bounded, so memory stays flat
        with ProcessPoolExecutor(opts.jobs, mp_context=ctx, initializer=_init_worker,
                                 initargs=(setup,)) as pool:
            pending: deque[tuple[Future, list[dict[str, Path]]]] = deque()
            try:
                for pose, a, b in _runs(rig, plan, root, first, last):
                    paths = paths_of(a, b)
                    pending.append((pool.submit(_render_run, pose, a, paths), paths))
                    while len(pending) >= window:
                        fut, p = pending.popleft()
                        fut.result()
                        done(p)
                while pending:
                    fut, p = pending.popleft()
                    fut.result()
                    done(p)
            except BaseException:
                for fut, _ in pending:
                    fut.cancel()
                raise
    summary.seconds = time.perf_counter() - start
    return summary


def render_frame(rig: Rig, plan: Plan, frame: int, proxy_scale: float = 1.0,
                 background: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Render one frame in memory as straight-alpha uint8 RGBA (for tests and previews)."""
    size = output_size(rig, proxy_scale)
    root = scale_matrix(size[0] / rig.canvas.width, size[1] / rig.canvas.height)
    sources = load_sources(rig, min(size[0] / rig.canvas.width, size[1] / rig.canvas.height))
    pose = evaluate_pose(rig, plan.values_at(frame), root)
    bg = background if background is not None else rig.canvas.background
    return composite(pose, sources, size, bg)
