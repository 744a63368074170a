"""The mouth's layout and shapes against references written from their rules (issue 31).

`mouth_holds`, `mouth_track`, `mouth_from_audio`, `shout_runs` and `shout_shake` are each
written out again here from their docstrings and docs/audio.md ("From sound to mouth",
"Mouth timing"), as plainly as possible, and compared hold for hold on grids of generated
inputs: every pause of 0 to 3 koma + 1 frames on koma 1 to 4, ranges of one frame to a few
holds, the shot's first and last frames, body drawings on and off every onset, loudness
exactly on and around each threshold, shouts one frame short of and at `SHOUT_FRAMES`.
"""

from __future__ import annotations

import hashlib
import random
from pathlib import Path

import numpy as np
import pytest

from sakuga_render import audio
from sakuga_render.audio import AudioThresholds, SpeechAnalysis
from sakuga_render.face import mouth as mouth_module
from sakuga_render.face.mouth import (SHAKE_DIRECTIONS, SHOUT_FRAMES, SHOUT_LEVEL, MouthHold,
                                      mouth_from_audio, mouth_holds, mouth_track, shout_runs,
                                      shout_shake)
from sakuga_render.shapes import Shape, Vowel

C, M, O = Shape.CLOSED, Shape.MID, Shape.OPEN


# ---------------------------------------------------------------------------
# the layout


def reference_holds(n, ranges, koma, body=None):
    """`mouth_holds` from its docstring: ``(first, last, kind, range_index, index)`` each."""
    ranges = sorted(ranges)
    drawings = None if body is None else {f for f in body if 0 <= f < n}

    def after(c):
        """The change after one on ``c``: the first body drawing ``koma`` to ``2 koma - 1``
        frames later, else ``koma`` frames later."""
        if drawings is not None:
            for f in range(c + koma, c + 2 * koma):
                if f in drawings:
                    return f
        return c + koma

    def onset_of(s):
        """A range's onset: its first frame, else a body drawing one frame earlier, else one
        frame later, else its first frame."""
        if drawings is None or s in drawings:
            return s
        if s - 1 in drawings:
            return s - 1
        if s + 1 in drawings:
            return s + 1
        return s

    changes = []  # [frame, kind, range, index]
    for r, (s, e) in enumerate(ranges):
        pause = ranges[r + 1][0] - e - 1 if r + 1 < len(ranges) else None
        o = onset_of(s)
        if changes and o - changes[-1][0] < koma:
            # the shape before would be shown for less than a hold
            if changes[-1][3] >= 1:
                changes[-1] = [o, "speech", r, 0]  # its change is dropped, the onset stays
            # else: a range of a single hold: this range continues it, without an onset
        else:
            changes.append([o, "speech", r, 0])
        number = 1
        while after(changes[-1][0]) <= e:
            changes.append([after(changes[-1][0]), "speech", r, number])
            number += 1
        if pause is not None and pause < koma:
            continue  # held over the pause
        last = changes[-1][0]
        late = after(last)
        if late > e + 2:  # the body's next drawing is far: close after the speech
            late = max(last + koma, e + 1)
        early = last if changes[-1][3] >= 1 else None  # never drop an onset
        close = late
        if early is not None and (e + 1) - early < late - (e + 1):
            close = early  # nearer (a tie closes late)
        kind = "closed" if pause is None or pause >= 3 * koma else "pause"
        if kind == "pause":
            next_onset = onset_of(ranges[r + 1][0])
            if next_onset - close < koma:  # the rest would be shorter than a hold
                if early is not None and next_onset - early >= koma:
                    close = early
                else:
                    continue  # the shape is held over the pause
        if close == early:
            changes.pop()
        changes.append([close, kind, r, -1])
    out = []
    for j, (first, kind, r, index) in enumerate(changes):
        if first > n - 1:
            break
        stop = changes[j + 1][0] if j + 1 < len(changes) else n
        out.append((first, min(stop, n) - 1, kind, r, index))
    return out


def layout(n, ranges, koma, body=None):
    return [(h.first, h.last, h.kind, h.range_index, h.index)
            for h in mouth_holds(n, ranges, koma, body_starts=body)]


def test_the_reference_layout_is_the_docstrings_example():
    assert reference_holds(16, [(2, 11)], 3) == [(2, 4, "speech", 0, 0), (5, 7, "speech", 0, 1),
                                                  (8, 10, "speech", 0, 2), (11, 15, "closed", 0, -1)]


def test_layouts_worked_by_hand():
    # on 3s a pause of 2 frames holds the shape (8-11 runs to the onset at 12); the phrase end
    # 16 is nearer the last hold's start 15 than the next grid frame 18: it closes early
    assert layout(20, [(2, 9), (12, 15)], 3) == [
        (2, 4, "speech", 0, 0), (5, 7, "speech", 0, 1), (8, 11, "speech", 0, 2),
        (12, 14, "speech", 1, 0), (15, 19, "closed", 1, -1)]
    # a pause of 4 frames rests (from the grid frame 11 after the speech), of 9 closes
    assert layout(24, [(2, 9), (14, 17)], 3) == [
        (2, 4, "speech", 0, 0), (5, 7, "speech", 0, 1), (8, 10, "speech", 0, 2),
        (11, 13, "pause", 0, -1), (14, 16, "speech", 1, 0), (17, 23, "closed", 1, -1)]
    assert layout(30, [(2, 9), (19, 21)], 3) == [
        (2, 4, "speech", 0, 0), (5, 7, "speech", 0, 1), (8, 10, "speech", 0, 2),
        (11, 18, "closed", 0, -1), (19, 21, "speech", 1, 0), (22, 29, "closed", 1, -1)]
    # a range of one hold before a pause of one frame: the onset at 4 would cut its hold, so
    # the next range continues it (no onset), its own changes on the grid of the first
    assert layout(14, [(2, 2), (4, 9)], 3) == [
        (2, 4, "speech", 0, 0), (5, 7, "speech", 1, 1), (8, 10, "speech", 1, 2),
        (11, 13, "closed", 1, -1)]
    # ... and when there is room, the onset keeps its frame
    assert layout(14, [(2, 3), (5, 9)], 3) == [
        (2, 4, "speech", 0, 0), (5, 7, "speech", 1, 0), (8, 10, "speech", 1, 1),
        (11, 13, "closed", 1, -1)]
    # a rest from the late grid frame 10 would be 2 frames: it closes early instead (7-11)
    assert layout(20, [(1, 8), (12, 14)], 3) == [
        (1, 3, "speech", 0, 0), (4, 6, "speech", 0, 1), (7, 11, "pause", 0, -1),
        (12, 14, "speech", 1, 0), (15, 19, "closed", 1, -1)]
    # a rest that cannot close early either (a range of one hold): the shape is held
    assert layout(12, [(1, 1), (5, 6)], 3) == [
        (1, 4, "speech", 0, 0), (5, 7, "speech", 1, 0), (8, 11, "closed", 1, -1)]
    assert layout(12, [(1, 2), (5, 6)], 2) == [
        (1, 2, "speech", 0, 0), (3, 4, "pause", 0, -1), (5, 6, "speech", 1, 0),
        (7, 11, "closed", 1, -1)]
    # the body phase: the onset takes the body drawing before its first frame, the changes the
    # first drawing 3 to 5 frames on, else 3 frames on; the close is on the next drawing
    assert layout(30, [(5, 16)], 3, [0, 4, 8, 11, 13, 17, 19]) == [
        (4, 7, "speech", 0, 0), (8, 10, "speech", 0, 1), (11, 13, "speech", 0, 2),
        (14, 16, "speech", 0, 3), (17, 29, "closed", 0, -1)]
    # ... the next drawing 3 frames after the speech is too far: it closes after the speech
    assert layout(30, [(4, 9)], 3, [4, 7, 13]) == [
        (4, 6, "speech", 0, 0), (7, 9, "speech", 0, 1), (10, 29, "closed", 0, -1)]


def speech_cases(koma):
    """Two ranges: every length up to 2 koma + 2 frames, every pause up to 3 koma + 1 frames,
    a second range of 1 to koma + 1 frames, from frame 0 or 1, the shot ending on the last
    speech frame, one frame later or a hold later."""
    for len1 in range(1, 2 * koma + 3):
        for gap in range(0, 3 * koma + 2):
            for len2 in range(1, koma + 2):
                s0 = (len1 + gap) % 2
                e1 = s0 + len1 - 1
                s2 = e1 + 1 + gap
                e2 = s2 + len2 - 1
                n = e2 + 1 + (0, 1, koma)[(len1 + 2 * gap + len2) % 3]
                yield n, [(s0, e1), (s2, e2)]


@pytest.mark.parametrize("koma", [1, 2, 3, 4])
def test_the_speech_phase_layout_is_its_rule_for_every_pause(koma):
    count = 0
    for n, ranges in speech_cases(koma):
        assert layout(n, ranges, koma) == reference_holds(n, ranges, koma), (n, ranges, koma)
        count += 1
    assert count == (2 * koma + 2) * (3 * koma + 2) * (koma + 1)


def random_shot(rng, koma, body):
    """A short shot with up to five ranges and pauses of any kind, and body drawings (on a
    grid with jitter, or anywhere, some outside the shot) when ``body``."""
    n = rng.randint(1, 48)
    ranges, f = [], rng.randint(0, 3)
    while f < n and len(ranges) < 5:
        e = min(n - 1, f + rng.randint(0, 3 * koma))
        ranges.append((f, e))
        f = e + 1 + rng.choice([0, 1, koma - 1, koma, koma + 1, 2 * koma, 3 * koma - 1,
                                3 * koma, rng.randint(0, 4 * koma)])
    starts = None
    if body:
        if rng.random() < 0.5:
            starts = rng.sample(range(-2, n + 3), rng.randint(0, n + 4))
        else:
            starts, x = [], rng.randint(-1, 2)
            step = rng.randint(1, 5)
            while x < n + 3:
                starts.append(x)
                x += max(1, step + rng.choice([0, 0, 0, 1, -1, 2]))
    return n, ranges, starts


@pytest.mark.parametrize("koma", [1, 2, 3, 4])
@pytest.mark.parametrize("body", [False, True])
def test_the_layout_is_its_rule_on_random_shots(koma, body):
    rng = random.Random(f"layout:{koma}:{body}")
    for _ in range(400):
        n, ranges, starts = random_shot(rng, koma, body)
        assert layout(n, ranges, koma, starts) == reference_holds(n, ranges, koma, starts), \
            (n, ranges, koma, starts)


@pytest.mark.parametrize("koma", [2, 3, 4])
def test_the_body_phase_layout_is_its_rule_around_every_onset(koma):
    """One range after another, with body drawings every ``koma`` frames shifted so that each
    onset falls on a drawing, one frame after one, one before one, or two away."""
    for len1 in range(1, 2 * koma + 2):
        for gap in range(0, 3 * koma + 1):
            for shift in range(koma):
                for extra in ([], [len1 + gap + 2], [len1 + gap + 4]):
                    s2, e2 = len1 + 1 + gap, len1 + 1 + gap + koma
                    n = e2 + 2
                    starts = sorted({*range(shift, n, koma), *extra})
                    ranges = [(1, len1), (s2, e2)]
                    assert layout(n, ranges, koma, starts) == \
                        reference_holds(n, ranges, koma, starts), (ranges, koma, starts)


def test_body_drawings_at_the_shots_edges_are_the_only_ones_that_count():
    # frame 0 is a drawing (the onset of a range at 1 leads to it), the frame after the shot
    # is none (a last range of one frame keeps its own frame)
    assert layout(8, [(1, 3)], 2, [0, 5]) == [(0, 1, "speech", 0, 0), (2, 4, "speech", 0, 1),
                                               (5, 7, "closed", 0, -1)]
    assert layout(8, [(1, 3)], 2, [-1, 2, 5]) == [(2, 4, "speech", 0, 0),
                                                  (5, 7, "closed", 0, -1)]
    assert layout(8, [(7, 7)], 2, [0, 8]) == [(7, 7, "speech", 0, 0)]
    assert layout(8, [(6, 7)], 2, [0, 7]) == [(7, 7, "speech", 0, 0)]


# ---------------------------------------------------------------------------
# the random mouth


def reference_pick(seed, range_start, hold, choices):
    digest = hashlib.blake2b(f"{seed}:{range_start}:{hold}".encode("ascii"), digest_size=8).digest()
    return choices[int.from_bytes(digest, "big") % len(choices)]


def reference_track(n, ranges, koma, seed, body=None):
    """`mouth_track` from its docstring, over the reference layout."""
    ranges = sorted(ranges)
    track = [C] * n
    previous = C
    for first, last, kind, r, index in reference_holds(n, ranges, koma, body):
        if kind == "closed":
            shape = C
        elif kind == "pause":
            shape = M if previous is O else previous
        else:
            allowed = [s for s in (C, M, O) if s is not previous
                       and not (index == 0 and s is C)]
            shape = reference_pick(seed, ranges[r][0], index, allowed)
        track[first:last + 1] = [shape] * (last - first + 1)
        previous = shape
    return track


@pytest.mark.parametrize("body", [False, True])
def test_the_random_mouth_is_its_rule_on_random_shots(body):
    rng = random.Random(f"track:{body}")
    for _ in range(300):
        koma = rng.randint(1, 4)
        n, ranges, starts = random_shot(rng, koma, body)
        seed = rng.choice([0, 1, -7, 2**40])
        assert mouth_track(n, ranges, koma, seed, body_starts=starts) == \
            reference_track(n, ranges, koma, seed, starts), (n, ranges, koma, seed, starts)


# ---------------------------------------------------------------------------
# the mouth from audio, on an analysis made to measure


def analysis(loud, ranges, th=AudioThresholds()):
    """A `SpeechAnalysis` whose mouth frame ``f`` has the loudness ``loud[f]`` (speech level 1,
    floor 0, no offset) and whose speech ranges are ``ranges``."""
    n = len(loud)
    loud = np.asarray(loud, dtype=np.float64)
    wav = audio.Wav(Path("made.wav"), 8000, 1, 16, "pcm", np.zeros(8000 * n // 24))
    return SpeechAnalysis(wav, n, 0, th, 0, 1.0, loud, np.zeros((n, 8)), tuple(ranges),
                          tuple(ranges), 0.0, loud ** 2, 0)


def audio_mouth(monkeypatch, loud, ranges, koma, body=None, th=AudioThresholds()):
    made = analysis(loud, ranges, th)
    monkeypatch.setattr(mouth_module, "analyse_speech", lambda wav, n, offset, t: made)
    return made, mouth_from_audio(made.wav, len(loud), koma, 0, th, body_starts=body)


def reference_audio(speech, koma, body=None):
    """`mouth_from_audio`'s holds from docs/audio.md (steps 8-10 and the shout): ``(first,
    last, loudness, pick, shape, kind)`` each, and the shape of every frame."""
    n, th, ranges = speech.n_frames, speech.thresholds, speech.ranges
    loud_frames = [speech.loudness(f, f) >= SHOUT_LEVEL for f in range(n)]
    shouts, f = [], 0
    while f < n:
        g = f
        while g < n and loud_frames[g]:
            g += 1
        if g - f >= SHOUT_FRAMES:
            shouts.append((f, g - 1))
        f = g + 1

    def pick(r):
        return C if r < th.mid else M if r < th.open else O

    def loudness(first, last, r):
        s, e = ranges[r]
        a, b = max(first, s), min(last, e)
        return speech.loudness(a, b) if a <= b else speech.loudness(first, last)

    lay = reference_holds(n, ranges, koma, body)
    out, previous = [], C
    for j, (first, last, kind, r, index) in enumerate(lay):
        if kind == "closed":
            previous = C
            continue
        if kind == "pause":
            shape = M if previous is O else previous
            nf, nl, nkind, nr, nindex = lay[j + 1]
            if nkind == "speech" and nindex == 0:
                own = pick(loudness(nf, nl, nr))
                if (M if own is C else own) is shape:
                    shape = C  # the next syllable's own shape: close in the pause instead
            out.append((first, last, speech.loudness(first, last), shape, shape, "pause"))
            previous = shape
            continue
        level = loudness(first, last, r)
        chosen = shape = pick(level)
        if shape is previous:
            if shape is not M:
                shape = M
            else:
                shape = C if level - th.mid < th.open - level else O
        if index == 0 and shape is C:
            shape = O if previous is M else M
        if any(a <= first and last <= b + 1 for a, b in shouts):
            shape = O
        out.append((first, last, level, chosen, shape, "speech"))
        previous = shape
    track = [C] * n
    for first, last, _, _, shape, _ in out:
        track[first:last + 1] = [shape] * (last - first + 1)
    return out, track, shouts


#: loudness on and around the thresholds (mid 0.3, open 0.6, their middle 0.45, the shout 0.8)
LEVELS = (0.0, 0.1, 0.2999, 0.3, 0.3001, 0.45, 0.4501, 0.4499, 0.5999, 0.6, 0.6001, 0.79,
          0.8, 1.0, 1.3)


def random_dialogue(rng, koma, body):
    n, ranges, starts = random_shot(rng, koma, body)
    loud = [rng.choice(LEVELS) for _ in range(n)]
    if rng.random() < 0.4 and n > 20:  # a shout, a frame short of the rule or longer
        a = rng.randint(0, n - 17)
        for f in range(a, min(n, a + rng.choice([SHOUT_FRAMES - 1, SHOUT_FRAMES, 20]))):
            loud[f] = rng.choice((0.8, 0.9, 1.2))
    return loud, ranges, starts


def compare_audio(monkeypatch, loud, ranges, starts, koma):
    speech, m = audio_mouth(monkeypatch, loud, ranges, koma, starts)
    want, track, shouts = reference_audio(speech, koma, starts)
    got = [(h.first, h.last, h.loudness, h.pick, h.shape, h.kind) for h in m.holds]
    assert got == want, (loud, ranges, koma, starts)
    assert list(m.shapes) == track
    assert shout_runs(speech) == shouts
    assert (m.koma, m.phase, m.ranges) == (koma, "speech" if starts is None else "body",
                                           tuple(ranges))


@pytest.mark.parametrize("part", [0, 1])
@pytest.mark.parametrize("koma", [1, 2, 3, 4])
@pytest.mark.parametrize("body", [False, True])
def test_the_audio_mouth_is_its_rule_on_random_dialogues(monkeypatch, koma, body, part):
    rng = random.Random(f"audio:{koma}:{body}:{part}")
    for _ in range(50):
        compare_audio(monkeypatch, *random_dialogue(rng, koma, body), koma)


def test_the_audio_shapes_worked_by_hand(monkeypatch):
    # on 1s each hold is one frame: the loudness is the frame's
    loud = [0.0, 0.7, 0.7, 0.7, 0.45, 0.45, 0.2999, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    _, m = audio_mouth(monkeypatch, loud, [(1, 7)], 1)
    # open, open again -> mid, open, mid, mid again (0.45: a tie) -> open, closed, mid
    assert [h.shape for h in m.holds] == [O, M, O, M, O, C, M]
    assert [h.pick for h in m.holds] == [O, O, O, M, M, C, M]
    assert m.shapes == (C, O, M, O, M, O, C, M, C, C, C, C, C, C)
    # an onset is never closed: after a closed mouth mid, after a mid rest open
    _, m = audio_mouth(monkeypatch, [0.1] * 4 + [0.0] * 4, [(0, 3)], 2)
    assert [h.shape for h in m.holds] == [M, C]
    loud = [0.45, 0.45, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0]
    _, m = audio_mouth(monkeypatch, loud, [(0, 1), (2, 3)], 2)
    assert [(h.first, h.last, h.kind, h.shape) for h in m.holds] == [
        (0, 1, "speech", M), (2, 3, "speech", O)]
    # (after a rest the quiet onset closes the rest instead, and opens mid after it)
    loud = [0.45, 0.45, 0.0, 0.0, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    _, m = audio_mouth(monkeypatch, loud, [(0, 1), (4, 5)], 2)
    assert [(h.first, h.last, h.kind, h.shape) for h in m.holds] == [
        (0, 1, "speech", M), (2, 3, "pause", C), (4, 5, "speech", M)]


def test_a_rest_closes_when_the_next_syllable_says_its_shape(monkeypatch):
    # open, then a medium pause: the rest is mid; the next syllable is quiet (mid by its own
    # loudness): the mouth closes in the pause so that the syllable reads mid
    loud = [0.0] + [0.9] * 3 + [0.0] * 4 + [0.4] * 3 + [0.0] * 5
    _, m = audio_mouth(monkeypatch, loud, [(1, 3), (8, 10)], 3)
    assert [(h.first, h.last, h.kind, h.shape) for h in m.holds] == [
        (1, 3, "speech", O), (4, 7, "pause", C), (8, 10, "speech", M)]
    # the next syllable closed by its loudness is an onset (mid): closes too
    loud[8:11] = [0.1] * 3
    _, m = audio_mouth(monkeypatch, loud, [(1, 3), (8, 10)], 3)
    assert [h.shape for h in m.holds] == [O, C, M]
    # loud: the rest stays mid
    loud[8:11] = [0.9] * 3
    _, m = audio_mouth(monkeypatch, loud, [(1, 3), (8, 10)], 3)
    assert [h.shape for h in m.holds] == [O, M, O]
    # the rest at the end of the shot, before a last range of one hold (the last hold of all)
    loud = [0.0] + [0.9] * 3 + [0.0] * 4 + [0.4] * 2
    _, m = audio_mouth(monkeypatch, loud, [(1, 3), (8, 9)], 3)
    assert [(h.first, h.last, h.kind, h.shape) for h in m.holds] == [
        (1, 3, "speech", O), (4, 7, "pause", C), (8, 9, "speech", M)]


def test_a_shout_holds_the_open_mouth_from_18_loud_frames(monkeypatch):
    for length, shouting in ((SHOUT_FRAMES - 1, False), (SHOUT_FRAMES, True)):
        loud = [0.0] * 2 + [SHOUT_LEVEL] * length + [0.0] * 6
        speech, m = audio_mouth(monkeypatch, loud, [(2, 1 + length)], 3)
        assert shout_runs(speech) == ([(2, 1 + length)] if shouting else [])
        speaking = [h.shape for h in m.holds if h.kind == "speech"]
        assert speaking == ([O] * len(speaking) if shouting else
                            [O if i % 2 == 0 else M for i in range(len(speaking))])
    # just below the level: no shout
    speech, _ = audio_mouth(monkeypatch, [0.0] + [0.7999] * 20 + [0.0], [(1, 20)], 3)
    assert shout_runs(speech) == []


# ---------------------------------------------------------------------------
# the shout's shake


def reference_shake(holds, shouts, n, px, seed):
    shaken = [False] * n
    for h in holds:
        if h.kind == "speech" and any(a <= h.first and h.last <= b + 1 for a, b in shouts):
            for f in range(h.first, h.last + 1):
                shaken[f] = True
    if px == 0 or not any(shaken):
        return ()
    out, previous = [], None
    for f in range(n):
        if not shaken[f]:
            out.append((0, 0))
            previous = None
            continue
        ways = [(dx * px, dy * px) for dx, dy in SHAKE_DIRECTIONS]
        if previous is not None:
            ways.remove(previous)
        digest = hashlib.blake2b(f"{seed}:shake:{f}".encode("ascii"), digest_size=8).digest()
        previous = ways[int.from_bytes(digest, "big") % len(ways)]
        out.append(previous)
    return tuple(out)


def test_the_shake_is_its_rule_on_random_layouts():
    rng = random.Random("shake")
    for _ in range(150):
        koma = rng.randint(1, 4)
        n, ranges, starts = random_shot(rng, koma, rng.random() < 0.5)
        holds = mouth_holds(n, ranges, koma, body_starts=starts)
        shouts = []
        for _ in range(rng.randint(0, 2)):
            a = rng.randint(0, n - 1)
            shouts.append((a, min(n - 1, a + rng.randint(0, 25))))
        px, seed = rng.choice([0, 1, 2, 5]), rng.choice([0, 3, -1])
        assert shout_shake(holds, shouts, n, px, seed) == \
            reference_shake(holds, shouts, n, px, seed), (holds, shouts, n, px, seed)


def test_the_shake_covers_the_holds_inside_a_shout_and_the_frame_after():
    holds = [MouthHold(0, 2, "speech", 0, 0), MouthHold(3, 5, "speech", 0, 1),
             MouthHold(6, 8, "pause", 0, -1), MouthHold(9, 11, "speech", 1, 0)]
    # the shout 3-4: the hold 3-5 ends on the frame after it and shakes, 0-2 starts before it
    shake = shout_shake(holds, [(3, 4)], 12, 1)
    assert [f for f, d in enumerate(shake) if d != (0, 0)] == [3, 4, 5]
    assert all(a != b for a, b in zip(shake[3:5], shake[4:6]))
    # a pause inside a shout does not shake; a hold starting on the shout's first frame does
    shake = shout_shake(holds, [(6, 12)], 12, 2)
    assert [f for f, d in enumerate(shake) if d != (0, 0)] == [9, 10, 11]
    assert {abs(v) for d in shake for v in d} <= {0, 2}
    assert shout_shake(holds, [(6, 12)], 12, 0) == ()
    assert shout_shake(holds, [(1, 12)], 12, 1)[:3] == ((0, 0),) * 3


# ---------------------------------------------------------------------------
# speech on the mouth channel


def test_a_mouth_that_only_opens_is_held_even_at_tolerance_0():
    # a step on the way up is no turn: with no tolerance the turns still need to come back by
    # a millionth of the range, so a flat frame is not a peak and a trough
    x = np.array([0.0, 0.2, 0.4, 0.4, 0.6, 0.8, 1.0])
    speech, held = mouth_module.find_speech(x, 0.0, 1.0, tolerance=0.0, held_frames=12)
    assert speech == []
    assert [(r.first, r.last, r.rule) for r in held] == [
        (1, 6, "held: the mouth opens or closes without turning")]
    speech, _ = mouth_module.find_speech(x * 1e9, 0.0, 1e9, tolerance=0.0, held_frames=12)
    assert speech == []


def test_a_heard_hold_without_a_sound_on_its_middle_says_the_most_heard_on_all_its_frames():
    # the hold 2-6 hears nothing on its middle frame 4: "a" twice (its last frame too) wins
    # over "i" once; without its last frame it would be a tie, which the earliest wins
    heard = [None, None, "i", "a", None, None, "a"] + [None] * 5
    holds, shapes, said = mouth_module.heard_holds(12, [(2, 6)], heard, 5)
    assert [(h.first, h.last, h.kind) for h in holds] == [(2, 6, "speech"), (7, 11, "closed")]
    assert said == ["a", None] and shapes == [O, C]
    heard[6] = None
    assert mouth_module.heard_holds(12, [(2, 6)], heard, 5)[2] == ["i", None]
    # nothing heard on the hold at all: the most heard on its range; nothing: closed (n)
    heard = [None] * 8 + ["e", "o", "e", None]
    holds, shapes, said = mouth_module.heard_holds(12, [(2, 11)], heard, 3)
    assert said[:2] == ["e", "e"] and shapes[:2] == [M, M]
    assert mouth_module.heard_holds(12, [(2, 4)], [None] * 12, 3)[2] == ["n", None]


# ---------------------------------------------------------------------------
# the mouth saying a line


def reference_spread(syllables, ranges):
    """`spread_syllables` from its docstring and `spread_sounds`'s."""
    said = []
    for text, sound in syllables:
        if sound != "-":
            said.append((text, sound))
        elif said and said[-1][1] != "|":
            said.append((text, said[-1][1]))  # a lengthened vowel says the vowel before it
    phrases, current = [], []
    for item in said + [("", "|")]:
        if item[1] == "|":
            if current:
                phrases.append(current)
            current = []
        else:
            current.append(item)
    if not ranges:
        return []
    if len(phrases) < 2 or len(phrases) > len(ranges):
        phrases = [[x for p in phrases for x in p]]
    # cut at the widest silences (the earlier of a tie), one phrase a group
    silences = [(ranges[i + 1][0] - ranges[i][1], i) for i in range(len(ranges) - 1)]
    widest = sorted(silences, key=lambda w: (-w[0], w[1]))[:len(phrases) - 1]
    cuts = [0] + sorted(i + 1 for _, i in widest) + [len(ranges)]
    out = []
    for phrase, g0, g1 in zip(phrases, cuts, cuts[1:]):
        frames = [b - a + 1 for a, b in ranges[g0:g1]]
        before = 0
        for k in range(len(frames)):
            upto = round(len(phrase) * sum(frames[:k + 1]) / sum(frames))
            mine = phrase[before:upto]
            if not mine and phrase:  # at least one sound: the one where the phrase is
                mine = [phrase[min(before, len(phrase) - 1)]]
            out.append(mine)
            before = upto
    return out


def reference_times(syllables, ranges):
    """`syllable_times`: each range's sounds spread evenly over its frames."""
    out = []
    for (first, last), mine in zip(ranges, reference_spread(syllables, ranges)):
        frames = last - first + 1
        owner = [min(int((f - first + 0.5) * len(mine) / frames), len(mine) - 1)
                 for f in range(first, last + 1)]
        at = first
        for k, (text, sound) in enumerate(mine):
            own = [first + i for i, o in enumerate(owner) if o == k]
            a, b = (own[0], own[-1]) if own else (at, at)
            out.append((text, sound, a, b))
            at = b
    return out


def random_line(rng):
    syllables = [(f"t{k}", rng.choice("aiueon-|--||")) for k in range(rng.randint(0, 12))]
    ranges, f = [], rng.randint(0, 3)
    for _ in range(rng.randint(0, 5)):
        e = f + rng.choice([0, 1, 2, 5, 11])
        ranges.append((f, e))
        f = e + 1 + rng.choice([1, 2, 4, 4, 9])
    return syllables, ranges


@pytest.mark.parametrize("part", range(3))
def test_a_line_is_spread_and_timed_by_its_rule_on_random_lines(part):
    rng = random.Random(f"line:{part}")
    for _ in range(300):
        syllables, ranges = random_line(rng)
        assert mouth_module.spread_syllables(syllables, ranges) == \
            reference_spread(syllables, ranges), (syllables, ranges)
        assert [(y.text, y.sound, y.first, y.last)
                for y in mouth_module.syllable_times(syllables, ranges)] == \
            reference_times(syllables, ranges), (syllables, ranges)


def test_spreading_a_line_worked_by_hand():
    # two phrases over three ranges: cut at the widest silence (10 frames, between 1 and 2)
    said = [("あ", "a"), ("ー", "-"), ("、", "|"), ("い", "i"), ("う", "u"), ("え", "e")]
    assert mouth_module.spread_syllables(said, [(0, 3), (6, 9), (20, 21)]) == [
        [("あ", "a")], [("ー", "a")], [("い", "i"), ("う", "u"), ("え", "e")]]
    # a tie of silences cuts at the first; a lengthening after a pause says nothing
    assert mouth_module.spread_sounds(list("a|-i"), [(0, 1), (5, 6), (10, 11)]) == [
        ["a"], ["i"], ["i"]]
    # more phrases than ranges: the whole line over the ranges, by voiced frames (3 + 1)
    assert mouth_module.spread_sounds(list("a|i|u|e"), [(0, 2), (6, 6)]) == [
        ["a", "i", "u"], ["e"]]
    assert mouth_module.spread_sounds(list("ai"), []) == []
    # fewer sounds than ranges: every range says one (the phrase's sound where it is)
    assert mouth_module.spread_sounds(["o"], [(0, 1), (4, 5), (8, 9)]) == [["o"], ["o"], ["o"]]
    times = mouth_module.syllable_times([("a", "a"), ("i", "i"), ("u", "u")], [(4, 5)])
    assert [(y.text, y.first, y.last) for y in times] == [("a", 4, 4), ("i", 4, 4), ("u", 5, 5)]


def reference_saying(n, ranges, koma, body, shouts, vowels, sound_of):
    """The holds, shapes and sounds of a mouth that says sounds (`vowel_holds`,
    `heard_holds`): ``sound_of(r, first, last)`` is a speech hold's sound; its shape is the
    sound's (a / o open, i / e mid, u / n closed), its own drawing when the rig has it, open in
    a shout; a pause rests, a closing closes."""
    lay = reference_holds(n, ranges, koma, body)
    shapes, said, previous = [], [], C
    for first, last, kind, r, _ in lay:
        sound = None
        if kind == "closed":
            shape = C
        elif kind == "pause":
            shape = M if previous is O else previous
        else:
            sound = sound_of(r, first, last)
            if any(p <= first and last <= q + 1 for p, q in shouts):
                shape = O
            elif sound in vowels:
                shape = Vowel(sound)
            else:
                shape = {"a": O, "o": O, "i": M, "e": M, "u": C, "n": C}[sound]
        shapes.append(shape)
        said.append(sound)
        previous = shape.shape if isinstance(shape, Vowel) else shape
    return [(h[0], h[1], h[2]) for h in lay], shapes, said


def reference_said(n, ranges, sounds, koma, body, shouts, vowels):
    """`vowel_holds` from its docstring: each speech hold shows the sound at the middle of its
    speech frames."""
    per_range = reference_spread([(x, x) for x in sounds], ranges)

    def sound_of(r, first, last):
        s, e = ranges[r]
        a, b = max(first, s), min(last, e)
        middle = (a + b) / 2 if a <= b else (first + last) / 2
        mine = [x for _, x in per_range[r]]
        if not mine:
            return "n"
        k = int((middle - s + 0.5) * len(mine) / (e - s + 1))
        return mine[max(0, min(k, len(mine) - 1))]

    return reference_saying(n, ranges, koma, body, shouts, vowels, sound_of)


def random_saying(rng):
    """koma, a random shot (speech or body phase) and sometimes a shout."""
    koma = rng.randint(1, 4)
    n, ranges, starts = random_shot(rng, koma, rng.random() < 0.5)
    shouts = [] if rng.random() < 0.6 else [(rng.randint(0, n - 1), rng.randint(0, n))]
    return koma, n, ranges, starts, shouts


@pytest.mark.parametrize("part", range(3))
def test_the_vowel_mouth_is_its_rule_on_random_lines(part):
    rng = random.Random(f"vowels:{part}")
    for _ in range(120):
        koma, n, ranges, starts, shouts = random_saying(rng)
        sounds = [rng.choice("aiueon-|") for _ in range(rng.randint(0, 14))]
        vowels = rng.choice([(), ("a", "i", "u", "e", "o", "n"), ("o",)])
        holds, shapes, said = mouth_module.vowel_holds(n, ranges, sounds, koma,
                                                       body_starts=starts, shouts=shouts,
                                                       vowels=vowels)
        assert ([(h.first, h.last, h.kind) for h in holds], shapes, said) == \
            reference_said(n, ranges, sounds, koma, starts, shouts, vowels), \
            (n, ranges, sounds, koma, starts, shouts, vowels)


def reference_heard(n, ranges, heard, koma, body, shouts):
    """`heard_holds` from its docstring: the sound heard on the middle frame (a half rounded
    up), else the most heard on the hold's speech frames, else on its range, else ``n``."""
    def most(a, b):
        seen = [x for x in heard[a:b + 1] if x is not None]
        if not seen:
            return None
        best = max(seen.count(x) for x in seen)
        return next(x for x in seen if seen.count(x) == best)  # the earliest of a tie

    def sound_of(r, first, last):
        s, e = ranges[r]
        a, b = max(first, s), min(last, e)
        if a > b:
            a, b, middle = s, e, (first + last) / 2
        else:
            middle = (a + b) / 2
        f = min(max(int(middle + 0.5), a), b)
        return heard[f] or most(a, b) or most(s, e) or "n"

    return reference_saying(n, ranges, koma, body, shouts, (), sound_of)


@pytest.mark.parametrize("part", range(2))
def test_the_heard_mouth_is_its_rule_on_random_recognitions(part):
    rng = random.Random(f"heard:{part}")
    for _ in range(120):
        koma, n, ranges, starts, shouts = random_saying(rng)
        heard = [rng.choice([None, None, "a", "i", "u", "e", "o", "n"]) for _ in range(n)]
        holds, shapes, said = mouth_module.heard_holds(n, ranges, heard, koma,
                                                       body_starts=starts, shouts=shouts)
        assert ([(h.first, h.last, h.kind) for h in holds], shapes, said) == \
            reference_heard(n, ranges, heard, koma, starts, shouts), \
            (n, ranges, heard, koma, starts, shouts)


def test_heard_syllables_are_the_runs_of_one_phone_and_sound():
    heard = [("AY", "a"), ("AY", "a"), None, ("AY", "a"), ("K", "n"), ("K", "u"), ("K", "u")]
    assert [(y.text, y.sound, y.first, y.last)
            for y in mouth_module.heard_syllables(heard)] == [
        ("AY", "a", 0, 1), ("AY", "a", 3, 3), ("K", "n", 4, 4), ("K", "u", 5, 6)]
    assert mouth_module.heard_syllables([]) == ()


# ---------------------------------------------------------------------------
# the mouth of a planned shot


@pytest.fixture(scope="module")
def wave_shot():
    from rigkit import ROOT
    from sakuga_render.cutout import open_rig
    from sakuga_render.motion import load_motion
    from sakuga_render.shot import load_shot

    shot = load_shot(ROOT / "rigs" / "hana" / "wave.shot.json")
    rig = open_rig(shot.rig_path)
    return shot, rig, load_motion(shot.motion_path, rig)


def talking_wav(n_frames):
    """Two loud syllables (frames 10-30 and 50-70 on the sound's grid)."""
    rate = 8000
    t = np.arange(rate * n_frames // 24) / rate
    tone = sum(np.sin(2 * np.pi * k * 200 * t + k) / k for k in range(1, 5)) / 1.6
    x = np.where(((t >= 10 / 24) & (t < 31 / 24)) | ((t >= 50 / 24) & (t < 71 / 24)), 0.8, 0.0)
    return audio.Wav(Path("talk.wav"), rate, 1, 16, "pcm", x * tone)


def plan_with(wave_shot, dialogue=None, **mouth):
    from dataclasses import replace

    from sakuga_render.plan import build_plan

    shot, rig, motion = wave_shot
    settings = replace(shot.settings, mouth=replace(shot.settings.mouth, **mouth))
    return build_plan(shot.name, rig, motion, settings, settings_file="s.shot.json",
                      dialogue=dialogue)


def test_a_plan_with_audio_but_no_dialogue_says_how_to_give_it(wave_shot):
    from sakuga_render.errors import SettingsError

    with pytest.raises(SettingsError) as info:
        plan_with(wave_shot, audio=Path("talk.wav"))
    assert str(info.value) == (
        "s.shot.json: sakuga.mouth.audio names talk.wav but no decoded dialogue was given: "
        "pass dialogue=read_wav(path) (or plan the shot with sakuga_render.api)")
    # a smooth shot needs none (its mouth is the motion's)
    from dataclasses import replace

    from sakuga_render.plan import build_plan

    shot, rig, motion = wave_shot
    smooth = replace(shot.settings, smooth=True,
                     mouth=replace(shot.settings.mouth, audio=Path("talk.wav")))
    plan = build_plan(shot.name, rig, motion, smooth)
    assert plan.mouth.audio is None


def test_the_audio_mouths_errors_name_the_shot_and_the_setting(wave_shot):
    from sakuga_render.errors import SettingsError

    with pytest.raises(SettingsError) as info:
        plan_with(wave_shot, talking_wav(101), audio=Path("talk.wav"), audio_offset=30)
    assert str(info.value) == ("s.shot.json: sakuga.mouth: audio offset must be an integer "
                               "from -24 to 24 (got 30)")


def test_the_mouth_says_the_phones_it_hears(wave_shot, monkeypatch):
    from sakuga_render.errors import SettingsError
    from sakuga_render.face.phones import Phone, heard_sounds

    phones = [Phone("SIL", 0.0, 0.4), Phone("HH", 0.4, 0.5), Phone("AA", 0.5, 0.9),
              Phone("IY", 0.9, 1.3), Phone("SIL", 1.3, 2.1), Phone("UW", 2.1, 3.0),
              Phone("SIL", 3.0, 4.3)]
    monkeypatch.setattr(mouth_module, "recognise_phones", lambda wav: phones)
    dialogue = talking_wav(101)
    plan = plan_with(wave_shot, dialogue, audio=Path("talk.wav"), phones=True, phase="speech")
    heard = heard_sounds(phones, 101, 1)
    syllables = mouth_module.heard_syllables(heard)
    assert plan.mouth.syllables == syllables and len(syllables) >= 3
    assert plan.mouth.line == tuple(y.sound for y in syllables)
    ranges = plan.mouth.audio.ranges
    vowels = next(p for p in wave_shot[1].parameters if p.name == "mouth_open").vowels
    assert vowels  # (the sample's mouth draws its vowels)
    holds, shapes, said = mouth_module.heard_holds(101, ranges, [x and x[1] for x in heard], 3,
                                                   shouts=shout_runs(plan.mouth.audio),
                                                   vowels=vowels)
    track = mouth_module.holds_track(101, holds, shapes)
    mouth = next(c for c in plan.channels if c.target.label == "mouth_open")
    assert list(mouth.shapes) == track
    want = [None] * 101
    for h, sound in zip(holds, said):
        want[h.first:h.last + 1] = [sound] * (h.last - h.first + 1)
    assert list(plan.mouth.sounds) == want and "a" in want and "u" in want
    # without phones: the loudness mouth, no sounds
    plain = plan_with(wave_shot, dialogue, audio=Path("talk.wav"), phase="speech")
    assert plain.mouth.line == () and plain.mouth.sounds == ()

    def deaf(wav):
        raise SettingsError("phone recognition needs pocketsphinx")
    monkeypatch.setattr(mouth_module, "recognise_phones", deaf)
    with pytest.raises(SettingsError) as info:
        plan_with(wave_shot, dialogue, audio=Path("talk.wav"), phones=True)
    assert str(info.value) == ("s.shot.json: sakuga.mouth.phones: phone recognition needs "
                               "pocketsphinx")


# ---------------------------------------------------------------------------
# speech and held mouths on the mouth channel, by their rules


def reference_find_speech(x, low, high, tolerance, held_frames):
    """`find_speech` from its docstring (the turns are `keys.turning_points`')."""
    from sakuga_render.keys import turning_points

    t = tolerance * (high - low)
    turns = turning_points(np.asarray(x, dtype=np.float64), max(t, 1e-6 * (high - low)))
    speech, held = [], []
    f, n = 0, len(x)
    while f < n:
        if not x[f] - low > t:
            f += 1
            continue
        g = f
        while g + 1 < n and x[g + 1] - low > t:
            g += 1
        # held stretches, greedy from the left
        stretches, i = [], f
        while i <= g:
            j = i
            while j < g and max(x[i:j + 2]) - min(x[i:j + 2]) <= t:
                j += 1
            if j - i + 1 >= held_frames:
                stretches.append((i, j))
                i = j + 1
            else:
                i += 1
        start = f
        pieces = []
        for p, q in stretches:
            if p > start:
                pieces.append((start, p - 1))
            held.append((p, q, f"held: the mouth stays open without moving for {q - p + 1} "
                               "frames"))
            start = q + 1
        if start <= g:
            pieces.append((start, g))
        for p, q in pieces:
            k = sum(p <= turn <= q for turn in turns)
            if k == 1:
                speech.append((p, q, "moves: the mouth turns 1 time"))
            elif k:
                speech.append((p, q, f"moves: the mouth turns {k} times"))
            else:
                held.append((p, q, "held: the mouth opens or closes without turning"))
        f = g + 1
    return speech, sorted(held, key=lambda r: r[0])


@pytest.mark.parametrize("part", range(3))
def test_speech_and_held_mouths_are_their_rule_on_random_curves(part):
    rng = random.Random(f"speech:{part}")
    for _ in range(200):
        n = rng.randint(1, 40)
        # quarter steps with a tolerance of a quarter: stretches exactly at the tolerance
        x = [rng.choice((0.0, 0.0, 0.25, 0.5, 0.75, 1.0)) for _ in range(n)]
        if rng.random() < 0.5:  # runs of one value (held stretches)
            a = rng.randint(0, n - 1)
            x[a:a + rng.randint(1, 14)] = [rng.choice((0.5, 0.75, 1.0))] * 14
            x = x[:n]
        tolerance, held_frames = rng.choice([(0.25, 3), (0.25, 1), (0.0, 4), (0.2, 12)])
        speech, held = mouth_module.find_speech(np.array(x), 0.0, 1.0, tolerance, held_frames)
        want = reference_find_speech(x, 0.0, 1.0, tolerance, held_frames)
        assert ([(r.first, r.last, r.rule) for r in speech],
                [(r.first, r.last, r.rule) for r in held]) == want, (x, tolerance, held_frames)
        assert mouth_module.speech_ranges(np.array(x), 0.0, 1.0, tolerance) == [
            (a, b) for a, b, _ in reference_find_speech(x, 0.0, 1.0, tolerance, 12)[0]]


class _Curve:
    """A channel whose value at a (fractional) time is the linear interpolation of ``v``."""

    def __init__(self, v):
        self.v = np.asarray(v, dtype=np.float64)

    def evaluate(self, times):
        return np.interp(np.asarray(times, dtype=np.float64), np.arange(len(self.v)), self.v)


def test_a_held_mouth_keeps_its_body_time_value_where_no_talking_hold_is(monkeypatch):
    from sakuga_render.timing import TimeMap

    rng = random.Random("held")
    for _ in range(200):
        koma = rng.randint(1, 4)
        n, ranges, _ = random_shot(rng, koma, False)
        drawn = mouth_holds(n, ranges, koma)
        v = [rng.choice((0.0, 0.1, 0.2, 0.6, 1.0)) for _ in range(n)]
        tau = np.sort(np.array([rng.choice((f, f + 0.5, f - 0.25)) for f in range(n)]))
        tau = np.clip(tau, 0, n - 1)
        tm = TimeMap(keys=(0, n - 1), tau=tau, drawing=np.arange(1, n + 1),
                     starts=np.ones(n, dtype=bool), is_key=np.zeros(n, dtype=bool))
        values = np.full(n, -1.0)
        shapes = tuple([C] * n)
        got_values, got_shapes = mouth_module._held_mouth(_Curve(v), tm, tuple(ranges), drawn,
                                                          values, shapes, 0.0, 0.1)
        speech = {f for a, b in ranges for f in range(a, b + 1)}
        talking = speech | {f for h in drawn if h.kind != "closed"
                            for f in range(h.first, h.last + 1)}
        at = _Curve(v).evaluate(tau)
        for f in range(n):
            held = (f not in talking and at[f] > 0.1 and int(np.floor(tau[f])) not in speech
                    and int(np.ceil(tau[f])) not in speech)
            assert got_values[f] == (at[f] if held else -1.0), (f, v, tau, ranges)
            assert got_shapes[f] is (None if held else C)


def test_the_shake_per_frame_and_its_changes():
    plan = mouth_module.MouthPlan(shake=((0, 0), (2, 0), (2, 0), (0, -2), (0, 0)))
    assert [plan.shake_at(f) for f in range(5)] == [(0, 0), (2, 0), (2, 0), (0, -2), (0, 0)]
    assert plan.shake_changes().tolist() == [True, False, True, True]
    still = mouth_module.MouthPlan()
    assert still.shake_at(7) == (0, 0) and still.shake_changes().tolist() == []
    # one axis changing is a change
    assert mouth_module.MouthPlan(shake=((1, 1), (1, -1), (-1, -1))).shake_changes().tolist() \
        == [True, True]


def test_shape_levels_are_0_1_2():
    assert mouth_module.shape_levels([C, M, O, O, C]).tolist() == [0, 1, 2, 2, 0]
    assert mouth_module.shape_levels([]).tolist() == []
