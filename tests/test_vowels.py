"""The mouth from the vowels of a line (issue 27, item 3), and the shout.

Real speech: tests/speech/look_en.wav is espeak-ng 1.51 saying "Hey! Look over there."
(``espeak-ng -v en-us -s 140 -w raw.wav "Hey! Look over there."`` then ``sox raw.wav -D
-r 8000 -b 16 -c 1 look_en.wav``); rigs/hana/look.wav likewise (see rigs/hana/look.shot.json).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mouthkit import check_minimum_hold, runs
from rigkit import ROOT, cli, mini_character
from sakuga_render import audio
from sakuga_render.api import open_shot
from sakuga_render.errors import SakugaError
from sakuga_render.face.mouth import (SHOUT_FRAMES, mouth_from_audio, shout_runs, spread_sounds,
                                      syllable_times, vowel_holds)
from sakuga_render.face.vowels import VOWEL_SHAPES, kana_vowels, syllables_of, vowels_of
from sakuga_render.shapes import Shape

SPEECH = ROOT / "tests" / "speech" / "look_en.wav"
C, M, O = Shape.CLOSED, Shape.MID, Shape.OPEN


def test_japanese_vowels_from_kana_and_kanji():
    assert "".join(vowels_of("こんにちは")) == "onii" + "a"
    assert "".join(vowels_of("今日はいい天気")) == "onii" + "a" + "iieni"
    assert "".join(vowels_of("キャー！")) == "a-|"
    assert "".join(kana_vowels("あっち")) == "ani"  # っ closes the mouth for a moment
    # the text of each sound: the kana of the reading (a kanji read), a small kana joined
    assert syllables_of("見て、ちょっと") == [("み", "i"), ("て", "e"), ("、", "|"), ("ちょ", "o"),
                                          ("っ", "n"), ("と", "o")]


def test_english_vowels_from_the_cmu_dictionary():
    assert vowels_of("Hey! Look over there.") == ["e", "i", "|", "u", "o", "e", "e", "|"]
    assert vowels_of("my boy") == ["n", "a", "i", "n", "o", "i"]  # lips close on m and b


def test_the_three_shape_convention():
    assert {v: s for v, s in VOWEL_SHAPES.items()} == {"a": O, "o": O, "i": M, "e": M,
                                                       "u": C, "n": C}


def test_vowels_follow_the_line_and_a_held_vowel_holds():
    holds, shapes, said = vowel_holds(30, [(2, 25)], list("ao-iu"), 3)
    speech = [(h.first, h.last, s, v) for h, s, v in zip(holds, shapes, said) if h.kind == "speech"]
    # the sounds in order, each on its share of the range; "o-" is one long o: held, not flapped
    assert [v for *_, v in speech] == ["a", "a", "o", "o", "o", "i", "u", "u"][:len(speech)]
    track = [C] * 30
    for h, s in zip(holds, shapes):
        track[h.first:h.last + 1] = [s] * (h.last - h.first + 1)
    assert [s for _, _, s in runs(track)] == [C, O, M, C]
    check_minimum_hold(track, 3)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.sampled_from(list("aiueon-|")), min_size=1, max_size=30),
       st.lists(st.tuples(st.integers(0, 20), st.integers(1, 30)), min_size=1, max_size=4),
       st.integers(1, 4), st.booleans())
def test_vowel_holds_keep_the_koma_and_the_body_phase(sounds, gaps_lengths, koma, body):
    assume(any(x in "aiueo" for x in sounds))  # vowels_of refuses a line without a vowel
    ranges, t = [], 1
    for gap, length in gaps_lengths:
        ranges.append((t + gap, t + gap + length - 1))
        t += gap + length
    n = t + 4
    body_starts = list(range(0, n, 3)) if body else None
    holds, shapes, said = vowel_holds(n, ranges, sounds, koma, body_starts=body_starts)
    track = [C] * n
    for h, s in zip(holds, shapes):
        track[h.first:h.last + 1] = [s] * (h.last - h.first + 1)
    check_minimum_hold(track, koma)
    # every speech hold shows the shape of the sound it says
    for h, s, v in zip(holds, shapes, said):
        if h.kind == "speech":
            assert v in VOWEL_SHAPES and s is VOWEL_SHAPES[v]
    # the sounds keep the line's order (a sound held over several holds counts once)
    def once(xs):
        return [x for i, x in enumerate(xs) if i == 0 or xs[i - 1] != x]

    flat = once([x for p in spread_sounds(sounds, ranges) for x in p])
    it = iter(flat)
    assert all(any(v == x for x in it)
               for v in once([v for h, v in zip(holds, said) if h.kind == "speech"]))
    # where each sound is said: every spread sound in order, each in its range, the ranges'
    # frames covered once in order, and a speech hold says the sound of its middle frame
    timed = syllable_times([(str(k), x) for k, x in enumerate(sounds)], ranges)
    assert [y.sound for y in timed] == [x for p in spread_sounds(sounds, ranges) for x in p]
    assert all(any(a <= y.first <= y.last <= b for a, b in ranges) for y in timed)
    covered = [f for y in timed for f in range(y.first, y.last + 1)]
    assert sorted(set(covered)) == [f for a, b in ranges for f in range(a, b + 1)]
    assert all(x <= y for x, y in zip(covered, covered[1:]))
    for h, v in zip(holds, said):
        if h.kind == "speech":
            a, b = ranges[h.range_index]
            lo, hi = max(h.first, a), min(h.last, b)
            middle = (lo + hi) / 2 if hi >= lo else (h.first + h.last) / 2
            near = {min(max(f, a), b) for f in (int(np.floor(middle)), int(np.ceil(middle)))}
            assert v in {y.sound for y in timed if any(y.first <= f <= y.last for f in near)}


def speaking_shot(tmp_path, line, wav=SPEECH, **mouth):
    rig, motion, shot = mini_character(tmp_path, n_frames=72)
    doc = json.loads(shot.read_text())
    doc["sakuga"]["mouth"] = {"audio": str(wav), "line": line, **mouth}
    shot.write_text(json.dumps(doc))
    return shot


def test_real_speech_the_mouth_says_the_vowels_of_its_line(tmp_path):
    opened = open_shot(speaking_shot(tmp_path, "Hey! Look over there."))
    plan = opened.plan
    mouth = next(c for c in plan.channels if c.role == "mouth")
    sounds = plan.mouth.sounds
    ranges = plan.mouth.audio.ranges
    speech = np.zeros(plan.n_frames, dtype=bool)
    for a, b in ranges:
        speech[a:b + 1] = True
    for f in range(plan.n_frames):
        if sounds[f] is not None:
            assert mouth.shapes[f] is VOWEL_SHAPES[sounds[f]]
    # the mouth opens only where the voice is (a hold may run a little past a range's end)
    opened_frames = np.array([s is not C for s in mouth.shapes])
    assert not (opened_frames & ~np.convolve(speech, np.ones(7), "same").astype(bool)).any()
    # "Hey!" is its own phrase: the first range says e, i; the o of "over" opens the mouth
    said = [s for s in sounds if s is not None]
    assert said[0] == "e" and "o" in said and said.index("o") > said.index("u")
    check_minimum_hold(list(mouth.shapes), 3)
    doc = json.loads(plan.to_json())
    assert doc["frames"][ranges[0][0] + 1][mouth.target.label]["vowel"] == "e"
    assert doc["summary"]["line"]["sounds"] == "ei|uoee|"
    # each sound with the word that says it and the frames it is said on
    words = [(y[0], y[1]) for y in doc["summary"]["line"]["syllables"]]
    assert words == [("Hey", "e"), ("Hey", "i"), ("Look", "u"), ("over", "o"), ("over", "e"),
                     ("there", "e")]
    for _, _, first, last in doc["summary"]["line"]["syllables"]:
        assert any(a <= first <= last <= b for a, b in ranges)
    header = plan.to_csv().splitlines()[0].split(",")
    assert f"{mouth.target.label}:vowel" in header


def test_a_shout_holds_the_open_mouth():
    rate = 16000
    t = np.arange(int(rate * 3.0)) / rate
    tone = sum(np.sin(2 * np.pi * k * 200 * t + k) / k for k in range(1, 5)) / 1.6
    x = np.zeros_like(t)
    x[(t >= 0.5) & (t < 0.7)] = 0.3 * tone[(t >= 0.5) & (t < 0.7)]  # a word
    x[(t >= 1.0) & (t < 2.2)] = 0.9 * tone[(t >= 1.0) & (t < 2.2)]  # "aaaah!": loud and long
    wav = audio.Wav(Path("mem.wav"), rate, 1, 16, "pcm", x)
    m = mouth_from_audio(wav, 72, koma=3, offset=0)
    (shout,) = shout_runs(m)
    assert shout[1] - shout[0] + 1 >= SHOUT_FRAMES
    inside = [h for h in m.holds if shout[0] <= h.first and h.last <= shout[1] + 1]
    assert len(inside) >= 5 and {h.shape for h in inside} == {O}


def test_a_word_the_dictionary_lacks_is_one_line(tmp_path, capsys):
    shot = speaking_shot(tmp_path, "Look at the zorbleflux!")
    out = tmp_path / "out"
    code, _, stderr = cli(["plan", shot, "-o", out], capsys)
    assert code == 2
    err = stderr.strip().splitlines()
    assert len(err) == 1 and "sakuga.mouth.line: the word 'zorbleflux' is not in the CMU" in err[0]
    assert not out.exists()


def test_a_language_that_is_not_supported_is_one_line(tmp_path):
    shot = speaking_shot(tmp_path, "Regarde!", language="fr")
    with pytest.raises(SakugaError) as err:
        open_shot(shot)
    assert "sakuga.mouth.language is 'fr'" in str(err.value) and "ja" in str(err.value)


def test_a_line_without_a_vowel_is_one_line(tmp_path):
    shot = speaking_shot(tmp_path, "!?")
    with pytest.raises(SakugaError) as err:
        open_shot(shot)
    assert "sakuga.mouth.line: the line '!?' has no vowel to say" in str(err.value)


def test_a_missing_library_names_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pykakasi", None)
    shot = speaking_shot(tmp_path, "ねえ、見て")
    with pytest.raises(SakugaError) as err:
        open_shot(shot)
    assert str(err.value).endswith("sakuga.mouth.line: reading Japanese text needs pykakasi, "
                                   "which is not installed: pip install 'sakuga_render[vowels]' "
                                   "(or pip install pykakasi)")
