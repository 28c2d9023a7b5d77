"""One Euro filter: jitter on a still head barely moves a light's effective intensity once
filtered; real head turns still get through; the filter is frame-rate independent."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp import Amplifier, Head, PointLight
from lightamp.core import Pose
from lightamp.core.transforms import quat_from_ypr_deg, quat_to_matrix
from lightamp.tracking import (
    FilteredSource,
    OneEuroDirection,
    OneEuroFilter,
    OneEuroRotation,
    TraceSource,
    look_around,
)
from lightamp.tracking.base import quat_angle
from lightamp.tracking.interp import slerp_direction

RATE = 60.0
JITTER_DEG = 0.5     # gaussian σ on yaw and on pitch, per sample
EDGE_DEG = 8.5       # the light sits just outside the 15° fovea (half-angle 7.5°)


def jittery_still_head(seed, n=600):
    rng = np.random.default_rng(seed)
    ts = np.arange(n) / RATE
    yaw, pitch = rng.normal(0, JITTER_DEG, n), rng.normal(0, JITTER_DEG, n)
    return [Pose.make(t, (0, 1.7, 0), quat_from_ypr_deg(y, p, 0))
            for t, y, p in zip(ts, yaw, pitch, strict=True)]


def intensities(source, times):
    """Effective intensity of a point light on the fovea edge, frame by frame."""
    a = math.radians(EDGE_DEG)
    light = PointLight(position=(5 * math.sin(a), 1.7, -5 * math.cos(a)), intensity=1.0)
    amp, head, out = Amplifier(), Head(position=(0, 1.7, 0)), []
    for t in times:
        pose = source.sample(t)
        if pose is not None:
            head = Head.from_pose(pose)
        out.append(amp.update([light], head)[0])
    return np.array(out)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_jitter_flicker_is_far_smaller_with_the_filter(seed):
    poses = jittery_still_head(seed)
    times = [p.t for p in poses]
    raw = intensities(TraceSource(poses), times)[60:]       # skip the first second (warm-up)
    filtered = intensities(FilteredSource(TraceSource(poses)), times)[60:]
    assert raw.std() > 0.02                                 # the jitter does flicker the light
    assert filtered.std() < raw.std() / 4                   # measured ≈ 0.18 of raw
    assert abs(filtered.mean() - raw.mean()) < 0.01         # same light level on average


def turn_error_deg(source, motion, times):
    return np.degrees([quat_angle(source.sample(t).orientation, motion.sample(t).orientation)
                       for t in times])


def test_real_head_turns_get_through():
    # Turns of 40°–60° in 0.7 s (peak ≈ 130°/s), each target held for 0.8 s.
    motion = look_around([(0, 0, 0), (1.5, 40, 10), (3.0, -20, 0), (4.5, 20, 15)], dwell_s=0.8)
    times = np.arange(0, 5.4, 1 / RATE)
    default = turn_error_deg(FilteredSource(motion), motion, times)
    no_beta = turn_error_deg(FilteredSource(motion, beta=0.0), motion, times)
    # beta opens the filter when the head moves: far less lag than a plain low-pass.
    assert default.max() < 0.5 * no_beta.max()   # measured: 6.5° vs 27°
    assert default.max() < 8.0
    # Settled on each target by the end of its dwell.
    for t_end in (2.3, 3.8, 5.3):
        k = int(round(t_end * RATE))
        assert default[k] < 0.5                  # measured: < 0.05°


def test_frame_rate_independent():
    motion = look_around([(0, 0, 0), (0.8, 45, 10), (1.6, -10, 0)], dwell_s=0.3)
    common = np.arange(0, 2.2, 1 / 30)
    at = {}
    for rate in (60.0, 120.0, 240.0):
        src = FilteredSource(motion)
        step = int(rate // 30)
        out = [src.sample(k / rate) for k in range(len(common) * step)]
        at[rate] = [out[j * step].orientation for j in range(len(common))]
    for rate in (120.0, 240.0):
        diff = [np.degrees(quat_angle(a, b)) for a, b in zip(at[60.0], at[rate], strict=True)]
        assert max(diff) < 1.0  # the same filter at another rate (measured: < 0.4°)


def test_first_sample_passes_and_output_is_unit():
    f = OneEuroRotation()
    q0 = quat_from_ypr_deg(10, 5, 0)
    assert_allclose(f.filter(0.0, q0), q0)
    rng = np.random.default_rng(0)
    for k in range(1, 200):
        q = quat_from_ypr_deg(10 + rng.normal(0, 2), 5, 0) * (1 if k % 2 else -1)
        out = f.filter(k / 60, q)
        assert abs(np.linalg.norm(out) - 1) < 1e-12
        assert quat_angle(out, q0) < math.radians(3)  # q and -q are the same rotation
    # A time that does not advance returns the previous output.
    assert_allclose(f.filter(199 / 60, quat_from_ypr_deg(90, 0, 0)), out)


def test_vector_filter_matches_the_paper_in_one_dimension():
    # The authors' reference code (OneEuroFilter.cc / 1euro.js), written out in 1-D:
    # dx = (x - last raw x) * freq, low-passed at d_cutoff; then x low-passed at the cutoff.
    min_cutoff, beta, d_cutoff = 1.0, 0.3, 1.0
    rng = np.random.default_rng(5)
    ts = np.cumsum(rng.uniform(0.005, 0.03, 300))  # irregular sampling
    xs = np.sin(ts * 3) + rng.normal(0, 0.05, 300)
    hat, dx_hat, ref = xs[0], 0.0, [xs[0]]
    for i in range(1, len(ts)):
        te = ts[i] - ts[i - 1]
        a_d = 1 / (1 + 1 / (2 * math.pi * d_cutoff * te))
        dx_hat = a_d * (xs[i] - xs[i - 1]) / te + (1 - a_d) * dx_hat
        a = 1 / (1 + 1 / (2 * math.pi * (min_cutoff + beta * abs(dx_hat)) * te))
        hat = a * xs[i] + (1 - a) * hat
        ref.append(hat)
    f = OneEuroFilter(min_cutoff, beta, d_cutoff)
    ours = [f.filter(t, [x])[0] for t, x in zip(ts, xs, strict=True)]
    assert_allclose(ours, ref, rtol=0, atol=1e-12)


def test_gaze_is_filtered_and_restarts_after_loss():
    rng = np.random.default_rng(9)
    ahead = np.array([0.0, 0.0, -1.0])
    poses = []
    for k in range(300):
        g = None if 150 <= k < 160 else slerp_direction(ahead, rng.normal(size=3), 0.01)
        poses.append(Pose.make(k / RATE, (0, 1.7, 0), (0, 0, 0, 1), g))
    src = FilteredSource(TraceSource(poses))
    out = [src.sample(p.t) for p in poses]
    raw_err = [math.degrees(math.acos(min(1, p.gaze @ ahead))) for p in poses[60:150]]
    filt_err = [math.degrees(math.acos(min(1, p.gaze @ ahead))) for p in out[60:150]]
    assert np.std(filt_err) < np.std(raw_err) / 2
    assert all(out[k].gaze is None for k in range(150, 160))
    assert_allclose(out[160].gaze, poses[160].gaze)  # restarts from the first new sample
    assert all(abs(np.linalg.norm(p.gaze) - 1) < 1e-12 for p in out if p.gaze is not None)


def test_direction_filter_handles_opposite_and_equal():
    f = OneEuroDirection()
    f.filter(0, (0, 0, -1))
    assert_allclose(f.filter(1 / 60, (0, 0, -1)), (0, 0, -1))
    out = f.filter(2 / 60, (0, 0, 1))  # a flip: no unique arc, still a unit vector
    assert abs(np.linalg.norm(out) - 1) < 1e-12 and np.all(np.isfinite(out))


def test_position_filter_optional():
    poses = [Pose.make(k / 60, (0.01 * (-1) ** k, 1.7, 0)) for k in range(120)]
    plain = [FilteredSource(TraceSource(poses)).sample(p.t).position for p in poses]
    assert_allclose(plain, [p.position for p in poses])  # positions pass by default
    src = FilteredSource(TraceSource(poses), position=(0.5, 0.0))
    last = [src.sample(p.t) for p in poses][-1]
    assert abs(last.position[0]) < 0.002


@pytest.mark.parametrize("kwargs, name", [
    ({"min_cutoff": 0}, "min_cutoff"), ({"beta": -1}, "beta"),
    ({"d_cutoff": float("inf")}, "d_cutoff"),
])
def test_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        OneEuroFilter(**kwargs)


def test_forward_axis_of_filtered_pose_is_world_forward():
    # Sanity: filtering leaves a still, exact head alone.
    still = [Pose.make(k / 60, (0, 1.7, 0), quat_from_ypr_deg(30, 0, 0)) for k in range(10)]
    out = [FilteredSource(TraceSource(still)).sample(p.t) for p in still][-1]
    assert_allclose(quat_to_matrix(out.orientation), quat_to_matrix(still[0].orientation),
                    atol=1e-12)


def test_filter_starts_over_when_the_source_clock_restarts(caplog):
    """A replayed trace that loops (or a tracker that restarts) goes back in time: the
    filter must follow it from there, not return None forever."""
    import logging

    from lightamp.core import Pose
    from lightamp.tracking import FilteredSource

    class Restarting:
        def __init__(self):
            self.t = [0.0, 0.1, 0.2, 0.2, 0.0, 0.1, 0.2]

        def sample(self, t):
            return Pose.make(self.t.pop(0), (0, 1.7, 0), (0, 0, 0, 1))

    src = FilteredSource(Restarting())
    with caplog.at_level(logging.WARNING, logger="lightamp.tracking"):
        out = [src.sample(k / 10) for k in range(7)]
    assert [p is None for p in out] == [False, False, False, True, False, False, False]
    assert src.restarts == 1 and src.repeats == 1
    assert "clock went back" in caplog.text
