"""Keep the process's freed heap memory for reuse instead of handing it back every frame.

Mesa's llvmpipe bins each draw into 64 KiB blocks that it mallocs and frees on the calling
thread every frame. Once a process has freed large numpy arrays (the tile lists of a
many-light frame), glibc's heap layout puts those blocks at the top of the heap, so each
free trims the heap (``brk``) and the next frame faults the same pages back in, zeroed by
the kernel: thousands of page faults a frame and 30–50 % more CPU per frame for the rest
of the process, flat frames included (docs/render.md, "Later frames after deferred
ones"). Raising glibc's trim threshold (and fixing its mmap threshold, which the first
disables from adapting) keeps that memory mapped: the heap stays at its high-water mark.
"""

from __future__ import annotations

import ctypes
import ctypes.util

#: glibc ``mallopt`` parameters (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: The heap is trimmed only when more than this is free at its top (bytes).
TRIM_THRESHOLD = 256 << 20
#: Allocations from this size on get their own mapping (glibc's largest: 32 MiB).
MMAP_THRESHOLD = 32 << 20

_applied: bool | None = None


def keep_freed_heap() -> bool:
    """Set glibc's malloc thresholds once per process (later calls do nothing); returns
    whether they are set (``False`` without glibc, e.g. musl, macOS, Windows)."""
    global _applied
    if _applied is None:
        _applied = False
        name = ctypes.util.find_library("c")
        try:
            mallopt = ctypes.CDLL(name).mallopt if name else None
        except (OSError, AttributeError):
            mallopt = None
        if mallopt is not None:
            mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
            _applied = bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
                            and mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD))
    return _applied
