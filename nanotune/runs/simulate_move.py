"""``nanotune simulate --reference move``: the config's move with its feedforward and every noise source."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from nanotune.config.units import units_of
from nanotune.errors import ConfigError, ModelError
from nanotune.io.files import read_text
from nanotune.kinds import build_controller
from nanotune.kinds.noise_sources import SIGNAL_HARMONICS
from nanotune.measure.quadrature import NAMES
from nanotune.motion.tracking import error_figures, move_run
from nanotune.pipeline.motion import feedforward_gains, move_profile, named_gains, tracking_document
from nanotune.pipeline.system import analyse
from nanotune.report.terminal import move_table
from nanotune.runs.common import Progress, SimulateData
from nanotune.runs.options import SimulateOptions
from nanotune.runs.result import CommandResult, FigureSpec, make_result
from nanotune.runs.simulate_tracking import sampled_run
from nanotune.simulate.engine import shaped_noise
from nanotune.simulate.move import harmonic_amplitudes, harmonic_error, signal_error, simulate_move


def _noise(system, cfg, steps: int, rng: np.random.Generator, correction: dict | None) -> tuple:
    """The sources as sequences ``(on y, on u, on x)`` and the encoder errors of the position."""
    fs = 1.0 / system.Ts
    ny = system.sampled.ny
    on_y, on_u, on_x = np.zeros((steps, ny)), np.zeros(steps), np.zeros(steps)
    encoders = []
    specs = {n.name: n for n in cfg.noise}
    for src in system.sources:
        spec = specs.get(src.name)
        if src.lines:
            p = spec.periodic
            if p.signals is not None:
                encoders.append((src.name, signal_error(p.period_m, p.signals.model_dump(), correction,
                                                        SIGNAL_HARMONICS)))
            else:
                amps = tuple(p.harmonics_m)
                encoders.append((src.name, harmonic_error(p.period_m, amps, tuple(rng.uniform(0, 2 * np.pi, len(amps))))))
            continue
        if src.location == "reference":
            continue  # the move is the reference
        if src.psd.white is not None:
            seq = rng.standard_normal(steps) * np.sqrt(src.psd.white * src.psd.factor * fs / 2)
        else:
            seq = shaped_noise(src.psd, steps, fs, rng)
        if src.location == "position_sensor":
            on_y[:, 0] += seq
        elif src.location == "current_sensor" and ny > 1:
            on_y[:, 1] += seq
        elif src.location == "input_voltage":
            on_u += seq
        elif src.location == "output_disturbance":
            on_x += seq
    return on_y, on_u, on_x, encoders


def read_correction(path: str, cfg) -> dict:
    """The fitted signal model of an ``encoder.json`` (``nanotune encoder fit``), for the periodic sources' signals."""
    p = Path(path)
    try:
        doc = json.loads(read_text(p))
        values = {k: float(doc[k]["value"]) for k in NAMES}
    except (ValueError, KeyError, TypeError):
        raise ConfigError("expected the encoder.json of nanotune encoder fit (a, b, phase_rad, offset_a, offset_b "
                          "with their values)", str(p)) from None
    if not all(np.isfinite(list(values.values()))) or values["a"] <= 0 or values["b"] <= 0:
        raise ConfigError("the fitted amplitudes must be positive and every value finite", str(p))
    if not any(n.periodic is not None and n.periodic.signals is not None for n in cfg.noise):
        raise ConfigError("--encoder-correction corrects an encoder's signals: give a periodic source its signals "
                          "(noise[*].periodic.signals)", "--encoder-correction")
    return values


def _encoder_fn(encoders: list):
    if not encoders:
        return None
    fns = [e for _, e in encoders]
    return lambda x: sum(f(x) for f in fns)


def _figures(run, e: np.ndarray, ec: np.ndarray, encoders: list) -> dict:
    """The actual and the control error's figures over the move, and each encoder harmonic's amplitude.

    Peak and rms over the move and its constant velocity as :func:`~nanotune.motion.tracking.error_figures`;
    the harmonics are the control error's DFT over the constant velocity.
    """
    def figures(err):
        out = error_figures(run, err)
        out.pop("move_time_s")  # the document's reference has it
        return out

    out = {**figures(e), "harmonics": [], "control_error": figures(ec)}
    cv = run.windows()["constant_velocity"]
    if cv is not None and cv.sum() > 8:  # a DFT of the harmonics needs a few samples
        v = run.profile.peaks[0]
        t = run.t[:run.half][cv]
        for name, enc in encoders:
            f = [(k + 1) * v / enc.period_m for k in range(enc.harmonics)]
            amp = harmonic_amplitudes(t, ec[:run.half][cv], f)
            act = harmonic_amplitudes(t, e[:run.half][cv], f)
            out["harmonics"] += [{"source": name, "harmonic": k + 1, "frequency_hz": fk, "amplitude_m": a,
                                  "actual_amplitude_m": b} for k, (fk, a, b) in enumerate(zip(f, amp, act, strict=True))]
    return out


def move(loaded, options: SimulateOptions, progress: Progress | None = None) -> CommandResult:
    """The move simulation (computes): ``simulate.json`` with each controller's ``tracking``, and a figure.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config, with ``reference: {kind: move}``.
    options : SimulateOptions
        The controllers and the seed.
    progress : callable, optional
        ``progress(controller, done, total)``.

    Returns
    -------
    CommandResult
        Per controller ``tracking: {peak_m, rms_m, constant_velocity: {peak_m, rms_m}, harmonics: [...],
        control_error: {...}, budget: {...}}``: the actual error ``r - x`` over the move and its constant
        velocity, the control error ``r - y`` the encoder shows, the DFT amplitude of the control error
        at each encoder harmonic over the constant velocity, and the budget's figures of the same move.
    """
    if loaded.config.reference is None:
        raise ConfigError("--reference move needs a move in the config: reference: {kind: move, distance_m, v_max, "
                          "a_max, j_max}", loaded.file, "reference")
    cfg, notes, names, system = sampled_run(loaded, options, "simulate --reference move")
    profile = move_profile(cfg)
    try:
        gains, _ = feedforward_gains(system)
        run = move_run(profile, system.Ts, cfg.reference.dwell_s, gains)
    except ModelError as exc:
        raise ConfigError(str(exc), loaded.file, "feedforward") from None
    half = run.half
    V_s = cfg.plant.V_s if cfg.plant.V_s is not None else float("inf")
    rng = np.random.default_rng(options.seed)
    correction = read_correction(options.encoder_correction, cfg) if options.encoder_correction else None
    on_y, on_u, on_x, encoders = _noise(system, cfg, half, rng, correction)
    enc = _encoder_fn(encoders)
    t0 = time.perf_counter()
    per, signals = {}, {}
    for i, name in enumerate(names):
        ctrl = build_controller(cfg.controllers[name], system.plant, system.Ts)
        if ctrl.plugin is not None:
            notes.append(f"note: {name}: left out: a repetitive plug-in learns a periodic reference, not a move "
                         "(--reference triangle|sine)")
            continue
        sim = simulate_move(system.plant_d, ctrl, run.r[:half], run.u_ff[:half], V_s, on_y, on_u, on_x, enc)
        e = run.r[:half] - sim.x
        ec = run.r[:half] - sim.y[:, 0]
        fig = _figures(run, e, ec, encoders)
        bud = analyse(system, ctrl, name, refine=False)  # its tracking is the same move with the same gains
        fig["budget"] = {"tracking": tracking_document(bud.tracking), "rms_total_m": bud.budget.rms_m.get("total")}
        fig["u_peak_v"] = float(np.max(np.abs(sim.u)))
        fig["saturated"] = bool(np.max(np.abs(sim.u)) >= V_s * (1 - 1e-12))
        per[name] = {"tracking": fig}
        signals[name] = e
        if progress:
            progress("move", i + 1, len(names))
    if not per:
        raise ConfigError("no controller to run the move with (a repetitive plug-in learns a periodic reference)",
                          loaded.file, "controllers")
    doc = {"mode": "move", "controllers": per,
           "reference": {**cfg.reference.model_dump(), "move_time_s": profile.duration_s,
                         "constant_velocity_s": list(profile.constant_velocity_s() or []) or None},
           "feedforward": named_gains(gains),
           "Ts": system.Ts, "seed": options.seed, "elapsed_s": time.perf_counter() - t0}
    msgs = tuple(notes) + tuple(f"warning: {n}: the control value reaches the limit +-{V_s:g} (saturated)"
                                for n, p in per.items() if p["tracking"]["saturated"])
    figures = (FigureSpec("tracking_move.png", "nanotune.report.motionplots:plot_tracking",
                          (run.t[:half], signals, profile.constant_velocity_s())),)
    return make_result("simulate", doc, "simulate.json", messages=msgs, data=SimulateData(per, system),
                       figures=figures, tables=lambda res: [move_table(res.document)], loaded=loaded,
                       resolved=False, units=units_of(cfg))


__all__ = ["move"]
