"""The shout's shake (ブレ) on 1s (issue 27, item 3): a shout holds the open mouth and shakes
the whole character by ``mouth.shout_shake`` pixels on every frame, from the seed. See
docs/timing-model.md, "The shout's shake"."""

from __future__ import annotations

import json
import wave

import numpy as np
import pytest

from rigkit import LOOK, cli, frames_in, mini_character
from sakuga_render.api import open_shot
from sakuga_render.errors import SakugaError
from sakuga_render.face.mouth import SHAKE_DIRECTIONS, MouthHold, shout_shake
from sakuga_render.render import render_frame
from sakuga_render.shapes import Shape

RATE = 16000


def shout_wav(path, seconds=3.0):
    """A word, then a loud, long vowel ("aaaah!") from 1.0 to 2.2 s."""
    t = np.arange(int(RATE * seconds)) / RATE
    tone = sum(np.sin(2 * np.pi * k * 200 * t + k) / k for k in range(1, 5)) / 1.6
    x = np.zeros_like(t)
    x[(t >= 0.5) & (t < 0.7)] = 0.3 * tone[(t >= 0.5) & (t < 0.7)]
    x[(t >= 1.0) & (t < 2.2)] = 0.9 * tone[(t >= 1.0) & (t < 2.2)]
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE)
        w.writeframes(np.round(x * 32767).astype("<i2").tobytes())
    return path


def shouting_shot(tmp_path, **mouth):
    rig, _, shot = mini_character(tmp_path, n_frames=72)
    shout_wav(tmp_path / "shout.wav")
    doc = json.loads(shot.read_text())
    doc["sakuga"]["mouth"] = {"audio": "shout.wav", **mouth}
    shot.write_text(json.dumps(doc))
    return shot


def test_the_shake_is_on_1s_inside_the_shout_from_the_seed():
    holds = [MouthHold(0, 3, "speech", 0, 0), MouthHold(4, 9, "speech", 0, 1),
             MouthHold(10, 15, "speech", 0, 2), MouthHold(16, 19, "closed", 0, -1)]
    shake = shout_shake(holds, [(4, 14)], 20, 2, seed=5)
    assert len(shake) == 20
    moved = [f for f, o in enumerate(shake) if o != (0, 0)]
    assert moved == list(range(4, 16))  # the holds inside the shout (it may end a frame early)
    allowed = {(dx * 2, dy * 2) for dx, dy in SHAKE_DIRECTIONS}
    assert all(shake[f] in allowed for f in moved)
    assert all(shake[f] != shake[f - 1] for f in moved[1:])  # a new offset on every frame
    assert shout_shake(holds, [(4, 14)], 20, 2, seed=5) == shake  # deterministic
    assert shout_shake(holds, [(4, 14)], 20, 2, seed=6) != shake  # from the seed
    assert shout_shake(holds, [(4, 14)], 20, 0, seed=5) == ()  # off
    assert shout_shake(holds, [], 20, 2, seed=5) == ()  # no shout, no shake
    one = shout_shake(holds, [(4, 14)], 20, 1, seed=5)
    assert {abs(v) for o in one for v in o} == {0, 1}


def test_a_shout_holds_the_open_mouth_and_shakes_the_whole_character(tmp_path):
    """The rendered frames move by the stated pixels: a shaken frame is the unshaken frame
    moved by its offset, pixel for pixel, over the same background."""
    shaking = open_shot(shouting_shot(tmp_path / "on", shout_shake=2))
    still = open_shot(shouting_shot(tmp_path / "off", shout_shake=0))
    plan, plan0 = shaking.plan, still.plan
    (shout,) = plan.mouth.shouts
    moved = [f for f in range(plan.n_frames) if plan.mouth.shake_at(f) != (0, 0)]
    assert moved and shout[0] <= moved[0] and moved[-1] <= shout[1] + 1
    mouth = next(c for c in plan.channels if c.role == "mouth")
    assert all(mouth.shapes[f] is Shape.OPEN for f in moved)  # the open mouth held
    assert plan0.mouth.shake == ()
    bg = np.array([0xE0, 0xE8, 0xF0, 255], np.uint8)
    for f in moved[:6] + [moved[0] - 1, moved[-1] + 1]:
        dx, dy = plan.mouth.shake_at(f)
        got = render_frame(shaking.rig, plan, f)
        ref = render_frame(still.rig, plan0, f)
        want = np.empty_like(ref)
        want[...] = bg
        h, w = ref.shape[:2]
        want[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)] = \
            ref[max(-dy, 0):h + min(-dy, 0), max(-dx, 0):w + min(-dx, 0)]
        assert np.array_equal(got, want), (f, dx, dy)
        if (dx, dy) != (0, 0):
            assert not np.array_equal(got, ref)


def test_the_shake_is_the_same_for_any_jobs_and_frame_range(tmp_path, capsys):
    shot = shouting_shot(tmp_path)
    plan = open_shot(shot).plan
    moved = [f for f in range(plan.n_frames) if plan.mouth.shake_at(f) != (0, 0)]
    a, b = moved[2], moved[2] + 7
    full, part = tmp_path / "full", tmp_path / "part"
    assert cli(["render", shot, "--out", full, "--format", "png", "--jobs", "1", "--quiet"],
               capsys)[0] == 0
    assert cli(["render", shot, "--out", part, "--format", "png", "--jobs", "2", "--frames",
                f"{a}-{b}", "--quiet"], capsys)[0] == 0
    whole = {p.name: p.read_bytes() for p in frames_in(full)}
    got = frames_in(part)
    assert len(got) == b - a + 1
    assert all(whole[p.name] == p.read_bytes() for p in got)


def test_the_plan_sheet_and_page_show_the_shake(tmp_path, capsys):
    shot = shouting_shot(tmp_path, shout_shake=1)
    plan = open_shot(shot).plan
    doc = json.loads(plan.to_json())
    rows = doc["frames"]
    for f, row in enumerate(rows):
        assert (row["shake"]["x"], row["shake"]["y"]) == plan.mouth.shake_at(f)
    summary = doc["summary"]["shake"]
    moved = [f for f in range(plan.n_frames) if plan.mouth.shake_at(f) != (0, 0)]
    assert summary == {"px": 1, "on": "1s", "frames": [[moved[0], moved[-1]]]}
    assert doc["settings"]["mouth"]["shout_shake"] == 1  # not the default: written
    header = plan.to_csv().splitlines()[0].split(",")
    assert header[5:7] == ["shake:x", "shake:y"]
    out = tmp_path / "sheet.csv"
    assert cli(["timesheet", shot, "--format", "csv", "-o", out], capsys)[0] == 0
    lines = out.read_text().splitlines()
    col = lines[0].split(",").index("shake")
    cells = [line.split(",")[col] for line in lines[1:]]
    dx, dy = plan.mouth.shake_at(moved[0])
    assert cells[moved[0]] == f"x{dx:+d} y{dy:+d}" and cells[moved[0] - 1] == ""
    from sakuga_render.review.page import _shake

    assert _shake(plan) == {"px": 1, "cells": cells}
    # a shot without a shout has no shake anywhere: no row field, no column, no summary
    quiet = open_shot(mini_character(tmp_path / "q")[2]).plan
    assert "shake" not in json.loads(quiet.to_json())["frames"][0]
    assert "shake" not in quiet.summary() and _shake(quiet) is None


def test_a_shaken_frame_is_a_new_image(tmp_path):
    plan = open_shot(shouting_shot(tmp_path)).plan
    moved = [f for f in range(plan.n_frames) if plan.mouth.shake_at(f) != (0, 0)]
    new = plan.new_image_frames()
    assert all(new[f] for f in moved)
    assert not any(plan.repeats_previous[f] for f in moved)


@pytest.mark.parametrize("value, message", [
    (9, "sakuga.mouth.shout_shake is 9; the pixels a shout shakes the character by"),
    (-1, "sakuga.mouth.shout_shake is -1"),
    (1.5, "sakuga.mouth.shout_shake is 1.5, expected an integer"),
])
def test_a_bad_shout_shake_is_one_line(tmp_path, capsys, value, message):
    shot = shouting_shot(tmp_path, shout_shake=value)
    out = tmp_path / "out"
    code, _, err = cli(["render", shot, "--out", out], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0], err
    assert "m.shot.json" in lines[0] and not out.exists()
    with pytest.raises(SakugaError):
        open_shot(shot)


def test_the_look_shot_shouts_and_shakes(sample_shot):
    """The sample: hana shouts ねえーっ！ after her line, the open mouth held and shaken by
    2 px on 1s."""
    plan = sample_shot("look").plan
    assert plan.mouth.shouts and plan.mouth.line[-5:] == tuple("ee-n|")
    (a, b), = [tuple(r) for r in plan.summary()["shake"]["frames"]]
    assert b - a + 1 >= 18 and plan.settings.mouth.shout_shake == 2
    assert {max(abs(dx), abs(dy)) for dx, dy in plan.mouth.shake[a:b + 1]} == {2}


def test_the_look_shot_shake_moves_its_frames(sample_shot, tmp_path, capsys):
    """On the sample at full size: the character moves by the offset, the background stays."""
    opened = sample_shot("look")
    plan = opened.plan
    (a, b), = [tuple(r) for r in plan.summary()["shake"]["frames"]]
    doc = json.loads(LOOK.read_text(encoding="utf-8"))
    for field in ("rig", "motion"):
        doc[field] = str(LOOK.parent / doc[field])
    doc["sakuga"]["mouth"]["audio"] = str(LOOK.parent / doc["sakuga"]["mouth"]["audio"])
    doc["sakuga"]["mouth"]["shout_shake"] = 0
    still_shot = tmp_path / "still.shot.json"
    still_shot.write_text(json.dumps(doc), encoding="utf-8")
    still = open_shot(still_shot)
    f = a + 1
    dx, dy = plan.mouth.shake_at(f)
    got = render_frame(opened.rig, plan, f)[200:800, 600:1300]
    ref = render_frame(still.rig, still.plan, f)[200 - dy:800 - dy, 600 - dx:1300 - dx]
    assert (dx, dy) != (0, 0) and np.array_equal(got, ref)


def test_the_review_page_names_each_shaken_frame_its_own_drawing(tmp_path):
    """The page's drawings are named by what makes a frame's pose: a shaken frame and the
    same drawing unshaken (held body, held open mouth) are two drawings."""
    from sakuga_render.review.page import PoseMemo

    plan = open_shot(shouting_shot(tmp_path)).plan
    keys = PoseMemo((64, 48)).keys(plan)
    moved = [f for f in range(plan.n_frames) if plan.mouth.shake_at(f) != (0, 0)]
    same_values = [f for f in moved if plan.values_at(f) == plan.values_at(f - 1)
                   and plan.shapes_at(f) == plan.shapes_at(f - 1)]
    assert same_values and all(keys[f] != keys[f - 1] for f in same_values)


def test_through_a_camera_the_shaken_character_is_not_cut(tmp_path):
    """With a camera the character is drawn on a layer the camera sees over the shot; a
    shaking shot's layer reaches the shake's pixels further on every side, so the shake
    never cuts the character at the edge of the view."""
    from sakuga_render.frames import FrameSource, output_size

    shot = shouting_shot(tmp_path)
    motion = tmp_path / "m.motion.json"
    doc = json.loads(motion.read_text())
    doc["channels"].append({"camera": "x", "keys": [{"frame": 0, "value": 0},
                                                   {"frame": 71, "value": 0.5}]})
    motion.write_text(json.dumps(doc))
    opened = open_shot(shot)
    src = FrameSource(opened.rig, opened.plan, output_size(opened.rig, 1.0))
    still = json.loads(shot.read_text())
    still["sakuga"]["mouth"]["shout_shake"] = 0
    (tmp_path / "still.shot.json").write_text(json.dumps(still))
    src0 = FrameSource(opened.rig, open_shot(tmp_path / "still.shot.json").plan,
                       output_size(opened.rig, 1.0))
    assert src.camera and src0.camera
    w, h = src.layer_size
    w0, h0 = src0.layer_size
    assert (w - w0, h - h0) == (4, 4)  # 2 px more on each side
