"""The ``nanotune optimize`` run: live display, results folder, interruption (exit 130)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.live import Live
from rich.table import Table

from nanotune.config import load_config
from nanotune.config.loader import portable_data
from nanotune.config.schema import LqgISpec
from nanotune.errors import ConfigError
from nanotune.io.results import atomic_folder, provenance, write_json, write_yaml
from nanotune.optimize.cost import CostFunction
from nanotune.optimize.export import controller_json, gains_json, optimize_json, tuned_data, weights_json
from nanotune.optimize.run import best_of, run_multistart
from nanotune.report import plots
from nanotune.report.bundle import write_budget_bundle
from nanotune.system import analyse, build_system


class Progress:
    """Live table of the starts: iteration, best cost, f3dB and rms."""

    def __init__(self, starts: int) -> None:
        self.rows = {i: None for i in range(starts)}
        self.t0 = time.perf_counter()

    def update(self, index: int, nit: int, cost: float, f3db: float, rms: float) -> None:
        """Record the progress of one start (cost, f3dB in Hz, rms in m)."""
        self.rows[index] = (nit, cost, f3db, rms)

    def __rich__(self) -> Table:
        t = Table(title=f"nanotune optimize — {time.perf_counter() - self.t0:.1f} s (Ctrl-C keeps the best so far)")
        for c in ("start", "iteration", "cost J", "f3dB [Hz]", "rms [nm]"):
            t.add_column(c, justify="right")
        for i, r in self.rows.items():
            if r is None:
                t.add_row(str(i), "…", "", "", "")
            else:
                t.add_row(str(i), str(r[0]), f"{r[1]:.5g}", f"{r[2]:.2f}", f"{r[3] * 1e9:.4f}")
        return t


def pick_controller(cfg, name: str | None, file: str) -> str:
    """The controller to tune: ``name``, else the first ``lqg_i``, else the first with varied parameters."""
    from nanotune.optimize.generic import find_params

    if name is None:
        for n, c in cfg.controllers.items():
            if isinstance(c, LqgISpec):
                return n
        for n, c in cfg.controllers.items():
            if any(p.vary for _, p in find_params(c)):
                return n
        raise ConfigError("no controller to optimise: an lqg_i, or parameters written as {value, vary: true, ...}",
                          file, "controllers")
    if name not in cfg.controllers:
        raise ConfigError(f"unknown controller {name!r} (have: {', '.join(cfg.controllers)})", file, "controllers")
    return name


@dataclass
class OptimizeOutcome:
    """What an optimisation produced (for writing and printing).

    Attributes
    ----------
    doc : dict
        The ``optimize.json`` document.
    tuned, before : Analysis
        Analyses of the tuned controller and of the start (``None`` if the start fails).
    start_cost : float
        Cost of the start.
    interrupted : bool
        Whether Ctrl-C / SIGTERM stopped it.
    nfev : int
        Cost evaluations.
    elapsed_s : float
        Wall time in s.
    """

    doc: dict
    tuned: object
    before: object
    start_cost: float
    interrupted: bool
    nfev: int
    elapsed_s: float


def optimize_into(loaded, controller: str | None, starts: int, seed: int, workers: int, max_iter: int,
                  folder: Path, report=None, file: str = "<config>") -> OptimizeOutcome | None:
    """Optimise and write every result file into an existing folder.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    controller : str or None
        ``lqg_i`` controller name (default: the first).
    starts, seed, workers, max_iter : int
        Multi-start settings.
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    report : callable, optional
        Progress callback ``report(index, nit, cost, f3db_hz, rms_m)``.
    file : str
        Name of the config for messages.

    Returns
    -------
    OptimizeOutcome or None
        ``None`` when interrupted before any start reported.
    """
    cfg = loaded.config
    name = pick_controller(cfg, controller, file)
    system = build_system(cfg)
    try:
        cf = CostFunction(system, cfg.controllers[name], name=name)
    except ConfigError as exc:
        raise ConfigError(exc.message, file, exc.key_path) from None
    start_value = cf.evaluate(cf.space.x0)
    t0 = time.perf_counter()
    results, interrupted = run_multistart(system, name, starts, seed, workers, max_iter, report)
    elapsed = time.perf_counter() - t0
    if not results:
        return None
    best = best_of(results)
    ctrl = cf.controller(best.x)
    tuned = analyse(system, ctrl, name)
    before = analyse(system, cf.controller(cf.space.x0), name) if start_value.ok else None
    w = weights_json(cf.space, best.x)
    doc = optimize_json(results, best, tuned, cf.space, elapsed, interrupted, start_value.cost, name)
    write_json(folder / "optimize.json", doc)
    write_json(folder / "gains.json", gains_json(ctrl, w, system.Ts) if cf.lqg else controller_json(ctrl, w))
    write_yaml(folder / "tuned.yaml", tuned_data(portable_data(loaded), name, w))
    write_yaml(folder / "config.resolved.yaml", portable_data(loaded))
    write_json(folder / "provenance.json", provenance(loaded.sha256, file, "optimize"))
    write_budget_bundle(folder, [tuned], system)
    plots.plot_convergence(best.history, cfg.targets, folder / "convergence.png", [r.history for r in results])
    if before is not None:
        plots.plot_st([before, tuned], folder / "st_before_after.png", ["start", "tuned"])
    return OptimizeOutcome(doc, tuned, before, start_value.cost, interrupted, sum(r.nfev for r in results), elapsed)


def run_optimize(config: Path, controller: str | None, starts: int, seed: int, workers: int, max_iter: int,
                 overrides: list[str], out: Path | None, console: Console) -> int:
    """Run ``nanotune optimize`` and write its results folder.

    Parameters
    ----------
    config : pathlib.Path
        Config file.
    controller : str or None
        ``lqg_i`` controller name.
    starts, seed, workers, max_iter : int
        Multi-start settings.
    overrides : list of str
        ``--set`` assignments.
    out : pathlib.Path or None
        Results folder (default ``results/<stem>_optimize/``).
    console : rich.console.Console
        Where to print.

    Returns
    -------
    int
        Exit status: 0, or 130 when interrupted (the best point so far is written).
    """
    from nanotune.cli import out_dir

    loaded = load_config(config, overrides)
    pick_controller(loaded.config, controller, str(config))
    prog = Progress(starts)
    dest = out_dir(config, out, "_optimize")
    with atomic_folder(dest) as tmp:
        with Live(prog, console=console, refresh_per_second=4, transient=False):
            oc = optimize_into(loaded, controller, starts, seed, workers, max_iter, tmp, prog.update, str(config))
        if oc is None:
            raise KeyboardInterrupt
    d, tuned, before = oc.doc, oc.tuned, oc.before
    t = Table(title=f"optimize {d['controller']}: best of {len(d['starts'])} start(s)"
              + (" — INTERRUPTED" if oc.interrupted else ""))
    for c in ("", "cost J", "f3dB [Hz]", "rms [nm]", "‖T‖∞ [dB]", "‖S‖∞ [dB]", "|S(1 Hz)|"):
        t.add_column(c, justify="right")
    if before is not None:
        t.add_row("start", f"{oc.start_cost:.5g}", f"{before.f3db_hz:.2f}", f"{before.budget.rms_m['total'] * 1e9:.4f}",
                  f"{before.t_peak_db:.3f}", f"{before.s_peak_db:.3f}", f"{before.s_1hz:.2e}")
    t.add_row("tuned", f"{d['cost']:.5g}", f"{tuned.f3db_hz:.2f}", f"{tuned.budget.rms_m['total'] * 1e9:.4f}",
              f"{tuned.t_peak_db:.3f}", f"{tuned.s_peak_db:.3f}", f"{tuned.s_1hz:.2e}")
    console.print(t)
    console.print(f"{oc.nfev} evaluations in {oc.elapsed_s:.1f} s; results written to {dest}/")
    if oc.interrupted:
        console.print('[yellow]interrupted: the best point so far is written, marked "interrupted": true[/yellow]')
        return 130
    return 0
