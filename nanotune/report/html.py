"""``report.html``: one self-contained page per results folder, to hand on in a design review.

What a reader sees first is ``<section id="summary">``: per controller one verdict line (stable or
not, targets met or unmet with their limits, the smallest margins, the rms error in nm). Then the
tables in engineering units with four significant figures (the margins at every crossing, the
error budget per source, the tuned parameters, the targets), every PNG of the folder embedded with
a caption, and the raw documents (the result JSON, the resolved config, the provenance) folded in
``<details>``. No network resource; a print style sheet for PDF.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from nanotune.config.units import POSITION_UNITS, Units

STYLE = """body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1500px;padding:0 1em;color:#222;
line-height:1.4}h1{font-size:1.6em;margin-bottom:.2em}.sub{color:#666;margin-top:0}
table{border-collapse:collapse;margin:.6em 0 1.4em;font-size:14px}td,th{border:1px solid #ccc;padding:3px 8px;
text-align:right;white-space:nowrap}th{background:#f0f0f0;white-space:normal;min-width:4em}
td:first-child,th:first-child{text-align:left}
.wrap{overflow-x:auto;max-width:100%}#summary{border:2px solid #888;border-radius:6px;padding:.4em 1.2em;
margin:1em 0 2em}#summary li{margin:.3em 0}.ok{color:#196c2e;font-weight:600}.bad{color:#b00020;font-weight:700}
.warn{color:#8a5a00;font-weight:600}.msgs li{font-family:ui-monospace,monospace;font-size:13px}
img{max-width:100%;border:1px solid #ddd}figure{margin:1.5em 0;
break-inside:avoid}figcaption{color:#444;font-size:14px}pre{background:#f6f6f6;padding:1em;overflow-x:auto;
font-size:12px}details{margin:.5em 0}summary{cursor:pointer;color:#335}.note{color:#555;font-size:13px}
@media print{body{max-width:none;margin:0}details{display:none}.wrap{overflow:visible}
table{font-size:11px}h2{break-after:avoid}}"""

#: what each figure shows (the file names are an interface)
CAPTIONS = {
    "sensitivities.png": "Each noise source: its error sensitivity (position error per unit of the source) for every "
                         "controller, and the source's one-sided PSD.",
    "sensitivity_complementary.png": "|T| and |S| of every controller (f3dB is where |T| first falls 3 dB).",
    "loop_bode.png": "Loop gain L broken at the plant input, with the margins at each crossing.",
    "nyquist.png": "Nyquist plot of the loop gain around -1.",
    "error_psd.png": "Position-error PSD per noise source.",
    "cumulative_psd.png": "Cumulative error power per source, integrated from low to high frequency: where the rms "
                          "comes from (its square root at the band's end is the rms).",
    "convergence.png": "Cost and figures over the optimiser's iterations.",
    "st_before_after.png": "|S| and |T| of the start and the tuned design.",
    "robust_histograms.png": "Figures over the drawn plants.",
    "robust_measured.png": "The controller on each measured FRF.",
    "scatter.png": "Figures over the drawn plants against each other.",
    "step_response.png": "Simulated reference step.",
    "position_histogram.png": "Simulated position error.",
    "cumulative_sim_vs_budget.png": "Simulated cumulative error against the budget's.",
    "frf_fit.png": "Measured FRF (the fitted band) against the fitted model and the start, on one phase branch.",
    "residuals.png": "Fit residuals in magnitude and phase.",
    "correlation.png": "Correlation of the fitted parameters.",
    "frf.png": "Estimated FRF with its coherence; grey outside the trusted band (coherence below 0.5).",
    "compare_st.png": "|S| and |T| of each compared design.",
    "compare_cumulative.png": "Cumulative error of each compared design.",
    "repetitive_criteria.png": "The repetitive controller's stability criteria.",
}

def _units(doc: dict) -> Units:
    """The units a document's figures are in (its ``units.position``; metres by default)."""
    u = doc.get("units") if isinstance(doc.get("units"), dict) else {}
    pos = u.get("position", "m")
    return Units(pos if pos in POSITION_UNITS else "m", str(u.get("input", "V")))


def _figures(doc: dict) -> tuple:
    """(key, heading, unit, scale) of the per-controller figures, in table order, in the document's units.

    The bandwidth is the one ``analysis.bandwidth`` names (``bandwidth_hz``): |T|'s f3dB, or |S|'s.
    """
    u = _units(doc)
    bw = ("bandwidth_hz", "f3dB |S|", "Hz", 1.0) if doc.get("bandwidth_definition") == "s" else \
        ("f3db_hz", "f3dB", "Hz", 1.0)
    return (bw, ("rms_total", "rms error", u.small, u.small_scale),
            ("phase_margin_deg", "PM min", "deg", 1.0), ("gain_margin_db", "GM min", "dB", 1.0),
            ("modulus_margin", "modulus margin", "", 1.0), ("t_peak_db", "‖T‖∞", "dB", 1.0),
            ("s_peak_db", "‖S‖∞", "dB", 1.0), ("s_1hz", "|S(1 Hz)|", "", 1.0))


def sig(v, digits: int = 4, scale: float = 1.0) -> str:
    """A number times ``scale`` with ``digits`` significant figures (``—`` for none), as the report prints it.

    A bool prints as yes/no and any other value as its escaped text (neither is scaled).
    """
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        v = v * scale
        if v == 0:
            return "0"
        s = f"{float(v):.{digits}g}"
        return s.replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")
    return html.escape(str(v))


def _table(head: list[str], rows: list[list], title: str = "") -> str:
    if not rows:
        return ""
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    t = f"<h2>{html.escape(title)}</h2>" if title else ""
    return f"{t}<div class='wrap'><table><tr>{h}</tr>{body}</table></div>"


def _figures_of(c: dict) -> dict:
    """The per-controller figures a verdict and a table use, from a budget or optimize entry.

    ``phase_margin_deg`` and ``gain_margin_db`` are the documents' own (the analysis' PM min and GM
    min), not recomputed here from the crossings.
    """
    rms = c.get("rms_m")
    return {**c, "rms_total": rms.get("total") if isinstance(rms, dict) else None}


def _target_text(t: dict, u: Units) -> str:
    name, v, lim = t.get("name", "?"), t.get("value"), t.get("limit")
    scale, unit = (u.small_scale, f" {u.small}") if name.endswith("_m") else (1.0, "")
    vs = sig(v, scale=scale) + unit
    ls = sig(lim, scale=scale) + unit
    return f"{html.escape(name)} {vs} (limit {ls})"


def verdict(name: str, c: dict, targets: list | None = None, units: Units | None = None) -> str:
    """One summary line: stable, the targets, the smallest margins, the rms in nm.

    Parameters
    ----------
    name : str
        The controller.
    c : dict
        Its entry of ``budget.json`` ``controllers`` (or ``optimize.json`` itself).
    targets : list of dict, optional
        ``optimize.json`` ``targets`` (``name``, ``value``, ``limit``, ``met``).
    units : Units, optional
        The units of the figures.

    Returns
    -------
    str
        An HTML ``<li>``.
    """
    u = units or Units()
    f = _figures_of(c)
    parts = []
    st = c.get("stability") if isinstance(c.get("stability"), dict) else {}
    unknown = st.get("verdict") == "unknown"
    if f.get("stable") is False and not unknown:
        return (f"<li><b>{html.escape(name)}</b>: <span class='bad'>UNSTABLE</span> — "
                f"{html.escape(str(c.get('reason', 'closed loop unstable')))}</li>")
    if unknown:  # the measured band's figures stand; why the verdict cannot be given goes beside them
        parts.append(f"<span class='warn'>stability unknown</span> — {html.escape(str(st.get('reason', '')))}")
    else:
        parts.append("<span class='ok'>stable</span>" if f.get("stable") else
                     "<span class='warn'>stability unknown</span>")
    if targets:
        unmet = [t for t in targets if t.get("met") is False]
        if unmet:
            parts.append("<span class='bad'>UNMET</span> " + "; ".join(_target_text(t, u) for t in unmet))
        else:
            parts.append(f"<span class='ok'>all {len(targets)} targets met</span>")
    if f.get("rms_total") is not None:
        parts.append(f"rms <b>{sig(f['rms_total'] * u.small_scale)} {u.small}</b>")
    if c.get("bandwidth_definition") == "s" and f.get("bandwidth_hz") is not None:
        parts.append(f"f3dB |S| {sig(f['bandwidth_hz'])} Hz")
    elif f.get("f3db_hz") is not None:
        parts.append(f"f3dB {sig(f['f3db_hz'])} Hz")
    margins = []
    if f.get("phase_margin_deg") is not None:
        margins.append(f"PM {sig(f['phase_margin_deg'], 3)}°")
    if f.get("gain_margin_db") is not None:
        margins.append(f"GM {sig(f['gain_margin_db'], 3)} dB")
    if f.get("modulus_margin") is not None:
        margins.append(f"modulus {sig(f['modulus_margin'], 3)}")
    if margins:
        parts.append("smallest margins " + ", ".join(margins))
    return f"<li><b>{html.escape(name)}</b>: " + " · ".join(parts) + "</li>"


def _controllers_tables(ctrls: dict, doc: dict | None = None) -> str:
    doc = doc or {}
    figures, u = _figures(doc), _units(doc)
    rows = []
    for n, c in ctrls.items():
        f = _figures_of(c)
        rows.append([html.escape(n), sig(f.get("stable"))] + [sig(f.get(k), scale=s) for k, _, _, s in figures])
    head = ["controller", "stable"] + [f"{h} [{un}]" if un else h for _, h, un, _ in figures]
    out = [_table(head, rows, "Figures per controller")]
    sources = list(dict.fromkeys(s for c in ctrls.values() if isinstance(c.get("rms_m"), dict)
                                 for s in c["rms_m"] if s != "total"))
    if sources:
        rows = [[html.escape(n)] + [sig(c["rms_m"].get(s) if isinstance(c.get("rms_m"), dict) else None,
                                        scale=u.small_scale) for s in [*sources, "total"]] for n, c in ctrls.items()]
        out.append(_table(["controller"] + [f"{html.escape(s)} [{u.small}]" for s in sources] + [f"total [{u.small}]"],
                          rows, "Error budget: rms per noise source"))
    out.append(_margins_table(ctrls))
    return "".join(out)


def _margins_table(ctrls: dict) -> str:
    rows = []
    for n, c in ctrls.items():
        for m in c.get("margins") or []:
            kind = m.get("type", "")
            val = (f"{sig(m.get('margin_deg'), 3)}°" if "margin_deg" in m else
                   f"{sig(m.get('margin_db'), 3)} dB" if "margin_db" in m else "—")
            rows.append([html.escape(n), html.escape(kind.replace("_", " ")), sig(m.get("frequency_hz")), val,
                         html.escape(Path(m["file"]).name) if m.get("file") else ""])
    if not rows:
        return ""
    note = ("<p class='note'>Loop broken at the plant input; signed. A gain margin is how much the loop gain "
            "may grow (positive) or must not shrink (negative: the loop is above 0 dB at that phase crossing) "
            "before the loop is unstable; a negative phase margin at one of several crossings is not by itself "
            "instability: the stable column decides. PM min and GM min are the smallest distances from -1.</p>")
    return _table(["controller", "type", "frequency [Hz]", "margin", "measurement"], rows,
                  "Margins at every crossing") + note


def _weights_table(doc: dict) -> str:
    w = doc.get("weights")
    if not isinstance(w, dict):
        return ""
    rows = []
    for k, v in w.items():
        vals = v if isinstance(v, list) else [v]
        rows.append([html.escape(k), ", ".join(sig(x) for x in vals)])
    varied = doc.get("at_bound") or []
    note = (f"<p class='note'>At a bound: {html.escape(', '.join(map(str, varied)))}.</p>" if varied else "")
    return _table(["parameter", "tuned value (units as in the config)"], rows, "Tuned parameters") + note


def _targets_table(targets: list) -> str:
    rows = [[html.escape(t.get("name", "")), sig(t.get("value")), sig(t.get("limit")),
             "<span class='ok'>met</span>" if t.get("met") else "<span class='bad'>UNMET</span>"]
            for t in targets if isinstance(t, dict)]
    return _table(["target", "value (config units)", "limit (config units)", ""], rows, "Targets")


def _fit_tables(doc: dict) -> tuple[list[str], str]:
    params = doc.get("parameters") or {}
    rows = []
    for n, p in params.items():
        if not isinstance(p, dict):
            continue
        v, se = p.get("value"), p.get("stderr")
        rel = f"{abs(se / v) * 100:.3g} %" if isinstance(se, (int, float)) and v else "—"
        rows.append([html.escape(n), sig(v), sig(se, 2), rel, "at bound" if p.get("at_bound") else ""])
    line = (f"<li><b>{html.escape(str(doc.get('model', 'fit')))}</b>: residual {sig(doc.get('residual_rms_db'), 3)} "
            f"dB rms, {sig(doc.get('residual_rms_deg'), 3)}° rms; {len(rows)} parameters"
            + (f", {len(doc['modes'])} modes" if isinstance(doc.get("modes"), list) else "") + "</li>")
    return [line], _table(["parameter", "value (SI)", "± stderr", "rel.", ""], rows, "Fitted parameters")


def _robust_line(doc: dict) -> str:
    frac = doc.get("stable_fraction")
    cls = "ok" if frac == 1 else "bad"
    rms = doc.get("rms_m_total") or {}
    u = _units(doc)
    text = (f"<li><b>{html.escape(str(doc.get('controller', '')))}</b> on {doc.get('samples')} drawn plants "
            f"(spread {sig(doc.get('spread'), 3)}): <span class='{cls}'>stable on {sig(frac * 100, 4)} %</span>")
    if rms.get("p95") is not None:
        text += (f" · rms p50 {sig(rms['p50'] * u.small_scale)} {u.small}, p95 "
                 f"<b>{sig(rms['p95'] * u.small_scale)} {u.small}</b>")
    return text + "</li>"


def _percentiles_table(doc: dict) -> str:
    rows = []
    u = _units(doc)
    for k, lab, sc in (("f3db_hz", "f3dB [Hz]", 1.0), ("rms_m_total", f"rms error [{u.small}]", u.small_scale),
                       ("t_peak_db", "‖T‖∞ [dB]", 1.0), ("s_peak_db", "‖S‖∞ [dB]", 1.0)):
        d = doc.get(k)
        if isinstance(d, dict):
            nom = (doc.get("nominal") or {}).get(k)
            rows.append([lab, sig(nom, scale=sc)] + [sig(d.get(p), scale=sc) for p in ("p5", "p50", "p95", "min", "max")])
    return _table(["figure", "nominal", "p5", "p50", "p95", "min", "max"], rows, "Figures over the drawn plants")


def _rows_table(rows: list) -> str:
    if not rows:
        return ""
    cols = list(dict.fromkeys(k for r in rows for k, v in r.items() if not isinstance(v, (dict, list))))
    return _table(cols, [[sig(r.get(c)) for c in cols] for r in rows], "Side by side")


def _export_section(ctrls: dict) -> tuple[list[str], str]:
    """``export``: per controller its states, realisation and the --check replay, as the terminal's table."""
    lines, rows = [], []
    for n, e in ctrls.items():
        if not isinstance(e, dict):
            continue
        ck = e.get("check") if isinstance(e.get("check"), dict) else {}
        rho = ck.get("spectral_radius_float")
        if ck:
            stable = ck.get("stable_float")
            how = f"ρ {sig(rho, 6)}" if rho is not None else "Nyquist criterion"
            verdict_html = (f"<span class='ok'>float export stable</span> ({how})" if stable else
                            f"<span class='bad'>float export NOT stable</span> ({how})")
            verdict_html += (f" · max rel. error double {sig(ck.get('max_rel_err_double'), 3)}, float "
                             f"{sig(ck.get('max_rel_err_float'), 3)}")
        else:
            verdict_html = "<span class='warn'>not checked</span> (run export --check to replay the float export)"
        lines.append(f"<li><b>{html.escape(n)}</b>: {e.get('nx')} states, {html.escape(str(e.get('realization')))} "
                     f"realisation · {verdict_html}</li>")
        rows.append([html.escape(n), sig(e.get("nx")), html.escape(str(e.get("realization"))),
                     sig(e.get("condition_number"), 3), sig(ck.get("max_rel_err_double"), 3) if ck else "—",
                     sig(ck.get("max_rel_err_float"), 3) if ck else "—",
                     (sig(rho, 6) if rho is not None else "Nyquist") if ck else "—",
                     sig(ck.get("stable_float")) if ck else "—"])
    return lines, _table(["controller", "states", "realisation", "cond.", "double err", "float err", "ρ float",
                          "stable float"], rows, "Exported controllers")


def _simulate_section(doc: dict) -> tuple[list[str], str]:
    """``simulate``: simulated against predicted rms per source, and the step figures, as the terminal's tables."""
    u = _units(doc)
    k = u.small_scale
    lines, rows, steps = [], [], []
    band = doc.get("band_hz") or [None, None]
    for n, r in (doc.get("controllers") or {}).items():
        if not isinstance(r, dict) or not isinstance(r.get("rms_sim_m"), dict):
            continue
        cont, cdeb = r.get("rms_sim_continuous_m") or {}, r.get("rms_deb_continuous_m") or {}
        unc = r.get("rms_sim_rel_uncertainty") or {}
        for src, v in r["rms_sim_m"].items():
            d = (r.get("rms_deb_m") or {}).get(src)
            c, cd = cont.get(src), cdeb.get(src)
            rows.append([html.escape(n), html.escape(src), sig(v, scale=k), sig(d, scale=k),
                         f"{(v / d - 1) * 100:+.1f} %" if v is not None and d else "—", sig(c, scale=k),
                         sig(cd, scale=k), f"{(c / cd - 1) * 100:+.1f} %" if c is not None and cd else "—",
                         f"{unc[src] * 100:.1f} %" if isinstance(unc.get(src), (int, float)) else "—"])
        total, deb = r["rms_sim_m"].get("total"), (r.get("rms_deb_m") or {}).get("total")
        lines.append(f"<li><b>{html.escape(n)}</b>: simulated rms {sig(total, scale=k)} {u.small} against the "
                     f"budget's {sig(deb, scale=k)} {u.small} (sampled error)"
                     + (" · <span class='warn'>saturated</span>" if r.get("saturated") else "") + "</li>")
        steps.append([html.escape(n), sig(r.get("rise_time_s"), scale=1e3), sig(r.get("overshoot_pct")),
                      sig(r.get("settling_time_s"), scale=1e3), sig(r.get("u_peak_v")), sig(r.get("saturated"))])
    title = f"Simulated against predicted rms [{u.small}] over [{sig(band[0])}, {sig(band[1])}] Hz"
    return lines, (_table(["controller", "source", "sampled sim", "sampled budget", "diff", "continuous sim",
                           "continuous budget", "diff", "± (1σ stat.)"], rows, title)
                   + _table(["controller", "rise 10-90 % [ms]", "overshoot [%]", "settling 2 % [ms]", "u peak",
                             "saturated"], steps, "Step response"))


def _move_section(doc: dict) -> tuple[list[str], str]:
    """``simulate --reference move``: the tracking error per controller beside the budget's, and the harmonics."""
    u = _units(doc)
    k = u.small_scale
    ref = doc.get("reference") or {}
    lines, rows, harm = [], [], []
    for n, c in (doc.get("controllers") or {}).items():
        tr = (c or {}).get("tracking") if isinstance(c, dict) else None
        if not isinstance(tr, dict):
            continue
        cv = tr.get("constant_velocity") or {}
        ce = tr.get("control_error") or {}
        bud = ((tr.get("budget") or {}).get("tracking") or {})
        rows.append([html.escape(n), sig(tr.get("peak_m"), scale=k), sig(tr.get("rms_m"), scale=k),
                     sig(bud.get("rms_m"), scale=k), sig(cv.get("peak_m"), scale=k), sig(cv.get("rms_m"), scale=k),
                     sig(ce.get("peak_m"), scale=k), sig(tr.get("u_peak_v"))])
        harm += [[html.escape(n), html.escape(str(h.get("source"))), sig(h.get("harmonic")), sig(h.get("frequency_hz")),
                  sig(h.get("amplitude_m"), scale=k), sig(h.get("actual_amplitude_m"), scale=k)]
                 for h in tr.get("harmonics") or [] if isinstance(h, dict)]
        lines.append(f"<li><b>{html.escape(n)}</b>: tracking error peak {sig(tr.get('peak_m'), scale=k)} {u.small}, "
                     f"control error peak {sig(ce.get('peak_m'), scale=k)} {u.small}"
                     + (" · <span class='warn'>saturated</span>" if tr.get("saturated") else "") + "</li>")
    title = (f"Move of {sig(ref.get('distance_m'))} in {sig(ref.get('move_time_s'))} s: tracking error [{u.small}] "
             "(actual r - x; the control error r - y the encoder shows)")
    out = _table(["controller", "peak", "rms", "rms budget (no noise)", "peak const. v", "rms const. v",
                  "control error peak", "u peak"], rows, title)
    if harm:
        out += _table(["controller", "source", "harmonic", "frequency [Hz]", f"control error [{u.small}]",
                       f"actual error [{u.small}]"], harm, "Encoder harmonics over the constant velocity (DFT)")
    return lines, out


def _frf_section(doc: dict) -> tuple[list[str], str]:
    """``frf``: per output its estimate, band and coherence, as the terminal's table."""
    lines, rows = [], []
    for n, o in doc["outputs"].items():
        if not isinstance(o, dict):
            continue
        band = o.get("band_hz") or [None, None]
        lines.append(f"<li><b>{html.escape(n)}</b> per {html.escape(str(doc.get('input')))}: "
                     f"{html.escape(str(o.get('method')))}, {o.get('points')} lines from {sig(band[0])} to "
                     f"{sig(band[1])} Hz, coherence median {sig(o.get('coherence_median'), 3)}, min "
                     f"{sig(o.get('coherence_min'), 3)}</li>")
        rows.append([html.escape(n), html.escape(str(o.get("method"))), sig(o.get("averages")), sig(o.get("points")),
                     f"{sig(band[0])} – {sig(band[1])}", sig(o.get("coherence_median"), 3),
                     sig(o.get("std_rel_median"), 3), html.escape(str(o.get("file")))])
    return lines, _table(["output", "method", "averages", "points", "band [Hz]", "coherence median",
                          "std/|H| median", "file"], rows, "FRFs")


def _messages(messages) -> str:
    """The run's warnings, notes and unmet targets, as the terminal prints them (one line each)."""
    items = []
    for m in messages or ():
        cls = ("bad" if m.startswith(("UNMET", "DISAGREE")) or "UNSTABLE" in m else
               "warn" if m.startswith("warning") else "note")
        items.append(f"<li class='{cls}'>{html.escape(m)}</li>")
    return f"<h2>Messages</h2><ul class='msgs'>{''.join(items)}</ul>" if items else ""


def body(command: str, doc: dict) -> tuple[str, str]:
    """The summary's lines and the tables of a result document.

    Parameters
    ----------
    command : str
        The command.
    doc : dict
        Its main result document.

    Returns
    -------
    tuple of str
        ``(summary <ul> items, tables)``.
    """
    lines, tables = [], []
    ctrls = doc.get("controllers")
    if command == "export" and isinstance(ctrls, dict):
        ls, t = _export_section(ctrls)
        lines += ls
        tables.append(t)
    elif command == "simulate" and doc.get("mode") == "move" and isinstance(ctrls, dict):
        ls, t = _move_section(doc)
        lines += ls
        tables.append(t)
    elif command == "simulate" and isinstance(ctrls, dict):
        ls, t = _simulate_section(doc)
        lines += ls
        tables.append(t)
    elif command == "frf" and isinstance(doc.get("outputs"), dict):
        ls, t = _frf_section(doc)
        lines += ls
        tables.append(t)
    elif command == "optimize" and "controller" in doc:
        lines.append(verdict(doc["controller"], doc, doc.get("targets") or [], _units(doc)))
        if doc.get("interrupted"):
            lines.append("<li><span class='warn'>interrupted</span>: the best result so far</li>")
        if doc.get("converged") is False:
            lines.append(f"<li><span class='warn'>not converged</span>: {html.escape(str(doc.get('message', '')))}"
                         "</li>")
        tables += [_targets_table(doc.get("targets") or []), _weights_table(doc),
                   _controllers_tables({doc["controller"]: doc}, doc)]
    elif isinstance(ctrls, dict) and all(isinstance(c, dict) for c in ctrls.values()) and ctrls:
        lines += [verdict(n, {**c, "bandwidth_definition": doc.get("bandwidth_definition")}, None, _units(doc))
                  for n, c in ctrls.items()]
        tables.append(_controllers_tables(ctrls, doc))
    elif command == "robust" and "stable_fraction" in doc:
        lines.append(_robust_line(doc))
        tables.append(_percentiles_table(doc))
    elif command == "fit" and isinstance(doc.get("parameters"), dict):
        ls, t = _fit_tables(doc)
        lines += ls
        tables.append(t)
    if isinstance(doc.get("rows"), list):
        rows = [r for r in doc["rows"] if isinstance(r, dict)]
        for r in rows:
            name = r.get("controller") or r.get("folder") or r.get("name") or "row"
            lines.append(verdict(str(name), r))
        tables.append(_rows_table(rows))
    if not lines:
        scal = {k: v for k, v in doc.items() if isinstance(v, (int, float, str, bool)) and k != "schema_version"}
        lines += [f"<li>{html.escape(k)}: {sig(v)}</li>" for k, v in list(scal.items())[:12]]
    return "".join(lines), "".join(tables)


def write_report(folder: Path, command: str, doc: dict, messages=()) -> Path:
    """Write ``report.html`` into a results folder (after every other file).

    Parameters
    ----------
    folder : pathlib.Path
        The (temporary) results folder.
    command : str
        The nanotune command.
    doc : dict
        Its main result document.
    messages : sequence of str
        The run's warnings, notes, unmet targets and DISAGREE lines (what the terminal printed).

    Returns
    -------
    pathlib.Path
        The report.
    """
    figs = []
    order = list(CAPTIONS)  # the main figure of a command first (a fit's FRF against its model, not the correlation)
    for png in sorted(folder.rglob("*.png"), key=lambda p: (order.index(p.name) if p.name in order else len(order),
                                                             str(p))):
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        rel = str(png.relative_to(folder))
        cap = html.escape(CAPTIONS.get(png.name, ""))
        figs.append(f'<figure><img alt="{html.escape(rel)}" src="data:image/png;base64,{data}"><figcaption><b>'
                    f"{html.escape(rel)}</b> {cap}</figcaption></figure>")
    prov = {}
    if (folder / "provenance.json").is_file():
        try:
            prov = json.loads((folder / "provenance.json").read_text(encoding="utf-8"))
        except ValueError:
            prov = {}
    sub = " · ".join(html.escape(str(prov[k])) for k in ("config", "time_utc", "nanotune") if prov.get(k))
    raw = [f"<details><summary>result document (JSON)</summary><pre>"
           f"{html.escape(json.dumps(doc, indent=1, default=str)[:200_000])}</pre></details>"]
    for name in ("config.resolved.yaml", "provenance.json"):
        p = folder / name
        if p.is_file():
            raw.append(f"<details><summary>{name}</summary><pre>{html.escape(p.read_text(encoding='utf-8'))}</pre>"
                       "</details>")
    lines, tables = body(command, doc)
    page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>nanotune {html.escape(command)}"
            f"</title><style>{STYLE}</style></head><body><h1>nanotune {html.escape(command)}</h1>"
            f"<p class='sub'>{sub}</p><section id='summary'><h2>Summary</h2><ul>{lines}</ul>"
            f"{_messages(messages)}</section>"
            f"{tables}<h2>Figures</h2>{''.join(figs) or '<p>none</p>'}<h2>Raw documents</h2>{''.join(raw)}"
            "</body></html>")
    out = folder / "report.html"
    out.write_text(page, encoding="utf-8")
    return out
