"""Every benchmark runs once, at its smoke size, so that none breaks unnoticed (their figures are not asserted:
tests never assert wall-clock time; see benchmarks/timing.py for the smoke mode)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHES = sorted(p.name for p in (ROOT / "benchmarks").glob("bench_*.py"))

pytestmark = pytest.mark.slow


def test_every_benchmark_is_listed():
    assert len(BENCHES) >= 7, BENCHES


@pytest.mark.parametrize("bench", BENCHES)
def test_benchmark_runs_at_its_smoke_size(bench, tmp_path):
    env = {**os.environ, "NANOTUNE_BENCH_SMOKE": "1", "NANOTUNE_BENCH_OUT": str(tmp_path), "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / bench)], capture_output=True, text=True, env=env,
                       cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    docs = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    assert docs, r.stdout
    assert all(d.get("smoke") is True for d in docs)
