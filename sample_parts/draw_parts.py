#!/usr/bin/env python3
"""Draw the part images of the bundled sample character "hana".

Every part is drawn at 4x size with Pillow's ImageDraw (polygons, lines with
round joints, ellipses), cropped to its content plus a transparent border, and
downsampled with LANCZOS (Pillow premultiplies RGBA while resizing, so edges
stay clean).  The script is deterministic: no randomness, no fonts.

Each part is drawn in the space of the bone it rides on (y-down pixels at the
final size, see docs/formats.md), around an *anchor* point: the anchor is the
part's pivot, and its position in the bone's space is the part's offset.  Arm
parts are drawn hanging along +y with the joint at the anchor.

Usage, from the repository root::

    .venv/bin/python sample_parts/draw_parts.py          # writes sample_parts/*.png
    .venv/bin/python sample_parts/draw_parts.py --rig    # also rewrites rigs/hana/rig.json

Without ``--rig`` it checks that rigs/hana/rig.json still matches the images
(sizes, pivots) and says so if it does not.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from PIL import Image, ImageChops, ImageDraw, ImageFilter, ImageMath, ImageOps

HERE = Path(__file__).resolve().parent
RIG_PATH = HERE.parent / "rigs" / "hana" / "rig.json"

SS = 4          # supersampling factor
LW = 4.5        # line width at the final size, pixels
BORDER = 12     # border around the content before downsampling, final pixels; LANCZOS
                # spreads an edge by up to 3 px, so at least 9 px stay fully transparent


def rgb(hex_: str, alpha: int = 255) -> tuple[int, int, int, int]:
    h = hex_.lstrip("#")
    return (int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16), alpha)


# ---------------------------------------------------------------- palette --
LINE = rgb("3b2637")        # one line colour for every outline
SKIN = rgb("ffe9de")
SKIN_SH = rgb("f6c7b8")
HAIR = rgb("8e5a47")
HAIR_SH = rgb("6c4236")
HAIR_HI = rgb("b98671")
SCLERA = rgb("ffffff")
SCLERA_SH = rgb("dfe2f1")
IRIS = rgb("4b86c6")
IRIS_DK = rgb("2b4c8c")
IRIS_LT = rgb("8fc5ee")
PUPIL = rgb("1f2143")
WHITE = rgb("ffffff")
SHIRT = rgb("fbfbfe")
SHIRT_SH = rgb("d8ddee")
COLLAR = rgb("30406f")
RIBBON = rgb("e04b5c")
RIBBON_SH = rgb("b7354b")
MOUTH_IN = rgb("7c2e40")
TONGUE = rgb("ee8c98")
BLUSH = rgb("ff8d9a")
PETAL = rgb("ffa9c6")
PETAL_SH = rgb("f37fa8")
FLOWER_C = rgb("ffd46b")

# -------------------------------------------------------------- layout ----
# Bone positions (world = canvas pixels, y down) in the setup pose.
CANVAS_W, CANVAS_H = 1920, 1080
ROOT = (960, 1080)
TORSO_W = (960, 950)            # torso bone, chest/waist
NECK_W = (960, 592)             # neck bone, base of the neck
HEAD_W = (960, 485)             # head bone, just above the chin
SHOULDER_X, SHOULDER_Y = 180, 672   # arm_l_upper at (960+180, 672)
UPPER_LEN = 250                 # shoulder to elbow
FORE_LEN = 205                  # elbow to wrist

# Face features in head space (origin = head bone).
EYE_X, EYE_Y = 72, -120
EYE_SCALE = 1.12                # the eye drawing is scaled, its lines are not
BROW_X, BROW_Y = 75, -186
NOSE = (2, -50)
MOUTH = (0, -20)
BLUSH_Y = -64

# Joint radii of the arm (upper arm ends in the elbow circle, the forearm
# starts with the same circle; likewise at the wrist).
SHOULDER_R = 50
ELBOW_R = 31
WRIST_R = 24


# ------------------------------------------------------------- geometry ---
def arc(cx, cy, rx, ry, a0, a1, n=None):
    """Points on an ellipse arc, angles in degrees (0 = +x, 90 = +y, y down)."""
    if n is None:
        n = max(8, int(abs(a1 - a0) / 2))
    out = []
    for i in range(n + 1):
        a = math.radians(a0 + (a1 - a0) * i / n)
        out.append((cx + rx * math.cos(a), cy + ry * math.sin(a)))
    return out


def ellipse(cx, cy, rx, ry, n=180):
    return arc(cx, cy, rx, ry, 0, 360, n)[:-1]


def _cr_point(p0, p1, p2, p3, t):
    """Centripetal Catmull-Rom point between p1 and p2 (Barry-Goldman)."""
    def knot(ti, a, b):
        return ti + max(math.hypot(b[0] - a[0], b[1] - a[1]), 1e-6) ** 0.5

    t0 = 0.0
    t1 = knot(t0, p0, p1)
    t2 = knot(t1, p1, p2)
    t3 = knot(t2, p2, p3)
    tt = t1 + (t2 - t1) * t

    def lerp(a, b, ta, tb):
        w = (tt - ta) / (tb - ta)
        return (a[0] + (b[0] - a[0]) * w, a[1] + (b[1] - a[1]) * w)

    a1 = lerp(p0, p1, t0, t1)
    a2 = lerp(p1, p2, t1, t2)
    a3 = lerp(p2, p3, t2, t3)
    b1 = lerp(a1, a2, t0, t2)
    b2 = lerp(a2, a3, t1, t3)
    return lerp(b1, b2, t1, t2)


def smooth(pts, closed=False, n=12):
    """A smooth curve through the points (centripetal Catmull-Rom)."""
    p = [tuple(map(float, q)) for q in pts]
    if closed:
        ext = [p[-1]] + p + [p[0], p[1]]
    else:
        first = (2 * p[0][0] - p[1][0], 2 * p[0][1] - p[1][1])
        last = (2 * p[-1][0] - p[-2][0], 2 * p[-1][1] - p[-2][1])
        ext = [first] + p + [last]
    out = []
    for i in range(1, len(ext) - 2):
        for k in range(n):
            out.append(_cr_point(ext[i - 1], ext[i], ext[i + 1], ext[i + 2], k / n))
    if not closed:
        out.append(p[-1])
    return out


def qbez(a, c, b, n=14):
    out = []
    for i in range(n + 1):
        t = i / n
        u = 1 - t
        out.append((u * u * a[0] + 2 * u * t * c[0] + t * t * b[0],
                    u * u * a[1] + 2 * u * t * c[1] + t * t * b[1]))
    return out


def cbez(a, c1, c2, b, n=20):
    out = []
    for i in range(n + 1):
        t = i / n
        u = 1 - t
        out.append((u ** 3 * a[0] + 3 * u * u * t * c1[0] + 3 * u * t * t * c2[0] + t ** 3 * b[0],
                    u ** 3 * a[1] + 3 * u * u * t * c1[1] + 3 * u * t * t * c2[1] + t ** 3 * b[1]))
    return out


def hull(points):
    """Convex hull (monotone chain), counter-clockwise in y-up terms."""
    pts = sorted(set((round(x, 4), round(y, 4)) for x, y in points))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def capsule(c1, r1, c2, r2):
    """Tapered capsule: the convex hull of two circles."""
    return hull(ellipse(c1[0], c1[1], r1, r1, 240) + ellipse(c2[0], c2[1], r2, r2, 240))


def mirror(pts):
    return [(-x, y) for x, y in pts]


def shift(pts, dx=0.0, dy=0.0):
    return [(x + dx, y + dy) for x, y in pts]


def normals(path):
    out = []
    n = len(path)
    for i in range(n):
        a = path[max(i - 1, 0)]
        b = path[min(i + 1, n - 1)]
        dx, dy = b[0] - a[0], b[1] - a[1]
        ln = math.hypot(dx, dy) or 1.0
        out.append((-dy / ln, dx / ln))
    return out


def offset_path(path, d):
    return [(x + nx * d, y + ny * d) for (x, y), (nx, ny) in zip(path, normals(path))]


def ribbon(path, widths):
    """A filled stroke of varying width along `path`.

    `widths` is a list of (s, w) with s in 0..1 along the arc length.
    """
    lengths = [0.0]
    for a, b in zip(path, path[1:]):
        lengths.append(lengths[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
    total = lengths[-1] or 1.0

    def width_at(s):
        for (s0, w0), (s1, w1) in zip(widths, widths[1:]):
            if s <= s1:
                return w0 + (w1 - w0) * (s - s0) / ((s1 - s0) or 1.0)
        return widths[-1][1]

    left, right = [], []
    for (x, y), (nx, ny), ln in zip(path, normals(path), lengths):
        w = width_at(ln / total) / 2
        left.append((x + nx * w, y + ny * w))
        right.append((x - nx * w, y - ny * w))
    return left + right[::-1]


def open_outline(poly, centre, radius):
    """The boundary of `poly` minus the part inside the circle (a joint cap).

    Returns an open path that starts and ends on the circle, so the stroke
    leaves the joint cap without an outline.
    """
    inside = [math.hypot(x - centre[0], y - centre[1]) <= radius + 0.05 for x, y in poly]
    n = len(poly)
    if not any(inside):
        return poly + poly[:1]
    # rotate so that the list starts with the last point of an inside run
    start = next(i for i in range(n) if inside[i] and not inside[(i + 1) % n])
    rot = poly[start:] + poly[:start]
    ins = inside[start:] + inside[:start]
    end = next(i for i in range(1, n) if ins[i])
    return rot[: end + 1]


# --------------------------------------------------------------- canvas ---
class Canvas:
    """A 4x drawing surface in a bone's space.

    bounds = (x0, y0, x1, y1) in the bone's space (final pixels); anchor =
    the part's pivot point in the same space.  With flip=True the finished
    image is mirrored left-right (the character's right side is drawn as the
    left side and mirrored, so both sides match pixel for pixel).
    """

    def __init__(self, bounds, anchor=(0, 0), flip=False, scale=1.0):
        self.x0, self.y0, x1, y1 = bounds
        self.anchor = anchor
        self.flip = flip
        self.k = scale          # drawing scale about the anchor (line widths unscaled)
        self.size = (int((x1 - self.x0) * SS), int((y1 - self.y0) * SS))
        self.img = Image.new("RGBA", self.size, (0, 0, 0, 0))

    def tp(self, p):
        x, y = p
        x = self.anchor[0] + (x - self.anchor[0]) * self.k
        y = self.anchor[1] + (y - self.anchor[1]) * self.k
        # Pillow fills a pixel whose integer coordinate is inside; shift by
        # half a pixel so the pixel's centre is what counts.
        return ((x - self.x0) * SS - 0.5, (y - self.y0) * SS - 0.5)

    def layer(self):
        return Image.new("RGBA", self.size, (0, 0, 0, 0))

    def mask(self, *polys):
        m = Image.new("L", self.size, 0)
        d = ImageDraw.Draw(m)
        for p in polys:
            d.polygon([self.tp(q) for q in p], fill=255)
        return m

    def put(self, layer, clip=None):
        if clip is not None:
            layer.putalpha(ImageChops.multiply(layer.getchannel("A"), clip))
        self.img.alpha_composite(layer)

    def _line(self, d, path, colour, width, closed=False, caps=True):
        pts = [self.tp(q) for q in path]
        w = max(1, round(width * SS))
        if closed:
            pts = pts + pts[:2]
        d.line(pts, fill=colour, width=w, joint="curve")
        if caps and not closed:
            r = w / 2
            for (x, y) in (pts[0], pts[-1]):
                d.ellipse((x - r, y - r, x + r, y + r), fill=colour)

    def fill(self, polys, colour, clip=None):
        lay = self.layer()
        d = ImageDraw.Draw(lay)
        for p in polys:
            d.polygon([self.tp(q) for q in p], fill=colour)
        self.put(lay, clip)

    def stroke(self, path, colour=LINE, width=LW, closed=False, clip=None, caps=True):
        lay = self.layer()
        self._line(ImageDraw.Draw(lay), path, colour, width, closed, caps)
        self.put(lay, clip)

    def figure(self, fills, colour, outlines=None, clip=None):
        """A flat shape (union of `fills`) with an LW outline outside its edge.

        `outlines` lists (path, closed) to outline; by default every fill
        polygon is outlined all round.  Returns the shape's mask.
        """
        if outlines is None:
            outlines = [(p, True) for p in fills]
        lay = self.layer()
        d = ImageDraw.Draw(lay)
        for path, closed in outlines:
            self._line(d, path, LINE, 2 * LW, closed=closed, caps=False)
        for p in fills:
            d.polygon([self.tp(q) for q in p], fill=colour)
        self.put(lay, clip)
        return self.mask(*fills)

    def detail(self, poly, colour, clip, line=True):
        """A colour region inside a shape, with a centred LW line on its edge."""
        self.fill([poly], colour, clip)
        if line:
            self.stroke(poly, closed=True, clip=clip)


def downsample(im, size):
    """LANCZOS downsample of an RGBA image with exact colours at the edges.

    The colour channels are premultiplied and every channel is resized in
    float, so LANCZOS's overshoot at an alpha edge cannot brighten the colour
    (which clamping to 8 bits before unpremultiplying would).  Pixels next to
    the edge get the colour of their visible neighbours, so a renderer that
    samples straight alpha without premultiplying sees no dark fringe.
    """
    def m(fn, **kw):
        return ImageMath.lambda_eval(fn, **kw)

    a = im.getchannel("A").convert("F")
    a_s = a.resize(size, Image.LANCZOS)
    # clamp LANCZOS's over/undershoot; drop the faint ringing beyond the edges
    alpha = m(lambda e: e["min"](e["max"](e["a"], 0.0), 255.0) * (e["a"] >= 1.5),
              a=a_s).convert("L")
    solid = m(lambda e: (e["a"] >= 1.0) * 255.0, a=a_s).convert("L")  # colour is reliable
    bands = []
    for ch in "RGB":
        c = im.getchannel(ch).convert("F")
        pm = m(lambda e: e["c"] * e["a"] / 255.0, c=c, a=a).resize(size, Image.LANCZOS)
        col = m(lambda e: e["min"](e["max"](e["pm"] * 255.0 / e["max"](e["a"], 1.0), 0.0), 255.0),
                pm=pm, a=a_s)
        bands.append(col.convert("L"))
    exact = Image.merge("RGBA", bands + [ImageChops.multiply(alpha, solid)])
    bleed = exact.convert("RGBa").filter(ImageFilter.BoxBlur(2)).convert("RGBA")
    rgb_ = Image.composite(exact, bleed, solid)
    rgb_.putalpha(alpha)
    return rgb_


def finish(canvases, fit=None):
    """Crop every canvas to the union of their content (+ border), downsample.

    With ``fit`` the crop is the union of the first ``fit`` canvases' content only, and
    the others must lie inside it (the mouth's vowel drawings: its three shapes keep
    their images). Returns (images, pivot) where pivot is the anchor in image pixels.
    """
    box = None
    for c in canvases[:fit]:
        b = c.img.getchannel("A").getbbox()
        if b is None:
            continue
        box = b if box is None else (min(box[0], b[0]), min(box[1], b[1]),
                                     max(box[2], b[2]), max(box[3], b[3]))
    pad = BORDER * SS
    l = (box[0] - pad) // SS * SS
    t = (box[1] - pad) // SS * SS
    r = -(-(box[2] + pad) // SS) * SS
    b = -(-(box[3] + pad) // SS) * SS
    c0 = canvases[0]
    if l < 0 or t < 0 or r > c0.size[0] or b > c0.size[1]:
        raise SystemExit(f"draw_parts: a part does not fit its canvas ({box} in {c0.size})")
    for c in canvases[fit or len(canvases):]:
        x0, y0, x1, y1 = c.img.getchannel("A").getbbox() or box
        if x0 < l or y0 < t or x1 > r or y1 > b:
            raise SystemExit(f"draw_parts: a vowel mouth reaches outside the mouth's crop "
                             f"({(x0, y0, x1, y1)} in {(l, t, r, b)})")
    images = [downsample(c.img.crop((l, t, r, b)), ((r - l) // SS, (b - t) // SS))
              for c in canvases]
    origin = (c0.x0 + l // SS, c0.y0 + t // SS)      # crop corner in bone space
    pivot = [c0.anchor[0] - origin[0], c0.anchor[1] - origin[1]]
    if c0.flip:
        images = [ImageOps.mirror(im) for im in images]
        pivot[0] = images[0].width - pivot[0]
    return images, pivot


# ---------------------------------------------------------------- parts ---
def fringe_edge():
    """Bottom edge of the bangs in head space, right temple to left temple."""
    pts = [(188, -222), (172, -146), (152, -208), (130, -168), (114, -238),
           (90, -206), (66, -248), (40, -212), (16, -254), (-8, -206),
           (-32, -250), (-58, -212), (-84, -244), (-106, -204), (-122, -236),
           (-136, -168), (-154, -210), (-172, -146), (-188, -222)]
    out = [pts[0]]
    for a, b in zip(pts, pts[1:]):
        dx, dy = b[0] - a[0], b[1] - a[1]
        # bulge every edge slightly outwards (away from the hair mass)
        c = ((a[0] + b[0]) / 2 + dy * 0.12, (a[1] + b[1]) / 2 - dx * 0.12)
        out += qbez(a, c, b, 12)[1:]
    return out


def crown_dome():
    """Top of the head hair, left temple over the top to the right temple."""
    return smooth([(-188, -222), (-198, -276), (-170, -330), (-98, -362), (0, -372),
                   (98, -362), (170, -330), (198, -276), (188, -222)], n=14)


def part_hair_back():
    c = Canvas((-300, -400, 300, 500), anchor=(0, 0))
    side = [(0, -358), (104, -348), (184, -306), (224, -226), (238, -130), (243, -30),
            (249, 90), (256, 210), (264, 330)]
    right = smooth(side, n=14)
    left = mirror(right)[::-1]
    tips = [(264, 330), (258, 432), (232, 374), (208, 452), (180, 390), (150, 446),
            (118, 394), (84, 436), (50, 398), (0, 430)]
    tips = tips + mirror(tips[:-1])[::-1]
    bottom = [tips[0]]
    for a, b in zip(tips, tips[1:]):
        dx, dy = b[0] - a[0], b[1] - a[1]
        cpt = ((a[0] + b[0]) / 2 - dy * 0.10, (a[1] + b[1]) / 2 + dx * 0.10)
        bottom += qbez(a, cpt, b, 10)[1:]
    poly = left + right[1:] + bottom[1:-1]
    m = c.figure([poly], HAIR)
    # the inner side of the hair (seen around the neck) in shadow
    inner_r = smooth([(150, -230), (190, -110), (200, 20), (206, 150), (214, 290),
                      (222, 470)], n=12)
    inner = mirror(inner_r)[::-1] + inner_r
    c.fill([inner + [(222, 520), (-222, 520)]], HAIR_SH, m)
    for s in (1, -1):
        for pts in ([(214, -200), (228, -90), (230, 40), (238, 190), (244, 300)],
                    [(224, 120), (232, 240), (236, 370)]):
            path = smooth([(s * x, y) for x, y in pts], n=10)
            c.fill([ribbon(path, [(0, 1.0), (0.3, LW), (0.8, LW * 0.8), (1, 1.0)])], LINE, m)
    return {"hair_back": c}


def part_face():
    c = Canvas((-220, -380, 220, 80), anchor=(0, 0))
    ear_r = smooth([(148, -146), (166, -154), (181, -142), (184, -114), (175, -87),
                    (158, -71), (144, -78)], closed=True)
    for ear in (ear_r, mirror(ear_r)):
        em = c.figure([ear], SKIN)
        s = 1 if ear is ear_r else -1
        inner = smooth([(s * 152, -138), (s * 166, -140), (s * 174, -122), (s * 170, -98),
                        (s * 158, -86), (s * 150, -100)], closed=True)
        c.fill([inner], SKIN_SH, em)
        c.stroke(smooth([(s * 163, -134), (s * 172, -121), (s * 169, -101), (s * 161, -91)]),
                 clip=em)
    half = [(0, -334), (88, -320), (145, -270), (165, -192), (163, -130), (153, -84),
            (130, -40), (94, -6), (52, 13), (20, 21.5)]
    outline = smooth(half + [(0, 24)] + mirror(half)[::-1][:-1], closed=True, n=14)
    fm = c.figure([outline], SKIN)
    # shadow cast by the bangs on the forehead
    edge = shift(fringe_edge(), 0, 13)
    c.fill([edge + [(-260, -420), (260, -420)]], SKIN_SH, fm)
    return {"face": c}


def part_bangs():
    anchor = (0, -260)
    c = Canvas((-240, -420, 240, -100), anchor=anchor)
    poly = crown_dome() + fringe_edge()[1:-1]
    m = c.figure([poly], HAIR)
    # highlight ("angel ring") pieces
    band = smooth([(-176, -282), (-130, -312), (-60, -330), (0, -334), (60, -330),
                   (130, -312), (176, -282)], n=16)
    for i0 in range(4, len(band) - 12, 15):
        seg = band[i0:i0 + 12]
        c.fill([ribbon(seg, [(0, 0.5), (0.35, 9.0), (1, 0.5)])], HAIR_HI, m)
    # a few strand lines from the notches up into the hair
    for nx, ny in ((114, -238), (66, -248), (16, -254), (-32, -250), (-84, -244), (-122, -236)):
        path = qbez((nx, ny - 2), (nx * 0.96, ny - 24), (nx * 0.86, ny - 44), 10)
        c.fill([ribbon(path, [(0, LW), (1, 0.8)])], LINE, m)
    # flower hair clip on the character's right side (screen left)
    fx, fy = -140, -292
    petals = [ellipse(fx + 15 * math.cos(math.radians(a)), fy + 15 * math.sin(math.radians(a)),
                      13.5, 13.5) for a in range(-90, 270, 72)]
    pm = c.figure(petals, PETAL)
    for a in range(-90, 270, 72):
        px, py = fx + 15 * math.cos(math.radians(a)), fy + 15 * math.sin(math.radians(a))
        c.fill([ellipse(px + 4, py + 5, 7.5, 6.5)], PETAL_SH, pm)
    for a in range(-90, 270, 72):
        px, py = fx + 15 * math.cos(math.radians(a)), fy + 15 * math.sin(math.radians(a))
        c.fill([ellipse(px - 1, py - 1, 10.5, 10.5)], PETAL, pm)
    c.figure([ellipse(fx, fy, 6.5, 6.5)], FLOWER_C)
    return {"bangs": c}


def part_brow(side):
    s = 1 if side == "l" else -1
    c = Canvas((-60, -30, 60, 30), anchor=(0, 0), flip=(s < 0))
    path = smooth([(-37, 5), (-14, -3), (12, -5), (38, 1)], n=12)
    c.fill([ribbon(path, [(0, 6.5), (0.45, 6.0), (1, 2.0)])], LINE)
    # round the inner end
    c.fill([ellipse(path[0][0] + 0.4, path[0][1], 3.2, 3.2)], LINE)
    return {f"brow_{side}": c}


def part_nose():
    c = Canvas((-30, -30, 30, 30), anchor=(0, 0))
    path = smooth([(3, -6), (1.5, 0), (-3, 3)], n=10)
    c.fill([ribbon(path, [(0, 1.5), (0.5, LW), (1, 3.5)])], LINE)
    c.fill([ellipse(-3, 3, 1.75, 1.75)], LINE)
    return {"nose": c}


def part_blush():
    c = Canvas((-180, -50, 180, 50), anchor=(0, 0))
    m = Image.new("L", c.size, 0)
    d = ImageDraw.Draw(m)
    for x in (-102, 102):
        d.polygon([c.tp(q) for q in ellipse(x, 0, 30, 13)], fill=150)
    m = m.filter(ImageFilter.GaussianBlur(6 * SS))
    lay = Image.new("RGBA", c.size, BLUSH[:3] + (0,))
    lay.putalpha(m)
    c.img = lay
    return {"blush": c}


def eye_geometry():
    lash = smooth([(-38, -12), (-28, -30), (-8, -40), (14, -40), (33, -31), (44, -18)], n=12)
    lower = smooth([(44, -18), (43, 6), (31, 29), (9, 40), (-14, 38), (-30, 22),
                    (-38, 2), (-38, -12)], n=12)
    sclera = lash + lower[1:-1]
    return lash, sclera


LASH_W = [(0, 3.0), (0.25, 7.5), (0.6, 10.0), (0.9, 9.0), (1, 5.0)]


#: How far the pupils (iris and pupil) move inside the eye for gaze_x = -1 / +1 (final px).
GAZE_X = 8


def draw_iris(c, vis, dx=0.0):
    """The iris, pupil and highlights, ``dx`` off the eye's centre, inside the mask ``vis``."""
    iris = ellipse(2 + dx, 2, 25, 38)
    im = ImageChops.multiply(vis, c.mask(iris))
    c.fill([iris], IRIS, im)
    c.fill([shift([(-30, -45), (32, -45), (32, -9), (2, -3), (-30, -9)], dx)], IRIS_DK, im)
    c.fill([ellipse(2 + dx, 24, 17, 13)], IRIS_LT, im)
    c.fill([ellipse(2 + dx, 6, 10, 16)], PUPIL, im)
    c.stroke(iris, closed=True, clip=vis)
    c.fill([ellipse(-8 + dx, -11, 8, 10)], WHITE, vis)
    c.fill([ellipse(13 + dx, 22, 4, 4)], WHITE, vis)


def pupil_room(c):
    """Where the moving pupils may show: inside the white of the open eye at every gaze
    (the sclera at -GAZE_X .. +GAZE_X), clear of the lash line drawn over it."""
    lash, sclera = eye_geometry()
    room = c.mask(sclera)
    for k in range(-4, 5):
        room = ImageChops.multiply(room, c.mask(shift(sclera, -k * GAZE_X / 4, 0)))
    # the lash ribbon's lower half lies inside the sclera: keep the pupils under it
    return room.filter(ImageFilter.MinFilter(2 * round(3 * SS * EYE_SCALE) + 1))


def draw_eye_open(c, lid=None, iris=True):
    """The open eye; with `lid` (a lid path) the part above it is hidden; without `iris` the
    white of the eye only (the pupils are their own part, `part_pupil`)."""
    lash, sclera = eye_geometry()
    vis = c.mask(sclera)
    top = lash
    if lid is not None:
        vis = ImageChops.multiply(vis, c.mask(lid + [(70, 80), (-70, 80)]))
        top = lid
    c.fill([sclera], SCLERA, vis)
    c.fill([top + shift(top, 0, 9)[::-1]], SCLERA_SH, vis)
    if iris:
        draw_iris(c, vis)
    # upper lash line with an outer flick
    c.fill([ribbon(top, LASH_W)], LINE)
    end = top[-1]
    flick = smooth([top[-9], (end[0] + 3, end[1] - 6), (end[0] + 10, end[1] - 10)], n=8)
    c.fill([ribbon(flick, [(0, 6), (1, 1.5)])], LINE)
    c.fill([ellipse(top[0][0], top[0][1], 1.6, 1.6)], LINE)
    # short lower lash line at the outer corner
    c.stroke(smooth([(6, 41.5), (21, 38), (33, 29)], n=8))


def part_eye(side):
    s = 1 if side == "l" else -1
    bounds = (-85, -80, 85, 80)
    canv = {k: Canvas(bounds, anchor=(0, 0), flip=(s < 0), scale=EYE_SCALE)
            for k in ("closed", "half", "open")}
    draw_eye_open(canv["open"], iris=False)
    lid = smooth([(-39, -5), (-22, -3), (0, -2), (22, -4), (38, -9), (45, -13)], n=12)
    draw_eye_open(canv["half"], lid=lid)
    # eyelid crease above the lowered lid
    canv["half"].fill([ribbon(smooth([(-18, -24), (4, -27), (28, -24)], n=10),
                              [(0, 1.0), (0.5, 3.5), (1, 1.0)])], LINE)
    cl = canv["closed"]
    path = smooth([(-38, -2), (-20, 8), (2, 12), (24, 8), (43, -3)], n=12)
    cl.fill([ribbon(path, [(0, 3.0), (0.35, 7.0), (0.8, 7.0), (1, 4.0)])], LINE)
    for lash in ([(36, 2), (45, 7), (51, 13)], [(24, 8.5), (30, 15), (33, 21)]):
        cl.fill([ribbon(smooth(lash, n=8), [(0, 5.5), (1, 1.2)])], LINE)
    cl.fill([ellipse(-38, -2, 1.6, 1.6)], LINE)
    return {f"eye_{side}": canv}


def part_pupil(side):
    """The pupils of one eye, drawn over the white of the open eye and moved by gaze_x (a
    deform): closed and half (the half eye draws its own iris, under the lid) are empty."""
    s = 1 if side == "l" else -1
    bounds = (-85, -80, 85, 80)
    canv = {k: Canvas(bounds, anchor=(0, 0), flip=(s < 0), scale=EYE_SCALE)
            for k in ("closed", "half", "open")}
    c = canv["open"]
    draw_iris(c, pupil_room(c))
    return {f"pupil_{side}": canv}


def part_mouth():
    bounds = (-45, -40, 45, 40)
    canv = {k: Canvas(bounds, anchor=(0, 0)) for k in ("closed", "mid", "open")}
    canv["closed"].stroke(smooth([(-15, -2), (-6, 1.2), (6, 1.2), (15, -2)], n=10))
    for key, (w, top_y, dip, depth, tongue) in {
            "mid": (13, -6, 2.0, 15, (0, 4.5, 6.5, 3.8)),
            "open": (21, -11, 4.0, 30, (0, 10, 12, 7))}.items():
        c = canv[key]
        top = qbez((-w, top_y), (0, top_y + dip), (w, top_y), 14)
        bot = cbez((w, top_y), (w * 0.85, top_y + depth), (-w * 0.85, top_y + depth),
                   (-w, top_y), 22)
        shape = top + bot[1:-1]
        m = c.figure([shape], MOUTH_IN)
        tx, ty, trx, try_ = tongue
        c.fill([ellipse(tx, ty, trx, try_)], TONGUE, m)
    canv.update(vowel_mouths(bounds))
    return {"mouth": canv}


#: The vowel mouths after the three shapes (part "mouth", drawings.vowels in the rig).
VOWEL_MOUTHS = ("a", "i", "u", "e", "o")


def vowel_mouths(bounds):
    """The five vowel mouths (あ い う え お), inside the three shapes' crop.

    a: wide and deep, the upper teeth showing; i: wide and flat, the teeth across
    (a grin); u: small and round (pursed lips); e: wide and half open, teeth on top;
    o: a tall oval.
    """
    canv = {k: Canvas(bounds, anchor=(0, 0)) for k in VOWEL_MOUTHS}

    def mouth(c, top, bot, teeth=None, tongue=None):
        m = c.figure([top + bot[1:-1]], MOUTH_IN)
        if teeth is not None:
            c.fill([teeth], WHITE, m)
        if tongue is not None:
            c.fill([ellipse(*tongue)], TONGUE, m)

    w, y = 19, -12
    mouth(canv["a"], qbez((-w, y), (0, y + 1), (w, y), 14),
          cbez((w, y), (w * 0.9, y + 32), (-w * 0.9, y + 32), (-w, y), 22),
          teeth=[(-w, y - 2), (w, y - 2), (w * 0.8, y + 4), (-w * 0.8, y + 4)],
          tongue=(0, 11, 11, 6))
    w, y = 20, -4
    mouth(canv["i"], qbez((-w, y - 2), (0, y + 1), (w, y - 2), 14),
          cbez((w, y - 2), (w * 0.7, y + 9), (-w * 0.7, y + 9), (-w, y - 2), 22),
          teeth=[(-w, y - 4), (w, y - 4), (w, y + 2.2), (-w, y + 2.2)])
    canv["u"].figure([ellipse(0, 1, 6, 5)], MOUTH_IN)
    w, y = 16, -7
    mouth(canv["e"], qbez((-w, y), (0, y + 1), (w, y), 14),
          cbez((w, y), (w * 0.8, y + 17), (-w * 0.8, y + 17), (-w, y), 22),
          teeth=[(-w, y - 2), (w, y - 2), (w * 0.8, y + 3), (-w * 0.8, y + 3)],
          tongue=(0, 5, 6, 3))
    c = canv["o"]
    m = c.figure([ellipse(0, 1.5, 11, 13.5)], MOUTH_IN)
    c.fill([ellipse(0, 10, 7.5, 5)], TONGUE, m)
    return canv


def part_neck():
    c = Canvas((-80, -220, 80, 170), anchor=(0, 0))
    poly = [(-40, -178), (40, -178)] + arc(0, 112, 40, 22, 0, 180, 40)
    m = c.figure([poly], SKIN)
    chin = HEAD_W[1] - NECK_W[1] + 24            # the chin in neck space
    jaw = smooth([(-48, chin + 13), (-20, chin + 21), (0, chin + 22), (20, chin + 21),
                  (48, chin + 13)], n=10)
    c.fill([jaw + [(48, -200), (-48, -200)]], SKIN_SH, m)
    return {"neck": c}


def part_torso():
    c = Canvas((-320, -420, 320, 240), anchor=(0, 0))
    nx, ny = 44.5, NECK_W[1] - TORSO_W[1]
    shoulder = smooth([(nx, ny), (90, ny + 8), (130, ny + 21), (156, ny + 33), (170, -312),
                       (178, -290), (174, -268), (160, -252)], n=12)
    side = smooth([(160, -252), (154, -200), (150, -100), (146, 0), (142, 190)], n=12)
    right = shoulder + side[1:]
    v_edge = [(nx * (1 - t / 20), ny + (-245 - ny) * t / 20) for t in range(21)]
    # polygon: V tip -> right V edge up -> right shoulder/side -> bottom -> left
    poly = (v_edge[::-1] + right[1:] + [(142, 200), (-142, 200)] + mirror(right)[::-1][:-1]
            + mirror(v_edge)[:-1])
    m = c.figure([poly], SHIRT)
    # side shading
    for s in (1, -1):
        sh = smooth([(126, -262), (132, -150), (128, 0), (122, 200)], n=10)
        c.fill([[(s * x, y) for x, y in sh] + [(s * 200, 200), (s * 200, -262)]], SHIRT_SH, m)
    # sailor collar (overshoots the torso edge and the V so only its lower
    # edge gets a line inside the torso)
    outer = smooth([(140, -346), (104, -292), (56, -230), (0, -190)], n=14)
    for s in (1, -1):
        o = [(s * x, y) for x, y in outer]
        shade = shift(o, 0, 20)
        c.fill([o + shade[::-1]], SHIRT_SH, m)
    for s in (1, -1):
        o = [(s * x, y) for x, y in outer]
        col = ([(s * 0, -258), (s * (nx - 12), ny - 6), (s * 60, -380), (s * 150, -380),
                (s * 150, -346)] + o)
        c.detail(col, COLLAR, m)
        stripe = offset_path(o, -11 * s)
        c.stroke(stripe[1:-2], colour=WHITE, width=4.0, clip=c.mask(col))
    # sailor scarf: tails, loops, knot
    tail_r = [(4, -214), (26, -208), (44, -124), (30, -136), (16, -120)]
    tail_l = [(-4, -214), (-24, -208), (-36, -132), (-22, -142), (-8, -128)]
    for t in (tail_l, tail_r):           # the tails' shadow on the shirt
        c.fill([shift(smooth(t, closed=True, n=3), 7, 9)], SHIRT_SH, m)
    for t in (tail_l, tail_r):
        tm = c.figure([smooth(t, closed=True, n=3)], RIBBON)
        c.fill([shift(smooth(t, closed=True, n=3), 8, 6)], RIBBON_SH, tm)
        c.fill([shift(smooth(t, closed=True, n=3), -3, -2)], RIBBON, tm)
    loop_r = smooth([(0, -226), (30, -248), (58, -246), (62, -222), (46, -200), (8, -210)],
                    closed=True, n=10)
    for lp in (loop_r, mirror(loop_r)):
        lm = c.figure([lp], RIBBON)
        s = 1 if lp is loop_r else -1
        c.fill([smooth([(s * 14, -222), (s * 40, -230), (s * 50, -222), (s * 36, -214)],
                       closed=True, n=8)], RIBBON_SH, lm)
    c.figure([ellipse(0, -222, 14, 17)], RIBBON)
    return {"torso": c}


def part_arm_upper(side):
    s = 1 if side == "l" else -1
    c = Canvas((-100, -90, 100, 310), anchor=(0, 0), flip=(s < 0))
    skin = capsule((0, 60), 36, (0, UPPER_LEN), ELBOW_R)
    sm = c.figure([skin], SKIN)
    lens = [(-36 + 0.5 * (y - 130) / 95 * 5 + 8 * math.sin(math.pi * (y - 130) / 95), y)
            for y in range(130, 226, 5)]
    c.fill([lens + [(-60, 225), (-60, 130)]], SKIN_SH, sm)
    top = arc(0, 0, SHOULDER_R, SHOULDER_R, 180, 360, 90)
    rest = smooth([(SHOULDER_R, 0), (52, 50), (54, 98), (51, 110), (28, 117), (0, 119),
                   (-28, 117), (-51, 110), (-54, 98), (-52, 50), (-SHOULDER_R, 0)], n=10)
    sleeve = top + rest[1:-1]
    slm = c.figure([sleeve], SHIRT)
    c.fill([smooth([(-SHOULDER_R + 2, -16), (-42, 30), (-38, 70), (-40, 104)], n=10)
            + [(-80, 104), (-80, -16)]], SHIRT_SH, slm)
    band_top = smooth([(-70, 89), (-28, 96), (0, 98), (28, 96), (70, 89)], n=10)
    band = band_top + [(70, 140), (-70, 140)]
    c.detail(band, COLLAR, slm)
    c.stroke(shift(band_top, 0, 10)[1:-1], colour=WHITE, width=3.5,
             clip=ImageChops.multiply(slm, c.mask(shift(band, 0, 3))))
    return {f"arm_{side}_upper": c}


def part_arm_fore(side):
    s = 1 if side == "l" else -1
    c = Canvas((-70, -60, 70, 260), anchor=(0, 0), flip=(s < 0))
    body = capsule((0, 0), ELBOW_R, (0, FORE_LEN), WRIST_R)
    m = c.figure([body], SKIN, outlines=[(open_outline(body, (0, 0), ELBOW_R), False)])
    lens = [(-30 + 7 * (y - 40) / 130 + 8 * math.sin(math.pi * (y - 40) / 130), y)
            for y in range(40, 171, 5)]
    c.fill([lens + [(-60, 170), (-60, 40)]], SKIN_SH, m)
    return {f"arm_{side}_fore": c}


def part_hand(side):
    """An open hand, palm to the viewer, fingers along +y, thumb on local +x.

    With the arm raised for a wave (rotation about -170 degrees in total) the
    thumb of the left hand points towards the head, as it should.
    """
    s = 1 if side == "l" else -1
    c = Canvas((-80, -50, 90, 170), anchor=(0, 0), flip=(s < 0))
    r = WRIST_R
    palm = smooth([(r, 0), (26, 20), (29, 44), (24, 64), (0, 70), (-24, 64), (-29, 44),
                   (-27, 20), (-r, 0)], n=12)
    palm = palm + arc(0, 0, r, r, 180, 360, 60)[1:-1]
    fingers = [((17, 56), (22, 114), 8.6), ((5, 58), (7, 124), 8.8), ((-8, 57), (-9, 119), 8.6),
               ((-20, 53), (-25, 104), 7.8)]
    finger_polys = [capsule(a, rr, b, rr) for a, b, rr in fingers]
    thumb = capsule((20, 26), 10.5, (47, 66), 9.0)
    shapes = [palm, thumb] + finger_polys
    outlines = [(open_outline(palm, (0, 0), r), False), (thumb, True)] + [
        (f, True) for f in finger_polys]
    m = c.figure(shapes, SKIN, outlines=outlines)
    c.fill([ellipse(0, 0, r, r, 120)], SKIN)
    # shading on the little-finger side, finger gaps, thumb crease
    c.fill([smooth([(-30, 34), (-21, 56), (-22, 80), (-31, 104)], n=8)
            + [(-45, 104), (-45, 34)]], SKIN_SH, m)
    for (a1, b1, _), (a2, b2, _) in zip(fingers, fingers[1:]):
        top = ((b1[0] + b2[0]) / 2, (b1[1] + b2[1]) / 2 - 5)
        low = ((a1[0] + a2[0]) / 2, (a1[1] + a2[1]) / 2 + 14)
        c.fill([ribbon([top, ((top[0] + low[0]) / 2, (top[1] + low[1]) / 2), low],
                       [(0, LW), (0.7, LW * 0.8), (1, 1.0)])], LINE, m)
    c.fill([ribbon(qbez((27, 58), (20, 48), (21, 34), 10), [(0, LW), (1, 1.0)])], LINE, m)
    return {f"hand_{side}": c}


# ------------------------------------------------------------------ rig ---
def bone_positions():
    tx, ty = TORSO_W[0] - ROOT[0], TORSO_W[1] - ROOT[1]
    bones = [
        {"name": "root", "parent": None, "x": ROOT[0], "y": ROOT[1]},
        {"name": "torso", "parent": "root", "x": tx, "y": ty, "rotation_deg": 0},
        {"name": "neck", "parent": "torso", "x": NECK_W[0] - TORSO_W[0],
         "y": NECK_W[1] - TORSO_W[1], "rotation_deg": 0},
        {"name": "head", "parent": "neck", "x": HEAD_W[0] - NECK_W[0],
         "y": HEAD_W[1] - NECK_W[1], "rotation_deg": 0},
    ]
    for side, s in (("l", 1), ("r", -1)):
        bones += [
            {"name": f"arm_{side}_upper", "parent": "torso", "x": s * SHOULDER_X,
             "y": SHOULDER_Y - TORSO_W[1], "rotation_deg": 0},
            {"name": f"arm_{side}_fore", "parent": f"arm_{side}_upper", "x": 0,
             "y": UPPER_LEN, "rotation_deg": 0},
            {"name": f"hand_{side}", "parent": f"arm_{side}_fore", "x": 0,
             "y": FORE_LEN, "rotation_deg": 0},
        ]
    return bones


def squash_keys(param_keys):
    return [dict(at=a, scale_y=v) for a, v in param_keys]


EYE_DEFORM = [(0.0, 1.0), (0.25, 1.15), (0.25, 0.8), (0.5, 1.0), (0.75, 1.15), (0.75, 0.8),
              (1.0, 1.0)]
MOUTH_DEFORM = [(0.0, 1.0), (0.25, 1.2), (0.25, 0.8), (0.5, 1.0), (0.75, 1.2), (0.75, 0.8),
                (1.0, 1.0)]


def build(out_dir: Path):
    """Draw every part, write the PNGs, return the rig's part entries."""
    # (part name, bone, offset in bone space, order, drawer, drawing keys)
    plan = [
        ("hair_back", "head", (0, 0), 0, part_hair_back),
        ("neck", "neck", (0, 0), 5, part_neck),
        ("torso", "torso", (0, 0), 10, part_torso),
        ("arm_r_upper", "arm_r_upper", (0, 0), 20, lambda: part_arm_upper("r")),
        ("arm_l_upper", "arm_l_upper", (0, 0), 20, lambda: part_arm_upper("l")),
        ("arm_r_fore", "arm_r_fore", (0, 0), 21, lambda: part_arm_fore("r")),
        ("arm_l_fore", "arm_l_fore", (0, 0), 21, lambda: part_arm_fore("l")),
        ("hand_r", "hand_r", (0, 0), 22, lambda: part_hand("r")),
        ("hand_l", "hand_l", (0, 0), 22, lambda: part_hand("l")),
        ("face", "head", (0, 0), 30, part_face),
        ("blush", "head", (0, BLUSH_Y), 31, part_blush),
        ("nose", "head", NOSE, 32, part_nose),
        ("mouth", "head", MOUTH, 33, part_mouth),
        ("eye_r", "head", (-EYE_X, EYE_Y), 34, lambda: part_eye("r")),
        ("eye_l", "head", (EYE_X, EYE_Y), 34, lambda: part_eye("l")),
        ("pupil_r", "head", (-EYE_X, EYE_Y), 34.5, lambda: part_pupil("r")),
        ("pupil_l", "head", (EYE_X, EYE_Y), 34.5, lambda: part_pupil("l")),
        ("brow_r", "head", (-BROW_X, BROW_Y), 35, lambda: part_brow("r")),
        ("brow_l", "head", (BROW_X, BROW_Y), 35, lambda: part_brow("l")),
        ("bangs", "head", None, 40, part_bangs),
    ]
    parts = []
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, bone, offset, order, drawer in plan:
        drawn = drawer()[name]
        entry = {"name": name, "bone": bone}
        if isinstance(drawn, dict):                     # several drawings
            keys = list(drawn)
            vowels = [k for k in keys if k in VOWEL_MOUTHS] if name == "mouth" else []
            images, pivot = finish([drawn[k] for k in keys], len(keys) - len(vowels) or None)
            files = []
            for k, im in zip(keys, images):
                fname = f"{name}_{k}.png"
                im.save(out_dir / fname)
                files.append(fname)
            anchor = drawn[keys[0]].anchor
        else:
            images, pivot = finish([drawn])
            fname = f"{name}.png"
            images[0].save(out_dir / fname)
            files = [fname]
            anchor = drawn.anchor
        if offset is None:
            offset = anchor
        if len(files) == 1:
            entry["image"] = files[0]
        entry["pivot"] = pivot
        entry["offset"] = [offset[0], offset[1]]
        entry["order"] = order
        if name.startswith("eye_"):
            param = f"{name}_open"
            entry["drawings"] = {"parameter": param, "images": [
                {"at": 0.0, "image": files[0]}, {"at": 0.5, "image": files[1]},
                {"at": 1.0, "image": files[2]}]}
            entry["deform"] = {"parameter": param, "keys": squash_keys(EYE_DEFORM)}
        elif name.startswith("pupil_"):
            # shown with the open eye only; moved by the gaze, the same way in both eyes
            entry["drawings"] = {"parameter": f"eye_{name[-1]}_open", "images": [
                {"at": 0.0, "image": files[0]}, {"at": 0.5, "image": files[1]},
                {"at": 1.0, "image": files[2]}]}
            entry["deform"] = {"parameter": "gaze_x", "keys": [
                {"at": -1.0, "x": -GAZE_X * EYE_SCALE}, {"at": 1.0, "x": GAZE_X * EYE_SCALE}]}
        elif name.startswith("brow_"):
            # raised: up and, on the outer end, a little higher (the brows lift and arch)
            turn = -5 if name == "brow_l" else 5
            entry["deform"] = {"parameter": "brow_raise", "keys": [
                {"at": -1.0, "y": 7, "rotation_deg": -turn},
                {"at": 0.0}, {"at": 1.0, "y": -14, "rotation_deg": turn}]}
        elif name == "mouth":
            entry["drawings"] = {"parameter": "mouth_open", "images": [
                {"at": 0.0, "image": files[0]}, {"at": 0.5, "image": files[1]},
                {"at": 1.0, "image": files[2]}],
                "vowels": {k: f for k, f in zip(keys, files) if k in VOWEL_MOUTHS}}
            entry["deform"] = {"parameter": "mouth_open", "keys": squash_keys(MOUTH_DEFORM)}
        elif name == "blush":
            entry["opacity"] = 0.85
        parts.append((entry, [im.size for im in images]))
    return parts


def rig_document(parts):
    return {
        "schema": "sakuga_render.rig",
        "version": 1,
        "name": "hana",
        "canvas": {"width": CANVAS_W, "height": CANVAS_H, "fps": 24, "background": "#e6ecf2"},
        "image_root": "../../sample_parts",
        "bones": bone_positions(),
        "parameters": [
            {"name": "mouth_open", "min": 0, "max": 1, "default": 0, "role": "mouth_open"},
            {"name": "eye_l_open", "min": 0, "max": 1, "default": 1, "role": "eye_open"},
            {"name": "eye_r_open", "min": 0, "max": 1, "default": 1, "role": "eye_open"},
            {"name": "gaze_x", "min": -1, "max": 1, "default": 0, "role": "gaze"},
            {"name": "brow_raise", "min": -1, "max": 1, "default": 0, "role": "brow"},
        ],
        "parts": [e for e, _ in parts],
    }


def dump_rig(doc) -> str:
    """JSON with one bone / parameter / part per line block, stable output."""
    lines = ["{"]
    head = ["schema", "version", "name", "canvas", "image_root"]
    for k in head:
        lines.append(f"  {json.dumps(k)}: {json.dumps(doc[k])},")
    for k in ("bones", "parameters", "parts"):
        lines.append(f"  {json.dumps(k)}: [")
        items = [json.dumps(it) for it in doc[k]]
        for i, it in enumerate(items):
            lines.append(f"    {it}{',' if i < len(items) - 1 else ''}")
        lines.append("  ]" + ("," if k != "parts" else ""))
    lines.append("}")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rig", action="store_true", help="also rewrite rigs/hana/rig.json")
    ap.add_argument("--out", type=Path, default=HERE, help="folder for the PNGs")
    args = ap.parse_args(argv)
    parts = build(args.out)
    doc = rig_document(parts)
    for entry, sizes in parts:
        print(f"{entry['name']:12s} {sizes[0][0]:4d}x{sizes[0][1]:<4d} pivot {entry['pivot']}"
              f" offset {entry['offset']}")
    if args.rig:
        RIG_PATH.parent.mkdir(parents=True, exist_ok=True)
        RIG_PATH.write_text(dump_rig(doc))
        print(f"wrote {RIG_PATH}")
    elif RIG_PATH.exists():
        current = json.loads(RIG_PATH.read_text())
        want = {e["name"]: (e["pivot"], e["offset"]) for e, _ in parts}
        have = {p["name"]: (p.get("pivot"), p.get("offset")) for p in current.get("parts", [])}
        stale = sorted(n for n in want if have.get(n) != want[n])
        if stale:
            print(f"note: {RIG_PATH} differs for {', '.join(stale)}; rerun with --rig",
                  file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
