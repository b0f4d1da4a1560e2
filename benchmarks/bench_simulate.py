"""Wall time of 1 s of simulated time at 50 kHz for lqg_i (every noise source, one realisation).

Prints one JSON line.
"""

import json
import time
from pathlib import Path

from timing import size, tagged

from nanotune.config import load_config
from nanotune.kinds import build_controller
from nanotune.pipeline.system import build_system
from nanotune.simulate.engine import sim_plant, simulate

ROOT = Path(__file__).resolve().parents[1]


def main():
    cfg = load_config(ROOT / "configs" / "pechgraber2024.yaml").config
    s = build_system(cfg)
    sp = sim_plant(s.sampled)
    ctrl = build_controller(cfg.controllers["lqg_i"], s.plant, s.Ts)
    steps = int(round(size(1.0, 0.01) / s.Ts))
    alias = {n.name: n.aliasing is not None for n in cfg.noise}
    t = time.perf_counter()
    simulate(sp, ctrl, steps, cfg.plant.V_s, sources=s.sources, aliasing=alias, seed=0)
    wall = time.perf_counter() - t
    t = time.perf_counter()
    simulate(sp, ctrl, steps, cfg.plant.V_s, sources=s.sources, aliasing=alias, seed=0, realizations=size(12, 2),
             store_u=False)
    wall12 = time.perf_counter() - t
    print(json.dumps(tagged({"simulated_s": steps * s.Ts, "samples": steps, "wall_s": round(wall, 3),
                             "wall_s_12_realizations": round(wall12, 3), "controller": "lqg_i"})))


if __name__ == "__main__":
    main()
