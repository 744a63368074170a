"""The audio analysis's small rules, each against values worked out by hand or an independent
table: the names of refused WAV formats (Microsoft's mmreg.h), the threshold checks, the
normalisation from the noise floor to the speech level, the summary's wording and rounding."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sakuga_render.audio import AudioError, AudioThresholds, Wav, analyse_speech, normalise, \
    read_wav
from sakuga_render.errors import SettingsError

from test_audio import GUID_TAIL, chunk, encode, fmt_chunk

# the WAVE format tags of Microsoft's mmreg.h that a refused file is named by
MMREG = {0x0002: "Microsoft ADPCM", 0x0006: "A-law", 0x0007: "mu-law", 0x0011: "IMA ADPCM",
         0x0014: "G.723 ADPCM", 0x0031: "GSM 6.10", 0x0040: "G.721 ADPCM", 0x0050: "MPEG",
         0x0055: "MP3", 0x00FF: "AAC", 0x0161: "WMA", 0x2000: "AC-3", 0x674F: "Vorbis",
         0xF1AC: "FLAC"}
# other formats (mmreg.h: VSELP, OKI ADPCM, DIGISTD, DIGIFIX, ...): refused as "unknown"
UNNAMED = (0x0000, 0x0004, 0x0005, 0x0010, 0x0012, 0x0013, 0x0015, 0x0016, 0x0030, 0x0032,
           0x0041, 0x0051, 0x0056, 0x0100, 0x0160, 0x0162, 0x2001, 0x674E, 0xF1AB)
SUPPORTED = "is not supported (PCM 8/16/24/32-bit or float 32/64-bit); convert it, e.g. " \
            "ffmpeg -i IN -ac 1 -c:a pcm_s16le OUT.wav"


def _refusal(tmp_path: Path, tag: int, extensible: bool = False) -> str:
    guid = tag.to_bytes(2, "little") + GUID_TAIL
    body = fmt_chunk(tag, 1, 16000, 16, extensible=extensible, sub_guid=guid) \
        + chunk(b"data", encode(np.zeros(64), 1, 16))
    path = tmp_path / "x.wav"
    path.write_bytes(b"RIFF" + (4 + len(body)).to_bytes(4, "little") + b"WAVE" + body)
    with pytest.raises(AudioError) as e:
        read_wav(path)
    return str(e.value)


def test_every_named_format_tag_is_named_in_its_refusal(tmp_path):
    for tag, name in MMREG.items():
        assert f"format {name} (format tag {tag}) {SUPPORTED}" in _refusal(tmp_path, tag)
    for tag in UNNAMED:
        assert f"format unknown (format tag {tag}) {SUPPORTED}" in _refusal(tmp_path, tag)
    for tag in (0x0011, 0x0161):  # the sub-format of an extensible header, by the same names
        assert f"format {MMREG[tag]} (extensible sub-format {tag}) {SUPPORTED}" in \
            _refusal(tmp_path, tag, extensible=True)


@pytest.mark.parametrize("gap", [None, 0, 1, 7, np.int64(3)])
def test_gap_accepts_none_and_every_frame_count(gap):
    th = AudioThresholds(gap=gap)
    assert th.check() is th


@pytest.mark.parametrize("gap", [-1, -7, 1.5, 2.0, True, False, "2"])
def test_gap_refuses_anything_but_a_count(gap):
    with pytest.raises(SettingsError) as e:
        AudioThresholds(gap=gap).check()
    assert str(e.value) == (f"audio threshold gap is {gap!r}, expected an integer >= 0 "
                            "(frames of silence bridged inside speech)")


FRACTION = ("expected a fraction of the way from the noise floor to the speech level, "
            "strictly between 0 and 1")


@pytest.mark.parametrize("name", ["speech_on", "speech_off", "mid", "open"])
@pytest.mark.parametrize("value", [0, 0.0, 1, 1.0, -0.1, 1.5, math.nan, math.inf, True, "0.5"])
def test_each_threshold_is_a_fraction_strictly_inside(name, value):
    base = {"speech_on": 0.5, "speech_off": 0.5, "mid": 0.3, "open": 0.6}  # all but one good
    with pytest.raises(SettingsError) as e:
        AudioThresholds(**{**base, name: value}).check()
    assert str(e.value) == f"audio threshold {name} is {value!r}, {FRACTION}"


def test_threshold_order_edges():
    # off == on is allowed (no hysteresis); off above on is not; mid must be strictly below open
    assert AudioThresholds(speech_on=0.2, speech_off=0.2).check().speech_off == 0.2
    assert AudioThresholds(speech_on=0.01, speech_off=0.01, mid=0.01, open=0.99).check()
    assert AudioThresholds(speech_on=0.99, speech_off=0.98, mid=0.98, open=0.99).check()
    with pytest.raises(SettingsError) as e:
        AudioThresholds(speech_on=0.2, speech_off=0.21).check()
    assert str(e.value) == ("audio threshold speech_off 0.21 is above speech_on 0.2; the "
                            "hysteresis needs off <= on")
    with pytest.raises(SettingsError) as e:
        AudioThresholds(mid=0.6, open=0.6).check()
    assert str(e.value) == "audio threshold mid 0.6 is not below open 0.6; give mid < open"
    with pytest.raises(SettingsError):
        AudioThresholds(mid=0.7, open=0.6).check()


def test_normalise_against_its_definition():
    rng = np.random.default_rng(7)
    for _ in range(20):
        floor, level = sorted(rng.uniform(0.0, 0.5, 2))
        v = rng.uniform(0.0, 0.6, 50)
        v[:3] = (0.0, floor, level)  # below, at the floor, at the level
        want = np.array([max(x - floor, 0.0) / (level - floor) for x in v])
        got = normalise(v, floor, level)
        np.testing.assert_allclose(got, want, rtol=1e-12)
        assert got[0] == 0.0 and got[1] == 0.0 and got[2] == pytest.approx(1.0)
        assert got.min() >= 0.0  # nothing below the floor is negative
    assert normalise(np.array([0.0, 0.2, 0.9]), 0.1, 0.0).tolist() == [0.0, 0.0, 0.0]  # silent
    assert normalise([0.5], 0.0, 0.25).dtype == np.float64


def _wav(samples: np.ndarray, rate: int = 16000) -> Wav:
    return Wav(Path("line.wav"), rate, 1, 16, "pcm", samples)


def test_n_frames_must_be_a_positive_count():
    wav = _wav(np.zeros(1600))
    assert analyse_speech(wav, 1).n_frames == 1
    for bad in (0, -3, 2.0, True, "24"):
        with pytest.raises(SettingsError) as e:
            analyse_speech(wav, bad)
        assert str(e.value) == f"n_frames must be an integer >= 1 (got {bad!r})"


def test_silent_summary_by_hand():
    wav = _wav(np.zeros(16001))  # 1.0000625 s
    a = analyse_speech(wav, 25, offset=0)
    s = a.summary()
    assert (s["duration_s"], s["shot_duration_s"]) == (1.0001, 1.0417)
    assert s["silent"] is True and a.level == 0.0 and a.floor == 0.0
    assert s["floor_dbfs"] is None and s["speech_level_dbfs"] is None
    assert s["loud_level_dbfs"] is None and s["thresholds_dbfs"] is None
    assert s["offset"] == "the mouth leads the sound by 0 frames"
    assert a.ranges == () and a.audio_ranges == ()
    assert not a.heard.any() and not a.fine.any() and a.loudness(0, 24) == 0.0


def test_tone_after_room_tone_summary():
    rate, n = 16000, 48
    t = np.arange(rate * n // 24) / rate
    x = 0.001 * np.sqrt(2) * np.sin(2 * np.pi * 1200.0 * t)  # room tone: RMS 0.001, -60 dBFS
    x[t >= 1.0] += 0.5 * np.sin(2 * np.pi * 480.0 * t[t >= 1.0])  # then RMS 0.354, -9.03 dBFS
    a = analyse_speech(_wav(x), n, offset=0)
    s = a.summary()
    assert s["silent"] is False
    assert s["speech_level_dbfs"] == s["loud_level_dbfs"] == pytest.approx(-9.03, abs=0.02)
    assert s["floor_dbfs"] == -60.0
    for name, f in (("speech_on", 0.25), ("speech_off", 0.12), ("mid", 0.3), ("open", 0.6)):
        rms = a.floor + f * (a.level - a.floor)
        assert s["thresholds_dbfs"][name] == round(20 * math.log10(rms), 2)
    assert a.ranges == a.audio_ranges == ((24, n - 1),)
    assert a.loudness(30, 40) == pytest.approx(1.0, abs=0.01)
    assert a.loudness(2, 20) == pytest.approx(0.0, abs=1e-6)
    assert analyse_speech(_wav(x), n, offset=0) == a  # comparable: the same analysis twice


def test_steady_tone_is_noise_not_speech():
    # nothing stands FLOOR_MARGIN_DB above the floor: a hum is no speech
    t = np.arange(16000 * 2) / 16000
    a = analyse_speech(_wav(0.5 * np.sin(2 * np.pi * 480.0 * t)), 48, offset=0)
    assert a.level == 0.0 and a.summary()["silent"] is True and a.ranges == ()
    assert a.summary()["floor_dbfs"] == -9.03


@pytest.mark.parametrize("offset, words", [
    (0, "the mouth leads the sound by 0 frames"), (1, "the mouth leads the sound by 1 frame"),
    (2, "the mouth leads the sound by 2 frames"), (-1, "the mouth lags the sound by 1 frame"),
    (-3, "the mouth lags the sound by 3 frames")])
def test_offset_in_words(offset, words):
    s = analyse_speech(_wav(np.zeros(16000)), 24, offset=offset).summary()
    assert (s["offset"], s["offset_frames"]) == (words, offset)


@pytest.mark.parametrize("samples, words", [
    (48000, "the audio and the shot have the same length"),
    (48999, "the audio and the shot have the same length"),  # 20.8 ms over: under half a frame
    (47001, "the audio and the shot have the same length"),
    (49001, "the audio is 0.02 s longer than the shot: the sound after 1.00 s (frame 24) is "
            "ignored"),
    (72000, "the audio is 0.50 s longer than the shot: the sound after 1.00 s (frame 24) is "
            "ignored"),
    (46999, "the audio is 0.02 s shorter than the shot: silence after 0.98 s (frame 24)"),
    (24000, "the audio is 0.50 s shorter than the shot: silence after 0.50 s (frame 12)"),
    (24001, "the audio is 0.50 s shorter than the shot: silence after 0.50 s (frame 13)")])
def test_coverage_in_words(samples, words):
    assert analyse_speech(_wav(np.zeros(samples), 48000), 24, offset=0).coverage() == words


def test_shot_samples_cut_or_padded_to_the_shot():
    from sakuga_render.audio import shot_samples
    x = np.linspace(-0.5, 0.5, 1000)
    # 2 frames at 16 kHz: round(2 * 16000 / 24) = 1333 samples; the 333 after the audio are 0
    got = shot_samples(_wav(x), 2)
    assert len(got) == 1333 and got[:1000].tolist() == x.tolist() and not got[1000:].any()
    assert shot_samples(_wav(x), 1).tolist() == x[:667].tolist()  # 666.67 rounds to 667
    assert len(shot_samples(_wav(x[:2]), 3)) == 2000
    assert shot_samples(_wav(x), 1).dtype == np.float64


def test_an_overrunning_chunk_is_named_and_one_after_the_audio_is_not_read(tmp_path):
    from test_audio import wav_bytes, write_wav

    path = tmp_path / "x.wav"
    fmt = fmt_chunk(1, 1, 16000, 16)
    body = b"fmt " + (1000).to_bytes(4, "little") + fmt[8:]  # the fmt chunk overruns the file
    path.write_bytes(b"RIFF" + (4 + len(body)).to_bytes(4, "little") + b"WAVE" + body)
    with pytest.raises(AudioError) as e:
        read_wav(path)
    assert f"truncated: chunk 'fmt ' at byte 12 declares 1000 bytes but only {len(fmt) - 8} " \
        "follow; re-export or re-copy the file" in str(e.value)
    # a damaged chunk after the fmt and data chunks: the audio is whole, and read
    x = np.linspace(-0.5, 0.5, 100)
    whole = wav_bytes(x, 16000)
    path.write_bytes(whole + b"junk" + (999).to_bytes(4, "little") + b"\0" * 8)
    assert read_wav(path).samples.tolist() == \
        read_wav(write_wav(tmp_path / "whole.wav", x, 16000)).samples.tolist()


def test_write_pcm16_round_trip_clips_to_full_scale(tmp_path):
    from sakuga_render.audio import write_pcm16

    x = np.array([-2.0, -1.0, -0.5, 0.0, 0.25, 0.5, 1.0, 3.0])
    write_pcm16(tmp_path / "o.wav", x, 8000)
    w = read_wav(tmp_path / "o.wav")
    assert (w.rate, w.channels, w.bits, w.encoding) == (8000, 1, 16, "pcm")
    codes = np.round(np.clip(x, -1.0, 1.0) * 32767.0)  # full scale is 32767 either way
    assert (w.samples * 32768.0).tolist() == codes.tolist()
    assert read_wav(tmp_path / "o.wav") == w  # a Wav compares by its header, not its samples


def test_the_mouth_leads_the_sound_by_one_frame_by_default():
    a = analyse_speech(_wav(np.zeros(16000)), 24)
    assert a.offset == 1 and a.summary()["offset"] == "the mouth leads the sound by 1 frame"
