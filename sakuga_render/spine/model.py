"""The Spine skeleton data model: setup data (bones, slots, skins, attachments, constraints)
and animations (timelines as channels), as every reader produces it and no reader owns.

A reader (`sakuga_render.io.spine.json_reader` for the JSON of each editor
version; a binary ``.skel`` reader likewise) turns a file into a `SkeletonData`
whose ``animation_reader`` parses one animation into an `AnimationData` on
demand (`read_animation`). Everything downstream (the pose math in
`sakuga_render.spine`, `sakuga_render.io.spine.rig.load_spine`, the exporter)
reads only these classes. Values are what the runtimes store: key times and
mesh values float32 (see ``docs/spine.md``), angles in degrees, y up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SakugaError, did_you_mean
from ..motion import Target
from .bones import BoneLocal
from .curves import Curve, SpineChannel

BLEND_MODES = ("normal", "additive", "multiply", "screen")
ATTACHMENT_TYPES = ("region", "mesh", "linkedmesh", "boundingbox", "path", "point", "clipping")
#: Channel properties of a slot's dark colour (two-colour tint), after r, g, b, a.
DARK = ("dr", "dg", "db")
#: Target of the draw-order channel (its value indexes `AnimationData.draw_orders`).
DRAW_ORDER = Target("drawOrder", "drawOrder", "index")

@dataclass(frozen=True)
class Issue:
    """A feature the importer does not render: where it is, what it is, whether it shows."""

    where: str
    what: str
    visible: bool
    kind: str = ""  # the feature, for the summary of a refusal ("mesh attachment", ...)

    def text(self) -> str:
        return f"{self.where} {self.what}"


def summarise_issues(issues: list[Issue]) -> str:
    """One line naming every kind of feature in ``issues`` with how often and where.

    The first issue is given in full (with its fix); every kind follows as
    ``kind (count: where, where, ...)``, the places shortened after four.
    """
    if len(issues) == 1:
        return issues[0].text()
    groups: dict[str, list[str]] = {}
    for issue in issues:
        groups.setdefault(issue.kind or issue.what, []).append(issue.where)
    parts = []
    for kind, wheres in groups.items():
        shown = ", ".join(wheres[:4]) + (", ..." if len(wheres) > 4 else "")
        parts.append(f"{kind} ({len(wheres)}: {shown})")
    return f"{issues[0].text()}; all unsupported features: " + "; ".join(parts)



# -- constraints ------------------------------------------------------------------------------

@dataclass(frozen=True)
class ConstraintData:
    """What every constraint kind has (spine-core's ``ConstraintData``): its name, its place
    in the update order (see `update_cache`) and whether only a skin that lists it applies it."""

    name: str
    order: int
    skin_required: bool = field(default=False, kw_only=True)


@dataclass(frozen=True)
class BonesToTarget(ConstraintData):
    """A constraint that moves ``bones`` after a ``target`` (a bone; a path constraint's: a slot)."""

    bones: tuple[int, ...]
    target: int


@dataclass(frozen=True, kw_only=True)
class RotateXYMixes:
    """What a transform and a path constraint share: how much of the way each bone turns
    (``mix_rotate``) and moves (``mix_x``, ``mix_y``), and the rotation offset (degrees)."""

    mix_rotate: float = 1.0
    mix_x: float = 1.0
    mix_y: float = 1.0
    offset_rotation: float = 0.0


@dataclass(frozen=True, kw_only=True)
class IkData(BonesToTarget):
    """An IK constraint's setup: bones (1 or 2, parent first), target and mix values."""

    mix: float = 1.0
    softness: float = 0.0
    bend: int = 1  # +1: bendPositive, -1: negative
    compress: bool = False
    stretch: bool = False
    uniform: bool = False
    #: Spine 3.x: a stretching two-bone IK keeps its child's y offset (4.0 on: drops it, as
    #: when the parent's scale is not uniform)
    stretch_keeps_child_y: bool = False


@dataclass(frozen=True, kw_only=True)
class TransformData(BonesToTarget, RotateXYMixes):
    """A transform constraint's setup: bones, target, space, offsets and mixes.

    ``mappings`` (Spine 4.3; None before): the properties it maps, in order,
    ``((from, from_offset, ((to, offset, max, scale), ...)), ...)`` with the
    names of `TRANSFORM_PROPERTIES`; it then reads its target's local
    values with ``local_source``, sets the bones' local values with
    ``local`` (4.3's ``localTarget``), adds with ``relative`` (``additive``)
    and keeps each value between its offset and max with ``clamp``, as
    spine-core 4.3 does (`sakuga_render.spine.constraints`).
    """

    local: bool = False
    relative: bool = False
    mappings: tuple[tuple[str, float, tuple[tuple[str, float, float, float], ...]], ...] | None \
        = None
    local_source: bool = False
    clamp: bool = False
    offset_x: float = 0.0
    offset_y: float = 0.0
    offset_scale_x: float = 0.0
    offset_scale_y: float = 0.0
    offset_shear_y: float = 0.0
    mix_scale_x: float = 1.0
    mix_scale_y: float = 1.0
    mix_shear_y: float = 1.0


#: The animated values of each constraint kind (its timeline's), in this order.
IK_VALUES = ("mix", "softness", "bendPositive", "compress", "stretch")
TRANSFORM_VALUES = ("mixRotate", "mixX", "mixY", "mixScaleX", "mixScaleY", "mixShearY")
#: The properties a Spine 4.3 transform constraint maps, in the order of `TRANSFORM_VALUES`.
TRANSFORM_PROPERTIES = ("rotate", "x", "y", "scaleX", "scaleY", "shearY")
#: The fields of `TransformData` that hold `TRANSFORM_VALUES` (a `PathData` has the first 3).
MIX_FIELDS = ("mix_rotate", "mix_x", "mix_y", "mix_scale_x", "mix_scale_y", "mix_shear_y")


def ik_setup(c: IkData) -> tuple[float, ...]:
    """``IK_VALUES`` of the setup pose (bendPositive +1/-1, flags 0/1)."""
    return (c.mix, c.softness, float(c.bend), float(c.compress), float(c.stretch))


def transform_setup(c: TransformData) -> tuple[float, ...]:
    return (c.mix_rotate, c.mix_x, c.mix_y, c.mix_scale_x, c.mix_scale_y, c.mix_shear_y)


@dataclass(frozen=True, kw_only=True)
class PathData(BonesToTarget, RotateXYMixes):
    """A path constraint: bones placed along the path attachment of slot ``target``."""

    position_mode: str = "percent"  # fixed | percent
    spacing_mode: str = "length"  # length | fixed | percent | proportional
    rotate_mode: str = "tangent"  # tangent | chain | chainScale
    position: float = 0.0
    spacing: float = 0.0
    #: 3.x runtimes: a fixed position along a constant-speed path is in the units of the path's
    #: ``lengths`` as written, scaled to the path's current length
    fixed_position_of_lengths: bool = False


PATH_VALUES = ("position", "spacing", "mixRotate", "mixX", "mixY")


def path_setup(c: PathData) -> tuple[float, ...]:
    return (c.position, c.spacing, c.mix_rotate, c.mix_x, c.mix_y)


#: The animated values of a physics constraint (its timelines'), in this order.
PHYSICS_VALUES = ("inertia", "strength", "damping", "mass", "wind", "gravity", "mix")


@dataclass(frozen=True)
class PhysicsData(ConstraintData):
    """A physics constraint's setup: its bone, what it moves and the spring's values."""

    bone: int
    x: float = 0.0
    y: float = 0.0
    rotate: float = 0.0
    scale_x: float = 0.0
    shear_x: float = 0.0
    limit: float = 5000.0
    step: float = 1 / 60
    inertia: float = 1.0
    strength: float = 100.0
    damping: float = 1.0
    mass_inverse: float = 1.0
    wind: float = 0.0
    gravity: float = 0.0
    mix: float = 1.0
    globals: frozenset = frozenset()  # the values a timeline of every constraint ("") sets
    #: Spine 4.3: the spring's offsets are drawn between the last two steps, by the time
    #: left over (``xLag``... in spine-core 4.3); 4.2 draws the last step's
    lag: bool = False
    #: Spine 4.3: what stretching the bone does to its y axis: ``none``, ``uniform`` (scaled
    #: as x) or ``volume`` (the inverse, as spine-core 4.3 approximates it)
    scale_y_mode: str = "none"


def physics_setup(c: PhysicsData) -> tuple[float, ...]:
    """`PHYSICS_VALUES` of the setup pose (``mass`` as the mass)."""
    return (c.inertia, c.strength, c.damping, 1 / c.mass_inverse, c.wind, c.gravity, c.mix)


# -- the skeleton ------------------------------------------------------------------------------

@dataclass(frozen=True)
class BoneData:
    """A bone's setup pose (``parent`` is an index into the bones, -1 for a root)."""

    name: str
    parent_index: int
    parent: str | None
    setup: BoneLocal
    skin_required: bool = False
    length: float = 0.0


@dataclass(frozen=True)
class SlotData:
    """A slot in setup draw order: its bone, colour (RGBA 0..1), attachment and blend mode."""

    name: str
    bone: int
    color: tuple[float, float, float, float]
    attachment: str | None
    blend: str
    dark: tuple[float, float, float] | None = None  # two-colour tint: the dark colour (RGB)


@dataclass(frozen=True)
class AttachmentData:
    """A skin's attachment for one slot (region fields; other types only name and kind)."""

    skin: str
    slot: int
    key: str
    kind: str
    name: str
    path: str
    where: str
    x: float = 0.0
    y: float = 0.0
    rotation: float = 0.0
    scale_x: float = 1.0
    scale_y: float = 1.0
    width: float | None = None
    height: float | None = None
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    sequence: bool = False
    # meshes: region UVs (0..1 of the original frame, y down), triangles (vertex indices),
    # vertices as written (x, y per vertex, or weighted: count, then bone, x, y, weight ...)
    uvs: tuple[float, ...] = ()
    triangles: tuple[int, ...] = ()
    vertices: tuple[float, ...] = ()
    # linked meshes: the parent mesh (key in the skin ``parent_skin``, default "default")
    parent: str | None = None
    parent_skin: str | None = None
    timelines: bool = True  # a linked mesh follows its parent's deform timelines
    end: str | None = None  # clipping: the last slot it clips (None: to the end)
    seq: tuple[int, int, int, int] | None = None  # a sequence: count, start, digits, setup
    closed: bool = False  # a path
    constant_speed: bool = True  # a path
    lengths: tuple[float, ...] = ()  # a path: the length at the end of each curve


@dataclass(frozen=True)
class SkinData:
    name: str
    attachments: dict  # (slot index, key) -> AttachmentData
    bones: tuple[int, ...]
    where: str
    constraints: frozenset = frozenset()  # ("ik" | "transform" | ..., name) the skin lists


@dataclass(frozen=True)
class SkeletonData:
    """A parsed skeleton: setup pose, skins, and its animations (parsed on demand by
    ``animation_reader``, see `read_animation`).

    ``doc`` is the skeleton as a JSON document (the JSON reader's input; the
    exporter writes it back with a new animation)."""

    path: Path
    version: tuple[int, int]
    version_text: str
    bones: tuple[BoneData, ...]
    slots: tuple[SlotData, ...]
    skins: tuple[SkinData, ...]
    animation_names: tuple[str, ...]
    images: str | None
    bounds: tuple[float, float, float, float] | None  # x, y, width, height (y up)
    issues: tuple[Issue, ...]
    doc: Any = field(repr=False, compare=False, default=None)
    iks: tuple[IkData, ...] = ()
    transforms: tuple[TransformData, ...] = ()
    paths: tuple[PathData, ...] = ()
    physics: tuple[PhysicsData, ...] = ()
    reference_scale: float = 100.0  # skeleton.referenceScale: physics wind and gravity units
    #: ``animation_reader(skeleton, name)``: animation ``name`` (one of ``animation_names``)
    animation_reader: Callable[[SkeletonData, str], AnimationData] | None = field(
        repr=False, compare=False, default=None)

    @property
    def is_4x(self) -> bool:
        return self.version[0] >= 4

    def bone_index(self, name: str) -> int:
        return next(i for i, b in enumerate(self.bones) if b.name == name)

    def slot_index(self, name: str) -> int:
        return next(i for i, s in enumerate(self.slots) if s.name == name)

    def skin(self, name: str) -> SkinData | None:
        return next((s for s in self.skins if s.name == name), None)


@dataclass(frozen=True)
class AnimationData:
    """One animation as scalar channels, with the lists its step channels index.

    ``attachment_names[slot]`` lists the names an attachment channel's value
    indexes (index 0 is "no attachment"); ``draw_orders[k]`` is the slot order
    of draw-order key ``k`` (``draw_orders[0]`` the setup order).
    """

    name: str
    duration: float  # seconds: the last key time of any timeline
    channels: tuple[SpineChannel, ...]
    attachment_names: dict  # slot index -> tuple[str | None, ...]
    draw_orders: tuple[tuple[int, ...], ...]
    issues: tuple[Issue, ...]
    deforms: tuple[DeformData, ...] = ()
    sequences: tuple[SequenceData, ...] = ()
    #: physics reset timelines: (constraint index, or -1 for every one; key times)
    physics_resets: tuple[tuple[int, tuple[float, ...]], ...] = ()


@dataclass(frozen=True)
class DeformData:
    """A deform timeline of one skin's mesh in one slot: per key, the offset into the vertex
    values and the values written there (the rest are 0); ``curves`` interpolate the key
    fraction 0..1. Its channel ``Target("deform", "SKIN/SLOT/KEY", "time")`` carries the
    animation time (seconds) at which it is read, so the sakuga stage re-times it."""

    skin: str
    slot: int
    key: str
    times: tuple[float, ...]
    keys: tuple[tuple[int, tuple[float, ...]], ...]
    curves: tuple[Curve, ...]
    where: str

    @property
    def target(self) -> Target:
        return Target("deform", f"{self.skin}/{self.slot}/{self.key}", "time")


SEQUENCE_MODES = ("hold", "once", "loop", "pingpong", "onceReverse", "loopReverse",
                  "pingpongReverse")


@dataclass(frozen=True)
class SequenceData:
    """A sequence timeline of one skin's attachment in one slot: per key a mode (index into
    `SEQUENCE_MODES`), a frame index and a delay (seconds per frame). Its channel
    ``Target("sequence", "SKIN/SLOT/KEY", "time")`` carries the animation time it is read at."""

    skin: str
    slot: int
    key: str
    times: tuple[float, ...]
    modes: tuple[int, ...]
    indices: tuple[int, ...]
    delays: tuple[float, ...]
    where: str

    @property
    def target(self) -> Target:
        return Target("sequence", f"{self.skin}/{self.slot}/{self.key}", "time")

    def index_at(self, t: float, count: int) -> int:
        """The frame shown at ``t`` seconds of a sequence of ``count`` frames (-1: before the
        first key, the setup frame), as the runtimes count it."""
        if t < self.times[0]:
            return -1
        i = int(np.searchsorted(np.asarray(self.times), t, side="right")) - 1
        index, mode, delay = self.indices[i], SEQUENCE_MODES[self.modes[i]], self.delays[i]
        if mode == "hold":
            return index
        index += int((t - self.times[i]) / delay + 0.00001) if delay > 0 else 0
        n = 2 * count - 2
        if mode == "once":
            return min(count - 1, index)
        if mode == "loop":
            return index % count
        if mode == "pingpong":
            index = 0 if n == 0 else index % n
            return n - index if index >= count else index
        if mode == "onceReverse":
            return max(count - 1 - index, 0)
        if mode == "loopReverse":
            return count - 1 - index % count
        index = 0 if n == 0 else (index + count - 1) % n  # pingpongReverse
        return n - index if index >= count else index



def attachment_issue(a: AttachmentData) -> Issue | None:
    """Why an attachment is not drawn (None: it is drawn: region, mesh, linked mesh or
    clipping, with or without an image sequence)."""
    if a.kind in ("region", "mesh", "linkedmesh", "clipping", "path"):  # paths: read by constraints
        return None
    article = "an" if a.kind[0] in "aeiou" else "a"
    return Issue(a.where, f"is {article} {a.kind} attachment (draws nothing; ignored)", False,
                 f"{a.kind} attachment")



def check_animation_name(skel: SkeletonData, name: str | None) -> str | None:
    """The animation to use: ``name`` (checked), else the first one (None: no animations)."""
    if name is None:
        return skel.animation_names[0] if skel.animation_names else None
    if name not in skel.animation_names:
        raise SakugaError(f"--animation '{name}' is not an animation of the skeleton "
                          f"(animations: {', '.join(skel.animation_names) or 'none'})"
                          f"{did_you_mean(name, skel.animation_names)}", file=skel.path)
    return name


def read_animation(skel: SkeletonData, name: str) -> AnimationData:
    """Animation ``name`` of ``skel``, parsed by the reader that made the skeleton."""
    if skel.animation_reader is None:
        raise SakugaError(f"animation '{name}' cannot be read: the skeleton was made without an "
                          "animation reader", file=skel.path)
    return skel.animation_reader(skel, name)
