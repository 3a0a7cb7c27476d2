"""How a training process gets its memory: freed blocks are kept for the next minibatch
instead of going back to the operating system.

Torch's CPU allocator takes every tensor from the C library's malloc and frees it as soon
as the tensor dies. glibc hands blocks above its mmap threshold (128 KiB, rising with
what was freed) to the kernel on free and trims the heap's top once 2x that much is
free, so each minibatch's activations and gradients (0.1 to 3 MB each) came back as
fresh pages: about 4 page faults per agent step, the kernel zeroing each page, 5 to 8 %
of a cnn step's CPU time (`ism-lab bench profile --cpu-time` books it; docs/ppo.md,
issue 27). With a fixed mmap threshold of 32 MiB (glibc's largest) and a trim threshold
of 1 GiB, those blocks are reused from the heap. Nothing is computed differently (the
same kernels on the same numbers; torch aligns every tensor to 64 bytes either way); a
process keeps the memory it peaked at until it ends.

Only glibc has these knobs (`mallopt`); elsewhere (macOS, musl) nothing changes.
"""

from __future__ import annotations

import ctypes
import sys

# mallopt parameters (glibc's malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 << 20  # glibc refuses more (HEAP_MAX_SIZE / 2 on 64-bit)
TRIM_THRESHOLD = 1 << 30

_done: bool | None = None


def keep_freed_memory() -> bool:
    """Set this process's malloc to keep freed blocks (once; later calls do nothing).
    Returns whether it could (glibc on Linux)."""
    global _done
    if _done is None:
        _done = _mallopt()
    return _done


def _mallopt() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the C library this process already runs on
    except (OSError, AttributeError):  # no mallopt: not glibc
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # the mmap threshold first: setting either one ends glibc's own adjusting of both
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
