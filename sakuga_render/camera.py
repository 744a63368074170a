"""The 2D camera and the background paintings it moves over (pure: values in, matrices out).

A camera is four channels keyed in the motion like any other: ``camera.x``
and ``camera.y`` (the pan, in canvas pixels: how far the camera has moved
right and down from the canvas as laid out), ``camera.zoom`` (a factor, 2
is twice as close) and ``camera.rotation_deg`` (the camera's roll, so the
picture turns the other way). Zoom and roll are about the frame's centre.

It is applied after the character is composited: the renderer draws the
character once per distinct pose into a *character layer*, then maps that
layer (and the backgrounds) through `view_matrix` for every frame. A
background painting moves with the camera times its ``parallax`` (1: as the
character's plane; 0.5: a far plane that pans half as far).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .motion import CAMERA_REST, Target
from .transform import affine_matrix, translate
from .transform import scale as scale_matrix

__all__ = ["Background", "CAMERA_TARGETS", "camera_values", "view_matrix"]

#: The camera's channels, as motion targets.
CAMERA_TARGETS = tuple(Target("camera", "camera", p) for p in CAMERA_REST)


@dataclass(frozen=True)
class Background:
    """A painting placed in the shot: its image, its top-left corner on the canvas, its parallax."""

    image: Path
    x: float
    y: float
    parallax: float  # the shot file's default (1) is read_backgrounds'

    def to_json(self) -> dict[str, Any]:
        return {"image": str(self.image), "x": self.x, "y": self.y, "parallax": self.parallax}


def camera_values(values: Mapping[Target, float]) -> tuple[float, float, float, float]:
    """``(x, y, zoom, rotation_deg)`` of one frame (rest values where a channel is missing)."""
    x, y, zoom, rot = (float(values.get(t, CAMERA_REST[str(t.prop)])) for t in CAMERA_TARGETS)
    return x, y, zoom, rot


def view_matrix(camera: tuple[float, float, float, float], canvas: tuple[int, int],
                parallax: float = 1.0) -> np.ndarray:
    """Canvas px -> canvas px as the camera sees them (a plane at ``parallax``).

    ``V = T(c) @ R(-roll) @ S(zoom) @ T(-c - parallax * (x, y))`` with ``c``
    the canvas centre. The rest camera gives the identity.

    >>> view_matrix((0.0, 0.0, 1.0, 0.0), (1920, 1080)).tolist() == np.eye(3).tolist()
    True
    >>> float(view_matrix((100.0, 0.0, 1.0, 0.0), (1920, 1080), 0.5)[0, 2])
    -50.0
    """
    x, y, zoom, rot = camera
    cx, cy = canvas[0] / 2.0, canvas[1] / 2.0
    m = translate(cx, cy) @ affine_matrix(rotation_deg=-rot) @ scale_matrix(zoom)
    return m @ translate(-cx - parallax * x, -cy - parallax * y)
