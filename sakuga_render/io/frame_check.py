"""Whether a frame file on disk is whole: what ``--resume`` checks before it keeps a frame.

A manifest says which frames were complete; the files may have changed since
(replaced by something else, truncated, or left empty by a crash after a
``--no-fsync`` render). Each kept frame is read and checked, without
decoding its pixels (a resume of a long shot would cost as much as the
render):

* PNG: the signature, every chunk's length and CRC-32 (which covers the
  compressed pixel data, so any changed byte is found), ``IHDR`` first with
  the frame's width and height, at least one ``IDAT``, and ``IEND`` last with
  nothing after it;
* EXR: the magic number and a single-part scanline version, the header's
  ``dataWindow`` (the frame's width and height) and ``compression``, an
  offset table of every chunk, each chunk in the file with its first line's
  ``y`` where it belongs, and the last chunk ending the file. EXR has no
  checksum: a changed byte inside a chunk is not found, a cut, empty or
  foreign file is.

A frame that fails is rendered again.
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

__all__ = ["png_is_whole", "exr_is_whole", "frame_is_whole", "whole_frames"]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_EXR_MAGIC = b"\x76\x2f\x31\x01"
#: Lines per chunk of each OpenEXR compression (by its id).
_EXR_LINES = {0: 1, 1: 1, 2: 1, 3: 16, 4: 32, 5: 16, 6: 32, 7: 32, 8: 32, 9: 256}


def png_is_whole(data: bytes, size: tuple[int, int]) -> bool:
    """True when ``data`` is a whole PNG of ``size`` (width, height): see the module docstring."""
    if not data.startswith(_PNG_SIGNATURE):
        return False
    pos, first, idat = len(_PNG_SIGNATURE), True, False
    view = memoryview(data)
    while pos + 12 <= len(data):
        (n,) = struct.unpack_from(">I", data, pos)
        kind = bytes(view[pos + 4:pos + 8])
        end = pos + 12 + n
        if n > 2**31 - 1 or end > len(data):
            return False
        (crc,) = struct.unpack_from(">I", data, end - 4)
        if zlib.crc32(view[pos + 4:end - 4]) != crc:
            return False
        if first:
            if kind != b"IHDR" or n != 13 or struct.unpack_from(">II", data, pos + 8) != size:
                return False
            first = False
        idat |= kind == b"IDAT"
        if kind == b"IEND":
            return idat and end == len(data)
        pos = end
    return False


def _exr_header(data: bytes) -> tuple[dict[str, bytes], int] | None:
    """The header's attributes (name -> value bytes) and the offset after it, or None."""
    pos, attrs = 8, dict[str, bytes]()
    while pos < len(data):
        if data[pos] == 0:
            return attrs, pos + 1
        name_end = data.find(b"\0", pos, pos + 256)
        kind_end = data.find(b"\0", name_end + 1, name_end + 257) if name_end > 0 else -1
        if kind_end < 0 or kind_end + 5 > len(data):
            return None
        (n,) = struct.unpack_from("<i", data, kind_end + 1)
        start = kind_end + 5
        if n < 0 or start + n > len(data):
            return None
        attrs[data[pos:name_end].decode("latin-1")] = data[start:start + n]
        pos = start + n
    return None


def exr_is_whole(data: bytes, size: tuple[int, int]) -> bool:
    """True when ``data`` is a whole single-part scanline EXR of ``size``: see the module docstring."""
    if len(data) < 8 or not data.startswith(_EXR_MAGIC) or data[4:8] != b"\x02\0\0\0":
        return False  # another version, or tiled / long names / deep / multi-part flags
    parsed = _exr_header(data)
    if parsed is None:
        return False
    attrs, pos = parsed
    box, comp = attrs.get("dataWindow", b""), attrs.get("compression", b"")
    if len(box) != 16 or len(comp) != 1 or comp[0] not in _EXR_LINES:
        return False
    x0, y0, x1, y1 = struct.unpack("<4i", box)
    if (x1 - x0 + 1, y1 - y0 + 1) != size:
        return False
    lines = _EXR_LINES[comp[0]]
    count = math.ceil(size[1] / lines)
    table_end = pos + 8 * count
    if table_end > len(data):
        return False
    offsets = struct.unpack_from(f"<{count}Q", data, pos)
    end = 0
    for i, off in enumerate(offsets):
        if off < table_end or off + 8 > len(data):
            return False
        y, n = struct.unpack_from("<ii", data, off)
        if y != y0 + i * lines or n < 0 or off + 8 + n > len(data):
            return False
        end = max(end, off + 8 + n)
    return end == len(data)


def frame_is_whole(path: str | Path, size: tuple[int, int]) -> bool:
    """True when the frame file ``path`` (``.png`` or ``.exr``) is whole and of ``size``."""
    try:
        data = Path(path).read_bytes()
    except OSError:
        return False
    suffix = os.path.splitext(str(path))[1].lower()
    check = png_is_whole if suffix == ".png" else exr_is_whole if suffix == ".exr" else None
    return check is not None and check(data, size)


def whole_frames(frames: Iterable[int], paths_of: Callable[[int], Iterable[Path]],
                 size: tuple[int, int]) -> set[int]:
    """The ``frames`` each of whose files (``paths_of(frame)``) is whole (read in threads:
    the CRC runs without the GIL)."""
    frames = sorted(frames)
    if not frames:
        return set()

    def ok(frame: int) -> bool:
        return all(frame_is_whole(p, size) for p in paths_of(frame))

    with ThreadPoolExecutor(max_workers=min(8, os.cpu_count() or 1)) as pool:
        return {f for f, good in zip(frames, pool.map(ok, frames)) if good}
