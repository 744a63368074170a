"""Review notes: a director's note on a frame or a frame range, kept beside the shot.

A note is ``{"frames": [FIRST, LAST], "text": "..."}`` (0-based frames of the
shot, ``FIRST <= LAST``; one frame: ``FIRST == LAST``). A shot's notes live in
``NAME.notes.json`` in the shot file's folder (:func:`notes_path`)::

    {"schema": "sakuga_render.notes", "version": 1, "shot": "look",
     "notes": [{"frames": [12, 20], "text": "hold the blink one frame longer"}]}

The review page lists them, marks them on the exposure sheet and the
timeline, and edits them (with ``review --serve`` it writes this file through
``POST /api/notes``, atomically; without a server it offers the JSON as a
download). ``sakuga-render notes`` lists and adds them on the command line.
The CSV exposure sheet carries them in a ``note`` column; XDTS has no memo
field (its fields are cells, dialogue and camerawork), so an XDTS carries none.

:func:`read_notes` checks everything a file may hold (the schema, each note's
fields, frames inside the shot, at most `MAX_NOTES` notes of at most
`MAX_NOTE_CHARS` characters) and refuses a field it does not know, with one
line naming the file, the note and the fix.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import checks
from ..errors import SakugaError, SettingsError
from ..io.atomic import write_text
from ..jsondoc import parse_json
from ..limits import MAX_NOTE_CHARS, MAX_NOTES

__all__ = ["NOTES_SCHEMA", "NOTES_VERSION", "Note", "notes_path", "parse_notes", "read_notes",
           "notes_text", "write_notes", "parse_frames", "note_column"]

NOTES_SCHEMA = "sakuga_render.notes"
NOTES_VERSION = 1
_FIELDS = ("frames", "text")
_TOP = ("schema", "version", "shot", "notes")


@dataclass(frozen=True)
class Note:
    """A note on the frames ``first`` .. ``last`` (inclusive, 0-based)."""

    first: int
    last: int
    text: str

    def to_json(self) -> dict[str, Any]:
        return {"frames": [self.first, self.last], "text": self.text}

    def frames_label(self) -> str:
        """``12`` or ``12-20``, as ``--add`` takes it.

        >>> Note(12, 20, "x").frames_label(), Note(3, 3, "x").frames_label()
        ('12-20', '3')
        """
        return str(self.first) if self.first == self.last else f"{self.first}-{self.last}"


def notes_path(shot_file: Path | None, name: str, inputs: tuple[Path, ...] = ()) -> Path:
    """Where a shot's notes live: ``NAME.notes.json`` beside its ``NAME.shot.json`` (other
    inputs: beside the first input file, named after the shot).

    >>> notes_path(Path("rigs/hana/look.shot.json"), "look").as_posix()
    'rigs/hana/look.notes.json'
    >>> notes_path(None, "wave", (Path("a/rig.json"), Path("a/wave.motion.json"))).as_posix()
    'a/wave.notes.json'
    """
    if shot_file is not None:
        base = shot_file.name
        stem = base[:-len(".shot.json")] if base.endswith(".shot.json") else shot_file.stem
        return shot_file.with_name(stem + ".notes.json")
    folder = inputs[0].parent if inputs else Path(".")
    return folder / f"{name}.notes.json"


def _shown(value: Any) -> str:
    text = checks.show(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _note(item: Any, n_frames: int, where: str, file: Path | None) -> Note:
    def bad(message: str) -> SettingsError:
        return SettingsError(f"{where}: {message}", file=file, field=where)

    if not isinstance(item, dict):
        raise bad(f'expected {{"frames": [FIRST, LAST], "text": "..."}}, got {_shown(item)}')
    unknown = sorted(set(item) - set(_FIELDS))
    if unknown:
        raise bad(f"unknown field {unknown[0]!r}; a note has only 'frames' and 'text'")
    frames, text = item.get("frames"), item.get("text")
    if (not isinstance(frames, list) or len(frames) != 2
            or not all(checks.is_int(f) and not isinstance(f, bool) for f in frames)):
        raise bad(f"frames {_shown(frames)}: expected [FIRST, LAST], two frame numbers "
                  "(one frame: [12, 12])")
    first, last = int(frames[0]), int(frames[1])
    if first > last:
        raise bad(f"frames [{first}, {last}] end before they start; give [FIRST, LAST] with "
                  "FIRST <= LAST")
    if first < 0 or last >= n_frames:
        raise bad(f"frames [{first}, {last}] are outside the shot (frames 0-{n_frames - 1}); "
                  "move the note into the shot or remove it")
    if not isinstance(text, str) or not text.strip():
        raise bad(f"text {_shown(text)}: expected the note's text, a non-empty string")
    if len(text) > MAX_NOTE_CHARS:
        raise bad(f"text of {len(text)} characters is over the limit of {MAX_NOTE_CHARS}; "
                  "shorten it or split it into two notes")
    return Note(first, last, text.strip())


def parse_notes(items: Any, n_frames: int, *, file: Path | None = None,
                where: str = "notes") -> list[Note]:
    """A list of note objects (a file's ``notes``, or what the page sends) checked against a
    shot of ``n_frames`` frames, in frame order."""
    if not isinstance(items, list):
        raise SettingsError(f"{where}: expected a list of notes, got {_shown(items)}",
                            file=file, field=where)
    if len(items) > MAX_NOTES:
        raise SettingsError(f"{where}: {len(items)} notes are over the limit of {MAX_NOTES}; "
                            "keep fewer", file=file, field=where)
    notes = [_note(item, n_frames, f"{where}[{i}]", file) for i, item in enumerate(items)]
    return sorted(notes, key=lambda n: (n.first, n.last))


def read_notes(path: Path, name: str, n_frames: int) -> list[Note]:
    """The notes of the shot ``name`` in ``path`` (none when the file does not exist)."""
    path = Path(path)
    if not path.exists():
        return []
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SakugaError(f"not UTF-8 text (byte {exc.start}); save the notes as UTF-8 JSON",
                          file=path) from None
    except OSError as exc:
        raise SakugaError(f"cannot read the notes: {exc.strerror}", file=path) from None
    doc = parse_json(text, file=path, constants=False)
    if not isinstance(doc, dict):
        raise SettingsError('expected {"schema": "sakuga_render.notes", "notes": [...]}',
                            file=path)
    unknown = sorted(set(doc) - set(_TOP))
    if unknown:
        raise SettingsError(f"unknown field {unknown[0]!r}; a notes file has "
                            + ", ".join(_TOP), file=path, field=unknown[0])
    if doc.get("schema") != NOTES_SCHEMA:
        raise SettingsError(f"schema {_shown(doc.get('schema'))}: expected {NOTES_SCHEMA!r} "
                            "(is this a notes file?)", file=path, field="schema")
    if doc.get("version") != NOTES_VERSION:
        raise SettingsError(f"version {_shown(doc.get('version'))}: this sakuga_render reads "
                            f"version {NOTES_VERSION}", file=path, field="version")
    if doc.get("shot", name) != name:
        raise SettingsError(f"shot {_shown(doc.get('shot'))}: these are the notes of another "
                            f"shot, not {name!r}; rename the file or fix 'shot'",
                            file=path, field="shot")
    return parse_notes(doc.get("notes", []), n_frames, file=path)


def notes_text(name: str, notes: list[Note]) -> str:
    """The text of a notes file (what `write_notes` writes and the page offers to download).

    >>> print(notes_text("look", [Note(3, 5, "later")]), end="")
    {
     "schema": "sakuga_render.notes",
     "version": 1,
     "shot": "look",
     "notes": [
      {"frames": [3, 5], "text": "later"}
     ]
    }
    """
    head = json.dumps({"schema": NOTES_SCHEMA, "version": NOTES_VERSION, "shot": name},
                      indent=1, ensure_ascii=False)[:-2]
    body = ",\n".join("  " + json.dumps(n.to_json(), ensure_ascii=False) for n in notes)
    return head + ',\n "notes": [' + (f"\n{body}\n ]" if notes else "]") + "\n}\n"


def write_notes(path: Path, name: str, notes: list[Note]) -> Path:
    """Write ``notes`` to ``path`` atomically (the folder must exist); return the path."""
    path = Path(path)
    if not path.parent.is_dir():
        raise SakugaError("the shot's folder does not exist; the notes go beside the shot",
                          file=path)
    write_text(path, notes_text(name, notes))
    return path


def parse_frames(text: str, n_frames: int) -> tuple[int, int]:
    """``"12"`` or ``"12-20"`` -> ``(first, last)`` inside a shot of ``n_frames`` frames.

    >>> parse_frames("12-20", 48), parse_frames(" 7 ", 48)
    ((12, 20), (7, 7))
    """
    a, sep, b = text.strip().partition("-")
    try:
        first = int(a)
        last = int(b) if sep else first
    except ValueError:
        raise SettingsError(f"--add: frames {text!r}: expected a frame (12) or a range (12-20)"
                            ) from None
    note = _note({"frames": [first, last], "text": "x"}, n_frames, "--add", None)
    return note.first, note.last


def note_column(notes: list[Note], n_frames: int) -> list[str]:
    """Per frame, the text of the notes on it (joined by `` / ``; empty: none).

    >>> note_column([Note(1, 2, "a"), Note(2, 2, "b")], 4)
    ['', 'a', 'a / b', '']
    """
    out: list[list[str]] = [[] for _ in range(n_frames)]
    for n in notes:
        for f in range(n.first, min(n.last, n_frames - 1) + 1):
            out[f].append(n.text)
    return [" / ".join(t) for t in out]
