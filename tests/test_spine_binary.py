"""Spine binary skeletons (.skel): the same data and poses as the JSON, and hostile files.

The fixtures in ``tests/spine/skel/`` are the test rigs encoded by the test-side encoder
``tests/skelkit.py`` (``tests/spine/make_skel.py``) in Spine 3.8, 4.0, 4.1 and 4.2. The
official examples' .skel files are checked by ``tools/spine_reference/skel_vs_json.py`` and
``conformance.py`` (not in CI: not in the repository); `test_spine.py` compares the fixtures
of the runtime cases with the official runtimes' poses.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from sakuga_render.errors import SakugaError, SchemaError
from sakuga_render.io.spine import load_spine
from sakuga_render.io.spine.binary import read_skel, read_skel_bytes
from sakuga_render.io.spine import read_animation, read_skeleton

from skelkit import encode

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools" / "spine_reference"))
from conformance import compare_animation  # noqa: E402

FIX = Path(__file__).parent / "spine"
SKEL = FIX / "skel"
sys.path.insert(0, str(FIX))
from make_skel import FIXTURES, document  # noqa: E402

IMAGES = {"kumo38": {"atlas": FIX / "kumo38.atlas"}, "kumo42": {"atlas": FIX / "kumo42.atlas"}}


def _json_twin(name: str, tmp_path: Path) -> Path:
    """The JSON document a fixture was encoded from, written beside nothing (a temp file)."""
    doc, _ = document(name)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc))
    return path


def _differences(a, b, where: str, out: list[str]) -> None:
    """Where two parsed skeletons / animations differ (numbers within float32 rounding)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.name not in ("path", "doc", "where"):
                _differences(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}", out)
    elif isinstance(a, dict):
        if set(a) != set(b):
            out.append(f"{where}: keys differ")
        for k in set(a) & set(b):
            _differences(a[k], b[k], f"{where}[{k!r}]", out)
    elif isinstance(a, (tuple, list)):
        if len(a) != len(b):
            out.append(f"{where}: {len(a)} vs {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            _differences(x, y, f"{where}[{i}]", out)
    elif isinstance(a, float) and not isinstance(b, bool):
        if not math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6):
            out.append(f"{where}: {a!r} vs {b!r}")
    elif a != b:
        out.append(f"{where}: {a!r} vs {b!r}")


def test_fixtures_are_what_make_skel_writes():
    for name in FIXTURES:
        doc, version = document(name)
        assert (SKEL / f"{name}.skel").read_bytes() == encode(doc, version), name


@pytest.mark.parametrize("name", list(FIXTURES))
def test_a_skel_reads_as_the_same_skeleton_as_its_json(name, tmp_path):
    twin = _json_twin(name, tmp_path)
    sb, sj = read_skeleton(SKEL / f"{name}.skel"), read_skeleton(twin)
    assert sb.version == FIXTURES[name][1] and sb.version_text == sj.version_text
    out: list[str] = []
    _differences(sb, sj, "skeleton", out)
    for anim in sj.animation_names:
        _differences(read_animation(sb, anim), read_animation(sj, anim), anim, out)
    assert not out, out[:5]
    assert sb.bones and sb.skins and sj.animation_names  # something was compared


@pytest.mark.parametrize("name", ["kumo38", "kumo40", "mesh40", "clip41", "path41", "physics42",
                                  "seq42", "ik40", "ik43", "transform43", "mapping43", "path43",
                                  "physics43", "mesh43", "shear43"])
def test_a_skel_poses_as_its_json(name, tmp_path):
    twin = _json_twin(name, tmp_path)
    images = IMAGES.get(FIXTURES[name][0], {"images": FIX / "images"})
    for anim in read_skeleton(twin).animation_names:
        ib = load_spine(SKEL / f"{name}.skel", animation=anim, **images)
        ij = load_spine(twin, animation=anim, **images)
        assert ib.motion.n_frames == ij.motion.n_frames > 1
        for f in range(ib.motion.n_frames):
            vb = {c.target: float(c.at_seconds(f / 24)[0]) for c in ib.motion.channels}
            vj = {c.target: float(c.at_seconds(f / 24)[0]) for c in ij.motion.channels}
            assert np.max(np.abs(np.array(ib.rig.world(vb)) - np.array(ij.rig.world(vj)))) < 1e-4
            for si in range(len(ij.rig.slots)):
                assert ib.rig.attachment_of(si, vb) == ij.rig.attachment_of(si, vj)


RIGS_43 = [n for n, (_, v) in FIXTURES.items() if v == (4, 3)]


@pytest.mark.parametrize("name", RIGS_43)
def test_a_43_skel_decodes_to_its_document(name):
    """Decoding a 4.3 fixture gives the JSON document it was encoded from: encoded again, the
    same bytes; the constraints in the same order, with the same kinds and fields (the
    decoder writes spine-core's defaults where the JSON left a field out)."""
    data = (SKEL / f"{name}.skel").read_bytes()
    doc, _ = document(name)
    decoded = read_skel_bytes(data, Path(f"{name}.skel"))
    assert encode(decoded, (4, 3)) == data
    assert decoded["skeleton"]["spine"] == doc["skeleton"]["spine"]
    assert [b["name"] for b in decoded["bones"]] == [b["name"] for b in doc["bones"]]
    assert [(c["type"], c["name"]) for c in decoded.get("constraints", [])] == [
        (c["type"], c["name"]) for c in doc.get("constraints", [])]
    mixes = dict(zip(("mixRotate", "mixX", "mixY", "mixScaleX", "mixScaleY", "mixShearY"),
                     ("rotate", "x", "y", "scaleX", "scaleY", "shearY")))
    for mine, theirs in zip(decoded.get("constraints", []), doc.get("constraints", [])):
        mapped = {to for e in theirs.get("properties", {}).values() for to in e.get("to", {})}
        for key, value in theirs.items():
            if theirs["type"] == "transform" and key in mixes and mixes[key] not in mapped:
                value = 0  # spine-core 4.3: a property nothing maps to is not mixed
            if key != "properties":
                assert mine[key] == pytest.approx(value), (name, mine["name"], key)
        for prop, entry in theirs.get("properties", {}).items():
            assert mine["properties"][prop]["offset"] == entry.get("offset", 0)
            for to, t in entry.get("to", {}).items():
                assert mine["properties"][prop]["to"][to] == {
                    "offset": t.get("offset", 0), "max": t.get("max", 1),
                    "scale": t.get("scale", 1)}, (name, prop, to)
    assert list(decoded.get("animations", {})) == list(doc.get("animations", {}))


@pytest.mark.parametrize("name", RIGS_43)
def test_spine_core_43_reads_our_skel_and_poses_it_as_we_do(name):
    """spine-core 4.3.13's own SkeletonBinary read the fixture (``make_skel.py --reference``):
    its poses of the .skel are our reader's poses of it (every bone and attachment vertex,
    every 24 fps frame of every animation), and the runtime's poses of the JSON it came
    from."""
    ref = json.loads((FIX / "reference" / f"{name}_skel_runtime.json").read_text())
    assert ref["package"] == "@esotericsoftware/spine-core@4.3.13"
    assert ref["skel_sha256"] == hashlib.sha256((SKEL / f"{name}.skel").read_bytes()).hexdigest()
    from_json = json.loads((FIX / "reference" / f"{name}_runtime.json").read_text())
    assert list(ref["animations"]) == list(from_json["animations"])
    for anim, frames in ref["animations"].items():
        for f, (a, b) in enumerate(zip(frames, from_json["animations"][anim], strict=True)):
            assert [s and s[:2] for s in a["slots"]] == [s and s[:2] for s in b["slots"]]
            assert [x is None for x in a["bones"]] == [x is None for x in b["bones"]]
            shown = [(x, y) for x, y in zip(a["bones"], b["bones"]) if x is not None]
            assert np.abs(np.array(shown, float)[:, 0] - np.array(shown, float)[:, 1]).max() \
                < 1e-4, (anim, f)
        imp = load_spine(SKEL / f"{name}.skel", atlas=FIX / "versions.atlas", animation=anim,
                         canvas_size=(64, 64), origin=(0, 0))
        assert not imp.warnings
        res = compare_animation(imp, frames, name, anim)
        assert res.frames == len(frames) >= 25
        assert res.bone_err < 1e-4 and res.vertex_err < 1e-4, (anim, res.bone_err, res.vertex_err)
        assert res.attachment_mismatches == 0


def _refusal(doc: dict, tmp_path: Path, name: str) -> tuple[str, str]:
    """The one-line errors of ``doc`` read as JSON and as the .skel encoded from it."""
    (tmp_path / f"{name}.json").write_text(json.dumps(doc))
    (tmp_path / f"{name}.skel").write_bytes(encode(doc, (4, 3)))
    out = []
    for suffix in (".json", ".skel"):
        with pytest.raises(SakugaError) as e:
            load_spine(tmp_path / f"{name}{suffix}", images=FIX / "images")
        assert "\n" not in str(e.value)
        out.append(str(e.value).split(": ", 1)[1])
    return out[0], out[1]


def test_what_43_json_refuses_a_43_skel_refuses_the_same_way(tmp_path):
    base, _ = document("ik43")
    cases = []
    doc = json.loads(json.dumps(base))  # a slider
    doc["constraints"].append({"type": "slider", "name": "sl", "bone": "arm", "property": "x",
                               "from": 0, "to": 1, "scale": 0.5, "animation": "move"})
    cases.append(("slider", doc, "is the slider constraint 'sl'"))
    doc = json.loads(json.dumps(base))  # IK keeping the bone's volume
    doc["constraints"][0]["scaleY"] = "volume"
    cases.append(("volume", doc, "is 'volume': the IK constraint 'tail'"))
    mesh, _ = document("mesh43")
    doc = json.loads(json.dumps(mesh))  # an inverse clipping polygon
    slot = doc["slots"][0]["name"]
    doc["skins"][0]["attachments"][slot]["clip"] = {
        "type": "clipping", "end": slot, "vertexCount": 3, "vertices": [0, 0, 10, 0, 0, 10],
        "inverse": True}
    cases.append(("inverse", doc, "inverse"))
    doc = json.loads(json.dumps(mesh))  # a linked mesh whose source is in another slot
    atts = doc["skins"][0]["attachments"]
    del atts["copy"]["torso"]
    atts["copy"]["torso_link"]["slot"] = "body"  # so the body's mesh lists the slot 'copy'
    cases.append(("cross-slot", doc, "is a linked mesh whose source mesh is in the slot 'body'"))
    for name, doc, expect in cases:
        from_json, from_skel = _refusal(doc, tmp_path, name)
        assert expect in from_json, (name, from_json)
        assert from_skel.split(": ", 1)[-1] == from_json.split(": ", 1)[-1], (name, from_skel)


def test_a_mesh_listing_a_timeline_slot_no_linked_mesh_inherits_is_damaged(tmp_path):
    """A 4.3 mesh's timeline slots are derived from the linked meshes of other slots that
    inherit its timelines: one naming a slot with no such linked mesh is a damaged file."""
    mesh, _ = document("mesh43")
    doc = json.loads(json.dumps(mesh))
    doc["skins"][0]["attachments"]["body"]["torso"]["_timelineSlots"] = ["copy"]
    (tmp_path / "dangling.skel").write_bytes(encode(doc, (4, 3)))
    with pytest.raises(SakugaError, match="lists the slot 'copy' for its timelines, but no "
                                          "linked mesh there inherits them; the file is damaged"):
        load_spine(tmp_path / "dangling.skel", images=FIX / "images")


def test_version_differences_are_read_from_the_layout():
    """The same rig in 4.0, 4.1 and 4.2 bytes: different files, the same skeleton."""
    files = {v: (SKEL / f"mesh{v}.skel").read_bytes() for v in ("40", "41", "42")}
    assert len(set(files.values())) == 3
    docs = {v: read_skel(SKEL / f"mesh{v}.skel") for v in files}
    assert "deform" in docs["40"]["animations"]["move"]  # 4.0 JSON's layout
    assert "attachments" in docs["41"]["animations"]["move"]
    assert "inherit" in json.dumps(docs["42"]["bones"]) and "transform" in json.dumps(
        docs["41"]["bones"])


# -- hostile files ----------------------------------------------------------------------------

def _one_line_error(data: bytes, name: str = "bad.skel") -> str:
    with pytest.raises(SakugaError) as e:
        doc = read_skel_bytes(data, Path(name))
        read_skeleton_doc_check(doc)
    text = str(e.value)
    assert text.startswith(f"{name}: ") and "\n" not in text
    return text


def read_skeleton_doc_check(doc: dict) -> None:
    """A decoded document must be JSON (it is what export-spine writes)."""
    json.dumps(doc, allow_nan=False)


@pytest.mark.parametrize("name", ["kumo38", "kumo41", "kumo40", "physics42", "mesh42", "ik40",
                                  "physics43", "mapping43", "mesh43", "path43"])
def test_truncated_anywhere_is_one_line(name):
    data = (SKEL / f"{name}.skel").read_bytes()
    cuts = sorted(set(range(0, 200)) | set(range(200, len(data), 7)))
    for n in cuts:
        text = _one_line_error(data[:n])
        assert "truncated" in text or "not a Spine binary skeleton" in text, (n, text)


@pytest.mark.parametrize("name", ["kumo38", "kumo41", "physics42", "clip42", "mapping43",
                                  "mesh43"])
def test_a_damaged_byte_is_an_error_or_a_skeleton_never_a_crash(name):
    data = (SKEL / f"{name}.skel").read_bytes()
    rng = np.random.default_rng(7)
    for pos in rng.integers(0, len(data), 300):
        for value in (0x00, 0xFF, 0x7F, data[pos] ^ 0x01):
            bad = bytearray(data)
            bad[pos] = value
            try:
                doc = read_skel_bytes(bytes(bad), Path("bad.skel"))
            except SakugaError as e:
                assert str(e).startswith("bad.skel: ") and "\n" not in str(e)
                continue
            assert isinstance(doc, dict)


def test_garbage_json_and_unknown_versions_are_named():
    rng = np.random.default_rng(3)
    text = _one_line_error(bytes(rng.integers(0, 256, 4000, dtype=np.uint8)))
    assert "not a Spine binary skeleton" in text
    assert "holds JSON text" in _one_line_error(b'{"bones": []}')
    data = (SKEL / "kumo42.skel").read_bytes()
    assert b"4.2.35" in data[:20]
    for version, expect in ((b"4.4.01", "Spine 4.4.01 binary"), (b"3.7.94", "Spine 3.7.94"),
                            (b"5.0.00", "Spine 5.0.00")):
        text = _one_line_error(data.replace(b"4.2.35", version, 1))
        assert expect in text and "3.8, 4.0, 4.1, 4.2, 4.3" in text and "JSON" in text
    kumo38 = (SKEL / "kumo38.skel").read_bytes()
    assert "3.8.75" in _one_line_error(kumo38.replace(b"3.8.99", b"3.8.75", 1))
    assert "bytes follow the last animation" in _one_line_error(data + b"\0\0")


def test_huge_counts_are_refused_before_anything_is_allocated():
    data = encode({"skeleton": {"spine": "4.2.35"}, "bones": [{"name": "root"}]}, (4, 2))
    start = 8 + 7 + 20 + 1  # hash, version, bounds and reference scale, no nonessential data
    assert data[start] == 0 and read_skel_bytes(data, Path("ok.skel"))["bones"] == [
        {"name": "root", "rotation": 0.0, "x": 0.0, "y": 0.0, "scaleX": 1.0, "scaleY": 1.0,
         "shearX": 0.0, "shearY": 0.0, "length": 0.0, "inherit": "normal", "skin": False}]
    # the string table's count: 2**31 - 1
    huge = data[:start] + bytes([0xFF, 0xFF, 0xFF, 0xFF, 0x07]) + data[start + 1:]
    tracemalloc.start()
    text = _one_line_error(huge)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "counts 2147483647 string items" in text and "truncated or damaged" in text
    assert peak < 2_000_000
    # a vertex count far beyond the file in a mesh
    mesh = bytearray((SKEL / "mesh42.skel").read_bytes())
    with pytest.raises(SchemaError):
        for pos in range(len(mesh) - 5):
            bad = bytes(mesh[:pos]) + b"\xff\xff\xff\xff\x07" + bytes(mesh[pos + 1:])
            try:
                read_skel_bytes(bad, Path("m.skel"))
            except SchemaError as e:
                if "counts 2147483647" in str(e):
                    raise


def run(*args):
    proc = subprocess.run([sys.executable, "-m", "sakuga_render.cli", *map(str, args)],
                          capture_output=True, text=True)
    return proc.returncode, proc.stdout, proc.stderr


def test_cli_takes_a_skel_everywhere_and_export_writes_json(tmp_path):
    skel = SKEL / "kumo42.skel"
    atlas = FIX / "kumo42.atlas"
    code, out, err = run("spine", "plan", skel, "--atlas", atlas, "--format", "csv")
    assert code == 0, err
    code_j, out_j, _ = run("spine", "plan", FIX / "kumo42.json", "--format", "csv")
    assert out == out_j  # the same plan as the JSON's
    code, out, err = run("spine", "render", skel, "--atlas", atlas, "--out", tmp_path / "r",
                         "--frames", "0-1", "--format", "png")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "r").glob("*.png")) == [
        "kumo42_talk.0000.png", "kumo42_talk.0001.png"]
    target = tmp_path / "kumo_sakuga.json"
    code, out, err = run("export-spine", skel, "--atlas", atlas, "-o", target)
    assert code == 0, err
    assert "as Spine 4.2.35 JSON" in out and "kumo42.skel is binary" in out
    doc = json.loads(target.read_text())
    assert doc["skeleton"]["spine"] == "4.2.35" and "talk_sakuga" in doc["animations"]
    again = read_skeleton(target)
    assert [b.name for b in again.bones] == [b.name for b in read_skeleton(skel).bones]


def test_cli_bad_skel_is_one_line_and_writes_nothing(tmp_path):
    data = (SKEL / "kumo42.skel").read_bytes()
    bad = tmp_path / "cut.skel"
    bad.write_bytes(data[:len(data) // 2])
    target = tmp_path / "out.json"
    for args in (("spine", "plan", bad), ("export-spine", bad, "-o", target),
                 ("spine", "render", bad, "--out", tmp_path / "r")):
        code, out, err = run(*args)
        assert code == 2 and out == ""
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "cut.skel" in lines[0] and "truncated" in lines[0], err
        assert "Traceback" not in err
    assert not target.exists() and not (tmp_path / "r").exists()
    code, _, err = run("export-spine", SKEL / "kumo42.skel", "--atlas", FIX / "kumo42.atlas",
                       "-o", tmp_path / "x.skel")
    assert code == 2 and "writes Spine JSON" in err and not (tmp_path / "x.skel").exists()


def test_unitys_skel_bytes_name_is_a_binary_skeleton_too(tmp_path):
    """Unity's spine-unity names the export NAME.skel.bytes: read as NAME.skel (its atlas
    NAME.atlas beside it, its frames named NAME_...)."""
    skel = tmp_path / "kumo42.skel.bytes"
    skel.write_bytes((SKEL / "kumo42.skel").read_bytes())
    (tmp_path / "kumo42.atlas").write_text((FIX / "kumo42.atlas").read_text())
    (tmp_path / "kumo42.png").write_bytes((FIX / "kumo42.png").read_bytes())
    code, out, err = run("spine", "plan", skel, "--format", "csv")
    assert code == 0, err
    assert out == run("spine", "plan", FIX / "kumo42.json", "--format", "csv")[1]
    imp = load_spine(skel)
    assert imp.rig.name == "kumo42_talk" and imp.skeleton.version == (4, 2)
