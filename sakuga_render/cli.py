"""The ``sakuga-render`` command line: argument parsing and wiring only.

Exit status: 0 on success, 2 on bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from .errors import SakugaError
from .jsondoc import load_json
from .timing import Spacing

EPILOG = "Docs: README.md (commands), docs/formats.md (rig, motion and shot files)."


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def add_sakuga_flags(p: argparse.ArgumentParser, *, audio: bool = True, live2d_roles: bool = True):
    """The sakuga settings flags (shared by every command that plans a shot); returns the group."""

    g = p.add_argument_group("sakuga settings (override the shot file)")
    g.add_argument("--smooth", action="store_true",
                   help="the original motion unchanged (no koma, no repaint)")
    g.add_argument("--koma", type=int, help="frames each drawing is held: 1, 2, 3, 4 ...")
    g.add_argument("--spacing", choices=[s.value for s in Spacing],
                   help="inbetween spacing of every segment")
    g.add_argument("--tame", type=float, metavar="S",
                   help="tame (slow out of the start key) of strength S > 1")
    g.add_argument("--tsume", type=float, metavar="S",
                   help="tsume (slow into the end key) of strength S > 1")
    g.add_argument("--keys", metavar="LIST", help="key frames, e.g. 0,10,25,35 (or 'auto')")
    g.add_argument("--seed", type=int, help="seed of the mouth's random shapes")
    if audio:
        g.add_argument("--audio", type=Path, metavar="FILE",
                       help="dialogue WAV that drives the mouth (PCM or float, mono or stereo); "
                       "replaces the shot's cues")
        g.add_argument("--audio-offset", type=int, metavar="N",
                       help="frames the mouth drawing leads the sound by (default 1; negative: "
                       "lags)")
    if live2d_roles:
        from .live2d_commands import add_role_flags

        add_role_flags(g)
    return g


def settings_with_flags(settings, args: argparse.Namespace):
    """``settings`` with the sakuga flags of ``args`` applied (flags not given change nothing)."""
    from .shot import apply_overrides, parse_keys_flag

    keys = parse_keys_flag(args.keys) if getattr(args, "keys", None) is not None else "unset"
    spacing = getattr(args, "spacing", None)
    return apply_overrides(settings, koma=getattr(args, "koma", None),
                           spacing=Spacing(spacing) if spacing else None,
                           tame=getattr(args, "tame", None), tsume=getattr(args, "tsume", None),
                           keys=keys, seed=getattr(args, "seed", None),
                           smooth=getattr(args, "smooth", False),
                           audio=getattr(args, "audio", None),
                           audio_offset=getattr(args, "audio_offset", None))


def _add_inputs(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", nargs="+", metavar="SHOT | RIG MOTION",
                   help="a .shot.json file, or a rig.json and a .motion.json (plan, graphs and "
                   "timesheet also take a Live2D .motion3.json alone)")
    add_sakuga_flags(p)


def add_render_output_flags(r: argparse.ArgumentParser) -> None:
    """The output options of every command that renders frames (``render``, ``spine render``)."""
    o = r.add_argument_group("output")
    o.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    o.add_argument("--format", default="png,exr", help="comma-separated: png, exr (default both)")
    o.add_argument("--frames", metavar="A-B", help="inclusive frame range (default: all)")
    o.add_argument("--name", help="frame file name prefix (default: the shot's name)")
    o.add_argument("--scale", type=float, default=1.0,
                   help="proxy resolution factor in (0, 1], e.g. 0.5 for 960x540")
    o.add_argument("--png-level", type=int, default=1, help="PNG zlib level 0-9 (default 1: fast)")
    o.add_argument("--exr-compression", default="zip", help="zip (default), none, piz, dwaa")
    o.add_argument("--background", help="'#RRGGBB', '#RRGGBBAA' or 'transparent' (default: rig)")
    o.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: the number of cores); output is identical "
                   "for any value")
    o.add_argument("--link", action="store_true",
                   help="hard-link the frames of a held drawing instead of copying them")
    o.add_argument("--resume", action="store_true",
                   help="skip frames already complete for the same inputs (after an interrupt)")
    o.add_argument("--force", action="store_true",
                   help="render into a folder that holds another shot's frames")
    o.add_argument("--quiet", action="store_true", help="print nothing but errors (no progress)")


def background_flag(args: argparse.Namespace):
    """``--background`` as RGBA, or None for the rig's own."""
    from .jsondoc import Node
    from .rig import parse_colour

    if not getattr(args, "background", None):
        return None
    return parse_colour(Node({"background": args.background}, "--background"), "background",
                        "transparent")


def render_with_args(args: argparse.Namespace, rig, plan, source: str) -> int:
    """Render ``plan`` with the output flags: progress bar, clean stop, summary line."""
    from .render import RenderOptions, check_options, parse_formats, parse_frames, render

    formats = parse_formats(args.format)
    frames = parse_frames(args.frames, plan.n_frames) if args.frames else None
    opts = RenderOptions(args.out, formats, frames, args.scale, args.png_level,
                         args.exr_compression, args.name, background_flag(args), args.jobs,
                         args.link, args.resume, args.force, source)
    check_options(opts)
    total = (frames[1] - frames[0] + 1) if frames else plan.n_frames
    label = f"{plan.name}{' (smooth)' if plan.settings.smooth else ''}"
    with _progress(total, args.quiet, label) as bar:
        with _StopOnSignals() as stop:
            summary = render(rig, plan, opts, progress=bar, stop=stop)
    if not args.quiet:
        for note in summary.notes:
            print(f"sakuga-render: {note}", file=sys.stderr)
        print(summary.line(args.out))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sakuga-render", epilog=EPILOG,
                     description="Render cut-out character motion with Japanese limited-"
                     "animation timing (koma, tame/tsume, three-shape mouth, blinks).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("render", help="render frames to PNG / OpenEXR sequences", epilog=EPILOG,
                       description="Render a shot (or a rig and a motion) to image sequences "
                       "NAME.####.png / NAME.####.exr in --out.")
    _add_inputs(r)
    add_render_output_flags(r)

    p = sub.add_parser("plan", help="print the per-frame timing plan (JSON or CSV)",
                       epilog=EPILOG, description="Compute the whole-shot plan: body source time, "
                       "drawing numbers, keys, mouth and eye values and shapes, and a summary.")
    _add_inputs(p)
    p.add_argument("--format", choices=["json", "csv"], default="json")
    p.add_argument("-o", "--output", type=Path, metavar="FILE", help="write to FILE, not stdout")

    from .live2d_commands import add_commands as add_live2d_commands
    from .review.commands import add_commands as add_review_commands
    from .spine_commands import add_commands as add_spine_commands

    parser.commands = {"render": cmd_render, "plan": cmd_plan, **add_review_commands(sub),
                       **add_live2d_commands(sub), **add_spine_commands(sub)}
    return parser


def load_inputs(args: argparse.Namespace, *, renderable: bool = False):
    """Resolve the inputs and flags to (shot, rig, motion, plan).

    A Live2D ``.motion3.json`` alone plans without a rig (its parameters only);
    ``renderable=True`` (render, sheet, movie) refuses it with a one-line error.
    """
    from .motion import load_motion
    from .plan import build_plan
    from .rig import load_rig
    from .shot import SakugaSettings, Shot, load_shot

    if len(args.inputs) == 1 and str(args.inputs[0]).endswith(".motion3.json"):
        from .live2d_commands import load_live2d_inputs, print_notes

        path = Path(args.inputs[0])
        if renderable:
            raise SakugaError(f"{path}: a motion3.json has no model to draw; use `sakuga-render "
                              "live2d convert` for the motion, or plan, graphs and timesheet")
        name, rig, motion, plan = load_live2d_inputs(path, args)
        print_notes(motion, getattr(args, "quiet", False))
        return Shot(name, path, path, plan.settings, path), rig, motion, plan
    if len(args.inputs) == 1:
        shot = load_shot(args.inputs[0])
    elif len(args.inputs) == 2:
        rig_path, motion_path = map(Path, args.inputs)
        doc = load_json(rig_path)
        if isinstance(doc, dict) and doc.get("schema") == "sakuga_render.motion":
            rig_path, motion_path = motion_path, rig_path
        shot = Shot(motion_path.name.split(".")[0], rig_path, motion_path, SakugaSettings())
    else:
        raise SakugaError(f"expected a shot file, or a rig and a motion (got {len(args.inputs)} "
                          "paths)")
    if getattr(args, "mouth", None) or getattr(args, "eyes", None):
        raise SakugaError("--mouth and --eyes name the roles of a Live2D motion's parameters; "
                          "a rig gives its parameters roles in rig.json")
    settings = settings_with_flags(shot.settings, args)
    rig = load_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    origin = "--keys" if args.keys is not None else (str(shot.path) if shot.path else None)
    plan = build_plan(shot.name, rig, motion, settings, settings_file=origin)
    return shot, rig, motion, plan


def cmd_render(args: argparse.Namespace) -> int:
    from .render import parse_formats

    parse_formats(args.format)  # an unknown format is refused before anything is loaded
    background_flag(args)
    shot, rig, motion, plan = load_inputs(args, renderable=True)
    source = (str(shot.path.resolve()) if shot.path else
              f"{shot.rig_path.resolve()} + {shot.motion_path.resolve()}")
    return render_with_args(args, rig, plan, source)


def cmd_plan(args: argparse.Namespace) -> int:
    from .io.atomic import write_text

    shot, rig, motion, plan = load_inputs(args)
    text = plan.to_json() if args.format == "json" else plan.to_csv()
    if args.output:
        write_text(args.output, text)
    else:
        sys.stdout.write(text)
    return 0


class _progress:
    """A tqdm progress bar on stderr (frames, frames per second); silent with --quiet."""

    def __init__(self, total: int, quiet: bool, label: str):
        self.bar = None
        if not quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc=label, unit="frame", file=sys.stderr,
                            dynamic_ncols=True, leave=False)

    def __enter__(self):
        return self

    def __call__(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.close()


class Terminated(KeyboardInterrupt):
    """SIGTERM outside a render, handled like Ctrl-C (exit status 143 instead of 130)."""


def _on_sigterm(signum, frame):  # pragma: no cover - exercised in a subprocess test
    raise Terminated()


class _StopOnSignals:
    """During a render, Ctrl-C and SIGTERM ask it to stop between drawings (a callable
    returning the exit status to use, 0 while no signal came)."""

    def __init__(self):
        self.code = 0

    def _handler(self, signum, frame):
        self.code = 143 if signum == signal.SIGTERM else 130

    def __enter__(self):
        self.saved = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return lambda: self.code

    def __exit__(self, *exc):
        for s, h in self.saved.items():
            signal.signal(s, h)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return parser.commands[args.command](args)
    except SakugaError as exc:
        print(f"sakuga-render: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        code = getattr(exc, "exit_code", 143 if isinstance(exc, Terminated) else 130)
        rendering = args.command == "render" or getattr(args, "spine_command", None) == "render"
        hint = ("; complete frames are kept: run the same command with --resume to continue"
                if rendering else "")
        print(f"sakuga-render: interrupted{hint}", file=sys.stderr)
        return code
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
