"""Spine import, sakuga stage and export.

The conformance tests compare the importer with reference poses computed by
the Spine runtimes (``tools/spine_reference``, ``make spine-reference``) for
the test skeletons of ``tests/spine`` (written by ``tests/spine/make_fixtures.py``).
Node.js is not needed here: only the committed references are read.
"""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sakuga_render.errors import SakugaError
from sakuga_render.io.spine import (DRAW_ORDER, RoleSpec, export_document, export_spine,
                                    load_spine, read_atlas, read_skeleton)
from sakuga_render.io.spine.atlas import decode_page, region_image
from sakuga_render.spine.bones import BoneLocal, world_transform
from sakuga_render.spine.curves import (BEZIER, Curve, SpineChannel, bezier_from_normalised,
                                           unwrap_rotations, wrap_degrees)
from sakuga_render.io.spine.export import spine_time
from sakuga_render.io.spine import read_animation
from sakuga_render.motion import Target
from sakuga_render.plan import build_plan
from sakuga_render.render import render_frame
from sakuga_render.rig import Role
from sakuga_render.shot import SakugaSettings
from sakuga_render.timebase import n_frames_of
from sakuga_render.timing import Spacing

FIX = Path(__file__).parent / "spine"
CASES = json.loads((FIX / "cases.json").read_text())
TOL_PX = 1e-4
ROLES = (RoleSpec(Role.MOUTH_OPEN, slot="mouth", origin="--mouth-slot"),
         RoleSpec(Role.EYE_OPEN, slot="eye_l", origin="--eye-slots"),
         RoleSpec(Role.EYE_OPEN, slot="eye_r", origin="--eye-slots"))

#: the runtime cases again from their binary fixtures (``tests/spine/skel/``, make_skel.py), and
#: kumo41 as 4.0 bytes: the same poses as the runtime's
SKEL_CASES = [{**c, "skeleton": f"skel/{c['name']}.skel"} for c in CASES["cases"]
              if (FIX / "skel" / f"{c['name']}.skel").is_file()]
SKEL_CASES += [{**c, "skeleton": "skel/kumo40.skel"} for c in CASES["cases"]
               if c["name"] == "kumo41"]


def _images(case: dict) -> dict:
    return {"atlas": FIX / case["atlas"]} if "atlas" in case else {"images": FIX / case["images"]}


_LOADED: dict = {}


def _load(case: dict, skin, animation, roles=()):
    key = (case["skeleton"], skin, animation, roles)
    if key not in _LOADED:
        _LOADED[key] = load_spine(FIX / case["skeleton"], skin=skin, animation=animation,
                                  roles=roles, **_images(case))
    return _LOADED[key]


def _values_at_seconds(motion, t: float) -> dict:
    return {c.target: float(c.at_seconds(t)[0]) for c in motion.channels}


# -- conformance with the official runtimes ---------------------------------------------------

@pytest.mark.parametrize("case", CASES["cases"] + SKEL_CASES, ids=lambda c: c["skeleton"])
def test_world_transforms_match_the_runtime(case):
    ref = json.loads((FIX / "reference" / f"{case['name']}.json").read_text())
    worst = 0.0
    compared_bones: set[str] = set()
    compared_meshes: set[str] = set()
    for s in ref["samples"]:
        imp = _load(case, s["skin"], s["animation"])
        rig = imp.rig
        assert [b.name for b in rig.bones] == ref["bones"]
        assert [sl.name for sl in rig.slots] == ref["slots"]
        values = _values_at_seconds(imp.motion, s["t"])
        world = rig.world(values)
        for b, w, active, expected in zip(rig.bones, world, rig.active_bones, s["bones"]):
            if not active:  # a skin-required bone outside the skin: the runtime skips it too
                continue
            compared_bones.add(b.name)
            err = float(np.max(np.abs(np.array(w) - np.array(expected))))
            worst = max(worst, err)
            assert err <= TOL_PX, (s["skin"], s["animation"], s["t"], b.name, w, expected)
        assert list(rig.draw_order(values)) == s["order"], (s["animation"], s["t"])
        for si, (slot, (ref_att, ref_rgba, *verts)) in enumerate(zip(rig.slots, s["slots"])):
            name = rig.attachment_of(si, values)
            di = rig.lookup[si].get(name) if name is not None else None
            if di is not None:  # an image sequence: the frame shown
                di = rig.frame_of(si, di, values)
                frames = rig.drawables[si][rig.lookup[si][name]].frames
                ref_seq = (s.get("seq") or [None] * len(rig.slots))[si]
                if frames and ref_seq is not None:
                    shown = frames.index(di)
                    assert shown == (ref_seq if ref_seq >= 0 else
                                     rig.drawables[si][frames[0]].seq_setup), (s["t"], slot.name)
                    compared_meshes.add(f"seq:{slot.name}")
            mine = rig.drawables[si][di] if di is not None else None
            assert (mine.name if mine else None) == ref_att, (s["t"], slot.name)
            rgba = [values.get(Target("part", slot.name, c), slot.color[k])
                    for k, c in enumerate("rgba")]
            assert np.allclose(rgba, ref_rgba, atol=1e-5), (s["t"], slot.name)
            ref_dark = (s.get("dark") or [None] * len(rig.slots))[si]
            if ref_dark is not None:  # two-colour tint
                dark = [values.get(Target("part", slot.name, c), v)
                        for c, v in zip(("dr", "dg", "db"), slot.dark)]
                assert np.allclose(dark, ref_dark, atol=1e-5), (s["t"], slot.name)
                compared_meshes.add(f"dark:{slot.name}")
            if verts and mine is not None and verts[1] in ("mesh", "clip"):  # every vertex
                deforms = {(d.skin, d.slot, d.key): d for d in rig.deforms}
                pose = rig._mesh_pose(mine.mesh, slot.bone, world, values, deforms, np.eye(3))
                err = float(np.max(np.abs(pose.points.ravel() - np.array(verts[0]))))
                worst = max(worst, err)
                assert err <= TOL_PX, (s["t"], slot.name, err)
                compared_meshes.add(slot.name)
            elif verts and mine is not None:  # the region's corners and texture coordinates
                vertices, uvs = verts
                a, b, c, d, wx, wy = world[slot.bone]
                m = np.array([[a, b, wx], [c, d, wy], [0, 0, 1]]) @ mine.local
                pw, ph = mine.region.page.size
                for k in range(4):
                    dx, dy = mine.region.page_to_drawing(uvs[2 * k] * pw, uvs[2 * k + 1] * ph)
                    p = m @ [dx, dy, 1.0]
                    assert abs(p[0] - vertices[2 * k]) <= TOL_PX, (s["t"], slot.name, k)
                    assert abs(p[1] - vertices[2 * k + 1]) <= TOL_PX, (s["t"], slot.name, k)
    if case["name"] == "mesh42":
        assert compared_meshes == {"body", "arm", "copy"}
    if case["name"] == "seq42":
        assert {"seq:flag", "seq:cloth", "cloth"} <= compared_meshes
    if case["name"] == "clip42":
        assert compared_meshes == {"clip", "arm", "dark:hand"}
    if case["name"].startswith("kumo"):  # the alt skin's bone
        assert "ribbon" in compared_bones or case["runtime"] == "3.7"
    assert worst < TOL_PX


@pytest.mark.parametrize("export", CASES["exports"], ids=lambda e: e["name"])
def test_the_runtime_plays_the_export_with_the_plan_timing(export):
    """The runtime's poses of a committed export = the importer's poses of it (always), and
    = the plan's poses (when the committed export is what the exporter writes today)."""
    ref = json.loads((FIX / "reference" / f"{export['name']}.json").read_text())
    exported = load_spine(FIX / export["skeleton"], animation=export["animation_played"],
                          **_images(export))
    assert ref["duration"] == pytest.approx(exported.motion.duration, abs=1e-6)
    frames = np.array([s["frame"] for s in ref["samples"]], dtype=np.float64)
    curves = {c.target: c.evaluate(frames) for c in exported.motion.channels}
    rig = exported.rig
    for i, s in enumerate(ref["samples"]):
        values = {t: float(v[i]) for t, v in curves.items()}
        for b, w, active, expected in zip(rig.bones, rig.world(values), rig.active_bones,
                                          s["bones"]):
            if active:
                assert np.max(np.abs(np.array(w) - expected)) <= TOL_PX, (s["frame"], b.name)
        assert list(rig.draw_order(values)) == s["order"]
        for si, slot in enumerate(rig.slots):
            name = rig.attachment_of(si, values)
            if name is not None and name not in rig.lookup[si]:
                name = None
            assert name == s["slots"][si][0], (s["frame"], slot.name)

    roles = ROLES if export.get("roles", True) else ()
    if "mouth_frames" in export:  # the mouth is a sequence role
        roles = (RoleSpec(Role.MOUTH_OPEN, slot="mouth", frames=tuple(export["mouth_frames"]),
                          origin="--mouth-frames"), *roles[1:])
    imp = load_spine(FIX / export["source"], animation=export["animation"], roles=roles,
                     **_images(export))
    settings = SakugaSettings(koma=export["koma"], spacing=Spacing(export["spacing"]))
    plan = build_plan(export["name"], imp.rig, imp.motion, settings)
    # the runtime's duration (its latest key) is the plan's last frame's start: it plays the
    # plan's frames, and our importer reads the export back with as many
    last = (plan.n_frames - 1) / 24
    assert last <= ref["duration"] < last + 1e-6 and n_frames_of(ref["duration"]) == plan.n_frames
    assert [s["frame"] for s in ref["samples"]] == list(range(plan.n_frames))
    doc, name = export_document(imp, plan)
    assert name == export["animation_played"]
    committed = json.loads((FIX / export["skeleton"]).read_text())
    if committed != json.loads(json.dumps(doc)):
        pytest.fail("tests/spine/exported is older than the exporter or the plan: run "
                    "make spine-reference (needs Node.js) to play the new export in the runtime")
    meshes = 0
    for s in ref["samples"]:
        values = plan.values_at(s["frame"])
        world = imp.rig.world(values)
        for b, w, active, expected in zip(imp.rig.bones, world, imp.rig.active_bones,
                                          s["bones"]):
            if active:
                assert np.max(np.abs(np.array(w) - expected)) <= TOL_PX, (s["frame"], b.name)
        deforms = {(d.skin, d.slot, d.key): d for d in imp.rig.deforms}
        for si, (slot, (_, ref_rgba, *verts)) in enumerate(zip(imp.rig.slots, s["slots"])):
            rgba = [values.get(Target("part", slot.name, c), slot.color[k])
                    for k, c in enumerate("rgba")]
            assert np.allclose(rgba, ref_rgba, atol=1 / 255), (s["frame"], slot.name)
            if (s.get("dark") or [None] * (si + 1))[si] is not None:
                dark = [values.get(Target("part", slot.name, c), v)
                        for c, v in zip(("dr", "dg", "db"), slot.dark)]
                assert np.allclose(dark, s["dark"][si], atol=1 / 255), (s["frame"], slot.name)
            ref_seq = (s.get("seq") or [None] * (si + 1))[si]
            name = imp.rig.attachment_of(si, values, plan.shapes_at(s["frame"]))
            if imp.rig.active_bones[slot.bone]:  # the attachment the runtime shows
                assert name == s["slots"][si][0], (s["frame"], slot.name)
            if ref_seq is not None and name in imp.rig.lookup[si]:  # the sequence frame
                di = imp.rig.lookup[si][name]
                frames = imp.rig.drawables[si][di].frames
                setup = imp.rig.drawables[si][di].seq_setup
                assert frames.index(imp.rig.frame_of(si, di, values)) == (
                    ref_seq if ref_seq >= 0 else setup), (s["frame"], slot.name)
            if verts and verts[1] == "mesh":  # the plan's deformed mesh = the runtime's
                d = imp.rig.drawables[si][imp.rig.frame_of(
                    si, imp.rig.lookup[si][imp.rig.attachment_of(si, values)], values)]
                pose = imp.rig._mesh_pose(d.mesh, slot.bone, world, values, deforms, np.eye(3))
                assert np.max(np.abs(pose.points.ravel() - verts[0])) <= TOL_PX, s["frame"]
                meshes += 1
    assert meshes or not export.get("meshes")


# -- curves and timelines ---------------------------------------------------------------------

def _channel(times, raw, curves, setup=0.0, **kw):
    return SpineChannel(Target("bone", "b", "rotation"), tuple(times), tuple(raw), tuple(curves),
                        setup, **kw)


def test_bezier_is_the_runtimes_ten_step_polyline():
    curve = Curve(BEZIER, (0.1, 10.0, 0.3, 50.0))
    ch = _channel([0.0, 1.0], [0.0, 90.0], [curve, Curve()], offset=0.0)
    s = np.arange(11) / 10
    bx = 3 * (1 - s) ** 2 * s * 0.1 + 3 * (1 - s) * s ** 2 * 0.3 + s ** 3
    by = 3 * (1 - s) ** 2 * s * 10 + 3 * (1 - s) * s ** 2 * 50 + s ** 3 * 90
    # exactly on the curve at the ten steps, straight between them
    assert np.allclose(ch.at_seconds(bx[1:]), by[1:], atol=1e-12)
    mid = (bx[3] + bx[4]) / 2
    assert ch.at_seconds(mid)[0] == pytest.approx((by[3] + by[4]) / 2, abs=1e-12)
    # the official 4.2 runtime at t = 0.5 gives 55.27489674 deg (it stores the polyline as
    # float32, hence the tolerance)
    assert ch.at_seconds(0.5)[0] == pytest.approx(55.2748967448, abs=1e-5)


def test_normalised_38_curve_is_the_same_as_absolute_points():
    a = bezier_from_normalised(0.25, 0.0, 0.75, 1.0, 1.0, 10.0, 3.0, 30.0)
    assert a.points == (1.5, 10.0, 2.5, 30.0)
    c38 = _channel([1.0, 3.0], [10.0, 30.0], [a, Curve()])
    t = np.linspace(1.0, 3.0, 41)
    lin = _channel([1.0, 3.0], [10.0, 30.0], [Curve(), Curve()])
    # an ease with symmetric handles meets the straight line half way
    assert c38.at_seconds(2.0)[0] == pytest.approx(lin.at_seconds(2.0)[0], abs=1e-9)
    assert np.all(np.diff(c38.at_seconds(t)) >= 0)


def test_setup_before_the_first_key_last_value_after_stepped_holds():
    ch = _channel([0.5, 1.0, 2.0], [10.0, 20.0, 30.0], [Curve("stepped"), Curve(), Curve()],
                  setup=5.0, offset=5.0)
    got = ch.at_seconds(np.array([0.0, 0.49, 0.5, 0.99, 1.0, 1.5, 2.0, 9.0]))
    assert got.tolist() == [5.0, 5.0, 15.0, 15.0, 25.0, 30.0, 35.0, 35.0]
    assert ch.key_frames == (12.0, 24.0, 48.0)
    assert ch.evaluate(np.array([36.0]))[0] == 30.0  # frames at 24 fps


def test_38_rotation_turns_the_short_way_and_4x_does_not():
    assert wrap_degrees(-340.0) == 20.0 and wrap_degrees(180.0) == -180.0
    assert unwrap_rotations([170.0, -170.0, 160.0]) == [170.0, 190.0, 160.0]
    skel38 = read_skeleton(FIX / "kumo38.json")
    skel42 = read_skeleton(FIX / "kumo42.json")
    t = Target("bone", "arm_r_upper", "rotation")
    c38 = next(c for c in read_animation(skel38, "wrap").channels if c.target == t)
    c42 = next(c for c in read_animation(skel42, "wrap").channels if c.target == t)
    setup = -160.0
    # half way from 170 to -170: 3.8 passes through 180, 4.x through 0
    lin38 = c38.at_seconds(0.25)[0] - setup
    lin42 = c42.at_seconds(0.25)[0] - setup
    assert lin38 == pytest.approx(180.0) and lin42 == pytest.approx(0.0)


def test_per_axis_and_combined_timelines_read_alike():
    skel41 = read_skeleton(FIX / "kumo41.json")  # hip: translatex / translatey
    skel38 = read_skeleton(FIX / "kumo38.json")  # hip: translate
    a41 = {c.target: c for c in read_animation(skel41, "talk").channels}
    a38 = {c.target: c for c in read_animation(skel38, "talk").channels}
    t = np.linspace(0, 2, 97)
    for prop in ("x", "y"):
        target = Target("bone", "hip", prop)
        assert np.allclose(a41[target].at_seconds(t), a38[target].at_seconds(t), atol=1e-5)


def test_draw_order_offsets():
    skel = read_skeleton(FIX / "kumo42.json")
    anim = read_animation(skel, "talk")
    names = [s.name for s in skel.slots]
    moved = [names[i] for i in anim.draw_orders[1]]
    # the left arm goes 8 places back, behind the torso; the others keep their order
    assert moved.index("arm_l_upper") == names.index("arm_l_upper") - 8
    assert moved.index("torso") > moved.index("hand_l")
    rest = [n for n in moved if n not in ("arm_l_upper", "arm_l_lower", "hand_l")]
    assert rest == [n for n in names if n not in ("arm_l_upper", "arm_l_lower", "hand_l")]
    ch = next(c for c in anim.channels if c.target == DRAW_ORDER)
    assert ch.at_seconds(np.array([0.9, 1.0, 1.49, 1.5])).tolist() == [0.0, 1.0, 1.0, 0.0]


def test_inheritance_modes_of_a_reflected_parent():
    parent = world_transform(BoneLocal(rotation=30, scaleX=2, scaleY=-1), None)
    child = BoneLocal(x=10, rotation=20)
    normal = world_transform(child, parent)
    only = world_transform(BoneLocal(x=10, rotation=20, inherit="onlyTranslation"), parent)
    no_scale = world_transform(BoneLocal(x=10, rotation=20, inherit="noScale"), parent)
    no_refl = world_transform(BoneLocal(x=10, rotation=20, inherit="noScaleOrReflection"), parent)
    # position always follows the parent
    for w in (normal, only, no_scale, no_refl):
        assert w[4:] == pytest.approx((2 * 10 * math.cos(math.radians(30)),
                                       2 * 10 * math.sin(math.radians(30))), abs=1e-5)
    assert only[:4] == pytest.approx((math.cos(math.radians(20)), -math.sin(math.radians(20)),
                                      math.sin(math.radians(20)), math.cos(math.radians(20))),
                                     abs=1e-6)
    det = lambda w: w[0] * w[3] - w[1] * w[2]  # noqa: E731
    assert det(normal) == pytest.approx(-2.0, abs=1e-6)
    assert det(no_scale) == pytest.approx(-1.0, abs=1e-6)  # keeps the reflection
    assert det(no_refl) == pytest.approx(1.0, abs=1e-6)


# -- atlas and images -------------------------------------------------------------------------

def _pattern(w: int, h: int) -> np.ndarray:
    a = np.zeros((h, w, 4), np.uint8)
    a[..., 0] = np.arange(w)[None, :] * 9
    a[..., 1] = np.arange(h)[:, None] * 13
    a[..., 2] = 200
    a[..., 3] = 255
    return a


def test_atlas_rotated_and_trimmed_regions_come_back_upright(tmp_path):
    full = _pattern(6, 4)  # the image as drawn
    page = np.zeros((16, 16, 4), np.uint8)
    page[1:1 + 6, 2:2 + 4] = np.rot90(full, k=1)  # stored a quarter turn counter-clockwise
    trimmed = np.zeros((8, 10, 4), np.uint8)
    trimmed[3:6, 2:7] = _pattern(5, 3)  # a 10x8 image whose content is 5x3
    page[10:13, 8:13] = trimmed[3:6, 2:7]
    Image.fromarray(page).save(tmp_path / "p.png")
    (tmp_path / "a.atlas").write_text(
        "p.png\nsize:16,16\nfilter:Linear,Linear\n"
        "turned\nbounds:2,1,6,4\nrotate:90\n"
        "trim\nbounds:8,10,5,3\noffsets:2,2,10,8\n")
    pages, regions = read_atlas(tmp_path / "a.atlas")
    turned, trim = regions
    im = decode_page(pages[0])
    got = np.asarray(region_image(turned, im).convert("RGBA"))
    assert np.array_equal(got, full)
    assert np.array_equal(np.asarray(region_image(trim, im).convert("RGBA")), _pattern(5, 3))
    # the trimmed rectangle sits 2 from the left and 2 from the bottom of its 10x8 frame
    assert trim.trim_origin == (2.0, 3.0)
    # page pixel -> drawing pixel: the page corner of the turned region is the image's top-right
    assert turned.page_to_drawing(2, 1) == (6, 0)
    assert turned.page_to_drawing(2, 7) == (0, 0)
    assert trim.page_to_drawing(8, 10) == (2.0, 3.0)


def test_old_atlas_syntax_and_pma_pages(tmp_path):
    page = np.zeros((4, 4, 4), np.uint8)
    page[0, 0] = (100, 50, 25, 128)  # premultiplied: colour <= alpha
    Image.fromarray(page).save(tmp_path / "p.png")
    (tmp_path / "a.atlas").write_text(
        "\np.png\nsize: 4,4\nformat: RGBA8888\nfilter: Linear,Linear\nrepeat: none\npma: true\n"
        "dot\n  rotate: false\n  xy: 0, 0\n  size: 2, 2\n  orig: 2, 2\n  offset: 0, 0\n"
        "  index: -1\n")
    pages, (dot,) = read_atlas(tmp_path / "a.atlas")
    assert pages[0].pma and (dot.x, dot.y, dot.width, dot.height) == (0, 0, 2, 2)
    im = region_image(dot, decode_page(pages[0]))
    assert im.mode == "RGBa" and im.getpixel((0, 0)) == (100, 50, 25, 128)  # taken as it is


def test_atlas_errors_name_the_line(tmp_path):
    Image.new("RGBA", (4, 4)).save(tmp_path / "p.png")
    (tmp_path / "a.atlas").write_text("p.png\nsize:4,4\nr\nbounds:1,2,3\n")
    with pytest.raises(SakugaError) as e:
        read_atlas(tmp_path / "a.atlas")
    assert str(e.value) == (f"{tmp_path / 'a.atlas'}: line 4: 'bounds' needs 4 comma-separated "
                            "numbers, got '1,2,3'; fix the atlas line")
    (tmp_path / "b.atlas").write_text("q.png\nsize:4,4\n")
    with pytest.raises(SakugaError, match="page image 'q.png' does not exist next to the atlas"):
        read_atlas(tmp_path / "b.atlas")


def test_sources_place_trimmed_regions_in_their_original_frame():
    imp = _load(CASES["cases"][1], None, "talk")  # kumo38: an atlas at scale 1
    rig = imp.rig
    sources = rig.load_sources(1.0)
    si = rig.slot_index("star")
    d = rig.drawables[si][rig.lookup[si]["star"]]
    src = sources["star"][rig.lookup[si]["star"]]
    original = np.asarray(Image.open(FIX / "images" / "star.png").convert("RGBa"))
    # every source pixel lands on the same pixel of the original (untrimmed) image
    h, w = np.asarray(src.image).shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    pts = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    dx, dy = (src.to_drawing @ pts)[:2].round().astype(int)
    inside = (dx >= 0) & (dy >= 0) & (dx < 30) & (dy < 24)
    got = np.asarray(src.image).reshape(-1, 4)[inside]
    assert np.array_equal(got, original[dy[inside], dx[inside]])
    assert d.region.original_width == 30 and d.region.width < 30  # it was trimmed


# -- rendering --------------------------------------------------------------------------------

def test_render_a_frame_and_atlas_and_loose_images_agree(tmp_path):
    bg = (235, 238, 244, 255)
    frames = {}
    for case in CASES["cases"][1:3]:  # kumo38 (atlas, scale 1) and kumo41 (loose PNGs)
        imp = load_spine(FIX / case["skeleton"], animation="talk", background=bg,
                         **_images(case))
        plan = build_plan("t", imp.rig, imp.motion, SakugaSettings(smooth=True))
        frames[case["name"]] = render_frame(imp.rig, plan, 9)
        rig = imp.rig
    a, b = frames["kumo38"].astype(int), frames["kumo41"].astype(int)
    assert a.shape == b.shape == (rig.canvas.height, rig.canvas.width, 4)
    assert np.abs(a - b).max() <= 2  # the same picture from an atlas and from loose images
    Image.fromarray(frames["kumo38"]).save(tmp_path / "kumo38_0009.png")
    # y-up: the head (skin colour) is above the shadow (grey-blue) on the canvas
    world = rig.world(plan.values_at(9))
    head = rig.to_canvas @ [*world[rig.bones.index(next(x for x in rig.bones if x.name == "head"))][4:], 1]
    shadow = rig.to_canvas @ [*world[[x.name for x in rig.bones].index("shadow")][4:], 1]
    assert head[1] < shadow[1]
    hx, hy, _ = rig.to_canvas @ [*_attachment_centre(rig, world, "head"), 1]
    assert tuple(a[int(round(hy)), int(round(hx))][:3]) == pytest.approx((250, 214, 180), abs=3)


def _attachment_centre(rig, world, slot_name):
    si = rig.slot_index(slot_name)
    d = rig.drawables[si][0]
    a, b, c, dd, wx, wy = world[rig.slots[si].bone]
    m = np.array([[a, b, wx], [c, dd, wy], [0, 0, 1]]) @ d.local
    return (m @ [d.region.original_width / 2, d.region.original_height / 2, 1])[:2]


def test_blend_modes_and_colours_reach_the_pose():
    imp = _load(CASES["cases"][3], None, "talk")
    rig = imp.rig
    pose = rig.pose(_values_at_seconds(imp.motion, 1.0))
    parts = {p.name: p for p in pose.parts}
    assert parts["shadow"].blend == "multiply" and parts["glow"].blend == "screen"
    assert parts["blush"].blend == "additive" and parts["blush"].opacity == pytest.approx(1.0)
    assert parts["torso"].tint == pytest.approx((1.0, 0xb0 / 255, 0xb0 / 255))  # stepped colour
    assert parts["glow"].opacity == pytest.approx(0xc0 / 255)
    assert "star" in parts and "ribbon" not in parts  # ribbon: only in the alt skin
    pose0 = rig.pose(_values_at_seconds(imp.motion, 0.0))
    assert "blush" not in {p.name for p in pose0.parts}  # alpha 0 draws nothing


def test_spine_rig_pickles():
    imp = _load(CASES["cases"][3], "alt", "talk", ROLES)
    rig = pickle.loads(pickle.dumps(imp.rig))
    values = _values_at_seconds(imp.motion, 0.5)
    assert rig.pose(values).fingerprint() == imp.rig.pose(values).fingerprint()
    assert all(Path(f).is_file() for f in rig.input_files())
    assert rig.input_files()[:2] == [FIX / "kumo42.json", FIX / "kumo42.atlas"]


# -- the sakuga stage -------------------------------------------------------------------------

def test_plan_keys_are_the_animations_key_times_and_holds_are_on_koma():
    imp = _load(CASES["cases"][3], None, "talk", ROLES)
    plan = build_plan("kumo", imp.rig, imp.motion, SakugaSettings(koma=2))
    assert plan.n_frames == 49 and plan.key_source == "keyframes"
    expected = {0, 48}
    for c in imp.motion.channels:
        if c.target.kind != "parameter":
            expected |= {round(f) for f in c.key_frames if 0 <= round(f) <= 48}
    assert set(int(k) for k in plan.time_map.keys) == expected
    starts = np.flatnonzero(plan.time_map.starts)
    holds = np.diff(np.append(starts, plan.n_frames))
    assert set(holds[:-1]) <= {2, 3}  # on 2s (a key hold absorbs the odd frame)
    # the mouth flaps among its three shapes during speech, never repeating a shape
    mouth = next(c for c in plan.channels if c.target == Target("parameter", "mouth"))
    assert set(mouth.values) == {0.0, 0.5, 1.0}
    shapes = [s.value for s in mouth.shapes]
    runs = [shapes[i] for i in range(len(shapes)) if i == 0 or shapes[i] != shapes[i - 1]]
    assert all(a != b for a, b in zip(runs, runs[1:]))
    # two blinks (a fast and a slow one), both eyes in sync
    assert len(plan.eyes.blinks) == 2 and all(m == ("eye_l", "eye_r") for m in plan.eyes.blink_channels)


def test_role_attachments_inferred_from_names_or_given():
    imp = _load(CASES["cases"][3], None, "talk", ROLES)
    mouth = next(r for r in imp.rig.roles if r.parameter == "mouth")
    assert mouth.attachments == ("mouth_closed", "mouth_mid", "mouth_open")
    eye = next(r for r in imp.rig.roles if r.parameter == "eye_l")
    assert eye.attachments == ("eye_closed", "eye_half", "eye_open")
    assert {p.name: p.role for p in imp.rig.parameters} == {
        "mouth": Role.MOUTH_OPEN, "eye_l": Role.EYE_OPEN, "eye_r": Role.EYE_OPEN}
    ch = imp.motion.channel(Target("parameter", "mouth"))
    assert ch.evaluate(np.array([0.0, 6.0, 9.0, 12.0])).tolist() == [0.0, 1.0, 0.5, 1.0]
    with pytest.raises(SakugaError) as e:
        load_spine(FIX / "kumo42.json", animation="talk", roles=[
            RoleSpec(Role.MOUTH_OPEN, slot="mouth", attachments=("mouth_closed", "mouth_mid",
                                                                 "mouth_opn"),
                     origin="--mouth-attachments")])
    assert str(e.value) == ("--mouth-attachments: 'mouth_opn' is not an attachment of slot "
                            "'mouth' (attachments: mouth_closed, mouth_mid, mouth_open); did you "
                            "mean 'mouth_open'?")
    with pytest.raises(SakugaError, match="cannot tell the closed, mid, open drawings apart"):
        load_spine(FIX / "kumo42.json", roles=[RoleSpec(Role.MOUTH_OPEN, slot="hair",
                                                        origin="--mouth-slot")])


def test_bone_role_drives_a_bone_value():
    imp = load_spine(FIX / "kumo42.json", animation="talk",
                     roles=[RoleSpec(Role.MOUTH_OPEN, bone_value="torso.scaleY",
                                     origin="--mouth-bone")])
    p = imp.rig.parameters[0]
    assert (p.name, p.role) == ("torso.scaleY", Role.MOUTH_OPEN)
    assert p.min == pytest.approx(0.93) and p.max == pytest.approx(1.0)
    assert imp.motion.channel(Target("bone", "torso", "scaleY")) is None  # not a body channel
    plan = build_plan("k", imp.rig, imp.motion, SakugaSettings())
    v = plan.values_at(8)[Target("parameter", "torso.scaleY")]
    assert imp.rig.locals(plan.values_at(8))[2].scaleY == v


def test_export_reimports_to_the_plans_values(tmp_path):
    for case in (CASES["cases"][1], CASES["cases"][3]):  # 3.8 and 4.2 syntax
        imp = _load(case, None, "talk", ROLES)
        plan = build_plan("k", imp.rig, imp.motion, SakugaSettings(koma=3, spacing=Spacing.BOTH,
                                                                    seed=4))
        out, name = export_spine(imp, plan, tmp_path / f"{case['name']}.json")
        doc = json.loads(out.read_text())
        assert list(doc["animations"]) == ["talk", "wrap", "talk_sakuga"]
        assert doc["skeleton"] == json.loads((FIX / case["skeleton"]).read_text())["skeleton"]
        again = load_spine(out, animation=name, **_images(case))
        frames = np.arange(plan.n_frames, dtype=np.float64)
        exported = {c.target: c.evaluate(frames) for c in again.motion.channels}
        for c in plan.channels:
            if c.role == "body":
                got = exported[c.target]
                tol = 0.5 / 255 + 1e-9 if c.target.prop in tuple("rgba") else 1e-6
                assert np.allclose(got, c.values, atol=tol), c.target
            else:  # mouth and eyes: the attachment switches show the plan's shapes
                role = next(r for r in imp.rig.roles if r.parameter == c.target.name)
                att = exported[Target("part", c.target.name, "attachment")]
                names = [again.rig.attachment_names[role.slot][int(i)] for i in att]
                want = [role.attachments[int(round(v * 2))] for v in c.values]
                assert names == want, c.target
        anim = doc["animations"]["talk_sakuga"]
        steps = [k.get("curve") for k in anim["bones"]["torso"]["rotate"]]
        assert set(steps[:-1]) == {"stepped"} and steps[-1] is None
        if case["runtime"] == "3.8":
            assert "angle" in anim["bones"]["torso"]["rotate"][1]
            assert "color" in anim["slots"]["torso"]
        else:
            assert "value" in anim["bones"]["torso"]["rotate"][1]
            assert "translatey" in anim["bones"]["hip"] and "rgba" in anim["slots"]["torso"]


def test_export_key_times_are_safe_in_float32():
    for f in range(0, 24 * 60):
        t = spine_time(f)
        assert t <= f / 24 and float(np.float32(t)) <= f / 24
        assert f / 24 - t <= 2 * float(np.spacing(np.float32(f / 24)))
        end = spine_time(f, up=True)  # the end key: float32 keeps it at (not before) frame f
        assert end >= f / 24 and float(np.float32(end)) >= f / 24
        assert end - f / 24 <= 2 * float(np.spacing(np.float32(f / 24)))
        assert n_frames_of(float(np.float32(end))) == f + 1
    assert [n_frames_of(float(np.float32(spine_time(f)))) for f in (48, 49)] == [49, 49]


def test_the_end_key_holds_what_the_latest_timeline_holds():
    from sakuga_render.io.spine.export import _last_to_the_end

    rotate = [{"time": 0.0, "value": 5, "curve": "stepped"}, {"time": 1.5, "value": 7}]
    anim = {"slots": {"m": {"attachment": [{"time": 0.0, "name": "a"},
                                           {"time": 1.0, "name": None}]}},
            "bones": {"b": {"rotate": rotate}}}
    _last_to_the_end(anim, 50, True, "root")  # frame 49: 2.0416667 s
    assert rotate == [{"time": 0.0, "value": 5, "curve": "stepped"},
                      {"time": 1.5, "value": 7, "curve": "stepped"},
                      {"time": 2.0416667, "value": 7}]
    assert len(anim["slots"]["m"]["attachment"]) == 2  # one key at the end is enough
    _last_to_the_end(anim, 50, True, "root")
    assert len(rotate) == 3  # already there
    anim = {"slots": {"m": {"attachment": [{"time": 0.0, "name": "a"}]}}}  # no curves
    _last_to_the_end(anim, 25, True, "root")
    assert anim["slots"]["m"]["attachment"][-1] == {"time": 1.0, "name": "a"}
    anim = {"events": [{"time": 2.01, "name": "step"}]}  # an event at the end already
    _last_to_the_end(anim, 49, False, "root")
    assert anim == {"events": [{"time": 2.01, "name": "step"}]}
    anim = {"events": [{"time": 1.0, "name": "step"}]}  # no timeline: the root holds its setup
    _last_to_the_end(anim, 49, False, "root")
    assert anim["bones"] == {"root": {"rotate": [{"time": 0.0, "angle": 0},
                                                 {"time": 2.0, "angle": 0}]}}


def _face_variant(tmp_path, name: str, edit) -> Path:
    doc = json.loads((FIX / "face42.json").read_text())
    edit(doc["animations"]["talk"])
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc))
    return path


def _pose_of(rig, values, shapes=None) -> list:
    return [(p.name, p.drawing, p.opacity, np.round(p.matrix, 6).tolist())
            for p in rig.pose(values, shapes=shapes).parts]


@pytest.mark.parametrize("name, edit, koma", [
    # nothing moves but the face's sequences (last change at 1.5 s); a colour key at 2 s
    # that changes nothing: the plan holds its last drawing over frames 36-48
    ("held", lambda a: (a.pop("bones"), a.update(slots={"head": {"rgba": [
        {"time": 0, "color": "ffffffff"}, {"time": 2, "color": "ffffffff"}]}})), 2),
    # the head nods until frame 49: 49 / 24 s is 2.0416665 in float32 rounded down
    ("float32", lambda a: a["bones"]["head"]["rotate"].append({"time": 49 / 24, "value": 3}), 3),
])
def test_export_lasts_the_plans_frames(tmp_path, name, edit, koma):
    """Re-imported, an export has the plan's frames (its end key at the last frame's start,
    rounded up to float32) and every frame's pose."""
    source = _face_variant(tmp_path, name, edit)
    imp = load_spine(source, roles=ROLES, images=FIX / "images")  # the face's sequences
    plan = build_plan(name, imp.rig, imp.motion, SakugaSettings(koma=koma, seed=2))
    assert plan.n_frames == {"held": 49, "float32": 50}[name]
    out, anim = export_spine(imp, plan, tmp_path / f"{name}_sakuga.json")
    again = load_spine(out, animation=anim, images=FIX / "images")  # plain Spine: no roles
    assert again.motion.n_frames == plan.n_frames
    assert again.motion.duration == pytest.approx((plan.n_frames - 1) / 24, abs=1e-6)
    for f in range(plan.n_frames):
        replay = _values_at_seconds(again.motion, f / 24)
        assert _pose_of(again.rig, replay) == _pose_of(imp.rig, plan.values_at(f),
                                                       plan.shapes_at(f)), f


# -- unsupported features and bad input -------------------------------------------------------

def _mini(tmp_path, **over) -> Path:
    from rigkit import write_png, solid
    write_png(tmp_path / "images" / "box.png", solid(8, 6))
    doc = {"skeleton": {"spine": "4.1.20"},
           "bones": [{"name": "root"}, {"name": "arm", "parent": "root", "x": 5}],
           "slots": [{"name": "body", "bone": "root", "attachment": "box"},
                     {"name": "face", "bone": "arm", "attachment": "face"}],
           "skins": [{"name": "default", "attachments": {
               "body": {"box": {"width": 8, "height": 6}},
               "face": {"face": {"type": "clipping", "end": "body", "vertexCount": 0,
                                 "vertices": []},
                        "hit": {"type": "boundingbox", "vertexCount": 0, "vertices": []}}}}],
           "animations": {"idle": {"bones": {"arm": {"rotate": [{"value": 0}, {"time": 1,
                                                                             "value": 30}]}}}}}
    doc.update(over)
    path = tmp_path / "skel.json"
    path.write_text(json.dumps(doc))
    return path


def test_a_visible_unsupported_feature_is_an_error(tmp_path):
    # (physics constraints were the example before they were supported)
    path = _mini(tmp_path, animations={"idle": {"slots": {"face": {"glitter": [{"time": 0}]}}}})
    with pytest.raises(SakugaError) as e:
        load_spine(path)
    assert str(e.value) == (f"{path}: animations.idle.slots.face.glitter is an unknown slot "
                            "timeline 'glitter' (ignored); or pass --skip-unsupported to render "
                            "without them")
    imp = load_spine(path, skip_unsupported=True)
    assert f"{path}: skipped: animations.idle.slots.face.glitter is an unknown slot timeline " \
           "'glitter' (ignored)" in imp.warnings
    assert f"{path}: warning: skins[0].attachments.face.hit is a boundingbox attachment (draws " \
           "nothing; ignored)" in imp.warnings
    # the clipping attachment draws nothing itself (and no slot follows it)
    assert [p.name for p in imp.rig.pose({}).parts] == ["body"]


def test_constraints_and_unshown_attachments(tmp_path):
    path = _mini(tmp_path, slots=[{"name": "body", "bone": "root", "attachment": "box"},
                                  {"name": "face", "bone": "arm"}],
                 physics=[{"name": "aim", "bone": "arm", "rotate": 1}])
    imp = load_spine(path)  # physics constraints are supported (they used to be refused)
    assert [c[0] for c in imp.rig.cache].count("physics") == 1
    assert not any("face.face" in w for w in imp.warnings)  # clipping is supported
    assert any("face.hit is a boundingbox attachment (draws nothing; ignored)" in w
               for w in imp.warnings)


@pytest.mark.parametrize("change, message", [
    ({"animations": {"idle": {"slots": {"face": {"glitter": [{"time": 0}]}}}}},
     "animations.idle.slots.face.glitter is an unknown slot timeline 'glitter' (ignored)"),
    ({"animations": {"idle": {"bones": {"arm": {"wobble": [{"time": 0}]}}}}},
     "animations.idle.bones.arm.wobble is an unknown bone timeline 'wobble' (ignored)"),
    ({"animations": {"idle": {"attachments": {"default": {"face": {"face": {
        "wobble": [{"time": 0}]}}}}}}},
     "animations.idle.attachments.default.face.face.wobble is a wobble timeline (not "
     "supported)"),
])
def test_each_unsupported_feature_is_named(tmp_path, change, message):
    change.setdefault("slots", [{"name": "body", "bone": "root", "attachment": "box"},
                                {"name": "face", "bone": "arm", "attachment": "face"}])
    path = _mini(tmp_path, **change)
    with pytest.raises(SakugaError) as e:
        load_spine(path)
    assert str(e.value).startswith(f"{path}: {message}")
    assert str(e.value).endswith("; or pass --skip-unsupported to render without them")
    imp = load_spine(path, skip_unsupported=True)
    assert f"{path}: skipped: {message}" in imp.warnings


@pytest.mark.parametrize("change, message", [
    ({"bones": [{"name": "root"}, {"name": "arm", "parent": "rot"}]},
     "bones[1].parent 'rot' is not a bone (bones: root, arm); did you mean 'root'?"),
    ({"bones": [{"name": "arm", "parent": "root"}, {"name": "root"}]},
     "bones[0].parent 'root' comes after the bone 'arm'; Spine lists parents before their "
     "children (export the skeleton again from Spine)"),
    ({"skeleton": {"spine": "3.6.53"}},
     "skeleton.spine '3.6.53': Spine 3.6 files are not supported (3.7, 3.8, 4.0, 4.1, 4.2, 4.3 are); "
     "export the skeleton again from one of those"),
    ({"slots": [{"name": "body", "bone": "root", "attachment": "box", "blend": "add"}]},
     "slots[0].blend is 'add', expected one of normal, additive, multiply, screen"),
    ({"animations": {"idle": {"bones": {"arm": {"rotate": [
        {"value": 0, "curve": [0.1, 2]}, {"time": 1}]}}}}},
     "animations.idle.bones.arm.rotate[0].curve expected \"stepped\" or 4 numbers (cx1, cy1, "
     "cx2, cy2 for each of the key's 1 value)"),
])
def test_bad_skeletons_give_one_line_errors(tmp_path, change, message):
    path = _mini(tmp_path, **change)
    with pytest.raises(SakugaError) as e:
        load_spine(path, skip_unsupported=True)
    assert str(e.value) == f"{path}: {message}"


def test_skin_and_animation_names_are_checked():
    with pytest.raises(SakugaError) as e:
        load_spine(FIX / "kumo42.json", skin="atl")
    assert str(e.value) == (f"{FIX / 'kumo42.json'}: --skin 'atl' is not a skin of the skeleton "
                            "(skins: default, alt); did you mean 'alt'?")
    with pytest.raises(SakugaError, match="--animation 'tlak' is not an animation of the "
                       r"skeleton \(animations: talk, wrap\); did you mean 'talk'\?"):
        load_spine(FIX / "kumo42.json", animation="tlak")


def test_dict_skins_fall_back_to_default():
    imp = _load(CASES["cases"][0], "alt", "talk")  # 3.7: dict skins
    rig = imp.rig
    pose = {p.name: p for p in rig.pose(_values_at_seconds(imp.motion, 0.0)).parts}
    hair = rig.drawables[rig.slot_index("hair")][pose["hair"].drawing]
    head = rig.drawables[rig.slot_index("head")][pose["head"].drawing]
    assert hair.region.name == "hair_alt" and hair.color[1] == pytest.approx(0xf0 / 255)
    assert head.region.name == "head"  # not in alt: from default


# -- the command line -------------------------------------------------------------------------

def _run(argv):
    from sakuga_render.cli import Parser
    from sakuga_render.cli.spine import add_commands
    parser = Parser(prog="sakuga-render")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    commands = add_commands(sub)
    args = parser.parse_args(argv)
    return commands[args.command](args)


def test_cli_plan_and_export(tmp_path, capsys):
    skel = str(FIX / "kumo42.json")
    assert _run(["spine", "plan", skel, "--animation", "talk", "--mouth-slot", "mouth",
                 "--eye-slots", "eye_l,eye_r", "--koma", "2", "-o", str(tmp_path / "p.json")]) == 0
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["summary"]["frames"] == 49 and plan["settings"]["koma"] == 2
    assert plan["frames"][12]["eye_l"]["shape"] == "closed"
    err = capsys.readouterr().err
    assert "slot 'ribbon' shows attachment 'ribbon', which no skin in use has" in err
    out = tmp_path / "out.json"
    assert _run(["export-spine", skel, "--mouth-slot", "mouth", "--eye-slots", "eye_l,eye_r",
                 "-o", str(out), "--export-name", "talk_anime"]) == 0
    assert "talk_anime" in json.loads(out.read_text())["animations"]
    assert capsys.readouterr().out.startswith(f"wrote {out}: animation 'talk_anime' (")
    # issue 29: -o DIR/ (created) gets NAME.sakuga.json and DIR/NAME.plan.json
    assert _run(["export-spine", skel, "-o", f"{tmp_path / 'new'}/"]) == 0
    assert "animations" in json.loads((tmp_path / "new" / "kumo42.sakuga.json").read_text())
    assert _run(["spine", "plan", skel, "-o", str(tmp_path / "new")]) == 0  # an existing folder
    assert json.loads((tmp_path / "new" / "kumo42_talk.plan.json").read_text())["shot"] == "kumo42_talk"


def test_cli_render_frames_and_shot_file(tmp_path, capsys):
    shot = tmp_path / "kumo.spine-shot.json"
    shot.write_text(json.dumps({
        "schema": "sakuga_render.spine_shot", "version": 1, "name": "kumo",
        "skeleton": str(FIX / "kumo41.json"), "images": str(FIX / "images"),
        "animation": "talk", "roles": {"mouth": {"slot": "mouth"},
                                       "eyes": [{"slot": "eye_l"}, {"slot": "eye_r"}]},
        "canvas": {"width": 300, "height": 400, "origin": [150, 380], "background": "#ffffff"},
        "sakuga": {"koma": 3}}))
    assert _run(["spine", "render", str(shot), "--out", str(tmp_path / "out"), "--format", "png",
                 "--frames", "10-13", "--jobs", "1", "--quiet"]) == 0
    files = sorted(p.name for p in (tmp_path / "out").glob("*.png"))
    assert files == [f"kumo.{i:04d}.png" for i in range(10, 14)]
    im = np.asarray(Image.open(tmp_path / "out" / "kumo.0010.png"))
    assert im.shape == (400, 300, 4) and tuple(im[0, 0]) == (255, 255, 255, 255)
    # the world origin (the character's feet) sits at canvas (150, 380): the shadow is there
    assert im[378, 150, 2] < 200


def test_cli_errors_are_one_line(tmp_path):
    with pytest.raises(SakugaError) as e:
        _run(["spine", "plan", str(FIX / "kumo42.json"), "--mouth-attachments", "a,b,c"])
    assert str(e.value) == "--mouth-attachments needs --mouth-slot SLOT"
    with pytest.raises(SakugaError) as e:
        _run(["spine", "plan", str(FIX / "kumo42.json"), "--canvas", "wide"])
    assert str(e.value) == "--canvas 'wide': expected two numbers like 1920x1080"


def test_timelines_keyed_a_frame_apart_are_one_key(tmp_path):
    # issue 13: two bones keyed one 24 fps frame apart (24/25, 48/49) give one key each, so on
    # 3s no hold is shorter than 3 but the last frame; the plan lists both point times
    from rigkit import solid, write_png
    write_png(tmp_path / "images" / "box.png", solid(8, 6))
    f = 1 / 24
    doc = {"skeleton": {"spine": "4.1.20"},
           "bones": [{"name": "root"}, {"name": "arm", "parent": "root", "x": 5},
                     {"name": "leg", "parent": "root", "y": 5}],
           "slots": [{"name": "body", "bone": "arm", "attachment": "box"}],
           "skins": [{"name": "default", "attachments": {"body": {"box": {"width": 8,
                                                                          "height": 6}}}}],
           "animations": {"walk": {"bones": {
               "arm": {"rotate": [{"value": 0}, {"time": 24 * f, "value": 30},
                                  {"time": 48 * f, "value": -10}, {"time": 72 * f, "value": 0}]},
               "leg": {"rotate": [{"value": 0}, {"time": 25 * f, "value": 10},
                                  {"time": 49 * f, "value": 20}, {"time": 72 * f, "value": 0}]},
           }}}}
    path = tmp_path / "walk.json"
    path.write_text(json.dumps(doc))
    imp = load_spine(path, images=tmp_path / "images")
    plan = build_plan("walk", imp.rig, imp.motion, SakugaSettings(koma=3))
    assert plan.key_source == "keyframes"
    # both turn at 48/49; the leg's pose departs more from its straight inbetween, so 49
    assert plan.time_map.keys == (0, 24, 49, 72)
    assert np.all(plan.time_map.holds[:-1] >= 3)
    points = {k["frame"]: k["points"] for k in plan.summary()["keys"]}
    assert points[24] == [24.0, 25.0] and points[49] == [48.0, 49.0]


# -- defects: additive alpha, float32 key times, atlas names, full refusals --------------------

def test_additive_slot_adds_alpha_on_a_transparent_canvas():
    from sakuga_render.pose import PartPose, Pose
    from sakuga_render.raster import Source, composite
    src = Source(Image.new("RGBa", (4, 4), (100, 50, 0, 128)), np.eye(3))
    pose = Pose((PartPose("glow", 0, np.eye(3), 1.0, blend="additive"),))
    out = composite(pose, {"glow": (src,)}, (4, 4), (0, 0, 0, 0))
    # ONE, ONE on colour and alpha: a transparent canvas takes the layer's own alpha
    assert tuple(out[1, 1]) == pytest.approx((199, 100, 0, 128), abs=1)
    over = composite(pose, {"glow": (src,)}, (4, 4), (0, 0, 0, 200))
    assert over[1, 1, 3] == 255  # 128 + 200, clamped


def test_key_times_are_float32_as_the_runtimes_store_them(tmp_path):
    # 4/24 written at full precision is 0.16666667 in float32: after frame 4's time
    path = _mini(tmp_path, slots=[{"name": "body", "bone": "root", "attachment": "box"}],
                 skins=[{"name": "default", "attachments": {"body": {"box": {"width": 8,
                                                                             "height": 6}}}}],
                 animations={"idle": {"bones": {"arm": {"rotate": [
                     {"value": 0, "curve": "stepped"}, {"time": 4 / 24, "value": 30},
                     {"time": 0.5, "value": 30}]}}}})
    imp = load_spine(path)
    ch = imp.motion.channel(Target("bone", "arm", "rotation"))
    assert ch.times[1] == float(np.float32(4 / 24)) > 4 / 24
    assert list(ch.evaluate(np.array([3.0, 4.0, 5.0]))) == [0.0, 0.0, 30.0]


def test_atlas_of_an_edition_suffixed_skeleton_is_found(tmp_path):
    import shutil
    for name in ("kumo42.atlas", "kumo42.png"):
        shutil.copy(FIX / name, tmp_path / name)
    shutil.copy(FIX / "kumo42.json", tmp_path / "kumo42-pro.json")
    imp = load_spine(tmp_path / "kumo42-pro.json", animation="talk")
    assert tmp_path / "kumo42.atlas" in imp.rig.input_files()


def test_images_folder_of_the_spine_project_is_found(tmp_path):
    # the official examples: NAME/export/NAME-ess.json names "./images/" of the project NAME/
    from rigkit import solid, write_png
    write_png(tmp_path / "images" / "box.png", solid(8, 6))
    (tmp_path / "export").mkdir()
    skel = _mini(tmp_path / "export", skeleton={"spine": "4.2.22", "images": "./images/"})
    import shutil
    shutil.rmtree(tmp_path / "export" / "images")  # _mini writes one beside the skeleton
    imp = load_spine(skel, skip_unsupported=True)
    assert tmp_path / "images" / "box.png" in imp.rig.input_files()
    shutil.rmtree(tmp_path / "images")
    with pytest.raises(SakugaError, match="no images folder './images/'"):
        load_spine(skel, skip_unsupported=True)


def test_a_refusal_names_every_kind_of_unsupported_feature(tmp_path):
    path = _mini(tmp_path, animations={"idle": {"bones": {"arm": {"wobble": [{"time": 0}]},
                                                         "root": {"wiggle": [{"time": 0}]}},
                                               "slots": {"face": {"glitter": [{"time": 0}]}}}})
    with pytest.raises(SakugaError) as e:
        load_spine(path)
    text = str(e.value)
    assert "\n" not in text
    for part in ("unknown bone timeline (2: animations.idle.bones.arm.wobble, "
                 "animations.idle.bones.root.wiggle)",
                 "glitter timeline (1: animations.idle.slots.face.glitter)"):
        assert part in text


# -- meshes -----------------------------------------------------------------------------------

def test_mesh_triangles_have_no_seams_and_match_the_region_drawing():
    from sakuga_render.pose import MeshPose, PartPose, Pose
    from sakuga_render.raster import Source, composite
    rng = np.random.default_rng(3)
    tex = Image.fromarray(np.concatenate([rng.integers(0, 256, (24, 32, 3), dtype=np.uint8),
                                          np.full((24, 32, 1), 255, np.uint8)], axis=2),
                          "RGBA").convert("RGBa")
    padded = Image.new("RGBa", (36, 28))
    padded.paste(tex, (2, 2))
    src = Source(padded, np.array([[1.0, 0, -2], [0, 1.0, -2], [0, 0, 1]]))
    m = np.array([[1.7, 0.4, 10.3], [-0.3, 1.5, 20.6], [0, 0, 1]])  # drawing -> canvas
    grid = np.array([[x, y] for y in (0, 12, 24) for x in (0, 16, 32)], dtype=np.float64)
    pts = grid @ m[:2, :2].T + m[:2, 2]
    tris = np.array([[0, 1, 3], [1, 4, 3], [1, 2, 4], [2, 5, 4], [3, 4, 6], [4, 7, 6],
                     [4, 5, 7], [5, 8, 7]])
    mesh = Pose((PartPose("p", 0, np.eye(3), 1.0, mesh=MeshPose(grid, pts, tris)),))
    plain = Pose((PartPose("p", 0, m, 1.0),))
    inner = composite(plain, {"p": (src,)}, (90, 80), (0, 0, 0, 0))[..., 3] == 255
    inner &= np.roll(inner, 2, 0) & np.roll(inner, -2, 0) & np.roll(inner, 2, 1) \
        & np.roll(inner, -2, 1)
    for bg in ((0, 0, 0, 0), (40, 90, 200, 255)):
        a = composite(mesh, {"p": (src,)}, (90, 80), bg).astype(int)
        b = composite(plain, {"p": (src,)}, (90, 80), bg).astype(int)
        # inside: fully opaque (no cracks, no double blending on the inner edges) and the
        # same texture as the affine drawing of the whole region
        assert (a[inner][:, 3] == 255).all()
        assert np.abs(a[inner] - b[inner]).max() <= 2
        # the outline is anti-aliased (partial alpha), covering the region's area
        if bg[3] == 0:
            assert ((a[..., 3] > 0) & (a[..., 3] < 255)).sum() > 50
            assert abs(a[..., 3].sum() / b[..., 3].sum() - 1) < 0.01


def test_clipping_masks_the_slots_up_to_its_end_slot():
    case = next(c for c in CASES["cases"] if c["name"] == "clip42")
    imp = _load(case, None, "move")
    rig = imp.rig
    plan = build_plan("c", rig, imp.motion, SakugaSettings(smooth=True))
    values = plan.values_at(12)
    pose = rig.pose(values)
    clipped = {p.name for p in pose.parts if p.clip is not None}
    assert clipped == {"torso", "arm"} and "hand" in {p.name for p in pose.parts}
    frame = render_frame(rig, plan, 12)
    poly = next(p.clip for p in pose.parts if p.name == "torso")
    from PIL import ImageDraw
    inside = Image.new("L", frame.shape[1::-1], 0)
    ImageDraw.Draw(inside).polygon([tuple(map(float, q)) for q in poly], fill=255)
    inside = np.asarray(inside) > 0
    grown = inside | np.roll(inside, 1, 0) | np.roll(inside, -1, 0) | np.roll(inside, 1, 1) \
        | np.roll(inside, -1, 1)
    # the torso (70 x 110) is larger than the window: outside it only the unclipped hand shows
    hand = next(p for p in pose.parts if p.name == "hand")
    hx, hy = (hand.matrix @ [11, 11, 1])[:2]
    far = ~grown
    far[int(hy) - 16:int(hy) + 16, int(hx) - 16:int(hx) + 16] = False
    assert frame[far][:, 3].max() == 0
    assert (frame[inside][:, 3] == 255).mean() > 0.5  # the torso fills most of the window


def test_two_colour_tint_lights_the_light_and_darkens_the_dark():
    from sakuga_render.pose import PartPose, Pose
    from sakuga_render.raster import Source, composite
    arr = np.zeros((2, 2, 4), np.uint8)
    arr[0, :] = (255, 255, 255, 255)
    arr[1, :] = (0, 0, 0, 255)
    src = Source(Image.fromarray(arr, "RGBA").convert("RGBa"), np.eye(3))
    pose = Pose((PartPose("p", 0, np.eye(3), 1.0, (1.0, 0.5, 0.25), dark=(0.2, 0.4, 0.6)),))
    out = composite(pose, {"p": (src,)}, (2, 2), (0, 0, 0, 0))
    # straight colour = texture x light + (1 - texture) x dark
    assert tuple(out[0, 0]) == (255, 128, 64, 255)
    assert tuple(out[1, 0]) == (51, 102, 153, 255)


def test_a_path_constraint_without_bones_moves_nothing(tmp_path):
    """A path constraint whose ``bones`` list is empty moves nothing, as in spine-core (it
    raised ZeroDivisionError here): the skeleton poses as if the constraint were not there."""
    doc = json.loads((FIX / "path42.json").read_text())
    empty, without = json.loads(json.dumps(doc)), json.loads(json.dumps(doc))
    empty["path"][0]["bones"] = []
    without["path"] = doc["path"][1:]
    for order, constraint in enumerate(without["path"]):  # the runtimes skip a gap in orders
        constraint["order"] = order
    for animation in without["animations"].values():
        animation.get("path", {}).pop("pa", None)
    poses = []
    for name, d in (("empty", empty), ("without", without)):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(d))
        imp = load_spine(path, images=FIX / "images", animation="move")
        poses.append([np.array(imp.rig.world(_values_at_seconds(imp.motion, t)))
                      for t in (0.0, 0.3, 0.75, 1.2)])
    for a, b in zip(*poses):
        assert np.array_equal(a, b)


def test_an_unknown_constraint_in_an_animation_names_its_kind(tmp_path):
    doc = json.loads((FIX / "path42.json").read_text())
    doc["animations"]["move"].setdefault("path", {})["nope"] = {}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SakugaError, match=r"animations\.move\.path\.nope is not a path constraint "
                                          "of the skeleton"):
        load_spine(path, images=FIX / "images", animation="move")
