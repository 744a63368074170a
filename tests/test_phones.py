"""The mouth from the vowels heard in the dialogue (issue 27, item 3: offline phone recognition).

Real speech: tests/speech/look_en.wav (espeak-ng saying "Hey! Look over there.", see
tests/test_vowels.py) and rigs/hana/look.wav (the sample's line "ほら、あっちを見て！").
"""

from __future__ import annotations

import json
import sys

import pytest

from mouthkit import check_minimum_hold
from rigkit import ROOT, cli, mini_character
from sakuga_render import audio
from sakuga_render.api import open_shot
from sakuga_render.errors import SakugaError
from sakuga_render.face.mouth import heard_holds
from sakuga_render.face.phones import Phone, heard_sounds, recognise_phones
from sakuga_render.face.vowels import VOWEL_SHAPES

SPEECH = ROOT / "tests" / "speech" / "look_en.wav"
LOOK_WAV = ROOT / "rigs" / "hana" / "look.wav"


def test_each_frame_hears_the_vowel_under_it():
    ph = [Phone("SIL", 0.0, 0.1), Phone("B", 0.1, 0.15), Phone("OY", 0.15, 0.35),
          Phone("S", 0.35, 0.4), Phone("SIL", 0.4, 0.5), Phone("T", 0.5, 0.6),
          Phone("IY", 0.6, 0.7), Phone("K", 0.7, 0.75), Phone("AA", 0.75, 0.85),
          Phone("SIL", 0.85, 1.0)]
    got = [x and x[1] for x in heard_sounds(ph, 24, offset=0)]
    # 0.1-0.15 the lips close (b); the diphthong's halves; s before a silence keeps the o i's
    # last half; t after a silence is shaped for its i; k between i and a for the a that
    # follows; silence hears nothing
    assert got == [None, None, "n", "n", "o", "o", "i", "i", "i", "i", None, None,
                   "i", "i", "i", "i", "i", "a", "a", "a", None, None, None, None]
    assert heard_sounds(ph, 24, offset=0)[12] == ("IY", "i")
    # the offset: mouth frame m hears sound frame m + offset
    assert heard_sounds(ph, 20, offset=2) == heard_sounds(ph, 22, offset=0)[2:]


def test_a_hold_says_what_its_middle_hears():
    heard = [None] * 3 + list("aaaooo") + [None] + ["i"] * 3 + [None] * 5
    holds, shapes, said = heard_holds(len(heard), [(2, 13)], heard, 3)
    speech = [(h.first, h.last, v) for h, v in zip(holds, said) if h.kind == "speech"]
    for first, last, v in speech:
        a, b = max(first, 2), min(last, 13)
        middle = (a + b + 1) // 2  # the middle of its speech frames, a half rounded up
        seen = [x for x in heard[a:b + 1] if x is not None]
        most = max(seen, key=lambda x: (seen.count(x), -seen.index(x))) if seen else "a"
        assert v == (heard[middle] or most)  # nothing on the hold: the range's most heard, a
    # a hold that hears nothing in a range that does: the range's most heard
    lone = [None] * 3 + ["o"] + [None] * 16
    lone_holds, _, lone_said = heard_holds(20, [(2, 10)], lone, 3)
    assert [v for h, v in zip(lone_holds, lone_said) if h.kind == "speech"] == ["o", "o", "o"]
    # nothing heard in a range at all: closed
    silent_holds, _, silent = heard_holds(20, [(2, 9)], [None] * 20, 3)
    assert {v for h, v in zip(silent_holds, silent) if h.kind == "speech"} == {"n"}
    assert {"a", "o", "i"} <= set(said)
    assert all(s is VOWEL_SHAPES[v] for s, v in zip(shapes, said) if v is not None)


def test_recognition_is_deterministic_and_hears_the_english_line():
    wav = audio.read_wav(SPEECH)
    phones = recognise_phones(wav)
    assert phones == recognise_phones(wav)
    names = [p.name for p in phones]
    # espeak-ng's "Hey! Look over there.": the h and the e-i of "hey", the o and the r-coloured
    # vowels of "over there" (measured: HH EY | L | T OW W ER M AE ER)
    assert names[:3] == ["SIL", "HH", "EY"] and "OW" in names and names.count("ER") >= 2
    assert all(a.end <= b.start + 1e-9 for a, b in zip(phones, phones[1:]))


def phone_shot(tmp_path, wav=SPEECH, **mouth):
    rig, motion, shot = mini_character(tmp_path, n_frames=72)
    doc = json.loads(shot.read_text())
    doc["sakuga"]["mouth"] = {"audio": str(wav), "phones": True, **mouth}
    shot.write_text(json.dumps(doc))
    return shot


def test_the_mouth_says_the_vowels_it_hears(tmp_path, capsys):
    shot = phone_shot(tmp_path)
    plan = open_shot(shot).plan
    mouth = next(c for c in plan.channels if c.role == "mouth")
    said = [s for s in plan.mouth.sounds if s is not None]
    assert said and said[0] == "e" and "o" in said  # "Hey" first, the o of "over"
    for f, s in enumerate(plan.mouth.sounds):
        if s is not None:
            assert mouth.shapes[f] is VOWEL_SHAPES[s]
    check_minimum_hold(list(mouth.shapes), 3)
    # the syllables are the heard phones, each inside the sound the analysis found
    assert plan.mouth.syllables[0].text in ("HH", "EY") and plan.mouth.syllables[0].sound == "e"
    code, out, err = cli(["plan", shot, "-o", tmp_path / "p.json"], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["settings"]["mouth"]["phones"] is True
    assert [y[:2] for y in doc["summary"]["line"]["syllables"]] == \
        [[y.text, y.sound] for y in plan.mouth.syllables]


def test_the_japanese_sample_line_comes_out_near_its_vowels(tmp_path):
    doc = json.loads((ROOT / "rigs" / "hana" / "look.shot.json").read_text(encoding="utf-8"))
    for field in ("rig", "motion"):
        doc[field] = str(ROOT / "rigs" / "hana" / doc[field])
    doc["sakuga"]["mouth"] = {"audio": str(LOOK_WAV), "phones": True}
    shot = tmp_path / "look.shot.json"
    shot.write_text(json.dumps(doc), encoding="utf-8")
    plan = open_shot(shot).plan
    heard = [y.sound for y in plan.mouth.syllables]
    # "ほら、あっちを見て" is o a | a n i o | i e; English phones hear (measured) o a | a | i i o
    # | i | u: the a/o openings and the i's in their order
    def once(xs):
        return [x for i, x in enumerate(xs) if i == 0 or xs[i - 1] != x]
    assert once(heard)[:5] == ["o", "a", "i", "o", "i"]
    mouth = next(c for c in plan.channels if c.role == "mouth")
    check_minimum_hold(list(mouth.shapes), 3)


@pytest.mark.parametrize("mouth, message", [
    ({"phones": True}, "sakuga.mouth.phones is true but the mouth has no audio"),
    ({"phones": True, "audio": "x.wav", "line": "hey"}, "has both a line and phones"),
    ({"phones": 1}, "sakuga.mouth.phones"),
])
def test_bad_phones_settings_are_one_line(tmp_path, mouth, message):
    rig, motion, shot = mini_character(tmp_path)
    (tmp_path / "x.wav").write_bytes(SPEECH.read_bytes())
    doc = json.loads(shot.read_text())
    doc["sakuga"]["mouth"] = mouth
    shot.write_text(json.dumps(doc))
    with pytest.raises(SakugaError) as err:
        open_shot(shot)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_missing_recogniser_names_what_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pocketsphinx", None)
    shot = phone_shot(tmp_path)
    out = tmp_path / "out.json"
    code, _, err = cli(["plan", shot, "-o", out], capsys)
    assert code == 2 and not out.exists()
    assert err.strip().splitlines() == [
        f"sakuga-render: error: {shot}: sakuga.mouth.phones: vowels from the audio need "
        "pocketsphinx, which is not installed: pip install 'sakuga_render[phones]' (or pip "
        "install pocketsphinx)"]
