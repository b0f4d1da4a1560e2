"""CHANGE DETECTOR: budget figures of every shipped config against tests/references/golden/ (1e-6 relative).

Figures of a design found by an iterative solver are compared at that solver's accuracy instead
(:data:`SOLVER_REL`), with the reason beside it.

These numbers are nanotune's own output, frozen by tests/references/golden/make_golden.py; they prove
nothing about correctness (the paper tests do that) but fail on any unintended change, e.g. a 1 %
regression. Regenerate with the script on purpose and say why in the commit message.
"""

import json
import math
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "references" / "golden"
sys.path.insert(0, str(GOLDEN))
from make_golden import figures  # noqa: E402

from nanotune.config import load_config  # noqa: E402
from nanotune.kinds import missing_dependency  # noqa: E402

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


#: relative tolerance of the figures of a controller kind whose design is an iteration, not a closed form.
#: mixsyn: SB10AD's gamma search stops where its closed-loop stability test flips, which depends on the
#: BLAS's rounding: gamma_opt moved by 1.5e-7 between 1 and 2 OpenBLAS threads, and the figures of the
#: central controller at 1.01 gamma_opt by up to 2e-6 (|S| bandwidth 113.222301 against 113.222371 Hz).
#: 1e-4 leaves 50x that for other BLAS builds and still fails on a 0.01 % change of the design.
SOLVER_REL = {"mixsyn": 1e-4}
REL = 1e-6


def _close(a, b, path="", rel=REL):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}", rel)
    elif isinstance(a, (int, float)) and not isinstance(a, bool) and a is not None:
        if math.isnan(a):  # an undefined figure (a state feedback's |S| bandwidth) must stay undefined
            assert isinstance(b, float), path
            assert math.isnan(b), path
        else:
            assert b == pytest.approx(a, rel=rel, abs=1e-30), path
    else:
        assert a == b, path


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.stem)
def test_budget_figures_unchanged(config):
    golden = json.loads((GOLDEN / f"{config.stem}.json").read_text())
    cfg = load_config(config).config
    missing = {n: why for n, spec in cfg.controllers.items() if (why := missing_dependency(spec))}
    if len(missing) == len(cfg.controllers):
        pytest.skip(f"every controller needs a missing extra: {missing}")
    names = [n for n in cfg.controllers if n not in missing]  # the rest is still compared without the extra
    got = json.loads(json.dumps(figures(config, names)))
    for n in names:
        _close(golden[n], got[n], n, SOLVER_REL.get(cfg.controllers[n].kind, REL))


def test_readme_reproduction_table_matches_the_golden_figures():
    """Every nanotune figure quoted in the README's reproduction table is the golden one (as rounded there)."""
    text = (ROOT / "README.md").read_text()
    g = json.loads((GOLDEN / "pechgraber2024.json").read_text())
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `?([\w.]+)`? \|[^|]*\| ([^|]+) \|", text, re.M)}
    checks = {"lqg_i.f3db_hz": f"{g['lqg_i']['f3db_hz']:.1f} Hz", "lqg_i.t_peak_db": f"{g['lqg_i']['t_peak_db']:.2f} dB",
              "lqg_i.rms_m.total": f"{g['lqg_i']['rms_m']['total'] * 1e9:.3f} nm",
              "cc.rms_m.current_sensor": f"{g['cc']['rms_m']['current_sensor'] * 1e9:.2f} nm",
              "cc.f3db_hz": f"{g['cc']['f3db_hz']:.1f} Hz"}
    for key, want in checks.items():
        assert key in rows, f"README reproduction table has no row {key}"
        assert rows[key].strip() == want, key
