"""Visible beams (a cone per spot with a ``Beam``) and lamp glows, added over the image."""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, NamedTuple

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..core.lights import SpotLight
from ..core.transforms import look_rotation
from ..scene.geometry import Mesh, cone
from .context import build_program
from .lightpack import FrameLights


def unit_beam_mesh() -> Mesh:
    """Cone side, apex at the origin, opening along −Z to z = −1 with radius 1."""
    side = cone(1.0, 1.0, segments=48, caps=False)
    m = np.eye(4)
    m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # +Y → +Z, so the base (−Y) goes to −Z
    m[2, 3] = -0.5
    return side.transformed(m)


class _Lamp:
    """A beam lamp's cone (model matrix: the unit cone scaled to the beam and placed at
    the light), world position and the beam and glow colours, for one set of its fields
    (``key``)."""

    def __init__(self, light: SpotLight, key: tuple[Any, ...], beam_strength: float,
                 glow_strength: float) -> None:
        assert light.beam is not None
        self.light, self.key = light, key
        color = np.asarray(light.color, np.float64)
        length = light.beam.length
        radius = light.beam.radius
        if radius is None:
            radius = length * math.tan(math.radians(min(light.cutoff, 89.0)))
        model = np.eye(4)
        model[:3, :3] = look_rotation(light.direction) * np.array([radius, radius, length])
        model[:3, 3] = light.position
        self.model = model
        #: The cone's normal matrix in world (``model``'s 3×3, inverse transposed): an
        #: eye's is its rigid view rotation times this.
        self.normal = np.linalg.inv(model[:3, :3]).T
        self.position = np.asarray(light.position)
        #: ``model``'s first three columns' rotation-scale entries, the normal matrix's
        #: columns and the position as floats: an eye's products are summed from them.
        self.model_columns = tuple(map(tuple, model[:3, :3].T.tolist()))
        self.normal_columns = tuple(map(tuple, self.normal.T.tolist()))
        self.position_floats = tuple(self.position.tolist())
        self.beam_color = tuple(color * beam_strength)
        self.glow_color = tuple(color * glow_strength)
        #: The colours as the float32 bytes of a ``vec3`` uniform.
        self.beam_color_bytes = np.asarray(self.beam_color, np.float32).tobytes()
        self.glow_color_bytes = np.asarray(self.glow_color, np.float32).tobytes()


class BeamPass:
    """The beam and glow programs and geometry; ``keep`` takes ownership of each GL
    object made (the renderer releases them)."""

    def __init__(self, ctx: moderngl.Context, keep: Callable[[Any], Any]) -> None:
        self.ctx = ctx
        self._beam_prog = keep(build_program(ctx, "beam.vert", "beam.frag"))
        beam = unit_beam_mesh()
        vbo = keep(ctx.buffer(np.hstack([beam.positions, beam.normals]).astype("f4")
                              .tobytes()))
        ibo = keep(ctx.buffer(beam.indices.astype("u4").tobytes()))
        self._beam_vao = keep(ctx.vertex_array(
            self._beam_prog, [(vbo, "3f 3f", "in_position", "in_normal")], ibo,
            skip_errors=True))
        self._glow_prog = keep(build_program(ctx, "glow.vert", "glow.frag"))
        quad = np.array([-1, -1, 1, -1, -1, 1, 1, 1], "f4")
        glow_vbo = keep(ctx.buffer(quad.tobytes()))
        self._glow_vao = keep(ctx.vertex_array(self._glow_prog, [(glow_vbo, "2f",
                                                                  "in_corner")]))
        self._lamps: dict[int, _Lamp] = {}   # by id(light)
        #: The bytes last written into the programs' uniforms (the programs are ours).
        self._last: dict[tuple[str, str], bytes] = {}
        # The uniforms each draw sets, looked up once.
        self._beam_u = {n: self._beam_prog[n] for n in ("u_model_view", "u_projection",
                                                        "u_normal_matrix", "u_color",
                                                        "u_ratio")}
        self._glow_u = {n: self._glow_prog[n] for n in ("u_center", "u_size", "u_projection",
                                                        "u_color", "u_ratio")}

    def _lamp(self, light: SpotLight, beam_strength: float, glow_strength: float) -> _Lamp:
        """What the beam and glow of ``light`` need that no eye changes (kept per light
        while its fields and the strengths stay the same)."""
        beam = light.beam
        assert beam is not None
        key = (light.position, light.direction, light.color, light.cutoff, beam.length,
               beam.radius, beam_strength, glow_strength)
        lamp = self._lamps.get(id(light))
        if lamp is None or lamp.light is not light or lamp.key != key:
            if len(self._lamps) > 4096:
                self._lamps.clear()
            lamp = self._lamps[id(light)] = _Lamp(light, key, beam_strength, glow_strength)
        return lamp

    def uniforms(self, pack: FrameLights, views: NDArray[np.float64], *,
                 beam_strength: float, glow_strength: float) -> list[list[_LampDraw]]:
        """Per view of ``views`` ``(E, 4, 4)`` (a frame's view matrices) what each lit beam
        lamp of ``pack.beams`` writes into the beam and glow programs: each view's products
        in plain floats (a few numpy calls on 4×4 matrices cost more than a lamp's sums);
        ``views`` are rigid (last row 0 0 0 1)."""
        rows = views.tolist()
        out: list[list[_LampDraw]] = [[] for _ in rows]
        for node, ratio in pack.beams:
            if ratio <= 0:
                continue
            light = node.light
            assert isinstance(light, SpotLight) and light.beam is not None
            lamp = self._lamp(light, beam_strength, glow_strength)
            ratio_bytes = struct.pack("f", ratio)
            model, normal = lamp.model_columns, lamp.normal_columns
            px, py, pz = lamp.position_floats
            for k, ((a0, a1, a2, ax), (b0, b1, b2, bx), (d0, d1, d2, dx), _) in enumerate(rows):
                # Each entry summed as numpy's product sums it (from 0.0, term by term; a
                # sum from 0.0 is never −0, so leaving out the terms that are ±0 — the
                # model's and the view's last rows are 0 0 0 1 — leaves its bits): the
                # same float32 bytes as the products in numpy, without a call on a 4×4.
                mv: list[float] = []
                for c0, c1, c2 in model:
                    mv += (0.0 + a0 * c0 + a1 * c1 + a2 * c2, 0.0 + b0 * c0 + b1 * c1 + b2 * c2,
                           0.0 + d0 * c0 + d1 * c1 + d2 * c2, 0.0)
                cx = 0.0 + a0 * px + a1 * py + a2 * pz + ax     # the glow's centre in the eye
                cy = 0.0 + b0 * px + b1 * py + b2 * pz + bx
                cz = 0.0 + d0 * px + d1 * py + d2 * pz + dx
                mv += (cx, cy, cz, 1.0)
                nm: list[float] = []
                for c0, c1, c2 in normal:
                    nm += (0.0 + a0 * c0 + a1 * c1 + a2 * c2, 0.0 + b0 * c0 + b1 * c1 + b2 * c2,
                           0.0 + d0 * c0 + d1 * c1 + d2 * c2)
                out[k].append(_LampDraw(struct.pack("16f", *mv), struct.pack("9f", *nm),
                                        lamp.beam_color_bytes, lamp.glow_color_bytes,
                                        ratio_bytes, struct.pack("3f", cx, cy, cz)
                                        if cz < -1e-6 else None))
        return out

    def draw(self, fbo: moderngl.Framebuffer, lamps: list[_LampDraw], proj: bytes, *,
             beams: bool, glow: bool, glow_size: float) -> int:
        """Add the beams and/or glows of ``lamps`` (one view's :meth:`uniforms`) to
        ``fbo`` (depth-tested, no depth writes); returns the draw count."""
        ctx = self.ctx
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        fbo.depth_mask = False
        draws = 0
        size = struct.pack("f", glow_size)
        last = self._last
        for lamp in lamps:
            if beams:
                u = self._beam_u
                u["u_model_view"].write(lamp.model_view)
                u["u_normal_matrix"].write(lamp.normal_matrix)
                for name, data in (("u_projection", proj), ("u_color", lamp.beam_color),
                                   ("u_ratio", lamp.ratio)):
                    if last.get(("beam", name)) != data:   # (both eyes: the same values)
                        u[name].write(data)
                        last["beam", name] = data
                self._beam_vao.render(moderngl.TRIANGLES)
                draws += 1
            if glow and glow_size > 0 and lamp.center is not None:   # in front of the eye
                g = self._glow_u
                g["u_center"].write(lamp.center)
                for name, data in (("u_size", size), ("u_projection", proj),
                                   ("u_color", lamp.glow_color), ("u_ratio", lamp.ratio)):
                    if last.get(("glow", name)) != data:
                        g[name].write(data)
                        last["glow", name] = data
                self._glow_vao.render(moderngl.TRIANGLE_STRIP)
                draws += 1
        fbo.depth_mask = True
        ctx.disable(moderngl.BLEND)
        return draws


class _LampDraw(NamedTuple):
    """One lamp's beam and glow uniforms in one view, as bytes: the cone's model-view and
    normal matrix, the colours, ``effective / base``, the glow's eye-space centre
    (``None``: not in front of the eye)."""

    model_view: bytes
    normal_matrix: bytes
    beam_color: bytes
    glow_color: bytes
    ratio: bytes
    center: bytes | None
