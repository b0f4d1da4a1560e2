"""``nanotune robust``: the nominal controller on plants drawn within +-spread; files and histograms."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from rich.markup import escape
from rich.table import Table
from rich.text import Text

from nanotune.config.resolve import read_measurements
from nanotune.config.schema import MeasurementSpec, RobustSpec
from nanotune.config.units import units_of
from nanotune.errors import ConfigError, ModelError, NanotuneError
from nanotune.io.results import write_csv
from nanotune.kinds import build_controller, plant_kind, plant_parameters
from nanotune.pipeline.system import analyse, build_system, measured_system, measurement_contradictions
from nanotune.report.terminal import measured_table, robust_table
from nanotune.robust.montecarlo import FIGURES, monte_carlo
from nanotune.runs.common import Progress, select_one
from nanotune.runs.options import RobustOptions
from nanotune.runs.result import Artifact, CommandResult, FigureSpec, make_result, write_result


def _parameters(cfg, options: RobustOptions, rs: RobustSpec, file: str) -> list[str] | None:
    params = list(options.parameters or rs.parameters or [])
    try:
        have = list(plant_parameters(cfg.plant))
    except ModelError as exc:
        raise ConfigError(str(exc), file, "plant") from None
    for p in params:
        if p not in have:
            raise ConfigError(f"{p!r} is not a varied parameter of the plant (have: {', '.join(have)})",
                              "--parameter")
    return params or None


def write_samples_csv(path: Path, r) -> None:
    """``robust_samples.csv``: one row per drawn plant (figures, then the drawn values)."""
    header = ["index", "stable", "spectral_radius", *FIGURES, *r.parameters]
    rows = []
    for i, (d, x) in enumerate(zip(r.draws, r.results, strict=True)):
        vals = [x.get(k) for k in ("spectral_radius", *FIGURES)]
        rows.append([str(i), str(x["stable"]).lower()] + ["" if v is None else f"{v:.8g}" for v in vals]
                    + [f"{d[p]:.8g}" for p in r.parameters])
    write_csv(path, header, rows)


#: the figures of each measurement in ``robust --frd`` (``robust.json`` ``measured``, ``robust_measured.csv``)
MEASURED_FIGURES = ("f3db_hz", "t_peak_db", "s_peak_db", "s_1hz", "rms_m_total", "modulus_margin", "disk_margin",
                    "phase_margin_deg", "gain_margin_db", "crossover_hz")


@dataclass(frozen=True)
class MeasuredComparison:
    """``robust --frd``: the nominal controller on the model (if any) and on each measured FRF.

    Attributes
    ----------
    controller : str
        The controller.
    nominal : dict or None
        Its figures on the config's plant (``None`` when that is itself a measurement).
    measured : dict
        File name -> its figures (:data:`MEASURED_FIGURES`, ``stable`` and ``verdict``).
    analyses : dict
        File name -> :class:`~nanotune.pipeline.system.Analysis` (for the figure).
    """

    controller: str
    nominal: dict | None
    measured: dict
    analyses: dict

    @property
    def stable_fraction(self) -> float:
        """Fraction of the measurements on which the loop is stable."""
        return sum(m["stable"] for m in self.measured.values()) / len(self.measured)


def figures_of(a) -> dict:
    """``stable``, ``verdict`` (Nyquist on a measurement, else from the poles) and :data:`MEASURED_FIGURES` of an analysis."""
    mf = a.margin_figures
    out = {"stable": a.stable,
           "verdict": a.stability["verdict"] if a.stability else ("stable" if a.stable else "unstable"),
           "f3db_hz": a.f3db_hz, "t_peak_db": a.t_peak_db, "s_peak_db": a.s_peak_db, "s_1hz": a.s_1hz,
           "rms_m_total": None if "rms_m" in a.notes else a.budget.rms_m["total"], **mf,
           "crossover_hz": a.crossover_hz if math.isfinite(a.crossover_hz) else None}
    if not a.stable:  # an unstable (or unknown) loop's figures are not results
        out.update({k: None for k in MEASURED_FIGURES})
    return out


def _measured(loaded, options: RobustOptions) -> CommandResult:
    """``robust --frd``: the nominal controller on each measured FRF (and on the model), side by side."""
    cfg = loaded.config
    name = select_one(cfg, options.controller, loaded.file)
    spec = None  # without --frd: the measured plant's own files
    if options.frd:
        data = read_measurements(list(options.frd), Path.cwd(), "--frd")
        spec = MeasurementSpec(files=tuple(d["file"] for d in data), measured=options.frd_measured, data=data,
                               integrators=options.frd_integrators, sign=options.frd_sign)
    try:
        system = build_system(cfg)
        ctrl = build_controller(cfg.controllers[name], system.plant, system.Ts, system.sampled.continuous)
        nominal = None if system.measured else figures_of(analyse(system, ctrl, name))
        m = measured_system(cfg, spec) if spec is not None else system
        checks = () if system.measured else tuple(measurement_contradictions(system, m))
        analyses = {Path(s.sampled.file).name: analyse(s, ctrl, name) for s in (m, *m.others)}
    except ConfigError:
        raise
    except NanotuneError as exc:
        raise type(exc)(f"{loaded.file}: {exc}") from None
    r = MeasuredComparison(name, nominal, {f: figures_of(a) for f, a in analyses.items()}, analyses)
    doc = {"controller": name, "mode": "measured", "samples": len(analyses), "samples_requested": len(analyses),
           "spread": None, "seed": None, "parameters": [], "stable_fraction": r.stable_fraction,
           "nominal": nominal, "measured": r.measured,
           "measured_contains": options.frd_measured if spec is not None else cfg.plant.measured,
           "stability": {f: a.stability for f, a in analyses.items()}, "interrupted": False}
    header = ["file", "stable", "verdict", *MEASURED_FIGURES]
    rows = [["model" if f is None else f, str(x["stable"]).lower(), x["verdict"]]
            + ["" if x.get(k) is None else f"{x[k]:.8g}" for k in MEASURED_FIGURES]
            for f, x in ([(None, nominal)] if nominal else []) + list(r.measured.items())]
    status, messages = "ok", checks
    if r.stable_fraction < options.min_stable:
        bad = ", ".join(f for f, x in r.measured.items() if not x["stable"])
        status, messages = "failed", (f"UNMET stable on {r.stable_fraction * 100:.0f} % of the measurements < "
                                      f"{options.min_stable * 100:g} % (--min-stable): not stable on {bad}",) + checks
    return make_result("robust", doc, "robust.json", status=status, messages=messages, data=r,
                       artifacts=(Artifact("robust_measured.csv", lambda path: write_csv(path, header, rows)),),
                       figures=(FigureSpec("robust_measured.png", "nanotune.report.robustplots:plot_measured", (r,)),),
                       tables=lambda res: [measured_table(res.data, res.units)], loaded=loaded, resolved=False,
                       units=units_of(cfg))


def _drivers_tables(result) -> list:
    r = result.data
    d = Table(title="what drives instability: rank correlation of each drawn value with the spectral radius")
    for c in ("parameter", "rank correlation"):
        d.add_column(c, justify="right")
    for x in r.drivers()[:8]:
        d.add_row(escape(x["parameter"]), f"{x['rank_correlation']:+.3f}")
    return [robust_table(r, result.units), d,
            Text(f"least stable sample #{r.worst['index']}: spectral radius {r.worst['spectral_radius']:.6f}")]


def robust(loaded, options: RobustOptions, progress: Progress | None = None) -> CommandResult:
    """``robust`` (computes; :func:`~nanotune.runs.result.write_result` writes).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : RobustOptions
        Controller, samples, spread, parameters, seed, workers.
    progress : callable, optional
        ``progress("robust", done, total)``.

    Returns
    -------
    CommandResult
        ``robust.json``, ``robust_samples.csv``, ``robust_histograms.png``; ``data`` the
        :class:`~nanotune.robust.montecarlo.RobustResult`, or with ``options.frd`` (or for a measured plant:
        its own files, the set the design must hold on) a :class:`MeasuredComparison` (``robust_measured.csv``
        and ``robust_measured.png`` instead of the samples and histograms).
    """
    if options.frd or not plant_kind(loaded.config.plant).has_model:  # a measured plant: each of its files
        return _measured(loaded, options)
    cfg = loaded.config.model_copy(update={"reference": None})  # robust's figures are the noise budget's
    rs = cfg.robust or RobustSpec()
    name = select_one(cfg, options.controller, loaded.file)
    params = _parameters(cfg, options, rs, loaded.file)
    samples = options.samples or rs.samples
    report = (lambda n: progress("robust", n, samples)) if progress else None
    r = monte_carlo(cfg, name, samples, options.spread if options.spread is not None else rs.spread, options.seed,
                    params, options.workers, report, scheduler=options.scheduler)
    doc = r.summary() | {"samples_requested": samples}
    status, messages = "ok", ()
    if r.interrupted:
        status, messages = "interrupted", (f"interrupted after {r.samples} of {samples} draws",)
    elif r.stable_fraction < options.min_stable:
        top = ", ".join(f"{d['parameter']} ({d['rank_correlation']:+.2f})" for d in r.drivers()[:3])
        status, messages = "failed", (f"UNMET stable fraction {r.stable_fraction * 100:.1f} % < "
                                      f"{options.min_stable * 100:g} % (--min-stable); instability driven most by: "
                                      f"{top}",)
    return make_result("robust", doc, "robust.json", status=status, messages=messages, data=r,
                       artifacts=(Artifact("robust_samples.csv", lambda path: write_samples_csv(path, r)),),
                       figures=(FigureSpec("robust_histograms.png", "nanotune.report.robustplots:plot_histograms",
                                           (r,)),),
                       tables=_drivers_tables, loaded=loaded, resolved=False, units=units_of(cfg))


def robust_into(loaded, options: RobustOptions, folder: Path, *, progress: Progress | None = None) -> CommandResult:
    """:func:`robust`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(robust(loaded, options, progress), folder)
