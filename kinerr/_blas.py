"""BLAS on one thread where kinerr's linear algebra is small or bound by memory.

kinerr's factorisations and products (the identification fit's QR and SVD of a few thousand rows
by a few dozen unknowns, the identifiability analysis's pivoting, the pose planner's thin block
updates) are too small, or too bound by memory, for threads to speed them up, and on a machine with
more busy processes than cores OpenBLAS's threads (NumPy and SciPy each bring a pool of their own)
spend their time waiting. Measured on this project's 2-core machine (issue 23): the PUMA's
calibration from 1,000 poses took 0.231 s (0.46 s of CPU) with the default two threads on a nearly
idle machine, 0.078 s on one; the pivoting of a 200-joint chain's pose pool 17 s against 0.17 s under
load. So these steps run inside :func:`one_blas_thread` (threadpoolctl's limits: the libraries
already loaded, their counts restored after the block, for this process's threads alike).
"""

from __future__ import annotations

import functools


def one_blas_thread():
    """The BLAS libraries of this process on one thread inside the block, their thread counts
    restored after it (:func:`threadpoolctl.threadpool_limits`): ``with one_blas_thread(): ...``."""
    from threadpoolctl import threadpool_limits  # only where the linear algebra runs (start-up)

    return threadpool_limits(limits=1, user_api="blas")  # set now, restored when the block ends


def on_one_blas_thread(function):
    """``function`` run inside :func:`one_blas_thread` (a decorator)."""

    @functools.wraps(function)
    def wrapped(*args, **kwargs):
        with one_blas_thread():
            return function(*args, **kwargs)

    return wrapped
