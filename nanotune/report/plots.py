"""Matplotlib figures of the budget (paper Fig. 5 and Fig. 8), drawn from result objects only."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.noise.locations import SENSITIVITY_UNITS, UNITS
from nanotune.report.figures import subplots


def _db(x):
    return 20 * np.log10(np.maximum(np.abs(x), 1e-300))


def plot_sensitivities(analyses, system) -> Figure:
    """Error sensitivities of every noise location with the noise PSDs (Fig. 5).

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.
    system : System
        The analysed system (noise PSDs).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    srcs = system.sources
    n = max(len(srcs), 1)
    fig, axes = subplots(n, 1, figsize=(8, 3.2 * n), squeeze=False, sharex=True)
    for ax, src in zip(axes[:, 0], srcs, strict=True):
        for a in analyses:
            ax.semilogx(a.loop.f_hz, _db(a.loop.sens[src.location]), label=a.name)
        ax.set_ylabel(f"|S_{src.name}| [dB re {SENSITIVITY_UNITS[src.location]}]")
        ax.grid(True, which="both", alpha=0.3)
        ax2 = ax.twinx()
        ax2.loglog(system.f_hz, system.psd[src.name], color="0.4", ls="--", label=f"PSD {src.name}")
        ax2.set_ylabel(f"PSD [{UNITS[src.location]}]")
        ax.set_title(f"{src.name} ({src.location})")
        ax.legend(loc="lower left", fontsize=8)
        ax2.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.tight_layout()
    return fig


def plot_cumulative(analyses) -> Figure:
    """Cumulative PSD of the position error split by source, per controller (Fig. 8, bottom).

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    n = len(analyses)
    fig, axes = subplots(1, n, figsize=(4.5 * n, 3.8), squeeze=False, sharey=True)
    for ax, a in zip(axes[0], analyses, strict=True):
        b = a.budget
        for name, c in b.cumulative.items():
            style = dict(color="k", lw=2) if name == "total" else {}
            ax.semilogx(b.f_hz, c, label=f"{name}: {b.rms_m[name] * 1e9:.3g} nm rms", **style)
        ax.set_yscale("log")
        ax.set_title(a.name)
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0, 0].set_ylabel("cumulative PSD of position error [m$^2$]")
    fig.tight_layout()
    return fig


def plot_st(analyses, labels: list[str] | None = None) -> Figure:
    """|S| and |T| of several controllers.

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.
    labels : list of str, optional
        Legend labels (default: the controller names).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (a1, a2) = subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, a in enumerate(analyses):
        lab = labels[k] if labels else a.name
        a1.semilogx(a.loop.f_hz, _db(a.loop.T), label=f"{lab} (f3dB {a.f3db_hz:.0f} Hz)")
        a2.semilogx(a.loop.f_hz, _db(a.loop.S), label=lab)
    for ax, nm in ((a1, "|T| = |x/x_d|"), (a2, "|S| = |x/d_ext|")):
        ax.set_ylabel(f"{nm} [dB]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    a1.axhline(-3, color="0.5", ls=":")
    a1.set_ylim(-60, 10)
    a2.set_xlabel("frequency [Hz]")
    fig.tight_layout()
    return fig


def plot_convergence(history: list[dict], targets, all_starts: list | None = None,
                     limits: dict | None = None) -> Figure:
    """Cost and each normalised term ``(e_k/w_k)^2`` against iteration; constraints against their limits.

    Parameters
    ----------
    history : list of dict
        Per iteration of the best start: ``nit``, ``cost``, ``e1`` ... ``e5`` and the margin figures.
    targets : TargetsSpec
        Normalisation weights.
    all_starts : list of list of dict, optional
        Histories of every start (cost only, thin lines).
    limits : dict, optional
        Constraint limits by figure (``modulus_margin``, ``disk_margin``, ``phase_margin_deg``,
        ``gain_margin_db``): a second panel shows each figure over its limit.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    limits = limits or {}
    fig, axes = subplots(1 + bool(limits), 1, figsize=(8, 4.5 + 3.0 * bool(limits)), squeeze=False, sharex=True)
    ax = axes[0, 0]
    if all_starts:
        for h in all_starts:
            if h:
                ax.semilogy([r["nit"] for r in h], [r["cost"] for r in h], color="0.8", lw=0.8)
    it = [r["nit"] for r in history]
    ax.semilogy(it, [r["cost"] for r in history], color="k", lw=2, label="J (best start)")
    w = {"e1": targets.w1, "e2": targets.w2, "e3": targets.w3, "e4": targets.w4, "e5": targets.w5}
    names = {"e1": "e1 f3dB error", "e2": "e2 rms excess", "e3": "e3 ‖T‖∞", "e4": "e4 ‖S‖∞", "e5": "e5 |S(1 Hz)|"}
    for k in ("e1", "e2", "e3", "e4", "e5"):
        vals = [(r[k] / w[k]) ** 2 if k in r else np.nan for r in history]
        ax.semilogy(it, np.maximum(vals, 1e-12), label=f"({names[k]} / w)²")
    ax.set_ylabel("cost term [1]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if limits:
        ax2 = axes[1, 0]
        label = {"modulus_margin": "modulus margin", "disk_margin": "disk margin α",
                 "phase_margin_deg": "phase margin [deg]", "gain_margin_db": "gain margin [dB]"}
        for k, (name, lim) in enumerate(limits.items()):
            vals = [r.get(name, np.nan) / lim for r in history]
            ax2.plot(it, vals, color=f"C{k}", label=f"{label[name]} / limit {lim:g}")
        ax2.axhline(1.0, color="r", ls="--", lw=1, label="limit")
        ax2.set_ylabel("constraint / limit [1]")
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize=8)
    axes[-1, 0].set_xlabel("iteration")
    return fig
