"""The compositor against an independent reference: scikit-image's bilinear warp.

One part (a random premultiplied RGBA image) is rotated, scaled and moved by
a non-trivial affine; our `composite` (Pillow's transform on a padded
premultiplied source) and `skimage.transform.warp` (order 1, zeros outside)
must give the same premultiplied pixels within a stated tolerance: at most
3/255 anywhere (Pillow resamples in 8-bit fixed point) and under 0.6/255 on
average over the covered pixels.
"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from skimage.transform import AffineTransform, warp

from sakuga_render.pose import PartPose, Pose
from sakuga_render.raster import composite, prepare_source
from sakuga_render.transform import Affine, translate

MAX_DIFF = 3.0
MEAN_DIFF = 0.6


def _part_image(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h, w = 37, 53
    # smooth colour fields (bilinear sampling of noise is ill-conditioned for 8-bit rounding)
    yy, xx = np.mgrid[0:h, 0:w]
    rgb = np.stack([(xx * 4 + 30) % 256, (yy * 6 + 10) % 256, (xx + yy) * 2 % 256], -1)
    alpha = np.full((h, w), 255)
    alpha[rng.integers(0, h, 40), rng.integers(0, w, 40)] = 128
    alpha[:, :5] = 0  # a transparent margin, as drawn parts have
    return np.dstack([rgb, alpha]).astype(np.uint8)


def _premultiplied(rgba8: np.ndarray) -> np.ndarray:
    a = rgba8[..., 3:4].astype(np.float64) / 255.0
    return np.concatenate([rgba8[..., :3] * a, rgba8[..., 3:4].astype(np.float64)], -1)


@pytest.mark.parametrize("rotation_deg,sx,sy,seed", [(17.0, 1.3, 0.8, 0), (-61.0, 0.7, 1.9, 1),
                                                      (90.0, 1.0, 1.0, 2), (33.3, 2.2, 2.2, 3)])
def test_composite_matches_skimage_warp(rotation_deg, sx, sy, seed):
    rgba8 = _part_image(seed)
    size = (160, 140)
    m = Affine(x=80.3, y=69.7, rotation_deg=rotation_deg, scale_x=sx, scale_y=sy).matrix() \
        @ translate(-26.5, -18.5)
    source = prepare_source(Image.fromarray(rgba8, "RGBA"))
    ours = composite(Pose((PartPose("p", 0, m, 1.0),)), {"p": (source,)}, size, (0, 0, 0, 0))

    # the reference: bilinear on the premultiplied image, pixel centres at integer coordinates
    src = _premultiplied(rgba8) / 255.0
    centre = translate(0.5, 0.5)
    inverse = np.linalg.inv(centre) @ np.linalg.inv(m) @ centre
    ref = warp(src, AffineTransform(matrix=inverse), output_shape=(size[1], size[0]), order=1,
               mode="constant", cval=0.0) * 255.0

    got = _premultiplied(ours)
    diff = np.abs(got - ref)
    covered = ref[..., 3] > 0
    assert covered.sum() > 1000  # the part is on the canvas
    assert diff.max() <= MAX_DIFF, diff.max()
    assert diff[covered].mean() <= MEAN_DIFF, diff[covered].mean()
