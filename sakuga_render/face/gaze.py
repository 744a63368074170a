"""The gaze: where the eyes look, timed as anime eyes are (目線): darts, not slides.

Pure functions, no I/O. The gaze channels are the rig's ``gaze`` parameters
(pupils / irises that move inside the eyes; a Live2D motion's
``ParamEyeBallX`` / ``ParamEyeBallY`` / ``ParamEyeBallForm``); their curves
come from the motion, or from the shot's ``gaze.looks`` poses. All of them
move together, as one drawing of the eyes. The rules
(``docs/timing-model.md``, Gaze and brows; `sakuga_render.face.darts`):

* a quick move (at most ``gaze.quick`` frames) is a **dart**: the new pose in
  one drawing, or two with the **cushion** (``gaze.cushion``); a slower move
  goes on the koma; every drawing is held at least the koma;
* a dart at least ``gaze.blink`` of the range wide, or a **head turn** of at
  least ``gaze.turn`` degrees on one of the ``gaze.head`` channels, gets a
  **blink**: the eyes shut on the frame the gaze (or the head's drawing)
  changes and open on the new look, unless a blink of the motion is near
  (:data:`BLINK_NEAR` frames); a dart under a blink has no cushion.

:func:`plan_gaze` is the gaze's part of `sakuga_render.plan.build_plan`; the
blinks it asks for are painted by `sakuga_render.face.eyes.plan_eyes`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..channels import ChannelPlan
from ..errors import SettingsError
from ..interfaces import MotionSource
from ..motion import Target
from ..rig import Parameter, Role
from ..shot import SakugaSettings
from ..timing import TimeMap
from .darts import Change, Move, channel_moves, dart_track, find_moves, part_summary
from .eyes import BLINK_GAP_FRAMES, Blink

__all__ = ["BLINK_NEAR", "TURN_FRAMES", "GazePlan", "plan_gaze", "looks_curve", "turn_blink"]

#: A blink of the motion this close (frames) to a dart or a head turn is its blink.
BLINK_NEAR = BLINK_GAP_FRAMES
#: A head turn taking more than this many frames (a slow look round) gets no blink.
TURN_FRAMES = 24
#: Moves smaller than this fraction of the range are no move (the pose holds).
TOLERANCE = 0.02


@dataclass(frozen=True)
class GazePlan:
    """The gaze of a planned shot, beside its channels (role ``gaze``).

    ``channels``: the gaze parameters; per parameter, ``moves`` (found in its
    curve) and ``changes`` (its new drawings); ``blinks``: the blinks the gaze
    asks the eyes for, each with its reason (``dart`` or ``turn``).
    """

    channels: tuple[str, ...] = ()
    moves: tuple[tuple[Move, ...], ...] = ()
    changes: tuple[tuple[Change, ...], ...] = ()
    blinks: tuple[tuple[Blink, str], ...] = ()

    def summary(self) -> dict[str, Any]:
        """The plan summary's ``gaze`` entry."""
        return {**part_summary(self.channels, self.moves, self.changes),
                "blinks": [{"frame": b.c_start, "reason": why} for b, why in self.blinks]}


def looks_curve(poses: Sequence[tuple[int, float]], n: int, default: float) -> np.ndarray:
    """A gaze curve from the shot's held looks: each ``(frame, value)`` from its frame on
    (``default`` before the first).

    >>> looks_curve([(2, 1.0), (5, -1.0)], 7, 0.0).tolist()
    [0.0, 0.0, 1.0, 1.0, 1.0, -1.0, -1.0]
    """
    v = np.full(n, float(default))
    for frame, value in poses:
        if frame < n:
            v[frame:] = value
    return v


def turn_blink(frame: int, koma: int, n: int) -> Blink | None:
    """The blink on a dart or a head turn at ``frame``: shut from ``frame`` for a koma, then
    the mid drawing (`Blink.from_runs`), open two frames after; None when the shot ends first."""
    c_end = frame + koma - 1
    if frame < 0 or c_end + 2 > n:
        return None
    return Blink.from_runs(frame, frame, c_end, c_end + 2, n)


def _near(frame: int, blinks: Sequence[Blink], koma: int) -> bool:
    margin = max(BLINK_NEAR, koma + 2)
    return any(b.closing_start - margin <= frame <= b.end + margin for b in blinks)


def _turn_frames(parameters: Sequence[Parameter], motion: MotionSource,
                 settings: SakugaSettings, tm: TimeMap) -> list[int]:
    """The frames where a head turn's drawing starts: a move of a ``gaze.head`` channel of at
    least ``gaze.turn`` degrees within `TURN_FRAMES`, on the first body drawing after its start."""
    n = motion.n_frames
    starts = np.flatnonzero(tm.starts)
    out = []
    for c in motion.channels:
        if c.target.label not in settings.gaze.head:
            continue
        v = c.evaluate(np.arange(n, dtype=np.float64))
        for mv in find_moves(v[None, :] / settings.gaze.turn, 0.5):
            if mv.size >= 1.0 and mv.frames <= TURN_FRAMES:
                after = starts[starts > mv.first]
                if after.size:
                    out.append(int(after[0]))
    return sorted(set(out))


def plan_gaze(parameters: Sequence[Parameter], motion: MotionSource, settings: SakugaSettings,
              tm: TimeMap, *, blinks: Sequence[Blink] = (), eyes: bool = True,
              settings_file: str | None = None) -> tuple[list[ChannelPlan], GazePlan]:
    """The gaze channels of a shot, darted; and the blinks they ask for.

    ``blinks`` are the blinks found in the motion's eye curves (a dart or a
    turn near one asks for none); ``eyes``: whether the rig has eyes to
    blink with.
    """
    n = motion.n_frames
    frames = np.arange(n, dtype=np.float64)
    gs = settings.gaze
    gaze = [p for p in parameters if p.role is Role.GAZE]
    names = [p.name for p in gaze]
    looks = dict(gs.looks)
    for name in looks:
        if name not in names:
            raise SettingsError(f"sakuga.gaze.looks: '{name}' is not a gaze parameter of the rig "
                                f"(gaze parameters: {', '.join(names) or 'none'}); give the "
                                "parameter the role \"gaze\" or remove its looks",
                                file=settings_file)
    curves, used, keys = [], [], []
    for p in gaze:
        ch = motion.channel(Target("parameter", p.name))
        if p.name in looks:
            curves.append(looks_curve(looks[p.name], n, p.default))
            keys.append(tuple(float(f) for f, _ in looks[p.name]))
        elif ch is not None:
            curves.append(ch.evaluate(frames))
            keys.append(ch.key_frames)
        else:
            continue
        used.append(p)
    if not used:
        return [], GazePlan()
    targets = [Target("parameter", p.name) for p in used]
    if settings.smooth:
        return ([ChannelPlan(t, "gaze", v) for t, v in zip(targets, curves)],
                GazePlan(tuple(p.name for p in used)))
    koma = settings.koma
    ranges = [(p.min, p.max) for p in used]
    moves = channel_moves(curves, ranges, keys, n, koma, TOLERANCE)
    starts: list[dict[int, int]] = [{} for _ in used]
    asked: list[tuple[int, str]] = []  # (frame, reason) of the blinks the gaze asks for
    taken = list(blinks)

    def ask(frame: int, why: str) -> bool:
        b = turn_blink(frame, koma, n)
        if b is None or _near(frame, taken, koma):
            return False
        asked.append((frame, why))
        taken.append(b)
        return True

    def quick_moves(test):
        return [(i, j) for i, mine in enumerate(moves) for j, mv in enumerate(mine)
                if mv.frames <= gs.quick and test(mv)]

    if eyes:
        for t in _turn_frames(parameters, motion, settings, tm):
            # a dart during the turn goes under its blink: the eyes open on the new look
            under = quick_moves(lambda mv, t=t: mv.first - koma < t <= mv.last + 1)
            if ask(t, "turn"):
                for i, j in under:
                    starts[i][j] = t
        for i, j in quick_moves(lambda mv: mv.size >= gs.blink):
            f = moves[i][j].first + 1
            if j in starts[i]:
                continue
            shared = [a for a, _ in asked if abs(a - f) <= koma]
            if shared or ask(f, "dart"):
                starts[i][j] = shared[0] if shared else f
    values: list[np.ndarray] = []
    changes: list[tuple[Change, ...]] = []
    for curve, (lo, hi), mine, st in zip(curves, ranges, moves, starts):
        v, made_ch = dart_track(curve[None, :], mine, koma, gs.quick, gs.cushion, starts=st,
                           blinked=set(st), spans=np.array([hi - lo]))
        values.append(v[0])
        changes.append(tuple(made_ch))
    # a dart held back (its drawing before had not had its koma) takes its blink with it
    made = []
    for frame, why in asked:
        shown = [c.frame for ch, st in zip(changes, starts) for c in ch
                 if c.kind == "blink" and st.get(c.move) == frame]
        b = turn_blink(min(shown, default=frame), koma, n) or turn_blink(frame, koma, n)
        if b is not None:
            made.append((b, why))
    channels = [ChannelPlan(t, "gaze", v) for t, v in zip(targets, values)]
    return channels, GazePlan(tuple(p.name for p in used), tuple(tuple(m) for m in moves),
                              tuple(changes), tuple(sorted(made, key=lambda m: m[0].c_start)))
