"""Benchmarks of the renderer (``make bench``): writes bench/results.md.

Measured, never asserted. In one run, so both see the same machine load:

* **today** -- the pipeline before the speed work (Pillow's ``transform`` and
  ``alpha_composite``, Pillow's zlib PNG, OpenImageIO's EXR writer), taken
  from git (``--baseline``, default the commit before it) into a temporary folder and
  run from there -- against **new** (this tree) and **new with
  ``--png-encoder pillow``**;
* whole renders of the sample shot (101 frames, 1920x1080, 47 distinct
  drawings on 3s; smooth: 101), each a fresh ``sakuga-render render`` process
  (process start included), interleaved so both pipelines meet the same
  load; wall time and CPU time (the process and its workers);
* each step on one core (one thread) over the sample's distinct drawings, in
  a fresh process per pipeline: pose, compositing, PNG encode, sRGB to linear
  half, EXR encode, file writes;
* a 2401-frame shot against a 101-frame one (new pipeline) for time per frame
  and peak memory; and a profile of the new compositing.
* the plan against the shot's length (``--plan-only`` runs just that): ``build_plan``'s CPU
  time from 101 to 100 001 frames (bench/plan_cost.png), the ``plan`` command's time and
  peak memory and ``render --frames 0-2`` of 10 001-, 43 201- and 100 001-frame shots,
  against ``--plan-baseline``, in the same run;

The machine is shared: the load average is recorded next to every figure, and
CPU seconds are given beside wall seconds (they move less with the load).
* the cost of durable frames (fsync of every file and folder, the default)
  against ``--no-fsync``, interleaved (``--only-fsync`` runs just that);
* the render farm (``farm`` on a local cluster of 2 processes) against
  ``render --jobs 2`` of the same shots, and the rate of no-op tasks the Dask
  scheduler sustains (how far the farm scales out);
* Spine: ``sakuga-render spine render --smooth`` against the official
  spine-canvaskit renderer run headless in Node.js
  (``tools/spine_reference/render.mjs``) on the same skeletons, frames and
  camera at 1280x720, PNG files, one process each (``--spine-only`` runs just
  that; skipped with a one-line reason without node or the npm packages), on
  the committed test rigs and, with ``--spine-examples EXAMPLES`` (the
  spine-runtimes ``examples/`` folder, not in the repository), on the official
  spineboy-pro, raptor-pro and celestial-circus-pro.
* the review page (``--review-only`` runs just that): the live re-plan's server time, the
  time from a change in the page to the re-timed frame on screen (headless Chromium), and
  the time to write the page of a 1001-frame shot, against the page before the speed work
  (``--review-baseline``), in the same run.

"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import platform
import pstats
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SHOT = "rigs/hana/wave.shot.json"
OUT = ROOT / "bench" / "out"
RESULTS = ROOT / "bench" / "results.md"
#: the last commit of the pipeline before the speed work (issue 17)
DEFAULT_BASELINE = "1e97c46"

RUNNER = """
import json, resource, sys, time
t = time.perf_counter()
from sakuga_render.cli import main
code = main(sys.argv[1:])
wall = time.perf_counter() - t
s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")][0]
print(json.dumps({"code": code, "wall": wall, "rss_self_kb": hwm, "rss_children_kb": c.ru_maxrss,
                  "cpu": s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime}))
"""

#: one core, one thread: every step of the pipeline in ``cwd``'s sakuga_render
STEPS = r"""
import io, json, os, sys, time
from pathlib import Path
import numpy as np
try:
    import cv2
    cv2.setNumThreads(1)
except ImportError:
    pass
try:
    import OpenImageIO as oiio
    oiio.attribute("threads", 1)
except ImportError:
    pass
from sakuga_render.raster import composite, to_linear_premultiplied
from sakuga_render.io import images
try:
    from sakuga_render.io import exr as own_exr
except ImportError:  # before the own EXR writer
    own_exr = None
encoder = sys.argv[1]
out = Path(sys.argv[2]); out.mkdir(parents=True, exist_ok=True)
clock = time.process_time  # every thread of the process (a writer may use its own)
try:  # this tree: the Python API and the frame source
    from sakuga_render.api import open_shot
    from sakuga_render.frames import FrameSource
    t = clock()
    opened = open_shot("rigs/hana/wave.shot.json")
    rig, plan = opened.renderable_rig(), opened.plan
    open_s = clock() - t
    size = (rig.canvas.width, rig.canvas.height)
    def all_runs():
        return list(FrameSource(rig, plan, size, sources={}).runs(0, plan.n_frames - 1))
except ImportError:  # the baseline's modules
    from sakuga_render.motion import load_motion
    from sakuga_render.plan import build_plan
    from sakuga_render.render import _runs
    from sakuga_render.rig import load_rig
    from sakuga_render.shot import load_shot
    from sakuga_render.transform import scale
    t = clock()
    shot = load_shot(Path("rigs/hana/wave.shot.json"))
    rig = load_rig(shot.rig_path)
    plan = build_plan(shot.name, rig, load_motion(shot.motion_path, rig), shot.settings)
    open_s = clock() - t
    size = (rig.canvas.width, rig.canvas.height)
    def all_runs():
        return list(_runs(rig, plan, scale(1.0), 0, plan.n_frames - 1))
t = clock(); sources = rig.load_sources(1.0); load_s = clock() - t
t = clock(); runs = all_runs(); pose_s = clock() - t
steps = {k: [] for k in ("composite", "png", "linear", "exr", "write")}
sizes = {"png": [], "exr": []}
for i, (pose, _, _) in enumerate(runs):
    t = clock(); img = composite(pose, sources, size, rig.canvas.background); steps["composite"].append(clock() - t)
    t = clock()
    png = images.encode_png(img, 1, encoder) if hasattr(images, "PNG_ENCODERS") else images.encode_png(img, 1)
    steps["png"].append(clock() - t)
    path = out / f"s.{i:04d}.exr"
    if own_exr is not None:  # this tree: the writer linearises while it lays the planes out
        steps["linear"].append(0.0)
        t = clock(); exr = own_exr.encode_srgb8(img, "zip", images.exr_attributes(i)); steps["exr"].append(clock() - t)
        t = clock(); path.write_bytes(exr); (out / f"s.{i:04d}.png").write_bytes(png)
        steps["write"].append(clock() - t)
        sizes["png"].append(len(png)); sizes["exr"].append(path.stat().st_size)
        for p in out.iterdir():
            p.unlink()
        continue
    t = clock(); lin = to_linear_premultiplied(img); steps["linear"].append(clock() - t)
    if hasattr(images, "encode_exr"):
        t = clock(); exr = images.encode_exr(lin, frame=i); steps["exr"].append(clock() - t)
        t = clock(); path.write_bytes(exr); (out / f"s.{i:04d}.png").write_bytes(png)
        steps["write"].append(clock() - t)
    else:  # today's writer encodes straight into the file
        t = clock(); images.write_exr(path, lin, frame=i); steps["exr"].append(clock() - t)
        t = clock(); (out / f"s.{i:04d}.png").write_bytes(png); steps["write"].append(clock() - t)
    sizes["png"].append(len(png)); sizes["exr"].append(path.stat().st_size)
    for p in out.iterdir():
        p.unlink()
print(json.dumps({"drawings": len(runs), "frames": plan.n_frames, "load_sources": load_s,
                  "open": open_s,
                  "pose_per_frame": pose_s / plan.n_frames,
                  "steps": {k: float(np.median(v)) for k, v in steps.items()},
                  "sizes": {k: float(np.median(v)) for k, v in sizes.items()}}))
"""


def run_py(code: str, args: list[str], cwd: Path) -> dict:
    """Run ``code`` in a fresh Python (importing ``cwd``'s sakuga_render); its last line is JSON."""
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          cwd=cwd)
    if proc.returncode != 0:
        raise SystemExit(f"bench: failed in {cwd}: {' '.join(args)}\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def baseline_tree(ref: str) -> Path | None:
    """The sources of ``ref`` unpacked into a temporary folder (None without git or that commit).

    Outside the repository, so the old tree's files never look like the project's.
    """
    try:
        data = subprocess.run(["git", "archive", "--format=tar", ref], cwd=ROOT, check=True,
                              capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    folder = Path(tempfile.mkdtemp(prefix="sakuga-bench-baseline-"))
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data")
    return folder


def machine() -> list[str]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import cv2
    import fpng
    import OpenEXR
    import OpenImageIO
    import PIL

    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return [f"- CPU: {cpu}, {os.cpu_count()} cores, {mem:.0f} GiB (shared with other users)",
            f"- {platform.platform()}, Python {platform.python_version()}",
            f"- numpy {np.__version__}, Pillow {PIL.__version__}, OpenCV {cv2.__version__}, "
            f"fpng {fpng.__version__}, OpenEXR {OpenEXR.__version__ if hasattr(OpenEXR, '__version__') else '?'}, "
            f"OpenImageIO {OpenImageIO.__version__}"]


CASES = [  # (key, label, flags, frames of output)
    ("exr2", "sakuga PNG+EXR, --jobs 2", ["--jobs", "2"]),
    ("png2", "sakuga PNG only, --jobs 2", ["--format", "png", "--jobs", "2"]),
    ("smooth2", "smooth PNG+EXR, --jobs 2", ["--smooth", "--jobs", "2"]),
    ("proxy2", "sakuga --scale 0.5 PNG+EXR, --jobs 2", ["--scale", "0.5", "--jobs", "2"]),
    ("exr1", "sakuga PNG+EXR, --jobs 1", ["--jobs", "1"]),
    ("alpha2", "sakuga PNG+EXR on a transparent canvas, --jobs 2",
     ["--background", "transparent", "--jobs", "2"]),
]
#: cases also run with --png-encoder pillow
PILLOW_CASES = ("png2",)
TARGET_FPS = {"exr2": 24, "png2": 48, "smooth2": 12, "proxy2": 60}


def render_cases(trees: dict[str, tuple[Path, list[str]]], repeats: int, cases) -> dict:
    """Every case for every pipeline, ``repeats`` rounds, the pipelines interleaved per case."""
    results: dict = {}
    for key, label, flags in cases:
        for r in range(repeats):
            for name, (tree, extra) in trees.items():
                if extra and key not in PILLOW_CASES:
                    continue
                out = OUT / f"render-{name}-{key}-{r}"
                shutil.rmtree(out, ignore_errors=True)
                load = os.getloadavg()[0]
                s = run_py(RUNNER, ["render", SHOT, "--out", str(out), "--quiet", *flags, *extra],
                           tree)
                shutil.rmtree(out, ignore_errors=True)
                rec = results.setdefault((key, name), {"wall": [], "cpu": [], "load": [], "rss": [],
                                                       "wrss": []})
                rec["wall"].append(s["wall"])
                rec["cpu"].append(s["cpu"])
                rec["load"].append(load)
                rec["rss"].append(s["rss_self_kb"] / 1024)
                rec["wrss"].append(s["rss_children_kb"] / 1024)
                print(f"  {label} [{name}] run {r + 1}: {s['wall']:.2f} s wall, {s['cpu']:.2f} s CPU, "
                      f"load {load:.1f}", flush=True)
    return results


# -- long shot ------------------------------------------------------------------------

def write_long_shot(repeats: int, tree: Path = ROOT) -> Path:
    """The sample motion repeated ``repeats`` times (100 frames each) as one long shot, on the
    rig of ``tree`` (another commit's code reads its own rig)."""
    src = json.loads((tree / "rigs/hana/wave.motion.json").read_text())
    channels = []
    for ch in src["channels"]:
        keys = []
        for r in range(repeats):
            for k in ch["keys"]:
                if r > 0 and k["frame"] == 0:
                    continue
                keys.append({**k, "frame": k["frame"] + 100 * r})
        channels.append({**ch, "keys": keys})
    folder = OUT / ("long" if tree == ROOT else f"long-{tree.name}")
    folder.mkdir(parents=True, exist_ok=True)
    motion = folder / f"long{repeats}.motion.json"
    motion.write_text(json.dumps({**src, "name": f"long{repeats}",
                                  "duration_frames": 100 * repeats + 1, "channels": channels}))
    shot = folder / f"long{repeats}.shot.json"
    shot.write_text(json.dumps({"schema": "sakuga_render.shot", "version": 1,
                                "name": f"long{repeats}", "rig": str(tree / "rigs/hana/rig.json"),
                                "motion": motion.name,
                                "sakuga": {"koma": 3, "spacing": "both", "seed": 7}}))
    return shot


def long_case(repeats: int, jobs: int) -> dict:
    shot = write_long_shot(repeats)
    out = OUT / f"long-out-{repeats}"
    shutil.rmtree(out, ignore_errors=True)
    load = os.getloadavg()[0]
    s = run_py(RUNNER, ["render", str(shot), "--out", str(out), "--quiet", "--format", "png,exr",
                        "--scale", "0.5", "--jobs", str(jobs)], ROOT)
    n = 100 * repeats + 1
    shutil.rmtree(out, ignore_errors=True)
    return {"frames": n, "wall": s["wall"], "cpu": s["cpu"], "per_frame_ms": 1000 * s["wall"] / n,
            "cpu_per_frame_ms": 1000 * s["cpu"] / n, "load": load,
            "rss_mb": s["rss_self_kb"] / 1024, "workers_rss_mb": s["rss_children_kb"] / 1024}


FARM_RUNNER = """
import resource, sys, time, json
from sakuga_render.cli import main
t = time.perf_counter()
code = main(sys.argv[1:])
wall = time.perf_counter() - t
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")][0]
print(json.dumps({"code": code, "wall": wall,
                  "rss_self_kb": hwm,
                  "rss_children_kb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}))
"""


def run_render(args: list[str]) -> dict:
    """One CLI command of this tree in a fresh process: wall seconds, peak RSS, summary line."""
    proc = subprocess.run([sys.executable, "-c", FARM_RUNNER, *args], capture_output=True,
                          text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"bench: failed: {' '.join(args)}\n{proc.stderr[-2000:]}")
    lines = proc.stdout.strip().splitlines()
    stats = json.loads(lines[-1])
    stats["summary"] = lines[-2] if len(lines) > 1 else ""
    return stats


# -- durability: fsync (the default) against --no-fsync ----------------------------

def fsync_cases(repeats: int) -> list[str]:
    """Markdown lines: the sample (sakuga, jobs 2) with and without fsync, runs interleaved
    so both see the same machine load; at 1080p and at --scale 0.25 (small files, where a
    per-file cost weighs most)."""
    lines = ["## Durable frames: fsync of every file and its folder (default) vs --no-fsync", "",
             f"Sakuga sample, PNG+EXR, --jobs 2, {repeats} interleaved runs each (median).", "",
             "| size | fsync s | --no-fsync s | cost of fsync |", "|---|---|---|---|"]
    for label, extra in (("1920x1080", []), ("480x270 (--scale 0.25)", ["--scale", "0.25"])):
        times: dict[bool, list[float]] = {True: [], False: []}
        for r in range(repeats):
            for durable in (True, False):
                out = OUT / f"fsync-{durable}-{r}"
                shutil.rmtree(out, ignore_errors=True)
                flags = [*extra, "--jobs", "2"] + ([] if durable else ["--no-fsync"])
                times[durable].append(run_render(["render", str(SHOT), "--out", str(out),
                                                  "--quiet", *flags])["wall"])
                shutil.rmtree(out, ignore_errors=True)
        on, off = med(times[True]), med(times[False])
        lines.append(f"| {label} | {on:.2f} | {off:.2f} | {100 * (on / off - 1):+.1f} % |")
        print(f"  fsync {label}: {on:.2f} s vs {off:.2f} s", flush=True)
    return lines + [""]


def compile_bytecode(tree: Path) -> None:
    """Start-up as installed: the tree's bytecode cached even where PYTHONDONTWRITEBYTECODE
    is set (it would add ~0.2 s of compiling to every process)."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", "sakuga_render"], cwd=tree,
                   check=False, capture_output=True)


def update_section(lines: list[str]) -> None:
    """Replace (or append) the section starting with ``lines[0]`` in bench/results.md."""
    text = RESULTS.read_text() if RESULTS.exists() else ""
    head = lines[0]
    if head in text:
        before, rest = text.split(head, 1)
        after = rest.split("\n## ", 1)
        text = before + "\n".join(lines) + ("\n## " + after[1] if len(after) > 1 else "")
    else:
        text = text.rstrip("\n") + "\n\n" + "\n".join(lines)
    RESULTS.write_text(text)



# -- the plan: cost against shot length ------------------------------------------------------

#: Frames of the plan cases: the sample's 101, then up to a 30-minute shot (43 201 frames) and
#: a 69-minute one (100 001).
PLAN_FRAMES = (101, 2401, 6001, 12001, 24001, 43201, 100001)
#: Shots the `plan` command writes and `render --frames 0-2` renders, each in a fresh process.
PLAN_COMMAND_FRAMES = (10001, 43201, 100001)
PLAN_TARGET_US = 50.0  # issue 29: at most 50 us per frame beyond the 101-frame plan
PLAN_TARGET_S = 3.0  # ... and `plan` of 43 201 frames under 3 s

PLAN_RUNNER = """
import json, resource, sys, time
from sakuga_render.api import plan_for
from sakuga_render.formats import open_inputs
opened = open_inputs([sys.argv[1]])
t = time.process_time()
plan = plan_for(opened.name, opened.rig, opened.motion, opened.settings,
                settings_file=opened.settings_file)
build = time.process_time() - t
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")][0]
print(json.dumps({"frames": plan.n_frames, "build": build, "rss_kb": hwm}))
"""


def command_cost(tree: Path, args: list[str]) -> dict:
    """``sakuga-render ARGS`` in a fresh process of ``tree``: wall, CPU and the process's own
    peak RSS (its VmHWM: ``RUSAGE_CHILDREN`` would give the largest child so far)."""
    r = run_py(RUNNER, args, tree)
    if r["code"] != 0:
        raise SystemExit(f"bench: sakuga-render {' '.join(args)} exited {r['code']}")
    return {"wall": r["wall"], "cpu": r["cpu"], "rss_mb": r["rss_self_kb"] / 1024}


def plan_command_cost(tree: Path, shot: Path) -> dict:
    """``sakuga-render plan SHOT -o FILE`` in a fresh process of ``tree``: wall, CPU, peak RSS."""
    out = OUT / "plan-out.json"
    cost = command_cost(tree, ["plan", str(shot), "-o", str(out)])
    out.unlink(missing_ok=True)
    return cost


def render_three_cost(tree: Path, shot: Path) -> dict:
    """``sakuga-render render SHOT --frames 0-2`` (PNG, one process) of ``tree``."""
    out = OUT / "render-three"
    shutil.rmtree(out, ignore_errors=True)
    cost = command_cost(tree, ["render", str(shot), "--frames", "0-2", "--format", "png",
                               "--jobs", "1", "--out", str(out), "--quiet"])
    shutil.rmtree(out, ignore_errors=True)
    return cost


def plan_section(repeats: int, baseline: str) -> list[str]:
    """Markdown lines: the timing stage's CPU time against the shot's length, this tree against
    ``baseline`` (a git ref) in the same run, interleaved; the `plan` command's time and peak
    memory and `render --frames 0-2` of long shots; and a plot, bench/plan_cost.png."""
    base = baseline_tree(baseline)
    trees = {"this tree": ROOT, **({f"baseline {baseline}": base} if base is not None else {})}
    for tree in trees.values():
        compile_bytecode(tree)
    cost: dict[str, dict[int, list[float]]] = {name: {} for name in trees}
    rss: dict[str, dict[int, float]] = {name: {} for name in trees}
    shots = {n: write_long_shot((n - 1) // 100) for n in {*PLAN_FRAMES, *PLAN_COMMAND_FRAMES}}
    loads = []
    for _ in range(repeats):
        for n in PLAN_FRAMES:
            for name, tree in trees.items():
                loads.append(os.getloadavg()[0])
                r = run_py(PLAN_RUNNER, [str(shots[n])], tree)
                cost[name].setdefault(n, []).append(r["build"])
                rss[name][n] = max(rss[name].get(n, 0.0), r["rss_kb"] / 1024)
    commands: dict[tuple[str, int], list[dict]] = {}
    renders: dict[tuple[str, int], list[dict]] = {}
    for _ in range(repeats):
        for n in PLAN_COMMAND_FRAMES:
            for name, tree in trees.items():
                loads.append(os.getloadavg()[0])
                commands.setdefault((name, n), []).append(plan_command_cost(tree, shots[n]))
                renders.setdefault((name, n), []).append(render_three_cost(tree, shots[n]))
    if base is not None:
        shutil.rmtree(base, ignore_errors=True)
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    lines = ["## Plan: the timing stage against the shot's length", "",
             f"Measured {stamp} (`bench/bench.py --plan-only`), on the machine below; median of "
             f"{repeats} fresh processes per case, CPU seconds of `build_plan` alone (the shot "
             "loaded first), the sample motion repeated to each length (`write_long_shot`), "
             f"this tree and the baseline interleaved (load average {min(loads):.1f}-"
             f"{max(loads):.1f}). Per frame: the cost beyond the 101-frame plan, "
             "`(t(n) - t(101)) / (n - 101)`; target <= 50 us. Plot: `bench/plan_cost.png`.", "",
             *machine(), "",
             "| frames | " + " | ".join(f"{name}: s | {name}: us/frame beyond 101 | {name}: peak "
                                       "RSS MB" for name in trees) + " |",
             "|---|" + "---|---|---|" * len(trees)]
    for n in PLAN_FRAMES:
        cells = []
        for name in trees:
            t, t0 = med(cost[name][n]), med(cost[name][PLAN_FRAMES[0]])
            per = f"{1e6 * (t - t0) / (n - PLAN_FRAMES[0]):.1f}" if n > PLAN_FRAMES[0] else ""
            cells += [f"{t:.3f}", per, f"{rss[name][n]:.0f}"]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    lines += ["", "`sakuga-render plan SHOT -o FILE.json` (process start, loading, planning and "
              "writing) and `sakuga-render render SHOT --frames 0-2 --format png --jobs 1` (the "
              f"same, then 3 frames at 1080p), fresh processes, the median of {repeats} (peak "
              f"RSS: the largest); target: `plan` of {PLAN_FRAMES[-2]} frames under "
              f"{PLAN_TARGET_S:g} s quiet, i.e. in CPU seconds here:", "",
              "| tree | frames | plan wall s | plan CPU s | plan peak RSS MB | render 0-2 wall s "
              "| render 0-2 CPU s | render 0-2 peak RSS MB |", "|---|---|---|---|---|---|---|---|"]
    for name in trees:
        for n in PLAN_COMMAND_FRAMES:
            runs, three = commands[(name, n)], renders[(name, n)]
            lines.append(f"| {name} | {n} | {med([r['wall'] for r in runs]):.2f} | "
                         f"{med([r['cpu'] for r in runs]):.2f} | "
                         f"{max(r['rss_mb'] for r in runs):.0f} | "
                         f"{med([r['wall'] for r in three]):.2f} | "
                         f"{med([r['cpu'] for r in three]):.2f} | "
                         f"{max(r['rss_mb'] for r in three):.0f} |")
    plot_plan_cost(cost, ROOT / "bench" / "plan_cost.png")
    return lines + [""]


def plot_plan_cost(cost: dict[str, dict[int, list[float]]], path: Path) -> None:
    """CPU seconds of the plan against the frame count, one line per tree, the target's slope."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4), dpi=100)
    ax = fig.add_subplot()
    for name, by_n in cost.items():
        ns = sorted(by_n)
        ax.plot(ns, [med(by_n[n]) for n in ns], marker="o", label=name)
    first = next(iter(cost.values()))
    t0 = med(first[PLAN_FRAMES[0]])
    ns = [PLAN_FRAMES[0], PLAN_FRAMES[-1]]
    ax.plot(ns, [t0, t0 + PLAN_TARGET_US * 1e-6 * (ns[1] - ns[0])], ls="--", color="grey",
            label="target: 50 us per frame beyond 101")
    ax.set_xlabel("frames of the shot (24 fps; 43 201 = 30 minutes)")
    ax.set_ylabel("build_plan CPU s")
    ax.set_title("The timing stage's cost against the shot's length")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})


# -- Spine: ours against spine-canvaskit ---------------------------------------------------

#: (skeleton, images or atlas, animation) of the committed test rigs
SPINE_CASES = [("tests/spine/kumo42.json", ("atlas", "tests/spine/kumo42.atlas"), "talk"),
               ("tests/spine/mesh42.json", ("images", "tests/spine/images"), "move"),
               ("tests/spine/clip42.json", ("images", "tests/spine/images"), None)]
#: The official example rigs of issue 25 (``--spine-examples DIR``: the spine-runtimes
#: ``examples/`` folder, not in the repository): paths relative to it, straight atlases
SPINE_EXAMPLE_CASES = [
    ("spineboy/export/spineboy-pro.json", ("atlas", "spineboy/export/spineboy.atlas"), "walk"),
    ("raptor/export/raptor-pro.json", ("atlas", "raptor/export/raptor.atlas"), "walk"),
    ("celestial-circus/export/celestial-circus-pro.json",
     ("atlas", "celestial-circus/export/celestial-circus.atlas"), "swing")]
SPINE_SIZE = (1280, 720)
SPINE_TARGET = 4.0  # issue 14: at least 4x faster than spine-canvaskit (the test rigs)
SPINE_EXAMPLE_TARGET = 6.0  # issue 25: at least 6x on the official example rigs


def spine_section(repeats: int, examples: Path | None = None) -> list[str]:
    """Markdown lines: our Spine render against spine-canvaskit's, interleaved runs, on the
    committed test rigs and (``examples``: the spine-runtimes ``examples/`` folder) on
    `SPINE_EXAMPLE_CASES`."""
    sys.path.insert(0, str(ROOT / "tools" / "spine_reference"))
    import pixels  # tools/spine_reference/pixels.py

    head = "## Spine: sakuga-render against spine-canvaskit (1280x720 PNG frames)"
    why = pixels.node_ready()
    if why:
        print(f"bench: Spine case skipped: {why}", flush=True)
        return [head, "", f"Not measured in this run: {why}.", ""]
    from sakuga_render.io.spine.json_reader import read_skeleton

    ck_version = json.loads((ROOT / "tools/spine_reference/node_modules/@esotericsoftware/"
                             "spine-canvaskit/package.json").read_text())["version"]
    lines = [head, "", f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on:", "",
             *machine(), "", "Every "
             "frame of the animation, smooth (a new pose each frame), the same camera (ours: "
             "`--canvas 1280x720`, content centred) and background; **ours** = `sakuga-render "
             "spine render SKELETON --smooth --format png --jobs 1` in a fresh process (bytecode compiled "
             "beforehand, as installed), **canvaskit** = "
             f"`node tools/spine_reference/render.mjs` (@esotericsoftware/spine-canvaskit {ck_version}, "
             "Skia's CPU raster in WebAssembly, one thread) writing the same PNG files; wall time "
             f"of each process, start included, medians of {repeats} interleaved runs. "
             "Both run on one core. The official example rigs (`bench/bench.py --spine-examples "
             "EXAMPLES`, the spine-runtimes `examples/` folder, not in the repository) use their "
             "straight-alpha atlases.", "",
             "| skeleton | frames | ours s | ours fps | canvaskit s | canvaskit fps | canvaskit "
             "draw only fps | ours / canvaskit | target |", "|---|---|---|---|---|---|---|---|---|"]
    cases = [(ROOT, case, SPINE_TARGET) for case in SPINE_CASES]
    if examples is not None:
        cases += [(examples, case, SPINE_EXAMPLE_TARGET) for case in SPINE_EXAMPLE_CASES]
    for base, (skel_rel, (kind, src), anim), target in cases:
        skel = base / skel_rel
        anim = anim or read_skeleton(skel).animation_names[0]
        kw = {"atlas": base / src, "images": None} if kind == "atlas" else \
            {"atlas": None, "images": base / src}
        cam = pixels.camera(skel, animation=anim, size=SPINE_SIZE, **kw)
        n = pixels.animation_frames(skel, anim)
        ours: list[float] = []
        ck: list[float] = []
        ck_draw: list[float] = []
        for r in range(repeats):
            out = OUT / f"spine-{skel.stem}-{r}"
            shutil.rmtree(out, ignore_errors=True)
            flags = ["--atlas", str(base / src)] if kind == "atlas" else ["--images", str(base / src)]
            ours.append(run_render(["spine", "render", str(skel), *flags, "--animation", anim,
                                    "--smooth", "--canvas", "x".join(map(str, SPINE_SIZE)),
                                    "--origin", f"{cam.origin[0]!r},{cam.origin[1]!r}",
                                    "--background", "#e9eef4", "--format", "png", "--jobs", "1",
                                    "--no-fsync", "--quiet", "--out", str(out / "ours")])["wall"])
            t = pixels.render_canvaskit(skel, out / "ck", cam, animation=anim, frames=list(range(n)),
                                        background="#e9eef4", **kw)
            ck.append(t["wall"])
            ck_draw.append(t["seconds"])
            shutil.rmtree(out, ignore_errors=True)
        ratio = med(ck) / med(ours)
        lines.append(f"| {skel.name} ({anim}) | {n} | {med(ours):.2f} | {n / med(ours):.1f} | "
                     f"{med(ck):.2f} | {n / med(ck):.1f} | {n / med(ck_draw):.1f} | {ratio:.1f}x | "
                     f">= {target:.0f}x ({'met' if ratio >= target else 'not met'}) |")
        print(f"  spine {skel.name}: ours {med(ours):.2f} s, canvaskit {med(ck):.2f} s "
              f"({ratio:.1f}x)", flush=True)
    lines += ["", f"Load average (1 min) at the end: {os.getloadavg()[0]:.1f} on 2 cores (shared).",
              "'canvaskit draw only' counts the posing, drawing and reading back of the pixels "
              "(no PNG encoding, no process start): Skia's PNG encoder in WebAssembly is most "
              "of canvaskit's time.", ""]
    return lines


# -- render farm ------------------------------------------------------------------------

FARM_SHOTS = 4
FARM_SCALE = "0.5"


def write_farm_shots() -> list[Path]:
    """``FARM_SHOTS`` copies of the sample shot under other names and mouth seeds."""
    folder = OUT / "farm-shots"
    folder.mkdir(parents=True, exist_ok=True)
    shot = ROOT / SHOT
    doc = json.loads(shot.read_text())
    paths = []
    for i in range(FARM_SHOTS):
        p = folder / f"cut{i + 1}.shot.json"
        p.write_text(json.dumps({**doc, "name": f"cut{i + 1}", "rig": str(shot.parent / doc["rig"]),
                                 "motion": str(shot.parent / doc["motion"]),
                                 "sakuga": {**doc["sakuga"], "seed": 100 + i}}))
        paths.append(p)
    return paths


def farm_case(repeats: int) -> dict:
    """Wall time of ``farm`` (cluster start included) vs ``render --jobs 2`` shot by shot."""
    shots = write_farm_shots()
    flags = ["--scale", FARM_SCALE, "--quiet"]
    renders, farms, inner = [], [], []
    for r in range(repeats):
        out = OUT / f"farm-render-{r}"
        t = 0.0
        for shot in shots:
            t += run_render(["render", str(shot), "--out", str(out / shot.name.split(".")[0]),
                             "--jobs", "2", *flags])["wall"]
        renders.append(t)
        shutil.rmtree(out, ignore_errors=True)
        out = OUT / f"farm-{r}"
        s = run_render(["farm", *map(str, shots), "--out", str(out), "--jobs", "2", *flags[:2]])
        farms.append(s["wall"])
        inner.append(float(s["summary"].split(" s (")[0].rsplit(" in ", 1)[1]))
        shutil.rmtree(out, ignore_errors=True)
    return {"render": med(renders), "farm": med(farms), "farm_jobs": med(inner),
            "frames": 101 * FARM_SHOTS, "summary": s["summary"]}


def scheduler_rate(n_tasks: int = 2000, threads: int = 8) -> dict:
    """No-op chunk tasks (carrying a real shot's task description) through a LocalCluster of
    2 worker processes of ``threads`` threads (enough task slots that the scheduler, not a
    worker's round trip, is the limit), submitted and gathered as the farm does."""
    import logging

    from distributed import Client, LocalCluster, as_completed

    from sakuga_render import farm

    with LocalCluster(n_workers=2, threads_per_worker=threads, dashboard_address="127.0.0.1:0",
                      host="127.0.0.1", silence_logs=logging.CRITICAL) as cluster, \
            Client(cluster) as client:
        shots, _ = farm.prepare_shots([ROOT / SHOT], farm.FarmOptions(OUT / "noop"))
        task = shots[0].task
        client.gather(client.map(farm.noop_chunk, [task] * 20, range(20), range(20), pure=False))
        t = time.perf_counter()
        futures = client.map(farm.noop_chunk, [task] * n_tasks, range(n_tasks), range(n_tasks),
                             pure=False)
        submitted = time.perf_counter() - t
        for _ in as_completed(futures):
            pass
        wall = time.perf_counter() - t
    return {"tasks": n_tasks, "rate": n_tasks / wall, "submit_ms": 1000 * submitted / n_tasks,
            "threads": threads}


def farm_section(repeats: int) -> list[str]:
    """The results' "Render farm" section (its lines)."""
    from sakuga_render.farm import TARGET_TASK_SECONDS as task_s

    load = os.getloadavg()[0]
    farm_r = farm_case(repeats)
    rate = scheduler_rate()
    load = max(load, os.getloadavg()[0])
    return ["## Render farm (`sakuga-render farm`, local cluster of 2 worker processes)", "",
            f"{FARM_SHOTS} shots of 101 frames ({farm_r['frames']} frames) at --scale "
            f"{FARM_SCALE}, PNG+EXR, default chunks; wall time of each command in a fresh "
            "process, the farm's including its cluster's start; medians of "
            f"{repeats} runs. Load average during the runs: up to {load:.1f} on "
            f"{os.cpu_count()} cores (the machine is shared).", "",
            "| case | wall s (median) | frames/s | vs render --jobs 2 |", "|---|---|---|---|",
            f"| `render --jobs 2`, shot after shot | {farm_r['render']:.2f} | "
            f"{farm_r['frames'] / farm_r['render']:.1f} | 1.00 |",
            f"| `farm --jobs 2`, all shots | {farm_r['farm']:.2f} | "
            f"{farm_r['frames'] / farm_r['farm']:.1f} | {farm_r['farm'] / farm_r['render']:.2f} |",
            f"| the farm's job alone (summary seconds, cluster up) | {farm_r['farm_jobs']:.2f} | "
            f"{farm_r['frames'] / farm_r['farm_jobs']:.1f} | "
            f"{farm_r['farm_jobs'] / farm_r['render']:.2f} |", "",
            f"Last farm summary: `{farm_r['summary']}`", "",
            f"Scheduler rate: {rate['tasks']} no-op chunk tasks (each carrying a real shot's "
            "task description, submitted in one map and gathered as the farm does) through 2 "
            f"worker processes of {rate['threads']} threads on this machine: **{rate['rate']:.0f} tasks/s** "
            f"({rate['submit_ms']:.2f} ms per task to submit). With the default chunks of about "
            f"{task_s:.0f} s of work, one scheduler keeps about {rate['rate'] * task_s:.0f} "
            "worker threads busy before it, not the renders, limits the job (a lower bound: "
            "here the scheduler shares the cores with the workers and the driver).", ""]


def splice_section(text: str, section: list[str]) -> str:
    """``text`` (results.md) with its "## Render farm" section replaced by ``section``."""
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith("## Render farm")), None)
    if start is None:
        start = next((i for i, ln in enumerate(lines) if ln.startswith("## Where compositing")),
                     len(lines))
        end = start
    else:
        end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")),
                   len(lines))
    return "\n".join(lines[:start] + section + lines[end:]) + "\n"


def profile_composite() -> str:
    import cv2

    from sakuga_render.api import open_shot
    from sakuga_render.frames import FrameSource
    from sakuga_render.raster import composite

    cv2.setNumThreads(1)
    opened = open_shot(ROOT / SHOT)
    rig, plan = opened.renderable_rig(), opened.plan
    sources = rig.load_sources(1.0)
    size = (rig.canvas.width, rig.canvas.height)
    runs = list(FrameSource(rig, plan, size, sources=sources).runs(0, plan.n_frames - 1))
    prof = cProfile.Profile()
    prof.enable()
    for pose, _, _ in runs:
        composite(pose, sources, size, rig.canvas.background)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(10)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith("ncalls"))
    return "\n".join(lines[start:start + 11])


#: Compositing the sample's distinct drawings on one core, as they are (every part normal) and
#: with three parts given modes the importer writes (blush multiply, nose clipped to the face,
#: bangs screen); prints ``{"normal": ms, "modes": ms}`` per drawing (the best of 5 passes).
BLEND_STEP = r"""
import json, sys, time
from dataclasses import replace
import cv2
cv2.setNumThreads(1)
from sakuga_render.api import open_shot
from sakuga_render.frames import FrameSource
from sakuga_render.pose import Pose
from sakuga_render.raster import composite_premultiplied
opened = open_shot(sys.argv[1])
rig, plan = opened.renderable_rig(), opened.plan
sources = rig.load_sources(1.0)
size = (rig.canvas.width, rig.canvas.height)
poses = [pose for pose, _, _ in FrameSource(rig, plan, size, sources=sources).runs(
    0, plan.n_frames - 1)]
variants = {"normal": poses}
if sys.argv[2] == "modes":
    change = {"blush": {"blend": "multiply"}, "nose": {"clip_to": ("face",)},
              "bangs": {"blend": "screen"}}
    variants["modes"] = [Pose(tuple(replace(p, **change.get(p.name, {})) for p in pose.parts))
                         for pose in poses]
out = {}
for name, group in variants.items():
    best = None
    for _ in range(5):
        t = time.process_time()
        for pose in group:
            composite_premultiplied(pose, sources, size, rig.canvas.background)
        ms = (time.process_time() - t) / len(group) * 1000
        best = ms if best is None else min(best, ms)
    out[name] = best
print(json.dumps(out))
"""


def blend_section(repeats: int, baseline: str) -> list[str]:
    """The cost of blend modes and clipping: this tree's compositing with and without them,
    and ``baseline``'s (the compositor before modes) on the same drawings."""
    base = baseline_tree(baseline)
    runs: dict[str, list[dict]] = {"baseline": [], "new": []}
    for _ in range(repeats):
        if base is not None:
            runs["baseline"].append(run_py(BLEND_STEP, [SHOT, "normal"], base))
        runs["new"].append(run_py(BLEND_STEP, [SHOT, "modes"], ROOT))
    if base is not None:
        shutil.rmtree(base, ignore_errors=True)
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    lines = ["## Blend modes and clipping", "",
             f"Measured {stamp} (`bench/bench.py --blend-only`): compositing the sample's "
             "distinct drawings on one core (CPU time per drawing, the best of 5 passes, median "
             f"of {repeats} processes); **baseline** = commit `{baseline}` (source-over only), "
             "**new** = this tree; *modes* gives three of the 18 parts a mode or a clip "
             "(blush multiply, nose clipped to the face, bangs screen).", "",
             "| tree | all parts normal | three parts with modes |", "|---|---|---|"]
    if runs["baseline"]:
        lines.append(f"| baseline | {med([r['normal'] for r in runs['baseline']]):.1f} ms | |")
    lines.append(f"| new | {med([r['normal'] for r in runs['new']]):.1f} ms | "
                 f"{med([r['modes'] for r in runs['new']]):.1f} ms |")
    lines += ["", f"Machine: {'; '.join(m[2:] for m in machine()[:2])}; load average at the end "
                  f"{os.getloadavg()[0]:.1f}.", ""]
    return lines


def med(values) -> float:
    return statistics.median(values)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3, help="runs per case and pipeline (median reported)")
    ap.add_argument("--long-repeats", type=int, default=24, help="long shot = 100 x this frames")
    ap.add_argument("--only-fsync", action="store_true",
                    help="only the fsync comparison (updates its section of results.md)")
    ap.add_argument("--spine-only", action="store_true",
                    help="run only the Spine vs spine-canvaskit section and update it in results.md")
    ap.add_argument("--plan-only", action="store_true",
                    help="run only the plan against shot length section (and bench/plan_cost.png)")
    ap.add_argument("--plan-baseline", default="main",
                    help="git ref the plan section measures against (default main)")
    ap.add_argument("--spine-examples", type=Path, metavar="EXAMPLES",
                    help="also time the official example rigs (spineboy-pro, raptor-pro, "
                         "celestial-circus-pro) from this spine-runtimes examples/ folder")
    ap.add_argument("--farm-only", action="store_true",
                    help="run only the render farm section and update it in results.md")
    ap.add_argument("--blend-only", action="store_true",
                    help="run only the blend-mode compositing section (against --blend-baseline)")
    ap.add_argument("--blend-baseline", default="ba1b274",
                    help="the commit before blend modes, for --blend-only (default ba1b274)")
    ap.add_argument("--baseline", default=DEFAULT_BASELINE,
                    help=f"git commit of today's pipeline (default {DEFAULT_BASELINE}); 'none' skips it")
    ap.add_argument("--step-repeats", type=int, help="runs of the per-step measure (default --repeats)")
    ap.add_argument("--cases", default=",".join(k for k, _, _ in CASES),
                    help="comma-separated render cases (default all)")
    ap.add_argument("--review-only", action="store_true",
                    help="run only the review page section and update it in results.md")
    ap.add_argument("--review-baseline", default=REVIEW_BASELINE,
                    help=f"git commit of the review page before the speed work (default "
                    f"{REVIEW_BASELINE})")
    ap.add_argument("--quick", action="store_true",
                    help="only the steps and the sample renders (no long shot, profile, fsync, farm)")
    args = ap.parse_args()
    cases = [c for c in CASES if c[0] in args.cases.split(",")]
    OUT.mkdir(parents=True, exist_ok=True)
    if args.only_fsync:
        print("bench: fsync vs --no-fsync ...", flush=True)
        update_section(fsync_cases(args.repeats))
        return
    # one section alone: (flag given, what it measures, the section, what else it writes)
    alone = [
        (args.spine_only, "Spine vs spine-canvaskit",
         lambda: (compile_bytecode(ROOT), spine_section(args.repeats, args.spine_examples))[1], ""),
        (args.blend_only, "blend modes and clipping",
         lambda: blend_section(args.repeats, args.blend_baseline), ""),
        (args.plan_only, "the plan against shot length",
         lambda: plan_section(args.repeats, args.plan_baseline), " and bench/plan_cost.png"),
        (args.review_only, "review page", lambda: review_section(args.repeats, args.review_baseline), ""),
    ]
    for given, what, section, also in alone:
        if given:
            print(f"bench: {what} ...", flush=True)
            update_section(section())
            shutil.rmtree(OUT, ignore_errors=True)
            print(f"bench: wrote {RESULTS}{also}")
            return
    if args.farm_only:
        print("bench: render farm ...", flush=True)
        section = farm_section(args.repeats)
        stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        section[2] = f"Measured {stamp} (`bench/bench.py --farm-only`). " + section[2]
        RESULTS.write_text(splice_section(RESULTS.read_text(), section))
        shutil.rmtree(OUT, ignore_errors=True)
        print(f"bench: wrote {RESULTS}")
        return
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load_start = os.getloadavg()
    kept = RESULTS.read_text() if RESULTS.exists() else ""
    trees: dict[str, tuple[Path, list[str]]] = {}
    base = baseline_tree(args.baseline) if args.baseline != "none" else None
    if base is not None:
        trees["today"] = (base, [])
    trees["new"] = (ROOT, [])
    trees["new, pillow PNG"] = (ROOT, ["--png-encoder", "pillow"])

    for tree, _ in trees.values():
        compile_bytecode(tree)
    steps: dict = {}
    renders: dict = {}
    ctx = {"args": args, "started": started, "load_start": load_start, "trees": trees, "base": base,
           "steps": steps, "renders": renders, "cases": cases, "short": None, "long": None,
           "profile": None}
    print("bench: steps on one core ...", flush=True)
    for r in range(args.step_repeats or args.repeats):
        for name, tree, enc in ([("today", base, "pillow")] if base is not None else []) + \
                [("new", ROOT, "fpng")]:
            s = run_py(STEPS, [enc, str(OUT / f"steps-{r}")], tree)
            steps.setdefault(name, []).append(s)
    write_results(ctx)
    print("bench: sample renders ...", flush=True)
    for case in cases:  # results written after each case: a stopped bench keeps what it measured
        renders.update(render_cases(trees, args.repeats, [case]))
        write_results(ctx)
    if args.quick:  # the sections not measured are kept from the last full run
        keep_sections(kept, ("## Durable frames", "## Render farm", "## Spine:", "## Plan:", NOTES))
        shutil.rmtree(OUT, ignore_errors=True)
        if base is not None:
            shutil.rmtree(base, ignore_errors=True)
        print(f"bench: wrote {RESULTS} (--quick: the long shot, profile, fsync and farm "
              "sections were not measured)")
        return
    print("bench: long shot ...", flush=True)
    ctx["short"] = long_case(1, 2)
    ctx["long"] = long_case(args.long_repeats, 2)
    print("bench: compositing profile ...", flush=True)
    ctx["profile"] = profile_composite()
    write_results(ctx)
    print("bench: fsync vs --no-fsync ...", flush=True)
    update_section(fsync_cases(args.repeats))
    print("bench: render farm ...", flush=True)
    RESULTS.write_text(splice_section(RESULTS.read_text(), farm_section(args.repeats)))
    print("bench: Spine vs spine-canvaskit ...", flush=True)
    update_section(spine_section(args.repeats, args.spine_examples))
    print("bench: the plan against shot length ...", flush=True)
    update_section(plan_section(args.repeats, args.plan_baseline))
    print("bench: review page ...", flush=True)
    update_section(review_section(args.repeats, args.review_baseline))
    keep_sections(kept, (NOTES,))
    shutil.rmtree(OUT, ignore_errors=True)
    if base is not None:
        shutil.rmtree(base, ignore_errors=True)
    print(f"bench: wrote {RESULTS}")


# -- the review page: live re-plan, time to screen, a long shot's page -----------------------

#: The review page before this session's speed work of issue 28 (keep-alive, the page data per
#: timing, the re-timed frame first; the page's drawings by threads).
REVIEW_BASELINE = "5ae45ae"
#: The changes a director tries, in order (each a POST /api/plan body).
REVIEW_CHANGES = [{"koma": 2}, {"koma": 3}, {"koma": 2, "tame": 3}, {"koma": 4},
                  {"spacing": "even"}, {"koma": 2}, {"tame": 3}, {}]

REVIEW_REPLAN = """
import json, sys, tempfile, time
from pathlib import Path
from sakuga_render import api
from sakuga_render.review.page import LiveSession
shot = api.open_shot(sys.argv[1])
changes, repeats = json.loads(sys.argv[2]), int(sys.argv[3])
folder = Path(tempfile.mkdtemp(prefix="sakuga-bench-review-"))
api.write_review_page(shot, folder, scale=0.5)
s = LiveSession(folder, shot.name, shot.renderable_rig(), shot.motion, shot.settings,
                scale=0.5, settings_file=str(shot.path))
lazy = hasattr(s, "poses")
out = []
for r in range(repeats):
    for ch in changes:
        c0, w0 = time.process_time(), time.perf_counter()
        doc = s.replan(dict(ch, frame=40) if lazy else ch)
        c1, w1 = time.process_time(), time.perf_counter()
        ids = [i for _, i in doc.get("pending", [])]
        for k in range(0, len(ids), 48):  # what the page asks for next, in its batches
            s.poses({"ids": ids[k:k + 48]})
        c2, w2 = time.process_time(), time.perf_counter()
        out.append({"change": ch, "round": r, "cpu": c1 - c0, "wall": w1 - w0,
                    "rest_cpu": c2 - c1, "rest_wall": w2 - w1, "new": doc["live"]["composited"]})
print(json.dumps(out))
"""


def _median_ms(values) -> str:
    return f"{1000 * statistics.median(values):.1f}" if values else ""


def review_screen(tree: Path, repeats: int) -> list[dict]:
    """Each change typed into the served page of ``tree``: ms from typing a koma to the re-timed
    frame on screen, as the page measures it (``shown``: the animation frame after the frame
    was drawn, None in a tree whose page does not say) and as this bench's own
    animation-frame loop sees it (``loop``: one frame late when its callback runs before the
    page's), the answer's arrival (``answer``), and the page's ``data-timing`` steps."""
    sys.path.insert(0, str(ROOT / "tests"))
    from cdp import Browser, chromium_path  # type: ignore[import-not-found]

    exe = chromium_path()
    if exe is None:
        return []
    folder = Path(tempfile.mkdtemp(prefix="sakuga-bench-page-"))
    proc = subprocess.Popen([sys.executable, "-m", "sakuga_render.cli", "review", SHOT, "-o",
                             str(folder), "--serve", "--port", "0", "--quiet"], cwd=tree,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    out = []
    try:
        url = proc.stdout.readline().split()[1]
        b = Browser(exe, size=(1800, 1200))
        try:
            b.navigate(url)
            b.wait_for("document.body.dataset.ready === '1'")
            b.wait_for("!document.getElementById('live').hidden")
            # the page loaded: its part images in (a tree before data-live-ready: a second)
            if not b.evaluate("new Promise(r => { const t = performance.now(); const f = () => "
                              "document.body.dataset.liveReady ? r(true) : performance.now() - t "
                              "> 1000 ? r(false) : setTimeout(f, 20); f(); })", await_promise=True):
                b.wait_for("document.body.dataset.ready === '1'")
            b.evaluate("sakugaReview.seek(40)")
            time.sleep(0.5)  # a director looks at the page before the first change
            for _ in range(repeats):
                for koma in REVIEW_KOMAS:
                    b.evaluate("(() => { const k = document.getElementById('live-koma'); "
                               "k.focus(); k.select(); window.__v0 = document.body.dataset.version; })()")
                    b.evaluate("window.__t0 = performance.now()")
                    b.call("Input.insertText", {"text": koma})
                    loop = b.evaluate("new Promise(r => { const f = (now) => document.body.dataset."
                                      "version !== window.__v0 ? r(now - window.__t0) : "
                                      "requestAnimationFrame(f); requestAnimationFrame(f); })",
                                      await_promise=True)
                    got = b.evaluate("JSON.stringify({at: document.body.dataset.shownAt, t0: "
                                     "window.__t0, answered: document.body.dataset.answeredMs, "
                                     "timing: document.body.dataset.timing})")
                    got = json.loads(got)
                    at, answered, timing = (got.get(k) for k in ("at", "answered", "timing"))
                    out.append({"koma": koma, "loop": loop,
                                "shown": float(at) - got["t0"] if at else None,
                                "answer": int(answered) if answered else None,
                                "timing": json.loads(timing) if timing else None})
                    time.sleep(0.5)  # a director looks at the frame before the next change
        finally:
            b.close()
    finally:
        proc.terminate()
        proc.communicate(timeout=30)
        shutil.rmtree(folder, ignore_errors=True)
    return out


#: The koma typed into the page, in turn (3 is the shot's own: its drawings are files).
REVIEW_KOMAS = ("2", "4", "3", "2", "3")
#: The issue's targets (issue 28, item 7).
REVIEW_TARGETS = {"replan_ms": 30, "screen_ms": 150, "long_page_s": 5}


def _met(value: float, target: float) -> str:
    return f"<= {target:g}: {'met' if value <= target else '**not met**'}"


def review_section(repeats: int, baseline: str) -> list[str]:
    """The review page: re-plan server time, time to screen, a 1001-frame shot's page; the
    trees interleaved (a browser session, then a long page, of each in turn)."""
    base = baseline_tree(baseline)
    trees = ([(f"before (`{baseline}`)", base)] if base is not None else []) + [("this tree", ROOT)]
    load0 = os.getloadavg()[0]
    loads = [load0]
    replan: dict[str, list] = {}
    screen: dict[str, list[dict]] = {name: [] for name, _ in trees}
    page: dict[str, list[dict]] = {name: [] for name, _ in trees}
    long_shots = {name: write_long_shot(10, tree) for name, tree in trees}
    for name, tree in trees:
        compile_bytecode(tree)
        replan[name] = json.loads(subprocess.run(
            [sys.executable, "-c", REVIEW_REPLAN, SHOT, json.dumps(REVIEW_CHANGES),
             str(repeats)], cwd=tree, capture_output=True, text=True,
            check=True).stdout.strip().splitlines()[-1])
    rounds = max(repeats, 4)  # 5 changes a round: at least 20 changes per tree
    for r in range(rounds):
        for name, tree in trees:
            screen[name] += review_screen(tree, 1)
            loads.append(os.getloadavg()[0])
            if r < repeats:
                out = OUT / f"review-long-{r}"
                got = run_py(RUNNER, ["review", str(long_shots[name]), "-o", str(out),
                                      "--quiet"], tree)
                if got["code"] != 0:
                    raise SystemExit(f"bench: the long page failed in {tree} (exit "
                                     f"{got['code']}); run review on {long_shots[name]} there")
                page[name].append(got)
                shutil.rmtree(out, ignore_errors=True)
                loads.append(os.getloadavg()[0])
    if base is not None:
        shutil.rmtree(base, ignore_errors=True)
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    names = [name for name, _ in trees]
    med = statistics.median

    def fig(name: str) -> dict:
        rows = replan[name]
        scr = screen[name]
        shown = [x["shown"] for x in scr if x["shown"] is not None]
        own = shown or [x["loop"] for x in scr]
        return {"first": med([r["cpu"] for r in rows if r["round"] == 0]) * 1000,
                "later": (med([r["cpu"] for r in rows if r["round"] > 0]) * 1000
                          if repeats > 1 else float("nan")),
                "wall": med([r["wall"] for r in rows]) * 1000,
                "rest": sum(r["rest_cpu"] for r in rows if r["round"] == 0) * 1000,
                "screen": (med(own), max(own)) if own else None, "own": bool(shown),
                "loop": (med([x["loop"] for x in scr]), max(x["loop"] for x in scr)) if scr else None,
                "answer": med([x["answer"] for x in scr if x["answer"] is not None])
                if any(x["answer"] is not None for x in scr) else None,
                "page_wall": med([p["wall"] for p in page[name]]),
                "page_walls": [p["wall"] for p in page[name]],
                "page_cpu": med([p["cpu"] for p in page[name]]), "changes": len(scr)}

    figs = {name: fig(name) for name in names}
    now = figs[names[-1]]
    t = REVIEW_TARGETS

    def both(key: str, fmt: str) -> str:
        return " | ".join(fmt.format(figs[n][key]) if figs[n][key] is not None else "-"
                          for n in names)

    def pair(key: str) -> str:
        return " | ".join(f"{figs[n][key][0]:.0f} / {figs[n][key][1]:.0f}"
                          if figs[n][key] else "no chromium" for n in names)

    lines = ["## Review page: live re-plan, time to screen, a long shot's page", "",
             f"Measured {stamp} (`bench/bench.py --review-only --review-baseline {baseline}`, or "
             f"the full run) on {platform.machine()} with {os.cpu_count()} cores shared with "
             f"other users, load average {min(loads):.1f}-{max(loads):.1f} (1 min; "
             f"{load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end), both trees in "
             "the same run, interleaved. **Re-plan**: `LiveSession.replan` of the sample "
             "(`wave`, 101 frames, `--scale 0.5`) for each change "
             + ", ".join(json.dumps(c) for c in REVIEW_CHANGES)
             + f" in turn, {repeats} rounds; medians of CPU (process time) and wall; the first "
             "round plans each timing, later rounds meet timings tried before. *rest*: the "
             "server CPU of the `/api/poses` requests the page then makes for the drawings "
             "not posed yet (in the background, after the frame is on screen). **To screen**: "
             "headless Chromium (software, 1800x1200) on the served page at frame 40, once it "
             "has loaded (its part images in: `data-live-ready`; a tree before it, 1 s) and "
             "0.5 s after; "
             f"{now['changes']} changes per tree (koma {', '.join(REVIEW_KOMAS)}, {rounds} "
             "browser sessions, 0.5 s apart), from the bench typing the koma (before the input "
             "event is sent) to the animation frame after the re-timed frame is drawn, median "
             "and max; measured by the page (`data-shownAt`) where it says, else (the tree "
             "before) by the bench's own animation-frame loop, which sees a frame late when its "
             "callback runs before the page's (that loop's figure is given for both). **Long "
             "page**: `sakuga-render review` of the sample's motion repeated 10 times (1001 "
             f"frames), a fresh process, {repeats} runs per tree, median wall and CPU s.", "",
             "| | " + " | ".join(names) + " | target (this tree) |",
             "|---|" + "---|" * len(names) + "---|",
             f"| re-plan server CPU ms, first try | {both('first', '{:.1f}')} | "
             f"{_met(now['first'], t['replan_ms'])} |",
             f"| re-plan server CPU ms, timing tried before | {both('later', '{:.1f}')} | "
             f"{_met(now['later'], t['replan_ms'])} |",
             f"| re-plan server wall ms (median) | {both('wall', '{:.1f}')} | |",
             f"| rest: server CPU ms of the poses asked after (first round, all) | "
             f"{both('rest', '{:.0f}')} | |",
             f"| new frame on screen ms after typing, median / max | {pair('screen')} | "
             + (f"median {_met(now['screen'][0], t['screen_ms'])}; max "
                f"{_met(now['screen'][1], t['screen_ms'])}" if now["screen"] else "") + " |",
             f"| the same seen by the bench's animation-frame loop, median / max | "
             f"{pair('loop')} | |",
             f"| of which until the answer is in, median | {both('answer', '{:.0f}')} | |",
             f"| page of a 1001-frame shot, wall s (median of {repeats}) | "
             f"{both('page_wall', '{:.2f}')} | {_met(now['page_wall'], t['long_page_s'])} |",
             f"| the same, CPU s (process and threads) | {both('page_cpu', '{:.2f}')} | |", ""]
    steps = [x["timing"] for x in screen[names[-1]] if x["timing"]]
    if steps:
        keys = [k for k in steps[0] if k not in ("change", "server")]
        lines += ["Where this tree's time to screen goes (the page's `data-timing`, ms after "
                  "the input event, medians): " + ", ".join(
                      f"{k} {med([s[k] for s in steps if k in s]):.0f}" for k in keys)
                  + f"; the server's own ms in the answer {med([s['server'] for s in steps]):.0f}"
                  + ".", ""]
    lines += ["Each re-plan, CPU ms (first round): " + "; ".join(
        f"{name}: " + ", ".join(f"{json.dumps(r['change'])} {1000 * r['cpu']:.0f}"
                                for r in replan[name] if r["round"] == 0) for name in names),
              "", "Each time to screen, ms: " + "; ".join(
        f"{name}: " + ", ".join(f"{x['shown'] if x['shown'] is not None else x['loop']:.0f}"
                                for x in screen[name]) for name in names),
              "", "Each 1001-frame page, wall s: " + "; ".join(
        f"{name}: " + ", ".join(f"{w:.2f}" for w in figs[name]["page_walls"]) for name in names),
              ""]
    for line in lines[6:16]:
        print("bench:", line)
    return lines


#: A hand-written section of results.md (measurements by hand, with their dates) that every
#: run keeps.
NOTES = "## Where each millisecond goes"


def keep_sections(old_text: str, heads: tuple[str, ...]) -> None:
    """Put the sections of ``old_text`` (results.md before this run) starting with ``heads``
    back into results.md."""
    for head in heads:
        if head in old_text:
            body = old_text.split(head, 1)[1].split("\n## ", 1)[0].rstrip("\n")
            update_section((head + body).splitlines())


def write_results(ctx: dict) -> None:
    """bench/results.md from what has been measured so far."""
    args, started, load_start, trees, base = (ctx[k] for k in ("args", "started", "load_start",
                                                                "trees", "base"))
    steps, renders, cases, short, long, profile = (ctx[k] for k in ("steps", "renders", "cases",
                                                                     "short", "long", "profile"))
    load_end = os.getloadavg()
    frames = 101
    names = list(trees)
    ref = "today" if base is not None else None
    lines = [f"# Benchmark results ({started})", "",
             "Written by `make bench` (bench/bench.py). Medians of "
             f"{args.repeats} runs per case and pipeline (steps: {args.step_repeats or args.repeats}); "
             "every render is a fresh "
             "`sakuga-render render` process, process start included. "
             + (f"**today** = the pipeline of commit `{args.baseline}` (Pillow warp and zlib PNG, "
                "OpenImageIO EXR), run from a copy of that commit in the same run; " if ref else "")
             + "**new** = this tree; **new, pillow PNG** = this tree with `--png-encoder pillow`.", "",
             "## Machine", *machine(),
             f"- load average (1 min) at start {load_start[0]:.1f}, at end {load_end[0]:.1f}; "
             "per-run loads below. The machine is shared by several engineers, so wall times "
             "depend on their load; CPU seconds (process + workers) move less.", "",
             "## Sample shot, whole renders (101 frames of output, 1920x1080)", "",
             "| case | pipeline | wall s | frames/s | CPU s | load (median) | target fps | "
             "wall: today / this | peak RSS main / worker MB |",
             "|---|---|---|---|---|---|---|---|---|"]
    for key, label, _ in cases:
        for name in names:
            if (key, name) not in renders:
                continue
            rec = renders[(key, name)]
            wall = med(rec["wall"])
            ratio = (f"{med(renders[(key, ref)]['wall']) / wall:.2f}x" if ref and name != ref else "")
            target = TARGET_FPS.get(key)
            met = ""
            if target and name == "new":
                met = f"{target} ({'met' if frames / wall >= target else 'not met'})"
            elif target:
                met = str(target)
            lines.append(f"| {label} | {name} | {wall:.2f} | {frames / wall:.1f} | "
                         f"{med(rec['cpu']):.2f} | {med(rec['load']):.1f} | {met} | {ratio} | "
                         f"{max(rec['rss']):.0f} / {max(rec['wrss']):.0f} |")
    lines += ["", "Each run: " + "; ".join(
        f"{key} [{name}] " + ", ".join(f"{w:.2f}" for w in renders[(key, name)]["wall"])
        for key, _, _ in cases for name in names if (key, name) in renders) + " s.", ""]

    snames = [n for n in names if n in steps]
    lines += ["## Each step on one core (one thread), per distinct drawing of the sakuga sample",
              "", "Median over the sample's distinct drawings (this tree: "
              f"{steps['new'][0]['drawings'] if 'new' in steps else '?'}), then over the runs; "
              "CPU time of the process "
              "(`time.process_time`, one thread asked of every library), so other users' load "
              "inflates it less than wall time.", "",
              "| step | " + " | ".join(snames) + (" | today / new |" if ref else " |"),
              "|---|" + "---|" * len(snames) + ("---|" if ref else "")]

    def step_of(name, k):
        return 1000 * med([s["steps"][k] for s in steps[name]])

    step_names = {"composite": "compositing (18 parts)", "png": "PNG encode",
                  "linear": "sRGB -> linear half (EXR pixels)", "exr": "EXR encode (half RGBA, zip)",
                  "write": "file writes (the PNG and the EXR of one frame)"}
    for k, label in step_names.items():
        row = [f"{step_of(n, k):.1f} ms" if step_of(n, k) or k != "linear" else "(in the EXR encode)"
               for n in snames]
        ratio = ""
        if ref:
            ratio = (f" {step_of(ref, k) / step_of('new', k):.1f}x |" if step_of("new", k)
                     else " |")
        lines.append(f"| {label} | " + " | ".join(row) + " |" + ratio)
    tot = {n: sum(step_of(n, k) for k in step_names) for n in snames}
    lines.append("| **per drawing, total** | " + " | ".join(f"**{tot[n]:.1f} ms**" for n in snames)
                 + (f" | **{tot[ref] / tot['new']:.1f}x** |" if ref else " |"))
    pose_ms = {n: 1000 * med([s["pose_per_frame"] for s in steps[n]]) for n in snames}
    load_ms = {n: 1000 * med([s["load_sources"] for s in steps[n]]) for n in snames}
    open_ms = {n: 1000 * med([s.get("open", float("nan")) for s in steps[n]]) for n in snames}
    lines += ["| finding the runs: posing the frames, per frame of the shot (this tree poses only "
              "a frame whose channel values differ from the previous frame's) | "
              + " | ".join(f"{pose_ms[n]:.2f} ms" for n in snames) + (" |" if ref else "|"),
              "| opening the shot, once per process (read and check the files, decoding the "
              "part images; the plan) | "
              + " | ".join(f"{open_ms[n]:.0f} ms" for n in snames) + (" |" if ref else "|"),
              "| preparing the part images, once per process (premultiply, pad; this tree "
              "takes the images the loader's check decoded, today's decodes them again) | "
              + " | ".join(f"{load_ms[n]:.0f} ms" for n in snames) + (" |" if ref else "|"), "",
              "Median file sizes: " + "; ".join(
                  f"{n}: PNG {med([s['sizes']['png'] for s in steps[n]]) / 1024:.0f} KiB, EXR "
                  f"{med([s['sizes']['exr'] for s in steps[n]]) / 1024:.0f} KiB" for n in snames) + ".", ""]
    comp_new = step_of("new", "composite")
    lines += ["## Targets (new pipeline)", "",
              f"- compositing on one core: {comp_new:.1f} ms per 1080p drawing (target <= 25 ms: "
              f"{'met' if comp_new <= 25 else 'not met'}"
              + (f"; today {step_of(ref, 'composite'):.1f} ms)" if ref else ")")]
    for key, label, _ in cases:
        if key in TARGET_FPS:
            if (key, "new") not in renders:
                continue
            wall = med(renders[(key, 'new')]["wall"])
            lines.append(f"- {label}: {frames / wall:.1f} fps ({wall:.2f} s, load "
                         f"{med(renders[(key, 'new')]['load']):.1f}; target >= {TARGET_FPS[key]} fps: "
                         f"{'met' if frames / wall >= TARGET_FPS[key] else 'not met'})")
    if long is None:
        lines += ["", "(the long shot and the profile were not measured in this run)", ""]
    else:
        lines += [f"- long shot: {long['frames']} frames vs {short['frames']} (960x540, PNG+EXR, jobs 2): "
                  f"{long['cpu_per_frame_ms']:.1f} vs {short['cpu_per_frame_ms']:.1f} ms CPU per frame "
                  f"({long['per_frame_ms']:.1f} vs {short['per_frame_ms']:.1f} ms wall, load "
                  f"{long['load']:.1f} / {short['load']:.1f}); peak RSS main {long['rss_mb']:.0f} vs "
                  f"{short['rss_mb']:.0f} MB ({100 * (long['rss_mb'] / short['rss_mb'] - 1):+.1f} %), workers "
                  f"{long['workers_rss_mb']:.0f} vs {short['workers_rss_mb']:.0f} MB "
                  f"({100 * (long['workers_rss_mb'] / short['workers_rss_mb'] - 1):+.1f} %) (target: flat, "
                  "within 10 %)", "",
                  "## Where compositing time goes (cProfile, new pipeline, sakuga distinct drawings, by own time)",
                  "", "```", profile, "```", ""]
    RESULTS.write_text("\n".join(lines))


if __name__ == "__main__":
    main()
