"""The project's own cut-out rig as a `sakuga_render.interfaces.RenderableRig`.

`sakuga_render.rig.Rig` is setup data only (bones, parts, parameters, as
loaded and validated from ``rig.json``); `CutoutRig` adds what the renderer
asks of any rig, by delegating to the pure stages: `sakuga_render.pose`
for a frame's pose and `sakuga_render.raster` for the part images.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .motion import Target
from .pose import PartPose, Pose, evaluate_pose
from .raster import Sources, load_sources
from .rig import BoneData, Canvas, Parameter, PartData, Rig, Role, load_rig
from .shapes import Drawn

__all__ = ["CutoutRig", "open_rig"]


@dataclass(frozen=True, eq=False)
class CutoutRig:
    """A loaded ``rig.json``, ready to pose and render (a `RenderableRig`)."""

    data: Rig

    # -- the setup data, for stages that read it (motion loading, graphs, sheets) ----------
    @property
    def name(self) -> str:
        return self.data.name

    @property
    def path(self) -> Path:
        return self.data.path

    @property
    def canvas(self) -> Canvas:
        return self.data.canvas

    @property
    def bones(self) -> tuple[BoneData, ...]:
        return self.data.bones

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return self.data.parameters

    @property
    def parts(self) -> tuple[PartData, ...]:
        return self.data.parts

    def bone(self, name: str) -> BoneData:
        return self.data.bone(name)

    def parameter(self, name: str) -> Parameter:
        return self.data.parameter(name)

    def part(self, name: str) -> PartData:
        return self.data.part(name)

    # -- RenderableRig -----------------------------------------------------------------------
    def pose(self, values: Mapping[Target, float], root: np.ndarray | None = None,
             shapes: Mapping[str, Drawn] | None = None) -> Pose:
        """The `Pose` of one frame (`sakuga_render.pose.evaluate_pose`)."""
        return evaluate_pose(self.data, values, root, shapes)

    def load_sources(self, proxy_scale: float = 1.0) -> Sources:
        """Every part's drawings decoded once (`sakuga_render.raster.load_sources`)."""
        return load_sources(self.data, proxy_scale)

    def input_files(self) -> list[Path]:
        return self.data.input_files()

    def drawing_size(self, part: PartPose) -> tuple[int, int]:
        return self.data.part(part.name).drawings[part.drawing].size

    def face_parts(self) -> set[str]:
        """Parts driven by a mouth or eye parameter (drawing switch or deform)."""
        params = {p.name for p in self.parameters if p.role in (Role.MOUTH_OPEN, Role.EYE_OPEN)}
        return {p.name for p in self.parts
                if p.switch_parameter in params or p.deform_parameter in params}


def open_rig(path: str | Path) -> CutoutRig:
    """Load and validate ``rig.json`` (`sakuga_render.rig.load_rig`) as a renderable rig."""
    return CutoutRig(load_rig(path))
