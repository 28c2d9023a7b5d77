"""The pygfx integration's compiled passes against pylinalg and numpy."""

import numpy as np
import pylinalg as la

from lightamp.integrations import pygfx_kernels as k


def test_compose_is_the_parent_times_pylinalgs_composition():
    rng = np.random.default_rng(3)
    for _ in range(20):
        parent = la.mat_compose(rng.normal(size=3), la.vec_normalize(rng.normal(size=4)),
                                rng.random(3) + 0.1)
        position, scale = rng.normal(size=3) * 5, (rng.random(3) + 0.2) * rng.choice([-1, 1], 3)
        rotation = la.vec_normalize(rng.normal(size=4))
        out = np.full((4, 4), np.nan)
        k.compose(parent, position, rotation, scale, out)
        assert np.allclose(out, parent @ la.mat_compose(position, rotation, scale),
                           rtol=0, atol=1e-12)
    out = np.full((4, 4), np.nan)
    k.compose(np.eye(4), position, rotation, scale, out)
    assert np.array_equal(out, la.mat_compose(position, rotation, scale))   # same operations


def test_moved_sorts_own_carried_and_regrouped_objects():
    stamp = np.array([5, 6, 7, 8, 9], np.int64)
    seen = np.array([5, 0, 7, 8, 0], np.int64)         # objects 1 and 4 moved themselves
    slot = np.array([0, 1, 1, 2, 0], np.intp)
    slot_moved = np.array([False, True, False])         # slot 1's parent moved
    slot_check = np.array([True, False, False])         # slot 0: check its own movers
    moved, own, check = (np.full(5, -1, np.intp) for _ in range(3))
    km, ko, kc = k.moved(stamp, seen, slot, slot_moved, slot_check, moved, own, check)
    assert (km, ko, kc) == (3, 2, 1)
    assert moved[:km].tolist() == [1, 2, 4] and own[:ko].tolist() == [1, 4]
    assert check[:kc].tolist() == [4] and np.array_equal(seen, stamp)
    slot_check[2] = True                                # slot 2's parent regrouped
    assert k.moved(stamp, seen, slot, np.zeros(3, bool), slot_check, moved, own,
                   check) == (0, 0, 1) and check[0] == 3


def test_carry_places_moved_objects_and_aims_the_lights():
    rng = np.random.default_rng(4)
    n = 6
    local = np.ones((n, 4))
    local[:, :3] = rng.normal(size=(n, 3))
    matrices = np.stack([np.eye(4), la.mat_compose(rng.normal(size=3),
                                                   la.vec_normalize(rng.normal(size=4)), 2.0)])
    slot = np.array([0, 1, 1, 0, 1, 0], np.intp)
    position = np.full((n, 3), 7.0)
    fresh = rng.normal(size=(1, 3))
    own = np.array([2], np.intp)
    moved = np.array([1, 2, 5], np.intp)
    direction = np.zeros((2, 3))
    light_at, target_at = np.array([0, 1], np.intp), np.array([5, 2], np.intp)
    k.carry(position, local, fresh, own, 1, matrices, slot, moved, 3, light_at, target_at,
            direction)
    assert np.array_equal(local[2, :3], fresh[0])
    for i in (1, 2, 5):
        assert np.allclose(position[i], (matrices[slot[i]] @ local[i])[:3], atol=1e-12)
    assert np.all(position[[0, 3, 4]] == 7.0)           # not moved: left
    assert np.array_equal(direction[0], position[5] - position[0])
    assert np.array_equal(direction[1], position[2] - position[1])
