"""Encoder quadrature errors: Heydemann fit on synthetic records, correction, the periodic error in the budget."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nanotune.analysis.loop import close_loop
from nanotune.cli import app
from nanotune.config import load_config
from nanotune.kinds import build_controller
from nanotune.pipeline.system import analyse, build_system

ROOT = Path(__file__).resolve().parents[1]
REF = ROOT / "tests" / "references"
sys.path.insert(0, str(REF))
from make_encoder import TRUTH  # noqa: E402

runner = CliRunner()
OKYAY = ROOT / "configs" / "okyay2018.yaml"
PERIODIC = "noise=[{name: periodic, location: position_sensor, periodic: {feedrate_m_s: 3.0e-3, period_m: 4.0e-6, " \
           "harmonics_m: [15.0e-9, 8.0e-9]}}]"


@pytest.mark.parametrize("name", list(TRUTH))
def test_fit_recovers_the_distortion_and_removes_the_periodic_error(tmp_path, name):
    out = tmp_path / "e"
    r = runner.invoke(app, ["encoder", "fit", str(REF / name), "--period-m", "4e-6", "--out", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads((out / "encoder.json").read_text())
    truth = TRUTH[name]
    for k in ("a", "b", "phase_rad", "offset_a", "offset_b"):
        assert abs(d[k]["value"] - truth[k]) <= 3 * d[k]["stderr"], (k, d[k], truth[k])
    before, after = np.array(d["harmonics_before_m"]), np.array(d["harmonics_after_m"])
    assert np.all(before[:2] > 10 * after[:2])  # the issue's acceptance: first two harmonics reduced > 10-fold
    for f in ("corrected.csv", "lissajous.png", "periodic_error.png", ".nanotune-results"):
        assert (out / f).is_file()


@pytest.mark.parametrize(("rows", "words"), [
    ("a,b\n1,0\n0,1\n-1,0\n0,-1\n", "at least 5"),
    ("a,b\n" + "\n".join(f"{k * 0.1},{k * 0.2}" for k in range(50)), "no ellipse"),
    ("a,b\n" + "\n".join(f"{np.cos(k)},{np.sin(k)}" for k in range(20)) + "\nnan,1\n", "not a finite number"),
    ("x,y\n" + "\n".join(f"{np.cos(k)},{np.sin(k)}" for k in range(20)), "expected columns a and b"),
])
def test_bad_records_are_one_line_errors(tmp_path, rows, words):
    p = tmp_path / "s.csv"
    p.write_text(rows)
    r = runner.invoke(app, ["encoder", "fit", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1
    assert words in lines[0]
    assert not (tmp_path / "o").exists()


def test_periodic_source_rms_is_the_closed_form_of_its_lines():
    cfg = load_config(OKYAY, [PERIODIC]).config
    s = build_system(cfg)
    ctrl = build_controller(cfg.controllers["lead_lag"], s.plant, s.Ts)
    a = analyse(s, ctrl, "lead_lag")
    expected = 0.0
    for fl, amp in ((750.0, 15e-9), (1500.0, 8e-9)):
        f = np.array([fl])
        G_uy, G_ur = ctrl.freqresp(f)
        sens = close_loop(s.sampled.response(f), G_uy, G_ur).sens["position_sensor"][0]
        expected += (abs(sens) * amp) ** 2 / 2
    assert a.budget.rms_m["periodic"] == pytest.approx(np.sqrt(expected), rel=1e-9)
    # the lines are grid points whatever the grid's size
    b = analyse(build_system(load_config(OKYAY, [PERIODIC, "analysis.grid.points=300"]).config), ctrl)
    assert b.budget.rms_m["periodic"] == pytest.approx(np.sqrt(expected), rel=1e-9)


@pytest.mark.slow
def test_simulated_periodic_error_agrees_with_the_budget(tmp_path):
    r = runner.invoke(app, ["simulate", str(OKYAY), "--set", PERIODIC, "--duration", "2", "--realizations", "4",
                            "--oversample", "1", "--out", str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    c = json.loads((tmp_path / "s" / "simulate.json").read_text())["controllers"]["lead_lag"]
    assert c["rms_sim_m"]["periodic"] == pytest.approx(c["rms_deb_m"]["periodic"], rel=0.02)


def test_periodic_amplitudes_from_an_encoder_json(tmp_path):
    out = tmp_path / "e"
    r = runner.invoke(app, ["encoder", "fit", str(REF / "encoder_strong.csv"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    enc = json.loads((out / "encoder.json").read_text())
    for corrected, key in ((False, "harmonics_before_m"), (True, "harmonics_after_m")):
        s = f"noise=[{{name: p, location: position_sensor, periodic: {{feedrate_m_s: 3.0e-3, period_m: 4.0e-6, " \
            f"from: {out / 'encoder.json'}, corrected: {str(corrected).lower()}}}}}]"
        cfg = load_config(OKYAY, [s]).config
        assert cfg.noise[0].periodic.harmonics_m == tuple(enc[key])
