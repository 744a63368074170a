"""The drawing levels beside an XDTS: OpenToonz's import (re-implemented in opentoonz_xdts.py
from its source) finds them, and compositing them cell by cell gives our render exactly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import opentoonz_xdts as ot
from rigkit import ROOT, mini_character, write_json
from rigkit import cli as _cli
from sakuga_render import api
from sakuga_render.frames import FrameSource, output_size
from sakuga_render.review.timesheet import sheet_tracks
from sakuga_render.review.xdts_levels import LEVEL_INDEX, opentoonz_level_name



def _mini(folder: Path, **canvas) -> Path:
    _, _, shot = mini_character(folder)
    if canvas:
        rig = folder / "rig.json"
        doc = json.loads(rig.read_text())
        doc["canvas"].update(canvas)
        write_json(rig, doc)
    return shot


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else b"/"
            for p in sorted(folder.rglob("*"))}


def _assert_import_is_the_render(shot_path: Path, xdts: Path, **overrides):
    """Import ``xdts`` as OpenToonz does; every frame equals our render of the shot, exactly."""
    shot = api.open_shot(shot_path, **overrides)
    rig = shot.renderable_rig()
    duration, columns, key_combo = ot.read(xdts)
    names = [c.name for _, c in columns]
    assert duration == shot.plan.n_frames and names[0] == "body"
    levels = ot.suggested_levels(xdts, names)
    # the suggestion finds every level in the folder named after its track, nothing else
    assert {n: {p.parent for p in lv.values()} for n, lv in levels.items()} == {
        n: {xdts.parent / n} for n in names}
    # the keys are marked on the body column, and the import offers the Keyframe symbol
    assert key_combo and columns[0][1].key_rows == [int(k) for k in shot.plan.time_map.keys]
    src = FrameSource(rig, shot.plan, output_size(rig, 1.0))
    frames = 0
    for i, got in enumerate(ot.import_frames(xdts)):
        want = src.rgba(i)
        assert got.shape == want.shape
        if not np.array_equal(got, want):
            diff = np.abs(got.astype(int) - want.astype(int)).max(axis=-1)
            raise AssertionError(f"frame {i}: {int((diff > 0).sum())} pixels differ by up to "
                                 f"{diff.max()}")
        frames += 1
    assert frames == shot.plan.n_frames
    return shot, columns


def test_mini_levels_import_as_the_render(tmp_path, capsys):
    shot_path = _mini(tmp_path / "in")
    out = tmp_path / "out"
    code, said, err = _cli(["timesheet", shot_path, "-o", f"{out}/"], capsys)
    assert (code, err) == (0, "")
    assert "levels: body/ " in said and "mouth/ " in said and "eyes/ " in said
    assert sorted(p.name for p in out.iterdir()) == ["body", "eyes", "mini.xdts", "mouth"]
    shot, columns = _assert_import_is_the_render(shot_path, out / "mini.xdts")
    body = columns[0][1].cells
    # holds reuse a drawing: the body level has one drawing per plan drawing, numbered alike
    assert body == [int(d) for d in shot.plan.time_map.drawing]
    assert len(list((out / "body").glob("body.*.png"))) == int(shot.plan.time_map.drawing.max())
    for _, col in columns:  # every drawing a cell names exists, and every drawing is used
        files = {int(p.name.split(".")[1]) for p in (out / col.name).glob(f"{col.name}.*.png")}
        assert set(col.cells) == files
    index = json.loads((out / "mouth" / LEVEL_INDEX).read_text())
    assert index["xdts"] == "mini.xdts" and index["track"] == "mouth"
    assert {d["shape_id"] for d in index["drawings"]} == {"1", "2", "3"}


def test_face_drawings_are_opaque_cels_over_their_region_only(tmp_path, capsys):
    shot_path = _mini(tmp_path / "in")
    assert _cli(["timesheet", shot_path, "-o", tmp_path / "t.xdts"], capsys)[0] == 0
    with Image.open(tmp_path / "body" / "body.0001.png") as im:
        body = np.asarray(im.convert("RGBA"))
        size = im.size
    assert size == (64, 48) and (body[..., 3] == 255).all()  # the full frame, opaque background
    for track in ("mouth", "eyes"):
        for p in sorted((tmp_path / track).glob("*.png")):
            with Image.open(p) as im:
                a = np.asarray(im.convert("RGBA"))[..., 3]
            assert im.size == size and set(np.unique(a)) <= {0, 255} and 0 < (a == 255).sum() < 200
    # the body drawing has no mouth: its mouth region shows the body colour
    with Image.open(tmp_path / "mouth" / "mouth.0001.png") as im:
        region = np.asarray(im.convert("RGBA"))[..., 3] == 255
    assert (body[region][:, :3] != (150, 30, 40)).any(axis=-1).all()


def test_transparent_background_and_overlapping_face_parts(tmp_path, capsys):
    """Over a transparent canvas the body drawing is cleared under the face; a mouth whose region
    reaches the eyes' gives eye drawings per mouth shape there. Both still import exactly."""
    shot_path = _mini(tmp_path / "in", background="transparent")
    rig = tmp_path / "in" / "rig.json"
    doc = json.loads(rig.read_text())
    for part in doc["parts"]:
        if part["name"] == "mouth":
            part["offset"] = [-4, -3]  # under the left eye
    write_json(rig, doc)
    assert _cli(["timesheet", shot_path, "-o", tmp_path / "x" / "mini.xdts"], capsys)[0] == 0
    _assert_import_is_the_render(shot_path, tmp_path / "x" / "mini.xdts")
    with Image.open(tmp_path / "x" / "body" / "body.0001.png") as im:
        assert (np.asarray(im)[..., 3] == 0).any()


def test_levels_of_the_sample_import_as_its_render(tmp_path, capsys):
    shot_path = ROOT / "rigs" / "hana" / "wave.shot.json"
    code, said, err = _cli(["timesheet", shot_path, "-o", tmp_path / "wave.xdts"], capsys)
    assert (code, err) == (0, "")
    assert said.rstrip().endswith("levels: body/ 33 drawings, mouth/ 33 drawings, eyes/ 37 drawings")
    _assert_import_is_the_render(shot_path, tmp_path / "wave.xdts")


def test_levels_of_a_camera_shot_with_a_timing_layer(tmp_path, capsys):
    """A camera that pans and zooms on 1s over a painting, and the arm on its own layer on 2s:
    one body drawing per picture (the layer and the camera are in it), still the render exactly."""
    from rigkit import solid, write_png

    shot_path = _mini(tmp_path / "in")
    motion = tmp_path / "in" / "m.motion.json"
    doc = json.loads(motion.read_text())
    doc["channels"] += [{"camera": "x", "keys": [{"frame": 0, "value": 0, "interp": "bezier"},
                                                 {"frame": 23, "value": 9}]},
                        {"camera": "zoom", "keys": [{"frame": 0, "value": 1},
                                                    {"frame": 23, "value": 1.3}]}]
    write_json(motion, doc)
    bg = solid(90, 48, (90, 140, 90, 255))
    bg[::7] = (250, 250, 200, 255)
    write_png(tmp_path / "in" / "bg.png", bg)
    shot = json.loads(shot_path.read_text())
    shot["background"] = [{"image": "bg.png", "x": -10, "y": 0, "parallax": 0.5}]
    shot["sakuga"]["layers"] = [{"name": "arm", "channels": [{"bone": "arm"}], "koma": 2},
                                {"name": "camera", "channels": [{"camera": "x"}, {"camera": "zoom"}],
                                 "koma": 1}]
    write_json(shot_path, shot)
    assert _cli(["timesheet", shot_path, "-o", tmp_path / "cam.xdts"], capsys)[0] == 0
    opened, columns = _assert_import_is_the_render(shot_path, tmp_path / "cam.xdts")
    assert opened.plan.has_camera and [lp.name for lp in opened.plan.layers] == ["arm", "camera"]
    assert [c.name for _, c in columns] == ["body", "mouth", "eyes"]  # the layers are in body
    assert max(columns[0][1].cells) > int(opened.plan.time_map.drawing.max())


def test_rerun_replaces_its_own_levels_and_refuses_others(tmp_path, capsys):
    shot_path = _mini(tmp_path / "in")
    out = tmp_path / "out"
    assert _cli(["timesheet", shot_path, "-o", out / "mini.xdts", "--koma", "1"], capsys)[0] == 0
    many = len(list((out / "body").glob("*.png")))
    assert _cli(["timesheet", shot_path, "-o", out / "mini.xdts", "--koma", "4"], capsys)[0] == 0
    few = len(list((out / "body").glob("*.png")))
    assert few < many  # the drawings of the earlier run beyond the new ones are gone
    _assert_import_is_the_render(shot_path, out / "mini.xdts", koma=4)
    before = _snapshot(out)
    # another XDTS in the same folder would take over these level folders: refused
    code, _, err = _cli(["timesheet", shot_path, "-o", out / "other.xdts"], capsys)
    assert code == 2 and err.count("\n") == 1 and "holds the levels of mini.xdts" in err
    assert _snapshot(out) == before
    # a file OpenToonz would suggest instead of the folder: refused
    (out / "mouth.png").write_bytes(b"x")
    code, _, err = _cli(["timesheet", shot_path, "-o", out / "mini.xdts"], capsys)
    assert code == 2 and "OpenToonz would load" in err and "as the level 'mouth'" in err
    (out / "mouth.png").unlink()
    # someone else's file inside a level folder is never removed: refused
    (out / "eyes" / "notes.txt").write_text("mine")
    code, _, err = _cli(["timesheet", shot_path, "-o", out / "mini.xdts"], capsys)
    assert code == 2 and "files that are not this XDTS's levels (notes.txt)" in err
    assert _snapshot(out) == {**before, "eyes/notes.txt": b"mine"}
    # a folder of drawings without our index is someone else's too
    (tmp_path / "new" / "body").mkdir(parents=True)
    (tmp_path / "new" / "body" / "body.0001.png").write_bytes(b"theirs")
    code, _, err = _cli(["timesheet", shot_path, "-o", tmp_path / "new" / "mini.xdts"], capsys)
    assert code == 2 and "files that are not this XDTS's levels (body.0001.png)" in err
    assert sorted(p.name for p in (tmp_path / "new").rglob("*")) == ["body", "body.0001.png"]


def test_flags_and_bad_combinations(tmp_path, capsys):
    shot_path = _mini(tmp_path / "in")
    code, _, err = _cli(["timesheet", shot_path, "-o", tmp_path / "a.csv", "--levels"], capsys)
    assert code == 2 and err == (f"sakuga-render: error: {tmp_path / 'a.csv'}: --levels: only an "
                                 "XDTS has drawing levels (a CSV lists each track's drawing numbers per "
                                 "frame); write NAME.xdts, or drop --levels\n")
    assert not (tmp_path / "a.csv").exists() and not (tmp_path / "body").exists()
    # issue 29: -o X.csv as the README shows it: the CSV, its drawing numbers per track, no levels
    code, out, err = _cli(["timesheet", shot_path, "-o", tmp_path / "c.csv"], capsys)
    assert (code, err) == (0, "") and "levels are XDTS only" in out
    assert (tmp_path / "c.csv").read_text().startswith("frame,body,mouth,eyes\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv", "in"]
    (tmp_path / "c.csv").unlink()
    assert _cli(["timesheet", shot_path, "-o", tmp_path / "a.xdts", "--no-levels",
                 "--no-key-marks"], capsys)[:3:2] == (0, "")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.xdts", "in"]
    text = (tmp_path / "a.xdts").read_text()
    assert "OPTION_KEYFRAME" not in text and "subversion" not in text
    assert _cli(["timesheet", shot_path, "-o", tmp_path / "b.xdts", "--no-levels"], capsys)[0] == 0
    doc = json.loads((tmp_path / "b.xdts").read_text().partition("\n")[2])
    assert doc["subversion"] == "p1"
    body = doc["timeTables"][0]["fields"][0]["tracks"][0]["frames"]
    marked = [f["frame"] for f in body if f["data"][0].get("options") == ["OPTION_KEYFRAME"]]
    assert marked == [int(k) for k in api.open_shot(shot_path).plan.time_map.keys]


@pytest.mark.parametrize("name,level", [
    ("body.png", "body"), ("body.0003.png", "body"), ("body_0003.png", "body"),
    ("wave_body.png", "wave_body"), ("wave.sheet.png", "wave.sheet"), ("body.PSD", "body"),
    ("sakuga-levels.json", None), ("body.txt", None)])
def test_opentoonz_level_names(name, level):
    assert opentoonz_level_name(name) == level


#: keys of ``eye_r_open`` that close the right eye later than the left one blinks
WINK = [{"frame": 0, "value": 1}, {"frame": 12, "value": 1}, {"frame": 14, "value": 0},
        {"frame": 18, "value": 0}, {"frame": 20, "value": 1}]


def _motion_keys(shot_path: Path, **keys) -> None:
    """Give the mini shot's face parameters other keys (``eye_r_open=[...]``)."""
    motion = shot_path.parent / "m.motion.json"
    doc = json.loads(motion.read_text())
    for channel in doc["channels"]:
        if channel.get("parameter") in keys:
            channel["keys"] = keys[channel["parameter"]]
    write_json(motion, doc)


def test_a_wink_gives_a_level_per_eye(tmp_path, capsys):
    """The eyes close at different frames (a wink each): one track and one level per eye
    parameter, each eye's drawings its own region, and the import is still the render."""
    shot_path = _mini(tmp_path / "in")
    _motion_keys(shot_path, eye_r_open=WINK)
    out = tmp_path / "out"
    code, said, err = _cli(["timesheet", shot_path, "-o", out / "mini.xdts"], capsys)
    assert (code, err) == (0, "")
    shot, columns = _assert_import_is_the_render(shot_path, out / "mini.xdts")
    assert [c.name for _, c in columns] == ["body", "mouth", "eye_l_open", "eye_r_open"]
    plan_ids = {c.target.name: c for c in shot.plan.channels if c.role == "eye"}
    assert set(plan_ids) == {"eye_l_open", "eye_r_open"}
    # one eye closed while the other is open, both ways round: that is why they are two tracks
    ids = {t.name: t.ids for t in sheet_tracks(shot.plan)}
    pairs = set(zip(ids["eye_l_open"], ids["eye_r_open"]))
    assert {("1", "3"), ("3", "1")} <= pairs
    for t in plan_ids:  # each eye level shows its closed and open shapes
        index = json.loads((out / t / LEVEL_INDEX).read_text())
        assert index["track"] == t and {d["shape_id"] for d in index["drawings"]} >= {"1", "3"}
    # each eye's drawings cover its own eye only: the left level is left of the right one
    regions = {}
    for t in plan_ids:
        seen = np.zeros((48, 64), bool)
        for p in (out / t).glob("*.png"):
            with Image.open(p) as im:
                seen |= np.asarray(im.convert("RGBA"))[..., 3] > 0
        regions[t] = np.flatnonzero(seen.any(axis=0))
    assert regions["eye_l_open"].max() < regions["eye_r_open"].min()


@pytest.mark.parametrize("still", ["mouth", "eyes"])
def test_a_face_part_that_never_changes(tmp_path, capsys, still):
    """A mouth that stays shut the whole shot (one shape), or eyes drawn as one image that no
    eye parameter switches (no part moves with them): their levels still import as the render."""
    shot_path = _mini(tmp_path / "in")
    if still == "mouth":
        _motion_keys(shot_path, mouth_open=[{"frame": 0, "value": 0}])
    else:
        rig = tmp_path / "in" / "rig.json"
        doc = json.loads(rig.read_text())
        for part in doc["parts"]:
            if part["name"].startswith("eye"):
                del part["drawings"]
                part["image"] = "eye_open.png"
        write_json(rig, doc)
    code, said, err = _cli(["timesheet", shot_path, "-o", tmp_path / "out" / "mini.xdts"], capsys)
    assert (code, err) == (0, "")
    shot, columns = _assert_import_is_the_render(shot_path, tmp_path / "out" / "mini.xdts")
    cells = {c.name: c.cells for _, c in columns}
    n_body = len(set(cells["body"]))
    if still == "mouth":
        # one shape on every frame: one mouth drawing per body drawing, never two
        assert len(set(cells["mouth"])) == n_body
    else:
        # nothing moves with the eye parameters: the eye drawings are empty, the body has the eyes
        assert set(cells["eyes"]) == set(range(1, len(set(cells["eyes"])) + 1))
        assert len(set(cells["eyes"])) >= n_body
        for p in sorted((tmp_path / "out" / "eyes").glob("*.png")):
            with Image.open(p) as im:
                assert not np.asarray(im.convert("RGBA"))[..., 3].any()


def test_no_levels_removes_the_levels_this_xdts_wrote_before(tmp_path, capsys):
    """``--no-levels`` after a run with levels: OpenToonz would import the old drawings with the
    new sheet, so exactly those files go; another XDTS's levels and anyone's files stay."""
    shot_path = _mini(tmp_path / "in")
    out = tmp_path / "out"
    assert _cli(["timesheet", shot_path, "-o", out / "mini.xdts"], capsys)[0] == 0
    (out / "other").mkdir()
    assert _cli(["timesheet", shot_path, "-o", out / "other" / "o.xdts"], capsys)[0] == 0
    (out / "notes").mkdir()
    (out / "notes" / "body.0001.png").write_bytes(b"mine")
    (out / "mini.sheet.png").write_bytes(b"mine too")
    theirs = {k: v for k, v in _snapshot(out).items()
              if not k.startswith(("body", "mouth", "eyes", "mini.xdts"))}
    # a file the index does not list in one of the folders: refused, nothing written or removed
    (out / "mouth" / "mouth.0099.png").write_bytes(b"?")
    before = _snapshot(out)
    code, _, err = _cli(["timesheet", shot_path, "-o", out / "mini.xdts", "--no-levels"], capsys)
    assert code == 2 and err.count("\n") == 1 and f"{out / 'mouth'}/" in err
    assert "also holds mouth.0099.png, which its sakuga-levels.json does not list" in err
    assert _snapshot(out) == before
    (out / "mouth" / "mouth.0099.png").unlink()
    code, said, err = _cli(["timesheet", shot_path, "-o", out / "mini.xdts", "--no-levels"],
                           capsys)
    assert (code, err) == (0, "")
    assert "; removed its earlier levels: body/ " in said and "mouth/ " in said and "eyes/" in said
    assert _snapshot(out) == {**theirs, "mini.xdts": (out / "mini.xdts").read_bytes()}
    _, columns, _ = ot.read(out / "mini.xdts")
    assert ot.suggested_levels(out / "mini.xdts", [c.name for _, c in columns]) == {}
    # again: nothing left to remove, nothing said about it
    code, said, _ = _cli(["timesheet", shot_path, "-o", out / "mini.xdts", "--no-levels"], capsys)
    assert code == 0 and "removed" not in said


def test_levels_of_tracks_gone_from_the_sheet_are_removed(tmp_path, capsys):
    """A wink made two eye tracks; without it the sheet has one ``eyes`` track: the levels of
    the earlier eye tracks go, so the folder holds exactly this sheet's levels."""
    shot_path = _mini(tmp_path / "in")
    motion = (tmp_path / "in" / "m.motion.json").read_bytes()
    _motion_keys(shot_path, eye_r_open=WINK)
    out = tmp_path / "out"
    assert _cli(["timesheet", shot_path, "-o", out / "mini.xdts"], capsys)[0] == 0
    assert {"eye_l_open", "eye_r_open"} <= {p.name for p in out.iterdir()}
    (tmp_path / "in" / "m.motion.json").write_bytes(motion)
    code, said, err = _cli(["timesheet", shot_path, "-o", out / "mini.xdts"], capsys)
    assert (code, err) == (0, "")
    assert sorted(p.name for p in out.iterdir()) == ["body", "eyes", "mini.xdts", "mouth"]
    assert said.count("levels:") == 1 and "eye_l_open" not in said
    _assert_import_is_the_render(shot_path, out / "mini.xdts")


def _face_regions(folder: Path, track: str) -> np.ndarray:
    """Where any drawing of a face level is not transparent."""
    seen = None
    for p in sorted((folder / track).glob("*.png")):
        with Image.open(p) as im:
            a = np.asarray(im.convert("RGBA"))[..., 3] > 0
        seen = a if seen is None else seen | a
    assert seen is not None
    return seen


def test_a_camera_grows_no_face_region(tmp_path, capsys):
    """A camera that moves the picture by whole pixels copies them: the face regions are the
    regions without a camera, moved alike (no margin for the camera's resampling)."""
    shot_path = _mini(tmp_path / "in")
    assert _cli(["timesheet", shot_path, "-o", tmp_path / "still" / "mini.xdts"], capsys)[0] == 0
    motion = tmp_path / "in" / "m.motion.json"
    doc = json.loads(motion.read_text())
    doc["channels"].append({"camera": "x", "keys": [{"frame": 0, "value": 3}]})
    write_json(motion, doc)
    assert _cli(["timesheet", shot_path, "-o", tmp_path / "cam" / "mini.xdts"], capsys)[0] == 0
    assert api.open_shot(shot_path).plan.has_camera
    _assert_import_is_the_render(shot_path, tmp_path / "cam" / "mini.xdts")
    for track in ("mouth", "eyes"):
        still = _face_regions(tmp_path / "still", track)
        moved = _face_regions(tmp_path / "cam", track)
        assert not still[:, :3].any() and (moved == np.roll(still, -3, axis=1)).all(), track
