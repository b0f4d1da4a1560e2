"""One BLAS thread per process: the matrices here are small (7 to 40 states).

A second BLAS thread gains nothing on them and, under load, made a 16 x 16 ``expm`` up to 1000
times slower. Light on purpose (standard library only): the console script calls
:func:`pin_blas` before it imports anything numerical.
"""

from __future__ import annotations

import os
import sys

#: environment variables that set the thread count of the BLAS and OpenMP libraries at their load
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def pin_blas() -> None:
    """Run the BLAS and OpenMP libraries of this process on one thread.

    Before numpy is imported the environment variables do it (and are inherited by child
    processes); after, ``threadpoolctl`` limits the libraries already loaded. A thread count the
    user set in the environment is kept.
    """
    if any(v in os.environ for v in THREAD_VARS):  # the user's (or an inherited) choice
        return
    for var in THREAD_VARS:
        os.environ[var] = "1"  # for libraries loaded later, and inherited by child processes
    if "numpy" in sys.modules or "scipy" in sys.modules:  # a BLAS is loaded already: limit it now
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)


__all__ = ["THREAD_VARS", "pin_blas"]
