"""look_rotation: a proper rotation whose −Z is forward and whose up leans toward ``up``."""

import numpy as np
import pytest

from lightamp.core.transforms import look_rotation


def test_look_rotation_is_a_rotation_looking_forward_with_up_toward_up():
    rng = np.random.default_rng(5)
    for _ in range(500):
        forward, up = rng.normal(size=3) * rng.choice([1e-3, 1.0, 1e3]), rng.normal(size=3)
        m = look_rotation(forward, up)
        np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-12)
        assert np.linalg.det(m) == pytest.approx(1.0)
        np.testing.assert_allclose(-m[:, 2], forward / np.linalg.norm(forward), atol=1e-12)
        # up is the part of ``up`` across forward, made unit
        across = up - np.dot(up, -m[:, 2]) * -m[:, 2]
        np.testing.assert_allclose(m[:, 1], across / np.linalg.norm(across), atol=1e-9)


@pytest.mark.parametrize("forward", [(0, 1, 0), (0, -2, 0), (0, 1e-9, 0)])
def test_look_rotation_along_up_picks_another_up(forward):
    m = look_rotation(forward)
    np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(-m[:, 2], np.sign(forward[1]) * np.array([0, 1, 0]))


@pytest.mark.parametrize("forward", [(0, 0, 0), (np.nan, 0, 1), (np.inf, 0, 0)])
def test_look_rotation_rejects_a_forward_with_no_direction(forward):
    with pytest.raises(ValueError, match="forward"):
        look_rotation(forward)
