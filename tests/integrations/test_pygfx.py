"""lightamp inside pygfx: real scenes rendered offscreen by wgpu on Mesa lavapipe.

The scene is Panda3D's test scene in lightamp's (and pygfx's) frame: the camera at the
origin, a spot LAMP 5 m ahead shining right onto a wall at x = 6.13 that faces the camera.
Looking at the lamp gives D = 1, A = 0; turning 95° right puts it behind the view (D = 0)
with the beam across the view (A = 0): back at the base, the wall still in view.
pygfx writes sRGB: pixels are compared in linear light, each within its 8-bit interval.
"""

import math

import numpy as np
import pygfx as gfx
import pytest

from lightamp.core import Amplifier, presets
from lightamp.integrations.pygfx import LightGains, attach, beam

LAMP = np.array([0.0, 0.0, -5.0])
WALL_SPOT = np.array([6.13, 0.0, -5.14])
S_F = math.tan(math.radians(7.5))


def linear(c):
    c = np.asarray(c, np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def make_scene(intensity=0.3):
    scene = gfx.Scene()
    wall = gfx.Mesh(gfx.plane_geometry(14, 14, 8, 8),
                    gfx.MeshPhongMaterial(color=(1, 1, 1), specular=(0, 0, 0), shininess=1))
    wall.local.position = (6.13, 0, -5)
    wall.local.rotation = (0, -math.sqrt(0.5), 0, math.sqrt(0.5))   # faces −X
    scene.add(wall)
    lamp = gfx.SpotLight(color=(1, 1, 1), intensity=intensity, angle=math.radians(20),
                         penumbra=0.0, decay=0.0)
    lamp.name = "lamp"
    lamp.local.position = LAMP
    lamp.target.local.position = WALL_SPOT
    scene.add(lamp)
    camera = gfx.PerspectiveCamera(120, 96 / 64, depth_range=(0.1, 100))
    scene.add(camera)
    return scene, camera, lamp


def look_at_lamp(camera):
    camera.local.position = (0, 0, 0)
    camera.look_at(LAMP)


def look_away(camera):
    camera.local.position = (0, 0, 0)
    a = math.radians(95)
    camera.look_at((math.sin(a), 0, -math.cos(a)))


def predicted(eye, gaze, lamp, lamp_dir, gain_d=1.0, gain_a=1.0):
    gaze = np.asarray(gaze, float) / np.linalg.norm(gaze)
    v = lamp - eye
    cos_t = float(v @ gaze / np.linalg.norm(v))
    if cos_t <= 0:
        d = 0.0
    else:
        s = math.tan(math.acos(min(cos_t, 1.0)))
        d = 1.0 if s < 1e-12 else min(1.0, S_F / s)
    a = max(0.0, float(-(lamp_dir / np.linalg.norm(lamp_dir)) @ gaze))
    return 1 + gain_d * d + gain_a * a


def gaze_of(camera):
    return -np.asarray(camera.world.matrix[:3, 2])


def assert_scaled(amplified, base_img, factor, *, lo=40):
    """Lit pixels are ``factor`` times brighter in linear light: the scaled interval of
    the base pixel's 8-bit level meets the amplified pixel's interval."""
    lit = (base_img >= lo) & (linear(amplified) < linear(254))
    assert lit.sum() > 50, "too few lit pixels to compare"
    b, a = base_img[lit], amplified[lit]
    lo_ok = factor * linear(b - 0.5) <= linear(a + 0.5) + 1e-9
    hi_ok = factor * linear(b + 0.5) >= linear(a - 0.5) - 1e-9
    assert (lo_ok & hi_ok).all(), (factor, (a / np.maximum(b, 1))[~(lo_ok & hi_ok)][:5])


def test_spot_brightens_by_the_predicted_factor_and_returns_to_base(gfx_canvas):
    canvas, renderer, shot = gfx_canvas
    scene, camera, lamp = make_scene()
    draw = lambda: renderer.render(scene, camera)  # noqa: E731
    look_at_lamp(camera)
    before_toward = shot(draw)
    look_away(camera)
    before_away = shot(draw)
    amp = attach(scene, camera, renderer=renderer, amplifier=Amplifier(gain_d=1.5))
    try:
        look_at_lamp(camera)
        toward = shot(draw)
        f = predicted(np.zeros(3), gaze_of(camera), LAMP, WALL_SPOT - LAMP, 1.5)
        assert f == pytest.approx(2.5, abs=1e-6)
        assert amp.factor[0] == pytest.approx(f, abs=1e-6)
        assert lamp.intensity == pytest.approx(0.3 * f, rel=1e-6)
        assert_scaled(toward, before_toward, f)
        look_away(camera)
        assert np.array_equal(shot(draw), before_away)
    finally:
        amp.detach()
    assert lamp.intensity == np.float32(0.3)
    look_at_lamp(camera)
    assert np.array_equal(shot(draw), before_toward)
    assert amp.frames == 2                      # the detached hook no longer runs


def test_point_light_outside_the_fovea(gfx_canvas):
    canvas, renderer, shot = gfx_canvas
    scene, camera, lamp = make_scene()
    scene.remove(lamp)
    bulb = gfx.PointLight(color=(1, 1, 1), intensity=0.3, decay=0.0)
    bulb.local.position = (3, 0, -4)
    scene.add(bulb)
    draw = lambda: renderer.render(scene, camera)  # noqa: E731
    camera.look_at((3, 0, -4))
    d = math.radians(40)                       # turn left: the bulb 40° right of the gaze
    g = gaze_of(camera)
    camera.look_at((g[0] * math.cos(d) + g[2] * math.sin(d), 0,
                    -g[0] * math.sin(d) + g[2] * math.cos(d)))
    before = shot(draw)
    amp = attach(scene, camera, renderer=renderer)
    try:
        img = shot(draw)
        f = predicted(np.zeros(3), gaze_of(camera), np.array([3.0, 0, -4]), np.zeros(3) + 1,
                      gain_a=0.0)
        assert f == pytest.approx(1 + S_F / math.tan(d), abs=1e-4)
        assert amp.factor[0] == pytest.approx(f, abs=1e-6)
        assert_scaled(img, before, f)
        amp.detach()
        bulb.local.position = (-3, 0, 1)       # behind the view
        camera.look_at((6.13, 0, -5))
        unamplified = shot(draw)
        amp = attach(scene, camera, renderer=renderer)
        assert np.array_equal(shot(draw), unamplified)
        assert amp.factor[0] == 1.0
    finally:
        amp.detach()


def test_frame_k_uses_frame_k_camera_pose(gfx_canvas):
    """The app turns the camera before every frame; each frame's image has that frame's
    factor (the hook runs inside renderer.render, after the app moved the camera)."""
    canvas, renderer, shot = gfx_canvas
    scene, camera, lamp = make_scene()
    draw = lambda: renderer.render(scene, camera)  # noqa: E731
    look_at_lamp(camera)
    ref_toward = shot(draw)
    look_away(camera)
    ref_away = shot(draw)
    amp = attach(scene, camera, renderer=renderer, amplifier=Amplifier(gain_d=1.5))
    try:
        for k in range(6):
            (look_at_lamp if k % 2 == 0 else look_away)(camera)
            img = shot(draw)
            if k % 2 == 0:
                assert_scaled(img, ref_toward, 2.5)
            else:
                assert np.array_equal(img, ref_away)
        assert amp.frames == 6
    finally:
        amp.detach()


def test_nested_rotated_scaled_parents():
    scene = gfx.Scene()
    outer = gfx.Group()
    outer.local.position = (1, -2, 3)
    outer.local.rotation = (0.2, 0.3, -0.1, 0.93)
    outer.local.scale = (2, 3, 0.5)
    inner = gfx.Group()
    inner.local.position = (-0.5, 1, 2)
    inner.local.rotation = (-0.4, 0.1, 0.5, 0.76)
    inner.local.scale = (1.5, 0.7, 1.2)
    scene.add(outer)
    outer.add(inner)
    spot = gfx.SpotLight()
    spot.name = "nested-spot"
    spot.local.position = (0.3, 0.2, -1)
    target_parent = gfx.Group()
    target_parent.local.position = (4, 0, 1)
    target_parent.local.rotation = (0, 0.7071, 0, 0.7071)
    scene.add(target_parent)
    spot.target = gfx.WorldObject()
    spot.target.local.position = (1, 2, 3)
    target_parent.add(spot.target)
    sun = gfx.DirectionalLight()
    sun.name = "nested-sun"
    sun.local.position = (2, 0, 1)
    sun.target.local.position = (-3, 1, 2)
    bulb = gfx.PointLight()
    bulb.name = "nested-bulb"
    bulb.local.position = (2, 0, 1)
    camera = gfx.PerspectiveCamera(60)
    camera.local.position = (0.5, -3, 0.2)
    camera.local.rotation = (0.1, 0.2, 0.3, 0.927)
    headlamp = gfx.SpotLight()
    headlamp.name = "headlamp"
    camera.add(headlamp)
    for obj in (spot, sun, bulb, camera):
        inner.add(obj)
    amp = attach(scene, camera)
    amp.update(1 / 60)
    ls = amp.lights.set
    names = amp.lights.names
    for light in (spot, sun, bulb, headlamp):
        i = names.index(light.name)
        if light is not sun:
            assert np.allclose(ls.position[i], light.world.position, atol=1e-9)
        if light is bulb:
            continue
        if light is headlamp:
            want = -camera.world.matrix[:3, 2]
        else:
            want = light.target.world.position - light.world.position
        assert np.allclose(ls.direction[i], want / np.linalg.norm(want), atol=1e-9)
    head = amp.head()
    assert np.allclose(head.position, camera.world.position)
    fwd = -camera.world.matrix[:3, 2]
    assert np.allclose(head.forward, fwd / np.linalg.norm(fwd))
    inner.local.position = (0, 0, 0)              # moved: read again
    amp.update(1 / 60)
    assert np.allclose(ls.position[names.index("nested-bulb")], bulb.world.position)


def test_bad_lights_reported_by_name_and_skipped(gfx_canvas, caplog):
    canvas, renderer, shot = gfx_canvas
    scene, camera, lamp = make_scene()
    fill = gfx.AmbientLight(intensity=0.05)
    fill.name = "fill"
    negative = gfx.PointLight(intensity=-1.0)
    negative.name = "negative"
    pinned = gfx.SpotLight(intensity=0.1)
    pinned.name = "pinned"
    pinned.local.position = (1, 1, 1)
    pinned.target.local.position = (1, 1, 1)      # aimed at itself: no direction
    for obj in (fill, negative, pinned):
        scene.add(obj)
    look_at_lamp(camera)
    amp = attach(scene, camera, renderer=renderer, amplifier=Amplifier(gain_d=1.5))
    try:
        img = shot(lambda: renderer.render(scene, camera))
        assert img.max() > 0
        assert "ambient" in amp.problems["fill"]
        assert "intensity" in amp.problems["negative"]
        assert "direction" in amp.problems["pinned"]
        assert any("pinned" in r.getMessage() for r in caplog.records)
        assert pinned.intensity == pytest.approx(0.1) and negative.intensity == -1.0
        assert fill.intensity == pytest.approx(0.05)
        assert amp.factor[amp.lights.names.index("lamp")] == pytest.approx(2.5, abs=1e-6)
        pinned.target.local.position = (1, 1, 0)  # usable again: amplified, no longer listed
        amp.update(1 / 60)
        assert "pinned" not in amp.problems
    finally:
        amp.detach()


def test_lights_added_and_removed_later():
    scene, camera, lamp = make_scene()
    look_at_lamp(camera)
    amp = attach(scene, camera, rescan_frames=2)
    amp.update()
    late = gfx.PointLight()
    late.name = "late"
    scene.add(late)
    amp.update()
    amp.update()
    assert "late" in amp.lights.names
    scene.remove(late)
    amp.update()
    amp.update()
    assert "late" not in amp.lights.names
    amp.detach()


def test_stereo_two_cameras_one_amplification(gfx_canvas):
    canvas, renderer, shot = gfx_canvas
    scene, camera, lamp = make_scene()
    scene.remove(camera)
    head = gfx.Group()
    scene.add(head)
    eyes = []
    for x in (-0.032, 0.032):
        eye = gfx.PerspectiveCamera(150, 48 / 64, depth_range=(0.1, 100))
        eye.local.position = (x, 0, 0)
        head.add(eye)
        eyes.append(eye)
    # the head looks down its −Z, at the lamp (a Group's look_at would turn its +Z)

    def draw():
        renderer.render(scene, eyes[0], rect=(0, 0, 48, 64), flush=False)
        renderer.render(scene, eyes[1], rect=(48, 0, 48, 64))

    before = shot(draw)
    amp = attach(scene, head, renderer=renderer, amplifier=Amplifier(gain_d=1.5))
    try:
        img = shot(draw)
        img = shot(draw)
        assert amp.frames == 2                    # one amplification per stereo frame
        assert_scaled(img[:, :48], before[:, :48], 2.5)
        assert_scaled(img[:, 48:], before[:, 48:], 2.5)
    finally:
        amp.detach()


def test_helicopter_preset_and_beam(gfx_canvas):
    canvas, renderer, shot = gfx_canvas
    scene, camera, lamp = make_scene()
    lamp.name = "searchlight"
    lamp.local.position = (0, 0, -20)
    lamp.target.local.position = (0, 0, 0)        # straight into the eyes
    camera.look_at((0, 0, -20))
    amp = attach(scene, camera, renderer=renderer, amplifier=presets.helicopter(),
                 gains={"searchlight": LightGains(d_min=1.0, d_max=10.0)})
    cone = amp.add_beam(lamp, length=15)
    try:
        shot(lambda: renderer.render(scene, camera))
        assert amp.factor[0] == pytest.approx(16 / 5, abs=1e-9)
        assert cone.geometry.colors.data[0, 0] == pytest.approx(16 / 5 * 0.25, rel=1e-6)
        assert cone.material.depth_write is False
    finally:
        amp.detach()
    assert cone.geometry.colors.data[0, 0] == pytest.approx(0.25)   # colour × alpha
    with pytest.raises(ValueError, match="SpotLight"):
        beam(gfx.PointLight())


def test_adaptation_paper_rule_and_app_gaze():
    """rise_s/fall_s, the paper-literal rule and an eye tracker's gaze reach the lights."""
    scene, camera, lamp = make_scene()
    look_at_lamp(camera)
    amp = attach(scene, camera, amplifier=Amplifier(gain_d=1.5, rise_s=0.5))
    first = amp.update(0.0)[0]                     # the first frame starts at its target
    assert first == pytest.approx(2.5)
    look_away(camera)
    amp.update(0.1)
    assert amp.factor[0] == pytest.approx(1.0)     # no fall_s: dims at once
    look_at_lamp(camera)
    rising = amp.update(0.1)[0]
    assert rising == pytest.approx(1 + 1.5 * (1 - math.exp(-0.1 / 0.5)), rel=1e-9)
    assert lamp.intensity == pytest.approx(0.3 * rising, rel=1e-6)
    amp.detach()

    look_away(camera)
    amp = attach(scene, camera, amplifier=Amplifier(gain_d=1.5), gaze=LAMP / 5.0)
    assert amp.update(0.0)[0] == pytest.approx(2.5)  # the tracked gaze, not the head
    amp.gaze = lambda: (1.0, 0.0, 0.0)
    assert amp.update(0.0)[0] < 2.5
    amp.detach()

    bulb = gfx.PointLight(intensity=1.0)
    bulb.local.position = (0, 0, -10)
    scene.add(bulb)
    look_away(camera)
    amp = attach(scene, camera, amplifier=presets.paper_literal())
    f = amp.update(0.0)
    assert f[amp.lights_found.index(bulb)] == 0.0    # behind the view: the paper dims it
    look_at_lamp(camera)
    f = amp.update(0.0)
    assert f[amp.lights_found.index(bulb)] == pytest.approx(1 / S_F)   # 1 / max(s, s_f)
    amp.detach()
    assert bulb.intensity == 1.0 and lamp.intensity == np.float32(0.3)


def test_rescans_keep_the_base_and_take_the_apps_changes():
    """Periodic rescans leave an amplified light's base alone (pygfx rounds intensities
    to float32: the written value is not the app's), take an intensity the app sets as
    the new base, and accept a refused light once its values are fixed."""
    scene = gfx.Scene()
    camera = gfx.PerspectiveCamera(60, 1)
    scene.add(camera)
    lamp = gfx.PointLight(intensity=0.3)
    lamp.name = "lamp"
    lamp.local.position = (1.3, 0.2, -5)              # off-centre: a factor of no 2**k
    scene.add(lamp)
    bad = gfx.PointLight(intensity=-1.0)
    bad.name = "bad"
    scene.add(bad)
    amp = attach(scene, camera, rescan_frames=3)
    try:
        for _ in range(20):
            amp.update(1 / 60)
        f = amp.factor[amp.lights.names.index("lamp")]
        assert 1.05 < f < 1.95
        assert lamp.intensity == pytest.approx(np.float32(0.3) * f, rel=1e-6)
        lamp.intensity = 0.5                          # the app's own change
        for _ in range(6):
            amp.update(1 / 60)
        assert lamp.intensity == pytest.approx(np.float32(0.5) * f, rel=1e-6)
        assert "bad" in amp.problems
        bad.intensity = 0.2                           # fixed by the app: taken next rescan
        for _ in range(6):
            amp.update(1 / 60)
        assert "bad" in amp.lights.names and "bad" not in amp.problems
    finally:
        amp.detach()
    assert lamp.intensity == np.float32(0.5) and bad.intensity == np.float32(0.2)


def test_unchanged_frames_are_skipped_but_every_change_is_seen():
    """An update with nothing moved reuses the last reads; a light, its target, its
    parent and the camera moving are each seen at the next update."""
    scene = gfx.Scene()
    camera = gfx.PerspectiveCamera(60, 1)
    scene.add(camera)
    holder = gfx.Group()
    scene.add(holder)
    spot = gfx.SpotLight()
    spot.local.position = (1, 2, 3)
    holder.add(spot)
    scene.add(spot.target)
    amp = attach(scene, camera)
    try:
        amp.update(1 / 60)
        head, before = amp.head(), amp.lights.set.geometry.copy()
        amp.update(1 / 60)
        assert amp.head() is head
        assert np.array_equal(amp.lights.set.geometry, before)
        spot.local.position = (1, 2, 4)
        amp.update(1 / 60)
        assert np.allclose(amp.lights.set.position[0], (1, 2, 4))
        holder.local.position = (0, 1, 0)
        amp.update(1 / 60)
        assert np.allclose(amp.lights.set.position[0], (1, 3, 4))
        spot.target.local.position = (1, 3, 0)        # straight down −Z
        amp.update(1 / 60)
        assert np.allclose(amp.lights.set.direction[0], (0, 0, -1))
        camera.local.position = (0, 0, 2)
        amp.update(1 / 60)
        assert np.allclose(amp.head().position, (0, 0, 2))
    finally:
        amp.detach()


def unlit_card(scene, x, y, z, half, colour, *, later=False):
    """An unlit square facing the camera (+Z) at ``(x, y, z)``; ``later``: in the overlay
    queue, drawn after the beam (which is in the transparent one)."""
    material = gfx.MeshBasicMaterial(color=colour, render_queue=4000 if later else None)
    mesh = gfx.Mesh(gfx.plane_geometry(2 * half, 2 * half), material)
    mesh.local.position = (x, y, z)
    scene.add(mesh)
    return mesh


def encode(linear_value):
    c = np.clip(linear_value, 0.0, 1.0)
    return 255 * np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def test_beam_follows_the_lamp_fades_and_is_depth_tested_without_depth_writes(gfx_canvas):
    """In pygfx's own image: the beam (a white spot crossing the view 10 m ahead, from
    x = −6 to 6, alpha 0.1) fades along its length to nothing; amplified, its light
    (sRGB-decoded) is effective/base times brighter; a card in front hides it (depth test);
    a card behind it, drawn after it, is not hidden (no depth writes)."""
    canvas, renderer, shot = gfx_canvas
    scene = gfx.Scene()
    camera = gfx.PerspectiveCamera(90, 96 / 64, depth_range=(0.1, 100))
    scene.add(camera)
    lamp = gfx.SpotLight(intensity=1.0)
    lamp.name = "lamp"
    lamp.local.position = (-6, 0, -10)
    lamp.target.local.position = (6, 0, -10)
    scene.add(lamp, lamp.target)
    unlit_card(scene, 0.5, 0, -5, 0.3, (0, 0, 0.5))              # in front of x ≈ 1
    unlit_card(scene, -4, 0, -20, 1.0, (0, 0.5, 0), later=True)   # behind x ≈ −2
    gaze = [np.array([-6.0, 0.0, -10.0]) / math.sqrt(136)]
    amp = attach(scene, camera, amplifier=Amplifier(), gaze=lambda: gaze[0])
    try:
        amp.add_beam(lamp, length=12, radius=2, alpha=0.1)
        amp.update(1 / 60)
        f = float(amp.factor[0])
        assert f == pytest.approx(2 + 6 / math.sqrt(136), abs=1e-6)
        lit = shot(lambda: renderer.render(scene, camera))
        gaze[0] = np.array([1.0, 0.0, 0.0])                    # along the beam: 1
        amp.update(1 / 60)
        assert amp.factor[0] == 1.0
        plain = shot(lambda: renderer.render(scene, camera))
    finally:
        amp.detach()
    detached = shot(lambda: renderer.render(scene, camera))
    assert np.array_equal(detached, plain)

    h, w = plain.shape[:2]
    p = camera.projection_matrix
    cols = np.arange(w)
    x = ((cols + 0.5) / w * 2 - 1) * 10 / p[0, 0]             # on the beam's line, 10 m
    t = (x + 6) / 12
    row, amp_row = plain[h // 2, :, 0], lit[h // 2, :, 0]
    free = (t > 0.12) & (t < 0.97) & ~((x > -0.5) & (x < 2.0)) & ~((x > -3.0) & (x < -1.0))
    along = row[free]
    assert along[0] > 60 and along[-1] <= 2                      # bright at the lamp, gone
    assert (np.diff(along.astype(int)) <= 1).all()              # fading all the way
    scaled = (row >= 8) & free & (encode(f * linear(row + 0.5)) < 254)
    assert scaled.sum() > 10
    assert np.abs(amp_row[scaled] - encode(f * linear(row[scaled]))).max() <= 2.5
    hid = (x > 0.7) & (x < 1.3)                                  # only the card's blue
    assert (lit[h // 2, hid, 0] == 0).all() and (lit[h // 2, hid, 2] > 100).all()
    behind = (x > -2.4) & (x < -1.6)                              # whole, over the beam
    assert (lit[h // 2, behind, 0] == 0).all() and (lit[h // 2, behind, 1] > 100).all()


def test_moving_parents_a_new_parent_and_a_carried_camera_follow_pygfx():
    """Lights and targets under nested groups that move, a light given another parent, a
    camera under a turned parent (its head from its world matrix) and one in the scene
    (from its own quaternion): every frame the set holds pygfx's own world positions
    and directions, and the head pygfx's camera pose."""
    rng = np.random.default_rng(5)
    scene = gfx.Scene()
    outer, inner, other = gfx.Group(), gfx.Group(), gfx.Group()
    scene.add(outer)
    outer.add(inner)
    scene.add(other)
    for g in (outer, inner, other):
        g.local.position = rng.normal(size=3)
        g.local.scale = rng.random(3) + 0.5
        q = rng.normal(size=4)
        g.local.rotation = q / np.linalg.norm(q)
    lights = []
    for i in range(9):
        light = (gfx.PointLight, gfx.SpotLight, gfx.DirectionalLight)[i % 3]()
        light.local.position = rng.normal(size=3) * 4
        (inner, outer, other)[i // 3].add(light)
        if i % 3:
            light.target.local.position = rng.normal(size=3) * 4
            if i % 2:
                inner.add(light.target)                 # a target carried by a group
        lights.append(light)
    rig = gfx.Group()
    rig.local.rotation = (0, math.sin(0.3), 0, math.cos(0.3))
    scene.add(rig)
    cameras = (gfx.PerspectiveCamera(60, 1), gfx.PerspectiveCamera(60, 1))
    rig.add(cameras[0])
    scene.add(cameras[1])
    for camera in cameras:
        amp = attach(scene, camera)
        try:
            for frame in range(12):
                if frame % 3 == 0:
                    inner.local.position = rng.normal(size=3)
                elif frame % 3 == 1:
                    outer.local.rotation = (0, math.sin(frame / 9), 0, math.cos(frame / 9))
                if frame == 7:
                    other.add(lights[1])                # given another parent
                camera.local.position = rng.normal(size=3)
                camera.look_at(rng.normal(size=3) * 10)
                amp.update(1 / 60)
                for i, light in enumerate(amp.lights_found):
                    p = light.world.position
                    if not isinstance(light, gfx.DirectionalLight):   # (its position unused)
                        assert np.allclose(amp.lights.set.position[i], p, atol=1e-9)
                    if not isinstance(light, gfx.PointLight):
                        d = light.target.world.position - p
                        assert np.allclose(amp.lights.set.direction[i], d / np.linalg.norm(d),
                                           atol=1e-9)
                m = camera.world.matrix
                assert np.allclose(amp.head().position, m[:3, 3], atol=1e-9)
                assert np.allclose(amp.head().forward, -m[:3, 2] / np.linalg.norm(m[:3, 2]),
                                   atol=1e-9)
        finally:
            amp.detach()


def test_a_refresh_writes_every_light_again():
    """After a refresh each light is written at the next update even where its factor
    is then exactly 1 (a point light behind the head): none keeps an amplified value."""
    scene, camera, _lamp = make_scene()
    point = gfx.PointLight(intensity=0.4, decay=0.0)
    point.name = "point"
    point.local.position = LAMP
    scene.add(point)
    amp = attach(scene, camera)
    try:
        look_at_lamp(camera)
        amp.update(1 / 60)
        assert point.intensity > 0.4 * 1.5             # amplified
        record = point.uniform_buffer.data
        amp.refresh()
        assert point.uniform_buffer.data is record     # kept in its table
        look_away(camera)                              # behind the head: factor 1
        amp.update(1 / 60)
        assert amp.factor[amp.lights_found.index(point)] == 1.0
        assert point.intensity == np.float32(0.4)
    finally:
        amp.detach()


def _assert_matches_pygfx(amp):
    """The set holds pygfx's own world positions and unit directions of every light."""
    for i, light in enumerate(amp.lights_found):
        p = light.world.position
        if not isinstance(light, gfx.DirectionalLight):
            assert np.allclose(amp.lights.set.position[i], p, atol=1e-9), light.name
        if not isinstance(light, gfx.PointLight):
            d = light.target.world.position - p
            assert np.allclose(amp.lights.set.direction[i], d / np.linalg.norm(d),
                               atol=1e-9), light.name


def _random_rotation(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def test_every_move_regroup_and_app_change_is_seen_at_the_next_update():
    """Random edits between updates, each checked at the very next update against
    pygfx's own world transforms and intensities: lights, targets and nested groups
    moved, rotated and scaled (positive and negative scales), lights and whole groups
    given other parents, targets put into groups and taken out, lights removed and
    added (the set's lights are the scene's within 3 updates, ``rescan_frames``),
    intensities set by the app (the new base, written × the factor at once), colours set
    by the app (left as set), the camera under a moving group."""
    rng = np.random.default_rng(11)
    scene = gfx.Scene()
    groups = [gfx.Group() for _ in range(5)]
    scene.add(groups[0], groups[1])
    groups[0].add(groups[2])
    groups[2].add(groups[3])
    groups[1].add(groups[4])
    rig = gfx.Group()
    scene.add(rig)
    camera = gfx.PerspectiveCamera(60, 1)
    rig.add(camera)
    lights = []
    for i in range(24):
        light = (gfx.PointLight, gfx.SpotLight, gfx.DirectionalLight)[i % 3](
            intensity=float(rng.random() + 0.5))
        light.name = f"l{i}"
        light.local.position = rng.normal(size=3) * 5
        (scene, *groups)[i % 6].add(light)
        if i % 3:
            light.target.local.position = rng.normal(size=3) * 5
            if i % 4 == 1:
                groups[(i // 4) % 5].add(light.target)   # a target carried by a group
        lights.append(light)
    base = {light.name: float(np.float32(light.intensity)) for light in lights}
    in_scene = set(base)
    colour = {light.name: light.color for light in lights}
    records = {light.name: light.uniform_buffer.data for light in lights}
    membership = [set(in_scene), 0]                      # the scene's lights, since when
    amp = attach(scene, camera, rescan_frames=3)
    edits = ["light", "target", "group move", "group turn", "group scale", "regroup light",
             "regroup group", "adopt target", "remove", "add", "intensity", "colour",
             "camera", "nothing"]
    seen = set()
    try:
        for frame in range(160):
            for _ in range(rng.integers(1, 4)):
                edit = edits[rng.integers(len(edits))]
                light = lights[rng.integers(len(lights))]
                group = groups[rng.integers(len(groups))]
                if edit == "light":
                    light.local.position = rng.normal(size=3) * 5
                elif edit == "target" and not isinstance(light, gfx.PointLight):
                    light.target.local.position = rng.normal(size=3) * 5
                elif edit == "group move":
                    group.local.position = rng.normal(size=3)
                elif edit == "group turn":
                    group.local.rotation = _random_rotation(rng)
                elif edit == "group scale":
                    group.local.scale = (rng.random(3) + 0.5) * rng.choice([-1, 1], 3)
                elif edit == "regroup light" and light.name in in_scene:
                    group.add(light)
                elif edit == "regroup group" and group is not groups[0]:
                    target = groups[0] if group in (groups[2], groups[3]) else groups[2]
                    target.add(group)
                elif edit == "adopt target" and not isinstance(light, gfx.PointLight):
                    if light.target.parent is None:      # into a group, or out of it
                        group.add(light.target)
                    else:
                        light.target.parent.remove(light.target)
                elif edit == "remove" and light.name in in_scene:
                    light.parent.remove(light)
                    in_scene.discard(light.name)
                elif edit == "add" and light.name not in in_scene:
                    group.add(light)
                    in_scene.add(light.name)
                elif edit == "intensity" and light.name in amp.lights.names:
                    light.intensity = float(rng.random() + 0.5)
                    base[light.name] = float(np.float32(light.intensity))
                elif edit == "colour":                   # the app's: left to it
                    light.color = tuple(rng.random(3))
                    colour[light.name] = light.color
                elif edit == "camera":
                    rig.local.rotation = _random_rotation(rng)
                    camera.local.position = rng.normal(size=3)
                else:
                    continue
                seen.add(edit)
            amp.update(1 / 60)
            _assert_matches_pygfx(amp)
            for i, light in enumerate(amp.lights_found):
                want = np.float32(base[light.name] * amp.factor[i])
                assert light.intensity == want, (frame, light.name)
                assert light.color == colour[light.name]
            m = camera.world.matrix
            assert np.allclose(amp.head().position, m[:3, 3], atol=1e-9)
            assert np.allclose(amp.head().forward, -m[:3, 2] / np.linalg.norm(m[:3, 2]),
                               atol=1e-9)
            if set(in_scene) != membership[0]:
                membership[:] = [set(in_scene), frame]
            if frame - membership[1] >= 2:               # the 3rd update after a change
                assert set(amp.lights.names) == in_scene, frame
                for light in lights:                     # taken out: back to its base
                    if light.name not in in_scene:
                        assert light.intensity == np.float32(base[light.name]), frame
    finally:
        amp.detach()
    assert seen == set(edits) - {"nothing"}
    for light in lights:                                 # detached: each its own base
        assert light.intensity == np.float32(base[light.name])
        assert light.uniform_buffer.data is records[light.name]      # in its own record


def test_an_apps_bad_intensity_on_an_amplified_light_is_refused_at_the_next_update():
    """A negative or NaN intensity the app sets on a light being amplified: refused by
    name at the very next update (the others still amplified, nothing written to it);
    set right again, amplified from the next rescan on."""
    scene, camera, lamp = make_scene()
    other = gfx.PointLight(intensity=0.4)
    other.name = "other"
    other.local.position = LAMP
    scene.add(other)
    look_at_lamp(camera)
    records = (lamp.uniform_buffer.data, other.uniform_buffer.data)
    amp = attach(scene, camera, rescan_frames=2)
    try:
        amp.update(1 / 60)
        assert lamp.intensity > 0.3 * 1.5
        for bad in (-1.0, math.nan):
            lamp.intensity = bad
            amp.update(1 / 60)
            assert "intensity must be finite" in amp.problems["lamp"]
            assert amp.lights.names == ["other"] and other.intensity > 0.4 * 1.5
            assert lamp.intensity == bad or (math.isnan(bad) and math.isnan(lamp.intensity))
        lamp.intensity = 0.25
        amp.update(1 / 60)
        amp.update(1 / 60)
        assert "lamp" in amp.lights.names and "lamp" not in amp.problems
        assert lamp.intensity == pytest.approx(0.25 * amp.factor[amp.lights.names.index("lamp")],
                                               rel=1e-6)
    finally:
        amp.detach()
    assert lamp.intensity == np.float32(0.25) and other.intensity == np.float32(0.4)
    assert lamp.uniform_buffer.data is records[0]            # their own records back
    assert other.uniform_buffer.data is records[1]


def test_objects_added_and_removed_without_lights_keep_the_light_set():
    """Meshes and groups without lights added to or taken out of the scene are tracked
    without rebuilding the light set; a light added later under such a group is found,
    and one under a group taken out is dropped (its intensity back to its base), each
    within ``rescan_frames`` updates."""
    scene, camera, lamp = make_scene()
    look_at_lamp(camera)
    amp = attach(scene, camera, rescan_frames=4)
    try:
        amp.update(1 / 60)
        lights = amp.lights
        group = gfx.Group()
        scene.add(group)
        for _ in range(3):
            group.add(gfx.Mesh(gfx.box_geometry(), gfx.MeshBasicMaterial()))
        for _ in range(4):
            amp.update(1 / 60)
        group.remove(group.children[0])
        for _ in range(4):
            amp.update(1 / 60)
        assert amp.lights is lights                  # not rebuilt
        bulb = gfx.PointLight(intensity=0.5)
        bulb.name = "bulb"
        bulb.local.position = (0, 0, -4)
        group.children[0].add(bulb)                  # under a mesh tracked since
        for _ in range(4):
            amp.update(1 / 60)
        assert amp.lights.names == ["lamp", "bulb"] and bulb.intensity > 0.5 * 1.5
        scene.remove(group)
        for _ in range(4):
            amp.update(1 / 60)
        assert amp.lights.names == ["lamp"] and bulb.intensity == np.float32(0.5)
    finally:
        amp.detach()


def test_a_light_given_another_record_is_written_there_after_a_rescan():
    """A light whose uniform record the app replaces (pygfx's ``set_data``): within
    ``rescan_frames`` updates the integration writes base × factor where pygfx reads it
    again; detached, the light has the app's record back, at its base."""
    scene, camera, lamp = make_scene()
    look_at_lamp(camera)
    own = lamp.uniform_buffer.data
    amp = attach(scene, camera, rescan_frames=3)
    try:
        amp.update(1 / 60)
        new = lamp.uniform_buffer.data.copy()
        new["intensity"] = 0.3
        lamp.uniform_buffer.set_data(new)
        for _ in range(3):
            amp.update(1 / 60)
        f = amp.factor[0]
        assert f > 1.5 and lamp.intensity == np.float32(np.float32(0.3) * f)
        look_away(camera)
        amp.update(1 / 60)
        assert lamp.intensity == np.float32(0.3)
    finally:
        amp.detach()
    assert lamp.uniform_buffer.data is new and lamp.intensity == np.float32(0.3)
    assert own["intensity"] == np.float32(0.3)           # pygfx's first one: left at base
