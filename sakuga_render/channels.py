"""One animated channel of a plan: its role, its per-frame values and (face parts) shapes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layers import BODY_LAYER
from .motion import Target
from .shapes import Drawn, Vowel


@dataclass(frozen=True)
class ChannelPlan:
    """One animated channel over the shot: its role, per-frame values and (mouth/eye) shapes."""

    target: Target
    role: str  # "body", "mouth" or "eye"
    values: np.ndarray
    shapes: tuple[Drawn | None, ...] | None = None  # a vowel mouth: `Vowel` drawings too
    levels: tuple[float, float, float] | None = None  # (low, mid, high) for mouth/eye
    layer: str = BODY_LAYER  # the timing layer of a body-role channel (`sakuga_render.layers`)

    def vowel_changes(self) -> np.ndarray:
        """Per frame after the first, whether the drawing changes where the value does not: a
        vowel mouth's vowel drawing to another drawing of the same level (a to o: both open)."""
        shapes = self.shapes or ()
        if not any(isinstance(s, Vowel) for s in shapes):
            return np.zeros(max(len(self.values) - 1, 0), dtype=bool)
        return np.array([a is not b and a is not None and b is not None
                         and (isinstance(a, Vowel) or isinstance(b, Vowel))
                         for a, b in zip(shapes[1:], shapes[:-1])], dtype=bool)
