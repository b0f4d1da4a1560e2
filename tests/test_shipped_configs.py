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
from nanotune.runs.commands import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
runner = CliRunner()
SMALL = ["--set", "analysis.grid.points=300"]


def _ids(p):
    return p.stem


def test_there_are_shipped_configs():
    assert len(CONFIGS) >= 4


def _keys_accepted(command: str, doc: dict) -> None:
    """Every key of a command's document is one a sweep requirement may name (the table's, from the builders)."""
    cmd = COMMANDS[command]
    got = {k for c in doc["controllers"].values() for k in c} if cmd.per_controller else set(doc)
    assert got <= set(cmd.result_keys), (command, sorted(got - set(cmd.result_keys)))


@pytest.mark.parametrize("config", CONFIGS, ids=_ids)
def test_budget(config, tmp_path):
    """The CLI's budget of every shipped config, and nanotune.budget(PATH).to_dict() is its budget.json."""
    out = tmp_path / "b"
    r = runner.invoke(app, ["budget", str(config), "--out", str(out), *SMALL])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "budget.json").read_text())
    assert doc["schema_version"] == 1
    _keys_accepted("budget", doc)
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
    # robust on every config: drawn plants on a model, each of its files on a measured plant
    r = runner.invoke(app, ["robust", str(config), "--samples", "3", "--min-stable", "0", "--out", str(tmp_path / "r"),
                            *SMALL])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "r" / "robust.json").read_text())
    assert doc["samples"] == (3 if model else len(cfg.plant.paths))
    _keys_accepted("robust", doc)
    if not model:  # the same files named with --frd: the same comparison
        files = [str(config.parent / f) for f in cfg.plant.paths]
        r = runner.invoke(app, ["robust", str(config), *sum((["--frd", f] for f in files), []), "--out",
                                str(tmp_path / "r2")])
        assert r.exit_code == 0, r.output
        assert json.loads((tmp_path / "r2" / "robust.json").read_text())["measured"] == doc["measured"]
    simulable = (model and cfg.analysis.domain != "continuous" and getattr(cfg.plant, "Ts", None) is None
                 and all(n.location != "reference" for n in cfg.noise))
    if simulable:
        first = next(iter(cfg.controllers))
        r = runner.invoke(app, ["simulate", str(config), "--controller", first, "--duration", "0.05",
                                "--realizations", "2", "--out", str(tmp_path / "s"), *SMALL])
        assert r.exit_code == 0, r.output
        doc = json.loads((tmp_path / "s" / "simulate.json").read_text())
        assert first in doc["controllers"]
        _keys_accepted("simulate", doc)
    r = runner.invoke(app, ["optimize", str(config), "--max-iter", "2", "--out", str(tmp_path / "o"), *SMALL])
    tunable = any(c.kind == "lqg_i" or any(p.vary for _, p in find_params(c)) for c in cfg.controllers.values())
    if tunable:
        assert r.exit_code == 0, r.output
        doc = json.loads((tmp_path / "o" / "optimize.json").read_text())
        assert doc["nit"] <= 2
        _keys_accepted("optimize", doc)
    else:  # nothing to tune: a one-line error, exit 2
        assert r.exit_code == 2
        assert "no controller to optimise" in r.output


def _has_fit(cfg) -> bool:
    return (cfg.fit is not None and bool(cfg.fit.measurements)) or cfg.plant.kind == "frd"


@pytest.mark.slow
@pytest.mark.parametrize("config", CONFIGS, ids=_ids)
def test_every_written_config_runs_from_where_it_is_written(config, tmp_path, monkeypatch):
    """config.resolved.yaml, tuned.yaml and fitted.yaml name the config's files from their own folder.

    The run's working directory is neither the config's folder nor the results' parent, so a file name
    still relative to the original config (or to the working directory) is not found.
    """
    cfg = load_config(config).config
    monkeypatch.chdir(tmp_path)
    written = []
    r = runner.invoke(app, ["budget", str(config), "--out", "deep/b", *SMALL])
    assert r.exit_code == 0, r.output
    written.append(tmp_path / "deep" / "b" / "config.resolved.yaml")
    if any(c.kind == "lqg_i" or any(p.vary for _, p in find_params(c)) for c in cfg.controllers.values()):
        r = runner.invoke(app, ["optimize", str(config), "--max-iter", "1", "--out", "deep/o", *SMALL])
        assert r.exit_code in (0, 1), r.output
        written.append(tmp_path / "deep" / "o" / "tuned.yaml")
    if _has_fit(cfg):
        args = ["--model", "modal", "--modes", "2"] if cfg.plant.kind in ("frd", "modal") else []
        r = runner.invoke(app, ["fit", str(config), *args, "--out", "deep/f"])
        assert r.exit_code in (0, 1), r.output
        written.append(tmp_path / "deep" / "f" / "fitted.yaml")
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    for i, w in enumerate(written):
        assert w.is_file(), w
        r = runner.invoke(app, ["budget", str(w), "--out", f"b{i}", *SMALL])
        assert r.exit_code in (0, 1), f"{w.name}: {r.output}"
        r = runner.invoke(app, ["export", str(w), "--check", "--out", f"e{i}", *SMALL])
        assert r.exit_code in (0, 1), f"{w.name}: {r.output}"
        assert "error" not in r.output.lower().split("\n")[-2:], r.output
