"""The frequency grid: the one place that decides where responses are evaluated.

A log-spaced grid from ``f_min`` to ``f_max`` with the integration limits
``f1``, ``f2`` and 1 Hz (for ``|S(j 2 pi 1 Hz)|``, Table I) inserted exactly.
"""

from __future__ import annotations

import numpy as np


def make_grid(f_min: float, f_max: float, points: int, extra: tuple[float, ...] = ()) -> np.ndarray:
    """Log-spaced frequency grid in Hz with extra points inserted.

    Parameters
    ----------
    f_min, f_max : float
        Grid limits in Hz, ``0 < f_min < f_max``.
    points : int
        Number of log-spaced points (before the extra ones).
    extra : tuple of float
        Frequencies in Hz to include exactly (those inside the limits).

    Returns
    -------
    numpy.ndarray
        Sorted, unique frequencies in Hz.
    """
    f = np.logspace(np.log10(f_min), np.log10(f_max), int(points))
    ex = np.array([e for e in extra if f_min <= e <= f_max], dtype=float)
    f = np.unique(np.concatenate([f, ex]))
    return f
