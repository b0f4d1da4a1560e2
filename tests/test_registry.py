"""The kind registry, the command table, the one figures path and the Python API."""

import json
import subprocess
import sys
import textwrap

import pytest
from typer.testing import CliRunner

from nanotune.analysis import metrics
from nanotune.config import load_config
from nanotune.config.plant import PLANT_SPECS
from nanotune.kinds import build_controller, controller_kind, plant_kind, registered_controller_kinds
from nanotune.optimize.cost import CostFunction
from nanotune.pipeline.system import analyse, build_system
from nanotune.plant.vca import PER_SIDE_EQUIVALENT as VCA_PER_SIDE
from nanotune.runs.commands import COMMANDS

from .conftest import ROOT

runner = CliRunner()
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
SMALL = ["analysis.grid.points=300"]


def test_every_spec_has_a_kind_and_every_kind_its_traits():
    from nanotune.config.controllers import CONTROLLER_SPECS
    from nanotune.config.schema import PER_SIDE_EQUIVALENT

    kinds = registered_controller_kinds()
    assert {k.spec for k in kinds.values()} == set(CONTROLLER_SPECS)
    assert {plant_kind(s.model_fields["kind"].annotation.__args__[0]).spec for s in PLANT_SPECS} == set(PLANT_SPECS)
    assert controller_kind("lqr").measures_states
    assert controller_kind("lqg_i").tuning == "lqg_weights"
    assert not controller_kind("pid").needs_model
    assert PER_SIDE_EQUIVALENT == VCA_PER_SIDE  # the config's names and the physics' conversion agree


@pytest.mark.parametrize(("config", "name", "vary"), [
    ("pechgraber2024", "lqg_i", None), ("eielsen2011", "optimal", "k_i={value: 7.05e+9, vary: true}"),
    ("okyay2018", "lead_lag", "K_p={value: 5.6165e+6, vary: true}")])
def test_the_cost_reads_the_figures_the_budget_reports(config, name, vary):
    """The cost's terms come from the same figures as the budget's (on the grid, without refinement)."""
    cfg = load_config(ROOT / "configs" / f"{config}.yaml", SMALL + ([f"controllers.{name}.{vary}"] if vary else [])).config
    system = build_system(cfg)
    cf = CostFunction(system, cfg.controllers[name], name=name)
    v = cf.evaluate(cf.space.x0)
    a = analyse(system, build_controller(cfg.controllers[name], system.plant, system.Ts, system.sampled.continuous),
                name, refine=False, probes=False)
    assert v.ok
    # the same figures of the same curves; the cost's design (the weight-basis LQG+I designer) and its response
    # (reused evaluation points) round differently in the 11th digit
    bw = a.bandwidth_s_hz if cfg.analysis.bandwidth == "s" else a.f3db_hz
    assert v.f3db_hz == pytest.approx(bw, rel=1e-9)
    assert v.t_peak_db == pytest.approx(a.t_peak_db, rel=1e-9, abs=1e-12)
    assert v.s_peak_db == pytest.approx(a.s_peak_db, rel=1e-9, abs=1e-12)
    assert v.s_1hz == pytest.approx(a.s_1hz, rel=1e-9)
    assert v.rms_m == pytest.approx(a.budget.rms_m["total"], rel=1e-9)  # trapezoid of the same integrand
    mg = cf.margins_of(v)
    ref = metrics.margin_figures(system.f_hz, a.loop.loop)
    for k in ("modulus_margin", "disk_margin", "phase_margin_deg", "gain_margin_db"):
        assert mg[k] == pytest.approx(ref[k], rel=1e-9)


def test_the_command_table_lists_every_command_and_serves_cli_and_sweep():
    from typer.main import get_command

    from nanotune.cli import app
    from nanotune.runs.commands import SWEEPABLE

    cli = set(get_command(app).commands)
    assert set(COMMANDS) == cli  # every command of the command line, and no other
    assert set(SWEEPABLE) == {"budget", "optimize", "fit", "simulate", "robust", "export"}  # those that take a config
    for c in COMMANDS.values():
        if c.computer is not None:
            assert c.result_file == f"{c.name}.json"
    from pathlib import Path

    assert COMMANDS["budget"].default_out(Path("configs/x.yaml")) == Path("results/x")
    tuned = COMMANDS["optimize"].default_out(Path("results/stage_a_optimize/tuned.yaml"))
    assert tuned == Path("results/stage_a_optimize_tuned_optimize")


TOY = '''
"""A toy controller kind, registered in one place: a pure gain u = k (x_d - x), with a config check of its own."""
from typing import Literal

from nanotune.config.base import ParamValue, RootError, Spec, param_value
from nanotune.design.siso import siso_design
from nanotune.kinds import ControllerKind, register_controller_kind


class GainSpec(Spec):
    kind: Literal["gain"]
    k: ParamValue


def build(spec, plant, Ts, continuous):
    return siso_design([param_value(spec.k)], [1.0], plant.C.shape[0], None if continuous else Ts, "gain")


def check(name, spec, cfg):  # the kind's own check of a whole config: a gain is for a stage without integrators
    if cfg.plant.kind == "transfer_function" and cfg.plant.den and cfg.plant.den[-1] == 0:
        raise RootError(f"controllers.{name}.kind", "a pure gain leaves an integrating plant without an integrator")


register_controller_kind(ControllerKind("gain", GainSpec, build, check=check))
'''

RUN = '''
import json, sys
sys.path.insert(0, sys.argv[1])
import toy_kind  # noqa: F401 - the one place the kind is added
from typer.testing import CliRunner
from nanotune.cli import app

r = CliRunner()
out = {}
for args in (["budget", sys.argv[2], "--out", sys.argv[3] + "/b"],
             ["optimize", sys.argv[2], "--max-iter", "5", "--out", sys.argv[3] + "/o"],
             ["export", sys.argv[2], "--out", sys.argv[3] + "/e"],
             ["budget", sys.argv[2], "--set", "plant.den=[1.0, 20.0, 0.0]", "--out", sys.argv[3] + "/x"]):
    res = r.invoke(app, args)
    out[args[-1][-1]] = [res.exit_code, res.output[-400:]]
print(json.dumps(out))
'''


@pytest.mark.slow
def test_a_toy_kind_registered_in_one_place_runs_budget_optimize_export(tmp_path):
    """docs/development.md's recipe: a pure gain is one spec, one builder and one entry; nothing else changes.

    Registered in a fresh interpreter, so that the rest of the suite sees the shipped kinds only.
    """
    (tmp_path / "toy_kind.py").write_text(textwrap.dedent(TOY))
    cfg = tmp_path / "gain.yaml"
    cfg.write_text(textwrap.dedent("""
        plant: {kind: transfer_function, num: [6.28e+4], den: [1.0, 20.0, 1.0e+4]}
        sampling: {Ts: 1.0e-4}
        noise: [{name: sensor, location: position_sensor, white: 1.0e-20}]
        controllers: {k: {kind: gain, k: {value: 0.05, vary: true, min: 1.0e-3, max: 0.5}}}
        analysis: {grid: {f_min_hz: 0.1, points: 300}}
        targets: {f3db_hz: 20.0}
        """))
    res = subprocess.run([sys.executable, "-c", RUN, str(tmp_path), str(cfg), str(tmp_path)], capture_output=True,
                         text=True, check=True)
    out = json.loads(res.stdout.strip().splitlines()[-1])
    for folder in "boe":  # budget, optimize, export
        assert out[folder][0] == 0, out[folder][1]
    # its own config check: one line with the key path, exit 2
    assert out["x"][0] == 2, out["x"][1]
    assert "controllers.k.kind: a pure gain leaves an integrating plant without an integrator" in out["x"][1]
    doc = json.loads((tmp_path / "b" / "budget.json").read_text())
    assert doc["controllers"]["k"]["kind"] == "gain"
    opt = json.loads((tmp_path / "o" / "optimize.json").read_text())
    assert opt["varied"] == ["k"], opt["varied"]  # the controller's one varied parameter, by its path
    assert set(opt["parameters"]) == {"k"}
    assert 1e-3 <= opt["parameters"]["k"] <= 0.5
    ctrl = json.loads((tmp_path / "e" / "k" / "controller.json").read_text())
    assert ctrl["kind"] == "gain"
    assert ctrl["D"][0][0] == pytest.approx(0.05)  # u = k r - k x_meas: the gain itself (the start)
