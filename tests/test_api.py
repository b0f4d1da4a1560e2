"""The Python API: its functions survive being called again, and only nanotune's errors leave it."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import nanotune as nt
from nanotune.errors import NanotuneError

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "configs" / "pechgraber2024.yaml")
MEASURED = str(ROOT / "configs" / "measured_stage.yaml")
OKYAY = str(ROOT / "configs" / "okyay2018.yaml")

#: every API function with small options; run twice in one fresh interpreter, forwards and backwards
CALLS = '''
import json, sys
import nanotune as nt
P, M = sys.argv[1], sys.argv[2]
small = "analysis.grid.points=200"
calls = {
    "fit": lambda: nt.fit(M, model="modal", modes=2),
    "optimize": lambda: nt.optimize(P, max_iter=1, set=small),
    "export": lambda: nt.export(P, controller="lqg_i", set=small),
    "simulate": lambda: nt.simulate(P, controller="lqg_i", duration=0.02, realizations=1, set=small),
    "robust": lambda: nt.robust(P, samples=2, set=small),
    "budget": lambda: nt.budget(P, set=small),
}
order = list(calls) + list(calls)[::-1]
done = []
for name in order:
    f = getattr(nt, name)
    assert callable(f) and not isinstance(f, type(nt)), f"nt.{name} is {f!r} after {done}"
    done.append((name, calls[name]().command))
print(json.dumps(done))
'''


@pytest.mark.slow
def test_every_function_runs_twice_in_one_process_in_either_order():
    # a subpackage of the same name (nanotune.fit, .optimize, .export, .simulate, .robust) imported by the
    # first call must not replace the function: a fresh interpreter, so that nothing was imported before
    res = subprocess.run([sys.executable, "-c", CALLS, PAPER, MEASURED], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    done = json.loads(res.stdout.strip().splitlines()[-1])
    assert [c for _, c in done] == [n for n, _ in done]
    assert len(done) == 12


def test_a_subpackage_import_leaves_the_function_in_place():
    import nanotune.fit  # noqa: F401 - binds nothing over the API's function
    import nanotune.optimize.solver  # noqa: F401

    assert nt.fit is nt.api.fit
    assert nt.optimize is nt.api.optimize
    from nanotune.fit import modal

    assert modal.__name__ == "nanotune.fit.modal"  # the subpackage itself is still importable


@pytest.mark.parametrize(("call", "words"), [
    (lambda: nt.run("nope", PAPER), "unknown command"),
    (lambda: nt.budget(PAPER, bogus=1), "unknown option"),
    (lambda: nt.optimize(PAPER, starts="x"), "starts"),
    (lambda: nt.optimize(PAPER, starts=0), "starts"),
    (lambda: nt.budget(PAPER, controller=5), "controller"),
    (lambda: nt.budget(PAPER, controller=["zz"]), "unknown controller"),
    (lambda: nt.export(PAPER, check="maybe"), "check"),
    (lambda: nt.simulate(PAPER, duration=-1), "duration"),
    (lambda: nt.budget(None), "expected a config file name or a mapping"),
    (lambda: nt.budget(5), "expected a config file name or a mapping"),
    (lambda: nt.budget(PAPER, set=[3]), "key.path=VALUE"),
    (lambda: nt.budget(PAPER, out=3), "expected a folder name"),
    (lambda: nt.budget("no/such/config.yaml"), "file not found"),
    (lambda: nt.load_config({"plant": 1}), "plant"),
    (lambda: nt.fit(PAPER), "no FRF measurements"),
])
def test_bad_calls_raise_nanotunes_errors(call, words):
    with pytest.raises(NanotuneError, match=words) as info:
        call()
    assert isinstance(info.value, ValueError)  # ConfigError and FitError: catchable without importing nanotune


def test_one_controller_name_may_be_a_string():
    r = nt.budget(PAPER, controller="lqg_i", set="analysis.grid.points=200")
    assert list(r.to_dict()["controllers"]) == ["lqg_i"]


def test_a_config_mapping_runs_like_its_file():
    import yaml

    data = yaml.safe_load(Path(PAPER).read_text())
    data["noise"] = [n for n in data["noise"] if "table" not in n]  # its table file is relative to configs/
    a = nt.budget(data, controller="lqg_i", set="analysis.grid.points=200").to_dict()
    assert a["controllers"]["lqg_i"]["stable"] is True


@pytest.mark.slow
def test_robust_runs_on_a_plant_with_integrators():
    # okyay2018's plant has two poles at the origin: they are its structure, not values to vary
    r = nt.robust(OKYAY, samples=3)
    doc = r.to_dict()
    assert doc["samples"] == 3
    assert not any(p.startswith(("pole0.", "pole1.")) for p in doc["parameters"])
