"""Progress displays of the command line: a live bar or table on a terminal, a line every 10 s elsewhere."""

from __future__ import annotations

import threading
import time

from rich.markup import escape
from rich.table import Table

from nanotune.cli.console import console, err_console


class Heartbeat:
    """Where output is not a terminal (CI, a pipe, a log file): a progress line at least every 10 s.

    A live display cannot redraw there, so it is left out; instead the latest state of every task is
    printed every :attr:`EVERY_S` seconds from a daemon thread (a run shorter than that prints none).
    """

    EVERY_S = 10.0

    def __init__(self, line) -> None:
        self.line = line  # () -> list of str: the current state, one line per task
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="nanotune-heartbeat", daemon=True)

    def _run(self) -> None:
        while not self.stop.wait(self.EVERY_S):
            for text in self.line():
                err_console.print(text, markup=False)

    def __enter__(self) -> Heartbeat:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join()


class RichProgress:
    """A rich progress display fed by a run's ``progress(task, done, total, **info)`` reports.

    On a terminal a live bar; elsewhere plain lines (:class:`Heartbeat`).
    """

    def __init__(self) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn  # not for --help

        self.piped = not console.is_terminal
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                            console=console, transient=True)
        self.tasks: dict = {}
        self.state: dict = {}
        self.t0 = time.perf_counter()
        self.heartbeat = Heartbeat(self._lines)

    def _lines(self) -> list[str]:
        el = time.perf_counter() - self.t0
        return [f"[{el:.0f} s] {task}: {done:g}" + (f" of {total:g}" if total else "")
                for task, (done, total) in list(self.state.items())]

    def __enter__(self) -> RichProgress:
        (self.heartbeat if self.piped else self.bar).__enter__()
        return self

    def __exit__(self, *exc) -> None:
        (self.heartbeat if self.piped else self.bar).__exit__(*exc)

    def __call__(self, task: str, done: float, total: float | None = None, **info) -> None:
        """Show ``done`` of ``total`` for ``task``."""
        self.state[task] = (done, total)
        if self.piped:
            return
        if task not in self.tasks:
            self.tasks[task] = self.bar.add_task(task, total=total)
        self.bar.update(self.tasks[task], completed=done, total=total)


class OptimizeLive:
    """Live table of the starts of ``optimize``: iteration, best cost, f3dB and rms."""

    def __init__(self, starts: int) -> None:
        from rich.live import Live  # not for --help

        self.rows: dict = {i: None for i in range(starts)}
        self.t0 = time.perf_counter()
        self.bandwidth, self.unit, self.scale = "f3dB [Hz]", "nm", 1e9
        self.live = Live(self, console=console, refresh_per_second=4, transient=False)
        self.heartbeat = Heartbeat(self._lines) if not console.is_terminal else None

    def configure(self, cfg) -> None:
        """Name the config's bandwidth and show the rms in its unit."""
        from nanotune.config.units import units_of

        u = units_of(cfg)
        self.bandwidth = "f3dB |S| [Hz]" if cfg.analysis.bandwidth == "s" else "f3dB [Hz]"
        self.unit, self.scale = u.small, u.small_scale

    def _lines(self) -> list[str]:
        el = time.perf_counter() - self.t0
        return [f"[{el:.0f} s] start {i}: iteration {r[0]}, cost {r[1]:.5g}" for i, r in list(self.rows.items())
                if r is not None]

    def __enter__(self) -> OptimizeLive:
        self.live.__enter__()
        if self.heartbeat:
            self.heartbeat.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.heartbeat:
            self.heartbeat.__exit__(*exc)
        self.live.__exit__(*exc)
        if not console.is_terminal:  # rich leaves the last frame without its newline where it cannot redraw
            console.line()

    def __call__(self, task: str, done: float, total: float | None = None, **info) -> None:
        """Record iteration ``done`` of start ``info["start"]`` (cost, f3dB in Hz, rms in m)."""
        first = self.rows.get(info["start"]) is None
        m = info.get("margins") or {}
        self.rows[info["start"]] = (done, info["cost"], info["f3db_hz"], info["rms_m"],
                                    m.get("phase_margin_deg", float("nan")), m.get("modulus_margin", float("nan")))
        if first and not console.is_terminal:  # a log line per start where no live table is drawn
            err_console.print(f"start {info['start']}: iteration {done}, cost {info['cost']:.5g}", markup=False)

    def __rich__(self) -> Table:
        t = Table(title=f"nanotune optimize — {time.perf_counter() - self.t0:.1f} s (Ctrl-C keeps the best so far)")
        for c in ("start", "iteration", "cost J", self.bandwidth, f"rms [{self.unit}]", "PM min [deg]", "modulus"):
            t.add_column(escape(c), justify="right")
        for i, r in self.rows.items():
            if r is None:
                t.add_row(str(i), "…", "", "", "", "", "")
            else:
                t.add_row(str(i), str(r[0]), f"{r[1]:.5g}", f"{r[2]:.2f}", f"{r[3] * self.scale:.4f}", f"{r[4]:.1f}",
                          f"{r[5]:.3f}")
        return t
