"""Zero-filled heap blocks while videos are encoded, so an mp4's bytes depend on its frames alone.

libx264's AVX-512 code reads row padding in the copy of each frame that libavcodec makes, and that
padding is never written. Without this module, the bytes of a video depended on what the process
had freed before it was encoded. Measured on 12 random heap states, 48-pixel-high videos: a 64 px
wide one took 3 distinct byte strings, a 192 px wide one 7; a 96 px chess board written through
LeRobot's encoder took 2 in 11. The output was one byte string with x264's AVX-512 turned off, or
with this module (tests/test_procedural_corpus.py, tests/test_heap_zeroing.py). glibc's M_PERTURB
fills each block that malloc hands out with the complement of the byte it is given, so 255 gives
zeros, as fresh pages from the kernel are: outputs equal a fresh process's. The fill costs time
(a small CPU training loop ran 1.3-1.7x slower), so it is on only while videos are written.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache

M_PERTURB = -6  # glibc's mallopt parameter
ZERO = 255  # handed-out blocks are filled with ~255 = 0
_lock = threading.Lock()
_depth = 0


@cache
def _glibc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    libc = ctypes.CDLL(name)
    return libc if hasattr(libc, "mallopt") and hasattr(libc, "gnu_get_libc_version") else None


def available() -> bool:
    """Whether this process's allocator can zero what it hands out (glibc)."""
    return _glibc() is not None


@contextmanager
def zeroed_allocations() -> Iterator[None]:
    """While the block runs, each heap block malloc hands out in this process (in any of its threads)
    is zero-filled; a process that encodes enters the block itself. Nests; a no-op where the C
    library is not glibc."""
    global _depth
    libc = _glibc()
    if libc is None:
        yield
        return
    with _lock:
        _depth += 1
        if _depth == 1:
            libc.mallopt(M_PERTURB, ZERO)
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                libc.mallopt(M_PERTURB, 0)
