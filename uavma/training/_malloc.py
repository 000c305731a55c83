"""Keep freed tensor memory in the process (glibc only): fewer page faults per gradient step.

glibc's malloc serves large blocks (a MoE-SAC activation of 8x256x256 floats is 2 MB) with fresh
``mmap`` pages and gives freed memory back to the system, so a training step that allocates and
frees the same few megabytes every time pays for thousands of page faults (measured here: about
1,300 per MoE-SAC update, 5-10 % of its time).  Raising the mmap and trim thresholds makes those
blocks come from, and return to, the heap instead.  The process keeps its peak heap (tens of MB
for these networks).  Nothing else changes; on other C libraries this is a no-op.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import platform

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_done = False


def keep_freed_memory(mmap_threshold: int = 32 << 20, trim_threshold: int = 256 << 20) -> bool:
    """Set glibc's ``M_MMAP_THRESHOLD``/``M_TRIM_THRESHOLD`` once per process; True if applied."""
    global _done
    if _done:
        return True
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        _done = bool(libc.mallopt(_M_MMAP_THRESHOLD, mmap_threshold)) and bool(
            libc.mallopt(_M_TRIM_THRESHOLD, trim_threshold)
        )
    except (OSError, AttributeError):
        return False
    return _done
