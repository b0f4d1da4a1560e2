"""`nanotune describe`: the states in the order the weights use, and DC gains against the closed form."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.plant.vca import equivalent_parameters
from nanotune.runs.describe import describe_config

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "pechgraber2024.yaml"
runner = CliRunner()


def test_paper_plant_states_in_weight_order_and_dc_gains():
    loaded = load_config(PAPER)
    d = describe_config(loaded)
    assert d.states == ("x_dot [m/s]", "x [m]", "i_L [A]", "u_c [V]", "u_cs [V]", "dPhi_e/dt [Wb/s]", "Phi_e [Wb]")
    keys = [k for k, _, _ in d.weights(2)]
    assert keys[:8] == [f"q[{i}]" for i in range(8)]
    assert keys[-2:] == ["rn[0]", "rn[1]"]
    p = equivalent_parameters(loaded.config.plant.values())
    i_dc = 1 / (p.R_L + p.R_vca)  # the coil at DC: the two series resistances (closed form)
    assert d.dc_gains[1] == pytest.approx(i_dc, rel=1e-9)
    assert d.dc_gains[0] == pytest.approx(p.k_m * i_dc / p.k, rel=1e-9)  # the flexure: k x = k_m i
    assert all(z.f_hz < 1e3 * max(r.f_hz for r in d.poles) for zs in d.zeros for z in zs)


def test_describe_cli_prints_states_and_weights():
    r = runner.invoke(app, ["describe", str(PAPER)])
    assert r.exit_code == 0, r.output
    assert "Phi_e [Wb]" in r.output
    assert "integrator z_I" in r.output
    r = runner.invoke(app, ["describe", str(ROOT / "configs" / "okyay2018.yaml")])
    assert r.exit_code == 0, r.output
    assert "inf" in r.output  # a double integrator: no finite DC gain


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["vca_stage", "transfer_function", "state_space", "modal"])
def test_init_writes_a_starter_config_that_runs_budget(tmp_path, kind):
    cfg = tmp_path / f"{kind}.yaml"
    r = runner.invoke(app, ["init", kind, "--out", str(cfg)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b"), "--set", "analysis.grid.points=400"])
    assert r.exit_code == 0, r.output
    assert "yes" in r.output  # the starter controller is stable
    r = runner.invoke(app, ["init", kind, "--out", str(cfg)])
    assert r.exit_code == 2  # never overwrites
    assert runner.invoke(app, ["init", "nope"]).exit_code == 2


@pytest.mark.slow
def test_compare_two_budget_results(tmp_path):
    a, b, o = tmp_path / "a", tmp_path / "b", tmp_path / "o"
    for out, sets in ((a, []), (b, ["--set", "plant.m=0.055"])):
        r = runner.invoke(app, ["budget", str(PAPER), "--controller", "lqg_i", "--controller", "cc", "--out", str(out),
                                "--set", "analysis.grid.points=300", *sets])
        assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["compare", str(a), str(b / "budget.json"), "--out", str(o)])
    assert r.exit_code == 0, r.output
    import json

    doc = json.loads((o / "compare.json").read_text())
    ja = json.loads((a / "budget.json").read_text())["controllers"]
    jb = json.loads((b / "budget.json").read_text())["controllers"]
    rows = {(r["result"], r["controller"]): r for r in doc["rows"]}
    d = rows[(str(b / "budget.json"), "cc")]["diff"]
    assert d["f3db_hz"] == pytest.approx(jb["cc"]["f3db_hz"] - ja["cc"]["f3db_hz"], rel=1e-12)
    assert d["rms_total_rel"] == pytest.approx(jb["cc"]["rms_m"]["total"] / ja["cc"]["rms_m"]["total"] - 1, rel=1e-12)
    assert (o / "compare_st.png").is_file()
    assert runner.invoke(app, ["compare", str(a), "--out", str(tmp_path / "x")]).exit_code == 2
    (tmp_path / "bad.json").write_text("{}")
    assert runner.invoke(app, ["compare", str(a), str(tmp_path / "bad.json"), "--out",
                               str(tmp_path / "y")]).exit_code == 2


@pytest.mark.slow
def test_bryson_rule_writes_starting_weights(tmp_path):
    mx = tmp_path / "max.yaml"
    mx.write_text("u_max: 16.0\nstates: [1.0e-3, 1.0e-7, 2.0, 5.0, 5.0, 1.0e-2, 1.0e-4]\nintegrator: 1.0e-10\n")
    out = tmp_path / "bryson.yaml"
    r = runner.invoke(app, ["describe", str(PAPER), "--bryson", str(mx), "--write", str(out)])
    assert r.exit_code == 0, r.output
    c = load_config(out).config.controllers["lqg_i"]
    q = [float(w) for w in c.q]
    assert q == pytest.approx([1e6, 1e14, 0.25, 0.04, 0.04, 1e4, 1e8, 1e20], rel=1e-12)  # 1/x_max^2
    assert float(c.R) == pytest.approx(1 / 16.0**2, rel=1e-12)  # 1/u_max^2
    r = runner.invoke(app, ["budget", str(out), "--controller", "lqg_i", "--out", str(tmp_path / "b"),
                            "--set", "analysis.grid.points=300"])
    assert r.exit_code == 0, r.output
    mx.write_text("u_max: 16.0\nstates: [1.0, 2.0]\nintegrator: 1.0\n")
    r = runner.invoke(app, ["describe", str(PAPER), "--bryson", str(mx)])
    assert r.exit_code == 2
    assert "expected 7 maximum values" in r.output


@pytest.mark.slow
def test_compare_draws_the_tuned_design_of_an_optimize_folder(tmp_path):
    # the optimize folder's table is the tuned design's; the overlays must be too (tuned.yaml, not the start)
    small = ["--set", "analysis.grid.points=300"]
    b, o, c = tmp_path / "b", tmp_path / "o", tmp_path / "c"
    assert runner.invoke(app, ["budget", str(PAPER), "--controller", "lqg_i", "--out", str(b), *small]).exit_code == 0
    detuned = ["--set", "controllers.lqg_i.q.0=2.6e+9"]  # Table II's q[0] x 10: the tuning moves away from it
    r = runner.invoke(app, ["optimize", str(PAPER), "--max-iter", "8", "--out", str(o), *small, *detuned])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["compare", str(b), str(o), "--out", str(c)])
    assert r.exit_code == 0, r.output
    import json

    rows = {r["result"]: r for r in json.loads((c / "compare.json").read_text())["rows"] if r["controller"] == "lqg_i"}
    tuned = rows[str(o)]
    assert tuned["reanalysed"]["from"] == "tuned.yaml"
    assert rows[str(b)]["reanalysed"]["from"] == "config.resolved.yaml"
    for k in ("f3db_hz", "rms_total_m"):  # the drawn design is the table's, within 0.5 % (the tolerance)
        assert tuned["reanalysed"][k] == pytest.approx(tuned[k], rel=0.005)
    s = tmp_path / "s"  # the start design, as compare used to draw it
    assert runner.invoke(app, ["budget", str(o / "config.resolved.yaml"), "--controller", "lqg_i", "--out",
                               str(s)]).exit_code == 0
    start = json.loads((s / "budget.json").read_text())["controllers"]["lqg_i"]
    assert abs(tuned["reanalysed"]["f3db_hz"] / start["f3db_hz"] - 1) > 0.005
