"""Textured triangles (Spine meshes) into one composited layer.

A mesh part (`sakuga_render.pose.MeshPose`) is drawn as one layer over the
bounding box of its canvas points, then composited once like any part (tint,
opacity, blend mode), so the mesh's own edges blend with the canvas exactly
once:

* **coverage**: each pixel is sampled at 4 x 4 points; a sample belongs to the
  last triangle (in draw order) that contains it, and the pixel's coverage is
  the fraction of its samples inside the mesh. Neighbouring triangles share
  their edge's samples (each sample counts once), so a mesh's inner edges
  have full coverage: no cracks and no doubly blended seams; only the mesh's
  outline is anti-aliased;
* **colour**: the pixel centre is mapped through the affine map (canvas ->
  drawing pixels) of the triangle that owns most of its samples and sampled
  bilinearly from the premultiplied source. Neighbouring triangles' maps agree
  on their shared edge, so the texture is continuous across it;
* premultiplied colour times coverage is the layer, as Pillow's ``RGBa``.

Pixel centres are at ``+0.5`` in canvas and source coordinates, as in
Pillow's affine transform used for plain parts.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from PIL import Image

from .pose import PartPose

#: Samples per pixel side for coverage.
SUPERSAMPLE = 4


def mesh_layer(part: PartPose, image: Image.Image, to_drawing: np.ndarray,
               size: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]] | None:
    """The premultiplied ``RGBa`` layer of a mesh part and its top-left on the canvas
    (None: it covers no pixel). ``to_drawing`` maps source pixels to drawing pixels."""
    mesh = part.mesh
    assert mesh is not None
    pts = np.asarray(mesh.points, dtype=np.float64)
    uv = np.asarray(mesh.source, dtype=np.float64)
    tris = np.asarray(mesh.triangles, dtype=np.int64)
    if len(tris) == 0 or not np.isfinite(pts).all():
        return None
    width, height = size
    x0 = max(0, math.floor(pts[:, 0].min()))
    y0 = max(0, math.floor(pts[:, 1].min()))
    x1 = min(width, math.ceil(pts[:, 0].max()))
    y1 = min(height, math.ceil(pts[:, 1].max()))
    if x1 <= x0 or y1 <= y0:
        return None
    w, h = x1 - x0, y1 - y0
    s = SUPERSAMPLE
    owner = np.full((h * s, w * s), -1, dtype=np.int32)
    sub = (np.arange(s) + 0.5) / s
    # every triangle's affine map canvas -> drawing px (degenerate ones: none, not drawn)
    corners = pts[tris]  # (n, 3, 2)
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    areas = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    valid = np.abs(areas) >= 1e-12
    ones = np.ones((len(tris), 1, 3))
    dst = np.concatenate([corners.transpose(0, 2, 1), ones], axis=1)
    src = np.concatenate([uv[tris].transpose(0, 2, 1), ones], axis=1)
    dst[~valid] = np.eye(3)
    inverse = (src @ np.linalg.inv(dst))[:, :2]
    for k, (i, j, m) in enumerate(tris):
        if not valid[k]:
            continue
        p0, p1, p2 = pts[i], pts[j], pts[m]
        area = areas[k]
        tx0 = max(x0, math.floor(min(p0[0], p1[0], p2[0])))
        ty0 = max(y0, math.floor(min(p0[1], p1[1], p2[1])))
        tx1 = min(x1, math.ceil(max(p0[0], p1[0], p2[0])))
        ty1 = min(y1, math.ceil(max(p0[1], p1[1], p2[1])))
        if tx1 <= tx0 or ty1 <= ty0:
            continue
        gx = (np.arange(tx0, tx1)[:, None] + sub[None, :]).ravel()[None, :]
        gy = (np.arange(ty0, ty1)[:, None] + sub[None, :]).ravel()[:, None]
        sign = 1.0 if area > 0 else -1.0
        # a sample on a shared edge is inside both triangles; the later one takes it, so
        # every sample counts once
        inside = ((_edge(p0, p1, gx, gy, sign) >= 0) & (_edge(p1, p2, gx, gy, sign) >= 0)
                  & (_edge(p2, p0, gx, gy, sign) >= 0))
        view = owner[(ty0 - y0) * s:(ty1 - y0) * s, (tx0 - x0) * s:(tx1 - x0) * s]
        view[inside] = k
    grid = owner.reshape(h, s, w, s)
    # a pixel whose samples all have one owner (most of them): that triangle, full or no
    # coverage; the others count their samples
    lo_id, hi_id = _block_min_max(owner, h, w, s)
    tri_of = hi_id.copy()
    counts = np.where(hi_id >= 0, s * s, 0).astype(np.int32)
    my, mx = np.nonzero(lo_id != hi_id)
    if len(my):
        rows = grid.transpose(0, 2, 1, 3)[my, mx].reshape(len(my), -1)
        counts[my, mx] = (rows >= 0).sum(axis=1)
        tri_of[my, mx] = _mode_of_rows(rows)  # the triangle owning most samples
    if not counts.any():
        return None
    coverage = counts / float(s * s)
    yy, xx = np.nonzero(tri_of >= 0)
    t = tri_of[yy, xx]
    cx, cy = xx + x0 + 0.5, yy + y0 + 0.5
    inv = inverse[t]
    dx = inv[:, 0, 0] * cx + inv[:, 0, 1] * cy + inv[:, 0, 2]
    dy = inv[:, 1, 0] * cx + inv[:, 1, 1] * cy + inv[:, 1, 2]
    # an outline pixel's centre may lie outside the mesh: sample the texture inside the
    # mesh's drawing box (coverage alone anti-aliases the outline, not the padding too)
    lo, hi = uv.min(axis=0) + 0.5, uv.max(axis=0) - 0.5
    dx = np.clip(dx, lo[0], max(lo[0], hi[0]))
    dy = np.clip(dy, lo[1], max(lo[1], hi[1]))
    from_drawing = np.linalg.inv(to_drawing)
    sx = (from_drawing[0, 0] * dx + from_drawing[0, 1] * dy + from_drawing[0, 2]).astype(np.float32)
    sy = (from_drawing[1, 0] * dx + from_drawing[1, 1] * dy + from_drawing[1, 2]).astype(np.float32)
    texels = _texels(image)
    colour = _bilinear(texels, sx, sy) * coverage[yy, xx, None].astype(np.float32)
    out = np.zeros((h, w, 4), dtype=np.float32)
    out[yy, xx] = colour
    return np.clip(np.rint(out), 0, 255).astype(np.uint8), (x0, y0)


def _edge(a, b, gx: np.ndarray, gy: np.ndarray, sign: float) -> np.ndarray:
    """Signed distance-like edge function of segment a -> b (>= 0: inside a CCW triangle),
    over the grid of sample columns ``gx`` (a row) and rows ``gy`` (a column)."""
    return (sign * (b[0] - a[0])) * (gy - a[1]) - (sign * (b[1] - a[1])) * (gx - a[0])


def clip_layer(layer: np.ndarray, at: tuple[int, int], polygon: np.ndarray) -> np.ndarray:
    """A premultiplied layer (top-left ``at`` on the canvas) times the coverage of a polygon
    (canvas px; even-odd fill), sampled 4 x 4 per pixel (a Spine clipping attachment)."""
    s = SUPERSAMPLE
    h, w = layer.shape[:2]
    mask = Image.new("L", (w * s, h * s), 0)
    pts = (np.asarray(polygon, dtype=np.float64) - np.asarray(at)) * s
    if len(pts) >= 3 and np.isfinite(pts).all():
        from PIL import ImageDraw
        # Pillow fills pixel (i, j) when its centre (i + 0.5, j + 0.5) is inside
        ImageDraw.Draw(mask).polygon([(float(x) - 0.5, float(y) - 0.5) for x, y in pts],
                                     fill=255)
    coverage = np.asarray(mask, dtype=np.float32).reshape(h, s, w, s).mean(axis=(1, 3)) / 255.0
    arr = layer.astype(np.float32) * coverage[..., None]
    return np.clip(np.rint(arr), 0, 255).astype(np.uint8)


def dark_tint(layer: np.ndarray, part: PartPose) -> tuple[np.ndarray, PartPose]:
    """Two-colour tint of a premultiplied layer: colour ``c * light + (a - c) * dark`` (the
    runtimes' tint-black: straight colour ``C light + (1 - C) dark``); returns the layer and
    the part with its light tint taken out (only opacity left to apply)."""
    from dataclasses import replace

    arr = layer.astype(np.float32)
    a = arr[..., 3:4]
    light = np.asarray(part.tint, dtype=np.float32)
    dark = np.asarray(part.dark, dtype=np.float32)
    arr[..., :3] = arr[..., :3] * light + (a - arr[..., :3]) * dark
    return np.clip(np.rint(arr), 0, 255).astype(np.uint8), replace(part, tint=(1.0, 1.0, 1.0))


def _block_min_max(owner: np.ndarray, h: int, w: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest value of each ``s x s`` block of ``owner`` (``(h s, w s)``)."""
    rows = owner.reshape(h, s, w * s)
    lo, hi = rows.min(axis=1), rows.max(axis=1)  # over each block's rows first: contiguous
    out_lo, out_hi = lo[:, 0::s].copy(), hi[:, 0::s].copy()
    for k in range(1, s):
        np.minimum(out_lo, lo[:, k::s], out=out_lo)
        np.maximum(out_hi, hi[:, k::s], out=out_hi)
    return out_lo, out_hi


def _mode_of_rows(blocks: np.ndarray) -> np.ndarray:
    """Per row of an ``(n, samples)`` array, the most frequent non-negative value (ties: the
    larger)."""
    n = blocks.shape[-1]
    best = np.full(blocks.shape[:-1], -1, dtype=np.int32)
    best_count = np.zeros(blocks.shape[:-1], dtype=np.int32)
    for k in range(n):
        cand = blocks[..., k]
        count = (blocks == cand[..., None]).sum(axis=-1)
        better = (cand >= 0) & ((count > best_count) | ((count == best_count) & (cand > best)))
        best = np.where(better, cand, best)
        best_count = np.where(better, count, best_count)
    return best


_TEXELS: dict[int, tuple[weakref.ref, np.ndarray]] = {}


def _texels(image: Image.Image) -> np.ndarray:
    """``image`` as a float32 array, converted once per image (a mesh is drawn every frame)."""
    hit = _TEXELS.get(id(image))
    if hit is not None and hit[0]() is image:
        return hit[1]
    arr = np.asarray(image, dtype=np.float32)
    arr.flags.writeable = False
    if len(_TEXELS) > 256:
        _TEXELS.clear()
    _TEXELS[id(image)] = (weakref.ref(image), arr)
    return arr


def _bilinear(texels: np.ndarray, sx: np.ndarray, sy: np.ndarray) -> np.ndarray:
    """Bilinear samples (texel centres at +0.5) of an ``(h, w, 4)`` float32 array at the
    points ``(sx, sy)``; outside: clamped to the edge texels (OpenCV's ``remap``, which
    places the sample point to 1/32 texel)."""
    import cv2

    mx = np.ascontiguousarray((sx - 0.5).reshape(1, -1), dtype=np.float32)
    my = np.ascontiguousarray((sy - 0.5).reshape(1, -1), dtype=np.float32)
    out = cv2.remap(texels, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, texels.shape[2])
