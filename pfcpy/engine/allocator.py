"""How the process's C allocator treats the engine's large arrays.

glibc serves a block over M_MMAP_THRESHOLD (128 KiB by default) with mmap and returns it
to the system when freed, but it raises that threshold to the size of every such block
freed (up to 32 MiB). After the first neighbour-list rebuild, lists of a few MiB then
come from the heap, whose freed middle is never returned: the resident size creeps up by
about a fifth at 100,000 balls. Fixing the threshold keeps every large array mmapped.
"""
from __future__ import annotations

import ctypes
import ctypes.util

M_MMAP_THRESHOLD = -3          # mallopt parameter number (glibc malloc.h)
LARGE = 128 * 1024             # bytes: glibc's own default, made permanent


def keep_large_arrays_mapped() -> bool:
    """Fix glibc's mmap threshold; False where the C library is not glibc (nothing done)."""
    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        return bool(libc.mallopt(M_MMAP_THRESHOLD, LARGE))
    except (OSError, AttributeError):
        return False
