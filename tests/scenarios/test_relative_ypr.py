"""relative_ypr gives the yaw/pitch that, applied to the window-facing head, look at a target."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp.core.transforms import quat_from_ypr_deg, quat_multiply, quat_to_matrix
from lightamp.scenarios.motion import WINDOW_FACING, relative_ypr


@pytest.mark.parametrize("target", [(1, 0.2, 1), (-3, -1, 2), (0, 5, 1), (2, 0, 0.1)])
def test_head_turned_by_relative_ypr_faces_the_target(target):
    eye = np.array([0.5, 1.7, -2.0])
    yaw, pitch = relative_ypr(eye, eye + np.asarray(target, float))
    q = quat_multiply(WINDOW_FACING, quat_from_ypr_deg(yaw, pitch, 0.0))
    forward = quat_to_matrix(q) @ [0.0, 0.0, -1.0]
    assert_allclose(forward, np.asarray(target) / np.linalg.norm(target), atol=1e-12)
