"""Side-by-side preview movie (smooth | sakuga) at 24 fps: H.264 MP4, or a streamed APNG / GIF.

The movie is what a reviewer plays to judge timing: the original smooth
motion on the left, the sakuga version on the right, in step, optionally with
a burn-in (frame number, body drawing number, exposure, and a red dot on
every frame where a new sakuga drawing starts).

* **MP4**: H.264 (libx264), yuv420p, even width and height, 24 fps, written
  through imageio with the ffmpeg executable that the imageio-ffmpeg wheel
  ships; every player opens it. When the shot's mouth follows a dialogue WAV
  (``sakuga.mouth.audio`` / ``--audio``) the sound is muxed in as AAC, cut
  or padded with silence to exactly the video's length.
* **APNG** (``png``) and **GIF**: written frame by frame by this module (the
  fallback when no ffmpeg is available). APNG frames last exactly 1/24 s
  (delay 1/24); GIF delays alternate 4 and 5 centiseconds so they add up to
  24 fps. A held frame is stored as a tiny no-change patch, so it costs a few
  bytes and the file still has one frame per output frame.

Frames are rendered and written one at a time (and a held drawing is not
composited again): memory does not grow with the shot's length.
"""

from __future__ import annotations

import io
import struct
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..errors import OutputError, SakugaError
from ..io.atomic import atomic_path
from ..plan import Plan
from ..frames import FrameSource
from ..interfaces import RenderableRig
from ..raster import Sources
from ..timebase import FPS

__all__ = [
    "MOVIE_FORMATS",
    "FPS",
    "FrameRenderer",
    "opaque_background",
    "label_font",
    "panel_size",
    "movie_size",
    "movie_format",
    "ffmpeg_exe",
    "hold_position",
    "compose_frame",
    "MovieResult",
    "write_movie",
    "ApngWriter",
    "GifWriter",
]

#: ``--format`` choices and the file suffix each writes.
MOVIE_FORMATS = {"mp4": ".mp4", "gif": ".gif", "png": ".png"}

#: Colours of the review outputs (the paper marks keys red).
KEY_RED = (214, 39, 40)
INBETWEEN_BLUE = (31, 119, 180)
HELD_GREY = (128, 128, 128)
EXPOSURE_COLOURS = {"key": KEY_RED, "inbetween": INBETWEEN_BLUE, "held": HELD_GREY}
#: What a transparent canvas is shown over (MP4 and GIF have no alpha).
NEUTRAL_MATTE = (200, 200, 200)

#: H.264 settings: visually lossless for flat cel colours, fast start for web players.
X264_PARAMS = ["-crf", "18", "-preset", "medium", "-tune", "animation", "-movflags", "+faststart"]
#: Colour: the RGB frames are converted with the BT.709 matrix to limited ("tv") range, and the
#: stream says so (matrix, primaries, transfer, range), so players do not guess BT.601.
BT709_PARAMS = ["-vf", "scale=out_color_matrix=bt709:out_range=tv,format=yuv420p,"
                "setparams=colorspace=bt709:color_primaries=bt709:color_trc=bt709:range=tv",
                "-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709",
                "-color_range", "tv"]


# ---------------------------------------------------------------------------
# frames


def opaque_background(rgba: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
    """The rig background made opaque: a transparent canvas is shown over a neutral grey.

    >>> opaque_background((10, 20, 30, 255))
    (10, 20, 30, 255)
    >>> opaque_background((0, 0, 0, 0))
    (200, 200, 200, 255)
    """
    r, g, b, a = rgba
    t = a / 255.0
    mix = [round(c * t + m * (1.0 - t)) for c, m in zip((r, g, b), NEUTRAL_MATTE)]
    return (mix[0], mix[1], mix[2], 255)


class FrameRenderer(FrameSource):
    """A `sakuga_render.frames.FrameSource` on an opaque background, as the review outputs show frames.

    The background defaults to the rig's canvas colour made opaque
    (:func:`opaque_background`), so a frame's RGB is all there is to it.
    """

    def __init__(self, rig: RenderableRig, plan: Plan, size: tuple[int, int], *,
                 box: tuple[int, int, int, int] | None = None, sources: Sources | None = None,
                 background: tuple[int, int, int, int] | None = None):
        super().__init__(rig, plan, size, box=box, sources=sources,
                         background=background if background is not None
                         else opaque_background(rig.canvas.background))


def label_font(size_px: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled scalable font at ``size_px`` (no system fonts needed)."""
    return ImageFont.load_default(size=max(6, int(size_px)))


def _even(v: float) -> int:
    return max(2, 2 * int(round(v / 2.0)))


def panel_size(rig: RenderableRig, scale: float) -> tuple[int, int]:
    """One panel's ``(width, height)``: the canvas times ``scale``, rounded to even numbers.

    ``scale`` 0.5 of a 1920x1080 canvas is 960x540.
    """
    if not (0.0 < scale <= 1.0):
        raise OutputError(f"--scale {scale:g}: expected a factor in (0, 1], e.g. 0.5 for "
                          "960x540 per side")
    return _even(rig.canvas.width * scale), _even(rig.canvas.height * scale)


def movie_size(rig: RenderableRig, scale: float) -> tuple[int, int]:
    """The whole movie frame: two panels side by side (both numbers even)."""
    w, h = panel_size(rig, scale)
    return 2 * w, h


def movie_format(path: Path, fmt: str | None) -> str:
    """The movie format of ``path``: ``fmt`` if given (it must agree with the suffix), else
    the suffix (``.mp4``, ``.gif``, ``.png`` / ``.apng``)."""
    suffix = path.suffix.lower()
    by_suffix = {".mp4": "mp4", ".gif": "gif", ".png": "png", ".apng": "png"}
    if fmt is not None:
        if fmt not in MOVIE_FORMATS:
            raise OutputError(f"--format '{fmt}': choose from {', '.join(MOVIE_FORMATS)}")
        if suffix in by_suffix and by_suffix[suffix] != fmt:
            raise OutputError(f"--format {fmt} does not match the file name; name it "
                              f"{path.stem}{MOVIE_FORMATS[fmt]}", file=path)
        if suffix not in by_suffix:
            raise OutputError(f"unknown movie suffix '{suffix}'; name it "
                              f"{path.stem}{MOVIE_FORMATS[fmt]}", file=path)
        return fmt
    if suffix not in by_suffix:
        raise OutputError(f"unknown movie suffix '{suffix or '(none)'}'; use .mp4, .gif or .png "
                          "(animated PNG)", file=path)
    return by_suffix[suffix]


def ffmpeg_exe() -> str | None:
    """The ffmpeg executable of the imageio-ffmpeg wheel, or None when there is none."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception:  # RuntimeError when the binary is missing; anything else: no encoder
        return None


# ---------------------------------------------------------------------------
# burn-in


def _text_box(draw: ImageDraw.ImageDraw, xy: tuple[int, int], text: str, font,
              fill=(255, 255, 255), box=(24, 24, 32), anchor: str = "la") -> tuple[int, ...]:
    """Draw ``text`` on a dark box; return the box (x0, y0, x1, y1)."""
    l, t, r, b = draw.textbbox(xy, text, font=font, anchor=anchor)
    pad = max(2, font.size // 5) if hasattr(font, "size") else 2
    rect = (int(l - pad), int(t - pad), int(r + pad), int(b + pad))
    draw.rectangle(rect, fill=box)
    draw.text(xy, text, font=font, fill=fill, anchor=anchor)
    return rect


def timecode(frame: int, fps: int = FPS) -> str:
    """SMPTE-style timecode ``HH:MM:SS:FF`` of a 0-based frame (non-drop, ``fps`` a second).

    >>> timecode(0), timecode(23), timecode(24), timecode(24 * 3661 + 5)
    ('00:00:00:00', '00:00:00:23', '00:00:01:00', '01:01:01:05')
    """
    s, f = divmod(int(frame), fps)
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}:{f:02d}"


def hold_position(plan: Plan, frame: int) -> tuple[int, int]:
    """``(position, length)`` of ``frame`` in its body drawing's hold, 1-based.

    On 3s the three frames of an inbetween are (1, 3), (2, 3), (3, 3).
    """
    starts = plan.time_map.starts
    a = frame
    while a > 0 and not starts[a]:
        a -= 1
    b = frame + 1
    while b < plan.n_frames and not starts[b]:
        b += 1
    return frame - a + 1, b - a


def compose_frame(smooth: np.ndarray, sakuga: np.ndarray, frame: int, plan: Plan, *,
                  burn_in: bool = True) -> np.ndarray:
    """Put two RGB panels side by side and draw the labels and (optionally) the burn-in.

    Labels "smooth" and "sakuga" are always drawn (top left of each panel).
    Burn-in: ``frame N  HH:MM:SS:FF`` (its `timecode`) on both panels; on the sakuga panel the body drawing
    number and its exposure (key in red, inbetween, held), and a red dot at the
    top right on frames where a new drawing starts.
    """
    h, w = smooth.shape[:2]
    canvas = np.concatenate([smooth, sakuga], axis=1)
    im = Image.fromarray(canvas, "RGB")
    draw = ImageDraw.Draw(im)
    fs = max(9, round(h / 24))
    font = label_font(fs)
    small = label_font(max(8, round(fs * 0.85)))
    m = max(3, fs // 2)
    # separator between the panels (inside the right panel, so sizes stay even)
    draw.rectangle((w, 0, w + max(1, h // 270) - 1, h - 1), fill=(40, 40, 48))
    _text_box(draw, (m, m), "smooth", font)
    _text_box(draw, (w + m, m), "sakuga", font)
    if burn_in:
        tm = plan.time_map
        exposure = plan.exposure(frame)
        stamp = f"frame {frame}  {timecode(frame)}"
        _text_box(draw, (m, h - m), stamp, small, anchor="ld")
        _text_box(draw, (w + m, h - m), stamp, small, anchor="ld")
        colour = {"key": (255, 120, 110), "inbetween": (140, 200, 255),
                  "held": (200, 200, 200)}[exposure]
        pos, length = hold_position(plan, frame)
        _text_box(draw, (2 * w - m, h - m), f"drawing {int(tm.drawing[frame])} ({pos}/{length})"
                  f"  {exposure.upper()}", small, fill=colour, anchor="rd")
        if plan.layers:  # the named layers' drawings, above the body's
            text = "  ".join(f"{lp.name} {int(lp.time_map.drawing[frame])}" for lp in plan.layers)
            _text_box(draw, (2 * w - m, h - m - round(1.6 * max(8, round(fs * 0.85)))), text, small,
                      fill=(200, 200, 200), anchor="rd")
        if tm.starts[frame]:
            r = max(3, fs // 2)
            cx, cy = 2 * w - m - r, m + r
            draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=KEY_RED if tm.is_key[frame]
                         else (235, 70, 60), outline=(255, 255, 255), width=max(1, r // 4))
    return np.asarray(im)


# ---------------------------------------------------------------------------
# streamed APNG / GIF writers


_PNG_SIG = b"\x89PNG\r\n\x1a\n"


def _png_chunks(data: bytes):
    pos = len(_PNG_SIG)
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        yield kind, data[pos + 8:pos + 8 + length]
        pos += 12 + length


class ApngWriter:
    """Write an animated PNG (8-bit RGB) frame by frame to an open binary file.

    ``n_frames`` must be known up front (the ``acTL`` chunk counts them).
    Every frame lasts ``1/fps`` s exactly. A frame equal to the previous one is
    stored as a 1x1 patch of the same pixel.
    """

    def __init__(self, fh, size: tuple[int, int], n_frames: int, fps: int = FPS,
                 compress_level: int = 3):
        self.fh, self.size, self.n_frames, self.fps = fh, size, n_frames, fps
        self.level = compress_level
        self.seq = 0
        self.count = 0
        self._prev: np.ndarray | None = None
        w, h = size
        fh.write(_PNG_SIG)
        self._chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
        self._chunk(b"acTL", struct.pack(">II", n_frames, 0))

    def _chunk(self, kind: bytes, data: bytes) -> None:
        self.fh.write(struct.pack(">I", len(data)) + kind + data
                      + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    def append(self, rgb: np.ndarray) -> None:
        h, w = rgb.shape[:2]
        if (w, h) != tuple(self.size):
            raise ValueError(f"frame size {w}x{h} differs from the movie's {self.size}")
        if self.count >= self.n_frames:
            raise ValueError("more frames than announced")
        region = rgb
        if self._prev is not None and np.array_equal(rgb, self._prev):
            region = rgb[:1, :1]
        else:
            self._prev = np.array(rgb, copy=True)
        rh, rw = region.shape[:2]
        self._chunk(b"fcTL", struct.pack(">IIIIIHHBB", self.seq, rw, rh, 0, 0, 1, self.fps, 0, 0))
        self.seq += 1
        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(region), "RGB").save(
            buf, format="PNG", compress_level=self.level)
        for kind, data in _png_chunks(buf.getvalue()):
            if kind != b"IDAT":
                continue
            if self.count == 0:
                self._chunk(b"IDAT", data)
            else:
                self._chunk(b"fdAT", struct.pack(">I", self.seq) + data)
                self.seq += 1
        self.count += 1

    def close(self) -> None:
        if self.count != self.n_frames:
            raise ValueError(f"wrote {self.count} frames, announced {self.n_frames}")
        self._chunk(b"IEND", b"")


def _gif_image_block(im: Image.Image) -> tuple[bytes, bytes, int]:
    """Encode a palette image with Pillow; return (colour table, LZW data, table size bits).

    The image is written without interlacing, so its rows are in order.
    """
    buf = io.BytesIO()
    im.save(buf, format="GIF", optimize=False, interlace=False)
    data = buf.getvalue()
    packed = data[10]
    pos = 13
    table, bits = b"", 0
    if packed & 0x80:
        bits = packed & 7
        n = 3 * (2 << bits)
        table = data[pos:pos + n]
        pos += n
    while True:
        sep = data[pos]
        if sep == 0x21:  # extension: skip its sub-blocks
            pos += 2
            while data[pos]:
                pos += data[pos] + 1
            pos += 1
        elif sep == 0x2C:
            ipacked = data[pos + 9]
            if ipacked & 0x40:
                raise ValueError("Pillow wrote an interlaced GIF frame")
            pos += 10
            if ipacked & 0x80:
                bits = ipacked & 7
                n = 3 * (2 << bits)
                table = data[pos:pos + n]
                pos += n
            start = pos
            pos += 1  # LZW minimum code size
            while data[pos]:
                pos += data[pos] + 1
            pos += 1
            return table, data[start:pos], bits
        else:
            raise ValueError("unexpected GIF block from Pillow")


class GifWriter:
    """Write an animated GIF frame by frame to an open binary file.

    Each frame gets its own 256-colour palette (median cut); delays alternate
    4 and 5 centiseconds so frame ``i`` starts at ``round(100 i / 24)`` cs. A
    frame equal to the previous one is a 1x1 transparent patch.
    """

    def __init__(self, fh, size: tuple[int, int], fps: int = FPS):
        self.fh, self.size, self.fps = fh, size, fps
        self.count = 0
        self._prev: np.ndarray | None = None
        w, h = size
        fh.write(b"GIF89a" + struct.pack("<HHBBB", w, h, 0, 0, 0))
        fh.write(b"\x21\xFF\x0BNETSCAPE2.0\x03\x01\x00\x00\x00")  # loop forever
        blank = Image.new("P", (1, 1), 0)
        blank.putpalette([0, 0, 0, 255, 255, 255])
        self._blank = _gif_image_block(blank)

    def _delay_cs(self, i: int) -> int:
        return round(100 * (i + 1) / self.fps) - round(100 * i / self.fps)

    def append(self, rgb: np.ndarray) -> None:
        h, w = rgb.shape[:2]
        if (w, h) != tuple(self.size):
            raise ValueError(f"frame size {w}x{h} differs from the movie's {self.size}")
        held = self._prev is not None and np.array_equal(rgb, self._prev)
        if held:
            table, lzw, bits = self._blank
            rw = rh = 1
            gce_flags, transparent = 0x04 | 0x01, 0  # do not dispose; index 0 transparent
        else:
            self._prev = np.array(rgb, copy=True)
            im = Image.fromarray(np.ascontiguousarray(rgb), "RGB").quantize(
                colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
            table, lzw, bits = _gif_image_block(im)
            rw, rh = w, h
            gce_flags, transparent = 0x04, 0
        delay = self._delay_cs(self.count)
        self.fh.write(b"\x21\xF9\x04" + struct.pack("<BHB", gce_flags, delay, transparent) + b"\0")
        self.fh.write(b"\x2C" + struct.pack("<HHHHB", 0, 0, rw, rh, 0x80 | bits) + table + lzw)
        self.count += 1

    def close(self) -> None:
        self.fh.write(b"\x3B")


# ---------------------------------------------------------------------------
# the movie


@dataclass(frozen=True)
class MovieResult:
    """What `write_movie` wrote: file, format, frame count, frame size, and a note (fallback)."""

    path: Path
    format: str
    frames: int
    size: tuple[int, int]
    note: str | None = None
    audio: Path | None = None  # the dialogue muxed in (MP4 only)

    def line(self) -> str:
        what = {"mp4": "H.264 MP4", "png": "animated PNG", "gif": "GIF"}[self.format]
        sound = f", with the audio of {self.audio.name} (AAC)" if self.audio else ""
        text = (f"wrote {self.path} ({what}, {self.frames} frames at {FPS} fps, "
                f"{self.size[0]}x{self.size[1]}: smooth | sakuga{sound})")
        return text + (f"; {self.note}" if self.note else "")


#: Sample rates the AAC encoder takes as they are; others are resampled to 48 kHz.
AAC_RATES = (8000, 11025, 12000, 16000, 22050, 24000, 32000, 44100, 48000, 64000, 88200, 96000)


def _mp4_writer(tmp: Path, audio: tuple[Path, int] | None = None):
    """The imageio H.264 writer; ``audio`` (a WAV and its rate) is muxed in as AAC."""
    import imageio.v2 as iio

    params = list(X264_PARAMS) + BT709_PARAMS
    extra = {}
    if audio is not None:
        wav_path, rate = audio
        params += ["-b:a", "128k"] + ([] if rate in AAC_RATES else ["-ar", "48000"])
        extra = {"audio_path": str(wav_path), "audio_codec": "aac"}
    return iio.get_writer(str(tmp), format="FFMPEG", mode="I", fps=FPS, codec="libx264",
                          pixelformat="yuv420p", macro_block_size=2, quality=None,
                          ffmpeg_log_level="error", output_params=params, **extra)


def dialogue_wav(plan: Plan):
    """The WAV the plan's mouth follows (read again for a smooth plan), or None."""
    if plan.mouth.audio is not None:
        return plan.mouth.audio.wav
    if plan.settings.mouth.audio is not None:
        from ..audio import read_wav

        return read_wav(plan.settings.mouth.audio)
    return None


def write_movie(rig: RenderableRig, plan: Plan, smooth_plan: Plan, path: str | Path, *,
                scale: float = 0.5, burn_in: bool = True, fmt: str | None = None,
                progress=None) -> MovieResult:
    """Write the side-by-side preview of ``smooth_plan`` (left) and ``plan`` (right).

    Parameters
    ----------
    rig : Rig
    plan, smooth_plan : Plan
        The sakuga plan and the smooth plan of the same shot (same frame count).
    path : path
        The movie file. Its suffix picks the format unless ``fmt`` is given.
    scale : float
        Panel size as a fraction of the canvas, in (0, 1]; 0.5 gives 960x540 per
        side for a 1920x1080 rig (sizes are rounded to even numbers).
    burn_in : bool
        Draw frame number, drawing number, exposure and the new-drawing mark.
    fmt : {'mp4', 'gif', 'png'}, optional
        ``png`` is an animated PNG. When ``mp4`` is asked for and no ffmpeg is
        available, an animated PNG is written next to it instead (same name,
        ``.png``) and the result's ``note`` says so.
    progress : callable, optional
        Called with 1 per finished frame.

    Returns
    -------
    MovieResult
    """
    path = Path(path)
    fmt = movie_format(path, fmt)
    if smooth_plan.n_frames != plan.n_frames:
        raise OutputError(f"the smooth plan has {smooth_plan.n_frames} frames, the sakuga plan "
                          f"{plan.n_frames}; build both from the same shot", file=path)
    size = panel_size(rig, scale)
    note = None
    wav = dialogue_wav(plan)  # a broken WAV stops here, before anything is written
    if fmt == "mp4" and ffmpeg_exe() is None:
        path = path.with_suffix(".png")
        fmt = "png"
        note = ("no ffmpeg found (the movie extra brings one: pip install "
                "'sakuga_render[movie]'); wrote an animated PNG instead")
    if wav is not None and fmt != "mp4":
        note = ((note + "; ") if note else "") + (
            f"{'an animated PNG' if fmt == 'png' else 'a GIF'} has no sound: the audio of "
            f"{wav.path.name} is not in it (write an .mp4 to hear it)")
    if not path.parent.is_dir():
        raise OutputError(f"folder '{path.parent}' does not exist; create it or choose another "
                          "--out", file=path)
    left = FrameRenderer(rig, smooth_plan, size)
    right = FrameRenderer(rig, plan, size, sources=left.sources)
    n = plan.n_frames
    out_size = (2 * size[0], size[1])

    def frames():
        for i in range(n):
            yield i, compose_frame(left.rgb(i), right.rgb(i), i, plan, burn_in=burn_in)

    with atomic_path(path) as tmp, tempfile.TemporaryDirectory(prefix="sakuga-audio-") as td:
        sound = None
        if fmt == "mp4" and wav is not None:
            from ..audio import shot_samples, write_pcm16

            sound = (Path(td) / "dialogue.wav", wav.rate)
            write_pcm16(sound[0], shot_samples(wav, n), wav.rate)
        if fmt == "mp4":
            try:
                writer = _mp4_writer(tmp, sound)
            except Exception as exc:  # noqa: BLE001 - any backend failure is one message
                raise OutputError(f"cannot start the H.264 encoder ({type(exc).__name__}: "
                                  f"{str(exc)[:120]}); try --format png", file=path) from None
            try:
                for _, img in frames():
                    writer.append_data(img)
                    if progress is not None:
                        progress(1)
            except BaseException as exc:
                try:
                    writer.close()
                except Exception:  # noqa: BLE001 - the first error is the one to report
                    pass
                if isinstance(exc, Exception) and not isinstance(exc, SakugaError):
                    raise OutputError(f"ffmpeg failed while encoding ({type(exc).__name__}: "
                                      f"{str(exc)[:120]}); try --format png", file=path) from None
                raise
            try:
                writer.close()
            except Exception as exc:  # noqa: BLE001
                raise OutputError(f"ffmpeg failed to finish the movie ({type(exc).__name__}: "
                                  f"{str(exc)[:120]}); try --format png", file=path) from None
        else:
            with open(tmp, "wb") as fh:
                w = ApngWriter(fh, out_size, n) if fmt == "png" else GifWriter(fh, out_size)
                for _, img in frames():
                    w.append(img)
                    if progress is not None:
                        progress(1)
                w.close()
    return MovieResult(path, fmt, n, out_size, note,
                       wav.path if wav is not None and fmt == "mp4" else None)
