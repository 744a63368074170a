"""The edges of the core's rules: each test here holds a rule that a bug planted by
``tools/plant_bugs.py`` broke without any other test noticing (the bug is named)."""

from __future__ import annotations

import numpy as np
import pytest

from sakuga_render.audio import find_speech, speech_level
from sakuga_render.camera import view_matrix
from sakuga_render.raster import over


def test_a_syllable_reaches_back_over_its_rise_to_the_first_frame():
    """audio.back_reach: the rise before a range (>= off) joins it, back to frame 0 itself."""
    env = np.array([0.2, 0.5, 0.5, 0.0, 0.0, 0.0, 0.2, 0.5, 0.0])
    assert find_speech(env, on=0.25, off=0.12, gap=0, min_frames=1, back=True) == [(0, 2), (6, 7)]
    assert find_speech(env, on=0.25, off=0.12, gap=0, min_frames=1) == [(1, 2), (7, 7)]


def test_the_speech_level_ignores_frames_more_than_20_db_below_the_peak():
    """audio.voiced_db: a long quiet stretch (-26 dB) does not pull the speech level down."""
    env = np.concatenate([np.full(10, 1.0), np.full(300, 0.05)])
    assert speech_level(env) == 1.0
    env = np.concatenate([np.full(10, 1.0), np.full(300, 0.2)])  # -14 dB: voiced
    assert speech_level(env) == pytest.approx(0.2)


def test_the_camera_roll_turns_the_picture_the_other_way():
    """camera.roll_sign: a camera rolled 90 deg clockwise shows the right of the frame at its top."""
    v = view_matrix((0.0, 0.0, 1.0, 90.0), (100, 100))
    right_of_centre = v @ np.array([100.0, 50.0, 1.0])
    assert np.allclose(right_of_centre[:2], (50.0, 0.0), atol=1e-9)
    below = v @ np.array([50.0, 100.0, 1.0])
    assert np.allclose(below[:2], (100.0, 50.0), atol=1e-9)


def test_multiply_keeps_over_alpha():
    """raster.multiply_alpha: multiply mixes colours, its alpha is 'over' (a + b (1 - a))."""
    canvas = np.zeros((1, 1, 4), dtype=np.uint8)
    canvas[...] = (64, 64, 64, 128)   # premultiplied grey, half covered
    layer = np.zeros((1, 1, 4), dtype=np.uint8)
    layer[...] = (100, 50, 25, 128)
    over(canvas, layer, 0, 0, "multiply")
    s_a = d_a = 128 / 255
    assert abs(int(canvas[0, 0, 3]) - round((s_a + d_a * (1 - s_a)) * 255)) <= 1
