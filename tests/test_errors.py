"""The bad-input catalogue of the loaders: exact one-line messages (file, place, fix)."""

import copy
import os

import pytest

from sakuga_render.errors import (CycleError, DuplicateNameError, ImageError, JsonSyntaxError,
                                  ReferenceError_, SakugaError, SchemaError)
from sakuga_render.motion import load_motion
from sakuga_render.rig import load_rig

from rigkit import motion_doc, rig_doc, solid, write_json, write_png, write_rig


def rig_error(tmp_path, doc, images=None):
    path = write_rig(tmp_path, doc, images)
    with pytest.raises(SakugaError) as info:
        load_rig(path)
    msg = str(info.value)
    assert "\n" not in msg
    return info.value, msg.replace(str(path), "RIG")


def test_malformed_json_reports_line_and_column(tmp_path):
    path = tmp_path / "rig.json"
    path.write_text('{\n  "schema": "sakuga_render.rig",\n  "version": 1\n  "name": "x"\n}\n')
    with pytest.raises(JsonSyntaxError) as info:
        load_rig(path)
    assert str(info.value) == (f"{path}: invalid JSON at line 4, column 3: Expecting ',' "
                               "delimiter; fix the syntax there")


def test_duplicate_json_key(tmp_path):
    path = tmp_path / "rig.json"
    path.write_text('{"schema": "a", "schema": "b"}')
    with pytest.raises(JsonSyntaxError, match="the key 'schema' appears twice"):
        load_rig(path)


def test_missing_file(tmp_path):
    with pytest.raises(SakugaError, match="file not found; check the path"):
        load_rig(tmp_path / "nope.json")


@pytest.mark.parametrize("mutate,expected", [
    (lambda d: d.pop("canvas"), "RIG: missing field 'canvas' (an object); add it"),
    (lambda d: d["bones"][0].pop("name"), "RIG: bones[0]: missing field 'name' (a string); add it"),
    (lambda d: d["bones"][0].update(x="left"), 'RIG: bones[0].x is "left", expected a number'),
    (lambda d: d["bones"][0].update(rotaton_deg=3),
     "RIG: bones[0]: unknown field 'rotaton_deg'; did you mean 'rotation_deg'?"),
    (lambda d: d["bones"][0].update(x=float("nan")), "RIG: bones[0].x is nan, expected a finite number"),
    (lambda d: d.update(schema="sakuga_render.motion"),
     "RIG: schema is 'sakuga_render.motion', expected 'sakuga_render.rig' (is this the right kind of file?)"),
    (lambda d: d["canvas"].update(fps=30), "RIG: canvas.fps is 30; the output timeline is 24 fps, set it to 24"),
    (lambda d: d["canvas"].update(background="blue"),
     "RIG: canvas.background is 'blue', expected a colour '#RRGGBB', '#RRGGBBAA' or 'transparent'"),
])
def test_schema_errors(tmp_path, mutate, expected):
    doc = copy.deepcopy(rig_doc())
    mutate(doc)
    err, msg = rig_error(tmp_path, doc)
    assert isinstance(err, SchemaError)
    assert msg == expected


def test_missing_parent(tmp_path):
    doc = rig_doc(bones=[{"name": "root", "parent": None}, {"name": "head", "parent": "nek"},
                         {"name": "neck", "parent": "root"}])
    err, msg = rig_error(tmp_path, doc)
    assert isinstance(err, ReferenceError_)
    assert msg == ("RIG: bones[1].parent 'nek' is not a bone (bones: root, head, neck); "
                   "did you mean 'neck'?")


def test_bone_cycle(tmp_path):
    doc = rig_doc(bones=[{"name": "root", "parent": None}, {"name": "a", "parent": "c"},
                         {"name": "b", "parent": "a"}, {"name": "c", "parent": "b"}])
    err, msg = rig_error(tmp_path, doc)
    assert isinstance(err, CycleError)
    assert msg == ("RIG: bones[1].parent: bones form a cycle (a -> c -> b -> a); make one of "
                   "them a root (parent null) or re-parent it")


def test_self_parent_is_a_cycle(tmp_path):
    doc = rig_doc(bones=[{"name": "root", "parent": "root"}])
    err, msg = rig_error(tmp_path, doc)
    assert isinstance(err, CycleError) and "(root -> root)" in msg


@pytest.mark.parametrize("section,what", [("bones", "bone"), ("parts", "part"),
                                          ("parameters", "parameter")])
def test_duplicate_names(tmp_path, section, what):
    doc = rig_doc(parameters=[{"name": "p", "min": 0, "max": 1}])
    doc[section].append(copy.deepcopy(doc[section][0]))
    err, msg = rig_error(tmp_path, doc)
    assert isinstance(err, DuplicateNameError)
    first = doc[section][0]["name"]
    assert msg == (f"RIG: {section}[1].name '{first}' is already the name of {section}[0]; "
                   f"give every {what} its own name")


def test_part_on_unknown_bone(tmp_path):
    doc = rig_doc(parts=[{"name": "box", "bone": "rot", "image": "box.png"}])
    err, msg = rig_error(tmp_path, doc)
    assert isinstance(err, ReferenceError_)
    assert msg == "RIG: parts[0].bone 'rot' is not a bone (bones: root); did you mean 'root'?"


def test_unknown_role(tmp_path):
    doc = rig_doc(parameters=[{"name": "p", "role": "mouth"}])
    err, msg = rig_error(tmp_path, doc)
    assert msg == ("RIG: parameters[0].role is 'mouth', expected one of mouth_open, eye_open, "
                   "gaze, brow; did you mean 'mouth_open'?")


def test_missing_part_image(tmp_path):
    doc = rig_doc(parts=[{"name": "box", "bone": "root", "image": "bx.png"}])
    err, msg = rig_error(tmp_path, doc)
    assert isinstance(err, ImageError)
    assert msg == (f"RIG: parts[0].image image 'bx.png' does not exist in {tmp_path}; "
                   "check the file name")


def test_part_file_that_is_not_an_image(tmp_path):
    (tmp_path / "box.png").write_text("not a png")
    doc = rig_doc()
    path = tmp_path / "rig.json"
    write_json(path, doc)
    with pytest.raises(ImageError) as info:
        load_rig(path)
    assert str(info.value).startswith(f"{path}: parts[0].image 'box.png' is not a readable image (")
    assert str(info.value).endswith("); export it again as PNG")


def test_truncated_image(tmp_path):
    write_png(tmp_path / "full.png", solid(64, 64, (10, 200, 30, 255)))
    data = (tmp_path / "full.png").read_bytes()
    (tmp_path / "box.png").write_bytes(data[: len(data) // 2])
    path = write_json(tmp_path / "rig.json", rig_doc())
    with pytest.raises(ImageError, match="is not a readable image"):
        load_rig(path)


@pytest.mark.parametrize("rel,expected", [
    ("../box.png", "leaves the image root with '..'"),
    ("/etc/passwd", "is an absolute path"),
])
def test_image_paths_may_not_escape(tmp_path, rel, expected):
    doc = rig_doc(parts=[{"name": "box", "bone": "root", "image": rel}])
    err, msg = rig_error(tmp_path / "rig", doc)
    assert isinstance(err, ImageError) and expected in msg


def test_symlink_out_of_the_image_root(tmp_path):
    write_png(tmp_path / "outside.png", solid(4, 4))
    (tmp_path / "rig").mkdir()
    os.symlink(tmp_path / "outside.png", tmp_path / "rig" / "box.png")
    path = write_json(tmp_path / "rig" / "rig.json", rig_doc())
    with pytest.raises(ImageError, match="resolves outside the image root"):
        load_rig(path)


def test_drawings_of_different_sizes(tmp_path):
    images = {"a.png": solid(4, 4), "b.png": solid(5, 4)}
    doc = rig_doc(parameters=[{"name": "p"}], parts=[{"name": "box", "bone": "root", "drawings": {
        "parameter": "p", "images": [{"at": 0, "image": "a.png"}, {"at": 1, "image": "b.png"}]}}])
    err, msg = rig_error(tmp_path, doc, images)
    assert msg == ("RIG: parts[0].drawings.images[1] image is 5x4 but the first drawing is 4x4; "
                   "draw all of a part's drawings on canvases of the same size")


# -- motion -------------------------------------------------------------------

def motion_error(tmp_path, channels, **over):
    rig = load_rig(write_rig(tmp_path / "rig", rig_doc(
        parameters=[{"name": "mouth_open", "role": "mouth_open"}])))
    path = write_json(tmp_path / "m.motion.json", motion_doc(channels, **over))
    with pytest.raises(SakugaError) as info:
        load_motion(path, rig)
    msg = str(info.value)
    assert "\n" not in msg
    return info.value, msg.replace(str(path), "MOTION")


def key(frame, value, **kw):
    return {"frame": frame, "value": value, **kw}


@pytest.mark.parametrize("value,expected", [
    (float("nan"), "nan"), (float("inf"), "inf"), (float("-inf"), "-inf")])
def test_non_finite_key_values(tmp_path, value, expected):
    _, msg = motion_error(tmp_path, [{"parameter": "mouth_open", "keys": [key(0, 0), key(4, value)]}])
    assert msg == f"MOTION: channels[0].keys[1].value is {expected}, expected a finite number"


def test_unknown_interpolation(tmp_path):
    _, msg = motion_error(tmp_path, [{"parameter": "mouth_open",
                                      "keys": [key(0, 0, interp="bezeir"), key(4, 1)]}])
    assert msg == ("MOTION: channels[0].keys[0].interp is 'bezeir', expected one of linear, "
                   "bezier, stepped; did you mean 'bezier'?")


@pytest.mark.parametrize("frames,word", [([0, 4, 4], "twice"), ([0, 6, 4], "out of order")])
def test_keys_unsorted_or_duplicated(tmp_path, frames, word):
    _, msg = motion_error(tmp_path, [{"parameter": "mouth_open",
                                      "keys": [key(f, 0) for f in frames]}])
    assert msg == (f"MOTION: channels[0].keys[2] frame 4 is {word} (the previous key is at "
                   f"{frames[1]}); keys need strictly increasing frames")


def test_channel_for_unknown_bone(tmp_path):
    _, msg = motion_error(tmp_path, [{"bone": "arm", "property": "x", "keys": [key(0, 0)]}])
    assert msg == "MOTION: channels[0].bone 'arm' is not a bone of the rig rig.json (bones: root)"


def test_channel_for_unknown_parameter(tmp_path):
    _, msg = motion_error(tmp_path, [{"parameter": "mouth", "keys": [key(0, 0)]}])
    assert msg == ("MOTION: channels[0].parameter 'mouth' is not a parameter of the rig rig.json "
                   "(parameters: mouth_open); did you mean 'mouth_open'?")


def test_unknown_bone_property(tmp_path):
    _, msg = motion_error(tmp_path, [{"bone": "root", "property": "rotation", "keys": [key(0, 0)]}])
    assert msg == ("MOTION: channels[0].property is 'rotation', expected one of x, y, "
                   "rotation_deg, scale_x, scale_y, shear_x_deg, shear_y_deg; did you mean "
                   "'rotation_deg'?")


@pytest.mark.parametrize("n", [0, -5])
def test_zero_or_negative_duration(tmp_path, n):
    _, msg = motion_error(tmp_path, [], duration_frames=n)
    assert msg == f"MOTION: duration_frames is {n}, expected a positive number of frames"


@pytest.mark.parametrize("root,expected", [
    ("/etc", "image_root '/etc' is an absolute path; give a folder relative to the rig file"),
    ("../..", "image_root '../..' leaves the project folder"),
])
def test_image_root_may_not_leave_the_project(tmp_path, root, expected):
    doc = rig_doc(image_root=root)
    err, msg = rig_error(tmp_path / "a" / "b", doc)
    assert isinstance(err, ImageError) and msg.startswith(f"RIG: {expected}")


def test_image_root_may_be_shared_inside_the_project(tmp_path):
    # PROJECT/rigs/hana/rig.json may use PROJECT/parts/ (as the sample uses sample_parts/)
    write_png(tmp_path / "parts" / "box.png", solid(4, 4))
    doc = rig_doc(image_root="../../parts")
    path = write_json(tmp_path / "rigs" / "hana" / "rig.json", doc)
    assert load_rig(path).parts[0].drawings[0].image == tmp_path / "parts" / "box.png"
    doc = rig_doc(image_root="../../..")
    path = write_json(tmp_path / "rigs" / "evil" / "rig.json", doc)
    with pytest.raises(ImageError, match="leaves the project folder"):
        load_rig(path)


# -- huge numbers, limits, images that do not decode, names (issue 16) -----------------------

@pytest.mark.parametrize("text,expected", [
    ('"width": 1' + "0" * 400, "RIG: canvas.width is a 401-digit number, expected an integer"),
    ('"width": 1' + "0" * 5000, "RIG: canvas.width is a 5001-digit number, expected an integer"),
    ('"width": -1' + "0" * 5000, "RIG: canvas.width is a 5001-digit number, expected an integer"),
    ('"width": 1e300', "RIG: canvas.width is 1e+300, expected an integer of at most "
                       "9007199254740992 (2**53) in size"),
    ('"width": 9007199254740993', "RIG: canvas.width is 9007199254740993, expected an integer "
                                  "of at most 9007199254740992 (2**53) in size"),
    ('"x": 32', None),
])
def test_huge_numbers(tmp_path, text, expected):
    path = write_rig(tmp_path)
    doc = path.read_text()
    if expected is None:  # a huge integer in a number field
        text, expected = '"x": 1' + "0" * 5000, ("RIG: bones[0].x is a 5001-digit number, "
                                                 "expected a finite number")
        path.write_text(doc.replace('"x": 32', text))
    else:
        path.write_text(doc.replace('"width": 64', text))
    with pytest.raises(SchemaError) as info:
        load_rig(path)
    assert str(info.value).replace(str(path), "RIG") == expected


def test_canvas_pixel_limit(tmp_path):
    err, msg = rig_error(tmp_path, rig_doc(canvas={"width": 16384, "height": 16384}))
    assert msg == ("RIG: canvas is 16384x16384 (268435456 pixels), over the limit of 67108864 "
                   "pixels (8192x8192); make the canvas smaller")
    err, msg = rig_error(tmp_path, rig_doc(canvas={"width": 16385, "height": 1}))
    assert msg == "RIG: canvas.width is 16385, expected 1..16384 pixels"
    assert load_rig(write_rig(tmp_path, rig_doc(canvas={"width": 16384, "height": 4096})))


def test_frame_limit(tmp_path):
    _, msg = motion_error(tmp_path, [], duration_frames=10**9)
    assert msg == ("MOTION: duration_frames is 1000000000, over the limit of 172800 frames (two "
                   "hours at 24 fps); split the motion into shorter shots")


def png_rig_error(tmp_path, data: bytes):
    (tmp_path / "box.png").write_bytes(data)
    path = write_json(tmp_path / "rig.json", rig_doc())
    with pytest.raises(ImageError) as info:
        load_rig(path)
    return str(info.value).replace(str(path), "RIG")


def test_pixel_data_that_ends_early(tmp_path):
    """Header and CRCs valid, the zlib stream complete but two rows short: Pillow would fill
    them with black; the loader refuses the image."""
    import numpy as np
    from pngkit import pixel_data, png_bytes

    rgba = np.full((6, 8, 4), 200)
    short = pixel_data(rgba[:4], 8)
    assert png_rig_error(tmp_path, png_bytes(rgba, 8, 6, data=short)) == (
        "RIG: parts[0].image 'box.png' is not a readable image (the pixel data ends early, 132 "
        "of 198 bytes); export it again as PNG")


def test_chunk_with_a_wrong_crc(tmp_path):
    from pngkit import chunk, chunks, png_bytes

    good = png_bytes(solid(8, 6), 8, 6)
    parts = chunks(good)
    bad = b"\x89PNG\r\n\x1a\n" + b"".join(chunk(k, d, 1234 if k == b"IDAT" else None)
                                         for k, d in parts)
    msg = png_rig_error(tmp_path, bad)
    assert msg.startswith("RIG: parts[0].image 'box.png' is not a readable image (")
    assert "broken PNG file" in msg and msg.endswith("); export it again as PNG")


@pytest.mark.parametrize("mode,save,expected", [
    ("F", "tif", "floating-point pixels (mode F) are not supported; save it as an 8- or 16-bit "
                 "image"),
    ("I", "tif", "32-bit integer pixels (mode I) are not supported; save it as an 8- or 16-bit "
                 "image"),
])
def test_pixel_modes_that_cannot_be_converted(tmp_path, mode, save, expected):
    from PIL import Image

    Image.new(mode, (8, 6)).save(tmp_path / f"box.{save}")
    doc = rig_doc(parts=[{"name": "box", "bone": "root", "image": f"box.{save}"}])
    path = write_json(tmp_path / "rig.json", doc)
    with pytest.raises(ImageError) as info:
        load_rig(path)
    assert str(info.value) == (f"{path}: parts[0].image 'box.{save}' is not a readable image "
                               f"({expected}); export it again as PNG")


def test_sixteen_bit_colour_key_is_refused(tmp_path):
    import struct

    import numpy as np
    from pngkit import png_bytes

    rgb = np.full((6, 8, 3), 30000)
    data = png_bytes(rgb, 16, 2, trns=struct.pack(">HHH", 30000, 30000, 30000))
    assert png_rig_error(tmp_path, data) == (
        "RIG: parts[0].image 'box.png' is not a readable image (its 16-bit tRNS colour key "
        "cannot be matched after the reduction to 8 bits; save it with an alpha channel); "
        "export it again as PNG")


def test_image_over_pillows_own_bomb_limit(tmp_path):
    """A header of 100 Mpx (over Pillow's warning limit): refused from the header, no warning."""
    import struct
    import warnings

    from pngkit import chunk

    data = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 10000, 10000, 8, 6, 0,
                                                              0, 0))
            + chunk(b"IDAT", b"") + chunk(b"IEND", b""))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert png_rig_error(tmp_path, data) == (
            "RIG: parts[0].image image 'box.png' is 10000x10000 pixels, over the limit of "
            "67108864 pixels; scale it down")


@pytest.mark.parametrize("name,problem", [
    ("../x", "contains '/'"),
    ("a/b", "contains '/'"),
    ("a\\b", "contains '\\'"),
    ("..", "contains '..'"),
    ("a..b", "contains '..'"),
    (".hidden", "starts with '.' (a hidden file)"),
    ("a\nb", "contains the control character U+000A"),
    ("a\x00b", "contains the control character U+0000"),
    ("\ud800", "contains a lone surrogate U+D800"),
    ("", "is empty"),
])
def test_shot_names_must_be_plain_file_names(tmp_path, name, problem):
    from sakuga_render.errors import one_line
    from sakuga_render.shot import load_shot

    path = write_json(tmp_path / "s.shot.json", {
        "schema": "sakuga_render.shot", "version": 1, "name": name, "rig": "rig.json",
        "motion": "m.motion.json"})
    with pytest.raises(SchemaError) as info:
        load_shot(path)
    tail = "; give a plain file name such as 'wave'"
    assert str(info.value) == one_line(f"{path}: name '{name}' {problem}{tail}")


def test_long_names_are_refused():
    from sakuga_render.names import name_problem

    assert name_problem("x" * 200) is None
    assert name_problem("x" * 201) == "is 201 bytes long, over the limit of 200; give a shorter name"
    assert name_problem("\u3042" * 67) == ("is 201 bytes long, over the limit of 200; give a "
                                           "shorter name")
    assert name_problem("ワンカット_01") is None
