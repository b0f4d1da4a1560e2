"""Histograms of a Monte-Carlo robustness run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_histograms(doc: dict, path: Path) -> None:
    """Histograms of f3dB, ||S||, ||T|| and total rms over the stable samples.

    Parameters
    ----------
    doc : dict
        The :func:`nanotune.robust.monte_carlo` document.
    path : pathlib.Path
        PNG file.
    """
    res = [r for r in doc["results"] if r["stable"]]
    items = (("f3db_hz", "f3dB [Hz]", 1.0), ("s_peak_db", "‖S‖∞ [dB]", 1.0), ("t_peak_db", "‖T‖∞ [dB]", 1.0),
             ("rms_m_total", "total rms [nm]", 1e9))
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.2))
    for ax, (k, label, sc) in zip(axes, items):
        v = np.array([r[k] for r in res if r.get(k) is not None and np.isfinite(r[k])]) * sc
        if v.size:
            ax.hist(v, bins=25, color="tab:blue", alpha=0.8)
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("samples")
    fig.suptitle(f"{doc['controller']}: ±{doc['spread'] * 100:g} % on {len(doc['parameters'])} parameters, "
                 f"{doc['samples']} samples, stable {doc['stable_fraction'] * 100:.1f} %")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
