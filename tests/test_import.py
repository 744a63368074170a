"""`sakuga-render import`: layered PSD / ORA files to a rig folder that renders like the file.

The real files in tests/psd/ were written by Photoshop (psd-tools' test files), CLIP STUDIO
PAINT, GIMP, Krita and ImageMagick (tests/psd/README.md says which); each rest pose must be
within 40 dB PSNR (premultiplied RGBA) of the flattened image the file stores.
"""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import layeredkit as kit
from sakuga_render import api
from sakuga_render.cli import main
from sakuga_render.importer import Roles, normalise, read_document, tags_of
from sakuga_render.render import render_frame
from sakuga_render.shapes import Shape

ROOT = Path(__file__).resolve().parent.parent
FILES = ROOT / "tests" / "psd"
WAV = ROOT / "rigs" / "hana" / "dialogue.wav"
#: the real files whose every feature the importer draws, and the tool that wrote each
REAL = json.loads((FILES / "files.json").read_text())


def premultiplied(rgba: np.ndarray) -> np.ndarray:
    a = rgba.astype(np.float64)
    return np.concatenate([a[..., :3] * a[..., 3:] / 255.0, a[..., 3:]], axis=-1)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((premultiplied(a) - premultiplied(b)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0 ** 2 / mse)


def rest_frame(folder: Path) -> np.ndarray:
    shot = api.open_shot(folder / "rest.shot.json")
    return render_frame(shot.renderable_rig(), shot.plan, 0, background=(0, 0, 0, 0))


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_files_rest_pose_is_the_stored_composite(tmp_path, name, capsys):
    assert main(["import", str(FILES / name), "-o", str(tmp_path / "rig")]) == 0
    reference = read_document(FILES / name).composite
    assert reference is not None and reference[..., 3].any()
    db = psnr(rest_frame(tmp_path / "rig"), reference)
    assert db >= 40.0, (name, db)


def test_the_real_files_cover_the_modes_and_features(tmp_path):
    """What the acceptance set above exercises (so dropping a file from it is noticed)."""
    seen_modes, seen = set(), set()
    for name in REAL:
        doc = read_document(FILES / name)

        def walk(layers):
            for layer in layers:
                seen_modes.add(layer.blend)
                seen.update(k for k, v in (("clipping", layer.clipping),
                                           ("mask", layer.mask is not None),
                                           ("opacity", layer.opacity < 1),
                                           ("group", layer.is_group)) if v)
                walk(layer.children or [])
        walk(doc.layers)
    assert {"normal", "multiply", "screen", "overlay", "linear_dodge", "darken", "lighten",
            "pass_through"} <= seen_modes
    assert {"clipping", "mask", "opacity", "group"} <= seen
    tools = {REAL[n] for n in REAL}
    assert {"Photoshop", "GIMP", "Krita", "ImageMagick"} <= tools


def test_a_disabled_mask_is_ignored_and_an_enabled_one_drawn(tmp_path):
    doc = read_document(FILES / "mask-disabled.psd")
    masked = [layer for layer in doc.layers if layer.mask is not None]
    assert not masked  # the file's one mask is disabled: read as none
    doc = read_document(FILES / "mask.psd")
    assert any(layer.mask is not None for layer in doc.layers)


# -- names, tags, roles --------------------------------------------------------------------------

def test_names_match_case_insensitively_without_tags_or_gimp_suffix():
    assert normalise("Open #2") == "open"
    assert normalise("[slot]  MOUTH ") == "mouth"
    assert normalise("目") == "目"
    roles = Roles()
    assert roles.of("開き", ["open"]) == "open"
    assert roles.of("Closed #3", ["closed", "open"]) == "closed"
    assert roles.of("口", ["mouth"]) == "mouth" and roles.of("kuchi", ["eyes"]) is None
    assert tags_of("arm [bone][skin:red] [mesh]") == ({"bone": "", "skin": "red"}, ["[mesh]"],
                                                     "arm")


def character(tmp_path, scale=0.2, edit=None) -> Path:
    size, nodes = kit.hana_layers(scale)
    if edit:
        edit(nodes)
    return kit.write_ora(tmp_path / "hana.ora", size, nodes)


def test_a_character_imports_to_a_talking_shot_that_moves_mouth_and_eyes(tmp_path, capsys):
    ora = character(tmp_path)
    out = tmp_path / "rig"
    assert main(["import", str(ora), "-o", str(out), "--audio", str(WAV)]) == 0
    printed = capsys.readouterr().out
    assert "[mouth: closed, mid, open]" in printed and printed.count("[eye: ") == 2
    assert "bone head" in printed and "guide" not in printed  # [ignore]d
    rig = json.loads((out / "rig.json").read_text())
    roles = {p["name"]: p["role"] for p in rig["parameters"]}
    assert roles == {"mouth_open": "mouth_open", "eye_l_open": "eye_open",
                     "eye_r_open": "eye_open"}
    head = next(b for b in rig["bones"] if b["name"] == "head")
    assert head["parent"] == "root"  # the pivot: the head's [origin] layer
    # the rest pose is the drawing as it is shown
    assert psnr(rest_frame(out), read_document(ora).composite) >= 40
    shot = api.open_shot(out / "talk.shot.json")
    plan = shot.plan
    mouth = [plan.shapes_at(f).get("mouth_open") for f in range(plan.n_frames)]
    assert {Shape.CLOSED, Shape.MID, Shape.OPEN} <= set(mouth)
    eyes = [plan.shapes_at(f).get("eye_l_open") for f in range(plan.n_frames)]
    assert Shape.CLOSED in eyes  # it blinks
    from sakuga_render.audio import read_wav

    wav = read_wav(WAV)
    assert plan.n_frames == int(np.ceil(len(wav.samples) / wav.rate * 24)) + 12
    assert (out / WAV.name).read_bytes() == WAV.read_bytes()


def test_vowel_mouths_stand_in_and_roles_json_maps_other_names(tmp_path, capsys):
    def edit(nodes):
        head = next(n for n in nodes if n["name"] == "head")
        mouth = next(n for n in head["children"] if n["name"] == "口")
        mouth["name"] = "kuchi-pakupaku"
        names = {"開き": "あ", "半開き": "i", "閉じ": "shut"}
        for child in mouth["children"]:
            child["name"] = names[child["name"]]
    ora = character(tmp_path, edit=edit)
    roles = tmp_path / "roles.json"
    roles.write_text(json.dumps({"mouth": "kuchi-pakupaku", "closed": ["shut"]}))
    assert main(["import", str(ora), "-o", str(tmp_path / "a"), "--roles", str(roles)]) == 0
    printed = capsys.readouterr().out
    assert "[mouth: closed, mid, open; open from a, mid from i]" in printed
    rig = json.loads((tmp_path / "a" / "rig.json").read_text())
    vowels = sorted(p["name"] for p in rig["parts"] if p.get("opacity") == 0)
    assert vowels == ["kuchi-pakupaku_a", "kuchi-pakupaku_i"]  # kept for vowel timing
    # without the roles file the group is plain layers, and the import says so
    assert main(["import", str(ora), "-o", str(tmp_path / "b")]) == 0
    assert "no mouth group" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text('{"mouht": "x"}')
    assert main(["import", str(ora), "-o", str(tmp_path / "c"), "--roles", str(bad)]) == 2
    assert "did you mean 'mouth'" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_unsupported_features_are_one_warning_line_each(tmp_path, capsys):
    assert main(["import", str(FILES / "double-stroke-effects.psd"), "-o", str(tmp_path / "r")]) \
        == 0
    err = capsys.readouterr().err.strip().splitlines()
    layer = "double-stroke-effects.psd: layer 'Rectangle 1': not supported: "
    assert [line.split(layer)[1] for line in err] == [
        "a vector mask (the stored pixels are drawn, not the path)",
        "layer effects (Stroke; not drawn)"]


def test_a_slot_and_a_merge_group(tmp_path, capsys):
    red = Image.new("RGBA", (4, 4), (255, 0, 0, 255))
    blue = Image.new("RGBA", (6, 2), (0, 0, 255, 255))
    nodes = [kit.stack("hat [slot]", [kit.layer("red", red, 2, 2),
                                      kit.layer("blue", blue, 1, 1, visibility="hidden")]),
             kit.stack("badge [merge]", [kit.layer("b1", red, 10, 10),
                                         kit.layer("b2", blue, 11, 12)])]
    ora = kit.write_ora(tmp_path / "x.ora", (16, 16), nodes)
    assert main(["import", str(ora), "-o", str(tmp_path / "r")]) == 0
    rig = json.loads((tmp_path / "r" / "rig.json").read_text())
    hat = next(p for p in rig["parts"] if p["name"] == "hat")
    assert [d["at"] for d in hat["drawings"]["images"]] == [0.0, 1.0]
    assert rig["parameters"] == [{"name": "hat_drawing", "min": 0, "max": 1.0, "default": 1.0,
                                  "role": None}]
    assert [p["name"] for p in rig["parts"]] == ["badge", "hat"]
    assert psnr(rest_frame(tmp_path / "r"), read_document(ora).composite) == float("inf")


# -- bad files -----------------------------------------------------------------------------------

def _zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _stack(src: str = "data/a.png", name: str = "a") -> bytes:
    return (f'<image w="8" h="8"><stack><layer name="{name}" src="{src}" x="0" y="0"/>'
            '</stack></image>').encode()


def _png() -> bytes:
    import io

    buf = io.BytesIO()
    Image.new("RGBA", (8, 8), (255, 0, 0, 255)).save(buf, format="PNG")
    return buf.getvalue()


def _bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    psd = (FILES / "clipping-mask5.psd").read_bytes()
    cases: dict[str, tuple[Path, str]] = {}

    def file(name: str, data: bytes, expect: str) -> None:
        (tmp / name).write_bytes(data)
        cases[name] = (tmp / name, expect)

    file("truncated.psd", psd[: len(psd) // 2], "is not a readable PSD")
    file("text.psd", b"hello, not a psd" * 4, "is not a Photoshop document")
    cmyk = bytearray(psd)
    cmyk[24:26] = (4).to_bytes(2, "big")
    file("cmyk.psd", bytes(cmyk), "is a CMYK document")
    cases["32bit5x5.psd"] = (FILES / "32bit5x5.psd", "has 32 bits a channel")
    cases["0layers.psd"] = (FILES / "0layers_tblocks.psd", "has no layers")
    cases["escape.ora"] = (_zip(tmp / "escape.ora", {"stack.xml": _stack("../../evil.png"),
                                                     "data/a.png": _png()}),
                           "'../../evil.png' leaves the archive")
    cases["absolute.ora"] = (_zip(tmp / "absolute.ora", {"stack.xml": _stack("/etc/passwd")}),
                             "'/etc/passwd' leaves the archive")
    cases["dotdot-name.ora"] = (_zip(tmp / "dotdot-name.ora", {
        "stack.xml": _stack(name="../../x"), "data/a.png": _png()}), "its name contains '/'")
    cases["slash-name.ora"] = (_zip(tmp / "slash-name.ora", {
        "stack.xml": _stack(name="arm/left"), "data/a.png": _png()}), "its name contains '/'")
    cases["bomb.ora"] = (_zip(tmp / "bomb.ora", {"stack.xml": _stack(),
                                                 "data/a.png": bytes(4 * 1024 * 1024)}),
                         "unpacks to 4194304 bytes, over the limit")
    deep = "".join(f'<stack name="g{i}">' for i in range(150)) + "</stack>" * 150
    cases["deep.ora"] = (_zip(tmp / "deep.ora", {"stack.xml": (
        f'<image w="8" h="8"><stack>{deep}</stack></image>').encode()}),
        "nests stacks more than 100 deep")
    cases["notzip.ora"] = (tmp / "notzip.ora", "not a readable zip")
    (tmp / "notzip.ora").write_bytes(b"PK\x03\x04 nope")
    return cases


def test_bad_files_are_one_line_exit_2_and_write_nothing(tmp_path, capsys, monkeypatch):
    from sakuga_render.io import ora

    monkeypatch.setattr(ora, "MAX_PNG_BYTES", 1024 * 1024)  # the bomb: 4 MiB of zeros
    inputs = tmp_path / "in"
    inputs.mkdir()
    cases = _bad_files(inputs)
    work = tmp_path / "work"
    work.mkdir()
    for name, (path, expect) in cases.items():
        before = sorted(os.walk(tmp_path))
        out = work / "out"
        code = main(["import", str(path), "-o", str(out)])
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert code == 2, (name, captured.err)
        assert len(lines) == 1 and lines[0].startswith("sakuga-render: error: "), (name, lines)
        assert expect in lines[0] and str(path) in lines[0], (name, lines[0])
        assert captured.out == ""
        assert not out.exists(), name
        assert sorted(os.walk(tmp_path)) == before, name  # nothing written anywhere
    assert not (tmp_path.parent / "evil.png").exists()


def test_stack_xml_attributes_not_read_are_noted(tmp_path, capsys):
    stack_xml = ('<image w="8" h="8"><stack><layer name="a" src="data/a.png" x="0" y="0" '
                 'glow="1" blur="2"/></stack></image>')
    ora = _zip(tmp_path / "x.ora", {"stack.xml": stack_xml.encode(), "data/a.png": _png()})
    assert main(["import", str(ora), "-o", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f"sakuga-render: warning: {ora}: {note}" for note in (
        "no mergedimage.png of the canvas size", "stack.xml attribute 'blur' is not read",
        "stack.xml attribute 'glow' is not read")]


def test_a_bad_dialogue_is_refused_before_anything_is_written(tmp_path, capsys):
    wav = tmp_path / "voice.wav"
    wav.write_bytes(b"RIFF\x04\x00\x00\x00WAVE")
    out = tmp_path / "rig"
    assert main(["import", str(FILES / "mask.psd"), "-o", str(out), "--audio", str(wav)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(wav) in err[0] and not out.exists()


def test_an_existing_folder_is_refused_unless_empty_or_forced(tmp_path, capsys):
    out = tmp_path / "rig"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    src = FILES / "transparentbg-gimp.psd"
    assert main(["import", str(src), "-o", str(out)]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert main(["import", str(src), "-o", str(out), "--force", "--quiet"]) == 0
    assert (out / "notes.txt").read_text() == "mine" and (out / "rig.json").is_file()
    shutil.rmtree(out)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out.mkdir()
    (out / "parts").symlink_to(elsewhere)  # parts/ leading out of the folder
    assert main(["import", str(src), "-o", str(out), "--force"]) == 2
    assert "leads outside" in capsys.readouterr().err
    assert not any(elsewhere.iterdir()) and sorted(p.name for p in out.iterdir()) == ["parts"]
