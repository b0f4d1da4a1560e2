"""Figures of a measurement: the estimated FRFs with their coherence."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.frd import TRUST_COHERENCE, trusted_band, trusted_lines
from nanotune.report.figures import branch_phase_deg, grid, subplots


def trusted_mask(f_hz: np.ndarray, H: np.ndarray, coherence, std, threshold: float = TRUST_COHERENCE) -> np.ndarray:
    """The lines of an FRF's trusted band (:func:`~nanotune.analysis.measured.trusted_band`), as a mask."""
    band = trusted_band(f_hz, trusted_lines(H, coherence, std, threshold))
    mask = np.zeros(f_hz.size, dtype=bool)
    if band is not None:
        mask[band[0]:band[1] + 1] = True
    return mask


def plot_frf(estimates: dict, input_name: str) -> Figure:
    """Bode plot of each estimated FRF, with its coherence (and its 1-sigma band where known).

    The lines outside the trusted band (coherence below 0.5, ``|H|`` within two standard deviations of
    zero) are drawn grey, and the phase is unwrapped inside the band only.

    Parameters
    ----------
    estimates : dict
        Output name -> :class:`~nanotune.frd.Frf`.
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
        inside = trusted_mask(e.f_hz, e.H, e.coherence, e.std)
        ph = branch_phase_deg(e.H, inside)
        out_m, out_p = np.where(inside, np.nan, mag), np.where(inside, np.nan, ph)
        axes[0].loglog(e.f_hz, out_m, color="0.7", lw=0.8)
        axes[1].semilogx(e.f_hz, out_p, color="0.7", lw=0.8)
        axes[0].loglog(e.f_hz, np.where(inside, mag, np.nan), color=c, lw=1.2,
                       label=f"{name} / {input_name} ({e.method})")
        if e.std is not None:
            axes[0].fill_between(e.f_hz, np.maximum(mag - e.std, mag * 1e-3), mag + e.std, where=inside, color=c,
                                 alpha=0.25, lw=0)
        axes[1].semilogx(e.f_hz, np.where(inside, ph, np.nan), color=c, lw=1.2)
        axes[2].semilogx(e.f_hz, e.coherence, color=c, lw=1.0)
    axes[2].axhline(TRUST_COHERENCE, color="0.6", ls=":", lw=0.8)
    axes[0].set_ylabel("|H| [output/input]")
    axes[0].legend(fontsize=8)
    axes[1].set_ylabel("phase [deg] (grey: outside the trusted band)")
    axes[2].set_ylabel("coherence")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_xlabel("frequency [Hz]")
    for ax in axes:
        grid(ax)
    return fig
