"""Figures of a measurement: the estimated FRFs with their coherence."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.report.figures import grid, subplots


def plot_frf(estimates: dict, input_name: str) -> Figure:
    """Bode plot of each estimated FRF, with its coherence (and its 1-sigma band where known).

    Parameters
    ----------
    estimates : dict
        Output name -> :class:`~nanotune.measure.estimate.FrfEstimate`.
    input_name : str
        The input signal's name.

    Returns
    -------
    matplotlib.figure.Figure
        Magnitude, phase and coherence against frequency.
    """
    fig, axes = subplots(3, 1, figsize=(7.5, 7.5), sharex=True, height_ratios=(2, 1.3, 1))
    for k, (name, e) in enumerate(estimates.items()):
        c = f"C{k}"
        mag = np.abs(e.H)
        axes[0].loglog(e.f_hz, mag, color=c, lw=1.2, label=f"{name} / {input_name} ({e.method})")
        if e.std is not None:
            axes[0].fill_between(e.f_hz, np.maximum(mag - e.std, mag * 1e-3), mag + e.std, color=c, alpha=0.25, lw=0)
        axes[1].semilogx(e.f_hz, np.degrees(np.unwrap(np.angle(e.H))), color=c, lw=1.2)
        axes[2].semilogx(e.f_hz, e.coherence, color=c, lw=1.0)
    axes[0].set_ylabel("|H| [output/input]")
    axes[0].legend(fontsize=8)
    axes[1].set_ylabel("phase [deg]")
    axes[2].set_ylabel("coherence")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_xlabel("frequency [Hz]")
    for ax in axes:
        grid(ax)
    return fig
