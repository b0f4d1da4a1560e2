"""The loop and budget machinery against closed-form and Lyapunov references."""

import numpy as np
import pytest

from nanotune.analysis.loop import ClosedLoop, SampledPlant, close_loop, closed_loop_poles
from nanotune.config.loader import load_config
from nanotune.deb.integrate import error_budget
from nanotune.kinds import build_controller
from nanotune.noise.psd import PsdModel, aliasing_factor, quantisation_psd, welch
from nanotune.noise.sources import NoiseSource
from nanotune.pipeline.system import build_plant

from .conftest import PAPER


def test_first_order_lowpass_white_noise_rms():
    """White N0 through 1/(1 + s/wc): rms^2 = N0 pi fc / 2 over 0..inf."""
    fc, N0 = 250.0, 3e-18
    f = np.logspace(np.log10(fc) - 5, np.log10(fc) + 6, 40001)
    H = 1 / (1 + 1j * f / fc)
    cl = ClosedLoop(f, H, H, H, {"position_sensor": H})
    b = error_budget(cl, (NoiseSource("n", "position_sensor", PsdModel(white=N0)),), f[0], f[-1])
    exact = np.sqrt(N0 * np.pi * fc / 2)
    # truncation: the tail above f_max is N0 fc^2/f_max, i.e. 1e-6 relative; the trapezoid error on the log grid is smaller
    assert b.rms_m["n"] == pytest.approx(exact, rel=1e-5)
    assert b.rms_m["total"] == pytest.approx(exact, rel=1e-5)


def test_aliasing_factor_eq23():
    assert aliasing_factor(100e3, 20e-6) == pytest.approx(2 * np.pi)


def test_quantisation_psd_okyay():
    """0.305 mV LSB at 20 kHz Nyquist gives 7.8e-13 V^2/Hz (Okyay et al.)."""
    assert quantisation_psd(0.305e-3, 20e3) == pytest.approx(7.8e-13, rel=0.01)


def _discrete_loop(name, domain="discrete"):
    cfg = load_config(PAPER, ["filters.position=null", "filters.current=null", f"analysis.domain={domain}"]).config
    plant = build_plant(cfg.plant)
    sp = SampledPlant(plant, cfg.sampling.Ts, (None, None), domain)
    ctrl = build_controller(cfg.controllers[name], plant, cfg.sampling.Ts)
    return cfg, sp, ctrl


@pytest.mark.parametrize("name", ["lqg_i", "cc", "cc_kf"])
def test_integrated_psd_matches_lyapunov_variance(name):
    """Discrete white noise on the position measurement: int |S_n|^2 PSD df equals the Lyapunov variance.

    The sampled loop (ZOH plant, discrete controller) driven by white sensor noise of variance s2 per
    sample: the sampled-position variance is C P C' with P from the discrete Lyapunov equation.
    The one-sided PSD of that noise is 2 s2 Ts on [0, f_N].
    """
    cfg, sp, ctrl = _discrete_loop(name)
    Ts = cfg.sampling.Ts
    d = sp.discrete()
    Cm = d.C[1:]
    Acl = np.block([[d.A + d.B @ ctrl.Dy @ Cm, d.B @ ctrl.C], [ctrl.By @ Cm, ctrl.A]])
    Bn = np.vstack([d.B @ ctrl.Dy[:, :1], ctrl.By[:, :1]])
    Cx = np.hstack([d.C[:1], np.zeros((1, ctrl.n))])
    s2 = 1e-18
    # P = sum_k Acl^k Q Acl'^k by doubling (Smith), a sum of positive terms: scipy's bilinear route warns
    # that it perturbs the problem, its direct one is ill-conditioned (rcond 1e-37) in these physical units
    P, Ak = s2 * Bn @ Bn.T, Acl.copy()
    for _ in range(60):  # the slowest pole at |z| = 0.9986: 2^60 terms are far more than enough
        P, Ak = P + Ak @ P @ Ak.T, Ak @ Ak
    assert np.max(np.abs(Ak)) < 1e-12 * np.max(np.abs(Acl))
    var = float((Cx @ P @ Cx.T)[0, 0])
    fN = 0.5 / Ts
    # fine linear grid up to Nyquist, refined near the closed-loop resonances by density
    f = np.unique(np.concatenate([np.linspace(1e-3, fN, 200001), np.logspace(-3, np.log10(fN), 20001)]))
    G_uy, G_ur = ctrl.freqresp(f)
    cl = close_loop(sp.response(f), G_uy, G_ur)
    b = error_budget(cl, (NoiseSource("n", "position_sensor", PsdModel(white=2 * s2 * Ts)),), f[0], f[-1])
    # quadrature on 2e5 points; the residual below 1e-3 Hz is negligible (|S_n| -> 0 with the integrator)
    assert b.rms_m["n"] ** 2 == pytest.approx(var, rel=2e-3)


def test_s_plus_t_is_one_for_one_degree_of_freedom_loop():
    """The cascade reacts to x_d - x only, so with no position filter S + T = 1 at every frequency."""
    cfg, sp, ctrl = _discrete_loop("cc", "hybrid")
    f = np.logspace(-1, np.log10(25e3), 500)
    G_uy, G_ur = ctrl.freqresp(f)
    cl = close_loop(sp.response(f), G_uy, G_ur)
    np.testing.assert_allclose(cl.S + cl.T, 1.0, atol=1e-9)


def test_closed_loop_poles_match_python_control():
    """Sampled closed-loop poles against python-control's own interconnection."""
    import control

    cfg, sp, ctrl = _discrete_loop("lqg_i")
    d = sp.discrete()
    Ts = cfg.sampling.Ts
    P = control.ss(d.A, d.B, d.C[1:], np.zeros((2, 1)), Ts)
    K = control.ss(ctrl.A, ctrl.By, ctrl.C, ctrl.Dy, Ts)
    # u = K y (positive feedback in the paper's sign)
    cl = control.feedback(P, K, sign=+1)
    ours = np.sort_complex(closed_loop_poles(sp, ctrl))
    theirs = np.sort_complex(control.poles(cl))
    assert np.max(np.abs(ours)) == pytest.approx(np.max(np.abs(theirs)), rel=1e-6)
    assert np.max(np.abs(ours)) < 1


@pytest.mark.parametrize(("size", "nperseg", "detrend", "axis"),
                         [(10000, 1024, "constant", -1), (10001, 999, "linear", -1), (5000, 5000, "constant", 0),
                          (4097, 256, "linear", 0), (777, None, "constant", -1)])
def test_welch_is_scipys_welch(size, nperseg, detrend, axis):
    # nanotune's Welch (per segment, no padded copy) against scipy.signal.welch with the same settings:
    # the same estimate to rounding; a float32 record (the simulated error between samples) to its precision
    import scipy.signal

    rng = np.random.default_rng(1)
    x = rng.standard_normal((3, size)) + np.linspace(0, 5, size)  # a trend, so that the detrending matters
    if axis == 0:
        x = np.ascontiguousarray(x.T)
    f, P = welch(x, 1000.0, nperseg, detrend, axis=axis)
    n = min(nperseg or max(16, size // 8), size)
    fr, Pr = scipy.signal.welch(x, fs=1000.0, window="hann", nperseg=n, noverlap=n // 2, detrend=detrend,
                                scaling="density", axis=axis)
    Pr = Pr[1:] if axis == 0 else Pr[..., 1:]
    np.testing.assert_allclose(f, fr[1:], rtol=1e-14)
    assert np.max(np.abs(P - Pr)) <= 1e-13 * np.max(Pr)
    _, P32 = welch(x.astype(np.float32), 1000.0, nperseg, detrend, axis=axis)
    assert np.max(np.abs(P32 - Pr)) <= 1e-6 * np.max(Pr)  # float32 input: rounding 6e-8 per sample
    # inside a band only: scipy's lines in [f1, f2] (both edges on a line, one at Nyquist), the same values
    for band in [(3.0, 200.0), (125.0, 500.0), (600.0, 700.0)]:
        fb, Pb = welch(x, 1000.0, nperseg, detrend, axis=axis, band_hz=band)
        m = (fr[1:] >= band[0]) & (fr[1:] <= band[1])
        np.testing.assert_allclose(fb, fr[1:][m], rtol=1e-14)
        ref = Pr[m] if axis == 0 else Pr[..., m]
        assert Pb.shape == ref.shape
        assert np.max(np.abs(Pb - ref), initial=0.0) <= 1e-13 * np.max(Pr)


@pytest.mark.parametrize("detrend", ["constant", "linear"])
def test_welch_of_mixed_columns_is_scipys_welch_of_the_mixed_record(detrend):
    # mix: the PSD of x @ mix from the transforms of x (the record between samples kept without its sum
    # columns); against scipy's Welch of x @ mix formed: the same to rounding (double), to float32's
    # precision for a float32 record; with several segments, so that the mixing is per segment
    import scipy.signal

    rng = np.random.default_rng(4)
    x = rng.standard_normal((6000, 4)) + np.linspace(0, 3, 6000)[:, None] * np.arange(1, 5)
    mix = np.array([[1.0, 0, 0, 1, 0, 0], [0, 1, 0, 1, 0, 0], [0, 0, 1, 0, 0, 1], [0, 0, 0, 0, 1, 1]])
    mix[2, 0] = -0.5  # not only sums
    _, Pr = scipy.signal.welch(x @ mix, fs=1000.0, window="hann", nperseg=1024, noverlap=512, detrend=detrend,
                               scaling="density", axis=0)
    f, P = welch(x, 1000.0, 1024, detrend, axis=0, mix=mix)
    assert P.shape == (512, 6)
    assert np.max(np.abs(P - Pr[1:])) <= 1e-13 * np.max(Pr)
    _, P32 = welch(x.astype(np.float32), 1000.0, 1024, detrend, axis=0, mix=mix)
    assert np.max(np.abs(P32 - Pr[1:])) <= 1e-6 * np.max(Pr)
    fb, Pb = welch(x, 1000.0, 1024, detrend, axis=0, band_hz=(100.0, 200.0), mix=mix)
    m = (f >= 100.0) & (f <= 200.0)
    assert np.max(np.abs(Pb - Pr[1:][m])) <= 1e-13 * np.max(Pr)
    with pytest.raises(ValueError, match="mix"):
        welch(x, 1000.0, 1024, axis=0, mix=mix[:3])
