"""What a renderer draws into: a :class:`Target` (where the views of a frame end up).

The renderer keeps its own working buffers (linear colour, depth, MSAA, G-buffer) at its
per-view size; a target only receives each view's finished display image: the renderer
writes it into ``target.framebuffer`` at the view's viewport (tone-mapped in HDR mode,
clamped in LDR mode) and touches nothing else there. The target is someone else's: an
offscreen image, a window's, a video's, an OpenXR swapchain image, another engine's
framebuffer (:mod:`lightamp.outputs`).

What a target must give the renderer:

- ``framebuffer``: a moderngl framebuffer **in the renderer's context** with a colour
  attachment at least as large as the viewports drawn into it;
- each view's viewport (``View.viewport``, or the whole framebuffer for ``None``) must be
  exactly the renderer's ``width × height``: pixels are copied one to one, never scaled.

Rows in a framebuffer run bottom to top (GL); a viewport's origin is its lower left.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import moderngl

from ..core.view import View, Viewport


@runtime_checkable
class Target(Protocol):
    """Anything with a ``framebuffer`` the renderer may draw views into."""

    @property
    def framebuffer(self) -> moderngl.Framebuffer:
        """The framebuffer to draw into (the renderer's context)."""
        ...


def view_viewport(view: View, target: Target, size: tuple[int, int], index: int) -> Viewport:
    """Where ``view`` goes in ``target``: its viewport, or the whole framebuffer; checked to
    be ``size`` (the renderer's) and to lie inside the framebuffer. ``index`` names the view
    in errors."""
    fw, fh = target.framebuffer.size
    vp = view.viewport if view.viewport is not None else (0, 0, fw, fh)
    x, y, w, h = vp
    if (w, h) != tuple(size):
        raise ValueError(f"render: view {index}'s viewport {vp} is {w}×{h} pixels; this "
                         f"renderer draws {size[0]}×{size[1]} (views are copied 1:1)")
    if x + w > fw or y + h > fh:
        raise ValueError(f"render: view {index}'s viewport {vp} does not fit the target's "
                         f"framebuffer ({fw}×{fh})")
    return vp
