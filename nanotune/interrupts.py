"""Signals held for a block: a Ctrl-C or SIGTERM that arrives in it is recorded, not raised inside it."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def deferred(signals: tuple[int, ...]) -> Iterator[list[int]]:
    """Record ``signals`` for the block instead of running their handlers; yields the list of those that arrived.

    Only the main thread can set handlers: elsewhere, and where a handler was installed outside Python
    (it could not be restored), the block runs with the handlers as they are and the list stays empty.
    A signal this process ignores (``SIG_IGN``: a job started in the background by a shell without job
    control ignores SIGINT) stays ignored: it is not recorded.
    The caller decides what an arrived signal means after the block (raise, or stop the run later).

    Parameters
    ----------
    signals : tuple of int
        Signal numbers (``signal.SIGINT``, ``signal.SIGTERM``).

    Yields
    ------
    list of int
        The signals that arrived during the block, in order.
    """
    pending: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield pending
        return
    old = {s: signal.getsignal(s) for s in signals}
    if any(h is None for h in old.values()):
        yield pending
        return
    for s in signals:
        if old[s] is not signal.SIG_IGN:
            signal.signal(s, lambda signum, frame: pending.append(signum))
    try:
        yield pending
    finally:
        for s, h in old.items():
            signal.signal(s, h)
