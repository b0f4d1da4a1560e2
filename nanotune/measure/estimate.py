"""Frequency responses from recorded time series: periodic averaging or Welch's H1/H2, with coherence.

- Periodic excitation (Pintelon and Schoukens, *System Identification*, ch. 2): the first
  ``skip`` periods (the transient) are dropped, the DFTs of the remaining ``P >= 2`` periods are
  averaged, ``H(k) = Y(k) / U(k)`` at the excited lines (bins whose input power is at least
  :data:`LINE_LEVEL` of the strongest). The spread over periods gives each line's variance,
  ``sigma_H^2 = (sigma_Y^2 + |H|^2 sigma_U^2 - 2 Re(conj(H) sigma_YU)) / (P |U|^2)`` (noise on input
  and output, to first order), reported as the standard deviation ``std``; the coherence is that of
  the P periods as segments (a rectangular window, no overlap: MATLAB ``mscohere`` with
  ``nperseg`` one period).
- Non-periodic excitation: ``H1 = G_yu / G_uu`` (MATLAB ``tfestimate``'s default; unbiased by
  output noise) or ``H2 = G_yy / G_uy`` (unbiased by input noise) from Welch's averaged spectra, with
  the magnitude-squared coherence ``|G_uy|^2 / (G_uu G_yy)``. scipy's ``csd(x, y)`` is
  ``E[conj(X) Y]``: ``H1 = csd(u, y) / welch(u)``, ``H2 = welch(y) / csd(y, u)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.errors import ConfigError

#: an excited line has at least this fraction of the strongest line's input power
LINE_LEVEL = 1e-6


def _unit_scale(u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``u`` and ``y`` scaled to a peak of 1 and the factor that takes ``H`` back to their units.

    The spectra are products of two samples: records near 1e+-200 over- or underflow in them, while
    their ratio is an ordinary number. A record with a NaN or an infinite sample, or a constant one
    (nothing excited, nothing measured), is refused.
    """
    out = []
    for x, what, flag in ((u, "the input", "--input"), (y, "the output", "--output")):
        x = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(x)):
            raise ConfigError(f"{what} holds NaN or infinite samples", flag)
        peak = float(np.max(np.abs(x))) if x.size else 0.0
        if peak == 0.0 or np.ptp(x) == 0.0:
            raise ConfigError(f"{what} is constant ({'all zero' if peak == 0.0 else 'one value'}): nothing was "
                              f"{'excited' if flag == '--input' else 'measured'}", flag)
        out.append((x / peak, peak))
    (us, pu), (ys, py) = out
    factor = py / pu
    if not np.isfinite(factor) or factor == 0.0:
        raise ConfigError(f"the output per input, {py:.3g} / {pu:.3g}, is beyond floating point: scale the records",
                          "--output")
    return us, ys, factor


@dataclass(frozen=True)
class FrfEstimate:
    """An estimated frequency response.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies, Hz.
    H : numpy.ndarray
        Response (output unit per input unit).
    coherence : numpy.ndarray
        Magnitude-squared coherence (1).
    std : numpy.ndarray or None
        Standard deviation of ``H`` per line (periodic estimate only).
    method : str
        ``periodic``, ``h1`` or ``h2``.
    averages : int
        Periods (periodic) or Welch segments averaged.
    """

    f_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    std: np.ndarray | None
    method: str
    averages: int


def periodic_frf(u: np.ndarray, y: np.ndarray, fs_hz: float, n_period: int, skip: int = 1) -> FrfEstimate:
    """The FRF of a periodic excitation by averaging whole periods (see the module docstring).

    Parameters
    ----------
    u, y : numpy.ndarray
        Input and output records, same length, a whole number of periods.
    fs_hz : float
        Sample rate, Hz.
    n_period : int
        Samples per period.
    skip : int
        Leading periods dropped (the transient).

    Returns
    -------
    FrfEstimate
        At the excited lines.
    """
    u, y, factor = _unit_scale(u, y)
    n = u.size
    if n % n_period:
        raise ConfigError(f"the record of {n} samples is not a whole number of periods of {n_period} samples "
                          f"({n / n_period:.4g}): cut it to whole periods", "--period-s")
    P = n // n_period - skip
    if P < 2:
        raise ConfigError(f"{n // n_period} period(s) in the record, {skip} dropped as the transient: at least 2 "
                          "must remain to average (and to estimate the noise)", "--skip-periods")
    U = np.fft.rfft(u[skip * n_period:].reshape(P, n_period), axis=1)
    Y = np.fft.rfft(y[skip * n_period:].reshape(P, n_period), axis=1)
    Um, Ym = U.mean(axis=0), Y.mean(axis=0)
    power = np.abs(Um) ** 2
    lines = np.nonzero(power >= LINE_LEVEL * power[1:].max())[0]
    lines = lines[lines > 0]
    Um, Ym, Ul, Yl = Um[lines], Ym[lines], U[:, lines], Y[:, lines]
    H = Ym / Um
    du, dy = Ul - Um, Yl - Ym
    s_uu = np.sum(np.abs(du) ** 2, axis=0) / (P - 1)
    s_yy = np.sum(np.abs(dy) ** 2, axis=0) / (P - 1)
    s_yu = np.sum(dy * np.conj(du), axis=0) / (P - 1)
    var = (s_yy + np.abs(H) ** 2 * s_uu - 2 * np.real(np.conj(H) * s_yu)) / (P * np.abs(Um) ** 2)
    Guy = np.sum(np.conj(Ul) * Yl, axis=0)
    coh = np.abs(Guy) ** 2 / (np.sum(np.abs(Ul) ** 2, axis=0) * np.sum(np.abs(Yl) ** 2, axis=0))
    f = lines * fs_hz / n_period
    return FrfEstimate(f, H * factor, np.clip(coh, 0.0, 1.0), np.sqrt(np.maximum(var, 0.0)) * factor, "periodic", P)


def welch_frf(u: np.ndarray, y: np.ndarray, fs_hz: float, nperseg: int | None = None, window: str = "hann",
              estimator: str = "h1") -> FrfEstimate:
    """The H1 (or H2) estimate with Welch averaging and its coherence (see the module docstring).

    Parameters
    ----------
    u, y : numpy.ndarray
        Input and output records.
    fs_hz : float
        Sample rate, Hz.
    nperseg : int, optional
        Segment length (default: a quarter of the record: 7 half-overlapping segments).
    window : str
        Window of :func:`scipy.signal.get_window`.
    estimator : {"h1", "h2"}
        Which estimate.

    Returns
    -------
    FrfEstimate
        On Welch's frequency grid (DC dropped).
    """
    u, y, factor = _unit_scale(u, y)
    n = u.size
    nps = int(nperseg or max(n // 4, 16))
    if not 16 <= nps <= n:
        raise ConfigError(f"expected a segment length from 16 to the record's {n} samples (got {nps})", "--nperseg")
    kw = {"fs": fs_hz, "window": window, "nperseg": nps, "noverlap": nps // 2}
    import scipy.signal  # here: its import takes 2 s, and only the Welch estimate needs it

    try:
        f, Guu = scipy.signal.welch(u, **kw)
        _, Gyy = scipy.signal.welch(y, **kw)
        _, Gyu = scipy.signal.csd(u, y, **kw)
    except ValueError as exc:
        raise ConfigError(f"{exc}", "--window") from None
    keep = (f > 0) & (Guu > 0)
    f, Guu, Gyy, Gyu = f[keep], Guu[keep], Gyy[keep], Gyu[keep]
    if estimator == "h1":
        H = Gyu / Guu
    elif estimator == "h2":
        H = Gyy / np.conj(Gyu)  # csd(y, u) = conj(csd(u, y))
    else:
        raise ConfigError(f"unknown estimator {estimator!r} (expected h1 or h2)", "--estimator")
    coh = np.abs(Gyu) ** 2 / (Guu * np.maximum(Gyy, 1e-300))
    segments = 1 + (n - nps) // (nps - nps // 2)
    return FrfEstimate(f, H * factor, np.clip(coh, 0.0, 1.0), None, estimator, segments)


__all__ = ["FrfEstimate", "LINE_LEVEL", "periodic_frf", "welch_frf"]
