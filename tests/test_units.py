"""Units a user gets wrong: the config's position unit in every label, no silent 1 nm target for an angle,
a noise source that looks like a unit slip flagged, one bandwidth definition per table."""

import json
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.config.units import Units

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

#: a rotary stage: a double integrator with an amplifier pole, in rad per V; 1 nrad/sqrt(Hz) of encoder noise
ROTARY = textwrap.dedent("""
    plant:
      kind: transfer_function
      zeros: []
      poles: [0.0, 0.0, -2000.0]
      gain: 2000.0
    sampling: {Ts: 1.0e-4}
    noise:
      - {name: encoder, location: position_sensor, white: 1.0e-18}
    controllers:
      pd: {kind: pid, k_p: {value: 400.0, vary: true, min: 10.0, max: 1.0e+4}, k_d: 40.0, T_f: 1.0e-3}
    analysis: {grid: {f_min_hz: 0.1, points: 400}}
    targets: {f3db_hz: 10.0}
    units: {position: rad}
    """)


def test_units_scale_and_labels():
    u = Units("um", "V")
    assert (u.small, u.small_scale, u.psd) == ("nm", pytest.approx(1e3), "µm²/Hz")
    assert u.default_rms_limit == pytest.approx(1e-3)  # 1 nm in um
    a = Units("mrad", "N")
    assert (a.small, a.small_scale, a.default_rms_limit) == ("nrad", pytest.approx(1e6), None)
    assert a.translate("m^2/Hz") == "mrad^2/Hz"
    assert a.translate("m/V") == "mrad/N"


def test_an_angle_has_no_default_rms_target_and_a_length_in_um_has_1_nm():
    rot = load_config_text(ROTARY)
    assert rot.targets.x_rms_max_m is None
    assert rot.targets.rms_weight is None
    um = load_config_text(ROTARY.replace("position: rad", "position: um"))
    assert um.targets.x_rms_max_m == pytest.approx(1e-3)  # 1 nm, in um
    m = load_config_text(ROTARY.replace("units: {position: rad}\n", ""))
    assert m.targets.x_rms_max_m == pytest.approx(1e-9)
    given = load_config_text(ROTARY.replace("targets: {f3db_hz: 10.0}", "targets: {f3db_hz: 10.0, x_rms_max_m: 2.0e-7}"))
    assert given.targets.x_rms_max_m == pytest.approx(2e-7)
    assert given.targets.rms_weight == pytest.approx(2e-7)  # normalised by the limit itself


def load_config_text(text: str):
    from nanotune.config.loader import load_data
    from nanotune.config.yamlio import parse_yaml

    data, marks = parse_yaml(text, "<t>")
    return load_data(data, "<t>", marks).config


def test_a_rotary_stage_is_labelled_in_rad_everywhere(tmp_path):
    cfg = tmp_path / "rot.yaml"
    cfg.write_text(ROTARY)
    r = runner.invoke(app, ["budget", str(cfg), "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert "encoder [nrad]" in r.output
    assert "[nm]" not in r.output
    doc = json.loads((tmp_path / "b" / "budget.json").read_text())
    assert doc["units"]["position"] == "rad"
    assert doc["units"]["rms_m"] == "rad"  # the key keeps its suffix; the value says what it is in
    page = (tmp_path / "b" / "report.html").read_text()
    assert "nrad" in page
    r = runner.invoke(app, ["optimize", str(cfg), "--max-iter", "3", "--out", str(tmp_path / "o")])
    assert r.exit_code in (0, 1), r.output
    opt = json.loads((tmp_path / "o" / "optimize.json").read_text())
    assert "x_rms_max_m" not in [t["name"] for t in opt["targets"]]  # no silent 1 nm target on an angle
    assert opt["terms"]["e2"] == 0.0
    assert "rms [nrad]" in r.output


def test_a_noise_source_typed_as_rms_is_flagged(tmp_path):
    # 0.2 nm rms typed where a PSD belongs: 2e-10 m^2/Hz, 5e10 times the intended 4e-21
    text = (ROOT / "configs" / "eielsen2011.yaml").read_text().replace(
        "    description: ASSUMED capacitive-gauge noise floor; the paper gives no number.",
        "    description: ASSUMED capacitive-gauge noise floor; the paper gives no number.\n"
        "  - {name: dac, location: input_voltage, white: 1.0e-12}\n"
        "  - {name: typo, location: output_disturbance, white: 2.0e-10}")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(text + "\nunits: {range: 1.0e-5}\n")
    r = runner.invoke(app, ["budget", str(cfg), "--controller", "optimal", "--set", "analysis.grid.points=300",
                            "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    flat = " ".join(r.output.split())
    assert "'typo' gives" in flat
    assert "x the error of all other sources together" in flat
    assert "PSD is in m²/Hz" in flat
    assert "more than the stage's range of 1e-05 m" in flat


def test_the_feedforward_note_is_not_printed_for_an_error_feedback_loop(tmp_path):
    from nanotune.pipeline.system import analyse_config, build_system
    from nanotune.runs.budget import margin_warnings

    system = build_system(load_config(ROOT / "configs" / "pechgraber2024.yaml").config, 300)
    analyses = analyse_config(system)
    forged = []
    for a in analyses:  # every loop with |T|'s bandwidth 3x |S|'s: only a 2-DOF one has a reference feedforward
        import dataclasses

        forged.append(dataclasses.replace(a, bandwidth_s_hz=a.f3db_hz / 4))
    notes = [m for m in margin_warnings(forged) if "feedforward" in m]
    names = {a.name for a in forged if not a.controller.error_feedback}
    assert {m.split(": ")[1] for m in notes} == names
    assert "cc" not in names  # the cascade acts on the error only


def test_one_bandwidth_definition_in_each_optimize_table_and_document(tmp_path):
    cfg = ROOT / "configs" / "eielsen2011.yaml"  # analysis.bandwidth: s
    text = cfg.read_text().replace("    k_p: 1.0e+6                     # V/m\n",
                                   "    k_p: {value: 1.0e+6, vary: true, min: 1.0e+5, max: 1.0e+7}\n", 1)
    p = tmp_path / "e.yaml"
    p.write_text(text)
    r = runner.invoke(app, ["optimize", str(p), "--controller", "optimal", "--max-iter", "2", "--set",
                            "analysis.grid.points=300", "--out", str(tmp_path / "o")])
    assert r.exit_code in (0, 1), r.output
    assert "f3dB |S| [Hz]" in r.output
    assert "f3dB [Hz]" not in r.output
    opt = json.loads((tmp_path / "o" / "optimize.json").read_text())
    t0 = next(t for t in opt["targets"] if t["name"] == "f3db_hz")
    assert t0["definition"] == "|S| -3 dB"
    assert t0["value"] == pytest.approx(opt["bandwidth_hz"], rel=1e-12)
    assert opt["bandwidth_definition"] == "s"


def test_an_frf_in_another_unit_or_sign_than_the_model_is_flagged(tmp_path):
    from nanotune.io.frf import read_frf, write_frf

    f = read_frf(ROOT / "configs" / "data" / "measured_stage_unloaded.csv")
    write_frf(tmp_path / "um.csv", f.f_hz, f.H * 1e6, "", f.coherence, f.std, polar=False)
    write_frf(tmp_path / "inverted.csv", f.f_hz, -f.H, "", f.coherence, f.std, polar=False)
    args = sum((["--frd", str(p)] for p in (tmp_path / "um.csv", tmp_path / "inverted.csv",
                                             ROOT / "configs" / "data" / "measured_stage_unloaded.csv")), [])
    r = runner.invoke(app, ["robust", str(ROOT / "configs" / "measured_stage_model.yaml"), *args, "--min-stable", "0",
                            "--out", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output
    flat = " ".join(r.output.split())
    assert "um.csv is 1e+06 times the model" in flat
    assert "inverted.csv has the opposite sign of the model" in flat
    assert "measured_stage_unloaded.csv is" not in flat
    assert "measured_stage_unloaded.csv has" not in flat


def test_a_fit_of_an_frf_in_another_unit_than_the_config_says_so(tmp_path):
    from nanotune.io.frf import read_frf, write_frf

    ref = ROOT / "tests" / "references"
    f = read_frf(ref / "frf_position.csv")
    write_frf(tmp_path / "pos_um.csv", f.f_hz, f.H * 1e6, "", polar=False)
    r = runner.invoke(app, ["fit", str(ROOT / "configs" / "pechgraber2024.yaml"), "--current",
                            str(ref / "frf_current.csv"), "--position", str(tmp_path / "pos_um.csv"), "--out",
                            str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    flat = " ".join(r.output.split())
    assert "pos_um.csv is" in flat
    assert "times the config's plant" in flat
    assert "frf_current.csv is" not in flat
