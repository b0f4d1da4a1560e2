"""State-space plants exactly as the user wrote them (issue: weights on the user's states, delays in the design,
every crossover found). References are closed forms, scipy's DARE solver and python-control, never golden files."""

import json
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
import yaml
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.kinds import build_controller
from nanotune.pipeline.system import analyse, build_plant, build_system
from nanotune.plant.statespace import zoh_matrices

runner = CliRunner()
TS = 1e-4
WN = 2 * np.pi * 1400.0  # the stage's mode, rad/s
ZETA = 0.02
GAIN = 2e-6  # m/V at DC
# position (m) and velocity (m/s): matrix_balance scales them by about 1/256 and 1, the case that was off
A = [[0.0, 1.0], [-WN ** 2, -2 * ZETA * WN]]
B = [[0.0], [GAIN * WN ** 2]]
C = [[1.0, 0.0]]
Q = [1.0e4, 1.0]
R = 0.02


def _stage(tmp_path, controllers, plant_extra=None, grid=None, name="stage.yaml"):
    plant = {"kind": "state_space", "A": A, "B": B, "C": C, "states": ["x [m]", "v [m/s]"], **(plant_extra or {})}
    d = {"plant": plant, "sampling": {"Ts": TS},
         "noise": [{"name": "sensor", "location": "position_sensor", "white": 1.0e-22}],
         "controllers": controllers, "analysis": {"grid": grid or {"f_min_hz": 1.0, "points": 400}}}
    p = tmp_path / name
    p.write_text(yaml.safe_dump(d))
    return p


def _dlqr(Phi, Gam, Qm, Rm, N=None):
    """scipy's DARE solution and the gain of u = -K x (with a cross weight N)."""
    P = scipy.linalg.solve_discrete_are(Phi, Gam, Qm, Rm, s=N)
    S = Gam.T @ P @ Phi + (0 if N is None else N.T)
    return np.linalg.solve(Rm + Gam.T @ P @ Gam, S), P


def test_exported_lqr_gains_are_dlqr_of_the_users_zoh_model(tmp_path):
    cfg = _stage(tmp_path, {"lqr": {"kind": "lqr", "Q": Q, "R": R}})
    out = tmp_path / "exp"
    r = runner.invoke(app, ["export", str(cfg), "--out", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "lqr" / "controller.json").read_text())
    Phi, Gam = (np.asarray(m) for m in scipy.signal.cont2discrete((np.array(A), np.array(B), np.array(C), [[0.0]]),
                                                                   TS, method="zoh")[:2])
    K, _ = _dlqr(Phi, Gam, np.diag(Q), np.array([[R]]))
    N = 1.0 / (np.array(C) @ np.linalg.solve(np.eye(2) - Phi + Gam @ K, Gam))[0, 0]
    D = np.array(doc["D"])[0]  # w = [r, x_meas, x, v]
    assert doc["inputs"] == ["r", "x_meas", "x", "v"]  # the user's states, in the user's order and units
    assert doc["input_units"] == ["m", "m", "m", "m/s"]
    np.testing.assert_allclose(D[0], N, rtol=1e-6)
    np.testing.assert_allclose(D[2:], -K[0], rtol=1e-6)  # fed the measured physical states: no 256x
    assert D[1] == 0.0


def _spectral_radius(tmp_path, controllers, plant_extra):
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(_stage(tmp_path, controllers, plant_extra)), "--out", str(out)])
    assert r.exit_code == 0, r.output
    return json.loads((out / "budget.json").read_text())["controllers"]


def _augmented(Phi, Gam, ell):
    """The delay-augmented ZOH model, states [x, u[k-l], ..., u[k-1]] (integer delay)."""
    n = Phi.shape[0]
    Pa = np.zeros((n + ell, n + ell))
    Pa[:n, :n] = Phi
    Pa[:n, n] = Gam[:, 0]
    for j in range(ell - 1):
        Pa[n + j, n + j + 1] = 1.0
    Ga = np.zeros((n + ell, 1))
    Ga[-1, 0] = 1.0
    return Pa, Ga


def test_a_delay_is_in_the_lqr_design(tmp_path):
    """delay 2 Ts: the closed-loop spectral radius is that of dlqr on the delay-augmented model (delay states
    unweighted); the controller's memory of its past outputs adds poles at z = 0 only."""
    q = [1.0e10, 1.0]  # a stiff position weight (0.6 of Nyquist): the delay matters
    doc = _spectral_radius(tmp_path, {"lqr": {"kind": "lqr", "Q": q, "R": R}}, {"delay_s": 2 * TS})
    Phi, Gam = zoh_matrices(np.array(A), np.array(B), TS)
    Pa, Ga = _augmented(Phi, Gam, 2)
    Ka, _ = _dlqr(Pa, Ga, scipy.linalg.block_diag(np.diag(q), np.zeros((2, 2))), np.array([[R]]))
    rho = max(abs(np.linalg.eigvals(Pa - Ga @ Ka)))
    assert doc["lqr"]["stable"]
    assert doc["lqr"]["spectral_radius"] == pytest.approx(rho, rel=1e-6)
    # the gains designed without the delay: with the delay, the loop is unstable
    K, _ = _dlqr(Phi, Gam, np.diag(q), np.array([[R]]))
    Kz = np.hstack([K, np.zeros((1, 2))])
    assert max(abs(np.linalg.eigvals(Pa - Ga @ Kz))) > 1.0


def _balanced(Phi):
    """The power-of-two scaling ``Phi = D Pb D^-1`` in which a peer solver is accurate on this stage."""
    _, (d, _) = scipy.linalg.matrix_balance(Phi, permute=False, separate=True)
    return d


def test_lqr_cross_weight_and_continuous_weights(tmp_path):
    """N (x'Nu) as dlqr (scipy's DARE with s = N; python-control's dlqr in balanced coordinates, mapped back);
    weights: continuous as lqrd (Van Loan by quadrature) followed by the same DARE."""
    control = pytest.importorskip("control")
    Nw = [0.3, 0.01]
    cfg = load_config(_stage(tmp_path, {"lqr": {"kind": "lqr", "Q": Q, "R": R, "N": Nw}})).config
    s = build_system(cfg)
    ctrl = build_controller(cfg.controllers["lqr"], s.plant, TS)
    Phi, Gam = zoh_matrices(np.array(A), np.array(B), TS)
    Nm = np.array(Nw).reshape(2, 1)
    K, _ = _dlqr(Phi, Gam, np.diag(Q), np.array([[R]]), Nm)
    np.testing.assert_allclose(ctrl.info["K"], K[0], rtol=1e-8)
    # python-control on the user's coordinates has a residual of 1e-6 here; in balanced ones it agrees
    d = _balanced(Phi)
    Kb, _, _ = control.dlqr(Phi * d[None, :] / d[:, None], Gam / d[:, None], np.diag(Q) * d[:, None] * d[None, :],
                            np.array([[R]]), Nm * d[:, None])
    np.testing.assert_allclose(ctrl.info["K"], Kb[0] / d, rtol=1e-8)
    # continuous: MATLAB lqrd = dlqr of Van Loan's Qd, Rd, Nd; the reference integral by quadrature
    cfg = load_config(_stage(tmp_path, {"lqr": {"kind": "lqr", "Q": Q, "R": R, "weights": "continuous"}},
                             name="c.yaml")).config
    ctrl = build_controller(cfg.controllers["lqr"], build_plant(cfg.plant), TS)
    Ab = np.zeros((3, 3))
    Ab[:2, :2], Ab[:2, 2:] = A, B
    W = scipy.linalg.block_diag(np.diag(Q), [[R]])
    ts = np.linspace(0.0, TS, 401)
    vals = np.array([scipy.linalg.expm(Ab.T * t) @ W @ scipy.linalg.expm(Ab * t) for t in ts])
    Wd = scipy.integrate.simpson(vals, x=ts, axis=0)
    Kc, _ = _dlqr(Phi, Gam, Wd[:2, :2], Wd[2:, 2:], Wd[:2, 2:])
    np.testing.assert_allclose(ctrl.info["K"], Kc[0], rtol=1e-6)  # Simpson on 400 intervals: ~1e-10


def test_lqg_with_noise_input_matrix_and_cross_covariance(tmp_path):
    """G and E[w v'] as MATLAB kalman: L = (Phi P C' + G N)(C P C' + V)^-1, P from the DARE with that cross term."""
    control = pytest.importorskip("control")
    G = [[0.0], [1.0]]  # a force disturbance on the velocity only
    spec = {"kind": "lqg", "Q": Q, "R": R, "W": [4.0e-6], "V": 1.0e-16, "G": G}
    cfg = load_config(_stage(tmp_path, {"lqg": spec})).config
    ctrl = build_controller(cfg.controllers["lqg"], build_plant(cfg.plant), TS)
    Phi, _ = zoh_matrices(np.array(A), np.array(B), TS)
    Cm, Gm = np.array(C), np.array(G)
    P = scipy.linalg.solve_discrete_are(Phi.T, Cm.T, Gm @ [[4.0e-6]] @ Gm.T, np.array([[1.0e-16]]))
    L = Phi @ P @ Cm.T @ np.linalg.inv(Cm @ P @ Cm.T + 1.0e-16)
    np.testing.assert_allclose(ctrl.info["L"], L, rtol=1e-6)
    # python-control's dlqe, in balanced coordinates (x = D x_b: L = D L_b); on the user's ones it is 1 % off
    d = _balanced(Phi)
    Lb, _, _ = control.dlqe(Phi * d[None, :] / d[:, None], Gm / d[:, None], Cm * d[None, :], np.array([[4.0e-6]]),
                            np.array([[1.0e-16]]))
    # a stiff filter problem (V/W = 2.5e-11): slycot's solution differs from scipy's and ours by 2.4e-6
    np.testing.assert_allclose(ctrl.info["L"], Lb * d[:, None], rtol=1e-5)
    cross = [[2.0e-12]]
    cfg = load_config(_stage(tmp_path, {"lqg": {**spec, "noise_cross": cross}}, name="x.yaml")).config
    ctrl = build_controller(cfg.controllers["lqg"], build_plant(cfg.plant), TS)
    S = Gm @ np.array(cross)
    P = scipy.linalg.solve_discrete_are(Phi.T, Cm.T, Gm @ [[4.0e-6]] @ Gm.T, np.array([[1.0e-16]]), s=S)
    Lx = (Phi @ P @ Cm.T + S) @ np.linalg.inv(Cm @ P @ Cm.T + 1.0e-16)
    np.testing.assert_allclose(ctrl.info["L"], Lx, rtol=1e-6)
    assert not np.allclose(ctrl.info["L"], L, rtol=1e-3)  # the cross covariance matters here


def test_random_plants_with_delays_match_augmented_dlqr():
    """Order 2-8, delays 0-3 Ts (fractional too): the design's gains are dlqr's on the delay-augmented ZOH model."""
    from nanotune.config.schema import LqrSpec
    from nanotune.kinds import build_controller as design_lqr
    from nanotune.plant.statespace import StateSpace, zoh_with_delay

    rng = np.random.default_rng(11)
    for case in range(8):
        n = int(rng.integers(2, 9))
        delay = float(rng.choice([0.0, 1.0, 2.0, 3.0, 1.4, 2.7])) * TS
        # a stable random plant with states of very different scales (as a user writes them)
        A0 = rng.normal(size=(n, n)) * 2000.0
        A0 -= (np.max(np.linalg.eigvals(A0).real) + 500.0) * np.eye(n)
        D = np.diag(10.0 ** rng.uniform(-4, 2, n))
        Au = D @ A0 @ np.linalg.inv(D)
        Bu = D @ rng.normal(size=(n, 1))
        Cu = rng.normal(size=(1, n)) @ np.linalg.inv(D)
        q = 10.0 ** rng.uniform(-2, 2, n) / np.diag(D) ** 2
        plant = StateSpace(Au, Bu, Cu, np.zeros((1, 1)), delay_s=delay)
        ctrl = design_lqr(LqrSpec(kind="lqr", Q=list(q), R=1.0), plant, TS)
        if delay:
            Pa, Ga, ell = zoh_with_delay(Au, Bu, TS, delay)
        else:
            (Pa, Ga), ell = zoh_matrices(Au, Bu, TS), 0
        Ka, _ = _dlqr(Pa, Ga, scipy.linalg.block_diag(np.diag(q), np.zeros((ell, ell))), np.array([[1.0]]))
        np.testing.assert_allclose(ctrl.info["K_x"], Ka[0, :n], rtol=1e-6, err_msg=f"case {case}")
        if ell:
            np.testing.assert_allclose(ctrl.info["K_delay"], Ka[0, n:], rtol=1e-6, err_msg=f"case {case}")
        assert ctrl.info["delay_states"] == ell


def test_lqg_i_with_a_delay_separates_into_its_lqr_and_kalman_poles(tmp_path):
    """lqg_i on a state-space plant with a delay of 1.5 Ts: the closed loop's poles are those of the augmented
    LQR+I and of the augmented estimator (separation principle), plus the delay-state copies at z = 0."""
    spec = {"kind": "lqg_i", "q": [1.0e8, 1.0, 1.0e9], "R": 1.0, "qn": [1.0e-10, 1.0e-2], "rn": [1.0e-14]}
    cfg = load_config(_stage(tmp_path, {"k": spec}, {"delay_s": 1.5 * TS})).config
    s = build_system(cfg)
    ctrl = build_controller(cfg.controllers["k"], s.plant, TS)
    a = analyse(s, ctrl, "k")
    lq, kf = ctrl.info["designs"]
    d = ctrl.info
    expect = np.concatenate([np.linalg.eigvals(lq.Phi - lq.Gamma @ lq.K), np.linalg.eigvals(d["Phi"] - kf.L @ d["C"])])
    rho = max(abs(expect))
    assert d["delay_states"] == 2
    assert a.stable
    assert a.spectral_radius == pytest.approx(rho, rel=1e-6)


def test_pi_loop_crossing_below_the_grid(tmp_path):
    """An integral controller crossing at 0.008 Hz with a grid from 0.1 Hz: PM ~ 90 deg there, f3dB ~ 0.008 Hz."""
    ki = 2 * np.pi * 0.008  # L = ki/s at low frequency (the plant's DC gain is 1)
    wp = 2 * np.pi * 100.0
    d = {"plant": {"kind": "transfer_function", "num": [wp], "den": [1.0, wp]},
         "sampling": {"Ts": TS},
         "noise": [{"name": "sensor", "location": "position_sensor", "white": 1.0e-22}],
         "controllers": {"pi": {"kind": "transfer_function", "num": [ki], "den": [1.0, 0.0]}},
         "analysis": {"grid": {"f_min_hz": 0.1, "points": 300}, "f1_hz": 0.1}}
    p = tmp_path / "pi.yaml"
    p.write_text(yaml.safe_dump(d))
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(p), "--out", str(out)])
    assert r.exit_code == 0, r.output
    c = json.loads((out / "budget.json").read_text())["controllers"]["pi"]
    pm = [m for m in c["margins"] if m["type"] == "phase_margin"]
    assert len(pm) == 1
    assert pm[0]["frequency_hz"] == pytest.approx(0.008, rel=1e-3)  # |ki/(j w)| = 1 at w = ki
    # 90 deg less the plant's and the hold's phase at 0.008 Hz (both ~5e-3 deg)
    assert c["phase_margin_deg"] == pytest.approx(90.0, abs=0.05)
    # T = 1/(1 + s/ki): |T| = -3.0 dB (the definition's level, not -3.01) at ki sqrt(10^0.3 - 1)
    assert c["f3db_hz"] == pytest.approx(0.008 * math.sqrt(10 ** 0.3 - 1), rel=1e-3)
    assert "phase_margin_deg" not in c["notes"]


def test_a_missing_margin_is_null_with_its_reason(tmp_path):
    """A loop that never reaches |L| = 1 has no phase margin: null and a note, never a placeholder 180 deg."""
    d = {"plant": {"kind": "transfer_function", "num": [1.0], "den": [1.0, 1.0]},
         "sampling": {"Ts": TS},
         "noise": [{"name": "sensor", "location": "position_sensor", "white": 1.0e-22}],
         "controllers": {"p": {"kind": "transfer_function", "num": [0.1], "den": [1.0]}},
         "analysis": {"grid": {"f_min_hz": 0.1, "points": 200}}}
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(d))
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(p), "--out", str(out)])
    assert r.exit_code == 0, r.output
    c = json.loads((out / "budget.json").read_text())["controllers"]["p"]
    assert c["phase_margin_deg"] is None
    assert "no gain crossover" in c["notes"]["phase_margin_deg"]
    assert c["f3db_hz"] is None  # |T| = 0.1/1.1 at DC: -20.8 dB
    assert "below -3 dB at every frequency" in c["notes"]["f3db_hz"]
    assert c["modulus_margin"] > 0.9  # |1 + L| >= 1 - 0.1 for a loop gain of at most 0.1


def test_describe_names_the_users_states(tmp_path):
    cfg = _stage(tmp_path, {"lqr": {"kind": "lqr", "Q": Q, "R": R}}, {"delay_s": 2 * TS})
    r = runner.invoke(app, ["describe", str(cfg)])
    assert r.exit_code == 0, r.output
    assert "x [m]" in r.output
    assert "v [m/s]" in r.output
    assert "u[k-2]" in r.output
    assert "u[k-1]" in r.output
    # without names: x1, x2 as written, never the realisation's section states
    cfg = _stage(tmp_path, {"lqr": {"kind": "lqr", "Q": Q, "R": R}}, {"states": None}, name="n.yaml")
    r = runner.invoke(app, ["describe", str(cfg)])
    assert "x1 [state 1 of A as written]" in r.output
    assert "section realisation" not in r.output
