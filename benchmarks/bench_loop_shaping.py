"""Tuning a loop shape on measured FRFs: one cost evaluation with its gradient, and 8 starts.

Cases, on the synthetic motor-load stage of the tests (``tests/synthetic.py``: a rigid body with a
60 Hz mode, 4 kHz), with the controller ``nanotune init frd --crossover-hz 8`` writes (gain,
integrator, lead, notch, low-pass: 9 parameters) and its targets:

- ``cost``: 3 files x 5,000 lines (0.04 Hz to 200 Hz), one evaluation and one with its exact gradient
  and Jacobian (median over varied points);
- ``starts``: the issue's three FRFs (0.4 Hz lines, the mode at -3, 0, +3 %), ``optimize --starts 8
  --workers 2`` from the CLI, its optimisation time (``elapsed_s``, the pool's start-up included)
  and whether every target holds.

Run: ``python benchmarks/bench_loop_shaping.py`` (prints one JSON line per case).
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from timing import SMOKE, median_ms, size, tagged

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from nanotune.config import load_config  # noqa: E402
from nanotune.optimize.measured import MeasuredCost  # noqa: E402
from nanotune.pipeline.system import build_system  # noqa: E402
from tests import synthetic as syn  # noqa: E402

MODES = (58.2, 60.0, 61.8)


def _init(folder: Path, files: list[Path]) -> Path:
    out = folder / "stage.yaml"
    subprocess.run([sys.executable, "-m", "nanotune", "init", "frd", *sum((["--frd", str(f)] for f in files), []),
                    "--crossover-hz", "8", "--out", str(out)], check=True, capture_output=True)
    return out


def cost_case(folder: Path) -> dict:
    df = size(0.04, 1.0)  # 5,000 lines from 0.04 to 200 Hz
    files = [syn.periodic_measurement(folder / f"dense_{i}.csv", fm, seed=i, df_hz=df, f_max_hz=200.0)
             for i, fm in enumerate(MODES)]
    cfg = load_config(_init(folder, files)).config
    cf = MeasuredCost(build_system(cfg), cfg.controllers["loop_shaping"])
    rng = np.random.default_rng(0)
    xs = [cf.space.x0 + rng.normal(0, 0.01, cf.space.x0.size) for _ in range(size(40, 2))]
    cf.evaluate(xs[0], grad=True)
    return {"case": "cost", "files": len(files), "lines_per_file": int(cf.files[0].system.f_hz.size),
            "points": int(cf.f_all.size), "parameters": int(cf.space.x0.size),
            "evaluation_ms": median_ms(cf.evaluate, xs),
            "with_gradient_ms": median_ms(lambda x: cf.evaluate(x, grad=True), xs)}


def starts_case(folder: Path) -> dict:
    files = [syn.periodic_measurement(folder / f"stage_{i}.csv", fm, seed=20 + i) for i, fm in enumerate(MODES)]
    cfg = _init(folder, files)
    starts = size(8, 2)
    subprocess.run([sys.executable, "-m", "nanotune", "optimize", str(cfg), "--starts", str(starts), "--workers", "2",
                    *(["--max-iter", "3"] if SMOKE else []), "--out", str(folder / "o")], check=False,
                   capture_output=True)
    doc = json.loads((folder / "o" / "optimize.json").read_text())
    return {"case": "starts", "starts": starts, "elapsed_s": doc["elapsed_s"], "nfev": doc["nfev"],
            "success": doc["success"], "targets": {t["name"]: t["value"] for t in doc["targets"]
                                                   if not isinstance(t["value"], bool)}}


def main():
    with tempfile.TemporaryDirectory() as tmp:
        for case in (cost_case, starts_case):
            d = Path(tmp) / case.__name__
            d.mkdir()
            print(json.dumps(tagged(case(d))))


if __name__ == "__main__":
    main()
