"""``nanotune describe``: the plant of a config, its states in the order the weights use, poles, zeros, DC gains."""

from __future__ import annotations

import numpy as np

from nanotune.design.loopshape import describe_block
from nanotune.errors import ConfigError, NanotuneError
from nanotune.kinds import build_plant, controller_kind, plant_kind
from nanotune.kinds.controller_kinds import block_defs
from nanotune.pipeline.motion import feedforward_gains, move_profile, named_gains
from nanotune.pipeline.system import build_system, measured_plants
from nanotune.plant.reduce import balanced_truncation
from nanotune.plant.statespace import delay_samples
from nanotune.plant.structure import PlantDescription, describe
from nanotune.runs.trajectory import move_document


def describe_config(loaded) -> PlantDescription:
    """The description of a config's plant.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.

    Returns
    -------
    PlantDescription
        See :func:`nanotune.plant.structure.describe`.
    """
    return describe(build_plant(loaded.config.plant))


def measured_description(loaded) -> list[dict] | None:
    """A measured plant's files as the analysis reads them (``None`` for a plant with a model).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.

    Returns
    -------
    list of dict or None
        Per file: ``file``, ``points`` (in the trusted band) of its ``lines``, ``band_hz`` (the trusted
        band), ``measured``, ``integrators`` (declared, or estimated from the lowest coherent decade with
        ``integrators: auto``; ``None`` when undetermined) and how, ``open_loop_unstable``, ``gain_range``
        (smallest and largest ``|H|``, m/V), ``coherence_min`` (if measured) and the file's ``notes``.
    """
    cfg = loaded.config
    kind = plant_kind(cfg.plant)
    if kind.has_model:
        return None
    out = []
    for (mp, notes), d in zip(measured_plants(cfg), cfg.plant.data, strict=True):
        coh = [c for c in (d.coherence or ()) if np.isfinite(c)]
        out.append({"file": mp.file, "points": int(mp.f_hz.size), "lines": len(d.f_hz),
                    "band_hz": [float(mp.f_hz[0]), float(mp.f_hz[-1])],
                    "measured": mp.measured, "integrators": mp.integrators if mp.integrators_known else None,
                    "integrators_from": ("declared" if cfg.plant.integrators != "auto" else "estimated"),
                    "integrators_how": mp.integrators_from, "open_loop_unstable": mp.unstable,
                    "gain_range": [float(np.min(np.abs(mp.H))), float(np.max(np.abs(mp.H)))],
                    "coherence_min": min(coh) if coh else None, "notes": notes})
    return out


def bryson_weights(loaded, max_values: dict, controller: str | None = None) -> tuple[str, dict]:
    """Bryson's-rule LQR weights ``q_i = 1/x_i,max^2``, ``R = 1/u_max^2`` for an ``lqg_i`` controller.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    max_values : dict
        ``u_max`` (V), ``states`` (the largest acceptable value of each plant state, in its unit, in
        the order of :func:`describe_config`) and ``integrator`` (of ``z_I``, m s).
    controller : str, optional
        The ``lqg_i`` controller (default: the first).

    Returns
    -------
    name : str
        The controller.
    weights : dict
        ``{"q": [...], "R": float}``.

    Raises
    ------
    ConfigError
        No ``lqg_i``, or maximum values of the wrong length, sign or kind.
    """
    cfg = loaded.config
    names = [n for n, c in cfg.controllers.items() if controller_kind(c).tuning == "lqg_weights"]
    name = controller or (names[0] if names else None)
    if name is None or name not in names:
        raise ConfigError("Bryson's rule writes lqg_i weights: the config has no such controller" if not names
                          else f"{controller!r} is not an lqg_i controller (have: {', '.join(names)})", "--bryson")
    n = cfg.plant.n_states
    states, u_max, z_max = max_values.get("states"), max_values.get("u_max"), max_values.get("integrator")
    if not isinstance(states, list) or len(states) != n:
        raise ConfigError(f"states: expected {n} maximum values, one per plant state (nanotune describe lists them)",
                          "--bryson", "states")
    vals = [*states, z_max, u_max]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 and np.isfinite(v) for v in vals):
        raise ConfigError("states, integrator and u_max must be positive numbers", "--bryson")
    return name, {"q": [1.0 / float(v) ** 2 for v in (*states, z_max)], "R": 1.0 / float(u_max) ** 2}


def design_models(loaded) -> list[dict]:
    """The states ``Q`` and ``W`` weigh for each ``lqr``/``lqg`` controller of a config.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.

    Returns
    -------
    list of dict
        Per controller: ``name``, ``kind``, ``order`` and ``states`` (names: the plant's own, or
        ``b<k>`` for the balanced states), ``hsv`` (Hankel singular values of the plant, largest first,
        when reduced) and ``error_bound`` (H-infinity bound of the reduction, output per input unit).
    """
    cfg = loaded.config
    plant = build_plant(cfg.plant)
    d = describe(plant)
    ell = delay_state_count(plant, cfg.sampling.Ts)
    delayed = [f"u[k-{ell - j}] [V: the input {ell - j} sample(s) ago, for the input delay; no weight unless Q "
               f"is given on every state]" for j in range(ell)]
    out = []
    for name, c in cfg.controllers.items():
        if not controller_kind(c).state_weights:
            continue
        r = c.model.order
        if r is None or r >= plant.n:
            out.append({"name": name, "kind": c.kind, "order": plant.n + ell, "states": list(d.states) + delayed,
                        "hsv": None, "error_bound": None})
            continue
        red = balanced_truncation(plant.A, plant.B, plant.C, plant.D, r, discrete=plant.Ts is not None)
        out.append({"name": name, "kind": c.kind, "order": r + ell,
                    "states": [f"b{k} [balanced state, Hankel singular value {red.hsv[k]:.4g}]" for k in range(r)]
                    + delayed, "hsv": red.hsv.tolist(), "error_bound": red.error_bound})
    return out


def delay_state_count(plant, Ts: float) -> int:
    """The delay states ``u[k-l] ... u[k-1]`` a model-based design adds for the plant's input delay."""
    if plant.delay_s <= 0:
        return 0
    return int(round(plant.delay_s / Ts)) if plant.Ts is not None else delay_samples(plant.delay_s, Ts)[0]


def loop_shapes(loaded) -> list[dict]:
    """The blocks of each ``loop_shaping`` controller of a config, in order, frequencies in Hz.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.

    Returns
    -------
    list of dict
        Per controller: ``name`` and ``blocks`` (:func:`~nanotune.design.loopshape.describe_block` of each:
        type, parameters as written, its frequency, zeros and poles ``[f_hz, zeta]``, discretisation), or
        ``error`` (why a block makes no controller).
    """
    cfg = loaded.config
    Ts = None if cfg.analysis.domain == "continuous" else cfg.sampling.Ts
    out = []
    for name, c in cfg.controllers.items():
        if c.kind != "loop_shaping":
            continue
        try:
            out.append({"name": name, "blocks": [describe_block(d, Ts) for d in block_defs(c)]})
        except NanotuneError as exc:
            out.append({"name": name, "blocks": [], "error": str(exc)})
    return out


def move_description(loaded) -> dict | None:
    """The config's move: its profile (:func:`~nanotune.runs.trajectory.move_document`) and feedforward gains.

    Returns ``None`` without a ``reference: {kind: move}``; the gains are ``None`` where ``auto`` cannot be
    resolved (a measured plant), with the reason.
    """
    cfg = loaded.config
    profile = move_profile(cfg)
    if profile is None:
        return None
    doc = move_document(profile, cfg.sampling.Ts, cfg.reference.dwell_s)
    try:
        gains, vary = feedforward_gains(build_system(cfg))
        doc["feedforward"] = named_gains(gains) if gains else None
        doc["feedforward_varied"] = sorted(named_gains(dict.fromkeys(vary, 0.0)))
    except NanotuneError as exc:
        doc["feedforward"], doc["feedforward_error"] = None, str(exc)
    return doc
