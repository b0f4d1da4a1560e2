"""Wall time of the detuned-start optimisation (issue acceptance case), 2,000 grid points, one start;
and of the constrained run of tests/data/stage500.yaml (modulus margin >= 0.5 on the nominal and 8 drawn
plants at +-10 %) against the same stage unconstrained.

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
    stage = {}
    for label, sets in (("unconstrained", []), ("constrained", ["targets.modulus_margin_min=0.5",
                                                                "targets.robust={samples: 8, spread: 0.1}"])):
        c = load_config(ROOT / "tests" / "data" / "stage500.yaml", sets).config
        sc = CostFunction(build_system(c), c.controllers["lqg"])
        t3 = time.perf_counter()
        rs = run_start(sc, sc.space.x0)
        stage[label] = {"wall_s": round(time.perf_counter() - t3, 2), "nfev": rs.nfev, "cost": rs.value.cost,
                        "f3db_hz": rs.value.f3db_hz, "modulus_margin": rs.value.margins.get("modulus_margin")}
    stage["time_ratio"] = round(stage["constrained"]["wall_s"] / stage["unconstrained"]["wall_s"], 2)
    print(json.dumps({"wall_s": round(t2 - t1, 2), "setup_s": round(t1 - t0, 2), "nfev": r.nfev, "nit": r.nit,
                      "ms_per_eval": round(1e3 * (t2 - t1) / r.nfev, 3), "cost": r.value.cost,
                      "table2_cost": table2, "f3db_hz": a.f3db_hz, "rms_m": a.budget.rms_m["total"],
                      "t_peak_db": a.t_peak_db, "message": r.message, "stage500": stage}))


if __name__ == "__main__":
    main()
