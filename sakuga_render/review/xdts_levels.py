"""Drawing levels beside an XDTS, so OpenToonz's XDTS import shows the sakuga render.

OpenToonz's import (``toonz/sources/toonz/xdtsio.cpp``, ``xdtsimportpopup.cpp``)
asks for one *level* per track name and suggests, for the track ``body``, a
file beside the XDTS whose level name is ``body`` (``body.png``,
``body.0001.png`` ...), else the level ``body`` inside a sub-folder named
``body``. We write that sub-folder: ``body/body.0001.png`` ..., one image
sequence per track, so the suggestion finds exactly our drawings. Cells name
drawings by number (``"3"`` is ``body.0003.png``); each column is composited
"over" the ones before it in track order (``trackNo`` 0 at the bottom).

The mouth and eyes move with the head, so a three-drawing mouth level cannot
be laid over a body level. The levels are therefore:

* ``body``: the frame rendered **without** the face parts (every other part,
  the background, the camera), one drawing per body drawing of the plan
  (numbered as the plan's drawings when the body alone sets the picture;
  with timing layers or a moving camera, one per distinct picture);
* one level per face track (``mouth``, ``eyes``): drawing *k* is the
  rendered frame's pixels over the face part's region at one body drawing
  with one shape, transparent elsewhere. The region is where that face
  track's parts land in any of the shapes it shows on that body drawing
  (through a camera: the frame pixels its move takes from there, exactly as
  the frame is made), grown by a pixel (not for exactness, which needs no
  margin: the cel keeps a rim of what surrounds the part), minus the regions
  of the tracks above it, so each pixel has one owner. A face drawing is
  reused by every frame with the same body drawing and shape (a mouth that
  flaps closed-open-closed on one body drawing uses two drawings).

Over an opaque background the face drawings are opaque inside their region,
so "over" puts the rendered pixels there exactly and the composite of the
levels is the render, pixel for pixel (``tests/test_xdts_levels.py`` checks
it as OpenToonz's reader would). Over a transparent background the body
drawing is cleared inside the face regions so the result is exact too.

Each level folder also holds ``sakuga-levels.json`` (which XDTS it belongs
to, and what each drawing shows); OpenToonz ignores it (not an image), and
it lets a later run replace its own levels but refuse another shot's. A
later run of the same XDTS that does not write a folder again (``--no-levels``,
or a track the sheet no longer has) removes the files its index lists
(`earlier_levels`), so OpenToonz never imports old drawings with a new sheet.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..frames import CameraPose, FrameSource, output_size
from ..interfaces import RenderableRig
from ..io.atomic import write_bytes, write_text
from ..io.overwrite import check_stays_inside
from ..io.images import encode_png
from ..motion import Target
from ..plan import Plan
from ..pose import PartPose, Pose
from ..raster import composite_premultiplied, placed_box, warp_layer_reach, whole_pixel_move
from ..shapes import Shape
from .timesheet import Track, sheet_tracks

__all__ = ["LEVEL_INDEX", "LevelsResult", "OPENTOONZ_IMAGE_SUFFIXES", "level_file",
           "opentoonz_level_name", "check_level_folders", "earlier_levels", "remove_levels",
           "level_track_names", "level_summary", "write_levels"]

#: The index file in each level folder (not an image: OpenToonz's import never picks it).
LEVEL_INDEX = "sakuga-levels.json"
LEVEL_SCHEMA = "sakuga_render.xdts_levels"
#: Suffixes OpenToonz's XDTS import considers when it suggests a level (its name filters).
OPENTOONZ_IMAGE_SUFFIXES = (".bmp", ".jpg", ".jpeg", ".nol", ".pic", ".pict", ".pct", ".png",
                            ".rgb", ".sgi", ".tga", ".tif", ".tiff", ".tlv", ".pli", ".psd")
_FRAME = re.compile(r"[._]\d+[A-Za-z]?$")


def opentoonz_level_name(file_name: str) -> str | None:
    """The level name OpenToonz gives an image file (``body.0003.png`` -> ``body``), or None.

    None for a file its XDTS import does not look at (not one of
    `OPENTOONZ_IMAGE_SUFFIXES`). A frame number after ``.`` or ``_`` is not
    part of the name.
    """
    stem, dot, suffix = file_name.rpartition(".")
    if not dot or f".{suffix.lower()}" not in OPENTOONZ_IMAGE_SUFFIXES:
        return None
    return _FRAME.sub("", stem)


def level_file(folder: Path, track: str, drawing: int) -> Path:
    """``folder/track/track.0003.png``: drawing ``3`` of the level ``track``."""
    return folder / track / f"{track}.{drawing:04d}.png"


def _own_file(track: str, name: str) -> bool:
    return name == LEVEL_INDEX or re.fullmatch(re.escape(track) + r"\.\d{4,}\.png", name) is not None


def _index(sub: Path) -> dict | None:
    """The ``sakuga-levels.json`` of a level folder, or None (none, unreadable, not ours)."""
    try:
        doc = json.loads((sub / LEVEL_INDEX).read_text(encoding="utf-8"))
    except (ValueError, OSError):
        return None
    ours = isinstance(doc, dict) and doc.get("schema") == LEVEL_SCHEMA \
        and isinstance(doc.get("drawings"), list)
    return doc if ours else None


def _levels_of(xdts: Path) -> list[tuple[Path, dict]]:
    """The level folders beside ``xdts`` whose index says they are its levels (folder and index)."""
    out = []
    for index in sorted(xdts.parent.glob(f"*/{LEVEL_INDEX}")):
        doc = _index(index.parent)
        if doc is not None and doc.get("xdts") == xdts.name and doc.get("track") == index.parent.name:
            out.append((index.parent, doc))
    return out


def earlier_levels(xdts: str | Path, keep: Sequence[str] = ()) -> list[Path]:
    """The files of ``xdts``' levels from an earlier run that this run must remove.

    Every level folder beside ``xdts`` whose index names ``xdts``, except the
    ``keep`` tracks (the levels being written again replace their own): its
    index and the drawings the index lists. OpenToonz's import would
    otherwise take such a folder for a track of the same name. Refuses, in
    one line, a folder that holds anything else as well (its index does not
    prove it ours: nothing is removed). Writes nothing.
    """
    xdts = Path(xdts)
    files = []
    for sub, doc in _levels_of(xdts):
        check_stays_inside(xdts.parent, sub, "-o")
        if sub.name in keep:
            continue
        listed = {LEVEL_INDEX}
        for d in doc["drawings"]:
            if isinstance(d, dict) and isinstance(d.get("drawing"), int):
                listed.add(level_file(sub.parent, sub.name, d["drawing"]).name)
        entries = sorted(p.name for p in sub.iterdir())
        others = [name for name in entries if name not in listed or not (sub / name).is_file()]
        if others:
            raise OutputError(
                f"the level folder {sub}/ of an earlier run of {xdts.name} also holds {others[0]}, "
                f"which its {LEVEL_INDEX} does not list; move that out of {sub.name}/ (OpenToonz "
                "would import the folder with the XDTS) and run again", file=xdts)
        files += [sub / name for name in entries]
    return files


def remove_levels(files: Sequence[Path]) -> None:
    """Remove `earlier_levels`' files, and each folder they leave empty."""
    for p in files:
        p.unlink(missing_ok=True)
    for sub in sorted({p.parent for p in files}):
        if sub.is_dir() and not any(sub.iterdir()):
            sub.rmdir()


def check_level_folders(xdts: Path, tracks: Sequence[str]) -> None:
    """Refuse, in one line, to write levels that OpenToonz would not find, or files not ours.

    * a file beside ``xdts`` whose level name is a track's would be suggested
      before the folder (OpenToonz looks there first);
    * a level folder that exists must hold only this XDTS's levels (its
      ``sakuga-levels.json`` names ``xdts``' file name): another shot's
      levels, or anyone else's files, are never replaced.
    """
    folder = xdts.parent
    names = set(tracks)
    if folder.is_dir():
        for p in sorted(folder.iterdir()):
            if p.is_file() and opentoonz_level_name(p.name) in names:
                raise OutputError(
                    f"OpenToonz would load {p} as the level '{opentoonz_level_name(p.name)}' "
                    f"instead of the folder {opentoonz_level_name(p.name)}/ written beside the XDTS; move "
                    "it, or write the XDTS into another folder", file=xdts)
    for track in tracks:
        sub = folder / track
        check_stays_inside(folder, sub, "-o")
        if not sub.exists():
            continue
        if not sub.is_dir():
            raise OutputError(f"{sub} is a file where the level folder '{track}/' goes; move it, "
                              "or write the XDTS into another folder", file=xdts)
        owner = (_index(sub) or {}).get("xdts")
        entries = sorted(p.name for p in sub.iterdir())
        others = [name for name in entries if not _own_file(track, name)]
        if others or (entries and owner != xdts.name):
            whose = (f"the levels of {owner}" if isinstance(owner, str) and not others
                     else f"files that are not this XDTS's levels ({(others or entries)[0]})")
            raise OutputError(f"the level folder {sub}/ holds {whose}; write {xdts.name} into "
                              "a folder of its own (OpenToonz looks for the levels in folders "
                              "named after the tracks beside the XDTS)", file=xdts)


@dataclass(frozen=True)
class LevelsResult:
    """What `write_levels` wrote: the XDTS tracks (cells = drawing numbers) and file counts."""

    tracks: list[Track]
    drawings: dict[str, int]
    files: int

    def line(self) -> str:
        return "levels: " + ", ".join(f"{t.name}/ {self.drawings[t.name]} drawings"
                                      for t in self.tracks)


def _variants(track: Track, plan: Plan) -> list[tuple[dict[Target, float], dict[str, Shape]]]:
    """Values and shapes that show each of a face track's levels (to find the parts it moves)."""
    by_name = {c.target.name: c for c in plan.channels if c.role in ("mouth", "eye")}
    out = []
    for i, shape in enumerate((Shape.CLOSED, Shape.MID, Shape.OPEN)):
        values, shapes = {}, {}
        for param in track.params:
            c = by_name[param]
            levels = c.levels if c.levels is not None else (0.0, 0.5, 1.0)
            values[c.target] = float(levels[i])
            shapes[param] = shape
        out.append((values, shapes))
    return out


def _face_part_sets(rig: RenderableRig, plan: Plan, faces: list[Track],
                    root: np.ndarray) -> list[set[str]]:
    """The parts each face track moves: those whose pose differs between its shapes
    (another drawing, place or opacity, or shown in some shapes only)."""
    base, base_shapes = plan.values_at(0), plan.shapes_at(0)
    taken: set[str] = set()
    sets = []
    for track in faces:
        shown = [{p.name: Pose((p,)).fingerprint()
                  for p in rig.pose({**base, **values}, root, {**base_shapes, **shapes}).parts}
                 for values, shapes in _variants(track, plan)]
        every = set().union(*shown)
        moved = {n for n in every if len({v.get(n) for v in shown}) > 1} - taken
        taken |= moved
        sets.append(moved)
    return sets


def _with_parts(pose: Pose, parts: tuple[PartPose, ...]) -> Pose:
    if isinstance(pose, CameraPose):
        return CameraPose(parts, pose.view, pose.backdrops)
    return Pose(parts)


def _support(src: FrameSource, pose: Pose, parts: tuple[PartPose, ...]) -> np.ndarray:
    """Where ``parts`` of ``pose`` change the frame: where they draw (alpha > 0), before `_grow`.

    Through a camera the parts are drawn in the character layer, and the
    frame pixels are those the camera's move takes from there, as the frame
    itself is made: the pixels copied for a whole-pixel move, else those
    whose bicubic samples reach them (`warp_layer_reach`). Exact, so no
    margin is needed.
    """
    # only the alpha is used: the premultiplied canvas has it (no un-premultiplying)
    if not isinstance(pose, CameraPose):
        return composite_premultiplied(Pose(parts), src.sources, src.size, (0, 0, 0, 0))[..., 3] > 0
    layer = composite_premultiplied(Pose(parts), src.sources, src.layer_size,
                                    (0, 0, 0, 0))[..., 3] > 0
    m = np.vstack([np.array(pose.view, dtype=np.float64).reshape(2, 3), [0.0, 0.0, 1.0]])
    move = whole_pixel_move(m)
    if move is None:
        return warp_layer_reach(layer, m, src.size)
    out = np.zeros((src.size[1], src.size[0]), dtype=bool)
    box = placed_box(src.layer_size, *move, src.size)
    if box is not None:
        rows, cols, layer_rows, layer_cols = box
        out[rows, cols] = layer[layer_rows, layer_cols]
    return out


def _grow(mask: np.ndarray, px: int) -> np.ndarray:
    import cv2

    kernel = np.ones((2 * px + 1, 2 * px + 1), np.uint8)
    return cv2.dilate(mask.astype(np.uint8), kernel).astype(bool)


def level_track_names(plan: Plan) -> list[str]:
    """The tracks (and level folders) `write_levels` writes: ``body``, then the face tracks."""
    return ["body"] + [t.name for t in sheet_tracks(plan) if t.params]


def level_summary(xdts: str | Path) -> str:
    """``levels: body/ 33 drawings, ...`` for the level folders of ``xdts`` ("" if none)."""
    parts = [(doc.get("order", 0), f"{sub.name}/ {len(doc['drawings'])} drawings")
             for sub, doc in _levels_of(Path(xdts))]
    return "levels: " + ", ".join(p for _, p in sorted(parts)) if parts else ""


def write_levels(rig: RenderableRig, plan: Plan, xdts: str | Path) -> LevelsResult:
    """Write one drawing folder per XDTS track beside ``xdts`` (see the module docstring).

    Returns the tracks the XDTS must hold (their cells are these levels'
    drawing numbers). Call `check_level_folders` first; this writes every
    drawing atomically, then removes drawings an earlier run of the same
    XDTS left beyond the new ones, then writes each folder's index.
    """
    xdts = Path(xdts)
    folder = xdts.parent
    faces = [t for t in sheet_tracks(plan) if t.params]
    names = level_track_names(plan)
    size = output_size(rig, 1.0)
    src = FrameSource(rig, plan, size)
    opaque = src.background[3] == 255
    root = src.layer_root if src.camera else src.root
    part_sets = _face_part_sets(rig, plan, faces, root)
    face_names = set().union(*part_sets) if part_sets else set()
    n = plan.n_frames
    poses = [src.pose(i) for i in range(n)]

    def parts_of(pose: Pose, names: set[str]) -> tuple[PartPose, ...]:
        return tuple(p for p in pose.parts if p.name in names)

    # the body drawing of every frame: the plan's drawing number and the face-less picture
    body_fp = [_with_parts(p, tuple(q for q in p.parts if q.name not in face_names)
                           ).fingerprint() for p in poses]
    time_maps = [tm for _, tm in plan.layer_time_maps()]
    body_key = [(tuple(int(tm.drawing[i]) for tm in time_maps), body_fp[i]) for i in range(n)]
    frames_of: dict[tuple, list[int]] = {}  # each body drawing's frames, in order of first use
    for i, k in enumerate(body_key):
        frames_of.setdefault(k, []).append(i)
    body_ids = {k: number for number, k in enumerate(frames_of, start=1)}
    state = [[Pose(parts_of(p, s)).fingerprint() for p in poses] for s in part_sets]

    cells: dict[str, list[str]] = {name: [""] * n for name in names}
    index: dict[str, list[dict]] = {name: [] for name in names}
    face_ids: list[dict[tuple, int]] = [{} for _ in faces]
    written: dict[str, set[str]] = {name: set() for name in names}
    for name in names:
        (folder / name).mkdir(exist_ok=True)
    for key, number in body_ids.items():
        frames = frames_of[key]
        first = poses[frames[0]]
        # each face track's region on this body drawing: where its parts land in any shape shown
        regions = []
        for t, parts in enumerate(part_sets):
            mask = np.zeros((size[1], size[0]), dtype=bool)
            done: set[bytes] = set()
            for i in frames:
                if state[t][i] in done:
                    continue
                done.add(state[t][i])
                mask |= _support(src, poses[i], parts_of(poses[i], parts))
            regions.append(_grow(mask, 1) if mask.any() else mask)
        owned = []
        above = np.zeros((size[1], size[0]), dtype=bool)
        for region in reversed(regions):
            owned.append(region & ~above)
            above |= region
        owned.reverse()
        # a face drawing depends on its own shape, and on a lower track's where that reaches it
        depends = [[u for u in range(t) if (regions[u] & owned[t]).any()]
                   for t in range(len(faces))]
        body = np.array(src.composite(_with_parts(first, tuple(
            q for q in first.parts if q.name not in face_names))))
        if not opaque:
            body[above] = 0
        path = level_file(folder, "body", number)
        write_bytes(path, encode_png(body))
        written["body"].add(path.name)
        index["body"].append({"drawing": number, "plan_drawing": int(plan.time_map.drawing[frames[0]]),
                              "first_frame": frames[0]})
        finals: dict[bytes, np.ndarray] = {}
        for i in frames:
            cells["body"][i] = str(number)
            for t, track in enumerate(faces):
                fkey = (key, state[t][i], tuple(state[u][i] for u in depends[t]))
                if fkey not in face_ids[t]:
                    face_ids[t][fkey] = len(face_ids[t]) + 1
                    fp = poses[i].fingerprint()
                    if fp not in finals:
                        finals[fp] = src.composite(poses[i])
                    img = np.zeros((size[1], size[0], 4), dtype=np.uint8)
                    img[owned[t]] = finals[fp][owned[t]]
                    path = level_file(folder, track.name, face_ids[t][fkey])
                    write_bytes(path, encode_png(img))
                    written[track.name].add(path.name)
                    index[track.name].append({"drawing": face_ids[t][fkey], "body": number,
                                              "shape_id": track.ids[i], "first_frame": i})
                cells[track.name][i] = str(face_ids[t][fkey])
    files = 0
    for name in names:
        sub = folder / name
        for p in sorted(sub.iterdir()):
            if p.name not in written[name] and p.name != LEVEL_INDEX and _own_file(name, p.name):
                p.unlink()  # a drawing of an earlier run of this XDTS beyond the new ones
        write_text(sub / LEVEL_INDEX, json.dumps(
            {"schema": LEVEL_SCHEMA, "version": 1, "xdts": xdts.name, "track": name,
             "order": names.index(name),
             "drawings": index[name]}, indent=1) + "\n")
        files += len(written[name]) + 1
    tracks = [Track(name, tuple(cells[name])) for name in names]
    return LevelsResult(tracks, {name: len(written[name]) for name in names}, files)
