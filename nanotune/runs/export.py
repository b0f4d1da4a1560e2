"""``nanotune export``: each controller as ``controller.json``, C99 code and ``controller.mat``; ``--check``.

A controller of a continuous-domain config is exported as the sampled controller its
``discretization`` gives at ``sampling.Ts`` (the real-time loop is sampled).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from nanotune.config.units import units_of
from nanotune.errors import ConfigError, NanotuneError
from nanotune.export.ccode import c_sources
from nanotune.export.check import FLOAT_COND_WARN, FLOAT_TOL, check, check_feedforward, compiler
from nanotune.export.exported import c_identifier, export_controller, with_feedforward
from nanotune.io.results import path_component, write_json
from nanotune.kinds import build_controller, controller_kind
from nanotune.motion.tracking import move_run
from nanotune.pipeline.motion import feedforward_gains, move_profile
from nanotune.pipeline.system import build_system
from nanotune.report.terminal import export_table
from nanotune.runs.common import Progress, select_controllers, with_schema
from nanotune.runs.options import ExportOptions
from nanotune.runs.result import Artifact, CommandResult, make_result, write_result


def _radius_text(res: dict) -> str:
    """The stability part of a check line: the float export's spectral radius, or the Nyquist verdict."""
    if res["spectral_radius_float"] is None:
        return f"Nyquist on the measured FRF: {'stable' if res['stable_float'] else 'not stable'}"
    return f"spectral radius {res['spectral_radius_float']:.6f}"


def _controller_files(exp, precision: str, check_doc: dict | None) -> list[Artifact]:
    """The files of one exported controller: ``controller.json``, C99 header and source, ``.mat``, its check."""
    d = path_component(exp.name)
    doc = with_schema(exp.to_json())
    h, c = c_sources(exp, precision)
    out = [Artifact(f"{d}/controller.json", lambda path: write_json(path, doc)),
           Artifact(f"{d}/{exp.c_name}.h", lambda path: path.write_text(h, encoding="utf-8")),
           Artifact(f"{d}/{exp.c_name}.c", lambda path: path.write_text(c, encoding="utf-8")),
           Artifact(f"{d}/controller.mat", exp.write_mat)]
    if check_doc is not None:
        out.append(Artifact(f"{d}/export_check.json", lambda path: write_json(path, check_doc)))
    return out


def _feedforward(loaded, system) -> dict | None:
    """The config's feedforward gains by derivative order (``auto`` resolved), or ``None`` without one."""
    if loaded.config.feedforward is None:
        return None
    if system.plant_d is None:
        raise ConfigError("an exported feedforward runs with its model response: it needs a plant model (fit one)",
                          loaded.file, "feedforward")
    try:
        return feedforward_gains(system)[0]
    except NanotuneError as exc:
        raise ConfigError(str(exc), loaded.file, "feedforward") from None


def _exported(loaded, system, name: str, u_limit, ff_gains: dict | None, used: dict):
    """The designed controller and its export under a C identifier no other export of the run has."""
    cfg = loaded.config
    if not controller_kind(cfg.controllers[name]).exportable:
        raise ConfigError(f"a {cfg.controllers[name].kind} controller cannot be exported", loaded.file,
                          f"controllers.{name}.kind")
    try:
        ctrl = build_controller(cfg.controllers[name], system.plant, system.Ts)
        exp = export_controller(name, ctrl, u_limit)
    except NanotuneError as exc:
        raise type(exc)(f"{loaded.file}: controllers.{name}: {exc}") from None
    cname = c_identifier(name)
    if cname in used:  # two names with one C identifier ("a-b", "a_b"): both in one program must link
        cname = next(f"{cname}_{j}" for j in range(2, 10_000) if f"{cname}_{j}" not in used)
    used[cname] = name
    exp = dataclasses.replace(exp, name=name, c_name=cname)
    if ff_gains is not None:
        try:
            exp = with_feedforward(exp, ff_gains, system.plant_d)
        except NanotuneError as exc:
            raise ConfigError(str(exc), loaded.file, "feedforward") from None
    return ctrl, exp


def _check_feedforward(exp, system) -> dict:
    """The C feedforward against nanotune's on the config's move (its setpoint and derivatives per sample)."""
    import tempfile

    run = move_run(move_profile(system.config), system.Ts, system.config.reference.dwell_s, {})
    d = np.zeros((run.half, 5))
    n = run.derivatives.shape[0]
    d[:, :n] = run.derivatives[:, :run.half].T
    with tempfile.TemporaryDirectory(prefix="nanotune-check-") as tmp:
        return check_feedforward(exp, d, Path(tmp))


def export(loaded, options: ExportOptions, progress: Progress | None = None) -> CommandResult:
    """``export`` (computes: the code is generated and, with ``--check``, compiled and replayed in a scratch folder).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : ExportOptions
        Controllers, precision, ``check``.
    progress : callable, optional
        ``progress("export", done, total)``.

    Returns
    -------
    CommandResult
        ``export.json`` and per controller ``NAME/controller.json``, ``NAME.h``, ``NAME.c``, ``controller.mat``
        (and ``export_check.json``); ``failed`` when ``--check`` finds a float export unstable or off by more
        than 1e-3; ``data`` the entries of ``export.json`` by controller.
    """
    cfg = loaded.config
    msgs: list[str] = []
    names = select_controllers(cfg, options.controller, loaded.file, msgs)
    if options.check:
        compiler()
    system = build_system(cfg.model_copy(update={"analysis": cfg.analysis.model_copy(
        update={"domain": "hybrid" if cfg.analysis.domain == "continuous" else cfg.analysis.domain})}))
    u_limit = getattr(cfg.plant, "V_s", None)
    ff_gains = _feedforward(loaded, system)
    docs, failed, artifacts = {}, False, []
    used: dict[str, str] = {}
    folders: set[str] = set()
    for k, name in enumerate(names):
        ctrl, exp = _exported(loaded, system, name, u_limit, ff_gains, used)
        cname = exp.c_name
        folder = path_component(name)
        if folder in folders:
            raise ConfigError(f"controllers {name!r} and another name the same folder {folder!r}", loaded.file,
                              f"controllers.{name}")
        folders.add(folder)
        entry = {"folder": folder, "c_name": cname, "nx": exp.nx, "ny": exp.ny, "realization": exp.realization.kind,
                 "condition_number": exp.realization.condition_number, "precision": options.precision}
        if exp.repetitive is not None:  # ring buffer, all-pass, Q and R states of the plug-in
            rc = exp.repetitive
            entry["repetitive_states"] = rc["n_delay"] + 1 + rc["q"].A.shape[0] + rc["r"].A.shape[0]
            entry["repetitive_delay_samples"] = rc["n_delay"]
        cond = exp.realization.condition_number
        if options.precision == "float" and not options.check and cond is not None and cond > FLOAT_COND_WARN:
            msgs.append(f"warning: {name}: the float realisation's condition number is {cond:.2g}: its float "
                        f"coefficients may not hold the design (run with --check to measure it on a closed-loop replay)")
        res = None
        if options.check:
            res = with_schema(check(system, ctrl, exp))
            if exp.feedforward is not None and cfg.reference is not None:  # the C feedforward on the move
                res["feedforward"] = _check_feedforward(exp, system)
                if res["feedforward"]["max_rel_err_float"] > FLOAT_TOL:
                    msgs.append(f"warning: {name}: the float feedforward's model response drifts by "
                                f"{res['feedforward']['max_rel_err_float']:.2e} of the move's range over the move "
                                "(a double integrator in single precision): run the feedforward in double")
            entry["check"] = res
            if not res["ok_float"]:
                failed = True
                msgs.append(f"UNMET {name}: the float export is {'unstable' if not res['stable_float'] else 'off'} "
                            f"({_radius_text(res)}, max rel. error "
                            f"{res['max_rel_err_float']:.2e} > {FLOAT_TOL:g})")
        artifacts += _controller_files(exp, options.precision, res)
        docs[name] = entry
        if progress:
            progress("export", k + 1, len(names))
    if not docs:
        raise ConfigError("no controller to export", loaded.file, "controllers")
    return make_result("export", {"controllers": docs, "Ts": system.Ts, "u_limit": u_limit}, "export.json",
                       status="failed" if failed else "ok", messages=tuple(msgs), data=docs,
                       artifacts=tuple(artifacts), tables=lambda r: [export_table(r.data)], loaded=loaded,
                       units=units_of(cfg))


def export_into(loaded, options: ExportOptions, folder: Path, *, progress: Progress | None = None) -> CommandResult:
    """:func:`export`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(export(loaded, options, progress), folder)
