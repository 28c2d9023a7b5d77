"""Per-tile light lists: which positional lights the lit pass evaluates where.

The image is cut into square tiles of ``tile`` pixels in window coordinates (origin at
the bottom left, as ``gl_FragCoord``). For each tile ``j`` and positional light ``i`` an
upper bound ``U_ij`` of the light's contribution to any colour channel of any pixel in
the tile is computed, in the eye's space:

    U_ij = B_ij · att_i(d_ij) · reach_ij

- ``B_ij`` bounds the bracket ``a_m·a_i + (n·l)⁺·d_m·d_i + f·(n·h)⁺^s·s_m·s_i``: over the
  channels and the materials drawn (:func:`bracket_bounds`), or, with
  :func:`tile_surfaces`, the materials of the nodes whose screen rectangle covers the
  tile (0 where none does); on tiles that only flat nodes with one normal can cover,
  with a depth range, ``(n·l)⁺ ≤ (largest height of the light above the tile's
  points) / d_ij``. The spot factor is ≤ 1.
- ``att_i(d) = 1 / (kc + kl·d + kq·d²)`` falls with ``d``, and ``d_ij`` is a lower bound
  of the distance from the light to any point seen through the tile: every such point
  lies inside the tile's four side planes (through the eye) and, with a depth pre-pass,
  between its nearest and farthest depth, so it is at least as far from the light as
  the light is outside the farthest of those planes.
- ``reach_ij = 0`` for a spot whose cone, truncated at a length ``L_i`` and cut to the
  tile's depth range, has no point inside the tile's side planes (the spot factor is
  exactly 0 off the cone). ``L_i`` is either beyond anything visible (``|p_i|`` plus
  twice the farthest point of the view frustum: then nothing is lost), or the distance
  where ``B_i·att_i`` has fallen to a small part of the budget; the part of the cone
  beyond ``L_i`` is then still counted, as ``B_i·att_i(max(L_i, d_ij))``.

Per tile the lights are left out smallest bound first while the **sum** of the bounds
left out stays ≤ ``error``. So at every pixel the lit colour (each channel, before the
LDR clamp and the texture, which can only shrink a difference) differs from evaluating
every light by at most ``error``. With ``error = 0`` only lights that contribute exactly
nothing (spots off their cone, lights with a zero bracket) are left out.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..scene.material import Material
from .lightpack import LightPack

Array = NDArray[np.float64]

#: Part of the error budget that the truncated end of all spot cones may use together.
_TRUNCATION_SHARE = 1.0 / 16.0
#: Slack (metres, plus a relative part) for float32 positions in the shader.
_GEOMETRIC_SLACK = 1e-4
_RELATIVE_SLACK = 1e-5
#: Cosine slack for the spot cone test (float32 ``cs >= cos(cutoff)`` at the boundary).
_COS_SLACK = 1e-4


@dataclass
class TileLists:
    """Light lists of one eye's image.

    Attributes
    ----------
    tile : tile edge, pixels.
    tiles_x, tiles_y : tiles across and up (row 0 at the bottom of the image).
    first_slot : Lights-block slot of the first positional light (the directional
        lights come before it).
    counts : ``(tiles_y, tiles_x)`` number of lights in each tile's list.
    keep : ``(tiles_y, tiles_x, N)`` whether positional light ``k`` (block slot
        ``first_slot + k``) is in the tile's list.
    bounds : ``(tiles_y, tiles_x, N)`` the bound ``U`` of each positional light there.
    error : the budget: the bounds left out of a tile sum to at most this.
    """

    tile: int
    tiles_x: int
    tiles_y: int
    first_slot: int
    counts: NDArray[np.int64]
    keep: NDArray[np.bool_]
    bounds: Array
    error: float

    @property
    def slots(self) -> NDArray[np.int64]:
        """``(tiles_y, tiles_x, N)`` the lists: block slots of positional lights,
        ascending; only the first ``counts`` entries of a tile are meaningful."""
        n = self.keep.shape[2]
        keep = self.keep.reshape(-1, n)
        counts = self.counts.ravel()
        tile_of, light_of = np.nonzero(keep)                 # row-major: ascending lights
        place = np.arange(len(tile_of)) - np.repeat(np.cumsum(counts) - counts, counts)
        lists = np.zeros(keep.shape, np.int64)
        lists[tile_of, place] = light_of + self.first_slot
        return lists.reshape(self.keep.shape)

    def left_out_bound(self) -> Array:
        """``(tiles_y, tiles_x)`` the sum of the bounds of the lights left out."""
        return np.where(self.keep, 0.0, self.bounds).sum(axis=2)

    def block_words(self) -> NDArray[np.uint32]:
        """The lists as ``shaders/lit.frag``'s ``Tiles`` block reads them: 16-bit halves
        in ``uint32`` words; word ``t`` (tile ``t = row · tiles_x + column``) is
        ``count | first << 16``, halves ``first … first + count − 1`` are the tile's block
        slots. Padded to whole ``uvec4``."""
        n_tiles = self.tiles_x * self.tiles_y
        counts = self.counts.ravel()
        _, light = np.nonzero(self.keep.reshape(n_tiles, -1))   # tile by tile, ascending
        halves = np.zeros((2 * n_tiles + len(light) + 7) & ~7, np.uint32)
        halves[0:2 * n_tiles:2] = counts
        halves[1:2 * n_tiles:2] = 2 * n_tiles + np.cumsum(counts) - counts
        halves[2 * n_tiles:2 * n_tiles + len(light)] = light + self.first_slot
        if len(halves) > 0x10000:
            raise ValueError(f"{len(halves)} list entries do not fit 16-bit offsets")
        return halves[0::2] | halves[1::2] << 16


@dataclass
class TileSurfaces:
    """What the mesh nodes may draw in each tile (from their bounding boxes on screen).

    Attributes
    ----------
    ambient, diffuse, specular : ``(tiles_y, tiles_x, 3)`` the largest material colours
        among the nodes whose screen rectangle covers the tile.
    normal : ``(tiles_y, tiles_x, 3)`` eye-space unit normal where ``flat``.
    flat : ``(tiles_y, tiles_x)`` every node that may cover the tile is flat (one normal
        for the whole mesh) with this same normal — a floor or a wall.
    covered : ``(tiles_y, tiles_x)`` some node may draw there.
    """

    ambient: Array
    diffuse: Array
    specular: Array
    normal: Array
    flat: NDArray[np.bool_]
    covered: NDArray[np.bool_]


def tile_surfaces(nodes: Sequence[tuple[Array, Material, Array | None]], view: Array,
                  projection: Array, width: int, height: int, tile: int) -> TileSurfaces:
    """Per tile, the materials and (for flat meshes) the normal that can appear there.

    ``nodes`` holds per mesh node ``(corners, material, normal)``: the 8 world corners of
    its bounding box, its material, and its world unit normal if every vertex normal of
    the mesh is the same (else ``None``). Each box is bounded in eye space, cut at the
    near plane (nothing nearer is drawn) and projected.
    """
    tiles_x, tiles_y = -(-width // tile), -(-height // tile)
    shape = (tiles_y, tiles_x)
    mats = np.zeros((*shape, 9))        # ambient, diffuse, specular: one maximum per node
    normal = np.zeros((*shape, 3))
    flat = np.ones(shape, bool)
    count = np.zeros(shape, np.int64)
    if nodes:
        proj = np.asarray(projection, np.float64)
        view = np.asarray(view, np.float64)
        eye = np.stack([c for c, _, _ in nodes]) @ view[:3, :3].T + view[:3, 3]  # (M, 8, 3)
        box_lo, box_hi = eye.min(axis=1), eye.max(axis=1)
        near = _near_distance(proj)
        box_hi[:, 2] = np.minimum(box_hi[:, 2], -near)
        ahead = box_lo[:, 2] <= box_hi[:, 2]          # some part beyond the near plane
        sel = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        both = np.stack([box_lo, box_hi], axis=1)                           # (M, 2, 3)
        pts = np.stack([both[:, sel[:, a], a] for a in range(3)], -1)       # (M, 8, 3)
        h = np.concatenate([pts, np.ones((*pts.shape[:2], 1))], -1) @ proj.T
        ndc = h[..., :2] / np.maximum(h[..., 3:], 1e-12)
        lo = np.where(ahead[:, None], ndc.min(axis=1), 2.0)
        hi = np.where(ahead[:, None], ndc.max(axis=1), -2.0)
        px_lo = (lo + 1.0) * 0.5 * np.array([width, height])
        px_hi = (hi + 1.0) * 0.5 * np.array([width, height])
        t_lo = np.clip(np.floor(px_lo / tile).astype(np.int64), 0, [tiles_x, tiles_y])
        t_hi = np.clip(np.floor(px_hi / tile).astype(np.int64) + 1, 0, [tiles_x, tiles_y])
        rot = np.asarray(view, np.float64)[:3, :3]
        for (_, mat, nrm), (c0, r0), (c1, r1) in zip(nodes, t_lo.tolist(), t_hi.tolist(),
                                                     strict=True):
            if c1 <= c0 or r1 <= r0:
                continue
            block = (slice(r0, r1), slice(c0, c1))
            cols = np.array((*mat.ambient, *mat.diffuse, *mat.specular), np.float64)
            np.maximum(mats[block], cols, out=mats[block])
            if nrm is None:
                flat[block] = False
            else:
                n_eye = rot @ np.asarray(nrm, np.float64)
                fresh = count[block] == 0
                normal[block] = np.where(fresh[..., None], n_eye, normal[block])
                same = np.abs(normal[block] - n_eye).max(axis=-1) <= 1e-6
                flat[block] &= same
            count[block] += 1
    covered = count > 0
    return TileSurfaces(mats[..., 0:3], mats[..., 3:6], mats[..., 6:9], normal, flat & covered,
                        covered)


def bracket_bounds(pack: LightPack, materials: Iterable[Material]) -> Array:
    """``(N,)`` per light of ``pack``: the largest ``a_m·a_i + d_m·d_i + s_m·s_i`` over the
    three channels and the ``materials`` (an upper bound of the lighting bracket, since
    ``(n·l)⁺ ≤ 1`` and ``(n·h)⁺^s ≤ 1``). 0 for every light when there are no materials."""
    mats = list(materials)
    if not mats or len(pack) == 0:
        return np.zeros(len(pack))
    am = np.array([m.ambient for m in mats])
    dsm = np.array([m.diffuse for m in mats]) + np.array([m.specular for m in mats])
    b = am[:, None, :] * pack.ambient[None] + dsm[:, None, :] * pack.diffuse[None]
    return b.max(axis=(0, 2))


def _normalised(planes: Array) -> Array:
    return planes / np.linalg.norm(planes[..., :3], axis=-1, keepdims=True)


def _edges(pixels: int, tile: int) -> Array:
    """NDC coordinates of the tile edges along one axis (``tiles + 1`` values)."""
    return 2.0 * np.minimum(np.arange(-(-pixels // tile) + 1) * tile, pixels) / pixels - 1.0


def _near_distance(projection: Array) -> float:
    """Distance of the near plane of a perspective projection (eye space, metres)."""
    p22, p23 = projection[2, 2], projection[2, 3]
    return float(p23 / (p22 - 1.0))


def _side_planes(projection: Array, width: int, height: int, tile: int
                 ) -> tuple[Array, Array, Array, Array]:
    """Inward planes ``(a, b, c, d)`` (``a·x + b·y + c·z + d ≥ 0`` inside, unit normal) of
    the tiles' columns (left, right: ``(tiles_x, 4)``) and rows (bottom, top)."""
    p = np.asarray(projection, np.float64)
    nx, ny = _edges(width, tile), _edges(height, tile)
    left = p[0][None] - nx[:-1, None] * p[3][None]
    right = nx[1:, None] * p[3][None] - p[0][None]
    bottom = p[1][None] - ny[:-1, None] * p[3][None]
    top = ny[1:, None] * p[3][None] - p[1][None]
    return _normalised(left), _normalised(right), _normalised(bottom), _normalised(top)


def _attenuation(k: Array, d: Array) -> Array:
    """``1 / (kc + kl·d + kq·d²)`` with ``k`` ``(N, 3)`` broadcast against ``d``."""
    shape = (-1,) + (1,) * (d.ndim - 1)
    kc, kl, kq = (k[:, j].reshape(shape) for j in range(3))
    with np.errstate(divide="ignore"):
        return 1.0 / (kc + d * (kl + d * kq))


def _reach_distance(bound: Array, k: Array, level: float) -> Array:
    """Distance beyond which ``bound · att`` is ≤ ``level`` (``inf`` if never)."""
    kc, kl, kq = k[:, 0], k[:, 1], k[:, 2]
    need = np.where(bound > 0, bound / level if level > 0 else np.inf, 0.0) - kc
    with np.errstate(invalid="ignore", divide="ignore"):
        quad = (-kl + np.sqrt(kl * kl + 4.0 * kq * np.maximum(need, 0.0))) / (2.0 * kq)
        lin = np.maximum(need, 0.0) / kl
    d = np.where(kq > 0, quad, np.where(kl > 0, lin, np.inf))
    return np.where(need <= 0, 0.0, np.nan_to_num(d, nan=np.inf, posinf=np.inf))


def _tile_brackets(surfaces: TileSurfaces, pack: LightPack, rows: NDArray[np.intp],
                   p: Array, dist: Array, projection: Array, edges_x: Array, edges_y: Array,
                   depth: tuple[Array, Array] | None) -> Array:
    """``(N, tiles_y, tiles_x)`` bound of the bracket with each tile's materials; on flat
    tiles with a depth range, ``(n·l)⁺ ≤ max(n·(p − x)) / d`` over the tile's points x
    (``edges_x``, ``edges_y``: NDC coordinates of the tiles' edges)."""
    col, amb = pack.diffuse[rows], pack.ambient[rows]
    ndl = lit = None
    if depth is not None and surfaces.flat.any():
        # Unit-depth rays through the tile corners (eye space, z = −1).
        inv = np.linalg.inv(np.asarray(projection, np.float64))
        gx, gy = np.meshgrid(edges_x, edges_y)
        e = np.stack([gx, gy, np.zeros_like(gx), np.ones_like(gx)], -1) @ inv.T
        e = e[..., :3] / e[..., 3:]
        rays = e / -e[..., 2:3]
        nr = surfaces.normal
        near, far = depth
        low = np.full(nr.shape[:2], np.inf)                                # min n·x
        for a in (0, 1):
            for c in (0, 1):
                v = np.einsum("ijk,ijk->ij", nr, rays[a:a + nr.shape[0], c:c + nr.shape[1]])
                low = np.minimum(low, np.minimum(near * v, far * v))
        # Off flat tiles the height is +inf: (n·l)⁺ ≤ 1 there and the light counts as lit.
        low = np.where(surfaces.flat, low - 1e-4, -np.inf)
        height_above = np.einsum("ijk,nk->nij", nr, p)
        height_above -= low[None]
        height_above += 1e-5 * np.linalg.norm(p, axis=1)[:, None, None]
        # (n·l)⁺ ≤ min(1, height / d); a light below the plane (height ≤ 0) has n·l ≤ 0
        # at every point of the tile, so no diffuse and no specular term (0/0 → 0).
        with np.errstate(divide="ignore", invalid="ignore"):
            ndl = np.divide(height_above, dist)
        np.fmax(ndl, 0.0, out=ndl)
        np.minimum(ndl, 1.0, out=ndl)
        if (surfaces.specular[surfaces.flat] > 0).any():
            lit = height_above > 0
    spec = bool(surfaces.specular.any())
    b = np.zeros(dist.shape)
    # Material colours are 0 where no node can draw, so b is 0 there (ndl, lit ≤ 1).
    for c in range(3):
        term = np.multiply.outer(col[:, c], surfaces.diffuse[..., c])
        if ndl is not None:
            term *= ndl
        if spec:
            s = np.multiply.outer(col[:, c], surfaces.specular[..., c])
            if lit is not None:
                s *= lit
            term += s
        if amb[:, c].any():
            term += np.multiply.outer(amb[:, c], surfaces.ambient[..., c])
        np.maximum(b, term, out=b)
    return b


def _off_cone(p: Array, axis: Array, tan_half: Array, length: Array, slack: Array,
              sides: tuple[Array, Array, Array, Array],
              depth: tuple[Array, Array] | None) -> NDArray[np.bool_]:
    """``(N, tiles_y, tiles_x)``: the spot cone (apex ``p``, unit ``axis``, truncated at
    ``length``) has no point inside the tile's side planes (and depth range)."""
    n = len(p)
    t_lo, t_hi = np.zeros((n, 1, 1)), length[:, None, None]
    if depth is not None:
        # Depth along the cone at axial distance t lies in [q + t·dn, q + t·up]; keep
        # the t where that meets the tile's depth range.
        q = -p[:, 2][:, None, None]
        rate = -axis[:, 2]
        spread = tan_half * np.sqrt(np.maximum(0.0, 1.0 - axis[:, 2] ** 2))
        up, dn = (rate + spread)[:, None, None], (rate - spread)[:, None, None]
        zn = depth[0][None] - slack[:, None, None]
        zf = depth[1][None] + slack[:, None, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            r1, r2 = (zn - q) / up, (zf - q) / dn
        lo1 = np.where(up > 0, r1, np.where(q >= zn, 0.0, np.where(up < 0, 0.0, np.inf)))
        hi1 = np.where(up < 0, r1, np.inf)
        lo2 = np.where(dn < 0, r2, np.where((dn == 0) & (q > zf), np.inf, 0.0))
        hi2 = np.where(dn > 0, r2, np.inf)
        t_lo = np.maximum(np.maximum(lo1, lo2), 0.0)
        t_hi = np.minimum(np.minimum(hi1, hi2), t_hi)
    off = t_lo > t_hi
    for planes, columns in zip(sides, (True, True, False, False), strict=True):
        # The piece of cone between t_lo and t_hi is the hull of two discs; its maximum
        # over a plane lies on one of their rims.
        s_apex = p @ planes[:, :3].T + planes[:, 3][None]          # (N, P)
        na = axis @ planes[:, :3].T
        grow = na + tan_half[:, None] * np.sqrt(np.maximum(0.0, 1.0 - na * na))
        s_apex, grow = ((s_apex[:, None, :], grow[:, None, :]) if columns
                        else (s_apex[:, :, None], grow[:, :, None]))
        # top = s_apex + max(t_lo·grow, t_hi·grow): the far end where the cone grows
        # towards the plane's inside, the near end where it shrinks.
        with np.errstate(invalid="ignore"):  # inf · 0 where the range is empty anyway
            top = np.where(grow >= 0, t_hi, t_lo)
            top *= grow
        top += s_apex
        off = off | (top < -slack[:, None, None])
    return off


def tile_light_lists(pack: LightPack, view: Array, projection: Array, width: int,
                     height: int, *, tile: int, error: float, bracket: Array,
                     cull: bool = True, depth: Array | None = None,
                     surfaces: TileSurfaces | None = None) -> TileLists:
    """The tile lists of one eye (see the module docstring for the bound).

    Parameters
    ----------
    pack : this frame's lights (world coordinates).
    view, projection : the eye's 4×4 matrices (world → eye, eye → clip).
    width, height : image size, pixels.
    tile : tile edge, pixels.
    error : budget per tile, linear colour units per channel (≥ 0).
    bracket : ``(len(pack),)`` from :func:`bracket_bounds`.
    cull : ``False`` keeps every positional light in every tile (bounds still computed).
    depth : optional ``(tiles_y, tiles_x, 2)``: the nearest and farthest eye-space depth
        (``−z``, metres) of the fragments drawn in each tile (from a depth pre-pass);
        ``near > far`` marks a tile with no fragments. Points seen through a tile then
        also lie between those two planes, which tightens every bound.
    surfaces : optional :func:`tile_surfaces`: the bracket is then bounded per tile with
        the materials that can appear there, nothing is lit where no node can draw, and
        on flat tiles (with ``depth``) ``n·l`` is bounded by the light's height above
        the surface over its distance.
    """
    if not (np.isfinite(error) and error >= 0):
        raise ValueError(f"tile_light_lists: error must be finite and ≥ 0, got {error!r}")
    tiles_x, tiles_y = -(-width // tile), -(-height // tile)
    rows = np.flatnonzero(pack.positional)
    n_dir = len(pack) - len(rows)
    n = len(rows)
    view = np.asarray(view, np.float64)
    rot, trans = view[:3, :3], view[:3, 3]
    p = pack.position[rows] @ rot.T + trans
    axis = pack.direction[rows] @ rot.T
    k = pack.attenuation[rows]
    b = np.asarray(bracket, np.float64)[rows]
    # With a depth range, only the window of rows and columns holding drawn tiles is
    # computed (nothing is lit elsewhere): the sky above a horizon costs nothing.
    r0, r1, c0, c1 = 0, tiles_y, 0, tiles_x
    if depth is not None and cull:
        drawn = depth[..., 0] <= depth[..., 1]
        if drawn.any():
            rs, cs = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
            r0, r1, c0, c1 = int(rs[0]), int(rs[-1]) + 1, int(cs[0]), int(cs[-1]) + 1
        else:
            r1 = c1 = 0
        depth = depth[r0:r1, c0:c1]
        if surfaces is not None:
            surfaces = TileSurfaces(*(a[r0:r1, c0:c1] for a in (
                surfaces.ambient, surfaces.diffuse, surfaces.specular, surfaces.normal,
                surfaces.flat, surfaces.covered)))
    left, right, bottom, top = _side_planes(projection, width, height, tile)
    left, right, bottom, top = left[c0:c1], right[c0:c1], bottom[r0:r1], top[r0:r1]

    def outside(planes: Array) -> Array:
        return np.maximum(0.0, -(p @ planes[:, :3].T + planes[:, 3][None]))

    d_col = np.maximum(outside(left), outside(right))       # (N, tiles_x)
    d_row = np.maximum(outside(bottom), outside(top))       # (N, tiles_y)
    dist = np.maximum(d_col[:, None, :], d_row[:, :, None])  # (N, tiles_y, tiles_x)
    if depth is not None:
        z_near, z_far = depth[..., 0], depth[..., 1]
        empty = z_near > z_far
        z_near, z_far = np.where(empty, 0.0, z_near), np.where(empty, 0.0, z_far)
        pz = -p[:, 2]                                         # the lights' depths
        np.maximum(dist, np.subtract.outer(-pz, -z_near), out=dist)
        np.maximum(dist, np.subtract.outer(pz, z_far), out=dist)
        if surfaces is not None:   # nothing is drawn in an empty tile: no material there
            none = ~empty[..., None]
            surfaces = TileSurfaces(surfaces.ambient * none, surfaces.diffuse * none,
                                    surfaces.specular * none, surfaces.normal,
                                    surfaces.flat & ~empty, surfaces.covered & ~empty)
    bt = b[:, None, None] if surfaces is None else _tile_brackets(
        surfaces, pack, rows, p, dist, projection, _edges(width, tile)[c0:c1 + 1],
        _edges(height, tile)[r0:r1 + 1], None if depth is None else (z_near, z_far))
    bounds = _attenuation(k, dist)
    if (k[:, 0] > 0).all():   # attenuation finite: bt · att is 0 where bt is
        bounds *= bt
    else:
        with np.errstate(invalid="ignore"):
            bounds = np.where(bt > 0, bt * bounds, 0.0)

    spot = pack.cos_cutoff[rows] > -1.5
    cos_wide = np.clip(pack.cos_cutoff[rows] - _COS_SLACK, -1.0, 1.0)
    sp = np.flatnonzero(spot & (cos_wide > 1e-3))  # wider cones: no useful test
    if len(sp):
        inv = np.linalg.inv(np.asarray(projection, np.float64))
        corners = np.array([[x, y, 1.0, 1.0] for x in (-1, 1) for y in (-1, 1)]) @ inv.T
        far = float(np.max(np.linalg.norm(corners[:, :3] / corners[:, 3:], axis=1)))
        ps, axs, ks, bs = p[sp], axis[sp], k[sp], b[sp]
        visible = np.linalg.norm(ps, axis=1) + 2.0 * far
        fade = _reach_distance(bs, ks, error * _TRUNCATION_SHARE / max(n, 1))
        length = np.minimum(visible, fade)
        cw = cos_wide[sp]
        tan_half = np.sqrt(1.0 - cw ** 2) / cw
        slack = _GEOMETRIC_SLACK + _RELATIVE_SLACK * (np.linalg.norm(ps, axis=1) + length)
        off = _off_cone(ps, axs, tan_half, length, slack, (left, right, bottom, top),
                        None if depth is None else (z_near, z_far))
        # Off the truncated cone, only the part beyond `length` may still be lit.
        truncated = (length < visible)[:, None, None]
        on_sp = bounds[sp]
        if truncated.any():
            tail = np.where(truncated, bs[:, None, None]
                            * _attenuation(ks, np.maximum(dist[sp], length[:, None, None])), 0.0)
            on_sp = np.where(off, np.minimum(on_sp, tail), on_sp)
        else:
            on_sp *= ~off     # bounds are ≥ 0: min(bound, 0) = 0 off the cone
        bounds[sp] = on_sp

    # Leave out the smallest bounds of each tile while their sum stays within the budget:
    # keep every light whose bound is ≥ the first sorted bound that overflows the budget.
    if depth is not None and surfaces is None:
        bounds = np.where(empty[None], 0.0, bounds)           # nothing drawn there
    full = np.zeros((tiles_y, tiles_x, n))                   # tile by tile
    u = np.moveaxis(bounds, 0, -1).reshape((r1 - r0) * (c1 - c0), n)   # (window tiles, N)
    full[r0:r1, c0:c1] = u.reshape(r1 - r0, c1 - c0, n)
    if cull and n:
        # Sorted ascending, the first partial sum over the budget is at a bound ≤ every
        # bound over the budget, so keeping the bounds ≥ it keeps all of those too.
        ordered = np.sort(u, axis=1)
        over = np.cumsum(ordered, axis=1) > error
        first = np.argmax(over, axis=1)
        cut = np.where(over[:, -1], ordered[np.arange(len(u)), first], np.inf)
        keep = np.zeros((tiles_y, tiles_x, n), bool)
        keep[r0:r1, c0:c1] = ((u >= cut[:, None]) & (u > 0)).reshape(r1 - r0, c1 - c0, n)
    else:
        keep = np.ones((tiles_y, tiles_x, n), bool)
    return TileLists(tile, tiles_x, tiles_y, n_dir, keep.sum(axis=2), keep, full,
                     float(error))
