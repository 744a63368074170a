"""The ``render`` and ``plan`` commands (any input format: see `sakuga_render.formats`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..io.atomic import write_text
from .common import (EPILOG, Output, add_command, add_input_flags, add_output_flag, add_quiet_flag,
                     add_render_output_flags, check_render_flags, open_from_args, render_with_args,
                     shot_input_files)

__all__ = ["add_commands", "cmd_render", "cmd_plan", "cmd_sample", "write_plan"]


def cmd_render(args: argparse.Namespace) -> int:
    check_render_flags(args)  # bad output flags are refused before anything is loaded
    return render_with_args(args, open_from_args(args, renderable=True))


def write_plan(plan: Any, fmt: str, output: Output | None, inputs: Sequence[str | Path] = ()) -> None:
    """The plan as JSON or CSV, to ``-o`` (a file, or ``DIR/NAME.plan.json|csv``; atomically,
    never one of ``inputs``) or to stdout, written as it goes (`Plan.json_chunks`)."""
    pieces = plan.json_chunks() if fmt == "json" else plan.csv_chunks()
    if output:
        from ..io.overwrite import check_output_file

        default = f"{plan.name}.plan.{fmt}"
        check_output_file(output.file(default), inputs, output.flag)
        write_text(output.make_folder(default), pieces)
    else:
        for piece in pieces:
            sys.stdout.write(piece)


def plan_command(args: argparse.Namespace, shot: Any) -> int:
    """``plan``: the opened ``shot``'s plan to ``-o`` (never one of its inputs) or stdout."""
    write_plan(shot.plan, args.format, args.output, shot_input_files(shot))
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    if args.output:
        args.output.check()
    return plan_command(args, open_from_args(args))


def cmd_sample(args: argparse.Namespace) -> int:
    """``sakuga-render sample DIR``: the sample character, and what to run next."""
    from ..sample import write_sample

    result = write_sample(args.dir, force=args.force)
    if not args.quiet:
        print("\n".join(result.lines()))
    return 0


def add_plan_output_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", choices=["json", "csv"], default="json")
    add_output_flag(p, "FILE|DIR/", "write to FILE (or DIR/NAME.plan.json|csv), not stdout",
                    required=False)


def add_commands(sub: Any) -> dict[str, Any]:
    add_command(sub, "render", cmd_render, (add_input_flags, add_render_output_flags),
                help="render frames to PNG / OpenEXR sequences", epilog=EPILOG,
                example="sakuga-render render hana/wave.shot.json --out out/wave --koma 2",
                description="Render a shot (or a rig and a motion, or a Spine skeleton) to "
                "image sequences NAME.####.png / NAME.####.exr in --out.")
    add_command(sub, "plan", cmd_plan, (add_input_flags, add_plan_output_flags),
                help="print the per-frame timing plan (JSON or CSV)",
                example="sakuga-render plan hana/wave.shot.json --format csv -o out/",
                epilog=EPILOG, description="Compute the whole-shot plan: body source time, "
                "drawing numbers, keys, mouth and eye values and shapes, and a summary.")
    s = add_command(sub, "sample", cmd_sample,
                    help="write the sample character hana and its shots into DIR",
                    example="sakuga-render sample ~/hana-sample",
                    epilog=EPILOG, description="Write the bundled sample character (rigs, "
                    "motions, the shots wave, talk and pan, dialogue.wav, part images) into "
                    "DIR/hana/, a self-contained folder that renders wherever it is; print "
                    "the commands to run next.")
    s.add_argument("dir", type=Path, metavar="DIR", help="a new or empty folder")
    s.add_argument("--force", action="store_true",
                   help="write into a folder that is not empty (replaces the sample's own files "
                   "in DIR/hana/, nothing else)")
    add_quiet_flag(s)
    return {"render": cmd_render, "plan": cmd_plan, "sample": cmd_sample}
