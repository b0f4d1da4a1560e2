"""A well-scaled realisation of a discrete controller for single-precision targets.

nanotune's controller realisations are *structured*: each block (estimator, integrator, PID,
notch, Tustin sections) keeps its own states, and most entries are exact zeros. They carry the
units of the design, though (LQG+I states in m, A, V and Wb: entries from 1e-7 to 1e9). The
exported realisation keeps that structure and balances it by a diagonal similarity whose
entries are exact powers of two (LAPACK ``gebal`` through :func:`scipy.linalg.matrix_balance`):
no rounding is introduced and every structural zero stays zero.

Why not a modal or Schur form: measured on the cascade with Kalman filter of the main paper
(12 states, eigenvector matrix of condition 8e14, i.e. nearly defective), every orthogonal or
modal transformation fills the structure with couplings up to 1e6 and its float32 rounding
moves a pole to 1.24 -- an unstable closed loop -- while the balanced structured realisation
rounded to float32 keeps the closed-loop spectral radius at 0.99633 (double: 0.99633).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.plant.statespace import balance


@dataclass(frozen=True)
class Realization:
    """A controller realisation ``x+ = A x + B w + Bu (sat(u) - u)``, ``u = C x + D w``.

    Attributes
    ----------
    A, B, C, D, Bu : numpy.ndarray
        Matrices (``w = [r, y...]``).
    kind : str
        How it was obtained (see the module docstring).
    condition_number : float
        2-norm condition number of the similarity (the span of the diagonal scaling, 1).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Bu: np.ndarray
    kind: str
    condition_number: float


def well_conditioned(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Bu: np.ndarray) -> Realization:
    """The exported realisation of a controller (see the module docstring).

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        The controller, ``x+ = A x + B w``, ``u = C x + D w`` (``B`` of shape ``(n, nw)``).
    Bu : numpy.ndarray
        How the applied (saturated) control value enters the state, ``(n, 1)``.

    Returns
    -------
    Realization
        The balanced matrices: ``A' = S^-1 A S``, ``B' = S^-1 B``, ``C' = C S``, ``Bu' = S^-1 Bu``.
    """
    if A.shape[0] == 0:
        return Realization(A, B, C, D, Bu, "static gain", 1.0)
    A1, s = balance(A)
    return Realization(A1, B / s[:, None], C * s[None, :], D, Bu / s[:, None],
                       "structured, balanced by a power-of-two diagonal similarity", float(s.max() / s.min()))
