"""`nanotune export`: the exported controller is the analysed one, the C code compiles and matches, interop."""

import json
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.io
import scipy.signal
from typer.testing import CliRunner

from nanotune.cli import app
from nanotune.config import load_config
from nanotune.config.loader import load_data
from nanotune.export.exported import control_statespace, export_controller
from nanotune.export.interop import plant_config, plant_statespace
from nanotune.kinds import build_controller
from nanotune.pipeline.system import analyse, build_system

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "pechgraber2024.yaml"
runner = CliRunner()


def _freq(doc: dict, z: np.ndarray) -> np.ndarray:
    A, B, C, D = (np.atleast_2d(np.array(doc[k], dtype=float)) for k in "ABCD")
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(zk * np.eye(n) - A, B) + D)[0] for zk in z])


@pytest.fixture(scope="module")
def paper_export(tmp_path_factory):
    out = tmp_path_factory.mktemp("ex") / "e"
    r = runner.invoke(app, ["export", str(PAPER), "--check", "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out


def test_export_json_keys_are_the_tables(paper_export):
    from nanotune.runs.commands import COMMANDS

    doc = json.loads((paper_export / "export.json").read_text())
    assert set(doc) == set(COMMANDS["export"].result_keys)
    assert set(doc["controllers"]) == {"lqg_i", "cc", "cc_kf"}


@pytest.mark.parametrize("name", ["lqg_i", "cc", "cc_kf"])
def test_controller_json_is_the_analysed_controller_at_every_grid_point(paper_export, name):
    doc = json.loads((paper_export / name / "controller.json").read_text())
    assert doc["inputs"] == ["r", "x_meas", "i_meas"]
    assert doc["input_units"] == ["m", "m", "A"]
    assert doc["outputs"] == ["u"]
    assert doc["u_limit"] == 16.0
    cfg = load_config(PAPER, ["analysis.grid.points=400"]).config
    system = build_system(cfg)
    a = analyse(system, build_controller(cfg.controllers[name], system.plant, system.Ts), name)
    G_uy, G_ur = a.controller.freqresp(system.f_hz)
    H = _freq(doc, np.exp(2j * np.pi * system.f_hz * doc["Ts"]))
    np.testing.assert_allclose(H[:, 0], G_ur, rtol=1e-9)
    np.testing.assert_allclose(H[:, 1:], G_uy, rtol=1e-9)


@pytest.mark.parametrize("name", ["lqg_i", "cc", "cc_kf"])
def test_c_code_matches_nanotune_and_float_is_stable(paper_export, name):
    ck = json.loads((paper_export / name / "export_check.json").read_text())
    assert ck["max_rel_err_double"] <= 1e-12  # the acceptance: double within 1e-12 relative
    assert ck["stable_float"] is True
    assert ck["max_rel_err_float"] <= 1e-3
    assert ck["spectral_radius"] < 1
    assert ck["spectral_radius_float"] == pytest.approx(ck["spectral_radius"], abs=1e-6)
    for f in ("controller.json", "controller.mat", f"{name}.h", f"{name}.c"):
        assert (paper_export / name / f).is_file()
    mat = scipy.io.loadmat(paper_export / name / "controller.mat")
    doc = json.loads((paper_export / name / "controller.json").read_text())
    np.testing.assert_array_equal(mat["A"], np.array(doc["A"]))
    assert float(mat["Ts"][0, 0]) == doc["Ts"]


@pytest.mark.parametrize(("config", "name"), [("eielsen2011.yaml", "optimal"), ("antoniak_xy.yaml", "original")])
def test_single_loop_controllers_export_with_sos(tmp_path, config, name):
    out = tmp_path / "e"
    r = runner.invoke(app, ["export", str(ROOT / "configs" / config), "--controller", name, "--check",
                            "--precision", "float", "--out", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / name / "controller.json").read_text())
    assert doc["inputs"] == ["r", "x_meas"]
    w = 2 * np.pi * np.logspace(0, np.log10(0.45 / doc["Ts"]), 50) * doc["Ts"]
    H = _freq(doc, np.exp(1j * w))
    for k, col in (("r", 0), ("y", 1)):
        _, h = scipy.signal.sosfreqz(np.array(doc["sos"][k]), worN=w)
        # relative to |H|: the zeros/poles of the sections carry ~1e-6 relative error next to the integrator
        # pole at z = 1 (the conversion through zeros, poles and gain), where |H| is largest
        assert np.max(np.abs(h - H[:, col]) / np.abs(H[:, col])) < 1e-5
    assert f"typedef float nanotune_{name}_real;" in (out / name / f"{name}.h").read_text()
    assert json.loads((out / name / "export_check.json").read_text())["stable_float"] is True


def test_check_without_a_c_compiler_exits_2(tmp_path, monkeypatch):
    from nanotune.export import check as chk

    monkeypatch.setattr(chk.shutil, "which", lambda name: None)
    r = runner.invoke(app, ["export", str(PAPER), "--check", "--out", str(tmp_path / "e")])
    assert r.exit_code == 2
    assert "C compiler" in r.output
    assert not (tmp_path / "e").exists()


def test_python_control_objects_and_a_plant_config_from_lti():
    cfg = load_config(PAPER, ["analysis.grid.points=300"]).config
    system = build_system(cfg)
    ctrl = build_controller(cfg.controllers["cc"], system.plant, system.Ts)
    exp = export_controller("cc", ctrl, 16.0)
    K = control_statespace(exp)
    assert K.dt == system.Ts
    assert list(K.input_labels) == ["r", "x_meas", "i_meas"]
    f = np.array([10.0, 300.0, 3000.0])
    G_uy, G_ur = ctrl.freqresp(f)
    H = K(np.exp(2j * np.pi * f * system.Ts))
    np.testing.assert_allclose(H[0, 0], G_ur, rtol=1e-9)
    P = plant_statespace(system)
    assert list(P.output_labels) == ["x", "x_meas", "i_meas"]
    # a plant config from a python-control object: the Eielsen plant written as a transfer function
    G = control.tf([2.81], [1.0, 79.4, 2.08e7])
    data = {"plant": plant_config(G, V_s=100.0), "sampling": {"Ts": 1e-5},
            "controllers": {"p": {"kind": "damping_pi", "k_p": 1e6, "k_i": 7.05e9, "cutoff_hz": 728.0}},
            "analysis": {"domain": "continuous", "grid": {"f_max_hz": 5e4, "points": 300}}}
    loaded = load_data(data)
    s2 = build_system(loaded.config)
    ref = np.array([complex(G(2j * np.pi * fk)) for fk in s2.f_hz])
    np.testing.assert_allclose(s2.response.G[:, 0], ref, rtol=1e-9)


MIXED_MAIN = r"""
#include <stdio.h>
#include "cc.h"
#include "lqg_i.h"
int main(void) {
    nanotune_cc_state a; nanotune_lqg_i_state b; int k;
    nanotune_cc_init(&a); nanotune_lqg_i_init(&b);
    for (k = 0; k < 50; ++k) {
        nanotune_cc_real ya[NANOTUNE_CC_NY] = {1e-9 * k, 1e-3};
        nanotune_lqg_i_real yb[NANOTUNE_LQG_I_NY] = {(nanotune_lqg_i_real)(1e-9 * k), (nanotune_lqg_i_real)1e-3};
        double ua = nanotune_cc_step(&a, 1e-8, ya);
        double ub = nanotune_lqg_i_step(&b, (nanotune_lqg_i_real)1e-8, yb);
        printf("%.17g %.9g\n", ua, ub);
    }
    return 0;
}
"""

ALONE_MAIN = r"""
#include <stdio.h>
#include "NAME.h"
int main(void) {
    nanotune_NAME_state s; int k;
    nanotune_NAME_init(&s);
    for (k = 0; k < 50; ++k) {
        nanotune_NAME_real y[NANOTUNE_UP_NY] = {(nanotune_NAME_real)(1e-9 * k), (nanotune_NAME_real)1e-3};
        printf("%.17g\n", (double)nanotune_NAME_step(&s, (nanotune_NAME_real)1e-8, y));
    }
    return 0;
}
"""


@pytest.mark.slow
def test_a_double_and_a_float_export_in_one_program_give_each_ones_own_results(tmp_path):
    # the case: a double header and a float header share no type; each controller in the mixed
    # program returns exactly what it returns built alone
    import shutil
    import subprocess

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    for name, precision in (("cc", "double"), ("lqg_i", "float")):
        r = runner.invoke(app, ["export", str(PAPER), "--controller", name, "--precision", precision, "--out",
                                str(tmp_path / precision)])
        assert r.exit_code == 0, r.output
    src = {"cc": tmp_path / "double" / "cc", "lqg_i": tmp_path / "float" / "lqg_i"}

    def build(main: str, files: list[Path], exe: Path) -> list[str]:
        (exe.parent / f"{exe.name}.c").write_text(main)
        inc = sum((["-I", str(f.parent)] for f in files), [])
        subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", *inc, str(exe.parent / f"{exe.name}.c"),
                        *map(str, files), "-o", str(exe), "-lm"], check=True, capture_output=True, text=True)
        return subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split("\n")

    mixed = build(MIXED_MAIN, [src["cc"] / "cc.c", src["lqg_i"] / "lqg_i.c"], tmp_path / "mixed")
    alone = {n: build(ALONE_MAIN.replace("NAME", n).replace("UP", n.upper()), [src[n] / f"{n}.c"], tmp_path / n)
             for n in src}
    got = [ln.split() for ln in mixed if ln]
    assert len(got) == 50
    assert [g[0] for g in got] == [a for a in alone["cc"] if a]
    assert [float(g[1]) for g in got] == pytest.approx([float(a) for a in alone["lqg_i"] if a], rel=1e-6)
    assert any(abs(float(g[1])) > 1e-6 for g in got)  # not the 1e-314 of a float read as a double
    assert "typedef float nanotune_lqg_i_real;" in (src["lqg_i"] / "lqg_i.h").read_text()
