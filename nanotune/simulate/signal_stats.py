"""Figures of simulated signals: step-response figures, band-limited rms, Welch PSD, uncertainty.

- rise time: 10 % to 90 % of the step (first crossings), s;
- overshoot: ``(max - step)/step`` in %;
- settling time: the last time the response is outside +-2 % of the step,
  measured from the step, s;
- rms over ``[f1, f2]``: the integral of the Welch PSD (Hann window,
  ``nperseg`` giving 0.25 Hz resolution or the whole record, 50 % overlap,
  ``scaling="density"`` so that the window's noise-power bandwidth is
  corrected) over the band;
- statistical uncertainty of an rms from batch means: the record in 20
  blocks, ``0.5 std(ms_b) / (mean(ms_b) sqrt(20))``.
"""

from __future__ import annotations

import numpy as np

from nanotune.deb.integrate import cumulative_trapezoid
from nanotune.noise.psd import band_mask, welch


def step_figures(t: np.ndarray, x: np.ndarray, u: np.ndarray, t_step: float, step: float) -> dict:
    """Rise time, overshoot, settling time and peak control value of a step response.

    Parameters
    ----------
    t : numpy.ndarray
        Times in s.
    x : numpy.ndarray
        Position in m.
    u : numpy.ndarray
        Control value in V.
    t_step : float
        Time of the step in s.
    step : float
        Step height in m.

    Returns
    -------
    dict
        ``rise_time_s``, ``overshoot_pct``, ``settling_time_s``, ``u_peak_v``.
    """
    m = t >= t_step
    tt, xx = t[m] - t_step, x[m] / step

    def first(level):
        i = np.nonzero(xx >= level)[0]
        if i.size == 0 or i[0] == 0:
            return float("nan")
        k = i[0]
        return float(tt[k - 1] + (level - xx[k - 1]) / (xx[k] - xx[k - 1]) * (tt[k] - tt[k - 1]))

    out = np.nonzero(np.abs(xx - 1) > 0.02)[0]
    settle = float(tt[out[-1] + 1]) if out.size and out[-1] + 1 < tt.size else float("nan")
    return {"rise_time_s": first(0.9) - first(0.1), "overshoot_pct": float(max(xx.max() - 1, 0) * 100),
            "settling_time_s": settle, "u_peak_v": float(np.max(np.abs(u)))}


def welch_psd(e: np.ndarray, fs: float, f1: float, band_hz: tuple[float, float] | None = None,
              mix: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (m^2/Hz) of a record, resolving ``f1/4``.

    Parameters
    ----------
    e : numpy.ndarray
        Signal samples (2-D: one record per column, all in one Welch call).
    fs : float
        Sample rate in Hz.
    f1 : float
        Lowest frequency of interest in Hz.
    band_hz : tuple of float, optional
        ``(f1, f2)`` in Hz: the PSD inside it only (see :func:`nanotune.noise.psd.welch`).
    mix : numpy.ndarray, optional
        The PSD of the records ``e @ mix`` (see :func:`nanotune.noise.psd.welch`).

    Returns
    -------
    f, P : numpy.ndarray
        Frequencies in Hz (without 0) and PSD in unit^2/Hz (one column per record for a 2-D ``e``).
    """
    size = e.shape[0]
    nper = int(min(size, 2 ** int(np.ceil(np.log2(4 * fs / f1)))))
    return welch(e, fs, nper, axis=0, band_hz=band_hz, mix=mix)


def band_rms(f: np.ndarray, P: np.ndarray, f1: float, f2: float) -> float:
    """Rms (unit) of a PSD over ``[f1, f2]`` Hz."""
    m = band_mask(f, f1, f2)
    return float(np.sqrt(np.trapezoid(P[m], f[m])))


def cumulative(f: np.ndarray, P: np.ndarray, f1: float, f2: float) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative PSD (unit^2) from ``f1`` to ``f2``."""
    m = band_mask(f, f1, f2)
    return f[m], cumulative_trapezoid(P[m], f[m])


def rms_uncertainty(e: np.ndarray, blocks: int = 20) -> float:
    """Relative standard uncertainty of an rms estimate from batch means (1)."""
    n = e.size // blocks
    if n < 2:
        return float("nan")
    ms = np.array([np.mean((b - b.mean()) ** 2) for b in np.split(e[: n * blocks], blocks)])
    if ms.mean() == 0:  # a source the loop does not see at all (a state feedback's position sensor)
        return 0.0
    return float(0.5 * ms.std(ddof=1) / ms.mean() / np.sqrt(blocks))
