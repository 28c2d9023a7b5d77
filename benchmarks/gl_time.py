"""Time spent inside moderngl's GL calls, so that a benchmark can tell the Python (and
numpy) of a frame from the driver's work.

:func:`gl_timer` wraps every public method and property setter of moderngl's object
classes (context state, buffers, vertex arrays, framebuffers, textures, uniforms,
programs' members, compute shaders) with a timer; the accumulated seconds and the call
count are in the yielded :class:`GlTime`. Nested calls are counted once. The wrappers
themselves cost ≈ 0.3–0.5 µs a call, which lands on the Python side (the figure is an
upper bound of the Python time); :attr:`GlTime.calls` says how many there were.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import moderngl

_CLASSES = ("Context", "Buffer", "VertexArray", "Framebuffer", "Texture", "TextureArray",
            "Texture3D", "TextureCube", "Renderbuffer", "Uniform", "UniformBlock",
            "ComputeShader", "Program", "Query", "Sampler", "Scope")
#: Pure-Python members (no GL call): not timed.
_SKIP = {"release", "detect_framebuffer", "extra", "mglo", "glo", "ctx", "get", "bind",
         "assign", "gc_mode", "gc"}


@dataclass
class GlTime:
    """Seconds inside GL calls and their count, since the last :meth:`reset`."""

    seconds: float = 0.0
    calls: int = 0
    depth: int = 0

    def reset(self) -> None:
        self.seconds, self.calls = 0.0, 0


def _timed(f: Callable[..., Any], acc: GlTime) -> Callable[..., Any]:
    clock = time.perf_counter

    def g(*args: Any, **kwargs: Any) -> Any:
        if acc.depth:
            return f(*args, **kwargs)
        acc.depth = 1
        t0 = clock()
        try:
            return f(*args, **kwargs)
        finally:
            acc.seconds += clock() - t0
            acc.calls += 1
            acc.depth = 0
    return g


@contextmanager
def gl_timer() -> Iterator[GlTime]:
    """Within the block every moderngl GL call is timed into the yielded
    :class:`GlTime`; the classes are restored on exit."""
    acc = GlTime()
    undo: list[tuple[type, str, Any]] = []
    for cls_name in _CLASSES:
        cls = getattr(moderngl, cls_name, None)
        if cls is None:
            continue
        for name, attr in list(vars(cls).items()):
            if name in _SKIP or (name.startswith("_") and name not in
                                 ("__enter__", "__exit__")):
                continue
            if isinstance(attr, property):
                if attr.fset is None:
                    continue
                new: Any = property(attr.fget, _timed(attr.fset, acc), attr.fdel)
            elif callable(attr):
                new = _timed(attr, acc)
            else:
                continue
            undo.append((cls, name, attr))
            setattr(cls, name, new)
    try:
        yield acc
    finally:
        for cls, name, attr in reversed(undo):
            setattr(cls, name, attr)
