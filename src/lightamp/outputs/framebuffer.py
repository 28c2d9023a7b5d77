"""What the targets made of one colour texture share: the texture, a framebuffer of ours on
it in the renderer's context, its size, and releasing both."""

from __future__ import annotations

from typing import Self

import moderngl

from ..render.renderer import make_current


class TextureFramebuffer:
    """``texture`` (in ``ctx``) and a framebuffer on it: a target's ``framebuffer``.

    :meth:`release` frees the framebuffer and ``texture``'s moderngl object (for a texture
    wrapped with ``external_texture``, only the wrapper: the texture stays its owner's).
    """

    def __init__(self, ctx: moderngl.Context, texture: moderngl.Texture) -> None:
        self.ctx = ctx
        self.texture = texture
        self._fbo = ctx.framebuffer([texture])

    @property
    def framebuffer(self) -> moderngl.Framebuffer:
        return self._fbo

    @property
    def size(self) -> tuple[int, int]:
        return self._fbo.size

    def release(self) -> None:
        """Free the framebuffer and the texture object (idempotent; nothing to do once the
        context itself is gone)."""
        if isinstance(self.ctx.mglo, moderngl.InvalidObject):    # released with its context
            return
        make_current(self.ctx)
        for obj in (self._fbo, self.texture):
            if not isinstance(obj.mglo, moderngl.InvalidObject):
                obj.release()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
