"""The command table: every command, with its options, compute function, result file, result keys and sweep metrics.

The one home of a command. The CLI takes its flags' defaults and help from
:data:`nanotune.runs.flags.FLAGS` (the entries the options models are built from) and runs a
config command through :attr:`Command.run` (compute, then :func:`~nanotune.runs.result.write_result`);
a sweep validates its ``command`` and ``options`` against the table, runs jobs through it and reads
each job's headline figures with :attr:`Command.metrics` and the keys a requirement may name with
:attr:`Command.result_keys` (declared beside each document's builder, checked against the documents
the shipped configs give); the Python API (:mod:`nanotune.api`) computes through
:attr:`Command.compute` and writes only when asked. Adding a command: a compute function returning a
:class:`~nanotune.runs.result.CommandResult`, its options' entries in
:data:`~nanotune.runs.flags.FLAGS`, an options model, and one :class:`Command` entry here.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from nanotune.optimize.outputs import OPTIMIZE_KEYS
from nanotune.robust.montecarlo import ROBUST_KEYS
from nanotune.runs.budgetdoc import CONTROLLER_KEYS
from nanotune.runs.options import (
    BudgetOptions,
    ExciteOptions,
    ExportOptions,
    FitOptions,
    FrfOptions,
    OptimizeOptions,
    RobustOptions,
    SimulateOptions,
    TrajectoryOptions,
)
from nanotune.runs.result import write_result


@dataclass(frozen=True)
class Command:
    """One command.

    Attributes
    ----------
    name : str
        The command's name.
    options : type or None
        Its options model (:mod:`nanotune.runs.options`), built from the command's
        :data:`~nanotune.runs.flags.FLAGS` entries (``None``: arguments of its own, see the CLI).
    computer : str or None
        ``"module:function"`` of its compute function, imported on first use (:attr:`compute`): a command
        loads only its own modules (``budget`` does not load ``fit``'s :mod:`scipy.stats`); ``None`` for a
        command that prints and writes no result document (``describe``, ``init``).
    result_file : str or None
        Its main result document.
    result_keys : tuple of str
        The keys of that document a sweep requirement may name.
    per_controller : bool
        Requirements name ``controllers.NAME.KEY`` (else ``KEY...``).
    metrics : callable
        ``metrics(doc) -> dict``: the headline figures of a job for a sweep's summary.
    sweepable : bool
        A sweep may run it: it takes a config (``excite``, ``frf``, ``compare``, ``encoder`` take files).
    """

    name: str
    options: type | None
    computer: str | None
    result_file: str | None
    result_keys: tuple = ()
    per_controller: bool = False
    metrics: Callable[[dict], dict] = lambda doc: {}
    sweepable: bool = True

    @property
    def compute(self) -> Callable:
        """``compute(loaded, options, progress=None) -> CommandResult`` (a command that is not :attr:`sweepable`: files)."""
        module, func = self.computer.split(":")
        return getattr(importlib.import_module(module), func)

    @property
    def run(self) -> Callable:
        """``run(loaded, options, folder, *, progress=None) -> CommandResult``: compute, then write into ``folder``."""
        compute = self.compute

        def run(loaded, options, folder: Path, *, progress=None):
            return write_result(compute(loaded, options, progress), folder)

        return run

    def default_out(self, config: Path) -> Path:
        """The default results folder of a config: ``results/<stem>/`` (budget) or ``results/<stem>_<command>/``.

        A config that nanotune wrote into a results folder (``tuned.yaml``, ``fitted.yaml``) names its
        results after that folder, so that a second project's run does not replace the first's.
        """
        config = Path(config)
        stem = config.stem
        if stem in ("tuned", "fitted", "config.resolved"):
            stem = f"{Path(os.path.realpath(config)).parent.name}_{stem}"
        return Path("results") / (stem if self.name == "budget" else f"{stem}_{self.name}")


def _budget_metrics(doc: dict) -> dict:
    out = {}
    for name, c in doc.get("controllers", {}).items():
        out[f"{name}.f3db_hz"] = c.get("f3db_hz")
        out[f"{name}.rms_m_total"] = (c.get("rms_m") or {}).get("total")
        out[f"{name}.stable"] = c.get("stable")
    return out


def _optimize_metrics(doc: dict) -> dict:
    return {"cost": doc.get("cost"), "f3db_hz": doc.get("f3db_hz"), "rms_m_total": (doc.get("rms_m") or {}).get("total"),
            "t_peak_db": doc.get("t_peak_db"), "stable": doc.get("stable")}


def _robust_metrics(doc: dict) -> dict:
    return {"stable_fraction": doc.get("stable_fraction"), "f3db_hz_p50": (doc.get("f3db_hz") or {}).get("p50"),
            "rms_m_total_p50": (doc.get("rms_m_total") or {}).get("p50")}


def _fit_metrics(doc: dict) -> dict:
    return {"residual_rms_db": doc.get("residual_rms_db"), "residual_rms_deg": doc.get("residual_rms_deg"),
            "success": doc.get("success")}


def _simulate_metrics(doc: dict) -> dict:
    if doc.get("mode") == "tracking":
        return {f"{n}.me_rel": c.get("me_rel") for n, c in (doc.get("controllers") or {}).items()}
    return {f"{n}.rms_sim_m_total": (c.get("rms_sim_m") or {}).get("total")
            for n, c in (doc.get("controllers") or {}).items()}


def _export_metrics(doc: dict) -> dict:
    return {f"{n}.nx": e.get("nx") for n, e in (doc.get("controllers") or {}).items()}


#: the keys of fit.json (a physical model's and ``--model modal``/``rational``'s; ``models`` with ``both``)
FIT_KEYS = ("schema_version", "model", "parameters", "residual_rms_db", "residual_rms_deg", "cost", "nfev", "success",
            "message", "identifiability", "starts", "points", "models", "interrupted", "measurements", "modes",
            "rigid_body", "delay_s", "lag_hz", "measured", "candidates", "order", "weighting", "flags", "distortion",
            "departures", "warnings", "plant", "band_hz", "stderr", "correlation", "bic", "gains_by_measurement")
#: the keys of a controller's entry in simulate.json (noise runs and step; tracking with --reference)
SIMULATE_KEYS = ("rise_time_s", "overshoot_pct", "settling_time_s", "u_peak_v", "saturated", "saturated_step",
                 "saturated_noise", "rms_sim_m", "rms_deb_m", "rms_sim_sampled_m", "rms_deb_sampled_m",
                 "rms_sim_continuous_m", "rms_deb_continuous_m", "rms_sim_rel_uncertainty",
                 "rms_sim_continuous_rel_uncertainty", "oversample", "duration_s", "realizations",
                 "effective_duration_s", "step_m", "me_m", "me_rel", "rmse_m", "rmse_rel", "me_measured_m",
                 "me_measured_rel", "rmse_measured_m", "rmse_measured_rel", "periods", "periods_to_converge",
                 "periods_to_steady_state", "period_me_m", "u_limit_v", "repetitive", "tracking")
EXPORT_KEYS = ("schema_version", "controllers", "Ts", "u_limit")

COMMANDS: dict[str, Command] = {c.name: c for c in (
    Command("budget", BudgetOptions, "nanotune.runs.budget:budget", "budget.json", CONTROLLER_KEYS, True,
            _budget_metrics),
    Command("optimize", OptimizeOptions, "nanotune.runs.optimize:optimize", "optimize.json", OPTIMIZE_KEYS, False,
            _optimize_metrics),
    Command("fit", FitOptions, "nanotune.runs.fit:run_fit", "fit.json", FIT_KEYS, False, _fit_metrics),
    Command("simulate", SimulateOptions, "nanotune.runs.simulate:simulate", "simulate.json", SIMULATE_KEYS, True,
            _simulate_metrics),
    Command("robust", RobustOptions, "nanotune.runs.robust:robust", "robust.json", ROBUST_KEYS, False,
            _robust_metrics),
    Command("export", ExportOptions, "nanotune.runs.export:export", "export.json", EXPORT_KEYS, False,
            _export_metrics),
    Command("excite", ExciteOptions, "nanotune.runs.measure:excite", "excite.json", sweepable=False),
    Command("trajectory", TrajectoryOptions, "nanotune.runs.trajectory:trajectory", "trajectory.json",
            sweepable=False),
    Command("frf", FrfOptions, "nanotune.runs.measure:frf", "frf.json", sweepable=False),
    Command("compare", None, "nanotune.runs.compare:compare", "compare.json", sweepable=False),
    Command("encoder", None, "nanotune.runs.encoder:encoder", "encoder.json", sweepable=False),
    Command("sweep", None, None, "sweep.json", sweepable=False),
    Command("describe", None, None, None, sweepable=False),
    Command("init", None, None, None, sweepable=False),
)}
#: the commands a sweep may run
SWEEPABLE = tuple(n for n, c in COMMANDS.items() if c.sweepable)

__all__ = ["COMMANDS", "Command", "SWEEPABLE"]
