"""One-sided PSD models: white, tabulated (log-log interpolated), aliasing factor (eq. 23)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UNITS = {
    "current_sensor": "A^2/Hz",
    "position_sensor": "m^2/Hz",
    "output_disturbance": "m^2/Hz",
    "input_voltage": "V^2/Hz",
}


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
    """

    white: float | None = None
    table_f_hz: np.ndarray | None = None
    table_psd: np.ndarray | None = None
    factor: float = 1.0

    def __call__(self, f_hz: np.ndarray) -> np.ndarray:
        """Evaluate the PSD in unit^2/Hz at ``f_hz`` (Hz)."""
        f_hz = np.asarray(f_hz, dtype=float)
        if self.white is not None:
            return np.full(f_hz.shape, self.white * self.factor)
        lf = np.log(self.table_f_hz)
        lp = np.log(self.table_psd)
        return self.factor * np.exp(np.interp(np.log(f_hz), lf, lp))
