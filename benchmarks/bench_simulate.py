"""Wall time of the simulation engine and of ``nanotune simulate`` on the paper config.

- the engine: 1 s of simulated time at 50 kHz for lqg_i (every noise source, one realisation, and
  twelve side by side), and per controller the command's noise run (12 realisations, 8-fold
  oversampling) with its Welch PSDs;
- the command: ``nanotune simulate configs/pechgraber2024.yaml --duration 1`` end to end (a
  subprocess: imports, designs, analyses, the three controllers on two threads, figures).

Prints one JSON line.
"""

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import SMOKE, size, tagged

from nanotune.config import load_config
from nanotune.kinds import build_controller
from nanotune.pipeline.system import build_system
from nanotune.simulate.engine import sim_plant, simulate
from nanotune.simulate.noise_runs import TRANSIENT_S, _rms_per_source

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "pechgraber2024.yaml"


def main():
    cfg = load_config(CONFIG).config
    s = build_system(cfg)
    sp = sim_plant(s.sampled)
    alias = {n.name: n.aliasing is not None for n in cfg.noise}
    ctrl = build_controller(cfg.controllers["lqg_i"], s.plant, s.Ts)
    steps = int(round(size(1.0, 0.01) / s.Ts))
    t = time.perf_counter()
    simulate(sp, ctrl, steps, cfg.plant.V_s, sources=s.sources, aliasing=alias, seed=0)
    wall = time.perf_counter() - t
    t = time.perf_counter()
    simulate(sp, ctrl, steps, cfg.plant.V_s, sources=s.sources, aliasing=alias, seed=0, realizations=size(12, 2),
             store_u=False)
    wall12 = time.perf_counter() - t
    # the command's noise run per controller: 0.2 s transient + 1 s, 12 realisations, oversampled 8-fold
    names = [x.name for x in s.sources] + ["total"]
    k_tr = int(round(TRANSIENT_S / s.Ts))
    n_run = int(round(size(1.2, 0.01) / s.Ts))
    per_controller = {}
    for name, spec in cfg.controllers.items():
        c = build_controller(spec, s.plant, s.Ts)
        t = time.perf_counter()
        run = simulate(sp, c, n_run, cfg.plant.V_s, sources=s.sources, aliasing=alias, seed=0,
                       realizations=size(12, 2), store_u=False, oversample=8)
        t_engine = time.perf_counter() - t
        skip = min(k_tr, n_run // 2)
        _rms_per_source(run.e[skip:], names, size(12, 2), 1 / s.Ts, s.f1_hz, s.f2_hz)
        _rms_per_source(run.e_fine[skip * 8:], names, size(12, 2), 8 / s.Ts, s.f1_hz, s.f2_hz,
                        band_only=True, mix=run.spread)
        per_controller[name] = {"engine_s": round(t_engine, 3), "with_psd_s": round(time.perf_counter() - t, 3)}
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "nanotune", "simulate", str(CONFIG), "--duration",
                        "0.05" if SMOKE else "1", "--out", str(Path(tmp) / "sim")] + (
                           ["--realizations", "1", "--oversample", "1"] if SMOKE else []),
                       check=True, capture_output=True)
        command = time.perf_counter() - t
    print(json.dumps(tagged({"simulated_s": steps * s.Ts, "samples": steps, "wall_s": round(wall, 3),
                             "wall_s_12_realizations": round(wall12, 3), "controller": "lqg_i",
                             "noise_run_1s_12x_oversample_8": per_controller,
                             "command_duration_1_s": round(command, 2)})))


if __name__ == "__main__":
    main()
