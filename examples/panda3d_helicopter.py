"""The helicopter searchlight in Panda3D, amplified by lightamp (paper Figure 2).

    python examples/panda3d_helicopter.py                       # a window; Esc quits
    python examples/panda3d_helicopter.py --screenshot out.png  # headless, the frame at 4 s
    python examples/panda3d_helicopter.py --screenshot base.png --no-amplify

The app is an ordinary ShowBase; lightamp's part is the two lines marked ``lightamp``.
Fixed-function lighting (no ``setShaderAuto``: its generator needs Cg, which Mesa's
headless llvmpipe lacks), so the street is finely tessellated.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import helicopter_layout as layout  # noqa: E402
from panda3d.core import loadPrcFileData  # noqa: E402

from lightamp.core import presets  # noqa: E402
from lightamp.scene import Mesh  # noqa: E402


def geom_node(mesh: Mesh, name: str):
    """A lightamp mesh (Y up) as a Panda3D GeomNode (Z up)."""
    from panda3d.core import (
        Geom,
        GeomNode,
        GeomTriangles,
        GeomVertexData,
        GeomVertexFormat,
        GeomVertexWriter,
    )

    from lightamp.integrations.panda3d import from_lightamp

    vdata = GeomVertexData(name, GeomVertexFormat.getV3n3(), Geom.UHStatic)
    vdata.setNumRows(len(mesh.positions))
    vw, nw = GeomVertexWriter(vdata, "vertex"), GeomVertexWriter(vdata, "normal")
    for p, n in zip(from_lightamp(mesh.positions).tolist(), from_lightamp(mesh.normals).tolist(),
                    strict=True):
        vw.addData3(*p)
        nw.addData3(*n)
    tris = GeomTriangles(Geom.UHStatic)
    for a, b, c in mesh.indices.tolist():
        tris.addVertices(a, b, c)
    geom = Geom(vdata)
    geom.addPrimitive(tris)
    node = GeomNode(name)
    node.addGeom(geom)
    return node


def build(base, amplify: bool):
    from panda3d.core import AmbientLight, DirectionalLight, Material, PointLight, Spotlight

    from lightamp.integrations.panda3d import LightGains, attach, from_lightamp

    def at(v):
        return tuple(from_lightamp(v).tolist())

    render = base.render
    material = Material()
    material.setDiffuse((0.6, 0.6, 0.62, 1))
    material.setAmbient((0.6, 0.6, 0.62, 1))
    for mesh, name in ((layout.ground(), "street"), (layout.blocks(), "blocks")):
        render.attachNewNode(geom_node(mesh, name)).setMaterial(material)
    heli = render.attachNewNode("helicopter")
    heli.attachNewNode(geom_node(layout.helicopter_body(), "hull")).setColor(0.2, 0.22, 0.2, 1)

    fill = render.attachNewNode(AmbientLight("night"))
    fill.node().setColor((0.02, 0.02, 0.03, 1))
    moon = render.attachNewNode(DirectionalLight("moon"))
    moon.node().setColor((0.05, 0.05, 0.07, 1))
    moon.lookAt(*at((0.3, -1.0, 0.2)))
    lamp = heli.attachNewNode(Spotlight("searchlight"))
    c0 = layout.LAMP_BASE
    lamp.node().setColor((0.1 * c0, 0.1 * c0, 0.09 * c0, 1))
    lamp.node().getLens().setFov(16)
    lamp.node().setExponent(10)
    lamp.setPos(*at((0.0, -1.2, -1.0)))
    for light in (fill, moon, lamp):
        render.setLight(light)
    for i, p in enumerate(layout.street_lamps()):
        bulb = render.attachNewNode(PointLight(f"street-lamp-{i}"))
        bulb.node().setColor((0.35, 0.25, 0.12, 1))
        bulb.node().setAttenuation((1, 0.05, 0.01))
        bulb.setPos(*at(p))
        render.setLight(bulb)

    base.camLens.setFov(60)
    base.camLens.setNearFar(0.1, 300)
    base.setBackgroundColor(0.01, 0.01, 0.02, 1)
    base.disableMouse()
    base.camera.setPos(*at(layout.EYE))

    def fly(task):
        t = min(task.time, layout.DURATION) if FIXED_T is None else FIXED_T
        heli.setPos(*at(layout.helicopter_position(t)))
        lamp.lookAt(render, *at(layout.beam_target(t)))
        base.camera.lookAt(*at(layout.helicopter_position(t)))
        return task.cont

    base.taskMgr.add(fly, "fly", sort=0)
    amp = None
    if amplify:   # lightamp: the paper's helicopter lamp, 5 + 5·D_beam + 6·A
        amp = attach(base, amplifier=presets.helicopter(),
                     gains={"searchlight": LightGains(d_min=1.0, d_max=10.0)})
        amp.add_beam(lamp, length=25, alpha=0.15)
    return amp


FIXED_T: float | None = None


def main(argv: list[str] | None = None) -> None:
    global FIXED_T
    args = layout.arguments(argv, __doc__.splitlines()[0])
    w, h = args.size
    config = [f"win-size {w} {h}", "audio-library-name null", "sync-video false",
              "notify-level warning", "default-directnotify-level warning",
              "window-title lightamp in Panda3D"]
    if args.screenshot:
        FIXED_T = args.time
        config += ["window-type offscreen", "load-display p3headlessgl",
                   "framebuffer-multisample 0"]
    loadPrcFileData("example", "\n".join(config))
    from direct.showbase.ShowBase import ShowBase

    base = ShowBase()
    amp = build(base, amplify=not args.no_amplify)
    if args.screenshot:
        from panda3d.core import Filename

        for _ in range(3):
            base.taskMgr.step()
        args.screenshot.parent.mkdir(parents=True, exist_ok=True)
        if not base.win.saveScreenshot(Filename.fromOsSpecific(str(args.screenshot))):
            sys.exit(f"could not write {args.screenshot}")
        if amp is not None:
            i = [p.getName() for p in amp.paths].index("searchlight")
            print(layout.searchlight_line(args.time, amp.factor[i]))
        base.destroy()
        return
    base.accept("escape", sys.exit)
    base.run()


if __name__ == "__main__":
    main()
