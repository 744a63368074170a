"""The compositor as a whole against a reference written from docs/formats.md (blend modes,
clipping groups, clipping masks, opacity and tint), on random poses of small parts moved by
whole pixels (their pixels copied: no resampling), partly off the canvas, x and y apart."""

import numpy as np
import pytest
from PIL import Image

from sakuga_render.blend import blend_into
from sakuga_render.pose import PartPose, Pose
from sakuga_render.raster import (composite, composite_premultiplied, placed_box,
                                  premultiplied_background, prepare_source)
from sakuga_render.transform import translate

W, H = 13, 9  # the canvas (width and height apart, so a swapped axis shows)


def _premultiplied(rng, w, h):
    img = rng.integers(0, 256, (h, w, 4)).astype(np.uint8)
    img[rng.random((h, w)) < 0.3, 3] = 255
    img[rng.random((h, w)) < 0.15, 3] = 0
    img[..., :3] = np.minimum(img[..., :3], img[..., 3:])
    return img


def _tinted(layer, tint, opacity):
    """``layer`` (premultiplied uint8) by ``tint * opacity`` on colour and ``opacity`` on alpha,
    each value rounded to the nearest level."""
    f = np.array([*(t * opacity for t in tint), opacity])
    return np.rint(np.clip(layer.astype(np.float64) * f, 0, 255)).astype(np.uint8)


def _drawn(canvas, layer, mode):
    """``layer`` (the canvas's size) drawn onto ``canvas`` in ``mode``: source-over rounded once,
    or the blend module's (tested on its own in tests/test_blend.py)."""
    if mode == "normal":
        keep = np.rint(canvas.astype(np.float64) * (255 - layer[..., 3:].astype(np.float64)) / 255)
        return (layer + keep).astype(np.uint8)
    out = canvas.copy()
    blend_into(out, layer, mode)
    return out


def _placed(pixels, x, y):
    """A drawing's pixels with its top-left at canvas px ``(x, y)`` on a transparent canvas."""
    out = np.zeros((H, W, 4), np.uint8)
    h, w = pixels.shape[:2]
    for v in range(h):
        for u in range(w):
            if 0 <= x + u < W and 0 <= y + v < H:
                out[y + v, x + u] = pixels[v, u]
    return out


def reference(parts, images, background):
    """The premultiplied canvas by docs/formats.md's rules, one full-canvas layer a part."""
    canvas = premultiplied_background((W, H), background)
    bases = {n for p in parts for n in p["clip_to"]}
    drawn = {}  # a base's alpha as drawn: opacity included
    i = 0
    while i < len(parts):
        p = parts[i]
        layer = _placed(images[p["name"]], p["x"], p["y"])
        if p["name"] in bases and not p["clip_to"]:  # a clipping group: it and its run
            group = _tinted(layer, p["tint"], 1.0)
            drawn[p["name"]] = _tinted(layer, (1, 1, 1), p["opacity"])[..., 3]
            i += 1
            while i < len(parts) and parts[i]["clip_to"] == (p["name"],):
                c = parts[i]
                clipped = _tinted(_placed(images[c["name"]], c["x"], c["y"]), c["tint"], c["opacity"])
                blend_into(group, clipped, c["blend"], atop=True)
                i += 1
            canvas = _drawn(canvas, _tinted(group, (1, 1, 1), p["opacity"]), p["blend"])
            continue
        layer = _tinted(layer, p["tint"], p["opacity"])
        if p["clip_to"]:
            clear = np.ones((H, W))
            for n in p["clip_to"]:
                if n in drawn:
                    clear *= 1 - drawn[n] / 255.0
            layer = np.rint(layer * (1 - clear)[..., None]).astype(np.uint8)
        if p["name"] in bases:
            drawn[p["name"]] = layer[..., 3]
        canvas = _drawn(canvas, layer, p["blend"])
        i += 1
    return canvas


def random_pose(rng):
    n = int(rng.integers(2, 7))
    parts, images = [], {}
    for k in range(n):
        name = f"p{k}"
        w, h = int(rng.integers(2, 7)), int(rng.integers(2, 6))
        images[name] = _premultiplied(rng, w, h)
        earlier = [q["name"] for q in parts]
        roll = rng.random()
        if earlier and roll < 0.45:  # clipped to the last part drawn unclipped: a group's run
            free = [q["name"] for q in parts if not q["clip_to"]] or earlier
            clip_to = (free[-1],)
        elif earlier and roll < 0.65:  # to one or two earlier parts, or one not in the pose
            pool = earlier + ["ghost"]
            clip_to = tuple(rng.choice(pool, size=min(len(pool), int(rng.integers(1, 3))),
                                       replace=False).tolist())
        else:
            clip_to = ()
        parts.append({
            "name": name, "x": int(rng.integers(-4, W - 1)), "y": int(rng.integers(-4, H - 1)),
            "opacity": float(rng.choice([1.0, 1.0, 0.5, 0.3, rng.random()])),
            "tint": (1.0, 1.0, 1.0) if rng.random() < 0.5 else tuple(rng.random(3).tolist()),
            "blend": str(rng.choice(["normal", "normal", "multiply", "screen", "additive"])),
            "clip_to": clip_to,
        })
    return parts, images


def _pose(parts):
    return Pose(tuple(PartPose(p["name"], 0, translate(p["x"], p["y"]), p["opacity"], p["tint"],
                               p["blend"], clip_to=p["clip_to"]) for p in parts))


def _sources(images):
    return {n: (prepare_source(Image.frombuffer("RGBa", (a.shape[1], a.shape[0]), a.tobytes(),
                                                "raw", "RGBa", 0, 1)),) for n, a in images.items()}


@pytest.mark.parametrize("seed", range(12))
def test_the_compositor_is_the_documented_rules_on_random_poses(seed):
    rng = np.random.default_rng(seed)
    background = [(0, 0, 0, 0), (90, 200, 30, 255), (250, 10, 128, 254), (40, 60, 200, 128)][seed % 4]
    for _ in range(8):
        parts, images = random_pose(rng)
        got = composite_premultiplied(_pose(parts), _sources(images), (W, H), background)
        want = reference(parts, images, background)
        diff = np.abs(got.astype(int) - want.astype(int))
        assert diff.max() <= 1 and (diff > 0).mean() < 0.02, (parts, np.argwhere(diff > 0)[:4])
        from sakuga_render.raster import unpremultiply

        straight = composite(_pose(parts), _sources(images), (W, H), background)
        assert np.array_equal(straight, unpremultiply(got)), background


def test_a_part_clipped_to_a_group_base_later_sees_the_bases_opacity():
    """A clipping group's base at opacity 0.5 is drawn at half alpha; a part clipped to it after
    another part (or to a list holding it, as a layer clipped to an imported group is) is
    scaled by that drawn alpha, opacity included (docs/formats.md), not by the base's full
    alpha. (It was: the red showed at full strength over the half-drawn base.)"""
    white = np.full((1, 2, 4), 255, np.uint8)
    red = np.zeros((1, 4, 4), np.uint8)
    red[..., 0] = red[..., 3] = 255
    clear = np.zeros((1, 1, 4), np.uint8)
    sources = _sources({"b": white, "s": clear, "c": red, "other": white})
    for clip_to, spacer in ((("b",), True), (("b", "other"), False)):
        parts = [PartPose("b", 0, translate(0, 0), 0.5, clip_to=()),
                 *([PartPose("s", 0, translate(3, 0), 1.0)] if spacer else []),
                 PartPose("other", 0, translate(0, 5), 1.0),  # off the canvas: not drawn
                 PartPose("c", 0, translate(0, 0), 1.0, clip_to=clip_to)]
        got = composite_premultiplied(Pose(tuple(parts)), sources, (4, 1), (0, 0, 0, 255))
        # the base: 255 * 0.5 -> 128; the red: 255 * 128 / 255 = 128 over it, 128 * 127 / 255 kept
        assert got[0].tolist() == [[192, 64, 64, 255]] * 2 + [[0, 0, 0, 255]] * 2, clip_to


def test_placed_box_is_the_overlap_of_an_image_and_the_frame_on_every_offset():
    """For every image size 1..4 x 1..3 and every top-left from 6 px outside to past the far
    edge of a 5 x 4 frame: the slices copy exactly the image pixels that land inside the
    frame, each to its own frame pixel, and None exactly when none does."""
    size = (5, 4)
    for iw in range(1, 5):
        for ih in range(1, 4):
            image = np.arange(1, iw * ih + 1).reshape(ih, iw)
            for x in range(-6, 7):
                for y in range(-5, 6):
                    want = np.zeros((size[1], size[0]), int)
                    for v in range(ih):
                        for u in range(iw):
                            if 0 <= x + u < size[0] and 0 <= y + v < size[1]:
                                want[y + v, x + u] = image[v, u]
                    box = placed_box((iw, ih), x, y, size)
                    assert (box is None) is (not want.any()), (iw, ih, x, y)
                    if box is not None:
                        rows, cols, irows, icols = box
                        got = np.zeros_like(want)
                        got[rows, cols] = image[irows, icols]
                        assert np.array_equal(got, want), (iw, ih, x, y, box)


def _rig_with_masks(tmp_path):
    from sakuga_render.cutout import open_rig

    from rigkit import rig_doc, write_rig

    rng = np.random.default_rng(3)
    art = rng.integers(0, 256, (6, 9, 4)).astype(np.uint8)
    art[..., 3] = 255
    top, left = np.zeros((6, 9, 4), np.uint8), np.zeros((6, 9, 4), np.uint8)
    top[:3] = left[:, :4] = 255  # white shows
    top[..., 3] = left[..., 3] = 255
    parts = [{"name": n, "bone": "root", "image": "art.png", "order": i, **extra}
             for i, (n, extra) in enumerate([("plain", {}), ("again", {}),
                                              ("top", {"mask": "top.png"}),
                                              ("left", {"mask": "left.png"}),
                                              ("left2", {"mask": "left.png"})])]
    rig = open_rig(write_rig(tmp_path, rig_doc(parts=parts),
                             {"art.png": art, "top.png": top, "left.png": left}))
    return rig, art


def test_each_mask_of_a_drawing_is_its_own_source_and_shared_ones_are_decoded_once(tmp_path):
    """Two parts masked differently by the same drawing get their own masked sources (a shared
    cache entry would show one part's mask on the other); the same drawing with the same mask
    (or none) is one source."""
    from sakuga_render.raster import load_sources

    rig, art = _rig_with_masks(tmp_path)
    sources = load_sources(rig)
    alpha = {n: sources[n][0].pixels[2:-2, 2:-2, 3] for n in sources}
    assert (alpha["plain"] == 255).all()
    assert (alpha["top"][:3] == 255).all() and (alpha["top"][3:] == 0).all()
    assert (alpha["left"][:, :4] == 255).all() and (alpha["left"][:, 4:] == 0).all()
    assert sources["plain"][0] is sources["again"][0]
    assert sources["left"][0] is sources["left2"][0]
    assert sources["top"][0] is not sources["left"][0] is not sources["plain"][0]
    shown = sources["top"][0].pixels[2:5, 2:-2, :3]
    assert np.array_equal(shown, art[:3, :, :3])  # opaque where the mask is white: the colour


@pytest.mark.parametrize("proxy,want", [(1.0, (9, 6)), (0.5, (4, 3)), (0.25, (2, 2)),
                                        (0.05, (1, 1))])
def test_a_proxy_source_is_reduced_and_still_maps_onto_the_whole_drawing(tmp_path, proxy, want):
    """At ``proxy_scale`` a 9 x 6 drawing becomes ``round(9 s) x round(6 s)`` (at least 1 x 1),
    padded by 2 transparent px, and its matrix maps the reduced image's corners onto the
    drawing's (0, 0) and (9, 6)."""
    from sakuga_render.raster import load_sources

    rig, _ = _rig_with_masks(tmp_path)
    src = load_sources(rig, proxy)["plain"][0]
    assert src.image.mode == "RGBa" and src.image.size == (want[0] + 4, want[1] + 4)
    px = src.pixels
    assert (px[:2] == 0).all() and (px[-2:] == 0).all() and (px[:, :2] == 0).all() \
        and (px[:, -2:] == 0).all()
    assert (px[2:-2, 2:-2, 3] == 255).all()
    corners = src.to_drawing @ np.array([[2, 2, 1], [2 + want[0], 2 + want[1], 1]], float).T
    assert np.allclose(corners[:2].T, [[0, 0], [9, 6]])


def test_prepare_source_premultiplies_reduces_and_keeps_the_callers_matrix():
    from sakuga_render.transform import scale

    rng = np.random.default_rng(8)
    straight = rng.integers(0, 256, (6, 8, 4)).astype(np.uint8)
    im = Image.fromarray(straight, "RGBA")
    src = prepare_source(im)
    assert np.array_equal(src.pixels[2:-2, 2:-2], np.asarray(im.convert("RGBa")))
    assert np.array_equal(src.to_drawing, translate(-2, -2))
    same = prepare_source(im, (8, 6), translate(5, 7))  # the image's own size: not resampled
    assert np.array_equal(same.pixels, src.pixels)
    assert np.array_equal(same.to_drawing, translate(5, 7) @ translate(-2, -2))
    small = prepare_source(im, (4, 2), translate(5, 7))
    assert small.pixels.shape == (6, 8, 4)
    assert np.array_equal(small.pixels[2:-2, 2:-2],
                          np.asarray(im.convert("RGBa").resize((4, 2), Image.Resampling.LANCZOS)))
    assert np.allclose(small.to_drawing, translate(5, 7) @ scale(2, 3) @ translate(-2, -2))


def test_a_part_scaled_to_nothing_or_off_the_canvas_draws_nothing_and_the_next_part_still_draws():
    from sakuga_render.raster import warp_part
    from sakuga_render.transform import scale

    img = np.full((3, 4, 4), 255, np.uint8)
    sources = _sources({"a": img, "b": img})
    src = sources["a"][0]
    assert warp_part(src, translate(3.5, 2.5) @ scale(0, 0), (W, H)) is None  # singular
    assert warp_part(src, translate(W + 2, 0), (W, H)) is None
    assert warp_part(src, translate(0, -5.1), (W, H)) is None
    x0, y0, layer = warp_part(src, translate(3, 2), (W, H))
    assert (x0, y0, layer.shape) == (1, 0, (7, 8, 4))  # the padded 8 x 7 at (3 - 2, 2 - 2)
    assert np.array_equal(layer[2:5, 2:6], img)
    from sakuga_render.pose import MeshPose

    quad = np.array([[0, 0], [4, 0], [0, 3], [4, 3]], float)
    mesh = MeshPose(quad, quad + (30, 1), np.array([[0, 1, 2], [1, 3, 2]]))  # right of the canvas
    for gone in (PartPose("a", 0, translate(3.5, 2.5) @ scale(0, 0), 1.0),
                 PartPose("a", 0, translate(-9, 3), 1.0), PartPose("a", 0, np.eye(3), 1.0, mesh=mesh)):
        pose = Pose((gone, PartPose("b", 0, translate(1, 1), 1.0)))
        got = composite_premultiplied(pose, sources, (W, H), (0, 0, 0, 0))
        assert (got[1:4, 1:5] == 255).all() and got[..., 3].sum() == 12 * 255


def _reach_reference(mask, matrix, size):
    """`warp_layer_reach` per frame pixel as its docstring says: the pixel's centre mapped into
    the image (pixel centres at whole numbers), taken 1/32 px either way; the 4 x 4 pixels
    from floor(p) - 1 to floor(p) + 2 of either."""
    inv = np.linalg.inv(matrix)
    h, w = mask.shape
    out = np.zeros((size[1], size[0]), bool)
    for y in range(size[1]):
        for x in range(size[0]):
            u, v, _ = inv @ (x + 0.5, y + 0.5, 1.0) - (0.5, 0.5, 0.0)
            cols = range(max(0, int(np.floor(u - 1 / 32)) - 1), min(w, int(np.floor(u + 1 / 32)) + 3))
            rows = range(max(0, int(np.floor(v - 1 / 32)) - 1), min(h, int(np.floor(v + 1 / 32)) + 3))
            out[y, x] = any(mask[r, c] for r in rows for c in cols)
    return out


@pytest.mark.parametrize("dx,dy,zoom,rot", [
    (1 / 32 + 1e-4, -(1 / 32 - 1e-4), 1.0, 0.0),  # a position just past a 1/32 step, and short
    (-(1 / 32 + 1e-4), 1 / 32 - 1e-4, 1.0, 0.0),
    (1 - 1 / 32 + 1e-4, 3 - 1 / 32 - 1e-4, 1.0, 0.0),
    (-1.5, 2.25, 1.0, 0.0), (0.3, -0.7, 1.7, 0.0), (2.2, 1.1, 0.8, 17.0), (-3.0, -2.0, 1.0, 0.0)])
def test_warp_layer_reach_is_its_docstrings_rule_per_pixel(dx, dy, zoom, rot):
    from sakuga_render.raster import warp_layer_reach
    from sakuga_render.transform import affine_matrix
    from sakuga_render.transform import scale as scale_matrix

    mask = np.random.default_rng(2).random((7, 9)) < 0.08
    mask[0, 0] = mask[6, 8] = True  # the image's corners: the clip to its edges
    m = translate(4 + dx, 3 + dy) @ affine_matrix(rotation_deg=rot) @ scale_matrix(zoom)
    got = warp_layer_reach(mask, m, (W + 3, H + 2))
    want = _reach_reference(mask, m, (W + 3, H + 2))
    assert want.any() and not want.all()
    assert np.array_equal(got, want), np.argwhere(got != want)[:5]


def test_srgb_decoding_is_linear_up_to_and_at_its_threshold():
    """IEC 61966-2-1: ``v / 12.92`` for ``v <= 0.04045`` (the two pieces differ there in float32:
    the threshold itself takes the linear one), the power curve above."""
    from sakuga_render.raster import srgb_to_linear

    v = np.array([0.0, 0.02, 0.04045, np.nextafter(np.float32(0.04045), np.float32(1)), 0.5, 1.0],
                 dtype=np.float32)
    got = srgb_to_linear(v)
    want = np.where(np.arange(6) < 3, v / np.float32(12.92),
                    ((v + np.float32(0.055)) / np.float32(1.055)) ** np.float32(2.4))
    assert got.dtype == np.float32 and np.array_equal(got, want.astype(np.float32))
    assert got[2] != ((v[2] + np.float32(0.055)) / np.float32(1.055)) ** np.float32(2.4)


@pytest.mark.parametrize("rot", [0.0, 30.0, 90.0, 145.0, -60.0, 200.0])
@pytest.mark.parametrize("at,zoom", [((6.3, 4.6), 1.0), ((5.0, 3.0), 0.7), ((7.71, 2.2), 1.9)])
def test_warp_part_fills_the_canvas_box_of_its_padded_rectangle(rot, at, zoom):
    """`warp_part`'s layer is the canvas pixels of the bounding box of the drawing's padded
    rectangle (the corners (-2, -2) and (w + 2, h + 2) in drawing px) moved by the matrix,
    clipped to the canvas: the box from the four corners, whichever is the extreme."""
    import math

    from sakuga_render.raster import warp_part
    from sakuga_render.transform import affine_matrix

    img = np.full((3, 5, 4), 255, np.uint8)
    src = _sources({"a": img})["a"][0]
    m = affine_matrix(at[0], at[1], rot, zoom, zoom * 1.3)
    corners = np.array([[-2, -2, 1], [7, -2, 1], [-2, 5, 1], [7, 5, 1]], float) @ m.T
    x0, y0 = max(0, math.floor(corners[:, 0].min())), max(0, math.floor(corners[:, 1].min()))
    x1, y1 = min(W, math.ceil(corners[:, 0].max())), min(H, math.ceil(corners[:, 1].max()))
    got = warp_part(src, m, (W, H))
    assert got is not None
    assert (got[0], got[1], got[2].shape) == (x0, y0, (y1 - y0, x1 - x0, 4))


def test_the_shared_linear_tables_cannot_be_written():
    """`premultiplied_bits` is made once a process and shared by every frame: read-only, so no
    caller can change another frame's pixels through it."""
    from sakuga_render.raster import premultiplied_bits

    table = premultiplied_bits()
    assert table is premultiplied_bits() and table.shape == (65536,) and table.dtype == np.uint16
    assert not table.flags.writeable
    with pytest.raises(ValueError):
        table[0] = 1
