"""`optimize` with margin and robustness constraints: values as `budget` reports them, honest success, any plant kind."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.kinds import build_plant, draw_plants, plant_parameters, plant_with_values
from nanotune.optimize.constraints import AIM
from nanotune.plant.statespace import freqresp

ROOT = Path(__file__).resolve().parents[1]
STAGE = ROOT / "tests" / "data" / "stage500.yaml"
PAPER = ROOT / "configs" / "pechgraber2024.yaml"
runner = CliRunner()
SMALL = ["--set", "analysis.grid.points=600"]


def _optimize(tmp_path, *sets, strict=False, name="o", grid=SMALL, max_iter=120):
    out = tmp_path / name
    args = ["optimize", str(STAGE), "--out", str(out), *grid, "--max-iter", str(max_iter)]
    for s in sets:
        args += ["--set", s]
    if strict:
        args.append("--strict")
    r = runner.invoke(app, args)
    return r, out


def _budget(tmp_path, tuned: Path):
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(tuned), "--out", str(out)])
    assert r.exit_code == 0, r.output
    return json.loads((out / "budget.json").read_text())["controllers"]["lqg"], r.output


@pytest.mark.slow
@pytest.mark.parametrize(("key", "limit", "figure"), [
    ("modulus_margin_min", 0.5, lambda c: c["modulus_margin"]),
    ("disk_margin_min", 0.7, lambda c: c["disk_margin"]["alpha"]),
    ("phase_margin_min_deg", 40.0, lambda c: min(abs(m["margin_deg"]) for m in c["margins"]
                                                 if m["type"] == "phase_margin")),
    ("gain_margin_min_db", 6.0, lambda c: min(abs(m["margin_db"]) for m in c["margins"]
                                              if m["type"] == "gain_margin")),
])
def test_each_constraint_holds_and_equals_the_budget_figure(tmp_path, key, limit, figure):
    r, out = _optimize(tmp_path, f"targets.{key}={limit}")
    assert r.exit_code == 0, r.output
    d = json.loads((out / "optimize.json").read_text())
    t = {x["name"]: x for x in d["targets"]}[key]
    assert t["met"] is True
    assert t["value"] >= limit
    c, _ = _budget(tmp_path, out / "tuned.yaml")  # the tuned design re-analysed from its config
    # the grid of the tuned config is the default 2000 points, optimize ran on 600: the refined figures agree
    assert figure(c) == pytest.approx(t["value"], rel=2e-3)
    assert figure(c) >= limit * (1 - 2e-3)


@pytest.mark.slow
def test_unconstrained_tuning_warns_in_budget_and_constraints_fix_it(tmp_path):
    r, out = _optimize(tmp_path, name="u")
    assert r.exit_code == 0, r.output
    c, text = _budget(tmp_path, out / "tuned.yaml")
    assert c["modulus_margin"] < 0.3  # the report of the issue: a design one drift away from instability
    assert "warning: lqg: modulus margin" in text
    r, out = _optimize(tmp_path, "targets.modulus_margin_min=0.5", "targets.robust={samples: 8, spread: 0.1}",
                       name="c")
    assert r.exit_code == 0, r.output
    d = json.loads((out / "optimize.json").read_text())
    names = {x["name"]: x for x in d["targets"]}
    assert names["modulus_margin_min"]["met"] is True
    assert names["robust_stability"]["met"] is True
    assert names["robust_stability"]["samples"] == 8
    assert d["success"] is (d["converged"] and all(x["met"] for x in d["targets"]))
    r = runner.invoke(app, ["robust", str(out / "tuned.yaml"), "--spread", "0.1", "--samples", "40",
                            "--out", str(tmp_path / "r"), "--set", "analysis.grid.points=400"])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "r" / "robust.json").read_text())["stable_fraction"] >= 0.95


ROBUST = ("targets.modulus_margin_min=0.5", "targets.robust={samples: 8, spread: 0.1}")


@pytest.mark.slow
def test_an_unreachable_target_is_no_success_and_strict_exits_1(tmp_path):
    # unreachable by construction: the bandwidth is found on the analysis grid, which ends at Nyquist (10 kHz), and
    # is met within 1 % of the target. (3000 Hz, the case, stalls at 1758 Hz under these constraints, but
    # a change of the roundings alone once reached it: that depends on the optimiser's path.)
    r, out = _optimize(tmp_path, "targets.f3db_hz=20000", *ROBUST, strict=True, grid=[])
    assert r.exit_code == 1, r.output
    d = json.loads((out / "optimize.json").read_text())
    assert d["success"] is False
    f3 = {x["name"]: x for x in d["targets"]}["f3db_hz"]
    assert f3["met"] is False
    assert f3["limit"] == 20000
    assert "UNMET target f3db_hz" in r.output
    # without --strict an unmet target is reported, not an error (three iterations leave it as unmet)
    r, _ = _optimize(tmp_path, "targets.f3db_hz=20000", *ROBUST, name="ns", grid=[], max_iter=3)
    assert r.exit_code == 0, r.output
    assert "UNMET target f3db_hz" in r.output


@pytest.mark.slow
def test_constraints_tune_other_controller_kinds(tmp_path):
    cfg = ROOT / "configs" / "eielsen2011.yaml"
    out = tmp_path / "pi"
    r = runner.invoke(app, ["optimize", str(cfg), "--out", str(out), "--max-iter", "30", "--controller", "optimal",
                            "--set", "analysis.grid.points=800",
                            "--set", "controllers.optimal.k_i={value: 7.05e+9, vary: true, min: 1.0e+9, max: 3.0e+10}",
                            "--set", "targets.gain_margin_min_db=6"])
    assert r.exit_code == 0, r.output
    d = json.loads((out / "optimize.json").read_text())
    gm = {x["name"]: x for x in d["targets"]}["gain_margin_min_db"]
    assert gm["met"] is True
    assert gm["value"] >= 6.0


def test_transfer_function_perturbation_roundtrip_and_draw():
    spec = load_config(ROOT / "configs" / "antoniak_xy.yaml").config.plant
    nom = plant_parameters(spec)
    assert "gain" in nom
    assert sum(k.endswith(".zeta") for k in nom) >= 5  # the five lightly damped pairs of eq. (1)
    f = np.logspace(0, 3.5, 200)
    same = plant_with_values(spec, nom)
    np.testing.assert_allclose(freqresp(build_plant(same), f), freqresp(build_plant(spec), f), rtol=1e-8)
    # a +10 % gain draw scales the response by exactly 1.1
    up = plant_with_values(spec, {"gain": nom["gain"] * 1.1})
    np.testing.assert_allclose(freqresp(build_plant(up), f), 1.1 * freqresp(build_plant(spec), f), rtol=1e-8)
    draws = draw_plants(spec, list(nom), 0.1, 5, 3)
    for dr in draws:
        for k, v in dr.items():
            assert abs(v / nom[k] - 1) <= 0.1 + 1e-12


def test_a_hard_rms_target_is_a_constraint_with_its_exact_slope_and_holds():
    # targets.x_rms_max_m: {limit, hard: true}: (limit - rms)/limit >= 0 with the budget integral's adjoint as
    # its slope (checked against central differences), and the tuned design holds it from a start that does not
    from nanotune.optimize.cost import CostFunction
    from nanotune.pipeline.system import build_system

    hard = ["targets.x_rms_max_m={limit: 5.5e-10, hard: true}", "targets.f3db_hz=750", "analysis.grid.points=400"]
    cfg = load_config(PAPER, hard).config
    assert cfg.targets.x_rms_hard
    assert cfg.targets.x_rms_max_m == 5.5e-10
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    assert cf.constraints.names == ("x_rms_max_m",)
    x = cf.space.x0 + 0.1
    v = cf.evaluate(x, grad=True)
    h = 1e-6
    fd = np.array([(cf.evaluate(x + h * e).g[-1] - cf.evaluate(x - h * e).g[-1]) / (2 * h) for e in np.eye(x.size)])
    assert np.max(np.abs(v.jac[-1] - fd)) <= 1e-4 * np.max(np.abs(fd))
    assert v.g[-1] == pytest.approx((5.5e-10 - v.rms_m) / 5.5e-10 - AIM)
    start = cf.evaluate(cf.space.x0)
    assert start.rms_m > 5.5e-10  # Table II's 0.600 nm breaks the limit


@pytest.mark.slow
def test_a_hard_rms_target_holds_after_tuning(tmp_path):
    r = runner.invoke(app, ["optimize", str(PAPER), "--set", "targets.x_rms_max_m={limit: 5.5e-10, hard: true}",
                            "--set", "targets.f3db_hz=750", "--set", "analysis.grid.points=400", "--max-iter", "60",
                            "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    t = {d["name"]: d for d in json.loads((tmp_path / "o" / "optimize.json").read_text())["targets"]}
    assert t["x_rms_max_m"]["hard"] is True
    assert t["x_rms_max_m"]["value"] <= 5.5e-10  # held, from a start at 0.600 nm


@pytest.mark.parametrize("bad", ["{limit: 1e-9, soft: true}", "{hard: true}"])
def test_a_bad_hard_target_is_one_line(tmp_path, bad):
    r = runner.invoke(app, ["budget", str(PAPER), "--set", f"targets.x_rms_max_m={bad}", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "x_rms_max_m" in r.output
    assert "Traceback" not in r.output
