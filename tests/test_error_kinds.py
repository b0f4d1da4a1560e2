"""The sampled and the continuous position error: closed form, both budget kinds, and the simulation's pairs."""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config.loader import load_data
from nanotune.kinds import build_controller
from nanotune.pipeline.system import analyse, build_system

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

A_RAD = 2 * np.pi * 2000.0  # first-order plant a/(s + a), 2 kHz
TS = 1e-4  # 10 kHz sampling: the plant is fast against Nyquist, so the two errors differ
KP = 0.6  # proportional controller u = -KP (x + n)
N0 = 1e-18  # one-sided white PSD of the position sensor, m^2/Hz


def _config(domain: str, f1: float = 1e-2) -> dict:
    return {"plant": {"kind": "transfer_function", "num": [A_RAD], "den": [1.0, A_RAD]},
            "sampling": {"Ts": TS},
            "noise": [{"name": "n", "location": "position_sensor", "white": N0}],
            "controllers": {"p": {"kind": "pid", "k_p": KP}},
            "analysis": {"domain": domain, "f1_hz": f1, "grid": {"f_min_hz": f1, "points": 20000}}}


def _closed_form() -> tuple[float, float]:
    """Variance of x at the samples and averaged over the sample period (exact ZOH propagation)."""
    phi = np.exp(-A_RAD * TS)
    g = 1 - phi
    s2 = N0 / (2 * TS)  # variance of white noise with one-sided PSD N0 over [0, f_N]
    lam = phi - g * KP
    V = (g * KP) ** 2 * s2 / (1 - lam**2)

    def var(tau):
        e = np.exp(-A_RAD * tau)
        return (e - KP * (1 - e)) ** 2 * V + KP**2 * (1 - e) ** 2 * s2

    cont, _ = scipy.integrate.quad(var, 0.0, TS, epsabs=0, epsrel=1e-12)
    return V, cont / TS


def _analysis(domain: str):
    cfg = load_data(_config(domain)).config
    s = build_system(cfg)
    return analyse(s, build_controller(cfg.controllers["p"], s.plant, s.Ts), "p")


def test_sampled_budget_equals_the_closed_form_variance_at_the_samples():
    V, _ = _closed_form()
    a = _analysis("discrete")
    assert a.error_kind == "sampled"
    # 1e-3: the budget starts at f1 = 0.01 Hz and integrates a 20,000-point grid by trapezoids
    assert a.budget.rms_m["total"] ** 2 == pytest.approx(V, rel=1e-3)


def test_continuous_budget_equals_the_closed_form_average_variance():
    V, C = _closed_form()
    a = _analysis("hybrid")
    assert a.error_kind == "continuous"
    total = a.budget.rms_m["total"] ** 2 + a.above_nyquist.rms_m["total"] ** 2 + (a.above_nyquist_tail_m or 0) ** 2
    # 2e-3: the in-band integral from f1, the above-Nyquist grid of 400 points per period and the power-law tail
    assert total == pytest.approx(C, rel=2e-3)
    assert abs(C / V - 1) > 0.05  # the case is one where the two errors really differ


@pytest.mark.slow
def test_budget_json_names_the_error_kind_and_the_content_above_nyquist(tmp_path):
    p = tmp_path / "c.yaml"
    import yaml

    p.write_text(yaml.safe_dump(_config("hybrid")))
    r = runner.invoke(app, ["budget", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    c = json.loads((tmp_path / "o" / "budget.json").read_text())["controllers"]["p"]
    assert c["error_kind"] == "continuous"
    assert c["rms_above_nyquist_m"]["total"] > 0
    assert c["above_nyquist_band_hz"][1] == pytest.approx(10 * 0.5 / TS, rel=1e-6)


@pytest.mark.slow
def test_simulated_pairs_agree_with_both_budgets_on_the_tuned_stage(tmp_path):
    """The tuned design of the constraints issue (optimize to 500 Hz, no constraints), committed as test data:
    it amplifies noise near Nyquist, so its sampled and continuous errors differ; each pair agrees within 2 %."""
    cfg = ROOT / "tests" / "data" / "stage500_tuned.yaml"
    out = tmp_path / "s"
    r = runner.invoke(app, ["simulate", str(cfg), "--duration", "2", "--realizations", "6", "--out", str(out)])
    assert r.exit_code == 0, r.output
    c = json.loads((out / "simulate.json").read_text())["controllers"]["lqg"]
    for src in c["rms_sim_sampled_m"]:
        assert c["rms_sim_sampled_m"][src] == pytest.approx(c["rms_deb_sampled_m"][src], rel=0.02), src
        assert c["rms_sim_continuous_m"][src] == pytest.approx(c["rms_deb_continuous_m"][src], rel=0.02), src
    assert c["rms_sim_m"] == c["rms_sim_sampled_m"]
    assert "DISAGREE" not in r.output
