"""Transfer-function / state-space plants, classical controllers, noise helpers, generic tuning."""

import json

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from typer.testing import CliRunner

from nanotune.analysis.loop import zoh_with_delay
from nanotune.cli import app
from nanotune.config import load_config
from nanotune.config.loader import load_data
from nanotune.kinds import build_controller, psd_points
from nanotune.pipeline.system import analyse_config, build_plant, build_system
from nanotune.plant.statespace import freqresp

from .conftest import ROOT

runner = CliRunner()
EIELSEN = ROOT / "configs" / "eielsen2011.yaml"
OKYAY = ROOT / "configs" / "okyay2018.yaml"
ANTONIAK = ROOT / "configs" / "antoniak_xy.yaml"


def _cfg(plant: dict, controllers: dict | None = None, **extra) -> dict:
    return {"plant": plant, "sampling": {"Ts": 1e-4},
            "controllers": controllers or {"p": {"kind": "pid", "k_p": 1.0, "T_f": 1e-3}}, **extra}


def test_plant_forms_agree():
    """num/den, zeros/poles/gain, sections and state space of the same plant give the same response."""
    num, den = [2.0, 3.0e3], [1.0, 30.0, 4.0e6, 0.0]
    z, p, k = scipy.signal.tf2zpk(num, den)
    forms = [
        {"kind": "transfer_function", "num": num, "den": den},
        {"kind": "transfer_function", "zeros": [float(x.real) for x in z],
         "poles": [[float(x.real), float(x.imag)] for x in p], "gain": float(k)},
        {"kind": "transfer_function", "gain": 2.0,
         "sections": [{"num": [1.0, 1.5e3], "den": [1.0, 30.0, 4.0e6]}, {"num": [1.0], "den": [1.0, 0.0]}]},
    ]
    A, B, C, D = scipy.signal.tf2ss(num, den)
    forms.append({"kind": "state_space", "A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist()})
    f = np.logspace(-1, 4, 50)
    ref = np.polyval(num, 2j * np.pi * f) / np.polyval(den, 2j * np.pi * f)
    for form in forms:
        P = build_plant(load_data(_cfg(form)).config.plant)
        np.testing.assert_allclose(freqresp(P, f)[:, 0, 0], ref, rtol=1e-10)


def test_xy_plant_is_realised_without_the_polynomial():
    """The 11th-order XY plant: a section realisation (the states the weights use, named), well conditioned once
    balanced as every solver balances it, and accurate to machine precision."""
    cfg = load_config(ANTONIAK).config
    P = build_plant(cfg.plant)
    assert P.n == 11
    assert len(P.states) == 11
    assert P.states[0].startswith("s1.x [section 1: pole pair 17.17 Hz")
    Ab, _ = scipy.linalg.matrix_balance(P.A, permute=False, separate=True)
    assert np.linalg.cond(Ab) < 1e4
    f = np.logspace(0, 3.6, 40)
    s = 2j * np.pi * f
    H = cfg.plant.gain * np.prod([np.polyval(sec.num, s) / np.polyval(sec.den, s) for sec in cfg.plant.sections], axis=0)
    np.testing.assert_allclose(freqresp(P, f)[:, 0, 0], H, rtol=1e-12)


def test_delay_discretisation_against_the_exact_step():
    """Integrator with input delay 2.3 Ts: the sampled step response is Ts*(k - 2.3) once past the delay."""
    Ts = 1e-3
    Phi, Gam, ell = zoh_with_delay(np.zeros((1, 1)), np.ones((1, 1)), Ts, 2.3 * Ts)
    assert ell == 3
    x = np.zeros(Phi.shape[0])
    out = []
    for _ in range(8):
        out.append(x[0])
        x = Phi @ x + Gam[:, 0]
    exact = [max(0.0, (k - 2.3) * Ts) for k in range(8)]
    np.testing.assert_allclose(out, exact, atol=1e-15)


@pytest.mark.slow
def test_delayed_plant_margin_matches_the_delay():
    """k/s with delay tau: phase margin 90 deg - w_c tau at w_c = k (continuous plant, hybrid loop adds the hold)."""
    k, tau = 200.0, 1e-3
    data = _cfg({"kind": "transfer_function", "num": [k], "den": [1.0, 0.0], "delay_s": tau},
                {"c": {"kind": "transfer_function", "num": [1.0], "den": [1.0]}},
                sampling={"Ts": 1e-5})
    a = analyse_config(build_system(load_data(data).config))[0]
    assert a.stable
    pm = next(m for m in a.margins if m["type"] == "phase_margin")
    # the hold adds w Ts / 2 of lag
    assert pm["margin_deg"] == pytest.approx(90 - np.degrees(k * (tau + 0.5e-5)), abs=0.02)
    assert pm["frequency_hz"] == pytest.approx(k / (2 * np.pi), rel=1e-3)


def test_tustin_prewarp_matches_at_its_frequency():
    cfg = load_data(_cfg({"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0]},
                         {"ll": {"kind": "lead_lag", "K_p": 3.0, "lead": {"T": 1e-3, "D": 0.1},
                                 "lag": {"T": 1e-2, "D": 10.0},
                                 "discretization": {"method": "tustin", "prewarp_hz": 800.0}}})).config
    P = build_plant(cfg.plant)
    c = build_controller(cfg.controllers["ll"], P, 1e-4)
    G_uy, G_ur = c.freqresp(np.array([800.0]))
    s = 2j * np.pi * 800.0
    C = 3.0 * (1e-3 * s + 1) / (1e-4 * s + 1) * (1e-2 * s + 1) / (1e-1 * s + 1)
    assert G_ur[0] == pytest.approx(C, rel=1e-9)
    assert G_uy[0, 0] == pytest.approx(-C, rel=1e-9)


def test_pid_continuous_response():
    cfg = load_data(_cfg({"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0]},
                         {"p": {"kind": "pid", "k_p": 2.0, "k_i": 50.0, "k_d": 0.01, "T_f": 1e-3}},
                         analysis={"domain": "continuous"})).config
    c = build_controller(cfg.controllers["p"], build_plant(cfg.plant), 1e-4, continuous=True)
    f = np.array([3.0, 300.0])
    s = 2j * np.pi * f
    _, G_ur = c.freqresp(f)
    np.testing.assert_allclose(G_ur, 2.0 + 50.0 / s + 0.01 * s / (1 + 1e-3 * s), rtol=1e-10)


def test_okyay_errors_side_by_side():
    a = analyse_config(build_system(load_config(OKYAY).config))[0]
    assert a.stable
    # crossover 450 Hz (the config's K_p sets it in continuous time; the hold moves it a little)
    gc = next(m for m in a.margins if m["type"] == "phase_margin")
    assert gc["frequency_hz"] == pytest.approx(450, rel=0.02)
    act, ctl = a.budget.rms_m, a.budget_control.rms_m
    # Okyay eq. (9)-(10): sensor noise reaches the control error through S, the actual error through T;
    # above the bandwidth |S| -> 1 while |T| -> 0, so the control error is the larger
    assert ctl["encoder"] > 2 * act["encoder"]
    # the DAC noise and the reference enter both errors alike (no sensor filter on this stage)
    assert ctl["dac"] == pytest.approx(act["dac"], rel=1e-9)
    assert ctl["reference"] == pytest.approx(act["reference"], rel=1e-9)


def test_quantisation_and_band_limited_white():
    cfg = load_config(OKYAY).config
    s = build_system(cfg)
    dac = next(x for x in s.sources if x.name == "dac")
    # 0.305 mV at f_N = 10 kHz: 7.8e-13 V^2/Hz (Okyay et al.)
    assert dac.psd(np.array([10.0]))[0] == pytest.approx(7.8e-13, rel=0.01)
    enc = next(x for x in s.sources if x.name == "encoder")
    assert enc.psd(np.array([100.0, 9999.0, 10001.0])).tolist() == [1.9e-22, 1.9e-22, 0.0]


def test_timeseries_welch_window_correction(tmp_path):
    """White noise of variance v sampled at fs: the Welch PSD is v/(fs/2) and integrates to v."""
    rng = np.random.default_rng(1)
    fs, v = 1000.0, 4e-18
    x = rng.normal(0, np.sqrt(v), 2**16)
    p = tmp_path / "series.csv"
    p.write_text("t,x\n" + "\n".join(f"{k / fs:.6f},{val:.6e}" for k, val in enumerate(x)))
    data = _cfg({"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0]},
                noise=[{"name": "n", "location": "position_sensor",
                        "timeseries": {"file": str(p), "column": "x", "time_column": "t", "nperseg": 1024}}])
    cfg = load_data(data).config
    pts = psd_points(cfg.noise[0])
    assert np.median(pts[:, 1]) == pytest.approx(v / (fs / 2), rel=0.05)
    assert np.trapezoid(pts[:, 1], pts[:, 0]) == pytest.approx(v, rel=0.05)


def test_timeseries_missing_column_exits_2(tmp_path):
    p = tmp_path / "series.csv"
    p.write_text("t,x\n" + "\n".join(f"{k},{k % 3}" for k in range(40)))
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"""plant: {{kind: transfer_function, num: [1.0], den: [1.0, 1.0]}}
sampling: {{Ts: 1.0e-4}}
noise:
  - {{name: n, location: position_sensor, timeseries: {{file: {p}, column: y, sample_rate_hz: 100.0}}}}
controllers: {{p: {{kind: pid, k_p: 1.0}}}}
""")
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert "no column 'y'" in r.output


def test_current_sensor_needs_a_current_output(tmp_path):
    data = _cfg({"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0]},
                noise=[{"name": "n", "location": "current_sensor", "white": 1e-12}])
    with pytest.raises(ValueError, match="no current output"):
        load_data(data)


@pytest.mark.slow
def test_budget_json_single_loop(tmp_path):
    out = tmp_path / "e"
    r = runner.invoke(app, ["budget", str(EIELSEN), "--out", str(out)])
    assert r.exit_code == 0, r.output
    c = json.loads((out / "budget.json").read_text())["controllers"]["optimal"]
    for k in ("margins", "disk_margin", "bandwidth_t_hz", "bandwidth_s_hz", "t_peak_db", "s_peak_db",
              "rms_control_error_m", "modulus_margin"):
        assert k in c
    assert c["bandwidth_definition"] == "s"
    assert c["bandwidth_hz"] == c["bandwidth_s_hz"]
    assert 0 < c["disk_margin"]["alpha"] < 2


@pytest.mark.slow
def test_damping_pi_flatness_tuning_reaches_the_paper_optimum(tmp_path):
    """Eielsen eq. (22): k_p fixed at 1 V/um, k_i in [0, 23.9 k_i*] from k_i = 1000 V/(s um) and 1 kHz.

    The 2-norm is taken over 0 ... 5 kHz with the linear frequency measure (the optimum hardly moves
    between 1 and 50 kHz). Paper optimum: k_i = 7050 V/(s um), cut-off 728 Hz; tolerance 3 %.
    """
    ki_star = 2.08e7 * 79.4 / 2.81  # a0 a1 / b0 in V/(m s) (eq. 19)
    out = tmp_path / "t"
    r = runner.invoke(app, ["optimize", str(EIELSEN), "--controller", "optimal",
                            "--set", f"controllers.optimal.k_i={{value: 1.0e+9, min: 0.0, max: {23.9 * ki_star!r}}}",
                            "--set", "controllers.optimal.cutoff_hz={value: 1000.0, min: 100.0, max: 20000.0}",
                            "--set", "targets.cost=flatness", "--set", "targets.flatness_band_hz=[0.0, 5000.0]",
                            "--out", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads((out / "optimize.json").read_text())
    assert d["parameters"]["k_i"] == pytest.approx(7.05e9, rel=0.03)
    assert d["parameters"]["cutoff_hz"] == pytest.approx(728.0, rel=0.03)
    assert d["starts"][0]["ok"] is True
    tuned = load_config(out / "tuned.yaml").config.controllers["optimal"]
    assert tuned.k_i.value == pytest.approx(d["parameters"]["k_i"])
    g = json.loads((out / "gains.json").read_text())
    assert g["kind"] == "damping_pi"


def test_bandwidth_definition_drives_the_cost():
    from nanotune.optimize.cost import CostFunction

    for bw in ("t", "s"):
        cfg = load_config(EIELSEN, [f"analysis.bandwidth={bw}",
                                    "controllers.optimal.k_i={value: 7.05e+9, min: 1.0e+8, max: 1.0e+10}"]).config
        sysm = build_system(cfg)
        a = analyse_config(sysm, ["optimal"])[0]
        cf = CostFunction(sysm, cfg.controllers["optimal"], name="optimal")
        v = cf.evaluate(cf.space.x0)
        want = a.bandwidth_s_hz if bw == "s" else a.f3db_hz
        assert v.f3db_hz == pytest.approx(want, rel=2e-3)  # grid interpolation against refined crossing


def test_discrete_plant_with_a_given_c_of_z():
    """P(z) = b/(z - a) (the ZOH equivalent of 1/(s + 1) at Ts) under C(z) = k: the closed-loop pole is a - k b."""
    Ts = 1e-3
    a = np.exp(-Ts)
    b = 1 - a
    k = 50.0
    data = {"plant": {"kind": "transfer_function", "num": [b], "den": [1.0, -a], "Ts": Ts},
            "sampling": {"Ts": Ts},
            "controllers": {"c": {"kind": "transfer_function", "num": [k], "den": [1.0], "Ts": Ts}}}
    s = build_system(load_data(data).config)
    an = analyse_config(s)[0]
    assert an.spectral_radius == pytest.approx(abs(a - k * b), rel=1e-9)
    assert an.stable
    # T(z) = k P/(1 + k P) at DC: k/(1 + k) for a unit-DC-gain plant
    assert abs(an.loop.T[0]) == pytest.approx(k / (1 + k), rel=1e-4)


def test_anti_windup_moves_only_the_integrator_and_stops_the_windup():
    # a discrete PI, x+ = x + Ts e, u = k_i x + k_p e: Bu moves the pole at 1 to exp(-Ts/T_t) while
    # saturated and leaves the unsaturated law alone; at a saturated constant error the state settles
    # where the law's output is the limit (back-calculation), where without Bu it grows without bound
    from nanotune.design.controller import DiscreteController, with_anti_windup

    Ts, kp, ki, lim = 1e-4, 2.0, 500.0, 1.0
    A, By, Br = np.array([[1.0]]), np.array([[-Ts]]), np.array([[Ts]])
    C, Dy, Dr = np.array([[ki]]), np.array([[-kp]]), np.array([[kp]])
    base = DiscreteController(A, By, Br, C, Dy, Dr, np.zeros((1, 1)), Ts, "pid")
    aw = with_anti_windup(base, kp / ki)
    assert np.linalg.eigvals(aw.A - aw.Bu @ aw.C) == pytest.approx([np.exp(-Ts * ki / kp)], rel=1e-12)
    assert aw.A == pytest.approx(base.A)
    assert aw.C == pytest.approx(base.C)
    assert aw.info["anti_windup"]["moved_poles"] == [1.0]

    def run(c, steps=20000, e=0.01):
        x = np.zeros((1, 1))
        for _ in range(steps):
            u = float((c.C @ x + c.Dr * e)[0, 0])  # r = e, y = 0
            us = float(np.clip(u, -lim, lim))
            x = c.A @ x + c.Br * e + c.Bu * (us - u)
        return float(x[0, 0]), u

    x_aw, u_aw = run(aw)
    x_raw, u_raw = run(base)
    assert u_raw > 5 * lim  # wound up (and growing)
    assert u_aw == pytest.approx(lim, rel=0.05)  # tracks the limit: ready to come back at once
    assert abs(x_aw) < abs(x_raw) / 5


def test_a_stable_controller_gets_no_anti_windup():
    from nanotune.design.controller import DiscreteController, with_anti_windup

    c = DiscreteController(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]),
                           np.array([[0.0]]), np.array([[0.0]]), np.zeros((1, 1)), 1e-4, "lead_lag")
    assert with_anti_windup(c, 1e-3) is c
