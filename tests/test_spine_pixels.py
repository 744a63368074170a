"""Our Spine frames against the official spine-canvaskit renderer's (committed frames).

``tests/spine/canvaskit/`` holds frames of the test rigs drawn by
@esotericsoftware/spine-canvaskit (headless, ``tools/spine_reference/render.mjs``;
regenerate with ``python tools/spine_reference/pixels.py --fixtures``) on our camera
(``--canvas 1280x720``: the origin its ``cases.json`` records) over an opaque and a
transparent background. Our render of the same frames must be within 40 dB PSNR
(premultiplied RGBA) of them. Node.js is not needed here.

One known difference is the reference's: spine-canvaskit has no multiply blend (it draws
a multiply slot as normal, source-over), so on a transparent canvas kumo's multiply
shadow is compared outside its bounding box only (over an opaque one both darken alike).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sakuga_render import api
from sakuga_render.formats import SpineOptions
from sakuga_render.render import render_frame

SPINE = Path(__file__).parent / "spine"
REF = SPINE / "canvaskit"
CASES = json.loads((REF / "cases.json").read_text())
TARGET_DB = 40.0

_spec = importlib.util.spec_from_file_location(
    "spine_pixels", Path(__file__).parent.parent / "tools" / "spine_reference" / "pixels.py")
assert _spec is not None and _spec.loader is not None
pixels = importlib.util.module_from_spec(_spec)
sys.modules["spine_pixels"] = pixels
_spec.loader.exec_module(pixels)


def _shot(case: dict):
    images = {"atlas": SPINE / case["atlas"]} if "atlas" in case else \
        {"images": SPINE / case["images"]}
    options = SpineOptions(animation=case["animation"], canvas=tuple(case["size"]),
                           origin=tuple(case["origin"]), **images)
    return api.open_shot(SPINE / case["skeleton"], options=options, smooth=True)


def _multiply_boxes(rig, plan, frame: int) -> np.ndarray:
    """A mask of the canvas over the bounding boxes (plus 2 px) of the multiply parts."""
    w, h = rig.canvas.width, rig.canvas.height
    mask = np.zeros((h, w), dtype=bool)
    for part in rig.pose(plan.values_at(frame), shapes=plan.shapes_at(frame)).parts:
        if part.blend != "multiply":
            continue
        dw, dh = rig.drawing_size(part)
        pts = np.array([[0, 0, 1], [dw, 0, 1], [0, dh, 1], [dw, dh, 1]]) @ part.matrix.T
        x0, y0 = np.floor(pts[:, :2].min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(pts[:, :2].max(axis=0)).astype(int) + 2
        mask[max(0, y0):max(0, y1), max(0, x0):max(0, x1)] = True
    return mask


@pytest.mark.parametrize("case", CASES["cases"], ids=lambda c: c["case"])
def test_our_frames_are_within_40_db_of_spine_canvaskit(case):
    shot = _shot(case)
    rig, plan = shot.renderable_rig(), shot.plan
    seen = []
    for label, bg in CASES["backgrounds"].items():
        background = pixels.parse_background(bg)
        for f in case["frames"]:
            ours = render_frame(rig, plan, f, background=background)
            with Image.open(REF / f"{case['case']}.{label}.{f:04d}.png") as im:
                ref = np.asarray(im.convert("RGBA"))
            assert ours.shape == ref.shape
            if label == "transparent":
                mask = _multiply_boxes(rig, plan, f)
                ours, ref = ours.copy(), ref.copy()
                ours[mask] = ref[mask] = 0
            db = pixels.psnr(ours, ref)
            assert db >= TARGET_DB, (case["case"], label, f, db)
            assert ref[..., 3].any()  # something was drawn there
            seen.append(db)
    assert len(seen) == 2 * len(case["frames"])


@pytest.mark.parametrize("case", CASES["cases"], ids=lambda c: c["case"])
def test_no_pixel_the_reference_covers_is_left_transparent(case):
    # issue 25: folded and mirrored triangles draw, shared edges leave no crack; fold42
    # folds a mesh's transparent corner over its opaque part (a hole before)
    shot = _shot(case)
    rig, plan = shot.renderable_rig(), shot.plan
    for f in case["frames"]:
        ours = render_frame(rig, plan, f, background=(0, 0, 0, 0))
        with Image.open(REF / f"{case['case']}.transparent.{f:04d}.png") as im:
            ref = np.asarray(im.convert("RGBA"))
        holes = pixels.uncovered(ours, ref)
        assert not holes.any(), (case["case"], f, int(holes.sum()), np.argwhere(holes)[:5])
        assert (ref[..., 3] >= pixels.COVERED_ALPHA).sum() > 500  # there is something to cover


def test_uncovered_is_inside_the_reference_less_its_silhouette():
    ref = np.zeros((9, 9, 4), dtype=np.uint8)
    ref[2:7, 2:7, 3] = 255
    ours = ref.copy()
    assert not pixels.uncovered(ours, ref).any()
    ours[2, 2:7, 3] = 0  # the silhouette's band: not counted
    assert not pixels.uncovered(ours, ref).any()
    ours[4, 4, 3] = pixels.TRANSPARENT_ALPHA - 1  # inside: a crack
    assert np.argwhere(pixels.uncovered(ours, ref)).tolist() == [[4, 4]]
    ours[4, 4, 3] = pixels.TRANSPARENT_ALPHA
    assert not pixels.uncovered(ours, ref).any()


def test_psnr_is_over_premultiplied_rgba():
    a = np.zeros((4, 4, 4), dtype=np.uint8)
    b = a.copy()
    b[..., :3] = 255  # colour under zero alpha: invisible, not counted
    assert pixels.psnr(a, b) == pixels.IDENTICAL_DB
    b[0, 0] = (255, 255, 255, 255)
    assert pixels.psnr(a, b) == pytest.approx(10 * np.log10(255.0 ** 2 / (4 * 255.0 ** 2 / 64)))
