"""The flash governor: the arithmetic alone, then in the rendered flash test (real GL)."""

import math

import numpy as np
import pytest

from lightamp.core import presets
from lightamp.core.amplifier import Amplifier
from lightamp.core.pose import Pose
from lightamp.outputs import render_image
from lightamp.safety.governor import FlashGovernor, GovernedAmplifier, governed
from lightamp.scenarios import build_scenario, load_config
from lightamp.scenarios.config import scenario_path
from lightamp.scenarios.demo import make_renderer
from lightamp.scenarios.motion import look_quat

from .conftest import H, W, uniform

FLASH_TEST = {"display.width": W, "display.height": H, "video.duration": 1.5}


def test_free_governor_passes_targets_unchanged():
    g = FlashGovernor(3)
    base = np.array([5.0, 1.0, 0.0, 2.0])
    for target in ([16.0, 1.0, 0.0, 0.0], [5.0, 3.0, 0.0, 2.0], [9.0, 1.5, 0.0, 4.0]):
        np.testing.assert_array_equal(g.govern(np.array(target), base, 1 / 30), target)
        assert not g.limiting


def _full_window(g, base, target):
    """Frames flickering until the governor limits (the last second at its budget)."""
    out = g.govern(np.array(target), base, 1 / 30)
    k = 0
    while not g.limiting:
        last = uniform(255 if k % 2 else 0)
        g.observe(last)
        out = g.govern(np.array(target), base, 1 / 30)
        k += 1
    assert g.transitions >= g.budget and k <= g.budget + 1
    return last, out


def test_limited_lights_are_held_or_fall_slowly_to_a_lower_target():
    g = FlashGovernor(3, slow_rate=2.0)
    base = np.array([5.0, 5.0, 1.0])
    last, out = _full_window(g, base, [50.0, 50.0, 1.0])
    g.observe(last)                              # the image is steady now
    before = out / base
    out = g.govern(np.array([80.0, 10.0, 4.0]), base, 1 / 30)
    assert g.limiting and not g.descending
    # Held though its target rose; falling toward its lower target by exp(-2/30); held.
    np.testing.assert_allclose(out / base, [before[0], before[1] * np.exp(-2.0 / 30), 1.0])


def test_flashing_while_held_steers_to_the_base_at_the_descent_rate():
    g = FlashGovernor(3, slow_rate=2.0, descent_rate=8.0)
    base = np.array([5.0, 1.0])
    last, _ = _full_window(g, base, [50.0, 1.0])
    gains = []
    for _ in range(4):                           # it still flashes while held
        last = uniform(255 - int(last[0, 0, 0]))
        g.observe(last)
        gains.append(g.govern(np.array([50.0, 4.0]), base, 1 / 30) / base)
    assert g.descending
    ratio = np.array(gains)[1:, 0] / np.array(gains)[:-1, 0]
    np.testing.assert_allclose(ratio, np.exp(-8.0 / 30))
    assert all(gain[1] == 1.0 for gain in gains)       # at its base: stays there
    assert np.all(np.isfinite(gains)) and np.min(gains) >= 0


def test_limit_clears_after_a_second():
    g = FlashGovernor(3)
    base = np.array([5.0])
    g.govern(np.array([5.0]), base, 1 / 30)
    for k in range(6):
        g.observe(uniform(255 if k % 2 else 0))
        g.govern(np.array([16.0]), base, 1 / 30)
    assert g.limiting
    for _ in range(35):                  # steady image: the transitions leave the window
        g.observe(uniform(0))
        out = g.govern(np.array([16.0]), base, 1 / 30)
    assert not g.limiting and out[0] == 16.0


@pytest.mark.parametrize(("kwargs", "field"), [({"flash_limit": 0}, "flash_limit"),
                                               ({"flash_limit": 2.5}, "flash_limit"),
                                               ({"slow_rate": math.nan}, "slow_rate"),
                                               ({"slow_rate": 0.0}, "slow_rate"),
                                               ({"margin": 9}, "margin")])
def test_bad_settings_are_named(kwargs, field):
    args = {"flash_limit": 3, **kwargs}
    with pytest.raises(ValueError, match=field):
        FlashGovernor(**args)


def test_governed_amplifier_is_the_same_amplifier():
    amp = presets.helicopter()
    gov = governed(amp, 3)
    assert isinstance(gov, GovernedAmplifier) and isinstance(gov, Amplifier)
    assert (gov.rule, gov.gain_d, gov.gain_a, gov.fovea_deg) == (amp.rule, amp.gain_d,
                                                                amp.gain_a, amp.fovea_deg)
    assert governed(amp, None) is amp                  # off only when asked


def _flash_test(**over):
    return load_config(scenario_path("flash-test"), {**FLASH_TEST, **over})


class _SweepThenLook:
    """Sweeps across the lamp for ``until`` seconds, then looks straight at it."""

    def __init__(self, scenario, until):
        self.sweep, self.scenario, self.until = scenario.head_motion(), scenario, until

    def sample(self, t):
        if t < self.until:
            return self.sweep.sample(t)
        sc = self.scenario
        return Pose.make(t, sc.eye, look_quat(sc.eye, sc.lamp_position(t)))


@pytest.mark.gl
def test_a_steady_look_gets_its_full_amplification_later(gl_ctx):
    cfg = _flash_test()
    fps, frames = 30, 75
    lamp = {}
    limited = {}
    with make_renderer(cfg, ctx=gl_ctx) as renderer:
        for gov in (False, True):
            sc = build_scenario(cfg)
            amp = governed(sc.amplifier, 3 if gov else None, view=sc.profile)
            loop = sc.frame_loop(pose_source=_SweepThenLook(sc, 1.0))
            loop.amplifier = amp
            values = []
            for k in range(frames):
                loop.step(k / fps, 1 / fps)
                if gov:                                   # the governor sees each frame
                    amp.observe(render_image(renderer, sc.scene, sc.views()[0]))
                values.append(sc.lamp.effective)
            lamp[gov] = np.array(values)
            limited[gov] = amp.governor.limited_frames if gov else 0
    free, held = lamp[False], lamp[True]
    assert np.all(np.isfinite(held)) and held.min() >= 0
    stop = 30                                             # the head stops at 1 s
    assert free[stop:] == pytest.approx(51.0, rel=1e-3)   # the lamp in the gaze: 5 + 40 + 6
    assert limited[True] > 0 and held[stop] < free[stop] - 1   # held back at first ...
    full = np.flatnonzero(held == free)
    first_full = int(full[full >= stop][0])
    assert first_full < frames - 10
    np.testing.assert_array_equal(held[first_full:], free[first_full:])   # ... then the same
    # No oscillation of the governor: from the stop until then, down and then up, at most.
    d = np.sign(np.diff(held[stop:first_full + 1]))
    d = d[d != 0]
    assert np.count_nonzero(np.diff(d)) <= 1


@pytest.mark.gl
def test_frame_loop_takes_the_governor_as_its_amplifier(gl_ctx):
    """``FrameLoop(scene, head, governed(amp, 3, view=...), source, on_frame=...)``, the
    frame handed to ``observe`` in ``on_frame``: the 5 Hz sweep's images fail without it
    and pass with it (the analyser, HMD convention)."""
    from lightamp.safety import analyse_frames, hmd_fields
    from lightamp.safety.fields import tan_extents_of
    from lightamp.scene import FrameLoop

    cfg = _flash_test()
    fps, frames = 30, 45
    reports = {}
    with make_renderer(cfg, ctx=gl_ctx) as renderer:
        for limit in (None, 3):
            sc = build_scenario(cfg)
            amp = governed(sc.amplifier, limit, view=sc.profile)
            images = []

            def show(state, sc=sc, amp=amp, images=images, limit=limit):
                images.append(render_image(renderer, sc.scene, sc.views(state.head)[0]))
                if limit is not None:
                    amp.observe(images[-1])

            loop = FrameLoop(sc.scene, sc.head_node, amp, sc.head_motion(), on_frame=show)
            for _ in loop.run(frames, 1 / fps):
                pass
            fields = hmd_fields(W, H, tan_extents_of(sc.profile.fov))
            reports[limit] = analyse_frames(images, fps, fields)
            assert isinstance(loop.amplifier, GovernedAmplifier) == (limit is not None)
    assert reports[None].verdict == "fail" and reports[None].max_flashes_per_second > 3
    assert reports[3].verdict == "pass" and reports[3].max_flashes_per_second <= 3
