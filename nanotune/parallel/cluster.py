"""Independent tasks on a Dask distributed cluster: sweep jobs, optimiser starts, robust draws.

One address rule for every command: ``--scheduler ADDRESS``, else the environment variable
``DASK_SCHEDULER_ADDRESS``, else the local process pool. Dask is the optional ``[dask]``
extra; a scheduler without it, or one that cannot be reached, is a one-line error naming
``--scheduler`` (exit 2).
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Callable, Iterator
from typing import Any

from nanotune.errors import ConfigError

#: the environment variable naming the scheduler when ``--scheduler`` is not given
ENV = "DASK_SCHEDULER_ADDRESS"


def scheduler_address(option: str | None) -> str | None:
    """The scheduler of a run: the option, else ``$DASK_SCHEDULER_ADDRESS``, else ``None`` (local)."""
    return option or os.environ.get(ENV) or None


@contextlib.contextmanager
def client_for(address: str | Any) -> Iterator[Any]:
    """A ``distributed.Client`` for an address (closed afterwards), or an existing client as it is.

    Raises
    ------
    ConfigError
        Dask is not installed, or the scheduler cannot be reached.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError('a Dask scheduler was given but Dask is not installed: pip install "nanotune[dask]"',
                          "--scheduler") from None
    own = not hasattr(address, "submit")
    try:
        client = Client(address, timeout="10s") if own else address
    except (OSError, ValueError, TypeError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler {address!r} ({exc.__class__.__name__}: {exc})",
                          "--scheduler") from None
    try:
        yield client
    finally:
        if own:
            client.close()


def _one_blas_thread(fn: Callable, *args):
    """Run a task with the worker's BLAS on one thread (as in the local pool; see :mod:`.pool`)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return fn(*args)


def run_tasks(address: str | Any, fn: Callable, args: list[tuple], name: str,
              on_done: Callable | None = None, retries: int = 0, on_error: Callable | None = None,
              keys: list[str] | None = None) -> tuple[dict[int, Any], bool]:
    """Run ``fn(*args[i])`` for every ``i`` on a cluster, as they finish.

    Parameters
    ----------
    address : str or distributed.Client
        Scheduler address or a client.
    fn : callable
        A picklable (module-level) function; it runs with the worker's BLAS on one thread.
    args : list of tuple
        One argument tuple per task.
    name : str
        Prefix of the task keys (shown on the dashboard).
    on_done : callable, optional
        ``on_done(i, result)`` per finished task.
    retries : int
        Dask retries per task.
    on_error : callable, optional
        ``on_error(i, exception)`` for a task that failed after its retries; without it the
        exception propagates.
    keys : list of str, optional
        The task keys (default: ``name``, a run id and the index).

    Returns
    -------
    results : dict
        Task index -> result, for every task that finished.
    interrupted : bool
        Ctrl-C (or SIGTERM) cancelled the remaining tasks.
    """
    from distributed import as_completed

    run = uuid.uuid4().hex[:8]
    keys = keys or [f"{name}-{run}-{i}" for i in range(len(args))]
    out: dict[int, Any] = {}
    with client_for(address) as client:
        futs = [client.submit(_one_blas_thread, fn, *a, key=k, pure=False, retries=retries)
                for a, k in zip(args, keys, strict=True)]
        index = {fu.key: i for i, fu in enumerate(futs)}
        try:
            for fu in as_completed(futs):
                i = index[fu.key]
                try:
                    out[i] = fu.result()
                except Exception as exc:  # noqa: BLE001 - the task failed after its retries
                    if on_error is None:
                        raise
                    on_error(i, exc)
                    continue
                if on_done is not None:
                    on_done(i, out[i])
        except KeyboardInterrupt:
            client.cancel(futs)
            return out, True
    return out, False
