"""The frame source: one plan's frames as poses and pixels, each distinct drawing composited once.

`FrameSource` is what every output that shows frames uses (the image
sequences, the preview movie, the contact sheet, the review page): it poses
a frame from the plan's values and shapes, groups consecutive frames with
equal poses into *runs* (a held drawing), and composites a run once.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .interfaces import RenderableRig
from .plan import Plan
from .pose import Pose
from .raster import Sources, composite
from .transform import scale as scale_matrix
from .transform import translate

__all__ = ["FrameSource", "output_size"]


def output_size(rig: RenderableRig, proxy_scale: float) -> tuple[int, int]:
    """Frame size in pixels at a proxy scale."""
    w, h = rig.canvas.width, rig.canvas.height
    return max(1, round(w * proxy_scale)), max(1, round(h * proxy_scale))


class FrameSource:
    """The frames of one plan at one size.

    Parameters
    ----------
    rig, plan
        The rig and the plan whose frames to show.
    size : (int, int)
        Output ``(width, height)`` in pixels (the canvas, or ``box``, is scaled to it).
    box : (x0, y0, x1, y1), optional
        The region of the canvas to show, in canvas pixels (default: all of it).
    sources : dict, optional
        Prepared part images (`RenderableRig.load_sources`) to share between
        sources of the same rig and size; loaded on first use otherwise.
    background : RGBA tuple, optional
        Default: the rig's canvas background.

    A frame whose pose equals the previous frame's (a held drawing) is not
    composited again. The arrays returned are read-only; copy before editing.
    """

    def __init__(self, rig: RenderableRig, plan: Plan, size: tuple[int, int], *,
                 box: tuple[int, int, int, int] | None = None, sources: Sources | None = None,
                 background: tuple[int, int, int, int] | None = None):
        self.rig = rig
        self.plan = plan
        self.size = (int(size[0]), int(size[1]))
        x0, y0, x1, y1 = box if box is not None else (0, 0, rig.canvas.width, rig.canvas.height)
        sx, sy = self.size[0] / (x1 - x0), self.size[1] / (y1 - y0)
        self.root = scale_matrix(sx, sy) @ translate(-x0, -y0)
        #: the factor part images are prepared at (never above 1: no upscaled copies)
        self.proxy_scale = min(1.0, sx, sy)
        self._sources = sources
        self.background = background if background is not None else rig.canvas.background
        self._last: tuple[bytes, np.ndarray] | None = None

    @property
    def sources(self) -> Sources:
        """The prepared part images (loaded once, on first use)."""
        if self._sources is None:
            self._sources = self.rig.load_sources(self.proxy_scale)
        return self._sources

    def pose(self, frame: int) -> Pose:
        """The pose of ``frame`` in output pixels."""
        plan = self.plan
        return self.rig.pose(plan.values_at(frame), self.root, plan.shapes_at(frame))

    def runs(self, first: int, last: int) -> Iterator[tuple[Pose, int, int]]:
        """Consecutive frames of ``first..last`` with equal poses, as ``(pose, first, last)``."""
        run_pose: Pose | None = None
        run_fp: bytes | None = None
        run_start = first
        for i in range(first, last + 1):
            pose = self.pose(i)
            fp = pose.fingerprint()
            if fp != run_fp:
                if run_pose is not None:
                    yield run_pose, run_start, i - 1
                run_pose, run_fp, run_start = pose, fp, i
        if run_pose is not None:
            yield run_pose, run_start, last

    def composite(self, pose: Pose) -> np.ndarray:
        """``pose`` composited: straight-alpha uint8 RGBA ``(h, w, 4)``."""
        return composite(pose, self.sources, self.size, self.background)

    def rgba(self, frame: int) -> np.ndarray:
        """Frame ``frame`` as straight-alpha uint8 RGBA ``(h, w, 4)``."""
        pose = self.pose(frame)
        fp = pose.fingerprint()
        if self._last is None or self._last[0] != fp:
            img = self.composite(pose)
            img.setflags(write=False)
            self._last = (fp, img)
        return self._last[1]

    def rgb(self, frame: int) -> np.ndarray:
        """Frame ``frame`` as uint8 RGB (meant for an opaque background)."""
        return self.rgba(frame)[..., :3]
