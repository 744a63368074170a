"""Spine physics constraints: the determinism rule, the sakuga stage over physics, the export.

The conformance with spine-core 4.2 (bones and mesh vertices of ``physics42`` at
every 24 fps frame and a few in-between times, and the runtime playing its
sakuga export) is in ``tests/test_spine.py`` with the other committed
references.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sakuga_render.errors import SakugaError
from sakuga_render.io.spine import export_document, load_spine
from sakuga_render.spine.physics import PhysicsData, local_of, reset_fires
from sakuga_render.spine.bones import BoneLocal, world_transform
from sakuga_render.motion import Target
from sakuga_render.plan import build_plan
from sakuga_render.shot import SakugaSettings
from sakuga_render.timing import Spacing

FIX = Path(__file__).parent / "spine"
SKELETON = FIX / "physics42.json"


@pytest.fixture(scope="module")
def imp():
    return load_spine(SKELETON, images=FIX / "images", animation="move")


def _smooth(imp, t: float) -> dict:
    return {c.target: float(c.at_seconds(t)[0]) for c in imp.motion.channels}


def test_physics_moves_the_bones_and_each_constraint_has_a_time_channel(imp):
    rig = imp.rig
    names = [c.name for c in rig.physics.constraints]
    times = [c.target for c in imp.motion.channels if c.target.prop == "time"
             and c.target.kind == "physics"]
    assert times == [Target("physics", n, "time") for n in names]
    # the reset keys (bob at 1 s, every constraint at 1.5 s) are keys of the time channels
    ch = imp.motion.channel(Target("physics", "bob", "time"))
    assert ch.times == (0.0, 1.0, 1.5, 2.0) and ch.key_frames == (0.0, 24.0, 36.0, 48.0)
    values = _smooth(imp, 20 / 24)
    hair3 = [b.name for b in rig.bones].index("hair3")
    assert np.abs(np.array(rig.world(values)[hair3]) -
                  np.array(rig.solve_world(values)[hair3])).max() > 5  # the hair swings


def test_global_timelines_drive_the_flagged_constraints_only(imp):
    wind = {c.target.name for c in imp.motion.channels if c.target.prop == "wind"}
    assert wind == {"hair0", "hair1", "hair2"}  # windGlobal
    assert {c.target.name for c in imp.motion.channels if c.target.prop == "mix"} == {
        "tail", "hair2"}  # its own timeline; the "" timeline for mixGlobal
    assert {c.target.name for c in imp.motion.channels if c.target.prop == "gravity"} == {"bob"}


def test_reset_fires_for_keys_after_the_last_time_up_to_the_time():
    assert reset_fires((1.0,), 0.9583, 1.0) and not reset_fires((1.0,), 1.0, 1.0417)
    assert reset_fires((0.0,), -1.0, 0.0) and not reset_fires((0.5, 1.0), 0.6, 0.9)
    assert reset_fires((0.5, 1.0), 0.6, 1.0) and not reset_fires((0.5,), 0.6, 2.0)


def test_a_time_between_frames_is_one_more_update_and_always_the_same(imp):
    rig = imp.rig
    track = rig.physics
    assert track.frame_of(10 / 24) == (10, 0.0)
    f, dt = track.frame_of(10.5 / 24)
    assert f == 10 and dt == pytest.approx(0.5 / 24)
    s = 10.5 / 24
    first = np.array(rig.world(_smooth(imp, s)))
    again = load_spine(SKELETON, images=FIX / "images", animation="move")  # no memo
    assert np.array_equal(first, np.array(again.rig.world(_smooth(again, s))))
    # continuous: just before frame 11 the in-between pose is frame 11's
    near = np.array(rig.world(_smooth(imp, 11 / 24 - 1e-7)))
    assert np.abs(near - np.array(rig.world(_smooth(imp, 11 / 24)))).max() < 1e-3
    # between frames the state is neither frame's
    w10, w11 = (np.array(rig.world(_smooth(imp, k / 24))) for k in (10, 11))
    assert np.abs(first - w10).max() > 1e-3 and np.abs(first - w11).max() > 1e-3


def test_a_held_drawing_is_one_pose_and_shows_the_smooth_physics_at_its_time(imp):
    plan = build_plan("p", imp.rig, imp.motion, SakugaSettings(koma=3, spacing=Spacing.BOTH))
    rig = imp.rig
    starts = np.flatnonzero(plan.time_map.starts)
    source = np.asarray(plan.time_map.tau, dtype=np.float64)
    for a, b in zip(starts, list(starts[1:]) + [plan.n_frames]):
        poses = {rig.pose(plan.values_at(int(f))).fingerprint() for f in range(a, b)}
        assert len(poses) == 1, (a, b)
        world = np.array(rig.world(plan.values_at(int(a))))
        smooth = np.array(rig.world(_smooth(imp, float(source[a]) / 24)))
        assert np.abs(world - smooth).max() < 1e-9, a


def test_a_frame_range_rendered_alone_equals_the_full_render(tmp_path):
    common = ["spine", "render", str(SKELETON), "--images", str(FIX / "images"),
              "--koma", "2", "--spacing", "both", "--format", "png", "--quiet", "--no-fsync"]

    def run(out, *extra):
        from sakuga_render.cli import Parser
        from sakuga_render.cli.spine import add_commands
        parser = Parser(prog="sakuga-render")
        commands = add_commands(parser.add_subparsers(dest="command", required=True,
                                                      parser_class=Parser))
        args = parser.parse_args([*common, "--out", str(out), *extra])
        assert commands[args.command](args) == 0

    run(tmp_path / "full", "--jobs", "1")
    run(tmp_path / "part", "--frames", "20-30", "--jobs", "2")
    part = sorted((tmp_path / "part").glob("*.png"))
    assert [p.name for p in part] == [f"physics42_move.{i:04d}.png" for i in range(20, 31)]
    for p in part:
        assert p.read_bytes() == (tmp_path / "full" / p.name).read_bytes(), p.name


def test_export_bakes_physics_and_switches_it_off(imp, tmp_path):
    plan = build_plan("p", imp.rig, imp.motion, SakugaSettings(koma=2, spacing=Spacing.BOTH))
    doc, name = export_document(imp, plan)
    anim = doc["animations"][name]
    assert anim["physics"] == {c["name"]: {"mix": [{"time": 0.0, "value": 0}]}
                               for c in doc["physics"]}
    # the whole pose is baked: the transform constraint reading hair3 is off, its bone keyed
    assert anim["transform"] == {"follow": [{"time": 0.0, "mixRotate": 0, "mixX": 0, "mixY": 0,
                                             "mixScaleX": 0, "mixScaleY": 0, "mixShearY": 0}]}
    assert {"rotate", "translatex", "scalex", "sheary"} <= set(anim["bones"]["hair1"])
    assert "rotate" in anim["bones"]["ornament"]
    out = tmp_path / "baked.json"
    out.write_text(json.dumps(doc))
    again = load_spine(out, images=FIX / "images", animation=name)
    frames = np.arange(plan.n_frames, dtype=np.float64)
    curves = {c.target: c.evaluate(frames) for c in again.motion.channels}
    worst = 0.0
    for f in range(plan.n_frames):
        mine = np.array(imp.rig.world(plan.values_at(f)))
        replay = np.array(again.rig.world({t: float(v[f]) for t, v in curves.items()}))
        worst = max(worst, float(np.abs(mine - replay).max()))
    assert worst < 1e-6  # our importer reads the keys in double precision


def test_local_of_gives_a_sheared_bone_back_exactly():
    parent = world_transform(BoneLocal(3, 4, 30, 1.2, -0.7, 10, 5), None)
    for mode in ("normal", "onlyTranslation", "noRotationOrReflection", "noScale",
                 "noScaleOrReflection"):
        for local in (BoneLocal(5, -2, 40, 1.3, 0.8, 12, -20, mode),
                      BoneLocal(1, 2, -150, -1, 1, 0, 70, mode)):
            w = world_transform(local, parent)
            back = local_of(w, parent, mode)
            again = world_transform(BoneLocal(*back, inherit=mode), parent)
            tol = 1e-12 if mode in ("normal", "onlyTranslation") else 1e-7
            assert np.abs(np.array(again) - np.array(w)).max() < tol, (mode, local)
    assert local_of(w, (0.0, 0.0, 0.0, 0.0, 1.0, 1.0), "normal") is None  # a singular parent


@pytest.mark.parametrize("change, message", [
    ({"physics": [{"name": "sway", "bone": "rot"}]},
     "physics[0].bone 'rot' is not a bone; did you mean 'root'?"),
    ({"physics": [{"name": "sway", "bone": "arm", "fps": 0}]},
     "physics[0].fps is 0; a physics constraint needs a positive fps"),
    ({"physics": [{"name": "sway", "bone": "arm"}],
      "animations": {"idle": {"physics": {"swy": {"mix": [{"time": 0}]}}}}},
     "animations.idle.physics.swy is not a physics constraint of the skeleton; did you mean "
     "'sway'?"),
])
def test_bad_physics_gives_one_line_errors(tmp_path, change, message):
    from rigkit import solid, write_png
    write_png(tmp_path / "images" / "box.png", solid(8, 6))
    doc = {"skeleton": {"spine": "4.2.20"},
           "bones": [{"name": "root"}, {"name": "arm", "parent": "root", "x": 5}],
           "slots": [{"name": "body", "bone": "arm", "attachment": "box"}],
           "skins": [{"name": "default", "attachments": {"body": {"box": {"width": 8,
                                                                           "height": 6}}}}],
           "animations": {"idle": {"bones": {"arm": {"rotate": [{"value": 0},
                                                                {"time": 1, "value": 30}]}}}}}
    doc.update(change)
    path = tmp_path / "skel.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SakugaError) as e:
        load_spine(path)
    assert str(e.value) == f"{path}: {message}"


def test_physics_data_defaults_are_spine_cores():
    c = PhysicsData("p", 0, 1)
    assert (c.limit, c.step, c.inertia, c.strength, c.damping, c.mass_inverse, c.mix) == (
        5000.0, 1 / 60, 1.0, 100.0, 1.0, 1.0, 1.0)
