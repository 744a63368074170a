"""The interfaces between the stages, stated as `typing.Protocol` classes.

Data flows one way: a format adapter (`sakuga_render.formats`) reads the
user's files into a **rig** and a **motion**; `sakuga_render.plan.build_plan`
turns the motion into a whole-shot `Plan`; the renderer asks the rig for a
`Pose` per frame and for its part images, composites and hands the pixels to
a frame writer.

What a stage needs of a rig or a motion is written here once, so any format
that provides it works everywhere (``render``, ``plan``, ``graphs``,
``sheet``, ``movie``, ``timesheet``):

* the plan needs `HasParameters` and a `MotionSource`;
* the renderer and the review tools need a `RenderableRig`.

The project's own rig (`sakuga_render.cutout.CutoutRig`) and the Spine
skeleton (`sakuga_render.io.spine.rig.SpineRig`) implement `RenderableRig`;
a Live2D motion implements `MotionSource` with parameters only (it has no
pixels to render).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from .motion import Target
from .pose import PartPose, Pose
from .raster import Sources
from .rig import Canvas, Parameter
from .shapes import Drawn

__all__ = ["ChannelSource", "MotionSource", "HasParameters", "HasBones", "BoneNames",
           "RenderableRig", "Values", "Shapes"]

#: One frame's channel values: a target (bone property, part property, parameter) -> value.
Values = Mapping[Target, float]
#: One frame's mouth and eye shapes: parameter name -> `Shape` (or a mouth's `Vowel`), for channels the plan repainted.
Shapes = Mapping[str, Drawn]


class ChannelSource(Protocol):
    """One animated channel of a motion."""

    @property
    def target(self) -> Target:
        """What the channel drives."""
        ...

    @property
    def key_frames(self) -> tuple[float, ...]:
        """The channel's own key times, in output frames (24 fps)."""
        ...

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        """The channel's value at source time(s) ``t`` (output frames, fractional)."""
        ...


class MotionSource(Protocol):
    """A motion the plan can re-time: its length and its channels."""

    @property
    def n_frames(self) -> int:
        """Frames of the shot on the 24 fps output timeline."""
        ...

    @property
    def channels(self) -> Sequence[ChannelSource]:
        ...

    def channel(self, target: Target) -> ChannelSource | None:
        """The channel driving ``target``, or None."""
        ...


class BoneNames(Protocol):
    """A bone as the motion graphs group channels by it: its name and its parent's."""

    @property
    def name(self) -> str: ...

    @property
    def parent(self) -> str | None: ...


@runtime_checkable
class HasBones(Protocol):
    """A rig with named bones (the motion graphs group a rig's channels by limb)."""

    @property
    def bones(self) -> Sequence[BoneNames]: ...


class HasParameters(Protocol):
    """What the plan needs of a rig: its parameters (name, range, default, role)."""

    @property
    def parameters(self) -> Sequence[Parameter]:
        ...


@runtime_checkable
class RenderableRig(Protocol):
    """What the renderer and the review tools need of a rig.

    ``pose`` is pure: the same values give an equal `Pose` (and the same
    `Pose.fingerprint`), which is what lets the renderer draw each distinct
    drawing once. ``shapes`` carries the plan's mouth and eye shapes; the rig
    maps a shape to one of its drawings (one mapping per rig type), so a
    shape never travels as a float level.
    """

    @property
    def name(self) -> str:
        ...

    @property
    def canvas(self) -> Canvas:
        """Output size (px), rate and background."""
        ...

    @property
    def parameters(self) -> Sequence[Parameter]:
        ...

    def pose(self, values: Values, root: np.ndarray | None = None,
             shapes: Shapes | None = None) -> Pose:
        """Every visible part of one frame; ``root`` is a canvas matrix (e.g. a proxy scale).

        A function of its arguments alone: a frame whose values and shapes are the previous
        frame's is not posed again (`sakuga_render.plan.Plan.repeats_previous`)."""
        ...

    def load_sources(self, proxy_scale: float = 1.0) -> Sources:
        """Every drawing decoded once, prepared by `sakuga_render.raster.prepare_source`."""
        ...

    def input_files(self) -> list[Path]:
        """Every file the rendered pixels depend on (for the render manifest's digest)."""
        ...

    def drawing_size(self, part: PartPose) -> tuple[float, float]:
        """The pixel size of the drawing ``part`` shows (what ``part.matrix`` maps from)."""
        ...

    def face_parts(self) -> set[str]:
        """The parts (or slots) a mouth or eye role drives (the contact sheet's face crop)."""
        ...
