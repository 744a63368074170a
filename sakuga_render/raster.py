"""Part images in, one composited frame out.

Part images are decoded once per shot, converted to premultiplied RGBA
(Pillow mode ``RGBa``) and padded with transparent pixels, so a warped part's
own rectangle edge resamples to transparency (anti-aliased) and bilinear
filtering never mixes colour from fully transparent texels (no dark fringes).
Each part is warped only into its transformed bounding box and composited
"over" in draw order in sRGB-encoded 8-bit values, as paint programs and
cut-out tools composite.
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
    """The drawing's pixels as straight RGBA, decoded as the rig's loader checked them."""
    from .io.part_images import ImageTooLarge, UnreadableImage, decode_rgba
    from .rig import MAX_IMAGE_PIXELS

    try:
        return decode_rgba(path, MAX_IMAGE_PIXELS)
    except ImageTooLarge:
        raise ImageError(f"the image is over the limit of {MAX_IMAGE_PIXELS} pixels; scale it "
                         "down", file=path) from None
    except UnreadableImage as exc:
        raise ImageError(f"cannot decode the image ({exc}); export it again as PNG",
                         file=path) from None


#: Every part's prepared drawings: part (or slot) name -> one `Source` per drawing.
Sources = dict[str, tuple[Source, ...]]


def prepare_source(image: Image.Image, size: tuple[int, int] | None = None,
                   to_drawing: np.ndarray | None = None) -> Source:
    """Prepare one drawing for `composite`: premultiplied, reduced if asked, padded.

    This is the one source preparation every rig uses. ``image`` is any
    Pillow image (converted to premultiplied ``RGBa``); ``size``, if it
    differs from the image's, reduces it first (Lanczos on premultiplied
    colour, so a proxy is filtered rather than aliased); ``to_drawing`` maps
    the image's pixels to the drawing's (identity by default; a Spine region
    passes its trim offset). The `PAD_PX` transparent border makes a warped
    part's own edge resample to transparency.
    """
    im = image if image.mode == "RGBa" else image.convert("RGBA").convert("RGBa")
    m = np.eye(3) if to_drawing is None else to_drawing
    w, h = im.size
    if size is not None and size != (w, h):
        nw, nh = size
        im = im.resize((nw, nh), Image.Resampling.LANCZOS)
        m = m @ scale_matrix(w / nw, h / nh)
    padded = Image.new("RGBa", (im.width + 2 * PAD_PX, im.height + 2 * PAD_PX))
    padded.paste(im, (PAD_PX, PAD_PX))
    return Source(padded, m @ translate(-PAD_PX, -PAD_PX))


def load_sources(rig: Rig, proxy_scale: float = 1.0) -> Sources:
    """Decode every drawing of every part of ``rig`` once and prepare it (`prepare_source`).

    With ``proxy_scale < 1`` the images are first reduced by that factor.
    """
    sources: Sources = {}
    cache: dict[str, Source] = {}
    for part in rig.parts:
        drawn = []
        for d in part.drawings:
            key = str(d.image)
            if key not in cache:
                im = _decode(d.image)
                w, h = im.size
                size = None
                if proxy_scale < 1.0:
                    size = (max(1, round(w * proxy_scale)), max(1, round(h * proxy_scale)))
                cache[key] = prepare_source(im, size)
            drawn.append(cache[key])
        sources[part.name] = tuple(drawn)
    return sources


def composite(pose: Pose, sources: Sources, size: tuple[int, int],
              background: tuple[int, int, int, int]) -> np.ndarray:
    """Composite a pose into a ``(height, width, 4)`` straight-alpha uint8 sRGB image.

    Each part is warped (bilinear, on premultiplied colour) into its own
    bounding box only, un-premultiplied, and composited "over" the canvas with
    Pillow's ``alpha_composite``; no full-canvas temporary is made per part.
    """
    width, height = size
    canvas = Image.new("RGBA", (width, height), tuple(background))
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
        warped = src.image.transform((x1 - x0, y1 - y0), Image.Transform.AFFINE,
                                     tuple(inv[:2].ravel()), resample=Image.Resampling.BILINEAR)
        factors = (*(t * part.opacity for t in part.tint), part.opacity)
        if any(f != 1.0 for f in factors):  # premultiplied: colour bands carry the opacity too
            warped = warped.point([round(v * f) for f in factors for v in range(256)])
        if part.blend == "normal":
            canvas.alpha_composite(warped.convert("RGBA"), (x0, y0))
        else:
            _blend_into(canvas, warped, (x0, y0), part.blend)
    return np.asarray(canvas)


def _blend_into(canvas: Image.Image, layer: Image.Image, at: tuple[int, int], mode: str) -> None:
    """Composite a premultiplied layer with a non-"over" blend mode (Spine's PMA equations)."""
    x0, y0 = at
    box = (x0, y0, x0 + layer.width, y0 + layer.height)
    dst = np.asarray(canvas.crop(box), dtype=np.float32) / 255.0
    src = np.asarray(layer, dtype=np.float32) / 255.0
    d_rgb = dst[..., :3] * dst[..., 3:4]  # to premultiplied
    s_rgb, s_a, d_a = src[..., :3], src[..., 3:4], dst[..., 3:4]
    if mode == "additive":  # (ONE, ONE) on colour; alpha unchanged
        rgb, a = s_rgb + d_rgb, d_a
    elif mode == "multiply":  # (DST_COLOR, ONE_MINUS_SRC_ALPHA)
        rgb, a = s_rgb * d_rgb + d_rgb * (1 - s_a), s_a + d_a * (1 - s_a)
    elif mode == "screen":  # (ONE, ONE_MINUS_SRC_COLOR)
        rgb, a = s_rgb + d_rgb * (1 - s_rgb), s_a + d_a * (1 - s_a)
    else:
        raise ValueError(f"unknown blend mode {mode!r}")
    a = np.clip(a, 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        straight = np.where(a > 0, np.clip(rgb, 0.0, None) / a, 0.0)
    out = np.empty(dst.shape, dtype=np.uint8)
    out[..., :3] = np.rint(np.clip(straight, 0.0, 1.0) * 255.0)
    out[..., 3:] = np.rint(a * 255.0)
    canvas.paste(Image.fromarray(out, "RGBA"), box)


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The sRGB decoding transfer function (IEC 61966-2-1), on values in 0..1."""
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


_LINEAR_LUT = srgb_to_linear(np.arange(256, dtype=np.float32) / 255.0)
_LINEAR_LUT[255] = 1.0  # exactly white
_LINEAR_LUT16 = _LINEAR_LUT.astype(np.float16)
_ALPHA_LUT16 = (np.arange(256, dtype=np.float32) / 255.0).astype(np.float16)


def to_linear_premultiplied(rgba8: np.ndarray) -> np.ndarray:
    """Straight sRGB uint8 RGBA -> scene-linear premultiplied RGBA as float16 (what EXR stores).

    Computed from the PNG's own 8-bit values, so decoding the PNG to linear
    gives the EXR's pixels (to half-float precision).
    """
    alpha = rgba8[..., 3]
    if alpha.min() == 255:  # opaque: two table look-ups, no arithmetic
        out = np.take(_LINEAR_LUT16, rgba8)
        out[..., 3] = 1.0
        return out
    out32 = np.take(_LINEAR_LUT, rgba8)
    out32[..., 3] = alpha * np.float32(1 / 255)
    out32[..., :3] *= out32[..., 3:4]
    return out32.astype(np.float16)
