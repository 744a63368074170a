"""2D affine transforms as 3x3 numpy matrices in y-down pixel space.

Angles are degrees, clockwise on screen (y points down, so the usual rotation
matrix turns +x towards +y). A transform is composed as
``T(x, y) @ R(rotation_deg) @ H(shear_x_deg, shear_y_deg) @ S(scale_x, scale_y)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

#: The scalar fields of an `Affine`, in the order of `Affine.as_tuple`.
AFFINE_FIELDS = ("x", "y", "rotation_deg", "scale_x", "scale_y", "shear_x_deg", "shear_y_deg")


@dataclass(frozen=True)
class Affine:
    """Translation (px), rotation (deg, clockwise), scale (factors) and shear (deg)."""

    x: float = 0.0
    y: float = 0.0
    rotation_deg: float = 0.0
    scale_x: float = 1.0
    scale_y: float = 1.0
    shear_x_deg: float = 0.0
    shear_y_deg: float = 0.0

    def matrix(self) -> np.ndarray:
        """The 3x3 matrix ``T @ R @ H @ S``.

        >>> Affine(rotation_deg=90).matrix()[:2, :2].round(12)
        array([[ 0., -1.],
               [ 1.,  0.]])
        """
        return affine_matrix(*self.as_tuple())

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, f.name) for f in fields(self))

    def replace(self, **values: float) -> "Affine":
        return Affine(**{**{f: getattr(self, f) for f in AFFINE_FIELDS}, **values})


def _cos_sin(deg: float) -> tuple[float, float]:
    # exact values at multiples of 90 degrees, so a quarter turn is exactly np.rot90
    q, r = divmod(float(deg), 90.0)
    if r == 0.0:
        return [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)][int(q) % 4]
    rad = math.radians(deg)
    return math.cos(rad), math.sin(rad)


def affine_matrix(x: float = 0.0, y: float = 0.0, rotation_deg: float = 0.0,
                  scale_x: float = 1.0, scale_y: float = 1.0,
                  shear_x_deg: float = 0.0, shear_y_deg: float = 0.0) -> np.ndarray:
    """Build ``T(x, y) @ R(rotation_deg) @ H(shear) @ S(scale)`` as a 3x3 float64 array."""
    c, s = _cos_sin(rotation_deg)
    hx = math.tan(math.radians(shear_x_deg)) if shear_x_deg else 0.0
    hy = math.tan(math.radians(shear_y_deg)) if shear_y_deg else 0.0
    rot = np.array([[c, -s], [s, c]])
    shear = np.array([[1.0, hx], [hy, 1.0]])
    linear = rot @ shear @ np.diag([scale_x, scale_y])
    m = np.eye(3)
    m[:2, :2] = linear
    m[0, 2] = x
    m[1, 2] = y
    return m


def translate(x: float, y: float) -> np.ndarray:
    """The 3x3 translation matrix."""
    m = np.eye(3)
    m[0, 2] = x
    m[1, 2] = y
    return m


def scale(sx: float, sy: float | None = None) -> np.ndarray:
    """The 3x3 scale matrix."""
    return np.diag([sx, sx if sy is None else sy, 1.0])


