"""Read a layered Photoshop document (``.psd`` / ``.psb``) with psd-tools into a `Document`.

What is read: RGB documents of 8 or 16 bits a channel (16-bit values are rounded to 8
bits); pixel, type, shape and smart-object layers by their stored pixels; groups (pass
through or not); opacity times fill; blend modes; clipping; layer masks (a disabled one is
left out). What is not drawn is noted per layer, one line each: fill and adjustment layers,
vector masks, layer effects, knockout, mask feather or density, modes the compositor lacks.
Refused, one line each: a file that is not a PSD or is cut short, a mode other than RGB, 32-bit
(HDR) and 1-bit documents, a document without layers.

Colour values are the document's own (no ICC conversion: Photoshop blends those values). The
stored composite is Photoshop's flattened image, un-matted from white where it is
transparent and matted (`unmatte`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ImageError
from .layered import Document, Layer, LayerMask, check_canvas, refuse

__all__ = ["read_psd", "PSD_BLEND"]

#: Photoshop's blend modes (psd-tools' names) -> ours (`sakuga_render.blend.BLEND_MODES`)
PSD_BLEND = {
    "PASS_THROUGH": "pass_through", "NORMAL": "normal", "MULTIPLY": "multiply",
    "SCREEN": "screen", "OVERLAY": "overlay", "DARKEN": "darken", "LIGHTEN": "lighten",
    "COLOR_DODGE": "color_dodge", "COLOR_BURN": "color_burn", "HARD_LIGHT": "hard_light",
    "SOFT_LIGHT": "soft_light", "DIFFERENCE": "difference", "EXCLUSION": "exclusion",
    "LINEAR_DODGE": "linear_dodge", "LINEAR_BURN": "linear_burn",
    "LINEAR_LIGHT": "linear_light", "VIVID_LIGHT": "vivid_light", "PIN_LIGHT": "pin_light",
    "SUBTRACT": "subtract", "DIVIDE": "divide", "HUE": "hue", "SATURATION": "saturation",
    "COLOR": "color", "LUMINOSITY": "luminosity", "DARKER_COLOR": "darker_color",
    "LIGHTER_COLOR": "lighter_color",
}
#: layer kinds whose stored pixels are drawn (psd-tools' ``kind``)
_DRAWN_KINDS = ("pixel", "type", "shape", "smartobject")
_FILL_KINDS = ("solidcolorfill", "gradientfill", "patternfill")
_RGB = 3  # ColorMode.RGB
_MODE_NAMES = {0: "bitmap", 1: "grayscale", 2: "indexed", 3: "RGB", 4: "CMYK",
               7: "multichannel", 8: "duotone", 9: "Lab"}


def _rgba8(image: Any) -> np.ndarray:
    """A PIL image (RGB / RGBA / ...) as straight RGBA uint8."""
    return np.asarray(image.convert("RGBA"), dtype=np.uint8).copy()


def _mask(path: str, layer: Any, notes: list[str]) -> LayerMask | None:
    mask = layer.mask
    if mask is None or not layer.has_mask():
        return None
    if mask.disabled:
        return None  # Photoshop draws the layer as if it had none
    params = mask.parameters
    if params is not None and (getattr(params, "user_mask_density", None) not in (None, 255)
                               or getattr(params, "user_mask_feather", None) not in (None, 0)):
        notes.append("layer mask density or feather (the mask is drawn as stored)")
    data = mask.data
    image = layer.topil(-2, apply_icc=False)  # ChannelID.USER_LAYER_MASK
    if image is None or data.right <= data.left or data.bottom <= data.top:
        pixels = np.zeros((0, 0), dtype=np.uint8)
    else:
        pixels = np.asarray(image.convert("L"), dtype=np.uint8).copy()
    return LayerMask(pixels, int(data.left), int(data.top), int(mask.background_color))


def _unsupported(layer: Any, kind: str) -> list[str]:
    notes = []
    if kind in _FILL_KINDS:
        notes.append("a fill layer (its stored pixels are drawn, not the fill)")
    elif kind not in _DRAWN_KINDS and kind not in ("group", "artboard"):
        notes.append(f"an adjustment layer ({kind}); skipped")
    if layer.has_vector_mask():
        notes.append("a vector mask (the stored pixels are drawn, not the path)")
    try:
        effects = [e for e in layer.effects if getattr(e, "enabled", True)]
    except Exception:  # noqa: BLE001 - an effects block psd-tools cannot parse
        effects = []
    from psd_tools.constants import Tag

    blocks = layer.tagged_blocks
    stored = blocks is not None and any(
        t in blocks for t in (Tag.OBJECT_BASED_EFFECTS_LAYER_INFO, Tag.EFFECTS_LAYER,
                              Tag.OBJECT_BASED_EFFECTS_LAYER_INFO_V0))
    if layer.has_effects() or effects or stored:
        names = sorted({type(e).__name__ for e in effects})
        notes.append(f"layer effects ({', '.join(names) or 'as stored'}; not drawn)")
    if blocks is not None and blocks.get_data(Tag.KNOCKOUT_SETTING):
        notes.append("knockout (drawn without it)")
    if blocks is not None and blocks.get_data(Tag.BLEND_CLIPPING_ELEMENTS) is not None \
            and not blocks.get_data(Tag.BLEND_CLIPPING_ELEMENTS) and layer.has_clip_layers():
        notes.append("Blend Clipped Layers as Group off (drawn as on: the layers clipped to it "
                     "blend onto it, then it onto what is below)")
    return notes


#: the deepest nesting of groups read (Photoshop itself allows 10)
MAX_DEPTH = 100


def _layer(path: str, layer: Any, where: str, depth: int = 1) -> Layer:
    if depth > MAX_DEPTH:
        raise refuse(path, f"groups nest more than {MAX_DEPTH} deep; this is not a drawing")
    kind = layer.kind
    name = str(layer.name).rstrip("\0")  # Krita pads its Unicode names with a NUL
    here = f"{where}/{name}" if where else name
    notes = _unsupported(layer, kind)
    blend_name = layer.blend_mode.name
    blend = PSD_BLEND.get(blend_name)
    if blend is None:
        notes.append(f"blend mode {blend_name.lower().replace('_', ' ')} (drawn as normal)")
        blend = "normal"
    if kind not in ("group", "artboard") and blend == "pass_through":
        blend = "normal"
    opacity = layer.opacity / 255.0 * layer.fill_opacity / 255.0
    out = Layer(name, here, bool(layer.visible), opacity, blend, bool(layer.clipping),
                mask=_mask(path, layer, notes), unsupported=notes)
    if kind in ("group", "artboard"):  # an artboard is drawn as a group (its frame is not)
        out.children = [_layer(path, child, here, depth + 1) for child in layer]
        return out
    if kind in _DRAWN_KINDS or kind in _FILL_KINDS:
        if layer.width > 0 and layer.height > 0:
            image = layer.topil(apply_icc=False)
            if image is not None:
                out.pixels = _rgba8(image)
                out.left, out.top = int(layer.left), int(layer.top)
    return out


def unmatte(rgba: np.ndarray) -> np.ndarray:
    """The stored composite with Photoshop's white matte taken out where it is transparent.

    Photoshop stores a transparent document's composite over white (a transparent pixel is
    white); other writers (ImageMagick) store it as it is. A composite is taken as matted when
    every pixel is at least as light as the white showing through it (``S >= 255 (1 - a)``, so a
    transparent one is white), and is then un-matted: ``C = (S - 255 (1 - a)) / a``.
    """
    alpha = rgba[..., 3]
    if alpha.min() == 255 or (rgba[..., :3].min(axis=-1).astype(np.int16) + alpha < 255).any():
        return rgba
    a = alpha.astype(np.float64)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        colour = (rgba[..., :3].astype(np.float64) + a - 255.0) * 255.0 / a
    out = rgba.copy()
    out[..., :3] = np.where(a > 0, np.clip(np.floor(colour), 0, 255), 0).astype(np.uint8)
    return out


def _composite(path: Path, psd: Any) -> np.ndarray | None:
    """The stored composite as straight RGBA (Pillow reads it as stored; psd-tools for depths
    Pillow does not read, where it un-mattes by itself)."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            return unmatte(_rgba8(im))
    except (OSError, ValueError, SyntaxError):
        stored = psd.topil(apply_icc=False) if psd.has_preview() else None
        return _rgba8(stored) if stored is not None else None


def read_psd(path: str | Path) -> Document:
    """Read ``path`` into a `Document` (one-line `ImageError` on a file it cannot import)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(26)
    except OSError as exc:
        raise refuse(path, f"cannot be read ({exc.strerror})") from None
    if len(head) < 26 or head[:4] != b"8BPS" or head[4:6] not in (b"\0\1", b"\0\2"):
        raise refuse(path, "is not a Photoshop document (no 8BPS header); save it as PSD")
    channels = int.from_bytes(head[12:14], "big")
    height, width = int.from_bytes(head[14:18], "big"), int.from_bytes(head[18:22], "big")
    depth, mode = int.from_bytes(head[22:24], "big"), int.from_bytes(head[24:26], "big")
    if mode != _RGB:
        raise refuse(path, f"is a {_MODE_NAMES.get(mode, f'mode {mode}')} document; only RGB is "
                           "imported: convert it (Image > Mode > RGB Color) and save again")
    if depth not in (8, 16):
        raise refuse(path, f"has {depth} bits a channel; 8- and 16-bit documents are imported: "
                           "convert it (Image > Mode > 8 Bits/Channel) and save again")
    check_canvas(path, width, height)
    del channels
    from psd_tools import PSDImage

    try:
        psd = PSDImage.open(path)
        # read a group's clipping flag (psd-tools hides it in its Photoshop mode; CLIP STUDIO
        # PAINT and Photoshop CC clip groups, and the stored composite shows it)
        from psd_tools.constants import CompatibilityMode

        psd.compatibility_mode = CompatibilityMode.CLIP_STUDIO_PAINT
        layers = [_layer(str(path), layer, "") for layer in psd]
        composite = _composite(path, psd) if psd.has_preview() else None
    except ImageError:
        raise
    except Exception as exc:  # noqa: BLE001 - psd-tools raises many kinds on a broken file
        detail = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise refuse(path, f"is not a readable PSD ({detail}); it may be cut short: save it "
                           "again") from None
    if not layers:
        raise refuse(path, "has no layers (a flattened image); save the layered document")
    if composite is not None and composite.shape[:2] != (height, width):
        composite = None
    notes = []
    if composite is None:
        notes.append("no stored composite (saved without Maximize Compatibility)")
    return Document(str(path), "PSD", width, height, layers, composite, notes)
