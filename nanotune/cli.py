"""The ``nanotune`` command line (Typer). Thin wrappers over the library.

This is the only module that prints errors and exits: bad input gives one
line ``FILE:LINE:COL: key.path: what was expected (got X)`` on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console

from nanotune.errors import ConfigError, NanotuneError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Tune nanopositioning controllers and prove their rms error, source by source.")
console = Console(width=None if sys.stdout.isatty() else 140)
err_console = Console(stderr=True)

ConfigArg = Annotated[Path, typer.Argument(help="YAML config file.", show_default=False)]
SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="Override key.path=VALUE (YAML value); repeatable.")]
OutOpt = Annotated[Optional[Path], typer.Option("--out", help="Results folder (default results/<config stem>/).")]
CtrlOpt = Annotated[Optional[list[str]], typer.Option("--controller", help="Controller name; repeatable (default all).")]


def _version(value: bool) -> None:
    if value:
        import nanotune

        console.print(f"nanotune {nanotune.__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="Print the version and exit.")] = False) -> None:
    """nanotune: controller tuning and dynamic error budgets for nanopositioning stages."""


def guarded(fn):
    """Run a command, turning nanotune errors into one line and exit status 2."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except NanotuneError as exc:
            err_console.print(f"error: {exc}", markup=False, highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(130) from None
    return wrapper


def out_dir(config: Path, out: Path | None, suffix: str = "") -> Path:
    """Results folder: ``--out`` or ``results/<config file stem><suffix>/``."""
    return out if out is not None else Path("results") / f"{config.stem}{suffix}"


def check_names(cfg, names: list[str] | None, file: str) -> list[str]:
    """Validate ``--controller`` names against the config."""
    if not names:
        return list(cfg.controllers)
    have = list(cfg.controllers)
    for n in names:
        if n not in cfg.controllers:
            raise ConfigError(f"unknown controller {n!r} (have: {', '.join(have)})", file, "controllers")
    return list(dict.fromkeys(names))


@app.command()
@guarded
def budget(config: ConfigArg, controller: CtrlOpt = None, set_: SetOpt = None, out: OutOpt = None) -> None:
    """Dynamic error budget of one or several controllers, side by side."""
    from nanotune.config import load_config
    from nanotune.io.results import atomic_folder
    from nanotune.report.bundle import budget_into
    from nanotune.report.tables import budget_table, margins_table

    loaded = load_config(config, set_ or [])
    names = check_names(loaded.config, controller, str(config))
    dest = out_dir(config, out)
    with atomic_folder(dest) as tmp:
        analyses, system = budget_into(loaded, names, tmp, str(config))
    console.print(budget_table(analyses, [s.name for s in system.sources]))
    console.print(margins_table(analyses))
    console.print(f"results written to {dest}/")


@app.command()
@guarded
def optimize(
    config: ConfigArg,
    controller: Annotated[Optional[str], typer.Option("--controller", help="lqg_i controller (default: the first).")] = None,
    starts: Annotated[int, typer.Option("--starts", min=1, help="Number of starts (config's + Sobol points).")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the extra starts.")] = 0,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Parallel processes for the starts.")] = 1,
    max_iter: Annotated[int, typer.Option("--max-iter", min=1, help="Iteration limit per start.")] = 500,
    set_: SetOpt = None,
    out: OutOpt = None,
) -> None:
    """Tune LQG+I weights (or any controller's {value, vary} parameters) against the DEB or flatness cost."""
    from nanotune.optimize.session import run_optimize

    code = run_optimize(config, controller, starts, seed, workers, max_iter, set_ or [], out, console)
    raise typer.Exit(code)


@app.command()
@guarded
def fit(
    config: ConfigArg,
    current: Annotated[Optional[Path], typer.Option("--current", help="FRF CSV of u_pwm -> i_vca (A/V).")] = None,
    position: Annotated[Optional[Path], typer.Option("--position", help="FRF CSV of u_pwm -> x (m/V).")] = None,
    model: Annotated[Optional[str], typer.Option(
        "--model", help="eddy_current | constant_inductance | vca_only | both (default: fit.model).")] = None,
    starts: Annotated[int, typer.Option("--starts", min=1, help="Number of starts.")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the extra starts.")] = 0,
    strict: Annotated[bool, typer.Option("--strict", help="Exit 1 on any identifiability warning.")] = False,
    set_: SetOpt = None,
    out: OutOpt = None,
) -> None:
    """Identify amplifier and VCA parameters from measured FRF CSVs."""
    from nanotune.fit.session import run_fit

    if model is not None and model not in ("eddy_current", "constant_inductance", "vca_only", "both"):
        raise ConfigError(f"--model must be eddy_current, constant_inductance, vca_only or both (got {model!r})",
                          "--model")
    code = run_fit(config, current, position, model, starts, seed, strict, set_ or [], out, console)
    raise typer.Exit(code)


@app.command()
@guarded
def simulate(
    config: ConfigArg,
    controller: CtrlOpt = None,
    duration: Annotated[float, typer.Option("--duration", min=0.01, help="Noise record per realisation, s.")] = 5.0,
    realizations: Annotated[int, typer.Option("--realizations", min=1, help="Independent noise realisations.")] = 12,
    step_m: Annotated[float, typer.Option("--step-m", help="Reference step, m.")] = 10e-9,
    seed: Annotated[int, typer.Option("--seed", help="Noise seed.")] = 0,
    set_: SetOpt = None,
    out: OutOpt = None,
) -> None:
    """Time-domain step and noise runs of the sampled loop, checked against the budget."""
    from nanotune.simulate.session import run_simulate

    code = run_simulate(config, controller, duration, step_m, seed, set_ or [], out, console, realizations)
    raise typer.Exit(code)


@app.command()
@guarded
def robust(
    config: ConfigArg,
    controller: Annotated[Optional[str], typer.Option("--controller", help="Controller (default: the first).")] = None,
    samples: Annotated[Optional[int], typer.Option("--samples", min=1, help="Drawn plants (default 100).")] = None,
    spread: Annotated[Optional[float], typer.Option("--spread", min=0.0, max=0.99,
                                                    help="Relative half-width of the draw (default 0.15).")] = None,
    parameter: Annotated[Optional[list[str]], typer.Option(
        "--parameter", help="Plant parameter to vary; repeatable (default: all physical ones).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the draws.")] = 0,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Parallel processes.")] = 1,
    set_: SetOpt = None,
    out: OutOpt = None,
) -> None:
    """Monte-Carlo robustness: the nominal controller on plants drawn within +-spread."""
    from rich.progress import Progress
    from rich.table import Table

    from nanotune.config import load_config
    from nanotune.io.results import atomic_folder
    from nanotune.report.bundle import robust_into

    loaded = load_config(config, set_ or [])
    dest = out_dir(config, out, "_robust")
    with atomic_folder(dest) as tmp, Progress(console=console) as prog:
        task = prog.add_task("drawing plants", total=samples or (loaded.config.robust.samples
                                                                 if loaded.config.robust else 100))
        doc = robust_into(loaded, controller, samples, spread, seed, parameter, workers, tmp, str(config),
                          lambda n: prog.update(task, completed=n))
    t = Table(title=f"{doc['controller']}: ±{doc['spread'] * 100:g} % on {len(doc['parameters'])} parameters, "
                    f"{doc['samples']} samples — stable {doc['stable_fraction'] * 100:.1f} %")
    for c in ("figure", "p5", "p50", "p95"):
        t.add_column(c, justify="right")
    for k, lab, sc in (("f3db_hz", "f3dB [Hz]", 1), ("s_peak_db", "‖S‖∞ [dB]", 1), ("t_peak_db", "‖T‖∞ [dB]", 1),
                       ("rms_m_total", "rms [nm]", 1e9)):
        q = doc[k]
        t.add_row(lab, *["—" if q[p] is None else f"{q[p] * sc:.4g}" for p in ("p5", "p50", "p95")])
    console.print(t)
    w = doc["worst"]
    console.print(f"least stable sample #{w['index']}: spectral radius {w['spectral_radius']:.6f}")
    console.print(f"results written to {dest}/")


@app.command()
@guarded
def sweep(
    sweep_file: Annotated[Path, typer.Argument(help="Sweep YAML file.", show_default=False)],
    workers: Annotated[Optional[int], typer.Option("--workers", min=1, help="Local processes (default: cores).")] = None,
    scheduler: Annotated[Optional[str], typer.Option(
        "--scheduler", help="Dask scheduler address (default: $DASK_SCHEDULER_ADDRESS; local pool if unset).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Skip jobs already complete with the same hash.")] = False,
    out: OutOpt = None,
) -> None:
    """Run a family of budget / optimize / robust jobs locally or on a Dask cluster."""
    from nanotune.sweep.session import run_sweep

    raise typer.Exit(run_sweep(sweep_file, workers, scheduler, resume, out, console))


def main() -> None:
    """Console-script entry point."""
    app(prog_name="nanotune")


if __name__ == "__main__":  # pragma: no cover
    main()
    sys.exit(0)
