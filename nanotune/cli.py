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


@app.callback()
def _root() -> None:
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
    from nanotune.config.loader import portable_data
    from nanotune.io.results import atomic_folder, provenance, write_json, write_yaml
    from nanotune.report.bundle import write_budget_bundle
    from nanotune.report.tables import budget_table, margins_table
    from nanotune.system import analyse_config, build_system

    loaded = load_config(config, set_ or [])
    names = check_names(loaded.config, controller, str(config))
    system = build_system(loaded.config)
    analyses = analyse_config(system, names)
    dest = out_dir(config, out)
    with atomic_folder(dest) as tmp:
        write_budget_bundle(tmp, analyses, system)
        write_yaml(tmp / "config.resolved.yaml", portable_data(loaded))
        write_json(tmp / "provenance.json", provenance(loaded.sha256, str(config), "budget"))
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
    """Tune the LQG+I weights against the five-term DEB cost (Table I)."""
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


def main() -> None:
    """Console-script entry point."""
    app(prog_name="nanotune")


if __name__ == "__main__":  # pragma: no cover
    main()
    sys.exit(0)
