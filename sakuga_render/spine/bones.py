"""Spine bone world transforms: local values -> world matrices, with every inheritance mode.

Spine's world is **y-up**, angles are **degrees counter-clockwise**. A bone's
world transform is the 2x2 matrix ``[[a, b], [c, d]]`` and the position
``(world_x, world_y)``; a point ``(x, y)`` in the bone's space lands at
``(a x + b y + world_x, c x + d y + world_y)``.

The local matrix of rotation ``r``, shear ``(shx, shy)`` and scale ``(sx, sy)``
has the columns ``sx (cos(r + shx), sin(r + shx))`` and
``sy (cos(r + 90 + shy), sin(r + 90 + shy))``. A child's position always
follows the parent's full transform (``P (x, y) + P.world``); what the child's
matrix inherits depends on its inheritance mode (``inherit`` in 4.2,
``transform`` before):

``normal``
    ``P @ L``: everything.
``onlyTranslation``
    ``L``: position only.
``noRotationOrReflection``
    the parent's scale and shear but not its rotation (nor a reflection): the
    parent's matrix is replaced by one whose first column keeps the parent's
    x axis and whose determinant is ``|det P|``, and the local rotation is
    measured from that x axis.
``noScale`` / ``noScaleOrReflection``
    the direction of the bone's x axis under ``P`` (so rotation and the
    parent's skew of that direction), with unit scale; with ``noScale`` a
    parent reflection still flips the y axis, with ``noScaleOrReflection`` it
    does not. The local shear and scale then apply.

The runtimes convert degrees with pi rounded to ``3.1415927``; the same
constant is used here so world transforms agree to far below a pixel's
thousandth on long bone chains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: pi as the Spine runtimes write it (float precision), and their degree <-> radian factors.
SPINE_PI = 3.1415927
DEG_RAD = SPINE_PI / 180.0
RAD_DEG = 180.0 / SPINE_PI

INHERIT_MODES = ("normal", "onlyTranslation", "noRotationOrReflection", "noScale",
                 "noScaleOrReflection")
#: The local values of a bone, in the order of `BoneLocal`, with the names the plan shows.
BONE_PROPERTIES = ("x", "y", "rotation", "scaleX", "scaleY", "shearX", "shearY")


@dataclass(frozen=True)
class BoneLocal:
    """A bone's local transform: position (world units), angles (degrees CCW), scale factors."""

    x: float = 0.0
    y: float = 0.0
    rotation: float = 0.0
    scaleX: float = 1.0
    scaleY: float = 1.0
    shearX: float = 0.0
    shearY: float = 0.0
    inherit: str = "normal"


#: ``(a, b, c, d, world_x, world_y)``
World = tuple[float, float, float, float, float, float]


def _local_matrix(rotation: float, sx: float, sy: float, shx: float, shy: float
                  ) -> tuple[float, float, float, float]:
    rx = (rotation + shx) * DEG_RAD
    ry = (rotation + 90.0 + shy) * DEG_RAD
    return math.cos(rx) * sx, math.cos(ry) * sy, math.sin(rx) * sx, math.sin(ry) * sy


def world_transform(local: BoneLocal, parent: World | None) -> World:
    """The world transform of one bone from its local values and its parent's world."""
    if parent is None:
        la, lb, lc, ld = _local_matrix(local.rotation, local.scaleX, local.scaleY,
                                       local.shearX, local.shearY)
        return la, lb, lc, ld, local.x, local.y
    pa, pb, pc, pd, px, py = parent
    wx = pa * local.x + pb * local.y + px
    wy = pc * local.x + pd * local.y + py
    mode = local.inherit
    if mode == "normal":
        la, lb, lc, ld = _local_matrix(local.rotation, local.scaleX, local.scaleY,
                                       local.shearX, local.shearY)
        return pa * la + pb * lc, pa * lb + pb * ld, pc * la + pd * lc, pc * lb + pd * ld, wx, wy
    if mode == "onlyTranslation":
        la, lb, lc, ld = _local_matrix(local.rotation, local.scaleX, local.scaleY,
                                       local.shearX, local.shearY)
        return la, lb, lc, ld, wx, wy
    if mode == "noRotationOrReflection":
        # keep the parent's x axis (column 0); rebuild column 1 perpendicular to it with
        # the length that gives det = |det P|; measure the local rotation from that axis
        norm2 = pa * pa + pc * pc
        if norm2 > 0.0001:
            k = abs(pa * pd - pb * pc) / norm2
            qa, qb, qc, qd = pa, -pc * k, pc, pa * k
            axis_deg = math.atan2(pc, pa) * RAD_DEG
        else:  # a degenerate x axis: the runtimes keep the y axis, mirrored in x
            qa, qb, qc, qd = 0.0, -pb, 0.0, pd
            axis_deg = 90.0 - math.atan2(pd, pb) * RAD_DEG
        la, lb, lc, ld = _local_matrix(local.rotation - axis_deg, local.scaleX, local.scaleY,
                                       local.shearX, local.shearY)
        return qa * la + qb * lc, qa * lb + qb * ld, qc * la + qd * lc, qc * lb + qd * ld, wx, wy
    if mode in ("noScale", "noScaleOrReflection"):
        r = local.rotation * DEG_RAD
        cos_r, sin_r = math.cos(r), math.sin(r)
        za, zc = pa * cos_r + pb * sin_r, pc * cos_r + pd * sin_r  # the x axis under P
        length = math.sqrt(za * za + zc * zc)
        if length > 0.00001:
            za, zc = za / length, zc / length
        flip = math.sqrt(za * za + zc * zc)
        if mode == "noScale" and (pa * pd - pb * pc) < 0:
            flip = -flip  # a reflecting parent still flips the bone's y axis
        perp = math.pi / 2 + math.atan2(zc, za)
        zb, zd = math.cos(perp) * flip, math.sin(perp) * flip
        la, lb, lc, ld = _local_matrix(0.0, local.scaleX, local.scaleY, local.shearX,
                                       local.shearY)
        return za * la + zb * lc, za * lb + zb * ld, zc * la + zd * lc, zc * lb + zd * ld, wx, wy
    raise ValueError(f"unknown inheritance mode {mode!r}")
