"""Real FRFs into honest models: fits of synthetic measurements made as real ones are (tests/synthetic.py).

The truths are the models the records were made with. The fits are through the command line, on
what a user has: a Welch FRF of a drifting, noisy open-loop record (its trusted band found from its
coherence), and a periodic multisine record of a stage with a 1 % quadratic nonlinearity.
"""

import json

import numpy as np
import pytest
import scipy.signal
import yaml
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.io.frf import write_frf
from nanotune.report.figures import branch_phase_deg

from . import synthetic as syn

runner = CliRunner()


def _frd_config(path, file, Ts):
    path.write_text(yaml.safe_dump({"plant": {"kind": "frd", "file": str(file), "measured": "sampled"},
                                    "sampling": {"Ts": Ts}, "controllers": {"k": {"kind": "pid", "k_p": 1.0}}}))
    return path


def _modes(doc):
    return [(m["f_hz"]["value"], m["zeta"]["value"], m["gain"]["value"]) for m in doc["modes"]]


def test_the_motor_load_welch_frf_gives_one_mode_and_the_rigid_body(tmp_path):
    """No band given: the fit keeps to the trusted band (coherence >= 0.5: 0.4 to about 116 Hz of the 2 kHz
    measured), and --modes auto picks the rigid body and the 60 Hz mode, not the noise floor's "modes"."""
    syn.measurement(tmp_path / "welch.csv")
    cfg = _frd_config(tmp_path / "ml.yaml", tmp_path / "welch.csv", syn.TS)
    r = runner.invoke(app, ["fit", str(cfg), "--model", "modal", "--modes", "auto", "--out", str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "f" / "fit.json").read_text())
    modes = _modes(doc)
    assert len(modes) == 1, doc["candidates"]
    f, zeta, _ = modes[0]
    assert f == pytest.approx(60.0, rel=5e-4)  # acceptance: 0.05 %
    assert zeta == pytest.approx(0.005, rel=0.05)  # 5 %
    assert doc["delay_s"]["value"] == pytest.approx(syn.DELAY_SAMPLES * syn.TS, rel=0.02)  # 2 %
    assert doc["rigid_body"]["gain"]["value"] == pytest.approx(1.0, rel=0.01)  # 1/m, m = 1 kg
    assert doc["measurements"][0]["f_max_hz"] < 200.0  # the noise floor above is left out
    assert "its trusted band" in r.output
    assert max(m["f_hz"]["value"] for m in doc["modes"]) < 0.5 / syn.TS  # never above Nyquist


def test_a_one_percent_quadratic_nonlinearity_is_reported_not_fitted_as_modes(tmp_path):
    """A periodic multisine record (8 periods, 0.3 nm sensor noise) of a two-mode stage whose position has a
    1 % quadratic term: the distortion sits on the excited lines, far above the noise the periods show.
    --modes auto keeps 2 modes (a third, "fitted" between lines to bend the distortion, is flagged
    unresolved), and says the residual is a distortion."""
    u, y = syn.piezo_record(quadratic=0.01, noise=0.3e-9)
    rec = tmp_path / "rec.csv"
    rec.write_text("u,x\n" + "\n".join(f"{a!r},{b!r}" for a, b in zip(u.tolist(), y.tolist(), strict=True)) + "\n")
    r = runner.invoke(app, ["frf", str(rec), "--input", "u", "--output", "x", "--fs-hz", str(syn.PIEZO_FS),
                            "--period-s", "0.5", "--out", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    cfg = _frd_config(tmp_path / "pz.yaml", tmp_path / "m" / "frf_x.csv", 1 / syn.PIEZO_FS)
    r = runner.invoke(app, ["fit", str(cfg), "--model", "modal", "--modes", "auto", "--out", str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "f" / "fit.json").read_text())
    modes = _modes(doc)
    assert len(modes) == 2, doc["candidates"]
    for (f, z, g), (tf, tz, tg) in zip(modes, syn.PIEZO_MODES, strict=True):
        assert f == pytest.approx(tf, rel=1e-3)  # acceptance: 0.1 %
        assert z == pytest.approx(tz, rel=0.05)  # 5 %
        assert g == pytest.approx(tg, rel=0.02)  # 2 %
    assert doc["distortion"] is not None
    assert doc["distortion"]["median_sigmas"] > 10
    assert "a distortion" in " ".join(r.output.split())
    flagged = [c for c in doc["candidates"] if c["modes"] > 2 and c["bic"] is not None]
    assert flagged
    assert all(c["flagged"] for c in flagged)  # every larger model has a mode the data do not hold


def test_the_rational_fit_of_a_delay_free_frf_is_a_result(tmp_path):
    num, den = syn.piezo_tf()
    Ts = 1 / syn.PIEZO_FS
    f = np.logspace(1, np.log10(9000), 400)
    b, a, _ = scipy.signal.cont2discrete((num, den), Ts, method="zoh")
    z = np.exp(2j * np.pi * f * Ts)
    write_frf(tmp_path / "nodelay.csv", f, np.polyval(np.ravel(b), z) / np.polyval(a, z), "", polar=False)
    cfg = _frd_config(tmp_path / "c.yaml", tmp_path / "nodelay.csv", Ts)
    r = runner.invoke(app, ["fit", str(cfg), "--model", "rational", "--poles", "4", "--zeros", "2", "--out",
                            str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "f" / "fit.json").read_text())
    assert doc["delay_s"]["value"] < 1e-9  # no delay in the data: the fitted one at its bound 0
    assert doc["residual_rms_db"] < 0.05
    assert (tmp_path / "f" / "fitted.yaml").is_file()


def test_the_phase_is_unwrapped_through_the_trusted_band_only_and_the_model_on_its_branch():
    rng = np.random.default_rng(0)
    f = np.logspace(0, 3, 300)
    H = np.exp(-2j * np.pi * f * 2e-3)  # a delay: -720 deg by 1 kHz
    inside = f < 200
    H_noisy = np.where(inside, H, np.exp(2j * np.pi * rng.uniform(size=f.size)))  # noise above 200 Hz
    ph = branch_phase_deg(H_noisy, inside)
    want = np.degrees(np.unwrap(np.angle(H)))
    np.testing.assert_allclose(ph[inside], want[inside], atol=1e-9)
    end = ph[inside][-1]
    assert np.all(np.abs(ph[~inside] - end) <= 180.0 + 1e-9)  # the noise on the band's last branch, not unwrapped
    model = branch_phase_deg(H * np.exp(2j * np.pi), like=want + 720.0)  # a model drawn over a measurement
    assert np.median(model - (want + 720.0)) == pytest.approx(0.0, abs=1e-9)


def test_the_fit_report_shows_the_fit_first(tmp_path):
    syn.measurement(tmp_path / "welch.csv")
    cfg = _frd_config(tmp_path / "ml.yaml", tmp_path / "welch.csv", syn.TS)
    r = runner.invoke(app, ["fit", str(cfg), "--model", "modal", "--modes", "1", "--out", str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    page = (tmp_path / "f" / "report.html").read_text()
    assert page.index('alt="frf_fit.png"') < page.index('alt="residuals.png"') < page.index('alt="correlation.png"')


def test_a_coherence_only_frf_gets_its_std_from_the_averages(tmp_path):
    """An FRF from MATLAB's tfestimate/mscohere has a coherence and no std: fit.averages gives its noise, so the
    fit's departures work; nanotune frf's own CSV says its averages in its comment and gets it read back."""
    from nanotune.io.frf import read_frf

    syn.measurement(tmp_path / "welch.csv")
    own = read_frf(tmp_path / "welch.csv")
    text = (tmp_path / "welch.csv").read_text().splitlines()
    bare = ["frequency_hz,real,imag,coherence"] + [",".join(r.split(",")[:4]) for r in text[2:]]
    (tmp_path / "matlab.csv").write_text("\n".join(bare) + "\n")
    assert read_frf(tmp_path / "matlab.csv").std is None
    got = read_frf(tmp_path / "matlab.csv").with_averages(47)
    np.testing.assert_allclose(got.std, own.std, rtol=1e-8)  # the same formula the estimator wrote
    coh = got.coherence[100]
    assert got.std[100] / abs(got.H[100]) == pytest.approx(np.sqrt((1 - coh) / (2 * 47 * coh)), rel=1e-6)
