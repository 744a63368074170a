"""Timesheets: the plan's drawings as an XDTS exchange timesheet and a CSV exposure sheet.

An anime production reads timing off an exposure sheet (タイムシート): one
column per layer, one row per frame, a drawing number where a new drawing
starts. Both files here hold the same tracks (:func:`sheet_tracks`):

* ``body``: the plan's body drawing numbers ``1, 2, 3 ...`` (every channel
  except mouth, eyes and the named layers' channels follows it);
* one track per named timing layer (``hair``, ``camera`` ...), after ``body``,
  with that layer's drawing numbers;
* one track per mouth parameter (``mouth`` when there is one), drawings
  ``1`` closed, ``2`` mid, ``3`` open; a vowel mouth (a rig with vowel
  drawings) also ``4`` a, ``5`` i, ``6`` u, ``7`` e, ``8`` o, ``9`` n;
* ``vowels`` (the dialogue column, セリフ), after the mouth, when the mouth
  says a line (``mouth.line``): the vowel each mouth drawing shows (``a``
  ``i`` ``u`` ``e`` ``o``, ``n`` closed), empty between the words;
* ``eyes``, one track for all eye parameters when they show the same drawing
  on every frame (else one per eye parameter), drawings numbered like the
  mouth. Outside blinks an eye follows the body time map; it is then given
  the drawing of the level (closed / mid / open) nearest its value;
* ``gaze`` and ``brows`` when the rig has gaze / brow parameters: each pose
  of the part (all its parameters' values together) is a drawing, numbered
  ``1, 2, 3 ...`` in the order they first show (a dart's cushion is a
  drawing of its own). With ``--levels`` the XDTS holds the tracks that have
  drawing levels (body, mouth, eyes) only.

**XDTS** (read by OpenToonz and CLIP STUDIO PAINT): the line
``exchangeDigitalTimeSheet Save Data``, then JSON: ``header`` (cut, scene),
``version`` 5 and one ``timeTables`` entry with the shot's ``name``,
``duration`` (frames), one cell field (``fieldId`` 0) whose tracks list only
the frames where the drawing changes (0-based) and end with
``SYMBOL_NULL_CELL`` at ``frame = duration``, and ``timeTableHeaders`` with
the track names by ``trackNo``.

**CSV**: a header ``frame,<track>,...`` and one row per frame (0-based, as
the plan) with every track's drawing id on every frame; when a shout shakes
the character a ``shake`` column (ブレ, `shake_column`); with review notes a
last ``note`` column (the memo) with the notes on each frame. XDTS has no
memo field, so its notes stay in the CSV and ``NAME.notes.json``, and no
camera-instruction field, so the shake is in the CSV (and in the frames and
levels themselves).
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import OutputError, SakugaError
from ..io.atomic import write_text
from ..plan import ChannelPlan, Plan
from ..shapes import Shape, Vowel
from .notes import Note

__all__ = [
    "XDTS_HEADER",
    "XDTS_VERSION",
    "NULL_CELL",
    "HYPHEN",
    "DIALOGUE_FIELD",
    "dialogue_frames",
    "OPTION_KEYFRAME",
    "XDTS_KEY_SUBVERSION",
    "SHAPE_IDS",
    "VOWEL_IDS",
    "TIMESHEET_FORMATS",
    "Track",
    "sheet_tracks",
    "check_header",
    "to_xdts",
    "to_exposure_csv",
    "read_xdts",
    "timesheet_format",
    "write_timesheet",
    "shake_column",
]

XDTS_HEADER = "exchangeDigitalTimeSheet Save Data"
XDTS_VERSION = 5
NULL_CELL = "SYMBOL_NULL_CELL"
#: XDTS's "continue the previous instruction" symbol (any field)
HYPHEN = "SYMBOL_HYPHEN"
#: The XDTS field of the dialogue (セリフ: the speaker and the line's timing); the cells are 0
DIALOGUE_FIELD = 3
#: OpenToonz's key-frame option of a cell, and the subversion that tells its import to read it
OPTION_KEYFRAME = "OPTION_KEYFRAME"
XDTS_KEY_SUBVERSION = "p1"
#: Drawing ids of the three mouth / eye drawings.
SHAPE_IDS = {Shape.CLOSED: "1", Shape.MID: "2", Shape.OPEN: "3"}
#: Drawing ids of a vowel mouth's vowel drawings, after the three shapes.
VOWEL_IDS = {v: str(4 + i) for i, v in enumerate(Vowel)}
#: ``--format`` choices and their file suffixes.
TIMESHEET_FORMATS = {"xdts": ".xdts", "csv": ".csv"}
_ORDER = (Shape.CLOSED, Shape.MID, Shape.OPEN)


@dataclass(frozen=True)
class Track:
    """One timesheet column: its name and the drawing id shown on every frame."""

    name: str
    ids: tuple[str, ...]
    #: the mouth / eye parameters a face track shows (empty for body and layer tracks)
    params: tuple[str, ...] = ()

    def changes(self) -> list[tuple[int, str]]:
        """``(frame, id)`` where the drawing changes (the first frame always).

        >>> Track("body", ("1", "1", "2", "2", "2", "3")).changes()
        [(0, '1'), (2, '2'), (5, '3')]
        """
        out = []
        for i, d in enumerate(self.ids):
            if i == 0 or d != self.ids[i - 1]:
                out.append((i, d))
        return out


def _shape_ids(c: ChannelPlan) -> tuple[str, ...]:
    """A mouth / eye channel's drawing per frame: its shape, or the nearest level."""
    levels = np.asarray(c.levels if c.levels is not None else (0.0, 0.5, 1.0), dtype=np.float64)
    ids = []
    for i, v in enumerate(c.values):
        shape = c.shapes[i] if c.shapes is not None else None
        if shape is None:
            shape = _ORDER[int(np.argmin(np.abs(levels - float(v))))]
        ids.append(VOWEL_IDS[shape] if isinstance(shape, Vowel) else SHAPE_IDS[Shape(shape)])
    return tuple(ids)


def sheet_tracks(plan: Plan) -> list[Track]:
    """The timesheet's tracks: ``body``, the layers, the mouth track(s), the eye track(s)."""
    tracks = [Track("body", tuple(str(int(d)) for d in plan.time_map.drawing))]
    tracks += [Track(lp.name, tuple(str(int(d)) for d in lp.time_map.drawing))
               for lp in plan.layers]
    mouths = [c for c in plan.channels if c.role == "mouth"]
    eyes = [c for c in plan.channels if c.role == "eye"]
    if len(mouths) == 1:
        tracks.append(Track("mouth", _shape_ids(mouths[0]), (mouths[0].target.name,)))
    else:
        tracks += [Track(c.target.name, _shape_ids(c), (c.target.name,)) for c in mouths]
    if plan.mouth.sounds:
        tracks.append(Track("vowels", tuple(v or "" for v in plan.mouth.sounds)))
    eye_ids = [_shape_ids(c) for c in eyes]
    if eyes and all(ids == eye_ids[0] for ids in eye_ids):
        tracks.append(Track("eyes", eye_ids[0], tuple(c.target.name for c in eyes)))
    else:
        tracks += [Track(c.target.name, ids, (c.target.name,)) for c, ids in zip(eyes, eye_ids)]
    for name, role in (("gaze", "gaze"), ("brows", "brow")):
        part = [c for c in plan.channels if c.role == role]
        if part:
            tracks.append(Track(name, _pose_ids(part)))
    return tracks


def _pose_ids(channels: list[ChannelPlan]) -> tuple[str, ...]:
    """A part's drawing per frame: its poses (the values of all its channels together)
    numbered ``1, 2, 3 ...`` in the order they first show.

    >>> from sakuga_render.motion import Target
    >>> c = ChannelPlan(Target("parameter", "gaze_x"), "gaze", np.array([0, 0, .6, .8, 0]))
    >>> _pose_ids([c])
    ('1', '1', '2', '3', '1')
    """
    number: dict[tuple[float, ...], int] = {}
    out = []
    for i in range(len(channels[0].values)):
        pose = tuple(float(c.values[i]) for c in channels)
        out.append(str(number.setdefault(pose, len(number) + 1)))
    return tuple(out)


def check_header(cut: str, scene: str) -> None:
    """Refuse an XDTS cut or scene number that is not 1 to 4 digits (OpenToonz's pattern)."""
    for what, value in (("cut", cut), ("scene", scene)):
        if not re.fullmatch(r"\d{1,4}", str(value)):
            raise OutputError(f"--{what} '{value}': XDTS wants 1 to 4 digits, e.g. --{what} 12")


def dialogue_frames(plan: Plan, speaker: str) -> list[dict]:
    """The XDTS dialogue field's frames (``fieldId`` 3, セリフ): each syllable of the line
    (`Plan.mouth.syllables`) at its first frame as ``[speaker, text]``, ``SYMBOL_HYPHEN``
    on its other frames (the XDTS way to say the line goes on); syllables sharing a frame
    are one entry, their texts joined (an English word's sounds are the word once)."""
    said: list[list] = []  # [first, last, text]
    for y in plan.mouth.syllables:
        if said and y.first <= said[-1][1]:
            if not said[-1][2].endswith(y.text):
                said[-1][2] += y.text
            said[-1][1] = max(said[-1][1], y.last)
        else:
            said.append([y.first, y.last, y.text])
    out = []
    for first, last, text in said:
        out.append({"data": [{"id": 0, "values": [speaker, text]}], "frame": first})
        out += [{"data": [{"id": 0, "values": [HYPHEN]}], "frame": f}
                for f in range(first + 1, last + 1)]
    return out


def to_xdts(plan: Plan, *, cut: str = "1", scene: str = "1", tracks: list[Track] | None = None,
            mark_keys: bool = True, speaker: str | None = None) -> str:
    """The plan as XDTS text (header line, then JSON), see the module docstring.

    ``cut`` and ``scene`` are 1 to 4 digits (what OpenToonz accepts).
    ``tracks`` defaults to `sheet_tracks` (`sakuga_render.review.xdts_levels`
    passes the tracks of its drawing levels). With ``mark_keys`` the cells of
    the first track where a key drawing starts carry ``"options":
    ["OPTION_KEYFRAME"]`` and the document ``"subversion": "p1"``: OpenToonz's
    own key-frame symbol, which its import turns into a cell mark. A shot that
    says a line has a dialogue field too (`dialogue_frames`; ``speaker`` its
    speaker's name, default the shot's).
    """
    check_header(cut, scene)
    tracks = sheet_tracks(plan) if tracks is None else tracks
    n = plan.n_frames
    dialogue = dialogue_frames(plan, speaker or plan.name) if plan.mouth.syllables else []
    keys = {int(k) for k in plan.time_map.keys if 0 <= int(k) < n} if mark_keys else set()

    def entry(frame: int, value: str, key: bool = False) -> dict:
        data: dict = {"id": 0, "values": [value]}
        if key:
            data["options"] = [OPTION_KEYFRAME]
        return {"data": [data], "frame": frame}

    frames_of = []
    for no, t in enumerate(tracks):
        changes = dict(t.changes())
        marked = keys if no == 0 else set()
        frames_of.append([entry(f, changes.get(f, t.ids[f]) or NULL_CELL, f in marked)
                          for f in sorted(set(changes) | marked)] + [entry(n, NULL_CELL)])
    doc = {
        "header": {"cut": str(cut), "scene": str(scene)},
        "timeTables": [{
            "duration": n,
            "fields": [{
                "fieldId": 0,
                "tracks": [{
                    "frames": f"\0frames{no}\0",  # placeholder: one line per frame entry
                    "trackNo": no,
                } for no in range(len(tracks))],
            }] + ([{"fieldId": DIALOGUE_FIELD, "tracks": [{
                "frames": f"\0frames{len(tracks)}\0", "trackNo": 0}]}] if dialogue else []),
            "name": plan.name,
            "timeTableHeaders": [{"fieldId": 0, "names": [t.name for t in tracks]}]
            + ([{"fieldId": DIALOGUE_FIELD, "names": [speaker or plan.name]}]
               if dialogue else []),
        }],
        "version": XDTS_VERSION,
        **({"subversion": XDTS_KEY_SUBVERSION} if keys else {}),
    }
    text = json.dumps(doc, indent=2, ensure_ascii=False)
    for no, frames in enumerate(frames_of + ([dialogue] if dialogue else [])):
        placeholder = json.dumps(f"\0frames{no}\0")
        at = text.index(placeholder)
        indent = " " * (at - text.rindex("\n", 0, at) - 1 - len('"frames": '))
        body = (",\n" + indent + "  ").join(json.dumps(fr, ensure_ascii=False) for fr in frames)
        text = text.replace(placeholder, "[\n" + indent + "  " + body + "\n" + indent + "]")
    return XDTS_HEADER + "\n" + text + "\n"


def read_xdts(text: str) -> tuple[str, int, dict[str, list[str | None]]]:
    """Parse XDTS text: ``(name, duration, {track name: drawing id per frame})``.

    Holds are expanded (a drawing lasts until the next change); frames after
    ``SYMBOL_NULL_CELL`` are ``None``; ``SYMBOL_HYPHEN`` continues the drawing.
    Reads the first time table's cell field, as OpenToonz does.
    """
    first, _, body = text.partition("\n")
    if first.strip() != XDTS_HEADER:
        raise SakugaError(f"not an XDTS file: the first line is not '{XDTS_HEADER}'")
    doc = json.loads(body)
    table = doc["timeTables"][0]
    duration = int(table["duration"])
    names = next(h["names"] for h in table["timeTableHeaders"] if h["fieldId"] == 0)
    field = next(f for f in table["fields"] if f["fieldId"] == 0)
    out: dict[str, list[str | None]] = {}
    for track in field["tracks"]:
        cells: list[str | None] = [None] * duration
        changes = sorted((int(fr["frame"]), fr["data"][0]["values"][0]) for fr in track["frames"])
        current: str | None = None
        k = 0
        for i in range(duration):
            while k < len(changes) and changes[k][0] <= i:
                value = changes[k][1]
                current = None if value == NULL_CELL else current if value == "SYMBOL_HYPHEN" \
                    else value
                k += 1
            cells[i] = current
        out[names[int(track["trackNo"])]] = cells
    return str(table.get("name", "")), duration, out


def to_exposure_csv(plan: Plan, notes: list[Note] | None = None) -> str:
    """The plan as a CSV exposure sheet: ``frame,<track>,...``, one row per frame.

    With ``notes`` (the review notes, `sakuga_render.review.notes`) a last
    column ``note`` (the sheet's memo) holds on every frame the text of the
    notes on it, joined by `` / ``.

    >>> # frame,body,mouth,eyes
    >>> # 0,1,1,3
    """
    from .notes import note_column

    tracks = sheet_tracks(plan)
    memo = note_column(notes, plan.n_frames) if notes else None
    shake = shake_column(plan)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["frame"] + [t.name for t in tracks] + (["shake"] if shake else [])
               + (["note"] if memo else []))
    for i in range(plan.n_frames):
        w.writerow([i] + [t.ids[i] for t in tracks] + ([shake[i]] if shake else [])
                   + ([memo[i]] if memo else []))
    return buf.getvalue()


def shake_column(plan: Plan) -> list[str]:
    """The sheet's shake column (ブレ, a 撮影 instruction): on each frame a shout shakes the
    character, its offset ``x+2 y-2`` (canvas px, y down); empty elsewhere (no column: [])."""
    return [f"x{dx:+d} y{dy:+d}" if dx or dy else "" for dx, dy in plan.mouth.shake]


def timesheet_format(path: Path, fmt: str | None) -> str:
    """``xdts`` or ``csv``: ``fmt`` if given (it must agree with the suffix), else the suffix."""
    suffix = path.suffix.lower()
    by_suffix = {".xdts": "xdts", ".csv": "csv"}
    if fmt is not None:
        if fmt not in TIMESHEET_FORMATS:
            raise OutputError(f"--format '{fmt}': choose from {', '.join(TIMESHEET_FORMATS)}")
        if by_suffix.get(suffix) != fmt:
            raise OutputError(f"--format {fmt} does not match the file name; name it "
                              f"{path.stem}{TIMESHEET_FORMATS[fmt]}", file=path)
        return fmt
    if suffix not in by_suffix:
        raise OutputError(f"unknown timesheet suffix '{suffix or '(none)'}'; use .xdts or .csv",
                          file=path)
    return by_suffix[suffix]


def write_timesheet(plan: Plan, path: str | Path, fmt: str | None = None, *,
                    cut: str = "1", scene: str = "1", tracks: list[Track] | None = None,
                    mark_keys: bool = True, notes: list[Note] | None = None,
                    speaker: str | None = None) -> Path:
    """Write the XDTS or CSV timesheet of ``plan`` to ``path`` (atomically); return the path.

    ``tracks``, ``mark_keys`` and ``speaker`` are `to_xdts`'s (XDTS only); ``notes`` go into the CSV's
    ``note`` column (an XDTS has no memo field: its fields are cells, dialogue and
    camerawork, and a note written into either would be read as a line or a camera move).
    """
    path = Path(path)
    fmt = timesheet_format(path, fmt)
    if not path.parent.is_dir():
        raise OutputError(f"folder '{path.parent}' does not exist; create it or choose another "
                          "--out", file=path)
    text = (to_xdts(plan, cut=cut, scene=scene, tracks=tracks, mark_keys=mark_keys,
                    speaker=speaker) if fmt == "xdts" else to_exposure_csv(plan, notes))
    write_text(path, text)
    return path
