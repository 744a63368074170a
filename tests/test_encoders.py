"""Fast paths and encoders: fpng vs Pillow PNG, the sRGB chunk, the EXR header, the compositor's maths."""

import io
import struct

import numpy as np
import pytest
from PIL import Image

from sakuga_render.cli import main
from sakuga_render.io.images import (REC709_CHROMATICITIES, SRGB_CHUNK, encode_exr, encode_png,
                                     set_exr_frame)
from sakuga_render.pose import PartPose, Pose
from sakuga_render.raster import (_LINEAR_LUT16, composite, load_sources, over,
                                  to_linear_premultiplied)
from sakuga_render.rig import load_rig
from sakuga_render.transform import affine_matrix

from rigkit import mini_character, rig_doc, write_rig


def png_chunks(data: bytes) -> list[bytes]:
    """The chunk types of PNG bytes, in file order."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    kinds, at = [], 8
    while at < len(data):
        (length,) = struct.unpack(">I", data[at:at + 4])
        kinds.append(data[at + 4:at + 8])
        at += 12 + length
    return kinds


def photo(w=37, h=23, seed=5, opaque=False):
    img = np.random.default_rng(seed).integers(0, 256, size=(h, w, 4), dtype=np.uint8)
    if opaque:
        img[..., 3] = 255
    return img


@pytest.mark.parametrize("encoder", ["fpng", "pillow"])
def test_png_encoders_are_lossless_and_tag_srgb(encoder):
    img = photo()
    data = encode_png(img, 1, encoder)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(data))), img)
    kinds = png_chunks(data)
    assert kinds[0] == b"IHDR" and kinds[1] == b"sRGB" and kinds[-1] == b"IEND"
    assert kinds.index(b"sRGB") < kinds.index(b"IDAT")
    assert SRGB_CHUNK in data
    assert Image.open(io.BytesIO(data)).info.get("srgb") == 0  # perceptual intent
    assert encode_png(img, 1, encoder) == data  # deterministic


def test_png_encoders_differ_in_bytes_not_pixels():
    img = photo(opaque=True)
    fast, slow = encode_png(img, 1, "fpng"), encode_png(img, 1, "pillow")
    assert fast != slow
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(fast))),
                          np.asarray(Image.open(io.BytesIO(slow))))
    with pytest.raises(ValueError, match="unknown PNG encoder"):
        encode_png(img, 1, "zopfli")


def test_exr_header_chromaticities_and_colour_space(tmp_path):
    import OpenEXR
    import OpenImageIO as oiio

    rgba = to_linear_premultiplied(photo())
    path = tmp_path / "a.exr"
    path.write_bytes(set_exr_frame(encode_exr(rgba, frame=3, fps=25), 9))
    header = OpenEXR.File(str(path), header_only=True).header()
    assert header["colorInteropID"] == "lin_rec709_scene"
    assert np.allclose(header["chromaticities"], REC709_CHROMATICITIES, atol=1e-6)
    # Rec. 709 primaries and the D65 white point (ITU-R BT.709, CIE xy), scanlines top to bottom
    assert np.allclose(header["chromaticities"], (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290),
                       atol=1e-6)
    assert header["lineOrder"] == OpenEXR.INCREASING_Y
    # the screen window: centred, one unit wide, square pixels (OpenEXR's defaults)
    assert tuple(header["screenWindowCenter"]) == (0.0, 0.0)
    assert header["screenWindowWidth"] == 1.0 and header["pixelAspectRatio"] == 1.0
    assert header["sakuga:frame"] == 9 and header["FramesPerSecond"] == 25
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    pixels = inp.read_image("half")
    inp.close()
    assert spec.get_string_attribute("oiio:ColorSpace") == "lin_rec709_scene"
    assert np.array_equal(pixels.view(np.uint16), rgba.view(np.uint16))  # half in, same half out


@pytest.mark.parametrize("compression", ["none", "rle", "zips", "piz"])
def test_exr_lossless_compressions_round_trip(tmp_path, compression):
    import OpenEXR

    rgba = to_linear_premultiplied(photo(seed=2))
    path = tmp_path / "c.exr"
    path.write_bytes(encode_exr(rgba, compression=compression))
    got = OpenEXR.File(str(path)).channels()["RGBA"].pixels
    assert np.array_equal(got.view(np.uint16), rgba.view(np.uint16))


def test_opaque_linear_table_matches_the_float_path():
    img = photo(opaque=True)
    got = to_linear_premultiplied(img)
    assert np.array_equal(got[..., :3].view(np.uint16), np.take(_LINEAR_LUT16, img[..., :3]).view(np.uint16))
    assert (got[..., 3] == 1.0).all()
    img[0, 0, 3] = 128  # not opaque: colour premultiplied by alpha
    got = to_linear_premultiplied(img)
    assert abs(float(got[0, 0, 3]) - 128 / 255) < 1e-3
    assert abs(float(got[0, 0, 0]) - float(_LINEAR_LUT16[img[0, 0, 0]]) * 128 / 255) < 2e-3


def test_over_is_porter_duff_on_premultiplied_values():
    rng = np.random.default_rng(3)
    canvas = rng.integers(0, 256, size=(9, 11, 4), dtype=np.uint8)
    canvas[..., :3] = np.minimum(canvas[..., :3], canvas[..., 3:])  # valid premultiplied
    layer = rng.integers(0, 256, size=(4, 5, 4), dtype=np.uint8)
    layer[..., :3] = np.minimum(layer[..., :3], layer[..., 3:])
    expected = canvas.astype(np.float64)
    region = expected[2:6, 3:8]
    region[:] = layer + region * (1 - layer[..., 3:] / 255.0)
    got = canvas.copy()
    over(got, layer, 3, 2)
    assert np.abs(got.astype(np.float64) - expected).max() <= 0.5 + 1e-9  # rounded once
    assert np.array_equal(got[:2], canvas[:2])  # nothing outside the layer changes


def test_composite_of_a_rotated_part_matches_an_exact_bilinear_reference(tmp_path):
    """The OpenCV warp samples where the matrix says (pixel-centre convention), to within a level."""
    img = photo(13, 9, seed=4, opaque=True)
    doc = rig_doc(parts=[{"name": "box", "bone": "root", "image": "box.png", "order": 0}])
    rig = load_rig(write_rig(tmp_path, doc, {"box.png": img}))
    m = affine_matrix(30.4, 20.7, 21.0, 1.6, 1.3)
    pose = Pose((PartPose("box", 0, m, 1.0),))
    got = composite(pose, load_sources(rig), (64, 48), (0, 0, 0, 255)).astype(np.float64)
    # reference: each canvas pixel centre mapped back into the drawing, bilinear on
    # premultiplied colour with a transparent outside, "over" opaque black
    inv = np.linalg.inv(m)
    ys, xs = np.mgrid[0:48, 0:64]
    pts = np.stack([xs + 0.5, ys + 0.5, np.ones_like(xs)], -1) @ inv.T
    u, v = pts[..., 0] - 0.5, pts[..., 1] - 0.5
    padded = np.zeros((9 + 2, 13 + 2, 4))
    padded[1:-1, 1:-1] = img
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = (u - u0)[..., None], (v - v0)[..., None]

    def tex(yy, xx):
        inside = (yy >= -1) & (yy <= 9) & (xx >= -1) & (xx <= 13)
        return np.where(inside[..., None], padded[np.clip(yy + 1, 0, 10), np.clip(xx + 1, 0, 14)], 0)

    ref = (tex(v0, u0) * (1 - fu) * (1 - fv) + tex(v0, u0 + 1) * fu * (1 - fv)
           + tex(v0 + 1, u0) * (1 - fu) * fv + tex(v0 + 1, u0 + 1) * fu * fv)
    ref[..., 3] = 255  # over opaque black: premultiplied colour stays, alpha becomes 1
    assert np.abs(got - ref).max() <= 1.5


def test_png_encoder_flag_same_pixels_and_bad_value(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    outs = {}
    for enc in ("fpng", "pillow"):
        out = tmp_path / enc
        assert main(["render", str(shot), "--out", str(out), "--quiet", "--format", "png",
                     "--frames", "0-5", "--png-encoder", enc, "--jobs", "1"]) == 0
        outs[enc] = sorted(out.glob("*.png"))
    assert [p.name for p in outs["fpng"]] == [p.name for p in outs["pillow"]]
    for a, b in zip(outs["fpng"], outs["pillow"]):
        assert np.array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b)))
    assert main(["render", str(shot), "--out", str(tmp_path / "bad"), "--png-encoder", "gif"]) == 2
    err = capsys.readouterr().err
    assert "--png-encoder: unknown 'gif'; choose from fpng, pillow" in err and err.count("\n") == 1
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("compression", ["zip", "zips", "none"])
@pytest.mark.parametrize("opaque", [True, False])
def test_own_exr_writer_round_trips_through_openexr_and_openimageio(tmp_path, compression, opaque):
    """io/exr.py's files (odd height: a short last ZIP chunk; random pixels: chunks stored
    uncompressed) decode to exactly the halves of the PNG's values, by both libraries."""
    import OpenEXR
    import OpenImageIO as oiio

    from sakuga_render.io import exr
    from sakuga_render.io.images import exr_attributes

    flat = np.zeros((37, 41, 4), dtype=np.uint8)
    flat[..., 3] = 255 if opaque else 90
    flat[5:30, 7:20, :3] = (200, 30, 60)  # compressible
    for img in (photo(41, 37, seed=8, opaque=opaque), flat):
        want = to_linear_premultiplied(img)
        data = exr.encode_srgb8(img, compression, exr_attributes(7, 24))
        assert data == exr.encode_half(want, compression, exr_attributes(7, 24))
        assert data == encode_exr(want, frame=7, compression=compression)
        path = tmp_path / f"{compression}.exr"
        path.write_bytes(set_exr_frame(data, 8))
        f = OpenEXR.File(str(path))
        assert f.header()["compression"] == getattr(OpenEXR, f"{compression.upper()}_COMPRESSION"
                                                    if compression != "none" else "NO_COMPRESSION")
        assert f.header()["sakuga:frame"] == 8
        assert np.array_equal(f.channels()["RGBA"].pixels.view(np.uint16), want.view(np.uint16))
        inp = oiio.ImageInput.open(str(path))
        got = inp.read_image("half")
        inp.close()
        assert np.array_equal(got.view(np.uint16), want.view(np.uint16))


def test_own_exr_writer_compresses_a_flat_frame_and_stores_noise_plain(tmp_path):
    import OpenEXR

    from sakuga_render.io import exr

    flat = np.full((64, 64, 4), 255, dtype=np.uint8)
    small = exr.encode_srgb8(flat, "zip", {})
    assert len(small) < 64 * 64 * 8 / 20  # four chunks of one colour deflate to little (1.2 KB)
    # random finite halves do not shrink: every chunk stored as plain lines
    bits = np.random.default_rng(9).integers(0, 1 << 16, size=(64, 64, 4), dtype=np.uint16)
    bits[(bits & 0x7C00) == 0x7C00] &= 0xBFFF  # no infinity, no NaN
    noise = bits.view(np.float16)
    plain = exr.encode_half(noise, "zip", {})
    head = exr.header_bytes(64, 64, "zip", {})
    offsets = np.frombuffer(plain, dtype="<u8", count=4, offset=len(head))
    sizes = [int.from_bytes(plain[o + 4:o + 8], "little") for o in offsets]
    assert sizes == [16 * 64 * 8] * 4
    path = tmp_path / "n.exr"
    path.write_bytes(plain)
    assert np.array_equal(OpenEXR.File(str(path)).channels()["RGBA"].pixels.view(np.uint16), bits)
    assert exr.encode_half(noise, "zip", {}) == plain  # deterministic


def _every_value_at_every_alpha() -> np.ndarray:
    """A 256 x 256 straight RGBA image: row = alpha, column = value (R), other channels shifted."""
    a = np.repeat(np.arange(256, dtype=np.uint8), 256)
    v = np.tile(np.arange(256, dtype=np.uint8), 256)
    return np.stack([v, np.roll(v, 7), np.roll(v, 91), a], axis=-1).reshape(256, 256, 4)


def test_the_linear_transfer_is_the_srgb_standard():
    """EXR frames are the PNG decoded with IEC 61966-2-1's sRGB transfer function (the standard's
    formula and constants written out here, not the project's)."""
    from sakuga_render.raster import srgb_to_linear

    v = np.arange(256, dtype=np.float64) / 255.0
    standard = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    assert np.allclose(srgb_to_linear(v.astype(np.float32)), standard, rtol=2e-6, atol=1e-7)
    assert float(standard[128]) == pytest.approx(0.2158605, abs=1e-6)  # mid grey, a known value
    img = np.full((1, 256, 4), 255, dtype=np.uint8)
    img[0, :, 0] = np.arange(256)
    got = to_linear_premultiplied(img)[0, :, 0].astype(np.float64)
    assert np.allclose(got, standard, rtol=1e-3, atol=1e-4)  # half precision


def test_linear_premultiplied_halves_of_every_value_at_every_alpha():
    """The tables (`premultiplied_bits`, a per-value look-up where alpha is 0 or 255) give the
    rule's halves for all 65 536 (value, alpha) pairs: half(linear(v) * (a / 255)) in float32."""
    from sakuga_render.raster import srgb_to_linear

    img = _every_value_at_every_alpha()
    lut = srgb_to_linear(np.arange(256, dtype=np.float32) / 255.0)
    lut[255] = 1.0  # white exactly
    want = np.take(lut, img)
    want[..., 3] = img[..., 3] * np.float32(1 / 255)
    want[..., :3] *= want[..., 3:4]
    got = to_linear_premultiplied(img)
    assert np.array_equal(got.view(np.uint16), want.astype(np.float16).view(np.uint16))


def test_unpremultiply_is_pillows_for_every_colour_at_every_alpha():
    """Premultiplied -> straight: Pillow's RGBa -> RGBA for all 65 536 (colour, alpha) pairs
    (colour above alpha too: clipped to 255)."""
    from PIL import Image

    from sakuga_render.raster import unpremultiply

    img = _every_value_at_every_alpha()
    want = np.asarray(Image.frombuffer("RGBa", (256, 256), img.tobytes(), "raw", "RGBa", 0, 1)
                      .convert("RGBA"))
    got = unpremultiply(img)
    assert np.array_equal(got, want) and got is not img
    assert unpremultiply(img, opaque=True) is img


def test_freed_frame_buffers_are_kept_for_the_next_drawing():
    """glibc (every Linux this runs on in CI) takes the memory policy of `sakuga_render.memory`,
    once per process; a frame source sets it."""
    import sys

    from sakuga_render import memory

    if sys.platform.startswith("linux"):
        import platform

        assert memory.keep_freed_memory() is (platform.libc_ver()[0] == "glibc")
    assert memory.keep_freed_memory() is memory.keep_freed_memory()
    assert memory._done == [memory.keep_freed_memory()]


@pytest.mark.parametrize("low", [0, 1, 254, 255])
def test_only_an_opaque_frame_takes_the_per_value_tables(monkeypatch, low):
    """An opaque frame (every alpha 255) is converted by one per-channel look-up, with no
    per-pixel (value, alpha) work, and its EXR's alpha plane is one byte for the whole frame;
    a frame with one pixel less than opaque (the others opaque) gets the (value, alpha) rule
    there. Both give the rule's halves."""
    import sakuga_render.raster as raster
    from sakuga_render.io import exr

    img = photo(9, 7, seed=2, opaque=True)
    img[3, 4, 3] = low
    lut = raster.srgb_to_linear(np.arange(256, dtype=np.float32) / 255.0)
    lut[255] = 1.0
    want = np.take(lut, img)
    want[..., 3] = img[..., 3] * np.float32(1 / 255)
    want[..., :3] *= want[..., 3:4]
    want_bits = want.astype(np.float16).view(np.uint16)
    if low == 255:
        def refuse(alpha):
            raise AssertionError("an opaque frame needs no per-pixel work")
        monkeypatch.setattr(raster, "partial_pixels", refuse)
    assert np.array_equal(to_linear_premultiplied(img).view(np.uint16), want_bits)
    planes = exr.srgb8_planes(img)
    assert isinstance(planes[0], int) is (low == 255) and isinstance(planes[4], int) is (low == 255)
    assert exr.encode_srgb8(img, "zip", {}) == exr.encode_half(want.astype(np.float16), "zip", {})


def _header_attributes(data: bytes) -> dict[str, tuple[str, bytes]]:
    """The attributes of an EXR header (all of ``data``: the magic number and version, then
    name, type, size, value each, closed by a zero byte), decoded by the OpenEXR file layout
    (written out here)."""
    assert data[:8] == b"\x76\x2f\x31\x01\x02\x00\x00\x00"
    attrs, i = {}, 8
    while data[i] != 0:
        end = data.index(b"\0", i)
        kind_end = data.index(b"\0", end + 1)
        (size,) = struct.unpack_from("<i", data, kind_end + 1)
        attrs[data[i:end].decode()] = (data[end + 1:kind_end].decode(),
                                       data[kind_end + 5:kind_end + 5 + size])
        i = kind_end + 5 + size
    assert i == len(data) - 1
    return attrs


def test_exr_header_fields_are_the_openexr_layouts_byte_for_byte():
    """Each attribute of io/exr.py's header decoded by the OpenEXR file layout, written out
    here: the channel list (name, pixel type HALF = 1, pLinear 0, three reserved zero bytes,
    x and y sampling 1, a closing zero byte), the windows, the line order, the floats."""
    from sakuga_render.io import exr

    attrs = _header_attributes(exr.header_bytes(41, 37, "zips", {"sakuga:frame": 12}))
    channel = b"\x01\x00\x00\x00" + b"\x00" + b"\x00\x00\x00" + b"\x01\x00\x00\x00" * 2
    assert attrs["channels"] == ("chlist", b"".join(c + b"\0" + channel for c in
                                                    (b"A", b"B", b"G", b"R")) + b"\0")
    assert attrs["compression"] == ("compression", b"\x02")
    box = struct.pack("<4i", 0, 0, 40, 36)
    assert attrs["dataWindow"] == ("box2i", box) and attrs["displayWindow"] == ("box2i", box)
    assert attrs["lineOrder"] == ("lineOrder", b"\x00")
    assert attrs["pixelAspectRatio"] == ("float", struct.pack("<f", 1.0))
    assert attrs["screenWindowCenter"] == ("v2f", struct.pack("<2f", 0.0, 0.0))
    assert attrs["screenWindowWidth"] == ("float", struct.pack("<f", 1.0))
    assert attrs["sakuga:frame"] == ("int", struct.pack("<i", 12))
    assert exr.COMPRESSION_ID == {"none": 0, "zips": 2, "zip": 3}  # OpenEXR's Compression enum


@pytest.mark.parametrize("shrink", [0, 1])
def test_a_chunk_that_does_not_get_smaller_is_stored_as_plain_lines(monkeypatch, shrink):
    """A deflated chunk as large as its plain lines is stored plain (a reader tells the two
    apart by the size alone); one byte smaller, it is stored deflated."""
    from sakuga_render.io import exr

    img = photo(5, 3, seed=1, opaque=True)
    plain = np.ascontiguousarray(to_linear_premultiplied(img)).view(np.uint8)  # (3, 5, 8) RGBA
    monkeypatch.setattr(exr, "_deflate", lambda d: b"\xaa" * (len(d) - shrink))
    data = exr.encode_srgb8(img, "zip", {})
    head = exr.header_bytes(5, 3, "zip", {})
    (offset,) = struct.unpack_from("<Q", data, len(head))
    y, size = struct.unpack_from("<ii", data, offset)
    stored = data[offset + 8:offset + 8 + size]
    assert (y, size, offset + 8 + size) == (0, 3 * 5 * 8 - shrink, len(data))
    if shrink:
        assert stored == b"\xaa" * size
    else:  # per line A, B, G, R, each as the line's little-endian halves
        lines = plain.reshape(3, 5, 4, 2)[:, :, ::-1, :].transpose(0, 2, 1, 3)
        assert stored == lines.tobytes()


@pytest.mark.parametrize("compression", ["zip", "zips", "none", "rle", "piz", "dwaa"])
def test_the_exr_writer_writes_every_compression_it_offers(tmp_path, compression):
    """`--exr-compression`'s every value through the renderer's writer: a file OpenEXR reads
    with that compression, the frame number and rate in its header, and the PNG's pixels
    linearised (exactly for the lossless ones); a held drawing's copy differs only in the
    frame number."""
    import OpenEXR

    from sakuga_render.io.images import EXR_COMPRESSIONS
    from sakuga_render.io.writers import WriterOptions, make_writers

    assert compression in EXR_COMPRESSIONS
    (writer,) = make_writers(("exr",), WriterOptions(1, compression, 25, "fpng"))
    img = photo(40, 24, seed=4)
    want = to_linear_premultiplied(img)
    data = writer.encode(img, 7)
    for frame, blob in ((7, data), (11, writer.retarget(data, 11))):
        path = tmp_path / f"{compression}.{frame}.exr"
        path.write_bytes(blob)
        f = OpenEXR.File(str(path))
        name = "NO_COMPRESSION" if compression == "none" else f"{compression.upper()}_COMPRESSION"
        assert f.header()["compression"] == getattr(OpenEXR, name)
        assert f.header()["sakuga:frame"] == frame and f.header()["FramesPerSecond"] == 25
        got = f.channels()["RGBA"].pixels
        if compression == "dwaa":  # lossy: close
            assert np.abs(got.astype(np.float32) - want.astype(np.float32)).max() < 0.05
        else:
            assert np.array_equal(got.view(np.uint16), want.view(np.uint16))
    assert len(writer.retarget(data, 11)) == len(data) and writer.retarget(data, 7) == data


def test_the_exr_writer_writes_the_same_bytes_in_every_process(tmp_path, sample_shot):
    """The same frames give the same EXR bytes in any process (a render's workers, a resumed
    render): 16 fresh processes encode three full-size frames of the sample. ISA-L's levels 1
    and 2 failed this in about one process of ten (other matches, the same pixels)."""
    import hashlib
    import subprocess
    import sys

    from sakuga_render.io import exr
    from sakuga_render.render import render_frame

    shot = sample_shot("wave")
    frames = np.stack([render_frame(shot.rig, shot.plan, f) for f in (0, 22, 40)])
    np.save(tmp_path / "frames.npy", frames)
    here = hashlib.sha256(b"".join(exr.encode_srgb8(f, "zip", {}) for f in frames)).hexdigest()
    code = ("import hashlib, sys, numpy as np; from sakuga_render.io import exr; "
            "f = np.load(sys.argv[1]); print(hashlib.sha256(b''.join("
            "exr.encode_srgb8(x, 'zip', {}) for x in f)).hexdigest())")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "frames.npy")],
                              stdout=subprocess.PIPE, text=True) for _ in range(16)]
    digests = [p.communicate()[0].strip() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert set(digests) == {here}


# --- the writers' checks and the EXR header's typed attributes, value by value


@pytest.mark.parametrize("level", range(-2, 12))
def test_png_level_is_0_to_9_and_reaches_the_encoder(level):
    """`--png-level` 0..9 configures a PNG writer that encodes at that zlib level; any other
    level is refused with the flag's one line."""
    from sakuga_render.errors import OutputError
    from sakuga_render.io.writers import PngWriter, WriterOptions

    opts = WriterOptions(level, "zip", 24, "pillow")
    if not 0 <= level <= 9:
        with pytest.raises(OutputError) as err:
            PngWriter.configure(opts)
        assert str(err.value) == f"--png-level {level}: expected 0 (fastest) to 9 (smallest)"
        return
    writer = PngWriter.configure(opts)
    assert (writer.level, writer.encoder, writer.name, writer.suffix) == (level, "pillow", "png", "png")
    img = photo(12, 8, seed=level + 3)
    data = writer.encode(img, 5)
    assert data == encode_png(img, level, "pillow")
    assert writer.retarget(data, 9) is data  # a PNG copy is the same bytes
    flat = np.zeros((32, 32, 4), dtype=np.uint8)  # the level reaches zlib: stored vs deflated
    assert (len(writer.encode(flat, 5)) > flat.size) is (level == 0)


def test_every_writer_flag_error_is_its_one_line():
    """Each refused writer flag names the flag, the value and the choices (the texts users read)."""
    from sakuga_render.errors import OutputError
    from sakuga_render.io.writers import WriterOptions, make_writers

    cases = [
        (("png",), WriterOptions(1, "zip", 24, "gif"),
         "--png-encoder: unknown 'gif'; choose from fpng, pillow"),
        (("exr",), WriterOptions(1, "b44", 24, "fpng"),
         "--exr-compression: unknown 'b44'; choose from zip, none, rle, zips, piz, dwaa"),
        (("png", "tiff"), WriterOptions(1, "zip", 24, "fpng"),
         "--format: unknown format 'tiff'; choose from png, exr"),
    ]
    for names, opts, message in cases:
        with pytest.raises(OutputError) as err:
            make_writers(names, opts)
        assert str(err.value) == message
    # the exr writer does not read the PNG flags, nor the PNG writer the EXR ones
    png, exr_writer = make_writers(("png", "exr"), WriterOptions(9, "zips", 30, "fpng"))
    assert (png.name, png.suffix, png.level, png.encoder) == ("png", "png", 9, "fpng")
    assert (exr_writer.name, exr_writer.suffix, exr_writer.compression, exr_writer.fps) == \
        ("exr", "exr", "zips", 30)
    (only,) = make_writers(("exr",), WriterOptions(12, "piz", 24, "gif"))
    assert only.compression == "piz"
    assert make_writers((), WriterOptions(12, "b44", 24, "gif")) == ()


def test_writers_and_their_options_are_frozen():
    """A configured writer is shared by the render's frames: it cannot be changed under them."""
    import dataclasses

    from sakuga_render.io.writers import ExrWriter, PngWriter, WriterOptions

    for obj, field in ((PngWriter(1, "fpng"), "level"), (ExrWriter("zip", 24), "fps"),
                       (WriterOptions(1, "zip", 24, "fpng"), "png_level")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, 3)


def test_exr_header_extra_attributes_are_typed_by_their_value():
    """An int is an ``int``, a str a ``string``, a Fraction a ``rational`` (int32 numerator,
    uint32 denominator), 8 floats ``chromaticities``; attributes sorted by name; a bool or any
    other value is refused, naming it."""
    from fractions import Fraction

    from sakuga_render.io import exr

    chroma = (0.64, 0.33, 0.3, 0.6, 0.15, 0.06, 0.3127, 0.329)
    data = exr.header_bytes(3, 2, "none", {"zz": -7, "note": "héllo", "rate": Fraction(-30000, 1001),
                                          "chromaticities": chroma})
    attrs = _header_attributes(data)
    assert list(attrs) == sorted(attrs) and len(data) == data.index(b"zz\0") + 3 + 4 + 4 + 4 + 1
    assert attrs["zz"] == ("int", struct.pack("<i", -7))
    assert attrs["note"] == ("string", "héllo".encode())
    assert attrs["rate"] == ("rational", struct.pack("<iI", -30000, 1001))
    assert attrs["chromaticities"] == ("chromaticities", struct.pack("<8f", *chroma))
    assert attrs["compression"] == ("compression", b"\x00")
    assert attrs["dataWindow"] == ("box2i", struct.pack("<4i", 0, 0, 2, 1))
    for bad in (True, 1.5, None, [1]):
        with pytest.raises(TypeError) as err:
            exr.header_bytes(3, 2, "zip", {"x": bad})
        assert str(err.value) == f"EXR attribute x: unsupported value {bad!r}"


@pytest.mark.parametrize("compression", ["zip", "zips", "none"])
@pytest.mark.parametrize("height", [1, 2, 15, 16, 17, 32, 33])
@pytest.mark.parametrize("opaque", [False, True])
def test_own_exr_chunks_are_laid_out_as_the_file_layout_says(compression, height, opaque):
    """Parsed here from the bytes: the offset table points at each chunk in turn, each chunk
    starts with its first line's y and its data's size, the last ends the file; the chunks,
    inflated and un-predicted where they are compressed, hold each line's A, B, G, R halves."""
    import zlib

    from sakuga_render.io import exr

    width = 64
    img = photo(width, height, seed=height, opaque=opaque)
    img[: (height + 1) // 2] = (40, 40, 40, 255)  # flat lines: deflated; noise: stored plain
    half = to_linear_premultiplied(img)
    data = exr.encode_srgb8(img, compression, {})
    head = exr.header_bytes(width, height, compression, {})
    assert data.startswith(head)
    lines = {"zip": 16, "zips": 1, "none": 1}[compression]
    n = -(-height // lines)
    offsets = struct.unpack_from(f"<{n}Q", data, len(head))
    at = len(head) + 8 * n
    plain = np.ascontiguousarray(half).view(np.uint8).reshape(height, width, 4, 2)
    deflated = 0
    for i, offset in enumerate(offsets):
        assert offset == at
        y, size = struct.unpack_from("<ii", data, offset)
        rows = min(lines, height - i * lines)
        assert y == i * lines
        stored = data[offset + 8:offset + 8 + size]
        want = plain[y:y + rows, :, ::-1, :].transpose(0, 2, 1, 3).tobytes()  # A, B, G, R
        if compression == "none" or size == len(want):
            assert stored == want
        else:
            from isal import isal_zlib

            # ISA-L's level 0, the deterministic one (levels 1 and 2 are not: see ZIP_LEVEL)
            assert isal_zlib.compress(zlib.decompress(stored), 0) == stored
            pred = np.frombuffer(zlib.decompress(stored), dtype=np.uint8)  # undo the predictor
            raw = (pred[0] + np.cumsum(np.r_[0, pred[1:].astype(np.int64) - 128])) % 256
            half_bytes = raw.astype(np.uint8)
            mid = len(half_bytes) // 2
            unshuffled = np.empty_like(half_bytes)
            unshuffled[0::2], unshuffled[1::2] = half_bytes[:mid], half_bytes[mid:]
            assert unshuffled.tobytes() == want
            deflated += 1
        at = offset + 8 + size
    assert at == len(data)
    assert (deflated > 0) is (compression != "none")
