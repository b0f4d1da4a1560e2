"""Wall time of the optimiser, 2,000 grid points: one start from Table II (``table2_start``; with
finite-difference gradients instead of the exact one: ``table2_start_fd``), the
detuned start (issue acceptance case), 16 starts on 2 worker processes with seed 0 (``starts16_*``,
as ``--starts 16 --workers 2 --seed 0``: the pool's start-up included), and the constrained run of
tests/data/stage500.yaml (modulus margin >= 0.5 on the nominal and 8 drawn plants at +-10 %) against
the same stage unconstrained, and the stage with a phase margin >= 40 deg with the exact Jacobian
and with finite differences (``pm40_exact``, ``pm40_fd``).

Start: Table II weights detuned by a decade, alternating x10 and /10 entry by entry over (q, qn, rn);
R fixed; targets f3dB_d = 700 Hz, x_rms_max = 1 nm. Prints one JSON line.
"""

import json
import time
from pathlib import Path

import numpy as np
from timing import size, tagged

from nanotune.config import load_config
from nanotune.optimize.cost import CostFunction
from nanotune.optimize.solver import best_of, run_multistart, run_start
from nanotune.pipeline.system import analyse, build_system

ROOT = Path(__file__).resolve().parents[1]
MAX_ITER = size(500, 2)
STARTS = size(16, 2)


def main():
    cfg = load_config(ROOT / "configs" / "pechgraber2024.yaml").config
    t0 = time.perf_counter()
    system = build_system(cfg)
    cf = CostFunction(system, cfg.controllers["lqg_i"])
    table2 = cf(cf.space.x0)
    det = cf.space.x0 + np.where(np.arange(cf.space.x0.size) % 2 == 0, 1.0, -1.0)
    t1 = time.perf_counter()
    r0 = run_start(cf, cf.space.x0, max_iter=MAX_ITER)
    table2_start = {"wall_s": round(time.perf_counter() - t1, 3), "cost": r0.value.cost, "nfev": r0.nfev,
                    "nit": r0.nit}
    t1 = time.perf_counter()
    # the same start with finite differences, for comparison
    rf = run_start(cf, cf.space.x0, max_iter=MAX_ITER, gradient_mode="fd")
    table2_fd = {"wall_s": round(time.perf_counter() - t1, 3), "cost": rf.value.cost, "nfev": rf.nfev, "nit": rf.nit}
    t1 = time.perf_counter()
    r = run_start(cf, det, max_iter=MAX_ITER)
    t2 = time.perf_counter()
    many, _ = run_multistart(system, "lqg_i", starts=STARTS, seed=0, workers=2, max_iter=MAX_ITER)
    t3 = time.perf_counter()
    best = best_of(many)
    a = analyse(system, cf.controller(r.x))
    stage = {}
    for label, sets in (("unconstrained", []), ("constrained", ["targets.modulus_margin_min=0.5",
                                                                "targets.robust={samples: 8, spread: 0.1}"])):
        c = load_config(ROOT / "tests" / "data" / "stage500.yaml", sets).config
        sc = CostFunction(build_system(c), c.controllers["lqg"])
        t4 = time.perf_counter()
        rs = run_start(sc, sc.space.x0, max_iter=MAX_ITER)
        stage[label] = {"wall_s": round(time.perf_counter() - t4, 2), "nfev": rs.nfev, "cost": rs.value.cost,
                        "f3db_hz": rs.value.f3db_hz, "modulus_margin": rs.value.margins.get("modulus_margin")}
    stage["time_ratio"] = round(stage["constrained"]["wall_s"] / stage["unconstrained"]["wall_s"], 2)
    # a phase-margin constraint (exact Jacobian at the interpolated crossing) against finite differences
    c = load_config(ROOT / "tests" / "data" / "stage500.yaml", ["targets.phase_margin_min_deg=40"]).config
    sc = CostFunction(build_system(c), c.controllers["lqg"])
    for mode in ("exact", "fd"):
        t4 = time.perf_counter()
        rs = run_start(sc, sc.space.x0, max_iter=MAX_ITER, gradient_mode=mode)
        stage[f"pm40_{mode}"] = {"wall_s": round(time.perf_counter() - t4, 2), "nfev": rs.nfev, "cost": rs.value.cost,
                                 "phase_margin_deg": rs.value.margins.get("phase_margin_deg")}
    print(json.dumps(tagged({"wall_s": round(t2 - t1, 2), "setup_s": round(t1 - t0, 2), "nfev": r.nfev, "nit": r.nit,
                      "ms_per_eval": round(1e3 * (t2 - t1) / r.nfev, 3), "cost": r.value.cost,
                      "table2_cost": table2, "f3db_hz": a.f3db_hz, "rms_m": a.budget.rms_m["total"],
                      "t_peak_db": a.t_peak_db, "message": r.message, "table2_start": table2_start, "table2_start_fd": table2_fd,
                      "starts16_wall_s": round(t3 - t2, 2), "starts16_cost": best.value.cost,
                      "starts16_nfev": sum(x.nfev for x in many), "starts16_best_start": best.index,
                      "stage500": stage})))


if __name__ == "__main__":
    main()
