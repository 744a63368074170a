"""Spine import and export: skeletons (regions, meshes, clipping, sequences, IK, transform and
path constraints) in, baked sakuga timing out.

* `load_spine` reads a Spine 3.7 / 3.8 / 4.x skeleton JSON with its atlas or
  loose images into a `SpineRig` (what the renderer poses and draws) and a
  `SpineMotion` (an animation as channels for `sakuga_render.plan.build_plan`);
* `export_spine` writes the skeleton back with a new animation whose keys are
  the plan's drawings (stepped), so a Spine runtime plays the sakuga timing.

See ``docs/spine.md`` for what is supported and how roles (mouth, eyes) are
assigned.
"""

from ...spine.bones import INHERIT_MODES, BoneLocal, world_transform
from ...spine.curves import FPS, Curve, SpineChannel
from ...spine.model import DRAW_ORDER, Issue, SkeletonData, read_animation
from .atlas import Page, Region, read_atlas
from .export import export_spine, export_document
from .readers import read_skeleton
from .rig import RoleSpec, SpineImport, SpineMotion, SpineRig, load_spine

__all__ = [
    "FPS", "DRAW_ORDER", "INHERIT_MODES", "BoneLocal", "Curve", "Issue", "Page", "Region",
    "RoleSpec", "SkeletonData", "SpineChannel", "SpineImport", "SpineMotion", "SpineRig", "export_document",
    "export_spine", "load_spine", "read_animation", "read_atlas", "read_skeleton",
    "world_transform",
]
