"""The process's memory policy while it renders: freed frame buffers are reused, not unmapped.

A drawing allocates and frees tens of megabytes of large arrays (the canvas, the
warped parts, the EXR's chunk buffers, the encoders' output). glibc serves a large
block with its own ``mmap`` and unmaps it when freed (its threshold starts at 128
KiB and only adapts to sizes already freed), so the next drawing's arrays arrive as
fresh pages that the kernel must zero on first touch. On this project's machine
that page-fault work was about a quarter of a render's time (system time 0.7 of
2.9 CPU s for the sample shot; a 1080p PNG encode 16 ms instead of 5). Raising the
thresholds keeps freed blocks in the heap, where the next drawing reuses them: the
peak memory is the same (the same arrays are alive at once), only the unmapping and
zeroing go. Nothing rendered depends on it. Other C libraries than glibc are left
as they are.
"""

from __future__ import annotations

import ctypes
import sys

#: mallopt parameters (glibc's malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: Blocks up to this size come from the heap (glibc's largest allowed value on 64-bit).
MMAP_THRESHOLD = 32 * 1024 * 1024
#: Free heap memory kept before glibc gives the top of the heap back to the kernel.
TRIM_THRESHOLD = 512 * 1024 * 1024

_done: list[bool] = []


def keep_freed_memory() -> bool:
    """Have glibc reuse freed large blocks in this process (and the processes it forks);
    True when set (once per process), False where the C library is not glibc."""
    if _done:
        return _done[0]
    ok = False
    if sys.platform.startswith("linux"):
        try:
            mallopt = ctypes.CDLL(None).mallopt
        except (OSError, AttributeError):  # not glibc (e.g. musl has no mallopt)
            mallopt = None
        if mallopt is not None:
            ok = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and \
                bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    _done.append(ok)
    return ok
