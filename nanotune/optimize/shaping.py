"""The loop-shaping targets: the open loop's crossover and its level over the plant's resonances.

- ``crossover_hz``: the first fall of ``|L|`` through 1 (0 dB), interpolated linearly in log f and dB
  between grid points (:func:`~nanotune.analysis.crossings.first_crossing`), so that it is continuous
  in the parameters; its slope by the implicit-function theorem on that interpolant;
- ``notch_depth_db``: the largest ``20 log10 |L|`` over the resonance windows, each window's peak
  interpolated by a parabola in log f (its slope by the envelope theorem,
  :func:`~nanotune.analysis.crossings.peak_weights`).

The windows are the plant's (:func:`~nanotune.pipeline.curves.resonance_windows`), fixed for a run.
"""

from __future__ import annotations

import numpy as np

from nanotune.analysis import crossings
from nanotune.optimize.gradient import LoopAdjoint


def window_indices(f_hz: np.ndarray, windows: list[tuple[float, float]]) -> list[np.ndarray]:
    """The grid indices inside each window ``(f_lo, f_hi)`` (Hz) that holds at least one point.

    Parameters
    ----------
    f_hz : numpy.ndarray
        The grid, Hz.
    windows : list of (float, float)
        Frequency windows, Hz.

    Returns
    -------
    list of numpy.ndarray
        Index arrays, one per non-empty window.
    """
    out = []
    for lo, hi in windows:
        idx = np.nonzero((f_hz >= lo) & (f_hz <= hi))[0]
        if idx.size:
            out.append(idx)
    return out


def nan_low(v: float) -> float:
    """Order of a crossover among several (``min(..., key=nan_low)``): a missing one (``nan``) is the worst."""
    return v if np.isfinite(v) else -np.inf


def crossover_hz(f_hz: np.ndarray, loop: np.ndarray) -> float:
    """The first fall of ``|L|`` through 0 dB, Hz (``nan`` if none on the grid).

    Examples
    --------
    >>> f = np.logspace(0, 2, 200)
    >>> round(crossover_hz(f, 10 / (1j * f)), 6)  # |L| = 10/f falls through 1 at 10 Hz
    10.0
    """
    return crossings.first_crossing(f_hz, crossings.db(loop), 0.0, falling=True)


def add_crossover(adj: LoopAdjoint | None, f_hz: np.ndarray, loop: np.ndarray, c: float = 1.0) -> float:
    """The crossover (Hz), recording ``c`` times its slope in ``adj`` (``None``: the value only)."""
    fc, i, w = crossings.first_crossing_weights(f_hz, crossings.db(loop), 0.0, True)
    if adj is not None and i >= 0:
        adj.add_db("L", loop, slice(i, i + 2), c * w)
    return fc


def add_notch_depth(adj: LoopAdjoint | None, f_hz: np.ndarray, loop: np.ndarray, idx: list[np.ndarray],
                    c: float = 1.0) -> float:
    """The largest ``|L|`` over the windows, dB, recording ``c`` times its slope (``-inf`` without a window).

    Parameters
    ----------
    adj : LoopAdjoint or None
        Where the slope is recorded (``None``: the value only).
    f_hz : numpy.ndarray
        The grid, Hz.
    loop : numpy.ndarray
        ``L`` there.
    idx : list of numpy.ndarray
        :func:`window_indices` of the resonance windows.
    c : float
        Factor of the recorded figure.

    Returns
    -------
    float
        The peak, dB.
    """
    best = None
    db = crossings.db(loop)
    for ix in idx:
        pk, _, i, w = crossings.peak_weights(f_hz[ix], db[ix])
        if best is None or pk > best[0]:
            best = (pk, ix, i, w)
    if best is None:
        return float("-inf")
    pk, ix, i, w = best
    if adj is not None:
        sel = ix[i - 1:i + 2] if w.size == 3 else ix[i:i + 1]
        adj.add_db("L", loop, sel, c * w)
    return float(pk)


__all__ = ["add_crossover", "add_notch_depth", "crossover_hz", "nan_low", "window_indices"]
