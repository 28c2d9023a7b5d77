"""The scene's light table through the frame loop and the GPU pack: every change to a light,
its node or the graph is picked up, equal to a computation from scratch."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from lightamp.core import (
    Amplifier,
    Beam,
    DirectionalLight,
    Head,
    PointLight,
    SpotLight,
    presets,
)
from lightamp.render.lightpack import pack_lights
from lightamp.scene import FrameLoop, LightNode, Node, Scene

DT = 1 / 60


def _scene():
    scene = Scene()
    heli = scene.add(Node("heli", translation=(0, 20, -30),
                          on_update=lambda n, t, dt: setattr(n, "translation",
                                                             (10 * np.cos(t), 20, -30))))
    heli.add(LightNode(presets.helicopter_lamp())).look_at((0, 1.7, 0))
    scene.add(LightNode(PointLight(position=(0.5, 1.7, -4), name="bulb", gain_d=2.0)))
    scene.add(LightNode(SpotLight(position=(-3, 3, -4), direction=(0, -1, 0.2), name="spot",
                                  cutoff=40, exponent=4, attenuation=(1, 0.1, 0.01))))
    scene.add(LightNode(DirectionalLight(direction=(0.2, -1, 0.1), name="moon",
                                         color=(0.2, 0.2, 0.3))))
    post = scene.add(Node("post", translation=(2, 0, -8)))
    post.add(LightNode(PointLight(name="lantern", color=(1, 0.6, 0.3)),
                       translation=(0, 2, 0)))
    return scene


def _reference_pack(scene):
    """The pack as it was computed before the light table: light by light, from objects."""
    nodes = [n for n in scene.light_nodes() if n.light.enabled and n.world_visible]
    k = len(nodes)
    out = dict(positional=np.zeros(k, bool), spot=np.zeros(k, bool), position=np.zeros((k, 3)),
               direction=np.zeros((k, 3)), diffuse=np.zeros((k, 3)), ambient=np.zeros((k, 3)),
               cos_cutoff=np.zeros(k), attenuation=np.zeros((k, 3)), exponent=np.zeros(k))
    beams = []
    for i, node in enumerate(nodes):
        light = node.light
        out["diffuse"][i] = np.asarray(light.color) * node.effective
        out["ambient"][i] = light.ambient
        if isinstance(light, PointLight):
            out["positional"][i] = True
            out["position"][i] = light.position
            out["attenuation"][i] = light.attenuation
        if isinstance(light, (SpotLight, DirectionalLight)):
            out["direction"][i] = light.direction
        if isinstance(light, SpotLight):
            out["spot"][i] = True
            out["cos_cutoff"][i] = math.cos(math.radians(light.cutoff))
            out["exponent"][i] = light.exponent
            if light.beam is not None:
                beams.append((node, node.ratio))
    return out, beams


def _check_frame(scene, loop, head, amp, state):
    """This frame's intensities and pack equal a from-scratch computation on the objects."""
    # World geometry, as the node graph gives it (not as the table says).
    for node in scene.light_nodes():
        m = node.compute_world_matrix()
        if isinstance(node.light, PointLight):
            assert_allclose(node.light.position, m[:3, 3], atol=1e-12)
        if isinstance(node.light, (SpotLight, DirectionalLight)):
            axis = -m[:3, 2] / np.linalg.norm(m[:3, 2])
            assert_allclose(node.light.direction, axis, atol=1e-12)
    fresh = Amplifier(amp.rule, gain_d=amp.gain_d, gain_a=amp.gain_a, max_gain=amp.max_gain)
    want = fresh.update([n.light for n in scene.light_nodes()], head, DT)
    assert_allclose(state.effective, want, rtol=1e-12, atol=1e-15)
    assert_allclose([n.effective for n in scene.light_nodes()], want, rtol=1e-12, atol=1e-15)
    pack = pack_lights(scene)
    ref, beams = _reference_pack(scene)
    for name, value in ref.items():
        assert_allclose(getattr(pack, name), value, rtol=1e-12, atol=1e-12, err_msg=name)
    assert [(n.name, r) for n, r in pack.beams] == [(n.name, r) for n, r in beams]


def _edit_light(scene, name, field, value):
    setattr(scene.find(name).light, field, value)


CHANGES = [
    ("intensity", lambda s: _edit_light(s, "bulb", "intensity", 3.0)),
    ("color", lambda s: _edit_light(s, "lantern", "color", (0.1, 0.9, 0.1))),
    ("ambient", lambda s: _edit_light(s, "moon", "ambient", (0.05, 0.05, 0.05))),
    ("cutoff", lambda s: _edit_light(s, "spot", "cutoff", 75.0)),
    ("exponent", lambda s: _edit_light(s, "spot", "exponent", 0.5)),
    ("attenuation", lambda s: _edit_light(s, "bulb", "attenuation", (1, 0.5, 0))),
    ("enabled", lambda s: _edit_light(s, "searchlight", "enabled", False)),
    ("gain", lambda s: _edit_light(s, "bulb", "gain_d", None)),
    ("beam", lambda s: setattr(s.find("searchlight").light.beam, "d_max", 40.0)),
    ("beam removed", lambda s: _edit_light(s, "searchlight", "beam", None)),
    ("beam added", lambda s: _edit_light(s, "spot", "beam", Beam(0.5, 30.0))),
    ("custom update", lambda s: _edit_light(s, "lantern", "update", lambda li, v, dt: 9.0)),
    ("node moved", lambda s: setattr(s.find("post"), "translation", (0, 1.7, -3))),
    ("node turned", lambda s: s.find("spot").look_at((0, 1.7, 0))),
    ("node hidden", lambda s: setattr(s.find("post"), "visible", False)),
    ("node added", lambda s: s.find("post").add(LightNode(SpotLight(
        name="new", position=(0, 2, -5), direction=(0, -0.2, 1), cutoff=20)))),
    ("node removed", lambda s: s.root.remove(s.find("spot"))),
    ("subtree removed", lambda s: s.root.remove(s.find("post"))),
    ("light replaced", lambda s: setattr(s.find("bulb"), "light", PointLight(
        name="other", position=(0, 1.7, -2), intensity=4.0))),
]


@pytest.mark.parametrize(("what", "change"), CHANGES, ids=[c[0] for c in CHANGES])
def test_every_change_reaches_the_amplifier_and_the_pack(what, change):
    scene = _scene()
    head = Head.looking((0, 1.7, 0), (0.1, 0.2, -1))
    amp = presets.helicopter()
    loop = FrameLoop(scene, head, amp)
    before = loop.step(0.0, DT)
    _check_frame(scene, loop, head, amp, before)
    before_pack = pack_lights(scene)
    change(scene)
    state = loop.step(0.0, DT)                  # the same time and pose: only the change
    _check_frame(scene, loop, head, amp, state)
    moved = (state.effective.shape != before.effective.shape
             or not np.array_equal(state.effective, before.effective))
    after_pack = pack_lights(scene)
    packed = (len(after_pack) != len(before_pack) or any(
        not np.array_equal(getattr(after_pack, f), getattr(before_pack, f))
        for f in ("position", "direction", "diffuse", "ambient", "cos_cutoff",
                  "attenuation", "exponent")))
    assert moved or packed                      # the change did change something


def test_a_change_between_frames_reaches_the_pack_without_a_frame():
    """The renderer packs after edits made since the last frame (no step in between)."""
    scene = _scene()
    loop = FrameLoop(scene, Head(), presets.helicopter())
    loop.step(0.0, DT)
    scene.find("spot").light.cutoff = 10.0
    scene.find("bulb").light.enabled = False
    scene.find("moon").set_effective(0.5)
    pack = pack_lights(scene)
    ref, _ = _reference_pack(scene)
    for name, value in ref.items():
        assert_allclose(getattr(pack, name), value, rtol=1e-12, atol=1e-12, err_msg=name)


def test_without_amplifier_a_changed_base_is_used():
    scene = _scene()
    loop = FrameLoop(scene, Head(), None)
    loop.step(0.0, DT)
    scene.find("bulb").light.intensity = 2.5
    scene.find("moon").light.enabled = False
    state = loop.step(0.0, DT)
    want = [0.0 if not n.light.enabled else n.light.intensity for n in scene.light_nodes()]
    assert_array_equal(state.effective, want)


@pytest.mark.parametrize(
    ("name", "field", "value"),
    [("spot", "cutoff", 0.0), ("bulb", "intensity", math.nan), ("searchlight", "direction",
                                                                 (0, 0, 0)),
     ("lantern", "color", (1, 2, -1)), ("bulb", "gain_d", -1.0)],
)
def test_an_invalid_assignment_is_rejected_naming_light_and_field(name, field, value):
    scene = _scene()
    loop = FrameLoop(scene, Head(), presets.helicopter())
    loop.step(0.0, DT)
    _edit_light(scene, name, field, value)
    with pytest.raises(ValueError, match=rf"light \d+ \('{name}'\): {field}"):
        loop.step(DT, DT)
    with pytest.raises(ValueError, match=rf"light \d+ \('{name}'\): {field}"):
        pack_lights(scene)                       # nor can it reach the renderer


def test_no_nan_reaches_a_light():
    scene = _scene()

    class Broken:                                # any object with update() may amplify
        def update(self, lights, head, dt):
            return np.array([1.0, np.nan, 1.0, 1.0, 1.0])

    with pytest.raises(ValueError, match="bulb.*effective"):
        FrameLoop(scene, Head(), Broken()).step(0.0, DT)
    assert all(np.isfinite(n.effective) for n in scene.light_nodes())
    scene.find("bulb").effective = math.inf      # written behind the node's back
    with pytest.raises(ValueError, match="bulb.*effective"):
        pack_lights(scene)


def test_a_degenerate_world_axis_names_the_node():
    scene = _scene()
    squash = scene.add(Node("squash", scale=1e-7))
    squash.add(scene.find("spot")).scale = (1, 1, 1e-7)     # a world −Z axis of 1e-14
    with pytest.raises(ValueError, match="LightNode 'spot'.*−Z axis"):
        scene.update(0.0, DT)


def test_adaptation_state_is_kept_when_a_node_is_added():
    scene = _scene()
    head = Head.looking((0, 1.7, 0), (0.1, 0.2, -1))
    amp = Amplifier(gain_d=4.0, rise_s=2.0, fall_s=2.0)
    loop = FrameLoop(scene, head, amp)
    first = loop.step(0.0, DT).effective.copy()
    late = scene.add(LightNode(PointLight(name="late", position=(0, 1.7, -3)))).light
    state = loop.step(0.0, 0.0)                  # dt = 0: adapted values hold
    assert_allclose(state.effective[:-1], first)
    target = Amplifier(gain_d=4.0).update([late], head)[0]
    assert state.effective[-1] == pytest.approx(target) and target > 1.5   # starts there
