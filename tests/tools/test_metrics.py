"""Image metrics on synthetic images with known answers."""

import math

import numpy as np
import pytest

from lightamp.core import PROFILES, Head
from lightamp.core.hmd import get_profile
from lightamp.tools.metrics import (
    foveal_mask,
    image_metrics,
    region_luminance,
    relative_luminance,
    saturated_share,
    srgb_to_linear,
)


def solid(h, w, rgb, dtype=np.uint8):
    return np.broadcast_to(np.asarray(rgb, dtype), (h, w, 3)).copy()


def test_luminance_of_primaries_and_greys():
    assert relative_luminance(solid(2, 2, (255, 255, 255))) == pytest.approx(np.ones((2, 2)))
    assert relative_luminance(solid(2, 2, (0, 0, 0))) == pytest.approx(np.zeros((2, 2)))
    for rgb, y in (((255, 0, 0), 0.2126), ((0, 255, 0), 0.7152), ((0, 0, 255), 0.0722)):
        assert relative_luminance(solid(1, 1, rgb))[0, 0] == pytest.approx(y)
    # sRGB 128/255 decodes to about 0.2158 linear (IEC 61966-2-1).
    assert relative_luminance(solid(1, 1, (128, 128, 128)))[0, 0] == pytest.approx(0.21586,
                                                                                 abs=1e-4)
    half = solid(1, 1, (0.5, 0.5, 0.5), np.float32)
    assert relative_luminance(half, encoding="linear")[0, 0] == pytest.approx(0.5)
    assert srgb_to_linear(0.04045) == pytest.approx(0.04045 / 12.92)


def test_luminance_rejects_bad_images():
    with pytest.raises(ValueError, match="shape"):
        relative_luminance(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="finite"):
        relative_luminance(solid(1, 1, (np.nan, 0, 0), np.float32))
    with pytest.raises(ValueError, match="encoding"):
        relative_luminance(solid(1, 1, (0, 0, 0)), encoding="gamma")


def _angle_to_centre(h, w, tx, ty):
    """Angle (deg) of each pixel's ray from the view axis, for a symmetric frustum."""
    x = ((np.arange(w) + 0.5) / w * 2 - 1) * tx
    y = (1 - (np.arange(h) + 0.5) / h * 2) * ty
    xx, yy = np.meshgrid(x, y)
    return np.degrees(np.arctan(np.hypot(xx, yy)))


@pytest.mark.parametrize("hmd", ["v8", "5dt800", "quest2"])
def test_foveal_mask_is_the_15_degree_cone(hmd):
    h, w = 120, 160
    prof = get_profile(hmd)
    mask = foveal_mask(h, w, hmd, 15.0)
    ang = _angle_to_centre(h, w, *prof.tan_half_fov)
    assert np.array_equal(mask, ang <= 7.5)
    assert mask[h // 2, w // 2] and not mask[0, 0]


def test_foveal_mask_scales_with_the_fov_not_the_pixels():
    # The 5DT's narrower FOV makes the same 15° cone cover more of the picture.
    share_v8 = foveal_mask(120, 160, "v8").mean()
    share_5dt = foveal_mask(120, 160, "5dt800").mean()
    assert share_5dt > 2 * share_v8
    # Pixel count does not change the share (beyond sampling).
    assert foveal_mask(480, 640, "v8").mean() == pytest.approx(share_v8, rel=0.05)
    # Its area is the projected cone: π·tan²(7.5°) over the image plane's 4·tx·ty.
    tx, ty = get_profile("v8").tan_half_fov
    expected = math.pi * math.tan(math.radians(7.5)) ** 2 / (4 * tx * ty)
    assert foveal_mask(480, 640, "v8").mean() == pytest.approx(expected, rel=0.03)


def test_foveal_mask_follows_a_tracked_gaze():
    left = np.array([-math.sin(math.radians(15)), 0.0, -math.cos(math.radians(15))])
    head = Head.looking((0, 0, 0), (0, 0, -1), gaze=left)
    mask = foveal_mask(120, 160, PROFILES["v8"].view(head), gaze=head.gaze)
    cols = np.nonzero(mask.any(axis=0))[0]
    assert cols.mean() < 80 - 20        # moved to the left half
    assert not mask[60, 80]


def test_region_luminance_and_saturation():
    img = solid(10, 10, (0, 0, 0))
    img[:, :5] = 255
    mask = np.zeros((10, 10), bool)
    mask[:, :5] = True
    assert region_luminance(img, mask) == pytest.approx((1.0, 0.0))
    assert saturated_share(img) == pytest.approx(0.5)
    img[0, 9] = (254, 0, 0)         # one channel at full scale counts
    img[1, 9] = (253, 253, 253)     # just below does not
    assert saturated_share(img) == pytest.approx(0.51)
    assert saturated_share(img, mask=~mask) == pytest.approx(0.02)
    m = image_metrics(img, mask)
    assert set(m) == {"lum_fovea", "lum_periphery", "saturated"}
    with pytest.raises(ValueError, match="mask shape"):
        region_luminance(img, mask[:5])
