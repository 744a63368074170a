"""Mouth and eye roles on image sequences (``tests/spine/face42.json``).

The rig (written by ``tests/spine/make_rigs.py``) draws its mouth as a 3-frame region
sequence (closed, mid, open) and its eyes as a region and a mesh sequence (closed, half,
open; setup frame 2), with sequence timelines that talk and blink. ``mask42.json`` is the same
face with attachment timelines on those slots (the mouth swaps to ``shout``, the eyes hide).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sakuga_render.errors import SakugaError
from sakuga_render.io.spine import RoleSpec, export_spine, load_spine
from sakuga_render.motion import Target
from sakuga_render.plan import build_plan
from sakuga_render.rig import Role
from sakuga_render.shot import SakugaSettings

FIX = Path(__file__).parent / "spine"
FACE = FIX / "face42.json"
ROLES = (RoleSpec(Role.MOUTH_OPEN, slot="mouth", origin="--mouth-slot"),
         RoleSpec(Role.EYE_OPEN, slot="eye_l", origin="--eye-slots"),
         RoleSpec(Role.EYE_OPEN, slot="eye_r", origin="--eye-slots"))
#: the sequence frames the face's timelines show at each 24 fps frame (hold keys)
TALK = [(6, 2), (9, 1), (12, 2), (15, 0), (18, 2), (21, 1), (24, 0)]


def _shown_by_keys(n: int, keys, setup: int) -> list[int]:
    out = [setup] * n
    for start, index in keys:
        out[start:] = [index] * (n - start)
    return out


def _frame_shown(rig, slot: str, values, shapes=None) -> int:
    """The index, within its sequence, of the frame the slot draws."""
    si = rig.slot_index(slot)
    name = rig.attachment_of(si, values, shapes)
    first = rig.lookup[si][name]
    return rig.drawables[si][first].frames.index(rig.frame_of(si, first, values, shapes))


def _pose_frame(rig, slot: str, values, shapes=None) -> int:
    """The same, read from the pose the renderer draws."""
    si = rig.slot_index(slot)
    part = next(p for p in rig.pose(values, shapes=shapes).parts if p.name == slot)
    first = rig.lookup[si][rig.attachment_of(si, values, shapes)]
    return rig.drawables[si][first].frames.index(part.drawing)


def test_sequence_role_smooth_value_follows_the_sequence_timeline():
    imp = load_spine(FACE, roles=ROLES)
    plan = build_plan("face", imp.rig, imp.motion, SakugaSettings(smooth=True))
    mouth = next(c for c in plan.channels if c.target == Target("parameter", "mouth"))
    want = _shown_by_keys(plan.n_frames, TALK, 0)
    assert list(mouth.values) == [(0.0, 0.5, 1.0)[k] for k in want]
    eye = next(c for c in plan.channels if c.target == Target("parameter", "eye_l"))
    assert eye.values[0] == 1.0 and eye.values[32] == 0.0 and eye.values[30] == 0.5
    # the sequence timelines the roles drive are not channels of their own any more
    assert not [c for c in imp.motion.channels if c.target.kind == "sequence"]
    assert {p.name: p.default for p in imp.rig.parameters} == {"mouth": 0.0, "eye_l": 1.0,
                                                               "eye_r": 1.0}


def test_plan_shapes_pick_the_sequence_frames_region_and_mesh():
    imp = load_spine(FACE, roles=ROLES)
    rig = imp.rig
    plan = build_plan("face", rig, imp.motion, SakugaSettings(koma=2, seed=3))
    seen = {"mouth": set(), "eye_l": set(), "eye_r": set()}
    for f in range(plan.n_frames):
        values, shapes = plan.values_at(f), plan.shapes_at(f)
        for slot in seen:
            k = _pose_frame(rig, slot, values, shapes)
            assert k == _frame_shown(rig, slot, values, shapes)
            shape = shapes.get(slot)
            if shape is not None:
                assert k == ("closed", "mid", "open").index(shape.value), (f, slot, shape)
            seen[slot].add(k)
    assert seen["mouth"] >= {0, 1} and seen["eye_l"] == seen["eye_r"] == {0, 1, 2}
    assert rig.drawables[rig.slot_index("eye_r")][0].mesh is not None  # a mesh sequence


def test_mouth_frames_name_the_sequence_frames_in_any_order():
    roles = (RoleSpec(Role.MOUTH_OPEN, slot="mouth", frames=(2, 1, 0), origin="--mouth-frames"),)
    imp = load_spine(FACE, roles=roles)
    plan = build_plan("face", imp.rig, imp.motion, SakugaSettings(smooth=True))
    mouth = next(c for c in plan.channels if c.target == Target("parameter", "mouth"))
    want = _shown_by_keys(plan.n_frames, TALK, 0)  # frame 2 is now "closed", frame 0 "open"
    assert list(mouth.values) == [(1.0, 0.5, 0.0)[k] for k in want]
    for f in (0, 6, 9):
        assert _frame_shown(imp.rig, "mouth", plan.values_at(f)) == want[f]


@pytest.mark.parametrize("spec, message", [
    (RoleSpec(Role.MOUTH_OPEN, slot="mouth", frames=(0, 1, 5), origin="--mouth-frames"),
     "--mouth-frames mouth: frames 0,1,5 are not three different frames of the sequence "
     "'mouth' (frames 0..2)"),
    (RoleSpec(Role.MOUTH_OPEN, slot="head", frames=(0, 1, 2), origin="--mouth-frames"),
     "--mouth-frames head: --mouth-frames needs a slot whose attachment is an image sequence"),
    (RoleSpec(Role.EYE_OPEN, slot="eye_l", attachments=("eye", "eye", "eye"), frames=(0, 1, 2),
              origin="--eye-frames"), "give the three attachments or the three sequence frames"),
])
def test_sequence_role_errors_are_one_line(spec, message):
    with pytest.raises(SakugaError) as e:
        load_spine(FACE, roles=(spec,))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_export_writes_sequence_keys_that_replay_the_plan(tmp_path):
    imp = load_spine(FACE, roles=ROLES)
    plan = build_plan("face", imp.rig, imp.motion, SakugaSettings(koma=2, seed=3))
    out, name = export_spine(imp, plan, tmp_path / "face_sakuga.json")
    doc = json.loads(out.read_text())
    seq = doc["animations"][name]["attachments"]["default"]
    assert set(seq) == {"mouth", "eye_l", "eye_r"}
    assert all(k["mode"] == "hold" for k in seq["mouth"]["mouth"]["sequence"])
    again = load_spine(out, animation=name, images=FIX / "images")  # no roles: plain Spine
    for f in range(plan.n_frames):
        values, shapes = plan.values_at(f), plan.shapes_at(f)
        replay = {c.target: float(c.at_seconds(f / 24)[0]) for c in again.motion.channels}
        for slot in ("mouth", "eye_l", "eye_r"):
            assert _frame_shown(again.rig, slot, replay) == \
                _frame_shown(imp.rig, slot, values, shapes), (f, slot)


def test_cli_mouth_frames_and_shot_file(tmp_path, capsys):
    from sakuga_render.cli import main
    assert main(["spine", "plan", str(FACE), "--mouth-slot", "mouth", "--mouth-frames", "0,1,2",
                 "--eye-slots", "eye_l,eye_r", "--koma", "2", "--format", "csv"]) == 0
    text = capsys.readouterr().out
    assert "mouth:shape" in text and ",mid," in text
    shot = tmp_path / "face.spine-shot.json"
    shot.write_text(json.dumps({
        "schema": "sakuga_render.spine_shot", "version": 1, "skeleton": str(FACE),
        "images": str(FIX / "images"),
        "roles": {"mouth": {"slot": "mouth", "frames": [0, 1, 2]},
                  "eyes": [{"slot": "eye_l"}, {"slot": "eye_r", "frames": [0, 1, 2]}]}}))
    assert main(["spine", "plan", str(shot), "--format", "csv"]) == 0
    assert "eye_r:shape" in capsys.readouterr().out
    assert main(["spine", "plan", str(FACE), "--mouth-slot", "mouth", "--mouth-frames", "0,1"]) == 2
    assert "--mouth-frames '0,1': expected three sequence frame numbers" in capsys.readouterr().err


# -- attachment timelines on a sequence role's slot (tests/spine/mask42.json) ----------------

MASK = FIX / "mask42.json"
#: the mouth has two attachments (its sequence and ``shout``): its frames are named
MASK_ROLES = (RoleSpec(Role.MOUTH_OPEN, slot="mouth", frames=(0, 1, 2), origin="--mouth-frames"),
              *ROLES[1:])


def _shown(rig, slot: str, values, shapes=None) -> tuple[str | None, int | None]:
    """What the slot draws in the pose: its attachment and, for a sequence, the frame."""
    si = rig.slot_index(slot)
    part = next((p for p in rig.pose(values, shapes=shapes).parts if p.name == slot), None)
    if part is None:
        return None, None
    name = rig.attachment_of(si, values, shapes)
    first = rig.drawables[si][rig.lookup[si][name]]
    return name, first.frames.index(part.drawing) if first.frames else None


def test_sequence_role_slot_shows_what_its_attachment_timeline_says():
    """The slot hides (``null``) and swaps (``shout``) as its timeline says; while it shows
    the role's sequence, the role picks the frame (the smooth value, the plan's shapes)."""
    imp = load_spine(MASK, roles=MASK_ROLES)
    rig = imp.rig
    smooth = build_plan("mask", rig, imp.motion, SakugaSettings(smooth=True))
    mouth = [_shown(rig, "mouth", smooth.values_at(f)) for f in range(smooth.n_frames)]
    eyes = [_shown(rig, "eye_l", smooth.values_at(f)) for f in range(smooth.n_frames)]
    assert [f for f, (name, _) in enumerate(mouth) if name == "shout"] == list(range(24, 30))
    assert [f for f, (name, _) in enumerate(eyes) if name is None] == list(range(12, 18))
    talk = _shown_by_keys(smooth.n_frames, TALK + [(27, 2), (33, 1)], 0)
    assert [k for name, k in mouth if name == "mouth"] == [
        k for f, k in enumerate(talk) if not 24 <= f < 30]
    assert all(name == "eye" for f, (name, _) in enumerate(eyes) if not 12 <= f < 18)
    plan = build_plan("mask", rig, imp.motion, SakugaSettings(koma=2, seed=3))
    seen, checked = set(), 0
    for f in range(plan.n_frames):
        values, shapes = plan.values_at(f), plan.shapes_at(f)
        timeline = rig.attachment_names[rig.slot_index("mouth")][
            int(values[Target("part", "mouth", "attachment")])]
        name, k = _shown(rig, "mouth", values, shapes)
        assert name == timeline, f
        if name == "mouth" and shapes.get("mouth") is not None:
            assert k == ("closed", "mid", "open").index(shapes["mouth"].value), f
            checked += 1
        seen.add(name)
    assert seen == {"mouth", "shout"} and checked >= 20


def test_export_keeps_a_sequence_role_slots_attachment_timeline(tmp_path):
    imp = load_spine(MASK, roles=MASK_ROLES)
    plan = build_plan("mask", imp.rig, imp.motion, SakugaSettings(koma=3, seed=1))
    out, name = export_spine(imp, plan, tmp_path / "mask_sakuga.json")
    slots = json.loads(out.read_text())["animations"][name]["slots"]
    assert [k["name"] for k in slots["eye_l"]["attachment"]] == ["eye", None, "eye"]
    assert [k["name"] for k in slots["mouth"]["attachment"]] == ["mouth", "shout", "mouth"]
    again = load_spine(out, animation=name, images=FIX / "images")  # plain Spine: no roles
    assert again.motion.n_frames == plan.n_frames
    for f in range(plan.n_frames):
        replay = {c.target: float(c.at_seconds(f / 24)[0]) for c in again.motion.channels}
        for slot in ("mouth", "eye_l", "eye_r"):
            assert _shown(again.rig, slot, replay) == \
                _shown(imp.rig, slot, plan.values_at(f), plan.shapes_at(f)), (f, slot)


def test_a_sequence_role_on_a_slot_that_never_shows_it_is_an_error(tmp_path):
    doc = json.loads(MASK.read_text())
    doc["slots"][1]["attachment"] = "shout"
    del doc["animations"]["talk"]["slots"]["mouth"]
    path = tmp_path / "shout.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(SakugaError) as e:
        load_spine(path, roles=MASK_ROLES, images=FIX / "images")
    assert str(e.value) == (
        f"{path}: --mouth-frames mouth: the animation 'talk' never shows the sequence 'mouth' "
        "in the slot (it shows 'shout': slots[1].attachment); show it in the setup pose or the "
        "slot's attachment timeline, or give the role to another slot")
    doc["animations"]["talk"]["slots"]["mouth"] = {"attachment": [{"time": 0.5, "name": None}]}
    path.write_text(json.dumps(doc))
    with pytest.raises(SakugaError) as e:
        load_spine(path, roles=MASK_ROLES, images=FIX / "images")
    assert "(it shows 'shout', no attachment: animations.talk.slots.mouth.attachment); " \
        in str(e.value)


def test_a_fourth_frame_is_allowed_only_while_the_slot_hides_the_sequence(tmp_path):
    import shutil
    shutil.copytree(FIX / "images", tmp_path / "images")
    shutil.copy(FIX / "images" / "mouthseq1.png", tmp_path / "images" / "mouthseq4.png")
    doc = json.loads(MASK.read_text())
    doc["skins"][0]["attachments"]["mouth"]["mouth"]["sequence"]["count"] = 4
    anim = doc["animations"]["talk"]
    anim["attachments"]["default"]["mouth"]["mouth"]["sequence"] = [
        {"time": 0.5, "mode": "hold", "index": 3}, {"time": 0.75, "mode": "hold", "index": 1}]
    anim["slots"]["mouth"] = {"attachment": [{"time": 0.5, "name": None},
                                             {"time": 0.75, "name": "mouth"}]}
    path = tmp_path / "four.json"
    path.write_text(json.dumps(doc))
    imp = load_spine(path, roles=MASK_ROLES, images=tmp_path / "images")
    plan = build_plan("four", imp.rig, imp.motion, SakugaSettings(smooth=True))
    assert [_shown(imp.rig, "mouth", plan.values_at(f)) for f in (11, 12, 17, 18)] == [
        ("mouth", 0), (None, None), (None, None), ("mouth", 1)]
    anim["slots"]["mouth"]["attachment"][0]["name"] = "mouth"  # frame 3 shown: an error
    path.write_text(json.dumps(doc))
    with pytest.raises(SakugaError, match="shows frame 3 of the sequence 'mouth'"):
        load_spine(path, roles=MASK_ROLES, images=tmp_path / "images")
