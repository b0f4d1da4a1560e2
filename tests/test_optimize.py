"""`nanotune optimize`: the detuned-start acceptance case of the issue, reproducibility, interruption."""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.optimize.cost import CostFunction
from nanotune.optimize.weights import param_space
from nanotune.pipeline.system import build_system

from .conftest import PAPER, assert_close_nested, sigint_default

runner = CliRunner()
POINTS = "analysis.grid.points=700"  # coarser than the default 2000 for test time


def detuned_overrides():
    """Table II weights detuned by a decade, alternating x10 and /10 entry by entry over (q, qn, rn); R fixed."""
    spec = load_config(PAPER).config.controllers["lqg_i"]
    vals = [float(v) for v in (*spec.q, *spec.qn, *spec.rn)]
    vals = [v * (10.0 if i % 2 == 0 else 0.1) for i, v in enumerate(vals)]
    q, qn, rn = vals[:8], vals[8:15], vals[15:]
    return [f"controllers.lqg_i.q={q}", f"controllers.lqg_i.qn={qn}", f"controllers.lqg_i.rn={rn}"]


@pytest.fixture(scope="module")
def detuned_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("opt") / "res"
    args = ["optimize", str(PAPER), "--out", str(out), "--set", POINTS]
    for o in detuned_overrides():
        args += ["--set", o]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    return out


def test_detuned_start_reaches_the_targets(detuned_run):
    d = json.loads((detuned_run / "optimize.json").read_text())
    # acceptance of the issue: f3dB within 1 % of 700 Hz, rms <= 1 nm, ||T|| <= 1 dB
    assert d["f3db_hz"] == pytest.approx(700.0, rel=0.01)
    assert d["rms_m"]["total"] <= 1e-9
    assert d["t_peak_db"] <= 1.0
    assert d["stable"] is True
    assert d["interrupted"] is False
    # no worse than the paper's own Table II weights, evaluated by the same cost on the same grid
    cfg = load_config(PAPER, [POINTS]).config
    table2 = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    assert d["cost"] <= table2(table2.space.x0)
    # the start really was detuned
    assert d["start_cost"] > 100 * d["cost"]
    assert d["weights"]["R"] == 1.0
    assert d["gradient"] == "exact"
    assert d["nfev"] > 0
    assert len(d["starts"]) == 1


def test_results_folder(detuned_run):
    for name in ("optimize.json", "gains.json", "tuned.yaml", "budget.json", "convergence.png", "st_before_after.png",
                 "cumulative_psd.png", "sensitivities.png", "provenance.json"):
        assert (detuned_run / name).is_file(), name
    g = json.loads((detuned_run / "gains.json").read_text())
    assert np.array(g["Phi"]).shape == (7, 7)
    assert np.array(g["L"]).shape == (7, 2)
    assert len(g["K_z"]) == 7
    assert g["estimator"] == "predictor"
    assert g["Ts"] == 2e-5


@pytest.mark.slow
def test_tuned_yaml_runs_in_budget(detuned_run, tmp_path):
    tuned = detuned_run / "tuned.yaml"
    r = runner.invoke(app, ["budget", str(tuned), "--controller", "lqg_i", "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    b = json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]["lqg_i"]
    d = json.loads((detuned_run / "optimize.json").read_text())
    # tuned.yaml keeps the coarse grid of the run, so the budget reproduces the optimiser's figures
    assert b["f3db_hz"] == pytest.approx(d["f3db_hz"], rel=1e-9)
    weights = yaml.safe_load(tuned.read_text())["controllers"]["lqg_i"]["q"]
    np.testing.assert_allclose(weights, d["weights"]["q"], rtol=1e-12)


@pytest.mark.slow
def test_same_seed_same_result_serial_and_parallel(tmp_path):
    base = ["optimize", str(PAPER), "--set", "analysis.grid.points=300", "--starts", "3", "--seed", "7",
            "--max-iter", "6"]
    outs = []
    for k, w in enumerate(("1", "2", "1")):
        out = tmp_path / f"r{k}"
        r = runner.invoke(app, [*base, "--workers", w, "--out", str(out)])
        assert r.exit_code == 0, r.output
        outs.append(json.loads((out / "optimize.json").read_text()))
    for d in outs[1:]:  # equal to rounding (docs/commands.md, "Reproducible"), not bit for bit
        assert_close_nested(outs[0]["weights"], d["weights"])
        assert_close_nested([s["cost"] for s in outs[0]["starts"]], [s["cost"] for s in d["starts"]])
    assert len(outs[0]["starts"]) == 3


def test_r_is_fixed_by_default_and_weights_can_be_bounded():
    spec = load_config(PAPER, ["controllers.lqg_i.R={value: 2.0, vary: true, min: 0.5, max: 8.0}"]).config
    sp = param_space(spec.controllers["lqg_i"])
    assert "R" in sp.names
    assert sp.lower[sp.names.index("R")] == pytest.approx(np.log10(0.5))
    sp0 = param_space(load_config(PAPER).config.controllers["lqg_i"])
    assert "R" in sp0.all_names
    assert "R" not in sp0.names
    assert len(sp0.names) == 17
    # plain values: 4 decades either side of the start
    np.testing.assert_allclose(sp0.upper - sp0.x0, 4.0)


def test_failed_design_is_a_finite_penalty(paper_cfg):
    cf = CostFunction(build_system(paper_cfg, 300), paper_cfg.controllers["lqg_i"])
    bad = cf.space.x0.copy()
    bad[0] = np.nan
    v = cf.evaluate(bad)
    assert not v.ok
    assert np.isfinite(v.cost)
    assert cf.nfail == 1


def test_optimize_rejects_non_lqg_controller(tmp_path):
    r = runner.invoke(app, ["optimize", str(PAPER), "--controller", "cc", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "no parameter to tune" in r.output


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigint_keeps_best_point(tmp_path):
    out = tmp_path / "int"
    cmd = [sys.executable, "-m", "nanotune", "optimize", str(PAPER), "--set", "analysis.grid.points=300",
           "--starts", "40", "--out", str(out)]
    for o in detuned_overrides():
        cmd += ["--set", o]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ},
                         preexec_fn=sigint_default)
    # wait for the first progress line of the second start (40 serial starts take about 80 s), then interrupt
    seen = []
    for line in p.stderr:
        seen.append(line)
        if line.startswith("start 1:"):
            break
    p.send_signal(signal.SIGINT)
    out_text, err = p.communicate(timeout=60)
    err = "".join(seen) + err
    assert p.returncode == 130, err
    d = json.loads((out / "optimize.json").read_text())
    assert d["interrupted"] is True
    assert d["cost"] < d["start_cost"]
    assert 1 <= len(d["starts"]) < 40


def test_gradient_option_selects_finite_differences(tmp_path):
    """--gradient fd: the documented fallback through the CLI, recorded in optimize.json; 17 probes per iteration."""
    docs = {}
    for mode in ("exact", "fd"):
        out = tmp_path / mode
        r = runner.invoke(app, ["optimize", str(PAPER), "--set", "analysis.grid.points=300", "--max-iter", "2",
                                "--gradient", mode, "--out", str(out)])
        assert r.exit_code == 0, r.output
        # the live table's last frame ends its line: nothing follows a table's bottom border
        assert all(line.rstrip().endswith("┘") for line in r.output.splitlines() if "┘" in line)
        docs[mode] = json.loads((out / "optimize.json").read_text())
    assert docs["exact"]["gradient"] == "exact"
    assert docs["fd"]["gradient"] == "finite-difference"
    assert docs["fd"]["nfev"] >= 10 * docs["exact"]["nfev"] / 2
    r = runner.invoke(app, ["optimize", str(PAPER), "--gradient", "adjoint", "--out", str(tmp_path / "bad")])
    assert r.exit_code == 2
    assert "--gradient" in r.output
