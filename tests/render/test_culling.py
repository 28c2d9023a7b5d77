"""Per-tile light culling: what it leaves out stays within its stated bound.

Each test renders the same scene with culling and with every light at every pixel
(``light_culling=False``, the reference path) and compares real pixels read back. The
bound (``Renderer.cull_error``) is on the linear colour per channel: the lights left out
of a tile may add up to twice it, and the tile's offset (half that) centres them; float32
shading differences are allowed on top (2e-5).
"""

import numpy as np
import pytest

import lightamp.render.renderer as renderer_module
from lightamp.core import PROFILES, Beam, DirectionalLight, Head, PointLight, SpotLight
from lightamp.outputs import render_image
from lightamp.render import RenderOptions
from lightamp.scene import LightNode, Material, MeshNode, Scene, box, plane, sphere

V8 = PROFILES["v8"]
W, H = 96, 72
FLOAT_TOL = 2e-5
VIEW = dict(position=(0.0, 1.7, 4.0), forward=(0.0, -0.25, -1.0))


def _park(seed=3, n_lights=24):
    """A floor with a few objects and spread lights of every kind (small reaches)."""
    rng = np.random.default_rng(seed)
    scene = Scene(global_ambient=(0.02, 0.02, 0.03))
    scene.add(MeshNode("floor", plane(30, 30, subdivisions=8),
                       Material(diffuse=(0.6, 0.6, 0.55)), translation=(0, 0, -10)))
    scene.add(MeshNode("crate", box((1, 1, 1)), Material(diffuse=(0.5, 0.4, 0.2)),
                       translation=(-1.0, 0.5, -3.0)))
    scene.add(MeshNode("ball", sphere(0.7, segments=16, rings=8),
                       Material(diffuse=(0.3, 0.5, 0.8), specular=(0.6, 0.6, 0.6),
                                shininess=20), translation=(1.5, 0.7, -6.0)))
    scene.add(LightNode(DirectionalLight(direction=(0.2, -1, -0.3), color=(0.1, 0.1, 0.15))))
    for k in range(n_lights):
        pos = (rng.uniform(-8, 8), rng.uniform(0.5, 3.0), rng.uniform(-22, 2))
        if k % 2:
            light = PointLight(position=pos, attenuation=(1, 2.0, 8.0), intensity=0.3,
                               color=tuple(rng.uniform(0.5, 1.0, 3)),
                               ambient=(0.05, 0.05, 0.05))
        else:
            light = SpotLight(position=pos, direction=(rng.uniform(-0.3, 0.3), -1, 0.1),
                              cutoff=rng.uniform(15, 40), exponent=rng.uniform(0, 10),
                              attenuation=(1, 0.5, 1.0), color=(1, 0.8, 0.6))
        scene.add(LightNode(light))
    scene.update(0, 0)
    return scene


def _tile_of_pixels(tiles, height, width):
    """Per image pixel (row 0 at the top), its tile's (row, column) in the lists."""
    rows = (height - 1 - np.arange(height)) // tiles.tile
    cols = np.arange(width) // tiles.tile
    return rows[:, None], cols[None, :]


def _lights_left_out_within_bounds(ref, scene, view, tiles, positional):
    """Render each light of ``positional`` alone with ``ref`` (every light at every pixel)
    and assert it adds no more than its bound wherever ``tiles`` leaves it out; the count
    of lights left out somewhere, and of those that add something there."""
    ty, tx = _tile_of_pixels(tiles, H, W)
    for node in positional:
        node.light.enabled = False
    dark = ref.render_linear(scene, view).astype(np.float64)
    left_out = adding = 0
    try:
        for k, node in enumerate(positional):   # block order = scene order within the kind
            out = ~tiles.keep[ty, tx, k]
            if not out.any():
                continue
            node.light.enabled = True
            alone = ref.render_linear(scene, view).astype(np.float64) - dark
            node.light.enabled = False
            extra = np.abs(alone).max(axis=2)[out]
            assert np.all(extra <= tiles.bounds[ty, tx, k][out] + FLOAT_TOL), (k, extra.max())
            left_out += 1
            adding += bool((extra > 0).any())
    finally:
        for node in positional:
            node.light.enabled = True
    return left_out, adding


@pytest.fixture
def always_prepass(monkeypatch):
    monkeypatch.setattr(renderer_module, "PREPASS_FROM_LIGHTS", 0.0)


@pytest.mark.parametrize("prepass", [True, False])
@pytest.mark.parametrize("error", [0.0, 2e-3])
def test_culling_changes_no_pixel_by_more_than_the_bound(make_renderer, always_prepass,
                                                         prepass, error):
    scene, view = _park(), V8.view(Head.looking(**VIEW))
    culled = make_renderer(W, H, light_culling=True, mode="hdr", cull_error=error,
                           depth_prepass=prepass)
    every = make_renderer(W, H, mode="hdr", light_culling=False)
    got = culled.render_linear(scene, view)
    want = every.render_linear(scene, view)
    tiles = culled.last_tiles
    assert culled.stats["prepass"] is prepass
    n = tiles.keep.shape[2]
    assert n == 24 and tiles.counts.mean() < (0.85 if prepass or error else 1.0) * n
    assert (every.last_tiles.counts == n).all()
    assert want.max() > 0.15                           # and the scene is really lit
    diff = np.abs(got.astype(np.float64) - want)
    assert diff.max() <= error + FLOAT_TOL, diff.max()
    # The bounds left out of a tile sum to ≤ twice the budget, the tile's offset is half
    # that sum, and no pixel moves by more than its tile's offset.
    left_out = tiles.left_out_bound()
    assert left_out.max() <= 2 * error
    np.testing.assert_allclose(tiles.offset, left_out / 2, rtol=1e-12, atol=0)
    assert (error == 0) == (left_out.max() == 0)
    ty, tx = _tile_of_pixels(tiles, H, W)
    assert np.all(diff.max(axis=2) <= tiles.offset[ty, tx] + FLOAT_TOL)


@pytest.mark.parametrize("prepass", [True, False])
def test_the_offset_stands_in_for_the_lights_left_out(make_renderer, always_prepass,
                                                      prepass):
    """Each pixel of the culled render is the full render, less what the lights left
    out of its tile add there (each rendered alone), plus the tile's offset."""
    scene, view = _park(seed=11), V8.view(Head.looking(**VIEW))
    r = make_renderer(W, H, light_culling=True, mode="hdr", cull_error=2e-3, depth_prepass=prepass)
    got = r.render_linear(scene, view).astype(np.float64)
    tiles = r.last_tiles
    ty, tx = _tile_of_pixels(tiles, H, W)
    ref = make_renderer(W, H, mode="hdr", light_culling=False)
    want = ref.render_linear(scene, view).astype(np.float64)
    positional = [n for n in scene.light_nodes() if not isinstance(n.light, DirectionalLight)]
    for node in positional:
        node.light.enabled = False
    dark = ref.render_linear(scene, view).astype(np.float64)
    missing = np.zeros_like(want)
    for k, node in enumerate(positional):   # block order = scene order within the kind
        node.light.enabled = True
        alone = ref.render_linear(scene, view).astype(np.float64) - dark
        node.light.enabled = False
        missing += np.where(tiles.keep[ty, tx, k][..., None], 0.0, alone)
    for node in positional:
        node.light.enabled = True
    drawn = dark.max(axis=2) > 0                       # the lit pass ran there
    offset = np.where(drawn, tiles.offset[ty, tx], 0.0)[..., None]
    assert tiles.offset.max() > 2e-4 and (~tiles.keep).sum() > 100
    np.testing.assert_allclose(got, want - missing + offset, rtol=0, atol=FLOAT_TOL)


def test_ldr_default_bound_moves_pixels_by_at_most_one_level(make_renderer, always_prepass):
    scene, view = _park(seed=7), V8.view(Head.looking(**VIEW))
    culled = make_renderer(W, H, light_culling=True)
    assert culled.cull_error == pytest.approx(0.5 / 255)
    got = render_image(culled, scene, view).astype(int)
    want = render_image(make_renderer(W, H, light_culling=False), scene, view).astype(int)
    assert culled.last_tiles.counts.mean() < 12
    assert np.abs(got - want).max() <= 1
    assert want.max() > 80


@pytest.mark.parametrize("prepass", [True, False])
def test_a_light_left_out_of_a_tile_adds_nothing_above_its_bound_there(
        make_renderer, always_prepass, prepass):
    scene, view = _park(seed=11), V8.view(Head.looking(**VIEW))
    r = make_renderer(W, H, light_culling=True, mode="hdr", cull_error=2e-3, depth_prepass=prepass)
    r.render_linear(scene, view)
    positional = [n for n in scene.light_nodes() if not isinstance(n.light, DirectionalLight)]
    ref = make_renderer(W, H, mode="hdr", light_culling=False)
    left_out, _ = _lights_left_out_within_bounds(ref, scene, view, r.last_tiles, positional)
    assert left_out >= 10


def test_spot_off_its_cone_is_left_out_exactly(make_renderer, always_prepass):
    """With a zero budget only exact zeros are dropped: a narrow spot on the floor."""
    scene = Scene(global_ambient=(0.0, 0.0, 0.0))
    scene.add(MeshNode("floor", plane(20, 20, subdivisions=4), Material(diffuse=(1, 1, 1))))
    scene.add(LightNode(SpotLight(position=(0, 3, -3), direction=(0, -1, 0), cutoff=12,
                                  exponent=2, intensity=2.0)))
    scene.update(0, 0)
    view = V8.view(Head.looking(**VIEW))
    r = make_renderer(W, H, light_culling=True, mode="hdr", cull_error=0.0)
    img = r.render_linear(scene, view)
    tiles = r.last_tiles
    ty, tx = _tile_of_pixels(tiles, H, W)
    out = ~tiles.keep[ty, tx, 0]
    lit = img.max(axis=2) > 0
    assert 0.3 < out.mean() < 0.995 and lit.any()
    assert not lit[out].any()                          # nothing at all where it is left out
    full = make_renderer(W, H, mode="hdr", light_culling=False).render_linear(scene, view)
    np.testing.assert_allclose(img, full, atol=FLOAT_TOL)


@pytest.mark.parametrize("prepass", [True, False])
def test_lists_too_long_for_the_tiles_block_use_larger_tiles(make_renderer, always_prepass,
                                                             monkeypatch, prepass):
    """Up to 24 lights in each of 30 tiles (16 px) need up to 420 words, more than a
    256-word Tiles block: the tiles grow until the lists fit, and the image stays the
    same. Tiles whose heads and offsets alone would fill half the block are not tried."""
    scene, view = _park(seed=13), V8.view(Head.looking(**VIEW))
    want = make_renderer(W, H, mode="hdr", light_culling=False).render_linear(scene, view)
    small = make_renderer(W, H, light_culling=True, mode="hdr", cull_error=0.0,
                          depth_prepass=prepass)
    small._list_words = 256
    got = small.render_linear(scene, view)
    assert small.last_tiles.tile == 32 and small.last_tiles.counts.max() > 16
    np.testing.assert_allclose(got, want, atol=FLOAT_TOL)
    every = make_renderer(W, H, mode="hdr", light_culling=False)
    every.render_linear(scene, view)                # one tile, every light in its list
    assert every.last_tiles.counts.shape == (1, 1) and every.last_tiles.counts[0, 0] == 24
    culled = make_renderer(W, H, light_culling=True, mode="hdr", cull_error=2e-3,
                           depth_prepass=prepass)
    culled._list_words = 64
    got = culled.render_linear(scene, view)
    tiles = culled.last_tiles
    assert tiles.tile > 16 and len(tiles.block_words()) == tiles.block_size() <= 64
    assert culled.stats["prepass"] is prepass
    assert np.abs(got.astype(np.float64) - want).max() <= 2e-3 + FLOAT_TOL
    fine = make_renderer(W, H, light_culling=True, mode="hdr", cull_error=2e-3,
                         depth_prepass=prepass, tile_size=4)
    fine._list_words = 256                  # 4 px: 432 tiles; 8 px: 108; 16 px: 30
    sizes = []
    real = renderer_module.tile_light_lists
    monkeypatch.setattr(renderer_module, "tile_light_lists",
                        lambda *a, **k: sizes.append(k["tile"]) or real(*a, **k))
    got = fine.render_linear(scene, view)
    assert min(sizes) == 16 and fine.last_tiles.block_size() <= 256
    assert np.abs(got.astype(np.float64) - want).max() <= 2e-3 + FLOAT_TOL


@pytest.mark.parametrize("mode", ["ldr", "hdr"])
@pytest.mark.parametrize("prepass", [True, False])
def test_deferred_lighting_draws_what_forward_lighting_draws(make_renderer, always_prepass,
                                                              monkeypatch, mode, prepass):
    """The G-buffer path (default without MSAA) against drawing every mesh lit: same
    lists, same shader code, so the same pixels — with a textured and a shiny object, a
    spot, a beam and the background in view."""
    scene, view = _park(seed=17), V8.view(Head.looking(**VIEW))
    checker = np.kron([[1, 0], [0, 1]], np.ones((8, 8)))[..., None] * [200, 120, 40] + 30
    scene.add(MeshNode("crate2", box((1, 1, 1)),
                       Material(diffuse=(0.9, 0.9, 0.9), texture=checker.astype(np.uint8)),
                       translation=(0.5, 0.5, -2.0)))
    scene.add(LightNode(SpotLight(position=(0, 4, -4), direction=(0, -1, 0.2), cutoff=25,
                                  exponent=3, beam=Beam(length=5.0), intensity=2.0)))
    scene.update(0, 0)
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", 0.0)
    got, want = (make_renderer(W, H, light_culling=True, mode=mode, deferred=d,
                               depth_prepass=prepass)
                 for d in (True, False))
    a, b = got.render_linear(scene, view), want.render_linear(scene, view)
    # G-buffer draws + one lighting draw per kind of tile (list or not, specular or not)
    assert want.stats["draws"] + 1 <= got.stats["draws"] <= want.stats["draws"] + 4
    assert got.stats["prepass"] is prepass and got.stats["deferred"]
    assert not want.stats["deferred"]
    assert (a.max(axis=2) > 0.1).mean() > 0.15         # well lit in parts
    assert (a == np.float32(scene.background[0])).all(axis=2).any()   # background kept
    np.testing.assert_allclose(a, b, atol=FLOAT_TOL if mode == "hdr" else 1 / 255 + 1e-6)
    if mode == "ldr":
        assert np.mean(a != b) < 1e-3                  # a level now and then (rounding)


@pytest.mark.parametrize("eye", ["left", "right"])
def test_deferred_positions_hold_far_away_and_off_axis(make_renderer, monkeypatch, eye):
    """The G-buffer stores the linear eye depth (float32) and lit.frag rebuilds the
    position along the pixel's ray through this eye's (off-axis) frustum: lanterns
    0.3 m above a ground seen 20–75 m away light it as in forward shading. (A position
    from the 24-bit depth buffer, ≈ 6 mm off at 70 m, misses by ≈ 1e-2 here.) A ball
    near the eye shows the octahedral normals at every angle, highlights included."""
    scene = Scene(global_ambient=(0.02, 0.02, 0.03))
    scene.add(MeshNode("ground", plane(40, 90, subdivisions=16),
                       Material(diffuse=(0.6, 0.6, 0.55)), translation=(0, 0, -40)))
    scene.add(MeshNode("ball", sphere(0.5, segments=32, rings=16),
                       Material(diffuse=(0.3, 0.5, 0.8), specular=(0.6, 0.6, 0.6),
                                shininess=40), translation=(0.4, 1.3, 1.0)))
    for x, z in ((-3, -20), (2, -35), (-1, -50), (4, -62), (0, -75)):
        scene.add(LightNode(PointLight(position=(x, 0.3, z), attenuation=(0, 0, 1),
                                       intensity=0.2)))
    scene.add(LightNode(PointLight(position=(1.5, 2.5, 3.0), attenuation=(1, 0, 0))))
    scene.update(0, 0)
    left, right = V8.views(Head.looking((0, 1.7, 4), (0, -0.04, -1)), convergence_m=2.0)
    view = left if eye == "left" else right
    assert view.projection()[0, 2] != 0.0           # off-axis
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", 0.0)
    got, want = (make_renderer(160, 120, mode="hdr", deferred=d, light_culling=False)
                 for d in (True, False))
    a, b = got.render_linear(scene, view), want.render_linear(scene, view)
    assert got.stats["deferred"] and not want.stats["deferred"]
    assert (a[:60].max(axis=2) > 0.05).mean() > 0.01           # far pools of light drawn
    np.testing.assert_allclose(a, b, atol=FLOAT_TOL)


def test_msaa_uses_the_lists_without_a_prepass(make_renderer, always_prepass):
    """Linear colour within the budget; in LDR each sample is rounded to 8 bits (≤ 1 level
    apart) and the resolve rounds their mean once more, so ≤ 2 levels."""
    scene, view = _park(seed=5), V8.view(Head.looking(**VIEW))
    r = make_renderer(W, H, light_culling=True, samples=2, mode="hdr", cull_error=0.5 / 255)
    got = r.render_linear(scene, view).astype(np.float64)
    assert r.stats["prepass"] is False and r.last_tiles.counts.mean() < 24
    want = make_renderer(W, H, samples=2, mode="hdr", light_culling=False).render_linear(
        scene, view)
    assert np.abs(got - want).max() <= 0.5 / 255 + FLOAT_TOL
    r = make_renderer(W, H, light_culling=True, samples=2)
    got = render_image(r, scene, view).astype(int)
    want = render_image(make_renderer(W, H, samples=2, light_culling=False), scene, view)
    assert np.abs(got - want.astype(int)).max() <= 2


def test_bad_culling_settings_are_refused(gl_ctx):
    with pytest.raises(ValueError, match="cull_error"):
        renderer_module.Renderer(8, 8, ctx=gl_ctx,
                                 options=RenderOptions(cull_error=float("nan")))
    with pytest.raises(ValueError, match="tile_size"):
        renderer_module.Renderer(8, 8, ctx=gl_ctx, options=RenderOptions(tile_size=2))


# --- the lists against a straightforward reference -------------------------------------
# tile_light_lists evaluates narrow spots only in the tiles their cone may reach and the
# other lights densely; the reference below evaluates every light in every tile of the
# window (the algorithm as first written). Both must give the same bounds and lists,
# bit for bit.

def _reference_brackets(surfaces, pack, rows, p, dist, projection, edges_x, edges_y, depth):
    col, amb = pack.diffuse[rows], pack.ambient[rows]
    ndl = lit = None
    if depth is not None and surfaces.flat.any():
        inv = np.linalg.inv(np.asarray(projection, np.float64))
        gx, gy = np.meshgrid(edges_x, edges_y)
        e = np.stack([gx, gy, np.zeros_like(gx), np.ones_like(gx)], -1) @ inv.T
        e = e[..., :3] / e[..., 3:]
        rays = e / -e[..., 2:3]
        nr = surfaces.normal
        near, far = depth
        low = np.full(nr.shape[:2], np.inf)
        for a in (0, 1):
            for c in (0, 1):
                v = np.einsum("ijk,ijk->ij", nr, rays[a:a + nr.shape[0], c:c + nr.shape[1]])
                low = np.minimum(low, np.minimum(near * v, far * v))
        low = np.where(surfaces.flat, low - 1e-4, -np.inf)
        height = np.einsum("ijk,nk->nij", nr, p) - low[None]
        height += 1e-5 * np.linalg.norm(p, axis=1)[:, None, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndl = np.minimum(np.fmax(height / dist, 0.0), 1.0)
        if (surfaces.specular[surfaces.flat] > 0).any():
            lit = height > 0
    b = np.zeros(dist.shape)
    for c in range(3):
        term = np.multiply.outer(col[:, c], surfaces.diffuse[..., c])
        if ndl is not None:
            term = term * ndl
        s = np.multiply.outer(col[:, c], surfaces.specular[..., c])
        if lit is not None:
            s = s * lit
        term = term + s + np.multiply.outer(amb[:, c], surfaces.ambient[..., c])
        b = np.maximum(b, term)
    return b


def _reference_off_cone(p, axis, tan_half, length, slack, sides, depth):
    n = len(p)
    t_lo, t_hi = np.zeros((n, 1, 1)), length[:, None, None]
    if depth is not None:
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
        s_apex = p @ planes[:, :3].T + planes[:, 3][None]
        na = axis @ planes[:, :3].T
        grow = na + tan_half[:, None] * np.sqrt(np.maximum(0.0, 1.0 - na * na))
        s_apex, grow = ((s_apex[:, None, :], grow[:, None, :]) if columns
                        else (s_apex[:, :, None], grow[:, :, None]))
        with np.errstate(invalid="ignore"):
            top = np.where(grow >= 0, t_hi, t_lo) * grow + s_apex
        off = off | (top < -slack[:, None, None])
    return off


def _reference_lists(pack, view, projection, width, height, *, tile, error, bracket,
                     cull=True, depth=None, surfaces=None):
    """``(keep, bounds)``: every light evaluated in every tile of the window."""
    from lightamp.render import tiling as t
    tiles_x, tiles_y = -(-width // tile), -(-height // tile)
    rows = np.flatnonzero(pack.positional)
    n = len(rows)
    view = np.asarray(view, np.float64)
    p = pack.position[rows] @ view[:3, :3].T + view[:3, 3]
    axis = pack.direction[rows] @ view[:3, :3].T
    k = pack.attenuation[rows]
    b = np.asarray(bracket, np.float64)[rows]
    r0, r1, c0, c1 = 0, tiles_y, 0, tiles_x
    if depth is not None and cull:
        (r0, r1, c0, c1), depth, surfaces = t._drawn_window(depth, surfaces)
    left, right, bottom, top = t._side_planes(projection, width, height, tile)
    left, right, bottom, top = left[c0:c1], right[c0:c1], bottom[r0:r1], top[r0:r1]

    def outside(planes):
        return np.maximum(0.0, -(p @ planes[:, :3].T + planes[:, 3][None]))

    dist = np.maximum(np.maximum(outside(left), outside(right))[:, None, :],
                      np.maximum(outside(bottom), outside(top))[:, :, None])
    z = None
    if depth is not None:
        empty = depth[..., 0] > depth[..., 1]
        z = np.where(empty, 0.0, depth[..., 0]), np.where(empty, 0.0, depth[..., 1])
        pz = -p[:, 2]
        dist = np.maximum(dist, np.subtract.outer(-pz, -z[0]))
        dist = np.maximum(dist, np.subtract.outer(pz, z[1]))
        if surfaces is not None:
            none = ~empty[..., None]
            surfaces = t.TileSurfaces(surfaces.ambient * none, surfaces.diffuse * none,
                                      surfaces.specular * none, surfaces.normal,
                                      surfaces.flat & ~empty, surfaces.covered & ~empty)
    bt = b[:, None, None] if surfaces is None else _reference_brackets(
        surfaces, pack, rows, p, dist, projection, t._edges(width, tile)[c0:c1 + 1],
        t._edges(height, tile)[r0:r1 + 1], z)
    with np.errstate(invalid="ignore"):
        bounds = np.where(bt > 0, bt * t._attenuation(k, dist), 0.0)
    cos_wide = np.clip(pack.cos_cutoff[rows] - t._COS_SLACK, -1.0, 1.0)
    sp = np.flatnonzero(pack.spot[rows] & (cos_wide > 1e-3))
    if len(sp):
        inv = np.linalg.inv(np.asarray(projection, np.float64))
        corners = np.array([[x, y, 1.0, 1.0] for x in (-1, 1) for y in (-1, 1)]) @ inv.T
        far = float(np.max(np.linalg.norm(corners[:, :3] / corners[:, 3:], axis=1)))
        ps, ks, bs = p[sp], k[sp], b[sp]
        visible = np.linalg.norm(ps, axis=1) + 2.0 * far
        length = np.minimum(visible, t._reach_distance(
            bs, ks, error * t._TRUNCATION_SHARE / max(n, 1)))
        cw = cos_wide[sp]
        slack = t._GEOMETRIC_SLACK + t._RELATIVE_SLACK * (np.linalg.norm(ps, axis=1) + length)
        off = _reference_off_cone(ps, axis[sp], np.sqrt(1.0 - cw ** 2) / cw, length, slack,
                                  (left, right, bottom, top), z)
        tail = np.where((length < visible)[:, None, None], bs[:, None, None]
                        * t._attenuation(ks, np.maximum(dist[sp], length[:, None, None])), 0.0)
        bounds[sp] = np.where(off, np.minimum(bounds[sp], tail), bounds[sp])
    if depth is not None and surfaces is None:
        bounds = np.where(empty[None], 0.0, bounds)
    full = np.zeros((tiles_y, tiles_x, n))
    full[r0:r1, c0:c1] = np.moveaxis(bounds, 0, -1)
    keep = np.ones((tiles_y, tiles_x, n), bool)
    if cull and n:
        u = full.reshape(-1, n)
        ordered = np.sort(u, axis=1)
        over = np.cumsum(ordered, axis=1) > 2 * (1 - 1e-6) * error
        cut = np.where(over[:, -1], ordered[np.arange(len(u)), np.argmax(over, axis=1)],
                       np.inf)
        keep = ((u >= cut[:, None]) & (u > 0)).reshape(keep.shape)
    return keep, full


def _list_calls(make_renderer, monkeypatch, scene, view, **kwargs):
    """The arguments of every tile_light_lists call while rendering ``scene``."""
    calls = []
    real = renderer_module.tile_light_lists

    def record(*args, **kw):
        calls.append((args, kw))
        return real(*args, **kw)

    monkeypatch.setattr(renderer_module, "tile_light_lists", record)
    make_renderer(W, H, light_culling=True, mode="hdr", **kwargs).render_linear(scene, view)
    monkeypatch.setattr(renderer_module, "tile_light_lists", real)
    return calls


def _far_park():
    """The park, plus what takes the rare paths: a spot with a black bracket (its cone
    truncated at length 0), a light with no constant attenuation, a spot aimed at the
    viewer and a wide one."""
    scene = _park(seed=19)
    scene.add(LightNode(SpotLight(position=(0.5, 2.0, -4.0), direction=(0, -1, 0),
                                  cutoff=30, color=(0, 0, 0), ambient=(0, 0, 0))))
    scene.add(LightNode(PointLight(position=(-2.0, 1.0, -5.0), attenuation=(0, 1.0, 1.0),
                                   intensity=0.2)))
    scene.add(LightNode(SpotLight(position=(0.0, 1.5, -8.0), direction=(0, -0.2, 1),
                                  cutoff=10, attenuation=(1, 0.2, 0.1))))
    scene.add(LightNode(SpotLight(position=(3.0, 2.5, -6.0), direction=(0, -1, 0),
                                  cutoff=89.99)))
    scene.update(0, 0)
    return scene


def _walls(seed=23):
    """A patch of floor on the left and a shiny wall on the right, apart on screen: flat
    tiles with two normals, specular on flat tiles."""
    rng = np.random.default_rng(seed)
    scene = Scene(global_ambient=(0.02, 0.02, 0.03))
    scene.add(MeshNode("floor", plane(3, 6), Material(diffuse=(0.6, 0.6, 0.55)),
                       translation=(-2.5, 0, -5)))
    s = np.sqrt(0.5)
    scene.add(MeshNode("wall", plane(6, 3), Material(diffuse=(0.4, 0.5, 0.4),
                                                     specular=(0.3, 0.3, 0.3), shininess=10),
                       translation=(2.5, 2.0, -6.0), rotation=(0, 0, s, s)))
    for k in range(16):
        pos = (rng.uniform(-4, 4), rng.uniform(0.5, 3.0), rng.uniform(-9, -2))
        light = (PointLight(position=pos, attenuation=(1, 1.0, 4.0), intensity=0.4) if k % 2
                 else SpotLight(position=pos, direction=(rng.uniform(-1, 1), -1, 0),
                                cutoff=rng.uniform(10, 30), attenuation=(1, 0.5, 1.0)))
        scene.add(LightNode(light))
    scene.update(0, 0)
    return scene


@pytest.mark.parametrize("sparse", [True, False])
@pytest.mark.parametrize("prepass", [True, False])
def test_lists_equal_the_dense_reference(make_renderer, always_prepass, monkeypatch, prepass,
                                         sparse):
    """Spots evaluated in the tiles their cone may reach (``sparse``, as with many spots
    or tiles) or in every tile: the same as the reference."""
    from lightamp.render import tiling
    monkeypatch.setattr(tiling, "_SPARSE_FROM", 0 if sparse else 10**9)
    view = V8.view(Head.looking(**VIEW))
    checked = left_out = depths = 0
    for scene in (_park(seed=3), _far_park(), _walls()):
        for args, kw in _list_calls(make_renderer, monkeypatch, scene, view,
                                    depth_prepass=prepass, cull_error=2e-3):
            variants = [kw, dict(kw, error=0.0), dict(kw, error=0.5), dict(kw, cull=False)]
            depths += kw["depth"] is not None
            if kw["depth"] is not None:
                nothing = kw["depth"].copy()
                nothing[..., 0], nothing[..., 1] = 1.0, 0.0        # no tile drawn
                some = kw["depth"].copy()
                some[:, :2] = nothing[:, :2]                      # a window of columns
                variants += [dict(kw, surfaces=None), dict(kw, depth=nothing),
                             dict(kw, depth=some), dict(kw, depth=some, cull=False)]
            for v in variants:
                got = renderer_module.tile_light_lists(*args, **v)
                keep, bounds = _reference_lists(*args, **v)
                np.testing.assert_array_equal(got.bounds, bounds)
                np.testing.assert_array_equal(got.keep, keep)
                np.testing.assert_array_equal(got.counts, keep.sum(axis=2))
                if v is kw:
                    left_out += int((~keep).sum())
                checked += 1
    assert checked >= (36 if prepass else 24) and left_out > 100
    assert (depths > 0) is prepass


def test_lists_without_positional_lights_or_spots_in_view(make_renderer, always_prepass,
                                                          monkeypatch):
    from lightamp.render import tiling
    monkeypatch.setattr(tiling, "_SPARSE_FROM", 0)
    view = V8.view(Head.looking(**VIEW))
    moon = Scene()
    moon.add(MeshNode("floor", plane(20, 20), Material()))
    moon.add(LightNode(DirectionalLight(direction=(0.2, -1, -0.3))))
    behind = _park(seed=29, n_lights=0)                   # spots behind the head only
    for x in (-2.0, 0.0, 2.0):
        behind.add(LightNode(SpotLight(position=(x, 2.0, 8.0), direction=(0, -0.3, 1),
                                       cutoff=20)))
    for scene in (moon, behind):
        scene.update(0, 0)
        calls = _list_calls(make_renderer, monkeypatch, scene, view)
        assert calls
        for args, kw in calls:
            got = renderer_module.tile_light_lists(*args, **kw)
            keep, bounds = _reference_lists(*args, **kw)
            np.testing.assert_array_equal(got.bounds, bounds)
            np.testing.assert_array_equal(got.keep, keep)
            assert got.keep.shape[2] == (0 if scene is moon else 3)


def test_bracket_bounds_is_the_largest_bracket_over_materials_and_channels():
    from lightamp.render.lightpack import pack_lights
    from lightamp.render.tiling import bracket_bounds
    scene = _far_park()
    pack = pack_lights(scene)
    rng = np.random.default_rng(2)
    mats = [Material(ambient=tuple(rng.uniform(0, 0.3, 3)), diffuse=tuple(rng.uniform(0, 1, 3)),
                     specular=tuple(rng.uniform(0, 1, 3)) if k % 3 else (0, 0, 0))
            for k in range(12)]
    mats += mats[:5]                                      # the same colours twice
    want = np.zeros(len(pack))
    for m in mats:
        for c in range(3):
            want = np.maximum(want, m.ambient[c] * pack.ambient[:, c]
                              + (m.diffuse[c] + m.specular[c]) * pack.diffuse[:, c])
    got = bracket_bounds(pack, iter(mats))
    np.testing.assert_array_equal(got, want)
    assert (got > 0).sum() >= len(pack) - 2               # the black spot is 0
    np.testing.assert_array_equal(bracket_bounds(pack, []), np.zeros(len(pack)))


def test_without_culling_one_tile_lists_every_light_with_the_drawn_materials():
    from lightamp.render.lightpack import pack_lights
    from lightamp.render.tiling import every_light_lists
    scene = _park(seed=3)
    pack = pack_lights(scene)
    shiny = Material(diffuse=(0.1, 0.2, 0.3), specular=(0.7, 0.6, 0.5))
    dull = Material(diffuse=(0.4, 0.1, 0.0))
    covers, tiles = every_light_lists(pack, [dull, shiny, dull], W, H, 128, 1e-3)
    n = int(pack.positional.sum())
    assert n == 24 and tiles.counts.tolist() == [[n]] and tiles.keep.all()
    assert tiles.first_slot == len(pack) - n and tiles.left_out_bound().max() == 0
    assert len(tiles.block_words()) == tiles.block_size()
    np.testing.assert_array_equal(covers.diffuse[0, 0], (0.4, 0.2, 0.3))
    np.testing.assert_array_equal(covers.specular[0, 0], (0.7, 0.6, 0.5))
    assert covers.covered.all() and not covers.flat.any()
    empty, _ = every_light_lists(pack, [], W, H, 128, 1e-3)
    assert not empty.covered.any()
    with pytest.raises(ValueError, match="does not cover"):
        every_light_lists(pack, [dull], W, H, 64, 1e-3)
