"""Loop-shaping controllers: the blocks against their closed forms, the exact gradient, and the tuning on measured FRFs.

The measured-FRF acceptance runs the whole path from the CLI on a synthetic motor-load stage measured
as a periodic excitation in closed loop measures it (tests/synthetic.py: 0.4 Hz lines, 1 % noise, the
error growing at both ends): ``init frd`` -> ``optimize`` -> ``export``, and compares the design with
the same structure tuned on the true plants.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
import yaml
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config.loader import load_config, load_data
from nanotune.design.loopshape import BlockDef, LoopShape, block_response, digital_zpk, make_block
from nanotune.design.shapegrad import derivatives
from nanotune.export.exported import as_discrete_controller, export_controller
from nanotune.io.frf import write_frf
from nanotune.kinds import build_controller
from nanotune.optimize.cost import CostFunction
from nanotune.optimize.measured import MeasuredCost
from nanotune.pipeline.system import analyse_files, build_system
from nanotune.plant.statespace import freqresp_matrices

from . import synthetic as syn

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
TS = 1.0 / 4000.0
F = np.geomspace(0.05, 0.45 / TS, 2000)  # below 0.9 x Nyquist: the low-pass's zeros at z = -1 stay away
BLOCKS = (BlockDef("gain", {"k": 2.0e3}), BlockDef("integrator", {"f_hz": 1.6}),
          BlockDef("lead_lag", {"f_hz": 8.0, "phase_deg": 50.0}),
          BlockDef("notch", {"f_hz": 60.0, "depth_db": 30.0, "width_hz": 20.0}),
          BlockDef("notch", {"f_zero_hz": 300.0, "f_pole_hz": 320.0, "zeta_zero": 0.01, "zeta_pole": 0.2}),
          BlockDef("second_order", {"f_zero_hz": 150.0, "zeta_zero": 0.3, "f_pole_hz": 140.0, "zeta_pole": 0.1}),
          BlockDef("low_pass", {"f_hz": 400.0, "zeta": 0.6}), BlockDef("low_pass", {"f_hz": 900.0}, order=1),
          BlockDef("transfer_function", num=(1.0, 300.0), den=(1.0, 600.0)))


def _with(defs, method):
    return tuple(BlockDef(d.type, d.values, d.order, method, d.prewarp, d.num, d.den) for d in defs)


def _analog(d: BlockDef, f):
    """The block's continuous response from its textbook formula (not nanotune's factors)."""
    s = 2j * np.pi * np.asarray(f)
    v = d.values
    if d.type == "gain":
        return np.full(s.shape, v["k"], dtype=complex)
    if d.type == "integrator":
        return (s + 2 * np.pi * v["f_hz"]) / s
    if d.type == "lead_lag":
        a = (1 + np.sin(np.radians(v["phase_deg"]))) / (1 - np.sin(np.radians(v["phase_deg"])))
        wz, wp = 2 * np.pi * v["f_hz"] / np.sqrt(a), 2 * np.pi * v["f_hz"] * np.sqrt(a)
        return (s / wz + 1) / (s / wp + 1)
    if d.type in ("notch", "second_order"):
        if "f_hz" in v:
            fz = fp = v["f_hz"]
            zp = v["width_hz"] / (2 * fp)
            zz = zp * 10 ** (-v["depth_db"] / 20)
        else:
            fz, fp, zz, zp = v["f_zero_hz"], v["f_pole_hz"], v["zeta_zero"], v["zeta_pole"]
        wz, wp = 2 * np.pi * fz, 2 * np.pi * fp
        return (s**2 + 2 * zz * wz * s + wz**2) / (s**2 + 2 * zp * wp * s + wp**2) * wp**2 / wz**2
    if d.type == "low_pass":
        w = 2 * np.pi * v["f_hz"]
        return w / (s + w) if d.order == 1 else w**2 / (s**2 + 2 * v.get("zeta", 2**-0.5) * w * s + w**2)
    return np.polyval(d.num, s) / np.polyval(d.den, s)


def test_tustin_blocks_are_their_continuous_forms_at_the_warped_frequency():
    # Tustin s = c (z - 1)/(z + 1), c = w_p / tan(w_p Ts/2): the block at f is the continuous one at
    # f_a = c tan(2 pi f Ts/2)/(2 pi), exactly; at the prewarp frequency f_a = f
    for d in BLOCKS:
        b = make_block(d, TS)
        c = b.warp_w / np.tan(b.warp_w * TS / 2) if b.warp_w is not None else 2 / TS
        fa = c * np.tan(np.pi * F * TS) / (2 * np.pi)
        got = block_response(b, F, TS)
        assert np.allclose(got, _analog(d, fa), rtol=1e-11, atol=0), d.type  # two evaluations of one rational
    notch = make_block(BlockDef("notch", {"f_hz": 60.0, "depth_db": 30.0, "width_hz": 6.0}), TS)
    assert abs(block_response(notch, np.array([60.0]), TS)[0] - 10 ** (-30 / 20)) < 1e-12  # depth exact at 60 Hz
    lead = make_block(BLOCKS[2], TS)
    assert np.degrees(np.angle(block_response(lead, np.array([8.0]), TS)[0])) == pytest.approx(50.0, abs=1e-9)


def test_an_integrator_sits_at_z_1_exactly_and_matched_poles_at_e_sT():
    dz, dp, _ = digital_zpk(make_block(BlockDef("integrator", {"f_hz": 1.6}), TS), TS)
    assert dp.tolist() == [0j]  # z - 1 = 0: no 1 + 2e-6 for the Nyquist count to misread
    lp = BlockDef("low_pass", {"f_hz": 400.0, "zeta": 0.6}, method="matched")
    _, dp, _ = digital_zpk(make_block(lp, TS), TS)
    w = 2 * np.pi * 400.0
    s = w * (-0.6 + 1j * np.sqrt(1 - 0.36))
    assert np.sort_complex(dp + 1) == pytest.approx(np.sort_complex(np.exp(np.array([s, s.conjugate()]) * TS)),
                                                     rel=1e-13)
    assert abs(block_response(make_block(lp, TS), np.array([0.0]), TS)[0] - 1) < 1e-12  # the DC gain matched


def test_a_zoh_block_is_scipys_zero_order_hold():
    d = BlockDef("low_pass", {"f_hz": 400.0, "zeta": 0.6}, method="zoh")
    w = 2 * np.pi * 400.0
    b, a, _ = scipy.signal.cont2discrete(([w**2], [1, 1.2 * w, w**2]), TS, method="zoh")
    z = np.exp(2j * np.pi * F * TS)
    assert np.allclose(block_response(make_block(d, TS), F, TS), np.polyval(np.ravel(b), z) / np.polyval(a, z),
                       rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["tustin", "matched", "zoh"])
def test_the_realisation_and_the_sections_are_the_blocks_product(method):
    shape = LoopShape(_with(BLOCKS, method), TS)
    C = shape.response(F)
    z = np.exp(2j * np.pi * F * TS)
    A, B, Cm, D = shape.realization()
    H = freqresp_matrices(A, B, Cm, D, z)[:, 0, 0]
    sos = shape.sos()
    Hs = np.prod([(r[0] + r[1] / z + r[2] / z**2) / (r[3] + r[4] / z + r[5] / z**2) for r in sos], axis=0)
    assert np.max(np.abs(H / C - 1)) < 1e-9  # the sections in z - 1, balanced: rounding only
    assert np.max(np.abs(Hs / C - 1)) < 1e-9


@pytest.mark.parametrize("method", ["tustin", "matched", "zoh"])
def test_the_gradient_of_every_block_parameter_is_its_central_difference(method):
    defs = _with(BLOCKS[:8], method)
    wanted = [(i, k) for i, d in enumerate(defs) for k in d.values]
    got = derivatives(defs, TS, F, wanted)
    for (i, k), dC in zip(wanted, got, strict=True):
        v = defs[i].values[k]
        h = 1e-5 * abs(v)

        def C(x, i=i, k=k):
            dd = list(defs)
            dd[i] = BlockDef(defs[i].type, {**defs[i].values, k: x}, defs[i].order, method, defs[i].prewarp)
            return LoopShape(tuple(dd), TS).response(F)

        fd = (C(v + h) - C(v - h)) / (2 * h)
        assert np.max(np.abs(dC - fd)) <= 1e-6 * np.max(np.abs(fd)), (i, k)  # FD's own error at h = 1e-5 v


def _motor_load(tmp_path, files=(58.2, 60.0, 61.8)):
    out = []
    for i, fm in enumerate(files):
        out.append(syn.periodic_measurement(tmp_path / f"stage_{i}.csv", fm, seed=20 + i))
    return out


def test_a_loop_shape_reads_its_blocks_from_a_file_and_refuses_bad_ones(tmp_path):
    (tmp_path / "blocks.json").write_text(json.dumps({"blocks": [{"type": "gain", "k": 5.0},
                                                                 {"type": "integrator", "f_hz": 2.0}]}))
    raw = {"plant": {"kind": "transfer_function", "num": [1.0], "den": [1.0, 0.0, 0.0]}, "sampling": {"Ts": TS},
           "controllers": {"c": {"kind": "loop_shaping", "file": "blocks.json"}}}
    cfg = load_data(raw, base=tmp_path).config
    assert [b.type for b in cfg.controllers["c"].blocks] == ["gain", "integrator"]
    cases = {"notch without a depth": ({"type": "notch", "f_hz": 60.0, "width_hz": 5.0}, "depth_db or zeta_zero"),
             "both forms of a lead": ({"type": "lead_lag", "f_hz": 8.0, "phase_deg": 40.0, "f_zero_hz": 3.0},
                                      "f_zero_hz and f_pole_hz, or f_hz and phase_deg"),
             "a negative frequency": ({"type": "integrator", "f_hz": -1.0}, "positive"),
             "an unknown block": ({"type": "pid", "k": 1.0}, "unknown type 'pid'")}
    for what, (block, expected) in cases.items():
        (tmp_path / "c.yaml").write_text(yaml.safe_dump({**raw, "controllers": {"c": {"kind": "loop_shaping",
                                                                                       "blocks": [block]}}}))
        r = runner.invoke(app, ["budget", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "o")])
        assert r.exit_code == 2, what
        assert expected in r.output, what
        assert "controllers.c.blocks.0" in r.output, what
        assert "Traceback" not in r.output, what


def test_the_measured_cost_gradient_and_jacobian_are_their_central_differences(tmp_path):
    files = _motor_load(tmp_path)
    r = runner.invoke(app, ["init", "frd", *sum((["--frd", str(f)] for f in files), []), "--crossover-hz", "8",
                            "--out", str(tmp_path / "c.yaml")])
    assert r.exit_code == 0, r.output
    cfg = load_config(tmp_path / "c.yaml").config
    cf = MeasuredCost(build_system(cfg), cfg.controllers["loop_shaping"])
    x = cf.space.x0
    v = cf.evaluate(x, grad=True)
    assert v.ok
    assert v.g.size == 3 * 5 + 1  # five limits on each of three files, and the Nyquist verdict
    g, J = np.zeros(x.size), np.zeros((v.g.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = 1e-6
        a, b = cf.evaluate(x + e), cf.evaluate(x - e)
        g[i], J[:, i] = (a.cost - b.cost) / 2e-6, (a.g - b.g) / 2e-6
    assert np.max(np.abs(v.grad - g)) <= 1e-5 * np.max(np.abs(g))  # dL/dtheta = P dC/dtheta, exact
    assert np.max(np.abs(v.jac - J)) <= 1e-4  # each constraint's slope (residuals of order 1)


def test_a_loop_shape_tuned_on_a_model_meets_its_crossover_and_notch_constraints():
    raw = {"plant": syn.truth_plant(60.0), "sampling": {"Ts": TS},
           "controllers": {"c": {"kind": "loop_shaping", "blocks": [
               {"type": "gain", "k": {"value": 700.0, "min": 100.0, "max": 5000.0}},
               {"type": "integrator", "f_hz": 1.6},
               {"type": "lead_lag", "f_hz": {"value": 10.0, "min": 3.0, "max": 30.0}, "phase_deg": 60.0},
               {"type": "notch", "f_hz": 60.0, "depth_db": {"value": 30.0, "min": 3.0, "max": 60.0},
                "width_hz": {"value": 60.0, "min": 10.0, "max": 120.0}}]}},
           "analysis": {"grid": {"f_min_hz": 0.1, "points": 800}},
           "targets": {"f3db_hz": None, "x_rms_max_m": None, "crossover_hz": {"limit": 8.0, "hard": True},
                       "modulus_margin_min": 0.5, "notch_depth_db_max": -10.0}}
    cfg = load_data(raw).config
    cf = CostFunction(build_system(cfg), cfg.controllers["c"])
    x = cf.space.x0
    v = cf.evaluate(x, grad=True)
    assert cf.constraints.names[:3] == ("modulus_margin", "crossover_hz", "notch_depth_db")
    J = np.zeros((v.g.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = 1e-6
        J[:, i] = (cf.evaluate(x + e).g - cf.evaluate(x - e).g) / 2e-6
    assert np.max(np.abs(v.jac - J)) <= 1e-4


def _targets(doc):
    return {t["name"]: t for t in doc["targets"]}


@pytest.mark.slow
def test_tuned_on_three_measured_frfs_it_holds_on_each_and_matches_the_true_plants(tmp_path):
    """The issue's acceptance: init frd -> optimize -> export on three FRFs (the mode at -3, 0, +3 %)."""
    files = _motor_load(tmp_path)
    r = runner.invoke(app, ["init", "frd", *sum((["--frd", str(f)] for f in files), []), "--crossover-hz", "8",
                            "--out", str(tmp_path / "stage.yaml")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["optimize", str(tmp_path / "stage.yaml"), "--starts", "8", "--workers", "2",
                            "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "o" / "optimize.json").read_text())
    assert doc["success"], doc["targets"]
    per = _targets(doc)["nyquist_stability"]["files"]
    assert sorted(per) == ["stage_0.csv", "stage_1.csv", "stage_2.csv"]
    budget = json.loads((tmp_path / "o" / "budget.json").read_text())["controllers"]["loop_shaping"]
    for name, m in budget["measurements"].items():  # every FRF on its own, as the issue lists them
        assert m["stability"]["verdict"] == "stable", name
        assert m["crossover_hz"] >= 8.0, name
        assert m["modulus_margin"] >= 0.6, name
        assert m["phase_margin_deg"] >= 35.0, name
    assert _targets(doc)["notch_depth_db_max"]["value"] <= -10.0  # |L| at every file's resonance
    # the same structure, the same start, tuned on the true plants (their exact responses, 0.05 Hz lines)
    f = np.arange(0.4, 200.0, 0.05)
    true = [tmp_path / f"true_{i}.csv" for i in range(3)]
    for p, fm in zip(true, (58.2, 60.0, 61.8), strict=True):
        write_frf(p, f, syn.sampled_response(f, fm), "exact sampled at 4000 Hz", None, None, polar=False)
    raw = yaml.safe_load((tmp_path / "stage.yaml").read_text())
    raw["plant"]["files"] = [p.name for p in true]
    (tmp_path / "true.yaml").write_text(yaml.safe_dump(raw))
    r = runner.invoke(app, ["optimize", str(tmp_path / "true.yaml"), "--starts", "8", "--workers", "2",
                            "--out", str(tmp_path / "t")])
    assert r.exit_code == 0, r.output
    ref = _targets(json.loads((tmp_path / "t" / "optimize.json").read_text()))
    got = _targets(doc)
    # the tolerances: 1 % noise and 0.4 Hz lines against the exact, resolved truth
    assert got["crossover_hz"]["value"] == pytest.approx(ref["crossover_hz"]["value"], rel=0.03)
    assert got["modulus_margin_min"]["value"] == pytest.approx(ref["modulus_margin_min"]["value"], abs=0.02)
    # export of the tuned config: the sections are the controller, in double and in float
    r = runner.invoke(app, ["export", str(tmp_path / "o" / "tuned.yaml"), "--out", str(tmp_path / "e")])
    assert r.exit_code == 0, r.output
    exported = json.loads((tmp_path / "e" / "loop_shaping" / "controller.json").read_text())
    cfg = load_config(tmp_path / "o" / "tuned.yaml").config
    system = build_system(cfg)
    ctrl = build_controller(cfg.controllers["loop_shaping"], system.plant, system.Ts)
    fz = np.geomspace(0.1, 1800.0, 3000)
    z = np.exp(2j * np.pi * fz * system.Ts)
    C = -ctrl.freqresp(fz)[0][:, 0]
    sections = np.prod([(r[0] + r[1] / z + r[2] / z**2) / (r[3] + r[4] / z + r[5] / z**2) for r in exported["sos"]["y"]],
                       axis=0)
    assert np.max(np.abs(-sections / C - 1)) < 1e-9
    exp = export_controller("loop_shaping", ctrl, None)
    double = analyse_files(system, ctrl, "double")
    for dtype in (np.float64, np.float32):  # the exported realisation rounded as the C code stores it
        rounded = as_discrete_controller(exp, dtype)
        assert np.max(np.abs(np.linalg.eigvals(rounded.A))) <= 1.0 + 1e-12  # the integrator on the circle, none out
        a = analyse_files(system, rounded, str(dtype))
        assert a.stable
        assert a.modulus_margin == pytest.approx(double.modulus_margin, abs=1e-3)


def test_the_shipped_measured_stage_loop_shape_holds_on_both_files(tmp_path):
    r = runner.invoke(app, ["budget", str(ROOT / "configs" / "measured_stage.yaml"), "--controller", "loop_shaping",
                            "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "b" / "budget.json").read_text())["controllers"]["loop_shaping"]
    assert set(doc["measurements"]) == {"measured_stage_unloaded.csv", "measured_stage_loaded.csv"}
    for name, m in doc["measurements"].items():  # the issue: gain margin >= 6 dB, modulus margin >= 0.5 on both
        assert m["stable"], name
        assert m["gain_margin_db"] >= 6.0, name
        assert m["modulus_margin"] >= 0.5, name
    r = runner.invoke(app, ["describe", str(ROOT / "configs" / "measured_stage.yaml")], env={"COLUMNS": "200"})
    assert r.exit_code == 0
    assert "730.6 Hz" in r.output  # the notch's frequency, as written
    assert "integrator" in r.output
