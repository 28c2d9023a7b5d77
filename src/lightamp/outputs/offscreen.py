"""An offscreen target: an image in GPU memory, read back as a numpy array."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..core.view import View, side_by_side
from ..render.lightpack import FrameLights
from ..render.renderer import Renderer, make_current
from ..scene.nodes import Scene

Dtype = Literal["f1", "f4"]


class OffscreenTarget:
    """A colour texture and its framebuffer in ``ctx``, ``width × height`` pixels, for a
    renderer to draw views into; :meth:`read` gives the image.

    Parameters
    ----------
    ctx
        the renderer's moderngl context.
    width, height
        pixels (a stereo pair side by side: twice a view's width).
    dtype
        ``"f1"`` 8 bits per channel (what a display gets; :meth:`read` gives uint8)
        or ``"f4"`` float (an HDR renderer's display values unquantised; float32).
    """

    def __init__(self, ctx: moderngl.Context, width: int, height: int, *,
                 dtype: Dtype = "f1") -> None:
        if int(width) != width or int(height) != height or width < 1 or height < 1:
            raise ValueError(f"OffscreenTarget: width and height must be integers ≥ 1, got "
                             f"{width}×{height}")
        if dtype not in ("f1", "f4"):
            raise ValueError(f"OffscreenTarget: dtype must be 'f1' or 'f4', got {dtype!r}")
        self.dtype: Dtype = dtype
        self.ctx = ctx
        make_current(ctx)
        self.texture = ctx.texture((int(width), int(height)), 4, dtype=dtype)
        self._fbo = ctx.framebuffer([self.texture])

    @classmethod
    def for_renderer(cls, renderer: Renderer, views: int = 1) -> OffscreenTarget:
        """A target holding ``views`` of ``renderer``'s views side by side, 8-bit in LDR
        mode and float in HDR mode (its display values as they are)."""
        return cls(renderer.ctx, views * renderer.width, renderer.height,
                   dtype="f1" if renderer.mode == "ldr" else "f4")

    @property
    def framebuffer(self) -> moderngl.Framebuffer:
        return self._fbo

    @property
    def size(self) -> tuple[int, int]:
        return self._fbo.size

    def clear(self, color: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Fill the whole image with ``color`` (parts no view covers keep what was there)."""
        make_current(self.ctx)
        self._fbo.clear(*color, 1.0)

    def read(self, viewport: tuple[int, int, int, int] | None = None) -> NDArray[Any]:
        """The image (or ``viewport`` of it), ``(H, W, 3)``, row 0 at the top: uint8 for
        ``"f1"``, float32 for ``"f4"``. Waits for the GPU."""
        make_current(self.ctx)
        w, h = self.size
        x, y, vw, vh = (0, 0, w, h) if viewport is None else viewport
        data = self._fbo.read(viewport=(x, y, vw, vh), components=3, dtype=self.dtype,
                              alignment=1)
        img = np.frombuffer(data, np.uint8 if self.dtype == "f1" else np.float32)
        return np.ascontiguousarray(img.reshape(vh, vw, 3)[::-1])

    def release(self) -> None:
        """Free the framebuffer and texture (idempotent)."""
        if isinstance(self.ctx.mglo, moderngl.InvalidObject):    # released with its context
            return
        make_current(self.ctx)
        for obj in (self._fbo, self.texture):
            if not isinstance(obj.mglo, moderngl.InvalidObject):
                obj.release()

    def __enter__(self) -> OffscreenTarget:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def render_image(renderer: Renderer, scene: Scene, views: View | Sequence[View], *,
                 lights: FrameLights | None = None) -> NDArray[Any]:
    """Render ``views`` side by side into a fresh offscreen target and read it back:
    ``(H, n·W, 3)``, uint8 (LDR) or float32 display values (HDR). For stills and tests;
    a loop keeps one :class:`OffscreenTarget` instead."""
    views = (views,) if isinstance(views, View) else tuple(views)
    with OffscreenTarget.for_renderer(renderer, len(views)) as target:
        laid_out = (side_by_side(views, renderer.width, renderer.height) if len(views) > 1
                    else tuple(v.with_viewport(None) for v in views))
        renderer.render(scene, laid_out, target, lights=lights)
        return target.read()
