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
  drawing pixels) of the triangle that owns most of its samples (ties: the
  later) and sampled
  bilinearly from the premultiplied source. Neighbouring triangles' maps agree
  on their shared edge, so the texture is continuous across it;
* premultiplied colour times coverage is the layer, as Pillow's ``RGBa``.

Pixel centres are at ``+0.5`` in canvas and source coordinates, as in
Pillow's affine transform used for plain parts.

How it is computed (the cost follows the mesh's edges, not its samples): along
each row of samples a triangle holds one run of samples, whose ends are found
from its edge functions (evaluated exactly as the rule states); a pixel whose
samples are all in one triangle's runs is that triangle's in one look-up, and
only the pixels a run ends in are sampled, as 16-bit masks.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from PIL import Image

from .pose import PartPose

#: Samples per pixel side for coverage.
SUPERSAMPLE = 4


def pixel_box(points: np.ndarray, size: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """The whole canvas pixels ``(x0, y0, x1, y1)`` (end exclusive) covering ``points``
    (``(n, 2+)`` canvas px) inside a ``size`` canvas; None when that is empty."""
    width, height = size
    x0 = max(0, math.floor(points[:, 0].min()))
    y0 = max(0, math.floor(points[:, 1].min()))
    x1 = min(width, math.ceil(points[:, 0].max()))
    y1 = min(height, math.ceil(points[:, 1].max()))
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


def mesh_layer(part: PartPose, image: Image.Image, to_drawing: np.ndarray,
               size: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]] | None:
    """The premultiplied ``RGBa`` layer of a mesh part and its top-left on the canvas
    (None: it covers no pixel). ``to_drawing`` maps source pixels to drawing pixels."""
    mesh = part.mesh
    assert mesh is not None
    pts = np.asarray(mesh.points, dtype=np.float64)
    uv = np.asarray(mesh.source, dtype=np.float64)
    tris = np.asarray(mesh.triangles, dtype=np.int64).reshape(-1, 3)
    if len(tris) == 0 or not np.isfinite(pts).all():
        return None
    box = pixel_box(pts, size)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    s = SUPERSAMPLE
    corners = pts[tris]  # (n, 3, 2)
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    areas = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    valid = np.abs(areas) >= 1e-12  # degenerate triangles: not drawn
    covered = _coverage(corners, areas, valid, (x0, y0, x1, y1))
    if covered is None:
        return None
    where, tri_of, counts = covered
    # every triangle's affine map canvas -> drawing px
    ones = np.ones((len(tris), 1, 3))
    dst = np.concatenate([corners.transpose(0, 2, 1), ones], axis=1)
    src = np.concatenate([uv[tris].transpose(0, 2, 1), ones], axis=1)
    dst[~valid] = np.eye(3)
    inverse = (src @ np.linalg.inv(dst))[:, :2]
    coef = np.take(np.ascontiguousarray(inverse.reshape(-1, 6).T), tri_of, axis=1)
    yy, xx = np.divmod(where, w)
    cx, cy = xx + x0 + 0.5, yy + y0 + 0.5
    dx, dy = coef[0] * cx, coef[3] * cx
    dx += coef[1] * cy
    dx += coef[2]
    dy += coef[4] * cy
    dy += coef[5]
    # an outline pixel's centre may lie outside the mesh: sample the texture inside the
    # mesh's drawing box (coverage alone anti-aliases the outline, not the padding too)
    lo, hi = uv.min(axis=0) + 0.5, uv.max(axis=0) - 0.5
    np.minimum(np.maximum(dx, lo[0], out=dx), max(lo[0], hi[0]), out=dx)
    np.minimum(np.maximum(dy, lo[1], out=dy), max(lo[1], hi[1]), out=dy)
    fd = np.linalg.inv(to_drawing)
    maps, mx, my = _texel_maps(len(where))
    mx[:] = fd[0, 0] * dx + fd[0, 1] * dy + fd[0, 2]  # float32 source pixels
    my[:] = fd[1, 0] * dx + fd[1, 1] * dy + fd[1, 2]
    mx -= 0.5  # texel centres at + 0.5
    my -= 0.5
    colour = _bilinear(_texels(image), maps)[:len(where)]
    colour *= (counts / float(s * s)).astype(np.float32)[:, None]
    out = np.zeros(h * w, dtype=np.uint32)  # a pixel's four bytes as one value
    # premultiplied colour <= 255 times coverage <= 1: whole values 0..255
    out[where] = np.rint(colour, out=colour).astype(np.uint8).view(np.uint32)[:, 0]
    return out.view(np.uint8).reshape(h, w, 4), (x0, y0)


def _coverage(corners: np.ndarray, areas: np.ndarray, valid: np.ndarray,
              box: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The pixels of ``box`` (canvas px ``x0, y0, x1, y1``) that the ``valid`` triangles
    ``corners`` (``(n, 3, 2)`` canvas px; ``areas``: twice their signed areas) cover:
    their flat indices in the box (row-major, ascending), the triangle owning most of each
    one's samples and how many of its samples are inside the mesh (None: no pixel).

    A pixel whose samples are all inside one triangle (and no later one's) is that
    triangle's, whole; only the pixels a triangle's edge crosses are sampled, each
    (triangle, pixel) as a 16-bit mask of its samples inside."""
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    s = SUPERSAMPLE
    spans = _sample_spans(corners, areas, valid, box)
    if spans is None:
        return None
    tri, row, lo, hi = spans
    lo, hi = lo - s * x0, hi - s * x0  # (s, rows): sample columns of the box
    base = (row - y0) * w
    # the pixels whose samples are all inside: columns [f0, f1) of the row
    f0 = -(-lo.max(axis=0) // s)
    f1 = hi.min(axis=0) // s
    full = f1 > f0
    # the pixels with a sample inside: columns [t0, t1) (their hull)
    some = lo < hi
    t0 = np.where(some, lo // s, w).min(axis=0)
    t1 = np.where(some, (hi - 1) // s + 1, 0).max(axis=0)
    owner = np.full(h * w, -1, dtype=np.int64)
    idx, which = _spans(base[full] + f0[full], base[full] + f1[full])
    np.maximum.at(owner, idx, tri[full][which])  # a later triangle takes a pixel it covers
    counts = np.where(owner >= 0, s * s, 0)
    # the partly covered pixels: the hull less the fully covered columns, as (pixel,
    # triangle) pairs; under a later triangle's whole pixel there is nothing to sample
    pix, which = _spans(np.concatenate([t0, np.where(full, f1, t1)]),
                        np.concatenate([np.where(full, f0, t1), t1]))
    prow = np.concatenate([np.arange(len(tri))] * 2)[which]
    pix += base[prow]
    pk = tri[prow]
    later = np.flatnonzero(pk > owner[pix])
    if len(later):
        pix, prow, pk = pix[later], prow[later], pk[later]
        col = (pix % w) * s
        bits = np.zeros(len(pix), dtype=np.int64)
        for i in range(s):  # sample row i: bits s i .. s i + s - 1
            a = np.clip(lo[i, prow] - col, 0, s)
            b = np.clip(hi[i, prow] - col, 0, s)
            bits |= _ROW_BITS[a, b] << (s * i)
        mixed, kept, n_kept = _last_wins(pix, pk, bits, len(corners))
        under = owner[mixed]
        n_under = np.where(under >= 0, s * s - np.bitwise_count(kept), 0)
        best = np.where(n_under > n_kept[1], under, np.where(n_kept[1] > 0, n_kept[0], -1))
        counts[mixed] = np.where(under >= 0, s * s, np.bitwise_count(kept))
        owner[mixed] = best  # the triangle owning most samples (ties: the later)
    where = np.flatnonzero(owner >= 0)
    if not len(where):
        return None
    return where, owner[where], counts[where]


def _last_wins(pix: np.ndarray, tri: np.ndarray, bits: np.ndarray, n_tri: int
               ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Sample masks ``bits`` of (pixel, triangle) pairs -> per pixel (ascending): the pixel,
    the samples any of its triangles holds and (the triangle owning most samples, how
    many; ties: the later) when a sample belongs to the last triangle holding it."""
    order = np.argsort(pix * (n_tri + 1) + tri)
    pix, tri, bits = pix[order], tri[order], bits[order]
    new = np.concatenate([[True], pix[1:] != pix[:-1]])
    first = np.flatnonzero(new)
    group = np.cumsum(new)
    taken = np.zeros_like(bits)  # the samples later triangles of the pixel hold
    gap = 1
    while gap < len(pix) and (same := group[gap:] == group[:-gap]).any():
        taken[:-gap] |= np.where(same, bits[gap:], 0)
        gap += 1
    own = np.bitwise_count(bits & ~taken).astype(np.int64)
    best = np.maximum.reduceat(own * (n_tri + 1) + tri, first)
    return pix[first], np.bitwise_or.reduceat(bits, first), (best % (n_tri + 1),
                                                              best // (n_tri + 1))


#: The sample bits ``a .. b - 1`` of one row of samples (none when ``b <= a``).
_ROW_BITS = np.array([[((1 << b) - 1) & ~((1 << a) - 1) for b in range(SUPERSAMPLE + 1)]
                      for a in range(SUPERSAMPLE + 1)], dtype=np.int64)


def _spans(starts: np.ndarray, stops: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The integers of the ranges ``[starts[i], stops[i])`` one after another (an empty
    range when ``stops[i] <= starts[i]``) and the range ``i`` each comes from."""
    n = np.maximum(stops - starts, 0)
    which = np.repeat(np.arange(len(n)), n)
    offsets = np.cumsum(n) - n
    return np.arange(int(n.sum())) + np.repeat(starts - offsets, n), which


def _sample_spans(corners: np.ndarray, areas: np.ndarray, valid: np.ndarray,
                  box: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Each triangle's samples, row by row: for every (triangle, pixel row) its triangle,
    its pixel row and per sample row (``(SUPERSAMPLE, rows)``) the first and after-last
    sample column (canvas
    samples: column ``j`` at x ``(j + 0.5) / SUPERSAMPLE``) inside the triangle, in
    draw order. A sample is inside when its three edge functions are >= 0 (on a shared
    edge: inside both), evaluated exactly as written; each edge's bound is estimated,
    then moved to the exact sample (the edge function is monotonic along a row).
    Degenerate triangles and those outside ``box`` have no rows."""
    x0, y0, x1, y1 = box
    s = SUPERSAMPLE
    tx0 = np.clip(np.floor(corners[:, :, 0].min(axis=1)), x0, x1).astype(np.int64)
    ty0 = np.clip(np.floor(corners[:, :, 1].min(axis=1)), y0, y1).astype(np.int64)
    tx1 = np.clip(np.ceil(corners[:, :, 0].max(axis=1)), x0, x1).astype(np.int64)
    ty1 = np.clip(np.ceil(corners[:, :, 1].max(axis=1)), y0, y1).astype(np.int64)
    ids = np.flatnonzero(valid & (tx1 > tx0) & (ty1 > ty0))
    if not len(ids):
        return None
    row, which = _spans(ty0[ids], ty1[ids])
    tri = ids[which]
    m = len(tri)
    gy = ((row * s + np.arange(s)[:, None]) + 0.5) / s  # (s, m): the sample rows
    c = corners[tri]  # (m, 3, 2)
    sign = np.where(areas[tri] > 0, 1.0, -1.0)
    # the three edges a -> b of every row's triangle, one after another: (3, s, m)
    ea, eb = c.transpose(1, 2, 0), np.roll(c, -1, axis=1).transpose(1, 2, 0)  # (3, 2, m)
    p = (sign * (eb[:, 0] - ea[:, 0]))[:, None]
    q = np.broadcast_to((sign * (eb[:, 1] - ea[:, 1]))[:, None], (3, s, m))
    cst = p * (gy - ea[:, 1][:, None])  # inside: cst - q * (x - a.x) >= 0 at x
    first = np.broadcast_to(tx0[tri] * s, (3, s, m))
    end = np.broadcast_to(tx1[tri] * s, (3, s, m))
    ax = np.broadcast_to(ea[:, 0][:, None], (3, s, m))
    bound = _edge_bounds(cst.ravel(), q.ravel(), ax.ravel(), first.ravel(),
                         end.ravel()).reshape(3, s, m)
    upper = q >= 0
    lo = np.where(upper, first, bound).max(axis=0)
    hi = np.where(upper, bound, end).min(axis=0)
    return tri, row, lo, hi


def _edge_bounds(cst: np.ndarray, q: np.ndarray, ax: np.ndarray, first: np.ndarray,
                 end: np.ndarray) -> np.ndarray:
    """Where the samples with ``cst - q * (x - ax) >= 0`` (x of sample column ``j``:
    ``(j + 0.5) / SUPERSAMPLE``) end along a row of samples ``first .. end - 1`` (``q >=
    0``: they run from the row's start; the after-last column) or begin (``q < 0``: they
    run to the row's end). The bound is estimated, then moved to the exact sample."""
    s = SUPERSAMPLE

    def inside(j: np.ndarray) -> np.ndarray:
        return cst - q * ((j + 0.5) / s - ax) >= 0

    down = q < 0
    step = np.where(down, -1, 1)  # towards the outside
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        est = (ax + cst / q) * s - 0.5
    est[q == 0] = np.where(cst[q == 0] >= 0, end[q == 0], first[q == 0] - 1)  # all or none
    est = np.nan_to_num(est, nan=0.0, posinf=1e18, neginf=-1e18)
    # the last inside sample (q >= 0) or the first (q < 0)
    j = np.where(down, np.clip(np.ceil(est), first, end),
                 np.clip(np.floor(est), first - 1, end - 1)).astype(np.int64)
    while True:  # out while the next sample is inside
        nxt = j + step
        move = (nxt >= first) & (nxt < end) & inside(nxt)
        if not move.any():
            break
        j[move] = nxt[move]
    while True:  # in while this sample is outside
        move = (j >= first) & (j < end) & ~inside(j)
        if not move.any():
            break
        j[move] -= step[move]
    return np.where(down, j, j + 1)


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


def _texel_maps(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A zeroed `_bilinear` map for ``n`` points (rows of at most `_MAP_ROW` points, under
    OpenCV's limit of 32767 a side) and its first ``n`` x and y values (views)."""
    rows, cols = -(-n // _MAP_ROW), min(n, _MAP_ROW)
    maps = np.zeros((2, rows, cols), dtype=np.float32)
    flat = maps.reshape(2, -1)
    return maps, flat[0, :n], flat[1, :n]


def _bilinear(texels: np.ndarray, maps: np.ndarray) -> np.ndarray:
    """Bilinear samples (``(points, 4)``) of an ``(h, w, 4)`` float32 array at the points
    ``maps`` (``(2, rows, cols)`` x and y, texel centre ``i`` at ``i``); outside: clamped
    to the edge texels (OpenCV's ``remap``, which places a point to 1/32 texel)."""
    import cv2

    out = cv2.remap(texels, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, texels.shape[2])


#: Points per row of a `_bilinear` map.
_MAP_ROW = 4096
