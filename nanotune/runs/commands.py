"""The command table: per command its options, run function, result file, default folder, sweep metrics.

The one home of a command. The CLI takes its flags' defaults and help from
:data:`nanotune.runs.flags.FLAGS` (the entries the options models are built from) and runs
through :attr:`Command.run`; a sweep validates its ``command`` and ``options`` against the
table, runs jobs through it and reads each job's headline figures with :attr:`Command.metrics`
and the keys a requirement may name with :attr:`Command.result_keys`; the Python API
(:mod:`nanotune.api`) runs any command through it. Adding a command: a ``*_into`` run function,
its options' entries in :data:`~nanotune.runs.flags.FLAGS`, an options model, and one
:class:`Command` entry here.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from nanotune.report.budgetdocs import CONTROLLER_KEYS
from nanotune.runs.options import (
    BudgetOptions,
    ExportOptions,
    FitOptions,
    OptimizeOptions,
    RobustOptions,
    SimulateOptions,
)


@dataclass(frozen=True)
class Command:
    """One command.

    Attributes
    ----------
    name : str
        The command's name.
    options : type
        Its options model (:mod:`nanotune.runs.options`), built from the command's
        :data:`~nanotune.runs.flags.FLAGS` entries.
    runner : str
        ``"module:function"`` of the run function, imported on first use (:attr:`run`): a command
        loads only its own modules (``budget`` does not load ``fit``'s :mod:`scipy.stats`).
    result_file : str
        Its main result document.
    result_keys : tuple of str
        The keys of that document a sweep requirement may name.
    per_controller : bool
        Requirements name ``controllers.NAME.KEY`` (else ``KEY...``).
    metrics : callable
        ``metrics(doc) -> dict``: the headline figures of a job for a sweep's summary.
    """

    name: str
    options: type
    runner: str
    result_file: str
    result_keys: tuple
    per_controller: bool
    metrics: Callable[[dict], dict]

    @property
    def run(self) -> Callable:
        """``run(loaded, options, folder, *, progress=None) -> Outcome``: the command's run function."""
        module, func = self.runner.split(":")
        return getattr(importlib.import_module(module), func)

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


COMMANDS: dict[str, Command] = {c.name: c for c in (
    Command("budget", BudgetOptions, "nanotune.runs.budget:budget_into", "budget.json", CONTROLLER_KEYS, True, _budget_metrics),
    Command("optimize", OptimizeOptions, "nanotune.runs.optimize:optimize_into", "optimize.json",
            ("controller", "kind", "weights", "parameters", "varied", "cost", "start_cost", "terms", "f3db_hz",
             "rms_m", "t_peak_db", "s_peak_db", "s_1hz", "stable", "margins", "nfev", "nfail", "nit", "elapsed_s",
             "success", "message", "interrupted", "best_start", "starts", "at_bound"), False, _optimize_metrics),
    Command("fit", FitOptions, "nanotune.runs.fit:fit_into", "fit.json",
            ("model", "parameters", "residual_rms_db", "residual_rms_deg", "cost", "nfev", "success", "message",
             "identifiability", "starts", "points", "models", "interrupted", "measurements", "modes", "delay_s",
             "candidates"), False, _fit_metrics),
    Command("simulate", SimulateOptions, "nanotune.runs.simulate:simulate_into", "simulate.json",
            ("rise_time_s", "overshoot_pct", "settling_time_s", "u_peak_v", "saturated", "saturated_step",
             "saturated_noise", "rms_sim_m", "rms_deb_m", "rms_sim_rel_uncertainty", "duration_s", "realizations",
             "effective_duration_s", "step_m", "me_m", "me_rel", "rmse_m", "rmse_rel", "me_measured_m",
             "me_measured_rel", "rmse_measured_m", "rmse_measured_rel", "periods", "periods_to_converge",
             "periods_to_steady_state", "period_me_m", "u_limit_v", "repetitive"), True, _simulate_metrics),
    Command("robust", RobustOptions, "nanotune.runs.robust:robust_into", "robust.json",
            ("controller", "samples", "samples_requested", "spread", "seed", "parameters", "stable_fraction",
             "f3db_hz", "s_peak_db", "t_peak_db", "rms_m_total", "worst", "drivers", "interrupted"), False,
            _robust_metrics),
    Command("export", ExportOptions, "nanotune.runs.export:export_into", "export.json", ("controllers", "Ts", "u_limit"), False,
            _export_metrics),
)}

__all__ = ["COMMANDS", "Command"]
