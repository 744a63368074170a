"""Review outputs on the mini character: motion graphs, contact sheet, preview movie, timesheets."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import gc
import io
import json
import warnings

import imageio.v2 as iio
import numpy as np
import pytest
from PIL import Image, ImageSequence

from sakuga_render.errors import OutputError, SakugaError
from sakuga_render.motion import load_motion
from sakuga_render.plan import build_plan
from sakuga_render.review import graphs, movie, sheet, timesheet
from sakuga_render.cli.review import add_commands
from sakuga_render.cutout import open_rig
from sakuga_render.shapes import Shape
from sakuga_render.shot import apply_overrides, load_shot

from rigkit import mini_character, motion_doc, rig_doc, solid, write_json, write_rig

SHAPE_ID = {Shape.CLOSED: "1", Shape.MID: "2", Shape.OPEN: "3"}


@dataclasses.dataclass
class Mini:
    shot_path: object
    shot: object
    rig: object
    motion: object
    plan: object
    smooth: object


@pytest.fixture(scope="module")
def mini(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mini")
    _, _, shot_path = mini_character(folder)
    shot = load_shot(shot_path)
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    plan = build_plan(shot.name, rig, motion, shot.settings)
    smooth = build_plan(shot.name, rig, motion, apply_overrides(shot.settings, smooth=True))
    return Mini(shot_path, shot, rig, motion, plan, smooth)


def _rgb(path):
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def _expected_shape_ids(channel):
    """A mouth/eye channel's drawing ids, straight from the plan (nearest level outside blinks)."""
    lv = np.array(channel.levels)
    out = []
    for i, v in enumerate(channel.values):
        s = channel.shapes[i] if channel.shapes is not None else None
        out.append(SHAPE_ID[s] if s is not None else str(int(np.argmin(np.abs(lv - v))) + 1))
    return out


# ---------------------------------------------------------------------------
# motion graphs


def test_graphs_one_png_per_group_of_the_expected_size(mini, tmp_path):
    paths = graphs.write_graphs(mini.plan, mini.motion, tmp_path / "g", rig=mini.rig)
    assert [p.name for p in paths] == ["mini_body.png", "mini_mouth.png", "mini_eyes.png"]
    # issue 18: the two eyes blink in sync, so they share one row (eye_l_open = eye_r_open)
    rows = {"mini_body.png": 1, "mini_mouth.png": 1, "mini_eyes.png": 1}
    for p in paths:
        with Image.open(p) as im:
            assert im.format == "PNG"
            assert im.size == graphs.figure_size_px(rows[p.name])
        rgb = _rgb(p).astype(int)
        ink = (rgb.sum(axis=2) < 600).mean()  # non-white pixels: axes, curves, text
        assert 0.02 < ink < 0.6
        red = (rgb[..., 0] > 180) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)
        if p.name == "mini_body.png":
            assert red.sum() > 50  # the key marks
        else:  # issue 18: the body's keys are left off the mouth and eye plots
            assert red.sum() == 0
    assert not list((tmp_path / "g").glob(".*"))  # no temporary files left


def test_graphs_are_deterministic(mini, tmp_path):
    a = graphs.write_graphs(mini.plan, mini.motion, tmp_path / "a", rig=mini.rig)
    b = graphs.write_graphs(mini.plan, mini.motion, tmp_path / "b", rig=mini.rig)
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]


def test_channel_groups_follow_limbs_and_skip_still_channels(tmp_path):
    bones = [{"name": "root", "parent": None, "x": 32, "y": 40},
             {"name": "torso", "parent": "root", "y": -10},
             {"name": "head", "parent": "torso", "y": -10},
             {"name": "arm_l_upper", "parent": "torso", "x": 5},
             {"name": "arm_l_fore", "parent": "arm_l_upper", "y": 5},
             {"name": "hand_l", "parent": "arm_l_fore", "y": 5},
             {"name": "arm_r_upper", "parent": "torso", "x": -5}]
    parts = [{"name": b["name"], "bone": b["name"], "image": "box.png", "order": i}
             for i, b in enumerate(bones)]
    rig_path = write_rig(tmp_path, rig_doc(bones=bones, parts=parts), {"box.png": solid(4, 4)})
    rig = open_rig(rig_path)

    def rot(bone, *values):
        return {"bone": bone, "property": "rotation_deg",
                "keys": [{"frame": 4 * i, "value": v} for i, v in enumerate(values)]}

    doc = motion_doc([rot("hand_l", 0, 10), rot("head", 0, 5), rot("arm_l_upper", 0, -30),
                      rot("arm_r_upper", 7, 7), rot("torso", 0, 2)], n_frames=12)
    motion = load_motion(write_json(tmp_path / "m.motion.json", doc), rig)
    from sakuga_render.shot import SakugaSettings

    plan = build_plan("g", rig, motion, SakugaSettings(koma=2))
    groups = graphs.channel_groups(plan, rig, motion)
    assert [(g.name, [c.target.name for c in g.channels]) for g in groups] == [
        ("body", ["torso", "head"]), ("arm_l", ["arm_l_upper", "hand_l"])]  # arm_r is still


# ---------------------------------------------------------------------------
# contact sheet


def test_default_frames_hold_a_whole_blink_and_keys(mini):
    frames = sheet.default_frames(mini.plan, 10)
    assert frames == list(range(frames[0], frames[0] + 10))
    blink = mini.plan.eyes.blinks[0]
    assert frames[0] <= blink.closing_start and blink.end <= frames[-1]
    assert any(k in frames for k in mini.plan.time_map.keys)
    assert sheet.default_frames(mini.plan, 100) == list(range(24))  # a short shot: all of it


def test_parse_frame_list():
    assert sheet.parse_frame_list("0,3,6-8", 24) == [0, 3, 6, 7, 8]
    with pytest.raises(OutputError, match=r"^--frames: '20-30' is outside the shot \(frames "
                       r"0-23\)$"):
        sheet.parse_frame_list("20-30", 24)
    with pytest.raises(OutputError, match="not a frame or a range"):
        sheet.parse_frame_list("a-b", 24)


def test_sheet_cells_are_the_renders(mini, tmp_path):
    frames = [3, 4, 5, 6, 7, 8]
    res = sheet.write_sheet(mini.rig, mini.plan, mini.smooth, tmp_path / "s.png", frames,
                            scale=2.0, columns=3, crop="canvas")
    with Image.open(res.path) as im:
        assert im.format == "PNG" and im.size == res.size
    img = _rgb(res.path)
    w, h = res.cell_size
    assert (w, h) == (128, 96)
    assert res.size[0] > 3 * w and res.size[1] > 4 * h  # 2 strips of 3 frames, 2 rows each
    top = movie.FrameRenderer(mini.rig, mini.smooth, (w, h))
    bottom = movie.FrameRenderer(mini.rig, mini.plan, (w, h))
    for f, ((tx, ty), (bx, by)) in zip(frames, res.cells):
        assert np.array_equal(img[ty:ty + h, tx:tx + w], top.rgb(f))
        assert np.array_equal(img[by:by + h, bx:bx + w], bottom.rgb(f))
    cell = {f: img[by:by + h, bx:bx + w] for f, (_, (bx, by)) in zip(frames, res.cells)}
    smooth_cell = {f: img[ty:ty + h, tx:tx + w] for f, ((tx, ty), _) in zip(frames, res.cells)}
    assert not np.array_equal(smooth_cell[5], cell[5])  # smooth moves on, sakuga holds
    assert len({cell[f].tobytes() for f in frames}) > 2  # the cells differ


def test_frame_rgb_is_the_contiguous_colour_of_rgba(mini):
    r = movie.FrameRenderer(mini.rig, mini.plan, (128, 96))
    for f in (0, 5, 9):
        rgb, rgba = r.rgb(f), r.rgba(f)
        assert rgb.flags.c_contiguous and rgb.dtype == np.uint8 and rgb.shape == (96, 128, 3)
        assert np.array_equal(rgb, rgba[..., :3]) and rgb.base is not rgba


def test_sheet_default_selection_and_crop(mini, tmp_path):
    res = sheet.write_sheet(mini.rig, mini.plan, mini.smooth, tmp_path / "s.png")
    assert len(res.frames) == sheet.DEFAULT_COUNT
    x0, y0, x1, y1 = res.box
    assert 0 <= x0 < x1 <= 64 and 0 <= y0 < y1 <= 48 and (x1 - x0) < 64  # cropped to the body
    img = _rgb(res.path).astype(int)
    red = (img[..., 0] > 190) & (img[..., 1] < 70) & (img[..., 2] < 70)
    assert red.sum() > 100  # KEY frames are framed in red


def test_sheet_bad_output(mini, tmp_path):
    with pytest.raises(OutputError) as err:
        sheet.write_sheet(mini.rig, mini.plan, mini.smooth, tmp_path / "no" / "s.png")
    assert "\n" not in str(err.value) and "does not exist" in str(err.value)
    with pytest.raises(OutputError, match=r"is a PNG; name it s\.png"):
        sheet.write_sheet(mini.rig, mini.plan, mini.smooth, tmp_path / "s.jpg")


# ---------------------------------------------------------------------------
# preview movie


def _read_mp4(path):
    """Every frame of a movie, read with imageio's ffmpeg plugin, and its metadata.

    imageio-ffmpeg leaves the pipes of an ffmpeg that has already exited to the
    garbage collector (a ResourceWarning, an error under this suite's
    warning filter): collect them here, with that warning ignored.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        reader = iio.get_reader(str(path), format="FFMPEG")
        try:
            meta = reader.get_meta_data()
            frames = [np.asarray(f) for f in reader]
        finally:
            reader.close()
            del reader
            gc.collect()
    return meta, frames


def test_mp4_reads_back_with_the_right_frames_and_size(mini, tmp_path):
    res = movie.write_movie(mini.rig, mini.plan, mini.smooth, tmp_path / "p.mp4", scale=1.0,
                            burn_in=False)
    assert res.format == "mp4" and res.path == tmp_path / "p.mp4" and res.note is None
    assert res.size == (128, 48) and res.frames == 24
    meta, frames = _read_mp4(res.path)
    assert meta["fps"] == 24 and meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert len(frames) == 24
    assert all(f.shape == (48, 128, 3) for f in frames)
    # the picture is the render (up to H.264 loss): compare below the panel labels
    right = movie.FrameRenderer(mini.rig, mini.plan, (64, 48))
    diff = np.abs(frames[10][20:, 66:].astype(int) - right.rgb(10)[20:, 2:].astype(int))
    assert diff.mean() < 6
    assert not list(tmp_path.glob(".*"))


def test_movie_size_is_even():
    rig = argparse.Namespace(canvas=argparse.Namespace(width=101, height=75))
    w, h = movie.movie_size(rig, 0.5)
    assert w % 2 == 0 and h % 2 == 0 and (w, h) == (2 * 50, 38)


def test_fallback_writes_an_apng_when_there_is_no_ffmpeg(mini, tmp_path, monkeypatch):
    import imageio_ffmpeg

    def missing():
        raise RuntimeError("No ffmpeg exe could be found")

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", missing)
    res = movie.write_movie(mini.rig, mini.plan, mini.smooth, tmp_path / "p.mp4", scale=1.0)
    assert res.format == "png" and res.path == tmp_path / "p.png" and "no ffmpeg" in res.note
    assert not (tmp_path / "p.mp4").exists()
    left = movie.FrameRenderer(mini.rig, mini.smooth, (64, 48))
    right = movie.FrameRenderer(mini.rig, mini.plan, (64, 48))
    with Image.open(res.path) as im:
        assert im.format == "PNG" and im.n_frames == 24 and im.size == (128, 48)
        for i, frame in enumerate(ImageSequence.Iterator(im)):
            assert frame.info["duration"] == pytest.approx(1000 / 24)
            expected = movie.compose_frame(left.rgb(i), right.rgb(i), i, mini.plan)
            assert np.array_equal(np.asarray(frame.convert("RGB")), expected), i


def test_gif_has_one_frame_per_output_frame_at_24_fps(mini, tmp_path):
    res = movie.write_movie(mini.rig, mini.plan, mini.smooth, tmp_path / "p.gif", scale=1.0)
    assert res.format == "gif"
    left = movie.FrameRenderer(mini.rig, mini.smooth, (64, 48))
    right = movie.FrameRenderer(mini.rig, mini.plan, (64, 48))
    with Image.open(res.path) as im:
        assert im.n_frames == 24 and im.size == (128, 48)
        total = 0
        for i, frame in enumerate(ImageSequence.Iterator(im)):
            total += frame.info["duration"]
            expected = movie.compose_frame(left.rgb(i), right.rgb(i), i, mini.plan)
            diff = np.abs(np.asarray(frame.convert("RGB")).astype(int) - expected.astype(int))
            assert diff.mean() < 3, i
    assert total == 1000  # 24 frames = 1 s


def test_movie_format_checks(tmp_path):
    assert movie.movie_format(tmp_path / "a.mp4", None) == "mp4"
    assert movie.movie_format(tmp_path / "a.apng", None) == "png"
    with pytest.raises(OutputError, match=r"a\.avi: unknown movie suffix '\.avi'"):
        movie.movie_format(tmp_path / "a.avi", None)
    with pytest.raises(OutputError, match=r"--format gif does not match the file name; name it "
                       r"a\.gif"):
        movie.movie_format(tmp_path / "a.mp4", "gif")


def test_movie_bad_output_folder(mini, tmp_path):
    with pytest.raises(OutputError) as err:
        movie.write_movie(mini.rig, mini.plan, mini.smooth, tmp_path / "no" / "p.mp4")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "no" / "p.mp4"))
    assert "does not exist; create it or choose another --out" in msg


# ---------------------------------------------------------------------------
# timesheets


def test_xdts_holds_the_plan_drawings(mini, tmp_path):
    path = timesheet.write_timesheet(mini.plan, tmp_path / "mini.xdts")
    text = path.read_text(encoding="utf-8")
    first, _, body = text.partition("\n")
    assert first == "exchangeDigitalTimeSheet Save Data"
    doc = json.loads(body)
    assert doc["version"] == 5 and doc["header"] == {"cut": "1", "scene": "1"}
    table = doc["timeTables"][0]
    assert table["name"] == "mini" and table["duration"] == 24
    assert table["timeTableHeaders"] == [{"fieldId": 0, "names": ["body", "mouth", "eyes"]}]
    (field,) = table["fields"]
    assert field["fieldId"] == 0
    by_name = {c.role if c.role == "mouth" else c.target.name: c for c in mini.plan.channels}
    expected = {"body": [str(d) for d in mini.plan.time_map.drawing],
                "mouth": _expected_shape_ids(by_name["mouth"]),
                "eyes": _expected_shape_ids(by_name["eye_l_open"])}
    assert _expected_shape_ids(by_name["eye_r_open"]) == expected["eyes"]
    names = table["timeTableHeaders"][0]["names"]
    for track in field["tracks"]:
        frames = track["frames"]
        assert [f["frame"] for f in frames] == sorted(f["frame"] for f in frames)
        assert frames[-1] == {"data": [{"id": 0, "values": ["SYMBOL_NULL_CELL"]}], "frame": 24}
        values = [f["data"][0]["values"][0] for f in frames[:-1]]
        assert all(a != b for a, b in zip(values, values[1:]))  # only changes are written
        cells, current = [], None
        change = {f["frame"]: f["data"][0]["values"][0] for f in frames}
        for i in range(24):
            current = change.get(i, current)
            cells.append(current)
        assert cells == expected[names[track["trackNo"]]], names[track["trackNo"]]
    # the reader agrees
    name, duration, tracks = timesheet.read_xdts(text)
    assert (name, duration) == ("mini", 24) and tracks == expected


def test_xdts_body_numbers_drawings_one_per_start(mini):
    body = timesheet.sheet_tracks(mini.plan)[0]
    starts = np.flatnonzero(mini.plan.time_map.starts)
    assert [f for f, _ in body.changes()] == list(starts)
    assert [d for _, d in body.changes()] == [str(i + 1) for i in range(len(starts))]
    smooth_body = timesheet.sheet_tracks(mini.smooth)[0]
    assert smooth_body.ids == tuple(str(i + 1) for i in range(24))  # smooth: a drawing a frame


def test_csv_exposure_sheet_equals_the_plan(mini, tmp_path):
    path = timesheet.write_timesheet(mini.plan, tmp_path / "x.csv")
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
    assert rows[0] == ["frame", "body", "mouth", "eyes"]
    assert len(rows) == 25
    mouth = next(c for c in mini.plan.channels if c.role == "mouth")
    eye = next(c for c in mini.plan.channels if c.role == "eye")
    for i, row in enumerate(rows[1:]):
        assert row == [str(i), str(mini.plan.time_map.drawing[i]), _expected_shape_ids(mouth)[i],
                       _expected_shape_ids(eye)[i]]
    tracks = timesheet.read_xdts(timesheet.to_xdts(mini.plan))[2]
    assert [r[1:] for r in rows[1:]] == [list(t) for t in zip(*tracks.values())]


def test_eyes_that_differ_get_a_track_each(mini):
    eye_r = next(c for c in mini.plan.channels if c.target.name == "eye_r_open")
    still = dataclasses.replace(eye_r, values=np.ones(24), shapes=(None,) * 24)
    plan = dataclasses.replace(mini.plan, channels=tuple(
        still if c is eye_r else c for c in mini.plan.channels))
    names = [t.name for t in timesheet.sheet_tracks(plan)]
    assert names == ["body", "mouth", "eye_l_open", "eye_r_open"]
    assert set(timesheet.sheet_tracks(plan)[3].ids) == {"3"}


def test_timesheet_bad_output(mini, tmp_path):
    with pytest.raises(OutputError) as err:
        timesheet.write_timesheet(mini.plan, tmp_path / "missing" / "a.xdts")
    assert str(err.value) == (f"{tmp_path / 'missing' / 'a.xdts'}: folder "
                              f"'{tmp_path / 'missing'}' does not exist; create it or choose "
                              "another --out")
    with pytest.raises(OutputError, match=r"unknown timesheet suffix '\.txt'; use \.xdts or "
                       r"\.csv"):
        timesheet.write_timesheet(mini.plan, tmp_path / "a.txt")
    with pytest.raises(OutputError, match=r"^--cut 'A1': XDTS wants 1 to 4 digits"):
        timesheet.to_xdts(mini.plan, cut="A1")
    with pytest.raises(SakugaError, match="not an XDTS file"):
        timesheet.read_xdts("{}")


# ---------------------------------------------------------------------------
# the commands


def _run(argv):
    """Parse and run a review command with a parser like the CLI's; (status, error text)."""
    from sakuga_render.cli import Parser as _Parser

    parser = _Parser(prog="sakuga-render")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands = add_commands(sub)
    args = parser.parse_args([str(a) for a in argv])
    try:
        return commands[args.command](args), ""
    except SakugaError as exc:
        return exc.exit_code, str(exc)


def test_commands_write_their_outputs(mini, tmp_path, capsys):
    shot = mini.shot_path
    assert _run(["graphs", shot, "-o", tmp_path / "g"]) == (0, "")
    assert sorted(p.name for p in (tmp_path / "g").iterdir()) == [
        "mini_body.png", "mini_eyes.png", "mini_mouth.png"]
    assert _run(["sheet", shot, "-o", tmp_path, "--frames", "0-5", "--scale", "1"]) == (0, "")
    with Image.open(tmp_path / "mini.sheet.png") as im:
        assert im.format == "PNG"
    assert _run(["movie", shot, "-o", tmp_path / "m.gif", "--scale", "1", "--no-burn-in",
                 "--koma", "2"]) == (0, "")
    with Image.open(tmp_path / "m.gif") as im:
        assert im.n_frames == 24
    assert _run(["timesheet", shot, "-o", tmp_path]) == (0, "")
    assert _run(["timesheet", shot, "-o", tmp_path, "--format", "csv"]) == (0, "")
    assert (tmp_path / "mini.xdts").read_text().startswith("exchangeDigitalTimeSheet Save Data\n")
    assert (tmp_path / "mini.exposure.csv").read_text().startswith("frame,body,mouth,eyes\n")
    out = capsys.readouterr().out
    assert "wrote 3 motion graphs" in out and "GIF, 24 frames at 24 fps" in out


def test_commands_refuse_bad_output_before_loading(mini, tmp_path):
    # issue 18: every command creates its output's folder (a file in the way is refused)
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    code, msg = _run(["movie", mini.shot_path, "-o", blocker / "x.mp4"])
    assert code == 2 and "\n" not in msg
    assert msg == f"{blocker / 'x.mp4'}: '{blocker}' is a file, not a folder; choose another -o"
    code, msg = _run(["movie", "no-such.shot.json", "-o", tmp_path / "nowhere" / "x.mp4"])
    assert code == 2 and not (tmp_path / "nowhere").exists()  # bad input: nothing created
    code, msg = _run(["timesheet", "no-such.shot.json", "-o", tmp_path / "t.doc"])
    assert code == 2 and "unknown timesheet suffix '.doc'" in msg  # checked before the inputs
    code, msg = _run(["sheet", mini.shot_path, "-o", tmp_path / "s.png", "--frames", "5-99"])
    assert code == 2 and msg == "--frames: '5-99' is outside the shot (frames 0-23)"
    assert not (tmp_path / "s.png").exists()
    code, msg = _run(["movie", mini.shot_path, "-o", tmp_path / "m.mp4", "--scale", "2"])
    assert code == 2 and msg.startswith("--scale 2: expected a factor in (0, 1]")


def test_every_command_creates_its_output_folder(mini, tmp_path):
    shot = mini.shot_path
    new = tmp_path / "new"
    assert _run(["movie", shot, "-o", f"{new / 'm'}/", "--format", "gif", "--scale", "1"])[0] == 0
    assert (new / "m" / "mini.preview.gif").is_file()
    (new / "m2").mkdir()  # an existing folder without the trailing slash
    assert _run(["movie", shot, "-o", new / "m2", "--format", "gif", "--scale", "1"])[0] == 0
    assert (new / "m2" / "mini.preview.gif").is_file()
    code, msg = _run(["movie", shot, "-o", new / "m3", "--format", "gif"])  # neither: a file name
    assert code == 2 and "unknown movie suffix ''; name it m3.gif" in msg
    assert not (new / "m3").exists()
    assert _run(["sheet", shot, "-o", new / "s" / "x.png", "--frames", "0-3"])[0] == 0
    assert (new / "s" / "x.png").is_file()
    assert _run(["timesheet", shot, "-o", f"{new / 't'}/"])[0] == 0
    assert (new / "t" / "mini.xdts").is_file()
    assert _run(["graphs", shot, "-o", new / "g"])[0] == 0
    assert list((new / "g").glob("mini_*.png"))
    from sakuga_render.cli import main

    assert main(["plan", str(shot), "-o", str(new / "p" / "mini.plan.json")]) == 0
    assert (new / "p" / "mini.plan.json").is_file()
    assert main(["plan", str(shot), "-o", f"{new / 'q'}/", "--format", "csv"]) == 0
    assert (new / "q" / "mini.plan.csv").read_text().startswith("frame,")
    assert main(["plan", str(shot), "-o", str(new / "q")]) == 0  # now an existing folder
    assert (new / "q" / "mini.plan.json").is_file()


def test_mp4_is_bt709_tv_range_and_tagged(tmp_path):
    """issue 18: (224, 75, 92) must not turn into (235, 90, 89) in players (BT.601 guessed)."""
    import subprocess

    exe = movie.ffmpeg_exe()
    assert exe is not None  # the imageio-ffmpeg wheel is a dependency
    path = tmp_path / "flat.mp4"
    w = movie._mp4_writer(path)
    frame = np.zeros((64, 64, 3), np.uint8)
    frame[:] = (224, 75, 92)
    for _ in range(4):
        w.append_data(frame)
    w.close()
    info = subprocess.run([exe, "-hide_banner", "-i", str(path)], capture_output=True,
                          text=True).stderr
    assert "yuv420p(tv, bt709, progressive)" in info, info  # matrix, primaries, transfer: bt709
    raw = subprocess.run([exe, "-v", "error", "-i", str(path), "-frames:v", "1", "-f", "rawvideo",
                          "-pix_fmt", "yuv420p", "-"], capture_output=True, check=True).stdout
    y, cb, cr = (np.frombuffer(raw, np.uint8)[a:b].astype(float).mean()
                 for a, b in ((0, 4096), (4096, 5120), (5120, 6144)))
    r, g, b = 224 / 255, 75 / 255, 92 / 255
    ey = 0.2126 * r + 0.7152 * g + 0.0722 * b  # BT.709 luma; BT.601 would give Y 120
    assert abs(y - (16 + 219 * ey)) < 1.5
    assert abs(cb - (128 + 224 * (b - ey) / 1.8556)) < 1.5
    assert abs(cr - (128 + 224 * (r - ey) / 1.5748)) < 1.5


def test_graphs_eye_rows_merge_only_when_in_sync_and_arc_plot(mini, tmp_path):
    from sakuga_render.review import arc

    group = next(g for g in graphs.channel_groups(mini.plan, mini.rig) if g.name == "eyes")
    shown, merged = graphs._rows(group)
    assert len(shown) == 1 and len(merged) == 1
    eye_r = group.channels[1]
    wink = graphs.ChannelGroup("eyes", (group.channels[0], type(eye_r)(
        eye_r.target, eye_r.role, np.ones_like(eye_r.values), eye_r.shapes, eye_r.levels)))
    assert len(graphs._rows(wink)[0]) == 2  # a wink: two rows
    # the arc: one point per frame; the spacing fractions run from 0 to 1 in order
    part = arc.arc_point(mini.rig, mini.smooth)
    path = arc.arc_path(mini.rig, mini.plan, part)
    assert path.shape == (mini.plan.n_frames, 2) and np.isfinite(path).all()
    starts = [int(f) for f in np.flatnonzero(mini.plan.time_map.starts)]
    a, b = mini.plan.time_map.keys[:2]
    inside = [f for f in starts if a <= f <= b]
    fr = arc.spacing_fractions(path, inside, a, b)
    assert fr[0] == 0.0 and abs(fr[-1] - 1.0) < 1e-9 and fr == sorted(fr)
    out, used = arc.write_arc(mini.rig, mini.plan, mini.smooth, tmp_path / "arc.png")
    assert used == part
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] == 1200
    with pytest.raises(OutputError, match=r"--arc 'hnd' is not a part of the rig"):
        arc.arc_point(mini.rig, mini.smooth, "hnd")
    assert _run(["graphs", mini.shot_path, "-o", tmp_path / "g", "--arc"])[0] == 0
    assert (tmp_path / "g" / "mini_arc.png").is_file()



def test_sheet_box_is_what_the_camera_shows(sample_shot):
    """A panning camera moves the character in the frame: the sheet's box follows it there."""
    from sakuga_render.camera import camera_values, view_matrix

    opened = sample_shot("pan")
    rig, plan = opened.renderable_rig(), opened.plan
    canvas = (rig.canvas.width, rig.canvas.height)
    frames = [0, plan.n_frames - 1]
    x0, y0, x1, y1 = sheet.character_box(rig, [plan], frames, pad=0.0)
    seen = []
    for f in frames:
        view = view_matrix(camera_values(plan.values_at(f)), canvas)
        assert not np.allclose(view, np.eye(3)) or f == 0
        for part in rig.pose(plan.values_at(f), None, plan.shapes_at(f)).parts:
            w, h = rig.drawing_size(part)
            seen.append((view @ part.matrix @ np.array([w / 2, h / 2, 1.0]))[:2])
    seen = np.clip(np.array(seen), 0, canvas)
    assert np.all(seen[:, 0] >= x0 - 1) and np.all(seen[:, 0] <= x1 + 1)
    assert np.all(seen[:, 1] >= y0 - 1) and np.all(seen[:, 1] <= y1 + 1)


def test_sheet_words_of_layers_are_drawing_numbers():
    tracks = [timesheet.Track("hair", ("1", "1", "2")),
              timesheet.Track("mouth", ("1", "3", "3"), ("mouth_open",))]
    assert sheet._feature_words(tracks, 0) == [("hair 1", True), ("mouth closed", True)]
    assert sheet._feature_words(tracks, 1) == [("hair 1", False), ("mouth open", True)]
    assert sheet._feature_words(tracks, 2) == [("hair 2", True), ("mouth open", False)]


def test_sheet_frames_out_of_order_each_show_their_own_drawing(mini, tmp_path):
    frames = [8, 3, 20, 6, 4, 3]
    res = sheet.write_sheet(mini.rig, mini.plan, mini.smooth, tmp_path / "s.png", frames,
                            scale=1.0, columns=6, crop="canvas")
    img = _rgb(res.path)
    w, h = res.cell_size
    for f, ((tx, ty), (bx, by)) in zip(frames, res.cells):
        alone = movie.FrameRenderer(mini.rig, mini.plan, (w, h))  # a fresh renderer per frame
        assert np.array_equal(img[by:by + h, bx:bx + w], alone.rgb(f)), f
        smooth = movie.FrameRenderer(mini.rig, mini.smooth, (w, h))
        assert np.array_equal(img[ty:ty + h, tx:tx + w], smooth.rgb(f)), f
