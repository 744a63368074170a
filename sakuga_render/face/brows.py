"""The brows: brow poses (height, angle, form) snapped like the gaze, leading the mouth.

Pure functions, no I/O. The brow channels are the rig's ``brow`` parameters
(a Live2D motion's ``ParamBrow*``); all of them move together, as one drawing
of the brows. The rules (``docs/timing-model.md``, Gaze and brows;
`sakuga_render.face.darts`): a quick move (at most ``brows.quick`` frames)
snaps to its new pose in one drawing, or two with the cushion
(``brows.cushion``); a slower one goes on the koma; every drawing is held at
least the koma; a brow change near the mouth's onset (within a koma of it)
comes ``brows.lead`` frames before the mouth opens, as the brows lead the
line. :func:`plan_brows` is the brows' part of `sakuga_render.plan.build_plan`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..channels import ChannelPlan
from ..interfaces import MotionSource
from ..motion import Target
from ..rig import Parameter, Role
from ..shot import SakugaSettings
from ..timing import TimeMap
from .darts import Change, Move, channel_moves, dart_track, part_summary

__all__ = ["BrowPlan", "plan_brows", "mouth_onsets"]

#: Moves smaller than this fraction of the range are no move (the pose holds).
TOLERANCE = 0.02


@dataclass(frozen=True)
class BrowPlan:
    """The brows of a planned shot, beside their channels (role ``brow``): the brow
    parameters and, per parameter, the moves found in its curve and its new drawings."""

    channels: tuple[str, ...] = ()
    moves: tuple[tuple[Move, ...], ...] = ()
    changes: tuple[tuple[Change, ...], ...] = ()

    def summary(self) -> dict[str, Any]:
        """The plan summary's ``brows`` entry."""
        return part_summary(self.channels, self.moves, self.changes)


def mouth_onsets(mouth: Sequence[ChannelPlan]) -> list[int]:
    """The frames where a mouth channel opens from closed (its shape leaves the lowest level)."""
    out: set[int] = set()
    for c in mouth:
        if c.levels is None:
            continue
        closed = np.asarray(c.values) <= c.levels[0]
        out.update(int(f) for f in np.flatnonzero(closed[:-1] & ~closed[1:]) + 1)
    return sorted(out)


def plan_brows(parameters: Sequence[Parameter], motion: MotionSource, settings: SakugaSettings,
               tm: TimeMap, *, onsets: Sequence[int] = ()) -> tuple[list[ChannelPlan], BrowPlan]:
    """The brow channels of a shot, snapped; ``onsets``: the mouth's onset frames
    (:func:`mouth_onsets`), which a brow change near one leads by ``brows.lead`` frames."""
    n = motion.n_frames
    frames = np.arange(n, dtype=np.float64)
    used, curves, keys = [], [], []
    for p in parameters:
        ch = motion.channel(Target("parameter", p.name)) if p.role is Role.BROW else None
        if ch is not None:
            used.append(p)
            curves.append(ch.evaluate(frames))
            keys.append(ch.key_frames)
    if not used:
        return [], BrowPlan()
    targets = [Target("parameter", p.name) for p in used]
    if settings.smooth:
        return [ChannelPlan(t, "brow", v) for t, v in zip(targets, curves)], \
            BrowPlan(tuple(p.name for p in used))
    bs, koma = settings.brows, settings.koma
    ranges = [(p.min, p.max) for p in used]
    moves = channel_moves(curves, ranges, keys, n, koma, TOLERANCE)
    values: list[np.ndarray] = []
    changes: list[tuple[Change, ...]] = []
    for curve, (lo, hi), mine in zip(curves, ranges, moves):
        starts = {}
        for j, mv in enumerate(mine):
            near = [o for o in onsets if abs(o - (mv.first + 1)) <= koma]
            if near:
                starts[j] = max(near[0] - bs.lead, 0)
        v, made_ch = dart_track(curve[None, :], mine, koma, bs.quick, bs.cushion, starts=starts,
                           spans=np.array([hi - lo]))
        values.append(v[0])
        changes.append(tuple(made_ch))
    return ([ChannelPlan(t, "brow", v) for t, v in zip(targets, values)],
            BrowPlan(tuple(p.name for p in used), tuple(tuple(m) for m in moves),
                     tuple(changes)))
