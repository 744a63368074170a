"""Pose evaluation: rig + channel values at one frame -> a matrix, drawing and opacity per part.

The rig (setup pose) is never changed; a `Pose` is a new immutable value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .motion import Target
from .rig import Rig
from .shapes import Drawn
from .transform import AFFINE_FIELDS, Affine, translate




@dataclass(frozen=True, eq=False)
class MeshPose:
    """A part drawn as textured triangles (a Spine mesh): ``source`` ``(n, 2)`` drawing
    pixels, ``points`` ``(n, 2)`` canvas pixels, ``triangles`` ``(m, 3)`` vertex indices.
    Each triangle maps its three drawing pixels affinely onto its three canvas points."""

    source: np.ndarray
    points: np.ndarray
    triangles: np.ndarray


@dataclass(frozen=True)
class PartPose:
    """One part in one frame: which drawing, its image->canvas matrix, opacity, tint, blend.

    ``tint`` multiplies the drawing's colour (straight RGB factors 0..1, as a
    Spine slot colour); ``blend`` is one of `BLEND_MODES`; ``clip_to`` names the parts
    whose drawn alpha (their union) this part is clipped to (a clipping mask).
    """

    name: str
    drawing: int
    matrix: np.ndarray
    opacity: float
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    blend: str = "normal"
    mesh: MeshPose | None = None  # triangles instead of ``matrix`` (see `MeshPose`)
    clip: np.ndarray | None = None  # a polygon (canvas px, (k, 2)) the part is clipped to
    dark: tuple[float, float, float] | None = None  # two-colour tint: the dark colour (RGB)
    clip_to: tuple[str, ...] = ()


@dataclass(frozen=True)
class Pose:
    """Every visible part of one frame, in draw order."""

    parts: tuple[PartPose, ...]

    def fingerprint(self) -> bytes:
        """Bytes that are equal exactly when two poses render the same image."""
        chunks = []
        for p in self.parts:
            chunks.append(p.name.encode() + b"\0" + p.drawing.to_bytes(4, "little"))
            chunks.append(np.asarray(p.matrix[:2], dtype=np.float64).tobytes())
            chunks.append(np.array([p.opacity, *p.tint], dtype=np.float64).tobytes())
            chunks.append(p.blend.encode() + b"\0")
            if p.mesh is not None:
                chunks.append(np.asarray(p.mesh.points, dtype=np.float64).tobytes())
            if p.dark is not None:
                chunks.append(b"dark" + np.array(p.dark, dtype=np.float64).tobytes())
            if p.clip is not None:
                chunks.append(b"clip" + np.asarray(p.clip, dtype=np.float64).tobytes())
            if p.clip_to:
                chunks.append(b"clip_to\0" + "\0".join(p.clip_to).encode() + b"\0")
        return b"".join(chunks)


def bone_world_matrices(rig: Rig, values: Mapping[Target, float]) -> dict[str, np.ndarray]:
    """World matrix (bone space -> canvas px) of every bone, parents composed first."""
    world: dict[str, np.ndarray] = {}
    for bone in rig.bones:  # sorted parents first by the loader
        setup = bone.setup
        local = Affine(*(values.get(Target("bone", bone.name, f), getattr(setup, f))
                         for f in AFFINE_FIELDS)).matrix()
        world[bone.name] = world[bone.parent] @ local if bone.parent else local
    return world


def evaluate_pose(rig: Rig, values: Mapping[Target, float], root: np.ndarray | None = None,
                  shapes: Mapping[str, Drawn] | None = None) -> Pose:
    """Pose every part: ``matrix = root @ bone.world @ T(offset) @ D(value) @ T(-pivot)``.

    ``values`` maps channel targets to this frame's values (missing: setup);
    ``root`` is an optional canvas matrix (e.g. a proxy scale); ``shapes``
    (parameter name -> `Shape` or `Vowel`, from `Plan.shapes_at`) picks the drawing of
    a part switched by a repainted parameter (`PartData.shape_drawing`); other
    switched parts show the drawing whose ``at`` is nearest the value.
    """
    world = bone_world_matrices(rig, values)
    params = {p.name: values.get(Target("parameter", p.name), p.default) for p in rig.parameters}
    parts = []
    for part in rig.parts:
        opacity = values.get(Target("part", part.name, "opacity"), part.opacity)
        opacity = min(max(float(opacity), 0.0), 1.0)
        if opacity <= 0.0:
            continue
        drawing = 0
        if part.switch_parameter is not None:
            shape = shapes.get(part.switch_parameter) if shapes else None
            drawing = (part.shape_drawing(shape) if shape is not None
                       else part.drawing_index(params[part.switch_parameter]))
        m = world[part.bone] @ translate(*part.offset)
        if part.deform_parameter:
            m = m @ part.deform(params[part.deform_parameter]).matrix()
        m = m @ translate(-part.pivot[0], -part.pivot[1])
        if root is not None:
            m = root @ m
        parts.append(PartPose(part.name, drawing, m, opacity, blend=part.blend,
                              clip_to=part.clip_to))
    return Pose(tuple(parts))
