"""How the positional lights are assigned to the pixels that evaluate them: pluggable.

A strategy answers one question per frame (both eyes of a stereo frame get the same
answer): build per-tile light lists with an error bound (:mod:`..tiling`: every pixel
within ``cull_error`` of evaluating every light), or let every pixel evaluate every light
(one tile covers the image, no per-tile work on the CPU). Anything with
``per_tile_lists(positional, width, height) -> bool`` is a strategy; pass it as
``RenderOptions(light_culling=…)``. Where it lists, the lists are built on the CPU unless
it also has ``lists_on_gpu(positional, width, height) -> bool`` answering ``True``: then
a compute shader builds them (:mod:`..gpu_lists`, OpenGL 4.3; same bound and budget,
nothing per light per tile on the CPU). A newcomer can ignore all this: the default,
:class:`Measured`, picks whichever measured faster.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@runtime_checkable
class LightCulling(Protocol):
    """Chooses, per frame, between per-tile light lists and every light at every pixel."""

    def per_tile_lists(self, positional: int, width: int, height: int) -> bool:
        """Whether this frame builds per-tile lists: ``positional`` enabled positional
        lights, ``width × height`` pixels per eye."""
        ...


@dataclass(frozen=True)
class EveryLight:
    """Every light at every pixel: the reference path (exact; no per-tile work)."""

    def per_tile_lists(self, positional: int, width: int, height: int) -> bool:
        return False


@dataclass(frozen=True)
class TileLists:
    """Per-tile lists with an error bound, always (built on the CPU with numpy)."""

    def per_tile_lists(self, positional: int, width: int, height: int) -> bool:
        return True


@dataclass(frozen=True)
class GpuLists:
    """Per-tile lists with the same error bound, built on the GPU by a compute shader
    (:mod:`lightamp.render.gpu_lists`; needs OpenGL 4.3): the CPU does nothing per light
    per tile."""

    def per_tile_lists(self, positional: int, width: int, height: int) -> bool:
        return True

    def lists_on_gpu(self, positional: int, width: int, height: int) -> bool:
        return True


def lists_on_gpu(culling: LightCulling, positional: int, width: int, height: int) -> bool:
    """Whether ``culling`` has its lists built on the GPU this frame (strategies without
    ``lists_on_gpu`` build them on the CPU)."""
    ask = getattr(culling, "lists_on_gpu", None)
    return bool(ask(positional, width, height)) if ask is not None else False


#: Light-pixels per eye (positional lights × pixels) from which per-tile lists paid on
#: llvmpipe (benchmarks/bench_render.py, default / every light, interleaved): the park at
#: 640×480 with 1 positional light 1.08–1.17× slower with lists, the helicopter scene (3)
#: 0.93–1.05×, the park with 7 0.75–0.80× faster and 63 0.26–0.29×; at 64×64 per eye
#: (63 lights, 0.26 M light-pixels) lists cost 1.3–1.5× the CPU of every light.
LIST_FROM_LIGHT_PIXELS = 1.5e6


#: Positional lights up to which the lists, where they pay, are built on the GPU; above,
#: on the CPU. Measured on llvmpipe, the park at 2×640×480 interleaved (benchmarks/
#: bench_render.py "light culling strategies"; frame time / every light's): 7 positional
#: lights GPU lists 0.65×, CPU lists 0.74×; 63: GPU 0.27×, CPU 0.26×, and GPU / CPU
#: wall 0.93× at 15, 0.95× at 31, 1.05× at 63 (30 frames each): llvmpipe shades the
#: GPU's lists on the cores its compute shader also needs. At 2×64×64 GPU lists cost
#: the Python of every light, CPU lists twice that.
GPU_LISTS_UP_TO = 32


@dataclass(frozen=True)
class Measured:
    """Per-tile lists where the pixels' light evaluations they can save outweigh their
    CPU cost: from ``light_pixels`` positional lights × pixels per eye (default
    :data:`LIST_FROM_LIGHT_PIXELS`, measured on llvmpipe), else every light; built on
    the GPU up to ``gpu_up_to`` positional lights (:data:`GPU_LISTS_UP_TO`), where the
    context runs compute shaders, else on the CPU."""

    light_pixels: float = LIST_FROM_LIGHT_PIXELS
    gpu_up_to: int = GPU_LISTS_UP_TO

    def per_tile_lists(self, positional: int, width: int, height: int) -> bool:
        return positional > 0 and positional * width * height >= self.light_pixels

    def lists_on_gpu(self, positional: int, width: int, height: int) -> bool:
        return self.per_tile_lists(positional, width, height) and positional <= self.gpu_up_to


def strategy(light_culling: bool | str | LightCulling) -> LightCulling:
    """The strategy a ``RenderOptions(light_culling=…)`` value names: ``True`` per-tile lists,
    ``False`` every light, ``"gpu"`` lists built on the GPU (:class:`GpuLists`),
    ``"measured"`` (the default) :class:`Measured`, or a strategy object itself."""
    if light_culling is True:
        return TileLists()
    if light_culling is False:
        return EveryLight()
    if light_culling == "measured":
        return Measured()
    if light_culling == "gpu":
        return GpuLists()
    if isinstance(light_culling, LightCulling) and not isinstance(light_culling, str):
        return light_culling
    raise ValueError(f"RenderOptions: light_culling must be True, False, 'measured', 'gpu' or "
                     f"an object with per_tile_lists(positional, width, height), got "
                     f"{light_culling!r}")


__all__ = ["GPU_LISTS_UP_TO", "LIST_FROM_LIGHT_PIXELS", "EveryLight", "GpuLists",
           "LightCulling", "Measured", "TileLists", "lists_on_gpu", "strategy"]
