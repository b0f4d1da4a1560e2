"""Dynamic error budget (Pechgraber et al., eq. 25-27).

``PSD_x,src(f) = |S_src(j 2 pi f)|^2 PSD_src(f)`` (25); the total is the sum
over uncorrelated sources (26); ``x_rms = sqrt(int_f1^f2 PSD_x,tot df)`` (27),
integrated by the trapezoidal rule on the analysis grid (which contains
``f1`` and ``f2`` exactly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.analysis.loop import ClosedLoop
from nanotune.noise.psd import band_mask
from nanotune.noise.sources import NoiseSource


@dataclass(frozen=True)
class Budget:
    """Position-error budget of one controller.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies in Hz of the integration band ``[f1, f2]``.
    psd_x : dict
        Position-error PSD per source in m^2/Hz (eq. 25) and ``"total"`` (26).
    cumulative : dict
        Cumulative PSD per source and total in m^2, from ``f1``.
    rms_m : dict
        rms per source and ``"total"`` in m (eq. 27).
    """

    f_hz: np.ndarray
    psd_x: dict
    cumulative: dict
    rms_m: dict


def cumulative_trapezoid(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cumulative trapezoidal integral starting at 0, same length as ``x``.

    Parameters
    ----------
    y, x : numpy.ndarray
        Integrand and abscissa.

    Returns
    -------
    numpy.ndarray
        ``int_{x0}^{x_k} y dx`` for every ``k``.
    """
    out = np.zeros_like(y, dtype=float)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(x))
    return out


def error_budget(cl: ClosedLoop, sources: tuple[NoiseSource, ...], f1: float, f2: float,
                 psd_values: dict | None = None, control: bool = False) -> Budget:
    """Evaluate the dynamic error budget of a closed loop.

    Parameters
    ----------
    cl : ClosedLoop
        Closed-loop responses on the analysis grid.
    sources : tuple of NoiseSource
        Uncorrelated noise sources.
    f1, f2 : float
        Integration band in Hz.
    psd_values : dict, optional
        Precomputed source PSDs on ``cl.f_hz`` by source name (saves time).
    control : bool
        Budget of the control error (Okyay eq. 9) instead of the actual error (eq. 10).

    Returns
    -------
    Budget
        PSDs, cumulative PSDs and rms values.
    """
    m = band_mask(cl.f_hz, f1, f2)
    f = cl.f_hz[m]
    psd_x, cum, rms = {}, {}, {}
    total = np.zeros(f.size)
    steps = np.zeros(f.size)
    sens = cl.sens_control if control else cl.sens
    for src in sources:
        d = psd_values[src.name][m] if psd_values is not None else src.psd(f)
        p = np.abs(sens[src.location][m]) ** 2 * d
        psd_x[src.name] = p
        cum[src.name] = cumulative_trapezoid(p, f)
        if src.lines:  # spectral lines: exact powers |S(j 2 pi f_h)|^2 A_h^2 / 2, steps of the cumulative PSD
            step = line_steps(f, np.abs(sens[src.location][m]), src.lines)
            cum[src.name] = cum[src.name] + step
            steps = steps + step
        rms[src.name] = float(np.sqrt(cum[src.name][-1])) if f.size else 0.0
        total = total + p
    psd_x["total"] = total
    cum["total"] = cumulative_trapezoid(total, f) + steps
    rms["total"] = float(np.sqrt(cum["total"][-1])) if f.size else 0.0
    return Budget(f, psd_x, cum, rms)


def line_steps(f_hz: np.ndarray, sens_mag: np.ndarray, lines: tuple) -> np.ndarray:
    """The cumulative power (unit^2) of spectral lines on a grid that contains their frequencies.

    Parameters
    ----------
    f_hz : numpy.ndarray
        The band's grid in Hz (it holds every line frequency inside the band exactly).
    sens_mag : numpy.ndarray
        ``|S|`` of the lines' location on that grid.
    lines : tuple
        ``((f_hz, amplitude), ...)``.

    Returns
    -------
    numpy.ndarray
        From each line's frequency on, its power ``|S(f_h)|^2 A_h^2 / 2`` added (lines outside the band: none).
    """
    out = np.zeros(f_hz.size)
    for j, amp in line_indices(f_hz, lines):
        out[j:] += 0.5 * amp**2 * sens_mag[j] ** 2
    return out


def line_indices(f_hz: np.ndarray, lines: tuple) -> list[tuple[int, float]]:
    """The grid index and amplitude of each spectral line inside the band ``f_hz`` (Hz)."""
    out = []
    for fl, amp in lines:
        if f_hz.size == 0 or not f_hz[0] * (1 - 1e-12) <= fl <= f_hz[-1] * (1 + 1e-12):
            continue
        out.append((int(np.argmin(np.abs(f_hz - fl))), float(amp)))
    return out
