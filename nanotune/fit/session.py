"""The ``nanotune fit`` run: data, fits of one or two models, results folder and summary."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from nanotune.config import load_config
from nanotune.config.loader import portable_data
from nanotune.config.schema import FitSpec
from nanotune.errors import ConfigError, FitError
from nanotune.fit.problem import DELAY, FitProblem, Measurement
from nanotune.fit.solve import FitResult, fit
from nanotune.io.frf import read_frf
from nanotune.params import Parameter, ParameterSet, make_parameter
from nanotune.io.results import atomic_folder, provenance, write_json, write_yaml

AMPLIFIER = {"L1", "R_L1", "C1", "R_C1", "C_s1", "R_s1", "L_eq", "R_L_eq", "C_eq", "R_C_eq", "C_s_eq", "R_s_eq"}
NOT_IN_MODEL = {"constant_inductance": {"G", "R_p"}, "vca_only": AMPLIFIER | {"V_s"}, "eddy_current": set()}


def _measurements(fs: FitSpec, base: Path, current: Path | None, position: Path | None,
                  file: str = "<config>") -> list[Measurement]:
    out = []
    if current is not None or position is not None:
        for p, tr in ((current, "u_pwm->i_vca"), (position, "u_pwm->x")):
            if p is not None:
                out.append(Measurement(read_frf(p), tr))
        return out
    for i, m in enumerate(fs.measurements):
        p = Path(m.file)
        frf = read_frf(p if p.is_absolute() else base / p).band(m.f_min_hz, m.f_max_hz)
        if frf.f_hz.size == 0:
            raise ConfigError(f"the band [{m.f_min_hz}, {m.f_max_hz}] Hz leaves no points of {m.file}",
                              file, f"fit.measurements.{i}")
        out.append(Measurement(frf, m.transfer, m.weight))
    return out


def build_problem(cfg, meas: list[Measurement], model: str) -> FitProblem:
    """The fit problem of a config for one model.

    Parameters
    ----------
    cfg : Config
        Validated config with a ``fit`` section (or none: nothing varied).
    meas : list of Measurement
        The data.
    model : str
        ``eddy_current``, ``constant_inductance`` or ``vca_only``.

    Returns
    -------
    FitProblem
        Parameters varied are those of ``fit.parameters`` with ``vary`` that exist in the model.
    """
    fs = cfg.fit or FitSpec()
    values = cfg.plant.values()
    params = []
    for name, ps in fs.parameters.items():
        if not ps.vary or name in NOT_IN_MODEL[model]:
            if ps.value is not None:
                values[name] = ps.value
            continue
        v = ps.value if ps.value is not None else values[name]
        params.append(make_parameter(name, v, True, ps.min, ps.max, "parameter", f"fit.parameters.{name}"))
    d = fs.delay
    if d is not None and d.vary:
        params.append(Parameter(DELAY, d.value, True, d.min, d.max, log=False))
    if not params:
        raise FitError("nothing to fit: no parameter of fit.parameters is varied")
    return FitProblem(values, ParameterSet(tuple(params)), meas, model, fs.residual, fs.weighting, fs.emphasis,
                      d.value if d is not None else 0.0)


def result_json(r: FitResult, p: FitProblem) -> dict:
    """The ``fit.json`` entry of one model."""
    params = {}
    for n in r.names:
        params[n] = {"value": r.values[n], "stderr": r.stderr[n], "vary": True, "at_bound": r.at_bound[n]}
        if r.stderr[n] is None:
            params[n]["stderr_reason"] = r.stderr_reason.get(n)
    for n, v in p.values.items():
        if n not in params:
            params[n] = {"value": float(v), "stderr": None, "vary": False, "at_bound": False}
    return {"model": r.model, "parameters": params, "residual_rms_db": r.residual_rms_db,
            "residual_rms_deg": r.residual_rms_deg, "cost": r.cost, "nfev": r.nfev, "success": r.success,
            "message": r.message, "identifiability": r.identifiability, "starts": r.starts,
            "points": int(p.f.size)}


def fitted_data(loaded, r: FitResult) -> dict:
    """The config mapping with the fitted plant values written in."""
    data = portable_data(loaded)
    plant = copy.deepcopy(data["plant"])
    for n, v in r.values.items():
        if n != "T_d":
            plant[n] = v
    if r.model in ("eddy_current", "constant_inductance"):
        plant["model"] = r.model
    data["plant"] = plant
    fitd = data.get("fit") or {}
    params = fitd.get("parameters") or {}
    for n in r.values:
        if n in params and isinstance(params[n], dict) and "value" in params[n]:
            params[n] = {**params[n], "value": r.values[n]}
    return data


def summary_table(r: FitResult, title: str) -> Table:
    """Value +- stderr, bound flags and the residual of one fitted model."""
    t = Table(title=f"{title}: residual {r.residual_rms_db:.3f} dB rms, {r.residual_rms_deg:.3f} deg rms")
    for c in ("parameter", "value", "± stderr", "rel.", "flags"):
        t.add_column(c, justify="left" if c in ("parameter", "flags") else "right")
    for n in r.names:
        v, e = r.values[n], r.stderr[n]
        flags = "[yellow]at bound[/yellow]" if r.at_bound[n] else ""
        if e is None:
            flags = (flags + " " if flags else "") + "[red]not determined[/red]"
        t.add_row(n, f"{v:.6g}", "—" if e is None else f"{e:.3g}", "—" if e is None else f"{e / abs(v) * 100:.3g} %",
                  flags)
    return t


def run_fit(config: Path, current: Path | None, position: Path | None, model: str | None, starts: int, seed: int,
            strict: bool, overrides: list[str], out: Path | None, console: Console) -> int:
    """Run ``nanotune fit`` and write its results folder.

    Parameters
    ----------
    config : pathlib.Path
        Config file.
    current, position : pathlib.Path or None
        FRF files of ``u_pwm -> i_vca`` and ``u_pwm -> x`` (replace ``fit.measurements``).
    model : str or None
        ``eddy_current``, ``constant_inductance``, ``vca_only`` or ``both`` (default: ``fit.model``).
    starts, seed : int
        Multi-start settings.
    strict : bool
        Exit 1 on any identifiability warning.
    overrides : list of str
        ``--set`` assignments.
    out : pathlib.Path or None
        Results folder (default ``results/<stem>_fit/``).
    console : rich.console.Console
        Where to print.

    Returns
    -------
    int
        Exit status: 0, 1 with ``--strict`` and a warning, 130 when interrupted.
    """
    from nanotune.cli import out_dir
    from nanotune.report import fitplots

    loaded = load_config(config, overrides)
    cfg = loaded.config
    fs = cfg.fit or FitSpec()
    meas = _measurements(fs, config.parent, current, position, str(config))
    which = model or fs.model
    models = ["eddy_current", "constant_inductance"] if which == "both" else [which]
    problems, results = {}, {}
    from rich.progress import Progress

    with Progress(console=console, transient=True) as prog:
        for mdl in models:
            try:
                problems[mdl] = build_problem(cfg, meas, mdl)
            except FitError as exc:
                files = ", ".join(sorted({m.frf.file for m in meas})) or str(config)
                raise FitError(f"{files}: {exc}") from None
            task = prog.add_task(f"fitting {mdl} ({problems[mdl].f.size} points, {len(problems[mdl].names)} "
                                 "parameters)", total=starts)
            results[mdl] = fit(problems[mdl], starts, seed, lambda n, task=task: prog.update(task, completed=n))
            if results[mdl].interrupted:
                break
    interrupted = any(r.interrupted for r in results.values())
    main = models[0]
    r, p = results[main], problems[main]
    doc = result_json(r, p)
    doc["models"] = {m: result_json(results[m], problems[m]) for m in models[1:] if m in results}
    doc["interrupted"] = interrupted
    doc["measurements"] = [{"file": m.frf.file, "transfer": m.transfer, "points": int(m.frf.f_hz.size),
                            "f_min_hz": float(m.frf.f_hz[0]), "f_max_hz": float(m.frf.f_hz[-1])} for m in meas]
    dest = out_dir(config, out, "_fit")
    with atomic_folder(dest) as tmp:
        write_json(tmp / "fit.json", doc)
        write_yaml(tmp / "fitted.yaml", fitted_data(loaded, r))
        write_json(tmp / "provenance.json", provenance(loaded.sha256, str(config), "fit"))
        fitplots.plot_frf_fits(problems, results, tmp / "frf_fit.png")
        fitplots.plot_residuals(problems, results, tmp / "residuals.png")
        fitplots.plot_correlation(r, tmp / "correlation.png")
    for m in models:
        console.print(summary_table(results[m], m))
    for w in r.warnings:
        console.print(f"[yellow]warning:[/yellow] {w}")
    console.print(f"results written to {dest}/")
    if interrupted:
        console.print('[yellow]interrupted: the best start so far is written, marked "interrupted": true[/yellow]')
        return 130
    if strict and r.warnings:
        console.print("[red]--strict: identifiability warnings[/red]")
        return 1
    return 0
