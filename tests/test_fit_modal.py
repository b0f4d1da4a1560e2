"""A model of any stage from its FRF: modal and rational fits with no start values.

The references are independent of the fit: synthetic FRFs of known modal and rational plants
(closed forms, seeded 0.5 % complex noise), the documented truth behind the committed
``configs/data/measured_stage_*.csv`` (``make_measured_stage.py``: scipy's own ZOH discretisation of
the analogue plant), the generic discretisation of a realisation (``zoh_with_delay``) for the
closed-form sampled response, and a true plant's analysis for the fitted plant's margins.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.fit.modal import fit_modal, sampled_response
from nanotune.fit.problem import Measurement
from nanotune.fit.rational import fit_rational
from nanotune.frd import Frf
from nanotune.io.frf import read_frf, write_frf
from nanotune.plant.modal import ModalModel, Mode, modal_plant, partial_fractions, sampled_modal_response

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

#: the issue's synthetic stage: two modes of opposite sign, 25 us delay
ACCEPTANCE = ModalModel((Mode(120.0, 0.03, 1e-6), Mode(1150.0, 0.008, -4e-8)), None, 0.0, None, 25e-6)


def noisy(model_or_H, f, seed=1, level=0.005):
    """A model's FRF (or a given one) with ``level`` relative complex Gaussian noise."""
    H = model_or_H.response(f) if hasattr(model_or_H, "response") else model_or_H
    rng = np.random.default_rng(seed)
    return H * (1 + level * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2))


def measurement(f, H, name="synthetic.csv"):
    return Measurement(Frf(f, H, None, name, None), "u_pwm->x")


F300 = np.logspace(np.log10(5.0), np.log10(5000.0), 300)


def assert_modes(got: ModalModel, want: ModalModel, f_rel=0.003, zeta_rel=0.05, gain_rel=0.02, delay_abs=2e-6):
    assert len(got.modes) == len(want.modes)
    for g, w in zip(got.modes, want.modes, strict=True):
        assert g.f_hz == pytest.approx(w.f_hz, rel=f_rel)
        assert g.zeta == pytest.approx(w.zeta, rel=zeta_rel)
        assert g.gain == pytest.approx(w.gain, rel=gain_rel)  # the sign included
    assert abs(got.delay_s - want.delay_s) < delay_abs


# ---------------------------------------------------------------- the model

@pytest.mark.parametrize("rigid", [None, 3.0])
@pytest.mark.parametrize("lag", [None, 3000.0])
@pytest.mark.parametrize("delay", [0.0, 5e-5, 7.3e-5, 1.2e-4])
def test_sampled_modal_response_is_the_discretised_realisation(rigid, lag, delay):
    # the closed form on partial fractions against the generic ZOH of the whole realisation with its
    # delay states (zoh_with_delay, an independent path): equal to rounding
    m = ModalModel((Mode(120.0, 0.03, 1e-6), Mode(1150.0, 0.008, -4e-8)), rigid, 1e-9 if lag else 0.0, lag, delay)
    f = np.logspace(0.7, np.log10(4900.0), 200)
    got = sampled_modal_response(m, f, 1e-4)
    want = sampled_response(modal_plant(m), f, 1e-4)
    assert np.max(np.abs(got / want - 1)) < 1e-10


def test_partial_fractions_and_the_realisation_are_the_closed_form():
    m = ModalModel((Mode(80.0, 0.05, 2e-6), Mode(700.0, 0.4, -1e-7), Mode(2100.0, 1.6, 3e-8)), 2.0, 5e-10, 4000.0)
    f = np.logspace(0, 4, 150)
    s = 2j * np.pi * f
    p, r, a2, a1, D = partial_fractions(m)
    pf = np.sum(r / (s[:, None] - p), axis=1) + a2 / s**2 + a1 / s + D
    ss = modal_plant(m)
    real = np.array([(ss.C @ np.linalg.solve(si * np.eye(ss.n) - ss.A, ss.B) + ss.D)[0, 0] for si in s])
    want = m.response(f)
    assert np.max(np.abs(pf / want - 1)) < 1e-11
    assert np.max(np.abs(real / want - 1)) < 1e-11
    assert ss.states == ("rigid.x [m]", "rigid.v [m/s]", "mode1.q [m]", "mode1.v [m/s]", "mode2.q [m]",
                         "mode2.v [m/s]", "mode3.q [m]", "mode3.v [m/s]", "lag.u [V]")


def test_modal_states_are_each_modes_displacement_and_velocity():
    # the weights speak to physical states: a step of u excites mode i's displacement to its gain
    m = ModalModel((Mode(100.0, 0.5, 2e-6), Mode(900.0, 0.5, -3e-8)))
    ss = modal_plant(m)
    x_dc = -np.linalg.solve(ss.A, ss.B)[:, 0]  # static states per volt
    assert x_dc == pytest.approx([2e-6, 0.0, -3e-8, 0.0], abs=1e-20)


# ---------------------------------------------------------------- modal fits

def test_the_issues_two_mode_stage_without_start_values():
    # acceptance: frequencies 0.3 %, dampings 5 %, gains 2 %, delay 2 us, from vector fitting alone
    r = fit_modal([measurement(F300, noisy(ACCEPTANCE, F300))], 2)
    assert_modes(r.models[0], ACCEPTANCE)
    # the standard errors describe the noise: every error within 4 of them (seeded, one draw)
    for i, mode in enumerate(ACCEPTANCE.modes, 1):
        for k, true in (("f_hz", mode.f_hz), ("zeta", mode.zeta)):
            assert abs(r.fit.values[f"mode{i}.{k}"] - true) < 4 * r.fit.stderr[f"mode{i}.{k}"]


def test_three_modes_and_a_rigid_body():
    true = ModalModel((Mode(250.0, 0.02, 5e-8), Mode(900.0, 0.01, -1e-8), Mode(2200.0, 0.015, 3e-9)), 1.0, 0.0,
                      None, 30e-6)
    f = np.logspace(np.log10(2.0), np.log10(5000.0), 400)
    r = fit_modal([measurement(f, noisy(true, f))], 3, lag=False)
    assert r.models[0].rigid_gain == pytest.approx(1.0, rel=0.01)  # detected: the low end falls at 40 dB/dec
    assert_modes(r.models[0], true)


def test_modes_auto_recovers_the_true_order_and_reports_every_candidate():
    r = fit_modal([measurement(F300, noisy(ACCEPTANCE, F300))], "auto")
    assert len(r.models[0].modes) == 2
    assert_modes(r.models[0], ACCEPTANCE)
    chosen = [c for c in r.candidates if c["chosen"]]
    assert [(c["modes"], c["lag"]) for c in chosen] == [(2, False)]  # no lag in the truth: BIC says so
    assert {c["modes"] for c in r.candidates} >= {1, 2, 3}
    assert all(c["bic"] >= chosen[0]["bic"] for c in r.candidates if c["bic"] is not None)


def test_a_low_mode_and_a_high_one_are_both_found():
    true = ModalModel((Mode(8.0, 0.05, 2e-6), Mode(60.0, 0.02, -1e-7), Mode(3500.0, 0.01, 5e-9)), None, 0.0,
                      None, 10e-6)
    f = np.logspace(0.0, np.log10(5000.0), 300)
    r = fit_modal([measurement(f, noisy(true, f))], 3, lag=False)
    assert_modes(r.models[0], true)


def test_several_positions_share_the_poles_and_keep_their_gains():
    a = ModalModel((Mode(150.0, 0.02, 1e-6), Mode(1300.0, 0.01, -5e-8)), None, 0.0, None, 20e-6)
    b = ModalModel((Mode(150.0, 0.02, 0.6e-6), Mode(1300.0, 0.01, 9e-8)), None, 0.0, None, 20e-6)  # sign flips
    r = fit_modal([measurement(F300, noisy(a, F300, 1), "a.csv"), measurement(F300, noisy(b, F300, 2), "b.csv")], 2,
                  lag=False)
    assert_modes(r.models[0], a)
    assert_modes(r.models[1], b)
    assert r.models[0].modes[0].f_hz == r.models[1].modes[0].f_hz  # shared
    assert "mode2.gain@2" in r.fit.values
    assert "mode2.f_hz@2" not in r.fit.values


def test_a_sampled_measurement_gives_the_analogue_stage_behind_it():
    # configs/data/measured_stage_unloaded.csv: from the DAC command to the sampled sensor, 20 kHz, one
    # sample of computation delay, an amplifier pole at 6 kHz (make_measured_stage.py). Fitted through the
    # exact hold the model is the analogue stage: the hold's half sample is not in the delay
    frf = read_frf(ROOT / "configs" / "data" / "measured_stage_unloaded.csv")
    r = fit_modal([Measurement(frf, "u_pwm->x")], 2, Ts=5e-5, lag=True)
    m = r.models[0]
    want = ModalModel((Mode(780.0, 0.012, 1.0e-6), Mode(2900.0, 0.02, -0.06e-6)), None, 0.0, 6000.0, 5e-5)
    assert_modes(m, want, f_rel=1e-4, zeta_rel=1e-3, gain_rel=1e-3, delay_abs=0.2e-6)  # noise 0.2 nm on ~um
    assert m.lag_hz == pytest.approx(6000.0, rel=0.01)
    assert m.rigid_gain is None  # flat at the low end: no rigid body


def test_a_lightly_damped_zero_pair_by_the_rational_fit():
    f, s = F300, 2j * np.pi * F300
    wz, w1, w2 = 2 * np.pi * 400.0, 2 * np.pi * 150.0, 2 * np.pi * 900.0
    k = 1e-6 * w1**2 * w2**2 / wz**2
    H = (k * (s**2 + 2 * 0.01 * wz * s + wz**2) / ((s**2 + 2 * 0.03 * w1 * s + w1**2) * (s**2 + 2 * 0.01 * w2 * s
                                                                                              + w2**2))
         * np.exp(-s * 20e-6))
    r, p = fit_rational([measurement(f, noisy(H, f, 3))], 4, 2)
    v = r.values
    assert v["zero1.f_hz"] == pytest.approx(400.0, rel=0.003)
    assert v["zero1.zeta"] == pytest.approx(0.01, rel=0.05)
    assert sorted([v["pole1.f_hz"], v["pole2.f_hz"]]) == pytest.approx([150.0, 900.0], rel=0.003)
    assert v["gain"] == pytest.approx(k, rel=0.02)
    assert v["delay_s"] == pytest.approx(20e-6, abs=2e-6)


def test_a_sampled_rational_fit_refuses_a_feedthrough():
    from nanotune.errors import FitError

    with pytest.raises(FitError, match="strictly proper"):
        fit_rational([measurement(F300, noisy(ACCEPTANCE, F300))], 4, 4, Ts=5e-5)


# ---------------------------------------------------------------- the command

PLANT_TRUE = {"kind": "modal", "modes": [{"f_hz": 120.0, "zeta": 0.03, "gain": 1e-6},
                                         {"f_hz": 1150.0, "zeta": 0.008, "gain": -4e-8}],
              "rigid_body": None, "delay_s": 25e-6, "V_s": 10.0}
REST = {"sampling": {"Ts": 5e-5},
        "noise": [{"name": "sensor", "location": "position_sensor", "white": 1e-21, "band_hz": [0.0, 1e4]}],
        "controllers": {"pid": {"kind": "pid", "k_p": {"value": 4.0e3, "vary": True},
                                "k_i": {"value": 1.5e7, "vary": True}, "k_d": 2.0, "T_f": 2e-4}}}


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    d = tmp_path_factory.mktemp("modal")
    write_frf(d / "stage.csv", F300, noisy(ACCEPTANCE, F300))
    cfg = {"plant": {"kind": "frd", "file": "stage.csv", "measured": "continuous", "V_s": 10.0}, **REST}
    (d / "measured.yaml").write_text(yaml.safe_dump(cfg))
    (d / "true.yaml").write_text(yaml.safe_dump({"plant": PLANT_TRUE, **REST}))
    r = runner.invoke(app, ["fit", str(d / "measured.yaml"), "--model", "modal", "--modes", "2", "--no-lag",
                            "--out", str(d / "fit")])
    assert r.exit_code == 0, r.output
    return d, r.output


def budget_of(cfg: Path, out: Path) -> dict:
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(out)])
    assert r.exit_code == 0, r.output
    return json.loads((out / "budget.json").read_text())["controllers"]["pid"]


def test_fit_json_keys_and_files(fitted):
    d, output = fitted
    doc = json.loads((d / "fit" / "fit.json").read_text())
    assert doc["model"] == "modal"
    assert [sorted(m) for m in doc["modes"]] == [["f_hz", "gain", "zeta"]] * 2
    assert doc["modes"][0]["f_hz"]["value"] == pytest.approx(120.0, rel=0.003)
    assert doc["modes"][1]["gain"]["value"] == pytest.approx(-4e-8, rel=0.02)
    assert doc["modes"][0]["gain"]["stderr"] > 0
    assert doc["delay_s"]["value"] == pytest.approx(25e-6, abs=2e-6)
    assert doc["rigid_body"] is None
    assert doc["lag_hz"] is None
    for k in ("residual_rms_db", "residual_rms_deg", "candidates", "departures", "bic", "identifiability"):
        assert k in doc
    from nanotune.runs.commands import COMMANDS

    assert set(doc) <= set(COMMANDS["fit"].result_keys)  # a sweep requirement may name each of them
    for f in ("frf_fit.png", "residuals.png", "correlation.png", "fitted.yaml", "provenance.json"):
        assert (d / "fit" / f).is_file()
    plant = yaml.safe_load((d / "fit" / "fitted.yaml").read_text())["plant"]
    assert plant["kind"] == "modal"
    assert len(plant["modes"]) == 2
    assert "mode1.f_hz" in output


def test_a_fixed_pid_has_the_true_plants_margins_on_the_fitted_model(fitted):
    # acceptance: within 1 deg / 0.3 dB of the true plant's margins at every crossing
    d, _ = fitted
    want = budget_of(d / "true.yaml", d / "b_true")
    got = budget_of(d / "fit" / "fitted.yaml", d / "b_fit")
    assert got["stable"]
    assert want["stable"]
    assert len(got["margins"]) == len(want["margins"])
    assert_margins(got, want)


def assert_margins(got: dict, want: dict) -> None:
    """Every crossing's margin within 1 deg (phase) and 0.3 dB (gain), the issue's tolerances."""
    assert [m["type"] for m in got["margins"]] == [m["type"] for m in want["margins"]]
    for g, w in zip(got["margins"], want["margins"], strict=True):
        key, tol = ("margin_deg", 1.0) if g["type"] == "phase_margin" else ("margin_db", 0.3)
        assert g["frequency_hz"] == pytest.approx(w["frequency_hz"], rel=0.01)
        assert g[key] == pytest.approx(w[key], abs=tol)


@pytest.mark.slow
def test_the_fitted_config_exports_and_tunes_as_is(fitted, tmp_path):
    d, _ = fitted
    r = runner.invoke(app, ["export", str(d / "fit" / "fitted.yaml"), "--out", str(tmp_path / "x")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "x" / "pid" / "controller.json").is_file()
    r = runner.invoke(app, ["optimize", str(d / "fit" / "fitted.yaml"), "--max-iter", "5", "--out",
                            str(tmp_path / "o")])
    assert r.exit_code in (0, 1), r.output  # 1: a target unmet in 5 iterations; the run itself completes
    assert (tmp_path / "o" / "tuned.yaml").is_file()


@pytest.mark.slow
def test_rational_fit_writes_a_transfer_function_plant_that_runs(tmp_path):
    write_frf(tmp_path / "stage.csv", F300, noisy(ACCEPTANCE, F300))
    cfg = {"plant": {"kind": "frd", "file": "stage.csv", "measured": "continuous", "V_s": 10.0}, **REST}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    r = runner.invoke(app, ["fit", str(tmp_path / "c.yaml"), "--model", "rational", "--poles", "4", "--zeros", "2",
                            "--out", str(tmp_path / "fit")])
    assert r.exit_code == 0, r.output
    plant = yaml.safe_load((tmp_path / "fit" / "fitted.yaml").read_text())["plant"]
    assert plant["kind"] == "transfer_function"
    assert len(plant["poles"]) == 4
    assert len(plant["zeros"]) == 2
    true = budget_of_config(tmp_path, {"plant": PLANT_TRUE, **REST}, "t")
    got = budget_of(tmp_path / "fit" / "fitted.yaml", tmp_path / "bf")
    assert_margins(got, true)


def budget_of_config(folder: Path, cfg: dict, name: str) -> dict:
    (folder / f"{name}.yaml").write_text(yaml.safe_dump(cfg))
    return budget_of(folder / f"{name}.yaml", folder / f"b_{name}")


@pytest.mark.parametrize(("args", "says"), [
    (["--model", "rational"], "--poles"),
    (["--model", "modal", "--modes", "two"], "--modes"),
    (["--model", "modal", "--modes", "0"], "modes"),
])
def test_bad_fit_options_get_one_line_and_exit_2(tmp_path, args, says):
    write_frf(tmp_path / "stage.csv", F300, ACCEPTANCE.response(F300))
    cfg = {"plant": {"kind": "frd", "file": "stage.csv", "measured": "continuous", "V_s": 10.0}, **REST}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    r = runner.invoke(app, ["fit", str(tmp_path / "c.yaml"), *args, "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert says in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "o").exists()


def test_the_shipped_model_is_what_fit_gives_from_the_shipped_measurement(tmp_path):
    # configs/measured_stage_model.yaml's plant came from this command; the fit must still give it
    r = runner.invoke(app, ["fit", str(ROOT / "configs" / "measured_stage.yaml"), "--model", "modal", "--modes", "2",
                            "--lag", "--out", str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    assert "first measurement" in r.output  # two files: the nominal one is fitted, both become targets
    got = yaml.safe_load((tmp_path / "f" / "fitted.yaml").read_text())
    want = yaml.safe_load((ROOT / "configs" / "measured_stage_model.yaml").read_text())["plant"]
    for g, w in zip(got["plant"]["modes"], want["modes"], strict=True):
        for k in ("f_hz", "zeta", "gain"):
            assert g[k] == pytest.approx(w[k], rel=1e-4)  # the config's digits
    assert got["plant"]["lag_hz"] == pytest.approx(want["lag_hz"], rel=1e-4)
    assert got["plant"]["delay_s"] == pytest.approx(want["delay_s"], rel=1e-4)
    assert [Path(f).name for f in got["targets"]["measured_frf"]["files"]] == [
        "measured_stage_unloaded.csv", "measured_stage_loaded.csv"]


def test_describe_names_the_modal_states_the_weights_use():
    r = runner.invoke(app, ["describe", str(ROOT / "configs" / "measured_stage_model.yaml")])
    assert r.exit_code == 0, r.output
    for name in ("mode1.q [m]", "mode1.v [m/s]", "mode2.q [m]", "mode2.v [m/s]", "lag.u [V]"):
        assert name in r.output
    assert "q[0]" in r.output
    assert "state mode1.q [m]" in r.output


def test_a_modal_feedthrough_without_a_lag_is_refused_for_a_sampled_loop(tmp_path):
    plant = {**PLANT_TRUE, "feedthrough": 1e-9}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({"plant": plant, **REST}))
    r = runner.invoke(app, ["budget", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "plant.feedthrough" in r.output
    assert "lag_hz" in r.output
    (tmp_path / "d.yaml").write_text(yaml.safe_dump({"plant": {**plant, "lag_hz": 8000.0}, **REST}))
    r = runner.invoke(app, ["budget", str(tmp_path / "d.yaml"), "--out", str(tmp_path / "p")])
    assert r.exit_code == 0, r.output


def test_ctrl_c_during_modes_auto_keeps_the_best_model_so_far(monkeypatch):
    from nanotune.fit import modal as fm

    real, calls = fm.fit, []

    def interrupting(p, *a, **k):  # the third model's least squares is interrupted
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(p, *a, **k)

    monkeypatch.setattr(fm, "fit", interrupting)
    r = fit_modal([measurement(F300, noisy(ACCEPTANCE, F300))], "auto")
    assert r.fit.interrupted
    assert len(r.candidates) == 2  # 1 mode without and with a lag
