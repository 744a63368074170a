"""Blend modes: the one compositor of every part that is not plain source-over.

Layers and the canvas are premultiplied RGBA, sRGB-encoded, 8-bit (as
`sakuga_render.raster` keeps them). A separable mode ``B(Cb, Cs)`` of the
straight backdrop and source colours is composited as the W3C Compositing
and Blending spec (and Photoshop, in the document's sRGB values) does::

    co = cs * (1 - ab) + cb * (1 - as) + as * ab * B(Cb, Cs)
    ao = as + ab * (1 - as)

so over a transparent backdrop every mode draws the source as ``normal``
does, and over an opaque one it is the mode's formula faded in by the
source's alpha. ``additive`` is Porter-Duff "plus" (Spine's additive slots,
OpenRaster's ``svg:plus``): colour and alpha both add, clamped. Spine's
``multiply`` and ``screen`` slots are these modes too (over an opaque backdrop
the same as Spine's GL equations; over a transparent one a multiply slot now
shows, as the spec's does).

Only parts with a mode pay for it: `sakuga_render.raster.over` keeps its
8-bit source-over path for ``normal``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["BLEND_MODES", "SEPARABLE", "NON_SEPARABLE", "blend_into"]

F = np.ndarray
_Separable = Callable[[F, F], F]


def _screen(b: F, s: F) -> F:
    return b + s - b * s


def _hard_light(b: F, s: F) -> F:
    return np.where(s <= 0.5, 2.0 * s * b, _screen(b, 2.0 * s - 1.0))


# colour dodge and colour burn need no case of their own at the ends: b = 0 divides to 0, and
# a divisor floored at 1e-12 takes any other straight colour (at least 1/255) past 1


def _color_dodge(b: F, s: F) -> F:
    return np.minimum(1.0, b / np.maximum(1.0 - s, 1e-12))


def _color_burn(b: F, s: F) -> F:
    return 1.0 - np.minimum(1.0, (1.0 - b) / np.maximum(s, 1e-12))


def _soft_light(b: F, s: F) -> F:
    # Photoshop's soft light (not the spec's): 2bs + b^2 (1 - 2s) below half, else
    # 2b (1 - s) + sqrt(b) (2s - 1)
    return np.where(s <= 0.5, 2.0 * b * s + b * b * (1.0 - 2.0 * s),
                    2.0 * b * (1.0 - s) + np.sqrt(b) * (2.0 * s - 1.0))


def _vivid_light(b: F, s: F) -> F:
    # Photoshop's: colour burn by 2s below half, colour dodge by 2s - 1 above; at the source's
    # ends the source decides (s = 0 gives 0, s = 1 gives 1, whatever the backdrop)
    with np.errstate(divide="ignore", invalid="ignore"):  # (the ends are not taken from these)
        burn = 1.0 - np.minimum(1.0, (1.0 - b) / (2.0 * s))
        dodge = np.minimum(1.0, b / (2.0 * (1.0 - s)))
    return np.where(s <= 0.5, np.where(s <= 0.0, 0.0, burn), np.where(s >= 1.0, 1.0, dodge))


def _pin_light(b: F, s: F) -> F:
    return np.where(s <= 0.5, np.minimum(b, 2.0 * s), np.maximum(b, 2.0 * s - 1.0))


def _divide(b: F, s: F) -> F:
    with np.errstate(divide="ignore", invalid="ignore"):  # (s = 0 is not taken from q)
        q = np.minimum(1.0, b / s)
    return np.where(s <= 0.0, np.where(b <= 0.0, 0.0, 1.0), q)


#: the separable modes: ``B(backdrop, source)`` on straight colour 0..1
SEPARABLE: dict[str, _Separable] = {
    "multiply": lambda b, s: b * s,
    "screen": _screen,
    "overlay": lambda b, s: _hard_light(s, b),
    "darken": np.minimum,
    "lighten": np.maximum,
    "color_dodge": _color_dodge,
    "color_burn": _color_burn,
    "hard_light": _hard_light,
    "soft_light": _soft_light,
    "difference": lambda b, s: np.abs(b - s),
    "exclusion": lambda b, s: b + s - 2.0 * b * s,
    "linear_dodge": lambda b, s: np.minimum(1.0, b + s),
    "linear_burn": lambda b, s: np.maximum(0.0, b + s - 1.0),
    "linear_light": lambda b, s: np.clip(b + 2.0 * s - 1.0, 0.0, 1.0),
    "vivid_light": _vivid_light,
    "pin_light": _pin_light,
    "subtract": lambda b, s: np.maximum(0.0, b - s),
    "divide": _divide,
}

def _lum(c: F) -> F:
    return 0.3 * c[..., 0:1] + 0.59 * c[..., 1:2] + 0.11 * c[..., 2:3]


def _clip_colour(c: F) -> F:
    lum = _lum(c)
    lo, hi = c.min(axis=-1, keepdims=True), c.max(axis=-1, keepdims=True)
    # (where lo < 0, lum - lo > 0: the luminosity of a colour is in 0..1; where hi > 1, hi - lum > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(lo < 0.0, lum + (c - lum) * lum / (lum - lo), c)
        c = np.where(hi > 1.0, lum + (c - lum) * (1.0 - lum) / (hi - lum), c)
    return c


def _set_lum(c: F, lum: F) -> F:
    return _clip_colour(c + (lum - _lum(c)))


def _sat(c: F) -> F:
    return c.max(axis=-1, keepdims=True) - c.min(axis=-1, keepdims=True)


def _set_sat(c: F, sat: F) -> F:
    # a grey ``c`` (max = min) gives 0 on every channel, as W3C's SetSat: ``c - lo`` is 0 there
    lo, hi = c.min(axis=-1, keepdims=True), c.max(axis=-1, keepdims=True)
    return (c - lo) * sat / np.maximum(hi - lo, 1e-12)


#: the non-separable modes: ``B(backdrop, source)`` on whole straight RGB colours (W3C's
#: SetLum / SetSat; ``darker_color`` / ``lighter_color`` keep the colour of lower / higher
#: luminosity, as Photoshop does)
NON_SEPARABLE: dict[str, _Separable] = {
    "hue": lambda b, s: _set_lum(_set_sat(s, _sat(b)), _lum(b)),
    "saturation": lambda b, s: _set_lum(_set_sat(b, _sat(s)), _lum(b)),
    "color": lambda b, s: _set_lum(s, _lum(b)),
    "luminosity": lambda b, s: _set_lum(b, _lum(s)),
    "darker_color": lambda b, s: np.where(_lum(s) < _lum(b), s, b),
    "lighter_color": lambda b, s: np.where(_lum(s) > _lum(b), s, b),
}

#: every mode a part can composite with (``normal`` is source-over; ``additive`` is "plus")
BLEND_MODES: tuple[str, ...] = ("normal", "additive", *SEPARABLE, *NON_SEPARABLE)


def _straight(rgb: F, a: F) -> F:
    # (where a is 0 any value does: each use of a straight colour is multiplied by its alpha)
    return np.minimum(rgb / np.maximum(a, 1e-12), 1.0)


def blend_into(region: np.ndarray, layer: np.ndarray, mode: str, *, atop: bool = False) -> None:
    """Composite the premultiplied uint8 ``layer`` onto ``region`` (same shape) with ``mode``,
    in place (`BLEND_MODES` but ``normal``, which `sakuga_render.raster.over` draws).

    ``atop`` composites a clipped layer onto its clipping base: only where the base is, the
    base's alpha kept (``co = cb * (1 - as) + as * ab * B(Cb, Cs)``, ``ao = ab``; any mode,
    ``normal`` included)."""
    dst = region.astype(np.float32) * np.float32(1 / 255)
    src = layer.astype(np.float32) * np.float32(1 / 255)
    d_rgb, d_a = dst[..., :3], dst[..., 3:]
    s_rgb, s_a = src[..., :3], src[..., 3:]
    if atop:
        formula = (lambda b, s: s) if mode == "normal" else \
            SEPARABLE["linear_dodge"] if mode == "additive" else \
            SEPARABLE.get(mode) or NON_SEPARABLE[mode]
        mixed = formula(_straight(d_rgb, d_a), _straight(s_rgb, s_a))
        rgb, a = d_rgb * (1.0 - s_a) + s_a * d_a * mixed, d_a
    elif mode == "additive":  # (ONE, ONE) on colour and alpha (GL) / Plus (Skia, svg:plus)
        rgb, a = s_rgb + d_rgb, s_a + d_a
    elif mode in SEPARABLE or mode in NON_SEPARABLE:
        formula = SEPARABLE.get(mode) or NON_SEPARABLE[mode]
        mixed = formula(_straight(d_rgb, d_a), _straight(s_rgb, s_a))
        rgb = s_rgb * (1.0 - d_a) + d_rgb * (1.0 - s_a) + s_a * d_a * mixed
        a = s_a + d_a * (1.0 - s_a)
    else:
        raise ValueError(f"unknown blend mode {mode!r}")
    a = np.minimum(a, 1.0)  # (additive's sum; colour and alpha are never below 0)
    region[..., :3] = np.rint(np.minimum(rgb, a) * 255.0)  # premultiplied: colour <= alpha
    region[..., 3:] = np.rint(a * 255.0)
