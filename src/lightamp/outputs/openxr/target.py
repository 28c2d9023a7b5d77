"""Drawing a renderer's eye into textures someone else owns (an OpenXR swapchain's images).

:class:`ExternalImages` wraps GL texture names made by the runtime as moderngl textures
and framebuffers (one per swapchain image; the runtime keeps ownership). :class:`Present`
copies the renderer's displayed image into one of them with a full-screen pass (a blit
cannot decode sRGB), in the encoding the format wants (see :mod:`.formats`), and the
renderer's depth into a depth image for ``XR_KHR_composition_layer_depth``.

An eye target is a :class:`~lightamp.render.target.Target`: for an sRGB swapchain format
the renderer draws each eye straight into the runtime's image; a linear format needs the
display values decoded, so the eye is drawn into an image of ours and copied with
:meth:`Present.color`.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from collections.abc import Callable, Sequence

import moderngl

_VERT = """
#version 330 core
out vec2 v_uv;
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    v_uv = 0.5 * p + 0.5;
    gl_Position = vec4(p, 0.0, 1.0);
}
"""
_COLOR = """
#version 330 core
uniform sampler2D u_src;
uniform bool u_decode;
in vec2 v_uv;
out vec4 f_color;
void main() {
    vec3 c = clamp(texture(u_src, v_uv).rgb, 0.0, 1.0);
    if (u_decode) {
        c = mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
    }
    f_color = vec4(c, 1.0);
}
"""
_DEPTH = """
#version 330 core
uniform sampler2D u_depth;
in vec2 v_uv;
void main() { gl_FragDepth = texture(u_depth, v_uv).r; }
"""


_GL_FRAMEBUFFER, _GL_DEPTH_ATTACHMENT, _GL_TEXTURE_2D = 0x8D40, 0x8D00, 0x0DE1


def _gl_framebuffer_texture_2d() -> Callable[..., None]:
    """``glFramebufferTexture2D`` of the current context (glvnd's libOpenGL dispatches to
    whichever context, EGL or GLX, is current)."""
    for name in (ctypes.util.find_library("OpenGL"), "libOpenGL.so.0", "libGL.so.1"):
        if not name:
            continue
        try:
            fn = ctypes.CDLL(name).glFramebufferTexture2D
        except (OSError, AttributeError):
            continue
        fn.argtypes = [ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.c_uint,
                       ctypes.c_int]
        fn.restype = None
        return fn
    raise RuntimeError("OpenXR depth: no libOpenGL/libGL to attach the depth images with")


class ExternalImages:
    """Framebuffers over GL textures owned by someone else (one per swapchain image).

    Parameters
    ----------
    ctx
        the moderngl context the textures live in.
    names
        the GL texture names.
    size
        ``(width, height)`` pixels.
    depth
        the textures hold depth (a depth format), not colour.
    """

    def __init__(self, ctx: moderngl.Context, names: Sequence[int], size: tuple[int, int], *,
                 depth: bool = False) -> None:
        self.ctx, self.size, self.depth = ctx, (int(size[0]), int(size[1])), depth
        self.textures: list[moderngl.Texture] = []
        self.framebuffers: list[moderngl.Framebuffer] = []
        if depth:
            # moderngl attaches an external texture as colour only: each framebuffer is made
            # with a depth texture of its own, whose attachment is then replaced, in GL, by
            # the runtime's image (the stand-in is released; the framebuffer keeps the
            # runtime's texture).
            attach = _gl_framebuffer_texture_2d()
            for name in names:
                holder = ctx.depth_texture(self.size)
                fbo = ctx.framebuffer(depth_attachment=holder)
                fbo.use()
                attach(_GL_FRAMEBUFFER, _GL_DEPTH_ATTACHMENT, _GL_TEXTURE_2D, int(name), 0)
                holder.release()
                self.framebuffers.append(fbo)
        else:
            self.textures = [ctx.external_texture(int(n), self.size, 4, 0, "f1") for n in names]
            self.framebuffers = [ctx.framebuffer(color_attachments=[t]) for t in self.textures]

    def release(self) -> None:
        for obj in (*self.framebuffers, *self.textures):
            obj.release()
        self.framebuffers, self.textures = [], []


class Present:
    """Full-screen passes from a renderer's framebuffer into an external image."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._color = ctx.program(vertex_shader=_VERT, fragment_shader=_COLOR)
        self._depth = ctx.program(vertex_shader=_VERT, fragment_shader=_DEPTH)
        self._color_vao = ctx.vertex_array(self._color, [])
        self._depth_vao = ctx.vertex_array(self._depth, [])

    def color(self, source: moderngl.Texture, target: moderngl.Framebuffer, *,
              decode_srgb: bool) -> None:
        """Copy ``source`` (display values) into ``target``; ``decode_srgb`` for a linear
        format (see :mod:`.formats`)."""
        ctx = self.ctx
        target.use()
        ctx.viewport = (0, 0, *target.size)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        source.use(0)
        self._color["u_src"].value = 0
        self._color["u_decode"].value = bool(decode_srgb)
        self._color_vao.render(moderngl.TRIANGLES, vertices=3)

    def depth(self, source: moderngl.Texture, target: moderngl.Framebuffer) -> None:
        """Copy the depth texture ``source`` (window depth in [0, 1]) into ``target``."""
        ctx = self.ctx
        target.use()
        ctx.viewport = (0, 0, *target.size)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"                       # always
        target.depth_mask = True
        source.use(0)
        self._depth["u_depth"].value = 0
        self._depth_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.depth_func = "<"

    def release(self) -> None:
        for obj in (self._color_vao, self._depth_vao, self._color, self._depth):
            obj.release()


__all__ = ["ExternalImages", "Present"]
