"""Verdicts you can trust on a real measurement (synthetic ones made as real data is: tests/synthetic.py).

The truth is the model the record was made with, analysed on a dense grid with its closed-loop
eigenvalues; nanotune sees only the FRF. Two FRFs of the motor-load stage: the Welch estimate of a
recorded, drifting, noisy record (what a user has), and the exact response at the same 0.4 Hz lines
(what the analysis itself adds: its evaluation between lines, its completions, its crossings).
"""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config.loader import load_data
from nanotune.io.frf import read_frf, write_frf
from nanotune.pipeline.system import analyse_config, build_system
from nanotune.runs.budget import budget_warnings

from . import synthetic as syn

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


def _w(f):
    return 2 * np.pi * f


def _sos(f, z):
    return [1 / _w(f) ** 2, 2 * z / _w(f), 1.0]


#: gain . lead (2.53 -> 25.3 Hz) . notch on the 60 Hz mode . a zeta 0.01 resonant peak at 3.5 Hz, N/m
SHAPED_NUM = list(800.0 * np.polymul(np.polymul([1 / _w(2.53), 1], _sos(60, 0.02)), _sos(3.5, 0.1)))
SHAPED_DEN = list(np.polymul(np.polymul([1 / _w(25.3), 1], _sos(60, 0.5)), _sos(3.5, 0.01)))


def _z15():
    """The shaped controller times an integrator (s + 2 pi 1.6)/s, Tustin at 4 kHz, printed as MATLAB does (15 digits)."""
    num = np.polymul(SHAPED_NUM, [1.0, _w(1.6)])
    den = np.polymul(SHAPED_DEN, [1.0, 0.0])
    b, a = scipy.signal.bilinear(num, den, fs=syn.FS)
    return {"kind": "transfer_function", "num": [float(f"{x:.15g}") for x in b / a[0]],
            "den": [float(f"{x:.15g}") for x in a / a[0]], "Ts": syn.TS}


CONTROLLERS = {
    "shaped": {"kind": "transfer_function", "num": SHAPED_NUM, "den": SHAPED_DEN},
    "z15": _z15(),
}


def _config(plant, controllers=None):
    return {"plant": plant, "sampling": {"Ts": syn.TS},
            "noise": [{"name": "sensor", "location": "position_sensor", "white": 1e-16}],
            "controllers": copy.deepcopy(controllers or CONTROLLERS),
            "analysis": {"grid": {"f_min_hz": 0.1, "points": 4000}}}


def _analyse(raw, base: Path):
    return analyse_config(build_system(load_data(copy.deepcopy(raw), "t.yaml", None, base).config))


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    d = tmp_path_factory.mktemp("motor_load")
    syn.measurement(d / "welch.csv")
    syn.measurement(d / "inverted.csv", sign=-1.0)
    f = read_frf(d / "welch.csv").f_hz  # the same 0.4 Hz lines, the exact sampled response
    num, den = syn.plant_tf()
    b, a, _ = scipy.signal.cont2discrete((num, den), syn.TS, method="zoh")
    z = np.exp(2j * np.pi * f * syn.TS)
    write_frf(d / "exact.csv", f, np.polyval(np.ravel(b), z) / np.polyval(a, z) * z ** -syn.DELAY_SAMPLES,
              polar=False)
    truth = {a.name: a for a in _analyse(_config(syn.truth_plant()), d)}
    return d, truth


def _frd(file, **kw):
    return {"kind": "frd", "file": file, "measured": "sampled", **kw}


def _crossings(a, f_max=150.0):
    return [m for m in a.margins if m["frequency_hz"] < f_max]


def test_the_welch_measurement_gives_the_eigenvalue_verdicts(stage):
    d, truth = stage
    got = {a.name: a for a in _analyse(_config(_frd("welch.csv")), d)}
    for name, a in got.items():
        assert truth[name].stable  # both designs hold the real stage
        assert a.stability["verdict"] == "stable", (name, a.stability["reason"])
    assert got["shaped"].stability["integrators"] == 2  # integrators: auto read the rigid body from coherent lines
    z15 = got["z15"].stability
    assert z15["integrators"] == 3  # ... and the 15-digit integrator, z = 1 - 4.8e-6, counted as one
    assert len(z15["controller_near_integrators"]) == 1
    assert "counted as integrator" in z15["reason"]


def test_the_sign_inverted_copy_is_unstable_and_said_to_be_inverted(stage):
    d, _ = stage
    analyses = _analyse(_config(_frd("inverted.csv")), d)
    for a in analyses:
        assert a.stability["verdict"] == "unstable", a.stability["reason"]  # positive feedback
    lines = budget_warnings(analyses)
    assert any("looks sign-inverted" in m for m in lines)
    turned = _analyse(_config(_frd("inverted.csv", sign=-1)), d)  # plant.sign: -1 turns it back
    assert all(a.stability["verdict"] == "stable" for a in turned)


def test_every_crossing_between_the_lines_is_the_truths(stage):
    """On the exact FRF at the 0.4 Hz lines: both lower crossings of the 3.5 Hz peak (narrower than three lines),
    the crossover and the upper phase crossing within 0.1 deg and 0.3 dB of the dense-grid truth."""
    d, truth = stage
    got = {a.name: a for a in _analyse(_config(_frd("exact.csv")), d)}
    for name, a in got.items():
        want = _crossings(truth[name])
        have = _crossings(a)
        assert [m["type"] for m in have] == [m["type"] for m in want], name
        for m, w in zip(have, want, strict=True):
            assert m["frequency_hz"] == pytest.approx(w["frequency_hz"], rel=2e-3), (name, m)
            if m["type"] == "phase_margin":
                assert m["margin_deg"] == pytest.approx(w["margin_deg"], abs=0.1), (name, m)
            else:
                assert m["margin_db"] == pytest.approx(w["margin_db"], abs=0.3), (name, m)
    assert sum(m["type"] == "gain_margin" and m["frequency_hz"] < 5 for m in got["shaped"].margins) == 2


def test_on_the_welch_measurement_the_crossings_are_within_its_own_error(stage):
    """The Welch FRF itself is off by its leakage and noise (1.1 % and 0.2 deg at 8 Hz, from 0.4 Hz Hann
    lines on a 1/f^2 plant, whatever the averaging): the crossings follow it, within 0.5 deg and 1.2 dB of
    the truth (the crossing at 2 Hz, where coherence is 0.9, has the largest); none above 150 Hz, where
    coherence is below 0.1 and 4,700 noise lines once gave hundreds of crossings; every note short."""
    d, truth = stage
    analyses = _analyse(_config(_frd("welch.csv")), d)
    for a in analyses:
        want, have = _crossings(truth[a.name]), a.margins
        assert max(m["frequency_hz"] for m in have) < 150.0
        assert [m["type"] for m in have] == [m["type"] for m in want], a.name
        for m, w in zip(have, want, strict=True):
            if m["type"] == "phase_margin":
                assert m["margin_deg"] == pytest.approx(w["margin_deg"], abs=0.5), (a.name, m)
            else:
                assert m["margin_db"] == pytest.approx(w["margin_db"], abs=1.2), (a.name, m)
    for line in budget_warnings(analyses):
        assert len(line) <= 300, line


#: the 150 Hz, zeta 0.02 flexure of the issue (1 um/V)
F0, ZETA, G = 150.0, 0.02, 1e-6


def _flexure(f):
    s = 2j * np.pi * f
    return G * _w(F0) ** 2 / (s**2 + 2 * ZETA * _w(F0) * s + _w(F0) ** 2)


def _flex_config(plant, controller):
    return {"plant": plant, "sampling": {"Ts": 1e-5}, "noise": [{"name": "s", "location": "position_sensor",
                                                                   "white": 1e-20}],
            "controllers": {"c": controller}, "analysis": {"grid": {"f_min_hz": 1.0, "points": 4000},
                                                           "domain": "continuous"}}


FLEX_TRUTH = {"kind": "transfer_function", "num": [float(G * _w(F0) ** 2)],
              "den": [1.0, float(2 * ZETA * _w(F0)), float(_w(F0) ** 2)]}


def test_a_resolved_peak_between_lines_gives_the_true_gain_margin(tmp_path):
    # an integral controller crosses -180 deg at the mode, where the lines (0.97 % apart) bracket the peak:
    # GM 6.0235 dB exactly for this k_i; the lines alone gave 6.417 dB (optimistic)
    k_i = 2 * ZETA * _w(F0) * 10 ** (-6.0235 / 20) / G
    f = F0 * 1.0097 ** np.arange(-250, 250)
    write_frf(tmp_path / "flex.csv", f, _flexure(f), "", polar=False)
    ctrl = {"kind": "pid", "k_i": k_i}
    truth = _analyse(_flex_config(FLEX_TRUTH, ctrl), tmp_path)[0]
    assert truth.margin_figures["gain_margin_db"] == pytest.approx(6.0235, abs=1e-6)
    a = _analyse(_flex_config({"kind": "frd", "file": "flex.csv", "measured": "continuous"}, ctrl), tmp_path)[0]
    assert a.stability["verdict"] == "stable", a.stability["reason"]
    assert a.margin_figures["gain_margin_db"] == pytest.approx(6.0235, abs=0.05)


def test_a_pi_still_above_0_db_at_the_first_line_keeps_its_figures(tmp_path):
    # |L| = 2.5 at the first line (2 Hz), the integrator's corner at 20 Hz: the loop below the band is the
    # exact controller on the plant's flat asymptote; budget.json and report.html carry PM and GM
    k_p = float(2.5 / (G * np.hypot(1.0, 20.0 / 2.0)))
    ctrl = {"kind": "pid", "k_p": k_p, "k_i": float(k_p * _w(20.0))}
    f = 2.0 * 1.0097 ** np.arange(0, 700)
    f = f[f < 5000.0]
    write_frf(tmp_path / "pi.csv", f, _flexure(f), "", polar=False)
    truth = _analyse(_flex_config(FLEX_TRUTH, ctrl), tmp_path)[0].margin_figures
    raw = _flex_config({"kind": "frd", "file": "pi.csv", "measured": "continuous"}, ctrl)
    cfg = tmp_path / "pi.yaml"
    import yaml

    cfg.write_text(yaml.safe_dump(raw))
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    c = json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]["c"]
    assert c["stability"]["verdict"] == "stable"
    assert c["phase_margin_deg"] == pytest.approx(truth["phase_margin_deg"], abs=0.1)
    assert c["gain_margin_db"] == pytest.approx(truth["gain_margin_db"], abs=0.05)
    page = (tmp_path / "b" / "report.html").read_text()
    assert f"PM {c['phase_margin_deg']:.3g}°" in page
    assert f"GM {c['gain_margin_db']:.3g} dB" in page


def test_an_unknown_verdict_keeps_the_figures_and_says_why(tmp_path):
    # the measurement stops at 10 Hz while |L| is still far above 1: the loop beyond is unknown
    k_i = float(2 * ZETA * _w(F0) * 10 ** (-6.0235 / 20) / G)
    f = np.logspace(0, 1, 100)
    write_frf(tmp_path / "short.csv", f, _flexure(f) * 1e3, "", polar=False)
    import yaml

    cfg = tmp_path / "s.yaml"
    cfg.write_text(yaml.safe_dump(_flex_config({"kind": "frd", "file": "short.csv", "measured": "continuous"},
                                               {"kind": "pid", "k_i": k_i})))
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    c = json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]["c"]
    assert c["stability"]["verdict"] == "unknown"
    assert c["stable"] is False
    assert c["modulus_margin"] is not None  # the measured band's figures stand
    assert c["rms_m"]["total"] is not None
    summary = (tmp_path / "b" / "report.html").read_text().split("</section>")[0]
    assert "stability unknown</span> — " in summary
    assert "beyond the measurement is unknown" in summary


def test_an_frf_measured_faster_than_sampling_ts_says_so():
    # sampling.Ts typed in ms (0.05) against an FRF measured at 20 kHz: refused, naming Ts, not cut to 10 Hz
    r = runner.invoke(app, ["budget", str(ROOT / "configs" / "measured_stage.yaml"), "--set", "sampling.Ts=0.05",
                            "--set", "analysis.f2_hz=null", "--out", "/nonexistent/never"])
    assert r.exit_code == 2, r.output
    assert "lie above 10 Hz, the Nyquist frequency of sampling.Ts = 0.05 s" in r.output
    assert "measured at Ts = 5.05e-05 s" in " ".join(r.output.split())


def test_one_controller_in_every_form_gives_one_verdict(stage, tmp_path):
    """The z-domain controller at 15, 16 and 17 digits, as zeros/poles/gain, as a state space and as export's
    controller.json: one verdict, one integrator count, the same margins."""
    d, _ = stage
    z15 = CONTROLLERS["z15"]
    num, den = np.array(z15["num"]), np.array(z15["den"])
    forms = {"tf15": z15}
    for digits in (16, 17):
        b, a = scipy.signal.bilinear(np.polymul(SHAPED_NUM, [1.0, _w(1.6)]), np.polymul(SHAPED_DEN, [1.0, 0.0]),
                                     fs=syn.FS)
        forms[f"tf{digits}"] = {"kind": "transfer_function", "num": [float(f"{x:.{digits}g}") for x in b / a[0]],
                                "den": [float(f"{x:.{digits}g}") for x in a / a[0]], "Ts": syn.TS}
    z, p, k = scipy.signal.tf2zpk(num, den)

    def root(r):
        return [float(r.real), float(r.imag)] if abs(r.imag) > 0 else float(r.real)

    forms["zpk"] = {"kind": "transfer_function", "zeros": [root(r) for r in z], "poles": [root(r) for r in p],
                    "gain": float(k), "Ts": syn.TS}
    A, B, C, D = scipy.signal.tf2ss(num, den)
    forms["ss"] = {"kind": "state_space", "A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(),
                   "Ts": syn.TS, "inputs": "error"}
    raw = _config(_frd(str(d / "exact.csv")), forms)
    import yaml

    (tmp_path / "forms.yaml").write_text(yaml.safe_dump(raw))
    r = runner.invoke(app, ["export", str(tmp_path / "forms.yaml"), "--controller", "tf15", "--out",
                            str(tmp_path / "exp")])
    assert r.exit_code == 0, r.output
    raw["controllers"]["exported"] = {"kind": "state_space", "file": str(tmp_path / "exp" / "tf15" / "controller.json")}
    got = {a.name: a for a in _analyse(raw, tmp_path)}
    truth = {a.name: a for a in _analyse(_config(syn.truth_plant(), raw["controllers"]), tmp_path)}
    for name, a in got.items():
        assert truth[name].stable, name
        assert a.stability["verdict"] == "stable", (name, a.stability["reason"])
        assert a.stability["integrators"] == 3, name
        # each form against the dense-grid truth of the same coefficients: the printed digits move the 3.5 Hz
        # peak's poles (roots of a tenth-order polynomial clustered near z = 1), not the verdict
        tm = truth[name].margin_figures
        assert a.margin_figures["phase_margin_deg"] == pytest.approx(tm["phase_margin_deg"], abs=0.1), name
        assert a.margin_figures["gain_margin_db"] == pytest.approx(tm["gain_margin_db"], abs=0.3), name
        assert a.margin_figures["modulus_margin"] == pytest.approx(tm["modulus_margin"], rel=0.01), name
    # the 15-digit coefficients in other forms are the tf15 controller, to the roots' conditioning (scipy's
    # tf2zpk of a polynomial with roots clustered near z = 1 moves them by ~1e-7): 0.01 deg, 0.01 dB, 1e-4
    for name in ("zpk", "ss", "exported"):
        for key, t in (("phase_margin_deg", 0.01), ("gain_margin_db", 0.01), ("modulus_margin", 1e-4)):
            assert got[name].margin_figures[key] == pytest.approx(got["tf15"].margin_figures[key], abs=t), (name, key)
