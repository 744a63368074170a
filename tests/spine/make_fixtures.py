"""Write the Spine test skeletons: the character "kumo" in Spine 3.7, 3.8, 4.1 and 4.2 syntax.

Run from the repository root (``make spine-reference`` runs it, then the
Node.js conformance script)::

    .venv/bin/python tests/spine/make_fixtures.py

Everything it writes is committed under ``tests/spine/``:

* ``images/*.png``: the parts, flat shapes drawn with Pillow (loose images);
* ``kumo37.json`` (3.7: dict skins, curve arrays; loose images),
  ``kumo38.json`` + ``kumo38.atlas``/``.png`` (3.8: c1..c4 curves, rotation
  wrap; an old-syntax atlas with rotated and trimmed regions),
  ``kumo41.json`` (4.1: ``transform``, absolute curves; loose images),
  ``kumo42.json`` + ``kumo42.atlas``/``.png`` (4.2: ``inherit`` and an inherit
  timeline; a new-syntax atlas, premultiplied, packed at scale 0.5);
* ``cases.json``: what the conformance script samples (skeleton, runtime,
  skins, animations, times);
* ``exported/*.json``: the sakuga export of some cases, which the conformance
  script also plays with the official runtime.

The skeleton covers every inheritance mode under a parent that rotates,
squashes, shears and (on the right arm) reflects; combined and per-axis
timelines; linear, stepped and Bezier curves; slot attachment (mouth and
eyes), colour and draw-order timelines; blend modes; list and dict skins with
a default-skin fallback and a skin-required bone.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_rigs  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

# -- images -----------------------------------------------------------------------------------

def _canvas(w, h):
    return Image.new("RGBA", (w, h), (0, 0, 0, 0))


def draw_images() -> dict[str, Image.Image]:
    ims: dict[str, Image.Image] = {}
    im = _canvas(70, 110)
    d = ImageDraw.Draw(im)
    d.rounded_rectangle((2, 2, 67, 107), 16, fill=(70, 120, 200, 255), outline=(30, 50, 110, 255),
                        width=3)
    d.rectangle((28, 10, 41, 100), fill=(240, 240, 250, 255))  # a stripe: shows rotation
    ims["torso"] = im
    im = _canvas(70, 110)
    d = ImageDraw.Draw(im)
    d.rounded_rectangle((2, 2, 67, 107), 16, fill=(60, 170, 90, 255), outline=(20, 80, 40, 255),
                        width=3)
    ims["torso_alt"] = im
    im = _canvas(90, 90)
    d = ImageDraw.Draw(im)
    d.ellipse((2, 2, 87, 87), fill=(250, 214, 180, 255), outline=(150, 100, 70, 255), width=3)
    ims["head"] = im
    for name, colour in (("hair", (90, 50, 120, 255)), ("hair_alt", (200, 120, 40, 255))):
        im = _canvas(100, 50)
        d = ImageDraw.Draw(im)
        d.pieslice((2, 2, 97, 95), 180, 360, fill=colour)
        d.rectangle((70, 20, 96, 48), fill=colour)  # a lock on the right: shows reflection
        ims[name] = im
    for name, h in (("eye_open", 8), ("eye_half", 4), ("eye_closed", 1)):
        im = _canvas(20, 16)
        d = ImageDraw.Draw(im)
        d.ellipse((3, 8 - h, 16, 8 + h), fill=(30, 30, 60, 255))
        ims[name] = im
    for name, h in (("mouth_closed", 1), ("mouth_mid", 4), ("mouth_open", 8)):
        im = _canvas(24, 20)
        d = ImageDraw.Draw(im)
        d.ellipse((2, 10 - h - 1, 21, 10 + h + 1), fill=(170, 40, 60, 255))
        ims[name] = im
    for name, colour in (("arm_upper", (240, 150, 60, 255)), ("arm_lower", (250, 190, 90, 255)),
                         ("leg", (60, 60, 90, 255))):
        im = _canvas(56, 18)
        d = ImageDraw.Draw(im)
        d.rounded_rectangle((1, 1, 54, 16), 7, fill=colour, outline=(90, 50, 20, 255), width=2)
        d.rectangle((44, 4, 52, 13), fill=(255, 255, 255, 255))  # the far end is marked
        ims[name] = im
    im = _canvas(22, 22)
    ImageDraw.Draw(im).ellipse((1, 1, 20, 20), fill=(250, 214, 180, 255),
                               outline=(150, 100, 70, 255), width=2)
    ims["hand"] = im
    im = _canvas(20, 12)
    ImageDraw.Draw(im).ellipse((1, 1, 18, 10), fill=(255, 90, 120, 160))
    ims["blush"] = im
    im = _canvas(130, 26)
    ImageDraw.Draw(im).ellipse((1, 1, 128, 24), fill=(90, 90, 120, 255))
    ims["shadow"] = im
    im = _canvas(44, 44)
    yy, xx = np.mgrid[0:44, 0:44]
    r = np.hypot(xx - 21.5, yy - 21.5) / 21.5
    arr = np.zeros((44, 44, 4), np.uint8)
    arr[..., 0], arr[..., 1], arr[..., 2] = 255, 230, 120
    arr[..., 3] = np.clip((1 - r) * 255, 0, 255).astype(np.uint8)
    ims["glow"] = Image.fromarray(arr)
    im = _canvas(30, 24)  # a star with transparent margins (trimmed in the atlases)
    pts = []
    for k in range(10):
        ang = -np.pi / 2 + k * np.pi / 5
        rad = 9 if k % 2 == 0 else 4
        pts.append((17 + rad * np.cos(ang), 13 + rad * np.sin(ang)))
    ImageDraw.Draw(im).polygon(pts, fill=(255, 210, 0, 255), outline=(160, 110, 0, 255))
    ims["star"] = im
    im = _canvas(40, 14)
    d = ImageDraw.Draw(im)
    d.polygon([(0, 0), (20, 7), (0, 14)], fill=(220, 40, 90, 255))
    d.polygon([(40, 0), (20, 7), (40, 14)], fill=(220, 40, 90, 255))
    ims["ribbon"] = im
    return ims


# -- the skeleton (a version-neutral description) ---------------------------------------------

BONES = [
    # name, parent, fields
    ("root", None, {}),
    ("hip", "root", {"y": 100}),
    ("torso", "hip", {"y": 5, "rotation": 90, "length": 100, "shearY": 4}),
    ("neck", "torso", {"x": 100, "length": 15}),
    ("head", "neck", {"x": 15, "inherit": "noScale", "length": 80}),
    ("hair", "head", {"x": 78, "rotation": 90, "inherit": "noRotationOrReflection"}),
    ("ribbon", "hair", {"x": 38, "y": 18, "rotation": -20, "skin": True}),
    ("eye_l", "head", {"x": 45, "y": 18, "inherit": "onlyTranslation"}),
    ("eye_r", "head", {"x": 45, "y": -18, "rotation": -90, "inherit": "noScaleOrReflection"}),
    ("mouth", "head", {"x": 20, "rotation": -90}),
    ("blush", "head", {"x": 30, "y": 28, "rotation": -90}),
    ("glow", "head", {"x": 95, "y": 40, "inherit": "onlyTranslation"}),
    ("arm_l_upper", "torso", {"x": 85, "y": 38, "rotation": 160, "shearX": 10, "length": 45}),
    ("arm_l_lower", "arm_l_upper", {"x": 45, "rotation": 20, "scaleX": 0.9, "length": 42}),
    ("arm_r_upper", "torso", {"x": 85, "y": -38, "rotation": -160, "scaleX": 1.05, "scaleY": -1,
                              "length": 45}),
    ("arm_r_lower", "arm_r_upper", {"x": 45, "rotation": -20, "inherit": "noScale",
                                    "scaleY": 1.2, "length": 42}),
    ("hand_r", "arm_r_lower", {"x": 46, "rotation": 15, "inherit": "noScaleOrReflection"}),
    ("hand_l", "arm_l_lower", {"x": 46, "inherit": "noRotationOrReflection"}),
    ("leg_l", "hip", {"x": -18, "rotation": -95, "length": 56}),
    ("leg_r", "hip", {"x": 18, "rotation": 95, "scaleX": -1, "length": 56, "shearY": -6}),
    ("shadow", "root", {"y": 4, "inherit": "onlyTranslation"}),
]

# slot name, bone, attachment, extra
SLOTS = [
    ("shadow", "shadow", "shadow", {"blend": "multiply"}),
    ("arm_r_upper", "arm_r_upper", "arm_upper", {}),
    ("arm_r_lower", "arm_r_lower", "arm_lower", {}),
    ("hand_r", "hand_r", "hand", {}),
    ("star", "hand_r", "star", {}),
    ("leg_l", "leg_l", "leg", {}),
    ("leg_r", "leg_r", "leg", {"color": "e0e0ffff"}),
    ("torso", "torso", "torso", {}),
    ("head", "head", "head", {}),
    ("blush", "blush", "blush", {"blend": "additive", "color": "ffffff00"}),
    ("eye_l", "eye_l", "eye_open", {}),
    ("eye_r", "eye_r", "eye_open", {}),
    ("mouth", "mouth", "mouth_closed", {}),
    ("hair", "hair", "hair", {}),
    ("ribbon", "ribbon", "ribbon", {}),
    ("arm_l_upper", "arm_l_upper", "arm_upper", {}),
    ("arm_l_lower", "arm_l_lower", "arm_lower", {}),
    ("hand_l", "hand_l", "hand", {}),
    ("glow", "glow", "glow", {"blend": "screen", "color": "ffffffc0"}),
]


def _region(w, h, **extra):
    return {"width": w, "height": h, **extra}


def default_skin() -> dict:
    return {
        "shadow": {"shadow": _region(130, 26)},
        "arm_r_upper": {"arm_upper": _region(56, 18, x=22)},
        "arm_r_lower": {"arm_lower": _region(56, 18, x=22)},
        "hand_r": {"hand": _region(22, 22, x=6)},
        "star": {"star": _region(30, 24, x=12, y=-14, rotation=30, scaleX=1.2, scaleY=0.8)},
        "leg_l": {"leg": _region(56, 18, x=28)},
        "leg_r": {"leg": _region(56, 18, x=28)},
        "torso": {"torso": _region(70, 110, x=50, rotation=-90)},
        "head": {"head": _region(90, 90, x=40, rotation=-90)},
        "blush": {"blush": _region(20, 12)},
        "eye_l": {k: _region(20, 16) for k in ("eye_open", "eye_half", "eye_closed")},
        "eye_r": {k: _region(20, 16) for k in ("eye_open", "eye_half", "eye_closed")},
        "mouth": {k: _region(24, 20) for k in ("mouth_closed", "mouth_mid", "mouth_open")},
        "hair": {"hair": _region(100, 50, x=-4, y=6, rotation=-90)},
        "arm_l_upper": {"arm_upper": _region(56, 18, x=22)},
        "arm_l_lower": {"arm_lower": _region(56, 18, x=22)},
        "hand_l": {"hand": _region(22, 22, x=6, rotation=10)},
        "glow": {"glow": _region(44, 44, scaleX=1.5, scaleY=1.5)},
    }


def alt_skin() -> dict:
    return {
        "hair": {"hair": _region(100, 50, x=-4, y=6, rotation=-90, path="hair_alt",
                                 color="fff0e0ff")},
        "torso": {"torso": {"name": "torso_alt", "path": "torso_alt", "width": 70, "height": 110,
                            "x": 50, "rotation": -90}},
        "ribbon": {"ribbon": _region(40, 14)},
    }


# keys: (time, values..., curve) with curve None (linear), "stepped" or (c1, c2, c3, c4)
# normalised (the 3.x form); 4.x files get the same curves in absolute units
EASE = (0.25, 0.0, 0.75, 1.0)
SNAP = (0.1, 0.6, 0.3, 1.0)
LAZY = (0.6, 0.0, 0.9, 0.4)


def talk_timelines() -> dict:
    return {
        "bones": {
            "torso": {
                "rotate": [(0, 0, EASE), (0.5, 8, EASE), (1.0, -6, SNAP), (1.5, 4, None),
                           (2.0, 0, None)],
                "scale": [(0, 1, 1, LAZY), (0.375, 1.08, 0.93, EASE), (0.75, 1, 1, None),
                          (2.0, 1, 1, None)],
                "shear": [(0, 0, 0, None), (1.0, 8, -4, EASE), (2.0, 0, 0, None)],
            },
            "hip": {"translate": [(0, 0, 0, "stepped"), (0.25, 0, 10, None), (0.5, 0, 0, EASE),
                                  (1.0, 5, 0, None), (2.0, 0, 0, None)]},
            "head": {"rotate": [(0, 0, EASE), (0.625, 12, EASE), (1.25, -10, LAZY),
                                (2.0, 0, None)]},
            "hair": {"rotate": [(0, 0, EASE), (1.0, 10, EASE), (2.0, 0, None)]},
            "arm_l_upper": {"rotate": [(0, 0, EASE), (0.5, -60, SNAP), (1.0, 30, EASE),
                                       (1.5, -45, LAZY), (2.0, 0, None)]},
            "arm_l_lower": {"rotate": [(0, 0, EASE), (0.75, 40, EASE), (1.5, -20, None),
                                       (2.0, 0, None)],
                            "scale": [(0.25, 1, 1, None), (1.0, 1.2, 0.8, None),
                                      (1.75, 1, 1, None)]},
            "arm_r_upper": {"rotate": [(0, 0, EASE), (1.0, 35, EASE), (2.0, 0, None)]},
            "arm_r_lower": {"rotate": [(0, 0, SNAP), (1.0, -50, EASE), (2.0, 0, None)],
                            "shear": [(0, 0, 0, None), (1.0, 0, 12, None), (2.0, 0, 0, None)]},
            "ribbon": {"rotate": [(0, 0, EASE), (1.0, 40, EASE), (2.0, 0, None)]},
            "shadow": {"scale": [(0, 1, 1, EASE), (0.375, 1.15, 1, EASE), (0.75, 1, 1, None)]},
            "leg_r": {"rotate": [(0.5, 0, None), (1.0, -15, "stepped"), (1.5, 0, None)]},
        },
        "slots": {
            "mouth": {"attachment": [(0, "mouth_closed"), (0.25, "mouth_open"),
                                     (0.375, "mouth_mid"), (0.5, "mouth_open"),
                                     (0.625, "mouth_closed"), (0.75, "mouth_mid"),
                                     (0.875, "mouth_open"), (1.0, "mouth_mid"),
                                     (1.125, "mouth_closed")]},
            "eye_l": {"attachment": [(0, "eye_open"), (0.5, "eye_closed"), (0.625, "eye_half"),
                                     (0.75, "eye_open"), (1.375, "eye_half"),
                                     (1.5, "eye_closed"), (1.75, "eye_half"),
                                     (1.875, "eye_open")]},
            "eye_r": {"attachment": [(0, "eye_open"), (0.5, "eye_closed"), (0.625, "eye_half"),
                                     (0.75, "eye_open"), (1.375, "eye_half"),
                                     (1.5, "eye_closed"), (1.75, "eye_half"),
                                     (1.875, "eye_open")]},
            "blush": {"color": [(0, "ffffff00", EASE), (1.0, "ffffffff", EASE),
                                (2.0, "ffffff00", None)]},
            "torso": {"color": [(0, "ffffffff", None), (0.875, "ffb0b0ff", "stepped"),
                                (1.125, "ffffffff", None)]},
            "star": {"attachment": [(1.25, None), (1.625, "star")]},
        },
        "drawOrder": [(1.0, [("arm_l_upper", -8), ("arm_l_lower", -8), ("hand_l", -8)]),
                      (1.5, [])],
    }


def wrap_timelines(four: bool) -> dict:
    tl = {"bones": {
        # 3.x turns the short way round between these keys; 4.x takes the values as they are
        "arm_r_upper": {"rotate": [(0, 170, None), (0.5, -170, EASE), (1.0, 160, "stepped"),
                                   (1.25, -150, None)]},
        "head": {"rotate": [(0, 350, SNAP), (0.5, 10, None), (1.0, 0, None)]},
        "arm_l_upper": {"rotate": [(0, -179, None), (1.0, 181, None)]},
        "torso": {"translate": [(0, 0, 0, (0.2, 1.3, 0.5, -0.4)), (0.75, 20, -10, None),
                                (1.25, 0, 0, None)]},
    }}
    return tl


def _absolute(curve, t0, vals0, t1, vals1):
    """A normalised curve in 4.x absolute units, one (cx1, cy1, cx2, cy2) per value."""
    c1, c2, c3, c4 = curve
    out = []
    for v0, v1 in zip(vals0, vals1):
        out += [t0 + c1 * (t1 - t0), v0 + c2 * (v1 - v0), t0 + c3 * (t1 - t0), v0 + c4 * (v1 - v0)]
    return [round(x, 6) for x in out]


def _rgba(text):
    return [int(text[i:i + 2], 16) / 255 for i in range(0, 8, 2)]


def _timeline_keys(keys, value_names, version, colour=False):
    """Build JSON keys; ``keys`` are (time, *values, curve)."""
    out = []
    for i, k in enumerate(keys):
        t, vals, curve = k[0], list(k[1:-1]), k[-1]
        key = {"time": t} if t or version < (3, 8) else {}  # 3.7 needs every time
        for name, v in zip(value_names, vals):
            key[name] = v
        if curve is not None and i < len(keys) - 1:
            if curve == "stepped":
                key["curve"] = "stepped"
            elif version >= (4, 0):
                nxt = keys[i + 1]
                v0 = _rgba(vals[0]) if colour else vals
                v1 = _rgba(nxt[1]) if colour else list(nxt[1:-1])
                key["curve"] = _absolute(curve, t, v0, nxt[0], v1)
            elif version >= (3, 8):
                key["curve"], key["c2"], key["c3"], key["c4"] = curve
            else:
                key["curve"] = list(curve)
        out.append(key)
    return out


def animation_doc(tl: dict, version: tuple[int, int]) -> dict:
    four = version >= (4, 0)
    anim: dict = {}
    bones = {}
    for bone, tls in tl.get("bones", {}).items():
        out = {}
        for name, keys in tls.items():
            if name == "rotate":
                out["rotate"] = _timeline_keys(keys, ["value" if four else "angle"], version)
            elif four and bone == "hip" and name == "translate":  # 4.x: the per-axis form
                out["translatex"] = _timeline_keys([(k[0], k[1], k[3]) for k in keys], ["value"],
                                                   version)
                out["translatey"] = _timeline_keys([(k[0], k[2], k[3]) for k in keys], ["value"],
                                                   version)
            else:
                out[name] = _timeline_keys(keys, ["x", "y"], version)
        bones[bone] = out
    slots = {}
    for slot, tls in tl.get("slots", {}).items():
        out = {}
        for name, keys in tls.items():
            if name == "attachment":
                out["attachment"] = [({"time": t} if t or version < (3, 8) else {}) | {"name": n}
                                     for t, n in keys]
            elif four and slot == "blush":  # 4.x: an alpha timeline
                out["alpha"] = _timeline_keys([(t, _rgba(c)[3], cv) for t, c, cv in keys],
                                              ["value"], version)
            elif four:
                out["rgba"] = _timeline_keys(keys, ["color"], version, colour=True)
            else:
                out["color"] = _timeline_keys(keys, ["color"], version, colour=True)
        slots[slot] = out
    if slots:
        anim["slots"] = slots
    if bones:
        anim["bones"] = bones
    if "drawOrder" in tl:
        anim["drawOrder"] = [({"time": t} if t or version < (3, 8) else {}) | (
            {"offsets": [{"slot": s, "offset": o} for s, o in offs]} if offs else {})
            for t, offs in tl["drawOrder"]]
    return anim


def skeleton_doc(version: tuple[int, int], spine: str, images: str | None) -> dict:
    four = version >= (4, 0)
    bones = []
    for name, parent, fields in BONES:
        b = {"name": name}
        if parent:
            b["parent"] = parent
        for k, v in fields.items():
            if k == "inherit":
                b["inherit" if version >= (4, 2) else "transform"] = v
            elif k == "skin":
                if version >= (3, 8):
                    b["skin"] = True
            else:
                b[k] = v
        bones.append(b)
    slots = []
    for name, bone, att, extra in SLOTS:
        s = {"name": name, "bone": bone, "attachment": att}
        s.update(extra)
        slots.append(s)
    skeleton = {"hash": "kumo", "spine": spine, "x": -110, "y": -10, "width": 220, "height": 340}
    if images:
        skeleton["images"] = images
    doc = {"skeleton": skeleton, "bones": bones, "slots": slots}
    alt = alt_skin()
    if version >= (3, 8):
        doc["skins"] = [{"name": "default", "attachments": default_skin()},
                        {"name": "alt", "bones": ["ribbon"], "attachments": alt}]
    else:
        doc["skins"] = {"default": default_skin(), "alt": alt}
    anims = {"talk": animation_doc(talk_timelines(), version)}
    if version >= (4, 2):
        anims["talk"]["bones"]["eye_l"] = {"inherit": [
            ({"time": t} if t else {}) | {"inherit": m} for t, m, *_ in
            [(0, "onlyTranslation"), (1.0, "normal"), (1.5, "onlyTranslation")]]}
    wrap = animation_doc(wrap_timelines(four), version)
    if four:  # a Bezier between two equal values: only the 4.x absolute encoding can say it
        wrap["bones"]["hair"] = {"rotate": [{"curve": [0.3, 25, 0.7, -25]}, {"time": 1.0}]}
    anims["wrap"] = wrap
    doc["animations"] = anims
    return doc


# -- atlases ----------------------------------------------------------------------------------

ROTATED = {"arm_upper", "arm_lower", "leg", "ribbon", "torso_alt"}
TRIMMED = {"star", "eye_open", "eye_half", "eye_closed", "glow", "mouth_closed"}


def _trim_box(im: Image.Image) -> tuple[int, int, int, int]:
    box = im.getbbox()
    return box if box is not None else (0, 0, 1, 1)


def pack_atlas(ims: dict[str, Image.Image], page_name: str, syntax: str, scale: float,
               pma: bool) -> tuple[str, Image.Image]:
    """Shelf-pack the images (rotating and trimming some) into one page; return atlas text."""
    items = []
    for name in sorted(ims):
        im = ims[name]
        if scale != 1.0:
            im = im.resize((max(1, round(im.width * scale)), max(1, round(im.height * scale))),
                           Image.LANCZOS)
        ow, oh = im.size
        left, top, right, bottom = (0, 0, ow, oh)
        if name in TRIMMED:
            left, top, right, bottom = _trim_box(im)
        kept = im.crop((left, top, right, bottom))
        w, h = kept.size
        rotate = name in ROTATED
        stored = kept.transpose(Image.Transpose.ROTATE_90) if rotate else kept  # CCW
        offx, offy = left, oh - bottom
        items.append((name, stored, w, h, rotate, offx, offy, ow, oh))
    page_w = 256 if scale == 1.0 else 128
    x = y = 2
    shelf = 0
    placed = []
    for it in items:
        stored = it[1]
        if x + stored.width + 2 > page_w:
            x, y = 2, y + shelf + 2
            shelf = 0
        placed.append((it, x, y))
        x += stored.width + 2
        shelf = max(shelf, stored.height)
    page_h = y + shelf + 2
    page_h = 1 << (page_h - 1).bit_length()
    page = Image.new("RGBA", (page_w, page_h), (0, 0, 0, 0))
    for (_, stored, *_), px, py in placed:
        page.paste(stored, (px, py))
    if pma:
        arr = np.asarray(page).astype(np.float64)
        arr[..., :3] = np.round(arr[..., :3] * arr[..., 3:4] / 255.0)
        page = Image.fromarray(arr.astype(np.uint8))
    lines = []
    if syntax == "old":
        lines += ["", page_name, f"size: {page_w},{page_h}", "format: RGBA8888",
                  "filter: Linear,Linear", "repeat: none"]
        for (name, _, w, h, rotate, offx, offy, ow, oh), px, py in placed:
            lines += [name, f"  rotate: {'true' if rotate else 'false'}", f"  xy: {px}, {py}",
                      f"  size: {w}, {h}", f"  orig: {ow}, {oh}", f"  offset: {offx}, {offy}",
                      "  index: -1"]
    else:
        lines += [page_name, f"size:{page_w},{page_h}", "filter:Linear,Linear"]
        if pma:
            lines.append("pma:true")
        if scale != 1.0:
            lines.append(f"scale:{scale}")
        for (name, _, w, h, rotate, offx, offy, ow, oh), px, py in placed:
            lines += [name, f"bounds:{px},{py},{w},{h}"]
            if (offx, offy, ow, oh) != (0, 0, w, h):
                lines.append(f"offsets:{offx},{offy},{ow},{oh}")
            if rotate:
                lines.append("rotate:90")
    return "\n".join(lines) + "\n", page


# -- cases ------------------------------------------------------------------------------------

TALK_TIMES = [f / 24 for f in range(0, 49)] + [0.0123, 0.3, 0.777, 1.2345, 1.999, 2.5]
WRAP_TIMES = [f / 24 for f in range(0, 31)] + [0.111, 0.61, 1.3]
SAMPLES = [{"skin": None, "animation": "talk", "times": TALK_TIMES},
           {"skin": None, "animation": "wrap", "times": WRAP_TIMES},
           {"skin": "alt", "animation": "talk", "times": TALK_TIMES[:49:3]}]

CASES = [
    {"name": "kumo37", "skeleton": "kumo37.json", "runtime": "3.7", "images": "images"},
    {"name": "kumo38", "skeleton": "kumo38.json", "runtime": "3.8", "atlas": "kumo38.atlas"},
    {"name": "kumo41", "skeleton": "kumo41.json", "runtime": "4.1", "images": "images"},
    {"name": "kumo42", "skeleton": "kumo42.json", "runtime": "4.2", "atlas": "kumo42.atlas"},
]
#: Sakuga exports the conformance script plays back (skeleton, runtime, animation, settings)
EXPORTS = [
    {"name": "kumo38_sakuga", "source": "kumo38.json", "runtime": "3.8", "atlas": "kumo38.atlas",
     "animation": "talk", "koma": 3, "spacing": "both"},
    {"name": "kumo42_sakuga", "source": "kumo42.json", "runtime": "4.2", "atlas": "kumo42.atlas",
     "animation": "talk", "koma": 2, "spacing": "tsume"},
]
ROLE_FLAGS = dict(mouth_slot="mouth", eye_slots=("eye_l", "eye_r"))


def export_case(case: dict, out_dir: Path) -> int:
    """Export one sakuga case with the package (mouth and eyes as roles; the mouth's
    sequence frames ``mouth_frames``); returns the plan's frame count."""
    sys.path.insert(0, str(ROOT))
    from sakuga_render.io.spine import RoleSpec, export_spine, load_spine
    from sakuga_render.plan import build_plan
    from sakuga_render.rig import Role
    from sakuga_render.shot import SakugaSettings
    from sakuga_render.timing import Spacing

    frames = tuple(case["mouth_frames"]) if "mouth_frames" in case else None
    roles = [RoleSpec(Role.MOUTH_OPEN, slot="mouth", frames=frames, origin="--mouth-slot"),
             RoleSpec(Role.EYE_OPEN, slot="eye_l", origin="--eye-slots"),
             RoleSpec(Role.EYE_OPEN, slot="eye_r", origin="--eye-slots")]
    images = ({"atlas": HERE / case["atlas"]} if "atlas" in case
              else {"images": HERE / case["images"]})
    imp = load_spine(HERE / case["source"], animation=case["animation"],
                     roles=roles if case.get("roles", True) else (), **images)
    settings = SakugaSettings(koma=case["koma"], spacing=Spacing(case["spacing"]))
    plan = build_plan(case["name"], imp.rig, imp.motion, settings)
    out = out_dir / f"{case['name']}.json"
    export_spine(imp, plan, out)
    return plan.n_frames


def main() -> None:
    ims = draw_images()
    img_dir = HERE / "images"
    img_dir.mkdir(exist_ok=True)
    for name, im in ims.items():
        im.save(img_dir / f"{name}.png")
    versions = {"kumo37": ((3, 7), "3.7.94", "./images/"), "kumo38": ((3, 8), "3.8.99", None),
                "kumo41": ((4, 1), "4.1.24", "./images/"), "kumo42": ((4, 2), "4.2.35", None)}
    for name, (version, spine, images) in versions.items():
        doc = skeleton_doc(version, spine, images)
        (HERE / f"{name}.json").write_text(json.dumps(doc, indent=1) + "\n")
    text, page = pack_atlas(ims, "kumo38.png", "old", 1.0, False)
    (HERE / "kumo38.atlas").write_text(text)
    page.save(HERE / "kumo38.png")
    text, page = pack_atlas(ims, "kumo42.png", "new", 0.5, True)
    (HERE / "kumo42.atlas").write_text(text)
    page.save(HERE / "kumo42.png")
    cases = copy.deepcopy(CASES)
    for c in cases:
        c["samples"] = SAMPLES
    make_rigs.write_rigs()
    cases += copy.deepcopy(make_rigs.CASES)
    exports = []
    out_dir = HERE / "exported"
    out_dir.mkdir(exist_ok=True)
    for e in EXPORTS + make_rigs.EXPORTS:
        n_frames = export_case(e, out_dir)
        exports.append({**e, "skeleton": f"exported/{e['name']}.json",
                        "animation_played": f"{e['animation']}_sakuga",
                        "frames": list(range(n_frames))})
    (HERE / "cases.json").write_text(json.dumps({"cases": cases, "exports": exports}, indent=1)
                                     + "\n")
    print(f"wrote the Spine fixtures in {HERE}")


if __name__ == "__main__":
    main()
