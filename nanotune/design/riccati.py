"""Discretised LQR and Kalman designs with MATLAB ``lqrd`` / ``kalmd`` semantics.

Pechgraber et al. give the weights of Table II "in the continuous domain"; what reproduces the paper:

- ``lqrd``: the continuous cost ``int x'Qx + u'Ru dt`` is discretised under
  zero-order hold with Van Loan's integral, giving ``Qd``, ``Rd`` and the
  cross term ``Nd``; the discrete Riccati equation is then solved with it.
- ``kalmd``: process noise enters every state (``G = I``),
  ``Qd = int_0^Ts e^{A t} Qn e^{A' t} dt``, ``Rd = Rn / Ts``.

Every solution is checked (residual, symmetry, closed-loop eigenvalues inside
the unit circle); a failed check raises :class:`~nanotune.errors.DesignError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from nanotune.errors import DesignError
from nanotune.plant.statespace import balance, expm_balanced, modal_form, zoh_matrices

_dgesv = scipy.linalg.lapack.get_lapack_funcs("gesv", (np.zeros(1),))

RESIDUAL_TOL = 1e-6


@dataclass(frozen=True)
class LqrDesign:
    """A discrete LQR design.

    Attributes
    ----------
    K : numpy.ndarray
        Gain of ``u = -K x`` (the LQR sign), shape ``(m, n)``.
    P : numpy.ndarray
        Riccati solution.
    Phi, Gamma : numpy.ndarray
        ZOH discretisation of the design model.
    Qd, Rd, Nd : numpy.ndarray
        Discrete weights from Van Loan's integral.
    residual : float
        Relative Riccati residual.
    rho : float
        Spectral radius of ``Phi - Gamma K``.
    """

    K: np.ndarray
    P: np.ndarray
    Phi: np.ndarray
    Gamma: np.ndarray
    Qd: np.ndarray
    Rd: np.ndarray
    Nd: np.ndarray
    residual: float
    rho: float


@dataclass(frozen=True)
class KalmanDesign:
    """A discrete Kalman filter design.

    Attributes
    ----------
    L : numpy.ndarray
        Predictor gain of eq. (15), ``x[k+1] = Phi x + Gamma u + L (y - C x)``.
    M : numpy.ndarray
        Innovation gain of the current estimator, ``x[k|k] = x[k|k-1] + M (y - C x[k|k-1])``.
    P : numpy.ndarray
        A-priori error covariance.
    Qd, Rd : numpy.ndarray
        Discrete process and measurement noise covariances.
    residual : float
        Relative Riccati residual.
    rho : float
        Spectral radius of ``Phi - L C``.
    """

    L: np.ndarray
    M: np.ndarray
    P: np.ndarray
    Qd: np.ndarray
    Rd: np.ndarray
    residual: float
    rho: float


def van_loan_cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                  Ts: float, N: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                  np.ndarray]:
    """Discretise a continuous quadratic cost under zero-order hold (``lqrd``).

    Parameters
    ----------
    A, B : numpy.ndarray
        Continuous model, shapes ``(n, n)``, ``(n, m)``.
    Q, R : numpy.ndarray
        Continuous state and input weights.
    Ts : float
        Sample time in s.
    N : numpy.ndarray, optional
        Continuous cross weight of ``2 x'Nu``, shape ``(n, m)``.

    Returns
    -------
    Phi, Gamma, Qd, Rd, Nd : numpy.ndarray
        ``Phi = e^{A Ts}``, ``Gamma``, and the blocks of
        ``int_0^Ts e^{Abar' t} [[Q, N], [N', R]] e^{Abar t} dt`` with
        ``Abar = [[A, B], [0, 0]]``.
    """
    n, m = B.shape
    nb = n + m
    Ab = np.zeros((nb, nb))
    Ab[:n, :n] = A
    Ab[:n, n:] = B
    Wc = scipy.linalg.block_diag(Q, R)
    if N is not None:
        Wc[:n, n:] = N
        Wc[n:, :n] = N.T
    M = np.zeros((2 * nb, 2 * nb))
    M[:nb, :nb] = -Ab.T
    M[:nb, nb:] = Wc
    M[nb:, nb:] = Ab
    E = expm_balanced(M * Ts)
    F = E[nb:, nb:]
    W = F.T @ E[:nb, nb:]
    W = 0.5 * (W + W.T)
    return F[:n, :n], F[:n, n:], W[:n, :n], W[n:, n:], W[:n, n:]


def process_noise_integral(A: np.ndarray, Qn: np.ndarray, Ts: float) -> np.ndarray:
    """``Qd = int_0^Ts e^{A t} Qn e^{A' t} dt`` by Van Loan's method (``kalmd``).

    Parameters
    ----------
    A : numpy.ndarray
        Continuous system matrix.
    Qn : numpy.ndarray
        Continuous process-noise intensity (state units squared per s).
    Ts : float
        Sample time in s.

    Returns
    -------
    numpy.ndarray
        Discrete process-noise covariance.
    """
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Qn
    M[n:, n:] = A.T
    E = expm_balanced(M * Ts)
    Qd = E[n:, n:].T @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)


def _rel_residual(res: np.ndarray, P: np.ndarray) -> float:
    with np.errstate(all="ignore"):
        scale = max(np.linalg.norm(P), np.finfo(float).tiny)
        r = float(np.linalg.norm(res) / scale)
    return r if np.isfinite(r) else float("inf")


def dare_sda(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray | None = None,
             tol: float = 1e-14, maxit: int = 80) -> np.ndarray | None:
    """Solve the discrete algebraic Riccati equation by the structure-preserving doubling algorithm.

    ``X = A'XA - (A'XB + N)(R + B'XB)^{-1}(B'XA + N') + Q``; quadratically
    convergent and free of the QZ decomposition, so much faster than
    :func:`scipy.linalg.solve_discrete_are` for small systems. The caller
    checks the residual and falls back to the Schur method if needed.

    Parameters
    ----------
    A, B : numpy.ndarray
        Discrete system, shapes ``(n, n)``, ``(n, m)``.
    Q, R : numpy.ndarray
        State and input weights.
    N : numpy.ndarray, optional
        Cross weight, shape ``(n, m)``.
    tol : float
        Relative convergence tolerance on the iterate.
    maxit : int
        Maximum doubling steps.

    Returns
    -------
    numpy.ndarray or None
        The stabilising solution, or ``None`` when the iteration did not converge.
    """
    n = A.shape[0]
    if N is not None:
        RinvNt = np.linalg.solve(R, N.T)
        A = A - B @ RinvNt
        Q = Q - N @ RinvNt
    G = B @ np.linalg.solve(R, B.T)
    H = Q
    Ak = A
    eye = np.eye(n)
    rhs = np.empty((n, 2 * n))
    tol2 = tol * tol
    for _ in range(maxit):
        W = eye + G @ H
        rhs[:, :n] = Ak
        rhs[:, n:] = G
        _, _, V, info = _dgesv(W, rhs)
        if info != 0:
            return None
        V1, V2 = V[:, :n], V[:, n:]
        D = Ak.T @ H @ V1
        H = H + D
        G = G + Ak @ V2 @ Ak.T
        Ak = Ak @ V1
        dd, hh = float(np.vdot(D, D)), float(np.vdot(H, H))
        if not (dd == dd and hh < np.inf):
            return None
        if dd <= tol2 * hh:
            return 0.5 * (H + H.T)
    return None


def solve_dare(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray | None = None,
               what: str = "Riccati") -> tuple[np.ndarray, np.ndarray, float]:
    """Stabilising DARE solution and its gain, checked: doubling first, the Schur method when that fails.

    The equation is solved in balanced coordinates: ``A = D Ab D^-1`` with the power-of-two diagonal
    ``D`` of :func:`scipy.linalg.matrix_balance` (exact, no rounding), ``Bb = D^-1 B``, ``Qb = D Q D``,
    ``Nb = D N``; then ``X = D^-1 Xb D^-1`` and ``K = Kb D^-1``. A model written in the user's units
    (states from nm to kV) is thus solved as accurately as a balanced one, and the weights and gains
    stay in the user's coordinates.

    Parameters
    ----------
    A, B, Q, R : numpy.ndarray
        As :func:`dare_sda`.
    N : numpy.ndarray, optional
        Cross weight.
    what : str
        Name for error messages.

    Returns
    -------
    X : numpy.ndarray
        The solution.
    K : numpy.ndarray
        ``(R + B'XB)^{-1}(B'XA + N')``.
    residual : float
        Relative residual ``||A'XA - X - (A'XB + N) K + Q|| / ||X||`` (in the balanced coordinates).

    Raises
    ------
    DesignError
        If no method gives a solution that passes the residual and symmetry checks.
    """
    Ab, d = balance(A)
    Bb, Qb = B / d[:, None], Q * d[:, None] * d[None, :]
    Nb = None if N is None else N * d[:, None]
    Xb, Kb, res = _solve_dare_balanced(Ab, Bb, Qb, R, Nb, what)
    return Xb / d[:, None] / d[None, :], Kb / d[None, :], res


def _solve_dare_balanced(A, B, Q, R, N, what: str) -> tuple[np.ndarray, np.ndarray, float]:
    with np.errstate(all="ignore"):
        X = dare_sda(A, B, Q, R, N)
        if X is not None:
            K, res = _dare_gain_residual(A, B, Q, R, N, X)
            if res <= RESIDUAL_TOL * 1e-2:
                return X, K, res
    try:
        X = scipy.linalg.solve_discrete_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"{what} equation not solvable: {exc}") from exc
    if not np.all(np.isfinite(X)):
        raise DesignError(f"{what} solution is not finite")
    asym = _rel_residual(X - X.T, X)
    K, res = _dare_gain_residual(A, B, Q, R, N, X)
    if res > RESIDUAL_TOL or asym > RESIDUAL_TOL:
        raise DesignError(f"{what} check failed (relative residual {res:.2e}, asymmetry {asym:.2e})")
    return X, K, res


def _dare_gain_residual(A, B, Q, R, N, X) -> tuple[np.ndarray, float]:
    BtX = B.T @ X
    S = BtX @ A if N is None else BtX @ A + N.T
    K = np.linalg.solve(R + BtX @ B, S)
    res = A.T @ X @ A - X - S.T @ K + Q
    return K, _rel_residual(res, X)


#: below this order a Stein equation is solved through its Kronecker form, above by Bartels-Stewart
STEIN_KRONECKER_MAX = 16
#: eigenvector condition (1-norm product) up to which a Stein equation is solved in the modal basis
STEIN_MODAL_COND_MAX = 1e6


def stein(A: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Solve the Stein (discrete Lyapunov) equation ``X = A X A' + E`` for a stable ``A``.

    Parameters
    ----------
    A : numpy.ndarray
        Square matrix with spectral radius below 1.
    E : numpy.ndarray
        Right-hand side, shape of ``A``.

    Returns
    -------
    numpy.ndarray
        ``X = sum_k A^k E A'^k``.
    """
    n = A.shape[0]
    # in balanced coordinates (A = D Ab D^-1, X = D Xb D): state units span many decades, and the
    # entries of a small scale would otherwise be lost to the rounding of the large ones.
    # Modal: Ab = V diag(lam) V^-1, Y_ij = (V^-1 Eb V^-T)_ij / (1 - lam_i lam_j), Xb = V Y V'.
    m = modal_form(A, STEIN_MODAL_COND_MAX)
    if m is not None:
        d = m.scale
        Y = (m.Vinv @ (E / d[:, None] / d[None, :]) @ m.Vinv.T) / (1.0 - m.ev[:, None] * m.ev[None, :])
        return (m.V @ Y @ m.V.T).real * d[:, None] * d[None, :]
    Ab, d = balance(A)
    Eb = E / d[:, None] / d[None, :]
    if n <= STEIN_KRONECKER_MAX:
        # vec(A X A') = (A kron A) vec(X) in row-major order
        Xb = np.linalg.solve(np.eye(n * n) - np.kron(Ab, Ab), Eb.reshape(-1)).reshape(n, n)
    else:
        Xb = scipy.linalg.solve_discrete_lyapunov(Ab, Eb, method="bilinear")
    return Xb * d[:, None] * d[None, :]


def dare_gain_vjp(A: np.ndarray, B: np.ndarray, R: np.ndarray, X: np.ndarray, K: np.ndarray,
                  G_K: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reverse-mode derivative of a DARE gain with respect to the weights (implicit differentiation).

    For ``X = A'XA - (A'XB + N) K + Q`` and ``K = S^-1 (B'XA + N')``, ``S = R + B'XB``, a weight
    change moves ``X`` by the Stein equation ``dX = A_cl' dX A_cl + M' dW M`` with
    ``A_cl = A - B K``, ``M = [I; -K]`` and ``dW = [[dQ, dN], [dN', dR]]``, and the gain by
    ``dK = S^-1 (B' dX A_cl + dN' - dR K)``. For a figure with gradient ``G_K`` in ``K``, one
    adjoint Stein equation ``Lam = A_cl Lam A_cl' + sym(B Y A_cl')`` with ``Y = S^-1 G_K``
    gives the gradient in every weight at once.

    Parameters
    ----------
    A, B, R : numpy.ndarray
        The DARE's system and input weight.
    X, K : numpy.ndarray
        Its stabilising solution and gain.
    G_K : numpy.ndarray
        Gradient of the figure in ``K``, shape of ``K``.

    Returns
    -------
    G_Q, G_R, G_N : numpy.ndarray
        Gradients in ``Q`` (symmetric), ``R`` and ``N`` (each entry of ``N`` counted once).
    """
    S = R + B.T @ X @ B
    Acl = A - B @ K
    Y = np.linalg.solve(S, G_K)
    E = B @ Y @ Acl.T
    Lam = stein(Acl, 0.5 * (E + E.T))
    Lam = 0.5 * (Lam + Lam.T)
    LK = Lam @ K.T
    return Lam, K @ LK - Y @ K.T, Y.T - 2.0 * LK


def dlqr_cross(Phi: np.ndarray, Gam: np.ndarray, Qd: np.ndarray, Rd: np.ndarray,
               Nd: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Solve the discrete LQR problem with cross term and check it.

    Parameters
    ----------
    Phi, Gam : numpy.ndarray
        Discrete model.
    Qd, Rd, Nd : numpy.ndarray
        Discrete weights (state, input, cross).

    Returns
    -------
    K, P : numpy.ndarray
        Gain of ``u = -K x`` and Riccati solution.
    residual, rho : float
        Relative residual and spectral radius of ``Phi - Gam K``.

    Raises
    ------
    DesignError
        If the Riccati equation has no stabilising solution or a check fails.
    """
    P, K, residual = solve_dare(Phi, Gam, Qd, Rd, Nd, "LQR Riccati")
    rho = float(np.max(np.abs(np.linalg.eigvals(Phi - Gam @ K))))
    if not rho < 1.0:
        raise DesignError(f"LQR closed loop not stable (spectral radius {rho:.6f})")
    return K, P, residual, rho


def lqrd(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, Ts: float) -> LqrDesign:
    """Discrete LQR for a continuous cost, as MATLAB ``lqrd``.

    Parameters
    ----------
    A, B : numpy.ndarray
        Continuous model.
    Q, R : numpy.ndarray
        Continuous weights.
    Ts : float
        Sample time in s.

    Returns
    -------
    LqrDesign
        The checked design.
    """
    Phi, Gam, Qd, Rd, Nd = van_loan_cost(A, B, Q, R, Ts)
    K, P, residual, rho = dlqr_cross(Phi, Gam, Qd, Rd, Nd)
    return LqrDesign(K, P, Phi, Gam, Qd, Rd, Nd, residual, rho)


def kalman_discrete(Phi: np.ndarray, C: np.ndarray, Qd: np.ndarray, Rd: np.ndarray,
                    S: np.ndarray | None = None) -> KalmanDesign:
    """Steady-state discrete Kalman filter for given discrete covariances (MATLAB ``dlqe``, ``kalman``).

    The predictor gain is ``L = (Phi P C' + S)(C P C' + Rd)^-1``, the innovation gain of the current
    estimate ``M = P C' (C P C' + Rd)^-1`` (MATLAB ``kalman``'s ``L`` and ``M``).

    Parameters
    ----------
    Phi : numpy.ndarray
        Discrete system matrix.
    C : numpy.ndarray
        Measurement matrix.
    Qd, Rd : numpy.ndarray
        Discrete process and measurement noise covariances (``Qd`` of the noise on the states).
    S : numpy.ndarray, optional
        Cross covariance ``E[w v']`` of the noise on the states and the measurement noise, ``(n, ny)``.

    Returns
    -------
    KalmanDesign
        The checked design.

    Raises
    ------
    DesignError
        If the Riccati equation has no stabilising solution or a check fails.
    """
    P, Lt, residual = solve_dare(Phi.T, C.T, Qd, Rd, S, "Kalman Riccati")
    L = Lt.T
    M = np.linalg.solve(C @ P @ C.T + Rd, C @ P).T
    rho = float(np.max(np.abs(np.linalg.eigvals(Phi - L @ C))))
    if not rho < 1.0:
        raise DesignError(f"Kalman estimator not stable (spectral radius {rho:.6f})")
    return KalmanDesign(L, M, P, Qd, Rd, residual, rho)


def kalmd(A: np.ndarray, C: np.ndarray, Qn: np.ndarray, Rn: np.ndarray, Ts: float) -> KalmanDesign:
    """Discrete Kalman filter for continuous noise intensities, as MATLAB ``kalmd``.

    Parameters
    ----------
    A : numpy.ndarray
        Continuous system matrix (process noise enters every state, ``G = I``).
    C : numpy.ndarray
        Measurement matrix.
    Qn : numpy.ndarray
        Continuous process-noise intensity, shape ``(n, n)``.
    Rn : numpy.ndarray
        Continuous measurement-noise intensity, shape ``(p, p)``; ``Rd = Rn/Ts``.
    Ts : float
        Sample time in s.

    Returns
    -------
    KalmanDesign
        The checked design.
    """
    Phi = expm_balanced(A * Ts)
    Qd = process_noise_integral(A, Qn, Ts)
    return kalman_discrete(Phi, C, Qd, Rn / Ts)


__all__ = ["KalmanDesign", "LqrDesign", "dare_gain_vjp", "dlqr_cross", "kalmd", "kalman_discrete", "lqrd",
           "process_noise_integral", "stein", "van_loan_cost", "zoh_matrices"]
