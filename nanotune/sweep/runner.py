"""Running sweep jobs: one results folder per job, local process pool or Dask, resume.

Each job is the base config with its overrides applied (like ``--set``) and
validated; an invalid job is a failed job with its message. A job writes
into a hidden temporary folder beside its final one, writes
``manifest.json`` last and is then renamed to ``jobs/<sha256>``, where the
hash covers the resolved config, the command and its options: a folder
whose manifest carries its own hash is complete, and ``--resume`` skips it.

A resumed job is never trusted blindly: its stored result document is read
again and every requirement of the *current* sweep file is re-evaluated on
it; a job whose folder, manifest or result document is missing or unreadable
is run again.

Local runs use the common process pool (:mod:`nanotune.parallel.pool`: spawned
workers that ignore the terminal's Ctrl-C, run their BLAS on one thread and die
with the parent, so that neither SIGTERM nor SIGKILL of it leaves workers running). A
worker that dies (``BrokenProcessPool``) does not end the sweep: the pool is
rebuilt and the unfinished jobs are resubmitted, each at most ``retries``
more times. With a scheduler address the same job function runs on a Dask
distributed cluster, with Dask's own ``retries``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from nanotune.config.loader import load_data
from nanotune.config.overrides import set_path
from nanotune.errors import ConfigError, NanotuneError
from nanotune.io.results import locked_temp_folder, sweep_stale
from nanotune.parallel.cluster import run_tasks
from nanotune.parallel.pool import kill, process_pool
from nanotune.pipeline.portable import portable_data
from nanotune.report.html import write_report
from nanotune.runs.commands import COMMANDS
from nanotune.sweep.spec import SweepSpec, get_path


@dataclass
class Job:
    """One job of a sweep.

    Attributes
    ----------
    id : str
        ``job-0001`` ...
    overrides : dict
        Dotted key path -> value applied to the base config.
    data : dict or None
        The resolved config mapping (``None`` if it is invalid).
    error : str or None
        Validation message of an invalid job.
    sha256 : str
        Hash of resolved config, command and options (the folder name).
    """

    id: str
    overrides: dict
    data: dict | None
    error: str | None
    sha256: str = ""
    attempts: int = 0
    meta: dict = field(default_factory=dict)


def job_hash(data: dict, command: str, options: dict) -> str:
    """SHA-256 of a job's resolved config, command and options (canonical YAML)."""
    doc = {"config": data, "command": command, "options": options}
    return hashlib.sha256(yaml.safe_dump(doc, sort_keys=True).encode()).hexdigest()


def make_jobs(spec: SweepSpec, base_data: dict, base_dir: Path, sweep_file: str) -> list[Job]:
    """Expand a sweep into validated jobs.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    base_data : dict
        The base config mapping.
    base_dir : pathlib.Path
        Folder of the base config (for its relative paths).
    sweep_file : str
        Name for messages.

    Returns
    -------
    list of Job
        Jobs in order; invalid ones carry their error.
    """
    opts = spec.parsed_options().model_dump()
    jobs = []
    for i, ov in enumerate(spec.combinations(), start=1):
        jid = f"job-{i:04d}"
        data = copy.deepcopy(base_data)
        try:
            for k, v in ov.items():
                set_path(data, k, copy.deepcopy(v), origin=f"{sweep_file} ({jid})")
            loaded = load_data(data, f"{sweep_file} ({jid})", base=base_dir)
            resolved = portable_data(loaded)
            jobs.append(Job(jid, ov, resolved, None, job_hash(resolved, spec.command, opts)))
        except ConfigError as exc:
            jobs.append(Job(jid, ov, None, exc.one_line(), ""))
    return jobs


def is_complete(folder: Path, sha: str) -> dict | None:
    """The manifest of a complete job folder with this hash, else ``None``."""
    m = folder / "manifest.json"
    try:
        man = json.loads(m.read_text())
    except (OSError, ValueError):
        return None
    return man if isinstance(man, dict) and man.get("sha256") == sha and man.get("complete") else None


def resumed_row(folder: Path, payload: dict) -> dict | None:
    """The summary row of a complete job, its requirements re-evaluated against the current sweep file.

    Parameters
    ----------
    folder : pathlib.Path
        The job's folder.
    payload : dict
        The job's payload (command, current requirements).

    Returns
    -------
    dict or None
        The row, or ``None`` when the job must run again (no manifest, another
        hash, a missing or unreadable result document, or one whose SHA-256 is not
        the one the manifest recorded when the job wrote it).
    """
    man = is_complete(folder, payload["sha256"])
    if man is None or man.get("status") == "error":
        return None
    try:
        raw = (folder / COMMANDS[payload["command"]].result_file).read_bytes()
        if hashlib.sha256(raw).hexdigest() != man.get("result_sha256"):
            return None  # edited, truncated or written by a nanotune without the digest: run it again
        doc = json.loads(raw.decode("utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict):
        return None
    ok, req = evaluate_requirements(doc, payload["require"])
    return {"job": payload["id"], "sha256": payload["sha256"], "overrides": payload["overrides"],
            "status": "ok" if ok else "failed-requirement", "requirements": req,
            "metrics": job_metrics(payload, doc), "elapsed_s": man.get("elapsed_s", 0.0),
            "message": "", "resumed": True}


def evaluate_requirements(doc: dict, require: dict) -> tuple[bool, dict]:
    """Check thresholds on a result document.

    Parameters
    ----------
    doc : dict
        The job's result JSON.
    require : dict
        Dotted path -> ``{"min", "max"}``.

    Returns
    -------
    ok : bool
        Every requirement met.
    values : dict
        Path -> ``{"value", "min", "max", "ok"}``.
    """
    out, ok = {}, True
    for path, th in require.items():
        try:
            v = get_path(doc, path)
            v = float(v) if v is not None else None
        except (KeyError, IndexError, ValueError, TypeError):
            v = None
        good = v is not None and (th["min"] is None or v >= th["min"]) and (th["max"] is None or v <= th["max"])
        out[path] = {"value": v, "min": th["min"], "max": th["max"], "ok": bool(good)}
        ok &= bool(good)
    return ok, out


def job_metrics(payload: dict, doc: dict) -> dict:
    """The command's headline figures (:attr:`~nanotune.runs.commands.Command.metrics`) and the value ``best`` ranks by."""
    out = COMMANDS[payload["command"]].metrics(doc)
    key = payload.get("best")
    if key:
        try:
            v = get_path(doc, key)
            out[key] = float(v) if v is not None else None
        except (KeyError, IndexError, ValueError, TypeError):
            out[key] = None
    return out


def run_job(payload: dict) -> dict:
    """Run one job into its folder (in a worker process, local or on a Dask worker).

    Parameters
    ----------
    payload : dict
        ``id``, ``data``, ``command``, ``options``, ``sha256``, ``jobs_dir``,
        ``base_dir``, ``require``, ``overrides``.

    Returns
    -------
    dict
        The job's summary row (status ``ok``, ``failed-requirement`` or ``error``).
    """
    jobs_dir = Path(payload["jobs_dir"])
    with locked_temp_folder(jobs_dir, f".{payload['sha256'][:16]}.tmp-") as tmp:  # a live job's: never cleaned
        return _job_into(payload, tmp, jobs_dir / payload["sha256"])


def _job_into(payload: dict, tmp: Path, final: Path) -> dict:
    """Run a job into ``tmp``, then move it to ``final`` (removed on an error); the summary row."""
    t0 = time.perf_counter()
    row = {"job": payload["id"], "sha256": payload["sha256"], "overrides": payload["overrides"]}
    try:
        loaded = load_data(copy.deepcopy(payload["data"]), payload["id"], base=Path(payload["base_dir"]))
        doc = _run_command(payload["command"], payload["options"], loaded, tmp, payload["id"])
        write_report(tmp, payload["command"], doc)
        ok, req = evaluate_requirements(doc, payload["require"])
        row.update({"status": "ok" if ok else "failed-requirement", "requirements": req,
                    "metrics": job_metrics(payload, doc), "message": ""})
    except (NanotuneError, ArithmeticError, ValueError, KeyError) as exc:
        row.update({"status": "error", "requirements": {}, "metrics": {},
                    "message": str(exc) or exc.__class__.__name__})
    except Exception as exc:  # noqa: BLE001 - a job's bug must not end the sweep
        row.update({"status": "error", "requirements": {}, "metrics": {},
                    "message": f"{exc.__class__.__name__}: {exc}",
                    "traceback": traceback.format_exc(limit=5)})
    row["elapsed_s"] = time.perf_counter() - t0
    if row["status"] == "error":
        shutil.rmtree(tmp, ignore_errors=True)
        return row
    manifest = {**row, "complete": True, "command": payload["command"], "options": payload["options"],
                "result_sha256": hashlib.sha256((tmp / COMMANDS[payload["command"]].result_file).read_bytes()).hexdigest()}
    (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2, default=str) + "\n")
    if final.exists():
        shutil.rmtree(final, ignore_errors=True)
    tmp.rename(final)
    return row


def _run_command(command: str, options: dict, loaded, folder: Path, name: str) -> dict:
    cmd = COMMANDS[command]
    outcome = cmd.run(loaded, cmd.options.model_validate(options), folder)
    return outcome.doc


def payloads(jobs: list[Job], spec: SweepSpec, jobs_dir: Path, base_dir: Path) -> dict[str, dict]:
    """Worker payloads of the valid jobs, by job id."""
    opts = spec.parsed_options().model_dump()
    req = {k: v.model_dump() for k, v in spec.require.items()}
    return {j.id: {"id": j.id, "data": j.data, "command": spec.command, "options": opts, "sha256": j.sha256,
                   "jobs_dir": str(jobs_dir), "base_dir": str(base_dir), "require": req, "overrides": j.overrides,
                   "best": spec.best.key if spec.best else None}
            for j in jobs if j.data is not None}


def run_local(todo: dict[str, dict], workers: int, retries: int, on_done) -> None:
    """Run payloads on a local process pool, surviving dead workers.

    Parameters
    ----------
    todo : dict
        Job id -> payload.
    workers : int
        Processes.
    retries : int
        Further attempts for a job whose worker died.
    on_done : callable
        ``on_done(row)`` for every finished job (in completion order).
    """
    attempts = {k: 0 for k in todo}
    pending = dict(todo)
    pool = None
    while pending or pool is None:
        pool = process_pool(max(min(workers, len(pending)), 1))
        broken = False
        try:
            futs = {pool.submit(run_job, p): jid for jid, p in pending.items()}
            live = set(futs)
            while live:
                done, live = wait(live, timeout=0.2, return_when=FIRST_COMPLETED)
                for fu in done:
                    jid = futs[fu]
                    try:
                        row = fu.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    pending.pop(jid, None)
                    on_done(row)
                if broken:
                    break
        except KeyboardInterrupt:
            kill(pool)
            raise
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)
        if broken:
            kill(pool)
            for jid in list(pending):
                attempts[jid] += 1
                if attempts[jid] > retries:
                    p = pending.pop(jid)
                    on_done({"job": jid, "sha256": p["sha256"], "overrides": p["overrides"], "status": "error",
                             "requirements": {}, "metrics": {}, "elapsed_s": 0.0,
                             "message": f"worker died {attempts[jid]} times"})


def run_dask(todo: dict[str, dict], address: str | Any, retries: int, on_done) -> None:
    """Run payloads on a Dask distributed cluster.

    Parameters
    ----------
    todo : dict
        Job id -> payload.
    address : str or distributed.Client
        Scheduler address (``tcp://host:8786``) or an existing client.
    retries : int
        Dask retries per task.
    on_done : callable
        ``on_done(row)`` per finished job.
    """
    jobs = list(todo.items())

    def failed(i, exc):
        jid, p = jobs[i]
        on_done({"job": jid, "sha256": p.get("sha256", ""), "overrides": p.get("overrides", {}),
                 "status": "error", "requirements": {}, "metrics": {}, "elapsed_s": 0.0,
                 "message": f"{exc.__class__.__name__}: {exc}"})

    _, interrupted = run_tasks(address, run_job, [(p,) for _, p in jobs], "nanotune", lambda i, row: on_done(row),
                               retries, failed, [f"nanotune-{p['sha256'][:16]}-{jid}" for jid, p in jobs])
    if interrupted:
        raise KeyboardInterrupt


def clean_stale(jobs_dir: Path) -> None:
    """Remove the temporary folders interrupted jobs left (a live job's, of another sweep into the same folder, stays)."""
    sweep_stale(jobs_dir, marker=False)
