"""The scenario's scene: flight path, animated helicopter, aimed searchlight, head script."""

import math

import numpy as np
import pytest

from lightamp.core.terms import beam_line_term, orientation_term
from lightamp.scenarios import load_config
from lightamp.scenarios.flight import FlightPath
from lightamp.scenarios.scenario import build_scenario


@pytest.fixture
def scenario():
    return build_scenario(load_config(None))


def test_flight_is_a_circle_passing_the_window_at_front_time():
    path = FlightPath(radius=30.0, altitude=10.0, speed=6.0, front_time=6.0)
    for t in np.linspace(0, 20, 9):
        p = path.position(t)
        assert math.hypot(p[0], p[2]) == pytest.approx(30.0)
        assert p[1] == 10.0
    assert path.position(6.0) == pytest.approx([0.0, 10.0, 30.0])
    # 6 m/s along the arc.
    assert np.linalg.norm(path.position(6.5) - path.position(6.0)) == pytest.approx(3.0, 1e-3)
    # Counter-clockwise from above: +z toward +x; the heading is the travel direction.
    assert path.position(7.0)[0] > 0
    assert path.heading(6.0) == pytest.approx([1.0, 0.0, 0.0])
    assert FlightPath(clockwise=True).position(7.0)[0] < 0


def test_helicopter_moves_rotors_turn_and_lamp_follows(scenario):
    scene = scenario.scene
    main = scene.find("main_rotor")
    tail = scene.find("tail_rotor")
    scene.update(1.0, 0.0)
    q_main, q_tail = main.rotation.copy(), tail.rotation.copy()
    heli_at_1 = scenario.helicopter.world_position()
    scene.update(1.013, 0.013)
    assert not np.allclose(main.rotation, q_main)
    assert not np.allclose(tail.rotation, q_tail)
    assert not np.allclose(scenario.helicopter.world_position(), heli_at_1)
    # The searchlight is the helicopter's child: it sits where the path says.
    assert scenario.lamp.parent is scenario.helicopter
    assert scenario.lamp.light.position == pytest.approx(scenario.lamp_position(1.013))


def test_searchlight_points_at_its_target(scenario):
    t = 3.0
    scenario.scene.update(t, 0.0)
    target = scenario.aim.target(t)
    p = np.asarray(scenario.lamp.light.position)
    d = np.asarray(scenario.lamp.light.direction)
    assert d == pytest.approx((target - p) / np.linalg.norm(target - p), abs=1e-9)


def test_only_the_searchlight_is_amplified(scenario):
    t = scenario.config.helicopter.front_time
    state = scenario.still(t, pose=scenario.look_at_lamp(t), amplified=True,
                           target=scenario.eye)
    nodes = scenario.scene.light_nodes()
    for node, eff in zip(nodes, state.effective, strict=True):
        if node is scenario.lamp:
            assert eff == pytest.approx(16.0)
        else:
            assert eff == node.base


def test_scripted_head_catches_the_beam_at_the_pass(scenario):
    cfg = scenario.config
    motion = scenario.head_motion()
    loop = scenario.frame_loop(pose_source=motion)
    f = cfg.helicopter.front_time
    loop.step(f, 1 / 30)
    light = scenario.lamp.light
    p, d = np.asarray(light.position)[None], np.asarray(light.direction)[None]
    assert beam_line_term(p, d, scenario.head.position)[0] == pytest.approx(1.0)
    assert orientation_term(d, scenario.head.gaze_direction)[0] > 0.99
    assert scenario.lamp.effective > 15.9
    # Early on the head is looking around the room, not at the lamp.
    loop.step(0.0, 1 / 30)
    assert orientation_term(np.asarray(light.direction)[None],
                            scenario.head.gaze_direction)[0] < 0.9
