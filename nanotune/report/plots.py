"""Matplotlib figures of the budget (paper Fig. 5 and Fig. 8), drawn from result objects only."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from nanotune.config.units import units_of
from nanotune.noise.locations import SENSITIVITY_UNITS, UNITS
from nanotune.report.figures import grid, subplots


def _db(x):
    return 20 * np.log10(np.maximum(np.abs(x), 1e-300))


def _clip_db(ax, curves: list, span_db: float = 120.0) -> None:
    """y-limits from the data that matters: the highest curve point down to ``span_db`` below it."""
    top = max((float(np.max(c)) for c in curves if np.size(c)), default=0.0)
    ax.set_ylim(top - span_db, top + 10.0)


def plot_sensitivities(analyses, system) -> Figure:
    """Error sensitivity of every noise location (left) and the source's PSD (right), per source (Fig. 5).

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
    units = units_of(system.config)
    n = max(len(srcs), 1)
    fig, axes = subplots(n, 2, figsize=(12, 3.0 * n), squeeze=False, sharex=True, layout="fixed")
    for row, src in enumerate(srcs):
        ax, ax2 = axes[row]
        curves = []
        for a in analyses:
            y = _db(a.loop.sens[src.location])
            curves.append(y)
            ax.semilogx(a.loop.f_hz, y, label=a.name)
        for fl, _ in src.lines:
            ax.axvline(fl, color="r", ls=":", lw=0.8)
        _clip_db(ax, curves)
        ax.set_ylabel(f"|S| [dB re {units.translate(SENSITIVITY_UNITS[src.location])}]")
        ax.set_title(f"{src.name} ({src.location}): error sensitivity")
        ax.legend(loc="lower left", fontsize=8)
        psd = system.psd[src.name]
        pos = psd > 0
        if np.any(pos):
            ax2.loglog(system.f_hz[pos], psd[pos], color="0.3")
        for fl, amp in src.lines:
            ax2.axvline(fl, color="r", ls=":", lw=0.8,
                        label=f"line {fl:g} Hz, {amp * units.small_scale:.3g} {units.small}")
        if src.lines:
            ax2.legend(fontsize=7)
        ax2.set_ylabel(f"PSD [{units.translate(UNITS[src.location])}]")
        ax2.set_title(f"{src.name}: one-sided PSD")
        for x in (ax, ax2):
            grid(x)
    for x in axes[-1]:
        x.set_xlabel("frequency [Hz]")
    return fig


#: margin labels closer than this in log10 f stack above each other (up to LABEL_LEVELS lines) instead of
#: overprinting; each loop labels its LABELS_PER_LOOP crossings of each kind nearest -1 (every one is in budget.json)
LABEL_SPAN_DECADES, LABEL_LEVELS, LABELS_PER_LOOP = 0.45, 3, 3


def _stacked_labels(ax, y: float, labels: list) -> None:
    """Annotate ``(f, text, colour)`` at height ``y``; a label within LABEL_SPAN_DECADES of the last goes a line up."""
    last, level = -np.inf, 0
    for f, text, col in sorted(labels):
        level = level + 1 if np.log10(f) - last < LABEL_SPAN_DECADES else 0
        if level == 0:
            last = np.log10(f)
        if level < LABEL_LEVELS:
            ax.annotate(text, (f, y), fontsize=7, color=col, xytext=(3, 4 + 9 * level), textcoords="offset points")


def plot_loop_bode(analyses) -> Figure:
    """|L| and unwrapped phase of the loop broken at the plant input, every crossing marked with its margin.

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (a1, a2) = subplots(2, 1, figsize=(9, 6.5), sharex=True, layout="fixed")
    labels: dict = {}  # (axis, height) -> [(f, text, colour)]
    branches = {-180.0}
    for k, a in enumerate(analyses):
        f, L = a.loop.f_hz, a.loop.loop
        col = f"C{k}"
        phase = np.degrees(np.unwrap(np.angle(L)))
        a1.semilogx(f, _db(L), color=col, label=a.name)
        a2.semilogx(f, phase, color=col)
        # the labels: per controller and kind the LABELS_PER_LOOP crossings nearest -1 (a repetitive loop has dozens)
        near = {kind: {id(m) for m in sorted((m for m in a.margins if m["type"] == kind),
                                              key=lambda m, key=key: abs(m[key]))[:LABELS_PER_LOOP]}
                for kind, key in (("phase_margin", "margin_deg"), ("gain_margin", "margin_db"))}
        for m in a.margins:
            pm = m["type"] == "phase_margin"
            if pm:
                y = 0.0
            else:  # on the curve's own branch: -180 deg + 360 k where the unwrapped phase crosses it
                p = float(np.interp(np.log(m["frequency_hz"]), np.log(f), phase))
                y = -180.0 + 360.0 * round((p + 180.0) / 360.0)
                branches.add(y)
            (a1 if pm else a2).plot(m["frequency_hz"], y, "o" if pm else "s", color=col, ms=4)
            if id(m) in near[m["type"]]:
                text = f"PM {m['margin_deg']:.1f}°" if pm else f"GM {m['margin_db']:.1f} dB"
                labels.setdefault((0 if pm else 1, y), []).append((m["frequency_hz"], text, col))
    for (ax, y), items in labels.items():
        _stacked_labels((a1, a2)[ax], y, items)
    a1.axhline(0.0, color="0.5", lw=0.8)
    for y in sorted(branches):
        a2.axhline(y, color="0.5", lw=0.8)
    top = max(float(np.max(_db(a.loop.loop))) for a in analyses)
    a1.set_ylim(-80.0, min(max(top, 20.0), 100.0) + 10.0)  # the crossover region always in view
    a1.set_ylabel("|L| [dB]")
    a2.set_ylabel("∠L [deg], unwrapped")
    lo, hi = a2.get_ylim()
    low = min(min(branches) - 90.0, -270.0)  # every marked branch in view; a delay's unwrapped phase would hide them
    a2.set_ylim(max(lo, low, -1260.0), min(hi, 360.0))
    a2.set_xlabel("frequency [Hz]")
    a1.set_title("loop broken at the plant input")
    for x in (a1, a2):
        grid(x)
    a1.legend(fontsize=8)
    return fig


def plot_nyquist(analyses) -> Figure:
    """The loop gain L in the complex plane with the unit circle, -1 and the modulus-margin circle.

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (zoomed to |L| <= 3 around the critical point).
    """
    fig, ax = subplots(figsize=(7, 7), layout="fixed")
    t = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(t), np.sin(t), color="0.6", lw=0.8, label="unit circle")
    ax.plot(-1, 0, "r+", ms=12, mew=2, label="critical point -1")
    for k, a in enumerate(analyses):
        L = a.loop.loop
        col = f"C{k}"
        ax.plot(L.real, L.imag, color=col, label=f"{a.name} (modulus margin {a.modulus_margin:.3f})")
        ax.plot(L.real, -L.imag, color=col, lw=0.6, ls="--")
        mm = a.modulus_margin
        if np.isfinite(mm):
            ax.plot(-1 + mm * np.cos(t), mm * np.sin(t), color=col, lw=0.8, ls=":")
    ax.set_xlim(-3, 3)
    ax.set_ylim(-3, 3)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    grid(ax)
    ax.legend(fontsize=8, loc="upper right")
    return fig


def plot_error_psd(analyses) -> Figure:
    """The position-error PSD per source and total, the quantity the budget integrates (m^2/Hz).

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (spectral lines of periodic sources are marked at their frequency).
    """
    n = len(analyses)
    fig, axes = subplots(1, n, figsize=(5.5 * n, 4.0), squeeze=False, sharey=True, layout="fixed")
    for ax, a in zip(axes[0], analyses, strict=True):
        b = a.budget
        for name, p in b.psd_x.items():
            pos = p > 0
            if np.any(pos):
                style = dict(color="k", lw=2) if name == "total" else {}
                ax.loglog(b.f_hz[pos], p[pos], label=f"{name}: {b.rms_m[name] * a.units.small_scale:.3g} "
                                                     f"{a.units.small} rms", **style)
        ax.set_title(f"{a.name}: position-error PSD ({a.error_kind})")
        ax.set_xlabel("frequency [Hz]")
        grid(ax)
        if ax.get_legend_handles_labels()[0]:  # a loop no source reaches (a state feedback) draws nothing
            ax.legend(fontsize=7)
    axes[0, 0].set_ylabel(f"PSD of the position error [{analyses[0].units.psd}]")
    return fig


#: the cumulative-PSD plot shows this many decades below the total (the decades that matter)
CUMULATIVE_DECADES = 6
_STYLES = ("-", "--", "-.", ":")


def plot_cumulative(analyses) -> Figure:
    """Cumulative PSD of the position error split by source, per controller (Fig. 8, bottom).

    The y axis spans :data:`CUMULATIVE_DECADES` decades below the total's final value; a source
    smaller than that is drawn along the floor (labelled so), so that every source stays visible,
    each in its own line style. A loop that no source reaches says so.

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
    fig, axes = subplots(1, n, figsize=(4.5 * n, 3.8), squeeze=False, sharey=False, layout="fixed")
    for ax, a in zip(axes[0], analyses, strict=True):
        b = a.budget
        top = float(b.cumulative["total"][-1]) if "total" in b.cumulative and b.cumulative["total"].size else 0.0
        ax.set_title(a.name)
        ax.set_xlabel("frequency [Hz]")
        if not top > 0:
            ax.set_xscale("log")
            ax.text(0.5, 0.5, "no noise source reaches this loop", ha="center", va="center", transform=ax.transAxes)
            grid(ax)
            continue
        floor = top * 10.0 ** -CUMULATIVE_DECADES
        k = 0
        for name, c in b.cumulative.items():
            total = name == "total"
            style = dict(color="k", lw=2) if total else dict(ls=_STYLES[k % len(_STYLES)], lw=1.3)
            k += 0 if total else 1
            small = c[-1] < floor
            label = (f"{name}: {b.rms_m[name] * a.units.small_scale:.3g} {a.units.small} rms"
                     + (" (below the floor)" if small else ""))
            ax.semilogx(b.f_hz, np.maximum(c, floor), label=label, **style)
        ax.set_yscale("log")
        ax.set_ylim(floor, 2 * top)
        grid(ax)
        ax.legend(fontsize=8)
    axes[0, 0].set_ylabel(f"cumulative PSD of position error [{analyses[0].units.symbol}²]")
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
    fig, (a1, a2) = subplots(2, 1, figsize=(8, 6), sharex=True, layout="fixed")
    for k, a in enumerate(analyses):
        lab = labels[k] if labels else a.name
        a1.semilogx(a.loop.f_hz, _db(a.loop.T), label=f"{lab} (f3dB {a.f3db_hz:.0f} Hz)")
        a2.semilogx(a.loop.f_hz, _db(a.loop.S), label=lab)
    for ax, nm in ((a1, "|T| = |x/x_d|"), (a2, "|S| = |x/d_ext|")):
        ax.set_ylabel(f"{nm} [dB]")
        grid(ax)
        ax.legend(fontsize=8)
    a1.axhline(-3, color="0.5", ls=":")
    a1.set_ylim(-60, 10)
    a2.set_xlabel("frequency [Hz]")
    return fig


def plot_repetitive(analyses) -> Figure:
    """The repetitive plug-ins' stability criteria (Eielsen eq. 10 and 15) against frequency.

    Parameters
    ----------
    analyses : list of Analysis
        Results of controllers with a repetitive plug-in.

    Returns
    -------
    matplotlib.figure.Figure
        ``|Q - T R|`` (and ``|Q - T R| + |T w_T R|``) with the limit 1.
    """
    fig, ax = subplots(1, 1, figsize=(8, 4.5))
    for a in analyses:
        c = a.repetitive["curves"]
        ax.semilogx(c["f_hz"], c["nominal"], label=f"{a.name}: |Q - T R| (10), max {c['nominal'].max():.3f}")
        if "robust" in c:
            ax.semilogx(c["f_hz"], c["robust"], ls="--", label=f"{a.name}: |Q - T R| + |T w_T R| (15)")
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("criterion [1] (stable below 1)")
    grid(ax)
    ax.legend(fontsize=8)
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
    w = {"e1": targets.w1, "e2": targets.rms_weight or 1.0, "e3": targets.w3, "e4": targets.w4, "e5": targets.w5,
         "e_crossover": targets.crossover_weight}
    names = {"e1": "e1 f3dB error", "e2": "e2 rms excess", "e3": "e3 ‖T‖∞", "e4": "e4 ‖S‖∞", "e5": "e5 |S(1 Hz)|",
             "e_crossover": "crossover error"}
    for k in [k for k in names if any(k in r for r in history)]:
        vals = [(r[k] / w[k]) ** 2 if k in r else np.nan for r in history]
        ax.semilogy(it, np.maximum(vals, 1e-12), label=f"({names[k]} / w)²")
    ax.set_ylabel("cost term [1]")
    grid(ax)
    ax.legend(fontsize=8)
    if limits:
        ax2 = axes[1, 0]
        label = {"modulus_margin": "modulus margin", "disk_margin": "disk margin α",
                 "phase_margin_deg": "phase margin [deg]", "gain_margin_db": "gain margin [dB]",
                 "crossover_hz": "crossover [Hz]", "notch_depth_db": "|L| at the resonances [dB]"}
        for k, (name, lim) in enumerate(limits.items()):
            vals = [r.get(name, np.nan) / lim for r in history]
            ax2.plot(it, vals, color=f"C{k}", label=f"{label.get(name, name)} / limit {lim:g}")
        ax2.axhline(1.0, color="r", ls="--", lw=1, label="limit")
        ax2.set_ylabel("constraint / limit [1]")
        grid(ax2)
        ax2.legend(fontsize=8)
    axes[-1, 0].set_xlabel("iteration")
    return fig
