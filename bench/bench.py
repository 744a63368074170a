"""Benchmarks of the renderer (``make bench``): writes bench/results.md.

Measured, never asserted: the sample shot at 1920x1080 to PNG+EXR (smooth and
sakuga, --jobs 1 and 2), the encode-only limit for the same distinct frames
(encode and write from memory with the same encoders, in this run), the
compositing cost alone with a profile summary, and a long synthetic shot
(about 2400 frames) against a 100-frame one for time growth and peak memory,
and the cost of durable frames (fsync of every file and folder, the default)
against ``--no-fsync``, interleaved in the same run (``--only-fsync`` runs
just that and updates its section of bench/results.md).
Every render runs in a fresh process (the CLI), so peak RSS is per render.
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
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sakuga_render.io.images import encode_png, write_exr  # noqa: E402
from sakuga_render.motion import load_motion  # noqa: E402
from sakuga_render.plan import build_plan  # noqa: E402
from sakuga_render.raster import composite, to_linear_premultiplied  # noqa: E402
from sakuga_render.cutout import open_rig  # noqa: E402
from sakuga_render.frames import FrameSource  # noqa: E402
from sakuga_render.shot import apply_overrides, load_shot  # noqa: E402

SHOT = ROOT / "rigs" / "hana" / "wave.shot.json"
OUT = ROOT / "bench" / "out"
RESULTS = ROOT / "bench" / "results.md"

RUNNER = """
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
    """One render in a fresh process; returns wall seconds, peak RSS (self, workers), summary.

    Peak RSS of the render process is its VmHWM (ru_maxrss would inherit the
    benchmark's own high-water mark across fork and exec).
    """
    proc = subprocess.run([sys.executable, "-c", RUNNER, *args], capture_output=True, text=True,
                          cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"bench: render failed: {' '.join(args)}\n{proc.stderr}")
    lines = proc.stdout.strip().splitlines()
    stats = json.loads(lines[-1])
    stats["summary"] = lines[-2] if len(lines) > 1 else ""
    return stats


def machine() -> list[str]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import OpenImageIO
    import PIL

    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return [f"- CPU: {cpu}, {os.cpu_count()} cores, {mem:.0f} GiB",
            f"- {platform.platform()}, Python {platform.python_version()}",
            f"- numpy {np.__version__}, Pillow {PIL.__version__}, OpenImageIO "
            f"{OpenImageIO.__version__}"]


def median(values):
    return statistics.median(values)


def render_case(label, extra, repeats):
    times, rss, workers = [], [], []
    for r in range(repeats):
        out = OUT / f"{label}-{r}"
        shutil.rmtree(out, ignore_errors=True)
        s = run_render(["render", str(SHOT), "--out", str(out), "--quiet", *extra])
        times.append(s["wall"])
        rss.append(s["rss_self_kb"])
        workers.append(s["rss_children_kb"])
        shutil.rmtree(out, ignore_errors=True)
    return {"label": label, "wall": median(times), "runs": times, "rss_mb": max(rss) / 1024,
            "workers_rss_mb": max(workers) / 1024}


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
        on, off = median(times[True]), median(times[False])
        lines.append(f"| {label} | {on:.2f} | {off:.2f} | {100 * (on / off - 1):+.1f} % |")
        print(f"  fsync {label}: {on:.2f} s vs {off:.2f} s", flush=True)
    return lines + [""]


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


# -- encode-only limit --------------------------------------------------------------

def distinct_frames(smooth: bool):
    shot = load_shot(SHOT)
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    settings = apply_overrides(shot.settings, smooth=True) if smooth else shot.settings
    plan = build_plan(shot.name, rig, motion, settings)
    size = (rig.canvas.width, rig.canvas.height)
    frames = FrameSource(rig, plan, size)
    sources = frames.sources
    runs = list(frames.runs(0, plan.n_frames - 1))
    t = time.perf_counter()
    images = [composite(pose, sources, size, rig.canvas.background) for pose, _, _ in runs]
    composite_s = time.perf_counter() - t
    return rig, plan, sources, runs, images, composite_s


def _encode_one(args):
    img, folder, i = args
    p = Path(folder)
    (p / f"e.{i:04d}.png").write_bytes(encode_png(img, 1))
    write_exr(p / f"e.{i:04d}.exr", to_linear_premultiplied(img), frame=i)
    return i


def _init_encoder():
    import OpenImageIO as oiio
    oiio.attribute("threads", 1)


def encode_only(images, jobs: int, repeats: int) -> float:
    times = []
    for r in range(repeats):
        folder = OUT / f"encode-{jobs}-{r}"
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        work = [(img, str(folder), i) for i, img in enumerate(images)]
        if jobs == 1:
            t = time.perf_counter()
            for w in work:
                _encode_one(w)
            times.append(time.perf_counter() - t)
        else:
            with ProcessPoolExecutor(jobs, mp_context=get_context("spawn"),
                                     initializer=_init_encoder) as pool:
                list(pool.map(_encode_one, work[:2]))  # warm the workers up
                t = time.perf_counter()
                list(pool.map(_encode_one, work, chunksize=1))
                times.append(time.perf_counter() - t)
        shutil.rmtree(folder, ignore_errors=True)
    return median(times)


def profile_composite(runs, sources, size, background) -> str:
    prof = cProfile.Profile()
    prof.enable()
    for pose, _, _ in runs:
        composite(pose, sources, size, background)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(8)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith("ncalls"))
    return "\n".join(lines[start:start + 9])


# -- long shot ------------------------------------------------------------------------

def write_long_shot(repeats: int) -> Path:
    """The sample motion repeated ``repeats`` times (100 frames each) as one long shot."""
    src = json.loads((ROOT / "rigs/hana/wave.motion.json").read_text())
    channels = []
    for ch in src["channels"]:
        keys = []
        for r in range(repeats):
            for k in ch["keys"]:
                if r > 0 and k["frame"] == 0:
                    continue
                keys.append({**k, "frame": k["frame"] + 100 * r})
        channels.append({**ch, "keys": keys})
    folder = OUT / "long"
    folder.mkdir(parents=True, exist_ok=True)
    motion = folder / f"long{repeats}.motion.json"
    motion.write_text(json.dumps({**src, "name": f"long{repeats}",
                                  "duration_frames": 100 * repeats + 1, "channels": channels}))
    shot = folder / f"long{repeats}.shot.json"
    shot.write_text(json.dumps({"schema": "sakuga_render.shot", "version": 1,
                                "name": f"long{repeats}", "rig": str(ROOT / "rigs/hana/rig.json"),
                                "motion": motion.name,
                                "sakuga": {"koma": 3, "spacing": "both", "seed": 7}}))
    return shot


def long_case(repeats: int, jobs: int) -> dict:
    shot = write_long_shot(repeats)
    out = OUT / f"long-out-{repeats}"
    shutil.rmtree(out, ignore_errors=True)
    s = run_render(["render", str(shot), "--out", str(out), "--quiet", "--format", "png,exr",
                    "--scale", "0.5", "--jobs", str(jobs)])
    n = 100 * repeats + 1
    shutil.rmtree(out, ignore_errors=True)
    return {"frames": n, "wall": s["wall"], "per_frame_ms": 1000 * s["wall"] / n,
            "rss_mb": s["rss_self_kb"] / 1024, "workers_rss_mb": s["rss_children_kb"] / 1024}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3, help="runs per case (median reported)")
    ap.add_argument("--long-repeats", type=int, default=24, help="long shot = 100 x this frames")
    ap.add_argument("--only-fsync", action="store_true",
                    help="only the fsync comparison (updates its section of results.md)")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.only_fsync:
        print("bench: fsync vs --no-fsync ...", flush=True)
        update_section(fsync_cases(args.repeats))
        shutil.rmtree(OUT, ignore_errors=True)
        print(f"bench: wrote {RESULTS}")
        return
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    print("bench: sample renders ...", flush=True)
    cases = []
    for mode, flags in (("sakuga", []), ("smooth", ["--smooth"])):
        for jobs in (1, 2):
            c = render_case(f"{mode}-j{jobs}", [*flags, "--jobs", str(jobs)], args.repeats)
            c.update(mode=mode, jobs=jobs)
            cases.append(c)
            print(f"  {c['label']}: {c['wall']:.2f} s", flush=True)

    print("bench: fsync vs --no-fsync ...", flush=True)
    durability = fsync_cases(args.repeats)

    print("bench: long shot ...", flush=True)
    short = long_case(1, 2)
    long = long_case(args.long_repeats, 2)

    print("bench: encode-only limit and compositing ...", flush=True)
    limits = {}
    drawings = {}
    comp = {}
    profile = ""
    for mode in ("sakuga", "smooth"):
        rig, plan, sources, runs, images, composite_s = distinct_frames(mode == "smooth")
        drawings[mode] = len(runs)
        comp[mode] = 1000 * composite_s / len(runs)
        limits[mode] = {j: encode_only(images, j, args.repeats) for j in (1, 2)}
        if mode == "sakuga":
            profile = profile_composite(runs, sources, (rig.canvas.width, rig.canvas.height),
                                        rig.canvas.background)
        del images

    frames = 101
    lines = [f"# Benchmark results ({started})", "", "Written by `make bench` (bench/bench.py); "
             "medians of {} runs, each render a fresh `sakuga-render render` process.".format(
                 args.repeats), "", "## Machine", *machine(), "",
             "## Sample shot: 101 frames, 1920x1080, PNG (level 1) + EXR (half, zip)", "",
             "| case | jobs | wall s (median) | frames/s | distinct drawings | s per drawing | "
             "peak RSS main MB | peak RSS worker MB | render / encode-only (same jobs) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in cases:
        d = drawings[c["mode"]]
        ratio = c["wall"] / limits[c["mode"]][c["jobs"]]
        lines.append(f"| {c['mode']} | {c['jobs']} | {c['wall']:.2f} | {frames / c['wall']:.1f} | "
                     f"{d} | {c['wall'] / d:.3f} | {c['rss_mb']:.0f} | {c['workers_rss_mb']:.0f} | "
                     f"{ratio:.2f} |")
    sak2 = next(c for c in cases if c["mode"] == "sakuga" and c["jobs"] == 2)
    smo2 = next(c for c in cases if c["mode"] == "smooth" and c["jobs"] == 2)
    lines += ["", "## Encode-only limit (the same distinct frames, encoded and written from memory)",
              "", "| frames of | jobs | distinct frames | encode+write s (median) |", "|---|---|---|---|"]
    for mode in ("sakuga", "smooth"):
        for j in (1, 2):
            lines.append(f"| {mode} | {j} | {drawings[mode]} | {limits[mode][j]:.2f} |")
    target = limits["sakuga"][2] / 0.7
    lines += ["", "## Targets", "",
              f"- sakuga, --jobs 2: {sak2['wall']:.2f} s against an encode-only limit of "
              f"{limits['sakuga'][2]:.2f} s: ratio {sak2['wall'] / limits['sakuga'][2]:.2f} "
              f"(target <= {1 / 0.7:.2f}, i.e. {target:.2f} s): "
              f"{'met' if sak2['wall'] <= target else 'NOT met'}",
              f"- sakuga / smooth wall time (--jobs 2): {sak2['wall'] / smo2['wall']:.2f} "
              f"(distinct drawings {drawings['sakuga']} / {drawings['smooth']} = "
              f"{drawings['sakuga'] / drawings['smooth']:.2f})",
              f"- long shot: {long['frames']} frames vs {short['frames']} (960x540, PNG+EXR, jobs 2): "
              f"{long['per_frame_ms']:.1f} vs {short['per_frame_ms']:.1f} ms per frame; peak RSS "
              f"main {long['rss_mb']:.0f} vs {short['rss_mb']:.0f} MB "
              f"({100 * (long['rss_mb'] / short['rss_mb'] - 1):+.1f} %), workers "
              f"{long['workers_rss_mb']:.0f} vs {short['workers_rss_mb']:.0f} MB "
              f"({100 * (long['workers_rss_mb'] / short['workers_rss_mb'] - 1):+.1f} %) (target: within 10 %)",
              f"- compositing alone (1080p, one process): {comp['sakuga']:.1f} ms per distinct "
              f"sakuga frame, {comp['smooth']:.1f} ms per smooth frame", "",
              "## Where compositing time goes (cProfile, sakuga distinct frames, by own time)", "",
              "```", profile, "```", "", *durability]
    RESULTS.write_text("\n".join(lines))
    shutil.rmtree(OUT, ignore_errors=True)
    print(f"bench: wrote {RESULTS}")


if __name__ == "__main__":
    main()
