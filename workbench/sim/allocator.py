"""The C allocator's thresholds for the runner's large, short-lived arrays.

A run allocates and frees arrays of 0.1–30 MB chunk after chunk and run after run: the chunk's
exogenous rows, its record, the noise rows' copies, the KPIs' concatenations. glibc's ``malloc``
serves every block above its mmap threshold (128 KiB at start; it rises only once a block that
large has been freed) from a fresh ``mmap``, whose pages the kernel faults in zeroed on first
touch — about 0.25 µs per 4 KiB page, 1–5 ms per 60 s run, depending on what happened to be freed
before. A fixed threshold of :data:`MMAP_THRESHOLD` keeps those blocks on the heap, where freed
memory is reused without faulting; :data:`TRIM_THRESHOLD` bounds what the heap keeps unreturned.

:func:`tune` sets both once per process (``mallopt``), on glibc only; elsewhere it does nothing.
Measured on ``ship_tracking`` (docs/benchmarks.md): the KPIs of a 60 s run 8.7 → 4.6 ms, the
exogenous rows 9.1 → 8.5 ms, with the chunk buffers reused.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

MMAP_THRESHOLD = 64 * 2**20
"""Blocks below this many bytes come from the heap [B]."""
TRIM_THRESHOLD = 256 * 2**20
"""Free memory at the heap's top beyond this is returned to the system [B]."""
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h

_done = False


def tune() -> bool:
    """Set the thresholds (once); returns whether glibc took them."""
    global _done
    if _done:
        return True
    _done = True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
