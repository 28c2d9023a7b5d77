"""Batched draws: every mesh of a frame drawn by one GL call per pass.

The meshes share one vertex format (position, normal, uv: :mod:`.gpu_cache`), so they go
into one vertex and one index buffer; a frame writes one buffer of per-draw data (every
view's model-view matrix, normal matrix and material slot of every mesh node, read by the
vertex shader as instanced attributes: each draw command's ``baseInstance`` is its row),
a pass draws from it with a buffer of draw commands (kept per set of meshes drawn) and
``glMultiDrawElementsIndirect`` (GL 4.3;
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
#: Draw-command buffers kept (a stereo frame's passes need one or two per eye).
_COMMANDS_KEPT = 8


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

    def per_draw(self, slots: NDArray[np.float64] | None
                 ) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
        """The frame's per-draw table ``(R, DRAW_FLOATS)`` (every view's rows of every
        node, with every node's material ``slots`` ``(M,)``, or ``None``: 0) and the rows
        of this view's drawn nodes in it ``(K,)``."""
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
        self._table: NDArray[np.float32] | None = None   # what the per-draw buffer holds
        #: Draw-command buffers by their rows' and instances' bytes.
        self._commands: dict[bytes, moderngl.Buffer] = {}
        self._vaos: dict[int, moderngl.VertexArray] = {}   # by id(program)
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
             table: NDArray[np.float32], instances: NDArray[np.intp]) -> int:
        """Draw the batch's ``rows`` (in this order) with ``prog`` (compiled with
        ``BATCHED``), one command per row, command ``i`` reading its per-draw values
        (model-view and normal matrix column-major, material slot) from row
        ``instances[i]`` of ``table`` ``(R, DRAW_FLOATS)`` float32: a frame's rows of every
        view, written once for all its passes and eyes. The table is written when it is
        not the one written last, so a table drawn from must not change (the renderer
        makes each frame's anew); the commands are kept for the ``(rows, instances)``
        drawn last. Returns the number of GL draw calls (1, or 0 for no rows)."""
        n = len(rows)
        if n == 0:
            return 0
        if table is not self._table:
            data = table.tobytes()
            self._draws = self._fit(self._draws, len(data))
            self._draws.write(data)
            self._table = table
        key = rows.tobytes() + instances.tobytes()
        commands = self._commands.get(key)
        if commands is None:       # (else the buffer holds these rows' commands)
            words = np.empty((n, 5), np.uint32)
            words[:, 0] = self._count[rows]
            words[:, 1] = 1
            words[:, 2] = self._first[rows]
            words[:, 3] = self._base[rows]
            words[:, 4] = instances
            if len(self._commands) >= _COMMANDS_KEPT:
                for buffer in self._commands.values():
                    self._drop(buffer)
                self._commands.clear()
            commands = self._commands[key] = self._own(self.ctx.buffer(words.tobytes()))
        vao = self._vaos.get(id(prog))
        if vao is None:
            vao = self._own(self.ctx.vertex_array(
                prog, [(self._vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv"),
                       (self._draws, _DRAW_FORMAT, *_DRAW_NAMES)],
                self._ibo, skip_errors=True))
            self._vaos[id(prog)] = vao
        vao.render_indirect(commands, moderngl.TRIANGLES, count=n)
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
        self._vbo = self._ibo = self._draws = self._table = None
        self._commands.clear()
        self._vaos.clear()
        self._meshes, self._index = [], {}
