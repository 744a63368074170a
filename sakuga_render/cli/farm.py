"""``sakuga-render farm``: many shots as chunks of frames on Dask workers.

Wiring only (the work is in `sakuga_render.farm`)::

    sakuga-render farm SHOT [SHOT ...] --out DIR [--chunk N] [--scheduler ADDRESS]
                       [--resume] [--keep-going] [render options]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import OutputError
from .common import (EPILOG, Progress, StopOnSignals, add_render_output_flags, add_sakuga_flags,
                     background_flag, overrides)

FARM_EPILOG = ("Every shot renders into DIR/NAME/ as `render SHOT --out DIR/NAME` does. "
               "docs/farm.md: clusters, faults, resume.")


def add_commands(sub: Any) -> dict[str, Any]:
    f = sub.add_parser("farm", help="render many shots as chunks on a Dask cluster",
                       example="sakuga-render farm hana/wave.shot.json hana/talk.shot.json "
                       "--out out/farm",
                       epilog=f"{EPILOG} {FARM_EPILOG}",
                       description="Render shots in chunks of frames as Dask tasks, on a "
                       "local cluster (one worker process per core) or a running one "
                       "(--scheduler); each shot goes to DIR/NAME/, byte-identical to "
                       "`render`.")
    f.add_argument("shots", nargs="+", type=Path, metavar="SHOT",
                   help="a .shot.json file")
    add_sakuga_flags(f, audio=False)
    add_render_output_flags(f)
    g = f.add_argument_group("farm")
    g.add_argument("--chunk", type=int, metavar="N",
                   help="frames per task (default: about 4 s of work per task, and at least "
                   "4 tasks per worker)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, tcp://HOST:PORT (default: start a local "
                   "cluster of --jobs worker processes)")
    g.add_argument("--keep-going", action="store_true",
                   help="render the good shots when some are bad (or fail); exit status 2")
    f.set_defaults(func=cmd_farm)
    return {"farm": cmd_farm}


def cmd_farm(args: argparse.Namespace) -> int:
    from ..farm import FarmOptions, assign_chunks, farm_client, prepare_shots, run_farm
    from ..render import check_jobs, parse_formats

    if args.name:
        raise OutputError("farm: --name is not for many shots; each shot's frames are named "
                          "after the shot (its \"name\" field)")
    if args.chunk is not None and args.chunk < 1:
        raise OutputError(f"--chunk {args.chunk}: expected 1 or more frames per task")
    check_jobs(args.jobs)
    if args.scheduler is not None and "://" not in args.scheduler:
        raise OutputError(f"--scheduler {args.scheduler}: expected an address like "
                          "tcp://HOST:8786")
    opts = FarmOptions(args.out, parse_formats(args.format), args.frames, args.scale,
                       args.png_level, args.exr_compression, background_flag(args), args.link,
                       args.resume, args.force, args.chunk, args.keep_going)
    with Progress(len(args.shots), args.quiet, "checking shots", unit="shot") as bar:
        shots, bad = prepare_shots(args.shots, opts, overrides(args), progress=bar)
    if bad and not args.keep_going:
        # one line per bad shot, the last one saying that nothing was rendered
        n, many = len(shots), len(bad) > 1
        bad[-1] += (f"; {len(bad) if many else 'a'} bad shot{'s' if many else ''}, nothing "
                    f"rendered{f' (the {n} good ones not started)' if n else ''}: fix "
                    f"{'them' if many else 'it'}, or add --keep-going to render the others")
    for line in bad:
        print(f"sakuga-render: error: {line}", file=sys.stderr)
    if bad and not args.keep_going:
        return 2
    notes: list[str] = []
    summary = None
    if shots:
        with farm_client(args.scheduler, args.jobs) as client:
            assign_chunks(shots, args.chunk, max(1, sum(client.nthreads().values())))
            total = sum(s.last - s.first + 1 for s in shots)
            with _FarmBar(total, len(shots), args.quiet) as bar:
                with StopOnSignals() as stop:
                    summary = run_farm(client, shots, opts, progress=bar, stop=stop, notes=notes)
    if not args.quiet:
        for note in notes:
            print(f"sakuga-render: {note}", file=sys.stderr)
        if summary is not None:
            print(summary.line(args.out))
    failed = summary.failed if summary is not None else []
    for line in failed:
        print(f"sakuga-render: error: {line}", file=sys.stderr)
    return 2 if bad or failed else 0


class _FarmBar:
    """One progress bar for the whole job: frames done / total, shots done."""

    def __init__(self, total: int, shots: int, quiet: bool):
        self.shots = shots
        self.inner = Progress(total, quiet, "farm")

    def __enter__(self) -> _FarmBar:
        self.inner.__enter__()
        self(0, 0, self.shots)
        return self

    def __call__(self, frames: int, shots_done: int, shots: int) -> None:
        if self.inner.bar is not None:
            self.inner.bar.set_postfix_str(f"shots {shots_done}/{shots}", refresh=False)
        self.inner(frames)

    def __exit__(self, *exc: object) -> None:
        self.inner.__exit__(*exc)
