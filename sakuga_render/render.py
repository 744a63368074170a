"""Rendering a plan to image sequences: pose, composite, encode, write.

The renderer pays for drawings, not frames: consecutive frames whose whole
pose (every part's matrix, drawing, opacity and order) is equal form a *run*;
a run is composited and encoded once, and its bytes are written under every
frame name of the run (copied, or hard-linked with ``link=True``). Runs are
rendered in order by ``jobs`` worker processes (forked where that is safe, so
they inherit the decoded part images; spawned otherwise), at most a few runs
in flight, so memory stays flat whatever the shot's length; the output is
byte-identical whatever ``jobs`` is.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import OutputError
from .frames import FrameSource, output_size
from .interfaces import RenderableRig
from .io.atomic import atomic_path, write_bytes
from .io.images import ensure_output_folder, frame_path
from .io.manifest import Manifest, check_folder, inputs_hash, manifest_path, stale_temporaries
from .names import name_problem
from .io.frame_check import whole_frames
from .io.overwrite import check_render_folder
from .io.writers import WRITERS, FrameWriter, WriterOptions, make_writers
from .limits import MAX_JOBS
from .plan import Plan
from .pose import Pose
from .timebase import FPS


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
    resume: bool = False
    force: bool = False
    source: str = ""  # what the frames are of (the shot file, or rig + motion): the manifest's id
    start_number: int = 0  # file number of the shot's frame 0 (Blender and others count from 1)
    png_encoder: str = "fpng"  # or "pillow" (zlib at png_level; the PNG bytes differ, not the pixels)
    inputs: tuple[Path, ...] = ()  # input files besides the rig's own (shot, motion, audio)
    durable: bool = True  # fsync every file and its folder on rename (see io/atomic.py)


@dataclass
class RenderSummary:
    """What a render did: frames written, distinct drawings rendered, files, time."""

    frames: int = 0
    drawings: int = 0
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0
    skipped: int = 0  # frames already complete (--resume)
    total: int = 0  # frames asked for
    notes: list[str] = field(default_factory=list)

    def line(self, out_dir: Path) -> str:
        fps = self.frames / self.seconds if self.seconds > 0 else 0.0
        resumed = f", {self.skipped} already complete" if self.skipped else ""
        return (f"rendered {self.frames} frames ({self.drawings} distinct drawings{resumed}): "
                f"{len(self.files)} files in {out_dir} in {self.seconds:.1f} s ({fps:.1f} fps)")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"png,exr"`` -> ``("png", "exr")``; an unknown format is an `OutputError`."""
    formats = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    for f in formats:
        if f not in WRITERS:
            raise OutputError(f"--format: unknown format '{f}'; choose from {', '.join(WRITERS)}")
    if not formats:
        raise OutputError(f"--format is empty; choose from {', '.join(WRITERS)}")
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
    check_frames(a, b, n_frames, f"--frames {text}")
    return a, b


def check_frames(first: int, last: int, n_frames: int, shown: str | None = None) -> None:
    """Refuse a frame range ``first..last`` (inclusive) that is not inside the shot's frames
    ``0 .. n_frames - 1`` or ends before it starts (`OutputError`; ``shown``: how the user
    wrote it, default ``frames FIRST-LAST``)."""
    shown = shown or f"frames {first}-{last}"
    whole = all(isinstance(f, (int, np.integer)) and not isinstance(f, bool) for f in (first, last))
    if not (whole and 0 <= first <= last <= n_frames - 1):
        raise OutputError(f"{shown} is outside the shot (frames 0-{n_frames - 1}) or ends "
                          "before it starts")


def _writer_options(opts: RenderOptions, rig: RenderableRig) -> WriterOptions:
    return WriterOptions(opts.png_level, opts.exr_compression, rig.canvas.fps, opts.png_encoder)


def check_jobs(jobs: int) -> None:
    """Refuse a worker count (``--jobs``, of ``render`` and ``farm``) outside 1..`MAX_JOBS`."""
    if not 1 <= jobs <= MAX_JOBS:
        raise OutputError(f"--jobs {jobs}: expected 1 to {MAX_JOBS} worker processes")


def check_options(opts: RenderOptions) -> None:
    """Validate render options (raise `OutputError` naming the flag)."""
    if not 0.0 < opts.proxy_scale <= 1.0:
        raise OutputError(f"--scale {opts.proxy_scale:g}: expected a factor in (0, 1]")
    # the frame rate is no flag (no writer checks it): the project's own
    options = WriterOptions(opts.png_level, opts.exr_compression, FPS, opts.png_encoder)
    for writer in WRITERS.values():  # every output flag is checked, whichever formats are asked
        writer.configure(options)
    make_writers(opts.formats, options)
    check_jobs(opts.jobs)
    if opts.name is not None and (problem := name_problem(opts.name)) is not None:
        raise OutputError(f"--name '{opts.name}' {problem}")


# -- the per-drawing work (runs in a worker process, or inline for jobs=1) ------

@dataclass(frozen=True)
class _Setup:
    rig: RenderableRig
    plan: Plan
    size: tuple[int, int]
    background: tuple[int, int, int, int]
    writers: tuple[FrameWriter, ...]
    link: bool
    durable: bool = True


_WORKER: dict = {}


def _load_worker(setup: _Setup) -> None:
    """Decode, pad and premultiply every part image (and background painting) of ``setup`` once,
    for the runs this process renders (`_render_run`)."""
    _WORKER["setup"] = setup
    source = FrameSource(setup.rig, setup.plan, setup.size, background=setup.background)
    source.sources  # noqa: B018 - load the part images now, once per process
    if source.camera:
        source.paintings  # noqa: B018
    _WORKER["source"] = source


def _die_with(parent: int) -> None:
    """Have the kernel kill this worker when its render process dies (Linux).

    A worker ignores SIGTERM and SIGINT (the render stops it between drawings), so
    a render killed outright (SIGKILL, out of memory) would leave it waiting forever
    on the result pipe its sibling workers still hold open."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # it died before the request was made
        os._exit(1)


def _init_worker(setup: _Setup | None, worker: bool = False, parent: int | None = None) -> None:
    """Start a render process: load ``setup`` (None: a forked worker inherited it loaded);
    a worker of the process ``parent`` dies with it (`_die_with`)."""
    if worker:
        if parent is not None:
            _die_with(parent)
        # Ctrl-C reaches the whole process group: a worker finishes its drawing and the
        # parent decides when to stop
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        import cv2
        cv2.setNumThreads(1)  # one thread per worker process (the output is the same)
    if setup is not None:
        _load_worker(setup)


#: Libraries with thread pools of their own that a forked child must not inherit in use
#: (a forked worker would wait forever for a pool thread that does not exist in it).
FORK_UNSAFE_MODULES = ("cv2", "OpenImageIO", "OpenEXR")


def start_method() -> str:
    """How `render` starts its worker processes: ``fork`` where that is safe, so workers inherit
    the imported modules and the decoded part images instead of importing and decoding again;
    ``spawn`` otherwise. Safe means Linux, no other Python thread running, and none of
    `FORK_UNSAFE_MODULES` imported yet (the command line's render never imports them before
    its workers start; a program that composited in-process before has)."""
    if (sys.platform == "linux" and threading.active_count() == 1
            and not any(m in sys.modules for m in FORK_UNSAFE_MODULES)
            and "fork" in multiprocessing.get_all_start_methods()):
        return "fork"
    return "spawn"


def _render_run(pose: Pose, header: int) -> dict[str, bytes]:
    """Composite and encode one drawing (in a worker process): its files' bytes by format."""
    return _encode_run(_WORKER["setup"], _WORKER["source"], pose, header)


def _encode_run(setup: _Setup, source: FrameSource, pose: Pose, header: int
                ) -> dict[str, bytes]:
    """The bytes of the run's first file in every format, with frame number ``header``
    (`header_frame`; `_write_files` writes them)."""
    rgba8 = source.composite(pose)
    return {w.name: w.encode(rgba8, header) for w in setup.writers}


def header_frame(source: FrameSource, pose: Pose, start: int, frames: list[int], first: int,
                 link: bool) -> int:
    """The frame number the encoded drawing of a run carries (the EXR ``sakuga:frame``).

    A run ``start..`` of equal poses writes ``frames`` (its frames of this render). Copied
    frames carry their own numbers: the first is ``frames[0]``. Linked frames are all the one
    file of the run's first frame in a whole render, so its number is carried: ``start``,
    or, for the run a render of ``first..`` begins inside, the frame its poses started at
    before ``first``. So a frame range, a resumed render and a farm chunk write the bytes
    of the whole render."""
    if not link:
        return frames[0]
    origin = start
    if start == first:
        fingerprint = pose.fingerprint()
        repeats = source.plan.repeats_previous
        while origin > 0 and (repeats[origin]
                              or source.pose(origin - 1).fingerprint() == fingerprint):
            origin -= 1
    return origin


def _write_files(setup: _Setup, encoded: dict[str, bytes], frames: list[int],
                 paths: list[dict[str, Path]]) -> int:
    """Write a run's encoded drawing under every frame name of the run."""
    first = paths[0]
    for w in setup.writers:
        write_bytes(first[w.name], encoded[w.name], durable=setup.durable)
    # a held drawing: the same drawing under the other frames' names (re-targeted to
    # each frame number: an EXR copy gets its own frame number in the header), or linked
    for frame, other in zip(frames[1:], paths[1:]):
        for w in setup.writers:
            if setup.link:
                _link(first[w.name], other[w.name], setup.durable)
            else:
                write_bytes(other[w.name], w.retarget(encoded[w.name], frame),
                            durable=setup.durable)
    return len(paths)


#: Threads writing files (each write waits for its fsync: several overlap on the disk).
WRITE_THREADS = 4


class _RunWriter:
    """Writes encoded runs' files in background threads of the rendering process, so the
    disk's waits (fsync) overlap each other and the next drawings' compositing.

    ``done(frames, paths)`` is called in this thread, for each run in the order submitted,
    once all its files are in place; at most ``window`` runs wait to be written.
    """

    def __init__(self, setup: _Setup, done: Callable[[list[int], list[dict[str, Path]]], None],
                 window: int = 2 * WRITE_THREADS):
        from concurrent.futures import ThreadPoolExecutor

        self.setup, self.done, self.window = setup, done, window
        self.pool = ThreadPoolExecutor(WRITE_THREADS, thread_name_prefix="sakuga-write")
        self.pending: deque[tuple[Future, list[int], list[dict[str, Path]]]] = deque()

    def submit(self, encoded: dict[str, bytes], frames: list[int],
               paths: list[dict[str, Path]]) -> None:
        self.pending.append((self.pool.submit(_write_files, self.setup, encoded, frames, paths),
                             frames, paths))
        self.collect(limit=self.window)

    def collect(self, limit: int | None = None) -> None:
        """Report the runs whose files are written, in order; first wait until fewer than
        ``limit`` runs are pending (0: until none is)."""
        while self.pending:
            fut, frames, paths = self.pending[0]
            if not fut.done() and (limit is None or len(self.pending) < limit):
                return
            fut.result()  # a write's error (disk full) is raised here
            self.pending.popleft()
            self.done(frames, paths)

    def close(self) -> None:
        """Wait for every pending run (each reported as it completes), then stop the threads."""
        try:
            self.collect(limit=0)
        finally:
            self.pool.shutdown(wait=True, cancel_futures=True)


def _link(src: Path, dst: Path, durable: bool = True) -> None:
    with atomic_path(dst, durable=durable) as tmp:
        os.link(src, tmp)


#: Input files that are not images (a Spine skeleton and its atlas).
_NOT_IMAGES = (".json", ".atlas", ".txt", ".skel", ".bytes")


def _check_images_decode(rig: RenderableRig) -> None:
    """Raise `ImageError` unless every image the rig reads decodes (see `sakuga_render.part_images`)."""
    from .part_images import ImageTooLarge, UnreadableImage, ensure_decodes, refusal
    from .rig import MAX_IMAGE_PIXELS

    for path in rig.input_files():
        if Path(path).suffix.lower() in _NOT_IMAGES:
            continue
        try:
            ensure_decodes(path, MAX_IMAGE_PIXELS)
        except (ImageTooLarge, UnreadableImage) as exc:
            raise refusal(path, exc, MAX_IMAGE_PIXELS) from None


# -- the driver -----------------------------------------------------------------

class Interrupted(KeyboardInterrupt):
    """The render was asked to stop (Ctrl-C or SIGTERM); complete frames are kept."""

    def __init__(self, exit_code: int = 130):
        super().__init__(exit_code)
        self.exit_code = exit_code


def render(rig: RenderableRig, plan: Plan, opts: RenderOptions,
           progress: Callable[[int], None] | None = None,
           stop: Callable[[], int] | None = None) -> RenderSummary:
    """Render ``opts.frames`` of ``plan`` into ``opts.out_dir``; return what was written.

    A manifest in the folder records the inputs' digest and the completed
    frames as runs finish; with ``opts.resume`` frames already complete for the
    same inputs are skipped. ``progress``, if given, is called with the number
    of frames finished each time a run of frames is written. ``stop``, if given,
    is polled between runs: when it returns an exit code (non-zero), the runs
    being written are finished, the manifest is saved and `Interrupted` is
    raised with that code. A KeyboardInterrupt is handled the same way.
    """
    check_options(opts)
    start = time.perf_counter()
    first, last = opts.frames if opts.frames is not None else (0, plan.n_frames - 1)
    check_frames(first, last, plan.n_frames)  # before anything is written
    size = output_size(rig, opts.proxy_scale)
    background = opts.background if opts.background is not None else rig.canvas.background
    writers = make_writers(opts.formats, _writer_options(opts, rig))
    setup = _Setup(rig, plan, size, background, writers, opts.link, opts.durable)
    frames_of = FrameSource(rig, plan, size, background=background)
    name = opts.name if opts.name is not None else plan.name
    if (problem := name_problem(name)) is not None:
        raise OutputError(f"the shot's name '{name}' {problem}, or give --name",
                          file=opts.source or None)
    out = Path(opts.out_dir)
    check_render_folder(out, name, [*rig.input_files(), *opts.inputs])
    check_folder(out, name, opts.source, opts.force)
    # every image proven to decode before any output exists (those the rig's loader decoded
    # cost nothing), so a broken one is refused now, not in a worker after the folder and the
    # manifest are written
    _check_images_decode(rig)
    digest = output_digest(rig, plan, opts)
    out = ensure_output_folder(out)
    summary = RenderSummary(total=last - first + 1)
    face = plan.mouth_summary()
    if face is not None:
        summary.notes.append(f"the mouth ({face['phase']} phase): {face['new_image_frames']} of "
                             f"{plan.n_frames} frames show a new image, the body has "
                             f"{face['body_drawings']} drawings")

    def paths_of(frame: int) -> dict[str, Path]:
        return {w.name: frame_path(out, name, frame + opts.start_number, w.suffix)
                for w in writers}

    previous = Manifest.load(manifest_path(out, name))
    done_before: set[int] = set()
    if opts.resume and previous is not None:
        if previous.inputs == digest:  # each kept frame's files re-checked (io/frame_check)
            done_before = whole_frames((f for f in previous.completed if first <= f <= last),
                                       lambda f: paths_of(f).values(), size)
        else:
            summary.notes.append("the inputs or settings changed since the last render: "
                                 "rendering every frame again")
    for tmp in stale_temporaries(out, name):
        tmp.unlink(missing_ok=True)
    keep = previous.completed if previous is not None and previous.inputs == digest else set()
    manifest = Manifest(opts.source, name, digest, [first, last], list(opts.formats),
                        set(keep) | done_before)
    manifest.save(out)
    summary.skipped = len(done_before)
    if progress is not None and done_before:
        progress(len(done_before))

    def work() -> Iterator[tuple[Pose, int, list[int], list[dict[str, Path]]]]:
        for pose, a, b in frames_of.runs(first, last):
            frames = [i for i in range(a, b + 1) if i not in done_before]
            if frames:
                yield (pose, header_frame(frames_of, pose, a, frames, first, opts.link), frames,
                       [paths_of(i) for i in frames])

    last_save = [time.monotonic()]

    def done(frames: list[int], paths: list[dict[str, Path]]) -> None:
        summary.drawings += 1
        summary.frames += len(paths)
        for p in paths:
            summary.files.extend(p.values())
        manifest.completed.update(frames)
        if time.monotonic() - last_save[0] > 0.5:
            manifest.save(out)
            last_save[0] = time.monotonic()
        if progress is not None:
            progress(len(paths))

    stop = stop or (lambda: 0)
    writer = _RunWriter(setup, done)
    try:
        try:
            if opts.jobs == 1:
                _load_worker(setup)
                try:
                    for pose, header, frames, paths in work():
                        writer.submit(_render_run(pose, header), frames, paths)
                        if stop():
                            raise Interrupted(stop())
                finally:
                    _WORKER.clear()
            else:
                _render_parallel(setup, opts.jobs, work(), writer, stop)
        finally:
            writer.close()  # the runs encoded are written, also on an interrupt
    finally:
        manifest.save(out)  # also on an interrupt or an error: what is complete is recorded
        summary.seconds = time.perf_counter() - start
    return summary


def output_digest(rig: RenderableRig, plan: Plan, opts: RenderOptions) -> str:
    """The manifest's digest of everything the frames' bytes depend on, for these options."""
    size = output_size(rig, opts.proxy_scale)
    background = opts.background if opts.background is not None else rig.canvas.background
    return inputs_hash(rig, plan, {
        "formats": list(opts.formats), "size": list(size), "png_level": opts.png_level,
        "exr_compression": opts.exr_compression, "png_encoder": opts.png_encoder,
        "background": list(background), "name": opts.name or plan.name, "link": opts.link,
        **({"start_number": opts.start_number} if opts.start_number else {})})


# -- a frame range without manifest (the render farm's task, `sakuga_render.farm`) ---

def render_range(rig: RenderableRig, plan: Plan, opts: RenderOptions, first: int, last: int,
                 source: FrameSource | None = None) -> RenderSummary:
    """Render frames ``first..last`` of ``plan`` into the existing ``opts.out_dir``, in this
    process, and return what was written.

    No manifest is read or written, no folder is checked and nothing is skipped
    (``opts.resume``, ``opts.force``, ``opts.jobs`` and ``opts.frames`` are
    ignored): the caller owns the folder and its manifest. The files are
    byte-identical to the same frames of `render` of the whole shot: a run of
    equal poses that started before ``first`` is rendered again from its pose,
    and with ``opts.link`` its EXR carries the run's first frame number, as the
    hard-linked frames of a whole render do. ``source`` is a `FrameSource` of
    this rig, plan and size to reuse (its part images stay loaded).
    """
    check_frames(first, last, plan.n_frames)
    start = time.perf_counter()
    size = output_size(rig, opts.proxy_scale)
    background = opts.background if opts.background is not None else rig.canvas.background
    writers = make_writers(opts.formats, _writer_options(opts, rig))
    setup = _Setup(rig, plan, size, background, writers, opts.link, opts.durable)
    source = source or FrameSource(rig, plan, size, background=background)
    name = opts.name or plan.name
    summary = RenderSummary(total=last - first + 1)
    for pose, a, b in source.runs(first, last):
        frames = list(range(a, b + 1))
        paths = [{w.name: frame_path(opts.out_dir, name, i + opts.start_number, w.suffix)
                  for w in writers}
                 for i in frames]
        header = header_frame(source, pose, a, frames, first, opts.link)
        _write_files(setup, _encode_run(setup, source, pose, header), frames, paths)
        summary.drawings += 1
        summary.frames += len(paths)
        for p in paths:
            summary.files.extend(p.values())
    summary.seconds = time.perf_counter() - start
    return summary


def _render_parallel(setup: _Setup, jobs: int, work, writer: _RunWriter, stop) -> None:
    """Encode runs in ``jobs`` worker processes (`start_method`), a bounded number in flight,
    and hand them to ``writer`` in order."""
    method = start_method()
    ctx = multiprocessing.get_context(method)
    window = 2 * jobs  # runs in flight: bounded, so memory stays flat
    if method == "fork":  # loaded here once; every worker inherits it (copy-on-write)
        _load_worker(setup)
    try:
        pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init_worker,
                                   initargs=(None if method == "fork" else setup, True, os.getpid()))
        # a forked pool starts all its processes on the first submit; then this process
        # lets go of the part images
        _render_in(pool, window, work, writer, stop, started=_WORKER.clear)
    finally:
        _WORKER.clear()


def _render_in(pool: ProcessPoolExecutor, window: int, work, writer: _RunWriter, stop,
               started: Callable[[], None]) -> None:
    """Submit the runs of ``work`` to ``pool``, at most ``window`` in flight, and hand each
    encoded run to ``writer`` in order; ``started`` is called after the first submit (the
    workers exist)."""
    pending: deque[tuple[Future, list[int], list[dict[str, Path]]]] = deque()

    def finish_one() -> None:
        fut, frames, paths = pending[0]
        try:
            encoded = fut.result()  # an interrupt here leaves the run pending, to be finished below
        except BrokenProcessPool:
            raise OutputError("a worker process stopped unexpectedly (out of memory, or "
                              "killed); the complete frames are kept: run the same command "
                              "with --resume, or with --jobs 1 to see the cause") from None
        pending.popleft()
        writer.submit(encoded, frames, paths)

    try:
        for pose, header, frames, paths in work:
            pending.append((pool.submit(_render_run, pose, header), frames, paths))
            if len(pending) == 1:
                started()
            while len(pending) >= window:
                finish_one()
            writer.collect()
            if stop():
                raise Interrupted(stop())
        while pending:
            finish_one()
            writer.collect()
            if stop():
                raise Interrupted(stop())
    except BaseException:
        # stop cleanly: queued runs are dropped, runs being encoded are finished and written
        for fut, _, _ in pending:
            fut.cancel()
        for fut, frames, paths in pending:
            if not fut.cancelled():
                try:
                    writer.submit(fut.result(), frames, paths)
                except BaseException:
                    pass
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def render_frame(rig: RenderableRig, plan: Plan, frame: int, proxy_scale: float = 1.0,
                 background: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Render one frame in memory as straight-alpha uint8 RGBA (for tests and previews)."""
    return np.array(FrameSource(rig, plan, output_size(rig, proxy_scale),
                                background=background).rgba(frame))
