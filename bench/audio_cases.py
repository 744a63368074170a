"""Measure the audio-driven mouth on generated dialogue with known boundaries (and real speech).

``python bench/audio_cases.py`` prints a Markdown table (one row per case) of:

* **onset / offset**: the worst sync error in frames over the case's syllables; a
  syllable of ``t0 .. t1`` seconds should open the mouth at ``j0 - offset`` and, at a
  phrase end (a pause of three holds or more follows), draw its last speech hold to
  ``j1 - offset``, where ``j0`` and ``j1`` are the sound frames whose 1/24 s windows
  hold ``t0`` and ``t1`` (``+`` late, ``-`` early); ``missed``: syllables not drawn;
* **speech open/mid**: the share of speech frames (the sound at the mouth frame plus the
  offset is inside a syllable) whose mouth is not closed;
* **open in silence**: mouth frames showing the open drawing whose sound is more than one
  frame away from every syllable (``mid in silence`` likewise for mid: a rest over a
  medium pause is mid by rule);
* **lone**: shapes shown for fewer frames than the koma, not cut by the shot's edge.

``--espeak`` adds synthesised lines (``espeak-ng`` must be installed; its voices are
synthesised here, nothing is downloaded), whose speech frames are taken from the clean
line's own envelope and measured with noise added. The tests
(``tests/test_audio_cases.py``) import :func:`cases` and :func:`measure` and assert
the goals; this script only reports. Deterministic: fixed seeds.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from sakuga_render.audio import FPS, Wav, read_wav  # noqa: E402
from sakuga_render.face.mouth import mouth_from_audio  # noqa: E402
from sakuga_render.shapes import Shape  # noqa: E402

RATE = 16000


@dataclass(frozen=True)
class Case:
    """A generated dialogue: samples, the shot's length and the syllables' true times."""

    name: str
    samples: np.ndarray
    rate: int
    n_frames: int
    syllables: tuple[tuple[float, float], ...]  # (start s, end s) of each syllable
    snr_db: float | None = None


def voice(rate: int, duration: float, syllables, f0: float = 180.0, seed: int = 0) -> np.ndarray:
    """Voiced syllables: a harmonic tone with 8 ms attack / 15 ms release, ``(t0, t1, amp)``."""
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    rng = np.random.default_rng(seed)
    vib = 1.0 + 0.02 * np.sin(2 * np.pi * 5.0 * t)
    phase = 2 * np.pi * np.cumsum(f0 * vib) / rate
    tone = sum(np.sin(k * phase + rng.uniform(0, 2 * np.pi)) / k for k in range(1, 7)) / 1.8
    env = np.zeros(n)
    for t0, t1, amp in syllables:
        a = np.clip((t - t0) / 0.008, 0.0, 1.0)
        r = np.clip((t1 - t) / 0.015, 0.0, 1.0)
        env = np.maximum(env, amp * np.minimum(a, r) * ((t >= t0) & (t < t1)))
    return env * tone


def add_noise(x: np.ndarray, syllables, rate: int, snr_db: float, seed: int = 1) -> np.ndarray:
    """``x`` plus white noise ``snr_db`` below the speech's RMS (over the syllables)."""
    mask = np.zeros(x.size, dtype=bool)
    for t0, t1 in syllables:
        mask[int(t0 * rate):int(t1 * rate)] = True
    speech_rms = float(np.sqrt(np.mean(np.square(x[mask])))) if mask.any() else 0.1
    noise = np.random.default_rng(seed).standard_normal(x.size)
    return x + noise * speech_rms * 10.0 ** (-snr_db / 20.0)


def _syllables(spec) -> tuple[tuple[float, float], ...]:
    return tuple((a, b) for a, b, _ in spec)


BASE = [(0.50, 0.80, 0.8), (1.30, 1.50, 0.4), (2.00, 2.70, 0.9), (3.20, 3.33, 0.6),
        (3.90, 4.60, 0.5)]


def cases() -> list[Case]:
    """Every generated case: clean and noisy bursts, a click, a pop, pauses, long and short."""
    out = []
    x = voice(RATE, 5.0, BASE)
    out.append(Case("bursts", x, RATE, 120, _syllables(BASE)))
    for snr in (30, 20, 15, 10):
        out.append(Case(f"bursts + noise {snr} dB", add_noise(x, _syllables(BASE), RATE, snr),
                        RATE, 120, _syllables(BASE), float(snr)))
    # a 4 ms click centred on the boundary of frames 24 and 25 (24.5 / 24 s), in silence
    click = x.copy()
    b = int(round(24.5 * RATE / FPS))
    click[b - 32:b + 32] += 0.9 * np.sign(np.sin(np.arange(64) * 0.7) + 1e-9)
    out.append(Case("click on a window boundary", click, RATE, 120, _syllables(BASE)))
    # a click in a silence with noise at 20 dB
    noisy_click = add_noise(click, _syllables(BASE), RATE, 20)
    out.append(Case("click + noise 20 dB", noisy_click, RATE, 120, _syllables(BASE), 20.0))
    # quiet speech (-30 dBFS) and one 4 ms pop 26 dB above it, inside the third syllable
    quiet = [(a, b, 0.04) for a, b, _ in BASE]
    q = voice(RATE, 5.0, quiet)
    p = int(2.35 * RATE)
    q[p:p + 64] += 0.8 * np.sign(np.sin(np.arange(64) * 0.9) + 1e-9)
    out.append(Case("pop 26 dB above quiet speech", q, RATE, 120, _syllables(quiet)))
    # pauses of 1 .. 10 frames between two syllables
    for g in range(1, 11):
        spec = [(0.5, 1.0, 0.8), (1.0 + g / FPS, 1.6 + g / FPS, 0.7)]
        out.append(Case(f"pause of {g} frame{'s' if g > 1 else ''}",
                        voice(RATE, 2.5, spec), RATE, 60, _syllables(spec)))
    # very long: 60 s of syllables with varied lengths, loudness and pauses
    rng = np.random.default_rng(7)
    spec, t = [], 0.3
    while t < 59.0:
        d = float(rng.uniform(0.08, 0.6))
        spec.append((t, t + d, float(rng.uniform(0.3, 1.0))))
        t += d + float(rng.choice([0.06, 0.15, 0.3, 0.6, 1.2]))
    long_x = add_noise(voice(RATE, 60.0, spec, seed=3), _syllables(spec), RATE, 20)
    out.append(Case("60 s, 20 dB", long_x, RATE, 1440, _syllables(spec), 20.0))
    # very short: a 0.2 s clip (5 frames) that is all speech, and a one-frame shot
    short = [(0.0, 0.2, 0.8)]
    out.append(Case("0.2 s clip", voice(RATE, 0.2, short), RATE, 5, _syllables(short)))
    out.append(Case("one-frame shot", voice(RATE, 0.2, short), RATE, 1, _syllables(short)))
    return out


def _frame_of(t: float) -> int:
    """The sound frame whose 1/24 s window holds the time ``t`` (its window's start counts)."""
    return int(np.floor(FPS * t + 0.5 - 1e-9))


def _lone(shapes, koma: int) -> int:
    count, f, n = 0, 0, len(shapes)
    while f < n:
        g = f
        while g + 1 < n and shapes[g + 1] == shapes[f]:
            g += 1
        if f > 0 and g < n - 1 and g - f + 1 < koma:
            count += 1
        f = g + 1
    return count


def measure(case: Case, koma: int = 3, offset: int = 1, body_starts=None) -> dict:
    """The figures of one case (see the module docstring)."""
    wav = Wav(Path(case.name), case.rate, 1, 16, "pcm", np.asarray(case.samples, float))
    m = mouth_from_audio(wav, case.n_frames, koma, offset, body_starts=body_starts)
    n = case.n_frames
    shapes = list(m.shapes)
    frames = np.arange(n)
    sound = frames + offset  # the sound frame each mouth frame shows
    speech = np.zeros(n, dtype=bool)
    near = np.zeros(n, dtype=bool)
    onset_err, offset_err, missed = [], [], 0
    speech_holds = [h for h in m.holds if h.kind == "speech"]
    nexts = [t0 for t0, _ in case.syllables[1:]] + [1e6]
    for (t0, t1), t_next in zip(case.syllables, nexts):
        j0, j1 = _frame_of(t0), _frame_of(t1)  # the sound frames holding its start and end
        speech |= (sound >= j0) & (sound <= j1)
        near |= (sound >= j0 - 1) & (sound <= j1 + 1)
        m0, m1 = max(0, j0 - offset), min(j1 - offset, n - 1)
        if m0 > n - 1 or m1 < m0:
            continue
        # onset: the first new speech hold from a frame before the syllable on
        new = [h.first for h in speech_holds if m0 - 1 <= h.first <= m1]
        covered = any(h.first <= m0 <= h.last for h in speech_holds)
        if covered:
            onset_err.append(0 if not new or new[0] > m0 else new[0] - m0)
        elif new:
            onset_err.append(new[0] - m0)
        else:
            missed += 1  # not drawn at all (quieter than speech_on)
        # offset, at a phrase end (a long pause follows): where its last speech hold ends
        inside = [h for h in speech_holds if h.first <= m1 and h.last >= m0]
        phrase_end = _frame_of(t_next) - j1 - 1 >= 3 * koma
        if phrase_end and inside and m1 < n - 1 and inside[-1].last < n - 1:
            offset_err.append(inside[-1].last - m1)
    def worst(v):
        return max(v, key=abs) if v else 0

    open_silence = sum(1 for i in range(n) if not near[i] and shapes[i] is Shape.OPEN)
    mid_silence = sum(1 for i in range(n) if not near[i] and shapes[i] is Shape.MID)
    talking = [shapes[i] is not Shape.CLOSED for i in range(n) if speech[i]]
    errs = onset_err + offset_err
    within = float(np.mean([abs(v) <= 1 for v in errs])) if errs else float("nan")
    return {"case": case.name, "onset": int(worst(onset_err)), "offset": int(worst(offset_err)),
            "within_1": within, "syllables": len(case.syllables),
            "speech_open_mid": float(np.mean(talking)) if talking else float("nan"),
            "open_in_silence": open_silence, "mid_in_silence": mid_silence,
            "lone": _lone(shapes, koma), "missed": missed, "speech_frames": int(speech.sum()),
            "floor_dbfs": m.summary()["floor_dbfs"],
            "level_dbfs": m.summary()["speech_level_dbfs"]}


# ---------------------------------------------------------------------------
# real (synthesised) speech


ESPEAK_LINES = [
    ("en", "en-us", "Hello there. How are you today? I was waiting for you."),
    ("en", "en-gb", "Look out, the train is leaving the station right now."),
    ("ja", "ja", "こんにちは。お元気ですか。今日はいい天気ですね。"),
    ("ja", "ja", "ちょっと待って、まだ準備ができていないの。"),
]


def espeak_case(lang: str, voice_name: str, text: str, speed: int, folder: Path) -> Case | None:
    """A line synthesised by espeak-ng, its speech frames from the clean line's envelope."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        return None
    path = folder / f"{voice_name}-{speed}.wav"
    subprocess.run([exe, "-v", voice_name, "-s", str(speed), "-w", str(path), text], check=True,
                   capture_output=True)
    wav = read_wav(path)
    x = np.concatenate([np.zeros(int(0.4 * wav.rate)), wav.samples, np.zeros(int(0.4 * wav.rate))])
    # reference speech: 10 ms windows within 30 dB of the loudest, gaps under 100 ms filled
    hop = wav.rate // 100
    e = np.sqrt(np.mean(np.square(x[:x.size // hop * hop].reshape(-1, hop)), axis=1))
    on = e > e.max() * 10 ** (-30 / 20)
    spans, start = [], None
    for i, v in enumerate(on):
        if v and start is None:
            start = i
        if not v and start is not None:
            spans.append([start, i])
            start = None
    if start is not None:
        spans.append([start, len(on)])
    merged = []
    for s, t in spans:
        if merged and s - merged[-1][1] < 10:
            merged[-1][1] = t
        else:
            merged.append([s, t])
    syl = tuple((s / 100.0, t / 100.0) for s, t in merged if t - s >= 5)
    n = int(np.ceil(x.size / wav.rate * FPS))
    return Case(f"espeak {voice_name} {speed} wpm", x, wav.rate, n, syl)


def _row(r: dict) -> str:
    share = "-" if np.isnan(r["speech_open_mid"]) else f"{100 * r['speech_open_mid']:.0f} %"
    within = "-" if np.isnan(r["within_1"]) else f"{100 * r['within_1']:.0f} %"
    return (f"| {r['case']} | {r['syllables']} | {r['onset']:+d} | {r['offset']:+d} | {within} | "
            f"{share} | "
            f"{r['open_in_silence']} | {r['mid_in_silence']} | {r['lone']} | {r['missed']} | "
            f"{r['floor_dbfs']} | {r['level_dbfs']} |")


HEADER = ("| case | syllables | onset | offset | within 1 frame | speech open/mid | open in silence "
          "| mid in silence | lone | missed | floor dBFS | speech level dBFS |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--koma", type=int, default=3)
    ap.add_argument("--offset", type=int, default=1)
    ap.add_argument("--espeak", action="store_true", help="also measure espeak-ng lines")
    args = ap.parse_args(argv)
    print(f"koma {args.koma}, offset {args.offset}, speech phase\n")
    print(HEADER)
    for case in cases():
        print(_row(measure(case, args.koma, args.offset)))
    if args.espeak:
        with tempfile.TemporaryDirectory() as tmp:
            for lang, voice_name, text in ESPEAK_LINES:
                for speed in (140, 200):
                    case = espeak_case(lang, voice_name, text, speed, Path(tmp))
                    if case is None:
                        print("espeak-ng is not installed: apt-get install espeak-ng")
                        return 1
                    for snr in (None, 20, 15, 10):
                        c = case if snr is None else Case(
                            f"{case.name} + noise {snr} dB",
                            add_noise(case.samples, case.syllables, case.rate, snr),
                            case.rate, case.n_frames, case.syllables, float(snr))
                        print(_row(measure(c, args.koma, args.offset)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
