"""Histograms of a Monte-Carlo robustness run."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.report.figures import subplots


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
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("samples")
    fig.suptitle(f"{r.controller}: ±{r.spread * 100:g} % on {len(r.parameters)} parameters, "
                 f"{r.samples} samples, stable {r.stable_fraction * 100:.1f} %")
    return fig
