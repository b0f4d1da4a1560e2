"""Wall time of the commands a user waits for, run as a user runs them (a new process each), optionally
against another checkout in the same run.

Commands: ``--help``, ``budget configs/pechgraber2024.yaml`` (every figure and report.html included),
``simulate configs/pechgraber2024.yaml --duration 1`` and, with ``--full``, the default ``simulate``.
Each runs ``--repeat`` times; with ``--baseline DIR`` (a checkout of another commit, e.g.
``git worktree add /tmp/base 4364f17``) the two alternate run by run, so that the machine's drift falls on
both alike, and the ratio is that of the medians. Prints one JSON line (seconds).

    python benchmarks/bench_cli.py --baseline /tmp/base --repeat 5
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import SMOKE, tagged

ROOT = Path(__file__).resolve().parents[1]
PAPER = "configs/pechgraber2024.yaml"
COMMANDS = {
    "help": ["--help"],
    "budget": ["budget", PAPER],
    "simulate_1s": ["simulate", PAPER, "--duration", "1"],
}
FULL = {"simulate_default": ["simulate", PAPER]}


def run_once(checkout: Path, args: list[str]) -> float:
    """Wall time in s of ``python -m nanotune ARGS`` of ``checkout`` (its results in a folder removed after)."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    with tempfile.TemporaryDirectory() as tmp:
        out = [] if args == ["--help"] else ["--out", str(Path(tmp) / "out")]
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "nanotune", *args, *out], cwd=checkout, env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, help="a checkout of the commit to compare with")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--full", action="store_true", help="also the default simulate (12 x 5 s, 8-fold)")
    o = ap.parse_args()
    commands = {k: COMMANDS[k] for k in ("help", "budget")} if SMOKE else {**COMMANDS, **(FULL if o.full else {})}
    repeat = 1 if SMOKE else o.repeat
    sides = {"here": ROOT} | ({"baseline": o.baseline.resolve()} if o.baseline else {})
    doc: dict = {"repeat": repeat, "baseline": str(o.baseline) if o.baseline else None}
    for name, args in commands.items():
        times: dict = {side: [] for side in sides}
        for _ in range(repeat):
            for side, checkout in sides.items():
                times[side].append(run_once(checkout, args))
        entry = {side: {"min_s": round(min(ts), 3), "median_s": round(statistics.median(ts), 3)}
                 for side, ts in times.items()}
        if o.baseline:
            entry["ratio"] = round(entry["baseline"]["median_s"] / entry["here"]["median_s"], 2)
        doc[name] = entry
    print(json.dumps(tagged(doc)))


if __name__ == "__main__":
    main()
