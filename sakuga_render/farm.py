"""A render farm on Dask: many shots, and long shots, split into chunks across workers.

The driver (the process running ``sakuga-render farm``) loads and checks
every shot up front, plans it, splits its frames into chunks of N frames and
submits one Dask task per chunk. A task receives only the shot's path, its
resolved settings and the output options (`ShotTask`, a few hundred bytes):
each worker loads the rig and builds the plan itself, once per shot (cached
per worker process), checks that it sees the same inputs and runs the same
code as the driver (digests), and renders its frame range with
`sakuga_render.render.render_range`, which writes no manifest. The driver
owns each shot's manifest (``DIR/NAME/NAME.manifest.json``, the same file
``render`` keeps) and records a chunk's frames once its task has returned, so
``--resume`` skips the chunks already complete.

Faults: files are written atomically, so a worker killed mid-task leaves at
most a hidden temporary file (removed by the driver when the shot is
finished); the scheduler runs the lost task again on another worker, and the
bytes are the same because a frame depends only on the plan. Retries are
counted from the tasks' start events.

Without a scheduler address a `distributed.LocalCluster` is started with one
single-threaded worker process per core.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import platform
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from typing import Any
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import __version__
from .errors import OutputError, SakugaError
from .frames import FrameSource, output_size
from .io.frame_check import whole_frames
from .io.images import ensure_output_folder, frame_path
from .io.manifest import Manifest, check_folder, manifest_path, stale_temporaries
from .plan import Plan
from .render import Interrupted, RenderOptions, check_options, output_digest, render_range
from .shot import SakugaSettings

#: a default chunk aims at tasks of about this many seconds
TARGET_TASK_SECONDS = 4.0
#: estimated cost of one distinct drawing per megapixel (composite, PNG level 1, EXR zip),
#: and of one held frame's copy, from bench/results.md (1080p PNG+EXR: 0.33 s per drawing)
_COMPOSITE_S_PER_MP = 0.04
_ENCODE_S_PER_MP = {"png": 0.05, "exr": 0.07}
_COPY_S_PER_MP = 0.003
#: how often (seconds) a shot's manifest is rewritten while its chunks complete
_MANIFEST_INTERVAL = 0.5


class FarmError(SakugaError):
    """A farm job cannot run: a bad shot, an unreachable scheduler, a mismatched worker."""


@dataclass(frozen=True)
class ShotTask:
    """What a worker receives for each chunk of one shot (small; no arrays)."""

    shot_path: str  # absolute: every worker reads the same shared folder
    settings: SakugaSettings  # the shot's settings with the command's flags applied
    options: RenderOptions  # out_dir = DIR/NAME (absolute), name = NAME
    digest: str  # the driver's manifest digest: the worker checks it sees the same inputs
    environment: tuple[tuple[str, str], ...]  # the driver's code and library versions
    topic: str  # the job's event topic (task starts, to count retries)


@dataclass
class ChunkResult:
    """What one chunk task wrote."""

    first: int
    last: int
    frames: int
    drawings: int
    files: int
    worker: str


@dataclass
class FarmShot:
    """A shot checked and planned by the driver, with its chunks and manifest."""

    path: Path
    name: str
    plan: Plan
    task: ShotTask
    first: int
    last: int
    chunks: list[tuple[int, int]]
    manifest: Manifest
    done_before: set[int] = field(default_factory=set)  # frames complete before this run
    chunks_done: int = 0
    saved: float = 0.0
    failed: str | None = None
    seconds_per_frame: float = 0.1  # estimated, for the default chunk size
    size: tuple[int, int] = (0, 0)  # the frames' width and height (to re-check kept frames)

    @property
    def out(self) -> Path:
        return self.task.options.out_dir

    @property
    def pending(self) -> list[tuple[int, int]]:
        """The chunks still to render (not complete for the same inputs, with every file)."""
        return [c for c in self.chunks if not all(f in self.done_before
                                                  for f in range(c[0], c[1] + 1))]


@dataclass
class FarmSummary:
    """What a farm job did."""

    shots: int = 0  # shots finished
    frames: int = 0  # frames written in this run
    drawings: int = 0  # distinct drawings rendered (once per chunk)
    files: int = 0
    skipped: int = 0  # frames already complete (--resume)
    chunks: int = 0  # chunk tasks completed
    retries: int = 0  # task runs beyond the first (a worker died or lost the result)
    workers: int = 0
    seconds: float = 0.0
    failed: list[str] = field(default_factory=list)  # one line per shot that failed

    def line(self, out_dir: Path) -> str:
        fps = self.frames / self.seconds if self.seconds > 0 else 0.0
        resumed = f", {self.skipped} already complete" if self.skipped else ""
        retries = f"{self.retries} {'retry' if self.retries == 1 else 'retries'}"
        return (f"farm: {self.shots} shots, {self.frames} frames ({self.drawings} distinct "
                f"drawings{resumed}): {self.files} files in {out_dir} in {self.seconds:.1f} s "
                f"({fps:.1f} frames/s), {self.chunks} chunks on {self.workers} workers, {retries}")


# -- environment ---------------------------------------------------------------------

_ENVIRONMENT: list[tuple[tuple[str, str], ...]] = []


def environment() -> tuple[tuple[str, str], ...]:
    """This process's code and the versions rendered bytes depend on (cached).

    ``sakuga_render`` is its version and a digest of its source files, so a
    worker started from another checkout of the project is told apart.
    """
    if not _ENVIRONMENT:
        import cv2
        import PIL

        h = hashlib.sha256()
        package = Path(__file__).resolve().parent
        for p in sorted(package.rglob("*.py")):
            h.update(p.relative_to(package).as_posix().encode() + b"\0" + p.read_bytes())
        _ENVIRONMENT.append((("python", platform.python_version()),
                             ("sakuga_render", f"{__version__} (code {h.hexdigest()[:12]})"),
                             ("numpy", np.__version__), ("Pillow", PIL.__version__),
                             ("OpenCV", cv2.__version__)))
    return _ENVIRONMENT[0]


# -- the task (runs on a worker) ------------------------------------------------------

_CACHE: dict[ShotTask, tuple] = {}
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 2  # shots kept per worker process (chunks arrive roughly shot by shot)


def load_shot_plan(shot_path: str | Path, settings: SakugaSettings):
    """Open a shot (any single-file input `sakuga_render.formats` reads) and plan it with
    ``settings``: ``(opened, rig, plan)``; a one-line error if it cannot be drawn."""
    from .api import plan_for
    from .formats import open_inputs
    from .interfaces import RenderableRig

    opened = open_inputs([shot_path])
    if not isinstance(opened.rig, RenderableRig):
        raise FarmError("has no model to draw (a Live2D motion alone); the farm renders shots",
                        file=str(shot_path))
    plan = plan_for(opened.name, opened.rig, opened.motion, settings,
                    settings_file=opened.settings_file)
    return opened, opened.rig, plan


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def _worker_shot(task: ShotTask):
    """The task's (rig, plan, decoded part images), loaded once per worker process and checked."""
    with _CACHE_LOCK:
        hit = _CACHE.get(task)
        if hit is not None:
            return hit
        mine = environment()
        if mine != task.environment:
            theirs = dict(task.environment)
            diff = ", ".join(f"{k} {v} (the driver: {theirs.get(k, 'missing')})"
                             for k, v in mine if theirs.get(k) != v)
            raise FarmError(f"worker {_worker_name()} runs {diff}; start every worker from "
                            "the project's environment (the same checkout and constraints.txt)")
        import cv2
        cv2.setNumThreads(1)  # one render per worker thread
        _, rig, plan = load_shot_plan(task.shot_path, task.settings)
        if output_digest(rig, plan, task.options) != task.digest:
            raise FarmError(f"worker {_worker_name()} reads other input files than the driver "
                            "(the digests differ); the shots and their rigs must be in a folder "
                            "shared by every machine, at the same path, and not change during "
                            "the job", file=task.shot_path)
        size = output_size(rig, task.options.proxy_scale)
        background = task.options.background
        source = FrameSource(rig, plan, size, background=background)
        source.sources  # noqa: B018 - load the part images now, once per worker and shot
        while len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[task] = (rig, plan, source)
        return _CACHE[task]


def render_chunk(task: ShotTask, first: int, last: int) -> ChunkResult:
    """The Dask task: render frames ``first..last`` of one shot into its folder."""
    try:
        from distributed import get_worker

        get_worker().log_event(task.topic, {"chunk": [first, last],
                                            "shot": task.options.name})
    except (ImportError, ValueError):  # called outside a worker (tests, a plain loop)
        pass
    rig, plan, source = _worker_shot(task)
    s = render_range(rig, plan, task.options, first, last, source)
    return ChunkResult(first, last, s.frames, s.drawings, len(s.files), _worker_name())


def noop_chunk(task: ShotTask | None, first: int, last: int) -> ChunkResult:
    """A task that renders nothing (the benchmark's measure of the scheduler's own rate)."""
    return ChunkResult(first, last, 0, 0, 0, "")


# -- the driver ---------------------------------------------------------------------

@dataclass(frozen=True)
class FarmOptions:
    """The command's settings shared by every shot."""

    out_dir: Path
    formats: tuple[str, ...] = ("png", "exr")
    frames: str | None = None  # "A-B" for every shot (checked against each)
    proxy_scale: float = 1.0
    png_level: int = 1
    exr_compression: str = "zip"
    background: tuple[int, int, int, int] | None = None
    link: bool = False
    resume: bool = False
    force: bool = False
    chunk: int | None = None  # frames per task; None: about TARGET_TASK_SECONDS per task
    keep_going: bool = False


def estimated_seconds_per_frame(plan: Plan, size: tuple[int, int],
                                formats: Sequence[str]) -> float:
    """A rough cost of one frame of ``plan`` on one core (for the default chunk size).

    Distinct drawings are estimated as the frames where any channel value
    changes (an upper bound of the pose changes); a held frame costs a copy.
    """
    n = plan.n_frames
    changes = np.zeros(n, dtype=bool)
    changes[0] = True
    for c in plan.channels:
        changes[1:] |= np.diff(c.values) != 0
    mp = size[0] * size[1] / 1e6
    drawing = mp * (_COMPOSITE_S_PER_MP + sum(_ENCODE_S_PER_MP[f] for f in formats))
    copy = mp * _COPY_S_PER_MP * len(formats)
    drawings = int(changes.sum())
    return (drawings * drawing + (n - drawings) * copy) / n


#: a default chunking gives every worker thread at least this many tasks when the job has the
#: frames for it (so the last round of tasks leaves few workers idle)
TASKS_PER_WORKER = 4


def chunk_frames(seconds_per_frame: float, total_frames: int, workers: int) -> int:
    """Frames per chunk: tasks of about `TARGET_TASK_SECONDS`, but at least
    `TASKS_PER_WORKER` tasks per worker over the whole job while it has the frames for it."""
    by_cost = max(1, round(TARGET_TASK_SECONDS / max(seconds_per_frame, 1e-6)))
    by_spread = max(1, math.ceil(total_frames / (TASKS_PER_WORKER * max(1, workers))))
    return min(by_cost, by_spread)


def split(first: int, last: int, chunk: int) -> list[tuple[int, int]]:
    """``first..last`` in inclusive chunks of ``chunk`` frames (the last may be shorter)."""
    return [(a, min(a + chunk - 1, last)) for a in range(first, last + 1, chunk)]


def split_even(first: int, last: int, at_most: int) -> list[tuple[int, int]]:
    """``first..last`` in the fewest chunks of at most ``at_most`` frames, of equal lengths
    (within one frame)."""
    n = last - first + 1
    count = math.ceil(n / at_most)
    bounds = [first + (n * i) // count for i in range(count + 1)]
    return [(bounds[i], bounds[i + 1] - 1) for i in range(count)]


def prepare_shots(paths: Sequence[str | Path], opts: FarmOptions,
                  overrides: dict[str, Any] | None = None,
                  progress: Callable[[int], None] | None = None
                  ) -> tuple[list[FarmShot], list[str]]:
    """Load, plan and check every shot before anything is written or submitted
    (``progress(1)`` per shot checked).

    Returns the good shots (without chunks yet: see `assign_chunks`) and one
    line per bad shot (naming it). Nothing is written; the output folders are
    created by `run_farm`.
    ``overrides`` are the sakuga flags, as `sakuga_render.api.open_shot` keywords.
    """
    from .api import open_shot
    from .render import parse_frames

    env = environment()
    topic = f"sakuga-farm-{uuid.uuid4().hex[:12]}"
    good: list[tuple] = []
    bad: list[str] = []
    names: dict[str, Path] = {}
    given: dict[Path, Path] = {}
    out_root = Path(opts.out_dir).resolve()
    for raw in paths:
        path = Path(raw)
        try:
            if path.resolve() in given:
                raise FarmError(f"is given twice (also as {given[path.resolve()]}); give each "
                                "shot once", file=path)
            given[path.resolve()] = path
            shot = open_shot(path, **(overrides or {}))
            rig, plan, settings = shot.renderable_rig(), shot.plan, shot.settings
            if settings.mouth.audio is not None:  # workers may run in other folders
                settings = replace(settings, mouth=replace(settings.mouth,
                                                           audio=settings.mouth.audio.resolve()))
            name = plan.name
            if name in names:
                raise FarmError(f"has the shot name '{name}', as {names[name]} has; each shot "
                                f"renders into DIR/NAME: give one of them another \"name\"",
                                file=path)
            names[name] = path
            first, last = (parse_frames(opts.frames, plan.n_frames) if opts.frames
                           else (0, plan.n_frames - 1))
            out = out_root / name
            source = shot.source
            if out.exists() and not out.is_dir():
                raise OutputError("exists and is not a folder; choose another --out", file=out)
            check_folder(out, name, source, opts.force)
            ropts = RenderOptions(out, opts.formats, (first, last), opts.proxy_scale,
                                  opts.png_level, opts.exr_compression, name, opts.background,
                                  1, opts.link, opts.resume, opts.force, source)
            check_options(ropts)
            digest = output_digest(rig, plan, ropts)
            task = ShotTask(str(path.resolve()), settings, ropts, digest, env, topic)
            size = output_size(rig, opts.proxy_scale)
            good.append((path, name, plan, task, first, last,
                         estimated_seconds_per_frame(plan, size, opts.formats), size))
        except SakugaError as exc:
            text = str(exc)
            bad.append(text if text.startswith(str(path)) else f"shot {path}: {text}")
        if progress is not None:
            progress(1)
    shots = []
    for path, name, plan, task, first, last, cost, size in good:
        manifest = Manifest(task.options.source, name, task.digest, [first, last],
                            list(opts.formats))
        shots.append(FarmShot(path, name, plan, task, first, last, [], manifest,
                              seconds_per_frame=cost, size=size))
    return shots, bad


def assign_chunks(shots: list[FarmShot], chunk: int | None, workers: int) -> None:
    """Split every shot into chunks of ``chunk`` frames (None: the default, chunks of equal
    length of at most `chunk_frames` for a cluster of ``workers`` worker threads)."""
    total = sum(s.last - s.first + 1 for s in shots)
    for s in shots:
        if chunk:
            s.chunks = split(s.first, s.last, chunk)
        else:
            s.chunks = split_even(s.first, s.last,
                                  chunk_frames(s.seconds_per_frame, total, workers))


def _frame_files(s: FarmShot) -> Callable[[int], list[Path]]:
    """A frame's files of shot ``s`` (one per format)."""
    return lambda f: [frame_path(s.out, s.name, f, e) for e in s.task.options.formats]


def _open_folders(shots: list[FarmShot], resume: bool) -> list[str]:
    """Create each shot's folder, read its manifest (``--resume``), remove stale temporaries."""
    notes = []
    for s in shots:
        ensure_output_folder(s.out)
        previous = Manifest.load(manifest_path(s.out, s.name))
        kept: set[int] = set()  # frames complete for the same inputs
        if previous is not None and previous.inputs == s.task.digest:
            kept = set(previous.completed)
        elif resume and previous is not None:
            notes.append(f"{s.name}: the inputs or settings changed since the last render: "
                         "rendering every frame again")
        if resume:  # each kept frame's files re-checked (io/frame_check), as `render` does
            s.done_before = whole_frames((f for f in kept if s.first <= f <= s.last),
                                         _frame_files(s), s.size)
        s.manifest.completed = kept | s.done_before
        for tmp in stale_temporaries(s.out, s.name):
            tmp.unlink(missing_ok=True)
        s.manifest.save(s.out)
    return notes


#: Seconds to wait for a ``--scheduler`` to connect and answer (a scheduler that accepts the
#: connection and never answers is given up on after this).
SCHEDULER_TIMEOUT = 10.0


def _connect(client_class: Any, scheduler: str, timeout: float) -> Any:
    """A client of ``scheduler`` within ``timeout`` seconds, or a `FarmError`.

    Dask's own timeout covers the TCP connection, not the handshake after it, so
    a peer that accepts and stays silent would hang the job: the client is made
    in a daemon thread, given up on after the timeout (the thread ends with the process).
    """
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = client_class(scheduler, timeout=timeout)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=connect, name="sakuga-farm-connect", daemon=True)
    thread.start()
    thread.join(timeout + 1.0)
    fix = "start one with `dask scheduler` and `dask worker ADDRESS` (see docs/farm.md)"
    if thread.is_alive():
        raise FarmError(f"--scheduler {scheduler}: accepted the connection but did not answer "
                        f"within {timeout:g} s (is it a Dask scheduler?); {fix}")
    exc = box.get("error")
    if isinstance(exc, (OSError, TimeoutError, ValueError)):
        raise FarmError(f"--scheduler {scheduler}: cannot connect ({exc}); {fix}") from None
    if exc is not None:
        raise exc
    return box["client"]


@contextmanager
def farm_client(scheduler: str | None = None, workers: int | None = None,
                timeout: float | None = None) -> Iterator:
    """A `distributed.Client`: on the cluster at ``scheduler`` (given up on after ``timeout``
    seconds, default `SCHEDULER_TIMEOUT`), or on a new `LocalCluster` of ``workers``
    single-threaded processes (default: one per core), closed on exit."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise FarmError("farm needs Dask, an optional part of sakuga_render: pip install "
                        "'sakuga_render[farm]' (or make install in a checkout)") from None

    quiet = ("distributed", "tornado", "bokeh")
    # Dask's logging config gives some children levels of their own (distributed.client:
    # warning, which prints "Couldn't gather ... rescheduling" when a worker dies): all of them
    for name in [*quiet, *(n for n in logging.root.manager.loggerDict if n.startswith(
            tuple(f"{q}." for q in quiet)))]:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    if scheduler:
        client = _connect(Client, scheduler, SCHEDULER_TIMEOUT if timeout is None else timeout)
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or len(os.sched_getaffinity(0)) or 1
    # the scheduler serves HTTP (health, metrics) even without a dashboard, by default on port
    # 8787, with a warning when that is taken (another Dask, a notebook): any free port on
    # 127.0.0.1 instead, asked for as such, so nothing is printed and nothing listens outside
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address="127.0.0.1:0", host="127.0.0.1",
                           silence_logs=logging.CRITICAL)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def run_farm(client, shots: list[FarmShot], opts: FarmOptions,
             progress: Callable[[int, int, int], None] | None = None,
             stop: Callable[[], int] | None = None,
             notes: list[str] | None = None) -> FarmSummary:
    """Render every chunk of ``shots`` on ``client``'s cluster; return the summary.

    ``progress(frames, shots_done, shots_total)`` is called as chunks complete
    (``frames`` finished since the last call). ``stop`` is polled: when it
    returns an exit code, queued chunks are cancelled, each manifest records
    the chunks complete, and `Interrupted` is raised. A failed chunk stops the
    job the same way with a `FarmError` naming the shot, unless
    ``opts.keep_going`` (then that shot is abandoned and the others go on; its
    line is in ``summary.failed``).
    """
    from distributed import as_completed

    if any(not s.chunks for s in shots):
        assign_chunks(shots, opts.chunk, max(1, sum(client.nthreads().values())))
    start = time.perf_counter()
    stop = stop or (lambda: 0)
    progress = progress or (lambda *a: None)
    summary = FarmSummary(workers=sum(client.nthreads().values()))
    found = _open_folders(shots, opts.resume)
    if notes is not None:
        notes.extend(found)
    starts: Counter = Counter()
    topic = shots[0].task.topic if shots else "sakuga-farm"
    client.subscribe_topic(topic, lambda event: starts.update([tuple(event[1]["chunk"]) +
                                                              (event[1]["shot"],)]))
    futures = {}
    by_shot: dict[str, list] = {}
    work = [(s, a, b) for s in shots for a, b in s.pending]
    n_pending = Counter(s.name for s, _, _ in work)
    for s in shots:  # the frames of the chunks not rendered again
        summary.skipped += len(s.done_before) - sum(
            1 for a, b in s.pending for f in range(a, b + 1) if f in s.done_before)
    if work:  # one message to the scheduler for the whole job
        keys = [f"render-{s.name}-{a:06d}-{b:06d}-{topic[-12:]}" for s, a, b in work]
        submitted = client.map(render_chunk, [s.task for s, _, _ in work],
                               [a for _, a, _ in work], [b for _, _, b in work], key=keys,
                               pure=False)
        for (s, a, b), fut in zip(work, submitted):
            futures[fut.key] = (s, a, b, fut)
            by_shot.setdefault(s.name, []).append(fut)
    total_shots = len(shots)
    finished = [s for s in shots if not s.pending]
    summary.shots = len(finished)
    if summary.skipped:
        progress(summary.skipped, summary.shots, total_shots)

    def chunk_done(s: FarmShot, r: ChunkResult) -> None:
        summary.frames += r.frames
        summary.drawings += r.drawings
        summary.files += r.files
        summary.chunks += 1
        s.chunks_done += 1
        s.manifest.completed.update(range(r.first, r.last + 1))
        shot_finished = s.chunks_done == n_pending[s.name]
        if shot_finished or time.monotonic() - s.saved > _MANIFEST_INTERVAL:
            s.manifest.save(s.out)
            s.saved = time.monotonic()
        if shot_finished:
            summary.shots += 1
            for tmp in stale_temporaries(s.out, s.name):  # left by a worker killed mid-write
                tmp.unlink(missing_ok=True)
        progress(r.frames, summary.shots, total_shots)

    def failure(s: FarmShot, a: int, b: int, fut) -> str:
        exc = fut.exception()
        if isinstance(exc, SakugaError):
            return f"shot {s.path}: frames {a}-{b}: {exc}"
        kind = type(exc).__name__
        if kind == "KilledWorker":
            import dask

            deaths = dask.config.get("distributed.scheduler.allowed-failures", 3) + 1
            return (f"shot {s.path}: frames {a}-{b}: {deaths} workers died running this chunk "
                    "(out of memory, or killed); the chunks complete are kept: run the same "
                    "command with --resume")
        return f"shot {s.path}: frames {a}-{b} failed on a worker: {kind}: {exc}"

    ac = as_completed([f for *_, f in futures.values()])
    try:
        while not ac.is_empty():
            batch = ac.next_batch(block=False)
            if not batch:
                if stop():
                    raise Interrupted(stop())
                time.sleep(0.05)
                continue
            for fut in batch:
                s, a, b, _ = futures[fut.key]
                if fut.status == "cancelled" or s.failed:
                    continue
                if fut.status == "error":
                    line = failure(s, a, b, fut)
                    if not opts.keep_going:
                        raise FarmError(line)
                    s.failed = line
                    summary.failed.append(line)
                    client.cancel([f for f in by_shot[s.name] if not f.done()])
                    continue
                chunk_done(s, fut.result())
            if stop():
                raise Interrupted(stop())
    except BaseException:
        client.cancel([f for *_, f in futures.values() if not f.done()])
        raise
    finally:
        for s in shots:
            s.manifest.save(s.out)  # also on an interrupt or an error: complete chunks are kept
        summary.retries = sum(n - 1 for n in starts.values() if n > 1)
        client.unsubscribe_topic(topic)
        summary.seconds = time.perf_counter() - start
    return summary
