"""Textured triangles (Spine meshes) into one composited layer.

A mesh part (`sakuga_render.pose.MeshPose`) is drawn as one layer over the
bounding box of its canvas points, then composited once like any part (tint,
opacity, blend mode), so the mesh's own edges blend with the canvas exactly
once. The rule, per pixel:

* **samples**: each pixel is sampled at 4 x 4 points; a sample is inside a
  triangle (whatever its winding: a mirrored or folded triangle is turned
  round first) when its three edge functions are > 0, or = 0 on an edge the
  triangle owns. An edge's function is evaluated from its endpoints in one
  order whichever triangle it belongs to, so the two triangles sharing an
  edge see exactly opposite values and exactly one of them owns it: side by
  side triangles share no sample and leave none out (no crack, no doubly
  blended seam); only the mesh's outline is anti-aliased;
* **colour**: every triangle with a sample in the pixel has its colour there:
  the pixel centre mapped through its affine map (canvas -> drawing pixels)
  and sampled bilinearly from the premultiplied source. Neighbouring
  triangles' maps agree on their shared edge, so the texture is continuous
  across it;
* **compositing**: at each sample the triangles holding it are composited in
  draw order, a later one over the earlier ones (premultiplied "over"), as
  the runtimes draw them: where a mesh folds over itself, the part of it
  underneath shows through the transparent texels of the part on top. The
  pixel is the mean of its 16 samples (none inside: transparent);
* premultiplied colour is the layer, as Pillow's ``RGBa``.

Pixel centres are at ``+0.5`` in canvas and source coordinates, as in
Pillow's affine transform used for plain parts.

How it is computed (the cost follows the mesh's pixels and edges, not its
samples): along each row of samples a triangle holds one run of samples,
whose ends are found from its edge functions (evaluated exactly as the rule
states); a pixel wholly inside a triangle's runs is one (pixel, triangle)
pair holding all 16 samples, the pixels a run ends in are pairs with a
16-bit mask of their samples. A pixel of one pair, or of pairs whose masks
do not meet, is the sum of its pairs' colours times their share of samples;
only the pixels where masks meet (a fold) are composited sample by sample.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from PIL import Image

from .pose import PartPose

#: Samples per pixel side for coverage.
SUPERSAMPLE = 4
#: The sample mask of a whole pixel.
_ALL = (1 << SUPERSAMPLE ** 2) - 1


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


def mesh_layers(meshes: Sequence[tuple[PartPose, Image.Image, np.ndarray]],
                size: tuple[int, int]) -> list[tuple[np.ndarray, tuple[int, int]] | None]:
    """The premultiplied ``RGBa`` layer and canvas top-left of each ``(part, image,
    to_drawing)`` (a frame's meshes; None where a mesh covers no pixel), computed together:
    each mesh in its own box, their triangles in one pass. ``to_drawing`` maps source pixels
    to drawing pixels (a scale and a move, as `sakuga_render.raster.Source` has it)."""
    out: list[tuple[np.ndarray, tuple[int, int]] | None] = [None] * len(meshes)
    drawn = []  # (index, box, uv, fd, corners, uv corners)
    for i, (part, _, to_drawing) in enumerate(meshes):
        mesh = part.mesh
        assert mesh is not None
        pts = np.asarray(mesh.points, dtype=np.float64)
        tris = np.asarray(mesh.triangles, dtype=np.int64).reshape(-1, 3)
        if len(tris) == 0 or not np.isfinite(pts).all():
            continue
        box = pixel_box(pts, size)
        if box is None:
            continue
        uv = np.asarray(mesh.source, dtype=np.float64)
        drawn.append((i, box, uv, np.linalg.inv(to_drawing), np.take(pts, tris, axis=0),
                      np.take(uv, tris, axis=0)))
    batch: list = []  # at most _BATCH_PIXELS of boxes at once (a mesh alone may be more)
    for d in drawn:
        x0, y0, x1, y1 = d[1]
        area = (x1 - x0) * (y1 - y0)
        if batch and sum((b[1][2] - b[1][0]) * (b[1][3] - b[1][1]) for b in batch) + area \
                > _BATCH_PIXELS:
            _draw_batch(batch, meshes, out)
            batch = []
        batch.append(d)
    if batch:
        _draw_batch(batch, meshes, out)
    return out


#: The most box pixels `mesh_layers` draws in one pass (64 MiB of layers)
_BATCH_PIXELS = 1 << 24


def _draw_batch(drawn: list, meshes: Sequence[tuple[PartPose, Image.Image, np.ndarray]],
                out: list) -> None:
    """`mesh_layers` of the meshes ``drawn`` (index, box, uv, drawing -> source, corners,
    uv corners) into ``out``."""
    n_tri = np.array([len(d[4]) for d in drawn])
    boxes = np.array([d[1] for d in drawn], dtype=np.int64)  # (meshes, 4)
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    offsets = np.cumsum(areas) - areas
    mesh_of = np.repeat(np.arange(len(drawn)), n_tri)  # each triangle's mesh
    corners = np.concatenate([d[4] for d in drawn])  # (n, 3, 2)
    pairs = _pairs(corners, np.take(boxes, mesh_of, axis=0), np.take(offsets, mesh_of))
    if pairs is None:
        return
    # every triangle's affine map canvas -> source px (drawing px through to_drawing)
    ones = np.ones((len(corners), 1, 3))
    dst = np.concatenate([corners.transpose(0, 2, 1), ones], axis=1)
    src = np.concatenate([np.concatenate([d[5] for d in drawn]).transpose(0, 2, 1), ones],
                         axis=1)
    flat = np.abs(np.linalg.det(dst)) < 1e-12  # degenerate: holds no sample, any map
    dst[flat] = np.eye(3)
    m = np.take(np.array([d[3] for d in drawn]), mesh_of, axis=0) @ src @ np.linalg.inv(dst)
    # along a row of pixels the map is linear in the pixel's index in the layers:
    # u = a * index + k, with the row's own k
    row_tri, row_y = pairs.rows
    mt = np.take(m, row_tri, axis=0)
    row_mesh = np.take(mesh_of, row_tri)
    row_box = np.take(boxes, row_mesh, axis=0)
    base = np.take(offsets, row_mesh) + (row_y - row_box[:, 1]) * (row_box[:, 2] - row_box[:, 0]) \
        - row_box[:, 0] - 0.5  # index - base = the centre's canvas x
    cy = row_y + 0.5
    # the runs' pixels, each run's first pixel and steps along it (float32 is exact to far
    # under OpenCV's 1/32 texel there), then the other pairs' pixels; per mesh, in order
    n_run = int(pairs.run_len.sum())
    step, run_pix = _ramps(pairs.run_start, pairs.run_len)
    pair_mesh = np.take(mesh_of, pairs.tri)
    pair_order = np.argsort(pair_mesh, kind="stable")
    pix, prow = np.take(pairs.pix, pair_order), np.take(pairs.row, pair_order)
    rr = pairs.run_row
    coords = np.empty((2, n_run + len(pix)), dtype=np.float32)
    for axis in (0, 1):
        a = mt[:, axis, 0]
        k = mt[:, axis, 1] * cy + mt[:, axis, 2] - a * base - 0.5  # texel centres at + 0.5
        ra = np.take(a, rr)
        v = np.repeat(ra.astype(np.float32), pairs.run_len) * step
        v += np.repeat((ra * pairs.run_start + np.take(k, rr)).astype(np.float32),
                       pairs.run_len)
        coords[axis, :n_run] = v
        v2 = np.take(a, prow) * pix
        v2 += np.take(k, prow)
        coords[axis, n_run:] = v2
    run_at = np.searchsorted(run_pix, offsets)  # each mesh's share of the runs' pixels
    pair_at = np.searchsorted(np.take(pair_mesh, pair_order), np.arange(len(drawn)))
    ends = np.append(offsets + areas, 0)
    layers = np.zeros(int(ends[-2]), dtype=np.uint32)  # a pixel's four bytes as one value
    colour = np.empty((len(pix), 4), dtype=np.uint8)
    covers = []  # the meshes with a sample inside
    for j, (i, _, uv, fd, _, _) in enumerate(drawn):
        r0, r1 = run_at[j], run_at[j + 1] if j + 1 < len(drawn) else n_run
        p0, p1 = pair_at[j], pair_at[j + 1] if j + 1 < len(drawn) else len(pix)
        if r1 == r0 and p1 == p0:
            continue
        covers.append(j)
        # an outline pixel's centre may lie outside the mesh: sample the texture inside
        # the mesh's drawing box (coverage alone anti-aliases the outline, not the padding)
        lo = uv.min(axis=0) + 0.5
        hi = np.maximum(uv.max(axis=0) - 0.5, lo)
        corner = np.sort(fd[:2, :2] @ np.array([[lo[0], hi[0]], [lo[1], hi[1]]]) + fd[:2, 2:])
        n = (r1 - r0) + (p1 - p0)
        maps, mx, my = _texel_maps(n)
        for axis, dest in ((0, mx), (1, my)):
            dest[:r1 - r0] = coords[axis, r0:r1]
            dest[r1 - r0:] = coords[axis, n_run + p0:n_run + p1]
            np.maximum(dest, corner[axis, 0] - 0.5, out=dest)
            np.minimum(dest, corner[axis, 1] - 0.5, out=dest)
        texels = _bilinear(_texels(meshes[i][1]), maps)[:n]
        layers[run_pix[r0:r1]] = texels[:r1 - r0].view(np.uint32)[:, 0]
        colour[p0:p1] = texels[r1 - r0:]
    _composite(pix, np.take(pairs.tri, pair_order), np.take(pairs.bits, pair_order), colour,
               layers)
    for j in covers:
        i, (x0, y0, x1, y1) = drawn[j][:2]
        out[i] = layers[offsets[j]:offsets[j] + areas[j]].view(np.uint8).reshape(
            y1 - y0, x1 - x0, 4), (x0, y0)


def _ramps(start: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The steps ``0 .. length[i] - 1`` of every run one after another (float32) and the
    run's values ``start[i] + step`` (int64)."""
    step, which = _spans(np.zeros_like(length), length)
    return step.astype(np.float32), step + np.repeat(start, length)


def _composite(pix: np.ndarray, tri: np.ndarray, bits: np.ndarray, colour: np.ndarray,
               out: np.ndarray) -> None:
    """Write into ``out`` (pixels, their four bytes as one uint32 value) the pixels of
    (pixel, triangle) pairs ``pix``, ``tri`` with sample masks ``bits`` and premultiplied
    colours ``colour`` (``(pairs, 4)`` uint8): at each sample the triangles holding it
    composited in draw order (a later one over), the mean of the pixel's samples, rounded."""
    if not len(pix):
        return
    s2 = SUPERSAMPLE ** 2
    order = np.argsort(pix * (int(tri.max()) + 1) + tri)  # by pixel, then draw order
    p, b = np.take(pix, order), np.take(bits, order)
    new = np.concatenate([[True], p[1:] != p[:-1]])
    first = np.flatnonzero(new)
    alone = np.diff(np.append(first, len(p))) == 1
    whole = alone & (np.take(b, first) == _ALL)  # a whole pixel of one pair: its colour
    lone = np.compress(whole, first)
    out[np.take(p, lone)] = np.take(colour.view(np.uint32)[:, 0], np.take(order, lone))
    if whole.all():
        return
    c = np.take(colour, order, axis=0).astype(np.float32)
    held_n = np.bitwise_count(b)
    weight = (held_n.astype(np.float32) / s2)[:, None]
    # the pixels where two masks meet: per sample, each pair's colour times what the later
    # pairs holding that sample let through
    meet = np.bitwise_count(np.bitwise_or.reduceat(b, first)) < np.add.reduceat(
        held_n.astype(np.int64), first)
    group = np.cumsum(new) - 1
    fold = np.flatnonzero(np.take(meet, group))
    if len(fold):
        fg = np.take(group, fold)
        held = ((np.take(b, fold)[:, None] >> np.arange(s2)) & 1).astype(bool)  # (k, 16)
        opaque = np.take(c[:, 3], fold)[:, None] / np.float32(255.0)  # what it does not let through
        through = np.ones(held.shape, dtype=np.float32)
        for gap in range(1, int(np.diff(np.append(first, len(p))).max())):
            later = (fg[gap:] == fg[:-gap])[:, None] & held[gap:]
            through[:-gap] *= 1 - later * opaque[gap:]
        weight[fold] = ((held * through).sum(axis=1, dtype=np.float32) / s2)[:, None]
    rest = np.compress(~whole, first)  # the groups' sums: differences of running sums
    total = np.zeros((len(p) + 1, 4))
    np.cumsum(c * weight, axis=0, dtype=np.float64, out=total[1:])
    stop = np.compress(~whole, np.append(first[1:], len(p)))
    out[np.take(p, rest)] = _bytes((np.take(total, stop, axis=0)
                                    - np.take(total, rest, axis=0)).astype(np.float32))


def _bytes(value: np.ndarray) -> np.ndarray:
    """``(n, 4)`` float32 values 0..255 as whole bytes, each pixel's four as one uint32."""
    return np.rint(value, out=value).astype(np.uint8).view(np.uint32)[:, 0]


class Pairs(NamedTuple):
    """A mesh's samples in a box as (pixel, triangle) pairs (`_pairs`). Pixels are flat
    indices in the box (row-major); a pair's mask holds its samples inside (bit ``s i +
    j``: sample row ``i``, column ``j``, s = `SUPERSAMPLE`); ``row``: the (triangle, pixel
    row) it comes from, an index into ``rows``."""

    #: whole pixels no other pair touches, as runs along a row: first pixel, count, row
    run_start: np.ndarray
    run_len: np.ndarray
    run_row: np.ndarray
    #: the other pairs: pixel, triangle, mask, row
    pix: np.ndarray
    tri: np.ndarray
    bits: np.ndarray
    row: np.ndarray
    #: every (triangle, pixel row): its triangle and canvas pixel row
    rows: tuple[np.ndarray, np.ndarray]


def _pairs(corners: np.ndarray, box: tuple[int, int, int, int] | np.ndarray,
           offset: np.ndarray | None = None) -> Pairs | None:
    """The (pixel, triangle) pairs of triangles ``corners`` (``(n, 3, 2)`` canvas px) in
    ``box`` (canvas px ``x0, y0, x1, y1``; or each triangle's, ``(n, 4)``, its pixels
    numbered from its ``offset``) with a sample inside (None: no pair).

    A pixel wholly inside a triangle's runs of samples holds all 16 samples, found from
    the runs' ends alone; along a pixel row such pixels form one run, kept as a run when
    no other pair touches its pixels (the inside of a mesh whose triangles lie side by
    side). Only the pixels a run of samples ends in are sampled."""
    boxes = np.broadcast_to(np.asarray(box, dtype=np.int64), (len(corners), 4))
    s = SUPERSAMPLE
    spans = _sample_spans(corners, boxes)
    if spans is None:
        return None
    tri, row, lo, hi = spans
    x0, y0, x1 = (np.take(boxes[:, c], tri) for c in range(3))
    w = x1 - x0
    lo, hi = lo - s * x0, hi - s * x0  # (s, rows): sample columns of the box
    base = (row - y0) * w
    if offset is not None:
        base += np.take(offset, tri)
    # the pixels whose samples are all inside: columns [f0, f1) of the row
    f0 = -(-lo.max(axis=0) // s)
    f1 = hi.min(axis=0) // s
    full = f1 > f0
    # the pixels with a sample inside: columns [t0, t1) (their hull)
    some = lo < hi
    t0 = np.minimum(np.min(lo // s, axis=0, where=some, initial=np.iinfo(np.int64).max), w)
    t1 = np.max((hi - 1) // s + 1, axis=0, where=some, initial=0)
    f0, f1 = np.where(full, f0, t1), np.where(full, f1, t1)
    # the partly covered pixels: [t0, f0) and [f1, t1)
    m = len(tri)
    pix, which = _spans(np.concatenate([base + t0, base + f1]),
                        np.concatenate([base + f0, base + t1]))
    prow = which - np.where(which >= m, m, 0)
    col = (pix - np.take(base, prow)) * s
    # sample row i: its samples a .. b - 1 are bits s i + a .. s i + b - 1
    a = np.minimum(np.maximum(np.take(lo, prow, axis=1) - col, 0), s)
    b = np.minimum(np.maximum(np.take(hi, prow, axis=1) - col, a), s)
    shift = (s * np.arange(s))[:, None]
    bits = ((1 << (b + shift)) - (1 << (a + shift))).sum(axis=0)
    keep = np.flatnonzero(bits)
    pix, bits, prow = np.take(pix, keep), np.take(bits, keep), np.take(prow, keep)
    # the runs of whole pixels, in pixel order: touched where they overlap another run or
    # a partly covered pair lies in them (a run is the last one starting at or before it)
    runs = np.flatnonzero(full)
    start = np.take(base, runs) + np.take(f0, runs)
    stop = np.take(base, runs) + np.take(f1, runs)
    order = np.argsort(start, kind="stable")
    runs, start, stop = np.take(runs, order), np.take(start, order), np.take(stop, order)
    touched = np.zeros(len(runs), dtype=bool)
    if len(runs) > 1:
        reach = np.maximum.accumulate(stop)
        touched[1:] = start[1:] < reach[:-1]
        touched[:-1] |= stop[:-1] > start[1:]
    if len(pix) and len(runs):
        k = np.searchsorted(start, pix, side="right") - 1
        inside = np.flatnonzero(k >= 0)
        inside = np.compress(np.take(pix, inside) < np.take(stop, np.take(k, inside)), inside)
        touched[np.take(k, inside)] = True
    # a touched run's pixels join the pairs (whole)
    t_runs = np.flatnonzero(touched)
    tpix, twhich = _spans(np.take(start, t_runs), np.take(stop, t_runs))
    trow = np.take(np.take(runs, t_runs), twhich)
    pix = np.concatenate([tpix, pix])
    prow = np.concatenate([trow, prow])
    bits = np.concatenate([np.full(len(tpix), _ALL, dtype=np.int64), bits])
    clean = np.flatnonzero(~touched)
    if not len(pix) and not len(clean):
        return None
    c_start = np.take(start, clean)
    return Pairs(c_start, np.take(stop, clean) - c_start, np.take(runs, clean),
                 pix, np.take(tri, prow), bits, prow, (tri, row))


def _spans(starts: np.ndarray, stops: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The integers of the ranges ``[starts[i], stops[i])`` one after another (an empty
    range when ``stops[i] <= starts[i]``) and the range ``i`` each comes from."""
    n = np.maximum(stops - starts, 0)
    which = np.repeat(np.arange(len(n)), n)
    offsets = np.cumsum(n) - n
    return np.arange(int(n.sum())) + np.repeat(starts - offsets, n), which


def edge_functions(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray, np.ndarray]:
    """The rule's three edge functions of every triangle ``corners`` (``(n, 3, 2)``):
    ``(p, q, ax, ay, owned)``, each ``(3, n)``, so that a point ``(x, y)`` is inside edge
    ``e`` when ``p (y - ay) - q (x - ax)`` is > 0, or = 0 and ``owned``.

    Each edge is taken from its endpoint that sorts first (x, then y) whichever triangle
    it belongs to, and the triangle's winding only flips the sign, so the two triangles
    of a shared edge compute exactly opposite values and exactly one owns it (the one
    whose edge, counter-clockwise in y-down canvas pixels, runs down, or right when
    level)."""
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    sign = np.where(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] >= 0, 1.0, -1.0)
    a = corners.transpose(1, 2, 0)  # (3, 2, n): edge e runs from corner e to corner e + 1
    b = np.roll(a, -1, axis=0)
    swap = (b[:, 0] < a[:, 0]) | ((b[:, 0] == a[:, 0]) & (b[:, 1] < a[:, 1]))
    start = np.where(swap[:, None], b, a)
    end = np.where(swap[:, None], a, b)
    g = np.where(swap, -sign, sign)
    p, q = g * (end[:, 0] - start[:, 0]), g * (end[:, 1] - start[:, 1])
    owned = (q > 0) | ((q == 0) & (p > 0))
    return p, q, start[:, 0], start[:, 1], owned


def _sample_spans(corners: np.ndarray, boxes: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Each triangle's samples, row by row: for every (triangle, pixel row) its triangle,
    its pixel row and per sample row (``(SUPERSAMPLE, rows)``) the first and after-last
    sample column (canvas samples: column ``j`` at x ``(j + 0.5) / SUPERSAMPLE``) inside
    the triangle (`edge_functions`), in draw order. Degenerate triangles (no sample
    inside) and those outside their box (``boxes``: each one's ``x0, y0, x1, y1``) have
    no rows.

    Along a row of samples an edge function is linear: where it crosses 0 bounds the
    samples inside it. Its float crossing is exact to far better than 1e-9 sample, so it
    decides every sample but one that lies within that of the crossing: that one sample
    is decided by evaluating the edge function there, exactly as the rule states."""
    x0, y0, x1, y1 = boxes.T
    s = SUPERSAMPLE
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    lo_xy, hi_xy = np.floor(corners.min(axis=1)), np.ceil(corners.max(axis=1))
    tx0 = np.minimum(np.maximum(lo_xy[:, 0], x0), x1).astype(np.int64)
    ty0 = np.minimum(np.maximum(lo_xy[:, 1], y0), y1).astype(np.int64)
    tx1 = np.minimum(np.maximum(hi_xy[:, 0], x0), x1).astype(np.int64)
    ty1 = np.minimum(np.maximum(hi_xy[:, 1], y0), y1).astype(np.int64)
    ids = np.flatnonzero((area >= 1e-12) & (tx1 > tx0) & (ty1 > ty0))
    if not len(ids):
        return None
    row, which = _spans(ty0[ids], ty1[ids])
    tri = np.take(ids, which)
    gy0 = (row * s + 0.5) / s  # (m,): the first sample row; sample row i at gy0 + i / s
    p, q, ax, ay, owned = (np.take(v, which, axis=1)  # (3, m)
                           for v in edge_functions(np.take(corners, ids, axis=0)))
    first = (np.take(tx0, tri) * s).astype(np.float64)
    end = (np.take(tx1, tri) * s).astype(np.float64)
    step = np.arange(s)[:, None]  # (s, 1)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        slope = p / q  # where the function is 0 moves by p / q px a sample row, p / q samples
        cross0 = slope * (gy0 - ay)  # x - ax where it is 0 on the first sample row
        est = np.empty((3, s, len(tri)))  # (3, s, m) columns (C order: reduced over edges)
        np.add(((ax + cross0) * s - 0.5)[:, None], slope[:, None] * step, out=est)
        tol = (1e-9 * s) * (1.0 + np.abs(ax) + np.abs(cross0) + np.abs(slope))
        near = np.rint(est)
        unsure = ~(np.abs(est - near) > tol[:, None])
    # q > 0: samples j < est inside, q < 0: j > est; either way the bound is floor + 1
    bound = np.floor(est) + 1.0
    level = q == 0  # all or none
    unsure &= ~level[:, None]
    fix = np.nonzero(unsure)
    if len(fix[0]):  # decided by the rule itself
        e, i, r = fix
        j = near[fix]
        v = p[e, r] * (gy0[r] + i / s - ay[e, r]) - q[e, r] * ((j + 0.5) / s - ax[e, r])
        inside = (v > 0) | ((v == 0) & owned[e, r])
        bound[fix] = np.where(inside == (q[e, r] > 0), j + 1.0, j)
    if level.any():
        e, r = np.nonzero(level)
        cst = p[e, r][:, None] * (gy0[r][:, None] + step.T / s - ay[e, r][:, None])
        bound[e, :, r] = np.where((cst > 0) | ((cst == 0) & owned[e, r][:, None]),
                                  -np.inf, np.inf)
    upper = np.broadcast_to((q > 0)[:, None], bound.shape)  # inside up to the bound (else: from it)
    lo = np.max(bound, axis=0, where=~upper, initial=-np.inf)
    hi = np.min(bound, axis=0, where=upper, initial=np.inf)
    lo = np.minimum(np.maximum(lo, first), end).astype(np.int64)
    hi = np.minimum(np.maximum(hi, first), end).astype(np.int64)
    return tri, row, lo, hi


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
    """``image`` as a uint8 array, converted once per image (a mesh is drawn every frame)."""
    hit = _TEXELS.get(id(image))
    if hit is not None and hit[0]() is image:
        return hit[1]
    arr = np.asarray(image, dtype=np.uint8)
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
    """Bilinear samples (``(points, 4)`` uint8, rounded) of an ``(h, w, 4)`` uint8 array at
    the points ``maps`` (``(2, rows, cols)`` x and y, texel centre ``i`` at ``i``);
    outside: clamped to the edge texels (OpenCV's ``remap``, which places a point to 1/32
    texel)."""
    import cv2

    out = cv2.remap(texels, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, texels.shape[2])


#: Points per row of a `_bilinear` map.
_MAP_ROW = 4096
