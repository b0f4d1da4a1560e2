"""A run's figures, shared between this process and a background process when one runs.

Drawing is Python work under the GIL (a thread gains nothing), and a figure costs 0.3-1 s; a
command that writes several gains from a second process. :func:`nanotune.report.background.start`
starts it when the command line begins (the console-script entry does, for ``budget``,
``optimize`` and ``simulate``), so that it imports matplotlib and the figure modules while this
process loads the config and designs (or tunes).
:meth:`Figures.draw` then hands it the figures (the arguments are pickled: analyses and
simulations, a few MB) one at a time from the front while this process draws from the back; it
returns when every file is written. (Two background processes and none drawn here were slower
on two cores, 8.9 s against 7.9-8.4 s for ``budget``: their imports compete with this process'.)
Without a background process (the Python API, the tests' in-process runner, a process that died)
every figure is drawn here, the same figures.

The background process is a :func:`~nanotune.parallel.pool.process_pool` worker: spawned, Ctrl-C
ignored (this process handles it), dead with its parent. On Ctrl-C (or any error) while it draws,
it is killed before the error goes on, so that nothing writes into a results folder being removed.
"""

from __future__ import annotations

import importlib
import threading
from collections import deque
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from nanotune.report import background
from nanotune.report.figures import DPI, save_figure


def draw_one(function: str, args: tuple, path: str, dpi: int = DPI) -> None:
    """Draw ``module:function(*args)`` and write it as PNG to ``path``.

    Parameters
    ----------
    function : str
        ``"module:function"`` of a figure function returning a :class:`matplotlib.figure.Figure`.
    args : tuple
        Its arguments.
    path : str
        The PNG file.
    dpi : int
        Resolution in dots per inch.
    """
    module, name = function.split(":")
    save_figure(getattr(importlib.import_module(module), name)(*args), Path(path), dpi)


class Figures:
    """The figures of one run, collected, then drawn at once by :meth:`draw`: every command's figures go this way.

    A figure function is named ``"module:function"``: its module is imported only when it is drawn (and
    in the background process, which imports it by name).
    """

    def __init__(self) -> None:
        self.jobs: list[tuple[str, tuple, str, int]] = []

    def add(self, function: str, path: Path, *args, dpi: int = DPI) -> None:
        """Add the figure ``function(*args)`` (``"module:function"``) to be written to ``path`` at ``dpi``."""
        self.jobs.append((function, args, str(path), dpi))

    def draw(self) -> None:
        """Draw every figure, shared with the background process when it runs; return when all are written.

        The background process takes the figures from the front, one at a time (the next is submitted
        as one is done, from the pool's thread), this process from the back; nothing is cancelled, and
        a process that dies, or a figure that fails there, leaves the figure to this one (which raises
        the figure's own error, as without the background process).
        """
        jobs = deque(self.jobs)
        lock = threading.Lock()
        away: list[tuple[Future, tuple]] = []
        dead: list[bool] = []  # set from the pool's thread; the pool is stopped from this one

        def feed(_done: Future | None = None) -> None:
            pool = background.current()
            with lock:
                if not jobs or pool is None:
                    return
                job = jobs.popleft()
                try:
                    fut = pool.submit(draw_one, *job)
                except (BrokenProcessPool, RuntimeError):  # it died or was shut down: this process draws it
                    jobs.appendleft(job)
                    dead.append(True)
                    return
                away.append((fut, job))
            fut.add_done_callback(feed)

        try:
            feed()
            while True:
                with lock:
                    if not jobs:
                        break
                    job = jobs.pop()
                draw_one(*job)
            if dead:
                background.stop()
            with lock:
                submitted = list(away)
            for fut, job in submitted:
                try:
                    fut.result()
                except BrokenProcessPool:  # the process died under the figure: draw it here
                    background.stop()
                    draw_one(*job)
                except Exception:  # e.g. arguments that do not pickle: drawn here, where an error is the figure's own
                    draw_one(*job)
        except BaseException:
            with lock:
                jobs.clear()  # nothing more goes to the background process
                pending = any(not fut.done() for fut, _ in away)
            if pending:
                background.stop()  # nothing may write into a folder the caller is about to remove
            raise
