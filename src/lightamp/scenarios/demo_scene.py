"""Render a lit test scene with a visible, amplified searchlight beam to a PNG.

    python -m lightamp.scenarios.demo_scene out.png
    python -m lightamp.scenarios.demo_scene out.png --mode hdr --stereo --gaze away
    python -m lightamp.scenarios.demo_scene out.png --scene my_scene.glb   # your glTF scene

A night street: ground, buildings, two street lamps, a moon, a ball, and a hovering
helicopter whose searchlight (the paper's Figure 2 lamp, amplified with its constants)
sweeps the ground in front of the viewer. With ``--scene`` a glTF 2.0 file instead (its
``KHR_lights_punctual`` lights, see :mod:`lightamp.scene.gltf`), seen from outside its
bounds, looking at its brightest light (``--gaze away``: the opposite way), amplified by
the gain rule with the file's per-light gains.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..core import PROFILES, Amplifier, DirectionalLight, Head, PointLight, SpotLight, presets
from ..outputs import render_image
from ..render import Renderer, save_png
from ..scene import FrameLoop, LightNode, Material, MeshNode, Node, Scene, box, cylinder, plane
from ..scene import sphere as sphere_mesh
from ..scene.gltf import load_gltf, viewpoint


def build_demo_scene() -> Scene:
    """The demo scene (world metres, viewer expected near the origin at eye height)."""
    scene = Scene(global_ambient=(0.03, 0.03, 0.05), background=(0.02, 0.025, 0.06))
    scene.add(MeshNode("ground", plane(80, 80, subdivisions=40),
                       Material(ambient=(0.3, 0.3, 0.3), diffuse=(0.35, 0.35, 0.33),
                                specular=(0.1, 0.1, 0.1), shininess=8)))
    rng = np.random.default_rng(3)
    for k, x in enumerate((-14, -9, 9, 14)):
        h = float(rng.uniform(6, 14))
        scene.add(MeshNode(f"building{k}", box((4, h, 6)),
                           Material(diffuse=tuple(rng.uniform(0.3, 0.6, 3))),
                           translation=(x, h / 2, -28 + 4 * k)))
    scene.add(MeshNode("ball", sphere_mesh(1.0, segments=48, rings=24),
                       Material(diffuse=(0.7, 0.15, 0.1), specular=(0.8, 0.8, 0.8),
                                shininess=40), translation=(3.5, 1.0, -12)))
    for k, x in enumerate((-5.0, 5.0)):
        scene.add(MeshNode(f"pole{k}", cylinder(0.08, 4.0), Material(diffuse=(0.2,) * 3),
                           translation=(x, 2.0, -14)))
        scene.add(LightNode(SpotLight(position=(x, 4.0, -14), direction=(0, -1, 0),
                                      cutoff=50, exponent=6, color=(1.0, 0.75, 0.45),
                                      attenuation=(1, 0.05, 0.02), intensity=1.2,
                                      name=f"street{k}")))
        scene.add(LightNode(PointLight(position=(x, 3.9, -14), color=(1.0, 0.8, 0.5),
                                       attenuation=(1, 0.5, 2.0), intensity=0.3)))
    scene.add(LightNode(DirectionalLight(direction=(0.3, -1.0, -0.6), color=(0.25, 0.28, 0.4),
                                         name="moon")))
    heli = scene.add(Node("helicopter", translation=(-3, 9, -22)))
    heli.on_update = lambda node, t, dt: setattr(
        node, "translation", (-3 + 2 * np.sin(0.5 * t), 9 + 0.3 * np.sin(1.3 * t), -22))
    body = Material(diffuse=(0.15, 0.17, 0.15), specular=(0.3, 0.3, 0.3), shininess=20)
    heli.add(MeshNode("fuselage", sphere_mesh(1.0, segments=32, rings=16), body,
                      scale=(2.0, 1.0, 1.2)))
    heli.add(MeshNode("tail", cylinder(0.15, 4.0), body, translation=(3.0, 0.3, 0),
                      rotation=(0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4))))
    heli.add(MeshNode("rotor", box((7.0, 0.05, 0.25)), Material(diffuse=(0.1,) * 3),
                      translation=(0, 1.0, 0)))
    lamp = heli.add(LightNode(presets.helicopter_lamp(color=(1.0, 0.97, 0.9),
                                                      attenuation=(1, 0.0, 0.002)),
                              translation=(0, -0.9, -1.6)))
    lamp.look_at((0, 0, -7))
    return scene


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` → ``(640, 480)``; ``ValueError`` naming ``--size`` otherwise."""
    parts = text.lower().replace("×", "x").split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise ValueError(f"--size: expected WIDTHxHEIGHT in pixels, e.g. 640x480, got "
                         f"{text!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"--size: width and height must be ≥ 1, got {text!r}")
    return w, h


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(prog="python -m lightamp.scenarios.demo_scene",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="PNG to write")
    ap.add_argument("--mode", choices=["ldr", "hdr"], default="ldr")
    ap.add_argument("--tonemap", choices=["aces", "reinhard"], default="aces")
    ap.add_argument("--exposure", type=float, default=1.0)
    ap.add_argument("--size", default="640x480", help="per-eye WxH (default 640x480)")
    ap.add_argument("--stereo", action="store_true", help="side-by-side left | right")
    ap.add_argument("--gaze", choices=["lamp", "away"], default="lamp",
                    help="look toward the helicopter (amplified) or away from it")
    ap.add_argument("--no-amplifier", action="store_true", help="base intensities only")
    ap.add_argument("--samples", type=int, default=4, help="MSAA samples")
    ap.add_argument("--scene", type=Path, help="a glTF 2.0 file to render instead")
    ap.add_argument("--light-scale", type=float, default=1.0,
                    help="multiply the glTF scene's light intensities")
    args = ap.parse_args(argv)
    w, h = parse_size(args.size)
    if args.scene is not None:
        scene = load_gltf(args.scene, scale=args.light_scale)
        _, eye, target = viewpoint(scene)
        look = np.subtract(target, eye) * (1.0 if args.gaze == "lamp" else -1.0)
        head = Head.looking(eye, look)
        amp = None if args.no_amplifier else Amplifier()
    else:
        scene = build_demo_scene()
        target = (-2.5, 4.5, -22) if args.gaze == "lamp" else (12, 1.0, -12)
        head = Head.looking((0, 1.7, 0), np.subtract(target, (0, 1.7, 0)))
        amp = None if args.no_amplifier else presets.helicopter()
    loop = FrameLoop(scene, head, amp)
    state = loop.step(0.0, 1 / 60)
    v8 = PROFILES["v8"]
    with Renderer(w, h, mode=args.mode, tonemap=args.tonemap, exposure=args.exposure,
                  samples=args.samples, beam_strength=0.5) as r:
        img = render_image(r, scene, v8.views(head) if args.stereo else v8.view(head))
    out = save_png(img, args.out)
    names = [n.name for n in scene.light_nodes()]
    eff = ", ".join(f"{n}={e:.2f}" for n, e in zip(names, state.effective, strict=True))
    print(f"wrote {out} ({img.shape[1]}×{img.shape[0]}); effective: {eff}")
    return out


if __name__ == "__main__":
    main()
