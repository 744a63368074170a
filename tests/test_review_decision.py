"""Saving a review decision into the shot file (`sakuga_render.review.decision`, `review --save`)."""

from __future__ import annotations

import difflib
import json
import os
from pathlib import Path

import pytest

from sakuga_render import api
from sakuga_render.cli import main
from sakuga_render.errors import OutputError
from sakuga_render.review.decision import backup_path, edit_shot_text, save_decision, undo_save
from sakuga_render.shot import apply_overrides, load_shot
from sakuga_render.timing import Spacing

from rigkit import ROOT

HANA = ROOT / "rigs" / "hana"


def shot_copy(folder: Path, name: str = "wave") -> Path:
    """The sample shot in ``folder``, its rig and motion named by absolute paths (same text else)."""
    text = (HANA / f"{name}.shot.json").read_text()
    for rel in ("rig.json", "wave.motion.json", "dialogue.wav"):
        text = text.replace(json.dumps(rel), json.dumps(str(HANA / rel)))
    path = folder / f"{name}.shot.json"
    path.write_text(text)
    return path


def changed_lines(before: str, after: str) -> list[str]:
    return [line for line in difflib.unified_diff(before.splitlines(), after.splitlines(),
                                                  lineterm="", n=0)
            if line[:1] in "+-" and not line.startswith(("+++", "---"))]


def test_save_edits_only_the_chosen_values_and_reads_back_as_chosen(tmp_path):
    path = shot_copy(tmp_path)
    before = path.read_text()
    shot = load_shot(path)
    chosen = apply_overrides(shot.settings, koma=2)
    saved = save_decision(path, chosen)
    after = path.read_text()
    assert saved.fields == {"koma": 2}
    assert changed_lines(before, after) == ['-    "koma": 3,', '+    "koma": 2,']
    assert load_shot(path).settings == chosen
    assert backup_path(path).read_text() == before
    # the plan of the saved file is the plan the page showed
    live = api.open_shot(path)
    assert live.plan.summary() == api.plan_for(shot.name, live.rig, live.motion, chosen).summary()
    undo_save(saved)
    assert path.read_text() == before and not backup_path(path).exists()


def test_a_chosen_field_leaves_the_segments_as_the_flag_does(tmp_path):
    path = shot_copy(tmp_path)
    before = path.read_text()
    chosen = apply_overrides(load_shot(path).settings, tame=3.0)  # --tame alone: tame spacing
    saved = save_decision(path, chosen)
    assert saved.fields == {"spacing": Spacing.TAME, "tame": 3.0}
    assert sorted(changed_lines(before, path.read_text())) == sorted([
        '-    "spacing": "both",', '-    "tame": 2.0,',
        '-      {"key": 0, "spacing": "tame", "tame": 2.0},',
        '-      {"key": 85, "spacing": "tsume", "tsume": 2.0}',
        '+    "spacing": "tame",', '+    "tame": 3.0,',
        '+      {"key": 0},', '+      {"key": 85, "tsume": 2.0}'])
    assert load_shot(path).settings == chosen


def test_new_fields_go_at_the_end_of_the_sakuga_object_in_its_style():
    text = '{\n  "rig": "r.json",\n  "sakuga": {\n    "koma": 3,\n    "keys": null\n  }\n}\n'
    out = edit_shot_text(text, {"seed": 4, "tsume": 1.5})
    assert out == ('{\n  "rig": "r.json",\n  "sakuga": {\n    "koma": 3,\n    "keys": null,\n'
                   '    "seed": 4,\n    "tsume": 1.5\n  }\n}\n')
    assert edit_shot_text('{"rig": "r.json"}', {"koma": 2}) == \
        '{"rig": "r.json", "sakuga": {"koma": 2}}'
    assert edit_shot_text('{"sakuga": {}}', {"koma": 2, "seed": 1}) == \
        '{"sakuga": {"koma": 2, "seed": 1}}'
    # keys of the same name elsewhere are not touched
    text = '{"sakuga": {"mouth": {"koma": 3}, "koma": 3}}'
    assert edit_shot_text(text, {"koma": 1}) == '{"sakuga": {"mouth": {"koma": 3}, "koma": 1}}'


def test_save_refuses_a_file_changed_since_and_writes_nothing(tmp_path):
    path = shot_copy(tmp_path)
    settings = load_shot(path).settings
    path.write_text(path.read_text().replace('"r_mid": 0.5, "tolerance"', '"r_mid": 0.4, "tolerance"', 1))
    edited = path.read_text()
    with pytest.raises(OutputError, match="changed since"):
        save_decision(path, apply_overrides(settings, koma=2))
    assert path.read_text() == edited and not backup_path(path).exists()
    assert [p.name for p in tmp_path.iterdir()] == ["wave.shot.json"]


def test_save_refuses_a_symlink_and_undo_after_an_edit(tmp_path):
    path = shot_copy(tmp_path)
    link = tmp_path / "link.shot.json"
    link.symlink_to(path)
    with pytest.raises(OutputError, match="symbolic link"):
        save_decision(link, apply_overrides(load_shot(path).settings, koma=2))
    saved = save_decision(path, apply_overrides(load_shot(path).settings, koma=2))
    path.write_text(path.read_text() + " ")
    with pytest.raises(OutputError, match="changed after the save"):
        undo_save(saved)
    assert backup_path(path).exists()


def test_save_keeps_the_file_mode(tmp_path):
    path = shot_copy(tmp_path)
    os.chmod(path, 0o640)
    save_decision(path, apply_overrides(load_shot(path).settings, seed=9))
    assert path.stat().st_mode & 0o777 == 0o640


def test_review_save_command(tmp_path, capsys):
    path = shot_copy(tmp_path)
    before = path.read_text()
    assert main(["review", str(path), "--koma", "2", "--seed", "5", "--save"]) == 0
    out = capsys.readouterr().out
    assert f"saved koma 2, seed 5 into {path}" in out
    assert changed_lines(before, path.read_text()) == [
        '-    "koma": 3,', '+    "koma": 2,', '-    "seed": 7', '+    "seed": 5']
    # bad input: one line, exit 2, nothing written
    for argv, message in (
            (["review", str(path), "--koma", "0", "--save"], "--koma 0"),
            (["review", str(path), "--koma", "2", "--save", "-o", str(tmp_path / "p")],
             "--save writes the flags"),
            (["review", str(HANA / "rig.json"), str(HANA / "wave.motion.json"), "--koma", "2",
              "--save"], "--save writes into a .shot.json")):
        saved_text = path.read_text()
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
        assert path.read_text() == saved_text
    assert not (tmp_path / "p").exists()
