"""Robustness: resume, refusing another shot's folder, interrupts, I/O errors, fuzzed documents."""

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sakuga_render import rig as rig_module
from sakuga_render.cli import main
from sakuga_render.errors import SakugaError
from sakuga_render.io import atomic
from sakuga_render.motion import load_motion
from sakuga_render.plan import build_plan
from sakuga_render.render import render_frame
from sakuga_render.cutout import open_rig
from sakuga_render.shot import load_shot

from rigkit import mini_character

ROOT = Path(__file__).resolve().parent.parent
SHOT = ROOT / "rigs" / "hana" / "wave.shot.json"


def frames_in(folder):
    return sorted(p for p in folder.iterdir() if p.suffix in (".png", ".exr"))


def test_resume_skips_complete_frames_and_matches_a_full_render(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    full, part = tmp_path / "full", tmp_path / "part"
    assert main(["render", str(shot), "--out", str(full), "--quiet", "--jobs", "1"]) == 0
    assert main(["render", str(shot), "--out", str(part), "--quiet", "--jobs", "1"]) == 0
    # as if interrupted: some frames missing, and a stale temporary file left by a kill
    for i in (5, 6, 7, 20):
        (part / f"mini.{i:04d}.png").unlink()
    (part / ".mini.0005.tmp999.png").write_bytes(b"partial")
    assert main(["render", str(shot), "--out", str(part), "--jobs", "1", "--resume"]) == 0
    out = capsys.readouterr().out
    assert "rendered 4 frames" in out and "20 already complete" in out
    assert [p.name for p in frames_in(part)] == [p.name for p in frames_in(full)]
    for p in frames_in(full):
        assert p.read_bytes() == (part / p.name).read_bytes()
    assert not list(part.glob(".*"))


def test_resume_with_changed_settings_renders_again(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "o"
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--format", "png"]) == 0
    before = {p.name: p.read_bytes() for p in frames_in(out)}
    assert main(["render", str(shot), "--out", str(out), "--format", "png", "--resume",
                 "--koma", "2"]) == 0
    captured = capsys.readouterr()
    assert "the inputs or settings changed since the last render" in captured.err
    assert "rendered 24 frames" in captured.out
    assert {p.name: p.read_bytes() for p in frames_in(out)} != before
    manifest = json.loads((out / "mini.manifest.json").read_text())
    assert manifest["completed"] == [[0, 23]] and manifest["frames"] == [0, 23]


def test_folder_with_another_shots_frames_is_refused_unless_forced(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "o"
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--format", "png"]) == 0
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--name", "other"]) == 2
    err = capsys.readouterr().err
    assert err == (f"sakuga-render: error: {out}: holds another shot's frames (mini.####.png); "
                   "choose another --out, or add --force to render into it anyway\n")
    assert not list(out.glob("other.*"))
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--name", "other",
                 "--force", "--format", "png"]) == 0
    assert len(list(out.glob("other.*.png"))) == 24


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_interrupt_stops_cleanly_and_resume_completes(tmp_path, sig, code):
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "sakuga_render.cli", "render", str(SHOT), "--out", str(out),
           "--format", "png", "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(out.glob("*.png"))) < 6:
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "interrupted; complete frames are kept: run the same command with --resume" in err
    assert "Traceback" not in err
    done = frames_in(out)
    assert 0 < len(done) < 101
    assert not list(out.glob(".*"))  # no temporary (partial) file remains
    manifest = json.loads((out / "wave.manifest.json").read_text())
    recorded = {f for a, b in manifest["completed"] for f in range(a, b + 1)}
    assert recorded == {int(p.name.split(".")[1]) for p in done}
    # resume finishes the shot; the result equals frames of a render never interrupted
    res = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert len(frames_in(out)) == 101
    ref = tmp_path / "ref"
    assert main(["render", str(SHOT), "--out", str(ref), "--format", "png", "--quiet",
                 "--frames", "40-50"]) == 0
    for p in frames_in(ref):
        assert p.read_bytes() == (out / p.name).read_bytes(), p.name


def test_disk_full_is_one_line_and_leaves_no_partial_file(tmp_path, monkeypatch, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    real_open = open
    calls = {"n": 0}

    class Full:
        def __init__(self, f):
            self.f = f

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            raise OSError(28, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.f.close()

    def fake_open(path, mode="r", *a, **k):
        f = real_open(path, mode, *a, **k)
        calls["n"] += 1
        return Full(f) if "w" in mode and calls["n"] == 3 else f

    monkeypatch.setattr(atomic, "open", fake_open, raising=False)
    out = tmp_path / "o"
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--format", "png",
                 "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("sakuga-render: error: ") and "cannot write: No space left on device" in err
    bad = err.split("error: ")[1].split(": cannot write")[0]
    assert not Path(bad).exists()  # the frame that failed was not left half-written
    assert not list(out.glob(".*"))


def test_output_folder_that_cannot_be_created(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    assert main(["render", str(shot), "--out", "/proc/sakuga-no-such/out", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "cannot create the output folder" in err and err.count("\n") == 1


def test_decompression_bomb_guard(tmp_path, monkeypatch):
    rig, _, _ = mini_character(tmp_path / "rig")
    monkeypatch.setattr(rig_module, "MAX_IMAGE_PIXELS", 100)
    with pytest.raises(SakugaError, match=r"image 'body.png' is 20x30 pixels, over the limit of "
                                          r"100 pixels; scale it down"):
        open_rig(rig)


# -- fuzzing: only the project's own errors escape; valid documents render --------------

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=6),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids, max_size=3),
    max_leaves=6)


def paths_of(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from paths_of(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from paths_of(v, prefix + (i,))


@st.composite
def mutated(draw, doc):
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in paths_of(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "delete", "add", "number"]))
        key = path[-1]
        if action == "replace":
            parent[key] = draw(JSON_VALUES)
        elif action == "delete":
            del parent[key]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(JSON_VALUES)
        elif isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            parent[key] = draw(st.sampled_from([0, -1, 1e9, -1e9, 0.5, math.nan, math.inf, 3]))
    return doc


@pytest.fixture(scope="module")
def mini_docs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    rig, motion, shot = mini_character(folder)
    return folder, {n: json.loads(p.read_text()) for n, p in
                    (("rig", rig), ("motion", motion), ("shot", shot))}


def load_and_render(folder, docs):
    for name, doc in docs.items():
        text = json.dumps(doc, allow_nan=True)
        (folder / {"rig": "rig.json", "motion": "m.motion.json", "shot": "m.shot.json"}[name]
         ).write_text(text)
    shot = load_shot(folder / "m.shot.json")
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    plan = build_plan(shot.name, rig, motion, shot.settings)
    for f in {0, plan.n_frames // 2, plan.n_frames - 1}:
        img = render_frame(rig, plan, f)
        assert img.shape == (rig.canvas.height, rig.canvas.width, 4)
    return plan


@pytest.mark.parametrize("which", ["rig", "motion", "shot"])
def test_fuzzed_documents_raise_only_project_errors(mini_docs, tmp_path_factory, which):
    folder, docs = mini_docs
    work = tmp_path_factory.mktemp(f"fuzz-{which}")
    for p in folder.glob("*.png"):
        os.link(p, work / p.name)

    @settings(max_examples=int(os.environ.get("SAKUGA_FUZZ_EXAMPLES", "120")), deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(mutated(docs[which]))
    def run(doc):
        try:
            load_and_render(work, {**docs, which: doc})
        except SakugaError as exc:
            assert "\n" not in str(exc)

    run()


def test_valid_documents_render(mini_docs, tmp_path):
    folder, docs = mini_docs
    for p in folder.glob("*.png"):
        os.link(p, tmp_path / p.name)
    plan = load_and_render(tmp_path, docs)
    assert plan.n_frames == 24 and np.all(np.isfinite(plan.time_map.tau))


def test_killed_render_resumes_to_the_same_frames(tmp_path):
    """SIGKILL (no chance to clean up) at some moment, then --resume: same files as a full render."""
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "sakuga_render.cli", "render", str(SHOT), "--out", str(out),
           "--format", "png,exr", "--jobs", "2", "--quiet", "--scale", "0.5"]
    proc = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(out.glob("*.png"))) < 20:
        time.sleep(0.02)
    proc.kill()
    proc.wait(timeout=30)
    # whatever is visible under a frame name is a whole file (temporaries are hidden names)
    for p in frames_in(out):
        if p.suffix == ".png":
            with Image.open(p) as im:
                im.load()
    res = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert not list(out.glob(".*"))
    ref = tmp_path / "ref"
    assert main(["render", str(SHOT), "--out", str(ref), "--format", "png,exr", "--quiet",
                 "--scale", "0.5"]) == 0
    assert [p.name for p in frames_in(out)] == [p.name for p in frames_in(ref)]
    for p in frames_in(ref):
        assert p.read_bytes() == (out / p.name).read_bytes(), p.name
