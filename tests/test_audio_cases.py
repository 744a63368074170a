"""The audio mouth against noise, clicks, pops, pauses and clip lengths (issue 15).

The cases and figures come from ``bench/audio_cases.py`` (generated numpy dialogue with
known syllable times); these tests assert the goals: sync within one frame, no frame open
in silence at 15 dB SNR or better, no shape shown for less than the koma.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from sakuga_render.audio import FPS, Wav, frame_envelope, sustained
from sakuga_render.face.mouth import mouth_from_audio
from sakuga_render.shapes import Shape

from rigkit import ROOT
_spec = importlib.util.spec_from_file_location("audio_cases", ROOT / "bench" / "audio_cases.py")
audio_cases = importlib.util.module_from_spec(_spec)
sys.modules["audio_cases"] = audio_cases  # its dataclasses look their module up
_spec.loader.exec_module(audio_cases)

CASES = {c.name: c for c in audio_cases.cases()}
C, M, O = Shape.CLOSED, Shape.MID, Shape.OPEN


def mouth(case, **kw):
    wav = Wav(Path("case.wav"), case.rate, 1, 16, "pcm", np.asarray(case.samples, float))
    return mouth_from_audio(wav, case.n_frames, **kw)


@pytest.mark.parametrize("name", [n for n in CASES if "10 dB" not in n])
def test_goals_hold_on_every_case(name):
    r = audio_cases.measure(CASES[name])
    assert r["lone"] == 0, r
    if name != "one-frame shot":
        assert r["missed"] == 0, r
        assert abs(r["onset"]) <= 1, r  # onsets within one frame
    if "60 s" not in name:
        assert abs(r["offset"]) <= 1, r  # phrase ends within one frame
    assert r["open_in_silence"] == 0, r
    if not name.startswith("pause"):
        assert r["speech_open_mid"] >= 0.85 or name.endswith("shot"), r


def test_the_long_clip_keeps_sync():
    r = audio_cases.measure(CASES["60 s, 20 dB"])
    assert r["within_1"] >= 0.95 and abs(r["offset"]) <= 2 and abs(r["onset"]) <= 1, r


def test_ten_db_noise_does_not_flap_in_silence():
    r = audio_cases.measure(CASES["bursts + noise 10 dB"])
    assert r["open_in_silence"] == 0 and r["mid_in_silence"] == 0 and r["lone"] == 0, r
    assert r["within_1"] >= 0.8 and r["speech_open_mid"] >= 0.8, r


@pytest.mark.parametrize("snr", [30, 20, 15, 10])
def test_noise_floor_and_speech_level_are_reported(snr):
    case = CASES[f"bursts + noise {snr} dB"]
    a = mouth(case).summary()
    # white noise snr dB under speech whose level sits a few dB above its RMS
    assert a["speech_level_dbfs"] - a["floor_dbfs"] == pytest.approx(snr, abs=3.5)
    th = a["thresholds_dbfs"]
    assert a["floor_dbfs"] < th["speech_off"] < th["speech_on"] < a["speech_level_dbfs"]
    assert th["mid"] < th["open"] < a["speech_level_dbfs"]
    clean = mouth(CASES["bursts"]).summary()
    assert clean["floor_dbfs"] is None and clean["thresholds_dbfs"]["speech_on"] == \
        pytest.approx(clean["speech_level_dbfs"] + 20 * np.log10(0.25), abs=0.01)


def test_noise_alone_keeps_the_mouth_closed():
    noise = np.random.default_rng(3).standard_normal(16000 * 3) * 0.05
    m = mouth(audio_cases.Case("noise", noise, 16000, 72, ()))
    assert set(m.shapes) == {C} and m.summary()["silent"]


def test_a_click_straddling_two_windows_is_not_speech():
    x = np.zeros(16000 * 2)
    for frame in (10, 20, 30):  # 4 ms clicks centred on window boundaries
        b = int(round((frame + 0.5) * 16000 / FPS))
        x[b - 32:b + 32] = 0.9
    env = frame_envelope(x, 16000, np.arange(48))
    assert env[10] > 0.1 and env[11] > 0.1  # both windows hear it
    assert sustained(x, 16000, np.arange(48)).max() == 0.0
    m = mouth(audio_cases.Case("clicks", x, 16000, 48, ()))
    assert set(m.shapes) == {C}
    # the same clicks over speech change nothing
    speech = audio_cases.voice(16000, 2.0, [(0.2, 0.35, 0.6), (1.4, 1.8, 0.8)])
    a = mouth(audio_cases.Case("s", speech, 16000, 48, ()))
    b = mouth(audio_cases.Case("s+c", speech + x, 16000, 48, ()))
    assert a.shapes == b.shapes


def test_a_pop_cannot_silence_quiet_speech():
    quiet = audio_cases.voice(16000, 3.0, [(0.3, 0.8, 0.03), (1.2, 1.9, 0.03)])
    popped = quiet.copy()
    popped[int(1.5 * 16000):int(1.5 * 16000) + 64] = 0.6  # 26 dB above the speech
    a, b = mouth(audio_cases.Case("q", quiet, 16000, 72, ())), \
        mouth(audio_cases.Case("p", popped, 16000, 72, ()))
    assert b.level == pytest.approx(a.level, rel=0.01)
    assert b.shapes == a.shapes and O in b.shapes


@pytest.mark.parametrize("gap", range(1, 11))
def test_pauses_follow_the_rule(gap):
    """< 3 frames: the shape holds; 3-8: the mouth rests (never open); >= 9: closed."""
    m = mouth(CASES[f"pause of {gap} frame{'s' if gap > 1 else ''}"], offset=0)
    if len(m.ranges) == 1:  # a dip too short to leave the hysteresis: one range
        assert gap <= 2 and C not in m.shapes[m.ranges[0][0]:m.ranges[0][1] - 1]
        return
    (_, e0), (s1, _) = m.ranges[0], m.ranges[-1]
    pause = m.shapes[e0 + 1:s1]
    if s1 - e0 - 1 < 3:
        assert len(set(m.shapes[e0:s1])) == 1  # held, no flap over the silence
    elif s1 - e0 - 1 < 9:
        assert O not in pause[1:]
        assert any(h.kind == "pause" for h in m.holds) or len(set(m.shapes[e0:s1])) == 1
    else:
        assert set(pause[2:]) == {C}
    audio_cases_lone = audio_cases._lone(list(m.shapes), 3)
    assert audio_cases_lone == 0


def test_body_phase_on_noisy_speech():
    case = CASES["bursts + noise 20 dB"]
    starts = list(range(1, case.n_frames, 3))  # the body on 3s, off the speech's grid
    r = audio_cases.measure(case, body_starts=starts)
    assert r["lone"] == 0 and r["open_in_silence"] == 0 and abs(r["onset"]) <= 1, r
    m = mouth(case, body_starts=starts)
    changes = [i for i in range(1, case.n_frames) if m.shapes[i] != m.shapes[i - 1]]
    assert changes and all(i in starts for i in changes)


def test_very_short_clips_and_shots():
    one = audio_cases.voice(16000, 0.2, [(0.0, 0.2, 0.8)])
    m = mouth(audio_cases.Case("short", one, 16000, 5, ()), offset=0)
    assert m.shapes[0] is not C and len(m.shapes) == 5  # all speech: no floor to find
    assert m.floor == 0.0
    m = mouth(audio_cases.Case("long shot", one, 16000, 48, ()), offset=0)
    assert m.shapes[0] is not C and set(m.shapes[7:]) == {C}  # closes on the grid
    m = mouth(audio_cases.Case("frame", one, 16000, 1, ()), offset=0)
    assert len(m.shapes) == 1
