"""Figures of the tracking simulation (Eielsen et al., Fig. 13), from :class:`TrackingRun` objects only."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.report.figures import grid, subplots


def plot_transient(runs: dict) -> Figure:
    """Reference, position and actual error over the whole run (the transient and the convergence).

    Parameters
    ----------
    runs : dict
        :class:`~nanotune.simulate.tracking.TrackingRun` per controller.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (µm against ms).
    """
    fig, (a1, a2) = subplots(2, 1, figsize=(9, 6), sharex=True)
    first = next(iter(runs.values()))
    a1.plot(first.t * 1e3, first.r * 1e6, color="0.6", lw=1.0, label="reference r")
    for name, r in runs.items():
        a1.plot(r.t * 1e3, r.x * 1e6, lw=0.8, label=f"{name}: x")
        a2.plot(r.t * 1e3, r.error * 1e6, lw=0.8, label=f"{name}: r - x")
    a1.set_ylabel("position [µm]")
    a2.set_ylabel("error [µm]")
    a2.set_xlabel("time [ms]")
    for ax in (a1, a2):
        grid(ax)
        ax.legend(fontsize=8)
    return fig


def plot_steady_state(runs: dict, V_s: float | None) -> Figure:
    """The last period: actual (and measured) error and the control signal against ``+-V_s``.

    Parameters
    ----------
    runs : dict
        :class:`~nanotune.simulate.tracking.TrackingRun` per controller.
    V_s : float or None
        Actuator limit, V.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (a1, a2) = subplots(2, 1, figsize=(9, 6), sharex=True)
    for name, r in runs.items():
        n = int(np.ceil(r.samples_per_period))
        t = (r.t[-n:] - r.t[-n]) * 1e3
        a1.plot(t, r.error[-n:] * 1e6, label=f"{name}: r - x (ME {r.figures['me_rel'] * 100:.3g} %)")
        if r.measured is not None:
            a1.plot(t, r.measured[-n:] * 1e6, ls="--", label=f"{name}: W_a (r - x)")
        a2.plot(t, r.u[-n:], label=name)
    if V_s is not None:
        for v in (V_s, -V_s):
            a2.axhline(v, color="r", ls=":", lw=0.8)
    a1.set_ylabel("steady-state error [µm]")
    a2.set_ylabel("control u [V]")
    a2.set_xlabel("time in the last period [ms]")
    for ax in (a1, a2):
        grid(ax)
        ax.legend(fontsize=8)
    return fig


def plot_error_psd(runs: dict, f_p: float, Ts: float) -> Figure:
    """PSD of the steady-state actual error (the last half of the run), odd harmonics marked.

    Parameters
    ----------
    runs : dict
        :class:`~nanotune.simulate.tracking.TrackingRun` per controller.
    f_p : float
        Fundamental frequency, Hz.
    Ts : float
        Sample time, s.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (m²/Hz against Hz).
    """
    fig, ax = subplots(1, 1, figsize=(9, 4.5))
    for name, r in runs.items():
        n_per = int(round(r.samples_per_period))
        k = max(int(r.t.size / n_per) // 2, 1) * n_per
        e = r.error[-k:]
        win = np.hanning(e.size)
        spec = np.fft.rfft(e * win)
        f = np.fft.rfftfreq(e.size, Ts)
        psd = 2 * Ts * np.abs(spec) ** 2 / np.sum(win ** 2)
        ax.loglog(f[1:], psd[1:], lw=0.8, label=name)
    for h in range(1, 40, 2):
        ax.axvline(h * f_p, color="0.85", lw=0.6, zorder=0)
    ax.set_xlabel("frequency [Hz] (odd harmonics of f_p marked)")
    ax.set_ylabel("PSD of r - x [m²/Hz]")
    grid(ax)
    ax.legend(fontsize=8)
    return fig
