"""`optimize --scheduler` and `robust --scheduler`: on a Dask LocalCluster, the same results as the local pool."""

import json

import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.parallel.cluster import scheduler_address

from .conftest import PAPER, assert_close_nested, assert_same_csv

runner = CliRunner()
OPT = ["optimize", str(PAPER), "--set", "analysis.grid.points=300", "--starts", "3", "--seed", "7",
       "--max-iter", "6"]
ROB = ["robust", str(PAPER), "--samples", "24", "--seed", "3", "--min-stable", "0",
       "--set", "analysis.grid.points=300"]


def _run(args, out):
    r = runner.invoke(app, [*args, "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out


def test_scheduler_address_rule(monkeypatch):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    assert scheduler_address(None) is None
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://10.0.0.1:8786")
    assert scheduler_address(None) == "tcp://10.0.0.1:8786"
    assert scheduler_address("tcp://h:1") == "tcp://h:1"  # the option wins


@pytest.mark.slow
def test_optimize_and_robust_on_a_cluster_match_the_local_pool(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    local_o = json.loads((_run([*OPT, "--workers", "2"], tmp_path / "lo") / "optimize.json").read_text())
    local_r = _run([*ROB, "--workers", "2"], tmp_path / "lr")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        addr = lc.scheduler_address
        dask_o = json.loads((_run([*OPT, "--scheduler", addr], tmp_path / "do") / "optimize.json").read_text())
        monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", addr)  # the environment variable, no option
        dask_r = _run(ROB, tmp_path / "dr")
    # the same starts run the same code: equal to rounding (docs/commands.md, "Reproducible"), not bit for bit
    assert_close_nested(local_o["weights"], dask_o["weights"])
    assert_close_nested([s["cost"] for s in local_o["starts"]], [s["cost"] for s in dask_o["starts"]])
    assert len(dask_o["starts"]) == 3
    a = json.loads((local_r / "robust.json").read_text())
    b = json.loads((dask_r / "robust.json").read_text())
    assert a["stable_fraction"] == b["stable_fraction"]
    rows = assert_same_csv(local_r / "robust_samples.csv", dask_r / "robust_samples.csv")
    assert len(rows) == 25  # a header and one row per draw


def test_a_bad_scheduler_is_a_one_line_error(tmp_path, monkeypatch):
    """An address Dask cannot use: the one-line error naming --scheduler, exit 2, no folder (an unreachable
    scheduler is the same error after the 10 s connection timeout)."""
    pytest.importorskip("distributed")
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    r = runner.invoke(app, [*OPT, "--scheduler", "nosuch://127.0.0.1:9", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "--scheduler" in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "o").exists()


def test_a_job_inside_a_sweep_does_not_read_the_environment(tmp_path, monkeypatch):
    """Only the command line reads DASK_SCHEDULER_ADDRESS: optimize_into (what a sweep job runs) stays local."""
    from nanotune.config import load_config
    from nanotune.runs.optimize import optimize_into
    from nanotune.runs.options import OptimizeOptions

    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "nosuch://127.0.0.1:9")  # would be an error if it were used
    loaded = load_config(PAPER, ["analysis.grid.points=300"])
    folder = tmp_path / "o"
    folder.mkdir()
    out = optimize_into(loaded, OptimizeOptions(max_iter=2), folder)
    assert out.doc["nit"] >= 1
