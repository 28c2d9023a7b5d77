"""Stereo: per-eye views from an HMD profile's stereo rig; disparity of near and far objects."""

import numpy as np

from lightamp.core import PROFILES, Head
from lightamp.outputs import OffscreenTarget, render_image
from lightamp.scene import Material, MeshNode, Scene, box

V8 = PROFILES["v8"]
W, H = 160, 120


def _scene():
    scene = Scene(global_ambient=(0, 0, 0))
    red = Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), emission=(1, 0, 0))
    green = Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), emission=(0, 1, 0))
    scene.add(MeshNode("near", box((0.05, 0.05, 0.001)), red, translation=(0, -0.1, -1.0)))
    scene.add(MeshNode("far", box((20, 20, 20)), green, translation=(0, 60, -500)))
    scene.update(0, 0)
    return scene


def _centroid_x(img, channel):
    mask = (img[..., channel] > 128) & (img[..., 1 - channel] < 128)
    assert mask.sum() > 4
    return np.nonzero(mask)[1].mean()


def test_near_object_shifts_the_right_way_far_one_does_not(make_renderer):
    views = V8.views(Head((0, 0, 0)), ipd_m=0.064)
    r = make_renderer(W, H)
    both = render_image(r, _scene(), views)
    assert both.shape == (H, 2 * W, 3)
    left, right = both[:, :W], both[:, W:]
    # The left eye sits at −IPD/2: a near object straight ahead appears right of centre in
    # the left image and left of centre in the right image (parallel axes).
    near_l, near_r = _centroid_x(left, 0), _centroid_x(right, 0)
    tx, _ = V8.tan_half_fov
    expected = 0.064 / 1.0 * (W / 2) / tx          # pixels, at 1 m
    assert near_l > near_r
    assert abs((near_l - near_r) - expected) < 1.0
    far_l, far_r = _centroid_x(left, 1), _centroid_x(right, 1)
    assert abs(far_l - far_r) < 0.2                # 500 m: well under a pixel
    separate = [OffscreenTarget.for_renderer(r) for _ in views]   # one target per eye
    r.render(_scene(), views, separate)
    np.testing.assert_array_equal(separate[0].read(), left)
    np.testing.assert_array_equal(separate[1].read(), right)
    for target in separate:
        target.release()


def test_convergence_plane_has_zero_disparity(make_renderer):
    views = V8.views(Head((0, 0, 0)), convergence_m=1.0)
    r = make_renderer(W, H)
    both = render_image(r, _scene(), views)
    left, right = both[:, :W], both[:, W:]
    assert abs(_centroid_x(left, 0) - _centroid_x(right, 0)) < 0.5
    assert _centroid_x(left, 1) < _centroid_x(right, 1)  # beyond it: uncrossed
