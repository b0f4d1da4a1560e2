"""The one local process pool of every command (optimize starts, robust draws, sweep jobs).

Every pool process

- is started by ``spawn`` (no fork of a process that holds threads, locks or a BLAS pool);
- starts with Ctrl-C held, then ignores it: the terminal sends SIGINT to the whole process group,
  and a worker must neither die of it mid-import (a ``KeyboardInterrupt`` traceback) nor take its
  results with it. The parent alone handles Ctrl-C: it tells the workers to stop through an
  event, keeps what has finished, and exits 130. SIGINT is blocked in the starting thread around
  the worker's start, so the new interpreter inherits the block through exec (its initializer
  ignores SIGINT, then unblocks it: a pending one is discarded). The parent keeps a Ctrl-C pressed
  meanwhile: the pool's ``submit``, inside which the workers start, records it and raises it once
  the pool has registered its new process (raised inside, it left the pool's books half-kept and
  a traceback at exit; ignored in the parent, as before, it was lost and the command ran on);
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
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from nanotune.interrupts import deferred
from nanotune.parallel.threads import THREAD_VARS, pin_blas

_PR_SET_PDEATHSIG = 1


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread for the block (a process started in it inherits the block through exec).

    A SIGINT that arrives meanwhile stays pending and reaches this process' handler when the block
    ends (:class:`_Pool` records it there while it submits).
    """
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


class _QuietProcess(mpc.SpawnProcess):
    """A spawned process that starts with SIGINT blocked (inherited through exec), then ignores it."""

    def start(self) -> None:
        with sigint_blocked():
            super().start()


class _QuietContext(mpc.SpawnContext):
    Process = _QuietProcess


class _Pool(ProcessPoolExecutor):
    """A process pool whose ``submit`` raises a Ctrl-C that arrived during it only after it returns.

    The workers start inside ``submit`` (with SIGINT blocked, :class:`_QuietProcess`); a Ctrl-C then
    pending would otherwise be raised between a process' start and its registration in the pool.
    """

    def submit(self, fn, /, *args, **kwargs):  # noqa: D102 - Executor.submit
        with deferred((signal.SIGINT,)) as arrived:
            fut = super().submit(fn, *args, **kwargs)
        if arrived:
            raise KeyboardInterrupt
        return fut


def context() -> mpc.SpawnContext:
    """The spawn context of the pools (its processes start with SIGINT ignored)."""
    return _QuietContext()


def die_with_parent() -> None:
    """In a worker: ignore SIGINT, be killed (SIGKILL) when the parent dies, use one BLAS thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # held since its start: a pending one is discarded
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
    return _Pool(max_workers=max(int(workers), 1), mp_context=context(), initializer=_initializer,
                 initargs=(initializer, initargs))


def kill(pool: ProcessPoolExecutor) -> None:
    """Kill a pool's worker processes at once, then wait for the pool's own threads (a broken or interrupted pool).

    The wait matters at exit. On Python 3.11 the interpreter's exit hook wakes each pool's manager thread
    without the pool's lock. A manager thread still closing its wake-up pipe after its workers died then
    made the hook print an ``OSError`` (bad file descriptor) traceback: 4 of 30 Ctrl-C runs of ``robust``
    under load. With its workers dead, the manager thread ends at once.
    """
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.kill()
    with contextlib.suppress(Exception):
        pool.shutdown(wait=True, cancel_futures=True)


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
           "sigint_blocked"]
