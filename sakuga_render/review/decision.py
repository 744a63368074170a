"""Saving a timing decision into its shot file, keeping the file's own text.

A director tries koma 2 and tame 3 in the review page; :func:`save_decision`
writes that choice into the ``sakuga`` object of the ``.shot.json`` it came
from. The file is edited as text, not re-serialised: only the values of the
chosen fields change (a field the file does not have yet is appended to the
``sakuga`` object with the indentation of its neighbours), so comments in
commit history, key order, spacing and number style stay as the author wrote
them. A chosen field is also removed from every per-segment override, as the
command-line flag of the same name does (`sakuga_render.shot.apply_overrides`).

Before anything is written the edited text is read back with the shot
loader and must give exactly the settings that were chosen; otherwise (the
file was changed since the page was opened, or the choice is not one a shot
file can express) nothing is written. The previous text is kept beside the
shot as ``NAME.shot.json.bak`` (the shot's own file), which :func:`undo_save`
puts back. Both files are replaced atomically (`sakuga_render.io.atomic`).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import OutputError
from ..io.atomic import atomic_path, write_text
from ..shot import SakugaSettings, load_shot

__all__ = ["SAVE_FIELDS", "Saved", "saved_fields", "edit_shot_text", "save_decision",
           "undo_save", "backup_path", "flags_for"]

#: The settings a decision sets (the page's live fields), as the shot file's ``sakuga`` keys.
SAVE_FIELDS = ("koma", "spacing", "tame", "tsume", "seed")
_WS = " \t\r\n"


@dataclass(frozen=True)
class _Member:
    key: str
    key_start: int
    value_start: int
    value_end: int


def _skip(text: str, i: int) -> int:
    while i < len(text) and text[i] in _WS:
        i += 1
    return i


def _members(text: str, start: int) -> tuple[list[_Member], int]:
    """The members of the JSON object whose ``{`` is at ``start``, and the index of its ``}``."""
    decoder = json.JSONDecoder()
    out: list[_Member] = []
    i = _skip(text, start + 1)
    if text[i] == "}":
        return out, i
    while True:
        key, j = decoder.raw_decode(text, i)
        j = _skip(text, j)
        assert text[j] == ":"
        vs = _skip(text, j + 1)
        _, ve = decoder.raw_decode(text, vs)
        out.append(_Member(key, i, vs, ve))
        i = _skip(text, ve)
        if text[i] == "}":
            return out, i
        assert text[i] == ","
        i = _skip(text, i + 1)


def _value_text(value: Any) -> str:
    if hasattr(value, "value"):  # an enum (Spacing)
        value = value.value
    return json.dumps(value, ensure_ascii=False)


def _insert_member(text: str, members: list[_Member], open_at: int, close_at: int,
                   key: str, value: str) -> tuple[int, str]:
    """Where to insert ``"key": value`` into an object and the text to insert there."""
    member = f"{json.dumps(key)}: {value}"
    if not members:
        inner = text[open_at + 1:close_at]
        if "\n" in inner:  # "{\n  }": put it on its own line, closing brace as it was
            indent = inner[inner.rfind("\n") + 1:]
            return open_at + 1, f"\n{indent}  {member}"
        return open_at + 1, member
    last = members[-1]
    if len(members) > 1:
        prev = members[-2]
        gap = text[prev.value_end:last.key_start]
        sep = gap[gap.index(",") + 1:]
    else:
        sep = text[open_at + 1:last.key_start] or " "
    return last.value_end, "," + sep + member


def saved_fields(file_settings: SakugaSettings, chosen: SakugaSettings) -> dict[str, Any]:
    """The fields of ``chosen`` to write into a file that reads as ``file_settings``.

    A field is written when its value differs from the file's or when the
    file still overrides it in a segment (the chosen settings have no such
    override: a flag or page value replaces them).
    """
    out: dict[str, Any] = {}
    chosen_segments = {f for _, fields in chosen.segments for f, _ in fields}
    file_segments = {f for _, fields in file_settings.segments for f, _ in fields}
    for f in SAVE_FIELDS:
        if getattr(chosen, f) != getattr(file_settings, f) or (
                f in file_segments and f not in chosen_segments):
            out[f] = getattr(chosen, f)
    return out


def edit_shot_text(text: str, fields: dict[str, Any]) -> str:
    """``text`` (a shot file) with ``sakuga.FIELD = value`` for each of ``fields``.

    The same fields are removed from every ``sakuga.segments`` entry. Values
    that exist are replaced in place; new ones are appended to the
    ``sakuga`` object (created at the end of the document when missing).
    """
    edits: list[tuple[int, int, str]] = []  # (start, end, replacement), non-overlapping
    top_open = _skip(text, 0)
    top, top_close = _members(text, top_open)
    sakuga = next((m for m in top if m.key == "sakuga"), None)
    if sakuga is None:
        body = ", ".join(f"{json.dumps(k)}: {_value_text(v)}" for k, v in fields.items())
        at, ins = _insert_member(text, top, top_open, top_close, "sakuga", "{" + body + "}")
        edits.append((at, at, ins))
    else:
        members, close = _members(text, sakuga.value_start)
        by_key = {m.key: m for m in members}
        new_members = []
        for key, value in fields.items():
            if key in by_key:
                m = by_key[key]
                edits.append((m.value_start, m.value_end, _value_text(value)))
            else:
                new_members.append((key, _value_text(value)))
        seg = by_key.get("segments")
        if seg is not None and text[seg.value_start] == "[":
            edits.extend(_segment_edits(text, seg, set(fields)))
        if new_members:
            at, first = _insert_member(text, members, sakuga.value_start, close, *new_members[0])
            sep = first[:first.index('"')]  # the separator before a member, comma included
            if not sep.startswith(","):
                sep = "," + (sep or " ")
            rest = "".join(sep + f"{json.dumps(k)}: {v}" for k, v in new_members[1:])
            edits.append((at, at, first + rest))
    for start, end, new in sorted(edits, reverse=True):
        text = text[:start] + new + text[end:]
    return text


def _segment_edits(text: str, seg: _Member, drop: set[str]) -> list[tuple[int, int, str]]:
    """Deletions of the ``drop`` fields from every object of the segments array."""
    decoder = json.JSONDecoder()
    edits = []
    i = _skip(text, seg.value_start + 1)
    while i < seg.value_end and text[i] != "]":
        _, end = decoder.raw_decode(text, i)
        if text[i] == "{":
            members, _close = _members(text, i)
            for n, m in enumerate(members):
                if m.key not in drop:
                    continue
                if n > 0:  # from the end of the member before it: ', "tame": 2.0'
                    edits.append((members[n - 1].value_end, m.value_end, ""))
                elif len(members) > 1:  # the first member: up to the next one's key
                    edits.append((m.key_start, members[1].key_start, ""))
                else:
                    edits.append((m.key_start, m.value_end, ""))
        i = _skip(text, end)
        if i < len(text) and text[i] == ",":
            i = _skip(text, i + 1)
    # two neighbouring deletions in one object may touch; merge them so none overlaps
    merged: list[tuple[int, int, str]] = []
    for s, e, r in sorted(edits):
        if merged and s < merged[-1][1]:
            merged[-1] = (merged[-1][0], max(e, merged[-1][1]), "")
        else:
            merged.append((s, e, r))
    return merged


def backup_path(shot_file: Path) -> Path:
    """Where the text before the last save is kept: ``NAME.shot.json.bak`` beside the shot."""
    return shot_file.with_name(shot_file.name + ".bak")


@dataclass(frozen=True)
class Saved:
    """What a save changed: the shot file, the fields and values written, the backup."""

    shot_file: Path
    fields: dict[str, Any]
    backup: Path | None
    text: str

    def to_json(self) -> dict[str, Any]:
        return {"shot_file": str(self.shot_file),
                "fields": {k: (v.value if hasattr(v, "value") else v)
                           for k, v in self.fields.items()},
                "backup": str(self.backup) if self.backup else None}

    def line(self) -> str:
        if not self.fields:
            return f"{self.shot_file} already has these settings; nothing written"
        return (f"saved {', '.join(f'{k} {_value_text(v)}' for k, v in self.fields.items())} "
                f"into {self.shot_file} (the previous text is in {self.backup})")


def _check_shot_file(shot_file: Path) -> None:
    if shot_file.is_symlink():
        raise OutputError("is a symbolic link; saving replaces the file, so give the shot file "
                          "it points to", file=shot_file)
    if not shot_file.is_file():
        raise OutputError("is not a file any more; nothing saved", file=shot_file)


def save_decision(shot_file: str | Path, chosen: SakugaSettings) -> Saved:
    """Write ``chosen``'s koma, spacing, tame, tsume and seed into ``shot_file``.

    ``chosen`` is the file's settings with flags or page values applied
    (`sakuga_render.shot.apply_overrides`). The file's current text must read
    back as ``chosen`` once edited, else an `OutputError` says why and nothing
    is written. Returns what was written; the old text goes to `backup_path`.
    """
    shot_file = Path(shot_file)
    _check_shot_file(shot_file)
    text = shot_file.read_text(encoding="utf-8")
    current = load_shot(shot_file)
    fields = saved_fields(current.settings, chosen)
    if not fields:
        if current.settings != chosen:
            raise OutputError("has other settings than the page was opened with (it was changed "
                              "since); open the review again, nothing saved", file=shot_file)
        return Saved(shot_file, {}, None, text)
    new_text = edit_shot_text(text, fields)
    with atomic_path(shot_file) as tmp:
        tmp.write_text(new_text, encoding="utf-8")
        os.chmod(tmp, shot_file.stat().st_mode & 0o7777)
        check = load_shot(tmp)
        if check.settings != chosen:
            raise OutputError("has other settings than the page was opened with (it was changed "
                              "since, or has fields the page cannot set); open the review again; "
                              "nothing saved", file=shot_file)
        write_text(backup_path(shot_file), text)
    return Saved(shot_file, fields, backup_path(shot_file), new_text)


def undo_save(saved: Saved) -> Path:
    """Put back the text from before ``saved`` (only while the file still holds what it wrote)."""
    shot_file = saved.shot_file
    _check_shot_file(shot_file)
    if shot_file.read_text(encoding="utf-8") != saved.text:
        raise OutputError("was changed after the save; undo would lose that, nothing undone "
                          f"(the text before the save is in {saved.backup})", file=shot_file)
    assert saved.backup is not None
    before = saved.backup.read_text(encoding="utf-8")
    write_text(shot_file, before)
    os.unlink(saved.backup)
    return shot_file


def flags_for(fields: dict[str, Any]) -> list[str]:
    """The command-line flags that set ``fields`` (``--koma 2 --spacing tame``)."""
    out = []
    for k, v in fields.items():
        out += [f"--{k}", str(v.value if hasattr(v, "value") else v)]
    return out
