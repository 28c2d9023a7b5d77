"""Triangle meshes: procedural primitives and files loaded through trimesh.

Conventions: right-handed, +Y up, metres; triangles wind counter-clockwise seen from the
side their normals point to (OpenGL front faces). Arrays are float32 positions and normals
``(V, 3)``, uint32 indices ``(F, 3)`` and optional float32 texture coordinates ``(V, 2)``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(eq=False)
class Mesh:
    """An indexed triangle mesh with per-vertex normals (and optional UVs).

    A mesh is treated as immutable once drawn: the renderer caches its GPU buffers by
    identity, so build a new ``Mesh`` (e.g. with :meth:`transformed`) instead of editing
    arrays in place.
    """

    positions: NDArray[np.float32]
    normals: NDArray[np.float32]
    indices: NDArray[np.uint32]
    uvs: NDArray[np.float32] | None = None

    def __post_init__(self) -> None:
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float32).reshape(-1, 3)
        self.normals = np.ascontiguousarray(self.normals, dtype=np.float32).reshape(-1, 3)
        idx = np.asarray(self.indices)
        if idx.size and (not np.issubdtype(idx.dtype, np.integer) and
                         not np.all(idx == np.round(idx))):
            raise ValueError("mesh: indices must be integers")
        self.indices = np.ascontiguousarray(idx, dtype=np.int64).reshape(-1, 3)
        v = self.positions.shape[0]
        if self.normals.shape[0] != v:
            raise ValueError(f"mesh: normals has {self.normals.shape[0]} rows, positions {v}")
        if self.uvs is not None:
            self.uvs = np.ascontiguousarray(self.uvs, dtype=np.float32).reshape(-1, 2)
            if self.uvs.shape[0] != v:
                raise ValueError(f"mesh: uvs has {self.uvs.shape[0]} rows, positions {v}")
            if not np.all(np.isfinite(self.uvs)):
                raise ValueError("mesh: uvs must be finite")
        if not np.all(np.isfinite(self.positions)):
            raise ValueError("mesh: positions must be finite")
        if not np.all(np.isfinite(self.normals)):
            raise ValueError("mesh: normals must be finite")
        if self.indices.size and (self.indices.min() < 0 or self.indices.max() >= v):
            raise ValueError(f"mesh: indices must lie in [0, {v}), got "
                             f"[{self.indices.min()}, {self.indices.max()}]")
        self.indices = self.indices.astype(np.uint32)

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def triangle_count(self) -> int:
        return int(self.indices.shape[0])

    def bounds(self) -> NDArray[np.float64]:
        """Axis-aligned bounds ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` (mesh frame)."""
        if self.vertex_count == 0:
            return np.zeros((2, 3))
        p = self.positions.astype(np.float64)
        return np.stack([p.min(axis=0), p.max(axis=0)])

    def transformed(self, matrix: ArrayLike) -> Mesh:
        """A new mesh with ``matrix`` (4×4, column vectors) applied.

        Normals go through the inverse transpose and are renormalised; a mirroring matrix
        (negative determinant) also flips the winding so front faces stay front.
        """
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError("Mesh.transformed: matrix must be a finite 4×4 array")
        lin = m[:3, :3]
        det = float(np.linalg.det(lin))
        if abs(det) < 1e-15:
            raise ValueError("Mesh.transformed: matrix is singular")
        p = self.positions.astype(np.float64) @ lin.T + m[:3, 3]
        n = self.normals.astype(np.float64) @ np.linalg.inv(lin)  # (inv(lin).T @ n.T).T
        n = _unit_rows(n)
        idx = self.indices[:, ::-1] if det < 0 else self.indices
        uvs = None if self.uvs is None else self.uvs.copy()
        return Mesh(p, n, idx.copy(), uvs)


def _unit_rows(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-20)


def _check_positive(value: float, name: str, what: str) -> float:
    x = float(value)
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{what}: {name} must be finite and > 0, got {value!r}")
    return x


def _check_count(value: int, name: str, what: str, minimum: int) -> int:
    if int(value) != value or int(value) < minimum:
        raise ValueError(f"{what}: {name} must be an integer ≥ {minimum}, got {value!r}")
    return int(value)


def _grid_indices(cols: int, rows: int) -> NDArray[np.int64]:
    """Two CCW triangles per cell of a (rows+1)×(cols+1) vertex grid laid out row-major."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (i * (cols + 1) + j).ravel()
    b, c, d = a + 1, a + cols + 1, a + cols + 2
    return np.stack([np.stack([a, c, b], 1), np.stack([b, c, d], 1)], 1).reshape(-1, 3)


def plane(width: float = 1.0, depth: float = 1.0, *, subdivisions: int = 1) -> Mesh:
    """A ``width`` (X) × ``depth`` (Z) plane centred at the origin, normal +Y.

    ``subdivisions`` cells along each side (more cells, finer per-vertex work).
    UV (0, 0) is at (−x, −z).
    """
    w = _check_positive(width, "width", "plane")
    d = _check_positive(depth, "depth", "plane")
    s = _check_count(subdivisions, "subdivisions", "plane", 1)
    u = np.linspace(0.0, 1.0, s + 1)
    uu, vv = np.meshgrid(u, u, indexing="xy")  # rows along z, columns along x
    pos = np.stack([(uu - 0.5) * w, np.zeros_like(uu), (vv - 0.5) * d], -1).reshape(-1, 3)
    nrm = np.tile([0.0, 1.0, 0.0], (pos.shape[0], 1))
    # Rows run toward +Z, columns toward +X: (a, c, b) is CCW seen from +Y.
    idx = _grid_indices(s, s)
    uvs = np.stack([uu, vv], -1).reshape(-1, 2)
    return Mesh(pos, nrm, idx, uvs)


def box(size: ArrayLike = (1.0, 1.0, 1.0)) -> Mesh:
    """An axis-aligned box centred at the origin with flat normals (24 vertices)."""
    try:
        sx, sy, sz = (float(x) for x in np.asarray(size, dtype=np.float64).reshape(3))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"box: size must be 3 numbers, got {size!r}") from exc
    for name, x in zip("xyz", (sx, sy, sz), strict=True):
        _check_positive(x, f"size.{name}", "box")
    h = np.array([sx, sy, sz]) / 2
    pos, nrm, uvs, idx = [], [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            # Tangent frame (t, b) with t × b = n, so (0,1,2),(0,2,3) wind CCW about n.
            t = np.zeros(3)
            t[(axis + 1) % 3] = 1.0
            b = np.cross(n, t)
            base = len(pos)
            for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append((n + cu * t + cv * b) * h)
                nrm.append(n)
                uvs.append(((cu + 1) / 2, (cv + 1) / 2))
            idx += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return Mesh(np.array(pos), np.array(nrm), np.array(idx), np.array(uvs))


def sphere(radius: float = 1.0, *, segments: int = 32, rings: int = 16) -> Mesh:
    """A UV sphere centred at the origin, smooth normals, poles on ±Y."""
    r = _check_positive(radius, "radius", "sphere")
    seg = _check_count(segments, "segments", "sphere", 3)
    rng = _check_count(rings, "rings", "sphere", 2)
    theta = np.linspace(0.0, math.pi, rng + 1)          # from +Y down to −Y
    phi = np.linspace(0.0, 2 * math.pi, seg + 1)        # seam duplicated for UVs
    t, p = np.meshgrid(theta, phi, indexing="ij")
    # phi grows from +Z toward +X, so columns go right-to-left seen from outside; the grid
    # triangles (a, c, b) then face outward.
    n = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], -1).reshape(-1, 3)
    uvs = np.stack([p / (2 * math.pi), 1.0 - t / math.pi], -1).reshape(-1, 2)
    idx = _grid_indices(seg, rng)
    # Drop the zero-area triangles that touch the poles.
    pos = n * r
    tri = pos[idx]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return Mesh(pos, n, idx[area > 1e-12 * r * r], uvs)


def _ring(radius: float, y: float, seg: int) -> NDArray[np.float64]:
    a = np.linspace(0.0, 2 * math.pi, seg + 1)
    return np.stack([radius * np.sin(a), np.full_like(a, y), radius * np.cos(a)], -1)


def _disc(radius: float, y: float, seg: int, up: bool) -> Mesh:
    rim = _ring(radius, y, seg)[:-1]
    pos = np.vstack([[0.0, y, 0.0], rim])
    nrm = np.tile([0.0, 1.0 if up else -1.0, 0.0], (seg + 1, 1))
    k = np.arange(seg)
    a, b = 1 + k, 1 + (k + 1) % seg
    # Rim angle grows from +Z toward +X, i.e. clockwise seen from +Y.
    idx = np.stack([np.zeros(seg, int), a, b] if up else [np.zeros(seg, int), b, a], 1)
    uvs = 0.5 + 0.5 * np.stack([pos[:, 0], pos[:, 2]], 1) / radius
    return Mesh(pos, nrm, idx, uvs)


def _side(r_bottom: float, r_top: float, height: float, seg: int) -> Mesh:
    y0, y1 = -height / 2, height / 2
    bottom, top = _ring(r_bottom, y0, seg), _ring(r_top, y1, seg)
    # Smooth outward normals of the (truncated) cone's side: slope from the radius change.
    a = np.linspace(0.0, 2 * math.pi, seg + 1)
    slope = (r_bottom - r_top) / height
    n = _unit_rows(np.stack([np.sin(a), np.full_like(a, slope), np.cos(a)], -1))
    pos = np.vstack([bottom, top])
    nrm = np.vstack([n, n])
    u = a / (2 * math.pi)
    uvs = np.vstack([np.stack([u, np.zeros_like(u)], 1), np.stack([u, np.ones_like(u)], 1)])
    k = np.arange(seg)
    b0, b1, t0, t1 = k, k + 1, seg + 1 + k, seg + 2 + k
    idx = np.vstack([np.stack([b0, b1, t1], 1), np.stack([b0, t1, t0], 1)])
    if r_top == 0:  # apex: keep one triangle per segment, with its own apex normal
        idx = np.stack([b0, b1, t0], 1)
        mid = 0.5 * (n[:-1] + n[1:])
        nrm[seg + 1 + k] = _unit_rows(mid)
    return Mesh(pos, nrm, idx, uvs)


def cylinder(radius: float = 0.5, height: float = 1.0, *, segments: int = 32,
             caps: bool = True) -> Mesh:
    """A cylinder about +Y, centred at the origin, smooth side normals, flat caps."""
    r = _check_positive(radius, "radius", "cylinder")
    h = _check_positive(height, "height", "cylinder")
    seg = _check_count(segments, "segments", "cylinder", 3)
    parts = [_side(r, r, h, seg)]
    if caps:
        parts += [_disc(r, h / 2, seg, True), _disc(r, -h / 2, seg, False)]
    return merge(parts)


def cone(radius: float = 0.5, height: float = 1.0, *, segments: int = 32,
         caps: bool = True) -> Mesh:
    """A cone about +Y, centred at the origin (base at −h/2, apex at +h/2)."""
    r = _check_positive(radius, "radius", "cone")
    h = _check_positive(height, "height", "cone")
    seg = _check_count(segments, "segments", "cone", 3)
    parts = [_side(r, 0.0, h, seg)]
    if caps:
        parts.append(_disc(r, -h / 2, seg, False))
    return merge(parts)


def merge(meshes: Sequence[Mesh]) -> Mesh:
    """One mesh holding all of ``meshes`` (UVs kept only if every mesh has them)."""
    meshes = list(meshes)
    if not meshes:
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), np.uint32))
    for i, m in enumerate(meshes):
        if not isinstance(m, Mesh):
            raise ValueError(f"merge: item {i} is {type(m).__name__}, not a Mesh")
    offsets = np.cumsum([0] + [m.vertex_count for m in meshes[:-1]])
    idx = np.vstack([m.indices.astype(np.int64) + o for m, o in zip(meshes, offsets,
                                                                       strict=True)])
    uvs = None
    if all(m.uvs is not None for m in meshes):
        uvs = np.vstack([m.uvs for m in meshes])
    return Mesh(np.vstack([m.positions for m in meshes]),
                np.vstack([m.normals for m in meshes]), idx, uvs)


class _SparseFallbackFilter(logging.Filter):
    """Drops trimesh's "unable to use sparse matrix, falling back!" warning: for a file
    without normals it computes them with scipy if it can, and otherwise (scipy is not a
    dependency here) logs that warning with a full traceback before computing the same
    normals in a loop. The user would see a traceback on a load that worked."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith("unable to use sparse matrix")


_SPARSE_FALLBACK = _SparseFallbackFilter()


def from_trimesh(tm) -> Mesh:  # noqa: ANN001 - trimesh.Trimesh
    """Convert a ``trimesh.Trimesh`` (its vertex normals, and UVs when it has them)."""
    import trimesh.geometry

    emitter = getattr(trimesh.geometry, "log", None)     # the logger that warns
    if isinstance(emitter, logging.Logger):
        emitter.addFilter(_SPARSE_FALLBACK)               # idempotent
    uvs = None
    visual = getattr(tm, "visual", None)
    uv = getattr(visual, "uv", None)
    if uv is not None and len(uv) == len(tm.vertices):
        uvs = np.asarray(uv)
    return Mesh(np.asarray(tm.vertices), np.asarray(tm.vertex_normals),
                np.asarray(tm.faces), uvs)


def load_mesh(path: str | PathLike[str]) -> Mesh:
    """Load a glTF/GLB/OBJ/PLY/STL file through trimesh as one mesh (scene nodes baked in)."""
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except FileNotFoundError:
        raise
    except Exception as exc:  # trimesh raises many kinds for malformed files
        raise ValueError(f"load_mesh: cannot read {path}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError(f"load_mesh: {path} holds no triangles")
    return from_trimesh(loaded)
