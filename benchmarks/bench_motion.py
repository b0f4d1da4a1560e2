"""Moves: planning a profile, the budget's tracking error (DFT of the move there and back) and the time-domain run.

On ``configs/okyay2018_move.yaml`` (a 15 mm move at 20 kHz: 129,001 samples each way): the move's
error through one controller's loop by the DFT (``move_tracking``), the same move stepped sample by
sample with every noise source (``simulate --reference move``'s loop), and planning a jerk- and a
snap-limited profile.

Run: ``python benchmarks/bench_motion.py`` (prints one JSON line).
"""

import json
import statistics
import time
from pathlib import Path

import numpy as np
from timing import size, tagged

from nanotune.config import load_config
from nanotune.kinds import build_controller
from nanotune.motion.profile import MoveLimits, plan_move
from nanotune.motion.tracking import move_run
from nanotune.pipeline.motion import feedforward_gains, move_profile, move_tracking
from nanotune.pipeline.system import build_system
from nanotune.simulate.move import simulate_move

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "okyay2018_move.yaml"


def _median_s(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main():
    overrides = [] if size(True, False) else ["reference.distance_m=2e-4"]
    loaded = load_config(CONFIG, overrides)
    system = build_system(loaded.config)
    ctrl = build_controller(loaded.config.controllers["lead_lag"], system.plant, system.Ts)
    gains, _ = feedforward_gains(system)
    run = move_run(move_profile(loaded.config), system.Ts, loaded.config.reference.dwell_s, gains)
    repeats = size(3, 1)
    dft = _median_s(lambda: move_tracking(system, ctrl, gains), repeats)
    half = run.half
    loop = _median_s(lambda: simulate_move(system.plant_d, ctrl, run.r[:half], run.u_ff[:half], np.inf), 1)
    rng = np.random.default_rng(0)
    lims = [MoveLimits(10 ** rng.uniform(-5, -2), 10 ** rng.uniform(-3, -1), 10 ** rng.uniform(-2, 1),
                       10 ** rng.uniform(0, 3), s) for s in (None, 1e4) for _ in range(size(20, 2))]
    t = time.perf_counter()
    for lim in lims:
        plan_move(lim)
    plan_ms = (time.perf_counter() - t) / len(lims) * 1e3
    print(json.dumps(tagged({"case": "okyay2018_move lead_lag", "samples_each_way": int(half),
                             "budget_move_dft_s": dft, "time_domain_loop_s": loop,
                             "time_domain_us_per_sample": loop / half * 1e6, "plan_ms_mean": plan_ms})))


if __name__ == "__main__":
    main()
