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
  0 at the bottom, each "over" the ones below (`over`: ``overPix`` of
  ``tpixelutils.h``, in 8 bits a channel).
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


@dataclass
class Drawing:
    """A decoded drawing (uint8 straight RGBA) and where it is opaque / partly transparent."""

    pixels: np.ndarray
    opaque: np.ndarray | None  # flat indices of its opaque pixels, None: every pixel
    partial: np.ndarray  # flat indices of the pixels with 0 < alpha < 255

    @classmethod
    def load(cls, path: Path) -> Drawing:
        with Image.open(path) as im:
            pixels = np.asarray(im.convert("RGBA"))
        a = pixels[..., 3].reshape(-1)
        opaque = None if (a == 255).all() else np.flatnonzero(a == 255)
        return cls(pixels, opaque, np.flatnonzero(a - 1 < 254))  # uint8: 0 - 1 wraps to 255


def over(bottom: np.ndarray | None, top: Drawing) -> np.ndarray:
    """``top`` "over" ``bottom`` (uint8 straight RGBA, 8 bits a channel; None: transparent).

    As OpenToonz's ``overPix`` (``tpixelutils.h``): an opaque top pixel
    replaces the bottom one, a transparent one keeps it; the others get
    ``a = ta + ba (1 - ta)``, ``rgb = (t ta + b ba (1 - ta)) / a``, in exact
    integers rounded to 8 bits, as an 8-bit raster holds every column's
    result. Only the pixels a drawing covers are computed. Returns the result
    (``bottom`` itself, changed, unless it was None).
    """
    if top.opaque is None:
        return top.pixels.copy()
    out = np.zeros_like(top.pixels) if bottom is None else bottom
    flat_b, flat_t = out.reshape(-1, 4), top.pixels.reshape(-1, 4)
    flat_b[top.opaque] = flat_t[top.opaque]
    if top.partial.size:
        t, b = flat_t[top.partial].astype(np.int64), flat_b[top.partial].astype(np.int64)
        sa, da = t[:, 3:], b[:, 3:]
        a2 = 255 * sa + da * (255 - sa)  # 255 x the alpha (0..255): > 0 as sa > 0
        rgb = 255 * t[:, :3] * sa + b[:, :3] * da * (255 - sa)
        mixed = np.empty_like(t)
        mixed[:, :3] = (2 * rgb + a2) // (2 * a2)  # rounded to the nearest
        mixed[:, 3:] = (2 * a2 + 255) // 510
        flat_b[top.partial] = mixed.astype(np.uint8)
    return out


def import_frames(path: Path) -> Iterator[np.ndarray]:
    """Every frame of the imported scene, composited as OpenToonz stacks its columns:
    column 0 over a transparent raster, each next column `over` the result."""
    duration, columns, _ = read(path)
    levels = suggested_levels(path, list(dict.fromkeys(c.name for _, c in columns)))
    drawings: dict[Path, Drawing] = {}
    for row in range(duration):
        out: np.ndarray | None = None
        for _, col in columns:
            fid = col.cells[row] if row < len(col.cells) else None
            if fid is None:
                continue
            p = levels[col.name][fid]
            if p not in drawings:
                drawings[p] = Drawing.load(p)
            out = over(out, drawings[p])
        assert out is not None
        yield out
