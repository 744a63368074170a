"""Spine mesh rasterisation (`sakuga_render.raster_mesh`) against the rule it states,
sampled point by point: each pixel has 4 x 4 samples, a sample is inside a triangle
whose three edge functions (each edge taken from its endpoint that sorts first, the
winding flipping only the sign) are > 0 there, or = 0 on an edge the triangle owns;
at each sample the triangles holding it are composited in draw order (a later one
over), and the pixel is the mean of its samples."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from sakuga_render.pose import MeshPose, PartPose
from sakuga_render.raster_mesh import _ALL, SUPERSAMPLE, _composite, _pairs, mesh_layers


def mesh_layer(part, image, to_drawing, size):
    """One mesh's layer and top-left (None: it covers no pixel)."""
    return mesh_layers([(part, image, to_drawing)], size)[0]


def _inside(corners: np.ndarray, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Which samples (``gx``, ``gy``) each triangle holds: ``(triangles, *samples)``, the
    rule evaluated plainly, one triangle and one edge at a time."""
    out = []
    for p0, p1, p2 in corners:
        e1, e2 = p1 - p0, p2 - p0
        area = e1[0] * e2[1] - e1[1] * e2[0]
        inside = np.full(np.broadcast(gx, gy).shape, abs(area) >= 1e-12)
        sign = 1.0 if area >= 0 else -1.0
        for a, b in ((p0, p1), (p1, p2), (p2, p0)):
            g = sign
            if (b[0], b[1]) < (a[0], a[1]):  # from the endpoint that sorts first
                a, b, g = b, a, -sign
            p, q = g * (b[0] - a[0]), g * (b[1] - a[1])
            f = p * (gy - a[1]) - q * (gx - a[0])
            owned = q > 0 or (q == 0 and p > 0)
            inside &= (f > 0) | ((f == 0) & owned)
        out.append(inside)
    return np.array(out)


def _sampled(corners: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """Per pixel of the box (row-major) and triangle, its samples inside as the 16-bit
    mask `_pairs` gives: ``(pixels, triangles)``."""
    x0, y0, x1, y1 = box
    s = SUPERSAMPLE
    gx = (np.arange(x0 * s, x1 * s) + 0.5) / s
    gy = ((np.arange(y0 * s, y1 * s) + 0.5) / s)[:, None]
    held = _inside(corners, gx, gy)  # (t, H s, W s)
    h, w = y1 - y0, x1 - x0
    blocks = held.reshape(len(corners), h, s, w, s).transpose(1, 3, 0, 2, 4)
    return (blocks.reshape(h * w, len(corners), s * s).astype(np.int64)
            << np.arange(s * s)).sum(axis=2)


def _mesh(rng: np.random.Generator, n: int, size: float, fold: bool):
    """A jittered grid mesh of ``n x n`` cells (``fold``: a few triangles moved over others,
    one degenerate and some vertices exactly on sample positions)."""
    g = np.linspace(0, size, n + 1)
    pts = np.array([[x, y] for y in g for x in g]) + 7.3
    pts += rng.uniform(-0.3, 0.3, pts.shape) * size / n
    pts[::5] = np.round(pts[::5] * 4) / 4 + 0.125  # on a sample
    tris = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i, (j + 1) * (n + 1) + i + 1
            tris += [[a, b, c], [b, d, c]]
    tris = np.array(tris)
    if fold:
        pts[len(pts) // 2] += size / n * 1.7  # folds the triangles around it over their neighbours
        tris = np.vstack([tris, [[0, 0, 1]]])  # degenerate
        rng.shuffle(tris)
    return pts, tris


def _all_pairs(corners, box):
    """`_pairs` as plain (pixel, triangle, mask) arrays, its runs of whole pixels too."""
    got = _pairs(corners, box)
    assert got is not None
    run_pix = np.concatenate([np.arange(a, a + n) for a, n in zip(got.run_start, got.run_len)]
                             + [np.zeros(0, dtype=np.int64)])
    run_tri = np.repeat(got.rows[0][got.run_row], got.run_len)
    return (np.concatenate([run_pix, got.pix]), np.concatenate([run_tri, got.tri]),
            np.concatenate([np.full(len(run_pix), _ALL), got.bits]))


CASES = [(1, 3, 40.0, False), (2, 6, 55.5, True), (3, 12, 30.0, True), (4, 2, 3.0, True)]


def _case(seed: int, n: int, size: float, fold: bool):
    """A `_mesh`'s random generator (after it), triangles' corners and box."""
    rng = np.random.default_rng(seed)
    pts, tris = _mesh(rng, n, size, fold)
    box = (int(np.floor(pts[:, 0].min())), int(np.floor(pts[:, 1].min())),
           int(np.ceil(pts[:, 0].max())), int(np.ceil(pts[:, 1].max())))
    return rng, pts[tris], box


@pytest.mark.parametrize("seed,n,size,fold", CASES)
def test_pairs_are_the_sampled_rule(seed, n, size, fold):
    _, corners, box = _case(seed, n, size, fold)
    pix, tri, bits = _all_pairs(corners, box)
    want = _sampled(corners, box)
    have = np.zeros_like(want)
    have[pix, tri] = bits
    np.testing.assert_array_equal(have, want)
    assert len(np.unique(pix * len(corners) + tri)) == len(pix)  # one pair per (pixel, triangle)
    stacked = np.bitwise_count(want).sum(axis=1)  # samples held, counted per triangle
    union = np.bitwise_count(np.bitwise_or.reduce(want, axis=1))
    if fold:  # some samples are held by a triangle over another
        assert (stacked > union).any()
    else:  # side by side triangles share no sample, and leave none inside the grid out
        np.testing.assert_array_equal(stacked, union)


def test_side_by_side_triangles_share_every_edge_sample_once():
    # a fan of triangles around a point on a sample, with edges through samples, either
    # winding: every sample inside the fan is held exactly once
    s = SUPERSAMPLE
    c = np.array([5 + 0.5 / s, 5 + 0.5 / s])
    ring = np.array([[1.125, 1.125], [9.125, 1.125], [9.125, 9.125], [5.125, 9.625],
                     [1.125, 9.125], [0.875, 5.125]])
    corners = np.array([[c, ring[i], ring[(i + 1) % len(ring)]] for i in range(len(ring))])
    corners[::2] = corners[::2, ::-1]  # mirrored: the other winding
    box = (0, 0, 10, 10)
    held = _sampled(corners, box)
    pix, tri, bits = _all_pairs(corners, box)
    have = np.zeros_like(held)
    have[pix, tri] = bits
    np.testing.assert_array_equal(have, held)
    s2 = s * s
    gx = (np.arange(0, 10 * s) + 0.5) / s
    gy = ((np.arange(0, 10 * s) + 0.5) / s)[:, None]
    per_sample = _inside(corners, gx, gy).sum(axis=0)
    hull = _inside(np.array([[ring[0], ring[1], ring[2]], [ring[0], ring[2], ring[3]],
                             [ring[0], ring[3], ring[4]], [ring[0], ring[4], ring[5]]]), gx, gy)
    assert per_sample.max() == 1  # no sample held twice (no doubly blended seam)
    assert (per_sample[hull.any(axis=0)] == 1).all()  # none left out (no crack)
    assert np.bitwise_count(held).sum() == per_sample.sum() <= 100 * s2


def _brute_composite(corners, box, colour_of) -> np.ndarray:
    """The rule's pixels, sample by sample: ``(h, w, 4)`` float."""
    x0, y0, x1, y1 = box
    s = SUPERSAMPLE
    gx = (np.arange(x0 * s, x1 * s) + 0.5) / s
    gy = ((np.arange(y0 * s, y1 * s) + 0.5) / s)[:, None]
    held = _inside(corners, gx, gy)
    h, w = y1 - y0, x1 - x0
    acc = np.zeros((h * s, w * s, 4))
    for k in range(len(corners)):  # draw order: each over the ones before
        c = colour_of[k][np.repeat(np.arange(h), s)][:, np.repeat(np.arange(w), s)]
        acc = np.where(held[k][..., None], c + (1 - c[..., 3:4] / 255.0) * acc, acc)
    return acc.reshape(h, s, w, s, 4).mean(axis=(1, 3))


@pytest.mark.parametrize("seed,n,size,fold", CASES)
def test_each_sample_composites_its_triangles_in_draw_order(seed, n, size, fold):
    rng, corners, box = _case(seed, n, size, fold)
    h, w = box[3] - box[1], box[2] - box[0]
    # every triangle's own colour per pixel (premultiplied, some transparent, some opaque)
    alpha = rng.choice([0.0, 40.0, 255.0], size=(len(corners), h, w, 1))
    colour_of = np.concatenate([rng.uniform(0, 1, (len(corners), h, w, 3)) * alpha, alpha],
                               axis=3)
    pix, tri, bits = _all_pairs(corners, box)
    colour_of = np.rint(colour_of)
    colour = colour_of[tri, pix // w, pix % w].astype(np.uint8)
    got = np.zeros(h * w, dtype=np.uint32)
    _composite(pix, tri, bits, colour, got)
    got = got.view(np.uint8).reshape(h, w, 4)
    want = _brute_composite(corners, box, colour_of)
    assert np.abs(got - want).max() <= 0.5 + 1e-3  # rounded to whole values
    if fold:  # a pair under one with transparent texels shows through it
        assert (np.bitwise_count(_sampled(corners, box)).sum(axis=1) > 16).any()


def test_a_folded_mesh_shows_what_is_under_its_transparent_texels():
    # a strip of two quads, the right one folded back over the left: its texels are
    # transparent, so the left quad's colour shows through the fold (as the runtimes
    # draw it), not a hole
    tex = Image.new("RGBa", (40, 20), (0, 0, 0, 0))
    tex.paste(Image.new("RGBa", (20, 20), (0, 0, 200, 255)), (0, 0))
    src = np.array([[0, 0], [20, 0], [40, 0], [0, 20], [20, 20], [40, 20]], dtype=float)
    pts = np.array([[10, 10], [50, 10], [20, 10], [10, 50], [50, 50], [20, 50]], dtype=float)
    tris = np.array([[0, 1, 3], [1, 4, 3], [1, 2, 4], [2, 5, 4]])
    part = PartPose("p", 0, np.eye(3), 1.0, mesh=MeshPose(src, pts, tris))
    drawn = mesh_layer(part, tex, np.eye(3), (64, 64))
    assert drawn is not None
    layer, at = drawn
    assert at == (10, 10)
    inner = layer[1:-1, 1:-1]
    assert (inner == (0, 0, 200, 255)).all()


def test_a_mesh_of_many_pixels_is_drawn():
    # over 32767 pixels: more points than one row of an OpenCV remap map may hold
    tex = Image.new("RGBa", (404, 304), (0, 0, 0, 0))
    tex.paste(Image.new("RGBa", (400, 300), (200, 100, 50, 255)), (2, 2))
    to_drawing = np.array([[1.0, 0, -2], [0, 1.0, -2], [0, 0, 1]])
    src = np.array([[0, 0], [400, 0], [0, 300], [400, 300]], dtype=float)
    pts = src * 0.9 + [20.25, 10.5]
    part = PartPose("p", 0, np.eye(3), 1.0,
                    mesh=MeshPose(src, pts, np.array([[0, 1, 2], [1, 3, 2]])))
    drawn = mesh_layer(part, tex, to_drawing, (420, 300))
    assert drawn is not None
    layer, at = drawn
    assert at == (20, 10) and layer.shape == (271, 361, 4)
    inner = layer[2:-2, 2:-2]
    assert (inner == (200, 100, 50, 255)).all()
    assert 0 < layer[0, 5, 3] < 255  # an anti-aliased outline


@pytest.mark.parametrize("batch", [1 << 24, 700])
def test_a_frames_meshes_drawn_together_are_each_drawn_alone(batch, monkeypatch):
    # mesh_layers (a frame's meshes in one pass, or in passes of at most `batch` box
    # pixels) gives each mesh's mesh_layer: one mesh folded, one off the canvas, one
    # partly off it, one degenerate
    import sakuga_render.raster_mesh as raster_mesh
    monkeypatch.setattr(raster_mesh, "_BATCH_PIXELS", batch)
    rng = np.random.default_rng(7)
    tex = Image.fromarray(rng.integers(0, 256, (30, 40, 4), dtype=np.uint8), "RGBA").convert("RGBa")
    items = []
    for k, (n, size, fold, at) in enumerate([(3, 20.0, True, (5, 6)), (2, 9.0, False, (-50, 3)),
                                              (4, 25.0, False, (50, -8)), (1, 0.0, False, (9, 9))]):
        pts, tris = _mesh(np.random.default_rng(k), n, size, fold)
        src = (pts - pts.min(axis=0)) / max(size, 1.0) * [39, 29]
        part = PartPose(f"p{k}", 0, np.eye(3), 1.0, mesh=MeshPose(src, pts + at, tris))
        items.append((part, tex, np.eye(3)))
    from sakuga_render.raster_mesh import mesh_layers
    together = mesh_layers(items, (64, 48))
    alone = [mesh_layer(*item, (64, 48)) for item in items]
    assert [g is None for g in together] == [False, True, False, True]
    for g, a in zip(together, alone):
        assert (g is None) == (a is None)
        if g is not None:
            assert g[1] == a[1]
            np.testing.assert_array_equal(g[0], a[0])
