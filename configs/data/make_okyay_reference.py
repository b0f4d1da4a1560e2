"""Write ``okyay_reference.csv``: the smoothed step trajectory of Okyay et al. (Sec. 4.3).

200 nm steps (here one every 50 ms, up and down) smoothed by a second-order
filter at 40 Hz with damping 0.8, sampled at 20 kHz for 2 s. The
trajectory's shape is from the paper; the step timing is ASSUMED (the paper
does not give it). Columns: ``time_s``, ``x_ref_m``.

Run from the repository root: ``python configs/data/make_okyay_reference.py``.
"""

from pathlib import Path

import numpy as np
import scipy.signal

HERE = Path(__file__).parent
FS = 20_000.0
DURATION = 2.0
STEP = 200e-9
PERIOD = 0.05


def main() -> None:
    """Write the CSV."""
    t = np.arange(int(DURATION * FS)) / FS
    k = np.floor(t / PERIOD).astype(int)
    raw = STEP * np.where(k % 8 < 4, k % 8, 8 - k % 8)  # staircase up four steps, then down
    wn, z = 2 * np.pi * 40.0, 0.8
    b, a = scipy.signal.bilinear([wn * wn], [1, 2 * z * wn, wn * wn], FS)
    x = scipy.signal.lfilter(b, a, raw)
    lines = ["# smoothed 200 nm step trajectory (Okyay et al.), written by make_okyay_reference.py",
             "time_s,x_ref_m"] + [f"{a:.6e},{c:.9e}" for a, c in zip(t, x, strict=True)]
    (HERE / "okyay_reference.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
