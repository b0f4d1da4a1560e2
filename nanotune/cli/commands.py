"""The commands of the ``nanotune`` command line: thin wrappers over :mod:`nanotune.runs` (the only code that prints)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from nanotune.cli.app import (
    ConfigArg,
    CtrlOpt,
    SchedulerOpt,
    SeedOpt,
    SetOpt,
    _finish,
    _out,
    _run,
    app,
    default,
    flag,
    guarded,
    make_options,
    run_into,
)
from nanotune.cli.console import console
from nanotune.cli.display import OptimizeLive, RichProgress
from nanotune.errors import ConfigError
from nanotune.parallel.cluster import scheduler_address


@app.command()
@guarded
def budget(config: ConfigArg, controller: CtrlOpt = None,
           strict: Annotated[bool, flag("budget", "strict")] = default("budget", "strict"),
           set_: SetOpt = None, out: _out("results/<config stem>/") = None) -> None:
    """Dynamic error budget of one or several controllers, side by side."""
    outcome, dest = _run("budget", config, set_, out, make_options("budget", controller=controller, strict=strict))
    _finish(outcome, dest)


@app.command()
@guarded
def optimize(
    config: ConfigArg,
    controller: Annotated[Optional[str], flag("optimize", "controller")] = None,
    starts: Annotated[int, flag("optimize", "starts")] = default("optimize", "starts"),
    seed: SeedOpt = 0,
    workers: Annotated[int, flag("optimize", "workers")] = default("optimize", "workers"),
    max_iter: Annotated[int, flag("optimize", "max_iter")] = default("optimize", "max_iter"),
    strict: Annotated[bool, flag("optimize", "strict")] = default("optimize", "strict"),
    gradient: Annotated[str, flag("optimize", "gradient")] = default("optimize", "gradient"),
    scheduler: SchedulerOpt = None,
    set_: SetOpt = None,
    out: _out("results/<config stem>_optimize/") = None,
) -> None:
    """Tune LQG+I weights (or any controller's {value, vary} parameters) against the DEB or flatness cost."""
    opts = make_options("optimize", controller=controller, starts=starts, seed=seed, workers=workers,
                        max_iter=max_iter, strict=strict, gradient=gradient, scheduler=scheduler_address(scheduler))
    outcome, dest = _run("optimize", config, set_, out, opts, OptimizeLive(opts.starts))
    _finish(outcome, dest)


@app.command()
@guarded
def fit(
    config: ConfigArg,
    current: Annotated[Optional[Path], typer.Option("--current", help="FRF CSV of u_pwm -> i_vca (A/V).")] = None,
    position: Annotated[Optional[list[Path]], typer.Option(
        "--position", help="FRF CSV of u -> x (m/V); repeatable for modal: several FRFs of one stage share the "
                           "poles.")] = None,
    model: Annotated[Optional[str], flag("fit", "model")] = None,
    modes: Annotated[str, typer.Option("--modes", help="modal: the number of modes, or auto (1 to 8 by the lowest "
                                                       "BIC).")] = "auto",
    rigid_body: Annotated[Optional[bool], typer.Option("--rigid-body/--no-rigid-body", help="modal: a rigid-body "
                                                       "term (default: from the FRF's low-frequency slope).")] = None,
    lag: Annotated[Optional[bool], typer.Option("--lag/--no-lag", help="modal: an actuator lag, a fitted "
                                                "first-order pole (default: with and without, the lower BIC kept)")
                   ] = None,
    poles: Annotated[Optional[int], flag("fit", "poles")] = None,
    zeros: Annotated[Optional[int], flag("fit", "zeros")] = None,
    measured: Annotated[Optional[str], flag("fit", "measured")] = None,
    starts: Annotated[int, flag("fit", "starts")] = default("fit", "starts"),
    seed: SeedOpt = 0,
    strict: Annotated[bool, flag("fit", "strict")] = default("fit", "strict"),
    band_hz: Annotated[Optional[tuple[float, float]], flag("fit", "band_hz")] = None,
    set_: SetOpt = None,
    out: _out("results/<config stem>_fit/") = None,
) -> None:
    """Identify a model from measured FRF CSVs: the voice coil's parameters, or a modal or rational model of any stage."""
    opts = make_options("fit", current=str(current) if current else None,
                        position=tuple(str(q) for q in position) if position else None, model=model,
                        modes=modes if modes == "auto" else _int_option(modes, "--modes"), rigid_body=rigid_body,
                        lag=lag, poles=poles, zeros=zeros, measured=measured, starts=starts, seed=seed, strict=strict,
                        band_hz=band_hz)
    outcome, dest = _run("fit", config, set_, out, opts)
    _finish(outcome, dest)


def _int_option(text: str, flag_name: str) -> int:
    """A whole-number option given as text (``--modes 3``): one line and exit 2 otherwise."""
    try:
        return int(text)
    except ValueError:
        raise ConfigError(f"expected a whole number or auto (got {text!r})", flag_name) from None


@app.command()
@guarded
def simulate(
    config: ConfigArg,
    controller: CtrlOpt = None,
    duration: Annotated[float, flag("simulate", "duration")] = default("simulate", "duration"),
    realizations: Annotated[int, flag("simulate", "realizations")] = default("simulate", "realizations"),
    step_m: Annotated[float, flag("simulate", "step_m")] = default("simulate", "step_m"),
    oversample: Annotated[int, flag("simulate", "oversample")] = default("simulate", "oversample"),
    step_window: Annotated[Optional[float], flag("simulate", "step_window")] = None,
    reference: Annotated[Optional[str], flag("simulate", "reference")] = None,
    f_p: Annotated[Optional[float], flag("simulate", "f_p")] = None,
    encoder_correction: Annotated[Optional[Path], flag("simulate", "encoder_correction")] = None,
    amplitude: Annotated[float, flag("simulate", "amplitude")] = default("simulate", "amplitude"),
    smooth: Annotated[float, flag("simulate", "smooth")] = default("simulate", "smooth"),
    periods: Annotated[int, flag("simulate", "periods")] = default("simulate", "periods"),
    seed: SeedOpt = 0,
    set_: SetOpt = None,
    out: _out("results/<config stem>_simulate/") = None,
) -> None:
    """Time-domain step and noise runs of the sampled loop checked against the budget, or tracking (--reference)."""
    opts = make_options("simulate", controller=controller, duration=duration, realizations=realizations,
                        step_m=step_m, seed=seed, oversample=oversample, step_window=step_window,
                        reference=reference, f_p=f_p, amplitude=amplitude, smooth=smooth, periods=periods,
                        encoder_correction=str(encoder_correction) if encoder_correction else None)
    outcome, dest = _run("simulate", config, set_, out, opts)
    _finish(outcome, dest)


@app.command()
@guarded
def robust(
    config: ConfigArg,
    controller: Annotated[Optional[str], flag("robust", "controller")] = None,
    samples: Annotated[Optional[int], flag("robust", "samples")] = None,
    spread: Annotated[Optional[float], flag("robust", "spread")] = None,
    parameter: Annotated[Optional[list[str]], flag("robust", "parameters", "--parameter",
                                                   "Plant parameter to vary; repeatable (default: all).")] = None,
    seed: SeedOpt = 0,
    workers: Annotated[int, flag("robust", "workers")] = default("robust", "workers"),
    scheduler: SchedulerOpt = None,
    min_stable: Annotated[float, flag("robust", "min_stable")] = default("robust", "min_stable"),
    frd: Annotated[Optional[list[str]], flag("robust", "frd", "--frd",
                                             "A measured FRF of the stage (CSV); repeatable: the nominal controller "
                                             "on each, side by side, instead of drawn plants.")] = None,
    frd_measured: Annotated[str, flag("robust", "frd_measured")] = default("robust", "frd_measured"),
    frd_integrators: Annotated[str, flag("robust", "frd_integrators")] = default("robust", "frd_integrators"),
    frd_sign: Annotated[int, flag("robust", "frd_sign")] = default("robust", "frd_sign"),
    set_: SetOpt = None,
    out: _out("results/<config stem>_robust/") = None,
) -> None:
    """Robustness: the nominal controller on plants drawn within +-spread (Monte Carlo), or on measured FRFs (--frd)."""
    opts = make_options("robust", controller=controller, samples=samples, spread=spread, parameters=parameter,
                        seed=seed, workers=workers, min_stable=min_stable, scheduler=scheduler_address(scheduler),
                        frd=frd or None, frd_measured=frd_measured,
                        frd_integrators=frd_integrators if frd_integrators == "auto" else _int_option(
                            frd_integrators, "--frd-integrators"), frd_sign=frd_sign)
    outcome, dest = _run("robust", config, set_, out, opts)
    _finish(outcome, dest)


@app.command()
@guarded
def export(
    config: ConfigArg,
    controller: CtrlOpt = None,
    precision: Annotated[str, flag("export", "precision")] = default("export", "precision"),
    check: Annotated[bool, flag("export", "check")] = default("export", "check"),
    set_: SetOpt = None,
    out: _out("results/<config stem>_export/") = None,
) -> None:
    """The tuned controllers as C99 code, controller.json and .mat for the real-time target."""
    opts = make_options("export", controller=controller, precision=precision, check=check)
    outcome, dest = _run("export", config, set_, out, opts)
    _finish(outcome, dest)


@app.command()
@guarded
def init(
    kind: Annotated[str, typer.Argument(help="vca_stage | transfer_function | state_space | modal | frd (a measured "
                                             "plant with a loop-shaping controller: --frd, --crossover-hz)",
                                        show_default=False)],
    out: Annotated[Optional[Path], typer.Option("--out", help="File to write (default: print the config).")] = None,
    frd: Annotated[Optional[list[Path]], typer.Option("--frd", help="init frd: a measured FRF (CSV as nanotune frf "
                                                                    "writes it); repeat for several.")] = None,
    crossover_hz: Annotated[Optional[float], typer.Option("--crossover-hz", help="init frd: the crossover to start "
                                                                                 "from and hold, Hz.")] = None,
    ts: Annotated[Optional[float], typer.Option("--ts", help="init frd: sample time, s (default: frf.json beside the "
                                                             "FRF, else the FRF's comment).")] = None,
    phase_margin_deg: Annotated[float, typer.Option("--phase-margin-deg", help="init frd: phase-margin target, deg.")
                                ] = 35.0,
    modulus_margin: Annotated[float, typer.Option("--modulus-margin", help="init frd: modulus-margin target, 1.")
                              ] = 0.6,
    gain_margin_db: Annotated[float, typer.Option("--gain-margin-db", help="init frd: gain-margin target, dB.")
                              ] = 6.0,
    notch_depth_db: Annotated[float, typer.Option("--notch-depth-db", help="init frd: |L| at most this over the "
                                                                           "resonances, dB.")] = -10.0,
    position_unit: Annotated[str, typer.Option("--position-unit", help="init frd: the FRF's position unit (m, um, "
                                                                       "rad, ...).")] = "m",
) -> None:
    """A commented starter config for a plant kind, with every key and its unit; it runs budget as it is.

    ``init frd --frd FRF.csv [--frd ...] --crossover-hz F``: a config of the measured plant with a loop-shaping
    controller started from the FRFs (each choice explained in a comment); ``optimize`` on it tunes it model-free.
    """
    from nanotune.config.templates import TEMPLATES
    from nanotune.runs.init_frd import FrdStart, frd_config

    if kind not in (*TEMPLATES, "frd"):
        raise ConfigError(f"unknown plant kind {kind!r} (expected one of: {', '.join((*TEMPLATES, 'frd'))})", "init")
    if out is not None and (out.exists() or out.is_symlink()):
        raise ConfigError(f"{out} exists: nanotune init does not overwrite files", "--out")
    notes: list = []
    if kind == "frd":
        if not frd or crossover_hz is None:
            raise ConfigError("init frd needs the measured FRFs (--frd FILE, repeated) and --crossover-hz", "init")
        checks = {"--crossover-hz": crossover_hz > 0, "--modulus-margin": 0 < modulus_margin <= 1,
                  "--phase-margin-deg": 0 < phase_margin_deg < 90, "--gain-margin-db": gain_margin_db > 0,
                  "--ts": ts is None or ts > 0}
        for flag_, ok in checks.items():
            if not ok:
                raise ConfigError("expected a value in range (crossover, margins and Ts positive, the modulus margin "
                                  "at most 1, the phase margin below 90 deg)", flag_)
        text, notes = frd_config(list(frd), FrdStart(crossover_hz, phase_margin_deg, modulus_margin, gain_margin_db,
                                                     notch_depth_db, position_unit, ts), out)
    else:
        text = TEMPLATES[kind]
    if out is None:
        console.print(text, markup=False, highlight=False, end="")
        for n in notes:
            console.print(f"# {n}", markup=False)
        return
    out.write_text(text, encoding="utf-8")
    for n in notes:
        console.print(n, markup=False)
    nxt = "optimize" if kind == "frd" else "budget"
    console.print(f"wrote {out}; run: nanotune {nxt} {out}", markup=False)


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
    from nanotune.pipeline.portable import portable_data
    from nanotune.report.terminal import loop_shapes_view, measured_plant_view, move_view, plant_model_view
    from nanotune.runs.describe import (
        bryson_weights,
        describe_config,
        design_models,
        loop_shapes,
        measured_description,
        move_description,
    )

    loaded = load_config(config, set_ or [])
    measured = measured_description(loaded)
    if measured is not None:
        if bryson is not None:
            raise ConfigError("Bryson's rule weighs a model's states: a measured plant has none", "--bryson")
        _show([*measured_plant_view(loaded.config.plant.kind, measured), *loop_shapes_view(loop_shapes(loaded)),
               *move_view(move_description(loaded))])
        return
    if bryson is not None:
        mx, _ = read_yaml_mapping(bryson)
        name, w = bryson_weights(loaded, mx, controller)
        console.print(f"Bryson's rule for {name}: q = {w['q']}, R = {w['R']:.6g}", markup=False)
        if write is not None:
            if write.exists():
                raise ConfigError(f"{write} exists: --write does not overwrite files", "--write")
            data = portable_data(loaded, write.parent)
            data["controllers"][name] = {**data["controllers"][name], "q": w["q"], "R": w["R"]}
            write_yaml(write, data)
            console.print(f"wrote {write}", markup=False)
        return
    _show([*plant_model_view(loaded.config.plant.kind, describe_config(loaded), design_models(loaded)),
           *loop_shapes_view(loop_shapes(loaded)), *move_view(move_description(loaded))])


def _show(items: list) -> None:
    for item in items:
        console.print(item)


@app.command()
@guarded
def compare(
    results: Annotated[list[Path], typer.Argument(help="Results folders (or budget.json files).", show_default=False)],
    out: _out("results/compare/") = None,
) -> None:
    """Every controller of several budget results side by side, with differences and overlaid |S|, |T|, PSDs."""
    from nanotune.runs.compare import compare_into

    dest = out if out is not None else Path("results") / "compare"
    outcome = run_into(dest, "compare", tuple(results), lambda tmp: compare_into(list(results), tmp))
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
    from nanotune.runs.encoder import encoder_into

    dest = Path(out) if out is not None else Path("results") / f"{signals.stem}_encoder"
    outcome = run_into(dest, "encoder", (signals,), lambda tmp: encoder_into(signals, period_m, tmp))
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


@app.command()
@guarded
def excite(
    kind: Annotated[str, typer.Argument(help="multisine | chirp | noise.", show_default=False)],
    f_min_hz: Annotated[float, flag("excite", "f_min_hz")],
    f_max_hz: Annotated[float, flag("excite", "f_max_hz")],
    fs_hz: Annotated[float, flag("excite", "fs_hz")],
    period_s: Annotated[float, flag("excite", "period_s")] = default("excite", "period_s"),
    periods: Annotated[int, flag("excite", "periods")] = default("excite", "periods"),
    amplitude: Annotated[float, flag("excite", "amplitude")] = default("excite", "amplitude"),
    phases: Annotated[str, flag("excite", "phases")] = default("excite", "phases"),
    spacing: Annotated[str, flag("excite", "spacing")] = default("excite", "spacing"),
    lines_per_decade: Annotated[int, flag("excite", "lines_per_decade")] = default("excite",
                                                                                         "lines_per_decade"),
    shape: Annotated[Optional[Path], flag("excite", "shape")] = None,
    seed: SeedOpt = 0,
    out: Annotated[Optional[Path], typer.Option("--out", help="The CSV to write (default results/excite/excite.csv); "
                                                              "excite.json goes beside it.")] = None,
) -> None:
    """An excitation signal for the target: a multisine on the period's lines, a periodic chirp or band noise."""
    from nanotune.runs.measure import check_excite_out, excite_into

    opts = make_options("excite", kind=kind, f_min_hz=f_min_hz, f_max_hz=f_max_hz, fs_hz=fs_hz, period_s=period_s,
                        periods=periods, amplitude=amplitude, phases=phases, spacing=spacing,
                        lines_per_decade=lines_per_decade, shape=str(shape) if shape else None, seed=seed)
    dest = Path(out) if out is not None else Path("results") / "excite" / "excite.csv"
    doc_name = check_excite_out(dest)
    outcome = _atomic_files(dest, lambda tmp: excite_into(opts, tmp, dest.name, doc_name))
    d = outcome.doc
    console.print(f"{d['kind']}: {d['lines']} lines from {d['band_hz'][0]:g} to {d['band_hz'][1]:g} Hz, "
                  f"{d['periods']} period(s) of {d['period_s']:g} s at {d['fs_hz']:g} Hz; peak {d['peak']:.4g}, "
                  f"rms {d['rms']:.4g}, crest factor {d['crest_factor']:.3f}", markup=False)
    console.print(f"wrote {dest} and {dest.parent / doc_name}", markup=False)


def _atomic_files(dest: Path, write):
    """Write files into a temporary sibling folder, then move each into ``dest``'s folder (atomic per file)."""
    import os
    import shutil

    from nanotune.io.results import locked_temp_folder, record_files

    parent = dest.parent
    parent.mkdir(parents=True, exist_ok=True)
    with locked_temp_folder(parent, f".{dest.stem[:60]}.tmp-") as tmp:
        try:
            outcome = write(tmp)
            names = sorted(f.name for f in tmp.iterdir())
            for n in names:
                os.replace(tmp / n, parent / n)
            record_files(parent, names)  # only these may be replaced by the next run
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return outcome


@app.command()
@guarded
def trajectory(
    distance_m: Annotated[float, flag("trajectory", "distance_m")],
    v_max: Annotated[float, flag("trajectory", "v_max")],
    a_max: Annotated[float, flag("trajectory", "a_max")],
    j_max: Annotated[float, flag("trajectory", "j_max")],
    ts: Annotated[float, flag("trajectory", "ts")],
    s_max: Annotated[Optional[float], flag("trajectory", "s_max")] = None,
    dwell_s: Annotated[float, flag("trajectory", "dwell_s")] = default("trajectory", "dwell_s"),
    out: Annotated[Optional[Path], typer.Option("--out", help="The CSV to write (default results/trajectory/"
                                                              "trajectory.csv); its .json and .png go beside it.")] = None,
) -> None:
    """A time-optimal jerk-limited (or, with --s-max, snap-limited) rest-to-rest move, sampled at --ts."""
    from nanotune.runs.result import write_result
    from nanotune.runs.trajectory import check_trajectory_out
    from nanotune.runs.trajectory import trajectory as plan

    opts = make_options("trajectory", distance_m=distance_m, v_max=v_max, a_max=a_max, j_max=j_max, s_max=s_max,
                        ts=ts, dwell_s=dwell_s)
    dest = Path(out) if out is not None else Path("results") / "trajectory" / "trajectory.csv"
    check_trajectory_out(dest)
    outcome = _atomic_files(dest, lambda tmp: write_result(plan(opts, dest.name), tmp))
    for t in outcome.terminal_tables():
        console.print(t)
    console.print(f"wrote {dest}, {dest.with_suffix('.json').name} and {dest.with_suffix('.png').name}", markup=False)


@app.command()
@guarded
def frf(
    signals: Annotated[Path, typer.Argument(help="CSV (a header; time_s optional with --fs-hz) or MATLAB .mat.",
                                            show_default=False)],
    input: Annotated[str, flag("frf", "input")],  # noqa: A002 - the flag's name
    output: Annotated[list[str], flag("frf", "output", help="Output signal; repeatable (several share the input).")],
    fs_hz: Annotated[Optional[float], flag("frf", "fs_hz")] = None,
    time: Annotated[Optional[str], flag("frf", "time")] = None,
    period_s: Annotated[Optional[float], flag("frf", "period_s")] = None,
    skip_periods: Annotated[int, flag("frf", "skip_periods")] = default("frf", "skip_periods"),
    nperseg: Annotated[Optional[int], flag("frf", "nperseg")] = None,
    window: Annotated[Optional[str], flag("frf", "window")] = None,
    estimator: Annotated[str, flag("frf", "estimator")] = default("frf", "estimator"),
    noverlap: Annotated[Optional[int], flag("frf", "noverlap")] = None,
    detrend: Annotated[Optional[str], flag("frf", "detrend")] = None,
    nfft: Annotated[Optional[int], flag("frf", "nfft")] = None,
    like: Annotated[Optional[str], flag("frf", "like")] = None,
    out: _out("results/<signals stem>_frf/") = None,
) -> None:
    """FRFs (and coherence) from recorded time series: periodic averaging, or Welch's H1/H2."""
    from nanotune.runs.measure import frf_into

    opts = make_options("frf", input=input, output=tuple(output), fs_hz=fs_hz, time=time, period_s=period_s,
                        skip_periods=skip_periods, nperseg=nperseg, window=window, estimator=estimator,
                        noverlap=noverlap, detrend=detrend, nfft=nfft, like=like)
    dest = Path(out) if out is not None else Path("results") / f"{signals.stem}_frf"
    outcome = run_into(dest, "frf", (signals,), lambda tmp: frf_into(signals, opts, tmp))
    _finish(outcome, dest)
