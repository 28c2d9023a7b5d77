"""A target in a GL texture someone else owns: an OpenXR swapchain image, another engine's
colour buffer. The texture is only wrapped (moderngl's ``external_texture``), drawn into
through a framebuffer of ours, and never deleted by us."""

from __future__ import annotations

from typing import Literal

import moderngl

from ..render.renderer import make_current


class TextureTarget:
    """Draw into the existing 2D texture ``glo`` (its GL name) of ``size`` pixels.

    :meth:`release` frees only our framebuffer and wrapper; the texture stays its owner's.

    Parameters
    ----------
    ctx
        the renderer's moderngl context, the one the texture lives in (or shares).
    glo
        the texture's OpenGL name (e.g. an ``XrSwapchainImageOpenGLKHR.image``, or
        another moderngl object's ``.glo``).
    size
        ``(width, height)`` of its level 0.
    components, dtype
        its format as moderngl says it (``4``, ``"f1"`` for RGBA8).
    samples
        its sample count (0 for a plain texture).
    """

    def __init__(self, ctx: moderngl.Context, glo: int, size: tuple[int, int], *,
                 components: int = 4, dtype: Literal["f1", "f2", "f4"] = "f1",
                 samples: int = 0) -> None:
        if int(glo) != glo or glo <= 0:
            raise ValueError(f"TextureTarget: glo must be a GL texture name > 0, got {glo!r}")
        w, h = (int(v) for v in size)
        if w < 1 or h < 1:
            raise ValueError(f"TextureTarget: size must be ≥ 1×1, got {size!r}")
        self.ctx = ctx
        make_current(ctx)
        self.texture = ctx.external_texture(int(glo), (w, h), components, samples, dtype)
        self._fbo = ctx.framebuffer([self.texture])

    @property
    def framebuffer(self) -> moderngl.Framebuffer:
        return self._fbo

    @property
    def size(self) -> tuple[int, int]:
        return self._fbo.size

    def release(self) -> None:
        """Free our framebuffer and the wrapper (not the texture itself; idempotent)."""
        if isinstance(self.ctx.mglo, moderngl.InvalidObject):    # released with its context
            return
        make_current(self.ctx)
        for obj in (self._fbo, self.texture):
            if not isinstance(obj.mglo, moderngl.InvalidObject):
                obj.release()

    def __enter__(self) -> TextureTarget:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
