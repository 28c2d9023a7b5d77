"""The renderer's performance switches, in one place (each keeps the image the same, or
within ``cull_error``): a newcomer can ignore them; the defaults measure fastest."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .culling import LightCulling, strategy


@dataclass(frozen=True)
class RenderOptions:
    """How the renderer gets to the image, not what the image is.

    Parameters
    ----------
    light_culling
        how positional lights reach pixels (:mod:`lightamp.render.culling`): ``True``
        evaluates them only in the screen tiles where they can matter (per-tile lists
        with the error bound ``cull_error``); ``False`` every light at every pixel, the
        reference path (one tile covers the image: no per-tile work on the CPU);
        ``"measured"`` (the default) lists where they measured faster on llvmpipe (many
        lights × pixels), else every light; or any
        :class:`~lightamp.render.culling.LightCulling`.
    cull_error
        the most that culling may move any pixel's colour, linear, per channel,
        ≥ 0: the lights left out of a tile may add up to twice this, and the tile's
        offset (half their bounds' sum, added to its pixels) centres them. ``None``:
        half an 8-bit level (0.5/255) in LDR, so the image moves by at most one level;
        ``1e-4 · min(1, 1/exposure)`` in HDR. ``0`` leaves out only lights that
        contribute exactly nothing (spots off their cone).
    tile_size
        tile edge in pixels for the light lists (≥ 4).
    depth_prepass
        allow per-tile depth ranges for the lists (with culling, without
        MSAA, perspective only): each tile's depth range, reduced on the GPU from the
        depth buffer (tighter lists). Deferred: the G-buffer's depth, every frame.
        Forward: a depth pre-pass, when the lists average ≥ ``PREPASS_FROM_LIGHTS``
        lights per tile; the lit pass then shades each pixel once (depth test ``<=``,
        no depth writes).
    deferred
        without MSAA, with a perspective projection and when the lists average
        ≥ ``DEFERRED_FROM_LIGHTS`` lights per tile, draw the meshes once into a G-buffer
        (linear eye depth, octahedral normal, material slot of the nearest surface, its
        texture colour where one is textured; the position is rebuilt along the pixel's
        ray) and light every pixel once in a full-screen pass, with the same shader code
        and the same result as drawing them lit; the pre-pass's depth ranges then come
        from the G-buffer's depth at no extra pass. ``False``: forward shading (each
        mesh drawn lit).
    frustum_culling
        draw only the mesh nodes whose bounding boxes may reach the view's
        volume (a box beyond one of its six planes is left out; the image is the same).
        ``False``: draw every mesh node.
    batched_draws
        draw the meshes of the G-buffer, forward and flat passes with one multi-draw per
        pass (:mod:`lightamp.render.batch`, GL 4.3; the same image); ``False``: one draw
        call per mesh.
    """

    light_culling: bool | str | LightCulling = "measured"
    cull_error: float | None = None
    tile_size: int = 16
    depth_prepass: bool = True
    deferred: bool = True
    frustum_culling: bool = True
    batched_draws: bool = True

    def __post_init__(self) -> None:
        strategy(self.light_culling)   # raises, naming light_culling
        c = self.cull_error
        if c is not None and not (isinstance(c, (int, float)) and math.isfinite(c) and c >= 0):
            raise ValueError(f"RenderOptions: cull_error must be finite and ≥ 0, got {c!r}")
        t = self.tile_size
        if not isinstance(t, int) or isinstance(t, bool) or t < 4:
            raise ValueError(f"RenderOptions: tile_size must be an integer ≥ 4, got {t!r}")
        for name in ("depth_prepass", "deferred", "frustum_culling", "batched_draws"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"RenderOptions: {name} must be True or False, got "
                                 f"{getattr(self, name)!r}")
