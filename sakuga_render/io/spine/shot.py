"""Spine shot files (``.spine-shot.json``): a skeleton, its images, animation, skin, roles and settings.

The format is in ``docs/spine.md``. Paths are relative to the shot file; the
command line's flags override every field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ...errors import SettingsError
from ...jsondoc import Node, load_json
from ...rig import Role, parse_colour
from ...shot import SakugaSettings, read_settings
from .rig import RoleSpec

__all__ = ["SPINE_SHOT_SCHEMA", "SPINE_SHOT_VERSION", "SpineShot", "read_spine_shot"]

SPINE_SHOT_SCHEMA = "sakuga_render.spine_shot"
SPINE_SHOT_VERSION = 1


@dataclass(frozen=True)
class SpineShot:
    """A ``.spine-shot.json``: the skeleton, its images, animation, skin, roles, canvas, settings.

    Paths are resolved relative to the shot file; flags override every field.
    """

    skeleton: Path
    settings: SakugaSettings
    path: Path | None = None
    name: str | None = None
    atlas: Path | None = None
    images: Path | None = None
    animation: str | None = None
    skin: str | None = None
    roles: tuple[RoleSpec, ...] = field(default_factory=tuple)
    canvas: tuple[int, int] | None = None
    origin: tuple[float, float] | None = None
    margin: float | None = None
    background: tuple[int, int, int, int] | None = None
    skip_unsupported: bool = False


def _names(n: Node, key: str) -> tuple[str, str, str] | None:
    """An optional list of three attachment names, closed to open."""
    if not n.has(key):
        return None
    node = n.node(key, "array")
    names = [str(item.expect("string")) for item in node.items()]
    if len(names) != 3:
        raise node.error("expected three attachment names [closed, mid, open]", SettingsError)
    return names[0], names[1], names[2]


def _frames(n: Node) -> tuple[int, int, int] | None:
    """An optional list of three image sequence frames (0-based), closed to open."""
    if not n.has("frames"):
        return None
    node = n.node("frames", "array")
    items = [item.expect("integer") for item in node.items()]
    if len(items) != 3 or any(int(v) < 0 for v in items):
        raise node.error("expected three sequence frames [closed, mid, open], 0-based",
                         SettingsError)
    return int(items[0]), int(items[1]), int(items[2])


def read_spine_shot(path: Path) -> SpineShot:
    """Load a ``.spine-shot.json`` (one-line errors naming the file and the field)."""
    path = Path(path)
    doc = Node(load_json(path), path)
    doc.expect("object")
    doc.header(SPINE_SHOT_SCHEMA, SPINE_SHOT_VERSION)
    base = path.parent

    def rel(key: str) -> Path | None:
        value = doc.get(key, "string", None)
        return base / value if value is not None else None

    name = doc.get("name", "string", None)
    skeleton = rel("skeleton")
    if skeleton is None:
        raise SettingsError("missing field 'skeleton' (a string); name the Spine skeleton .json",
                            file=path)
    atlas, images = rel("atlas"), rel("images")
    if atlas is not None and images is not None:
        raise SettingsError("give 'atlas' or 'images', not both", file=path)
    animation = doc.get("animation", "string", None)
    skin = doc.get("skin", "string", None)
    roles: list[RoleSpec] = []
    rn = doc.node("roles", "object", None)
    if rn is not None:
        mouth = rn.node("mouth", "object", None)
        if mouth is not None:
            roles.append(_role_from_node(mouth, Role.MOUTH_OPEN))
        for en in rn.elements("eyes", []):
            roles.append(_role_from_node(en, Role.EYE_OPEN))
        rn.finish()
    canvas = origin = margin = background = None
    cn = doc.node("canvas", "object", None)
    if cn is not None:
        if cn.has("width") or cn.has("height"):
            canvas = (cn.get("width", "integer"), cn.get("height", "integer"))
            if min(canvas) < 1:
                raise cn.error(f"size {canvas[0]}x{canvas[1]} must be positive", SettingsError)
        origin = cn.point("origin", None)
        margin = cn.get("margin", "number", None)
        if cn.has("background"):
            background = parse_colour(cn, "background", "transparent")
        cn.finish()
    skip = doc.get("skip_unsupported", "boolean", False)
    sn = doc.node("sakuga", "object", None)
    settings = read_settings(sn) if sn is not None else SakugaSettings()
    doc.finish()
    return SpineShot(skeleton, settings, path, name, atlas, images, animation, skin,
                     tuple(roles), canvas, origin, margin, background, skip)


def _role_from_node(n: Node, role: Role) -> RoleSpec:
    """``{"slot": S, "attachments": [...]}`` or ``{"bone": "BONE.PROP"}``."""
    if n.has("slot") == n.has("bone"):
        raise n.error("needs exactly one of 'slot' or 'bone'", SettingsError)
    if n.has("bone"):
        spec = RoleSpec(role, bone_value=n.get("bone", "string"), origin=n.path)
    else:
        spec = RoleSpec(role, slot=n.get("slot", "string"), attachments=_names(n, "attachments"),
                        frames=_frames(n), origin=n.path)
    n.finish()
    return spec
