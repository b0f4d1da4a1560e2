"""LQG+I: LQR with integrator and Kalman filter (Pechgraber et al., Sec. III-A, eq. 10-16).

Semantics of seed-facts 4: the LQR is designed on the *continuous* plant
augmented with ``dz_I/dt = x_d - x`` (printed ``[[A, 0], [-C1, 0]]``),
discretised with ``lqrd``; the Kalman filter with ``kalmd``. The implemented
integrator is ``z_I[k+1] = z_I[k] + Ts (x_d[k] - x_meas[k])`` and the law is
eq. (16), ``u = K_z (x_hat - X x_d) + K_I z_I + U x_d`` with ``K = -K_lqr``.
"""

from __future__ import annotations

import numpy as np

from nanotune.design.controller import DiscreteController, estimator_matrices, with_estimator
from nanotune.design.riccati import kalmd, lqrd
from nanotune.errors import DesignError
from nanotune.plant.statespace import StateSpace, steady_state, zoh_matrices


def design_kalman(plant: StateSpace, qn: np.ndarray, rn: np.ndarray, Ts: float):
    """Kalman filter of the plant with diagonal continuous weights (``kalmd``).

    Parameters
    ----------
    plant : StateSpace
        Continuous plant with outputs ``[x, i]``.
    qn : numpy.ndarray
        Diagonal of ``Qn`` (one entry per plant state, state units squared per s).
    rn : numpy.ndarray
        Diagonal of ``Rn`` (m^2 s, A^2 s); ``Rd = Rn/Ts``.
    Ts : float
        Sample time in s.

    Returns
    -------
    KalmanDesign
        The checked filter.
    """
    qn = np.asarray(qn, dtype=float)
    rn = np.asarray(rn, dtype=float)
    if qn.shape != (plant.n,) or rn.shape != (plant.C.shape[0],):
        raise DesignError(f"Kalman weights need qn of length {plant.n} and rn of length {plant.C.shape[0]}")
    return kalmd(plant.A, plant.C, np.diag(qn), np.diag(rn), Ts)


def design_lqg_i(plant: StateSpace, q: np.ndarray, R: float, qn: np.ndarray, rn: np.ndarray,
                 Ts: float, estimator: str = "predictor") -> DiscreteController:
    """Design the LQG+I controller.

    Parameters
    ----------
    plant : StateSpace
        Continuous plant, input ``u`` (V), outputs ``[x (m), i (A)]``.
    q : numpy.ndarray
        Diagonal of the continuous LQR state weight, ``n + 1`` entries (the
        last on the integrator state ``z_I``, in m s).
    R : float
        Continuous input weight (1/V^2).
    qn, rn : numpy.ndarray
        Diagonals of the continuous Kalman weights (``n`` and 2 entries).
    Ts : float
        Sample time in s.
    estimator : {"predictor", "current"}
        Estimator form.

    Returns
    -------
    DiscreteController
        The controller; ``info`` carries ``Phi``, ``Gamma``, ``K_z``, ``K_I``,
        ``L``, ``M``, ``X``, ``U`` and the Riccati checks.
    """
    n = plant.n
    q = np.asarray(q, dtype=float)
    if q.shape != (n + 1,):
        raise DesignError(f"lqg_i needs q of length {n + 1} (got {q.size})")
    if not (np.isfinite(R) and R > 0):
        raise DesignError(f"lqg_i needs R > 0 (got {R})")
    A, b, C = plant.A, plant.B, plant.C
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[n, :n] = -C[0]
    Ba = np.vstack([b, np.zeros((1, 1))])
    lq = lqrd(Aa, Ba, np.diag(q), np.array([[float(R)]]), Ts)
    K = -lq.K
    K_z, K_I = K[:, :n], float(K[0, n])
    kf = design_kalman(plant, qn, rn, Ts)
    Phi, Gam = zoh_matrices(A, b, Ts)
    X, U = steady_state(A, b, C[0])
    est = estimator_matrices(Phi, Gam, C, kf, estimator)
    ny = C.shape[0]
    e1 = np.zeros((1, ny))
    e1[0, 0] = 1.0
    parts = with_estimator(
        A=np.ones((1, 1)), By=-Ts * e1, Bh=np.zeros((1, n)), Br=np.array([[Ts]]),
        C=np.array([[K_I]]), Dy=np.zeros((1, ny)), Dh=K_z,
        Dr=np.array([[U - float((K_z @ X)[0])]]), est=est)
    info = {
        "Phi": Phi, "Gamma": Gam, "C": C, "K_z": K_z[0], "K_I": K_I, "L": kf.L, "M": kf.M,
        "X": X, "U": U, "estimator": estimator,
        "lqr_residual": lq.residual, "lqr_rho": lq.rho, "kf_residual": kf.residual, "kf_rho": kf.rho,
    }
    return DiscreteController(*parts, Ts=Ts, kind="lqg_i", info=info)
