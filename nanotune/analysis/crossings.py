"""Crossings and peaks of sampled frequency curves, interpolated between grid points.

Crossings are linear in ``log f``, peaks parabolic, so that both are continuous functions of the
design parameters; with a callback evaluating the curve at any frequency they are refined by root
finding (``brentq``) and bounded scalar minimisation. The ``*_weights`` forms also return the
interpolation weights of the grid points they used, which the gradients differentiate through.
:mod:`nanotune.analysis.metrics` builds the closed-loop figures and margins on them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.optimize


def db(x: np.ndarray) -> np.ndarray:
    """``20 log10 |x|`` in dB, floored at -6000 dB (never -inf)."""
    return 20.0 * np.log10(np.maximum(np.abs(x), 1e-300))


def sign_changes(y: np.ndarray) -> np.ndarray:
    """Indices ``i`` where ``y`` changes sign between ``y[i]`` and ``y[i + 1]``."""
    s = np.signbit(y)
    return np.nonzero(s[1:] != s[:-1])[0]


def interp_root(f: np.ndarray, y: np.ndarray, i: int) -> float:
    """The zero of ``y`` between ``f[i]`` and ``f[i + 1]`` [Hz], linear in ``log f``."""
    lf0, lf1 = np.log(f[i]), np.log(f[i + 1])
    y0, y1 = y[i], y[i + 1]
    t = y0 / (y0 - y1) if y0 != y1 else 0.5
    return float(np.exp(lf0 + t * (lf1 - lf0)))


def refine_root(g: Callable[[float], float], f: np.ndarray, i: int) -> float:
    """The zero of ``g(f)`` between ``f[i]`` and ``f[i + 1]`` [Hz] by ``brentq`` in ``log f`` (NaN without a sign change)."""
    try:
        return float(scipy.optimize.brentq(lambda lf: g(np.exp(lf)), np.log(f[i]), np.log(f[i + 1]),
                                           xtol=1e-10, rtol=1e-12))
    except ValueError:
        return float("nan")


def first_crossing(f: np.ndarray, y_db: np.ndarray, level_db: float, falling: bool,
                   fn: Callable[[float], float] | None = None) -> float:
    """First frequency where ``y_db`` crosses ``level_db`` in the given direction.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB on ``f``.
    level_db : float
        Level in dB.
    falling : bool
        ``True``: first fall below the level; ``False``: first rise above it.
    fn : callable, optional
        ``fn(f_hz) -> magnitude in dB`` at one frequency, for refinement.

    Returns
    -------
    float
        Crossing frequency in Hz (interpolated), ``nan`` if there is none.

    Examples
    --------
    >>> f = np.array([1.0, 10.0, 100.0])
    >>> float(first_crossing(f, np.array([20.0, 0.0, -20.0]), -10.0, falling=True))  # linear in log f and dB
    31.622776601683803
    """
    fc, i, _ = first_crossing_weights(f, y_db, level_db, falling)
    if fn is not None and i >= 0:
        sign = 1.0 if falling else -1.0
        lr = refine_root(lambda x: sign * (fn(x) - level_db), f, i)
        if np.isfinite(lr):
            return float(np.exp(lr))
    return fc


def _peak_index(y: np.ndarray) -> int:
    """The grid maximum of a curve (the piece of the interpolated peak)."""
    return int(np.argmax(y))


def _first_fall(d: np.ndarray) -> int:
    """Index ``i`` of the first fall of ``d`` through zero (``d[i] >= 0 > d[i+1]``), ``-1`` if none."""
    idx = np.nonzero((d[:-1] >= 0) & (d[1:] < 0))[0]
    return int(idx[0]) if idx.size else -1


def first_crossing_weights(f: np.ndarray, y_db: np.ndarray, level_db: float,
                           falling: bool) -> tuple[float, int, np.ndarray]:
    """The interpolated crossing of :func:`first_crossing` and its derivative with respect to ``y_db``.

    The crossing ``f_c = exp(log f_i + t (log f_{i+1} - log f_i))`` with ``t = d_i / (d_i - d_{i+1})``
    moves with the two grid values either side of it (the implicit-function theorem on the
    interpolant): ``d f_c = w_0 dy_i + w_1 dy_{i+1}``.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB on ``f``.
    level_db : float
        Level in dB.
    falling : bool
        As :func:`first_crossing`.

    Returns
    -------
    f_c : float
        The crossing in Hz (``nan`` if none).
    i : int
        Its grid interval (``-1`` if none).
    w : numpy.ndarray
        ``(w_0, w_1)`` in Hz per dB.
    """
    sign = 1.0 if falling else -1.0
    d = sign * (y_db - level_db)
    i = _first_fall(d)
    if i < 0:
        return float("nan"), -1, np.zeros(2)
    fc = interp_root(f, d, i)
    d0, d1 = d[i], d[i + 1]
    span = np.log(f[i + 1]) - np.log(f[i])
    den = (d0 - d1) ** 2
    w = sign * fc * span * np.array([-d1, d0]) / den if den > 0 else np.zeros(2)
    return fc, i, w


def peak_db(f: np.ndarray, y_db: np.ndarray, fn: Callable[[float], float] | None = None) -> tuple[float, float]:
    """Peak of a magnitude curve, interpolated between grid points.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB.
    fn : callable, optional
        ``fn(f_hz) -> dB`` for a refinement by bounded maximisation.

    Returns
    -------
    peak_db : float
        Peak value in dB.
    f_peak_hz : float
        Its frequency in Hz.

    Examples
    --------
    >>> peak_db(np.array([1.0, 2.0, 4.0]), np.array([0.0, 3.0, 0.0]))  # the vertex of the parabola in log f
    (3.0, 2.0)
    """
    pk, fp, i, w = peak_weights(f, y_db)
    if fn is not None and w.size == 3:
        x = np.log(f[i - 1:i + 2])
        r = scipy.optimize.minimize_scalar(lambda lf: -fn(np.exp(lf)), bounds=(x[0], x[2]),
                                           method="bounded", options={"xatol": 1e-9})
        if r.success and -r.fun >= pk - 1e-9:
            return float(-r.fun), float(np.exp(r.x))
    return pk, fp


def peak_weights(f: np.ndarray, y_db: np.ndarray) -> tuple[float, float, int, np.ndarray]:
    """The interpolated peak of :func:`peak_db` and its derivative with respect to ``y_db``.

    The peak is the vertex of the parabola (in ``log f``) through the grid maximum and its two
    neighbours. By the envelope theorem its value moves with the three grid values as the
    parabola's Lagrange basis at the vertex: ``d peak = sum_k l_k(x_v) dy_{i-1+k}``. A peak at
    the grid's end (or without a concave parabola) is the grid value itself.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB.

    Returns
    -------
    peak_db : float
        Peak value in dB.
    f_peak_hz : float
        Its frequency in Hz.
    i : int
        The grid maximum.
    w : numpy.ndarray
        ``d peak / d y_db[i-1:i+2]`` (three entries), or ``[1.0]`` for ``y_db[i]`` alone.
    """
    i = _peak_index(y_db)
    x = np.log(f[max(i - 1, 0):i + 2])
    if 0 < i < f.size - 1 and np.all(np.diff(x) > 0) and np.all(np.isfinite(y_db[i - 1:i + 2])):
        y = y_db[i - 1:i + 2]
        # parabola through three points (non-uniform spacing)
        d1 = (y[1] - y[0]) / (x[1] - x[0])
        d2 = (y[2] - y[1]) / (x[2] - x[1])
        a = (d2 - d1) / (x[2] - x[0])
        if a < 0:
            b = d1 - a * (x[0] + x[1])
            xv = -b / (2 * a)
            if x[0] <= xv <= x[2]:
                yv = y[1] + a * (xv - x[1]) ** 2 + (b + 2 * a * x[1]) * (xv - x[1])
                if yv >= y[1]:
                    w = np.array([(xv - x[1]) * (xv - x[2]) / ((x[0] - x[1]) * (x[0] - x[2])),
                                  (xv - x[0]) * (xv - x[2]) / ((x[1] - x[0]) * (x[1] - x[2])),
                                  (xv - x[0]) * (xv - x[1]) / ((x[2] - x[0]) * (x[2] - x[1]))])
                    return float(yv), float(np.exp(xv)), i, w
                return float(y[1]), float(np.exp(xv)), i, np.array([0.0, 1.0, 0.0])
    return float(y_db[i]), float(f[i]), i, np.ones(1)
