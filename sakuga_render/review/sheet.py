"""Contact sheet: chosen frames rendered smooth (top row) and sakuga (bottom row), labelled.

Like the paper's Figures 7, 9 and 11: a strip of consecutive frames where
each column is one output frame, the smooth render above the sakuga render,
so a reviewer sees the holds (equal pictures in a row), where new drawings
start and how the mouth and eyes are repainted. Each column is headed by its
frame number; each sakuga cell is framed and labelled KEY (red, as the paper
marks keys), INBETWEEN (blue) or HELD (grey), with its body drawing number.
Long selections wrap into several strips of ``columns`` frames.

The cells are cropped to the character: the union of the parts' bounding
boxes over the chosen frames of both plans, padded, inside the canvas.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..camera import camera_values, view_matrix
from ..errors import OutputError
from ..io.atomic import write_bytes
from ..plan import Plan
from ..interfaces import RenderableRig
from .movie import EXPOSURE_COLOURS, FrameRenderer, label_font
from .timesheet import Track, sheet_tracks

__all__ = [
    "DEFAULT_COUNT",
    "default_frames",
    "parse_frame_list",
    "CROPS",
    "character_box",
    "crop_box",
    "SheetResult",
    "write_sheet",
]

#: Frames on a default sheet.
DEFAULT_COUNT = 16
#: Default cell height (pixels) when no scale is given.
CELL_HEIGHT_PX = 300
MAX_SCALE = 4.0


def default_frames(plan: Plan, count: int = DEFAULT_COUNT) -> list[int]:
    """The default selection: ``count`` consecutive frames around keys and blinks.

    Of all windows of ``count`` consecutive frames, the one with the best
    score is chosen, the earliest on a tie: 100 points per blink whose whole
    window (closing start to reopened) is inside, 10 per key inside, 1 per
    new body drawing inside. So a sheet shows a whole blink, the keys next to
    it and the holds between them. A shot shorter than ``count`` is shown
    whole.

    >>> # keys 0, 10, 25, 35 ... on 3s and a blink at 21-23: frames 10-25
    """
    n = plan.n_frames
    count = max(1, int(count))
    if n <= count:
        return list(range(n))
    tm = plan.time_map
    keys = np.zeros(n, dtype=np.int64)
    keys[list(tm.keys)] = 1
    starts = tm.starts.astype(np.int64)
    best, best_score = 0, None
    for a in range(0, n - count + 1):
        b = a + count - 1
        score = (100 * sum(1 for bl in plan.eyes.blinks if a <= bl.closing_start and bl.end <= b)
                 + 10 * int(keys[a:b + 1].sum()) + int(starts[a:b + 1].sum()))
        if best_score is None or score > best_score:
            best, best_score = a, score
    return list(range(best, best + count))


def parse_frame_list(text: str, n_frames: int) -> list[int]:
    """``"10-25"`` or ``"0,3,6"`` (or a mix, ``"0-5,12"``) -> frame numbers inside the shot.

    >>> parse_frame_list("0,3,6-8", 24)
    [0, 3, 6, 7, 8]
    """
    frames: list[int] = []
    for item in text.split(","):
        item = item.strip()
        try:
            if "-" in item:
                a_text, b_text = item.split("-", 1)
                a, b = int(a_text), int(b_text)
            else:
                a = b = int(item)
        except ValueError:
            raise OutputError(f"--frames: '{item}' is not a frame or a range; give e.g. 10-25 "
                              "or 0,3,6") from None
        if b < a:
            raise OutputError(f"--frames: '{item}' ends before it starts; give A-B with A <= B")
        if not (0 <= a and b <= n_frames - 1):
            raise OutputError(f"--frames: '{item}' is outside the shot (frames 0-{n_frames - 1})")
        frames.extend(range(a, b + 1))
    if not frames:
        raise OutputError("--frames is empty; give e.g. 10-25 or 0,3,6")
    return frames


CROPS = ("character", "face", "canvas")


def character_box(rig: RenderableRig, plans: list[Plan], frames: list[int], pad: float = 0.04,
                  parts: set[str] | None = None) -> tuple[int, int, int, int]:
    """Frame-pixel box ``(x0, y0, x1, y1)`` around the parts in ``frames`` of ``plans``.

    The union of the parts' transformed image rectangles (only ``parts``, if
    given) as the frame shows them (through the plan's camera, if it has one),
    padded by ``pad`` times the larger side, clipped to the canvas; the whole
    canvas when nothing is visible.
    """
    W, H = rig.canvas.width, rig.canvas.height
    lo = np.array([np.inf, np.inf])
    hi = np.array([-np.inf, -np.inf])
    for plan in plans:
        for f in frames:
            values = plan.values_at(f)
            view = view_matrix(camera_values(values), (W, H)) if plan.has_camera else np.eye(3)
            for part in rig.pose(values, None, plan.shapes_at(f)).parts:
                if parts is not None and part.name not in parts:
                    continue
                w, h = rig.drawing_size(part)
                pts = (np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1]], float)
                       @ (view @ part.matrix).T)
                lo = np.minimum(lo, pts[:, :2].min(axis=0))
                hi = np.maximum(hi, pts[:, :2].max(axis=0))
    if not np.all(np.isfinite(lo)):
        return 0, 0, W, H
    p = pad * max(hi - lo)
    x0, y0 = max(0, int(np.floor(lo[0] - p))), max(0, int(np.floor(lo[1] - p)))
    x1, y1 = min(W, int(np.ceil(hi[0] + p))), min(H, int(np.ceil(hi[1] + p)))
    if x1 <= x0 or y1 <= y0:
        return 0, 0, W, H
    return x0, y0, x1, y1


def crop_box(rig: RenderableRig, plans: list[Plan], frames: list[int], crop: str
             ) -> tuple[int, int, int, int]:
    """The canvas region the cells show, for ``crop`` in :data:`CROPS`.

    ``character``: every part, padded 4 %; ``face``: the mouth and eye parts,
    padded 60 % (a close-up to judge the mouth flaps and blinks; the whole
    character when the rig has no such parts); ``canvas``: the whole canvas.
    """
    if crop not in CROPS:
        raise OutputError(f"--crop '{crop}': choose from {', '.join(CROPS)}")
    if crop == "canvas":
        return 0, 0, rig.canvas.width, rig.canvas.height
    if crop == "face":
        face = rig.face_parts()
        if face:
            return character_box(rig, plans, frames, pad=0.6, parts=face)
    return character_box(rig, plans, frames)


@dataclass(frozen=True)
class SheetResult:
    """What `write_sheet` wrote.

    ``cells[k]`` is ``((x, y) of the smooth picture, (x, y) of the sakuga
    picture)`` of ``frames[k]``, top-left corners in sheet pixels; every
    picture is ``cell_size`` (width, height). ``box`` is the canvas region shown.
    """

    path: Path
    size: tuple[int, int]
    frames: tuple[int, ...]
    cell_size: tuple[int, int]
    scale: float
    cells: tuple[tuple[tuple[int, int], tuple[int, int]], ...] = ()
    box: tuple[int, int, int, int] = (0, 0, 0, 0)

    def line(self) -> str:
        f = self.frames
        span = (f"{f[0]}-{f[-1]}" if list(f) == list(range(f[0], f[-1] + 1))
                else ",".join(map(str, f)))
        return (f"wrote {self.path} ({len(f)} frames {span}, {self.size[0]}x{self.size[1]}: "
                "smooth above, sakuga below)")


def _render_cells(rig: RenderableRig, plan: Plan, frames: list[int], box, scale: float,
                  sources, progress: Callable[[int], None] | None = None) -> list[np.ndarray]:
    x0, y0, x1, y1 = box
    size = (max(1, round((x1 - x0) * scale)), max(1, round((y1 - y0) * scale)))
    r = FrameRenderer(rig, plan, size, box=box, sources=sources)
    cells = []
    for f in frames:
        cells.append(np.array(r.rgb(f)))
        if progress is not None:
            progress(1)
    return cells


_SHAPE_WORDS = {"1": "closed", "2": "mid", "3": "open"}
_CHANGED = (20, 20, 20)
_SAME = (165, 165, 165)


def _feature_words(features: list[Track], f: int) -> list[tuple[str, bool]]:
    """``[("mouth open", changed), ("hair 16", changed), ...]``: each track's drawing at ``f``.

    A mouth / eye track's drawing is its shape's word; a layer's, its drawing number.
    """
    return [(f"{t.name} {_SHAPE_WORDS.get(t.ids[f], t.ids[f]) if t.params else t.ids[f]}",
             f == 0 or t.ids[f] != t.ids[f - 1]) for t in features]


def _features_width(draw: ImageDraw.ImageDraw, features: list[Track], font) -> int:
    if not features:
        return 0
    widest = " · ".join(f"{t.name} closed" for t in features)
    return int(draw.textbbox((0, 0), widest, font=font)[2])


def _draw_features(draw: ImageDraw.ImageDraw, features: list[Track], f: int,
                   centre: tuple[int, int], font) -> None:
    """The mouth / eye drawings of frame ``f``, dark where a new one starts, grey where held."""
    words = _feature_words(features, f)
    if not words:
        return
    sep = " · "
    widths = [draw.textlength(w, font=font) for w, _ in words]
    sep_w = draw.textlength(sep, font=font)
    x = centre[0] - (sum(widths) + sep_w * (len(words) - 1)) / 2
    for i, ((word, changed), w) in enumerate(zip(words, widths)):
        if i:
            draw.text((x, centre[1]), sep, font=font, fill=_SAME)
            x += sep_w
        draw.text((x, centre[1]), word, font=font, fill=_CHANGED if changed else _SAME)
        x += w


def write_sheet(rig: RenderableRig, plan: Plan, smooth_plan: Plan, path: str | Path,
                frames: list[int] | None = None, *, scale: float | None = None,
                columns: int = 8, crop: str = "character",
                progress: Callable[[int], None] | None = None) -> SheetResult:
    """Write the contact sheet PNG of ``frames`` (default :func:`default_frames`).

    Parameters
    ----------
    rig : RenderableRig
    plan, smooth_plan : Plan
        The sakuga plan (bottom row) and the smooth plan (top row) of one shot.
    path : path
        The PNG file (its folder must exist).
    frames : list of int, optional
        Output frames to show, in order.
    scale : float, optional
        Render scale of the cells, in (0, 4]; default: the cells are about
        300 pixels tall.
    columns : int
        Frames per strip; more frames wrap into further strips.
    crop : {'character', 'face', 'canvas'}
        The region the cells show (:func:`crop_box`).
    progress : callable, optional
        Called with 1 per cell rendered (two per frame: smooth and sakuga).

    Returns
    -------
    SheetResult
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise OutputError(f"a contact sheet is a PNG; name it {path.stem}.png", file=path)
    if not path.parent.is_dir():
        raise OutputError(f"folder '{path.parent}' does not exist; create it or choose another "
                          "--out", file=path)
    if columns < 1:
        raise OutputError(f"--columns {columns}: expected an integer >= 1")
    frames = list(frames) if frames is not None else default_frames(plan)
    box = crop_box(rig, [plan, smooth_plan], frames, crop)
    bh = box[3] - box[1]
    if scale is None:
        scale = min(MAX_SCALE, CELL_HEIGHT_PX / bh)
    if not 0.0 < scale <= MAX_SCALE:
        raise OutputError(f"--scale {scale:g}: expected a factor in (0, {MAX_SCALE:g}]")
    sources = rig.load_sources(min(1.0, scale))
    top = _render_cells(rig, smooth_plan, frames, box, scale, sources, progress)
    bottom = _render_cells(rig, plan, frames, box, scale, sources, progress)
    ch, cw = top[0].shape[:2]

    # layout
    fs = max(11, min(20, round(ch / 16)))
    font, bold = label_font(fs), label_font(round(fs * 1.1))
    small = label_font(round(fs * 0.9))
    features = [t for t in sheet_tracks(plan) if t.name != "body"]
    title_font = label_font(round(fs * 1.25))
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    text_w = max([probe.textbbox((0, 0), s, font=bold)[2] for s in ("INBETWEEN", "drawing 000")]
                 + [_features_width(probe, features, small)])
    cell_w = max(cw, text_w + 8)
    gap = max(4, fs // 2)
    border = max(2, fs // 6)
    label_w = probe.textbbox((0, 0), "sakuga", font=bold)[2] + 2 * gap
    head_h = fs + 2 * gap          # frame numbers
    foot_h = 3 * fs + 4 * gap + 2 * border  # exposure, drawing, mouth / eyes
    strip_h = head_h + ch + gap + ch + foot_h
    cols = min(columns, len(frames))
    strips = -(-len(frames) // cols)
    title_h = round(fs * 1.25) + 3 * gap
    width = label_w + cols * (cell_w + gap) + gap
    height = title_h + strips * (strip_h + 2 * gap) + gap
    bg = (250, 250, 250)
    sheet = Image.new("RGB", (width, height), bg)
    draw = ImageDraw.Draw(sheet)

    s = plan.settings
    timing = "smooth" if s.smooth else f"on {s.koma}s, {s.spacing.value}"
    draw.text((gap, gap), f"{plan.name}: frames {frames[0]}-{frames[-1]}   top: smooth   "
              f"bottom: sakuga ({timing})", font=title_font, fill=(30, 30, 30))
    # colour legend at the right of the title
    x = width - gap
    for word in ("HELD", "INBETWEEN", "KEY"):
        colour = EXPOSURE_COLOURS[word.lower()]
        tw = draw.textbbox((0, 0), word, font=font)[2]
        x -= tw
        draw.text((x, gap + 2), word, font=font, fill=colour)
        x -= 2 * gap
    cells = []
    for k, f in enumerate(frames):
        row, col = divmod(k, cols)
        y = title_h + row * (strip_h + 2 * gap)
        x = label_w + col * (cell_w + gap)
        if col == 0:
            draw.text((gap, y + head_h + ch // 2), "smooth", font=bold, fill=(90, 90, 90),
                      anchor="lm")
            draw.text((gap, y + head_h + ch + gap + ch // 2), "sakuga", font=bold,
                      fill=(30, 30, 30), anchor="lm")
        exposure = plan.exposure(f)
        colour = EXPOSURE_COLOURS[exposure]
        draw.text((x + cell_w // 2, y + head_h - gap), str(f), font=bold, fill=(30, 30, 30),
                  anchor="ms")
        ix = x + (cell_w - cw) // 2
        sheet.paste(Image.fromarray(top[k], "RGB"), (ix, y + head_h))
        yb = y + head_h + ch + gap
        sheet.paste(Image.fromarray(bottom[k], "RGB"), (ix, yb))
        cells.append(((ix, y + head_h), (ix, yb)))
        width_px = border * (2 if exposure == "key" else 1)
        if exposure != "held":
            draw.rectangle((ix - width_px, yb - width_px, ix + cw + width_px - 1,
                            yb + ch + width_px - 1), outline=colour, width=width_px)
        fy = yb + ch + gap + 2 * border
        draw.text((x + cell_w // 2, fy), exposure.upper(), font=bold, fill=colour, anchor="mt")
        draw.text((x + cell_w // 2, fy + fs + gap), f"drawing {int(plan.time_map.drawing[f])}",
                  font=font, fill=(70, 70, 70), anchor="mt")
        _draw_features(draw, features, f, (x + cell_w // 2, fy + 2 * (fs + gap)), small)
    buf = io.BytesIO()
    sheet.save(buf, format="PNG", compress_level=6)
    write_bytes(path, buf.getvalue())
    return SheetResult(path, sheet.size, tuple(frames), (cw, ch), float(scale), tuple(cells),
                       box)

