"""One-sided PSD models: white, tabulated (log-log interpolated), aliasing factor (eq. 23)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def aliasing_factor(cutoff_hz: float, Ts: float) -> float:
    """``k_alias = pi f_c Ts`` of eq. (23): noise folded in by sampling behind a first-order filter.

    Parameters
    ----------
    cutoff_hz : float
        Cut-off of the first-order anti-aliasing filter in Hz.
    Ts : float
        Sample time in s.

    Returns
    -------
    float
        Factor on the PSD (1); ``2 pi`` for 100 kHz at 20 us.
    """
    return float(np.pi * cutoff_hz * Ts)


def quantisation_psd(lsb: float, f_nyquist_hz: float) -> float:
    """White PSD of uniform quantisation: ``LSB^2 / 12`` spread over ``0 ... f_N``.

    Parameters
    ----------
    lsb : float
        Quantisation step in the signal's unit.
    f_nyquist_hz : float
        Nyquist frequency in Hz.

    Returns
    -------
    float
        One-sided PSD in unit^2/Hz.
    """
    return float(lsb**2 / 12.0 / f_nyquist_hz)


@dataclass(frozen=True)
class PsdModel:
    """A one-sided PSD: white level or a log-log interpolated table, times a factor.

    Attributes
    ----------
    white : float or None
        Constant level in unit^2/Hz.
    table_f_hz, table_psd : numpy.ndarray or None
        Frequencies (Hz) and PSD values (unit^2/Hz) of a table; outside the
        table the end values are held.
    factor : float
        Multiplier (e.g. the aliasing factor of eq. 23).
    band_hz : tuple or None
        ``(f_lo, f_hi)`` in Hz outside which the PSD is zero.
    """

    white: float | None = None
    table_f_hz: np.ndarray | None = None
    table_psd: np.ndarray | None = None
    factor: float = 1.0
    band_hz: tuple | None = None

    def beyond_table(self, f_hz: np.ndarray) -> np.ndarray:
        """The PSD without extrapolation: zero above the last tabulated frequency (unit^2/Hz)."""
        out = self(f_hz)
        if self.table_f_hz is not None:
            out = np.where(np.asarray(f_hz) <= self.table_f_hz[-1] * (1 + 1e-12), out, 0.0)
        return out

    def __call__(self, f_hz: np.ndarray) -> np.ndarray:
        """Evaluate the PSD in unit^2/Hz at ``f_hz`` (Hz)."""
        f_hz = np.asarray(f_hz, dtype=float)
        if self.white is not None:
            out = np.full(f_hz.shape, self.white * self.factor)
        else:
            # log-log interpolation; a table with zeros (a Welch estimate) is interpolated linearly
            if np.all(self.table_psd > 0):
                # below the table the first value is held (also at f = 0, where a folded spectrum can land)
                lf = np.log(np.maximum(f_hz, self.table_f_hz[0]))
                out = self.factor * np.exp(np.interp(lf, np.log(self.table_f_hz), np.log(self.table_psd)))
            else:
                out = self.factor * np.interp(f_hz, self.table_f_hz, self.table_psd)
        if self.band_hz is not None:
            out = np.where((f_hz >= self.band_hz[0]) & (f_hz <= self.band_hz[1]), out, 0.0)
        return out


def welch(x: np.ndarray, fs: float, nperseg: int | None = None, detrend: str = "constant",
          axis: int = -1) -> tuple[np.ndarray, ...]:
    """One-sided Welch PSD of a record, Hann window, 50 % overlap, density scaling.

    ``scaling="density"`` divides by the window's noise-power bandwidth, so
    that ``int P df`` equals the record's variance (the window correction).

    Parameters
    ----------
    x : numpy.ndarray
        Samples (unit).
    fs : float
        Sample rate in Hz.
    nperseg : int, optional
        Segment length (default: the record in 8 segments).
    detrend : {"constant", "linear"}
        Detrending per segment.
    axis : int
        The time axis of a 2-D ``x`` (``0``: one record per column, all in one call).

    Returns
    -------
    f, P : numpy.ndarray
        Frequencies in Hz (without 0) and PSD in unit^2/Hz (for ``axis=0`` one column per record).
    """
    size = x.shape[axis]
    n = min(nperseg or max(16, size // 8), size)
    import scipy.signal  # here: its import takes 2 s, and only a PSD from a time series needs it

    f, P = scipy.signal.welch(x, fs=fs, window="hann", nperseg=n, noverlap=n // 2, detrend=detrend,
                              scaling="density", axis=axis)
    return f[1:], (P[1:] if axis == 0 else P[..., 1:])
