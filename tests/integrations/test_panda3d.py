"""lightamp inside Panda3D: real ShowBase, offscreen llvmpipe renders, fixed-function light.

The scene (Panda3D coordinates, metres, Z up, +Y forward): the camera at the origin; a
spotlight LAMP 5 m ahead shining right onto a finely tessellated wall (x = 6.13, facing the
camera; fixed-function lighting is per vertex); WALL_SPOT is where the beam lands. Looking at
the lamp puts it at the screen centre (D = 1); turning 95° right puts it behind the view
(D = 0) with the beam crossing the view (A = 0), so it is back at its base, while the wall
stays in view in both poses.
"""

import math

import numpy as np
import pytest
from panda3d.core import (
    AmbientLight,
    DirectionalLight,
    Geom,
    GeomNode,
    GeomTriangles,
    GeomVertexData,
    GeomVertexFormat,
    GeomVertexWriter,
    LColor,
    Lens,
    PointLight,
    Spotlight,
)

from lightamp.core import Amplifier, presets
from lightamp.integrations.panda3d import LightGains, attach, from_lightamp, to_lightamp

from .conftest import PANDA_SIZE

PANDA_W, PANDA_H = PANDA_SIZE

LAMP = np.array([0.0, 5.0, 0.0])
WALL_SPOT = np.array([6.13, 5.14, 0.0])
S_F = math.tan(math.radians(7.5))


def wall(parent, *, x=6.13, size=14.0, n=70):
    """A square grid of ``n × n`` quads in the plane ``x``, its lit face toward −X."""
    vdata = GeomVertexData("wall", GeomVertexFormat.getV3n3(), Geom.UHStatic)
    v, nrm = GeomVertexWriter(vdata, "vertex"), GeomVertexWriter(vdata, "normal")
    for i in range(n + 1):
        for j in range(n + 1):
            v.addData3(x, (i / n - 0.5) * size + 5, (j / n - 0.5) * size)
            nrm.addData3(-1, 0, 0)
    tris = GeomTriangles(Geom.UHStatic)
    for i in range(n):
        for j in range(n):
            a, b = i * (n + 1) + j, (i + 1) * (n + 1) + j
            tris.addVertices(a, a + 1, b)
            tris.addVertices(b, a + 1, b + 1)
    geom = Geom(vdata)
    geom.addPrimitive(tris)
    node = GeomNode("wall")
    node.addGeom(geom)
    return parent.attachNewNode(node)


def spot_lamp(base, root, *, colour=0.25, name="lamp"):
    light = Spotlight(name)
    light.setColor((colour, colour, colour, 1))
    light.getLens().setFov(40)
    light.setExponent(1.0)
    path = root.attachNewNode(light)
    path.setPos(*LAMP)
    path.lookAt(*WALL_SPOT)
    base.render.setLight(path)
    return path


def scene(base, root):
    wall(root)
    base.camLens.setFov(120)
    base.camLens.setNearFar(0.1, 100)
    return spot_lamp(base, root)


def look_at_lamp(base):
    base.camera.setPos(0, 0, 0)
    base.camera.lookAt(*LAMP)


def look_away(base):
    base.camera.setPos(0, 0, 0)
    base.camera.setHpr(-95, 0, 0)


def render(base, frames=1):
    for _ in range(frames):
        base.taskMgr.step()
    return base.shot().astype(np.int32)


def predicted(eye, gaze, lamp, lamp_dir, gain_d=1.0, gain_a=1.0):
    """The terms and the gain rule by hand, in Panda3D's frame (angles and dot products do
    not care)."""
    gaze = gaze / np.linalg.norm(gaze)
    v = lamp - eye
    cos_t = float(v @ gaze / np.linalg.norm(v))
    if cos_t <= 0:
        d = 0.0
    else:
        s = math.tan(math.acos(min(cos_t, 1.0)))
        d = 1.0 if s == 0 else min(1.0, S_F / s)
    a = max(0.0, float(-(lamp_dir / np.linalg.norm(lamp_dir)) @ gaze))
    return 1 + gain_d * d + gain_a * a


def camera_gaze(base):
    return np.array(base.render.getRelativeVector(base.cam, (0, 1, 0)))


def assert_scaled(amplified, base_img, factor, *, lo=24):
    """Pixels of the base image that are lit (and stay unclamped) are ``factor`` times
    brighter, within 8-bit rounding of both images: |a − f·b| ≤ (1 + f)/2."""
    lit = (base_img >= lo) & (factor * (base_img + 0.5) < 254.5)
    assert lit.sum() > 50, "too few lit pixels to compare"
    err = np.abs(amplified[lit] - factor * base_img[lit])
    assert err.max() <= 0.5 * (1 + factor) + 1e-6, (err.max(), factor)


def test_conversion_is_the_documented_rotation():
    assert np.allclose(to_lightamp((0, 1, 0)), (0, 0, -1))    # Panda forward → −Z
    assert np.allclose(to_lightamp((0, 0, 1)), (0, 1, 0))     # Panda up → +Y
    assert np.allclose(to_lightamp((1, 0, 0)), (1, 0, 0))
    v = np.random.default_rng(1).normal(size=(20, 3))
    assert np.allclose(from_lightamp(to_lightamp(v)), v)
    m = to_lightamp(np.eye(3))
    assert np.isclose(np.linalg.det(m), 1.0)                  # proper: handedness kept


def test_spot_brightens_by_the_predicted_factor_and_returns_to_base(showbase, panda_root):
    base = showbase
    lamp = scene(base, panda_root)
    look_at_lamp(base)
    before_toward = render(base, 2)
    look_away(base)
    before_away = render(base, 2)
    amp = attach(base, amplifier=Amplifier(gain_d=1.5, gain_a=1.0))
    try:
        look_at_lamp(base)
        toward = render(base)
        f = predicted(np.zeros(3), camera_gaze(base), LAMP, WALL_SPOT - LAMP, 1.5)
        assert f == pytest.approx(2.5, abs=1e-6)
        assert amp.factor[amp.paths.index(lamp)] == pytest.approx(f, abs=1e-5)
        assert_scaled(toward, before_toward, f)
        look_away(base)
        away = render(base)
        assert np.array_equal(away, before_away)          # back at its base, exactly
    finally:
        amp.detach()
    look_at_lamp(base)
    assert np.array_equal(render(base), before_toward)    # detached: the image as before


def test_point_light_outside_the_fovea(showbase, panda_root):
    """A point light 40° off the gaze gets only its small screen term (1 + s_f/tan 40°);
    one behind the view (≥ 90°) is unchanged, to the bit."""
    base = showbase
    wall(panda_root)
    base.camLens.setFov(120)
    bulb = PointLight("bulb")
    bulb.setColor((0.3, 0.3, 0.3, 1))
    path = panda_root.attachNewNode(bulb)
    path.setPos(3, 4, 0)
    base.render.setLight(path)
    base.camera.setPos(0, 0, 0)
    base.camera.lookAt(path)
    base.camera.setH(base.camera.getH() + 40)        # bulb 40° to the right of the gaze
    before = render(base, 2)
    amp = attach(base)
    try:
        img = render(base)
        gaze = camera_gaze(base)
        f = predicted(np.zeros(3), gaze, np.array([3.0, 4.0, 0.0]), np.array([0, 0, -1.0]),
                      gain_a=0.0)
        assert f == pytest.approx(1 + S_F / math.tan(math.radians(40)), abs=1e-4)
        assert amp.factor[0] == pytest.approx(f, abs=1e-5)
        assert_scaled(img, before, f)
        amp.detach()
        path.setPos(-3, -1, 0)                       # behind the view (159° off the gaze)
        base.camera.lookAt(6.13, 5, 0)
        unamplified = render(base, 2)
        amp = attach(base)
        assert np.array_equal(render(base), unamplified)
        assert amp.factor[0] == 1.0
    finally:
        amp.detach()


def test_frame_k_uses_frame_k_camera_pose(showbase, panda_root):
    """An app task (sort 0) turns the camera every frame; every frame's image has the
    factor of that frame's pose (a frame of lag would swap them)."""
    base = showbase
    scene(base, panda_root)
    look_at_lamp(base)
    ref_toward = render(base, 2)
    look_away(base)
    ref_away = render(base, 2)
    poses = [look_at_lamp, look_away]
    counter = {"k": 0}

    def turn(task):
        poses[counter["k"] % 2](base)
        counter["k"] += 1
        return task.cont

    base.taskMgr.add(turn, "app-turns-camera", sort=0)
    amp = attach(base, amplifier=Amplifier(gain_d=1.5))
    try:
        for k in range(6):
            img = render(base)
            if k % 2 == 0:
                assert_scaled(img, ref_toward, 2.5)
            else:
                assert np.array_equal(img, ref_away)
        assert amp.frames == 6
    finally:
        base.taskMgr.remove("app-turns-camera")
        amp.detach()


def test_task_sits_between_the_app_and_the_render(showbase, panda_root):
    amp = attach(showbase)
    try:
        sorts = {t.name: t.sort for t in showbase.taskMgr.getAllTasks()}
        assert 30 < sorts["lightamp-amplify"] < sorts["igLoop"] == 50
        with pytest.raises(ValueError, match="sort"):
            attach(showbase, sort=55)
    finally:
        amp.detach()


def test_nested_rotated_scaled_parents(showbase, panda_root):
    """World position and direction of lights (and the camera) under rotated, scaled,
    nested parents equal Panda3D's own world queries, converted once."""
    base = showbase
    outer = panda_root.attachNewNode("outer")
    outer.setPosHprScale(1, -2, 3, 30, 20, 10, 2, 3, 0.5)
    inner = outer.attachNewNode("inner")
    inner.setPosHprScale(-0.5, 1, 2, -70, 45, 5, 1.5, 0.7, 1.2)
    spot = inner.attachNewNode(Spotlight("nested-spot"))
    spot.setPosHpr(0.3, 0.2, -1, 15, -30, 60)
    sun_light = DirectionalLight("nested-sun")
    sun_light.setDirection((0.2, 1, -0.4))
    sun = inner.attachNewNode(sun_light)
    bulb = inner.attachNewNode(PointLight("nested-bulb"))
    bulb.setPos(2, 0, 1)
    base.cam.reparentTo(inner)
    base.cam.setPosHpr(0.5, -3, 0.2, 10, 5, -20)
    amp = attach(base, root=panda_root)
    try:
        amp.step()
        ls = amp.lights.set
        for path, local_dir in ((spot, (0, 1, 0)), (sun, (0.2, 1, -0.4)), (bulb, None)):
            i = amp.paths.index(path)
            if local_dir is None:
                want = to_lightamp(path.getPos(base.render))
                assert np.allclose(ls.position[i], want, atol=1e-4)
            else:
                d = np.array(base.render.getRelativeVector(path, local_dir))
                assert np.allclose(ls.direction[i], to_lightamp(d / np.linalg.norm(d)),
                                   atol=1e-5)
            if path is spot:
                assert np.allclose(ls.position[i], to_lightamp(path.getPos(base.render)),
                                   atol=1e-4)
        head = amp.head()
        assert np.allclose(head.position, to_lightamp(base.cam.getPos(base.render)), atol=1e-4)
        fwd = np.array(base.render.getRelativeVector(base.cam, (0, 1, 0)))
        assert np.allclose(head.forward, to_lightamp(fwd / np.linalg.norm(fwd)), atol=1e-5)
        outer.setH(outer.getH() + 33)               # the parents move: read again
        amp.step()
        i = amp.paths.index(bulb)
        assert np.allclose(ls.position[i], to_lightamp(bulb.getPos(base.render)), atol=1e-4)
        i = amp.paths.index(spot)
        d = np.array(base.render.getRelativeVector(spot, (0, 1, 0)))
        assert np.allclose(ls.direction[i], to_lightamp(d / np.linalg.norm(d)), atol=1e-5)
    finally:
        amp.detach()


def test_bad_lights_reported_by_name_and_skipped(showbase, panda_root, caplog):
    base = showbase
    lamp = scene(base, panda_root)
    ambient = panda_root.attachNewNode(AmbientLight("fill"))
    ambient.node().setColor((0.05, 0.05, 0.05, 1))
    negative = panda_root.attachNewNode(PointLight("negative"))
    negative.node().setColor((-1, 0.5, 0.5, 1))
    flat = panda_root.attachNewNode("flattened")
    flat.setScale(1, 0, 1)                       # the spot's lens axis (+Y) collapses
    squashed = flat.attachNewNode(Spotlight("squashed"))
    squashed.node().setColor((0.1, 0.1, 0.1, 1))
    look_at_lamp(base)
    amp = attach(base, amplifier=Amplifier(gain_d=1.5))
    try:
        for _ in range(3):
            render(base)
        assert "ambient" in amp.problems["fill"]
        assert "colour" in amp.problems["negative"]
        assert "direction" in amp.problems["squashed"]
        assert any("squashed" in r.getMessage() for r in caplog.records)
        assert tuple(ambient.node().getColor()) == pytest.approx((0.05, 0.05, 0.05, 1))
        assert tuple(negative.node().getColor())[0] == -1
        assert tuple(squashed.node().getColor()) == pytest.approx((0.1, 0.1, 0.1, 1))
        assert amp.factor[amp.paths.index(lamp)] == pytest.approx(2.5, abs=1e-5)
        assert np.isfinite(amp.factor).all()
    finally:
        amp.detach()


def test_lights_added_and_removed_later(showbase, panda_root):
    base = showbase
    scene(base, panda_root)
    look_at_lamp(base)
    amp = attach(base, rescan_frames=2)
    try:
        render(base)
        late = panda_root.attachNewNode(PointLight("late"))
        late.node().setColor((0.2, 0.1, 0.1, 1))
        render(base, 2)
        assert "late" in [p.getName() for p in amp.paths]
        late.removeNode()
        render(base, 3)
        assert "late" not in [p.getName() for p in amp.paths]
        fixed = panda_root.attachNewNode(PointLight("fixed"))
        fixed.node().setColor((-1, 0.1, 0.1, 1))
        render(base, 2)
        assert "fixed" in amp.problems
        fixed.node().setColor((0.3, 0.1, 0.1, 1))    # the app fixes it: the next rescan
        render(base, 2)
        assert "fixed" in [p.getName() for p in amp.paths] and "fixed" not in amp.problems
    finally:
        amp.detach()


def test_app_colour_change_becomes_the_base(showbase, panda_root):
    base = showbase
    lamp = scene(base, panda_root)
    look_at_lamp(base)
    amp = attach(base, rescan_frames=1000)
    try:
        render(base)
        lamp.node().setColor((0.1, 0.2, 0.3, 1))
        amp.refresh()
        render(base)
        got = np.array(lamp.node().getColor())[:3]
        assert np.allclose(got, np.array([0.1, 0.2, 0.3]) * 2.0, atol=1e-6)
    finally:
        amp.detach()
    assert np.allclose(np.array(lamp.node().getColor()), (0.1, 0.2, 0.3, 1))


def test_helicopter_preset_gains_and_beam(showbase, panda_root):
    """The helicopter preset on a lamp of base colour 5×: 5 + 5·D + 6·A (paper Figure 2) with the
    beam-line term from per-light gains; the beam's colour scale follows effective/base."""
    base = showbase
    lamp = spot_lamp(base, panda_root, colour=0.05, name="searchlight")
    lamp.setPos(0, 20, 0)
    lamp.lookAt(0, 0, 0)                        # straight into the eyes
    base.camera.setPos(0, 0, 0)
    base.camera.lookAt(0, 20, 0)
    amp = attach(base, amplifier=presets.helicopter(),
                 gains={"searchlight": LightGains(d_min=1.0, d_max=10.0)})
    beam = amp.add_beam(lamp, length=15)
    try:
        img = render(base)
        assert amp.factor[amp.paths.index(lamp)] == pytest.approx(16 / 5, abs=1e-5)
        assert beam.getColorScale()[0] == pytest.approx(16 / 5, abs=1e-3)  # stored quantised
        assert np.array(lamp.node().getColor())[0] == pytest.approx(0.05 * 16 / 5, abs=1e-6)
        assert img.max() > 0                     # the beam is drawn (additive, no depth write)
    finally:
        amp.detach()
    assert beam.getColorScale()[0] == 1.0
    with pytest.raises(ValueError, match="Spotlight"):
        amp.add_beam(panda_root.attachNewNode(PointLight("not-a-spot")))


def test_stereo_display_regions_share_one_amplification(showbase, panda_root):
    base = showbase
    scene(base, panda_root)
    look_at_lamp(base)
    main = base.camNode.getDisplayRegion(0)
    main.setActive(False)
    regions = []
    for (x0, x1), channel in (((0, 0.5), Lens.SCLeft), ((0.5, 1), Lens.SCRight)):
        dr = base.win.makeDisplayRegion(x0, x1, 0, 1)
        dr.setCamera(base.cam)
        dr.setStereoChannel(channel)
        regions.append(dr)
    base.camLens.setInterocularDistance(0.064)
    base.camLens.setConvergenceDistance(1e4)
    base.camLens.setAspectRatio(0.75)
    try:
        before = render(base, 2)
        amp = attach(base, amplifier=Amplifier(gain_d=1.5))
        try:
            img = render(base, 3)
            assert amp.frames == 3                   # one amplification per frame
            w = img.shape[1] // 2
            assert_scaled(img[:, :w], before[:, :w], 2.5)
            assert_scaled(img[:, w:], before[:, w:], 2.5)
        finally:
            amp.detach()
    finally:
        for dr in regions:
            base.win.removeDisplayRegion(dr)
        main.setActive(True)
        base.camLens.setInterocularDistance(0)
        base.camLens.setAspectRatio(96 / 64)


def test_a_lens_view_vector_sets_the_spot_axis_and_the_gaze(showbase, panda_root):
    """A lens may look along another axis than +Y (Ursina's cameras look along +Z): the
    spot shines, and the camera looks, along their lenses' view vectors."""
    base = showbase
    spot = panda_root.attachNewNode(Spotlight("sideways"))
    spot.node().getLens().setViewVector((1, 0, 0), (0, 0, 1))
    spot.setPosHpr(1, 2, 3, 30, 10, 0)
    lens = base.camLens
    lens.setViewVector((0, 0, 1), (0, 1, 0))
    try:
        amp = attach(base, root=panda_root)
        amp.step()
        d = np.array(base.render.getRelativeVector(spot, (1, 0, 0)))
        i = amp.paths.index(spot)
        assert np.allclose(amp.lights.set.direction[i], to_lightamp(d / np.linalg.norm(d)),
                           atol=1e-5)
        g = np.array(base.render.getRelativeVector(base.cam, (0, 0, 1)))
        assert np.allclose(amp.head().forward, to_lightamp(g / np.linalg.norm(g)), atol=1e-5)
        amp.detach()
    finally:
        lens.setViewVector((0, 1, 0), (0, 0, 1))


def test_unchanged_frames_are_skipped_but_every_change_is_seen(showbase, panda_root):
    """A frame with nothing moved reuses the last reads; a light's own transform (even
    when something else computed the bounds since), its parent's, a sibling's, the
    camera's lens axes and the camera's pose are each seen the next frame."""
    base = showbase
    holder = panda_root.attachNewNode("holder")
    lamp = holder.attachNewNode(Spotlight("lamp"))
    lamp.setPos(1, 2, 3)
    base.render.setLight(lamp)
    look_at_lamp(base)
    amp = attach(base, root=panda_root)
    try:
        amp.step()
        head, before = amp.head(), amp.lights.set.geometry.copy()
        amp.step()
        assert amp.head() is head                       # nothing moved: reused
        assert np.array_equal(amp.lights.set.geometry, before)

        lamp.setPos(1, 2, 4)                            # the light's own transform,
        base.render.node().getBounds()                  # its bounds then computed by
        holder.node().getBounds()                       # others (a collision pass) first
        amp.step()
        assert np.allclose(amp.lights.set.position[0], to_lightamp((1, 2, 4)), atol=1e-6)
        holder.setPos(0, 0, 1)                          # its parent's
        amp.step()
        assert np.allclose(amp.lights.set.position[0], to_lightamp((1, 2, 5)), atol=1e-6)
        lamp.setHpr(90, 0, 0)                           # turned: +Y becomes −X
        amp.step()
        assert np.allclose(amp.lights.set.direction[0], to_lightamp((-1, 0, 0)), atol=1e-6)
        other = holder.attachNewNode(Spotlight("other"))
        amp.refresh()
        amp.step()
        i, j = amp.paths.index(lamp), amp.paths.index(other)
        other.setPos(0, 0, 7)                           # a sibling under the same parent
        amp.step()
        assert np.allclose(amp.lights.set.position[j], to_lightamp((0, 0, 8)), atol=1e-6)
        assert np.allclose(amp.lights.set.position[i], to_lightamp((1, 2, 5)), atol=1e-6)

        base.camLens.setViewVector((1, 0, 0), (0, 0, 1))  # the lens, camera unmoved
        amp.step()
        g = np.array(base.render.getRelativeVector(base.cam, (1, 0, 0)))
        assert np.allclose(amp.head().forward, to_lightamp(g), atol=1e-6)
        base.camLens.setViewVector((0, 1, 0), (0, 0, 1))
        base.camera.setH(30)                            # the camera's pose
        amp.step()
        g = camera_gaze(base)
        assert np.allclose(amp.head().forward, to_lightamp(g / np.linalg.norm(g)), atol=1e-6)
        base.camera.setScale(1, 2, 0.5)                 # sheared by a non-uniform scale
        base.camera.setR(20)
        amp.step()
        g = camera_gaze(base)
        assert np.allclose(amp.head().forward, to_lightamp(g / np.linalg.norm(g)), atol=1e-6)
        base.camera.setScale(0)                         # no pose: said, lights kept
        amp.step()
        assert "camera" in amp.problems
        base.camera.setScale(1)
        amp.step()
        assert "camera" not in amp.problems
    finally:
        base.camera.setScale(1)
        base.camera.setHpr(0, 0, 0)
        base.camLens.setViewVector((0, 1, 0), (0, 0, 1))
        amp.detach()


def card(parent, name, x, y, z, half, colour, *, later=False):
    """An unlit square facing the camera (−Y) at ``(x, y, z)``, ``half`` metres each
    side; ``later``: drawn after everything else (the beam included)."""
    from panda3d.core import CardMaker

    cm = CardMaker(name)
    cm.setFrame(-half, half, -half, half)
    path = parent.attachNewNode(cm.generate())
    path.setPos(x, y, z)
    path.setLightOff(1)
    path.setColor(*colour, 1)
    if later:
        path.setBin("fixed", 200)
    return path


def test_beam_follows_the_lamp_fades_and_is_depth_tested_without_depth_writes(
        showbase, panda_root):
    """In Panda3D's own image: the beam (a white lamp crossing the view 10 m ahead, from
    x = −6 to 6, alpha 0.1) draws 2·alpha·(1 − t) on black at its axis (its two faces),
    fading along its length; amplified, every pixel of it is effective/base brighter; a
    card in front hides it (depth test); a card behind it, drawn after it, is not hidden
    (no depth writes)."""
    base = showbase
    lens = base.camLens
    fov, near, far = lens.getFov(), lens.getNear(), lens.getFar()
    lens.setFov(90)
    lens.setNearFar(0.1, 100)
    lamp = panda_root.attachNewNode(Spotlight("lamp"))
    lamp.node().setColor((0.3, 0.3, 0.3, 1))
    lamp.setPos(-6, 10, 0)
    lamp.lookAt(6, 10, 0)
    base.render.setLight(lamp)
    card(panda_root, "front", 0.5, 5, 0, 0.3, (0, 0, 0.5))       # hides x ≈ 1
    card(panda_root, "behind", -4, 20, 0, 1.0, (0, 0.5, 0), later=True)
    gaze = [(-6.0, 10.0, 0.0)]                         # at the lamp: D = 1, A = 6/√136
    amp = attach(base, root=panda_root, amplifier=Amplifier(), gaze=lambda: gaze[0])
    try:
        amp.add_beam(lamp, length=12, radius=2, alpha=0.1)
        lit = render(base)
        f = float(amp.factor[0])
        assert f == pytest.approx(2 + 6 / math.sqrt(136), abs=1e-6)
        gaze[0] = (1.0, 0.0, 0.0)                      # along the beam: D = A = 0
        plain = render(base)
        assert amp.factor[0] == 1.0
    finally:
        amp.detach()
        lens.setFov(fov)
        lens.setNearFar(near, far)
    detached = render(base)
    assert np.array_equal(detached, plain)

    w, h = PANDA_W, PANDA_H
    px_per_m = w / 20                                  # 90° across, 10 m away
    cols = np.arange(w)
    x = (cols + 0.5 - w / 2) / px_per_m
    t = (x + 6) / 12
    row = plain[h // 2, :, 0]
    free = (t > 0.1) & (t < 0.95) & ~((x > -0.5) & (x < 2.0)) & ~((x > -3.2) & (x < -0.8))
    predicted = 2 * 0.1 * (1 - t) * 255
    assert np.abs(row[free] - predicted[free]).max() <= 3          # fades as 1 − t
    assert row[(t > 0.1) & (t < 0.2)].min() > 4 * row[(t > 0.8) & (t < 0.95)].max()
    amp_row = lit[h // 2, :, 0]
    assert np.abs(amp_row[free] - f * row[free]).max() <= 0.5 * (1 + f) + 1   # × f
    # the card in front: only its own blue, no beam over it
    hid = (x > 0.7) & (x < 1.3)
    assert (lit[h // 2, hid] == (0, 0, 127)).all() or (lit[h // 2, hid] == (0, 0, 128)).all()
    # the card behind, drawn after the beam: whole, the beam wrote no depth over it
    behind_cols = (x > -2.4) & (x < -1.6)
    got = lit[h // 2, behind_cols]
    assert (got[:, 0] == 0).all() and (np.abs(got[:, 1] - 127.5) <= 1).all()


@pytest.mark.parametrize("alphas", [(1.0, 0.5), (0.7, 0.7)], ids=["mixed", "shared"])
def test_written_colours_keep_each_lights_alpha(showbase, panda_root, alphas):
    base = showbase
    paths = []
    for k, a in enumerate(alphas):
        path = panda_root.attachNewNode(PointLight(f"p{k}"))
        path.node().setColor((0.2, 0.3, 0.4, a))
        path.setPos(0.2 * k, 5, 0)
        paths.append(path)
    base.camera.setPos(0, 0, 0)
    base.camera.lookAt(0, 5, 0)
    amp = attach(base, root=panda_root)
    try:
        amp.step()
        for path, a in zip(paths, alphas, strict=True):
            f = amp.factor[amp.paths.index(path)]
            assert f > 1.5                                # in the fovea: written
            got = np.array(path.node().getColor())
            assert np.allclose(got, (0.2 * f, 0.3 * f, 0.4 * f, a), atol=1e-6)
    finally:
        amp.detach()


def test_a_refresh_writes_every_light_again(showbase, panda_root):
    """After a refresh each light is written at the next frame even where its factor is
    then exactly 1 (a point light behind the head): none keeps an amplified colour."""
    base = showbase
    bulb = PointLight("bulb")
    bulb.setColor((0.3, 0.3, 0.3, 1))
    path = panda_root.attachNewNode(bulb)
    path.setPos(*LAMP)
    base.render.setLight(path)
    look_at_lamp(base)
    amp = attach(base, root=panda_root)
    try:
        amp.step()
        assert bulb.getColor()[0] > 0.3 * 1.5             # amplified
        amp.refresh()
        look_away(base)                                    # behind the head: factor 1
        amp.step()
        assert amp.factor[amp.paths.index(path)] == 1.0
        assert tuple(bulb.getColor()) == tuple(LColor(0.3, 0.3, 0.3, 1))
    finally:
        amp.detach()


def _assert_world_geometry(base, amp, paths, where):
    """Every light's position and direction in the light set equal Panda3D's own world
    queries (``where`` names the step that broke it)."""
    ls = amp.lights.set
    for path in paths:
        i = amp.paths.index(path)
        p = to_lightamp(path.getPos(base.render))
        axis = path.node().getDirection() if isinstance(path.node(), DirectionalLight) else (
            0, 1, 0)
        d = np.array(base.render.getRelativeVector(path, axis))
        d = to_lightamp(d / np.linalg.norm(d))
        if not isinstance(path.node(), DirectionalLight):
            assert np.allclose(ls.position[i], p, atol=2e-4), (where, path.getName())
        if not isinstance(path.node(), PointLight):
            assert np.allclose(ls.direction[i], d, atol=2e-5), (where, path.getName())


def test_every_move_is_seen_the_same_frame(showbase, panda_root):
    """Seeded random moves of lights and of their (nested) parents — setPos, setHpr,
    setMat, setScale, setPosHprScale, reparentTo and wrtReparentTo, the scene's bounds
    computed by others (a render, a collision pass) before or after the step, or not at
    all — are each in the light set at the next step, for every light."""
    from panda3d.core import LMatrix4f, TransformState

    base = showbase
    rng = np.random.default_rng(7)
    level = panda_root.attachNewNode("level")
    vehicle = level.attachNewNode("vehicle")          # a moving parent under the others'
    turret = vehicle.attachNewNode("turret")          # nested in it
    sibling = panda_root.attachNewNode("sibling")     # a moving parent beside them
    parents = [panda_root, level, vehicle, turret, sibling]
    lights = []
    for i in range(24):
        node = (PointLight, Spotlight, DirectionalLight)[i % 3](f"light{i}")
        node.setColor((0.2, 0.2, 0.2, 1))
        if isinstance(node, DirectionalLight):
            node.setDirection((0.3, 1, -0.2))
        path = parents[i % len(parents)].attachNewNode(node)
        path.setPosHpr(*(rng.normal(size=3) * 5), *(rng.random(3) * 360))
        lights.append(path)
    look_at_lamp(base)
    amp = attach(base, root=panda_root, rescan_frames=10_000)    # no rescan to rely on
    try:
        amp.step()
        _assert_world_geometry(base, amp, lights, "first frame")
        for frame in range(120):
            target = lights[rng.integers(len(lights))] if rng.random() < 0.6 else (
                parents[1 + rng.integers(len(parents) - 1)])
            op = rng.integers(7)
            v = rng.normal(size=3) * 4
            if op == 0:
                target.setPos(*v)
            elif op == 1:
                target.setHpr(*(rng.random(3) * 360))
            elif op == 2:
                mat = LMatrix4f(TransformState.makePosHprScale(
                    tuple(v), tuple(rng.random(3) * 360), tuple(0.5 + rng.random(3))).getMat())
                target.setMat(mat)
            elif op == 3:
                target.setScale(*(0.5 + rng.random(3)))
            elif op == 4:
                target.setPosHprScale(*v, *(rng.random(3) * 360), *(0.5 + rng.random(3)))
            elif op in (5, 6) and target in lights:
                new_parent = parents[rng.integers(len(parents))]
                (target.reparentTo if op == 5 else target.wrtReparentTo)(new_parent)
            else:                                        # a parent moves to another
                new_parent = panda_root if target is not sibling else level
                if not new_parent.isAncestorOf(target) or new_parent == target.getParent():
                    target.wrtReparentTo(new_parent)
            others = rng.integers(3)
            if others == 1:
                base.graphicsEngine.renderFrame()       # its cull computes the bounds
            elif others == 2:
                base.render.node().getBounds()           # as a collision pass would
            amp.step()
            _assert_world_geometry(base, amp, lights, f"frame {frame}: op {op} on "
                                   f"{target.getName()}")
            if rng.random() < 0.3:
                base.graphicsEngine.renderFrame()       # drawn after the step
    finally:
        amp.detach()


def test_lights_added_removed_or_moved_between_parents_are_seen_at_once(showbase,
                                                                        panda_root):
    """A light added under, removed from, or reparented between the parents of lights
    already found is in (or out of) the light set at the next step, without a rescan."""
    base = showbase
    left, right = panda_root.attachNewNode("left"), panda_root.attachNewNode("right")
    right.setPos(10, 0, 0)
    a = left.attachNewNode(PointLight("a"))
    b = right.attachNewNode(PointLight("b"))
    look_at_lamp(base)
    amp = attach(base, root=panda_root, rescan_frames=10_000)
    try:
        amp.step()
        c = left.attachNewNode(PointLight("c"))
        c.setPos(1, 2, 3)
        amp.step()
        assert "c" in [p.getName() for p in amp.paths]
        _assert_world_geometry(base, amp, [a, b, c], "added")
        a.reparentTo(right)                              # its local position kept
        amp.step()
        _assert_world_geometry(base, amp, [a, b, c], "reparented")
        b.removeNode()
        amp.step()
        assert [p.getName() for p in amp.paths if p.getName() == "b"] == []
        _assert_world_geometry(base, amp, [a, c], "removed")
    finally:
        amp.detach()


def test_the_spread_rescan_finds_new_lights_and_app_colours(showbase, panda_root):
    """Lights added under nodes that hold no light yet, and colours the app sets, are
    found by the rescan walk within two walks (``2 × rescan_frames`` frames), each frame
    visiting only its share of the nodes; lights removed there are dropped the same way;
    a subtree whose bounds stayed the same object is not walked again (its lights are
    taken from the last walk), and a light added under it then is found."""
    base = showbase
    lamp = scene(base, panda_root)
    for i in range(60):                                   # nodes for the walk to visit
        panda_root.attachNewNode(f"empty{i}")
    look_at_lamp(base)
    amp = attach(base, root=panda_root, rescan_frames=4)
    try:
        amp.step()
        group = panda_root.attachNewNode("group").attachNewNode("deeper")
        late = group.attachNewNode(PointLight("late"))
        late.node().setColor((0.2, 0.1, 0.1, 1))
        frames = 0
        while "late" not in [p.getName() for p in amp.paths]:
            amp.step()
            frames += 1
            assert frames <= 8, "the walk did not find the new light"
        assert amp._walk_budget < amp._walk_size / 2     # a share of the nodes a step
        lamp.node().setColor((0.1, 0.2, 0.3, 1))          # the app's new base colour
        for _ in range(8):
            amp.step()
        assert np.allclose(amp._base[amp.paths.index(lamp)], (0.1, 0.2, 0.3, 1), atol=1e-6)
        late.removeNode()
        for _ in range(8):
            amp.step()
        assert "late" not in [p.getName() for p in amp.paths]
        for _ in range(12):                              # drawn: the root's bounds fresh,
            amp.step()                                   # a walk that found them all
            base.graphicsEngine.renderFrame()            # lets the next take its lights
        assert amp._walk_size == 1                       # from the root's record at once
        again = panda_root.attachNewNode("another").attachNewNode(Spotlight("again"))
        for _ in range(8):                               # ... until something comes
            amp.step()
            base.graphicsEngine.renderFrame()
        assert "again" in [p.getName() for p in amp.paths]
        _assert_world_geometry(base, amp, [again, lamp], "found by the walk")
    finally:
        amp.detach()
    assert np.allclose(np.array(lamp.node().getColor()), (0.1, 0.2, 0.3, 1), atol=1e-6)


def test_the_rescan_skips_unchanged_subtrees_and_sees_changes_deep_in_them(showbase,
                                                                          panda_root):
    """A scene of many small models, one with a light deep inside: once walked with their
    bounds computed (a render), later walks take each unchanged model's lights from the
    last walk (far fewer nodes visited, and no refresh: the lights found stay the same); a
    light added or removed deep inside a model is seen within a few walks."""
    base = showbase
    models = []
    for m in range(30):
        model = panda_root.attachNewNode(f"model{m}")
        for k in range(3):
            part = model.attachNewNode(f"part{k}")
            for j in range(3):
                part.attachNewNode(f"leaf{j}")
        models.append(model)
    deep = models[5].find("part1/leaf2").attachNewNode(PointLight("deep"))
    look_at_lamp(base)
    amp = attach(base, root=panda_root, rescan_frames=4)
    refreshes = []
    inner = amp.refresh
    amp.refresh = lambda **kw: (refreshes.append(1), inner(**kw))[1]
    try:
        assert [p.getName() for p in amp.paths] == ["deep"]
        for _ in range(16):
            base.graphicsEngine.renderFrame()
            amp.step()
        nodes = panda_root.countNumDescendants() + 1
        assert refreshes == [] and amp._walk_size < nodes / 4, (amp._walk_size, nodes)
        late = models[17].find("part2").attachNewNode("new").attachNewNode(Spotlight("late"))
        frames = 0
        while "late" not in [p.getName() for p in amp.paths]:
            base.graphicsEngine.renderFrame()
            amp.step()
            frames += 1
            assert frames <= 12, "a light deep in a walked model was not found"
        _assert_world_geometry(base, amp, [late, deep], "deep in a model")
        deep.removeNode()
        for _ in range(12):
            base.graphicsEngine.renderFrame()
            amp.step()
        assert [p.getName() for p in amp.paths] == ["late"]
    finally:
        amp.detach()
