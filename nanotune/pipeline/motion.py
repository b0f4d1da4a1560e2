"""A config's move through each controller's loop: the feedforward, the tracking error, its budget row.

The numerics are :mod:`nanotune.motion`; this module reads the config's ``reference`` (a move) and
``feedforward``, resolves ``auto`` gains from the plant model and adds the move's tracking error to
the budget as a source of its own (``move``): its mean square over the move, distributed over
frequency as its periodogram (:func:`~nanotune.motion.tracking.error_spectrum`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nanotune.analysis.loop import padded_inputs
from nanotune.config.base import Param, param_value
from nanotune.config.motion import FEEDFORWARD_TERMS
from nanotune.deb.integrate import Budget
from nanotune.errors import ModelError
from nanotune.motion.profile import MoveLimits, MoveProfile, plan_move
from nanotune.motion.tracking import (
    error_figures,
    error_spectrum,
    inverse_series,
    least_squares_gains,
    move_run,
    periodic_error,
)

#: the budget's name of the move's tracking error
MOVE_SOURCE = "move"


def move_profile(cfg) -> MoveProfile | None:
    """The config's move (``reference: {kind: move}``), planned; ``None`` without one."""
    m = cfg.reference
    if m is None:
        return None
    return plan_move(MoveLimits(m.distance_m, m.v_max, m.a_max, m.j_max, m.s_max))


def model_series(system) -> np.ndarray:
    """The Taylor coefficients ``c_0 ... c_4`` of the inverse plant (hold and delay included), for ``auto``."""
    import scipy.signal

    sp = system.sampled
    P = sp.plant
    if P.Ts is not None:
        raise ModelError("feedforward auto needs a continuous plant model (give the gains for a discrete one)")
    num, den = scipy.signal.ss2tf(P.A, P.B[:, :1], P.C[:1], P.D[:1, :1])
    return inverse_series(np.atleast_2d(num)[0], den, 4, sp.delay_s, system.Ts)


def feedforward_gains(system) -> tuple[dict[int, float], dict[int, tuple[float, float]]]:
    """The feedforward gains by derivative order (``auto`` from the model), and the varied ones' bounds.

    Returns
    -------
    gains : dict
        Order (1 velocity ... 4 snap) -> gain, input unit per position unit per s^order.
    vary : dict
        Order -> ``(min, max)`` of each ``{value, vary: true}`` gain (unbounded: ``-inf``/``inf``).
    """
    ff = system.config.feedforward
    if ff is None:
        return {}, {}
    series = None
    gains, vary = {}, {}
    for term, m in FEEDFORWARD_TERMS.items():
        g = ff.gains()[term]
        if g == "auto":
            if series is None:
                if system.measured:
                    raise ModelError(f"feedforward.{term}: auto needs a plant model (a measured plant has none: "
                                     "give the gain, or fit a model)")
                series = model_series(system)
            gains[m] = float(series[m])
        else:
            gains[m] = param_value(g)
            if isinstance(g, Param) and g.vary:
                vary[m] = (-np.inf if g.min is None else g.min, np.inf if g.max is None else g.max)
    return gains, vary


def reference_paths(system, ctrl):
    """``paths(f_hz) -> (1 - T, P_x)`` of a controller's loop (:func:`~nanotune.motion.tracking.periodic_error`).

    The feedforward is applied with its model response: the feedback acts on the deviation from what
    the model says ``u_ff`` does (reference ``r - x_ff``, measurements ``y - y_ff``), so that
    ``e = (1 - T)(r - P_x u_ff)`` for every controller kind. For an error-feedback controller that is
    plain ``u = u_ff + C (r - y)``: ``e = S (1 - P F) r``.
    """
    def paths(f_hz: np.ndarray):
        pr = system.sampled.response(f_hz)
        G_uy, G_ur = ctrl.freqresp(f_hz)
        delta = 1.0 - np.einsum("fi,fi->f", padded_inputs(G_uy, pr), pr.Pm)
        return 1.0 - pr.Px * G_ur / delta, pr.Px
    return paths


def move_tracking(system, ctrl, gains: dict[int, float] | None = None) -> dict | None:
    """The tracking error of the config's move through one controller's loop.

    Parameters
    ----------
    system : System
        The analysed system (its config names the move).
    ctrl : DiscreteController
        The controller.
    gains : dict, optional
        Feedforward gains by order (default: the config's, ``auto`` resolved).

    Returns
    -------
    dict or None
        ``{peak_m, rms_m, constant_velocity, move_time_s, feedforward, run, error, spectrum}`` (the last
        three are arrays, not for JSON); ``None`` without a move.
    """
    profile = move_profile(system.config)
    if profile is None:
        return None
    if system.measured:
        raise ModelError("the tracking error of a move needs a plant model (a measured plant is known at its lines "
                         "only): fit a model with `nanotune fit --model modal`")
    if gains is None:
        gains, _ = feedforward_gains(system)
    run = move_run(profile, system.Ts, system.config.reference.dwell_s, gains)
    e = periodic_error(run, reference_paths(system, ctrl))
    return {**error_figures(run, e), "feedforward": named_gains(gains), "run": run, "error": e,
            "spectrum": error_spectrum(run, e)}


def tuned_feedforward(system, ctrl) -> dict[int, float]:
    """The config's feedforward with its ``{vary: true}`` gains at the least-squares optimum of the move."""
    gains, vary = feedforward_gains(system)
    profile = move_profile(system.config)
    if not vary or profile is None:
        return gains
    run = move_run(profile, system.Ts, system.config.reference.dwell_s, {})
    return least_squares_gains(run, reference_paths(system, ctrl), vary, {m: g for m, g in gains.items()
                                                                          if m not in vary})


def named_gains(gains: dict[int, float]) -> dict[str, float]:
    """Gains by derivative order as ``{position: ..., velocity: ..., ...}``."""
    names = {m: t for t, m in FEEDFORWARD_TERMS.items()}
    return {names[m]: g for m, g in sorted(gains.items())}


def with_move(bud: Budget, tracking: dict | None) -> Budget:
    """The budget with the move's tracking error as the source :data:`MOVE_SOURCE` (its total includes it)."""
    if tracking is None or not bud.f_hz.size:
        return bud
    f_bins, cum_bins = tracking["spectrum"]
    ms = tracking["rms_m"] ** 2
    cum = np.interp(bud.f_hz, f_bins, cum_bins * (ms / cum_bins[-1] if cum_bins[-1] > 0 else 0.0))
    cum[-1] = ms  # the move's whole mean square: its content beyond the band is that of the move
    psd = np.gradient(cum, bud.f_hz) if bud.f_hz.size > 1 else np.zeros(1)
    total = bud.cumulative["total"] + cum
    return replace(bud, psd_x={**bud.psd_x, MOVE_SOURCE: psd, "total": bud.psd_x["total"] + psd},
                   cumulative={**bud.cumulative, MOVE_SOURCE: cum, "total": total},
                   rms_m={**bud.rms_m, MOVE_SOURCE: float(np.sqrt(ms)), "total": float(np.sqrt(total[-1]))})


def noise_rms(bud: Budget) -> float:
    """The budget's total without the move's row: the noise at rest, what the cost and the rms target weigh (m)."""
    move = bud.rms_m.get(MOVE_SOURCE)
    if move is None:
        return bud.rms_m["total"]
    return float(np.sqrt(max(bud.rms_m["total"] ** 2 - move**2, 0.0)))


def tracking_document(tracking: dict | None) -> dict | None:
    """The JSON part of :func:`move_tracking` (figures and gains, no arrays)."""
    if tracking is None:
        return None
    return {k: v for k, v in tracking.items() if k not in ("run", "error", "spectrum")}


__all__ = ["MOVE_SOURCE", "feedforward_gains", "model_series", "move_profile", "move_tracking", "named_gains",
           "noise_rms", "reference_paths", "tracking_document", "tuned_feedforward", "with_move"]
