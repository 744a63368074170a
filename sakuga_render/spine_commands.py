"""The Spine commands of ``sakuga-render``: ``spine render``, ``spine plan`` and ``export-spine``.

Wiring only (the work is in `sakuga_render.io.spine`). `add_commands` adds
the parsers to the CLI's sub-parsers and returns ``{command: function}``::

    sakuga-render spine render SKELETON.json [--atlas A.atlas | --images DIR] --out DIR
    sakuga-render spine plan   SKELETON.json [...] [--format json|csv] [-o FILE]
    sakuga-render export-spine SKELETON.json [...] -o OUT.json

``SKELETON`` may also be a Spine shot file (``"schema": "sakuga_render.spine_shot"``)
naming the skeleton, images, animation, skin, roles, canvas and sakuga
settings; flags override it. See ``docs/spine.md``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import SakugaError, SettingsError
from .jsondoc import Node, load_json
from .rig import Role

SPINE_SHOT_SCHEMA = "sakuga_render.spine_shot"
SPINE_SHOT_VERSION = 1
EPILOG = "Docs: docs/spine.md (Spine import, roles, export)."


def _add_import_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("skeleton", type=Path, metavar="SKELETON",
                   help="a Spine skeleton .json (3.7, 3.8, 4.x) or a .spine-shot.json")
    g = p.add_argument_group("Spine input")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--atlas", type=Path, metavar="FILE", help="the .atlas of the skeleton's "
                     "images (default: SKELETON.atlas if it exists)")
    src.add_argument("--images", type=Path, metavar="DIR", help="a folder of loose part images "
                     "(default: the skeleton's images folder)")
    g.add_argument("--animation", metavar="NAME", help="the animation (default: the first one)")
    g.add_argument("--skin", metavar="NAME", help="the skin (attachments it lacks come from "
                   "'default')")
    g.add_argument("--skip-unsupported", action="store_true",
                   help="render without meshes, clipping, constraints ... (each is named on "
                   "stderr) instead of refusing")
    g.add_argument("--canvas", metavar="WxH", help="canvas size in pixels (default: the "
                   "animation's bounds plus a margin)")
    g.add_argument("--origin", metavar="X,Y", help="canvas pixel (y down) of the Spine world "
                   "origin (default: the content centred)")
    g.add_argument("--margin", type=float, metavar="PX", help="margin around the content "
                   "(default 5%% of the larger side, at least 16)")
    r = p.add_argument_group("roles (mouth and eyes for the sakuga repaint)")
    r.add_argument("--mouth-slot", metavar="SLOT", help="slot whose attachment switches among "
                   "the three mouth drawings")
    r.add_argument("--mouth-attachments", metavar="CLOSED,MID,OPEN",
                   help="the mouth slot's three attachment names (default: found by name)")
    r.add_argument("--mouth-bone", metavar="BONE.PROP", help="or: a bone value that opens the "
                   "mouth, e.g. jaw.scaleY")
    r.add_argument("--eye-slots", metavar="SLOT,SLOT", help="slots whose attachment switches "
                   "among the three eye drawings")
    r.add_argument("--eye-attachments", metavar="CLOSED,HALF,OPEN",
                   help="the eye slots' three attachment names (default: found by name)")
    r.add_argument("--eye-bones", metavar="BONE.PROP,...", help="or: bone values that open the "
                   "eyes, e.g. lid_l.scaleY,lid_r.scaleY")
    from .cli import add_sakuga_flags

    add_sakuga_flags(p, live2d_roles=False)


@dataclass(frozen=True)
class SpineShot:
    """A ``.spine-shot.json``: the skeleton, its images, animation, skin, roles, canvas, settings.

    Paths are resolved relative to the shot file; flags override every field.
    """

    skeleton: Path
    settings: Any
    path: Path | None = None
    name: str | None = None
    atlas: Path | None = None
    images: Path | None = None
    animation: str | None = None
    skin: str | None = None
    roles: tuple = field(default_factory=tuple)
    canvas: tuple[int, int] | None = None
    origin: tuple[float, float] | None = None
    margin: float | None = None
    background: tuple[int, int, int, int] | None = None
    skip_unsupported: bool = False


def add_commands(sub) -> dict:
    """Add ``spine`` (``render``, ``plan``) and ``export-spine``; return ``{command: function}``."""
    from .cli import EPILOG as MAIN_EPILOG
    from .cli import _Parser, add_render_output_flags

    epilog = f"{MAIN_EPILOG} {EPILOG}"
    sp = sub.add_parser("spine", help="render or plan a Spine skeleton's animation",
                        epilog=epilog, description="Import a Spine JSON skeleton (3.7, 3.8, 4.x) "
                        "with region attachments and apply the sakuga stage to one animation.")
    ssub = sp.add_subparsers(dest="spine_command", required=True, parser_class=_Parser,
                             metavar="{render,plan}")
    r = ssub.add_parser("render", help="render the animation to PNG / OpenEXR sequences",
                        epilog=epilog, description="Render a Spine animation with sakuga timing "
                        "to NAME.####.png / NAME.####.exr in --out.")
    _add_import_flags(r)
    add_render_output_flags(r)
    p = ssub.add_parser("plan", help="print the per-frame timing plan (JSON or CSV)",
                        epilog=epilog, description="The whole animation's plan on the 24 fps "
                        "timeline: body source time, drawings, keys, mouth and eye values.")
    _add_import_flags(p)
    p.add_argument("--format", choices=["json", "csv"], default="json")
    p.add_argument("-o", "--output", type=Path, metavar="FILE", help="write to FILE, not stdout")
    e = sub.add_parser("export-spine", help="write the sakuga timing back into a Spine JSON",
                       epilog=epilog, description="Write the skeleton JSON with one more "
                       "animation: stepped keys at each drawing of the sakuga plan, and the "
                       "mouth and eye attachment switches.")
    _add_import_flags(e)
    o = e.add_argument_group("export")
    o.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.json",
                   help="the skeleton JSON to write (may be the input itself)")
    o.add_argument("--export-name", metavar="NAME",
                   help="name of the new animation (default: ANIMATION_sakuga)")
    o.add_argument("--replace", action="store_true",
                   help="replace the source animation instead of adding one")
    return {"spine": cmd_spine, "export-spine": cmd_export_spine}


def _names(n: Node, key: str) -> tuple[str, str, str] | None:
    """An optional list of three attachment names, closed to open."""
    if not n.has(key):
        return None
    node = n.node(key, "array")
    names = tuple(item.expect("string") for item in node.items())
    if len(names) != 3:
        raise node.error("expected three attachment names [closed, mid, open]", SettingsError)
    return names  # type: ignore[return-value]


def read_spine_shot(path: Path) -> SpineShot:
    """Load a ``.spine-shot.json`` (one-line errors naming the file and the field)."""
    from .io.spine.rig import RoleSpec
    from .rig import parse_colour
    from .shot import SakugaSettings, read_settings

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
    roles: list = []
    rn = doc.node("roles", "object", None)
    if rn is not None:
        mouth = rn.node("mouth", "object", None)
        if mouth is not None:
            roles.append(_role_from_node(mouth, Role.MOUTH_OPEN, RoleSpec))
        for en in rn.elements("eyes", []):
            roles.append(_role_from_node(en, Role.EYE_OPEN, RoleSpec))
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


def _role_from_node(n: Node, role: Role, RoleSpec):
    """``{"slot": S, "attachments": [...]}`` or ``{"bone": "BONE.PROP"}``."""
    if n.has("slot") == n.has("bone"):
        raise n.error("needs exactly one of 'slot' or 'bone'", SettingsError)
    if n.has("bone"):
        spec = RoleSpec(role, bone_value=n.get("bone", "string"), origin=n.path)
    else:
        spec = RoleSpec(role, slot=n.get("slot", "string"), attachments=_names(n, "attachments"),
                        origin=n.path)
    n.finish()
    return spec


def _pair(text: str, flag: str, kind=float, seps=",") -> tuple:
    """``"1920x1080"`` / ``"960,1040"`` -> two numbers (one-line error otherwise)."""
    example = "1920x1080" if "x" in seps else "960,1040"
    parts = [text]
    for sep in seps:
        parts = [piece for part in parts for piece in part.split(sep)]
    try:
        if len(parts) != 2:
            raise ValueError
        return tuple(kind(p.strip()) for p in parts)
    except ValueError:
        raise SakugaError(f"{flag} '{text}': expected two numbers like {example}") from None


def _list(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def _roles_from_flags(args) -> list:
    """The roles given by ``--mouth-slot`` ... ``--eye-bones`` (empty: none given)."""
    from .io.spine.rig import RoleSpec

    def names(text: str | None, flag: str):
        if text is None:
            return None
        items = _list(text)
        if len(items) != 3:
            raise SakugaError(f"{flag} '{text}': expected three attachment names, closed to open "
                              "(e.g. mouth_closed,mouth_mid,mouth_open)")
        return tuple(items)

    if args.mouth_attachments and not args.mouth_slot:
        raise SakugaError("--mouth-attachments needs --mouth-slot SLOT")
    if args.eye_attachments and not args.eye_slots:
        raise SakugaError("--eye-attachments needs --eye-slots SLOT,SLOT")
    if args.mouth_slot and args.mouth_bone:
        raise SakugaError("give --mouth-slot or --mouth-bone, not both")
    if args.eye_slots and args.eye_bones:
        raise SakugaError("give --eye-slots or --eye-bones, not both")
    roles = []
    if args.mouth_slot:
        roles.append(RoleSpec(Role.MOUTH_OPEN, slot=args.mouth_slot,
                              attachments=names(args.mouth_attachments, "--mouth-attachments"),
                              origin="--mouth-slot"))
    if args.mouth_bone:
        roles.append(RoleSpec(Role.MOUTH_OPEN, bone_value=args.mouth_bone, origin="--mouth-bone"))
    for slot in _list(args.eye_slots or ""):
        roles.append(RoleSpec(Role.EYE_OPEN, slot=slot,
                              attachments=names(args.eye_attachments, "--eye-attachments"),
                              origin="--eye-slots"))
    for bone in _list(args.eye_bones or ""):
        roles.append(RoleSpec(Role.EYE_OPEN, bone_value=bone, origin="--eye-bones"))
    return roles


def load_from_args(args: argparse.Namespace, background=None):
    """Resolve the flags (and a shot file) to ``(import, plan, shot)``."""
    from .io.spine import load_spine
    from .plan import build_plan
    from .cli import settings_with_flags
    from .shot import SakugaSettings

    path = Path(args.skeleton)
    doc = load_json(path)
    shot = SpineShot(skeleton=path, settings=SakugaSettings())
    if isinstance(doc, dict) and doc.get("schema") == SPINE_SHOT_SCHEMA:
        shot = read_spine_shot(path)
    flag_roles = _roles_from_flags(args)
    roles = flag_roles if flag_roles else shot.roles
    canvas = _pair(args.canvas, "--canvas", int, "x,") if args.canvas else shot.canvas
    origin = _pair(args.origin, "--origin") if args.origin else shot.origin
    settings = settings_with_flags(shot.settings, args)
    imp = load_spine(shot.skeleton, atlas=args.atlas or (None if args.images else shot.atlas),
                     images=args.images or (None if args.atlas else shot.images),
                     animation=args.animation or shot.animation, skin=args.skin or shot.skin,
                     roles=roles, skip_unsupported=args.skip_unsupported or shot.skip_unsupported,
                     canvas_size=canvas, origin=origin,
                     margin=args.margin if args.margin is not None else shot.margin,
                     background=background or shot.background or (0, 0, 0, 0), name=shot.name)
    origin_file = "--keys" if args.keys is not None else (str(shot.path) if shot.path else None)
    plan = build_plan(imp.rig.name, imp.rig, imp.motion, settings, settings_file=origin_file)
    return imp, plan, shot


# -- commands ---------------------------------------------------------------------------------

def cmd_spine(args: argparse.Namespace) -> int:
    return {"render": _cmd_render, "plan": _cmd_plan}[args.spine_command](args)


def _warn(imp, quiet: bool = False) -> None:
    """Warnings on stderr; what --skip-unsupported skipped is named even with --quiet."""
    from .io.spine.rig import print_warnings
    print_warnings([w for w in imp.warnings if not quiet or ": skipped: " in w])


def _cmd_render(args: argparse.Namespace) -> int:
    from .cli import background_flag, render_with_args
    from .render import parse_formats

    parse_formats(args.format)
    imp, plan, shot = load_from_args(args, background_flag(args))
    _warn(imp, args.quiet)
    source = str((shot.path or imp.rig.path).resolve()) + f" [{imp.rig.animation}]"
    return render_with_args(args, imp.rig, plan, source)


def _cmd_plan(args: argparse.Namespace) -> int:
    from .io.atomic import write_text

    imp, plan, _ = load_from_args(args)
    _warn(imp)
    text = plan.to_json() if args.format == "json" else plan.to_csv()
    if args.output:
        write_text(args.output, text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_export_spine(args: argparse.Namespace) -> int:
    from .io.spine import export_spine

    imp, plan, _ = load_from_args(args)
    _warn(imp)
    if imp.rig.animation is None:
        raise SakugaError("the skeleton has no animations; nothing to export", file=imp.rig.path)
    out, name = export_spine(imp, plan, args.output, name=args.export_name, replace=args.replace)
    summary = plan.summary()
    print(f"wrote {out}: animation '{name}' ({summary['drawings']} drawings over "
          f"{plan.n_frames} frames at 24 fps)")
    return 0
