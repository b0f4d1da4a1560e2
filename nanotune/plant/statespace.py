"""Continuous or discrete state-space systems and their batched frequency response.

The frequency response is evaluated for the whole frequency grid at once:
``H(s) = C (sI - A)^{-1} B + D`` as one batched linear solve over a
``(n_freq, n, n)`` stack, never a Python loop over frequency points.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from nanotune.errors import ModelError


@dataclass(frozen=True)
class StateSpace:
    """A linear time-invariant system ``x' = A x + B u``, ``y = C x + D u``.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        System matrices (SI units of the states, inputs and outputs).
    Ts : float or None
        Sample time in s for a discrete system; ``None`` for continuous time.
    states, inputs, outputs : tuple of str
        Names (with units) of the states, inputs and outputs.
    delay_s : float
        Input delay in s (``u`` acts at ``t + delay_s``); it is not in the matrices. The sampled loop
        and every model-based design add it (:func:`zoh_with_delay`, :func:`delay_states`).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ts: float | None = None
    states: tuple[str, ...] = field(default=())
    inputs: tuple[str, ...] = field(default=())
    outputs: tuple[str, ...] = field(default=())
    delay_s: float = 0.0

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def zoh(self, Ts: float) -> StateSpace:
        """Discretise a continuous system under a zero-order hold.

        Parameters
        ----------
        Ts : float
            Sample time in s.

        Returns
        -------
        StateSpace
            The exact ZOH equivalent, with ``Ts`` set.
        """
        if self.Ts is not None:
            raise ModelError("system is already discrete")
        Phi, Gam = zoh_matrices(self.A, self.B, Ts)
        return StateSpace(Phi, Gam, self.C, self.D, Ts, self.states, self.inputs, self.outputs, self.delay_s)


def zoh_matrices(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Return ``Phi = e^{A Ts}`` and ``Gamma = int_0^Ts e^{A t} dt B``.

    Parameters
    ----------
    A, B : numpy.ndarray
        Continuous-time system and input matrices.
    Ts : float
        Sample time in s.

    Returns
    -------
    Phi, Gamma : numpy.ndarray
        Zero-order-hold discretisation.
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm_balanced(M * Ts)
    return E[:n, :n], E[:n, n:]


def balance(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The balanced matrix ``Ab = D^-1 A D`` and the power-of-two diagonal ``d`` of ``D`` (LAPACK ``gebal``).

    A similarity by powers of two, exact (no rounding), that brings rows and columns to comparable norms:
    state units span many decades. The last 32 matrices' balancings are kept: an optimisation designs
    from the same plant matrices at every evaluation (scipy's call 17 us, the kept result 1 us).

    Parameters
    ----------
    A : numpy.ndarray
        Square matrix.

    Returns
    -------
    Ab : numpy.ndarray
        The balanced matrix (a new array).
    d : numpy.ndarray
        The diagonal of ``D`` (``A = D Ab D^-1``; a new array).
    """
    A = np.asarray(A)
    Ab, d = _balancing(A.shape, A.dtype.str, A.tobytes())
    return Ab.copy(order="K"), d.copy()  # LAPACK's column-major result, as scipy returns it: the same roundings after


@functools.lru_cache(maxsize=32)
def _balancing(shape: tuple, dtype: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    A = np.frombuffer(data, dtype=dtype).reshape(shape)
    Ab, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return Ab, d


def expm_balanced(M: np.ndarray) -> np.ndarray:
    """``e^M`` computed on the balanced matrix: ``M = D Mb D^-1`` (power-of-two diagonal, exact), ``e^M = D e^Mb D^-1``.

    A model in the user's units (states from nm to kV) has entries over many decades; the
    exponential of the balanced matrix keeps the small entries' relative accuracy.

    Parameters
    ----------
    M : numpy.ndarray
        Square matrix.

    Returns
    -------
    numpy.ndarray
        The matrix exponential.
    """
    if M.shape[0] == 0:
        return np.zeros_like(M)
    Mb, d = balance(M)
    return scipy.linalg.expm(Mb) * d[:, None] / d[None, :]


def tf_normalize(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A SISO transfer function with a monic denominator and the numerator's leading zeros removed.

    The semantics of ``scipy.signal.normalize`` (leading numerator coefficients within 1e-14 of zero
    are dropped), without importing :mod:`scipy.signal` (2 s of the first command's start).

    Parameters
    ----------
    num, den : numpy.ndarray
        Polynomial coefficients, highest power first.

    Returns
    -------
    num, den : numpy.ndarray
        Normalised coefficients (``den[0] == 1``).
    """
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise ValueError("denominator polynomial is zero")
    num, den = num / den[0], den / den[0]
    lead = 0
    while lead < num.size - 1 and abs(num[lead]) <= 1e-14:
        lead += 1
    return num[lead:], den


def tf_to_ss(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controllable canonical realisation of a proper SISO transfer function (``scipy.signal.tf2ss``).

    Parameters
    ----------
    num, den : numpy.ndarray
        Polynomial coefficients, highest power first (``len(num) <= len(den)``).

    Returns
    -------
    A, B, C, D : numpy.ndarray
        ``A`` has ``-den[1:]`` as its first row, ``B = e_1``.
    """
    num, den = tf_normalize(num, den)
    K = den.size
    if num.size > K:
        raise ValueError("improper transfer function: the numerator is longer than the denominator")
    num = np.concatenate([np.zeros(K - num.size), num])
    if K == 1:
        return np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), num.reshape(1, 1)
    A = np.vstack([-den[None, 1:], np.eye(K - 2, K - 1)])
    B = np.eye(K - 1, 1)
    C = (num[1:] - num[0] * den[1:])[None, :]
    return A, B, C, np.array([[num[0]]])


def ss_zpk(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros, poles and gain of a SISO state-space model (``scipy.signal.ss2zpk``'s algorithm).

    ``num = poly(A - B C) + (D - 1) poly(A)``, then the roots of the normalised polynomials, as
    scipy does (so the same zeros to rounding), without importing :mod:`scipy.signal`.

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        Shapes ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``: the first input and the first output.

    Returns
    -------
    z, p : numpy.ndarray
        Zeros and poles (complex; zeros of a numerator that vanishes are empty).
    k : float
        Gain (the leading numerator coefficient over the leading denominator coefficient).

    Examples
    --------
    >>> z, p, k = ss_zpk(np.array([[-2.0]]), np.array([[1.0]]), np.array([[3.0]]), np.array([[0.0]]))  # 3/(s + 2)
    >>> z.size, p.tolist(), k
    (0, [(-2+0j)], 3.0)
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    d = float(np.asarray(D, dtype=float).reshape(-1)[0]) if np.size(D) else 0.0
    if A.size == 0:  # a static gain
        return np.zeros(0, dtype=complex), np.zeros(0, dtype=complex), d
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)[:, :1]  # the first input, as scipy's input=0
    C = np.asarray(C, dtype=float).reshape(-1, n)[:1]
    den = np.poly(A)
    num = np.poly(A - B @ C) + (d - 1.0) * den
    num, den = tf_normalize(num, den)
    k = float(num[0])
    z = np.roots(num / num[0]) if k != 0 else np.zeros(0, dtype=complex)
    return z.astype(complex), np.roots(den).astype(complex), k


def bilinear(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
             T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tustin (bilinear) discretisation ``s = (2/T)(z - 1)/(z + 1)`` of a state-space model.

    The formulas of ``scipy.signal.cont2discrete(..., method="bilinear")``: with
    ``M = I - A T/2``, ``Ad = M^-1 (I + A T/2)``, ``Bd = M^-1 B T``, ``Cd = C M^-1``,
    ``Dd = D + C Bd / 2``.

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        Continuous model.
    T : float
        Sample time in s (a prewarped one for a match at one frequency).

    Returns
    -------
    Ad, Bd, Cd, Dd : numpy.ndarray
        Discrete model.
    """
    eye = np.eye(A.shape[0])
    M = eye - 0.5 * T * A
    Ad = np.linalg.solve(M, eye + 0.5 * T * A)
    Bd = np.linalg.solve(M, T * B)
    Cd = np.linalg.solve(M.T, C.T).T
    return Ad, Bd, Cd, D + 0.5 * (C @ Bd)


def zoh_with_delay(A: np.ndarray, B: np.ndarray, Ts: float, delay: float) -> tuple[np.ndarray, np.ndarray, int]:
    """ZOH discretisation of ``x' = A x + B u(t - delay)``, augmented with the delayed inputs.

    With ``delay = l Ts - m Ts`` (``l >= 1`` integer, ``0 <= m < 1``),
    ``x[k+1] = Phi x[k] + G1 u[k-l] + G2 u[k-l+1]``; the past inputs become
    states (Franklin, Powell and Workman, Sec. 4.3.4).

    Parameters
    ----------
    A, B : numpy.ndarray
        Continuous system (one input).
    Ts : float
        Sample time in s.
    delay : float
        Input delay in s (> 0).

    Returns
    -------
    Phi, Gamma : numpy.ndarray
        Augmented discrete system, states ``[x, u[k-l], ..., u[k-1]]``.
    l : int
        Number of delay states (0 for a delay that vanishes to rounding).
    """
    n = A.shape[0]
    ell, m = delay_samples(delay, Ts)
    if ell == 0:  # a delay that vanishes to rounding (a fit's delay at its bound 0): no delay state
        Phi, Gam = zoh_matrices(A, B, Ts)
        return Phi, Gam, 0
    Phi, _ = zoh_matrices(A, B, Ts)
    _, G2 = zoh_matrices(A, B, m * Ts) if m > 0 else (None, np.zeros_like(B))
    Pm, Gm = zoh_matrices(A, B, (1 - m) * Ts)
    G1 = (zoh_matrices(A, np.zeros_like(B), m * Ts)[0] if m > 0 else np.eye(n)) @ Gm
    N = n + ell
    Pa = np.zeros((N, N))
    Ga = np.zeros((N, 1))
    Pa[:n, :n] = Phi
    Pa[:n, n:n + 1] = G1  # u[k-l]
    if ell >= 2:
        Pa[:n, n + 1:n + 2] += G2
        for j in range(ell - 1):
            Pa[n + j, n + j + 1] = 1.0
        Ga[N - 1, 0] = 1.0
    else:
        Ga[:n] = G2
        Ga[n, 0] = 1.0
    return Pa, Ga, ell


def delay_states(P: StateSpace, ell: int) -> StateSpace:
    """A discrete system with ``ell`` samples of input delay as extra states ``[x, u[k-l], ..., u[k-1]]``.

    Parameters
    ----------
    P : StateSpace
        Discrete system (one input).
    ell : int
        Delay in samples (>= 1).

    Returns
    -------
    StateSpace
        The augmented system (no feedthrough).
    """
    n = P.n
    N = n + ell
    A = np.zeros((N, N))
    A[:n, :n] = P.A
    A[:n, n:n + 1] = P.B
    for j in range(ell - 1):
        A[n + j, n + j + 1] = 1.0
    B = np.zeros((N, 1))
    B[N - 1, 0] = 1.0
    C = np.hstack([P.C, np.zeros((P.C.shape[0], ell))])
    return StateSpace(A, B, C, np.zeros_like(P.D), P.Ts)


def delay_samples(delay_s: float, Ts: float) -> tuple[int, float]:
    """An input delay in samples: ``(l, m)`` with ``delay = (l - m) Ts``, ``l >= 1`` whole, ``0 <= m < 1``.

    Parameters
    ----------
    delay_s : float
        Delay in s (> 0).
    Ts : float
        Sample time in s.

    Returns
    -------
    tuple
        ``l`` (the delay states of the sampled model) and the fraction ``m``; ``(0, 0.0)`` for a delay
        below ``1e-12 Ts`` (none, to rounding).
    """
    ell = max(int(np.ceil(delay_s / Ts - 1e-12)), 0)
    return ell, (ell - delay_s / Ts) if ell else 0.0


def freqresp(sys: StateSpace, f_hz: np.ndarray) -> np.ndarray:
    """Frequency response of ``sys`` on a frequency grid.

    Parameters
    ----------
    sys : StateSpace
        Continuous system (evaluated at ``s = j 2 pi f``) or discrete system
        (evaluated at ``z = exp(j 2 pi f Ts)``).
    f_hz : numpy.ndarray
        Frequencies in Hz, shape ``(nf,)``.

    Returns
    -------
    numpy.ndarray
        Complex response, shape ``(nf, n_outputs, n_inputs)``.
    """
    f_hz = np.asarray(f_hz, dtype=float)
    w = 2 * np.pi * f_hz
    lam = np.exp(1j * w * sys.Ts) if sys.Ts is not None else 1j * w
    return freqresp_matrices(sys.A, sys.B, sys.C, sys.D, lam)


def freqresp_matrices(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                      lam: np.ndarray) -> np.ndarray:
    """Evaluate ``C (lam I - A)^{-1} B + D`` for every complex ``lam``.

    The system is balanced by a diagonal similarity before the batched solve.

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        System matrices.
    lam : numpy.ndarray
        Complex evaluation points (``s`` or ``z``), shape ``(nf,)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(nf, n_outputs, n_inputs)``.
    """
    lam = np.atleast_1d(lam)
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (lam.size, *D.shape)).copy()
    # balance first (a diagonal similarity by powers of two): state units span many decades
    A, sc = balance(A)
    B = B / sc[:, None]
    C = C * sc[None, :]
    M = lam[:, None, None] * np.eye(n) - A[None, :, :]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (lam.size, *B.shape)))
    return np.einsum("ij,fjk->fik", C, X) + D[None, :, :]


def steady_state(A: np.ndarray, B: np.ndarray, C1: np.ndarray) -> tuple[np.ndarray, float]:
    """Steady state ``X``, ``U`` with ``A X + B U = 0`` and ``C1 X = 1`` (paper eq. 10).

    Parameters
    ----------
    A : numpy.ndarray
        Continuous system matrix, shape ``(n, n)``.
    B : numpy.ndarray
        Input matrix, shape ``(n, 1)``.
    C1 : numpy.ndarray
        Output row of the controlled position, shape ``(n,)``.

    Returns
    -------
    X : numpy.ndarray
        State per metre of set-point, shape ``(n,)``.
    U : float
        Input per metre of set-point (V/m for the VCA stage).
    """
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = B[:, 0]
    M[n, :n] = C1
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    try:
        sol = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError as exc:
        raise ModelError("the plant has no unique steady state for a constant set-point") from exc
    return sol[:n], float(sol[n])


@dataclass(frozen=True)
class Modal:
    """The eigendecomposition of a balanced state matrix, shared by a response and its derivative.

    ``A = D V diag(ev) V^-1 D^-1`` with the diagonal balancing ``D = diag(scale)``.

    Attributes
    ----------
    ev : numpy.ndarray
        Eigenvalues (in the units of ``A``).
    V, Vinv : numpy.ndarray
        Eigenvectors of the balanced matrix and their inverse.
    scale : numpy.ndarray
        The balancing (exact powers of two).
    """

    ev: np.ndarray
    V: np.ndarray
    Vinv: np.ndarray
    scale: np.ndarray


#: eigenvector condition (1-norm product) above which a response is evaluated by linear solves instead
MODAL_COND_MAX = 1e8


def modal_form(A: np.ndarray, cond_max: float | None = None) -> Modal | None:
    """:class:`Modal` of ``A``, or ``None`` when it has no states or its eigenvectors are too badly conditioned.

    ``A`` is balanced by a diagonal similarity first (state units span many decades).

    Parameters
    ----------
    A : numpy.ndarray
        Square state matrix.
    cond_max : float, optional
        Largest eigenvector condition (1-norm product) accepted (default :data:`MODAL_COND_MAX`).

    Returns
    -------
    Modal or None
        The decomposition.
    """
    if A.shape[0] == 0:
        return None
    Ab, sc = balance(A)
    ev, V = np.linalg.eig(Ab)
    try:
        Vinv = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return None
    if transformation_condition(V, Vinv) > (MODAL_COND_MAX if cond_max is None else cond_max):
        return None
    return Modal(ev, V, Vinv, sc)


def transformation_condition(V: np.ndarray, Vinv: np.ndarray) -> float:
    """The condition of a similarity transformation as the product of the 1-norms of ``V`` and ``V^-1``.

    Parameters
    ----------
    V, Vinv : numpy.ndarray
        The transformation and its inverse.

    Returns
    -------
    float
        ``||V||_1 ||V^-1||_1`` (1), ``inf`` where it is not finite.
    """
    c = np.abs(V).sum(axis=0).max() * np.abs(Vinv).sum(axis=0).max()
    return float(c) if np.isfinite(c) else np.inf
