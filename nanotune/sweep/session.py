"""The ``nanotune sweep`` run: validation (exit 2), jobs, progress, summary, scatter plot, exit status."""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

from pydantic import ValidationError
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from nanotune.config.loader import _Marks, read_yaml_mapping, validation_error
from nanotune.errors import ConfigError
from nanotune.io.results import to_jsonable
from nanotune.sweep.runner import clean_stale, is_complete, make_jobs, payloads, run_dask, run_local
from nanotune.sweep.spec import OPTIONS, SweepSpec


def load_sweep(path: Path) -> tuple[SweepSpec, dict, Path]:
    """Read and validate a sweep file and its base config.

    Parameters
    ----------
    path : pathlib.Path
        The sweep file.

    Returns
    -------
    spec : SweepSpec
        The sweep.
    base_data : dict
        The base config mapping (validated).
    base_dir : pathlib.Path
        Folder of the base config.

    Raises
    ------
    ConfigError
        A bad sweep file or base config (exit 2 before any job runs).
    """
    from nanotune.config.loader import load_config

    file = str(path)
    data, marks = read_yaml_mapping(path)
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, data, marks, file, SweepSpec) from None
    try:
        spec.parsed_options()
    except ValidationError as exc:
        err = validation_error(exc, data.get("options") or {}, _shift(marks, "options"), file,
                               OPTIONS[spec.command])
        raise ConfigError(err.message, file, f"options.{err.key_path}" if err.key_path else "options",
                          err.line, err.column) from None
    base = Path(spec.base)
    if not base.is_absolute():
        base = path.parent / base
    loaded = load_config(base)
    return spec, loaded.data, base.parent


def _shift(marks: _Marks, prefix: str) -> _Marks:
    out = _Marks()
    for k, v in marks.pos.items():
        if k and k[0] == prefix:
            out.pos[k[1:]] = v
    out.pos[()] = marks.pos.get((prefix,), (None, None, None))
    return out


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_summary(out: Path, rows: list[dict], spec: SweepSpec) -> None:
    """Write ``summary.json`` and ``summary.csv`` (one row per job).

    Parameters
    ----------
    out : pathlib.Path
        Sweep results folder.
    rows : list of dict
        Job rows in job order.
    spec : SweepSpec
        The sweep (grid keys, requirements).
    """
    _atomic_write(out / "summary.json", json.dumps(to_jsonable({"command": spec.command, "jobs": rows}),
                                                   indent=2, default=str) + "\n")
    okeys = list(dict.fromkeys([k for r in rows for k in r.get("overrides", {})]))
    mkeys = list(dict.fromkeys([k for r in rows for k in r.get("metrics", {})]))
    rkeys = list(spec.require)
    mkeys = [k for k in mkeys if k not in rkeys]  # a required value already has its column
    header = ["job", "sha256", "status", *okeys]
    for k in rkeys:
        header += [k, f"{k}.min", f"{k}.max", f"{k}.ok"]
    header += mkeys + ["elapsed_s", "message"]
    lines = []
    for r in rows:
        row = [r["job"], r.get("sha256", ""), r["status"]]
        row += [json.dumps(r.get("overrides", {}).get(k)) if k in r.get("overrides", {}) else "" for k in okeys]
        for k in rkeys:
            q = r.get("requirements", {}).get(k, {})
            th = spec.require[k]
            row += [q.get("value", ""), th.min if th.min is not None else "", th.max if th.max is not None else "",
                    q.get("ok", "")]
        row += [r.get("metrics", {}).get(k, "") for k in mkeys]
        row += [f"{r.get('elapsed_s', 0.0):.3f}", r.get("message", "")]
        lines.append(["" if v is None else v for v in row])
    tmp = out / ".summary.csv.tmp"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(lines)
    os.replace(tmp, out / "summary.csv")


def run_sweep(sweep: Path, workers: int | None, scheduler: str | None, resume: bool, out: Path | None,
              console: Console, client=None) -> int:
    """Run ``nanotune sweep``.

    Parameters
    ----------
    sweep : pathlib.Path
        Sweep file.
    workers : int or None
        Local processes (default: the number of cores).
    scheduler : str or None
        Dask scheduler address (or ``DASK_SCHEDULER_ADDRESS``); local pool when absent.
    resume : bool
        Skip jobs whose folder is complete with a matching hash.
    out : pathlib.Path or None
        Results folder (default ``results/<sweep stem>/``).
    console : rich.console.Console
        Where to print.
    client : distributed.Client, optional
        An existing Dask client (library use and tests).

    Returns
    -------
    int
        0 when every job ran and met every requirement, 1 otherwise, 130 when interrupted.
    """
    from nanotune.report.sweepplots import plot_scatter

    spec, base_data, base_dir = load_sweep(sweep)
    jobs = make_jobs(spec, base_data, base_dir, str(sweep))
    dest = out if out is not None else Path("results") / sweep.stem
    jobs_dir = dest / "jobs"
    jobs_dir.mkdir(parents=True, exist_ok=True)
    clean_stale(jobs_dir)
    rows: dict[str, dict] = {}
    for j in jobs:
        if j.data is None:
            rows[j.id] = {"job": j.id, "sha256": "", "overrides": j.overrides, "status": "error",
                          "requirements": {}, "metrics": {}, "elapsed_s": 0.0, "message": j.error}
    todo = payloads(jobs, spec, jobs_dir, base_dir)
    if resume:
        for jid in list(todo):
            man = is_complete(jobs_dir / todo[jid]["sha256"], todo[jid]["sha256"])
            if man is not None:
                rows[jid] = {k: man[k] for k in ("job", "sha256", "overrides", "status", "requirements", "metrics",
                                                 "elapsed_s", "message") if k in man}
                rows[jid]["job"] = jid
                rows[jid]["resumed"] = True
                del todo[jid]
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    n_workers = workers or os.cpu_count() or 1
    interrupted = False
    t0 = time.perf_counter()
    skipped = len(jobs) - len(todo) - sum(1 for j in jobs if j.data is None)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("failed {task.fields[failed]}"), TextColumn("{task.fields[rate]}"),
                  TimeElapsedColumn(), TimeRemainingColumn(), console=console) as prog:
        task = prog.add_task(f"sweep {sweep.name} ({spec.command})", total=len(todo), failed=0, rate="")
        state = {"done": 0, "failed": 0}

        def on_done(row):
            rows[row["job"]] = row
            state["done"] += 1
            state["failed"] += row["status"] != "ok"
            rate = state["done"] / max(time.perf_counter() - t0, 1e-9)
            prog.update(task, completed=state["done"], failed=state["failed"], rate=f"{rate:.2f} jobs/s")

        def ordered_rows():
            return [rows.get(j.id) or {"job": j.id, "sha256": j.sha256, "overrides": j.overrides,
                                       "status": "not-run", "requirements": {}, "metrics": {}, "elapsed_s": 0.0,
                                       "message": "interrupted"} for j in jobs]

        plotted = {"done": False}
        scatter = spec.command in ("budget", "optimize")

        def after(submit):
            # the scatter plot on a warm worker: the parent never imports matplotlib
            if scatter:
                submit(plot_scatter, ordered_rows(), spec.command, dest / "scatter.png").result()
                plotted["done"] = True

        try:
            if todo:
                if client is not None or address:
                    run_dask(todo, client if client is not None else address, spec.retries, on_done)
                else:
                    run_local(todo, n_workers, spec.retries, on_done, after)
        except KeyboardInterrupt:
            interrupted = True
            clean_stale(jobs_dir)
    ordered = ordered_rows()
    write_summary(dest, ordered, spec)
    if scatter and not plotted["done"]:
        from nanotune.report.sweepplots import plot_scatter as _plot

        _plot(ordered, spec.command, dest / "scatter.png")
    n_ok = sum(r["status"] == "ok" for r in ordered)
    console.print(f"{n_ok}/{len(ordered)} jobs ok" + (f", {skipped} resumed" if skipped else "")
                  + f"; summary in {dest}/summary.csv")
    for r in ordered:
        if r["status"] != "ok":
            why = r.get("message") or ", ".join(f"{k} = {v['value']}" for k, v in r.get("requirements", {}).items()
                                                if not v.get("ok"))
            console.print(f"[red]{r['job']}[/red] {r['status']}: {why}", markup=True, highlight=False)
    if interrupted:
        return 130
    return 0 if n_ok == len(ordered) else 1
