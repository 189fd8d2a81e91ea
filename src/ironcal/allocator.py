"""How the C allocator under numpy keeps memory it frees, decided by a command before its numerical work.

glibc's ``malloc`` maps every block above its mmap threshold (128 kB at start, raised as such blocks
are freed) straight from the kernel and unmaps it when freed, and gives the top of its heap back
beyond a trim threshold. The fits allocate and free many such arrays (a (16, N) Jacobian is 0.9 MB
at N = 7 000), so with the defaults most of them arrive as fresh pages, each page a fault in the
kernel: ``ironcal fit`` of 7 000 rows took about 40 000 page faults and 0.12 s of system time out of
0.63 s, against 8 000 and 0.04 s with the settings here; ``ironcal apply`` of 10⁶ rows 60 000 faults
against 13 000, ``heading`` 75 000 against 19 000 (0.1–0.3 s of CPU); peak memory the same: what is
freed is kept for the next array instead of going back to the kernel until the process ends.

Only the short-lived command line calls :func:`keep_freed_memory`, once, when a command reads its input
(:func:`ironcal.commands.options.read_input`; the library never changes its process); a user's own settings (:data:`USER_SETTINGS` in the environment) are left as
they are, and on a C library without glibc's ``mallopt`` nothing happens.

The worker processes of a batch's local Dask cluster get the same settings through their environment
(:func:`worker_environment`), which glibc reads when a process starts: Dask's nanny otherwise starts
them with ``MALLOC_TRIM_THRESHOLD_=65536``, and the auto fit of a 3 000-sample recording then took
about 25 000 page faults and 0.21 s of CPU in a worker against 70 and 0.14 s with these settings.
"""

import os
import sys

#: Environment variables through which a user tunes glibc's allocator; if any is set, ironcal sets nothing.
USER_SETTINGS = ("GLIBC_TUNABLES", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_")
#: ``mallopt`` parameters (glibc's malloc.h) and the values set: blocks below 32 MiB (glibc's largest
#: threshold) come from the heap, and up to 256 MiB freed at its top is kept.
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
SETTINGS = ((M_MMAP_THRESHOLD, 32 * 2**20), (M_TRIM_THRESHOLD, 256 * 2**20))
#: The environment variables of glibc's malloc(3) that stand for each ``mallopt`` parameter.
_VARIABLES = {M_MMAP_THRESHOLD: "MALLOC_MMAP_THRESHOLD_", M_TRIM_THRESHOLD: "MALLOC_TRIM_THRESHOLD_"}


_done = False


def keep_freed_memory() -> bool:
    """Set :data:`SETTINGS` with glibc's ``mallopt`` (Linux, no user setting), once per process; True when
    both took effect (False on a later call)."""
    global _done
    if _done or not sys.platform.startswith("linux") or any(name in os.environ for name in USER_SETTINGS):
        return False
    _done = True
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return all([mallopt(param, value) == 1 for param, value in SETTINGS])


def worker_environment() -> dict[str, str]:
    """:data:`SETTINGS` as the environment of a new process (name → value), or nothing when the user has
    settings of their own (:data:`USER_SETTINGS`) or the platform is not Linux."""
    if not sys.platform.startswith("linux") or any(name in os.environ for name in USER_SETTINGS):
        return {}
    return {_VARIABLES[param]: str(value) for param, value in SETTINGS}
