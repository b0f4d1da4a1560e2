"""Every shipped config through the CLI: budget always; robust, simulate and optimize where the config allows."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

import nanotune as nt
from nanotune.cli import app
from nanotune.config import load_config
from nanotune.kinds import missing_dependency, plant_kind
from nanotune.optimize.generic import find_params

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
runner = CliRunner()
SMALL = ["--set", "analysis.grid.points=300"]


def _ids(p):
    return p.stem


def test_there_are_shipped_configs():
    assert len(CONFIGS) >= 4


@pytest.mark.parametrize("config", CONFIGS, ids=_ids)
def test_budget(config, tmp_path):
    """The CLI's budget of every shipped config, and nanotune.budget(PATH).to_dict() is its budget.json."""
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(config), "--out", str(out), *SMALL])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "budget.json").read_text())
    assert doc["schema_version"] == 1
    cfg = load_config(config).config
    # without an optional extra (slycot for mixsyn) its controllers are left out with a note
    assert set(doc["controllers"]) == {n for n, c in cfg.controllers.items() if missing_dependency(c) is None}
    assert (out / ".nanotune-results").is_file()
    # the Python API gives the same document, and writes nothing
    api = nt.budget(config, set=[SMALL[1]])
    assert api.to_dict() == doc
    assert api.folder is None
    assert type(api.plot_cumulative()).__name__ == "Figure"


@pytest.mark.slow
@pytest.mark.parametrize("config", CONFIGS, ids=_ids)
def test_robust_simulate_optimize_where_allowed(config, tmp_path):
    cfg = load_config(config).config
    model = plant_kind(cfg.plant).has_model
    if cfg.plant.values():
        r = runner.invoke(app, ["robust", str(config), "--samples", "3", "--min-stable", "0", "--out", str(tmp_path / "r"),
                                *SMALL])
        assert r.exit_code == 0, r.output
        assert json.loads((tmp_path / "r" / "robust.json").read_text())["samples"] == 3
    if not model:  # a measured plant: its controllers on each of its files, side by side
        files = [str(config.parent / f) for f in cfg.plant.paths]
        r = runner.invoke(app, ["robust", str(config), *sum((["--frd", f] for f in files), []), "--out",
                                str(tmp_path / "r")])
        assert r.exit_code == 0, r.output
        assert json.loads((tmp_path / "r" / "robust.json").read_text())["samples"] == len(files)
    simulable = (model and cfg.analysis.domain != "continuous" and getattr(cfg.plant, "Ts", None) is None
                 and all(n.location != "reference" for n in cfg.noise))
    if simulable:
        first = next(iter(cfg.controllers))
        r = runner.invoke(app, ["simulate", str(config), "--controller", first, "--duration", "0.05",
                                "--realizations", "2", "--out", str(tmp_path / "s"), *SMALL])
        assert r.exit_code == 0, r.output
        assert first in json.loads((tmp_path / "s" / "simulate.json").read_text())["controllers"]
    r = runner.invoke(app, ["optimize", str(config), "--max-iter", "2", "--out", str(tmp_path / "o"), *SMALL])
    tunable = any(c.kind == "lqg_i" or any(p.vary for _, p in find_params(c)) for c in cfg.controllers.values())
    if tunable:
        assert r.exit_code == 0, r.output
        assert json.loads((tmp_path / "o" / "optimize.json").read_text())["nit"] <= 2
    else:  # nothing to tune: a one-line error, exit 2
        assert r.exit_code == 2
        assert "no controller to optimise" in r.output
