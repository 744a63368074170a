"""The Python API: open a shot, plan it, render it, write its review outputs, without argparse.

The command line is a thin layer over these functions, so a pipeline gets
the same checks, messages and bytes::

    from sakuga_render import api

    api.write_sample("hana-sample", force=True)   # the sample character, from the package
    shot = api.open_shot("hana-sample/hana/wave.shot.json", koma=2)
    print(shot.plan.summary()["drawings"])
    api.render_shot(shot, "out/wave", formats=("png",), scale=0.25)
    api.write_timesheet(shot, "out/wave.xdts")

Inputs are resolved by `sakuga_render.formats` (our shot, a rig and a motion,
a Spine skeleton or Spine shot, a Live2D motion); the sakuga settings the
files carry are overridden by keyword (the flags' names: ``koma``,
``spacing``, ``tame``, ``tsume``, ``keys``, ``seed``, ``smooth``, ``audio``,
``audio_offset``, ``mouth_phase``). Every error is a one-line `sakuga_render.errors.SakugaError`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .audio import Wav, read_wav
from .errors import SakugaError
from .formats import Opened, ReaderOptions, open_inputs
from .interfaces import HasBones, HasParameters, MotionSource, RenderableRig
from .plan import Plan, build_plan
from .shot import SakugaSettings, apply_overrides

#: A progress callback: called with the number of units (frames, drawings, cells) just done.
Progress = Callable[[int], None]

__all__ = ["OpenShot", "open_shot", "plan_for", "dialogue_of", "smooth_plan", "render_shot",
           "write_graphs", "write_sheet", "write_movie", "write_timesheet", "levels_by_default",
           "notes_file", "read_notes", "write_review_page", "write_sample"]


@dataclass(frozen=True)
class OpenShot:
    """Opened inputs with their resolved settings and plan."""

    opened: Opened
    settings: SakugaSettings
    plan: Plan

    @property
    def name(self) -> str:
        return self.opened.name

    @property
    def rig(self) -> HasParameters:
        return self.opened.rig

    @property
    def motion(self) -> MotionSource:
        return self.opened.motion

    @property
    def path(self) -> Path | None:
        """The shot file, if the inputs were one."""
        return self.opened.path

    @property
    def source(self) -> str:
        """What the render manifest records as the frames' source."""
        return self.opened.source

    def renderable_rig(self) -> RenderableRig:
        """The rig, if it can be drawn; a one-line error otherwise (a Live2D motion alone)."""
        rig = self.opened.rig
        if not isinstance(rig, RenderableRig):
            given = self.opened.inputs[0] if self.opened.inputs else self.source
            raise SakugaError(f"{given}: a motion3.json has no model to draw; use "
                              "`sakuga-render live2d convert` for the motion, or plan, graphs and "
                              "timesheet")
        return rig


def dialogue_of(settings: SakugaSettings) -> Wav | None:
    """The decoded dialogue the settings' mouth follows (None without audio, or when smooth)."""
    if settings.mouth.audio is None or settings.smooth:
        return None
    return read_wav(settings.mouth.audio)


def plan_for(name: str, rig: HasParameters, motion: MotionSource, settings: SakugaSettings,
             *, settings_file: str | None = None) -> Plan:
    """`sakuga_render.plan.build_plan` with the settings' dialogue read (the edge does the I/O)."""
    return build_plan(name, rig, motion, settings, settings_file=settings_file,
                      dialogue=dialogue_of(settings))


def open_shot(*inputs: str | Path,
              options: ReaderOptions | Sequence[ReaderOptions] | None = None,
              **overrides: Any) -> OpenShot:
    """Open ``inputs`` (a shot; a rig and a motion; a Spine skeleton; a Live2D motion) and plan them.

    ``overrides`` are applied to the files' sakuga settings as the flags of
    the same names are (`sakuga_render.shot.apply_overrides`); ``keys`` may be
    a tuple of frames or None (automatic).
    """
    opened = open_inputs(list(inputs), options)
    settings = apply_overrides(opened.settings, **overrides) if overrides else opened.settings
    origin = "--keys" if overrides.get("keys", "unset") not in ("unset", None) \
        else opened.settings_file
    return OpenShot(opened, settings,
                    plan_for(opened.name, opened.rig, opened.motion, settings,
                             settings_file=origin))


def smooth_plan(shot: OpenShot) -> Plan:
    """The smooth plan of the same shot (same settings with ``smooth`` on)."""
    return build_plan(shot.name, shot.rig, shot.motion, apply_overrides(shot.settings, smooth=True))


def render_shot(shot: OpenShot, out: str | Path, *, formats: Sequence[str] = ("png", "exr"),
                frames: tuple[int, int] | None = None, scale: float = 1.0, png_level: int = 1,
                exr_compression: str = "zip", name: str | None = None,
                background: tuple[int, int, int, int] | None = None, jobs: int = 1,
                link: bool = False, resume: bool = False, force: bool = False,
                start_number: int = 0,
                progress: Callable[[int], None] | None = None,
                stop: Callable[[], int] | None = None, png_encoder: str = "fpng",
                inputs: Sequence[Path] = (), durable: bool = True):
    """Render the shot's frames to ``out`` (`sakuga_render.render.render`); return its summary.

    ``frames``: an inclusive range ``(first, last)`` inside the shot (default: all); one
    outside it is an `OutputError` before anything is written, as ``--frames`` is.
    ``inputs``: files besides the rig's own that no output may replace (shot, motion, WAV);
    ``durable``: fsync every frame and its folder (`sakuga_render.io.atomic`)."""
    from .render import RenderOptions, render

    opts = RenderOptions(Path(out), tuple(formats), frames, scale, png_level, exr_compression,
                         name, background, jobs, link, resume, force, shot.source,
                         start_number=start_number, png_encoder=png_encoder,
                         inputs=tuple(inputs), durable=durable)
    return render(shot.renderable_rig(), shot.plan, opts, progress=progress, stop=stop)


def write_graphs(shot: OpenShot, out: str | Path, *, name: str | None = None,
                 progress: Progress | None = None) -> list[Path]:
    """One motion-graph PNG per channel group into the folder ``out`` (``progress(1)`` per
    graph written)."""
    from .review.graphs import write_graphs as write

    rig = shot.rig if isinstance(shot.rig, HasBones) else None
    return write(shot.plan, shot.motion, out, rig=rig, name=name, progress=progress)


def write_sheet(shot: OpenShot, path: str | Path, frames: list[int] | None = None, *,
                scale: float | None = None, columns: int = 8, crop: str = "character",
                progress: Progress | None = None):
    """The contact sheet PNG (smooth above, sakuga below; ``progress(1)`` per cell)."""
    from .review.sheet import write_sheet as write

    return write(shot.renderable_rig(), shot.plan, smooth_plan(shot), path, frames, scale=scale,
                 columns=columns, crop=crop, progress=progress)


def write_movie(shot: OpenShot, path: str | Path, *, scale: float = 0.5, burn_in: bool = True,
                fmt: str | None = None, progress: Progress | None = None):
    """The side-by-side preview movie (MP4, GIF or animated PNG; ``progress(1)`` per frame)."""
    from .review.movie import write_movie as write

    return write(shot.renderable_rig(), shot.plan, smooth_plan(shot), path, scale=scale,
                 burn_in=burn_in, fmt=fmt, progress=progress)


def write_timesheet(shot: OpenShot, path: str | Path, fmt: str | None = None, *,
                    cut: str = "1", scene: str = "1", levels: bool = False,
                    mark_keys: bool = True, notes: list | None = None) -> Path:
    """The XDTS or CSV exposure sheet; with ``levels``, an XDTS with its drawing levels.

    ``notes``: review notes for the CSV's ``note`` column (`read_notes`; an XDTS has no memo).

    ``levels``: write one drawing folder per track beside the XDTS
    (`sakuga_render.review.xdts_levels`; off by default here, as they cost a
    render of every distinct drawing; the command line turns them on for an
    XDTS of a rig, `levels_by_default`). ``mark_keys``: OpenToonz's key-frame
    option on the key cells. The level folders an earlier run wrote for this
    XDTS and this run does not write again (all of them without ``levels``)
    are removed, as OpenToonz would import them with it
    (`sakuga_render.review.xdts_levels.earlier_levels`). Every check comes
    before the first file is written.
    """
    from .errors import OutputError
    from .review.timesheet import check_header, timesheet_format
    from .review.timesheet import write_timesheet as write
    from .review.xdts_levels import (check_level_folders, earlier_levels, level_track_names,
                                     remove_levels, write_levels)

    path = Path(path)
    check_header(cut, scene)
    fmt = timesheet_format(path, fmt)
    if levels and fmt != "xdts":
        raise OutputError("--levels: only an XDTS has drawing levels; write NAME.xdts, or drop "
                          "--levels", file=path)
    tracks = None
    # an earlier run's level folders of this XDTS that this run does not write again: OpenToonz
    # would import them with it, so they go (after the checks, once the new files are written)
    names = level_track_names(shot.plan) if levels else []
    stale = earlier_levels(path, names) if fmt == "xdts" and path.parent.is_dir() else []
    if levels:
        rig = shot.renderable_rig()
        if not path.parent.is_dir():
            raise OutputError(f"folder '{path.parent}' does not exist; create it or choose "
                              "another --out", file=path)
        check_level_folders(path, names)
        tracks = write_levels(rig, shot.plan, path).tracks
    # the dialogue field's speaker: the character (the rig's name)
    speaker = getattr(shot.opened.rig, "name", None)
    written = write(shot.plan, path, fmt, cut=cut, scene=scene, tracks=tracks,
                    mark_keys=mark_keys, notes=notes,
                    speaker=speaker if isinstance(speaker, str) and speaker else None)
    remove_levels(stale)
    return written


def levels_by_default(shot: OpenShot, fmt: str) -> bool:
    """Whether ``timesheet`` writes drawing levels without ``--levels``: for an XDTS of a rig."""
    return fmt == "xdts" and isinstance(shot.opened.rig, RenderableRig)


def shot_file_of(shot: OpenShot) -> Path | None:
    """The ``.shot.json`` the shot was opened from (what a review "save" writes), or None."""
    return shot.path if shot.opened.format == "shot" else None


def notes_file(shot: OpenShot) -> Path:
    """The shot's review notes, ``NAME.notes.json`` beside its shot file
    (`sakuga_render.review.notes.notes_path`)."""
    from .review.notes import notes_path

    return notes_path(shot_file_of(shot), shot.name, shot.opened.inputs)


def read_notes(shot: OpenShot):
    """The shot's review notes (`notes_file`; none when it does not exist), checked against the
    shot's frames: a bad file is a one-line `SakugaError`."""
    from .review.notes import read_notes as read

    return read(notes_file(shot), shot.name, shot.plan.n_frames)


def write_review_page(shot: OpenShot, folder: str | Path, *, scale: float = 0.5,
                      command_inputs: Sequence[str] | None = None,
                      progress: Progress | None = None):
    """The self-contained review page (``index.html``, ``data.js``, ``img/``) in ``folder``
    (``progress(1)`` per distinct drawing rendered).

    ``command_inputs``: the inputs as the user typed them, for the command the
    page shows to save a choice (default: the shot file's path)."""
    from .review.page import decision_data, notes_data, write_page

    shot_file = shot_file_of(shot)
    inputs = list(command_inputs) if command_inputs is not None else [str(shot_file or shot.source)]
    notes = notes_data(notes_file(shot), read_notes(shot))  # a bad notes file stops here
    return write_page(folder, shot.name, shot.renderable_rig(), shot.plan, smooth_plan(shot),
                      scale=scale, decision=decision_data(shot_file, inputs, shot.settings),
                      notes=notes, progress=progress)


def write_sample(dest: str | Path, *, force: bool = False):
    """The sample character into ``dest/hana/`` (`sakuga_render.sample.write_sample`: refuses a
    file or a folder that is not empty unless ``force``); returns what was written."""
    from .sample import write_sample as write

    return write(dest, force=force)
