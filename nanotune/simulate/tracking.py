"""Tracking of a periodic reference by the sampled loop (Eielsen et al., Sec. IV-B, Table II).

The plant is the exact ZOH discretisation with its filters (the samples of the continuous loop), the
controller runs at ``Ts`` with its repetitive plug-in as a ring buffer of ``N0`` samples, the
all-pass of the fraction, ``Q`` and ``R``; the control value is limited to ``+-V_s``. Noise,
hysteresis and creep are not modelled. Reported per controller, over the last simulated period
(the steady state): the maximum error (ME) and the RMSE, absolute and relative to the reference's
amplitude, of the *actual* error ``r - x`` at the samples and, for a ``damping_pi``, of the error
Eielsen et al. measure, ``eps = W_a (r - x)`` (the anti-aliasing filter ``W_a``); the periods to
converge (from which on the per-period ME has shed 95 % of its initial excess over the steady
state, a settling time) and to the steady state (within 10 % of the last period's ME); and the
control signal against ``+-V_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.design.controller import DiscreteController
from nanotune.design.repetitive import triangle_at
from nanotune.errors import ConfigError
from nanotune.plant.statespace import StateSpace

#: converged: from this period on, the per-period ME has shed 95 % of its initial excess over the steady state
SETTLED_FRACTION = 0.05
#: steady: from this period on, the per-period ME is within 10 % of the last one's (plus 1e-4 of the amplitude)
CONVERGED_REL, CONVERGED_ABS = 1.10, 1e-4


def _settled(me: np.ndarray, limit: float) -> int:
    """The first period (1-based) from which every period's ME stays at or below ``limit``."""
    above = np.nonzero(me > limit)[0]
    return int(above[-1] + 2) if above.size else 1


def reference_fn(shape: str, smooth: float = 0.1, table: np.ndarray | None = None):
    """A unit-amplitude periodic reference as a function of the phase (periods, any real).

    Parameters
    ----------
    shape : {"triangle", "sine", "table"}
        The modified triangle (Sec. IV-B), a sine, or one period from a table.
    smooth : float
        Triangle: fraction of each period replaced by the interpolating polynomial.
    table : numpy.ndarray, optional
        ``shape="table"``: one period ``(phase in [0, 1), value)``, scaled to peak 1 by the caller.

    Returns
    -------
    callable
        ``r(phase) -> values``.
    """
    if shape == "sine":
        return lambda ph: np.sin(2 * np.pi * np.asarray(ph))
    if shape == "triangle":
        return lambda ph: triangle_at(np.mod(ph, 1.0), smooth)
    if shape == "table":
        ph, val = table[:, 0], table[:, 1]
        xp = np.concatenate([ph, [1.0]])
        fp = np.concatenate([val, val[:1]])
        return lambda p: np.interp(np.mod(p, 1.0), xp, fp)
    raise ConfigError(f"unknown reference {shape!r} (expected triangle, sine or a CSV file)", "--reference")


@dataclass(frozen=True)
class TrackingRun:
    """One controller tracking a periodic reference.

    Attributes
    ----------
    t : numpy.ndarray
        Sample instants, s.
    r, x, u : numpy.ndarray
        Reference, true position (m) and applied control value (V) at the samples.
    error : numpy.ndarray
        Actual error ``r - x`` (m).
    measured : numpy.ndarray or None
        ``W_a (r - x)`` for a damping PI (m), else ``None``.
    samples_per_period : float
        ``Tp / Ts``.
    figures : dict
        The reported figures (JSON-ready).
    """

    t: np.ndarray
    r: np.ndarray
    x: np.ndarray
    u: np.ndarray
    error: np.ndarray
    measured: np.ndarray | None
    samples_per_period: float
    figures: dict


def run_loop(plant_d: StateSpace, ctrl: DiscreteController, r: np.ndarray, u_lim: float,
             noise: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step the sampled loop sample by sample; a repetitive plug-in runs as a ring buffer.

    Parameters
    ----------
    plant_d : StateSpace
        The sampled plant with filters, outputs ``[x, y_meas...]``.
    ctrl : DiscreteController
        The controller (anti-windup through ``Bu``).
    r : numpy.ndarray
        Reference per sample, m.
    u_lim : float
        ``|u|`` limit, V (``inf`` for none).
    noise : numpy.ndarray, optional
        Added to the measurements, shape ``(steps, ny)``.

    Returns
    -------
    x, y, u : numpy.ndarray
        True position (m), measurements (with the noise) and applied control value (V) per sample.
    """
    Phi, Gam = plant_d.A, plant_d.B[:, 0]
    cx = plant_d.C[0]
    ny = ctrl.By.shape[1]
    Cm = plant_d.C[1:1 + ny]
    steps = r.size
    noise = np.zeros((steps, ny)) if noise is None else noise
    xp = np.zeros(Phi.shape[0])
    xs, us, ys = np.zeros(steps), np.zeros(steps), np.zeros((steps, ny))
    p = ctrl.plugin
    if p is None:
        xc = np.zeros(ctrl.n)  # the law of controller.json: xi+ = A xi + By y + Br r + Bu (sat(u) - u)
        for k in range(steps):
            y = Cm @ xp + noise[k]
            u = float(ctrl.C[0] @ xc + ctrl.Dy[0] @ y + ctrl.Dr[0, 0] * r[k])
            ua = min(max(u, -u_lim), u_lim)
            xc = ctrl.A @ xc + ctrl.By @ y + ctrl.Br[:, 0] * r[k] + ctrl.Bu[:, 0] * (ua - u)
            xs[k], ys[k], us[k] = cx @ xp, y, ua
            xp = Phi @ xp + Gam * ua
        return xs, ys, us
    # u = C (eps + w): the base law on v = eps + w, eps = r - y_0
    Ab, Bb, Cb, Db = ctrl.A, ctrl.Br[:, 0], ctrl.C[0], float(ctrl.Dr[0, 0])
    Aq, Bq, Cq, Dq = (np.asarray(m, dtype=float) for m in p.q_ss)
    Ar, Br, Cr, Dr = (np.asarray(m, dtype=float) for m in p.r_ss)
    Bq, Cq, Dq, Br, Cr, Dr = Bq[:, 0], Cq[0], float(Dq[0, 0]), Br[:, 0], Cr[0], float(Dr[0, 0])
    N, a = p.n_delay, p.allpass
    ring = np.zeros(N)  # m[k - N0 ... k - 1]
    xa = 0.0
    xq, xr, xb = np.zeros(Aq.shape[0]), np.zeros(Ar.shape[0]), np.zeros(Ab.shape[0])
    for k in range(steps):
        y = Cm @ xp + noise[k]
        eps = r[k] - float(y[0])
        md = ring[k % N]  # m[k - N0]
        yd = (1.0 - a * a) * xa + a * md
        xa = -a * xa + md
        m = eps + float(Cq @ xq) + Dq * yd
        xq = Aq @ xq + Bq * yd
        w = float(Cr @ xr) + Dr * yd
        xr = Ar @ xr + Br * yd
        ring[k % N] = m
        v = eps + w
        u = float(Cb @ xb) + Db * v
        ua = min(max(u, -u_lim), u_lim)
        xb = Ab @ xb + Bb * v
        xs[k], ys[k], us[k] = cx @ xp, y, ua
        xp = Phi @ xp + Gam * ua
    return xs, ys, us


def simulate_tracking(plant_d: StateSpace, ctrl: DiscreteController, ref, f_p_hz: float, amplitude_m: float,
                      periods: int, V_s: float | None, measured_filter: tuple | None = None) -> TrackingRun:
    """Track ``amplitude_m * ref(f_p t)`` for ``periods`` periods.

    Parameters
    ----------
    plant_d : StateSpace
        The sampled plant with filters, outputs ``[x, y_meas...]``.
    ctrl : DiscreteController
        The sampled controller (with its repetitive plug-in, if any).
    ref : callable
        Unit reference of the phase (:func:`reference_fn`).
    f_p_hz : float
        Fundamental frequency, Hz.
    amplitude_m : float
        Amplitude, m.
    periods : int
        Periods to simulate (the last is the steady state).
    V_s : float or None
        Actuator limit, V.
    measured_filter : tuple, optional
        ``(b, a)`` of the discrete ``W_a`` whose output is the measured error.

    Returns
    -------
    TrackingRun
        Signals and figures.
    """
    Ts = plant_d.Ts
    spp = 1.0 / (f_p_hz * Ts)
    steps = int(np.ceil(periods * spp))
    t = np.arange(steps) * Ts
    r = amplitude_m * ref(f_p_hz * t)
    x, _, u = run_loop(plant_d, ctrl, r, np.inf if V_s is None else float(V_s))
    e = r - x
    import scipy.signal  # here: its import takes 2 s

    meas = scipy.signal.lfilter(*measured_filter, e) if measured_filter is not None else None
    per = np.floor(f_p_hz * t + 1e-9).astype(int)
    me = np.array([np.max(np.abs(e[per == k])) for k in range(periods)])
    last = per == periods - 1
    conv = _settled(me, me[-1] + SETTLED_FRACTION * (me[0] - me[-1]))
    steady = _settled(me, CONVERGED_REL * me[-1] + CONVERGED_ABS * amplitude_m)
    fig = {"me_m": float(me[-1]), "me_rel": float(me[-1] / amplitude_m),
           "rmse_m": float(np.sqrt(np.mean(e[last] ** 2))), "rmse_rel": float(np.sqrt(np.mean(e[last] ** 2)) / amplitude_m),
           "periods": int(periods), "periods_to_converge": conv if conv < periods else None,
           "periods_to_steady_state": steady if steady < periods else None,
           "period_me_m": me.tolist(), "u_peak_v": float(np.max(np.abs(u))),
           "u_limit_v": None if V_s is None else float(V_s),
           "saturated": bool(V_s is not None and np.max(np.abs(u)) >= float(V_s) * (1 - 1e-12))}
    if meas is not None:
        mm = float(np.max(np.abs(meas[last])))
        rm = float(np.sqrt(np.mean(meas[last] ** 2)))
        fig.update({"me_measured_m": mm, "me_measured_rel": mm / amplitude_m, "rmse_measured_m": rm,
                    "rmse_measured_rel": rm / amplitude_m})
    return TrackingRun(t, r, x, u, e, meas, spp, fig)


__all__ = ["TrackingRun", "reference_fn", "run_loop", "simulate_tracking"]
