"""Heydemann's correction of quadrature detection errors (Okyay et al., Sec. 4.4; Heydemann 1981).

Model (the form used here): the two signals of the encoder are

    A' = a cos(phi) + A0,       B' = b sin(phi + T) + B0,

with amplitudes ``a``, ``b``, offsets ``A0``, ``B0`` and the quadrature (phase) error ``T`` *between*
the signals; ``phi = 2 pi x / period`` is the interpolated phase. (The extracted text prints ``T``
in both signals, where it would only shift ``x``.) The fit:

1. linear least squares on the conic ``c1 A'^2 + c2 B'^2 + c3 A'B' + c4 A' + c5 B' = 1`` (Heydemann),
   which gives a start for every parameter;
2. nonlinear least squares on the Sampson distance of each sample from the ellipse (the algebraic
   residual divided by its gradient, a first-order orthogonal distance), with standard errors from
   the Jacobian and the residual variance.

The corrected phase is ``phi = atan2(sin phi, cos phi)`` with ``cos phi = (A' - A0)/a`` and
``sin phi = ((B' - B0)/b - cos phi sin T)/cos T``; the periodic error is expanded in harmonics of
the signal period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from nanotune.errors import FitError

NAMES = ("a", "b", "phase_rad", "offset_a", "offset_b")
MIN_SAMPLES = 5
HARMONICS = 4


@dataclass(frozen=True)
class HeydemannFit:
    """A fitted quadrature model.

    Attributes
    ----------
    values : dict
        ``a``, ``b`` (signal units), ``phase_rad`` (the quadrature error ``T``), ``offset_a``, ``offset_b``.
    stderr : dict
        Their standard errors.
    residual_rms : float
        Rms Sampson distance of the samples from the fitted ellipse (signal units).
    samples : int
        Number of samples.
    """

    values: dict
    stderr: dict
    residual_rms: float
    samples: int

    def phase(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """The corrected phase ``phi`` (rad, unwrapped) of signal samples."""
        v = self.values
        c = (A - v["offset_a"]) / v["a"]
        s = ((B - v["offset_b"]) / v["b"] - c * np.sin(v["phase_rad"])) / np.cos(v["phase_rad"])
        return np.unwrap(np.arctan2(s, c))


def naive_phase(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The uncorrected phase ``atan2(B', A')`` (rad, unwrapped)."""
    return np.unwrap(np.arctan2(B, A))


def _check(A: np.ndarray, B: np.ndarray, file: str) -> None:
    if A.size < MIN_SAMPLES:
        raise FitError(f"{file}: {A.size} samples: the quadrature fit needs at least {MIN_SAMPLES}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise FitError(f"{file}: NaN or infinite signal values")


def conic_start(A: np.ndarray, B: np.ndarray, file: str = "<signals>") -> dict:
    """Heydemann's linear conic fit: a start for every parameter.

    Parameters
    ----------
    A, B : numpy.ndarray
        Signal samples.
    file : str
        Name for messages.

    Returns
    -------
    dict
        ``a``, ``b``, ``phase_rad``, ``offset_a``, ``offset_b``.

    Raises
    ------
    FitError
        Fewer than five samples, non-finite values, or a Lissajous figure that is no ellipse
        (a line: the signals are not in quadrature, or the record covers too little phase).
    """
    _check(A, B, file)
    M = np.column_stack([A**2, B**2, A * B, A, B])
    c, *_ = np.linalg.lstsq(M, np.ones_like(A), rcond=None)
    c1, c2, c3, c4, c5 = c
    disc = 4 * c1 * c2 - c3**2
    if not (np.all(np.isfinite(c)) and disc > 1e-12 * (c1**2 + c2**2) and c1 > 0):
        raise FitError(f"{file}: the Lissajous figure of A and B is no ellipse (a line or a hyperbola): the "
                       "signals are not in quadrature, or the record covers too little of a period")
    A0 = (c3 * c5 - 2 * c2 * c4) / disc
    B0 = (c3 * c4 - 2 * c1 * c5) / disc
    r = 1 + c1 * A0**2 + c2 * B0**2 + c3 * A0 * B0
    T = np.arcsin(np.clip(c3 / np.sqrt(4 * c1 * c2), -1, 1))
    a = np.sqrt(r / (c1 * np.cos(T) ** 2))
    b = np.sqrt(r / (c2 * np.cos(T) ** 2))
    return {"a": float(a), "b": float(b), "phase_rad": float(T), "offset_a": float(A0), "offset_b": float(B0)}


def _sampson(p: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    a, b, T, A0, B0 = p
    u = (A - A0) / a
    v = (B - B0) / b
    ct, st = np.cos(T), np.sin(T)
    w = (v - u * st) / ct
    r = u**2 + w**2 - 1
    # gradient with respect to the signals: a first-order orthogonal distance
    du = 2 * u - 2 * w * st / ct
    dv = 2 * w / ct
    g = np.hypot(du / a, dv / b)
    return r / np.maximum(g, 1e-300)


def fit(A: np.ndarray, B: np.ndarray, file: str = "<signals>") -> HeydemannFit:
    """Fit Heydemann's model to quadrature samples.

    Parameters
    ----------
    A, B : numpy.ndarray
        Signal samples (any unit, the same for both).
    file : str
        Name for messages.

    Returns
    -------
    HeydemannFit
        Parameters, standard errors, residual.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    s0 = conic_start(A, B, file)
    p0 = np.array([s0[k] for k in ("a", "b", "phase_rad", "offset_a", "offset_b")])
    res = scipy.optimize.least_squares(_sampson, p0, args=(A, B), method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    J, r = res.jac, res.fun
    dof = max(A.size - p0.size, 1)
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        sd = np.full(p0.size, np.nan)
    a, b, T, A0, B0 = res.x
    if a < 0:
        a = -a
    if b < 0:
        b, T = -b, -T
    vals = {"a": float(a), "b": float(b), "phase_rad": float(T), "offset_a": float(A0), "offset_b": float(B0)}
    order = ("a", "b", "phase_rad", "offset_a", "offset_b")
    return HeydemannFit(vals, {k: float(v) for k, v in zip(order, sd, strict=True)}, float(np.sqrt(s2)), A.size)


def harmonics(phase: np.ndarray, error_m: np.ndarray, count: int = HARMONICS) -> np.ndarray:
    """Amplitudes (m) of the first ``count`` harmonics of a periodic error against the phase.

    Parameters
    ----------
    phase : numpy.ndarray
        Phase of each sample (rad).
    error_m : numpy.ndarray
        The error at each sample (m).
    count : int
        Number of harmonics.

    Returns
    -------
    numpy.ndarray
        ``|c_h|`` of ``e(phi) = c0 + sum_h c_h cos(h phi) + s_h sin(h phi)``, ``h = 1 ... count``.
    """
    cols = [np.ones_like(phase)]
    for h in range(1, count + 1):
        cols += [np.cos(h * phase), np.sin(h * phase)]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), error_m, rcond=None)
    return np.hypot(coef[1::2], coef[2::2])
