"""Your own stage, measured: excite, frf and the measured plant (kind: frd), against closed forms and models.

The references are independent of the code under test: closed forms of the excitation (Schroeder's
phases, a sine's crest factor, Parseval), scipy's own ``csd``/``welch``/``coherence`` for the H1 path,
the exact sampled response of a simulated stage for the periodic path, and a model's analysis
(closed-loop eigenvalues, its margins) for the measured plant built from that model's exact FRF.
"""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import scipy.signal
import yaml
from typer.testing import CliRunner

from nanotune.analysis.measured import coarse_peaks
from nanotune.cli import app
from nanotune.config.loader import load_data
from nanotune.io.frf import read_frf, write_frf
from nanotune.measure.estimate import periodic_frf, welch_frf
from nanotune.measure.excitation import multisine, schroeder_phases
from nanotune.pipeline.system import analyse_config, build_system

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
FS = 20_000.0
TS = 1.0 / FS


# ---------------------------------------------------------------- excite

def test_schroeder_phases_of_flat_consecutive_lines_are_schroeders_formula():
    K = 37
    k = np.arange(1, K + 1)
    got = schroeder_phases(k, np.ones(K))
    want = -np.pi * k * (k - 1) / K  # Schroeder 1970, flat spectrum
    assert np.allclose(np.angle(np.exp(1j * (got - want))), 0.0, atol=1e-12)


def test_a_single_line_is_a_sine_crest_sqrt2_on_its_bin():
    ex = multisine(50.0, 50.0, 1000.0, 0.1, periods=3, amplitude=2.0)
    assert ex.lines_hz.tolist() == [50.0]
    assert ex.crest_factor == pytest.approx(np.sqrt(2.0), rel=1e-9)
    assert ex.peak == pytest.approx(2.0, rel=1e-12)


def test_multisine_lines_lie_on_bins_and_its_power_is_parsevals():
    ex = multisine(10.0, 2000.0, 8000.0, 0.5, periods=2, amplitude=1.0, spacing="log", per_decade=20)
    n = int(0.5 * 8000)
    U = np.fft.rfft(ex.u[:n]) / n
    on = np.rint(ex.lines_hz * 0.5).astype(int)
    off = np.setdiff1d(np.arange(U.size), on)
    assert np.max(np.abs(U[off])) < 1e-12 * np.max(np.abs(U[on]))  # no leakage: every line on a bin
    assert np.allclose(2 * np.abs(U[on]), ex.amplitudes, rtol=1e-9)
    assert np.mean(ex.u[:n] ** 2) == pytest.approx(np.sum(ex.amplitudes ** 2) / 2, rel=1e-9)  # Parseval
    # Schroeder's formula suits consecutive lines; on sparse log lines the clipping iterations do better
    mini = multisine(10.0, 2000.0, 8000.0, 0.5, amplitude=1.0, spacing="log", per_decade=20, phases="minimized")
    assert mini.crest_factor < 0.75 * ex.crest_factor
    flat = multisine(10.0, 2000.0, 8000.0, 0.5, amplitude=1.0)
    assert flat.crest_factor < 2.0  # Schroeder 1970: about 1.4 to 1.7 for a flat band of consecutive lines


def test_excite_cli_writes_the_signal_and_its_description(tmp_path):
    out = tmp_path / "x.csv"
    r = runner.invoke(app, ["excite", "multisine", "--f-min-hz", "5", "--f-max-hz", "500", "--fs-hz", "2000",
                            "--period-s", "0.5", "--periods", "3", "--amplitude", "0.5", "--out", str(out)])
    assert r.exit_code == 0, r.output
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data.dtype.names == ("time_s", "u")
    assert data.size == 3000
    doc = json.loads((tmp_path / "excite.json").read_text())
    assert doc["crest_factor"] == pytest.approx(np.max(np.abs(data["u"])) / np.sqrt(np.mean(data["u"] ** 2)),
                                                rel=1e-6)
    assert np.max(np.abs(data["u"])) == pytest.approx(0.5, rel=1e-6)


# ---------------------------------------------------------------- frf

def _stage() -> tuple[np.ndarray, np.ndarray]:
    """A two-mode stage with an amplifier pole, ZOH at 20 kHz and one sample of delay: (b, a) in z (m/V)."""
    w1, w2, wa = 2 * np.pi * 640.0, 2 * np.pi * 2300.0, 2 * np.pi * 5000.0
    d1, d2 = [1.0, 2 * 0.02 * w1, w1**2], [1.0, 2 * 0.03 * w2, w2**2]
    modes = np.polyadd(np.polymul([1e-6 * w1**2], d2), np.polymul([-0.1e-6 * w2**2], d1))
    num, den = np.polymul(modes, [wa]), np.polymul(np.polymul(d1, d2), [1.0, wa])
    b, a, _ = scipy.signal.cont2discrete((num, den), TS, method="zoh")
    return np.concatenate([[0.0], np.ravel(b)]), np.asarray(a)  # times z^-1: the computation delay


def _response(b, a, f_hz):
    z = np.exp(2j * np.pi * f_hz * TS)
    return np.polyval(b, z) / np.polyval(a, z) * z ** (len(a) - len(b))


def test_periodic_frf_of_a_simulated_stage_is_within_half_a_percent():
    b, a = _stage()
    ex = multisine(2.0, 8000.0, FS, 0.5, periods=8, amplitude=0.5, spacing="log", per_decade=60)
    rng = np.random.default_rng(7)
    y = scipy.signal.lfilter(b, a, ex.u) + rng.standard_normal(ex.u.size) * 1e-9  # sensor noise, 1 nm rms
    est = periodic_frf(ex.u, y, FS, int(0.5 * FS), skip=1)
    assert np.allclose(est.f_hz, ex.lines_hz)  # the FRF is at the excited lines
    true = _response(b, a, est.f_hz)
    rel = np.abs(est.H / true - 1)
    assert np.median(rel) < 5e-3  # the acceptance figure
    # the per-line standard deviation is the spread of the error: E|H - H0|^2 = std^2
    ratio = np.mean(np.abs(est.H - true) ** 2 / est.std ** 2)
    assert 0.6 < ratio < 1.6  # a chi-square mean over ~230 lines


def test_h1_is_scipys_csd_over_welch_and_h2_and_coherence_too():
    rng = np.random.default_rng(3)
    u = rng.standard_normal(40_000)
    b, a = _stage()
    y = scipy.signal.lfilter(b, a, u) + 1e-8 * rng.standard_normal(u.size)
    kw = {"fs": FS, "window": "hann", "nperseg": 4096, "noverlap": 2048}
    f, Puu = scipy.signal.welch(u, **kw)
    _, Pyy = scipy.signal.welch(y, **kw)
    _, Puy = scipy.signal.csd(u, y, **kw)
    _, coh = scipy.signal.coherence(u, y, **kw)
    h1 = welch_frf(u, y, FS, 4096, "hann", "h1")
    h2 = welch_frf(u, y, FS, 4096, "hann", "h2")
    assert np.allclose(h1.f_hz, f[1:])
    assert np.allclose(h1.H, (Puy / Puu)[1:], rtol=1e-12)
    assert np.allclose(h2.H, (Pyy / np.conj(Puy))[1:], rtol=1e-12)
    assert np.allclose(h1.coherence, coh[1:], rtol=1e-10)


def test_frf_cli_csv_and_mat_give_the_same_frf(tmp_path):
    b, a = _stage()
    ex = multisine(5.0, 5000.0, FS, 0.2, periods=4, amplitude=0.5, spacing="log", per_decade=40)
    x = scipy.signal.lfilter(b, a, ex.u)
    cur = scipy.signal.lfilter([0.0, 0.5], [1.0, -0.5], ex.u)  # a second output sharing the input
    np.savetxt(tmp_path / "sig.csv", np.column_stack([ex.t_s, ex.u, x, cur]), delimiter=",",
               header="time_s,u,x,i", comments="", fmt="%.17g")
    scipy.io.savemat(tmp_path / "sig.mat", {"u": ex.u, "rec": np.column_stack([x, cur]), "time_s": ex.t_s})
    for src, outs in (("sig.csv", ["x", "i"]), ("sig.mat", ["rec:0", "rec:1"])):
        r = runner.invoke(app, ["frf", str(tmp_path / src), "--input", "u", *sum((["--output", o] for o in outs), []),
                                "--period-s", "0.2", "--out", str(tmp_path / src.replace(".", "_"))])
        assert r.exit_code == 0, r.output
    csv_x = read_frf(tmp_path / "sig_csv" / "frf_x.csv")
    mat_x = read_frf(next((tmp_path / "sig_mat").glob("frf_rec*0*.csv")))
    assert np.allclose(csv_x.f_hz, mat_x.f_hz)
    assert np.allclose(csv_x.H, mat_x.H, rtol=1e-9)
    assert np.allclose(csv_x.H, _response(b, a, csv_x.f_hz), rtol=1e-6)  # noise-free: exact to the CSV's digits
    doc = json.loads((tmp_path / "sig_csv" / "frf.json").read_text())
    assert set(doc["outputs"]) == {"x", "i"}
    assert (tmp_path / "sig_csv" / "frf.png").is_file()


# ---------------------------------------------------------------- the measured plant

OKYAY = ROOT / "configs" / "okyay2018.yaml"


def _model_raw(**controller):
    raw = yaml.safe_load(OKYAY.read_text())
    raw["noise"] = [n for n in raw["noise"] if n["name"] in ("encoder", "dac")]  # no recorded reference
    raw["analysis"]["grid"] = {"f_min_hz": 1.0, "points": 600}
    for k, v in controller.items():
        raw["controllers"]["lead_lag"][k] = v
    return raw


def _load(raw, base):
    return load_data(copy.deepcopy(raw), "t.yaml", None, Path(base)).config


def _exact_frd(raw, tmp_path, measured="sampled", f=None, name="frf.csv"):
    """The model's exact FRF as a file, and the raw config of a frd plant reading it."""
    system = build_system(_load(raw, ROOT / "configs"))
    f = np.logspace(0, np.log10(0.5 / 5e-5), 700) if f is None else f
    pr = system.sampled.response(f)
    write_frf(tmp_path / name, f, pr.Pm[:, 0] if measured == "sampled" else pr.G[:, 0], polar=False)
    r = copy.deepcopy(raw)
    r["plant"] = {"kind": "frd", "file": name, "measured": measured, "V_s": 10.0}
    return system, r


@pytest.mark.parametrize("measured", ["sampled", "continuous"])
def test_a_frd_of_a_models_exact_frf_has_that_models_margins(tmp_path, measured):
    system, raw = _exact_frd(_model_raw(), tmp_path, measured)
    want = analyse_config(system)[0]
    got = analyse_config(build_system(_load(raw, tmp_path)))[0]
    assert got.stable
    assert got.stability["verdict"] == "stable"
    mw, mg = want.margin_figures, got.margin_figures
    assert mg["phase_margin_deg"] == pytest.approx(mw["phase_margin_deg"], abs=1.0)  # acceptance: 1 deg
    assert mg["gain_margin_db"] == pytest.approx(mw["gain_margin_db"], abs=0.3)  # 0.3 dB
    assert mg["modulus_margin"] == pytest.approx(mw["modulus_margin"], rel=0.02)  # 2 %
    assert got.f3db_hz == pytest.approx(want.f3db_hz, rel=0.01)
    assert got.budget.rms_m["total"] == pytest.approx(want.budget.rms_m["total"], rel=0.01)


@pytest.mark.parametrize("gain", [0.05, 0.5, 1.0, 2.0, 2.3, 4.0, 30.0])
def test_nyquist_verdict_on_the_measurement_is_the_models_eigenvalue_verdict(tmp_path, gain):
    raw = _model_raw(K_p=5.6165e6 * gain)
    system, fraw = _exact_frd(raw, tmp_path)
    model = analyse_config(system)[0]  # stable from the closed-loop eigenvalues
    got = analyse_config(build_system(_load(fraw, tmp_path)))[0]
    assert got.stability["verdict"] == ("stable" if model.stable else "unstable")
    assert np.isnan(got.spectral_radius)


def test_an_open_loop_unstable_plant_needs_its_unstable_pole_declared(tmp_path):
    # G = 1/((s - 30)(s + 400)) m/V, stabilised by a PD: the Nyquist count needs P = 1
    raw = {"plant": {"kind": "transfer_function", "num": [1.0], "den": [1.0, 370.0, -12000.0]},
           "sampling": {"Ts": 1e-4},
           "controllers": {"pd": {"kind": "pid", "k_p": 6e4, "k_d": 100.0, "T_f": 2e-4}},
           "analysis": {"grid": {"f_min_hz": 0.1, "points": 400}, "f1_hz": 0.1}}
    system = build_system(_load(raw, tmp_path))
    assert analyse_config(system)[0].stable
    f = np.logspace(-1, np.log10(5000.0), 800)
    write_frf(tmp_path / "u.csv", f, system.sampled.response(f).Pm[:, 0], polar=False)
    # one declared: stable; two: the count is one closed-loop pole outside; none: a count of -1, which no loop
    # has -- the declaration is wrong, and the verdict unknown, never unstable
    for declared, verdict in ((1, "stable"), (2, "unstable"), (0, "unknown")):
        r = copy.deepcopy(raw)
        r["plant"] = {"kind": "frd", "file": "u.csv", "open_loop_unstable": declared}
        a = analyse_config(build_system(_load(r, tmp_path)))[0]
        assert a.stability["verdict"] == verdict, a.stability
        if declared == 0:
            assert "impossible" in a.stability["reason"]


def test_a_measurement_that_ends_above_0_db_gives_unknown_not_stable(tmp_path):
    # the lead-lag crosses over at 450 Hz: a measurement up to 300 Hz cannot show the crossing
    _, raw = _exact_frd(_model_raw(), tmp_path, f=np.logspace(0, np.log10(300.0), 200))
    raw["analysis"]["f2_hz"] = 300.0
    a = analyse_config(build_system(_load(raw, tmp_path)))[0]
    assert a.stability["verdict"] == "unknown"
    assert not a.stable
    assert "last measured point" in a.stability["reason"]
    assert "unknown, not absent" in a.notes["phase_margin_deg"]


def test_several_files_give_the_worst_case_and_each_file(tmp_path):
    system, raw = _exact_frd(_model_raw(), tmp_path)
    f = np.logspace(0, np.log10(0.5 / 5e-5), 700)
    H = system.sampled.response(f).Pm[:, 0]
    write_frf(tmp_path / "heavy.csv", f, H * 1.3 * np.exp(-2j * np.pi * f * 2e-5), polar=False)
    raw["plant"] = {"kind": "frd", "files": ["frf.csv", "heavy.csv"], "V_s": 10.0}
    a = analyse_config(build_system(_load(raw, tmp_path)))[0]
    per = a.measurements
    assert set(per) == {"frf.csv", "heavy.csv"}
    assert a.modulus_margin == min(m.modulus_margin for m in per.values())
    assert a.s_peak_db == max(m.s_peak_db for m in per.values())
    assert a.margin_figures["phase_margin_deg"] == min(m.margin_figures["phase_margin_deg"] for m in per.values())
    assert a.budget.rms_m["total"] == max(m.budget.rms_m["total"] for m in per.values())
    assert {c["file"] for c in a.margins} == {"frf.csv", "heavy.csv"}


def test_coarse_lines_over_a_light_mode_are_flagged():
    f0, zeta = 800.0, 0.01
    def mode(f):
        s = 2j * np.pi * f
        w = 2 * np.pi * f0
        return w**2 / (s**2 + 2 * zeta * w * s + w**2)
    coarse = np.logspace(1, 4, 60)  # 12 % apart: the 2 % half-power band holds at most one line
    fine = np.sort(np.concatenate([coarse, np.linspace(780.0, 820.0, 60)]))
    assert [c["points"] for c in coarse_peaks(coarse, mode(coarse))] == [1]
    assert coarse_peaks(fine, mode(fine)) == []


def test_an_exported_controller_read_back_is_the_same_controller(tmp_path):
    raw = _model_raw()
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(raw))
    r = runner.invoke(app, ["export", str(tmp_path / "m.yaml"), "--out", str(tmp_path / "exp")])
    assert r.exit_code == 0, r.output
    _, fraw = _exact_frd(raw, tmp_path)
    fraw["controllers"]["given"] = {"kind": "state_space", "file": "exp/lead_lag/controller.json"}
    a, b = analyse_config(build_system(_load(fraw, tmp_path)))
    assert b.controller.kind == "state_space"
    for k in ("modulus_margin", "phase_margin_deg", "gain_margin_db"):
        assert b.margin_figures[k] == pytest.approx(a.margin_figures[k], rel=1e-9)
    assert b.budget.rms_m["total"] == pytest.approx(a.budget.rms_m["total"], rel=1e-9)


def test_budget_robust_and_describe_on_a_measured_plant_through_the_cli(tmp_path):
    system, raw = _exact_frd(_model_raw(), tmp_path)
    (tmp_path / "frd.yaml").write_text(yaml.safe_dump(raw))
    r = runner.invoke(app, ["budget", str(tmp_path / "frd.yaml"), "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    c = json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]["lead_lag"]
    assert c["stability"]["method"] == "nyquist"
    assert c["stable"] is True
    assert c["spectral_radius"] is None
    model = tmp_path / "m.yaml"
    model.write_text(yaml.safe_dump(_model_raw()))
    r = runner.invoke(app, ["robust", str(model), "--frd", str(tmp_path / "frf.csv"), "--out", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "r" / "robust.json").read_text())
    assert doc["mode"] == "measured"
    assert doc["stable_fraction"] == 1.0
    assert doc["measured"]["frf.csv"]["modulus_margin"] == pytest.approx(doc["nominal"]["modulus_margin"], rel=0.02)
    assert (tmp_path / "r" / "robust_measured.csv").is_file()
    r = runner.invoke(app, ["describe", str(tmp_path / "frd.yaml")])
    assert r.exit_code == 0
    assert "2 (estimated)" in r.output


def test_optimize_holds_the_margins_on_the_measured_frf(tmp_path):
    system, raw = _exact_frd(_model_raw(), tmp_path)
    f = np.logspace(0, np.log10(0.5 / 5e-5), 700)
    # the real stage: 30 % more gain and 20 us more delay than the model
    write_frf(tmp_path / "real.csv", f, system.sampled.response(f).Pm[:, 0] * 1.3 * np.exp(-2j * np.pi * f * 2e-5),
              polar=False)
    m = _model_raw(K_p={"value": 5.6165e6, "vary": True, "min": 1e6, "max": 3e7})
    m["targets"].update({"modulus_margin_min": 0.5, "measured_frf": ["real.csv"]})
    m["analysis"]["grid"]["points"] = 300
    (tmp_path / "o.yaml").write_text(yaml.safe_dump(m))
    r = runner.invoke(app, ["optimize", str(tmp_path / "o.yaml"), "--starts", "1", "--out", str(tmp_path / "o")])
    assert r.exit_code in (0, 1), r.output
    doc = json.loads((tmp_path / "o" / "optimize.json").read_text())
    t = {x["name"]: x for x in doc["targets"]}
    real = t["measured_stability"]["files"]["real.csv"]
    assert real["stable"]
    assert real["modulus_margin"] >= 0.5
    assert doc["modulus_margin"] > real["modulus_margin"]  # ... which binds: the model has more


# ---------------------------------------------------------------- bad input: one line, exit 2

def _one_line_exit_2(r, *needles):
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1, r.output
    assert "Traceback" not in r.output
    for n in needles:
        assert n in r.output, r.output


def test_frf_bad_signals(tmp_path):
    t = np.arange(4000) / 1000.0
    np.savetxt(tmp_path / "s.csv", np.column_stack([t, np.sin(t), np.cos(t)]), delimiter=",", header="time_s,u,x",
               comments="")
    r = runner.invoke(app, ["frf", str(tmp_path / "s.csv"), "--input", "u", "--output", "pos"])
    _one_line_exit_2(r, "pos", "s.csv")
    bad = np.column_stack([t, np.sin(t), np.cos(t)])
    bad[17, 2] = np.nan
    np.savetxt(tmp_path / "n.csv", bad, delimiter=",", header="time_s,u,x", comments="")
    r = runner.invoke(app, ["frf", str(tmp_path / "n.csv"), "--input", "u", "--output", "x"])
    _one_line_exit_2(r, "n.csv")
    r = runner.invoke(app, ["frf", str(tmp_path / "s.csv"), "--input", "u", "--output", "x", "--period-s", "0.3"])
    _one_line_exit_2(r, "period")


def test_frd_bad_configs(tmp_path):
    _, raw = _exact_frd(_model_raw(), tmp_path)
    r1 = copy.deepcopy(raw)
    r1["analysis"]["grid"]["f_min_hz"] = 9700.0
    r1["analysis"]["f1_hz"] = 9700.0
    r2 = copy.deepcopy(raw)
    r2["controllers"]["lqg"] = {"kind": "lqg_i", "q": [1.0] * 5, "R": 1.0, "qn": [1.0] * 4, "rn": [1.0, 1.0]}
    r3 = copy.deepcopy(raw)
    r3["filters"] = {"position": {"cutoff_hz": 5000.0}}
    cases = ((r1, ("at least 10", "frf.csv")), (r2, ("controllers.lqg.kind", "nanotune fit --model modal")),
             (r3, ("filters.position", "already contains")))
    for i, (r, needles) in enumerate(cases):
        p = tmp_path / f"bad{i}.yaml"
        p.write_text(yaml.safe_dump(r))
        _one_line_exit_2(runner.invoke(app, ["budget", str(p), "--out", str(tmp_path / f"o{i}")]), *needles)
        assert not (tmp_path / f"o{i}").exists()  # nothing half-written
    p = tmp_path / "sim.yaml"
    p.write_text(yaml.safe_dump(raw))
    _one_line_exit_2(runner.invoke(app, ["simulate", str(p), "--out", str(tmp_path / "s")]), "plant model")


def test_the_shipped_measured_stage_is_what_its_generator_documents():
    """configs/data/measured_stage_*.csv against the stage its generator documents (exact ZOH response)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("gen", ROOT / "configs" / "data" / "make_measured_stage.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    for load, (f1, f2) in gen.STAGES.items():
        frf = read_frf(ROOT / "configs" / "data" / f"measured_stage_{load}.csv")
        num, den = gen.analogue_plant(f1, f2)
        b, a, _ = scipy.signal.cont2discrete((num, den), 1.0 / gen.FS_HZ, method="zoh")
        z = np.exp(2j * np.pi * frf.f_hz / gen.FS_HZ)
        true = np.polyval(np.ravel(b), z) / np.polyval(a, z) / z  # and one sample of delay
        good = np.abs(true) > 10 * frf.std  # where the response stands above the sensor noise
        assert good.mean() > 0.9
        assert np.median(np.abs(frf.H[good] / true[good] - 1)) < 5e-3


@pytest.mark.parametrize("window", ["hann", "hamming", "blackman"])
def test_frf_like_matlab_is_scipys_with_a_symmetric_window_and_no_detrending(tmp_path, window):
    """--like matlab: tfestimate's and mscohere's defaults (symmetric window, no detrending, 8 segments with half
    overlap, nfft max(256, 2^nextpow2)) are scipy's csd/welch/coherence with those settings, to 1e-9; the
    default stays the periodic window with each segment's mean removed."""
    rng = np.random.default_rng(3)
    n = 20_000
    u = rng.standard_normal(n)
    y = scipy.signal.lfilter([0.2, 0.1], [1.0, -0.7], u) + 0.05 * rng.standard_normal(n) + np.linspace(0, 3, n)  # drift
    p = tmp_path / "r.csv"
    p.write_text("u,y\n" + "\n".join(f"{a!r},{b!r}" for a, b in zip(u.tolist(), y.tolist(), strict=True)) + "\n")
    r = runner.invoke(app, ["frf", str(p), "--input", "u", "--output", "y", "--fs-hz", "1000", "--like", "matlab",
                            "--window", window, "--out", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    got = read_frf(tmp_path / "m" / "frf_y.csv")
    nps = int(n // 4.5)
    nfft = max(256, 1 << int(np.ceil(np.log2(nps))))
    win = scipy.signal.get_window(window, nps, fftbins=False)  # MATLAB's hann(N): symmetric
    kw = {"fs": 1000.0, "window": win, "nperseg": nps, "noverlap": nps // 2, "nfft": nfft, "detrend": False}
    f, Guu = scipy.signal.welch(u, **kw)
    _, Gyu = scipy.signal.csd(u, y, **kw)
    _, coh = scipy.signal.coherence(u, y, **kw)
    np.testing.assert_allclose(got.f_hz, f[1:], rtol=1e-10)  # the CSV's 11 significant digits
    np.testing.assert_allclose(got.H, (Gyu / Guu)[1:], rtol=1e-9)
    np.testing.assert_allclose(got.coherence, coh[1:], rtol=1e-9, atol=1e-12)
    doc = json.loads((tmp_path / "m" / "frf.json").read_text())
    assert (doc["window"], doc["detrend"], doc["nperseg"], doc["nfft"]) == (f"{window}-symmetric", "none", nps, nfft)
    r = runner.invoke(app, ["frf", str(p), "--input", "u", "--output", "y", "--fs-hz", "1000", "--out", str(tmp_path / "d")])
    assert r.exit_code == 0, r.output
    d = read_frf(tmp_path / "d" / "frf_y.csv")
    kw = {"fs": 1000.0, "window": "hann", "nperseg": n // 4, "noverlap": n // 8}  # the default, as it was
    f, Guu = scipy.signal.welch(u, **kw)
    _, Gyu = scipy.signal.csd(u, y, **kw)
    np.testing.assert_allclose(d.H, (Gyu / Guu)[1:], rtol=1e-9)
    assert not np.allclose(d.H[:3], got.H[:3], rtol=1e-3)  # the drift: MATLAB's estimate keeps it, ours removes the mean
