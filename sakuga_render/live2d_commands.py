"""CLI wiring of the Live2D converter: ``sakuga-render live2d convert`` and ``live2d plan``.

``add_commands(sub)`` adds the ``live2d`` sub-command (with its own
``convert`` and ``plan``) to the ``sakuga-render`` sub-parsers and returns
``{"live2d": run}``; ``run(args)`` returns the exit status.
``load_live2d_inputs(path, args)`` is what the main ``plan`` command and the
motion graphs use to accept a ``.motion3.json`` alone (no rig).

The input and the flags are all checked before anything is written, and the
output is written through a temporary file renamed into place: bad input
writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from .errors import OutputError

__all__ = ["add_commands", "add_role_flags", "settings_from_args",
           "load_live2d_inputs", "cmd_convert", "cmd_plan", "run", "print_notes"]

DESCRIPTION = ("Convert a Live2D Cubism motion (.motion3.json) to limited-animation timing: "
               "parameters held on koma (counted at 24 fps) with tame/tsume spacing, a "
               "three-shape mouth and anime blinks, written as stepped curves any Cubism runtime "
               "plays.")


def add_role_flags(group) -> None:
    """``--mouth`` and ``--eyes``: which parameter ids are repainted as mouth and eyes."""
    group.add_argument("--mouth", metavar="ID[,ID]",
                       help="mouth parameter ids (default ParamMouthOpenY, PARAM_MOUTH_OPEN_Y; "
                       "'none': no mouth repaint)")
    group.add_argument("--eyes", metavar="ID[,ID]",
                       help="eye parameter ids, blinking in sync (default ParamEyeLOpen, "
                       "ParamEyeROpen, PARAM_EYE_L_OPEN, PARAM_EYE_R_OPEN; 'none': no blink "
                       "repaint)")


def settings_from_args(args: argparse.Namespace):
    """The `SakugaSettings` of the flags (defaults for those not given)."""
    from .cli import settings_with_flags
    from .shot import SakugaSettings

    return settings_with_flags(SakugaSettings(), args)


def load_live2d_inputs(path, args: argparse.Namespace):
    """Read a motion3.json and plan it with the flags: ``(name, rig, motion, plan)``.

    ``rig`` is a `Live2DRig` (the parameters with their roles, no bones or
    parts), ``motion`` a `Live2DMotion` (``motion.notes`` holds the reader's
    warnings). ``args`` needs the sakuga flags (``koma``, ``spacing``, ``tame``,
    ``tsume``, ``keys``, ``seed``, ``smooth``); ``mouth`` and ``eyes`` are optional.
    """
    from .io.live2d import motion_of, parse_ids, read_motion3, rig_of
    from .plan import build_plan

    settings = settings_from_args(args)
    mouth = parse_ids(getattr(args, "mouth", None), "--mouth")
    eyes = parse_ids(getattr(args, "eyes", None), "--eyes")
    motion = motion_of(read_motion3(path))
    rig = rig_of(motion, mouth, eyes)
    origin = "--keys" if getattr(args, "keys", None) is not None else None
    plan = build_plan(motion.name, rig, motion, settings, settings_file=origin)
    return motion.name, rig, motion, plan


def print_notes(motion, quiet: bool = False) -> None:
    """The reader's notes as ``sakuga-render: warning: FILE: ...`` lines on stderr."""
    if quiet:
        return
    for note in motion.notes:
        print(f"sakuga-render: warning: {motion.path}: {note}", file=sys.stderr)


def _output_path(out: Path, source: Path) -> Path:
    """``-o`` as a file, or a folder for ``NAME.sakuga.motion3.json``; its folder must exist."""
    if out.is_dir() or str(out).endswith(("/", "\\")):
        folder = out
        name = source.name
        stem = name[: -len(".motion3.json")] if name.lower().endswith(".motion3.json") \
            else source.stem
        out = folder / f"{stem}.sakuga.motion3.json"
    if not out.parent.is_dir():
        raise OutputError(f"folder '{out.parent}' does not exist; create it or choose another -o",
                          file=out)
    return out


def _summary(path: Path, motion, rig, plan) -> str:
    from .rig import Role

    doc = motion.doc
    n_model = sum(1 for c in doc.curves if c.target == "Model")
    mouth = ", ".join(rig.role_ids(Role.MOUTH_OPEN)) or "none"
    eyes = ", ".join(rig.role_ids(Role.EYE_OPEN)) or "none"
    if plan.settings.smooth:
        return (f"wrote {path}: {len(doc.curves)} curves copied unchanged (smooth), counts "
                "recounted")
    s = plan.summary()
    return (f"wrote {path}: {len(motion.channels)} curves stepped at 24 fps on "
            f"{plan.settings.koma}s ({s['drawings']} drawings, {len(s['keys'])} keys), mouth "
            f"{mouth}, eyes {eyes} ({len(plan.blinks)} blinks), {n_model} Model curve"
            f"{'s' if n_model != 1 else ''} copied; Fps {doc.fps:g} and Duration "
            f"{doc.duration:g} s kept")


def cmd_convert(args: argparse.Namespace) -> int:
    """``sakuga-render live2d convert IN -o OUT``: write the sakuga motion3.json."""
    from .io.atomic import write_text
    from .io.live2d import converted_document, dumps

    source = Path(args.input)
    out = _output_path(Path(args.output), source)
    name, rig, motion, plan = load_live2d_inputs(source, args)
    text = dumps(converted_document(motion.doc, plan))
    write_text(out, text)
    print_notes(motion, args.quiet)
    if not args.quiet:
        print(_summary(out, motion, rig, plan))
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """``sakuga-render live2d plan IN``: the per-frame plan (24 fps) as JSON or CSV."""
    from .io.atomic import write_text

    if args.output is not None and not Path(args.output).parent.is_dir():
        raise OutputError(f"folder '{Path(args.output).parent}' does not exist; create it or "
                          "choose another -o", file=args.output)
    name, rig, motion, plan = load_live2d_inputs(Path(args.input), args)
    text = plan.to_json() if args.format == "json" else plan.to_csv()
    print_notes(motion)
    if args.output:
        write_text(args.output, text)
    else:
        sys.stdout.write(text)
    return 0


def run(args: argparse.Namespace) -> int:
    """Dispatch ``live2d convert`` / ``live2d plan``."""
    return {"convert": cmd_convert, "plan": cmd_plan}[args.live2d_command](args)


def add_commands(sub) -> dict[str, Callable[[argparse.Namespace], int]]:
    """Add ``live2d`` (sub-commands ``convert``, ``plan``) to ``sub``; return ``{"live2d": run}``."""
    from .cli import EPILOG, _Parser, add_sakuga_flags

    epilog = EPILOG.rstrip(".") + ", docs/live2d.md (Live2D)."
    l2 = sub.add_parser("live2d", help="convert Live2D Cubism motions (.motion3.json)",
                        description=DESCRIPTION, epilog=epilog)
    lsub = l2.add_subparsers(dest="live2d_command", required=True, parser_class=_Parser,
                             metavar="{convert,plan}")
    c = lsub.add_parser("convert", help="write the sakuga version of a motion3.json",
                        description=DESCRIPTION + " Model curves, fades, UserData and Meta are "
                        "kept; counts are exact.", epilog=epilog)
    c.add_argument("input", metavar="IN.motion3.json", help="the Live2D motion")
    c.add_argument("-o", "--output", required=True, metavar="OUT.motion3.json",
                   help="the converted motion (or a folder for NAME.sakuga.motion3.json)")
    add_sakuga_flags(c, audio=False)
    c.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p = lsub.add_parser("plan", help="print the per-frame timing plan of a motion3.json",
                        description="The whole motion's plan on the 24 fps timeline: body source "
                        "time, drawings, keys, mouth and eye values and shapes, and a summary.",
                        epilog=epilog)
    p.add_argument("input", metavar="IN.motion3.json", help="the Live2D motion")
    add_sakuga_flags(p, audio=False)
    p.add_argument("--format", choices=["json", "csv"], default="json")
    p.add_argument("-o", "--output", type=Path, metavar="FILE", help="write to FILE, not stdout")
    return {"live2d": run}
