"""Discrete LQR and LQG on any plant (Antoniak et al., Sec. II-D, II-E).

The design model is the plant's realisation, or its balanced truncation
(:mod:`nanotune.plant.reduce`), discretised under zero-order hold at the
controller's sample time (a discrete plant is used as it is). On it:

- the LQR ``u = -K x + N x_d`` minimising ``sum x'Qx + u'Ru`` (discrete
  weights), with ``N`` for unit DC gain of the model's closed loop
  (``N = 1/(C (I - Phi + Gamma K)^{-1} Gamma)``, the "pre-compensator" of
  the paper), or with an integrator state ``z[k+1] = z[k] + Ts (x_d - y_0)``
  and the steady-state feed-forward of :mod:`nanotune.design.lqgi`;
- ``lqr``: every plant state measured, ``x_r = T x`` for a reduced model;
- ``lqg``: the steady-state Kalman filter on the measured outputs,
  ``cov(w) = W``, ``cov(v) = V``, predictor or current form, assembled by
  :func:`nanotune.design.controller.with_estimator`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.config.schema import LqgSpec, LqrSpec, param_value
from nanotune.design.controller import DiscreteController, estimator_matrices, with_estimator
from nanotune.design.riccati import dlqr_cross, kalman_discrete
from nanotune.errors import DesignError
from nanotune.plant.reduce import balanced_truncation
from nanotune.plant.statespace import StateSpace, zoh_matrices


@dataclass(frozen=True)
class DesignModel:
    """The discrete model a state-space design works on.

    Attributes
    ----------
    Phi, Gamma, C : numpy.ndarray
        Discrete model, measured outputs in the rows of ``C`` (position first).
    T : numpy.ndarray
        Its states from the plant's, ``x_r = T x`` (identity without reduction).
    hsv : numpy.ndarray or None
        Hankel singular values when reduced.
    error_bound : float or None
        H-infinity bound of the reduction error (m/V).
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    T: np.ndarray
    hsv: np.ndarray | None = None
    error_bound: float | None = None

    @property
    def n(self) -> int:
        """States of the design model."""
        return self.Phi.shape[0]


def design_model(plant: StateSpace, Ts: float, order: int | None) -> DesignModel:
    """The (reduced) plant discretised at ``Ts``.

    Parameters
    ----------
    plant : StateSpace
        Plant, continuous or discrete at ``Ts``; strictly proper.
    Ts : float
        Sample time in s.
    order : int or None
        Balanced truncation to this order first.

    Returns
    -------
    DesignModel
        The model.
    """
    if np.any(plant.D):
        raise DesignError("a state-space design needs a strictly proper plant (D = 0)")
    A, B, C = plant.A, plant.B, plant.C
    T, hsv, bound = np.eye(plant.n), None, None
    if order is not None and order < plant.n:
        red = balanced_truncation(A, B, C, plant.D, order, discrete=plant.Ts is not None)
        A, B, C, T, hsv, bound = red.A, red.B, red.C, red.T, red.hsv, red.error_bound
    if plant.Ts is None:
        Phi, Gam = zoh_matrices(A, B, Ts)
    else:
        if abs(plant.Ts - Ts) > 1e-12 * Ts:
            raise DesignError(f"the plant's Ts ({plant.Ts} s) differs from sampling.Ts ({Ts} s)")
        Phi, Gam = A, B
    return DesignModel(Phi, Gam, C, T, hsv, bound)


def weight_matrix(w, n: int, what: str) -> np.ndarray:
    """A symmetric positive semidefinite ``n x n`` weight from a diagonal or a full matrix.

    Parameters
    ----------
    w : tuple
        The diagonal (numbers or ``{value, ...}``) or the rows of the matrix.
    n : int
        Size (states of the design model).
    what : str
        Key name, for messages.

    Returns
    -------
    numpy.ndarray
        The matrix.
    """
    if w and isinstance(w[0], tuple):
        M = np.array(w, dtype=float)
        if M.shape != (n, n):
            raise DesignError(f"{what} must be {n} x {n} (the design model's states), got {M.shape[0]} x "
                              f"{M.shape[1] if M.ndim == 2 else 0}")
        if not np.allclose(M, M.T, rtol=1e-12, atol=0.0):
            raise DesignError(f"{what} must be symmetric")
    else:
        if len(w) != n:
            raise DesignError(f"{what} needs {n} diagonal entries (the design model's states), got {len(w)}")
        M = np.diag([param_value(v) for v in w])
    ev = np.linalg.eigvalsh(M)
    if ev.min() < -1e-12 * max(ev.max(), 1e-300):
        raise DesignError(f"{what} must be positive semidefinite (smallest eigenvalue {ev.min():.3g})")
    return M


def _reference_gain(model: DesignModel, K: np.ndarray) -> float:
    """``N`` for unit DC gain of ``x[k+1] = (Phi - Gamma K) x + Gamma N r``, ``y = C_0 x``."""
    n = model.n
    g = float(model.C[0] @ np.linalg.solve(np.eye(n) - model.Phi + model.Gamma @ K, model.Gamma)[:, 0])
    if abs(g) < 1e-300:
        raise DesignError("the closed loop has no DC gain: precompensator dc is undefined")
    return 1.0 / g


def _lqr(spec, model: DesignModel, Ts: float) -> dict:
    """The LQR gains (``u = -K x``), with the integrator state appended when configured."""
    n = model.n
    Q = weight_matrix(spec.Q, n, "Q")
    R = param_value(spec.R)
    Phi, Gam = model.Phi, model.Gamma
    if spec.integrator is not None:
        Phi = np.block([[Phi, np.zeros((n, 1))], [-Ts * model.C[:1], np.ones((1, 1))]])
        Gam = np.vstack([Gam, np.zeros((1, 1))])
        Q = np.block([[Q, np.zeros((n, 1))], [np.zeros((1, n)), np.array([[param_value(spec.integrator)]])]])
    K, P, residual, rho = dlqr_cross(Phi, Gam, Q, np.array([[R]]), np.zeros((Phi.shape[0], 1)))
    out = {"K": K[:, :n], "K_I": float(-K[0, n]) if spec.integrator is not None else None,
           "lqr_residual": residual, "lqr_rho": rho}
    if spec.integrator is not None:
        # steady state for a unit position: [Phi - I, Gamma; C0, 0] [X; U] = [0; 1]
        M = np.block([[model.Phi - np.eye(n), model.Gamma], [model.C[:1], np.zeros((1, 1))]])
        XU = np.linalg.solve(M, np.append(np.zeros(n), 1.0))
        out["X"], out["U"] = XU[:n], float(XU[n])
        out["N"] = float(out["U"] + out["K"][0] @ out["X"])
    else:
        out["N"] = _reference_gain(model, out["K"]) if spec.precompensator == "dc" else float(spec.precompensator)
    return out


def _info(spec, model: DesignModel, g: dict) -> dict:
    info = {"design_order": model.n, "K": g["K"][0], "N": g["N"], "lqr_residual": g["lqr_residual"],
            "lqr_rho": g["lqr_rho"], "Phi": model.Phi, "Gamma": model.Gamma, "C": model.C}
    if g["K_I"] is not None:
        info["K_I"] = g["K_I"]
    if model.hsv is not None:
        info.update({"hankel_singular_values": model.hsv, "reduction_error_bound": model.error_bound})
    return info


def design_lqr(spec: LqrSpec, plant: StateSpace, Ts: float) -> DiscreteController:
    """State feedback with every plant state measured.

    Parameters
    ----------
    spec : LqrSpec
        The spec.
    plant : StateSpace
        The plant (``ny`` measured outputs, ``n`` states).
    Ts : float
        Sample time in s.

    Returns
    -------
    DiscreteController
        Inputs ``[y_meas (ny), x (n)]``: the measured outputs (the integrator
        uses the position) and the plant's states; no state unless ``integrator``.
    """
    model = design_model(plant, Ts, spec.model.order)
    g = _lqr(spec, model, Ts)
    ny, n = plant.C.shape[0], plant.n
    Kx = g["K"] @ model.T  # on the plant's own states
    Dy = np.hstack([np.zeros((1, ny)), -Kx])
    if g["K_I"] is None:
        ctrl = (np.zeros((0, 0)), np.zeros((0, ny + n)), np.zeros((0, 1)), np.zeros((1, 0)), Dy,
                np.array([[g["N"]]]))
    else:
        By = np.zeros((1, ny + n))
        By[0, 0] = -Ts
        ctrl = (np.ones((1, 1)), By, np.array([[Ts]]), np.array([[g["K_I"]]]), Dy, np.array([[g["N"]]]))
    A, By, Br, C, Dy, Dr = ctrl
    info = _info(spec, model, g) | {"states_measured": True, "n_measured": ny}
    return DiscreteController(A, By, Br, C, Dy, Dr, np.zeros((A.shape[0], 1)), Ts, "lqr", info)


def design_lqg(spec: LqgSpec, plant: StateSpace, Ts: float) -> DiscreteController:
    """LQR on the Kalman filter's estimate of the design model's states.

    Parameters
    ----------
    spec : LqgSpec
        The spec.
    plant : StateSpace
        The plant (its measured outputs feed the filter).
    Ts : float
        Sample time in s.

    Returns
    -------
    DiscreteController
        States ``[z_I (with integrator), x_hat]``; inputs the measured outputs.
    """
    model = design_model(plant, Ts, spec.model.order)
    g = _lqr(spec, model, Ts)
    n, ny = model.n, model.C.shape[0]
    W = weight_matrix(spec.W, n, "W")
    V = spec.V if isinstance(spec.V, tuple) else (spec.V,)
    if len(V) != ny:
        raise DesignError(f"V needs {ny} entries (one per measured output), got {len(V)}")
    kf = kalman_discrete(model.Phi, model.C, W, np.diag([param_value(v) for v in V]))
    est = estimator_matrices(model.Phi, model.Gamma, model.C, kf, spec.estimator)
    e1 = np.zeros((1, ny))
    e1[0, 0] = 1.0
    K = g["K"]
    if g["K_I"] is None:
        parts = with_estimator(A=np.zeros((0, 0)), By=np.zeros((0, ny)), Bh=np.zeros((0, n)), Br=np.zeros((0, 1)),
                               C=np.zeros((1, 0)), Dy=np.zeros((1, ny)), Dh=-K, Dr=np.array([[g["N"]]]), est=est)
    else:
        parts = with_estimator(A=np.ones((1, 1)), By=-Ts * e1, Bh=np.zeros((1, n)), Br=np.array([[Ts]]),
                               C=np.array([[g["K_I"]]]), Dy=np.zeros((1, ny)), Dh=-K,
                               Dr=np.array([[g["N"]]]), est=est)  # N = U + K X, the steady-state feed-forward
    info = _info(spec, model, g) | {"L": kf.L, "M": kf.M, "kf_residual": kf.residual, "kf_rho": kf.rho,
                                    "estimator": spec.estimator}
    return DiscreteController(*parts, Ts=Ts, kind="lqg", info=info)


__all__ = ["DesignModel", "design_lqg", "design_lqr", "design_model", "weight_matrix"]
