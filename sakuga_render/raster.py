"""Part images in, one composited frame out.

Part images are decoded once per shot, converted to premultiplied RGBA
(Pillow mode ``RGBa``) and padded with transparent pixels, so a warped part's
own rectangle edge resamples to transparency (anti-aliased) and bilinear
filtering never mixes colour from fully transparent texels (no dark fringes).
Each part is warped (OpenCV ``warpAffine``, bilinear, on premultiplied
colour) only into its transformed bounding box and composited "over" in draw
order onto a premultiplied canvas, in sRGB-encoded 8-bit values, as paint
programs and cut-out tools composite. The canvas is un-premultiplied once at
the end (not at all when the background is opaque, as the canvas then stays
opaque).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np
from PIL import Image

from .blend import blend_into
from .pose import PartPose, Pose
from .raster_mesh import clip_layer, dark_tint, mesh_layers, pixel_box
from .rig import Rig
from .transform import scale as scale_matrix
from .transform import translate

#: Transparent border added around every part image (px).
PAD_PX = 2

# OpenCV's warps index pixels by their centres, Pillow's and ours by their corners
_CENTRE = translate(0.5, 0.5)
_UNCENTRE = translate(-0.5, -0.5)


@dataclass(frozen=True)
class Source:
    """A decoded, premultiplied, padded drawing and the matrix from its pixels to the drawing's."""

    image: Image.Image  # mode "RGBa"
    to_drawing: np.ndarray  # padded/resized source px -> original drawing px

    @cached_property
    def pixels(self) -> np.ndarray:
        """The image as a ``(height, width, 4)`` premultiplied uint8 array (made once)."""
        return np.ascontiguousarray(np.asarray(self.image))


def _decode(path) -> Image.Image:
    """The drawing's pixels as straight RGBA, decoded as the rig's loader checked them."""
    from .part_images import ImageTooLarge, UnreadableImage, decode_rgba, refusal
    from .rig import MAX_IMAGE_PIXELS

    try:
        return decode_rgba(path, MAX_IMAGE_PIXELS)
    except (ImageTooLarge, UnreadableImage) as exc:
        raise refusal(path, exc, MAX_IMAGE_PIXELS) from None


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

    With ``proxy_scale < 1`` (it is at most 1) the images are first reduced by that factor.
    """
    sources: Sources = {}
    cache: dict[str, Source] = {}
    for part in rig.parts:
        drawn = []
        for d in part.drawings:
            key = str(d.image) if part.mask is None else f"{d.image}\0{part.mask}"
            if key not in cache:
                im = _decode(d.image)
                if part.mask is not None:  # a layer mask moves with its part: baked in once
                    im = masked(im, _decode(part.mask))
                w, h = im.size  # at scale 1 the size is the image's: prepare_source keeps it
                size = (max(1, round(w * proxy_scale)), max(1, round(h * proxy_scale)))
                cache[key] = prepare_source(im, size)
            drawn.append(cache[key])
        sources[part.name] = tuple(drawn)
    return sources


def masked(image: Image.Image, mask: Image.Image) -> Image.Image:
    """Straight RGBA ``image`` with its alpha scaled by the grey of ``mask`` (same size)."""
    from PIL import ImageChops

    r, g, b, a = image.convert("RGBA").split()
    return Image.merge("RGBA", (r, g, b, ImageChops.multiply(a, mask.convert("L"))))


def premultiplied_background(size: tuple[int, int], background: tuple[int, int, int, int]
                             ) -> np.ndarray:
    """A ``(height, width, 4)`` premultiplied uint8 canvas filled with ``background`` (straight)."""
    width, height = size
    r, g, b, a = (int(v) for v in background)
    pixel = np.array([*(round(c * a / 255) for c in (r, g, b)), a], dtype=np.uint8)
    canvas = np.empty((height, width, 4), dtype=np.uint8)
    canvas.view(np.uint32).fill(pixel.view(np.uint32)[0])  # one 32-bit fill, not a 4-byte broadcast
    return canvas


def warp_part(src: Source, matrix: np.ndarray, size: tuple[int, int]
              ) -> tuple[int, int, np.ndarray] | None:
    """Warp a source by ``matrix`` (drawing px -> canvas px) into its canvas bounding box.

    Returns ``(x0, y0, layer)``, ``layer`` a premultiplied uint8 ``(h, w, 4)``
    array whose top-left pixel is canvas pixel ``(x0, y0)``, or None when the
    part covers no canvas pixel. Bilinear, on premultiplied colour, with a
    transparent outside.
    """
    m = matrix @ src.to_drawing  # source px -> canvas px
    sh, sw = src.pixels.shape[:2]
    corners = np.array([[0, 0, 1], [sw, 0, 1], [0, sh, 1], [sw, sh, 1]], dtype=np.float64)
    box = pixel_box(corners @ m.T, size)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    try:
        inv = np.linalg.inv(m) @ translate(x0, y0)  # box px -> source px (corner convention)
    except np.linalg.LinAlgError:
        return None  # a part scaled to zero covers no pixel
    inv = _UNCENTRE @ inv @ _CENTRE
    import cv2  # here, not at module import: a render's parent process never needs it
    layer = cv2.warpAffine(src.pixels, inv[:2], (x1 - x0, y1 - y0),
                           flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
    return x0, y0, layer


def over(canvas: np.ndarray, layer: np.ndarray, x0: int, y0: int, blend: str = "normal") -> None:
    """Composite a premultiplied ``layer`` onto the premultiplied ``canvas`` at ``(x0, y0)``, in place.

    ``normal`` is Porter-Duff "over" (``dst = src + dst * (1 - src_alpha)``,
    8-bit, rounded); the other `sakuga_render.blend.BLEND_MODES` are drawn by
    `sakuga_render.blend.blend_into`. ``layer`` must lie inside the canvas. Part
    drawers (warped images, meshes) all end here.
    """
    import cv2

    h, w = layer.shape[:2]
    region = canvas[y0:y0 + h, x0:x0 + w]
    if blend != "normal":
        blend_into(region, layer, blend)
        return
    inv = cv2.bitwise_not(cv2.extractChannel(layer, 3))
    kept = cv2.multiply(region, cv2.merge((inv, inv, inv, inv)), scale=1 / 255)
    cv2.add(layer, kept, dst=region)  # never saturates: colour <= alpha in both terms


def tint_lut(opacity: float, tint: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> np.ndarray | None:
    """A per-channel 8-bit table scaling premultiplied RGBA by ``tint * opacity`` and ``opacity``.

    None when every factor is 1 (nothing to do).
    """
    factors = (*(t * opacity for t in tint), opacity)
    if all(f == 1.0 for f in factors):
        return None
    v = np.arange(256, dtype=np.float64)
    return np.stack([np.rint(v * f) for f in factors], axis=-1).clip(0, 255).astype(np.uint8)[None]


def composite(pose: Pose, sources: Sources, size: tuple[int, int],
              background: tuple[int, int, int, int]) -> np.ndarray:
    """Composite a pose into a ``(height, width, 4)`` straight-alpha uint8 sRGB image.

    Each part is warped into its own bounding box only (`warp_part`) and
    composited onto a premultiplied canvas (`over`); no full-canvas
    temporary is made per part.
    """
    canvas = composite_premultiplied(pose, sources, size, background)
    return unpremultiply(canvas, opaque=background[3] == 255)


def composite_premultiplied(pose: Pose, sources: Sources, size: tuple[int, int],
                            background: tuple[int, int, int, int]) -> np.ndarray:
    """`composite` before un-premultiplying: the premultiplied uint8 canvas."""
    canvas = premultiplied_background(size, background)
    # the parts another part is clipped to keep their drawn alpha (none in most rigs)
    bases = {name for part in pose.parts for name in part.clip_to}
    drawn_alpha: dict[str, tuple[int, int, np.ndarray]] = {}
    group: ClippingGroup | None = None  # a base and the parts clipped to it, drawn together
    meshes = [p for p in pose.parts if p.mesh is not None]  # textured triangles: raster_mesh
    layers = dict(zip(map(id, meshes), mesh_layers(
        [(p, sources[p.name][p.drawing].image, sources[p.name][p.drawing].to_drawing)
         for p in meshes], size)))
    for part in pose.parts:
        if group is not None and part.clip_to != (group.base.name,):
            group.draw(canvas)
            group = None
        src = sources[part.name][part.drawing]
        if part.mesh is not None:
            drawn = layers[id(part)]
            if drawn is None:
                continue
            layer, (x0, y0) = drawn
        else:
            placed = warp_part(src, part.matrix, size)
            if placed is None:
                continue
            x0, y0, layer = placed
        if part.clip is not None:  # a Spine clipping polygon (raster_mesh)
            layer = clip_layer(layer, (x0, y0), part.clip)
        if part.dark is not None:  # Spine two-colour tint (raster_mesh)
            layer, part = dark_tint(layer, part)
        if group is not None:  # clipped to the base before it: drawn onto the base
            group.clip(part, layer, x0, y0)
            continue
        if part.name in bases and len(part.clip_to) == 0:
            group = ClippingGroup(part, layer, x0, y0)
            drawn_alpha[part.name] = (x0, y0, group.drawn_alpha())
            continue
        lut = tint_lut(part.opacity, part.tint)
        if lut is not None:  # premultiplied: colour bands carry the opacity too
            import cv2

            layer = cv2.LUT(layer, lut)
        if part.clip_to:  # a clipping mask: only where the parts it is clipped to were drawn
            layer = clip_to_drawn(layer, x0, y0, [drawn_alpha.get(n) for n in part.clip_to])
        if part.name in bases:
            import cv2

            drawn_alpha[part.name] = (x0, y0, cv2.extractChannel(layer, 3))
        over(canvas, layer, x0, y0, part.blend)
    if group is not None:
        group.draw(canvas)
    return canvas


class ClippingGroup:
    """A clipping base and the parts right after it that are clipped to it, composited as
    Photoshop composites a clipping group: each clipped part onto the base alone (`atop`: only
    where the base is, in its mode), then the whole onto the canvas with the base's opacity and
    mode. A part clipped to parts drawn earlier (not right before it) is clipped by their
    alpha instead (`clip_to_drawn`)."""

    def __init__(self, base: PartPose, layer: np.ndarray, x0: int, y0: int):
        self.base, self.x0, self.y0 = base, x0, y0
        lut = tint_lut(1.0, base.tint)
        if lut is not None:
            import cv2

            layer = cv2.LUT(layer, lut)
        self.layer = np.array(layer, copy=True)

    def drawn_alpha(self) -> np.ndarray:
        """The base's alpha as the group is drawn, its opacity included (the parts clipped to it
        keep its alpha): what a part clipped to it later, or to a list holding it, is scaled by."""
        import cv2

        alpha = cv2.extractChannel(self.layer, 3)
        lut = tint_lut(self.base.opacity)
        return alpha if lut is None else cv2.LUT(alpha, np.ascontiguousarray(lut[..., 3]))

    def clip(self, part: PartPose, layer: np.ndarray, x0: int, y0: int) -> None:
        from .blend import blend_into

        lut = tint_lut(part.opacity, part.tint)
        if lut is not None:
            import cv2

            layer = cv2.LUT(layer, lut)
        h, w = self.layer.shape[:2]
        box = placed_box((layer.shape[1], layer.shape[0]), x0 - self.x0, y0 - self.y0, (w, h))
        if box is not None:
            rows, cols, lrows, lcols = box
            blend_into(self.layer[rows, cols], np.ascontiguousarray(layer[lrows, lcols]),
                       part.blend, atop=True)

    def draw(self, canvas: np.ndarray) -> None:
        layer = self.layer
        lut = tint_lut(self.base.opacity)
        if lut is not None:
            import cv2

            layer = cv2.LUT(layer, lut)
        over(canvas, layer, self.x0, self.y0, self.base.blend)


def clip_to_drawn(layer: np.ndarray, x0: int, y0: int,
                  bases: list[tuple[int, int, np.ndarray] | None]) -> np.ndarray:
    """``layer`` (premultiplied, top-left at canvas ``(x0, y0)``) scaled by the union of the
    ``bases``' drawn alphas (``(x, y, alpha)`` each, None for a base not drawn this frame):
    ``1 - prod(1 - alpha)``, the alpha of the bases drawn over each other."""
    h, w = layer.shape[:2]
    clear = np.ones((h, w), dtype=np.float32)
    for base in bases:
        if base is None:
            continue
        bx, by, alpha = base
        box = placed_box((alpha.shape[1], alpha.shape[0]), bx - x0, by - y0, (w, h))
        if box is None:
            continue
        rows, cols, brows, bcols = box
        clear[rows, cols] *= 1.0 - alpha[brows, bcols].astype(np.float32) * np.float32(1 / 255)
    keep = (1.0 - clear)[..., None]
    return np.rint(layer.astype(np.float32) * keep).astype(np.uint8)


#: OpenCV's warps place a source position to 1/32 px (``INTER_TAB_SIZE``)
_WARP_STEP = 1.0 / 32.0


def _frame_to_image(matrix: np.ndarray) -> np.ndarray:
    """Frame px -> image px of an image moved by ``matrix`` (its px -> frame px), as OpenCV's
    warps index pixels (by their centres)."""
    return _UNCENTRE @ np.linalg.inv(matrix) @ _CENTRE


def whole_pixel_move(matrix: np.ndarray) -> tuple[int, int] | None:
    """``(x, y)`` when ``matrix`` moves an image by whole pixels only (its pixels are copied,
    not resampled), else None."""
    if np.array_equal(matrix[:2, :2], np.eye(2)) and float(matrix[0, 2]).is_integer() \
            and float(matrix[1, 2]).is_integer():
        return int(matrix[0, 2]), int(matrix[1, 2])
    return None


def placed_box(image_size: tuple[int, int], x: int, y: int, size: tuple[int, int]
               ) -> tuple[slice, slice, slice, slice] | None:
    """An image of ``image_size`` (w, h) with its top-left at frame px ``(x, y)``, clipped to a
    ``size`` frame: ``(frame rows, frame columns, image rows, image columns)``, or None."""
    x0, y0 = max(0, x), max(0, y)
    x1, y1 = min(size[0], x + image_size[0]), min(size[1], y + image_size[1])
    if x1 <= x0 or y1 <= y0:
        return None
    return slice(y0, y1), slice(x0, x1), slice(y0 - y, y1 - y), slice(x0 - x, x1 - x)


def warp_layer_reach(mask: np.ndarray, matrix: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The frame pixels that `warp_layer` of an image takes from its pixels where ``mask`` is set.

    ``mask`` is a bool ``(h, w)`` array on the image's grid; returns a bool
    ``(height, width)`` array for a ``size`` frame. `warp_layer`'s bicubic
    reads, for a frame pixel, the 4 x 4 image pixels from ``floor(p) - 1`` to
    ``floor(p) + 2`` around ``p``, the pixel's centre mapped into the image
    (`_frame_to_image`, the warp's own map); ``p`` is taken a 1/32 px either
    way, the step OpenCV rounds it to. So a pixel outside the result shows
    the same whatever those image pixels hold.
    """
    import cv2

    inv = _frame_to_image(matrix)
    h, w = mask.shape
    xs = np.arange(size[0], dtype=np.float64)[None, :]
    ys = np.arange(size[1], dtype=np.float64)[:, None]
    counts = cv2.integral(mask.astype(np.uint8))  # (h + 1, w + 1): pixels set above-left
    box = []
    for row, limit in ((inv[0], w), (inv[1], h)):
        p = row[0] * xs + row[1] * ys + row[2]
        lo = np.clip(np.floor(p - _WARP_STEP) - 1, 0, limit).astype(np.int64)
        hi = np.clip(np.floor(p + _WARP_STEP) + 3, 0, limit).astype(np.int64)  # exclusive
        box.append((lo, hi))
    (x0, x1), (y0, y1) = box
    n = counts[y1, x1] - counts[y0, x1] - counts[y1, x0] + counts[y0, x0]
    return n > 0


def warp_layer(pixels: np.ndarray, matrix: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A premultiplied image moved by ``matrix`` (its px -> frame px) onto a ``size`` frame.

    Bicubic (the camera's resampling), transparent outside, colour clamped to
    alpha after the cubic's overshoot so the result stays premultiplied.
    `warp_layer_reach` says which frame pixels an image pixel reaches.
    """
    import cv2

    inv = _frame_to_image(matrix)  # frame px -> image px, pixel centres
    # outside the image: OpenCV's default border value, 0 (transparent; any colour there would
    # be clamped to its alpha, 0, below)
    seen = cv2.warpAffine(pixels, inv[:2], size, flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT)
    alpha = cv2.extractChannel(seen, 3)
    return cv2.min(seen, cv2.merge((alpha, alpha, alpha, alpha)))


def unpremultiply(canvas: np.ndarray, opaque: bool = False) -> np.ndarray:
    """Premultiplied uint8 RGBA -> straight alpha (Pillow's ``RGBa`` -> ``RGBA``).

    ``opaque=True`` (every alpha is 255: the two are equal) returns ``canvas`` itself.
    """
    if opaque:
        return canvas
    out = np.array(canvas, dtype=np.uint8, order="C", copy=True)
    # Pillow's rule: colour * 255 // alpha (at most 255) where 0 < alpha < 255, else unchanged;
    # only those pixels are computed (a character's edges: about 1 % of a frame)
    partial = partial_pixels(out[..., 3])
    if partial.size:
        flat = out.reshape(-1, 4)
        px = flat[partial]
        # float32 gives the integer quotient exactly: 255 * colour and alpha are exact, the
        # quotient is correctly rounded, and a non-integer one is 1/255 or more from an integer
        q = np.floor(px[:, :3].astype(np.float32) * np.float32(255)
                     / px[:, 3:].astype(np.float32))
        flat[partial, :3] = np.minimum(q, 255).astype(np.uint8)
    return out


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The sRGB decoding transfer function (IEC 61966-2-1), on values in 0..1."""
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


_LINEAR_LUT = srgb_to_linear(np.arange(256, dtype=np.float32) / 255.0)
_LINEAR_LUT[255] = 1.0  # exactly white
_LINEAR_LUT16 = _LINEAR_LUT.astype(np.float16)


@cache
def premultiplied_bits() -> np.ndarray:
    """The rule for a frame that is not opaque, as one table: entry ``a * 256 + v`` holds the
    bits of the half (uint16) of straight sRGB value ``v`` at alpha ``a``, linear and
    premultiplied: ``half(linear(v) * (a / 255))``, the product in float32. Entry
    ``a * 256 + 255`` is alpha ``a``'s own half (``linear(255)`` is 1), and the row of alpha
    255 is `_LINEAR_LUT16` (``a / 255`` is exactly 1 there)."""
    alpha = np.arange(256, dtype=np.float32) * np.float32(1 / 255)
    table = (_LINEAR_LUT[None, :] * alpha[:, None]).astype(np.float16).view(np.uint16).ravel()
    table.setflags(write=False)
    return table


_LINEAR_BITS = _LINEAR_LUT16.view(np.uint16)
_ALPHA_BITS = premultiplied_bits()[255::256].copy()  # each alpha's own half
#: the low and high bytes of every value's linear half and of every alpha's own half
LINEAR_LO, LINEAR_HI = (_LINEAR_BITS & 0xFF).astype(np.uint8), (_LINEAR_BITS >> 8).astype(np.uint8)
ALPHA_LO, ALPHA_HI = (_ALPHA_BITS & 0xFF).astype(np.uint8), (_ALPHA_BITS >> 8).astype(np.uint8)
# one fused per-channel table for opaque frames: the linear half on R, G, B and alpha's own half
# on A, as the bit patterns of the halves (OpenCV's LUT maps uint8 to uint16)
_OPAQUE_LUT = np.stack([_LINEAR_BITS] * 3 + [_ALPHA_BITS], axis=-1)[None].copy()
#: 255 where alpha is not 0 (at alpha 0 every value's premultiplied half is 0, as value 0's)
_VISIBLE = np.array([0] + [255] * 255, dtype=np.uint8)


def partial_pixels(alpha: np.ndarray) -> np.ndarray:
    """The flat indices of the pixels whose alpha is neither 0 nor 255."""
    import cv2

    return np.flatnonzero(cv2.inRange(alpha, 1, 254))


def premultiplied_bytes(value: np.ndarray, alpha: np.ndarray, partial: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The low and high bytes (two uint8 arrays of ``value``'s shape) of `premultiplied_bits`
    of one uint8 channel ``value`` at ``alpha``: a per-value look-up where alpha is 255, 0 where
    it is 0, the (value, alpha) table only at ``partial`` (`partial_pixels`: a character's
    edges, about 1 % of a frame)."""
    import cv2

    shown = cv2.bitwise_and(value, cv2.LUT(alpha, _VISIBLE))
    lo, hi = cv2.LUT(shown, LINEAR_LO), cv2.LUT(shown, LINEAR_HI)
    if partial.size:
        index = np.left_shift(alpha.ravel()[partial], 8, dtype=np.uint16)
        index |= value.ravel()[partial]
        bits = premultiplied_bits()[index]
        lo.ravel()[partial] = bits & 0xFF
        hi.ravel()[partial] = bits >> 8
    return lo, hi


def to_linear_premultiplied(rgba8: np.ndarray) -> np.ndarray:
    """Straight sRGB uint8 RGBA -> scene-linear premultiplied RGBA as float16 (what EXR stores).

    Computed from the PNG's own 8-bit values, so decoding the PNG to linear
    gives the EXR's pixels (to half-float precision): table look-ups, per
    channel for an opaque frame, per (value, alpha) pair otherwise
    (`premultiplied_bits`).
    """
    import cv2

    rgba8 = np.ascontiguousarray(rgba8)
    alpha = cv2.extractChannel(rgba8, 3)
    if cv2.minMaxLoc(alpha)[0] == 255:  # opaque: premultiplying changes nothing
        return cv2.LUT(rgba8, _OPAQUE_LUT).view(np.float16)
    partial = partial_pixels(alpha)
    r, g, b, _ = cv2.split(rgba8)
    out = np.empty(rgba8.shape, dtype=np.uint16)
    for k, c in enumerate((r, g, b)):
        lo, hi = premultiplied_bytes(c, alpha, partial)
        out[..., k] = np.left_shift(hi, 8, dtype=np.uint16) | lo
    out[..., 3] = _ALPHA_BITS[alpha]
    return out.view(np.float16)
