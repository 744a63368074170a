"""One registry of input formats: every command takes every format it can use."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from sakuga_render import api
from sakuga_render.cli import main
from sakuga_render.errors import SakugaError
from sakuga_render.formats import Live2DOptions, SpineOptions, open_inputs

from rigkit import ROOT, WAVE
SPINE = ROOT / "tests" / "spine"
SHOT = WAVE


def test_each_reader_is_chosen_by_suffix_or_schema(tmp_path):
    assert open_inputs([SHOT]).format == "shot"
    rig, motion = ROOT / "rigs/hana/rig.json", ROOT / "rigs/hana/wave.motion.json"
    assert open_inputs([motion, rig]).format == "rig + motion"  # either order
    assert open_inputs([SPINE / "kumo42.json"]).format == "Spine skeleton"
    # a shot under another name is found by its schema
    other = tmp_path / "wave.json"
    doc = json.loads(SHOT.read_text())
    doc["rig"] = str(ROOT / "rigs/hana" / doc["rig"])
    doc["motion"] = str(ROOT / "rigs/hana" / doc["motion"])
    other.write_text(json.dumps(doc))
    assert open_inputs([other]).format == "shot"


def test_unknown_file_is_one_line_naming_the_known_formats(tmp_path):
    odd = tmp_path / "odd.json"
    odd.write_text('{"hello": 1}')
    with pytest.raises(SakugaError) as err:
        open_inputs([odd])
    msg = str(err.value)
    assert msg.startswith(f"{odd}: not an input sakuga-render reads (known: a .shot.json; ")
    assert "Spine skeleton" in msg and ".motion3.json" in msg and "\n" not in msg
    with pytest.raises(SakugaError, match="a rig alone is not a shot"):
        open_inputs([ROOT / "rigs/hana/rig.json"])


def test_spine_options_are_refused_for_our_shot():
    with pytest.raises(SakugaError, match="^--animation is not an option of a shot file"):
        open_inputs([SHOT], SpineOptions(animation="walk"))


def test_each_reader_is_handed_only_its_own_options(tmp_path):
    import live2d_kit as kit

    motion3 = kit.write(tmp_path / "a.motion3.json", kit.talking_motion(30))
    with pytest.raises(SakugaError, match="^--mouth is not an option of a Spine skeleton; it "
                                          "applies to a Live2D motion$"):
        open_inputs([SPINE / "kumo42.json"], Live2DOptions(mouth_ids=("ParamMouthOpenY",)))
    with pytest.raises(SakugaError, match="^--skin is not an option of a Live2D motion; it "
                                          "applies to a Spine skeleton$"):
        open_inputs([motion3], [SpineOptions(skin="red"), Live2DOptions()])
    with pytest.raises(SakugaError, match="^--model is not an option of a rig and a motion"):
        open_inputs([ROOT / "rigs/hana/rig.json", ROOT / "rigs/hana/wave.motion.json"],
                    Live2DOptions(model=tmp_path / "m.model3.json"))
    # options that set nothing (every command's defaults) go to nobody; the own ones are read
    opened = open_inputs([motion3], [SpineOptions(background=(1, 2, 3, 255)),
                                     Live2DOptions(mouth_ids=("ParamMouthOpenY",))])
    assert opened.format == "Live2D motion"
    assert dict(opened.rig.role_sources)["mouth"] == "--mouth"


def test_render_and_review_commands_take_a_spine_skeleton(tmp_path, capsys):
    skel = str(SPINE / "kumo42.json")
    flags = ["--animation", "talk", "--mouth-slot", "mouth", "--eye-slots", "eye_l,eye_r"]
    assert main(["render", skel, *flags, "--out", str(tmp_path / "r"), "--format", "png",
                 "--frames", "0-5", "--jobs", "1", "--quiet"]) == 0
    assert main(["spine", "render", skel, *flags, "--out", str(tmp_path / "s"), "--format",
                 "png", "--frames", "0-5", "--jobs", "1", "--quiet"]) == 0
    for i in range(6):  # `render` and `spine render` are the same render
        a = (tmp_path / "r" / f"kumo42_talk.{i:04d}.png").read_bytes()
        assert a == (tmp_path / "s" / f"kumo42_talk.{i:04d}.png").read_bytes()
    assert main(["plan", skel, *flags, "-o", str(tmp_path / "p.json")]) == 0
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["frames"][0]["mouth"]["shape"] in ("closed", "mid", "open")
    assert main(["timesheet", skel, *flags, "-o", str(tmp_path / "k.xdts")]) == 0
    assert main(["graphs", skel, *flags, "-o", str(tmp_path / "g")]) == 0
    assert list((tmp_path / "g").glob("*.png"))
    assert main(["sheet", skel, *flags, "--frames", "0-3", "-o", str(tmp_path / "sh.png")]) == 0
    sheet = np.asarray(Image.open(tmp_path / "sh.png"))
    assert sheet.shape[0] > 100 and sheet.std() > 5  # drawn, not blank


def test_api_refuses_to_draw_a_live2d_motion_alone(tmp_path):
    from live2d_kit import talking_motion, write

    path = write(tmp_path / "talk.motion3.json", talking_motion(30))
    shot = api.open_shot(path)
    assert shot.opened.format == "Live2D motion" and shot.plan.n_frames == 97
    with pytest.raises(SakugaError, match="a motion3.json has no model to draw"):
        api.render_shot(shot, tmp_path / "out")
    assert not (tmp_path / "out").exists()
