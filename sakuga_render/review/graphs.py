"""Motion graphs: each animated channel's smooth curve and its sakuga steps, per channel group.

One PNG per group (the paper's Figures 6, 8 and 10): one row per channel that
moves, the original smooth curve as a line, the sakuga values as steps
(``steps-post``: a drawing holds from its frame to the next drawing), new
drawings as dots and keys as red dots with red frame numbers, on a frame axis
at 24 fps. The mouth figure shades the speech ranges and the eye figure the
blink windows, and both draw the three levels (closed / mid / open) as faint
lines. When the mouth follows a dialogue WAV, an extra row under the mouth
channel shows the sound: its envelope (RMS in 1/192 s bins, grey), the
per-frame envelope the speech ranges are found on (steps), each mouth hold's
loudness (the value that picked its shape, drawn on the mouth's frames, so
it leads the sound by the offset), and the thresholds, all as fractions of
the span from the clip's noise floor (0) to its speech level (1). Sound
frame ``j`` (the window centred on ``j / 24`` s) is drawn over the cell
``[j, j + 1)``, like the drawing of frame ``j``.

Groups (:func:`channel_groups`):

* a bone whose name carries a side (``_l`` / ``_r``, ``left`` / ``right``,
  ``.L`` / ``.R``) belongs to its limb, named after the topmost bone of the
  chain with the same side, without a trailing segment word (``upper``,
  ``lower``, ``fore``, a number): ``arm_l_upper``, ``arm_l_fore`` and
  ``hand_l`` form ``arm_l``;
* every other bone (root, torso, neck, head, ...) is in ``body``;
* mouth parameters form ``mouth``, eye parameters ``eyes``, part opacities
  ``parts`` and role-less parameters ``params``.

Figures are drawn with matplotlib's object API (``matplotlib.figure.Figure``,
the Agg canvas, no global state) at a fixed size and DPI, in the bundled
DejaVu Sans, so the same plan gives the same pixels.
"""

from __future__ import annotations

import io
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..io.atomic import write_bytes
from ..interfaces import HasBones, MotionSource
from ..plan import ChannelPlan, Plan
from ..shapes import Vowel

__all__ = [
    "DPI",
    "FIG_WIDTH_IN",
    "ROW_HEIGHT_IN",
    "FRAME_HEIGHT_IN",
    "ChannelGroup",
    "channel_groups",
    "figure_size_px",
    "moves",
    "write_graphs",
]

DPI = 100
FIG_WIDTH_IN = 12.0
ROW_HEIGHT_IN = 2.3
FRAME_HEIGHT_IN = 1.3  # title, legend and the frame axis

SMOOTH_COLOUR = "#7aa6d6"
SAKUGA_COLOUR = "#222222"
KEY_COLOUR = "#d62728"
SPEECH_COLOUR = "#f2c14e"
BLINK_COLOUR = "#8fb8e8"
AUDIO_COLOUR = "#9a9a9a"
HOLD_COLOUR = "#b5651d"
LEVEL_NAMES = ("closed", "mid", "open")

_SIDES = {"l", "r", "left", "right"}
_SEGMENT_WORDS = {"upper", "lower", "fore", "mid", "middle", "base", "tip", "end", "top",
                  "bottom", "inner", "outer"}


@dataclass(frozen=True)
class ChannelGroup:
    """A figure's worth of channels: ``name`` (the file suffix) and the channels, top first."""

    name: str
    channels: tuple[ChannelPlan, ...]


def _tokens(name: str) -> list[str]:
    return [t for t in re.split(r"[_.\-\s]+|(?<=[a-z])(?=[A-Z])", name) if t]


def _side(name: str) -> str | None:
    for t in _tokens(name):
        if t.lower() in _SIDES:
            return t.lower()[0]
    return None


def _limb_name(name: str) -> str:
    toks = _tokens(name)
    while len(toks) > 1 and (toks[-1].lower() in _SEGMENT_WORDS or toks[-1].isdigit()):
        toks.pop()
    return "_".join(toks)


def _bone_group(rig: HasBones | None, bone: str) -> str:
    side = _side(bone)
    if side is None:
        return "body"
    if rig is None:
        return _limb_name(bone)
    parents = {b.name: b.parent for b in rig.bones}
    top = bone
    parent = parents.get(top)
    while parent is not None and _side(parent) == side:
        top, parent = parent, parents.get(parent)
    return _limb_name(top)


def moves(values: np.ndarray, tol: float = 1e-9) -> bool:
    """True when ``values`` is not constant (a channel worth a graph)."""
    v = np.asarray(values, dtype=np.float64)
    return v.size > 0 and bool(np.ptp(v) > tol * max(1.0, float(np.abs(v).max())))


def channel_groups(plan: Plan, rig: HasBones | None = None, motion: MotionSource | None = None
                   ) -> list[ChannelGroup]:
    """Group the plan's channels into figures; channels that do not move are left out.

    A channel moves when its sakuga values or (given ``motion``) its smooth
    curve are not constant. Groups come in the rig's bone order (``body``
    first for a usual rig), then ``mouth``, ``eyes``, ``gaze``, ``brows``,
    ``parts``, ``params``.
    """
    order = {b.name: i for i, b in enumerate(rig.bones)} if rig is not None else {}
    n = plan.n_frames
    groups: dict[str, list[tuple[float, int, ChannelPlan]]] = {}
    for idx, c in enumerate(plan.channels):
        smooth = None
        source = motion.channel(c.target) if motion is not None else None
        if source is not None:
            smooth = source.evaluate(np.arange(n, dtype=np.float64))
        if not (moves(c.values) or (smooth is not None and moves(smooth))):
            continue
        if c.role == "mouth":
            name, rank = "mouth", 1e6
        elif c.role == "eye":
            name, rank = "eyes", 1e6 + 1
        elif c.role == "gaze":
            name, rank = "gaze", 1e6 + 1.3
        elif c.role == "brow":
            name, rank = "brows", 1e6 + 1.6
        elif c.target.kind == "bone":
            name, rank = _bone_group(rig, c.target.name), order.get(c.target.name, 1e5 + idx)
        elif c.target.kind == "camera":
            name, rank = "camera", 1e6 + 4
        elif c.target.kind == "part":
            name, rank = "parts", 1e6 + 2
        else:
            name, rank = "params", 1e6 + 3
        groups.setdefault(name, []).append((rank, idx, c))
    ranked = sorted(groups.items(), key=lambda kv: (min(r for r, _, _ in kv[1]), kv[0]))
    return [ChannelGroup(name, tuple(c for _, _, c in sorted(members, key=lambda m: m[:2])))
            for name, members in ranked]


def figure_size_px(rows: int) -> tuple[int, int]:
    """The PNG size ``(width, height)`` of a figure with ``rows`` channels."""
    return (round(FIG_WIDTH_IN * DPI), round((FRAME_HEIGHT_IN + ROW_HEIGHT_IN * rows) * DPI))


def _unit(c: ChannelPlan) -> str:
    prop = c.target.prop or ""
    if prop.endswith("_deg"):
        return "degrees"
    if prop in ("x", "y"):
        return "pixels"
    if prop.startswith("scale"):
        return "factor"
    return "value"


def _settings_text(plan: Plan) -> str:
    s = plan.settings
    if s.smooth:
        return "smooth plan (no koma)"
    text = f"on {s.koma}s, {s.spacing.value}"
    if s.spacing.value in ("tame", "both"):
        text += f" tame {s.tame:g}"
    if s.spacing.value in ("tsume", "both"):
        text += f" tsume {s.tsume:g}"
    if s.segments:
        text += f", {len(s.segments)} segment override" + ("s" if len(s.segments) > 1 else "")
    return text


def _frame_axis(ax, n: int, koma: int) -> None:
    from matplotlib.ticker import MultipleLocator

    major = 6 if n <= 48 else 12 if n <= 240 else 24 * max(1, round(n / 240))
    ax.xaxis.set_major_locator(MultipleLocator(major))
    if n <= 240:
        ax.xaxis.set_minor_locator(MultipleLocator(max(1, koma)))
    ax.set_xlim(-0.5, n + 0.5)
    ax.grid(True, which="major", axis="x", color="#d8d8d8", lw=0.8)
    ax.grid(True, which="minor", axis="x", color="#f0f0f0", lw=0.5)
    ax.grid(True, which="major", axis="y", color="#ececec", lw=0.6)
    ax.set_axisbelow(True)


def _draw_channel(ax, c: ChannelPlan, plan: Plan, motion: MotionSource | None, n: int,
                  top: bool, also: tuple[ChannelPlan, ...] = ()) -> None:
    tm = plan.time_map_of(c.layer)  # a layer's channel steps on its own layer's drawings
    ch = motion.channel(c.target) if motion is not None else None
    fine = np.linspace(0.0, n - 1, max(2, 8 * (n - 1) + 1))
    if ch is not None and c.role == "mouth" and plan.mouth.audio is not None:
        # the dialogue drives this mouth: the motion's own curve is shown faint, for reference
        ax.plot(fine, ch.evaluate(fine), color=SMOOTH_COLOUR, lw=1.2, ls=(0, (3, 2)), alpha=0.7,
                label="motion's mouth curve (not used: the audio drives the mouth)", zorder=2)
    elif ch is not None:
        ax.plot(fine, ch.evaluate(fine), color=SMOOTH_COLOUR, lw=2.2, label="smooth (original)",
                zorder=2)
    for other in also:  # eyes in sync share this row; their originals may differ
        och = motion.channel(other.target) if motion is not None else None
        if och is not None and (ch is None or
                                not np.array_equal(och.evaluate(fine), ch.evaluate(fine))):
            ax.plot(fine, och.evaluate(fine), color=SMOOTH_COLOUR, lw=1.4, ls=(0, (4, 2)),
                    label="smooth (original), other eye", zorder=2)
    x = np.arange(n + 1)
    y = np.append(c.values, c.values[-1])
    ax.plot(x, y, drawstyle="steps-post", color=SAKUGA_COLOUR, lw=1.6,
            label="sakuga (held drawings)", zorder=3)
    if c.role == "body":
        new = np.flatnonzero(tm.starts & ~tm.is_key)
        keys = np.flatnonzero(tm.starts & tm.is_key)
    else:
        change = np.ones(n, dtype=bool)
        change[1:] = (c.values[1:] != c.values[:-1]) | c.vowel_changes()
        new, keys = np.flatnonzero(change), np.array([], dtype=int)
    ax.plot(new, c.values[new], "o", ms=3.5, color=SAKUGA_COLOUR, label="new drawing", zorder=4)
    if c.role == "body":  # the body's keys mean nothing on a mouth or eye row
        for k in tm.keys:
            ax.axvline(k, color=KEY_COLOUR, lw=0.8, alpha=0.35, zorder=1)
    if len(keys):
        ax.plot(keys, c.values[keys], "o", ms=6.5, color=KEY_COLOUR, markeredgecolor="white",
                markeredgewidth=0.8, label="key (genga)", zorder=5)
    if top and c.role == "body":
        for k in tm.keys:
            ax.annotate(str(k), xy=(k, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(0, 2), textcoords="offset points", ha="center", va="bottom",
                        color=KEY_COLOUR, fontsize=8.5, fontweight="bold")
    if c.levels is not None:
        lo, mid, hi = c.levels
        for v, name in zip((lo, mid, hi), LEVEL_NAMES):
            ax.axhline(v, color="#999999", lw=0.7, ls=(0, (4, 3)), alpha=0.7, zorder=1)
            ax.annotate(name, xy=(1.0, v), xycoords=("axes fraction", "data"), xytext=(4, 0),
                        textcoords="offset points", va="center", fontsize=8.5, color="#666666")
        span = hi - lo if hi != lo else 1.0
        ax.set_ylim(lo - 0.12 * span, hi + 0.12 * span)
    if c.role == "mouth" and c.shapes is not None:
        for f in new:  # a vowel mouth: the vowel whose own drawing starts here
            drawn = c.shapes[f]
            if isinstance(drawn, Vowel):
                ax.annotate(drawn.value, xy=(f + 0.5, c.values[f]), xytext=(0, 3),
                            textcoords="offset points", ha="center", va="bottom", fontsize=8,
                            color=SAKUGA_COLOUR, fontweight="bold")
    if c.role == "mouth":
        ranges = dict(plan.mouth.speech).get(c.target.name, ())
        for i, (a, b) in enumerate(ranges):
            ax.axvspan(a, b + 1, color=SPEECH_COLOUR, alpha=0.18, lw=0, zorder=0,
                       label="speech range" if i == 0 else None)
    if c.role == "eye":
        mine = [b for b, members in zip(plan.eyes.blinks, plan.eyes.blink_channels)
                if c.target.name in members]
        for i, blink in enumerate(mine):
            b_ = blink
            ax.axvspan(b_.closing_start, b_.end + 1, color=BLINK_COLOUR, alpha=0.25, lw=0,
                       zorder=0, label="blink window" if i == 0 else None)
            ax.annotate(f"n_eye={b_.n_eye}", xy=((b_.closing_start + b_.end + 1) / 2, 0.0),
                        xycoords=("data", "axes fraction"), xytext=(0, 3),
                        textcoords="offset points", ha="center", va="bottom", fontsize=8,
                        color="#3b6ea8")
    label = " = ".join(x.target.label for x in (c, *also))
    ax.set_ylabel(f"{label}\n({_unit(c)})", fontsize=9 if not also else 8)
    ax.tick_params(labelsize=8.5)


def _draw_audio(ax, plan: Plan, n: int) -> None:
    """The dialogue row under the mouth channel (see the module docstring)."""
    from ..audio import FINE

    a = plan.mouth.audio
    assert a is not None  # drawn only for a plan with dialogue
    th = a.thresholds
    x_fine = (np.arange(a.fine.size) + 0.5) / FINE
    ax.fill_between(x_fine, 0.0, a.fine, color=AUDIO_COLOUR, alpha=0.45, lw=0, zorder=1,
                    label=f"sound envelope ({a.wav.path.name})")
    ax.plot(np.arange(n + 1), np.append(a.heard, a.heard[-1]), drawstyle="steps-post",
            color="#555555", lw=1.0, zorder=2, label="frame loudness (sound time)")
    for i, h in enumerate(a.holds):
        ax.plot([h.first, h.last + 1], [h.loudness, h.loudness], color=HOLD_COLOUR, lw=2.2,
                solid_capstyle="butt", zorder=3,
                label=f"hold loudness (mouth leads by {a.offset})" if i == 0 else None)
    lines = [(th.speech_on, "speech on", (0, (5, 3))), (th.speech_off, "speech off", (0, (2, 2))),
             (th.mid, "mid", (0, (1, 2))), (th.open, "open", (0, (1, 2)))]
    lines.sort(key=lambda t: t[0])
    for i, (v, name, style) in enumerate(lines):
        ax.axhline(v, color="#777777", lw=0.8, ls=style, zorder=1)
        # neighbouring labels closer than a label's height are nudged apart
        near_below = i > 0 and v - lines[i - 1][0] < 0.08
        near_above = i + 1 < len(lines) and lines[i + 1][0] - v < 0.08
        dy = 4 if near_below else -4 if near_above else 0
        ax.annotate(f"{name} {v:g}", xy=(1.0, v), xycoords=("axes fraction", "data"),
                    xytext=(4, dy), textcoords="offset points", va="center", fontsize=7.5,
                    color="#666666")
    for s_, e in a.ranges:
        ax.axvspan(s_, e + 1, color=SPEECH_COLOUR, alpha=0.18, lw=0, zorder=0)
    top = max(1.25, float(np.max(a.fine, initial=0.0))) * 1.3  # room for the legend
    ax.set_ylim(0.0, min(top, 3.5))
    ax.set_ylabel("dialogue\n(floor 0, speech 1)", fontsize=9)
    ax.tick_params(labelsize=8.5)
    ax.legend(loc="upper right", fontsize=8, frameon=True, framealpha=0.85, ncol=3)
    if a.level == 0.0:
        ax.annotate("silent clip: the mouth stays closed", xy=(0.5, 0.5),
                    xycoords="axes fraction", ha="center", fontsize=9, color="#666666")


def _rows(group: ChannelGroup) -> tuple[tuple[ChannelPlan, ...], tuple[ChannelPlan, ...]]:
    """The channels drawn as rows, and the eyes merged into the first row.

    Eyes whose sakuga values agree on every frame (their blinks are in sync)
    share one row, labelled ``eye_l_open = eye_r_open``.
    """
    chans = group.channels
    if group.name == "eyes" and len(chans) > 1 and all(
            np.array_equal(c.values, chans[0].values) for c in chans[1:]):
        return chans[:1], chans[1:]
    return chans, ()


def _figure(group: ChannelGroup, plan: Plan, motion: MotionSource | None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = plan.n_frames
    audio_row = group.name == "mouth" and plan.mouth.audio is not None
    shown, merged = _rows(group)
    rows = len(shown) + (1 if audio_row else 0)
    w, h = figure_size_px(rows)
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    top_in, bottom_in = 0.78, 0.52
    fig.subplots_adjust(left=0.11, right=0.93, top=1 - top_in / (h / DPI),
                        bottom=bottom_in / (h / DPI), hspace=0.32)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    for i, (ax, c) in enumerate(zip(axes, shown)):
        _draw_channel(ax, c, plan, motion, n, top=(i == 0), also=merged if i == 0 else ())
        _frame_axis(ax, n, plan.settings.koma)
    if audio_row:
        _draw_audio(axes[-1], plan, n)
        _frame_axis(axes[-1], n, plan.settings.mouth.koma)
    axes[-1].set_xlabel("frame (24 fps)", fontsize=9.5)
    fig.suptitle(f"{plan.name}: {group.name}    smooth vs sakuga ({_settings_text(plan)}); "
                 "red = keys", x=0.11, ha="left", y=1 - 0.12 / (h / DPI), va="top", fontsize=11.5)
    handles, labels = {}, []
    for ax in axes[:len(shown)]:
        for hd, lb in zip(*ax.get_legend_handles_labels()):
            if lb not in handles:
                handles[lb] = hd
                labels.append(lb)
    fig.legend([handles[lb] for lb in labels], labels, loc="upper left", ncol=len(labels),
               bbox_to_anchor=(0.105, 1 - 0.36 / (h / DPI)), frameon=False, fontsize=9,
               handlelength=2.2, columnspacing=1.4)
    return fig


def write_graphs(plan: Plan, motion: MotionSource | None, out_dir: str | Path, *,
                 rig: HasBones | None = None, name: str | None = None,
                 progress: Callable[[int], None] | None = None) -> list[Path]:
    """Write one motion-graph PNG per channel group into ``out_dir``; return their paths.

    Parameters
    ----------
    plan : Plan
        The sakuga plan (its values are drawn as steps).
    motion : MotionSource or None
        The smooth motion (its curves are drawn as lines); None draws steps only.
    out_dir : path
        The folder (created if needed). Files are ``<name>_<group>.png``.
    rig : HasBones, optional
        Used to group bones by limb (see the module docstring).
    name : str, optional
        File prefix, default the plan's name.
    progress : callable, optional
        Called with 1 per graph written.

    Returns
    -------
    list of Path
        In group order (:func:`channel_groups`). A figure with ``r`` rows is
        :func:`figure_size_px` ``(r)`` pixels.
    """
    from ..io.images import ensure_output_folder

    out = ensure_output_folder(out_dir)
    groups = channel_groups(plan, rig, motion)
    if not groups:
        raise OutputError("no channel moves in this shot: nothing to graph", file=out)
    prefix = name or plan.name
    paths = []
    for g in groups:
        fig = _figure(g, plan, motion)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
        path = out / f"{prefix}_{g.name}.png"
        write_bytes(path, buf.getvalue())
        paths.append(path)
        if progress is not None:
            progress(1)
    return paths
