"""Live2D motion3.json: the reader's SDK-rule evaluation, the converter and its CLI.

Every motion is written by `live2d_kit` (30 and 60 fps, both values of
``AreBeziersRestricted``, wrong counts); the converted files are checked
against the plan at every 24 fps frame and against the model doc's
invariants (``docs/timing-model.md``).
"""

import itertools
import json
import math
import re
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import live2d_kit as kit
from mouthkit import check_layout, check_minimum_hold, check_shapes
from sakuga_render.cli import Parser as _Parser
from sakuga_render.errors import SakugaError, SchemaError
from sakuga_render.io import live2d as l2
from sakuga_render.cli.live2d import add_commands, load_live2d_inputs
from sakuga_render.motion import Target
from sakuga_render.rig import Role
from sakuga_render.face.mouth import mouth_holds
from sakuga_render.shapes import Shape

VARIANTS = [(30, False), (30, True), (60, False), (60, True)]


def main(argv):
    """The ``sakuga-render`` entry point with only the live2d command (as cli.main reports errors)."""
    parser = _Parser(prog="sakuga-render")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands = add_commands(sub)
    args = parser.parse_args([str(a) for a in argv])
    try:
        return commands[args.command](args)
    except SakugaError as exc:
        print(f"sakuga-render: error: {exc}", file=sys.stderr)
        return exc.exit_code


def flags(**kw):
    base = dict(koma=None, spacing=None, tame=None, tsume=None, keys=None, seed=None,
                smooth=False, mouth=None, eyes=None)
    base.update(kw)
    return SimpleNamespace(**base)


def recount(doc):
    """(CurveCount, TotalSegmentCount, TotalPointCount) counted here, independently of the package."""
    n_seg = n_pts = 0
    for curve in doc["Curves"]:
        s = curve["Segments"]
        i = 2
        n_pts += 1
        while i < len(s):
            step = 7 if s[i] == 1 else 3
            n_seg += 1
            n_pts += (step - 1) // 2
            i += step
    return len(doc["Curves"]), n_seg, n_pts


def sdk_value(segments, t):
    """A curve's value at ``t`` s by the SDK's rule, for linear / stepped / inverse-stepped segments.

    The segment that applies is the first whose end point is later than ``t``;
    past the last point its value holds.
    """
    pts, kinds, i = [(segments[0], segments[1])], [], 2
    while i < len(segments):
        assert segments[i] != 1, "bezier: not needed for the converter's output"
        kinds.append(segments[i])
        pts.append((segments[i + 1], segments[i + 2]))
        i += 3
    for k, kind in enumerate(kinds):
        (t0, v0), (t1, v1) = pts[k], pts[k + 1]
        if t1 > t:
            if kind == 2:
                return v0
            if kind == 3:
                return v1
            return v0 + (v1 - v0) * max(0.0, (t - t0) / (t1 - t0))
    return pts[-1][1]


def curve(segments, restricted=False):
    """A curve from a bare ``Segments`` list, read as the reader reads a motion's."""
    raw = {"Target": "Parameter", "Id": "p", "Segments": list(segments)}
    return l2._parse_segments(list(segments), "<segments>", "Curves[0]", restricted,
                              "Parameter", "p", raw)


def at(c, *times):
    return c.evaluate(np.array(times, dtype=float)).tolist()


# ---------------------------------------------------------------------------
# evaluation of each segment type, hand-computed


def test_linear_segment_interpolates_and_clamps_outside():
    c = curve([0.0, 0.0, 0, 2.0, 4.0])
    assert at(c, -1.0, 0.0, 0.5, 1.0, 2.0, 3.0) == [0.0, 0.0, 1.0, 2.0, 4.0, 4.0]


def test_stepped_segment_changes_at_its_end_point():
    c = curve([0.0, 1.0, 2, 1.0, 5.0, 0, 2.0, 7.0])
    # the start value holds until the end point; at the point's own time the next segment applies
    assert at(c, 0.0, 0.5, 0.999999, 1.0, 1.5, 2.0) == [1.0, 1.0, 1.0, 5.0, 6.0, 7.0]


def test_inverse_stepped_segment_shows_its_end_value():
    c = curve([0.0, 1.0, 3, 1.0, 5.0, 0, 2.0, 7.0])
    assert at(c, 0.0, 0.5, 0.999999, 1.0, 1.5) == [5.0, 5.0, 5.0, 5.0, 6.0]
    # before the first point the first segment applies: an inverse-stepped one shows its end value
    late = curve([1.0, 1.0, 3, 2.0, 5.0, 0, 3.0, 5.0])
    assert at(late, 0.0) == [5.0]


def test_zero_length_segment_is_an_instant_jump():
    c = curve([0.0, 0.0, 0, 1.0, 0.0, 0, 1.0, 1.0, 0, 2.0, 1.0])
    assert at(c, 0.999999, 1.0, 1.5) == [0.0, 1.0, 1.0]


def test_bezier_restricted_and_unrestricted_differ_where_handles_are_not_at_thirds():
    # handles at the start time: x(s) = s^3, so at t = 0.125 the SDK's Cardano solve gives s = 0.5
    segs = [0.0, 0.0, 1, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0]
    # y(s) = 3 s (1 - s)^2 + 3 s^2 (1 - s)
    assert at(curve(segs, restricted=False), 0.125) == pytest.approx([0.75], abs=1e-12)
    # restricted: s is the normalised time 0.125: 3*.125*.875^2 + 3*.125^2*.875
    assert at(curve(segs, restricted=True), 0.125) == pytest.approx([0.328125], abs=1e-12)


def test_bezier_with_handles_at_thirds_is_the_same_either_way():
    segs = [0.0, 0.0, 1, 1 / 3, 1.0, 2 / 3, 1.0, 1.0, 0.0]
    expect = [0.0, 0.5625, 0.75, 0.5625]  # y(s) at s = t
    for restricted in (False, True):
        assert at(curve(segs, restricted), 0.0, 0.25, 0.5, 0.75) == pytest.approx(expect, abs=1e-12)
    assert at(curve(segs), 1.0) == [0.0]


def test_unrestricted_bezier_solves_time_for_the_parameter():
    t0, t1, h1, h2 = 1.0, 3.0, 1.84, 2.16  # ease in-out handles 42 % into the segment
    c = curve([t0, 2.0, 1, h1, 2.0, h2, 8.0, t1, 8.0])
    for t in (1.3, 1.9, 2.0, 2.45, 2.8):
        lo, hi = 0.0, 1.0  # bisection of x(s) = t, independent of the package
        for _ in range(80):
            s = (lo + hi) / 2
            x = (1 - s) ** 3 * t0 + 3 * (1 - s) ** 2 * s * h1 + 3 * (1 - s) * s ** 2 * h2 + s ** 3 * t1
            lo, hi = (s, hi) if x < t else (lo, s)
        y = (1 - s) ** 3 * 2 + 3 * (1 - s) ** 2 * s * 2 + 3 * (1 - s) * s ** 2 * 8 + s ** 3 * 8
        assert at(c, t) == pytest.approx([y], abs=1e-9)
    restricted = curve([t0, 2.0, 1, h1, 2.0, h2, 8.0, t1, 8.0], restricted=True)
    assert abs(at(c, 1.3)[0] - at(restricted, 1.3)[0]) > 0.05  # measurably different


def test_counts_of_a_segments_array():
    assert l2.count_segments([0, 0, 0, 1, 1, 1, 1.3, 1, 1.6, 0, 2, 0, 2, 3, 0, 3, 4, 1]) == (4, 7)


# ---------------------------------------------------------------------------
# reading


def test_reader_tolerates_wrong_counts_and_notes_them(tmp_path):
    doc = kit.talking_motion(30)
    m = l2.read_motion3(kit.write(tmp_path / "a.motion3.json", doc))
    true = kit.count(kit.talking_motion(30, wrong_counts=False))
    assert [c.id for c in m.curves] == [c["Id"] for c in doc["Curves"]]
    assert (len(m.curves), sum(c.n_segments for c in m.curves),
            sum(c.n_points for c in m.curves)) == true[:3]
    meta = doc["Meta"]
    assert m.notes == (
        f"Meta.CurveCount is {meta['CurveCount']} but the file has {true[0]}; recounted "
        "(the converted file has exact counts)",
        f"Meta.TotalSegmentCount is {meta['TotalSegmentCount']} but the file has {true[1]}; "
        "recounted (the converted file has exact counts)",
        f"Meta.TotalPointCount is {meta['TotalPointCount']} but the file has {true[2]}; "
        "recounted (the converted file has exact counts)",
        f"Meta.UserDataCount is {meta['UserDataCount']} but the file has 2; recounted "
        "(the converted file has exact counts)",
        f"Meta.TotalUserDataSize is {meta['TotalUserDataSize']} but the file has {true[4]}; "
        "recounted (the converted file has exact counts)")
    exact = l2.read_motion3(kit.write(tmp_path / "b.motion3.json",
                                      kit.talking_motion(30, wrong_counts=False)))
    assert exact.notes == ()


def test_missing_counts_and_unknown_fields_are_notes_and_kept(tmp_path):
    doc = kit.talking_motion(30, wrong_counts=False)
    del doc["Meta"]["TotalPointCount"]
    doc["Meta"]["Author"] = "me"
    doc["Curves"][0]["Comment"] = "head"
    m = l2.read_motion3(kit.write(tmp_path / "a.motion3.json", doc))
    assert m.notes == ("Meta.Author is not a motion3.json field; kept as it is",
                       "Curves[0].Comment is not a curve field; kept as it is",
                       f"Meta.TotalPointCount is missing; counted {kit.count(doc)[2]}")
    out = l2.converted_document(m, None)
    assert out["Meta"]["Author"] == "me" and out["Meta"]["TotalPointCount"] == recount(out)[2]
    assert out["Curves"][1]["Comment"] == "head"


def test_the_motion_seen_by_the_sakuga_stage(tmp_path):
    name, rig, motion, plan = load_live2d_inputs(
        kit.write(tmp_path / "talk.motion3.json", kit.talking_motion(30)), flags())
    assert name == "talk" and motion.name == "talk" and rig.bones == ()
    assert motion.n_frames == 97  # floor(4.0 s * 24) + 1
    assert [c.target for c in motion.channels] == [
        Target("parameter", "ParamAngleX"), Target("part", "PartArmLB", "opacity"),
        Target("parameter", "ParamArmLA"), Target("parameter", "ParamMouthOpenY"),
        Target("parameter", "ParamEyeLOpen"), Target("parameter", "ParamEyeROpen")]
    arm = motion.channel(Target("parameter", "ParamArmLA"))
    assert arm.key_frames[:4] == (0.0, 12.0, 24.0, pytest.approx(28.8))
    assert arm.evaluate(np.array([6.0, 24.0, 28.0, 29.0])).tolist() == \
        pytest.approx([15.0, -20.0, -20.0, 10.0 + 15.0 * (29 / 24 - 1.2) / 0.3])
    params = {p.name: p for p in rig.parameters}
    assert (params["ParamMouthOpenY"].role, params["ParamMouthOpenY"].min,
            params["ParamMouthOpenY"].max, params["ParamMouthOpenY"].default) == \
        (Role.MOUTH_OPEN, 0.0, 1.0, 0.0)
    assert params["ParamEyeROpen"].role is Role.EYE_OPEN and params["ParamEyeROpen"].default == 1
    assert params["ParamAngleX"].role is None
    assert [k["frame"] for k in plan.summary()["keys"]] == [0, 12, 24, 29, 36, 48, 60, 72, 84, 96]


def test_n_frames_counts_the_frame_at_the_end():
    assert [l2.n_frames_of(d) for d in (4.0, 125 / 30, 1 / 24, 0.04)] == [97, 101, 2, 1]


# ---------------------------------------------------------------------------
# the converted files


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    out = {}
    for fps, restricted in VARIANTS:
        d = tmp_path_factory.mktemp(f"l2_{fps}_{int(restricted)}")
        src = kit.write(d / "talk.motion3.json", kit.talking_motion(fps, restricted))
        dst = d / "talk.sakuga.motion3.json"
        assert main(["live2d", "convert", src, "-o", dst, "--quiet"]) == 0
        name, rig, motion, plan = load_live2d_inputs(src, flags())
        out[fps, restricted] = SimpleNamespace(
            src=src, dst=dst, input=json.loads(src.read_text("utf-8")),
            output=json.loads(dst.read_text("utf-8")), converted=l2.read_motion3(dst),
            rig=rig, motion=motion, plan=plan, dir=d)
    return out


def channel_plan(plan, curve_id):
    return next(c for c in plan.channels if c.target.name == curve_id)


@pytest.mark.parametrize("variant", VARIANTS)
def test_converted_counts_are_exact(cases, variant):
    case = cases[variant]
    meta = case.output["Meta"]
    assert (meta["CurveCount"], meta["TotalSegmentCount"], meta["TotalPointCount"]) == \
        recount(case.output)
    assert meta["UserDataCount"] == len(case.output["UserData"]) == 2
    assert meta["TotalUserDataSize"] == len("voice:line1") + len("台詞2".encode("utf-8"))
    assert case.converted.notes == ()  # reading the output back finds nothing to recount


@pytest.mark.parametrize("variant", VARIANTS)
def test_curves_ordered_model_parameter_partopacity_and_metadata_kept(cases, variant):
    case = cases[variant]
    ins, outs = case.input, case.output
    assert [(c["Target"], c["Id"]) for c in outs["Curves"]] == [
        ("Model", "Opacity"), ("Parameter", "ParamAngleX"), ("Parameter", "ParamArmLA"),
        ("Parameter", "ParamMouthOpenY"), ("Parameter", "ParamEyeLOpen"),
        ("Parameter", "ParamEyeROpen"), ("PartOpacity", "PartArmLB")]
    assert list(outs) == list(ins) and outs["Version"] == 3
    counts = {"CurveCount", "TotalSegmentCount", "TotalPointCount", "UserDataCount",
              "TotalUserDataSize"}
    assert {k: v for k, v in outs["Meta"].items() if k not in counts} == \
        {k: v for k, v in ins["Meta"].items() if k not in counts}
    assert list(outs["Meta"]) == list(ins["Meta"])
    assert outs["Meta"]["Fps"] == variant[0] and outs["Meta"]["Duration"] == 4.0
    assert outs["UserData"] == ins["UserData"]
    by_id = {c["Id"]: c for c in outs["Curves"]}
    assert by_id["ParamAngleX"]["FadeInTime"] == 0.3 and by_id["PartArmLB"]["FadeOutTime"] == 0.5
    model_in = next(c for c in ins["Curves"] if c["Target"] == "Model")
    assert by_id["Opacity"] == model_in  # Model curves are copied unchanged


@pytest.mark.parametrize("variant", VARIANTS)
def test_written_curves_are_steps_at_frame_starts(cases, variant):
    for c in cases[variant].output["Curves"]:
        if c["Target"] == "Model":
            continue
        s = c["Segments"]
        assert s[0] == 0.0 and set(s[2::3]) == {2}, c["Id"]
        times = s[3::3]
        for t in times[:-1]:
            assert t == round(t * 24) / 24, (c["Id"], t)  # exactly i / 24
        assert times[-1] == 4.0
        assert all(a < b for a, b in zip(times, times[1:]))
        values = [s[1]] + s[4::3]
        assert all(a != b for a, b in zip(values[:-2], values[1:-1]))  # one point per change


@pytest.mark.parametrize("variant", VARIANTS)
def test_converted_file_evaluates_to_the_plan_at_every_frame(cases, variant):
    case = cases[variant]
    n = case.plan.n_frames
    i = np.arange(n, dtype=float)
    instants = {"frame start": i / 24, "frame centre": (i + 0.5) / 24,
                "just after the start": i / 24 + 1e-7, "just before the end": (i + 1) / 24 - 1e-7}
    out = {c.id: c for c in case.converted.curves}
    raw = {c["Id"]: c["Segments"] for c in case.output["Curves"]}
    for ch in case.plan.channels:
        c = out[ch.target.name]
        for what, t in instants.items():
            assert c.evaluate(t).tolist() == ch.values.tolist(), (ch.target.label, what)
            independent = [sdk_value(raw[ch.target.name], float(x)) for x in t]
            assert independent == ch.values.tolist(), (ch.target.label, what)
    # after the last frame the last value holds to the end of the motion
    for ch in case.plan.channels:
        assert out[ch.target.name].evaluate([4.0, 4.5]).tolist() == [ch.values[-1]] * 2


@pytest.mark.parametrize("variant", VARIANTS)
def test_body_curves_hold_koma_frames_and_meet_the_keys(cases, variant):
    case = cases[variant]
    plan, n, koma = case.plan, case.plan.n_frames, 3
    keys = list(plan.time_map.keys)
    expected_starts = set()
    for a, b in zip(keys, keys[1:]):
        length = b - a
        d = max(1, length // koma)
        holds = [length] if d == 1 else [koma + length - d * koma] + [koma] * (d - 1)
        f = a
        for h in holds:
            expected_starts.add(f)
            f += h
    expected_starts.add(keys[-1])
    assert set(np.flatnonzero(plan.time_map.starts).tolist()) == expected_starts
    centres = (np.arange(n) + 0.5) / 24
    out = {c.id: c for c in case.converted.curves}
    for cid in ("ParamAngleX", "ParamArmLA", "PartArmLB"):
        v = out[cid].evaluate(centres)
        changes = {0} | set((np.flatnonzero(v[1:] != v[:-1]) + 1).tolist())
        assert changes <= expected_starts, cid  # a body curve changes only where a drawing starts
        original = next(c for c in case.motion.channels if c.target.name == cid)
        for k in keys:  # a key shows the original pose of its frame
            assert v[k] == original.evaluate(float(k))[0], (cid, k)
        tau = plan.time_map.tau
        assert v.tolist() == original.evaluate(tau).tolist()


@pytest.mark.parametrize("variant", VARIANTS)
def test_mouth_has_three_shapes_on_threes_inside_speech_and_is_closed_outside(cases, variant):
    case = cases[variant]
    n = case.plan.n_frames
    mouth = next(c for c in case.converted.curves if c.id == "ParamMouthOpenY")
    v = mouth.evaluate((np.arange(n) + 0.5) / 24)
    low, mid, high = channel_plan(case.plan, "ParamMouthOpenY").levels
    smooth = case.motion.channel(Target("parameter", "ParamMouthOpenY")).evaluate(np.arange(n))
    assert (low, mid, high) == (0.0, smooth.max() / 2, smooth.max())  # M_min, M_mid, M_max
    ranges = dict(case.plan.mouth.speech)["ParamMouthOpenY"]
    assert len(ranges) == 2
    inside = np.zeros(n, dtype=bool)
    for (s, e), (a_s, b_s) in zip(ranges, kit.SPEECH_S):
        assert a_s * 24 <= s <= a_s * 24 + 2 and b_s * 24 - 2 <= e <= b_s * 24, (s, e)
        inside[s:e + 1] = True
    # (before the minimum hold: holds of 3 from each range's first frame, the last cut short,
    # closed outside the ranges) the mouth timing rules, phased with the body's drawings
    starts = np.flatnonzero(case.plan.time_map.starts)
    layout = mouth_holds(n, ranges, 3, body_starts=starts)
    check_layout(n, ranges, 3, layout, body=True)
    value = {low: Shape.CLOSED, mid: Shape.MID, high: Shape.OPEN}
    track = [value[x] for x in v.tolist()]
    check_minimum_hold(track, 3)
    check_shapes(layout, [track[h.first] for h in layout])
    assert all(h.first in set(starts.tolist()) for h in layout)
    assert set(v[inside].tolist()) == {low, mid, high}
    assert set(v[~inside].tolist()) <= {low, mid, high}


@pytest.mark.parametrize("variant", VARIANTS)
def test_eyes_blink_open_closed_mid_open_in_sync_fast_and_slow(cases, variant):
    case = cases[variant]
    n = case.plan.n_frames
    centres = (np.arange(n) + 0.5) / 24
    out = {c.id: c for c in case.converted.curves}
    left, right = out["ParamEyeLOpen"].evaluate(centres), out["ParamEyeROpen"].evaluate(centres)
    assert left.tolist() == right.tolist()
    low, mid, high = channel_plan(case.plan, "ParamEyeLOpen").levels
    blinks = case.plan.eyes.blinks
    assert [b.n_eye for b in blinks] == [1, 3]
    assert blinks[0].c_start < 30 < 60 < blinks[1].c_start  # the fast one at 1.0 s, then the slow
    for b in blinks:
        w = left[b.closing_start:b.end + 1].tolist()
        runs = [({high: "open", low: "closed", mid: "mid"}[val], len(list(g)))
                for val, g in itertools.groupby(w)]
        # snapped open while closing, closed, exactly n_eye frames of mid, open
        assert [name for name, _ in runs if name != "open"] == ["closed", "mid"]
        assert [name for name, _ in runs][-2:] in (["mid", "open"], ["closed", "mid"])
        assert dict(runs)["mid"] == b.n_eye
        assert left[b.end + 1] == high
    outside = np.ones(n, dtype=bool)
    for b in blinks:
        outside[b.closing_start:b.end + 1] = False
    assert set(left[outside].tolist()) == {high}
    assert case.plan.eyes.blink_channels == (("ParamEyeLOpen", "ParamEyeROpen"),) * 2


def test_round_trip_on_ones_changes_nothing(cases, tmp_path):
    for variant in ((30, False), (60, True)):
        case = cases[variant]
        again = tmp_path / f"again{variant[0]}.motion3.json"
        assert main(["live2d", "convert", case.dst, "-o", again, "--koma", "1", "--spacing",
                     "even", "--mouth", "none", "--quiet"]) == 0
        first, second = case.converted, l2.read_motion3(again)
        t = np.concatenate([np.arange(97) / 24, (np.arange(97) + 0.5) / 24])
        assert [c.id for c in second.curves] == [c.id for c in first.curves]
        for a, b in zip(first.curves, second.curves):
            assert b.evaluate(t).tolist() == a.evaluate(t).tolist(), a.id
        assert json.loads(again.read_text("utf-8"))["Curves"] == case.output["Curves"]


def test_round_trip_repaints_the_mouth_again_but_keeps_its_shapes(cases, tmp_path):
    case = cases[30, False]
    again = tmp_path / "again.motion3.json"
    assert main(["live2d", "convert", case.dst, "-o", again, "--koma", "1", "--spacing", "even",
                 "--quiet"]) == 0
    t = (np.arange(97) + 0.5) / 24
    first = {c.id: c.evaluate(t) for c in case.converted.curves}
    second = {c.id: c.evaluate(t) for c in l2.read_motion3(again).curves}
    for cid in first:
        if cid != "ParamMouthOpenY":
            assert second[cid].tolist() == first[cid].tolist(), cid
    speech = np.zeros(97, dtype=bool)
    for s, e in dict(case.plan.mouth.speech)["ParamMouthOpenY"]:
        # (before the minimum hold: exactly the ranges) the second repaint's phrase ends may
        # close up to two holds later on the grid (the first repaint's holds are its speech)
        speech[max(0, s - 1):e + 7] = True
    assert set(second["ParamMouthOpenY"].tolist()) <= set(first["ParamMouthOpenY"].tolist())
    assert set(second["ParamMouthOpenY"][~speech].tolist()) == {0.0}


def test_smooth_copies_every_curve_and_repairs_the_counts(cases, tmp_path):
    case = cases[30, False]
    out = tmp_path / "smooth.motion3.json"
    assert main(["live2d", "convert", case.src, "-o", out, "--smooth", "--quiet"]) == 0
    doc = json.loads(out.read_text("utf-8"))
    by_id = {c["Id"]: c for c in case.input["Curves"]}
    assert [c["Id"] for c in doc["Curves"]] == [c["Id"] for c in case.output["Curves"]]
    for c in doc["Curves"]:
        assert c == by_id[c["Id"]]
    assert (doc["Meta"]["CurveCount"], doc["Meta"]["TotalSegmentCount"],
            doc["Meta"]["TotalPointCount"]) == recount(doc)


def test_cubism2_ids_and_role_flags(tmp_path):
    doc = kit.talking_motion(30)
    rename = {"ParamMouthOpenY": "PARAM_MOUTH_OPEN_Y", "ParamEyeLOpen": "PARAM_EYE_L_OPEN",
              "ParamEyeROpen": "PARAM_EYE_R_OPEN"}
    for c in doc["Curves"]:
        c["Id"] = rename.get(c["Id"], c["Id"])
    src = kit.write(tmp_path / "c2.motion3.json", doc)
    _, rig, _, plan = load_live2d_inputs(src, flags())
    assert rig.role_ids(Role.MOUTH_OPEN) == ("PARAM_MOUTH_OPEN_Y",)
    assert rig.role_ids(Role.EYE_OPEN) == ("PARAM_EYE_L_OPEN", "PARAM_EYE_R_OPEN")
    assert [b.n_eye for b in plan.eyes.blinks] == [1, 3]
    _, rig, _, plan = load_live2d_inputs(src, flags(eyes="PARAM_EYE_L_OPEN", mouth="none"))
    assert rig.role_ids(Role.EYE_OPEN) == ("PARAM_EYE_L_OPEN",) and \
        rig.role_ids(Role.MOUTH_OPEN) == ()
    roles = {c.target.name: c.role for c in plan.channels}
    assert roles["PARAM_EYE_R_OPEN"] == "body" and roles["PARAM_MOUTH_OPEN_Y"] == "body"
    with pytest.raises(SakugaError) as exc:
        load_live2d_inputs(src, flags(mouth="PARAM_MOUTH_OPEN"))
    assert str(exc.value) == (
        f"--mouth: 'PARAM_MOUTH_OPEN' is not a Parameter curve of {src} (parameters: ParamAngleX, "
        "ParamArmLA, PARAM_MOUTH_OPEN_Y, PARAM_EYE_L_OPEN, PARAM_EYE_R_OPEN); did you mean "
        "'PARAM_MOUTH_OPEN_Y'?")
    with pytest.raises(SakugaError, match="both name 'ParamAngleX'"):
        load_live2d_inputs(src, flags(mouth="ParamAngleX", eyes="ParamAngleX"))


def test_plan_command_prints_json_and_csv(cases, capsys, tmp_path):
    case = cases[30, False]
    assert main(["live2d", "plan", case.src, "--koma", "2"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["schema"] == "sakuga_render.plan" and len(doc["frames"]) == 97
    assert doc["settings"]["koma"] == 2
    assert set(doc["frames"][0]) >= {"ParamMouthOpenY", "ParamEyeLOpen", "ParamEyeROpen"}
    assert "warning:" in captured.err and "Meta.CurveCount" in captured.err
    out = tmp_path / "p.csv"
    assert main(["live2d", "plan", case.src, "--format", "csv", "-o", out]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == 98 and "ParamEyeLOpen:shape" in lines[0]


def test_convert_reports_warnings_and_a_summary(cases, capsys, tmp_path):
    case = cases[60, True]
    assert main(["live2d", "convert", case.src, "-o", tmp_path]) == 0  # a folder: NAME.sakuga...
    captured = capsys.readouterr()
    assert (tmp_path / "talk.sakuga.motion3.json").read_bytes() == case.dst.read_bytes()
    assert captured.err.count("sakuga-render: warning: ") == 5
    assert captured.out.startswith(f"wrote {tmp_path / 'talk.sakuga.motion3.json'}: ")
    assert "mouth ParamMouthOpenY, eyes ParamEyeLOpen, ParamEyeROpen (2 blinks)" in captured.out


def test_graphs_accept_a_motion3_alone(cases, tmp_path):
    graphs = pytest.importorskip("sakuga_render.review.graphs")
    case = cases[30, False]
    paths = graphs.write_graphs(case.plan, case.motion, tmp_path, rig=case.rig, name="talk")
    assert {p.name for p in paths} >= {"talk_mouth.png", "talk_eyes.png"}


# ---------------------------------------------------------------------------
# bad input: one line, nothing written


BAD = [
    ("malformed", lambda text: text.replace('"Curves": [', '"Curves": [,', 1),
     r"invalid JSON at line \d+, column \d+: .*; fix the syntax there"),
    ("missing segments", lambda text: text.replace('"Segments"', '"Segmets"', 1),
     "Curves[0]: missing field 'Segments' (an array); 'Segmets' looks like a typo of it: "
     "rename it to 'Segments'"),
    ("bad type", None,
     "Curves[0].Segments[2] is 7, expected a segment type: 0 linear, 1 bezier, 2 stepped or "
     "3 inverse stepped (each segment is its type followed by its points)"),
    ("nan", None,
     "Curves[2].Segments[4] is NaN, expected a finite number (a time in seconds, a value or a "
     "segment type 0-3)"),
    ("truncated", None,
     "Curves[1].Segments ends inside the bezier segment at [2]: it needs 6 numbers after the "
     "type, found 3; complete the segment or remove it"),
    ("time goes back", None,
     "Curves[2].Segments[6] time 1.5 is before the previous point's 2; point times must not "
     "decrease"),
    ("bad target", None,
     "Curves[0].Target is 'Paramter', expected one of Model, Parameter, PartOpacity; did you "
     "mean 'Parameter'?"),
]


def bad_text(kind):
    doc = kit.talking_motion(30)
    text = json.dumps(doc, indent="\t", ensure_ascii=False)
    if kind == "bad type":
        doc["Curves"][0]["Segments"][2] = 7
    elif kind == "nan":
        doc["Curves"][2]["Segments"][4] = float("nan")
    elif kind == "truncated":
        doc["Curves"][1]["Segments"] = doc["Curves"][1]["Segments"][:6]
    elif kind == "time goes back":
        doc["Curves"][2]["Segments"][6] = 1.5
    elif kind == "bad target":
        doc["Curves"][0]["Target"] = "Paramter"
    else:
        return next(fix for k, fix, _ in BAD if k == kind)(text)
    return json.dumps(doc, indent="\t", ensure_ascii=False)  # NaN is written as the token NaN


@pytest.mark.parametrize("kind", [k for k, _, _ in BAD])
def test_bad_input_is_one_line_and_writes_nothing(kind, tmp_path, capsys):
    src = tmp_path / "bad.motion3.json"
    src.write_text(bad_text(kind), encoding="utf-8")
    out = tmp_path / "out.motion3.json"
    assert main(["live2d", "convert", src, "-o", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"sakuga-render: error: {src}: ")
    message = err[len(f"sakuga-render: error: {src}: "):].rstrip("\n")
    pattern = next(p for k, _, p in BAD if k == kind)
    if kind == "malformed":
        assert re.fullmatch(pattern, message), message
    else:
        assert message == pattern
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.motion3.json"]
    # an existing output is left as it was
    out.write_text("old")
    assert main(["live2d", "convert", src, "-o", out, "--quiet"]) == 2
    assert out.read_text() == "old"
    capsys.readouterr()


def test_bad_values_and_settings_are_one_line_errors(tmp_path):
    doc = kit.talking_motion(30)
    doc["Meta"]["Duration"] = 0
    with pytest.raises(SchemaError) as exc:
        l2.read_motion3(kit.write(tmp_path / "a.motion3.json", doc))
    assert str(exc.value).endswith("Meta.Duration is 0, expected the motion's length in seconds "
                                   "(> 0)")
    doc = kit.talking_motion(30)
    doc["Version"] = 2
    with pytest.raises(SchemaError, match="Version is 2; this reads Cubism motion3.json files"):
        l2.read_motion3(kit.write(tmp_path / "b.motion3.json", doc))
    doc = kit.talking_motion(30)
    doc["Curves"].append(dict(doc["Curves"][0]))
    with pytest.raises(SchemaError, match=r"Curves\[7\] is a second Parameter curve for "
                       r"'ParamAngleX' \(the first is Curves\[0\]\); keep one of them"):
        l2.read_motion3(kit.write(tmp_path / "c.motion3.json", doc))
    doc["Curves"][-1]["Id"] = "ParamAngleY"
    doc["Curves"][-1]["Segments"] = [0, 1]
    with pytest.raises(SchemaError, match=r"Segments holds only the first point"):
        l2.read_motion3(kit.write(tmp_path / "d.motion3.json", doc))


def test_missing_output_folder_and_bad_flags_write_nothing(cases, tmp_path, capsys):
    case = cases[30, False]
    # -o in a folder that does not exist yet: created (as -o DIR/ is)
    assert main(["live2d", "convert", case.src, "-o", tmp_path / "new" / "x.motion3.json"]) == 0
    assert (tmp_path / "new" / "x.motion3.json").is_file()
    assert main(["live2d", "convert", case.src, "-o", f"{tmp_path / 'dir'}/", "--quiet"]) == 0
    assert (tmp_path / "dir" / "talk.sakuga.motion3.json").is_file()
    capsys.readouterr()
    out = tmp_path / "no" / "x.motion3.json"
    for bad in (["--koma", "0"], ["--tame", "1"], ["--keys", "0,500"], ["--eyes", "ParamEye"]):
        assert main(["live2d", "convert", case.src, "-o", out, *bad]) == 2, bad
        assert capsys.readouterr().err.count("\n") == 1
    assert not out.parent.exists()  # bad input: not even the folder


# ---------------------------------------------------------------------------
# the stepped writer on any plan


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.25, 1.0, -3.5]), min_size=1, max_size=60),
       st.floats(0.0, 0.99))
def test_stepped_segments_show_each_frame_value_over_the_whole_frame(values, extra):
    v = np.array(values)
    duration = (len(v) - 1 + extra) / 24
    if duration <= 0:
        duration = 1 / 48
    segs = l2.stepped_segments(v, duration)
    c = curve(segs)
    i = np.arange(len(v), dtype=float)
    for t in (i / 24, (i + 0.5) / 24, (i + 1) / 24 - 1e-9):
        assert c.evaluate(t).tolist() == v.tolist()
    assert segs[-2] == max(duration, segs[-2]) and math.isfinite(segs[-1])
    assert l2.count_segments(segs)[0] == (len(segs) - 2) // 3


# ---------------------------------------------------------------------------
# real motions (issue 13): the invariants an animator checks, on one synthetic motion per
# failure class seen on the Cubism sample motions


def plan_of(tmp_path, doc, name="m", **kw):
    path = kit.write(tmp_path / f"{name}.motion3.json", doc)
    _, rig, motion, plan = load_live2d_inputs(path, flags(**kw))
    return motion, plan


def eye_windows(plan):
    """Each blink's window from the last open frame before it to the first open frame after."""
    n = plan.n_frames
    return [(b, max(b.closing_start - 1, 0), min(b.open_frame, n - 1)) for b in plan.eyes.blinks]


def assert_eye_invariants(motion, plan):
    n = plan.n_frames
    frames = np.arange(n, dtype=np.float64)
    eyes = [c for c in plan.channels if c.role == "eye"]
    assert eyes
    for c in eyes:
        original = motion.channel(c.target).evaluate(frames)
        inside = np.zeros(n, dtype=bool)
        for b, first, last in eye_windows(plan):
            inside[first:last + 1] = True
            window = c.values[first:last + 1]
            # only open, closed and mid from the last open frame to the first open one
            assert len(set(window.tolist())) <= 3, (c.target.name, first, last, window)
            assert c.values[first] == original[first] or b.closing_start == 0
            # the reopened eye returns to its pre-blink level, never wider
            reopened = c.values[b.mid_end + 1:last + 1]
            if b.closing_start > 0 and reopened.size:
                assert np.all(reopened == original[b.closing_start - 1]), (first, reopened)
        # outside blinks the converted eye is never more closed than the original
        assert np.all(c.values[~inside] >= original[~inside] - 1e-12), c.target.name


def test_wide_eyed_peak_between_two_blinks_keeps_the_eye_open(tmp_path):
    motion, plan = plan_of(tmp_path, kit.wide_eyed_motion())
    assert len(plan.eyes.blinks) == 2  # not merged into one 2.4 s "blink"
    first, second = plan.eyes.blinks
    assert first.c_start <= 24 and second.c_start >= 72
    left = next(c for c in plan.channels if c.target.name == "ParamEyeLOpen")
    # between the blinks the eye is open: the resting 1.0 and the wide-eyed 1.2
    between = left.values[first.open_frame:second.closing_start - 1]
    assert between.min() >= 1.0 and between.max() == 1.2
    assert_eye_invariants(motion, plan)


def test_reopened_eye_returns_to_its_pre_blink_level(tmp_path):
    motion, plan = plan_of(tmp_path, kit.reopen_wider_motion())
    assert len(plan.eyes.blinks) == 2
    left = next(c for c in plan.channels if c.target.name == "ParamEyeLOpen")
    opens = [left.values[b.mid_end + 1] for b in plan.eyes.blinks]
    assert opens == [0.9, 1.2]  # the level before each blink, not the motion's maximum
    assert_eye_invariants(motion, plan)


@pytest.mark.parametrize("offset", range(6))
@pytest.mark.parametrize("koma", [2, 3])
def test_blink_at_a_body_drawing_boundary_shows_three_values(tmp_path, offset, koma):
    motion, plan = plan_of(tmp_path, kit.blink_at_boundary_motion(offset), koma=koma)
    (b,) = plan.eyes.blinks
    left = next(c for c in plan.channels if c.target.name == "ParamEyeLOpen")
    _, first, last = eye_windows(plan)[0]
    # no 0.975 / 0.952 next to the three drawings: the last open frame shows the open drawing
    assert set(left.values[first:last + 1].tolist()) <= {left.values[first], 0.0,
                                                         left.values[first] / 2}
    assert left.shapes[first] is Shape.OPEN and left.shapes[last] is Shape.OPEN
    assert_eye_invariants(motion, plan)


@pytest.mark.parametrize("kind", ["constant", "ah"])
def test_held_mouth_is_not_speech(tmp_path, kind):
    motion, plan = plan_of(tmp_path, kit.held_mouth_motion(kind))
    mouth = next(c for c in plan.channels if c.role == "mouth")
    assert dict(plan.mouth.speech)["ParamMouthOpenY"] == ()
    original = motion.channel(mouth.target).evaluate(plan.time_map.tau)
    # the held mouth keeps the original, on the body's holds: no flapping
    assert mouth.values.tolist() == original.tolist()
    rules = plan.summary()["speech_rules"]["ParamMouthOpenY"]
    assert rules and all(r["rule"].startswith("held: ") for r in rules)
    if kind == "constant":
        assert set(mouth.values.tolist()) == {1.0}


def test_talking_mouth_rule_is_reported(cases):
    rules = cases[30, False].plan.summary()["speech_rules"]["ParamMouthOpenY"]
    speech = [r for r in rules if r["rule"].startswith("moves: the mouth turns")]
    assert [r["range"] for r in speech] == [list(r) for r in
                                           dict(cases[30, False].plan.mouth.speech)["ParamMouthOpenY"]]


@pytest.mark.parametrize("koma", [2, 3, 4])
def test_curves_keyed_a_frame_apart_are_merged_into_one_key(tmp_path, koma):
    motion, plan = plan_of(tmp_path, kit.hand_keyed_motion(), koma=koma)
    tm = plan.time_map
    assert plan.key_source == "keyframes"
    # on n's no hold is shorter than n except the shot's last frame
    holds = tm.holds
    assert np.all(holds[:-1] >= koma) and holds[-1] == 1
    assert int(np.count_nonzero(holds < koma)) <= 1
    keys = plan.summary()["keys"]
    points = {k["frame"]: k["points"] for k in keys}
    # 34/35, 45/46, 54/55 and 80/81 each became one key that lists both point times
    for a in (34, 45, 54, 80):
        (frame,) = [f for f in points if a <= f <= a + 1]
        assert points[frame] == [float(a), float(a + 1)], (a, points)
    # every key still shows the original pose of its frame
    for c in plan.channels:
        if c.role == "body":
            original = motion.channel(c.target).evaluate(np.array(tm.keys, dtype=np.float64))
            assert c.values[list(tm.keys)].tolist() == original.tolist()


def test_keys_already_a_koma_apart_are_unchanged(cases):
    # the talking motion's keys (5 frames apart at the closest) stay the union of its points
    summary = cases[30, False].plan.summary()
    assert [k["frame"] for k in summary["keys"]] == [0, 12, 24, 29, 36, 48, 60, 72, 84, 96]
    assert next(k for k in summary["keys"] if k["frame"] == 29)["points"] == [28.8]


def test_explicit_keys_are_not_merged(tmp_path):
    _, plan = plan_of(tmp_path, kit.hand_keyed_motion(), keys="0,34,35,96")
    assert plan.time_map.keys == (0, 34, 35, 96)


def test_model_lip_sync_and_eye_blink_groups_give_the_ids(tmp_path, capsys):
    src = kit.write(tmp_path / "vowel.motion3.json", kit.lip_sync_motion())
    model = tmp_path / "Mao.model3.json"
    model.write_text(json.dumps(kit.model3()), encoding="utf-8")
    out = tmp_path / "out.motion3.json"
    assert main(["live2d", "convert", src, "-o", out, "--model", model]) == 0
    said = capsys.readouterr().out
    assert "mouth ParamA, eyes ParamEyeLOpen, ParamEyeROpen (1 blinks)" in said
    assert "mouth ids from LipSync of Mao.model3.json, eye ids from EyeBlink of Mao.model3.json" \
        in said
    curves = {c.id: c for c in l2.read_motion3(out).curves}
    t = (np.arange(97) + 0.5) / 24
    vowel = curves["ParamA"].evaluate(t)
    assert len(set(vowel.tolist())) == 3  # closed / mid / open
    assert set(curves["ParamMouthOpenY"].evaluate(t).tolist()) == {0.3}  # a body parameter now
    # without the model ParamA is a body parameter and ParamMouthOpenY the (held) mouth
    _, plan = plan_of(tmp_path, kit.lip_sync_motion(), name="again")
    assert [c.target.name for c in plan.channels if c.role == "mouth"] == ["ParamMouthOpenY"]
    # --mouth still overrides the model; an empty LipSync group means no mouth repaint
    _, plan = plan_of(tmp_path, kit.lip_sync_motion(), name="flag", model=model,
                      mouth="ParamMouthOpenY")
    assert [c.target.name for c in plan.channels if c.role == "mouth"] == ["ParamMouthOpenY"]
    model.write_text(json.dumps(kit.model3(lip_sync=(), eye_blink=())), encoding="utf-8")
    _, plan = plan_of(tmp_path, kit.lip_sync_motion(), name="none", model=model)
    assert [c.role for c in plan.channels] == ["body"] * 6


@pytest.mark.parametrize("content, message", [
    ("{", r"invalid JSON at line 1"),
    ('{"Groups": {}}', r"Groups is \{\}, expected an array"),
    ('{"Groups": [{"Ids": []}]}', r"Groups\[0\]: missing field 'Name'"),
    ('{"Groups": [{"Name": "LipSync", "Ids": [3]}]}', r"Groups\[0\].Ids\[0\] is 3, expected a string"),
])
def test_bad_model_is_one_line_and_writes_nothing(tmp_path, capsys, content, message):
    src = kit.write(tmp_path / "m.motion3.json", kit.lip_sync_motion())
    model = tmp_path / "bad.model3.json"
    model.write_text(content, encoding="utf-8")
    out = tmp_path / "out.motion3.json"
    assert main(["live2d", "convert", src, "-o", out, "--model", model]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(model) in err
    assert re.search(message, err), err
    assert not out.exists()


def test_fades_are_reported_and_can_be_set(tmp_path, capsys):
    src = kit.write(tmp_path / "m.motion3.json", kit.hand_keyed_motion())
    out = tmp_path / "out.motion3.json"
    assert main(["live2d", "convert", src, "-o", out]) == 0
    said = capsys.readouterr().out
    assert "fades in 1 s (none in the file: the runtime's default)" in said
    assert "FadeInTime" not in json.loads(out.read_text("utf-8"))["Meta"]
    assert main(["live2d", "convert", src, "-o", out, "--fade-in", "0", "--fade-out", "0.25"]) == 0
    assert "fades in 0 s, out 0.25 s" in capsys.readouterr().out
    doc = json.loads(out.read_text("utf-8"))
    assert (doc["Meta"]["FadeInTime"], doc["Meta"]["FadeOutTime"]) == (0.0, 0.25)
    out.unlink()
    for bad in ("-1", "nan", "soon"):
        assert main(["live2d", "convert", src, "-o", out, "--fade-in", bad]) == 2
        assert "--fade-in" in capsys.readouterr().err
        assert not out.exists()


def test_fade_rule_is_one_rule_for_flags_and_calls(tmp_path):
    """`checks.FADE` refuses a negative fade from the API as from the flag."""
    from sakuga_render.errors import SettingsError
    from sakuga_render.io.live2d import converted_document

    src = kit.write(tmp_path / "m.motion3.json", kit.hand_keyed_motion())
    name, rig, motion, plan = load_live2d_inputs(src, flags())
    with pytest.raises(SettingsError, match=r"fade must be a finite number of seconds >= 0 "
                                            r"\(got -0.5\); 0 means no fade"):
        converted_document(motion.doc, plan, fade_out=-0.5)
