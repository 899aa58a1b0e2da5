"""Settings of the kinerr process itself (the command line; the library leaves the process alone).

glibc's malloc returns freed memory to the system once it is large enough, and adjusts the size
from which it maps a block of its own as the program frees: what kinerr's NumPy work costs then
depends on the order of its earlier allocations. Measured (issue 23, ``kinerr tolerance`` of a
200-joint chain, 1e5 samples, paired runs): the same NumPy evaluation took 4.66 s in one process and
6.06 s in another (68,473 against 758,693 minor page faults), and the command 1.17x to 1.25x longer,
after changes that only made earlier, unrelated allocations. With fixed thresholds (these, as the
environment variables ``MALLOC_MMAP_THRESHOLD_`` and ``MALLOC_TRIM_THRESHOLD_`` would set them) the
slower process ran within 1.04x of the faster one. A command's freed memory then stays with the
process until it exits (at most :data:`TRIM_THRESHOLD` above what it holds), which for a command that
runs and exits costs nothing.
"""

from __future__ import annotations

import os
import sys

#: Blocks below this many bytes come from the heap, not from a mapping of their own (glibc ``M_MMAP_THRESHOLD``).
MMAP_THRESHOLD = 256 * 1024 * 1024
#: Free memory at the top of the heap is returned to the system above this many bytes (``M_TRIM_THRESHOLD``).
TRIM_THRESHOLD = 1024 * 1024 * 1024
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h


def keep_freed_memory() -> bool:
    """Fix glibc's malloc thresholds for this process (see the module); True if they were set.
    Nothing is done off Linux, or if the environment sets any ``MALLOC_`` tunable (the user's choice)."""
    if not sys.platform.startswith("linux") or any(name.startswith("MALLOC_") for name in os.environ):
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1 and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
