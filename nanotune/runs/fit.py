"""``nanotune fit``: read the FRFs, fit one or two models, write ``fit.json``, ``fitted.yaml`` and figures."""

from __future__ import annotations

import copy
from pathlib import Path

from nanotune.config.schema import FitSpec
from nanotune.errors import ConfigError, FitError
from nanotune.fit.problem import FitProblem, Measurement, build_problem
from nanotune.fit.solve import FitResult, fit
from nanotune.io.frf import read_frf
from nanotune.io.results import write_yaml
from nanotune.pipeline.portable import portable_data
from nanotune.report import fitplots
from nanotune.report.figures import save_figure
from nanotune.runs.common import Outcome, Progress, write_document, write_provenance
from nanotune.runs.options import FitOptions


def measurements(loaded, options: FitOptions) -> list[Measurement]:
    """The FRFs to fit: ``--current``/``--position`` files, else ``fit.measurements`` (relative to the config).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : FitOptions
        The command's options.

    Returns
    -------
    list of Measurement
        The data, band-limited as configured.
    """
    if options.current is not None or options.position is not None:
        return [Measurement(read_frf(Path(p)), tr) for p, tr in ((options.current, "u_pwm->i_vca"),
                                                                 (options.position, "u_pwm->x")) if p is not None]
    fs = loaded.config.fit or FitSpec()
    base = loaded.path.parent if loaded.path is not None else Path.cwd()
    out = []
    for i, m in enumerate(fs.measurements):
        p = Path(m.file)
        frf = read_frf(p if p.is_absolute() else base / p).band(m.f_min_hz, m.f_max_hz)
        if frf.f_hz.size == 0:
            raise ConfigError(f"the band [{m.f_min_hz}, {m.f_max_hz}] Hz leaves no points of {m.file}",
                              loaded.file, f"fit.measurements.{i}")
        out.append(Measurement(frf, m.transfer, m.weight))
    return out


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
def _document(results: dict, problems: dict, models: list[str], meas: list[Measurement], interrupted: bool) -> dict:
    main = models[0]
    doc = result_json(results[main], problems[main])
    doc["models"] = {m: result_json(results[m], problems[m]) for m in models[1:] if m in results}
    doc["interrupted"] = interrupted
    doc["measurements"] = [{"file": m.frf.file, "transfer": m.transfer, "points": int(m.frf.f_hz.size),
                            "f_min_hz": float(m.frf.f_hz[0]), "f_max_hz": float(m.frf.f_hz[-1])} for m in meas]
    return doc


def fit_into(loaded, options: FitOptions, folder: Path, *, progress: Progress | None = None) -> Outcome:
    """Run ``fit`` into a folder.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : FitOptions
        Data files, model, starts, seed, strictness.
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    progress : callable, optional
        ``progress(model, done_starts, starts, points=..., parameters=...)``.

    Returns
    -------
    Outcome
        ``failed`` with ``strict`` and an identifiability warning; ``interrupted`` after Ctrl-C (best start kept).
    """
    cfg = loaded.config
    fs = cfg.fit or FitSpec()
    meas = measurements(loaded, options)
    which = options.model or fs.model
    models = ["eddy_current", "constant_inductance"] if which == "both" else [which]
    problems, results = {}, {}
    for mdl in models:
        try:
            problems[mdl] = build_problem(cfg, meas, mdl)
        except (FitError, ConfigError) as exc:
            files = ", ".join(sorted({m.frf.file for m in meas})) or loaded.file
            raise FitError(f"{files}: {exc}") from None
        p = problems[mdl]
        report = ((lambda n, mdl=mdl, p=p: progress(mdl, n, options.starts, points=int(p.f.size),
                                                    parameters=len(p.names))) if progress else None)
        results[mdl] = fit(p, options.starts, options.seed, report)
        if results[mdl].interrupted:
            break
    interrupted = any(r.interrupted for r in results.values())
    r = results[models[0]]
    doc = write_document(folder, "fit.json", _document(results, problems, models, meas, interrupted))
    write_yaml(folder / "fitted.yaml", fitted_data(loaded, r))
    write_provenance(folder, loaded, "fit", resolved=False)
    save_figure(fitplots.plot_frf_fits(problems, results), folder / "frf_fit.png", dpi=120)
    save_figure(fitplots.plot_residuals(problems, results), folder / "residuals.png", dpi=120)
    save_figure(fitplots.plot_correlation(r), folder / "correlation.png", dpi=120)
    msgs = tuple(f"warning: {w}" for w in r.warnings)
    status = "interrupted" if interrupted else "failed" if options.strict and r.warnings else "ok"
    return Outcome("fit", doc, status, msgs, results)
