"""CHANGE DETECTOR: budget figures of every shipped config against tests/references/golden/ (1e-6 relative).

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


def _close(a, b, path=""):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (int, float)) and not isinstance(a, bool) and a is not None:
        if math.isnan(a):  # an undefined figure (a state feedback's |S| bandwidth) must stay undefined
            assert isinstance(b, float), path
            assert math.isnan(b), path
        else:
            assert b == pytest.approx(a, rel=1e-6, abs=1e-30), path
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
    _close({n: golden[n] for n in names}, json.loads(json.dumps(figures(config, names))))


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
