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
import scipy.linalg

from nanotune.design.controller import DiscreteController, estimator_matrices, with_estimator
from nanotune.design.riccati import dlqr_cross, kalman_discrete, process_noise_integral, van_loan_cost
from nanotune.errors import DesignError
from nanotune.plant.reduce import balanced_truncation
from nanotune.plant.statespace import StateSpace, delay_states, zoh_matrices, zoh_with_delay


@dataclass(frozen=True)
class LqrWeights:
    """The LQR of ``lqr`` and ``lqg`` (MATLAB ``dlqr``, or ``lqrd`` with ``weights="continuous"``).

    Attributes
    ----------
    Q : numpy.ndarray
        State weight: a diagonal (1-D) or the full symmetric matrix, on the design model's plant
        states (or on every state, delay states included).
    R : float
        Input weight, 1/V^2.
    N : numpy.ndarray or None
        Cross weight of ``2 x'Nu``, one entry per state of ``Q``.
    integrator : float or None
        Weight on the integrator state ``z[k+1] = z[k] + Ts (x_d - y_0)``, 1/(m s)^2.
    precompensator : "dc" or float
        Reference gain ``N`` of ``u = -K x + N x_d``: unit DC gain, or a number (ignored with the integrator).
    order : int or None
        Balanced truncation of the plant to this order first.
    weights : {"discrete", "continuous"}
        How ``Q``, ``R``, ``N`` (and the Kalman weights) are read.
    """

    Q: np.ndarray
    R: float
    N: np.ndarray | None = None
    integrator: float | None = None
    precompensator: str | float = "dc"
    order: int | None = None
    weights: str = "discrete"


@dataclass(frozen=True)
class KalmanWeights:
    """The Kalman filter of ``lqg`` (MATLAB ``dlqe``/``kalman``, or ``kalmd`` with continuous weights).

    Attributes
    ----------
    W : numpy.ndarray
        Process-noise covariance: a diagonal (1-D) or the full matrix, per column of ``G``.
    V : numpy.ndarray
        Measurement-noise covariance per measured output (1-D: m^2, A^2).
    G : numpy.ndarray or None
        Noise input matrix (design-model states x noise inputs); default the identity.
    noise_cross : numpy.ndarray or None
        ``E[w v']`` (noise inputs x measured outputs).
    estimator : {"predictor", "current"}
        The estimator's form.
    """

    W: np.ndarray
    V: np.ndarray
    G: np.ndarray | None = None
    noise_cross: np.ndarray | None = None
    estimator: str = "predictor"


@dataclass(frozen=True)
class DesignModel:
    """The discrete model a state-space design works on.

    Attributes
    ----------
    Phi, Gamma, C : numpy.ndarray
        Discrete model, measured outputs in the rows of ``C`` (position first); states
        ``[x_r, u[k-l], ..., u[k-1]]``: the (reduced) plant's, then the delayed inputs.
    T : numpy.ndarray
        Its plant states from the plant's, ``x_r = T x`` (identity without reduction).
    n_x : int
        States of the (reduced) plant, ``x_r``.
    n_delay : int
        Delay states ``l`` (0 without an input delay).
    hsv : numpy.ndarray or None
        Hankel singular values when reduced.
    error_bound : float or None
        H-infinity bound of the reduction error (m/V).
    A_c, B_c : numpy.ndarray or None
        The continuous (reduced) plant, for continuous weights (``None`` for a discrete plant).
    Ts : float
        Sample time in s.
    delay_s : float
        The plant's input delay, s.
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    T: np.ndarray
    n_x: int = 0
    n_delay: int = 0
    hsv: np.ndarray | None = None
    error_bound: float | None = None
    A_c: np.ndarray | None = None
    B_c: np.ndarray | None = None
    Ts: float = 0.0
    delay_s: float = 0.0

    @property
    def n(self) -> int:
        """States of the design model (plant and delay states)."""
        return self.Phi.shape[0]

    def pad(self, M: np.ndarray) -> np.ndarray:
        """A square weight on the plant states ``x_r`` as one on every state (zero on the delay states)."""
        M = np.asarray(M, dtype=float)
        if M.shape[0] == self.n:
            return M
        out = np.zeros((self.n, self.n))
        out[:self.n_x, :self.n_x] = M
        return out

    def pad_rows(self, M: np.ndarray) -> np.ndarray:
        """Columns on the plant states ``x_r`` (``(n_x, k)``) as columns on every state (zero rows for the delay)."""
        M = np.asarray(M, dtype=float)
        if M.shape[0] == self.n:
            return M
        return np.vstack([M, np.zeros((self.n - self.n_x, M.shape[1]))])


def design_model(plant: StateSpace, Ts: float, order: int | None) -> DesignModel:
    """The (reduced) plant discretised at ``Ts``, with its input delay as states.

    A continuous plant is discretised under zero-order hold, with a fractional delay exactly
    (:func:`~nanotune.plant.statespace.zoh_with_delay`); a discrete plant (``Ts`` set) is used
    as it is, a whole number of delay samples appended (:func:`~nanotune.plant.statespace.delay_states`).

    Parameters
    ----------
    plant : StateSpace
        Plant, continuous or discrete at ``Ts``; strictly proper; ``plant.delay_s`` its input delay.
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
    n_x, delay = A.shape[0], plant.delay_s
    ell = 0
    if plant.Ts is None:
        if delay > 0:
            Phi, Gam, ell = zoh_with_delay(A, B, Ts, delay)
        else:
            Phi, Gam = zoh_matrices(A, B, Ts)
        A_c, B_c = A, B
    else:
        if abs(plant.Ts - Ts) > 1e-12 * Ts:
            raise DesignError(f"the plant's Ts ({plant.Ts} s) differs from sampling.Ts ({Ts} s)")
        Phi, Gam, A_c, B_c = A, B, None, None
        if delay > 0:
            ell = int(round(delay / Ts))
            if abs(ell * Ts - delay) > 1e-9 * Ts:
                raise DesignError("the delay of a discrete plant must be a whole number of samples")
            aug = delay_states(StateSpace(A, B, C, np.zeros((C.shape[0], 1)), Ts), ell)
            Phi, Gam = aug.A, aug.B
    C = np.hstack([C, np.zeros((C.shape[0], ell))])
    return DesignModel(Phi, Gam, C, T, n_x, ell, hsv, bound, A_c, B_c, Ts, delay)


def weight_matrix(w, n: int, what: str, sizes: tuple[int, ...] | None = None) -> np.ndarray:
    """A symmetric positive semidefinite weight from a diagonal or a full matrix.

    Parameters
    ----------
    w : array_like
        The diagonal (1-D) or the matrix (2-D).
    n : int
        Size (states of the design model).
    what : str
        Key name, for messages.
    sizes : tuple of int, optional
        Further sizes accepted (the plant's states without the delay states).

    Returns
    -------
    numpy.ndarray
        The matrix.
    """
    ok = tuple(dict.fromkeys((*(sizes or ()), n)))
    said = " or ".join(str(k) for k in ok)
    w = np.asarray(w, dtype=float)
    if w.ndim == 2:
        M = w
        if M.shape[0] != M.shape[1] or M.shape[0] not in ok:
            raise DesignError(f"{what} must be {said} square (the design model's states), got {M.shape[0]} x "
                              f"{M.shape[1] if M.ndim == 2 else 0}")
        if not np.allclose(M, M.T, rtol=1e-12, atol=0.0):
            raise DesignError(f"{what} must be symmetric")
    else:
        if w.size not in ok:
            raise DesignError(f"{what} needs {said} diagonal entries (the design model's states), got {w.size}")
        M = np.diag(w.ravel())
    ev = np.linalg.eigvalsh(M)
    if ev.min() < -1e-12 * max(ev.max(), 1e-300):
        raise DesignError(f"{what} must be positive semidefinite (smallest eigenvalue {ev.min():.3g})")
    return M


def _psd_joint(Q: np.ndarray, N: np.ndarray, R: float) -> None:
    """``[[Q, N], [N', R]]`` positive semidefinite (the cost must be bounded below)."""
    W = np.block([[Q, N], [N.T, np.array([[R]])]])
    ev = np.linalg.eigvalsh(0.5 * (W + W.T))
    if ev.min() < -1e-10 * max(ev.max(), 1e-300):
        raise DesignError(f"[Q, N; N', R] must be positive semidefinite (smallest eigenvalue {ev.min():.3g})")


@dataclass(frozen=True)
class LqrProblem:
    """The discrete LQR problem of a spec: ``min sum z'Qz + 2 z'N u + u'Ru`` for ``z+ = Phi z + Gamma u``.

    States ``z = [x_r, u[k-l], ..., u[k-1], z_I]`` (the integrator last, when configured).
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray
    integrator: bool


def lqr_problem(spec: LqrWeights, model: DesignModel, Ts: float) -> LqrProblem:
    """The discrete weights and model of an ``lqr``/``lqg`` LQR on its design model.

    Discrete weights (``dlqr``): ``Q``, ``N`` on the design states (given on the plant's states they
    carry no weight on the delay states), the integrator ``z[k+1] = z[k] + Ts (x_d - y_0)`` with weight
    ``integrator``. Continuous weights (``lqrd``): Van Loan's discretisation of ``int x'Qx + 2x'Nu + u'Ru
    dt`` on the continuous plant, with the integrator ``dz/dt = x_d - y_0`` augmented in continuous
    time as for ``lqg_i``; the delay enters the model, not the cost.

    Parameters
    ----------
    spec : LqrWeights
        The weights.
    model : DesignModel
        The design model.
    Ts : float
        Sample time in s.

    Returns
    -------
    LqrProblem
        The discrete problem.
    """
    nx, n, ell = model.n_x, model.n, model.n_delay
    R = float(spec.R)
    continuous = spec.weights == "continuous"
    Q = weight_matrix(spec.Q, nx if continuous else n, "Q", (nx,))
    N = np.zeros((Q.shape[0], 1)) if spec.N is None else np.array(spec.N, dtype=float).reshape(-1, 1)
    if N.shape[0] != Q.shape[0]:
        raise DesignError(f"N needs {Q.shape[0]} entries (one per state of Q), got {N.shape[0]}")
    _psd_joint(Q, N, R)
    integ = spec.integrator is not None
    qi = float(spec.integrator) if integ else 0.0
    if not continuous:
        Phi, Gam, Qd, Nd = model.Phi, model.Gamma, model.pad(Q), model.pad_rows(N)
        if not integ:
            return LqrProblem(Phi, Gam, Qd, np.array([[R]]), Nd, False)
        Phi = np.block([[Phi, np.zeros((n, 1))], [-Ts * model.C[:1], np.ones((1, 1))]])
        Gam = np.vstack([Gam, np.zeros((1, 1))])
        Qd = scipy.linalg.block_diag(Qd, [[qi]])
        return LqrProblem(Phi, Gam, Qd, np.array([[R]]), np.vstack([Nd, np.zeros((1, 1))]), True)
    if model.A_c is None:
        raise DesignError("weights: continuous needs a continuous plant model (this one is given in z)")
    A, B, C0 = model.A_c, model.B_c, model.C[:1, :nx]
    if integ:  # dz/dt = x_d - y_0 in continuous time (lqrd of the augmented plant, as lqg_i)
        A = np.block([[A, np.zeros((nx, 1))], [-C0, np.zeros((1, 1))]])
        B = np.vstack([B, np.zeros((1, 1))])
        Q = scipy.linalg.block_diag(Q, [[qi]])
        N = np.vstack([N, np.zeros((1, 1))])
    Phi_c, Gam_c, Qd, Rd, Nd = van_loan_cost(A, B, Q, np.array([[R]]), Ts, N)
    na = A.shape[0]
    if ell:  # the same continuous system with the input delay: states [x, (z), u history]
        Phi_c, Gam_c, _ = zoh_with_delay(A, B, Ts, model.delay_s)
    # order [x_r, u history, z_I]
    perm = list(range(nx)) + list(range(na, na + ell)) + list(range(nx, na))
    Phi = Phi_c[np.ix_(perm, perm)]
    Gam = Gam_c[perm]
    Qf = np.zeros((na + ell, na + ell))
    Qf[:na, :na] = Qd
    Nf = np.zeros((na + ell, 1))
    Nf[:na] = Nd
    return LqrProblem(Phi, Gam, Qf[np.ix_(perm, perm)], Rd, Nf[perm], integ)


def _reference_gain(model: DesignModel, K: np.ndarray) -> float:
    """``N`` for unit DC gain of ``x[k+1] = (Phi - Gamma K) x + Gamma N r``, ``y = C_0 x``."""
    n = model.n
    g = float(model.C[0] @ np.linalg.solve(np.eye(n) - model.Phi + model.Gamma @ K, model.Gamma)[:, 0])
    if abs(g) < 1e-300:
        raise DesignError("the closed loop has no DC gain: precompensator dc is undefined")
    return 1.0 / g


def _lqr(spec, model: DesignModel, Ts: float) -> dict:
    """The LQR gains (``u = -K x``) on the design states, the integrator's gain and the reference gain."""
    n = model.n
    prob = lqr_problem(spec, model, Ts)
    K, P, residual, rho = dlqr_cross(prob.Phi, prob.Gamma, prob.Q, prob.R, prob.N)
    out = {"K": K[:, :n], "K_I": float(-K[0, n]) if prob.integrator else None,
           "lqr_residual": residual, "lqr_rho": rho, "P": P, "problem": prob}
    if prob.integrator:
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
            "lqr_rho": g["lqr_rho"], "Phi": model.Phi, "Gamma": model.Gamma, "C": model.C,
            "delay_states": model.n_delay, "weights": spec.weights}
    if g["K_I"] is not None:
        info["K_I"] = g["K_I"]
    if model.hsv is not None:
        info.update({"hankel_singular_values": model.hsv, "reduction_error_bound": model.error_bound})
    return info


def design_lqr(spec: LqrWeights, plant: StateSpace, Ts: float) -> DiscreteController:
    """State feedback with every plant state measured.

    Parameters
    ----------
    spec : LqrWeights
        The weights.
    plant : StateSpace
        The plant (``ny`` measured outputs, ``n`` states).
    Ts : float
        Sample time in s.

    Returns
    -------
    DiscreteController
        Inputs ``[y_meas (ny), x (n)]``: the measured outputs (the integrator uses the position) and
        the plant's own states, in its order and units. States: the integrator ``z`` (with
        ``integrator``), then, with an input delay, the controller's memory of its last ``l`` applied
        outputs ``u[k-l] ... u[k-1]`` (the delay states of the design model; they store the saturated
        value, ``Bu``).
    """
    model = design_model(plant, Ts, spec.order)
    g = _lqr(spec, model, Ts)
    ny, n, nx, ell = plant.C.shape[0], plant.n, model.n_x, model.n_delay
    K = g["K"]
    Kx, Ku = K[:, :nx] @ model.T, K[:, nx:]  # on the plant's own states; on the delayed inputs
    nz = 0 if g["K_I"] is None else 1
    nc = nz + ell
    # u = Cc c + Dy [y; x] + Dr r with c = [z, u history]
    Cc = np.zeros((1, nc))
    Dy = np.hstack([np.zeros((1, ny)), -Kx])
    Dr = np.array([[g["N"]]])
    A, By, Br = np.zeros((nc, nc)), np.zeros((nc, ny + n)), np.zeros((nc, 1))
    Bu = np.zeros((nc, 1))
    if nz:
        Cc[0, 0] = g["K_I"]
        A[0, 0] = 1.0
        By[0, 0] = -Ts
        Br[0, 0] = Ts
    if ell:
        Cc[0, nz:] = -Ku[0]
        for j in range(ell - 1):  # u[k-l+j] <- u[k-l+j+1]
            A[nz + j, nz + j + 1] = 1.0
        last = nc - 1  # <- u[k]: the output equation (the applied value through Bu at a limit)
        A[last] += Cc[0]
        By[last] += Dy[0]
        Br[last] += Dr[0]
        Bu[last, 0] = 1.0
    info = _info(spec, model, g) | {"states_measured": True, "n_measured": ny, "K_x": Kx[0],
                                    "K_delay": Ku[0] if ell else None, "state_names": plant.states}
    return DiscreteController(A, By, Br, Cc, Dy, Dr, Bu, Ts, "lqr", info)


def process_noise(spec: KalmanWeights, weights: str, model: DesignModel) -> tuple[np.ndarray, np.ndarray | None]:
    """The discrete process-noise covariance of an ``lqg`` filter on its design model, and the cross covariance.

    ``W`` per column of ``G`` (default the identity on the plant's states, as ``dlqe``); discrete:
    ``Wd = G W G'`` (the delay states carry none), ``S = G N_wv``; continuous (``kalmd``):
    ``Wd = int_0^Ts e^{At} G W G' e^{A't} dt`` on the continuous plant.

    Parameters
    ----------
    spec : KalmanWeights
        The filter's weights.
    weights : {"discrete", "continuous"}
        How they are read.
    model : DesignModel
        The design model.

    Returns
    -------
    Wd : numpy.ndarray
        ``(n, n)``.
    S : numpy.ndarray or None
        ``E[w v']`` mapped to the states, ``(n, ny)``, or ``None``.
    """
    nx, n, ny = model.n_x, model.n, model.C.shape[0]
    if spec.G is not None:
        G = np.array(spec.G, dtype=float)
        if G.ndim != 2 or G.shape[0] not in (nx, n):
            raise DesignError(f"G must have {nx} rows (one per plant state), got {G.shape[0]}")
    else:
        G = np.eye(nx)
    W = weight_matrix(spec.W, G.shape[1], "W") if spec.G is not None else weight_matrix(
        spec.W, nx if weights == "continuous" else n, "W", (nx,))
    if spec.G is None and W.shape[0] == n:
        G = np.eye(n)
    S = None
    if spec.noise_cross is not None:
        if weights == "continuous":
            raise DesignError("noise_cross needs weights: discrete (kalmd has no cross covariance)")
        Nwv = np.array(spec.noise_cross, dtype=float)
        if Nwv.shape != (G.shape[1], ny):
            raise DesignError(f"noise_cross must be {G.shape[1]} x {ny} (noise inputs x measured outputs), "
                              f"got {Nwv.shape[0]} x {Nwv.shape[1] if Nwv.ndim == 2 else 0}")
        S = model.pad_rows(G @ Nwv)
    if weights == "continuous":
        if model.A_c is None:
            raise DesignError("weights: continuous needs a continuous plant model (this one is given in z)")
        if G.shape[0] != nx:
            raise DesignError(f"with weights: continuous, G acts on the {nx} plant states")
        return model.pad(process_noise_integral(model.A_c, G @ W @ G.T, model.Ts)), S
    return model.pad(G @ W @ G.T), S


def design_lqg(spec: LqrWeights, kalman: KalmanWeights, plant: StateSpace, Ts: float) -> DiscreteController:
    """LQR on the Kalman filter's estimate of the design model's states.

    Parameters
    ----------
    spec : LqrWeights
        The LQR.
    kalman : KalmanWeights
        The filter.
    plant : StateSpace
        The plant (its measured outputs feed the filter).
    Ts : float
        Sample time in s.

    Returns
    -------
    DiscreteController
        States ``[z_I (with integrator), x_hat]`` (``x_hat`` of the design model: with an input delay
        the estimated delayed inputs too); inputs the measured outputs.
    """
    model = design_model(plant, Ts, spec.order)
    g = _lqr(spec, model, Ts)
    n, ny = model.n, model.C.shape[0]
    Wd, S = process_noise(kalman, spec.weights, model)
    V = np.atleast_1d(np.asarray(kalman.V, dtype=float))
    if V.size != ny:
        raise DesignError(f"V needs {ny} entries (one per measured output), got {V.size}")
    Vd = np.diag(V) / (Ts if spec.weights == "continuous" else 1.0)
    kf = kalman_discrete(model.Phi, model.C, Wd, Vd, S)
    est = estimator_matrices(model.Phi, model.Gamma, model.C, kf, kalman.estimator)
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
                                    "estimator": kalman.estimator}
    return DiscreteController(*parts, Ts=Ts, kind="lqg", info=info)


__all__ = ["DesignModel", "KalmanWeights", "LqrProblem", "LqrWeights", "design_lqg", "design_lqr", "design_model",
           "lqr_problem", "process_noise", "weight_matrix"]
