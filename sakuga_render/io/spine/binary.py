"""Reading Spine binary skeletons (``.skel``) of Spine 3.8, 4.0, 4.1, 4.2 and 4.3.

A ``.skel`` holds the same data as the editor's JSON export of the same
project, in a compact byte layout that changed with each editor version. The
reader decodes it into the JSON document the editor would have written for that
version (every field under its JSON name, binary-only details such as the
hash as the JSON export writes them), which the skeleton stages then read as
they read a ``.json``: one definition of every rule (defaults, curves, draw
order offsets, deform offsets), the same warnings for what sakuga_render does
not render, and ``export-spine`` can write the result back as JSON.

The layout (from Spine's "binary export format" and the official runtimes'
``SkeletonBinary`` of each version; no runtime code is used):

* numbers are big-endian; ``varint``: 7 bits a byte, low bits first, at most 5
  bytes (a signed 32-bit result, as the runtimes read it), ``zigzag`` for the
  few signed ones; ``float``: IEEE float32; a string: its UTF-8 byte count + 1
  as a varint (0: none, 1: empty) and the bytes; a string reference: a varint
  index + 1 into the file's string table (4.x and 3.8);
* the header: the hash (3.8: a string; 4.x: 8 bytes, written in JSON as
  base64), the editor version (``"4.2.22"``: it chooses the reader), the
  bounds, 4.2's reference scale, and the nonessential data (fps, images and
  audio folders) when the export kept it;
* then the string table, bones, slots, IK, transform, path and (4.2) physics
  constraints, the default skin and the other skins with their attachments,
  events, and animations: slot, bone, IK, transform, path, (4.2) physics,
  deform/sequence, draw order and event timelines.

4.3 (written from spine-core 4.3.13's ``SkeletonBinary``, npm) lists every
constraint in one list with a type byte, and is decoded into the 4.3 JSON layout
(``constraints``), so what the 4.3 JSON reader refuses (sliders, IK ``volume``,
inverse clipping, linked meshes from another slot) a 4.3 ``.skel`` is refused
the same way. It is verified on files the tests' encoder wrote, which
spine-core 4.3.13 read and posed as this reader does, not on editor exports.

Each version's differences live in one `_Reader` subclass (`_Reader38`,
`_Reader40`, `_Reader41`, `_Reader42`, `_Reader43`). A truncated or damaged file, a version
we do not read, or counts larger than the bytes left could hold: one line
naming the file, the section and the fix (a `SchemaError`); nothing is
allocated for a count before the bytes for it are known to be there.
"""

from __future__ import annotations

import base64
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import SakugaError, SchemaError

#: File name endings of a binary skeleton (``.skel.bytes``: Unity's name for it).
SKEL_SUFFIXES = (".skel", ".skel.bytes")
#: The editor versions whose binary layout this module reads.
VERSIONS = ((3, 8), (4, 0), (4, 1), (4, 2), (4, 3))
#: A .skel larger than this is refused before it is read (the official examples are < 1 MiB).
MAX_SKEL_BYTES = 512 * 1024 * 1024

INHERIT = ("normal", "onlyTranslation", "noRotationOrReflection", "noScale",
           "noScaleOrReflection")
BLEND = ("normal", "additive", "multiply", "screen")
POSITION_MODES = ("fixed", "percent")
SPACING_MODES = ("length", "fixed", "percent", "proportional")
ROTATE_MODES = ("tangent", "chain", "chainScale")
ATTACHMENTS = ("region", "boundingbox", "mesh", "linkedmesh", "path", "point", "clipping")
SEQUENCE_MODES = ("hold", "once", "loop", "pingpong", "onceReverse", "loopReverse",
                  "pingpongReverse")
PHYSICS_TIMELINES = {0: "inertia", 1: "strength", 2: "damping", 4: "mass", 5: "wind",
                     6: "gravity", 7: "mix", 8: "reset"}
#: 4.3: how a constraint changes scaleY with scaleX (IK, physics)
SCALE_Y_MODES = ("none", "uniform", "volume")
#: 4.3: the bone properties a transform constraint or a slider maps, by their binary index
PROPERTIES = ("rotate", "x", "y", "scaleX", "scaleY", "shearY")
PHYSICS_GLOBALS = ("inertia", "strength", "damping", "mass", "wind", "gravity", "mix")
_VERSION = re.compile(r"^(\d{1,3})\.(\d{1,3})(\.[0-9A-Za-z._-]{0,32})?$")
_F32 = struct.Struct(">f")
_I32 = struct.Struct(">i")


def is_skel(path: str | Path) -> bool:
    """Whether ``path`` names a binary skeleton (by its name: ``.skel``, ``.skel.bytes``)."""
    return Path(path).name.lower().endswith(SKEL_SUFFIXES)


def skel_stem(path: Path) -> str:
    """The skeleton's name without ``.skel`` / ``.skel.bytes`` (``hero-pro.skel`` -> ``hero-pro``)."""
    name = path.name
    for suffix in sorted(SKEL_SUFFIXES, key=len, reverse=True):
        if name.lower().endswith(suffix):
            return name[:-len(suffix)]
    return path.stem


def _shortest(value: float) -> float:
    """A float32 as the shortest decimal that reads back as the same float32 (0.05, not
    0.05000000074505806), as the editor's JSON export writes it."""
    return float(str(np.float32(value)))


class _Input:
    """A cursor over the file's bytes that knows which section it is in (for messages)."""

    def __init__(self, data: bytes, file: Path, version: str = ""):
        self.data, self.file, self.version = data, file, version
        self.pos = 0
        self.where = "the header"
        self.strings: list[str] = []

    # -- errors
    def truncated(self) -> SchemaError:
        return SchemaError(f"is truncated: the file ends (byte {len(self.data)}) inside "
                           f"{self.where}; copy the file again or export it again from Spine",
                           file=self.file)

    def damaged(self, what: str) -> SchemaError:
        kind = f"a Spine {self.version} binary skeleton" if self.version else "a Spine binary skeleton"
        return SchemaError(f"{self.where} (byte {self.pos}): {what}; the file is damaged or not "
                           f"{kind} as its header says (export it again from Spine)",
                           file=self.file)

    def need(self, n: int) -> None:
        if n < 0 or self.pos + n > len(self.data):
            raise self.truncated()

    @property
    def left(self) -> int:
        return len(self.data) - self.pos

    # -- values
    def byte(self) -> int:
        self.need(1)
        b = self.data[self.pos]
        self.pos += 1
        return b - 256 if b > 127 else b

    def ubyte(self) -> int:
        self.need(1)
        self.pos += 1
        return self.data[self.pos - 1]

    def bool(self) -> bool:
        return self.ubyte() != 0

    def int32(self) -> int:
        self.need(4)
        v = _I32.unpack_from(self.data, self.pos)[0]
        self.pos += 4
        return int(v)

    def varint(self) -> int:
        """A varint as the runtimes read it: a signed 32-bit result (a negative draw order
        offset is written as a 5-byte varint)."""
        result, shift = 0, 0
        for _ in range(5):
            b = self.ubyte()
            result |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                break
        result &= 0xFFFFFFFF
        return result - (1 << 32) if result >= 1 << 31 else result

    def zigzag(self) -> int:
        v = self.varint() & 0xFFFFFFFF
        return (v >> 1) ^ -(v & 1)

    def count(self, what: str, size: int = 1) -> int:
        """A count of items of at least ``size`` bytes each, checked against the bytes left."""
        n = self.varint()
        if n < 0 or n * size > self.left:
            raise SchemaError(f"is truncated or damaged: {self.where} (byte {self.pos}) counts "
                              f"{n} {what} items, more than the {self.left} bytes left could "
                              "hold; copy the file again or export it again from Spine",
                              file=self.file)
        return n

    def index(self, what: str, limit: int) -> int:
        i = self.varint()
        if not 0 <= i < limit:
            raise self.damaged(f"{what} index {i} is out of range (the skeleton has {limit})")
        return i

    def f32(self) -> float:
        self.need(4)
        v = _F32.unpack_from(self.data, self.pos)[0]
        self.pos += 4
        return _shortest(v)

    def f32s(self, n: int) -> list[float]:
        self.need(4 * n)
        arr = np.frombuffer(self.data, ">f4", n, self.pos)
        self.pos += 4 * n
        return [float(str(v)) for v in arr]

    def string(self) -> str | None:
        n = self.varint()
        if n <= 1:
            if n < 0:
                raise self.damaged(f"a string of {n} bytes")
            return None if n == 0 else ""
        self.need(n - 1)
        raw = self.data[self.pos:self.pos + n - 1]
        self.pos += n - 1
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise self.damaged("a string that is not UTF-8") from None

    def name(self, what: str) -> str:
        s = self.string()
        if not s:
            raise self.damaged(f"{what} has no name")
        return s

    def ref(self) -> str | None:
        i = self.varint()
        if i == 0:
            return None
        if not 0 < i <= len(self.strings):
            raise self.damaged(f"string reference {i} is not in the string table "
                               f"({len(self.strings)} strings)")
        return self.strings[i - 1]

    def ref_name(self, what: str) -> str:
        s = self.ref()
        if not s:
            raise self.damaged(f"{what} has no name")
        return s

    def color(self) -> str:
        """An RGBA8888 int as JSON's ``RRGGBBAA``."""
        return f"{self.int32() & 0xFFFFFFFF:08x}"


def _hex_rgb(value: int) -> str:
    return f"{value & 0xFFFFFF:06x}"


class _Reader:
    """The layout shared by every version; subclasses override what their version changed.
    `document` returns the JSON document of the skeleton."""

    version: tuple[int, int] = (0, 0)

    def __init__(self, inp: _Input):
        self.inp = inp
        self.nonessential = False
        self.bones: list[str] = []
        self.slots: list[str] = []
        self.iks: list[str] = []
        self.transforms: list[str] = []
        self.paths: list[dict] = []
        self.physics: list[str] = []
        self.skins: list[str] = []
        self.events: list[tuple[str, dict]] = []
        self.slot_index = 0  # the slot whose attachments are being read

    # -- the whole file
    def document(self) -> dict[str, Any]:
        inp = self.inp
        doc: dict[str, Any] = {"skeleton": self.header()}
        inp.where = "the string table"
        for _ in range(inp.count("string")):
            s = inp.string()
            if not s:
                raise inp.damaged("an empty string in the string table")
            inp.strings.append(s)
        doc["bones"] = [self.bone(i) for i in range(self._count("bones", "bone"))]
        if not doc["bones"]:
            raise inp.damaged("the skeleton has no bones")
        doc["slots"] = [self.slot(i) for i in range(self._count("slots", "slot"))]
        self.read_constraints(doc)
        skins = self.read_skins()
        if skins:
            doc["skins"] = skins
        events = self.read_events()
        if events:
            doc["events"] = events
        inp.where = "the animations"
        animations = {}
        for i in range(inp.count("animation")):
            inp.where = f"animation {i}"
            name = inp.name("an animation")
            if name in animations:
                raise inp.damaged(f"a second animation is named '{name}'")
            inp.where = f"animation '{name}'"
            animations[name] = self.animation()
        if animations:
            doc["animations"] = animations
        self.after_animations(doc, list(animations))
        if inp.left:
            inp.where = "the end of the file"
            raise inp.damaged(f"{inp.left} bytes follow the last animation")
        return doc

    def read_constraints(self, doc: dict[str, Any]) -> None:
        """The constraint lists, one per kind (4.3: one list, `_Reader43`)."""
        for key, read in (("ik", self.ik), ("transform", self.transform), ("path", self.path),
                          ("physics", self.physics_constraint)):
            if key == "physics" and self.version < (4, 2):
                continue
            items = [read(i) for i in range(self._count(f"{key} constraints", "constraint"))]
            if items:
                doc[key] = items

    def after_animations(self, doc: dict[str, Any], animations: list[str]) -> None:
        """What follows the animations (4.3: each slider's animation)."""

    def _count(self, section: str, what: str) -> int:
        self.inp.where = f"the {section}"
        return self.inp.count(what)

    # -- header
    def hash(self) -> str | None:
        raw = self.inp.data[:8]
        self.inp.pos = 8
        return base64.b64encode(raw).decode().rstrip("=") if any(raw) else None

    def header(self) -> dict[str, Any]:
        inp = self.inp
        head: dict[str, Any] = {}
        h = self.hash()
        if h is not None:
            head["hash"] = h
        head["spine"] = inp.string()
        bounds = [inp.f32() for _ in range(4)]
        if bounds[2] or bounds[3]:  # no size: the skeleton's bounds were never computed
            head.update(zip(("x", "y", "width", "height"), bounds))
        if self.version >= (4, 2):
            head["referenceScale"] = inp.f32()
        self.nonessential = inp.bool()
        if self.nonessential:
            head["fps"] = inp.f32()
            for key in ("images", "audio"):
                value = inp.string()
                if value is not None:
                    head[key] = value
        return head

    # -- bones and slots
    def bone(self, i: int) -> dict[str, Any]:
        inp = self.inp
        inp.where = f"bones[{i}]"
        b: dict[str, Any] = {"name": inp.name("a bone")}
        if i > 0:
            b["parent"] = self.bones[inp.index("the parent bone", i)]
        for key in ("rotation", "x", "y", "scaleX", "scaleY", "shearX", "shearY"):
            b[key] = inp.f32()
        self.length_and_inherit(b)
        b["skin"] = inp.bool()
        if self.nonessential:
            b["color"] = inp.color()
            self.bone_nonessential(b)
        self._unique(self.bones, b["name"], "bone")
        return b

    def _unique(self, names: list[str], name: str, what: str) -> None:
        """Add ``name`` to ``names`` (a second ``what`` of that name: the file is damaged)."""
        if name in names:
            raise self.inp.damaged(f"a second {what} is named '{name}'")
        names.append(name)

    def length_and_inherit(self, b: dict[str, Any]) -> None:
        b["length"] = self.inp.f32()
        self.inherit(b)

    def inherit(self, b: dict[str, Any]) -> None:
        b["transform"] = self._mode(INHERIT, "transform mode")

    def bone_nonessential(self, b: dict[str, Any]) -> None:
        pass

    def slot(self, i: int) -> dict[str, Any]:
        inp = self.inp
        inp.where = f"slots[{i}]"
        s: dict[str, Any] = {"name": inp.name("a slot")}
        s["bone"] = self.bones[inp.index("the slot's bone", len(self.bones))]
        s["color"] = inp.color()
        dark = inp.int32()
        if dark != -1:
            s["dark"] = _hex_rgb(dark)
        attachment = inp.ref()
        if attachment is not None:
            s["attachment"] = attachment
        s["blend"] = self._mode(BLEND, "blend mode")
        self.slot_nonessential(s)
        self._unique(self.slots, s["name"], "slot")
        return s

    def slot_nonessential(self, s: dict[str, Any]) -> None:
        pass

    # -- constraints
    def constraint_head(self, i: int, kind: str, skin_first: bool = True) -> dict[str, Any]:
        inp = self.inp
        inp.where = f"{kind} constraints[{i}]"
        c: dict[str, Any] = {"name": inp.name(f"a {kind} constraint"), "order": inp.varint()}
        if skin_first:
            c["skin"] = inp.bool()
        c["bones"] = [self.bones[inp.index("a constrained bone", len(self.bones))]
                      for _ in range(inp.count("bone"))]
        return c

    def ik(self, i: int) -> dict[str, Any]:
        inp = self.inp
        c = self.constraint_head(i, "ik")
        c["target"] = self.bones[inp.index("the target bone", len(self.bones))]
        c["mix"] = inp.f32()
        c["softness"] = inp.f32()
        c["bendPositive"] = inp.byte() >= 0
        c["compress"], c["stretch"], c["uniform"] = inp.bool(), inp.bool(), inp.bool()
        self.iks.append(c["name"])
        return c

    def transform(self, i: int) -> dict[str, Any]:
        inp = self.inp
        c = self.constraint_head(i, "transform")
        c["target"] = self.bones[inp.index("the target bone", len(self.bones))]
        c["local"], c["relative"] = inp.bool(), inp.bool()
        for key in ("rotation", "x", "y", "scaleX", "scaleY", "shearY"):
            c[key] = inp.f32()
        for key in self.transform_mixes:
            c[key] = inp.f32()
        self.transforms.append(c["name"])
        return c

    transform_mixes: tuple[str, ...] = ("mixRotate", "mixX", "mixY", "mixScaleX", "mixScaleY",
                                        "mixShearY")
    path_mixes: tuple[str, ...] = ("mixRotate", "mixX", "mixY")

    def path(self, i: int) -> dict[str, Any]:
        inp = self.inp
        c = self.constraint_head(i, "path")
        c["target"] = self.slots[inp.index("the target slot", len(self.slots))]
        c["positionMode"] = self._mode(POSITION_MODES[:2], "position mode")
        c["spacingMode"] = self._mode(self.spacing_modes, "spacing mode")
        c["rotateMode"] = self._mode(ROTATE_MODES, "rotate mode")
        c["rotation"] = inp.f32()
        self.path_values(c)
        self.paths.append(c)
        return c

    spacing_modes: tuple[str, ...] = SPACING_MODES

    def _mode(self, names: tuple[str, ...], what: str, k: int | None = None) -> str:
        """``names[k]`` of a mode read as a varint (or given), checked."""
        k = self.inp.varint() if k is None else k
        if not 0 <= k < len(names):
            raise self.inp.damaged(f"{what} {k} is unknown (0-{len(names) - 1})")
        return names[k]

    def path_values(self, c: dict[str, Any]) -> None:
        c["position"], c["spacing"] = self.inp.f32(), self.inp.f32()
        for key in self.path_mixes:
            c[key] = self.inp.f32()

    def physics_constraint(self, i: int) -> dict[str, Any]:
        raise AssertionError("physics constraints are read from 4.2 on")

    # -- skins and attachments
    def attachment(self, key: str) -> dict[str, Any]:
        raise NotImplementedError  # each version's layout

    def deform_keys(self, frames: int) -> list[dict[str, Any]]:
        raise NotImplementedError  # each version's layout

    def read_skins(self) -> list[dict[str, Any]]:
        inp = self.inp
        skins = []
        inp.where = "the default skin"
        slot_count = inp.count("slot")
        if slot_count:
            skins.append(self.skin_attachments({"name": "default"}, slot_count))
            self.skins.append("default")
        inp.where = "the skins"
        for _ in range(inp.count("skin")):
            inp.where = f"skins[{len(skins)}]"
            skin: dict[str, Any] = {"name": self.skin_name()}
            if skin["name"] in self.skins:
                raise inp.damaged(f"a second skin is named '{skin['name']}'")
            self.skin_nonessential(skin)
            skin["bones"] = [self.bones[inp.index("a skin bone", len(self.bones))]
                             for _ in range(inp.count("bone"))]
            self.skin_constraints(skin)
            if not skin["bones"]:
                del skin["bones"]
            self.skins.append(skin["name"])
            skins.append(self.skin_attachments(skin, inp.count("slot")))
        return skins

    def skin_name(self) -> str:
        return self.inp.ref_name("a skin")

    def skin_nonessential(self, skin: dict[str, Any]) -> None:
        pass

    def skin_constraints(self, skin: dict[str, Any]) -> None:
        """The constraints a skin adds: a list per kind (4.3: one list, `_Reader43`)."""
        inp = self.inp
        for key, names in self.skin_constraint_lists():
            listed = [names[inp.index(f"a skin {key} constraint", len(names))]
                      for _ in range(inp.count(f"{key} constraint"))]
            if listed:
                skin[key] = listed

    def skin_constraint_lists(self) -> list[tuple[str, list]]:
        return [("ik", self.iks), ("transform", self.transforms),
                ("path", [p["name"] for p in self.paths])]

    def skin_attachments(self, skin: dict[str, Any], slot_count: int) -> dict[str, Any]:
        inp = self.inp
        where = inp.where
        attachments: dict[str, dict[str, Any]] = {}
        for _ in range(slot_count):
            inp.where = where
            self.slot_index = inp.index("a skin slot", len(self.slots))
            slot = self.slots[self.slot_index]
            entries = attachments.setdefault(slot, {})
            for _ in range(inp.count("attachment")):
                inp.where = f"{where} ('{skin['name']}'), slot '{slot}'"
                key = inp.ref_name("an attachment")
                inp.where = f"the attachment '{key}' of skin '{skin['name']}', slot '{slot}'"
                entries[key] = self.attachment(key)
        skin["attachments"] = attachments
        return skin

    def attachment_kind(self, code: int) -> str:
        if not 0 <= code < len(ATTACHMENTS):
            raise self.inp.damaged(f"attachment type {code} is unknown (0-{len(ATTACHMENTS) - 1})")
        return ATTACHMENTS[code]

    def vertices(self, a: dict[str, Any], count: int, weighted: bool) -> None:
        """``count`` vertices as JSON writes them: x, y per vertex, or per vertex its bone
        count and (bone, x, y, weight) per bone."""
        inp = self.inp
        if not weighted:
            a["vertices"] = inp.f32s(2 * count)
            return
        out: list[float] = []
        for _ in range(count):
            n = inp.count("vertex bone", 13)
            out.append(n)
            for _ in range(n):
                out.append(inp.index("a vertex bone", len(self.bones)))
                out.extend((inp.f32(), inp.f32(), inp.f32()))
        a["vertices"] = out

    def sequence(self) -> dict[str, int]:
        inp = self.inp
        return {"count": inp.varint(), "start": inp.varint(), "digits": inp.varint(),
                "setup": inp.varint()}

    def nonessential_color(self, a: dict[str, Any]) -> None:
        if self.nonessential:
            a["color"] = self.inp.color()

    # -- events
    def read_events(self) -> dict[str, dict[str, Any]]:
        inp = self.inp
        out: dict[str, dict[str, Any]] = {}
        inp.where = "the events"
        for i in range(inp.count("event")):
            inp.where = f"events[{i}]"
            name = self.event_name()
            e: dict[str, Any] = {"int": inp.zigzag(), "float": inp.f32()}
            string = inp.string()
            if string is not None:
                e["string"] = string
            audio = inp.string()
            if self.has_audio(audio):
                e["audio"] = audio
                e["volume"], e["balance"] = inp.f32(), inp.f32()
            if name in out:
                raise inp.damaged(f"a second event is named '{name}'")
            out[name] = e
            self.events.append((name, e))
        return out

    def event_name(self) -> str:
        return self.inp.ref_name("an event")

    def has_audio(self, audio: str | None) -> bool:
        return bool(audio)

    # -- animations
    def animation(self) -> dict[str, Any]:
        inp = self.inp
        where = inp.where
        self.timeline_count()
        an: dict[str, Any] = {}
        for key, read in self.timeline_sections():
            inp.where = f"{where}, {key} timelines"
            value = read()
            if value:
                an[key] = value
        inp.where = f"{where}, the draw order timeline"
        order = self.draw_order()
        if order:
            an["drawOrder"] = order
        self.draw_order_folders(an, where)
        inp.where = f"{where}, the event timeline"
        events = self.event_timeline()
        if events:
            an["events"] = events
        self.animation_nonessential(an)
        return an

    def timeline_sections(self) -> list[tuple[str, Any]]:
        """The timeline sections of an animation in file order: (JSON name, reader)."""
        return [("slots", self.slot_timelines), ("bones", self.bone_timelines),
                ("ik", self.ik_timelines), ("transform", self.transform_timelines),
                ("path", self.path_timelines), ("physics", self.physics_timelines),
                (self.deform_key, self.deform_timelines)]

    def draw_order_folders(self, an: dict[str, Any], where: str) -> None:
        """4.3's draw order folder timelines (`_Reader43`)."""

    def animation_nonessential(self, an: dict[str, Any]) -> None:
        """4.3's animation colour (`_Reader43`)."""

    def constraint_ref(self, kind: str, names: list[str]) -> str:
        """The name of the ``kind`` constraint a timeline names by index (4.3: an index
        into the one constraints list)."""
        return names[self.inp.index(f"a timeline's {kind} constraint", len(names))]

    deform_key = "attachments"

    def timeline_count(self) -> None:
        self.inp.varint()  # the number of timelines (4.x; the runtimes ignore it too)

    def owner_timelines(self, what: str, names: list[str], read, owner=None) -> dict[str, Any]:
        """Timelines grouped by owner (a slot, a bone, a path constraint): a count of owners,
        per owner its index and a count of its timelines, per timeline its type byte and key
        count, then what ``read(type, frames) -> (JSON name, keys)`` reads."""
        inp = self.inp
        out: dict[str, Any] = {}
        for _ in range(inp.count(what)):
            name = (owner() if owner else names[inp.index(f"a timeline's {what}", len(names))])
            tls = out.setdefault(name, {})
            for _ in range(inp.count(f"{what} timeline")):
                kind, frames = inp.byte(), inp.count("frame")
                name, keys = read(kind, frames)
                tls[name] = keys
        return out

    def slot_timelines(self) -> dict[str, Any]:
        return self.owner_timelines("slot", self.slots, self.slot_timeline)

    def draw_order(self, slots: list[str] | None = None) -> list[dict[str, Any]]:
        """Draw order keys; a slot is named by its index in ``slots`` (a 4.3 draw order
        folder's slots; else the skeleton's)."""
        inp = self.inp
        slots = self.slots if slots is None else slots
        out = []
        for _ in range(inp.count("draw order key", 5)):
            key: dict[str, Any] = {"time": inp.f32()}
            offsets = []
            for _ in range(inp.count("draw order offset", 2)):
                slot = slots[inp.index("a draw order slot", len(slots))]
                offsets.append({"slot": slot, "offset": inp.varint()})
            if offsets:
                key["offsets"] = offsets
            out.append(key)
        return out

    def event_timeline(self) -> list[dict[str, Any]]:
        inp = self.inp
        out = []
        for _ in range(inp.count("event key", 6)):
            key: dict[str, Any] = {"time": inp.f32()}
            name, data = self.events[inp.index("an event", len(self.events))]
            key["name"] = name
            key["int"], key["float"] = inp.zigzag(), inp.f32()
            string = self.event_string()
            if string is not None:
                key["string"] = string
            if "audio" in data:
                key["volume"], key["balance"] = inp.f32(), inp.f32()
            out.append(key)
        return out

    def event_string(self) -> str | None:
        return self.inp.string() if self.inp.bool() else None

    # 4.x curves: per key after the first, a curve type of the segment before it (0 linear,
    # 1 stepped, 2 Bezier: cx1, cy1, cx2, cy2 per value, absolute time and value)
    def curve4(self, key: dict[str, Any], values: int) -> None:
        kind = self.inp.byte()
        if kind == 1:
            key["curve"] = "stepped"
        elif kind == 2:
            key["curve"] = self.inp.f32s(4 * values)
        elif kind != 0:
            raise self.inp.damaged(f"curve type {kind} is unknown (0 linear, 1 stepped, "
                                   "2 bezier)")

    def keys4(self, frames: int, fields: tuple[str, ...],
              read=None) -> list[dict[str, Any]]:
        """A 4.x curve timeline: its Bezier count, then per key the time and ``fields`` (each a
        float, or what ``read(key)`` reads), and after every key but the first the curve of
        the segment leading to it."""
        inp = self.inp
        inp.count("bezier", 0)
        out: list[dict[str, Any]] = []
        for f in range(frames):
            key: dict[str, Any] = {"time": inp.f32()}
            if read is None:
                for field in fields:
                    key[field] = inp.f32()
            else:
                read(key)
            if f:
                self.curve4(out[-1], len(fields))
            out.append(key)
        return out

    def slot_timeline(self, kind: int, frames: int) -> tuple[str, list[dict[str, Any]]]:
        inp = self.inp
        if kind == 0:
            keys = []
            for _ in range(frames):
                key: dict[str, Any] = {"time": inp.f32()}
                key["name"] = inp.ref()
                keys.append(key)
            return "attachment", keys

        def rgb(key: dict[str, Any], field: str, alpha: bool) -> None:
            n = 4 if alpha else 3
            inp.need(n)
            key[field] = inp.data[inp.pos:inp.pos + n].hex()
            inp.pos += n

        def two(key: dict[str, Any], alpha: bool) -> None:
            rgb(key, "light", alpha)
            rgb(key, "dark", False)

        def alpha(key: dict[str, Any]) -> None:
            key["value"] = _shortest(inp.ubyte() / 255)

        layouts = {1: ("rgba", ("r", "g", "b", "a"), lambda k: rgb(k, "color", True)),
                   2: ("rgb", ("r", "g", "b"), lambda k: rgb(k, "color", False)),
                   3: ("rgba2", tuple("rgbargb"), lambda k: two(k, True)),
                   4: ("rgb2", tuple("rgbrgb"), lambda k: two(k, False)),
                   5: ("alpha", ("value",), alpha)}
        if kind not in layouts:
            raise inp.damaged(f"slot timeline type {kind} is unknown (0-5)")
        name, fields, read = layouts[kind]
        return name, self.keys4(frames, fields, read)

    bone_timeline_names = ("rotate", "translate", "translatex", "translatey", "scale", "scalex",
                           "scaley", "shear", "shearx", "sheary")

    def bone_timelines(self) -> dict[str, Any]:
        return self.owner_timelines("bone", self.bones, self.bone_timeline)

    def bone_timeline(self, kind: int, frames: int) -> tuple[str, list[dict[str, Any]]]:
        names = self.bone_timeline_names
        if not 0 <= kind < len(names):
            raise self.inp.damaged(f"bone timeline type {kind} is unknown (0-{len(names) - 1})")
        name = names[kind]
        fields = ("x", "y") if name in ("translate", "scale", "shear") else ("value",)
        return name, self.keys4(frames, fields)

    def ik_timelines(self) -> dict[str, Any]:
        inp = self.inp
        out: dict[str, Any] = {}
        for _ in range(inp.count("ik constraint")):
            name = self.constraint_ref("ik", self.iks)
            out[name] = self.ik_keys(inp.count("frame"))
        return out

    def ik_keys(self, frames: int) -> list[dict[str, Any]]:
        inp = self.inp

        def read(key: dict[str, Any]) -> None:
            key["mix"], key["softness"] = inp.f32(), inp.f32()

        def flags(key: dict[str, Any]) -> None:
            key["bendPositive"] = inp.byte() >= 0
            key["compress"], key["stretch"] = inp.bool(), inp.bool()

        inp.count("bezier", 0)
        out: list[dict[str, Any]] = []
        for f in range(frames):
            key: dict[str, Any] = {"time": inp.f32()}
            read(key)
            if f:
                self.curve4(out[-1], 2)
            flags(key)
            out.append(key)
        return out

    def transform_timelines(self) -> dict[str, Any]:
        inp = self.inp
        out: dict[str, Any] = {}
        for _ in range(inp.count("transform constraint")):
            name = self.constraint_ref("transform", self.transforms)
            out[name] = self.keys4(inp.count("frame"), self.transform_mixes)
        return out

    def path_timelines(self) -> dict[str, Any]:
        paths = [p["name"] for p in self.paths]
        return self.owner_timelines("path constraint", paths, self.path_timeline,
                                    lambda: self.constraint_ref("path", paths))

    def path_timeline(self, kind: int, frames: int) -> tuple[str, list[dict[str, Any]]]:
        if kind not in (0, 1, 2):
            raise self.inp.damaged(f"path timeline type {kind} is unknown (0-2)")
        name = ("position", "spacing", "mix")[kind]
        return name, self.path_keys(name, frames)

    def path_keys(self, name: str, frames: int) -> list[dict[str, Any]]:
        return self.keys4(frames, self.path_mixes if name == "mix" else ("value",))

    def physics_timelines(self) -> dict[str, Any]:
        return {}

    def deform_timelines(self) -> dict[str, Any]:
        inp = self.inp
        out: dict[str, Any] = {}
        for _ in range(inp.count("skin")):
            skin = self.skins[inp.index("a timeline's skin", len(self.skins))]
            slots = out.setdefault(skin, {})
            for _ in range(inp.count("slot")):
                slot = self.slots[inp.index("a timeline's slot", len(self.slots))]
                atts = slots.setdefault(slot, {})
                for _ in range(inp.count("attachment")):
                    att = inp.ref_name("a timeline's attachment")
                    self.attachment_timeline(atts, att)
        return out

    def attachment_timeline(self, atts: dict[str, Any], att: str) -> None:
        atts.setdefault(att, {})["deform"] = self.deform_keys(self.inp.count("frame"))

    def deform_values(self, key: dict[str, Any]) -> None:
        inp = self.inp
        end = inp.count("deform value", 4)
        if end:
            key["offset"] = inp.varint()
            key["vertices"] = inp.f32s(end)


class _Reader40(_Reader):
    """Spine 4.0: per-value Bezier curves with absolute control points, the timeline count
    before each animation, 4.x mixes (``mixRotate``, ``mixX``, ...)."""

    version = (4, 0)

    def attachment(self, key: str) -> dict[str, Any]:
        inp = self.inp
        a: dict[str, Any] = {}
        name = inp.ref()
        if name is not None and name != key:
            a["name"] = name
        name = name or key
        kind = self.attachment_kind(inp.byte())
        a["type"] = kind
        if kind == "region":
            path = inp.ref()
            if path is not None:
                a["path"] = path
            for field in ("rotation", "x", "y", "scaleX", "scaleY", "width", "height"):
                a[field] = inp.f32()
            a["color"] = inp.color()
            self.region_sequence(a)
        elif kind in ("boundingbox", "clipping"):
            if kind == "clipping":
                a["end"] = self.slots[inp.index("the clipping end slot", len(self.slots))]
            count = inp.count("vertex", 8)
            a["vertexCount"] = count
            self.vertices(a, count, inp.bool())
            self.nonessential_color(a)
        elif kind == "mesh":
            path = inp.ref()
            if path is not None:
                a["path"] = path
            a["color"] = inp.color()
            count = inp.count("vertex", 8)
            a["uvs"] = inp.f32s(2 * count)
            a["triangles"] = self.shorts()
            self.vertices(a, count, inp.bool())
            a["hull"] = inp.varint()
            self.mesh_sequence(a)
            if self.nonessential:
                a["edges"] = self.shorts()
                a["width"], a["height"] = inp.f32(), inp.f32()
        elif kind == "linkedmesh":
            path = inp.ref()
            if path is not None:
                a["path"] = path
            a["color"] = inp.color()
            skin = inp.ref()
            if skin is not None:
                a["skin"] = skin
            a["parent"] = inp.ref_name("a linked mesh's parent")
            a[self.linked_timelines_key] = inp.bool()
            self.mesh_sequence(a)
            if self.nonessential:
                a["width"], a["height"] = inp.f32(), inp.f32()
        elif kind == "path":
            a["closed"], a["constantSpeed"] = inp.bool(), inp.bool()
            count = inp.count("vertex", 8)
            a["vertexCount"] = count
            self.vertices(a, count, inp.bool())
            a["lengths"] = inp.f32s(count // 3)
            self.nonessential_color(a)
        elif kind == "point":
            a["rotation"], a["x"], a["y"] = inp.f32(), inp.f32(), inp.f32()
            self.nonessential_color(a)
        if kind == "region":
            del a["type"]
        return a

    linked_timelines_key = "deform"
    deform_key = "deform"  # 4.0 JSON keeps 3.x's deform.SKIN.SLOT.ATTACHMENT layout

    def attachment_timeline(self, atts: dict[str, Any], att: str) -> None:
        atts[att] = self.deform_keys(self.inp.count("frame"))

    def region_sequence(self, a: dict[str, Any]) -> None:
        pass

    def mesh_sequence(self, a: dict[str, Any]) -> None:
        pass

    def shorts(self) -> list[int]:
        inp = self.inp
        n = inp.count("index", 2)
        inp.need(2 * n)
        out = [int(v) for v in np.frombuffer(inp.data, ">i2", n, inp.pos)]
        inp.pos += 2 * n
        return out

    def deform_keys(self, frames: int) -> list[dict[str, Any]]:
        inp = self.inp
        inp.count("bezier", 0)
        out: list[dict[str, Any]] = []
        key: dict[str, Any] = {"time": inp.f32()}
        for f in range(frames):
            self.deform_values(key)
            out.append(key)
            if f == frames - 1:
                break
            key = {"time": inp.f32()}
            self.curve4(out[-1], 1)
        return out



class _Reader41(_Reader40):
    """Spine 4.1: image sequences on regions and meshes, sequence timelines (an attachment
    timeline's type byte), linked meshes' ``timelines``."""

    version = (4, 1)
    linked_timelines_key = "timelines"
    deform_key = "attachments"

    def optional_sequence(self, a: dict[str, Any]) -> None:
        if self.inp.bool():
            a["sequence"] = self.sequence()

    region_sequence = optional_sequence
    mesh_sequence = optional_sequence

    def attachment_timeline(self, atts: dict[str, Any], att: str) -> None:
        inp = self.inp
        kind, frames = inp.byte(), inp.count("frame")
        if kind == 0:
            atts.setdefault(att, {})["deform"] = self.deform_keys(frames)
        elif kind == 1:
            keys = []
            for _ in range(frames):
                key: dict[str, Any] = {"time": inp.f32()}
                mode_index = inp.int32()
                mode = mode_index & 0xF
                if mode >= len(SEQUENCE_MODES):
                    raise inp.damaged(f"sequence mode {mode} is unknown (0-6)")
                key["mode"], key["index"] = SEQUENCE_MODES[mode], mode_index >> 4
                key["delay"] = inp.f32()
                keys.append(key)
            atts.setdefault(att, {})["sequence"] = keys
        else:
            raise inp.damaged(f"attachment timeline type {kind} is unknown (0 deform, "
                              "1 sequence)")


class _Reader42(_Reader41):
    """Spine 4.2: flag bytes for optional constraint and attachment fields, physics
    constraints and timelines, ``inherit`` (a byte) and its timeline, the reference scale,
    skins and events named by strings, varint triangle indices."""

    version = (4, 2)

    def inherit(self, b: dict[str, Any]) -> None:
        b["inherit"] = self._mode(INHERIT, "inherit mode", self.inp.byte())

    def bone_nonessential(self, b: dict[str, Any]) -> None:
        icon = self.inp.string()
        if icon is not None:
            b["icon"] = icon
        b["visible"] = self.inp.bool()

    def slot_nonessential(self, s: dict[str, Any]) -> None:
        if self.nonessential:
            s["visible"] = self.inp.bool()

    def ik(self, i: int) -> dict[str, Any]:
        inp = self.inp
        c = self.constraint_head(i, "ik", skin_first=False)
        c["target"] = self.bones[inp.index("the target bone", len(self.bones))]
        flags = inp.ubyte()
        c["skin"] = bool(flags & 1)
        c["bendPositive"] = bool(flags & 2)
        c["compress"], c["stretch"], c["uniform"] = bool(flags & 4), bool(flags & 8), bool(flags & 16)
        c["mix"] = (inp.f32() if flags & 64 else 1.0) if flags & 32 else 0.0
        c["softness"] = inp.f32() if flags & 128 else 0.0
        self.iks.append(c["name"])
        return c

    def transform(self, i: int) -> dict[str, Any]:
        inp = self.inp
        c = self.constraint_head(i, "transform", skin_first=False)
        c["target"] = self.bones[inp.index("the target bone", len(self.bones))]
        flags = inp.ubyte()
        c["skin"], c["local"], c["relative"] = bool(flags & 1), bool(flags & 2), bool(flags & 4)
        for bit, key in ((8, "rotation"), (16, "x"), (32, "y"), (64, "scaleX"), (128, "scaleY")):
            c[key] = inp.f32() if flags & bit else 0.0
        flags = inp.ubyte()
        c["shearY"] = inp.f32() if flags & 1 else 0.0
        for bit, key in zip((2, 4, 8, 16, 32, 64), self.transform_mixes):
            c[key] = inp.f32() if flags & bit else 0.0
        self.transforms.append(c["name"])
        return c

    def path(self, i: int) -> dict[str, Any]:
        inp = self.inp
        c = self.constraint_head(i, "path")
        c["target"] = self.slots[inp.index("the target slot", len(self.slots))]
        flags = inp.ubyte()
        c["positionMode"] = POSITION_MODES[flags & 1]
        spacing, rotate = (flags >> 1) & 3, (flags >> 3) & 3
        if rotate >= len(ROTATE_MODES):
            raise inp.damaged(f"rotate mode {rotate} is unknown (0-2)")
        c["spacingMode"], c["rotateMode"] = SPACING_MODES[spacing], ROTATE_MODES[rotate]
        c["rotation"] = inp.f32() if flags & 128 else 0.0
        self.path_values(c)
        self.paths.append(c)
        return c

    def physics_constraint(self, i: int) -> dict[str, Any]:
        inp = self.inp
        inp.where = f"physics constraints[{i}]"
        c: dict[str, Any] = {"name": inp.name("a physics constraint"), "order": inp.varint()}
        self.physics_values(c)
        self.physics.append(c["name"])
        return c

    def physics_values(self, c: dict[str, Any]) -> None:
        """A physics constraint from its bone on (4.2 and 4.3)."""
        inp = self.inp
        c["bone"] = self.bones[inp.index("the physics bone", len(self.bones))]
        flags = inp.ubyte()
        c["skin"] = bool(flags & 1)
        for bit, key in ((2, "x"), (4, "y"), (8, "rotate"), (16, "scaleX"), (32, "shearX")):
            c[key] = inp.f32() if flags & bit else 0.0
        self.physics_scale_y(c)
        c["limit"] = inp.f32() if flags & 64 else 5000.0
        fps = inp.ubyte()
        if fps == 0:
            raise inp.damaged("a physics step of 0 frames per second")
        c["fps"] = fps
        c["inertia"], c["strength"], c["damping"] = inp.f32(), inp.f32(), inp.f32()
        mass_inverse = inp.f32() if flags & 128 else 1.0
        if mass_inverse == 0:
            raise inp.damaged("a physics constraint of infinite mass (inverse mass 0)")
        c["mass"] = _shortest(1 / mass_inverse)
        c["wind"], c["gravity"] = inp.f32(), inp.f32()
        flags = inp.ubyte()
        for bit, key in zip((1, 2, 4, 8, 16, 32, 64), PHYSICS_GLOBALS):
            if flags & bit:
                c[f"{key}Global"] = True
        c["mix"] = inp.f32() if flags & 128 else 1.0

    def physics_scale_y(self, c: dict[str, Any]) -> None:
        """4.3: the scaleY mode, which rides on scaleX."""

    def skin_name(self) -> str:
        return self.inp.name("a skin")

    def skin_nonessential(self, skin: dict[str, Any]) -> None:
        if self.nonessential:
            skin["color"] = self.inp.color()

    def skin_constraint_lists(self) -> list[tuple[str, list]]:
        return [*super().skin_constraint_lists(), ("physics", self.physics)]

    def attachment(self, key: str) -> dict[str, Any]:
        inp = self.inp
        flags = inp.ubyte()
        a: dict[str, Any] = {}
        if flags & 8:
            name = inp.ref()
            if name is not None and name != key:
                a["name"] = name
        kind = self.attachment_kind(flags & 7)
        a["type"] = kind
        if kind in ("region", "mesh", "linkedmesh"):
            if flags & 16:
                path = inp.ref()
                if path is not None:
                    a["path"] = path
            a["color"] = inp.color() if flags & 32 else "ffffffff"
            if flags & 64:
                a["sequence"] = self.sequence()
        if kind == "region":
            a["rotation"] = inp.f32() if flags & 128 else 0.0
            for field in ("x", "y", "scaleX", "scaleY", "width", "height"):
                a[field] = inp.f32()
            del a["type"]
        elif kind == "mesh":
            a["hull"] = inp.varint()
            count = inp.count("vertex", 8)
            self.vertices(a, count, bool(flags & 128))
            a["uvs"] = inp.f32s(2 * count)
            n = (2 * count - a["hull"] - 2) * 3  # a triangulated polygon's 2V - H - 2
            if n < 0:
                raise inp.damaged(f"a mesh of {count} vertices and a hull of {a['hull']}")
            if n > inp.left:  # a varint each
                raise inp.truncated()
            a["triangles"] = [inp.varint() for _ in range(n)]
            self.mesh_timeline_slots(a)
            if self.nonessential:
                a["edges"] = [inp.varint() for _ in range(inp.count("edge"))]
                a["width"], a["height"] = inp.f32(), inp.f32()
        elif kind == "linkedmesh":
            a["timelines"] = bool(flags & 128)
            self.linked_source_slot(a)
            skin = inp.varint()  # may be a skin read later: checked in read_skins
            if skin < 0:
                raise inp.damaged(f"linked mesh skin index {skin} is out of range")
            a["_skin_index"] = skin  # resolved once every skin is read (see read_skins)
            a[self.linked_key] = inp.ref_name("a linked mesh's source")
            if self.nonessential:
                a["width"], a["height"] = inp.f32(), inp.f32()
        elif kind in ("boundingbox", "clipping"):
            if kind == "clipping":
                a["end"] = self.slots[inp.index("the clipping end slot", len(self.slots))]
                self.clipping_flags(a, flags)
            count = inp.count("vertex", 8)
            a["vertexCount"] = count
            self.vertices(a, count, bool(flags & 16))
            self.nonessential_color(a)
        elif kind == "path":
            a["closed"], a["constantSpeed"] = bool(flags & 16), bool(flags & 32)
            count = inp.count("vertex", 8)
            a["vertexCount"] = count
            self.vertices(a, count, bool(flags & 64))
            a["lengths"] = inp.f32s(count // 3)
            self.nonessential_color(a)
        elif kind == "point":
            a["rotation"], a["x"], a["y"] = inp.f32(), inp.f32(), inp.f32()
            self.nonessential_color(a)
        return a

    linked_key = "parent"

    def mesh_timeline_slots(self, a: dict[str, Any]) -> None:
        """4.3: the other slots whose linked meshes take this mesh's timelines."""

    def linked_source_slot(self, a: dict[str, Any]) -> None:
        """4.3: the slot of a linked mesh's source mesh."""

    def clipping_flags(self, a: dict[str, Any], flags: int) -> None:
        """4.3: a clipping polygon's ``convex`` and ``inverse``."""

    def read_skins(self) -> list[dict[str, Any]]:
        skins = super().read_skins()
        for skin in skins:  # a linked mesh names its parent's skin by index
            for entries in skin["attachments"].values():
                for a in entries.values():
                    if "_skin_index" in a:
                        k = a.pop("_skin_index")
                        if k >= len(skins):
                            self.inp.where = f"skin '{skin['name']}'"
                            raise self.inp.damaged(f"a linked mesh names skin {k} of "
                                                   f"{len(skins)}")
                        if skins[k]["name"] != "default":
                            a["skin"] = skins[k]["name"]
        return skins

    def event_name(self) -> str:
        return self.inp.name("an event")

    def event_string(self) -> str | None:
        return self.inp.string()

    def bone_timeline(self, kind: int, frames: int) -> tuple[str, list[dict[str, Any]]]:
        if kind == 10:
            keys = []
            for _ in range(frames):
                key: dict[str, Any] = {"time": self.inp.f32()}
                key["inherit"] = self._mode(INHERIT, "inherit mode", self.inp.byte())
                keys.append(key)
            return "inherit", keys
        return super().bone_timeline(kind, frames)

    def ik_keys(self, frames: int) -> list[dict[str, Any]]:
        inp = self.inp
        inp.count("bezier", 0)
        out: list[dict[str, Any]] = []
        for f in range(frames):
            flags = inp.ubyte()
            key: dict[str, Any] = {"time": inp.f32()}
            key["mix"] = (inp.f32() if flags & 2 else 1.0) if flags & 1 else 0.0
            key["softness"] = inp.f32() if flags & 4 else 0.0
            key["bendPositive"] = bool(flags & 8)
            key["compress"], key["stretch"] = bool(flags & 16), bool(flags & 32)
            if f:  # the flags of a key give the curve of the segment before it
                if flags & 64:
                    out[-1]["curve"] = "stepped"
                elif flags & 128:
                    out[-1]["curve"] = inp.f32s(8)
            out.append(key)
        return out

    def physics_owner(self) -> str:
        """The physics constraint a timeline names: index + 1, 0 every constraint (JSON's
        ``""``)."""
        k = self.inp.varint() - 1
        if not -1 <= k < len(self.physics):
            raise self.inp.damaged(f"physics constraint index {k} is out of range")
        return self.physics[k] if k >= 0 else ""

    def physics_timelines(self) -> dict[str, Any]:
        inp = self.inp
        out: dict[str, Any] = {}
        for _ in range(inp.count("physics constraint")):
            tls = out.setdefault(self.physics_owner(), {})
            for _ in range(inp.count("physics timeline")):
                kind, frames = inp.byte(), inp.count("frame")
                if kind not in PHYSICS_TIMELINES:
                    raise inp.damaged(f"physics timeline type {kind} is unknown")
                name = PHYSICS_TIMELINES[kind]
                if name == "reset":
                    tls[name] = [{"time": inp.f32()} for _ in range(frames)]
                else:
                    tls[name] = self.keys4(frames, ("value",))
        return out


class _Reader43(_Reader42):
    """Spine 4.3: one constraints list (a type byte each, in update order, no ``order``); a
    transform constraint's property mappings; IK's and physics' scaleY modes; sliders; the
    bone's length after its inherit mode; a skin's constraints in one list; a mesh's timeline
    slots, a linked mesh's source slot, a clipping polygon's convex / inverse flags; slider
    and draw order folder timelines; an animation's colour (nonessential)."""

    version = (4, 3)
    linked_key = "source"

    def __init__(self, inp: _Input):
        super().__init__(inp)
        self.constraints: list[dict[str, Any]] = []

    def length_and_inherit(self, b: dict[str, Any]) -> None:
        self.inherit(b)
        b["length"] = self.inp.f32()

    def bone_nonessential(self, b: dict[str, Any]) -> None:
        inp = self.inp
        icon = inp.string()
        if icon is not None:
            b["icon"] = icon
        b["iconSize"], b["iconRotation"] = inp.f32(), inp.f32()
        b["visible"] = inp.bool()

    # -- constraints
    def read_constraints(self, doc: dict[str, Any]) -> None:
        inp = self.inp
        readers = {0: ("ik", self.ik43), 1: ("path", self.path43),
                   2: ("transform", self.transform43), 3: ("physics", self.physics43),
                   4: ("slider", self.slider43)}
        for i in range(self._count("constraints", "constraint")):
            inp.where = f"constraints[{i}]"
            name = inp.name("a constraint")
            kind = inp.byte()
            if kind not in readers:
                raise inp.damaged(f"constraint type {kind} is unknown (0-4)")
            key, read = readers[kind]
            inp.where = f"the {key} constraint '{name}'"
            if any(c["name"] == name for c in self.constraints):
                raise inp.damaged(f"a second constraint is named '{name}'")
            c: dict[str, Any] = {"type": key, "name": name}
            read(c)
            self.constraints.append(c)
            {"ik": self.iks, "transform": self.transforms, "physics": self.physics}.get(
                key, []).append(name)
            if key == "path":
                self.paths.append(c)
        if self.constraints:
            doc["constraints"] = self.constraints

    def _bones(self, c: dict[str, Any]) -> None:
        inp = self.inp
        c["bones"] = [self.bones[inp.index("a constrained bone", len(self.bones))]
                      for _ in range(inp.count("bone"))]

    def _bone(self, what: str) -> str:
        return self.bones[self.inp.index(what, len(self.bones))]

    def _scale_y(self, c: dict[str, Any], mode: int) -> None:
        if not 0 <= mode < len(SCALE_Y_MODES):
            raise self.inp.damaged(f"scaleY mode {mode} is unknown (0-2)")
        if mode:
            c["scaleY"] = SCALE_Y_MODES[mode]

    def ik43(self, c: dict[str, Any]) -> None:
        inp = self.inp
        self._bones(c)
        c["target"] = self._bone("the target bone")
        flags = inp.ubyte()
        c["skin"] = bool(flags & 1)
        if flags & 2:
            self._scale_y(c, inp.ubyte())
        c["bendPositive"] = not flags & 4
        c["compress"], c["stretch"] = bool(flags & 8), bool(flags & 16)
        c["mix"] = (inp.f32() if flags & 64 else 1.0) if flags & 32 else 0.0
        c["softness"] = inp.f32() if flags & 128 else 0.0

    def _property(self, what: str) -> str:
        k = self.inp.byte()
        if not 0 <= k < len(PROPERTIES):
            raise self.inp.damaged(f"{what} {k} is unknown (0-{len(PROPERTIES) - 1})")
        return PROPERTIES[k]

    def transform43(self, c: dict[str, Any]) -> None:
        inp = self.inp
        self._bones(c)
        c["source"] = self._bone("the source bone")
        flags = inp.ubyte()
        c["skin"] = bool(flags & 1)
        c["localSource"], c["localTarget"] = bool(flags & 2), bool(flags & 4)
        c["additive"], c["clamp"] = bool(flags & 8), bool(flags & 16)
        properties: dict[str, Any] = {}
        for _ in range(flags >> 5):
            name = self._property("transform property")
            if name in properties:
                raise inp.damaged(f"the property '{name}' is mapped twice")
            entry: dict[str, Any] = {"offset": inp.f32(), "to": {}}
            for _ in range(inp.ubyte()):
                to = self._property("transform target property")
                if to in entry["to"]:
                    raise inp.damaged(f"'{name}' is mapped to '{to}' twice")
                entry["to"][to] = {"offset": inp.f32(), "max": inp.f32(), "scale": inp.f32()}
            properties[name] = entry
        c["properties"] = properties
        flags = inp.ubyte()
        for bit, key in zip((1, 2, 4, 8, 16, 32),
                            ("rotation", "x", "y", "scaleX", "scaleY", "shearY")):
            c[key] = inp.f32() if flags & bit else 0.0
        flags = inp.ubyte()
        for bit, key in zip((1, 2, 4, 8, 16, 32), self.transform_mixes):
            c[key] = inp.f32() if flags & bit else 0.0

    def path43(self, c: dict[str, Any]) -> None:
        inp = self.inp
        self._bones(c)
        c["slot"] = self.slots[inp.index("the path slot", len(self.slots))]
        flags = inp.ubyte()
        c["skin"] = bool(flags & 1)
        c["positionMode"] = POSITION_MODES[(flags >> 1) & 1]
        spacing, rotate = (flags >> 2) & 3, (flags >> 4) & 3
        if rotate >= len(ROTATE_MODES):
            raise inp.damaged(f"rotate mode {rotate} is unknown (0-2)")
        c["spacingMode"], c["rotateMode"] = SPACING_MODES[spacing], ROTATE_MODES[rotate]
        c["rotation"] = inp.f32() if flags & 128 else 0.0
        self.path_values(c)

    def physics43(self, c: dict[str, Any]) -> None:
        self.physics_values(c)

    def physics_scale_y(self, c: dict[str, Any]) -> None:
        if c["scaleX"] < 0:  # -1 - scaleX: uniform, -2 - scaleX: volume
            mode = 2 if c["scaleX"] < -2 else 1
            c["scaleX"] = _shortest(-mode - c["scaleX"])
            self._scale_y(c, mode)

    def slider43(self, c: dict[str, Any]) -> None:
        inp = self.inp
        flags = inp.ubyte()
        c["skin"], c["loop"], c["additive"] = bool(flags & 1), bool(flags & 2), bool(flags & 4)
        if flags & 8:
            c["max" if self.nonessential and flags & 64 else "time"] = inp.f32()
        c["mix"] = (inp.f32() if flags & 32 else 1.0) if flags & 16 else 0.0
        if flags & 64:
            c["local"] = bool(flags & 128)
            c["bone"] = self._bone("the slider's bone")
            c["from"] = inp.f32()
            c["property"] = self._property("slider property")
            c["to"], c["scale"] = inp.f32(), inp.f32()

    def after_animations(self, doc: dict[str, Any], animations: list[str]) -> None:
        inp = self.inp
        inp.where = "the sliders' animations"
        for c in self.constraints:
            if c["type"] == "slider":
                c["animation"] = animations[inp.index("a slider's animation", len(animations))]

    # -- skins and attachments
    def skin_constraints(self, skin: dict[str, Any]) -> None:
        inp = self.inp
        for _ in range(inp.count("constraint")):
            c = self.constraints[inp.index("a skin constraint", len(self.constraints))]
            skin.setdefault(c["type"], []).append(c["name"])

    def mesh_timeline_slots(self, a: dict[str, Any]) -> None:
        slots = [self.slots[self.inp.index("a timeline slot", len(self.slots))]
                 for _ in range(self.inp.count("timeline slot"))]
        if slots:  # derived data: checked against the linked meshes in read_skins
            a["_timeline_slots"] = (slots, self.inp.where, self.inp.pos)

    def read_skins(self) -> list[dict[str, Any]]:
        """A mesh's timeline slots are what JSON derives from the linked meshes that inherit
        its timelines from another slot: each must be there (then the JSON reader refuses
        those linked meshes with its own line), or the file is damaged."""
        skins = super().read_skins()
        inheriting = {(a.get("skin", "default"), a["slot"], a["source"], slot)
                      for skin in skins for slot, entries in skin["attachments"].items()
                      for a in entries.values()
                      if a.get("type") == "linkedmesh" and "slot" in a
                      and a.get("timelines", True)}
        for skin in skins:
            for slot, entries in skin["attachments"].items():
                for key, a in entries.items():
                    listed, where, pos = a.pop("_timeline_slots", ((), "", 0))
                    for other in listed:
                        if (skin["name"], slot, key, other) not in inheriting:
                            self.inp.where, self.inp.pos = where, pos
                            raise self.inp.damaged(
                                f"the mesh lists the slot '{other}' for its timelines, but no "
                                f"linked mesh there inherits them")
        return skins

    def linked_source_slot(self, a: dict[str, Any]) -> None:
        k = self.inp.index("a linked mesh's source slot", len(self.slots))
        if k != self.slot_index:
            a["slot"] = self.slots[k]

    def clipping_flags(self, a: dict[str, Any], flags: int) -> None:
        a["convex"], a["inverse"] = bool(flags & 32), bool(flags & 64)

    def vertices(self, a: dict[str, Any], count: int, weighted: bool) -> None:
        """4.3: weighted vertices after the length of their bones array (per vertex its bone
        count and bones), which must be what the vertices hold."""
        entries = self.inp.count("vertex bone entry") if weighted else 0
        super().vertices(a, count, weighted)
        if weighted:
            vs, i, held = a["vertices"], 0, 0
            for _ in range(count):
                held += 1 + int(vs[i])
                i += 1 + 4 * int(vs[i])
            if held != entries:
                raise self.inp.damaged(f"the weighted vertices hold {held} bone entries, not the "
                                       f"{entries} the attachment counts")

    # -- animations
    def constraint_ref(self, kind: str, names: list[str]) -> str:
        return self._constraint_at(self.inp.varint(), kind)

    def _constraint_at(self, k: int, kind: str) -> str:
        """The name of constraint ``k``, which a ``kind`` timeline names."""
        if not 0 <= k < len(self.constraints):
            raise self.inp.damaged(f"a {kind} timeline's constraint index {k} is out of range "
                                   f"(the skeleton has {len(self.constraints)})")
        c = self.constraints[k]
        if c["type"] != kind:
            raise self.inp.damaged(f"a {kind} timeline names the {c['type']} constraint "
                                   f"'{c['name']}'")
        return c["name"]

    def physics_owner(self) -> str:
        k = self.inp.varint() - 1
        return "" if k == -1 else self._constraint_at(k, "physics")

    def timeline_sections(self) -> list[tuple[str, Any]]:
        return [*super().timeline_sections()[:-1], ("slider", self.slider_timelines),
                super().timeline_sections()[-1]]

    def slider_timelines(self) -> dict[str, Any]:
        sliders = [c["name"] for c in self.constraints if c["type"] == "slider"]
        return self.owner_timelines("slider", sliders, self.slider_timeline,
                                    lambda: self.constraint_ref("slider", sliders))

    def slider_timeline(self, kind: int, frames: int) -> tuple[str, list[dict[str, Any]]]:
        if kind not in (0, 1):
            raise self.inp.damaged(f"slider timeline type {kind} is unknown (0 time, 1 mix)")
        return ("time", "mix")[kind], self.keys4(frames, ("value",))

    def draw_order_folders(self, an: dict[str, Any], where: str) -> None:
        inp = self.inp
        inp.where = f"{where}, the draw order folder timelines"
        folders = []
        for _ in range(inp.count("draw order folder")):
            slots = [self.slots[inp.index("a draw order folder slot", len(self.slots))]
                     for _ in range(inp.count("folder slot"))]
            folders.append({"slots": slots, "keys": self.draw_order(slots)})
        if folders:
            an["drawOrderFolder"] = folders

    def animation_nonessential(self, an: dict[str, Any]) -> None:
        if self.nonessential:
            an["color"] = self.inp.color()


class _Reader38(_Reader40):
    """Spine 3.8: one normalised Bezier per key (``curve``, ``c2``, ``c3``, ``c4``), rotate
    keys' ``angle``, 3.x mixes (``rotateMix``, ``translateMix``, ...), no timeline count, a
    string hash, colour timelines as RGBA8888 ints."""

    version = (3, 8)
    transform_mixes = ("rotateMix", "translateMix", "scaleMix", "shearMix")
    path_mixes = ("rotateMix", "translateMix")
    spacing_modes = SPACING_MODES[:3]
    deform_key = "deform"

    def hash(self) -> str | None:
        return self.inp.string()

    def timeline_count(self) -> None:
        pass

    def has_audio(self, audio: str | None) -> bool:
        return audio is not None

    def curve3(self, key: dict[str, Any]) -> None:
        kind = self.inp.byte()
        if kind == 1:
            key["curve"] = "stepped"
        elif kind == 2:
            key["curve"], key["c2"], key["c3"], key["c4"] = self.inp.f32s(4)
        elif kind != 0:
            raise self.inp.damaged(f"curve type {kind} is unknown (0 linear, 1 stepped, "
                                   "2 bezier)")

    def keys3(self, frames: int, read) -> list[dict[str, Any]]:
        """A 3.8 timeline: per key its time, what ``read(key)`` reads and (but the last) its
        curve."""
        out = []
        for f in range(frames):
            key: dict[str, Any] = {"time": self.inp.f32()}
            read(key)
            if f < frames - 1:
                self.curve3(key)
            out.append(key)
        return out

    def _fields(self, *names: str):
        def read(key: dict[str, Any]) -> None:
            for n in names:
                key[n] = self.inp.f32()
        return read

    def slot_timeline(self, kind: int, frames: int) -> tuple[str, list[dict[str, Any]]]:
        inp = self.inp
        if kind == 0:
            return "attachment", [{"time": inp.f32(), "name": inp.ref()} for _ in range(frames)]
        if kind == 1:
            return "color", self.keys3(frames, lambda k: k.__setitem__("color", inp.color()))
        if kind == 2:
            def two(key: dict[str, Any]) -> None:
                key["light"] = inp.color()
                key["dark"] = _hex_rgb(inp.int32())
            return "twoColor", self.keys3(frames, two)
        raise inp.damaged(f"slot timeline type {kind} is unknown (0-2)")

    def bone_timeline(self, kind: int, frames: int) -> tuple[str, list[dict[str, Any]]]:
        if kind == 0:
            return "rotate", self.keys3(frames, self._fields("angle"))
        if kind in (1, 2, 3):
            return ("translate", "scale", "shear")[kind - 1], self.keys3(frames,
                                                                        self._fields("x", "y"))
        raise self.inp.damaged(f"bone timeline type {kind} is unknown (0-3)")

    def ik_keys(self, frames: int) -> list[dict[str, Any]]:
        inp = self.inp

        def read(key: dict[str, Any]) -> None:
            key["mix"], key["softness"] = inp.f32(), inp.f32()
            key["bendPositive"] = inp.byte() >= 0
            key["compress"], key["stretch"] = inp.bool(), inp.bool()
        return self.keys3(frames, read)

    def transform_timelines(self) -> dict[str, Any]:
        inp = self.inp
        out: dict[str, Any] = {}
        for _ in range(inp.count("transform constraint")):
            name = self.transforms[inp.index("a transform constraint", len(self.transforms))]
            out[name] = self.keys3(inp.count("frame"), self._fields(*self.transform_mixes))
        return out

    def path_keys(self, name: str, frames: int) -> list[dict[str, Any]]:
        fields = self.path_mixes if name == "mix" else (name,)
        return self.keys3(frames, self._fields(*fields))

    def attachment_timeline(self, atts: dict[str, Any], att: str) -> None:
        atts[att] = self.keys3(self.inp.count("frame"), self.deform_values)


_READERS: dict[tuple[int, int], type[_Reader]] = {
    (3, 8): _Reader38, (4, 0): _Reader40, (4, 1): _Reader41, (4, 2): _Reader42,
    (4, 3): _Reader43}


def _version_of(data: bytes, file: Path) -> tuple[tuple[int, int], str]:
    """The editor version in the header: 4.x files start with an 8-byte hash, 3.x files with
    the hash as a string; the version string follows."""
    for start in (8, None):
        inp = _Input(data, file)
        try:
            if start is None:
                inp.string()
            else:
                inp.need(start)
                inp.pos = start
            text = inp.string()
        except SakugaError:
            continue
        m = _VERSION.match(text or "")
        if m:
            return (int(m.group(1)), int(m.group(2))), text or ""
    if data[:1] == b"{" or data.lstrip()[:1] == b"{":
        raise SchemaError("holds JSON text, not a binary skeleton; name it .json", file=file)
    raise SchemaError("is not a Spine binary skeleton: its header has no Spine version (a .skel "
                      "starts with a hash and the editor version, e.g. 4.2.22); export it again "
                      "from Spine with Export > Binary", file=file)


def read_skel(path: str | Path) -> dict[str, Any]:
    """Read a binary skeleton as the JSON document of its version (see the module docstring)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise SakugaError("is a folder, expected a Spine .skel file", file=path)
        if size > MAX_SKEL_BYTES:
            raise SchemaError(f"is {size} bytes, over the limit of {MAX_SKEL_BYTES} for a Spine "
                              "binary skeleton", file=path)
        data = path.read_bytes()
    except FileNotFoundError:
        raise SakugaError("file not found; check the path", file=path) from None
    except OSError as exc:
        raise SakugaError(f"cannot read: {exc.strerror}", file=path) from None
    return read_skel_bytes(data, path)


def read_skel_bytes(data: bytes, path: Path) -> dict[str, Any]:
    """`read_skel` of bytes already read (``path`` names them in messages)."""
    version, text = _version_of(data, path)
    reader = _READERS.get(version)
    if reader is None or text.startswith("3.8.75"):
        known = ", ".join(f"{a}.{b}" for a, b in VERSIONS)
        why = ("3.8.75 was a beta whose binary format the 3.8 runtimes refuse"
               if text.startswith("3.8.75") else
               f"sakuga-render reads binary skeletons of Spine {known}")
        raise SchemaError(f"is a Spine {text} binary skeleton; {why}: export it from Spine as "
                          "JSON (Export > JSON) or as a binary of one of those versions",
                          file=path)
    return reader(_Input(data, path, text)).document()
