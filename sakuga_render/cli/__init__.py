"""The ``sakuga-render`` command line: argument parsing and wiring only.

One module per command group (`core`: render, plan; `review`: graphs, sheet,
movie, timesheet; `spine`; `live2d`), the flags they share in `common`.
Every leaf parser sets ``func``; the work is done by `sakuga_render.api`.

Exit status: 0 on success, 2 on bad input (one line on stderr, no traceback),
130 / 143 when interrupted by Ctrl-C / SIGTERM.
"""

from __future__ import annotations

import signal
import sys
from typing import Any

from ..errors import SakugaError
from . import core, farm, importer, live2d, review, spine
from .common import EPILOG, Parser

__all__ = ["build_parser", "main", "Parser"]


def build_parser() -> Parser:
    parser = Parser(prog="sakuga-render", epilog=EPILOG,
                    example="sakuga-render sample . && sakuga-render render hana/wave.shot.json "
                    "--out out/wave",
                    description="Render cut-out character motion with Japanese limited-"
                    "animation timing (koma, tame/tsume, three-shape mouth, blinks).")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"sakuga-render {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in (core, importer, review, live2d, spine, farm):
        group.add_commands(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM outside a render, handled like Ctrl-C (exit status 143 instead of 130)."""


def _on_sigterm(signum: int, frame: Any) -> None:  # pragma: no cover - exercised in a subprocess
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return int(args.func(args))
    except SakugaError as exc:
        print(f"sakuga-render: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        code = getattr(exc, "exit_code", 143 if isinstance(exc, Terminated) else 130)
        hint = ("; complete frames are kept: run the same command with --resume to continue"
                if getattr(args, "renders", False) else "")
        print(f"sakuga-render: interrupted{hint}", file=sys.stderr)
        return code
    finally:
        signal.signal(signal.SIGTERM, previous)
