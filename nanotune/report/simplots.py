"""Figures of simulations (paper Fig. 8 circles, Fig. 9, Fig. 10), from result objects only."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.config.units import Units, units_of
from nanotune.report.figures import grid, subplots
from nanotune.simulate.signal_stats import cumulative


def plot_steps(runs: dict, Ts: float, u_label: str = "u [V]", units: Units | None = None) -> Figure:
    """Step responses and control values of every controller (Fig. 9).

    Parameters
    ----------
    runs : dict
        :class:`~nanotune.simulate.noise_runs.ControllerSimulation` per controller name.
    Ts : float
        Sample time in s.
    u_label : str
        The plant's input with its unit (the actuator signal).
    units : Units, optional
        The config's units (the position's).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (the whole step window).
    """
    u = units or Units()
    fig, (a1, a2) = subplots(2, 1, figsize=(8, 6), sharex=True, layout="fixed")
    for name, r in runs.items():
        st = r.step
        t = (st.t - r.t_step) * 1e3
        a1.plot(t, st.e[:, 0] * u.small_scale, label=name)
        a2.step(t, st.u[:, 0], where="post", label=name)
    a1.set_ylabel(f"position x [{u.small}]")
    a2.set_ylabel(f"control {u_label}")
    a2.set_xlabel("time after the step [ms]")
    for ax in (a1, a2):
        grid(ax)
        ax.legend(fontsize=8)
    a1.set_xlim(-0.5, max(((r.step.t[-1] - r.t_step) * 1e3 for r in runs.values()), default=10.0))
    return fig


def plot_histograms(runs: dict, Ts: float, units: Units | None = None) -> Figure:
    """Steady-state position trace with its histogram and a Gaussian fit (Fig. 10).

    Parameters
    ----------
    runs : dict
        :class:`~nanotune.simulate.noise_runs.ControllerSimulation` per controller name.
    Ts : float
        Sample time in s.
    units : Units, optional
        The config's units (the position's).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    u = units or Units()
    n = len(runs)
    fig, axes = subplots(n, 2, figsize=(10, 2.6 * n), squeeze=False, gridspec_kw={"width_ratios": [3, 1]},
                         layout="fixed", margins={"left": 1.15, "gap_x": 0.6})
    for (name, r), (a1, a2) in zip(runs.items(), axes, strict=True):
        e = r.noise_total * u.small_scale
        show = e[: min(e.size, int(0.05 / Ts))]
        a1.plot(np.arange(show.size) * Ts * 1e3, show, lw=0.6)
        a1.set_ylabel(f"{name}\nposition error [{u.small}]")
        grid(a1)
        mu, sd = e.mean(), e.std()
        a2.set_xlabel(f"EPDF [1/{u.small}]")
        if not sd > 0:  # no noise reaches the position (a state feedback sees none of the sources)
            a2.text(0.5, 0.5, "no error", ha="center", va="center", transform=a2.transAxes)
            continue
        counts, edges = np.histogram(e, bins=80, density=True)
        a2.stairs(counts, edges, orientation="horizontal", fill=True, color="0.7")
        y = np.linspace(e.min(), e.max(), 200)
        a2.plot(np.exp(-0.5 * ((y - mu) / sd) ** 2) / (sd * np.sqrt(2 * np.pi)), y, "r",
                label=f"Gaussian, σ = {sd:.3g} {u.small}")
        a2.legend(fontsize=7)
    axes[-1, 0].set_xlabel("time [ms]")
    return fig


def plot_sim_vs_budget(runs: dict, system) -> Figure:
    """Cumulative PSD of the simulated error (circles) over the budget's prediction (lines), Fig. 8.

    Parameters
    ----------
    runs : dict
        Per controller: ``psd`` (Welch PSD per source and total) and ``analysis``.
    system : System
        Gives the band.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    n = len(runs)
    fig, axes = subplots(1, n, figsize=(4.8 * n, 4), squeeze=False, sharey=True, layout="fixed")
    for ax, (name, r) in zip(axes[0], runs.items(), strict=True):
        b = r.analysis.budget
        positive = False
        for k, (src, c) in enumerate(b.cumulative.items()):
            positive |= bool(np.any(np.asarray(c) > 0))
            col = f"C{k}"
            ax.semilogx(b.f_hz, c, color=col, label=f"budget {src}")
            f, P = r.psd[src]
            fc, cc = cumulative(f, P, system.f1_hz, system.f2_hz)
            sel = np.unique(np.round(np.logspace(0, np.log10(fc.size - 1), 40)).astype(int))
            ax.semilogx(fc[sel], cc[sel], "o", mfc="none", color=col, ms=4)
        if positive:  # a loop that sees none of the sources (a state feedback) has nothing to log-scale
            ax.set_yscale("log")
        ax.set_title(f"{name} (circles: simulation)")
        ax.set_xlabel("frequency [Hz]")
        grid(ax)
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel(f"cumulative PSD of position error [{units_of(system.config).symbol}²]")
    return fig
