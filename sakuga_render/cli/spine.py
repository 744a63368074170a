"""The Spine commands: ``spine render``, ``spine plan`` and ``export-spine``.

Wiring only (the work is in `sakuga_render.io.spine`; inputs are opened by
`sakuga_render.formats`, so ``render`` and ``plan`` take a skeleton too).
`add_commands` adds the parsers to the CLI's sub-parsers and returns
``{command: function}``::

    sakuga-render spine render SKELETON.json|.skel [--atlas A.atlas | --images DIR] --out DIR
    sakuga-render spine plan   SKELETON.json|.skel [...] [--format json|csv] [-o FILE]
    sakuga-render export-spine SKELETON.json|.skel [...] -o OUT.json

``SKELETON`` may also be a Spine shot file (``"schema": "sakuga_render.spine_shot"``)
naming the skeleton, images, animation, skin, roles, canvas and sakuga
settings; flags override it. See ``docs/spine.md``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import SakugaError
from .common import (EPILOG as MAIN_EPILOG, Parser, add_command, add_render_output_flags,
                     add_sakuga_flags, add_spine_input_flags, check_output_not_input,
                     check_render_flags, dispatcher, add_output_flag, open_from_args, render_with_args)
from .core import add_plan_output_flags, plan_command

__all__ = ["add_commands", "cmd_export_spine"]

EPILOG = "Docs: docs/spine.md (Spine import, roles, export)."


def _add_import_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("skeleton", type=Path, metavar="SKELETON",
                   help="a Spine skeleton .json (3.7, 3.8, 4.x), a binary .skel (3.8, 4.0-4.2) "
                   "or a .spine-shot.json")
    add_spine_input_flags(p)
    add_sakuga_flags(p)


def _open(args: argparse.Namespace, renderable: bool = False) -> Any:
    shot = open_from_args(args, renderable=renderable)
    if shot.opened.format != "Spine skeleton":
        raise SakugaError(f"{args.skeleton}: not a Spine skeleton ({shot.opened.format}); use "
                          "`sakuga-render render` / `plan` for it")
    return shot


def _cmd_render(args: argparse.Namespace) -> int:
    check_render_flags(args)
    return render_with_args(args, _open(args, renderable=True))


def _cmd_plan(args: argparse.Namespace) -> int:
    return plan_command(args, _open(args))


def cmd_export_spine(args: argparse.Namespace) -> int:
    from ..io.spine import export_spine
    from ..io.spine.binary import is_skel

    args.output.check()
    if not args.output.is_folder and is_skel(args.output.path):
        raise SakugaError(f"-o {args.output.text}: export-spine writes Spine JSON, not a binary "
                          ".skel; name the output .json (Spine imports it with Import Data)")
    shot = _open(args)
    imp, plan = shot.opened.native, shot.plan
    if imp.rig.animation is None:
        raise SakugaError("the skeleton has no animations; nothing to export", file=imp.rig.path)
    given = Path(args.skeleton).name
    stem = next((given[:-len(x)] for x in (".skel.bytes", ".skel", ".json") if given.endswith(x)),
                given)
    default = f"{stem}.sakuga.json"
    check_output_not_input(args.output.file(default), shot, args.output.flag)
    out, name = export_spine(imp, plan, args.output.make_folder(default), name=args.export_name,
                             replace=args.replace)
    summary = plan.summary()
    binary = (f" as Spine {imp.skeleton.version_text} JSON (the input {imp.rig.path.name} is "
              "binary; export-spine writes JSON)" if is_skel(imp.rig.path) else "")
    print(f"wrote {out}{binary}: animation '{name}' ({summary['drawings']} drawings over "
          f"{plan.n_frames} frames at 24 fps)")
    return 0


def add_commands(sub: Any) -> dict[str, Any]:
    """Add ``spine`` (``render``, ``plan``) and ``export-spine``; return ``{command: function}``."""
    epilog = f"{MAIN_EPILOG} {EPILOG}"
    sp = sub.add_parser("spine", help="render or plan a Spine skeleton's animation",
                        example="sakuga-render spine render kumo.json --animation talk --out out/kumo",
                        epilog=epilog, description="Import a Spine skeleton (JSON 3.7, 3.8, 4.x or "
                        "binary .skel 3.8, 4.0-4.2) with region attachments and apply the "
                        "sakuga stage to one animation.")
    ssub = sp.add_subparsers(dest="spine_command", required=True, parser_class=Parser,
                             metavar="{render,plan}")
    add_command(ssub, "render", _cmd_render, (_add_import_flags, add_render_output_flags),
                help="render the animation to PNG / OpenEXR sequences",
                example="sakuga-render spine render kumo.json --animation talk --out out/kumo",
                epilog=epilog, description="Render a Spine animation with sakuga timing "
                "to NAME.####.png / NAME.####.exr in --out.")
    add_command(ssub, "plan", _cmd_plan, (_add_import_flags, add_plan_output_flags),
                help="print the per-frame timing plan (JSON or CSV)",
                example="sakuga-render spine plan kumo.json --animation talk -o out/",
                epilog=epilog, description="The whole animation's plan on the 24 fps "
                "timeline: body source time, drawings, keys, mouth and eye values.")
    e = add_command(sub, "export-spine", cmd_export_spine, (_add_import_flags,),
                    help="write the sakuga timing back into a Spine JSON",
                    example="sakuga-render export-spine kumo.json --animation talk -o out/",
                    epilog=epilog, description="Write the skeleton JSON (also for a .skel input) "
                    "with one more "
                    "animation: stepped keys at each drawing of the sakuga plan, and the "
                    "mouth and eye attachment switches.")
    o = e.add_argument_group("export")
    add_output_flag(o, "OUT.json|DIR/", "the skeleton JSON to write (or DIR/NAME.sakuga.json)")
    o.add_argument("--export-name", metavar="NAME",
                   help="name of the new animation (default: ANIMATION_sakuga)")
    o.add_argument("--replace", action="store_true",
                   help="replace the source animation instead of adding one")
    return {**dispatcher("spine"), "export-spine": cmd_export_spine}
