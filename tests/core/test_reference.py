"""The vectorised amplifier against a plain scalar transcription of docs/method.md."""

import math

import numpy as np
import pytest

import lightamp as la

S_F = math.tan(math.radians(7.5))


def clamp01(x: float) -> float:
    return min(max(x, 0.0), 1.0)


def scalar_effective(light, eye, g, rule, gd, ga):
    """One light, one head, straight from docs/method.md's words."""
    a = 0.0
    if not isinstance(light, la.PointLight) or isinstance(light, la.SpotLight):
        a = clamp01(-float(np.dot(light.direction, g)))
    inv_s = 0.0
    if isinstance(light, la.PointLight):
        v = np.subtract(light.position, eye)
        norm = float(np.linalg.norm(v))
        if norm > 0:
            cos_t = float(np.dot(v, g)) / norm
            if cos_t > 0:
                s = math.tan(math.acos(min(cos_t, 1.0)))
                inv_s = 1 / max(s, S_F)
    d_term = S_F * inv_s
    beam = getattr(light, "beam", None)
    if beam is not None:
        p, d = np.asarray(light.position), np.asarray(light.direction)
        t = max(float(np.dot(np.subtract(eye, p), d)), 0.0)
        dist = float(np.linalg.norm(np.subtract(eye, p + t * d)))
        d_term = clamp01((beam.d_max - dist) / (beam.d_max - beam.d_min))
    if rule == "paper":
        factor = {la.DirectionalLight: a, la.PointLight: inv_s}.get(type(light), inv_s + a)
    else:
        factor = 1 + (0 if isinstance(light, la.DirectionalLight) else gd * d_term) + ga * a
    return light.intensity * factor


@pytest.mark.parametrize("rule", ["gain", "paper"])
def test_matches_scalar_reference(rule):
    rng = np.random.default_rng(11)
    lights = []
    for i in range(400):
        pos, d, base = rng.normal(size=3) * 8, rng.normal(size=3), rng.random() * 3
        k = i % 4
        if k == 0:
            lights.append(la.DirectionalLight(direction=d, intensity=base))
        elif k == 1:
            lights.append(la.PointLight(position=pos, intensity=base))
        elif k == 2:
            lights.append(la.SpotLight(position=pos, direction=d, intensity=base))
        else:
            lights.append(la.SpotLight(position=pos, direction=d, intensity=base,
                                       beam=la.Beam(d_min=0.5, d_max=6.0)))
    head = la.Head.looking((0.3, 1.7, -0.2), (0.4, -0.2, -1.0))
    amp = la.Amplifier(rule, gain_d=1.7, gain_a=0.6)
    got = amp.update(lights, head)
    g = head.gaze_direction
    want = [scalar_effective(light, head.position, g, rule, 1.7, 0.6) for light in lights]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
