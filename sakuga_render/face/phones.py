"""Vowels from the sound alone: offline phone recognition of a dialogue recording.

With ``mouth.phones`` (a shot with ``mouth.audio`` and no line) the mouth
says the vowels heard in the recording. `pocketsphinx` (the optional extra
``phones``: its wheel ships the US-English acoustic model and a phone
language model, nothing is downloaded) recognises the phones in its
*allphone* mode, a loop of phones without words, so it runs on any speech;
it knows English phones only, and a Japanese line comes out close to its
vowels (docs/timing-model.md, "Mouth from the audio", has a measured
example). Each phone becomes sounds as a dictionary word's phones do
(`sakuga_render.face.vowels.arpabet_vowels`: a vowel, the two halves of a
diphthong, ``n`` for the lips M / B / P), and each mouth frame ``m`` shows
the sound heard at ``(m + audio_offset + 0.5) / 24`` s (the sound frame it
shows, as the loudness does): the vowel sounding then, on another consonant
the vowel that follows it in the same stretch of speech (the mouth is
already shaped for it; else the one before), ``None`` in a silence.

Pure but for the model files the library ships; a missing library is one
`SettingsError` line naming what to install.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..audio import Wav
from ..errors import SettingsError
from .vowels import arpabet_vowels

__all__ = ["RATE", "Phone", "recognise_phones", "heard_sounds"]

#: The sample rate the acoustic model was trained at (the recording is resampled to it).
RATE = 16000
#: pocketsphinx counts time in frames of 10 ms.
_FRAME_S = 0.01
#: The ARPAbet phones the model knows that are neither silence nor noise.
_VOWELS = {"AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY", "UH",
           "UW"}
_CONSONANTS = {"B", "CH", "D", "DH", "F", "G", "HH", "JH", "K", "L", "M", "N", "NG", "P", "R",
               "S", "SH", "T", "TH", "V", "W", "Y", "Z", "ZH"}


@dataclass(frozen=True)
class Phone:
    """One recognised phone: its ARPAbet name (``SIL`` a silence) and its time in seconds."""

    name: str
    start: float
    end: float


def _decoder():
    try:
        import pocketsphinx
    except ImportError:
        raise SettingsError("vowels from the audio need pocketsphinx, which is not installed: "
                            "pip install 'sakuga_render[phones]' (or pip install pocketsphinx)"
                            ) from None
    model = pocketsphinx.get_model_path()
    return pocketsphinx.Decoder(hmm=os.path.join(model, "en-us", "en-us"),
                                allphone=os.path.join(model, "en-us", "en-us-phone.lm.bin"),
                                lw=2.0, beam=1e-10, pbeam=1e-10, loglevel="FATAL")


def _pcm16(wav: Wav) -> bytes:
    """The mono mix resampled (linearly) to `RATE`, as 16-bit little-endian PCM."""
    x = np.asarray(wav.samples, dtype=np.float64)
    if wav.rate != RATE and len(x):
        t = np.arange(len(x) * RATE // wav.rate) * (wav.rate / RATE)
        x = np.interp(t, np.arange(len(x)), x)
    return (np.clip(x, -1.0, 1.0) * 32767.0).round().astype("<i2").tobytes()


def recognise_phones(wav: Wav) -> list[Phone]:
    """The phones of a recording in order (pocketsphinx's allphone search; deterministic)."""
    decoder = _decoder()
    decoder.start_utt()
    decoder.process_raw(_pcm16(wav), full_utt=True)
    decoder.end_utt()
    return [Phone(seg.word, seg.start_frame * _FRAME_S, (seg.end_frame + 1) * _FRAME_S)
            for seg in decoder.seg()]


def heard_sounds(phones: Sequence[Phone], n_frames: int, offset: int = 1, fps: int = 24
                 ) -> list[tuple[str, str] | None]:
    """Per mouth frame, ``(phone, sound)`` heard there (see the module docstring), or None.

    ``phone`` is the vowel's (or the lips') ARPAbet name the sound comes from.

    >>> ph = [Phone("SIL", 0, .1), Phone("HH", .1, .15), Phone("AY", .15, .35), Phone("SIL", .35, 1)]
    >>> [s and s[1] for s in heard_sounds(ph, 10, offset=0)]  # "hi": h is shaped for its a
    [None, None, 'a', 'a', 'a', 'a', 'i', 'i', None, None]
    """
    kinds = ["vowel" if p.name in _VOWELS else "lips" if p.name in ("M", "B", "P")
             else "consonant" if p.name in _CONSONANTS else "silence" for p in phones]
    starts = np.array([p.start for p in phones], dtype=np.float64)
    out: list[tuple[str, str] | None] = []
    for m in range(n_frames):
        t = (m + offset + 0.5) / fps
        k = int(np.searchsorted(starts, t, side="right")) - 1
        if k < 0 or t >= phones[k].end:
            out.append(None)
            continue
        if kinds[k] == "consonant":  # the vowel that follows in this stretch, else the one before
            after = next((j for j in range(k + 1, len(phones)) if kinds[j] != "consonant"), None)
            before = next((j for j in range(k - 1, -1, -1) if kinds[j] != "consonant"), None)
            pick = after if after is not None and kinds[after] != "silence" else before
            if pick is None or kinds[pick] == "silence":
                out.append(None)
                continue
            p = phones[pick]
            sounds = arpabet_vowels([p.name])
            out.append((p.name, sounds[0] if pick == after else sounds[-1]))
            continue
        if kinds[k] == "silence":
            out.append(None)
            continue
        p = phones[k]
        sounds = arpabet_vowels([p.name])
        part = min(int((t - p.start) / (p.end - p.start) * len(sounds)), len(sounds) - 1)
        out.append((p.name, sounds[part]))
    return out
