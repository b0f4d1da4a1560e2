"""Single-loop controllers on the position error: PID, lead-lag, damping PI, a given C(s) or C(z).

Each is a transfer function ``C`` acting on ``e = x_d - x_meas``:
``u = C e``, i.e. ``G_uy = [-C, 0, ...]`` and ``G_ur = C`` in the sign of
:mod:`nanotune.design.controller`. Continuous ``C(s)`` are realised section
by section (:mod:`nanotune.plant.realize`) and then discretised (Tustin,
Tustin with prewarp, or ZOH), or kept continuous in the continuous domain.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from nanotune.config.schema import param_value
from nanotune.design.cascade import discretize_ss, pid_tf
from nanotune.design.controller import DiscreteController
from nanotune.design.repetitive import build_plugin
from nanotune.errors import DesignError
from nanotune.plant.realize import roots_array, tf_realization


def lead_lag_tf(K_p: float, lead: tuple | None, lag: tuple | None) -> tuple[np.ndarray, np.ndarray]:
    """``K_p prod (T s + 1)/(D T s + 1)`` over the given ``(T, D)`` sections (Okyay eq. 7)."""
    num, den = np.array([float(K_p)]), np.array([1.0])
    for sec in (lead, lag):
        if sec is not None:
            T, D = sec
            num = np.polymul(num, [T, 1.0])
            den = np.polymul(den, [D * T, 1.0])
    return num, den


def damping_pi_tf(k_p: float, k_i: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """``W (k_p s + k_i)/s W`` with second-order Butterworth ``W`` at ``cutoff_hz`` (Eielsen eq. 16-18)."""
    wc = 2 * np.pi * cutoff_hz
    W = np.array([1.0, np.sqrt(2) * wc, wc * wc])
    num = np.array([k_p, k_i]) * wc ** 4
    den = np.polymul(np.polymul(W, W), [1.0, 0.0])
    return num, den


def siso_controller(ss: tuple, ny: int, kind: str, Ts: float | None, info: dict | None = None) -> DiscreteController:
    """Wrap ``u = C (x_d - y_0)`` as a controller of the loop.

    Parameters
    ----------
    ss : tuple of numpy.ndarray
        ``(A, B, C, D)`` of ``C`` (discrete at ``Ts``, or continuous when ``Ts`` is ``None``).
    ny : int
        Number of measured outputs of the plant (the controller uses the first).
    kind : str
        Controller kind, for reports.
    Ts : float or None
        Sample time in s.
    info : dict, optional
        Design information to keep.

    Returns
    -------
    DiscreteController
        The controller.
    """
    A, B, C, D = ss
    n = A.shape[0]
    e1 = np.zeros((1, ny))
    e1[0, 0] = 1.0
    return DiscreteController(A, -B @ e1, B.reshape(n, 1), C.reshape(1, n), -D.reshape(1, 1) @ e1,
                              D.reshape(1, 1), np.zeros((n, 1)), Ts, kind, info or {})


def continuous_tf(spec) -> tuple[np.ndarray, np.ndarray]:
    """``C(s)`` of a pid, lead_lag, damping_pi or continuous transfer_function spec (numerator, denominator)."""
    v = param_value
    k = spec.kind
    if k == "pid":
        if v(spec.T_f) <= 0:
            raise DesignError("pid needs T_f > 0")
        return pid_tf(v(spec.k_p), v(spec.k_i), v(spec.k_d), v(spec.T_f))
    if k == "lead_lag":
        lead = (v(spec.lead.T), v(spec.lead.D)) if spec.lead else None
        lag = (v(spec.lag.T), v(spec.lag.D)) if spec.lag else None
        if lead and not 0 < lead[1] < 1:
            raise DesignError(f"a lead section needs 0 < D < 1 (got {lead[1]})")
        if lag and not lag[1] > 1:
            raise DesignError(f"a lag section needs D > 1 (got {lag[1]})")
        if any(s and s[0] <= 0 for s in (lead, lag)):
            raise DesignError("lead/lag time constants must be positive")
        return lead_lag_tf(v(spec.K_p), lead, lag)
    if k == "damping_pi":
        if v(spec.cutoff_hz) <= 0:
            raise DesignError("damping_pi needs cutoff_hz > 0")
        return damping_pi_tf(v(spec.k_p), v(spec.k_i), v(spec.cutoff_hz))
    if spec.num is not None:
        return np.array(spec.num, dtype=float), np.array(spec.den, dtype=float)
    z, p = roots_array(spec.zeros), roots_array(spec.poles)
    g = spec.gain if spec.gain is not None else 1.0
    return g * np.real(np.poly(z)) if z.size else np.array([g]), np.real(np.poly(p))


def build_siso(spec, ny: int, Ts: float | None) -> DiscreteController:
    """Design a single-loop controller from its spec, with its repetitive plug-in if configured.

    Parameters
    ----------
    spec : PidSpec or LeadLagSpec or DampingPiSpec or TransferFunctionControllerSpec
        The spec.
    ny : int
        Plant outputs.
    Ts : float or None
        Sample time in s; ``None`` in the continuous domain.

    Returns
    -------
    DiscreteController
        The controller.
    """
    return with_repetitive(_build_siso(spec, ny, Ts), spec, Ts)


def with_repetitive(ctrl: DiscreteController, spec, Ts: float | None) -> DiscreteController:
    """Attach the spec's ``repetitive`` block (if any) to a single-loop controller."""
    rc = getattr(spec, "repetitive", None)
    if rc is None:
        return ctrl
    plugin = build_plugin(rc, Ts)
    return dataclasses.replace(ctrl, plugin=plugin, info={**ctrl.info, "repetitive": plugin.info})


def _build_siso(spec, ny: int, Ts: float | None) -> DiscreteController:
    """:func:`build_siso` without the repetitive plug-in."""
    if spec.kind == "transfer_function" and spec.Ts is not None:
        if Ts is None:
            raise DesignError("a given C(z) cannot be analysed in the continuous domain")
        if abs(spec.Ts - Ts) > 1e-12 * Ts:
            raise DesignError(f"the controller's Ts ({spec.Ts} s) differs from sampling.Ts ({Ts} s)")
        num, den = (np.array(spec.num, dtype=float), np.array(spec.den, dtype=float)) if spec.num is not None \
            else continuous_tf(spec)
        return siso_controller(tf_realization(num, den), ny, spec.kind, Ts, {"num_z": num, "den_z": den})
    num, den = continuous_tf(spec)
    d = spec.discretization
    ss = discretize_ss(tf_realization(num, den), Ts, d.method, d.prewarp_hz)
    return siso_controller(ss, ny, spec.kind, Ts, {"num_s": num, "den_s": den,
                                                   "discretization": d.method if Ts else "continuous"})
