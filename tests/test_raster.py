"""Compositing: exact warps, anti-aliased edges, no dark fringes, PNG and EXR agree."""

import numpy as np
import pytest

from sakuga_render.io.images import encode_png, write_exr
from sakuga_render.motion import Target
from sakuga_render.pose import evaluate_pose
from sakuga_render.raster import (composite, load_sources, srgb_to_linear,
                                  to_linear_premultiplied)
from sakuga_render.cutout import open_rig

from rigkit import rig_doc, solid, write_rig


def random_image(w, h, seed=1):
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, size=(h, w, 4), dtype=np.uint8)
    img[..., 3] = 255
    return img


def render(rig, values, bg=(0, 0, 0, 0)):
    pose = evaluate_pose(rig, values)
    size = (rig.canvas.width, rig.canvas.height)
    return composite(pose, load_sources(rig), size, bg)


@pytest.mark.parametrize("angle,k", [(0, 0), (90, -1), (180, 2), (-90, 1), (270, 1)])
def test_quarter_turns_equal_rot90(tmp_path, angle, k):
    img = random_image(8, 6)
    doc = rig_doc(bones=[{"name": "root", "parent": None, "x": 32, "y": 24, "rotation_deg": angle}],
                  parts=[{"name": "box", "bone": "root", "image": "box.png", "pivot": [4, 3]}])
    rig = open_rig(write_rig(tmp_path, doc, {"box.png": img}))
    out = render(rig, {})
    expected = np.rot90(img, k)
    h, w = expected.shape[:2]
    y0, x0 = 24 - h // 2, 32 - w // 2
    assert np.array_equal(out[y0:y0 + h, x0:x0 + w], expected)
    # nothing outside the part's footprint
    mask = np.ones(out.shape[:2], bool)
    mask[y0:y0 + h, x0:x0 + w] = False
    assert out[mask].max() == 0


def test_translation_by_whole_pixels_is_exact(tmp_path):
    img = random_image(5, 7, seed=3)
    doc = rig_doc(parts=[{"name": "box", "bone": "root", "image": "box.png", "pivot": [0, 0],
                          "offset": [-10, -4]}])
    rig = open_rig(write_rig(tmp_path, doc, {"box.png": img}))
    out = render(rig, {})
    assert np.array_equal(out[20:27, 22:27], img)


def tilted_white_box(tmp_path, angle=33.0, scale=1.37):
    doc = rig_doc(canvas={"width": 64, "height": 48, "fps": 24, "background": "#808080"},
                  bones=[{"name": "root", "parent": None, "x": 31.3, "y": 23.7,
                          "rotation_deg": angle, "scale_x": scale, "scale_y": scale}],
                  parts=[{"name": "box", "bone": "root", "image": "box.png"}])
    return open_rig(write_rig(tmp_path, doc, {"box.png": solid(20, 14)}))


def test_no_dark_fringe_white_over_grey(tmp_path):
    rig = tilted_white_box(tmp_path)
    out = render(rig, {}, bg=rig.canvas.background)
    assert out[..., :3].min() >= 128  # never darker than the grey
    assert out[..., 3].min() == 255


def test_edges_are_antialiased(tmp_path):
    rig = tilted_white_box(tmp_path)
    out = render(rig, {}, bg=rig.canvas.background)
    grey = out[..., 0]
    between = (grey > 130) & (grey < 253)
    # a staircase edge would have (almost) no intermediate values; a filtered edge
    # has about one ring of them around the rotated rectangle's perimeter
    perimeter = 2 * (20 + 14) * 1.37
    assert between.sum() > 0.6 * perimeter
    # and transparent background: alpha ramps at the edge too
    out_t = render(rig, {}, bg=(0, 0, 0, 0))
    alpha = out_t[..., 3]
    assert ((alpha > 0) & (alpha < 255)).sum() > 0.6 * perimeter
    # the straight colour of partly covered pixels stays white (no black mixed in)
    assert out_t[..., :3][alpha > 0].min() >= 250


def test_opacity_channel(tmp_path):
    rig = tilted_white_box(tmp_path, angle=0, scale=1)
    out = render(rig, {Target("part", "box", "opacity"): 0.5}, bg=(0, 0, 0, 255))
    assert out[24, 31, 0] in (127, 128)


def test_png_and_exr_hold_the_same_picture(tmp_path):
    import OpenImageIO as oiio
    from PIL import Image
    import io

    rig = tilted_white_box(tmp_path)
    pose = evaluate_pose(rig, {})
    rgba8 = composite(pose, load_sources(rig), (64, 48), (40, 90, 200, 128))
    png = np.asarray(Image.open(io.BytesIO(encode_png(rgba8))))
    assert np.array_equal(png, rgba8)
    path = tmp_path / "f.0001.exr"
    write_exr(path, to_linear_premultiplied(rgba8), frame=1)
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    exr = inp.read_image("float")
    inp.close()
    assert spec.format == oiio.TypeDesc("half")
    assert list(spec.channelnames) == ["R", "G", "B", "A"]
    assert spec.get_string_attribute("oiio:ColorSpace") == "lin_rec709_scene"
    assert spec.get_string_attribute("compression") == "zip"
    a = png[..., 3:4] / 255.0
    linear = srgb_to_linear(png[..., :3] / 255.0) * a
    assert np.abs(exr[..., :3] - linear).max() < 1e-3
    assert np.abs(exr[..., 3:] - a).max() < 1e-3


def test_exr_bytes_are_deterministic(tmp_path):
    data = np.random.default_rng(0).random((8, 8, 4), dtype=np.float32)
    write_exr(tmp_path / "a.exr", data)
    write_exr(tmp_path / "b.exr", data)
    assert (tmp_path / "a.exr").read_bytes() == (tmp_path / "b.exr").read_bytes()


def _blend_case(tmp_path, blend, tint=(1, 1, 1)):
    from sakuga_render.pose import PartPose, Pose
    from sakuga_render.transform import translate

    doc = rig_doc(canvas={"width": 8, "height": 8, "fps": 24, "background": "#804020"})
    rig = open_rig(write_rig(tmp_path, doc, {"box.png": solid(4, 4, (100, 200, 50, 255))}))
    pose = Pose((PartPose("box", 0, translate(2, 2), 1.0, tint, blend),))
    return composite(pose, load_sources(rig), (8, 8), rig.canvas.background)[4, 4]


@pytest.mark.parametrize("blend,expected", [
    ("normal", (100, 200, 50, 255)),
    ("additive", (228, 255, 82, 255)),   # 128+100, 64+200 clipped, 32+50
    ("multiply", (50, 50, 6, 255)),      # 128*100/255, 64*200/255, 32*50/255
    ("screen", (178, 214, 76, 255)),     # s + d(1-s)
])
def test_blend_modes(tmp_path, blend, expected):
    assert np.abs(_blend_case(tmp_path, blend).astype(int) - expected).max() <= 1


def test_tint_multiplies_colour(tmp_path):
    got = _blend_case(tmp_path, "normal", tint=(1.0, 0.5, 0.0))
    assert np.abs(got.astype(int) - (100, 100, 0, 255)).max() <= 1


@pytest.mark.parametrize("zoom,rot,dx,dy", [(1.0, 0.0, 0.5, 0.25), (1.3, 0.0, 0.37, -2.2),
                                           (2.7, 11.0, 3.1, 1.9), (0.6, -25.0, -1.4, 0.8),
                                           (1.0 + 1 / 64, 0.0, 1 / 64, -1 / 64)])
def test_warp_layer_reach_is_where_the_warp_takes_the_pixels(zoom, rot, dx, dy):
    """`warp_layer_reach` of a mask: outside it, the camera's warp shows the same whatever the
    masked pixels hold; inside it, it reads them (the reach is no wider than the bicubic's)."""
    from sakuga_render.raster import warp_layer, warp_layer_reach
    from sakuga_render.transform import affine_matrix, translate
    from sakuga_render.transform import scale as scale_matrix

    rng = np.random.default_rng(7)
    image = rng.integers(0, 256, (40, 50, 4), dtype=np.uint8)
    image[..., :3] = np.minimum(image[..., :3], image[..., 3:])  # premultiplied
    mask = np.zeros((40, 50), bool)
    mask[12:19, 20:23] = True
    mask[30, 8] = True
    m = translate(32 + dx, 24 + dy) @ affine_matrix(rotation_deg=rot) @ scale_matrix(zoom) \
        @ translate(-25, -20)
    reach = warp_layer_reach(mask, m, (64, 48))
    changed = np.zeros((48, 64), bool)
    for seed in range(4):  # other pixels under the mask: the frame changes inside the reach only
        other = image.copy()
        other[mask] = np.random.default_rng(seed).integers(0, 256, (int(mask.sum()), 4))
        other[..., :3] = np.minimum(other[..., :3], other[..., 3:])
        changed |= (warp_layer(other, m, (64, 48)) != warp_layer(image, m, (64, 48))).any(axis=-1)
    assert changed.any() and not (changed & ~reach).any()
    # and the reach is the bicubic's: every pixel in it is a pixel or two (where OpenCV's 1/32 px
    # step may round a position into the next pixel) from one that changed
    import cv2

    near = cv2.dilate(changed.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert not (reach & ~near).any(), int((reach & ~near).sum())


def _source_coords(matrix, size):
    """Each frame pixel's centre mapped back through ``matrix`` (image px -> frame px), in
    image px (corner convention): two ``(height, width)`` arrays."""
    inv = np.linalg.inv(matrix)
    xs, ys = np.meshgrid(np.arange(size[0]) + 0.5, np.arange(size[1]) + 0.5)
    return inv[0, 0] * xs + inv[0, 1] * ys + inv[0, 2], inv[1, 0] * xs + inv[1, 1] * ys + inv[1, 2]


@pytest.mark.parametrize("angle,scale", [(33.0, 1.37), (-71.0, 0.6), (45.0, 2.5)])
def test_a_tilted_part_leaves_every_pixel_it_does_not_reach_as_it_was(tmp_path, angle, scale):
    """Bilinear reads a pixel or less past the drawing's edge: every canvas pixel whose centre
    maps more than a pixel outside the drawing keeps the background exactly, inside the
    part's box too (its corners, where the warp reads outside the image), and the canvas
    inside shows the part."""
    from sakuga_render.transform import affine_matrix, translate
    from sakuga_render.transform import scale as scale_matrix

    rig = tilted_white_box(tmp_path, angle, scale)
    for bg in ((128, 128, 128, 255), (40, 90, 200, 255), (0, 0, 0, 0)):
        out = render(rig, {}, bg=bg)
        m = translate(31.3, 23.7) @ affine_matrix(rotation_deg=angle) @ scale_matrix(scale) \
            @ translate(-10, -7)  # the drawing (20 x 14) about its centre, on the bone
        u, v = _source_coords(m, (64, 48))
        far = (u < -1) | (u > 21) | (v < -1) | (v > 15)
        inside = (u > 1) & (u < 19) & (v > 1) & (v < 13)
        assert far.sum() > 1000 and inside.sum() > 50
        assert (out[far] == bg).all(), np.unique(out[far].reshape(-1, 4), axis=0)[:4]
        assert (out[inside] == (255, 255, 255, 255)).all()


@pytest.mark.parametrize("dx,dy,zoom", [(5.5, -3.25, 1.0), (-7.0, 2.0, 1.0), (3.3, 4.1, 1.7)])
def test_the_camera_warp_is_transparent_where_the_image_is_not(dx, dy, zoom):
    """`warp_layer` of an image moved off part of the frame: every frame pixel whose centre
    maps more than two pixels outside the image (the bicubic's reach) is transparent, 0 on
    every channel; inside, an opaque image stays opaque; the result is premultiplied (colour
    <= alpha) everywhere."""
    from sakuga_render.raster import warp_layer
    from sakuga_render.transform import scale as scale_matrix
    from sakuga_render.transform import translate

    rng = np.random.default_rng(11)
    image = rng.integers(0, 256, (48, 64, 4), dtype=np.uint8)
    image[..., 3] = 255
    m = translate(dx, dy) @ scale_matrix(zoom)
    out = warp_layer(image, m, (64, 48))
    u, v = _source_coords(m, (64, 48))
    far = (u < -2) | (u > 66) | (v < -2) | (v > 50)
    near = (u > 2) & (u < 62) & (v > 2) & (v < 46)
    assert far.sum() > 50 and near.sum() > 500
    assert (out[far] == 0).all()
    assert (out[near][:, 3] == 255).all()
    assert (out[..., :3] <= out[..., 3:]).all()


def test_a_background_is_premultiplied_as_pillow_premultiplies_every_colour_at_every_alpha():
    """`premultiplied_background` of every (colour, alpha) pair: Pillow's RGBA -> RGBa."""
    from PIL import Image

    from sakuga_render.raster import premultiplied_background

    want = np.asarray(Image.frombuffer(
        "RGBA", (256, 256), np.stack(np.meshgrid(np.arange(256), np.arange(256)) * 2, axis=-1)
        .astype(np.uint8).tobytes(), "raw", "RGBA", 0, 1).convert("RGBa"))
    for a in range(256):
        for c in (1, 128, 254, a, (a * 7) % 256):
            got = premultiplied_background((3, 2), (c, 255 - c, c // 2, a))
            px = [want[a, c, 0], want[a, 255 - c, 0], want[a, c // 2, 0], a]
            assert got.shape == (2, 3, 4) and (got == px).all(), (c, a, got[0, 0], px)


@pytest.mark.parametrize("opacity,tint", [(1.0, (1.0, 1.0, 1.0)), (0.5, (1.0, 1.0, 1.0)),
                                          (1.0, (1.0, 0.5, 1.0)), (0.3, (0.2, 1.0, 0.9)),
                                          (1.0, (1.0, 1.0, 0.0))])
def test_tint_lut_scales_each_channel_by_its_factor(opacity, tint):
    """Entry ``v`` of channel ``k``: ``v * factor_k`` rounded (colour by tint * opacity, alpha
    by opacity); None exactly when every factor is 1."""
    from sakuga_render.raster import tint_lut

    lut = tint_lut(opacity, tint)
    factors = [t * opacity for t in tint] + [opacity]
    if all(f == 1.0 for f in factors):
        assert lut is None
        return
    assert lut.shape == (1, 256, 4) and lut.dtype == np.uint8
    for k, f in enumerate(factors):
        assert lut[0, :, k].tolist() == [min(255, round(v * f)) for v in range(256)], k


@pytest.mark.parametrize("matrix,want", [
    (np.eye(3), (0, 0)),
    (np.array([[1.0, 0, 3], [0, 1, -7], [0, 0, 1]]), (3, -7)),
    (np.array([[1.0, 0, -2], [0, 1, 0.5], [0, 0, 1]]), None),
    (np.array([[1.0, 0, 0.25], [0, 1, 4], [0, 0, 1]]), None),
    (np.array([[1.0, 0, 3], [0, 1.0001, 2], [0, 0, 1]]), None),
    (np.array([[1.0, 0.01, 3], [0, 1, 2], [0, 0, 1]]), None),
    (np.array([[-1.0, 0, 3], [0, -1, 2], [0, 0, 1]]), None),
])
def test_whole_pixel_move_is_a_move_by_whole_pixels_only(matrix, want):
    from sakuga_render.raster import whole_pixel_move

    assert whole_pixel_move(matrix) == want


def test_clip_to_drawn_keeps_the_union_of_the_bases_alphas():
    """Per pixel: ``rint(layer * (1 - prod(1 - alpha_i / 255)))`` over the bases covering it
    (a base not drawn, None, or lying outside the layer, clips nothing there)."""
    from sakuga_render.raster import clip_to_drawn

    rng = np.random.default_rng(4)
    layer = rng.integers(0, 256, (6, 8, 4), dtype=np.uint8)
    a1 = rng.integers(0, 256, (4, 5), dtype=np.uint8)
    a2 = rng.integers(0, 256, (5, 3), dtype=np.uint8)
    x0, y0 = 10, 20
    bases = [(8, 21, a1), None, (14, 18, a2), (40, 40, a1)]
    got = clip_to_drawn(layer, x0, y0, bases)
    want = np.zeros_like(layer)
    for y in range(6):
        for x in range(8):
            clear = 1.0
            for base in bases:
                if base is None:
                    continue
                bx, by, alpha = base
                u, v = x0 + x - bx, y0 + y - by
                if 0 <= v < alpha.shape[0] and 0 <= u < alpha.shape[1]:
                    clear *= 1.0 - alpha[v, u] / 255.0
            want[y, x] = [round(float(c) * (1.0 - clear)) for c in layer[y, x]]
    assert np.array_equal(got, want)
    assert (got[:, 5:] == 0).any() and (got[:3, :3] > 0).any()


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_a_part_keeps_its_coverage_and_its_whole_fringe_on_every_side(tmp_path, scale):
    """Bilinear on an opaque 10 x 6 box placed at (20.7, 10.7), scaled: the alpha it covers
    sums to its area (each pixel rounded: within half a level per edge pixel), and its fringe
    reaches half a texel past each edge, past the pixel the edge lies in when scaled up, on
    every side; nothing beyond."""
    doc = rig_doc(bones=[{"name": "root", "parent": None, "x": 20.7, "y": 10.7,
                          "scale_x": scale, "scale_y": scale}],
                  parts=[{"name": "box", "bone": "root", "image": "box.png", "pivot": [0, 0]}])
    rig = open_rig(write_rig(tmp_path, doc, {"box.png": solid(10, 6)}))
    alpha = render(rig, {})[..., 3].astype(np.int64)
    w, h = 10 * scale, 6 * scale
    fringe = 4 * (w + h + 4) * scale
    assert abs(int(alpha.sum()) - w * h * 255) <= fringe
    centres = np.arange(64) + 0.5
    reach = scale / 2  # half a texel, in canvas pixels
    for profile, lo, hi in ((alpha.max(axis=0), 20.7, 20.7 + w), (alpha.max(axis=1), 10.7, 10.7 + h)):
        c = centres[:profile.size]
        inside = (c > lo - reach + 0.1) & (c < hi + reach - 0.1)
        outside = (c < lo - reach - 0.1) | (c > hi + reach + 0.1)
        assert (profile[inside] > 0).all() and (profile[outside] == 0).all(), profile


def test_tint_lut_without_a_tint_scales_by_the_opacity_alone():
    """A clipping group's opacity (no tint given): every channel by the opacity, none at 1."""
    from sakuga_render.raster import tint_lut

    assert tint_lut(1.0) is None
    assert np.array_equal(tint_lut(0.4), tint_lut(0.4, (1.0, 1.0, 1.0)))
    assert tint_lut(0.4)[0, 200].tolist() == [80, 80, 80, 80]
