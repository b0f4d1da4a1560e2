"""Figures of a fit: measured FRF against each model and the start, residuals, correlation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from nanotune.fit.problem import OUTPUT, UNITS
from nanotune.report.figures import branch_phase_deg, grid, subplots


def _by_measurement(problem):
    k = 0
    for m in problem.meas:
        n = m.frf.f_hz.size
        yield m, slice(k, k + n)
        k += n


def plot_frf_fits(problems: dict, results: dict) -> Figure:
    """Magnitude and phase of each measurement with every fitted model and the start.

    Parameters
    ----------
    problems, results : dict
        Fit problems and results by model name.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    first = next(iter(problems.values()))
    nm = len(first.meas)
    has_coh = any(m.frf.coherence is not None for m in first.meas)
    rows = 3 if has_coh else 2
    fig, axes = subplots(rows, nm, figsize=(6.5 * nm, 2.8 * rows + 1), squeeze=False, sharex="col")
    for j, (m, sl) in enumerate(_by_measurement(first)):
        f = m.frf.f_hz
        ax_m, ax_p = axes[0, j], axes[1, j]
        ax_m.semilogx(f, 20 * np.log10(np.abs(m.frf.H)), ".", ms=2, color="0.3", label="measured")
        meas_ph = branch_phase_deg(m.frf.H)
        ax_p.semilogx(f, meas_ph, ".", ms=2, color="0.3")
        H0 = first.model_response(first.x0)[sl]
        ax_m.semilogx(f, 20 * np.log10(np.abs(H0)), ":", color="0.6", label="start")
        ax_p.semilogx(f, branch_phase_deg(H0, like=meas_ph), ":", color="0.6")
        for name, p in problems.items():  # each model on the measurement's phase branch
            H = p.model_response(results[name].x)[sl]
            ax_m.semilogx(f, 20 * np.log10(np.abs(H)), label=f"{name} ({results[name].residual_rms_db:.2f} dB rms)")
            ax_p.semilogx(f, branch_phase_deg(H, like=meas_ph))
        ax_m.set_title(f"{m.transfer}  ({Path(m.frf.file).name})")
        ax_m.set_ylabel(f"|H| [dB re 1 {UNITS[m.transfer]}]")
        ax_p.set_ylabel("phase [deg]")
        ax_m.legend(fontsize=7)
        for ax in (ax_m, ax_p):
            grid(ax)
        if has_coh:
            ax_c = axes[2, j]
            if m.frf.coherence is not None:
                ax_c.semilogx(f, m.frf.coherence, color="tab:green")
            ax_c.set_ylabel("coherence [1]")
            ax_c.set_ylim(0, 1.05)
            grid(ax_c)
        axes[-1, j].set_xlabel("frequency [Hz]")
    return fig


def plot_residuals(problems: dict, results: dict) -> Figure:
    """Magnitude (dB) and phase (deg) residuals of each model, per measurement.

    Parameters
    ----------
    problems, results : dict
        Fit problems and results by model name.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    first = next(iter(problems.values()))
    nm = len(first.meas)
    fig, axes = subplots(2, nm, figsize=(6.5 * nm, 5), squeeze=False, sharex="col")
    for name, p in problems.items():
        r = np.log(p.model_response(results[name].x) / p.H)
        for j, (m, sl) in enumerate(_by_measurement(p)):
            axes[0, j].semilogx(m.frf.f_hz, 20 / np.log(10) * r.real[sl], lw=0.8, label=name)
            axes[1, j].semilogx(m.frf.f_hz, np.degrees(r.imag[sl]), lw=0.8)
    for j, m in enumerate(first.meas):
        axes[0, j].set_title(m.transfer)
        axes[0, j].set_ylabel("magnitude error [dB]")
        axes[1, j].set_ylabel("phase error [deg]")
        axes[1, j].set_xlabel("frequency [Hz]")
        axes[0, j].legend(fontsize=7)
        for ax in axes[:, j]:
            grid(ax)
    return fig


def plot_correlation(result) -> Figure:
    """Heat map of the parameter correlation matrix (log parameters).

    Parameters
    ----------
    result : FitResult
        The fit.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    c = result.identifiability["correlation"]
    M = np.array(c["matrix"])
    names = c["names"]
    fig, ax = subplots(figsize=(1 + 0.6 * len(names), 0.8 + 0.6 * len(names)))
    im = ax.imshow(M, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
    ax.set_yticks(range(len(names)), names)
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(j, i, f"{M[i, j]:.2f}", ha="center", va="center", fontsize=7)
    fig.colorbar(im, ax=ax, label="correlation [1]")
    ax.set_title("parameter correlation")
    return fig


__all__ = ["OUTPUT", "plot_correlation", "plot_frf_fits", "plot_residuals"]
