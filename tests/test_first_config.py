"""A first own config: the constant-inductance stage without G and R_p, with L_vca, on a switched or linear amplifier."""

import json

import pytest
from typer.testing import CliRunner

from nanotune.cli import app

runner = CliRunner()
STAGE = """plant: {kind: vca_stage, model: constant_inductance, R_vca: 3.5, L_vca: 1.2e-3,
        L1: 22.0e-6, R_L1: 0.05, C1: 1.0e-6, R_C1: 0.01, C_s1: 1.0e-6, R_s1: 10.0,
        k_m: 9.0, m: 0.080, k: 12000.0, d: 15.0, V_s: 24.0}
sampling: {Ts: 5.0e-5}
noise:
  - {name: pos_sensor, location: position_sensor, white: 2.5e-19}
  - {name: cur_sensor, location: current_sensor, white: 1.0e-12}
controllers:
  lqg: {kind: lqg_i, q: [2.6e+8, 4.6e+15, 0.78, 0.17, 0.08, 0.44, 2.4e+19], R: 1,
        qn: [16.2, 1950.0, 2.5e-6, 1.35e-6, 1.77e-6, 1.75e-6], rn: [2.3e-12, 0.57]}
analysis: {grid: {points: 400}}
targets: {f3db_hz: 500, x_rms_max_m: 1.5e-8, w2: 1.0e-9}
"""
LINEAR = STAGE.replace("model: constant_inductance,", "model: constant_inductance, amplifier: linear,").replace(
    "q: [2.6e+8, 4.6e+15, 0.78, 0.17, 0.08, 0.44, 2.4e+19]", "q: [2.6e+8, 4.6e+15, 0.44, 2.4e+19]").replace(
    "qn: [16.2, 1950.0, 2.5e-6, 1.35e-6, 1.77e-6, 1.75e-6]", "qn: [16.2, 1950.0, 1.75e-6]").replace(
    "L1: 22.0e-6, R_L1: 0.05, C1: 1.0e-6, R_C1: 0.01, C_s1: 1.0e-6, R_s1: 10.0,\n        ", "")


# DC current gain (closed form): the series resistances, with the filter's 2 R_L1 on the switched amplifier
@pytest.mark.slow
@pytest.mark.parametrize(("text", "states", "i_dc"), [(STAGE, 6, 1 / (3.5 + 2 * 0.05)), (LINEAR, 3, 1 / 3.5)],
                         ids=["switched", "linear"])
def test_stage_with_l_vca_runs_budget_optimize_simulate(tmp_path, text, states, i_dc):
    from nanotune.config import load_config
    from nanotune.runs.describe import describe_config

    cfg = tmp_path / "s.yaml"
    cfg.write_text(text)
    d = describe_config(load_config(cfg))
    assert len(d.states) == states
    assert d.dc_gains[1] == pytest.approx(i_dc, rel=1e-9)
    assert d.dc_gains[0] == pytest.approx(9.0 * i_dc / 12000.0, rel=1e-9)  # k x = k_m i
    r = runner.invoke(app, ["describe", str(cfg)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]["lqg"]["stable"] is True
    r = runner.invoke(app, ["optimize", str(cfg), "--max-iter", "3", "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["simulate", str(cfg), "--duration", "0.05", "--realizations", "2", "--out",
                            str(tmp_path / "s")])
    assert r.exit_code == 0, r.output


def test_missing_keys_name_the_alternative(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(STAGE.replace("L_vca: 1.2e-3,", ""))
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b")])
    assert r.exit_code == 2
    assert "missing N, R_m (or L_vca)" in r.output
    cfg.write_text(STAGE.replace("model: constant_inductance", "model: eddy_current"))
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b")])
    assert r.exit_code == 2
    assert "L_vca" in r.output
