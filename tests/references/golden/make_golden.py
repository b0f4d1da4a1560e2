"""Regenerate the golden budget figures of every shipped config (a CHANGE DETECTOR, not evidence of correctness).

Run from the repository root: ``python tests/references/golden/make_golden.py [STEM ...]`` (only the
named configs, e.g. ``measured_stage``; default all). It writes
``<config stem>.json`` beside this script with each controller's headline figures from
``nanotune budget`` at the config's own grid. Regenerate only on purpose, with the reason in the
commit message; ``tests/test_golden.py`` compares a fresh run with these at 1e-6 relative (solver-found
designs at the solver's accuracy). BLAS runs on one thread here, the same every time on one machine.
"""

import contextlib
import json
import sys
from pathlib import Path

from threadpoolctl import threadpool_limits

from nanotune.config import load_config
from nanotune.pipeline.system import analyse_config, build_system
from nanotune.runs.budgetdoc import budget_json

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
KEYS = ("stable", "f3db_hz", "bandwidth_s_hz", "t_peak_db", "s_peak_db", "s_1hz", "modulus_margin", "rms_m")


def figures(config: Path, names: list[str] | None = None) -> dict:
    """The headline figures of the named controllers of a config (default all; SI units)."""
    system = build_system(load_config(config).config)
    doc = budget_json(analyse_config(system, names), system)
    return {name: {k: c[k] for k in KEYS} for name, c in doc["controllers"].items()}


def main() -> None:
    with contextlib.suppress(ImportError):
        import slycot  # noqa: F401 (its own BLAS loaded now, so that the limit holds for it too)
    with threadpool_limits(1):  # one thread: the sums in BLAS in one order
        _write(set(sys.argv[1:]))


def _write(only: set) -> None:
    for config in sorted((ROOT / "configs").glob("*.yaml")):
        if only and config.stem not in only:
            continue
        out = HERE / f"{config.stem}.json"
        out.write_text(json.dumps(figures(config), indent=2, sort_keys=True) + "\n", encoding="utf-8")
        print(f"wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
