"""Pechgraber et al.: the published figures from the shipped config."""

import pytest

from nanotune.pipeline.system import analyse_config, build_system


@pytest.fixture(scope="module")
def results(paper_cfg):
    return {a.name: a for a in analyse_config(build_system(paper_cfg))}


def test_lqg_i_table_ii(results):
    a = results["lqg_i"]
    assert a.stable
    # the paper's target f3dB_d = 700 Hz; with lqrd/kalmd semantics Table II gives about 700 Hz
    assert 680.0 <= a.f3db_hz <= 720.0
    # "resonance peak well under 1 dB"; the acceptance bound is 0.5 dB
    assert a.t_peak_db < 0.5
    # below the 5e-3 normalisation of Table I
    assert a.s_1hz < 5e-3


def test_cascade_current_noise(results):
    cc, kf, lq = results["cc"], results["cc_kf"], results["lqg_i"]
    assert cc.stable
    assert kf.stable
    assert 600.0 <= cc.f3db_hz <= 800.0
    # paper: 11.2 nm total for CC, dominated by current-sensor noise; k_I,c of 1e5...4e5 (misprint) gives 11-14 nm
    r = cc.budget.rms_m["current_sensor"]
    assert 9e-9 <= r <= 16e-9
    # "more than a tenfold improvement" with the Kalman filter
    assert r > 10 * kf.budget.rms_m["current_sensor"]
    assert r > 10 * lq.budget.rms_m["current_sensor"]


def test_hybrid_and_discrete_domains_agree(paper_cfg):
    """The hybrid evaluation (continuous position) and the ZOH-discretised one (sampled) agree well below Nyquist."""
    d = paper_cfg.model_copy(update={"analysis": paper_cfg.analysis.model_copy(update={"domain": "discrete"})})
    hyb = {a.name: a for a in analyse_config(build_system(paper_cfg), ["lqg_i"])}["lqg_i"]
    dis = {a.name: a for a in analyse_config(build_system(d), ["lqg_i"])}["lqg_i"]
    # well below Nyquist the two evaluations differ only by aliasing of the plant (small at 700 Hz / 25 kHz)
    assert dis.f3db_hz == pytest.approx(hyb.f3db_hz, rel=0.01)


def test_without_hold_bandwidth_is_low(paper_cfg):
    """Omitting the ZOH response lowers the bandwidth by some 5 %: the hold matters."""
    import numpy as np

    from nanotune.analysis import crossings
    from nanotune.analysis.loop import PlantResponse, close_loop
    from nanotune.kinds import build_controller

    s = build_system(paper_cfg)
    ctrl = build_controller(paper_cfg.controllers["lqg_i"], s.plant, s.Ts)
    pr = s.response
    no_hold = PlantResponse(pr.f_hz, pr.G, pr.F, pr.G[:, 0], pr.F * pr.G)
    G_uy, G_ur = ctrl.freqresp(s.f_hz)
    cl = close_loop(no_hold, G_uy, G_ur)
    f3 = crossings.first_crossing(s.f_hz, 20 * np.log10(np.abs(cl.T)), -3.0, True)
    with_hold = analyse_config(s, ["lqg_i"])[0].f3db_hz
    assert 0.85 * with_hold < f3 < 0.99 * with_hold
