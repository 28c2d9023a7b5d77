"""Rendered pixels against the CPU evaluation of OpenGL 2.1's lighting equation.

Sample points are pixel centres; a CPU ray cast finds the surface point and the
interpolated normal there, and ``lightamp.render.reference.shade`` evaluates the equation
in world coordinates (float64). Tolerances: LDR images (uint8) within 1 level of
``round(255 · reference)``, i.e. 8-bit rounding plus float32 shading error; HDR linear
(float32 target) within 2e-4 relative + 2e-4 absolute.
"""

import numpy as np
import pytest

import lightamp.render.renderer as renderer_module
from lightamp.core import PROFILES, DirectionalLight, Head, PointLight, SpotLight
from lightamp.core.transforms import quat_from_axis_angle
from lightamp.outputs import render_image
from lightamp.render.reference import intersect, shade, world_pixel_rays
from lightamp.scene import LightNode, Material, MeshNode, Scene, box, plane, sphere

V8 = PROFILES["v8"]
W, H = 64, 48


def _world_mesh(node):
    m = node.mesh.transformed(node.world_matrix)
    return m.positions, m.normals, m.indices


def _reference(scene, view, stride=3, clamp=True):
    """(pixels (N, 2), expected colours (N, 3), surface points, normals) of sample hits."""
    rows, cols = np.mgrid[1:H:stride, 1:W:stride]
    pix = np.stack([rows.ravel(), cols.ravel()], 1)
    o, d = world_pixel_rays(view.view_matrix(), view.projection(), W, H, pix)
    best_t = np.full(len(pix), np.inf)
    colour = np.zeros((len(pix), 3))
    pts_all = np.zeros((len(pix), 3))
    nrm_all = np.zeros((len(pix), 3))
    lights = [n.light for n in scene.light_nodes()]
    eff = [n.effective for n in scene.light_nodes()]
    for node in scene.mesh_nodes():
        hit, t, pts, nrm = intersect(*_world_mesh(node), o, d)
        closer = hit & (t < best_t)
        if closer.any():
            best_t[closer] = t[closer]
            pts_all[closer], nrm_all[closer] = pts[closer], nrm[closer]
            colour[closer] = shade(pts[closer], nrm[closer], view.position,
                                   node.material, lights, eff, scene.global_ambient,
                                   clamp=clamp)
    keep = np.isfinite(best_t)
    return pix[keep], colour[keep], pts_all[keep], nrm_all[keep]



@pytest.fixture(autouse=True, params=["forward", "deferred"])
def shading(request, monkeypatch):
    """Every test here runs with forward and with deferred lighting (whatever the light
    count would choose)."""
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS",
                        float("inf") if request.param == "forward" else 0.0)
    return request.param


def _check_ldr(make_renderer, scene, view, *, min_samples=40):
    scene.update(0.0, 0.0)
    img = render_image(make_renderer(W, H), scene, view)
    pix, ref, _, _ = _reference(scene, view)
    assert len(pix) >= min_samples
    got = img[pix[:, 0], pix[:, 1]].astype(int)
    want = np.round(ref * 255).astype(int)
    assert np.abs(got - want).max() <= 1, np.abs(got - want).max()
    assert np.ptp(want) > 30  # the samples really vary: a flat result would not pass
    return ref


def _check_hdr(make_renderer, scene, view):
    scene.update(0.0, 0.0)
    lin = make_renderer(W, H, mode="hdr").render_linear(scene, view)
    pix, ref, _, _ = _reference(scene, view, clamp=False)
    got = lin[pix[:, 0], pix[:, 1]].astype(np.float64)
    np.testing.assert_allclose(got, ref, rtol=2e-4, atol=2e-4)
    return ref


def _floor_scene(light, material=None, **scene_kw):
    scene = Scene(**scene_kw)
    scene.add(MeshNode("floor", plane(8, 8, subdivisions=2),
                       material or Material(diffuse=(0.9, 0.7, 0.5), specular=(0.5, 0.5, 0.5),
                                            shininess=16)))
    scene.add(LightNode(light))
    return scene


VIEW = dict(position=(0.0, 3.0, 3.5), forward=(0.0, -0.8, -1.0))


def test_directional_light_on_a_plane(make_renderer):
    scene = _floor_scene(DirectionalLight(direction=(0.4, -1.0, -0.3), color=(1.0, 0.9, 0.8),
                                          ambient=(0.1, 0.1, 0.2)))
    ref = _check_ldr(make_renderer, scene, V8.view(Head.looking(**VIEW)))
    _check_hdr(make_renderer, scene, V8.view(Head.looking(**VIEW)))
    assert ref.max() < 1  # unsaturated, so LDR compares the full equation


def test_point_light_attenuation_on_a_plane(make_renderer):
    light = PointLight(position=(0.5, 1.2, -0.5), attenuation=(0.5, 0.3, 0.4), intensity=2.5)
    scene = _floor_scene(light)
    _check_ldr(make_renderer, scene, V8.view(Head.looking(**VIEW)))
    ref = _check_hdr(make_renderer, scene, V8.view(Head.looking(**VIEW)))
    assert ref.max() / ref.min() > 5  # attenuation makes a real gradient


@pytest.mark.parametrize("exponent", [0.0, 12.0])
def test_spot_inside_and_outside_the_cutoff(make_renderer, exponent):
    spot = SpotLight(position=(0.0, 2.0, -1.0), direction=(0.2, -1.0, 0.1), cutoff=25.0,
                     exponent=exponent, attenuation=(1.0, 0.1, 0.0), intensity=1.5)
    scene = _floor_scene(spot, global_ambient=(0.1, 0.1, 0.1))
    view = V8.view(Head.looking(**VIEW))
    _check_ldr(make_renderer, scene, view)
    _check_hdr(make_renderer, scene, view)
    # Both sides of the cutoff are among the samples.
    _, _, pts, _ = _reference(scene, view)
    to_p = pts - np.asarray(spot.position)
    cs = (to_p / np.linalg.norm(to_p, axis=1, keepdims=True)) @ np.asarray(spot.direction)
    cos_cut = np.cos(np.radians(spot.cutoff))
    assert (cs > cos_cut + 1e-3).sum() >= 10 and (cs < cos_cut - 1e-3).sum() >= 10


def test_sphere_with_specular_highlight_and_mixed_lights(make_renderer):
    scene = Scene(global_ambient=(0.05, 0.05, 0.05))
    ball = scene.add(MeshNode("ball", sphere(1.0, segments=24, rings=12),
                              Material(ambient=(0.3, 0.1, 0.1), diffuse=(0.7, 0.3, 0.2),
                                       specular=(0.8, 0.8, 0.8), shininess=24,
                                       emission=(0.02, 0.0, 0.05)),
                              translation=(0, 0, -4), scale=(1.2, 1.0, 1.0),
                              rotation=quat_from_axis_angle((0, 0, 1), 0.3)))
    scene.add(LightNode(PointLight(position=(1.5, 2.0, -1.5), attenuation=(1, 0.1, 0.05))))
    scene.add(LightNode(DirectionalLight(direction=(-1, 0, -0.3), color=(0.2, 0.3, 0.6))))
    scene.add(LightNode(SpotLight(position=(-2, 0.5, -2), direction=(1, -0.1, -1), cutoff=30,
                                  exponent=4, color=(0.3, 0.6, 0.2))))
    view = V8.view(Head((0, 0, 0)))
    ref = _check_ldr(make_renderer, scene, view, min_samples=30)
    _check_hdr(make_renderer, scene, view)
    assert ball.world_visible and ref.max() > 0.9  # the highlight is in the samples


def test_sixty_four_lights_of_every_kind_in_one_pass(make_renderer):
    rng = np.random.default_rng(5)
    scene = Scene(global_ambient=(0.02, 0.02, 0.02))
    scene.add(MeshNode("floor", plane(10, 10, subdivisions=4),
                       Material(diffuse=(0.6, 0.6, 0.6), specular=(0.3, 0.3, 0.3),
                                shininess=8)))
    scene.add(MeshNode("crate", box((1, 1, 1)), Material(diffuse=(0.5, 0.4, 0.2)),
                       translation=(0, 0.5, -1)))
    for k in range(64):
        col = tuple(rng.uniform(0.2, 1.0, 3))
        pos = (rng.uniform(-4, 4), rng.uniform(0.5, 3), rng.uniform(-4, 2))
        kind = k % 3
        if kind == 0:
            light = PointLight(position=pos, color=col, attenuation=(1, 0.5, 1.0),
                               intensity=rng.uniform(0, 3))
        elif kind == 1:
            light = SpotLight(position=pos, direction=(rng.uniform(-1, 1), -1, rng.uniform(-1, 1)),
                              cutoff=rng.uniform(10, 60), exponent=rng.uniform(0, 20),
                              color=col, attenuation=(1, 0.2, 0.3), intensity=rng.uniform(0, 3))
        else:
            light = DirectionalLight(direction=(rng.uniform(-1, 1), -1, rng.uniform(-1, 1)),
                                     color=tuple(np.asarray(col) * 0.05))
        scene.add(LightNode(light))
    scene.update(0, 0)
    for node in scene.light_nodes()[::4]:
        node.set_effective(node.base * 3.0)  # amplified values above 1 reach the shader
    view = V8.view(Head.looking(**VIEW))
    _check_hdr(make_renderer, scene, view)
    _check_ldr(make_renderer, scene, view)


def test_disabled_light_contributes_nothing(make_renderer):
    light = PointLight(position=(0, 1, -1), ambient=(0.5, 0.5, 0.5))
    scene = _floor_scene(light)
    scene.update(0, 0)
    r = make_renderer(W, H, mode="hdr")
    on = r.render_linear(scene, V8.view(Head.looking(**VIEW)))
    light.enabled = False
    off = r.render_linear(scene, V8.view(Head.looking(**VIEW)))
    pix, ref, _, _ = _reference(scene, V8.view(Head.looking(**VIEW)), clamp=False)
    np.testing.assert_allclose(off[pix[:, 0], pix[:, 1]], ref, atol=2e-4)
    assert on.sum() > off.sum()


def test_texture_modulates_the_lit_colour(make_renderer):
    cells = np.zeros((8, 8), np.uint8)
    cells[::2, ::2] = cells[1::2, 1::2] = 255
    # 8 texels per cell: bilinear magnification blends only at cell edges.
    checker = np.repeat(np.repeat(cells, 8, 0), 8, 1)[..., None].repeat(3, 2)
    tex_mat = Material(diffuse=(0.8, 0.8, 0.8), texture=checker)
    scene = _floor_scene(DirectionalLight(direction=(0, -1, 0)), tex_mat)
    scene.update(0, 0)
    r = make_renderer(W, H)
    img = render_image(r, scene, V8.view(Head.looking((0, 6, 0), (0, -1, 0), up=(0, 0, -1))))
    plain = _floor_scene(DirectionalLight(direction=(0, -1, 0)), Material(diffuse=(0.8,) * 3))
    plain.update(0, 0)
    ref = render_image(r, plain, V8.view(Head.looking((0, 6, 0), (0, -1, 0), up=(0, 0, -1))))
    # White squares keep the lit colour, black squares go to 0; nothing gets brighter.
    assert np.all(img.astype(int) <= ref.astype(int) + 1)
    assert (img[..., 0] < 5).mean() > 0.2 and (np.abs(img.astype(int) - ref) <= 1).mean() > 0.2
