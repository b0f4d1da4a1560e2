"""The one timer of the benchmarks, and their smoke mode (imported by the scripts beside it).

``NANOTUNE_BENCH_SMOKE=1`` runs every benchmark at a tiny size (a few evaluations, iterations, samples),
so that the test suite can run each once and none breaks unnoticed; its figures mean nothing and its
JSON says ``"smoke": true``. ``NANOTUNE_BENCH_OUT`` moves the figures a benchmark saves (default
``results/benchmarks/``).
"""

import os
import statistics
import time
from pathlib import Path

#: the smoke mode of the test suite
SMOKE = os.environ.get("NANOTUNE_BENCH_SMOKE") == "1"


def size(full, smoke):
    """``full``, or ``smoke`` in the smoke mode."""
    return smoke if SMOKE else full


def out_dir(root: Path) -> Path:
    """Where a benchmark saves its figures (created)."""
    d = Path(os.environ.get("NANOTUNE_BENCH_OUT") or root / "results" / "benchmarks")
    d.mkdir(parents=True, exist_ok=True)
    return d


def tagged(doc: dict) -> dict:
    """The printed document, marked ``"smoke": true`` in the smoke mode."""
    return {**doc, "smoke": True} if SMOKE else doc


def median_ms(fn, xs) -> float:
    """Median wall time in ms of ``fn(x)`` over the ``x`` of ``xs``."""
    ts = []
    for x in xs:
        t = time.perf_counter()
        fn(x)
        ts.append(time.perf_counter() - t)
    return 1e3 * statistics.median(ts)
