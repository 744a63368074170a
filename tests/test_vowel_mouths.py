"""Vowel mouths (issue 27, item 3): a rig whose mouth has a drawing per vowel shows the said
vowel's own drawing; a three-shape rig keeps a / o open, i / e mid, u / n closed; the
loudness-only mouth is unchanged. See docs/timing-model.md, "Vowel mouths"."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mouthkit import check_minimum_hold
from rigkit import LOOK, ROOT, cli, mini_character, solid, write_png
from sakuga_render.api import open_shot
from sakuga_render.errors import SakugaError
from sakuga_render.face.mouth import mouth_holds
from sakuga_render.face.vowels import VOWEL_SHAPES
from sakuga_render.render import render_frame
from sakuga_render.review.timesheet import SHAPE_IDS, VOWEL_IDS, sheet_tracks
from sakuga_render.shapes import Shape, Vowel, three_shape

#: The colour of each vowel drawing of the test rig (the mouth fills its 8x8 drawing).
COLOURS = {"a": (230, 30, 30), "i": (30, 200, 30), "u": (30, 30, 230), "e": (220, 220, 20),
           "o": (20, 200, 220), "n": (120, 20, 120)}
#: Where the test rig's mouth is drawn on its 64x48 canvas (the middle of the drawing).
MOUTH_PIXEL = (32, 32)


def vowel_character(tmp_path, vowels="aiueo", line="あいうえお", cues=((4, 40),), n_frames=48,
                    **mouth):
    """The mini character with vowel mouth drawings (``vowels``; each a solid colour) and a
    shot whose mouth says ``line`` over ``cues``."""
    rig, _, shot = mini_character(tmp_path, n_frames=n_frames)
    doc = json.loads(rig.read_text())
    part = next(p for p in doc["parts"] if p["name"] == "mouth")
    if vowels:
        part["drawings"]["vowels"] = {v: f"mouth_{v}.png" for v in vowels}
        for v in vowels:
            write_png(tmp_path / f"mouth_{v}.png", solid(8, 8, (*COLOURS[v], 255)))
    rig.write_text(json.dumps(doc))
    sdoc = json.loads(shot.read_text())
    sdoc["sakuga"]["mouth"] = {**({"line": line} if line else {}),
                               **({"cues": [list(c) for c in cues]} if cues else {}), **mouth}
    shot.write_text(json.dumps(sdoc))
    return shot


def mouth_of(plan):
    return next(c for c in plan.channels if c.role == "mouth")


def test_a_vowel_mouth_shows_each_vowels_own_drawing(tmp_path):
    opened = open_shot(vowel_character(tmp_path))
    plan = opened.plan
    mouth = mouth_of(plan)
    said = plan.mouth.sounds
    assert {s for s in said if s} == set("aiueo")
    for f, sound in enumerate(said):
        if sound is not None:
            assert mouth.shapes[f] is Vowel(sound), f
        else:
            assert not isinstance(mouth.shapes[f], Vowel), f
    # the rendered frame shows the vowel's own drawing, pixel for pixel
    for f in range(plan.n_frames):
        if said[f] is not None:
            px = render_frame(opened.rig, plan, f)[MOUTH_PIXEL[1], MOUTH_PIXEL[0], :3]
            assert tuple(int(v) for v in px) == COLOURS[said[f]], (f, said[f])
    # its value is the three-shape level of the vowel (curves and exports read the value)
    low, mid, high = mouth.levels
    for f, s in enumerate(mouth.shapes):
        assert mouth.values[f] == {Shape.CLOSED: low, Shape.MID: mid,
                                   Shape.OPEN: high}[three_shape(s)]


def test_a_three_shape_rig_keeps_the_three_shape_mapping(tmp_path):
    vowel = open_shot(vowel_character(tmp_path / "v")).plan
    three = open_shot(vowel_character(tmp_path / "3", vowels="")).plan
    m3, mv = mouth_of(three), mouth_of(vowel)
    assert three.mouth.sounds == vowel.mouth.sounds
    for f, sound in enumerate(three.mouth.sounds):
        if sound is not None:
            assert m3.shapes[f] is VOWEL_SHAPES[sound]
        assert three_shape(mv.shapes[f]) is m3.shapes[f]
    np.testing.assert_array_equal(m3.values, mv.values)
    assert not any(isinstance(s, Vowel) for s in m3.shapes)


def test_n_shows_the_closed_drawing_unless_the_rig_draws_it(tmp_path):
    line = "あんい"
    plain = mouth_of(open_shot(vowel_character(tmp_path / "5", line=line)).plan)
    assert Shape.CLOSED in plain.shapes and Vowel.N not in plain.shapes
    own = open_shot(vowel_character(tmp_path / "6", vowels="aiueon", line=line)).plan
    said = own.mouth.sounds
    assert any(s == "n" for s in said)
    assert all(mouth_of(own).shapes[f] is Vowel.N for f, s in enumerate(said) if s == "n")


@pytest.mark.parametrize("koma", [2, 3, 4])
def test_vowel_drawings_keep_the_koma_and_the_holds(tmp_path, koma):
    """Still on koma: every drawing lasts at least the koma, and a drawing changes only where
    the three-shape mouth's holds change (`mouth_holds`, phased with the body)."""
    shot = vowel_character(tmp_path, line="あいうえおあおいえう", koma=koma)
    plan = open_shot(shot).plan
    shapes = list(mouth_of(plan).shapes)
    check_minimum_hold(shapes, koma)
    starts = np.flatnonzero(plan.time_map.starts).tolist()
    holds = mouth_holds(plan.n_frames, [(4, 40)], koma, body_starts=starts)
    boundaries = {h.first for h in holds}
    changes = [f for f in range(1, len(shapes)) if shapes[f] is not shapes[f - 1]]
    assert changes and set(changes) <= boundaries


def test_the_loudness_mouth_is_unchanged_on_a_vowel_rig(tmp_path):
    """Without a line (the random mouth over cues, the loudness of a dialogue) the vowel
    drawings are never shown and the plan is byte for byte the three-shape rig's."""
    wav = ROOT / "rigs" / "hana" / "dialogue.wav"
    for name, mouth in (("cues", {}), ("audio", {"audio": str(wav), "cues": None})):
        cues = None if "audio" in mouth else ((4, 40),)
        mouth = {k: v for k, v in mouth.items() if v is not None}
        vowel = open_shot(vowel_character(tmp_path / f"v{name}", line=None, cues=cues,
                                          **mouth)).plan
        three = open_shot(vowel_character(tmp_path / f"3{name}", vowels="", line=None,
                                          cues=cues, **mouth)).plan
        assert vowel.to_json().replace("/v" + name, "/") == three.to_json().replace(
            "/3" + name, "/"), name
        assert not any(isinstance(s, Vowel) for s in mouth_of(vowel).shapes)


def test_the_plan_sheet_and_page_show_which_drawing_is_on(tmp_path, capsys):
    # a o and i e: two drawings of one level in a row (the value does not change, the drawing does)
    shot = vowel_character(tmp_path, line="あおいえうあいうえお")
    plan = open_shot(shot).plan
    mouth = mouth_of(plan)
    rows = plan.rows()
    csv_rows = [line.split(",") for line in plan.to_csv().splitlines()]
    col = csv_rows[0].index(f"{mouth.target.label}:shape")
    for f, s in enumerate(mouth.shapes):
        assert rows[f][mouth.target.label]["shape"] == s.value
        assert csv_rows[f + 1][col] == s.value
    (track,) = [t for t in sheet_tracks(plan) if t.name == "mouth"]
    for f, s in enumerate(mouth.shapes):
        assert track.ids[f] == (VOWEL_IDS[s] if isinstance(s, Vowel) else SHAPE_IDS[s])
    assert {track.ids[f] for f, s in enumerate(plan.mouth.sounds) if s} == {
        VOWEL_IDS[Vowel(v)] for v in "aiueo"}
    same_level = [f for f in range(1, plan.n_frames) if mouth.shapes[f] is not mouth.shapes[f - 1]
                  and mouth.values[f] == mouth.values[f - 1]]
    assert same_level and all(plan.new_image_frames()[f] for f in same_level)
    # off the body's drawings too (the mouth on its own grid): the picture changes there
    off = vowel_character(tmp_path / "off", line="あおあおあおあお", phase="speech", koma=2)
    plan2 = open_shot(off).plan
    m2 = mouth_of(plan2)
    lone = [f for f in range(1, plan2.n_frames) if m2.shapes[f] is not m2.shapes[f - 1]
            and not plan2.time_map.starts[f]]
    assert lone and all(plan2.new_image_frames()[f] for f in lone)
    # the XDTS's mouth column and the CSV sheet carry the same ids
    out = tmp_path / "sheet.csv"
    code, _, err = cli(["timesheet", shot, "--format", "csv", "-o", out], capsys)
    assert code == 0, err
    lines = out.read_text().splitlines()
    at = lines[0].split(",").index("mouth")
    assert [line.split(",")[at] for line in lines[1:]] == list(track.ids)
    # the plan summary counts a change of vowel drawing at one level as a mouth change
    changes = sum(1 for f in range(1, plan.n_frames) if mouth.shapes[f] is not mouth.shapes[f - 1])
    assert plan.mouth_summary()["mouth_changes"] == changes


def test_the_review_pages_sheet_names_the_vowel_drawings(tmp_path):
    from sakuga_render.review.page import _xsheet

    plan = open_shot(vowel_character(tmp_path)).plan
    (mouth,) = [t for t in _xsheet(plan) if t["name"] == "mouth"]
    assert {mouth["legend"][VOWEL_IDS[Vowel(v)]] for v in "aiueo"} == {
        f"vowel {v}" for v in "aiueo"}
    assert mouth["legend"]["3"] == "open"


def test_the_look_shot_shows_its_vowels(sample_shot):
    """The sample: hana's mouth has the five vowel drawings; the look shot's line (o a | a n
    i o | i e, then the shout) shows each vowel said on its own drawing, n the closed one,
    the shout the open one."""
    opened = sample_shot("look")
    mouth = mouth_of(opened.plan)
    part = opened.rig.data.part("mouth")
    assert {d.vowel for d in part.drawings} == {None, *"aiueo"}
    pose_parts = {}
    shouted = {f for a, b in opened.plan.mouth.shouts for f in range(a, b + 2)}
    for f, sound in enumerate(opened.plan.mouth.sounds):
        if sound is None:
            continue
        if f in shouted and mouth.shapes[f] is Shape.OPEN:  # the shout holds the open mouth
            continue
        want = Vowel(sound) if sound in "aiueo" else Shape.CLOSED
        assert mouth.shapes[f] is want, (f, sound)
        pose = opened.rig.pose(opened.plan.values_at(f), None, opened.plan.shapes_at(f))
        drawn = next(p for p in pose.parts if p.name == "mouth").drawing
        assert part.drawings[drawn].vowel == (sound if sound in "aiueo" else None)
        pose_parts[sound] = drawn
    assert set(pose_parts) == set("oaine")


# -- bad input --------------------------------------------------------------------------


def bad_rig(tmp_path, change):
    shot = vowel_character(tmp_path)
    rig = tmp_path / "rig.json"
    doc = json.loads(rig.read_text())
    part = next(p for p in doc["parts"] if p["name"] == "mouth")
    change(doc, part)
    rig.write_text(json.dumps(doc))
    return shot


@pytest.mark.parametrize("change, message", [
    (lambda d, p: p["drawings"]["vowels"].pop("u"),
     "parts[2].drawings.vowels has no 'u' drawing; give a drawing for each of a, i, u, e, o "
     "(n is optional: the closed drawing)"),
    (lambda d, p: p["drawings"]["vowels"].update(x="mouth_a.png"),
     "parts[2].drawings.vowels has 'x', which is not a vowel; name the drawings a, i, u, e, o, "
     "n (n: the lips closed)"),
    (lambda d, p: p["drawings"]["vowels"].update(A="mouth_a.png"),
     "parts[2].drawings.vowels has 'A', which is not a vowel"),
    (lambda d, p: d["parameters"][0].update(role=None),
     "parts[2].drawings.vowels are vowel mouth drawings, but 'mouth_open' is not a mouth: give "
     "parameter 'mouth_open' the role 'mouth_open', or remove vowels"),
    (lambda d, p: p["drawings"]["vowels"].update(e="body.png"),
     "parts[2].drawings.vowels.e image is 20x30 but the part's drawings are 8x8; draw the vowel "
     "mouths on canvases of the same size"),
    (lambda d, p: p["drawings"]["vowels"].update(o="mouth_none.png"),
     "parts[2].drawings.vowels.o image 'mouth_none.png' does not exist"),
])
def test_bad_vowel_drawings_are_one_line(tmp_path, capsys, change, message):
    shot = bad_rig(tmp_path, change)
    out = tmp_path / "out"
    code, stdout, stderr = cli(["render", shot, "--out", out], capsys)
    lines = stderr.strip().splitlines()
    assert code == 2 and len(lines) == 1, stderr
    assert "rig.json" in lines[0] and message in lines[0], lines[0]
    assert "Traceback" not in stderr and not out.exists()


def test_vowel_drawings_never_show_for_a_value(tmp_path):
    """The smooth render (and any switched value) picks among the three shapes only, even
    where no three-shape drawing is near the value."""
    shot = bad_rig(tmp_path, lambda d, p: p["drawings"]["images"][0].update(at=0.3))
    opened = open_shot(shot)
    part = opened.rig.data.part("mouth")
    for value in np.linspace(-1.0, 1.0, 21):
        assert part.drawings[part.drawing_index(float(value))].vowel is None
    assert [part.drawings[part.shape_drawing(s)].vowel for s in Vowel] == [*"aiueo", None]


def test_a_vowel_role_on_the_look_shot_plans_with_the_cli(tmp_path, capsys):
    out = tmp_path / "look.plan.json"
    code, _, err = cli(["plan", LOOK, "-o", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    said = {(r["mouth_open"]["vowel"], r["mouth_open"]["shape"]) for r in doc["frames"]
            if r["mouth_open"]["vowel"]}
    # each vowel on its own drawing, n closed; in the shout (ねえーっ) the open mouth
    assert said == {("o", "o"), ("a", "a"), ("i", "i"), ("e", "e"), ("n", "closed"),
                    ("e", "open"), ("n", "open")}


def test_open_shot_refuses_a_vowel_rig_without_a_vowel(tmp_path):
    shot = bad_rig(tmp_path, lambda d, p: p["drawings"]["vowels"].clear())
    with pytest.raises(SakugaError, match="has no 'a' drawing"):
        open_shot(shot)


def test_heard_vowels_and_shouts_on_a_vowel_mouth():
    """The mouth from the audio (phones) shows the heard vowels' own drawings too; a hold
    inside a shout shows the open drawing (the shout holds the widest mouth), a pause rests
    on mid."""
    from sakuga_render.face.mouth import heard_holds, vowel_holds
    from sakuga_render.shapes import VOWELS

    heard = [None] * 3 + list("aaai") + [None] * 5
    _, shapes, said = heard_holds(12, [(2, 9)], heard, vowels=VOWELS)
    assert said == ["a", "i", "a", None]
    assert shapes == [Vowel.A, Vowel.I, Vowel.A, Shape.CLOSED]
    _, plain, _ = heard_holds(12, [(2, 9)], heard)
    assert plain == [Shape.OPEN, Shape.MID, Shape.OPEN, Shape.CLOSED]
    holds, shapes, said = vowel_holds(40, [(2, 13), (19, 30)], list("aiu|eoi"), 3,
                                      shouts=[(19, 30)], vowels=VOWELS)
    for h, s, v in zip(holds, shapes, said):
        if h.kind == "speech" and h.first >= 19 and h.last <= 31:
            assert s is Shape.OPEN, h
        elif h.kind == "speech":
            assert s is Vowel(v), h
        elif h.kind == "pause":
            assert s in (Shape.MID, Shape.CLOSED), h
    assert any(h.kind == "speech" and h.first >= 19 for h in holds)


def test_a_psd_or_ora_mouth_group_with_the_five_vowels_imports_as_a_vowel_mouth(tmp_path,
                                                                                 capsys):
    """The importer's layer names: a mouth group (口) holding a i u e o (or あ い う え お) besides
    its three shapes becomes a vowel mouth (drawings.vowels), and a shot saying a line shows
    each imported vowel drawing."""
    from PIL import Image

    import layeredkit as kit
    from sakuga_render.cli import main
    from sakuga_render.rig import load_rig

    scale = 0.2

    def edit(nodes):
        head = next(n for n in nodes if n["name"] == "head")
        mouth = next(n for n in head["children"] if n["name"] == "口")
        closed = next(c for c in mouth["children"] if c["name"] == "閉じ")
        for v, kana in zip("aiueo", "あいうえお"):
            im = Image.open(ROOT / "sample_parts" / f"mouth_{v}.png").convert("RGBA")
            small = im.resize(closed["image"].size, Image.Resampling.LANCZOS)
            mouth["children"].insert(0, kit.layer(kana if v in "ae" else v, small, closed["x"],
                                                  closed["y"], visibility="hidden"))

    size, nodes = kit.hana_layers(scale)
    edit(nodes)
    ora = kit.write_ora(tmp_path / "hana.ora", size, nodes)
    out = tmp_path / "rig"
    assert main(["import", str(ora), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "[mouth: closed, mid, open; vowel mouth a i u e o]" in printed
    assert "vowels a i u e o" in printed and "[vowel, hidden" not in printed
    rig = load_rig(out / "rig.json")
    (mouth_param,) = [p for p in rig.parameters if p.role is not None
                      and p.role.value == "mouth_open"]
    assert mouth_param.vowels == tuple("aiueo")
    part = next(p for p in rig.parts if p.switch_parameter == mouth_param.name)
    assert [d.vowel for d in part.drawings] == [None, None, None, *"aiueo"]
    assert not any(p.opacity == 0 for p in rig.parts)
    shot = json.loads((out / "rest.shot.json").read_text())
    shot["sakuga"]["mouth"] = {"line": "あいうえお", "cues": [[0, 0]]}
    (out / "say.shot.json").write_text(json.dumps(shot))
    opened = open_shot(out / "say.shot.json")
    said = opened.plan.mouth.sounds[0]
    assert said in "aiueo" and mouth_of(opened.plan).shapes[0] is Vowel(said)
    pose = opened.rig.pose(opened.plan.values_at(0), None, opened.plan.shapes_at(0))
    drawn = next(p for p in pose.parts if p.name == part.name).drawing
    assert part.drawings[drawn].vowel == said
    # some vowels only: they stay hidden parts, and the import says why
    size, nodes = kit.hana_layers(scale)
    edit(nodes)
    head = next(n for n in nodes if n["name"] == "head")
    mouth = next(n for n in head["children"] if n["name"] == "口")
    mouth["children"] = [c for c in mouth["children"] if c["name"] not in ("う", "u")]
    ora2 = kit.write_ora(tmp_path / "four.ora", size, nodes)
    assert main(["import", str(ora2), "-o", str(tmp_path / "four")]) == 0
    assert "a vowel mouth needs all of a i u e o; found a i e o" in capsys.readouterr().out


# -- Spine: a mouth slot whose attachments are named by vowel ------------------------------

SPINE = ROOT / "tests" / "spine"
#: The tint of each vowel attachment of the test skeleton (all drawn with the open region).
SPINE_TINTS = {"a": "ff0000ff", "i": "00ff00ff", "u": "0000ffff", "e": "ffff00ff",
               "o": "00ffffff"}


def vowel_kumo(tmp_path, vowels_only=False):
    """kumo42 with vowel attachments ``mouth_a`` ... ``mouth_o`` in its mouth slot (the open
    mouth's region, each tinted its own colour); with ``vowels_only`` the slot has no
    closed / mid / open attachments (its talk animation keys the vowels instead)."""
    import shutil

    doc = json.loads((SPINE / "kumo42.json").read_text())
    mouth = doc["skins"][0]["attachments"]["mouth"]
    for v, tint in SPINE_TINTS.items():
        mouth[f"mouth_{v}"] = {"path": "mouth_open", "width": 24, "height": 20, "color": tint}
    if vowels_only:
        for k in ("mouth_closed", "mouth_mid", "mouth_open"):
            del mouth[k]
        mouth["mouth_u"] = {"path": "mouth_closed", "width": 24, "height": 20}
        mouth["mouth_e"] = {"path": "mouth_mid", "width": 24, "height": 20}
        swap = {"mouth_closed": "mouth_u", "mouth_mid": "mouth_e", "mouth_open": "mouth_a"}
        doc["slots"] = [{**s, "attachment": swap.get(s.get("attachment"), s.get("attachment"))}
                        for s in doc["slots"]]
        for key in doc["animations"]["talk"]["slots"]["mouth"]["attachment"]:
            key["name"] = swap[key["name"]]
    for f in ("kumo42.atlas", "kumo42.png"):
        shutil.copy(SPINE / f, tmp_path / f)
    path = tmp_path / "kumo42.json"
    path.write_text(json.dumps(doc))
    return path


def spine_vowel_plan(path, line="あいうえおあいうえお"):
    from sakuga_render.io.spine import RoleSpec, load_spine
    from sakuga_render.plan import build_plan
    from sakuga_render.rig import Role
    from sakuga_render.shot import MouthSettings, SakugaSettings

    imp = load_spine(path, atlas=path.with_suffix(".atlas"), animation="talk",
                     roles=[RoleSpec(Role.MOUTH_OPEN, slot="mouth", origin="--mouth-slot")])
    settings = SakugaSettings(koma=2, mouth=MouthSettings(koma=2, line=line, cues=((2, 30),)))
    return imp, build_plan("kumo", imp.rig, imp.motion, settings)


def test_a_spine_mouth_slot_with_vowel_attachments_is_a_vowel_mouth(tmp_path):
    from sakuga_render.io.spine.export import export_document

    imp, plan = spine_vowel_plan(vowel_kumo(tmp_path))
    (role,) = [r for r in imp.rig.roles if r.parameter == "mouth"]
    assert role.attachments == ("mouth_closed", "mouth_mid", "mouth_open")
    assert role.vowels == tuple((v, f"mouth_{v}") for v in "aiueo")
    assert next(p for p in imp.rig.parameters if p.name == "mouth").vowels == tuple("aiueo")
    mouth = mouth_of(plan)
    slot = next(i for i, s in enumerate(imp.rig.slots) if s.name == "mouth")
    shown = []
    for f, sound in enumerate(plan.mouth.sounds):
        if sound is None:
            continue
        assert mouth.shapes[f] is Vowel(sound)
        name = imp.rig.attachment_of(slot, plan.values_at(f), plan.shapes_at(f))
        assert name == f"mouth_{sound}", (f, sound, name)
        shown.append(name)
    assert set(shown) == {f"mouth_{v}" for v in "aiueo"}
    # the export keys the vowel attachments where the plan shows them
    doc, anim = export_document(imp, plan)
    keys = doc["animations"][anim]["slots"]["mouth"]["attachment"]
    keyed = {k["name"] for k in keys}
    assert {f"mouth_{v}" for v in "aiueo"} <= keyed
    at = {round(k.get("time", 0.0) * 24): k["name"] for k in keys}
    for f, name in sorted(at.items()):
        want = mouth.shapes[f]
        assert name == (f"mouth_{want.value}" if isinstance(want, Vowel) else
                        role.attachments[("closed", "mid", "open").index(want.value)]), (f, name)


def test_a_spine_slot_of_vowel_mouths_only_stands_in_its_three_shapes(tmp_path):
    imp, plan = spine_vowel_plan(vowel_kumo(tmp_path, vowels_only=True))
    (role,) = [r for r in imp.rig.roles if r.parameter == "mouth"]
    assert role.attachments == ("mouth_u", "mouth_e", "mouth_a")  # closed u, mid e, open a
    assert role.vowels == tuple((v, f"mouth_{v}") for v in "aiueo")
    # the animation keys vowel drawings: the smooth value is their three-shape level
    from sakuga_render.motion import Target

    ch = imp.motion.channel(Target("parameter", "mouth"))
    assert ch.evaluate(np.array([0.0, 6.0, 9.0])).tolist() == [0.0, 1.0, 0.5]
    slot = next(i for i, s in enumerate(imp.rig.slots) if s.name == "mouth")
    for f, sound in enumerate(plan.mouth.sounds):
        if sound is not None:
            assert imp.rig.attachment_of(slot, plan.values_at(f), plan.shapes_at(f)) == \
                f"mouth_{sound}"
