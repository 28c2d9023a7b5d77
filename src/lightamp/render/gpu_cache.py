"""GPU copies of meshes and textures, shared by every pass of a :class:`~.Renderer`.

Both are keyed by object identity (treat meshes and textures as immutable). A mesh is
uploaded once with its bounding-box corners and, when every vertex has the same normal,
that normal; it gets one vertex array per program that draws it. :meth:`GpuCache.evict`
drops what has not been used for a while.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..scene.geometry import Mesh


@dataclass(eq=False)
class GpuMesh:
    """One uploaded mesh: interleaved position/normal/uv vertices and uint32 indices."""

    mesh: Mesh
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    #: ``(8, 3)`` model-space corners of the bounding box.
    corners: NDArray[np.float64]
    #: The unit normal shared by every vertex (a flat mesh), else ``None``.
    flat_normal: NDArray[np.float64] | None
    #: The frame it was last used in.
    used: int = 0
    #: Vertex arrays by ``id(program)``.
    vaos: dict[int, moderngl.VertexArray] = field(default_factory=dict)

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.vaos.clear()
        self.vbo.release()
        self.ibo.release()


class GpuCache:
    """Meshes, their vertex arrays and textures on the GPU, counted in frames."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        #: Frames begun (:meth:`next_frame`); an entry's ``used`` is one of these.
        self.frame = 0
        self._meshes: dict[int, GpuMesh] = {}
        self._textures: dict[int, tuple[NDArray[np.uint8], moderngl.Texture, int]] = {}

    def next_frame(self) -> int:
        """Start a frame; returns its number."""
        self.frame += 1
        return self.frame

    def mesh(self, mesh: Mesh) -> GpuMesh:
        """``mesh`` on the GPU (uploaded on first use), marked used this frame."""
        entry = self._meshes.get(id(mesh))
        if entry is None or entry.mesh is not mesh:
            uvs = mesh.uvs if mesh.uvs is not None else np.zeros((mesh.vertex_count, 2))
            data = np.hstack([mesh.positions, mesh.normals, uvs]).astype("f4")
            lo, hi = mesh.bounds()
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])])
            normals = np.asarray(mesh.normals, np.float64)
            flat = (len(normals) > 0 and float(np.ptp(normals, axis=0).max()) <= 1e-7
                    and float(np.linalg.norm(normals[0])) > 0)
            entry = GpuMesh(mesh, self.ctx.buffer(data.tobytes()),
                            self.ctx.buffer(mesh.indices.astype("u4").tobytes()), corners,
                            normals[0] / np.linalg.norm(normals[0]) if flat else None)
            self._meshes[id(mesh)] = entry
        entry.used = self.frame
        return entry

    def vao(self, prog: moderngl.Program, mesh: Mesh) -> moderngl.VertexArray:
        """The vertex array drawing ``mesh`` with ``prog`` (made on first use)."""
        entry = self.mesh(mesh)
        vao = entry.vaos.get(id(prog))
        if vao is None:
            vao = self.ctx.vertex_array(
                prog, [(entry.vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv")],
                entry.ibo, skip_errors=True)
            entry.vaos[id(prog)] = vao
        return vao

    def texture(self, image: NDArray[np.uint8]) -> moderngl.Texture:
        """``image`` (rows top to bottom) as a mipmapped, repeating texture."""
        hit = self._textures.get(id(image))
        if hit is not None and hit[0] is image:
            self._textures[id(image)] = (image, hit[1], self.frame)
            return hit[1]
        if hit is not None:
            hit[1].release()
        h, w, c = image.shape
        # Row 0 is the top of the image; GL's first row is v = 0 (the bottom).
        tex = self.ctx.texture((w, h), c, np.ascontiguousarray(image[::-1]).tobytes())
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = True
        self._textures[id(image)] = (image, tex, self.frame)
        return tex

    def evict(self, unused_for: int) -> None:
        """Release meshes and textures not used in the last ``unused_for`` frames."""
        old = [k for k, e in self._meshes.items() if self.frame - e.used > unused_for]
        for k in old:
            self._meshes.pop(k).release()
        for k, (_, tex, used) in list(self._textures.items()):
            if self.frame - used > unused_for:
                tex.release()
                del self._textures[k]

    def objects(self) -> list[Any]:
        """Every live GL object in the cache."""
        objs: list[Any] = []
        for e in self._meshes.values():
            objs += [e.vbo, e.ibo, *e.vaos.values()]
        return objs + [tex for _, tex, _ in self._textures.values()]

    def release(self) -> None:
        """Release everything (the cache stays usable)."""
        for entry in self._meshes.values():
            entry.release()
        self._meshes.clear()
        for _, tex, _ in self._textures.values():
            tex.release()
        self._textures.clear()
