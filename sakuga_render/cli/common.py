"""What the command groups share: the parser class, the flag groups, flags -> API arguments, progress.

Nothing here does stage work: flags are turned into the arguments of
`sakuga_render.api` (`input_options`, `overrides`), and `open_from_args`
calls `sakuga_render.api.open_shot`.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

from ..api import OpenShot, open_shot
from ..errors import OutputError, SakugaError
from ..formats import Live2DOptions, ReaderOptions, SpineOptions
from ..jsondoc import Node
from ..rig import Role, parse_colour
from ..shot import parse_keys_flag
from ..timing import Spacing

__all__ = ["EPILOG", "Parser", "Output", "Progress", "add_output_flag", "add_command",
           "add_quiet_flag", "add_sakuga_flags",
           "add_input_flags", "add_spine_input_flags", "add_live2d_role_flags",
           "add_render_output_flags", "overrides", "input_options",
           "open_from_args", "background_flag", "render_with_args", "print_warnings",
           "live2d_options", "parse_ids", "pair", "dispatcher"]

EPILOG = "Docs: docs/cli.md (every command and option), docs/formats.md (rig, motion and shot files)."


class Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line with exit status 2, and takes a value
    that starts with a negative number (``--origin -200,300``) as a value, not an option.

    ``example``: one command line shown at the end of ``--help`` (kept as written, not rewrapped).
    """

    def __init__(self, *args: Any, example: str | None = None, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.example = example
        # argparse's own test for "a negative number, not an option", widened to X,Y pairs
        self._negative_number_matcher = re.compile(
            r"^-\d+$|^-\d*\.\d+$|^-\d*\.?\d+,-?\d*\.?\d+$")

    def format_help(self) -> str:
        text = super().format_help()
        return f"{text}\nexample:\n  {self.example}\n" if self.example else text

    def error(self, message: str) -> NoReturn:
        # one prefix for every error, argparse's and ours: "sakuga-render: error: ..."; the
        # subcommand is named in the hint instead
        prog, _, command = self.prog.partition(" ")
        self.exit(2, f"{prog}: error: {message} (see {f'{command} ' if command else ''}--help)\n")


def dispatcher(name: str):
    """``{name: run}`` for a command group whose leaf parsers ``set_defaults(func=...)``."""
    def run(args: argparse.Namespace) -> int:
        return int(args.func(args))
    return {name: run}


def add_command(sub: Any, name: str, func: Callable[[argparse.Namespace], int],
                flags: Sequence[Callable[[argparse.ArgumentParser], object]] = (),
                **parser_kw: Any) -> argparse.ArgumentParser:
    """A leaf command ``name`` of the sub-parsers ``sub``, run by ``func``.

    ``flags`` add their arguments to its parser in order (the order of ``--help``);
    ``parser_kw`` are the parser's (``help``, ``epilog``, ``description``). Returns the parser.
    """
    p: argparse.ArgumentParser = sub.add_parser(name, **parser_kw)
    for add in flags:
        add(p)
    p.set_defaults(func=func)
    return p


# -- output paths ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Output:
    """What ``-o`` names: a file, or a folder (one that exists, or any path ending in ``/``, as
    with ``cp`` and ``mv``) that receives ``NAME.EXT`` under the command's own default name.

    One rule for every command with ``-o`` (docs/cli.md, "Output paths"). ``check`` runs before
    the inputs are loaded; ``file(default)`` is the path to write; ``make_folder(default)``
    creates its folder (after the inputs are checked, so bad input writes nothing).
    """

    text: str
    flag: str = "-o"

    @property
    def path(self) -> Path:
        return Path(self.text)

    @property
    def is_folder(self) -> bool:
        return self.text.endswith(("/", os.sep)) or self.path.is_dir()

    def file(self, default_name: str) -> Path:
        """The file to write: ``-o`` itself, or ``-o/default_name`` for a folder."""
        return self.path / default_name if self.is_folder else self.path

    def check(self) -> None:
        """Refuse an ``-o`` whose folder is blocked by a file (a missing folder is created)."""
        folder = self.path if self.is_folder else self.path.parent
        for p in (folder, *folder.parents):
            if p.exists():
                if not p.is_dir():
                    raise OutputError(f"'{p}' is a file, not a folder; choose another {self.flag}",
                                      file=self.text)
                return

    def make_folder(self, default_name: str) -> Path:
        """Create the folder of `file` (and its parents); return `file`."""
        from ..io.atomic import make_folder

        path = self.file(default_name)
        make_folder(path.parent, self.flag)
        return path


def add_output_flag(group: Any, metavar: str, help: str, *, required: bool = True,
                    flags: Sequence[str] = ("-o", "--output"), dest: str = "output") -> None:
    """``-o`` of a command that writes one file: a FILE, or a DIR/ for its default name."""
    group.add_argument(*flags, dest=dest, required=required, metavar=metavar,
                       type=lambda text: Output(text, flags[0]),
                       help=f"{help}; a folder (existing, or ending in /) gets the default name")


# -- flag groups ------------------------------------------------------------------------------

def add_quiet_flag(group: Any) -> None:
    """``--quiet`` of a command that prints one result line (a render's has its own, for progress)."""
    group.add_argument("--quiet", action="store_true", help="print nothing but errors")


def add_sakuga_flags(p: argparse.ArgumentParser, *, audio: bool = True) -> Any:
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
    g.add_argument("--mouth-phase", choices=["speech", "body"],
                   help="where the mouth's changes fall: on the body's drawing frames (body, "
                   "the default) or every mouth koma from each line's start (speech)")
    if audio:
        g.add_argument("--audio", type=Path, metavar="FILE",
                       help="dialogue WAV that drives the mouth (PCM or float, mono or stereo); "
                       "replaces the shot's cues")
        g.add_argument("--audio-offset", type=int, metavar="N",
                       help="frames the mouth drawing leads the sound by (default 1; negative: "
                       "lags)")
    return g


def add_live2d_role_flags(group: Any) -> None:
    """``--model``, ``--mouth`` and ``--eyes``: which Live2D parameter ids are repainted as mouth
    and eyes."""
    group.add_argument("--model", type=Path, metavar="NAME.model3.json",
                       help="Live2D: take the mouth and eye ids from the model's LipSync and "
                       "EyeBlink groups (--mouth / --eyes override)")
    group.add_argument("--mouth", metavar="ID[,ID]",
                       help="Live2D: mouth parameter ids (default ParamMouthOpenY, "
                       "PARAM_MOUTH_OPEN_Y; 'none': no mouth repaint)")
    group.add_argument("--eyes", metavar="ID[,ID]",
                       help="Live2D: eye parameter ids, blinking in sync (default ParamEyeLOpen, "
                       "ParamEyeROpen, PARAM_EYE_L_OPEN, PARAM_EYE_R_OPEN; 'none': no blink "
                       "repaint)")


@dataclass(frozen=True)
class SpineRoleFlags:
    """The four flags that give a Spine rig's mouth or eyes (one definition for ``--help`` and
    for reading them): ``--WORD-slot(s)`` with ``--WORD-attachments`` or ``--WORD-frames``, or
    ``--WORD-bone(s)``. ``many``: the slots and bones are comma-separated lists."""

    role: Role
    word: str  # "mouth", "eye"
    slot: str  # the slot flag, "--mouth-slot"
    bone: str  # the bone flag, "--mouth-bone"
    many: bool
    states: str  # the metavar of the three drawings, closed to open
    bone_metavar: str
    bone_help: str

    @property
    def attachments(self) -> str:
        return f"--{self.word}-attachments"

    @property
    def frames(self) -> str:
        return f"--{self.word}-frames"

    @property
    def slot_metavar(self) -> str:
        return "SLOT,SLOT" if self.many else "SLOT"

    def add_to(self, group: Any) -> None:
        """Add the four flags to ``group`` (slot, attachments, frames, bone)."""
        slots, owner = ("slots", "slots'") if self.many else ("slot", "slot's")
        group.add_argument(self.slot, metavar=self.slot_metavar, help=f"{slots} whose attachment "
                           f"switches among the three {self.word} drawings")
        group.add_argument(self.attachments, metavar=self.states,
                           help=f"the {self.word} {owner} three attachment names (default: found "
                           "by name)")
        group.add_argument(self.frames, metavar=self.states,
                           help=f"or: the {self.word} {owner} image sequence frames (0-based; "
                           f"default 0,1,2 for {slots if self.many else 'a slot'} whose only "
                           "attachment is a 3-frame sequence)")
        group.add_argument(self.bone, metavar=self.bone_metavar, help=self.bone_help)

    def values(self, args: argparse.Namespace, flag: str) -> list[str]:
        """What ``flag`` (the slot or the bone flag) gives: none, one, or (``many``) a list."""
        text = getattr(args, _dest(flag), None)
        if not text:
            return []
        return _list(text) if self.many else [text]


def _dest(flag: str) -> str:
    return flag[2:].replace("-", "_")


#: The Spine role flags, in the order of ``--help``.
SPINE_ROLE_FLAGS = (
    SpineRoleFlags(Role.MOUTH_OPEN, "mouth", "--mouth-slot", "--mouth-bone", many=False,
                   states="CLOSED,MID,OPEN", bone_metavar="BONE.PROP",
                   bone_help="or: a bone value that opens the mouth, e.g. jaw.scaleY"),
    SpineRoleFlags(Role.EYE_OPEN, "eye", "--eye-slots", "--eye-bones", many=True,
                   states="CLOSED,HALF,OPEN", bone_metavar="BONE.PROP,...",
                   bone_help="or: bone values that open the eyes, e.g. lid_l.scaleY,lid_r.scaleY"),
)


def add_spine_input_flags(p: argparse.ArgumentParser) -> None:
    """The options of a Spine skeleton input (images, animation, skin, canvas, roles)."""
    g = p.add_argument_group("Spine input (a Spine skeleton .json or .spine-shot.json)")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--atlas", type=Path, metavar="FILE", help="the .atlas of the skeleton's "
                     "images (default: SKELETON.atlas if it exists)")
    src.add_argument("--images", type=Path, metavar="DIR", help="a folder of loose part images "
                     "(default: the skeleton's images folder)")
    g.add_argument("--animation", metavar="NAME", help="the animation (default: the first one)")
    g.add_argument("--skin", metavar="NAME", help="the skin (attachments it lacks come from "
                   "'default')")
    g.add_argument("--skip-unsupported", action="store_true",
                   help="render without what the importer does not support (e.g. an unknown "
                   "timeline; each is named on stderr) instead of refusing")
    g.add_argument("--canvas", metavar="WxH", help="canvas size in pixels (default: the "
                   "animation's bounds plus a margin)")
    g.add_argument("--origin", metavar="X,Y", help="canvas pixel (y down) of the Spine world "
                   "origin (default: the content centred)")
    g.add_argument("--margin", type=float, metavar="PX", help="margin around the content "
                   "(default 5%% of the larger side, at least 16)")
    r = p.add_argument_group("Spine roles (mouth and eyes for the sakuga repaint)")
    for flags in SPINE_ROLE_FLAGS:
        flags.add_to(r)


def add_input_flags(p: argparse.ArgumentParser) -> None:
    """The inputs of every command that plans a shot: the files, the sakuga and format flags."""
    p.add_argument("inputs", nargs="+", metavar="SHOT | RIG MOTION | SKELETON | MOTION3",
                   help="a .shot.json; a rig.json and a .motion.json; a Spine skeleton .json or "
                   ".spine-shot.json; or a Live2D .motion3.json (plan, graphs and timesheet)")
    g = add_sakuga_flags(p)
    add_live2d_role_flags(g)
    add_spine_input_flags(p)


def add_render_output_flags(r: argparse.ArgumentParser) -> None:
    """The output options of every command that renders frames (``render``, ``spine render``)."""
    o = r.add_argument_group("output")
    o.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    o.add_argument("--format", default="png,exr", help="comma-separated: png, exr (default both)")
    o.add_argument("--frames", metavar="A-B", help="inclusive frame range (default: all)")
    o.add_argument("--name", help="frame file name prefix (default: the shot's name)")
    o.add_argument("--start-number", type=int, default=0, metavar="N",
                   help="file number of the shot's frame 0 (default 0; 1 for Blender and "
                   "tools that count from 1)")
    o.add_argument("--scale", type=float, default=1.0,
                   help="proxy resolution factor in (0, 1], e.g. 0.5 for 960x540")
    o.add_argument("--png-level", type=int, default=1,
                   help="PNG zlib level 0-9 of --png-encoder pillow (default 1: fast)")
    o.add_argument("--png-encoder", default="fpng",
                   help="fpng (default: fast) or pillow (zlib at --png-level); same pixels")
    o.add_argument("--exr-compression", default="zip",
                   help="zip (default), none, rle, zips, piz, dwaa")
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
    o.add_argument("--no-fsync", dest="fsync", action="store_false",
                   help="do not flush each frame to the disk before renaming it into place "
                   "(faster on slow disks; after a power cut a frame may be empty)")
    r.set_defaults(renders=True)


# -- flags -> API arguments -------------------------------------------------------------------

def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The sakuga flags that were given, as `sakuga_render.api.open_shot` keywords."""
    out: dict[str, Any] = {}
    for flag in ("koma", "tame", "tsume", "seed", "audio", "audio_offset", "mouth_phase"):
        value = getattr(args, flag, None)
        if value is not None:
            out[flag] = value
    if getattr(args, "spacing", None):
        out["spacing"] = Spacing(args.spacing)
    if getattr(args, "keys", None) is not None:
        out["keys"] = parse_keys_flag(args.keys)
    if getattr(args, "smooth", False):
        out["smooth"] = True
    return out


def pair(text: str, flag: str, kind: type = float, seps: str = ",") -> tuple[Any, Any]:
    """``"1920x1080"`` / ``"960,1040"`` -> two numbers (one-line error otherwise)."""
    example = "1920x1080" if "x" in seps else "960,1040"
    parts = [text]
    for sep in seps:
        parts = [piece for part in parts for piece in part.split(sep)]
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = (kind(p.strip()) for p in parts)
        return a, b
    except ValueError:
        raise SakugaError(f"{flag} '{text}': expected two numbers like {example}") from None


def _list(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def parse_ids(text: str | None, flag: str) -> tuple[str, ...] | None:
    """Parse ``--mouth ParamMouthOpenY`` / ``--eyes ParamEyeLOpen,ParamEyeROpen`` (``none``: no ids).

    >>> parse_ids("ParamEyeLOpen, ParamEyeROpen", "--eyes")
    ('ParamEyeLOpen', 'ParamEyeROpen')
    >>> parse_ids("none", "--mouth"), parse_ids(None, "--mouth")
    ((), None)
    """
    from ..errors import SettingsError

    if text is None:
        return None
    if text.strip().lower() == "none":
        return ()
    ids = tuple(item.strip() for item in text.split(","))
    if any(not item for item in ids):
        raise SettingsError(f"{flag} '{text}': give parameter ids separated by commas, e.g. "
                            f"{flag} ParamEyeLOpen,ParamEyeROpen (or 'none')")
    return ids


def _spine_roles(args: argparse.Namespace) -> tuple[Any, ...]:
    """The roles given by ``--mouth-slot`` ... ``--eye-bones`` (empty: none given)."""
    if not any(getattr(args, _dest(f), None) for flags in SPINE_ROLE_FLAGS
               for f in (flags.slot, flags.attachments, flags.bone, flags.frames)):
        return ()
    from ..io.spine.rig import RoleSpec

    def names(text: str | None, flag: str) -> tuple[str, str, str] | None:
        if text is None:
            return None
        items = _list(text)
        if len(items) != 3:
            raise SakugaError(f"{flag} '{text}': expected three attachment names, closed to open "
                              "(e.g. mouth_closed,mouth_mid,mouth_open)")
        return items[0], items[1], items[2]

    def frames(text: str | None, flag: str) -> tuple[int, int, int] | None:
        if text is None:
            return None
        items = _list(text)
        if len(items) != 3 or not all(i.isdigit() for i in items):
            raise SakugaError(f"{flag} '{text}': expected three sequence frame numbers (0-based), "
                              "closed to open (e.g. 0,1,2)")
        return int(items[0]), int(items[1]), int(items[2])

    def given(flag: str) -> Any:
        return getattr(args, _dest(flag), None)

    for kind in ("frames", "attachments"):
        for flags in SPINE_ROLE_FLAGS:
            flag = getattr(flags, kind)
            if given(flag) and not given(flags.slot):
                raise SakugaError(f"{flag} needs {flags.slot} {flags.slot_metavar}")
    for flags in SPINE_ROLE_FLAGS:
        if given(flags.slot) and given(flags.bone):
            raise SakugaError(f"give {flags.slot} or {flags.bone}, not both")
    roles = []
    for flags in SPINE_ROLE_FLAGS:
        for slot in flags.values(args, flags.slot):
            roles.append(RoleSpec(flags.role, slot=slot,
                                  attachments=names(given(flags.attachments), flags.attachments),
                                  frames=frames(given(flags.frames), flags.frames),
                                  origin=flags.slot))
        for bone in flags.values(args, flags.bone):
            roles.append(RoleSpec(flags.role, bone_value=bone, origin=flags.bone))
    return tuple(roles)


def background_flag(args: argparse.Namespace) -> tuple[int, int, int, int] | None:
    """``--background`` as RGBA, or None for the rig's own."""
    if not getattr(args, "background", None):
        return None
    return parse_colour(Node({"background": args.background}, "--background"), "background",
                        "transparent")


def input_options(args: argparse.Namespace) -> list[ReaderOptions]:
    """The reader options of the flags: Spine's (images, animation, roles) and Live2D's (ids);
    each reader takes its own and refuses the other's (`sakuga_render.formats.open_inputs`)."""
    canvas = pair(args.canvas, "--canvas", int, "x,") if getattr(args, "canvas", None) else None
    origin = pair(args.origin, "--origin") if getattr(args, "origin", None) else None
    return [SpineOptions(
                atlas=getattr(args, "atlas", None), images=getattr(args, "images", None),
                animation=getattr(args, "animation", None), skin=getattr(args, "skin", None),
                roles=_spine_roles(args), skip_unsupported=getattr(args, "skip_unsupported", False),
                canvas=canvas, origin=origin, margin=getattr(args, "margin", None),
                background=background_flag(args)),
            live2d_options(args)]


def live2d_options(args: argparse.Namespace) -> Live2DOptions:
    """The Live2D flags (``--mouth``, ``--eyes``, ``--model``) as the Live2D reader's options."""
    return Live2DOptions(mouth_ids=parse_ids(getattr(args, "mouth", None), "--mouth"),
                         eye_ids=parse_ids(getattr(args, "eyes", None), "--eyes"),
                         model=getattr(args, "model", None))


def print_warnings(warnings: tuple[str, ...] | list[str], quiet: bool = False) -> None:
    """Warnings on stderr, one line each; with ``quiet`` only what was skipped is named."""
    for w in warnings:
        if not quiet or ": skipped: " in w:
            print(f"sakuga-render: {w}", file=sys.stderr)


def open_from_args(args: argparse.Namespace, *, renderable: bool = False) -> OpenShot:
    """Open the inputs named by ``args`` with their flags (and refuse what cannot be drawn)."""
    inputs = getattr(args, "inputs", None) or [args.skeleton]
    shot = open_shot(*inputs, options=input_options(args), **overrides(args))
    if renderable:
        shot.renderable_rig()
    print_warnings(shot.opened.warnings, getattr(args, "quiet", False))
    return shot


# -- running a render -------------------------------------------------------------------------

def render_with_args(args: argparse.Namespace, shot: OpenShot) -> int:
    """Render ``shot`` with the output flags: progress bar, clean stop, summary line."""
    from ..api import render_shot
    from ..render import parse_formats, parse_frames

    plan = shot.plan
    formats = parse_formats(args.format)
    frames = parse_frames(args.frames, plan.n_frames) if args.frames else None
    total = (frames[1] - frames[0] + 1) if frames else plan.n_frames
    label = f"{plan.name}{' (smooth)' if plan.settings.smooth else ''}"
    with Progress(total, args.quiet, label) as bar:
        with StopOnSignals() as stop:
            summary = render_shot(shot, args.out, formats=formats, frames=frames,
                                  scale=args.scale, png_level=args.png_level,
                                  exr_compression=args.exr_compression, name=args.name,
                                  background=background_flag(args), jobs=args.jobs,
                                  link=args.link, resume=args.resume, force=args.force,
                                  start_number=getattr(args, "start_number", 0),
                                  progress=bar, stop=stop, png_encoder=args.png_encoder,
                                  inputs=shot_input_files(shot),
                                  durable=getattr(args, "fsync", True))
    if not args.quiet:
        for note in summary.notes:
            print(f"sakuga-render: {note}", file=sys.stderr)
        print(summary.line(args.out))
    return 0


def check_render_flags(args: argparse.Namespace) -> None:
    """The output flags that can be checked before any input is loaded."""
    from ..render import RenderOptions, check_options, parse_formats

    formats = parse_formats(args.format)
    background_flag(args)
    start_number = getattr(args, "start_number", 0)
    if not 0 <= start_number <= 10**8:
        raise SakugaError(f"--start-number {start_number}: expected an integer >= 0, e.g. 1")
    check_options(RenderOptions(args.out, formats, None, args.scale, args.png_level,
                                args.exr_compression, args.name, None, args.jobs,
                                png_encoder=args.png_encoder))


def shot_input_files(shot: OpenShot) -> list[Path]:
    """Every file the opened inputs were read from: the paths given (``--model`` too), the
    shot, rig and motion files, the dialogue WAV, the background paintings and the rig's own
    files (its images). Outputs may not be these."""
    files = [*shot.opened.inputs, shot.opened.path, getattr(shot.motion, "path", None),
             shot.settings.mouth.audio, *(bg.image for bg in shot.settings.backgrounds)]
    input_files = getattr(shot.rig, "input_files", None)
    return [Path(p) for p in files if p] + (list(input_files()) if input_files else [])


def check_output_not_input(path: Path, shot: OpenShot, flag: str = "-o") -> None:
    """Refuse an output file that is one of ``shot``'s inputs (`shot_input_files`)."""
    from ..io.overwrite import check_output_file

    check_output_file(path, shot_input_files(shot), flag)


class Progress:
    """The one progress bar of every step that can take more than a moment: a tqdm bar on
    stderr (``unit``s done of ``total``, and their rate; ``total`` None: a count); silent with
    --quiet and when stderr is not a terminal (a pipe, a log file, a test).

    Called with the number of units just finished. The bar appears with the first ones, so
    an input refused before any output exists prints its one line alone."""

    def __init__(self, total: int | None, quiet: bool, label: str, unit: str = "frame"):
        self.bar: Any = None  # a tqdm bar, made on the first finished units
        self.quiet = quiet or not _is_terminal(sys.stderr)
        self.total, self.label, self.unit = total, label, unit

    def __enter__(self) -> Progress:
        return self

    def __call__(self, n: int = 1) -> None:
        if self.bar is None and not self.quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, desc=self.label, unit=self.unit, file=sys.stderr,
                            dynamic_ncols=True, leave=False)
        if self.bar is not None:
            self.bar.update(n)

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


def _is_terminal(stream: Any) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


class StopOnSignals:
    """During a render, Ctrl-C and SIGTERM ask it to stop between drawings (a callable
    returning the exit status to use, 0 while no signal came)."""

    def __init__(self) -> None:
        self.code = 0
        self.saved: dict[int, Any] = {}

    def _handler(self, signum: int, frame: object) -> None:
        self.code = 143 if signum == signal.SIGTERM else 130

    def __enter__(self):
        self.saved = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return lambda: self.code

    def __exit__(self, *exc: object) -> None:
        for s, h in self.saved.items():
            signal.signal(s, h)
