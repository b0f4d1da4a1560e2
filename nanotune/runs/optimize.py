"""``nanotune optimize``: tune a controller, write the tuned config, gains, budget and figures."""

from __future__ import annotations

import time
from pathlib import Path

from rich.text import Text

from nanotune.config.base import Param
from nanotune.config.units import units_of
from nanotune.errors import ConfigError
from nanotune.io.results import write_json, write_yaml
from nanotune.kinds import controller_kind
from nanotune.optimize.constraints import target_report
from nanotune.optimize.generic import find_params
from nanotune.optimize.measured import cost_function
from nanotune.optimize.outputs import controller_json, gains_json, optimize_json, tuned_data, weights_json
from nanotune.optimize.solver import best_of, run_multistart
from nanotune.pipeline.motion import feedforward_gains, named_gains, tuned_feedforward
from nanotune.pipeline.portable import portable_data
from nanotune.pipeline.system import analyse_files, build_system, measurement_contradictions
from nanotune.plant.structure import unit_of
from nanotune.report.terminal import optimize_table
from nanotune.runs.budget import budget_artifacts, budget_figures, margin_warnings
from nanotune.runs.budgetdoc import budget_json
from nanotune.runs.common import OptimizeData, Progress, select_one, with_schema
from nanotune.runs.options import OptimizeOptions
from nanotune.runs.result import Artifact, CommandResult, FigureSpec, make_result, write_result


def pick_controller(cfg, name: str | None, file: str) -> str:
    """The controller to tune: ``name``, else the first ``lqg_i``, else the first with varied parameters.

    Parameters
    ----------
    cfg : Config
        Validated config.
    name : str or None
        ``--controller``.
    file : str
        The config's name for messages.

    Returns
    -------
    str
        Controller name.
    """
    if name is not None:
        return select_one(cfg, name, file)
    for n, c in cfg.controllers.items():
        if controller_kind(c).tuning == "lqg_weights":
            return n
    for n, c in cfg.controllers.items():
        if any(p.vary for _, p in find_params(c)):
            return n
    ff = cfg.feedforward is not None and any(isinstance(g, Param) and g.vary for g in cfg.feedforward.gains().values())
    hint = (" (varied feedforward gains are set for the tuned controller: vary one of its parameters too)"
            if ff else "")
    raise ConfigError("no controller to optimise: an lqg_i, or parameters written as {value, vary: true, ...}" + hint,
                      file, "controllers")


def _tuned_yaml(loaded, name: str, w: dict, path: Path, feedforward: dict | None = None) -> None:
    """``tuned.yaml``: the config with the tuned values written in (a loop shape read from a file: its blocks)."""
    data = portable_data(loaded, path.parent)
    for term, g in (feedforward or {}).items():  # the least-squares feedforward gains, {value, vary} kept
        had = data["feedforward"].get(term)
        data["feedforward"][term] = {**had, "value": g} if isinstance(had, dict) else had
    spec = loaded.config.controllers[name]
    if spec.kind == "loop_shaping" and "file" in data["controllers"][name]:  # the tuned blocks written in
        c = data["controllers"][name]
        c.pop("file")
        c["blocks"] = [b.model_dump(exclude_none=True) for b in spec.blocks]
    write_yaml(path, tuned_data(data, name, w))


def _tuned_feedforward(system, ctrl):
    """The system with the varied feedforward gains at their least-squares optimum for the tuned controller.

    Returns the system (rebuilt with the gains written in when any varies) and the gains by term
    (``None`` without varied gains).
    """
    cfg = system.config
    if cfg.feedforward is None or cfg.reference is None or not feedforward_gains(system)[1]:
        return system, None
    gains = named_gains(tuned_feedforward(system, ctrl))
    spec = cfg.feedforward
    upd = {t: (getattr(spec, t).model_copy(update={"value": g}) if isinstance(getattr(spec, t), Param) else
               getattr(spec, t)) for t, g in gains.items()}
    return build_system(cfg.model_copy(update={"feedforward": spec.model_copy(update=upd)})), gains


def _optimize_tables(result) -> list:
    d = result.data
    return [optimize_table(result.document, d.tuned, d.before, d.start_cost),
            Text(f"{d.nfev} evaluations in {d.elapsed_s:.1f} s")]


def optimize(loaded, options: OptimizeOptions, progress: Progress | None = None) -> CommandResult:
    """``optimize``: tune a controller (computes; :func:`~nanotune.runs.result.write_result` writes).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : OptimizeOptions
        Controller and multi-start settings.
    progress : callable, optional
        ``progress("optimize", iteration, None, start=i, cost=J, f3db_hz=..., rms_m=...)`` per iteration.

    Returns
    -------
    CommandResult
        ``optimize.json``, ``gains.json``, ``tuned.yaml``, the tuned design's budget and figures;
        ``data`` an :class:`~nanotune.runs.common.OptimizeData`; status ``interrupted`` when Ctrl-C /
        SIGTERM stopped it (the best point so far is the result).

    Raises
    ------
    KeyboardInterrupt
        When interrupted before any start reported a point.
    """
    cfg = loaded.config
    name = pick_controller(cfg, options.controller, loaded.file)
    system = build_system(cfg)
    try:
        cf = cost_function(system, cfg.controllers[name], name=name)
    except ConfigError as exc:
        raise ConfigError(exc.message, loaded.file, exc.key_path) from None
    start_value = cf.evaluate(cf.space.x0)
    report = None
    if progress:
        def report(i, nit, cost, f3, rms, margins):
            progress("optimize", nit, None, start=i, cost=cost, f3db_hz=f3, rms_m=rms, margins=margins)
    t0 = time.perf_counter()
    results, interrupted = run_multistart(system, name, options.starts, options.seed, options.workers,
                                          options.max_iter, report, scheduler=options.scheduler,
                                          gradient_mode=options.gradient)
    elapsed = time.perf_counter() - t0
    if not results:
        raise KeyboardInterrupt
    best = best_of(results)
    ctrl = cf.controller(best.x)
    system, ff = _tuned_feedforward(system, ctrl)
    tuned = analyse_files(system, ctrl, name)
    before = analyse_files(system, cf.controller(cf.space.x0), name) if start_value.ok else None
    w = weights_json(cf.space, best.x)
    targets = target_report(system, ctrl, tuned, cfg.targets, cf.constraints)
    doc = optimize_json(results, best, tuned, cf.space, elapsed, interrupted, start_value.cost, name, targets)
    if ff is not None:
        doc["feedforward"] = ff
    units = tuple(unit_of(n) for n in system.plant.outputs)
    gains = with_schema(gains_json(ctrl, w, system.Ts, units) if cf.lqg else controller_json(ctrl, w))
    budget_doc = with_schema(budget_json([tuned], system))
    artifacts = (Artifact("gains.json", lambda path: write_json(path, gains)),
                 Artifact("tuned.yaml", lambda path: _tuned_yaml(loaded, name, w, path, ff)),
                 Artifact("budget.json", lambda path: write_json(path, budget_doc)), *budget_artifacts([tuned]))
    figures = [*budget_figures([tuned], system),  # the budget's and the tuning's, drawn together
               FigureSpec("convergence.png", "nanotune.report.plots:plot_convergence",
                          (best.history, cfg.targets, [r.history for r in results], cf.limits()))]
    if before is not None:
        figures.append(FigureSpec("st_before_after.png", "nanotune.report.plots:plot_st",
                                  ([before, tuned], ["start", "tuned"])))
    nfev = sum(r.nfev for r in results)
    unmet = tuple(f"UNMET target {t['name']}: {t['value']:.6g} (limit {t['limit']:.6g})" for t in targets
                  if not t["met"])
    notes = tuple(f"warning: {p} ended at its bound: the optimum may lie beyond it (widen min/max)"
                  for p in doc["at_bound"])
    if before is not None:  # a target the start met and the tuned design does not: say so
        was = {t["name"]: t["met"] for t in target_report(system, cf.controller(cf.space.x0), before, cfg.targets,
                                                          cf.constraints)}
        notes += tuple(f"warning: target {t['name']} was met by the start and is not after tuning (the cost traded "
                       f"it for its other terms; x_rms_max_m: {{limit: ..., hard: true}} makes it a constraint)"
                       for t in targets if not t["met"] and was.get(t["name"]))
    status = "interrupted" if interrupted else "failed" if options.strict and unmet else "ok"
    checks = tuple(measurement_contradictions(system, cf.constraints.measured[0])) if cf.constraints.measured else ()
    return make_result("optimize", doc, "optimize.json", status=status,
                       messages=unmet + notes + tuple(margin_warnings([tuned])) + checks,
                       data=OptimizeData(tuned, before, start_value.cost, nfev, elapsed), artifacts=artifacts,
                       figures=tuple(figures), tables=_optimize_tables, loaded=loaded, units=units_of(cfg))


def optimize_into(loaded, options: OptimizeOptions, folder: Path, *, progress: Progress | None = None) -> CommandResult:
    """:func:`optimize`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(optimize(loaded, options, progress), folder)
