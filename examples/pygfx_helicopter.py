"""The helicopter searchlight in pygfx, amplified by lightamp (paper Figure 2).

    python examples/pygfx_helicopter.py                       # a window (glfw)
    python examples/pygfx_helicopter.py --screenshot out.png  # headless, the frame at 4 s
    python examples/pygfx_helicopter.py --screenshot base.png --no-amplify

The app is ordinary pygfx; lightamp's part is the lines marked ``lightamp``. Headless it
renders with wgpu on whatever adapter there is (Mesa's lavapipe on a machine without GPU).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import helicopter_layout as layout  # noqa: E402
import numpy as np  # noqa: E402
import pygfx as gfx  # noqa: E402

from lightamp.core import presets  # noqa: E402
from lightamp.scene import Mesh  # noqa: E402


def gfx_mesh(mesh: Mesh, material: gfx.Material) -> gfx.Mesh:
    """A lightamp mesh as a pygfx mesh (the same frame: +Y up, metres)."""
    geometry = gfx.Geometry(positions=mesh.positions, normals=mesh.normals,
                            indices=mesh.indices.astype(np.int32))
    return gfx.Mesh(geometry, material)


def build(amplify: bool, renderer) -> tuple:
    from lightamp.integrations.pygfx import LightGains, attach

    scene = gfx.Scene()
    stone = gfx.MeshPhongMaterial(color=(0.6, 0.6, 0.62), specular=(0.05, 0.05, 0.05))
    scene.add(gfx_mesh(layout.ground(), stone), gfx_mesh(layout.blocks(), stone))
    heli = gfx.Group()
    heli.add(gfx_mesh(layout.helicopter_body(), gfx.MeshPhongMaterial(color=(0.2, 0.22, 0.2))))
    scene.add(heli)
    night = gfx.AmbientLight(color=(0.6, 0.6, 0.9), intensity=0.03)
    night.name = "night"
    scene.add(night)
    moon = gfx.DirectionalLight(color=(0.7, 0.7, 1.0), intensity=0.08)
    moon.name = "moon"
    moon.local.position = (-3, 10, 2)
    scene.add(moon)
    lamp = gfx.SpotLight(color=(1.0, 1.0, 0.9), intensity=layout.LAMP_BASE * 20,
                         angle=math.radians(8), penumbra=0.3, decay=1.0)
    lamp.name = "searchlight"
    lamp.local.position = (0.0, -1.2, -1.0)
    heli.add(lamp)
    scene.add(lamp.target)
    for i, p in enumerate(layout.street_lamps()):
        bulb = gfx.PointLight(color=(1.0, 0.7, 0.35), intensity=6.0, decay=2.0)
        bulb.name = f"street-lamp-{i}"
        bulb.local.position = p
        scene.add(bulb)
    camera = gfx.PerspectiveCamera(60, 4 / 3, depth_range=(0.1, 300))
    camera.local.position = layout.EYE
    scene.add(camera)
    amp = None
    if amplify:   # lightamp: the paper's helicopter lamp, 5 + 5·D_beam + 6·A
        amp = attach(scene, camera, renderer=renderer, amplifier=presets.helicopter(),
                     gains={"searchlight": LightGains(d_min=1.0, d_max=10.0)})

    def place(t: float) -> None:
        heli.local.position = layout.helicopter_position(t)
        lamp.target.local.position = layout.beam_target(t)
        camera.look_at(layout.helicopter_position(t))

    return scene, camera, place, amp, lamp


def main(argv: list[str] | None = None) -> None:
    args = layout.arguments(argv, __doc__.splitlines()[0])
    w, h = args.size
    if args.screenshot:
        from rendercanvas.offscreen import RenderCanvas
    else:
        from rendercanvas.auto import RenderCanvas, loop
    canvas = RenderCanvas(size=(w, h), pixel_ratio=1, title="lightamp in pygfx")
    renderer = gfx.WgpuRenderer(canvas)
    scene, camera, place, amp, lamp = build(not args.no_amplify, renderer)
    if amp is not None:
        place(args.time)
        amp.add_beam(lamp, length=25, alpha=0.15)   # lightamp: follows the lamp each frame
    if args.screenshot:
        place(args.time)
        canvas.request_draw(lambda: renderer.render(scene, camera))
        image = np.asarray(canvas.draw())
        from PIL import Image

        args.screenshot.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(image[:, :, :3]).save(args.screenshot)
        if amp is not None:
            i = amp.lights.names.index("searchlight")
            print(layout.searchlight_line(args.time, amp.factor[i]))
        return
    start = time.perf_counter()

    def frame() -> None:
        t = (time.perf_counter() - start) % layout.DURATION
        place(t)
        renderer.render(scene, camera)
        canvas.request_draw()

    canvas.request_draw(frame)
    loop.run()


if __name__ == "__main__":
    main()
