"""The heap keeps freed memory (render/heap.py): what a frame frees at the top of the
heap is reused by the next frame, not trimmed and faulted back in."""

from __future__ import annotations

import subprocess
import sys
import textwrap

#: In a fresh process: malloc 200 blocks of 64 KiB (llvmpipe's bin blocks), free them,
#: print the heap's size (mallinfo2().arena) before and after the frees, in bytes.
_PROBE = textwrap.dedent("""
    import ctypes, sys
    from lightamp.render.heap import keep_freed_heap
    if sys.argv[1] == "keep":
        assert keep_freed_heap()
    class Info(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]
    libc = ctypes.CDLL(None)
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = [ctypes.c_void_p]
    libc.mallinfo2.restype = Info
    blocks = [libc.malloc(65552) for _ in range(200)]
    full = libc.mallinfo2().arena
    for b in reversed(blocks):
        libc.free(b)
    print(full, libc.mallinfo2().arena)
""")


def _heap_sizes(mode: str) -> tuple[int, int]:
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], capture_output=True,
                         text=True, check=True).stdout.split()
    return int(out[0]), int(out[1])


def test_freed_blocks_stay_in_the_heap() -> None:
    full, after = _heap_sizes("keep")
    assert full >= 200 * 65552
    assert after == full          # nothing handed back to the kernel


def test_without_it_glibc_trims_them() -> None:
    """The probe can tell: glibc's default hands the freed top of the heap back."""
    full, after = _heap_sizes("default")
    assert after < full - 100 * 65552


def test_second_call_is_a_no_op() -> None:
    from lightamp.render.heap import keep_freed_heap

    assert keep_freed_heap() is True     # this machine runs glibc
    assert keep_freed_heap() is True
