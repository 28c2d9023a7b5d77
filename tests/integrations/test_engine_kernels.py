"""The integrations' compiled passes against the numpy expressions they stand for."""

import numpy as np

from lightamp.integrations import engine_kernels as k


def test_place_writes_unit_directions_and_positions_as_numpy_does():
    rng = np.random.default_rng(1)
    n = 50
    position, direction = rng.normal(size=(n, 3)) * 30, rng.normal(size=(n, 3))
    positional = (rng.random(n) < 0.7).astype(float)
    oriented = (rng.random(n) < 0.6).astype(float)
    geometry = np.full((7, n), 9.0)
    assert k.place(position, direction, positional, oriented, geometry)
    d = direction.T * oriented
    norm2 = (d * d).sum(axis=0) + (1 - oriented)
    assert np.array_equal(geometry[0:3], d / np.sqrt(norm2))
    assert np.array_equal(geometry[3:6], position.T * positional)
    assert np.all(geometry[6] == 9.0)                  # w is the set's, left alone


def test_place_refuses_a_zero_or_non_finite_light():
    for bad in ((0, "direction", 0.0), (1, "position", np.nan), (2, "direction", np.inf)):
        i, which, value = bad
        position, direction = np.ones((3, 3)), np.ones((3, 3))
        (direction if which == "direction" else position)[i] = value
        assert not k.place(position, direction, np.ones(3), np.ones(3), np.zeros((7, 3)))
    # a point light's direction and a directional light's position are not looked at
    position, direction = np.ones((2, 3)), np.ones((2, 3))
    direction[0], position[1] = 0.0, 5.0
    assert k.place(position, direction, np.array([1.0, 0.0]), np.array([0.0, 1.0]),
                   np.zeros((7, 2)))


def test_colours_write_only_what_changed():
    base_rgb = np.array([[0.2, 0.4, 0.6], [0.1, 0.1, 0.1], [1.0, 0.5, 0.0]])
    factor = np.array([1.5, 2.0, 1.0])
    written = np.array([1.5, np.nan, 3.0])              # light 0 unchanged, 1 unknown
    rgba = np.zeros((3, 4), np.float32)
    changed = np.zeros(3, np.intp)
    assert k.colours(base_rgb, factor, written, rgba, changed) == 2
    assert changed[:2].tolist() == [1, 2] and np.array_equal(written, factor)
    assert np.array_equal(rgba[1:, :3], (base_rgb[:, 1:] * factor[1:]).T.astype(np.float32))
    assert np.all(rgba[0] == 0) and np.all(rgba[:, 3] == 0)



def test_record_intensities_write_changed_lights_and_see_the_apps_own_writes():
    """Through a table's strided column (each light's row): only lights whose factor
    changed are written (the float32 of base × factor, as pygfx's setter stores it); a
    light the app wrote to is left alone and listed after the ones listed before (the
    others written as usual)."""
    table = np.zeros(4, dtype=[("color", "4f4"), ("intensity", "f4")])
    column = table["intensity"]
    rows, lights = np.array([3, 0, 2], np.intp), np.array([0, 1, 2], np.intp)
    column[rows] = (0.3, 0.5, 0.7)
    base, factor = np.array([0.3, 0.5, 0.7]), np.array([1.5, 2.0, 1.0])
    written = column[rows].copy()
    written_factor = np.array([np.nan, 1.0, 1.0])       # light 2 unchanged
    changed = np.full(3, -1, np.intp)
    args = (base, factor, written_factor, written, changed)
    assert k.record_intensities(column, rows, lights, *args, 0) == (2, 0)
    expect = np.array([0.3 * 1.5, 0.5 * 2.0, 0.7], np.float32)
    assert np.array_equal(column[rows], expect) and np.array_equal(written, expect)
    assert np.array_equal(written_factor, factor) and not table["color"].any()
    assert column[1] == 0                               # a row of no light: left
    column[2] = 9.0                                     # the app's own write (light 2)
    factor[0] = 3.0
    assert k.record_intensities(column, rows, lights, *args, 1) == (1, 2)
    assert changed[1] == 2 and column[2] == 9.0 and written[2] == expect[2]
    assert column[3] == np.float32(0.3 * 3.0) == written[0]
