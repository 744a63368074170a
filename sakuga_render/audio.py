"""Dialogue audio: reading a WAV and finding its speech for the mouth (口パク).

The paper's mouth is random; its future work asks for consistency with the
voice. This module reads a dialogue recording and analyses it: its noise
floor and speech level, the loudness per frame and the speech ranges
(:func:`analyse_speech`, a :class:`SpeechAnalysis`). The mouth's holds and
shapes are chosen from that analysis by `sakuga_render.face.mouth`, under
the anime rules of ``docs/timing-model.md``, Mouth. ``docs/audio.md``
explains the design; in short:

* **Reading** (:func:`read_wav`): RIFF/WAVE, PCM 8/16/24/32-bit integer or
  32/64-bit IEEE float, plain or ``WAVE_FORMAT_EXTENSIBLE``, mono or stereo
  (mixed to mono), any sample rate from 1000 Hz. Anything else (ADPCM,
  mu-law, 12-bit, more than two channels, a truncated file ...) is one
  :class:`AudioError` line naming the file, what is wrong and the fix.
* **Envelope** (:func:`sustained`): the RMS of the 1/24 s window centred on
  each frame's time ``i / 24`` after a 62.5 ms morphological opening of its
  1/96 s sub-windows, so clicks and pops (inside a window or straddling two)
  do not count (samples outside the clip are silence; the sound after the
  shot's end, ``n_frames / 24`` s, is ignored).
* **Levels**: the **noise floor** (:func:`noise_floor`, the 10th percentile
  of the frames' RMS) and the **speech level** (:func:`speech_level`, the
  95th percentile of the voiced frames' sustained RMS, which no transient
  can move); loudness is normalised to 0 at the floor and 1 at the speech
  level, and the thresholds are fractions of that span.
* **Speech ranges** (:func:`find_speech`): hysteresis on both sides, a range
  is found where the loudness reaches ``speech_on`` and spans the frames
  around it at or above ``speech_off``; gaps of at most ``gap`` frames
  (default 0) are joined.
* **Offset**: the mouth drawing leads the sound by ``offset`` frames
  (default 1): mouth frame ``m`` shows the sound heard at frame
  ``m + offset``, so a burst starting at ``t`` seconds opens the mouth at
  frame ``round(24 t) - offset`` (clamped to the shot). A negative offset
  makes the mouth lag.
* **Loudness** (:meth:`SpeechAnalysis.loudness`): the normalised sustained
  RMS of the sound a stretch of mouth frames shows (what
  `sakuga_render.face.mouth` picks a hold's shape from).
"""

from __future__ import annotations

import math
import struct
import wave
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import checks
from .errors import SakugaError, SettingsError
from .timebase import FPS

__all__ = [
    "FPS",
    "AudioError",
    "Wav",
    "read_wav",
    "write_pcm16",
    "AudioThresholds",
    "frame_envelope",
    "find_speech",
    "SpeechAnalysis",
    "analyse_speech",
    "shot_samples",
    "MIN_RATE",
    "MAX_OFFSET",
    "SILENCE_DBFS",
    "VOICED_DB",
    "LOUD_PERCENTILE",
    "MIN_SPEECH_FRAMES",
    "FLOOR_PERCENTILE",
    "FLOOR_MARGIN_DB",
    "FLOOR_MIN_FRAMES",
    "SUB",
    "SUSTAIN_BINS",
    "sustained",
    "noise_floor",
    "speech_level",
    "FINE",
]

#: The lowest sample rate read (a 1/24 s frame then holds at least 41 samples).
MIN_RATE = 1000
#: ``|audio_offset|`` at most one second: a larger number is usually milliseconds.
MAX_OFFSET = checks.MAX_AUDIO_OFFSET
#: A clip whose loudest frame is below this is silent (the mouth stays closed).
SILENCE_DBFS = -60.0
#: Voiced frames: within this many dB of the loudest frame (and above SILENCE_DBFS).
VOICED_DB = 20.0
#: The loud level is this percentile of the voiced frames' RMS.
LOUD_PERCENTILE = 95.0
#: :func:`find_speech`'s default: ranges shorter than this are dropped (the audio mouth
#: instead needs sustained energy, :data:`SUSTAIN_BINS`, and keeps shorter ranges).
MIN_SPEECH_FRAMES = 2
#: The noise floor is this percentile of the frames' RMS (frames inside the clip).
FLOOR_PERCENTILE = 10.0
#: The floor is only estimated from a clip of at least this many frames (1 s) inside the shot.
FLOOR_MIN_FRAMES = 24
#: Voiced frames are at least this many dB above the noise floor.
FLOOR_MARGIN_DB = 6.0
#: Sub-windows per frame of the sustained envelope (1/96 s, 10.4 ms).
SUB = 4
#: Energy must stay up for this many sub-windows (62.5 ms) to count: shorter bursts
#: (clicks, pops, lip smacks), wherever they fall against the frame windows, are removed.
SUSTAIN_BINS = 6
#: Bins per frame of the fine envelope drawn in the motion graphs.
FINE = 8

_CONVERT = "convert it, e.g. ffmpeg -i IN -ac 1 -c:a pcm_s16le OUT.wav"
_REEXPORT = "re-export or re-copy the file"
_GUID_TAIL = b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
#: The names of the WAVE format tags a refused file is likely to carry (Microsoft's mmreg.h;
#: PCM 0x0001 and IEEE float 0x0003 are read, so they are never named in a refusal).
_FORMAT_NAMES = {
    0x0002: "Microsoft ADPCM", 0x0006: "A-law", 0x0007: "mu-law", 0x0011: "IMA ADPCM",
    0x0014: "G.723 ADPCM", 0x0031: "GSM 6.10", 0x0040: "G.721 ADPCM", 0x0050: "MPEG",
    0x0055: "MP3", 0x00FF: "AAC", 0x0161: "WMA", 0x2000: "AC-3", 0x674F: "Vorbis",
    0xF1AC: "FLAC",
}
_MAGIC = {b"OggS": "an Ogg file", b"fLaC": "a FLAC file", b"ID3": "an MP3 file",
          b"FORM": "an AIFF file", b"\xff\xfb": "an MP3 file", b"\xff\xf3": "an MP3 file",
          b"\xff\xf1": "an AAC file", b"\xff\xf9": "an AAC file"}


class AudioError(SakugaError):
    """A dialogue WAV cannot be used: missing, not a WAV, damaged, or an unsupported format."""


# ---------------------------------------------------------------------------
# reading


@dataclass(frozen=True)
class Wav:
    """A decoded WAV: the mono mix in ``[-1, 1]`` (float64) and what the file holds.

    Attributes
    ----------
    path : Path
    rate : int
        Samples per second.
    channels : int
        Channels in the file (1 or 2; ``samples`` is their mean).
    bits : int
        Bits per sample of the container (8, 16, 24, 32 or 64).
    encoding : str
        ``"pcm"`` (integers) or ``"float"``.
    samples : numpy.ndarray
        One float64 per sample frame; PCM is scaled by ``2**(bits-1)`` (8-bit
        is unsigned, offset 128), float is taken as is.
    """

    path: Path
    rate: int
    channels: int
    bits: int
    encoding: str
    samples: np.ndarray = field(repr=False, compare=False)

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return len(self.samples) / self.rate

    def describe(self) -> str:
        """``"PCM 16-bit, mono, 16000 Hz"``."""
        kind = "PCM" if self.encoding == "pcm" else "float"
        chans = {1: "mono", 2: "stereo"}.get(self.channels, f"{self.channels} channels")
        return f"{kind} {self.bits}-bit, {chans}, {self.rate} Hz"


def _fail(path: Path, message: str) -> AudioError:
    return AudioError(message, file=path)


def _chunk_name(cid: bytes) -> str:
    return cid.decode("latin-1")


def read_wav(path: str | Path) -> Wav:
    """Read a dialogue WAV and mix it to mono.

    Supported: RIFF/WAVE with format tag 1 (PCM: 8-bit unsigned, 16, 24 or
    32-bit signed little-endian), 3 (IEEE float, 32 or 64-bit) or 0xFFFE
    (``WAVE_FORMAT_EXTENSIBLE`` whose sub-format is PCM or float); one or two
    channels; a sample rate of at least :data:`MIN_RATE`. Chunks other than
    ``fmt `` and ``data`` (``LIST``, ``fact``, ``bext``, ``cue `` ...) are
    skipped, in any order. The RIFF size field is not trusted (many writers
    get it wrong); a chunk that runs past the end of the file is.

    Raises
    ------
    AudioError
        One line naming the file, what is wrong and the fix, e.g.
        ``talk.wav: format mu-law (format tag 7) is not supported (PCM 8/16/24/32-bit
        or float 32/64-bit); convert it, e.g. ffmpeg -i IN -ac 1 -c:a pcm_s16le OUT.wav``.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise _fail(path, "audio file not found; check the path (sakuga.mouth.audio is "
                    "relative to the shot file, --audio to the current folder)") from None
    except IsADirectoryError:
        raise _fail(path, "is a folder, expected a WAV file") from None
    except OSError as exc:
        raise _fail(path, f"cannot read: {exc.strerror or exc}; check the file's "
                    "permissions") from None

    head = data[:4]
    if len(data) < 12 or head != b"RIFF" or data[8:12] != b"WAVE":
        if head in (b"RF64", b"BW64"):
            raise _fail(path, f"is an {head.decode()} WAV (the over-4-GB variant), not "
                        f"supported; {_CONVERT}")
        if head == b"RIFX":
            raise _fail(path, f"is a big-endian RIFX WAV, not supported; {_CONVERT}")
        if head == b"RIFF" and len(data) >= 12:
            raise _fail(path, f"is a RIFF file of type '{_chunk_name(data[8:12])}', not WAVE; "
                        f"give a WAV file, or {_CONVERT}")
        if head == b"RIFF" or (len(data) < 12 and b"RIFF".startswith(head) and head):
            raise _fail(path, f"truncated: {len(data)} bytes, shorter than a WAV header; "
                        f"{_REEXPORT}")
        if not data:
            raise _fail(path, "is empty (0 bytes): not a WAV file; " + _REEXPORT)
        what = next((name for magic, name in _MAGIC.items() if data.startswith(magic)), None)
        if what is not None:
            raise _fail(path, f"is {what}, not a WAV; {_CONVERT}")
        raise _fail(path, f"not a WAV file (no RIFF/WAVE header); give a PCM or float WAV, or "
                    f"{_CONVERT}")

    fmt: bytes | None = None
    body: tuple[int, int] | None = None
    pos, end = 12, len(data)
    while pos + 8 <= end:
        cid = data[pos:pos + 4]
        size = int.from_bytes(data[pos + 4:pos + 8], "little")
        start = pos + 8
        available = end - start
        if size > available:
            if cid == b"data":
                raise _fail(path, f"truncated: the data chunk declares {size} bytes but only "
                            f"{available} follow; {_REEXPORT}")
            raise _fail(path, f"truncated: chunk '{_chunk_name(cid)}' at byte {pos} declares "
                        f"{size} bytes but only {available} follow; {_REEXPORT}")
        if cid == b"fmt ":
            fmt = data[start:start + size]
        elif cid == b"data":
            body = (start, size)
        if fmt is not None and body is not None:
            break  # the audio is whole: what follows (even a damaged chunk) is not read
        pos = start + size + (size & 1)
    if fmt is None:
        raise _fail(path, "has no 'fmt ' chunk: a damaged or truncated WAV; " + _REEXPORT)
    if body is None:
        raise _fail(path, "has no 'data' chunk (no audio): a damaged or truncated WAV; "
                    + _REEXPORT)
    if len(fmt) < 16:
        raise _fail(path, f"the 'fmt ' chunk is {len(fmt)} bytes, a WAV needs at least 16; "
                    + _REEXPORT)

    tag, channels, rate, _byte_rate, block_align, bits = struct.unpack("<HHIIHH", fmt[:16])
    kind = f"format tag {tag}"
    if tag == 0xFFFE:
        if len(fmt) < 40:
            raise _fail(path, f"the extensible 'fmt ' chunk is {len(fmt)} bytes, expected 40; "
                        + _REEXPORT)
        guid = fmt[24:40]
        if guid[2:] != _GUID_TAIL:
            raise _fail(path, f"extensible sub-format {guid.hex()} is not PCM or float; "
                        + _CONVERT)
        (tag,) = struct.unpack_from("<H", guid)
        kind = f"extensible sub-format {tag}"
    if tag not in (1, 3):
        name = _FORMAT_NAMES.get(tag, "unknown")
        raise _fail(path, f"format {name} ({kind}) is not supported (PCM 8/16/24/32-bit or "
                    f"float 32/64-bit); {_CONVERT}")
    encoding = "pcm" if tag == 1 else "float"
    if channels == 0:
        raise _fail(path, "has 0 channels: a damaged header; " + _REEXPORT)
    if channels > 2:
        raise _fail(path, f"has {channels} channels; give a mono or stereo dialogue track "
                    "(e.g. ffmpeg -i IN -ac 1 -c:a pcm_s16le OUT.wav, or pick the dialogue "
                    "channel with -af pan)")
    if rate == 0:
        raise _fail(path, "has a sample rate of 0 Hz: a damaged header; " + _REEXPORT)
    if rate < MIN_RATE:
        raise _fail(path, f"has a sample rate of {rate} Hz, below {MIN_RATE} Hz; resample it, "
                    "e.g. ffmpeg -i IN -ar 16000 -c:a pcm_s16le OUT.wav")
    if encoding == "pcm" and bits not in (8, 16, 24, 32):
        raise _fail(path, f"{bits}-bit PCM is not supported (8, 16, 24 or 32-bit); " + _CONVERT)
    if encoding == "float" and bits not in (32, 64):
        raise _fail(path, f"{bits}-bit float is not supported (32 or 64-bit); " + _CONVERT)
    width = bits // 8
    if block_align != channels * width:
        raise _fail(path, f"block align is {block_align} bytes, but {channels} channel(s) of "
                    f"{bits}-bit samples need {channels * width}: a damaged header; "
                    + _REEXPORT)
    start, size = body
    if size % block_align:
        raise _fail(path, f"truncated: the data chunk ({size} bytes) ends inside a sample frame "
                    f"of {block_align} bytes; {_REEXPORT}")

    count = size // width
    if encoding == "float":
        x = np.frombuffer(data, dtype="<f4" if bits == 32 else "<f8", count=count,
                          offset=start).astype(np.float64)
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise _fail(path, f"sample frame {int(bad[0]) // channels} is not a finite number "
                        "(NaN or infinity); fix or re-export the file")
    elif bits == 8:
        x = (np.frombuffer(data, dtype=np.uint8, count=count, offset=start)
             .astype(np.float64) - 128.0) / 128.0
    elif bits == 16:
        x = np.frombuffer(data, dtype="<i2", count=count, offset=start) / 32768.0
    elif bits == 24:
        b = np.frombuffer(data, dtype=np.uint8, count=size, offset=start).reshape(count, 3)
        v = b[:, 0].astype(np.int32) | (b[:, 1].astype(np.int32) << 8) | (
            b[:, 2].astype(np.int32) << 16)
        v = np.where(v >= 1 << 23, v - (1 << 24), v)
        x = v / float(1 << 23)
    else:
        x = np.frombuffer(data, dtype="<i4", count=count, offset=start) / float(1 << 31)
    x = np.asarray(x, dtype=np.float64)
    if channels > 1:
        x = x.reshape(-1, channels).mean(axis=1)
    x.setflags(write=False)
    return Wav(path, int(rate), int(channels), int(bits), encoding, x)


def write_pcm16(path: str | Path, samples: np.ndarray, rate: int) -> None:
    """Write mono ``samples`` (float, clipped to ``[-1, 1]``) as a 16-bit PCM WAV."""
    x = np.clip(np.asarray(samples, dtype=np.float64), -1.0, 1.0)
    pcm = np.round(x * 32767.0).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(rate))
        w.writeframes(pcm.tobytes())


def shot_samples(wav: Wav, n_frames: int) -> np.ndarray:
    """The mono samples of exactly the shot's length, ``round(n_frames * rate / 24)``: the
    audio cut after the shot's end, or padded with silence when it is shorter."""
    x = np.zeros(int(_sample_at(2 * int(n_frames), wav.rate)))
    kept = wav.samples[:len(x)]
    x[:len(kept)] = kept
    return x


# ---------------------------------------------------------------------------
# envelope and speech


@dataclass(frozen=True)
class AudioThresholds:
    """The audio mouth's thresholds, as fractions of the way from the clip's noise floor to
    its speech level (in RMS): a threshold ``t`` is the RMS ``floor + t * (level - floor)``.

    Attributes
    ----------
    speech_on : float
        A speech range starts at a frame whose sustained envelope reaches this (0.25).
    speech_off : float
        ... and ends before the first frame below this (0.12), ``<= speech_on``.
    mid : float
        A hold quieter than this is closed (0.30).
    open : float
        A hold at least this loud is open (0.60), ``> mid``; between: mid.
    gap : int or None
        Silences of at most this many frames inside speech are joined into one
        range (the mouth keeps flapping over them). None: 0, no joining; pauses
        follow the pause rule of :func:`sakuga_render.face.mouth.mouth_holds`.
    """

    speech_on: float = 0.25
    speech_off: float = 0.12
    mid: float = 0.30
    open: float = 0.60
    gap: int | None = None

    def check(self) -> AudioThresholds:
        """Raise `SettingsError` unless ``0 < speech_off <= speech_on < 1``, ``0 < mid < open
        < 1`` and ``gap >= 0``; return self."""
        for name in ("speech_on", "speech_off", "mid", "open"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v) and 0.0 < v < 1.0):
                raise SettingsError(f"audio threshold {name} is {v!r}, expected a fraction of "
                                    "the way from the noise floor to the speech level, "
                                    "strictly between 0 and 1")
        if self.speech_off > self.speech_on:
            raise SettingsError(f"audio threshold speech_off {self.speech_off:g} is above "
                                f"speech_on {self.speech_on:g}; the hysteresis needs off <= on")
        if self.mid >= self.open:
            raise SettingsError(f"audio threshold mid {self.mid:g} is not below open "
                                f"{self.open:g}; give mid < open")
        if self.gap is not None and not (checks.is_int(self.gap) and int(self.gap) >= 0):
            raise SettingsError(f"audio threshold gap is {self.gap!r}, expected an integer "
                                ">= 0 (frames of silence bridged inside speech)")
        return self

    def to_json(self) -> dict[str, Any]:
        return {"speech_on": self.speech_on, "speech_off": self.speech_off, "mid": self.mid,
                "open": self.open, "gap": self.gap}


def _sample_at(half_frames, rate: int, per: int = 1) -> np.ndarray:
    """The sample index of the time ``half_frames / (48 * per)`` s (in half frames, or in
    halves of a frame's ``per`` bins), rounded half up, in integers."""
    return (np.asarray(half_frames, dtype=np.int64) * int(rate) + 24 * per) // (48 * per)


class _Energy:
    """Sums of squares of a signal over any sample window; samples outside it are silence."""

    def __init__(self, x: np.ndarray):
        self.n = len(x)
        self.c = np.concatenate(([0.0], np.cumsum(np.square(x, dtype=np.float64))))

    def rms(self, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        s0 = np.asarray(s0, dtype=np.int64)
        s1 = np.asarray(s1, dtype=np.int64)
        a = np.clip(s0, 0, self.n)
        b = np.clip(s1, 0, self.n)
        e = np.maximum(self.c[b] - self.c[a], 0.0)
        return np.sqrt(e / np.maximum(s1 - s0, 1))


def frame_envelope(samples: np.ndarray, rate: int, frames: np.ndarray) -> np.ndarray:
    """The RMS of ``samples`` in the 1/24 s window centred on each frame's time ``i / 24``.

    Window of frame ``i``: samples ``[round((i - 1/2) rate / 24), round((i + 1/2) rate / 24))``;
    samples before 0 or after the end count as silence (the RMS divides by the
    window's full length).

    Examples
    --------
    >>> env = frame_envelope(np.ones(2400), 2400, np.arange(-1, 2))
    >>> [round(float(v), 3) for v in env]
    [0.0, 0.707, 1.0]
    """
    frames = np.asarray(frames, dtype=np.int64)
    energy = _Energy(np.asarray(samples, dtype=np.float64))
    return energy.rms(_sample_at(2 * frames - 1, rate), _sample_at(2 * frames + 1, rate))


def sustained(samples: np.ndarray, rate: int, frames: np.ndarray) -> np.ndarray:
    """The sustained envelope: each frame's RMS after removing every burst shorter than
    :data:`SUSTAIN_BINS` sub-windows (62.5 ms).

    The frame window of :func:`frame_envelope` is cut into :data:`SUB`
    sub-windows of 1/96 s; the sub-windows' mean squares go through a
    morphological opening of :data:`SUSTAIN_BINS` sub-windows (the running
    minimum over every run of that length, then the running maximum of those
    minima), so a sub-window keeps its energy only as far as it lies inside a
    run whose every sub-window is at least that loud. A click or a pop of a
    few milliseconds, inside one frame window or straddling two, is cut down
    to the level around it; a vowel keeps its level; the frame's value is the
    RMS of its opened sub-windows. ``frames`` must be consecutive.

    Examples
    --------
    A 4 ms click on the boundary of frames 11 and 12 leaves no trace:

    >>> x = np.zeros(24000); x[11460:11540] = 0.9
    >>> float(sustained(x, 24000, np.arange(24)).max())
    0.0
    """
    frames = np.asarray(frames, dtype=np.int64)
    if frames.size == 0:
        return np.zeros(0)
    pad = SUSTAIN_BINS
    b = np.arange(SUB * int(frames[0]) - pad, SUB * (int(frames[-1]) + 1) + pad + 1,
                  dtype=np.int64)
    # sub-window b covers [b / SUB - 1/2, (b + 1) / SUB - 1/2) frames, rounded half up
    edges = _sample_at(2 * b - SUB, rate, SUB)
    energy = _Energy(np.asarray(samples, dtype=np.float64))
    ms = np.square(energy.rms(edges[:-1], edges[1:]))
    runs = np.lib.stride_tricks.sliding_window_view(ms, SUSTAIN_BINS).min(axis=1)
    padded = np.concatenate([np.zeros(SUSTAIN_BINS - 1), runs, np.zeros(SUSTAIN_BINS - 1)])
    opened = np.lib.stride_tricks.sliding_window_view(padded, SUSTAIN_BINS).max(axis=1)
    opened = opened[:ms.size]
    inner = opened[pad:pad + SUB * frames.size].reshape(frames.size, SUB)
    return np.sqrt(inner.mean(axis=1))


def noise_floor(envelope: np.ndarray) -> float:
    """The noise floor: the :data:`FLOOR_PERCENTILE` th percentile of the frames' RMS.

    ``envelope`` holds the frames inside the clip (:func:`frame_envelope`).
    A low percentile is the level the recording falls back to between
    words: room tone, hiss, hum; 0.0 for a clip with digital silence.

    >>> noise_floor(np.array([0.01] * 3 + [0.5] * 17))
    0.01
    """
    env = np.asarray(envelope, dtype=np.float64)
    return float(np.percentile(env, FLOOR_PERCENTILE)) if env.size else 0.0


def speech_level(envelope: np.ndarray, floor: float = 0.0) -> float:
    """The clip's speech level: the 95th percentile of its voiced frames' sustained RMS.

    ``envelope`` is :func:`sustained` (bursts shorter than 62.5 ms already
    removed, so a pop or a click cannot move the level). Voiced frames are
    within :data:`VOICED_DB` dB of the loudest sustained frame and at least
    :data:`FLOOR_MARGIN_DB` dB above ``floor``. 0.0 (a silent clip) when the
    loudest sustained frame is below :data:`SILENCE_DBFS` or not that far above
    the floor (noise only).

    Examples
    --------
    >>> speech_level(np.array([0.0, 0.001, 0.5, 0.5, 0.5]))
    0.5
    >>> speech_level(np.array([0.1, 0.11, 0.12]), floor=0.1)
    0.0
    """
    env = np.asarray(envelope, dtype=np.float64)
    if env.size == 0:
        return 0.0
    peak = float(env.max())
    gate = max(peak * 10.0 ** (-VOICED_DB / 20.0), floor * 10.0 ** (FLOOR_MARGIN_DB / 20.0))
    if peak < 10.0 ** (SILENCE_DBFS / 20.0) or peak < gate:
        return 0.0
    return float(np.percentile(env[env >= gate], LOUD_PERCENTILE))


def find_speech(envelope: np.ndarray, on: float, off: float, gap: int,
                min_frames: int = MIN_SPEECH_FRAMES, *,
                back: bool = False) -> list[tuple[int, int]]:
    """Speech ranges of a normalised frame envelope: hysteresis, bridged gaps, no clicks.

    A range starts at a frame with ``envelope >= on`` and lasts while
    ``envelope >= off``; with ``back`` it also reaches back over the frames
    just before it that are ``>= off`` (the rise of a syllable: the hysteresis
    on both sides); two ranges separated by at most ``gap`` frames are
    joined; ranges shorter than ``min_frames`` are dropped.

    Returns
    -------
    list of (int, int)
        Inclusive ``(first, last)`` frames, in order.

    Examples
    --------
    >>> env = np.array([0, .3, .2, .13, .05, .5, .4, 0, 0, 0, 0, .9, 0, 0, .6, .6])
    >>> find_speech(env, on=0.25, off=0.12, gap=1)
    [(1, 6), (14, 15)]
    """
    env = np.asarray(envelope, dtype=np.float64)
    mask = np.zeros(env.size, dtype=bool)
    talking = False
    for i, v in enumerate(env):
        talking = v >= on if not talking else v >= off
        mask[i] = talking
        if back and talking:  # reaches back from a range's first frame (else i - 1 is held)
            j = i - 1
            while j >= 0 and not mask[j] and env[j] >= off:
                mask[j] = True
                j -= 1
    merged: list[tuple[int, int]] = []
    for s, e in checks.true_runs(mask):
        if merged and s - merged[-1][1] - 1 <= gap:
            merged[-1] = (merged[-1][0], e)
        else:
            merged.append((s, e))
    return [(s, e) for s, e in merged if e - s + 1 >= min_frames]


def normalise(v: np.ndarray, floor: float, level: float) -> np.ndarray:
    """RMS values ``v`` as fractions of the way from the noise ``floor`` (0; below it, 0 too)
    to the speech ``level`` (1); all 0 when there is no speech (``level`` 0).

    >>> normalise(np.array([0.0, 0.25, 0.75, 1.25]), 0.25, 0.75).tolist()
    [0.0, 0.0, 1.0, 2.0]
    """
    v = np.asarray(v, dtype=np.float64)
    if level:
        return np.maximum(v - floor, 0.0) / (level - floor)
    return np.zeros_like(v)


@dataclass(frozen=True)
class SpeechAnalysis:
    """What the analysis of a dialogue recording finds for one shot: levels, envelopes, speech.

    Frames ``ranges`` are mouth frames (the drawing shown at output frame
    ``i``); ``heard`` and ``audio_ranges`` are on the sound's own frame grid
    (frame ``j`` is the sound at ``j / 24`` s): mouth frame ``m`` follows
    sound frame ``m + offset``. ``heard`` and ``fine`` are normalised: 0 at
    the noise floor, 1 at the speech level. :meth:`loudness` measures a
    stretch of mouth frames. The mouth's holds and shapes are chosen from it
    by `sakuga_render.face.mouth`.
    """

    wav: Wav
    n_frames: int
    offset: int
    thresholds: AudioThresholds
    gap: int
    level: float  # the speech level (linear RMS), 0.0 for a silent clip
    heard: np.ndarray = field(repr=False, compare=False)  # normalised sustained envelope
    fine: np.ndarray = field(repr=False, compare=False)  # normalised, FINE bins per frame
    audio_ranges: tuple[tuple[int, int], ...]
    ranges: tuple[tuple[int, int], ...]
    floor: float  # the noise floor (linear RMS)
    # the sustained envelope's mean squares on the sound frames grid_start, grid_start + 1, ...
    sustained_ms: np.ndarray = field(repr=False, compare=False)
    grid_start: int

    @property
    def shot_duration(self) -> float:
        return self.n_frames / FPS

    def normalise(self, v: np.ndarray) -> np.ndarray:
        """RMS values as fractions of the way from the noise floor (0) to the speech level (1)."""
        return normalise(v, self.floor, self.level)

    def loudness(self, first: int, last: int) -> float:
        """The normalised sustained RMS of the sound the mouth frames ``first..last`` show."""
        a, b = first + self.offset - self.grid_start, last + self.offset - self.grid_start + 1
        return float(self.normalise(np.sqrt(np.mean(self.sustained_ms[a:b])))) if b > a else 0.0

    def coverage(self) -> str:
        """How the audio's length compares with the shot's, in words."""
        a, s = self.wav.duration, self.shot_duration
        if abs(a - s) < 0.5 / FPS:
            return "the audio and the shot have the same length"
        if a > s:
            return (f"the audio is {a - s:.2f} s longer than the shot: the sound after "
                    f"{s:.2f} s (frame {self.n_frames}) is ignored")
        return (f"the audio is {s - a:.2f} s shorter than the shot: silence after {a:.2f} s "
                f"(frame {math.ceil(a * FPS)})")

    def threshold_rms(self, fraction: float) -> float:
        """The RMS of a threshold: ``floor + fraction * (level - floor)``."""
        return self.floor + fraction * (self.level - self.floor)

    def summary(self) -> dict[str, Any]:
        """The sound's part of the plan summary's ``audio`` entry (file, levels, thresholds)."""
        lead = ("the mouth leads the sound by" if self.offset >= 0 else
                "the mouth lags the sound by")

        def dbfs(v: float) -> float | None:
            return round(20.0 * math.log10(v), 2) if v > 0 else None

        th = self.thresholds
        return {
            "file": str(self.wav.path),
            "format": self.wav.describe(),
            "duration_s": round(self.wav.duration, 4),
            "shot_duration_s": round(self.shot_duration, 4),
            "coverage": self.coverage(),
            "offset_frames": self.offset,
            "offset": f"{lead} {abs(self.offset)} frame{'s' if abs(self.offset) != 1 else ''}",
            "floor_dbfs": dbfs(self.floor),
            "speech_level_dbfs": dbfs(self.level),
            "loud_level_dbfs": dbfs(self.level),
            "silent": not self.level,
            "thresholds": {**th.to_json(), "gap": self.gap,
                           "sustain_ms": round(1000.0 * SUSTAIN_BINS / (SUB * FPS), 1),
                           "unit": "RMS as a fraction of the way from the noise floor (the "
                                   f"{FLOOR_PERCENTILE:g}th percentile of the frames) to the "
                                   f"speech level (the {LOUD_PERCENTILE:g}th percentile of the "
                                   "voiced frames' sustained RMS)"},
            "thresholds_dbfs": ({name: dbfs(self.threshold_rms(getattr(th, name)))
                                 for name in ("speech_on", "speech_off", "mid", "open")}
                                if self.level else None),
        }


def analyse_speech(wav: Wav, n_frames: int, offset: int = 1,
                   thresholds: AudioThresholds | None = None) -> SpeechAnalysis:
    """The speech of a shot of ``n_frames`` frames in a dialogue recording.

    Parameters
    ----------
    wav : Wav
        From :func:`read_wav`. Its sound after ``n_frames / 24`` s is ignored;
        a shorter clip is silence after its end.
    n_frames : int
        Frames in the shot (24 fps), ``>= 1``.
    offset : int
        Frames the mouth drawing leads the sound by (negative: lags), at most
        :data:`MAX_OFFSET` either way.
    thresholds : AudioThresholds, optional
        Default :class:`AudioThresholds` ().

    Returns
    -------
    SpeechAnalysis
        The floor and speech level, the normalised envelopes, the speech
        ranges on the sound's grid and on the mouth's.
    """
    n = checks.check_count("n_frames", n_frames)
    offset = int(checks.AUDIO_OFFSET.check(offset))
    th = (thresholds if thresholds is not None else AudioThresholds()).check()
    gap = 0 if th.gap is None else th.gap

    x = shot_samples(wav, n)
    rate = wav.rate
    # the sound frames the shot and its offset mouth look at
    lo, hi = min(0, offset), n - 1 + max(0, offset)
    grid = np.arange(lo, hi + 1)
    env = sustained(x, rate, grid)
    raw = frame_envelope(x, rate, np.arange(n))
    # the floor from the frames whose window lies inside the recording (frame 0's starts half
    # a frame before it)
    inside = np.arange(n) >= 1
    inside &= _sample_at(2 * np.arange(n) + 1, rate) <= min(len(wav.samples), len(x))
    # a clip of less than FLOOR_MIN_FRAMES (usually all speech) cannot tell its noise from its
    # speech: its floor is 0 and the thresholds are fractions of the speech level
    floor = noise_floor(raw[inside]) if inside.sum() >= FLOOR_MIN_FRAMES else 0.0
    level = speech_level(env[-lo:-lo + n], floor)  # 0, or at least FLOOR_MARGIN_DB over it
    heard = normalise(env[-lo:-lo + n], floor, level)
    energy = _Energy(x)
    bins = np.arange(n * FINE + 1, dtype=np.int64)
    edges = _sample_at(bins * 2 - FINE, rate, FINE)  # bin b starts at (b / FINE - 1/2) frames
    fine = normalise(energy.rms(edges[:-1], edges[1:]), floor, level)

    audio_ranges = tuple(find_speech(heard, th.speech_on, th.speech_off, gap, min_frames=1,
                                     back=True))
    # the mouth frame m shows the sound of frame m + offset
    mouth_env = normalise(env[offset - lo:offset - lo + n], floor, level)
    ranges = tuple(find_speech(mouth_env, th.speech_on, th.speech_off, gap, min_frames=1,
                               back=True))
    heard.setflags(write=False)
    fine.setflags(write=False)
    # sub-window energies of the sustained envelope, to measure a hold's loudness
    sustained_ms = np.square(env)
    sustained_ms.setflags(write=False)
    return SpeechAnalysis(wav, n, offset, th, gap, level, heard, fine, audio_ranges, ranges,
                          floor, sustained_ms, lo)
