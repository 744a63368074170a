"""One JSON dialect per Spine editor version (`sakuga_render.io.spine.versions`), checked against
the official runtime of that version on small skeletons written in its layout.

``tests/spine/make_versions.py`` writes the skeletons and, with
``tools/spine_reference/conformance.mjs``, their reference poses from the
runtime of their version (spine-ts 3.7 for ``path37``, spine-core 4.0 for
``deform40``, spine-core 4.3.13 for the 4.3 rigs, the 4.2 feature rigs in 4.3's
layout by ``tools/spine_reference/spine43.py``); the comparison is the tool's own
(`conformance.compare_animation`:
every bone's world transform and every shown attachment's world vertices at
every 24 fps frame).
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import pytest

from sakuga_render.errors import SakugaError
from sakuga_render.io.spine import load_spine, read_skeleton
from sakuga_render.io.spine.versions import DIALECTS

ROOT = Path(__file__).resolve().parent.parent
FIX = ROOT / "tests" / "spine"
sys.path.insert(0, str(ROOT / "tools" / "spine_reference"))
from conformance import compare_animation  # noqa: E402

TOLERANCE_PX = 1e-4


RUNTIMES = {(3, 7): "spine-ts 3.7", (4, 0): "@esotericsoftware/spine-core@4.0.31",
            (4, 3): "@esotericsoftware/spine-core@4.3.13"}
RIGS_43 = ("ik43", "transform43", "path43", "mesh43", "mapping43", "physics43", "shear43")


@pytest.mark.parametrize("name, version", [("path37", (3, 7)), ("ik37", (3, 7)),
                                           ("deform40", (4, 0)),
                                           *((n, (4, 3)) for n in RIGS_43)])
def test_each_version_matches_its_own_runtime(name, version):
    ref = json.loads((FIX / "reference" / f"{name}_runtime.json").read_text())
    assert ref["package"].startswith(RUNTIMES[version])
    assert read_skeleton(FIX / f"{name}.json").version == version
    for anim, frames in ref["animations"].items():
        imp = load_spine(FIX / f"{name}.json", atlas=FIX / "versions.atlas", animation=anim,
                         canvas_size=(64, 64), origin=(0, 0))
        assert not imp.warnings
        res = compare_animation(imp, frames, name, anim)
        assert res.frames == len(frames) >= 25
        assert res.bone_err < TOLERANCE_PX, (anim, res.bone_err)
        assert res.vertex_err < TOLERANCE_PX, (anim, res.vertex_err)
        assert res.attachment_mismatches == 0


def test_3x_stretching_ik_keeps_its_childs_y_offset():
    """Spine 3.x's two-bone IK keeps the child's y offset while it stretches (4.0 on: drops
    it): ``ik37`` is 3.3 px off spine-ts 3.7 the 4.x way (3.7's stretchyman-stretchy-ik-pro
    was 7.1e-2 px)."""
    assert all(c.stretch_keeps_child_y for c in read_skeleton(FIX / "ik37.json").iks)
    assert not any(c.stretch_keeps_child_y for c in read_skeleton(FIX / "ik42.json").iks)
    from dataclasses import replace
    ref = json.loads((FIX / "reference" / "ik37_runtime.json").read_text())
    skel = read_skeleton(FIX / "ik37.json")
    skel = replace(skel, iks=tuple(replace(c, stretch_keeps_child_y=False) for c in skel.iks))
    imp = load_spine(skel, atlas=FIX / "versions.atlas", canvas_size=(64, 64), origin=(0, 0))
    assert compare_animation(imp, ref["animations"]["move"], "ik37", "move").bone_err > 1.0


def test_the_rigs_move_what_their_version_reads_differently():
    """The 3.7 path timelines (``paths``) and the 4.0 deform timelines (``deform``) are read:
    without them the runtime's poses are far away."""
    path37 = load_spine(FIX / "path37.json", atlas=FIX / "versions.atlas")
    assert {c.target.kind for c in path37.motion.channels} >= {"path"}
    deform40 = load_spine(FIX / "deform40.json", atlas=FIX / "versions.atlas")
    assert len(deform40.rig.deforms) == 3


def _write(tmp_path: Path, doc: dict, name: str = "s.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def test_a_section_of_another_version_is_named_not_dropped(tmp_path):
    """A 3.8 file with 3.7's ``paths`` (or any field an animation of its version does not
    have) is refused with the field named; --skip-unsupported renders without it, saying so."""
    doc = json.loads((FIX / "path37.json").read_text())
    doc["skeleton"]["spine"] = "3.8.99"
    doc["skins"] = [{"name": "default", "attachments": doc["skins"]["default"]}]
    for tl in doc["animations"]["move"]["paths"]["pa"].values():
        for key in tl:
            if isinstance(key.get("curve"), list):  # 3.8 curves: c1 with c2, c3, c4 beside
                c1, c2, c3, c4 = key["curve"]
                key.update(curve=c1, c2=c2, c3=c3, c4=c4)
    path = _write(tmp_path, doc)
    with pytest.raises(SakugaError) as e:
        load_spine(path, atlas=FIX / "versions.atlas")
    assert str(e.value).startswith(
        f"{path}: animations.move.paths is not an animation field of Spine 3.8 JSON (ignored; "
        "the fields are bones, slots, ik, transform, path, deform, drawOrder, draworder, events)")
    imp = load_spine(path, atlas=FIX / "versions.atlas", skip_unsupported=True)
    assert any("skipped: animations.move.paths is not an animation field" in w
               for w in imp.warnings)
    doc["animations"]["move"]["path"] = doc["animations"]["move"].pop("paths")
    fixed = load_spine(_write(tmp_path, doc, "t.json"), atlas=FIX / "versions.atlas")
    assert not fixed.warnings and any(c.target.kind == "path" for c in fixed.motion.channels)


@pytest.mark.parametrize("spine, message", [
    ("4.4.01", "skeleton.spine '4.4.01': Spine 4.4 is a version this reader does not know (3.7, "
               "3.8, 4.0, 4.1, 4.2, 4.3 are); export the skeleton again from one of those"),
    ("5.0.1", "skeleton.spine '5.0.1': Spine 5.0 is a version this reader does not know (3.7, "
              "3.8, 4.0, 4.1, 4.2, 4.3 are); export the skeleton again from one of those"),
    ("3.6.53", "skeleton.spine '3.6.53': Spine 3.6 files are not supported (3.7, 3.8, 4.0, "
               "4.1, 4.2, 4.3 are); export the skeleton again from one of those"),
])
def test_an_unknown_version_is_named(tmp_path, spine, message):
    doc = json.loads((FIX / "deform40.json").read_text())
    doc["skeleton"]["spine"] = spine
    path = _write(tmp_path, doc)
    with pytest.raises(SakugaError) as e:
        load_spine(path, atlas=FIX / "versions.atlas")
    assert str(e.value) == f"{path}: {message}"


def test_a_43_constraints_list_in_an_older_file_is_named(tmp_path):
    doc = copy.deepcopy(json.loads((FIX / "deform40.json").read_text()))
    doc["constraints"] = [{"type": "slider", "name": "s"}]
    path = _write(tmp_path, doc)
    with pytest.raises(SakugaError) as e:
        load_spine(path, atlas=FIX / "versions.atlas")
    assert str(e.value) == (f"{path}: constraints is Spine 4.3's list of constraints, but "
                            "skeleton.spine says 4.0.64; export the skeleton again")


def test_every_dialect_differs_where_its_version_differs():
    """The differences the versions' runtimes read, each stated once."""
    assert [v for v, d in DIALECTS.items() if d.path_section == "paths"] == [(3, 7)]
    assert [v for v, d in DIALECTS.items() if d.deform_section == "deform"] == [(3, 7), (3, 8),
                                                                                 (4, 0)]
    assert [v for v, d in DIALECTS.items() if d.normalised_curves] == [(3, 7), (3, 8)]
    assert [v for v, d in DIALECTS.items() if d.inherit_key == "inherit"] == [(4, 2), (4, 3)]
    assert [v for v, d in DIALECTS.items() if d.constraints_list] == [(4, 3)]
    assert [v for v, d in DIALECTS.items() if not d.key_mix_scale_y_of_x] == [(4, 3)]
    assert [v for v, d in DIALECTS.items() if d.fixed_path_position_of_lengths] == [(3, 7),
                                                                                    (3, 8)]


# -- names and options a user expects (issue 25, item 5) ---------------------------------------

KUMO = FIX / "kumo42.json"


def test_an_animation_in_a_folder_renders_without_name(tmp_path, capsys):
    """``emotes/talk`` (Spine's animation folders) names its frames ``kumo_emotes-talk``,
    inside --out, with no --name."""
    from sakuga_render.cli import main
    doc = json.loads(KUMO.read_text())
    doc["animations"]["emotes/talk"] = doc["animations"].pop("talk")
    doc["animations"]["../../up"] = doc["animations"]["wrap"]
    skel = _write(tmp_path, doc, "kumo.json")
    for part in ("kumo42.atlas", "kumo42.png"):
        (tmp_path / part).write_bytes((FIX / part).read_bytes())
    (tmp_path / "kumo.atlas").write_bytes((FIX / "kumo42.atlas").read_bytes())
    out = tmp_path / "out"
    assert main(["spine", "render", str(skel), "--animation", "emotes/talk", "--skin", "alt",
                 "--out", str(out), "--frames", "0-1", "--format", "png", "--jobs", "1"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "kumo_emotes-talk.0000.png", "kumo_emotes-talk.0001.png",
        "kumo_emotes-talk.manifest.json"]
    assert main(["spine", "render", str(skel), "--animation", "../../up", "--skin", "alt",
                 "--out", str(out / "up"), "--frames", "0", "--format", "png", "--jobs", "1"]) == 0
    assert sorted(p.name for p in (out / "up").iterdir()) == ["kumo_.-.-up.0000.png",
                                                             "kumo_.-.-up.manifest.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kumo.atlas", "kumo.json",
                                                         "kumo42.atlas", "kumo42.png", "out"]


def test_unchosen_skins_are_named_and_skins_combine(tmp_path):
    imp = load_spine(KUMO, atlas=FIX / "kumo42.atlas")
    assert imp.warnings[-1] == (
        f"{KUMO}: warning: no --skin chosen, and 1 attachment(s) the slots show are in no skin "
        "in use (ribbon: ribbon); the skeleton's skins: alt (choose one with --skin NAME, or "
        "wear several with --skin A,B)")
    assert not any("no --skin chosen" in w for w in load_spine(
        KUMO, atlas=FIX / "kumo42.atlas", skin="alt").warnings)
    # a second skin "hat" gives the head another drawing: worn with alt, both show
    doc = json.loads(KUMO.read_text())
    doc["skins"].append({"name": "hat", "attachments": {"head": {"head": {
        "name": "star", "width": 30, "height": 24}}}})
    path = _write(tmp_path, doc, "kumo.json")
    (tmp_path / "kumo.atlas").write_bytes((FIX / "kumo42.atlas").read_bytes())
    (tmp_path / "kumo42.png").write_bytes((FIX / "kumo42.png").read_bytes())
    both = load_spine(path, skin="alt,hat")
    rig = both.rig
    head, ribbon = rig.slot_index("head"), rig.slot_index("ribbon")
    assert rig.drawables[head][rig.lookup[head]["head"]].region.name == "star"  # hat's
    assert "ribbon" in rig.lookup[ribbon]  # alt's
    assert rig.skin == "alt,hat" and rig.active_bones[load_spine(path).skeleton.bone_index(
        "ribbon")]
    later = load_spine(path, skin="hat,alt").rig  # the later skin wins a key both have
    assert later.drawables[head][later.lookup[head]["head"]].region.name == "star"
    with pytest.raises(SakugaError, match=r"--skin 'hta' is not a skin of the skeleton \(skins: "
                       r"default, alt, hat\); did you mean 'hat'\?"):
        load_spine(path, skin="alt,hta")


def test_a_negative_origin_is_a_value(tmp_path):
    from sakuga_render.cli import main
    out = tmp_path / "out"
    assert main(["spine", "render", str(KUMO), "--skin", "alt", "--origin", "-200,300",
                 "--canvas", "64x64", "--out", str(out), "--frames", "0", "--format", "png", "--jobs", "1"]) == 0
    assert [p.name for p in out.glob("*.png")] == ["kumo42_talk.0000.png"]
    imp = load_spine(KUMO, skin="alt", canvas_size=(64, 64), origin=(-200.0, 300.0))
    assert tuple(imp.rig.to_canvas[:2, 2]) == (-200.0, 300.0)


@pytest.mark.parametrize("name, section", [("path37", "paths"), ("deform40", "deform")])
def test_an_export_keeps_its_versions_layout(tmp_path, name, section):
    """export-spine writes path and deform timelines where the skeleton's own version reads
    them (3.7 ``paths``, 3.x / 4.0 ``deform``), so its runtime plays them."""
    from sakuga_render.io.spine import export_document
    from sakuga_render.plan import build_plan
    from sakuga_render.shot import SakugaSettings
    imp = load_spine(FIX / f"{name}.json", atlas=FIX / "versions.atlas", canvas_size=(64, 64),
                     origin=(0, 0))
    plan = build_plan("move", imp.rig, imp.motion, SakugaSettings(koma=2))
    doc, new = export_document(imp, plan)
    assert section in doc["animations"][new]
    path = _write(tmp_path, doc, f"{name}.json")
    again = load_spine(path, atlas=FIX / "versions.atlas", animation=new, canvas_size=(64, 64),
                       origin=(0, 0))
    assert not again.warnings
    kind = "path" if name == "path37" else "deform"
    assert any(c.target.kind == kind for c in again.motion.channels)


def test_a_field_no_version_has_is_reported(tmp_path):
    """A field neither the runtimes nor the editor write (a typo such as ``rotaton``) is
    named in a warning, on bones, slots, constraints, skins and attachments."""
    doc = json.loads((FIX / "path37.json").read_text())
    doc["bones"][1]["rotaton"] = 30
    doc["path"][0]["spaceing"] = 3
    doc["skins"]["default"]["a0"]["arm_upper"]["scalex"] = 2
    imp = load_spine(_write(tmp_path, doc), atlas=FIX / "versions.atlas")
    unknown = [w.split(": warning: ", 1)[1] for w in imp.warnings]
    assert unknown == [
        "bones[1].rotaton is a field Spine 3.7 JSON does not have (ignored)",
        "path[0].spaceing is a field Spine 3.7 JSON does not have (ignored)",
        "skins.default.a0.arm_upper.scalex is a field Spine 3.7 JSON does not have (ignored)"]


# -- Spine 4.3 (issue 25, item 2 and 3) ---------------------------------------------------------

def test_43_rigs_are_read_from_the_constraints_list():
    """Each 4.3 rig holds the constraints of its 4.2 original, read from one list in its
    update order (the 4.2 ``order``s), and poses them: without the constraints (mixes 0) the
    runtime's poses are far away."""
    for n in ("ik", "transform", "path"):
        new, old = read_skeleton(FIX / f"{n}43.json"), read_skeleton(FIX / f"{n}42.json")
        assert "constraints" in new.doc and n not in new.doc
        kind = {"ik": "iks", "transform": "transforms", "path": "paths"}[n]
        assert [(c.name, c.bones, c.target) for c in getattr(new, kind)] == [
            (c.name, c.bones, c.target) for c in sorted(getattr(old, kind),
                                                       key=lambda c: c.order)]
        assert [c.order for c in getattr(new, kind)] == sorted(c.order for c in
                                                              getattr(new, kind))
    old_t = {c.name: c for c in read_skeleton(FIX / "transform42.json").transforms}
    for c in read_skeleton(FIX / "transform43.json").transforms:  # localSource, additive, mixes
        o = old_t[c.name]
        assert (c.local, c.relative, c.mix_rotate, c.mix_scale_y) == (
            o.local, o.relative, o.mix_rotate, o.mix_scale_y)
    assert any(c.uniform for c in read_skeleton(FIX / "ik43.json").iks)  # scaleY: "uniform"
    linked = [a for s in read_skeleton(FIX / "mesh43.json").skins
              for a in s.attachments.values() if a.kind == "linkedmesh"]
    assert linked and all(a.parent for a in linked)  # its "source"


def _doc43(name: str = "transform43") -> dict:
    return json.loads((FIX / f"{name}.json").read_text())


def _refusal(tmp_path: Path, doc: dict) -> str:
    path = _write(tmp_path, doc)
    with pytest.raises(SakugaError) as e:
        load_spine(path, atlas=FIX / "versions.atlas")
    text = str(e.value)
    assert "\n" not in text and text.startswith(f"{path}: ")
    return text[len(f"{path}: "):]


def test_43_transform_mappings_are_read_in_order(tmp_path):
    """A 4.3 transform constraint's ``properties``: each source property with its offset and
    the properties it sets (offset, max, scale; spine-core 4.3's defaults 0, 1, 1), in the
    file's order; a property nothing is set to has mix 0 (`mapping43` is posed by them)."""
    by = {c.name: c for c in read_skeleton(FIX / "mapping43.json").transforms}
    aw = by["aw"]
    assert aw.mappings == (("rotate", 0.0, (("x", 0.0, 1.0, 0.5), ("rotate", 0.0, 1.0, 1.0))),
                           ("x", 10.0, (("y", 5.0, 1.0, -1.0),)),
                           ("scaleX", 0.0, (("shearY", 0.0, 1.0, 20.0),)))
    assert aw.mix_scale_x == 0.0 and aw.mix_scale_y == 0.0 and aw.mix_x == 0.6
    assert by["rw"].clamp and not by["aw"].clamp
    assert by["al"].local_source and not by["al"].local
    assert by["rl"].local and not by["rl"].local_source and by["rl"].relative
    doc = _doc43("mapping43")
    doc["constraints"][0]["properties"]["rotate"]["to"]["rotaton"] = {}
    assert _refusal(tmp_path, doc).startswith(
        "constraints[0].properties.rotate.to.rotaton is not a property a transform constraint "
        "sets (properties: rotate, x, y, scaleX, scaleY, shearY); did you mean 'rotate'?")


@pytest.mark.parametrize("constraint, message", [
    ({"type": "slider", "name": "sl", "animation": "move", "bone": "root", "property": "x"},
     "constraints[0] is the slider constraint 'sl': a slider plays an animation by a bone's "
     "value, which sakuga-render does not pose yet; remove it in Spine or export the skeleton "
     "from Spine 4.2"),
    ({"type": "spring", "name": "sp"}, "constraints[0].type is 'spring', expected one of ik, "
     "transform, path, physics, slider"),
])
def test_43_what_is_not_posed_is_refused_naming_the_kind(tmp_path, constraint, message):
    doc = _doc43()
    doc["constraints"].insert(0, constraint)
    assert _refusal(tmp_path, doc) == message


def test_43_other_new_fields_are_refused_or_named(tmp_path):
    doc = _doc43("ik43")
    ik = next(c for c in doc["constraints"] if c["type"] == "ik")
    i = doc["constraints"].index(ik)
    ik["scaleY"] = "volume"
    assert _refusal(tmp_path, doc).startswith(
        f"constraints[{i}].scaleY is 'volume': the IK constraint '{ik['name']}' keeps the "
        "bone's volume as it stretches (Spine 4.3)")
    ik["scaleY"] = "uniform"
    doc["ik"] = []
    assert _refusal(tmp_path, doc).startswith(
        "ik is a list of the constraints of Spine 4.2 and before, but Spine 4.3 lists every "
        "constraint in 'constraints'")
    mesh = _doc43("mesh43")
    linked = next((slot, key) for slot, atts in mesh["skins"][0]["attachments"].items()
                  for key, a in atts.items() if a.get("type") == "linkedmesh")
    mesh["skins"][0]["attachments"][linked[0]][linked[1]]["slot"] = "other"
    assert "is a linked mesh whose source mesh is in the slot 'other' (Spine 4.3)" in \
        _refusal(tmp_path, mesh)
    clip = json.loads((FIX / "clip42.json").read_text())
    from spine43 import to43
    clip = to43(clip)
    for atts in clip["skins"][0]["attachments"].values():
        for a in atts.values():
            if a.get("type") == "clipping":
                a["inverse"] = True
    assert ".inverse is true: the clipping polygon hides what is inside it (Spine 4.3)" in \
        _refusal(tmp_path, clip)
    # a 4.3 draw order folder timeline is named, not dropped
    doc = _doc43("path43")
    doc["animations"]["move"]["drawOrderFolder"] = [{"slots": [], "keys": []}]
    assert _refusal(tmp_path, doc).startswith(
        "animations.move.drawOrderFolder is a Spine 4.3 drawOrderFolder timeline, which "
        "sakuga-render does not read yet (ignored)")


def test_43_physics_is_drawn_between_its_steps():
    """4.3 physics: its defaults (inertia 0.5, damping 0.85, a mix key 1), ``scaleY`` modes,
    and the spring drawn between its last two steps (`PhysicsData.lag`): ``physics43`` matches
    spine-core 4.3.13 (above); played with 4.2's rule it is 25 px away."""
    from dataclasses import replace
    doc = {"skeleton": {"spine": "4.3.00"}, "bones": [{"name": "root"}, {"name": "b",
           "parent": "root", "length": 10}], "constraints": [
               {"type": "physics", "name": "p", "bone": "b", "scaleX": 1, "scaleY": "volume"}]}
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        c = read_skeleton(_write(Path(tmp), doc)).physics[0]
    assert (c.inertia, c.damping, c.lag, c.scale_y_mode) == (0.5, 0.85, True, "volume")
    assert not read_skeleton(FIX / "physics42.json").physics[0].lag
    ref = json.loads((FIX / "reference" / "physics43_runtime.json").read_text())
    imp = load_spine(FIX / "physics43.json", atlas=FIX / "versions.atlas", canvas_size=(64, 64),
                     origin=(0, 0))
    skel = replace(imp.skeleton, physics=tuple(replace(p, lag=False)
                                               for p in imp.skeleton.physics))
    old = load_spine(skel, atlas=FIX / "versions.atlas", canvas_size=(64, 64), origin=(0, 0))
    res = compare_animation(old, ref["animations"]["move"], "physics43", "move")
    assert res.bone_err > 1.0


def test_43_bones_get_their_local_values_back_whole():
    """A 4.3 bone a constraint turned gets local values that give its world transform back
    whole (spine-core 4.3's updateLocalTransform); 4.2's way (scaleY times the shear's cosine)
    puts ``shear43``'s physics bones 2 px off once the parent's physics moves them."""
    from sakuga_render.spine.constraints import _Skeleton
    from sakuga_render.spine.bones import BoneLocal
    parent = BoneLocal(0, 0, 25, 1.6, 0.6, 0, 0, "normal")
    for mode in ("normal", "onlyTranslation", "noRotationOrReflection", "noScale",
                 "noScaleOrReflection"):
        child = BoneLocal(10, 4, -40, 1.3, 0.8, 12, 8, mode)
        sk = _Skeleton([-1, 0], [0, 50], [parent, child], exact_locals=True)
        sk.update(0, *sk.applied[0])
        sk.update(1, *sk.applied[1])
        before = list(sk.world[1])
        sk.update_applied(1)
        sk.update(1, *sk.applied[1])
        assert max(abs(p - q) for p, q in zip(before, sk.world[1])) < 1e-9, mode
    ref = json.loads((FIX / "reference" / "shear43_runtime.json").read_text())
    imp = load_spine(FIX / "shear43.json", atlas=FIX / "versions.atlas", canvas_size=(64, 64),
                     origin=(0, 0))
    from dataclasses import replace
    old = replace(imp.rig, version=(4, 2))
    res = compare_animation(replace(imp, rig=old), ref["animations"]["move"], "shear43", "move")
    assert res.vertex_err > 1.0


def test_43_key_defaults_differ_from_42():
    """A 4.3 transform key's mixScaleY defaults to 1, not to its mixScaleX (spine-core 4.3's
    SkeletonJson); the converter writes the 4.2 value out."""
    assert not DIALECTS[(4, 3)].key_mix_scale_y_of_x and DIALECTS[(4, 2)].key_mix_scale_y_of_x
    from spine43 import to43
    doc = to43({"skeleton": {"spine": "4.2.35"}, "bones": [{"name": "root"}],
                "animations": {"a": {"transform": {"t": [{"time": 0, "mixScaleX": 0.5}]}}}})
    assert doc["animations"]["a"]["transform"]["t"][0]["mixScaleY"] == 0.5
