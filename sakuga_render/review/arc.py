"""Arc plot: the path of one point of the character, with a dot per drawing and spacing charts.

Animators check a movement by its arc (the path a hand tip travels) and by
its spacing: where each inbetween sits between two keys. ``write_arc`` draws
both for one point:

* **the arc**, in canvas pixels (y down, as on screen): the smooth original's
  path through every frame as a line, a dot where each sakuga drawing puts the
  point, the keys as larger red dots with their frame numbers;
* **the spacing charts**, one bar per segment (key to key) as on a key
  drawing's margin: a tick at each drawing's place along the path between the
  two keys (the chord lengths from drawing to drawing, as a fraction of the
  segment's), so tame (ticks bunched at the start), tsume (at the end) and
  even spacing read at a glance.

The point (:func:`arc_point`): ``part`` names a rig part (default: the part
on the deepest bone, e.g. ``hand_l``; ties go to the longest path); the
point is the middle of the part image's edge farthest from its pivot (for a
hand pivoted at the wrist, the fingertips).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..io.atomic import write_bytes
from ..plan import Plan
from ..cutout import CutoutRig as Rig  # the arc needs the rig's bones and parts
from .graphs import DPI, KEY_COLOUR, SAKUGA_COLOUR, SMOOTH_COLOUR

__all__ = ["arc_point", "arc_path", "spacing_fractions", "write_arc"]


def _depth(rig: Rig, bone: str) -> int:
    parents = {b.name: b.parent for b in rig.bones}
    d = 0
    parent = parents.get(bone)
    while parent:
        parent, d = parents.get(parent), d + 1
    return d


def _tip(rig: Rig, part_name: str) -> np.ndarray:
    part = rig.part(part_name)
    w, h = part.drawings[0].size
    px, py = part.pivot
    mids = [(w / 2, 0.0), (w / 2, float(h)), (0.0, h / 2), (float(w), h / 2)]
    x, y = max(mids, key=lambda m: (m[0] - px) ** 2 + (m[1] - py) ** 2)
    return np.array([x, y, 1.0])


def arc_path(rig: Rig, plan: Plan, part: str) -> np.ndarray:
    """``(n_frames, 2)`` canvas positions of ``part``'s tip point in every frame of ``plan``.

    A frame where the part is hidden (opacity 0) gives NaN.
    """
    tip = _tip(rig, part)
    out = np.full((plan.n_frames, 2), np.nan)
    for f in range(plan.n_frames):
        pose = rig.pose(plan.values_at(f), None, plan.shapes_at(f))
        for p in pose.parts:
            if p.name == part:
                out[f] = (p.matrix @ tip)[:2]
                break
    return out


def arc_point(rig: Rig, smooth_plan: Plan, part: str | None = None) -> str:
    """The part whose tip is plotted: ``part`` if given (checked), else the deepest bone's part."""
    names = [p.name for p in rig.parts]
    if part is not None:
        if part not in names:
            from ..errors import did_you_mean

            raise OutputError(f"--arc '{part}' is not a part of the rig (parts: "
                              f"{', '.join(names)}){did_you_mean(part, names)}")
        return part
    if not names:
        raise OutputError("the rig has no parts: no arc to plot")
    deepest = max(_depth(rig, p.bone) for p in rig.parts)
    cands = [p.name for p in rig.parts if _depth(rig, p.bone) == deepest]
    if len(cands) == 1:
        return cands[0]

    def travel(name: str) -> float:
        path = arc_path(rig, smooth_plan, name)
        return float(np.nansum(np.hypot(*np.diff(path, axis=0).T)))

    return max(cands, key=lambda n: (travel(n), [-ord(c) for c in n]))


def spacing_fractions(path: np.ndarray, starts: list[int], a: int, b: int) -> list[float]:
    """Where each drawing from key ``a`` to key ``b`` sits, 0 (key a) to 1 (key b).

    ``starts``: the frames where drawings start inside ``[a, b]`` (``a`` and
    ``b`` included); the distance is the sum of the chords from drawing to
    drawing. A segment whose point does not move gives evenly spaced ticks.
    """
    pts = path[starts]
    chords = np.hypot(*np.diff(pts, axis=0).T)
    total = float(np.nansum(chords))
    if not np.isfinite(total) or total <= 1e-9:
        return [i / (len(starts) - 1) for i in range(len(starts))]
    return [0.0] + [float(v) for v in np.cumsum(np.nan_to_num(chords)) / total]


def write_arc(rig: Rig, plan: Plan, smooth_plan: Plan, path: str | Path, *,
              part: str | None = None) -> tuple[Path, str]:
    """Write the arc plot PNG of ``part`` (see the module docstring); return (path, part)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    part = arc_point(rig, smooth_plan, part)
    smooth = arc_path(rig, smooth_plan, part)
    sakuga = arc_path(rig, plan, part)
    tm = plan.time_map
    starts = [int(f) for f in np.flatnonzero(tm.starts)]
    keys = [int(k) for k in tm.keys]
    segs = [(a, b) for a, b in zip(keys, keys[1:])]

    fig = Figure(figsize=(12.0, 6.0 + 0.32 * len(segs)), dpi=DPI)
    FigureCanvasAgg(fig)
    h_in = 6.0 + 0.32 * len(segs)
    ax = fig.add_axes((0.07, (0.45 + 0.32 * len(segs) + 0.6) / h_in, 0.9,
                       (6.0 - 1.5) / h_in))
    ax.plot(smooth[:, 0], smooth[:, 1], color=SMOOTH_COLOUR, lw=2.0, label="smooth (every frame)",
            zorder=2)
    ax.plot(sakuga[starts, 0], sakuga[starts, 1], color="#bbbbbb", lw=0.8, zorder=1)
    inb = [f for f in starts if not tm.is_key[f]]
    ax.plot(sakuga[inb, 0], sakuga[inb, 1], "o", ms=4, color=SAKUGA_COLOUR,
            label="sakuga drawing", zorder=3)
    ax.plot(sakuga[keys, 0], sakuga[keys, 1], "o", ms=8, color=KEY_COLOUR,
            markeredgecolor="white", markeredgewidth=0.8, label="key", zorder=4)
    labelled: list[tuple[np.ndarray, list[int]]] = []  # keys at the same place share a label
    for k in keys:
        for at, ks in labelled:
            if np.hypot(*(sakuga[k] - at)) < 12.0:
                ks.append(k)
                break
        else:
            labelled.append((sakuga[k], [k]))
    for at, ks in labelled:
        ax.annotate(", ".join(map(str, ks)), xy=tuple(at), xytext=(6, 4),
                    textcoords="offset points", color=KEY_COLOUR, fontsize=8.5,
                    fontweight="bold")
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()
    ax.set_xlabel("x (canvas px)", fontsize=9)
    ax.set_ylabel("y (canvas px, down)", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.grid(True, color="#eeeeee", lw=0.6)
    ax.legend(loc="best", fontsize=8.5)
    ax.set_title(f"{plan.name}: arc of {part} (tip), koma {plan.settings.koma}, "
                 f"{plan.settings.spacing.value}", fontsize=11)

    sp = fig.add_axes((0.07, 0.45 / h_in, 0.9, 0.32 * len(segs) / h_in))
    for row, (a, b) in enumerate(segs):
        inside = [f for f in starts if a <= f <= b]
        if inside[-1] != b:
            inside.append(b)
        fr = spacing_fractions(sakuga, inside, a, b)
        y = len(segs) - 1 - row
        sp.plot([0, 1], [y, y], color="#333333", lw=1.0)
        sp.plot([0, 1], [y, y], "|", ms=12, color=KEY_COLOUR, mew=2)
        sp.plot(fr[1:-1], [y] * (len(fr) - 2), "|", ms=8, color=SAKUGA_COLOUR, mew=1.5)
        sp.annotate(f"{a} \u2192 {b}", xy=(0, y), xytext=(-8, 0), textcoords="offset points",
                    ha="right", va="center", fontsize=8)
    sp.set_xlim(-0.02, 1.02)
    sp.set_ylim(-0.7, len(segs) - 0.3)
    sp.set_yticks([])
    sp.set_xticks([0, 0.25, 0.5, 0.75, 1.0])
    sp.tick_params(labelsize=7.5)
    sp.set_xlabel("spacing between keys (fraction of the path from key to key)", fontsize=8.5)
    for side in ("top", "right", "left"):
        sp.spines[side].set_visible(False)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    write_bytes(path, buf.getvalue())
    return path, part
