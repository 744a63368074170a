"""Frame writers: PNG (8-bit sRGB, straight alpha) and OpenEXR (half, linear, premultiplied).

Frames of a sequence are named ``<name>.####.<ext>`` so ffmpeg, oiiotool and
review players read them as one clip.

PNG is encoded by fpng (a fast single-pass deflate; the default) or by Pillow
(zlib at ``--png-level``; today's files before fpng). Both decode to the same
pixels; the bytes differ between the encoders (fpng's files are also about
8 % smaller than Pillow level 1's). Either way an ``sRGB`` chunk (rendering
intent perceptual) follows the header, so colour-managed programs read the
values as sRGB instead of guessing.

OpenEXR is written to memory, then in one atomic file write: ``zip`` (the
default), ``zips`` and ``none`` by `sakuga_render.io.exr` (this package's
own writer of the file layout, with ISA-L's deflate), the other compressions by
OpenEXR's own Python bindings; either way half RGBA, scene-linear Rec.709 primaries with a D65 white,
premultiplied; the header holds ``colorInteropID = "lin_rec709_scene"`` (read
by OpenImageIO 3 as ``oiio:ColorSpace``), ``chromaticities`` (Rec.709/D65, for
programs that only read that), ``FramesPerSecond`` and ``sakuga:frame``.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from fractions import Fraction
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import OutputError
from .atomic import write_bytes

#: PNG encoders: fpng (fast, the default) and Pillow (zlib at a chosen level)
PNG_ENCODERS = ("fpng", "pillow")
EXR_COMPRESSIONS = ("zip", "none", "rle", "zips", "piz", "dwaa")
#: OpenEXR colour-space tag of the linear data (Color Interop Forum id, read by OIIO 3)
EXR_COLORSPACE = "lin_rec709_scene"
#: Rec.709 primaries and D65 white (x, y): red, green, blue, white, as EXR's ``chromaticities``
REC709_CHROMATICITIES = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IHDR_END = 8 + 8 + 13 + 4  # signature, IHDR length+type, IHDR data, CRC


def frame_path(folder: str | Path, name: str, frame: int, ext: str) -> Path:
    """``folder/name.0012.ext``: four digits, more when the frame number needs them."""
    return Path(folder) / f"{name}.{frame:04d}.{ext}"


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


#: ``sRGB`` chunk, rendering intent 0 (perceptual)
SRGB_CHUNK = _png_chunk(b"sRGB", b"\x00")


def add_srgb_chunk(png: bytes) -> bytes:
    """Insert an ``sRGB`` chunk right after the IHDR chunk of PNG bytes (before any IDAT)."""
    if png[:8] != _PNG_SIGNATURE or png[12:16] != b"IHDR":
        raise ValueError("not a PNG starting with its IHDR chunk")
    return png[:_IHDR_END] + SRGB_CHUNK + png[_IHDR_END:]


def encode_png(rgba8: np.ndarray, compress_level: int = 1, encoder: str = "fpng") -> bytes:
    """Encode straight-alpha sRGB uint8 RGBA (or opaque RGB) as PNG bytes with an ``sRGB`` chunk.

    ``encoder`` is ``"fpng"`` (fast; ``compress_level`` is not used) or
    ``"pillow"`` (zlib at ``compress_level`` 0-9). Deterministic: no timestamps.
    """
    if encoder == "fpng":
        import fpng  # imported here: only PNG output needs it

        png = fpng.from_ndarray(np.ascontiguousarray(rgba8))
    elif encoder == "pillow":
        buf = io.BytesIO()
        Image.fromarray(rgba8, "RGBA" if rgba8.shape[2] == 4 else "RGB").save(
            buf, format="PNG", compress_level=compress_level)
        png = buf.getvalue()
    else:
        raise ValueError(f"unknown PNG encoder {encoder!r}; choose from {', '.join(PNG_ENCODERS)}")
    return add_srgb_chunk(png)


def exr_attributes(frame: int | None = None, fps: int = 24) -> dict:
    """The header attributes of every EXR this package writes, besides the image's own."""
    attrs: dict = {"colorInteropID": EXR_COLORSPACE, "chromaticities": REC709_CHROMATICITIES,
                   "FramesPerSecond": Fraction(int(fps), 1)}
    if frame is not None:
        attrs["sakuga:frame"] = int(frame)
    return attrs


def encode_exr(linear_premultiplied: np.ndarray, *, frame: int | None = None,
               compression: str = "zip", fps: int = 24) -> bytes:
    """Scene-linear premultiplied RGBA (float16 or float32) as half-float OpenEXR file bytes.

    ``zip``, ``zips`` and ``none`` are written by `sakuga_render.io.exr`, the
    others by OpenEXR's bindings (single-threaded: a render runs one process
    per core). Deterministic: the header holds no timestamp.
    """
    from . import exr

    pixels = linear_premultiplied
    if pixels.dtype != np.float16:
        pixels = pixels.astype(np.float16)
    if compression in exr.LINES_PER_CHUNK:
        return exr.encode_half(pixels, compression, exr_attributes(frame, fps))
    import OpenEXR  # imported here: only these compressions need it

    header = {"compression": _EXR_COMPRESSION_ENUM[compression](OpenEXR),
              "type": OpenEXR.scanlineimage, **exr_attributes(frame, fps)}
    out = OpenEXR.File(header, {"RGBA": np.ascontiguousarray(pixels)}, num_threads=0)
    buf = io.BytesIO()
    out.write(buf)
    return buf.getvalue()


_EXR_COMPRESSION_ENUM = {
    "zip": lambda m: m.ZIP_COMPRESSION, "none": lambda m: m.NO_COMPRESSION,
    "rle": lambda m: m.RLE_COMPRESSION, "zips": lambda m: m.ZIPS_COMPRESSION,
    "piz": lambda m: m.PIZ_COMPRESSION, "dwaa": lambda m: m.DWAA_COMPRESSION,
}


def write_exr(path: str | Path, linear_premultiplied: np.ndarray, *, frame: int | None = None,
              compression: str = "zip", fps: int = 24, durable: bool = True) -> bytes:
    """Write `encode_exr`'s bytes to ``path`` atomically (temporary name, then rename;
    ``durable``: synced to the disk, see `sakuga_render.io.atomic`); return them."""
    data = encode_exr(linear_premultiplied, frame=frame, compression=compression, fps=fps)
    write_bytes(path, data, durable=durable)
    return data


_FRAME_ATTR = b"sakuga:frame\0int\0\x04\0\0\0"


def set_exr_frame(data: bytes, frame: int) -> bytes:
    """Return EXR file bytes with the ``sakuga:frame`` header attribute set to ``frame``.

    A held drawing's EXR frames share their pixel data; only this 4-byte
    header value differs, so it is patched in place (OpenEXR has no header
    checksum) instead of encoding the pixels again.
    """
    at = data.find(_FRAME_ATTR)
    if at < 0:
        raise ValueError("no sakuga:frame attribute in this EXR header")
    at += len(_FRAME_ATTR)
    return data[:at] + int(frame).to_bytes(4, "little", signed=True) + data[at + 4:]


def ensure_output_folder(folder: str | Path) -> Path:
    """Create ``folder`` if needed and check it is writable; raise `OutputError` if not."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError("exists and is not a folder; choose another --out", file=folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder: {exc.strerror}; choose another "
                          "--out", file=folder) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError("the output folder is not writable; choose another --out or fix its "
                          "permissions", file=folder)
    return folder
