"""Balanced truncation of a stable linear model (square-root method).

With the controllability and observability Gramians ``Wc = Lc Lc'`` and
``Wo = Lo Lo'`` and the SVD ``Lo' Lc = U S V'``, the balancing transformation
``x_b = T x`` is ``T = S^{-1/2} U' Lo'`` (inverse ``Lc V S^{-1/2}``); both
Gramians become ``diag(S)``, the Hankel singular values. Keeping the first
``r`` balanced states gives a model whose error is bounded by
``2 sum(S[r:])`` in the H-infinity norm (Moore 1981; Glover 1984).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from nanotune.errors import DesignError
from nanotune.plant.statespace import balance


@dataclass(frozen=True)
class Reduction:
    """A reduced model and the projection between its states and the full ones.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        Reduced model, ``r`` states.
    T : numpy.ndarray
        ``x_r = T x``, shape ``(r, n)``.
    Ti : numpy.ndarray
        ``x ~ Ti x_r``, shape ``(n, r)`` (``T Ti = I``).
    hsv : numpy.ndarray
        Hankel singular values of the full model, largest first.
    error_bound : float
        ``2 sum(hsv[r:])``, a bound on the H-infinity norm of the error (output unit per input unit).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    T: np.ndarray
    Ti: np.ndarray
    hsv: np.ndarray
    error_bound: float


def _factor(W: np.ndarray) -> np.ndarray:
    """A square factor ``L`` with ``L L' = W`` of a symmetric positive semidefinite Gramian."""
    ev, V = np.linalg.eigh(0.5 * (W + W.T))
    return V * np.sqrt(np.clip(ev, 0.0, None))[None, :]


def balanced_truncation(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, order: int,
                        discrete: bool = False) -> Reduction:
    """Reduce a stable model to ``order`` states by balanced truncation.

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        The model (SI units of its states, inputs and outputs).
    order : int
        States to keep (``1 <= order <= n``).
    discrete : bool
        The model is discrete (Gramians from Stein equations).

    Returns
    -------
    Reduction
        The reduced model and its projection.

    Raises
    ------
    DesignError
        If the model is not asymptotically stable, or ``order`` is out of range or
        exceeds the model's minimal order.
    """
    n = A.shape[0]
    if not 1 <= order <= n:
        raise DesignError(f"model.order must lie in 1 ... {n} (the plant's order), got {order}")
    ev = np.linalg.eigvals(A)
    if (np.max(np.abs(ev)) >= 1.0) if discrete else (np.max(ev.real) >= 0.0):
        raise DesignError("model.order needs an asymptotically stable plant (balanced truncation)")
    # balance the state scaling first: the Gramians of a badly scaled realisation lose digits
    _, sc = balance(A)
    As, Bs, Cs = A / sc[:, None] * sc[None, :], B / sc[:, None], C * sc[None, :]
    if discrete:
        Wc = scipy.linalg.solve_discrete_lyapunov(As, Bs @ Bs.T)
        Wo = scipy.linalg.solve_discrete_lyapunov(As.T, Cs.T @ Cs)
    else:
        Wc = scipy.linalg.solve_continuous_lyapunov(As, -Bs @ Bs.T)
        Wo = scipy.linalg.solve_continuous_lyapunov(As.T, -Cs.T @ Cs)
    Lc, Lo = _factor(Wc), _factor(Wo)
    U, s, Vt = np.linalg.svd(Lo.T @ Lc)
    if s[order - 1] <= 1e-13 * s[0]:
        raise DesignError(f"model.order {order} exceeds the plant's numerically minimal order "
                          f"({int(np.sum(s > 1e-13 * s[0]))})")
    r = order
    si = 1.0 / np.sqrt(s[:r])
    T = (si[:, None] * (U[:, :r].T @ Lo.T)) / sc[None, :]
    Ti = sc[:, None] * (Lc @ Vt[:r].T * si[None, :])
    return Reduction(T @ A @ Ti, T @ B, C @ Ti, D.copy(), T, Ti, s, float(2.0 * np.sum(s[r:])))


__all__ = ["Reduction", "balanced_truncation"]
