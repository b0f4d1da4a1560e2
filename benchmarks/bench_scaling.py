"""How one cost evaluation scales with the grid and with the plant's order.

Grid points 500, 2,000, 8,000 and 32,000, three plants:

- ``stage7``: the paper's 7-state voice-coil stage, ``lqg_i`` with Table II weights;
- ``xy11``: Antoniak et al.'s 11th-order XY axis (configs/antoniak_xy.yaml), its ``lqg`` controller
  designed on the full model (``R`` varied);
- ``ss30``: a 30-state state-space plant (fifteen modes, 50 Hz to 12 kHz, in parallel), an ``lqg``
  controller on all 30 states (``R`` varied).

Each figure is the median over 40 evaluations at points 0.05 decades around the start (a new design
each time), without and with the exact gradient. Prints the table, saves a log-log plot to
``results/benchmarks/scaling.png`` and prints one JSON line.

Run: ``python benchmarks/bench_scaling.py``.
"""

import json
import sys
from pathlib import Path

import numpy as np
from timing import median_ms, out_dir, size, tagged

from nanotune.config import load_config
from nanotune.config.loader import load_data
from nanotune.optimize.cost import CostFunction
from nanotune.pipeline.system import build_system

ROOT = Path(__file__).resolve().parents[1]
POINTS = size((500, 2000, 8000, 32000), (500, 2000, 2500))
N = size(40, 2)


def _ss30() -> dict:
    """Fifteen modes in parallel: x = sum_k g_k / (s^2 + 2 zeta w_k s + w_k^2) u, the first a rigid-body-like one."""
    n = 30
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    for k, f in enumerate(np.geomspace(50.0, 12000.0, 15)):
        w = 2 * np.pi * f
        i = 2 * k
        A[i, i + 1] = 1.0
        A[i + 1, i] = -w * w
        A[i + 1, i + 1] = -2 * 0.02 * w
        B[i + 1, 0] = (2 * np.pi * 50.0) ** 2 * 1e-6 / (k + 1) ** 2
        C[0, i] = 1.0
    return {"plant": {"kind": "state_space", "A": A.tolist(), "B": B.tolist(), "C": C.tolist()},
            "sampling": {"Ts": 2.0e-5},
            "noise": [{"name": "sensor", "location": "position_sensor", "white": 1.0e-22}],
            "controllers": {"lqg": {"kind": "lqg", "Q": [1.0e10] + [1.0] * (n - 1), "R": {"value": 1.0, "vary": True},
                                    "W": [1.0e-6] * n, "V": 1.0e-18, "integrator": 1.0e14}},
            "targets": {"f3db_hz": 100.0, "x_rms_max_m": 1.0e-9, "w1": 10.0, "w2": 1.0e-9, "w3": 1.0, "w4": 2.0,
                        "w5": 5.0e-3},
            "analysis": {"bandwidth": "s"}}


def _cases():
    yield "stage7", load_config(ROOT / "configs" / "pechgraber2024.yaml").config, "lqg_i"
    yield "xy11", load_config(ROOT / "configs" / "antoniak_xy.yaml",
                              ["controllers.lqg.R={value: 200, vary: true}"]).config, "lqg"
    yield "ss30", load_data(_ss30(), "ss30").config, "lqg"


def main():
    rng = np.random.default_rng(0)
    rows = []
    for label, cfg, name in _cases():
        for pts in POINTS:
            cf = CostFunction(build_system(cfg, pts), cfg.controllers[name], name=name)
            x0 = cf.space.x0
            xs = [x0 + rng.normal(0, 0.05, x0.size) for _ in range(N)]
            v = cf.evaluate(x0, grad=True)
            if not v.ok:
                raise SystemExit(f"{label}: the start fails ({v.reason})")
            ev = median_ms(cf.evaluate, xs)
            gr = median_ms(lambda x, cf=cf: cf.evaluate(x, grad=True), xs)
            rows.append({"plant": label, "order": cf.system.plant.n, "points": int(cf.system.f_hz.size),
                         "eval_ms": round(ev, 3), "grad_ms": round(gr, 3), "parameters": int(x0.size)})
            print(f"{label:7s} n={rows[-1]['order']:3d} points={rows[-1]['points']:6d}  eval {ev:8.3f} ms  "
                  f"with gradient {gr:8.3f} ms", file=sys.stderr)
    # the cost law: slope of log time against log points above 2,000
    law = {}
    for label in dict.fromkeys(r["plant"] for r in rows):
        r = [x for x in rows if x["plant"] == label and x["points"] >= 2000]
        law[label] = round(float(np.polyfit(np.log([x["points"] for x in r]), np.log([x["eval_ms"] for x in r]),
                                            1)[0]), 2)
    out = out_dir(ROOT)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for label in law:
        r = [x for x in rows if x["plant"] == label]
        ax.loglog([x["points"] for x in r], [x["eval_ms"] for x in r], "o-", label=f"{label} (slope {law[label]})")
        ax.loglog([x["points"] for x in r], [x["grad_ms"] for x in r], "x--", color=ax.lines[-1].get_color())
    ax.set_xlabel("grid points")
    ax.set_ylabel("ms per evaluation (o) / with gradient (x)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=120)
    print(json.dumps(tagged({"rows": rows, "slope_above_2000": law, "plot": str(out / "scaling.png")})))


if __name__ == "__main__":
    main()
