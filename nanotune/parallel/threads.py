"""A process' settings for nanotune's work: one BLAS thread, the garbage collector run less often, freed memory kept.

The matrices here are small (7 to 40 states): a second BLAS thread gains nothing on them and, under
load, made a 16 x 16 ``expm`` up to 1000 times slower. Light on purpose (standard library only):
the console script calls :func:`pin_blas`, :func:`collect_less` and :func:`keep_freed_memory` before it
imports anything numerical.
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


#: glibc's allocator: free memory at the top of its heap is given back to the system above this (bytes; its
#: default is 128 KB, rising with the blocks freed)
TRIM_THRESHOLD = 2**31 - 1
#: bytes by which the heap grows beyond a request (fewer system calls)
TOP_PAD = 64 * 2**20
#: the environment variables by which a user sets glibc's allocator (then kept)
MALLOC_VARS = ("MALLOC_MMAP_MAX_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_")
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_MAX = -1, -2, -4  # mallopt's parameters (malloc.h)


def keep_freed_memory() -> None:
    """Let glibc's allocator keep freed memory for the next arrays instead of giving it back at once.

    Every block comes from the heap (no block of its own mapped, ``M_MMAP_MAX`` 0), and the heap's
    free top is kept (:data:`TRIM_THRESHOLD`). A simulation allocates and frees arrays of a few MB per
    chunk of samples and some of hundreds of MB per controller; with glibc's default each came as
    fresh pages from the system, faulted in and zeroed again, and on a virtual machine that lends
    freed memory back to its host a fresh page costs far more than a reused one. Default ``simulate``
    of the paper config: 590,000-740,000 page faults and 2.9-5.1 s of system time with glibc's
    default; 150,000-270,000 and 1.8-2.8 s with a 32 MB mapping threshold (wall 10.4-14.3 s against
    10.1-13.3 s over 10 runs each, alternating); with no mapped blocks, each run after another process
    had used and freed 2 GiB, 1.15-1.3 s against 2.0-2.2 s of system time and 7.9-8.9 s against
    8.6-9.8 s wall (3 runs each, alternating). The peak memory is the same within 3 %, ``budget`` the
    same. For the console script only, a short-lived process; nothing where the C library has no
    ``mallopt`` (not glibc) or the user set the allocator in the environment.
    """
    if not sys.platform.startswith("linux") or any(v in os.environ for v in MALLOC_VARS):
        return
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt(_M_MMAP_MAX, 0)
    mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    mallopt(_M_TOP_PAD, TOP_PAD)


__all__ = ["GC_THRESHOLD", "MALLOC_VARS", "THREAD_VARS", "TOP_PAD", "TRIM_THRESHOLD", "collect_less",
           "keep_freed_memory", "pin_blas"]
