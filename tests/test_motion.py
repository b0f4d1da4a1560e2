"""Moves: time-optimal profiles, the feedforward from the model, the tracking error in the budget and in simulate."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.motion.profile import MoveLimits, plan_move, sample_move
from nanotune.motion.tracking import inverse_series

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _random_limits(rng, snap: bool) -> MoveLimits:
    """Limits spread over decades, so that every regime (each limit reached or not) occurs."""
    return MoveLimits(10 ** rng.uniform(-6, -1) * rng.choice([-1, 1]), 10 ** rng.uniform(-4, -1),
                      10 ** rng.uniform(-3, 1), 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(0, 5) if snap else None)


def _classical_jerk_limited_time(D: float, v: float, a: float, j: float) -> float:
    """The seven-segment minimum time, written from the textbook cases (not from nanotune's boxes)."""
    if v * j >= a * a:  # a reachable at v
        Ta = v / a + a / j
    else:
        Ta = 2 * math.sqrt(v / j)
    if D >= v * Ta:
        return D / v + Ta
    # v not reached: the largest v' with D = v' Ta(v')
    if D >= 2 * a**3 / j**2:  # a reached: v'^2/a + v' a/j = D
        vp = (-a * a / j + math.sqrt((a * a / j) ** 2 + 4 * D * a)) / 2
        return 2 * (vp / a + a / j)
    return 4 * (D / (2 * j)) ** (1 / 3)  # jerk only


def test_jerk_limited_move_times_equal_ruckig_and_the_textbook_minimum():
    ruckig = pytest.importorskip("ruckig")
    rng = np.random.default_rng(7)
    for _ in range(10):
        lim = _random_limits(rng, snap=False)
        T = plan_move(lim).duration_s
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [lim.distance_m]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [lim.v_max], [lim.a_max], [lim.j_max]
        traj = ruckig.Trajectory(1)
        ruckig.Ruckig(1).calculate(inp, traj)
        # 1e-9: the acceptance figure; both are closed forms evaluated in double precision
        assert T == pytest.approx(traj.duration, rel=1e-9)
        assert T == pytest.approx(_classical_jerk_limited_time(abs(lim.distance_m), lim.v_max, lim.a_max, lim.j_max),
                                  rel=1e-9)


@pytest.mark.parametrize("snap", [False, True])
def test_no_limit_is_exceeded_and_the_position_is_reached(snap):
    rng = np.random.default_rng(11)
    for _ in range(10):
        lim = _random_limits(rng, snap)
        p = plan_move(lim)
        t = np.sort(np.r_[np.linspace(0, p.duration_s, 4001), p.switch_times_s,
                          np.array(p.switch_times_s) * (1 + 1e-12)])
        x = p.evaluate(t)
        for k, L in enumerate(lim.limits):
            assert np.max(np.abs(x[k + 1])) <= L * (1 + 1e-9), (k, lim)
        assert x[0, -1] == lim.distance_m  # exactly
        # monotone (no overshoot) up to rounding of the Taylor steps (1e-12 of the distance)
        assert np.all(np.diff(x[0]) * np.sign(lim.distance_m) >= -1e-12 * abs(lim.distance_m))


def test_snap_limited_move_with_every_limit_reached_is_the_closed_form():
    # T = D/v + v/a + a/j + j/s when each box is at least the sum of the shorter ones (15 segments)
    D, v, a, j, s = 0.01, 0.01, 0.05, 0.5, 20.0
    p = plan_move(MoveLimits(D, v, a, j, s))
    assert p.boxes_s == pytest.approx((D / v, v / a, a / j, j / s), rel=1e-12)
    assert p.duration_s == pytest.approx(D / v + v / a + a / j + j / s, rel=1e-12)
    assert len(p.phases_s) == 15
    assert p.peaks == pytest.approx((v, a, j, s), rel=1e-12)


def test_sampled_move_starts_at_rest_and_holds_the_distance_over_the_dwell():
    p = plan_move(MoveLimits(1e-3, 1e-2, 0.5, 50.0))
    t, x = sample_move(p, 1e-4, dwell_s=0.01)
    assert t[0] == 0.0
    assert np.all(x[:, 0] == 0.0)
    assert t[-1] >= p.duration_s + 0.01 - 1e-12
    assert np.all(x[0, t >= p.duration_s] == 1e-3)


def test_inverse_series_of_a_rigid_body_with_a_mode_hold_and_delay():
    # P = K w^2 / (s^2 (s^2 + 2 zeta w s + w^2)): 1/P = s^2 / K (1 + 2 zeta s / w + s^2 / w^2)
    K, w, z = 20.0, 2 * np.pi * 300.0, 0.05
    num, den = np.array([K * w * w]), np.array([1.0, 2 * z * w, w * w, 0.0, 0.0])
    c = inverse_series(num, den)
    assert c[:2] == pytest.approx([0.0, 0.0], abs=1e-15)
    assert c[2] == pytest.approx(1 / K, rel=1e-12)
    assert c[3] == pytest.approx(2 * z / (K * w), rel=1e-12)
    assert c[4] == pytest.approx(1 / (K * w * w), rel=1e-12)
    # the hold's inverse sT/(1 - e^{-sT}) = 1 + sT/2 + (sT)^2/12 and a delay's e^{s tau} multiply the series
    T, tau = 1e-4, 3e-4
    ch = inverse_series(np.array([K]), np.array([1.0, 0.0, 0.0]), delay_s=tau, hold_Ts=T)
    assert ch[2] == pytest.approx(1 / K, rel=1e-12)
    assert ch[3] == pytest.approx((T / 2 + tau) / K, rel=1e-12)
    assert ch[4] == pytest.approx((T * T / 12 + tau * T / 2 + tau * tau / 2) / K, rel=1e-12)


def test_a_plant_with_a_zero_at_the_origin_has_no_auto_feedforward():
    from nanotune.errors import ModelError

    with pytest.raises(ModelError, match="zero at s = 0"):
        inverse_series(np.array([1.0, 0.0]), np.array([1.0, 2.0, 1.0]))


def _move_config(tmp_path, base: str, move: dict, feedforward: dict | None, noise: bool = True,
                 extra: dict | None = None) -> Path:
    import yaml

    cfg = yaml.safe_load((ROOT / "configs" / base).read_text())
    if not noise:
        cfg["noise"] = []
    cfg["reference"] = {"kind": "move", **move}
    if feedforward is not None:
        cfg["feedforward"] = feedforward
    cfg.update(extra or {})
    for n in cfg.get("noise", []):
        if isinstance(n.get("timeseries"), dict):
            n["timeseries"]["file"] = str(ROOT / "configs" / n["timeseries"]["file"])
    p = tmp_path / f"{Path(base).stem}_{len(list(tmp_path.iterdir()))}.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def _tracking(result_dir: Path, name: str = "budget.json") -> dict:
    doc = json.loads((result_dir / name).read_text())
    return {n: c["tracking"] for n, c in doc["controllers"].items()}


MOVE = {"distance_m": 1e-5, "v_max": 2e-3, "a_max": 0.2, "j_max": 200.0}
AUTO = {t: "auto" for t in ("position", "velocity", "acceleration", "jerk")}


@pytest.mark.slow
def test_feedforward_from_the_model_cuts_the_tracking_error_and_budget_and_simulate_agree(tmp_path):
    """Pechgraber's stage (a voice coil on a flexure: stiffness, damping, mass, coil lag) on a 10 um move."""
    runs = {}
    for label, ff in (("none", None), ("acceleration", {"acceleration": "auto"}), ("auto", AUTO)):
        cfg = _move_config(tmp_path, "pechgraber2024.yaml", MOVE, ff, noise=False)
        for cmd in ("budget", "simulate"):
            out = tmp_path / f"{label}_{cmd}"
            args = [cmd, str(cfg), "--out", str(out)] + (["--reference", "move"] if cmd == "simulate" else [])
            r = runner.invoke(app, args)
            assert r.exit_code == 0, r.output
        runs[label] = (_tracking(tmp_path / f"{label}_budget"), _tracking(tmp_path / f"{label}_simulate",
                                                                          "simulate.json"))
    for label, (bud, sim) in runs.items():
        for n in bud:
            # two computations: the DFT of the periodic move through the loop's responses, and the sampled
            # loop stepped in time; 2 %: the acceptance figure (they agree to 4 digits)
            assert sim[n]["rms_m"] == pytest.approx(bud[n]["rms_m"], rel=0.02), (label, n)
            assert sim[n]["peak_m"] == pytest.approx(bud[n]["peak_m"], rel=0.02), (label, n)
    for n in runs["none"][0]:
        peak = {k: runs[k][0][n]["peak_m"] for k in runs}
        assert peak["acceleration"] < peak["none"]  # the mass term alone: the flexure and the coil are left
        assert peak["auto"] * 10 <= peak["none"], (n, peak)  # the acceptance's 10x (measured about 500x)


@pytest.mark.slow
def test_snap_feedforward_lowers_the_error_on_a_stage_with_a_compliant_mode(tmp_path):
    move = {"distance_m": 1e-4, "v_max": 5e-3, "a_max": 0.5, "j_max": 200.0, "s_max": 2e5}
    peaks = {}
    for label, ff in (("aj", {"acceleration": "auto", "jerk": "auto"}),
                      ("ajs", {"acceleration": "auto", "jerk": "auto", "snap": "auto"})):
        cfg = _move_config(tmp_path, "okyay2018_move.yaml", move, ff, noise=False)
        r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / label)])
        assert r.exit_code == 0, r.output
        peaks[label] = _tracking(tmp_path / label)["lead_lag"]["peak_m"]
    # the current loop of okyay2018's plant is the compliant mode: its static compliance is the snap term
    assert peaks["ajs"] < 0.5 * peaks["aj"], peaks


def test_the_move_row_joins_the_budget_and_its_total(tmp_path):
    cfg = _move_config(tmp_path, "okyay2018.yaml", {"distance_m": 1e-4, "v_max": 3e-3, "a_max": 0.1, "j_max": 20.0},
                       None)
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(out)])
    assert r.exit_code == 0, r.output
    c = json.loads((out / "budget.json").read_text())["controllers"]["lead_lag"]
    rms = c["rms_m"]
    noise = [v for k, v in rms.items() if k not in ("total", "move")]
    # uncorrelated: mean squares add (the move's over the move, the noise's stationary)
    assert rms["total"] == pytest.approx(math.sqrt(sum(v * v for v in noise) + rms["move"] ** 2), rel=1e-9)
    assert rms["move"] == pytest.approx(c["tracking"]["rms_m"], rel=1e-12)
    assert "move" in r.output  # its column in the terminal table


def test_a_noise_source_may_not_be_called_move_beside_a_move(tmp_path):
    cfg = _move_config(tmp_path, "okyay2018.yaml", {"distance_m": 1e-4, "v_max": 3e-3, "a_max": 0.1, "j_max": 20.0},
                       None)
    text = cfg.read_text().replace("name: dac", "name: move")
    cfg.write_text(text)
    r = runner.invoke(app, ["budget", str(cfg)])
    assert r.exit_code == 2
    assert "noise.1.name" in r.output


@pytest.mark.slow
def test_okyay_move_control_error_sits_at_the_encoder_harmonics_and_correction_removes_them(tmp_path):
    """Okyay et al.'s trajectory test: F 3 mm/s over a 4 um period puts the encoder's error at 750 and 1500 Hz."""
    import yaml

    from nanotune.analysis.loop import close_loop
    from nanotune.config import load_config
    from nanotune.kinds import build_controller
    from nanotune.pipeline.system import build_system

    # small harmonics: the closed form |S_c(f)| a_k is the linear answer; with larger ones the encoder's
    # error of the loop's own motion adds cross-terms (e'(x) dx: 2 % at 1500 Hz with 15 nm at 750 Hz)
    amps = [1.0e-9, 0.5e-9]
    cfg = yaml.safe_load((ROOT / "configs" / "okyay2018_move.yaml").read_text())
    cfg["noise"][2]["periodic"] = {"feedrate_m_s": 3e-3, "period_m": 4e-6, "harmonics_m": amps}
    cfg["noise"] = cfg["noise"][2:]  # the encoder's white noise would sit in the DFT's bins beside such lines
    small = tmp_path / "small.yaml"
    small.write_text(yaml.safe_dump(cfg))
    short = ["--set", "reference.distance_m=0.006"]  # constant feedrate from 1.25 to 2 s: 560 signal periods
    r = runner.invoke(app, ["simulate", str(small), "--reference", "move", "--out", str(tmp_path / "s"), *short])
    assert r.exit_code == 0, r.output
    tr = _tracking(tmp_path / "s", "simulate.json")["lead_lag"]
    loaded = load_config(small, ["reference.distance_m=0.006"])
    system = build_system(loaded.config)
    ctrl = build_controller(loaded.config.controllers["lead_lag"], system.plant, system.Ts)
    f = np.array([750.0, 1500.0])
    cl = close_loop(system.sampled.response(f), *ctrl.freqresp(f))
    expect = np.abs(cl.sens_control["position_sensor"]) * np.array(amps)
    got = [h["amplitude_m"] for h in tr["harmonics"][:2]]
    assert [h["frequency_hz"] for h in tr["harmonics"][:2]] == pytest.approx([750.0, 1500.0], rel=1e-12)
    assert got == pytest.approx(expect, rel=0.02)  # the acceptance's 2 %

    # the shipped encoder (signals with an offset and an amplitude mismatch), corrected with a fit of a record
    from nanotune.measure.quadrature import quadrature_signals

    sig = yaml.safe_load((ROOT / "configs" / "okyay2018_move.yaml").read_text())["noise"][2]["periodic"]["signals"]
    rng = np.random.default_rng(5)
    x = np.linspace(0.0, 3 * 4e-6, 3000)
    A, B = quadrature_signals(2 * np.pi * x / 4e-6, sig)
    rec = tmp_path / "ab.csv"
    np.savetxt(rec, np.column_stack([A + rng.normal(0, 2e-3, x.size), B + rng.normal(0, 2e-3, x.size), x]),
               delimiter=",", header="a,b,position_m", comments="")
    r = runner.invoke(app, ["encoder", "fit", str(rec), "--period-m", "4e-6", "--out", str(tmp_path / "enc")])
    assert r.exit_code == 0, r.output
    shipped = ROOT / "configs" / "okyay2018_move.yaml"
    h = {}
    for label, extra in (("raw", []), ("corrected", ["--encoder-correction", str(tmp_path / "enc" / "encoder.json")])):
        r = runner.invoke(app, ["simulate", str(shipped), "--reference", "move", "--out", str(tmp_path / label), *extra,
                                *short])
        assert r.exit_code == 0, r.output
        h[label] = [x["amplitude_m"] for x in _tracking(tmp_path / label, "simulate.json")["lead_lag"]["harmonics"][:2]]
    assert h["raw"][0] > 10e-9  # the uncorrected error is tens of nm at 750 Hz, as the paper's
    for raw, cor in zip(h["raw"], h["corrected"], strict=True):
        assert cor * 8 <= raw, h  # the paper measured more than 8x


def test_encoder_correction_needs_a_move_and_signals(tmp_path):
    r = runner.invoke(app, ["simulate", str(ROOT / "configs" / "okyay2018.yaml"), "--encoder-correction", "x.json"])
    assert r.exit_code == 2
    assert "reference move" in r.output
    r = runner.invoke(app, ["simulate", str(ROOT / "configs" / "okyay2018.yaml"), "--reference", "move"])
    assert r.exit_code == 2
    assert "reference: {kind: move" in r.output


def test_least_squares_feedforward_beats_the_model_series_on_the_move():
    """The error is linear in the gains: optimize's least squares is the minimum over the move."""
    from nanotune.config import load_config
    from nanotune.kinds import build_controller
    from nanotune.pipeline.motion import model_series, move_tracking, tuned_feedforward
    from nanotune.pipeline.system import build_system

    loaded = load_config(ROOT / "configs" / "okyay2018_move.yaml",
                         ["feedforward.acceleration={value: 0.0, vary: true}", "feedforward.jerk={value: 0.0, vary: true}",
                          "reference.distance_m=1e-4", "reference.a_max=0.1", "reference.j_max=20"])
    system = build_system(loaded.config)
    ctrl = build_controller(loaded.config.controllers["lead_lag"], system.plant, system.Ts)
    g = tuned_feedforward(system, ctrl)
    c = model_series(system)
    assert g[2] == pytest.approx(c[2], rel=0.01)  # the mass term: the model's, to 1 %
    ls = move_tracking(system, ctrl, g)["rms_m"]
    series = move_tracking(system, ctrl, {2: c[2], 3: c[3]})["rms_m"]
    none = move_tracking(system, ctrl, {})["rms_m"]
    assert ls <= series * (1 + 1e-9)
    assert series < none / 100


def test_trajectory_command_writes_the_profile_and_refuses_a_users_file(tmp_path):
    out = tmp_path / "t" / "trajectory.csv"
    args = ["trajectory", "--distance-m", "0.015", "--v-max", "3e-3", "--a-max", "3e-3", "--j-max", "12e-3",
            "--ts", "1e-3", "--dwell-s", "0.5", "--out", str(out)]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    header = out.read_text().splitlines()[0]
    assert header == "time_s,position_m,velocity_m_s,acceleration_m_s2,jerk_m_s3"
    doc = json.loads(out.with_suffix(".json").read_text())
    # F 3 mm/s, A 3 mm/s^2, J 12 mm/s^3 over 15 mm: 0.25 s jerk, 0.75 s constant acceleration, cruise 3.75 s
    assert doc["move_time_s"] == pytest.approx(6.25, rel=1e-12)
    assert doc["phases_s"] == pytest.approx([0.25, 0.75, 0.25, 3.75, 0.25, 0.75, 0.25], rel=1e-9)
    assert doc["constant_velocity_s"] == pytest.approx([1.25, 5.0], rel=1e-12)
    assert data[-1, 1] == 0.015
    assert np.max(np.abs(data[:, 2])) <= 3e-3 * (1 + 1e-9)
    assert out.with_suffix(".png").is_file()
    r = runner.invoke(app, args)  # nanotune's own files: replaced
    assert r.exit_code == 0, r.output
    mine = tmp_path / "mine.csv"
    mine.write_text("keep")
    r = runner.invoke(app, [*args[:-1], str(mine)])
    assert r.exit_code == 2
    assert mine.read_text() == "keep"
    r = runner.invoke(app, ["trajectory", "--distance-m", "1", "--v-max", "0", "--a-max", "1", "--j-max", "1",
                            "--ts", "1e-3"])
    assert r.exit_code == 2
    assert "--v-max" in r.output


@pytest.mark.slow
def test_exported_feedforward_is_the_models_and_its_c_replays_it(tmp_path):
    import shutil

    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    out = tmp_path / "ex"
    r = runner.invoke(app, ["export", str(ROOT / "configs" / "okyay2018_move.yaml"), "--out", str(out), "--check"])
    assert r.exit_code == 0, r.output
    ff = json.loads((out / "lead_lag" / "controller.json").read_text())["feedforward"]
    # okyay2018's plant is K w^2 / (s^2 (s^2 + 2 zeta w s + w^2)) with K = 20 m s^-2 V^-1: the mass term is 1/K
    assert ff["gains"]["acceleration"] == pytest.approx(1 / 20.0, rel=1e-9)
    assert np.asarray(ff["A"]).shape[0] == np.asarray(ff["C"]).shape[1]
    chk = json.loads((out / "export.json").read_text())["controllers"]["lead_lag"]["check"]["feedforward"]
    assert chk["max_rel_err_double"] < 1e-9  # the C feedforward replays nanotune's over the 6.45 s move
    # the model response runs in double in a float build too (in float it drifted by 8.4e-4 of the range):
    # what is left is r_fb and y_ff rounded to float, 6e-8 of the 15 mm
    assert chk["max_rel_err_float"] < 1e-6
    header = (out / "lead_lag" / "lead_lag.h").read_text()
    assert "nanotune_lead_lag_ff_step" in header
    assert "nanotune_lead_lag_step_ff" in header


def test_a_snap_feedforward_needs_a_snap_limited_move(tmp_path):
    r = runner.invoke(app, ["budget", str(ROOT / "configs" / "okyay2018_move.yaml"), "--set", "feedforward.snap=auto"])
    assert r.exit_code == 2
    assert "feedforward.snap" in r.output
    assert "s_max" in r.output


@pytest.mark.slow
def test_simulate_move_documents_keys_a_sweep_accepts(tmp_path):
    from nanotune.runs.commands import SIMULATE_KEYS

    cfg = _move_config(tmp_path, "okyay2018_move.yaml", {"distance_m": 2e-4, "v_max": 3e-3, "a_max": 0.1,
                                                          "j_max": 20.0}, {"acceleration": "auto"})
    r = runner.invoke(app, ["simulate", str(cfg), "--reference", "move", "--out", str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "s" / "simulate.json").read_text())
    assert doc["mode"] == "move"
    for c in doc["controllers"].values():
        assert set(c) <= set(SIMULATE_KEYS)
    assert (tmp_path / "s" / "tracking_move.png").is_file()
    report = (tmp_path / "s" / "report.html").read_text()
    assert "Move of " in report  # the terminal's table, in the report
    assert "Encoder harmonics over the constant velocity" in report


def test_the_rms_target_weighs_the_noise_not_the_move():
    """The cost weighs the noise at rest; a move's row joins the budget's total but not the x_rms target."""
    from nanotune.config import load_config
    from nanotune.kinds import build_controller
    from nanotune.optimize.constraints import target_report
    from nanotune.optimize.measured import cost_function
    from nanotune.pipeline.system import analyse, build_system

    loaded = load_config(ROOT / "configs" / "okyay2018_move.yaml", ["feedforward.acceleration=0",
                                                                  "reference.distance_m=2e-4", "reference.a_max=1",
                                                                  "reference.j_max=1000", "reference.v_max=0.05",
                                                                  "controllers.lead_lag.K_p={value: 5.6165e+6, vary: true}"])
    system = build_system(loaded.config)
    ctrl = build_controller(loaded.config.controllers["lead_lag"], system.plant, system.Ts)
    a = analyse(system, ctrl, "lead_lag")
    rms = a.budget.rms_m
    assert rms["move"] > 0.1 * rms["total"]  # a fast move without feedforward: a real share of the total
    noise = math.sqrt(sum(v * v for k, v in rms.items() if k not in ("total", "move")))
    cs = cost_function(system, loaded.config.controllers["lead_lag"], name="lead_lag").constraints
    t = next(x for x in target_report(system, ctrl, a, loaded.config.targets, cs) if x["name"] == "x_rms_max_m")
    assert t["value"] == pytest.approx(noise, rel=1e-9)


def test_snap_alone_binding_gives_the_bang_bang_closed_form():
    # the rest-to-rest conditions of a fourth-order chain with odd symmetry: T = (384 D / s)^(1/4),
    # switches at T (1/2 -+ sqrt(2)/4) and T/2 (loose v, a, j: only the snap limit binds)
    D, s = 2e-4, 50.0
    p = plan_move(MoveLimits(D, 1.0, 10.0, 100.0, s))
    T = (384 * D / s) ** 0.25
    assert p.shape == "bang-bang"
    assert p.duration_s == pytest.approx(T, rel=1e-12)
    assert p.switch_times_s == pytest.approx((0.0, T * (2 - 2**0.5) / 4, T / 2, T * (2 + 2**0.5) / 4, T), rel=1e-12)
    end = p.evaluate(np.array([T * (1 - 1e-9)]))[:, 0]
    assert end[0] == pytest.approx(D, rel=1e-9)
    for k in range(1, 4):  # at rest: velocity, acceleration and jerk back to 0 (to 1e-6 of their peaks)
        assert abs(end[k]) <= 1e-6 * p.peaks[k - 1]


def test_snap_and_jerk_binding_give_jerk_plateaus_shorter_than_any_chain_of_boxes():
    lim = MoveLimits(0.0106, 0.0265, 0.115, 0.2685, 1.86)  # v and a loose, jerk and snap bind, no cruise
    p = plan_move(lim)
    assert p.shape == "bang-bang"
    assert p.peaks[2] == pytest.approx(lim.j_max, rel=1e-12)
    assert p.peaks[3] == pytest.approx(lim.s_max, rel=1e-12)
    assert p.peaks[0] < lim.v_max
    assert p.peaks[1] < lim.a_max
    from nanotune.motion.profile import _fourth_order

    boxes = sum(_fourth_order(lim.distance_m, lim.limits))
    assert p.duration_s < 0.96 * boxes  # 4.6 % shorter (a discretised linear programme agrees to 3e-5)
    x = p.evaluate(np.array([p.duration_s * (1 - 1e-12), p.duration_s]))
    assert x[0, 1] == lim.distance_m
    assert abs(x[0, 0] - lim.distance_m) < 1e-9 * lim.distance_m
