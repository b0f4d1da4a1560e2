"""Figures of a move: the setpoint and its derivatives, and the tracking error of each controller."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.report.figures import grid, subplots

_LABELS = ("position", "velocity", "acceleration", "jerk", "snap")


def plot_trajectory(t_s: np.ndarray, x: np.ndarray, limits: tuple, unit: str = "m") -> Figure:
    """The setpoint and each derivative against time, with the limits dashed.

    Parameters
    ----------
    t_s : numpy.ndarray
        Sample times, s.
    x : numpy.ndarray
        ``(n + 1, len(t_s))``: position, velocity, acceleration, jerk (and snap), in ``unit`` per s^k.
    limits : tuple of float
        ``(v, a, j[, s])`` limits.
    unit : str
        The position unit.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per derivative, sharing the time axis.
    """
    n = x.shape[0]
    fig, axes = subplots(n, 1, figsize=(7.5, 1.6 * n + 0.8), sharex=True)
    for k, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t_s, x[k], lw=1.2, drawstyle="steps-post" if k == n - 1 else "default")
        if k:
            for s in (-1, 1):
                ax.axhline(s * limits[k - 1], color="0.5", lw=0.8, ls="--")
        ax.set_ylabel(f"{_LABELS[k]}\n[{unit}" + (f"/s^{k}]" if k > 1 else "/s]" if k else "]"))
        grid(ax)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle("move setpoint (limits dashed)")
    return fig


def plot_tracking(t_s: np.ndarray, errors: dict, cv: tuple | None, unit: str = "m", scale: float = 1e9,
                  scaled_unit: str = "nm") -> Figure:
    """The tracking error of each controller during a move, the constant-velocity part shaded.

    Parameters
    ----------
    t_s : numpy.ndarray
        Times, s.
    errors : dict
        Controller name -> error at ``t_s`` in ``unit``.
    cv : tuple or None
        ``(start, end)`` of the constant velocity, s.
    unit, scaled_unit : str
        The position unit and the unit drawn (``scale`` per ``unit``).
    scale : float
        Factor from ``unit`` to ``scaled_unit``.

    Returns
    -------
    matplotlib.figure.Figure
        Error against time.
    """
    fig, ax = subplots(1, 1, figsize=(8.0, 3.8))
    for name, e in errors.items():
        ax.plot(t_s, np.asarray(e) * scale, lw=0.9, label=name)
    if cv is not None:
        ax.axvspan(*cv, color="0.9", zorder=0, label="constant velocity")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"tracking error [{scaled_unit}]")
    ax.legend(fontsize=8)
    grid(ax)
    return fig
