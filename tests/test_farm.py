"""The render farm (``sakuga-render farm``): byte identity with ``render``, a killed worker,
resume after an interrupted job, bad shots refused before any task is submitted."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sakuga_render import farm
from sakuga_render.cli import main
from sakuga_render.render import RenderOptions, output_digest, render, render_range

from rigkit import ROOT, WAVE
TALK = ROOT / "rigs" / "hana" / "talk.shot.json"
SCALE = ["--scale", "0.25"]


def files_in(folder):
    return sorted(p.name for p in folder.iterdir())


def assert_same_folder(out, ref):
    assert files_in(out) == files_in(ref)
    for name in files_in(ref):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """``render`` of frames 0-40 of both sample shots (one process), at a quarter size."""
    ref = tmp_path_factory.mktemp("ref")
    for shot, name in ((WAVE, "wave"), (TALK, "talk")):
        assert main(["render", str(shot), "--out", str(ref / name), "--frames", "0-40",
                     "--jobs", "1", "--quiet", *SCALE]) == 0
    return ref


def test_farm_on_a_local_cluster_matches_render(tmp_path, reference, capsys):
    """Two shots on a LocalCluster of 2 processes, in chunks of 7 frames (chunk boundaries
    fall inside held drawings): the same files, manifest included, as ``render``."""
    out = tmp_path / "farm"
    assert main(["farm", str(WAVE), str(TALK), "--out", str(out), "--frames", "0-40",
                 "--chunk", "7", "--jobs", "2", *SCALE]) == 0
    summary = capsys.readouterr().out
    assert "farm: 2 shots, 82 frames" in summary and "12 chunks on 2 workers" in summary
    assert "0 retries" in summary
    for name in ("wave", "talk"):
        assert_same_folder(out / name, reference / name)
    manifest = json.loads((out / "wave" / "wave.manifest.json").read_text())
    assert manifest["completed"] == [[0, 40]] and manifest["source"] == str(WAVE.resolve())


def test_a_local_cluster_does_not_need_port_8787(tmp_path, capsys):
    """Dask's scheduler serves HTTP on port 8787 by default, and warns when another program
    holds it (another Dask, a notebook): the farm asks for any free port, so with 8787 taken
    it renders as usual and warns nothing (and warnings are errors in the tests)."""
    import socket

    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    except OSError:
        pass  # already taken by another program: the case itself
    try:
        out = tmp_path / "farm"
        assert main(["farm", str(WAVE), "--out", str(out), "--frames", "0-5", "--jobs", "1",
                     *SCALE]) == 0
    finally:
        holder.close()
    captured = capsys.readouterr()
    assert "farm: 1 shots, 6 frames" in captured.out
    assert "8787" not in captured.err and "arn" not in captured.err  # no warning: a progress bar


def test_a_chunk_that_starts_inside_a_held_drawing(tmp_path):
    """render_range of chunks (every boundary inside a hold, --link too) gives the bytes of one
    render of the whole range: a run begun in an earlier chunk is rendered again from its
    pose, and a linked EXR carries the run's first frame number."""
    _, rig, plan = farm.load_shot_plan(WAVE, _settings())
    for link in (False, True):
        ref = tmp_path / f"ref{link}"
        opts = RenderOptions(ref, ("png", "exr"), (0, 20), 0.25, link=link, jobs=1)
        render(rig, plan, opts)
        out = tmp_path / f"chunks{link}"
        out.mkdir()
        held = 0
        for a, b in farm.split(0, 20, 4):
            s = render_range(rig, plan, RenderOptions(out, ("png", "exr"), None, 0.25,
                                                      name="wave", link=link), a, b)
            assert s.frames == b - a + 1 and s.drawings <= s.frames
            held += s.frames - s.drawings
        assert held > 0
        (out / "wave.manifest.json").write_bytes((ref / "wave.manifest.json").read_bytes())
        assert_same_folder(out, ref)
        if link:  # frames of one drawing inside a chunk are one file
            assert (out / "wave.0001.exr").stat().st_ino == (out / "wave.0000.exr").stat().st_ino


def _settings():
    from sakuga_render.shot import load_shot

    return load_shot(WAVE).settings


def test_bad_shot_is_refused_before_anything_starts(tmp_path, capsys):
    bad = tmp_path / "bad.shot.json"
    doc = json.loads(WAVE.read_text())
    doc.update(name="bad", rig=str(ROOT / "rigs/hana/rig.json"),
               motion=str(ROOT / "rigs/hana/wave.motion.json"))
    doc["sakuga"]["koma"] = 0
    bad.write_text(json.dumps(doc))
    out = tmp_path / "out"
    assert main(["farm", str(WAVE), str(bad), "--out", str(out), *SCALE]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"sakuga-render: error: {bad}: sakuga.koma is 0; koma is the frames each "
                   "drawing is held, an integer >= 1; a bad shot, nothing rendered (the 1 good "
                   "ones not started): fix it, or add --keep-going to render the others"]
    assert not out.exists()
    # two shots of one name would render into one folder; one shot given twice likewise
    other = tmp_path / "other" / "wave.shot.json"
    other.parent.mkdir()
    doc = json.loads(WAVE.read_text())
    doc.update(rig=str(ROOT / "rigs/hana/rig.json"), motion=str(ROOT / "rigs/hana/wave.motion.json"))
    other.write_text(json.dumps(doc))
    for second, problem in ((other, f"has the shot name 'wave', as {WAVE} has; each shot renders "
                             "into DIR/NAME: give one of them another \"name\""),
                            (WAVE.parent.parent / "hana" / ".." / "hana" / WAVE.name,
                             f"is given twice (also as {WAVE}); give each shot once")):
        assert main(["farm", str(WAVE), str(second), "--out", str(out), *SCALE]) == 2
        err = capsys.readouterr().err
        assert err == (f"sakuga-render: error: {second}: {problem}; a bad shot, nothing rendered "
                       "(the 1 good ones not started): fix it, or add --keep-going to render the "
                       "others\n")
    # two bad shots: a line each, the last saying nothing was rendered
    assert main(["farm", str(bad), str(WAVE), str(bad), "--out", str(out), *SCALE]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and err[1].endswith("; 2 bad shots, nothing rendered (the 1 good ones "
                                             "not started): fix them, or add --keep-going to "
                                             "render the others")
    assert not out.exists()
    # --keep-going renders the good ones, and still exits 2
    assert main(["farm", str(bad), str(WAVE), "--out", str(out), "--frames", "0-5",
                 "--jobs", "1", "--keep-going", "--quiet", *SCALE]) == 2
    assert capsys.readouterr().err.startswith(f"sakuga-render: error: {bad}: sakuga.koma")
    assert len(list((out / "wave").glob("wave.*.png"))) == 6 and not (out / "bad").exists()


def test_worker_on_another_environment_or_other_files_is_refused(tmp_path):
    shots, bad = farm.prepare_shots([WAVE], farm.FarmOptions(tmp_path, proxy_scale=0.25))
    assert bad == []
    task = shots[0].task
    other = farm.ShotTask(task.shot_path, task.settings, task.options, task.digest,
                          (("numpy", "1.0"),), task.topic)
    with pytest.raises(farm.FarmError, match=r"runs .*numpy .* \(the driver: 1.0\).*same checkout"):
        farm.render_chunk(other, 0, 0)
    other = farm.ShotTask(task.shot_path, task.settings, task.options, "0" * 64,
                          task.environment, task.topic)
    with pytest.raises(farm.FarmError, match="other input files than the driver"):
        farm.render_chunk(other, 0, 0)


def test_chunk_sizes():
    assert farm.split(10, 30, 8) == [(10, 17), (18, 25), (26, 30)]
    # about TARGET_TASK_SECONDS per task, but two tasks per worker when the job is small
    assert farm.chunk_frames(0.1, 10_000, 2) == 40
    assert farm.chunk_frames(0.1, 100, 4) == 7
    assert farm.chunk_frames(100.0, 100, 1) == 1
    assert farm.split_even(0, 100, 50) == [(0, 32), (33, 66), (67, 100)]
    assert farm.split_even(5, 5, 50) == [(5, 5)]


@pytest.fixture(scope="module")
def client():
    """A LocalCluster of 2 single-threaded worker processes (as `farm` starts by default)."""
    with farm.farm_client(workers=2) as c:
        yield c


def test_interrupted_farm_resumes_skipping_the_complete_chunks(tmp_path, reference, client):
    """A job stopped after its first chunk keeps that chunk in the manifest; --resume renders
    only the other chunks (the first one's files are not rewritten) to the same bytes."""
    opts = farm.FarmOptions(tmp_path, ("png", "exr"), "0-40", 0.25, chunk=6)
    shots, bad = farm.prepare_shots([WAVE], opts)
    done = []
    with pytest.raises(farm.Interrupted) as exc:
        farm.run_farm(client, shots, opts, progress=lambda *a: done.append(a),
                      stop=lambda: 130 if done else 0)
    assert exc.value.exit_code == 130
    out = tmp_path / "wave"
    manifest = json.loads((out / "wave.manifest.json").read_text())
    completed = {f for a, b in manifest["completed"] for f in range(a, b + 1)}
    assert completed and len(completed) < 41 and len(completed) % 6 == 0
    inodes = {f: (out / f"wave.{f:04d}.png").stat().st_ino for f in completed}
    opts = farm.FarmOptions(tmp_path, ("png", "exr"), "0-40", 0.25, chunk=6, resume=True)
    shots, bad = farm.prepare_shots([WAVE], opts)
    summary = farm.run_farm(client, shots, opts)
    assert summary.skipped == len(completed) and summary.frames == 41 - len(completed)
    assert {f: (out / f"wave.{f:04d}.png").stat().st_ino for f in completed} == inodes
    assert_same_folder(out, reference / "wave")


def test_a_failing_chunk_stops_the_job_or_only_its_shot_with_keep_going(tmp_path, client):
    """A chunk that fails on a worker (here: the worker reads other files than the driver)
    stops the job with one line naming the shot, or with --keep-going abandons that shot."""
    for keep_going in (False, True):
        out = tmp_path / f"k{keep_going}"
        opts = farm.FarmOptions(out, ("png",), "0-8", 0.25, chunk=3, keep_going=keep_going)
        shots, bad = farm.prepare_shots([WAVE, TALK], opts)
        t = shots[0].task
        shots[0].task = farm.ShotTask(t.shot_path, t.settings, t.options, "0" * 64,
                                      t.environment, t.topic)
        if not keep_going:
            with pytest.raises(farm.FarmError, match=rf"^shot {WAVE}: frames \d+-\d+: {WAVE.resolve()}: "
                               "worker .* reads other input files"):
                farm.run_farm(client, shots, opts)
            continue
        summary = farm.run_farm(client, shots, opts)
        assert len(summary.failed) == 1 and summary.failed[0].startswith(f"shot {WAVE}: frames")
        assert summary.shots == 1 and not list((out / "wave").glob("*.png"))
        assert len(list((out / "talk").glob("talk.*.png"))) == 9


def _start(cmd, env, log):
    return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)


def test_worker_killed_mid_task_loses_nothing(tmp_path, reference):
    """A scheduler and two workers of our own on 127.0.0.1; one worker is SIGKILLed while it
    renders: its chunk runs again on the other, and the files are still those of ``render``."""
    from distributed import Client

    bindir = Path(sys.executable).parent
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # the workers import this checkout
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "wb")
    procs = [_start([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                     "--no-dashboard", "--scheduler-file", str(sched_file)], env, log)]
    try:
        deadline = time.monotonic() + 60
        address = None
        while address is None and time.monotonic() < deadline:
            try:  # the scheduler writes the file after creating it: wait until it parses
                address = json.loads(sched_file.read_text())["address"]
            except (FileNotFoundError, ValueError, KeyError):
                time.sleep(0.1)
        assert address is not None, (tmp_path / "cluster.log").read_text()
        for i in range(2):
            procs.append(_start([str(bindir / "dask"), "worker", address, "--nthreads", "1",
                                 "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                                 "--name", f"w{i}", "--local-directory", str(tmp_path / "dw")],
                                env, log))
        with Client(address, timeout=30) as watch:
            watch.wait_for_workers(2, timeout=60)
            by_name = {f"w{i}": p.pid for i, p in enumerate(procs[1:])}
            pids = {w: by_name[info["name"]] for w, info in
                    watch.scheduler_info(n_workers=-1)["workers"].items()}
            out = tmp_path / "farm"
            cmd = [sys.executable, "-m", "sakuga_render.cli", "farm", str(WAVE), str(TALK),
                   "--out", str(out), "--frames", "0-40", "--chunk", "20", "--scheduler", address,
                   *SCALE]
            job = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
            victim = None
            while victim is None and time.monotonic() < deadline + 120 and job.poll() is None:
                busy = [w for w, keys in watch.processing().items()
                        if any(str(k).startswith("render-") for k in keys)]
                if busy and list(out.glob("*/*.png")):
                    victim = busy[0]
                else:
                    time.sleep(0.05)
            assert victim is not None, "the job ended before a worker could be killed"
            os.kill(pids[victim], signal.SIGKILL)
            stdout, stderr = job.communicate(timeout=300)
        assert job.returncode == 0, stderr
        assert "Traceback" not in stderr and "WARNING" not in stderr, stderr
        assert "farm: 2 shots, 82 frames" in stdout
        retries = int(stdout.split(" workers, ")[1].split()[0])
        assert retries >= 1, stdout
        for name in ("wave", "talk"):
            assert not list((out / name).glob(".*")), "a temporary file was left"
            assert_same_folder(out / name, reference / name)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()
        shutil.rmtree(tmp_path / "dw", ignore_errors=True)


def test_output_digest_is_the_manifest_digest(tmp_path):
    """The farm's driver writes the manifest ``render`` would: same digest for the options."""
    _, rig, plan = farm.load_shot_plan(WAVE, _settings())
    opts = RenderOptions(tmp_path, ("png",), (0, 2), 0.25, jobs=1)
    render(rig, plan, opts)
    manifest = json.loads((tmp_path / "wave.manifest.json").read_text())
    assert manifest["inputs"] == output_digest(rig, plan, opts)


def _spoil(out, name, frames):
    """Replace kept frames as a crash or a user might: garbage, an empty file (a --no-fsync
    render cut by a power loss), half a file, a whole frame of another size."""
    from PIL import Image

    (out / f"{name}.{frames[0]:04d}.png").write_bytes(b"not a png at all" * 100)
    (out / f"{name}.{frames[1]:04d}.png").write_bytes(b"")
    half = out / f"{name}.{frames[2]:04d}.exr"
    half.write_bytes(half.read_bytes()[: half.stat().st_size // 2])
    Image.new("RGBA", (8, 8)).save(out / f"{name}.{frames[3]:04d}.png")
    png = out / f"{name}.{frames[4]:04d}.png"
    data = bytearray(png.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one byte of the pixel data changed
    png.write_bytes(bytes(data))


def test_farm_resume_renders_spoiled_frames_again(tmp_path, reference, client):
    opts = farm.FarmOptions(tmp_path, ("png", "exr"), "0-40", 0.25, chunk=10)
    shots, _ = farm.prepare_shots([WAVE], opts)
    farm.run_farm(client, shots, opts)
    out = tmp_path / "wave"
    _spoil(out, "wave", [3, 5, 12, 15, 40])  # in the chunks 0-9, 10-19 and 40-40
    opts = farm.FarmOptions(tmp_path, ("png", "exr"), "0-40", 0.25, chunk=10, resume=True)
    shots, _ = farm.prepare_shots([WAVE], opts)
    summary = farm.run_farm(client, shots, opts)
    assert summary.skipped == 20 and summary.frames == 21
    assert_same_folder(out, reference / "wave")


@pytest.mark.parametrize("completed", ["[[0, Infinity]]", "[[0, 1e12]]", "[[0, 1000000000000]]",
                                       "[[-5, 3]]", "[[3, 1]]", "[[true, 2]]", "7", "[[0]]"])
def test_farm_resume_with_a_manifest_claiming_impossible_frames(tmp_path, reference, client,
                                                                completed):
    opts = farm.FarmOptions(tmp_path, ("png", "exr"), "0-40", 0.25, chunk=41)
    shots, _ = farm.prepare_shots([WAVE], opts)
    farm.run_farm(client, shots, opts)
    path = tmp_path / "wave" / "wave.manifest.json"
    doc = json.loads(path.read_text())
    path.write_text(json.dumps(doc).replace(json.dumps(doc["completed"]), completed))
    opts = farm.FarmOptions(tmp_path, ("png", "exr"), "0-40", 0.25, chunk=41, resume=True)
    shots, _ = farm.prepare_shots([WAVE], opts)
    summary = farm.run_farm(client, shots, opts)  # an unreadable manifest: render every frame
    assert summary.skipped == 0 and summary.frames == 41
    assert_same_folder(tmp_path / "wave", reference / "wave")


def test_a_scheduler_that_never_answers_is_given_up_on(tmp_path, capsys, monkeypatch):
    import socket

    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)  # accepts (the kernel completes the handshake) and never says a word
    address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
    monkeypatch.setattr(farm, "SCHEDULER_TIMEOUT", 1.0)
    t0 = time.monotonic()
    try:
        assert main(["farm", str(WAVE), "--out", str(tmp_path / "out"), "--scheduler", address,
                     *SCALE]) == 2
    finally:
        silent.close()
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err
    assert err == (f"sakuga-render: error: --scheduler {address}: accepted the connection but "
                   "did not answer within 1 s (is it a Dask scheduler?); start one with `dask "
                   "scheduler` and `dask worker ADDRESS` (see docs/farm.md)\n")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("jobs", ["0", "1000"])
def test_farm_worker_count_is_bounded(tmp_path, capsys, jobs):
    from sakuga_render.limits import MAX_JOBS

    assert main(["farm", str(WAVE), "--out", str(tmp_path / "out"), "--jobs", jobs]) == 2
    assert capsys.readouterr().err == (f"sakuga-render: error: --jobs {jobs}: expected 1 to "
                                       f"{MAX_JOBS} worker processes\n")
    assert not (tmp_path / "out").exists()


def test_the_farm_silences_every_dask_logger_it_imports():
    """Dask's own logging config gives distributed.client a level of its own (warning), so
    quieting 'distributed' alone still printed "Couldn't gather 1 keys, rescheduling" when a
    worker died mid-task: after farm_client, no Dask logger prints below CRITICAL."""
    import logging

    import distributed  # noqa: F401  (its import sets the config's levels)

    from sakuga_render.errors import SakugaError
    from sakuga_render.farm import farm_client

    logging.getLogger("distributed.client").setLevel(logging.WARNING)  # as Dask's config has it
    with pytest.raises(SakugaError):
        with farm_client(scheduler="tcp://127.0.0.1:1", timeout=0.1):
            pass
    names = [n for n in logging.root.manager.loggerDict
             if n.split(".")[0] in ("distributed", "tornado", "bokeh")]
    assert "distributed.client" in names
    loud = [n for n in names if logging.getLogger(n).getEffectiveLevel() < logging.CRITICAL]
    assert not loud, loud
