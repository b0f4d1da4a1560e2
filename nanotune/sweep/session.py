"""The ``nanotune sweep`` run: validation (exit 2 before any job), jobs, progress, summary, scatter plot.

Everything about the sweep file is checked before a job runs: the file, the
base config, the command's options, the job count (against ``--max-jobs``,
computed without expanding the grid) and the thresholds.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
from pathlib import Path

from pydantic import ValidationError

from nanotune.config.loader import load_config, load_data
from nanotune.config.messages import validation_error
from nanotune.config.overrides import set_path
from nanotune.config.yamlio import read_yaml_mapping
from nanotune.errors import ConfigError
from nanotune.io.results import check_replaceable, is_results_folder, to_jsonable, write_csv, write_marker
from nanotune.parallel.cluster import scheduler_address
from nanotune.report.drawing import Figures
from nanotune.report.html import write_report
from nanotune.runs.commands import COMMANDS
from nanotune.runs.common import with_schema
from nanotune.sweep.runner import clean_stale, make_jobs, payloads, resumed_row, run_dask, run_local
from nanotune.sweep.spec import SweepSpec, best_job, require_problem


def load_sweep(path: Path, max_jobs: int = 10_000) -> tuple[SweepSpec, dict, Path]:
    """Read and validate a sweep file and its base config.

    Parameters
    ----------
    path : pathlib.Path
        The sweep file.
    max_jobs : int
        The most jobs accepted.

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
    file = str(path)
    data, marks = read_yaml_mapping(path)
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, data, marks, file, SweepSpec) from None
    try:
        spec.parsed_options()
    except ValidationError as exc:
        err = validation_error(exc, data.get("options") or {}, marks.shifted("options"), file,
                               COMMANDS[spec.command].options)
        raise ConfigError(err.message, file, f"options.{err.key_path}" if err.key_path else "options",
                          err.line, err.column) from None
    base = Path(spec.base)
    if not base.is_absolute():
        base = path.parent / base
    loaded = load_config(base)
    n = spec.job_count()
    if n > max_jobs:
        raise ConfigError(f"the sweep has {n:,} jobs, more than --max-jobs {max_jobs:,}", file, "grid")
    _check_keys(spec, loaded.data, marks, file, base.parent)
    names = list(spec.options.get("controller") or loaded.config.controllers)
    names = [names] if isinstance(names, str) else names
    for key in spec.require:
        why = require_problem(spec.command, key, [str(n) for n in names])
        if why:
            _, line, col = marks.get(("require", key))
            raise ConfigError(why, file, f"require.{key}", line, col)
    if spec.best is not None:
        why = require_problem(spec.command, spec.best.key, [str(n) for n in names])
        if why:
            _, line, col = marks.get(("best", "key"))
            raise ConfigError(why, file, "best.key", line, col)
    if spec.command == "fit":  # data files of a fit sweep are relative to the sweep file
        opts = {k: (str(path.parent / v) if k in ("current", "position") and v and not Path(v).is_absolute() else v)
                for k, v in spec.options.items()}
        spec = spec.model_copy(update={"options": opts})
    return spec, loaded.data, base.parent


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
    doc = {"command": spec.command, "gate": spec.gate, "jobs": rows}
    if spec.best is not None:
        doc["best"] = best_job(rows, spec.best)
    _atomic_write(out / "summary.json", json.dumps(to_jsonable(with_schema(doc)), indent=2, default=str) + "\n")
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
    write_csv(tmp, header, lines)
    os.replace(tmp, out / "summary.csv")


def _check_keys(spec: SweepSpec, base_data: dict, marks, file: str, base_dir: Path) -> None:
    """Every grid and case key must name a key of the config: an unknown one is exit 2 before any job runs."""
    keys = {k: ("grid", k) for k in spec.grid}
    keys.update({k: ("cases", i, k) for i, c in enumerate(spec.cases) for k in c})
    for key, where in keys.items():
        value = spec.grid[key][0] if key in spec.grid else next(c[key] for c in spec.cases if key in c)
        data = copy.deepcopy(base_data)
        try:
            set_path(data, key, copy.deepcopy(value), origin=file)
            load_data(data, file, base=base_dir)
        except ConfigError as exc:
            if exc.message.startswith("unknown key") or exc.message.startswith("no list entry") \
                    or exc.message.startswith("index") or exc.message.startswith("cannot set"):
                _, line, col = marks.get(where)
                raise ConfigError(exc.message, file, ".".join(map(str, where[:1] + where[-1:])), line, col) from None


def _sweep_folder(dest: Path) -> Path:
    """The sweep's results folder: created with the marker, or an existing one nanotune created."""
    check_replaceable(dest)
    try:
        dest.mkdir(parents=True, exist_ok=True)
        if not is_results_folder(dest):
            write_marker(dest, "sweep")
        (dest / "jobs").mkdir(exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create {dest} ({exc.strerror or exc})", "--out") from None
    return dest / "jobs"


def _error_row(jid: str, j, message: str) -> dict:
    return {"job": jid, "sha256": getattr(j, "sha256", ""), "overrides": j.overrides, "status": "error",
            "requirements": {}, "metrics": {}, "elapsed_s": 0.0, "message": message}


def run_sweep(sweep: Path, workers: int | None, scheduler: str | None, resume: bool, out: Path | None,
              progress=None, max_jobs: int = 10_000, client=None) -> tuple[list[dict], Path, bool]:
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
        Skip jobs whose folder is complete with a matching hash (their requirements re-evaluated).
    out : pathlib.Path or None
        Results folder (default ``results/<sweep stem>/``).
    progress : callable, optional
        ``progress(task, done, total)``.
    max_jobs : int
        Refuse a sweep with more jobs (exit 2 before any job runs).
    client : distributed.Client, optional
        An existing Dask client (library use and tests).

    Returns
    -------
    rows : list of dict
        One summary row per job, in job order.
    dest : pathlib.Path
        The sweep's folder.
    interrupted : bool
        Whether Ctrl-C stopped it.
    """
    spec, base_data, base_dir = load_sweep(sweep, max_jobs)
    jobs = make_jobs(spec, base_data, base_dir, str(sweep))
    dest = out if out is not None else Path("results") / sweep.stem
    jobs_dir = _sweep_folder(Path(dest))
    clean_stale(jobs_dir)
    rows: dict[str, dict] = {j.id: _error_row(j.id, j, j.error) for j in jobs if j.data is None}
    todo = payloads(jobs, spec, jobs_dir, base_dir)
    if resume:
        for jid in list(todo):
            row = resumed_row(jobs_dir / todo[jid]["sha256"], todo[jid])
            if row is not None:
                rows[jid] = row
                del todo[jid]
    address = scheduler_address(scheduler)
    task = f"sweep {sweep.name} ({spec.command})"
    state = {"done": 0}

    def on_done(row):
        rows[row["job"]] = row
        state["done"] += 1
        if progress:
            progress(task, state["done"], len(todo))

    interrupted = False
    display = progress if hasattr(progress, "__enter__") else contextlib.nullcontext()
    with display:
        if progress:
            progress(task, 0, len(todo))
        try:
            if todo:
                if client is not None or address:
                    run_dask(todo, client if client is not None else address, spec.retries, on_done)
                else:
                    run_local(todo, workers or os.cpu_count() or 1, spec.retries, on_done)
        except KeyboardInterrupt:
            interrupted = True
            clean_stale(jobs_dir)
    ordered = [rows.get(j.id) or {**_error_row(j.id, j, "interrupted"), "status": "not-run"} for j in jobs]
    write_summary(Path(dest), ordered, spec)
    if spec.command in ("budget", "optimize"):
        figs = Figures()
        figs.add("nanotune.report.sweepplots:plot_scatter", Path(dest) / "scatter.png", ordered, spec.command, dpi=120)
        figs.draw()
    write_report(Path(dest), "sweep", {"command": spec.command, "jobs": len(ordered),
                                       "ok": sum(r["status"] == "ok" for r in ordered),
                                       "rows": [{k: r.get(k) for k in ("job", "status", "message")} | r.get("metrics", {})
                                                for r in ordered]})
    return ordered, Path(dest), interrupted
