"""Wall time of the detuned-start optimisation (issue acceptance case), 2,000 grid points, one start.

Start: Table II weights detuned by a decade, alternating x10 and /10 entry by entry over (q, qn, rn);
R fixed; targets f3dB_d = 700 Hz, x_rms_max = 1 nm. Prints one JSON line.
"""

import json
import time
from pathlib import Path

import numpy as np

from nanotune.config import load_config
from nanotune.optimize.cost import CostFunction
from nanotune.optimize.run import run_start
from nanotune.system import analyse, build_system

ROOT = Path(__file__).resolve().parents[1]


def main():
    cfg = load_config(ROOT / "configs" / "pechgraber2024.yaml").config
    t0 = time.perf_counter()
    system = build_system(cfg)
    cf = CostFunction(system, cfg.controllers["lqg_i"])
    table2 = cf(cf.space.x0)
    det = cf.space.x0 + np.where(np.arange(cf.space.x0.size) % 2 == 0, 1.0, -1.0)
    t1 = time.perf_counter()
    r = run_start(cf, det)
    t2 = time.perf_counter()
    a = analyse(system, cf.controller(r.x))
    print(json.dumps({"wall_s": round(t2 - t1, 2), "setup_s": round(t1 - t0, 2), "nfev": r.nfev, "nit": r.nit,
                      "ms_per_eval": round(1e3 * (t2 - t1) / r.nfev, 3), "cost": r.value.cost,
                      "table2_cost": table2, "f3db_hz": a.f3db_hz, "rms_m": a.budget.rms_m["total"],
                      "t_peak_db": a.t_peak_db, "message": r.message}))


if __name__ == "__main__":
    main()
