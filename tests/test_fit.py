"""`nanotune fit`: FRF reading, bad input, parameter recovery, identifiability, model comparison."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.errors import FitError
from nanotune.fit.problem import Measurement, build_problem
from nanotune.fit.solve import fit, residual_rms
from nanotune.io.frf import read_frf, write_frf
from nanotune.plant.statespace import freqresp
from nanotune.plant.vca import equivalent_parameters, vca_stage

from .conftest import PAPER

REF = Path(__file__).parent / "references"
sys.path.insert(0, str(REF))
from make_frf import AMPLIFIER, TRUE  # noqa: E402

CUR, POS = REF / "frf_current.csv", REF / "frf_position.csv"
runner = CliRunner()
VARIED = ["R_vca", "G", "R_m", "R_p", "k_m", "m", "k", "d"]


def _off_start(factor=0.3):
    """Start 30 % off the true values, alternately above and below."""
    return [f"fit.parameters.{n}.value={TRUE[n] * (1 + factor if i % 2 == 0 else 1 - factor)!r}"
            for i, n in enumerate(VARIED)]


def _run(tmp_path, *args, code=0):
    out = tmp_path / "fit"
    r = runner.invoke(app, ["fit", str(PAPER), "--out", str(out), *args])
    assert r.exit_code == code, r.output
    return out, r.output


# ------------------------------------------------------------------ reading

def test_reader_formats(tmp_path):
    f = np.array([10.0, 20.0, 40.0])
    H = np.array([1 + 1j, 0.5 - 0.2j, 0.1 + 0.01j])
    p = tmp_path / "a.csv"
    p.write_text("! comment\n* another\nf [kHz]\tmag\tphase_rad\tcoh\n" + "\n".join(
        f"{a / 1e3}\t{abs(h)}\t{np.angle(h)}\t0.9" for a, h in zip(f, H, strict=True)))
    d = read_frf(p)
    np.testing.assert_allclose(d.f_hz, f)
    np.testing.assert_allclose(d.H, H)
    np.testing.assert_allclose(d.coherence, 0.9)
    p.write_text("w [rad/s] re im\n" + "\n".join(f"{2 * np.pi * a} {h.real} {h.imag}" for a, h in zip(f, H, strict=True)))
    np.testing.assert_allclose(read_frf(p).f_hz, f)
    p.write_text("% x\nfrequency_hz;magnitude_db;phase_deg\n" + "\n".join(
        f"{a};{20 * np.log10(abs(h))};{np.degrees(np.angle(h))}".replace(".", ",") for a, h in zip(f, H, strict=True)))
    np.testing.assert_allclose(read_frf(p).H, H)
    write_frf(p, f, H, "written")
    np.testing.assert_allclose(read_frf(p).H, H, rtol=1e-9)


BAD = [
    ("non-numeric", "frequency_hz,magnitude_db,phase_deg\n1,0,0\n2,abc,0\n", ":3: column 2 is not a number"),
    ("nan", "frequency_hz,magnitude_db,phase_deg\n1,0,0\n2,nan,0\n", ":3: NaN"),
    ("empty", "", "empty file"),
    ("comments only", "# nothing\n", "empty file"),
    ("no frequency", "x,magnitude_db,phase_deg\n1,0,0\n", ":1: no frequency column"),
    ("no response", "frequency_hz,foo,bar\n1,0,0\n", ":1: expected magnitude_db"),
    ("duplicate", "frequency_hz,magnitude_db,phase_deg\n1,0,0\n1,0,0\n", ":3: duplicate frequency"),
    ("unsorted", "frequency_hz,magnitude_db,phase_deg\n2,0,0\n1,0,0\n", ":3: frequencies not sorted"),
    ("non-positive", "frequency_hz,magnitude_db,phase_deg\n0,0,0\n1,0,0\n", ":2: non-positive frequency"),
    ("ragged", "frequency_hz,magnitude_db,phase_deg\n1,0,0\n2,0\n", ":3: expected 3 columns"),
    ("bad unit", "f [furlong],magnitude_db,phase_deg\n1,0,0\n", ":1: unknown frequency unit"),
    ("coherence", "frequency_hz,magnitude_db,phase_deg,coherence\n1,0,0,1.5\n", ":2: coherence must lie"),
]


@pytest.mark.parametrize(("desc", "text", "msg"), BAD, ids=[b[0] for b in BAD])
def test_bad_frf_exits_2_with_file_and_line(tmp_path, desc, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    out, output = _run(tmp_path, "--current", str(p), code=2)
    line = output.strip()
    assert len(line.splitlines()) == 1, output
    assert f"{p}{msg}" in line.replace("\n", "") or (msg.startswith(":") is False and msg in line), line
    assert "Traceback" not in output
    assert not out.exists()


def test_too_few_points_for_the_parameters(tmp_path):
    p = tmp_path / "few.csv"
    write_frf(p, np.array([10.0, 20.0, 30.0]), np.array([0.1, 0.1, 0.1 + 0j]))
    _, output = _run(tmp_path, "--current", str(p), code=2)
    assert f"{p}: 3 FRF points" in output
    assert "cannot determine 8 parameters" in output


def test_band_leaving_no_points(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(PAPER.read_text().replace("table: {file: data/dext_synthetic.csv}",
                                             f"table: {{file: {PAPER.parent / 'data' / 'dext_synthetic.csv'}}}"))
    r = runner.invoke(app, ["fit", str(cfg), "--out", str(tmp_path / "o"), "--set",
                            f"fit.measurements=[{{file: {CUR}, transfer: u_pwm->i_vca, f_min_hz: 1.0e+6}}]"])
    assert r.exit_code == 2
    assert f"{cfg}: fit.measurements.0: the band" in r.output


def test_unknown_fit_parameter():
    with pytest.raises(Exception, match="did you mean 'R_vca'"):
        load_config(PAPER, ["fit.parameters.R_vcaa={min: 1}"])


# ------------------------------------------------------------------ recovery

@pytest.fixture(scope="module")
def recovered(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    args = []
    for o in _off_start():
        args += ["--set", o]
    out, _ = _run(tmp, "--current", str(CUR), "--position", str(POS), "--model", "both", *args)
    return out


def test_recovers_every_parameter_within_one_percent(recovered):
    d = json.loads((recovered / "fit.json").read_text())
    assert d["model"] == "eddy_current"
    from nanotune.runs.commands import COMMANDS

    assert set(d) <= set(COMMANDS["fit"].result_keys)  # a sweep requirement may name each key
    for n in VARIED:
        p = d["parameters"][n]
        # issue acceptance: within 1 % from a start 30 % off
        assert p["value"] == pytest.approx(TRUE[n], rel=0.01), n
        # the standard error explains the error: within 4 sigma (0.5 % noise on ~4400 points)
        assert p["stderr"] is not None
        assert abs(p["value"] - TRUE[n]) < 4 * p["stderr"], (n, p)
        assert p["at_bound"] is False
    assert d["parameters"]["N"]["vary"] is False
    assert d["identifiability"]["flat_directions"] == []
    # 0.5 % complex noise is 0.5/sqrt(2) % per component: 0.031 dB and 0.20 deg rms
    assert d["residual_rms_db"] == pytest.approx(20 * np.log10(1 + 0.005 / np.sqrt(2)), rel=0.1)
    assert d["residual_rms_deg"] == pytest.approx(np.degrees(0.005 / np.sqrt(2)), rel=0.1)


def test_constant_inductance_fits_worse(recovered):
    d = json.loads((recovered / "fit.json").read_text())
    ci = d["models"]["constant_inductance"]
    assert ci["model"] == "constant_inductance"
    assert ci["residual_rms_db"] > 10 * d["residual_rms_db"]
    for name in ("frf_fit.png", "residuals.png", "correlation.png", "fitted.yaml"):
        assert (recovered / name).is_file()


def test_constant_inductance_deviates_at_high_frequency():
    """Paper Fig. 7: both models match at low frequency; without eddy currents the high end deviates."""
    cfg = load_config(PAPER).config
    meas = [Measurement(read_frf(CUR), "u_pwm->i_vca")]
    res = {}
    for model in ("eddy_current", "constant_inductance"):
        p = build_problem(cfg, meas, model)
        r = fit(p)
        lo_band = [Measurement(meas[0].frf.band(None, 100.0), "u_pwm->i_vca")]
        hi_band = [Measurement(meas[0].frf.band(3000.0, None), "u_pwm->i_vca")]
        pl, ph = build_problem(cfg, lo_band, model), build_problem(cfg, hi_band, model)
        res[model] = (residual_rms(pl, r.x)[0], residual_rms(ph, r.x)[0])
    assert res["constant_inductance"][1] > 10 * res["eddy_current"][1]
    assert res["constant_inductance"][1] > 3 * res["constant_inductance"][0]


@pytest.mark.slow
def test_fitted_yaml_runs_in_budget(recovered, tmp_path):
    r = runner.invoke(app, ["budget", str(recovered / "fitted.yaml"), "--controller", "lqg_i",
                            "--set", "analysis.grid.points=300", "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    fitted = load_config(recovered / "fitted.yaml").config.plant
    assert fitted.m == pytest.approx(TRUE["m"], rel=0.01)


# ------------------------------------------------------------------ identifiability

@pytest.mark.slow
def test_freeing_n_names_the_reluctance_flat_direction(tmp_path):
    out, output = _run(tmp_path, "--current", str(CUR), "--position", str(POS), "--strict",
                       "--set", "fit.parameters.N={min: 10, max: 2000}", code=1)
    d = json.loads((out / "fit.json").read_text())
    flats = d["identifiability"]["flat_directions"]
    assert len(flats) == 1
    f = dict(zip(flats[0]["parameters"], flats[0]["log_direction"], strict=True))
    # N : R_m : R_p : G = 0.5 : 1 : 1 : 1 leaves i/u and x/u unchanged
    assert set(f) == {"N", "R_m", "R_p", "G"}
    for k, v in {"N": 0.5, "R_m": 1.0, "R_p": 1.0, "G": 1.0}.items():
        assert f[k] == pytest.approx(v, abs=1e-3)
    for n in ("N", "R_m", "R_p", "G"):
        assert d["parameters"][n]["stderr"] is None
        assert "flat direction" in d["parameters"][n]["stderr_reason"]
    # the others stay determined
    assert d["parameters"]["k_m"]["stderr"] is not None
    assert "flat direction" in output


def test_current_only_leaves_the_mechanics_scale_free(tmp_path):
    out, _ = _run(tmp_path, "--current", str(CUR))
    d = json.loads((out / "fit.json").read_text())
    flats = d["identifiability"]["flat_directions"]
    assert len(flats) == 1
    f = dict(zip(flats[0]["parameters"], flats[0]["log_direction"], strict=True))
    assert set(f) == {"m", "k", "d", "k_m"}
    for k, v in {"m": 1.0, "k": 1.0, "d": 1.0, "k_m": 0.5}.items():
        assert f[k] == pytest.approx(v, abs=1e-3)


# ------------------------------------------------------------------ delay and voltage-driven model

def test_fitted_delay(tmp_path):
    Td = 15e-6
    d = read_frf(CUR)
    p = tmp_path / "delayed.csv"
    write_frf(p, d.f_hz, d.H * np.exp(-2j * np.pi * d.f_hz * Td))
    out, _ = _run(tmp_path, "--current", str(p), "--set", "fit.delay={value: 0.0, vary: true, max: 1.0e-4}",
                  "--set", "fit.parameters.k_m.vary=false")
    r = json.loads((out / "fit.json").read_text())
    assert r["parameters"]["T_d"]["value"] == pytest.approx(Td, rel=0.02)
    assert r["parameters"]["R_vca"]["value"] == pytest.approx(TRUE["R_vca"], rel=0.01)


def test_vca_only_model_fits_a_coil_impedance(tmp_path):
    vals = {**AMPLIFIER, **TRUE}
    P = vca_stage(equivalent_parameters(vals), "vca_only")
    f = np.logspace(0, 4, 300)
    p = tmp_path / "coil.csv"
    write_frf(p, f, freqresp(P, f)[:, 1, 0])
    args = ["--model", "vca_only", "--current", str(p)]
    for n in ("k_m", "m", "k", "d"):
        args += ["--set", f"fit.parameters.{n}.vary=false", "--set", f"fit.parameters.{n}.value={TRUE[n]}"]
    for o in _off_start(0.2)[:4]:
        args += ["--set", o]
    out, _ = _run(tmp_path, *args)
    r = json.loads((out / "fit.json").read_text())
    for n in ("R_vca", "G", "R_m", "R_p"):
        assert r["parameters"][n]["value"] == pytest.approx(TRUE[n], rel=1e-4), n


def test_no_measurement_is_an_error(tmp_path):
    _, output = _run(tmp_path, code=2)
    assert f"{PAPER}: no FRF measurements" in output


def test_fit_error_is_valueerror():
    assert issubclass(FitError, ValueError)
