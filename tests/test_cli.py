"""`nanotune budget` end to end on a small grid."""

import json

import pytest
from typer.testing import CliRunner

from nanotune.cli import app

from .conftest import PAPER

runner = CliRunner()


def test_budget_writes_results(tmp_path):
    out = tmp_path / "res"
    r = runner.invoke(app, ["budget", str(PAPER), "--set", "analysis.grid.points=400", "--out", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("budget.json", "budget.csv", "config.resolved.yaml", "provenance.json",
                 "sensitivities.png", "cumulative_psd.png", "sensitivity_complementary.png", "loop_bode.png",
                 "nyquist.png", "error_psd.png"):
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name
    b = json.loads((out / "budget.json").read_text())
    assert set(b["controllers"]) == {"lqg_i", "cc", "cc_kf"}
    c = b["controllers"]["lqg_i"]
    for key in ("stable", "f3db_hz", "t_peak_db", "s_peak_db", "s_1hz", "rms_m", "margins"):
        assert key in c
    assert set(c["rms_m"]) == {"total", "current_sensor", "external"}
    # total is the root-sum-square of uncorrelated sources (eq. 26)
    rm = c["rms_m"]
    assert abs(rm["total"] ** 2 - rm["current_sensor"] ** 2 - rm["external"] ** 2) < 1e-6 * rm["total"] ** 2
    for m in c["margins"]:
        assert m["type"] in ("phase_margin", "gain_margin")
    freqs = [m["frequency_hz"] for m in c["margins"]]
    assert freqs == sorted(freqs)
    prov = json.loads((out / "provenance.json").read_text())
    assert {"nanotune", "python", "numpy", "scipy", "control", "config_sha256"} <= set(prov)
    header = (out / "budget.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "frequency_hz"
    assert "cc.current_sensor" in header
    assert "analysis:\n  grid:\n    f_min_hz: 0.1\n    points: 400" in (out / "config.resolved.yaml").read_text()


@pytest.mark.slow
def test_budget_one_controller(tmp_path):
    out = tmp_path / "res"
    r = runner.invoke(app, ["budget", str(PAPER), "--controller", "cc", "--set", "analysis.grid.points=300",
                            "--out", str(out)])
    assert r.exit_code == 0, r.output
    b = json.loads((out / "budget.json").read_text())
    assert list(b["controllers"]) == ["cc"]


@pytest.mark.slow
def test_python_m_entry_point():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "nanotune", "--help"], capture_output=True, text=True)
    assert r.returncode == 0
    assert "budget" in r.stdout


@pytest.mark.slow
@pytest.mark.parametrize(("args", "code", "words"), [
    (["budgte", "x.yaml"], 2, "No such command 'budgte'"),
    (["budget"], 2, "Missing argument"),
    (["budget", str(PAPER), "--seed", "1"], 2, "No such option"),
    ([], 0, "Usage"),
])
def test_usage_errors_through_the_entry_point_are_one_line(args, code, words):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "nanotune", *args], capture_output=True, text=True)
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr
    assert words in r.stdout + r.stderr
    if code == 2:
        assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1


def test_every_option_has_its_flag_entry_and_the_model_takes_it():
    """Each options model's fields are exactly its command's FLAGS entries, default and description included."""
    from pydantic_core import PydanticUndefined

    from nanotune.runs.commands import COMMANDS
    from nanotune.runs.flags import FLAGS, REQUIRED
    from nanotune.runs.options import ExciteOptions, FrfOptions

    models = {name: c.options for name, c in COMMANDS.items() if c.options is not None}
    assert models["excite"] is ExciteOptions
    assert models["frf"] is FrfOptions
    assert set(FLAGS) == set(models)
    for name, model in models.items():
        assert set(model.model_fields) == set(FLAGS[name]), name
        for field, f in FLAGS[name].items():
            got = model.model_fields[field]
            assert got.description == f.description, (name, field)
            assert (got.default is PydanticUndefined) if f.default is REQUIRED else got.default == f.default


def test_the_command_line_loads_without_the_numerical_and_validation_libraries():
    """``nanotune --help`` and a usage error import neither pydantic nor numpy (they cost most of the start)."""
    import subprocess
    import sys

    code = ("import sys; import nanotune.cli.commands; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'pydantic', 'numpy', 'scipy', 'matplotlib', 'yaml'}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
