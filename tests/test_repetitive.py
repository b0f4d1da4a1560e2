"""Plug-in repetitive control (Eielsen et al., Sec. III-A, E, F, Tables I and II; issue #17)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from nanotune.analysis.loop import close_loop, closed_loop_poles
from nanotune.analysis.rc_loop import composite, unstable_roots
from nanotune.cli import app
from nanotune.config import load_config
from nanotune.config.schema import RepetitiveSpec
from nanotune.design.repetitive import build_plugin, butterworth, group_delay_dc, optimal_delta, triangle, triangle_at
from nanotune.kinds import build_controller, repetitive_design
from nanotune.optimize.cost import CostFunction
from nanotune.optimize.solver import run_start
from nanotune.pipeline.system import analyse, build_system
from nanotune.runs.simulate_tracking import _measured_filter, sampled_config
from nanotune.simulate.tracking import reference_fn, simulate_tracking

ROOT = Path(__file__).resolve().parents[1]
EIELSEN = ROOT / "configs" / "eielsen2011.yaml"
runner = CliRunner()
RC = {"f_p_hz": 200.0, "q": {"order": 6, "cutoff_hz": 2000.0}, "w_t": {"order": 6, "k_t": 0.3, "cutoff_hz": 550.0}}


def _config(tmp_path, controllers: dict, domain: str = "continuous") -> Path:
    d = yaml.safe_load(EIELSEN.read_text())
    d["controllers"] = {**{k: d["controllers"][k] for k in ("optimal",)}, **controllers}
    d["analysis"]["domain"] = domain
    p = tmp_path / "rc.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def _with_rc(**w_t) -> dict:
    d = yaml.safe_load(EIELSEN.read_text())["controllers"]["optimal"]
    return {**d, "repetitive": {**RC, "w_t": {**RC["w_t"], **w_t}}}


def test_q_dc_group_delay_closed_form():
    """Butterworth of order n: tau(0) = sum_k sin((2k - 1) pi / 2n) / w_c; n = 6, 2 kHz: 3.0746e-4 s (Table I's limit)."""
    q = butterworth(6, 2000.0)
    exact = sum(math.sin((2 * k - 1) * math.pi / 12) for k in range(1, 7)) / (2 * math.pi * 2000.0)
    assert group_delay_dc(q) == pytest.approx(exact, rel=1e-12)
    assert exact == pytest.approx(3.0746e-4, abs=5e-9)  # the paper's five digits


@pytest.mark.parametrize(("f_p", "paper", "tol"), [
    (20, 3.074803e-4, 5e-4), (25, 3.074888e-4, 5e-4), (50, 3.075639e-4, 5e-4), (100, 3.078570e-4, 5e-4),
    (200, 3.090099e-4, 3e-3), (400, 3.113085e-4, 3e-3)])
def test_optimal_delta_reproduces_table_i(f_p, paper, tol):
    """delta of eq. (27) for the modified triangle (10 % smoothed): within 0.05 % (20-100 Hz) and 0.3 % (200, 400 Hz).

    The tolerances are the issue's: the smoothing polynomial is not printed (ours: the even quartic
    matching value, slope and curvature), and its higher harmonics weigh more at high f_p.
    """
    d = optimal_delta(butterworth(6, 2000.0), 1.0 / f_p, triangle(8192, 0.1))
    assert d == pytest.approx(paper, rel=tol)


def test_optimal_delta_tends_to_q_group_delay():
    q = butterworth(6, 2000.0)
    assert optimal_delta(q, 1.0, triangle(8192, 0.1)) == pytest.approx(group_delay_dc(q), rel=1e-5)


def test_modified_triangle_shape():
    n = 100_000
    r = triangle(n, 0.1)
    assert r.max() == pytest.approx(1.0, abs=1e-9)
    assert r.min() == pytest.approx(-1.0, abs=1e-9)
    straight = np.isclose(np.diff(r, 2), 0.0, atol=1e-12)  # zero curvature on the straight segments
    assert np.mean(~straight) == pytest.approx(0.1, abs=2e-3)  # 10 % of the period replaced
    d1 = np.diff(r) * n  # slope, per period: +-4/c0 on the segments
    assert np.max(np.abs(np.diff(d1))) < 1e-2  # C1 (a corner would jump by 8): at most curvature x 1/n
    np.testing.assert_allclose(triangle_at(np.array([0.25, 0.75]), 0.1), [0.0, 0.0], atol=1e-12)


def test_sampled_delay_is_thiran_exact_at_dc():
    spec = RepetitiveSpec.model_validate({**RC, "delta_s": 3.1e-4})
    p = build_plugin(repetitive_design(spec), 1e-5)
    D = (1 / 200 - 3.1e-4) / 1e-5
    assert p.n_delay + p.info["fractional_delay_samples"] == pytest.approx(D, rel=1e-12)
    assert 0.5 <= p.info["fractional_delay_samples"] < 1.5
    theta = np.array([1e-6, 1e-5])
    ph = np.unwrap(np.angle(p.delay(np.exp(1j * theta))))
    assert -np.diff(ph)[0] / np.diff(theta)[0] == pytest.approx(D, rel=1e-6)  # group delay at DC: Tp~ / Ts
    z = np.exp(1j * np.linspace(0.01, 3.1, 50))
    np.testing.assert_allclose(np.abs(p.delay(z)), 1.0, rtol=1e-12)  # all-pass: no gain error at any harmonic


def test_criterion_10_below_one_for_the_paper_rc_and_above_for_k_t_one(tmp_path):
    """Paper's RC (k_t 0.3, 550 Hz, Q 2 kHz) on the optimal loop: ||Q - T R|| about 0.79 < 1; k_t 1.0 fails it.

    0.79 and 1.15 (k_t 0.43 at 550 Hz) are in the seed notes; 'about' = 2 %.
    """
    cfg = load_config(_config(tmp_path, {"paper": _with_rc(), "k043": _with_rc(k_t=0.43), "k1": _with_rc(k_t=1.0)}))
    system = build_system(cfg.config)
    out = {}
    for name in ("paper", "k043", "k1"):
        ctrl = build_controller(cfg.config.controllers[name], system.plant, system.Ts, True)
        out[name] = analyse(system, ctrl, name, refine=False, above_nyquist=False).repetitive
    assert out["paper"]["criterion_nominal"] == pytest.approx(0.79, rel=0.02)
    assert out["k043"]["criterion_nominal"] == pytest.approx(1.15, rel=0.02)
    assert out["k1"]["criterion_nominal"] > 1
    assert out["paper"]["stable"]
    assert not out["k1"]["stable"]


@pytest.mark.slow
def test_stability_by_winding_equals_the_poles_with_the_delay_states(tmp_path):
    cfg = load_config(_config(tmp_path, {"paper": _with_rc(), "k1": _with_rc(k_t=1.0), "k2": _with_rc(k_t=2.0)},
                              "hybrid")).config
    system = build_system(cfg)
    for name, expect in (("paper", 0), ("k1", None), ("k2", None)):
        ctrl = build_controller(cfg.controllers[name], system.plant, system.Ts)
        poles = closed_loop_poles(system.sampled, composite(ctrl), system.plant_d)
        outside = int(np.sum(np.abs(poles) > 1))
        assert unstable_roots(system.sampled, ctrl)[0] == outside
        if expect is not None:
            assert outside == expect
    assert outside > 0  # k_t = 2 is unstable


def test_robust_criterion_15(tmp_path):
    zero = _with_rc()
    zero["repetitive"]["uncertainty"] = {"table": [[1.0, 0.0], [1.0e5, 0.0]]}
    some = _with_rc()
    some["repetitive"]["uncertainty"] = {"table": [[1.0, 0.05], [1.0e3, 0.2], [1.0e5, 1.0]]}
    cfg = load_config(_config(tmp_path, {"zero": zero, "some": some})).config
    system = build_system(cfg)
    res = {}
    for n in ("zero", "some"):
        ctrl = build_controller(cfg.controllers[n], system.plant, system.Ts, True)
        res[n] = analyse(system, ctrl, n, refine=False, above_nyquist=False).repetitive
    assert res["zero"]["criterion_robust"] == pytest.approx(res["zero"]["criterion_nominal"], rel=1e-12)
    assert res["some"]["criterion_robust"] > res["some"]["criterion_nominal"]


@pytest.mark.slow
def test_rc_filter_optimum_of_eq_24():
    """J_T = ||1 - W_T^-1 T|| minimised on the optimal damping PI: paper k_T 0.43, w_T 2 pi 570.

    Tolerances of the issue: 5 % on k_t (the DC gain of W_T^-1), 2 % on the cut-off (the paper rounds).
    """
    cfg = load_config(EIELSEN, ["targets.cost=rc_filter"]).config
    system = build_system(cfg)
    cf = CostFunction(system, cfg.controllers["optimal_rc"], name="optimal_rc")
    res = run_start(cf, cf.space.x0, max_iter=400)
    best = cf.space.values(res.x)
    assert best["repetitive.w_t.k_t"] == pytest.approx(0.43, rel=0.05)
    assert best["repetitive.w_t.cutoff_hz"] == pytest.approx(570.0, rel=0.02)
    assert res.value.cost < cf.evaluate(cf.space.x0).cost  # from the paper's final (0.3, 550)


@pytest.mark.parametrize("case", ["rc_filter", "deb"])
def test_a_stop_request_ends_every_solver_at_its_next_iteration(case):
    """should_stop (the pool's Ctrl-C event) ends Nelder-Mead (rc_filter) as it ends SLSQP and trust-constr:
    each takes StopIteration or a True return as scipy documents for it, so one iteration is recorded."""
    if case == "rc_filter":
        cfg = load_config(EIELSEN, ["targets.cost=rc_filter", "analysis.grid.points=300"]).config
        name = "optimal_rc"
    else:
        cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "pechgraber2024.yaml",
                          ["analysis.grid.points=300"]).config
        name = "lqg_i"
    cf = CostFunction(build_system(cfg), cfg.controllers[name], name=name)
    res = run_start(cf, cf.space.x0, max_iter=400, should_stop=lambda: True)
    assert res.interrupted
    assert len(res.history) == 1


def _track(f_p, name, amplitude=1.425e-6, periods=40):
    cfg = sampled_config(load_config(EIELSEN).config)
    system = build_system(cfg)
    spec = cfg.controllers[name]
    if spec.repetitive is not None:
        spec = spec.model_copy(update={"repetitive": spec.repetitive.model_copy(update={"f_p_hz": f_p})})
    ctrl = build_controller(spec, system.plant, system.Ts)
    run = simulate_tracking(system.plant_d, ctrl, reference_fn("triangle", 0.1), f_p, amplitude, periods,
                            cfg.plant.V_s, _measured_filter(spec, system.Ts))
    return run, system, ctrl


def test_tracking_steady_state_matches_the_sensitivity_at_the_harmonics():
    """The simulated steady-state error at each harmonic equals (1 - T(z)) r_k of the sampled loop with the RC."""
    run, _, ctrl = _track(200.0, "optimal_rc", periods=80)
    n = int(round(run.samples_per_period))
    e, r = run.error[-n:], run.r[-n:]
    E, Rk = np.fft.rfft(e) / n, np.fft.rfft(r) / n
    cfg = load_config(EIELSEN).config
    disc = cfg.model_copy(update={"analysis": cfg.analysis.model_copy(update={"domain": "discrete"})})
    system = build_system(disc)
    k = np.array([1, 3, 5, 7, 9, 11])
    G_uy, G_ur = ctrl.freqresp(k * 200.0)
    S = close_loop(system.sampled.response(k * 200.0), G_uy, G_ur).sens["reference"]
    np.testing.assert_allclose(np.abs(E[k]), np.abs(S * Rk[k]), rtol=2e-3, atol=1e-6 * 1.425e-6)


@pytest.mark.slow
def test_tracking_pi_only_at_20_hz_and_rc_at_100_200_hz():
    """Table II, linear model (no noise, hysteresis or quantisation):

    - PI only at 20 Hz: ME 8.9 % in the paper; the model gives the same order (within 20 %).
    - PI + RC at 100 Hz and 200 Hz: converged within ~10 periods (95 % of the initial excess shed) and,
      in the error the paper measures (W_a (r - x)), ME below 1 % at 100 Hz (paper 0.27 %) and about 1 % at
      200 Hz (paper 0.87 %): the residual is the harmonics near Q's 2 kHz cut-off, which no RC with this Q nulls.
    """
    pi, _, _ = _track(20.0, "optimal", periods=6)
    assert pi.figures["me_rel"] == pytest.approx(0.089, rel=0.2)
    for f_p, limit in ((100.0, 0.01), (200.0, 0.015)):
        rc, _, _ = _track(f_p, "optimal_rc")
        assert rc.figures["periods_to_converge"] <= 12
        assert rc.figures["me_measured_rel"] < limit
        assert not rc.figures["saturated"]
    assert rc.figures["me_rel"] < pi.figures["me_rel"]


@pytest.mark.slow
def test_simulate_reference_through_the_cli(tmp_path):
    csv = tmp_path / "sine.csv"
    t = np.arange(200) / 200 / 200.0
    csv.write_text("t,r\n" + "".join(f"{a:.9e},{b:.9e}\n" for a, b in zip(t, np.sin(2 * np.pi * 200 * t), strict=True)))
    for ref in ("triangle", str(csv)):
        out = tmp_path / f"s_{Path(ref).stem}"
        r = runner.invoke(app, ["simulate", str(EIELSEN), "--controller", "optimal_rc", "--reference", ref,
                                "--amplitude", "1e-6", "--periods", "12", "--out", str(out)])
        assert r.exit_code == 0, r.output
        doc = json.loads((out / "simulate.json").read_text())
        assert doc["mode"] == "tracking"
        assert doc["reference"]["f_p_hz"] == pytest.approx(200.0)  # the RC's own period
        c = doc["controllers"]["optimal_rc"]
        assert c["periods"] == 12
        assert c["repetitive"]["delay_samples"] > 400
        for f in ("tracking_transient.png", "tracking_steady_state.png", "tracking_error_psd.png", "report.html"):
            assert (out / f).is_file()
    r = runner.invoke(app, ["simulate", str(EIELSEN), "--controller", "optimal", "--reference", "sine",
                            "--out", str(tmp_path / "no")])
    assert r.exit_code == 2
    assert "--f-p" in r.output


@pytest.mark.slow
def test_budget_reports_the_repetitive_criteria(tmp_path):
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(EIELSEN), "--controller", "optimal_rc", "--out", str(out),
                            "--set", "analysis.grid.points=600"])
    assert r.exit_code == 0, r.output
    rc = json.loads((out / "budget.json").read_text())["controllers"]["optimal_rc"]["repetitive"]
    assert rc["criterion_nominal"] < 1
    assert rc["stable"]
    assert rc["delta_s"] == pytest.approx(3.090099e-4, rel=3e-3)  # Table I, 200 Hz
    assert (out / "repetitive_criteria.png").is_file()
    assert "||Q - T R|| = 0.78" in r.output


@pytest.mark.slow
def test_export_of_the_repetitive_controller(tmp_path):
    """C99 with a ring buffer: compiled (-Werror) and replayed against nanotune's loop; the .mat/json/python-control
    forms carry the plug-in, and the python-control object is the analysed controller (1 + Gamma) C."""
    from nanotune.export.exported import control_statespace, export_controller

    out = tmp_path / "e"
    r = runner.invoke(app, ["export", str(EIELSEN), "--controller", "optimal_rc", "--check", "--out", str(out)])
    assert r.exit_code == 0, r.output
    chk = json.loads((out / "optimal_rc" / "export_check.json").read_text())
    assert chk["max_rel_err_double"] < 1e-9
    assert chk["max_rel_err_float"] < 1e-3
    assert chk["stable_float"]
    doc = json.loads((out / "optimal_rc" / "controller.json").read_text())
    assert doc["repetitive"]["n_delay"] == 468  # (5 ms - delta) / 10 us = 468 + 1.08
    assert "nanotune_optimal_rc_base_step" in (out / "optimal_rc" / "optimal_rc.c").read_text()
    cfg = load_config(EIELSEN).config
    system = build_system(sampled_config(cfg))
    ctrl = build_controller(cfg.controllers["optimal_rc"], system.plant, system.Ts)
    sys_c = control_statespace(export_controller("optimal_rc", ctrl, 100.0))
    f = np.array([10.0, 200.0, 333.0, 1500.0])
    z = np.exp(2j * np.pi * f * system.Ts)
    H = np.array([sys_c(zk) for zk in z])[:, 0, :]  # inputs [r, x_meas]
    _, G_ur = ctrl.freqresp(f)
    np.testing.assert_allclose(H[:, 0], G_ur, rtol=1e-7)


def test_optimising_a_controller_with_an_rc_rejects_an_unstable_repetitive_loop():
    """The base loop's poles do not see the RC: a cost evaluation counts the RC's roots as well."""
    cfg = load_config(EIELSEN, ["controllers.optimal_rc.k_i={value: 7.05e+9, min: 1.0e+8, max: 1.0e+10}",
                                "controllers.optimal_rc.repetitive.w_t.k_t=2.0"]).config
    system = build_system(cfg)
    cf = CostFunction(system, cfg.controllers["optimal_rc"], name="optimal_rc")
    v = cf.evaluate(cf.space.x0)
    assert not v.ok
    assert "repetitive loop unstable" in v.reason
