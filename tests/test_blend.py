"""Blend modes, clipping masks and layer masks: one compositor for rigs, Spine and imports."""

import numpy as np
import pytest

from sakuga_render.blend import BLEND_MODES, NON_SEPARABLE, SEPARABLE, blend_into
from sakuga_render.cutout import open_rig
from sakuga_render.errors import SakugaError
from sakuga_render.pose import evaluate_pose
from sakuga_render.raster import composite, load_sources

from rigkit import rig_doc, solid, write_rig


def px(rgb, a=255):
    """One premultiplied uint8 pixel of straight ``rgb`` at alpha ``a``."""
    return np.array([[[*(round(c * a / 255) for c in rgb), a]]], dtype=np.uint8)


def blended(backdrop, source, mode):
    region = backdrop.copy()
    blend_into(region, source, mode)
    return region[0, 0].tolist()


# Photoshop's formulas written out on one pair of straight colours (0..1): backdrop b, source s
B, S = 0.8, 0.3
EXPECTED = {
    "multiply": B * S, "screen": B + S - B * S, "overlay": 1 - 2 * (1 - B) * (1 - S),
    "darken": S, "lighten": B, "color_dodge": min(1, B / (1 - S)),
    "color_burn": 1 - min(1, (1 - B) / S), "hard_light": 2 * B * S,
    "soft_light": 2 * B * S + B * B * (1 - 2 * S), "difference": B - S,
    "exclusion": B + S - 2 * B * S, "linear_dodge": min(1, B + S), "linear_burn": B + S - 1,
    "linear_light": B + 2 * S - 1, "vivid_light": 1 - min(1, (1 - B) / (2 * S)),
    "pin_light": min(B, 2 * S), "subtract": B - S, "divide": min(1, B / S),
}


@pytest.mark.parametrize("mode", sorted(SEPARABLE))
def test_each_mode_over_an_opaque_backdrop_is_its_formula(mode):
    b, s = round(B * 255), round(S * 255)
    out = blended(px((b, b, b)), px((s, s, s)), mode)
    want = round(max(0.0, EXPECTED[mode]) * 255)
    assert abs(out[0] - want) <= 1 and out[3] == 255, (mode, out, want)


@pytest.mark.parametrize("mode", sorted(SEPARABLE))
def test_every_mode_draws_as_normal_over_a_transparent_backdrop(mode):
    src = px((200, 40, 90), 128)
    assert blended(np.zeros_like(src), src, mode) == src[0, 0].tolist()


def test_a_half_transparent_source_fades_the_mode_in():
    # multiply at alpha 0.5 over opaque grey 204: halfway between 204 and 204 * 0.3
    out = blended(px((204, 204, 204)), px((77, 77, 77), 128), "multiply")
    assert abs(out[0] - round(204 * (1 - 128 / 255) + 204 * 77 / 255 * 128 / 255)) <= 1


def test_additive_is_plus_on_colour_and_alpha():
    assert blended(px((100, 50, 0), 100), px((100, 250, 10), 100), "additive") == \
        [round(100 * 100 / 255) * 2, min(255, 20 + 98), 4, 200]


def test_non_separable_modes_mix_hue_saturation_and_luminosity():
    red, grey = px((255, 0, 0)), px((128, 128, 128))
    # colour: the source's hue and saturation at the backdrop's luminosity (0.3 R + 0.59 G + 0.11 B)
    out = blended(grey, red, "color")
    assert abs((0.3 * out[0] + 0.59 * out[1] + 0.11 * out[2]) - 128) <= 1.5 and out[0] > out[1]
    assert blended(red, grey, "luminosity")[1] == blended(red, grey, "luminosity")[2]
    assert blended(grey, red, "saturation") == grey[0, 0].tolist()  # grey has no hue to keep
    assert blended(px((200, 0, 0)), px((0, 0, 200)), "darker_color") == [0, 0, 200, 255]
    assert blended(px((200, 0, 0)), px((0, 0, 200)), "lighter_color") == [200, 0, 0, 255]


def test_atop_draws_only_where_the_base_is_and_keeps_its_alpha():
    base = px((0, 0, 255), 128)
    region = base.copy()
    blend_into(region, px((255, 0, 0)), "normal", atop=True)
    assert region[0, 0].tolist() == [128, 0, 0, 128]  # the base's edge pixel, recoloured
    region = np.zeros_like(base)
    blend_into(region, px((255, 0, 0)), "multiply", atop=True)
    assert region[0, 0].tolist() == [0, 0, 0, 0]
    region = base.copy()  # the arguments by name
    blend_into(region=region, layer=px((255, 0, 0)), mode="multiply", atop=True)
    assert region[0, 0].tolist() == [0, 0, 0, 128]


def test_every_mode_is_a_blend_mode_of_the_rig_format():
    assert BLEND_MODES[:2] == ("normal", "additive")
    assert set(BLEND_MODES[2:]) == set(SEPARABLE) | set(NON_SEPARABLE)
    with pytest.raises(ValueError, match=r"^unknown blend mode 'dissolve'$"):
        blend_into(px((0, 0, 0)), px((0, 0, 0)), "dissolve")


def two_parts(tmp_path, top: dict, images: dict | None = None):
    doc = rig_doc(canvas={"width": 16, "height": 16, "fps": 24, "background": "#cccccc"},
                  bones=[{"name": "root", "parent": None, "x": 8, "y": 8}],
                  parts=[{"name": "base", "bone": "root", "image": "base.png", "order": 0},
                         {"name": "top", "bone": "root", "image": "top.png", "order": 1, **top}])
    base = np.zeros((16, 16, 4), np.uint8)
    base[:, :8] = (0, 0, 255, 255)  # the left half only
    imgs = {"base.png": base, "top.png": solid(16, 16, (255, 0, 0, 255)), **(images or {})}
    rig = open_rig(write_rig(tmp_path, doc, imgs))
    return composite(evaluate_pose(rig, {}), load_sources(rig), (16, 16), (204, 204, 204, 255))


def test_a_part_blends_with_its_mode(tmp_path):
    out = two_parts(tmp_path, {"blend": "multiply"})
    assert out[4, 2].tolist() == [0, 0, 0, 255]  # red x blue
    assert out[4, 12].tolist() == [204, 0, 0, 255]  # red x grey
    normal = two_parts(tmp_path / "n", {})
    assert normal[4, 12].tolist() == [255, 0, 0, 255]


def test_a_clipped_part_shows_only_where_its_base_was_drawn(tmp_path):
    out = two_parts(tmp_path, {"clip_to": "base", "opacity": 1.0})
    assert out[4, 2].tolist() == [255, 0, 0, 255]  # over the base: drawn
    assert out[4, 12].tolist() == [204, 204, 204, 255]  # beside it: clipped away
    listed = two_parts(tmp_path / "l", {"clip_to": ["base"]})
    assert np.array_equal(out, listed)


def test_a_clipped_part_recolours_its_base_edge_as_photoshop_does(tmp_path):
    base = np.zeros((16, 16, 4), np.uint8)
    base[:, :8] = (0, 0, 255, 255)
    base[:, 8] = (0, 0, 255, 128)  # a soft edge
    top = {"clip_to": "base", "opacity": 0.5}
    doc = rig_doc(canvas={"width": 16, "height": 16, "fps": 24, "background": "#000000"},
                  bones=[{"name": "root", "parent": None, "x": 8, "y": 8}],
                  parts=[{"name": "base", "bone": "root", "image": "base.png", "order": 0,
                          "opacity": 0.5},
                         {"name": "top", "bone": "root", "image": "top.png", "order": 1, **top}])
    rig = open_rig(write_rig(tmp_path, doc, {"base.png": base,
                                             "top.png": solid(16, 16, (255, 0, 0, 255))}))
    out = composite(evaluate_pose(rig, {}), load_sources(rig), (16, 16), (0, 0, 0, 255))
    # the clipping group (blue, half red atop it) drawn at the base's opacity over black
    assert out[4, 2].tolist() == [64, 0, 64, 255]
    assert out[4, 8].tolist() == [32, 0, 32, 255]  # the edge: the same colour, half as much
    assert out[4, 12].tolist() == [0, 0, 0, 255]


def test_a_layer_mask_hides_where_it_is_black(tmp_path):
    mask = np.zeros((16, 16, 4), np.uint8)
    mask[8:] = (255, 255, 255, 255)  # the bottom half shows
    mask[:8, :, 3] = 255
    out = two_parts(tmp_path, {"mask": "top.mask.png"}, {"top.mask.png": mask})
    assert out[2, 12].tolist() == [204, 204, 204, 255]
    assert out[12, 12].tolist() == [255, 0, 0, 255]
    assert out[2, 2].tolist() == [0, 0, 255, 255]


@pytest.mark.parametrize("field,value,message", [
    ("blend", "multipy", r"parts\[1\].blend is 'multipy', expected one of .*did you mean 'multiply'"),
    ("clip_to", "nose", r"parts\[1\].clip_to 'nose' is not a part"),
    ("mask", "small.png", r"parts\[1\].mask is 4x4 but the part's drawings are 16x16"),
])
def test_bad_fields_are_one_line(tmp_path, field, value, message):
    with pytest.raises(SakugaError, match=message):
        two_parts(tmp_path, {field: value}, {"small.png": solid(4, 4)})


def test_a_part_is_clipped_only_to_parts_drawn_before_it(tmp_path):
    doc = rig_doc(parts=[{"name": "a", "bone": "root", "image": "box.png", "order": 0,
                          "clip_to": "b"},
                         {"name": "b", "bone": "root", "image": "box.png", "order": 1}])
    with pytest.raises(SakugaError, match="'b' is drawn after 'a'"):
        open_rig(write_rig(tmp_path, doc))


# --- every mode on a grid of colours, against the formulas written out one value at a time
# (Photoshop's, as documented for each mode; W3C Compositing's SetLum / SetSat / ClipColor)


def _dodge(b, s):
    return 0.0 if b == 0 else 1.0 if s >= 1 else min(1.0, b / (1 - s))


def _burn(b, s):
    return 1.0 if b == 1 else 0.0 if s <= 0 else 1 - min(1.0, (1 - b) / s)


def _hard(b, s):
    return 2 * b * s if s <= 0.5 else 1 - 2 * (1 - b) * (1 - s)


FORMULAS = {
    "multiply": lambda b, s: b * s,
    "screen": lambda b, s: 1 - (1 - b) * (1 - s),
    "overlay": lambda b, s: _hard(s, b),
    "darken": min, "lighten": max,
    "color_dodge": _dodge, "color_burn": _burn, "hard_light": _hard,
    "soft_light": lambda b, s: (2 * b * s + b * b * (1 - 2 * s) if s <= 0.5
                                else 2 * b * (1 - s) + b ** 0.5 * (2 * s - 1)),
    "difference": lambda b, s: abs(b - s),
    "exclusion": lambda b, s: b + s - 2 * b * s,
    "linear_dodge": lambda b, s: min(1.0, b + s),
    "linear_burn": lambda b, s: max(0.0, b + s - 1),
    "linear_light": lambda b, s: min(1.0, max(0.0, b + 2 * s - 1)),
    "vivid_light": lambda b, s: (0.0 if s <= 0 else _burn(b, 2 * s)) if s <= 0.5
    else (1.0 if s >= 1 else _dodge(b, 2 * s - 1)),
    "pin_light": lambda b, s: min(b, 2 * s) if s <= 0.5 else max(b, 2 * s - 1),
    "subtract": lambda b, s: max(0.0, b - s),
    "divide": lambda b, s: (0.0 if b == 0 else 1.0) if s == 0 else min(1.0, b / s),
}
LEVELS = [0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9, 1.0]


@pytest.mark.parametrize("mode", sorted(SEPARABLE))
def test_each_separable_mode_is_its_formula_on_a_grid(mode):
    assert set(FORMULAS) == set(SEPARABLE)
    b, s = np.meshgrid(LEVELS, LEVELS, indexing="ij")
    got = SEPARABLE[mode](b, s)
    want = np.vectorize(FORMULAS[mode])(b, s)
    bad = np.argwhere(np.abs(got - want) > 1e-9)
    assert bad.size == 0, [(b[i, j], s[i, j], got[i, j], want[i, j]) for i, j in bad[:4]]


def _lum3(c):
    return 0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2]


def _clip3(c):
    lum, lo, hi = _lum3(c), min(c), max(c)
    if lo < 0:
        c = [lum + (x - lum) * lum / (lum - lo) for x in c]
    if hi > 1:
        c = [lum + (x - lum) * (1 - lum) / (hi - lum) for x in c]
    return c


def _set_lum3(c, lum):
    d = lum - _lum3(c)
    return _clip3([x + d for x in c])


def _set_sat3(c, sat):
    order = sorted(range(3), key=lambda k: c[k])
    lo, mid, hi = order
    out = [0.0, 0.0, 0.0]
    if c[hi] > c[lo]:
        out[mid] = (c[mid] - c[lo]) * sat / (c[hi] - c[lo])
        out[hi] = sat
    return out


def _sat3(c):
    return max(c) - min(c)


NON_SEPARABLE_FORMULAS = {
    "hue": lambda b, s: _set_lum3(_set_sat3(s, _sat3(b)), _lum3(b)),
    "saturation": lambda b, s: _set_lum3(_set_sat3(b, _sat3(s)), _lum3(b)),
    "color": lambda b, s: _set_lum3(s, _lum3(b)),
    "luminosity": lambda b, s: _set_lum3(b, _lum3(s)),
    "darker_color": lambda b, s: s if _lum3(s) < _lum3(b) else b,
    "lighter_color": lambda b, s: s if _lum3(s) > _lum3(b) else b,
}


@pytest.mark.parametrize("mode", sorted(NON_SEPARABLE))
def test_each_non_separable_mode_is_its_formula(mode):
    assert set(NON_SEPARABLE_FORMULAS) == set(NON_SEPARABLE)
    rng = np.random.default_rng(5)
    colours = [*rng.random((40, 3)), [0.5, 0.5, 0.5], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0],
               [1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [0.2, 0.9, 0.9], [0.9, 0.05, 0.1], [1, 1, 1],
               [0, 0, 0], [0.3, 0.3, 0.9]]
    pairs = [(b, s) for b in colours for s in colours[::3]]
    b = np.array([p[0] for p in pairs], dtype=np.float64)
    s = np.array([p[1] for p in pairs], dtype=np.float64)
    got = NON_SEPARABLE[mode](b, s)
    want = np.array([NON_SEPARABLE_FORMULAS[mode](list(p[0]), list(p[1])) for p in pairs])
    bad = np.flatnonzero(np.abs(got - want).max(axis=1) > 1e-9)
    assert bad.size == 0, [(pairs[i], got[i], want[i]) for i in bad[:3]]


@pytest.mark.parametrize("mode", ["multiply", "screen", "overlay", "hue", "color_burn"])
def test_a_backdrop_colour_above_its_alpha_mixes_as_full_colour(mode):
    """Colour above alpha (not premultiplied data) is read as straight 1.0 by the mode: under an
    opaque source a backdrop of colour 200 at alpha 100 gives what colour 100 at 100 gives."""
    src = px((90, 160, 30))
    over_full = np.array([[[100, 40, 0, 100]]], dtype=np.uint8)  # premultiplied as they are
    over_more = np.array([[[200, 40, 0, 100]]], dtype=np.uint8)
    blend_into(over_full, src, mode)
    blend_into(over_more, src, mode)
    assert over_full.tolist() == over_more.tolist()


# --- blend_into as a whole: the W3C compositing formulas written out per pixel, in float64


def _reference_pixel(d, s, mode, atop):
    """One premultiplied uint8 pixel ``s`` composited onto ``d`` by the formulas of the module
    docstring (and `blend_into`'s for ``atop``), unrounded, in 0..255."""
    ab, as_ = d[3] / 255.0, s[3] / 255.0
    dp, sp = [c / 255.0 for c in d[:3]], [c / 255.0 for c in s[:3]]
    cb = [min(c / ab, 1.0) if ab > 0 else 0.0 for c in dp]
    cs = [min(c / as_, 1.0) if as_ > 0 else 0.0 for c in sp]
    if mode == "normal":
        mixed = cs
    elif mode == "additive" and atop:
        mixed = [min(1.0, b + x) for b, x in zip(cb, cs)]
    elif mode in FORMULAS:
        mixed = [FORMULAS[mode](b, x) for b, x in zip(cb, cs)]
    elif mode in NON_SEPARABLE_FORMULAS:
        mixed = NON_SEPARABLE_FORMULAS[mode](cb, cs)
    if atop:
        rgb = [b * (1 - as_) + as_ * ab * m for b, m in zip(dp, mixed)]
        a = ab
    elif mode == "additive":
        rgb, a = [b + x for b, x in zip(dp, sp)], min(1.0, ab + as_)
    else:
        rgb = [x * (1 - ab) + b * (1 - as_) + as_ * ab * m for b, x, m in zip(dp, sp, mixed)]
        a = as_ + ab * (1 - as_)
    return [min(max(c, 0.0), a) * 255 for c in rgb] + [a * 255]


def _pixels(rng, n):
    """``n`` premultiplied pixels: random, with every alpha end (0, 255) and some colour above
    alpha (not premultiplied data: read as straight 1.0)."""
    p = rng.integers(0, 256, (n, 4)).astype(np.uint8)
    p[: n // 4, 3] = 255
    p[n // 4: n // 3, 3] = 0
    p[n // 3:, :3] = np.minimum(p[n // 3:, :3], p[n // 3:, 3:])
    p[n // 3: n // 3 + 4] = [[0, 0, 0, 255], [255, 255, 255, 255], [128, 128, 128, 255],
                             [255, 0, 0, 255]]
    return p


@pytest.mark.parametrize("atop", [False, True])
@pytest.mark.parametrize("mode", [m for m in BLEND_MODES])
def test_blend_into_is_the_w3c_formula_on_random_pixels(mode, atop):
    """Every mode (and every mode atop a base), on 300 random backdrop/source pairs: each value
    the formula's, rounded to the nearest level (float32 inside: within 0.5 + 1e-3)."""
    if mode == "normal" and not atop:
        with pytest.raises(ValueError, match=r"^unknown blend mode 'normal'$"):  # over() draws it
            blend_into(px((0, 0, 0)), px((0, 0, 0)), mode)
        return
    rng = np.random.default_rng(len(mode) * 7 + atop)
    d, s = _pixels(rng, 300), _pixels(rng, 300)[::-1].copy()
    region = d.reshape(15, 20, 4).copy()
    blend_into(region, s.reshape(15, 20, 4), mode, atop=atop)
    got = region.reshape(-1, 4).astype(np.float64)
    want = np.array([_reference_pixel(d[i].tolist(), s[i].tolist(), mode, atop)
                     for i in range(300)])
    bad = np.argwhere(np.abs(got - want) > 0.5 + 1e-3)
    assert bad.size == 0, [(d[i].tolist(), s[i].tolist(), got[i].tolist(), want[i].round(2).tolist())
                           for i, _ in bad[:3]]
