"""One animated channel of a plan: its role, its per-frame values and (face parts) shapes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layers import BODY_LAYER
from .motion import Target
from .shapes import Shape


@dataclass(frozen=True)
class ChannelPlan:
    """One animated channel over the shot: its role, per-frame values and (mouth/eye) shapes."""

    target: Target
    role: str  # "body", "mouth" or "eye"
    values: np.ndarray
    shapes: tuple[Shape | None, ...] | None = None
    levels: tuple[float, float, float] | None = None  # (low, mid, high) for mouth/eye
    layer: str = BODY_LAYER  # the timing layer of a body-role channel (`sakuga_render.layers`)
