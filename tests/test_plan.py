"""The whole-shot plan on the sample shot and on synthetic motions: the model doc's invariants."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sakuga_render.errors import SakugaError
from sakuga_render.motion import Channel, Interp, Key, Motion, Target, load_motion
from sakuga_render.plan import build_plan
from sakuga_render.cutout import open_rig
from sakuga_render.face.mouth import mouth_holds
from sakuga_render.shapes import Shape
from sakuga_render.shot import SakugaSettings, apply_overrides, load_shot
from sakuga_render.timing import Spacing

from mouthkit import check_layout, check_minimum_hold, check_shapes
from rigkit import ROOT, mini_character, write_json

PAPER_KEYS = (0, 10, 25, 35, 50, 60, 75, 85, 100)


@pytest.fixture(scope="module")
def sample():
    shot = load_shot(ROOT / "rigs" / "hana" / "wave.shot.json")
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    return shot, rig, motion


@pytest.fixture(scope="module")
def sample_plan(sample):
    shot, rig, motion = sample
    return build_plan(shot.name, rig, motion, shot.settings)


def channel(plan, label):
    return next(c for c in plan.channels if c.target.label == label)


def test_sample_is_the_papers_experiment(sample_plan):
    tm = sample_plan.time_map
    assert tm.keys == PAPER_KEYS
    assert sample_plan.n_frames == 101
    for k in PAPER_KEYS:
        assert tm.tau[k] == k and tm.is_key[k] and tm.starts[k]
    # on 3s: every inbetween held 3, every key held 3..5
    holds = tm.holds
    starts = tm.start_frames
    for s, h in zip(starts, holds):
        if s == 100:
            assert h == 1
        elif tm.is_key[s]:
            assert 3 <= h <= 5
        else:
            assert h == 3


def test_sample_mouth_three_shapes(sample_plan):
    mouth = channel(sample_plan, "mouth_open")
    low, mid, high = mouth.levels
    assert (low, mid, high) == (0.0, 0.5, 1.0)
    ranges = dict(sample_plan.mouth.speech)["mouth_open"]
    assert len(ranges) >= 1
    # (before the minimum hold: holds of 3 from each range's first frame, the last cut short,
    # closed outside the ranges) the holds of mouth_holds in the body phase, each at least
    # 3 frames, never the same shape twice in a row, closed in long silences
    starts = np.flatnonzero(sample_plan.time_map.starts)
    holds = mouth_holds(101, ranges, 3, body_starts=starts)
    check_layout(101, ranges, 3, holds, body=True)
    check_minimum_hold(list(mouth.shapes), 3)
    check_shapes(holds, [mouth.shapes[h.first] for h in holds])
    value = {Shape.CLOSED: low, Shape.MID: mid, Shape.OPEN: high}
    assert np.array_equal(mouth.values, [value[s] for s in mouth.shapes])
    changes = np.flatnonzero(np.diff(mouth.values)) + 1
    assert all(sample_plan.time_map.starts[f] for f in changes)  # on the body's drawings


def test_sample_blinks_fast_and_slow(sample_plan):
    blinks = sample_plan.eyes.blinks
    assert len(blinks) == 2
    fast, slow = blinks
    assert fast.o_term <= 3 and fast.n_eye == 1
    assert slow.o_term > 5 and slow.n_eye == 3
    left, right = channel(sample_plan, "eye_l_open"), channel(sample_plan, "eye_r_open")
    for b in blinks:
        window = slice(b.closing_start, b.end + 1)
        # left and right stay in sync even though the right eye's slow blink is a frame late
        assert np.array_equal(left.values[window], right.values[window])
        seq = [s for s in left.shapes[window]]
        # order: open* closed+ mid{n_eye} open*
        text = "".join({Shape.OPEN: "o", Shape.CLOSED: "c", Shape.MID: "m"}[s] for s in seq)
        core = text.strip("o")
        assert core == "c" * (len(core) - b.n_eye) + "m" * b.n_eye
        assert set(left.values[window]) <= set(left.levels)


def test_eye_outside_blinks_shows_only_open_near_blinks(sample_plan):
    # a held or tsume-shifted body time that lands in a blink's smooth window shows open
    left = channel(sample_plan, "eye_l_open")
    assert set(np.unique(left.values)) <= set(left.levels)


def test_plan_summary_and_json(sample_plan):
    doc = json.loads(sample_plan.to_json())
    summary = doc["summary"]
    assert summary["frames"] == 101
    assert [k["frame"] for k in summary["keys"]] == list(PAPER_KEYS)
    assert all(k["source"] == "explicit" for k in summary["keys"])
    assert sum(int(h) * c for h, c in summary["hold_histogram"].items()) == 101
    assert [b["n_eye"] for b in summary["blinks"]] == [1, 3]
    assert summary["blinks"][0]["channels"] == ["eye_l_open", "eye_r_open"]
    assert doc["settings"]["koma"] == 3 and doc["settings"]["seed"] == 7
    assert len(doc["frames"]) == 101


def test_smooth_plan_is_the_source(sample):
    shot, rig, motion = sample
    plan = build_plan(shot.name, rig, motion, apply_overrides(shot.settings, smooth=True))
    assert np.array_equal(plan.time_map.tau, np.arange(101))
    for c in plan.channels:
        src = motion.channel(c.target).evaluate(np.arange(101.0))
        assert np.array_equal(c.values, src)


def test_koma_1_even_reproduces_the_source_body(sample):
    shot, rig, motion = sample
    s = apply_overrides(shot.settings, koma=1, spacing=Spacing.EVEN)
    plan = build_plan(shot.name, rig, motion, s)
    for c in plan.channels:
        if c.role == "body":
            assert np.allclose(c.values, motion.channel(c.target).evaluate(np.arange(101.0)))


def test_seed_changes_only_the_mouth(sample):
    shot, rig, motion = sample
    a = build_plan(shot.name, rig, motion, shot.settings)
    b = build_plan(shot.name, rig, motion, shot.settings)
    c = build_plan(shot.name, rig, motion, apply_overrides(shot.settings, seed=8))
    assert np.array_equal(channel(a, "mouth_open").values, channel(b, "mouth_open").values)
    assert not np.array_equal(channel(a, "mouth_open").values, channel(c, "mouth_open").values)
    assert np.array_equal(a.time_map.tau, c.time_map.tau)


def test_default_keys_are_the_keyframe_times(sample):
    shot, rig, motion = sample
    plan = build_plan(shot.name, rig, motion, apply_overrides(shot.settings, keys=None))
    assert plan.key_source == "keyframes"
    assert plan.time_map.keys == PAPER_KEYS  # every body channel is keyed on the paper's frames


def test_baked_motion_finds_its_keys(sample):
    shot, rig, motion = sample
    frames = np.arange(101.0)
    baked = []
    for c in motion.channels:
        v = c.evaluate(frames)
        baked.append(Channel(c.target, tuple(Key(float(f), float(x)) for f, x in zip(frames, v))))
    baked_motion = Motion("baked", motion.path, 101, tuple(baked))
    plan = build_plan("baked", rig, baked_motion, SakugaSettings(koma=3))
    assert plan.key_source == "found"
    keys = plan.time_map.keys
    assert keys[0] == 0 and keys[-1] == 100
    assert all(b - a >= 6 for a, b in zip(keys, keys[1:]))
    # the arm's reversals at the paper's key frames are found (within a frame)
    for k in (10, 25, 35, 50, 60, 75):
        assert min(abs(k - f) for f in keys) <= 1, (k, keys)
    reasons = {k.frame: k.reason for k in plan.found_keys}
    assert reasons[0] == "start" and reasons[100] == "end"
    summary = plan.summary()
    assert all("reason" in k for k in summary["keys"])


def test_a_wink_stays_one_eyed(tmp_path):
    rig_path, motion_path, _ = mini_character(tmp_path)
    doc = json.loads(motion_path.read_text())
    doc["channels"][3]["keys"] = [{"frame": 0, "value": 1}]  # right eye never blinks
    write_json(motion_path, doc)
    rig = open_rig(rig_path)
    plan = build_plan("m", rig, load_motion(motion_path, rig), SakugaSettings())
    assert len(plan.eyes.blinks) == 1 and plan.eyes.blink_channels == (("eye_l_open",),)
    assert np.all(channel(plan, "eye_r_open").values == 1.0)
    assert set(channel(plan, "eye_l_open").values) == {0.0, 0.5, 1.0}


def test_mouth_cues_replace_the_channels_speech(sample):
    shot, rig, motion = sample
    s = SakugaSettings(keys=PAPER_KEYS, mouth=shot.settings.mouth.__class__(cues=((5, 20),),
                                                                          phase="speech"))
    plan = build_plan(shot.name, rig, motion, s)
    mouth = channel(plan, "mouth_open")
    assert dict(plan.mouth.speech)["mouth_open"] == ((5, 20),)
    assert np.all(mouth.values[:5] == 0) and np.all(mouth.values[21:] == 0)
    assert mouth.values[5] != 0
    # the body phase (the default): the onset moves to the body's drawing at frame 4
    s = SakugaSettings(keys=PAPER_KEYS, mouth=shot.settings.mouth.__class__(cues=((5, 20),)))
    plan = build_plan(shot.name, rig, motion, s)
    mouth = channel(plan, "mouth_open")
    assert plan.time_map.starts[4] and np.all(mouth.values[:4] == 0) and mouth.values[4] != 0
    changes = np.flatnonzero(np.diff(mouth.values)) + 1
    assert all(plan.time_map.starts[f] for f in changes)
    # cues on the shot's first and last frames are inside it
    s = SakugaSettings(keys=PAPER_KEYS, mouth=shot.settings.mouth.__class__(cues=((0, 100),)))
    plan = build_plan(shot.name, rig, motion, s)
    assert dict(plan.mouth.speech)["mouth_open"] == ((0, 100),)
    assert channel(plan, "mouth_open").values[0] != 0


# -- settings errors name the shot file and the field ----------------------------

@pytest.mark.parametrize("sakuga,expected", [
    ({"tame": 1.0}, "sakuga.tame is 1.0; a tame strength must be > 1 (2 halves each step); "
                    "use spacing 'even' for evenly spaced inbetweens"),
    ({"koma": 0}, "sakuga.koma is 0; koma is the frames each drawing is held, an integer >= 1"),
    ({"spacing": "tsumé"}, "sakuga.spacing is 'tsumé', expected one of even, tame, tsume, both, "
                           "nakanashi; did you mean 'tsume'?"),
    ({"keys": [0, 30, 20]}, "sakuga.keys: keys must be in increasing order (20 comes after 30)"),
    ({"keys": [0, 10, 10]}, "sakuga.keys: key 10 is listed twice"),
    ({"keys": [0, 500]}, "sakuga.keys: key 500 is outside the shot (frames 0-100)"),
    ({"keys": [0, 12.5]}, "sakuga.keys[1] is 12.5, expected an integer"),
    ({"segments": [{"key": 12, "koma": 2}]},
     "sakuga.segments: segment override at frame 12 does not start a segment (keys: 0, 10, 25, "
     "35, 50, 60, 75, 85, 100); add 12 to the keys, or remove the segment override with "
     "\"key\": 12"),
    ({"mouth": {"r_mid": 1.5}}, "sakuga.mouth.r_mid is 1.5, expected a fraction strictly "
                                "between 0 and 1"),
    ({"kooma": 2}, "sakuga: unknown field 'kooma'; did you mean 'koma'?"),
    ({"mouth": {"cues": [[5, 101]]}},
     "sakuga.mouth.cues: [5, 101] is outside the shot (frames 0-100)"),
    ({"mouth": {"cues": [[0, 10], [-1, 4]]}},
     "sakuga.mouth.cues: [-1, 4] is outside the shot (frames 0-100)"),
])
def test_settings_errors(tmp_path, sample, sakuga, expected):
    shot_doc = json.loads((ROOT / "rigs/hana/wave.shot.json").read_text())
    shot_doc["rig"] = str(ROOT / "rigs/hana/rig.json")
    shot_doc["motion"] = str(ROOT / "rigs/hana/wave.motion.json")
    shot_doc["sakuga"] = {"keys": list(PAPER_KEYS), **sakuga}
    path = write_json(tmp_path / "bad.shot.json", shot_doc)
    with pytest.raises(SakugaError) as info:
        shot = load_shot(path)
        _, rig, motion = sample
        build_plan(shot.name, rig, motion, shot.settings, settings_file=str(path))
    msg = str(info.value)
    assert msg.startswith(f"{path}: ")
    assert msg[len(str(path)) + 2:].startswith(expected), msg


# -- property: random motions through the whole plan --------------------------------

@st.composite
def shots(draw):
    n = draw(st.integers(8, 120))
    keys = sorted(draw(st.sets(st.integers(1, n - 2), max_size=8))) if n > 2 else []
    keys = [0, *keys, n - 1]
    koma = draw(st.integers(1, 4))
    spacing = draw(st.sampled_from(list(Spacing)))
    strength = draw(st.floats(1.05, 4.0))
    seed = draw(st.integers(0, 2**31))
    arm = tuple(Key(float(k), draw(st.floats(-180, 180)), draw(st.sampled_from(list(Interp))))
                for k in keys)
    mouth_frames = sorted(draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=10)))
    mouth = tuple(Key(float(f), draw(st.sampled_from([0.0, 0.0, 0.3, 0.7, 1.0])))
                  for f in mouth_frames)
    eye_frames = sorted(draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=10)))
    eye = tuple(Key(float(f), draw(st.sampled_from([0.0, 0.5, 1.0, 1.0]))) for f in eye_frames)
    return n, keys, koma, spacing, strength, seed, arm, mouth, eye


@pytest.fixture(scope="module")
def mini_rig(tmp_path_factory):
    rig_path, _, _ = mini_character(tmp_path_factory.mktemp("mini"))
    return open_rig(rig_path)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shots())
def test_plan_invariants_on_random_shots(mini_rig, spec):
    n, keys, koma, spacing, strength, seed, arm, mouth, eye = spec
    chans = (Channel(Target("bone", "arm", "rotation_deg"), arm),
             Channel(Target("parameter", "mouth_open"), mouth),
             Channel(Target("parameter", "eye_l_open"), eye),
             Channel(Target("parameter", "eye_r_open"), eye))
    motion = Motion("r", Path("r"), n, chans)
    s = SakugaSettings(keys=tuple(keys) if seed % 2 else None, koma=koma, spacing=spacing,
                       tame=strength, tsume=strength, seed=seed)
    plan = build_plan("r", mini_rig, motion, s)
    tm = plan.time_map
    if plan.key_source == "explicit":
        assert tm.keys == tuple(keys)
    elif plan.key_source == "keyframes":
        # issue 13: point times closer than the koma are merged, so on n's no hold is shorter
        # than n but the shot's last frame (keys were tm.keys == tuple(keys) before)
        assert set(tm.keys) <= set(keys) and tm.keys[0] == 0 and tm.keys[-1] == n - 1
        assert tm.keys == (0, n - 1) or np.all(tm.holds[:-1] >= koma)
    for k in tm.keys:
        assert tm.tau[k] == k
    assert np.all(np.diff(tm.tau) >= 0)
    arm_plan = channel(plan, "arm.rotation_deg")
    assert np.array_equal(arm_plan.values, chans[0].evaluate(tm.tau))
    for c in plan.channels:
        if c.role == "mouth":
            # issue 13: a held (not moving) open mouth keeps the original, shape None
            shaped = np.array([sh is not None for sh in c.shapes])
            assert set(np.unique(c.values[shaped])) <= set(c.levels)
            held = chans[1].evaluate(tm.tau)
            assert np.array_equal(c.values[~shaped], held[~shaped])
        if c.role == "eye":
            for b in plan.eyes.blinks:
                # issue 13: each blink has its own open level (the eye's level before it)
                window = c.values[b.closing_start:b.end + 1]
                assert len(set(window)) <= 3 and window.min() >= c.levels[0]
    # the plan is a pure function of its inputs: chunk invariance of everything downstream
    again = build_plan("r", mini_rig, motion, s)
    for c1, c2 in zip(plan.channels, again.channels):
        assert np.array_equal(c1.values, c2.values)


# -- issue 13: hand-keyed channels a frame apart, on our own motion format -----------------

def test_our_motion_keyed_a_frame_apart_has_no_short_holds(mini_rig):
    n = 73
    arm = tuple(Key(float(f), v) for f, v in ((0, 0.0), (20, 30.0), (45, -20.0), (72, 0.0)))
    other = tuple(Key(float(f), v) for f, v in ((0, 0.0), (21, 5.0), (46, 8.0), (72, 0.0)))
    chans = (Channel(Target("bone", "arm", "rotation_deg"), arm),
             Channel(Target("bone", "arm", "x"), other))
    motion = Motion("k", Path("k"), n, chans)
    for koma in (2, 3):
        plan = build_plan("k", mini_rig, motion, SakugaSettings(koma=koma))
        assert plan.time_map.keys == (0, 20, 45, 72)  # the arm turns at 20 and 45
        holds = plan.time_map.holds
        assert np.all(holds[:-1] >= koma) and holds[-1] == 1
        points = {k["frame"]: k["points"] for k in plan.summary()["keys"]}
        assert points == {0: [0.0], 20: [20.0, 21.0], 45: [45.0, 46.0], 72: [72.0]}
    # on 1s nothing is merged
    plan = build_plan("k", mini_rig, motion, SakugaSettings(koma=1))
    assert plan.time_map.keys == (0, 20, 21, 45, 46, 72)


def test_segment_override_keeps_its_key(mini_rig):
    n = 73
    arm = tuple(Key(float(f), v) for f, v in ((0, 0.0), (20, 30.0), (72, 0.0)))
    other = tuple(Key(float(f), v) for f, v in ((0, 0.0), (21, 5.0), (72, 0.0)))
    chans = (Channel(Target("bone", "arm", "rotation_deg"), arm),
             Channel(Target("bone", "arm", "x"), other))
    motion = Motion("k", Path("k"), n, chans)
    s = SakugaSettings(koma=3, segments=((21, (("koma", 2),)),))
    plan = build_plan("k", mini_rig, motion, s)
    assert 21 in plan.time_map.keys and 20 not in plan.time_map.keys


@pytest.mark.parametrize("shot_name", ["wave", "talk", "pan"])
def test_repeated_values_are_the_previous_pose(shot_name, sample_shot):
    """A frame `Plan.repeats_previous` flags poses as the frame before it, and the frame
    source's runs (which skip posing such frames) are the runs of the frames' own poses."""
    from sakuga_render.frames import FrameSource

    opened = sample_shot(shot_name)
    rig, plan = opened.renderable_rig(), opened.plan
    source = FrameSource(rig, plan, (480, 270), sources={})
    prints = [source.pose(i).fingerprint() for i in range(plan.n_frames)]
    repeats = plan.repeats_previous
    assert not repeats[0]
    for i in np.flatnonzero(repeats):
        assert prints[i] == prints[i - 1], i
    if shot_name != "pan":  # pan's camera moves on every frame
        assert repeats.sum() > plan.n_frames // 2  # held drawings are most frames on 3s
    own = [i for i in range(plan.n_frames) if i == 0 or prints[i] != prints[i - 1]]
    for first in (0, 7):
        got = [(a, b) for _, a, b in source.runs(first, plan.n_frames - 1)]
        starts = [first] + [i for i in own if i > first]
        assert got == list(zip(starts, [s - 1 for s in starts[1:]] + [plan.n_frames - 1]))
