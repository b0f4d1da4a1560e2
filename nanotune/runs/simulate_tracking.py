"""``nanotune simulate --reference``: tracking of a periodic reference (Eielsen et al., Table II)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from nanotune.config.units import units_of
from nanotune.design.repetitive import butterworth, optimal_delta, rc_filters
from nanotune.errors import ConfigError
from nanotune.io.csv_tables import read_columns
from nanotune.kinds import build_controller, controller_kind, repetitive_design
from nanotune.pipeline.system import build_system, require_model
from nanotune.report.terminal import tracking_table
from nanotune.runs.common import Progress, SimulateData, select_controllers
from nanotune.runs.options import SimulateOptions
from nanotune.runs.result import CommandResult, FigureSpec, make_result
from nanotune.simulate.tracking import reference_fn, simulate_tracking

#: samples of a table reference's period used to tune delta (eq. 27)
TABLE_SAMPLES = 8192


def sampled_config(cfg):
    """The config in the hybrid domain when it is analysed continuously: the loop that runs is sampled."""
    if cfg.analysis.domain != "continuous":
        return cfg
    return cfg.model_copy(update={"analysis": cfg.analysis.model_copy(update={"domain": "hybrid"})})


def sampled_run(loaded, options: SimulateOptions, what: str) -> tuple:
    """What a run of the sampled loop starts from: the config (sampled), its notes, the controllers, the system.

    Refuses a plant without a model or a discrete one (the loop runs the continuous plant's ZOH samples).
    """
    cfg = sampled_config(loaded.config)
    notes: list[str] = []
    names = select_controllers(cfg, options.controller, loaded.file, notes)
    system = build_system(cfg)
    require_model(system, what)
    if system.plant.Ts is not None:
        raise ConfigError(f"{what} needs a continuous plant model", loaded.file, "plant.Ts")
    return cfg, notes, names, system


def _table_reference(path: str, file) -> np.ndarray:
    """One period from a CSV (first column time or phase, second the value), as ``(phase, value / peak)``."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("expected triangle, sine or a CSV file of one period", "--reference")
    _, cols, _ = read_columns(p, 4, "a reference period")
    if len(cols) < 2:
        raise ConfigError(f"expected two columns (time or phase, value), got {len(cols)}", str(p))
    t, v = np.asarray(cols[0], dtype=float), np.asarray(cols[1], dtype=float)
    if t.size < 4 or np.any(np.diff(t) <= 0):
        raise ConfigError("a reference table needs at least 4 rows with increasing time", str(p), "column 1")
    span = t[-1] - t[0] + (t[1] - t[0])  # the period: one step past the last row
    peak = np.max(np.abs(v))
    if peak == 0:
        raise ConfigError("the reference table is zero", str(p), "column 2")
    return np.column_stack([(t - t[0]) / span, v / peak])


def _measured_filter(spec, Ts: float):
    """The controller's filter on the measurement (a damping PI's ``W_r``), discretised, or ``None``."""
    fc = controller_kind(spec).measurement_filter_hz(spec)
    import scipy.signal  # here: its import takes 2 s

    return None if fc is None else scipy.signal.bilinear(*butterworth(2, fc), 1.0 / Ts)


def tracking(loaded, options: SimulateOptions, progress: Progress | None = None) -> CommandResult:
    """The tracking simulation (computes): ``simulate.json`` and three figures.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : SimulateOptions
        ``reference``, ``f_p``, ``amplitude``, ``smooth``, ``periods`` and the controllers.
    progress : callable, optional
        ``progress(controller, done, total)``.

    Returns
    -------
    CommandResult
        ``data`` is a :class:`~nanotune.runs.common.SimulateData` (the runs, the system).
    """
    cfg, notes, names, system = sampled_run(loaded, options, "simulate --reference")
    table = None
    shape = options.reference
    if shape not in ("triangle", "sine"):
        table = _table_reference(shape, loaded.file)
        shape = "table"
    ref = reference_fn(shape, options.smooth, table)
    periods_rc = [cfg.controllers[n].repetitive.period for n in names
                  if getattr(cfg.controllers[n], "repetitive", None) is not None]
    f_p = options.f_p or (1.0 / periods_rc[0] if periods_rc else None)
    if f_p is None:
        raise ConfigError("--f-p is needed: no selected controller has a repetitive period", "--f-p")
    V_s = cfg.plant.V_s
    runs = {}
    t0 = time.perf_counter()
    for i, name in enumerate(names):
        spec = cfg.controllers[name]
        rc = getattr(spec, "repetitive", None)
        if rc is not None:
            upd = {"period_s": 1.0 / f_p, "f_p_hz": None}
            if abs(rc.period * f_p - 1.0) > 1e-12:
                notes.append(f"note: {name}: repetitive period set to the reference's 1/f_p = {1.0 / f_p:.6g} s "
                             f"(configured {rc.period:.6g} s)")
            if rc.delta_s == "auto":  # tune delta (eq. 27) for the reference actually tracked
                if shape == "table":
                    ph = np.arange(TABLE_SAMPLES) / TABLE_SAMPLES
                    upd["delta_s"] = optimal_delta(rc_filters(repetitive_design(rc))[0], 1.0 / f_p, ref(ph))
                else:
                    upd["reference"] = rc.reference.model_copy(update={"shape": shape, "smooth": options.smooth})
            spec = spec.model_copy(update={"repetitive": rc.model_copy(update=upd)})
        ctrl = build_controller(spec, system.plant, system.Ts)
        run = simulate_tracking(system.plant_d, ctrl, ref, f_p, options.amplitude, options.periods, V_s,
                                _measured_filter(spec, system.Ts))
        fig = dict(run.figures)
        if ctrl.plugin is not None:
            fig["repetitive"] = dict(ctrl.plugin.info)
        runs[name] = (run, fig)
        if progress:
            progress("tracking", i + 1, len(names))
    doc = {"mode": "tracking", "controllers": {n: f for n, (_, f) in runs.items()},
           "reference": {"shape": options.reference, "f_p_hz": f_p, "amplitude_m": options.amplitude,
                         "smooth": options.smooth if shape == "triangle" else None},
           "Ts": system.Ts, "domain": system.sampled.domain, "elapsed_s": time.perf_counter() - t0}
    rr = {n: r for n, (r, _) in runs.items()}
    T = "nanotune.report.trackplots:"
    figures = (FigureSpec("tracking_transient.png", T + "plot_transient", (rr,)),
               FigureSpec("tracking_steady_state.png", T + "plot_steady_state", (rr, V_s)),
               FigureSpec("tracking_error_psd.png", T + "plot_error_psd", (rr, f_p, system.Ts)))
    saturated = [f"warning: {n}: the control signal reaches the actuator limit +-{V_s:g} V (saturated)"
                 for n, (_, f) in runs.items() if f["saturated"]]
    unconverged = [f"warning: {n}: not converged within {options.periods} periods (--periods)"
                   for n, (_, f) in runs.items() if f["periods_to_converge"] is None]
    return make_result("simulate", doc, "simulate.json", messages=tuple(notes + saturated + unconverged),
                       data=SimulateData(rr, system), figures=figures,
                       tables=lambda res: [tracking_table(res.document)], loaded=loaded, resolved=False,
                       units=units_of(loaded.config))
