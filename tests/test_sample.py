"""``sakuga-render sample DIR``: the sample character anywhere, from a checkout or the wheel's data."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image


from rigkit import ROOT
from rigkit import cli as _cli


def _png(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


def test_sample_is_a_self_contained_folder_that_renders_anywhere(tmp_path, capsys):
    code, said, err = _cli(["sample", tmp_path / "d"], capsys)
    assert (code, err) == (0, "")
    hana = tmp_path / "d" / "hana"
    assert f"sakuga-render render {hana / 'wave.shot.json'} --out {tmp_path / 'd' / 'out'}/wave" \
        in said
    names = sorted(p.name for p in hana.iterdir())
    assert names == ["dialogue.wav", "look.motion.json", "look.shot.json", "look.wav", "look_shout.wav",
                     "pan.motion.json", "pan.rig.json", "pan.shot.json", "parts",
                     "rig.json", "talk.shot.json", "wave.motion.json", "wave.shot.json"]
    assert sorted(p.name for p in (hana / "parts").iterdir()) == sorted(
        p.name for p in (ROOT / "sample_parts").iterdir() if p.suffix in (".png", ".md"))
    assert json.loads((hana / "rig.json").read_text())["image_root"] == "parts"
    assert [b["image"] for b in json.loads((hana / "pan.shot.json").read_text())["background"]] \
        == ["parts/bg_far.png", "parts/bg_near.png"]
    # copied anywhere (no rigs/ folder above it), it still renders, the same pixels as the repo's
    moved = shutil.copytree(hana, tmp_path / "elsewhere" / "copy")
    for shot, out in ((moved / "wave.shot.json", "a"), (ROOT / "rigs" / "hana" / "wave.shot.json",
                                                        "b")):
        assert _cli(["render", shot, "--out", tmp_path / out, "--frames", "21-22", "--scale",
                     "0.25", "--format", "png", "--quiet", "--jobs", "1"], capsys)[:3:2] == (0, "")
    for f in ("wave.0021.png", "wave.0022.png"):
        assert np.array_equal(_png(tmp_path / "a" / f), _png(tmp_path / "b" / f))
    assert _cli(["plan", moved / "pan.shot.json", "-o", tmp_path / "pan.json"], capsys)[0] == 0
    assert _cli(["plan", moved / "talk.shot.json", "-o", tmp_path / "talk.json"], capsys)[0] == 0


def test_sample_refuses_a_folder_in_use(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "mine.txt").write_text("keep")
    code, _, err = _cli(["sample", tmp_path / "d"], capsys)
    assert code == 2 and err == (f"sakuga-render: error: {tmp_path / 'd'} is not empty; give a new "
                                 "or empty folder, or --force to write the sample's files (hana/) "
                                 "into it\n")
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == ["mine.txt"]
    (tmp_path / "f").write_text("x")
    code, _, err = _cli(["sample", tmp_path / "f"], capsys)
    assert code == 2 and "is a file; give a folder for the sample" in err
    # --force writes the sample beside what is there, and replaces only the sample's own files
    (tmp_path / "d" / "hana").mkdir()
    (tmp_path / "d" / "hana" / "rig.json").write_text("{}")
    assert _cli(["sample", tmp_path / "d", "--force", "--quiet"], capsys) == (0, "", "")
    assert (tmp_path / "d" / "mine.txt").read_text() == "keep"
    assert json.loads((tmp_path / "d" / "hana" / "rig.json").read_text())["name"] == "hana"


def test_the_built_package_carries_the_sample(tmp_path):
    """What the wheel holds (setuptools' build_py as pyproject.toml configures it, with
    tools/sample_build.py: what `pip wheel .` runs): the sample's data inside the package;
    `sample` from that package, run from an unrelated folder, renders."""
    lib = tmp_path / "lib"
    build = subprocess.run(
        [sys.executable, "-c", "from setuptools import setup; setup()", "-q", "build_py",
         "--build-lib", str(lib)], cwd=ROOT, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    data = lib / "sakuga_render" / "sample_data"
    assert sorted(p.name for p in (data / "hana").iterdir()) == sorted(
        p.name for p in (ROOT / "rigs" / "hana").iterdir() if p.suffix in (".json", ".wav"))
    assert (data / "parts" / "mouth_open.png").read_bytes() == \
        (ROOT / "sample_parts" / "mouth_open.png").read_bytes()
    cwd = tmp_path / "unrelated"
    cwd.mkdir()
    env = {**os.environ, "PYTHONPATH": str(lib)}
    run = subprocess.run(
        [sys.executable, "-c", "import sakuga_render.sample as s, sys; print(s.__file__); "
         "from sakuga_render.cli import main; sys.exit(main(sys.argv[1:]))", "sample", "d"],
        cwd=cwd, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[0] == str(lib / "sakuga_render" / "sample.py")
    render = subprocess.run(
        [sys.executable, "-m", "sakuga_render", "render", "d/hana/wave.shot.json", "--out", "o",
         "--frames", "0-1", "--scale", "0.125", "--format", "png", "--quiet", "--jobs", "1"],
        cwd=cwd, env=env, capture_output=True, text=True)
    assert render.returncode == 0, render.stderr
    assert sorted(p.name for p in (cwd / "o").glob("*.png")) == ["wave.0000.png", "wave.0001.png"]
