"""The review page (`sakuga-render review`): its data and files, and the page in a real browser.

The browser tests drive the system Chromium (Debian's ``chromium`` package,
which ``.ci/run`` installs) through the DevTools protocol (``tests/cdp.py``).
Without Chromium they fail: they are part of the suite, not optional.
"""

from __future__ import annotations

import io
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sakuga_render.cli import main
from sakuga_render.plan import build_plan
from sakuga_render import api
from sakuga_render.review.movie import FrameRenderer, panel_size
from sakuga_render.review.page import LiveSession, _digest, seconds_frames, write_page
from sakuga_render.review.timesheet import sheet_tracks
from sakuga_render.shot import apply_overrides
from sakuga_render.timing import Spacing

sys.path.insert(0, str(Path(__file__).parent))
from cdp import Browser, chromium_path  # noqa: E402

from rigkit import ROOT, WAVE
SHOT = WAVE
SCALE = 0.2  # 384x216 drawings: small enough to be quick, large enough to tell frames apart


@pytest.fixture(scope="module")
def wave():
    shot = api.open_shot(SHOT)
    return shot, shot.renderable_rig(), shot.motion, shot.plan, api.smooth_plan(shot)


@pytest.fixture(scope="module")
def page(wave, tmp_path_factory):
    shot, rig, motion, plan, smooth = wave
    folder = tmp_path_factory.mktemp("page")
    result = write_page(folder, shot.name, rig, plan, smooth, scale=SCALE)
    return folder, result


def _data(folder: Path) -> dict:
    text = (folder / "data.js").read_text()
    assert text.startswith("window.SAKUGA_REVIEW = ")
    return json.loads(text[len("window.SAKUGA_REVIEW = "):].rstrip().rstrip(";"))


def _expected_name(rig, plan, frame: int, size) -> str:
    pose = FrameRenderer(rig, plan, size, sources={}).pose(frame)
    return "img/" + _digest(pose.fingerprint(), size) + ".png"


def test_seconds_frames_labels():
    assert [seconds_frames(f) for f in (0, 1, 23, 24, 25, 48, 100)] == \
        ["0+00", "0+01", "0+23", "1+00", "1+01", "2+00", "4+04"]


def test_page_files_and_data(wave, page):
    shot, rig, motion, plan, smooth = wave
    folder, result = page
    for f in ("index.html", "review.js", "review.css", "data.js", "data.json"):
        assert (folder / f).is_file(), f
    html = (folder / "index.html").read_text()
    js = (folder / "review.js").read_text()
    # self-contained: no external URL anywhere in the page's own files
    for text in (html, js, (folder / "review.css").read_text()):
        assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:)?//", text)
        assert "http://" not in text.replace("http://www.w3.org/2000/svg", "")
    data = _data(folder)
    assert data == json.loads((folder / "data.json").read_text())
    size = tuple(data["size"])
    assert size == panel_size(rig, SCALE)
    n = plan.n_frames
    assert data["n_frames"] == n and len(data["sakuga"]["images"]) == n
    # every drawing is a file, each distinct pose rendered once, and every frame points at its own
    files = sorted(p.name for p in (folder / "img").iterdir())
    assert sorted(Path(u).name for u in data["images"]) == files
    assert result.drawings == len(files)
    for which, p in (("sakuga", plan), ("smooth", smooth)):
        for f in range(n):
            assert data["images"][data[which]["images"][f]] == _expected_name(rig, p, f, size)
    sakuga_distinct = len(set(data["sakuga"]["images"]))
    assert sakuga_distinct < n and len(set(data["smooth"]["images"])) > 2 * sakuga_distinct
    # a held frame references the image of its drawing's first frame
    starts = plan.time_map.starts
    held = [f for f in range(1, n) if not starts[f]]
    assert held
    assert any(data["sakuga"]["images"][f] == data["sakuga"]["images"][f - 1] for f in held)
    # the drawing matches the renderer's pixels
    f = 22
    rendered = FrameRenderer(rig, plan, size).rgb(f)
    img = np.asarray(Image.open(folder / data["images"][data["sakuga"]["images"][f]]).convert("RGB"))
    assert np.array_equal(img, rendered)
    # exposure sheet = the timesheet's tracks; keys marked on the body track where keys start
    tracks = sheet_tracks(plan)
    assert [t["name"] for t in data["xsheet"]] == [t.name for t in tracks] == ["body", "mouth", "eyes"]
    assert [tuple(t["ids"]) for t in data["xsheet"]] == [t.ids for t in tracks]
    body = data["xsheet"][0]
    assert [f for f in range(n) if body["keys"][f]] == list(plan.time_map.keys)
    assert data["labels"][24] == "1+00"
    # summary: keys, blinks with O_term and n_eye, speech ranges
    s = data["summary"]
    assert [k["frame"] for k in s["keys"]] == list(plan.time_map.keys)
    assert s["blinks"] and all({"o_term", "n_eye", "window"} <= set(b) for b in s["blinks"])
    assert s["speech_ranges"]
    # graphs: both eyes blink in sync in the sample: one merged row; no group is empty
    groups = {g["name"]: g["rows"] for g in data["graphs"]}
    assert {"body", "mouth", "eyes"} <= set(groups)
    assert len(groups["eyes"]) == 1 and " = " in groups["eyes"][0]["label"]
    assert all(len(r["smooth"]) == len(r["sakuga"]) == n for rows in groups.values() for r in rows)


def test_page_is_deterministic_and_replaces_stale_drawings(wave, page, tmp_path):
    shot, rig, motion, plan, smooth = wave
    folder, _ = page
    stale = tmp_path / "img" / "0123456789abcdef.png"
    stale.parent.mkdir()
    stale.write_bytes(b"old")
    keep = tmp_path / "img" / "notes.txt"
    keep.write_text("mine")
    write_page(tmp_path, shot.name, rig, plan, smooth, scale=SCALE)
    assert not stale.exists() and keep.exists()
    for f in ("data.js", "index.html"):
        assert (tmp_path / f).read_bytes() == (folder / f).read_bytes()
    for p in (folder / "img").iterdir():
        assert (tmp_path / "img" / p.name).read_bytes() == p.read_bytes()


def test_review_cli_errors(tmp_path, capsys):
    afile = tmp_path / "a.txt"
    afile.write_text("x")
    cases = [
        (["review", str(SHOT), "-o", str(afile)], "--out must be a folder"),
        (["review", str(SHOT)], "give -o DIR"),
        (["review", str(SHOT), "-o", str(tmp_path / "p"), "--scale", "2"], "--scale 2"),
        (["review", str(SHOT), "-o", str(tmp_path / "p"), "--koma", "0"], "--koma 0"),
    ]
    for argv, message in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert not (tmp_path / "p").exists()


def test_live_session_replans(wave, page, tmp_path):
    shot, rig, motion, plan, smooth = wave
    folder, _ = page
    shutil.copytree(folder, tmp_path / "live")
    session = LiveSession(tmp_path / "live", shot.name, rig, motion, shot.settings, scale=SCALE)
    same = session.replan({})
    assert same["poses"] == {} and all(same["images"])  # every drawing is already on disk
    # the frame the page shows (here 40) has its new drawing posed at once; the other new
    # drawings are pending until the page asks for them
    doc = session.replan({"koma": 2, "spacing": "even", "seed": 3, "frame": 40})
    want = build_plan(shot.name, rig, motion,
                      apply_overrides(shot.settings, koma=2, seed=3, spacing=Spacing.EVEN))
    assert doc["summary"] == json.loads(json.dumps(want.summary()))
    size = panel_size(rig, SCALE)
    new = {f for f in range(want.n_frames)
           if _expected_name(rig, want, f, size)[4:] not in session.on_disk}
    at40 = doc["sakuga"]["images"][40]
    assert 40 in new and list(doc["poses"]) == [at40] and doc["images"][at40] is None
    pending = dict(doc["pending"])
    assert {doc["sakuga"]["images"][f] for f in new} - {at40} <= set(pending)
    assert all(doc["images"][i] is None for i in pending)
    got = session.poses({"ids": list(pending.values())})["drawings"]
    assert set(got) == set(pending.values())
    # a pending drawing is either one already on disk (other values, the same picture) or a pose
    by_index = {i: got[p] for i, p in pending.items()}
    for f in range(want.n_frames):
        i = doc["sakuga"]["images"][f]
        if i in by_index:
            name = _expected_name(rig, want, f, size)
            assert by_index[i] == ({"image": name, "name": name[4:]} if f not in new
                                   else by_index[i])
            assert ("layers" in by_index[i]) == (f in new)
    for layers in [doc["poses"][at40]] + [d["layers"] for d in got.values() if "layers" in d]:
        for url, m, opacity, blend in layers:
            assert blend in ("source-over", "lighter", "multiply", "screen")
            assert (tmp_path / "live" / url).is_file() and len(m) == 6 and 0 < opacity <= 1
    # a pose the page gets is the renderer's pose of that frame
    f = min(f for f in new if doc["sakuga"]["images"][f] in pending)
    pose = FrameRenderer(rig, want, size, sources=session.sources).pose(f)
    assert got[pending[doc["sakuga"]["images"][f]]]["layers"] == session._pose_json(pose)
    # a timing tried before is not planned again: the same plan, its drawings posed now
    planned = session.planned
    again = session.replan({"koma": 2, "spacing": "even", "seed": 3, "frame": 40})
    assert session.planned == planned and again["pending"] == []
    assert again["summary"] == doc["summary"] and again["xsheet"] == doc["xsheet"]
    assert again["sakuga"]["drawing"] == doc["sakuga"]["drawing"]
    assert [again["names"][i] for i in again["sakuga"]["images"]] == \
        [_expected_name(rig, want, f, size)[4:] for f in range(want.n_frames)]
    # the drawings the page says it has come as their names only: no layers, no image
    have = [again["names"][i] for i in again["poses"]]
    assert have
    held = session.replan({"koma": 2, "spacing": "even", "seed": 3, "frame": 40, "have": have})
    assert held["poses"] == {} and held["names"] == again["names"]
    assert all(held["images"][again["names"].index(n)] is None for n in have)
    assert held["images"] == [None if n in have else u
                              for n, u in zip(again["names"], again["images"])]
    with pytest.raises(Exception, match="have: expected a list"):
        session.replan({"have": "x.png"})
    # a re-plan that comes while drawings are posed stops the posing at the next drawing
    doc = session.replan({"koma": 4, "frame": 40})
    ids = [p for _, p in doc["pending"]]
    assert len(ids) >= 3
    resolve = session.memo.resolve

    def resolve_then_replan(i):
        session._replans += 1  # what `replan` does first, as if it came from another thread
        session.memo.resolve = resolve
        return resolve(i)

    session.memo.resolve = resolve_then_replan
    part = session.poses({"ids": ids})
    assert list(part["drawings"]) == ids[:1] and part["stale"]
    assert not session.poses({"ids": ids[1:]})["stale"]
    # asked again after another re-plan, an old drawing is refused in one line
    session.replan({"koma": 3})
    with pytest.raises(Exception, match="it was re-planned since"):
        session.poses({"ids": list(pending.values())[:1]})
    with pytest.raises(Exception, match="ask at most"):
        session.poses({"ids": ["~x"] * 300})
    with pytest.raises(Exception, match="frame 500"):
        session.replan({"frame": 500})
    with pytest.raises(Exception, match="koma is the frames"):
        session.replan({"koma": 0})
    with pytest.raises(Exception, match="spacing 'wobbly'"):
        session.replan({"spacing": "wobbly"})
    with pytest.raises(Exception, match="unknown setting"):
        session.replan({"fps": 30})


# ---------------------------------------------------------------------------
# in a real browser


@pytest.fixture(scope="module")
def browser():
    exe = chromium_path()
    if exe is None:
        pytest.fail("the review page tests need Chromium: apt-get install -y chromium "
                    "(.ci/run installs it)")
    b = Browser(exe, size=(1800, 1200))
    yield b
    b.close()


def _canvas_png(b: Browser, canvas_id: str) -> np.ndarray:
    """The canvas as shown on screen, at its own pixel size (CSS scaling turned off)."""
    box = b.evaluate(f"(() => {{ const r = document.getElementById('{canvas_id}')"
                     ".getBoundingClientRect(); return [r.x, r.y, r.width, r.height]; })()")
    assert all(float(v).is_integer() for v in box), box  # on whole pixels: no resampling
    png = b.screenshot({"x": box[0], "y": box[1], "width": box[2], "height": box[3]})
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def _natural_size(b: Browser) -> None:
    b.evaluate("(() => { const s = document.createElement('style'); s.textContent = "
               "'#panels canvas { width: auto !important; } #panels figure { flex: 0 0 auto; } "
               "header { height: 40px; overflow: hidden; } #panels figcaption { display: none; }'; "
               "document.head.appendChild(s); })()")


def _open(b: Browser, url: str, natural: bool = True) -> None:
    """Load the page at ``url`` afresh (events cleared) and wait until its drawings are ready."""
    b.events.clear()
    b.navigate(url)
    b.wait_for("document.body.dataset.ready === '1'")
    if natural:
        _natural_size(b)


def _press_and_look(b: Browser, frame: int, key: str, code: str, keycode: int):
    """The sakuga panel at ``frame`` before and after pressing ``key``."""
    b.evaluate(f"sakugaReview.seek({frame})")
    _settle(b)
    before = _canvas_png(b, "sakuga")
    b.key(key, code, keycode)
    _settle(b)
    return before, _canvas_png(b, "sakuga")


def _settle(b: Browser) -> None:
    b.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))",
               await_promise=True)


def test_static_page_in_chromium(browser, wave, page):
    shot, rig, motion, plan, smooth = wave
    folder, _ = page
    b = browser
    _open(b, (folder / "index.html").as_uri())
    data = _data(folder)
    size = tuple(data["size"])
    n = plan.n_frames

    # scrubbing: the scrub bar's input shows that frame's drawing, and the pixels are the PNG's
    for f in (0, 22, 57, n - 1):
        b.evaluate(f"(() => {{ const s = document.getElementById('scrub'); s.value = {f}; "
                   "s.dispatchEvent(new Event('input', {bubbles: true})); })()")
        _settle(b)
        assert b.evaluate("sakugaReview.state.frame") == f
        assert b.evaluate("document.getElementById('sakuga').dataset.image") == \
            _expected_name(rig, plan, f, size)
        assert b.evaluate("document.getElementById('smooth').dataset.image") == \
            _expected_name(rig, smooth, f, size)
        shown = _canvas_png(b, "sakuga")
        want = np.asarray(Image.open(folder / _expected_name(rig, plan, f, size)).convert("RGB"))
        assert shown.shape == want.shape
        assert np.abs(shown - want).mean() < 1.0
        row = b.evaluate("document.querySelector('#xsheet tr.current').dataset.frame")
        assert int(row) == f
        assert b.evaluate("document.querySelector('#xsheet tr.current td.sf').textContent") == \
            seconds_frames(f)

    # keyboard: ] and [ go to the next / previous drawing, arrows step one frame
    starts = [f for f in range(n) if plan.time_map.starts[f]]
    b.evaluate("sakugaReview.seek(22)")
    b.key("]", "BracketRight", 221)
    nxt = min(s for s in starts if s > 22)
    assert b.evaluate("sakugaReview.state.frame") == nxt
    b.key("[", "BracketLeft", 219)
    b.key("[", "BracketLeft", 219)
    prev = max(s for s in starts if s < nxt)
    assert b.evaluate("sakugaReview.state.frame") == max(s for s in starts if s < prev)
    b.key("ArrowRight", "ArrowRight", 39)
    assert b.evaluate("sakugaReview.state.frame") == max(s for s in starts if s < prev) + 1
    b.key("ArrowLeft", "ArrowLeft", 37)
    b.key("ArrowLeft", "ArrowLeft", 37)
    assert b.evaluate("sakugaReview.state.frame") == max(s for s in starts if s < prev) - 1

    # toggle: one view; t switches it from sakuga to smooth, and the pixels change
    f = next(f for f in range(n) if data["sakuga"]["images"][f] != data["smooth"]["images"][f]
             and f > 30)
    b.evaluate(f"sakugaReview.seek({f})")
    b.evaluate("sakugaReview.setMode('toggle')")
    _settle(b)
    before = _canvas_png(b, "single")
    assert b.evaluate("document.getElementById('single').dataset.image") == \
        _expected_name(rig, plan, f, size)
    b.key("t", "KeyT", 84)
    _settle(b)
    after = _canvas_png(b, "single")
    assert b.evaluate("document.getElementById('single').dataset.image") == \
        _expected_name(rig, smooth, f, size)
    assert np.abs(before - after).mean() > 0.5
    want = np.asarray(Image.open(folder / _expected_name(rig, smooth, f, size)).convert("RGB"))
    assert np.abs(after - want).mean() < 1.0

    # wipe: the left half is smooth, the right half sakuga
    b.evaluate("sakugaReview.setMode('wipe')")
    _settle(b)
    wiped = _canvas_png(b, "single")
    w = size[0]
    sak = np.asarray(Image.open(folder / _expected_name(rig, plan, f, size)).convert("RGB"))
    assert np.abs(wiped[:, : w // 2 - 2] - want[:, : w // 2 - 2]).mean() < 1.0
    assert np.abs(wiped[:, w // 2 + 2:] - sak[:, w // 2 + 2:]).mean() < 1.0

    # onion skin changes the picture of a frame between two different drawings
    b.evaluate("sakugaReview.setMode('side')")
    plain, onion = _press_and_look(b, nxt, "n", "KeyN", 78)
    assert np.abs(plain - onion).mean() > 0.3

    # play: space starts, frames advance, space stops
    b.key("n", "KeyN", 78)
    b.evaluate("sakugaReview.seek(0)")
    b.key(" ", "Space", 32)
    b.wait_for("sakugaReview.state.frame > 5")
    b.key(" ", "Space", 32)
    assert b.evaluate("sakugaReview.state.playing") is False

    # the graphs' playhead follows the frame
    b.evaluate("sakugaReview.seek(50)")
    x50 = float(b.evaluate("document.querySelector('.playhead').getAttribute('x1')"))
    b.evaluate("sakugaReview.seek(60)")
    x60 = float(b.evaluate("document.querySelector('.playhead').getAttribute('x1')"))
    assert x60 > x50
    assert b.evaluate("document.getElementById('live').hidden") is True  # no server: no live form
    assert b.console_errors() == []


def test_served_page_replans_live(browser, wave, tmp_path):
    shot, rig, motion, plan, smooth = wave
    proc = subprocess.Popen([sys.executable, "-m", "sakuga_render.cli", "review", str(SHOT),
                             "-o", str(tmp_path / "page"), "--serve", "--port", "0",
                             "--scale", str(SCALE), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        m = re.match(r"serving (http://127\.0\.0\.1:\d+/) ", line)
        assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
        b = browser
        b.events.clear()
        b.navigate(m.group(1))
        b.wait_for("document.body.dataset.ready === '1'")
        b.wait_for("!document.getElementById('live').hidden")
        _natural_size(b)
        assert b.evaluate("document.getElementById('live-koma').value") == "3"
        assert b.evaluate("sakugaReview.data().summary.drawings") == plan.summary()["drawings"]
        # change koma in the page, as a user types it
        b.evaluate("(() => { const k = document.getElementById('live-koma'); k.focus(); k.select(); })()")
        b.call("Input.insertText", {"text": "2"})
        b.wait_for("sakugaReview.state.version >= 1")
        # the frame on screen comes first, then every new drawing the server poses when asked
        b.wait_for("document.body.dataset.complete === '1'")
        assert int(b.evaluate("document.body.dataset.shownMs")) > 0
        want = build_plan(shot.name, rig, motion, apply_overrides(shot.settings, koma=2))
        assert b.evaluate("sakugaReview.data().settings.koma") == 2
        assert b.evaluate("sakugaReview.data().summary.drawings") == want.summary()["drawings"] \
            != plan.summary()["drawings"]
        body = b.evaluate("Array.from(document.querySelectorAll('#xsheet tbody tr'))"
                          ".map(tr => tr.cells[1].textContent)")
        ids = [str(int(d)) for d in want.time_map.drawing]
        assert body == [d if i == 0 or d != ids[i - 1] else "" for i, d in enumerate(ids)]
        # a new drawing is composited in the browser from its pose: it matches the renderer
        doc = b.evaluate("(() => { const d = sakugaReview.data(); return "
                         "{images: d.images, frames: d.sakuga.images}; })()")
        new = [f for f in range(want.n_frames) if doc["images"][doc["frames"][f]] is None]
        moved = np.abs(want.time_map.tau - plan.time_map.tau)
        f = max(new, key=lambda i: (moved[i], -i))  # the new drawing furthest from the old one
        b.evaluate(f"sakugaReview.seek({f})")
        _settle(b)
        assert b.evaluate("document.getElementById('sakuga').dataset.image").startswith("pose:")
        shown = _canvas_png(b, "sakuga")
        rendered = FrameRenderer(rig, want, panel_size(rig, SCALE)).rgb(f).astype(np.int16)
        diff = np.abs(shown - rendered)
        assert diff.mean() < 1.5 and np.percentile(diff, 99) < 40
        old = FrameRenderer(rig, plan, panel_size(rig, SCALE)).rgb(f).astype(np.int16)
        assert np.abs(shown - old).mean() > 2 * diff.mean()  # it is the re-timed frame
        # back to a timing tried before: its drawings come from the page's own store, none
        # is composited again (koma 3's are files, koma 2's were composited above)
        for version, koma in ((2, "3"), (3, "2")):
            composites = b.evaluate("sakugaReview.state.composites")
            b.evaluate("(() => { const k = document.getElementById('live-koma'); k.focus(); "
                       "k.select(); })()")
            b.call("Input.insertText", {"text": koma})
            b.wait_for(f"document.body.dataset.complete === '{version}'")
        assert b.evaluate("sakugaReview.state.composites") == composites
        assert b.evaluate("sakugaReview.data().summary.drawings") == want.summary()["drawings"]
        b.evaluate(f"sakugaReview.seek({f})")
        _settle(b)
        assert np.abs(_canvas_png(b, "sakuga") - shown).max() == 0  # the same drawing
        # a bad value is reported in the page, and nothing breaks
        b.evaluate("(() => { const k = document.getElementById('live-tame'); k.value = '0.5'; "
                   "k.dispatchEvent(new Event('input', {bubbles: true})); })()")
        b.wait_for("document.getElementById('live-status').textContent.includes('must be > 1')")
        errors = [e for e in b.console_errors() if "400 (Bad Request)" not in e]
        assert errors == []
    finally:
        proc.terminate()  # the server this test started, by its own handle
        proc.communicate(timeout=30)


def test_audio_driven_mouth_row_carries_the_dialogue():
    from sakuga_render.review.page import _graphs

    shot = api.open_shot(ROOT / "rigs" / "hana" / "talk.shot.json")
    plan = shot.plan
    groups = {g["name"]: g["rows"] for g in _graphs(plan, api.smooth_plan(shot), shot.rig)}
    (mouth,) = groups["mouth"]
    assert mouth["audio"]["file"] == "dialogue.wav"
    assert mouth["audio"]["loudness"] == [round(float(v), 4) for v in plan.mouth.audio.heard]
    assert all(r["audio"] is None for name, rows in groups.items() if name != "mouth"
               for r in rows)


# ---------------------------------------------------------------------------
# saving the decision


def _serve(shot_path: Path, folder: Path):
    """``review SHOT --serve`` on a free port: the process and the page's URL."""
    proc = subprocess.Popen([sys.executable, "-m", "sakuga_render.cli", "review", str(shot_path),
                             "-o", str(folder), "--serve", "--port", "0",
                             "--scale", str(SCALE), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    line = proc.stdout.readline()
    m = re.match(r"serving (http://127\.0\.0\.1:\d+/) ", line)
    if not m:
        proc.terminate()
        raise AssertionError((line, proc.communicate(timeout=30)[1]))
    return proc, m.group(1)


def _type(b: Browser, field: str, text: str) -> None:
    b.evaluate(f"(() => {{ const k = document.getElementById('{field}'); k.focus(); k.select(); }})()")
    b.call("Input.insertText", {"text": text})


def test_served_page_saves_to_the_shot_and_undoes(browser, tmp_path):
    from sakuga_render.shot import load_shot
    from test_review_decision import shot_copy

    path = shot_copy(tmp_path)
    before = path.read_text()
    settings = load_shot(path).settings
    proc, url = _serve(path, tmp_path / "page")
    try:
        b = browser
        b.events.clear()
        b.navigate(url)
        b.wait_for("document.body.dataset.ready === '1'")
        b.wait_for("!document.getElementById('save').hidden")
        assert b.evaluate("document.getElementById('save').disabled") is True  # nothing chosen
        _type(b, "live-koma", "2")
        b.wait_for("sakugaReview.state.version >= 1")
        assert b.evaluate("document.getElementById('decision-command').textContent") == \
            f"sakuga-render review {path} --koma 2 --save"
        b.evaluate("document.getElementById('save').click()")
        b.wait_for("document.body.dataset.saves === '1'")
        assert load_shot(path).settings == apply_overrides(settings, koma=2)
        assert path.read_text() == before.replace('"koma": 3,\n    "spacing"',
                                                  '"koma": 2,\n    "spacing"')
        assert (tmp_path / "wave.shot.json.bak").read_text() == before
        assert "saved koma 2 into" in b.evaluate("document.getElementById('save-status').textContent")
        # the saved values are the page's new base: nothing left to save
        assert b.evaluate("document.getElementById('save').disabled") is True
        assert b.evaluate("document.getElementById('decision-note').textContent").endswith(
            "has these settings")
        # the server saves this shot only, and only into its own file
        status = b.evaluate("fetch('/api/save', {method: 'POST', headers: {'Content-Type': "
                            "'application/json'}, body: JSON.stringify({shot: 'talk', changes: "
                            "{koma: 1}})}).then(r => r.json().then(d => [r.status, d.error]))",
                            await_promise=True)
        assert status == [400, "this server saves the shot 'wave' only, not 'talk'"]
        assert load_shot(path).settings.koma == 2
        b.evaluate("document.getElementById('undo').click()")
        b.wait_for("document.body.dataset.saves === '2'")
        assert path.read_text() == before and not (tmp_path / "wave.shot.json.bak").exists()
        assert b.evaluate("document.getElementById('live-koma').value") == "3"
        assert b.evaluate("document.getElementById('undo').hidden") is True
        assert sorted(p.name for p in tmp_path.iterdir()) == ["page", "wave.shot.json"]
        errors = [e for e in b.console_errors() if "400 (Bad Request)" not in e]
        assert errors == []
    finally:
        proc.terminate()  # the server this test started, by its own handle
        proc.communicate(timeout=30)


def test_static_page_shows_the_command_that_saves(browser, tmp_path, capsys):
    import shlex

    from sakuga_render.shot import load_shot
    from test_review_decision import shot_copy

    path = shot_copy(tmp_path)
    settings = load_shot(path).settings
    assert main(["review", str(path), "-o", str(tmp_path / "page"), "--scale", str(SCALE),
                 "--quiet"]) == 0
    b = browser
    b.events.clear()
    b.navigate((tmp_path / "page" / "index.html").as_uri())
    b.wait_for("document.body.dataset.ready === '1'")
    assert b.evaluate("document.getElementById('save').hidden") is True  # no server
    assert b.evaluate("document.getElementById('live').hidden") is False
    _type(b, "live-tame", "3")
    b.evaluate("(() => { const s = document.getElementById('live-spacing'); s.value = 'even'; "
               "s.dispatchEvent(new Event('input', {bubbles: true})); })()")
    command = b.evaluate("document.getElementById('decision-command').textContent")
    assert command == f"sakuga-render review {path} --spacing even --tame 3 --save"
    assert "not served: paste this" in b.evaluate(
        "document.getElementById('decision-note').textContent")
    # the command does what it says
    words = shlex.split(command)
    assert main(words[1:]) == 0
    assert load_shot(path).settings == apply_overrides(settings, spacing=Spacing.EVEN, tame=3.0)
    assert b.console_errors() == []


# ---------------------------------------------------------------------------
# sound, dialogue track, camera column, player


TALK = ROOT / "rigs" / "hana" / "talk.shot.json"


@pytest.fixture(scope="module")
def talk_page(tmp_path_factory):
    folder = tmp_path_factory.mktemp("talk")
    assert main(["review", str(TALK), "-o", str(folder), "--scale", str(SCALE), "--quiet"]) == 0
    return folder


def test_talk_page_carries_its_dialogue(talk_page):
    import wave as wavefile

    from sakuga_render.audio import read_wav, shot_samples

    shot = api.open_shot(TALK)
    plan = shot.plan
    data = _data(talk_page)
    n = plan.n_frames
    wav = read_wav(ROOT / "rigs" / "hana" / "dialogue.wav")
    assert data["audio"]["url"] == "audio/dialogue.wav"
    # the page's sound is the shot's length, sample for sample what the movie carries
    with wavefile.open(str(talk_page / "audio" / "dialogue.wav"), "rb") as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, wav.rate)
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
    want = np.round(np.clip(shot_samples(wav, n), -1, 1) * 32767).astype("<i2")
    assert np.array_equal(pcm, want) and len(pcm) == round(n * wav.rate / 24)
    # the waveform: 4 peaks a frame, loud in the speech the plan found and quiet outside it
    peaks = np.array(data["waveform"]["peak"]).reshape(n, data["waveform"]["bins_per_frame"])
    assert peaks.max() == 1.0
    speech = np.zeros(n, bool)
    for a, b in data["dialogue"]["speech_audio"]:
        speech[a:b + 1] = True
    assert data["dialogue"]["speech_audio"] == [list(r) for r in plan.mouth.audio.audio_ranges]
    assert peaks[speech].max(axis=1).mean() > 4 * peaks[~speech].max(axis=1).mean()
    f = int(np.argmax(peaks.max(axis=1)))
    a = round(f * wav.rate / 24)
    assert abs(np.abs(wav.samples[a:a + wav.rate // 24]).max() / np.abs(wav.samples).max()
               - peaks[f].max()) < 1e-3
    holds = data["dialogue"]["holds"]
    assert [h["shape"] for h in holds] == [h.shape.value for h in plan.mouth.audio.holds]
    assert data["pan"] is None  # no camera in the talk shot


def test_look_page_shows_the_lines_syllables_under_the_waveform(browser, tmp_path):
    shot = api.open_shot(ROOT / "rigs" / "hana" / "look.shot.json")
    plan = shot.plan
    assert main(["review", str(ROOT / "rigs" / "hana" / "look.shot.json"), "-o",
                 str(tmp_path / "page"), "--scale", "0.1", "--quiet"]) == 0
    d = _data(tmp_path / "page")["dialogue"]
    assert d["line"] == shot.settings.mouth.line == "ほら、あっちを見て！ねえーっ！"
    assert d["sounds"] == "".join(plan.mouth.line) and set(d["sounds"]) >= set("oai")
    assert d["vowels"] == list(plan.mouth.sounds) and len(d["vowels"]) == plan.n_frames
    syl = [(y.text, y.sound, y.first, y.last) for y in plan.mouth.syllables]
    assert [(y["text"], y["sound"], *y["frames"]) for y in d["syllables"]] == syl
    assert "".join(t for t, *_ in syl) == "ほらあっちをみてねえーっ" and len(syl) == 12
    # each syllable is said inside a stretch of speech the mouth found, in order
    speech = {f for a, b2 in d["speech"] for f in range(a, b2 + 1)}
    assert all(a in speech and b2 in speech and a <= b2 for _, _, a, b2 in syl)
    assert all(s1[3] < s2[2] for s1, s2 in zip(syl, syl[1:]))
    # the mouth shows the syllable's sound on its frames (the vowels track of the sheet)
    vowel_track = next(t for t in sheet_tracks(plan) if t.name == "vowels")
    assert all(v in vowel_track.ids[a:b2 + 1] for _, v, a, b2 in syl)
    b = browser
    _open(b, (tmp_path / "page" / "index.html").as_uri(), natural=False)
    shown = b.evaluate("[...document.querySelectorAll('#xsheet tbody tr')].map(tr => { "
                       "const td = tr.querySelector('td.snd'); return [td.dataset.syllable || '', "
                       "td.classList.contains('syl'), td.classList.contains('syl-end'), "
                       "td.textContent]; })")
    assert [(f, t) for f, (t, *_) in enumerate(shown) if t] == [(a, t) for t, _, a, _ in syl]
    # the sound shows once, in the vowels column: the syllable is written without it
    assert [text for t, _, _, text in shown if t] == [t for t, *_ in syl]
    heads = b.evaluate("[...document.querySelectorAll('#xsheet thead th')].map(th => th.textContent)")
    assert "vowels" in heads
    assert [f for f, (_, on, *_) in enumerate(shown) if on] == \
        [f for *_, a, b2 in syl for f in range(a, b2 + 1)]
    assert [f for f, (_, _, end, _) in enumerate(shown) if end] == [b2 for *_, b2 in syl]
    # the shout's shake (ブレ): its column, each shaken frame's offset
    from sakuga_render.review.timesheet import shake_column
    assert "shake" in heads
    cells = b.evaluate("[...document.querySelectorAll('#xsheet tbody tr')].map(tr => "
                       "tr.querySelector('td.shake').textContent)")
    assert cells == shake_column(plan) and sum(1 for c in cells if c) >= 18
    assert b.console_errors() == []
    # the talk shot has no line: no vowels
    assert api.open_shot(TALK).plan.mouth.line == ()


def test_pan_column_of_a_camera_move(browser, tmp_path):
    shot = api.open_shot(ROOT / "rigs" / "hana" / "pan.shot.json")
    from sakuga_render.review.page import _pan

    pan = _pan(shot.plan)
    cam = [c for c in shot.plan.channels if c.target.kind == "camera"]
    assert pan["channels"] == [c.target.label for c in cam] == ["camera.x"]
    assert pan["values"][0] == [round(float(v), 4) for v in cam[0].values]
    moves = np.abs(np.diff(cam[0].values)) > 1e-9
    assert pan["moves"] == [False] + [bool(m) for m in moves]
    # in the page: a PAN column, the camera's place where its move starts and where it ends
    assert main(["review", str(ROOT / "rigs" / "hana" / "pan.shot.json"), "-o",
                 str(tmp_path / "page"), "--scale", "0.1", "--quiet"]) == 0
    assert _data(tmp_path / "page")["pan"] == pan
    b = browser
    b.navigate((tmp_path / "page" / "index.html").as_uri())
    b.wait_for("document.body.dataset.ready === '1'")
    heads = b.evaluate("Array.from(document.querySelectorAll('#xsheet th')).map(t => t.textContent)")
    assert heads[-2:] == ["PAN", "note"] and "PAN" not in heads[:-2]
    cells = b.evaluate("Array.from(document.querySelectorAll('#xsheet tbody td.pan'))"
                       ".map(td => [td.textContent, td.classList.contains('hold')])")
    n = shot.plan.n_frames
    x = cam[0].values
    last = max(f for f in range(n) if pan["moves"][f])
    labelled = [f for f, (text, _) in enumerate(cells) if text]
    assert labelled[0] == 0 and cells[0][0] == f"x {round(float(x[0]), 1):g}"
    assert last in labelled and cells[last][0] == f"x {round(float(x[last]), 1):g}"
    assert all(hold for f, (text, hold) in enumerate(cells) if 0 < f < last and not text)
    assert b.console_errors() == []


def _frame_and_sound(b: Browser):
    """The page's frame, the sound's position (in frames) that picked it, and whether the
    sound is paused, read together after an animation frame."""
    state = b.evaluate("new Promise(r => requestAnimationFrame(() => setTimeout(() => "
                       "r([sakugaReview.state.frame, sakugaReview.state.clock, "
                       "sakugaReview.state.heard, sakugaAudio.currentTime, sakugaAudio.paused]))))",
                       await_promise=True)
    frame, clock, heard, now, paused = state
    if clock == "sound":  # the frame on screen is the sound's frame at that moment
        assert frame == int(heard * 24 + 1e-6) and now >= heard, state
    return frame, now * 24, paused, clock


def test_talk_page_plays_its_dialogue_in_sync_in_chromium(browser, talk_page):
    b = browser
    b.events.clear()
    b.navigate((talk_page / "index.html").as_uri())
    b.wait_for("document.body.dataset.ready === '1' && sakugaAudio.readyState >= 2")
    data = _data(talk_page)
    n = data["n_frames"]
    # the sheet's dialogue track: one cell a frame, its bars the waveform, speech in yellow
    cells = b.evaluate("Array.from(document.querySelectorAll('#xsheet tbody td.snd')).map(td => "
                       "[td.classList.contains('speech'), td.children.length, "
                       "parseFloat(td.children[1].style.width)])")
    assert len(cells) == n and all(c[1] == 4 for c in cells)
    speech = {f for a, z in data["dialogue"]["speech_audio"] for f in range(a, z + 1)}
    assert {f for f, c in enumerate(cells) if c[0]} == speech
    assert [c[2] for c in cells] == [round(100 * data["waveform"]["peak"][4 * f + 1], 1)
                                     for f in range(n)]
    # play from frame 30: the sound starts at 30/24 s and the frames follow its clock
    b.evaluate("sakugaReview.seek(30)")
    b.key(" ", "Space", 32)
    # the audio has started when it plays and its seek is done (setting currentTime alone makes
    # it > 0 at once); the page's clock then reads the sound (a loaded machine may take > 1 s to
    # start it, when the page runs on its own clock until the sound plays)
    b.wait_for("!sakugaAudio.paused && !sakugaAudio.seeking && sakugaAudio.readyState >= 3 && "
               "sakugaReview.state.clock === 'sound'")
    assert b.evaluate("sakugaReview.state.soundFrom") == 30
    assert b.evaluate("sakugaAudio.currentTime") * 24 >= 30
    for _ in range(4):
        frame, heard, paused, clock = _frame_and_sound(b)
        assert not paused and clock == "sound"
    b.key("k", "KeyK", 75)  # stop: the sound stops with the picture
    assert b.evaluate("sakugaAudio.paused") is True
    # loop in 10, out 20: the sound goes back to frame 10 with the picture
    b.evaluate("sakugaReview.seek(10)")
    b.key("i", "KeyI", 73)
    b.evaluate("sakugaReview.seek(20)")
    b.key("o", "KeyO", 79)
    assert b.evaluate("sakugaReview.range()") == [10, 20]
    assert b.evaluate("document.getElementById('range-info').textContent") == \
        "loop 10-20 (0+10-0+20)"
    b.key("Home", "Home", 36)
    assert b.evaluate("sakugaReview.state.frame") == 10
    b.key("l", "KeyL", 76)
    seen = set()
    end = time.monotonic() + 30  # a loaded machine may sample few frames a loop: look longer
    while time.monotonic() < end:
        frame, heard, paused, clock = _frame_and_sound(b)
        seen.add(frame)
        # (the sound may run past the out point until the next animation frame sends it back)
        assert 10 <= frame <= 20 and 9.99 <= heard <= 32, (frame, heard)
        if len(seen) > 8 and frame < 14 and max(seen) >= 18:
            break
    assert max(seen) >= 18 and min(seen) <= 13  # it wrapped round to the in point
    assert b.evaluate("sakugaReview.state.soundFrom") == 10
    # speed 0.5x plays the sound at half rate; J plays backwards without sound
    b.key("s", "KeyS", 83)
    assert b.evaluate("[sakugaReview.state.speed, sakugaAudio.playbackRate]") == [0.5, 0.5]
    b.key("j", "KeyJ", 74)
    b.wait_for("sakugaAudio.paused")
    f1 = b.evaluate("sakugaReview.state.frame")
    b.wait_for(f"sakugaReview.state.frame !== {f1}")
    assert b.evaluate("document.body.dataset.playing") == "backward"
    b.key("k", "KeyK", 75)
    b.key("s", "KeyS", 83)
    b.key("x", "KeyX", 88)
    assert b.evaluate("sakugaReview.range()") == [0, n - 1]
    # scrubbing plays the frame's sound, then stops
    b.evaluate("(() => { const s = document.getElementById('scrub'); s.value = 50; "
               "s.dispatchEvent(new Event('input', {bubbles: true})); })()")
    assert abs(b.evaluate("sakugaAudio.currentTime") * 24 - 50) < 1
    b.wait_for("sakugaAudio.paused")
    assert b.evaluate("sakugaAudio.currentTime") * 24 < 54
    # m turns the sound off: playing keeps it quiet
    b.key("m", "KeyM", 77)
    b.key(" ", "Space", 32)
    b.wait_for("sakugaReview.state.frame > 53")
    assert b.evaluate("sakugaAudio.paused") is True
    b.key(" ", "Space", 32)
    assert b.console_errors() == []


def test_player_burn_in_onion_help_and_errors_in_chromium(browser, wave, page):
    from sakuga_render.review.movie import timecode

    shot, rig, motion, plan, smooth = wave
    folder, _ = page
    b = browser
    _open(b, (folder / "index.html").as_uri())
    assert b.evaluate("document.getElementById('sound-label').hidden") is True  # no dialogue
    f = 22
    # burn-in: frame number and timecode bottom left, the drawing and exposure bottom right
    plain, burnt = _press_and_look(b, f, "b", "KeyB", 66)
    h, w = plain.shape[:2]
    changed = np.abs(burnt - plain).max(axis=2) > 30
    assert changed[h - h // 6:, : w // 3].mean() > 0.05 and changed[h - h // 6:, -w // 3:].mean() > 0.05
    assert changed[: h - h // 5].mean() == 0  # nothing above the burn-in line
    assert b.evaluate(f"sakugaReview.timecode({24 * 61 + 5})") == timecode(24 * 61 + 5) == \
        "00:01:01:05"
    b.key("b", "KeyB", 66)
    # onion skin of 2 drawings before and after shows more ghosts than of 1
    b.key("n", "KeyN", 78)
    _settle(b)
    one = _canvas_png(b, "sakuga")
    b.evaluate("(() => { const s = document.getElementById('onion-n'); s.value = '2'; "
               "s.dispatchEvent(new Event('change')); })()")
    _settle(b)
    two = _canvas_png(b, "sakuga")
    assert np.abs(one - plain).mean() > 0.3 and np.abs(two - one).mean() > 0.1
    starts = [g for g in range(plan.n_frames) if plan.time_map.starts[g]]
    current = max(g for g in starts if g <= f)
    before = [g for g in starts if g < current]
    after = [g for g in starts if g > f]
    assert b.evaluate(f"sakugaReview.onionFrames(sakugaReview.data().sakuga, {f})") == \
        [[-1, before[-1]], [-2, before[-2]], [1, after[0]], [2, after[1]]]
    b.key("n", "KeyN", 78)
    # the keys' help opens with ? and closes with Escape
    assert b.evaluate("document.getElementById('help').hidden") is True
    b.key("?", "Slash", 191)
    assert b.evaluate("document.getElementById('help').hidden") is False
    assert "loop in: this frame" in b.evaluate("document.getElementById('help-body').textContent")
    b.key("Escape", "Escape", 27)
    assert b.evaluate("document.getElementById('help').hidden") is True
    # , and . step frames as the arrows do; full screen shows the viewer alone
    b.key(".", "Period", 190)
    assert b.evaluate("sakugaReview.state.frame") == f + 1
    b.key(",", "Comma", 188)
    assert b.evaluate("sakugaReview.state.frame") == f
    b.key("f", "KeyF", 70)
    b.wait_for("document.fullscreenElement && document.fullscreenElement.id === 'viewer'")
    b.key("f", "KeyF", 70)
    b.wait_for("!document.fullscreenElement")
    # an error in the page is shown in the page, not only in the console
    assert b.evaluate("document.getElementById('errors').hidden") is True
    b.evaluate("setTimeout(() => { throw new Error('boom'); }, 0)")
    b.wait_for("!document.getElementById('errors').hidden")
    assert "page error" in b.evaluate("document.getElementById('errors').textContent")
    assert "boom" in b.evaluate("document.getElementById('errors').textContent")


def test_served_page_compares_two_timings_frame_for_frame(browser, wave, tmp_path):
    shot, rig, motion, plan, smooth = wave
    proc, url = _serve(SHOT, tmp_path / "page")
    try:
        b = browser
        _open(b, url)
        b.wait_for("!document.getElementById('ab-controls').hidden")
        assert b.evaluate("document.getElementById('ab').disabled") is True  # nothing kept yet
        b.evaluate("document.getElementById('keep-take').click()")  # B: the shot's koma 3
        _type(b, "live-koma", "2")
        b.wait_for("document.body.dataset.complete === '1'")
        b.evaluate("document.activeElement.blur()")  # keys go to the player, not the field
        b.key("a", "KeyA", 65)
        assert b.evaluate("document.body.dataset.ab") == "1"
        size = panel_size(rig, SCALE)
        want = build_plan(shot.name, rig, motion, apply_overrides(shot.settings, koma=2))
        f = next(g for g in range(30, plan.n_frames)
                 if _expected_name(rig, plan, g, size) != _expected_name(rig, want, g, size))
        b.evaluate(f"sakugaReview.seek({f})")
        _settle(b)
        # left: B, the kept koma 3 drawing of this frame (its file); right: A, the live koma 2
        assert b.evaluate("document.getElementById('smooth').dataset.image") == \
            _expected_name(rig, plan, f, size)
        assert b.evaluate("document.querySelector('#fig-smooth figcaption').textContent") \
            .startswith("B: koma 3")
        assert b.evaluate("document.querySelector('#fig-sakuga figcaption').textContent") \
            .startswith("A: live koma 2")
        left = _canvas_png(b, "smooth")
        on_disk = np.asarray(Image.open(tmp_path / "page" / _expected_name(rig, plan, f, size))
                             .convert("RGB"))
        assert np.abs(left - on_disk).mean() < 1.0
        right = _canvas_png(b, "sakuga")
        rendered = FrameRenderer(rig, want, size).rgb(f).astype(np.int16)
        assert np.abs(right - rendered).mean() < 1.5
        # frame-locked: stepping moves both; toggled on one view, t switches between B and A
        b.key("ArrowRight", "ArrowRight", 39)
        assert b.evaluate("document.getElementById('smooth').dataset.frame") == str(f + 1)
        assert b.evaluate("document.getElementById('sakuga').dataset.frame") == str(f + 1)
        b.evaluate("sakugaReview.setMode('toggle')")
        b.key("t", "KeyT", 84)
        assert b.evaluate("document.getElementById('single-caption').textContent").startswith("B:")
        assert b.evaluate("document.getElementById('single').dataset.image") == \
            _expected_name(rig, plan, f + 1, size)
        b.key("t", "KeyT", 84)
        assert b.evaluate("document.getElementById('single-caption').textContent") \
            .startswith("A: live")
        b.key("a", "KeyA", 65)  # A/B off: smooth | sakuga again
        b.evaluate("sakugaReview.setMode('side')")
        assert b.evaluate("document.getElementById('smooth').dataset.image") == \
            _expected_name(rig, smooth, f + 1, size)
        assert b.console_errors() == []
    finally:
        proc.terminate()  # the server this test started, by its own handle
        proc.communicate(timeout=30)
