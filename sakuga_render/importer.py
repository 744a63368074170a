"""``sakuga-render import``: a layered drawing (PSD / ORA) in, a rig folder out.

`build_import` turns a `sakuga_render.io.layered.Document` into an `Imported` (the rig
document, the part images, the rest shot and, with a dialogue, the talking shot) without
touching the disk; `write_import` writes it. The rules (tags, names, pivots, what is merged)
are in ``docs/import.md``:

* groups become bones: the pivot is the centre of the group's ``[origin]`` layer, else the
  top centre of its drawn pixels (the bottom centre for a head: ``head``, ``face``, ``頭``,
  ``顔``); the root bone sits at the canvas's bottom centre;
* layers become parts, cropped to their pixels, placed exactly where they were drawn;
* a group that cannot be drawn as its layers one by one (not pass-through with a mode,
  opacity or mask of its own, or holding modes that would blend with nothing below it) is
  merged into one part, composited by the renderer's own compositor;
* the mouth, eye and ``[slot]`` groups become switched parts (one drawing per child).
"""

from __future__ import annotations

import json
import re
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ImageError, OutputError, SettingsError
from .io.layered import Document, Layer, LayerMask
from .jsondoc import Node, load_json

__all__ = ["ROLE_NAMES", "Roles", "Imported", "read_document", "read_roles", "build_import",
           "write_import", "flatten"]

#: names recognised for each face role (matched after `normalise`), English and Japanese
ROLE_NAMES: dict[str, tuple[str, ...]] = {
    "mouth": ("mouth", "口", "くち", "kuchi"),
    "eyes": ("eyes", "目", "め", "両目"),
    "eye_l": ("eye_l", "eye l", "eye_left", "left eye", "左目"),
    "eye_r": ("eye_r", "eye r", "eye_right", "right eye", "右目"),
    "closed": ("closed", "close", "閉じ", "閉じ口", "閉じ目"),
    "mid": ("mid", "middle", "半開き"),
    "open": ("open", "開き", "開け"),
    "half": ("half", "半目", "半開き目"),
    "a": ("a", "あ"), "i": ("i", "い"), "u": ("u", "う"), "e": ("e", "え"), "o": ("o", "お"),
}
VOWELS = ("a", "i", "u", "e", "o")
#: a missing three-shape mouth drawing is stood in for by a vowel: a/o open, i/e mid, u closed
STAND_INS = {"open": ("a", "o"), "mid": ("i", "e"), "closed": ("u",)}
HEAD_NAMES = ("head", "face", "頭", "顔", "あたま", "かお")
#: PhotoshopToSpine's tags that are understood (``[skin:red]`` takes a name)
TAGS = ("bone", "slot", "skin", "merge", "ignore", "origin")
_TAG = re.compile(r"\[([A-Za-z]+)(?::([^\]]*))?\]")
_GIMP_COPY = re.compile(r"\s#\d+$")
PARTS_FOLDER = "parts"
#: the tail after the dialogue in the talking shot (frames at 24 fps)
TALK_TAIL = 12


def normalise(name: str) -> str:
    """A layer name as the roles match it: tags and GIMP's `` #2`` dropped, NFKC, casefolded."""
    text = _TAG.sub("", unicodedata.normalize("NFKC", name)).strip()
    return _GIMP_COPY.sub("", text).strip().casefold()


def tags_of(name: str) -> tuple[dict[str, str], list[str], str]:
    """``(tags, unknown tags, the name without tags)`` of a layer name."""
    tags: dict[str, str] = {}
    unknown: list[str] = []
    for m in _TAG.finditer(name):
        key = m.group(1).lower()
        if key in TAGS:
            tags[key] = m.group(2) or ""
        else:
            unknown.append(m.group(0))
    plain = _GIMP_COPY.sub("", _TAG.sub("", name)).strip()
    return tags, unknown, plain


@dataclass(frozen=True)
class Roles:
    """Role -> the names that mean it (`ROLE_NAMES` plus a ``--roles`` file's)."""

    names: dict[str, tuple[str, ...]] = field(default_factory=lambda: dict(ROLE_NAMES))

    def of(self, name: str, among: Sequence[str]) -> str | None:
        """The role among ``among`` whose names hold ``name`` (normalised), or None."""
        key = normalise(name)
        for role in among:
            if key in (normalise(n) for n in self.names.get(role, ())):
                return role
        return None


def read_roles(path: str | Path) -> Roles:
    """A ``--roles`` file: ``{"mouth": ["kuchi"], "open": "hiraki", ...}`` (names added to the
    built-in ones; keys are the roles of `ROLE_NAMES`)."""
    doc = Node(load_json(path), path)
    doc.expect("object")
    names = dict(ROLE_NAMES)
    for key in list(doc.value):
        if key not in ROLE_NAMES:
            from .errors import did_you_mean

            raise Node(key, path, key).error(
                f"is not a role (roles: {', '.join(ROLE_NAMES)}){did_you_mean(key, ROLE_NAMES)}",
                SettingsError)
        value = doc.get(key, ("string", "array"))
        items = [value] if isinstance(value, str) else \
            [n.expect("string") for n in Node(value, path, key).items()]
        names[key] = (*ROLE_NAMES[key], *items)
    return Roles(names)


def read_document(path: str | Path) -> Document:
    """Read a ``.psd`` / ``.psb`` / ``.ora`` (by suffix; one-line errors)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ImageError("does not exist or is not a file; give a .psd or .ora", file=path)
    if suffix in (".psd", ".psb"):
        from .io.psd import read_psd

        return read_psd(path)
    if suffix == ".ora":
        from .io.ora import read_ora

        return read_ora(path)
    raise ImageError(f"'{path.suffix}' is not a layered file sakuga-render imports; give a "
                     ".psd, .psb or .ora", file=path)


# -- compositing the document (the renderer's compositor) ----------------------------------------

def _premultiplied(rgba: np.ndarray) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.fromarray(rgba, "RGBA").convert("RGBa")).copy()


def _straight(premultiplied: np.ndarray) -> np.ndarray:
    from .raster import unpremultiply

    return unpremultiply(premultiplied)


def _mask_over(mask: LayerMask, left: int, top: int, w: int, h: int) -> np.ndarray:
    """``mask`` over the rectangle ``(left, top, w, h)``: its pixels, ``outside`` beyond them."""
    out = np.full((h, w), mask.outside, dtype=np.uint8)
    mh, mw = mask.pixels.shape[:2]
    x0, y0 = max(left, mask.left), max(top, mask.top)
    x1, y1 = min(left + w, mask.left + mw), min(top + h, mask.top + mh)
    if x1 > x0 and y1 > y0:
        out[y0 - top:y1 - top, x0 - left:x1 - left] = \
            mask.pixels[y0 - mask.top:y1 - mask.top, x0 - mask.left:x1 - mask.left]
    return out


def _scaled(layer: np.ndarray, factor: np.ndarray | float) -> np.ndarray:
    f = np.asarray(factor, dtype=np.float32)
    if f.ndim == 2:
        f = f[..., None]
    return np.rint(layer.astype(np.float32) * f).astype(np.uint8)


def flatten(layers: Sequence[Layer], width: int, height: int, left: int = 0,
            top: int = 0) -> np.ndarray:
    """The visible ``layers`` composited (premultiplied uint8, ``(height, width, 4)``) over a
    transparent canvas whose top-left is document pixel ``(left, top)``, as the renderer
    draws parts (`sakuga_render.raster.over`, `sakuga_render.blend`)."""
    canvas = np.zeros((height, width, 4), dtype=np.uint8)
    _flatten_into(canvas, layers, left, top)
    return canvas


def _drawn(layer: Layer) -> bool:
    tags = tags_of(layer.name)[0]
    return layer.visible and "ignore" not in tags and "origin" not in tags


def _flatten_into(canvas: np.ndarray, layers: Sequence[Layer], left: int, top: int) -> None:
    """Composite ``layers`` onto ``canvas`` (its top-left at document ``(left, top)``); a
    layer and the clipped layers right above it are a clipping group (`raster.ClippingGroup`
    is the renderer's)."""
    from .blend import blend_into
    from .raster import over, placed_box

    height, width = canvas.shape[:2]
    base: tuple[np.ndarray, int, int, Layer] | None = None  # a clipping group being drawn
    shown = [layer for layer in layers if _drawn(layer)]

    def flush() -> None:
        if base is not None:
            piece, x, y, owner = base
            if owner.opacity < 1.0:
                piece = _scaled(piece, owner.opacity)
            over(canvas, piece, x, y, "normal" if owner.blend == "pass_through" else owner.blend)

    for i, layer in enumerate(shown):
        clipped_above = i + 1 < len(shown) and shown[i + 1].clipping
        if layer.clipping:
            if base is None:
                continue
        else:
            flush()
            base = None
        if layer.is_group:
            assert layer.children is not None
            if layer.blend == "pass_through" and layer.opacity == 1.0 and layer.mask is None \
                    and not layer.clipping and not clipped_above:
                _flatten_into(canvas, layer.children, left, top)
                continue
            piece = np.zeros_like(canvas)
            _flatten_into(piece, layer.children, left, top)
            x0, y0 = left, top
        elif layer.pixels is None:
            continue
        else:
            piece, x0, y0 = _premultiplied(layer.pixels), layer.left, layer.top
        h, w = piece.shape[:2]
        if layer.mask is not None:
            piece = _scaled(piece, _mask_over(layer.mask, x0, y0, w, h) / np.float32(255))
        box = placed_box((w, h), x0 - left, y0 - top, (width, height))
        if box is None:
            if not layer.clipping:
                base = None
            continue
        rows, cols, prows, pcols = box
        piece = np.ascontiguousarray(piece[prows, pcols])
        blend = "normal" if layer.blend == "pass_through" else layer.blend
        if layer.clipping:
            assert base is not None
            bpiece, bx, by, _ = base
            if layer.opacity < 1.0:
                piece = _scaled(piece, layer.opacity)
            bh, bw = bpiece.shape[:2]
            inner = placed_box((piece.shape[1], piece.shape[0]), cols.start - bx,
                               rows.start - by, (bw, bh))
            if inner is not None:
                r, c, pr, pc = inner
                blend_into(bpiece[r, c], np.ascontiguousarray(piece[pr, pc]), blend, atop=True)
            continue
        if clipped_above:
            base = (piece.copy(), cols.start, rows.start, layer)
            continue
        if layer.opacity < 1.0:
            piece = _scaled(piece, layer.opacity)
        over(canvas, piece, cols.start, rows.start, blend)
    flush()


# -- the rig -------------------------------------------------------------------------------------

@dataclass
class Imported:
    """What an import makes, in memory: write it with `write_import`."""

    name: str
    rig: dict[str, Any]
    #: ``parts/NAME.png`` -> straight RGBA uint8
    images: dict[str, np.ndarray]
    #: file name -> JSON document (``rest.shot.json``, ``rest.motion.json``, ``talk...``)
    documents: dict[str, Any]
    #: the dialogue to copy into the folder (its file name there, its bytes)
    audio: tuple[str, bytes] | None
    #: ``warning: ...`` lines
    warnings: list[str]
    #: the printed tree of what was made
    tree: list[str]


def _alpha_box(rgba: np.ndarray) -> tuple[int, int, int, int] | None:
    """``(x0, y0, x1, y1)`` of the pixels with alpha > 0, or None."""
    ys, xs = np.nonzero(rgba[..., 3])
    if ys.size == 0:
        return None
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def _union(boxes: Iterable[tuple[int, int, int, int] | None]) -> tuple[int, int, int, int] | None:
    real = [b for b in boxes if b is not None]
    if not real:
        return None
    return (min(b[0] for b in real), min(b[1] for b in real), max(b[2] for b in real),
            max(b[3] for b in real))


@dataclass
class _Piece:
    """Pixels placed on the document: straight RGBA with its top-left at ``(left, top)``."""

    pixels: np.ndarray
    left: int
    top: int

    def box(self) -> tuple[int, int, int, int] | None:
        b = _alpha_box(self.pixels)
        return None if b is None else (b[0] + self.left, b[1] + self.top,
                                       b[2] + self.left, b[3] + self.top)

    def on(self, box: tuple[int, int, int, int]) -> np.ndarray:
        """Its pixels on the document rectangle ``box`` (transparent elsewhere)."""
        x0, y0, x1, y1 = box
        out = np.zeros((y1 - y0, x1 - x0, 4), dtype=np.uint8)
        h, w = self.pixels.shape[:2]
        ax0, ay0 = max(x0, self.left), max(y0, self.top)
        ax1, ay1 = min(x1, self.left + w), min(y1, self.top + h)
        if ax1 > ax0 and ay1 > ay0:
            out[ay0 - y0:ay1 - y0, ax0 - x0:ax1 - x0] = \
                self.pixels[ay0 - self.top:ay1 - self.top, ax0 - self.left:ax1 - self.left]
        return out


def _visible_box(layer: Layer) -> tuple[int, int, int, int] | None:
    if layer.is_group:
        assert layer.children is not None
        return _union(_visible_box(c) for c in layer.children
                      if c.visible and "ignore" not in tags_of(c.name)[0]
                      and "origin" not in tags_of(c.name)[0])
    if layer.pixels is None:
        return None
    return _Piece(layer.pixels, layer.left, layer.top).box()


def _merged(layer: Layer, with_mask: bool = False) -> _Piece | None:
    """A layer or a whole group as one piece of straight pixels (its own mode and opacity left
    out, and its mask unless ``with_mask``: the part that draws it carries them)."""
    if not layer.is_group:
        if layer.pixels is None:
            return None
        if with_mask and layer.mask is not None:
            h, w = layer.pixels.shape[:2]
            pm = _scaled(_premultiplied(layer.pixels),
                         _mask_over(layer.mask, layer.left, layer.top, w, h) / np.float32(255))
            return _Piece(_straight(pm), layer.left, layer.top)
        return _Piece(layer.pixels, layer.left, layer.top)
    assert layer.children is not None
    box = _visible_box(layer)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    pm = flatten(layer.children, x1 - x0, y1 - y0, x0, y0)
    if with_mask and layer.mask is not None:
        pm = _scaled(pm, _mask_over(layer.mask, x0, y0, x1 - x0, y1 - y0) / np.float32(255))
    return _Piece(_straight(pm), x0, y0)


def _needs_merge(group: Layer) -> str | None:
    """Why ``group`` cannot be drawn as its layers one by one (None when it can)."""
    if group.clipping:
        return "it is clipped to the layer below"
    if group.mask is not None:
        return "it has a layer mask"
    if group.opacity < 1.0:
        return f"it has an opacity of {round(group.opacity * 100)} %"
    if group.blend == "pass_through":
        return None
    if group.blend != "normal":
        return f"it blends as {group.blend}"

    def modes(layers: Sequence[Layer]) -> bool:
        for child in layers:
            if not child.visible:
                continue
            if child.blend not in ("normal", "pass_through"):
                return True
            if child.is_group and child.blend == "pass_through" and modes(child.children or []):
                return True
        return False

    if modes(group.children or []):
        return "it is isolated and holds layers with blend modes"
    return None


class _Builder:
    def __init__(self, doc: Document, roles: Roles):
        self.doc = doc
        self.roles = roles
        self.bones: list[dict[str, Any]] = []
        self.pivots: dict[str, tuple[float, float]] = {}
        self.parts: list[dict[str, Any]] = []
        self.parameters: list[dict[str, Any]] = []
        self.images: dict[str, np.ndarray] = {}
        self.warnings: list[str] = []
        self.tree: list[str] = []
        self.eyes: list[str] = []  # the eye parameters
        self.mouth: str | None = None
        self.unrecognised: list[str] = []
        self._names: set[str] = set()
        self._files: set[str] = set()

    # -- names ------------------------------------------------------------------------------
    def warn(self, layer: Layer | None, text: str) -> None:
        where = f"layer '{layer.path}': " if layer is not None else ""
        self.warnings.append(f"warning: {self.doc.path}: {where}{text}")

    def checked(self, layer: Layer, plain: str) -> str:
        from .names import name_problem

        name = plain or ("group" if layer.is_group else "layer")
        problem = name_problem(name)
        if problem is not None:
            raise ImageError(f"layer '{layer.path}': its name {problem.split(';')[0]}, and part "
                             "and bone names become file names in parts/; rename the layer",
                             file=self.doc.path)
        return name

    def unique(self, name: str, taken: set[str]) -> str:
        out, n = name, 2
        while out.casefold() in taken:
            out, n = f"{name}_{n}", n + 1
        taken.add(out.casefold())
        return out

    # -- bones and parts --------------------------------------------------------------------
    def add_bone(self, name: str, parent: str | None, pivot: tuple[float, float]) -> str:
        bone = self.unique(name, {b["name"].casefold() for b in self.bones})
        px, py = self.pivots[parent] if parent else (0.0, 0.0)
        self.bones.append({"name": bone, "parent": parent, "x": _num(pivot[0] - px),
                           "y": _num(pivot[1] - py)})
        self.pivots[bone] = pivot
        return bone

    def image(self, name: str, pixels: np.ndarray) -> str:
        stem = self.unique(name, self._files)
        rel = f"{PARTS_FOLDER}/{stem}.png"
        self.images[rel] = pixels
        return rel

    def add_part(self, name: str, bone: str, drawings: list[tuple[float, _Piece]],
                 box: tuple[int, int, int, int], *, opacity: float = 1.0, blend: str = "normal",
                 clip_to: Sequence[str] = (), mask: np.ndarray | None = None,
                 parameter: str | None = None, depth: int = 0,
                 vowels: Sequence[tuple[str, _Piece]] = ()) -> str:
        part = self.unique(name, self._names)
        bx, by = self.pivots[bone]
        x0, y0, x1, y1 = box
        doc: dict[str, Any] = {"name": part, "bone": bone}
        if parameter is None:
            doc["image"] = self.image(part, drawings[0][1].on(box))
        else:
            doc["drawings"] = {"parameter": parameter, "images": [
                {"at": at, "image": self.image(f"{part}_{i}", piece.on(box))}
                for i, (at, piece) in enumerate(drawings)]}
            if vowels:  # a vowel mouth (docs/formats.md, "Vowel mouths")
                doc["drawings"]["vowels"] = {v: self.image(f"{part}_{v}", piece.on(box))
                                             for v, piece in vowels}
        doc["pivot"] = [_num(bx - x0), _num(by - y0)]
        doc["order"] = len(self.parts)
        if opacity < 1.0:
            doc["opacity"] = round(opacity, 6)
        if blend != "normal":
            doc["blend"] = blend
        if clip_to:
            doc["clip_to"] = list(clip_to) if len(clip_to) > 1 else clip_to[0]
        if mask is not None:
            doc["mask"] = self.image(f"{part}.mask", np.dstack([mask, mask, mask,
                                                                np.full_like(mask, 255)]))
        self.parts.append(doc)
        extra = [blend] if blend != "normal" else []
        if opacity < 1.0:
            extra.append(f"opacity {opacity:.2f}")
        if clip_to:
            extra.append(f"clipped to {', '.join(clip_to)}")
        if mask is not None:
            extra.append("masked")
        if parameter is not None:
            extra.append(f"{len(drawings)} drawings by {parameter}"
                         + (f", vowels {' '.join(v for v, _ in vowels)}" if vowels else ""))
        self.tree.append(f"{'  ' * depth}part {part} {x1 - x0}x{y1 - y0} at {x0},{y0}"
                         + (f" ({'; '.join(extra)})" if extra else ""))
        return part

    def part_of(self, layer: Layer, piece: _Piece, bone: str, clip_to: Sequence[str],
                depth: int, name: str) -> list[str]:
        box = piece.box()
        if box is None:
            self.tree.append(f"{'  ' * depth}(empty: {layer.path})")
            return []
        mask = None
        if layer.mask is not None:
            x0, y0, x1, y1 = box
            mask = _mask_over(layer.mask, x0, y0, x1 - x0, y1 - y0)
        blend = "normal" if layer.blend == "pass_through" else layer.blend
        return [self.add_part(name, bone, [(0.0, piece)], box, opacity=layer.opacity,
                              blend=blend, clip_to=clip_to, mask=mask, depth=depth)]

    def add_parameter(self, name: str, default: float, role: str | None, hi: float = 1.0) -> str:
        pname = self.unique(name, {p["name"].casefold() for p in self.parameters})
        self.parameters.append({"name": pname, "min": 0, "max": hi, "default": default,
                                "role": role})
        return pname

    # -- the tree ---------------------------------------------------------------------------
    def origin_of(self, group: Layer) -> tuple[float, float]:
        assert group.children is not None
        for child in group.children:
            if "origin" in tags_of(child.name)[0]:
                box = _visible_box(child) if child.is_group else (
                    _Piece(child.pixels, child.left, child.top).box()
                    if child.pixels is not None else None)
                if box is not None:
                    return ((box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0)
        box = _visible_box(group)
        if box is None:
            return (self.doc.width / 2.0, float(self.doc.height))
        head = normalise(tags_of(group.name)[2]) in HEAD_NAMES
        return ((box[0] + box[2]) / 2.0, float(box[3] if head else box[1]))

    def walk(self, layers: Sequence[Layer], bone: str, depth: int) -> list[str]:
        made_here: list[str] = []
        base: list[str] | None = None
        for layer in layers:
            tags, unknown, plain = tags_of(layer.name)
            for tag in unknown:
                self.warn(layer, f"tag {tag} is not understood (docs/import.md lists the tags); "
                                 "ignored")
            if "ignore" in tags or "origin" in tags or not layer.visible:
                if not layer.clipping:
                    base = None
                continue
            for note in layer.unsupported:
                self.warn(layer, f"not supported: {note}")
            clip_to: Sequence[str] = ()
            if layer.clipping:
                if not base:
                    continue  # its base is not drawn: neither is it
                clip_to = base
            if not layer.is_group and layer.pixels is None:
                if not layer.clipping:
                    base = None
                continue  # an adjustment or empty layer (noted above)
            name = self.checked(layer, plain)
            made: list[str]
            if layer.is_group:
                made = self.group(layer, tags, name, bone, clip_to, depth)
            elif "bone" in tags and layer.pixels is not None:
                piece = _Piece(layer.pixels, layer.left, layer.top)
                box = piece.box()
                centre = ((box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0) if box else \
                    self.pivots[bone]
                own = self.add_bone(name, bone, centre)
                self.tree.append(f"{'  ' * depth}bone {own} (pivot {_xy(centre)})")
                made = self.part_of(layer, piece, own, clip_to, depth + 1, name)
            elif layer.pixels is None:
                made = []
            else:
                made = self.part_of(layer, _Piece(layer.pixels, layer.left, layer.top), bone,
                                    clip_to, depth, name)
            if not layer.clipping:
                base = made
            made_here.extend(made)
        return made_here

    def group(self, layer: Layer, tags: dict[str, str], name: str, bone: str,
              clip_to: Sequence[str], depth: int) -> list[str]:
        assert layer.children is not None
        role = self.roles.of(name, ("mouth", "eyes", "eye_l", "eye_r"))
        if role is not None and "merge" not in tags:
            made = self.face(layer, role, name, bone, clip_to, depth)
            if made is not None:
                return made
        why = "it is tagged [merge]" if "merge" in tags else _needs_merge(layer)
        if why is not None:
            if "merge" not in tags:
                self.warn(layer, f"group merged into one part ({why}): its layers cannot move "
                                 "apart")
            piece = _merged(layer)
            if piece is None:
                return []
            return self.part_of(layer, piece, bone, clip_to, depth, name)
        if "slot" in tags:
            return self.slot(layer, name, bone, clip_to, depth)
        if "skin" in tags:
            self.warn(layer, f"[skin{':' + tags['skin'] if tags['skin'] else ''}] group: a rig "
                             "has no skins; its visible layers are imported as parts")
        own = self.add_bone(name, bone, self.origin_of(layer))
        self.tree.append(f"{'  ' * depth}bone {own} (pivot {_xy(self.pivots[own])})")
        return self.walk(layer.children, own, depth + 1)

    def switched(self, layer: Layer, name: str, bone: str, clip_to: Sequence[str], depth: int,
                 drawings: list[tuple[float, _Piece]], parameter: str,
                 shown: Layer | None, vowels: Sequence[tuple[str, _Piece]] = ()) -> list[str]:
        box = _union(p.box() for _, p in [*drawings, *vowels])
        if box is None:
            return []
        source = shown or layer
        mask = None
        if layer.mask is not None:
            x0, y0, x1, y1 = box
            mask = _mask_over(layer.mask, x0, y0, x1 - x0, y1 - y0)
        blend = source.blend if source.blend != "pass_through" else "normal"
        opacity = layer.opacity * (shown.opacity if shown is not None else 1.0)
        return [self.add_part(name, bone, drawings, box, opacity=opacity, blend=blend,
                              clip_to=clip_to, mask=mask, parameter=parameter, depth=depth,
                              vowels=vowels)]

    def slot(self, layer: Layer, name: str, bone: str, clip_to: Sequence[str],
             depth: int) -> list[str]:
        assert layer.children is not None
        kids: list[tuple[Layer, _Piece]] = []
        for child in layer.children:
            piece = _merged(child, True) if "ignore" not in tags_of(child.name)[0] else None
            if piece is not None:
                kids.append((child, piece))
        if not kids:
            return []
        shown = next((i for i, (c, _) in reversed(list(enumerate(kids))) if c.visible), 0)
        param = self.add_parameter(f"{name}_drawing", float(shown), None,
                                   hi=float(max(1, len(kids) - 1)))
        return self.switched(layer, name, bone, clip_to, depth,
                             [(float(i), p) for i, (_, p) in enumerate(kids)], param,
                             kids[shown][0])

    def shapes(self, layer: Layer, among: Sequence[str]) -> tuple[dict[str, tuple[Layer, _Piece]],
                                                                  list[Layer]]:
        """The children of a face group by role (hidden ones too), and the others."""
        assert layer.children is not None
        found: dict[str, tuple[Layer, _Piece]] = {}
        others = []
        for child in layer.children:
            role = self.roles.of(child.name, among)
            piece = _merged(child, True) if role is not None else None
            if role is not None and piece is not None and role not in found:
                found[role] = (child, piece)
            elif "ignore" not in tags_of(child.name)[0]:
                others.append(child)
        return found, others

    def face(self, layer: Layer, role: str, name: str, bone: str, clip_to: Sequence[str],
             depth: int) -> list[str] | None:
        if role == "mouth":
            return self.mouth_group(layer, name, bone, clip_to, depth)
        assert layer.children is not None
        if role == "eyes":
            sides = [(c, self.roles.of(c.name, ("eye_l", "eye_r"))) for c in layer.children]
            if any(side for _, side in sides):
                own = self.add_bone(name, bone, self.origin_of(layer))
                self.tree.append(f"{'  ' * depth}bone {own} (pivot {_xy(self.pivots[own])}; eyes)")
                made: list[str] = []
                rest: list[Layer] = []
                for child, side in sides:
                    if side is not None and child.is_group and child.visible:
                        got = self.eye(child, side, self.checked(child, tags_of(child.name)[2]),
                                       own, (), depth + 1)
                        if got is not None:
                            made.extend(got)
                            continue
                    rest.append(child)
                    if child.visible:
                        self.unrecognised.append(child.path)
                made.extend(self.walk(rest, own, depth + 1))
                return made
        return self.eye(layer, role, name, bone, clip_to, depth)

    def eye(self, layer: Layer, role: str, name: str, bone: str, clip_to: Sequence[str],
            depth: int) -> list[str] | None:
        found, others = self.shapes(layer, ("closed", "half", "open", "mid"))
        if "half" not in found and "mid" in found:
            found["half"] = found.pop("mid")
        if "open" not in found or "closed" not in found:
            self.warn(layer, "an eye group needs an open and a closed drawing (open / closed, "
                             "開き / 閉じ); imported as plain layers")
            return None
        shapes = [(at, s) for at, s in ((0.0, "closed"), (0.5, "half"), (1.0, "open"))
                  if s in found]
        shown = next((s for s in ("open", "half", "closed") if s in found
                      and found[s][0].visible), "open")
        at_of = dict((s, at) for at, s in shapes)
        side = {"eye_l": "eye_l", "eye_r": "eye_r"}.get(role, name)
        param = self.add_parameter(f"{side}_open", at_of[shown], "eye_open")
        self.eyes.append(param)
        made = self.switched(layer, name, bone, clip_to, depth,
                             [(at, found[s][1]) for at, s in shapes], param, found[shown][0])
        self.tree[-1] += f" [eye: {', '.join(s for _, s in shapes)}]"
        self.unrecognised.extend(o.path for o in others if o.visible)
        return made + self.walk(others, bone, depth)

    def mouth_group(self, layer: Layer, name: str, bone: str, clip_to: Sequence[str],
                    depth: int) -> list[str] | None:
        found, others = self.shapes(layer, ("closed", "mid", "open", "half", *VOWELS))
        if "mid" not in found and "half" in found:
            found["mid"] = found.pop("half")
        stood_in = []
        for shape, vowels in STAND_INS.items():
            if shape not in found:
                vowel = next((v for v in vowels if v in found), None)
                if vowel is not None:
                    found[shape] = found[vowel]
                    stood_in.append(f"{shape} from {vowel}")
        shapes = [(at, s) for at, s in ((0.0, "closed"), (0.5, "mid"), (1.0, "open"))
                  if s in found]
        if len(shapes) < 2:
            self.warn(layer, "a mouth group needs two of closed / mid / open (閉じ / 半開き / "
                             "開き) or vowels a i u e o; imported as plain layers")
            return None
        shown = next((s for _, s in reversed(shapes) if found[s][0].visible), shapes[0][1])
        param = self.add_parameter("mouth_open", dict((s, at) for at, s in shapes)[shown],
                                   "mouth_open")
        self.mouth = param
        # all five vowels: a vowel mouth, each vowel said on its own drawing
        pieces = ([(v, found[v][1]) for v in VOWELS] if all(v in found for v in VOWELS)
                  else [])
        made = self.switched(layer, name, bone, clip_to, depth,
                             [(at, found[s][1]) for at, s in shapes], param, found[shown][0],
                             pieces)
        self.tree[-1] += (f" [mouth: {', '.join(s for _, s in shapes)}"
                          + (f"; {', '.join(stood_in)}" if stood_in else "")
                          + ("; vowel mouth a i u e o" if pieces else "") + "]")
        box = _union(p.box() for _, p in [found[s] for s in found])
        for vowel in () if pieces else VOWELS:
            # some vowels only: kept as hidden parts (a vowel mouth needs all five)
            if vowel in found and box is not None:
                part = self.add_part(f"{name}_{vowel}", bone, [(0.0, found[vowel][1])], box,
                                     depth=depth)
                self.parts[-1]["opacity"] = 0
                self.tree[-1] += (" [vowel, hidden: a vowel mouth needs all of a i u e o; found "
                                  f"{' '.join(v for v in VOWELS if v in found)}]")
                del part
        self.unrecognised.extend(o.path for o in others if o.visible)
        return made + self.walk(others, bone, depth)


def _num(v: float) -> float | int:
    return int(v) if float(v).is_integer() else round(float(v), 3)


def _xy(p: tuple[float, float]) -> str:
    return f"{_num(p[0])},{_num(p[1])}"


def build_import(doc: Document, *, roles: Roles | None = None, audio: Path | None = None,
                 name: str | None = None) -> Imported:
    """Turn ``doc`` into a rig folder's contents (nothing is written)."""
    b = _Builder(doc, roles or Roles())
    for note in doc.notes:
        b.warn(None, note)
    root = b.add_bone("root", None, (doc.width / 2.0, float(doc.height)))
    b.tree.append(f"bone {root} (pivot {_xy(b.pivots[root])})")
    b.walk(doc.layers, root, 1)
    if not b.parts:
        raise ImageError("has no visible pixels to import (every layer is hidden, empty or "
                         "[ignore]d); show a layer and save again", file=doc.path)
    rig_name = name or Path(doc.path).stem
    if b.mouth is None:
        b.tree.append("no mouth group (mouth / 口 with closed, mid, open): the mouth will not move")
    if not b.eyes:
        b.tree.append("no eye groups (eyes / 目, eye_l / 左目, eye_r / 右目 with open, half, "
                      "closed): no blinks")
    for path in b.unrecognised:
        b.tree.append(f"not recognised as a face role (imported as a plain layer): {path}")
    rig = {"schema": "sakuga_render.rig", "version": 1, "name": rig_name,
           "canvas": {"width": doc.width, "height": doc.height, "fps": 24,
                      "background": "transparent"},
           "image_root": ".", "bones": b.bones, "parameters": b.parameters, "parts": b.parts}
    documents: dict[str, Any] = {
        "rest.motion.json": _motion("rest", 1, []),
        "rest.shot.json": _shot("rest", "rest.motion.json", {"koma": 3}),
    }
    wav = None
    if audio is not None:
        from .audio import read_wav

        dialogue = read_wav(audio)
        n = int(np.ceil(len(dialogue.samples) / dialogue.rate * 24)) + TALK_TAIL
        wav_name = Path(audio).name
        documents["talk.motion.json"] = _motion("talk", n, _talk_channels(root, b.eyes, n))
        documents["talk.shot.json"] = _shot("talk", "talk.motion.json", {
            "koma": 3, "mouth": {"koma": 3, "audio": wav_name}, "seed": 1})
        wav = (wav_name, Path(audio).read_bytes())
        if b.mouth is None:
            b.warn(None, "no mouth group: talk.shot.json's mouth follows nothing")
    return Imported(rig_name, rig, b.images, documents, wav, b.warnings, b.tree)


def _motion(name: str, n: int, channels: list[dict[str, Any]]) -> dict[str, Any]:
    return {"schema": "sakuga_render.motion", "version": 1, "name": name, "fps": 24,
            "duration_frames": n, "channels": channels}


def _shot(name: str, motion: str, sakuga: dict[str, Any]) -> dict[str, Any]:
    return {"schema": "sakuga_render.shot", "version": 1, "name": name, "rig": "rig.json",
            "motion": motion, "sakuga": sakuga}


#: the idle breath: the root's scale_y about the canvas's bottom centre, one breath a period
BREATH_PERIOD = 84  # frames (3.5 s)
BREATH_SCALE = 1.006
#: blinks: the first at frame 30, then every 80 frames (3.3 s) alternating with 64 (2.7 s)
BLINK_START, BLINK_GAPS = 30, (80, 64)


def _talk_channels(root: str, eyes: Sequence[str], n: int) -> list[dict[str, Any]]:
    breath = []
    for k, frame in enumerate(range(0, n + BREATH_PERIOD // 2, BREATH_PERIOD // 2)):
        breath.append({"frame": frame, "value": BREATH_SCALE if k % 2 else 1.0,
                       "interp": "bezier"})
    channels: list[dict[str, Any]] = [{"bone": root, "property": "scale_y", "keys": breath}]
    blink_keys = [{"frame": 0, "value": 1}]
    frame, k = BLINK_START, 0
    while frame + 6 < n:
        blink_keys += [{"frame": frame, "value": 1}, {"frame": frame + 2, "value": 0},
                       {"frame": frame + 5, "value": 1}]
        frame += BLINK_GAPS[k % 2]
        k += 1
    for param in eyes:
        channels.append({"parameter": param, "keys": blink_keys})
    return channels


# -- writing -------------------------------------------------------------------------------------

def check_output(out: Path, force: bool) -> None:
    """Refuse a ``-o`` that is a file, or a folder holding files, unless ``force``."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"'{out}' is a file; give a new or empty folder for the rig", file=out)
    if out.is_dir() and any(out.iterdir()) and not force:
        raise OutputError("is not empty; give a new or empty folder, or --force to write the "
                          "rig's files into it", file=out)
    parts = out / PARTS_FOLDER
    if parts.exists() and not parts.is_dir():
        raise OutputError(f"'{parts}' is a file where the part images go; move it", file=out)
    from .io.overwrite import check_stays_inside

    check_stays_inside(out, parts, "-o")  # parts/ linking out would be written through


def write_import(imported: Imported, out: str | Path, *, force: bool = False) -> list[Path]:
    """Write ``imported`` into ``out`` (rig.json, parts/, the shots); return the files."""
    from .io.atomic import make_folder, write_bytes, write_text
    from .io.images import encode_png

    out = Path(out)
    check_output(out, force)
    make_folder(out / PARTS_FOLDER, "-o")
    written = []
    for rel, pixels in imported.images.items():
        write_bytes(out / rel, encode_png(np.ascontiguousarray(pixels)))
        written.append(out / rel)
    if imported.audio is not None:
        write_bytes(out / imported.audio[0], imported.audio[1])
        written.append(out / imported.audio[0])
    for fname, doc in imported.documents.items():
        write_text(out / fname, json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
        written.append(out / fname)
    write_text(out / "rig.json", _rig_text(imported.rig))
    written.append(out / "rig.json")
    return written


def _rig_text(rig: dict[str, Any]) -> str:
    """rig.json with one line per bone, parameter and part (as the sample rig is laid out)."""
    head = {k: v for k, v in rig.items() if k not in ("bones", "parameters", "parts")}
    lines = ["{"]
    for k, v in head.items():
        lines.append(f"  {json.dumps(k)}: {json.dumps(v, ensure_ascii=False)},")
    for i, key in enumerate(("bones", "parameters", "parts")):
        items = [f"    {json.dumps(x, ensure_ascii=False)}" for x in rig[key]]
        tail = "," if i < 2 else ""
        lines.append(f"  {json.dumps(key)}: [" + ("\n" + ",\n".join(items) + "\n  " if items
                                                   else "") + f"]{tail}")
    lines.append("}")
    return "\n".join(lines) + "\n"


def import_file(path: str | Path, out: str | Path, *, roles: str | Path | None = None,
                audio: str | Path | None = None, force: bool = False) -> Imported:
    """Read, build and check everything, then write ``out``: bad input writes nothing."""
    out = Path(out)
    check_output(out, force)
    role_map = read_roles(roles) if roles is not None else None
    doc = read_document(path)
    imported = build_import(doc, roles=role_map, audio=Path(audio) if audio else None)
    if audio is not None and (out / Path(audio).name).resolve() == Path(audio).resolve():
        imported.audio = None  # the dialogue is already in the folder
    write_import(imported, out, force=force)
    return imported
