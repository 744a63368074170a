"""The CLI end to end: real renders into temporary folders, and bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from sakuga_render.cli import main

from rigkit import frames_in, mini_character, run


def test_render_writes_png_and_exr_sequences(tmp_path):
    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "out"
    code, stdout, stderr = run("render", shot, "--out", out)
    assert code == 0, stderr
    pngs = sorted(p.name for p in out.glob("*.png"))
    exrs = sorted(p.name for p in out.glob("*.exr"))
    assert pngs == [f"mini.{i:04d}.png" for i in range(24)]
    assert exrs == [f"mini.{i:04d}.exr" for i in range(24)]
    assert "rendered 24 frames" in stdout and "48 files" in stdout
    with Image.open(out / "mini.0000.png") as im:
        assert im.mode == "RGBA" and im.size == (64, 48)
    assert not list(out.glob(".*"))  # no temporary files left


def test_rig_and_motion_without_a_shot(tmp_path):
    rig, motion, _ = mini_character(tmp_path / "rig")
    code, stdout, stderr = run("render", rig, motion, "--out", tmp_path / "o", "--format", "png",
                               "--frames", "2-4", "--quiet")
    assert code == 0, stderr
    assert stdout == ""
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == \
        [f"m.{i:04d}.png" for i in (2, 3, 4)] + ["m.manifest.json"]


def test_frame_range_equals_full_render_and_is_deterministic(tmp_path):
    _, _, shot = mini_character(tmp_path / "rig")
    assert main(["render", str(shot), "--out", str(tmp_path / "full"), "--quiet"]) == 0
    assert main(["render", str(shot), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert main(["render", str(shot), "--out", str(tmp_path / "part"), "--frames", "7-13",
                 "--quiet"]) == 0
    for f in frames_in(tmp_path / "part"):
        assert f.read_bytes() == (tmp_path / "full" / f.name).read_bytes(), f.name
    assert len(frames_in(tmp_path / "full")) == 48
    for f in frames_in(tmp_path / "full"):
        assert f.read_bytes() == (tmp_path / "again" / f.name).read_bytes(), f.name


def test_held_frames_are_identical_and_smooth_frames_differ(tmp_path):
    _, _, shot = mini_character(tmp_path / "rig")
    main(["render", str(shot), "--out", str(tmp_path / "s"), "--format", "png", "--quiet"])
    main(["render", str(shot), "--out", str(tmp_path / "m"), "--format", "png", "--smooth",
          "--quiet"])
    sak = [(tmp_path / "s" / f"mini.{i:04d}.png").read_bytes() for i in range(24)]
    smo = [(tmp_path / "m" / f"mini.{i:04d}.png").read_bytes() for i in range(24)]
    assert len(set(sak)) < len(set(smo))
    # frames 0-2 are the first key's hold on 3s
    assert sak[0] == sak[1] == sak[2]


def test_plan_json_and_csv(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    assert main(["plan", str(shot)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["schema"] == "sakuga_render.plan" and len(doc["frames"]) == 24
    assert doc["frames"][0]["key"] is True and doc["frames"][0]["exposure"] == "key"
    assert set(doc["frames"][0]) >= {"frame", "body_time", "drawing", "key", "mouth_open",
                                     "eye_l_open", "eye_r_open"}
    assert main(["plan", str(shot), "--format", "csv", "-o", str(tmp_path / "p.csv")]) == 0
    lines = (tmp_path / "p.csv").read_text().splitlines()
    assert lines[0].startswith("frame,body_time,drawing,key,exposure,mouth_open:value")
    assert len(lines) == 25


def test_help_for_every_command():
    for args in (["--help"], ["render", "--help"], ["plan", "--help"]):
        code, out, err = run(*args)
        assert code == 0 and "usage: sakuga-render" in out


def _parsers(parser, path=()):
    """Every parser of the command line with its command path: ``((), main), (("render",), p)...``"""
    import argparse

    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def test_every_help_shows_one_example_that_parses():
    """issue 29: `--help` of each command ends with one example, of that command, whose
    options all exist (a renamed option makes it fail)."""
    import shlex

    from sakuga_render.cli import build_parser

    seen = []
    for path, parser in _parsers(build_parser()):
        help_text = parser.format_help()
        assert help_text.count("\nexample:\n") == 1, path
        example = help_text.rpartition("example:\n")[2].strip()
        first = example.split(" && ")[-1] if not path else example
        argv = shlex.split(first)
        assert argv[0] == "sakuga-render", (path, example)
        assert argv[1:1 + len(path)] == list(path) or not path, (path, example)
        parsed = build_parser().parse_args(argv[1:])  # SystemExit(2) on an unknown option
        assert parsed.func is not None
        seen.append(" ".join(path))
    assert {"render", "plan", "sheet", "movie", "timesheet", "review", "graphs", "sample",
            "live2d convert", "live2d plan", "spine render", "spine plan", "export-spine",
            "farm", "import"} <= set(seen)


@pytest.mark.parametrize("breakage,needle", [
    (lambda p: p.write_text('{"schema": "sakuga_render.rig",\n "version": 1,,}'),
     "invalid JSON at line 2, column 15: Expecting property name"),
    (lambda p: p.write_text(p.read_text().replace('"parent": "root"', '"parent": "rooot"')),
     "bones[1].parent 'rooot' is not a bone (bones: root, arm); did you mean 'root'?"),
    (lambda p: p.write_text(p.read_text().replace('"image": "body.png"', '"image": "bdy.png"')),
     "parts[0].image image 'bdy.png' does not exist"),
    (lambda p: (p.parent / "body.png").write_bytes(b"GIF89a broken"), "is not a readable image"),
    (lambda p: p.parent.joinpath("m.motion.json").write_text(
        p.parent.joinpath("m.motion.json").read_text().replace('"value": -120', '"value": NaN')),
     "channels[0].keys[1].value is nan, expected a finite number"),
    (lambda p: p.parent.joinpath("m.motion.json").write_text(
        p.parent.joinpath("m.motion.json").read_text().replace('"bezier"', '"bezzier"', 1)),
     "channels[0].keys[0].interp is 'bezzier'"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, breakage, needle):
    rig, _, shot = mini_character(tmp_path / "rig")
    breakage(rig)
    out = tmp_path / "out"
    code, stdout, stderr = run("render", shot, "--out", out)
    assert code == 2
    assert stderr.count("\n") == 1 and "Traceback" not in stderr
    assert needle in stderr
    assert stderr.startswith("sakuga-render: error: ")
    assert not out.exists()


@pytest.mark.parametrize("args,needle", [
    (["--format", "tiff"], "--format: unknown format 'tiff'; choose from png, exr"),
    (["--frames", "20-40"], "--frames 20-40 is outside the shot (frames 0-23)"),
    (["--koma", "0"], "--koma 0: koma is the frames each drawing is held, an integer >= 1"),
    (["--tame", "1"], "--tame 1: a tame strength must be > 1"),
    (["--keys", "0,30"], "key 30 is outside the shot (frames 0-23)"),
    (["--scale", "2"], "--scale 2: expected a factor in (0, 1]"),
])
def test_bad_flags(tmp_path, args, needle):
    _, _, shot = mini_character(tmp_path / "rig")
    code, _, stderr = run("render", shot, "--out", tmp_path / "out", *args)
    assert code == 2 and needle in stderr and stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_unwritable_output_folder(tmp_path):
    _, _, shot = mini_character(tmp_path / "rig")
    (tmp_path / "file").write_text("x")
    code, _, stderr = run("render", shot, "--out", tmp_path / "file")
    assert code == 2 and "exists and is not a folder" in stderr


def test_jobs_and_link_give_identical_frames(tmp_path):
    _, _, shot = mini_character(tmp_path / "rig")
    for name, extra in (("j1", ["--jobs", "1"]), ("j2", ["--jobs", "2"]),
                        ("ln", ["--jobs", "1", "--link", "--format", "png"])):
        assert main(["render", str(shot), "--out", str(tmp_path / name), "--quiet", *extra]) == 0
    j1 = frames_in(tmp_path / "j1")
    assert [p.name for p in j1] == [p.name for p in frames_in(tmp_path / "j2")]
    for p in j1:
        assert p.read_bytes() == (tmp_path / "j2" / p.name).read_bytes(), p.name
        if p.suffix == ".png":
            assert p.read_bytes() == (tmp_path / "ln" / p.name).read_bytes()
    # held frames are hard links of the run's first frame
    assert (tmp_path / "ln" / "mini.0001.png").stat().st_ino == \
        (tmp_path / "ln" / "mini.0000.png").stat().st_ino


def test_a_linked_frame_range_starting_inside_a_hold_writes_the_whole_renders_bytes(tmp_path):
    """With --link every frame of a hold is the file of the hold's first frame: a range that
    starts inside the hold writes that file's bytes (its EXR carries the hold's first frame
    number, `render.header_frame`), as the whole render does."""
    _, _, shot = mini_character(tmp_path / "rig")
    whole = tmp_path / "whole"
    assert main(["render", str(shot), "--out", str(whole), "--quiet", "--link"]) == 0
    inside = [i for i in range(1, 20) if (whole / f"mini.{i:04d}.png").stat().st_ino ==
              (whole / f"mini.{i - 1:04d}.png").stat().st_ino]
    assert inside, "the mini character holds drawings"
    for a in inside[:3]:
        part = tmp_path / f"from{a}"
        assert main(["render", str(shot), "--out", str(part), "--quiet", "--link",
                     "--frames", f"{a}-{a + 3}"]) == 0
        for i in range(a, a + 4):
            for ext in ("png", "exr"):
                name = f"mini.{i:04d}.{ext}"
                assert (part / name).read_bytes() == (whole / name).read_bytes(), name


def test_forked_and_spawned_workers_write_the_same_bytes(tmp_path, monkeypatch):
    """Workers are forked (inheriting the decoded part images) where that is safe: a fresh
    command-line process on Linux. Spawned otherwise (another thread running, or a library with
    its own thread pool already imported, as OpenCV is in this test process): the files are the
    same."""
    import threading

    from sakuga_render import render as render_mod

    _, _, shot = mini_character(tmp_path / "rig")
    fresh = subprocess.run([sys.executable, "-c", "from sakuga_render.render import start_method;"
                            "print(start_method())"], capture_output=True, text=True, check=True)
    assert fresh.stdout.strip() == ("fork" if sys.platform == "linux" else "spawn")
    import cv2  # noqa: F401 - imported here: a forked worker could not use its thread pool

    assert render_mod.start_method() == "spawn"
    monkeypatch.setattr(render_mod, "FORK_UNSAFE_MODULES", ())
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert render_mod.start_method() == "spawn"  # never fork a process with threads
    finally:
        stop.set()
        other.join()
    monkeypatch.undo()
    forked = subprocess.run([sys.executable, "-m", "sakuga_render.cli", "render", str(shot),
                             "--out", str(tmp_path / "fork"), "--quiet", "--jobs", "2"],
                            capture_output=True, text=True)
    assert forked.returncode == 0, forked.stderr
    assert main(["render", str(shot), "--out", str(tmp_path / "spawn"), "--quiet",
                 "--jobs", "2"]) == 0
    files = frames_in(tmp_path / "fork")
    assert files and [p.name for p in files] == [p.name for p in frames_in(tmp_path / "spawn")]
    for p in files:
        assert p.read_bytes() == (tmp_path / "spawn" / p.name).read_bytes(), p.name


def test_held_exr_frames_carry_their_own_frame_number(tmp_path):
    import OpenImageIO as oiio

    _, _, shot = mini_character(tmp_path / "rig")
    assert main(["render", str(shot), "--out", str(tmp_path / "o"), "--format", "exr",
                 "--frames", "0-2", "--quiet", "--jobs", "1"]) == 0
    pixels = []
    for i in range(3):
        inp = oiio.ImageInput.open(str(tmp_path / "o" / f"mini.{i:04d}.exr"))
        assert inp.spec().get_int_attribute("sakuga:frame") == i
        pixels.append(inp.read_image("float"))
        inp.close()
    assert np.array_equal(pixels[0], pixels[2])  # one held drawing


def test_live2d_motion_through_the_main_commands(tmp_path):
    from live2d_kit import talking_motion, write

    src = write(tmp_path / "talk.motion3.json", talking_motion(fps=30))
    code, out, err = run("live2d", "convert", src, "-o", tmp_path / "out.motion3.json", "--koma", "2")
    assert code == 0, err
    assert json.loads((tmp_path / "out.motion3.json").read_text())["Version"] == 3
    assert "warning" in err  # the kit writes wrong meta counts on purpose
    code, out, err = run("plan", src, "--format", "csv")
    assert code == 0, err
    assert out.splitlines()[0].startswith("frame,body_time,drawing,key,exposure,ParamMouthOpenY:value")
    code, out, err = run("graphs", src, "-o", tmp_path / "graphs", "--quiet")
    assert code == 0, err
    assert {p.name for p in (tmp_path / "graphs").iterdir()} >= {"talk_mouth.png", "talk_eyes.png"}
    code, out, err = run("render", src, "--out", tmp_path / "frames")
    assert code == 2 and "a motion3.json has no model to draw" in err
    assert not (tmp_path / "frames").exists()
    code, out, err = run("plan", src, "--mouth", "ParamMouthOpen")
    assert code == 2 and err.count("\n") == 1 and "ParamMouthOpenY" in err


def test_live2d_model_flag_through_plan_and_refused_for_a_rig(tmp_path):
    from live2d_kit import lip_sync_motion, model3, write

    src = write(tmp_path / "vowel.motion3.json", lip_sync_motion())
    model = tmp_path / "m.model3.json"
    model.write_text(json.dumps(model3()), encoding="utf-8")
    code, out, err = run("plan", src, "--model", model, "--format", "csv")
    assert code == 0, err
    assert "ParamA:value" in out.splitlines()[0] and "ParamMouthOpenY:value" not in out
    _, _, shot = mini_character(tmp_path / "rig")
    code, out, err = run("plan", shot, "--model", model)
    assert code == 2 and err.count("\n") == 1 and "--model" in err


def test_version_and_python_dash_m():
    """issue 18: ``sakuga-render --version`` and ``python -m sakuga_render``."""
    import re
    import tomllib
    from pathlib import Path

    import sakuga_render

    root = Path(__file__).resolve().parents[1]
    version = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    assert sakuga_render.__version__ == version
    r = subprocess.run([sys.executable, "-m", "sakuga_render", "--version"], capture_output=True,
                       text=True, cwd=root)
    assert r.returncode == 0 and r.stdout == f"sakuga-render {version}\n"
    r = subprocess.run([sys.executable, "-m", "sakuga_render", "plan", "--help"],
                       capture_output=True, text=True, cwd=root)
    assert r.returncode == 0 and re.search(r"usage: sakuga-render plan", r.stdout)


def test_start_number_shifts_the_file_numbers_only(tmp_path, capsys):
    """issue 18: ``--start-number 1`` for tools that count frames from 1 (Blender)."""
    _, _, shot = mini_character(tmp_path / "rig")
    assert main(["render", str(shot), "--out", str(tmp_path / "a"), "--frames", "0-3",
                 "--format", "png", "--quiet", "--jobs", "1"]) == 0
    assert main(["render", str(shot), "--out", str(tmp_path / "b"), "--frames", "0-3",
                 "--format", "png", "--quiet", "--jobs", "1", "--start-number", "1"]) == 0
    names = sorted(p.name for p in (tmp_path / "b").glob("*.png"))
    assert names == [f"mini.{i:04d}.png" for i in range(1, 5)]
    for i in range(4):
        assert (tmp_path / "b" / f"mini.{i + 1:04d}.png").read_bytes() == \
            (tmp_path / "a" / f"mini.{i:04d}.png").read_bytes()
    assert main(["render", str(shot), "--out", str(tmp_path / "c"), "--start-number", "-1"]) == 2
    assert "--start-number -1: expected an integer >= 0" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def _stderr_on_a_terminal(argv, cwd) -> tuple[int, str]:
    """Run the CLI with stderr on a pseudo-terminal (as in a shell): (exit code, what it shows)."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    proc = subprocess.Popen([sys.executable, "-m", "sakuga_render.cli", *map(str, argv)],
                            cwd=cwd, stdout=subprocess.DEVNULL, stderr=follower)
    os.close(follower)
    shown = b""
    while True:
        try:
            chunk = os.read(leader, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        shown += chunk
    os.close(leader)
    return proc.wait(), shown.decode("utf-8", "replace")


def test_review_steps_show_progress_on_a_terminal_only(tmp_path):
    """issue 29: graphs, sheet and movie show the render's tqdm bar on a terminal; nothing with
    --quiet or when stderr is a pipe."""
    _, _, shot = mini_character(tmp_path / "in")
    sheet = ["sheet", shot, "--frames", "0-3", "-o", tmp_path / "s.png"]
    # the sheet: two cells (smooth, sakuga) per frame; the movie: a frame each
    for argv, bar in ((sheet, "sheet:"), (["graphs", shot, "-o", tmp_path / "g"], "graphs:"),
                      (["movie", shot, "-o", tmp_path / "m.gif", "--scale", "0.5"], "movie:")):
        code, shown = _stderr_on_a_terminal(argv, tmp_path)
        assert code == 0 and bar in shown, (argv, shown)
        assert argv is not sheet or "/8 [" in shown
    assert _stderr_on_a_terminal([*sheet, "--quiet"], tmp_path) == (0, "")
    assert run(*sheet)[::2] == (0, "")  # stderr a pipe: no bar
