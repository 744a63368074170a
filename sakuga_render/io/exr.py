"""OpenEXR scanline files of half RGBA, written here byte by byte (ZIP, ZIPS, none).

OpenEXR's own Python bindings spend most of a 1080p frame copying and
compressing 16 MB of halves (about 100 ms with zip on this project's machine,
34 ms with no compression at all); this writer builds the same kind of file
from the frame's 8-bit values with a few whole-image array operations and
deflates each chunk with ISA-L (``isal``, a zlib-compatible deflate several
times faster than zlib or libdeflate at a similar ratio). Any EXR reader
(OpenEXR, OpenImageIO's ``oiiotool``, Nuke, Blender) decodes the same halves;
the bytes differ from OpenEXR's own (another deflate), the pixels do not.
Compressions this module does not write (``rle``, ``piz``, ``dwaa``) go
through OpenEXR's bindings (`sakuga_render.io.images.encode_exr`).

The file, as the OpenEXR file layout specifies it for one scanline part:

* the magic number ``76 2f 31 01`` and the version ``2`` (no flags);
* the header: attributes ``name\\0 type\\0 size(int32) value``, then a zero byte;
* the offset table: the file offset (uint64) of every chunk;
* the chunks: ``y`` of its first line (int32), its data size (int32), its data.

A chunk of ``n`` lines (16 for ZIP, 1 for ZIPS and none) holds, uncompressed,
for each line each channel in name order (A, B, G, R) as ``width``
little-endian halves. ZIP and ZIPS reorder those bytes (every even byte, then
every odd one: the low bytes of all halves, then the high bytes), replace
each byte by its difference to the one before plus 128 (modulo 256), and
deflate the result as a zlib stream; a chunk that would not get smaller is
stored uncompressed instead (readers tell the two apart by the size).

Here the low and high bytes are built as eight 8-bit planes (low A, B, G, R,
then high A, B, G, R), straight from the sRGB values by table look-ups (the
tables of `sakuga_render.raster`): for an opaque frame per value (alpha
constant 1.0), otherwise per (value, alpha) pair at the partly transparent
pixels (`encode_half` takes halves already made). Deterministic: no
timestamps, and the same input bytes give the same file bytes.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from fractions import Fraction

import numpy as np

__all__ = ["LINES_PER_CHUNK", "ZIP_LEVEL", "encode_planes", "encode_half", "encode_srgb8",
           "half_planes", "srgb8_planes", "header_bytes"]

#: Lines per chunk of the compressions written here (the others go through OpenEXR's bindings).
LINES_PER_CHUNK = {"zip": 16, "zips": 1, "none": 1}
#: The compressions whose table planes are looked up straight into each chunk (one look-up
#: a chunk of many lines); a chunk of one line is cheaper looked up whole and copied.
_LOOKED_UP_PER_CHUNK = tuple(c for c, lines in LINES_PER_CHUNK.items() if lines > 1)
#: ISA-L deflate level (0-3). 0, as fast as 1 and 2 but ~20 % larger: levels 1 and 2 are not
#: deterministic (in about one process of ten their match finder picks other matches for a
#: frame of the sample: the same pixels, other bytes), and 3 is six times slower.
ZIP_LEVEL = 0
#: OpenEXR's ``compression`` attribute values of the compressions this writer writes.
COMPRESSION_ID = {"none": 0, "zips": 2, "zip": 3}
#: The channels in the order the file stores them (by name).
CHANNELS = ("A", "B", "G", "R")
_HALF = 1  # pixel type of a channel: UINT 0, HALF 1, FLOAT 2

#: A plane of `encode_planes`: an ``(height, width)`` uint8 array, one byte for the whole plane,
#: or ``(values, table)``: the ``(height, width)`` uint8 ``values`` looked up in a 256-byte table
#: (done while laying the chunks out, so the looked-up plane is never made on its own).
Plane = np.ndarray | int | tuple[np.ndarray, np.ndarray]


def _rows(plane: Plane, y0: int, y1: int) -> np.ndarray | int:
    """Lines ``y0..y1-1`` of a plane (a table plane looked up), or its one byte."""
    if isinstance(plane, tuple):
        import cv2

        return cv2.LUT(plane[0][y0:y1], plane[1])
    return plane if isinstance(plane, int) else plane[y0:y1]


def _attribute(name: str, kind: str, payload: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(payload)) + payload


def header_bytes(width: int, height: int, compression: str,
                 extra: dict[str, int | str | Fraction | tuple[float, ...]]) -> bytes:
    """The magic number, version and header of a half RGBA scanline file (no offset table).

    ``extra`` holds further attributes: an ``int`` (``int``), a ``str``
    (``string``), a `Fraction` (``rational``) or 8 floats (``chromaticities``).
    """
    chlist = b"".join(c.encode() + b"\0" + struct.pack("<iB3xii", _HALF, 0, 1, 1)
                      for c in CHANNELS) + b"\0"
    box = struct.pack("<4i", 0, 0, width - 1, height - 1)
    attrs = {
        "channels": ("chlist", chlist),
        "compression": ("compression", bytes([COMPRESSION_ID[compression]])),
        "dataWindow": ("box2i", box),
        "displayWindow": ("box2i", box),
        "lineOrder": ("lineOrder", b"\0"),  # increasing y
        "pixelAspectRatio": ("float", struct.pack("<f", 1.0)),
        "screenWindowCenter": ("v2f", struct.pack("<2f", 0.0, 0.0)),
        "screenWindowWidth": ("float", struct.pack("<f", 1.0)),
    }
    for name, value in extra.items():
        if isinstance(value, bool) or not isinstance(value, int | str | Fraction | tuple):
            raise TypeError(f"EXR attribute {name}: unsupported value {value!r}")
        if isinstance(value, int):
            attrs[name] = ("int", struct.pack("<i", value))
        elif isinstance(value, str):
            attrs[name] = ("string", value.encode())
        elif isinstance(value, Fraction):
            attrs[name] = ("rational", struct.pack("<iI", value.numerator, value.denominator))
        else:
            attrs[name] = ("chromaticities", struct.pack("<8f", *value))
    head = b"".join(_attribute(n, *attrs[n]) for n in sorted(attrs, key=str.encode))
    return b"\x76\x2f\x31\x01" + struct.pack("<i", 2) + head + b"\0"


def _deflate(data: memoryview | np.ndarray) -> bytes:
    from isal import isal_zlib  # imported here: only EXR output needs it

    return isal_zlib.compress(data, ZIP_LEVEL)


def _raw_lines(planes: Sequence[Plane], y0: int, y1: int, width: int) -> np.ndarray:
    """Lines ``y0..y1-1`` uncompressed, ``(lines, 8 * width)`` bytes: per line A, B, G, R as
    little-endian halves."""
    raw = np.empty((y1 - y0, 4, width, 2), dtype=np.uint8)
    for half in (0, 1):
        for k in range(4):
            raw[:, k, :, half] = _rows(planes[4 * half + k], y0, y1)
    return raw.reshape(y1 - y0, 8 * width)


def encode_planes(planes: Sequence[Plane], compression: str,
                  extra: dict[str, int | str | Fraction | tuple[float, ...]]) -> bytes:
    """A half RGBA EXR file from its eight byte planes (low A, B, G, R, then high A, B, G, R).

    ``compression`` is one of `LINES_PER_CHUNK`; ``extra``: see `header_bytes`.
    """
    shape = next(p[0].shape if isinstance(p, tuple) else p.shape
                 for p in planes if not isinstance(p, int))
    height, width = shape
    lines = LINES_PER_CHUNK[compression]
    n_chunks = -(-height // lines)
    line_bytes = 8 * width
    datas: list[bytes | memoryview]
    if compression == "none":
        datas = [line.data for line in _raw_lines(planes, 0, height, width)]
    else:
        # every chunk's bytes reordered (low bytes, then high bytes) in one buffer
        buf = np.empty(height * line_bytes, dtype=np.uint8)
        by_line = buf.reshape(height, line_bytes)
        # the whole chunks, then the last one's lines (none when the height is a multiple)
        full = height // lines * lines
        parts = [(buf[:full * line_bytes].reshape(full // lines, 2, lines, 4, width), 0, full),
                 (buf[full * line_bytes:].reshape(1, 2, height - full, 4, width), full, height)]
        for half in (0, 1):
            for k in range(4):
                p = planes[4 * half + k]
                if isinstance(p, tuple) and compression in _LOOKED_UP_PER_CHUNK:
                    import cv2

                    for y0 in range(0, height, lines):
                        y1 = min(height, y0 + lines)
                        dst = by_line[y0:y1].reshape(2, y1 - y0, 4, width)[half, :, k, :]
                        cv2.LUT(p[0][y0:y1], p[1], dst=dst)
                    continue
                for view, y0, y1 in parts:
                    rows = _rows(p, y0, y1)
                    view[:, half, :, k, :] = rows if isinstance(rows, int) else \
                        rows.reshape(view.shape[0], view.shape[2], width)
        # the predictor: each byte minus the one before, plus 128; a chunk's first byte as it is
        delta = np.empty_like(buf)
        np.subtract(buf[1:], buf[:-1], out=delta[1:])
        np.add(delta, 128, out=delta)
        starts = np.arange(n_chunks) * (lines * line_bytes)
        delta[starts] = buf[starts]
        datas = []
        for i, s in enumerate(starts):
            e = min(int(s) + lines * line_bytes, len(buf))
            packed = _deflate(delta[s:e])
            if len(packed) >= e - s:  # incompressible: stored as plain lines
                raw = _raw_lines(planes, i * lines, min(height, (i + 1) * lines), width)
                datas.append(raw.reshape(-1).data)
            else:
                datas.append(packed)
    head = header_bytes(width, height, compression, extra)
    offset = len(head) + 8 * n_chunks
    offsets = []
    for data in datas:
        offsets.append(offset)
        offset += 8 + len(data)
    out: list[bytes | memoryview] = [head, np.array(offsets, dtype="<u8").tobytes()]
    for i, data in enumerate(datas):
        out.append(struct.pack("<ii", i * lines, len(data)))
        out.append(data)
    return b"".join(out)


def half_planes(half: np.ndarray) -> list[np.ndarray]:
    """The eight byte planes of ``(h, w, 4)`` RGBA halves (low A, B, G, R, then high A, B, G, R)."""
    h, w = half.shape[:2]
    b = np.ascontiguousarray(half, dtype=np.float16).view(np.uint8).reshape(h, w, 8)
    # bytes of a pixel: R low, R high, G low, G high, B low, B high, A low, A high
    return [b[..., 6], b[..., 4], b[..., 2], b[..., 0], b[..., 7], b[..., 5], b[..., 3], b[..., 1]]


def srgb8_planes(rgba8: np.ndarray) -> list[Plane]:
    """The byte planes of a straight sRGB uint8 RGBA frame, linear and premultiplied, by table
    look-ups (`sakuga_render.raster.to_linear_premultiplied`'s tables): an opaque frame's
    colour per value (alpha is 1.0 everywhere), another frame's per (value, alpha) pair."""
    import cv2

    from ..raster import (ALPHA_HI, ALPHA_LO, LINEAR_HI, LINEAR_LO, partial_pixels,
                          premultiplied_bytes)

    rgba8 = np.ascontiguousarray(rgba8)
    r, g, b, a = cv2.split(rgba8)
    if cv2.minMaxLoc(a)[0] == 255:  # alpha 1.0 everywhere
        lo, hi = LINEAR_LO, LINEAR_HI
        return [int(ALPHA_LO[255]), (b, lo), (g, lo), (r, lo), int(ALPHA_HI[255]),
                (b, hi), (g, hi), (r, hi)]
    partial = partial_pixels(a)
    (blo, bhi), (glo, ghi), (rlo, rhi) = (premultiplied_bytes(c, a, partial) for c in (b, g, r))
    return [(a, ALPHA_LO), blo, glo, rlo, (a, ALPHA_HI), bhi, ghi, rhi]


def encode_half(half: np.ndarray, compression: str,
                extra: dict[str, int | str | Fraction | tuple[float, ...]]) -> bytes:
    """`encode_planes` of ``(h, w, 4)`` RGBA halves (scene-linear, premultiplied)."""
    return encode_planes(half_planes(half), compression, extra)


def encode_srgb8(rgba8: np.ndarray, compression: str,
                 extra: dict[str, int | str | Fraction | tuple[float, ...]]) -> bytes:
    """A straight sRGB uint8 RGBA frame as its linear premultiplied half EXR (see the module)."""
    return encode_planes(srgb8_planes(rgba8), compression, extra)
