"""Face acting on koma (issue 27): gaze darts, blinks on darts and head turns, brow snaps.

The rules are docs/timing-model.md, "Gaze and brows"; each test below is named there.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import live2d_kit as kit
from rigkit import cli, mini_character, rig_doc, write_json, write_rig
from sakuga_render.api import open_shot
from sakuga_render.errors import SakugaError
from sakuga_render.face.darts import CUSHION_AT, dart_track, find_moves
from sakuga_render.io import live2d as l2
from sakuga_render.rig import Role, load_rig

KOMA = 3


def holds(v):
    """(first, last) of the runs of equal values."""
    v = np.asarray(v)
    cut = np.flatnonzero(v[1:] != v[:-1]) + 1
    starts = np.concatenate(([0], cut))
    return list(zip(starts.tolist(), (np.concatenate((cut, [len(v)])) - 1).tolist()))


def changes_in(v, first, last):
    """New drawings of ``v`` on frames first..last."""
    v = np.asarray(v)
    return int(np.count_nonzero(v[first:last + 1] != v[first - 1:last]))


def eased(n, moves, start=0.0):
    """A curve holding ``start`` that eases (smoothstep) to each ``(first, last, value)``."""
    v = np.full(n, float(start))
    for a, b, value in moves:
        u = np.clip((np.arange(n) - a) / (b - a), 0.0, 1.0)
        s = u * u * (3 - 2 * u)
        v = np.where(np.arange(n) >= a, v[a] + (value - v[a]) * s, v)
    return v


# ---------------------------------------------------------------------------
# darts


def test_a_quick_move_is_a_dart_with_its_cushion():
    v = eased(40, [(10, 16, 1.0)])[None, :]
    out, changes = dart_track(v, find_moves(v, 0.02), KOMA, 12, True)
    assert [(c.frame, c.kind) for c in changes] == [(11, "cushion"), (14, "dart")]
    assert out[0, 11] == pytest.approx(CUSHION_AT) and out[0, 14] == 1.0
    assert changes_in(out[0], 1, 39) == 2
    assert all(b - a + 1 >= KOMA for a, b in holds(out[0])[:-1])


def test_without_the_cushion_a_dart_is_one_drawing():
    v = eased(40, [(10, 16, 1.0)])[None, :]
    out, changes = dart_track(v, find_moves(v, 0.02), KOMA, 12, False)
    assert [(c.frame, c.kind) for c in changes] == [(11, "dart")]
    assert out[0, :11].tolist() == [0.0] * 11 and out[0, 11:].tolist() == [1.0] * 29


def test_a_slow_move_goes_on_the_koma():
    v = eased(60, [(10, 40, 1.0)])[None, :]
    out, changes = dart_track(v, find_moves(v, 0.02), KOMA, 12, True)
    frames = [c.frame for c in changes]
    assert frames == list(range(11, 41, KOMA))
    assert changes[-1].kind == "pose" and out[0, -1] == 1.0
    assert {c.kind for c in changes[:-1]} == {"step"}


def test_a_move_straight_on_from_another_has_no_cushion():
    # out to 1 and straight back to 0: two moves (a turn), the second without a hold before it
    v = eased(50, [(10, 16, 1.0), (16, 22, 0.0)])[None, :]
    moves = find_moves(v, 0.02)
    assert [(m.first, m.last) for m in moves] == [(10, 16), (16, 22)]
    out, changes = dart_track(v, moves, KOMA, 12, True)
    assert [(c.kind, c.move) for c in changes] == [("cushion", 0), ("dart", 0), ("dart", 1)]


@settings(max_examples=120, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 14), st.integers(1, 20), st.floats(-1, 1)),
                min_size=1, max_size=6), st.integers(1, 4), st.booleans())
def test_every_hold_lasts_the_koma_and_quick_moves_are_darts(steps, koma, cushion):
    moves, t = [], 2
    for hold, length, value in steps:
        moves.append((t, t + length, value))
        t += length + hold
    n = t + 2
    v = eased(n, moves)[None, :]
    found = find_moves(v, 0.02)
    out, changes = dart_track(v, found, koma, 12, cushion)
    # every drawing is held the koma, but the one the shot's end cuts
    assert all(b - a + 1 >= koma for a, b in holds(out[0])[1:-1])
    # each quick move shows at most two new drawings (the pose and its cushion)
    per_move = {}
    for c in changes:
        per_move[c.move] = per_move.get(c.move, 0) + 1
    assert all(per_move.get(j, 0) <= 2 for j, m in enumerate(found) if m.frames <= 12)
    # a move's last drawing is its pose
    for j, m in enumerate(found):
        mine = [c for c in changes if c.move == j]
        if mine and (j + 1 == len(found) or not any(c.move > j for c in changes)):
            assert out[0, mine[-1].frame] == pytest.approx(v[0, m.last])


# ---------------------------------------------------------------------------
# Live2D gaze and brows


FPS = 30.0


def eye_ball_doc(extra=None, brow=True, duration=4.0, look=0.8):
    """Eyes looking right (to ``look``) in 0.25 s at 1 s, back at 2.5 s; brows up at 1 s; the
    body moves."""
    x = kit.flatten((0.0, 0.0), [
        (0, (1.0, 0.0)), kit.ease_bezier((1.0, 0.0), (1.25, look), 0.3),
        (0, (2.5, look)), kit.ease_bezier((2.5, look), (2.75, 0.0), 0.3), (0, (4.0, 0.0))])
    arm = kit.body_curves(duration)["ParamArmLA"]  # the body moves; the head does not turn
    curves = {"ParamArmLA": arm, "ParamEyeBallX": x,
              "ParamEyeLOpen": kit.linear([(0.0, 1.0), (4.0, 1.0)]),
              "ParamEyeROpen": kit.linear([(0.0, 1.0), (4.0, 1.0)])}
    if brow:
        curves["ParamBrowLY"] = kit.flatten((0.0, 0.0), [
            (0, (1.0, 0.0)), kit.ease_bezier((1.0, 0.0), (1.3, 0.7), 0.3), (0, (4.0, 0.7))])
    curves.update(extra or {})
    return kit.document(curves, duration=duration, fps=FPS)


def open_l2(tmp_path, doc, name="look.motion3.json", **over):
    return open_shot(kit.write(tmp_path / name, doc), **over)


def test_live2d_eye_balls_and_brows_are_gaze_and_brow_parameters(tmp_path):
    shot = open_l2(tmp_path, eye_ball_doc())
    roles = {p.name: p.role for p in shot.rig.parameters}
    assert roles["ParamEyeBallX"] is Role.GAZE and roles["ParamBrowLY"] is Role.BROW
    assert roles["ParamArmLA"] is None
    gx = shot.rig.parameters[[p.name for p in shot.rig.parameters].index("ParamEyeBallX")]
    assert (gx.min, gx.max, gx.default) == (-1.0, 1.0, 0.0)
    assert shot.plan.gaze.channels == ("ParamEyeBallX",)
    assert shot.plan.brows.channels == ("ParamBrowLY",)


def test_the_live2d_conversion_writes_darted_eye_and_brow_curves(tmp_path):
    shot = open_l2(tmp_path, eye_ball_doc())
    doc = l2.converted_document(shot.motion.doc, shot.plan)
    curve = next(c for c in doc["Curves"] if c["Id"] == "ParamEyeBallX")
    segs = curve["Segments"]
    # stepped segments only: (type 2, time, value) after the first point
    assert set(segs[2::3]) == {2}
    values = [segs[1]] + segs[4::3]
    # look right: a cushion and the pose; look back: the same; no slide
    assert values == pytest.approx([0.0, 0.6, 0.8, 0.2, 0.0, 0.0])
    plan = {c.target.name: c.values for c in shot.plan.channels}
    n = shot.plan.n_frames
    for name, (a, b) in (("ParamEyeBallX", (24, 30)), ("ParamEyeBallX", (60, 66)),
                         ("ParamBrowLY", (24, 31))):
        assert changes_in(plan[name], a + 1, b + KOMA) <= 2, name
        assert all(e - s + 1 >= KOMA for s, e in holds(plan[name])[1:-1]), name
    # today's body timing would slide them through the body's inbetweens
    smooth = open_l2(tmp_path, eye_ball_doc(), smooth=True)
    assert changes_in({c.target.name: c.values for c in smooth.plan.channels}["ParamEyeBallX"],
                      25, 33) > 2
    assert n == 97


def test_a_wide_dart_gets_a_blink(tmp_path):
    shot = open_l2(tmp_path, eye_ball_doc(look=1.0))  # half the range -1..1: gaze.blink
    assert [why for _, why in shot.plan.gaze.blinks] == ["dart", "dart"]
    changes = shot.plan.gaze.changes[0]
    assert [c.kind for c in changes] == ["blink", "blink"]  # one drawing each, no cushion
    assert [c.frame for c in changes] == [b.c_start for b, _ in shot.plan.gaze.blinks]
    # the eyes close on the dart frame and open on the new look
    eye = {c.target.name: c for c in shot.plan.channels}["ParamEyeLOpen"]
    for b, _ in shot.plan.gaze.blinks:
        assert eye.shapes[b.c_start].value == "closed"
        assert eye.values[b.end + 1] == 1.0
    assert shot.plan.eyes.reasons == ("dart", "dart")
    assert [b["reason"] for b in shot.plan.summary()["blinks"]] == ["dart", "dart"]
    # a narrower dart (0.4 of the range) gets none, and keeps its cushion
    narrow = open_l2(tmp_path, eye_ball_doc(look=0.8), name="narrow.motion3.json")
    assert narrow.plan.gaze.blinks == () and narrow.plan.eyes.blinks == ()
    assert [c.kind for c in narrow.plan.gaze.changes[0]] == ["cushion", "dart"] * 2


def test_a_blink_near_the_dart_is_its_blink(tmp_path):
    blink = kit.linear([(0.0, 1.0)] + kit.blink_points(0.95) + [(4.0, 1.0)])
    doc = eye_ball_doc({"ParamEyeLOpen": blink, "ParamEyeROpen": blink}, look=1.0)
    shot = open_l2(tmp_path, doc)
    # the motion's own blink at 0.95 s is near the dart at 1 s: no second blink there
    assert [why for _, why in shot.plan.gaze.blinks] == ["dart"]
    assert shot.plan.eyes.reasons == ("motion", "dart")
    assert len(shot.plan.eyes.blinks) == 2


def test_a_head_turn_gets_a_blink(tmp_path):
    turn = kit.flatten((0.0, 0.0), [(0, (0.5, 0.0)), kit.ease_bezier((0.5, 0.0), (0.8, 28.0), 0.3),
                                    (0, (4.0, 28.0))])
    doc = eye_ball_doc({"ParamAngleX": turn}, brow=False, look=0.3)
    shot = open_l2(tmp_path, doc)
    turns = [b for b, why in shot.plan.gaze.blinks if why == "turn"]
    assert len(turns) == 1
    (b,) = turns
    head = {c.target.name: c.values for c in shot.plan.channels}["ParamAngleX"]
    # the eyes shut on the first frame the head's drawing changes
    first_change = int(np.flatnonzero(head[1:] != head[:-1])[0]) + 1
    assert b.c_start == first_change
    # a smaller turn than gaze.turn degrees gets none
    small = kit.flatten((0.0, 0.0), [(0, (0.5, 0.0)),
                                     kit.ease_bezier((0.5, 0.0), (0.8, 10.0), 0.3),
                                     (0, (4.0, 10.0))])
    shot = open_l2(tmp_path, eye_ball_doc({"ParamAngleX": small}, brow=False), name="s.motion3.json")
    assert [why for _, why in shot.plan.gaze.blinks if why == "turn"] == []


def test_brows_lead_the_mouth(tmp_path):
    mouth = kit.linear([(0.0, 0.0), (1.0, 0.0), (1.1, 1.0), (1.2, 0.2), (1.3, 0.9), (1.4, 0.1),
                        (1.5, 0.8), (1.6, 0.0), (4.0, 0.0)])
    doc = eye_ball_doc({"ParamMouthOpenY": mouth})
    shot = open_l2(tmp_path, doc)
    mouth_v = {c.target.name: c for c in shot.plan.channels}["ParamMouthOpenY"]
    onset = int(np.flatnonzero(mouth_v.values > mouth_v.levels[0])[0])
    first_brow = shot.plan.brows.changes[0][0].frame
    assert first_brow == onset - shot.settings.brows.lead


# ---------------------------------------------------------------------------
# settings and bad input


def test_gaze_looks_from_the_shot_are_darts(tmp_path):
    rig, motion, shot = mini_character(tmp_path, n_frames=48)
    doc = json.loads(rig.read_text())
    doc["parameters"].append({"name": "look", "min": -1, "max": 1, "default": 0, "role": "gaze"})
    doc["parts"][2]["deform"] = {"parameter": "look", "keys": [{"at": -1, "x": -2},
                                                               {"at": 1, "x": 2}]}
    rig.write_text(json.dumps(doc))
    sdoc = json.loads(shot.read_text())
    sdoc["sakuga"]["gaze"] = {"looks": {"look": [[10, 1.0], [30, -1.0]]}, "cushion": False}
    shot.write_text(json.dumps(sdoc))
    opened = open_shot(shot)
    look = {c.target.name: c.values for c in opened.plan.channels}["look"]
    assert look[:10].tolist() == [0.0] * 10
    assert set(look[10:30].tolist()) == {1.0} and set(look[30:].tolist()) == {-1.0}
    assert json.loads(opened.plan.to_json())["settings"]["gaze"]["looks"] == \
        {"look": [[10, 1.0], [30, -1.0]]}


def test_a_gaze_role_without_its_parts_is_one_line(tmp_path, capsys):
    doc = rig_doc(parameters=[{"name": "look", "min": -1, "max": 1, "role": "gaze"}])
    path = write_rig(tmp_path, doc)
    with pytest.raises(SakugaError) as err:
        load_rig(path)
    assert str(err.value) == (
        f"{path}: parameters[0].role is 'gaze' but no part moves with 'look'; add a pupil or "
        "iris part whose deform (or drawings) names parameter 'look', or remove the role")
    motion = write_json(tmp_path / "m.motion.json", {
        "schema": "sakuga_render.motion", "version": 1, "name": "m", "fps": 24,
        "duration_frames": 10, "channels": []})
    out = tmp_path / "out"
    out.mkdir()
    code, _, err = cli(["plan", path, motion, "-o", out / "p.json"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "no part moves with 'look'" in lines[0]
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("field, value, message", [
    ("quick", 0, "sakuga.gaze.quick is 0; a move of at most this many frames is a dart"),
    ("blink", 1.5, "sakuga.gaze.blink is 1.5, expected a fraction strictly between 0 and 1"),
    ("turn", -3, "sakuga.gaze.turn is -3; a head turn of at least this many degrees"),
    ("looks", {"look": [[5, 0.2], [3, 0.1]]}, "sakuga.gaze.looks.look[1] frame 3 does not come "
                                              "after 5"),
    ("stare", 1, "unknown field"),
])
def test_bad_gaze_settings_are_one_line(tmp_path, field, value, message):
    rig, motion, shot = mini_character(tmp_path)
    sdoc = json.loads(shot.read_text())
    sdoc["sakuga"]["gaze"] = {field: value}
    shot.write_text(json.dumps(sdoc))
    with pytest.raises(SakugaError) as err:
        open_shot(shot)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_looks_for_a_parameter_that_is_not_gaze_are_refused(tmp_path):
    rig, motion, shot = mini_character(tmp_path)
    sdoc = json.loads(shot.read_text())
    sdoc["sakuga"]["gaze"] = {"looks": {"mouth_open": [[0, 1.0]]}}
    shot.write_text(json.dumps(sdoc))
    with pytest.raises(SakugaError) as err:
        open_shot(shot)
    assert "sakuga.gaze.looks: 'mouth_open' is not a gaze parameter of the rig" in str(err.value)


def test_bad_brow_lead_is_one_line(tmp_path):
    rig, motion, shot = mini_character(tmp_path)
    sdoc = json.loads(shot.read_text())
    sdoc["sakuga"]["brows"] = {"lead": 9}
    shot.write_text(json.dumps(sdoc))
    with pytest.raises(SakugaError) as err:
        open_shot(shot)
    assert "sakuga.brows.lead is 9; the frames a brow change leads the mouth's onset by" \
        in str(err.value)


# ---------------------------------------------------------------------------
# the sample's look shot and where its timing is read


@pytest.fixture
def look_shot(sample_shot):
    return sample_shot("look")


def test_the_look_shot_looks_off_looks_back_with_a_blink_and_says_its_line(look_shot):
    from sakuga_render.face.vowels import VOWEL_SHAPES
    plan = look_shot.plan
    (gaze,) = plan.gaze.changes
    # she looks off: a dart with its cushion; she looks back under a blink on the head turn
    assert [c.kind for c in gaze] == ["cushion", "dart", "blink"]
    (turn,) = [b for b, why in plan.gaze.blinks if why == "turn"]
    assert gaze[2].frame == turn.c_start
    eye = {c.target.name: c for c in plan.channels}["eye_l_open"]
    assert eye.shapes[turn.c_start].value == "closed"
    # she raises her brows brows.lead frames before the line
    mouth = {c.target.name: c for c in plan.channels}["mouth_open"]
    onset = int(np.flatnonzero(np.asarray(mouth.values) > mouth.levels[0])[0])
    assert plan.brows.changes[0][0].frame == onset - plan.settings.brows.lead
    # the mouth follows the vowels of "ほら、あっちを見て！ねえーっ！" (the last phrase shouted)
    assert plan.mouth.line == tuple("oa|anioie|ee-n|")
    # each sound with its kana and where it is said, in order, inside the speech
    assert [(y.text, y.sound) for y in plan.mouth.syllables] == list(zip("ほらあっちをみてねえーっ",
                                                                       "oaanioieeeen"))
    starts = [y.first for y in plan.mouth.syllables]
    assert starts == sorted(starts) and starts[0] == plan.mouth.speech[0][1][0][0]
    shouted = {f for a, b in plan.mouth.shouts for f in range(a, b + 2)}
    said = [(f, v) for f, v in enumerate(plan.mouth.sounds) if v is not None
            and not (f in shouted and mouth.shapes[f].value == "open")]  # the shout: open
    assert len(said) < len([v for v in plan.mouth.sounds if v is not None])
    # hana's mouth draws a i u e o (a vowel mouth): each vowel on its own drawing, at its level
    from sakuga_render.shapes import Vowel, three_shape
    assert said and all(mouth.shapes[f] is (Vowel(v) if v in "aiueo" else VOWEL_SHAPES[v])
                        and three_shape(mouth.shapes[f]) is VOWEL_SHAPES[v] for f, v in said)
    assert {v for _, v in said} >= {"o", "a", "i"}
    # every face drawing is held the koma
    for c in plan.channels:
        if c.role in ("gaze", "brow", "mouth"):
            assert all(b - a + 1 >= KOMA for a, b in holds(c.values)[1:-1]), c.target.name


def test_the_timesheet_has_vowel_gaze_and_brow_columns(look_shot, tmp_path):
    from sakuga_render.review.timesheet import read_xdts, sheet_tracks, to_exposure_csv, to_xdts
    plan = look_shot.plan
    names = [t.name for t in sheet_tracks(plan)]
    assert names == ["body", "mouth", "vowels", "eyes", "gaze", "brows"]
    rows = to_exposure_csv(plan).splitlines()
    assert rows[0] == "frame,body,mouth,vowels,eyes,gaze,brows,shake"  # the shout's shake
    cells = {name: [r.split(",")[k + 1] for r in rows[1:]] for k, name in enumerate(names)}
    assert cells["vowels"] == [v or "" for v in plan.mouth.sounds]
    gaze = {c.target.name: c for c in plan.channels}["gaze_x"].values
    # a new gaze drawing exactly where the gaze changes; the cushion is a drawing of its own
    changed = [f for f in range(1, plan.n_frames) if cells["gaze"][f] != cells["gaze"][f - 1]]
    assert changed == [f for f in range(1, plan.n_frames) if gaze[f] != gaze[f - 1]]
    assert cells["gaze"][changed[0]] == "2" and cells["gaze"][changed[-1]] == "1"
    _, _, tracks = read_xdts(to_xdts(plan))
    assert tracks["vowels"] == [v for v in plan.mouth.sounds]
    assert tracks["brows"] == cells["brows"]


@pytest.mark.parametrize("koma", [2, 3])
def test_a_blink_is_near_a_dart_within_six_frames_of_its_window(koma):
    from sakuga_render.face.eyes import Blink
    from sakuga_render.face.gaze import _near
    b = Blink.from_runs(28, 30, 31, 34, 100)  # its window: 28 .. 33
    assert (b.closing_start, b.end) == (28, 33)
    # within 6 frames before its closing or after its end: near (no blink of its own)
    assert _near(22, [b], koma) and _near(39, [b], koma)
    assert not _near(21, [b], koma) and not _near(40, [b], koma)


@pytest.mark.parametrize("name", ["wave", "look"])
def test_a_plan_finds_each_eye_curves_blinks_once(name, monkeypatch):
    """find_blinks runs once per animated eye curve and plan (the gaze and the eyes share what
    it found); the plans' bytes are the golden ones (tests/test_golden.py)."""
    from rigkit import ROOT
    from sakuga_render import api
    from sakuga_render.face import eyes as eyes_module
    from sakuga_render.motion import Target

    calls = []
    real = eyes_module.find_blinks

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(eyes_module, "find_blinks", counted)
    opened = api.open_shot(ROOT / "rigs" / "hana" / f"{name}.shot.json")
    animated = [p for p in opened.rig.parameters if p.role is Role.EYE_OPEN
                and opened.motion.channel(Target("parameter", p.name)) is not None]
    assert animated and len(calls) == len(animated)


def test_the_xdts_dialogue_field_carries_the_lines_syllables(look_shot, tmp_path):
    """XDTS field 3 (the dialogue, セリフ): each syllable at its first frame as [speaker, text],
    SYMBOL_HYPHEN over its other frames; OpenToonz reads the cell field alone (its xdtsio.cpp
    takes the field and header of fieldId 0), so its import is unchanged by it."""
    from dataclasses import replace

    import opentoonz_xdts as ot
    from sakuga_render.review.timesheet import DIALOGUE_FIELD, HYPHEN, sheet_tracks, to_xdts
    plan = look_shot.plan
    numeric = [t for t in sheet_tracks(plan) if t.name != "vowels"]  # drawing numbers only
    text = to_xdts(plan, tracks=numeric, speaker="hana")
    table = json.loads(text.partition("\n")[2])["timeTables"][0]
    (field,) = [f for f in table["fields"] if f["fieldId"] == DIALOGUE_FIELD == 3]
    assert [h["names"] for h in table["timeTableHeaders"] if h["fieldId"] == 3] == [["hana"]]
    (track,) = field["tracks"]
    frames = {fr["frame"]: fr["data"][0]["values"] for fr in track["frames"]}
    said = plan.mouth.syllables
    assert said and len(frames) == sum(y.last - y.first + 1 for y in said)
    for y in said:
        assert frames[y.first] == ["hana", y.text]
        assert all(frames[f] == [HYPHEN] for f in range(y.first + 1, y.last + 1))
    with_line, without = tmp_path / "a.xdts", tmp_path / "b.xdts"
    with_line.write_text(text, encoding="utf-8")
    silent = replace(plan, mouth=replace(plan.mouth, syllables=()))
    without.write_text(to_xdts(silent, tracks=numeric), encoding="utf-8")
    assert "fieldId\": 3" not in without.read_text(encoding="utf-8")
    assert ot.read(with_line) == ot.read(without)


def test_the_timesheet_command_names_the_character_as_the_speaker(tmp_path, capsys):
    from rigkit import LOOK
    out = tmp_path / "look.xdts"
    code, _, err = cli(["timesheet", LOOK, "--no-levels", "-o", out], capsys)
    assert code == 0, err
    table = json.loads(out.read_text(encoding="utf-8").partition("\n")[2])["timeTables"][0]
    assert [h["names"] for h in table["timeTableHeaders"] if h["fieldId"] == 3] == [["hana"]]
