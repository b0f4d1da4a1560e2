"""The Python API computes and writes nothing: ``nt.budget(config)`` against the same run written (``out=``).

Before the compute/write split the API ran the command line's path into a temporary folder (the
JSON, the CSV, seven figures) and removed it; ``out=`` is that path today. Both in one process,
alternating, after a warm-up of each (imports, matplotlib's first figure).

Run: ``python benchmarks/bench_api.py`` (prints one JSON line).
"""

import json
import statistics
import tempfile
import time
from pathlib import Path

from timing import size, tagged

import nanotune as nt

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "pechgraber2024.yaml"


def main():
    repeats = size(5, 1)
    computed, written = [], []
    with tempfile.TemporaryDirectory() as tmp:
        nt.budget(CONFIG)
        nt.budget(CONFIG, out=Path(tmp) / "warm")
        for k in range(repeats):
            t = time.perf_counter()
            a = nt.budget(CONFIG)
            computed.append(time.perf_counter() - t)
            t = time.perf_counter()
            b = nt.budget(CONFIG, out=Path(tmp) / f"w{k}")
            written.append(time.perf_counter() - t)
        same = a.to_dict() == b.to_dict() == json.loads((Path(tmp) / "w0" / "budget.json").read_text())
    c, w = statistics.median(computed), statistics.median(written)
    print(json.dumps(tagged({"case": "budget pechgraber2024", "computed_s": c, "written_s": w, "ratio": w / c,
                             "same_document": same, "repeats": repeats})))


if __name__ == "__main__":
    main()
