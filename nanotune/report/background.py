"""The background figure process of a command (started before anything heavy is imported).

:mod:`nanotune.report.drawing` shares a run's figures with it. This module is light on purpose:
the console script starts the process from here at once, before it imports matplotlib, so that
the process' imports (matplotlib and the figure modules, :data:`PRELOAD`) run beside the command's own.
"""

from __future__ import annotations

import contextlib
import importlib
from concurrent.futures import ProcessPoolExecutor

from nanotune.parallel.pool import kill, process_pool

#: the background figure process of this command, or None
_POOL: ProcessPoolExecutor | None = None

#: what the background process imports as it starts: the drawing and the figure modules of the commands
#: that use it (:data:`nanotune.cli.app.BACKGROUND_FIGURES`), and the modules of the objects the figures are
#: drawn from (analyses, systems, configs): unpickled without them, the first figure imported them first
#: (0.4 s of the first figure's 0.65 s in ``budget``, 2026-12-18)
PRELOAD = ("nanotune.report.drawing", "nanotune.report.plots", "nanotune.report.simplots", "nanotune.pipeline.system",
           "nanotune.kinds", "nanotune.config.schema", "nanotune.simulate.noise_runs")


def _preload(names: tuple[str, ...]) -> None:
    for name in names:
        importlib.import_module(name)


def start() -> None:
    """Start the background figure process (returns at once; a failure to start leaves none)."""
    global _POOL
    if _POOL is None:
        try:
            _POOL = process_pool(1, _preload, (PRELOAD,))
            _POOL.submit(int)  # a pool spawns its process at the first submission
        except (OSError, RuntimeError):  # no process to be had (limits): every figure is drawn here
            _POOL = None


def current() -> ProcessPoolExecutor | None:
    """The background figure process, or ``None``."""
    return _POOL


def stop() -> None:
    """Kill the background figure process (at an interrupt, when it broke, or at the command's end)."""
    global _POOL
    pool, _POOL = _POOL, None
    if pool is None:
        return
    kill(pool)
    with contextlib.suppress(Exception):
        pool.shutdown(wait=True, cancel_futures=True)
