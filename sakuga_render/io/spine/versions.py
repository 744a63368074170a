"""What each Spine editor version writes differently in its skeleton JSON: one `Dialect` each.

The JSON reader (`sakuga_render.io.spine.json_reader`) reads every version
with the same code; wherever versions differ it asks the file's `Dialect`
(chosen by `dialect_of` from ``skeleton.spine``), so each difference is
stated here once:

========  ===============================================================
3.7       skins as a dict ``{skin: {slot: {key: attachment}}}``; curves
          ``[c1, c2, c3, c4]`` (normalised); path timelines under
          ``paths``
3.8       skins as a list; curves ``curve: c1`` with ``c2``, ``c3``,
          ``c4`` beside it; path timelines under ``path``
3.x       rotate keys ``angle`` turning the short way; ``rotateMix`` /
          ``translateMix`` / ``scaleMix`` / ``shearMix``; ``color`` and
          ``twoColor`` slot timelines; ``deform.SKIN.SLOT.ATTACHMENT``
          with curves over the key fraction; path keys ``position`` /
          ``spacing``; a fixed position on a constant-speed path is
          scaled from the written ``lengths`` to the path's length; a
          stretching two-bone IK keeps its child's y offset
4.0       Bezier control points per value (absolute); ``value`` keys;
          per-axis bone timelines; ``mixRotate``, ``mixX``, ``mixY``...;
          ``rgba``, ``rgb``, ``alpha``, ``rgba2``, ``rgb2``; deform
          timelines still under ``deform.SKIN.SLOT.ATTACHMENT``
4.1       deform and sequence timelines under
          ``attachments.SKIN.SLOT.ATTACHMENT.deform`` / ``.sequence``
4.2       ``inherit`` (was ``transform``) and its timeline; physics
          constraints and timelines; ``referenceScale``
4.3       one ``constraints`` list, each with its ``type``, in update order
          (no ``order``); a transform constraint's ``source``, its
          ``localSource`` / ``localTarget`` / ``additive`` and its
          ``properties`` mapping; a path constraint's ``slot``; an IK
          constraint's ``scaleY`` mode (was ``uniform``); a linked mesh's
          ``source`` (was ``parent``); a transform key's ``mixScaleY``
          defaults to 1 (was its ``mixScaleX``); physics drawn between its
          last two steps, its ``scaleY`` mode, ``inertia`` and ``damping``
          defaulting to 0.5 and 0.85 (were 1), a physics ``mix`` key to 1
          (was 0); a bone a constraint moved gets its local values back
          whole (`sakuga_render.spine.constraints`, ``exact_locals``)
========  ===============================================================

4.3's transform constraints (any property mapped to any other, scaled,
offset, clamped; local or world source and bones) are posed as spine-core
4.3 poses them (`sakuga_render.spine.constraints`). What 4.3 has and this
reader does not pose is refused in one line naming it (`json_reader`):
sliders, IK's ``volume`` stretch, an inverse clipping polygon, a linked mesh whose source is
in another slot; a 4.3 slider or draw order folder timeline is named. A
version before 3.7 or after 4.3 is refused naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from ...errors import SchemaError

_BONE_3 = {"rotate": ("rotation",), "translate": ("x", "y"), "scale": ("scaleX", "scaleY"),
           "shear": ("shearX", "shearY")}
_BONE_4 = {**_BONE_3, "translatex": ("x",), "translatey": ("y",), "scalex": ("scaleX",),
           "scaley": ("scaleY",), "shearx": ("shearX",), "sheary": ("shearY",)}
#: colour timelines: name -> (key field, components, has a dark colour, values per key)
_COLOUR_3 = {"color": ("color", "rgba", False, 4), "twoColor": ("light", "rgba", True, 7)}
_COLOUR_4 = {"rgba": ("color", "rgba", False, 4), "rgb": ("color", "rgb", False, 3),
             "alpha": ("value", "a", False, 1), "rgba2": ("light", "rgba", True, 7),
             "rgb2": ("light", "rgb", True, 6)}
_ATTACHMENT = ("type", "name", "path", "color", "sequence")
_MESH = _ATTACHMENT + ("uvs", "triangles", "vertices", "hull", "edges", "width", "height")
_LINKED = _ATTACHMENT + ("parent", "skin", "timelines", "deform", "width", "height")
_POLYGON = _ATTACHMENT + ("vertexCount", "vertices")
_CONSTRAINT = ("name", "order", "skin")
_MIXES_3 = ("rotateMix", "translateMix", "scaleMix", "shearMix")
_MIXES_4 = ("mixRotate", "mixX", "mixY", "mixScaleX", "mixScaleY", "mixShearY")
#: The fields of each object of a skeleton JSON (3.7 to 4.2): what the runtimes read, and what
#: the editor writes for itself (``hash``, ``audio``, ``fps``, a bone's ``color`` and
#: ``icon``, a mesh's ``hull``, ``edges``, ``width`` and ``height``). Any other field is
#: reported (`json_reader`), not dropped silently.
FIELDS: dict[str, tuple[str, ...]] = {
    "skeleton": ("spine", "hash", "x", "y", "width", "height", "images", "audio", "fps",
                 "referenceScale"),
    "bone": ("name", "parent", "length", "x", "y", "rotation", "scaleX", "scaleY", "shearX",
             "shearY", "transform", "inherit", "skin", "color", "icon", "visible"),
    "slot": ("name", "bone", "color", "dark", "attachment", "blend", "visible"),
    "skin": ("name", "attachments", "bones", "ik", "transform", "path", "physics", "color"),
}
#: What 4.3 adds to `FIELDS` (the bone icon's size and turn are the editor's).
FIELDS_43: dict[str, tuple[str, ...]] = {
    "skeleton": FIELDS["skeleton"], "slot": FIELDS["slot"],
    "bone": FIELDS["bone"] + ("iconSize", "iconRotation"),
    "skin": FIELDS["skin"] + ("slider",),
}
CONSTRAINT_FIELDS: dict[str, tuple[str, ...]] = {
    "ik": _CONSTRAINT + ("bones", "target", "mix", "softness", "bendPositive", "compress",
                         "stretch", "uniform"),
    "transform": _CONSTRAINT + ("bones", "target", "rotation", "x", "y", "scaleX", "scaleY",
                                "shearY", "local", "relative") + _MIXES_3 + _MIXES_4,
    "path": _CONSTRAINT + ("bones", "target", "positionMode", "spacingMode", "rotateMode",
                           "rotation", "position", "spacing") + _MIXES_3 + _MIXES_4[:3],
    "physics": _CONSTRAINT + ("bone", "x", "y", "rotate", "scaleX", "shearX", "limit", "fps",
                              "inertia", "strength", "damping", "mass", "wind", "gravity", "mix",
                              "inertiaGlobal", "strengthGlobal", "dampingGlobal", "massGlobal",
                              "windGlobal", "gravityGlobal", "mixGlobal"),
}
#: The fields of each kind of constraint in 4.3's ``constraints`` list.
CONSTRAINT_FIELDS_43: dict[str, tuple[str, ...]] = {
    "ik": ("type", "name", "skin", "bones", "target", "scaleY", "mix", "softness",
           "bendPositive", "compress", "stretch"),
    "transform": ("type", "name", "skin", "bones", "source", "localSource", "localTarget",
                  "additive", "clamp", "properties", "rotation", "x", "y", "scaleX", "scaleY",
                  "shearY") + _MIXES_4,
    "path": ("type", "name", "skin", "bones", "slot", "positionMode", "spacingMode",
             "rotateMode", "rotation", "position", "spacing") + _MIXES_4[:3],
    "physics": ("type", "name", "skin", "bone", "x", "y", "rotate", "scaleX", "scaleY",
                "shearX", "limit", "fps", "inertia", "strength", "damping", "mass", "wind",
                "gravity", "mix", "inertiaGlobal", "strengthGlobal", "dampingGlobal",
                "massGlobal", "windGlobal", "gravityGlobal", "mixGlobal"),
    "slider": ("type", "name", "skin", "additive", "loop", "mix", "bone", "property", "from",
               "to", "scale", "max", "local", "time", "animation"),
}
ATTACHMENT_FIELDS: dict[str, tuple[str, ...]] = {
    "region": _ATTACHMENT + ("x", "y", "rotation", "scaleX", "scaleY", "width", "height"),
    "mesh": _MESH, "skinnedmesh": _MESH, "weightedmesh": _MESH, "linkedmesh": _LINKED,
    "boundingbox": _POLYGON, "clipping": _POLYGON + ("end",),
    "path": _POLYGON + ("closed", "constantSpeed", "lengths"),
    "point": _ATTACHMENT + ("x", "y", "rotation"),
}
ATTACHMENT_FIELDS_43 = {**ATTACHMENT_FIELDS, "linkedmesh": _LINKED + ("source", "slot"),
                        "mesh": _MESH + ("source", "slot", "skin", "timelines"),
                        "clipping": _POLYGON + ("end", "convex", "inverse")}
_TOP_LEVEL = ("skeleton", "bones", "slots", "ik", "transform", "path", "skins", "events",
              "animations")


@dataclass(frozen=True)
class Dialect:
    """One editor version's JSON layout (see the module docstring)."""

    version: tuple[int, int]
    skins_as_dict: bool = False
    #: ``"array"`` (3.7 ``[c1..c4]``), ``"c2c3c4"`` (3.8) or ``"per value"`` (4.x absolute points)
    curves: str = "per value"
    inherit_key: str = "transform"
    #: the key of a rotate timeline's value (3.x ``angle``); 3.x turns the short way between keys
    rotate_key: str = "value"
    bone_timelines: dict | None = None
    colour_timelines: dict | None = None
    split_mixes: bool = True  # mixRotate, mixX, mixY... (3.x: rotateMix, translateMix...)
    path_section: str = "path"  # the animation's path constraint timelines
    #: the value key of ``position`` / ``spacing`` path keys (None: the timeline's name)
    path_value_key: str | None = "value"
    #: deform timelines: ``"deform"`` (deform.SKIN.SLOT.ATTACHMENT) or ``"attachments"``
    #: (attachments.SKIN.SLOT.ATTACHMENT.deform, with sequence timelines beside them)
    deform_section: str = "attachments"
    physics: bool = False
    inherit_timeline: bool = False
    #: 3.x: a fixed path position along a constant-speed path is scaled from the written
    #: lengths to the path's length (`PathData.fixed_position_of_lengths`)
    fixed_path_position_of_lengths: bool = False
    #: 4.3: the constraints in one ``constraints`` list, each with its ``type``, in update
    #: order; a transform constraint's ``source`` and a path constraint's ``slot`` (were
    #: ``target``), IK's ``scaleY`` mode, a linked mesh's ``source`` (was ``parent``)
    constraints_list: bool = False
    #: a transform key's ``mixScaleY`` defaults to its ``mixScaleX`` (4.3: to 1)
    key_mix_scale_y_of_x: bool = True
    #: fields an animation of this version may have that this reader does not read (named)
    unread_sections: tuple[str, ...] = ()
    #: fields of an animation that change no pose and are read silently (4.3: the editor's
    #: ``color`` of the animation, which a 4.3 binary export keeps with its nonessential data)
    editor_animation_fields: tuple[str, ...] = ()
    #: a physics constraint's ``inertia`` and ``damping`` when not written (4.3: 0.5, 0.85)
    physics_defaults: tuple[float, float] = (1.0, 1.0)
    #: a physics ``mix`` key's value when not written (4.3: 1)
    physics_mix_key: float = 0.0
    #: 4.3: physics drawn between its last two steps (`PhysicsData.lag`), ``scaleY`` modes
    physics_lag: bool = False

    @property
    def linked_mesh_key(self) -> str:
        """The field naming a linked mesh's source mesh."""
        return "source" if self.constraints_list else "parent"

    def target_key(self, kind: str) -> str:
        """The field naming what a constraint of ``kind`` follows (``ik``, ``transform``,
        ``path``)."""
        if self.constraints_list and kind != "ik":
            return "source" if kind == "transform" else "slot"
        return "target"

    @property
    def fields(self) -> dict[str, tuple[str, ...]]:
        return FIELDS_43 if self.constraints_list else FIELDS

    @property
    def attachment_fields(self) -> dict[str, tuple[str, ...]]:
        return ATTACHMENT_FIELDS_43 if self.constraints_list else ATTACHMENT_FIELDS

    @property
    def is_3x(self) -> bool:
        return self.version[0] == 3

    @property
    def normalised_curves(self) -> bool:
        """Curves written between each key's values (3.x), not as absolute control points."""
        return self.curves != "per value"

    @property
    def top_level(self) -> tuple[str, ...]:
        return _TOP_LEVEL + (("physics",) if self.physics else ())

    @property
    def animation_sections(self) -> tuple[str, ...]:
        """The fields an animation may have (``events`` change no pose: read, not drawn)."""
        out = ("bones", "slots", "ik", "transform", self.path_section, self.deform_section,
               "drawOrder", "draworder", "events")
        return (out + (("physics",) if self.physics else ()) + self.unread_sections
                + self.editor_animation_fields)


_38 = Dialect((3, 8), curves="c2c3c4", rotate_key="angle", bone_timelines=_BONE_3,
              colour_timelines=_COLOUR_3, split_mixes=False, path_value_key=None,
              deform_section="deform", fixed_path_position_of_lengths=True)
_41 = Dialect((4, 1), bone_timelines=_BONE_4, colour_timelines=_COLOUR_4)
DIALECTS = {
    (3, 7): replace(_38, version=(3, 7), skins_as_dict=True, curves="array", path_section="paths"),
    (3, 8): _38,
    (4, 0): replace(_41, version=(4, 0), deform_section="deform"),
    (4, 1): _41,
    (4, 2): replace(_41, version=(4, 2), inherit_key="inherit", physics=True,
                    inherit_timeline=True),
}
DIALECTS[(4, 3)] = replace(DIALECTS[(4, 2)], version=(4, 3), constraints_list=True,
                           key_mix_scale_y_of_x=False,
                           unread_sections=("slider", "drawOrderFolder"),
                           editor_animation_fields=("color",),
                           physics_defaults=(0.5, 0.85), physics_mix_key=1.0, physics_lag=True)
KNOWN = ", ".join(f"{a}.{b}" for a, b in DIALECTS)


def dialect_of(version: tuple[int, int], text: str, file: Path | str) -> Dialect:
    """The dialect of a file of editor ``version`` (``text``: ``skeleton.spine`` as written);
    a version without one is refused naming it."""
    if version in DIALECTS:
        return DIALECTS[version]
    name = f"Spine {version[0]}.{version[1]}"
    if version < (3, 7):
        why = f"{name} files are not supported"
    else:
        why = f"{name} is a version this reader does not know"
    raise SchemaError(f"skeleton.spine '{text}': {why} ({KNOWN} are); export the skeleton again "
                      "from one of those", file=file)
