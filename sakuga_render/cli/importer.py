"""``sakuga-render import CHAR.psd|CHAR.ora -o DIR``: a layered drawing to a rig folder.

Wiring only: the work is in `sakuga_render.importer` (see ``docs/import.md``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .common import add_command, add_quiet_flag, print_warnings

__all__ = ["add_commands", "cmd_import"]


def cmd_import(args: argparse.Namespace) -> int:
    from ..importer import import_file

    imported = import_file(args.file, args.output, roles=args.roles, audio=args.audio,
                           force=args.force)
    print_warnings(imported.warnings, args.quiet)
    if not args.quiet:
        n_parts, n_bones = len(imported.rig["parts"]), len(imported.rig["bones"])
        print(f"{args.file} -> {args.output}: {n_parts} parts, {n_bones} bones, "
              f"{len(imported.images)} images")
        print("\n".join(imported.tree))
        shots = [name for name in imported.documents if name.endswith(".shot.json")]
        out = Path(args.output)
        print("next: " + "; ".join(f"sakuga-render render {out / s} --out "
                                   f"{out / 'out' / s.split('.')[0]}" for s in shots))
    sys.stdout.flush()
    return 0


def add_commands(sub: Any) -> None:
    def flags(p: argparse.ArgumentParser) -> None:
        p.add_argument("file", type=Path, metavar="CHAR.psd|CHAR.ora",
                       help="a layered Photoshop (.psd, .psb) or OpenRaster (.ora) file")
        p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                       help="the rig folder to write (new or empty): rig.json, parts/, "
                            "rest.shot.json")
        p.add_argument("--roles", type=Path, metavar="roles.json",
                       help="more layer names for the face roles, e.g. {\"mouth\": [\"kuchi\"]}")
        p.add_argument("--audio", type=Path, metavar="VOICE.wav",
                       help="also write talk.shot.json: the character talking to this dialogue")
        p.add_argument("--force", action="store_true",
                       help="write into a folder that is not empty (replacing the rig's files)")
        add_quiet_flag(p)

    add_command(sub, "import", cmd_import, [flags],
                help="a layered PSD / ORA character to a rig folder (docs/import.md)",
                example="sakuga-render import CHAR.psd -o CHAR/ --audio VOICE.wav",
                description="Turn a layered drawing into a rig: groups become bones, layers "
                            "parts, the mouth and eye groups the three-shape mouth and blinks; "
                            "writes DIR/rig.json, DIR/parts/*.png and DIR/rest.shot.json "
                            "(with --audio also DIR/talk.shot.json).",
                epilog="Docs: docs/import.md.")
