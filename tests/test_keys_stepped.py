"""Key finding in a motion that is already timed on koma (held drawings on 3s or more)."""

import numpy as np
import pytest

from sakuga_render.cutout import open_rig
from sakuga_render.keys import STEPPED_MAX_KOMA, find_keys, unstep
from sakuga_render.motion import Channel, Key, Motion, load_motion
from sakuga_render.plan import build_plan
from sakuga_render.shot import SakugaSettings, load_shot
from rigkit import ROOT


def on(x: np.ndarray, k: int, phase: int = 0) -> np.ndarray:
    """``x`` held on ``k``s: every frame shows the drawing of the last multiple of ``k``."""
    t = np.arange(len(x))
    return x[np.clip(((t + phase) // k) * k - phase, 0, len(x) - 1)]


SINE = np.sin(2 * np.pi * np.arange(97) / 48)
MOVE_REST_MOVE = np.r_[np.linspace(0, 1, 30), np.ones(20), np.linspace(1, 0, 30)]


@pytest.mark.parametrize("k", [3, 4, 5, 6])
@pytest.mark.parametrize("phase", [0, 1, 2])
def test_a_sine_on_koma_finds_the_keys_of_the_smooth_sine(k, phase):
    smooth = [f.frame for f in find_keys({"a": SINE})]
    stepped = find_keys({"a": on(SINE, k, phase)})
    frames = [f.frame for f in stepped]
    assert frames[0] == 0 and frames[-1] == 96, frames
    # each reversal of the smooth curve is found within a drawing of it
    assert all(min(abs(f - r) for f in frames) < k for r in smooth), (frames, smooth)
    # and nothing else: where the top falls between two drawings of the same value, the held
    # top's two ends are the keys (a rest and a start, as on any hold longer than the spacing)
    assert all(min(abs(f - r) for r in smooth) < 2 * k for f in frames), (frames, smooth)
    if len(frames) == len(smooth):
        assert all(f.reason == "a reverses" for f in stepped[1:-1])
    else:
        assert {f.reason for f in stepped[1:-1]} <= {"a reverses", "a comes to rest",
                                                     "a starts to move"}


@pytest.mark.parametrize("k", [3, 4])
def test_a_rest_on_koma_is_still_a_rest(k):
    found = find_keys({"a": on(MOVE_REST_MOVE, k)})
    reasons = {f.reason: f.frame for f in found}
    assert set(reasons) == {"start", "a comes to rest", "a starts to move", "end"}
    # the hold begins with the first drawing of the top value and ends with its last
    top = np.flatnonzero(on(MOVE_REST_MOVE, k) == 1.0)
    assert reasons["a comes to rest"] == top[0] and reasons["a starts to move"] == top[-1]


def test_unstep_draws_the_line_through_each_drawing():
    x = np.array([0.0, 0, 0, 3, 3, 3, 6, 6, 6, 9, 9, 9, 9, 9, 9, 9])
    assert unstep(x, 9.0).tolist() == [0, 1, 2, 3, 4, 5, 6, 7, 8] + [9] * 7
    # a hold longer than the drawings (a rest) keeps both its ends
    x = np.array([0.0, 0, 0, 2, 2, 2, 2, 2, 2, 2, 2, 5, 5, 5, 8, 8, 8, 11, 11, 11])
    assert unstep(x, 11.0).tolist() == [0, 2 / 3, 4 / 3] + [2] * 8 + [5, 6, 7, 8, 9, 10, 11,
                                                                         11, 11]


@pytest.mark.parametrize("k", [1, 2])
def test_a_smooth_channel_or_one_on_2s_is_left_as_it_is(k):
    x = on(SINE, k)
    assert unstep(x, 2.0) is x


def test_the_longest_koma_read_as_drawings():
    t = np.arange(6 * (STEPPED_MAX_KOMA + 1))
    for k, stepped in ((STEPPED_MAX_KOMA, True), (STEPPED_MAX_KOMA + 1, False)):
        x = on(t.astype(float), k)  # a steady move, held on ks
        assert (unstep(x, float(np.ptp(x))) is not x) == stepped, k


def test_drawings_must_hold_half_the_frames():
    # three 3-frame drawings, then a long hold: 9 of 20 frames are drawings, not half
    x = np.array([0.0] * 3 + [1.0] * 3 + [2.0] * 3 + [3.0] * 11)
    assert unstep(x, 3.0) is x
    x = x[:-1]  # 9 of 19: still not half
    assert unstep(x, 3.0) is x
    x = x[:-1]  # 9 of 18: half
    assert unstep(x, 3.0) is not x


def test_a_sample_motion_baked_on_3s_plans_the_keys_of_the_smooth_one():
    """The wave shot's motion sampled on every frame, but already held on 3s (as an exporter
    baking a stepped animation writes it): the plan finds the arm's reversals as it does in
    the smooth bake, not one segment for the whole shot."""
    shot = load_shot(ROOT / "rigs" / "hana" / "wave.shot.json")
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    frames = np.arange(101.0)

    def baked(k: int) -> Motion:
        chans = []
        for c in motion.channels:
            v = on(c.evaluate(frames), k)
            chans.append(Channel(c.target, tuple(Key(float(f), float(x))
                                                 for f, x in zip(frames, v))))
        return Motion("baked", motion.path, 101, tuple(chans))

    smooth = build_plan("baked", rig, baked(1), SakugaSettings(koma=3)).time_map.keys
    plan = build_plan("baked", rig, baked(3), SakugaSettings(koma=3))
    assert plan.key_source == "found"
    keys = plan.time_map.keys
    assert len(keys) == len(smooth) >= 6, (keys, smooth)
    assert all(abs(a - b) <= 3 for a, b in zip(keys, smooth)), (keys, smooth)


def test_a_hold_one_frame_longer_than_the_drawings_is_a_rest():
    # drawings of 3 frames and one of 4: the 4-frame hold keeps both its ends
    x = np.array([0.0] * 3 + [1.0] * 3 + [2.0] * 4 + [3.0] * 3 + [4.0] * 3)
    expected = [0, 1 / 3, 2 / 3, 1, 4 / 3, 5 / 3, 2, 2, 2, 2, 3, 10 / 3, 11 / 3, 4, 4, 4]
    assert np.allclose(unstep(x, 4.0), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_unstep_does_not_depend_on_the_channel_units(scale):
    x = on(SINE, 3)
    assert np.allclose(unstep(x * scale, 2.0 * scale), unstep(x, 2.0) * scale, rtol=1e-12,
                       atol=0)
    assert not np.array_equal(unstep(x * scale, 2.0 * scale), x * scale)  # it was unstepped
