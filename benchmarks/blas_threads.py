"""``--blas-threads N`` of the calibration benchmarks, applied before numpy loads.

OpenBLAS fixes its thread count when it loads, so a benchmark imports this
module (no numpy in it) and calls :func:`apply_from_argv` before it imports
numpy.
"""

import os
import sys

VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def from_argv(argv=None) -> str | None:
    """The value of ``--blas-threads N`` (or ``--blas-threads=N``) in ``argv``, else None."""
    argv = sys.argv if argv is None else argv
    for k, arg in enumerate(argv):
        if arg == "--blas-threads" and k + 1 < len(argv):
            return argv[k + 1]
        if arg.startswith("--blas-threads="):
            return arg.split("=", 1)[1]
    return None


def apply_from_argv() -> None:
    """Set :data:`VARIABLES` to the ``--blas-threads`` value, when one is given."""
    value = from_argv()
    if value:
        for name in VARIABLES:
            os.environ[name] = value
