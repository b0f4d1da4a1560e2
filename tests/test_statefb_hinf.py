"""LQR, LQG and H-infinity mixed sensitivity on any plant (Antoniak et al., Table I; issue #19)."""

import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from nanotune.analysis.loop import closed_loop_poles
from nanotune.cli import app
from nanotune.config import load_config
from nanotune.config.schema import LqgSpec, LqrSpec, MixsynSpec
from nanotune.design.hinf import augmented_plant, hinf_available, shape_weight, synthesize, w_plane
from nanotune.design.riccati import solve_dare
from nanotune.errors import DesignError
from nanotune.kinds import build_controller
from nanotune.kinds.controller_kinds import mixsyn_design
from nanotune.optimize.generic import find_params, with_values
from nanotune.pipeline.system import analyse_config, build_plant, build_system
from nanotune.plant.reduce import balanced_truncation
from nanotune.plant.statespace import StateSpace, freqresp_matrices

ROOT = Path(__file__).resolve().parents[1]
ANTONIAK = ROOT / "configs" / "antoniak_xy.yaml"
runner = CliRunner()

# the Euler double integrator x1+ = x1 + x2, x2+ = x2 + u (T = 1) with Q = I, R = 1:
# P = [[a, b], [b, c]] solves the DARE iff b^2 = 1 + c, a = (b^2 + b - 1)/b and
# b^4 - b^3 - 3 b^2 - b + 1 = 0, a palindromic quartic: t = b + 1/b solves t^2 - t - 5 = 0
PHI = np.array([[1.0, 1.0], [0.0, 1.0]])
GAM = np.array([[0.0], [1.0]])
_t = (1 + math.sqrt(21)) / 2
B_ = (_t + math.sqrt(_t + 1)) / 2
C_ = B_ * B_ - 1
A_ = (B_ * B_ + B_ - 1) / B_
K_EXACT = np.array([B_, B_ + C_]) / (1 + C_)  # (R + G'PG)^-1 G'P Phi


def _double_integrator():
    return StateSpace(PHI, GAM, np.array([[1.0, 0.0]]), np.zeros((1, 1)), Ts=1.0)


def test_lqr_double_integrator_closed_form():
    assert B_ ** 4 - B_ ** 3 - 3 * B_ ** 2 - B_ + 1 == pytest.approx(0.0, abs=1e-12)
    ctrl = build_controller(LqrSpec(kind="lqr", Q=[1.0, 1.0], R=1.0), _double_integrator(), 1.0)
    np.testing.assert_allclose(ctrl.info["K"], K_EXACT, rtol=1e-12)
    # u = -K x + N x_d: inputs [x_meas, x1, x2], the position measurement unused without integrator
    np.testing.assert_allclose(ctrl.Dy[0], [0.0, -K_EXACT[0], -K_EXACT[1]], rtol=1e-12)
    # unit DC gain of x1: (I - Phi + Gamma K) v = Gamma gives v1 = 1/k1, so N = k1
    assert ctrl.info["N"] == pytest.approx(K_EXACT[0], rel=1e-12)


def test_lqg_kalman_is_the_dual_double_integrator():
    """Kalman filter of the same system with W = I, V = 1: the dual Riccati equation, P_kf = swap(P)."""
    ctrl = build_controller(LqgSpec(kind="lqg", Q=[1.0, 1.0], R=1.0, W=[1.0, 1.0], V=1.0), _double_integrator(), 1.0)
    # L = Phi P C' (C P C' + V)^-1 with P = [[c, b], [b, a]]
    np.testing.assert_allclose(ctrl.info["L"][:, 0], [(C_ + B_) / (1 + C_), B_ / (1 + C_)], rtol=1e-10)
    np.testing.assert_allclose(ctrl.info["K"], K_EXACT, rtol=1e-12)
    # LQG closed-loop poles = LQR poles and estimator poles (separation principle)
    Acl = np.block([[PHI, -GAM @ K_EXACT[None, :]], [ctrl.info["L"] @ np.array([[1.0, 0.0]]),
                                                     PHI - GAM @ K_EXACT[None, :] - ctrl.info["L"] @ [[1.0, 0.0]]]])
    expect = np.concatenate([np.linalg.eigvals(PHI - GAM @ K_EXACT[None, :]),
                             np.linalg.eigvals(PHI - ctrl.info["L"] @ [[1.0, 0.0]])])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Acl)), np.sort_complex(expect), atol=1e-10)


def test_lqg_weight_checks():
    P = _double_integrator()
    with pytest.raises(DesignError, match="2 diagonal entries"):
        build_controller(LqgSpec(kind="lqg", Q=[1.0], R=1.0, W=[1.0, 1.0], V=1.0), P, 1.0)
    with pytest.raises(DesignError, match="symmetric"):
        build_controller(LqrSpec(kind="lqr", Q=[[1.0, 0.5], [0.0, 1.0]], R=1.0), P, 1.0)
    with pytest.raises(DesignError, match="positive semidefinite"):
        build_controller(LqrSpec(kind="lqr", Q=[[1.0, 2.0], [2.0, 1.0]], R=1.0), P, 1.0)


def _stage_config(tmp_path, controllers: dict) -> Path:
    """A small transfer-function stage (a flexure at 16 Hz) with the given controllers."""
    d = {"plant": {"kind": "transfer_function", "num": [1.0e3], "den": [1.0, 20.0, 1.0e4]},
         "sampling": {"Ts": 1.0e-4},
         "noise": [{"name": "sensor", "location": "position_sensor", "white": 1.0e-20}],
         "controllers": controllers,
         "analysis": {"grid": {"f_min_hz": 0.1, "points": 600}}}
    p = tmp_path / "stage.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_lqr_loop_return_difference_bound(tmp_path):
    """Discrete LQR: |1 + K (zI - Phi)^-1 Gamma| >= sqrt(R / (R + Gamma' P Gamma)) on the unit circle.

    The loop measures the plant's states at the samples, so the analysed loop broken at the input is the
    LQR's own return difference and its modulus margin obeys the Kalman inequality.
    """
    cfg = load_config(_stage_config(tmp_path, {"lqr": {"kind": "lqr", "Q": [1.0e6, 1.0], "R": 1.0e-2}})).config
    system = build_system(cfg)
    a = analyse_config(system)[0]
    ctrl = a.controller
    Phi, Gam = ctrl.info["Phi"], ctrl.info["Gamma"]
    P, _, _ = solve_dare(Phi, Gam, np.diag([1.0e6, 1.0]), np.array([[1.0e-2]]))
    bound = math.sqrt(1.0e-2 / (1.0e-2 + (Gam.T @ P @ Gam)[0, 0]))
    assert a.stable
    assert a.modulus_margin >= bound * (1 - 1e-9)
    # the loop broken at the input is K (zI - Phi)^-1 Gamma itself
    z = np.exp(2j * np.pi * a.loop.f_hz[:50] * cfg.sampling.Ts)
    L = freqresp_matrices(Phi, Gam, ctrl.info["K"][None, :], np.zeros((1, 1)), z)[:, 0, 0]
    np.testing.assert_allclose(a.loop.loop[:50], L, rtol=1e-8)
    # state feedback: nothing measures the position, an output disturbance passes unchanged
    np.testing.assert_allclose(np.abs(a.loop.S), 1.0, rtol=1e-12)
    # N gives unit DC gain of the sampled model; the grid's first point is 0.1 Hz
    assert abs(a.loop.T[0]) == pytest.approx(1.0, abs=1e-3)


def test_balanced_truncation_against_slycot_and_its_bound():
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    P = build_plant(load_config(ANTONIAK).config.plant)
    red = balanced_truncation(P.A, P.B, P.C, P.D, 8)
    hsv = control.hsvd(control.ss(P.A, P.B, P.C, P.D))
    np.testing.assert_allclose(red.hsv, hsv, rtol=1e-6)  # two Lyapunov solvers, same Gramians
    np.testing.assert_allclose(red.T @ red.Ti, np.eye(8), atol=1e-9)
    f = np.logspace(-1, 4, 3000)
    s = 2j * np.pi * f
    G = freqresp_matrices(P.A, P.B, P.C, P.D, s)[:, 0, 0]
    Gr = freqresp_matrices(red.A, red.B, red.C, red.D, s)[:, 0, 0]
    err = np.max(np.abs(G - Gr))
    assert err <= red.error_bound * (1 + 1e-9)  # Glover's bound 2 sum(hsv[r:])
    assert err >= 0.5 * red.hsv[8] * (1 - 1e-6)  # and no better than sigma_{r+1} allows (within the grid)


def test_w_plane_is_the_inverse_of_tustin():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4)) * 0.3
    B, C, D = rng.normal(size=(4, 1)), rng.normal(size=(1, 4)), np.zeros((1, 1))
    Ts = 1e-3
    Aw, Bw, Cw, Dw = w_plane(A, B, C, D, Ts)
    z = np.exp(1j * np.linspace(0.01, 3.0, 40))
    w = (2 / Ts) * (z - 1) / (z + 1)
    np.testing.assert_allclose(freqresp_matrices(Aw, Bw, Cw, Dw, w), freqresp_matrices(A, B, C, D, z), rtol=1e-10)


def test_shape_weight_three_points():
    num, den = shape_weight(120.0, -6.0, 668.0)
    W = lambda w: np.polyval(num, 1j * w) / np.polyval(den, 1j * w)  # noqa: E731
    assert abs(W(668.0)) == pytest.approx(1.0, rel=1e-12)
    assert 20 * np.log10(abs(W(0.0))) == pytest.approx(120.0, abs=1e-9)
    assert 20 * np.log10(abs(W(1e12))) == pytest.approx(-6.0, abs=1e-6)
    with pytest.raises(DesignError, match="opposite sides"):
        shape_weight(10.0, 5.0, 100.0)


@pytest.mark.filterwarnings("ignore::FutureWarning")  # python-control's augw uses its deprecated connect()
@pytest.mark.parametrize("w2", [0.1, 100.0])  # gamma_opt 0.60 and 99.5: the search's first bound (10) fails for 99.5
def test_mixsyn_gamma_against_hinfsyn_and_the_achieved_norm(w2):
    """gamma as python-control's hinfsyn reports on augw's plant, and the closed loop's norm at most gamma."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    plant = StateSpace(np.array([[0.0, 1.0], [-100.0, -2.0]]), np.array([[0.0], [100.0]]), np.array([[1.0, 0.0]]),
                       np.zeros((1, 1)))
    spec = MixsynSpec(kind="mixsyn", W1={"dc_gain_db": 60, "hf_gain_db": -6, "crossover_rad_s": 5.0},
                      W2=w2, W3={"dc_gain_db": -40, "hf_gain_db": 6, "crossover_rad_s": 200.0})
    K, info = synthesize(mixsyn_design(spec), plant)
    G = control.ss(plant.A, plant.B, plant.C, plant.D)
    w1, w3 = control.tf(*shape_weight(60, -6, 5.0)), control.tf(*shape_weight(-40, 6, 200.0))
    Paug = control.augw(G, w1, control.tf([w2], [1.0]), w3)
    _, _, gam, _ = control.hinfsyn(Paug, 1, 1)
    assert info["gamma_opt"] == pytest.approx(float(gam), rel=1e-6)
    assert info["gamma"] == pytest.approx(1.01 * info["gamma_opt"], rel=1e-12)  # the default gamma_tolerance
    # the achieved ||[W1 S; W2 K S; W3 T]||_inf from our realisation of K (u = K e), on a dense grid
    w = np.logspace(-3, 5, 20000)
    s = 1j * w
    Gs = freqresp_matrices(plant.A, plant.B, plant.C, plant.D, s)[:, 0, 0]
    Ks = freqresp_matrices(*K, s)[:, 0, 0]
    S = 1 / (1 + Gs * Ks)
    ev = lambda tf: np.array([complex(tf(x)) for x in s[::20]])  # noqa: E731
    stack = np.sqrt(np.abs(ev(w1) * S[::20]) ** 2 + np.abs(w2 * Ks[::20] * S[::20]) ** 2
                    + np.abs(ev(w3) * (1 - S[::20])) ** 2)
    assert stack.max() <= info["gamma"] * (1 + 1e-6)
    assert stack.max() >= 0.9 * info["gamma"]  # near-optimal: gamma is attained within 10 %
    # closed-loop stable (continuous): poles of [[A + ... ]] via the loop's characteristic
    Ak, Bk, Ck, Dk = K
    Acl = np.block([[plant.A - plant.B @ Dk @ plant.C, plant.B @ Ck], [-Bk @ plant.C, Ak]])
    assert np.max(np.linalg.eigvals(Acl).real) < 0


@pytest.mark.filterwarnings("ignore::FutureWarning")  # python-control's augw uses its deprecated connect()
@pytest.mark.parametrize(("W2", "W3"), [(([1.0, 2.0], [1.0, 50.0]), ([5.0, 0.5], [1.0, 300.0])),
                                    (([1.0, 2.0], [1.0, 50.0]), None), (([0.1], [1.0]), ([1.0, 2.0], [1.0, 300.0]))],
                         ids=["W1-W2-W3", "W1-W2", "W1-constW2-W3"])
def test_augmented_plant_is_augws_plant(W2, W3):
    """The mixed-sensitivity plant has augw's transfer matrix (plant with a feedthrough, weights or none)."""
    control = pytest.importorskip("control")
    slycot = pytest.importorskip("slycot")
    A, B = np.array([[0.0, 1.0], [-100.0, -2.0]]), np.array([[0.0], [100.0]])
    C, D = np.array([[1.0, 0.3]]), np.array([[0.05]])
    W1 = shape_weight(60, -6, 5.0)
    P = augmented_plant(slycot, A, B, C, D, (W1, W2, W3))
    ref = control.augw(control.ss(A, B, C, D), control.tf(*W1), control.tf(*W2),
                       None if W3 is None else control.tf(*W3))
    s = 1j * np.logspace(-2, 4, 50)
    ours = freqresp_matrices(*P, s)
    theirs = freqresp_matrices(np.asarray(ref.A), np.asarray(ref.B), np.asarray(ref.C), np.asarray(ref.D), s)
    assert ours.shape == theirs.shape
    np.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-12 * np.abs(theirs).max())


def test_mixsyn_needs_no_python_control(monkeypatch):
    """A full-order mixsyn design runs without python-control (its import is 2-3 s of a first command)."""
    pytest.importorskip("slycot")
    monkeypatch.setitem(sys.modules, "control", None)  # import control -> ImportError
    plant = StateSpace(np.array([[0.0, 1.0], [-100.0, -2.0]]), np.array([[0.0], [100.0]]), np.array([[1.0, 0.0]]),
                       np.zeros((1, 1)))
    spec = MixsynSpec(kind="mixsyn", W1={"dc_gain_db": 60, "hf_gain_db": -6, "crossover_rad_s": 5.0}, W2=0.1)
    K, info = synthesize(mixsyn_design(spec), plant)
    assert info["order"] == info["full_order"] == K[0].shape[0] > 0


def test_mixsyn_without_slycot_is_a_one_line_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "slycot", None)  # import slycot -> ImportError
    spec = MixsynSpec(kind="mixsyn", W1=1.0)
    with pytest.raises(DesignError, match=r'pip install "nanotune\[hinf\]"'):
        synthesize(mixsyn_design(spec), StateSpace(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.zeros((1, 1))))


def test_weights_of_lqg_are_tunable_parameters():
    spec = LqgSpec(kind="lqg", Q=[1.0, {"value": 2.0, "vary": True}], R={"value": 3.0, "vary": True},
                   W=[1.0, 1.0], V=1.0)
    paths = [p for p, _ in find_params(spec)]
    assert paths == ["Q.1", "R"]
    new = with_values(spec, {"Q.1": 20.0, "R": 0.5})
    assert new.Q[0] == 1.0
    assert new.Q[1].value == 20.0
    assert new.Q[1].vary
    assert new.R.value == 0.5


def test_antoniak_paper_lqr_lqg_on_the_8_state_truncation():
    """The paper's Q = diag(1000, 750, 1, 1000, 1000, 1, 1, 1), R = 200 (and W, V) on the printed plant.

    Paper (on its unprinted 8th-order fitfrd model): LQR ||S|| 0.95 dB, GM 41.6 dB, PM 172.7 deg, 8.84 Hz;
    observer ||S|| 5.7 dB, GM 35 dB, PM 30 deg. Only agreement in kind is expected: both stable, the state
    feedback's input sensitivity near 0 dB and its margins far above the requirements (GM >= 10 dB,
    PM >= 30 deg), the observer costing robustness (a larger ||S_in||) at a similar |T| bandwidth.
    """
    cfg = load_config(ANTONIAK).config
    system = build_system(cfg)
    res = {a.name: a for a in analyse_config(system, ["lqr", "lqg"])}
    lqr, lqg = res["lqr"], res["lqg"]
    assert lqr.stable
    assert lqg.stable
    assert lqr.controller.info["design_order"] == 8
    assert lqg.controller.n == 8
    mf_r, mf_g = lqr.margin_figures, lqg.margin_figures
    s_in = lambda a: -20 * math.log10(a.modulus_margin)  # noqa: E731
    assert s_in(lqr) < 1.0  # paper 0.95 dB
    assert mf_r["gain_margin_db"] > 10.0
    assert abs(mf_r["phase_margin_deg"]) > 30.0
    assert s_in(lqg) > s_in(lqr)  # the observer costs robustness (paper 5.7 dB against 0.95 dB)
    assert mf_g["gain_margin_db"] > 10.0
    assert abs(mf_g["phase_margin_deg"]) > 30.0
    assert lqg.f3db_hz == pytest.approx(lqr.f3db_hz, rel=0.05)  # separation: the same T (paper: 8.84 Hz both)


def test_printed_classical_controller_eq13_is_stable_on_the_printed_plant():
    """Eq. (13) as printed, on the printed plant: Table I's classical row (10 dB, 4 dB, 30 deg, 54 Hz).

    Tolerances: the printed coefficients have 3 digits (the pole 0.994 moves the 54 Hz crossing by ~1 %).
    """
    cfg = load_config(ANTONIAK).config
    a = analyse_config(build_system(cfg), ["classical"])[0]
    assert a.stable
    assert a.spectral_radius < 1.0
    assert a.s_peak_db == pytest.approx(10.0, abs=0.5)
    assert a.bandwidth_s_hz == pytest.approx(54.0, rel=0.03)
    assert a.margin_figures["gain_margin_db"] == pytest.approx(4.0, abs=0.5)
    assert abs(a.margin_figures["phase_margin_deg"]) == pytest.approx(30.0, abs=1.5)


@pytest.mark.slow
def test_new_kinds_through_the_cli(tmp_path):
    """lqr, lqg and mixsyn on a transfer-function plant: budget, simulate, robust, export (checked), optimize."""
    pytest.importorskip("slycot")
    cfg = _stage_config(tmp_path, {
        "lqr": {"kind": "lqr", "Q": [1.0e6, 1.0], "R": 1.0e-2, "integrator": 1.0e9},
        "lqg": {"kind": "lqg", "Q": [{"value": 1.0e6, "vary": True}, 1.0], "R": 1.0e-2, "W": [1.0e-6, 1.0e-2],
                "V": 1.0e-12, "estimator": "current"},
        "hinf": {"kind": "mixsyn", "W1": {"dc_gain_db": 80, "hf_gain_db": -6, "crossover_rad_s": 300.0},
                 "W2": 1.0e-3, "W3": "inverse_W1", "order": 4},
    })
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]
    assert {k: v["kind"] for k, v in doc.items()} == {"lqr": "lqr", "lqg": "lqg", "hinf": "mixsyn"}
    assert all(v["stable"] for v in doc.values())
    for name in ("lqr", "lqg", "hinf"):
        r = runner.invoke(app, ["simulate", str(cfg), "--controller", name, "--duration", "0.02",
                                "--realizations", "1", "--out", str(tmp_path / f"s_{name}")])
        assert r.exit_code == 0, r.output
        step = json.loads((tmp_path / f"s_{name}" / "simulate.json").read_text())["controllers"][name]
        assert step["rise_time_s"] is not None  # the integrator (or N) brings x to the set-point
        r = runner.invoke(app, ["export", str(cfg), "--controller", name, "--check", "--out",
                                str(tmp_path / f"e_{name}")])
        assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["robust", str(cfg), "--controller", "lqg", "--samples", "4", "--min-stable", "0",
                            "--out", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["optimize", str(cfg), "--controller", "lqg", "--max-iter", "3", "--out",
                            str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert "Q.0" in json.loads((tmp_path / "o" / "optimize.json").read_text())["parameters"]


def test_lqr_needs_a_sampled_domain(tmp_path):
    cfg = _stage_config(tmp_path, {"lqr": {"kind": "lqr", "Q": [1.0, 1.0], "R": 1.0}})
    r = runner.invoke(app, ["budget", str(cfg), "--set", "analysis.domain=continuous", "--out", str(tmp_path / "b")])
    assert r.exit_code != 0
    assert "sampled design" in r.output


@pytest.mark.slow
def test_antoniak_hinf_sweep_selects_the_best_design(tmp_path):
    """Fig. 11's procedure: every XOF stable with ||S|| < 6 dB; the largest XOFs lose the 10 dB gain margin.

    Paper: the optimum at XOF 668 rad/s, GM 10.0 dB, PM 76.8 deg, 65.7 Hz. On the printed 11th-order plant
    with the synthesis on the sampled model the same trade-off appears at a higher XOF and bandwidth
    (stated in docs/configs.md): GM falls and ||S|| rises with the XOF.
    """
    pytest.importorskip("slycot")
    r = runner.invoke(app, ["sweep", str(ROOT / "configs" / "sweeps" / "antoniak_hinf.yaml"), "--workers", "2",
                            "--out", str(tmp_path / "sw")])
    assert r.exit_code == 0, r.output  # gate: false -- failed requirements select, not fail
    doc = json.loads((tmp_path / "sw" / "summary.json").read_text())
    rows = doc["jobs"]
    gm = [row["requirements"]["controllers.hinf.gain_margin_db"]["value"] for row in rows]
    sp = [row["requirements"]["controllers.hinf.s_peak_db"]["value"] for row in rows]
    assert all(np.diff(gm) < 0)
    assert all(np.diff(sp) > 0)
    assert rows[-1]["status"] == "failed-requirement"  # 3000 rad/s: GM below 10 dB
    best = doc["best"]
    ok = [row for row in rows if row["status"] == "ok"]
    assert best["value"] == max(row["metrics"]["controllers.hinf.bandwidth_s_hz"] for row in ok)
    assert "best (max controllers.hinf.bandwidth_s_hz)" in r.output


def test_printed_eq3_destabilises_the_printed_plant(tmp_path):
    """Eq. (3), the printed (rounded) C(z) of the original design: a real closed-loop pole outside the unit circle."""
    d = yaml.safe_load(ANTONIAK.read_text())
    d["controllers"] = {"eq3": {"kind": "transfer_function", "Ts": 1.0e-4, "num": [0.0248, -0.0455, 0.02007],
                                "den": [1.0, -2.56, 2.166, -0.6065]}}
    p = tmp_path / "eq3.yaml"
    p.write_text(yaml.safe_dump(d))
    system = build_system(load_config(p).config)
    a = analyse_config(system)[0]
    poles = closed_loop_poles(system.sampled, a.controller, system.plant_d)
    worst = poles[np.argmax(np.abs(poles))]
    assert not a.stable
    assert abs(worst.imag) < 1e-9  # real: the rounded integrator pole left the unit circle
    assert worst.real == pytest.approx(1.0641, abs=1e-3)


def test_describe_lists_the_design_model_states():
    r = runner.invoke(app, ["describe", str(ANTONIAK)])
    assert r.exit_code == 0, r.output
    assert "lqg (lqg): Q and W weigh these 8 design-model states" in r.output
    assert "b7 [balanced state, Hankel singular value" in r.output


@pytest.mark.slow
def test_docs_table_i_matches_a_fresh_run():
    """docs/configs.md's Table I: the nanotune side of each row is what `budget` computes (to its printed digits)."""
    text = (ROOT / "docs" / "configs.md").read_text()
    rows = {m.group(1): [x.strip() for x in m.group(2).split("|")]
            for m in re.finditer(r"^\| [^|]*\(`(\w+)`\) \|(.*)\|$", text, flags=re.M)}
    assert set(rows) == {"original", "classical", "lqr", "lqg", "hinf"}
    names = [n for n in rows if n != "hinf" or hinf_available()]  # the mixsyn row needs slycot
    res = {a.name: a for a in analyse_config(build_system(load_config(ANTONIAK).config), names)}
    for name in names:
        cells = rows[name]
        a = res[name]
        mf = a.margin_figures
        ours = lambda cell: float(cell.split("/")[1].split()[0])  # noqa: E731
        s_db = -20 * math.log10(a.modulus_margin) if name == "lqr" else a.s_peak_db
        bw = a.f3db_hz if name in ("lqr", "lqg") else a.bandwidth_s_hz
        for cell, value in zip(cells[:4], (s_db, mf["gain_margin_db"], abs(mf["phase_margin_deg"]), bw), strict=True):
            digits = len(cell.split("/")[1].split()[0].split(".")[1])
            assert round(value, digits) == pytest.approx(ours(cell), abs=1.01 * 10 ** -digits), (name, cell)
        assert a.spectral_radius == pytest.approx(float(cells[4]), abs=2e-6), name


def test_mixsyn_on_an_integrator_is_a_one_line_error(tmp_path):
    """H-infinity synthesis has no solution with a plant pole on the imaginary axis: exit 2, one line, the cause."""
    pytest.importorskip("slycot")
    p = tmp_path / "int.yaml"
    p.write_text(yaml.safe_dump({
        "plant": {"kind": "transfer_function", "num": [1.0e3], "den": [1.0, 20.0, 0.0]}, "sampling": {"Ts": 1.0e-4},
        "controllers": {"h": {"kind": "mixsyn", "W1": {"dc_gain_db": 60, "hf_gain_db": -6, "crossover_rad_s": 100},
                              "W2": 0.01}}}))
    r = runner.invoke(app, ["budget", str(p), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1
    assert "controllers.h: mixsyn failed" in lines[0]
    assert "imaginary axis" in lines[0]
    assert not (tmp_path / "o").exists()


def test_without_slycot_a_shipped_config_runs_and_leaves_mixsyn_out(tmp_path, monkeypatch):
    """`pip install .` has no slycot: budget of every controller leaves mixsyn out with a note; named, exit 2."""
    import nanotune.kinds.controller_kinds as kinds

    monkeypatch.setattr(kinds, "hinf_available", lambda: False)
    monkeypatch.setitem(sys.modules, "slycot", None)
    small = ["--set", "analysis.grid.points=300"]
    r = runner.invoke(app, ["budget", str(ANTONIAK), "--out", str(tmp_path / "b"), *small])
    assert r.exit_code == 0, r.output
    assert 'controllers.hinf left out: mixsyn needs slycot: pip install "nanotune[hinf]"' in r.output
    doc = json.loads((tmp_path / "b" / "budget.json").read_text())
    assert set(doc["controllers"]) == {"original", "classical", "lqr", "lqg"}
    r = runner.invoke(app, ["budget", str(ANTONIAK), "--controller", "hinf", "--out", str(tmp_path / "h"), *small])
    assert r.exit_code == 2
    assert 'pip install "nanotune[hinf]"' in r.output
    assert not (tmp_path / "h").exists()
