"""The edges of the core's rules: each test here holds a rule that a bug planted by
``tools/plant_bugs.py`` broke without any other test noticing (the bug is named)."""

from __future__ import annotations

import itertools
import math
import wave
from pathlib import Path

import numpy as np
from PIL import Image
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sakuga_render.audio import find_speech, read_wav, speech_level
from sakuga_render.camera import view_matrix
from sakuga_render.checks import finite
from sakuga_render.errors import SettingsError
from sakuga_render.keys import find_keys, merge_key_times, turning_points
from sakuga_render.motion import Channel, Key, Motion, Target
from sakuga_render.rig import Parameter, Role
from sakuga_render.shot import SakugaSettings
from sakuga_render.face.eyes import (BLINK_GAP_FRAMES, Blink, _eye_curves, _walk,
                                     blink_open_level, eye_track, find_blinks, merge_blinks,
                                     repaint_eye, rest_level)
from sakuga_render.face.mouth import (MouthHold, _in_shout, avoid_repeat, mouth_from_audio,
                                     mouth_holds)
from sakuga_render.face.mouth import find_speech as find_speech_ranges
from sakuga_render.raster import Source, over, placed_box, srgb_to_linear, warp_part
from sakuga_render.transform import affine_matrix, translate
from sakuga_render.shapes import Shape, check_curve, levels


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


def test_a_phrase_end_halfway_between_two_grid_frames_closes_late():
    """mouth.phrase_end_tie: on 2s, speech 2-6 ends halfway between the last change (6) and the
    next grid frame (8): the last hold is completed (closes late, at 8), not dropped."""
    holds = mouth_holds(12, [(2, 6)], 2)
    assert [(h.first, h.last, h.kind) for h in holds] == [
        (2, 3, "speech"), (4, 5, "speech"), (6, 7, "speech"), (8, 11, "closed")]


def test_an_onset_off_the_body_drawings_moves_a_frame_earlier_first():
    """mouth.onset_order: with body drawings one frame before and after, the mouth leads."""
    holds = mouth_holds(30, [(10, 20)], 3, body_starts=[0, 9, 11, 14, 17, 20, 23])
    assert holds[0].first == 9 and holds[0].kind == "speech"


def test_a_no_repeat_tie_goes_to_open():
    """mouth.repeat_tie: a repeated mid exactly halfway between the thresholds opens."""
    assert avoid_repeat(Shape.MID, Shape.MID, 0.5, 0.25, 0.75) is Shape.OPEN
    assert avoid_repeat(Shape.MID, Shape.MID, 0.5 - 2 ** -20, 0.25, 0.75) is Shape.CLOSED


def test_a_half_open_gap_of_six_frames_splits_a_blink_five_do_not():
    """eyes.gap_frames: an eye that half opens between two closings is one blink unless it stays
    half open for BLINK_GAP_FRAMES (6) frames."""
    def blinks(gap):
        v = np.array([1.0] * 10 + [0.0] * 2 + [0.7] * gap + [0.0] * 2 + [1.0] * 10)
        return find_blinks(v, 0.0, 1.0)
    assert len(blinks(5)) == 1
    assert len(blinks(6)) == 2


def test_blink_windows_that_touch_are_refused_by_eye_track():
    """eyes.overlap_check: two windows sharing a frame overlap (merge them first)."""
    a = Blink.from_runs(2, 4, 5, 8, 40)
    b = Blink.from_runs(a.end, a.end + 2, a.end + 3, a.end + 6, 40)
    with pytest.raises(SettingsError, match="overlap; merge them with merge_blinks first"):
        eye_track(40, [a, b])
    assert len(merge_blinks([[a], [b]], 40)) == 1


def check_phrase_end(koma, s, length, starts):
    e = s + koma - 1 + length
    holds = mouth_holds(80, [(s, e)], koma, body_starts=starts)
    close = next(h.first for h in holds if h.kind == "closed" and h.first > s)
    assert abs(close - (e + 1)) <= 1, [(h.first, h.last, h.kind) for h in holds]


@settings(max_examples=300, deadline=None)
@given(koma=st.integers(1, 3), s=st.integers(2, 40), length=st.integers(0, 30),
       starts=st.one_of(st.none(), st.lists(st.integers(0, 79), min_size=5, max_size=30)))
@example(koma=3, s=4, length=0, starts=[4, 9, 10, 13, 25])         # one hold: closed 2 late
@example(koma=3, s=24, length=13, starts=[0, 5, 18, 20, 27, 32, 34, 43])  # closed 2 early
def test_a_phrase_ends_within_one_frame_on_every_phase(koma, s, length, starts):
    """Phrase end: whatever the body's drawings, a phrase followed by a long pause closes at most
    one frame early or late (on 1s, 2s and 3s), in the speech and the body phase."""
    check_phrase_end(koma, s, length, starts)


@pytest.mark.parametrize("sample", range(3))
def test_a_phrase_ends_within_one_frame_on_a_fixed_sample(sample):
    """The slow test above on a fixed sample, for the fast loop: every phrase length on 1s, 2s
    and 3s, in the speech phase and on random body drawings."""
    rng = np.random.default_rng(sample)
    for koma in (1, 2, 3):
        for length in range(0, 16):
            starts = None if sample == 0 else \
                sorted({int(f) for f in rng.integers(0, 80, int(rng.integers(5, 30)))})
            check_phrase_end(koma, int(rng.integers(2, 41)), length, starts)


def test_every_frame_of_a_speech_hold_shows_a_mouth_drawing(tmp_path):
    """After a phrase end the last speech hold runs on to the grid; where a held-open mouth
    follows, those frames still show the hold's drawing, never the raw mouth value."""
    from pathlib import Path

    from rigkit import mini_character
    from sakuga_render.cutout import open_rig
    from sakuga_render.motion import Channel, Key, Motion, Target
    from sakuga_render.plan import build_plan
    from sakuga_render.shot import SakugaSettings

    from dataclasses import replace

    rig = open_rig(mini_character(tmp_path)[0])
    n, checked = 60, 0
    for (end, arm_key), phase in itertools.product(((18, 19), (25, 25), (21, 22)), ("speech", "body")):
        keys = [(0, 0.0), (10, 0.0)] + [(f, 1.0 if i % 2 == 0 else 0.3)
                                        for i, f in enumerate(range(11, end, 2))]
        keys += [(end + 1, 0.9), (end + 20, 0.9), (end + 24, 0.0), (59, 0.0)]
        mouth = tuple(Key(float(a), v) for a, v in keys)
        arm = tuple(Key(float(a), v) for a, v in ((0, 0.0), (arm_key, 20.0), (59, 0.0)))
        motion = Motion("k", Path("k"), n, (Channel(Target("bone", "arm", "rotation_deg"), arm),
                                            Channel(Target("parameter", "mouth_open"), mouth)))
        settings_ = SakugaSettings(koma=3)
        settings_ = replace(settings_, mouth=replace(settings_.mouth, phase=phase))
        plan = build_plan("k", rig, motion, settings_)
        ch = next(c for c in plan.channels if c.role == "mouth")
        ranges = dict(plan.mouth.speech)["mouth_open"]
        starts = np.flatnonzero(plan.time_map.starts).tolist() if phase == "body" else None
        for h in mouth_holds(n, ranges, 3, body_starts=starts):
            if h.kind != "closed":
                for i in range(h.first, h.last + 1):
                    assert ch.shapes[i] is not None, (end, ranges, i)
                    checked += 1
    assert checked > 20


# --- shapes.levels and check_curve: the edges a mutation-testing run found unheld


def test_levels_of_a_still_motion_fall_back_to_the_parameters_range_whatever_its_width():
    # still: the motion moves at most 1e-6 of the parameter's range (-30 .. 30: 6e-5)
    assert levels(np.array([0.0, 5e-5, 1e-5]), -30.0, 30.0) == (-30.0, 0.0, 30.0)
    # the threshold is on the range's width: 6e-5 over -30 .. 30 is not still
    assert levels(np.array([0.0, 7e-5]), -30.0, 30.0) == (0.0, 3.5e-5, 7e-5)
    # exactly at the threshold is still
    assert levels(np.array([0.0, 0.5]), 0.0, 500_000.0)[2] == 500_000.0


def test_levels_refuse_a_parameter_range_upside_down():
    with pytest.raises(SettingsError, match="min < max"):
        levels(np.zeros(3), 1.0, 0.0)


def test_a_curve_error_names_the_first_bad_frame_and_its_value():
    with pytest.raises(SettingsError, match=r"^values: frame 1 is nan \(values must be finite\)$"):
        check_curve(np.array([0.0, np.nan, np.inf]), "values")


# --- face.mouth.find_speech: held stretches


def test_a_mouth_held_open_then_wider_is_two_held_stretches():
    v = np.concatenate([np.zeros(5), np.full(14, 0.5), np.full(14, 1.0), np.zeros(5)])
    speech, held = find_speech_ranges(v, 0.0, 1.0)
    assert speech == [] and [(r.first, r.last) for r in held] == [(5, 18), (19, 32)]


def test_the_last_frame_of_an_open_run_can_be_a_held_stretch_of_its_own():
    v = np.concatenate([np.zeros(5), np.full(3, 0.5), [0.9]])
    speech, held = find_speech_ranges(v, 0.0, 1.0, held_frames=1)
    assert speech == [] and [(r.first, r.last, r.rule) for r in held] == [
        (5, 7, "held: the mouth stays open without moving for 3 frames"),
        (8, 8, "held: the mouth stays open without moving for 1 frames")]


def test_the_onset_of_a_touching_range_keeps_its_frame():
    # on 4s, speech 1-5 and 6-7 (touching: one phrase, a pause of 0 frames): the first
    # range's hold runs on to the next range's onset at 6, which keeps its frame (a hold
    # from 5 would open the next drawing a frame before its speech)
    holds = mouth_holds(9, [(1, 5), (6, 7)], 4, body_starts=[1])
    assert [(h.first, h.last, h.kind) for h in holds] == [(1, 5, "speech"), (6, 8, "speech")]


# --- face.eyes: the walk over a blink's closing and opening, blink grouping, windows


def _walk_reference(x, i, step, eps):
    """The documented walk, plainly: follow the curve while it rises; a flat step (within
    eps) is crossed when one of the next two frames after it rises above the frame."""
    n = len(x)
    while 0 <= i + step < n:
        nxt = x[i + step]
        if nxt > x[i] + eps:
            i += step
            continue
        if nxt >= x[i] - eps and any(0 <= i + k * step < n and x[i + k * step] > x[i] + eps
                                     for k in (2, 3)):
            i += step
            continue
        return i
    return i


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.25, 0.5, 0.75, 1.0]), min_size=1, max_size=14))
@example([1.0, 0.5, 0.5, 1.0, 0.0])
@example([0.5, 0.5, 0.75, 0.0])
def test_the_blink_walk_follows_its_rule_in_both_directions(values):
    x = np.array(values)
    for eps in (1e-9, 0.25):  # 0.25: a value exactly eps above is not a rise
        for step in (1, -1):
            for i in range(len(x)):
                assert _walk(x, i, step > 0, eps) == _walk_reference(x, i, step, eps), \
                    (values, i, step, eps)


@pytest.mark.parametrize("sample", range(3))
def test_the_blink_walk_follows_its_rule_on_a_fixed_sample(sample):
    """The slow test above on a fixed sample of curves, for the fast loop."""
    rng = np.random.default_rng(sample)
    for _ in range(60):
        x = rng.choice([0.0, 0.25, 0.5, 0.75, 1.0], int(rng.integers(1, 15)))
        for eps in (1e-9, 0.25):
            for step in (1, -1):
                for i in range(len(x)):
                    assert _walk(x, i, step > 0, eps) == _walk_reference(x, i, step, eps), \
                        (list(x), i, step, eps)


def test_a_short_full_reopening_splits_two_blinks():
    # the eye opens fully (to its resting level) for two frames between the closed runs
    v = np.array([1, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1, 1, 1, 1], dtype=float)
    assert [(b.c_start, b.c_end) for b in find_blinks(v, 0.0, 1.0)] == [(3, 4), (7, 8)]


def test_blinks_split_on_six_half_open_frames_counted_strictly():
    # between the closed runs the eye stays below its resting level; five of the six gap
    # frames are more than half open and one sits below the middle: one blink
    gap = [0.8, 0.8, 0.3, 0.8, 0.8, 0.8]
    v = np.array([1, 1, 1, 0, 0, *gap, 0, 0, 1, 1, 1, 1], dtype=float)
    assert [(b.c_start, b.c_end) for b in find_blinks(v, 0.0, 1.0)] == [(3, 12)]
    gap[2] = 0.8  # six more than half open: two blinks
    v = np.array([1, 1, 1, 0, 0, *gap, 0, 0, 1, 1, 1, 1], dtype=float)
    assert [(b.c_start, b.c_end) for b in find_blinks(v, 0.0, 1.0)] == [(3, 4), (11, 12)]


def test_eye_track_refuses_a_window_before_the_shot():
    b = Blink(-1, 0, 0, 2, 1, 1, 1, 0, 1, 1, 1)
    with pytest.raises(SettingsError, match="outside the shot"):
        eye_track(10, [b])


def test_a_blink_at_the_motions_start_opens_to_the_top_of_the_rise_after_it():
    v = np.array([0.0, 0.0, 0.5, 0.9, 0.9, 1.0, 0.7, 0.6])
    b = Blink.from_runs(0, 0, 1, 3, len(v))
    assert blink_open_level(v, b, 1.2) == 1.0  # not the last frame's 0.6


def test_a_held_drawing_inside_a_blink_window_shows_the_open_level():
    # frames 10-13 blink; frame 16's body time (12.5) falls inside the window: it shows
    # the open level the blink returns to, never a half-closed eye
    n = 20
    smooth = np.ones(n)
    smooth[10:14] = [0.5, 0.0, 0.0, 0.5]
    tau = np.arange(n, dtype=float)
    tau[16] = 12.5
    b, = find_blinks(smooth, 0.0, 1.0)
    values, _ = repaint_eye(smooth, np.interp(tau, np.arange(n), smooth), tau, [b], 0.0, 1.0)
    assert values[16] == 1.0


def test_a_long_shot_ending_with_closed_eyes_repaints():
    n = 300
    smooth = np.ones(n)
    smooth[-3:] = [0.5, 0.0, 0.0]
    b, = find_blinks(smooth, 0.0, 1.0)
    assert b.open_frame == n
    values, shapes = repaint_eye(smooth, smooth, np.arange(n, dtype=float), [b], 0.0, 1.0)
    assert values[-1] == 0.0 and shapes[-1] is Shape.CLOSED


@pytest.mark.parametrize("n_frames", [0, -1, 2.5, True])
def test_a_mouth_from_audio_needs_a_shot_of_at_least_one_frame(tmp_path, n_frames):
    with wave.open(str(tmp_path / "a.wav"), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(bytes(1600))
    wav = read_wav(tmp_path / "a.wav")
    with pytest.raises(SettingsError, match=r"n_frames must be an integer >= 1"):
        mouth_from_audio(wav, n_frames)


# --- raster: placing and warping a drawing


@pytest.mark.parametrize("x,y", [(0, -20), (0, 100), (-20, 0), (100, 0), (-10, -10)])
def test_an_image_entirely_outside_the_frame_is_placed_nowhere(x, y):
    assert placed_box((10, 10), x, y, (100, 100)) is None


def test_an_image_across_the_frame_edge_is_clipped_to_it():
    assert placed_box((10, 10), -3, 95, (100, 100)) == (
        slice(95, 100), slice(0, 7), slice(0, 5), slice(3, 10))


@pytest.mark.parametrize("degrees", [30, 120, 210, 300])
def test_a_turned_drawing_is_warped_into_the_box_of_all_its_corners(degrees):
    size = (200, 200)
    src = Source(Image.new("RGBa", (40, 30), (255, 255, 255, 255)), np.eye(3))
    matrix = translate(100.3, 99.6) @ affine_matrix(rotation_deg=degrees)
    corners = np.array([[0, 0, 1], [40, 0, 1], [0, 30, 1], [40, 30, 1]], float) @ matrix.T
    x0, y0, layer = warp_part(src, matrix, size)
    assert (x0, y0) == (math.floor(corners[:, 0].min()), math.floor(corners[:, 1].min()))
    assert layer.shape[:2] == (math.ceil(corners[:, 1].max()) - y0,
                               math.ceil(corners[:, 0].max()) - x0)


# --- keys: key finding in a baked motion, and merging keyed points


def test_a_motion_baked_on_2s_has_the_keys_of_its_smooth_motion():
    t = np.arange(97)
    smooth = np.sin(2 * np.pi * t / 48)
    on2 = np.sin(2 * np.pi * (2 * (t // 2)) / 48)
    assert [(k.frame, k.reason) for k in find_keys({"a": on2})] == \
        [(k.frame, k.reason) for k in find_keys({"a": smooth})]


def test_a_turn_one_frame_before_a_rest_belongs_to_the_rest():
    x = np.concatenate([np.linspace(0, 1, 21), np.full(20, 0.5), np.linspace(0.5, 0, 20)])
    assert [(k.frame, k.reason) for k in find_keys({"a": x})] == \
        [(0, "start"), (21, "a comes to rest"), (41, "a starts to move"), (60, "end")]


def test_a_reversal_on_the_frame_before_the_last_is_a_key():
    y = np.concatenate([np.linspace(0, 1, 19), [0.5]])
    assert [(k.frame, k.reason) for k in find_keys({"a": y}, min_spacing=1)] == \
        [(0, "start"), (18, "a reverses"), (19, "end")]


def test_significance_holds_in_a_shot_longer_than_256_frames():
    n = 400
    t = np.arange(n, dtype=float)
    head = t / n
    arm = np.where(t <= 201, t, 402 - t)  # turns at 201
    keys = merge_key_times({"head": [0, 200, n - 1], "arm": [0, 201, n - 1]}, n, 3,
                           curves={"head": head, "arm": arm})
    assert [k.frame for k in keys] == [0, 201, n - 1]


def test_a_reversal_on_the_second_frame_is_a_key():
    x = np.array([0, 1, 0.5, 0.0, -0.5, -1, -1.5, -2, -2.5, -3.0])
    assert turning_points(x, 0.2) == [1]
    assert [(k.frame, k.reason) for k in find_keys({"a": x}, min_spacing=1)] == \
        [(0, "start"), (1, "a reverses"), (9, "end")]


def test_a_channel_still_within_its_magnitudes_precision_is_constant():
    # 1e6 with 1e-4 of float noise: below 1e-9 of its magnitude, so no key at all
    x = 1e6 + np.array([0, 1e-4, 0, -1e-4, 0, 1e-4, 0, 0, 0, 0.0])
    assert [k.frame for k in find_keys({"a": x}, min_spacing=1)] == [0, 9]


def test_found_keys_are_six_frames_apart_at_least_by_default():
    t = np.arange(40)
    zigzag = np.abs((t % 12) - 6.0)  # turns every 6 frames
    assert [k.frame for k in find_keys({"a": zigzag})] == [0, 6, 12, 18, 24, 30, 39]


def test_a_curve_must_be_one_dimensional_not_a_scalar():
    with pytest.raises(SettingsError, match=r"values must be one-dimensional \(got shape \(\)\)"):
        check_curve(3.0, "values")


@pytest.mark.parametrize("value,want", [(1.5, True), (0, True), (math.nan, False),
                                        (math.inf, False), (-math.inf, False), ("1", False),
                                        (None, False)])
def test_finite_is_a_real_finite_number(value, want):
    assert finite(value) is want


@pytest.mark.parametrize("first,last,inside", [(12, 15, True), (10, 21, True), (9, 15, False),
                                               (12, 22, False)])
def test_a_hold_is_in_a_shout_when_it_starts_inside_and_ends_by_the_frame_after(first, last,
                                                                                 inside):
    hold = MouthHold(first, last, "speech", 0, 0)
    assert _in_shout(hold, [(30, 40), (10, 20)]) is inside


def test_srgb_decoding_matches_openimageios_on_every_8_bit_level():
    # an independent reference: OpenImageIO's own sRGB -> linear conversion (its OCIO config)
    import OpenImageIO as oiio

    v = np.arange(256, dtype=np.float32) / 255
    buf = oiio.ImageBuf(np.repeat(v.reshape(1, 256, 1), 3, axis=2).copy())
    theirs = oiio.ImageBufAlgo.colorconvert(buf, "sRGB", "linear").get_pixels(oiio.FLOAT)[0, :, 0]
    assert np.abs(srgb_to_linear(v) - theirs).max() < 1e-4


# --- eyes: the rest level, the tolerance on any range, the frames around a repainted blink


@pytest.mark.parametrize("seed", range(6))
def test_the_rest_level_is_the_median_of_the_frames_at_least_half_open(seed):
    rng = np.random.default_rng(seed)
    for size in range(1, 12):
        low, high = sorted(rng.uniform(-2, 3, 2))
        v = rng.uniform(low, high, size)
        upper = v[v >= low + 0.5 * (high - low)]
        want = float(np.median(upper)) if upper.size else float(high)
        assert rest_level(v, low, high) == pytest.approx(want, abs=1e-12), (v, low, high)


def test_an_empty_eye_curve_has_no_blinks():
    assert find_blinks(np.zeros(0), 0.0, 1.0) == []


@pytest.mark.parametrize("seed", range(4))
def test_blinks_do_not_depend_on_the_eyes_units(seed):
    """The tolerance is a fraction of the range: the same curve on a range of 0.25, 2 or 8
    (scaled exactly, by powers of two, and shifted) closes and opens on the same frames."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        v = rng.choice([0.0, 0.03125, 0.0625, 0.25, 0.5, 0.75, 0.875, 1.0], int(rng.integers(1, 30)))
        tolerance = float(rng.choice([0.0, 0.03, 0.05, 0.1, 0.2]))
        want = find_blinks(v, 0.0, 1.0, tolerance)
        for scale, shift in ((0.25, 0.0), (2.0, 0.0), (8.0, -4.0), (4.0, 16.0)):
            assert find_blinks(v * scale + shift, shift, scale + shift, tolerance) == want, \
                (list(v), tolerance, scale, shift)


def test_the_frame_after_a_repainted_blink_shows_its_own_body_time():
    """A blink's window ends on its open frame (8); the last frame (9), on its own body time,
    shows the eye there (0.9), not the blink's open level; a body time between 7 and 8 (both
    painted) shows the open level."""
    smooth = np.array([1, 1, 0.5, 0, 0, 0.5, 0.8, 1, 1, 0.9])
    b = Blink.from_runs(2, 3, 4, 8, 10)
    tau = np.arange(10, dtype=float)
    values, shapes = repaint_eye(smooth, smooth, tau, [b], 0.0, 1.0)
    assert shapes[8] is Shape.OPEN and shapes[9] is None
    assert values[9] == 0.9
    tau[9] = 7.5
    values, _ = repaint_eye(smooth, np.interp(tau, np.arange(10), smooth), tau, [b], 0.0, 1.0)
    assert values[9] == 1.0
    tau[9] = 8.5  # between the window's open frame and frame 9: the open level
    values, _ = repaint_eye(smooth, np.interp(tau, np.arange(10), smooth), tau, [b], 0.0, 1.0)
    assert values[9] == 1.0


def test_unanimated_eye_parameters_blink_only_when_a_blink_is_added():
    """`_eye_curves`: the animated eye parameters; with ``every`` (a dart's or a turn's blink
    added) also an unanimated one, at its default."""
    params = [Parameter("EyeL", 0.0, 1.0, 1.0, Role.EYE_OPEN),
              Parameter("EyeR", 0.0, 1.0, 0.75, Role.EYE_OPEN),
              Parameter("Mouth", 0.0, 1.0, 0.0, Role.MOUTH_OPEN)]
    motion = Motion("m", Path("m"), 5, (Channel(Target("parameter", "EyeL"),
                                                (Key(0, 1.0), Key(4, 0.0))),))
    names = [(t.name, list(v)) for t, v, _ in _eye_curves(params, motion, SakugaSettings())]
    assert names == [("EyeL", [1.0, 0.75, 0.5, 0.25, 0.0])]
    names = [(t.name, list(v)) for t, v, _ in _eye_curves(params, motion, SakugaSettings(),
                                                        every=True)]
    assert names == [("EyeL", [1.0, 0.75, 0.5, 0.25, 0.0]), ("EyeR", [0.75] * 5)]


# --- mouth: speech found on any range, a held mouth outside speech


@pytest.mark.parametrize("seed", range(4))
def test_speech_does_not_depend_on_the_mouths_units(seed):
    """The tolerance is a fraction of the range (also with no tolerance, on a range around 0):
    the same curve scaled exactly by powers of two and shifted has the same speech and held
    ranges, with the same rules."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        v = rng.choice([0.0, 0.03125, 0.25, 0.5, 0.75, 1.0], int(rng.integers(1, 40)))
        v[rng.integers(0, len(v), 3) % len(v)] = 1.0  # a range of 0 .. 1
        v[0] = 0.0
        tolerance = float(rng.choice([0.0, 0.05, 0.1]))
        held_frames = int(rng.integers(1, 6))

        def found(x, low, high, tolerance=tolerance, held_frames=held_frames):
            speech, held = find_speech_ranges(x, low, high, tolerance, held_frames=held_frames)
            return [(r.first, r.last, r.rule) for r in speech], \
                [(r.first, r.last, r.rule) for r in held]
        want = found(v, 0.0, 1.0)
        for scale, shift in ((0.25, 0.0), (2.0, -1.0), (8.0, -4.0), (4.0, 16.0)):
            assert found(v * scale + shift, shift, scale + shift) == want, \
                (list(v), tolerance, held_frames, scale, shift)


def test_a_held_mouth_shows_its_body_time_unless_that_is_inside_speech():
    """Outside the mouth's speech holds an open mouth shows its body time, shape None, unless
    that body time falls inside a speech range (frames 7, 8: on or next to the range's
    frames 3 and 4; frame 1: halfway to its first frame 2), where it stays closed."""
    from types import SimpleNamespace
    from sakuga_render.face.mouth import _held_mouth

    n = 10
    ch = Channel(Target("parameter", "Mouth"), (Key(0, 0.8),))
    tau = np.arange(n, dtype=float)
    tau[[1, 7, 8]] = [1.5, 3.0, 4.5]
    drawn = [MouthHold(2, 4, "speech", 0, 0), MouthHold(5, 9, "closed", 0, -1)]
    values, shapes = _held_mouth(ch, SimpleNamespace(tau=tau), ((2, 4),), drawn, np.zeros(n),
                                 (Shape.CLOSED,) * n, 0.0, 0.05)
    held = [0, 5, 6, 9]
    assert [f for f in range(n) if shapes[f] is None] == held
    assert values.tolist() == [0.8 if f in held else 0.0 for f in range(n)]


def test_the_plans_values_are_immutable():
    """The stages' inputs and results are frozen (the review server keeps the plans of the
    settings tried and shares them; a stage must not change another's result)."""
    import dataclasses
    import importlib

    names = ("face.eyes", "face.mouth", "face.darts", "face.phones", "keys", "plan", "shapes",
             "timing", "audio", "camera", "layers", "raster", "motion", "pose", "rig", "frames",
             "cutout", "shot")
    modules = [importlib.import_module(f"sakuga_render.{n}") for n in names]
    classes = [c for m in modules for c in vars(m).values()
               if isinstance(c, type) and dataclasses.is_dataclass(c) and c.__module__ == m.__name__]
    assert len(classes) >= 40
    assert [c.__name__ for c in classes if not c.__dataclass_params__.frozen] == []  # type: ignore[attr-defined]


def test_a_phrase_end_far_from_the_bodys_next_drawing_closes_after_the_speech():
    """Body phase on 4s: the last change is at 10, the body's next drawing (17) is too far
    from the speech's end (14), so the mouth closes on its own grid, but never on a speech
    frame: at 15, not at 10 + 4 = 14."""
    holds = mouth_holds(30, [(2, 14)], 4, body_starts=[0, 2, 6, 10, 17, 21, 25])
    assert [(h.first, h.last, h.kind) for h in holds] == [
        (2, 5, "speech"), (6, 9, "speech"), (10, 14, "speech"), (15, 29, "closed")]


def _find_blinks_reference(v, low, high, tolerance):
    """`find_blinks` as its docstring says, plainly (the walk is `_walk_reference`)."""
    x = [float(a) for a in v]
    n = len(x)
    t = tolerance * (high - low)
    eps = 1e-9 * (high - low)
    upper = sorted(a for a in x if a >= low + 0.5 * (high - low))
    rest = (upper[(len(upper) - 1) // 2] + upper[len(upper) // 2]) / 2 if upper else high
    runs = []
    for f in range(n):
        if x[f] <= low + t:
            if runs and runs[-1][1] == f - 1:
                runs[-1][1] = f
            else:
                runs.append([f, f])

    def pre(s):  # the top of the descent into the closed run starting at s
        return None if s == 0 else x[_walk_reference(x, s - 1, -1, eps)]

    def reopened(s, between):  # between the blink starting at s and the next closed run
        ref = rest if pre(s) is None else min(pre(s), rest)
        return max(between) >= ref - t or \
            sum(a > low + 0.5 * (ref - low) for a in between) >= BLINK_GAP_FRAMES

    def blink(s, e):
        level = pre(s)
        start = s if level is None else \
            max(f for f in range(_walk_reference(x, s - 1, -1, eps), s) if x[f] >= level - t) + 1
        if e == n - 1:
            return Blink.from_runs(start, s, e, n, n)
        peak = _walk_reference(x, e + 1, 1, eps)
        if peak == n - 1 and level is not None and x[peak] < level - t:  # still opening
            return Blink.from_runs(start, s, e, n, n)
        ref = x[peak] if level is None else min(level, x[peak])
        return Blink.from_runs(start, s, e, next(
            (f for f in range(e + 1, peak + 1) if x[f] >= ref - t), n), n)
    groups = runs[:1]
    for s, e in runs[1:]:
        if reopened(groups[-1][0], x[groups[-1][1] + 1:s]):
            groups.append([s, e])
        else:
            groups[-1][1] = e  # one blink
    blinks = [blink(s, e) for s, e in groups]
    return merge_blinks([blinks], n)


@pytest.mark.parametrize("sample", range(8))
def test_blinks_match_a_reference_on_generated_curves(sample):
    """Eye curves on a grid of sixteenths (so every threshold, low + t, a level - t, the middle,
    falls exactly on values the curve takes), with tolerance 1/16 or 1/8: closings, wide-eyed
    peaks, half reopenings, flat steps, eyes closed at the start or the end."""
    rng = np.random.default_rng(sample)
    for _ in range(25):
        x, value = [], float(rng.choice([0.75, 0.875, 1.0]))
        n = int(rng.integers(1, 60))
        while len(x) < n:
            kind = rng.integers(0, 4)
            if kind == 0:   # rest, maybe wide-eyed
                value = float(rng.choice([0.5, 0.75, 0.8125, 0.875, 0.9375, 1.0]))
                x += [value] * int(rng.integers(1, 8))
            elif kind == 1:  # a blink: down, closed, up (steps of sixteenths)
                down = list(np.linspace(value, 0, int(rng.integers(1, 4)) + 1)[1:-1])
                up = list(np.linspace(0, value, int(rng.integers(1, 5)) + 1)[1:])
                x += down + [float(rng.choice([0.0, 0.0625]))] * int(rng.integers(1, 5)) + up
            elif kind == 2:  # a half reopening
                x += [float(rng.choice([0.25, 0.4375, 0.5, 0.5625]))] * int(rng.integers(1, 8))
            else:            # one frame anywhere
                x.append(float(rng.integers(0, 17)) / 16)
        v = np.round(np.array(x[:n]) * 16) / 16
        tolerance = float(rng.choice([0.0625, 0.125]))
        assert find_blinks(v, 0.0, 1.0, tolerance) == _find_blinks_reference(v, 0.0, 1.0, tolerance), \
            (list(v), tolerance)


def test_a_shout_is_at_least_18_loud_frames():
    """`shout_runs`: runs of SHOUT_FRAMES (18) mouth frames or more, each at least SHOUT_LEVEL
    loud; 17 are not a shout."""
    from types import SimpleNamespace
    from sakuga_render.face.mouth import SHOUT_FRAMES, SHOUT_LEVEL, shout_runs

    level = [0.2] * 3 + [SHOUT_LEVEL] * 18 + [0.5] * 2 + [1.0] * 17 + [0.1]
    speech = SimpleNamespace(n_frames=len(level), loudness=lambda a, b: level[a])
    assert SHOUT_FRAMES == 18 and shout_runs(speech) == [(3, 20)]


def test_the_same_sound_heard_twice_apart_is_two_syllables():
    from sakuga_render.face.mouth import heard_syllables

    heard = [("AY", "a"), ("AY", "a"), None, ("AY", "a"), ("M", "n"), ("AY", "a")]
    assert [(y.text, y.first, y.last) for y in heard_syllables(heard)] == [
        ("AY", 0, 1), ("AY", 3, 3), ("M", 4, 4), ("AY", 5, 5)]


def test_as_many_phrases_as_ranges_is_one_phrase_a_range():
    """Two phrases over two ranges of different lengths: each range says its own phrase (not
    the whole line spread by voiced time)."""
    from sakuga_render.face.mouth import spread_sounds

    assert spread_sounds(list("a|iue"), [(0, 5), (10, 11)]) == [["a"], ["i", "u", "e"]]
    assert spread_sounds(list("a|i|ue"), [(0, 5), (10, 11)]) == [["a", "i", "u"], ["e"]]


def test_a_heard_hold_says_the_sound_on_its_middle_frame_a_half_rounded_up():
    """The last hold (8-10) has speech on 8 and 9: its middle, 8.5, rounds up to 9 ('o')."""
    from sakuga_render.face.mouth import heard_holds

    heard = [None, None, "a", "a", "a", "i", "i", "i", "e", "o", None, None]
    holds, _, said = heard_holds(12, [(2, 9)], heard)
    assert [(h.first, h.last) for h in holds] == [(2, 4), (5, 7), (8, 10), (11, 11)]
    assert said == ["a", "i", "o", None]


def test_every_blink_of_a_short_shot_has_the_documented_windows():
    """`Blink.from_runs` against its attributes' documentation, for every blink of shots of
    1 to 9 frames (paper eqs. 6 and 7, the windows clipped to the shot)."""
    for n in range(1, 10):
        for cs, c0, c1, of in itertools.product(range(n), range(n), range(n), range(n + 1)):
            if not cs <= c0 <= c1 < of:
                continue
            b = Blink.from_runs(cs, c0, c1, of, n)
            o_semi = of - c1
            o_term = c1 - c0 + o_semi
            n_eye = 1 if o_term <= 3 else 2 if o_term <= 5 else 3
            closed_end = min(max(c1, c0 + n_eye - 1), n - 1)
            mid = [f for f in range(closed_end + 1, closed_end + 1 + n_eye) if f < n]
            assert (b.o_semi, b.o_term, b.n_eye, b.closed_end) == (o_semi, o_term, n_eye,
                                                                   closed_end)
            assert list(range(b.mid_start, b.mid_end + 1)) == mid and b.mid_start == closed_end + 1
            assert b.end == min(max(of - 1, closed_end + len(mid)), n - 1)


@pytest.mark.parametrize("gap", range(0, 12))
def test_a_pause_between_two_phrases_is_held_rests_or_closes_by_its_length(gap):
    """On 3s, speech 2-10 then 12 frames after a pause of ``gap`` frames: fewer than 3 (a hold)
    the last shape is held to the next onset, 3 to 8 a pause hold (the mouth rests), 9 (three
    holds) or more closed; each the whole pause, from the phrase end on the grid (11)."""
    s1 = 11 + gap
    holds = mouth_holds(40, [(2, 10), (s1, s1 + 11)], 3)
    pause = [] if gap < 3 else [(11, s1 - 1, "pause" if gap < 9 else "closed")]
    assert [(h.first, h.last, h.kind) for h in holds] == [
        (2, 4, "speech"), (5, 7, "speech"), (8, 10 if gap >= 3 else s1 - 1, "speech"), *pause,
        *[(s1 + 3 * i, s1 + 3 * i + 2, "speech") for i in range(4)], (s1 + 12, 39, "closed")]


def test_speech_ranges_sharing_a_frame_overlap():
    with pytest.raises(SettingsError, match="speech ranges 2-4 and 4-6 overlap"):
        mouth_holds(10, [(2, 4), (4, 6)], 3)


def test_a_short_pause_closes_early_so_that_the_next_onset_is_on_a_body_drawing():
    """Body phase on 2s: speech 0-9 and 12-14. A rest from the phrase end on the grid (11)
    leaves no room before the next onset, so the phrase closes early (at 9: the pause is one
    hold, 9-10) and the next range opens on the body drawing a frame before its speech (11),
    which is the earliest frame a hold after the pause may start."""
    holds = mouth_holds(15, [(0, 9), (12, 14)], 2, body_starts=[0, 2, 5, 9, 10, 11, 13, 15])
    assert [(h.first, h.last, h.kind) for h in holds] == [
        (0, 1, "speech"), (2, 4, "speech"), (5, 6, "speech"), (7, 8, "speech"), (9, 10, "pause"),
        (11, 12, "speech"), (13, 14, "speech")]


def test_body_drawings_outside_the_shot_are_no_drawings_for_the_mouth():
    """A body start at frame 23 of a 23-frame shot (one past the end) does not hold the
    mouth's last hold open: on 4s, speech 19-21 opens at 18 and closes at 22 (its own grid)."""
    starts = [0, 1, 3, 4, 5, 6, 7, 8, 10, 11, 12, 13, 15, 16, 18, 20, 21, 23]
    holds = mouth_holds(23, [(19, 21)], 4, body_starts=starts)
    assert [(h.first, h.last, h.kind) for h in holds] == [(18, 21, "speech"), (22, 22, "closed")]


def test_an_eye_that_winks_open_inside_the_others_blink_keeps_its_own_blinks():
    """`_shared_blinks`: eye 0 closes once (9-19), eye 1 twice inside it (9-12, 14-17): each eye
    keeps its own blinks, in frame order (on the same closing frame the shorter first)."""
    from sakuga_render.face.eyes import _shared_blinks

    one = Blink.from_runs(9, 10, 16, 18, 30)
    first, second = Blink.from_runs(9, 10, 11, 13, 30), Blink.from_runs(14, 15, 16, 18, 30)
    assert _shared_blinks([[one], [first, second]], 30) == [(first, 1), (one, 0), (second, 1)]
    both = Blink.from_runs(9, 10, 11, 13, 30)
    assert _shared_blinks([[first], [both]], 30) == [(merge_blinks([[first], [both]], 30)[0],
                                                      None)]


def test_merged_blinks_close_with_the_first_eye_to_close():
    """The blink that starts closing first (8) closes later (12) than the other (11 from 9)."""
    a, b = Blink.from_runs(8, 12, 13, 16, 40), Blink.from_runs(9, 11, 12, 15, 40)
    merged, = merge_blinks([[a], [b]], 40)
    assert (merged.closing_start, merged.c_start, merged.c_end, merged.open_frame) == (8, 11, 13, 16)


def test_eye_track_refuses_a_window_past_the_shot():
    b = Blink(7, 8, 8, 10, 2, 2, 1, 8, 9, 9, 10)  # ends on frame 10 of a 10-frame shot
    with pytest.raises(SettingsError, match="outside the shot"):
        eye_track(10, [b])


def test_the_mid_drawing_is_between_the_closed_level_and_the_open_one():
    """With the closed level at 0.2 and the eye open at 1.0, mid (r_mid 0.5) is 0.6."""
    smooth = np.array([1, 1, 0.5, 0.2, 0.2, 0.5, 1, 1, 1, 1])
    b = Blink.from_runs(2, 3, 4, 6, 10)
    values, shapes = repaint_eye(smooth, smooth, np.arange(10, dtype=float), [b], 0.2, 1.0)
    assert "".join(s.value[0] if s else "." for s in shapes) == ".ooccmo..."
    assert values[1:7].tolist() == pytest.approx([1.0, 1.0, 0.2, 0.2, 0.6, 1.0])


def _blinking_eye(n=21):
    params = [Parameter("EyeL", 0.0, 1.0, 1.0, Role.EYE_OPEN)]
    keys = (Key(0, 1.0), Key(8, 1.0), Key(10, 0.0), Key(12, 0.0), Key(14, 1.0), Key(n - 1, 1.0))
    return params, Motion("m", Path("m"), n, (Channel(Target("parameter", "EyeL"), keys),))


def test_a_smooth_shot_finds_no_blinks():
    from sakuga_render.face.eyes import found_blinks

    params, motion = _blinking_eye()
    assert [(b.c_start, b.c_end) for b in found_blinks(params, motion, SakugaSettings())] == \
        [(10, 12)]
    assert found_blinks(params, motion, SakugaSettings(smooth=True)) == []


def test_an_added_blink_inside_a_found_one_is_the_found_one():
    """A dart's blink overlapping the motion's own is not a second blink; one apart is."""
    from sakuga_render.face.eyes import plan_eyes
    from sakuga_render.timing import identity_time_map

    params, motion = _blinking_eye()
    tm = identity_time_map(21)
    inside = Blink.from_runs(9, 10, 11, 13, 21)
    apart = Blink.from_runs(16, 17, 18, 20, 21)
    _, eyes = plan_eyes(params, motion, SakugaSettings(), tm, added=[(inside, "dart")])
    assert [(b.c_start, b.c_end) for b in eyes.blinks] == [(10, 12)]
    assert eyes.reasons == ("motion",)
    _, eyes = plan_eyes(params, motion, SakugaSettings(), tm, added=[(apart, "turn")])
    assert [(b.c_start, b.c_end) for b in eyes.blinks] == [(10, 12), (17, 18)]
    assert eyes.reasons == ("motion", "turn")
