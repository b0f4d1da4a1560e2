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
  ``E[conj(X) Y]``: ``H1 = csd(u, y) / welch(u)``, ``H2 = welch(y) / csd(y, u)``. Each line's standard
  deviation follows from its coherence and the number of averages (Bendat and Piersol, *Random
  Data*, ch. 9): ``var(H)/|H|^2 ~ (1 - coh)/(2 n_d coh)``. The window, overlap, detrending and FFT
  length are :func:`welch_settings`'s (nanotune's defaults, or MATLAB's exactly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.errors import ConfigError
from nanotune.frd import Frf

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


def periodic_frf(u: np.ndarray, y: np.ndarray, fs_hz: float, n_period: int, skip: int = 1) -> Frf:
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
    Frf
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
    return Frf(f, H * factor, np.clip(coh, 0.0, 1.0), std=np.sqrt(np.maximum(var, 0.0)) * factor, sample_rate_hz=fs_hz,
               method="periodic", averages=P)


@dataclass(frozen=True)
class WelchSettings:
    """How Welch's averaging cuts and windows the record (MATLAB's ``tfestimate``/``mscohere`` with ``like="matlab"``).

    Attributes
    ----------
    nperseg : int
        Segment length, samples.
    noverlap : int
        Overlap of consecutive segments, samples.
    window : numpy.ndarray
        The window's samples.
    window_name : str
        Its name (``hann``, ``hamming-symmetric``, ...).
    detrend : str
        ``none``, ``constant`` or ``linear``.
    nfft : int
        FFT length (zero padding beyond the segment).
    """

    nperseg: int
    noverlap: int
    window: np.ndarray
    window_name: str
    detrend: str
    nfft: int


def welch_settings(n: int, nperseg: int | None = None, window: str | None = None, noverlap: int | None = None,
                   detrend: str | None = None, nfft: int | None = None, like: str | None = None) -> WelchSettings:
    """The segments, window, detrending and FFT length of a Welch estimate of an ``n``-sample record.

    nanotune's defaults: 4 segments' length with half overlap (7 segments), scipy's periodic Hann window,
    each segment's mean removed, no zero padding. ``like="matlab"``: ``tfestimate``'s and ``mscohere``'s
    exactly -- a symmetric window (Hamming unless ``window`` names another), no detrending, 8 segments
    overlapping by half (``fix(n / 4.5)`` samples), ``nfft = max(256, 2^nextpow2(nperseg))``. A window
    named ``NAME-symmetric`` is MATLAB's ``NAME(N)``; ``NAME`` alone is scipy's periodic one.

    Parameters
    ----------
    n : int
        Samples of the record.
    nperseg, noverlap, nfft : int, optional
        Segment length, overlap and FFT length, samples.
    window : str, optional
        The window's name.
    detrend : {"none", "constant", "linear"}, optional
        What each segment loses first.
    like : {"matlab"}, optional
        Whose defaults.

    Returns
    -------
    WelchSettings
        The settings.

    Raises
    ------
    ConfigError
        A segment, overlap or FFT length that does not fit the record, or an unknown window.
    """
    import scipy.signal  # here: its import takes 2 s, and only the Welch estimate needs it

    matlab = like == "matlab"
    nps = int(nperseg or (int(n // 4.5) if matlab else max(n // 4, 16)))
    if not 16 <= nps <= n:
        raise ConfigError(f"expected a segment length from 16 to the record's {n} samples (got {nps})", "--nperseg")
    nov = int(noverlap if noverlap is not None else nps // 2)
    if not 0 <= nov < nps:
        raise ConfigError(f"expected an overlap from 0 to the segment's {nps - 1} samples (got {nov})", "--noverlap")
    name = window or ("hamming-symmetric" if matlab else "hann")
    if matlab and not name.endswith("-symmetric"):
        name += "-symmetric"
    base, symmetric = (name.removesuffix("-symmetric"), True) if name.endswith("-symmetric") else (name, False)
    try:
        win = scipy.signal.get_window(base, nps, fftbins=not symmetric)
    except (ValueError, TypeError):
        raise ConfigError(f"unknown window {base!r} (hann, hamming, blackman, ... or NAME-symmetric)", "--window") \
            from None
    fft = int(nfft or (max(256, 1 << int(np.ceil(np.log2(nps)))) if matlab else nps))
    if fft < nps:
        raise ConfigError(f"expected an FFT length of at least the segment's {nps} samples (got {fft})", "--nfft")
    return WelchSettings(nps, nov, np.asarray(win, dtype=float), name, detrend or ("none" if matlab else "constant"),
                         fft)


def welch_frf(u: np.ndarray, y: np.ndarray, fs_hz: float, nperseg: int | None = None, window: str | None = None,
              estimator: str = "h1", settings: WelchSettings | None = None) -> Frf:
    """The H1 (or H2) estimate with Welch averaging, its coherence, and its standard deviation from both.

    Parameters
    ----------
    u, y : numpy.ndarray
        Input and output records.
    fs_hz : float
        Sample rate, Hz.
    nperseg : int, optional
        Segment length (default: a quarter of the record: 7 half-overlapping segments).
    window : str, optional
        The window (:func:`welch_settings`).
    estimator : {"h1", "h2"}
        Which estimate.
    settings : WelchSettings, optional
        Every setting (:func:`welch_settings`; ``nperseg`` and ``window`` are then not used).

    Returns
    -------
    Frf
        On Welch's frequency grid (DC dropped). ``std`` is Bendat and Piersol's standard deviation of
        ``H`` from the coherence and the number of averages ``n_d`` (the segments):
        ``std/|H| = sqrt((1 - coh) / (2 n_d coh))``.
    """
    u, y, factor = _unit_scale(u, y)
    n = u.size
    ws = settings or welch_settings(n, nperseg, window)
    detrend = False if ws.detrend == "none" else ws.detrend
    kw = {"fs": fs_hz, "window": ws.window, "nperseg": ws.nperseg, "noverlap": ws.noverlap, "nfft": ws.nfft,
          "detrend": detrend}
    import scipy.signal  # here: its import takes 2 s, and only the Welch estimate needs it

    f, Guu = scipy.signal.welch(u, **kw)
    _, Gyy = scipy.signal.welch(y, **kw)
    _, Gyu = scipy.signal.csd(u, y, **kw)
    keep = (f > 0) & (Guu > 0)
    f, Guu, Gyy, Gyu = f[keep], Guu[keep], Gyy[keep], Gyu[keep]
    if estimator == "h1":
        H = Gyu / Guu
    elif estimator == "h2":
        H = Gyy / np.conj(Gyu)  # csd(y, u) = conj(csd(u, y))
    else:
        raise ConfigError(f"unknown estimator {estimator!r} (expected h1 or h2)", "--estimator")
    coh = np.clip(np.abs(Gyu) ** 2 / (Guu * np.maximum(Gyy, 1e-300)), 0.0, 1.0)
    segments = 1 + (n - ws.nperseg) // (ws.nperseg - ws.noverlap)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.sqrt((1.0 - coh) / (2.0 * segments * np.maximum(coh, 1e-300)))
    return Frf(f, H * factor, coh, std=np.abs(H) * factor * np.minimum(rel, 1e150), sample_rate_hz=fs_hz,
               method=estimator, averages=segments)


__all__ = ["LINE_LEVEL", "WelchSettings", "periodic_frf", "welch_frf", "welch_settings"]
