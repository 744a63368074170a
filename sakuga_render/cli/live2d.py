"""The Live2D commands: ``sakuga-render live2d convert`` and ``live2d plan``.

``add_commands(sub)`` adds the ``live2d`` sub-command (with its own
``convert`` and ``plan``) to the ``sakuga-render`` sub-parsers and returns
``{"live2d": run}``; ``run(args)`` returns the exit status. The main
``plan``, ``graphs`` and ``timesheet`` commands take a ``.motion3.json`` too
(through `sakuga_render.formats`).

The input and the flags are all checked before anything is written, and the
output is written through a temporary file renamed into place: bad input
writes nothing.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..api import open_shot
from ..errors import OutputError, SettingsError
from ..rig import Role
from .common import (EPILOG, Parser, add_live2d_role_flags, add_output_flag, add_quiet_flag,
                     add_sakuga_flags, dispatcher, live2d_options, overrides, print_warnings)
from .core import add_plan_output_flags, write_plan

__all__ = ["add_commands", "load_live2d_inputs", "cmd_convert", "cmd_plan"]

DESCRIPTION = ("Convert a Live2D Cubism motion (.motion3.json) to limited-animation timing: "
               "parameters held on koma (counted at 24 fps) with tame/tsume spacing, a "
               "three-shape mouth and anime blinks, written as stepped curves any Cubism runtime "
               "plays.")


def load_live2d_inputs(path: str | Path, args: argparse.Namespace) -> tuple[str, Any, Any, Any]:
    """Read a motion3.json and plan it with the flags: ``(name, rig, motion, plan)``.

    ``rig`` is a `Live2DRig` (the parameters with their roles, no bones or
    parts), ``motion`` a `Live2DMotion` (``motion.notes`` holds the reader's
    warnings). ``args`` needs the sakuga flags (``koma``, ``spacing``, ``tame``,
    ``tsume``, ``keys``, ``seed``, ``smooth``); ``model`` (a ``.model3.json`` whose
    ``LipSync`` / ``EyeBlink`` groups give the ids), ``mouth`` and ``eyes`` are optional.
    """
    shot = open_shot(Path(path), options=live2d_options(args), **overrides(args))
    if shot.opened.format != "Live2D motion":
        raise OutputError(f"{path}: not a Live2D motion ({shot.opened.format}); use "
                          "`sakuga-render plan` for it")
    return shot.name, shot.rig, shot.motion, shot.plan


def _converted_name(source: Path) -> str:
    """The default file name of ``live2d convert -o DIR/``: ``NAME.sakuga.motion3.json``."""
    name = source.name
    stem = name[: -len(".motion3.json")] if name.lower().endswith(".motion3.json") else source.stem
    return f"{stem}.sakuga.motion3.json"


def _fade_text(meta: dict, key: str) -> str:
    from ..io.live2d import RUNTIME_DEFAULT_FADE_S

    value = meta.get(key)
    if value is None:
        return f"{RUNTIME_DEFAULT_FADE_S:g} s (none in the file: the runtime's default)"
    return f"{float(value):g} s"


def _summary(path: Path, motion: Any, rig: Any, plan: Any, meta: dict | None = None) -> str:
    doc = motion.doc
    n_model = sum(1 for c in doc.curves if c.target == "Model")
    sources = dict(getattr(rig, "role_sources", ()))
    mouth = ", ".join(rig.role_ids(Role.MOUTH_OPEN)) or "none"
    eyes = ", ".join(rig.role_ids(Role.EYE_OPEN)) or "none"
    ids = (f"; mouth ids from {sources['mouth']}, eye ids from {sources['eyes']}"
           if "mouth" in sources and "eyes" in sources else "")
    meta = meta if meta is not None else doc.raw.get("Meta", {})
    fades = (f"; fades in {_fade_text(meta, 'FadeInTime')}, out "
             f"{_fade_text(meta, 'FadeOutTime')}")
    if plan.settings.smooth:
        return (f"wrote {path}: {len(doc.curves)} curves copied unchanged (smooth), counts "
                f"recounted{fades}")
    s = plan.summary()
    face = ""
    if plan.gaze.channels:
        darts = sum(1 for made in plan.gaze.changes for c in made if c.kind in ("dart", "blink"))
        face += (f", gaze {', '.join(plan.gaze.channels)} ({darts} darts, "
                 f"{len(plan.gaze.blinks)} blinks on darts and turns)")
    if plan.brows.channels:
        face += f", brows {', '.join(plan.brows.channels)}"
    return (f"wrote {path}: {len(motion.channels)} curves stepped at 24 fps on "
            f"{plan.settings.koma}s ({s['drawings']} drawings, {len(s['keys'])} keys), mouth "
            f"{mouth}, eyes {eyes} ({len(plan.eyes.blinks)} blinks){face}, {n_model} Model curve"
            f"{'s' if n_model != 1 else ''} copied{ids}; Fps {doc.fps:g} and Duration "
            f"{doc.duration:g} s kept{fades}")


def _fade_seconds(value: str | None, flag: str) -> float | None:
    """``--fade-in S`` / ``--fade-out S``: seconds (`checks.FADE`)."""
    from ..checks import FADE

    if value is None:
        return None
    try:
        seconds = float(value)
    except ValueError:
        raise SettingsError(FADE.message(value, flag=flag)) from None
    return float(FADE.check(seconds, flag=flag))


def _notes(motion: Any) -> list[str]:
    return [f"warning: {motion.path}: {note}" for note in motion.notes]


def cmd_convert(args: argparse.Namespace) -> int:
    """``sakuga-render live2d convert IN -o OUT``: write the sakuga motion3.json."""
    from ..io.atomic import write_text
    from ..io.live2d import converted_document, dumps

    source = Path(args.input)
    args.output.check()
    out = args.output.file(_converted_name(source))
    from ..io.overwrite import check_output_file

    check_output_file(out, [source, *([args.model] if getattr(args, "model", None) else [])],
                      args.output.flag)
    fade_in = _fade_seconds(getattr(args, "fade_in", None), "--fade-in")
    fade_out = _fade_seconds(getattr(args, "fade_out", None), "--fade-out")
    name, rig, motion, plan = load_live2d_inputs(source, args)
    document = converted_document(motion.doc, plan, fade_in=fade_in, fade_out=fade_out)
    text = dumps(document)
    write_text(args.output.make_folder(out.name), text)
    if not args.quiet:
        print_warnings(_notes(motion))
        print(_summary(out, motion, rig, plan, document["Meta"]))
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """``sakuga-render live2d plan IN``: the per-frame plan (24 fps) as JSON or CSV."""
    if args.output is not None:
        args.output.check()
    name, rig, motion, plan = load_live2d_inputs(Path(args.input), args)
    print_warnings(_notes(motion))
    write_plan(plan, args.format, args.output,
               [args.input, *([args.model] if getattr(args, "model", None) else [])])
    return 0


def add_commands(sub: Any) -> dict[str, Callable[[argparse.Namespace], int]]:
    """Add ``live2d`` (sub-commands ``convert``, ``plan``) to ``sub``; return ``{"live2d": run}``."""
    epilog = EPILOG.rstrip(".") + ", docs/live2d.md (Live2D)."
    l2 = sub.add_parser("live2d", help="convert Live2D Cubism motions (.motion3.json)",
                        example="sakuga-render live2d convert talk.motion3.json -o out/",
                        description=DESCRIPTION, epilog=epilog)
    lsub = l2.add_subparsers(dest="live2d_command", required=True, parser_class=Parser,
                             metavar="{convert,plan}")
    c = lsub.add_parser("convert", help="write the sakuga version of a motion3.json",
                        example="sakuga-render live2d convert talk.motion3.json --koma 2 -o out/",
                        description=DESCRIPTION + " Model curves, fades, UserData and Meta are "
                        "kept; counts are exact.", epilog=epilog)
    c.add_argument("input", metavar="IN.motion3.json", help="the Live2D motion")
    add_output_flag(c, "OUT.motion3.json|DIR/",
                    "the converted motion (or DIR/NAME.sakuga.motion3.json)")
    add_live2d_role_flags(add_sakuga_flags(c, audio=False))
    c.add_argument("--fade-in", metavar="S", help="Meta.FadeInTime of the output, seconds (a "
                   "motion without one is cross-faded over the runtime's default 1 s; 0: the "
                   "first drawing shows at once)")
    c.add_argument("--fade-out", metavar="S", help="Meta.FadeOutTime of the output, seconds")
    add_quiet_flag(c)
    c.set_defaults(func=cmd_convert)
    p = lsub.add_parser("plan", help="print the per-frame timing plan of a motion3.json",
                        example="sakuga-render live2d plan talk.motion3.json --format csv -o out/",
                        description="The whole motion's plan on the 24 fps timeline: body source "
                        "time, drawings, keys, mouth and eye values and shapes, and a summary.",
                        epilog=epilog)
    p.add_argument("input", metavar="IN.motion3.json", help="the Live2D motion")
    add_live2d_role_flags(add_sakuga_flags(p, audio=False))
    add_plan_output_flags(p)
    p.set_defaults(func=cmd_plan)
    return dispatcher("live2d")
