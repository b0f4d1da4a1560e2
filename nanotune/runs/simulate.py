"""``nanotune simulate``: step and noise runs per controller against the budget; files and figures."""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

from nanotune.config.units import units_of
from nanotune.errors import ConfigError
from nanotune.kinds import build_controller
from nanotune.pipeline.system import analyse, build_system, require_model
from nanotune.report.terminal import simulate_tables
from nanotune.runs.common import Progress, SimulateData, select_controllers
from nanotune.runs.options import SimulateOptions
from nanotune.runs.result import CommandResult, FigureSpec, make_result, write_result
from nanotune.runs.simulate_move import move
from nanotune.runs.simulate_tracking import tracking
from nanotune.simulate.engine import sim_plant
from nanotune.simulate.noise_runs import TRANSIENT_S, controller_runs, controller_statistics

#: controllers simulated at once (threads: the work is in numpy's products and FFTs). Three at once on two cores
#: were no faster for the default run on the paper config (11.9-13.0 s against 11.6-12.9 s, 3 runs each,
#: alternating) and took 2.05-2.10 GB instead of 1.42 GB
SIMULATION_THREADS = 2

#: the largest simulation state (steps x realisations x sources) held in memory, in samples
MAX_SAMPLES = 400_000_000


def _check(loaded, system, options: SimulateOptions) -> None:
    if system.sampled.continuous:
        raise ConfigError("simulate runs the sampled controller: use analysis.domain hybrid or discrete",
                          loaded.file, "analysis.domain")
    if system.plant.Ts is not None:
        raise ConfigError("simulate needs a continuous plant model (it propagates the plant between samples)",
                          loaded.file, "plant.Ts")
    steps = (options.duration + TRANSIENT_S) / system.Ts
    need = steps * options.realizations * (len(system.sources) + 1) * (1 + options.oversample / 2)
    if need > MAX_SAMPLES:
        raise ConfigError(f"duration x realizations needs {need * 8 / 2**30:.1f} GiB of error samples (limit "
                          f"{MAX_SAMPLES * 8 / 2**30:.0f} GiB): shorten --duration or use fewer --realizations",
                          "--duration")


def _domain(cfg, domain: str):
    f2 = cfg.analysis.f2_hz
    upd = {"domain": domain}
    if domain == "discrete" and f2 is not None and f2 > cfg.f_nyquist_hz:
        upd["f2_hz"] = cfg.f_nyquist_hz  # the sampled error has no content above Nyquist
    return cfg.model_copy(update={"analysis": cfg.analysis.model_copy(update=upd)})


def _json(r, options: SimulateOptions) -> dict:
    return {**r.figures, "saturated": r.saturated_step or r.saturated_noise, "saturated_step": r.saturated_step,
            "saturated_noise": r.saturated_noise,
            # rms_sim_m / rms_deb_m: the sampled pair (aliases of rms_sim_sampled_m / rms_deb_sampled_m)
            "rms_sim_m": r.rms_sim_m, "rms_deb_m": r.rms_deb_m,
            "rms_sim_sampled_m": r.rms_sim_m, "rms_deb_sampled_m": r.rms_deb_m,
            "rms_sim_continuous_m": r.rms_sim_continuous_m or None, "rms_deb_continuous_m": r.rms_deb_continuous_m or None,
            "rms_sim_rel_uncertainty": r.rms_sim_rel_uncertainty,
            "rms_sim_continuous_rel_uncertainty": r.rms_sim_continuous_rel_uncertainty or None,
            "oversample": options.oversample, "duration_s": options.duration,
            "realizations": options.realizations, "effective_duration_s": options.duration * options.realizations,
            "step_m": options.step_m}


class _Stopped(Exception):
    """Raised inside a simulation thread once Ctrl-C asked the run to stop."""


def _simulate_side_by_side(jobs: list, system, sp, options: SimulateOptions, V_s: float,
                           progress: Progress | None) -> tuple[dict, bool]:
    """Simulate the controllers on up to :data:`SIMULATION_THREADS` threads (the products and FFTs release the GIL).

    Each controller is two tasks: its runs (the engine), then their statistics (the Welch PSDs). Every
    controller's runs go first, the statistics after, so that the threads stay evenly loaded to the end:
    three controllers on two threads end with the short statistics on both threads, not with the last
    runs alone (default run of the paper config: its tasks ended 1.5 s sooner than with each run's
    statistics before the next runs).

    Returns the finished simulations in the controllers' order and whether Ctrl-C stopped the rest; a
    Ctrl-C before any finished is raised again. Runs finished when Ctrl-C came get their statistics.
    """
    stop = threading.Event()
    lock = threading.Lock()

    def runs_of(name, ctrl, a, sampled):
        def report(k, n):
            if stop.is_set():
                raise _Stopped
            if progress:
                with lock:
                    progress(name, k, n)

        return controller_runs(system, sp, ctrl, a, name, options.duration, options.step_m, options.seed,
                               options.realizations, V_s, report, options.oversample, sampled, options.step_window)

    def statistics(runs):
        return controller_statistics(system, runs, options.realizations, options.oversample, options.step_m)

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    workers = max(1, min(len(jobs), SIMULATION_THREADS, cores))
    pool = ThreadPoolExecutor(workers, thread_name_prefix="nanotune-simulate")
    # the largest controller first (with the plant's states and the columns, which all share, its states
    # set the work), so that the last one to run alone is a small one
    tasks = _Tasks(pool, workers, runs_of, statistics, sorted(jobs, key=lambda job: -job[1].n))
    try:
        tasks.run()
    except KeyboardInterrupt:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        done = tasks.salvage()
        if not done:
            raise
        return {job[0]: done[job[0]] for job in jobs if job[0] in done}, True
    finally:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
    return {job[0]: tasks.done[job[0]] for job in jobs}, False


class _Tasks:
    """The controllers' runs and statistics on a pool: every run first, a finished run's statistics after."""

    def __init__(self, pool, workers: int, runs_of, statistics, waiting: list):
        self.pool, self.workers, self.runs_of, self.statistics = pool, workers, runs_of, statistics
        self.waiting = list(waiting)
        self.ready: list = []  # finished runs whose statistics are still to be computed
        self.running: dict = {}  # future -> (kind, controller)
        self.records: dict = {}
        self.done: dict = {}

    def _fill(self) -> None:
        while len(self.running) < self.workers and (self.ready or self.waiting):
            if self.waiting:
                job = self.waiting.pop(0)
                self.running[self.pool.submit(self.runs_of, *job)] = ("runs", job[0])
            else:
                runs = self.ready.pop(0)
                self.running[self.pool.submit(self.statistics, runs)] = ("statistics", runs.name)

    def _keep(self, kind: str, name: str, result) -> None:
        if kind == "runs":
            self.records[name] = result
            self.ready.append(result)
        else:
            self.done[name] = result
            self.records.pop(name, None)  # its records (hundreds of MB) are no longer needed

    def run(self) -> None:
        """Run every task; a task's exception (or Ctrl-C while waiting) is raised."""
        self._fill()
        while self.running:
            finished, _ = wait(self.running, return_when=FIRST_COMPLETED)
            for fut in finished:
                self._keep(*self.running.pop(fut), fut.result())
            self._fill()

    def salvage(self) -> dict:
        """After the pool stopped: the finished simulations, with the statistics of runs that had finished."""
        for fut, (kind, name) in self.running.items():
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                self._keep(kind, name, fut.result())
        for name, runs in self.records.items():
            if name not in self.done:
                self.done[name] = self.statistics(runs)
        return self.done


def _simulate_tables(result) -> list:
    d = result.data
    return simulate_tables(result.document, (d.system.f1_hz, d.system.f2_hz), result.units)


def simulate(loaded, options: SimulateOptions, progress: Progress | None = None) -> CommandResult:
    """``simulate`` (computes; :func:`~nanotune.runs.result.write_result` writes).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : SimulateOptions
        Controllers, duration, realisations, step, seed (or a periodic reference: :func:`tracking`).
    progress : callable, optional
        ``progress(controller, done_steps, total_steps)``.

    Returns
    -------
    CommandResult
        ``simulate.json`` and the step, histogram and cumulative figures; ``interrupted`` when Ctrl-C
        stopped it after at least one controller (the finished ones are the result).
    """
    if options.reference == "move":  # the config's move, its feedforward and the noise
        return move(loaded, options, progress=progress)
    if options.reference is not None:  # a periodic reference instead of the step and noise runs
        return tracking(loaded, options, progress=progress)
    # the step and noise runs check the noise budget: a move's row is --reference move's
    cfg = loaded.config.model_copy(update={"reference": None})
    notes: list[str] = []
    names = select_controllers(cfg, options.controller, loaded.file, notes)
    system = build_system(cfg)
    require_model(system, "simulate")
    _check(loaded, system, options)
    sp = sim_plant(system.sampled)
    V_s = cfg.plant.V_s if cfg.plant.V_s is not None else float("inf")
    # the two budgets the two simulated errors compare with: continuous (hybrid) and sampled (discrete)
    hybrid = system if cfg.analysis.domain == "hybrid" else build_system(_domain(cfg, "hybrid"))
    discrete = system if cfg.analysis.domain == "discrete" else build_system(_domain(cfg, "discrete"))
    runs, interrupted = {}, False
    t0 = time.perf_counter()
    try:
        jobs = []  # designed and analysed here, in order; simulated side by side below
        for name in names:
            ctrl = build_controller(cfg.controllers[name], system.plant, system.Ts)
            a = analyse(hybrid, ctrl, name)
            sampled = analyse(discrete, ctrl, name, refine=False).budget.rms_m
            jobs.append((name, ctrl, a, sampled))
        runs, interrupted = _simulate_side_by_side(jobs, hybrid, sp, options, V_s, progress)
    except KeyboardInterrupt:
        if not runs:
            raise
        interrupted = True
    units = units_of(cfg)
    doc = {"controllers": {n: _json(r, options) for n, r in runs.items()}, "band_hz": [system.f1_hz, system.f2_hz],
           "seed": options.seed, "Ts": system.Ts, "transient_discarded_s": TRANSIENT_S, "interrupted": interrupted,
           "units": {"position": units.position, "input": units.input},
           "elapsed_s": time.perf_counter() - t0}
    u_label = (system.plant.inputs or ("u [V]",))[0]
    S = "nanotune.report.simplots:"
    figures = (FigureSpec("position_histogram.png", S + "plot_histograms", (runs, system.Ts, units)),
               FigureSpec("step_response.png", S + "plot_steps", (runs, system.Ts, u_label, units)),
               FigureSpec("cumulative_sim_vs_budget.png", S + "plot_sim_vs_budget", (runs, system)))
    msgs = tuple(notes) + tuple(f"DISAGREE {m}" for r in runs.values() for m in r.disagreements())
    return make_result("simulate", doc, "simulate.json", status="interrupted" if interrupted else "ok", messages=msgs,
                       data=SimulateData(runs, hybrid), figures=figures, tables=_simulate_tables, loaded=loaded,
                       resolved=False, units=units)


def simulate_into(loaded, options: SimulateOptions, folder: Path, *, progress: Progress | None = None) -> CommandResult:
    """:func:`simulate`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(simulate(loaded, options, progress), folder)
