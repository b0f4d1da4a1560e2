"""Rich tables for the terminal, from result objects only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from nanotune.config.units import Units


def budget_table(analyses, source_names: list[str]) -> Table:
    """One row per controller: stability, figures, rms per source and total (in nm, or the config's unit).

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.
    source_names : list of str
        Noise source names (columns).

    Returns
    -------
    rich.table.Table
        The table.
    """
    u = analyses[0].units if analyses else Units()
    t = Table(title="Dynamic error budget", caption=_bandwidth_caption(analyses))
    bw = analyses[0].bandwidth_label if analyses else "f3dB [Hz]"
    for col in ("controller", "stable", bw, "‖T‖∞ [dB]", "‖S‖∞ [dB]", "|S(1 Hz)|"):
        t.add_column(escape(col), justify="right" if col != "controller" else "left")
    for n in source_names:
        t.add_column(escape(f"{n} [{u.small}]"), justify="right")
    t.add_column(escape(f"total [{u.small}]"), justify="right", style="bold")
    for a in analyses:
        r = a.budget.rms_m
        if not a.results_valid:  # the figures of an unstable loop are not results
            t.add_row(escape(a.name), "[red]NO[/red]", *["—"] * (4 + len(source_names) + 1))
            continue
        none = "rms_m" in a.notes  # no source reaches this loop: no rms, not 0 nm
        t.add_row(escape(a.name), "yes" if a.stable else "[yellow]unknown[/yellow]", _fmt(a.bandwidth_hz, ".1f"),
                  _fmt(a.t_peak_db, ".2f"),
                  _fmt(a.s_peak_db, ".2f"), _fmt(a.s_1hz, ".2e"),
                  *["—" if none else _fmt(r[n], ".3f", u.small_scale) for n in source_names],
                  "—" if none else _fmt(r["total"], ".3f", u.small_scale))
    return t


def _bandwidth_caption(analyses) -> str | None:
    """A caption naming the bandwidth when it is |S|'s (analysis.bandwidth: s), none for |T|'s."""
    if analyses and analyses[0].bandwidth_definition == "s":
        return "f3dB |S|: the first -3 dB rise of |S| (analysis.bandwidth: s)"
    return None


def margins_table(analyses) -> Table:
    """Every crossing of every controller's loop broken at the plant input.

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title="Margins at every crossing (loop broken at the plant input)",
              caption="signed: a negative gain margin is a gain the loop must not lose (a crossing below which it "
                      "needs its gain), a negative phase margin at one of several crossings is not by itself "
                      "instability -- the stable column decides (docs/concepts.md)")
    files = any("file" in m for a in analyses for m in a.margins)  # several measurements of a measured plant
    for col in ("controller", *(("measurement",) if files else ()), "type", "frequency [Hz]", "margin"):
        t.add_column(escape(col))
    for a in analyses:
        for m in a.margins:
            val = f"{m['margin_deg']:.1f} deg" if m["type"] == "phase_margin" else f"{m['margin_db']:.2f} dB"
            t.add_row(escape(a.name), *((escape(m.get("file", "")),) if files else ()), m["type"].replace("_", " "),
                      f"{m['frequency_hz']:.4g}", val)
    return t


def fit_table(r, title: str) -> Table:
    """Value +- stderr, bound flags and the residual of one fitted model.

    Parameters
    ----------
    r : FitResult
        The fit.
    title : str
        Table title (the model).

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title=f"{title}: residual {r.residual_rms_db:.3f} dB rms, {r.residual_rms_deg:.3f} deg rms")
    for c in ("parameter", "value", "± stderr", "rel.", "flags"):
        t.add_column(escape(c), justify="left" if c in ("parameter", "flags") else "right")
    for n in r.names:
        v, e = r.values[n], r.stderr[n]
        if r.flags:  # a modal fit's own flags: at bound, stderr > 100 %, cancelled, above Nyquist
            flags = ", ".join(f"[red]{f}[/red]" if f != "at bound" else f"[yellow]{f}[/yellow]" for f in r.flags.get(n, []))
        else:
            flags = "[yellow]at bound[/yellow]" if r.at_bound[n] else ""
            if e is None:
                flags = (flags + " " if flags else "") + "[red]not determined[/red]"
        t.add_row(escape(n), f"{v:.6g}", "—" if e is None else f"{e:.3g}", "—" if e is None else f"{e / abs(v) * 100:.3g} %",
                  flags)
    return t


def modal_candidates_table(candidates: list[dict]) -> Table:
    """The orders ``fit --modes auto`` tried: BIC and residuals, the chosen one marked.

    Parameters
    ----------
    candidates : list of dict
        ``fit.json`` ``candidates``.

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title="modal models tried (the lowest BIC without a flagged mode is kept)")
    for c in ("modes", "lag", "BIC", "residual [dB rms]", "residual [deg rms]", "flagged", ""):
        t.add_column(escape(c), justify="right")
    for c in candidates:
        lag = "yes" if c.get("lag") else "no"
        if c.get("bic") is None:
            t.add_row(str(c["modes"]), lag, "—", "—", "—", "", escape(c.get("error", "")[:60]))
            continue
        flagged = c.get("flagged") or []
        t.add_row(str(c["modes"]), lag, f"{c['bic']:.1f}", f"{c['residual_rms_db']:.3f}",
                  f"{c['residual_rms_deg']:.2f}", escape(flagged[0][:40] + (f" +{len(flagged) - 1}" if len(flagged) > 1
                                                                             else "")) if flagged else "",
                  "[bold]chosen[/bold]" if c.get("chosen") else "")
    return t


def _fmt(v, spec: str, scale: float = 1.0) -> str:
    return "—" if v is None or not np.isfinite(v) else format(v * scale, spec)


def robust_table(r, units: Units | None = None) -> Table:
    """Percentiles of the figures over the stable drawn plants.

    Parameters
    ----------
    r : RobustResult
        The Monte-Carlo run.
    units : Units, optional
        The config's units.

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title=f"{escape(r.controller)}: ±{r.spread * 100:g} % on {len(r.parameters)} parameters, "
                    f"{r.samples} samples — stable {r.stable_fraction * 100:.1f} %")
    for c in ("figure", "p5", "p50", "p95"):
        t.add_column(escape(c), justify="right")
    for k, lab, sc in (("f3db_hz", "f3dB [Hz]", 1), ("s_peak_db", "‖S‖∞ [dB]", 1), ("t_peak_db", "‖T‖∞ [dB]", 1),
                       ("rms_m_total", f"rms [{(units or Units()).small}]", (units or Units()).small_scale)):
        q = r.percentiles[k]
        t.add_row(escape(lab), *[_fmt(q[p], ".4g", sc) for p in ("p5", "p50", "p95")])
    return t


def measured_table(r, units: Units | None = None) -> Table:
    """One controller on the model and on each measured FRF, side by side (``robust --frd``).

    Parameters
    ----------
    r : MeasuredComparison
        The comparison.
    units : Units, optional
        The config's units.

    Returns
    -------
    rich.table.Table
        A row per figure, a column per plant.
    """
    cols = ([("model", r.nominal)] if r.nominal is not None else []) + list(r.measured.items())
    t = Table(title=f"{escape(r.controller)} on {len(r.measured)} measured FRF(s) — stable on "
                    f"{r.stable_fraction * 100:.0f} %")
    t.add_column("figure")
    for name, _ in cols:
        t.add_column(escape(name), justify="right")
    t.add_row("stable", *[("yes" if x["stable"] else f"NO ({x['verdict']})") for _, x in cols])
    for k, lab, fmt, sc in (("f3db_hz", "f3dB [Hz]", ".1f", 1), ("t_peak_db", "‖T‖∞ [dB]", ".2f", 1),
                            ("s_peak_db", "‖S‖∞ [dB]", ".2f", 1), ("modulus_margin", "modulus margin", ".3f", 1),
                            ("disk_margin", "disk margin α", ".3f", 1), ("phase_margin_deg", "PM min [deg]", ".1f", 1),
                            ("gain_margin_db", "GM min [dB]", ".2f", 1), ("crossover_hz", "crossover [Hz]", ".2f", 1),
                            ("rms_m_total", f"rms [{(units or Units()).small}]", ".3f", (units or Units()).small_scale)):
        t.add_row(escape(lab), *[_fmt(x.get(k), fmt, sc) for _, x in cols])
    return t


def optimize_table(doc: dict, tuned, before, start_cost: float) -> Table:
    """Start and tuned figures of an optimisation.

    Parameters
    ----------
    doc : dict
        ``optimize.json``.
    tuned, before : Analysis
        The tuned controller and the start (``None`` if the start fails).
    start_cost : float
        Cost of the start.

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title=f"optimize {escape(doc['controller'])}: best of {len(doc['starts'])} start(s)"
              + (" — INTERRUPTED" if doc["interrupted"] else ""), caption=_bandwidth_caption([tuned]))
    u = tuned.units
    cols = ("", "cost J", tuned.bandwidth_label, "crossover [Hz]", f"rms [{u.small}]", "‖T‖∞ [dB]", "‖S‖∞ [dB]",
            "|S(1 Hz)|", "PM min [deg]", "GM min [dB]", "modulus", "disk α")
    for c in cols:
        t.add_column(escape(c), justify="right")
    for label, a, cost in (("start", before, start_cost), ("tuned", tuned, doc["cost"])):
        if a is None or not a.results_valid:  # no figures to show: say why, not an empty table
            t.add_row(label, f"{cost:.5g}", "the design failed" if a is None else "UNSTABLE", *[""] * (len(cols) - 3))
            continue
        if not a.stable:  # a measured loop whose stability is unknown keeps its figures, marked
            label += " (stability unknown)"
        m = a.margin_figures
        rms = "—" if "rms_m" in a.notes else f"{a.budget.rms_m['total'] * u.small_scale:.4f}"
        t.add_row(label, f"{cost:.5g}", f"{a.bandwidth_hz:.2f}", _fmt(a.crossover_hz, ".2f", 1), rms,
                  f"{a.t_peak_db:.3f}", f"{a.s_peak_db:.3f}", f"{a.s_1hz:.2e}", f"{m['phase_margin_deg']:.1f}",
                  f"{m['gain_margin_db']:.2f}", f"{m['modulus_margin']:.3f}", f"{m['disk_margin']:.3f}")
    return t


def simulate_tables(doc: dict, band: tuple, units: Units | None = None) -> list[Table]:
    """Simulated against predicted rms per controller and source, and the step figures.

    Parameters
    ----------
    doc : dict
        ``simulate.json``.
    band : tuple
        ``(f1, f2)`` in Hz.
    units : Units, optional
        The config's units.

    Returns
    -------
    list of rich.table.Table
        The rms table and the step table.
    """
    res = doc["controllers"]
    u = units or Units()
    k = u.small_scale
    t = Table(title=f"simulated against predicted rms [{u.small}] over [{band[0]:g}, {band[1]:g}] Hz: the sampled error "
                    "x[k] and the continuous error x(t)" + (" — INTERRUPTED" if doc["interrupted"] else ""))
    for c in ("controller", "source", "sampled sim", "sampled budget", "diff", "continuous sim", "continuous budget",
              "diff ", "± (1σ stat.)"):
        t.add_column(escape(c), justify="left" if c in ("controller", "source") else "right")
    for name, r in res.items():
        cont, cdeb = r.get("rms_sim_continuous_m") or {}, r.get("rms_deb_continuous_m") or {}
        for src, v in r["rms_sim_m"].items():
            d = r["rms_deb_m"][src]
            c, cd = cont.get(src), cdeb.get(src)
            t.add_row(escape(name), escape(src), f"{v * k:.4f}", f"{d * k:.4f}", f"{(v / d - 1) * 100:+.1f} %" if d else "—",
                      "—" if c is None else f"{c * k:.4f}", "—" if cd is None else f"{cd * k:.4f}",
                      "—" if c is None or not cd else f"{(c / cd - 1) * 100:+.1f} %",
                      f"{r['rms_sim_rel_uncertainty'][src] * 100:.1f} %")
    s = Table(title="step response")
    for c in ("controller", "rise 10-90 % [ms]", "overshoot [%]", "settling 2 % [ms]", "u peak [V]", "saturated"):
        s.add_column(escape(c), justify="right")
    for name, r in res.items():
        s.add_row(escape(name), _fmt(r["rise_time_s"], ".3f", 1e3), _fmt(r["overshoot_pct"], ".1f"),
                  _fmt(r["settling_time_s"], ".2f", 1e3), _fmt(r["u_peak_v"], ".2f"), "yes" if r["saturated"] else "no")
    return [t, s]


def tracking_table(doc: dict) -> Table:
    """The tracking figures per controller (Eielsen et al., Table II's columns)."""
    ref = doc["reference"]
    t = Table(title=f"tracking: {escape(str(ref['shape']))} at {ref['f_p_hz']:g} Hz, amplitude "
                    f"{ref['amplitude_m'] * 1e6:.4g} µm (steady state: the last period)")
    for c in ("controller", "ME [µm]", "ME [%]", "RMSE [µm]", "RMSE [%]", "ME W_a(r-x) [%]", "converged [periods]",
              "u peak [V]", "saturated"):
        t.add_column(escape(c), justify="left" if c == "controller" else "right")
    for name, r in doc["controllers"].items():
        meas = r.get("me_measured_rel")
        t.add_row(escape(name), f"{r['me_m'] * 1e6:.4g}", f"{r['me_rel'] * 100:.3g}", f"{r['rmse_m'] * 1e6:.4g}",
                  f"{r['rmse_rel'] * 100:.3g}", "—" if meas is None else f"{meas * 100:.3g}",
                  "—" if r["periods_to_converge"] is None else str(r["periods_to_converge"]),
                  f"{r['u_peak_v']:.3g}", "yes" if r["saturated"] else "no")
    return t


def export_table(entries: dict) -> Table:
    """The exported controllers: states, realisation, condition number and, with ``--check``, the C code's errors.

    Parameters
    ----------
    entries : dict
        ``export.json`` ``controllers``: name -> its entry (with ``check`` after ``--check``).

    Returns
    -------
    rich.table.Table
        A row per controller.
    """
    t = Table(title="exported controllers")
    for c in ("controller", "states", "realization", "cond.", "double err", "float err", "ρ float", "stable float"):
        t.add_column(escape(c), justify="right")
    for name, e in entries.items():
        ck = e.get("check") or {}
        nx = str(e["nx"]) + (f" + RC {e['repetitive_states']}" if e.get("repetitive_states") else "")
        radius = "—"
        if ck:
            radius = (f"{ck['spectral_radius_float']:.6f}" if ck["spectral_radius_float"] is not None
                      else "stable (Nyquist)" if ck["stable_float"] else "not stable (Nyquist)")
        t.add_row(escape(name), nx, e["realization"], f"{e['condition_number']:.3g}",
                  f"{ck['max_rel_err_double']:.2e}" if ck else "—", f"{ck['max_rel_err_float']:.2e}" if ck else "—",
                  radius, ("yes" if ck["stable_float"] else "NO") if ck else "—")
    return t


def compare_table(rows: list[dict]) -> Table:
    """Every controller of several budget results side by side, with the differences against the first result."""
    t = Table(title="budget results side by side (differences against the first result)")
    for c in ("result", "controller", "f3dB [Hz]", "Δ f3dB [Hz]", "‖T‖∞ [dB]", "‖S‖∞ [dB]", "modulus",
              "rms [nm]", "Δ rms [%]"):
        t.add_column(escape(c), justify="left" if c in ("result", "controller") else "right")
    for r in rows:
        d = r["diff"]
        t.add_row(escape(Path(r["result"]).name), escape(r["controller"]), _fmt(r["f3db_hz"], ".1f"),
                  _fmt(d.get("f3db_hz"), "+.1f"), _fmt(r["t_peak_db"], ".2f"), _fmt(r["s_peak_db"], ".2f"),
                  _fmt(r["modulus_margin"], ".3f"), _fmt(r["rms_total_m"], ".4g", 1e9),
                  _fmt(d.get("rms_total_rel"), "+.1f", 100))
    return t


def encoder_tables(d: dict, signals: str) -> list[Table]:
    """A Heydemann fit's parameters with their standard errors, and the periodic error's harmonics."""
    t = Table(title=f"Heydemann fit of {escape(signals)}: {d['samples']} samples, residual {d['residual_rms']:.3g}")
    for c in ("parameter", "value", "± stderr"):
        t.add_column(c, justify="right")
    for k in ("a", "b", "phase_rad", "offset_a", "offset_b"):
        t.add_row(k, f"{d[k]['value']:.6g}", f"{d[k]['stderr']:.3g}")
    if d["harmonics_before_m"] is None:
        return [t]
    h = Table(title=f"periodic error against {d['reference']} [nm]")
    for c in ("harmonic", "uncorrected", "corrected"):
        h.add_column(c, justify="right")
    after = d["harmonics_after_m"]
    for i, n in enumerate(d["harmonics"]):
        h.add_row(str(n), f"{d['harmonics_before_m'][i] * 1e9:.4g}", "—" if after is None else f"{after[i] * 1e9:.4g}")
    return [t, h]


def frf_table(doc: dict) -> Table:
    """The estimated FRFs: per output its method, averages, points, band, coherence and noise."""
    t = Table(title=f"FRFs per {escape(doc['input'])} from {escape(doc['signals'])}")
    for c in ("output", "method", "averages", "points", "band [Hz]", "coherence median", "std/|H| median", "file"):
        t.add_column(escape(c), justify="right")
    for name, o in doc["outputs"].items():
        t.add_row(escape(name), o["method"], str(o["averages"]), str(o["points"]),
                  f"{o['band_hz'][0]:.4g} - {o['band_hz'][1]:.4g}", f"{o['coherence_median']:.3f}",
                  "—" if o["std_rel_median"] is None else f"{o['std_rel_median']:.2e}", escape(o["file"]))
    return t


def measured_plant_view(kind: str, measured: list[dict]) -> list:
    """``describe`` of a measured plant: its files as the analysis reads them (tables and lines, in order)."""
    out: list = []
    t = Table(title=f"measured plant ({kind}): {len(measured)} file(s), no model, no states")
    for c in ("file", "lines in band", "trusted band [Hz]", "contains", "integrators", "unstable", "|H| [m/V]",
              "coherence min"):
        t.add_column(escape(c))
    for m in measured:
        ints = "unknown" if m["integrators"] is None else str(m["integrators"])
        t.add_row(escape(m["file"]), f"{m['points']} of {m['lines']}", f"{m['band_hz'][0]:.4g} to {m['band_hz'][1]:.4g}",
                  m["measured"], f"{ints} ({m['integrators_from']})", str(m["open_loop_unstable"]),
                  f"{m['gain_range'][0]:.3g} to {m['gain_range'][1]:.3g}",
                  "—" if m["coherence_min"] is None else f"{m['coherence_min']:.3f}")
    out.append(t)
    for m in measured:
        if m["integrators"] is None or m["integrators_from"] == "estimated":
            out.append(Text(f"{Path(m['file']).name}: integrators: {m['integrators_how']}"))
        for text in m["notes"].values():
            out.append(Text(text))
    out.append(Text("controllers that need no model run on it (budget, compare, export); fit a model for the "
                    "others with `nanotune fit --model modal`"))
    return out


def plant_model_view(kind: str, d, models: list[dict]) -> list:
    """``describe`` of a plant model: states, weights, poles and zeros, DC gains and the design models (in order)."""
    out: list = []
    t = Table(title=f"{escape(kind)} plant: {len(d.states)} states"
              + (" (discrete, z)" if d.discrete else ""))
    for c in ("#", "state [unit]"):
        t.add_column(c)
    for i, s in enumerate(d.states):
        t.add_row(str(i), escape(s))
    out.append(t)
    out.append(Text(f"input: {', '.join(d.inputs)}; outputs: {', '.join(d.outputs)}"))
    w = Table(title="lqg_i weights: what each entry weighs")
    for c in ("key", "weighs", "unit"):
        w.add_column(c)
    for key, what, unit in d.weights(len(d.outputs)):
        w.add_row(key, escape(what), escape(unit))
    out.append(w)
    p = Table(title="open-loop poles and the zeros of each output")
    for c in ("", "value", "f [Hz]", "damping ζ"):
        p.add_column(c, justify="right")
    for label, roots in (("pole", d.poles), *[(f"zero of {o}", z) for o, z in zip(d.outputs, d.zeros, strict=True)]):
        for r in roots:
            p.add_row(escape(label), f"{r.value:.6g}", f"{r.f_hz:.6g}", f"{r.zeta:.4g}")
    out.append(p)
    out.append(Text("DC gains: " + ", ".join(f"{o}: {g:.6g}" for o, g in zip(d.outputs, d.dc_gains, strict=True))
                    + " per input unit"))
    for m in models:
        t = Table(title=f"{escape(m['name'])} ({m['kind']}): Q and W weigh these {m['order']} design-model states")
        for c in ("#", "state"):
            t.add_column(c)
        for i, s in enumerate(m["states"]):
            t.add_row(str(i), escape(s))
        out.append(t)
        if m["hsv"] is not None:
            out.append(Text(f"balanced truncation of the plant: H-infinity error at most {m['error_bound']:.4g} "
                            "(output per input unit)"))
    return out


def loop_shapes_view(shapes: list[dict]) -> list:
    """``describe`` of each loop-shaping controller: its blocks in order, in Hz (tables and lines)."""
    out: list = []

    def roots(rs):
        return ", ".join("0 Hz (s = 0)" if f == 0 else f"{f:.4g} Hz" + (f" (ζ {z:.3g})" if z is not None else "")
                         for f, z in rs) or "—"

    for sh in shapes:
        t = Table(title=f"{escape(sh['name'])} (loop_shaping): C = the product of its blocks, in order")
        for c in ("#", "block", "parameters", "zeros", "poles", "discretisation"):
            t.add_column(c)
        for i, b in enumerate(sh["blocks"]):
            params = ", ".join(f"{k} {v:.6g}" for k, v in b["parameters"].items())
            t.add_row(str(i), b["type"], escape(params), roots(b["zeros_hz"]), roots(b["poles_hz"]),
                      escape(b["discretization"]))
        out.append(t)
        if sh.get("error"):
            out.append(Text(f"{sh['name']}: {sh['error']}"))
    return out


def trajectory_table(doc: dict) -> Table:
    """A planned move: its time, boxes, peaks against the limits and the constant-velocity part."""
    t = Table(title=f"{doc['profile']} move of {doc['distance_m']:.6g} in {doc['move_time_s']:.6g} s "
                    f"({len(doc['phases_s'])} phases)")
    for c in ("derivative", "limit", "peak", "reached"):
        t.add_column(c, justify="right")
    for (n, lim), pk, reached in zip(doc["limits"].items(), doc["peaks"].values(), doc["limits_reached"].values(),
                                     strict=False):
        t.add_row(n.removesuffix("_max"), f"{lim:.6g}", f"{pk:.6g}", "yes" if reached else "no")
    cv = doc["constant_velocity_s"]
    t.caption = ("constant velocity from {:.6g} to {:.6g} s".format(*cv) if cv else "no constant-velocity part")
    return t


def move_table(doc: dict) -> Table:
    """``simulate --reference move``: per controller the tracking error, simulated beside the budget's."""
    ref = doc["reference"]
    t = Table(title=f"move of {ref['distance_m']:.6g} in {ref['move_time_s']:.4g} s: tracking error [nm]")
    for c in ("controller", "peak", "rms", "rms budget (move)", "peak const. v", "rms const. v", "harmonics (control)"):
        t.add_column(c, justify="right" if c != "controller" else "left")
    for name, c in doc["controllers"].items():
        tr = c["tracking"]
        cv = tr["constant_velocity"] or {}
        bt = (tr["budget"]["tracking"] or {}).get("rms_m")
        harm = ", ".join(f"{h['frequency_hz']:.4g} Hz {h['amplitude_m'] * 1e9:.3g}" for h in tr["harmonics"]) or "—"
        t.add_row(escape(name), _fmt(tr["peak_m"], ".4g", 1e9), _fmt(tr["rms_m"], ".4g", 1e9), _fmt(bt, ".4g", 1e9),
                  _fmt(cv.get("peak_m"), ".4g", 1e9), _fmt(cv.get("rms_m"), ".4g", 1e9), harm)
    return t


def move_view(doc: dict | None) -> list:
    """``describe`` of a config's move: the profile's table and the feedforward gains."""
    if doc is None:
        return []
    out: list = [trajectory_table(doc)]
    ff = doc.get("feedforward")
    if ff:
        varied = doc.get("feedforward_varied") or []
        out.append(Text("feedforward: " + ", ".join(f"{k} {v:.6g}" + (" (varied by optimize)" if k in varied else "")
                                                   for k, v in ff.items() if v or k in varied)))
    elif doc.get("feedforward_error"):
        out.append(Text(f"feedforward: {doc['feedforward_error']}"))
    return out
