"""`SpineRig` and `SpineMotion`: a Spine skeleton and animation as the renderer and the plan see them.

`load_spine` reads a skeleton JSON, its images (a ``.atlas`` or a folder of
loose PNGs), one skin and one animation, and returns:

* a `SpineRig`, which provides what the renderer asks of any rig: ``name``,
  ``path``, ``canvas``, ``parameters``, ``pose(values, root)``,
  ``load_sources(proxy_scale)`` and ``input_files()``. It is a frozen,
  picklable value (render workers receive it);
* a `SpineMotion` (what `sakuga_render.plan.build_plan` reads): the
  animation's timelines as scalar channels, ``n_frames`` at 24 fps
  (``t_s = frame / 24``; frames ``0 .. floor(duration * 24)``).

Channel targets (all values are what the pose consumes):

=====================================  ===========================================
``Target("bone", B, P)``               bone ``B``'s local ``P``: ``x``, ``y`` (world
                                       units, y up), ``rotation``, ``shearX``,
                                       ``shearY`` (degrees CCW), ``scaleX``,
                                       ``scaleY``; ``inherit`` (index into
                                       `INHERIT_MODES`, 4.2 inherit timelines)
``Target("part", S, "attachment")``    slot ``S``'s attachment: an index into
                                       ``SpineRig.attachment_names[slot]`` (0: none)
``Target("part", S, "r"|"g"|"b"|"a")``  slot ``S``'s colour, 0..1
``DRAW_ORDER``                         index into ``SpineRig.draw_orders`` (0: setup)
``Target("parameter", NAME)``          a mouth or eye role (see below)
=====================================  ===========================================

Roles. A *slot role* names a slot whose attachment switches among three
drawings (mouth: closed, mid, open; eye: closed, half, open). The rig exposes a
`Parameter` named after the slot, range 0..1, whose value picks the drawing
(nearest of 0, 0.5, 1) and whose smooth value is the slot's attachment
timeline mapped to 0 / 0.5 / 1, so the plan's mouth flap and blink repaint
apply unchanged. A *bone role* names one bone value (``jaw.scaleY``) whose
timeline is the mouth or eye channel itself: the parameter ``jaw.scaleY``
ranges over the values the animation gives it.

Coordinates: Spine's world is y-up; the canvas is y-down pixels. World
``(x, y)`` lands at canvas ``(x + ox, oy - y)`` (``SpineRig.to_canvas``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from PIL import Image

from ...errors import (ImageError, ReferenceError_, SakugaError, SchemaError, SettingsError,
                      did_you_mean)
from ...motion import Target
from ...pose import MeshPose, PartPose, Pose
from ...raster import Source, Sources, prepare_source
from ...rig import Canvas, Parameter, Role
from ...shapes import VOWELS, Drawn, Shape, Vowel, three_shape
from ...limits import MAX_FRAMES, MAX_PHYSICS_STEPS_PER_FRAME
from ...names import safe_name
from ...transform import translate
from .binary import skel_stem
from ...spine.bones import DEG_RAD, INHERIT_MODES, BoneLocal, World, world_transform
from ...spine.constraints import PathShape, solve, update_cache
from ...spine.curves import FPS, SpineChannel
from ...spine.mesh import (MeshGeometry, deform_vector, mesh_geometry, vertices_problem,
                           world_vertices)
from ...spine.model import (DARK, DRAW_ORDER, IK_VALUES, PATH_VALUES, TRANSFORM_VALUES,
                            AnimationData, AttachmentData, BoneData, DeformData, IkData, Issue,
                            PathData, SequenceData, SkeletonData, SkinData, SlotData, TransformData,
                            attachment_issue, check_animation_name, ik_setup, path_setup,
                            read_animation, summarise_issues, transform_setup)
from ...spine.physics import PhysicsData, PhysicsLimit, PhysicsTrack, simulate
from ...timebase import n_frames_of
from .atlas import Region, decode_page, region_image
from .images import AttachmentLoader, attachment_loader
from .readers import read_skeleton

#: The three drawings of a role, low to high parameter value.
ROLE_SHAPES = {Role.MOUTH_OPEN: ("closed", "mid", "open"), Role.EYE_OPEN: ("closed", "half", "open")}
ROLE_LEVELS = (0.0, 0.5, 1.0)
#: The plan's shapes in the order of a role's three attachments.
SHAPE_ORDER = (Shape.CLOSED, Shape.MID, Shape.OPEN)
#: A vowel attachment's name: its last word is the vowel (``mouth_a``, ``Mouth-A``, ``a``) or
#: its kana (``mouth_あ``).
_VOWEL_KANA = dict(zip("あいうえおん", VOWELS))
#: The drawings a vowel mouth slot stands in for its three shapes when it has no attachment
#: named closed / mid / open: closed n (else u), mid e (else i), open a.
_VOWEL_STAND_INS = (("n", "u"), ("e", "i"), ("a",))
_NAME_PATTERNS = {  # tried in this order: "half_open" is a mid drawing, not an open one
    "mid": r"mid|half|semi|middle", "half": r"mid|half|semi|middle",
    "closed": r"clos|shut", "open": r"open",
}


# -- roles ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RoleSpec:
    """A role asked for on the command line or in a shot: a slot (with its three
    attachment names, or None to infer them) or a bone value ``bone.property``."""

    role: Role
    slot: str | None = None
    attachments: tuple[str, str, str] | None = None
    bone_value: str | None = None  # "bone.property"
    origin: str = ""  # the flag or shot field it came from, for messages
    #: the closed, mid and open frames (0-based) of the slot's image sequence
    frames: tuple[int, int, int] | None = None

    @property
    def label(self) -> str:
        return self.slot if self.slot is not None else str(self.bone_value)


@dataclass(frozen=True)
class RoleBinding:
    """A resolved role: the parameter it exposes and what that parameter drives."""

    parameter: str
    role: Role
    slot: int | None = None
    attachments: tuple[str, str, str] | None = None
    bone: int | None = None
    prop: str | None = None
    #: a sequence role: the closed, mid and open frames of the sequence attachment
    #: ``attachments[0]`` (all three attachments are that one) in skin ``skin``
    frames: tuple[int, int, int] | None = None
    skin: str = ""
    #: a vowel mouth slot: ``(vowel, attachment)`` of each vowel drawing (`vowel_attachments`)
    vowels: tuple[tuple[str, str], ...] = ()

    def vowel_attachment(self, shape: Drawn | None) -> str | None:
        """The attachment of the plan's vowel ``shape``, if this slot draws that vowel."""
        if isinstance(shape, Vowel):
            return dict(self.vowels).get(shape.value)
        return None


@dataclass(frozen=True)
class RoleChannel:
    """A slot role's smooth value: its attachment timeline mapped to 0 / 0.5 / 1."""

    target: Target
    base: SpineChannel
    levels: tuple[float, ...]  # per attachment-channel index

    @property
    def key_frames(self) -> tuple[float, ...]:
        return self.base.key_frames

    def at_seconds(self, t) -> np.ndarray:
        idx = np.rint(self.base.at_seconds(t)).astype(int)
        return np.asarray(self.levels, dtype=np.float64)[idx]

    def evaluate(self, t) -> np.ndarray:
        """The role's value (0, 0.5 or 1) at source times ``t`` in frames at 24 fps."""
        return self.at_seconds(np.asarray(t, dtype=np.float64) / FPS)


@dataclass(frozen=True)
class SequenceRoleChannel:
    """A sequence role's smooth value: the frame its sequence timeline shows, mapped to
    0 / 0.5 / 1 (``levels`` per frame index)."""

    target: Target
    sequence: SequenceData
    count: int
    setup: int
    levels: tuple[float, ...]
    key_frames: tuple[float, ...]  # the frames where the shown frame changes

    def frame_at(self, t: float) -> int:
        """The sequence frame shown at ``t`` seconds (the setup frame before the first key)."""
        i = self.sequence.index_at(float(t), self.count)
        return self.setup if i < 0 else min(i, self.count - 1)

    def at_seconds(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        return np.array([self.levels[self.frame_at(x)] for x in t], dtype=np.float64)

    def evaluate(self, t) -> np.ndarray:
        """The role's value (0, 0.5 or 1) at source times ``t`` in frames at 24 fps."""
        return self.at_seconds(np.asarray(t, dtype=np.float64) / FPS)


# -- the rig ----------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Drawable:
    """A region attachment a slot can show: geometry (drawing px -> bone space) and pixels.

    ``key`` is its name in the skin (what slots and attachment timelines name),
    ``name`` the attachment's own name (``name`` in the JSON, default the key).
    """

    key: str
    name: str
    where: str
    region: Region | None  # None: a clipping polygon or a path (they draw nothing)
    local: np.ndarray
    color: tuple[float, float, float, float]
    density: float  # skeleton units per drawing pixel (the largest axis)
    mesh: MeshGeometry | None = None  # a mesh: drawn as triangles (``local`` unused)
    clip_end: int | None = None  # a clipping polygon (``mesh``): the slot it clips to (-1: all)
    frames: tuple[int, ...] = ()  # a sequence: the slot's drawables of its frames
    skin: str = ""  # the skin it comes from (what sequence timelines name)
    seq_setup: int = 0  # a sequence: the frame shown without a sequence timeline
    path: tuple | None = None  # a path attachment (``mesh``): closed, constant speed, lengths

    @property
    def source_key(self) -> str:
        r = self.region
        assert r is not None  # only drawables with pixels have a source
        return f"{r.page.image}\0{r.name}\0{r.x},{r.y},{r.width},{r.height},{r.rotate}"


def drawable_local(att: AttachmentData, region: Region) -> np.ndarray:
    """Drawing pixels (the region's original frame, y down) -> the slot bone's space (y up).

    The frame ``original_width x original_height`` maps onto the attachment's
    ``width x height`` rectangle centred on the origin, scaled by
    ``scaleX/scaleY``, turned by ``rotation`` (degrees CCW) and moved to
    ``(x, y)``.
    """
    ow, oh = region.original_width, region.original_height
    w = att.width if att.width is not None else ow
    h = att.height if att.height is not None else oh
    sx, sy = w * att.scale_x / ow, h * att.scale_y / oh
    frame = np.array([[sx, 0.0, -w * att.scale_x / 2], [0.0, -sy, h * att.scale_y / 2],
                      [0.0, 0.0, 1.0]])
    r = att.rotation * DEG_RAD
    c, s = math.cos(r), math.sin(r)
    place = np.array([[c, -s, att.x], [s, c, att.y], [0.0, 0.0, 1.0]])
    return place @ frame


@dataclass(frozen=True, eq=False)
class SpineRig:
    """A Spine skeleton with one skin, ready to pose and render (see the module docstring)."""

    name: str
    path: Path
    canvas: Canvas
    parameters: tuple[Parameter, ...]
    bones: tuple[BoneData, ...]
    slots: tuple[SlotData, ...]
    drawables: tuple[tuple[Drawable, ...], ...]  # per slot
    lookup: tuple[dict, ...]  # per slot: attachment name -> index into drawables[slot]
    attachment_names: tuple[tuple[str | None, ...], ...]  # per slot: channel index -> name
    draw_orders: tuple[tuple[int, ...], ...]
    active_bones: tuple[bool, ...]
    roles: tuple[RoleBinding, ...]
    to_canvas: np.ndarray
    files: tuple[Path, ...]
    version: tuple[int, int] = (4, 2)
    skin: str | None = None
    animation: str | None = None
    iks: tuple[IkData, ...] = ()
    transforms: tuple[TransformData, ...] = ()
    #: the update order (see `constraints.update_cache`); empty: parents first
    cache: tuple[tuple[str, int], ...] = ()
    deforms: tuple[DeformData, ...] = ()
    sequences: tuple[SequenceData, ...] = ()
    paths: tuple[PathData, ...] = ()
    #: the physics constraints' simulated states (`physics.PhysicsTrack`); None: no physics
    physics: PhysicsTrack | None = None

    # -- bones -----------------------------------------------------------------------------
    def locals(self, values: Mapping[Target, float]) -> list[BoneLocal]:
        """Every bone's local values for one frame (setup where ``values`` has none)."""
        out = []
        overrides = {(r.bone, r.prop): values.get(Target("parameter", r.parameter))
                     for r in self.roles if r.bone is not None}
        for i, b in enumerate(self.bones):
            s = b.setup
            vals = {}
            for prop in ("x", "y", "rotation", "scaleX", "scaleY", "shearX", "shearY"):
                v = overrides.get((i, prop))
                if v is None:
                    v = values.get(Target("bone", b.name, prop), getattr(s, prop))
                vals[prop] = float(v)
            mode = values.get(Target("bone", b.name, "inherit"))
            inherit = INHERIT_MODES[int(round(mode))] if mode is not None else s.inherit
            out.append(BoneLocal(**vals, inherit=inherit))
        return out

    def world(self, values: Mapping[Target, float]) -> list[World]:
        """Every bone's world transform ``(a, b, c, d, world_x, world_y)`` (Spine world, y up),
        constraints applied in the skeleton's update order (physics: the simulated state at
        each constraint's time channel, see `physics.PhysicsTrack`)."""
        if self.physics is None:
            return self.solve_world(values)
        return self.solve_world(values, self.physics.pose(values, self.solve_world))

    def solve_world(self, values: Mapping[Target, float], on_physics=None) -> list[World]:
        """`world` with ``on_physics(skeleton, j)`` applying physics constraint ``j``."""
        locals_ = self.locals(values)
        if not self.cache:
            world: list[World] = []
            for b, local in zip(self.bones, locals_):
                world.append(world_transform(local, world[b.parent_index] if b.parent_index >= 0
                                             else None))
            return world
        ik_values = [tuple(float(values.get(Target("ik", c.name, p), v))
                           for p, v in zip(IK_VALUES, ik_setup(c))) for c in self.iks]
        tc_values = [tuple(float(values.get(Target("transform", c.name, p), v))
                           for p, v in zip(TRANSFORM_VALUES, transform_setup(c)))
                     for c in self.transforms]
        pc_values = [tuple(float(values.get(Target("path", c.name, p), v))
                           for p, v in zip(PATH_VALUES, path_setup(c))) for c in self.paths]
        return solve([b.parent_index for b in self.bones], [b.length for b in self.bones],
                     locals_, self.cache, self.iks, ik_values, self.transforms, tc_values,
                     self.paths, pc_values, [self._path_shape(c, values) for c in self.paths],
                     on_physics, exact_locals=self.version >= (4, 3))

    def _path_shape(self, c: PathData, values: Mapping[Target, float]
                    ) -> tuple[PathShape, int] | None:
        """The path attachment constraint ``c``'s target slot shows (None: not a path)."""
        si = c.target
        name = self.attachment_of(si, values)
        di = self.lookup[si].get(name) if name is not None else None
        if di is None or self.drawables[si][di].path is None:
            return None
        d = self.drawables[si][di]
        mesh = d.mesh
        assert mesh is not None
        deforms = {(q.skin, q.slot, q.key): q for q in self.deforms}
        timeline = deforms.get(mesh.deform_key)
        t = values.get(timeline.target) if timeline is not None else None
        dv = deform_vector(timeline, mesh, float(t)) if timeline is not None and t is not None \
            else None
        bone = self.slots[si].bone

        def vertices(world):
            return world_vertices(mesh, tuple(world[bone]), [tuple(w) for w in world], dv).ravel()

        closed, constant_speed, lengths = d.path
        return PathShape(closed, constant_speed, lengths, vertices), bone

    # -- slots -----------------------------------------------------------------------------
    def attachment_of(self, slot: int, values: Mapping[Target, float],
                      shapes: Mapping[str, Drawn] | None = None) -> str | None:
        """The attachment name slot ``slot`` shows for ``values`` (and the plan's ``shapes``).

        A slot with a mouth or eye role shows the attachment of its shape
        (closed, mid, open); without a shape (a smooth plan), the attachment
        whose level is nearest the parameter's value. A sequence role's slot
        shows what its attachment timeline (or setup pose) says, as any slot:
        the role picks the frame while that is the role's sequence (`frame_of`).
        """
        for r in self.roles:
            if r.slot == slot and r.frames is None:
                vowel = r.vowel_attachment(shapes.get(r.parameter) if shapes else None)
                if vowel is not None:
                    return vowel
                k = role_drawing(r, values, shapes)
                if k is None:
                    break
                return r.attachments[k]  # type: ignore[index]
        idx = values.get(Target("part", self.slots[slot].name, "attachment"))
        if idx is None:
            return self.slots[slot].attachment
        return self.attachment_names[slot][int(round(idx))]

    def draw_order(self, values: Mapping[Target, float]) -> tuple[int, ...]:
        return self.draw_orders[int(round(values.get(DRAW_ORDER, 0.0)))]

    def pose(self, values: Mapping[Target, float], root: np.ndarray | None = None,
             shapes: Mapping[str, Drawn] | None = None) -> Pose:
        """Pose every visible region attachment, in draw order.

        ``matrix = root @ to_canvas @ bone.world @ attachment``; colour = slot
        colour x attachment colour (``tint`` = RGB, ``opacity`` = alpha).
        """
        world = self.world(values)
        base = self.to_canvas if root is None else root @ self.to_canvas
        deforms = {(d.skin, d.slot, d.key): d for d in self.deforms}
        parts: list[PartPose] = []
        clip, clip_end = None, -1
        for si in self.draw_order(values):
            part = self._slot_part(si, values, world, deforms, base, shapes)
            if isinstance(part, tuple):  # a clipping attachment starts (unless one is on);
                if clip is None:  # as in the runtimes, its own slot does not end it
                    clip, clip_end = part
                continue
            if part is not None:
                parts.append(part if clip is None else replace(part, clip=clip))
            if clip is not None and si == clip_end:
                clip = None
        return Pose(tuple(parts))

    def frame_of(self, si: int, di: int, values: Mapping[Target, float],
                 shapes: Mapping[str, Drawn] | None = None) -> int:
        """The drawable drawn for drawable ``di`` of slot ``si``: itself, or for an image
        sequence the frame its sequence timeline (or its setup frame) shows, or for a
        sequence role the frame of the role's shape."""
        d = self.drawables[si][di]
        if not d.frames:
            return di
        for r in self.roles:
            if r.slot == si and r.frames is not None and r.attachments is not None \
                    and d.key == r.attachments[0]:
                k = role_drawing(r, values, shapes)
                if k is not None:
                    return d.frames[min(r.frames[k], len(d.frames) - 1)]
        key = d.mesh.deform_key if d.mesh is not None else (d.skin, si, d.key)
        seq = next((q for q in self.sequences if (q.skin, q.slot, q.key) == key), None)
        t = values.get(seq.target) if seq is not None else None
        index = seq.index_at(float(t), len(d.frames)) if seq is not None and t is not None else -1
        index = d.seq_setup if index < 0 else index
        return d.frames[min(index, len(d.frames) - 1)]

    def _slot_part(self, si: int, values: Mapping[Target, float], world: list[World],
                   deforms: dict, base: np.ndarray, shapes: Mapping[str, Drawn] | None = None):
        """Slot ``si``'s part, or ``(polygon, end slot)`` for a clipping attachment, or None."""
        slot = self.slots[si]
        if not self.active_bones[slot.bone]:
            return None
        name = self.attachment_of(si, values, shapes)
        if name is None:
            return None
        di = self.lookup[si].get(name)
        if di is None:
            return None
        di = self.frame_of(si, di, values, shapes)
        d = self.drawables[si][di]
        if d.path is not None:  # a path draws nothing
            return None
        if d.clip_end is not None:
            assert d.mesh is not None  # a clipping drawable always has its polygon
            poly = self._mesh_pose(d.mesh, slot.bone, world, values, deforms, base)
            return poly.points, d.clip_end
        rgba = [values.get(Target("part", slot.name, c), slot.color[k])
                for k, c in enumerate("rgba")]
        rgba = [min(max(float(v) * f, 0.0), 1.0) for v, f in zip(rgba, d.color)]
        if rgba[3] <= 0.0:
            return None
        dark: tuple[float, float, float] | None = None
        if slot.dark is not None or Target("part", slot.name, "dr") in values:
            setup_dark = slot.dark or (0.0, 0.0, 0.0)
            dr, dg, db = (min(max(float(values.get(Target("part", slot.name, c), v)), 0.0), 1.0)
                          for c, v in zip(DARK, setup_dark))
            dark = (dr, dg, db)
        tint = (rgba[0], rgba[1], rgba[2])
        if d.mesh is not None:
            return PartPose(slot.name, di, base, rgba[3], tint, slot.blend,
                            self._mesh_pose(d.mesh, slot.bone, world, values, deforms, base),
                            dark=dark)
        a, b, c, dd, wx, wy = world[slot.bone]
        w = np.array([[a, b, wx], [c, dd, wy], [0.0, 0.0, 1.0]])
        return PartPose(slot.name, di, base @ w @ d.local, rgba[3], tint,
                        slot.blend, dark=dark)

    @staticmethod
    def _mesh_pose(mesh: MeshGeometry, bone: int, world: list[World],
                   values: Mapping[Target, float], deforms: dict, base: np.ndarray) -> MeshPose:
        """A mesh's triangles on the canvas: world vertices (deformed when its deform
        timeline's time channel is past the first key) through ``base``."""
        dv = None
        timeline = deforms.get(mesh.deform_key)
        if timeline is not None:
            t = values.get(timeline.target)
            if t is not None:
                dv = deform_vector(timeline, mesh, float(t))
        pts = world_vertices(mesh, world[bone], world, dv)
        canvas = pts @ base[:2, :2].T + base[:2, 2]
        return MeshPose(mesh.uv_px, canvas, mesh.triangles)

    # -- pixels ----------------------------------------------------------------------------
    def load_sources(self, proxy_scale: float = 1.0) -> Sources:
        """Every drawable's region decoded once: upright, premultiplied, padded.

        A region is pre-reduced (Lanczos) only where it would be drawn smaller
        than its pixels (``proxy_scale`` x its attachment's density < 1).
        """
        pages: dict[Path, Image.Image] = {}
        cache: dict[tuple, Source] = {}
        out: dict[str, tuple[Source, ...]] = {}
        for slot, drawables in zip(self.slots, self.drawables):
            sources = []
            for d in drawables:
                if d.region is None:  # a clipping polygon draws nothing
                    sources.append(Source(Image.new("RGBa", (1, 1)), np.eye(3)))
                    continue
                r = d.region
                k = min(1.0, proxy_scale * d.density)
                w, h = r.width, r.height
                nw, nh = (w, h) if k >= 1.0 else (max(1, round(w * k)), max(1, round(h * k)))
                key = (d.source_key, nw, nh)
                if key not in cache:
                    if r.page.image not in pages:
                        pages[r.page.image] = decode_page(r.page)
                    im = region_image(r, pages[r.page.image])
                    cache[key] = prepare_source(im, (nw, nh), translate(*r.trim_origin))
                sources.append(cache[key])
            out[slot.name] = tuple(sources)
        return out

    def input_files(self) -> list[Path]:
        """The skeleton JSON, the atlas and every image the pixels depend on."""
        return list(self.files)

    def drawing_size(self, part: PartPose) -> tuple[float, float]:
        """The pixel size of the drawing ``part`` shows (its region's original frame)."""
        r = self.drawables[self.slot_index(part.name)][part.drawing].region
        assert r is not None  # a part is posed only for a drawable with pixels
        return r.original_width, r.original_height

    def face_parts(self) -> set[str]:
        """The slots a mouth or eye role switches."""
        return {self.slots[r.slot].name for r in self.roles if r.slot is not None}

    def slot_index(self, name: str) -> int:
        return next(i for i, s in enumerate(self.slots) if s.name == name)


@dataclass(frozen=True)
class SpineMotion:
    """An animation as channels over ``n_frames`` output frames at 24 fps (duck-types `Motion`)."""

    name: str
    path: Path
    n_frames: int
    channels: tuple
    duration: float = 0.0  # seconds

    def channel(self, target: Target):
        return next((c for c in self.channels if c.target == target), None)


@dataclass
class SpineImport:
    """What `load_spine` read: the rig, the motion, the parsed data and the warnings."""

    rig: SpineRig
    motion: SpineMotion
    skeleton: SkeletonData
    animation: AnimationData | None
    warnings: list[str] = field(default_factory=list)


# -- loading ----------------------------------------------------------------------------------

def role_drawing(r: RoleBinding, values: Mapping[Target, float],
                 shapes: Mapping[str, Drawn] | None = None) -> int | None:
    """Which of a slot role's three drawings shows (0 closed, 1 mid, 2 open): the plan's
    shape, or without one (a smooth plan) the level nearest the parameter's value; None
    when the values do not set the parameter."""
    shape = shapes.get(r.parameter) if shapes else None
    if shape is not None and r.attachments is not None:
        return SHAPE_ORDER.index(three_shape(shape))
    v = values.get(Target("parameter", r.parameter))
    if v is None:
        return None
    return min(range(3), key=lambda k: (abs(ROLE_LEVELS[k] - v), k))


def sequence_path(path: str, seq: tuple[int, int, int, int], index: int) -> str:
    """The image of frame ``index`` of a sequence ``(count, start, digits, setup)``: the path
    followed by ``start + index`` zero-padded to ``digits``.

    >>> sequence_path("wing", (3, 1, 2, 0), 1)
    'wing02'
    """
    frame = str(seq[1] + index)
    return path + "0" * max(0, seq[2] - len(frame)) + frame


def vowel_of(name: str) -> str | None:
    """The vowel an attachment's name says (its last word, or its kana), or None.

    >>> [vowel_of(n) for n in ("mouth_a", "Mouth-O", "mouth_open", "口/あ", "n")]
    ['a', 'o', None, 'a', 'n']
    """
    last = re.split(r"[_\-./ ]", name.strip())[-1]
    last = _VOWEL_KANA.get(last, last.lower())
    return last if last in VOWELS else None


def vowel_attachments(candidates: Sequence[str]) -> tuple[tuple[str, str], ...]:
    """A mouth slot's vowel drawings: ``(vowel, attachment)`` of the attachments named by a
    vowel (`vowel_of`; the first of each vowel), when all of a i u e o are there (n
    optional); else none (a vowel mouth draws all five)."""
    found: dict[str, str] = {}
    for name in candidates:
        v = vowel_of(name)
        if v is not None:
            found.setdefault(v, name)
    if not all(v in found for v in VOWELS[:5]):
        return ()
    return tuple((v, found[v]) for v in VOWELS if v in found)


def _infer_attachments(role: Role, slot: str, candidates: Sequence[str], origin: str
                       ) -> tuple[str, str, str]:
    shapes = ROLE_SHAPES[role]
    found: dict[str, list[str]] = {s: [] for s in shapes}
    for name in candidates:
        low = name.lower()
        for shape in (shapes[1], shapes[0], shapes[2]):
            if re.search(_NAME_PATTERNS[shape], low):
                found[shape].append(name)
                break
    if all(len(found[s]) == 1 for s in shapes):
        return tuple(found[s][0] for s in shapes)  # type: ignore[return-value]
    flag = "--mouth-attachments" if role is Role.MOUTH_OPEN else "--eye-attachments"
    order = ",".join(s.upper() for s in shapes)
    raise SettingsError(f"{origin} {slot}: cannot tell the {', '.join(shapes)} drawings apart "
                        f"from the slot's attachment names ({', '.join(candidates) or 'none'}); "
                        f"name them in that order with {flag} {order}")


def load_spine(skeleton: str | Path | SkeletonData, *, atlas: str | Path | None = None,
               images: str | Path | None = None, animation: str | None = None,
               skin: str | None = None, roles: Sequence[RoleSpec] = (),
               skip_unsupported: bool = False, canvas_size: tuple[int, int] | None = None,
               origin: tuple[float, float] | None = None, margin: float | None = None,
               background: tuple[int, int, int, int] = (0, 0, 0, 0),
               name: str | None = None) -> SpineImport:
    """Read a Spine skeleton, its images, a skin and an animation as a rig and a motion.

    Parameters
    ----------
    skeleton : path or SkeletonData
        The skeleton ``.json`` (Spine 3.7, 3.8 or 4.x), or a skeleton a reader
        has already made (`sakuga_render.spine.model.SkeletonData`).
    atlas, images : path, optional
        A ``.atlas`` file, or a folder of loose images named after the
        attachments' paths; default: ``<skeleton>.atlas``, else the skeleton's
        ``images`` folder, else ``images/`` beside it.
    animation : str, optional
        Default: the first animation (none: the setup pose, one frame).
    skin : str, optional
        The active skin; attachments it lacks come from ``default``.
    roles : sequence of RoleSpec
        Mouth and eye roles (see the module docstring).
    skip_unsupported : bool
        Render without unsupported visible features instead of refusing
        (each is named in the returned warnings).
    canvas_size, origin, margin :
        The canvas: by default the bounds of every attachment over the setup
        pose and every frame of the animation, plus ``margin`` (default 5 %
        of the larger side, at least 16 px). ``origin`` is where the world
        origin sits on the canvas (pixels, y down); with a size alone the
        content is centred.

    Raises
    ------
    SakugaError
        One line naming the file, the place and the fix.
    """
    skel = skeleton if isinstance(skeleton, SkeletonData) else read_skeleton(skeleton)
    warnings: list[str] = []
    file = skel.path
    check_geometry(skel)
    anim_name = check_animation_name(skel, animation)
    anim = _read_motion(skel, anim_name)
    active, chain = choose_skins(skel, skin)
    active_bones = _active_bones(skel, active)
    cache = _update_order(skel, active_bones, active)

    attachment_names: list[tuple[str | None, ...]] = []
    for si, slot in enumerate(skel.slots):
        table = anim.attachment_names.get(si) if anim is not None else None
        attachment_names.append(table if table is not None else (None, slot.attachment))

    # roles
    bindings, role_channels, replaced = _bind_roles(skel, anim, roles, chain, attachment_names)

    # which attachments can appear: each slot's setup attachment, the names its
    # attachment timeline switches to, and its role drawings
    used: dict[int, set[str]] = {}
    for si, slot in enumerate(skel.slots):
        can_show = {n for n in attachment_names[si] if n is not None}
        if slot.attachment is not None:
            can_show.add(slot.attachment)
        used[si] = can_show
    for b in bindings:
        if b.slot is not None:
            used[b.slot].update(b.attachments or ())

    errors: list[Issue] = []

    def report(issue: Issue, shown: bool) -> None:
        if issue.visible and shown:
            if skip_unsupported:
                warnings.append(f"{file}: skipped: {issue.text()}")
            else:
                errors.append(issue)
        else:
            warnings.append(f"{file}: warning: {issue.text()}"
                            + ("" if shown or not issue.visible else " (not shown by this "
                               "animation and skin)"))

    for issue in skel.issues:
        report(issue, True)
    if anim is not None:
        for issue in anim.issues:
            report(issue, True)

    loader = attachment_loader(skel, Path(atlas) if atlas else None,
                               Path(images) if images else None)
    unchosen = [s.name for s in skel.skins if s.name != "default"] if skin is None else []
    drawables, lookups = _drawables(skel, chain, used, loader, report, warnings, unchosen)
    if errors:
        raise SakugaError(f"{summarise_issues(errors)}; or pass --skip-unsupported to render "
                          "without them", file=file)

    motion, draw_orders = _motion(skel, anim, anim_name, replaced, role_channels)
    parameters = _role_parameters(skel, bindings, role_channels, drawables, lookups,
                                  motion.n_frames)
    stem = skel_stem(file)  # NAME.json, NAME.skel, NAME.skel.bytes
    rig = SpineRig(name or safe_name(f"{stem}_{anim_name}" if anim_name else stem), file,
                   Canvas(1, 1, FPS, background), tuple(parameters), skel.bones, skel.slots,
                   tuple(drawables), tuple(lookups), tuple(attachment_names), draw_orders,
                   tuple(active_bones), tuple(bindings), np.diag([1.0, -1.0, 1.0]),
                   tuple(dict.fromkeys([file, *loader.files()])), skel.version, skin, anim_name,
                   skel.iks, skel.transforms, cache, anim.deforms if anim is not None else (),
                   anim.sequences if anim is not None else (), skel.paths)
    if skel.physics:  # the smooth playback, simulated once from frame 0 (docs/spine.md)
        try:
            rig = replace(rig, physics=simulate(
                skel.physics, anim.physics_resets if anim is not None else (),
                skel.reference_scale, FPS, motion.channels, motion.n_frames, rig.solve_world))
        except PhysicsLimit as exc:
            raise _physics_refusal(skel.physics[exc.index], exc, file) from None
    rig = _place_on_canvas(rig, motion, canvas_size, origin, margin)
    return SpineImport(rig, motion, skel, anim, warnings)


# -- the stages of load_spine -------------------------------------------------------------------

def _read_motion(skel: SkeletonData, name: str | None) -> AnimationData | None:
    """Animation ``name`` (None: no animation), checked against the frame limit."""
    anim = read_animation(skel, name) if name is not None else None
    if anim is not None and n_frames_of(anim.duration) > MAX_FRAMES:
        raise SettingsError(f"animations.{anim.name} lasts {anim.duration:g} s, over the limit of "
                            f"{MAX_FRAMES} frames (two hours at 24 fps); shorten its last key",
                            file=skel.path)
    return anim


def choose_skins(skel: SkeletonData, skin: str | None
                 ) -> tuple[SkinData | None, list[SkinData]]:
    """``(active skin, skins searched for an attachment in order)``: the skin named ``skin``,
    then ``default`` for what it lacks. ``skin`` may combine skins, ``A,B`` (a skin of that
    very name first): their attachments, bones and constraints together, a later skin's
    attachment winning over an earlier one's for the same slot and name, as the runtimes'
    ``Skin.addSkin`` combines them."""
    file = skel.path
    default = skel.skin("default")
    active = None
    if skin is not None:
        parts = [skin] if skel.skin(skin) is not None else skin.split(",")
        chosen = []
        names = [s.name for s in skel.skins]
        for part in parts:
            found = skel.skin(part.strip())
            if found is None:
                raise SakugaError(f"--skin '{part.strip()}' is not a skin of the skeleton (skins: "
                                  f"{', '.join(names) or 'none'}){did_you_mean(part.strip(), names)}",
                                  file=file)
            chosen.append(found)
        active = chosen[0] if len(chosen) == 1 else _combined_skin(chosen)
    elif default is None and skel.skins:
        names = [s.name for s in skel.skins]
        raise SakugaError(f"the skeleton has no 'default' skin; choose one with --skin (skins: "
                          f"{', '.join(names)})", file=file)
    if active is not None:
        chain = [active] + ([default] if default is not None and default is not active else [])
    else:
        chain = [default] if default is not None else []
    return active, chain


def _combined_skin(skins: Sequence[SkinData]) -> SkinData:
    """Skins worn together (``--skin A,B``): the later one's attachment wins a key."""
    attachments: dict = {}
    bones: list[int] = []
    for s in skins:
        attachments.update(s.attachments)
        bones += [b for b in s.bones if b not in bones]
    return SkinData(",".join(s.name for s in skins), attachments, tuple(bones),
                    skins[-1].where, frozenset().union(*(s.constraints for s in skins)))


def _active_bones(skel: SkeletonData, active: SkinData | None) -> list[bool]:
    """Which bones are active: those no skin requires, and the active skin's with their
    parents."""
    active_bones = [not b.skin_required for b in skel.bones]
    for bi in active.bones if active is not None else ():
        while bi >= 0:
            active_bones[bi] = True
            bi = skel.bones[bi].parent_index
    return active_bones


def _update_order(skel: SkeletonData, active_bones: Sequence[bool], active: SkinData | None
                  ) -> tuple[tuple[str, int], ...]:
    """The update cache (`constraints.update_cache`); empty without constraints."""
    if not (skel.iks or skel.transforms or skel.paths or skel.physics):
        return ()
    path_bones = []
    for c in skel.paths:  # the bones the target slot's path attachments read (all skins)
        bone = skel.slots[c.target].bone
        read = [bone]
        for s in skel.skins:
            for (si, _), a in s.attachments.items():
                if si != c.target or a.kind != "path":
                    continue
                geo = mesh_geometry(a, 0.0, 0.0, (a.skin, si, a.key))
                read += [bone] if geo.bones is None else [int(b) for b in geo.bones]
        path_bones.append(read)
    cache, _, _ = update_cache([b.parent_index for b in skel.bones], active_bones, skel.iks,
                               skel.transforms, active.constraints if active is not None
                               else frozenset(), skel.paths, path_bones, skel.physics)
    return cache


def _drawables(skel: SkeletonData, chain: Sequence[SkinData], used: Mapping[int, set[str]],
               loader: AttachmentLoader, report, warnings: list[str],
               unchosen: Sequence[str] = ()) -> tuple[list[tuple[Drawable, ...]], list[dict]]:
    """Per slot, the drawables of the attachments the skins in ``chain`` give it (the first
    skin that has a key wins) and the lookup key -> index; an image a shown attachment
    needs and ``loader`` lacks is an error, one a hidden attachment needs a warning.
    ``unchosen``: no skin was chosen and the skeleton has these others, so the attachments
    no skin in use has are told in one line naming them."""
    file = skel.path
    lacking: list[tuple[str, str]] = []

    def resolve(slot: int, name: str) -> AttachmentData | None:
        for s in chain:
            a = s.attachments.get((slot, name))
            if a is not None:
                return a
        return None

    drawables: list[tuple[Drawable, ...]] = []
    lookups: list[dict] = []
    for si, slot in enumerate(skel.slots):
        items: list[Drawable] = []
        lookup: dict[str, int] = {}
        keys: list[str] = []
        for s in chain:
            keys.extend(k for (i, k) in s.attachments if i == si and k not in keys)
        for key in keys:
            att = resolve(si, key)
            assert att is not None
            shown = key in used[si]
            att_issue = attachment_issue(att)
            if att_issue is not None:
                report(att_issue, shown)
                continue
            if att.kind == "path":
                geo = mesh_geometry(att, 0.0, 0.0, (att.skin, si, key))
                lookup[key] = len(items)
                items.append(Drawable(key, att.name, att.where, None, np.eye(3), att.color, 1.0,
                                      geo, path=(att.closed, att.constant_speed, att.lengths)))
                continue
            if att.kind == "clipping" and len(att.uvs) < 6:  # as the runtimes (clipStart) do
                if shown:
                    warnings.append(f"{file}: warning: {att.where} is a clipping polygon of "
                                    f"{len(att.uvs) // 2} vertices: it clips nothing")
                continue
            if att.kind == "clipping":
                end = skel.slot_index(att.end) if att.end in {s.name for s in skel.slots} else -1
                geo = mesh_geometry(att, 0.0, 0.0, (att.skin, si, key))
                lookup[key] = len(items)
                items.append(Drawable(key, att.name, att.where, None, np.eye(3), att.color, 1.0,
                                      geo, end))
                continue
            paths = [att.path] if att.seq is None else [
                sequence_path(att.path, att.seq, i) for i in range(att.seq[0])]
            made: list[Drawable] | None = []
            for path in paths:
                region = loader.region(path, att.where)
                if region is None:
                    msg = f"{att.where} {loader.missing(path)}"
                    if shown:
                        raise ImageError(msg, file=file)
                    warnings.append(f"{file}: warning: {msg} (not shown by this animation)")
                    made = None
                    break
                if region.original_width <= 0 or region.original_height <= 0:
                    raise ImageError(f"region '{region.name}' has no size; export the atlas again",
                                     file=loader.where)
                mesh = None
                if att.kind in ("mesh", "linkedmesh"):
                    mesh = _mesh_of(skel, att, si, key, region)
                    local, density = np.eye(3), 1.0
                else:
                    local = drawable_local(att, region)
                    density = max(math.hypot(local[0, 0], local[1, 0]), math.hypot(local[0, 1],
                                                                                   local[1, 1]))
                assert made is not None  # set to None only just before a break
                made.append(Drawable(key, att.name, att.where, region, local, att.color,
                                     density, mesh, skin=att.skin))
            if made is None:
                continue
            lookup[key] = len(items)
            if att.seq is not None:  # the frames follow the first one
                frames = tuple(range(len(items), len(items) + len(made)))
                made[0] = replace(made[0], frames=frames, seq_setup=att.seq[3])
            items.extend(made)
        for missing in sorted(used[si] - set(keys)):
            if unchosen:
                lacking.append((slot.name, missing))
                continue
            warnings.append(f"{file}: warning: slot '{slot.name}' shows attachment '{missing}', "
                            "which no skin in use has (the slot draws nothing then, as in Spine)")
        drawables.append(tuple(items))
        lookups.append(lookup)
    if lacking:  # no skin chosen: the skins there are, named once
        if len(lacking) <= 3:
            warnings.extend(f"{file}: warning: slot '{s}' shows attachment '{m}', which no skin "
                            "in use has (the slot draws nothing then, as in Spine)"
                            for s, m in lacking)
        listed = ", ".join(f"{s}: {m}" for s, m in lacking[:3]) + (
            ", ..." if len(lacking) > 3 else "")
        warnings.append(f"{file}: warning: no --skin chosen, and {len(lacking)} attachment(s) the "
                        f"slots show are in no skin in use ({listed}); the skeleton's skins: "
                        f"{', '.join(unchosen)} (choose one with --skin NAME, or wear several "
                        "with --skin A,B)")
    return drawables, lookups


def _motion(skel: SkeletonData, anim: AnimationData | None, anim_name: str | None,
            replaced: set[Target], role_channels: list
            ) -> tuple[SpineMotion, tuple[tuple[int, ...], ...]]:
    """The motion (the animation's channels, the roles' in place of those they replace) and
    the draw orders its draw-order channel indexes; no animation: the setup pose, one frame."""
    if anim is not None:
        channels = [c for c in anim.channels if c.target not in replaced] + role_channels
        n_frames = n_frames_of(anim.duration)
        draw_orders = anim.draw_orders
        duration = anim.duration
    else:
        channels, n_frames, duration = [], 1, 0.0
        draw_orders = (tuple(range(len(skel.slots))),)
    return (SpineMotion(anim_name or "setup", skel.path, n_frames, tuple(channels), duration),
            draw_orders)


def _role_parameters(skel: SkeletonData, bindings: Sequence[RoleBinding], role_channels: list,
                     drawables: Sequence[tuple[Drawable, ...]], lookups: Sequence[dict],
                     n_frames: int) -> list[Parameter]:
    """The rig's parameters: one per role, with its range and setup value."""
    parameters = []
    for b in bindings:
        if b.slot is not None:
            setup = skel.slots[b.slot].attachment
            default_v = (ROLE_LEVELS[b.attachments.index(setup)]  # type: ignore[union-attr]
                         if setup in (b.attachments or ()) else
                         (0.0 if b.role is Role.MOUTH_OPEN else 1.0))
            if b.frames is not None:  # a sequence role: the level of the setup frame
                di = lookups[b.slot].get(b.attachments[0])  # type: ignore[index]
                first = drawables[b.slot][di].seq_setup if di is not None else -1
                default_v = ROLE_LEVELS[b.frames.index(first)] if first in b.frames else \
                    (0.0 if b.role is Role.MOUTH_OPEN else 1.0)
            vowel = dict((a, v) for v, a in b.vowels).get(setup or "")
            if vowel is not None:  # the setup pose shows a vowel drawing: its level
                default_v = ROLE_LEVELS[SHAPE_ORDER.index(Vowel(vowel).shape)]
            parameters.append(Parameter(b.parameter, 0.0, 1.0, default_v, b.role,
                                        tuple(v for v, _ in b.vowels)))
        else:
            ch = next(c for c in role_channels if c.target.name == b.parameter)
            v = ch.evaluate(np.arange(n_frames, dtype=np.float64))
            lo, hi = float(v.min()), float(v.max())
            setup = getattr(skel.bones[b.bone].setup, b.prop)  # type: ignore[index,arg-type]
            lo, hi = min(lo, setup), max(hi, setup)
            if hi <= lo:
                hi = lo + 1.0
            parameters.append(Parameter(b.parameter, lo, hi, float(setup), b.role))
    return parameters


def _physics_refusal(c: PhysicsData, exc: PhysicsLimit, file: Path) -> SakugaError:
    """The one-line refusal of a physics constraint `simulate` cannot play."""
    if exc.frame is None:
        return SchemaError(
            f"the physics constraint '{c.name}' steps {exc.steps:.3g} times a frame (fps "
            f"{1 / c.step:g} at {FPS} fps), over the limit of {MAX_PHYSICS_STEPS_PER_FRAME}; "
            f"give it an fps of at most {MAX_PHYSICS_STEPS_PER_FRAME * FPS} (Spine's default "
            "is 60)", file=file)
    return SchemaError(
        f"the physics constraint '{c.name}' diverges at frame {exc.frame} (strength "
        f"{c.strength:g}, mass {1 / c.mass_inverse:g}, damping {c.damping:g}): its spring "
        "leaves the finite numbers; lower its strength or raise its mass", file=file)


def check_geometry(skel: SkeletonData) -> None:
    """Refuse, in one line, any skin's mesh, path or clipping polygon whose vertex data does
    not fit (`sakuga_render.io.spine.mesh.vertices_problem`), before anything uses it."""
    for s in skel.skins:
        for a in s.attachments.values():
            if a.kind in ("mesh", "path", "clipping"):
                problem = vertices_problem(a, len(skel.bones))
                if problem is not None:
                    raise SchemaError(f"{a.where}{problem}", file=skel.path)


def _mesh_of(skel: SkeletonData, att: AttachmentData, slot: int, key: str, region: Region
             ) -> MeshGeometry:
    """A mesh's (or a linked mesh's) geometry, checked against the skeleton."""
    geo, deform_key = att, (att.skin, slot, key)
    if att.kind == "linkedmesh":
        owner = skel.skin(att.parent_skin or "default")
        parent = owner.attachments.get((slot, att.parent)) if owner is not None else None
        if parent is None or parent.kind != "mesh":
            raise ReferenceError_(f"{att.where}.parent '{att.parent}' is not a mesh of slot "
                                  f"'{skel.slots[slot].name}' in skin "
                                  f"'{att.parent_skin or 'default'}'; link the mesh to one",
                                  file=skel.path)
        geo = parent
        if att.timelines:
            deform_key = (parent.skin, slot, parent.key)
    return mesh_geometry(geo, region.original_width, region.original_height, deform_key)


def _bind_roles(skel: SkeletonData, anim: AnimationData | None, roles: Sequence[RoleSpec],
                chain, attachment_names) -> tuple[list[RoleBinding], list, set[Target]]:
    bindings: list[RoleBinding] = []
    channels: list = []
    replaced: set[Target] = set()
    seen: dict[str, str] = {}
    slots = {s.name: i for i, s in enumerate(skel.slots)}
    bones = {b.name: i for i, b in enumerate(skel.bones)}
    for spec in roles:
        label = spec.label
        if label in seen:
            raise SettingsError(f"{spec.origin} {label}: already given a role by {seen[label]}")
        seen[label] = spec.origin
        if spec.slot is not None:
            if spec.slot not in slots:
                raise ReferenceError_(f"{spec.origin} {spec.slot}: not a slot of the skeleton "
                                      f"(slots: {', '.join(slots)}){did_you_mean(spec.slot, slots)}",
                                      file=skel.path)
            si = slots[spec.slot]
            candidates = []
            sequences: dict[str, AttachmentData] = {}
            for s in chain:
                for (i, k), a in s.attachments.items():
                    if i == si and a.kind == "region" and k not in candidates:
                        candidates.append(k)
                    if i == si and a.seq is not None and a.kind in ("region", "mesh"):
                        sequences.setdefault(k, a)
            seq_att = _sequence_role_attachment(spec, skel.slots[si], candidates, sequences)
            if seq_att is not None:
                binding, channel = _bind_sequence_role(spec, skel, si, seq_att, anim,
                                                       attachment_names[si])
                bindings.append(binding)
                if channel is not None:
                    channels.append(channel)
                    replaced.add(channel.sequence.target)
                continue
            vowels = (vowel_attachments(candidates) if spec.role is Role.MOUTH_OPEN
                      else ())
            if spec.attachments is not None:
                names = tuple(spec.attachments)
                if len(names) != 3:
                    raise SettingsError(f"{spec.origin}: give three attachment names "
                                        f"({', '.join(ROLE_SHAPES[spec.role])}), got {len(names)}")
                for n in names:
                    if n not in candidates:
                        raise SettingsError(f"{spec.origin}: '{n}' is not an attachment of slot "
                                            f"'{spec.slot}' (attachments: "
                                            f"{', '.join(candidates) or 'none'})"
                                            f"{did_you_mean(n, candidates)}")
            else:
                try:
                    names = _infer_attachments(spec.role, spec.slot, candidates, spec.origin)
                except SettingsError:
                    # a slot of vowel mouths only: its three shapes are vowels
                    if not vowels:
                        raise
                    only = dict(vowels)
                    closed, mid, opened = (next(only[v] for v in vs if v in only)
                                           for vs in _VOWEL_STAND_INS)
                    names = (closed, mid, opened)
            bindings.append(RoleBinding(spec.slot, spec.role, slot=si, attachments=names,
                                        vowels=vowels))
            target = Target("part", spec.slot, "attachment")
            base = next((c for c in anim.channels if c.target == target), None) if anim else None
            if base is not None:
                assert anim is not None  # base is one of its channels
                table = attachment_names[si]
                shown_idx = {int(v) for v in base.raw}
                if base.times[0] > 0:
                    shown_idx.add(int(base.setup))  # the setup attachment shows before the first key
                levels = []
                vowel_names = dict((a, v) for v, a in vowels)
                for k, n in enumerate(table):
                    if n in names:
                        levels.append(ROLE_LEVELS[names.index(n)])
                    elif n in vowel_names:  # a vowel drawing keyed by the animator: its level
                        levels.append(ROLE_LEVELS[SHAPE_ORDER.index(Vowel(vowel_names[n]).shape)])
                    elif k not in shown_idx:
                        levels.append(0.0)  # a table entry the animation never shows
                    else:
                        shown = "no attachment" if n is None else f"attachment '{n}'"
                        drawings = ", ".join(f"{sh} '{a}'" for sh, a in zip(ROLE_SHAPES[spec.role],
                                                                           names))
                        raise SettingsError(
                            f"{spec.origin} {spec.slot}: the animation '{anim.name}' shows "
                            f"{shown} in the slot ({base.where}), which is none of its three "
                            f"drawings ({drawings}); key only those three in the slot's "
                            "attachment timeline")
                channels.append(RoleChannel(Target("parameter", spec.slot), base, tuple(levels)))
                replaced.add(target)
        else:
            text = spec.bone_value or ""
            bone, _, prop = text.rpartition(".")
            if bone not in bones or prop not in ("x", "y", "rotation", "scaleX", "scaleY",
                                                 "shearX", "shearY"):
                raise SettingsError(f"{spec.origin} {text}: expected BONE.PROPERTY with a bone of "
                                    f"the skeleton and a property x, y, rotation, scaleX, scaleY, "
                                    f"shearX or shearY{did_you_mean(bone, bones)}")
            target = Target("bone", bone, prop)
            base = next((c for c in anim.channels if c.target == target), None) if anim else None
            if base is None:
                raise SettingsError(f"{spec.origin} {text}: the animation does not animate "
                                    f"{text}; choose a bone value it keys")
            bindings.append(RoleBinding(text, spec.role, bone=bones[bone], prop=prop))
            channels.append(replace(base, target=Target("parameter", text)))
            replaced.add(target)
    return bindings, channels, replaced


def _sequence_role_attachment(spec: RoleSpec, slot: SlotData, regions: Sequence[str],
                              sequences: Mapping[str, AttachmentData]) -> AttachmentData | None:
    """The image sequence a slot role switches the frames of, or None for an attachment role.

    A sequence role is asked for with ``frames``, or implied when the slot's only
    attachment is a sequence (then no three attachments could be named)."""
    flag = "--mouth-frames" if spec.role is Role.MOUTH_OPEN else "--eye-frames"
    if spec.frames is None:
        only = [k for k in dict.fromkeys([*regions, *sequences])]
        if spec.attachments is not None or len(only) != 1 or only[0] not in sequences:
            return None
    elif spec.attachments is not None:
        raise SettingsError(f"{spec.origin} {spec.slot}: give the three attachments or the "
                            f"three sequence frames ({flag}), not both")
    if not sequences:
        raise SettingsError(f"{spec.origin} {spec.slot}: {flag} needs a slot whose attachment is "
                            "an image sequence; the slot has none (name three attachments instead)")
    if len(sequences) > 1 and slot.attachment not in sequences:
        raise SettingsError(f"{spec.origin} {spec.slot}: the slot has several image sequences "
                            f"({', '.join(sequences)}) and shows none of them in the setup pose; "
                            "make the mouth or eye sequence the slot's setup attachment")
    setup = sequences.get(slot.attachment) if slot.attachment is not None else None
    return setup if setup is not None else next(iter(sequences.values()))


def _bind_sequence_role(spec: RoleSpec, skel: SkeletonData, si: int, att: AttachmentData,
                        anim: AnimationData | None, names: Sequence[str | None]
                        ) -> tuple[RoleBinding, SequenceRoleChannel | None]:
    """A sequence role's binding and its smooth channel (None without a sequence timeline).

    The slot shows what its attachment timeline ``names`` (or its setup attachment) says;
    a slot that never shows the sequence is refused (the role would drive nothing), and
    only the frames shown while the sequence is in the slot must be the role's three."""
    assert att.seq is not None and spec.slot is not None
    count, setup = att.seq[0], att.seq[3]
    flag = "--mouth-frames" if spec.role is Role.MOUTH_OPEN else "--eye-frames"
    shapes = ROLE_SHAPES[spec.role]
    frames = spec.frames
    if frames is None:
        if count != 3:
            raise SettingsError(f"{spec.origin} {spec.slot}: its sequence '{att.key}' has "
                                f"{count} frames; name the {', '.join(shapes)} frames (0-based) "
                                f"with {flag} {','.join(s.upper() for s in shapes)}")
        frames = (0, 1, 2)
    frames = (int(frames[0]), int(frames[1]), int(frames[2]))
    bad = [f for f in frames if not 0 <= f < count]
    if bad or len(set(frames)) != 3:
        raise SettingsError(f"{spec.origin} {spec.slot}: frames {','.join(map(str, frames))} "
                            f"are not three different frames of the sequence '{att.key}' "
                            f"(frames 0..{count - 1})")
    binding = RoleBinding(spec.slot, spec.role, slot=si, attachments=(att.key, att.key, att.key),
                          frames=frames, skin=att.skin)
    n = n_frames_of(anim.duration) if anim is not None else 1
    times = np.arange(n, dtype=np.float64) / FPS
    base = next((c for c in anim.channels if c.target == Target("part", spec.slot, "attachment")),
                None) if anim is not None else None
    in_slot = [names[int(round(i))] for i in base.at_seconds(times)] if base is not None \
        else [skel.slots[si].attachment] * n
    if att.key not in in_slot:
        what = f"the animation '{anim.name}'" if anim is not None else "the setup pose"
        shown = sorted({"no attachment" if a is None else f"'{a}'" for a in in_slot})
        where = base.where if base is not None else f"slots[{si}].attachment"
        raise SettingsError(f"{spec.origin} {spec.slot}: {what} never shows the sequence "
                            f"'{att.key}' in the slot (it shows {', '.join(shown)}: {where}); "
                            "show it in the setup pose or the slot's attachment timeline, or "
                            "give the role to another slot", file=skel.path)
    seq = next((q for q in (anim.sequences if anim is not None else ())
                if (q.skin, q.slot, q.key) == (att.skin, si, att.key)), None)
    if seq is None or anim is None:
        return binding, None
    levels = tuple(ROLE_LEVELS[frames.index(k)] if k in frames else 0.0 for k in range(count))
    probe = SequenceRoleChannel(Target("parameter", spec.slot), seq, count, setup, levels, ())
    shown_frames = [probe.frame_at(t) for t in times]
    stray = sorted({k for k, a in zip(shown_frames, in_slot) if k not in frames and a == att.key})
    if stray:
        drawings = ", ".join(f"{sh} {k}" for sh, k in zip(shapes, frames))
        raise SettingsError(f"{spec.origin} {spec.slot}: the animation '{anim.name}' shows frame "
                            f"{stray[0]} of the sequence '{att.key}' ({seq.where}), which is none "
                            f"of its three drawings ({drawings}); key only those frames or name "
                            f"them with {flag}")
    changes = tuple(float(f) for f in range(n) if f == 0 or shown_frames[f] != shown_frames[f - 1])
    return binding, replace(probe, key_frames=changes)


def _place_on_canvas(rig: SpineRig, motion: SpineMotion, size, origin, margin) -> SpineRig:
    """Choose the canvas and the world -> canvas matrix (see `load_spine`)."""
    if size is not None and origin is not None:
        w, h = size
        ox, oy = origin
    else:
        lo, hi = content_bounds(rig, motion)
        if size is not None:
            w, h = size
            ox = w / 2 - (lo[0] + hi[0]) / 2
            oy = h / 2 + (lo[1] + hi[1]) / 2
        else:
            m = margin if margin is not None else max(16.0, 0.05 * max(hi[0] - lo[0],
                                                                       hi[1] - lo[1]))
            w = int(math.ceil(hi[0] - lo[0] + 2 * m))
            h = int(math.ceil(hi[1] - lo[1] + 2 * m))
            w, h = w + w % 2, h + h % 2
            ox = (w - (hi[0] - lo[0])) / 2 - lo[0]
            oy = (h - (hi[1] - lo[1])) / 2 + hi[1]
            if origin is not None:
                ox, oy = origin
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise SettingsError(f"the canvas would be {w}x{h} pixels (limit 16384); give --canvas WxH "
                            "and --origin X,Y")
    to_canvas = np.array([[1.0, 0.0, ox], [0.0, -1.0, oy], [0.0, 0.0, 1.0]])
    return replace(rig, canvas=replace(rig.canvas, width=int(w), height=int(h)),
                   to_canvas=to_canvas)


def content_bounds(rig: SpineRig, motion: SpineMotion) -> tuple[np.ndarray, np.ndarray]:
    """World-space (y up) bounds of every drawn attachment over the setup pose and the
    animation's frames (sampled smooth, every frame)."""
    probe = replace(rig, to_canvas=np.eye(3))
    frames = np.arange(motion.n_frames, dtype=np.float64)
    curves = {c.target: c.evaluate(frames) for c in motion.channels}
    lo = np.array([np.inf, np.inf])
    hi = -lo
    for f in [None, *range(motion.n_frames)]:
        values = {} if f is None else {t: float(v[f]) for t, v in curves.items()}
        for part in probe.pose(values).parts:
            if part.mesh is not None:
                if not len(part.mesh.points):
                    continue
                lo = np.minimum(lo, part.mesh.points.min(axis=0))
                hi = np.maximum(hi, part.mesh.points.max(axis=0))
                continue
            d = probe.drawables[probe.slot_index(part.name)][part.drawing]
            assert d.region is not None  # a part is posed only for a drawable with pixels
            ow, oh = d.region.original_width, d.region.original_height
            pts = np.array([[0, 0, 1], [ow, 0, 1], [0, oh, 1], [ow, oh, 1]]) @ part.matrix.T
            lo = np.minimum(lo, pts[:, :2].min(axis=0))
            hi = np.maximum(hi, pts[:, :2].max(axis=0))
    if not np.isfinite(lo).all():
        return np.array([-32.0, -32.0]), np.array([32.0, 32.0])
    return lo, hi
