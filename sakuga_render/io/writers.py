"""Frame writers: one class per image format, behind one interface (`FrameWriter`).

A writer turns one composited frame (straight-alpha sRGB uint8 RGBA) into
the bytes of its file, and re-targets those bytes to another frame number
for a held drawing's copies (a PNG copy is the same bytes; an EXR copy gets
its own ``sakuga:frame`` header value). The renderer writes the bytes
atomically under ``NAME.####.SUFFIX``; it knows nothing else of a format.

Adding an image format is one class here and one line in `WRITERS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import OutputError
from .images import EXR_COMPRESSIONS, PNG_ENCODERS, encode_exr, encode_png, exr_attributes, set_exr_frame

__all__ = ["FrameWriter", "WriterOptions", "PngWriter", "ExrWriter", "WRITERS", "make_writers"]


@dataclass(frozen=True)
class WriterOptions:
    """The output flags writers read (each writer takes what concerns it). No defaults: the
    caller passes every field (the command line's values)."""

    png_level: int
    exr_compression: str
    fps: int
    png_encoder: str


class FrameWriter(Protocol):
    """What the renderer needs of an image format."""

    @property
    def name(self) -> str:
        """The format's name as ``--format`` spells it (``png``)."""
        ...

    @property
    def suffix(self) -> str:
        """The file suffix without the dot (``png``)."""
        ...

    def encode(self, rgba8: np.ndarray, frame: int) -> bytes:
        """The file's bytes for frame number ``frame`` showing ``rgba8``."""
        ...

    def retarget(self, data: bytes, frame: int) -> bytes:
        """``data`` (from `encode`) as the file of frame ``frame`` showing the same drawing."""
        ...


@dataclass(frozen=True)
class PngWriter:
    """8-bit sRGB PNG with an ``sRGB`` chunk, straight alpha (deterministic: no timestamps).

    ``encoder`` is fpng (fast) or Pillow (zlib ``level`` 0-9): the same pixels, different bytes.
    """

    level: int
    encoder: str
    name: str = "png"
    suffix: str = "png"

    @classmethod
    def configure(cls, opts: WriterOptions) -> PngWriter:
        if not 0 <= opts.png_level <= 9:
            raise OutputError(f"--png-level {opts.png_level}: expected 0 (fastest) to 9 (smallest)")
        if opts.png_encoder not in PNG_ENCODERS:
            raise OutputError(f"--png-encoder: unknown '{opts.png_encoder}'; choose from "
                              f"{', '.join(PNG_ENCODERS)}")
        return cls(opts.png_level, opts.png_encoder)

    def encode(self, rgba8: np.ndarray, frame: int) -> bytes:
        return encode_png(rgba8, self.level, self.encoder)

    def retarget(self, data: bytes, frame: int) -> bytes:
        return data


@dataclass(frozen=True)
class ExrWriter:
    """Half-float OpenEXR: scene-linear Rec.709, premultiplied (the PNG's pixels, linearised).

    The frame number is in the ``sakuga:frame`` header attribute and the
    rate in ``FramesPerSecond``; there is no timestamp, so the bytes are
    deterministic.
    """

    compression: str
    fps: int
    name: str = "exr"
    suffix: str = "exr"

    @classmethod
    def configure(cls, opts: WriterOptions) -> ExrWriter:
        if opts.exr_compression not in EXR_COMPRESSIONS:
            raise OutputError(f"--exr-compression: unknown '{opts.exr_compression}'; choose from "
                              f"{', '.join(EXR_COMPRESSIONS)}")
        return cls(opts.exr_compression, opts.fps)

    def encode(self, rgba8: np.ndarray, frame: int) -> bytes:
        from . import exr

        if self.compression in exr.LINES_PER_CHUNK:  # linearised while laid out, no half copy
            return exr.encode_srgb8(rgba8, self.compression, exr_attributes(frame, self.fps))
        from ..raster import to_linear_premultiplied

        return encode_exr(to_linear_premultiplied(rgba8), frame=frame,
                          compression=self.compression, fps=self.fps)

    def retarget(self, data: bytes, frame: int) -> bytes:
        return set_exr_frame(data, frame)


#: Every image format by ``--format`` name.
WRITERS: dict[str, type[PngWriter] | type[ExrWriter]] = {"png": PngWriter, "exr": ExrWriter}


def make_writers(names: tuple[str, ...], opts: WriterOptions) -> tuple[FrameWriter, ...]:
    """The configured writers of ``names`` (from ``--format``); an unknown name is an error."""
    out: list[FrameWriter] = []
    for name in names:
        if name not in WRITERS:
            raise OutputError(f"--format: unknown format '{name}'; choose from {', '.join(WRITERS)}")
        out.append(WRITERS[name].configure(opts))
    return tuple(out)
