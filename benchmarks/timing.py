"""The one timer of the benchmarks (imported by the scripts beside it)."""

import statistics
import time


def median_ms(fn, xs) -> float:
    """Median wall time in ms of ``fn(x)`` over the ``x`` of ``xs``."""
    ts = []
    for x in xs:
        t = time.perf_counter()
        fn(x)
        ts.append(time.perf_counter() - t)
    return 1e3 * statistics.median(ts)
