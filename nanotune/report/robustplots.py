"""Histograms of a Monte-Carlo robustness run, and a controller on several measured FRFs."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.report.figures import grid, subplots


def plot_histograms(r) -> Figure:
    """Histograms of f3dB, ||S||, ||T|| and total rms over the stable samples.

    Parameters
    ----------
    r : RobustResult
        The Monte-Carlo run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    res = [x for x in r.results if x["stable"]]
    items = (("f3db_hz", "f3dB [Hz]", 1.0), ("s_peak_db", "‖S‖∞ [dB]", 1.0), ("t_peak_db", "‖T‖∞ [dB]", 1.0),
             ("rms_m_total", "total rms [nm]", 1e9))
    fig, axes = subplots(1, 4, figsize=(14, 3.2))
    for ax, (k, label, sc) in zip(axes, items, strict=True):
        v = np.array([x[k] for x in res if x.get(k) is not None and np.isfinite(x[k])]) * sc
        if v.size:
            ax.hist(v, bins=25, color="tab:blue", alpha=0.8)
        nom = (r.nominal or {}).get(k)
        if nom is not None and np.isfinite(nom):
            ax.axvline(nom * sc, color="r", lw=1.5, label="nominal")
            ax.legend(fontsize=7)
        ax.set_xlabel(label)
        grid(ax)
    axes[0].set_ylabel("samples")
    fig.suptitle(f"{r.controller}: ±{r.spread * 100:g} % on {len(r.parameters)} parameters, "
                 f"{r.samples} samples, stable {r.stable_fraction * 100:.1f} %")
    return fig


def plot_measured(r) -> Figure:
    """The loop gain and the sensitivity of one controller on each measured FRF, overlaid.

    Parameters
    ----------
    r : MeasuredComparison
        ``robust --frd``.

    Returns
    -------
    matplotlib.figure.Figure
        ``|L|`` (dB) and ``|S|`` (dB) against frequency (Hz), one line per measurement.
    """
    fig, (a1, a2) = subplots(1, 2, figsize=(12, 4))
    for f, a in r.analyses.items():
        x = a.loop.f_hz
        style = "-" if a.stable else ":"
        a1.semilogx(x, 20 * np.log10(np.maximum(np.abs(a.loop.loop), 1e-300)), style, label=f)
        a2.semilogx(x, 20 * np.log10(np.maximum(np.abs(a.loop.S), 1e-300)), style, label=f)
    a1.axhline(0.0, color="0.5", lw=0.8)
    a1.set_ylabel("|L| [dB] (loop broken at the plant input)")
    a2.set_ylabel("|S| [dB]")
    for ax in (a1, a2):
        ax.set_xlabel("frequency [Hz]")
        grid(ax)
    a1.legend(fontsize=7)
    fig.suptitle(f"{r.controller} on {len(r.analyses)} measured FRF(s): stable on {r.stable_fraction * 100:.0f} % "
                 "(dotted: not stable or unknown)")
    return fig
