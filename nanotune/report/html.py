"""``report.html``: one self-contained page per results folder, to hand to a colleague.

Tables from the command's result document (the figures the terminal shows: per controller, the
margins at every crossing, the targets of an optimisation), every PNG of the folder embedded as
base64, the resolved config and the provenance; no network resource.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

STYLE = """body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
pre{background:#f6f6f6;padding:1em;overflow-x:auto;font-size:12px}figure{margin:1.5em 0}"""


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if v is None:
        return "—"
    return html.escape(str(v))


def _table(rows: list[dict], title: str) -> str:
    if not rows:
        return ""
    cols = list(dict.fromkeys(k for r in rows for k in r))
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(r.get(c))}</td>" for c in cols) + "</tr>" for r in rows)
    return f"<h2>{html.escape(title)}</h2><table><tr>{head}</tr>{body}</table>"


def _scalars(d: dict) -> dict:
    return {k: v for k, v in d.items() if isinstance(v, (int, float, str, bool)) or v is None}


def tables(command: str, doc: dict) -> str:
    """The HTML tables of a result document."""
    out = []
    ctrls = doc.get("controllers")
    if isinstance(ctrls, dict):
        rows = [{"controller": n, **_scalars(c), **({"rms total [m]": c["rms_m"].get("total")}
                                                    if isinstance(c.get("rms_m"), dict) else {})}
                for n, c in ctrls.items() if isinstance(c, dict)]
        out.append(_table(rows, "controllers"))
        margins = [{"controller": n, **m} for n, c in ctrls.items() if isinstance(c, dict)
                   for m in c.get("margins") or []]
        out.append(_table(margins, "margins at every crossing (loop broken at the plant input)"))
    if isinstance(doc.get("targets"), list):
        out.append(_table(doc["targets"], "targets"))
    if isinstance(doc.get("rows"), list):
        out.append(_table([_scalars(r) for r in doc["rows"]], "results side by side"))
    top = {k: v for k, v in _scalars(doc).items()}
    out.append(_table([{"key": k, "value": v} for k, v in top.items()], f"{command}: summary"))
    return "".join(out)


def write_report(folder: Path, command: str, doc: dict) -> Path:
    """Write ``report.html`` into a results folder (after every other file).

    Parameters
    ----------
    folder : pathlib.Path
        The (temporary) results folder.
    command : str
        The nanotune command.
    doc : dict
        Its main result document.

    Returns
    -------
    pathlib.Path
        The report.
    """
    figs = []
    for png in sorted(folder.rglob("*.png")):
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        cap = html.escape(str(png.relative_to(folder)))
        figs.append(f'<figure><img alt="{cap}" src="data:image/png;base64,{data}"><figcaption>{cap}</figcaption>'
                    "</figure>")
    extra = []
    for name in ("config.resolved.yaml", "provenance.json"):
        p = folder / name
        if p.is_file():
            extra.append(f"<h2>{name}</h2><pre>{html.escape(p.read_text(encoding='utf-8'))}</pre>")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>nanotune {html.escape(command)}</title>"
            f"<style>{STYLE}</style></head><body><h1>nanotune {html.escape(command)}</h1>"
            f"{tables(command, doc)}<h2>figures</h2>{''.join(figs) or '<p>none</p>'}{''.join(extra)}"
            f"<h2>result document</h2><pre>{html.escape(json.dumps(doc, indent=1, default=str)[:200_000])}</pre>"
            "</body></html>")
    out = folder / "report.html"
    out.write_text(page, encoding="utf-8")
    return out
