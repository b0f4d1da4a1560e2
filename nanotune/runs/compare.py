"""``nanotune compare``: the controllers of several budget results side by side, with differences and overlays.

Each result is a results folder (or its ``budget.json``). The table and ``compare.json`` come from
the ``budget.json`` files; the overlaid |S|, |T| and cumulative PSDs re-analyse the design each
folder reports: an optimize folder's ``tuned.yaml`` (the tuned design, not the start), else its
``config.resolved.yaml`` (portable: tables inlined). Each row carries ``reanalysed`` (``f3db_hz``,
``rms_total_m`` of the drawn design, and ``from``), and a re-analysis that leaves the table's
figures by more than 0.5 % is a warning. A result without either file appears in the table only.
"""

from __future__ import annotations

import json
from pathlib import Path

from nanotune.config.loader import load_config
from nanotune.errors import ConfigError
from nanotune.io.files import read_text
from nanotune.pipeline.system import analyse_config, build_system
from nanotune.report.terminal import compare_table
from nanotune.runs.result import CommandResult, FigureSpec, make_result, write_result

#: a drawn design's figures may leave its table's by this much (relative) before compare warns
REANALYSED_TOLERANCE = 0.005
FIGURES = ("f3db_hz", "bandwidth_s_hz", "t_peak_db", "s_peak_db", "s_1hz", "modulus_margin")


def _budget(path: Path) -> tuple[dict, Path]:
    p = Path(path)
    f = p / "budget.json" if p.is_dir() else p
    try:
        doc = json.loads(read_text(f))
    except ValueError:
        raise ConfigError("not a JSON document (expected a budget.json)", str(f)) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("controllers"), dict):
        raise ConfigError("no controllers in it (expected the budget.json of nanotune budget)", str(f))
    return doc, f.parent


def _rows(label: str, doc: dict) -> list[dict]:
    out = []
    for name, c in doc["controllers"].items():
        row = {"result": label, "controller": name, "stable": c.get("stable")}
        row.update({k: c.get(k) for k in FIGURES})
        row["rms_total_m"] = (c.get("rms_m") or {}).get("total")
        out.append(row)
    return out


def compare_into(results: list[Path], folder: Path) -> CommandResult:
    """:func:`compare`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(compare(results), folder)


def compare(results: list[Path]) -> CommandResult:
    """``compare`` (computes): ``compare.json`` and ``compare_st.png``, ``compare_cumulative.png``.

    Parameters
    ----------
    results : list of pathlib.Path
        Results folders (or their ``budget.json``), at least two.

    Returns
    -------
    CommandResult
        ``compare.json``: one row per result and controller, and each figure's difference from the first
        result's row of the same controller (absolute; ``rms_total_m`` also relative); ``data`` the rows.
    """
    if len(results) < 2:
        raise ConfigError("give at least two results folders (or budget.json files) to compare", "compare")
    rows, analyses, labels, msgs = [], [], [], []
    for path in results:
        doc, base = _budget(path)
        label = str(path)
        mine = _rows(label, doc)
        rows += mine
        cfg = next((base / n for n in ("tuned.yaml", "config.resolved.yaml") if (base / n).is_file()), None)
        if cfg is None:
            continue
        system = build_system(load_config(cfg).config)
        for a in analyse_config(system, [n for n in doc["controllers"] if n in system.config.controllers]):
            analyses.append(a)
            labels.append(f"{Path(label).name}: {a.name}")
            row = next(r for r in mine if r["controller"] == a.name)
            total = a.budget.rms_m.get("total") if a.stable else None
            row["reanalysed"] = {"from": cfg.name, "f3db_hz": a.f3db_hz if a.stable else None, "rms_total_m": total}
            for k, got in (("f3db_hz", row["reanalysed"]["f3db_hz"]), ("rms_total_m", total)):
                want = row.get(k)
                if got is not None and want and abs(got / want - 1) > REANALYSED_TOLERANCE:
                    msgs.append(f"warning: {label}: {a.name}: {k} re-analysed from {cfg.name} is {got:.4g}, the "
                                f"table's {want:.4g}: the folder's files disagree (edited by hand?)")
    first = {r["controller"]: r for r in rows if r["result"] == rows[0]["result"]}
    for r in rows:
        ref = first.get(r["controller"])
        r["diff"] = {}
        if ref is not None and r is not ref:
            for k in (*FIGURES, "rms_total_m"):
                if r.get(k) is not None and ref.get(k) is not None:
                    r["diff"][k] = r[k] - ref[k]
            if r.get("rms_total_m") and ref.get("rms_total_m"):
                r["diff"]["rms_total_rel"] = r["rms_total_m"] / ref["rms_total_m"] - 1
    figures = ()
    if analyses:
        renamed = [a.__class__(**{**a.__dict__, "name": lab}) for a, lab in zip(analyses, labels, strict=True)]
        figures = (FigureSpec("compare_st.png", "nanotune.report.plots:plot_st", (analyses, labels)),
                   FigureSpec("compare_cumulative.png", "nanotune.report.plots:plot_cumulative", (renamed,)))
    return make_result("compare", {"results": [str(p) for p in results], "rows": rows}, "compare.json",
                       messages=tuple(msgs), data=rows, figures=figures, tables=lambda r: [compare_table(r.data)])
