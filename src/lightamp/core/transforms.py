"""Rigid-body and projection maths on numpy arrays.

Conventions (the whole project uses them):

- Right-handed world, +Y up, metres; eyes, cameras and lights look down their local −Z.
- Quaternions are ``(x, y, z, w)``, scalar last (as glTF and scipy), unit length.
- Matrices are float64 numpy arrays for column vectors: ``p_world = M @ p_local``.
  OpenGL wants column-major data, so upload ``M.T`` (see ``gl_bytes``).
- Angles are radians inside the code; ``*_deg`` names take degrees (the user's edge).
- Functions batch over leading axes where the docstring shows ``(..., k)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

_EPS = 1e-12


def normalize(v: ArrayLike, *, axis: int = -1) -> Array:
    """Unit vectors along ``axis``; zero-length (and non-finite) vectors become zero,
    never NaN. Scaled by the largest component first, so huge or tiny magnitudes
    (``(1e300, 0, 1e300)``) normalise instead of overflowing to zero."""
    v = np.asarray(v, dtype=np.float64)
    m = np.max(np.abs(v), axis=axis, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        w = v / m
        n = np.linalg.norm(w, axis=axis, keepdims=True)
        ok = np.isfinite(n) & (m * n > _EPS)
        return np.divide(w, n, out=np.zeros_like(v), where=ok)


def quat_to_matrix(q: ArrayLike) -> Array:
    """Rotation matrices ``(..., 3, 3)`` from quaternions ``(..., 4)`` in ``(x, y, z, w)``.

    The quaternion is normalised first, so a slightly drifted one is still a rotation.
    """
    q = normalize(q)
    x, y, z, w = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack(
        [
            1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
        ],
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def quat_from_matrix(m: ArrayLike) -> Array:
    """Quaternion ``(4,)`` in ``(x, y, z, w)``, ``w ≥ 0``, from a 3×3 rotation matrix."""
    return np.array(quat_from_rows(np.asarray(m, dtype=np.float64)[:3, :3].tolist()))


def quat_from_rows(rows: Sequence[Sequence[float]]) -> tuple[float, ...]:
    """:func:`quat_from_matrix` of a rotation's three rows of floats, in plain floats."""
    # Plain floats, as look_rotation: heads are built from matrices every frame.
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = (row[:3] for row in rows[:3])
    tr = m00 + m11 + m22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, s / 4]
    else:
        rows = ((m00, m01, m02), (m10, m11, m12), (m20, m21, m22))
        diag = (m00, m11, m22)
        i = diag.index(max(diag))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + diag[i] - diag[j] - diag[k], _EPS))
        q = [0.0, 0.0, 0.0, (rows[k][j] - rows[j][k]) / s]
        q[i] = s / 4
        q[j] = (rows[j][i] + rows[i][j]) / s
        q[k] = (rows[k][i] + rows[i][k]) / s
    n = math.sqrt(sum(c * c for c in q))
    if not n > _EPS:                      # as normalize(): a zero quaternion stays zero
        return (0.0, 0.0, 0.0, 0.0)
    sign = -1.0 if q[3] < 0 else 1.0
    return tuple(sign * c / n for c in q)


def quat_from_axis_angle(axis: ArrayLike, angle: float) -> Array:
    """Quaternion for a right-handed rotation of ``angle`` radians about ``axis``."""
    a = normalize(axis)
    return np.append(a * np.sin(angle / 2.0), np.cos(angle / 2.0))


def quat_multiply(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``), batched ``(..., 4)``."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_slerp(q0: ArrayLike, q1: ArrayLike, t: float) -> Array:
    """Spherical linear interpolation from ``q0`` (t=0) to ``q1`` (t=1), shortest arc."""
    q0, q1 = normalize(q0), normalize(q1)
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        return normalize(q0 + t * (q1 - q0))
    theta = np.arccos(dot)
    return (np.sin((1 - t) * theta) * q0 + np.sin(t * theta) * q1) / np.sin(theta)


def quat_from_ypr_deg(yaw: float, pitch: float, roll: float) -> Array:
    """Head orientation from yaw, pitch, roll in degrees: ``R = Ry(yaw) · Rx(pitch) · Rz(roll)``.

    Positive yaw turns the head left (counter-clockwise seen from above), positive pitch
    looks up, positive roll tilts the head to the left. All zero looks down −Z with +Y up.
    """
    y, p, r = np.radians([yaw, pitch, roll])
    qy = quat_from_axis_angle((0, 1, 0), y)
    qp = quat_from_axis_angle((1, 0, 0), p)
    qr = quat_from_axis_angle((0, 0, 1), r)
    return quat_multiply(qy, quat_multiply(qp, qr))


def quats_from_ypr_deg(ypr: ArrayLike) -> Array:
    """:func:`quat_from_ypr_deg` for a batch: ``(n, 3)`` degrees → ``(n, 4)`` quaternions,
    the product ``Ry · Rx · Rz`` multiplied out (one numpy pass)."""
    half = np.radians(np.asarray(ypr, dtype=np.float64).reshape(-1, 3)) * 0.5
    c, s = np.cos(half), np.sin(half)
    cy, cp, cr = c.T
    sy, sp, sr = s.T
    return np.stack([cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr,
                     cy * cp * sr - sy * sp * cr, cy * cp * cr + sy * sp * sr], axis=-1)


def ypr_deg_from_quat(q: ArrayLike) -> Array:
    """Inverse of :func:`quat_from_ypr_deg`: ``(yaw, pitch, roll)`` in degrees."""
    m = quat_to_matrix(q)
    pitch = np.arcsin(np.clip(-m[1, 2], -1.0, 1.0))
    yaw = np.arctan2(m[0, 2], m[2, 2])
    roll = np.arctan2(m[1, 0], m[1, 1])
    return np.degrees([yaw, pitch, roll])


def look_rotation(forward: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> Array:
    """Rotation ``(3, 3)`` whose columns are the frame's right, up and back (−forward) axes.

    Maps local coordinates (−Z forward) to world. If ``up`` is parallel to ``forward``
    another up is chosen, so the result is always a rotation.
    """
    return np.array(look_rows(np.asarray(forward, np.float64).reshape(3).tolist(),
                              np.asarray(up, np.float64).reshape(3).tolist()))


def look_rows(forward: Sequence[float], up: Sequence[float]) -> tuple[tuple[float, ...], ...]:
    """:func:`look_rotation` of three floats each, in plain floats: its rows."""
    # Plain floats: this runs for the viewer and each beam every frame, and numpy's
    # per-call cost on 3-vectors (np.cross above all) is ~10x the arithmetic.
    fx, fy, fz = (float(c) for c in forward)
    given = (fx, fy, fz)
    m = max(abs(fx), abs(fy), abs(fz))
    if 0.0 < m < math.inf:                     # scaled first: 1e300 does not overflow
        fx, fy, fz = fx / m, fy / m, fz / m
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    if not (_EPS < n * m < math.inf):  # also NaN and inf
        raise ValueError(f"forward must be a finite non-zero vector, got {given}")
    fx, fy, fz = fx / n, fy / n, fz / n
    ux, uy, uz = (float(c) for c in up)
    mu = max(abs(ux), abs(uy), abs(uz))
    if 0.0 < mu < math.inf:
        ux, uy, uz = ux / mu, uy / mu, uz / mu
    rx, ry, rz = fy * uz - fz * uy, fz * ux - fx * uz, fx * uy - fy * ux
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    if r < 1e-9:
        ux, uy, uz = (1.0, 0.0, 0.0) if abs(fx) < 0.9 else (0.0, 0.0, 1.0)
        rx, ry, rz = fy * uz - fz * uy, fz * ux - fx * uz, fx * uy - fy * ux
        r = math.sqrt(rx * rx + ry * ry + rz * rz)
    rx, ry, rz = rx / r, ry / r, rz / r
    return ((rx, ry * fz - rz * fy, -fx),
            (ry, rz * fx - rx * fz, -fy),
            (rz, rx * fy - ry * fx, -fz))


def compose(
    translation: ArrayLike = (0.0, 0.0, 0.0),
    rotation: ArrayLike = (0.0, 0.0, 0.0, 1.0),
    scale: ArrayLike = (1.0, 1.0, 1.0),
) -> Array:
    """4×4 matrix ``T · R · S`` from translation, quaternion rotation and per-axis scale."""
    # Scalar arithmetic: for one matrix it is many times faster than array calls.
    x, y, z, w = np.asarray(rotation, dtype=np.float64).reshape(4).tolist()
    m = max(abs(x), abs(y), abs(z), abs(w))
    if 0.0 < m < math.inf:                     # scaled first: 1e300 does not overflow
        x, y, z, w = x / m, y / m, z / m, w / m
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n * m > _EPS and math.isfinite(n):
        x, y, z, w = x / n, y / n, z / n, w / n
    else:                                      # as normalize(): a zero quaternion stays zero
        x = y = z = w = 0.0
    sx, sy, sz = np.asarray(scale, dtype=np.float64).reshape(3).tolist()
    tx, ty, tz = np.asarray(translation, dtype=np.float64).reshape(3).tolist()
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return np.array([
        [(1 - 2 * (yy + zz)) * sx, 2 * (xy - wz) * sy, 2 * (xz + wy) * sz, tx],
        [2 * (xy + wz) * sx, (1 - 2 * (xx + zz)) * sy, 2 * (yz - wx) * sz, ty],
        [2 * (xz - wy) * sx, 2 * (yz + wx) * sy, (1 - 2 * (xx + yy)) * sz, tz],
        [0.0, 0.0, 0.0, 1.0],
    ])


def rigid_matrix(rotation: ArrayLike, position: ArrayLike) -> Array:
    """4×4 matrix of a ``(3, 3)`` rotation and a ``(3,)`` translation (local to world)."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = position
    return m


def invert_rigid(m: ArrayLike) -> Array:
    """Inverse of a rotation+translation 4×4 matrix (cheaper and exacter than ``inv``)."""
    m = np.asarray(m, dtype=np.float64)
    return invert_rigid_parts(m[:3, :3], m[:3, 3])


def invert_rigid_parts(rotation: Array, position: Array) -> Array:
    """:func:`invert_rigid` of the matrix of ``rotation`` ``(3, 3)`` and ``position``
    ``(3,)`` (:func:`rigid_matrix`), from the parts."""
    r = rotation.T
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = -r @ position
    return out


def frustum(left: float, right: float, bottom: float, top: float,
            near: float, far: float) -> Array:
    """OpenGL ``glFrustum`` projection: an off-axis perspective, clip z in [−w, w].

    ``left..top`` are the window edges on the near plane, in eye space.
    """
    if not (0 < near < far) or right == left or top == bottom:
        raise ValueError(f"bad frustum: l={left} r={right} b={bottom} t={top} n={near} f={far}")
    m = np.zeros((4, 4))
    m[0, 0] = 2 * near / (right - left)
    m[1, 1] = 2 * near / (top - bottom)
    m[0, 2] = (right + left) / (right - left)
    m[1, 2] = (top + bottom) / (top - bottom)
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2 * far * near / (far - near)
    m[3, 2] = -1.0
    return m


def boxes_in_frustum(corners: ArrayLike, clip_from_world: ArrayLike) -> NDArray[np.bool_]:
    """Which boxes may reach the view volume: ``corners`` ``(M, 8, 3)`` are each box's
    world corners, ``clip_from_world`` the ``projection @ view`` matrix (clip z in [−w, w]),
    or a stack ``(V, 4, 4)`` of them (then ``(V, M)``: every view in one pass).

    A box is out when all its corners lie beyond one of the six clip planes (``x > w``,
    ``x < −w``, and so on): the box is their convex hull, so it is beyond that plane too.
    Conservative (a box near a frustum corner may be kept), never drops a visible box.
    """
    c = np.asarray(corners, np.float64)
    if c.shape[-2:] != (8, 3):
        raise ValueError(f"boxes_in_frustum: corners must be (M, 8, 3), got {c.shape}")
    return homogeneous_boxes_in_frustum(homogeneous_corners(c), clip_from_world)


def homogeneous_corners(corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """Box corners ``(M, 8, 3)`` as the ``(4, M·8)`` homogeneous columns that
    :func:`homogeneous_boxes_in_frustum` takes (a renderer keeps them per scene)."""
    h = np.ones((4, len(corners) * 8))
    h[:3] = corners.reshape(-1, 3).T
    return h


def homogeneous_boxes_in_frustum(corners: NDArray[np.float64],
                                 clip_from_world: ArrayLike) -> NDArray[np.bool_]:
    """:func:`boxes_in_frustum` of :func:`homogeneous_corners` ``(4, M·8)``: every
    plane of every view in one product, the planes ``−x``, ``−y``, ``−z`` as negated rows
    (``x < −w`` ⇔ ``−x > w``, exactly), so one comparison tests all six."""
    m = np.asarray(clip_from_world, np.float64)
    planes = _PLANES @ m                                         # (…, 7, 4): ±x ±y ±z, w
    h = (planes.reshape(-1, 4) @ corners).reshape(*planes.shape[:-1], -1)
    # A box's 8 corners' flags are 8 consecutive bytes: all beyond ⇔ as one uint64, 1 in
    # each byte (short reductions are numpy's slowest steps).
    out = (h[..., :6, :] > h[..., 6:, :]).view(np.uint64) == _EIGHT_TRUE   # (…, 6, M)
    return ~out.any(axis=-2)


#: The rows of a clip matrix that :func:`homogeneous_boxes_in_frustum` tests: x, y, z,
#: −x, −y, −z and w.
_PLANES = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0],
                    [0, 0, -1, 0], [0, 0, 0, 1]], np.float64)


#: Eight numpy ``True`` bytes read as one little- or big-endian ``uint64``.
_EIGHT_TRUE = np.frombuffer(bytes([1] * 8), np.uint64)[0]


def transform_points(m: ArrayLike, p: ArrayLike) -> Array:
    """Apply a 4×4 affine matrix to points ``(..., 3)``."""
    m, p = np.asarray(m, dtype=np.float64), np.asarray(p, dtype=np.float64)
    return p @ m[:3, :3].T + m[:3, 3]


def gl_bytes(m: ArrayLike) -> bytes:
    """A matrix as the column-major float32 bytes that a GLSL ``mat4`` uniform expects."""
    return np.asarray(m, dtype=np.float32).tobytes(order="F")


def gl_bytes_each(ms: ArrayLike) -> list[bytes]:
    """:func:`gl_bytes` of each matrix of a stack ``(N, k, k)``, converted in one step."""
    a = np.ascontiguousarray(np.asarray(ms, dtype=np.float32).transpose(0, 2, 1))
    return [m.tobytes() for m in a]
