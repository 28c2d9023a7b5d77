"""The compiled amplifier kernel: its arithmetic against the reference, the guard, and
numba's on-disk cache (user-wide where the package folder is not used, or none at all)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

import lightamp as la
from lightamp.core import amplifier_kernel, terms

HEAD = la.Head.looking((0.2, 1.7, 0.1), (0.3, -0.2, -1))


def random_set(n, rng, scale=10.0, **kwargs):
    kind = rng.integers(0, 3, n)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return la.AmplifierLights(kind, rng.normal(size=(n, 3)) * scale, d, rng.random(n) * 3,
                              beam=(kind == 2) & (rng.random(n) < 0.3),
                              d_min=rng.uniform(0, 1, n), d_max=rng.uniform(2, 20, n),
                              **kwargs)


def test_compiled_gaze_basis_is_the_python_one_bit_for_bit():
    """One function serves both: compiled, it must give the reference's bits (no FMA)."""
    rng = np.random.default_rng(1)
    for g in [*rng.normal(size=(200, 3)) * 1e3, (1.0, 0.0, 0.0), (0.0, -1.0, 0.0),
              (0.9, 0.1, 0.0), (1e-150, 3e-151, -2e-150)]:
        g = tuple(map(float, g))
        assert amplifier_kernel._gaze_basis(*g) == terms.gaze_basis(*g)


@pytest.mark.parametrize("scale", [1.0, 30.0, 1e6])
def test_gain_rule_matches_the_reference_functions(scale):
    """``1 + gd·D + ga·A`` with D from ``screen_center_term`` / ``beam_line_term`` and A
    from ``orientation_term``, per-light gains and the cap included."""
    rng = np.random.default_rng(2)
    n = 500
    gd, ga = rng.random(n) * 2, rng.random(n) * 2
    ls = random_set(n, rng, scale, gain_d=gd, gain_a=ga)
    eye, gaze = HEAD.position, HEAD.gaze_direction
    d = terms.screen_center_term(ls.position, eye, gaze)
    d[ls.kind == la.core.DIRECTIONAL] = 0.0
    at = ls.beam_indices
    d[at] = terms.beam_line_term(ls.position[at], ls.direction[at], eye, ls.d_min[at],
                                 ls.d_max[at])
    a = terms.orientation_term(ls.direction, gaze)
    factor = np.minimum(1 + gd * d + ga * a, 2.5)
    t = la.Amplifier(max_gain=2.5).terms(ls, HEAD)
    assert_allclose(t.D, d, rtol=1e-12, atol=1e-15)
    assert_allclose(t.A, a, rtol=1e-15, atol=1e-16)
    assert_allclose(t.factor, factor, rtol=1e-13)
    assert_allclose(t.effective, ls.intensity * factor, rtol=1e-13)


def test_beam_lamps_beyond_1e154_m_are_finite_and_off():
    """``|p − e|²`` overflows there: the distance is taken with ``v`` scaled first (one lamp
    alone, as a few lamps, as many), as :func:`terms.beam_line_term` does."""
    far = [[3.6e154, -1.9e156, -1.8e156], [1e300, 1e300, -1e300]]
    for count in (1, 2, 20):
        p = np.array([far[i % 2] for i in range(count)])
        p[-1] = (0.5, 1.7, -3.0)                      # and one lamp near the eye
        d = np.tile([0.0, 0.0, 1.0], (count, 1))
        ls = la.AmplifierLights([2] * count, p, d, [1.0] * count, beam=[True] * count,
                                d_min=1.0, d_max=10.0)
        t = la.Amplifier().terms(ls, HEAD)
        reference = terms.beam_line_term(p, d, HEAD.position, 1.0, 10.0)
        assert np.isfinite(t.effective).all()
        assert_allclose(t.D, reference, rtol=1e-12, atol=0)
        assert t.D[-1] > 0 and (count == 1 or t.D[0] == 0.0)


@pytest.mark.parametrize(("field", "row", "value"), [
    ("position", 0, np.nan), ("position", 1, np.inf), ("intensity", None, -1.0),
    ("intensity", None, np.nan), ("direction", 2, np.nan)])
def test_a_bad_value_written_in_place_names_the_light(field, row, value):
    """No NaN reaches a light: the kernel's guard sends the set to ``validate``, which
    names the light and the field (for ``update`` and ``terms`` alike)."""
    rng = np.random.default_rng(4)
    ls = la.AmplifierLights([2] * 6, rng.normal(size=(6, 3)), [[0, 0, 1]] * 6, [1.0] * 6,
                            beam=[False, False, False, True, False, False], d_min=1.0,
                            d_max=10.0)
    amp = la.Amplifier()
    before = amp.update(ls, HEAD)
    array = getattr(ls, field)
    saved = array.copy()
    if row is None:
        array[3] = value
    else:
        array[3, row] = value
    for call in (amp.update, amp.terms):
        with pytest.raises(ValueError, match=f"light 3: {field}"):
            call(ls, HEAD)
    array[:] = saved                                   # put right: the same values again
    assert_allclose(amp.update(ls, HEAD), before, rtol=0)


def test_strided_and_broadcast_inputs_are_read_as_given():
    """The kernel reads contiguous arrays: a strided intensity (a column of the caller's
    table) is copied each frame, so writes into it in place are seen; a scalar per-light
    gain (a broadcast array) gives the per-light result."""
    table = np.ones((4, 3))
    ls = la.AmplifierLights([1] * 4, [[0, 1.7, -4], [1, 1.7, -4], [3, 1.7, -4], [0, 1.7, 4]],
                            [[0, 0, 1]] * 4, table[:, 1], gain_d=0.5)
    assert not ls.intensity.flags.c_contiguous and ls.gain_d.strides == (0,)
    amp = la.Amplifier(gain_d=9.0)
    first = amp.update(ls, HEAD)
    ls.intensity[2] = 3.0                                 # into the caller's table
    assert table[2, 1] == 3.0
    assert_allclose(amp.update(ls, HEAD), first * [1, 1, 3, 1], rtol=1e-15)
    own = la.AmplifierLights(ls.kind, ls.position, ls.direction, [1, 1, 3, 1],
                             gain_d=np.full(4, 0.5))
    assert_allclose(amp.update(ls, HEAD), amp.update(own, HEAD), rtol=0)


def test_adaptation_kernel_is_the_formula():
    rng = np.random.default_rng(5)
    prev, target = rng.random(300), rng.random(300)
    for dt, rise, fall in ((1 / 60, 0.2, 0.5), (0.0, 0.2, 0.5), (1e300, 0.2, 0.5),
                           (0.1, 0.0, 0.3), (0.1, 0.3, 0.0)):
        out = np.empty(300)
        amplifier_kernel.adapt(prev, target, dt, rise, fall, out)
        tau = np.where(target > prev, rise, fall)
        with np.errstate(divide="ignore", over="ignore"):
            alpha = np.where(tau > 0, -np.expm1(-dt / np.where(tau > 0, tau, 1.0)), 1.0)
        assert_allclose(out, prev + (target - prev) * alpha, rtol=1e-15, atol=0)


_PROBE = """
import json, warnings
import numpy as np
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from lightamp.core import amplifier_kernel as k
import lightamp as la
ls = la.AmplifierLights([1], [[0, 1.7, -4]], [[0, 0, 1]], [2.0])
eff = la.Amplifier().update(ls, la.Head.looking((0, 1.7, 0), (0, 0, -1)))
stats = k.amplify.stats
print(json.dumps({"path": stats.cache_path, "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values()), "effective": eff.tolist(),
                  "warnings": [str(w.message) for w in caught]}))
"""


def _probe(env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                         env={**os.environ, **env}, timeout=300, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_cache_falls_back_to_the_user_wide_folder(tmp_path):
    """Where the package folder cannot be written (here: numba told not to use it), numba
    caches in the user's cache folder ($XDG_CACHE_HOME/numba): the first process compiles
    and writes it, the next loads it instead of compiling."""
    env = {"NUMBA_CACHE_LOCATOR_CLASSES": "UserWideCacheLocator",
           "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    first, second = _probe(env), _probe(env)
    assert first["path"].startswith(str(tmp_path / "xdg" / "numba"))
    assert any(p.suffix == ".nbi" for p in (tmp_path / "xdg" / "numba").rglob("*"))
    assert first["misses"] == 1 and second["hits"] == 1 and second["misses"] == 0
    assert first["warnings"] == [] and first["effective"] == second["effective"] == [4.0]


def test_no_writable_cache_folder_compiles_in_process_with_a_warning(tmp_path):
    """No folder at all (numba finds no locator): one warning naming NUMBA_CACHE_DIR, and
    the amplifier works."""
    out = _probe({"NUMBA_CACHE_LOCATOR_CLASSES": "ZipCacheLocator"})
    assert out["effective"] == [4.0]
    assert [w for w in out["warnings"] if "NUMBA_CACHE_DIR" in w] == out["warnings"]
    assert len(out["warnings"]) == 1
