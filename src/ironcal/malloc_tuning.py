"""glibc's malloc tuned for a command that works through a large recording: memory reused, not faulted in again.

numpy's temporaries for a large recording (blocks of 0.2–2 MB while reading and writing, N×3 arrays of the
computation) are freed and allocated again many times over. glibc serves an allocation above its mmap
threshold (128 kB at first, raised to the largest mapping freed so far) with a fresh mapping, and gives
the top of its heap back to the system beyond its trim threshold; either way the next temporary is
faulted in page by page again. For ``ironcal apply`` of 10⁶ rows that was 60 000 minor faults and 0.1 s
of CPU, for ``ironcal heading`` 75 000 and 0.25 s; with both thresholds raised (:func:`tune`) 13 000 and
20 000, and the same peak memory (the memory is reused, not added to).

Only for the command line (:func:`ironcal.commands.options.read_input`, for an input of at least
:data:`LARGE_BYTES`): a library never changes its process's allocator. Only where ``mallopt`` is glibc's
(Linux); elsewhere nothing changes.
"""

import os
import sys

#: Inputs of at least this many bytes (about 10⁵ rows) get the tuning.
LARGE_BYTES = 4 << 20
#: Allocations up to this size come from the heap, not from fresh mappings.
MMAP_THRESHOLD = 64 << 20
#: Free memory at the top of the heap kept for reuse, up to this much.
TRIM_THRESHOLD = 256 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
_done = False


def tune() -> bool:
    """Raise glibc's mmap and trim thresholds (:data:`MMAP_THRESHOLD`, :data:`TRIM_THRESHOLD`) for this
    process, once; True when they were set."""
    global _done
    if _done or not sys.platform.startswith("linux"):
        return False
    _done = True
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))


def tune_for(path) -> bool:
    """:func:`tune` when the file at ``path`` holds at least :data:`LARGE_BYTES` (False otherwise, or when
    it cannot be read: the reader says why)."""
    try:
        large = os.path.getsize(path) >= LARGE_BYTES
    except (OSError, TypeError, ValueError):
        return False
    return large and tune()
