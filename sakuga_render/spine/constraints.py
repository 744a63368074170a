"""Spine constraints and the skeleton's update order: IK and transform constraints.

A Spine runtime does not compute bones parent-first and stop: it walks an
*update cache*, a list of bones and constraints in which every constraint
comes after the bones it reads, and every bone it moves (and their children)
is computed again after it. `update_cache` builds that list as spine-core 4.2
does (``Skeleton.updateCache``):

* constraints are taken in their ``order`` (IK, then transform, path and
  physics constraints for equal orders); a constraint is active when its
  target bone is active and, if it is skin-required (``"skin": true``), the
  active skin lists it;
* before a constraint, its target and constrained bones (and their parents)
  are placed; after it, the children of the constrained bones are marked
  unplaced so they are placed (computed) again later;
* the remaining bones follow, parents first.

`solve` then computes the world transforms: every bone's *applied* values
start as its local values (setup pose plus timelines); a bone entry computes
its world transform from them and its parent's world transform; a constraint
entry changes the world transforms (and applied values) of its bones.

Semantics follow spine-core 4.2 (``IkConstraint``, ``TransformConstraint``,
``Bone.updateAppliedTransform``), including its float32 pi (3.1415927) in
angle conversions, and a skeleton at the origin with scale 1 (the canvas
places the skeleton).

IK (one bone): the bone turns to point at the target (``mix`` of the way);
with ``compress``/``stretch`` its x scale shrinks/grows so its length reaches
the target (``uniform``: y scale too). IK (two bones): the parent and child
bend (``bendPositive``) to reach the target, ``softness`` easing the last
pixels before full extension and ``stretch`` growing the parent when the
target is out of reach.

Transform constraint: each constrained bone moves ``mix`` of the way toward
the target's rotation, position, scale and shear (plus the offsets), in world
space or in local (``local``) values, as absolute values or added to the bone's
own (``relative``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from .bones import DEG_RAD, RAD_DEG, SPINE_PI, BoneLocal, World, world_transform
from .model import TRANSFORM_PROPERTIES, ConstraintData, IkData, PathData, TransformData

PI2 = SPINE_PI * 2


# -- the update cache ---------------------------------------------------------------------------

def update_cache(parents: Sequence[int], active: Sequence[bool], iks: Sequence[IkData],
                 transforms: Sequence[TransformData], skin_constraints: frozenset = frozenset(),
                 paths: Sequence[PathData] = (), path_bones: Sequence[Sequence[int]] = (),
                 physics: Sequence = ()
                 ) -> tuple[tuple[tuple[str, int], ...], tuple[bool, ...], tuple[bool, ...]]:
    """The update order: ``(("bone", i) | ("ik", j) | ("transform", j), ...)``, with which
    IK and transform constraints are active.

    ``active`` tells which bones are active (skin-required bones outside the
    skin are not); ``skin_constraints`` holds ``("ik", name)`` /
    ``("transform", name)`` of the constraints the active skin lists;
    ``path_bones[j]`` the bones path constraint ``j``'s target slot's path
    attachments read (its slot bone first: the runtime's ``target`` check);
    ``physics`` the physics constraints (`physics.PhysicsData`), entries
    ``("physics", j)``: the bone placed before, its children again after.
    """
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    for i, p in enumerate(parents):
        if p >= 0:
            children[p].append(i)
    placed = [not a for a in active]  # inactive bones are never placed
    cache: list[tuple[str, int]] = []

    def place(i: int) -> None:
        if placed[i]:
            return
        if parents[i] >= 0:
            place(parents[i])
        placed[i] = True
        cache.append(("bone", i))

    def unplace(bones: list[int]) -> None:
        for b in bones:
            if not active[b]:
                continue
            if placed[b]:
                unplace(children[b])
            placed[b] = False

    def is_active(kind: str, c: ConstraintData, bone: int) -> bool:
        return active[bone] and (not c.skin_required or (kind, c.name) in skin_constraints)

    def add(entry: tuple[str, int], moved: Sequence[int], settled: Sequence[int]) -> None:
        """A constraint after the bones it reads; the children of the bones it moves are
        computed again after it, the ``settled`` bones are not."""
        cache.append(entry)
        for b in moved:
            unplace(children[b])
        for b in settled:
            placed[b] = True

    def sort_ik(j: int) -> None:
        ik = iks[j]
        place(ik.target)
        place(ik.bones[0])
        child = ik.bones[1:]  # a two-bone IK's child: placed before it, not again after
        for b in child:
            place(b)
        add(("ik", j), ik.bones[:1], child)

    def sort_transform(j: int) -> None:
        tc = transforms[j]
        if tc.mappings is not None:  # Spine 4.3: a local source or target is not placed first
            if not tc.local_source:
                place(tc.target)
            if not tc.local:
                for b in tc.bones:
                    place(b)
            add(("transform", j), tc.bones, () if tc.local else tc.bones)
            if tc.local:  # its world transform is computed from its new local values after it
                unplace(list(tc.bones))
            return
        place(tc.target)
        for b in tc.bones:
            if tc.local and parents[b] >= 0:
                place(parents[b])
            place(b)
        add(("transform", j), tc.bones, tc.bones)

    def sort_path(j: int) -> None:
        for b in (*path_bones[j][1:], *paths[j].bones):
            place(b)
        add(("path", j), paths[j].bones, paths[j].bones)

    def sort_physics(j: int) -> None:
        bone = physics[j].bone
        place(bone)
        add(("physics", j), [bone], [bone])

    ik_active = [is_active("ik", c, c.target) for c in iks]
    tc_active = [is_active("transform", c, c.target) for c in transforms]
    pc_active = [is_active("path", c, pb[0]) for c, pb in zip(paths, path_bones)]
    ph_active = [is_active("physics", c, c.bone) for c in physics]
    # for equal orders: IK, then transform, path and physics constraints
    kinds: tuple[tuple[Sequence, list[bool], Callable[[int], None]], ...] = (
        (iks, ik_active, sort_ik), (transforms, tc_active, sort_transform),
        (paths, pc_active, sort_path), (physics, ph_active, sort_physics))
    for order in range(sum(len(table) for table, _, _ in kinds)):
        for table, is_on, sort in kinds:
            j = next((j for j, c in enumerate(table) if c.order == order), None)
            if j is not None:
                if is_on[j]:
                    sort(j)
                break
    for i in range(n):
        place(i)
    return tuple(cache), tuple(ik_active), tuple(tc_active)


# -- solving ------------------------------------------------------------------------------------

class _Skeleton:
    """Mutable bone state while one pose is solved: applied values and world transforms."""

    def __init__(self, parents: Sequence[int], lengths: Sequence[float],
                 locals_: Sequence[BoneLocal], exact_locals: bool = False):
        self.exact_locals = exact_locals  # Spine 4.3's updateLocalTransform (`_local_43`)
        self.parents = parents
        self.lengths = lengths
        self.inherit = [b.inherit for b in locals_]
        self.applied = [[b.x, b.y, b.rotation, b.scaleX, b.scaleY, b.shearX, b.shearY]
                        for b in locals_]
        self.local_rotation = [b.rotation for b in locals_]
        self.world: list[list[float]] = [[1.0, 0.0, 0.0, 1.0, 0.0, 0.0] for _ in locals_]

    def update(self, i: int, x: float, y: float, rotation: float, sx: float, sy: float,
               shx: float, shy: float) -> None:
        """Bone ``i``'s world transform from these applied values (which it keeps)."""
        self.applied[i] = [x, y, rotation, sx, sy, shx, shy]
        p = self.parents[i]
        parent: World | None = tuple(self.world[p]) if p >= 0 else None  # type: ignore[assignment]
        self.world[i] = list(world_transform(BoneLocal(x, y, rotation, sx, sy, shx, shy,
                                                       self.inherit[i]), parent))

    def update_applied(self, i: int) -> None:
        """Applied values that give bone ``i``'s (changed) world transform back: as spine-core
        4.2 computes them (``updateAppliedTransform``: no shearX, and a sheared bone's scaleY
        is its axis's length times the shear's cosine, so a sheared world transform does not
        come back whole), or with `exact_locals` as 4.3 does (`_local_43`: it does)."""
        if self.exact_locals:
            self._local_43(i)
            return
        a, b, c, d, wx, wy = self.world[i]
        p = self.parents[i]
        if p < 0:
            self.applied[i] = [wx, wy, math.atan2(c, a) * RAD_DEG, math.sqrt(a * a + c * c),
                               math.sqrt(b * b + d * d), 0.0,
                               math.atan2(a * b + c * d, a * d - b * c) * RAD_DEG]
            return
        pa, pb, pc, pd, pwx, pwy = self.world[p]
        pid = _div(1.0, pa * pd - pb * pc)
        ia, ib, ic, id_ = pd * pid, pb * pid, pc * pid, pa * pid
        dx, dy = wx - pwx, wy - pwy
        ax, ay = dx * ia - dy * ib, dy * id_ - dx * ic
        mode = self.inherit[i]
        if mode == "onlyTranslation":
            ra, rb, rc, rd = a, b, c, d
        else:
            if mode == "noRotationOrReflection":
                s = _div(abs(pa * pd - pb * pc), pa * pa + pc * pc)
                pb, pd = -pc * s, pa * s
                pid = _div(1.0, pa * pd - pb * pc)
                ia, ib = pd * pid, pb * pid
            elif mode in ("noScale", "noScaleOrReflection"):
                r = self.local_rotation[i] * DEG_RAD
                cos, sin = math.cos(r), math.sin(r)
                pa, pc = pa * cos + pb * sin, pc * cos + pd * sin
                s = math.sqrt(pa * pa + pc * pc)
                if s > 0.00001:
                    s = 1 / s
                pa, pc = pa * s, pc * s
                s = math.sqrt(pa * pa + pc * pc)
                if mode == "noScale" and pid < 0:
                    s = -s
                r = SPINE_PI / 2 + math.atan2(pc, pa)
                pb, pd = math.cos(r) * s, math.sin(r) * s
                pid = _div(1.0, pa * pd - pb * pc)
                ia, ib, ic, id_ = pd * pid, pb * pid, pc * pid, pa * pid
            ra, rb = ia * a - ib * c, ia * b - ib * d
            rc, rd = id_ * c - ic * a, id_ * d - ic * b
        sx = math.sqrt(ra * ra + rc * rc)
        if sx > 0.0001:
            det = ra * rd - rb * rc
            self.applied[i] = [ax, ay, math.atan2(rc, ra) * RAD_DEG, sx, det / sx, 0.0,
                               -math.atan2(ra * rb + rc * rd, det) * RAD_DEG]
        else:
            self.applied[i] = [ax, ay, 90 - math.atan2(rd, rb) * RAD_DEG, 0.0,
                               math.sqrt(rb * rb + rd * rd), 0.0, 0.0]

    def _local_43(self, i: int) -> None:
        """spine-core 4.3's ``BonePose.updateLocalTransform`` (skeleton scale 1): the local
        values of bone ``i`` that give its world transform back whole."""
        a, b, c, d, wx, wy = self.world[i]
        p = self.parents[i]
        ap = self.applied[i]
        if p < 0:
            ap[0], ap[1] = wx, wy
            _set5(ap, a, b, c, d, 0.0)
            return
        pa, pb, pc, pd, pwx, pwy = self.world[p]
        pad = pa * pd - pb * pc
        pid = _div(1.0, pad)
        ia, ib, ic, id_ = pd * pid, pb * pid, pc * pid, pa * pid
        dx, dy = wx - pwx, wy - pwy
        ap[0], ap[1] = dx * ia - dy * ib, dy * id_ - dx * ic
        mode = self.inherit[i]
        if mode == "normal":
            _set5(ap, ia * a - ib * c, ia * b - ib * d, id_ * c - ic * a, id_ * d - ic * b, 0.0)
        elif mode == "onlyTranslation":
            _set5(ap, a, b, c, d, 0.0)
        elif mode == "noRotationOrReflection":
            s, det = _div(1.0, pa * pa + pc * pc), _div(1.0, abs(pad))
            _set5(ap, (pa * a + pc * c) * s, (pa * b + pc * d) * s, (pa * c - pc * a) * det,
                  (pa * d - pc * b) * det, math.atan2(pc, pa) * RAD_DEG)
        else:  # noScale, noScaleOrReflection
            tx, ty = pd * a - pb * c, pa * c - pc * a
            if pad < 0:
                tx, ty = -tx, -ty
            r = math.atan2(ty, tx) * RAD_DEG
            ap[2] = r
            cos, sin = math.cos(r * DEG_RAD), math.sin(r * DEG_RAD)
            za, zc = pa * cos + pb * sin, pc * cos + pd * sin
            s = _div(1.0, math.sqrt(za * za + zc * zc))
            za, zc = za * s, zc * s
            si = -1.0 if mode == "noScale" and pad < 0 else 1.0
            _set4(ap, za * a + zc * c, za * b + zc * d, (za * c - zc * a) * si,
                  (za * d - zc * b) * si)

    # -- IK ---------------------------------------------------------------------------------
    def ik1(self, i: int, tx_w: float, ty_w: float, compress: bool, stretch: bool,
            uniform: bool, alpha: float) -> None:
        p = self.parents[i]
        pa, pb, pc, pd, pwx, pwy = self.world[p]
        x0, y0, rot, sx, sy, shx, shy = self.applied[i]
        wa, wb, wc, wd, wx, wy = self.world[i]
        rotation_ik = -shx - rot
        mode = self.inherit[i]
        if mode == "onlyTranslation":
            tx, ty = tx_w - wx, ty_w - wy
        else:
            if mode == "noRotationOrReflection":
                s = abs(pa * pd - pb * pc) / max(0.0001, pa * pa + pc * pc)
                pb, pd = -pc * s, pa * s
                rotation_ik += math.atan2(pc, pa) * RAD_DEG
            x, y = tx_w - pwx, ty_w - pwy
            det = pa * pd - pb * pc
            if abs(det) <= 0.0001:
                tx = ty = 0.0
            else:
                tx = (x * pd - y * pb) / det - x0
                ty = (y * pa - x * pc) / det - y0
        rotation_ik += math.atan2(ty, tx) * RAD_DEG
        if sx < 0:
            rotation_ik += 180
        if rotation_ik > 180:
            rotation_ik -= 360
        elif rotation_ik < -180:
            rotation_ik += 360
        if compress or stretch:
            if mode in ("noScale", "noScaleOrReflection"):
                tx, ty = tx_w - wx, ty_w - wy
            b = self.lengths[i] * sx
            if b > 0.0001:
                dd = tx * tx + ty * ty
                if (compress and dd < b * b) or (stretch and dd > b * b):
                    s = (math.sqrt(dd) / b - 1) * alpha + 1
                    sx *= s
                    if uniform:
                        sy *= s
        self.update(i, x0, y0, rot + rotation_ik * alpha, sx, sy, shx, shy)

    def ik2(self, parent: int, child: int, tx_w: float, ty_w: float, bend: int, stretch: bool,
            uniform: bool, softness: float, alpha: float, keep_child_y: bool = False) -> None:
        """Two-bone IK (``keep_child_y``: Spine 3.x, `IkData.stretch_keeps_child_y`)."""
        if self.inherit[parent] != "normal" or self.inherit[child] != "normal":
            return
        px, py, prot, psx, psy, _, _ = self.applied[parent]
        sx, sy = psx, psy
        cx, cy0, crot, csx, csy, cshx, cshy = self.applied[child]
        csx_abs = csx
        if psx < 0:
            psx, os1, s2 = -psx, 180.0, -1
        else:
            os1, s2 = 0.0, 1
        if psy < 0:
            psy, s2 = -psy, -s2
        if csx_abs < 0:
            csx_abs, os2 = -csx_abs, 180.0
        else:
            os2 = 0.0
        a, b, c, d, pwx, pwy = self.world[parent]
        u = abs(psx - psy) <= 0.0001
        if not u or (stretch and not keep_child_y):
            cy = 0.0
            cwx, cwy = a * cx + pwx, c * cx + pwy
        else:
            cy = cy0
            cwx, cwy = a * cx + b * cy + pwx, c * cx + d * cy + pwy
        a, b, c, d, ppx, ppy = self.world[self.parents[parent]]
        inv = a * d - b * c
        inv = 0.0 if abs(inv) <= 0.0001 else 1 / inv
        x, y = cwx - ppx, cwy - ppy
        dx, dy = (x * d - y * b) * inv - px, (y * a - x * c) * inv - py
        l1 = math.sqrt(dx * dx + dy * dy)
        l2 = self.lengths[child] * csx_abs
        if l1 < 0.0001:
            self.ik1(parent, tx_w, ty_w, False, stretch, False, alpha)
            self.update(child, cx, cy, 0.0, csx, csy, cshx, cshy)
            return
        x, y = tx_w - ppx, ty_w - ppy
        tx, ty = (x * d - y * b) * inv - px, (y * a - x * c) * inv - py
        dd = tx * tx + ty * ty
        if softness != 0:
            softness *= psx * (csx_abs + 1) * 0.5
            td = math.sqrt(dd)
            sd = td - l1 - l2 * psx + softness
            if sd > 0:
                q = min(1.0, sd / (softness * 2)) - 1
                q = (sd - softness * (1 - q * q)) / td
                tx -= q * tx
                ty -= q * ty
                dd = tx * tx + ty * ty
        if u:
            l2 *= psx
            cos = (dd - l1 * l1 - l2 * l2) / (2 * l1 * l2)
            if cos < -1:
                cos = -1.0
                a2 = math.pi * bend
            elif cos > 1:
                cos = 1.0
                a2 = 0.0
                if stretch:
                    k = (math.sqrt(dd) / (l1 + l2) - 1) * alpha + 1
                    sx *= k
                    if uniform:
                        sy *= k
            else:
                a2 = math.acos(cos) * bend
            ea = l1 + l2 * cos
            eb = l2 * math.sin(a2)
            a1 = math.atan2(ty * ea - tx * eb, tx * ea + ty * eb)
        else:
            a1, a2 = self._ik2_nonuniform(psx, psy, l1, l2, tx, ty, dd, bend)
        os_ = math.atan2(cy, cx) * s2
        a1 = (a1 - os_) * RAD_DEG + os1 - prot
        if a1 > 180:
            a1 -= 360
        elif a1 < -180:
            a1 += 360
        self.update(parent, px, py, prot + a1 * alpha, sx, sy, 0.0, 0.0)
        a2 = ((a2 + os_) * RAD_DEG - cshx) * s2 + os2 - crot
        if a2 > 180:
            a2 -= 360
        elif a2 < -180:
            a2 += 360
        self.update(child, cx, cy, crot + a2 * alpha, csx, csy, cshx, cshy)

    @staticmethod
    def _ik2_nonuniform(psx: float, psy: float, l1: float, l2: float, tx: float, ty: float,
                        dd: float, bend: int) -> tuple[float, float]:
        """Both angles when the parent's scale is not uniform (an ellipse meets the target)."""
        ea, eb = psx * l2, psy * l2
        aa, bb, ta = ea * ea, eb * eb, math.atan2(ty, tx)
        c = bb * l1 * l1 + aa * dd - aa * bb
        c1, c2 = -2 * bb * l1, bb - aa
        disc = c1 * c1 - 4 * c2 * c
        if disc >= 0:
            q = math.sqrt(disc)
            if c1 < 0:
                q = -q
            q = -(c1 + q) * 0.5
            r0, r1 = q / c2, c / q
            r = r0 if abs(r0) < abs(r1) else r1
            r0 = dd - r * r
            if r0 >= 0:
                y = math.sqrt(r0) * bend
                return ta - math.atan2(y, r), math.atan2(y / psy, (r - l1) / psx)
        min_angle, min_x, min_y = SPINE_PI, l1 - ea, 0.0
        min_dist = min_x * min_x
        max_angle, max_x, max_y = 0.0, l1 + ea, 0.0
        max_dist = max_x * max_x
        c = -ea * l1 / (aa - bb)
        if -1 <= c <= 1:
            c = math.acos(c)
            x = ea * math.cos(c) + l1
            y = eb * math.sin(c)
            dist = x * x + y * y
            if dist < min_dist:
                min_angle, min_dist, min_x, min_y = c, dist, x, y
            if dist > max_dist:
                max_angle, max_dist, max_x, max_y = c, dist, x, y
        if dd <= (min_dist + max_dist) * 0.5:
            return ta - math.atan2(min_y * bend, min_x), min_angle * bend
        return ta - math.atan2(max_y * bend, max_x), max_angle * bend

    # -- transform constraints --------------------------------------------------------------
    def transform(self, c: TransformData, mixes: Sequence[float]) -> None:
        m_rot, m_x, m_y, m_sx, m_sy, m_shy = mixes
        if m_rot == 0 and m_x == 0 and m_y == 0 and m_sx == 0 and m_sy == 0 and m_shy == 0:
            return
        if c.mappings is not None:
            self._transform_mapped(c, mixes)
        elif c.local:
            self._transform_local(c, mixes)
        else:
            self._transform_world(c, mixes)

    def _transform_mapped(self, c: TransformData, mixes: Sequence[float]) -> None:
        """A Spine 4.3 transform constraint: each mapped property of the target (its local or
        world value, `_mapped_from`) minus the property's offset, scaled and offset for each
        property it sets (clamped), set on each bone's local or world transform in order
        (`_mapped_to`). A local bone's world transform is computed after it (`update_cache`)."""
        for i in c.bones:
            for prop, from_offset, tos in c.mappings or ():
                value = self._mapped_from(c, prop) - from_offset
                for to, offset, top, scale in tos:
                    mix = mixes[TRANSFORM_PROPERTIES.index(to)]
                    if mix == 0:
                        continue
                    v = offset + value * scale
                    if c.clamp:
                        v = min(max(v, min(offset, top)), max(offset, top))
                    self._mapped_to(i, to, v, mix, c.local, c.relative)
            if not c.local:
                self.update_applied(i)

    def _mapped_from(self, c: TransformData, prop: str) -> float:
        """Property ``prop`` of ``c``'s target (its source) with ``c``'s offset, as spine-core
        4.3's ``From*.value`` computes it (world: degrees, world units)."""
        k = TRANSFORM_PROPERTIES.index(prop)
        offset = (c.offset_rotation, c.offset_x, c.offset_y, c.offset_scale_x,
                  c.offset_scale_y, c.offset_shear_y)[k]
        if c.local_source:
            return self.applied[c.target][(2, 0, 1, 3, 4, 6)[k]] + offset
        a, b, cc, d, wx, wy = self.world[c.target]
        if prop == "rotate":
            v = math.atan2(cc, a) * RAD_DEG + (offset if a * d - b * cc > 0 else -offset)
            return v + 360 if v < 0 else v
        if prop == "x":
            return c.offset_x * a + c.offset_y * b + wx
        if prop == "y":
            return c.offset_x * cc + c.offset_y * d + wy
        if prop == "scaleX":
            return math.sqrt(a * a + cc * cc) + offset
        if prop == "scaleY":
            return math.sqrt(b * b + d * d) + offset
        return (math.atan2(d, b) - math.atan2(cc, a)) * RAD_DEG - 90 + offset

    def _mapped_to(self, i: int, prop: str, v: float, mix: float, local: bool,
                   additive: bool) -> None:
        """Set property ``prop`` of bone ``i`` towards ``v`` by ``mix``, as spine-core 4.3's
        ``To*.apply`` does."""
        if local:
            k = (2, 0, 1, 3, 4, 6)[TRANSFORM_PROPERTIES.index(prop)]
            ap = self.applied[i]
            if prop in ("scaleX", "scaleY"):
                if additive:
                    ap[k] *= 1 + (v - 1) * mix
                elif ap[k] != 0:
                    ap[k] += (v - ap[k]) * mix
            else:
                ap[k] += (v if additive else v - ap[k]) * mix
            return
        w = self.world[i]
        if prop == "rotate":
            a, b, cc, d = w[0], w[1], w[2], w[3]
            r = v * DEG_RAD
            if not additive:
                r -= math.atan2(cc, a)
            r = _wrap_pi(r) * mix
            cos, sin = math.cos(r), math.sin(r)
            w[0], w[1] = cos * a - sin * cc, cos * b - sin * d
            w[2], w[3] = sin * a + cos * cc, sin * b + cos * d
        elif prop in ("x", "y"):
            k = 4 if prop == "x" else 5
            w[k] += (v if additive else v - w[k]) * mix
        elif prop in ("scaleX", "scaleY"):
            p, q = (0, 2) if prop == "scaleX" else (1, 3)
            if additive:
                s = 1 + (v - 1) * mix
            else:
                s = math.sqrt(w[p] * w[p] + w[q] * w[q])
                if s == 0:
                    return
                s = 1 + (v - s) * mix / s
            w[p] *= s
            w[q] *= s
        else:  # shearY
            b, d = w[1], w[3]
            by = math.atan2(d, b)
            r = (v + 90) * DEG_RAD
            if additive:
                r -= SPINE_PI / 2
            else:
                r = _wrap_pi(r - (by - math.atan2(w[2], w[0])))
            r = by + r * mix
            s = math.sqrt(b * b + d * d)
            w[1], w[3] = math.cos(r) * s, math.sin(r) * s

    def _transform_world(self, c: TransformData, mixes: Sequence[float]) -> None:
        m_rot, m_x, m_y, m_sx, m_sy, m_shy = mixes
        ta, tb, tc, td, twx, twy = self.world[c.target]
        reflect = DEG_RAD if ta * td - tb * tc > 0 else -DEG_RAD
        off_rot, off_shy = c.offset_rotation * reflect, c.offset_shear_y * reflect
        ox = c.offset_x * ta + c.offset_y * tb + twx  # the offset in the target's space
        oy = c.offset_x * tc + c.offset_y * td + twy
        for i in c.bones:
            w = self.world[i]
            if m_rot != 0:
                a, b, cc, d = w[0], w[1], w[2], w[3]
                r = math.atan2(tc, ta) + off_rot
                if not c.relative:
                    r -= math.atan2(cc, a)
                r = _wrap_pi(r) * m_rot
                cos, sin = math.cos(r), math.sin(r)
                w[0], w[1] = cos * a - sin * cc, cos * b - sin * d
                w[2], w[3] = sin * a + cos * cc, sin * b + cos * d
            if m_x != 0 or m_y != 0:
                if c.relative:
                    w[4] += ox * m_x
                    w[5] += oy * m_y
                else:
                    w[4] += (ox - w[4]) * m_x
                    w[5] += (oy - w[5]) * m_y
            if m_sx != 0:
                s = _axis_scale(c.relative, math.sqrt(ta * ta + tc * tc), w[0], w[2],
                                c.offset_scale_x, m_sx)
                w[0] *= s
                w[2] *= s
            if m_sy != 0:
                s = _axis_scale(c.relative, math.sqrt(tb * tb + td * td), w[1], w[3],
                                c.offset_scale_y, m_sy)
                w[1] *= s
                w[3] *= s
            if m_shy > 0:
                b, d = w[1], w[3]
                by = math.atan2(d, b)
                if c.relative:
                    r = _wrap_pi(math.atan2(td, tb) - math.atan2(tc, ta))
                    r = by + (r - SPINE_PI / 2 + off_shy) * m_shy
                else:
                    r = _wrap_pi(math.atan2(td, tb) - math.atan2(tc, ta)
                                 - (by - math.atan2(w[2], w[0])))
                    r = by + (r + off_shy) * m_shy
                s = math.sqrt(b * b + d * d)
                w[1], w[3] = math.cos(r) * s, math.sin(r) * s
            self.update_applied(i)

    def _transform_local(self, c: TransformData, mixes: Sequence[float]) -> None:
        m_rot, m_x, m_y, m_sx, m_sy, m_shy = mixes
        tx, ty, trot, tsx, tsy, _, tshy = self.applied[c.target]
        for i in c.bones:
            x, y, rot, sx, sy, shx, shy = self.applied[i]
            if c.relative:
                rot = rot + (trot + c.offset_rotation) * m_rot
                x = x + (tx + c.offset_x) * m_x
                y = y + (ty + c.offset_y) * m_y
                sx = sx * ((tsx - 1 + c.offset_scale_x) * m_sx + 1)
                sy = sy * ((tsy - 1 + c.offset_scale_y) * m_sy + 1)
                shy = shy + (tshy + c.offset_shear_y) * m_shy
            else:
                if m_rot != 0:
                    rot += (trot - rot + c.offset_rotation) * m_rot
                x += (tx - x + c.offset_x) * m_x
                y += (ty - y + c.offset_y) * m_y
                # as spine-core 4.2 computes it: the mixed scale divided by the bone's own
                if m_sx != 0 and sx != 0:
                    sx = (sx + (tsx - sx + c.offset_scale_x) * m_sx) / sx
                if m_sy != 0 and sy != 0:
                    sy = (sy + (tsy - sy + c.offset_scale_y) * m_sy) / sy
                if m_shy != 0:
                    shy += (tshy - shy + c.offset_shear_y) * m_shy
            self.update(i, x, y, rot, sx, sy, shx, shy)


def _axis_scale(relative: bool, target: float, a: float, c: float, offset: float,
                mix: float) -> float:
    """What a world-space transform constraint multiplies a bone's world axis ``(a, c)`` by,
    ``target`` being the length of the target's axis."""
    if relative:
        return (target - 1 + offset) * mix + 1
    s = math.sqrt(a * a + c * c)
    if s != 0:
        s = (s + (target - s + offset) * mix) / s
    return s


_EPSILON2 = 0.00001 * 0.00001


def _wrap_180(v: float) -> float:
    return v - 360 if v > 180 else v + 360 if v <= -180 else v


def _set4(ap: list[float], ra: float, rb: float, rc: float, rd: float) -> None:
    """spine-core 4.3's ``BonePose.set4``: shearX, scaleX, scaleY, shearY of ``ap`` (applied
    ``[x, y, rotation, scaleX, scaleY, shearX, shearY]``) from a local matrix, rotation kept."""
    x, y = ra * ra + rc * rc, rb * rb + rd * rd
    ap[5], ap[3] = (math.atan2(rc, ra) * RAD_DEG, math.sqrt(x)) if x > _EPSILON2 else (0.0, 0.0)
    ap[4] = math.sqrt(y)
    if y > _EPSILON2:
        shy = math.atan2(rd, rb) * RAD_DEG
        if ra * rd - rb * rc < 0:
            ap[4], shy = -ap[4], shy + 90
        else:
            shy -= 90
        ap[6] = _wrap_180(shy)
    else:
        ap[6] = 0.0


def _set5(ap: list[float], ra: float, rb: float, rc: float, rd: float, ro: float) -> None:
    """spine-core 4.3's ``BonePose.set5``: rotation (plus ``ro``), scales and shearY of ``ap``
    from a local matrix, no shearX."""
    ap[5] = 0.0
    x, y = ra * ra + rc * rc, rb * rb + rd * rd
    if x > _EPSILON2:
        r = math.atan2(rc, ra) * RAD_DEG
        ap[2], ap[3], ap[4] = r + ro, math.sqrt(x), math.sqrt(y)
        if y > _EPSILON2:
            shy = math.atan2(rd, rb) * RAD_DEG
            if ra * rd - rb * rc < 0:
                ap[4], shy = -ap[4], shy + 90 - r
            else:
                shy -= 90 + r
            ap[6] = _wrap_180(shy)
        else:
            ap[6] = 0.0
    else:
        ap[3], ap[4], ap[6] = 0.0, math.sqrt(y), 0.0
        ap[2] = (math.atan2(rd, rb) * RAD_DEG - 90 + ro) if y > _EPSILON2 else ro


def _div(a: float, b: float) -> float:
    """``a / b`` with JavaScript's rules for zero (the runtimes do not stop there)."""
    if b != 0:
        return a / b
    if a == 0 or math.isnan(a):
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _wrap_pi(r: float) -> float:
    if r > SPINE_PI:
        return r - PI2
    if r < -SPINE_PI:
        return r + PI2
    return r


def solve(parents: Sequence[int], lengths: Sequence[float], locals_: Sequence[BoneLocal],
          cache: Sequence[tuple[str, int]], iks: Sequence[IkData],
          ik_values: Sequence[Sequence[float]], transforms: Sequence[TransformData],
          transform_values: Sequence[Sequence[float]], paths: Sequence[PathData] = (),
          path_values: Sequence[Sequence[float]] = (),
          path_shapes: Sequence[tuple[PathShape, int] | None] = (),
          on_physics: Callable[[_Skeleton, int], None] | None = None,
          exact_locals: bool = False) -> list[World]:
    """Every bone's world transform, walking ``cache`` (see `update_cache`).

    ``ik_values[j]`` are constraint ``j``'s `IK_VALUES` this frame,
    ``transform_values[j]`` its `TRANSFORM_VALUES`; ``on_physics(skeleton, j)``
    applies physics constraint ``j`` (`physics.PhysicsTrack`; None: no physics).
    Bones not in the cache (inactive) keep an identity transform. ``exact_locals``: a bone a
    constraint moved gets its local values back as Spine 4.3 computes them
    (`_Skeleton.update_applied`).
    """
    with np.errstate(all="ignore"):  # degenerate bones give inf/nan, as in the runtimes
        return _solve(_Skeleton(parents, lengths, locals_, exact_locals), cache, iks, ik_values, transforms,
                      transform_values, paths, path_values, path_shapes, on_physics)


def _solve(sk: _Skeleton, cache, iks, ik_values, transforms, transform_values, paths,
           path_values, path_shapes, on_physics=None) -> list[World]:
    for kind, j in cache:
        if kind == "bone":
            sk.update(j, *sk.applied[j])
        elif kind == "ik":
            c = iks[j]
            mix, softness, bend, compress, stretch = ik_values[j]
            if mix == 0:
                continue
            tw = sk.world[c.target]
            if len(c.bones) == 1:
                sk.ik1(c.bones[0], tw[4], tw[5], compress != 0, stretch != 0, c.uniform, mix)
            else:
                sk.ik2(c.bones[0], c.bones[1], tw[4], tw[5], 1 if bend > 0 else -1,
                       stretch != 0, c.uniform, softness, mix, c.stretch_keeps_child_y)
        elif kind == "transform":
            sk.transform(transforms[j], transform_values[j])
        elif kind == "physics":
            if on_physics is not None:
                on_physics(sk, j)
        else:
            shape = path_shapes[j]
            if shape is not None:  # the target slot shows a path attachment
                _apply_path(sk, paths[j], shape[0], shape[1], path_values[j])
    return [tuple(w) for w in sk.world]  # type: ignore[misc]


# -- path constraints ---------------------------------------------------------------------------

_EPSILON = 0.00001


@dataclass(frozen=True, eq=False)
class PathShape:
    """A path attachment as the constraint reads it: closed, constant speed, the curve
    lengths and a function giving its world vertices (x, y, ...) from the bones' world."""

    closed: bool
    constant_speed: bool
    lengths: tuple[float, ...]
    vertices: object  # callable(world) -> np.ndarray of 2 * n


def _curve_position(p: float, x1: float, y1: float, cx1: float, cy1: float, cx2: float,
                    cy2: float, x2: float, y2: float, *, tangents: bool
                    ) -> tuple[float, float, float]:
    if p == 0 or math.isnan(p):
        return x1, y1, math.atan2(cy1 - y1, cx1 - x1)
    tt, u = p * p, 1 - p
    ttt, uu = tt * p, u * u
    uuu, ut = uu * u, u * p
    ut3 = ut * 3
    uut3, utt3 = u * ut3, ut3 * p
    x = x1 * uuu + cx1 * uut3 + cx2 * utt3 + x2 * ttt
    y = y1 * uuu + cy1 * uut3 + cy2 * utt3 + y2 * ttt
    r = 0.0
    if tangents:
        if p < 0.001:
            r = math.atan2(cy1 - y1, cx1 - x1)
        else:
            r = math.atan2(y - (y1 * uu + cy1 * ut * 2 + cy2 * tt),
                           x - (x1 * uu + cx1 * ut * 2 + cx2 * tt))
    return x, y, r


def _beyond(p: float, at: int, w: Sequence[float], path_length: float
            ) -> tuple[float, float, float]:
    """x, y, rotation of the point ``p`` along an open path (world vertices ``w``) before its
    start (``at`` -1: on the line of its first control segment) or after its end (+1)."""
    if at < 0:
        x1, y1 = w[2], w[3]
        r = math.atan2(w[5] - y1, w[4] - x1)
    else:
        p -= path_length
        k = len(w) - 6
        x1, y1 = w[k + 2], w[k + 3]
        r = math.atan2(y1 - w[k + 1], x1 - w[k])
    return x1 + p * math.cos(r), y1 + p * math.sin(r), r


def _forward_lengths(x1: float, y1: float, cx1: float, cy1: float, cx2: float, cy2: float,
                     x2: float, y2: float, *, k1: float, k2: float, k3: float, steps: int
                     ) -> list[float]:
    """Cumulative chord lengths of a cubic by forward differences (the runtimes' steps)."""
    tmpx, tmpy = (x1 - cx1 * 2 + cx2) * k1, (y1 - cy1 * 2 + cy2) * k1
    dddfx, dddfy = ((cx1 - cx2) * 3 - x1 + x2) * k2, ((cy1 - cy2) * 3 - y1 + y2) * k2
    ddfx, ddfy = tmpx * 2 + dddfx, tmpy * 2 + dddfy
    dfx = (cx1 - x1) * k3 + tmpx + dddfx * 0.16666667
    dfy = (cy1 - y1) * k3 + tmpy + dddfy * 0.16666667
    out: list[float] = []
    total = math.sqrt(dfx * dfx + dfy * dfy)
    out.append(total)
    for _ in range(steps - 3):
        dfx += ddfx
        dfy += ddfy
        ddfx += dddfx
        ddfy += dddfy
        total += math.sqrt(dfx * dfx + dfy * dfy)
        out.append(total)
    dfx += ddfx
    dfy += ddfy
    total += math.sqrt(dfx * dfx + dfy * dfy)
    out.append(total)
    dfx += ddfx + dddfx
    dfy += ddfy + dddfy
    total += math.sqrt(dfx * dfx + dfy * dfy)
    out.append(total)
    return out


def _stops(c: PathData, spaces: Sequence[float], position: float, path_length: float,
           closed: bool) -> Iterator[tuple[int, float, float, int]]:
    """Per space, where its bone goes along the path: ``(i, space, p, at)``, ``space`` in
    path units (``spacingMode``), ``p`` the distance from the path's start (``position``,
    by ``positionMode``, plus the spaces so far; taken round a closed path), ``at`` -1 before
    the start of an open path, +1 after its end, 0 on it."""
    if c.position_mode == "percent":
        position *= path_length
    mult = {"percent": path_length, "proportional": path_length / len(spaces)}.get(
        c.spacing_mode, 1.0)
    for i in range(len(spaces)):
        space = spaces[i] * mult
        position += space
        p = position
        if closed:
            p = math.fmod(p, path_length)
            if p < 0:
                p += path_length
            yield i, space, p, 0
        else:
            yield i, space, p, -1 if p < 0 else 1 if p > path_length else 0


def _locate(p: float, ends: Sequence[float], k: int) -> tuple[int, float]:
    """The first span from ``k`` on whose end (``ends``: cumulative lengths) ``p`` does not
    pass, and where ``p`` is in that span (0..1)."""
    while p > ends[k]:
        k += 1
    length = ends[k]
    return k, p / length if k == 0 else (p - ends[k - 1]) / (length - ends[k - 1])


def _world_positions(c: PathData, shape: PathShape, all_w, spaces, position, tangents):
    """``3 * len(spaces)`` values: x, y, rotation of each point along the path."""
    n_spaces = len(spaces)
    out = [0.0] * (n_spaces * 3 + 2)
    closed = shape.closed
    vlen = len(all_w)
    curve_count = vlen // 6
    prev_curve = -1
    if not shape.constant_speed:
        lengths = shape.lengths
        curve_count -= 1 if closed else 2
        path_length = lengths[curve_count]
        w: list[float] = [0.0] * 8
        curve = 0
        for i, space, p, at in _stops(c, spaces, position, path_length, closed):
            if at != 0:
                out[3 * i:3 * i + 3] = _beyond(p, at, all_w, path_length)
                prev_curve = -2 if at < 0 else -3
                continue
            curve, p = _locate(p, lengths, 0 if closed else curve)  # closed: from the start
            if curve != prev_curve:
                prev_curve = curve
                if closed and curve == curve_count:
                    w = list(all_w[vlen - 4:vlen]) + list(all_w[0:4])
                else:
                    w = list(all_w[curve * 6 + 2:curve * 6 + 10])
            out[3 * i:3 * i + 3] = _curve_position(
                p, *w, tangents=tangents or (i > 0 and space == 0))
        return out
    if closed:
        world = list(all_w[2:vlen]) + list(all_w[0:2]) + [all_w[2], all_w[3]]
        vlen += 2
    else:
        curve_count -= 1
        vlen -= 4
        world = list(all_w[2:2 + vlen])
    curves = []
    path_length = 0.0
    x1, y1 = world[0], world[1]
    for i in range(curve_count):
        w6 = world[2 + 6 * i:8 + 6 * i]
        seg = _forward_lengths(x1, y1, *w6, k1=0.1875, k2=0.09375, k3=0.75, steps=4)
        path_length += seg[-1]
        curves.append(path_length)
        x1, y1 = w6[4], w6[5]
    if c.position_mode == "fixed" and c.fixed_position_of_lengths:
        # 3.x: a fixed position is along the editor's path length (the attachment's
        # ``lengths``), stretched to the length the path has now
        written = shape.lengths[curve_count - 1] if len(shape.lengths) >= curve_count else 0.0
        if written != 0:
            position *= path_length / written
    curve = segment = 0
    curve_length = 0.0
    segments: list[float] = []
    pts = (0.0,) * 8
    for i, space, p, at in _stops(c, spaces, position, path_length, closed):
        if at != 0:
            out[3 * i:3 * i + 3] = _beyond(p, at, all_w, path_length)
            continue
        curve, p = _locate(p, curves, 0 if closed else curve)  # closed: from the start
        if curve != prev_curve:
            prev_curve = curve
            pts = tuple(world[curve * 6:curve * 6 + 8])
            segments = _forward_lengths(*pts, k1=0.03, k2=0.006, k3=0.3, steps=10)
            curve_length = segments[-1]
            segment = 0
        segment, p = _locate(p * curve_length, segments, segment)
        if segment != 0:
            p = segment + p
        out[3 * i:3 * i + 3] = _curve_position(
            p * 0.1, *pts, tangents=tangents or (i > 0 and space == 0))
    return out


def _world_length(sk: _Skeleton, b: int) -> float:
    """Bone ``b``'s length in world units."""
    w = sk.world[b]
    x, y = sk.lengths[b] * w[0], sk.lengths[b] * w[2]
    return math.sqrt(x * x + y * y)


def _apply_path(sk: "_Skeleton", c: PathData, shape: PathShape, slot_bone: int,
                vals: Sequence[float]) -> None:
    position, spacing, m_rot, m_x, m_y = vals
    if (m_rot == 0 and m_x == 0 and m_y == 0) or not c.bones:  # no bones: nothing to move
        return
    tangents, scale = c.rotate_mode == "tangent", c.rotate_mode == "chainScale"
    bones = c.bones
    n = len(bones)
    n_spaces = n if tangents else n + 1
    spaces = [0.0] * n_spaces
    lengths = [0.0] * n
    if c.spacing_mode == "percent":
        if scale:
            for i in range(n_spaces - 1):
                lengths[i] = _world_length(sk, bones[i])
        for i in range(1, n_spaces):
            spaces[i] = spacing
    else:  # proportional, length, fixed: spaces follow the bones' world lengths
        proportional = c.spacing_mode == "proportional"
        total = 0.0
        for i in range(n_spaces - 1):
            setup_length = sk.lengths[bones[i]]
            if setup_length < _EPSILON:
                spaces[i + 1] = spacing  # (its length stays 0)
                continue
            length = lengths[i] = _world_length(sk, bones[i])
            if proportional:
                spaces[i + 1] = length
                total += length
            else:
                spaces[i + 1] = ((setup_length + spacing) if c.spacing_mode == "length"
                                 else spacing) * length / setup_length
        if proportional and total > 0:
            total = n_spaces / total * spacing
            for i in range(1, n_spaces):
                spaces[i] *= total
    verts = list(shape.vertices(sk.world))  # type: ignore[operator]
    pos = _world_positions(c, shape, verts, spaces, position, tangents)
    bx, by = pos[0], pos[1]
    offset = c.offset_rotation
    if offset == 0:
        tip = c.rotate_mode == "chain"
    else:
        tip = False
        pa, pb, pc, pd = sk.world[slot_bone][:4]
        offset *= DEG_RAD if pa * pd - pb * pc > 0 else -DEG_RAD
    for i in range(n):
        b = bones[i]
        w = sk.world[b]
        w[4] += (bx - w[4]) * m_x
        w[5] += (by - w[5]) * m_y
        p = 3 * (i + 1)
        x, y = pos[p], pos[p + 1]
        dx, dy = x - bx, y - by
        if scale and lengths[i] != 0:
            s = (math.sqrt(dx * dx + dy * dy) / lengths[i] - 1) * m_rot + 1
            w[0] *= s
            w[2] *= s
        bx, by = x, y
        if m_rot > 0:
            a, bb, cc, d = w[0], w[1], w[2], w[3]
            if tangents:
                r = pos[p - 1]
            elif spaces[i + 1] == 0:
                r = pos[p + 2]
            else:
                r = math.atan2(dy, dx)
            r -= math.atan2(cc, a)
            if tip:
                cos, sin = math.cos(r), math.sin(r)
                length = sk.lengths[b]
                bx += (length * (cos * a - sin * cc) - dx) * m_rot
                by += (length * (sin * a + cos * cc) - dy) * m_rot
            else:
                r += offset
            r = _wrap_pi(r) * m_rot
            cos, sin = math.cos(r), math.sin(r)
            w[0], w[1] = cos * a - sin * cc, cos * bb - sin * d
            w[2], w[3] = sin * a + cos * cc, sin * bb + cos * d
        sk.update_applied(b)
