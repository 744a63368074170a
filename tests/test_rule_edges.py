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


def _exr_attribute_names(data: bytes) -> list[str]:
    import struct

    names, i = [], 8  # magic number and version
    while data[i] != 0:
        end = data.index(b"\0", i)
        name = data[i:end].decode()
        kind_end = data.index(b"\0", end + 1)
        (size,) = struct.unpack_from("<i", data, kind_end + 1)
        names.append(name)
        i = kind_end + 5 + size
    return names


def test_exr_attributes_are_written_in_openexrs_order():
    """writers.exr_attr_order: the header lists its attributes sorted by name, as OpenEXR's own
    writer does (so the bytes do not depend on the order the code builds them in)."""
    from sakuga_render.io.images import encode_exr

    data = encode_exr(np.zeros((2, 3, 4), dtype=np.float16), frame=1)
    names = _exr_attribute_names(data)
    assert {"channels", "compression", "dataWindow", "lineOrder", "chromaticities"} <= set(names)
    assert names == sorted(names, key=str.encode)


@pytest.mark.parametrize("mode", ["multiply", "screen", "overlay", "darken", "lighten"])
def test_a_blended_layer_over_transparency_is_the_layer(mode):
    """raster.backdrop_term: with nothing below, any mode shows the layer itself (W3C: the
    source term cs (1 - ab))."""
    canvas = np.zeros((1, 2, 4), dtype=np.uint8)
    layer = np.array([[[100, 50, 25, 128], [200, 100, 0, 255]]], dtype=np.uint8)
    over(canvas, layer, 0, 0, mode)
    assert np.abs(canvas.astype(int) - layer.astype(int)).max() <= 1
