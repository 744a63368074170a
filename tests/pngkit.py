"""A raw PNG writer for tests: every colour type and bit depth, Adam7, and broken files.

Pillow writes only the PNGs it likes; the robustness tests need the others
(16-bit greyscale with a tRNS key, 2-bit palettes, interlaced data, an IDAT
stream that ends early, a chunk with a wrong CRC).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

#: channels per colour type, and the bit depths the PNG specification allows for it
CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
DEPTHS = {0: (1, 2, 4, 8, 16), 2: (8, 16), 3: (1, 2, 4, 8), 4: (8, 16), 6: (8, 16)}
ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2),
         (0, 1, 1, 2))


def chunk(kind: bytes, data: bytes, crc: int | None = None) -> bytes:
    """One chunk: length, type, data, CRC (``crc`` overrides the right one)."""
    crc = zlib.crc32(kind + data) & 0xFFFFFFFF if crc is None else crc
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def _rows(samples: np.ndarray, depth: int) -> bytes:
    """Filter-type-0 scanlines of a ``(h, w, channels)`` sample array."""
    h = samples.shape[0]
    flat = samples.reshape(h, -1)
    out = bytearray()
    for y in range(h):
        out.append(0)
        if depth == 16:
            out += flat[y].astype(">u2").tobytes()
        elif depth == 8:
            out += flat[y].astype(np.uint8).tobytes()
        else:
            bits = np.unpackbits(flat[y].astype(np.uint8)[:, None], axis=1)[:, 8 - depth:]
            out += np.packbits(bits.ravel()).tobytes()
    return bytes(out)


def pixel_data(samples: np.ndarray, depth: int, interlace: bool = False) -> bytes:
    """The uncompressed IDAT stream of ``samples`` (``(h, w, channels)`` integers)."""
    if not interlace:
        return _rows(samples, depth)
    out = b""
    for x0, y0, dx, dy in ADAM7:
        sub = samples[y0::dy, x0::dx]
        if sub.size:
            out += _rows(sub, depth)
    return out


def png_bytes(samples, depth: int, colour_type: int, *, interlace: bool = False,
              palette: list[tuple[int, int, int]] | None = None, trns: bytes | None = None,
              data: bytes | None = None) -> bytes:
    """A PNG file of ``samples`` (``(h, w, channels)``); ``data`` replaces the IDAT stream."""
    samples = np.asarray(samples)
    if samples.ndim == 2:
        samples = samples[..., None]
    h, w = samples.shape[:2]
    out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth,
                                                             colour_type, 0, 0, int(interlace)))
    if colour_type == 3:
        pal = palette or [(i * 37 % 256, i * 91 % 256, i * 53 % 256) for i in range(2 ** depth)]
        out += chunk(b"PLTE", b"".join(bytes(c) for c in pal))
    if trns is not None:
        out += chunk(b"tRNS", trns)
    stream = pixel_data(samples, depth, interlace) if data is None else data
    return out + chunk(b"IDAT", zlib.compress(stream)) + chunk(b"IEND", b"")


def chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    """``(type, data)`` of every chunk of a well-formed PNG file."""
    pos, out = 8, []
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        out.append((kind, data[pos + 8:pos + 8 + length]))
        pos += 12 + length
    return out


def assemble(parts: list[tuple[bytes, bytes]]) -> bytes:
    return b"\x89PNG\r\n\x1a\n" + b"".join(chunk(k, d) for k, d in parts)


def expected_rgba(samples, depth: int, colour_type: int, *,
                  palette: list[tuple[int, int, int]] | None = None,
                  trns: bytes | None = None) -> np.ndarray:
    """What a correct decoder gives for a PNG of ``samples``: straight 8-bit RGBA.

    Greyscale of 1, 2 or 4 bits scales exactly (``v * 255 / (2**d - 1)``), 16-bit greyscale
    rounds (``round(v * 255 / 65535)``), 16-bit colour keeps the high byte (Pillow's
    reduction); a tRNS key is compared with the samples before any scaling.
    """
    s = np.asarray(samples).astype(np.int64)
    if s.ndim == 2:
        s = s[..., None]
    h, w = s.shape[:2]
    out = np.zeros((h, w, 4), np.int64)
    out[..., 3] = 255
    if colour_type == 3:
        pal = np.array(palette or [(i * 37 % 256, i * 91 % 256, i * 53 % 256)
                                   for i in range(2 ** depth)])
        out[..., :3] = pal[s[..., 0]]
        if trns is not None:
            alphas = np.full(len(pal), 255)
            alphas[:len(trns)] = list(trns)
            out[..., 3] = alphas[s[..., 0]]
        return out.astype(np.uint8)
    if depth == 16:
        scaled = (s * 255 + 32767) // 65535 if colour_type in (0,) else s >> 8
    else:
        scaled = s * 255 // (2 ** depth - 1)
    if colour_type in (0, 4):
        out[..., :3] = scaled[..., :1]
        if colour_type == 4:
            out[..., 3] = scaled[..., 1]
    else:
        out[..., :3] = scaled[..., :3]
        if colour_type == 6:
            out[..., 3] = scaled[..., 3]
    if trns is not None and colour_type in (0, 2):
        key = np.frombuffer(trns, ">u2").astype(np.int64)
        out[np.all(s == key, axis=-1), 3] = 0
    return out.astype(np.uint8)
