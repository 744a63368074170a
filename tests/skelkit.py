"""A test-side encoder of Spine binary skeletons: a skeleton JSON document -> ``.skel`` bytes.

It writes the layout of Spine 3.8, 4.0, 4.1, 4.2 and 4.3 as the official runtimes'
SkeletonBinary read it (4.3: spine-core 4.3.13's, which reads the 4.3 fixtures in
``make_skel.py --reference``), from a JSON document of that version (the editor's defaults
applied where the JSON omits a field), so the tests can commit small ``.skel`` fixtures made from the test rigs and
build hostile files. It shares no code with `sakuga_render.io.spine.binary`; it is checked
against the official example exports by `tests/test_spine_binary.py` where they are available
(``SPINE_EXAMPLES``): decoding an official ``.skel`` and encoding the result again gives the
official bytes.
"""

from __future__ import annotations

import base64
import struct
from typing import Any

INHERIT = ["normal", "onlyTranslation", "noRotationOrReflection", "noScale",
           "noScaleOrReflection"]
BLEND = ["normal", "additive", "multiply", "screen"]
TYPES = ["region", "boundingbox", "mesh", "linkedmesh", "path", "point", "clipping"]
MODES = ["hold", "once", "loop", "pingpong", "onceReverse", "loopReverse", "pingpongReverse"]
PHYSICS = {"inertia": 0, "strength": 1, "damping": 2, "mass": 4, "wind": 5, "gravity": 6,
           "mix": 7, "reset": 8}
SCALE_Y = ["none", "uniform", "volume"]
PROPS = ["rotate", "x", "y", "scaleX", "scaleY", "shearY"]
BONE_3 = {"rotate": 0, "translate": 1, "scale": 2, "shear": 3}
BONE_4 = {"rotate": 0, "translate": 1, "translatex": 2, "translatey": 3, "scale": 4, "scalex": 5,
          "scaley": 6, "shear": 7, "shearx": 8, "sheary": 9, "inherit": 10}


class Out:
    def __init__(self) -> None:
        self.b = bytearray()

    def byte(self, v: int) -> None:
        self.b.append(v & 0xFF)

    def bool(self, v: Any) -> None:
        self.byte(1 if v else 0)

    def int32(self, v: int) -> None:
        self.b += struct.pack(">I", v & 0xFFFFFFFF)

    def varint(self, v: int) -> None:
        v &= 0xFFFFFFFF
        while True:
            if v < 0x80:
                self.byte(v)
                return
            self.byte((v & 0x7F) | 0x80)
            v >>= 7

    def zigzag(self, v: int) -> None:
        self.varint((v << 1) ^ (v >> 31))

    def f(self, v: float) -> None:
        self.b += struct.pack(">f", v)

    def string(self, s: str | None) -> None:
        if s is None:
            self.varint(0)
            return
        raw = s.encode("utf-8")
        self.varint(len(raw) + 1)
        self.b += raw


def color(text: str | None, default: str = "ffffffff") -> int:
    t = text or default
    if len(t) == 6:
        t += "ff"
    return int(t, 16)


class Encoder:
    """Encode ``doc`` (a skeleton JSON document of ``version``) as a ``.skel``."""

    def __init__(self, doc: dict, version: tuple[int, int], strings: list[str] | None = None):
        self.doc, self.v = doc, version
        self.four = version >= (4, 0)
        self.strings: list[str] = list(strings or [])
        self.o = Out()
        self.bones = [b["name"] for b in doc.get("bones", [])]
        self.slots = [s["name"] for s in doc.get("slots", [])]
        self.skin_list = self._skins()
        self.skins = [s["name"] for s in self.skin_list]
        self.c43 = version >= (4, 3)  # one constraints list; timelines index into it
        if self.c43:
            listed = doc.get("constraints", [])
            self.cnames = [c["name"] for c in listed]
            self.iks = self.transforms = self.paths = self.physics = self.cnames
            self.sliders = [c for c in listed if c["type"] == "slider"]
        else:
            self.iks = [c["name"] for c in doc.get("ik", [])]
            self.transforms = [c["name"] for c in doc.get("transform", [])]
            self.paths = [c["name"] for c in doc.get("path", [])]
            self.physics = [c["name"] for c in doc.get("physics", [])]
        self.events = list(doc.get("events", {}))
        sk = doc.get("skeleton", {})
        self.nonessential = "fps" in sk or "images" in sk

    def _skins(self) -> list[dict]:
        raw = self.doc.get("skins", [])
        skins = ([{"name": k, "attachments": v} for k, v in raw.items()] if isinstance(raw, dict)
                 else list(raw))
        default = [s for s in skins if s["name"] == "default"]
        return default + [s for s in skins if s["name"] != "default"]

    def ref(self, s: str | None) -> None:
        if s is None:
            self.o.varint(0)
            return
        if s not in self.strings:
            self.strings.append(s)
        self.o.varint(self.strings.index(s) + 1)

    def encode(self) -> bytes:
        body = self.o
        self.body()
        head = Out()
        self.o = head
        self.header()
        head.varint(len(self.strings))
        for s in self.strings:
            head.string(s)
        return bytes(head.b + body.b)

    # -- header
    def header(self) -> None:
        o, sk = self.o, self.doc.get("skeleton", {})
        if self.four:
            h = sk.get("hash")
            try:  # the 8 bytes JSON writes as base64 (a test rig's made-up hash: none)
                raw = base64.b64decode(h + "=" * (-len(h) % 4), validate=True) if h else bytes(8)
            except ValueError:
                raw = bytes(8)
            o.b += raw[:8].ljust(8, b"\0")
        else:
            o.string(sk.get("hash"))
        o.string(sk.get("spine", f"{self.v[0]}.{self.v[1]}.0"))
        for k in ("x", "y", "width", "height"):
            o.f(sk.get(k, 0))
        if self.v >= (4, 2):
            o.f(sk.get("referenceScale", 100))
        o.bool(self.nonessential)
        if self.nonessential:
            o.f(sk.get("fps", 30))
            o.string(sk.get("images"))
            o.string(sk.get("audio"))

    # -- setup
    def body(self) -> None:
        o, d = self.o, self.doc
        o.varint(len(self.bones))
        for i, b in enumerate(d["bones"]):
            o.string(b["name"])
            if i:
                o.varint(self.bones.index(b["parent"]))
            for k, default in (("rotation", 0), ("x", 0), ("y", 0), ("scaleX", 1), ("scaleY", 1),
                               ("shearX", 0), ("shearY", 0)):
                o.f(b.get(k, default))
            mode = INHERIT.index(b.get("inherit", b.get("transform", "normal")))
            if self.c43:  # 4.3: the inherit mode before the length
                o.byte(mode)
            o.f(b.get("length", 0))
            if self.v >= (4, 2) and not self.c43:
                o.byte(mode)
            elif not self.c43:
                o.varint(mode)
            o.bool(b.get("skin", False))
            if self.nonessential:
                o.int32(color(b.get("color"), "989898ff"))
                if self.v >= (4, 2):
                    o.string(b.get("icon"))
                    if self.c43:
                        o.f(b.get("iconSize", 0))
                        o.f(b.get("iconRotation", 0))
                    o.bool(b.get("visible", True))
        o.varint(len(self.slots))
        for s in d.get("slots", []):
            o.string(s["name"])
            o.varint(self.bones.index(s["bone"]))
            o.int32(color(s.get("color")))
            o.int32(int(s["dark"][:6], 16) if "dark" in s else -1)  # RGB888
            self.ref(s.get("attachment"))
            o.varint(BLEND.index(s.get("blend", "normal")))
            if self.v >= (4, 2) and self.nonessential:
                o.bool(s.get("visible", True))
        if self.c43:
            self.constraints43()
        else:
            self.constraints()
        self.skins_()
        self.events_()
        anims = d.get("animations", {})
        o.varint(len(anims))
        for name, an in anims.items():
            o.string(name)
            self.animation(an)
        if self.c43:
            for c in self.sliders:
                o.varint(list(anims).index(c["animation"]))

    def constraints43(self) -> None:
        """4.3's one constraints list: name, type byte, then the kind's layout (JSON's
        defaults applied where the JSON omits a field)."""
        o = self.o
        listed = self.doc.get("constraints", [])
        o.varint(len(listed))
        for c in listed:
            o.string(c["name"])
            kind = c["type"]
            o.byte(["ik", "path", "transform", "physics", "slider"].index(kind))
            if kind != "physics" and kind != "slider":
                o.varint(len(c["bones"]))
                for b in c["bones"]:
                    o.varint(self.bones.index(b))
            getattr(self, f"{kind}43")(c)

    def ik43(self, c: dict) -> None:
        o = self.o
        o.varint(self.bones.index(c["target"]))
        mode = SCALE_Y.index(c["scaleY"]) if "scaleY" in c else None
        mix, soft = c.get("mix", 1), c.get("softness", 0)
        flags = (1 if c.get("skin") else 0) | (2 if mode is not None else 0)
        flags |= (0 if c.get("bendPositive", True) else 4) | (8 if c.get("compress") else 0)
        flags |= (16 if c.get("stretch") else 0) | (32 if mix else 0)
        flags |= (64 if mix and mix != 1 else 0) | (128 if soft else 0)
        o.byte(flags)
        if mode is not None:
            o.byte(mode)
        if mix and mix != 1:
            o.f(mix)
        if soft:
            o.f(soft)

    def transform43(self, c: dict) -> None:
        o = self.o
        o.varint(self.bones.index(c["source"]))
        props = {k: v for k, v in c.get("properties", {}).items() if v.get("to")}
        flags = (1 if c.get("skin") else 0) | (2 if c.get("localSource") else 0)
        flags |= (4 if c.get("localTarget") else 0) | (8 if c.get("additive") else 0)
        o.byte(flags | (16 if c.get("clamp") else 0) | len(props) << 5)
        used = set()
        for name, entry in props.items():
            o.byte(PROPS.index(name))
            o.f(entry.get("offset", 0))
            o.byte(len(entry["to"]))
            for to, t in entry["to"].items():
                used.add(to)
                o.byte(PROPS.index(to))
                for k, default in (("offset", 0), ("max", 1), ("scale", 1)):
                    o.f(t.get(k, default))
        offsets = [c.get(k, 0) for k in ("rotation", "x", "y", "scaleX", "scaleY", "shearY")]
        o.byte(sum(1 << i for i, x in enumerate(offsets) if x))
        for x in offsets:
            if x:
                o.f(x)
        mixes = [0.0] * 6  # spine-core 4.3: a mix is 1 by default only where a property maps
        for i, (to, key) in enumerate(zip(PROPS, ("mixRotate", "mixX", "mixY", "mixScaleX",
                                                  "mixScaleY", "mixShearY"))):
            if to in used:
                default = mixes[i - 1] if key in ("mixY", "mixScaleY") else 1
                mixes[i] = c.get(key, default)
        o.byte(sum(1 << i for i, x in enumerate(mixes) if x))
        for x in mixes:
            if x:
                o.f(x)

    def path43(self, c: dict) -> None:
        o = self.o
        o.varint(self.slots.index(c["slot"]))
        pm = ["fixed", "percent"].index(c.get("positionMode", "percent"))
        sm = ["length", "fixed", "percent", "proportional"].index(c.get("spacingMode", "length"))
        rm = ["tangent", "chain", "chainScale"].index(c.get("rotateMode", "tangent"))
        rot = c.get("rotation", 0)
        o.byte((1 if c.get("skin") else 0) | pm << 1 | sm << 2 | rm << 4 | (128 if rot else 0))
        if rot:
            o.f(rot)
        mx = c.get("mixX", 1)
        for x in (c.get("position", 0), c.get("spacing", 0), c.get("mixRotate", 1), mx,
                  c.get("mixY", mx)):
            o.f(x)

    def physics43(self, c: dict) -> None:
        """A physics constraint from its bone on (4.2 and 4.3)."""
        o = self.o
        o.varint(self.bones.index(c["bone"]))
        vals = [c.get(k, 0) for k in ("x", "y", "rotate", "scaleX", "shearX")]
        mode = SCALE_Y.index(c.get("scaleY", "none"))
        if mode:  # the scaleY mode rides on scaleX: -1 - x uniform, -2 - x volume
            vals[3] = -mode - vals[3]
        limit, mass = c.get("limit", 5000), c.get("mass", 1)
        flags = (1 if c.get("skin") else 0) | sum(2 << i for i, x in enumerate(vals) if x)
        o.byte(flags | (64 if limit != 5000 else 0) | (128 if mass != 1 else 0))
        for x in vals:
            if x:
                o.f(x)
        if limit != 5000:
            o.f(limit)
        o.byte(int(c.get("fps", 60)))
        inertia, damping = (0.5, 0.85) if self.c43 else (1, 1)  # 4.3 changed the defaults
        for k, default in (("inertia", inertia), ("strength", 100), ("damping", damping)):
            o.f(c.get(k, default))
        if mass != 1:
            o.f(1 / mass)
        o.f(c.get("wind", 0))
        o.f(c.get("gravity", 0))
        mix = c.get("mix", 1)
        flags = sum(1 << i for i, k in enumerate(("inertia", "strength", "damping", "mass",
                                                   "wind", "gravity", "mix"))
                    if c.get(f"{k}Global"))
        o.byte(flags | (128 if mix != 1 else 0))
        if mix != 1:
            o.f(mix)

    def slider43(self, c: dict) -> None:
        o = self.o
        bone = c.get("bone")
        value = c.get("max") if bone and self.nonessential else c.get("time")
        mix = c.get("mix", 1)
        flags = (1 if c.get("skin") else 0) | (2 if c.get("loop") else 0)
        flags |= (4 if c.get("additive") else 0) | (8 if value else 0)
        flags |= (16 if mix else 0) | (32 if mix and mix != 1 else 0)
        flags |= (64 if bone else 0) | (128 if c.get("local") else 0)
        o.byte(flags)
        if value:
            o.f(value)
        if mix and mix != 1:
            o.f(mix)
        if bone:
            o.varint(self.bones.index(bone))
            o.f(c.get("from", 0))
            o.byte(PROPS.index(c["property"]))
            o.f(c.get("to", 0))
            o.f(c.get("scale", 1))

    def _head(self, c: dict, skin: bool) -> None:
        """A constraint's name, order, (``skin``: its skin flag,) bones and target bone."""
        self.o.string(c["name"])
        self.o.varint(c.get("order", 0))
        if skin:
            self.o.bool(c.get("skin", False))
        self.o.varint(len(c["bones"]))
        for b in c["bones"]:
            self.o.varint(self.bones.index(b))

    def constraints(self) -> None:
        o, d, v = self.o, self.doc, self.v
        o.varint(len(self.iks))
        for c in d.get("ik", []):
            self._head(c, v < (4, 2))
            o.varint(self.bones.index(c["target"]))
            mix, soft = c.get("mix", 1), c.get("softness", 0)
            bend = c.get("bendPositive", True)
            if v < (4, 2):
                o.f(mix)
                o.f(soft)
                o.byte(1 if bend else -1)
                o.bool(c.get("compress"))
                o.bool(c.get("stretch"))
                o.bool(c.get("uniform"))
                continue
            flags = ((1 if c.get("skin") else 0) | (2 if bend else 0) | (4 if c.get("compress") else 0)
                     | (8 if c.get("stretch") else 0) | (16 if c.get("uniform") else 0))
            if mix:
                flags |= 32 | (64 if mix != 1 else 0)
            if soft:
                flags |= 128
            o.byte(flags)
            if mix and mix != 1:
                o.f(mix)
            if soft:
                o.f(soft)
        o.varint(len(self.transforms))
        for c in d.get("transform", []):
            self._head(c, v < (4, 2))
            o.varint(self.bones.index(c["target"]))
            offsets = [c.get(k, 0) for k in ("rotation", "x", "y", "scaleX", "scaleY", "shearY")]
            if self.four:
                mx = c.get("mixX", 1)
                msx = c.get("mixScaleX", 1)
                mixes = [c.get("mixRotate", 1), mx, c.get("mixY", mx), msx,
                         c.get("mixScaleY", msx), c.get("mixShearY", 1)]
            else:
                mixes = [c.get(k, 1) for k in ("rotateMix", "translateMix", "scaleMix", "shearMix")]
            if v < (4, 2):
                o.bool(c.get("local"))
                o.bool(c.get("relative"))
                for x in offsets + mixes:
                    o.f(x)
                continue
            flags = (1 if c.get("skin") else 0) | (2 if c.get("local") else 0) | \
                (4 if c.get("relative") else 0)
            for bit, x in zip((8, 16, 32, 64, 128), offsets[:5]):
                flags |= bit if x else 0
            o.byte(flags)
            for x in offsets[:5]:
                if x:
                    o.f(x)
            flags = 1 if offsets[5] else 0
            for bit, x in zip((2, 4, 8, 16, 32, 64), mixes):
                flags |= bit if x else 0
            o.byte(flags)
            for x in [offsets[5]] + mixes:
                if x:
                    o.f(x)
        o.varint(len(self.paths))
        for c in d.get("path", []):
            self._head(c, True)
            o.varint(self.slots.index(c["target"]))
            pm = ["fixed", "percent"].index(c.get("positionMode", "percent"))
            sm = ["length", "fixed", "percent", "proportional"].index(c.get("spacingMode", "length"))
            rm = ["tangent", "chain", "chainScale"].index(c.get("rotateMode", "tangent"))
            rot = c.get("rotation", 0)
            if v < (4, 2):
                o.varint(pm)
                o.varint(sm)
                o.varint(rm)
                o.f(rot)
            else:
                o.byte(pm | sm << 1 | rm << 3 | (128 if rot else 0))
                if rot:
                    o.f(rot)
            o.f(c.get("position", 0))
            o.f(c.get("spacing", 0))
            if self.four:
                mx = c.get("mixX", 1)
                for x in (c.get("mixRotate", 1), mx, c.get("mixY", mx)):
                    o.f(x)
            else:
                o.f(c.get("rotateMix", 1))
                o.f(c.get("translateMix", 1))
        if v >= (4, 2):
            o.varint(len(self.physics))
            for c in d.get("physics", []):
                o.string(c["name"])
                o.varint(c.get("order", 0))
                self.physics43(c)

    # -- skins
    def skins_(self) -> None:
        o = self.o
        skins = self.skin_list
        has_default = bool(skins) and skins[0]["name"] == "default"
        if has_default:
            self.skin_slots(skins[0])
        else:
            o.varint(0)
        rest = skins[1:] if has_default else skins
        o.varint(len(rest))
        for s in rest:
            if self.v >= (4, 2):
                o.string(s["name"])
                if self.nonessential:
                    o.int32(color(s.get("color"), "99999900"))
            else:
                self.ref(s["name"])
            o.varint(len(s.get("bones", [])))
            for b in s.get("bones", []):
                o.varint(self.bones.index(b))
            lists = [("ik", self.iks), ("transform", self.transforms), ("path", self.paths)]
            if self.v >= (4, 2):
                lists.append(("physics", self.physics))
            if self.c43:  # one list of indices into the constraints
                listed = [n for key in ("ik", "transform", "path", "physics", "slider")
                          for n in s.get(key, [])]
                o.varint(len(listed))
                for n in listed:
                    o.varint(self.cnames.index(n))
                lists = []
            for key, names in lists:
                o.varint(len(s.get(key, [])))
                for n in s.get(key, []):
                    o.varint(names.index(n))
            self.skin_slots(s)

    def skin_slots(self, s: dict) -> None:
        o = self.o
        atts = {k: v for k, v in s.get("attachments", {}).items() if v}
        o.varint(len(atts))
        for slot, entries in atts.items():
            self.slot = slot
            o.varint(self.slots.index(slot))
            o.varint(len(entries))
            for key, a in entries.items():
                self.ref(key)
                self.attachment(key, a)

    def vertices(self, a: dict, count: int) -> bool:
        """Write the vertices (after the weighted flag, written by the caller's layout)."""
        return len(a["vertices"]) != 2 * count

    def write_vertices(self, a: dict, count: int) -> None:
        vs = a["vertices"]
        if len(vs) == 2 * count:
            for x in vs:
                self.o.f(x)
            return
        if self.c43:  # 4.3: the length of the bones array (per vertex its count and bones)
            i = total = 0
            for _ in range(count):
                total += 1 + int(vs[i])
                i += 1 + 4 * int(vs[i])
            self.o.varint(total)
        i = 0
        for _ in range(count):
            n = int(vs[i])
            self.o.varint(n)
            i += 1
            for _ in range(n):
                self.o.varint(int(vs[i]))
                self.o.f(vs[i + 1])
                self.o.f(vs[i + 2])
                self.o.f(vs[i + 3])
                i += 4

    def sequence(self, sq: dict) -> None:
        for k, default in (("count", 0), ("start", 1), ("digits", 0), ("setup", 0)):
            self.o.varint(sq.get(k, default))

    def attachment(self, key: str, a: dict) -> None:
        o, v = self.o, self.v
        kind = a.get("type", "region")
        name = a.get("name", key)
        path = a.get("path")
        if v >= (4, 2):
            self.attachment42(key, a, kind, name, path)
            return
        self.ref(name if name != key else None)
        o.byte(TYPES.index(kind))
        seq = a.get("sequence")
        if kind == "region":
            self.ref(path)
            for k, default in (("rotation", 0), ("x", 0), ("y", 0), ("scaleX", 1), ("scaleY", 1),
                               ("width", 32), ("height", 32)):
                o.f(a.get(k, default))
            o.int32(color(a.get("color")))
            if v >= (4, 1):
                o.bool(seq)
                if seq:
                    self.sequence(seq)
        elif kind in ("boundingbox", "clipping"):
            if kind == "clipping":
                o.varint(self.slots.index(a["end"]) if a.get("end") else 0)
            count = a["vertexCount"]
            o.varint(count)
            o.bool(self.vertices(a, count))
            self.write_vertices(a, count)
            if self.nonessential:
                o.int32(color(a.get("color"), "ce3a3aff"))
        elif kind == "mesh":
            self.ref(path)
            o.int32(color(a.get("color")))
            count = len(a["uvs"]) // 2
            o.varint(count)
            for x in a["uvs"]:
                o.f(x)
            o.varint(len(a["triangles"]))
            for t in a["triangles"]:
                o.b += struct.pack(">h", t)
            o.bool(self.vertices(a, count))
            self.write_vertices(a, count)
            o.varint(a.get("hull", 0))
            if v >= (4, 1):
                o.bool(seq)
                if seq:
                    self.sequence(seq)
            if self.nonessential:
                edges = a.get("edges", [])
                o.varint(len(edges))
                for t in edges:
                    o.b += struct.pack(">h", t)
                o.f(a.get("width", 0))
                o.f(a.get("height", 0))
        elif kind == "linkedmesh":
            self.ref(path)
            o.int32(color(a.get("color")))
            self.ref(a.get("skin"))
            self.ref(a["parent"])
            o.bool(a.get("timelines", a.get("deform", True)))
            if v >= (4, 1):
                o.bool(seq)
                if seq:
                    self.sequence(seq)
            if self.nonessential:
                o.f(a.get("width", 0))
                o.f(a.get("height", 0))
        elif kind == "path":
            o.bool(a.get("closed", False))
            o.bool(a.get("constantSpeed", True))
            count = a["vertexCount"]
            o.varint(count)
            o.bool(self.vertices(a, count))
            self.write_vertices(a, count)
            for x in a.get("lengths", []):
                o.f(x)
            if self.nonessential:
                o.int32(color(a.get("color"), "ff7f00ff"))
        elif kind == "point":
            for k in ("rotation", "x", "y"):
                o.f(a.get(k, 0))
            if self.nonessential:
                o.int32(color(a.get("color"), "f1f100ff"))

    def attachment42(self, key: str, a: dict, kind: str, name: str, path: str | None) -> None:
        o = self.o
        flags = TYPES.index(kind) | (8 if name != key else 0)
        seq = a.get("sequence")
        col = a.get("color")
        if kind in ("region", "mesh", "linkedmesh"):
            flags |= (16 if path is not None and path != name else 0)
            flags |= 32 if col and color(col) != 0xFFFFFFFF else 0
            flags |= 64 if seq else 0
        count = a.get("vertexCount", len(a.get("uvs", [])) // 2)
        if kind == "region":
            flags |= 128 if a.get("rotation", 0) else 0
        elif kind == "mesh":
            flags |= 128 if self.vertices(a, count) else 0
        elif kind == "linkedmesh":
            flags |= 128 if a.get("timelines", True) else 0
        elif kind in ("boundingbox", "clipping"):
            flags |= 16 if self.vertices(a, count) else 0
            if self.c43:
                flags |= (32 if a.get("convex") else 0) | (64 if a.get("inverse") else 0)
        elif kind == "path":
            flags |= (16 if a.get("closed") else 0) | (32 if a.get("constantSpeed", True) else 0)
            flags |= 64 if self.vertices(a, count) else 0
        o.byte(flags)
        if flags & 8:
            self.ref(name)
        if kind in ("region", "mesh", "linkedmesh"):
            if flags & 16:
                self.ref(path)
            if flags & 32:
                o.int32(color(col))
            if flags & 64:
                self.sequence(seq)
        if kind == "region":
            if flags & 128:
                o.f(a["rotation"])
            for k, default in (("x", 0), ("y", 0), ("scaleX", 1), ("scaleY", 1), ("width", 32),
                               ("height", 32)):
                o.f(a.get(k, default))
        elif kind == "mesh":
            o.varint(a.get("hull", 0))
            o.varint(count)
            self.write_vertices(a, count)
            for x in a["uvs"]:
                o.f(x)
            for t in a["triangles"]:
                o.varint(t)
            if self.c43:  # timeline slots: other slots' linked meshes inheriting its timelines
                slots = a.get("_timelineSlots") or list(dict.fromkeys(
                    other for sk in self.skin_list
                    for other, entries in sk.get("attachments", {}).items()
                    for b in entries.values()
                    if b.get("type") == "linkedmesh" and b.get("slot", other) == self.slot
                    and other != self.slot and b.get("source") == key
                    and b.get("timelines", True)))
                o.varint(len(slots))
                for other in slots:
                    o.varint(self.slots.index(other))
            if self.nonessential:
                edges = a.get("edges", [])
                o.varint(len(edges))
                for t in edges:
                    o.varint(t)
                o.f(a.get("width", 0))
                o.f(a.get("height", 0))
        elif kind == "linkedmesh":
            if self.c43:
                o.varint(self.slots.index(a.get("slot", self.slot)))
            o.varint(self.skins.index(a.get("skin", "default")))
            self.ref(a["source" if self.c43 else "parent"])
            if self.nonessential:
                o.f(a.get("width", 0))
                o.f(a.get("height", 0))
        elif kind in ("boundingbox", "clipping"):
            if kind == "clipping":
                o.varint(self.slots.index(a["end"]) if a.get("end") else 0)
            o.varint(count)
            self.write_vertices(a, count)
            if self.nonessential:
                o.int32(color(col, "ce3a3aff"))
        elif kind == "path":
            o.varint(count)
            self.write_vertices(a, count)
            for x in a.get("lengths", []):
                o.f(x)
            if self.nonessential:
                o.int32(color(col, "ff7f00ff"))
        elif kind == "point":
            for k in ("rotation", "x", "y"):
                o.f(a.get(k, 0))
            if self.nonessential:
                o.int32(color(col, "f1f100ff"))

    # -- events
    def events_(self) -> None:
        o = self.o
        events = self.doc.get("events", {})
        o.varint(len(events))
        for name, e in events.items():
            if self.v >= (4, 2):
                o.string(name)
            else:
                self.ref(name)
            o.zigzag(e.get("int", 0))
            o.f(e.get("float", 0))
            o.string(e.get("string", ""))
            audio = e.get("audio")
            o.string(audio)
            if audio if self.four else audio is not None:
                o.f(e.get("volume", 1))
                o.f(e.get("balance", 0))

    # -- animations
    def curve4(self, key: dict, n: int) -> None:
        c = key.get("curve")
        if c == "stepped":
            self.o.byte(1)
        elif isinstance(c, list):
            self.o.byte(2)
            for x in c[:4 * n]:
                self.o.f(x)
        else:
            self.o.byte(0)

    def curve3(self, key: dict) -> None:
        c = key.get("curve")
        if c == "stepped":
            self.o.byte(1)
        elif isinstance(c, (int, float)) and not isinstance(c, bool):
            self.o.byte(2)
            for x in (c, key.get("c2", 0), key.get("c3", 1), key.get("c4", 1)):
                self.o.f(x)
        elif isinstance(c, list):
            self.o.byte(2)
            for x in c:
                self.o.f(x)
        else:
            self.o.byte(0)

    @staticmethod
    def beziers(keys: list, n: int) -> int:
        return sum(n for k in keys[:-1] if isinstance(k.get("curve"), list))

    def keys4(self, keys: list, write, n: int) -> None:
        """Bezier count, then per key its time and values, after each key but the first the
        curve of the segment before it."""
        self.o.varint(self.beziers(keys, n))
        for i, k in enumerate(keys):
            self.o.f(k.get("time", 0))
            write(k)
            if i:
                self.curve4(keys[i - 1], n)

    def keys3(self, keys: list, write) -> None:
        for i, k in enumerate(keys):
            self.o.f(k.get("time", 0))
            write(k)
            if i < len(keys) - 1:
                self.curve3(k)

    def floats(self, *pairs):
        def write(k: dict) -> None:
            for name, default in pairs:
                self.o.f(k.get(name, default))
        return write

    def rgba(self, field: str, n: int):
        def write(k: dict) -> None:
            t = k[field]
            self.o.b += bytes.fromhex((t + "ff")[:8] if n == 4 and len(t) == 6 else t[:2 * n])
        return write

    def animation(self, an: dict) -> None:
        o, four = self.o, self.four
        if four:  # the number of timelines (the runtimes read and ignore it)
            o.varint(self.timeline_count(an))
        slots = an.get("slots", {})
        o.varint(len(slots))
        for slot, tls in slots.items():
            o.varint(self.slots.index(slot))
            o.varint(len(tls))
            for name, keys in tls.items():
                self.slot_timeline(name, keys)
        bones = an.get("bones", {})
        o.varint(len(bones))
        table = BONE_4 if four else BONE_3
        for bone, tls in bones.items():
            o.varint(self.bones.index(bone))
            o.varint(len(tls))
            for name, keys in tls.items():
                o.byte(table[name])
                o.varint(len(keys))
                if name == "inherit":
                    for k in keys:
                        o.f(k.get("time", 0))
                        o.byte(INHERIT.index(k.get("inherit", "normal")))
                    continue
                scale = name.startswith("scale")
                if name in ("translate", "scale", "shear"):
                    w = self.floats(("x", 1 if scale else 0), ("y", 1 if scale else 0))
                    n = 2
                else:
                    w = self.floats(("value" if four else "angle", 1 if scale else 0))
                    n = 1
                if four:
                    self.keys4(keys, w, n)
                else:
                    self.keys3(keys, w)
        self.ik_timelines(an.get("ik", {}))
        tr = an.get("transform", {})
        o.varint(len(tr))
        for name, keys in tr.items():
            o.varint(self.transforms.index(name))
            o.varint(len(keys))
            if four:
                def w(k: dict) -> None:
                    mx, msx = k.get("mixX", 1), k.get("mixScaleX", 1)
                    for x in (k.get("mixRotate", 1), mx, k.get("mixY", mx), msx,
                              k.get("mixScaleY", 1 if self.c43 else msx),
                              k.get("mixShearY", 1)):
                        o.f(x)
                self.keys4(keys, w, 6)
            else:
                self.keys3(keys, self.floats(("rotateMix", 1), ("translateMix", 1),
                                             ("scaleMix", 1), ("shearMix", 1)))
        paths = an.get("path", {})
        o.varint(len(paths))
        for name, tls in paths.items():
            o.varint(self.paths.index(name))
            o.varint(len(tls))
            for tl, keys in tls.items():
                o.byte(["position", "spacing", "mix"].index(tl))
                o.varint(len(keys))
                if tl == "mix":
                    if four:
                        def wm(k: dict) -> None:
                            mx = k.get("mixX", 1)
                            for x in (k.get("mixRotate", 1), mx, k.get("mixY", mx)):
                                o.f(x)
                        self.keys4(keys, wm, 3)
                    else:
                        self.keys3(keys, self.floats(("rotateMix", 1), ("translateMix", 1)))
                elif four:
                    self.keys4(keys, self.floats(("value", 0)), 1)
                else:
                    self.keys3(keys, self.floats((tl, 0)))
        if self.v >= (4, 2):
            phys = an.get("physics", {})
            o.varint(len(phys))
            for name, tls in phys.items():
                o.varint(self.physics.index(name) + 1 if name else 0)
                o.varint(len(tls))
                for tl, keys in tls.items():
                    o.byte(PHYSICS[tl])
                    o.varint(len(keys))
                    if tl == "reset":
                        for k in keys:
                            o.f(k.get("time", 0))
                    else:
                        self.keys4(keys, self.floats(("value", 1 if tl == "mix" and self.c43
                                                      else 0)), 1)
        if self.c43:
            sliders = an.get("slider", {})
            o.varint(len(sliders))
            for name, tls in sliders.items():
                o.varint(self.cnames.index(name))
                o.varint(len(tls))
                for tl, keys in tls.items():
                    o.byte(["time", "mix"].index(tl))
                    o.varint(len(keys))
                    self.keys4(keys, self.floats(("value", 0)), 1)
        self.attachment_timelines(an)
        self.draw_order(an.get("drawOrder", an.get("draworder", [])), self.slots)
        if self.c43:
            folders = an.get("drawOrderFolder", [])
            o.varint(len(folders))
            for folder in folders:
                o.varint(len(folder["slots"]))
                for slot in folder["slots"]:
                    o.varint(self.slots.index(slot))
                self.draw_order(folder.get("keys", []), folder["slots"])
        events = an.get("events", [])
        o.varint(len(events))
        for k in events:
            o.f(k.get("time", 0))
            data = self.doc["events"][k["name"]]
            o.varint(self.events.index(k["name"]))
            o.zigzag(k.get("int", data.get("int", 0)))
            o.f(k.get("float", data.get("float", 0)))
            if self.v >= (4, 2):
                o.string(k.get("string"))
            else:
                o.bool("string" in k)
                if "string" in k:
                    o.string(k["string"])
            if data.get("audio"):
                o.f(k.get("volume", 1))
                o.f(k.get("balance", 0))
        if self.c43 and self.nonessential:
            o.int32(color(an.get("color"), "ffffffff"))

    def draw_order(self, order: list, slots: list[str]) -> None:
        """Draw order keys, each slot by its index in ``slots``."""
        o = self.o
        o.varint(len(order))
        for k in order:
            o.f(k.get("time", 0))
            offs = k.get("offsets", [])
            o.varint(len(offs))
            for off in offs:
                o.varint(slots.index(off["slot"]))
                o.varint(off["offset"])

    @staticmethod
    def timeline_count(an: dict) -> int:
        n = sum(len(t) for key in ("slots", "bones", "path", "physics")
                for t in an.get(key, {}).values())
        n += len(an.get("ik", {})) + len(an.get("transform", {}))
        n += sum(len(t) for t in an.get("slider", {}).values()) + len(an.get("drawOrderFolder", []))
        n += sum(len(tls) for slots in an.get("attachments", {}).values()
                 for atts in slots.values() for tls in atts.values())
        n += sum(len(atts) for slots in an.get("deform", {}).values() for atts in slots.values())
        return n + bool(an.get("drawOrder")) + bool(an.get("events"))

    def slot_timeline(self, name: str, keys: list) -> None:
        o = self.o
        if self.four:
            code = {"attachment": 0, "rgba": 1, "rgb": 2, "rgba2": 3, "rgb2": 4, "alpha": 5}[name]
        else:
            code = {"attachment": 0, "color": 1, "twoColor": 2}[name]
        o.byte(code)
        o.varint(len(keys))
        if name == "attachment":
            for k in keys:
                o.f(k.get("time", 0))
                self.ref(k.get("name"))
            return
        if not self.four:
            def w3(k: dict) -> None:
                o.int32(color(k.get("light" if name == "twoColor" else "color")))
                if name == "twoColor":
                    o.int32(int(k.get("dark", "000000")[:6], 16))
            self.keys3(keys, w3)
            return
        if name == "alpha":
            def wa(k: dict) -> None:
                o.byte(round(k.get("value", 1) * 255))
            self.keys4(keys, wa, 1)
            return
        light = 4 if name in ("rgba", "rgba2") else 3
        two = name in ("rgba2", "rgb2")

        def wc(k: dict) -> None:
            self.rgba("light" if two else "color", light)(k)
            if two:
                self.rgba("dark", 3)(k)
        self.keys4(keys, wc, light + (3 if two else 0))

    def ik_timelines(self, iks: dict) -> None:
        o, v = self.o, self.v
        o.varint(len(iks))
        for name, keys in iks.items():
            o.varint(self.iks.index(name))
            o.varint(len(keys))
            if v < (4, 0):
                def w(k: dict) -> None:
                    o.f(k.get("mix", 1))
                    o.f(k.get("softness", 0))
                    o.byte(1 if k.get("bendPositive", True) else -1)
                    o.bool(k.get("compress"))
                    o.bool(k.get("stretch"))
                self.keys3(keys, w)
                continue
            o.varint(self.beziers(keys, 2))
            for i, k in enumerate(keys):
                mix, soft = k.get("mix", 1), k.get("softness", 0)
                bend = k.get("bendPositive", True)
                if v < (4, 2):
                    o.f(k.get("time", 0))
                    o.f(mix)
                    o.f(soft)
                    if i:
                        self.curve4(keys[i - 1], 2)
                    o.byte(1 if bend else -1)
                    o.bool(k.get("compress"))
                    o.bool(k.get("stretch"))
                    continue
                flags = (1 if mix else 0) | (2 if mix and mix != 1 else 0) | (4 if soft else 0)
                flags |= (8 if bend else 0) | (16 if k.get("compress") else 0) | \
                    (32 if k.get("stretch") else 0)
                c = keys[i - 1].get("curve") if i else None
                flags |= 64 if c == "stepped" else (128 if isinstance(c, list) else 0)
                o.byte(flags)
                o.f(k.get("time", 0))
                if mix and mix != 1:
                    o.f(mix)
                if soft:
                    o.f(soft)
                if isinstance(c, list):
                    for x in c[:8]:
                        o.f(x)

    def attachment_timelines(self, an: dict) -> None:
        """Deform (and 4.1+ sequence) timelines: 4.1+ ``attachments``, 3.8/4.0 ``deform``."""
        o = self.o
        tree: dict = {}
        if "attachments" in an:
            for skin, slots in an["attachments"].items():
                for slot, atts in slots.items():
                    for att, tls in atts.items():
                        for tl, keys in tls.items():
                            tree.setdefault(skin, {}).setdefault(slot, {}).setdefault(att, {})[tl] = keys
        for skin, slots in an.get("deform", {}).items():
            for slot, atts in slots.items():
                for att, keys in atts.items():
                    tree.setdefault(skin, {}).setdefault(slot, {}).setdefault(att, {})["deform"] = keys
        o.varint(len(tree))
        for skin, slots in tree.items():
            o.varint(self.skins.index(skin))
            o.varint(len(slots))
            for slot, atts in slots.items():
                o.varint(self.slots.index(slot))
                entries = [(att, tl, keys) for att, tls in atts.items() for tl, keys in tls.items()]
                o.varint(len(entries))
                for att, tl, keys in entries:
                    self.ref(att)
                    if self.v >= (4, 1):
                        o.byte(0 if tl == "deform" else 1)
                    o.varint(len(keys))
                    if tl == "sequence":
                        delay = 0  # JSON: a key without a delay keeps the one before
                        for k in keys:
                            o.f(k.get("time", 0))
                            o.int32(MODES.index(k.get("mode", "hold")) | k.get("index", 0) << 4)
                            delay = k.get("delay", delay)
                            o.f(delay)
                    elif self.four:
                        o.varint(self.beziers(keys, 1))
                        for i, k in enumerate(keys):
                            o.f(k.get("time", 0))
                            if i:
                                self.curve4(keys[i - 1], 1)
                            self.deform_values(k)
                    else:
                        self.keys3(keys, self.deform_values)

    def deform_values(self, k: dict) -> None:
        vs = k.get("vertices", [])
        self.o.varint(len(vs))
        if vs:
            self.o.varint(k.get("offset", 0))
            for x in vs:
                self.o.f(x)


def encode(doc: dict, version: tuple[int, int], strings: list[str] | None = None) -> bytes:
    """``doc`` (a skeleton JSON document of Spine ``version``) as a binary ``.skel``; the string
    table is ``strings`` (e.g. an official file's, see `string_table`) and then every other
    string in the order of first use."""
    return Encoder(doc, version, strings).encode()


def string_table(data: bytes, version: tuple[int, int]) -> list[str]:
    """The string table of a ``.skel`` (its order is the editor's; the encoder's own order is
    the order of first use)."""
    pos = 0

    def varint() -> int:
        nonlocal pos
        out, shift = 0, 0
        while True:
            b = data[pos]
            pos += 1
            out |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return out

    def string() -> str | None:
        nonlocal pos
        n = varint()
        s = data[pos:pos + n - 1].decode() if n > 1 else ("" if n == 1 else None)
        pos += max(0, n - 1)
        return s

    if version >= (4, 0):
        pos = 8
    else:
        string()
    string()
    pos += 16 + (4 if version >= (4, 2) else 0)
    if data[pos]:
        pos += 5
        string()
        string()
    else:
        pos += 1
    return [string() or "" for _ in range(varint())]
