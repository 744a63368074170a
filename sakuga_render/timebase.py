"""The output timeline: its rate and the frame count of a duration, defined once.

Every output timeline is integer frames at `FPS` (24); a koma is counted on
it whatever the source's rate. See ``docs/timing-model.md``.
"""

from __future__ import annotations

import math

__all__ = ["FPS", "FRAME_EPSILON", "n_frames_of"]

#: The rate of every output timeline (frames per second).
FPS = 24
#: Tolerance (in frames) for a time that falls on a frame within rounding.
FRAME_EPSILON = 1e-6


def n_frames_of(duration_s: float) -> int:
    """Output frames of a motion of ``duration_s`` seconds: ``floor(duration * 24 + 1e-6) + 1``.

    Frames ``0 .. N-1`` at 24 fps; frame ``i`` starts at ``i / 24`` s, and the
    last one starts at (or within rounding before) the duration.

    >>> n_frames_of(4.0), n_frames_of(125 / 30), n_frames_of(0.5)
    (97, 101, 13)
    """
    return int(math.floor(duration_s * FPS + FRAME_EPSILON)) + 1
