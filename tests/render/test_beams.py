"""Visible beams: additive, depth-tested without depth writes, following effective/base."""

import numpy as np

from lightamp.core import PROFILES, Beam, Head, SpotLight, presets
from lightamp.outputs import OffscreenTarget, render_image
from lightamp.scene import FrameLoop, LightNode, Material, MeshNode, Scene, box

V8 = PROFILES["v8"]

def flat_image(renderer, scene, view):
    """``render_flat`` of one view, read back."""
    with OffscreenTarget.for_renderer(renderer) as target:
        renderer.render_flat(scene, view, target)
        return target.read()

W, H = 80, 60
SIDE = dict(position=(0, 0, 0), forward=(0, 0, -1))


def _scene(wall=False, backdrop=False):
    scene = Scene(global_ambient=(0, 0, 0))
    # A lamp left of centre, 8 m away, shining to the right: seen from the side.
    lamp = scene.add(LightNode(SpotLight(position=(-3, 0, -8), direction=(1, 0, 0), cutoff=8,
                                         beam=Beam(length=6), intensity=2.0)))
    if wall:
        scene.add(MeshNode("wall", box((1.5, 3, 0.1)), Material(ambient=(0, 0, 0),
                                                                diffuse=(0, 0, 0)),
                           translation=(1.0, 0, -4)))
    if backdrop:
        scene.add(MeshNode("back", box((20, 20, 0.1)), Material(emission=(0.2, 0.2, 0.2),
                                                                ambient=(0, 0, 0),
                                                                diffuse=(0, 0, 0)),
                           translation=(0, 0, -12)))
    scene.update(0, 0)
    return scene, lamp


def test_beam_brightens_with_effective_over_base(make_renderer):
    scene, lamp = _scene()
    r = make_renderer(W, H, mode="hdr", glow=False)
    lamp.set_effective(lamp.base)
    one = r.render_linear(scene, V8.view(Head.looking(**SIDE)))
    lamp.set_effective(3 * lamp.base)
    three = r.render_linear(scene, V8.view(Head.looking(**SIDE)))
    lamp.set_effective(0.0)
    zero = r.render_linear(scene, V8.view(Head.looking(**SIDE)))
    assert one.sum() > 1.0 and zero.sum() == 0.0
    np.testing.assert_allclose(three.sum(), 3 * one.sum(), rtol=1e-4)  # additive, linear
    ldr = make_renderer(W, H, glow=False)
    lamp.set_effective(lamp.base)
    a = render_image(ldr, scene, V8.view(Head.looking(**SIDE))).astype(int).sum()
    lamp.set_effective(3 * lamp.base)
    assert render_image(ldr, scene, V8.view(Head.looking(**SIDE))).astype(int).sum() > 1.5 * a


def test_beam_is_brighter_near_axis_and_fades_with_length(make_renderer):
    scene, _ = _scene()
    r = make_renderer(W, H, mode="hdr", glow=False)
    img = r.render_linear(scene, V8.view(Head.looking(**SIDE)))
    lum = img.sum(axis=2)
    cols = np.flatnonzero(lum.sum(axis=0) > 0)
    near_col, far_col = cols[len(cols) // 5], cols[-len(cols) // 5]
    assert lum[:, near_col].max() > 2 * lum[:, far_col].max()
    column = lum[:, (near_col + far_col) // 2]
    rows = np.flatnonzero(column > 0)
    centre = column[H // 2 - 1:H // 2 + 1].max()
    assert centre > 2 * max(column[rows[0]], column[rows[-1]])


def test_beam_is_depth_tested_but_writes_no_depth(make_renderer):
    r = make_renderer(W, H, mode="hdr", glow=False)
    open_scene, _ = _scene()
    walled, _ = _scene(wall=True)
    beam = r.render_linear(open_scene, V8.view(Head.looking(**SIDE))).sum(axis=2)
    hidden = r.render_linear(walled, V8.view(Head.looking(**SIDE))).sum(axis=2)
    wall = flat_image(r, walled, V8.view(Head.looking(**SIDE))).sum(axis=2) > 0
    assert beam[wall].sum() > 1.0 and wall.sum() > 20
    assert hidden[wall].max() == 0.0                      # the wall in front hides it
    np.testing.assert_allclose(hidden[~wall], beam[~wall], atol=1e-6)
    back_only = r.render_linear(_scene(backdrop=True)[0], V8.view(Head.looking(**SIDE)))
    # Behind the beam the backdrop still shows through, with the beam added on top.
    lit = back_only.sum(axis=2)
    np.testing.assert_allclose(lit, 0.6 + beam, rtol=1e-4, atol=1e-4)


def test_glow_follows_the_lamp_and_the_ratio(make_renderer):
    scene, lamp = _scene()
    r = make_renderer(W, H, mode="hdr", beams=False, glow=True)
    lamp.set_effective(lamp.base)
    one = r.render_linear(scene, V8.view(Head.looking(**SIDE))).sum(axis=2)
    lamp.set_effective(2 * lamp.base)
    two = r.render_linear(scene, V8.view(Head.looking(**SIDE))).sum(axis=2)
    np.testing.assert_allclose(two.sum(), 2 * one.sum(), rtol=1e-4)
    row, col = np.unravel_index(np.argmax(one), one.shape)
    # The lamp at (-3, 0, -8) projects left of centre on the horizon.
    assert abs(row - H / 2) <= 2 and col < W / 2


def test_amplified_searchlight_flares_when_looked_into(make_renderer):
    scene = Scene(global_ambient=(0, 0, 0))
    lamp = scene.add(LightNode(presets.helicopter_lamp(), translation=(0, 5, -20)))
    lamp.look_at((0, 0, 0))
    r = make_renderer(W, H, mode="hdr")
    frames = []

    def draw(state):
        frames.append(r.render_linear(scene, V8.view(state.head)).sum())

    loop = FrameLoop(scene, Head(), presets.helicopter(), on_frame=draw)
    loop.head = Head.looking((0, 0, 0), (0, 5, -20))     # looking into the lamp
    into = loop.step(0.0, 1 / 60).effective[0]
    loop.head = Head.looking((0, 0, 0), (1, 0, 0.2))     # looking away
    away = loop.step(1 / 60, 1 / 60).effective[0]
    assert into > away >= 5.0
    loop.head = Head.looking((0, 0, 0), (0, 5, -20))
    loop.step(2 / 60, 1 / 60)
    assert frames[0] == frames[2] and frames[0] > 0
    # The same view with standard lighting (effective = base) is clearly darker.
    FrameLoop(scene, loop.head, None, on_frame=draw).step(3 / 60, 1 / 60)
    assert frames[0] > 1.5 * frames[3]


def test_beam_uniforms_are_each_views_products(make_renderer):
    """The cone's model-view and normal matrix and the glow's centre that each view writes
    are the view times the lamp's matrices (summed in plain floats, so checked here)."""
    from lightamp.render.lightpack import pack_lights

    renderer = make_renderer(8, 8)
    scene, lamp = _scene()
    pack = pack_lights(scene)
    rng = np.random.default_rng(5)
    heads = [Head.looking(tuple(rng.normal(size=3)), tuple(rng.normal(size=3)))
             for _ in range(4)]
    views = np.array([v.view_matrix() for h in heads for v in V8.views(h)])
    out = renderer._beam_pass.uniforms(pack, views, beam_strength=0.5, glow_strength=0.5)
    (node, _), = pack.beams
    beam = renderer._beam_pass._lamp(node.light, 0.5, 0.5)
    for view, (draw,) in zip(views, out, strict=True):
        model_view = np.frombuffer(draw.model_view, np.float32).reshape(4, 4).T
        normal = np.frombuffer(draw.normal_matrix, np.float32).reshape(3, 3).T
        np.testing.assert_allclose(model_view, view @ beam.model, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(normal, view[:3, :3] @ beam.normal, rtol=1e-6, atol=1e-6)
        center = view[:3, :3] @ beam.position + view[:3, 3]
        if center[2] < -1e-6:
            np.testing.assert_allclose(np.frombuffer(draw.center, np.float32), center,
                                       rtol=1e-6, atol=1e-6)
        else:
            assert draw.center is None
