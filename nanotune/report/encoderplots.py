"""Figures of an encoder fit: the Lissajous figure raw and corrected, and the periodic error."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.report.figures import grid, subplots


def plot_lissajous(A: np.ndarray, B: np.ndarray, fit) -> Figure:
    """Raw signals with the fitted ellipse, and the corrected unit circle.

    Parameters
    ----------
    A, B : numpy.ndarray
        Signal samples.
    fit : HeydemannFit
        The fit.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (a1, a2) = subplots(1, 2, figsize=(10, 4.8))
    step = max(A.size // 4000, 1)
    a1.plot(A[::step], B[::step], ".", ms=1.5, color="0.5", label="samples")
    t = np.linspace(0, 2 * np.pi, 400)
    v = fit.values
    a1.plot(v["a"] * np.cos(t) + v["offset_a"], v["b"] * np.sin(t + v["phase_rad"]) + v["offset_b"], "r",
            label="fitted ellipse")
    a1.set_title("raw A/B")
    phi = fit.phase(A, B)
    a2.plot(np.cos(phi[::step]), np.sin(phi[::step]), ".", ms=1.5, color="tab:blue", label="corrected")
    a2.plot(np.cos(t), np.sin(t), "k", lw=0.8, label="unit circle")
    a2.set_title("corrected")
    for ax in (a1, a2):
        ax.set_aspect("equal")
        grid(ax)
        ax.legend(fontsize=8)
    return fig


def plot_periodic_error(position_m: np.ndarray, before_m: np.ndarray, after_m: np.ndarray | None) -> Figure:
    """Periodic interpolation error against position, before and after correction.

    Parameters
    ----------
    position_m : numpy.ndarray
        Position of each sample (m).
    before_m, after_m : numpy.ndarray
        The error without and with correction (m); ``after_m`` may be ``None``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, ax = subplots(figsize=(9, 4))
    step = max(position_m.size // 5000, 1)
    ax.plot(position_m[::step] * 1e6, before_m[::step] * 1e9, lw=0.7, label="uncorrected")
    if after_m is not None:
        ax.plot(position_m[::step] * 1e6, after_m[::step] * 1e9, lw=0.7, label="corrected")
    ax.set_xlabel("position [µm]")
    ax.set_ylabel("periodic error [nm]")
    grid(ax)
    ax.legend(fontsize=8)
    return fig
