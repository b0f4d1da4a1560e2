"""`nanotune sweep` and `nanotune robust`."""

import csv
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from nanotune.cli import app

from .conftest import PAPER

runner = CliRunner()


def _sweep(tmp_path, body: str):
    p = tmp_path / "sweep.yaml"
    p.write_text(f"base: {PAPER}\n" + body)
    return p


FOUR_JOBS = """command: budget
options: {controller: [lqg_i]}
grid:
  analysis.grid.points: [300]
  plant.m: [0.047, 0.06]
cases:
  - {controllers.lqg_i.R: 1.0}
  - {controllers.lqg_i.R: 1.0e+4}
require:
  controllers.lqg_i.f3db_hz: {min: 650}
  controllers.lqg_i.rms_m.total: {max: 1.0e-9}
"""


@pytest.fixture(scope="module")
def four(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sw")
    p = _sweep(tmp, FOUR_JOBS)
    out = tmp / "out"
    r = runner.invoke(app, ["sweep", str(p), "--workers", "2", "--out", str(out)])
    return p, out, r


@pytest.mark.slow
def test_four_job_sweep_with_a_failed_requirement(four):
    _, out, r = four
    assert r.exit_code == 1, r.output
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [x["job"] for x in rows] == ["job-0001", "job-0002", "job-0003", "job-0004"]
    by = {(x["plant.m"], x["controllers.lqg_i.R"]): x for x in rows}
    # R = 1e4 makes control 1e4 times dearer: the bandwidth collapses below the 650 Hz requirement
    for m in ("0.047", "0.06"):
        assert by[(m, "1.0")]["status"] == "ok"
        assert by[(m, "10000.0")]["status"] == "failed-requirement"
        assert by[(m, "10000.0")]["controllers.lqg_i.f3db_hz.ok"] == "False"
        assert float(by[(m, "10000.0")]["controllers.lqg_i.f3db_hz"]) < 650
        assert float(by[(m, "1.0")]["controllers.lqg_i.f3db_hz"]) == pytest.approx(700, rel=0.03)
    assert by[("0.047", "1.0")]["controllers.lqg_i.f3db_hz.min"] == "650.0"
    s = json.loads((out / "summary.json").read_text())
    assert len(s["jobs"]) == 4
    assert (out / "scatter.png").is_file()
    assert (out / "report.html").is_file()
    for row in s["jobs"]:
        assert (out / "jobs" / row["sha256"] / "manifest.json").is_file()
        assert (out / "jobs" / row["sha256"] / "budget.json").is_file()
        assert (out / "jobs" / row["sha256"] / "report.html").is_file()


@pytest.mark.slow
def test_resume_runs_nothing_the_second_time(four):
    p, out, _ = four
    before = {x.name: x.stat().st_mtime_ns for x in (out / "jobs").iterdir()}
    r = runner.invoke(app, ["sweep", str(p), "--resume", "--out", str(out)])
    assert r.exit_code == 1
    assert "4 resumed" in r.output
    after = {x.name: x.stat().st_mtime_ns for x in (out / "jobs").iterdir()}
    assert before == after


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_results(four, tmp_path):
    distributed = pytest.importorskip("distributed")
    from nanotune.sweep.session import run_sweep

    p, out, _ = four
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        rows, _, interrupted = run_sweep(p, None, None, False, tmp_path / "dask", client=client)
    assert not interrupted
    assert [r["status"] for r in rows].count("ok") < len(rows)  # the failed requirement of the fixture
    a = json.loads((out / "summary.json").read_text())["jobs"]
    b = json.loads((tmp_path / "dask" / "summary.json").read_text())["jobs"]
    for x, y in zip(a, b, strict=True):
        assert x["sha256"] == y["sha256"]
        assert x["status"] == y["status"]
        assert x["metrics"] == y["metrics"]


@pytest.mark.slow
def test_a_dying_worker_does_not_end_the_sweep(tmp_path):
    """A pool worker is killed from outside (SIGKILL) while a job runs: the job is retried, the sweep completes."""
    import multiprocessing
    import os
    import signal
    import threading

    p = _sweep(tmp_path, "command: budget\noptions: {controller: [cc]}\ngrid:\n  analysis.grid.points: [200]\n"
                         "  plant.m: [0.045, 0.047, 0.049, 0.051]\n")
    jobs = tmp_path / "o" / "jobs"
    killed = []
    finished = threading.Event()

    def killer():  # waits for a state (a job running in a worker), not for a time
        while not finished.is_set():
            if jobs.is_dir() and any(jobs.glob(".*.tmp-*")):
                kids = multiprocessing.active_children()
                if kids:
                    os.kill(kids[0].pid, signal.SIGKILL)
                    killed.append(kids[0].pid)
                    return
            finished.wait(0.005)

    t = threading.Thread(target=killer)
    t.start()
    try:
        r = runner.invoke(app, ["sweep", str(p), "--workers", "2", "--out", str(tmp_path / "o")])
    finally:
        finished.set()
        t.join()
    assert killed, "no worker was killed"
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader((tmp_path / "o" / "summary.csv").open()))
    assert [x["status"] for x in rows] == ["ok"] * 4


@pytest.mark.slow
def test_invalid_job_is_a_failed_job(tmp_path):
    p = _sweep(tmp_path, "command: budget\noptions: {controller: [cc]}\ngrid:\n  analysis.grid.points: [200]\n"
                         "  plant.m: [0.047, -1.0]\n")
    r = runner.invoke(app, ["sweep", str(p), "--workers", "1", "--out", str(tmp_path / "o")])
    assert r.exit_code == 1
    rows = list(csv.DictReader((tmp_path / "o" / "summary.csv").open()))
    assert rows[0]["status"] == "ok"
    assert rows[1]["status"] == "error"
    assert "plant.m" in rows[1]["message"]
    assert "greater than 0" in rows[1]["message"]


@pytest.mark.parametrize(("body", "words"), [
    ("command: budgett\n", "command"),
    ("command: budget\ngridd: {plant.m: [1]}\n", "did you mean 'grid'"),
    ("command: budget\noptions: {controllr: [cc]}\n", "options.controllr"),
    ("command: budget\nrequire: {controllers.cc.f3db_hz: {}}\n", "give min and/or max"),
    ("command: budget\ngrid: {plant.m: []}\n", "no values"),
    ("command: [budget\n", "malformed YAML"),
])
def test_malformed_sweep_exits_2(tmp_path, body, words):
    p = _sweep(tmp_path, body)
    r = runner.invoke(app, ["sweep", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert words in r.output
    assert str(p) in r.output
    assert not (tmp_path / "o" / "summary.csv").exists()


def test_missing_base_config_exits_2(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("base: nowhere.yaml\ncommand: budget\n")
    r = runner.invoke(app, ["sweep", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "nowhere.yaml: file not found" in r.output


def test_robust_table_ii_lqg_i(tmp_path):
    out = tmp_path / "rob"
    r = runner.invoke(app, ["robust", str(PAPER), "--controller", "lqg_i", "--samples", "100", "--spread", "0.15",
                            "--set", "analysis.grid.points=400", "--workers", "2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads((out / "robust.json").read_text())
    assert d["samples"] == 100
    assert d["spread"] == 0.15
    # paper Sec. V-A: with +-15 % on the plant parameters every case stayed stable
    assert d["stable_fraction"] == 1.0
    assert len(d["parameters"]) == 15
    assert "V_s" not in d["parameters"]
    for k in ("f3db_hz", "s_peak_db", "rms_m_total"):
        assert d[k]["p5"] <= d[k]["p50"] <= d[k]["p95"]
    assert set(d["worst"]["parameters"]) == set(d["parameters"])
    assert all(abs(v) <= 0.15 for v in d["worst"]["relative"].values())
    assert (out / "robust_histograms.png").is_file()
    rows = (out / "robust_samples.csv").read_text().splitlines()
    assert len(rows) == 101


def test_robust_is_reproducible_and_parameters_selectable(tmp_path):
    docs = []
    for k in range(2):
        out = tmp_path / f"r{k}"
        r = runner.invoke(app, ["robust", str(PAPER), "--controller", "cc", "--samples", "12", "--parameter", "m",
                                "--parameter", "k", "--seed", "3", "--set", "analysis.grid.points=300",
                                "--out", str(out)])
        assert r.exit_code == 0, r.output
        docs.append(json.loads((out / "robust.json").read_text()))
    assert docs[0] == docs[1]
    assert docs[0]["parameters"] == ["m", "k"]
    r = runner.invoke(app, ["robust", str(PAPER), "--parameter", "mass", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2
    assert "'mass' is not a varied parameter" in r.output


TWO_OK = """command: budget
options: {controller: [lqg_i]}
grid:
  analysis.grid.points: [300]
  plant.m: [0.047, 0.05]
require:
  controllers.lqg_i.f3db_hz: {min: 650}
"""


@pytest.mark.slow
def test_resume_re_evaluates_tightened_requirements_and_reruns_broken_jobs(tmp_path):
    p = _sweep(tmp_path, TWO_OK)
    out = tmp_path / "o"
    r = runner.invoke(app, ["sweep", str(p), "--workers", "1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    # tighten the requirement: the stored results fail it, and --resume must say so (exit 1, jobs named)
    p.write_text(p.read_text().replace("{min: 650}", "{min: 650, max: 650.5}"))
    r = runner.invoke(app, ["sweep", str(p), "--resume", "--workers", "1", "--out", str(out)])
    assert r.exit_code == 1, r.output
    assert "2 resumed" in r.output
    assert "job-0001 failed-requirement" in r.output
    assert "job-0002 failed-requirement" in r.output
    # a job whose result document was garbled is run again, not counted as resumed
    jobs = json.loads((out / "summary.json").read_text())["jobs"]
    (out / "jobs" / jobs[0]["sha256"] / "budget.json").write_text("{garbled")
    p.write_text(p.read_text().replace("{min: 650, max: 650.5}", "{min: 650}"))
    r = runner.invoke(app, ["sweep", str(p), "--resume", "--workers", "1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "1 resumed" in r.output
    assert json.loads((out / "jobs" / jobs[0]["sha256"] / "budget.json").read_text())["schema_version"] == 1
    # a stored result edited into valid JSON (an unstable design marked stable, a negative rms) fails its digest
    f = out / "jobs" / jobs[1]["sha256"] / "budget.json"
    doc = json.loads(f.read_text())
    doc["controllers"]["lqg_i"]["rms_m"]["total"] = -5e-9
    doc["controllers"]["lqg_i"]["stable"] = True
    f.write_text(json.dumps(doc, indent=2) + "\n")
    r = runner.invoke(app, ["sweep", str(p), "--resume", "--workers", "1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "1 resumed" in r.output  # the other one: its digest matches
    assert json.loads(f.read_text())["controllers"]["lqg_i"]["rms_m"]["total"] > 0


@pytest.mark.parametrize(("body", "words"), [
    ("command: budget\ngrid:\n" + "".join(f"  plant.m{i}: [{', '.join(['0.047'] * 10)}]\n" for i in range(8)),
     "more than --max-jobs"),
    ("command: budget\nrequire:\n  controllers.lqg_i.f3db: {min: 1}\n", "did you mean 'f3db_hz'"),
    ("command: budget\nrequire:\n  controllers.nope.f3db_hz: {min: 1}\n", "unknown controller 'nope'"),
    ("command: budget\nrequire:\n  controllers.lqg_i.f3db_hz: {min: 2, max: 1}\n", "min must not exceed max"),
    ("command: optimize\nrequire:\n  costt: {max: 1}\n", "did you mean 'cost'"),
    ("command: budget\nbest: {key: controllers.lqg_i.f3db}\n", "best.key"),
    ("command: budget\nbest: {key: controllers.lqg_i.f3db_hz, goal: most}\n", "best.goal"),
])
def test_sweep_problems_are_exit_2_before_any_job(tmp_path, body, words):
    p = _sweep(tmp_path, body)
    r = runner.invoke(app, ["sweep", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert words in r.output
    assert not (tmp_path / "o").exists()


def test_sweep_out_on_a_file_is_refused(tmp_path):
    p = _sweep(tmp_path, "command: budget\n")
    f = tmp_path / "f.txt"
    f.write_text("keep")
    r = runner.invoke(app, ["sweep", str(p), "--out", str(f)])
    assert r.exit_code == 2
    assert f.read_text() == "keep"


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_killing_the_sweep_parent_leaves_no_worker(tmp_path, sig):
    import os
    import signal
    import subprocess
    import sys
    import time

    body = "command: robust\noptions: {samples: 400}\ngrid:\n  plant.m: [0.045, 0.046, 0.047, 0.048]\n"
    p = _sweep(tmp_path, body)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "nanotune", "sweep", str(p), "--workers", "2", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def children():
        r = subprocess.run(["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True)
        return [int(x) for x in r.stdout.split()]

    kids = []
    for _ in range(600):  # until both workers run a job
        kids = children()
        if len(kids) >= 2 and any((out / "jobs").glob(".*.tmp-*")):
            break
        time.sleep(0.05)
    assert kids, "the sweep started no worker"
    proc.send_signal(getattr(signal, sig))
    proc.wait(timeout=30)

    def alive():
        live = []
        for pid in kids:
            try:
                os.kill(pid, 0)
                with open(f"/proc/{pid}/stat") as fh:
                    if fh.read().split()[2] != "Z":
                        live.append(pid)
            except (ProcessLookupError, FileNotFoundError):
                pass
        return live

    for _ in range(600):  # polled: the workers end on their own once their parent is gone
        if not alive():
            break
        time.sleep(0.05)
    assert alive() == []


@pytest.mark.slow
def test_a_sweep_runs_simulate_and_fit_jobs(tmp_path):
    """The options of every command are one contract: simulate and fit run as sweep jobs too."""
    p = _sweep(tmp_path, "command: simulate\noptions: {controller: [lqg_i], duration: 0.05, realizations: 2}\n"
                         "grid:\n  analysis.grid.points: [200]\n")
    r = runner.invoke(app, ["sweep", str(p), "--workers", "1", "--out", str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    job = json.loads((tmp_path / "s" / "summary.json").read_text())["jobs"][0]
    assert job["metrics"]["lqg_i.rms_sim_m_total"] > 0
    frf = Path(__file__).parent / "references" / "frf_current.csv"
    (tmp_path / "frf.csv").write_text(frf.read_text())
    p = _sweep(tmp_path, "command: fit\noptions: {current: frf.csv, model: constant_inductance}\n"
                         "require:\n  residual_rms_db: {max: 5}\n")
    r = runner.invoke(app, ["sweep", str(p), "--workers", "1", "--out", str(tmp_path / "f")])
    assert r.exit_code == 0, r.output


@pytest.mark.slow
def test_robust_reports_the_nominal_figures(tmp_path):
    r = runner.invoke(app, ["robust", str(PAPER), "--samples", "4", "--set", "analysis.grid.points=400",
                            "--out", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output
    nom = json.loads((tmp_path / "r" / "robust.json").read_text())["nominal"]
    b = runner.invoke(app, ["budget", str(PAPER), "--controller", "lqg_i", "--set", "analysis.grid.points=400",
                            "--out", str(tmp_path / "b")])
    assert b.exit_code == 0, b.output
    c = json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]["lqg_i"]
    # robust evaluates without the refinement between grid points: 1e-3 on a 400-point grid
    assert nom["f3db_hz"] == pytest.approx(c["f3db_hz"], rel=1e-3)
    assert nom["rms_m_total"] == pytest.approx(c["rms_m"]["total"], rel=1e-3)


def test_robust_min_stable_fails_and_ranks_the_drivers(tmp_path):
    """The unconstrained 500 Hz stage is one drift away from instability: robust names what drives it."""
    stage = Path(__file__).parent / "data" / "stage500_tuned.yaml"
    r = runner.invoke(app, ["robust", str(stage), "--samples", "40", "--spread", "0.1",
                            "--set", "analysis.grid.points=300", "--out", str(tmp_path / "r")])
    assert r.exit_code == 1, r.output
    assert "UNMET stable fraction" in r.output
    d = json.loads((tmp_path / "r" / "robust.json").read_text())
    assert d["stable_fraction"] < 0.95
    corr = [x["rank_correlation"] for x in d["drivers"]]
    assert corr == sorted(corr, key=lambda c: -abs(c))
    assert abs(corr[0]) > 0.3  # one parameter clearly drives the spectral radius
    r = runner.invoke(app, ["robust", str(stage), "--samples", "10", "--spread", "0.1", "--min-stable", "0",
                            "--set", "analysis.grid.points=300", "--out", str(tmp_path / "r2")])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize(("body", "words"), [
    ("command: budget\ngrid:\n  plant.mass: [0.04]\n", "did you mean 'm'"),
    ("command: budget\ncases:\n  - {analysis.grid.pionts: 300}\n", "did you mean 'points'"),
    ("command: budget\ngrid:\n  noise.nope.white: [1.0e-12]\n", "no list entry named 'nope'"),
])
def test_unknown_grid_or_case_keys_are_exit_2_before_any_job(tmp_path, body, words):
    p = _sweep(tmp_path, body)
    r = runner.invoke(app, ["sweep", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert words in r.output
    assert f"{p}:" in r.output
    assert not (tmp_path / "o").exists()


def test_best_job_selects_among_the_jobs_meeting_every_requirement():
    from nanotune.sweep.spec import Best, best_job

    rows = [{"job": "a", "status": "ok", "metrics": {"k": 3.0}, "overrides": {"x": 1}},
            {"job": "b", "status": "failed-requirement", "metrics": {"k": 9.0}},
            {"job": "c", "status": "ok", "metrics": {"k": float("nan")}},
            {"job": "d", "status": "ok", "metrics": {"k": 5.0}, "overrides": {"x": 2}},
            {"job": "e", "status": "error", "metrics": {}}]
    assert best_job(rows, Best(key="k"))["job"] == "d"  # b is larger but missed a requirement; NaN never wins
    assert best_job(rows, Best(key="k", goal="min")) == {"job": "a", "key": "k", "goal": "min", "value": 3.0,
                                                         "overrides": {"x": 1}}
    assert best_job(rows[1:2], Best(key="k")) is None
    assert best_job(rows, None) is None
