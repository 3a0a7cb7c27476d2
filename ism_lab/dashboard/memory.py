"""Give memory back after dropping something big (a batch of worlds, rollout buffers).

A long dashboard session rebuilds its worlds on every team-size or layout change. The
old worlds sit in reference cycles (pymunk bodies and their space) that Python's cyclic
collector reaches only after many more allocations, and the freed numpy and torch
buffers stay in glibc's heap: measured, a trainer grew 110 MB over 40 rebuilds without
this. The trainer also releases at every checkpoint (every ~25 s at the default
settings), so that its resident size follows what it uses rather than the high-water
mark of a window of updates. (The slow creep between rebuilds that a 30-minute soak
showed was a real leak, not the heap: see `ism_lab/world/physics.py`.)
`ism-lab soak` reports the server's and the trainers' memory.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
from typing import Literal

_libc: ctypes.CDLL | Literal[False] | None = None  # False: no glibc here


def release_memory() -> None:
    """Collect cycles now and return free heap pages to the OS (glibc's malloc_trim;
    a no-op elsewhere). Costs a fraction of a second: call it on rare events only."""
    global _libc
    gc.collect()
    if _libc is None:
        try:
            _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            _libc.malloc_trim.argtypes = [ctypes.c_size_t]
        except (OSError, AttributeError):  # not glibc (macOS, musl): nothing to trim
            _libc = False
    if _libc:
        _libc.malloc_trim(0)
