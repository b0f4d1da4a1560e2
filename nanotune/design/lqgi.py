"""LQG+I: LQR with integrator and Kalman filter (Pechgraber et al., Sec. III-A, eq. 10-16).

The paper gives its weights "in the continuous domain" (Table II); what reproduces its
figures: the LQR is designed on the *continuous* plant
augmented with ``dz_I/dt = x_d - x`` (printed ``[[A, 0], [-C1, 0]]``),
discretised with ``lqrd``; the Kalman filter with ``kalmd``. The implemented
integrator is ``z_I[k+1] = z_I[k] + Ts (x_d[k] - x_meas[k])`` and the law is
eq. (16), ``u = K_z (x_hat - X x_d) + K_I z_I + U x_d`` with ``K = -K_lqr``.
"""

from __future__ import annotations

import numpy as np

from nanotune.design.controller import DiscreteController, estimator_matrices, with_estimator
from nanotune.design.riccati import (
    KalmanDesign,
    LqrDesign,
    dare_gain_vjp,
    dlqr_cross,
    kalman_discrete,
    process_noise_integral,
    van_loan_cost,
)
from nanotune.errors import DesignError
from nanotune.plant.statespace import StateSpace, delay_samples, steady_state, zoh_matrices, zoh_with_delay


class LqgIDesigner:
    """LQG+I designs for one plant and sample time, with everything weight-independent precomputed.

    The discrete weights of ``lqrd`` and ``kalmd`` are linear in the
    continuous weights, so for diagonal weights they are sums of
    precomputed basis matrices: ``Qd = sum_i q_i W_i``. One design then costs
    two small Riccati solves instead of matrix exponentials.

    Parameters
    ----------
    plant : StateSpace
        Continuous plant, input ``u`` (V), outputs ``[x (m), i (A)]``.
    Ts : float
        Sample time in s.
    """

    def __init__(self, plant: StateSpace, Ts: float) -> None:
        n = plant.n
        self.plant, self.Ts, self.n = plant, Ts, n
        A, b, C = plant.A, plant.B, plant.C
        Aa = np.zeros((n + 1, n + 1))
        Aa[:n, :n] = A
        Aa[n, :n] = -C[0]
        Ba = np.vstack([b, np.zeros((1, 1))])
        na = n + 1
        basis = []
        for i in range(na + 1):
            W = np.zeros((na + 1, na + 1))
            W[i, i] = 1.0
            _, _, Qd, Rd, Nd = van_loan_cost(Aa, Ba, W[:na, :na], W[na:, na:], Ts)
            basis.append(np.block([[Qd, Nd], [Nd.T, Rd]]))
        kf_basis = [process_noise_integral(A, np.diag(np.eye(n)[i]), Ts) for i in range(n)]
        self.X, self.U = steady_state(A, b, C[0])
        # an input delay: the delayed inputs u[k-l] ... u[k-1] are states of both design models
        # (after the plant's, before the integrator); the continuous weights carry none on them
        ell = delay_samples(plant.delay_s, Ts)[0] if plant.delay_s > 0 else 0
        self.ell, self.nd = ell, n + ell
        if ell:
            Pw, Gw, _ = zoh_with_delay(Aa, Ba, Ts, plant.delay_s)  # states [x, z_I, u history]
            self.Phi, self.Gam, _ = zoh_with_delay(A, b, Ts, plant.delay_s)
            self.X = np.concatenate([self.X, np.full(ell, self.U)])
        else:
            Pw, Gw = zoh_matrices(Aa, Ba, Ts)
            self.Phi, self.Gam = zoh_matrices(A, b, Ts)
        nd = self.nd
        perm = [*range(n), *range(n + 1, n + 1 + ell), n]  # -> [x, u history, z_I]
        self.Phi_a, self.Gam_a = Pw[np.ix_(perm, perm)], Gw[perm]
        where = [*range(n), nd, nd + 1]  # x, z_I and u of a basis block in the padded layout
        big = np.zeros((na + 1, nd + 2, nd + 2))
        for i, Bi in enumerate(basis):
            big[i][np.ix_(where, where)] = Bi
        self._lqr_basis = big  # (na+1, nd+2, nd+2): state weights then R
        kb = np.zeros((n, nd, nd))
        kb[:, :n, :n] = np.array(kf_basis)
        self._kf_basis = kb
        self.C = np.hstack([C, np.zeros((C.shape[0], ell))])
        self._last_lqr: tuple = (None, None)
        self._last_kf: tuple = (None, None)

    def lqr(self, q: np.ndarray, R: float):
        """Discrete LQR+I design for continuous weights ``diag(q)``, ``R`` (``lqrd`` semantics).

        Parameters
        ----------
        q : numpy.ndarray
            ``n + 1`` diagonal state weights (the last on the integrator).
        R : float
            Input weight (1/V^2).

        Returns
        -------
        LqrDesign
            The checked design.
        """
        na = self.nd + 1
        W = np.tensordot(np.append(q, R), self._lqr_basis, axes=1)
        W = 0.5 * (W + W.T)
        Qd, Nd, Rd = W[:na, :na], W[:na, na:], W[na:, na:]
        K, P, residual, rho = dlqr_cross(self.Phi_a, self.Gam_a, Qd, Rd, Nd)
        return LqrDesign(K, P, self.Phi_a, self.Gam_a, Qd, Rd, Nd, residual, rho)

    def kalman(self, qn: np.ndarray, rn: np.ndarray) -> KalmanDesign:
        """Kalman filter for continuous ``diag(qn)``, ``diag(rn)`` (``kalmd`` semantics).

        Parameters
        ----------
        qn : numpy.ndarray
            Process-noise intensities, one per state.
        rn : numpy.ndarray
            Measurement-noise intensities of ``[x, i]``.

        Returns
        -------
        KalmanDesign
            The checked filter.
        """
        qn, rn = np.asarray(qn, dtype=float), np.asarray(rn, dtype=float)
        if qn.shape != (self.n,) or rn.shape != (self.C.shape[0],):
            raise DesignError(f"Kalman weights need qn of length {self.n} and rn of length {self.C.shape[0]}")
        Qd = np.tensordot(qn, self._kf_basis, axes=1)
        return kalman_discrete(self.Phi, self.C, 0.5 * (Qd + Qd.T), np.diag(rn) / self.Ts)

    def design(self, q, R, qn, rn, estimator: str = "predictor") -> DiscreteController:
        """The LQG+I controller (see :func:`design_lqg_i`)."""
        n, Ts = self.n, self.Ts
        q = np.asarray(q, dtype=float)
        qn = np.asarray(qn, dtype=float)
        rn = np.asarray(rn, dtype=float)
        if q.shape != (n + 1,):
            raise DesignError(f"lqg_i needs q of length {n + 1} (got {q.size})")
        if qn.shape != (n,) or rn.shape != (self.C.shape[0],):
            raise DesignError(f"Kalman weights need qn of length {n} and rn of length {self.C.shape[0]}")
        if not (np.isfinite(R) and R > 0):
            raise DesignError(f"lqg_i needs R > 0 (got {R})")
        # a finite-difference step changes either the LQR or the Kalman weights: reuse the other design
        key_l = (q.tobytes(), float(R))
        if self._last_lqr[0] != key_l:
            self._last_lqr = (key_l, self.lqr(q, float(R)))
        lq = self._last_lqr[1]
        K = -lq.K
        nd = self.nd
        K_z, K_I = K[:, :nd], float(K[0, nd])
        key_k = (qn.tobytes(), rn.tobytes())
        if self._last_kf[0] != key_k:
            self._last_kf = (key_k, self.kalman(qn, rn))
        kf = self._last_kf[1]
        est = estimator_matrices(self.Phi, self.Gam, self.C, kf, estimator)
        ny = self.C.shape[0]
        e1 = np.zeros((1, ny))
        e1[0, 0] = 1.0
        parts = with_estimator(
            A=np.ones((1, 1)), By=-Ts * e1, Bh=np.zeros((1, nd)), Br=np.array([[Ts]]),
            C=np.array([[K_I]]), Dy=np.zeros((1, ny)), Dh=K_z,
            Dr=np.array([[self.U - float((K_z @ self.X)[0])]]), est=est)
        info = {
            "Phi": self.Phi, "Gamma": self.Gam, "C": self.C, "K_z": K_z[0], "K_I": K_I, "L": kf.L, "M": kf.M,
            "X": self.X, "U": self.U, "estimator": estimator,
            "lqr_residual": lq.residual, "lqr_rho": lq.rho, "kf_residual": kf.residual, "kf_rho": kf.rho,
            "designs": (lq, kf), "delay_states": self.ell,
        }
        return DiscreteController(*parts, Ts=Ts, kind="lqg_i", info=info)


def lqg_i_weight_gradient(designer: LqgIDesigner, ctrl: DiscreteController, G_A: np.ndarray, G_B: np.ndarray,
                          G_C: np.ndarray, G_D: np.ndarray) -> dict:
    """Gradient of a figure in the continuous LQG+I weights, from its gradient in the controller matrices.

    Reverse mode through the assembly of eq. (15)-(16) (predictor or current form, states
    ``[z_I, x_hat]``) to ``K_z``, ``K_I`` and the Kalman gain, then through both Riccati
    equations by implicit differentiation (:func:`~nanotune.design.riccati.dare_gain_vjp`: one
    adjoint Stein equation each), then through the precomputed ``lqrd``/``kalmd`` bases (the
    discrete weights are linear in the continuous ones).

    Parameters
    ----------
    designer : LqgIDesigner
        The designer that made ``ctrl``.
    ctrl : DiscreteController
        The ``lqg_i`` controller.
    G_A, G_B, G_C, G_D : numpy.ndarray
        Gradients of the figure in ``A``, ``[B_y, B_r]``, ``C`` and ``[D_y, D_r]``
        (:func:`~nanotune.design.controller.freqresp_vjp`).

    Returns
    -------
    dict
        ``{"q", "R", "qn", "rn"}``: derivative of the figure per unit of each weight.
    """
    d, info = designer, ctrl.info
    lq, kf = info["designs"]
    n, ny, Ts = d.nd, d.C.shape[0], d.Ts  # the estimator's states (with an input delay, its delayed inputs too)
    Phi, Gam, Cm = d.Phi, d.Gam, d.C
    g = Gam[:, 0]
    Kz = info["K_z"][None, :]
    GA10, GA11 = G_A[1:, 0], G_A[1:, 1:]
    GBy1, GBr1 = G_B[1:, :ny], G_B[1:, ny]
    GC1, G_Dy = G_C[:, 1:], G_D[:, :ny]
    G_KI = float(g @ GA10 + G_C[0, 0])
    G_Dr = float(G_D[0, ny] + g @ GBr1)  # D_r = U - K_z X, and B_r = [Ts; Gamma D_r]
    G_Kz = -G_Dr * np.asarray(d.X, dtype=float).reshape(1, n)
    if info["estimator"] == "current":
        M = kf.M
        IMC = np.eye(n) - M @ Cm
        PG = Phi + Gam @ Kz
        # A_11 = (Phi + Gamma K_z)(I - M C), B_y1 = (Phi + Gamma K_z) M, C_1 = K_z (I - M C), D_y = K_z M
        G_Kz += g[None, :] @ GA11 @ IMC.T + g[None, :] @ GBy1 @ M.T + GC1 @ IMC.T + G_Dy @ M.T
        G_M = -PG.T @ GA11 @ Cm.T + PG.T @ GBy1 - Kz.T @ GC1 @ Cm.T + Kz.T @ G_Dy
        G_L = np.linalg.solve(Phi.T, G_M)  # M = Phi^-1 L (Phi is regular without delay states)
    else:
        # A_11 = Phi - L C + Gamma K_z, B_y1 = L, C_1 = K_z
        G_Kz += g[None, :] @ GA11 + GC1
        G_L = GBy1 - GA11 @ Cm.T
    # LQR: K_lqr = -[K_z, K_I]
    G_K = -np.hstack([G_Kz, [[G_KI]]])
    G_Q, G_R, G_N = dare_gain_vjp(lq.Phi, lq.Gamma, lq.Rd, lq.P, lq.K, G_K)
    na = n + 1
    GW = np.zeros((na + 1, na + 1))
    GW[:na, :na], GW[:na, na:], GW[na:, na:] = G_Q, G_N, G_R
    g_lqr = np.tensordot(d._lqr_basis, GW, axes=([1, 2], [0, 1]))
    # Kalman: the DARE of (Phi', C'), gain L'
    G_Qd, G_Rd, _ = dare_gain_vjp(Phi.T, Cm.T, kf.Rd, kf.P, kf.L.T, G_L.T)
    g_qn = np.tensordot(d._kf_basis, G_Qd, axes=([1, 2], [0, 1]))
    nq = d.n + 1  # the weights: one per plant state and the integrator
    return {"q": g_lqr[:nq], "R": float(g_lqr[nq]), "qn": g_qn, "rn": np.diag(G_Rd) / Ts}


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
    return LqgIDesigner(plant, Ts).design(q, R, qn, rn, estimator)
