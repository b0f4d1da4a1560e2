"""The one local process pool of every command (optimize starts, robust draws, sweep jobs).

Every pool process

- is started by ``spawn`` (no fork of a process that holds threads, locks or a BLAS pool);
- starts with Ctrl-C ignored: the terminal sends SIGINT to the whole process group, and a
  worker must neither die of it mid-import (a ``KeyboardInterrupt`` traceback) nor take its
  results with it. The parent alone handles Ctrl-C: it tells the workers to stop through an
  event, keeps what has finished, and exits 130. The disposition ``SIG_IGN`` is set in the
  parent around the worker's start, so the new interpreter inherits it and Python leaves it so;
- dies with its parent (Linux ``PR_SET_PDEATHSIG``): a ``kill -9`` of the command leaves no
  worker behind;
- runs its BLAS on one thread (:func:`~nanotune.parallel.threads.pin_blas`): the matrices here are small (7 to 40 states),
  a second BLAS thread gains nothing and, under load, made a 16 x 16 ``expm`` up to 1000 times
  slower.

No ``multiprocessing.Manager`` is used: its server process would be one more process to die of
the terminal's Ctrl-C (the optimize pool then ended in ``BrokenProcessPool``). Queues and events
are the context's own, handed to the workers when they start.

Results are reproducible in value, not bit for bit: the same starts, draws and jobs run the same
code in every process, but numpy's and the BLAS's summation order can depend on the memory
alignment of an array, which differs between processes; results of the same seed agree to
rounding (tested at 1e-9 relative).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing.context as mpc
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from nanotune.parallel.threads import THREAD_VARS, pin_blas

_PR_SET_PDEATHSIG = 1


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT in this process for the block (in the main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


class _QuietProcess(mpc.SpawnProcess):
    """A spawned process that starts with SIGINT ignored (inherited through exec)."""

    def start(self) -> None:
        with sigint_ignored():
            super().start()


class _QuietContext(mpc.SpawnContext):
    Process = _QuietProcess


def context() -> mpc.SpawnContext:
    """The spawn context of the pools (its processes start with SIGINT ignored)."""
    return _QuietContext()


def die_with_parent() -> None:
    """In a worker: ignore SIGINT, be killed (SIGKILL) when the parent dies, use one BLAS thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except OSError:  # pragma: no cover - no glibc
            pass
    if os.getppid() == 1:  # the parent died before the request took effect
        os._exit(1)
    pin_blas()


def _initializer(init: Callable | None, args: tuple) -> None:
    die_with_parent()
    if init is not None:
        init(*args)


def process_pool(workers: int, initializer: Callable | None = None, initargs: tuple = ()) -> ProcessPoolExecutor:
    """A process pool whose workers die with the parent, ignore Ctrl-C and use one BLAS thread.

    Parameters
    ----------
    workers : int
        Processes (at least 1).
    initializer : callable, optional
        A module-level function run in each worker after the common set-up.
    initargs : tuple
        Its arguments (context queues and events may be among them).

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
        The pool (use it as a context manager, or call :func:`kill` and ``shutdown``).
    """
    return ProcessPoolExecutor(max_workers=max(int(workers), 1), mp_context=context(),
                               initializer=_initializer, initargs=(initializer, initargs))


def kill(pool: ProcessPoolExecutor) -> None:
    """Kill a pool's worker processes at once (a broken or interrupted pool)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.kill()


def in_order(pool: ProcessPoolExecutor, fn: Callable, items: list) -> Iterator[Any]:
    """``pool.map(fn, items)`` without its cancellations from this thread when the caller is interrupted.

    ``Executor.map`` cancels the futures still pending when its iterator is left (a Ctrl-C). If the
    pool's workers are then killed, the pool's own thread marks the same futures broken, and on
    Python 3.11 that race prints an ``InvalidStateError`` traceback (``set_exception`` on a cancelled
    future). Here nothing is cancelled from the caller's thread: call :func:`kill` and
    ``shutdown(cancel_futures=True)``, whose cancellations run in the pool's thread.

    Parameters
    ----------
    pool : concurrent.futures.ProcessPoolExecutor
        The pool.
    fn : callable
        A module-level function of one argument.
    items : list
        Its arguments, submitted at once.

    Yields
    ------
    object
        ``fn(item)`` for each item, in the order of ``items``.
    """
    futs = [pool.submit(fn, it) for it in items]
    for fu in futs:
        yield fu.result()


def queue_and_event() -> tuple[Any, Any]:
    """A progress queue and a stop event of the pools' context, to hand to the workers at their start."""
    ctx = context()
    return ctx.Queue(), ctx.Event()


__all__ = ["THREAD_VARS", "context", "die_with_parent", "in_order", "kill", "pin_blas", "process_pool", "queue_and_event",
           "sigint_ignored"]
