"""The ``nanotune`` command line (Typer): thin wrappers over :mod:`nanotune.runs`.

This is the only module that prints, picks the matplotlib backend and exits.
Each command loads the config, builds its typed options
(:mod:`nanotune.runs.options`), runs into an atomic results folder and renders
the outcome; the outcome's status maps to the exit code (``ok`` 0, ``failed``
1, ``interrupted`` 130). Bad input gives one line
``error: FILE:LINE:COL: key.path: what was expected (got X)`` on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Annotated, Optional

import typer
from pydantic import ValidationError
from rich.console import Console
from rich.live import Live
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from nanotune import __version__
from nanotune.errors import ConfigError, NanotuneError
from nanotune.parallel.cluster import scheduler_address
from nanotune.parallel.pool import pin_blas
from nanotune.report.html import write_report

EXIT = {"ok": 0, "failed": 1, "interrupted": 130}

app = typer.Typer(add_completion=True, no_args_is_help=True, rich_markup_mode=None, pretty_exceptions_enable=False,
                  help="Tune nanopositioning controllers and prove their rms error, source by source.")
console = Console(width=None if sys.stdout.isatty() else 140, highlight=False)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)

ConfigArg = Annotated[Path, typer.Argument(help="YAML config file.", show_default=False)]
SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="Override key.path=VALUE (YAML value); repeatable.")]
CtrlOpt = Annotated[Optional[list[str]], typer.Option("--controller", help="Controller name; repeatable (default all).")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Random seed (>= 0).")]
SchedulerOpt = Annotated[Optional[str], typer.Option(
    "--scheduler", help="Dask scheduler address (default: $DASK_SCHEDULER_ADDRESS; local pool if unset).")]


def _out(default: str):
    return Annotated[Optional[Path], typer.Option("--out", help=f"Results folder (default {default}).")]


def _version(value: bool) -> None:
    if value:
        console.print(f"nanotune {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="Print the version and exit.")] = False) -> None:
    """nanotune: controller tuning and dynamic error budgets for nanopositioning stages."""


def _error(msg: str) -> None:
    err_console.print(f"error: {' '.join(str(msg).split())}", markup=False)


def guarded(fn):
    """Run a command: nanotune errors and OS errors become one line and exit 2, Ctrl-C exit 130."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except NanotuneError as exc:
            _error(exc)
            raise typer.Exit(2) from None
        except OSError as exc:
            _error(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(130) from None
    return wrapper


def make_options(command: str, **values):
    """The typed options of a command from its flags (a bad value names its ``--flag``)."""
    from nanotune.runs.options import OPTIONS

    try:
        return OPTIONS[command](**{k: v for k, v in values.items() if v is not None})
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        flag = f"--{str(e['loc'][0]).replace('_', '-')}" if e["loc"] else "options"
        raise ConfigError(e["msg"].removeprefix("Value error, "), flag) from None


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
        self.rows: dict = {i: None for i in range(starts)}
        self.t0 = time.perf_counter()
        self.live = Live(self, console=console, refresh_per_second=4, transient=False)
        self.heartbeat = Heartbeat(self._lines) if not console.is_terminal else None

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
        for c in ("start", "iteration", "cost J", "f3dB [Hz]", "rms [nm]", "PM min [deg]", "modulus"):
            t.add_column(escape(c), justify="right")
        for i, r in self.rows.items():
            if r is None:
                t.add_row(str(i), "…", "", "", "", "", "")
            else:
                t.add_row(str(i), str(r[0]), f"{r[1]:.5g}", f"{r[2]:.2f}", f"{r[3] * 1e9:.4f}", f"{r[4]:.1f}",
                          f"{r[5]:.3f}")
        return t


def _run(command: str, config: Path, set_: list[str] | None, out: Path | None, options, display=None):
    """Load, run into an atomic results folder, return the outcome and the folder."""
    from nanotune.config import load_config
    from nanotune.io.results import out_dir, results_folder
    from nanotune.runs import budget, export, fit, optimize, robust, simulate

    runs = {"budget": budget.budget_into, "optimize": optimize.optimize_into, "fit": fit.fit_into,
            "simulate": simulate.simulate_into, "robust": robust.robust_into, "export": export.export_into}
    loaded = load_config(config, set_ or [])
    dest = out_dir(config, out, command)
    display = display or RichProgress()
    notes: list[str] = []
    with results_folder(dest, command, protected=(config,), notes=notes) as tmp, display as progress:
        outcome = runs[command](loaded, options, tmp, progress=progress)
        write_report(tmp, command, outcome.doc)
    return dataclasses.replace(outcome, messages=outcome.messages + tuple(notes)), dest


def _finish(outcome, dest: Path) -> None:
    for m in outcome.messages:
        style = "red" if m.startswith(("UNMET", "DISAGREE")) or "UNSTABLE" in m else "yellow"
        console.print(m, style=style, markup=False)
    console.print(f"results written to {dest}/", markup=False)
    if outcome.status == "interrupted":
        console.print('interrupted: the best result so far is written, marked "interrupted": true', style="yellow")
    raise typer.Exit(EXIT[outcome.status])


@app.command()
@guarded
def budget(config: ConfigArg, controller: CtrlOpt = None, set_: SetOpt = None,
           out: _out("results/<config stem>/") = None) -> None:
    """Dynamic error budget of one or several controllers, side by side."""
    from nanotune.report.terminal import budget_table, margins_table

    outcome, dest = _run("budget", config, set_, out, make_options("budget", controller=controller))
    analyses, system = outcome.result
    console.print(budget_table(analyses, [s.name for s in system.sources]))
    console.print(margins_table(analyses))
    _finish(outcome, dest)


@app.command()
@guarded
def optimize(
    config: ConfigArg,
    controller: Annotated[Optional[str], typer.Option("--controller", help="Controller to tune (default: the "
                                                                            "first lqg_i).")] = None,
    starts: Annotated[int, typer.Option("--starts", help="Number of starts (config's + Sobol points).")] = 1,
    seed: SeedOpt = 0,
    workers: Annotated[int, typer.Option("--workers", help="Parallel processes for the starts.")] = 1,
    max_iter: Annotated[int, typer.Option("--max-iter", help="Iteration limit per start.")] = 500,
    strict: Annotated[bool, typer.Option("--strict", help="Exit 1 when a target is not met.")] = False,
    gradient: Annotated[str, typer.Option("--gradient", help="exact (the cost's exact gradient) | fd (finite "
                                                             "differences throughout).")] = "exact",
    scheduler: SchedulerOpt = None,
    set_: SetOpt = None,
    out: _out("results/<config stem>_optimize/") = None,
) -> None:
    """Tune LQG+I weights (or any controller's {value, vary} parameters) against the DEB or flatness cost."""
    from nanotune.report.terminal import optimize_table

    opts = make_options("optimize", controller=controller, starts=starts, seed=seed, workers=workers,
                        max_iter=max_iter, strict=strict, gradient=gradient, scheduler=scheduler_address(scheduler))
    outcome, dest = _run("optimize", config, set_, out, opts, OptimizeLive(opts.starts))
    tuned, before, start_cost, nfev, elapsed = outcome.result
    console.print(optimize_table(outcome.doc, tuned, before, start_cost))
    console.print(f"{nfev} evaluations in {elapsed:.1f} s", markup=False)
    _finish(outcome, dest)


@app.command()
@guarded
def fit(
    config: ConfigArg,
    current: Annotated[Optional[Path], typer.Option("--current", help="FRF CSV of u_pwm -> i_vca (A/V).")] = None,
    position: Annotated[Optional[Path], typer.Option("--position", help="FRF CSV of u_pwm -> x (m/V).")] = None,
    model: Annotated[Optional[str], typer.Option(
        "--model", help="eddy_current | constant_inductance | vca_only | both (default: fit.model).")] = None,
    starts: Annotated[int, typer.Option("--starts", help="Number of starts.")] = 1,
    seed: SeedOpt = 0,
    strict: Annotated[bool, typer.Option("--strict", help="Exit 1 on any identifiability warning.")] = False,
    set_: SetOpt = None,
    out: _out("results/<config stem>_fit/") = None,
) -> None:
    """Identify amplifier and VCA parameters from measured FRF CSVs."""
    from nanotune.report.terminal import fit_table

    opts = make_options("fit", current=str(current) if current else None, position=str(position) if position else None,
                        model=model, starts=starts, seed=seed, strict=strict)
    outcome, dest = _run("fit", config, set_, out, opts)
    for m, r in outcome.result.items():
        console.print(fit_table(r, m))
    if outcome.status == "failed":
        console.print("--strict: identifiability warnings", style="red")
    _finish(outcome, dest)


@app.command()
@guarded
def simulate(
    config: ConfigArg,
    controller: CtrlOpt = None,
    duration: Annotated[float, typer.Option("--duration", help="Noise record per realisation, s.")] = 5.0,
    realizations: Annotated[int, typer.Option("--realizations", help="Independent noise realisations.")] = 12,
    step_m: Annotated[float, typer.Option("--step-m", help="Reference step, m.")] = 10e-9,
    oversample: Annotated[int, typer.Option("--oversample", help="Instants per sample period of the continuous "
                                                                  "error (1: only the sampled error).")] = 8,
    step_window: Annotated[Optional[float], typer.Option("--step-window", help="Step run after the step, s "
                                                                                "(default: 20 / bandwidth).")] = None,
    reference: Annotated[Optional[str], typer.Option(
        "--reference", help="Track a periodic reference instead: triangle, sine or a CSV of one period.")] = None,
    f_p: Annotated[Optional[float], typer.Option("--f-p", help="Its fundamental frequency, Hz (default: the "
                                                                "repetitive controller's).")] = None,
    amplitude: Annotated[float, typer.Option("--amplitude", help="Its amplitude, m.")] = 1e-6,
    smooth: Annotated[float, typer.Option("--smooth", help="Triangle: fraction of each period smoothed.")] = 0.1,
    periods: Annotated[int, typer.Option("--periods", help="Periods to simulate (the last: steady state).")] = 30,
    seed: SeedOpt = 0,
    set_: SetOpt = None,
    out: _out("results/<config stem>_simulate/") = None,
) -> None:
    """Time-domain step and noise runs of the sampled loop checked against the budget, or tracking (--reference)."""
    from nanotune.report.terminal import simulate_tables, tracking_table

    opts = make_options("simulate", controller=controller, duration=duration, realizations=realizations,
                        step_m=step_m, seed=seed, oversample=oversample, step_window=step_window,
                        reference=reference, f_p=f_p, amplitude=amplitude, smooth=smooth, periods=periods)
    outcome, dest = _run("simulate", config, set_, out, opts)
    if reference is not None:
        console.print(tracking_table(outcome.doc))
        _finish(outcome, dest)
        return
    _, system = outcome.result
    for t in simulate_tables(outcome.doc, (system.f1_hz, system.f2_hz)):
        console.print(t)
    _finish(outcome, dest)


@app.command()
@guarded
def robust(
    config: ConfigArg,
    controller: Annotated[Optional[str], typer.Option("--controller", help="Controller (default: the first).")] = None,
    samples: Annotated[Optional[int], typer.Option("--samples", help="Drawn plants (default 100).")] = None,
    spread: Annotated[Optional[float], typer.Option("--spread", help="Relative half-width of the draw (default "
                                                                     "0.15).")] = None,
    parameter: Annotated[Optional[list[str]], typer.Option(
        "--parameter", help="Plant parameter to vary; repeatable (default: all physical ones).")] = None,
    seed: SeedOpt = 0,
    workers: Annotated[int, typer.Option("--workers", help="Parallel processes.")] = 1,
    scheduler: SchedulerOpt = None,
    min_stable: Annotated[float, typer.Option("--min-stable", help="Exit 1 below this stable fraction.")] = 0.95,
    set_: SetOpt = None,
    out: _out("results/<config stem>_robust/") = None,
) -> None:
    """Monte-Carlo robustness: the nominal controller on plants drawn within +-spread."""
    from nanotune.report.terminal import robust_table

    opts = make_options("robust", controller=controller, samples=samples, spread=spread, parameters=parameter,
                        seed=seed, workers=workers, min_stable=min_stable, scheduler=scheduler_address(scheduler))
    outcome, dest = _run("robust", config, set_, out, opts)
    r = outcome.result
    console.print(robust_table(r))
    d = Table(title="what drives instability: rank correlation of each drawn value with the spectral radius")
    for c in ("parameter", "rank correlation"):
        d.add_column(c, justify="right")
    for x in r.drivers()[:8]:
        d.add_row(escape(x["parameter"]), f"{x['rank_correlation']:+.3f}")
    console.print(d)
    console.print(f"least stable sample #{r.worst['index']}: spectral radius {r.worst['spectral_radius']:.6f}",
                  markup=False)
    _finish(outcome, dest)


@app.command()
@guarded
def export(
    config: ConfigArg,
    controller: CtrlOpt = None,
    precision: Annotated[str, typer.Option(
        "--precision", help="double | float: the C code's scalar type nanotune_NAME_real.")] = "double",
    check: Annotated[bool, typer.Option("--check", help="Compile the C (cc), replay a recorded run and compare.")] = False,
    set_: SetOpt = None,
    out: _out("results/<config stem>_export/") = None,
) -> None:
    """The tuned controllers as C99 code, controller.json and .mat for the real-time target."""
    opts = make_options("export", controller=controller, precision=precision, check=check)
    outcome, dest = _run("export", config, set_, out, opts)
    t = Table(title="exported controllers")
    for c in ("controller", "states", "realization", "cond.", "double err", "float err", "ρ float", "stable float"):
        t.add_column(escape(c), justify="right")
    for name, e in outcome.result.items():
        ck = e.get("check") or {}
        nx = str(e["nx"]) + (f" + RC {e['repetitive_states']}" if e.get("repetitive_states") else "")
        t.add_row(escape(name), nx, e["realization"], f"{e['condition_number']:.3g}",
                  f"{ck['max_rel_err_double']:.2e}" if ck else "—", f"{ck['max_rel_err_float']:.2e}" if ck else "—",
                  f"{ck['spectral_radius_float']:.6f}" if ck else "—",
                  ("yes" if ck["stable_float"] else "NO") if ck else "—")
    console.print(t)
    _finish(outcome, dest)


@app.command()
@guarded
def init(
    kind: Annotated[str, typer.Argument(help="vca_stage | transfer_function | state_space", show_default=False)],
    out: Annotated[Optional[Path], typer.Option("--out", help="File to write (default: print the config).")] = None,
) -> None:
    """A commented starter config for a plant kind, with every key and its unit; it runs budget as it is."""
    from nanotune.config.templates import TEMPLATES

    if kind not in TEMPLATES:
        raise ConfigError(f"unknown plant kind {kind!r} (expected one of: {', '.join(TEMPLATES)})", "init")
    if out is None:
        console.print(TEMPLATES[kind], markup=False, highlight=False, end="")
        return
    if out.exists():
        raise ConfigError(f"{out} exists: nanotune init does not overwrite files", "--out")
    out.write_text(TEMPLATES[kind], encoding="utf-8")
    console.print(f"wrote {out}; run: nanotune budget {out}", markup=False)


@app.command()
@guarded
def describe(
    config: ConfigArg,
    bryson: Annotated[Optional[Path], typer.Option("--bryson", help="YAML of maximum values (states, integrator, "
                                                                   "u_max): Bryson's-rule q and R.")] = None,
    write: Annotated[Optional[Path], typer.Option("--write", help="With --bryson: write the config with the "
                                                                  "weights to this file.")] = None,
    controller: Annotated[Optional[str], typer.Option("--controller", help="The lqg_i for --bryson.")] = None,
    set_: SetOpt = None,
) -> None:
    """The plant: states in the order the LQG weights use (with units), inputs, outputs, poles, zeros, DC gains."""
    from nanotune.config import load_config
    from nanotune.config.yamlio import read_yaml_mapping
    from nanotune.io.results import write_yaml
    from nanotune.pipeline.system import portable_data
    from nanotune.runs.describe import bryson_weights, describe_config, design_models

    loaded = load_config(config, set_ or [])
    if bryson is not None:
        mx, _ = read_yaml_mapping(bryson)
        name, w = bryson_weights(loaded, mx, controller)
        console.print(f"Bryson's rule for {name}: q = {w['q']}, R = {w['R']:.6g}", markup=False)
        if write is not None:
            if write.exists():
                raise ConfigError(f"{write} exists: --write does not overwrite files", "--write")
            data = portable_data(loaded)
            data["controllers"][name] = {**data["controllers"][name], "q": w["q"], "R": w["R"]}
            write_yaml(write, data)
            console.print(f"wrote {write}", markup=False)
        return
    d = describe_config(loaded)
    t = Table(title=f"{escape(loaded.config.plant.kind)} plant: {len(d.states)} states"
              + (" (discrete, z)" if d.discrete else ""))
    for c in ("#", "state [unit]"):
        t.add_column(c)
    for i, s in enumerate(d.states):
        t.add_row(str(i), escape(s))
    console.print(t)
    console.print(f"input: {', '.join(d.inputs)}; outputs: {', '.join(d.outputs)}", markup=False)
    w = Table(title="lqg_i weights: what each entry weighs")
    for c in ("key", "weighs", "unit"):
        w.add_column(c)
    for key, what, unit in d.weights(len(d.outputs)):
        w.add_row(key, escape(what), escape(unit))
    console.print(w)
    p = Table(title="open-loop poles and the zeros of each output")
    for c in ("", "value", "f [Hz]", "damping ζ"):
        p.add_column(c, justify="right")
    for label, roots in (("pole", d.poles), *[(f"zero of {o}", z) for o, z in zip(d.outputs, d.zeros, strict=True)]):
        for r in roots:
            p.add_row(escape(label), f"{r.value:.6g}", f"{r.f_hz:.6g}", f"{r.zeta:.4g}")
    console.print(p)
    console.print("DC gains: " + ", ".join(f"{o}: {g:.6g}" for o, g in zip(d.outputs, d.dc_gains, strict=True))
                  + " per input unit", markup=False)
    for m in design_models(loaded):
        t = Table(title=f"{escape(m['name'])} ({m['kind']}): Q and W weigh these {m['order']} design-model states")
        for c in ("#", "state"):
            t.add_column(c)
        for i, s in enumerate(m["states"]):
            t.add_row(str(i), escape(s))
        console.print(t)
        if m["hsv"] is not None:
            console.print(f"balanced truncation of the plant: H-infinity error at most {m['error_bound']:.4g} "
                          "(output per input unit)", markup=False)


@app.command()
@guarded
def compare(
    results: Annotated[list[Path], typer.Argument(help="Results folders (or budget.json files).", show_default=False)],
    out: _out("results/compare/") = None,
) -> None:
    """Every controller of several budget results side by side, with differences and overlaid |S|, |T|, PSDs."""
    from nanotune.io.results import results_folder
    from nanotune.runs.compare import compare_into

    dest = out if out is not None else Path("results") / "compare"
    notes: list[str] = []
    with results_folder(dest, "compare", protected=tuple(results), notes=notes) as tmp:
        outcome = compare_into(list(results), tmp)
        write_report(tmp, "compare", outcome.doc)
    outcome = dataclasses.replace(outcome, messages=outcome.messages + tuple(notes))
    t = Table(title="budget results side by side (differences against the first result)")
    for c in ("result", "controller", "f3dB [Hz]", "Δ f3dB [Hz]", "‖T‖∞ [dB]", "‖S‖∞ [dB]", "modulus",
              "rms [nm]", "Δ rms [%]"):
        t.add_column(escape(c), justify="left" if c in ("result", "controller") else "right")

    def fmt(v, spec, scale=1.0):
        return "—" if v is None else format(v * scale, spec)

    for r in outcome.result:
        d = r["diff"]
        t.add_row(escape(Path(r["result"]).name), escape(r["controller"]), fmt(r["f3db_hz"], ".1f"),
                  fmt(d.get("f3db_hz"), "+.1f"), fmt(r["t_peak_db"], ".2f"), fmt(r["s_peak_db"], ".2f"),
                  fmt(r["modulus_margin"], ".3f"), fmt(r["rms_total_m"], ".4g", 1e9),
                  fmt(d.get("rms_total_rel"), "+.1f", 100))
    console.print(t)
    _finish(outcome, dest)


encoder_app = typer.Typer(no_args_is_help=True, help="Incremental-encoder quadrature signals (Heydemann).")
app.add_typer(encoder_app, name="encoder")


@encoder_app.command("fit")
@guarded
def encoder_fit(
    signals: Annotated[Path, typer.Argument(help="CSV with columns a, b (and position_m or time_s).",
                                            show_default=False)],
    period_m: Annotated[float, typer.Option("--period-m", help="Signal period of the scale, m.")] = 4e-6,
    out: _out("results/<signals stem>_encoder/") = None,
) -> None:
    """Fit Heydemann's model to A/B samples: offsets, amplitudes, quadrature error; the periodic error."""
    from nanotune.io.results import out_dir, results_folder
    from nanotune.runs.encoder import encoder_into

    dest = out_dir(signals, out, "encoder")
    notes: list[str] = []
    with results_folder(dest, "encoder", protected=(signals,), notes=notes) as tmp:
        outcome = encoder_into(signals, period_m, tmp)
        write_report(tmp, "encoder", outcome.doc)
    outcome = dataclasses.replace(outcome, messages=outcome.messages + tuple(notes))
    d = outcome.doc
    t = Table(title=f"Heydemann fit of {escape(str(signals))}: {d['samples']} samples, residual {d['residual_rms']:.3g}")
    for c in ("parameter", "value", "± stderr"):
        t.add_column(c, justify="right")
    for k in ("a", "b", "phase_rad", "offset_a", "offset_b"):
        t.add_row(k, f"{d[k]['value']:.6g}", f"{d[k]['stderr']:.3g}")
    console.print(t)
    if d["harmonics_before_m"] is not None:
        h = Table(title=f"periodic error against {d['reference']} [nm]")
        for c in ("harmonic", "uncorrected", "corrected"):
            h.add_column(c, justify="right")
        for i, n in enumerate(d["harmonics"]):
            after = d["harmonics_after_m"]
            h.add_row(str(n), f"{d['harmonics_before_m'][i] * 1e9:.4g}",
                      "—" if after is None else f"{after[i] * 1e9:.4g}")
        console.print(h)
    _finish(outcome, dest)


@app.command()
@guarded
def sweep(
    sweep_file: Annotated[Path, typer.Argument(help="Sweep YAML file.", show_default=False)],
    workers: Annotated[Optional[int], typer.Option("--workers", help="Local processes (default: cores).")] = None,
    scheduler: SchedulerOpt = None,
    resume: Annotated[bool, typer.Option("--resume", help="Skip jobs already complete with the same hash.")] = False,
    max_jobs: Annotated[int, typer.Option("--max-jobs", help="Refuse a sweep with more jobs than this.")] = 10_000,
    out: _out("results/<sweep stem>/") = None,
) -> None:
    """Run a family of budget / optimize / fit / simulate / robust / export jobs locally or on a Dask cluster."""
    from nanotune.sweep.session import run_sweep

    if workers is not None and not 1 <= workers <= 256:
        raise ConfigError(f"expected 1 to 256 processes (got {workers})", "--workers")
    if max_jobs < 1:
        raise ConfigError(f"expected at least 1 (got {max_jobs})", "--max-jobs")
    rows, dest, interrupted = run_sweep(sweep_file, workers, scheduler, resume, out, RichProgress(), max_jobs)
    n_ok = sum(r["status"] == "ok" for r in rows)
    resumed = sum(bool(r.get("resumed")) for r in rows)
    console.print(f"{n_ok}/{len(rows)} jobs ok" + (f", {resumed} resumed" if resumed else "")
                  + f"; summary in {dest}/summary.csv", markup=False)
    for r in rows:
        if r["status"] != "ok":
            why = r.get("message") or ", ".join(f"{k} = {v['value']}" for k, v in r.get("requirements", {}).items()
                                                if not v.get("ok"))
            console.print(f"{r['job']} {r['status']}: {why}", style="yellow" if r["status"] == "failed-requirement"
                          else "red", markup=False)
    summary = json.loads((dest / "summary.json").read_text(encoding="utf-8"))
    best, gate = summary.get("best"), summary.get("gate", True)
    if best is not None:
        where = ", ".join(f"{k} = {v}" for k, v in best["overrides"].items())
        console.print(f"best ({best['goal']} {best['key']}): {best['job']}, {best['value']:.6g}"
                      + (f" at {where}" if where else ""), style="bold", markup=False)
    elif "best" in summary:
        console.print("best: no job meets every requirement", style="red", markup=False)
    failed = sum(r["status"] != "ok" and (gate or r["status"] != "failed-requirement") for r in rows)
    raise typer.Exit(130 if interrupted else 0 if failed == 0 else 1)


def _terminate(signum, frame):
    raise KeyboardInterrupt


def main() -> None:
    """Console-script entry point: one-line usage errors, SIGTERM handled like Ctrl-C (results folders cleaned)."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    pin_blas()  # small matrices: a second BLAS thread gains nothing and, under load, costs up to 1000x
    # numerical warnings are the library's business (tests treat nanotune's own as errors); a user sees results
    # or a one-line error, not warnings printed before it
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        code = app(prog_name="nanotune", standalone_mode=False)
    except KeyboardInterrupt:
        err_console.print("interrupted", markup=False)
        code = 130
    except Exception as exc:  # noqa: BLE001 - click's exceptions (Typer may vendor its own click): by interface
        code = _click_exit(exc)
    sys.exit(code if isinstance(code, int) else 0)


def _click_exit(exc: Exception) -> int:
    """The exit status of a command-line parsing exception (re-raised when it is none)."""
    name = type(exc).__name__
    if name == "NoArgsIsHelpError":  # "nanotune" alone: the help
        console.print(exc.format_message(), markup=False)
        return 0
    if name == "Abort":
        err_console.print("interrupted", markup=False)
        return 130
    if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):  # a usage error: one line
        _error(exc.format_message())
        return 2
    raise exc


if __name__ == "__main__":  # pragma: no cover
    main()
