"""``nanotune export``: each controller as ``controller.json``, C99 code and ``controller.mat``; ``--check``.

A controller of a continuous-domain config is exported as the sampled controller its
``discretization`` gives at ``sampling.Ts`` (the real-time loop is sampled).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from nanotune.errors import ConfigError, NanotuneError
from nanotune.export.ccode import c_sources
from nanotune.export.check import FLOAT_COND_WARN, FLOAT_TOL, check, compiler
from nanotune.export.exported import c_identifier, export_controller
from nanotune.io.results import path_component
from nanotune.kinds import build_controller
from nanotune.pipeline.system import build_system
from nanotune.runs.common import Outcome, Progress, select_controllers, write_document, write_provenance
from nanotune.runs.options import ExportOptions


def _radius_text(res: dict) -> str:
    """The stability part of a check line: the float export's spectral radius, or the Nyquist verdict."""
    if res["spectral_radius_float"] is None:
        return f"Nyquist on the measured FRF: {'stable' if res['stable_float'] else 'not stable'}"
    return f"spectral radius {res['spectral_radius_float']:.6f}"


def export_into(loaded, options: ExportOptions, folder: Path, *, progress: Progress | None = None) -> Outcome:
    """Run ``export`` into a folder: per controller ``NAME/controller.json``, ``NAME.h``, ``NAME.c``, ``controller.mat``.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : ExportOptions
        Controllers, precision, ``check``.
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    progress : callable, optional
        ``progress("export", done, total)``.

    Returns
    -------
    Outcome
        ``doc`` is ``export.json``; ``failed`` when ``--check`` finds a float export unstable or off
        by more than 1e-3.
    """
    cfg = loaded.config
    msgs: list[str] = []
    names = select_controllers(cfg, options.controller, loaded.file, msgs)
    if options.check:
        compiler()
    system = build_system(cfg.model_copy(update={"analysis": cfg.analysis.model_copy(
        update={"domain": "hybrid" if cfg.analysis.domain == "continuous" else cfg.analysis.domain})}))
    u_limit = getattr(cfg.plant, "V_s", None)
    docs, failed = {}, False
    used: dict[str, str] = {}
    for k, name in enumerate(names):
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
        d = folder / path_component(name)
        d.mkdir()
        write_document(d, "controller.json", exp.to_json())
        h, c = c_sources(exp, options.precision)
        (d / f"{cname}.h").write_text(h, encoding="utf-8")
        (d / f"{cname}.c").write_text(c, encoding="utf-8")
        exp.write_mat(d / "controller.mat")
        entry = {"folder": d.name, "c_name": cname, "nx": exp.nx, "ny": exp.ny, "realization": exp.realization.kind,
                 "condition_number": exp.realization.condition_number, "precision": options.precision}
        if exp.repetitive is not None:  # ring buffer, all-pass, Q and R states of the plug-in
            rc = exp.repetitive
            entry["repetitive_states"] = rc["n_delay"] + 1 + rc["q"].A.shape[0] + rc["r"].A.shape[0]
            entry["repetitive_delay_samples"] = rc["n_delay"]
        cond = exp.realization.condition_number
        if options.precision == "float" and not options.check and cond is not None and cond > FLOAT_COND_WARN:
            msgs.append(f"warning: {name}: the float realisation's condition number is {cond:.2g}: its float "
                        f"coefficients may not hold the design (run with --check to measure it on a closed-loop replay)")
        if options.check:
            res = write_document(d, "export_check.json", check(system, ctrl, exp))
            entry["check"] = res
            if not res["ok_float"]:
                failed = True
                msgs.append(f"UNMET {name}: the float export is {'unstable' if not res['stable_float'] else 'off'} "
                            f"({_radius_text(res)}, max rel. error "
                            f"{res['max_rel_err_float']:.2e} > {FLOAT_TOL:g})")
        docs[name] = entry
        if progress:
            progress("export", k + 1, len(names))
    doc = write_document(folder, "export.json", {"controllers": docs, "Ts": system.Ts, "u_limit": u_limit})
    write_provenance(folder, loaded, "export")
    if not docs:
        raise ConfigError("no controller to export", loaded.file, "controllers")
    return Outcome("export", doc, "failed" if failed else "ok", tuple(msgs), docs)
