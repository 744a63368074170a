"""Robustness: resume, refusing another shot's folder, interrupts, I/O errors, fuzzed documents."""

import copy
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import warnings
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

from rigkit import ROOT, WAVE, frames_in, mini_character

SHOT = WAVE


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

#: numbers no float can hold, integers past 2**53, Python's 4300-digit parsing limit
#: (a 5000-digit integer is written by its stand-in HUGE_LITERAL: Python cannot even repr it)
HUGE_LITERAL = "\x01five thousand digits"
HUGE_NUMBERS = st.sampled_from([10**400, -10**400, HUGE_LITERAL, 2**63, 2**53 + 1, -(2**64),
                                1e300, -1e308, 5e-324])
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | HUGE_NUMBERS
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
            parent[key] = draw(st.sampled_from([0, -1, 1e9, -1e9, 0.5, math.nan, math.inf, 3])
                               | HUGE_NUMBERS)
    return doc


@pytest.fixture(scope="module")
def mini_docs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    rig, motion, shot = mini_character(folder)
    return folder, {n: json.loads(p.read_text()) for n, p in
                    (("rig", rig), ("motion", motion), ("shot", shot))}


def load_and_render(folder, docs):
    for name, doc in docs.items():
        text = json.dumps(doc, allow_nan=True).replace(json.dumps(HUGE_LITERAL), "9" * 5000)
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


def _children(pid):
    """The process ids whose parent is ``pid`` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _alive(pid):
    """Whether ``pid`` runs (a zombie waiting to be reaped counts as dead)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_killed_render_resumes_to_the_same_frames(tmp_path):
    """SIGKILL (no chance to clean up) at some moment, then --resume: same files as a full render."""
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "sakuga_render.cli", "render", str(SHOT), "--out", str(out),
           "--format", "png,exr", "--jobs", "2", "--quiet", "--scale", "0.5"]
    proc = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(out.glob("*.png"))) < 20:
        time.sleep(0.02)
    workers = _children(proc.pid)
    proc.kill()
    proc.wait(timeout=30)
    # its workers die with it (they ignore SIGTERM; without the kernel's parent-death signal
    # they would wait forever on the result pipe)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert workers and not [w for w in workers if _alive(w)]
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


# -- issue 16: hostile inputs through the command line ---------------------------------------

def snapshot(folder):
    """Every file under ``folder`` with its bytes (to prove nothing was written or changed)."""
    return {p: p.read_bytes() for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def refused(tmp_path, capsys, argv, expected):
    """Run the CLI: exit 2, exactly ``expected`` on stderr (one line), nothing written."""
    before = snapshot(tmp_path)
    assert main([str(a) for a in argv]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"sakuga-render: error: {expected}\n"
    assert captured.out == ""
    assert snapshot(tmp_path) == before


def short_idat_png(w=20, h=30):
    from pngkit import pixel_data, png_bytes

    rgba = np.full((h, w, 4), 180)
    return png_bytes(rgba, 8, 6, data=pixel_data(rgba[: h // 3], 8))


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_image_whose_pixel_data_ends_early_is_refused_before_any_output(tmp_path, capsys, jobs):
    rig, _, shot = mini_character(tmp_path / "rig")
    (tmp_path / "rig" / "body.png").write_bytes(short_idat_png())
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out", "--jobs", jobs],
            f"{rig}: parts[0].image 'body.png' is not a readable image (the pixel data ends "
            "early, 810 of 2430 bytes); export it again as PNG")


@pytest.mark.parametrize("name,problem", [
    ("../escaped", "contains '/'"), ("a/b", "contains '/'"), ("..", "contains '..'"),
    ("a\tb", "contains the control character U+0009"), ("", "is empty"),
])
def test_frame_name_flag_may_not_leave_out(tmp_path, capsys, name, problem):
    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "work" / "out"
    refused(tmp_path, capsys, ["render", shot, "--out", out, "--name", name],
            SakugaError(f"--name '{name}' {problem}; give a plain file name such as "
                        "'wave'").args[0])
    assert not (tmp_path / "work").exists()


def test_shot_name_that_leaves_out_is_refused(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    doc = json.loads(shot.read_text())
    shot.write_text(json.dumps({**doc, "name": "../x"}))
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out"],
            f"{shot}: name '../x' contains '/'; give a plain file name such as 'wave'")


def test_a_default_name_that_is_not_a_file_name_is_refused(tmp_path, capsys):
    """A rig and a motion: the name comes from the motion's file name (here empty)."""
    rig, motion, _ = mini_character(tmp_path / "rig")
    hidden = motion.with_name(".m.motion.json")
    motion.rename(hidden)
    refused(tmp_path, capsys, ["render", rig, hidden, "--out", tmp_path / "out"],
            f"{rig.resolve()} + {hidden.resolve()}: the shot's name '' is empty; give a plain "
            "file name such as 'wave', or give --name")


def test_out_may_not_replace_an_input(tmp_path, capsys):
    """--out is the image root and a part image is named like a frame of the render."""
    rig, _, shot = mini_character(tmp_path / "rig")
    (tmp_path / "rig" / "body.png").rename(tmp_path / "rig" / "mini.0003.png")
    rig.write_text(rig.read_text().replace('"body.png"', '"mini.0003.png"'))
    folder = tmp_path / "rig"
    refused(tmp_path, capsys, ["render", shot, "--out", folder, "--force"],
            f"--out {folder} holds the input {folder / 'mini.0003.png'}, which this render's "
            "files mini.####.png|exr and mini.manifest.json would replace; choose another --out "
            "or --name")
    # the same folder through another spelling, and a manifest name, are the same entries
    (tmp_path / "rig" / "mini.0003.png").rename(tmp_path / "rig" / "x.manifest.json")
    rig.write_text(rig.read_text().replace('"mini.0003.png"', '"x.manifest.json"'))
    other = tmp_path / "rig" / "." / "sub" / ".."
    (tmp_path / "rig" / "sub").mkdir()
    refused(tmp_path, capsys, ["render", shot, "--out", other, "--name", "x", "--force"],
            f"--out {other} holds the input {tmp_path / 'rig' / 'x.manifest.json'}, which this "
            "render's files x.####.png|exr and x.manifest.json would replace; choose another "
            "--out or --name")


def test_plan_may_not_overwrite_its_shot(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    refused(tmp_path, capsys, ["plan", shot, "-o", shot],
            f"-o {shot} is an input of this command ({shot}); writing it would destroy it: "
            "choose another output path")


def test_spine_render_refuses_our_own_rig(tmp_path, capsys):
    rig, _, shot = mini_character(tmp_path / "rig")
    refused(tmp_path, capsys, ["spine", "render", rig, "--out", tmp_path / "out"],
            f"{rig}: a rig alone is not a shot; give a rig and a motion, or a .shot.json naming "
            "both")
    refused(tmp_path, capsys, ["spine", "render", shot, "--out", tmp_path / "out"],
            f"{shot}: not a Spine skeleton (shot); use `sakuga-render render` / `plan` for it")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"bones": [{"name": "root"}], "parts": []}))
    before = snapshot(tmp_path)
    assert main(["spine", "render", str(other), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"sakuga-render: error: {other}: not an input sakuga-render reads")
    assert err.count("\n") == 1 and snapshot(tmp_path) == before
    # the Spine reader's own entry check, for callers of the importer
    from sakuga_render.io.spine.json_reader import read_skeleton

    with pytest.raises(SakugaError) as info:
        read_skeleton(rig)
    assert str(info.value) == (f"{rig}: is a sakuga_render rig file (schema "
                               "'sakuga_render.rig'), not a Spine skeleton; render it with "
                               "`sakuga-render render`")
    with pytest.raises(SakugaError) as info:
        read_skeleton(other)
    assert str(info.value) == (f"{other}: has the top-level field 'parts', which a Spine "
                               "skeleton does not have: this is not a Spine skeleton JSON file "
                               "(export it from Spine with Export > JSON)")

def test_huge_integers_on_the_command_line_path(tmp_path, capsys):
    rig, _, shot = mini_character(tmp_path / "rig")
    rig.write_text(rig.read_text().replace('"width": 64', '"width": 1' + "0" * 5000))
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out"],
            f"{rig}: canvas.width is a 5001-digit number, expected an integer")


def test_frame_limit_through_the_command_line(tmp_path, capsys):
    _, motion, shot = mini_character(tmp_path / "rig")
    doc = json.loads(motion.read_text())
    motion.write_text(json.dumps({**doc, "duration_frames": 10**9}))
    refused(tmp_path, capsys, ["plan", shot],
            f"{motion}: duration_frames is 1000000000, over the limit of 172800 frames (two "
            "hours at 24 fps); split the motion into shorter shots")


def test_argparse_errors_use_the_same_prefix(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    with pytest.raises(SystemExit) as info:
        main(["render", str(shot), "--out", str(tmp_path / "out"), "--koma", "x"])
    assert info.value.code == 2
    assert capsys.readouterr().err == ("sakuga-render: error: argument --koma: invalid int "
                                       "value: 'x' (see render --help)\n")
    with pytest.raises(SystemExit):
        main(["rendr"])
    err = capsys.readouterr().err
    assert err.startswith("sakuga-render: error: argument command: invalid choice: 'rendr'")
    assert err.endswith(" (see --help)\n") and err.count("\n") == 1


def test_resume_removes_a_killed_renders_manifest_temporary(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "o"
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--format", "png",
                 "--jobs", "1", "--frames", "0-5"]) == 0
    (out / ".mini.manifest.tmp4242.json").write_text("{")
    (out / ".mini.0007.tmp4242.png").write_bytes(b"partial")
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--format", "png",
                 "--jobs", "1", "--resume"]) == 0
    assert not list(out.glob(".*"))


@pytest.mark.filterwarnings("error")
def test_extreme_but_valid_strengths_and_lengths_warn_nothing(tmp_path, capsys):
    _, motion, shot = mini_character(tmp_path / "rig")
    assert main(["render", str(shot), "--out", str(tmp_path / "o"), "--quiet", "--format", "png",
                 "--jobs", "1", "--tame", "1e300", "--tsume", "1e300", "--frames", "0-3"]) == 0
    doc = json.loads(motion.read_text())
    motion.write_text(json.dumps({**doc, "duration_frames": 100000}))
    for koma in ("1", "3"):
        assert main(["plan", str(shot), "--spacing", "both", "--koma", koma, "--keys",
                     "0,99999", "-o", str(tmp_path / "p.json")]) == 0
    assert capsys.readouterr().err == ""


def test_sixteen_bit_greyscale_renders_as_its_eight_bit_equivalent(tmp_path):
    """``I;16`` (Pillow's convert clips it to white): each value v becomes round(v * 255 /
    65535), and the tRNS grey is transparent; the frame equals the 8-bit image's frame."""
    import struct

    from pngkit import png_bytes
    from rigkit import rig_doc, write_json

    grey16 = np.array([[0, 257 * 10, 30000, 65535, 32767, 65534, 100, 40000]] * 6)
    eight = (grey16 * 255 + 32767) // 65535
    alpha = np.where(grey16 == 30000, 0, 255)
    frames = {}
    for name, data in (("g16", png_bytes(grey16, 16, 0, trns=struct.pack(">H", 30000))),
                       ("g8", png_bytes(np.stack([eight, alpha], -1), 8, 4))):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "box.png").write_bytes(data)
        rig = open_rig(write_json(folder / "rig.json", rig_doc()))
        motion = write_json(folder / "m.motion.json", {
            "schema": "sakuga_render.motion", "version": 1, "duration_frames": 2,
            "channels": []})
        plan = build_plan("g", rig, load_motion(motion, rig), load_shot_settings())
        frames[name] = render_frame(rig, plan, 0)
    assert np.array_equal(frames["g16"], frames["g8"])
    assert frames["g16"][24, 32, 0] == eight[0, 4] and eight[0, 4] == 127  # not clipped to 255


def load_shot_settings():
    from sakuga_render.shot import SakugaSettings

    return SakugaSettings()


def test_frames_are_synced_to_the_disk(tmp_path, monkeypatch):
    """fsync of the file before the rename and of its folder after; --no-fsync skips both."""
    synced = []
    real = os.fsync
    monkeypatch.setattr(atomic.os, "fsync", lambda fd: synced.append(os.readlink(
        f"/proc/self/fd/{fd}")) or real(fd))
    atomic.write_bytes(tmp_path / "a.bin", b"x")
    assert synced == [str(tmp_path / f".a.tmp{os.getpid()}.bin"), str(tmp_path)]
    synced.clear()
    atomic.write_bytes(tmp_path / "b.bin", b"x", durable=False)
    assert synced == [] and (tmp_path / "b.bin").read_bytes() == b"x"
    _, _, shot = mini_character(tmp_path / "rig")
    for folder, extra in (("fast", ["--no-fsync"]), ("durable", [])):
        synced.clear()
        assert main(["render", str(shot), "--out", str(tmp_path / folder), "--quiet", "--format",
                     "png", "--jobs", "1", "--frames", "0-2", *extra]) == 0
        frames = [p for p in synced if p.endswith(".png")]
        assert len(frames) == (0 if extra else 3)
        assert len(synced) > len(frames)  # the manifest and the folder are synced anyway


# -- fuzzing part images: every colour type and bit depth, interlaced, broken ----------------

@st.composite
def png_files(draw):
    """A PNG of any colour type, depth, size and interlace, with its samples; sometimes
    broken (truncated, a flipped byte, a chunk dropped or with a wrong CRC, short pixel data,
    the IDAT split, a repeated IHDR, junk after IEND)."""
    import struct

    from pngkit import CHANNELS, DEPTHS, chunks, png_bytes

    ct = draw(st.sampled_from(sorted(DEPTHS)))
    depth = draw(st.sampled_from(DEPTHS[ct]))
    w, h = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    seed = draw(st.integers(0, 2**32 - 1))
    samples = np.random.default_rng(seed).integers(0, 2**depth, (h, w, CHANNELS[ct]))
    trns = None
    if draw(st.booleans()):
        if ct == 0:
            trns = struct.pack(">H", int(samples[0, 0, 0]))
        elif ct == 2 and depth == 8:
            trns = struct.pack(">HHH", *map(int, samples[0, 0]))
        elif ct == 3:
            trns = bytes(draw(st.lists(st.integers(0, 255), min_size=1, max_size=2**depth)))
    interlace = draw(st.booleans())
    data = png_bytes(samples, depth, ct, interlace=interlace, trns=trns)
    damage = draw(st.sampled_from(["none", "none", "truncate", "flip", "drop", "crc", "short",
                                   "split", "ihdr twice", "junk"]))
    parts = chunks(data)
    if damage == "truncate":
        data = data[:draw(st.integers(0, len(data) - 1))]
    elif damage == "flip":
        at = draw(st.integers(0, len(data) - 1))
        data = data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1:]
    elif damage == "drop":
        parts.pop(draw(st.integers(0, len(parts) - 1)))
        data = _assemble(parts)
    elif damage == "crc":
        from pngkit import chunk

        bad = draw(st.integers(0, len(parts) - 1))
        data = b"\x89PNG\r\n\x1a\n" + b"".join(
            chunk(k, d, 0 if i == bad else None) for i, (k, d) in enumerate(parts))
    elif damage == "short":
        from pngkit import pixel_data

        stream = pixel_data(samples, depth, interlace)
        data = png_bytes(samples, depth, ct, interlace=interlace, trns=trns,
                         data=stream[:draw(st.integers(0, len(stream) - 1))])
    elif damage == "split":
        i = next(i for i, (k, _) in enumerate(parts) if k == b"IDAT")
        idat = parts[i][1]
        cut = draw(st.integers(0, len(idat)))
        parts[i:i + 1] = [(b"IDAT", idat[:cut]), (b"IDAT", idat[cut:])]
        data = _assemble(parts)
    elif damage == "ihdr twice":
        parts.insert(1, parts[0])
        data = _assemble(parts)
    elif damage == "junk":
        data += draw(st.binary(min_size=1, max_size=20))
    return data, samples, depth, ct, trns, damage


def _assemble(parts):
    from pngkit import assemble

    return assemble(parts)


def test_fuzzed_part_images_decode_exactly_or_are_refused(tmp_path):
    """Any PNG either decodes to exactly the pixels its samples mean, or the loader refuses it
    with one line naming the file; a render of a loaded rig never fails."""
    from pngkit import expected_rgba

    from sakuga_render.part_images import decode_rgba

    _, _, shot_path = mini_character(tmp_path)
    image = tmp_path / "body.png"

    @settings(max_examples=int(os.environ.get("SAKUGA_FUZZ_EXAMPLES", "120")), deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(png_files())
    def run(case):
        data, samples, depth, ct, trns, damage = case
        image.write_bytes(data)
        try:
            rig = open_rig(tmp_path / "rig.json")
        except SakugaError as exc:
            msg = str(exc)
            assert "\n" not in msg and msg.startswith(f"{tmp_path / 'rig.json'}: parts[0].image ")
            assert damage != "none" or "16-bit tRNS" in msg
            return
        if damage in ("none", "split", "junk"):
            got = np.asarray(decode_rgba(image, 10**6))
            assert np.array_equal(got, expected_rgba(samples, depth, ct, trns=trns)), damage
        shot = load_shot(shot_path)
        plan = build_plan(shot.name, rig, load_motion(shot.motion_path, rig), shot.settings)
        assert render_frame(rig, plan, 5).shape == (48, 64, 4)

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning may escape either
        run()


@pytest.mark.parametrize("mode,ext", [
    ("1", "png"), ("L", "png"), ("LA", "png"), ("P", "png"), ("RGB", "jpg"), ("CMYK", "jpg"),
    ("I;16", "tif"), ("I;16B", "tif"), ("RGBA", "webp"), ("P", "gif"), ("RGB", "bmp"),
    ("LA", "tif"), ("YCbCr", "jpg"),
])
def test_part_images_of_other_formats_and_modes_load_and_render(tmp_path, mode, ext):
    """Other formats Pillow reads: load, decode to RGBA and render without a warning."""
    from PIL import Image

    _, _, shot_path = mini_character(tmp_path)
    im = Image.new(mode, (20, 30))
    if mode == "P":
        im.putpalette([200, 120, 90] * 256)
        im.info["transparency"] = 0
    im.save(tmp_path / f"body.{ext}")
    rig_file = tmp_path / "rig.json"
    rig_file.write_text(rig_file.read_text().replace('"body.png"', f'"body.{ext}"'))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rig = open_rig(rig_file)
        shot = load_shot(shot_path)
        plan = build_plan(shot.name, rig, load_motion(shot.motion_path, rig), shot.settings)
        assert render_frame(rig, plan, 0).shape == (48, 64, 4)


@pytest.mark.parametrize("command", [["sheet"], ["movie", "--format", "png"]])
def test_review_outputs_may_not_overwrite_a_part_image(tmp_path, capsys, command):
    rig, _, shot = mini_character(tmp_path / "rig")
    image = tmp_path / "rig" / "body.png"
    refused(tmp_path, capsys, [command[0], shot, "-o", image, *command[1:]],
            f"-o {image} is an input of this command ({image}); writing it would destroy it: "
            "choose another output path")


def test_graphs_may_not_overwrite_a_part_image(tmp_path, capsys):
    """Graphs are NAME_GROUP.png: a folder holding an input of that form is refused."""
    _, _, shot = mini_character(tmp_path / "rig")
    folder = tmp_path / "rig"
    refused(tmp_path, capsys, ["graphs", shot, "-o", folder, "--name", "mouth"],
            f"--out {folder} holds the input {folder / 'mouth_closed.png'}, which the graphs "
            "mouth_*.png may replace; choose another --out or --name")


def test_live2d_convert_may_not_overwrite_its_input(tmp_path, capsys):
    from live2d_kit import talking_motion, write

    src = tmp_path / "m.motion3.json"
    write(src, talking_motion())
    refused(tmp_path, capsys, ["live2d", "convert", src, "-o", src],
            f"-o {src} is an input of this command ({src}); writing it would destroy it: "
            "choose another output path")


def test_a_dead_worker_is_one_line_and_keeps_complete_frames(tmp_path):
    """A worker killed mid-render (here: it exits while decoding): an OutputError, not a
    BrokenProcessPool traceback."""
    from dying_rig import DyingRig

    from sakuga_render.errors import OutputError
    from sakuga_render.render import RenderOptions, render

    rig_path, _, shot_path = mini_character(tmp_path / "rig")
    shot = load_shot(shot_path)
    rig = open_rig(rig_path)
    plan = build_plan(shot.name, rig, load_motion(shot.motion_path, rig), shot.settings)
    with pytest.raises(OutputError) as info:
        render(DyingRig(rig), plan, RenderOptions(tmp_path / "o", formats=("png",), jobs=2,
                                                  source="x"))
    assert str(info.value) == ("a worker process stopped unexpectedly (out of memory, or "
                               "killed); the complete frames are kept: run the same command "
                               "with --resume, or with --jobs 1 to see the cause")


@pytest.mark.parametrize("jobs", ["0", "100000"])
def test_worker_count_is_bounded(tmp_path, capsys, jobs):
    from sakuga_render.limits import MAX_JOBS

    _, _, shot = mini_character(tmp_path / "rig")
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out", "--jobs", jobs],
            f"--jobs {jobs}: expected 1 to {MAX_JOBS} worker processes")


def test_spine_animation_over_the_frame_limit(tmp_path, capsys):
    """A key at 1e9 s would make a billion frames: refused before anything is sampled."""
    import shutil

    fix = ROOT / "tests" / "spine"
    for p in ("kumo42.atlas", "kumo42.png"):
        shutil.copy(fix / p, tmp_path / p)
    doc = json.loads((fix / "kumo42.json").read_text())
    doc["animations"]["talk"]["slots"]["mouth"]["attachment"][-1]["time"] = 1e9
    skel = tmp_path / "kumo42.json"
    skel.write_text(json.dumps(doc))
    refused(tmp_path, capsys, ["spine", "render", skel, "--animation", "talk", "--out",
                               tmp_path / "out"],
            f"{skel}: animations.talk lasts 1e+09 s, over the limit of 172800 frames (two hours "
            "at 24 fps); shorten its last key")


def test_spine_atlas_page_that_does_not_decode_is_refused_before_any_output(tmp_path, capsys):
    import shutil

    from pngkit import assemble, chunks

    fix = ROOT / "tests" / "spine"
    for p in ("kumo42.json", "kumo42.atlas"):
        shutil.copy(fix / p, tmp_path / p)
    parts = chunks((fix / "kumo42.png").read_bytes())
    parts = [(k, d[: len(d) // 2] if k == b"IDAT" else d) for k, d in parts]
    (tmp_path / "kumo42.png").write_bytes(assemble(parts))
    before = snapshot(tmp_path)
    code = main(["spine", "render", str(tmp_path / "kumo42.json"), "--out", str(tmp_path / "out"),
                 "--jobs", "2", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"sakuga-render: error: {tmp_path / 'kumo42.png'}: ")
    assert err.endswith("; export it again as PNG\n")
    assert snapshot(tmp_path) == before


def test_huge_key_values_are_refused_in_one_line(tmp_path):
    """A key value of -1e308 used to overflow while interpolating (a RuntimeWarning)."""
    rig_path, motion_path, _ = mini_character(tmp_path)
    doc = json.loads(motion_path.read_text())
    doc["channels"][0]["keys"][1]["value"] = -1e308
    motion_path.write_text(json.dumps(doc))
    with pytest.raises(SakugaError) as err:
        load_motion(motion_path, open_rig(rig_path))
    assert str(err.value).endswith("keys[1].value is -1e+308; a key's value must be within ±1e+09")


def test_an_image_checked_by_the_loader_is_decoded_once_unless_it_changed(tmp_path, monkeypatch):
    """The loader's check keeps what it decoded for the renderer's decode of the same file;
    a file rewritten in between is decoded again (its new pixels, or its refusal)."""
    from sakuga_render import part_images

    path = tmp_path / "p.png"
    Image.new("RGBA", (8, 6), (200, 10, 10, 255)).save(path)
    decodes = []
    real = part_images._decode_rgba
    monkeypatch.setattr(part_images, "_decode_rgba", lambda p, n: decodes.append(p) or real(p, n))
    checked = part_images.decode_rgba(path, 10_000, keep=True)
    assert part_images.decode_rgba(path, 10_000) is checked and len(decodes) == 1
    assert part_images.decode_rgba(path, 10_000) is not checked and len(decodes) == 2  # taken once
    part_images.decode_rgba(path, 10_000, keep=True)
    Image.new("RGBA", (9, 6), (10, 200, 10, 255)).save(path)  # rewritten: another size and time
    again = part_images.decode_rgba(path, 10_000)
    assert len(decodes) == 4 and again.size == (9, 6) and again.getpixel((0, 0))[1] == 200
    part_images.decode_rgba(path, 10_000, keep=True)
    path.write_bytes(path.read_bytes()[:-20])  # now broken: refused, not the kept pixels
    with pytest.raises(part_images.UnreadableImage):
        part_images.decode_rgba(path, 10_000)


# -- writing through symlinks, and onto inputs ------------------------------------------

def _user_folder(tmp_path):
    """A folder of the user's that no command may write in (a file named like a drawing)."""
    user = tmp_path / "user"
    user.mkdir()
    (user / "0123456789abcdef.png").write_bytes(b"the user's own file")
    (user / "mini.0001.png").write_bytes(b"the user's own file")
    return user


def test_review_page_image_folder_that_is_a_symlink_out_is_refused(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    user = _user_folder(tmp_path)
    for sub in ("img", "parts"):
        page = tmp_path / f"page_{sub}"
        page.mkdir()
        os.symlink(user, page / sub)
        refused(tmp_path, capsys, ["review", shot, "-o", page],
                f"{page / sub} leads outside {page} (a symlink to {user}), and this command "
                "writes files in it; remove the link, or choose another -o")
    # a link that stays inside the page folder is followed
    page = tmp_path / "page_ok"
    (page / "drawings").mkdir(parents=True)
    os.symlink(page / "drawings", page / "img")
    assert main(["review", str(shot), "-o", str(page), "--quiet", "--scale", "0.5"]) == 0
    assert list((page / "drawings").glob("*.png"))


@pytest.mark.parametrize("levels", ["--levels", "--no-levels"])
def test_timesheet_level_folder_that_is_a_symlink_out_is_refused(tmp_path, capsys, levels):
    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "x"
    out.mkdir()
    assert main(["timesheet", str(shot), "-o", str(out / "mini.xdts"), "--quiet"]) == 0
    level = next(p for p in sorted(out.iterdir()) if p.is_dir())
    user = tmp_path / "user"
    level.rename(user)  # the user moved the level folder away and linked it back
    os.symlink(user, level)
    refused(tmp_path, capsys, ["timesheet", shot, "-o", out / "mini.xdts", levels],
            f"{level} leads outside {out} (a symlink to {user}), and this command writes files "
            "in it; remove the link, or choose another -o")
    assert user.is_dir() and list(user.iterdir())


def test_sample_does_not_write_through_a_symlink(tmp_path, capsys, monkeypatch):
    user = _user_folder(tmp_path)
    dest = tmp_path / "dest"
    dest.mkdir()
    os.symlink(user, dest / "hana")
    refused(tmp_path, capsys, ["sample", dest, "--force"],
            f"{dest / 'hana'} leads outside {dest} (a symlink to {user}), and this command "
            "writes files in it; remove the link, or choose another folder")
    (dest / "hana").unlink()
    (dest / "hana").mkdir()
    os.symlink(user, dest / "hana" / "parts")
    refused(tmp_path, capsys, ["sample", dest, "--force"],
            f"{dest / 'hana' / 'parts'} leads outside {dest} (a symlink to {user}), and this "
            "command writes files in it; remove the link, or choose another folder")
    dangling = tmp_path / "dangling"
    os.symlink(tmp_path / "gone", dangling)
    refused(tmp_path, capsys, ["sample", dangling],
            f"{dangling} is a symlink to {tmp_path / 'gone'}, which does not exist; create that "
            "folder, or give another folder for the sample")
    # a folder that cannot be written (root writes anywhere, so the refusal is simulated)
    real_mkdir = Path.mkdir

    def read_only(self, *a, **k):
        if self.is_relative_to(tmp_path / "ro"):
            raise PermissionError(13, "Permission denied", str(self))
        return real_mkdir(self, *a, **k)

    (tmp_path / "ro").mkdir()
    monkeypatch.setattr(Path, "mkdir", read_only)
    refused(tmp_path, capsys, ["sample", tmp_path / "ro"],
            f"cannot create the sample's folder {tmp_path / 'ro' / 'hana' / 'parts'} "
            "(Permission denied); give a folder you can write")


def _shot_with_painting(tmp_path, image="bg.png"):
    from rigkit import solid, write_png

    _, _, shot = mini_character(tmp_path / "rig")
    painting = write_png(tmp_path / "rig" / "bg.png", solid(80, 48, (90, 120, 60, 255)))
    doc = json.loads(shot.read_text())
    shot.write_text(json.dumps({**doc, "background": [{"image": image, "x": -8, "y": 0}]}))
    return shot, painting


@pytest.mark.parametrize("command", [["sheet"], ["plan"], ["movie", "--format", "png"]])
def test_outputs_may_not_replace_the_background_painting(tmp_path, capsys, command):
    shot, painting = _shot_with_painting(tmp_path)
    refused(tmp_path, capsys, [command[0], shot, "-o", painting, *command[1:]],
            f"-o {painting} is an input of this command ({painting}); writing it would destroy "
            "it: choose another output path")


def test_background_painting_may_not_leave_the_project(tmp_path, capsys):
    from rigkit import solid, write_png

    write_png(tmp_path / "outside.png", solid(80, 48))
    shot, _ = _shot_with_painting(tmp_path, "../outside.png")
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out"],
            f"{shot}: background[0].image is '../outside.png', which leads outside the project "
            f"{tmp_path / 'rig'}; copy the painting into it (a shot's paintings stay in its "
            "project or its rig's, as a rig's images do)")
    shot, _ = _shot_with_painting(tmp_path / "b", "link.png")  # a link out of the project
    os.symlink(tmp_path / "outside.png", tmp_path / "b" / "rig" / "link.png")
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out"],
            f"{shot}: background[0].image is 'link.png', which leads outside the project "
            f"{tmp_path / 'b' / 'rig'}; copy the painting into it (a shot's paintings stay in its "
            "project or its rig's, as a rig's images do)")


@pytest.mark.parametrize("command", [["live2d", "convert"], ["plan"]])
def test_outputs_may_not_replace_the_live2d_model(tmp_path, capsys, command):
    from live2d_kit import model3, talking_motion, write

    src = tmp_path / "m.motion3.json"
    write(src, talking_motion(wrong_counts=False))
    model = tmp_path / "Mao.model3.json"
    model.write_text(json.dumps(model3()), encoding="utf-8")
    refused(tmp_path, capsys, [*command, src, "--model", model, "-o", model],
            f"-o {model} is an input of this command ({model}); writing it would destroy it: "
            "choose another output path")


# -- resume re-checks each kept frame -----------------------------------------------------

def test_render_resume_renders_spoiled_frames_again(tmp_path, capsys):
    from test_farm import _spoil

    _, _, shot = mini_character(tmp_path / "rig")
    full, part = tmp_path / "full", tmp_path / "part"
    for out in (full, part):
        assert main(["render", str(shot), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    _spoil(part, "mini", [2, 3, 7, 11, 20])
    assert main(["render", str(shot), "--out", str(part), "--jobs", "1", "--resume"]) == 0
    assert "rendered 5 frames" in capsys.readouterr().out
    assert [p.name for p in frames_in(part)] == [p.name for p in frames_in(full)]
    for p in frames_in(full):
        assert p.read_bytes() == (part / p.name).read_bytes(), p.name


@pytest.mark.parametrize("completed", ["[[0, Infinity]]", "[[0, 1e12]]", "[[0, 1000000000000]]",
                                       "[[0, 5], [3, -1]]", "{}", "[[null, 2]]"])
def test_render_resume_with_a_manifest_claiming_impossible_frames(tmp_path, capsys, completed):
    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "o"
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    before = {p.name: p.read_bytes() for p in frames_in(out)}
    path = out / "mini.manifest.json"
    doc = json.loads(path.read_text())
    path.write_text(json.dumps(doc).replace(json.dumps(doc["completed"]), completed))
    assert main(["render", str(shot), "--out", str(out), "--jobs", "1", "--resume"]) == 0
    captured = capsys.readouterr()
    assert "rendered 24 frames" in captured.out and "Traceback" not in captured.err
    assert {p.name: p.read_bytes() for p in frames_in(out)} == before
    assert json.loads(path.read_text())["completed"] == [[0, 23]]


def test_frame_checks_find_every_kind_of_damage(tmp_path):
    from sakuga_render.io.frame_check import exr_is_whole, png_is_whole

    _, _, shot = mini_character(tmp_path / "rig")
    out = tmp_path / "o"
    assert main(["render", str(shot), "--out", str(out), "--quiet", "--frames", "0-0",
                 "--format", "png,exr"]) == 0
    png, exr = (out / "mini.0000.png").read_bytes(), (out / "mini.0000.exr").read_bytes()
    size = (64, 48)
    assert png_is_whole(png, size) and exr_is_whole(exr, size)
    for check, data in ((png_is_whole, png), (exr_is_whole, exr)):
        assert not check(b"", size)
        assert not check(data[:-1], size)
        assert not check(data + b"\0", size)
        assert not check(data[: len(data) // 2], size)
        assert not check(data, (64, 47)) and not check(data, (63, 48))
        assert not check(bytes(reversed(data)), size)
    for i in range(8, len(png)):  # any changed byte after the signature: a length, kind or CRC
        spoiled = bytearray(png)
        spoiled[i] ^= 0x40
        assert not png_is_whole(bytes(spoiled), size), i


# -- camera and paintings ---------------------------------------------------------------

def _camera_shot(tmp_path, channel):
    _, motion, shot = mini_character(tmp_path / "rig")
    doc = json.loads(motion.read_text())
    doc["channels"].append(channel)
    motion.write_text(json.dumps(doc))
    return motion, shot


@pytest.mark.parametrize("out_handle,value", [([5, -30], "-12.3"), ([5, -2.225], "0.0111")])
def test_a_zoom_curve_that_dips_out_of_range_is_refused(tmp_path, capsys, out_handle, value):
    """Keys of zoom 1 whose bezier handle dips to -12 or to 0.01 between them."""
    motion, shot = _camera_shot(tmp_path, {"camera": "zoom", "keys": [
        {"frame": 0, "value": 1, "interp": "bezier", "out": out_handle}, {"frame": 23, "value": 1}]})
    err = None
    for command in (["render", shot, "--out", tmp_path / "out"], ["plan", shot]):
        before = snapshot(tmp_path)
        assert main([str(a) for a in command]) == 2
        err = capsys.readouterr().err
        assert snapshot(tmp_path) == before
    assert err.count("\n") == 1 and err.startswith(
        f"sakuga-render: error: {motion}: channels[4] (camera zoom) dips to {value} at frame ")
    assert err.endswith("between its keys (the bezier handles overshoot); a camera zoom is a "
                        "factor from 0.25 to 16: shorten the handles there, or use linear keys\n")


def test_a_pan_too_far_for_the_character_layer_is_refused_before_any_output(tmp_path, capsys):
    from sakuga_render.limits import MAX_CAMERA_LAYER_PIXELS

    _, shot = _camera_shot(tmp_path, {"camera": "x", "keys": [{"frame": 0, "value": 0},
                                                               {"frame": 23, "value": 1e9}]})
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out"],
            "the camera sees 1000000066x50 px of the character's plane over the shot "
            "(camera.x 0 to 1e+09 px, camera.y 0 to 0 px, zoom down to 1), over the limit "
            f"of {MAX_CAMERA_LAYER_PIXELS} pixels; pan less far or zoom out less (or split "
            "the shot, or render smaller with --scale)")
    # the contact sheet draws its cells at its own size: the same refusal, in its pixels
    before = snapshot(tmp_path)
    assert main(["sheet", str(shot), "-o", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.match(
        r"sakuga-render: error: the camera sees \d{10}x\d+ px of the character's plane over the "
        rf"shot \(camera.x 0 to 1e\+09 px, .*over the limit of {MAX_CAMERA_LAYER_PIXELS} pixels", err)
    assert snapshot(tmp_path) == before


def test_a_long_pan_and_a_zoom_out_within_the_limits_render(tmp_path):
    _, motion, shot = mini_character(tmp_path / "rig")
    doc = json.loads(motion.read_text())
    doc["channels"] += [{"camera": "x", "keys": [{"frame": 0, "value": 0},
                                                 {"frame": 23, "value": 5000}]},
                        {"camera": "zoom", "keys": [{"frame": 0, "value": 1},
                                                    {"frame": 23, "value": 0.25}]}]
    motion.write_text(json.dumps(doc))
    assert main(["render", str(shot), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert len(frames_in(tmp_path / "o")) == 48


def test_a_painting_that_does_not_decode_or_is_too_large_is_refused_before_any_output(
        tmp_path, capsys, monkeypatch):
    shot, painting = _shot_with_painting(tmp_path)
    good = painting.read_bytes()
    painting.write_bytes(short_idat_png(80, 48))
    for command in (["render", shot, "--out", tmp_path / "out"], ["plan", shot],
                    ["review", shot, "-o", tmp_path / "page"]):
        refused(tmp_path, capsys, command,
                f"{shot}: background[0].image 'bg.png' is not a readable image (the pixel data "
                "ends early, 5136 of 15408 bytes); export it again as PNG")
    painting.write_bytes(good)
    monkeypatch.setattr(rig_module, "MAX_IMAGE_PIXELS", 1000)
    refused(tmp_path, capsys, ["render", shot, "--out", tmp_path / "out"],
            f"{shot}: background[0].image image 'bg.png' is 80x48 pixels, over the limit of 1000 "
            "pixels; scale it down")


# -- hostile Spine skeletons: one line, before any output ----------------------------------

SPINE = ROOT / "tests" / "spine"


def _spine_case(tmp_path, fixture, edit):
    """A copy of the fixture ``fixture`` (with its loose images) changed by ``edit(doc)``."""
    import shutil

    doc = json.loads((SPINE / fixture).read_text())
    text = edit(doc)
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / fixture
    path.write_text(text if isinstance(text, str) else json.dumps(doc))
    if not (tmp_path / "images").exists():
        shutil.copytree(SPINE / "images", tmp_path / "images")
    return path


def _attachment(doc, slot, name):
    return next(sk["attachments"][slot][name] for sk in doc["skins"]
                if name in sk["attachments"].get(slot, {}))


def _spine_refused(tmp_path, capsys, path, expected):
    refused(tmp_path, capsys, ["spine", "render", path, "--images", tmp_path / "images",
                               "--out", tmp_path / "out", "--frames", "0-3"],
            f"{path}: {expected}")


def test_spine_mesh_over_the_triangle_limit_is_refused(tmp_path, capsys):
    from sakuga_render.limits import MAX_MESH_TRIANGLES

    def edit(doc):
        _attachment(doc, "body", "torso")["triangles"] = [0, 1, 2] * 1_000_000

    path = _spine_case(tmp_path, "mesh42.json", edit)
    _spine_refused(tmp_path, capsys, path,
                   f"skins[0].attachments.body.torso has 1000000 triangles, over the limit of "
                   f"{MAX_MESH_TRIANGLES} triangles of a mesh; simplify the mesh in Spine")


@pytest.mark.parametrize("fixture,slot,name,change,expected", [
    ("path42.json", "track", "track", {"vertexCount": 0, "vertices": [], "lengths": []},
     ".vertexCount is 0; an open path needs at least 6 vertices (two points with their "
     "handles), in threes; export it again"),
    ("path42.json", "track", "track", {"vertexCount": 90},
     ".vertexCount is 90, but its 18 vertex numbers cannot hold 90 vertices; export it again"),
    ("path42.json", "track", "track", {"vertexCount": 8},
     ".vertexCount is 8; an open path needs at least 6 vertices (two points with their "
     "handles), in threes; export it again"),
    ("path42.json", "track", "track", {"vertexCount": 6},
     " has 18 vertex numbers, which are neither 12 coordinates nor 6 weighted vertices (its "
     "vertexCount gives 6 vertices); export it again"),
    ("clip42.json", "clip", "clip", {"vertexCount": 50},
     ".vertexCount is 50, but its 10 vertex numbers cannot hold 50 vertices; export it again"),
    ("mesh42.json", "body", "torso", {"uvs": "NAN"},
     ".uvs[0] is nan; give finite texture coordinates (export it again)"),
    ("mesh42.json", "body", "torso", {"vertices": 1e308},
     ".vertices[0] is 1e+308; a vertex coordinate must be within ±1e+09"),
    ("mesh42.json", "body", "torso", {"vertices": "x"},
     ".vertices[0] is \"x\", expected a number; export it again"),
    ("mesh42.json", "body", "torso", {"triangles": 2.5},
     ".triangles[0] is 2.5, expected a whole number; export it again"),
    ("mesh42.json", "body", "torso", {"triangles": 9},
     " has uvs, triangles and vertices that do not fit together (uvs in pairs, triangles in "
     "threes naming vertices); export it again"),
])
def test_spine_vertex_data_that_does_not_fit_is_refused(tmp_path, capsys, fixture, slot, name,
                                                        change, expected):
    def edit(doc):
        a = _attachment(doc, slot, name)
        for key, value in change.items():
            if key in ("uvs", "vertices", "triangles") and not isinstance(value, list):
                a[key][0] = value
            else:
                a[key] = value
        return json.dumps(doc).replace('"NAN"', "NaN")

    path = _spine_case(tmp_path, fixture, edit)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no numpy warning on the way
        _spine_refused(tmp_path, capsys, path, f"skins[0].attachments.{slot}.{name}{expected}")


@pytest.mark.parametrize("bone", [-3, 5, 1.5])
def test_spine_weight_of_a_bone_that_is_not_there_is_refused(tmp_path, capsys, bone):
    def edit(doc):
        assert len(doc["bones"]) == 5
        _attachment(doc, "arm", "arm_upper")["vertices"][1] = bone

    path = _spine_case(tmp_path, "mesh42.json", edit)
    _spine_refused(tmp_path, capsys, path,
                   f"skins[0].attachments.arm.arm_upper.vertices[1] is the bone index {bone:g}, "
                   "not one of the skeleton's 5 bones (0..4); export it again")


def test_a_spine_clipping_polygon_of_fewer_than_three_vertices_clips_nothing(tmp_path, capsys):
    """As Spine's runtimes (clipStart): the frames equal those without the clipping attachment."""
    def edit(doc):
        _attachment(doc, "clip", "clip").update(vertexCount=0, vertices=[])

    empty = _spine_case(tmp_path / "a", "clip42.json", edit)
    none = _spine_case(tmp_path / "b", "clip42.json",
                       lambda doc: [sk["attachments"].get("clip", {}).pop("clip", None)
                                    for sk in doc["skins"]] and None)
    for path in (empty, none):
        assert main(["spine", "render", str(path), "--images", str(path.parent / "images"),
                     "--out", str(path.parent / "out"), "--frames", "0-3", "--name", "f"]) == 0
        err = capsys.readouterr().err
        assert (f"sakuga-render: {empty}: warning: skins[0].attachments.clip.clip is a clipping "
                "polygon of 0 vertices: it clips nothing\n" in err) == (path == empty)
    for a, b in zip(frames_in(empty.parent / "out"), frames_in(none.parent / "out")):
        assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("change,expected", [
    ({"strength": 1e300}, "the physics constraint 'hair0' diverges at frame 1 (strength 1e+300, "
     "mass 1, damping 0.9): its spring leaves the finite numbers; lower its strength or raise "
     "its mass"),
    ({"mass": 1e-300}, "the physics constraint 'hair0' diverges at frame 1 (strength 140, mass "
     "1e-300, damping 0.9): its spring leaves the finite numbers; lower its strength or raise "
     "its mass"),
    ({"fps": 1e9}, "the physics constraint 'hair0' steps 4.17e+07 times a frame (fps 1e+09 at 24 "
     "fps), over the limit of 100; give it an fps of at most 2400 (Spine's default is 60)"),
])
def test_spine_physics_that_cannot_be_simulated_is_refused_at_once(tmp_path, capsys, change,
                                                                  expected):
    path = _spine_case(tmp_path, "physics42.json", lambda doc: doc["physics"][0].update(change))
    t0 = time.monotonic()
    _spine_refused(tmp_path, capsys, path, expected)
    assert time.monotonic() - t0 < 30  # no hang


def test_spine_physics_at_the_step_limit_plays(tmp_path):
    from sakuga_render.io.spine.rig import load_spine

    path = _spine_case(tmp_path, "physics42.json", lambda doc: doc["physics"][0].update(fps=2400))
    assert load_spine(path, images=tmp_path / "images").rig.physics is not None


@pytest.mark.parametrize("sequence,expected", [
    ({"count": "HUGE"}, "count is a 10000-digit number, expected an integer"),
    ({"count": 10**12}, "count is 1000000000000; a sequence has 1 to 10000 images"),
    ({"count": 0}, "count is 0; a sequence has 1 to 10000 images"),
    ({"start": -1}, "start is -1; the first image's number is 0 to 1000000000"),
    ({"digits": 10**6}, "digits is 1000000; an image number has at most 9 digits (2: name01)"),
])
def test_spine_sequence_counts_are_bounded(tmp_path, capsys, sequence, expected):
    def edit(doc):
        _attachment(doc, "cloth", "cloth")["sequence"].update(sequence)
        return json.dumps(doc).replace('"HUGE"', "9" * 10000)

    path = _spine_case(tmp_path, "seq42.json", edit)
    _spine_refused(tmp_path, capsys, path,
                   f"skins[0].attachments.cloth.cloth.sequence.{expected}")


def test_spine_atlas_region_outside_its_page_is_refused_before_any_output(tmp_path, capsys):
    import shutil

    for p in ("kumo42.json", "kumo42.png"):
        shutil.copy(SPINE / p, tmp_path / p)
    atlas = (SPINE / "kumo42.atlas").read_text()
    assert "bounds:106,32,11,11" in atlas
    (tmp_path / "kumo42.atlas").write_text(atlas.replace("bounds:106,32,11,11",
                                                         "bounds:120,250,30,30"))
    refused(tmp_path, capsys, ["spine", "render", tmp_path / "kumo42.json", "--atlas",
                               tmp_path / "kumo42.atlas", "--out", tmp_path / "out"],
            f"{tmp_path / 'kumo42.png'}: region 'hand' (120,250)-(150,280) lies outside its page "
            "(128x256); export the atlas again")


def test_the_limits_added_for_hostile_input_are_documented_in_the_limits_table():
    from sakuga_render import limits

    table = [line for line in (ROOT / "docs" / "cli.md").read_text().splitlines()
             if line.startswith("|")]
    for value, words in ((limits.MAX_MESH_TRIANGLES, "triangles"),
                         (limits.MAX_PHYSICS_STEPS_PER_FRAME, "steps per frame"),
                         (limits.MAX_SEQUENCE_IMAGES, "sequence"),
                         (limits.MAX_CAMERA_LAYER_PIXELS, "character layer"),
                         (limits.MAX_REQUEST_BYTES, "request body"),
                         (64, "`--jobs` of `render` and `farm`")):
        assert any(words in line and str(value) in line for line in table), (value, words)
