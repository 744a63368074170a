"""Spine mesh attachments: vertices (plain or weighted), deform timelines, linked meshes.

A mesh's vertices are either in its slot bone's space (*unweighted*: ``x, y``
per vertex) or bound to several bones (*weighted*: per vertex a count, then
``bone, x, y, weight`` per bone, the position in each bone's space); a world
vertex is the bone-transformed position (the weighted sum for weighted
meshes). Its UVs are fractions of the region's original frame (y down), so a
vertex's drawing pixel is ``(u * original_width, v * original_height)``. The
renderer draws each triangle as the affine map from its three drawing pixels
to its three canvas points.

A deform timeline (`DeformData`) offsets the vertex values: per key, values
from ``offset`` on (the rest 0); for an unweighted mesh they add to the setup
vertices, for a weighted one to each bone-space position. Between keys the
values mix by the key fraction of the segment's curve; before the first key
there is no deform. A linked mesh uses its parent's geometry with its own
image and colour, and (``timelines``, the default) its parent's deform
timelines.

The runtimes store vertices as float32; so does this reader.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..limits import MAX_KEY_VALUE, MAX_MESH_TRIANGLES

from .bones import World
from .curves import LINEAR, STEPPED, bezier_polyline, _polyline_value
from .model import AttachmentData, DeformData


@dataclass(frozen=True, eq=False)
class MeshGeometry:
    """What a mesh drawable needs to be posed (see the module docstring)."""

    uv_px: np.ndarray  # (n, 2) drawing pixels
    triangles: np.ndarray  # (m, 3) vertex indices
    local: np.ndarray | None  # unweighted: (n, 2) in the slot bone's space
    bones: np.ndarray | None  # weighted: (e,) bone index of each weight entry
    xy: np.ndarray | None  # weighted: (e, 2) positions in those bones' spaces
    weights: np.ndarray | None  # weighted: (e,)
    vertex_of: np.ndarray | None  # weighted: (e,) the vertex each entry belongs to
    deform_key: tuple[str, int, str]  # (skin, slot, key) of the timelines it follows

    @property
    def n_values(self) -> int:
        """Length of a deform vector (2 per vertex, or 2 per weight entry)."""
        return 2 * (len(self.local) if self.local is not None else len(self.xy))  # type: ignore[arg-type]


def _is_index(v: float, n: int) -> bool:
    return math.isfinite(v) and v == int(v) and 0 <= v < n


def _coordinate_problem(v: Sequence[float], i: int) -> str | None:
    x = v[i]
    if not (math.isfinite(x) and abs(x) <= MAX_KEY_VALUE):
        return f".vertices[{i}] is {x:g}; a vertex coordinate must be within ±{MAX_KEY_VALUE:g}"
    return None


def vertices_problem(geo: AttachmentData, n_bones: int) -> str | None:
    """What is wrong with a mesh's, path's or clipping polygon's vertex data (to follow
    ``geo.where`` in a message), or None: every number finite, the triangles within
    `MAX_MESH_TRIANGLES` naming vertices, a path of whole points, and the vertices either
    ``x, y`` per vertex or weighted (a bone count, then ``bone, x, y, weight`` per bone, each
    bone one of the skeleton's ``n_bones``) for exactly the attachment's vertex count."""
    uvs, tris, v = geo.uvs, geo.triangles, geo.vertices
    n = len(uvs) // 2
    if len(tris) > 3 * MAX_MESH_TRIANGLES:
        return (f" has {len(tris) // 3} triangles, over the limit of {MAX_MESH_TRIANGLES} "
                "triangles of a mesh; simplify the mesh in Spine")
    if len(uvs) % 2 or len(tris) % 3 or not all(_is_index(t, n) for t in tris):
        return (" has uvs, triangles and vertices that do not fit together (uvs in pairs, "
                "triangles in threes naming vertices); export it again")
    for i, u in enumerate(uvs):
        if not math.isfinite(u):
            return f".uvs[{i}] is {u}; give finite texture coordinates (export it again)"
    if geo.kind == "path":
        need = 3 if geo.closed else 6
        if n < need or n % 3:
            return (f".vertexCount is {n}; {'a closed' if geo.closed else 'an open'} path "
                    f"needs at least {need} vertices ({'one point' if geo.closed else 'two points'}"
                    " with their handles), in threes; export it again")
    counted = "vertexCount" if geo.kind in ("path", "clipping") else "uvs"
    layout = (f" has {len(v)} vertex numbers, which are neither {2 * n} coordinates nor {n} "
              f"weighted vertices (its {counted} gives {n} vertices); export it again")
    if len(v) == 2 * n:
        return next((p for i in range(len(v)) if (p := _coordinate_problem(v, i))), None)
    i = 0
    for _ in range(n):
        if i >= len(v) or not _is_index(v[i], len(v)) or i + 1 + 4 * int(v[i]) > len(v):
            return layout
        count = int(v[i])
        i += 1
        for _ in range(count):
            if not _is_index(v[i], n_bones):
                return (f".vertices[{i}] is the bone index {v[i]:g}, not one of the "
                        f"skeleton's {n_bones} bones (0..{n_bones - 1}); export it again")
            for k in (i + 1, i + 2, i + 3):
                if (p := _coordinate_problem(v, k)) is not None:
                    return p
            i += 4
    return layout if i != len(v) else None


def mesh_geometry(geo: AttachmentData, width: float, height: float,
                  deform_key: tuple[str, int, str]) -> MeshGeometry:
    """The geometry of a mesh (``geo``: the mesh itself, or a linked mesh's parent)."""
    uvs = np.asarray(geo.uvs, dtype=np.float64).reshape(-1, 2)
    n = len(uvs)
    tris = np.asarray(geo.triangles, dtype=np.int64).reshape(-1, 3)
    uv_px = uvs * np.array([width, height])
    v = geo.vertices
    if len(v) == 2 * n:
        return MeshGeometry(uv_px, tris, np.asarray(v, dtype=np.float64).reshape(-1, 2), None,
                            None, None, None, deform_key)
    bones, xy, weights, vertex_of = [], [], [], []
    i = 0
    for vertex in range(n):
        if i >= len(v):
            raise ValueError(f"{geo.where}.vertices ends before vertex {vertex}")
        count = int(v[i])
        i += 1
        for _ in range(count):
            bones.append(int(v[i]))
            xy.append((v[i + 1], v[i + 2]))
            weights.append(v[i + 3])
            vertex_of.append(vertex)
            i += 4
    return MeshGeometry(uv_px, tris, None, np.asarray(bones, dtype=np.int64),
                        np.asarray(xy, dtype=np.float64).reshape(-1, 2),
                        np.asarray(weights, dtype=np.float64), np.asarray(vertex_of, np.int64),
                        deform_key)


def deform_vector(d: DeformData, geo: MeshGeometry, t: float) -> np.ndarray | None:
    """The deform values at time ``t`` seconds (None before the first key: no deform)."""
    if t < d.times[0]:
        return None
    i = int(np.searchsorted(np.asarray(d.times), t, side="right")) - 1

    def key(k: int) -> np.ndarray:
        out = np.zeros(geo.n_values, dtype=np.float64)
        offset, vals = d.keys[k]
        vals = vals[:max(0, geo.n_values - offset)]
        out[offset:offset + len(vals)] = vals
        if geo.local is not None:
            out += geo.local.ravel()
        return out

    if i >= len(d.times) - 1:
        return key(len(d.times) - 1)
    t0, t1 = d.times[i], d.times[i + 1]
    c = d.curves[i]
    if c.kind == STEPPED or t1 <= t0:
        frac = 0.0
    elif c.kind == LINEAR:
        frac = (t - t0) / (t1 - t0)
    else:
        xs, ys = bezier_polyline(t0, 0.0, c, t1, 1.0)
        frac = float(_polyline_value(np.array([t]), xs, ys)[0])
    a = key(i)
    return a + (key(i + 1) - a) * frac


def world_vertices(geo: MeshGeometry, slot_bone: World, world: Sequence[World],
                   deform: np.ndarray | None) -> np.ndarray:
    """The mesh's vertices in the Spine world (y up), ``(n, 2)``."""
    if geo.local is not None:
        pts = geo.local if deform is None else deform.reshape(-1, 2)
        a, b, c, d, wx, wy = slot_bone
        return np.column_stack([a * pts[:, 0] + b * pts[:, 1] + wx,
                                c * pts[:, 0] + d * pts[:, 1] + wy])
    # weighted: bones, xy, weights and vertex_of are all set (see MeshGeometry)
    assert geo.xy is not None and geo.bones is not None
    assert geo.weights is not None and geo.vertex_of is not None
    xy = geo.xy if deform is None else geo.xy + deform.reshape(-1, 2)
    m = np.asarray(world, dtype=np.float64)[geo.bones]  # (e, 6)
    px = (xy[:, 0] * m[:, 0] + xy[:, 1] * m[:, 1] + m[:, 4]) * geo.weights
    py = (xy[:, 0] * m[:, 2] + xy[:, 1] * m[:, 3] + m[:, 5]) * geo.weights
    n = len(geo.uv_px)
    return np.column_stack([np.bincount(geo.vertex_of, px, n),
                            np.bincount(geo.vertex_of, py, n)])
