"""A run's figures, drawn half in this process and half in a background process when one runs.

Drawing is Python work under the GIL (a thread gains nothing), and a figure costs 0.3-1 s; a
command that writes several gains from a second process. :func:`start_background` starts it
when the command line begins (the console-script entry does, for the commands that draw several
figures), so that it imports matplotlib and the figure modules while this process loads the
config and designs. :meth:`Figures.draw` then hands it every other figure (the arguments are
pickled: analyses and simulations, a few MB) and draws the rest itself; it returns when every
file is written. Without a background process (the Python API, the tests' in-process runner, a
process that failed) every figure is drawn here, the same figures.

The background process is a :func:`~nanotune.parallel.pool.process_pool` worker: spawned, Ctrl-C
ignored (this process handles it), dead with its parent. On Ctrl-C (or any error) while it draws,
it is killed before the error goes on, so that nothing writes into a results folder being removed.
"""

from __future__ import annotations

import contextlib
import importlib
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

#: the background figure process of this command, or None
_POOL = None


def start_background() -> None:
    """Start the background figure process (returns at once; its imports run beside this process')."""
    global _POOL
    if _POOL is None:
        from nanotune.parallel.pool import process_pool

        _POOL = process_pool(1, _preimport)
        _POOL.submit(_ready)  # a pool spawns its process at the first submission


def stop_background() -> None:
    """Kill the background figure process (at an interrupt, or when it broke)."""
    global _POOL
    pool, _POOL = _POOL, None
    if pool is None:
        return
    from nanotune.parallel.pool import kill

    kill(pool)
    with contextlib.suppress(Exception):
        pool.shutdown(wait=True, cancel_futures=True)


def _preimport() -> None:
    import nanotune.report.plots  # noqa: F401 - matplotlib and the figure modules, while the command starts
    import nanotune.report.simplots  # noqa: F401


def _ready() -> None:
    return None


def draw_one(function: str, args: tuple, path: str) -> None:
    """Draw ``module:function(*args)`` and write it as PNG to ``path``.

    Parameters
    ----------
    function : str
        ``"module:function"`` of a figure function returning a :class:`matplotlib.figure.Figure`.
    args : tuple
        Its arguments.
    path : str
        The PNG file.
    """
    from nanotune.report.figures import save_figure

    module, name = function.split(":")
    save_figure(getattr(importlib.import_module(module), name)(*args), Path(path))


class Figures:
    """The figures of one run, collected, then drawn at once by :meth:`draw`."""

    def __init__(self) -> None:
        self.jobs: list[tuple[str, tuple, str]] = []

    def add(self, function: str, path: Path, *args) -> None:
        """Add the figure ``function(*args)`` (``"module:function"``) to be written to ``path``."""
        self.jobs.append((function, args, str(path)))

    def draw(self) -> None:
        """Draw every figure (every other one in the background process when it runs); return when all are written."""
        pool = _POOL
        away: list[tuple[Future, tuple]] = []
        here = list(self.jobs)
        if pool is not None and len(self.jobs) > 1:
            try:
                away = [(pool.submit(draw_one, *job), job) for job in self.jobs[0::2]]
                here = self.jobs[1::2]
            except (BrokenProcessPool, RuntimeError):  # it died or was shut down: all here
                stop_background()
                away, here = [], list(self.jobs)
        try:
            for job in here:
                draw_one(*job)
            for fut, job in away:
                try:
                    fut.result()
                except BrokenProcessPool:  # the process died under the figure: draw it here
                    stop_background()
                    draw_one(*job)
        except BaseException:
            if any(not fut.done() for fut, _ in away):
                stop_background()  # nothing may write into a folder the caller is about to remove
            raise
