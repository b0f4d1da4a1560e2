"""The loop beyond the analysis grid: probes below and above it where figures look for crossings and peaks.

And the closed loop at arbitrary frequencies (refinements): :func:`point_fn`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.analysis.loop import ClosedLoop, close_loop
from nanotune.design.controller import DiscreteController


def point_fn(system, ctrl: DiscreteController):
    """Closed loop at arbitrary frequencies (for refinements)."""
    def at(f_hz: np.ndarray) -> ClosedLoop:
        f_hz = np.atleast_1d(np.asarray(f_hz, dtype=float))
        G_uy, G_ur = ctrl.freqresp(f_hz)
        return close_loop(system.sampled.response(f_hz), G_uy, G_ur)
    return at


#: decades below the grid's first frequency where the loop is probed for crossings, and points per decade
LOW_DECADES, PROBES_PER_DECADE = 6, 8
#: decades above the grid's last frequency probed in the continuous domain (sampled domains: up to Nyquist)
HIGH_DECADES = 3


@dataclass(frozen=True)
class FigureCurves:
    """``T``, ``S`` and the loop gain on the figures' frequencies: the grid and the probes beyond it.

    Margins, bandwidths and peaks are found wherever they are: the loop is evaluated below the
    grid (:data:`LOW_DECADES` decades, :data:`PROBES_PER_DECADE` points each) and above it up to the
    Nyquist frequency (a sampled loop's responses repeat beyond it) or :data:`HIGH_DECADES` decades
    (continuous domain), and every crossing and peak there is bracketed and refined like one on the
    grid. The budget integrates on the grid alone.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies in Hz (the probes below, the grid, the probes above).
    T, S, loop : numpy.ndarray
        Closed-loop responses there (1).
    grid : slice
        Where the grid lies in the arrays.
    """

    f_hz: np.ndarray
    T: np.ndarray
    S: np.ndarray
    loop: np.ndarray
    grid: slice


def probe_frequencies(system) -> tuple[np.ndarray, np.ndarray]:
    """The frequencies (Hz) below and above the grid where the figures look for crossings and peaks.

    Below: :data:`LOW_DECADES` decades at :data:`PROBES_PER_DECADE` points each. Above: up to the
    Nyquist frequency in a sampled domain (the responses repeat beyond it), :data:`HIGH_DECADES`
    decades in the continuous one; none when the grid reaches that far.

    Parameters
    ----------
    system : System
        The system (its grid and domain).

    Returns
    -------
    low, high : numpy.ndarray
        Ascending frequencies in Hz.
    """
    f = system.f_hz
    lo = np.logspace(np.log10(f[0]) - LOW_DECADES, np.log10(f[0]), LOW_DECADES * PROBES_PER_DECADE + 1)[:-1]
    top = f[-1] * 10.0 ** HIGH_DECADES if system.sampled.continuous else system.config.f_nyquist_hz * (1 - 1e-6)
    n_hi = int(np.ceil(np.log10(top / f[-1]) * PROBES_PER_DECADE)) if top > f[-1] * (1 + 1e-9) else 0
    hi = np.logspace(np.log10(f[-1]), np.log10(top), n_hi + 1)[1:] if n_hi else np.zeros(0)
    return lo, hi


def figure_curves(system, ctrl: DiscreteController, cl: ClosedLoop) -> FigureCurves:
    """The closed loop on the grid extended by probes below and above it (see :class:`FigureCurves`).

    Parameters
    ----------
    system : System
        Controller-independent part.
    ctrl : DiscreteController
        The controller.
    cl : ClosedLoop
        The closed loop on the grid.

    Returns
    -------
    FigureCurves
        The curves.
    """
    f = system.f_hz
    lo, hi = probe_frequencies(system)
    ext = point_fn(system, ctrl)(np.concatenate([lo, hi]))
    k = lo.size

    def cat(a, b):
        return np.concatenate([b[:k], a, b[k:]])

    return FigureCurves(np.concatenate([lo, f, hi]), cat(cl.T, ext.T), cat(cl.S, ext.S), cat(cl.loop, ext.loop),
                        slice(k, k + f.size))
