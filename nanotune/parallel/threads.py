"""A process' settings for nanotune's work: one BLAS thread, the garbage collector run less often.

The matrices here are small (7 to 40 states): a second BLAS thread gains nothing on them and, under
load, made a 16 x 16 ``expm`` up to 1000 times slower. Light on purpose (standard library only):
the console script calls :func:`pin_blas` and :func:`collect_less` before it imports anything numerical.
"""

from __future__ import annotations

import gc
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


#: generation 0's threshold of the cyclic garbage collector (CPython's default: 700 allocations)
GC_THRESHOLD = 10_000


def collect_less() -> None:
    """Run the cyclic garbage collector of this process less often (generation 0 at :data:`GC_THRESHOLD`).

    A command's imports (matplotlib, scipy, pydantic) leave a few hundred thousand long-lived objects
    that every full collection walks again; numerical work makes few reference cycles. With the
    default, a ``budget`` spent 0.19 s in the collector (0.12 s in three full collections). For the
    console script only, a short-lived process: in a long-lived one the figures' reference cycles
    linger longer (90 budget figures in one process: 243 MB against 185 MB), and the pool workers
    gained nothing from it (budget, ``optimize --starts 4 --workers 2``: the same times).
    """
    gc.set_threshold(GC_THRESHOLD, *gc.get_threshold()[1:])


__all__ = ["GC_THRESHOLD", "THREAD_VARS", "collect_less", "pin_blas"]
