"""The frame source: one plan's frames as poses and pixels, each distinct drawing composited once.

`FrameSource` is what every output that shows frames uses (the image
sequences, the preview movie, the contact sheet, the review page): it poses
a frame from the plan's values and shapes, groups consecutive frames with
equal poses into *runs* (a held drawing), and composites a run once.

A plan with a camera (camera channels, or a background painting) is shown
through it (`sakuga_render.camera`): the character is composited once per
distinct character pose into a *character layer* larger than the frame (it
covers what the camera sees over the whole shot, so the layer does not
depend on the frames asked for), then every frame maps the backgrounds and
that layer through the camera with one affine resample each. A run is then
consecutive frames with an equal character pose *and* an equal camera; a
held drawing under a moving camera is the same layer resampled.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .errors import SettingsError
from .interfaces import RenderableRig
from .limits import MAX_CAMERA_LAYER_PIXELS
from .memory import keep_freed_memory
from .plan import Plan
from .camera import camera_values, view_matrix
from .pose import Pose
from .raster import (Source, Sources, _decode, composite, composite_premultiplied, over,
                     placed_box, premultiplied_background, prepare_source, unpremultiply,
                     warp_layer, whole_pixel_move)
from .transform import scale as scale_matrix
from .transform import translate

__all__ = ["FrameSource", "CameraPose", "output_size"]


def _affine6(m: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(m[:2], dtype=np.float64).ravel())


@dataclass(frozen=True)
class CameraPose(Pose):
    """A frame seen through the camera: the character's parts (in character-layer pixels),
    the layer -> frame affine, and each background painting's painting -> frame affine.

    Two frames render the same image exactly when their `fingerprint` is equal;
    `character_fingerprint` is equal when the character layer is.
    """

    view: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    backdrops: tuple[tuple[float, ...], ...] = ()

    def character_fingerprint(self) -> bytes:
        return Pose.fingerprint(self)

    def fingerprint(self) -> bytes:
        extra = np.array([self.view, *self.backdrops], dtype=np.float64).tobytes()
        return Pose.fingerprint(self) + b"\0camera\0" + extra


def output_size(rig: RenderableRig, proxy_scale: float) -> tuple[int, int]:
    """Frame size in pixels at a proxy scale."""
    w, h = rig.canvas.width, rig.canvas.height
    return max(1, round(w * proxy_scale)), max(1, round(h * proxy_scale))


class FrameSource:
    """The frames of one plan at one size.

    Parameters
    ----------
    rig, plan
        The rig and the plan whose frames to show.
    size : (int, int)
        Output ``(width, height)`` in pixels (the canvas, or ``box``, is scaled to it).
    box : (x0, y0, x1, y1), optional
        The region of the canvas to show, in canvas pixels (default: all of it).
    sources : dict, optional
        Prepared part images (`RenderableRig.load_sources`) to share between
        sources of the same rig and size; loaded on first use otherwise.
    background : RGBA tuple, optional
        Default: the rig's canvas background.

    A frame whose pose equals the previous frame's (a held drawing) is not
    composited again. The arrays returned are read-only; copy before editing.
    """

    def __init__(self, rig: RenderableRig, plan: Plan, size: tuple[int, int], *,
                 box: tuple[int, int, int, int] | None = None, sources: Sources | None = None,
                 background: tuple[int, int, int, int] | None = None):
        keep_freed_memory()  # every drawing's large arrays reuse the last one's (memory.py)
        self.rig = rig
        self.plan = plan
        self.size = (int(size[0]), int(size[1]))
        x0, y0, x1, y1 = box if box is not None else (0, 0, rig.canvas.width, rig.canvas.height)
        sx, sy = self.size[0] / (x1 - x0), self.size[1] / (y1 - y0)
        self.root = scale_matrix(sx, sy) @ translate(-x0, -y0)
        #: the factor part images are prepared at (never above 1: no upscaled copies)
        self.proxy_scale = min(1.0, sx, sy)
        self._sources = sources
        self.background = background if background is not None else rig.canvas.background
        self._last: tuple[bytes, np.ndarray] | None = None  # the last image shown, by pose
        self._last_frame: int | None = None  # the frame `rgba` showed it for last
        self._character: tuple[bytes, np.ndarray] | None = None
        self._paintings: list[Source] | None = None
        self.camera = plan.has_camera
        if self.camera:
            self._setup_camera()

    def _setup_camera(self) -> None:
        """The character layer's grid: what the camera sees over the whole shot, in output px."""
        canvas = (self.rig.canvas.width, self.rig.canvas.height)
        root_inv = np.linalg.inv(self.root)
        w, h = self.size
        corners = np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1]], dtype=np.float64)
        lo, hi = np.array([0.0, 0.0]), np.array([float(w), float(h)])
        self._views = []
        for i in range(self.plan.n_frames):
            cam = camera_values(self.plan.values_at(i))
            self._views.append(cam)
            seen = corners @ (self.root @ np.linalg.inv(view_matrix(cam, canvas)) @ root_inv).T
            lo = np.minimum(lo, seen[:, :2].min(axis=0))
            hi = np.maximum(hi, seen[:, :2].max(axis=0))
        # a shout's shake moves the character: the grid reaches that far past the camera's view
        reach = max((max(abs(dx), abs(dy)) for dx, dy in self.plan.mouth.shake), default=0)
        margin = 1 + math.ceil(reach * max(self.root[0, 0], self.root[1, 1]))
        x0, y0 = math.floor(lo[0]) - margin, math.floor(lo[1]) - margin
        self.layer_size = (math.ceil(hi[0]) + margin - x0, math.ceil(hi[1]) + margin - y0)
        lw, lh = self.layer_size
        if lw * lh > MAX_CAMERA_LAYER_PIXELS:
            views = np.array(self._views)
            raise SettingsError(
                f"the camera sees {lw}x{lh} px of the character's plane over the shot "
                f"(camera.x {views[:, 0].min():g} to {views[:, 0].max():g} px, camera.y "
                f"{views[:, 1].min():g} to {views[:, 1].max():g} px, zoom down to "
                f"{views[:, 2].min():g}), over the limit of {MAX_CAMERA_LAYER_PIXELS} pixels; "
                "pan less far or zoom out less (or split the shot, or render smaller with "
                "--scale)")
        self.layer_origin = (x0, y0)
        #: canvas px -> character-layer px
        self.layer_root = translate(-x0, -y0) @ self.root
        self._canvas = canvas

    def frame_views(self, frame: int) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]:
        """The camera's affines of ``frame``: character layer -> frame, and per painting."""
        cam = self._views[frame]
        x0, y0 = self.layer_origin
        v = self.root @ view_matrix(cam, self._canvas) @ np.linalg.inv(self.root)
        layer = v @ translate(x0, y0)
        drops = []
        for bg, src in zip(self.plan.settings.backgrounds, self.paintings):
            m = self.root @ view_matrix(cam, self._canvas, bg.parallax) @ translate(bg.x, bg.y)
            drops.append(_affine6(m @ src.to_drawing))
        return _affine6(layer), tuple(drops)

    @property
    def paintings(self) -> list[Source]:
        """The background paintings, decoded once, reduced to the proxy scale, premultiplied."""
        if self._paintings is None:
            out = []
            for bg in self.plan.settings.backgrounds:
                im = _decode(bg.image)
                size = None
                if self.proxy_scale < 1.0:
                    size = (max(1, round(im.width * self.proxy_scale)),
                            max(1, round(im.height * self.proxy_scale)))
                out.append(prepare_source(im, size))
            self._paintings = out
        return self._paintings

    @property
    def sources(self) -> Sources:
        """The prepared part images (loaded once, on first use)."""
        if self._sources is None:
            self._sources = self.rig.load_sources(self.proxy_scale)
        return self._sources

    def pose(self, frame: int) -> Pose:
        """The pose of ``frame`` in output pixels; a shout's shake moves the whole character
        by its offset in canvas pixels (`MouthPlan.shake`), the backgrounds stay."""
        plan = self.plan
        dx, dy = plan.mouth.shake_at(frame)
        shake = translate(dx, dy) if dx or dy else None
        if not self.camera:
            root = self.root if shake is None else self.root @ shake
            return self.rig.pose(plan.values_at(frame), root, plan.shapes_at(frame))
        root = self.layer_root if shake is None else self.layer_root @ shake
        pose = self.rig.pose(plan.values_at(frame), root, plan.shapes_at(frame))
        view, drops = self.frame_views(frame)
        return CameraPose(pose.parts, view, drops)

    def runs(self, first: int, last: int) -> Iterator[tuple[Pose, int, int]]:
        """Consecutive frames of ``first..last`` with equal poses, as ``(pose, first, last)``."""
        run_pose: Pose | None = None
        run_fp: bytes | None = None
        run_start = first
        repeats = self.plan.repeats_previous
        for i in range(first, last + 1):
            if i > run_start and repeats[i]:
                continue  # the previous frame's values and shapes: its pose
            pose = self.pose(i)
            fp = pose.fingerprint()
            if fp != run_fp:
                if run_pose is not None:
                    yield run_pose, run_start, i - 1
                run_pose, run_fp, run_start = pose, fp, i
        if run_pose is not None:
            yield run_pose, run_start, last

    def composite(self, pose: Pose) -> np.ndarray:
        """``pose`` composited: straight-alpha uint8 RGBA ``(h, w, 4)``."""
        if isinstance(pose, CameraPose):
            return self._through_camera(pose)
        return composite(pose, self.sources, self.size, self.background)

    def character_layer(self, pose: CameraPose) -> np.ndarray:
        """The character of ``pose`` composited once (premultiplied uint8 RGBA), cached while equal."""
        key = pose.character_fingerprint()
        if self._character is None or self._character[0] != key:
            pixels = composite_premultiplied(Pose(pose.parts), self.sources, self.layer_size,
                                             (0, 0, 0, 0))
            self._character = (key, pixels)
        return self._character[1]

    def _through_camera(self, pose: CameraPose) -> np.ndarray:
        """The paintings and the character layer moved by the camera, over the background:
        a whole-pixel move copies the pixels, any other is resampled (`warp_layer`)."""
        canvas = premultiplied_background(self.size, self.background)
        layers = [(src.pixels, m) for src, m in zip(self.paintings, pose.backdrops)]
        layers.append((self.character_layer(pose), pose.view))
        for pixels, m6 in layers:
            m = np.vstack([np.array(m6).reshape(2, 3), [0.0, 0.0, 1.0]])
            move = whole_pixel_move(m)
            if move is not None:  # the pixels themselves, no resampling
                box = placed_box((pixels.shape[1], pixels.shape[0]), *move, self.size)
                if box is not None:
                    rows, cols, src_rows, src_cols = box
                    over(canvas, pixels[src_rows, src_cols], cols.start, rows.start)
            else:
                over(canvas, warp_layer(pixels, m, self.size), 0, 0)
        return unpremultiply(canvas, opaque=self.background[3] == 255)

    def rgba(self, frame: int) -> np.ndarray:
        """Frame ``frame`` as straight-alpha uint8 RGBA ``(h, w, 4)``."""
        if self._last is not None and self._last_frame is not None and \
                frame == self._last_frame + 1 and self.plan.repeats_previous[frame]:
            self._last_frame = frame  # the previous frame's values and shapes: its image
            return self._last[1]
        pose = self.pose(frame)
        fp = pose.fingerprint()
        if self._last is None or self._last[0] != fp:
            img = self.composite(pose)
            img.setflags(write=False)
            self._last = (fp, img)
        self._last_frame = frame
        return self._last[1]

    def rgb(self, frame: int) -> np.ndarray:
        """Frame ``frame`` as C-contiguous uint8 RGB (meant for an opaque background): a copy
        by OpenCV, which drops the alpha about 20x faster than numpy's strided copy (the
        review page's PNG encoder and the movie want contiguous rows)."""
        return _rgb(self.rgba(frame))

    def rgb_of(self, pose: Pose) -> np.ndarray:
        """``pose`` (`pose` of a frame, posed already) as `rgb` gives its frame."""
        return _rgb(self.composite(pose))


def _rgb(rgba: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)
