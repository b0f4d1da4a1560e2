"""The sweep's scatter plot: rms against f3dB per job, coloured by pass/fail."""

from __future__ import annotations

from matplotlib.figure import Figure

from nanotune.report.figures import grid, subplots


def plot_scatter(rows: list[dict], command: str) -> Figure:
    """Rms (nm) against f3dB (Hz) across jobs (one point per controller for a budget sweep).

    Parameters
    ----------
    rows : list of dict
        Summary rows.
    command : str
        ``budget`` or ``optimize``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, ax = subplots(figsize=(7, 4.5))
    pts = {"ok": [], "failed": []}
    for r in rows:
        m = r.get("metrics", {})
        key = "ok" if r["status"] == "ok" else "failed"
        swept = ", ".join(f"{k.split('.')[-1]}={v:g}" if isinstance(v, (int, float)) else f"{k.split('.')[-1]}={v}"
                          for k, v in (r.get("overrides") or {}).items())
        if command == "optimize":
            if m.get("f3db_hz") is not None and m.get("rms_m_total") is not None:
                pts[key].append((m["f3db_hz"], m["rms_m_total"] * 1e9, swept or r["job"]))
        else:
            for k, v in m.items():
                if k.endswith(".f3db_hz") and v is not None:
                    rms = m.get(k.replace(".f3db_hz", ".rms_m_total"))
                    if rms is not None:
                        pts[key].append((v, rms * 1e9, f"{k.split('.')[0]}: {swept}" if swept else r["job"]))
    for key, color in (("ok", "tab:green"), ("failed", "tab:red")):
        if pts[key]:
            x, y, labels = zip(*pts[key], strict=True)
            ax.scatter(x, y, c=color, label=f"{key} ({len(x)})", s=25)
            for xi, yi, lab in zip(x, y, labels, strict=True):  # each point labelled with its swept values
                ax.annotate(lab, (xi, yi), fontsize=6, xytext=(3, 3), textcoords="offset points", color="0.3")
    ax.set_xlabel("f3dB [Hz]")
    ax.set_ylabel("total rms position error [nm]")
    ax.set_yscale("log")
    grid(ax)
    ax.legend()
    ax.set_title("sweep: rms against bandwidth")
    return fig
