"""Read an OpenRaster file (``.ora``: Krita, GIMP, MyPaint) into a `Document`.

An ORA is a zip holding ``stack.xml`` (the layer tree), one PNG per layer and
``mergedimage.png`` (the flattened image). Read: ``<stack>`` groups (``isolation`` ``isolate``
or ``auto``, the spec's and Krita's spelling; a stack that is ``auto`` with normal compositing
and full opacity is drawn pass-through, which gives the same pixels), ``<layer>`` with ``x``,
``y``, ``opacity``, ``visibility``, ``composite-op`` in the spec's spelling (``svg:multiply``,
``svg:plus``, ...) and Krita's and GIMP's own (``krita:linear_dodge``, ...); other
composite-ops, ``<text>`` and ``<filter>`` elements are noted. Refused, one line each: a file
that is not a zip or has no ``stack.xml``, a path leaving the archive, a member that unpacks
to more than the pixel limit allows (a zip bomb), an image of another size than its header.
"""

from __future__ import annotations

import io
import posixpath
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np

from .. import limits
from .layered import Document, Layer, check_canvas, refuse

__all__ = ["read_ora", "ORA_BLEND"]

#: OpenRaster's composite-op values (the spec's ``svg:``, Krita's and GIMP's own) -> ours
ORA_BLEND = {
    "svg:src-over": "normal", "svg:multiply": "multiply", "svg:screen": "screen",
    "svg:overlay": "overlay", "svg:darken": "darken", "svg:lighten": "lighten",
    "svg:color-dodge": "color_dodge", "svg:color-burn": "color_burn",
    "svg:hard-light": "hard_light", "svg:soft-light": "soft_light",
    "svg:difference": "difference", "svg:exclusion": "exclusion", "svg:plus": "additive",
    "svg:hue": "hue", "svg:saturation": "saturation", "svg:color": "color",
    "svg:luminosity": "luminosity",
    "krita:linear_dodge": "linear_dodge", "krita:linear_burn": "linear_burn",
    "krita:linear_light": "linear_light", "krita:vivid_light": "vivid_light",
    "krita:pin_light": "pin_light", "krita:subtract": "subtract", "krita:divide": "divide",
    "krita:add": "linear_dodge", "krita:addition": "linear_dodge",
    "gimp:addition": "linear_dodge", "gimp:subtract": "subtract", "gimp:divide": "divide",
    "gimp:linear-light": "linear_light", "gimp:vivid-light": "vivid_light",
    "gimp:pin-light": "pin_light", "gimp:linear-burn": "linear_burn",
}
#: the most layers and the deepest nesting of groups a file may have (a drawing has far fewer)
MAX_LAYERS, MAX_DEPTH = 10000, 100
#: the largest a stack.xml may unpack to (a layer tree of thousands of layers is far less)
MAX_STACK_BYTES = 8 * 1024 * 1024
#: the most a PNG member may unpack to: an 8192 x 8192 RGBA image, 16-bit, plus its filters
MAX_PNG_BYTES = limits.MAX_IMAGE_PIXELS * 8 + 64 * 1024 * 1024


def _member(path: Path, zf: zipfile.ZipFile, name: str, limit: int, what: str) -> bytes:
    """One member's bytes; refuses a path that leaves the archive and a zip bomb."""
    if not name or name.startswith(("/", "\\")) or ".." in name.replace("\\", "/").split("/") \
            or (len(name) > 1 and name[1] == ":"):
        raise refuse(path, f"{what} '{name}' leaves the archive; a layer's src must be a path "
                           "inside the .ora (e.g. data/layer1.png)")
    name = posixpath.normpath(name)
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise refuse(path, f"{what} '{name}' is not in the archive; save the file again") \
            from None
    if info.file_size > limit:
        raise refuse(path, f"{what} '{name}' unpacks to {info.file_size} bytes, over the limit "
                           f"of {limit}; this is not an image a paint program writes")
    try:
        with zf.open(info) as fh:
            data = fh.read(limit + 1)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise refuse(path, f"{what} '{name}' cannot be unpacked ({exc}); save the file "
                           "again") from None
    if len(data) > limit:
        raise refuse(path, f"{what} '{name}' unpacks to more than {limit} bytes, more than its "
                           "header says; this is not an image a paint program writes")
    return data


def _png(path: Path, zf: zipfile.ZipFile, name: str, what: str) -> np.ndarray:
    from PIL import Image

    data = _member(path, zf, name, MAX_PNG_BYTES, what)
    try:
        with Image.open(io.BytesIO(data)) as im:
            w, h = im.size
            if w * h > limits.MAX_IMAGE_PIXELS:
                raise refuse(path, f"{what} '{name}' is {w}x{h} pixels, over the limit of "
                                   f"{limits.MAX_IMAGE_PIXELS}; scale the document down")
            rgba = np.asarray(im.convert("RGBA"), dtype=np.uint8).copy()
    except (OSError, SyntaxError, ValueError, Image.DecompressionBombError) as exc:
        raise refuse(path, f"{what} '{name}' is not a readable PNG ({exc}); save the file "
                           "again") from None
    return rgba


def _number(path: Path, node: Any, key: str, default: float, where: str) -> float:
    text = node.get(key)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise refuse(path, f"stack.xml: {where} {key}='{text}' is not a number; save the "
                           "file again") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise refuse(path, f"stack.xml: {where} {key}='{text}' is not a finite number")
    return value


def _blend(node: Any, notes: list[str]) -> str:
    op = node.get("composite-op", "svg:src-over")
    blend = ORA_BLEND.get(op)
    if blend is None:
        notes.append(f"composite-op {op} (drawn as normal)")
        blend = "normal"
    return blend


#: the stack.xml attributes read (others are noted, one line each)
KNOWN_ATTRIBUTES = {"name", "src", "x", "y", "opacity", "visibility", "composite-op",
                    "isolation", "selected"}


def _node(path: Path, zf: zipfile.ZipFile, node: Any, where: str,
          count: list[int], depth: int = 1, unknown: set[str] | None = None) -> Layer | None:
    if unknown is not None:
        unknown.update(set(node.attrib) - KNOWN_ATTRIBUTES)
    count[0] += 1
    if count[0] > MAX_LAYERS:
        raise refuse(path, f"stack.xml has more than {MAX_LAYERS} layers; this is not a drawing")
    if depth > MAX_DEPTH:
        raise refuse(path, f"stack.xml nests stacks more than {MAX_DEPTH} deep; this is not a "
                           "drawing")
    name = node.get("name", "")
    here = f"{where}/{name}" if where else name
    label = f"layer '{here}'"
    notes: list[str] = []
    visible = node.get("visibility", "visible") != "hidden"
    opacity = min(max(_number(path, node, "opacity", 1.0, label), 0.0), 1.0)
    if node.tag == "stack":
        blend = _blend(node, notes)
        isolation = node.get("isolation", "auto")
        if isolation == "auto" and blend == "normal" and opacity == 1.0:
            blend = "pass_through"  # nothing makes it isolated: the same pixels either way
        children = [c for c in (_node(path, zf, child, here, count, depth + 1, unknown)
                                for child in node) if c is not None]
        return Layer(name, here, visible, opacity, blend, children=children[::-1],
                     unsupported=notes)
    if node.tag != "layer":
        if node.tag in ("text", "filter"):
            return Layer(name or node.tag, here, visible, unsupported=[f"a {node.tag} element; "
                                                                        "skipped"])
        return None
    blend = _blend(node, notes)
    src = node.get("src")
    if src is None:
        raise refuse(path, f"stack.xml: {label} has no src; save the file again")
    pixels = _png(path, zf, src, label)
    x = _number(path, node, "x", 0.0, label)
    y = _number(path, node, "y", 0.0, label)
    if not (x.is_integer() and y.is_integer()) or abs(x) > 10**6 or abs(y) > 10**6:
        raise refuse(path, f"stack.xml: {label} x, y = {x:g}, {y:g}: expected whole pixels")
    return Layer(name, here, visible, opacity, blend, pixels=pixels, left=int(x), top=int(y),
                 unsupported=notes)


def read_ora(path: str | Path) -> Document:
    """Read ``path`` into a `Document` (one-line `ImageError` on a file it cannot import)."""
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise refuse(path, f"is not an OpenRaster file (not a readable zip: {exc}); save it "
                           "again as .ora") from None
    with zf:
        if "stack.xml" not in zf.namelist():
            raise refuse(path, "is not an OpenRaster file (no stack.xml); save it again as .ora")
        text = _member(path, zf, "stack.xml", MAX_STACK_BYTES, "stack.xml")
        if b"<!DOCTYPE" in text or b"<!ENTITY" in text:
            raise refuse(path, "stack.xml declares entities or a DOCTYPE; an OpenRaster file "
                               "has none")
        try:
            root = ElementTree.fromstring(text)
        except ElementTree.ParseError as exc:
            raise refuse(path, f"stack.xml is not XML ({exc}); save the file again") from None
        if root.tag != "image" or root.find("stack") is None:
            raise refuse(path, "stack.xml has no <image><stack>; save the file again")
        w = _number(path, root, "w", 0, "image")
        h = _number(path, root, "h", 0, "image")
        if not (w.is_integer() and h.is_integer()):
            raise refuse(path, f"stack.xml: image w, h = {w:g}, {h:g}: expected whole pixels")
        check_canvas(path, int(w), int(h))
        top = root.find("stack")
        assert top is not None
        count = [0]
        unknown: set[str] = set()
        layers = [c for c in (_node(path, zf, child, "", count, 1, unknown) for child in top)
                  if c is not None][::-1]
        composite = None
        if "mergedimage.png" in zf.namelist():
            composite = _png(path, zf, "mergedimage.png", "mergedimage.png")
            if composite.shape[:2] != (int(h), int(w)):
                composite = None
    if not layers:
        raise refuse(path, "has no layers; save the layered drawing")
    notes = [] if composite is not None else ["no mergedimage.png of the canvas size"]
    notes += [f"stack.xml attribute '{a}' is not read" for a in sorted(unknown)]
    return Document(str(path), "ORA", int(w), int(h), layers, composite, notes)
