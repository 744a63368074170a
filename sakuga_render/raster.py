"""Part images in, one composited frame out.

Part images are decoded once per shot, converted to premultiplied RGBA
(Pillow mode ``RGBa``) and padded with transparent pixels, so a warped part's
own rectangle edge resamples to transparency (anti-aliased) and bilinear
filtering never mixes colour from fully transparent texels (no dark fringes).
Each part is warped only into its transformed bounding box and composited
"over" in draw order into a float32 premultiplied canvas (sRGB-encoded values,
as paint programs and cut-out tools composite).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from PIL import Image

from .errors import ImageError
from .pose import Pose
from .rig import Rig
from .transform import scale as scale_matrix
from .transform import translate

#: Transparent border added around every part image (px).
PAD_PX = 2


@dataclass(frozen=True)
class Source:
    """A decoded, premultiplied, padded drawing and the matrix from its pixels to the drawing's."""

    image: Image.Image  # mode "RGBa"
    to_drawing: np.ndarray  # padded/resized source px -> original drawing px


def _decode(path) -> Image.Image:
    try:
        with Image.open(path) as im:
            im.load()
            return im.convert("RGBA")
    except Exception as exc:
        raise ImageError(f"cannot decode the image ({type(exc).__name__}: {str(exc)[:80]}); "
                         "export it again as PNG", file=path) from None


def load_sources(rig: Rig, proxy_scale: float = 1.0) -> dict[str, tuple[Source, ...]]:
    """Decode every drawing of every part once, premultiplied and padded.

    With ``proxy_scale < 1`` the images are first reduced (Lanczos on
    premultiplied colour), so a proxy render is filtered rather than aliased.
    """
    sources: dict[str, tuple[Source, ...]] = {}
    cache: dict[str, Source] = {}
    for part in rig.parts:
        drawn = []
        for d in part.drawings:
            key = str(d.image)
            if key not in cache:
                im = _decode(d.image).convert("RGBa")
                w, h = im.size
                to_drawing = np.eye(3)
                if proxy_scale < 1.0:
                    nw, nh = max(1, round(w * proxy_scale)), max(1, round(h * proxy_scale))
                    im = im.resize((nw, nh), Image.LANCZOS)
                    to_drawing = scale_matrix(w / nw, h / nh)
                padded = Image.new("RGBa", (im.width + 2 * PAD_PX, im.height + 2 * PAD_PX))
                padded.paste(im, (PAD_PX, PAD_PX))
                cache[key] = Source(padded, to_drawing @ translate(-PAD_PX, -PAD_PX))
            drawn.append(cache[key])
        sources[part.name] = tuple(drawn)
    return sources


def background_premultiplied(rgba8: tuple[int, int, int, int]) -> np.ndarray:
    """The background colour as premultiplied float32 RGBA."""
    r, g, b, a = (c / 255.0 for c in rgba8)
    return np.array([r * a, g * a, b * a, a], dtype=np.float32)


def composite(pose: Pose, sources: dict[str, tuple[Source, ...]], size: tuple[int, int],
              background: tuple[int, int, int, int]) -> np.ndarray:
    """Composite a pose into a ``(height, width, 4)`` float32 premultiplied image in 0..1."""
    width, height = size
    canvas = np.empty((height, width, 4), dtype=np.float32)
    canvas[...] = background_premultiplied(background)
    for part in pose.parts:
        src = sources[part.name][part.drawing]
        m = part.matrix @ src.to_drawing  # source px -> canvas px
        sw, sh = src.image.size
        corners = np.array([[0, 0, 1], [sw, 0, 1], [0, sh, 1], [sw, sh, 1]], dtype=np.float64)
        pts = corners @ m.T
        x0 = max(0, math.floor(pts[:, 0].min()))
        y0 = max(0, math.floor(pts[:, 1].min()))
        x1 = min(width, math.ceil(pts[:, 0].max()))
        y1 = min(height, math.ceil(pts[:, 1].max()))
        if x1 <= x0 or y1 <= y0:
            continue
        try:
            inv = np.linalg.inv(m) @ translate(x0, y0)
        except np.linalg.LinAlgError:
            continue  # a part scaled to zero covers no pixel
        warped = src.image.transform((x1 - x0, y1 - y0), Image.AFFINE,
                                     tuple(inv[:2].ravel()), resample=Image.BILINEAR)
        layer = np.asarray(warped, dtype=np.float32)
        layer *= np.float32(part.opacity / 255.0)
        region = canvas[y0:y1, x0:x1]
        region *= 1.0 - layer[..., 3:4]
        region += layer
    np.clip(canvas, 0.0, 1.0, out=canvas)
    return canvas


def to_straight_rgba8(premultiplied: np.ndarray) -> np.ndarray:
    """Premultiplied float RGBA -> straight-alpha uint8 RGBA (what PNG stores)."""
    alpha = premultiplied[..., 3:4]
    with np.errstate(divide="ignore", invalid="ignore"):
        straight = np.where(alpha > 0, premultiplied[..., :3] / alpha, 0.0)
    out = np.empty(premultiplied.shape, dtype=np.uint8)
    out[..., :3] = np.rint(np.clip(straight, 0.0, 1.0) * 255.0)
    out[..., 3:] = np.rint(alpha * 255.0)
    return out


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The sRGB decoding transfer function (IEC 61966-2-1), on values in 0..1."""
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


_LINEAR_LUT = srgb_to_linear(np.arange(256, dtype=np.float32) / 255.0)


def to_linear_premultiplied(rgba8: np.ndarray) -> np.ndarray:
    """Straight sRGB uint8 RGBA -> scene-linear premultiplied float32 RGBA (what EXR stores).

    Computed from the PNG's own 8-bit values, so decoding the PNG to linear
    gives the EXR's pixels (to half-float precision).
    """
    out = np.empty(rgba8.shape, dtype=np.float32)
    alpha = rgba8[..., 3].astype(np.float32) / 255.0
    out[..., :3] = _LINEAR_LUT[rgba8[..., :3]] * alpha[..., None]
    out[..., 3] = alpha
    return out
