"""Spine mesh rasterisation (`sakuga_render.raster_mesh`) against the rule it states,
sampled point by point: each pixel has 4 x 4 samples, a sample belongs to the last
triangle whose three edge functions are >= 0 there, the pixel's coverage is its samples
inside the mesh and its colour comes from the triangle owning most of them (ties: the
later)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from sakuga_render.pose import MeshPose, PartPose
from sakuga_render.raster_mesh import SUPERSAMPLE, _coverage, mesh_layer


def _sampled(corners: np.ndarray, box: tuple[int, int, int, int]):
    """The rule evaluated at every sample of the box (slow, plain)."""
    x0, y0, x1, y1 = box
    s = SUPERSAMPLE
    gx = (np.arange(x0 * s, x1 * s) + 0.5) / s
    gy = ((np.arange(y0 * s, y1 * s) + 0.5) / s)[:, None]
    owner = np.full((len(gy), len(gx)), -1)
    for k, (p0, p1, p2) in enumerate(corners):
        e1, e2 = p1 - p0, p2 - p0
        area = e1[0] * e2[1] - e1[1] * e2[0]
        if abs(area) < 1e-12:
            continue
        sign = 1.0 if area > 0 else -1.0
        inside = np.ones(owner.shape, dtype=bool)
        for a, b in ((p0, p1), (p1, p2), (p2, p0)):
            inside &= (sign * (b[0] - a[0])) * (gy - a[1]) - (sign * (b[1] - a[1])) * (gx - a[0]) >= 0
        owner[inside] = k
    h, w = y1 - y0, x1 - x0
    blocks = owner.reshape(h, s, w, s).transpose(0, 2, 1, 3).reshape(h * w, s * s)
    counts = (blocks >= 0).sum(axis=1)
    best = np.full(h * w, -1)
    for i, row in enumerate(blocks):
        values, n = np.unique(row[row >= 0], return_counts=True)
        if len(values):
            best[i] = values[n == n.max()].max()
    where = np.flatnonzero(counts)
    return where, best[where], counts[where]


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


@pytest.mark.parametrize("seed,n,size,fold", [(1, 3, 40.0, False), (2, 6, 55.5, True),
                                              (3, 12, 30.0, True), (4, 2, 3.0, True)])
def test_coverage_is_the_sampled_rule(seed, n, size, fold):
    rng = np.random.default_rng(seed)
    pts, tris = _mesh(rng, n, size, fold)
    corners = pts[tris]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    areas = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    box = (int(np.floor(pts[:, 0].min())), int(np.floor(pts[:, 1].min())),
           int(np.ceil(pts[:, 0].max())), int(np.ceil(pts[:, 1].max())))
    got = _coverage(corners, areas, np.abs(areas) >= 1e-12, box)
    want = _sampled(corners, box)
    assert got is not None
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
    if fold:  # some pixels are sampled from more than one triangle over another
        assert (want[2] < SUPERSAMPLE ** 2).any()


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
