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

Per tile the lights are left out smallest bound first while the **sum** ``S_j`` of the
bounds left out stays ≤ ``2·error``, and the tile gets the **offset** ``S_j / 2``, which
the lit pass adds to every channel of its pixels. What the left-out lights would add at
a pixel lies in ``[0, S_j]`` (every term is ≥ 0), so with the offset the lit colour (each
channel, before the LDR clamp and the texture, which can only shrink a difference)
differs from evaluating every light by at most ``S_j / 2 ≤ error``: twice the lights'
worth of tails can be left out for the same error as leaving them out uncompensated.
With ``error = 0`` only lights that contribute exactly nothing (spots off their cone,
lights with a zero bracket) are left out, and every offset is 0.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..scene.material import Material
from .lightpack import FrameLights

Array = NDArray[np.float64]

#: The bounds left out of a tile may sum to this times the error: the tile's offset (half
#: the sum) then centres what they could add, so no pixel moves by more than the error.
#: A hair under 2 so that the float32 offset cannot push it over.
_OFFSET_SHARE = 2.0 * (1.0 - 1e-6)
#: Part of the error budget that the truncated end of all spot cones may use together.
_TRUNCATION_SHARE = 1.0 / 16.0
#: Slack (metres, plus a relative part) for float32 positions in the shader.
_GEOMETRIC_SLACK = 1e-4
_RELATIVE_SLACK = 1e-5
#: Cosine slack for the spot cone test (float32 ``cs >= cos(cutoff)`` at the boundary).
_COS_SLACK = 1e-4
#: Narrow spots × window tiles from which the spots are evaluated only in the tiles their
#: cone may reach (below, densely: fewer, larger array operations).
_SPARSE_FROM = 8000
#: The GPU lists (shaders/light_lists.comp) compute each bound in float32: rounded up by
#: this part so that it stays ≥ the float64 bound.
_FLOAT32_ROUND_UP = 1e-5
#: Unit normals that differ by at most this in each component count as one (a flat tile).
_FLAT_TOLERANCE = 1e-6


@dataclass
class TileLists:
    """Light lists of one eye's image.

    Attributes
    ----------
    tile
        tile edge, pixels.
    tiles_x, tiles_y
        tiles across and up (row 0 at the bottom of the image).
    first_slot
        Lights-block slot of the first positional light (the directional
        lights come before it).
    counts
        ``(tiles_y, tiles_x)`` number of lights in each tile's list.
    keep
        ``(tiles_y, tiles_x, N)`` whether positional light ``k`` (block slot
        ``first_slot + k``) is in the tile's list.
    bounds
        ``(tiles_y, tiles_x, N)`` the bound ``U`` of each positional light there.
    error
        the budget: each pixel's colour moves by at most this (the bounds left out
        of a tile sum to at most twice this).
    offset
        ``(tiles_y, tiles_x)`` half the sum of the bounds left out of each tile,
        added to the tile's lit colour (linear, every channel).
    """

    tile: int
    tiles_x: int
    tiles_y: int
    first_slot: int
    counts: NDArray[np.int64]
    keep: NDArray[np.bool_]
    bounds: Array
    error: float
    offset: Array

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

    def block_size(self) -> int:
        """Length of :meth:`block_words` (``uint32`` words)."""
        halves = 4 * self.tiles_x * self.tiles_y + int(self.counts.sum())
        return ((halves + 7) & ~7) // 2

    def block_words(self) -> NDArray[np.uint32]:
        """The lists as ``shaders/lit.frag``'s ``Tiles`` block reads them, ``uint32``
        words: word ``t`` (tile ``t = row · tiles_x + column``) is ``count | first << 16``,
        word ``tiles + t`` the tile's offset (float32 bits); then 16-bit halves, halves
        ``first … first + count − 1`` being the tile's block slots. Padded to whole
        ``uvec4``."""
        n_tiles = self.tiles_x * self.tiles_y
        counts = self.counts.ravel()
        _, light = np.nonzero(self.keep.reshape(n_tiles, -1))   # tile by tile, ascending
        start = 4 * n_tiles                                     # first list half
        halves = np.zeros((start + len(light) + 7) & ~7, np.uint32)
        if len(halves) > 0x10000:
            raise ValueError(f"{len(halves)} list entries do not fit 16-bit offsets")
        halves[0:2 * n_tiles:2] = counts
        halves[1:2 * n_tiles:2] = start + np.cumsum(counts) - counts
        halves[start:start + len(light)] = light + self.first_slot
        words = halves[0::2] | halves[1::2] << 16
        words[n_tiles:2 * n_tiles] = self.offset.astype(np.float32).ravel().view(np.uint32)
        return words


@dataclass
class TileSurfaces:
    """What the mesh nodes may draw in each tile (from their bounding boxes on screen).

    Attributes
    ----------
    ambient, diffuse, specular
        ``(tiles_y, tiles_x, 3)`` the largest material colours
        among the nodes whose screen rectangle covers the tile.
    normal
        ``(tiles_y, tiles_x, 3)`` eye-space unit normal where ``flat``.
    flat
        ``(tiles_y, tiles_x)`` every node that may cover the tile is flat (one normal
        for the whole mesh) with this same normal — a floor or a wall.
    covered
        ``(tiles_y, tiles_x)`` some node may draw there.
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
    covered = np.zeros(shape, bool)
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
                fresh = ~covered[block]
                normal[block] = np.where(fresh[..., None], n_eye, normal[block])
                same = np.abs(normal[block] - n_eye).max(axis=-1) <= _FLAT_TOLERANCE
                flat[block] &= same
            covered[block] = True
    return TileSurfaces(mats[..., 0:3], mats[..., 3:6], mats[..., 6:9], normal, flat & covered,
                        covered)


def every_light_lists(pack: FrameLights, materials: Iterable[Material], width: int,
                      height: int, tile: int, error: float, *,
                      colour_max: Array | None = None) -> tuple[TileSurfaces, TileLists]:
    """Without culling: one tile (``tile`` ≥ both image sides) whose list is every
    positional light, and its surfaces from the ``materials`` drawn, with nothing computed
    per tile or per light (the bounds are ``inf``: nothing is left out). ``colour_max``,
    if the caller knows it: the materials' channel maxima (ambient, diffuse, specular,
    ``(9,)``); ``materials`` is then not read (``None`` with no materials)."""
    if tile < max(width, height):
        raise ValueError(f"every_light_lists: a {tile} px tile does not cover "
                         f"{width}×{height}")
    if colour_max is None:
        unique = {id(m): m for m in materials}.values()
        cols = np.array([(*m.ambient, *m.diffuse, *m.specular) for m in unique], np.float64)
        colour_max = cols.max(axis=0) if len(cols) else None
    top = np.zeros(9) if colour_max is None else colour_max
    one = (1, 1)
    surfaces = TileSurfaces(top[None, None, 0:3], top[None, None, 3:6], top[None, None, 6:9],
                            np.zeros((*one, 3)), np.zeros(one, bool),
                            np.full(one, colour_max is not None))
    n = pack.n_positional
    lists = TileLists(tile, 1, 1, len(pack) - n, np.full(one, n), np.ones((*one, n), bool),
                      np.full((*one, n), np.inf), float(error), np.zeros(one))
    return surfaces, lists


def bracket_bounds(pack: FrameLights, materials: Iterable[Material]) -> Array:
    """``(N,)`` per light of ``pack``: the largest ``a_m·a_i + d_m·d_i + s_m·s_i`` over the
    three channels and the ``materials`` (an upper bound of the lighting bracket, since
    ``(n·l)⁺ ≤ 1`` and ``(n·h)⁺^s ≤ 1``). 0 for every light when there are no materials.

    Depends on the lights' colours and the materials only, not on the eye."""
    # Materials with the same colours give the same values: each counted once.
    colours = dict.fromkeys((tuple(m.ambient), tuple(m.diffuse), tuple(m.specular))
                            for m in materials)
    if not colours or len(pack) == 0:
        return np.zeros(len(pack))
    cols = np.array([(*a, *d, *s) for a, d, s in colours]).T        # (9, M)
    am, dsm = cols[0:3], cols[3:6] + cols[6:9]
    out = None
    for c in range(3):
        b = np.multiply.outer(pack.ambient[:, c], am[c])
        b += np.multiply.outer(pack.diffuse[:, c], dsm[c])
        out = b.max(axis=1) if out is None else np.maximum(out, b.max(axis=1), out=out)
    return out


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



def _reach_distance(bound: Array, k: Array, level: float) -> Array:
    """Distance beyond which ``bound · att`` is ≤ ``level`` (``inf`` if never)."""
    kc, kl, kq = k[:, 0], k[:, 1], k[:, 2]
    need = np.where(bound > 0, bound / level if level > 0 else np.inf, 0.0) - kc
    with np.errstate(invalid="ignore", divide="ignore"):
        quad = (-kl + np.sqrt(kl * kl + 4.0 * kq * np.maximum(need, 0.0))) / (2.0 * kq)
        lin = np.maximum(need, 0.0) / kl
    d = np.where(kq > 0, quad, np.where(kl > 0, lin, np.inf))
    return np.where(need <= 0, 0.0, np.nan_to_num(d, nan=np.inf, posinf=np.inf))



@dataclass(frozen=True)
class _Frustum:
    """What the tile lists need of one projection and tiling (read-only arrays)."""

    sides: tuple[Array, Array, Array, Array]     # _side_planes
    edges_x: Array
    edges_y: Array
    inverse: Array                               # projection⁻¹
    far: float                                   # farthest corner of the far plane, m


@lru_cache(maxsize=16)
def _frustum_of(projection: bytes, width: int, height: int, tile: int) -> _Frustum:
    proj = np.frombuffer(projection, np.float64).reshape(4, 4)
    inv = np.linalg.inv(proj)
    corners = np.array([[x, y, 1.0, 1.0] for x in (-1, 1) for y in (-1, 1)]) @ inv.T
    far = float(np.max(np.linalg.norm(corners[:, :3] / corners[:, 3:], axis=1)))
    out = _Frustum(_side_planes(proj, width, height, tile), _edges(width, tile),
                   _edges(height, tile), inv, far)
    for a in (*out.sides, out.edges_x, out.edges_y, out.inverse):
        a.setflags(write=False)
    return out


def _frustum(projection: Array, width: int, height: int, tile: int) -> _Frustum:
    """:class:`_Frustum` of ``projection`` (cached: the projection rarely changes)."""
    proj = np.ascontiguousarray(projection, np.float64)
    return _frustum_of(proj.tobytes(), width, height, tile)


def _attenuation(k: Array, d: Array) -> Array:
    """``1 / (kc + kl·d + kq·d²)`` with ``k`` ``(N, 3)`` broadcast against ``d``."""
    shape = (-1,) + (1,) * (d.ndim - 1)
    kc, kl, kq = (k[:, j].reshape(shape) for j in range(3))
    with np.errstate(divide="ignore"):
        return 1.0 / (kc + d * (kl + d * kq))


class _Pairs:
    """Where per-light and per-tile arrays meet. Every bound is computed elementwise, so
    both layouts give the same numbers, and a light's bound in a tile does not depend on
    which other pairs are computed with it:

    - dense (``tiles`` is ``None``): the ``lights`` with every tile of the window, arrays
      ``(m, wy, wx)`` by broadcasting;
    - sparse: the pairs ``(lights[j], tiles[j])`` (light, window tile ``row · wx +
      column``), arrays ``(P,)``.
    """

    def __init__(self, lights: NDArray[np.intp], wy: int, wx: int,
                 tiles: NDArray[np.intp] | None = None) -> None:
        self.lights, self.tiles = lights, tiles
        if tiles is not None:
            self.rows, self.cols = np.divmod(tiles, wx)
            self._lc, self._lr = lights * wx + self.cols, lights * wy + self.rows

    def light(self, x: Array) -> Array:
        """Per light ``(n,)``."""
        return x[self.lights][:, None, None] if self.tiles is None else x.take(self.lights)

    def tile(self, x: Array) -> Array:
        """Per window tile ``(wy, wx)``."""
        return x[None] if self.tiles is None else np.ascontiguousarray(x).take(self.tiles)

    def col(self, x: Array) -> Array:
        """Per light and window column ``(n, wx)``."""
        return x[self.lights][:, None, :] if self.tiles is None else x.take(self._lc)

    def row(self, x: Array) -> Array:
        """Per light and window row ``(n, wy)``."""
        return x[self.lights][:, :, None] if self.tiles is None else x.take(self._lr)

    def dot(self, normal: Array, p: Array) -> Array:
        """``normal (wy, wx, 3)`` · ``p (n, 3)``."""
        if self.tiles is None:
            return np.einsum("ijk,nk->nij", normal, p[self.lights])
        return np.einsum("pk,pk->p", normal.reshape(-1, 3)[self.tiles], p[self.lights])


def _att(pr: _Pairs, k: Array, d: Array) -> Array:
    """:func:`_attenuation` for the pairs ``pr`` (same operations, in place)."""
    t = d * pr.light(k[:, 2])
    t += pr.light(k[:, 1])
    t *= d
    t += pr.light(k[:, 0])
    with np.errstate(divide="ignore"):
        return np.divide(1.0, t, out=t)


def _low_points(surfaces: TileSurfaces, inv: Array, edges_x: Array, edges_y: Array,
                depth: tuple[Array, Array]) -> Array:
    """``(wy, wx)`` on flat tiles a lower bound of ``n·x`` over the tile's points ``x``
    (``−inf`` elsewhere; ``inv``: the inverse projection; ``edges_x``, ``edges_y``: NDC
    coordinates of the tiles' edges)."""
    # Unit-depth rays through the tile corners (eye space, z = −1).
    e = np.zeros((len(edges_y), len(edges_x), 4))
    e[..., 0], e[..., 1], e[..., 3] = edges_x[None], edges_y[:, None], 1.0
    e = e @ inv.T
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
    return np.where(surfaces.flat, low - 1e-4, -np.inf)


def _cone_planes(p: Array, axis: Array, tan_half: Array,
                 sides: tuple[Array, Array, Array, Array]) -> list[tuple[Array, Array]]:
    """Per side plane set (left, right: ``(N, tiles_x)``; bottom, top: ``(N, tiles_y)``) the
    signed distance of the apex and the rate ``grow`` at which the cone's largest signed
    distance grows along its axis."""
    out = []
    for planes in sides:
        s_apex = p @ planes[:, :3].T + planes[:, 3][None]          # (N, P)
        na = axis @ planes[:, :3].T
        out.append((s_apex, na + tan_half[:, None] * np.sqrt(np.maximum(0.0, 1.0 - na * na))))
    return out


def _off_cone_no_depth(planes: list[tuple[Array, Array]], length: Array, slack: Array
                       ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """``(N, tiles_x)``, ``(N, tiles_y)``: the truncated cone (axial range ``0 … length``)
    lies outside a column's (a row's) side plane; off in a tile = off in its column or
    its row. With a depth range the axial range only shrinks, so a tile off here is off
    there too (the rim's signed distance is monotone in the axial distance)."""
    offs = []
    for s_apex, grow in planes:
        # The piece of cone between t_lo and t_hi is the hull of two discs; its maximum
        # over a plane lies on one of their rims: the far end where the cone grows
        # towards the plane's inside, the near end where it shrinks.
        top = np.where(grow >= 0, length[:, None], 0.0)
        top *= grow
        top += s_apex
        offs.append(top < -slack[:, None])
    return offs[0] | offs[1], offs[2] | offs[3]


def _off_range(q: Array, up: Array, dn: Array, sl: Array, length: Array, near: Array,
               far: Array, planes: list[tuple[Array, Array]]) -> NDArray[np.bool_]:
    """The spot cone (apex depth ``q``, depth along it growing at a rate in ``[dn, up]``,
    truncated at ``length``, slack ``sl``) has no point between the depths ``near`` and
    ``far`` inside the side ``planes`` (apex signed distance, ``grow``): every argument
    in one layout of pairs. Each bound of the axial range and each rim distance below is
    monotone in ``near``, ``far`` and the range, so a pair off for a wider depth range or
    for fewer planes is off here too."""
    # Depth along the cone at axial distance t lies in [q + t·dn, q + t·up]; keep the t
    # where that meets the tile's depth range.
    zn = near - sl
    zf = far + sl
    with np.errstate(divide="ignore", invalid="ignore"):
        r1, r2 = (zn - q) / up, (zf - q) / dn
    # t_lo = max(lo1, lo2, 0), t_hi = min(hi1, hi2, length); the usual signs of the rates
    # skip the terms that are 0 or inf (only the sign of a zero t_lo may differ, which no
    # comparison below sees).
    if (up > 0).all():
        lo1, hi1 = r1, None
    elif (up < 0).all():
        lo1, hi1 = None, r1
    else:
        lo1 = np.where(up > 0, r1, np.where(q >= zn, 0.0, np.where(up < 0, 0.0, np.inf)))
        hi1 = np.where(up < 0, r1, np.inf)
    if (dn < 0).all():
        lo2, hi2 = r2, None
    elif (dn > 0).all():
        lo2, hi2 = None, r2
    else:
        lo2 = np.where(dn < 0, r2, np.where((dn == 0) & (q > zf), np.inf, 0.0))
        hi2 = np.where(dn > 0, r2, np.inf)
    lo = [x for x in (lo1, lo2) if x is not None]
    t_lo = np.maximum(lo[0], 0.0) if len(lo) == 1 else np.maximum(np.maximum(*lo), 0.0)
    hi = [x for x in (hi1, hi2) if x is not None]
    t_hi = np.minimum(np.minimum(*hi) if len(hi) == 2 else hi[0], length) if hi else (
        np.broadcast_to(length, t_lo.shape))
    off = t_lo > t_hi
    for s_apex, grow in planes:
        # The piece of cone between t_lo and t_hi is the hull of two discs; its maximum
        # over a plane lies on one of their rims: the far end where the cone grows
        # towards the plane's inside, the near end where it shrinks.
        with np.errstate(invalid="ignore"):  # inf · 0 where the range is empty anyway
            top = np.where(grow >= 0, t_hi, t_lo)
            top *= grow
        top += s_apex
        off |= top < -sl
    return off


@dataclass
class _Cones:
    """Narrow spots in eye space: apex depth ``q``, depth rates ``up``/``dn``, ``slack``,
    truncation ``length`` and per side plane set (left, right, bottom, top) the apex's
    signed distance and ``grow`` (:func:`_cone_planes`), all ``(S, …)``."""

    q: Array
    up: Array
    dn: Array
    slack: Array
    length: Array
    planes: list[tuple[Array, Array]]

    @classmethod
    def of(cls, p: Array, axis: Array, tan_half: Array, length: Array, slack: Array,
           planes: list[tuple[Array, Array]]) -> _Cones:
        rate = -axis[:, 2]
        spread = tan_half * np.sqrt(np.maximum(0.0, 1.0 - axis[:, 2] ** 2))
        return cls(-p[:, 2], rate + spread, rate - spread, slack, length, planes)

    def off(self, pr: _Pairs, near: Array, far: Array) -> NDArray[np.bool_]:
        """For the pairs ``pr`` (lights index the cones; tiles ``(wy, wx)``) whether the
        cone misses the tile and its depth range."""
        (la, lg), (ra, rg), (ba, bg), (ta, tg) = self.planes
        planes = [(pr.col(la), pr.col(lg)), (pr.col(ra), pr.col(rg)),
                  (pr.row(ba), pr.row(bg)), (pr.row(ta), pr.row(tg))]
        return _off_range(pr.light(self.q), pr.light(self.up), pr.light(self.dn),
                          pr.light(self.slack), pr.light(self.length), pr.tile(near),
                          pr.tile(far), planes)

    def off_lines(self, lights: NDArray[np.intp], near: Array, far: Array
                  ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """``(len(lights), wx)``, ``(len(lights), wy)``: the cone misses every tile of the
        column (row) whose depth range lies within the column's (row's) extremes of
        ``near`` and ``far`` (``(wy, wx)``, ``±inf`` where nothing is drawn), tested with
        the column's (row's) side planes only."""
        lo = np.concatenate([near.min(axis=0), near.min(axis=1)])
        hi = np.concatenate([far.max(axis=0), far.max(axis=1)])
        some = lo <= hi
        lo, hi = np.where(some, lo, 0.0), np.where(some, hi, 0.0)
        (la, lg), (ra, rg), (ba, bg), (ta, tg) = (
            (a[lights], g[lights]) for a, g in self.planes)
        planes = [(np.concatenate([la, ba], 1), np.concatenate([lg, bg], 1)),
                  (np.concatenate([ra, ta], 1), np.concatenate([rg, tg], 1))]

        def li(x: Array) -> Array:
            return x[lights][:, None]
        off = _off_range(li(self.q), li(self.up), li(self.dn), li(self.slack),
                         li(self.length), lo[None], hi[None], planes)
        wx = near.shape[1]
        return off[:, :wx], off[:, wx:]


def _drawn_window(depth: Array, surfaces: TileSurfaces | None
                  ) -> tuple[tuple[int, int, int, int], Array, TileSurfaces | None]:
    """The window ``(r0, r1, c0, c1)`` of tile rows and columns holding drawn fragments,
    and ``depth`` and ``surfaces`` cut to it: nothing is lit outside it, so the sky above
    a horizon costs nothing."""
    drawn = depth[..., 0] <= depth[..., 1]
    r0 = r1 = c0 = c1 = 0
    if drawn.any():
        rs, cs = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
        r0, r1, c0, c1 = int(rs[0]), int(rs[-1]) + 1, int(cs[0]), int(cs[-1]) + 1
    if surfaces is not None:
        surfaces = TileSurfaces(*(a[r0:r1, c0:c1] for a in (
            surfaces.ambient, surfaces.diffuse, surfaces.specular, surfaces.normal,
            surfaces.flat, surfaces.covered)))
    return (r0, r1, c0, c1), depth[r0:r1, c0:c1], surfaces


def tile_light_lists(pack: FrameLights, view: Array, projection: Array, width: int,
                     height: int, *, tile: int, error: float, bracket: Array,
                     cull: bool = True, depth: Array | None = None,
                     surfaces: TileSurfaces | None = None) -> TileLists:
    """The tile lists of one eye (see the module docstring for the bound).

    Narrow spots are evaluated only in the tiles their cone may reach (a cheap test per
    column and row first), every other light in every tile of the window; each bound is
    the same elementwise computation either way.

    Parameters
    ----------
    pack
        this frame's lights (world coordinates).
    view, projection
        the eye's 4×4 matrices (world → eye, eye → clip).
    width, height
        image size, pixels.
    tile
        tile edge, pixels.
    error
        budget per tile, linear colour units per channel (≥ 0).
    bracket
        ``(len(pack),)`` from :func:`bracket_bounds`.
    cull
        ``False`` keeps every positional light in every tile (bounds still computed).
    depth
        optional ``(tiles_y, tiles_x, 2)``: the nearest and farthest eye-space depth
        (``−z``, metres) of the fragments drawn in each tile (from a depth pre-pass);
        ``near > far`` marks a tile with no fragments. Points seen through a tile then
        also lie between those two planes, which tightens every bound.
    surfaces
        optional :func:`tile_surfaces`: the bracket is then bounded per tile with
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
    r0, r1, c0, c1 = 0, tiles_y, 0, tiles_x
    if depth is not None and cull:
        (r0, r1, c0, c1), depth, surfaces = _drawn_window(depth, surfaces)
    wy, wx = r1 - r0, c1 - c0
    frustum = _frustum(projection, width, height, tile)
    left, right, bottom, top = frustum.sides
    left, right, bottom, top = left[c0:c1], right[c0:c1], bottom[r0:r1], top[r0:r1]

    def outside(planes: Array) -> Array:
        return np.maximum(0.0, -(p @ planes[:, :3].T + planes[:, 3][None]))

    d_col = np.maximum(outside(left), outside(right))       # (N, tiles_x)
    d_row = np.maximum(outside(bottom), outside(top))       # (N, tiles_y)
    drawn_tiles = np.ones((wy, wx), bool)                   # where a bound may be > 0
    z_near = z_far = empty = low = None
    if depth is not None:
        z_near, z_far = depth[..., 0], depth[..., 1]
        empty = z_near > z_far
        z_near, z_far = np.where(empty, 0.0, z_near), np.where(empty, 0.0, z_far)
        drawn_tiles = ~empty
        pz = -p[:, 2]                                         # the lights' depths
        if surfaces is not None:   # nothing is drawn in an empty tile: no material there
            none = ~empty[..., None]
            surfaces = TileSurfaces(surfaces.ambient * none, surfaces.diffuse * none,
                                    surfaces.specular * none, surfaces.normal,
                                    surfaces.flat & ~empty, surfaces.covered & ~empty)
            if surfaces.flat.any():
                low = _low_points(surfaces, frustum.inverse, frustum.edges_x[c0:c1 + 1],
                                  frustum.edges_y[r0:r1 + 1], (z_near, z_far))
    if surfaces is not None:
        drawn_tiles = surfaces.covered
        col, amb = pack.diffuse[rows], pack.ambient[rows]
        channels = [tuple(np.ascontiguousarray(m[..., c]) for m in (
            surfaces.diffuse, surfaces.specular, surfaces.ambient)) for c in range(3)]
        spec = bool(surfaces.specular.any())
        amb_any = [bool(amb[:, c].any()) for c in range(3)]
        lit_flat = low is not None and bool((surfaces.specular[surfaces.flat] > 0).any())
        height_slack = 1e-5 * np.linalg.norm(p, axis=1)
        n_p = None     # n·p per light where every flat tile has the same normal n
        if low is not None:
            normals = surfaces.normal[surfaces.flat]
            if (normals == normals[0]).all():   # off flat tiles the height is +inf anyway
                n_p = np.einsum("ijk,nk->nij", normals[None, :1], p)[:, 0, 0]
    finite_att = bool((k[:, 0] > 0).all())

    def brackets(pr: _Pairs, dist: Array) -> Array:
        """Bound of the bracket with each tile's materials; on flat tiles with a depth
        range, ``(n·l)⁺ ≤ max(n·(p − x)) / d`` over the tile's points x."""
        ndl = lit = None
        if low is not None:
            if n_p is None:
                height_above = pr.dot(surfaces.normal, p)
                height_above -= pr.tile(low)
            else:
                height_above = pr.light(n_p) - pr.tile(low)
            height_above += pr.light(height_slack)
            # (n·l)⁺ ≤ min(1, height / d); a light below the plane (height ≤ 0) has n·l ≤ 0
            # at every point of the tile, so no diffuse and no specular term (0/0 → 0).
            with np.errstate(divide="ignore", invalid="ignore"):
                ndl = np.divide(height_above, dist)
            np.fmax(ndl, 0.0, out=ndl)
            np.minimum(ndl, 1.0, out=ndl)
            if lit_flat:
                lit = height_above > 0
        bt = None
        term, s = np.empty(dist.shape), np.empty(dist.shape)
        # Material colours are 0 where no node can draw, so b is 0 there (ndl, lit ≤ 1).
        for c, (diffuse, specular, ambient) in enumerate(channels):
            light_c = pr.light(col[:, c])
            np.multiply(light_c, pr.tile(diffuse), out=term)
            if ndl is not None:
                term *= ndl
            if spec:
                np.multiply(light_c, pr.tile(specular), out=s)
                if lit is not None:
                    s *= lit
                term += s
            if amb_any[c]:
                term += np.multiply(pr.light(amb[:, c]), pr.tile(ambient), out=s)
            if bt is None:     # bt starts at 0 and every term is ≥ 0
                bt, term = term, np.empty(dist.shape)
            else:
                np.maximum(bt, term, out=bt)
        return bt

    def bounds_of(pr: _Pairs) -> tuple[Array, Array]:
        """The bounds ``U`` of the pairs ``pr`` (spot cones not applied) and ``d``."""
        dist = np.maximum(pr.col(d_col), pr.row(d_row))
        if depth is not None:
            np.maximum(dist, pr.light(-pz) - pr.tile(-z_near), out=dist)
            np.maximum(dist, pr.light(pz) - pr.tile(z_far), out=dist)
        bt = pr.light(b) if surfaces is None else brackets(pr, dist)
        bound = _att(pr, k, dist)
        if finite_att:   # attenuation finite: bt · att is 0 where bt is
            bound *= bt
        else:
            with np.errstate(invalid="ignore"):
                bound = np.where(bt > 0, bt * bound, 0.0)
        return bound, dist

    full = np.zeros((tiles_y, tiles_x, n))                   # tile by tile
    window = full[r0:r1, c0:c1]
    spot = pack.spot[rows]
    cos_wide = np.clip(pack.cos_cutoff[rows] - _COS_SLACK, -1.0, 1.0)
    sp = np.flatnonzero(spot & (cos_wide > 1e-3))  # wider cones: no useful test
    dense = np.arange(n)
    if len(sp) and wy and wx:
        far = frustum.far
        ps, axs, ks, bs = p[sp], axis[sp], k[sp], b[sp]
        visible = np.linalg.norm(ps, axis=1) + 2.0 * far
        fade = _reach_distance(bs, ks, error * _TRUNCATION_SHARE / max(n, 1))
        length = np.minimum(visible, fade)
        cw = cos_wide[sp]
        tan_half = np.sqrt(1.0 - cw ** 2) / cw
        slack = _GEOMETRIC_SLACK + _RELATIVE_SLACK * (np.linalg.norm(ps, axis=1) + length)
        planes = _cone_planes(ps, axs, tan_half, (left, right, bottom, top))
        cones = _Cones.of(ps, axs, tan_half, length, slack, planes)
        truncated = length < visible
        # Whole cones (nothing cut off at `length`), when there are many: only in the
        # tiles their cone may reach. Others in every tile, cone applied afterwards.
        whole = np.flatnonzero(~truncated)
        if len(whole) * wy * wx < _SPARSE_FROM:
            whole = whole[:0]
        if len(whole):
            if depth is None:
                off_col, off_row = _off_cone_no_depth(planes, length, slack)
                off_col, off_row = off_col[whole], off_row[whole]
            else:
                # Per column and per row with the depth range of its drawn tiles: a cone
                # off there is off in each of its tiles (narrower range, more planes).
                near_in = np.where(drawn_tiles, z_near, np.inf)
                far_in = np.where(drawn_tiles, z_far, -np.inf)
                off_col, off_row = cones.off_lines(whole, near_in, far_in)
            may = ~off_col[:, None, :] & ~off_row[:, :, None] & drawn_tiles[None]
            j, t = np.nonzero(may.reshape(len(whole), wy * wx))
            j = whole[j]
            if depth is not None and len(j):
                on = ~cones.off(_Pairs(j, wy, wx, t), z_near, z_far)
                j, t = j[on], t[on]
            pr = _Pairs(sp[j], wy, wx, t)
            full[r0 + pr.rows, c0 + pr.cols, sp[j]] = bounds_of(pr)[0]
            is_dense = np.ones(n, bool)
            is_dense[sp[whole]] = False
            dense = np.flatnonzero(is_dense)
    if len(dense) and wy and wx:
        pr = _Pairs(dense, wy, wx)
        bound, dist = bounds_of(pr)
        if len(sp) and len(whole) < len(sp):
            # Off its cone a spot adds nothing, but for a truncated cone the part beyond
            # `length` may still be lit.
            cut = np.setdiff1d(np.arange(len(sp)), whole, assume_unique=True)
            at = np.searchsorted(dense, sp[cut])
            if depth is None:
                off_col, off_row = _off_cone_no_depth(planes, length, slack)
                off = off_col[cut][:, None, :] | off_row[cut][:, :, None]
            else:
                off = cones.off(_Pairs(cut, wy, wx), z_near, z_far)
            on = bound[at]
            if truncated[cut].any():
                d = np.maximum(dist[at], length[cut][:, None, None])
                tail = np.where(truncated[cut][:, None, None],
                                bs[cut][:, None, None] * _attenuation(ks[cut], d), 0.0)
                bound[at] = np.where(off, np.minimum(on, tail), on)
            else:
                bound[at] = np.where(off, np.minimum(on, 0.0), on)
        if depth is not None and surfaces is None:
            bound = np.where(empty[None], 0.0, bound)           # nothing drawn there
        window[..., dense] = np.moveaxis(bound, 0, -1)

    # Leave out the smallest bounds of each tile while their sum stays within the budget:
    # keep every light whose bound is ≥ the first sorted bound that overflows the budget.
    u = window.reshape(wy * wx, n)                            # (window tiles, N)
    offset = np.zeros((tiles_y, tiles_x))
    if cull and n:
        # Sorted ascending, the first partial sum over the budget is at a bound ≤ every
        # bound over the budget, so keeping the bounds ≥ it keeps all of those too.
        ordered = np.sort(u, axis=1)
        over = np.cumsum(ordered, axis=1) > _OFFSET_SHARE * error
        first = np.argmax(over, axis=1)
        cut = np.where(over[:, -1], ordered[np.arange(len(u)), first], np.inf)
        keep = np.zeros((tiles_y, tiles_x, n), bool)
        # The sum first over the budget grew by its bound, so cut > 0: only bounds > 0 kept.
        kept = u >= cut[:, None]
        keep[r0:r1, c0:c1] = kept.reshape(wy, wx, n)
        offset[r0:r1, c0:c1] = (0.5 * np.where(kept, 0.0, u).sum(axis=1)).reshape(wy, wx)
    else:
        keep = np.ones((tiles_y, tiles_x, n), bool)
    return TileLists(tile, tiles_x, tiles_y, n_dir, keep.sum(axis=2), keep, full,
                     float(error), offset)


def gpu_bound_defines() -> dict[str, str]:
    """The constants of the bound, as ``#define`` values for the GPU lists
    (``shaders/light_lists.comp``): the same slack as here, so the criterion has one
    source."""
    return {"GEOMETRIC_SLACK": repr(_GEOMETRIC_SLACK), "RELATIVE_SLACK": repr(_RELATIVE_SLACK),
            "BOUND_ROUND_UP": repr(1.0 + _FLOAT32_ROUND_UP),
            # A tile is flat where its pixels' octahedral normals (gbuffer.frag) differ by
            # at most OCT_TOLERANCE per component; decoding moves each component by at
            # most 2× that (the fold), normalising a vector of length ≥ 1/√3 by at most
            # √3× more in each of 3 components: every pixel's unit normal lies within
            # NORMAL_SLACK of the tile's, so n·(p − x) moves by ≤ NORMAL_SLACK · |p − x|.
            "OCT_TOLERANCE": repr(_FLAT_TOLERANCE),
            "NORMAL_SLACK": repr(16.0 * _FLAT_TOLERANCE)}


def gpu_budget(error: float, positional: int) -> float:
    """The most the bounds left out of a tile may sum to on the GPU: the CPU's
    ``_OFFSET_SHARE · error``, less what float32 sums of ``positional`` terms (and the
    float32 uniform holding it) may be short of the exact sum, so the offset still keeps
    every pixel within ``error``."""
    return _OFFSET_SHARE * error * (1.0 - (4 * positional + 2) * 2.0 ** -24)


def light_reach(pack: FrameLights, materials: Iterable[Material], error: float
                ) -> NDArray[np.float32]:
    """``(positional lights, 4)`` float32, what the GPU lists need of each positional
    light of ``pack`` (block order), eye-independent: its bracket bound, the distance
    where a spot's cone is truncated (its bound has fallen to a tiny part of the budget;
    ``inf`` for never), ``tan`` of the half angle of the cone widened as
    :func:`tile_light_lists` widens it (``−1``: no cone test), 0.

    The bracket bound is the one :func:`tile_light_lists` uses on a tile that every node
    drawn (``materials``) covers, without a flat surface: the largest ambient, diffuse
    and specular colour each, over the materials, so it is ≥ that bound on every tile."""
    rows = np.flatnonzero(pack.positional)
    n = len(rows)
    unique = {id(m): m for m in materials}.values()
    cols = np.array([(*m.ambient, *m.diffuse, *m.specular) for m in unique], np.float64)
    top = cols.max(axis=0) if len(cols) else np.zeros(9)
    b = (pack.ambient[rows] * top[0:3] + pack.diffuse[rows] * (top[3:6] + top[6:9])).max(
        axis=1, initial=0.0)
    out = np.zeros((n, 4), np.float32)
    out[:, 0] = b
    out[:, 1] = _reach_distance(b, pack.attenuation[rows],
                                error * _TRUNCATION_SHARE / max(n, 1))
    cos_wide = np.clip(pack.cos_cutoff[rows] - _COS_SLACK, -1.0, 1.0)
    cone = pack.spot[rows] & (cos_wide > 1e-3)
    safe = np.where(cone, cos_wide, 1.0)
    out[:, 2] = np.where(cone, np.sqrt(1.0 - safe ** 2) / safe, -1.0)
    return out
