"""Median time of one full cost evaluation (design + loop + budget + terms) at 2,000 points.

Also times the same evaluation built from python-control blocks
(``control.interconnect`` + ``control.frequency_response``) and prints the ratio.

Run: ``python benchmarks/bench_cost.py`` (prints one JSON line).
"""

import json
from pathlib import Path

import control
import numpy as np
from timing import median_ms, size, tagged

from nanotune.analysis import crossings
from nanotune.config import load_config
from nanotune.optimize.cost import CostFunction, cost_from_figures
from nanotune.pipeline.system import build_system

ROOT = Path(__file__).resolve().parents[1]
N_EVAL = size(300, 3)
N_CONTROL = size(30, 2)


def main():
    cfg = load_config(ROOT / "configs" / "pechgraber2024.yaml").config
    system = build_system(cfg)
    cf = CostFunction(system, cfg.controllers["lqg_i"])
    x = cf.space.x0
    rng = np.random.default_rng(0)
    xs = [x + rng.normal(0, 0.05, x.size) for _ in range(N_EVAL)]
    for xi in xs[:size(20, 1)]:
        cf(xi)
    eval_ms = median_ms(cf, xs)

    # the same evaluation with python-control building blocks (discrete domain: ZOH plant with filters)
    d = system.sampled.discrete()
    Ts = system.Ts
    f = system.f_hz
    w = 2 * np.pi * f
    band = (f >= system.f1_hz) & (f <= system.f2_hz)
    psd = {s.name: system.psd[s.name] for s in system.sources}

    def with_control():
        ctrl = cf.controller(x)
        # plant inputs: u, d_ext, n_i; outputs: x, x_meas, i_meas
        Pn = control.ss(d.A, np.hstack([d.B, np.zeros((d.A.shape[0], 2))]),
                        d.C, np.array([[0, 1, 0], [0, 1, 0], [0, 0, 1]], dtype=float), Ts,
                        inputs=["u", "dext", "ni"], outputs=["x", "xm", "im"], name="P")
        K = control.ss(ctrl.A, np.hstack([ctrl.By, ctrl.Br]), ctrl.C, np.hstack([ctrl.Dy, ctrl.Dr]), Ts,
                       inputs=["xm", "im", "r"], outputs=["u"], name="K")
        cl = control.interconnect([Pn, K], inputs=["r", "dext", "ni"], outputs=["x"])
        r = control.frequency_response(cl, w)
        H = r.frdata if hasattr(r, "frdata") else r.fresp  # (1, 3, nf); python-control 0.10.1 has no frdata
        T, S, Si = H[0, 0], H[0, 1], H[0, 2]
        tdb, sdb = crossings.db(T), crossings.db(S)
        f3 = crossings.first_crossing(f, tdb, -3.0, True)
        tp, _ = crossings.peak_db(f, tdb)
        sp, _ = crossings.peak_db(f, sdb)
        tot = np.abs(Si[band]) ** 2 * psd["current_sensor"][band] + np.abs(S[band]) ** 2 * psd["external"][band]
        rms = float(np.sqrt(np.trapezoid(tot, f[band])))
        return cost_from_figures(f3, rms, tp, sp, float(abs(S[np.argmin(abs(f - 1))])), cfg.targets)

    with_control()
    control_ms = median_ms(lambda _: with_control(), range(N_CONTROL))
    print(json.dumps(tagged({"eval_ms": round(eval_ms, 3), "points": cfg.analysis.grid.points, "grid_size": int(f.size),
                      "evaluations": N_EVAL,
                      "python_control_ms": round(control_ms, 2), "ratio": round(control_ms / eval_ms, 1),
                      "note": "design + sampled loop + budget + five terms; python-control: same design, "
                              "interconnect + frequency_response"})))


if __name__ == "__main__":
    main()
