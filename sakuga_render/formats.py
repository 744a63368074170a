"""Input formats: one registry of readers, chosen by file suffix or by the document's schema.

Every command (and `sakuga_render.api`) opens its inputs with `open_inputs`:
it asks each `Reader` in `READERS` whether it takes the given paths (by
suffix first, then by looking at the JSON document) and lets the first that
does read them into an `Opened`: a name, a rig, a motion, the settings the
files carry and what the render manifest records as the source.

Known formats:

* our shot (``.shot.json``, schema ``sakuga_render.shot``);
* our rig and motion (``rig.json`` + ``NAME.motion.json``, in either order);
* a Spine shot (``.spine-shot.json``, schema ``sakuga_render.spine_shot``);
* a Spine skeleton JSON (3.7, 3.8, 4.x) or binary ``.skel`` (3.8, 4.0-4.2) with its
  ``.atlas`` or loose images;
* a Live2D Cubism motion (``.motion3.json``), which has parameters but no
  pixels (plan, graphs and timesheet take it; render refuses it).

Adding a format (DragonBones, Godot, ...) is one reader module that returns an
`Opened` whose rig is a `sakuga_render.interfaces.RenderableRig` (or has
parameters only) and whose motion is a `sakuga_render.interfaces.MotionSource`,
plus one `Reader` line in `READERS`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .errors import SakugaError, SettingsError
from .interfaces import HasParameters, MotionSource, RenderableRig
from .jsondoc import load_json
from .shot import SakugaSettings

__all__ = ["SpineOptions", "Live2DOptions", "ReaderOptions", "Opened", "Reader", "READERS",
           "open_inputs", "known_formats"]


@dataclass(frozen=True)
class SpineOptions:
    """The options of a Spine skeleton (`docs/spine.md`); ``None`` means "as the file says, or
    the default". Only the Spine reader takes them."""

    atlas: Path | None = None
    images: Path | None = None
    animation: str | None = None
    skin: str | None = None
    roles: tuple[Any, ...] = ()  # sakuga_render.io.spine.RoleSpec
    skip_unsupported: bool = False
    canvas: tuple[int, int] | None = None
    origin: tuple[float, float] | None = None
    margin: float | None = None
    #: the canvas colour (``--background``, which every format's render also takes: never refused)
    background: tuple[int, int, int, int] | None = None

    def given(self) -> list[str]:
        """The options that were set, as their flags (what another reader refuses)."""
        flags = {"--atlas": self.atlas, "--images": self.images, "--animation": self.animation,
                 "--skin": self.skin, "--canvas": self.canvas, "--origin": self.origin,
                 "--margin": self.margin}
        given = [f for f, v in flags.items() if v is not None]
        if self.roles:
            given.append("--mouth-slot/--eye-slots/--mouth-bone/--eye-bones")
        if self.skip_unsupported:
            given.append("--skip-unsupported")
        return given


@dataclass(frozen=True)
class Live2DOptions:
    """The options of a Live2D motion (`docs/live2d.md`). Only the Live2D reader takes them."""

    mouth_ids: tuple[str, ...] | None = None
    eye_ids: tuple[str, ...] | None = None
    model: Path | None = None  # a .model3.json whose LipSync / EyeBlink groups give the ids

    def given(self) -> list[str]:
        return [f for f, v in (("--mouth", self.mouth_ids), ("--eyes", self.eye_ids),
                               ("--model", self.model)) if v is not None]


#: a reader's options (each reader takes its own type, or none)
ReaderOptions = SpineOptions | Live2DOptions


@dataclass(frozen=True)
class Opened:
    """Inputs opened by a reader: everything needed to plan them (and render, if renderable)."""

    name: str
    rig: HasParameters
    motion: MotionSource
    settings: SakugaSettings
    #: what the render manifest records as the frames' source
    source: str
    #: the reader's name (a `Reader.name`)
    format: str
    #: the file the settings came from (named in settings errors), if any
    settings_file: str | None = None
    #: the shot file, if the inputs were a shot
    path: Path | None = None
    #: warnings to show the user (one line each, ``warning: ...``, without the program's name)
    warnings: tuple[str, ...] = ()
    #: the reader's own result (a `SpineImport`, a `Live2DMotion`), for format-specific commands
    native: Any = field(default=None, compare=False)
    #: the paths the user gave
    inputs: tuple[Path, ...] = ()

    @property
    def renderable(self) -> bool:
        """True when the rig can be posed and drawn (not a Live2D motion alone)."""
        return isinstance(self.rig, RenderableRig)


@dataclass(frozen=True)
class Reader:
    """One input format: its name, what it looks like, and how it is read."""

    name: str
    #: how the user names it, for the "known formats" list
    looks_like: str
    #: does it take these paths? (``docs`` are the decoded JSON documents, None if not JSON)
    takes: Callable[[Sequence[Path], Sequence[Any]], bool]
    #: reads them with its options (an instance of ``options``, or None for its defaults)
    read: Callable[[Sequence[Path], Any], Opened]
    #: its options type, None if it takes none; it is handed only options of that type
    options: type | None = None
    #: what it is, in "--flag is not an option of ..." messages
    what: str = ""


def _schema(doc: Any) -> Any:
    return doc.get("schema") if isinstance(doc, dict) else None


def _suffix(path: Path, ending: str) -> bool:
    return path.name.lower().endswith(ending)


# -- readers ------------------------------------------------------------------------------------

def _read_shot(paths: Sequence[Path], opts: None) -> Opened:
    from .cutout import open_rig
    from .motion import load_motion
    from .shot import load_shot

    shot = load_shot(paths[0])
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    return Opened(shot.name, rig, motion, shot.settings, str(Path(paths[0]).resolve()), "shot",
                  str(shot.path), shot.path)


def _read_rig_motion(paths: Sequence[Path], opts: None) -> Opened:
    from .cutout import open_rig
    from .motion import MOTION_SCHEMA, load_motion

    rig_path, motion_path = map(Path, paths)
    if _schema(load_json(rig_path)) == MOTION_SCHEMA:
        rig_path, motion_path = motion_path, rig_path
    rig = open_rig(rig_path)
    motion = load_motion(motion_path, rig)
    return Opened(motion_path.name.split(".")[0], rig, motion, SakugaSettings(),
                  f"{rig_path.resolve()} + {motion_path.resolve()}", "rig + motion")


def is_skel(path: Path) -> bool:
    """A Spine binary skeleton, by its name (``.skel``, ``.skel.bytes``)."""
    from .io.spine.binary import is_skel as binary
    return binary(path)


def _read_spine(paths: Sequence[Path], opts: SpineOptions | None) -> Opened:
    from .io.spine import load_spine
    from .io.spine.shot import SPINE_SHOT_SCHEMA, SpineShot, read_spine_shot

    opts = opts or SpineOptions()
    path = Path(paths[0])
    shot = SpineShot(skeleton=path, settings=SakugaSettings())
    if not is_skel(path) and _schema(load_json(path)) == SPINE_SHOT_SCHEMA:
        shot = read_spine_shot(path)
    imp = load_spine(shot.skeleton, atlas=opts.atlas or (None if opts.images else shot.atlas),
                     images=opts.images or (None if opts.atlas else shot.images),
                     animation=opts.animation or shot.animation, skin=opts.skin or shot.skin,
                     roles=opts.roles if opts.roles else shot.roles,
                     skip_unsupported=opts.skip_unsupported or shot.skip_unsupported,
                     canvas_size=opts.canvas or shot.canvas, origin=opts.origin or shot.origin,
                     margin=opts.margin if opts.margin is not None else shot.margin,
                     background=opts.background or shot.background or (0, 0, 0, 0),
                     name=shot.name)
    source = str((shot.path or imp.rig.path).resolve()) + f" [{imp.rig.animation}]"
    return Opened(imp.rig.name, imp.rig, imp.motion, shot.settings, source, "Spine skeleton",
                  str(shot.path) if shot.path else None, shot.path, tuple(imp.warnings), imp)


def _read_live2d(paths: Sequence[Path], opts: Live2DOptions | None) -> Opened:
    from .io.live2d import motion_of, read_model3_groups, read_motion3, rig_of

    opts = opts or Live2DOptions()
    path = Path(paths[0])
    model = read_model3_groups(opts.model) if opts.model is not None else None
    motion = motion_of(read_motion3(path))
    rig = rig_of(motion, opts.mouth_ids, opts.eye_ids, model=model)
    return Opened(motion.name, rig, motion, SakugaSettings(), str(path.resolve()),
                  "Live2D motion", None, None,
                  tuple(f"warning: {motion.path}: {note}" for note in motion.notes), motion)


def _is_spine_skeleton(doc: Any) -> bool:
    if not isinstance(doc, dict) or "schema" in doc:
        return False
    head = doc.get("skeleton")
    if isinstance(head, dict) and "spine" in head:
        return True
    return isinstance(doc.get("bones"), list) and ("slots" in doc or "skins" in doc)


def _is_motion3(doc: Any) -> bool:
    return isinstance(doc, dict) and "Curves" in doc and "Version" in doc


READERS: list[Reader] = [
    Reader("shot", "a .shot.json",
           lambda p, d: len(p) == 1 and (_suffix(p[0], ".shot.json") and
                                         not _suffix(p[0], ".spine-shot.json")
                                         or _schema(d[0]) == "sakuga_render.shot"),
           _read_shot, what="a shot file"),
    Reader("rig + motion", "a rig.json and a .motion.json",
           lambda p, d: len(p) == 2, _read_rig_motion, what="a rig and a motion"),
    Reader("Live2D motion", "a Live2D .motion3.json",
           lambda p, d: len(p) == 1 and (_suffix(p[0], ".motion3.json") or _is_motion3(d[0])),
           _read_live2d, Live2DOptions, "a Live2D motion"),
    Reader("Spine skeleton", "a Spine skeleton .json or binary .skel (with its .atlas) or a "
           ".spine-shot.json",
           lambda p, d: len(p) == 1 and (is_skel(p[0]) or
                                         _schema(d[0]) == "sakuga_render.spine_shot" or
                                         _is_spine_skeleton(d[0])),
           _read_spine, SpineOptions, "a Spine skeleton"),
]


def known_formats() -> str:
    """The known input formats, for messages."""
    return "; ".join(r.looks_like for r in READERS)


def _options_for(reader: Reader, options: Sequence[ReaderOptions]) -> Any:
    """The options of ``reader``'s own type; any other with a flag set is refused (one line)."""
    mine = None
    for opts in options:
        if reader.options is not None and isinstance(opts, reader.options):
            mine = opts
        elif opts.given():
            owner = next((r.what for r in READERS if r.options is type(opts)), "another format")
            raise SettingsError(f"{opts.given()[0]} is not an option of {reader.what}; it applies "
                                f"to {owner}")
    return mine


def _read(reader: Reader, given: list[Path], options: Sequence[ReaderOptions],
          named: tuple[Path, ...]) -> Opened:
    return replace(reader.read(given, _options_for(reader, options)), inputs=named)


def open_inputs(paths: Sequence[str | Path],
                options: ReaderOptions | Sequence[ReaderOptions] | None = None) -> Opened:
    """Open the user's input files with the reader that takes them (one-line errors).

    ``options``: reader options (`SpineOptions`, `Live2DOptions`), each handed only to the
    reader of its own type; one that the chosen reader does not take is refused if it sets
    anything."""
    given = [Path(p) for p in paths]
    opts: Sequence[ReaderOptions] = () if options is None else \
        (options,) if isinstance(options, (SpineOptions, Live2DOptions)) else tuple(options)
    # every path the user gave, --model included: outputs may not replace one of them
    model = next((o.model for o in opts if isinstance(o, Live2DOptions) and o.model is not None),
                 None)
    named = tuple(given) + ((Path(model),) if model is not None else ())
    if not 1 <= len(given) <= 2:
        raise SakugaError(f"expected a shot file, or a rig and a motion (got {len(given)} paths)")
    docs: list[Any] = []
    for reader in READERS:  # by suffix alone first: no file is parsed twice for a shot
        if reader.takes(given, [None] * len(given)):
            return _read(reader, given, opts, named)
    docs = [load_json(p) for p in given]
    for reader in READERS:
        if reader.takes(given, docs):
            return _read(reader, given, opts, named)
    if len(given) == 1 and _schema(docs[0]) in ("sakuga_render.rig", "sakuga_render.motion"):
        raise SakugaError(f"{given[0]}: a {_schema(docs[0]).split('.')[1]} alone is not a shot; "
                          "give a rig and a motion, or a .shot.json naming both")
    raise SakugaError(f"{given[0]}: not an input sakuga-render reads (known: {known_formats()}); "
                      "check the file, or give a rig and a motion")
