"""The loop with a plug-in repetitive controller: criteria (10) and (15), and stability with the delay.

``T_bar`` and ``S_bar`` are the loop's functions *without* the RC, seen where the RC acts: from the
RC's output ``w`` (added to the error) to the measured position, ``T_bar = L/(1 + L)`` with the loop
gain ``L`` of the base controller (the sampled measurement path in a sampled domain).

Stability: the base loop's poles, and the roots that the RC adds. Those are the zeros of
``1 - (Q - T_bar R) D`` (eq. 9; with ``S_bar`` stable), counted by the argument principle along the
imaginary axis (continuous, the exact delay) or the unit circle (sampled) on a uniform grid fine
enough to follow the delay's phase (1/32 turn per step). In a sampled domain with at most
:data:`MAX_DENSE_STATES` closed-loop states the poles are also computed directly with the delay
states and the spectral radius reported.
"""

from __future__ import annotations

import numpy as np

from nanotune.analysis.loop import SampledPlant, close_loop, closed_loop_poles
from nanotune.design.controller import DiscreteController
from nanotune.design.repetitive import criteria
from nanotune.errors import ModelError

#: the sampled closed loop with the delay states is solved by a dense eigenvalue routine up to this size
MAX_DENSE_STATES = 1500
#: continuous domain: the argument-principle grid ends where |Q - T R| has fallen below this
TAIL = 1e-4


def composite(ctrl: DiscreteController) -> DiscreteController:
    """The controller with its repetitive plug-in as one state-space law (delay states included).

    Parameters
    ----------
    ctrl : DiscreteController
        A single-loop sampled controller (``u = C (x_d - y_0)``) with a plug-in.

    Returns
    -------
    DiscreteController
        States ``[base, RC]`` (``N0`` + filter states), no plug-in.
    """
    p = ctrl.plugin
    if p is None or p.Ts is None:
        raise ModelError("composite() needs a sampled controller with a repetitive plug-in")
    Ar, Br, Cr, Dr = p.state_space()
    Ab, Bb, Cb, Db = ctrl.A, ctrl.Br, ctrl.C, ctrl.Dr
    nb, nr = Ab.shape[0], Ar.shape[0]
    A = np.block([[Ab, Bb @ Cr], [np.zeros((nr, nb)), Ar]])
    B = np.vstack([Bb @ Dr, Br])
    C = np.hstack([Cb, Db @ Cr])
    D = Db @ Dr
    ny = ctrl.By.shape[1]
    e1 = np.zeros((1, ny))
    e1[0, 0] = 1.0
    return DiscreteController(A, -B @ e1, B, C, -D @ e1, D, np.zeros((nb + nr, 1)), ctrl.Ts, ctrl.kind, ctrl.info)


def delay_state_radius(sp: SampledPlant, ctrl: DiscreteController, plant_d) -> float | None:
    """Spectral radius of the sampled closed loop with the RC's delay states (1).

    ``None`` beyond :data:`MAX_DENSE_STATES` states: :func:`unstable_roots` decides then.
    """
    full = composite(ctrl)
    if full.n + plant_d.n > MAX_DENSE_STATES:
        return None
    return float(np.max(np.abs(closed_loop_poles(sp, full, plant_d))))


def _loop_without_rc(sp: SampledPlant, ctrl: DiscreteController, f_hz: np.ndarray, response=None):
    base = ctrl.base
    G_uy, G_ur = base.freqresp(f_hz)
    cl = close_loop(response if response is not None else sp.response(f_hz), G_uy, G_ur, (), control=False)
    L = cl.loop
    return L / (1.0 + L), 1.0 / (1.0 + L)


def unstable_roots(sp: SampledPlant, ctrl: DiscreteController) -> tuple[int, float]:
    """Roots the repetitive loop adds outside the stability region (argument principle).

    Parameters
    ----------
    sp : SampledPlant
        The plant with hold and filters (its domain decides the contour).
    ctrl : DiscreteController
        The controller with its plug-in.

    Returns
    -------
    unstable : int
        Number of unstable roots (0: stable, given a stable loop without the RC).
    distance : float
        ``min |1 - (Q - T R) D|`` on the contour (1): how close the loop comes to instability.
    """
    p = ctrl.plugin
    if sp.continuous:
        tau = p.period_s - p.delta_s
        f_end = 20.0 * float(p.info["q_cutoff_hz"])
        for _ in range(8):  # extend until |Q - T R| has decayed
            Tb, _ = _loop_without_rc(sp, ctrl, np.array([f_end]))
            Q, R = p.filters(np.array([2j * np.pi * f_end]))
            if abs(Q[0] - Tb[0] * R[0]) < TAIL:
                break
            f_end *= 4.0
        n = int(np.ceil(32.0 * f_end * tau)) + 2000
        f = np.linspace(0.0, f_end, n)
        f[0] = 1e-6 * f[1]  # an integrator of the controller is singular at exactly 0
        lam = 2j * np.pi * f
    else:
        n = 32 * p.n_delay + 4000
        theta = np.linspace(0.0, np.pi, n)
        theta[0] = 1e-6 * theta[1]
        f = theta / (2 * np.pi * p.Ts)
        f[-1] *= 1 - 1e-12  # the hold's response at exactly Nyquist
        lam = np.exp(1j * theta)
    Tb, _ = _loop_without_rc(sp, ctrl, f)
    Q, R = p.filters(lam)
    G = (Q - Tb * R) * p.delay(lam)
    phi = 1.0 - G
    dang = np.angle(phi[1:] / phi[:-1])
    return int(-round(2.0 * float(np.sum(dang)) / (2 * np.pi))), float(np.min(np.abs(phi)))


def uncertainty_weight(spec, f_hz: np.ndarray) -> np.ndarray | None:
    """``|w_G|`` on a grid from an :class:`~nanotune.design.repetitive.UncertaintyWeight` (``None`` without one)."""
    if spec is None:
        return None
    if spec.table is not None:
        fs = np.array([r[0] for r in spec.table])
        ws = np.array([r[1] for r in spec.table])
        lf = np.log(np.clip(f_hz, fs[0], fs[-1]))
        with np.errstate(divide="ignore"):
            lw = np.interp(lf, np.log(fs), np.log(np.where(ws > 0, ws, 1e-300)))
        return np.exp(lw)
    s = 2j * np.pi * f_hz
    return np.abs(np.polyval(spec.tf[0], s) / np.polyval(spec.tf[1], s))


def repetitive_figures(sp: SampledPlant, ctrl: DiscreteController, f_hz: np.ndarray, response,
                       plant_d) -> dict:
    """Criteria, stability and design figures of a controller's repetitive plug-in.

    Parameters
    ----------
    sp : SampledPlant
        Plant with hold and filters.
    ctrl : DiscreteController
        The controller with its plug-in.
    f_hz : numpy.ndarray
        Analysis grid, Hz.
    response : PlantResponse
        The plant's paths on that grid.
    plant_d : StateSpace
        The sampled plant (for the poles with the delay states).

    Returns
    -------
    dict
        JSON-ready figures (``criterion_nominal`` = ``||Q - T R||_inf``, its frequency,
        ``criterion_robust`` (eq. 15, with the plug-in's ``uncertainty``), ``stable``, ``unstable_roots``,
        ``stability_method``, ``spectral_radius`` when the poles were computed, the design values)
        and, under ``"curves"``, the criteria on the grid for the plots.
    """
    p = ctrl.plugin
    Tb, Sb = _loop_without_rc(sp, ctrl, f_hz, response)
    wg = uncertainty_weight(p.uncertainty, f_hz)
    crit = criteria(p, ctrl.points(f_hz), Tb, Sb, wg)
    i = int(np.argmax(crit["nominal"]))
    out = {**p.info, "criterion_nominal": float(crit["nominal"][i]), "criterion_nominal_f_hz": float(f_hz[i])}
    if "robust" in crit:
        j = int(np.argmax(crit["robust"]))
        out.update({"criterion_robust": float(crit["robust"][j]), "criterion_robust_f_hz": float(f_hz[j])})
    bad, dist = unstable_roots(sp, ctrl)
    out.update({"unstable_roots": bad, "stability_distance": dist, "stability_method": "argument principle"})
    rho = None if sp.continuous else delay_state_radius(sp, ctrl, plant_d)
    if rho is not None:
        out["spectral_radius"] = rho
        out["stability_method"] = "closed-loop poles with the delay states"
    out["stable"] = bool(out.get("spectral_radius", 0.0) < 1.0 and bad == 0)
    out["curves"] = {"f_hz": f_hz, **crit}
    return out


__all__ = ["MAX_DENSE_STATES", "composite", "delay_state_radius", "repetitive_figures", "uncertainty_weight",
           "unstable_roots"]
