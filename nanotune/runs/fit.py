"""``nanotune fit``: read the FRFs, fit one or two models, write ``fit.json``, ``fitted.yaml`` and figures."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

from rich.text import Text

from nanotune.config.schema import FitSpec
from nanotune.config.units import units_of
from nanotune.errors import ConfigError, FitError
from nanotune.fit.modal import fit_modal
from nanotune.fit.problem import FitProblem, Measurement, build_problem
from nanotune.fit.rational import fit_rational
from nanotune.fit.solve import FitResult, fit
from nanotune.frd import Frf, trusted_band, trusted_lines
from nanotune.io.frf import read_frf
from nanotune.io.results import write_yaml
from nanotune.kinds import plant_kind
from nanotune.pipeline.portable import portable_data, relative_name
from nanotune.pipeline.system import contradiction
from nanotune.report.terminal import fit_table, modal_candidates_table
from nanotune.runs.common import Progress
from nanotune.runs.options import FitOptions
from nanotune.runs.result import Artifact, CommandResult, FigureSpec, make_result, write_result


def measurements(loaded, options: FitOptions, notes: list | None = None) -> list[Measurement]:
    """The FRFs to fit: ``--current``/``--position`` files, else ``fit.measurements`` (relative to the config).

    Each is cut to its band: ``--band-hz`` or ``fit.band_hz`` where given, else its trusted band (the
    lines whose coherence and standard deviation carry information:
    :func:`~nanotune.analysis.measured.trusted_band`), narrowed by a measurement's ``f_min_hz`` and
    ``f_max_hz``; a sampled measurement ends at the Nyquist frequency of ``sampling.Ts``.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : FitOptions
        The command's options.
    notes : list, optional
        Receives a line per measurement cut to its trusted band.

    Returns
    -------
    list of Measurement
        The data, band-limited.
    """
    cfg = loaded.config
    fs = cfg.fit or FitSpec()
    band = options.band_hz or fs.band_hz
    sampled = _measured_kind(loaded, options) == "sampled"
    f_top = cfg.f_nyquist_hz * (1 + 1e-6) if sampled else None
    if options.current is not None or options.position:
        files = ([(options.current, "u_pwm->i_vca")] if options.current is not None else []) + \
            [(q, "u_pwm->x") for q in options.position or ()]
        raw = [(read_frf(Path(q)), tr, 1.0, None, None) for q, tr in files]
    else:
        plant = cfg.plant
        if not fs.measurements and getattr(plant, "data", None):  # a measured plant: fit its first (nominal) file
            raw = [(Frf.from_data(plant.data[0]), "u_pwm->x", 1.0, None, None)]
        else:
            # read once, at config load (config/resolve.py): an unreadable file is named with its key path (a
            # config built in Python, not loaded, names its files only: read here)
            base = loaded.path.parent if loaded.path is not None else Path.cwd()
            raw = [(Frf.from_data(m.data) if m.data is not None else read_frf(base / m.file), m.transfer, m.weight,
                    m.f_min_hz, m.f_max_hz) for m in fs.measurements]
    out = []
    for i, (frf, tr, weight, lo, hi) in enumerate(raw):
        if fs.averages is not None:
            frf = frf.with_averages(fs.averages)
        cut = _fit_band(frf, band, fs.trust_coherence, lo, hi, f_top)
        if cut.f_hz.size == 0:
            raise ConfigError(f"the band leaves no points of {frf.file}", loaded.file, f"fit.measurements.{i}")
        if notes is not None and band is None and cut.f_hz.size < frf.f_hz.size:
            notes.append(f"note: {Path(frf.file).name}: fitted over [{cut.f_hz[0]:.4g}, {cut.f_hz[-1]:.4g}] Hz, "
                         f"{cut.f_hz.size:,} of its {frf.f_hz.size:,} lines: its trusted band (coherence >= "
                         f"{fs.trust_coherence:g}{', below Nyquist' if f_top else ''}; fit.band_hz or --band-hz sets it)")
        out.append(Measurement(cut, tr, weight))
    if not out:
        raise FitError(f"{loaded.file}: no FRF measurements to fit (give --current/--position or fit.measurements)")
    return out


def _fit_band(frf: Frf, band, trust: float, lo: float | None, hi: float | None, f_top: float | None) -> Frf:
    """An FRF cut to the band it is fitted in (see :func:`measurements`)."""
    if band is not None:
        frf = frf.band(*band)
    elif frf.coherence is not None or frf.std is not None:
        idx = trusted_band(frf.f_hz, trusted_lines(frf.H, frf.coherence, frf.std, trust))
        if idx is not None:
            frf = frf.band(float(frf.f_hz[idx[0]]), float(frf.f_hz[idx[1]]))
    return frf.band(lo, min(hi, f_top) if hi is not None and f_top is not None else hi if hi is not None else f_top)


def result_json(r: FitResult, p: FitProblem) -> dict:
    """The ``fit.json`` entry of one grey-box model: the solver's document and the fixed parameters."""
    doc = {"model": r.model, **_solver_json(r, p)}
    for n, v in p.values.items():
        if n not in doc["parameters"]:
            doc["parameters"][n] = {"value": float(v), "stderr": None, "vary": False, "at_bound": False}
    return doc


def fitted_data(loaded, r: FitResult, folder: Path | None = None) -> dict:
    """The config mapping with the fitted plant values written in (its files named from ``folder``)."""
    data = portable_data(loaded, folder)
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


def _fit_figures(problems: dict, results: dict, r: FitResult) -> tuple[FigureSpec, ...]:
    """The fit's figures: the FRFs with their fits, the residuals and the parameters' correlation (of ``r``)."""
    P = "nanotune.report.fitplots:"
    return (FigureSpec("frf_fit.png", P + "plot_frf_fits", (problems, results), 120),
            FigureSpec("residuals.png", P + "plot_residuals", (problems, results), 120),
            FigureSpec("correlation.png", P + "plot_correlation", (r,), 120))


def _fit_tables(result) -> list:
    out = [fit_table(r, m) for m, r in result.data.items()]
    if result.document.get("candidates"):
        out.append(modal_candidates_table(result.document["candidates"]))
    if result.status == "failed":
        out.append(Text("--strict: identifiability warnings", style="red"))
    return out


def _fit_result(loaded, doc: dict, plant_data, status: str, msgs: tuple, results: dict, figures) -> CommandResult:
    """The fit's result: ``fit.json``, ``fitted.yaml`` (``plant_data(folder) -> mapping``), its figures."""
    return make_result("fit", doc, "fit.json", status=status, messages=msgs, data=results,
                       artifacts=(Artifact("fitted.yaml", lambda path: write_yaml(path, plant_data(path.parent))),),
                       figures=figures, tables=_fit_tables, loaded=loaded, resolved=False,
                       units=units_of(loaded.config))


def fit_into(loaded, options: FitOptions, folder: Path, *, progress: Progress | None = None) -> CommandResult:
    """:func:`run_fit`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(run_fit(loaded, options, progress), folder)


def run_fit(loaded, options: FitOptions, progress: Progress | None = None) -> CommandResult:
    """``fit`` (computes; :func:`~nanotune.runs.result.write_result` writes).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : FitOptions
        Data files, model, starts, seed, strictness.
    progress : callable, optional
        ``progress(model, done_starts, starts, points=..., parameters=...)``.

    Returns
    -------
    CommandResult
        ``fit.json``, ``fitted.yaml`` and the figures; ``failed`` with ``strict`` and an identifiability warning;
        ``interrupted`` after Ctrl-C (best start kept); ``data`` the fit results by model.
    """
    cfg = loaded.config
    fs = cfg.fit or FitSpec()
    notes: list[str] = []
    meas = measurements(loaded, options, notes)
    which = options.model or fs.model
    if which in ("modal", "rational"):
        out = _any_stage(loaded, options, meas, which, progress)
        return dataclasses.replace(out, messages=tuple(notes) + out.messages)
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
    checks = _start_contradictions(problems[models[0]], meas)
    doc = _document(results, problems, models, meas, interrupted)
    msgs = tuple(notes) + tuple(f"warning: {w}" for w in r.warnings) + tuple(checks)
    status = "interrupted" if interrupted else "failed" if options.strict and r.warnings else "ok"
    return _fit_result(loaded, doc, lambda folder: fitted_data(loaded, r, folder), status, msgs, results,
                       _fit_figures(problems, results, r))


def _start_contradictions(p: FitProblem, meas: list[Measurement]) -> list[str]:
    """A line per measurement whose scale or sign contradicts the config's plant (the fit's start)."""
    H0 = p.model_response(p.x0)
    out, i = [], 0
    for m in meas:
        n = m.frf.f_hz.size
        line = contradiction(p.H[i:i + n], H0[i:i + n], Path(m.frf.file).name)
        out += [line.replace("the model", "the config's plant")] if line else []
        i += n
    return out


# ---------------------------------------------------------------- any stage: modal and rational fits

def _measured_kind(loaded, options: FitOptions) -> str:
    """What the FRFs contain: the option, else the config's measured plant's, else continuous."""
    if options.measured is not None:
        return options.measured
    return getattr(loaded.config.plant, "measured", "continuous")


def _value(r, name: str) -> dict:
    return {"value": r.values[name], "stderr": r.stderr[name]}


def modal_json(mr, measured: str) -> dict:
    """The ``fit.json`` of a modal fit (its keys are an interface).

    Parameters
    ----------
    mr : ModalFitResult
        The fit.
    measured : str
        What the FRFs contain.

    Returns
    -------
    dict
        ``model``, ``modes`` (per mode ``f_hz``, ``zeta``, ``gain`` as ``{value, stderr}``; Hz, 1,
        m/V), ``rigid_body`` (``{gain: {value, stderr}}``, m/(V s^2), or ``null``), ``delay_s``,
        ``gains_by_measurement`` (every file's gains), ``residual_rms_db``, ``residual_rms_deg``,
        ``bic``, ``candidates``, ``departures``, ``measured``, and the solver's ``parameters``,
        ``identifiability``, ``cost``, ``nfev``, ``success``, ``message``, ``points``.
    """
    r, p = mr.fit, mr.problem
    modes = [{k: _value(r, f"mode{i}.{k}") for k in ("f_hz", "zeta", "gain")} for i in range(1, p.n_modes + 1)]
    per = []
    for k, m in enumerate(p.meas):
        tag = "" if k == 0 else f"@{k + 1}"
        per.append({"file": m.frf.file, "gains": [_value(r, f"mode{i}.gain{tag}") for i in range(1, p.n_modes + 1)],
                    "rigid_gain": _value(r, f"rigid.gain{tag}") if p.rigid else None})
    return {"model": "modal", "modes": modes, "rigid_body": {"gain": _value(r, "rigid.gain")} if p.rigid else None,
            "lag_hz": _value(r, "lag_hz") if "lag_hz" in r.values else None,
            "delay_s": _value(r, "delay_s") if "delay_s" in r.values else {"value": p.fixed_delay, "stderr": None},
            "gains_by_measurement": per, "measured": measured, **_solver_json(r, p), "bic": mr.bic,
            "candidates": mr.candidates, "departures": mr.departures, "distortion": mr.distortion}


def _solver_json(r, p) -> dict:
    """The solver's part of a ``fit.json`` entry (any fit): the varied parameters and the fit's figures."""
    params = {n: {"value": r.values[n], "stderr": r.stderr[n], "vary": True, "at_bound": r.at_bound[n],
                  "flags": list(r.flags.get(n, []))} for n in r.names}
    for n in r.names:
        if r.stderr[n] is None:
            params[n]["stderr_reason"] = r.stderr_reason.get(n)
    return {"parameters": params, "residual_rms_db": r.residual_rms_db, "residual_rms_deg": r.residual_rms_deg,
            "cost": r.cost, "nfev": r.nfev, "success": r.success, "message": r.message,
            "identifiability": r.identifiability, "starts": r.starts, "points": int(p.f.size)}


def modal_plant_data(mr, V_s) -> dict:
    """The ``plant`` mapping (``kind: modal``) of a modal fit (the first measurement's gains)."""
    m = mr.models[0]
    out = {"kind": "modal", "modes": [{"f_hz": x.f_hz, "zeta": x.zeta, "gain": x.gain} for x in m.modes],
           "rigid_body": {"gain": m.rigid_gain} if m.rigid_gain is not None else None, "delay_s": m.delay_s}
    if m.lag_hz is not None:
        out["lag_hz"] = m.lag_hz
    if V_s is not None:
        out["V_s"] = V_s
    return out


def rational_plant_data(r, p, V_s) -> dict:
    """The ``plant`` mapping (``kind: transfer_function``, zeros/poles/gain in rad/s) of a rational fit."""
    z, q, k, tau = p.roots(r.x)
    def root(a):
        return float(a.real) if abs(a.imag) < 1e-12 * max(abs(a), 1e-300) else [float(a.real), float(a.imag)]
    out = {"kind": "transfer_function", "zeros": [root(a) for a in z], "poles": [root(a) for a in q],
           "gain": float(k), "delay_s": float(tau)}
    if V_s is not None:
        out["V_s"] = V_s
    return out


def _fitted_config(loaded, plant: dict, folder: Path) -> dict:
    """The config with the fitted plant; a measured plant's files become ``targets.measured_frf`` (inlined)."""
    data = portable_data(loaded, folder)
    data["plant"] = plant
    if not plant_kind(loaded.config.plant).has_model:
        cfg_plant = loaded.config.plant
        targets = data.setdefault("targets", {}) or {}
        data["targets"] = targets
        targets.setdefault("measured_frf", {
            "files": [relative_name(d.file, folder) for d in cfg_plant.data], "measured": cfg_plant.measured,
            "open_loop_unstable": cfg_plant.open_loop_unstable,
            "data": [d.model_dump() for d in cfg_plant.data]})
    return data


def _any_stage(loaded, options: FitOptions, meas: list[Measurement], which: str,
               progress: Progress | None) -> CommandResult:
    """``fit --model modal`` or ``--model rational``: no start values, for any stage."""
    cfg = loaded.config
    fs = cfg.fit or FitSpec()
    measured = _measured_kind(loaded, options)
    Ts = cfg.sampling.Ts if measured == "sampled" else None
    weighting = fs.weighting if cfg.fit is not None and "weighting" in cfg.fit.model_fields_set else "auto"
    files = ", ".join(sorted({m.frf.file for m in meas})) or loaded.file
    if any(m.transfer != "u_pwm->x" for m in meas):
        raise ConfigError(f"the {which} fit takes position FRFs (--position), not --current", "--current")
    V_s = getattr(cfg.plant, "V_s", None)
    report = (lambda done, total: progress(which, done, total)) if progress else None
    evals = (lambda n: progress(f"{which}: least-squares evaluations", n)) if progress else None
    try:
        if which == "modal":
            mr = fit_modal(meas, options.modes, options.rigid_body, Ts, weighting, fs.emphasis, options.starts,
                           options.seed, lag=options.lag, progress=report, evaluations=evals)
            r, p = mr.fit, mr.problem
            doc = modal_json(mr, measured)
            plant = modal_plant_data(mr, V_s)
        else:
            if options.poles is None:
                raise ConfigError("--model rational needs --poles P (and --zeros Z, default P - 2)", "--poles")
            nz = options.zeros if options.zeros is not None else max(options.poles - 2, 0)
            r, p = fit_rational(meas, options.poles, nz, Ts, weighting, fs.emphasis, options.starts, options.seed,
                                evaluations=evals)
            doc = {"model": "rational", **_solver_json(r, p), "measured": measured,
                   "delay_s": {"value": r.values["delay_s"], "stderr": r.stderr["delay_s"]}}
            plant = rational_plant_data(r, p, V_s)
            doc["plant"] = plant
    except FitError as exc:
        raise FitError(f"{files}: {exc}") from None
    doc["interrupted"] = bool(r.interrupted)
    doc["measurements"] = [{"file": m.frf.file, "transfer": m.transfer, "points": int(m.frf.f_hz.size),
                            "f_min_hz": float(m.frf.f_hz[0]), "f_max_hz": float(m.frf.f_hz[-1])} for m in meas]
    problems, results = {which: p}, {which: r}
    msgs = [f"warning: {w}" for w in r.warnings]
    if which == "modal":
        msgs += [f"warning: {w}" for w in mr.warnings]
        flagged = [f"{n} ({', '.join(f)})" for n, f in r.flags.items() if f and not n.startswith(("delay", "rigid"))]
        if flagged:
            msgs.append("warning: flagged: " + "; ".join(flagged[:4]) + (f" and {len(flagged) - 4} more" if
                                                                          len(flagged) > 4 else ""))
        if mr.distortion is not None:
            dd = mr.distortion
            msgs.append(f"warning: the residual is {dd['median_sigmas']:.3g} standard deviations of the measurement's "
                        f"noise (median over {dd['lines']} lines, {dd['fraction_above_3_sigma'] * 100:.0f} % above 3): "
                        "a distortion (a nonlinearity, or dynamics of another kind) the model does not hold, not "
                        "fitted as more modes")
    deps = doc.get("departures") or []
    msgs += [f"note: the model leaves {Path(d['file']).name}'s uncertainty from {d['band_hz'][0]:.4g} to "
             f"{d['band_hz'][1]:.4g} Hz ({d['points']} lines, up to {d['worst_sigma']:.1f} standard deviations)"
             for d in deps[:3]]
    if len(deps) > 3:
        msgs.append(f"note: and {len(deps) - 3} more such band(s) (fit.json departures)")
    others = getattr(cfg.plant, "data", None) or []
    if not options.position and not fs.measurements and len(others) > 1:
        msgs.append(f"note: fitted to the plant's first measurement, {Path(others[0].file).name}; the "
                    f"{len(others)} measurements are in fitted.yaml's targets.measured_frf (for several positions of one stage "
                    f"sharing the poles, give each with --position)")
    status = "interrupted" if r.interrupted else "failed" if options.strict and r.warnings else "ok"
    return _fit_result(loaded, doc, lambda folder: _fitted_config(loaded, plant, folder), status, tuple(msgs),
                       results, _fit_figures(problems, results, r))
