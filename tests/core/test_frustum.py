"""boxes_in_frustum: never drops a box that reaches the view volume, drops boxes beyond it."""

import numpy as np

from lightamp.core import PROFILES, Head
from lightamp.core.transforms import boxes_in_frustum


def _corners(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[(hi if i else lo)[0], (hi if j else lo)[1], (hi if k else lo)[2]]
                     for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def _clip(view):
    return view.projection() @ view.view_matrix()


def test_boxes_beyond_each_plane_are_dropped_and_straddling_ones_kept():
    view = PROFILES["v8"].view(Head.looking((0, 0, 0), (0, 0, -1)))
    clip = _clip(view)
    far = view.far
    boxes = {
        "ahead": ([-0.5, -0.5, -6], [0.5, 0.5, -5]),
        "behind": ([-0.5, -0.5, 2], [0.5, 0.5, 3]),
        "far left": ([-60, -0.5, -6], [-50, 0.5, -5]),
        "far right": ([50, -0.5, -6], [60, 0.5, -5]),
        "far above": ([-0.5, 50, -6], [0.5, 60, -5]),
        "far below": ([-0.5, -60, -6], [0.5, -50, -5]),
        "around the eye": ([-100, -100, -100], [100, 100, 100]),
        "across the left edge": ([-60, -0.5, -6], [0, 0.5, -5]),
    }
    kept = boxes_in_frustum(np.stack([_corners(*b) for b in boxes.values()]), clip)
    got = dict(zip(boxes, kept.tolist(), strict=True))
    assert got == {"ahead": True, "behind": False, "far left": False, "far right": False,
                   "far above": False, "far below": False, "around the eye": True,
                   "across the left edge": True}
    beyond = _corners([-1, -1, -far - 20], [1, 1, -far - 10])
    assert not boxes_in_frustum(beyond[None], clip)[0]


def test_no_box_with_a_point_in_view_is_dropped():
    rng = np.random.default_rng(3)
    left, _ = PROFILES["v8"].views(Head.looking((0.3, 1.7, 2), (0.2, -0.1, -1)))
    clip = _clip(left)
    lo = rng.uniform(-40, 40, (400, 3))
    hi = lo + rng.uniform(0.1, 15, (400, 3))
    corners = np.stack([_corners(a, b) for a, b in zip(lo, hi, strict=True)])
    kept = boxes_in_frustum(corners, clip)
    t = np.linspace(0, 1, 9)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    points = lo[:, None] + grid[None] * (hi - lo)[:, None]             # (400, 729, 3)
    h = points @ clip[:, :3].T + clip[:, 3]
    inside = (np.abs(h[..., :3]) <= h[..., 3:]).all(-1).any(-1)
    assert inside.sum() > 20 and (~kept).sum() > 20      # both kinds occur
    assert not (inside & ~kept).any()


def test_a_stack_of_views_gives_each_view_its_own_answer():
    rng = np.random.default_rng(5)
    lo = rng.uniform(-40, 40, (300, 3))
    corners = np.stack([_corners(a, a + rng.uniform(0.1, 10, 3)) for a in lo])
    views = [PROFILES["quest3"].view(Head.looking((0.3, 1.7, 2), gaze))
             for gaze in ((0.4, -0.1, -1), (-1, 0.2, 0.3))]
    clips = np.stack([_clip(v) for v in views])
    both = boxes_in_frustum(corners, clips)
    assert both.shape == (2, 300)
    for clip, row in zip(clips, both, strict=True):
        np.testing.assert_array_equal(row, boxes_in_frustum(corners, clip))
    assert (both[0] != both[1]).any() and both.any() and not both.all()
