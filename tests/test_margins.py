"""Margins and bandwidths against the seed papers' published values and a brute-force evaluation."""

import numpy as np
import pytest

from nanotune.config import load_config
from nanotune.kinds import build_controller
from nanotune.pipeline.system import analyse_config, build_system

from .conftest import ROOT

EIELSEN = ROOT / "configs" / "eielsen2011.yaml"
ANTONIAK = ROOT / "configs" / "antoniak_xy.yaml"


@pytest.fixture(scope="module")
def eielsen():
    return {a.name: a for a in analyse_config(build_system(load_config(EIELSEN).config))}


def _first(margins, kind):
    return next(m for m in margins if m["type"] == kind)


def test_eielsen_optimal(eielsen):
    a = eielsen["optimal"]
    assert a.stable
    # paper: gain margin 5.78 dB and phase margin 61.6 deg at the first gain crossover, |T| peak 1.3 dB
    assert _first(a.margins, "gain_margin")["margin_db"] == pytest.approx(5.78, abs=0.1)
    assert _first(a.margins, "phase_margin")["margin_deg"] == pytest.approx(61.6, abs=1.0)
    assert a.t_peak_db == pytest.approx(1.3, abs=0.2)
    # "approximately 100 Hz" closed-loop bandwidth read off |S|
    assert 80 < a.bandwidth_s_hz < 130
    # the loop crosses 0 dB again near the 725 Hz resonance (there the phase margin is negative)
    pms = [m for m in a.margins if m["type"] == "phase_margin"]
    assert len(pms) >= 3
    assert any(600 < m["frequency_hz"] < 800 and m["margin_deg"] < 0 for m in pms)


def test_eielsen_nominal(eielsen):
    a = eielsen["nominal"]
    assert a.stable
    # paper: 5.71 dB, 97.7 deg, |T| peak 24 dB, bandwidth about 4 Hz
    assert _first(a.margins, "gain_margin")["margin_db"] == pytest.approx(5.71, abs=0.1)
    assert _first(a.margins, "phase_margin")["margin_deg"] == pytest.approx(97.7, abs=1.0)
    assert a.t_peak_db == pytest.approx(24.0, abs=0.5)
    assert 3.0 < a.bandwidth_s_hz < 5.0
    assert any(600 < m["frequency_hz"] < 900 for m in a.margins if m["type"] == "phase_margin")


def test_python_control_margin_is_misleading_on_eielsens_loop(eielsen):
    """python-control's margin() reports the minimum over crossings: a negative phase margin for a stable loop."""
    control = pytest.importorskip("control")
    wc = 2 * np.pi * 728
    W = control.tf([wc**2], [1, np.sqrt(2) * wc, wc**2])
    L = W * control.tf([1e6, 7.05e9], [1, 0]) * W * control.tf([2.81], [1, 79.4, 2.08e7])
    _, pm, *_ = control.margin(L)
    assert pm < 0
    assert eielsen["optimal"].stable
    ours = sorted(m["margin_deg"] for m in eielsen["optimal"].margins if m["type"] == "phase_margin")
    assert min(ours) == pytest.approx(pm, abs=0.1)  # the same crossing is in our complete list


@pytest.fixture(scope="module")
def antoniak():
    return analyse_config(build_system(load_config(ANTONIAK).config), ["original"])[0]


def test_antoniak_original(antoniak):
    a = antoniak
    assert a.stable
    # paper: 44 Hz bandwidth (first -3 dB rise of |S|), peak sensitivity 5.5 dB
    assert a.bandwidth_s_hz == pytest.approx(44.0, abs=2.0)
    assert 4.8 <= a.s_peak_db <= 6.3
    # secondary modes near 300-450 Hz: the loop crosses 0 dB several times, all listed
    gc = [m for m in a.margins if m["type"] == "phase_margin"]
    assert len(gc) >= 3
    assert any(300 < m["frequency_hz"] < 450 for m in gc)


@pytest.mark.slow
def test_margins_match_brute_force_on_the_xy_loop():
    """On the sampled XY loop (several 0 dB crossings, where MATLAB's and python-control's single-margin
    routines mislead), nanotune's list matches a brute-force evaluation of the same loop on 400,000
    frequencies."""
    control = pytest.importorskip("control")
    cfg = load_config(ANTONIAK, ["analysis.domain=discrete"]).config
    s = build_system(cfg)
    a = analyse_config(s, ["original"])[0]
    d = s.sampled.discrete()
    c = build_controller(cfg.controllers["original"], s.plant, s.Ts)
    # the position measurement only (the config's lqr also has the plant's states measured)
    Ld = -control.ss(c.A, c.By, c.C, c.Dy, s.Ts) * control.ss(d.A, d.B, d.C[1:2], d.D[1:2], s.Ts)
    f = np.logspace(-1, np.log10(0.49999 / s.Ts), 400_000)
    r = control.frequency_response(Ld, 2 * np.pi * f)
    H = (r.frdata if hasattr(r, "frdata") else r.fresp).ravel()  # python-control 0.10.1 has no frdata
    mag = np.abs(H)
    idx = np.nonzero(np.diff(np.sign(mag - 1)))[0]
    t = (1 - mag[idx]) / (mag[idx + 1] - mag[idx])  # linear interpolation between the two grid points
    brute_fc = f[idx] + t * (f[idx + 1] - f[idx])
    Hc = H[idx] + t * (H[idx + 1] - H[idx])
    brute_pm = (np.degrees(np.angle(Hc)) + 180 + 180) % 360 - 180
    ours = [m for m in a.margins if m["type"] == "phase_margin"]
    assert len(ours) == len(brute_fc)
    for m, fb, pb in zip(ours, brute_fc, brute_pm, strict=True):
        assert m["frequency_hz"] == pytest.approx(fb, rel=1e-5)  # brute-force grid spacing 2.7e-5
        assert m["margin_deg"] == pytest.approx(pb, abs=0.05)
    # modulus margin: min |1 + L| over the dense grid
    assert a.modulus_margin == pytest.approx(np.min(np.abs(1 + H)), rel=1e-3)


def test_disk_margin_closed_form():
    """L = k/s (integrator): |(1 - L)/(1 + L)| peaks at 1 (as w -> 0 and inf), so alpha = 2: infinite gain margin."""
    from nanotune.analysis.metrics import disk_margin, margins, modulus_margin

    f = np.logspace(-3, 3, 2000)
    L = 1.0 / (1j * f)
    dm = disk_margin(f, L)
    assert dm["alpha"] == pytest.approx(2.0, rel=1e-6)
    assert modulus_margin(f, L) == pytest.approx(1.0, rel=1e-6)
    # L = 2/(s + 1)^3: |L| = 1 at w = sqrt(2^(2/3) - 1), phase margin 180 - 3 atan(w)
    L = 2.0 / (1j * 2 * np.pi * f + 1) ** 3
    m = margins(f, L)
    pm = next(x for x in m if x["type"] == "phase_margin")
    w = np.sqrt(2 ** (2 / 3) - 1)
    assert pm["frequency_hz"] == pytest.approx(w / (2 * np.pi), rel=1e-4)
    assert pm["margin_deg"] == pytest.approx(180 - 3 * np.degrees(np.arctan(w)), abs=0.01)
    gm = next(x for x in m if x["type"] == "gain_margin")
    # phase -180 at w = sqrt(3), |L| = 2/8: gain margin 20 log10 4
    assert gm["frequency_hz"] == pytest.approx(np.sqrt(3) / (2 * np.pi), rel=1e-4)
    assert gm["margin_db"] == pytest.approx(20 * np.log10(4), abs=1e-3)
