#!/usr/bin/env python3
"""Draw the background paintings and the hair ribbon of the pan shot, and derive its rig.

Writes, deterministically (no randomness, no fonts; Pillow only, 2x
supersampled and downsampled with LANCZOS):

* ``sample_parts/bg_far.png``: sky, clouds and hills (opaque), for parallax 0.5;
* ``sample_parts/bg_near.png``: a grass bank, a path, trees and a fence
  (transparent above the ground), for parallax 1;
* ``sample_parts/ribbon.png``: a red hair ribbon (bow and two tails), knot at the pivot;
* ``rigs/hana/pan.rig.json``: ``rigs/hana/rig.json`` with bones ``hair_back``
  and ``bangs`` (children of ``head``, so the hair can sway on its own koma)
  and a ``ribbon`` part on a ``ribbon`` bone. The setup pose looks as the
  original rig's.

Usage, from the repository root::

    .venv/bin/python sample_parts/draw_background.py
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from PIL import Image, ImageDraw

HERE = Path(__file__).resolve().parent
RIG_PATH = HERE.parent / "rigs" / "hana" / "rig.json"
PAN_RIG_PATH = HERE.parent / "rigs" / "hana" / "pan.rig.json"

SS = 2                       # supersampling
W, H = 2480, 1080            # painting size (the canvas is 1920x1080; the pan needs more)
LINE = (59, 38, 55, 255)
RIBBON = (224, 75, 92, 255)
RIBBON_SH = (183, 53, 75, 255)
RIBBON_KNOT = (150, 40, 62, 255)
RIBBON_PIVOT = (70, 34)      # the knot, in ribbon.png pixels


def _s(points):
    return [(x * SS, y * SS) for x, y in points]


def _down(im: Image.Image) -> Image.Image:
    return im.resize((im.width // SS, im.height // SS), Image.Resampling.LANCZOS)


def _lerp(a, b, t):
    return tuple(round(x + (y - x) * t) for x, y in zip(a, b))


def draw_far() -> Image.Image:
    """Sky gradient, soft clouds, two ranges of hills."""
    im = Image.new("RGBA", (W * SS, H * SS))
    d = ImageDraw.Draw(im)
    top, bottom = (120, 170, 224, 255), (214, 232, 246, 255)
    for y in range(H * SS):
        d.line([(0, y), (W * SS, y)], fill=_lerp(top, bottom, y / (H * SS)))
    for i, (cx, cy, r) in enumerate([(260, 170, 70), (900, 120, 55), (1500, 200, 80),
                                     (2100, 140, 60)]):
        for k in range(5):
            ox = (k - 2) * r * 0.8
            oy = -abs(k - 2) * r * 0.18
            rr = r * (1.0 - abs(k - 2) * 0.18)
            d.ellipse(_s([(cx + ox - rr, cy + oy - rr * 0.7), (cx + ox + rr, cy + oy + rr * 0.7)]),
                      fill=(250, 252, 255, 255))
    for base, amp, period, phase, colour in [(640, 90, 900, 0.3, (150, 184, 200, 255)),
                                             (720, 70, 620, 1.7, (118, 166, 150, 255))]:
        pts = [(x, base - amp * (0.6 * math.sin(2 * math.pi * x / period + phase)
                                 + 0.4 * math.sin(2 * math.pi * x / (period * 0.43) + 2 * phase)))
               for x in range(0, W + 1, 8)]
        d.polygon(_s(pts + [(W, H), (0, H)]), fill=colour)
    return _down(im)


def draw_near() -> Image.Image:
    """A grass bank with a path, trees and a fence; transparent above the ground."""
    im = Image.new("RGBA", (W * SS, H * SS), (0, 0, 0, 0))
    d = ImageDraw.Draw(im)
    ground = [(x, 820 - 26 * math.sin(2 * math.pi * x / 1400 + 0.8)) for x in range(0, W + 1, 8)]
    d.polygon(_s(ground + [(W, H), (0, H)]), fill=(128, 186, 96, 255), outline=LINE)
    d.line(_s(ground), fill=LINE, width=4 * SS)
    d.polygon(_s([(0, 1000), (W, 930), (W, 990), (0, 1080)]), fill=(226, 204, 160, 255))
    for x in range(80, W, 160):  # fence
        gy = 820 - 26 * math.sin(2 * math.pi * x / 1400 + 0.8)
        d.rectangle(_s([(x - 7, gy - 90), (x + 7, gy + 10)]), fill=(246, 240, 226, 255),
                    outline=LINE, width=3 * SS)
    for x0 in range(0, W - 80, 160):
        x1 = x0 + 160
        g0 = 820 - 26 * math.sin(2 * math.pi * (x0 + 80) / 1400 + 0.8)
        d.line(_s([(x0 + 80, g0 - 60), (x1 + 80, g0 - 60)]), fill=LINE, width=3 * SS)
    for cx, size in [(330, 1.0), (1210, 1.25), (2050, 0.9)]:  # trees
        gy = 820 - 26 * math.sin(2 * math.pi * cx / 1400 + 0.8)
        tw, th = 34 * size, 260 * size
        d.rectangle(_s([(cx - tw / 2, gy - th), (cx + tw / 2, gy + 6)]), fill=(126, 86, 62, 255),
                    outline=LINE, width=4 * SS)
        for ox, oy, r in [(0, -1.25, 1.0), (-0.7, -0.95, 0.75), (0.7, -0.95, 0.75)]:
            rr = 120 * size * r
            px, py = cx + ox * 120 * size, gy - th + oy * 120 * size + 110 * size
            d.ellipse(_s([(px - rr, py - rr), (px + rr, py + rr)]), fill=(84, 150, 88, 255),
                      outline=LINE, width=4 * SS)
    return _down(im)


def draw_ribbon() -> Image.Image:
    """A bow with two tails hanging from the knot (at `RIBBON_PIVOT`)."""
    w, h = 140, 150
    im = Image.new("RGBA", (w * SS, h * SS), (0, 0, 0, 0))
    d = ImageDraw.Draw(im)
    kx, ky = RIBBON_PIVOT
    for sign in (-1, 1):
        tail = [(kx + sign * 4, ky + 4), (kx + sign * 30, ky + 100), (kx + sign * 16, ky + 92),
                (kx + sign * 8, ky + 110), (kx - sign * 4, ky + 8)]
        d.polygon(_s(tail), fill=RIBBON_SH, outline=LINE, width=3 * SS)
        loop = [(kx, ky), (kx + sign * 58, ky - 26), (kx + sign * 64, ky + 6),
                (kx + sign * 54, ky + 30), (kx, ky + 6)]
        d.polygon(_s(loop), fill=RIBBON, outline=LINE, width=3 * SS)
    d.ellipse(_s([(kx - 13, ky - 12), (kx + 13, ky + 14)]), fill=RIBBON_KNOT, outline=LINE,
              width=3 * SS)
    return _down(im)


def pan_rig(ribbon_size: tuple[int, int]) -> dict:
    """``rig.json`` with hair bones and the ribbon (same setup pose)."""
    doc = json.loads(RIG_PATH.read_text())
    doc["name"] = "hana_pan"
    bones = doc["bones"]
    at = next(i for i, b in enumerate(bones) if b["name"] == "head") + 1
    hair_bones = [{"name": "hair_back", "parent": "head", "x": 0, "y": -340, "rotation_deg": 0},
                  {"name": "bangs", "parent": "head", "x": 0, "y": -330, "rotation_deg": 0},
                  {"name": "ribbon", "parent": "head", "x": 150, "y": -318, "rotation_deg": 0}]
    doc["bones"] = bones[:at] + hair_bones + bones[at:]
    for part in doc["parts"]:
        if part["name"] in ("hair_back", "bangs"):
            bone = next(b for b in hair_bones if b["name"] == part["name"])
            part["bone"] = part["name"]
            part["offset"] = [part["offset"][0] - bone["x"], part["offset"][1] - bone["y"]]
    doc["parts"].append({"name": "ribbon", "bone": "ribbon", "image": "ribbon.png",
                         "pivot": list(RIBBON_PIVOT), "offset": [0, 0], "order": 41})
    return doc


def main() -> int:
    far, near, ribbon = draw_far(), draw_near(), draw_ribbon()
    for name, im in (("bg_far.png", far), ("bg_near.png", near), ("ribbon.png", ribbon)):
        im.save(HERE / name, optimize=True)
        print(f"{name:12s} {im.width}x{im.height}")
    PAN_RIG_PATH.write_text(json.dumps(pan_rig(ribbon.size), indent=1) + "\n")
    print(f"wrote {PAN_RIG_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
