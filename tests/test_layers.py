"""Timing layers, the camera and background paintings (issue 19), on the sample pan shot."""

import dataclasses
import json
import subprocess
import sys
from collections import Counter

import cv2
import numpy as np
import pytest

from sakuga_render import api
from sakuga_render.camera import view_matrix
from sakuga_render.raster import unpremultiply
from sakuga_render.errors import SakugaError
from sakuga_render.frames import CameraPose, FrameSource
from sakuga_render.layers import LayerSettings, Selector
from sakuga_render.motion import Target
from sakuga_render.shot import SakugaSettings
from sakuga_render.timing import SegmentTiming, Spacing

from rigkit import ROOT, WAVE
PAN = ROOT / "rigs" / "hana" / "pan.shot.json"


@pytest.fixture(scope="module")
def pan():
    return api.open_shot(PAN)


def _holds(plan, name):
    """Per layer: the hold length of every drawing, by exposure of its first frame."""
    rows = plan.rows()
    starts = [r["frame"] for r in rows if r["layers"][name]["exposure"] != "held"]
    ends = starts[1:] + [len(rows)]
    return {r: Counter(b - a for a, b in zip(starts, ends)
                       if rows[a]["layers"][name]["exposure"] == r)
            for r in ("key", "inbetween")}


def test_pan_plan_times_each_layer_on_its_own_koma(pan):
    plan = pan.plan
    rows = plan.rows()
    assert set(rows[0]["layers"]) == {"body", "hair", "camera"}
    # the camera: a new drawing on every frame
    assert all(r["layers"]["camera"]["drawing"] == r["frame"] + 1 for r in rows)
    assert all(r["layers"]["camera"]["exposure"] != "held" for r in rows)
    # every inbetween held exactly its layer's koma
    assert set(_holds(plan, "body")["inbetween"]) == {3}
    assert set(_holds(plan, "hair")["inbetween"]) == {2}
    summary = plan.summary()["layers"]
    assert summary["camera"]["drawings"] == plan.n_frames
    assert summary["hair"]["koma"] == 2 and summary["hair"]["keys"] == [0, 8, 24, 40, 56, 72,
                                                                         88, 100]
    assert "hair_back.rotation_deg" in summary["hair"]["channels"]
    assert "hair_back.rotation_deg" not in summary["body"]["channels"]
    # the hair and the body change drawings on different frames
    hair = [r["layers"]["hair"]["drawing"] for r in rows]
    body = [r["layers"]["body"]["drawing"] for r in rows]
    assert hair != body and max(hair) > max(body)


def test_layer_channels_follow_their_layer_time_map(pan):
    plan = pan.plan
    hair_tm = next(lp.time_map for lp in plan.layers if lp.name == "hair")
    ch = next(c for c in plan.channels if c.target.label == "hair_back.rotation_deg")
    motion_ch = pan.motion.channel(ch.target)
    assert ch.layer == "hair"
    assert np.array_equal(ch.values, motion_ch.evaluate(hair_tm.tau))
    arm = next(c for c in plan.channels if c.target.label == "arm_l_upper.rotation_deg")
    assert np.array_equal(arm.values, pan.motion.channel(arm.target).evaluate(plan.time_map.tau))


def test_shot_without_layers_reports_as_before():
    plan = api.open_shot(WAVE).plan
    assert plan.layers == () and not plan.has_camera
    assert "layers" not in plan.rows()[0] and "layers" not in plan.summary()
    assert "layers" not in plan.settings.to_json()
    assert "layer:" not in plan.to_csv().splitlines()[0]


def test_csv_has_one_column_pair_per_layer(pan):
    header = pan.plan.to_csv().splitlines()[0].split(",")
    for name in ("body", "hair", "camera"):
        assert f"layer:{name}:drawing" in header and f"layer:{name}:exposure" in header


def test_smooth_plan_puts_every_layer_on_ones(pan):
    plan = api.smooth_plan(pan)
    for _, tm in plan.layer_time_maps():
        assert tm.starts.all()


def test_camera_layer_is_added_on_ones_when_not_named(tmp_path):
    shot = json.loads(PAN.read_text())
    shot["sakuga"]["layers"] = [shot["sakuga"]["layers"][0]]  # hair only
    for key in ("rig", "motion"):
        shot[key] = str(PAN.parent / shot[key])
    for bg in shot["background"]:
        bg["image"] = str((PAN.parent / bg["image"]).resolve())
    path = tmp_path / "p.shot.json"
    path.write_text(json.dumps(shot))
    plan = api.open_shot(path).plan
    cam = next(lp for lp in plan.layers if lp.name == "camera")
    assert cam.settings.koma == 1 and cam.time_map.starts.all()
    assert cam.labels == ("camera.x",)


def _shot_with(tmp_path, layers=None, background=None, camera=False):
    shot = json.loads(PAN.read_text())
    for key in ("rig", "motion"):
        shot[key] = str(PAN.parent / shot[key])
    shot.pop("background")
    if background is not None:
        shot["background"] = background
    if layers is not None:
        shot["sakuga"]["layers"] = layers
    path = tmp_path / "bad.shot.json"
    path.write_text(json.dumps(shot))
    return path


@pytest.mark.parametrize("layers, message", [
    ([{"name": "hair", "channels": ["nothing_*"]}],
     "sakuga.layers[0].channels[0]: glob 'nothing_*' names no channel"),
    ([{"name": "face", "channels": [{"parameter": "mouth_open"}]}],
     "sakuga.layers[0].channels[0]: mouth_open is the mouth; the mouth and eyes keep"),
    ([{"name": "a", "channels": [{"bone": "hair_back"}]},
      {"name": "b", "channels": ["hair_*"]}],
     "sakuga.layers[1].channels[0]: hair_back.rotation_deg is already in layer 'a' "
     "(sakuga.layers[0].channels[0]); a channel is timed by one layer"),
    ([{"name": "body", "channels": ["hair_*"]}], "sakuga.layers[0].name is body; a layer name"),
    ([{"name": "a", "channels": ["hair_*"]}, {"name": "a", "channels": ["bangs*"]}],
     "sakuga.layers[1].name is 'a' again"),
    ([{"name": "a", "channels": ["hair_*"], "koma": 0}], "sakuga.layers[0].koma is 0; koma is"),
    ([{"name": "a", "channels": []}], "sakuga.layers[0] has no channels"),
    ([{"name": "a", "channels": [{"bone": "x", "part": "y"}]}],
     "sakuga.layers[0].channels[0] needs exactly one of"),
    ([{"name": "a", "channels": ["hair_*"], "kmoa": 2}], "kmoa"),
    ([{"name": "a", "channels": ["hair_*"], "keys": [0, 8],
       "segments": [{"key": 5, "koma": 1}]}],
     "sakuga.layers[0].segments: segment override at frame 5 does not start a segment"),
    ([{"name": "a", "channels": ["hair_*"], "keys": [0, 500]}],
     "sakuga.layers[0].keys: key 500 is outside the shot"),
])
def test_bad_layers_are_one_line_errors_naming_the_path(tmp_path, layers, message):
    path = _shot_with(tmp_path, layers=layers)
    with pytest.raises(SakugaError) as info:
        api.open_shot(path)
    text = str(info.value)
    assert message in text and "\n" not in text
    assert str(path) in text or path.name in text


@pytest.mark.parametrize("background, message", [
    ({"image": "nope.png"}, "background.image is 'nope.png', which is not a file"),
    ([{"image": str(ROOT / "sample_parts" / "bg_far.png"), "parallax": -1}],
     "background[0].parallax is -1; parallax is"),
])
def test_bad_backgrounds(tmp_path, background, message):
    path = _shot_with(tmp_path, background=background)
    with pytest.raises(SakugaError) as info:
        api.open_shot(path)
    assert message in str(info.value)


def test_cli_bad_layer_exits_2_with_one_line(tmp_path):
    path = _shot_with(tmp_path, layers=[{"name": "a", "channels": ["nothing_*"]}])
    proc = subprocess.run([sys.executable, "-m", "sakuga_render.cli", "plan", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "names no channel" in proc.stderr


def test_motion_camera_target_names_its_properties(tmp_path):
    motion = json.loads((PAN.parent / "pan.motion.json").read_text())
    motion["channels"].append({"camera": "pan", "keys": [{"frame": 0, "value": 1}]})
    (tmp_path / "m.motion.json").write_text(json.dumps(motion))
    proc = subprocess.run([sys.executable, "-m", "sakuga_render.cli", "plan",
                           str(PAN.parent / "pan.rig.json"), str(tmp_path / "m.motion.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "camera" in proc.stderr and "zoom" in proc.stderr


def test_selector_matching():
    hair = Target("bone", "hair_back", "rotation_deg")
    assert Selector("glob", "hair_*").matches(hair)
    assert Selector("glob", "*.rotation_deg").matches(hair)
    assert not Selector("part", "hair_back").matches(hair)
    assert Selector("camera", "zoom").matches(Target("camera", "camera", "zoom"))
    assert not Selector("camera", "zoom").matches(Target("camera", "camera", "x"))


def test_layer_and_shot_share_timing_fields_defaults_and_json():
    """One definition (`SegmentTiming`): the same defaults, by keyword only, one JSON rendering."""
    timing = {"keys": (0, 12, 30), "keys_min_spacing": 4, "koma": 2, "spacing": Spacing.TAME,
              "tame": 3.0, "segments": ((12, (("spacing", Spacing.TSUME), ("koma", 1))),)}
    layer = LayerSettings("hair", (Selector("glob", "hair_*"),), **timing)
    shot = SakugaSettings(**timing)
    names = [f.name for f in dataclasses.fields(SegmentTiming)]
    assert [getattr(layer, n) for n in names] == [getattr(shot, n) for n in names]
    default_layer = LayerSettings("hair", ())
    assert all(getattr(default_layer, n) == getattr(SakugaSettings(), n) for n in names)
    layer_json, shot_json = layer.to_json(), shot.to_json()
    assert {n: layer_json[n] for n in names} == {n: shot_json[n] for n in names}
    assert layer_json["keys"] == [0, 12, 30] and layer_json["spacing"] == "tame"
    assert layer_json["segments"] == [{"key": 12, "spacing": "tsume", "koma": 1}]
    assert SakugaSettings().to_json()["keys"] == "auto"
    with pytest.raises(TypeError):
        SakugaSettings(None)


def test_view_matrix_pans_zooms_and_rolls_about_the_centre():
    c = np.array([960.0, 540.0, 1.0])
    assert np.allclose(view_matrix((0, 0, 2.0, 30.0), (1920, 1080)) @ c, c)
    pan = view_matrix((100.0, -20.0, 1.0, 0.0), (1920, 1080))
    assert np.allclose(pan @ c, [860.0, 560.0, 1.0])
    far = view_matrix((100.0, -20.0, 1.0, 0.0), (1920, 1080), 0.5)
    assert np.allclose(far @ c, [910.0, 550.0, 1.0])


def test_held_character_is_composited_once_and_moved_by_the_camera(pan):
    rig = pan.renderable_rig()
    source = FrameSource(rig, pan.plan, (240, 136))
    rows = pan.plan.rows()
    # a frame where both the body and the hair hold their drawing
    f = next(i for i in range(1, len(rows)) if rows[i]["layers"]["body"]["exposure"] == "held"
             and rows[i]["layers"]["hair"]["exposure"] == "held")
    a, b = source.pose(f - 1), source.pose(f)
    assert isinstance(a, CameraPose)
    assert a.character_fingerprint() == b.character_fingerprint()
    assert a.fingerprint() != b.fingerprint()  # the camera moved
    layer = source.character_layer(a)
    assert source.character_layer(b) is layer  # composited once
    ia, ib = source.rgba(f - 1).copy(), source.rgba(f)
    assert not np.array_equal(ia, ib)


def test_whole_pixel_pan_moves_the_pixels_exactly(pan):
    """A camera move of whole output pixels shifts the held frame exactly: no resampling blur."""
    rig = pan.renderable_rig()
    source = FrameSource(rig, pan.plan, (240, 136))
    pose = source.pose(20)
    layer = source.character_layer(pose)
    shifted = CameraPose(pose.parts, (1.0, 0.0, -7.0, 0.0, 1.0, -3.0), ())
    img = source.composite(shifted)
    ref = unpremultiply(layer)
    # where the character is opaque, the frame is the layer's pixel, shifted
    ys, xs = np.nonzero(ref[3:100, 7:200, 3] == 255)
    assert len(ys) > 100
    assert np.array_equal(img[ys, xs, :3], ref[ys + 3, xs + 7, :3])


def _render(tmp_path, name, frames, jobs):
    out = tmp_path / name
    api.render_shot(api.open_shot(PAN), out, formats=("png",), frames=frames, scale=0.125,
                    jobs=jobs)
    return {p.name: p.read_bytes() for p in sorted(out.glob("*.png"))}


def test_pan_render_is_chunk_invariant_and_jobs_identical(tmp_path):
    whole = _render(tmp_path, "whole", (8, 15), 1)
    chunk = _render(tmp_path, "chunk", (11, 13), 1)
    jobs = _render(tmp_path, "jobs", (8, 15), 2)
    assert jobs == whole
    assert all(chunk[k] == whole[k] for k in chunk) and len(chunk) == 3
    frames = list(whole.values())
    assert all(x != y for x, y in zip(frames, frames[1:]))  # the camera moves every frame


def test_timesheet_has_one_track_per_layer(pan, tmp_path):
    from sakuga_render.review.timesheet import read_xdts, sheet_tracks

    names = [t.name for t in sheet_tracks(pan.plan)]
    assert names[:3] == ["body", "hair", "camera"] and "mouth" in names
    path = api.write_timesheet(pan, tmp_path / "pan.xdts")
    _, duration, cells = read_xdts(path.read_text())
    assert cells["camera"] == [str(i + 1) for i in range(duration)]
    hair = pan.plan.time_map_of("hair").drawing
    assert cells["hair"] == [str(int(d)) for d in hair]


def test_graphs_step_each_channel_on_its_layer(pan, tmp_path):
    paths = api.write_graphs(pan, tmp_path)
    assert any(p.name == "pan_camera.png" for p in paths)
    assert pan.plan.time_map_of("hair") is not pan.plan.time_map
    assert pan.plan.time_map_of("nope") is pan.plan.time_map


def test_camera_zoom_keys_are_checked(tmp_path):
    motion = json.loads((PAN.parent / "pan.motion.json").read_text())
    motion["channels"].append({"camera": "zoom", "keys": [{"frame": 0, "value": 0}]})
    (tmp_path / "m.motion.json").write_text(json.dumps(motion))
    with pytest.raises(SakugaError, match=r"keys\[0\]\.value is 0; a camera zoom is a factor"):
        api.open_shot(PAN.parent / "pan.rig.json", tmp_path / "m.motion.json")


def test_movie_burn_in_names_the_layers(pan):
    from sakuga_render.review.movie import compose_frame

    blank = np.zeros((136, 240, 3), dtype=np.uint8)
    with_layers = compose_frame(blank, blank, 5, pan.plan)
    plain = compose_frame(blank, blank, 5, dataclasses.replace(pan.plan, layers=()))
    assert not np.array_equal(with_layers, plain)


def _fresh(text):
    """``text`` as a new string object, equal to but not identical with the literal (as a name
    read from a shot file is): a rule that compares names must use ``==``, not ``is``."""
    return "".join(list(text))


#: Names that sort before, between and after each other and the layer names, so that a
#: comparison of names by order (``<=``, ``>=``) gives another answer than equality.
_NAMES = ("arm", "body", "camera", "hand_l", "hand_l2", "mouth_open", "zed")
_PROPS = ("rotation_deg", "x", "y", "zoom")


def _all_targets():
    return [Target(_fresh(kind), _fresh(name), _fresh(prop))
            for kind in ("bone", "part", "parameter") for name in _NAMES for prop in _PROPS
            ] + [Target(_fresh("camera"), _fresh("camera"), _fresh(p)) for p in _PROPS]


def test_selector_matches_exactly_what_the_docs_say_on_every_pair():
    """A selector names a bone / part / parameter by kind and name, a camera property by its
    property, a glob by the label; checked against that rule written out, on every pair of a
    set of names sorting before and after each other, built at run time (never identical)."""
    import fnmatch

    def reference(kind, pattern, t):
        if kind == "glob":
            return fnmatch.fnmatchcase(f"{t.name}.{t.prop}", pattern)
        if kind == "camera":
            return t.kind == "camera" and t.prop == pattern
        return t.kind == kind and t.name == pattern

    targets = _all_targets()
    seen = Counter()
    for kind in ("bone", "part", "parameter", "camera", "glob"):
        patterns = _PROPS if kind == "camera" else _NAMES + ("hand_*", "*.zoom", "camera.*")
        for pattern in patterns:
            sel = Selector(_fresh(kind), _fresh(pattern))
            for t in targets:
                want = reference(kind, pattern, t)
                assert sel.matches(t) is want, (kind, pattern, t)
                seen[want] += 1
    assert seen[True] > 50 and seen[False] > 1000
    # by hand: the property, not the order of the names
    assert not Selector("camera", _fresh("x")).matches(Target("camera", "camera", "zoom"))
    assert not Selector("camera", _fresh("zoom")).matches(Target("camera", "camera", "x"))
    assert not Selector("bone", "hand_l").matches(Target("part", "hand_l", "x"))
    assert not Selector("part", "hand_l").matches(Target("bone", "hand_l", "x"))


def _layer(name, *selectors):
    return LayerSettings(_fresh(name), tuple(Selector(k, _fresh(p), f"L.{name}")
                                             for k, p in selectors))


def test_assign_layers_maps_exactly_the_body_channels_whatever_the_other_roles_are_called():
    """Only body-role channels are in the map (roles sorting before and after ``body``)."""
    from sakuga_render.layers import assign_layers
    targets = [Target("bone", n, "x") for n in ("a", "b", "c", "d", "e")]
    roles = {t: _fresh(r) for t, r in zip(targets, ("body", "arm", "mouth", "aaa", "body"))}
    used, out = assign_layers(targets, roles, [_layer("hair", ("bone", "e"))])
    assert out == {targets[0]: "body", targets[4]: "hair"}
    assert [lay.name for lay in used] == ["hair"]


@pytest.mark.parametrize("name", ["arm", "zed", "cam", "cameras"])
def test_leftover_camera_channels_get_the_camera_layer_whatever_the_other_layers_are_called(
        name):
    from sakuga_render.layers import assign_layers
    cam = Target("camera", "camera", "x")
    bone = Target("bone", "hand_l", "x")
    used, out = assign_layers([bone, cam], {bone: "body", cam: "body"},
                              [_layer(name, ("bone", "hand_l"))])
    assert [lay.name for lay in used] == [name, "camera"]
    assert used[1].koma == 1 and out == {bone: name, cam: "camera"}


def test_a_layer_named_camera_is_the_camera_layer():
    """A layer named ``camera`` (the name read from a file, so equal but not identical) stops
    the camera layer being added; camera channels it does not name stay in ``body``."""
    from sakuga_render.layers import assign_layers
    cam, zoom = Target("camera", "camera", "x"), Target("camera", "camera", "zoom")
    roles = {cam: "body", zoom: "body"}
    used, out = assign_layers([cam, zoom], roles, [_layer("camera", ("camera", "zoom"))])
    assert [lay.name for lay in used] == ["camera"] and out == {cam: "body", zoom: "camera"}
    # named without channels: every camera channel, with the shot's settings given
    bare = LayerSettings(_fresh("camera"), (), koma=3)
    used, out = assign_layers(targets=[cam, zoom], roles=roles, layers=[bare], file="s.json")
    assert [(lay.name, lay.koma) for lay in used] == [("camera", 3)]
    assert out == {cam: "camera", zoom: "camera"}


def test_the_camera_layer_may_name_camera_channels_the_motion_lacks():
    """``camera.*`` in the layer named camera is no error in a motion without a camera (the
    layer a shot gets by default); any other selector naming nothing is one, and so is
    ``camera.*`` in a layer of another name."""
    from sakuga_render.layers import assign_layers
    bone = Target("bone", "hand_l", "x")
    roles = {bone: "body"}
    for layer in (LayerSettings(_fresh("camera"), ()), _layer("camera", ("glob", "camera.*"))):
        used, out = assign_layers([bone], roles, [layer])
        assert [lay.name for lay in used] == ["camera"] and out == {bone: "body"}
    for layer in (_layer("camera", ("glob", "camera.z*")), _layer("camera", ("camera", "zoom")),
                  _layer("cam", ("glob", "camera.*")), _layer("zed", ("glob", "camera.*")),
                  _layer("arm", ("glob", "camera.*"))):
        with pytest.raises(SakugaError, match="names no channel"):
            assign_layers([bone], roles, [layer])


@pytest.mark.parametrize("name", ["arm", "zed"])
def test_only_the_layer_named_camera_gets_the_camera_channels_by_default(name):
    """A layer without channels is the camera's only when named ``camera``; under any other
    name it times nothing, and the camera layer is still added for the camera channels."""
    from sakuga_render.layers import assign_layers
    cam = Target("camera", "camera", "x")
    used, out = assign_layers([cam], {cam: "body"}, [LayerSettings(_fresh(name), ())])
    assert [(lay.name, lay.selectors) for lay in used] == [
        (name, ()), ("camera", (Selector("glob", "camera.*"),))]
    assert out == {cam: "camera"}


def test_a_background_without_position_or_parallax_is_at_the_corner_moving_with_the_camera(
        tmp_path):
    from sakuga_render.camera import Background
    from sakuga_render.shot import load_shot
    image = tmp_path / "bg.png"
    cv2.imwrite(str(image), np.zeros((2, 3, 4), np.uint8))
    path = _shot_with(tmp_path, background={"image": str(image)})
    assert load_shot(path).settings.backgrounds == (Background(image, 0.0, 0.0, 1.0),)
    path = _shot_with(tmp_path, background=[{"image": str(image), "x": -3, "y": 4.5,
                                             "parallax": 0.25}])
    assert load_shot(path).settings.backgrounds == (Background(image, -3.0, 4.5, 0.25),)


@pytest.mark.parametrize("role", ["mouth", "eye", "brow", "aaa", "zzz"])
def test_a_layer_naming_a_channel_of_any_role_but_body_is_refused(role):
    from sakuga_render.layers import assign_layers
    t = Target("parameter", "p_x")
    with pytest.raises(SakugaError, match=f"p_x is the {role}; the mouth and eyes keep"):
        assign_layers([t], {t: _fresh(role)}, [_layer("face", ("parameter", "p_x"))])
    used, out = assign_layers([t], {t: _fresh("body")}, [_layer("face", ("parameter", "p_x"))])
    assert out == {t: "face"}


@pytest.mark.parametrize("first,second", [("arm", "zed"), ("zed", "arm"), ("hair", "hair2")])
def test_a_channel_is_timed_by_one_layer(first, second):
    """Two layers naming one channel is refused, whichever name sorts first; one layer naming
    it twice (a bone and a glob) is not, and the first selector's path is kept."""
    from sakuga_render.layers import assign_layers
    t = Target("bone", "hair_back", "rotation_deg")
    roles = {t: "body"}
    with pytest.raises(SakugaError, match=f"hair_back.rotation_deg is already in layer '{first}'"):
        assign_layers([t], roles, [_layer(first, ("bone", "hair_back")),
                                   _layer(second, ("glob", "hair_*"))])
    used, out = assign_layers([t], roles, [_layer(first, ("bone", "hair_back"), ("glob", "hair*"))])
    assert out == {t: first}


@pytest.mark.parametrize("canvas", [(1920, 1080), (641, 359), (7, 5), (1, 1)])
def test_view_matrix_is_its_formula_on_odd_and_even_canvases(canvas):
    """Every point: ``c + zoom * R(-roll) (p - c - parallax * (x, y))``, ``c`` the canvas's
    exact centre (half a pixel in on an odd side), ``R`` a turn the way a bone's rotation turns
    (clockwise on the y-down canvas), written out per value."""
    import math

    rng = np.random.default_rng(canvas[0])
    points = rng.uniform(-50, 2000, (40, 2))
    for _ in range(12):
        x, y = rng.uniform(-300, 300, 2)
        zoom, roll, parallax = rng.uniform(0.3, 3.0), rng.uniform(-180, 180), rng.uniform(0, 2)
        m = view_matrix((x, y, zoom, roll), canvas, parallax)
        cx, cy = canvas[0] / 2, canvas[1] / 2
        t = math.radians(-roll)
        for px, py in points:
            dx, dy = px - cx - parallax * x, py - cy - parallax * y
            want = (cx + zoom * (math.cos(t) * dx - math.sin(t) * dy),
                    cy + zoom * (math.sin(t) * dx + math.cos(t) * dy), 1.0)
            assert np.allclose(m @ (px, py, 1.0), want, rtol=0, atol=1e-9)
    # by hand, on a 5 x 3 canvas (centre 2.5, 1.5): a camera rolled 90 degrees turns the
    # picture the other way, so the point right of the centre goes up
    assert np.allclose(view_matrix((0, 0, 1, 90), (5, 3)) @ (3.5, 1.5, 1), (2.5, 0.5, 1))
    assert np.allclose(view_matrix((0, 0, 2, 0), (5, 3)) @ (0, 0, 1), (-2.5, -1.5, 1))


def test_a_selector_naming_nothing_lists_the_body_channels_there_are():
    from sakuga_render.layers import assign_layers
    a, m = Target("bone", "arm", "x"), Target("parameter", "mouth_open")
    with pytest.raises(SakugaError, match=r"names no channel of the motion \(channels: arm.x\)"):
        assign_layers([a, m], {a: "body", m: "mouth"}, [_layer("l", ("bone", "leg"))])
    with pytest.raises(SakugaError, match=r"names no channel of the motion \(channels: none\)"):
        assign_layers([m], {m: "mouth"}, [_layer("l", ("bone", "leg"))])
