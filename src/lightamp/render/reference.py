"""CPU (numpy, float64) evaluation of the lighting and tone-mapping the shaders compute.

Written in world coordinates, independently of the shaders' eye-space code, so tests can
compare pixels read back from the GPU with it. The lighting equation is OpenGL 2.1's
fixed-function one (docs/method.md, lighting and display), with a local viewer:

.. math::

    c = e_m + a_m a_{scene} + \\sum_i att_i \\, spot_i \\,
        (a_m a_i + \\max(n\\cdot l_i, 0) d_m d_i + f_i \\max(n\\cdot h_i, 0)^{s} s_m s_i)

with ``d_i = s_i = colour_i · effective_i``, ``a_i`` the light's ambient,
``att = 1 / (kc + kl·r + kq·r²)`` (1 for directional lights), ``spot = max(−l·axis, 0)^exp``
inside the cutoff and 0 outside (1 for non-spots), ``h = normalize(l + v)`` with ``v`` the
unit vector toward the eye, ``f_i = 1`` where ``n·l > 0`` else 0, and ``0^0 = 1``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.lights import DirectionalLight, Light, PointLight, SpotLight
from ..scene.material import Material

Array = NDArray[np.float64]


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def _gl_pow(x: Array, e: float) -> Array:
    if e == 0.0:
        return np.ones_like(x)
    return np.where(x > 0, np.power(np.maximum(x, 0.0), e), 0.0)


def shade(points: ArrayLike, normals: ArrayLike, eye: ArrayLike, material: Material,
          lights: Sequence[Light], effective: ArrayLike,
          global_ambient: ArrayLike = (0.2, 0.2, 0.2), *, clamp: bool = True) -> Array:
    """Fixed-function colour ``(N, 3)`` at world ``points`` with ``normals`` (any length).

    ``effective`` holds one intensity per light; disabled lights contribute nothing.
    ``clamp`` clamps to [0, 1] as the LDR display does (before any texture).
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    n = _unit(np.asarray(normals, np.float64).reshape(-1, 3))
    v = _unit(np.asarray(eye, np.float64) - p)
    ma, md, ms, me = (np.asarray(x, np.float64) for x in
                      (material.ambient, material.diffuse, material.specular,
                       material.emission))
    c = np.broadcast_to(me + ma * np.asarray(global_ambient, np.float64), p.shape).copy()
    for light, eff in zip(lights, np.asarray(effective, np.float64), strict=True):
        if not light.enabled:
            continue
        col = np.asarray(light.color) * eff
        if isinstance(light, DirectionalLight):
            l_dir = np.broadcast_to(-np.asarray(light.direction), p.shape)
            att = np.ones(len(p))
        else:
            assert isinstance(light, PointLight)
            d = np.asarray(light.position) - p
            r = np.linalg.norm(d, axis=1)
            l_dir = _unit(d)
            kc, kl, kq = light.attenuation
            att = 1.0 / (kc + kl * r + kq * r * r)
        if isinstance(light, SpotLight):
            cs = -l_dir @ np.asarray(light.direction)
            inside = cs >= np.cos(np.radians(light.cutoff))
            att = att * np.where(inside, _gl_pow(np.maximum(cs, 0.0), light.exponent), 0.0)
        ndl = np.einsum("ij,ij->i", n, l_dir)
        lit = ndl > 0
        h = _unit(l_dir + v)
        ndh = np.maximum(np.einsum("ij,ij->i", n, h), 0.0)
        spec = np.where(lit, _gl_pow(ndh, material.shininess), 0.0)
        term = (ma * np.asarray(light.ambient) + np.maximum(ndl, 0.0)[:, None] * md * col
                + spec[:, None] * ms * col)
        c += att[:, None] * term
    return np.clip(c, 0.0, 1.0) if clamp else c


# --- tone mapping --------------------------------------------------------------------------
_ACES_IN = np.array([[0.59719, 0.35458, 0.04823],
                     [0.07600, 0.90834, 0.01566],
                     [0.02840, 0.13383, 0.83777]])
_ACES_OUT = np.array([[1.60475, -0.53108, -0.07367],
                      [-0.10208, 1.10813, -0.00605],
                      [-0.00327, -0.07276, 1.07602]])


def tonemap_reinhard(x: ArrayLike, exposure: float = 1.0) -> Array:
    """Reinhard per channel: ``y = e·x / (1 + e·x)``, in [0, 1)."""
    x = exposure * np.asarray(x, np.float64)
    return np.clip(x / (1.0 + x), 0.0, 1.0)


def tonemap_aces(x: ArrayLike, exposure: float = 1.0) -> Array:
    """ACES fitted (Stephen Hill's RRT+ODT fit): ``y = clamp(M_out · f(M_in · e·x), 0, 1)``,
    ``f(v) = (v(v + 0.0245786) − 0.000090537) / (v(0.983729 v + 0.4329510) + 0.238081)``.
    """
    x = exposure * np.asarray(x, np.float64)
    v = x @ _ACES_IN.T
    f = (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081)
    return np.clip(f @ _ACES_OUT.T, 0.0, 1.0)


def tonemap(x: ArrayLike, operator: str = "aces", exposure: float = 1.0) -> Array:
    """Either operator by name (``"aces"`` or ``"reinhard"``)."""
    if operator == "aces":
        return tonemap_aces(x, exposure)
    if operator == "reinhard":
        return tonemap_reinhard(x, exposure)
    raise ValueError(f"tonemap: operator must be 'aces' or 'reinhard', got {operator!r}")


# --- ray casting (what the rasteriser covers at pixel centres) ------------------------------
def world_pixel_rays(view: ArrayLike, projection: ArrayLike, width: int, height: int,
               pixels: ArrayLike) -> tuple[Array, Array]:
    """World rays ``(origins (N, 3), unit directions (N, 3))`` through pixel centres.

    ``pixels`` ``(N, 2)`` holds ``(row, col)`` with row 0 at the top, as the renderer
    returns images.
    """
    px = np.asarray(pixels, np.float64).reshape(-1, 2)
    x = (px[:, 1] + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (px[:, 0] + 0.5) / height * 2.0
    inv = np.linalg.inv(np.asarray(projection, np.float64) @ np.asarray(view, np.float64))

    def unproject(z: float) -> Array:
        h = np.stack([x, y, np.full_like(x, z), np.ones_like(x)], 1) @ inv.T
        return h[:, :3] / h[:, 3:]

    near, far = unproject(-1.0), unproject(1.0)
    return near, _unit(far - near)


def intersect(positions: ArrayLike, normals: ArrayLike, indices: ArrayLike,
              origins: ArrayLike, directions: ArrayLike) -> tuple[Array, Array, Array, Array]:
    """Nearest ray–triangle hits (Möller–Trumbore), one ray at a time over all triangles.

    Returns ``(hit (N,) bool, t (N,), points (N, 3), normals (N, 3))``; normals are the
    vertex normals interpolated with the hit's barycentric coordinates (what a
    rasteriser interpolates, perspective-correct), not normalised. ``t`` and the
    barycentrics' smallest value are NaN/∞-free; misses have ``t = inf``.
    """
    p = np.asarray(positions, np.float64)
    nv = np.asarray(normals, np.float64)
    tri = np.asarray(indices, np.int64)
    o = np.asarray(origins, np.float64).reshape(-1, 3)
    d = np.asarray(directions, np.float64).reshape(-1, 3)
    v0, v1, v2 = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    e1, e2 = v1 - v0, v2 - v0
    hit = np.zeros(len(o), bool)
    t_out = np.full(len(o), np.inf)
    pts = np.zeros_like(o)
    nrm = np.zeros_like(o)
    for k in range(len(o)):
        pv = np.cross(d[k], e2)
        det = np.einsum("ij,ij->i", e1, pv)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tv = o[k] - v0
        u = np.einsum("ij,ij->i", tv, pv) * inv
        qv = np.cross(tv, e1)
        v = (qv @ d[k]) * inv
        t = np.einsum("ij,ij->i", e2, qv) * inv
        good = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        if not good.any():
            continue
        j = int(np.flatnonzero(good)[np.argmin(t[good])])
        hit[k], t_out[k] = True, t[j]
        pts[k] = o[k] + t[j] * d[k]
        a, b = u[j], v[j]
        nrm[k] = (1 - a - b) * nv[tri[j, 0]] + a * nv[tri[j, 1]] + b * nv[tri[j, 2]]
    return hit, t_out, pts, nrm
