"""The review commands: ``graphs``, ``sheet``, ``movie``, ``timesheet``, ``review``, ``notes``.

``add_commands(sub)`` adds the four sub-commands to the ``sakuga-render``
sub-parser and returns ``{"graphs": fn, ...}``; each ``fn(args)`` returns the
exit status. They take the same inputs and flags as ``render`` and ``plan``
(any input format, ``--koma``, ``--spacing`` ...). The output path and
options are checked before the inputs are loaded, and nothing is written when
anything is wrong. The work is done by `sakuga_render.api`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import api
from ..errors import OutputError
from .common import (EPILOG, Progress, add_command, add_input_flags, add_output_flag, add_quiet_flag,
                     check_output_not_input, open_from_args, shot_input_files)

__all__ = ["add_commands", "cmd_graphs", "cmd_sheet", "cmd_movie", "cmd_timesheet", "cmd_review",
           "cmd_notes"]


def _say(args, text: str) -> None:
    if not args.quiet:
        print(text)


# ---------------------------------------------------------------------------
# commands


def cmd_graphs(args: argparse.Namespace) -> int:
    """``sakuga-render graphs``: one motion-graph PNG per channel group into ``--out``."""
    if args.out.exists() and not args.out.is_dir():
        raise OutputError("--out must be a folder for graphs (one PNG per channel group)",
                          file=args.out)
    shot = open_from_args(args, renderable=args.arc is not None)
    arc = None
    if args.arc is not None:
        from ..cutout import CutoutRig
        from ..review.arc import arc_point

        rig = shot.renderable_rig()
        if not isinstance(rig, CutoutRig):
            raise OutputError(f"--arc follows a part of a sakuga_render rig; {shot.opened.format} "
                              "inputs have none: leave --arc out")
        arc = (rig, arc_point(rig, shot.plan, None if args.arc == "auto" else args.arc))
    from ..io.overwrite import check_graph_folder

    check_graph_folder(args.out, args.name or shot.name, shot_input_files(shot))
    with Progress(None, args.quiet, "graphs", unit="graph") as bar:
        paths = api.write_graphs(shot, args.out, name=args.name, progress=bar)
    if arc is not None:
        from ..review.arc import write_arc

        paths.append(write_arc(arc[0], shot.plan, api.smooth_plan(shot),
                               args.out / f"{args.name or shot.name}_arc.png", part=arc[1])[0])
    _say(args, f"wrote {len(paths)} motion graphs into {args.out}: "
         + ", ".join(p.name for p in paths))
    return 0


def cmd_sheet(args: argparse.Namespace) -> int:
    """``sakuga-render sheet``: the contact sheet PNG."""
    from ..review.sheet import CROPS, default_frames, parse_frame_list

    out = args.out
    out.check()
    if not out.is_folder and out.path.suffix.lower() != ".png":
        raise OutputError(f"-o: a contact sheet is a PNG; name it {out.path.stem}.png (or give a "
                          "folder, DIR/)", file=out.text)
    if args.scale is not None and not 0.0 < args.scale <= 4.0:
        raise OutputError(f"--scale {args.scale:g}: expected a factor in (0, 4]")
    if args.columns < 1:
        raise OutputError(f"--columns {args.columns}: expected an integer >= 1")
    if args.crop not in CROPS:  # argparse checks choices; kept for direct callers
        raise OutputError(f"--crop '{args.crop}': choose from {', '.join(CROPS)}")
    shot = open_from_args(args, renderable=True)
    frames = parse_frame_list(args.frames, shot.plan.n_frames) if args.frames else None
    default = f"{shot.name}.sheet.png"
    check_output_not_input(out.file(default), shot)
    path = out.make_folder(default)
    frames = frames if frames is not None else default_frames(shot.plan)
    with Progress(2 * len(frames), args.quiet, "sheet", unit="cell") as bar:
        result = api.write_sheet(shot, path, frames, scale=args.scale, columns=args.columns,
                                 crop=args.crop, progress=bar)
    _say(args, result.line())
    return 0


def cmd_movie(args: argparse.Namespace) -> int:
    """``sakuga-render movie``: the side-by-side preview movie."""
    from ..review.movie import MOVIE_FORMATS, movie_format

    out = args.out
    out.check()
    if not 0.0 < args.scale <= 1.0:
        raise OutputError(f"--scale {args.scale:g}: expected a factor in (0, 1], e.g. 0.5 for "
                          "960x540 per side")
    if not out.is_folder:
        movie_format(out.path, args.format)  # check the suffix before loading anything
    shot = open_from_args(args, renderable=True)
    default = f"{shot.name}.preview{MOVIE_FORMATS[args.format or 'mp4']}"
    check_output_not_input(out.file(default), shot)
    path = out.make_folder(default)
    with Progress(shot.plan.n_frames, args.quiet, "movie") as bar:
        result = api.write_movie(shot, path, scale=args.scale, burn_in=args.burn_in,
                                 fmt=args.format, progress=bar)
    _say(args, result.line())
    return 0


def cmd_timesheet(args: argparse.Namespace) -> int:
    """``sakuga-render timesheet``: the XDTS (with its drawing levels) or CSV exposure sheet."""
    from ..review.timesheet import check_header, sheet_tracks, timesheet_format
    from ..review.xdts_levels import level_summary

    out = args.out
    out.check()
    check_header(args.cut, args.scene)
    fmt = args.format or "xdts"
    if not out.is_folder:
        fmt = timesheet_format(out.path, args.format)
    if args.levels and fmt != "xdts":
        raise OutputError("--levels: only an XDTS has drawing levels (a CSV lists each track's "
                          "drawing numbers per frame); write NAME.xdts, or drop --levels",
                          file=out.text)
    shot = open_from_args(args, renderable=bool(args.levels))
    notes = api.read_notes(shot)  # a bad notes file stops here, before anything is written
    default = f"{shot.name}.xdts" if fmt == "xdts" else f"{shot.name}.exposure.csv"
    check_output_not_input(out.file(default), shot)
    path = out.make_folder(default)
    with_levels = args.levels if args.levels is not None else api.levels_by_default(shot, fmt)
    earlier = level_summary(path) if not with_levels and fmt == "xdts" else ""
    api.write_timesheet(shot, path, args.format, cut=args.cut, scene=args.scene,
                        levels=with_levels, mark_keys=args.key_marks, notes=notes)
    tracks = sheet_tracks(shot.plan)
    levels = level_summary(path) if with_levels else ""
    _say(args, f"wrote {path} ({shot.plan.n_frames} frames; tracks: "
         + ", ".join(f"{t.name} {len(set(t.ids) - {''})} drawings" for t in tracks) + ")"
         + (f"; {levels}" if levels else "")
         + ("; drawing levels are XDTS only: the CSV lists each track's drawing numbers"
            if fmt == "csv" and args.levels is None else "")
         + (f"; removed its earlier {earlier}" if earlier else "")
         + (_notes_said(notes, fmt, api.notes_file(shot)) if notes else ""))
    return 0


def _notes_said(notes: list, fmt: str, path: Path) -> str:
    n = f"{len(notes)} note{'s' if len(notes) != 1 else ''} of {path}"
    return (f"; {n} in its note column" if fmt == "csv" else
            f"; {n} not in it (XDTS has no memo field; a .csv timesheet has a note column)")


def cmd_review(args: argparse.Namespace) -> int:
    """``sakuga-render review``: the static review page, and with ``--serve`` its live mode."""
    import tempfile

    from ..review.page import LiveSession, check_out, serve
    from ..review.server import check_host_name

    if args.save:
        return _save_to_shot(args)
    if args.out is None and not args.serve:
        raise OutputError("give -o DIR for the page (or --serve to serve it from a temporary "
                          "folder)")
    if not 0.0 < args.scale <= 1.0:
        raise OutputError(f"--scale {args.scale:g}: expected a factor in (0, 1] (default 0.5)")
    if not 0 <= args.port <= 65535:
        raise OutputError(f"--port {args.port}: expected 0-65535 (0 picks a free port)")
    hosts = tuple(check_host_name(h) for h in args.host or ())
    if hosts and not args.serve:
        raise OutputError("--host names a host of --serve; add --serve")
    if args.out is not None:
        check_out(args.out)
    shot = open_from_args(args, renderable=True)
    rig = shot.renderable_rig()
    with tempfile.TemporaryDirectory(prefix="sakuga-review-") as tmp:
        folder = args.out if args.out is not None else Path(tmp)
        with Progress(None, args.quiet, "review page", unit="drawing") as bar:
            result = api.write_review_page(
                shot, folder, scale=args.scale, progress=bar,
                command_inputs=[str(p) for p in getattr(args, "inputs", None) or []] or None)
        _say(args, result.line())
        if not args.serve:
            return 0
        origin = "--keys" if args.keys is not None else (str(shot.path) if shot.path else None)
        session = LiveSession(folder, shot.name, rig, shot.motion, shot.settings,
                              scale=args.scale, settings_file=origin,
                              shot_file=api.shot_file_of(shot), notes_file=api.notes_file(shot),
                              notes=api.read_notes(shot))
        serve(session, args.port, quiet=args.quiet, hosts=hosts,
              ready=lambda url: print(f"serving {url} (127.0.0.1 only; Ctrl-C stops)", flush=True))
    return 0


def _save_to_shot(args: argparse.Namespace) -> int:
    """``review SHOT --koma 2 ... --save``: write the sakuga flags into the shot file, and stop."""
    from ..review.decision import save_decision

    if args.serve or args.out is not None:
        raise OutputError("--save writes the flags into the shot file and stops; leave out "
                          "--serve and -o (then run review again to see the page)")
    shot = open_from_args(args)
    shot_file = api.shot_file_of(shot)
    if shot_file is None:
        raise OutputError("--save writes into a .shot.json, and the inputs are "
                          f"{shot.opened.format}; write a shot file that names them")
    _say(args, save_decision(shot_file, shot.settings).line())
    return 0


def cmd_notes(args: argparse.Namespace) -> int:
    """``sakuga-render notes``: list the shot's review notes, add one, or remove one."""
    from ..review.notes import Note, parse_frames, parse_notes, write_notes
    from ..review.page import seconds_frames

    if args.add is not None and args.remove is not None:
        raise OutputError("--add and --remove: give one of them (run notes again for the other)")
    shot = open_from_args(args)
    path = api.notes_file(shot)
    notes = api.read_notes(shot)
    n = shot.plan.n_frames
    if args.add is not None:
        first, last = parse_frames(args.add[0], n)
        notes = parse_notes([*(x.to_json() for x in notes),
                             Note(first, last, args.add[1]).to_json()], n, where="--add")
        write_notes(path, shot.name, notes)
        _say(args, f"added a note on {Note(first, last, '').frames_label()}; "
             f"{len(notes)} in {path}")
    elif args.remove is not None:
        if not 1 <= args.remove <= len(notes):
            raise OutputError(f"--remove {args.remove}: {path} has "
                              + (f"notes 1-{len(notes)}" if notes else "no notes")
                              + "; run notes without --remove to see them")
        gone = notes.pop(args.remove - 1)
        write_notes(path, shot.name, notes)
        _say(args, f"removed note {args.remove} ({gone.frames_label()}: {gone.text}); "
             f"{len(notes)} left in {path}")
    else:
        if not notes:
            print(f"no notes ({path} does not exist or is empty); add one with "
                  "--add FRAMES TEXT or in the review page")
        for i, note in enumerate(notes, 1):
            labels = (seconds_frames(note.first) if note.first == note.last
                      else f"{seconds_frames(note.first)}-{seconds_frames(note.last)}")
            print(f"{i}. {note.frames_label()} ({labels}): {note.text}")
    return 0


# ---------------------------------------------------------------------------
# parsers


def _add_review_command(sub: Any, name: str, func: Callable[[argparse.Namespace], int], *,
                        out_metavar: str, out_help: str, out_required: bool = True,
                        out_file: bool = True, **parser_kw: Any) -> Any:
    """A review command: the inputs and flags of ``plan``, then its ``output`` group with
    ``-o/--out``, a FILE or DIR/ (`Output`; ``out_file=False``: a folder, a `Path`); returns the
    group (the command adds its own options, then `add_quiet_flag`)."""
    p = add_command(sub, name, func, (add_input_flags,), epilog=EPILOG, **parser_kw)
    o = p.add_argument_group("output")
    if out_file:
        add_output_flag(o, out_metavar, out_help, flags=("-o", "--out"), dest="out")
    else:
        o.add_argument("-o", "--out", required=out_required, type=Path, metavar=out_metavar,
                       help=out_help)
    return o


def add_commands(sub: Any) -> dict[str, Callable[[argparse.Namespace], int]]:
    """Add ``graphs``, ``sheet``, ``movie`` and ``timesheet`` to ``sub`` (argparse sub-parsers).

    Returns ``{"graphs": cmd_graphs, "sheet": cmd_sheet, "movie": cmd_movie,
    "timesheet": cmd_timesheet}`` for the CLI's dispatch.
    """
    o = _add_review_command(
        sub, "graphs", cmd_graphs,
        help="motion graphs: smooth curves vs sakuga steps (PNG per channel group)",
        example="sakuga-render graphs hana/wave.shot.json -o out/graphs --arc",
        description="Plot every animated channel: the smooth original as a line, "
        "the sakuga values as steps, keys in red, on a frame axis at 24 fps; one PNG per "
        "channel group (body, each limb, mouth, eyes) named NAME_GROUP.png in --out.",
        out_metavar="DIR", out_help="output folder (created if needed)", out_file=False)
    o.add_argument("--name", help="file prefix (default: the shot's name)")
    o.add_argument("--arc", nargs="?", const="auto", metavar="PART",
                   help="also plot the arc of PART's tip (NAME_arc.png): its path, a dot per "
                   "drawing, spacing charts between keys; PART defaults to the part on the "
                   "deepest bone (the hand)")
    add_quiet_flag(o)

    o = _add_review_command(
        sub, "sheet", cmd_sheet,
        help="contact sheet: chosen frames, smooth above and sakuga below (PNG)",
        example="sakuga-render sheet hana/wave.shot.json --frames 10-25 -o out/",
        description="Render chosen frames smooth (top row) and sakuga (bottom "
        "row), each numbered and marked KEY / INBETWEEN / HELD. Default frames: the 16 "
        "consecutive frames with the most whole blinks, then keys, then new drawings.",
        out_metavar="FILE.png|DIR/", out_help="the PNG (or DIR/NAME.sheet.png)")
    o.add_argument("--frames", metavar="A-B|LIST", help="frames to show: 10-25 or 0,3,6 "
                   "(default: a window around keys and blinks)")
    o.add_argument("--scale", type=float, metavar="S",
                   help="cell render scale in (0, 4] (default: cells about 300 px tall)")
    o.add_argument("--columns", type=int, default=8, metavar="N",
                   help="frames per strip (default 8)")
    o.add_argument("--crop", choices=["character", "face", "canvas"], default="character",
                   help="what a cell shows: the character (default), a close-up of the face "
                   "(mouth and eyes), or the whole canvas")
    add_quiet_flag(o)

    o = _add_review_command(
        sub, "movie", cmd_movie,
        help="side-by-side preview movie, smooth | sakuga (MP4, GIF or animated PNG)",
        example="sakuga-render movie hana/wave.shot.json -o out/wave.preview.mp4",
        description="Write the smooth and the sakuga versions side by side at "
        "24 fps: H.264 MP4 (yuv420p, plays everywhere), or GIF / animated PNG. Without an "
        "ffmpeg, an MP4 request writes an animated PNG instead.",
        out_metavar="FILE|DIR/",
        out_help="the movie: .mp4, .gif, .png (or DIR/NAME.preview.mp4)")
    o.add_argument("--format", choices=["mp4", "gif", "png"],
                   help="mp4 (default), gif, or png (animated PNG); default: from the file name")
    o.add_argument("--scale", type=float, default=0.5, metavar="S",
                   help="panel size as a fraction of the canvas, in (0, 1] (default 0.5: "
                   "960x540 per side for a 1920x1080 rig)")
    o.add_argument("--burn-in", action=argparse.BooleanOptionalAction, default=True,
                   help="draw frame number, drawing number and a red dot where a new drawing "
                   "starts (default on)")
    add_quiet_flag(o)

    o = _add_review_command(
        sub, "timesheet", cmd_timesheet,
        help="exposure sheet: XDTS (OpenToonz, CLIP STUDIO) or CSV",
        example="sakuga-render timesheet hana/wave.shot.json -o out/wave.xdts",
        description="Write the timing as an exposure sheet: tracks body (the "
        "body drawing numbers), mouth and eyes (1 closed, 2 mid, 3 open). XDTS lists the "
        "frames where a drawing changes; CSV lists every frame.",
        out_metavar="FILE|DIR/",
        out_help="the .xdts or .csv file (or DIR/NAME.xdts, DIR/NAME.exposure.csv with --format "
        "csv)")
    o.add_argument("--format", choices=["xdts", "csv"],
                   help="xdts (default) or csv; default: from the file name")
    o.add_argument("--cut", default="1", help="XDTS cut number, 1-4 digits (default 1)")
    o.add_argument("--scene", default="1", help="XDTS scene number, 1-4 digits (default 1)")
    o.add_argument("--levels", action=argparse.BooleanOptionalAction, default=None,
                   help="beside the XDTS, one folder of drawings per track (body/, mouth/, "
                   "eyes/) that OpenToonz's XDTS import finds, so the import shows the render "
                   "(default on for an XDTS of a rig; --no-levels: the sheet alone, and the levels an "
                   "earlier run wrote for this XDTS removed)")
    o.add_argument("--key-marks", action=argparse.BooleanOptionalAction, default=True,
                   help="mark the key drawings with OpenToonz's key-frame option (default on; "
                   "--no-key-marks: plain XDTS for other programs)")
    add_quiet_flag(o)

    o = _add_review_command(
        sub, "review", cmd_review,
        help="review page in the browser: player, smooth | sakuga, onion skin, "
        "exposure sheet, graphs (static HTML; --serve for live re-timing)",
        example="sakuga-render review hana/wave.shot.json -o out/review",
        description="Write a self-contained review page (index.html, data.js, "
        "img/) that opens from file://: the frames at 24 fps with play, scrub and keys, smooth "
        "and sakuga side by side, toggled or wiped, onion skin, the exposure sheet, the motion "
        "graphs and the plan's summary. --serve serves it on 127.0.0.1 with koma, spacing, "
        "tame, tsume and seed editable in the page.",
        out_metavar="DIR", out_required=False, out_file=False,
        out_help="the page's folder (created if needed; optional with --serve)")
    o.add_argument("--scale", type=float, default=0.5, metavar="S",
                   help="proxy size of the drawings, in (0, 1] (default 0.5: 960x540 for a "
                   "1920x1080 rig)")
    o.add_argument("--serve", action="store_true",
                   help="serve the page on 127.0.0.1 and re-plan live from the page's controls")
    o.add_argument("--port", type=int, default=8024, help="port of --serve (default 8024; 0: any "
                   "free port)")
    o.add_argument("--save", action="store_true",
                   help="write the given --koma, --spacing, --tame, --tsume, --seed into the "
                   "shot file (keeping its text; the old one as SHOT.bak) and stop; the page "
                   "shows this command for what was chosen in it")
    o.add_argument("--host", action="append", metavar="NAME[:PORT]",
                   help="with --serve, also accept requests addressed to NAME (a name of this "
                   "machine or an SSH tunnel's; repeatable). Without it only 127.0.0.1, "
                   "localhost and [::1] with --port are answered; the server listens on "
                   "127.0.0.1 either way")
    add_quiet_flag(o)

    p = add_command(sub, "notes", cmd_notes, (add_input_flags,), epilog=EPILOG,
                    help="the shot's review notes (NAME.notes.json beside the shot): list, add, "
                    "remove",
                    example='sakuga-render notes hana/wave.shot.json --add 12-20 "hold the key '
                    'longer"',
                    description="List the review notes of a shot, the notes a director keeps "
                    "on frames and frame ranges in the review page (NAME.notes.json beside the "
                    "shot file), numbered; --add or --remove one. The review page shows them on "
                    "the sheet and the timeline; a CSV timesheet carries them in its note "
                    "column.")
    o = p.add_argument_group("notes")
    o.add_argument("--add", nargs=2, metavar=("FRAMES", "TEXT"),
                   help="add a note on FRAMES (a frame, 12, or a range, 12-20) saying TEXT")
    o.add_argument("--remove", type=int, metavar="N", help="remove note N of the list")
    add_quiet_flag(o)
    return {"graphs": cmd_graphs, "sheet": cmd_sheet, "movie": cmd_movie,
            "timesheet": cmd_timesheet, "review": cmd_review, "notes": cmd_notes}
