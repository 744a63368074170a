"""The review page: a self-contained static HTML page of one shot, and its live (served) mode.

``write_page`` writes, into one folder,

* ``index.html``, ``review.js``, ``review.css`` (copied from ``page_assets/``,
  no external URL: the page opens from ``file://``);
* ``data.js``: ``window.SAKUGA_REVIEW = {...}``, everything the page shows
  (a ``<script>`` and not a JSON fetch, because browsers refuse ``fetch`` on
  ``file://``); the same object is written as ``data.json`` for other tools;
* ``img/HASH.png``: every distinct drawing of the sakuga and the smooth
  versions, rendered once at the proxy scale by
  :class:`sakuga_render.review.movie.FrameRenderer` and referenced by every
  frame that shows it. ``HASH`` is a digest of the pose (every part's
  matrix, drawing, opacity, tint, blend) and the image size, so the same
  drawing has the same file name in every page and every live re-plan.

The data (:func:`page_data`) holds, per version, one image index per frame;
for the sakuga version also the drawing numbers, drawing starts, keys and
exposures; the exposure sheet tracks (:func:`sakuga_render.review.timesheet.sheet_tracks`);
the graph rows (smooth and sakuga values per moving channel, by group);
the plan's summary and resolved settings; with dialogue the sound the page
plays (``audio/NAME.wav``, :func:`sound_data`), its ``waveform`` and the
``dialogue`` (speech, mouth holds; with a line of dialogue its text and the
vowel of each frame); with a camera its ``pan`` column; the shot's ``notes``. Poses
are looked up in a :class:`PoseMemo` by channel values, so a frame seen
before is not posed again.

Live mode (:class:`LiveSession`, :func:`serve`): a stdlib HTTP server on
127.0.0.1 serves the page and answers ``POST /api/plan`` with
``{"koma", "spacing", "tame", "tsume", "seed"}``: it re-plans the shot with
those settings and returns new data. A drawing already rendered keeps its
image; a new drawing comes as its pose (per part: source image, 2x3 matrix,
opacity, blend), which the page composites in a canvas from the proxy part
images (``parts/``), so a re-timing shows in well under a second without
waiting for the renderer; a drawing no earlier timing had is named
(``pending``) and posed when the page asks (``POST /api/poses``), except the
one of the frame on screen. ``POST /api/save`` writes the page's values into
the shot file and ``POST /api/undo`` puts it back
(`sakuga_render.review.decision`); the page's ``decision`` data says which
file and the ``review ... --save`` command that a static page shows instead.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .. import checks
from ..errors import OutputError, SakugaError, SettingsError
from ..io.atomic import atomic_path, write_bytes, write_text
from ..io.overwrite import check_stays_inside
from ..io.images import encode_png
from ..jsondoc import MAX_INTEGER
from ..interfaces import HasBones
from ..interfaces import RenderableRig as Rig
from ..layers import exposures
from ..plan import Plan
from ..pose import Pose
from .graphs import channel_groups
from .server import Endpoint, serve_folder
from .movie import FPS, FrameRenderer, dialogue_wav, opaque_background, panel_size
from .timesheet import VOWEL_IDS, shake_column, sheet_tracks

__all__ = [
    "PAGE_SCHEMA",
    "PAGE_ASSETS",
    "DEFAULT_SCALE",
    "DrawingPool",
    "PageResult",
    "page_data",
    "notes_data",
    "write_page",
    "LiveSession",
    "endpoints",
    "serve",
    "seconds_frames",
    "check_out",
]

PAGE_SCHEMA = "sakuga_render.review_page"
#: The static files of the page (package data).
PAGE_ASSETS = Path(__file__).with_name("page_assets")
ASSET_FILES = ("index.html", "review.js", "review.css")
#: Proxy scale of the page's drawings (960x540 for a 1920x1080 rig).
DEFAULT_SCALE = 0.5
_IMG_RE = re.compile(r"^[0-9a-f]{16}\.png$")


def seconds_frames(frame: int, fps: int = FPS) -> str:
    """The exposure-sheet label of a 0-based frame: seconds ``+`` frames.

    >>> seconds_frames(0), seconds_frames(23), seconds_frames(24), seconds_frames(50)
    ('0+00', '0+23', '1+00', '2+02')
    """
    return f"{frame // fps}+{frame % fps:02d}"


def _digest(fingerprint: bytes, size: tuple[int, int]) -> str:
    h = hashlib.blake2b(fingerprint, digest_size=8, person=b"sakuga-page")
    h.update(f"{size[0]}x{size[1]}".encode())
    return h.hexdigest()



class Frames(Protocol):
    """What the page needs of a frame source: a frame's pose, and a pose's pixels."""

    def pose(self, frame: int) -> Pose: ...

    def rgb_of(self, pose: Pose) -> np.ndarray: ...


class DrawingPool:
    """The distinct drawings of one or more plans at one size, each rendered at most once.

    ``index(renderer, frame)`` returns the position of ``frame``'s drawing in
    :attr:`names` (file names ``HASH.png``); :attr:`png` maps a name to its PNG
    bytes when :attr:`render` is on. With ``render=False`` nothing is
    composited: new drawings keep their pose (:attr:`poses`) for the browser.
    """

    def __init__(self, size: tuple[int, int], *, render: bool = True, png_level: int = 6,
                 png_encoder: str = "fpng", progress: Callable[[int], None] | None = None):
        self.size = size
        self.render = render
        self.png_level = png_level  # for the "pillow" encoder (fpng has one level)
        self.png_encoder = png_encoder
        self.names: list[str] = []
        self.png: dict[str, bytes] = {}
        self.poses: dict[str, Any] = {}
        self._by_name: dict[str, int] = {}
        self._progress = progress  # called with 1 per drawing rendered

    def index(self, renderer: Frames, frame: int) -> int:
        named = getattr(renderer, "named_pose", None)
        if named is not None:
            name, pose = named(frame)
        else:
            pose = renderer.pose(frame)
            name = _digest(pose.fingerprint(), self.size) + ".png"
        if name in self._by_name:
            return self._by_name[name]
        if self.render:  # from the pose it has (`rgb(frame)` would pose the frame again)
            self.png[name] = encode_png(renderer.rgb_of(pose), self.png_level, self.png_encoder)
            if self._progress is not None:
                self._progress(1)
        else:
            self.poses[name] = pose  # None: a drawing not posed yet (`PoseMemo.frames`, lazy)
        self._by_name[name] = len(self.names)
        self.names.append(name)
        return self._by_name[name]


class PoseMemo:
    """Poses and drawing names of one rig at one size, by the channel values that make them.

    A rig's pose is a function of a frame's channel values and shapes alone
    (`sakuga_render.plan.Plan.repeats_previous`), so a frame whose values and
    shapes were seen before, in this plan or in an earlier plan of the same
    shot, gets that pose and its ``HASH.png`` name without posing again. On
    3s two frames in three are held; a live re-plan meets again every drawing
    that an earlier timing also had (the keys, the smooth version's frames).
    Keeps at most ``limit`` poses (the oldest go first).
    """

    def __init__(self, size: tuple[int, int], limit: int = 20000):
        self.size = size
        self.limit = limit
        self._memo: dict[bytes, tuple[str, Pose]] = {}
        self._layouts: dict[tuple[str, ...], bytes] = {}
        self.posed = 0  # poses evaluated (the rest came from the memo)
        #: the drawings that lazy frames named but did not pose: ``~DIGEST`` -> (renderer, key, frame)
        self.pending: dict[str, tuple[Any, bytes, int]] = {}

    def frames(self, renderer, *, lazy: bool = False,
               keys: list[bytes] | None = None) -> "_MemoFrames":
        """``renderer`` (a `FrameRenderer`) seen through the memo.

        ``lazy``: a drawing not in the memo is not posed; ``named_pose`` gives
        it a name ``~DIGEST`` (of its channel values) and no pose, and
        `resolve` poses it later. A live re-plan poses only what the page shows
        first and sends the rest when the page asks (``/api/poses``). ``keys``: the plan's
        `keys`, when kept from before.
        """
        return _MemoFrames(self, renderer, lazy, keys)

    def resolve(self, pending: str) -> tuple[str, Pose]:
        """The drawing name and pose of a lazy ``~DIGEST`` of the latest lazy frames."""
        if pending not in self.pending:
            raise SakugaError(f"no drawing {pending!r} in the latest re-plan (it was re-planned "
                              "since)")
        renderer, key, frame = self.pending[pending]
        return self.named_pose(renderer, key, frame)

    def keys(self, plan: Plan) -> list[bytes]:
        """Per frame of ``plan``, what its pose is a function of (its memo key)."""
        layout = tuple(c.target.label for c in plan.channels)
        tag = self._layouts.setdefault(layout, len(self._layouts).to_bytes(4, "little"))
        n = plan.n_frames
        values = (np.ascontiguousarray(np.stack([np.asarray(c.values, dtype=np.float64)
                                                 for c in plan.channels], axis=1))
                  if plan.channels else np.zeros((n, 0)))
        shaped = [c for c in plan.channels if c.shapes is not None]
        keys = []
        for f in range(n):
            shapes = "".join(f"{c.target.name}={c.shapes[f]}," for c in shaped
                             if c.shapes is not None and c.shapes[f] is not None)
            shake = "shake={},{}".format(*plan.mouth.shake[f]) if plan.mouth.shake else ""
            keys.append(tag + values[f].tobytes() + shapes.encode() + shake.encode())
        return keys

    def named_pose(self, renderer, key: bytes, frame: int) -> tuple[str, Pose]:
        hit = self._memo.get(key)
        if hit is None:
            pose = renderer.pose(frame)
            hit = (_digest(pose.fingerprint(), self.size) + ".png", pose)
            self.posed += 1
            if len(self._memo) >= self.limit:
                del self._memo[next(iter(self._memo))]
            self._memo[key] = hit
        return hit


class _MemoFrames:
    """One plan's frames through a `PoseMemo`: ``pose`` and ``named_pose`` of a frame, ``rgb_of``
    a pose."""

    def __init__(self, memo: PoseMemo, renderer, lazy: bool = False,
                 keys: list[bytes] | None = None):
        self._memo, self._r, self._lazy = memo, renderer, lazy
        self._keys = keys if keys is not None else memo.keys(renderer.plan)
        if lazy:
            memo.pending = {}

    def named_pose(self, frame: int) -> tuple[str, Any]:
        key = self._keys[frame]
        if self._lazy and key not in self._memo._memo:
            name = "~" + hashlib.blake2b(key, digest_size=8).hexdigest()
            self._memo.pending.setdefault(name, (self._r, key, frame))
            return name, None
        return self._memo.named_pose(self._r, key, frame)

    def pose(self, frame: int) -> Pose:
        return self._memo.named_pose(self._r, self._keys[frame], frame)[1]

    def rgb_of(self, pose: Pose) -> np.ndarray:
        return self._r.rgb_of(pose)


def _timing(plan: Plan) -> dict[str, Any]:
    """A version's frames as the page reads them (all but its images)."""
    tm = plan.time_map
    return {
        "drawing": np.asarray(tm.drawing).astype(int).tolist(),
        "starts": np.asarray(tm.starts, dtype=bool).tolist(),
        "key": np.asarray(tm.is_key, dtype=bool).tolist(),
        "exposure": exposures(tm).tolist(),  # `Plan.exposure` of every frame
        "body_time": [round(float(t), 4) for t in tm.tau],
    }


@dataclass(frozen=True)
class SmoothData:
    """What `plan_data` shows of the smooth plan whatever the timing (a live session keeps it):
    its frames (`_timing`) and each channel's values as the graphs give them."""

    timing: dict[str, Any]
    rows: dict[Any, list[float]]

    @classmethod
    def of(cls, smooth_plan: Plan) -> "SmoothData":
        return cls(_timing(smooth_plan), {c.target: _round(c.values) for c in smooth_plan.channels})


def _xsheet(plan: Plan) -> list[dict[str, Any]]:
    """Tracks as animators read them: per frame the id, and which frames start a key drawing."""
    tm = plan.time_map
    out = []
    for t in sheet_tracks(plan):
        body = t.name == "body"
        out.append({"name": t.name, "ids": list(t.ids),
                    "keys": [bool(tm.is_key[i] and tm.starts[i]) if body else False
                             for i in range(plan.n_frames)],
                    "legend": None if body else {
                        "1": "closed", "2": "mid", "3": "open",
                        **{i: f"vowel {v.value}" for v, i in VOWEL_IDS.items() if i in t.ids}}})
    return out


def _round(values) -> list[float]:
    return [round(float(v), 4) for v in values]


def _graphs(plan: Plan, smooth_plan: Plan, rig: Rig | None,
            smooth: SmoothData | None = None) -> list[dict[str, Any]]:
    """Graph rows per channel group (``smooth``: `SmoothData.of` ``smooth_plan``, when kept).

    Eyes whose sakuga values agree on every frame (blinks in sync) share one
    row labelled ``eye_l_open = eye_r_open``; the originals of the other eyes
    are kept in ``smooth_more`` when they differ from the first's.
    """
    smooth_of = {c.target: c.values for c in smooth_plan.channels}
    rounded = (smooth or SmoothData.of(smooth_plan)).rows
    groups = []
    for g in channel_groups(plan, rig if isinstance(rig, HasBones) else None):
        rows = []
        chans = list(g.channels)
        more: list[list[float]] = []
        label = None
        if g.name == "eyes" and len(chans) > 1 and all(
                np.array_equal(c.values, chans[0].values) for c in chans[1:]):
            first = smooth_of.get(chans[0].target, chans[0].values)
            more = [rounded[c.target] for c in chans[1:]
                    if c.target in smooth_of and not np.array_equal(smooth_of[c.target], first)]
            label = " = ".join(c.target.label for c in g.channels)
            chans = [chans[0]]
        for c in chans:
            row_audio = None
            if c.role == "mouth" and plan.mouth.audio is not None:
                # the dialogue drives this mouth: its loudness per frame (as a fraction of the
                # clip's loud level), drawn under the row; the motion's curve is not used
                row_audio = {"file": Path(str(plan.mouth.audio.wav.path)).name,
                             "loudness": _round(plan.mouth.audio.heard)}
            if c.role == "mouth" and plan.mouth.sounds and row_audio is not None:
                row_audio["vowels"] = list(plan.mouth.sounds)  # what the mouth says, per frame
            rows.append({"label": label or c.target.label, "role": c.role, "audio": row_audio,
                         "smooth": rounded[c.target] if c.target in rounded else _round(c.values),
                         "smooth_more": more if label else [],
                         "sakuga": _round(c.values),
                         "levels": list(c.levels) if c.levels is not None else None})
        groups.append({"name": g.name, "rows": rows})
    return groups


#: Waveform bins per frame in the page's dialogue track (each the peak of |sample| in 1/96 s).
WAVE_BINS = 4


def sound_data(wav, n_frames: int) -> tuple[dict[str, Any], dict[str, Any], np.ndarray]:
    """The page's ``audio`` and ``waveform`` entries and the mono samples it plays.

    The sound is the shot's length exactly, as the movie carries it
    (`sakuga_render.audio.shot_samples`: cut at the shot's end, or padded with
    silence): sample ``round(f * rate / 24)`` plays at frame ``f``. The
    waveform holds, per frame, `WAVE_BINS` peaks of ``|sample|`` as fractions of
    the loudest sample of the clip.
    """
    from ..audio import shot_samples

    x = shot_samples(wav, n_frames)
    edges = np.round(np.arange(n_frames * WAVE_BINS + 1) * wav.rate / (FPS * WAVE_BINS)
                     ).astype(np.int64)
    edges = np.clip(edges, 0, len(x))
    mag = np.abs(x)
    peaks = np.array([mag[a:b].max() if b > a else 0.0 for a, b in zip(edges[:-1], edges[1:])])
    top = float(mag.max()) if len(mag) else 0.0
    norm = peaks / top if top > 0 else peaks
    url = f"audio/{Path(str(wav.path)).stem}.wav"
    audio = {"url": url, "file": Path(str(wav.path)).name, "rate": int(wav.rate),
             "format": wav.describe(), "duration_s": round(len(x) / wav.rate, 4),
             "note": "mono, 16-bit, cut or padded to the shot's length as in the movie"}
    waveform = {"bins_per_frame": WAVE_BINS, "peak": _round(norm),
                "peak_dbfs": round(20 * float(np.log10(top)), 2) if top > 0 else None}
    return audio, waveform, x


def _dialogue(plan: Plan) -> dict[str, Any] | None:
    """What the dialogue track shows beside the sheet: speech and the mouth's holds."""
    if plan.mouth.audio is None:
        return None
    a = plan.mouth.audio
    said = plan.mouth.sounds if plan.mouth.line else ()
    return {"file": Path(str(a.wav.path)).name, "offset_frames": a.offset,
            "speech_audio": [list(r) for r in a.audio_ranges],
            "speech": [list(r) for r in a.ranges],
            "holds": [{"frames": [h.first, h.last], "shape": h.shape.value, "kind": h.kind}
                      for h in a.holds],
            # with a line of dialogue (mouth.line): its text, its sounds, each syllable (a kana
            # or an English word) where it is said, and per frame the sound the mouth shows
            # (None: a pause or a closed mouth), all on the sheet's (the mouth's) frames
            "line": plan.settings.mouth.line if said else None,
            "sounds": "".join(plan.mouth.line) if said else None,
            "syllables": [{"text": y.text, "sound": y.sound, "frames": [y.first, y.last]}
                          for y in plan.mouth.syllables] if said else None,
            "vowels": list(said) if said else None}


def _pan(plan: Plan) -> dict[str, Any] | None:
    """The camera's column: its channels' values per frame and where it moves (None: no camera)."""
    chans = [c for c in plan.channels if c.target.kind == "camera"]
    if not chans:
        return None
    values = np.array([c.values for c in chans], dtype=np.float64)
    moving = np.zeros(plan.n_frames, dtype=bool)
    if plan.n_frames > 1:
        step = np.any(np.abs(np.diff(values, axis=1)) > 1e-9, axis=0)
        moving[1:] = step  # frame f shows a new camera position
    return {"channels": [c.target.label for c in chans],
            "values": [_round(v) for v in values], "moves": [bool(m) for m in moving]}


def _shake(plan: Plan) -> dict[str, Any] | None:
    """The shake column (ブレ): the shout's shake in pixels and the sheet's text of each frame
    (`sakuga_render.review.timesheet.shake_column`; None: nothing shakes)."""
    if not plan.mouth.shake:
        return None
    return {"px": plan.settings.mouth.shout_shake, "cells": shake_column(plan)}


def notes_data(path: Path | None, notes: list) -> dict[str, Any]:
    """The page's ``notes``: the notes file (``file`` its name, ``path`` as given; None: the
    page has none) and its notes (`sakuga_render.review.notes`)."""
    return {"file": path.name if path is not None else None,
            "path": str(path) if path is not None else None,
            "notes": [n.to_json() for n in notes]}


def plan_data(name: str, rig: Rig, plan: Plan, smooth_plan: Plan, size: tuple[int, int],
              decision: dict[str, Any] | None = None, smooth: SmoothData | None = None
              ) -> dict[str, Any]:
    """What the page shows of ``plan`` and ``smooth_plan``, all but the drawings (`page_data`
    adds them): a pure function of the two plans, which a live session keeps per timing
    (and ``smooth``, `SmoothData.of` ``smooth_plan``, for every timing).

    ``decision``: ``{"shot_file", "inputs", "values"}``, what the page needs to
    show the command that saves a choice into the shot (None: nothing to save into).
    """
    smooth = smooth or SmoothData.of(smooth_plan)
    if smooth_plan.n_frames != plan.n_frames:
        raise OutputError(f"the smooth plan has {smooth_plan.n_frames} frames, the sakuga plan "
                          f"{plan.n_frames}; build both from the same shot")
    return {
        "schema": PAGE_SCHEMA, "version": 1, "shot": name, "fps": FPS,
        "n_frames": plan.n_frames, "size": list(size),
        "labels": [seconds_frames(i) for i in range(plan.n_frames)],
        "sakuga": _timing(plan), "smooth": smooth.timing,
        "xsheet": _xsheet(plan), "graphs": _graphs(plan, smooth_plan, rig, smooth),
        "settings": plan.settings.to_json(), "summary": plan.summary(),
        "decision": decision, "dialogue": _dialogue(plan), "pan": _pan(plan),
        "shake": _shake(plan),
    }


def with_drawings(data: dict[str, Any], pool: DrawingPool, sakuga: Frames,
                  smooth: Frames) -> dict[str, Any]:
    """`plan_data`'s ``data`` with each version's drawing per frame (an index into ``images``,
    the drawings' files), the drawings going into ``pool``; ``data`` is left as it is."""
    n = data["n_frames"]
    index = {"sakuga": [pool.index(sakuga, i) for i in range(n)],
             "smooth": [pool.index(smooth, i) for i in range(n)]}
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key in index:
            value = {"images": index[key], **value}
        out[key] = value
        if key == "labels":
            out["images"] = [f"img/{name}" for name in pool.names]
    return out


def page_data(name: str, rig: Rig, plan: Plan, smooth_plan: Plan, pool: DrawingPool,
              sakuga: Frames, smooth: Frames, decision: dict[str, Any] | None = None
              ) -> dict[str, Any]:
    """Everything the page shows (see the module docstring); drawings go into ``pool``."""
    return with_drawings(plan_data(name, rig, plan, smooth_plan, pool.size, decision), pool,
                         sakuga, smooth)


@dataclass(frozen=True)
class PageResult:
    """What `write_page` wrote: the folder, the frame count, the distinct drawings, the size."""

    folder: Path
    frames: int
    drawings: int
    size: tuple[int, int]

    def line(self) -> str:
        return (f"wrote {self.folder / 'index.html'} ({self.frames} frames at {FPS} fps, "
                f"{self.drawings} distinct drawings at {self.size[0]}x{self.size[1]}); "
                "open it in a browser")


def _data_js(data: dict[str, Any]) -> str:
    text = json.dumps(data, separators=(",", ":"), ensure_ascii=False)
    return "window.SAKUGA_REVIEW = " + text.replace("</", "<\\/") + ";\n"


def _write_assets(folder: Path) -> None:
    for f in ASSET_FILES:
        write_bytes(folder / f, (PAGE_ASSETS / f).read_bytes())


def check_out(folder: Path) -> None:
    """Refuse an ``--out`` that is a file (a folder that does not exist yet is created), and
    an ``img/`` or ``parts/`` in it that is a symlink leading out of it (the page writes and
    removes drawings there)."""
    if folder.exists() and not folder.is_dir():
        raise OutputError("--out must be a folder for the review page (index.html, data.js, "
                          "img/)", file=folder)
    for sub in ("img", "parts"):
        check_stays_inside(folder, folder / sub, "-o")


def write_page(folder: str | Path, name: str, rig: Rig, plan: Plan, smooth_plan: Plan, *,
               scale: float = DEFAULT_SCALE, progress: Callable[[int], None] | None = None,
               decision: dict[str, Any] | None = None,
               notes: dict[str, Any] | None = None) -> PageResult:
    """Write the static review page of ``plan`` (sakuga) and ``smooth_plan`` into ``folder``.

    ``folder`` is created when needed; files of an earlier page there are
    replaced, and drawings in ``img/`` that this page does not use are removed.
    ``progress`` is called with 1 per distinct drawing rendered. ``notes``: the page's
    notes (`notes_data`; None: no notes file).
    """
    folder = Path(folder)
    check_out(folder)
    size = panel_size(rig, scale)
    sources = rig.load_sources(min(1.0, size[0] / rig.canvas.width, size[1] / rig.canvas.height))
    pool = DrawingPool(size, progress=progress)
    memo = PoseMemo(size)
    data = page_data(name, rig, plan, smooth_plan, pool,
                     memo.frames(FrameRenderer(rig, plan, size, sources=sources)),
                     memo.frames(FrameRenderer(rig, smooth_plan, size, sources=sources)),
                     decision)
    data["notes"] = notes if notes is not None else notes_data(None, [])
    wav = dialogue_wav(plan)
    sound = None
    if wav is not None:
        data["audio"], data["waveform"], sound = sound_data(wav, plan.n_frames)
    img = folder / "img"
    img.mkdir(parents=True, exist_ok=True)
    for n, png in pool.png.items():
        target = img / n
        if not (target.is_file() and target.read_bytes() == png):
            # renamed into place, not synced one by one (a fsync per drawing was a tenth of a
            # long page's time): a drawing a crash leaves unwritten or short differs from its
            # PNG and is written again by the next `review`
            write_bytes(target, png, durable=False)
    for old in img.iterdir():
        if _IMG_RE.match(old.name) and old.name not in pool.png:
            old.unlink()
    if sound is not None:
        from ..audio import write_pcm16

        (folder / "audio").mkdir(exist_ok=True)
        assert wav is not None
        with atomic_path(folder / data["audio"]["url"]) as tmp:
            write_pcm16(tmp, sound, wav.rate)
    _write_assets(folder)
    write_text(folder / "data.js", _data_js(data))
    write_text(folder / "data.json", json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    return PageResult(folder, plan.n_frames, len(pool.names), size)


# ---------------------------------------------------------------------------
# live mode

#: Drawings one ``/api/poses`` request may ask for.
MAX_POSES = 256
#: Names of drawings the page holds that one ``/api/plan`` request may give (``have``).
MAX_HAVE = 1000
#: Plans a live session keeps, by their settings (`LiveSession.replan`).
PLANS_KEPT = 32
#: The settings the page can change, and how each is checked (see `LiveSession.replan`).
LIVE_FIELDS = ("koma", "spacing", "tame", "tsume", "seed")
_BLENDS = {"normal": "source-over", "additive": "lighter", "multiply": "multiply",
           "screen": "screen"}


def live_values(settings) -> dict[str, Any]:
    """The values of `LIVE_FIELDS` in ``settings`` (what the page's controls show)."""
    return {"koma": settings.koma, "spacing": settings.spacing.value, "tame": settings.tame,
            "tsume": settings.tsume, "seed": settings.seed}


def decision_data(shot_file: Path | None, inputs: list[str], settings) -> dict[str, Any]:
    """The page's ``decision``: the shot file a choice is saved into, the inputs as typed (for
    the ``review ... --save`` command it shows), the controls' values and choices."""
    from ..timing import Spacing

    return {"shot_file": str(shot_file) if shot_file is not None else None, "inputs": inputs,
            "fields": list(LIVE_FIELDS), "spacings": [x.value for x in Spacing],
            "values": live_values(settings)}


_INTEGER_TEXT = re.compile(r"[+-]?[0-9]{1,30}")
_NUMBER_TEXT = re.compile(r"[+-]?(?:[0-9]{1,30}(?:\.[0-9]{0,30})?|\.[0-9]{1,30})"
                          r"(?:[eE][+-]?[0-9]{1,4})?")


def _shown(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else json.dumps(value, allow_nan=True)
    return text if len(text) <= 40 else text[:37] + "..."


def _page_number(changes: dict[str, Any], key: str, *, integer: bool = False
                 ) -> Any:
    """``changes[key]`` as the page sends it (a JSON number or the text of a form field) read
    as an integer or a number; None when absent or empty; else a `SettingsError`."""
    v = changes.get(key)
    if v is None or v == "":
        return None
    if isinstance(v, str) and (_INTEGER_TEXT if integer else _NUMBER_TEXT).fullmatch(v.strip()):
        return int(v) if integer else float(v)
    if checks.is_int(v):
        return int(v) if integer else float(v)
    if not integer and checks.is_real(v):
        return float(v)
    if integer and checks.is_real(v):
        if key == "koma":
            checks.KOMA.check(v, flag=key)
        raise SettingsError(f"{key} {_shown(v)}: expected a whole number")
    raise SettingsError(f"{key} {_shown(v)}: expected {'an integer' if integer else 'a number'}")


@dataclass(frozen=True)
class _Timing:
    """One timing a live session tried: its plan, `plan_data`, renderer and memo keys."""

    plan: Plan
    data: dict[str, Any]
    renderer: Any
    keys: list[bytes]


class LiveSession:
    """A shot re-planned on request, for the served page.

    ``write_page`` has written the static page into ``folder``; this keeps the
    rig, motion and the shot's settings, the proxy part images (written to
    ``folder/parts/``) and the names of the drawings already on disk.
    """

    def __init__(self, folder: Path, name: str, rig: Rig, motion, settings, *,
                 scale: float = DEFAULT_SCALE, settings_file: str | None = None,
                 shot_file: Path | None = None, notes_file: Path | None = None,
                 notes: list | None = None):
        from ..plan import build_plan
        from ..shot import apply_overrides

        self.folder, self.name, self.rig, self.motion = Path(folder), name, rig, motion
        self.settings = settings
        self.settings_file = settings_file
        #: the ``.shot.json`` that "save to shot" writes (None: the inputs are not a shot file)
        self.shot_file = Path(shot_file) if shot_file is not None else None
        self._saves: list[tuple[Any, Any]] = []  # (Saved, settings before it), for undo
        #: the ``NAME.notes.json`` that ``/api/notes`` writes (None: the page keeps no notes file)
        self.notes_file = Path(notes_file) if notes_file is not None else None
        self.notes = list(notes or [])  # as in the file: what a reloaded page shows
        self.size = panel_size(rig, scale)
        self.proxy = min(1.0, self.size[0] / rig.canvas.width, self.size[1] / rig.canvas.height)
        self.sources = rig.load_sources(self.proxy)
        self.lock = threading.Lock()
        self.smooth_plan = build_plan(name, rig, motion, apply_overrides(settings, smooth=True))
        # the page cannot change the dialogue: it is decoded once for every re-plan
        self.dialogue = None
        if settings.mouth.audio is not None and not settings.smooth:
            from ..audio import read_wav

            self.dialogue = read_wav(settings.mouth.audio)
        self.memo = PoseMemo(self.size)
        self._smooth_data = SmoothData.of(self.smooth_plan)
        self._smooth = self.memo.frames(FrameRenderer(rig, self.smooth_plan, self.size,
                                                      sources=self.sources))
        # the page's own drawings (the shot's timing and the smooth frames) are in the memo
        # from the start: a re-plan poses only drawings that no earlier timing had
        own_plan = build_plan(name, rig, motion, settings, settings_file=settings_file,
                              dialogue=self.dialogue)
        own = self.memo.frames(FrameRenderer(rig, own_plan, self.size, sources=self.sources))
        for f in range(self.smooth_plan.n_frames):
            own.named_pose(f)
            self._smooth.named_pose(f)
        self.parts = self._write_parts()
        self.on_disk = {p.name for p in (self.folder / "img").glob("*.png")}
        self._layers: dict[str, list[list[Any]]] = {}  # a drawing's pose as the page takes it
        #: the timings tried, the latest `PLANS_KEPT`, by their settings: each one's plan, its
        #: page data without the drawings (`plan_data`) and its frames' memo keys, all pure
        #: functions of the settings: going back to koma 2 after koma 3 plans nothing again
        self._plans: dict[Any, _Timing] = {settings: self._timing(own_plan)}
        self.planned = 0  # plans built for re-plans (the rest came from `_plans`)
        #: counts the re-plans asked for: a `poses` request stops when a re-plan comes
        self._replans = 0

    def _timing(self, plan: Plan) -> "_Timing":
        renderer = FrameRenderer(self.rig, plan, self.size, sources=self.sources)
        return _Timing(plan, plan_data(self.name, self.rig, plan, self.smooth_plan, self.size,
                                       smooth=self._smooth_data),
                       renderer, self.memo.keys(plan))

    def _write_parts(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        parts = self.folder / "parts"
        parts.mkdir(parents=True, exist_ok=True)
        self._ids: dict[int, str] = {}
        for pname, drawn in self.sources.items():
            urls = []
            for src in drawn:
                key = id(src)
                if key not in self._ids:
                    buf = io.BytesIO()
                    src.image.convert("RGBA").save(buf, format="PNG", compress_level=3)
                    data = buf.getvalue()
                    fname = hashlib.blake2b(data, digest_size=8).hexdigest() + ".png"
                    write_bytes(parts / fname, data)
                    self._ids[key] = f"parts/{fname}"
                urls.append(self._ids[key])
            out[pname] = urls
        return out

    def _pose_json(self, pose) -> list[list[Any]]:
        layers = []
        for p in pose.parts:
            src = self.sources[p.name][p.drawing]
            m = p.matrix @ src.to_drawing
            layers.append([self.parts[p.name][p.drawing],
                           [round(float(v), 6) for v in (m[0, 0], m[1, 0], m[0, 1], m[1, 1],
                                                         m[0, 2], m[1, 2])],
                           round(float(p.opacity), 6), _BLENDS.get(p.blend, "source-over")])
        return layers

    def settings_with(self, changes: dict[str, Any]):
        """The shot's settings with the page's values (each checked like the CLI flag)."""
        from ..shot import apply_overrides
        from ..timing import Spacing

        unknown = sorted(set(changes) - set(LIVE_FIELDS))
        if unknown:
            raise SettingsError(f"unknown setting {_shown(unknown[0])}; the page can change "
                                + ", ".join(LIVE_FIELDS))

        spacing = changes.get("spacing") or None
        if spacing is not None and (not isinstance(spacing, str)
                                    or spacing not in {s.value for s in Spacing}):
            raise SettingsError(f"spacing {_shown(spacing)}: choose from "
                                + ", ".join(s.value for s in Spacing))
        koma = _page_number(changes, "koma", integer=True)
        if koma is not None:
            checks.KOMA.check(koma, flag="koma")
        seed = _page_number(changes, "seed", integer=True)
        if seed is not None and abs(seed) > MAX_INTEGER:
            raise SettingsError(f"seed {seed}: expected an integer of at most {MAX_INTEGER} "
                                "(2**53) in size")
        return apply_overrides(self.settings, koma=koma,
                               spacing=Spacing(spacing) if spacing else None,
                               tame=_page_number(changes, "tame"),
                               tsume=_page_number(changes, "tsume"), seed=seed)

    def _drawing_json(self, name: str, pose) -> dict[str, Any]:
        """How the page gets a drawing: its image on disk, or its pose to composite."""
        if name in self.on_disk:
            return {"image": f"img/{name}", "name": name}
        layers = self._layers.get(name)
        if layers is None:
            layers = self._layers[name] = self._pose_json(pose)
        return {"layers": layers, "name": name}

    def replan(self, changes: dict[str, Any]) -> dict[str, Any]:
        """The page data for the shot with ``changes``.

        Drawings on disk come as ``images`` URLs, drawings posed before as
        ``poses`` (layers to composite), and drawings never seen as
        ``pending`` ``[index, "~DIGEST"]`` pairs that ``/api/poses`` poses
        when the page asks. ``changes["frame"]`` (optional) is the frame the
        page shows: its drawing is posed now, so it is on screen at once.
        ``changes["have"]`` (optional): the names (``HASH.png``) of the drawings
        the page holds composited; they come as their name only (no layers).
        """
        from ..plan import build_plan

        t0 = time.perf_counter()
        self._replans += 1  # a `poses` request under way stops at its next drawing
        changes = dict(changes)
        frame = changes.pop("frame", None)
        have = changes.pop("have", None)
        if have is not None and not (isinstance(have, list) and len(have) <= MAX_HAVE
                                     and all(isinstance(h, str) for h in have)):
            raise SakugaError(f'have: expected a list of at most {MAX_HAVE} drawing names '
                              '("HASH.png")')
        held = frozenset(have or ())
        settings = self.settings_with(changes)
        with self.lock:
            timing = self._plans.pop(settings, None)
            if timing is None:
                self.planned += 1
                timing = self._timing(build_plan(self.name, self.rig, self.motion, settings,
                                                 settings_file=self.settings_file,
                                                 dialogue=self.dialogue))
            self._plans[settings] = timing  # the latest last
            if len(self._plans) > PLANS_KEPT:
                del self._plans[next(iter(self._plans))]
            n_frames = timing.plan.n_frames
            if frame is not None and (isinstance(frame, bool) or not isinstance(frame, int)
                                      or not 0 <= frame < n_frames):
                raise SakugaError(f"frame {frame!r}: expected 0-{n_frames - 1}")
            pool = DrawingPool(self.size, render=False)
            sakuga = self.memo.frames(timing.renderer, lazy=True, keys=timing.keys)
            data = with_drawings(timing.data, pool, sakuga, self._smooth)
            names = list(pool.names)
            if frame is not None:  # the frame on screen: pose its drawing now
                i = data["sakuga"]["images"][frame]
                if pool.poses[names[i]] is None:
                    names[i], pool.poses[names[i]] = self.memo.resolve(names[i])
            data["images"], data["poses"], pending = [], {}, []
            for i, n in enumerate(names):
                if n.startswith("~"):
                    data["images"].append(None)
                    pending.append([i, n])
                    continue
                if n in held and n not in self.on_disk:
                    data["images"].append(None)  # the page has it: its name is enough
                    continue
                got = self._drawing_json(n, pool.poses.get(n))
                data["images"].append(got.get("image"))
                if "layers" in got:
                    data["poses"][i] = got["layers"]
            data["pending"] = pending
            # each drawing's name (HASH.png, or ~DIGEST until posed): the page keeps the
            # drawings it composited by name, so a timing seen before is not composited again
            data["names"] = names
        data["live"] = {"ms": round(1000 * (time.perf_counter() - t0)),
                        "composited": len(data["poses"]) + len(pending)}
        return data

    def poses(self, request: dict[str, Any]) -> dict[str, Any]:
        """``{"ids": ["~DIGEST", ...]}`` of the latest re-plan -> ``{"drawings": {id: {...}}}``:
        each drawing's ``image`` (a file already rendered) or ``layers`` (its pose)."""
        ids = request.get("ids")
        if set(request) - {"ids"} or not isinstance(ids, list) or not all(
                isinstance(i, str) for i in ids):
            raise SakugaError('expected {"ids": ["~DIGEST", ...]}')
        if len(ids) > MAX_POSES:
            raise SakugaError(f"{len(ids)} drawings asked at once; ask at most {MAX_POSES}")
        t0 = time.perf_counter()
        replans, out = self._replans, {}
        for i in ids:  # the lock is let go between drawings, so a re-plan is not kept waiting
            with self.lock:
                if self._replans != replans:
                    break  # a re-plan came: these drawings are no longer the page's
                out[i] = self._drawing_json(*self.memo.resolve(i))
        return {"drawings": out, "ms": round(1000 * (time.perf_counter() - t0)),
                "stale": len(out) < len(ids)}

    def _check_request(self, request: dict[str, Any], field: str, shape: str, does: str) -> None:
        """Refuse a request with fields other than ``shot`` and ``field``, or for another shot
        (``shape`` says what the request is, ``does`` what this server does for its shot)."""
        unknown = sorted(set(request) - {"shot", field})
        if unknown:
            raise SakugaError(f"{shape}; unknown field {unknown[0]!r}")
        if request.get("shot") != self.name:
            raise SakugaError(f"this server {does} {self.name!r} only, not "
                              f"{request.get('shot')!r}")

    def save(self, request: dict[str, Any]) -> dict[str, Any]:
        """Write the page's values into the shot file (`sakuga_render.review.decision`).

        ``request`` is ``{"shot": NAME, "changes": {...}}``: ``NAME`` must be
        this session's shot, ``changes`` the fields the page changed (as for
        ``/api/plan``). The file written is always this session's shot file.
        """
        from .decision import save_decision

        self._check_request(request, "changes", 'a save is {"shot": NAME, "changes": {...}}',
                            "saves the shot")
        if self.shot_file is None:
            raise SakugaError("the page was opened from a rig and a motion, not a .shot.json: "
                              "there is no shot file to save into; write one (README: Files: rig, motion, shot)")
        changes = request.get("changes", {})
        if not isinstance(changes, dict):
            raise SakugaError("changes: expected a JSON object of settings")
        chosen = self.settings_with(changes)
        with self.lock:
            saved = save_decision(self.shot_file, chosen)
            if saved.fields:
                self._saves.append((saved, self.settings))
            self.settings = chosen
        return {"saved": saved.to_json(), "line": saved.line(), "undo": bool(self._saves),
                **self.session()}

    def save_notes(self, request: dict[str, Any]) -> dict[str, Any]:
        """Write the page's notes into this session's notes file (`sakuga_render.review.notes`).

        ``request`` is ``{"shot": NAME, "notes": [{"frames": [A, B], "text": ...}, ...]}``, the
        whole list; ``NAME`` must be this session's shot. Every note is checked before the
        file is replaced (atomically); the file written is always this session's notes file.
        """
        from .notes import parse_notes, write_notes

        self._check_request(request, "notes", 'notes are {"shot": NAME, "notes": [...]}',
                            "keeps the notes of the shot")
        if self.notes_file is None:
            raise SakugaError("this page has no notes file to write; serve it with "
                              "sakuga-render review SHOT --serve")
        notes = parse_notes(request.get("notes"), self.smooth_plan.n_frames)
        with self.lock:
            write_notes(self.notes_file, self.name, notes)
            self.notes = notes
        return {"notes": [n.to_json() for n in notes],
                "line": f"wrote {len(notes)} note{'s' if len(notes) != 1 else ''} into "
                        f"{self.notes_file}"}

    def undo(self) -> dict[str, Any]:
        """Put the shot file back as it was before the last save."""
        from .decision import undo_save

        with self.lock:
            if not self._saves:
                raise SakugaError("nothing to undo: no save since the page was served")
            saved, before = self._saves[-1]
            undo_save(saved)
            self._saves.pop()
            self.settings = before
        return {"line": f"undone: {saved.shot_file} is as before the save",
                "undo": bool(self._saves), **self.session()}

    def session(self) -> dict[str, Any]:
        """What the page needs to show its live controls."""
        from ..timing import Spacing

        return {"fields": list(LIVE_FIELDS), "spacings": [x.value for x in Spacing],
                "values": live_values(self.settings),
                "shot": self.name,
                "save": str(self.shot_file) if self.shot_file is not None else None,
                "undo": bool(self._saves),
                "notes": str(self.notes_file) if self.notes_file is not None else None,
                "note_list": [n.to_json() for n in self.notes],
                "parts": sorted({u for urls in self.parts.values() for u in urls}),
                "background": list(opaque_background(self.rig.canvas.background))}


def endpoints(session: LiveSession) -> dict[str, Endpoint]:
    """The live page's API; every call passes the checks of :mod:`.server`."""
    return {"/api/session": Endpoint("GET", lambda _doc: session.session()),
            "/api/plan": Endpoint("POST", session.replan),
            "/api/poses": Endpoint("POST", session.poses),
            "/api/save": Endpoint("POST", session.save),
            "/api/undo": Endpoint("POST", lambda _doc: session.undo()),
            "/api/notes": Endpoint("POST", session.save_notes)}


def serve(session: LiveSession, port: int = 8024, *, quiet: bool = False,
          hosts: tuple[str, ...] = (), ready: Callable[[str], None] | None = None) -> None:
    """Serve the page and its live re-planning on ``127.0.0.1:port`` until interrupted.

    ``port`` 0 picks a free port; ``hosts`` are further ``Host`` names to accept.
    ``ready`` is called with the page's URL once the server listens.
    """
    serve_folder(session.folder, endpoints(session), port, hosts=hosts, quiet=quiet, ready=ready)
