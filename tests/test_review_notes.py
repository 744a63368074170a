"""Review notes (`sakuga_render.review.notes`): the file beside the shot, the ``notes`` command,
the CSV's note column, and the notes in the review page, static and served, in Chromium."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

import pytest

from sakuga_render import api
from sakuga_render.cli import main
from sakuga_render.errors import SakugaError
from sakuga_render.limits import MAX_NOTE_CHARS, MAX_NOTES
from sakuga_render.review.notes import (Note, note_column, notes_text, parse_notes,
                                        read_notes)
from sakuga_render.review.timesheet import read_xdts

sys.path.insert(0, str(Path(__file__).parent))
from test_review_decision import shot_copy  # noqa: E402
from test_review_page import SCALE, _data, _open, _serve, _type, browser  # noqa: E402,F401

N = 101  # frames of the sample shot


def _notes_file(folder: Path, notes: list, **top) -> Path:
    doc = {"schema": "sakuga_render.notes", "version": 1, "shot": "wave", "notes": notes, **top}
    path = folder / "wave.notes.json"
    path.write_text(json.dumps(doc))
    return path


def test_notes_path_is_beside_the_shot(tmp_path):
    shot = api.open_shot(shot_copy(tmp_path))
    assert api.notes_file(shot) == tmp_path / "wave.notes.json"
    assert api.read_notes(shot) == []  # no file: no notes


def test_notes_file_round_trip_in_frame_order(tmp_path):
    path = _notes_file(tmp_path, [{"frames": [40, 44], "text": "later"},
                                  {"frames": [3, 3], "text": " the blink \u307e\u3070\u305f\u304d "},
                                  {"frames": [3, 9], "text": "x"}])
    notes = read_notes(path, "wave", N)
    assert notes == [Note(3, 3, "the blink \u307e\u3070\u305f\u304d"), Note(3, 9, "x"),
                     Note(40, 44, "later")]
    path.write_text(notes_text("wave", notes))
    assert read_notes(path, "wave", N) == notes
    assert "\u307e\u3070" in path.read_text(encoding="utf-8")  # written as UTF-8, not \\u escapes


@pytest.mark.parametrize("notes, top, words", [
    ([{"frames": [3, 200], "text": "x"}], {}, "notes[0]: frames [3, 200] are outside the shot "
     "(frames 0-100)"),
    ([{"frames": [9, 3], "text": "x"}], {}, "notes[0]: frames [9, 3] end before they start"),
    ([{"frames": [-1, 3], "text": "x"}], {}, "outside the shot"),
    ([{"frames": [3], "text": "x"}], {}, "notes[0]: frames [3]: expected [FIRST, LAST]"),
    ([{"frames": [3.5, 4], "text": "x"}], {}, "expected [FIRST, LAST]"),
    ([{"frames": [true, 4], "text": "x"} for true in (True,)], {}, "expected [FIRST, LAST]"),
    ([{"frames": [3, 4], "text": "  "}], {}, "notes[0]: text '  ': expected the note's text"),
    ([{"frames": [3, 4], "text": 5}], {}, "expected the note's text"),
    ([{"frames": [3, 4], "text": "x" * (MAX_NOTE_CHARS + 1)}], {},
     f"over the limit of {MAX_NOTE_CHARS}"),
    ([{"frames": [3, 4], "text": "x"}] * (MAX_NOTES + 1), {}, f"over the limit of {MAX_NOTES}"),
    ([{"frames": [3, 4], "text": "x", "colour": "red"}], {}, "notes[0]: unknown field 'colour'"),
    (["x"], {}, "notes[0]: expected {"),
    ("x", {}, "notes: expected a list of notes"),
    ([], {"author": "me"}, "unknown field 'author'"),
    ([], {"schema": "sakuga_render.shot"}, "schema 'sakuga_render.shot': expected "
     "'sakuga_render.notes'"),
    ([], {"version": 2}, "version 2: this sakuga_render reads version 1"),
    ([], {"shot": "talk"}, "shot 'talk': these are the notes of another shot, not 'wave'"),
])
def test_bad_notes_file_one_line_exit_2_nothing_written(tmp_path, capsys, notes, top, words):
    path = _notes_file(tmp_path, notes, **top)
    with pytest.raises(SakugaError, match="^" + str(path).replace(".", r"\.") + ": "):
        read_notes(path, "wave", N)
    shot_file = shot_copy(tmp_path)
    before = path.read_bytes()
    for argv in (["review", str(shot_file), "-o", str(tmp_path / "page"), "--scale", str(SCALE)],
                 ["timesheet", str(shot_file), "-o", str(tmp_path / "t.csv")],
                 ["notes", str(shot_file)],
                 ["notes", str(shot_file), "--add", "3", "x"]):
        capsys.readouterr()
        assert main(argv) == 2, argv
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and words in err and str(path) in err, err
        assert "Traceback" not in err
    assert not (tmp_path / "page").exists() and not (tmp_path / "t.csv").exists()
    assert path.read_bytes() == before


def test_bad_notes_json_syntax_is_one_line(tmp_path, capsys):
    (tmp_path / "wave.notes.json").write_text('{"notes": [}')
    assert main(["notes", str(shot_copy(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "wave.notes.json: invalid JSON at line 1" in err


def test_notes_command_lists_adds_and_removes(tmp_path, capsys):
    shot = shot_copy(tmp_path)
    path = tmp_path / "wave.notes.json"
    assert main(["notes", str(shot)]) == 0
    assert "no notes" in capsys.readouterr().out and not path.exists()
    assert main(["notes", str(shot), "--add", "30-47", "arm: more tame into the key"]) == 0
    assert main(["notes", str(shot), "--add", "5", "blink a frame later"]) == 0
    assert main(["notes", str(shot), "--quiet", "--add", "60-50", "x"]) == 2
    assert "end before they start" in capsys.readouterr().err
    assert read_notes(path, "wave", N) == [Note(5, 5, "blink a frame later"),
                                           Note(30, 47, "arm: more tame into the key")]
    assert main(["notes", str(shot)]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "1. 5 (0+05): blink a frame later", "2. 30-47 (1+06-1+23): arm: more tame into the key"]
    assert main(["notes", str(shot), "--remove", "3"]) == 2
    assert "has notes 1-2" in capsys.readouterr().err
    assert main(["notes", str(shot), "--remove", "1"]) == 0
    assert read_notes(path, "wave", N) == [Note(30, 47, "arm: more tame into the key")]
    assert path.read_text() == notes_text("wave", read_notes(path, "wave", N))


def test_csv_timesheet_carries_the_notes_xdts_has_no_memo(tmp_path, capsys):
    shot = shot_copy(tmp_path)
    assert main(["timesheet", str(shot), "-o", str(tmp_path / "plain.csv")]) == 0
    plain = list(csv.reader(io.StringIO((tmp_path / "plain.csv").read_text())))
    assert plain[0] == ["frame", "body", "mouth", "eyes"]  # no notes: no note column
    _notes_file(tmp_path, [{"frames": [10, 12], "text": "hold, then go"},
                           {"frames": [12, 12], "text": "a, \"quoted\"\nsecond line"}])
    capsys.readouterr()
    assert main(["timesheet", str(shot), "-o", str(tmp_path / "t.csv")]) == 0
    assert "2 notes of" in capsys.readouterr().out
    rows = list(csv.reader(io.StringIO((tmp_path / "t.csv").read_text())))
    assert rows[0] == ["frame", "body", "mouth", "eyes", "note"]
    assert [r[:-1] for r in rows] == [p + [] for p in [["frame", "body", "mouth", "eyes"]]
                                      + plain[1:]]
    memo = {int(r[0]): r[-1] for r in rows[1:] if r[-1]}
    assert memo == {10: "hold, then go", 11: "hold, then go",
                    12: "hold, then go / a, \"quoted\"\nsecond line"}
    assert main(["timesheet", str(shot), "-o", str(tmp_path / "t.xdts"), "--no-levels"]) == 0
    assert "not in it (XDTS has no memo field" in capsys.readouterr().out
    assert main(["timesheet", str(shot), "-o", str(tmp_path / "t.xdts"), "--no-levels"]) == 0
    text = (tmp_path / "t.xdts").read_text()
    assert "hold, then go" not in text
    _, _, tracks = read_xdts(text)
    assert list(tracks) == ["body", "mouth", "eyes"]


def test_note_column_joins_overlapping_notes():
    assert note_column([Note(0, 1, "a"), Note(1, 3, "b")], 3) == ["a", "a / b", "b"]
    assert parse_notes([{"frames": [2, 2], "text": "b"}, {"frames": [1, 5], "text": "a"}], 6) == \
        [Note(1, 5, "a"), Note(2, 2, "b")]


# ---------------------------------------------------------------------------
# the page, in Chromium


def _list(b) -> list[str]:
    return b.evaluate("[...document.querySelectorAll('#note-list li')].map(li => "
                      "li.querySelector('.frames').textContent + ' ' + "
                      "li.querySelector('.text').textContent)")


def _sheet_notes(b) -> dict:
    """frame -> the sheet's note cell: [text shown, title, whether the note covers it]."""
    return b.evaluate("Object.fromEntries([...document.querySelectorAll('#xsheet tbody tr')]"
                      ".map(tr => [tr.dataset.frame, tr.querySelector('td.note')])"
                      ".filter(([f, td]) => td.classList.contains('on'))"
                      ".map(([f, td]) => [f, [td.textContent, td.title]]))")


def _add(b, frames: str, text: str) -> None:
    _type(b, "note-frames", frames)
    _type(b, "note-text", text)
    b.evaluate("document.getElementById('note-add').click()")


def test_static_page_notes_add_edit_remove_and_download(browser, tmp_path):  # noqa: F811
    shot = shot_copy(tmp_path)
    path = _notes_file(tmp_path, [{"frames": [40, 44], "text": "arm late"}])
    assert main(["review", str(shot), "-o", str(tmp_path / "page"), "--scale", str(SCALE),
                 "--quiet"]) == 0
    data = _data(tmp_path / "page")
    assert data["notes"] == {"file": "wave.notes.json", "path": str(path),
                             "notes": [{"frames": [40, 44], "text": "arm late"}]}
    b = browser
    _open(b, (tmp_path / "page" / "index.html").as_uri(), natural=False)
    # read back from the file: listed, on the sheet, on the timeline strip
    assert _list(b) == ["40-44 (1+16-1+20) arm late"]
    cells = _sheet_notes(b)
    assert sorted(map(int, cells)) == [40, 41, 42, 43, 44]
    assert cells["40"] == ["arm late", "40-44: arm late"] and cells["41"][0] == ""
    strip = b.evaluate("[...document.querySelectorAll('#note-strip i')].map(m => "
                       "[parseFloat(m.style.left), parseFloat(m.style.width)])")
    assert strip == [[round(40 * 100 / N, 3), round(5 * 100 / N, 3)]]
    # click the note: the player goes to its first frame
    b.evaluate("document.querySelector('#note-list li').click()")
    assert b.evaluate("sakugaReview.state.frame") == 40
    assert b.evaluate("document.querySelector('#note-list li').classList.contains('current')")
    # add on the loop range (empty frames field), and on a typed frame
    b.evaluate("sakugaReview.seek(10); sakugaReview.setInOut('in', 10); "
               "sakugaReview.setInOut('out', 14)")
    _add(b, "", "tame into the key")
    _add(b, "3", "blink")
    assert _list(b) == ["3 (0+03) blink", "10-14 (0+10-0+14) tame into the key",
                        "40-44 (1+16-1+20) arm late"]
    # bad frames are refused in the page, nothing added
    _add(b, "90-200", "x")
    assert "outside the shot (frames 0-100)" in b.evaluate(
        "document.getElementById('notes-status').textContent")
    assert len(_list(b)) == 3
    # edit the second, remove the first
    b.evaluate("document.querySelectorAll('#note-list li')[1].querySelector('button.edit').click()")
    assert b.evaluate("document.getElementById('note-frames').value") == "10-14"
    _add(b, "10-16", "more tame into the key")
    b.evaluate("document.querySelectorAll('#note-list li')[0].querySelector('button.remove')"
               ".click()")
    assert _list(b) == ["10-16 (0+10-0+16) more tame into the key", "40-44 (1+16-1+20) arm late"]
    assert sorted(map(int, _sheet_notes(b))) == [*range(10, 17), *range(40, 45)]
    # not served: the file to download and paste is what the Python side writes and reads
    want = notes_text("wave", [Note(10, 16, "more tame into the key"), Note(40, 44, "arm late")])
    assert b.evaluate("sakugaReview.notesText()") == want
    assert b.evaluate("document.getElementById('notes-json').value") == want
    link = b.evaluate("[document.getElementById('notes-download').download, "
                      "document.getElementById('notes-download').href.slice(0, 5)]")
    assert link == ["wave.notes.json", "blob:"]
    got = b.evaluate("fetch(document.getElementById('notes-download').href).then(r => r.text())",
                     await_promise=True)
    assert got == want
    assert "not served: download wave.notes.json" in b.evaluate(
        "document.getElementById('notes-status').textContent")
    assert json.loads(path.read_text())["notes"] == [{"frames": [40, 44], "text": "arm late"}]
    assert b.console_errors() == []


def test_served_page_writes_the_notes_file_and_reads_it_back(browser, tmp_path):  # noqa: F811
    shot = shot_copy(tmp_path)
    path = tmp_path / "wave.notes.json"
    proc, url = _serve(shot, tmp_path / "page")
    try:
        b = browser
        _open(b, url, natural=False)
        b.wait_for("document.getElementById('notes-file').textContent !== ''")
        assert b.evaluate("document.getElementById('notes-file').textContent") == str(path)
        b.evaluate("sakugaReview.seek(22)")
        _add(b, "", "mouth: close a frame earlier")
        b.wait_for("document.body.dataset.notesSaved === '1'")
        assert read_notes(path, "wave", N) == [Note(22, 22, "mouth: close a frame earlier")]
        assert path.read_text() == notes_text("wave", read_notes(path, "wave", N))
        assert f"wrote 1 note into {path}" in b.evaluate(
            "document.getElementById('notes-status').textContent")
        _add(b, "5-9", "blink")
        b.wait_for("document.body.dataset.notesSaved === '2'")
        b.evaluate("document.querySelectorAll('#note-list li')[1].querySelector('button.remove')"
                   ".click()")
        b.wait_for("document.body.dataset.notesSaved === '3'")
        assert read_notes(path, "wave", N) == [Note(5, 9, "blink")]
        # the server writes this shot's notes file only, every note checked first
        post = ("fetch('/api/notes', {method: 'POST', headers: {'Content-Type': "
                "'application/json'}, body: JSON.stringify(%s)}).then(r => r.json().then(d => "
                "[r.status, d.error]))")
        before = path.read_bytes()
        for body, words in (
                ({"shot": "talk", "notes": []}, "keeps the notes of the shot 'wave' only"),
                ({"shot": "wave", "notes": [{"frames": [0, 500], "text": "x"}]},
                 "notes[0]: frames [0, 500] are outside the shot"),
                ({"shot": "wave", "notes": [], "file": "/tmp/x.json"}, "unknown field 'file'")):
            status, error = b.evaluate(post % json.dumps(body), await_promise=True)
            assert status == 400 and words in error, error
        assert path.read_bytes() == before
        # a re-plan keeps the notes; the page made again reads them back
        _type(b, "live-koma", "2")
        b.wait_for("sakugaReview.state.version >= 1")
        assert _list(b) == ["5-9 (0+05-0+09) blink"]
        b.navigate(url)
        b.wait_for("document.body.dataset.ready === '1'")
        assert _list(b) == ["5-9 (0+05-0+09) blink"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["page", "wave.notes.json",
                                                              "wave.shot.json"]
        errors = [e for e in b.console_errors() if "400 (Bad Request)" not in e]
        assert errors == []
    finally:
        proc.terminate()  # the server this test started, by its own handle
        proc.communicate(timeout=30)
