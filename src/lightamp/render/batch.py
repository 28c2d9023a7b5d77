"""Batched draws: every mesh of a frame drawn by one GL call per pass.

The meshes share one vertex format (position, normal, uv: :mod:`.gpu_cache`), so they go
into one vertex and one index buffer; a pass then writes, per eye, one buffer of per-draw
data (model-view matrix, normal matrix, material slot, read by the vertex shader as
instanced attributes: each draw command's ``baseInstance`` is its row) and one buffer of
draw commands, and draws them all with ``glMultiDrawElementsIndirect`` (GL 4.3;
llvmpipe has 4.5). The per-mesh Python of a pass (uniform writes, vertex-array lookups,
one call each) becomes a few numpy steps. The shaders compute the same values from the
same float32 inputs, so the image is the same as drawing mesh by mesh; the draw order
(the scene's) is kept, which decides ties at equal depth.
"""

from __future__ import annotations

from typing import Any, Protocol

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..scene.geometry import Mesh

#: Floats of per-draw data: model-view (mat4, column-major), normal matrix (mat3), slot.
DRAW_FLOATS = 26
_DRAW_FORMAT = "16f 9f 1f/i"
_DRAW_NAMES = ("in_model_view", "in_normal_matrix", "in_material")
#: GL version with glMultiDrawElementsIndirect (and ``baseInstance`` honoured in it).
GL_NEEDED = 430


class DrawMatrices(Protocol):
    """One view's matrices of the mesh nodes it draws (``index``: those nodes among the
    frame's; the renderer computes them for every view of a frame at once)."""

    index: NDArray[np.intp]

    @property
    def model_views(self) -> NDArray[np.float64]:
        """``(K, 4, 4)`` model-view matrices."""
        ...

    @property
    def normal_matrices(self) -> NDArray[np.float64]:
        """``(K, 3, 3)`` normal matrices."""
        ...

    def per_draw(self, slots: NDArray[np.float64] | None) -> NDArray[np.float32]:
        """``(K, DRAW_FLOATS)`` per-draw rows, with every node's material ``slots``
        (``(M,)``, or ``None``: 0)."""
        ...


class MeshBatch:
    """One vertex buffer and one index buffer holding every mesh drawn (rebuilt when a
    frame brings a mesh it does not hold), their per-draw data and draw commands. Its GL objects are
    its own (:meth:`objects`, :meth:`release`)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._owned: list[Any] = []
        self.available = ctx.version_code >= GL_NEEDED
        self._meshes: list[Mesh] = []
        self._index: dict[int, int] = {}
        self._first = self._count = self._base = np.zeros(0, np.uint32)
        self._vbo: moderngl.Buffer | None = None
        self._ibo: moderngl.Buffer | None = None
        self._draws: moderngl.Buffer | None = None
        self._commands: moderngl.Buffer | None = None
        self._vaos: dict[int, moderngl.VertexArray] = {}   # by id(program)
        self._commands_for: bytes | None = None   # the rows whose commands are written
        #: Batches built (a new mesh set), for tests.
        self.builds = 0

    def entries(self, meshes: list[Mesh]) -> NDArray[np.intp] | None:
        """Each mesh's row in the batch (building it if one is new); ``None`` if the
        batch is not available on this GL."""
        if not self.available:
            return None
        index = self._index
        try:
            rows = [index[id(m)] for m in meshes]
            if all(self._meshes[r] is m for r, m in zip(rows, meshes, strict=True)):
                return np.asarray(rows, np.intp)
        except KeyError:
            pass
        self._build(meshes)
        return np.asarray([self._index[id(m)] for m in meshes], np.intp)

    def _build(self, meshes: list[Mesh]) -> None:
        unique = list({id(m): m for m in meshes}.values())
        datas, indices, first, count, base = [], [], [], [], []
        vertices = n_indices = 0
        for m in unique:
            uvs = m.uvs if m.uvs is not None else np.zeros((m.vertex_count, 2))
            datas.append(np.hstack([m.positions, m.normals, uvs]).astype("f4"))
            indices.append(m.indices.astype("u4").ravel())
            first.append(n_indices)
            count.append(indices[-1].size)
            base.append(vertices)
            n_indices += indices[-1].size
            vertices += m.vertex_count
        self.release()
        self._vbo = self._own(self.ctx.buffer(np.concatenate(datas).tobytes()))
        self._ibo = self._own(self.ctx.buffer(np.concatenate(indices).tobytes()))
        self._meshes = unique
        self._index = {id(m): k for k, m in enumerate(unique)}
        self._first, self._count, self._base = (np.asarray(x, np.uint32)
                                                for x in (first, count, base))
        self.builds += 1

    def _own(self, obj: Any) -> Any:
        self._owned.append(obj)
        return obj

    def draw(self, prog: moderngl.Program, rows: NDArray[np.intp],
             model_views: NDArray[np.float64] | None = None,
             normal_matrices: NDArray[np.float64] | None = None,
             slots: NDArray[np.float64] | None = None, *,
             per_draw: NDArray[np.float32] | None = None) -> int:
        """Draw the batch's ``rows`` (in this order) with ``prog`` (compiled with
        ``BATCHED``), one command per row: ``model_views`` ``(N, 4, 4)``, and where the
        program reads them ``normal_matrices`` ``(N, 3, 3)`` and material ``slots``
        ``(N,)``; or their ``per_draw`` rows ``(N, DRAW_FLOATS)`` float32, made already.
        Returns the number of GL draw calls (1, or 0 for no rows)."""
        n = len(rows)
        if n == 0:
            return 0
        if per_draw is None:
            assert model_views is not None
            per_draw = np.zeros((n, DRAW_FLOATS), np.float32)
            per_draw[:, :16] = np.asarray(model_views, np.float32).transpose(
                0, 2, 1).reshape(n, 16)
            if normal_matrices is not None:
                per_draw[:, 16:25] = np.asarray(normal_matrices, np.float32).transpose(
                    0, 2, 1).reshape(n, 9)
            if slots is not None:
                per_draw[:, 25] = slots
        data = per_draw.tobytes()
        self._draws = self._fit(self._draws, len(data))
        self._draws.write(data)
        key = rows.tobytes()
        if key != self._commands_for:     # (the same rows: the buffer holds their commands)
            commands = np.empty((n, 5), np.uint32)
            commands[:, 0] = self._count[rows]
            commands[:, 1] = 1
            commands[:, 2] = self._first[rows]
            commands[:, 3] = self._base[rows]
            commands[:, 4] = np.arange(n, dtype=np.uint32)
            self._commands = self._fit(self._commands, commands.nbytes)
            self._commands.write(commands.tobytes())
            self._commands_for = key
        vao = self._vaos.get(id(prog))
        if vao is None:
            vao = self._own(self.ctx.vertex_array(
                prog, [(self._vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv"),
                       (self._draws, _DRAW_FORMAT, *_DRAW_NAMES)],
                self._ibo, skip_errors=True))
            self._vaos[id(prog)] = vao
        vao.render_indirect(self._commands, moderngl.TRIANGLES, count=n)
        return 1

    def _fit(self, buffer: moderngl.Buffer | None, size: int) -> moderngl.Buffer:
        """``buffer`` if it holds ``size`` bytes, else a larger one (the vertex arrays
        that read the old one are dropped)."""
        old = 0 if buffer is None else buffer.size
        if old >= size:
            return buffer   # type: ignore[return-value]
        if buffer is not None:
            self._drop(buffer)
            for vao in self._vaos.values():
                self._drop(vao)
            self._vaos.clear()
        return self._own(self.ctx.buffer(reserve=max(size, 2 * old, 4096), dynamic=True))

    def _drop(self, obj: Any) -> None:
        obj.release()
        self._owned.remove(obj)

    def objects(self) -> list[Any]:
        """Every live GL object of the batch."""
        return list(self._owned)

    def release(self) -> None:
        """Release every GL object (the batch is rebuilt on next use)."""
        for obj in self._owned:
            obj.release()
        self._owned = []
        self._vbo = self._ibo = self._draws = self._commands = None
        self._commands_for = None
        self._vaos.clear()
        self._meshes, self._index = [], {}
