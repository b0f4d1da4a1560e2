"""Heydemann's correction of quadrature detection errors (Okyay et al., Sec. 4.4; Heydemann 1981).

Model (the form used here): the two signals of the encoder are

    A' = a cos(phi) + A0,       B' = b sin(phi + T) + B0,

with amplitudes ``a``, ``b``, offsets ``A0``, ``B0`` and the quadrature (phase) error ``T`` *between*
the signals; ``phi = 2 pi x / period`` is the interpolated phase. (The extracted text prints ``T``
in both signals, where it would only shift ``x``.) The fit:

1. starts for every parameter from three fits of the Lissajous figure: linear least squares on the
   conic ``c1 A'^2 + c2 B'^2 + c3 A'B' + c4 A' + c5 B' = 1`` (Heydemann), the direct least-squares
   ellipse fit of Fitzgibbon, Pilu and Fisher (1999, in Halir and Flusser's stable form; always an
   ellipse), and a circle through the centroid. On a partial arc with noise the conic alone is
   biased towards huge ellipses (a = 34.5 for a = 1.07 on a 120 deg arc with noise 1e-2);
2. nonlinear least squares on the Sampson distance of each sample from the ellipse (the algebraic
   residual divided by its gradient, a first-order orthogonal distance) from each start; the one
   with the smallest residual is kept, with standard errors from the Jacobian and the residual
   variance;
3. the sign convention ``a > 0``, ``b > 0``, ``|T| <= 90 deg``: ``(a, b, T)``, ``(-a, -b, T)``,
   ``(a, -b, T + 180 deg)`` and ``(-a, b, -T)`` with a shifted or reversed phase are one ellipse,
   and flipping ``a`` alone (the earlier rule) turned the answer into another one.

A record whose samples do not move (every sample the same) is refused; one that covers less
than one signal period is fitted, but its periodic error has no harmonics (``covers_period``).

The corrected phase is ``phi = atan2(sin phi, cos phi)`` with ``cos phi = (A' - A0)/a`` and
``sin phi = ((B' - B0)/b - cos phi sin T)/cos T``; the periodic error is expanded in harmonics of
the signal period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from nanotune.errors import FitError
from nanotune.measure.quadrature import NAMES, corrected_phase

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
        return np.unwrap(corrected_phase(A, B, self.values))


def naive_phase(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The uncorrected phase ``atan2(B', A')`` (rad, unwrapped)."""
    return np.unwrap(corrected_phase(A, B, None))


def _check(A: np.ndarray, B: np.ndarray, file: str) -> None:
    if A.size < MIN_SAMPLES:
        raise FitError(f"{file}: {A.size} samples: the quadrature fit needs at least {MIN_SAMPLES}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise FitError(f"{file}: NaN or infinite signal values")


def _check_spread(A: np.ndarray, B: np.ndarray, file: str) -> None:
    scale = max(float(np.max(np.abs(A))), float(np.max(np.abs(B))), 1e-300)
    if np.ptp(A) <= 1e-9 * scale or np.ptp(B) <= 1e-9 * scale:
        raise FitError(f"{file}: the signals do not move (A spans {np.ptp(A):.3g}, B {np.ptp(B):.3g}): a quadrature "
                       "fit needs samples around (a part of) the ellipse")
    sv = np.linalg.svd(np.column_stack([A - A.mean(), B - B.mean()]), compute_uv=False)
    if sv[1] <= 1e-6 * sv[0]:
        raise FitError(f"{file}: the Lissajous figure of A and B is no ellipse (a line): the signals are not in "
                       "quadrature")


def _from_conic(c: np.ndarray) -> dict | None:
    """The model's parameters of the conic ``c1 A^2 + c2 B^2 + c3 AB + c4 A + c5 B = 1``, or ``None`` if no ellipse."""
    c1, c2, c3, c4, c5 = c
    disc = 4 * c1 * c2 - c3**2
    if not (np.all(np.isfinite(c)) and disc > 1e-12 * (c1**2 + c2**2) and c1 > 0):
        return None
    A0 = (c3 * c5 - 2 * c2 * c4) / disc
    B0 = (c3 * c4 - 2 * c1 * c5) / disc
    r = 1 + c1 * A0**2 + c2 * B0**2 + c3 * A0 * B0
    if not r > 0:
        return None
    T = np.arcsin(np.clip(c3 / np.sqrt(4 * c1 * c2), -1, 1))
    a = np.sqrt(r / (c1 * np.cos(T) ** 2))
    b = np.sqrt(r / (c2 * np.cos(T) ** 2))
    return {"a": float(a), "b": float(b), "phase_rad": float(T), "offset_a": float(A0), "offset_b": float(B0)}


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
    out = _from_conic(c)
    if out is None:
        raise FitError(f"{file}: the Lissajous figure of A and B is no ellipse (a line or a hyperbola): the "
                       "signals are not in quadrature, or the record covers too little of a period")
    return out


def direct_start(A: np.ndarray, B: np.ndarray) -> dict | None:
    """The direct least-squares ellipse fit (Fitzgibbon et al. 1999; Halir and Flusser 1998), or ``None``.

    Minimises the algebraic distance subject to ``4 ac - b^2 = 1``, so that the result is an ellipse
    even on a short, noisy arc. Coordinates are centred and scaled first.
    """
    ca, cb = float(np.mean(A)), float(np.mean(B))
    sc = float(max(np.std(A), np.std(B), 1e-300))
    x, y = (A - ca) / sc, (B - cb) / sc
    D1 = np.column_stack([x * x, x * y, y * y])
    D2 = np.column_stack([x, y, np.ones_like(x)])
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        Tm = -np.linalg.solve(S3, S2.T)
        M = S1 + S2 @ Tm
        M = np.array([M[2] / 2, -M[1], M[0] / 2])
        ev, V = np.linalg.eig(M)
    except np.linalg.LinAlgError:
        return None
    V = np.real(V)
    cond = 4 * V[0] * V[2] - V[1] ** 2
    idx = np.nonzero(cond > 0)[0]
    if idx.size == 0:
        return None
    a1 = V[:, idx[0]]
    a2 = Tm @ a1
    axx, axy, ayy, d, e, f = (*a1, *a2)
    # back to the signals' units: x = (A - ca)/sc, y = (B - cb)/sc
    Axx, Axy, Ayy = axx / sc**2, axy / sc**2, ayy / sc**2
    Dd = d / sc - 2 * axx * ca / sc**2 - axy * cb / sc**2
    Ee = e / sc - 2 * ayy * cb / sc**2 - axy * ca / sc**2
    Ff = f + axx * ca**2 / sc**2 + axy * ca * cb / sc**2 + ayy * cb**2 / sc**2 - d * ca / sc - e * cb / sc
    if Ff == 0:
        return None
    c = -np.array([Axx, Ayy, Axy, Dd, Ee]) / Ff
    return _from_conic(c)


def circle_start(A: np.ndarray, B: np.ndarray) -> dict:
    """A circle through the centroid: equal amplitudes from the rms radius, no quadrature error."""
    ca, cb = float(np.mean(A)), float(np.mean(B))
    r = float(np.sqrt(np.mean((A - ca) ** 2 + (B - cb) ** 2)))
    return {"a": r, "b": r, "phase_rad": 0.0, "offset_a": ca, "offset_b": cb}


def normalised(a: float, b: float, T: float) -> tuple[float, float, float]:
    """The one representative ``a > 0``, ``b > 0``, ``|T| <= pi/2`` of an ellipse's ``(a, b, T)``.

    ``(-a, -b, T)`` is the same figure with the phase shifted by pi, ``(a, -b, T + pi)`` too, and
    ``(a, -b, T)`` the same with the phase reversed as ``(a, b, -T)``.
    """
    T = float(np.angle(np.exp(1j * T)))  # (-pi, pi]
    if abs(T) > np.pi / 2:
        T, b = T - np.sign(T) * np.pi, -b
    if a < 0:
        a, b = -a, -b
    if b < 0:
        b, T = -b, -T
    return a, b, T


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
    _check(A, B, file)
    _check_spread(A, B, file)
    starts = []
    try:
        starts.append(conic_start(A, B, file))
    except FitError:
        pass
    starts += [s for s in (direct_start(A, B), circle_start(A, B)) if s is not None]
    best = None
    for s0 in starts:
        p0 = np.array([s0[k] for k in NAMES])
        if not (np.all(np.isfinite(p0)) and p0[0] > 0 and p0[1] > 0):
            continue
        try:
            res = scipy.optimize.least_squares(_sampson, p0, args=(A, B), method="lm", xtol=1e-14, ftol=1e-14,
                                               gtol=1e-14)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if np.all(np.isfinite(res.x)) and (best is None or res.cost < best.cost):
            best = res
    if best is None:
        raise FitError(f"{file}: the Lissajous figure of A and B is no ellipse (a line or a hyperbola): the "
                       "signals are not in quadrature, or the record covers too little of a period")
    J, r = best.jac, best.fun
    dof = max(A.size - len(NAMES), 1)
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        sd = np.full(len(NAMES), np.nan)
    a, b, T, A0, B0 = best.x
    a, b, T = normalised(float(a), float(b), float(T))
    if abs(np.cos(T)) < 1e-3:  # a quadrature error of 90 deg: the ellipse has collapsed onto a line
        raise FitError(f"{file}: the Lissajous figure of A and B is no ellipse (a line or a hyperbola): the "
                       "signals are not in quadrature, or the record covers too little of a period")
    vals = {"a": a, "b": b, "phase_rad": T, "offset_a": float(A0), "offset_b": float(B0)}
    return HeydemannFit(vals, {k: float(v) for k, v in zip(NAMES, sd, strict=True)}, float(np.sqrt(s2)), A.size)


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
