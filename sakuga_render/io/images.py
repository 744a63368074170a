"""Frame writers: PNG (8-bit sRGB, straight alpha) and OpenEXR (half, linear, premultiplied).

Frames of a sequence are named ``<name>.####.<ext>`` so ffmpeg, oiiotool and
review players read them as one clip.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import OutputError
from .atomic import atomic_path

FORMATS = ("png", "exr")
EXR_COMPRESSIONS = ("zip", "none", "piz", "dwaa")
#: OpenEXR colour-space tag of the linear data (Color Interop Forum id, read by OIIO 3)
EXR_COLORSPACE = "lin_rec709_scene"


def frame_path(folder: str | Path, name: str, frame: int, ext: str) -> Path:
    """``folder/name.0012.ext``: four digits, more when the frame number needs them."""
    return Path(folder) / f"{name}.{frame:04d}.{ext}"


def encode_png(rgba8: np.ndarray, compress_level: int = 1) -> bytes:
    """Encode straight-alpha sRGB uint8 RGBA as PNG bytes (deterministic: no timestamps)."""
    buf = io.BytesIO()
    Image.fromarray(rgba8, "RGBA").save(buf, format="PNG", compress_level=compress_level)
    return buf.getvalue()


def write_exr(path: str | Path, linear_premultiplied: np.ndarray, *, frame: int | None = None,
              compression: str = "zip", fps: int = 24, durable: bool = True) -> None:
    """Write scene-linear premultiplied RGBA (float16 or float32) as a half-float OpenEXR.

    The file is written atomically (temporary name, then rename; ``durable``: synced to the
    disk, see `sakuga_render.io.atomic`).
    """
    import OpenImageIO as oiio  # imported here: loading it is slow and only EXR needs it

    h, w, _ = linear_premultiplied.shape
    spec = oiio.ImageSpec(w, h, 4, "half")
    spec.channelnames = ("R", "G", "B", "A")
    spec.alpha_channel = 3
    spec.attribute("compression", compression)
    spec.attribute("oiio:ColorSpace", EXR_COLORSPACE)
    spec.attribute("FramesPerSecond", oiio.TypeDesc("rational"), (fps, 1))
    spec.attribute("DateTime", "")  # no timestamp: same inputs, same bytes
    if frame is not None:
        spec.attribute("sakuga:frame", int(frame))
    with atomic_path(path, durable=durable) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise OutputError(f"OpenImageIO cannot create an EXR writer ({oiio.geterror()})",
                              file=path)
        pixels = linear_premultiplied
        if pixels.dtype not in (np.float16, np.float32):
            pixels = pixels.astype(np.float32)
        ok = out.open(str(tmp), spec) and out.write_image(np.ascontiguousarray(pixels))
        err = out.geterror()
        out.close()
        if not ok:
            raise OSError(0, err or "OpenEXR write failed")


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
