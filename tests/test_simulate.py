"""`nanotune simulate`: the time-domain loop against the budget and against exact variances."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.design.riccati import process_noise_integral
from nanotune.kinds import build_controller
from nanotune.pipeline.system import build_system
from nanotune.simulate.engine import shaped_noise, sim_plant, simulate
from nanotune.simulate.signal_stats import step_figures

from .conftest import PAPER

runner = CliRunner()


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "res"
    # 12 independent realisations of 2 s: the rms uncertainty (1 sigma) is below 1.7 %, so 5 % is 3 sigma
    r = runner.invoke(app, ["simulate", str(PAPER), "--duration", "2", "--realizations", "12", "--seed", "4",
                            "--out", str(out)])
    assert r.exit_code == 0, r.output
    return json.loads((out / "simulate.json").read_text()), out


@pytest.mark.slow
def test_simulated_rms_matches_budget(sim_run):
    d, _ = sim_run
    for name in ("lqg_i", "cc", "cc_kf"):
        c = d["controllers"][name]
        assert not c["saturated"]
        for src in ("total", "current_sensor", "external"):
            sim, deb = c["rms_sim_m"][src], c["rms_deb_m"][src]
            unc = c["rms_sim_rel_uncertainty"][src]
            assert unc < 0.017, (name, src, unc)
            # issue acceptance: within 5 % of the budget's prediction
            assert sim == pytest.approx(deb, rel=0.05), (name, src, sim, deb)


@pytest.mark.slow
def test_step_response_figures(sim_run):
    d, out = sim_run
    lq, cc = d["controllers"]["lqg_i"], d["controllers"]["cc"]
    # paper Fig. 9: LQG+I overshoots far less than the cascade (8 % against 25 %)
    assert lq["overshoot_pct"] < 0.5 * cc["overshoot_pct"]
    # ... at rise times within 20 % of one another (paper: 0.64 ms for all)
    assert lq["rise_time_s"] == pytest.approx(cc["rise_time_s"], rel=0.2)
    for f in ("step_response.png", "position_histogram.png", "cumulative_sim_vs_budget.png", "provenance.json"):
        assert (out / f).is_file()


def test_white_sensor_noise_variance_matches_exact_discrete_variance():
    """Continuous white current-sensor noise behind the 100 kHz filter: the simulated position variance
    against the exact discrete Lyapunov variance of the same sampled loop (doubling iteration)."""
    cfg = load_config(PAPER).config
    s = build_system(cfg)
    sp = sim_plant(s.sampled)
    ctrl = build_controller(cfg.controllers["cc"], s.plant, s.Ts)
    src = s.sources[0]
    n, nc = sp.Phi.shape[0], ctrl.n
    M = np.block([[sp.Phi + sp.Gu @ ctrl.Dy @ sp.Cm, sp.Gu @ ctrl.C], [ctrl.By @ sp.Cm, ctrl.A]])
    b = sp.columns["current_sensor"][0]
    Q = np.zeros((n + nc, n + nc))
    Q[:n, :n] = process_noise_integral(sp.A, np.outer(b, b) * src.psd.white / 2, s.Ts)
    P, A = Q.copy(), M.copy()
    for _ in range(40):  # Smith doubling: P = sum_k M^k Q M'^k
        P, A = P + A @ P @ A.T, A @ A
    ce = np.concatenate([sp.Cx[0], np.zeros(nc)])
    exact = float(ce @ P @ ce)
    run = simulate(sp, ctrl, 60000, cfg.plant.V_s, sources=(src,), aliasing={src.name: True}, seed=11,
                   realizations=16, store_u=False)
    e = run.e[10000:, 0::2]  # the current-sensor column of every realisation
    var = np.mean(e**2)
    # 16 x 1 s: relative standard error of the variance about 2 % (low-frequency content dominates)
    assert var == pytest.approx(exact, rel=0.08)


def test_shaped_noise_has_the_requested_psd():
    rng = np.random.default_rng(0)
    fs = 1000.0
    x = np.concatenate([shaped_noise(lambda f: 2e-3 * np.ones_like(f), 4096, fs, rng) for _ in range(50)])
    # one-sided white PSD N0 over (0, fs/2): variance N0 fs / 2
    assert np.var(x) == pytest.approx(2e-3 * fs / 2, rel=0.03)


def test_step_figures_of_a_first_order_response():
    """x = 1 - exp(-t/tau): rise time tau ln 9, no overshoot, 2 % settling at tau ln 50."""
    tau = 1e-3
    t = np.linspace(0, 0.02, 200001)
    x = np.where(t >= 0.001, 1 - np.exp(-(t - 0.001) / tau), 0.0)
    f = step_figures(t, x, np.zeros_like(t), 0.001, 1.0)
    assert f["rise_time_s"] == pytest.approx(tau * np.log(9), rel=1e-3)
    assert f["overshoot_pct"] == 0.0
    assert f["settling_time_s"] == pytest.approx(tau * np.log(50), rel=1e-3)


def paper_loop(name: str):
    """The paper config, its system, the simulation plant and one controller."""
    cfg = load_config(PAPER).config
    system = build_system(cfg)
    return cfg, system, sim_plant(system.sampled), build_controller(cfg.controllers[name], system.plant, system.Ts)


def test_saturation_is_applied_and_reported():
    cfg, s, sp, ctrl = paper_loop("lqg_i")
    ref = np.zeros(3000)
    ref[100:] = 5e-6  # a 5 um step asks for far more than 16 V at once
    run = simulate(sp, ctrl, 3000, cfg.plant.V_s, ref=ref)
    assert run.saturated[0]
    assert np.max(np.abs(run.u)) == pytest.approx(cfg.plant.V_s)


@pytest.mark.slow
def test_step_window_follows_the_bandwidth(tmp_path):
    """A slow loop (the XY stage, 44 Hz) needs a longer step run than 20 ms: the default is 20 / bandwidth."""
    from nanotune.simulate.noise_runs import step_window

    assert step_window(44.0) == pytest.approx(20 / 44.0)
    assert step_window(5000.0) == pytest.approx(20e-3)  # never below 20 ms
    cfg = Path(__file__).resolve().parents[1] / "configs" / "antoniak_xy.yaml"
    r = CliRunner().invoke(app, ["simulate", str(cfg), "--duration", "0.05", "--realizations", "1",
                                 "--oversample", "1", "--set", "analysis.grid.points=400", "--out", str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    c = json.loads((tmp_path / "s" / "simulate.json").read_text())["controllers"]["original"]
    assert np.isfinite(c["settling_time_s"])
    r = CliRunner().invoke(app, ["simulate", str(cfg), "--duration", "0.05", "--realizations", "1", "--oversample",
                                 "1", "--step-window", "0.01", "--set", "analysis.grid.points=400",
                                 "--out", str(tmp_path / "s2")])
    assert r.exit_code == 0, r.output
    c2 = json.loads((tmp_path / "s2" / "simulate.json").read_text())["controllers"]["original"]
    assert c2["settling_time_s"] is None  # 10 ms is too short for this loop to settle (nan is written as null)


@pytest.mark.parametrize("name", ["lqg_i", "cc", "cc_kf"])
def test_the_linear_path_is_the_per_sample_loop_where_nothing_saturates(name):
    # the fast path (the closed-loop recursion a chunk at a time, up to the first saturated sample)
    # against the exact per-sample loop: the same errors and control values to 1e-9 relative (the
    # issue's bound); cc_kf's closed loop has a nearly defective pair (eigenvector condition 2.3e6)
    cfg, system, plant, ctrl = paper_loop(name)
    alias = {n.name: n.aliasing is not None for n in cfg.noise}
    kw = dict(sources=system.sources, aliasing=alias, seed=3, realizations=2, store_u=True, oversample=4)
    fast = simulate(plant, ctrl, 5000, 16.0, **kw)
    slow = simulate(plant, ctrl, 5000, 16.0, exact=True, **kw)
    assert not slow.saturated.any()
    assert np.max(np.abs(fast.e - slow.e)) <= 1e-9 * np.max(np.abs(slow.e))
    assert np.max(np.abs(fast.u - slow.u)) <= 1e-9 * np.max(np.abs(slow.u))
    # e_fine is stored in float32: equal to its rounding; the linear path keeps the sources' columns only
    # (each realisation's sum column is their sum), the exact loop every column
    assert slow.spread is None
    assert fast.spread is not None
    assert fast.e_fine.shape[1] == 2 * len(system.sources)
    assert slow.e_fine.shape[1] == 2 * (len(system.sources) + 1)
    assert np.max(np.abs(fast.fine_record() - slow.e_fine)) <= 1e-6 * np.max(np.abs(slow.e_fine))


def test_saturation_switches_to_the_exact_loop_at_the_first_saturated_sample():
    _, _, plant, ctrl = paper_loop("lqg_i")
    ref = np.zeros(3000)
    ref[100:] = 2e-4  # a step that drives u into the +-16 V limit
    fast = simulate(plant, ctrl, 3000, 16.0, ref=ref)
    slow = simulate(plant, ctrl, 3000, 16.0, ref=ref, exact=True)
    assert slow.saturated.any()
    assert np.max(np.abs(fast.u)) == pytest.approx(16.0)
    assert np.max(np.abs(fast.e - slow.e)) <= 1e-9 * np.max(np.abs(slow.e))


@pytest.mark.parametrize("V_s", [16.0, "saturating"])
def test_white_input_noise_between_samples_is_the_per_sample_loops(V_s):
    # a continuous white input-voltage source is drawn per sub-interval (the intra-sample noise of the
    # record between samples) beside the paper's sources: the linear path, and the hand-over to the exact
    # loop, against the exact loop throughout (float32 storage: its rounding)
    from nanotune.noise.psd import PsdModel
    from nanotune.noise.sources import NoiseSource

    cfg, system, plant, ctrl = paper_loop("lqg_i")
    sources = (*system.sources, NoiseSource("dac", "input_voltage", PsdModel(white=1e-9)))
    kw = dict(sources=sources, aliasing={}, seed=7, realizations=2, store_u=True, oversample=4)
    if V_s == "saturating":  # reached after a linear stretch
        free = simulate(plant, ctrl, 5000, np.inf, **{**kw, "sources": sources[2:]})
        V_s = 0.9 * np.max(np.abs(free.u))
        kw["sources"] = sources[2:]
    fast = simulate(plant, ctrl, 5000, V_s, **kw)
    slow = simulate(plant, ctrl, 5000, V_s, exact=True, **kw)
    assert fast.saturated.any() == slow.saturated.any() == (kw["sources"] != sources)
    assert np.max(np.abs(fast.e - slow.e)) <= 1e-9 * np.max(np.abs(slow.e))
    assert np.max(np.abs(fast.fine_record() - slow.e_fine)) <= 1e-6 * np.max(np.abs(slow.e_fine))


def test_a_noise_run_that_saturates_keeps_every_column_between_samples():
    # a limit the noise reaches after some samples: the linear path hands over to the exact loop, which
    # forms the sum columns of the record between samples so far and keeps all of them; the same record
    # as the exact loop's throughout (float32 storage: its rounding)
    cfg, system, plant, ctrl = paper_loop("lqg_i")
    alias = {n.name: n.aliasing is not None for n in cfg.noise}
    # the first source alone: the second's first samples are its largest (a shaped record's start)
    kw = dict(sources=system.sources[:1], aliasing=alias, seed=5, realizations=2, store_u=False, oversample=4)
    free = simulate(plant, ctrl, 6000, np.inf, **{**kw, "store_u": True})
    V_s = 0.9 * np.max(np.abs(free.u))
    first = int(np.argmax((np.abs(free.u) > V_s).any(axis=1)))
    assert first > 100  # a linear stretch before it
    fast = simulate(plant, ctrl, 6000, V_s, **kw)
    slow = simulate(plant, ctrl, 6000, V_s, exact=True, **kw)
    assert slow.saturated.any()
    assert fast.saturated.any()
    assert fast.spread is None
    assert fast.e_fine.shape == slow.e_fine.shape
    assert np.max(np.abs(fast.e - slow.e)) <= 1e-9 * np.max(np.abs(slow.e))
    assert np.max(np.abs(fast.e_fine - slow.e_fine)) <= 1e-6 * np.max(np.abs(slow.e_fine))


def test_ctrl_c_keeps_the_controllers_simulated_before_it(tmp_path, monkeypatch):
    # the controllers run side by side on two threads (the largest loop, cc_kf, first); a Ctrl-C (here
    # raised in cc_kf's runs once lqg_i's and cc's runs have returned) stops cc_kf; lqg_i and cc, whose
    # runs were finished, are kept with their statistics, marked as interrupted
    import threading

    import nanotune.runs.simulate as simulate_run
    from nanotune.runs.options import SimulateOptions

    loaded = load_config(PAPER)
    finished = set()
    others_done = threading.Event()
    real = simulate_run.controller_runs

    def runs(system, sp, ctrl, a, name, *args):
        if name == "cc_kf":
            if not others_done.wait(timeout=120):
                raise RuntimeError("lqg_i and cc never finished beside cc_kf")
            raise KeyboardInterrupt
        out = real(system, sp, ctrl, a, name, *args)
        finished.add(name)
        if {"lqg_i", "cc"} <= finished:
            others_done.set()
        return out

    monkeypatch.setattr(simulate_run, "controller_runs", runs)
    opts = SimulateOptions(duration=0.05, realizations=1, oversample=1)
    out = simulate_run.simulate_into(loaded, opts, tmp_path)
    assert out.status == "interrupted"
    doc = json.loads((tmp_path / "simulate.json").read_text())
    assert doc["interrupted"] is True
    assert sorted(doc["controllers"]) == ["cc", "lqg_i"]


@pytest.mark.slow  # two subprocesses
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_the_console_scripts_allocator_keeps_freed_memory_for_the_next_arrays():
    # a simulation's per-chunk arrays (a few MB each) and a record's (52 MB) allocated, touched and freed
    # again and again: with keep_freed_memory the pages of the first round serve the later ones (few page
    # faults), without it glibc gave the heap's free top back, and mapped the large block afresh, so that
    # each round faulted its pages in again
    code = """
import resource, sys
import numpy as np
from nanotune.parallel.threads import keep_freed_memory
if sys.argv[1] == "keep":
    keep_freed_memory()
def round_():
    a = np.ones(400_000); b = np.ones(500_000); c = np.ones(450_000)
    del b; d = np.ones(520_000); del a, c, d
    big = np.ones(6_500_000); del big
for _ in range(3):
    round_()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    round_()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    faults = {m: int(subprocess.run([sys.executable, "-c", code, m], capture_output=True, text=True, check=True,
                                    env=env).stdout) for m in ("keep", "default")}
    pages = 20 * (400_000 + 500_000 + 450_000 + 520_000 + 6_500_000) * 8 // 4096  # the pages the 20 rounds touch
    assert faults["keep"] < 0.02 * pages, faults


MEASURED_MODEL = Path(__file__).resolve().parents[1] / "configs" / "measured_stage_model.yaml"


@pytest.mark.slow  # an end-to-end run: 2 controllers x 8 x 5 s
def test_the_plants_input_delay_is_simulated_and_the_runs_agree_with_the_budget(tmp_path):
    # the shipped modal model has an input delay of 1.0007 samples: the simulated loop must hold it (the
    # control value through the delay states, the position between samples switching at the fraction)
    # or its rms differ from the budget's, which has it (-3.6 % for notch_integral's sensor noise when
    # the delay was left out); against the frequency-domain budgets, sampled and continuous, every
    # source within 1 % plus 3 sigma of the simulation
    from nanotune.runs.options import SimulateOptions
    from nanotune.runs.simulate import simulate_into

    opts = SimulateOptions(duration=5.0, realizations=8, oversample=2)  # low-frequency lines: 5 s records
    out = simulate_into(load_config(MEASURED_MODEL), opts, tmp_path)
    runs = out.result.runs
    assert sorted(runs) == ["lqg_i", "notch_integral"]
    for r in runs.values():
        assert not r.saturated_noise
        assert r.disagreements(tolerance=0.01) == []
        assert set(r.rms_sim_continuous_m) == set(r.rms_sim_m)


def test_a_delayed_plants_linear_path_is_the_per_sample_loop():
    cfg = load_config(MEASURED_MODEL).config
    system = build_system(cfg)
    plant = sim_plant(system.sampled)
    assert plant.delay is not None
    assert plant.delay[0] == 2
    ctrl = build_controller(cfg.controllers["notch_integral"], system.plant, system.Ts)
    kw = dict(sources=system.sources, aliasing={}, seed=2, realizations=2, store_u=True, oversample=4)
    fast = simulate(plant, ctrl, 4000, 10.0, **kw)
    slow = simulate(plant, ctrl, 4000, 10.0, exact=True, **kw)
    assert np.max(np.abs(fast.e - slow.e)) <= 1e-9 * np.max(np.abs(slow.e))
    assert np.max(np.abs(fast.fine_record() - slow.e_fine)) <= 1e-6 * np.max(np.abs(slow.e_fine))
    # the record between samples at each sample's own instant is the sampled error
    assert np.max(np.abs(slow.e_fine[::4] - slow.e)) <= 1e-6 * np.max(np.abs(slow.e))


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("delay_samples", [0.5, 1.25])
def test_the_delayed_position_between_samples_is_the_plant_stepped_at_the_fine_rate(delay_samples, exact):
    # an independent reference: the continuous plant stepped every Ts/4 under the recorded control values,
    # each applied the delay (a whole number of quarter periods here) after its sample; the simulation's
    # samples agree to rounding, its record between samples to float32's (both the l = 1 path, where the
    # held value itself acts late in the period, and l = 2, where only delay states act), on the linear path
    # and on the exact per-sample loop alike
    import dataclasses

    from nanotune.plant.statespace import zoh_matrices

    cfg = load_config(MEASURED_MODEL).config
    system = build_system(cfg)
    ctrl = build_controller(cfg.controllers["notch_integral"], system.plant, system.Ts)
    sp = dataclasses.replace(system.sampled, delay_s=delay_samples * system.Ts)
    K, steps = 4, 400
    ref = np.zeros(steps)
    ref[20:] = 1e-9
    run = simulate(sim_plant(sp), ctrl, steps, np.inf, ref=ref, oversample=K, exact=exact)
    aug = sp.augmented()
    Ph, Gh = zoh_matrices(aug.A, aug.B, system.Ts / K)
    d = int(round(delay_samples * K))
    x, pos = np.zeros(aug.A.shape[0]), []
    for i in range(steps * K):
        pos.append(aug.C[0] @ x)
        k = (i - d) // K  # the sample whose control value acts in this quarter period
        x = Ph @ x + Gh[:, 0] * (run.u[k, 0] if k >= 0 else 0.0)
    pos = np.array(pos)
    assert np.max(np.abs(run.e[:, 0] - pos[::K])) <= 1e-12 * np.max(np.abs(pos))
    assert np.max(np.abs(run.e_fine[:, 0] - pos)) <= 1e-6 * np.max(np.abs(pos))
