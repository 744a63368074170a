"""Decoding part images completely, into straight-alpha 8-bit RGBA, or refusing them.

Loaders call `decode_rgba` while they check their inputs (before any output
exists) and the renderer calls it again in its workers; the decode is the
same function both times, so an image that passed the checks decodes in the
workers too. What it guarantees:

- the whole file is read: every PNG chunk's CRC is checked, and the
  compressed pixel data must inflate to exactly the rows the header
  announces (Pillow silently fills a short ``IDAT`` with black);
- the size is checked against a pixel limit *before* any pixel is decoded
  (a decompression bomb costs nothing; Pillow's own bomb warning, which
  starts above that limit, never reaches stderr);
- every mode a PNG can hold converts exactly: 16-bit greyscale (``I;16``,
  which Pillow's ``convert`` clips to white) is scaled to 8 bits with
  rounding and keeps its ``tRNS`` transparent grey; 16-bit colour is
  reduced by Pillow (to the high byte); 1/2/4-bit greyscale keeps its
  ``tRNS`` grey (Pillow compares it unscaled); floating-point and 32-bit integer pixels (TIFF) and a
  16-bit colour key that cannot be matched after the reduction are refused.

A loader that decodes an image only to check it passes ``keep=True``: the
decoded image is then kept (up to `KEEP_PIXELS` in all) and handed to the next
decode of the same, unchanged file (the renderer's preparation in the same
process) instead of decoding the file again.

No warning reaches stderr: Pillow's warnings (palette transparency, EXIF)
are silenced inside the decode.
"""

from __future__ import annotations

import re
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
from PIL import Image

from .errors import ImageError


class UnreadableImage(Exception):
    """The file is not a complete, decodable image; ``str()`` says why (no file name)."""


class ImageTooLarge(Exception):
    """The image has more pixels than allowed; ``size`` is ``(width, height)``, or None when
    Pillow refused to even open it (over twice its own decompression-bomb limit)."""

    def __init__(self, size: tuple[int, int] | None):
        super().__init__("too large")
        self.size = size


def refusal(path: str | Path, exc: ImageTooLarge | UnreadableImage, max_pixels: int
            ) -> ImageError:
    """The one-line error that refuses an image `decode_rgba` could not take (the renderer's)."""
    if isinstance(exc, ImageTooLarge):
        return ImageError(f"the image is over the limit of {max_pixels} pixels; scale it down",
                          file=path)
    return ImageError(f"cannot decode the image ({exc}); export it again as PNG", file=path)


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
_ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2),
          (0, 1, 1, 2))
_SIXTEEN_BIT = ("I;16", "I;16B", "I;16L", "I;16N")


def png_data_size(width: int, height: int, depth: int, colour_type: int, interlace: int) -> int:
    """Bytes the inflated ``IDAT`` stream of a PNG must hold (filter bytes included)."""
    bits = depth * _PNG_CHANNELS[colour_type]

    def rows(w: int, h: int) -> int:
        return 0 if w == 0 or h == 0 else h * ((w * bits + 7) // 8 + 1)

    if not interlace:
        return rows(width, height)
    return sum(rows(max(0, -(-(width - x0) // dx)), max(0, -(-(height - y0) // dy)))
               for x0, y0, dx, dy in _ADAM7)


def check_png_data(path: Path) -> None:
    """Raise `UnreadableImage` unless the PNG's pixel data inflates to exactly its rows.

    Streams the ``IDAT`` chunks through zlib, counting (never holding) the
    output, so memory stays small for any image.
    """
    with open(path, "rb") as fh:
        if fh.read(8) != _PNG_SIGNATURE:
            return  # not a PNG: Pillow checks the other formats
        header = None
        inflate = zlib.decompressobj()
        produced = 0
        expected = None
        while True:
            head = fh.read(8)
            if len(head) < 8:
                raise UnreadableImage("the file ends before its IEND chunk")
            length, kind = struct.unpack(">I4s", head)
            if kind == b"IHDR":
                data = fh.read(length)
                if len(data) < 13:
                    raise UnreadableImage("the IHDR chunk is too short")
                w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", data[:13])
                if ctype not in _PNG_CHANNELS:
                    raise UnreadableImage(f"unknown PNG colour type {ctype}")
                header = (w, h)
                expected = png_data_size(w, h, depth, ctype, interlace)
            elif kind == b"IDAT":
                if expected is None:
                    raise UnreadableImage("pixel data (IDAT) before the header (IHDR)")
                left = length
                while left > 0:
                    piece = fh.read(min(left, 1 << 20))
                    if not piece:
                        raise UnreadableImage("the file ends inside its pixel data")
                    left -= len(piece)
                    while piece and produced <= expected:
                        out = inflate.decompress(piece, expected + 1 - produced)
                        produced += len(out)
                        piece = inflate.unconsumed_tail
                        if not out:
                            break
            elif kind == b"IEND":
                break
            else:
                fh.seek(length, 1)
            fh.seek(4, 1)  # the CRC (checked by Pillow's verify)
        if header is None or expected is None:
            raise UnreadableImage("no IHDR chunk")
        if produced < expected:
            raise UnreadableImage(f"the pixel data ends early, {produced} of {expected} bytes")


def _sixteen_bit_grey(im: Image.Image) -> Image.Image:
    """16-bit greyscale to RGBA: ``round(v * 255 / 65535)``; the ``tRNS`` grey is transparent."""
    v = np.asarray(im).astype(np.uint32)
    grey = ((v * 255 + 32767) // 65535).astype(np.uint8)
    alpha = np.full(grey.shape, 255, np.uint8)
    key = im.info.get("transparency")
    if isinstance(key, int):
        alpha[v == key] = 0
    rgba = np.stack([grey, grey, grey, alpha], axis=-1)
    return Image.fromarray(np.ascontiguousarray(rgba), "RGBA")


def _low_bit_grey(im: Image.Image, depth: int, key: int) -> Image.Image:
    """1/2/4-bit greyscale with a tRNS grey: Pillow scales the pixels to 8 bits but compares
    them with the unscaled key; compare with the key scaled the same way."""
    grey = np.asarray(im)
    alpha = np.where(grey == key * 255 // (2 ** depth - 1), 0, 255).astype(np.uint8)
    rgba = np.stack([grey, grey, grey, alpha], axis=-1)
    return Image.fromarray(np.ascontiguousarray(rgba), "RGBA")


#: Files this process decoded successfully, with the (size, mtime, inode) they had then.
_DECODED: dict[str, tuple[int, int, int]] = {}


def _stamp(path: Path) -> tuple[int, int, int]:
    st = path.stat()
    return st.st_size, st.st_mtime_ns, st.st_ino


def ensure_decodes(path: str | Path, max_pixels: int) -> None:
    """Prove that ``path`` decodes: at no cost when this process already decoded it (and the
    file is unchanged since), else by decoding it. Raises like `decode_rgba`."""
    path = Path(path)
    try:
        if _DECODED.get(str(path)) == _stamp(path):
            return
    except OSError:
        pass
    decode_rgba(path, max_pixels)


#: Images decoded with ``keep=True``, each with its file's stamp, for the next decode of it.
_KEPT: dict[str, tuple[tuple[int, int, int], Image.Image]] = {}
#: The most pixels `_KEPT` holds (128 MB of RGBA); a further image is decoded again when asked.
KEEP_PIXELS = 32 * 1024 * 1024


def decode_rgba(path: str | Path, max_pixels: int, keep: bool = False) -> Image.Image:
    """Decode the whole image at ``path`` into straight-alpha 8-bit ``RGBA``.

    ``keep=True`` (for a caller that only reads the image) keeps the result
    for the next call on the same unchanged file, which returns it instead of
    decoding again (the image is then that caller's). Raises `ImageTooLarge` (checked before decoding) or
    `UnreadableImage`.
    """
    path = Path(path)
    stamp = _stamp(path) if path.exists() else None
    kept = _KEPT.pop(str(path), None)
    if kept is not None and stamp is not None and kept[0] == stamp:
        if keep:
            _KEPT[str(path)] = kept
        return kept[1]
    image = _decode_rgba(path, max_pixels)
    if stamp is not None:
        _DECODED[str(path)] = stamp
        held = sum(im.width * im.height for _, im in _KEPT.values())
        if keep and held + image.width * image.height <= KEEP_PIXELS:
            _KEPT[str(path)] = (stamp, image)
    return image


def _decode_rgba(path: Path, max_pixels: int) -> Image.Image:
    try:
        with warnings.catch_warnings():
            # Pillow's own decompression-bomb warning starts above our limit, so the size
            # check below refuses every image it would warn about
            warnings.simplefilter("ignore")
            with Image.open(path) as im:
                w, h = im.size
                if w * h > max_pixels:
                    raise ImageTooLarge((w, h))
                im.verify()  # every chunk's CRC
            check_png_data(path)
            with Image.open(path) as im:
                rawmode = im.tile[0].args if im.tile else None
                im.load()
                if im.mode in _SIXTEEN_BIT:
                    return _sixteen_bit_grey(im)
                if im.mode in ("I", "F"):
                    kind = "floating-point" if im.mode == "F" else "32-bit integer"
                    raise UnreadableImage(f"{kind} pixels (mode {im.mode}) are not supported; "
                                          "save it as an 8- or 16-bit image")
                key = im.info.get("transparency")
                low = re.fullmatch(r"L;([124])", rawmode) if isinstance(rawmode, str) else None
                if im.mode == "L" and low and isinstance(key, int):
                    return _low_bit_grey(im, int(low.group(1)), key)
                if (im.mode == "RGB" and isinstance(rawmode, str) and "16" in rawmode
                        and key is not None):
                    raise UnreadableImage("its 16-bit tRNS colour key cannot be matched after the "
                                          "reduction to 8 bits; save it with an alpha channel")
                return im.convert("RGBA")
    except (ImageTooLarge, UnreadableImage):
        raise
    except Image.DecompressionBombError:
        raise ImageTooLarge(None) from None
    except Exception as exc:  # Pillow raises many types for broken files
        raise UnreadableImage(f"{type(exc).__name__}: {str(exc)[:80]}") from None

