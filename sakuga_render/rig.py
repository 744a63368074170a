"""The rig model (bones, parts, parameters: the setup pose) and its loader.

A `Rig` is immutable and validated: bones are sorted parents first, every
reference resolves, every image exists inside the rig's image root and is a
readable image of a sane size. The format is documented in ``docs/formats.md``.
"""

from __future__ import annotations

import enum
import os
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import (CycleError, DuplicateNameError, ImageError, ReferenceError_, SchemaError,
                     did_you_mean)
from . import limits
from .blend import BLEND_MODES
from .shapes import VOWELS, Drawn, Shape, Vowel
from .names import is_inside
from .jsondoc import Node, load_json, one_of
from .timebase import FPS
from .transform import AFFINE_FIELDS, Affine

RIG_SCHEMA = "sakuga_render.rig"
RIG_VERSION = 1
#: Largest part image accepted (pixels); a guard against decompression bombs.
MAX_IMAGE_PIXELS = limits.MAX_IMAGE_PIXELS


class Role(str, enum.Enum):
    """Which repaint of the sakuga stage drives a parameter."""

    MOUTH_OPEN = "mouth_open"
    EYE_OPEN = "eye_open"
    GAZE = "gaze"  # where the eyes look: pupils / irises that move inside the eyes
    BROW = "brow"  # a brow pose (height, angle, form)


@dataclass(frozen=True)
class Canvas:
    """Output frame size (px), rate (fps) and background (RGBA, 0..255)."""

    width: int
    height: int
    fps: int
    background: tuple[int, int, int, int]


@dataclass(frozen=True)
class BoneData:
    """A bone's setup pose: local transform relative to its parent (or the canvas)."""

    name: str
    parent: str | None
    setup: Affine


@dataclass(frozen=True)
class Parameter:
    """A rig parameter: a named scalar with a range, a setup value and a role.

    ``vowels``: a ``mouth_open`` parameter whose parts have vowel drawings (a vowel mouth,
    ``docs/formats.md``): the vowels they have their own drawing for, in `VOWELS` order
    (empty: a three-shape mouth).
    """

    name: str
    min: float
    max: float
    default: float
    role: Role | None
    vowels: tuple[str, ...] = ()


@dataclass(frozen=True)
class Drawing:
    """One drawing of a part: its image, and the parameter value it stands for.

    A vowel drawing of a mouth (``vowel``: ``a i u e o n``) is shown for its vowel only,
    never for a value (its ``at`` is not used).
    """

    at: float
    image: Path
    size: tuple[int, int]
    vowel: str | None = None


@dataclass(frozen=True)
class DeformKey:
    at: float
    affine: Affine


@dataclass(frozen=True)
class PartData:
    """A part's setup: bone, drawings, pivot (image px), offset (bone px), order, opacity."""

    name: str
    bone: str
    drawings: tuple[Drawing, ...]
    switch_parameter: str | None
    pivot: tuple[float, float]
    offset: tuple[float, float]
    order: float
    opacity: float
    deform_parameter: str | None
    deform_keys: tuple[DeformKey, ...]
    #: how it composites (`sakuga_render.blend.BLEND_MODES`)
    blend: str = "normal"
    #: the parts (earlier in draw order) whose drawn alpha clips it: a clipping mask
    clip_to: tuple[str, ...] = ()
    #: a greyscale layer mask the size of its drawings (white shows, black hides)
    mask: Path | None = None

    def drawing_index(self, value: float) -> int:
        """Index of the drawing whose ``at`` is nearest ``value`` (ties: the earlier one);
        vowel drawings are shown for their vowel only (`shape_drawing`)."""
        if len(self.drawings) == 1:
            return 0
        best, best_d = 0, None
        for i, d in enumerate(self.drawings):
            if d.vowel is not None:
                continue
            dist = abs(d.at - value)
            if best_d is None or dist < best_d:
                best, best_d = i, dist
        return best

    def shape_drawing(self, shape: Drawn) -> int:
        """The drawing that shows ``shape`` (the cut-out rig's one mapping).

        The part's value drawings in order of their ``at`` value: closed is the lowest,
        open the highest, mid the middle one (with two drawings, the first). A vowel shows
        its own drawing, or where the part has none its three-shape stand-in
        (`Vowel.shape`).
        """
        if isinstance(shape, Vowel):
            own = next((i for i, d in enumerate(self.drawings) if d.vowel == shape.value), None)
            if own is not None:
                return own
            shape = shape.shape
        order = sorted((i for i, d in enumerate(self.drawings) if d.vowel is None),
                       key=lambda i: (self.drawings[i].at, i))
        if shape is Shape.CLOSED:
            return order[0]
        if shape is Shape.OPEN:
            return order[-1]
        return order[(len(order) - 1) // 2]

    def deform(self, value: float) -> Affine:
        """The deform at parameter ``value``: piecewise linear in the keys, clamped."""
        keys = self.deform_keys
        if not keys:
            return Affine()
        if value < keys[0].at:
            return keys[0].affine
        if value >= keys[-1].at:
            return keys[-1].affine
        # the segment [k_i, k_{i+1}) containing value; at a jump (equal at) the later key wins
        for a, b in zip(keys, keys[1:]):
            if a.at <= value < b.at:
                t = (value - a.at) / (b.at - a.at)
                va, vb = a.affine.as_tuple(), b.affine.as_tuple()
                return Affine(*(p + (q - p) * t for p, q in zip(va, vb)))
        return keys[-1].affine


@dataclass(frozen=True)
class Rig:
    """A validated rig. ``bones`` are sorted parents first, ``parts`` in draw order."""

    name: str
    path: Path
    canvas: Canvas
    bones: tuple[BoneData, ...]
    parameters: tuple[Parameter, ...]
    parts: tuple[PartData, ...]

    def bone(self, name: str) -> BoneData:
        return next(b for b in self.bones if b.name == name)

    def parameter(self, name: str) -> Parameter:
        return next(p for p in self.parameters if p.name == name)

    def part(self, name: str) -> PartData:
        return next(p for p in self.parts if p.name == name)

    def input_files(self) -> list[Path]:
        """Every file the rendered pixels depend on (for the render manifest's digest)."""
        images = {d.image for p in self.parts for d in p.drawings}
        return [self.path, *sorted(images | {p.mask for p in self.parts if p.mask is not None})]


def parse_colour(node: Node, key: str, default: str) -> tuple[int, int, int, int]:
    """Parse ``#RRGGBB``, ``#RRGGBBAA`` or ``transparent``."""
    text = node.get(key, "string", default)
    if text == "transparent":
        return (0, 0, 0, 0)
    hexpart = text[1:] if text.startswith("#") else ""
    if len(hexpart) in (6, 8):
        try:
            rgba = [int(hexpart[i:i + 2], 16) for i in range(0, len(hexpart), 2)]
        except ValueError:
            rgba = []
        if rgba:
            return tuple(rgba + [255] * (4 - len(rgba)))  # type: ignore[return-value]
    raise Node(text, node.file, node.child_path(key)).error(
        f"is '{text}', expected a colour '#RRGGBB', '#RRGGBBAA' or 'transparent'"
    )


def read_affine(node: Node, defaults: Affine = Affine()) -> Affine:
    """Read the optional affine fields of a bone or deform key."""
    return Affine(*(node.get(f, "number", getattr(defaults, f)) for f in AFFINE_FIELDS))


def _unique(nodes: list[Node], what: str) -> dict[str, Node]:
    seen: dict[str, Node] = {}
    for n in nodes:
        name = n.get("name", "string")
        if name in seen:
            raise DuplicateNameError(
                f"{n.path}.name '{name}' is already the name of {seen[name].path}; "
                f"give every {what} its own name", file=n.file)
        seen[name] = n
    return seen


def _sort_bones(bones: dict[str, BoneData], nodes: dict[str, Node], file: str) -> tuple[BoneData, ...]:
    order: list[BoneData] = []
    state: dict[str, int] = {}  # 1 = visiting, 2 = done
    for start in bones:
        chain: list[str] = []
        name: str | None = start
        while name is not None and state.get(name) != 2:
            if state.get(name) == 1:
                cycle = chain[chain.index(name):] + [name]
                raise CycleError(
                    f"{nodes[name].path}.parent: bones form a cycle ({' -> '.join(cycle)}); "
                    "make one of them a root (parent null) or re-parent it", file=file)
            state[name] = 1
            chain.append(name)
            name = bones[name].parent
        for n in reversed(chain):
            state[n] = 2
            order.append(bones[n])
    return tuple(order)


def project_folder(rig_path: Path) -> Path:
    """The folder a rig's images must stay in: the project holding its ``rigs/`` folder.

    For ``PROJECT/rigs/NAME/rig.json`` that is ``PROJECT`` (so a rig may keep its
    images in a shared ``PROJECT/sample_parts/``); a rig outside any ``rigs/``
    folder may only use images in and below its own folder.
    """
    real = Path(os.path.realpath(rig_path))
    for parent in real.parents:
        if parent.name == "rigs":
            return parent.parent
    return real.parent


def resolve_image(root: Path, rel: str, node: Node) -> Path:
    """Resolve an image path inside ``root``; refuse anything that leaves it."""
    if not rel:
        raise node.error("is empty, expected an image path")
    p = Path(rel)
    if p.is_absolute() or rel.startswith(("/", "\\")) or (len(rel) > 1 and rel[1] == ":"):
        raise node.error(f"'{rel}' is an absolute path; give a path relative to the image root "
                         f"({root})", ImageError)
    if ".." in p.parts:
        raise node.error(f"'{rel}' leaves the image root with '..'; keep images inside {root}",
                         ImageError)
    full = root / p
    if not is_inside(full, root):
        real = os.path.realpath(full)
        raise node.error(f"'{rel}' resolves outside the image root (a symlink to {real}); "
                         f"copy the image into {root}", ImageError)
    if not full.exists():
        raise node.error(f"image '{rel}' does not exist in {root}; check the file name", ImageError)
    if not full.is_file():
        raise node.error(f"image '{rel}' is not a file", ImageError)
    return full


def probe_image(path: Path, node: Node) -> tuple[int, int]:
    """Decode ``path`` completely (as the renderer will); return ``(width, height)``.

    Refuses an image over `MAX_IMAGE_PIXELS` (before decoding it), a file that
    is not a complete image (a bad CRC, pixel data that ends early), and pixel
    modes that cannot be converted exactly (see `sakuga_render.part_images`).
    """
    from .part_images import ImageTooLarge, UnreadableImage, decode_rgba

    try:
        return decode_rgba(path, MAX_IMAGE_PIXELS, keep=True).size  # kept for the renderer
    except ImageTooLarge as exc:
        if exc.size is None:
            raise node.error(f"image '{path.name}' is too large to decode safely; scale it down",
                             ImageError) from None
        w, h = exc.size
        raise node.error(f"image '{path.name}' is {w}x{h} pixels, over the limit of "
                         f"{MAX_IMAGE_PIXELS} pixels; scale it down", ImageError) from None
    except UnreadableImage as exc:
        raise node.error(f"'{path.name}' is not a readable image ({exc}); export it again as "
                         "PNG", ImageError) from None


#: The vowels a vowel mouth must draw (``n``, the lips closed, may be its closed drawing).
NEEDED_VOWELS = ("a", "i", "u", "e", "o")


def _vowel_drawings(vn: Node, root: Path, size: tuple[int, int]) -> list[Drawing]:
    """A mouth part's vowel drawings, ``drawings.vowels``: ``{"a": IMAGE, ...}``, each of
    `NEEDED_VOWELS` (``n`` optional), each the size of the part's drawings."""
    out = []
    for key in vn.value:
        if key not in VOWELS:
            raise vn.error(f"has '{key}', which is not a vowel; name the drawings "
                           f"{', '.join(VOWELS)} (n: the lips closed){did_you_mean(key, VOWELS)}")
    for vowel in VOWELS:
        if vowel not in vn.value:
            if vowel in NEEDED_VOWELS:
                raise vn.error(f"has no '{vowel}' drawing; give a drawing for each of "
                               f"{', '.join(NEEDED_VOWELS)} (n is optional: the closed drawing)")
            continue
        rel = vn.get(vowel, "string")
        inode = Node(rel, vn.file, vn.child_path(vowel))
        full = resolve_image(root, rel, inode)
        got = probe_image(full, inode)
        if got != size:
            raise inode.error(f"image is {got[0]}x{got[1]} but the part's drawings are "
                              f"{size[0]}x{size[1]}; draw the vowel mouths on canvases of the "
                              "same size", ImageError)
        out.append(Drawing(0.0, full, got, vowel))
    vn.finish()
    return out


def load_rig(path: str | Path) -> Rig:
    """Load and validate ``rig.json``; raise a one-line `SakugaError` on bad input."""
    path = Path(path)
    doc = Node(load_json(path), path)
    doc.expect("object")
    doc.header(RIG_SCHEMA, RIG_VERSION)
    name = doc.get("name", "string", path.parent.name)

    cn = doc.node("canvas", "object")
    width = cn.get("width", "integer")
    height = cn.get("height", "integer")
    for key, val in (("width", width), ("height", height)):
        if not 1 <= val <= limits.MAX_CANVAS_SIDE:
            raise Node(val, path, f"canvas.{key}").error(
                f"is {val}, expected 1..{limits.MAX_CANVAS_SIDE} pixels")
    if width * height > limits.MAX_CANVAS_PIXELS:
        raise Node(cn.value, path, "canvas").error(
            f"is {width}x{height} ({width * height} pixels), over the limit of "
            f"{limits.MAX_CANVAS_PIXELS} pixels (8192x8192); make the canvas smaller")
    fps = cn.get("fps", "integer", FPS)
    if fps != FPS:
        raise Node(fps, path, "canvas.fps").error(
            f"is {fps}; the output timeline is 24 fps, set it to 24")
    background = parse_colour(cn, "background", "transparent")
    cn.finish()
    canvas = Canvas(width, height, fps, background)

    root_rel = doc.get("image_root", "string", ".")
    root_node = Node(root_rel, path, "image_root")
    if Path(root_rel).is_absolute() or root_rel.startswith(("/", "\\")):
        raise root_node.error(f"'{root_rel}' is an absolute path; give a folder relative to the "
                              "rig file", ImageError)
    image_root = Path(os.path.normpath(path.parent / root_rel))
    project = project_folder(path)
    real_root = Path(os.path.realpath(image_root))
    if real_root != project and project not in real_root.parents:
        raise root_node.error(f"'{root_rel}' leaves the project folder {project}; keep the part "
                              "images inside it", ImageError)
    if not image_root.is_dir():
        raise root_node.error(
            f"'{root_rel}' is not a folder next to the rig; point it at the part images")

    # bones
    bone_nodes = list(doc.elements("bones"))
    if not bone_nodes:
        raise SchemaError("bones is empty; a rig needs at least one bone", file=path)
    by_name = _unique(bone_nodes, "bone")
    bones: dict[str, BoneData] = {}
    for bname, n in by_name.items():
        parent = n.get("parent", "string", None, nullable=True)
        if parent is not None and parent not in by_name:
            raise ReferenceError_(
                f"{n.path}.parent '{parent}' is not a bone (bones: {', '.join(by_name)})"
                f"{did_you_mean(parent, by_name)}", file=path)
        bones[bname] = BoneData(bname, parent, read_affine(n))
        n.finish()
    sorted_bones = _sort_bones(bones, by_name, str(path))

    # parameters
    param_nodes = list(doc.elements("parameters", []))
    params: dict[str, Parameter] = {}
    for pname, n in _unique(param_nodes, "parameter").items():
        lo = n.get("min", "number", 0.0)
        hi = n.get("max", "number", 1.0)
        if not lo < hi:
            raise n.error(f"min {lo} must be below max {hi}")
        default = n.get("default", "number", lo)
        if not lo <= default <= hi:
            raise n.error(f"default {default} is outside min..max ({lo}..{hi})")
        role = n.get("role", "string", None, nullable=True)
        if role is not None:
            role = Role(one_of(n, "role", [r.value for r in Role]))
        params[pname] = Parameter(pname, float(lo), float(hi), float(default), role)
        n.finish()

    def param_ref(n: Node, key: str) -> str:
        pname = n.get(key, "string")
        if pname not in params:
            raise ReferenceError_(
                f"{n.child_path(key)} '{pname}' is not a parameter of the rig "
                f"(parameters: {', '.join(params) or 'none'}){did_you_mean(pname, params)}",
                file=path)
        return pname

    # parts
    part_nodes = list(doc.elements("parts"))
    parts: list[tuple[float, int, PartData]] = []
    for idx, (pname, n) in enumerate(_unique(part_nodes, "part").items()):
        bone = n.get("bone", "string")
        if bone not in bones:
            raise ReferenceError_(
                f"{n.path}.bone '{bone}' is not a bone (bones: {', '.join(bones)})"
                f"{did_you_mean(bone, bones)}", file=path)
        drawings: list[Drawing] = []
        switch = None
        if n.has("image") and n.has("drawings"):
            raise n.error("has both 'image' and 'drawings'; keep one")
        if n.has("drawings"):
            dn = n.node("drawings", "object")
            switch = param_ref(dn, "parameter")
            for en in dn.elements("images"):
                at = en.get("at", "number")
                rel = en.get("image", "string")
                full = resolve_image(image_root, rel, Node(rel, path, en.child_path("image")))
                size = probe_image(full, Node(rel, path, en.child_path("image")))
                drawings.append(Drawing(float(at), full, size))
                en.finish()
            vn = dn.node("vowels", "object", None)
            dn.finish()
            if not drawings:
                raise dn.error("images is empty; list at least one drawing")
            for d, en in zip(drawings[1:], list(dn.elements("images"))[1:]):
                if d.size != drawings[0].size:
                    raise en.error(
                        f"image is {d.size[0]}x{d.size[1]} but the first drawing is "
                        f"{drawings[0].size[0]}x{drawings[0].size[1]}; draw all of a part's "
                        "drawings on canvases of the same size", ImageError)
            if vn is not None:
                if params[switch].role is not Role.MOUTH_OPEN:
                    raise vn.error(f"are vowel mouth drawings, but '{switch}' is not a mouth: "
                                   f"give parameter '{switch}' the role 'mouth_open', or remove "
                                   "vowels")
                drawings += _vowel_drawings(vn, image_root, drawings[0].size)
        else:
            rel = n.get("image", "string")
            inode = Node(rel, path, n.child_path("image"))
            full = resolve_image(image_root, rel, inode)
            drawings.append(Drawing(0.0, full, probe_image(full, inode)))
        w, h = drawings[0].size
        pivot = n.point("pivot", (w / 2.0, h / 2.0)) or (w / 2.0, h / 2.0)
        offset = n.point("offset", (0.0, 0.0)) or (0.0, 0.0)
        order = n.get("order", "number", 0)
        opacity = n.get("opacity", "number", 1.0)
        if not 0.0 <= opacity <= 1.0:
            raise Node(opacity, path, n.child_path("opacity")).error(
                f"is {opacity}, expected 0..1")
        blend = one_of(n, "blend", list(BLEND_MODES), "normal")
        clip_value = n.get("clip_to", ("string", "array"), [])
        clip_node = Node(clip_value, path, n.child_path("clip_to"))
        clip_to = (clip_value,) if isinstance(clip_value, str) else \
            tuple(c.expect("string") for c in clip_node.items())
        mask = None
        if n.has("mask"):
            rel = n.get("mask", "string")
            mnode = Node(rel, path, n.child_path("mask"))
            mask = resolve_image(image_root, rel, mnode)
            if probe_image(mask, mnode) != drawings[0].size:
                mw, mh = probe_image(mask, mnode)
                raise mnode.error(f"is {mw}x{mh} but the part's drawings are {w}x{h}; give a "
                                  "mask the size of the drawings", ImageError)
        deform_param = None
        keys: list[DeformKey] = []
        if n.has("deform"):
            dfn = n.node("deform", "object")
            deform_param = param_ref(dfn, "parameter")
            last = None
            for kn in dfn.elements("keys"):
                at = kn.get("at", "number")
                if last is not None and at < last:
                    raise kn.error(f"at {at} comes after {last}; sort the deform keys by 'at'")
                last = at
                keys.append(DeformKey(float(at), read_affine(kn)))
                kn.finish()
            dfn.finish()
        n.finish()
        parts.append((float(order), idx, PartData(
            pname, bone, tuple(drawings), switch, (float(pivot[0]), float(pivot[1])),
            (float(offset[0]), float(offset[1])), float(order), float(opacity),
            deform_param, tuple(keys), blend, clip_to, mask)))
    doc.finish()
    for pname in params:
        own = {d.vowel for _, _, p in parts if p.switch_parameter == pname for d in p.drawings}
        vowels = tuple(v for v in VOWELS if v in own)
        if vowels:
            params[pname] = replace(params[pname], vowels=vowels)
    for pname, n in _unique(param_nodes, "parameter").items():
        role = params[pname].role
        if role in (Role.GAZE, Role.BROW) and not any(
                pname in (p.switch_parameter, p.deform_parameter) for _, _, p in parts):
            what = "a pupil or iris part" if role is Role.GAZE else "a brow part"
            raise Node(role.value, path, n.child_path("role")).error(
                f"is '{role.value}' but no part moves with '{pname}'; add {what} whose deform "
                f"(or drawings) names parameter '{pname}', or remove the role")
    parts.sort(key=lambda t: (t[0], t[1]))
    drawn_before: set[str] = set()
    for _, idx, part in parts:
        for base in part.clip_to:
            if base not in drawn_before:
                node = Node(base, path, f"parts[{idx}].clip_to")
                if base in (p.name for _, _, p in parts):
                    raise node.error(f"'{base}' is drawn after '{part.name}'; a part is clipped "
                                     "to parts drawn before it (give it a lower order)")
                raise node.error(f"'{base}' is not a part{did_you_mean(base, drawn_before)}",
                                 ReferenceError_)
        drawn_before.add(part.name)
    return Rig(name, path, canvas, sorted_bones, tuple(params.values()),
               tuple(p for _, _, p in parts))
