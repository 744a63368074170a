#!/usr/bin/env python3
"""Generate the sample dialogue clip ``rigs/hana/dialogue.wav`` (no recorded or downloaded audio).

A speech-like signal for the audio-driven mouth (``docs/audio.md``): two
phrases of Japanese-like syllables ("ko-n-ni-chi-wa, ne" and "o-ge-n-ki
... de-su-ka") timed to the wave motion's talking (frames 13-42 and 61-90 of
its 101 frames at 24 fps), some loud, some quiet, with short pauses inside
words (bridged by the mouth) and a longer one that closes it, then silence.

Each voiced syllable is a glottal-like harmonic series (f0 around 220 Hz
with a falling phrase contour and a small rise-fall per syllable) whose
harmonics are weighted by three formant resonances of the syllable's
vowel (a, i, u, e, o, or the nasal n), under an attack / sustain / release
envelope; consonants add a short noise burst (k, t, g) or a hiss (s, ch).
A faint noise floor (-70 dBFS) runs throughout, as in a real recording.

Deterministic: a fixed seed and no clock. Mono, 16-bit PCM, 16 kHz, 4.5 s
(about 140 KB), a little longer than the shot (the plan reports the extra
0.29 s as ignored).

``--shout`` writes ``rigs/hana/look_shout.wav`` instead, the look shot's
dialogue: ``rigs/hana/look.wav`` (espeak-ng's "ほら、あっちを見て！") with a shout
after it, "ねえーっ！" (SHOUT: a short n, then a long e at a raised pitch, as
loud as the line's loud syllables, nine tenths of their RMS: a loud, long
vowel), 6.5 s in all.

Usage, from the repository root::

    .venv/bin/python rigs/hana/make_dialogue.py            # writes rigs/hana/dialogue.wav
    .venv/bin/python rigs/hana/make_dialogue.py -o x.wav
    .venv/bin/python rigs/hana/make_dialogue.py --shout    # writes rigs/hana/look_shout.wav
"""

from __future__ import annotations

import argparse
import wave
from pathlib import Path

import numpy as np

RATE = 16000
DURATION = 4.5
SEED = 20240607
PEAK = 0.7  # the loudest syllable's peak, about -3 dBFS
NOISE_FLOOR = 10 ** (-70 / 20)

#: Formants (Hz) and bandwidths of the vowels, a woman's voice.
FORMANTS = {
    "a": ((850, 90), (1400, 110), (2800, 170)),
    "i": ((350, 70), (2600, 120), (3200, 180)),
    "u": ((380, 70), (1300, 110), (2500, 170)),
    "e": ((500, 80), (2200, 120), (2900, 170)),
    "o": ((500, 80), (900, 100), (2700, 170)),
    "n": ((280, 60), (1500, 200), (2600, 250)),
}
FORMANT_GAINS = (1.0, 0.55, 0.25)

#: (start s, duration s, vowel, gain, consonant): phrase 1 then phrase 2.
SYLLABLES = [
    (0.55, 0.16, "o", 1.00, "k"),
    (0.73, 0.10, "n", 0.30, None),
    (0.85, 0.13, "i", 0.50, None),
    (1.01, 0.14, "i", 0.42, "ch"),
    (1.19, 0.31, "a", 1.00, None),
    (1.58, 0.16, "e", 0.38, None),
    (2.55, 0.15, "o", 0.90, None),
    (2.72, 0.13, "e", 0.55, "g"),
    (2.87, 0.09, "n", 0.28, None),
    (2.98, 0.12, "i", 0.40, "k"),
    (3.25, 0.12, "e", 0.55, "t"),
    (3.39, 0.10, "u", 0.30, "s"),
    (3.51, 0.25, "a", 1.00, "k"),
]
PHRASES = [(0.5, 1.8), (2.5, 3.8)]  # for the f0 declination


def _raised(n: int) -> np.ndarray:
    return 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, n)) if n > 0 else np.zeros(0)


def _envelope(n: int, attack: int, release: int) -> np.ndarray:
    env = np.ones(n)
    a, r = min(attack, n // 2), min(release, n // 2)
    env[:a] = _raised(a)
    env[n - r:] = _raised(r)[::-1]
    return env


def _f0(t: np.ndarray, start: float, dur: float) -> np.ndarray:
    phrase = next((p for p in PHRASES if p[0] <= start <= p[1]), PHRASES[0])
    decl = 235.0 - 30.0 * (t - phrase[0]) / (phrase[1] - phrase[0])
    u = (t - start) / dur
    return decl * (1.0 + 0.06 * np.sin(np.pi * np.clip(u, 0, 1)))


def _voiced(start: float, dur: float, vowel: str, rng: np.random.Generator,
            pitch: float | None = None) -> np.ndarray:
    n = int(round(dur * RATE))
    t = start + np.arange(n) / RATE
    contour = _f0(t, start, dur) if pitch is None else \
        pitch * (1.0 + 0.06 * np.sin(np.pi * np.clip((t - start) / dur, 0, 1)))
    f0 = contour * (1.0 + 0.004 * rng.standard_normal(n).cumsum() / np.sqrt(n))
    phase = 2.0 * np.pi * np.cumsum(f0) / RATE
    out = np.zeros(n)
    k_max = int(0.45 * RATE / f0.max())
    for k in range(1, k_max + 1):
        fk = k * f0
        amp = sum(g / (1.0 + ((fk - f) / b) ** 2)
                  for (f, b), g in zip(FORMANTS[vowel], FORMANT_GAINS))
        amp = amp * k ** -0.3 + 0.02 / k  # a little energy between the formants
        out += amp * np.sin(k * phase + rng.uniform(0, 2 * np.pi))
    return out * _envelope(n, int(0.025 * RATE), int(0.05 * RATE))


def _noise(n: int, rng: np.random.Generator, hiss: bool) -> np.ndarray:
    x = rng.standard_normal(n + 2)
    x = np.diff(x, 2 if hiss else 1)[:n]  # hiss: high frequencies only
    return x / (np.sqrt(np.mean(x * x)) + 1e-12)


def dialogue(seed: int = SEED) -> np.ndarray:
    """The clip as float samples in [-1, 1] at :data:`RATE`."""
    rng = np.random.default_rng(seed)
    x = np.zeros(int(round(DURATION * RATE)))
    for start, dur, vowel, gain, consonant in SYLLABLES:
        v = _voiced(start, dur, vowel, rng)
        v = v / np.max(np.abs(v)) * gain
        i = int(round(start * RATE))
        x[i:i + len(v)] += v
        if consonant is not None:
            hiss = consonant in ("s", "ch")
            m = int((0.07 if hiss else 0.02) * RATE)
            burst = _noise(m, rng, hiss) * _envelope(m, m // 6, m // 3)
            burst *= (0.12 if hiss else 0.2) * gain
            j = max(0, i - m + m // 4)
            x[j:j + m] += burst
    x *= PEAK / np.max(np.abs(x))
    x += NOISE_FLOOR * rng.standard_normal(len(x))
    return np.clip(x, -1.0, 1.0)


#: The look shot's shout after its line: (start s, duration s, vowel), at SHOUT_PITCH Hz.
SHOUT = [(4.90, 0.07, "n"), (4.97, 1.15, "e")]
SHOUT_PITCH = 330.0
#: The shout's RMS, a fraction of the line's loud syllables' (a little under them, so the
#: clip's speech level, and with it the line's speech, stays the line's own).
SHOUT_LEVEL = 0.9
SHOUT_DURATION = 6.5


def _read(path: Path) -> np.ndarray:
    with wave.open(str(path), "rb") as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, RATE)
        return np.frombuffer(w.readframes(w.getnframes()), "<i2").astype(np.float64) / 32767.0


def _loud_rms(x: np.ndarray) -> float:
    """The RMS of a clip's loud 1/24 s windows (the 95th percentile of those within 20 dB
    of the loudest): how loud its loud syllables are."""
    n = RATE // 24
    rms = np.sqrt(np.mean(x[:len(x) // n * n].reshape(-1, n) ** 2, axis=1))
    voiced = rms[rms >= rms.max() / 10.0]
    return float(np.percentile(voiced, 95))


def look_shout(line: np.ndarray, seed: int = SEED) -> np.ndarray:
    """``line`` (look.wav) with the shout appended, at `SHOUT_LEVEL` of its loud syllables."""
    rng = np.random.default_rng(seed)
    shout = np.zeros(int(round(SHOUT_DURATION * RATE)))
    for start, dur, vowel in SHOUT:
        v = _voiced(start, dur, vowel, rng, SHOUT_PITCH)
        i = int(round(start * RATE))
        shout[i:i + len(v)] += v / np.max(np.abs(v))
    body = shout[int(round(5.2 * RATE)):int(round(5.8 * RATE))]
    shout *= SHOUT_LEVEL * _loud_rms(line) / np.sqrt(np.mean(body ** 2))
    x = shout  # no noise floor of its own: the line's silence stays as it was recorded
    x[:len(line)] += line
    return np.clip(x, -1.0, 1.0)


def write(path: Path, x: np.ndarray) -> None:
    pcm = np.round(x * 32767.0).astype("<i2")
    tmp = path.with_name(f".{path.name}.tmp")
    with wave.open(str(tmp), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE)
        w.writeframes(pcm.tobytes())
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--out", type=Path, default=Path(__file__).with_name("dialogue.wav"),
                    help="the WAV to write (default: rigs/hana/dialogue.wav)")
    ap.add_argument("--shout", action="store_true",
                    help="write the look shot's dialogue (look.wav and a shout) instead")
    args = ap.parse_args(argv)
    if args.shout:
        here = Path(__file__).parent
        out = args.out if args.out != here / "dialogue.wav" else here / "look_shout.wav"
        write(out, look_shout(_read(here / "look.wav")))
        print(f"wrote {out} ({SHOUT_DURATION} s: look.wav and the shout)")
        return 0
    write(args.out, dialogue())
    print(f"wrote {args.out} ({DURATION} s, {RATE} Hz, mono 16-bit PCM, "
          f"{len(SYLLABLES)} syllables)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
