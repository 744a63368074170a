"""Audio-driven mouth: WAV decoding, speech ranges, offset, holds and no-repeat, loudness to
shapes, determinism, one-line errors, and the plan / movie / graphs / CLI wiring."""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import json
import re
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from sakuga_render import audio
from sakuga_render.audio import AudioError, AudioThresholds, find_speech, read_wav
from sakuga_render.face.mouth import (avoid_repeat, holds_track, mouth_from_audio, mouth_holds,
                                      onset_shape, pause_shape, pick_shape, shape_levels,
                                      shout_runs)
from sakuga_render.cli import main
from sakuga_render.errors import SakugaError, SchemaError, SettingsError
from sakuga_render.motion import load_motion
from sakuga_render.api import plan_for
from sakuga_render.plan import build_plan
from sakuga_render.review import graphs, movie
from sakuga_render.cutout import open_rig
from sakuga_render.shapes import Shape
from sakuga_render.shot import MouthSettings, apply_overrides, load_shot

from mouthkit import check_layout, check_minimum_hold
import rigkit
from rigkit import ROOT, mini_character, write_json

TALK = ROOT / "rigs" / "hana" / "talk.shot.json"
DIALOGUE = ROOT / "rigs" / "hana" / "dialogue.wav"
C, M, O = Shape.CLOSED, Shape.MID, Shape.OPEN

# ---------------------------------------------------------------------------
# a WAV encoder of our own (independent of the reader under test)

PCM, FLOAT = 1, 3
GUID_TAIL = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
ENCODINGS = {  # name: (format tag, bits)
    "pcm8": (PCM, 8), "pcm16": (PCM, 16), "pcm24": (PCM, 24), "pcm32": (PCM, 32),
    "float32": (FLOAT, 32), "float64": (FLOAT, 64),
}


def encode(x: np.ndarray, tag: int, bits: int) -> bytes:
    """Interleaved samples ``x`` (frames x channels, in [-1, 1]) as WAV sample bytes."""
    x = np.clip(np.asarray(x, dtype=np.float64), -1.0, 1.0).reshape(-1)
    if tag == FLOAT:
        return x.astype("<f4" if bits == 32 else "<f8").tobytes()
    full = 2 ** (bits - 1)  # -1.0 is the most negative integer, as soundfile and sox do
    v = np.clip(np.round(x * full), -full, full - 1).astype(np.int64)
    if bits == 8:
        return (v + 128).astype(np.uint8).tobytes()
    if bits == 24:
        v = v & 0xFFFFFF
        return np.stack([v & 0xFF, (v >> 8) & 0xFF, v >> 16], axis=1).astype(np.uint8).tobytes()
    return v.astype("<i2" if bits == 16 else "<i4").tobytes()


def chunk(cid: bytes, body: bytes) -> bytes:
    return cid + struct.pack("<I", len(body)) + body + (b"\0" if len(body) & 1 else b"")


def fmt_chunk(tag: int, channels: int, rate: int, bits: int, *, extensible: bool = False,
              block_align: int | None = None, sub_guid: bytes | None = None) -> bytes:
    block = channels * bits // 8 if block_align is None else block_align
    head = struct.pack("<HHIIHH", 0xFFFE if extensible else tag, channels, rate, rate * block,
                       block, bits)
    if extensible:
        guid = sub_guid if sub_guid is not None else struct.pack("<H", tag) + GUID_TAIL
        head += struct.pack("<HHI", 22, bits, 0x3 if channels == 2 else 0x4) + guid
    return chunk(b"fmt ", head)


def wav_bytes(x: np.ndarray, rate: int, encoding: str = "pcm16", *, extensible: bool = False,
              before: bytes = b"", after: bytes = b"") -> bytes:
    tag, bits = ENCODINGS[encoding]
    x = np.asarray(x, dtype=np.float64)
    channels = 1 if x.ndim == 1 else x.shape[1]
    body = (before + fmt_chunk(tag, channels, rate, bits, extensible=extensible)
            + chunk(b"data", encode(x, tag, bits)) + after)
    return b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WAVE" + body


def write_wav(path: Path, x: np.ndarray, rate: int, encoding: str = "pcm16", **kw) -> Path:
    path.write_bytes(wav_bytes(x, rate, encoding, **kw))
    return path


def bursts(rate: int, duration: float, syllables, f0: float = 200.0) -> np.ndarray:
    """Syllable bursts: ``(start s, end s, amplitude)`` of a four-harmonic tone, hard edges."""
    t = np.arange(int(round(duration * rate))) / rate
    tone = sum(np.sin(2 * np.pi * k * f0 * t + k) / k for k in range(1, 5)) / 1.6
    x = np.zeros_like(t)
    for a, b, amp in syllables:
        on = (t >= a) & (t < b)
        x[on] = amp * tone[on]
    return x


run = functools.partial(rigkit.run, cwd=ROOT)


def first_open(shapes) -> int:
    return next(i for i, s in enumerate(shapes) if s is not C)


# ---------------------------------------------------------------------------
# decoding


SIGNAL_RATE = 16000
SIGNAL = bursts(SIGNAL_RATE, 0.5, [(0.05, 0.2, 0.9), (0.25, 0.45, 0.4)])


@pytest.mark.parametrize("encoding,extensible", [(e, False) for e in ENCODINGS]
                         + [("pcm16", True), ("pcm24", True), ("float32", True)])
def test_every_encoding_decodes_to_the_same_signal(tmp_path, encoding, extensible):
    path = write_wav(tmp_path / "x.wav", SIGNAL, SIGNAL_RATE, encoding, extensible=extensible)
    wav = read_wav(path)
    tag, bits = ENCODINGS[encoding]
    assert (wav.rate, wav.channels, wav.bits) == (SIGNAL_RATE, 1, bits)
    assert wav.encoding == ("pcm" if tag == PCM else "float")
    assert wav.samples.dtype == np.float64 and wav.samples.shape == SIGNAL.shape
    tol = {8: 1 / 250, 16: 2e-5, 24: 1e-7, 32: 1e-9, 64: 1e-12}[bits]
    np.testing.assert_allclose(wav.samples, SIGNAL, atol=tol)
    assert wav.duration == pytest.approx(0.5)


@pytest.mark.parametrize("encoding", ["pcm16", "pcm24", "float32"])
def test_stereo_is_mixed_to_mono(tmp_path, encoding):
    d = 0.05 * np.sin(np.arange(SIGNAL.size) * 0.01)
    stereo = np.stack([SIGNAL + d, SIGNAL - d], axis=1)
    wav = read_wav(write_wav(tmp_path / "s.wav", stereo, SIGNAL_RATE, encoding))
    assert wav.channels == 2 and "stereo" in wav.describe()
    np.testing.assert_allclose(wav.samples, SIGNAL, atol=1e-4)


def test_any_rate_gives_the_same_frames(tmp_path):
    syl = [(0.3, 0.55, 1.0), (0.6, 0.8, 0.45), (1.2, 1.5, 0.8)]
    results = []
    for rate in (8000, 11025, 16000, 44100, 48000):
        x = bursts(rate, 2.0, syl)
        results.append(mouth_from_audio(read_wav(write_wav(tmp_path / f"{rate}.wav", x, rate)),
                                        48))
    for r in results[1:]:
        np.testing.assert_allclose(r.heard, results[0].heard, atol=0.03)
        assert r.ranges == results[0].ranges
        assert r.shapes == results[0].shapes


def test_other_chunks_odd_sizes_and_order_are_fine(tmp_path):
    odd = chunk(b"LIST", b"INFOISFT\x05\x00\x00\x00abcde")  # odd size, padded
    x = SIGNAL[:801]  # odd data size in 8-bit mono: a pad byte follows
    path = write_wav(tmp_path / "a.wav", x, SIGNAL_RATE, "pcm8", before=odd,
                     after=chunk(b"cue ", b"\0" * 4))
    np.testing.assert_allclose(read_wav(path).samples, x, atol=0.01)
    # data before fmt
    body = chunk(b"data", encode(x, PCM, 16)) + fmt_chunk(PCM, 1, SIGNAL_RATE, 16)
    (tmp_path / "b.wav").write_bytes(b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WAVE" + body)
    np.testing.assert_allclose(read_wav(tmp_path / "b.wav").samples, x, atol=1e-4)
    # a wrong RIFF size field is not trusted
    data = bytearray(wav_bytes(x, SIGNAL_RATE))
    data[4:8] = b"\xff\xff\xff\xff"
    (tmp_path / "c.wav").write_bytes(bytes(data))
    assert read_wav(tmp_path / "c.wav").samples.size == x.size


def test_an_empty_data_chunk_is_silence(tmp_path):
    wav = read_wav(write_wav(tmp_path / "e.wav", np.zeros(0), 16000))
    m = mouth_from_audio(wav, 24)
    assert m.shapes == (C,) * 24 and m.level == 0.0 and m.summary()["silent"]


# ---------------------------------------------------------------------------
# bad files: one line naming the file, what is wrong and the fix


def _riff(body: bytes, kind: bytes = b"WAVE") -> bytes:
    return b"RIFF" + struct.pack("<I", 4 + len(body)) + kind + body


def _fmt(tag=PCM, channels=1, rate=16000, bits=16, **kw) -> bytes:
    return fmt_chunk(tag, channels, rate, bits, **kw)


DATA = chunk(b"data", encode(SIGNAL[:1000], PCM, 16))
MU_LAW_GUID = struct.pack("<H", 7) + GUID_TAIL
BAD_FILES = {
    "empty file": (b"", "not a WAV file"),
    "text": (b"hello, this is not audio\n", "not a WAV file (no RIFF/WAVE header)"),
    "ogg": (b"OggS\0\x02" + b"\0" * 40, "is an Ogg file, not a WAV"),
    "avi": (_riff(b"LIST\0\0\0\0", b"AVI "), "is a RIFF file of type 'AVI ', not WAVE"),
    "rf64": (b"RF64\xff\xff\xff\xffWAVE" + b"\0" * 40, "RF64"),
    "short header": (b"RIFF\x10\0\0", "truncated"),
    "no fmt": (_riff(DATA), "no 'fmt ' chunk"),
    "no data": (_riff(_fmt()), "no 'data' chunk"),
    "truncated data": (_riff(_fmt() + DATA)[:-500], "truncated: the data chunk declares 2000 "
                       "bytes but only 1500 follow"),
    "partial frame": (_riff(_fmt() + chunk(b"data", b"\0" * 7)), "ends inside a sample frame"),
    "overrunning chunk": (_riff(b"LIST" + struct.pack("<I", 10 ** 6) + b"\0" * 8),
                          "truncated: chunk 'LIST'"),
    "short fmt": (_riff(chunk(b"fmt ", b"\x01\0\x01\0" + b"\0" * 10) + DATA), "at least 16"),
    "adpcm": (_riff(_fmt(tag=2, bits=4, block_align=256) + DATA),
              "format Microsoft ADPCM (format tag 2) is not supported"),
    "mu-law": (_riff(_fmt(tag=7, bits=8) + DATA), "format mu-law (format tag 7)"),
    "a-law": (_riff(_fmt(tag=6, bits=8) + DATA), "format A-law (format tag 6)"),
    "mp3": (_riff(_fmt(tag=0x55, bits=0, block_align=1) + DATA), "format MP3"),
    "extensible mu-law": (_riff(_fmt(bits=8, extensible=True, sub_guid=MU_LAW_GUID) + DATA),
                          "format mu-law (extensible sub-format 7)"),
    "extensible unknown": (_riff(_fmt(extensible=True, sub_guid=b"\x11" * 16) + DATA),
                           "extensible sub-format 1111"),
    "extensible short": (_riff(chunk(b"fmt ", struct.pack("<HHIIHH", 0xFFFE, 1, 16000, 32000,
                                                          2, 16)) + DATA), "expected 40"),
    "12-bit": (_riff(_fmt(bits=12, block_align=2) + DATA), "12-bit PCM is not supported"),
    "16-bit float": (_riff(_fmt(tag=FLOAT, bits=16) + DATA), "16-bit float is not supported"),
    "0 channels": (_riff(_fmt(channels=0, block_align=0) + DATA), "has 0 channels"),
    "3 channels": (_riff(_fmt(channels=3) + chunk(b"data", b"\0" * 60)), "has 3 channels"),
    "zero rate": (_riff(_fmt(rate=0) + DATA), "sample rate of 0 Hz"),
    "low rate": (_riff(_fmt(rate=500) + DATA), "500 Hz, below 1000 Hz"),
    "block align": (_riff(_fmt(block_align=3) + DATA), "block align is 3 bytes"),
    "nan": (_riff(_fmt(tag=FLOAT, bits=32) + chunk(
        b"data", np.array([0.0, 0.5, np.nan, 0.1], "<f4").tobytes())),
        "sample frame 2 is not a finite number"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_broken_or_unsupported_files_are_one_line_errors(tmp_path, case):
    data, expected = BAD_FILES[case]
    path = tmp_path / "bad.wav"
    path.write_bytes(data)
    with pytest.raises(AudioError) as info:
        read_wav(path)
    msg = str(info.value)
    assert isinstance(info.value, SakugaError) and info.value.exit_code == 2
    assert "\n" not in msg and msg.startswith(f"{path}: ")
    assert expected in msg, msg
    assert ";" in msg  # what is wrong; the fix


def test_missing_file_and_folder(tmp_path):
    for path, expected in ((tmp_path / "nope.wav", "audio file not found; check the path"),
                           (tmp_path, "is a folder, expected a WAV file")):
        with pytest.raises(AudioError, match=re.escape(expected)) as info:
            read_wav(path)
        assert str(info.value).startswith(str(path))


def test_bad_audio_on_the_cli_exits_2_and_writes_nothing(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    bad = tmp_path / "bad.wav"
    bad.write_bytes(BAD_FILES["mu-law"][0])
    out = tmp_path / "plan.json"
    for argv in (["plan", str(shot), "--audio", str(bad), "-o", str(out)],
                 ["movie", str(shot), "--audio", str(bad), "-o", str(tmp_path / "m.mp4")],
                 ["graphs", str(shot), "--audio", str(tmp_path / "gone.wav"), "-o",
                  str(tmp_path / "g")],
                 ["render", str(shot), "--audio", str(bad), "--out", str(tmp_path / "r")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("sakuga-render: error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.wav", "rig"]


# ---------------------------------------------------------------------------
# the mouth track


RATE = 8000  # small and fast for the behaviour tests


def track(x, n_frames, rate=RATE, **kw):
    path_free = audio.Wav(Path("mem.wav"), rate, 1, 16, "pcm", np.asarray(x, dtype=np.float64))
    return mouth_from_audio(path_free, n_frames, **kw)


def test_silence_gives_a_closed_mouth():
    for x in (np.zeros(RATE * 2), 10 ** (-75 / 20) * np.random.default_rng(1).standard_normal(
            RATE * 2)):
        m = track(x, 48)
        assert m.shapes == (C,) * 48
        assert m.ranges == () and m.holds == () and m.level == 0.0
        assert m.summary()["silent"] is True and m.summary()["loud_level_dbfs"] is None


@pytest.mark.parametrize("offset", [0, 1, 2, -1])
@pytest.mark.parametrize("t", [0.5, 0.51, 0.49, 0.7, 1.0])
def test_a_burst_opens_the_mouth_at_round_24t_minus_offset(t, offset):
    x = bursts(RATE, 2.0, [(t, t + 0.4, 0.8)])
    m = track(x, 48, offset=offset)
    k = round(24 * t) - offset
    assert first_open(m.shapes) == k
    assert m.ranges[0][0] == k and m.shapes[k] in (M, O)
    assert m.audio_ranges[0][0] == round(24 * t)  # the sound's own frame, before the offset


@given(t=st.floats(0.1, 1.2), offset=st.integers(-3, 3))
@settings(max_examples=40, deadline=None)
def test_any_burst_opens_within_a_frame_of_its_offset_time(t, offset):
    m = track(bursts(RATE, 2.0, [(t, t + 0.3, 0.9)]), 48, offset=offset)
    assert abs(first_open(m.shapes) - max(0, round(24 * t) - offset)) <= 1


def test_the_offset_is_clamped_to_the_shot():
    m = track(bursts(RATE, 1.0, [(0.0, 0.4, 0.9)]), 24, offset=2)
    assert first_open(m.shapes) == 0 and m.ranges[0][0] == 0
    m = track(bursts(RATE, 1.0, [(0.8, 1.0, 0.9)]), 24, offset=-2)
    assert m.ranges[-1][1] == 23  # lags into the last frame
    with pytest.raises(SettingsError, match="audio offset must be an integer from -24 to 24"):
        track(np.zeros(100), 24, offset=30)


def _check_invariants(m, n, koma, gap, body_starts=None):
    shapes = list(m.shapes)
    for s, e in m.ranges:
        assert 0 <= s <= e <= n - 1
    for (_, e0), (s1, _) in zip(m.ranges, m.ranges[1:]):
        assert s1 - e0 - 1 > gap  # gaps at most `gap` frames are joined
    layout = mouth_holds(n, m.ranges, koma, body_starts=body_starts)
    check_layout(n, m.ranges, koma, layout, body_starts is not None)
    check_minimum_hold(shapes, koma)
    drawn = [h for h in layout if h.kind != "closed"]
    assert [(h.first, h.last, h.kind) for h in m.holds] == [(h.first, h.last, h.kind)
                                                             for h in drawn]
    assert shapes == holds_track(n, drawn, [h.shape for h in m.holds])
    previous = C
    shouts = shout_runs(m)
    given_holds = iter(m.holds)
    for lay in layout:
        if lay.kind == "closed":
            previous = C
            continue
        h = next(given_holds)
        if h.kind == "pause":
            assert h.shape in (pause_shape(previous), C)
        else:
            assert h.pick is pick_shape(h.loudness, m.thresholds.mid, m.thresholds.open)
            if any(a <= h.first and h.last <= b + 1 for a, b in shouts):
                assert h.shape is O  # a shout holds the open mouth (issue 27)
            else:
                rule = onset_shape if lay.onset else avoid_repeat
                assert h.shape is rule(h.pick, previous, h.loudness, m.thresholds.mid,
                                       m.thresholds.open)
                assert h.shape is not previous  # no repeat; an onset is not closed
        previous = h.shape


syllable = st.tuples(st.floats(0.0, 2.4), st.floats(0.03, 0.5), st.floats(0.05, 1.0))


@given(syls=st.lists(syllable, min_size=0, max_size=8), koma=st.integers(1, 4),
       offset=st.integers(-2, 3), gap=st.one_of(st.none(), st.integers(0, 6)))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_holds_and_no_repeat_hold_for_any_dialogue(syls, koma, offset, gap):
    x = bursts(RATE, 2.5, [(a, a + d, amp) for a, d, amp in syls])
    n = 60
    m = track(x, n, koma=koma, offset=offset, thresholds=AudioThresholds(gap=gap))
    _check_invariants(m, n, koma, 0 if gap is None else gap)
    assert set(m.shapes) <= {C, M, O} and len(m.shapes) == n


def test_holds_are_on_koma_from_the_range_start():
    m = track(bursts(RATE, 2.0, [(0.5, 23.5 / 24, 1.0)]), 48, koma=3, offset=0)
    (s, e), = m.ranges
    assert (s, e) == (12, 23)
    assert [(h.first, h.last) for h in m.holds] == [(12, 14), (15, 17), (18, 20), (21, 23)]
    # steady loud sound: open, then the no-repeat rule moves every other hold to mid
    assert [h.shape for h in m.holds] == [O, M, O, M]
    assert [h.pick for h in m.holds] == [O, O, O, O]
    m2 = track(bursts(RATE, 2.0, [(0.5, 0.95, 1.0)]), 48, koma=4, offset=0)
    # (before the minimum hold the last hold was cut short at the range's end) the phrase
    # closes on the grid, at the nearer grid frame: the last hold is whole
    last = m2.holds[-1]
    assert last.last - last.first + 1 == 4 and abs(last.last - m2.ranges[0][1]) <= 2


def test_no_repeat_rule_and_its_tie():
    mid, op = 0.3, 0.6
    assert [pick_shape(r, mid, op) for r in (0.0, 0.299, 0.3, 0.599, 0.6, 2.0)] == \
        [C, C, M, M, O, O]
    assert avoid_repeat(C, C, 0.1, mid, op) is M  # closed repeated -> mid
    assert avoid_repeat(O, O, 0.9, mid, op) is M  # open repeated -> mid
    assert avoid_repeat(M, M, 0.35, mid, op) is C  # mid repeated, nearer the mid threshold
    assert avoid_repeat(M, M, 0.55, mid, op) is O  # nearer the open threshold
    assert avoid_repeat(M, M, 0.45, mid, op) is O  # a tie goes to open
    for s in (C, M, O):
        for p in (C, M, O, None):
            if s is not p:
                assert avoid_repeat(s, p, 0.5, mid, op) is s


def test_hysteresis_gaps_and_clicks():
    env = np.array([0, .2, .3, .2, .13, .11, .3, 0, 0, 0, 0, 0, .3, .2, 0])
    assert find_speech(env, 0.25, 0.12, gap=0) == [(2, 4), (12, 13)]  # (6, 6) is a click
    assert find_speech(env, 0.25, 0.12, gap=1) == [(2, 6), (12, 13)]
    assert find_speech(env, 0.25, 0.12, gap=5) == [(2, 13)]
    assert find_speech(env, 0.25, 0.25, gap=0) == []  # no hysteresis: only clicks, dropped
    assert find_speech(envelope=env, on=0.25, off=0.12, gap=0, min_frames=1) == [  # by name
        (2, 4), (6, 6), (12, 13)]
    # through the audio (pauses are no longer joined by default, the pause rule draws them):
    # a pause shorter than a hold holds the shape, three holds or more close the mouth
    short = track(bursts(RATE, 2.0, [(0.5, 0.75, 0.9), (0.75 + 2 / 24, 1.1, 0.9)]), 48, offset=0)
    long = track(bursts(RATE, 2.0, [(0.5, 0.75, 0.9), (0.75 + 10 / 24, 1.5, 0.9)]), 48, offset=0)
    assert len(short.ranges) == 2 and len(long.ranges) == 2
    (_, e0), (s1, _) = short.ranges
    assert len(set(short.shapes[e0:s1])) == 1 and short.shapes[e0] is not C
    (_, e0), (s1, _) = long.ranges
    assert all(long.shapes[i] is C for i in range(e0 + 2, s1))


def test_loud_syllables_give_more_open_shapes_than_quiet_ones():
    syls, loud, quiet = [], [], []
    for i in range(8):
        a = 0.2 + i * 0.45
        amp = 1.0 if i % 2 == 0 else 0.35
        syls.append((a, a + 0.25, amp))
        (loud if amp == 1.0 else quiet).append((round(24 * a), round(24 * (a + 0.25)) - 1))
    m = track(bursts(RATE, 4.0, syls), 96, offset=0)
    level = shape_levels(m.shapes)

    def mean_openness(spans):
        return float(np.mean(np.concatenate([level[a:b + 1] for a, b in spans])))

    assert mean_openness(loud) > mean_openness(quiet) + 0.4
    assert O in {m.shapes[i] for a, b in loud for i in range(a, b + 1)}
    assert O not in {m.shapes[i] for a, b in quiet for i in range(a, b + 1)}


def test_the_same_audio_gives_the_same_frames(tmp_path):
    x = bursts(16000, 3.0, [(0.2, 0.5, 0.9), (0.55, 0.7, 0.3), (1.5, 2.2, 0.7)])
    path = write_wav(tmp_path / "d.wav", x, 16000)
    a = mouth_from_audio(read_wav(path), 72)
    b = mouth_from_audio(read_wav(path), 72)
    assert a.shapes == b.shapes and a.holds == b.holds and a.summary() == b.summary()
    np.testing.assert_array_equal(a.heard, b.heard)
    shot = load_shot(TALK)
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    p1 = plan_for(shot.name, rig, motion, shot.settings)
    p2 = plan_for(shot.name, rig, motion, apply_overrides(shot.settings, seed=99))
    assert p1.to_json() == plan_for(shot.name, rig, motion, shot.settings).to_json()
    # the seed only drives the random mouth: with audio it changes nothing in the mouth
    mouth = [c for c in p1.channels if c.role == "mouth"][0]
    assert [c for c in p2.channels if c.role == "mouth"][0].shapes == mouth.shapes


def test_audio_shorter_than_the_shot_is_silence_after_it_and_longer_is_ignored():
    x = bursts(RATE, 1.0, [(0.2, 1.0, 0.9)])
    m = track(x, 48, offset=0)
    # closed after the sound, but for the phrase end's grid (one frame late on 3s)
    assert m.ranges[-1][1] <= 24 and all(s is C for s in m.shapes[26:])
    assert "shorter than the shot: silence after 1.00 s" in m.coverage()
    longer = np.concatenate([x, bursts(RATE, 2.0, [(0.0, 2.0, 1.0)])])  # loud after the shot
    m2 = track(longer, 24, offset=0)
    m3 = track(x, 24, offset=0)
    assert m2.shapes == m3.shapes and m2.level == m3.level
    assert "longer than the shot: the sound after 1.00 s (frame 24) is ignored" in m2.coverage()


def test_normalised_to_the_clip():
    """The shapes depend on the dialogue's relative loudness, not on its recording level."""
    syl = [(0.2, 0.5, 1.0), (0.55, 0.8, 0.4), (1.0, 1.4, 0.7)]
    loud = track(bursts(RATE, 2.0, syl), 48)
    soft = track(0.05 * bursts(RATE, 2.0, syl), 48)
    assert loud.shapes == soft.shapes
    assert loud.summary()["loud_level_dbfs"] == pytest.approx(
        soft.summary()["loud_level_dbfs"] + 26.02, abs=0.01)


# ---------------------------------------------------------------------------
# settings, the shot file and the CLI


def _mini_shot(tmp_path, mouth: dict) -> Path:
    _, _, shot = mini_character(tmp_path / "rig")
    doc = json.loads(shot.read_text())
    doc["sakuga"]["mouth"] = mouth
    return write_json(shot, doc)


def test_shot_file_reads_the_audio_relative_to_itself(tmp_path):
    s = load_shot(TALK).settings.mouth
    assert s.audio == TALK.parent / "dialogue.wav" and s.audio_offset == 1
    assert s.audio_thresholds == AudioThresholds(0.25, 0.12, 0.3, 0.6, None)
    assert MouthSettings().audio is None and MouthSettings().audio_offset == 1
    over = apply_overrides(load_shot(TALK).settings, audio="x.wav", audio_offset=-2).mouth
    assert over.audio == Path("x.wav") and over.audio_offset == -2
    assert over.audio_thresholds == s.audio_thresholds
    path = _mini_shot(tmp_path, {"cues": [[2, 8]]})
    cued = load_shot(path).settings
    assert apply_overrides(cued, audio="d.wav").mouth.cues is None  # --audio replaces cues


@pytest.mark.parametrize("mouth,expected", [
    ({"audio": "d.wav", "cues": [[1, 3]]}, "sakuga.mouth has both cues and audio"),
    ({"audio": " "}, "sakuga.mouth.audio is empty"),
    ({"audio": 3}, "sakuga.mouth.audio is 3, expected a string"),
    ({"audio_offset": 100}, "sakuga.mouth.audio_offset is 100; give frames"),
    ({"audio_offset": 1.5}, "sakuga.mouth.audio_offset is 1.5, expected an integer"),
    ({"audio_thresholds": {"mid": 0.7, "open": 0.6}}, "mid 0.7 is not below open 0.6"),
    ({"audio_thresholds": {"speech_on": 0.1}}, "speech_off 0.12 is above speech_on 0.1"),
    ({"audio_thresholds": {"open": 1.5}}, "sakuga.mouth.audio_thresholds.open is 1.5"),
    ({"audio_thresholds": {"gap": -1}}, "sakuga.mouth.audio_thresholds.gap is negative"),
    ({"audio_thresholds": {"opne": 0.5}}, "unknown field 'opne'; did you mean 'open'?"),
    ({"phase": "bdy"}, "sakuga.mouth.phase is 'bdy', expected one of speech, body; did you "
                       "mean 'body'?"),
    ({"phase": 1}, "sakuga.mouth.phase is 1, expected a string"),
])
def test_bad_audio_settings_are_one_line_errors(tmp_path, mouth, expected):
    path = _mini_shot(tmp_path, mouth)
    with pytest.raises((SettingsError, SchemaError)) as info:
        load_shot(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(path)) and expected in msg, msg


def test_bad_audio_flags(tmp_path, capsys):
    with pytest.raises(SettingsError, match="--audio-offset 48: give frames"):
        apply_overrides(load_shot(TALK).settings, audio_offset=48)
    _, _, shot = mini_character(tmp_path / "rig")
    assert main(["plan", str(shot), "--audio", str(DIALOGUE), "--audio-offset", "99"]) == 2
    assert "--audio-offset 99" in capsys.readouterr().err
    with pytest.raises(SettingsError, match="--mouth-phase 'bdy': give one of speech, body"):
        apply_overrides(load_shot(TALK).settings, mouth_phase="bdy")
    with pytest.raises(SystemExit) as info:  # argparse's own one-line error
        main(["plan", str(shot), "--mouth-phase", "sound"])
    assert info.value.code == 2 and "invalid choice: 'sound'" in capsys.readouterr().err
    # the flag reaches the plan
    assert apply_overrides(load_shot(TALK).settings, mouth_phase="speech").mouth.phase == "speech"
    assert load_shot(TALK).settings.mouth.phase == "body"  # the default


def test_cli_plan_reports_the_audio():
    code, out, err = run("plan", "rigs/hana/talk.shot.json")
    assert code == 0, err
    doc = json.loads(out)
    a = doc["summary"]["audio"]
    assert a["file"] == "rigs/hana/dialogue.wav"
    assert a["format"] == "PCM 16-bit, mono, 16000 Hz"
    assert a["duration_s"] == 4.5 and a["shot_duration_s"] == pytest.approx(101 / 24, abs=1e-4)
    assert "0.29 s longer than the shot" in a["coverage"] and "ignored" in a["coverage"]
    assert a["offset_frames"] == 1 and a["offset"] == "the mouth leads the sound by 1 frame"
    assert a["thresholds"]["speech_on"] == 0.25 and a["thresholds"]["gap"] == 0
    assert len(a["speech_ranges"]) >= 2
    assert doc["summary"]["speech_ranges"]["mouth_open"] == a["speech_ranges"]
    assert [r[0] - 1 for r in a["speech_ranges_audio"]] == [r[0] for r in a["speech_ranges"]]
    assert doc["settings"]["mouth"]["audio"] == "rigs/hana/dialogue.wav"
    shapes = [f["mouth_open"]["shape"] for f in doc["frames"]]
    assert {"closed", "mid", "open"} == set(shapes)
    for h in a["holds"]:
        assert set(shapes[h["frames"][0]:h["frames"][1] + 1]) == {h["shape"]}
    # the flag overrides the shot: an offset of 2 moves every range one frame earlier
    code, out2, err = run("plan", "rigs/hana/talk.shot.json", "--audio-offset", "2")
    assert code == 0, err
    ranges2 = json.loads(out2)["summary"]["audio"]["speech_ranges"]
    assert [r[0] for r in ranges2] == [r[0] - 1 for r in a["speech_ranges"]]


def test_a_motion_without_a_mouth_channel_talks_from_the_audio(tmp_path):
    rig_path, motion_path, shot = mini_character(tmp_path / "rig")
    doc = json.loads(motion_path.read_text())
    doc["channels"] = [c for c in doc["channels"] if c.get("parameter") != "mouth_open"]
    write_json(motion_path, doc)
    wav = write_wav(tmp_path / "d.wav", bursts(16000, 1.0, [(0.25, 0.6, 0.9)]), 16000)
    rig = open_rig(rig_path)
    settings = apply_overrides(load_shot(shot).settings, audio=wav, audio_offset=0)
    plan = plan_for("m", rig, load_motion(motion_path, rig),
                    apply_overrides(settings, mouth_phase="speech"))
    mouth = [c for c in plan.channels if c.role == "mouth"]
    assert len(mouth) == 1 and first_open(mouth[0].shapes) == 6
    assert set(mouth[0].values) <= {0.0, 0.5, 1.0}  # the parameter's range
    # the body phase (the default) may move the onset to a body drawing a frame away
    plan = plan_for("m", rig, load_motion(motion_path, rig), settings)
    shapes = [c for c in plan.channels if c.role == "mouth"][0].shapes
    assert abs(first_open(shapes) - 6) <= 1 and plan.time_map.starts[first_open(shapes)]


# ---------------------------------------------------------------------------
# movie and graphs


def _mini_with_audio(tmp_path, duration=1.0):
    _, _, shot_path = mini_character(tmp_path / "rig")
    wav = write_wav(tmp_path / "talk.wav",
                    bursts(22050, duration, [(0.1, 0.4, 0.9), (0.5, 0.8, 0.4)]), 22050)
    shot = load_shot(shot_path)
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    settings_ = apply_overrides(shot.settings, audio=wav)
    plan = plan_for(shot.name, rig, motion, settings_)
    smooth = build_plan(shot.name, rig, motion, apply_overrides(settings_, smooth=True))
    return rig, motion, plan, smooth, wav


def _probe(path: Path) -> str:
    exe = movie.ffmpeg_exe()
    return subprocess.run([exe, "-hide_banner", "-i", str(path)], capture_output=True,
                          text=True).stderr


def _audio_seconds(path: Path) -> float:
    exe = movie.ffmpeg_exe()
    err = subprocess.run([exe, "-hide_banner", "-i", str(path), "-map", "0:a", "-f", "null",
                          "-"], capture_output=True, text=True).stderr
    h, m, s = re.findall(r"time=(\d+):(\d+):([\d.]+)", err)[-1]
    return int(h) * 3600 + int(m) * 60 + float(s)


@pytest.mark.skipif(movie.ffmpeg_exe() is None, reason="no ffmpeg")
@pytest.mark.parametrize("duration", [1.0, 0.6, 2.5])  # the same, shorter, longer than the shot
def test_the_preview_movie_carries_the_dialogue(tmp_path, duration):
    rig, _, plan, smooth, wav = _mini_with_audio(tmp_path, duration)
    result = movie.write_movie(rig, plan, smooth, tmp_path / "m.mp4", scale=1.0)
    info = _probe(result.path)
    assert re.search(r"Stream #0:\d.*Audio: aac", info), info
    assert re.search(r"Stream #0:\d.*Video: h264", info)
    assert result.audio == wav and "with the audio of talk.wav" in result.line()
    assert _audio_seconds(result.path) == pytest.approx(24 / 24, abs=0.07)  # trimmed / padded
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.skipif(movie.ffmpeg_exe() is None, reason="no ffmpeg")
def test_no_audio_no_audio_stream_and_gif_says_it_has_no_sound(tmp_path):
    rig, motion, plan, smooth, _ = _mini_with_audio(tmp_path)
    quiet = build_plan("mini", rig, motion, dataclasses.replace(plan.settings,
                                                                mouth=MouthSettings()))
    result = movie.write_movie(rig, quiet, smooth, tmp_path / "q.mp4", scale=1.0)
    assert "Audio:" not in _probe(result.path) and result.audio is None
    gif = movie.write_movie(rig, plan, smooth, tmp_path / "m.gif", scale=1.0)
    assert gif.audio is None and "has no sound" in gif.note


def test_the_mouth_graph_shows_the_audio_envelope(tmp_path):
    rig, motion, plan, _, _ = _mini_with_audio(tmp_path)
    paths = graphs.write_graphs(plan, motion, tmp_path / "g", rig=rig)
    sizes = {}
    for p in paths:
        with Image.open(p) as im:
            sizes[p.name] = im.size
    assert sizes["mini_mouth.png"] == graphs.figure_size_px(2)  # the mouth and the dialogue
    assert sizes["mini_eyes.png"] == graphs.figure_size_px(1)  # issue 18: eyes in sync, one row
    with Image.open(tmp_path / "g" / "mini_mouth.png") as im:
        lower = np.asarray(im.convert("RGB"))[im.size[1] // 2:]
    # the envelope's grey fill and the hold-loudness bars are drawn in the lower row
    grey = np.all(np.abs(lower.astype(int) - [215, 215, 215]) < 12, axis=-1)
    brown = np.all(np.abs(lower.astype(int) - [181, 101, 29]) < 30, axis=-1)
    assert grey.sum() > 500 and brown.sum() > 100


# ---------------------------------------------------------------------------
# the sample


def test_the_sample_dialogue_is_small_and_regenerates(tmp_path):
    wav = read_wav(DIALOGUE)
    assert (wav.rate, wav.channels, wav.bits, wav.encoding) == (16000, 1, 16, "pcm")
    assert wav.duration >= 101 / 24 and DIALOGUE.stat().st_size < 200_000
    spec = importlib.util.spec_from_file_location("make_dialogue",
                                                  ROOT / "rigs" / "hana" / "make_dialogue.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["-o", str(tmp_path / "again.wav")])
    again = read_wav(tmp_path / "again.wav")
    assert np.max(np.abs(again.samples - wav.samples)) <= 2 / 32768


@pytest.mark.parametrize("bits", [8, 16, 24, 32])
def test_pcm_codes_decode_to_their_value_at_every_edge(tmp_path, bits):
    """Every edge of a PCM width (the most negative code, -1, 0, 1, the most positive, and
    the codes beside the sign bit's) decodes to ``code / 2 ** (bits - 1)`` exactly: the most
    negative code is -1.0, never +1.0; 8-bit is unsigned about 128 (the codes written out
    byte by byte here, not by an encoder)."""
    full = 2 ** (bits - 1)
    codes = sorted({-full, -full + 1, -full + 2, -2, -1, 0, 1, 2, full // 2, full - 2, full - 1})
    if bits == 8:
        data = bytes(c + 128 for c in codes)
    else:
        data = b"".join(c.to_bytes(bits // 8, "little", signed=True) for c in codes)
    body = fmt_chunk(PCM, 1, 8000, bits) + chunk(b"data", data)
    path = tmp_path / "edges.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WAVE" + body)
    got = read_wav(path).samples
    assert got.tolist() == [c / full for c in codes]
    assert got[0] == -1.0 and got[-1] == (full - 1) / full


@pytest.mark.parametrize("rate", [16000, 22050, 44100, 7919])
def test_the_fine_envelope_is_the_rms_of_each_eighth_of_a_frame(tmp_path, rate):
    """The graphs' fine envelope: bin ``b`` is the RMS of samples ``[round((b / FINE - 1/2)
    rate / 24), round(((b + 1) / FINE - 1/2) rate / 24))`` (half up; silence outside the
    shot's sound), on the speech scale; the edges computed here in exact fractions."""
    from fractions import Fraction
    import math

    n = 30
    x = bursts(rate, 1.5, [(0.3, 0.7, 0.8), (0.9, 1.1, 0.3)])
    x += np.random.default_rng(rate).normal(0.0, 0.002, x.size)
    wav = read_wav(write_wav(tmp_path / "f.wav", x, rate, "float64"))
    a = audio.analyse_speech(wav, n)
    assert a.level > 0 and a.fine.shape == (n * audio.FINE,)
    shot = wav.samples[:math.floor(Fraction(n * rate, 24) + Fraction(1, 2))]

    def edge(b):
        return math.floor((Fraction(b, audio.FINE) - Fraction(1, 2)) * rate / 24 + Fraction(1, 2))

    ref = []
    for b in range(n * audio.FINE):
        s0, s1 = edge(b), edge(b + 1)
        inside = shot[max(s0, 0):max(min(s1, shot.size), 0)]
        ref.append(math.sqrt(float(np.sum(inside ** 2)) / max(s1 - s0, 1)))
    np.testing.assert_allclose(a.fine, a.normalise(np.array(ref)), rtol=1e-9, atol=1e-8)  # sums
    assert a.fine.max() > 0.5


@pytest.mark.parametrize("rate,first", [(16000, 0), (22050, -2), (44100, 3), (8000, -1)])
def test_the_sustained_envelope_is_its_opening_written_out(rate, first):
    """`sustained`, from its docstring: sub-window ``b`` is samples ``[round((b / SUB - 1/2)
    rate / 24), round(((b + 1) / SUB - 1/2) rate / 24))`` (half up, exact fractions here;
    silence outside the clip), its mean square opened by runs of SUSTAIN_BINS (a sub-window
    keeps the largest minimum of the runs it lies in), a frame the RMS of its SUB opened
    sub-windows. Bursts of 1 to 9 sub-windows, some on frame boundaries."""
    from fractions import Fraction
    import math

    rng = np.random.default_rng(rate)
    x = rng.normal(0.0, 0.003, int(rate * 1.2))
    sub = rate / 96.0
    for start, length, amp in [(20, 1, 0.9), (37, 3, 0.5), (50, 5, 0.7), (61, 6, 0.4),
                               (80, 9, 0.8), (95, 2, 0.6), (3, 7, 0.3)]:
        a = int(round(start * sub))
        x[a:a + int(round(length * sub))] += amp * np.sin(np.arange(int(round(length * sub))))
    frames = np.arange(first, first + 28)
    got = audio.sustained(x, rate, frames)
    S, SUB = audio.SUSTAIN_BINS, audio.SUB

    def edge(b):
        return math.floor((Fraction(b, SUB) - Fraction(1, 2)) * rate / 24 + Fraction(1, 2))

    def ms(b):
        s0, s1 = edge(b), edge(b + 1)
        inside = x[max(s0, 0):max(min(s1, x.size), 0)]
        return float(np.sum(inside ** 2)) / max(s1 - s0, 1)

    cache = {}
    for f, value in zip(frames, got):
        opened = []
        for b in range(SUB * f, SUB * f + SUB):
            best = 0.0
            for j in range(b - S + 1, b + 1):
                run = [cache.setdefault(k, ms(k)) for k in range(j, j + S)]
                best = max(best, min(run))
            opened.append(best)
        assert value == pytest.approx(math.sqrt(sum(opened) / SUB), rel=1e-9, abs=1e-9), f
    assert got.max() > 0.2


def _speech_reference(env, on, off, gap, min_frames, back):
    """find_speech from its docstring, written another way: each range grows from a frame
    >= on forwards while >= off (and, with back, backwards over frames >= off no earlier range
    holds); ranges at most ``gap`` frames apart are joined; short ones are dropped."""
    n = len(env)
    held = [False] * n
    i = 0
    while i < n:
        if env[i] >= on and not held[i]:
            e = i
            while e + 1 < n and env[e + 1] >= off:
                e += 1
            s = i
            if back:
                while s - 1 >= 0 and not held[s - 1] and env[s - 1] >= off:
                    s -= 1
            for k in range(s, e + 1):
                held[k] = True
            i = e + 1
        else:
            i += 1
    import itertools

    runs, at = [], 0
    for on_, group in itertools.groupby(held):
        length = len(list(group))
        if on_ and runs and at - runs[-1][1] - 1 <= gap:
            runs[-1] = (runs[-1][0], at + length - 1)
        elif on_:
            runs.append((at, at + length - 1))
        at += length
    return [(s, e) for s, e in runs if e - s + 1 >= min_frames]


def test_find_speech_is_its_rule_on_envelopes_full_of_ties():
    """On 3000 envelopes whose values are the thresholds themselves, just either side of them,
    0 and 1 (every tie of >= against >), for every gap, minimum length and reach back."""
    on, off = 0.25, 0.125
    values = [0.0, off - 1e-9, off, off + 1e-9, on - 1e-9, on, on + 1e-9, 1.0]
    rng = np.random.default_rng(31)
    seen = set()
    for trial in range(3000):
        n = int(rng.integers(1, 14))
        env = [values[v] for v in rng.integers(0, len(values), n)]
        gap, min_frames, back = int(rng.integers(0, 3)), int(rng.integers(1, 4)), bool(trial % 2)
        want = _speech_reference(env, on, off, gap, min_frames, back)
        got = find_speech(np.array(env), on, off, gap, min_frames, back=back)
        assert got == want, (env, gap, min_frames, back)
        seen.add(len(want))
    assert seen >= {0, 1, 2, 3}


def test_the_speech_level_gates_at_minus_60_dbfs_and_6_db_above_the_floor():
    """Exactly at the gates (the dB figures converted by hand): a loudest frame of -60 dBFS
    (RMS 0.001) is speech, a hair below it silence; voiced frames are those at least 6 dB
    (x 1.99526) above the floor."""
    from sakuga_render.audio import speech_level

    assert speech_level(np.full(5, 0.001)) == 0.001
    assert speech_level(np.full(5, 0.000999)) == 0.0
    floor = 0.01  # 6 dB above: 0.0199526
    assert speech_level(np.array([0.0199] * 20 + [0.0201]), floor) == pytest.approx(0.0201)
    assert speech_level(np.full(8, 0.0199), floor) == 0.0  # nothing 6 dB above the floor
    assert speech_level(np.array([0.01996] * 3), floor) == pytest.approx(0.01996)


@pytest.mark.parametrize("seconds", [3.0, 23000 / 16000])  # frame 34's window ends at 23000
def test_the_noise_floor_is_the_10th_percentile_of_the_frames_inside_the_clip(tmp_path, seconds):
    """The floor: the 10th percentile of the RMS of the frames whose whole window (half a frame
    either side) lies inside the clip (not frame 0, not a frame past its end), windows in exact
    fractions here; a clip shorter than the shot is silence after its end."""
    from fractions import Fraction
    import math

    rate, n = 16000, 48
    rng = np.random.default_rng(int(seconds * 10))
    x = rng.normal(0, 1, int(rate * seconds)) * np.repeat(rng.uniform(0.001, 0.02, 200),
                                                          int(rate / 24))[:int(rate * seconds)]
    x[int(0.5 * rate):int(0.8 * rate)] += 0.5 * np.sin(np.arange(int(0.3 * rate)) * 0.1)
    wav = read_wav(write_wav(tmp_path / "n.wav", x, rate, "float64"))
    a = audio.analyse_speech(wav, n)

    def edge(half_frames):
        return math.floor(Fraction(half_frames * rate, 48) + Fraction(1, 2))

    rms = []
    for i in range(n):
        s0, s1 = edge(2 * i - 1), edge(2 * i + 1)
        if s0 >= 0 and s1 <= wav.samples.size:
            rms.append(math.sqrt(float(np.sum(wav.samples[s0:s1] ** 2)) / (s1 - s0)))
    assert len(rms) == (n - 1 if seconds > 2 else 34)
    assert a.level > 4 * a.floor > 0
    assert a.floor == pytest.approx(float(np.percentile(rms, 10.0)), rel=1e-9)


def test_an_extensible_format_chunk_longer_than_40_bytes_is_read(tmp_path):
    """WAVE_FORMAT_EXTENSIBLE with bytes after its 40 (a larger cbSize) is still PCM."""
    head = struct.pack("<HHIIHH", 0xFFFE, 1, 8000, 16000, 2, 16)
    head += struct.pack("<HHI", 24, 16, 0x4) + struct.pack("<H", PCM) + GUID_TAIL + b"\0\0"
    body = chunk(b"fmt ", head) + chunk(b"data", encode(np.array([0.5, -0.25, 0.0]), PCM, 16))
    path = tmp_path / "x.wav"
    path.write_bytes(b"RIFF" + struct.pack("<I", 4 + len(body)) + b"WAVE" + body)
    wav = read_wav(path)
    assert (wav.rate, wav.bits, wav.encoding) == (8000, 16, "pcm")
    assert wav.samples.tolist() == [0.5, -0.25, 0.0]
