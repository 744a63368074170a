"""OpenToonz's XDTS import, re-implemented from its source for the tests (OpenToonz is not
installable here: not on Debian or PyPI).

Rules taken from opentoonz/opentoonz ``toonz/sources/toonz/xdtsio.cpp`` and
``xdtsimportpopup.cpp`` (read at commit 86cf198ef):

* ``loadXdtsScene``: the file starts with ``exchangeDigitalTimeSheet Save
  Data``; the level names are the header names of the *occupied* tracks of
  the cell field (tracks with frames), duplicates removed, trimmed; the
  popup's Keyframe combo exists only when the document has a
  ``subversion`` (``isUextVersion``).
* ``XDTSImportPopup::updateSuggestions(QString)``: in the XDTS's folder, the
  image files (its name filters) grouped into levels; a level whose name is
  the track name, else a sub-folder named after the track holding such a
  level. (The fall-back regex search ``.*NAME.*\\.ext`` through every
  sub-folder runs only when nothing was suggested.)
* ``XdtsFieldTrackItem::getCellFrameIdTrack``: frames sorted; every row up
  to the next entry repeats the last cell; ``SYMBOL_NULL_CELL`` empties,
  ``SYMBOL_HYPHEN`` / ticks continue; an entry's ``options`` containing
  ``OPTION_KEYFRAME`` marks its row; the last cell, if not empty, extends to
  ``duration``.
* Columns are numbered by ``trackNo`` and composited in column order, column
  0 at the bottom, each "over" the ones below (straight alpha).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

IDENTIFIER = "exchangeDigitalTimeSheet Save Data"
FILTERS = (".bmp", ".jpg", ".jpeg", ".nol", ".pic", ".pict", ".pct", ".png", ".rgb", ".sgi",
           ".tga", ".tif", ".tiff", ".tlv", ".pli", ".psd")
_SEQ = re.compile(r"^(?P<name>.*?)[._](?P<fid>\d+)(?P<letter>[A-Za-z]?)\.(?P<ext>[^.]+)$")


@dataclass
class Column:
    name: str
    cells: list[int | None]  # drawing number per row (None: empty)
    key_rows: list[int]


def _levels_in(folder: Path) -> dict[str, dict[int | None, Path]]:
    """Image files of ``folder`` grouped as OpenToonz groups frames: level name -> frames."""
    out: dict[str, dict[int | None, Path]] = {}
    if not folder.is_dir():
        return out
    for p in sorted(folder.iterdir()):
        if not p.is_file() or p.suffix.lower() not in FILTERS:
            continue
        m = _SEQ.match(p.name)
        if m:
            out.setdefault(m["name"], {})[int(m["fid"])] = p
        else:
            out.setdefault(p.stem, {})[None] = p
    return out


def read(path: Path) -> tuple[int, list[tuple[int, Column]], bool]:
    """``(duration, [(column, Column)], has_keyframe_combo)`` as ``loadXdtsScene`` reads it."""
    data = path.read_bytes()
    assert data.startswith(IDENTIFIER.encode())
    doc = json.loads(data[len(IDENTIFIER):])
    table = doc["timeTables"][0]
    field = next(f for f in table["fields"] if round(f["fieldId"]) == 0)
    names = next(h for h in table["timeTableHeaders"] if round(h["fieldId"]) == 0)["names"]
    duration = int(table["duration"])
    columns = []
    for track in field["tracks"]:
        if not track["frames"]:
            continue
        entries = sorted(((int(fr["frame"]), fr["data"][0]) for fr in track["frames"]),
                         key=lambda e: e[0])
        cells: list[int | None] = []
        keys = []
        initial: int | None = None
        row = 0
        for frame, data in entries:
            while row < frame:
                cells.append(cells[-1] if cells else initial)
                row += 1
            value = data["values"][0] if data["values"] else "SYMBOL_NULL_CELL"
            fid: int | None
            if frame < 0:
                initial = None if value == "SYMBOL_NULL_CELL" else int(value)
                continue
            if value == "SYMBOL_NULL_CELL":
                fid = None
            elif value in ("SYMBOL_HYPHEN", "SYMBOL_TICK_1", "SYMBOL_TICK_2"):
                fid = cells[-1] if cells else None
            else:
                fid = int(value)
            cells.append(fid)
            if "OPTION_KEYFRAME" in data.get("options", []):
                keys.append(row)
            row += 1
        if cells and cells[-1] is not None:
            cells += [cells[-1]] * (duration - len(cells))
        columns.append((int(track["trackNo"]), Column(names[int(track["trackNo"])].strip(),
                                                      cells[:duration], keys)))
    return duration, sorted(columns, key=lambda c: c[0]), "subversion" in doc


def suggested_levels(path: Path, level_names: list[str]) -> dict[str, dict[int | None, Path]]:
    """The level each name gets from the import popup's suggestion (first pass)."""
    beside = _levels_in(path.parent)
    out = {}
    for name in level_names:
        if name in beside:
            out[name] = beside[name]
        elif name in (sub := _levels_in(path.parent / name)):
            out[name] = sub[name]
    return out


def import_frames(path: Path) -> Iterator[np.ndarray]:
    """Every frame of the imported scene, composited as OpenToonz stacks its columns."""
    duration, columns, _ = read(path)
    levels = suggested_levels(path, list(dict.fromkeys(c.name for _, c in columns)))
    images: dict[Path, np.ndarray] = {}

    def image(p: Path) -> np.ndarray:
        if p not in images:
            with Image.open(p) as im:
                images[p] = np.asarray(im.convert("RGBA"))
        return images[p].astype(np.float64) / 255.0

    for row in range(duration):
        out: np.ndarray | None = None
        for _, col in columns:
            fid = col.cells[row] if row < len(col.cells) else None
            if fid is None:
                continue
            src = image(levels[col.name][fid])
            if out is None:
                out = np.zeros_like(src)
            sa, da = src[..., 3:], out[..., 3:]
            a = sa + da * (1 - sa)
            rgb = np.where(a > 0, (src[..., :3] * sa + out[..., :3] * da * (1 - sa))
                           / np.where(a > 0, a, 1), 0)
            out = np.concatenate([rgb, a], axis=-1)
        assert out is not None
        yield np.rint(out * 255).astype(np.uint8)
