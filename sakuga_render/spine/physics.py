"""Spine 4.2 and 4.3 physics constraints: the spring simulation, stepped as spine-core steps it.

A physics constraint moves one bone (``x``, ``y``: its position; ``rotate``,
``shearX``: its x axis; ``scaleX``: its length) as if it were a weight on a
damped spring that lags behind the animated motion (``inertia``), is pulled
back (``strength``), loses speed (``damping``, per 1/60 s), weighs ``mass``,
and feels ``wind`` and ``gravity`` (in units of the skeleton's
``referenceScale``). ``mix`` blends the result in, ``limit`` caps how far the
bone's own movement in one update pushes the spring (world units per second),
and the spring is integrated in fixed steps of ``1 / fps`` seconds (default
60), the time left over carried to the next update.

The simulation has a state (offsets, velocities, the bone's last position),
so a pose depends on the frames before it. The rule used here (stated in
``docs/spine.md`` and ``docs/timing-model.md``): the animation is played
from frame 0 at 24 fps, as a runtime plays it (``skeleton.update(1/24)``,
the animation applied at ``frame / 24``, ``updateWorldTransform(Physics.update)``
per frame); `simulate` records every constraint's state after each frame
(`PhysicsTrack`), once, when the skeleton is loaded. A pose at a frame's
time applies that frame's state (spine-core's ``Physics.pose``); a pose at a
time ``s`` between frames ``f`` and ``f + 1`` applies the state of one more
runtime update from frame ``f`` by ``s - f / 24`` seconds with the animation
at ``s`` (`PhysicsTrack.state_at`). Every time ``s`` so has one state, the
same whatever frame range is rendered.

The formulas follow spine-core 4.2's ``PhysicsConstraint.update`` (learnt
from it, written anew here), with the skeleton at the origin with scale 1
and y up. Spine 4.3 (`PhysicsData.lag`) draws the spring between its last two
steps: each update keeps how far the last steps moved each offset (its lag)
and shows the offset less the lag times ``1 - remaining / step``, the part
of a step the time left over has not reached; and it can scale the bone's y
axis with x (`PhysicsData.scale_y_mode`). With no lag kept the formulas are
4.2's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..limits import MAX_PHYSICS_STEPS_PER_FRAME
from ..motion import Target
from .bones import RAD_DEG, SPINE_PI, BoneLocal, world_transform
from .model import PHYSICS_VALUES, PhysicsData, physics_setup

PI2 = SPINE_PI * 2
INV_PI2 = 1 / PI2
#: Frames are told from in-between times to this precision (seconds).
_SNAP = 1e-9
#: In-between states kept at most (then forgotten and computed again when asked).
_MEMO = 1024


#: The fields of a constraint's simulation state, in the order `PhysicsTrack` stores them.
STATE_FIELDS = ("reset", "ux", "uy", "cx", "cy", "tx", "ty", "x_offset", "x_velocity",
                "y_offset", "y_velocity", "rotate_offset", "rotate_velocity", "scale_offset",
                "scale_velocity", "remaining", "last_time", "x_lag", "y_lag", "rotate_lag",
                "scale_lag")


class PhysicsState:
    """One constraint's simulation state (mutable while a frame is solved)."""

    __slots__ = STATE_FIELDS
    reset: float  # 1: the next update only records the bone's position
    ux: float
    uy: float
    cx: float
    cy: float
    tx: float
    ty: float
    x_offset: float
    x_velocity: float
    y_offset: float
    y_velocity: float
    rotate_offset: float
    rotate_velocity: float
    scale_offset: float
    scale_velocity: float
    remaining: float
    last_time: float
    x_lag: float
    y_lag: float
    rotate_lag: float
    scale_lag: float

    def __init__(self, row: Sequence[float] | np.ndarray | None = None):
        if row is None:  # a new constraint: nothing simulated yet
            row = (1.0,) + (0.0,) * (len(STATE_FIELDS) - 1)
        for name, v in zip(STATE_FIELDS, row):
            setattr(self, name, float(v))

    def row(self) -> tuple[float, ...]:
        return tuple(getattr(self, name) for name in STATE_FIELDS)

    def reset_to(self, time: float) -> None:
        """The runtime's ``reset``: the spring at rest, restarting at skeleton time ``time``."""
        self.remaining, self.last_time, self.reset = 0.0, time, 1.0
        for name in ("x_offset", "x_velocity", "y_offset", "y_velocity", "rotate_offset",
                     "rotate_velocity", "scale_offset", "scale_velocity", "x_lag", "y_lag",
                     "rotate_lag", "scale_lag"):
            setattr(self, name, 0.0)


def _clamp(v: float, q: float) -> float:
    return q if v > q else -q if v < -q else v


def apply_physics(world: list[float], length: float, c: PhysicsData, st: PhysicsState,
                  values: Sequence[float], time: float | None, reference_scale: float) -> bool:
    """Constraint ``c`` on its bone's world transform ``world`` (``[a, b, c, d, x, y]``,
    changed in place). ``values`` are its `PHYSICS_VALUES`; with a skeleton ``time`` the
    spring is stepped first (``Physics.update``), without one the state is only applied
    (``Physics.pose``). Returns whether the bone changed (a zero mix does nothing)."""
    inertia, strength, damping, mass, wind, gravity, mix = values
    if mix == 0:
        return False
    move_x, move_y = c.x > 0, c.y > 0
    turn, stretch = c.rotate > 0 or c.shear_x > 0, c.scale_x > 0
    if time is not None:
        z = _step(world, length, c, st, inertia, strength, damping, 1 / mass, wind, gravity,
                  mix, time, reference_scale, move_x, move_y, turn, stretch)
    else:
        z = _behind(c, st.remaining)
        if move_x:
            world[4] += (st.x_offset - st.x_lag * z) * mix * c.x
        if move_y:
            world[5] += (st.y_offset - st.y_lag * z) * mix * c.y
    if turn:
        o = (st.rotate_offset - st.rotate_lag * z) * mix
        a, b, cc, d = world[:4]
        if c.shear_x > 0:
            r = 0.0
            if c.rotate > 0:
                r = o * c.rotate
                sin, cos = math.sin(r), math.cos(r)
                b, d = cos * b - sin * d, sin * b + cos * d
            r += o * c.shear_x
            sin, cos = math.sin(r), math.cos(r)
            a, cc = cos * a - sin * cc, sin * a + cos * cc
        else:
            o *= c.rotate
            sin, cos = math.sin(o), math.cos(o)
            a, cc = cos * a - sin * cc, sin * a + cos * cc
            b, d = cos * b - sin * d, sin * b + cos * d
        world[:4] = [a, b, cc, d]
    if stretch:
        s = 1 + (st.scale_offset - st.scale_lag * z) * mix * c.scale_x
        world[0] *= s
        world[2] *= s
        if c.scale_y_mode != "none":
            if c.scale_y_mode == "volume":
                s = abs(s)
                s = 1 / s if s >= 0.7 else 4 - 3.67347 * s
            world[1] *= s
            world[3] *= s
    if time is not None:
        st.tx, st.ty = length * world[0], length * world[2]
    return True


def _behind(c: PhysicsData, left: float) -> float:
    """How much of its lag a 4.3 spring is drawn behind (0 without a lag: 4.2)."""
    return max(0.0, 1 - left / c.step) if c.lag else 0.0


def _step(w: list[float], length: float, c: PhysicsData, st: PhysicsState, inertia: float,
          strength: float, damping: float, mass_inverse: float, wind: float, gravity: float,
          mix: float, time: float, f: float, move_x: bool, move_y: bool, turn: bool,
          stretch: bool) -> float:
    """One ``Physics.update`` of the spring up to skeleton ``time`` (translation applied);
    returns how much of the rotate and scale lags to draw behind (`_behind`)."""
    delta = max(time - st.last_time, 0.0)
    before = st.remaining
    st.remaining += delta
    st.last_time = time
    bx, by = w[4], w[5]
    if st.reset:
        st.reset = 0.0
        st.ux, st.uy = bx, by
        st.cx, st.cy = w[4], w[5]
        return 0.0
    z = 0.0
    left, t, d = st.remaining, c.step, -1.0
    q = c.limit * delta  # the skeleton's scale is 1
    if move_x or move_y:
        if move_x:
            st.x_offset += _clamp((st.ux - bx) * inertia, q)
            st.ux = bx
        if move_y:
            st.y_offset += _clamp((st.uy - by) * inertia, q)
            st.uy = by
        if left >= t:
            d = damping ** (60 * t)
            m, wx, gy = mass_inverse * t, wind * f, gravity * f
            xs, ys = st.x_offset, st.y_offset
            while True:
                if move_x:
                    st.x_velocity += (wx - st.x_offset * strength) * m
                    st.x_offset += st.x_velocity * t
                    st.x_velocity *= d
                if move_y:
                    st.y_velocity -= (gy + st.y_offset * strength) * m
                    st.y_offset += st.y_velocity * t
                    st.y_velocity *= d
                left -= t
                if left < t:
                    break
            if c.lag:
                st.x_lag, st.y_lag = st.x_offset - xs, st.y_offset - ys
        z = _behind(c, left)
        if move_x:
            w[4] += (st.x_offset - st.x_lag * z) * mix * c.x
        if move_y:
            w[5] += (st.y_offset - st.y_lag * z) * mix * c.y
    if turn or stretch:
        ca = math.atan2(w[2], w[0])
        dx, dy = _clamp(st.cx - w[4], q), _clamp(st.cy - w[5], q)
        mr = 0.0
        behind = _behind(c, before)  # of the lags of the update before
        if turn:
            mr = (c.rotate + c.shear_x) * mix
            zr = st.rotate_lag * behind
            r = math.atan2(dy + st.ty, dx + st.tx) - ca - (st.rotate_offset - zr) * mr
            st.rotate_offset += (r - math.ceil(r * INV_PI2 - 0.5) * PI2) * inertia
            r = (st.rotate_offset - zr) * mr + ca
        else:
            r = ca
        cos, sin = math.cos(r), math.sin(r)
        if stretch:
            reach = length * math.sqrt(w[0] * w[0] + w[2] * w[2])
            if not turn:
                reach -= st.scale_lag * behind
            if reach > 0:
                st.scale_offset += (dx * cos + dy * sin) * inertia / reach
        left = st.remaining
        if left >= t:
            if d == -1.0:
                d = damping ** (60 * t)
            m, h = mass_inverse * t, length / f
            rs, ss = st.rotate_offset, st.scale_offset
            while True:
                left -= t
                if stretch:
                    st.scale_velocity += (wind * cos - gravity * sin - st.scale_offset
                                          * strength) * m
                    st.scale_offset += st.scale_velocity * t
                    st.scale_velocity *= d
                if turn:
                    st.rotate_velocity -= ((wind * sin + gravity * cos) * h + st.rotate_offset
                                           * strength) * m
                    st.rotate_offset += st.rotate_velocity * t
                    st.rotate_velocity *= d
                if left < t:
                    break
                if turn:  # the direction the spring pulls along follows the rotation
                    r = st.rotate_offset * mr + ca
                    cos, sin = math.cos(r), math.sin(r)
            if c.lag:
                st.rotate_lag, st.scale_lag = st.rotate_offset - rs, st.scale_offset - ss
        z = _behind(c, left)
    st.remaining = left
    st.cx, st.cy = w[4], w[5]
    return z


# -- the simulation of the smooth playback --------------------------------------------------------

#: ``solve(values, on_physics)``: every bone's world transform for channel ``values``, calling
#: ``on_physics(skeleton, j)`` where physics constraint ``j`` comes in the update order.
Solver = Callable[[Mapping[Any, float], Callable[[Any, int], None]], Any]


def reset_fires(keys: Sequence[float], last: float, time: float) -> bool:
    """Whether a reset timeline with key times ``keys`` fires when the animation goes from
    ``last`` to ``time`` (a key in ``(last, time]``, as the runtime's reset timeline tells)."""
    if not keys or last >= keys[-1] or time < keys[0]:
        return False
    if last < keys[0]:
        return True
    following = next(k for k in keys if k > last)
    return time >= following


def physics_values(c: PhysicsData, values: Mapping[Any, float]) -> tuple[float, ...]:
    """Constraint ``c``'s `PHYSICS_VALUES` in ``values`` (``Target("physics", NAME, VALUE)``),
    its setup values where there is none."""
    return tuple(float(values.get(Target("physics", c.name, p), v)) for p, v in zip(PHYSICS_VALUES,
                                                                           physics_setup(c)))


@dataclass(frozen=True, eq=False)
class PhysicsTrack:
    """Every physics constraint's state after each frame of the smooth playback.

    ``states[f, j]`` is constraint ``j``'s state (`STATE_FIELDS`) after frame
    ``f``'s update, ``times[f]`` the skeleton time then (``1/fps`` added per
    frame, as ``skeleton.update`` adds it). ``channels`` are the animation's
    channels (their smooth values drive a step to a time between frames),
    ``resets`` its reset timelines. In-between states are kept in ``memo``
    once computed (the same time always gives the same state).
    """

    constraints: tuple[PhysicsData, ...]
    resets: tuple[tuple[int, tuple[float, ...]], ...]
    reference_scale: float
    fps: float
    channels: tuple
    times: np.ndarray
    states: np.ndarray
    memo: dict = field(default_factory=dict, compare=False, repr=False)

    def _smooth_values(self, t: float) -> dict:
        return {ch.target: float(ch.at_seconds(t)[0]) for ch in self.channels}

    def _stepper(self, states: list[PhysicsState], values: Mapping[Any, float], time: float
                 ) -> Callable[[Any, int], None]:
        def on_physics(sk, j: int) -> None:
            c = self.constraints[j]
            if apply_physics(sk.world[c.bone], sk.lengths[c.bone], c, states[j],
                             physics_values(c, values), time, self.reference_scale):
                sk.update_applied(c.bone)
        return on_physics

    def _fire_resets(self, states: list[PhysicsState], last: float, t: float,
                     time: float) -> None:
        for j, keys in self.resets:
            if reset_fires(keys, last, t):
                for k in ([j] if j >= 0 else range(len(states))):
                    states[k].reset_to(time)

    def frame_of(self, s: float) -> tuple[int, float]:
        """The frame ``f`` a time ``s`` (seconds) is stepped from and the step ``s - f/fps``
        (0 at a frame's time)."""
        n = len(self.states)
        f = int(round(s * self.fps))
        if 0 <= f < n and abs(s - f / self.fps) <= _SNAP:
            return f, 0.0
        f = min(max(int(math.floor(s * self.fps)), 0), n - 1)
        return f, max(s - f / self.fps, 0.0)

    def state_at(self, s: float, solve: Solver) -> np.ndarray:
        """Every constraint's state at animation time ``s`` (seconds): frame ``f``'s, or one
        more update from frame ``f`` (``f / fps < s``) by ``s - f / fps`` seconds with the
        animation at ``s``."""
        f, dt = self.frame_of(s)
        if dt == 0.0:
            return self.states[f]
        key = float(s)
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        states = [PhysicsState(row) for row in self.states[f]]
        time = float(self.times[f]) + dt
        self._fire_resets(states, f / self.fps, s, time)
        values = self._smooth_values(s)
        solve(values, self._stepper(states, values, time))
        out = np.array([st.row() for st in states], dtype=np.float64)
        if len(self.memo) >= _MEMO:
            self.memo.clear()
        self.memo[key] = out
        return out

    def __getstate__(self) -> dict:
        """Pickled (to render workers) without the in-between states computed so far."""
        return {**self.__dict__, "memo": {}}

    def pose(self, values: Mapping[Any, float], solve: Solver) -> Callable[[Any, int], None]:
        """``on_physics`` for one pose: each constraint's state at its time channel's value
        (none: the constraint is not applied) applied with the pose's ``mix``."""
        rows: dict[int, np.ndarray] = {}
        for j, c in enumerate(self.constraints):
            s = values.get(Target("physics", c.name, "time"))
            if s is not None:
                rows[j] = self.state_at(float(s), solve)[j]

        def on_physics(sk, j: int) -> None:
            row = rows.get(j)
            if row is None:
                return
            c = self.constraints[j]
            if apply_physics(sk.world[c.bone], sk.lengths[c.bone], c, PhysicsState(row),
                             physics_values(c, values), None, self.reference_scale):
                sk.update_applied(c.bone)
        return on_physics


class PhysicsLimit(Exception):
    """A constraint that cannot be simulated: ``constraints[index]`` needs more than
    `MAX_PHYSICS_STEPS_PER_FRAME` steps a frame (``frame`` None), or its spring leaves the
    finite numbers at ``frame`` (strengths or masses that make it explode)."""

    def __init__(self, index: int, frame: int | None, steps: float = 0.0):
        super().__init__(index, frame, steps)
        self.index, self.frame, self.steps = index, frame, steps


def simulate(constraints: Sequence[PhysicsData], resets, reference_scale: float, fps: float,
             channels: Sequence, n_frames: int, solve: Solver) -> PhysicsTrack:
    """Play the animation from frame 0 at ``fps`` as a runtime plays it and record every
    constraint's state after each frame (see the module docstring). Raises `PhysicsLimit`."""
    for j, c in enumerate(constraints):
        steps = 1 / (c.step * fps)
        if not steps <= MAX_PHYSICS_STEPS_PER_FRAME:
            raise PhysicsLimit(j, None, steps)
    frames = np.arange(n_frames, dtype=np.float64)
    curves = {ch.target: ch.at_seconds(frames / fps) for ch in channels}
    track = PhysicsTrack(tuple(constraints), tuple(resets), reference_scale, fps,
                         tuple(channels), np.zeros(n_frames),
                         np.zeros((n_frames, len(constraints), len(STATE_FIELDS))))
    states = [PhysicsState() for _ in constraints]
    time = 0.0
    for k in range(n_frames):
        if k:
            time += 1 / fps
        values = {t: float(v[k]) for t, v in curves.items()}
        track._fire_resets(states, (k - 1) / fps if k else -1.0, k / fps, time)
        try:
            solve(values, track._stepper(states, values, time))
            failed = False
        except (ValueError, OverflowError, ZeroDivisionError):  # math.cos(inf), inf ** x, ...
            failed = True  # a state left the finite numbers
        rows = [st.row() for st in states]
        bad = [j for j, row in enumerate(rows) if not all(map(math.isfinite, row))]
        if bad or failed:
            raise PhysicsLimit(bad[0] if bad else 0, k)
        track.times[k] = time
        track.states[k] = rows
    return track


def local_of(world: Sequence[float], parent: Sequence[float] | None, inherit: str
             ) -> tuple[float, ...] | None:
    """Local values ``(x, y, rotation, scaleX, scaleY, shearX, shearY)`` that give a bone
    exactly the world transform ``world`` under ``parent`` (None: a root) with inheritance
    ``inherit``: what a baked pose is keyed as. The runtime's own inverse
    (``updateAppliedTransform``) loses the skew of a sheared bone; this one keeps it (in
    ``shearX``/``shearY``). None when the parent or the bone is singular.

    ``normal`` and ``onlyTranslation``: the local matrix is the parent's inverse times the
    world matrix (or the world matrix), written as rotation 0 with shears. The other modes:
    the bone's matrix is ``M(rotation) @ K(scaleX, scaleY, shearX, shearY)``, ``M`` what it
    inherits turned by its rotation (`bones.world_transform` of unit scale), so
    ``K = M^-1 @ world`` for a rotation taken from the bone's x axis."""
    pa, pb, pc, pd, px, py = parent if parent is not None else (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    a, b, c, d, wx, wy = world
    det_p = pa * pd - pb * pc
    if det_p == 0 or not all(map(math.isfinite, (*world, det_p))):
        return None
    dx, dy = wx - px, wy - py
    x, y = (pd * dx - pb * dy) / det_p, (pa * dy - pc * dx) / det_p

    def inherited(rotation: float) -> tuple[float, float, float, float] | None:
        m = world_transform(BoneLocal(0.0, 0.0, rotation, 1.0, 1.0, 0.0, 0.0, inherit),
                            tuple(parent) if parent is not None else None)  # type: ignore[arg-type]
        det = m[0] * m[3] - m[1] * m[2]
        if det == 0 or not math.isfinite(det):
            return None
        return m[3] / det, -m[1] / det, -m[2] / det, m[0] / det

    direct = inherit in ("normal", "onlyTranslation") or parent is None
    if direct:
        # the local matrix itself (the runtime's degrees: exact to rounding); rotation 0
        if inherit == "onlyTranslation" and parent is not None:
            ka, kb, kc, kd = a, b, c, d
        else:
            ka, kb = (pd * a - pb * c) / det_p, (pd * b - pb * d) / det_p
            kc, kd = (pa * c - pc * a) / det_p, (pa * d - pc * b) / det_p
        rotation = 0.0  # (taken from the x axis below)
    else:  # K after the inherited, turned matrix (exact to about 1e-8 of the bone's scale)
        inv = inherited(0.0)
        if inv is None:
            return None
        rotation = math.atan2(inv[2] * a + inv[3] * c, inv[0] * a + inv[1] * c) * RAD_DEG
        inv = inherited(rotation)
        if inv is None:
            return None
        ka, kb = inv[0] * a + inv[1] * c, inv[0] * b + inv[1] * d
        kc, kd = inv[2] * a + inv[3] * c, inv[2] * b + inv[3] * d
    sx, sy = math.hypot(ka, kc), math.hypot(kb, kd)
    if sx == 0 or sy == 0:
        return None
    if ka * kd - kb * kc < 0:
        sy = -sy
    # the x axis's angle as the rotation (normal, onlyTranslation) or the shearX; the y axis's
    # angle, in the runtime's degrees, minus what the rotation and 90 degrees give
    angle_x, angle_y = math.atan2(kc, ka) * RAD_DEG, math.atan2(kd / sy, kb / sy) * RAD_DEG
    if direct:
        return x, y, angle_x, sx, sy, 0.0, angle_y - angle_x - 90.0
    return x, y, rotation, sx, sy, angle_x, angle_y - 90.0
