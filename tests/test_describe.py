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


@pytest.mark.parametrize("kind", ["vca_stage", "transfer_function", "state_space"])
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
