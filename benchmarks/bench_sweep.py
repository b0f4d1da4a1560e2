"""Speed-up of 8 `budget` jobs on 2 workers over 1 worker, and the parent's peak memory.

The parent's peak RSS is measured for sweeps of 8 and of 32 jobs (it holds only the
summaries, so it should stay flat). Prints one JSON line.
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from timing import SMOKE, size, tagged

ROOT = Path(__file__).resolve().parents[1]
CHILD = """
import resource, sys, time
from pathlib import Path
from nanotune.sweep.session import run_sweep
t = time.perf_counter()
run_sweep(Path(sys.argv[1]), int(sys.argv[2]), None, False, Path(sys.argv[3]), progress=None)
print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def sweep_file(folder: Path, n: int) -> Path:
    masses = ", ".join(f"{0.040 + 0.001 * i:.3f}" for i in range(n))
    p = folder / f"bench_{n}.yaml"
    small = "  analysis.grid.points: [300]\n" if SMOKE else ""  # the smoke run checks the path, not the figure
    p.write_text(f"base: {ROOT / 'configs' / 'pechgraber2024.yaml'}\ncommand: budget\n"
                 f"grid:\n  plant.m: [{masses}]\n{small}")
    return p


def run(p: Path, workers: int, out: Path) -> tuple[float, float]:
    r = subprocess.run([sys.executable, "-c", CHILD, str(p), str(workers), str(out)], capture_output=True, text=True,
                       check=True)
    wall, rss = r.stdout.split()[-2:]
    return float(wall), float(rss) / 1024.0


def main():
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        n, n_many = size(8, 2), size(32, 3)
        p8 = sweep_file(d, n)
        t1, m8 = run(p8, 1, d / "w1")
        t2, _ = run(p8, 2, d / "w2")
        _, m32 = run(sweep_file(d, n_many), 2, d / "w32")
    print(json.dumps(tagged({"jobs": n, "wall_1_worker_s": round(t1, 2), "wall_2_workers_s": round(t2, 2),
                             "speedup": round(t1 / t2, 2), f"parent_peak_rss_mb_{n}_jobs": round(m8, 1),
                             f"parent_peak_rss_mb_{n_many}_jobs": round(m32, 1)})))


if __name__ == "__main__":
    main()
