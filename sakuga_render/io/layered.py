"""A layered drawing as read from a PSD or an ORA file: the tree `sakuga_render.importer` turns
into a rig.

Both readers (`sakuga_render.io.psd`, `sakuga_render.io.ora`) give a `Document`: the canvas
size, the layers bottom to top (groups hold their own), and the file's own flattened image
(the reference the rest pose is checked against). Pixels are straight RGBA, 8 bits, in the
document's own colour values (no colour-profile conversion: Photoshop and Krita composite
those values). What a reader does not understand it notes (``notes``, one line each); it
never drops a feature silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ImageError
from .. import limits

__all__ = ["LayerMask", "Layer", "Document", "check_canvas", "refuse"]


@dataclass
class LayerMask:
    """A greyscale layer mask: ``pixels`` (h, w) uint8 at canvas ``(left, top)``, ``outside``
    the value beyond its rectangle (0 hides, 255 shows)."""

    pixels: np.ndarray
    left: int
    top: int
    outside: int


@dataclass
class Layer:
    """One layer or group, as stored (``children`` is None for a layer)."""

    name: str
    #: where it is, for messages: ``"Body/Arm L"``
    path: str
    visible: bool = True
    #: opacity 0..1 (Photoshop's opacity times its fill)
    opacity: float = 1.0
    #: a `sakuga_render.blend.BLEND_MODES` name, or ``pass_through`` (a group only)
    blend: str = "normal"
    #: clipped to the layer or group below it (a clipping mask)
    clipping: bool = False
    #: straight RGBA uint8 ``(h, w, 4)`` with its top-left at canvas ``(left, top)``
    pixels: np.ndarray | None = None
    left: int = 0
    top: int = 0
    mask: LayerMask | None = None
    children: list[Layer] | None = None
    #: what the reader does not draw (``"layer effects (drop shadow)"``), one entry each
    unsupported: list[str] = field(default_factory=list)

    @property
    def is_group(self) -> bool:
        return self.children is not None


@dataclass
class Document:
    """A layered file: canvas size, layers bottom to top, its stored flattened image."""

    path: str
    kind: str  # "PSD" / "ORA"
    width: int
    height: int
    layers: list[Layer]
    #: the file's own flattened image (straight RGBA uint8 ``(height, width, 4)``), if stored
    composite: np.ndarray | None = None
    #: notes about the whole file (one line each)
    notes: list[str] = field(default_factory=list)


def refuse(path: object, message: str) -> ImageError:
    """The one-line error of a layered file that cannot be imported."""
    return ImageError(message, file=str(path))


def check_canvas(path: object, width: int, height: int) -> None:
    """Refuse a canvas the renderer could not draw (before any pixel is decoded)."""
    if not (1 <= width <= limits.MAX_CANVAS_SIDE and 1 <= height <= limits.MAX_CANVAS_SIDE) \
            or width * height > limits.MAX_CANVAS_PIXELS:
        raise refuse(path, f"the canvas is {width}x{height} pixels, over the limit of "
                           f"{limits.MAX_CANVAS_PIXELS} pixels (8192x8192) or "
                           f"{limits.MAX_CANVAS_SIDE} a side; scale the document down")
