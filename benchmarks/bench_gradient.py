"""Cost of the exact gradient of the DEB cost, and its error against central differences, at Table II.

- ``eval_ms``: median time of one cost evaluation (design + sampled loop + budget + five terms),
  2,000 points, a new design each time (points 0.05 decades around Table II);
- ``grad_ms``: median time of the same evaluation *with* its exact gradient (what one solver
  iteration costs; finite differences cost 1 + 17 evaluations);
- ``max_rel_err``: the gradient at Table II against a fourth-order central difference
  (Richardson, h = 3e-3 and 1.5e-3 in log10 of the weights, responses by linear solves), over
  the components where the two steps agree to 1e-6 (the cost is piecewise smooth: a step that
  moves the -3 dB crossing or a peak to another grid interval measures two pieces); components
  below 1e-4 of the largest compared on that floor.

Run: ``python benchmarks/bench_gradient.py`` (prints one JSON line).
"""

import json
from pathlib import Path

import numpy as np
from timing import median_ms, size, tagged

from nanotune.config import load_config
from nanotune.optimize.cost import CostFunction
from nanotune.pipeline.system import build_system
from nanotune.plant import statespace

ROOT = Path(__file__).resolve().parents[1]
N = size(300, 3)


def _richardson(cf, x, i, h):
    e = np.zeros(x.size)
    e[i] = h
    return (-cf(x + 2 * e) + 8 * cf(x + e) - 8 * cf(x - e) + cf(x - 2 * e)) / (12 * h)


def main():
    cfg = load_config(ROOT / "configs" / "pechgraber2024.yaml").config
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    x0 = cf.space.x0
    rng = np.random.default_rng(0)
    xs = [x0 + rng.normal(0, 0.05, x0.size) for _ in range(N)]
    for x in xs[:size(20, 1)]:
        cf.evaluate(x, grad=True)
    eval_ms = median_ms(cf.evaluate, xs)
    grad_ms = median_ms(lambda x: cf.evaluate(x, grad=True), xs)
    g = cf.evaluate(x0, grad=True).grad
    statespace.MODAL_COND_MAX = 0.0  # the reference: responses by linear solves
    fd = np.array([_richardson(cf, x0, i, 3e-3) for i in range(x0.size)])
    fd2 = np.array([_richardson(cf, x0, i, 1.5e-3) for i in range(x0.size)])
    scale = np.maximum(np.abs(fd), 1e-4 * np.abs(fd).max())
    smooth = np.abs(fd - fd2) / scale < 1e-6
    rel = np.abs(g - fd) / scale
    print(json.dumps(tagged({"eval_ms": round(eval_ms, 3), "grad_ms": round(grad_ms, 3),
                      "grad_over_eval": round(grad_ms / eval_ms, 2), "max_rel_err": float(rel[smooth].max()),
                      "components_compared": int(smooth.sum()), "components": int(x0.size), "points": 2000,
                      "note": "grad_ms is value and gradient together; finite differences: 18 evaluations"})))


if __name__ == "__main__":
    main()
