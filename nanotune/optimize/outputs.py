"""``optimize.json``, ``gains.json`` and ``tuned.yaml`` contents (their keys are an interface)."""

from __future__ import annotations

import copy

import numpy as np

from nanotune.optimize.solver import StartResult

#: the keys of optimize.json
OPTIMIZE_KEYS = ("schema_version", "controller", "kind", "weights", "parameters", "varied", "cost", "start_cost",
                 "gradient", "terms", "f3db_hz", "bandwidth_hz", "bandwidth_definition", "units", "rms_m", "t_peak_db",
                 "s_peak_db", "s_1hz", "stable", "margins", "nfev", "nfail", "nit", "elapsed_s", "converged", "targets",
                 "success", "modulus_margin", "disk_margin", "phase_margin_deg", "gain_margin_db", "crossover_hz",
                 "at_bound", "message", "interrupted", "best_start", "starts", "feedforward")


def _varied_names(space) -> list[str]:
    return list(space.names)


def _start_json(r: StartResult, space) -> dict:
    v = r.value
    return {
        "index": r.index, "cost": v.cost, "terms": v.terms, "f3db_hz": v.f3db_hz, "rms_m_total": v.rms_m,
        "t_peak_db": v.t_peak_db, "s_peak_db": v.s_peak_db, "s_1hz": v.s_1hz, "ok": v.ok,
        "nit": r.nit, "nfev": r.nfev, "nfail": r.nfail, "success": r.success, "message": r.message,
        "interrupted": r.interrupted, "elapsed_s": r.elapsed_s,
        "x0": dict(zip(_varied_names(space), r.x0.tolist(), strict=True)),
    }


def at_bound(space, x: np.ndarray) -> list[str]:
    """``"NAME (lower)"`` or ``"NAME (upper)"`` per varied parameter at a bound (``ParameterSet.at_bound``)."""
    return [f"{n} ({side})" for n, side in space.at_bound(x).items() if side]


def weights_json(space, x: np.ndarray) -> dict:
    """The tuned values for decision variables ``x``.

    ``{"q": [...], "R": float, "qn": [...], "rn": [...]}`` for ``lqg_i``; for
    any other controller kind ``{path: value}`` of its tuned parameters.
    """
    if not hasattr(space, "weights"):
        return space.values(x)
    w = space.weights(x)
    return {k: (float(v) if k == "R" else [float(e) for e in v]) for k, v in w.items()}


def optimize_json(results: list[StartResult], best: StartResult, analysis, space, elapsed_s: float,
                  interrupted: bool, start_cost: float, controller: str, targets: list | None = None) -> dict:
    """The ``optimize.json`` document.

    Parameters
    ----------
    results : list of StartResult
        Every start.
    best : StartResult
        The kept start.
    analysis : Analysis
        Full analysis of the tuned controller (refined figures, per-source rms).
    space : ParamSpace
        The parameter space.
    elapsed_s : float
        Wall time of the run in s.
    interrupted : bool
        Whether the run was stopped by Ctrl-C / SIGTERM.
    start_cost : float
        Cost of the config's own weights.
    controller : str
        Name of the tuned controller.
    targets : list of dict, optional
        The targets with value, limit and ``met`` (:func:`nanotune.optimize.constraints.target_report`).

    Returns
    -------
    dict
        The document (SI units; see the README).
    """
    v = best.value
    key = "weights" if hasattr(space, "weights") else "parameters"
    return {
        "controller": controller,
        "kind": analysis.controller.kind,
        key: weights_json(space, best.x),
        "varied": _varied_names(space),
        "cost": v.cost,
        "start_cost": start_cost,
        "gradient": best.gradient,
        "terms": v.terms,
        "f3db_hz": analysis.f3db_hz,
        "bandwidth_hz": analysis.bandwidth_hz,  # the one analysis.bandwidth names, which the targets use
        "bandwidth_definition": analysis.bandwidth_definition,
        "units": {"position": analysis.units.position, "input": analysis.units.input},
        "rms_m": dict(analysis.budget.rms_m),
        "t_peak_db": analysis.t_peak_db,
        "s_peak_db": analysis.s_peak_db,
        "s_1hz": analysis.s_1hz,
        "stable": analysis.stable,
        "margins": analysis.margins,
        "nfev": int(sum(r.nfev for r in results)),
        "nfail": int(sum(r.nfail for r in results)),
        "nit": int(best.nit),
        "elapsed_s": elapsed_s,
        "converged": bool(best.success),
        "targets": targets or [],
        # success: the solver converged, the design is valid and every target holds
        "success": bool(best.success and v.ok and np.isfinite(v.cost) and all(t["met"] for t in targets or [])),
        "modulus_margin": analysis.modulus_margin,
        "disk_margin": analysis.disk_margin,
        "phase_margin_deg": analysis.margin_figures["phase_margin_deg"],
        "gain_margin_db": analysis.margin_figures["gain_margin_db"],
        "crossover_hz": analysis.crossover_hz,
        "at_bound": at_bound(space, best.x),
        "message": best.message,
        "interrupted": bool(interrupted),
        "best_start": best.index,
        "starts": [_start_json(r, space) for r in results],
    }


def controller_json(ctrl, parameters: dict) -> dict:
    """The tuned controller of a non-LQG kind: its parameters and its (discrete) state space."""
    return {"Ts": ctrl.Ts, "kind": ctrl.kind, "parameters": parameters,
            "law": "xi[k+1] = A xi[k] + B_y y[k] + B_r x_d[k]; u[k] = C xi[k] + D_y y[k] + D_r x_d[k]",
            "state_space": {"A": ctrl.A, "B_y": ctrl.By, "B_r": ctrl.Br, "C": ctrl.C, "D_y": ctrl.Dy, "D_r": ctrl.Dr},
            "transfer_function": {k: v for k, v in ctrl.info.items() if k.startswith(("num", "den"))}}


def gains_json(ctrl, weights: dict, Ts: float, output_units: tuple = ("m", "A")) -> dict:
    """Everything needed to run eq. (15)-(16) on a real-time target.

    Parameters
    ----------
    ctrl : DiscreteController
        The tuned ``lqg_i`` controller.
    weights : dict
        Its continuous weights.
    Ts : float
        Sample time in s.
    output_units : tuple of str
        The units of the measured outputs ``y`` (the plant's outputs: position, and current for the
        voice coil).

    Returns
    -------
    dict
        ``Ts``, ``Phi``, ``Gamma``, ``C``, ``K_z``, ``K_I``, ``L`` (predictor gain),
        ``M`` (innovation gain of the current form), ``X``, ``U``, ``estimator``,
        ``weights``, and the assembled controller ``state_space``.
    """
    i = ctrl.info
    return {
        "Ts": Ts,
        "estimator": i["estimator"],
        "law": "u[k] = K_z (x_hat[k] - X x_d[k]) + K_I z_I[k] + U x_d[k]; "
               "z_I[k+1] = z_I[k] + Ts (x_d[k] - x_meas[k]); "
               "x_hat[k+1] = Phi x_hat[k] + Gamma u[k] + L (y[k] - C x_hat[k]) (predictor)",
        "Phi": i["Phi"], "Gamma": i["Gamma"][:, 0], "C": i["C"], "K_z": i["K_z"], "K_I": i["K_I"],
        "L": i["L"], "M": i["M"], "X": i["X"], "U": i["U"],
        "weights": weights,
        "checks": {k: i[k] for k in ("lqr_residual", "lqr_rho", "kf_residual", "kf_rho")},
        "state_space": {"A": ctrl.A, "B_y": ctrl.By, "B_r": ctrl.Br, "C": ctrl.C, "D_y": ctrl.Dy, "D_r": ctrl.Dr},
        "units": {"y": list(output_units), "u": "V", "x_d": "m"},
    }


def tuned_data(data: dict, controller: str, weights: dict) -> dict:
    """The config mapping with the tuned values written in (``{value, ...}`` entries keep their shape).

    ``weights``: the ``lqg_i`` groups ``q``, ``R``, ``qn``, ``rn``, or dotted parameter paths.
    """
    out = copy.deepcopy(data)
    c = out["controllers"][controller]
    for g, val in weights.items():
        if g in ("q", "qn", "rn") and isinstance(val, list):
            c[g] = [{**o, "value": v} if isinstance(o, dict) else v for o, v in zip(c[g], val, strict=True)]
            continue
        node, parts = c, g.split(".")
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node[p]
        last = int(parts[-1]) if isinstance(node, list) else parts[-1]  # Q.3: an entry of a diagonal
        had = node[last] if isinstance(node, list) or last in node else None  # R: its default when not written
        node[last] = {**had, "value": val} if isinstance(had, dict) else val
    return out
