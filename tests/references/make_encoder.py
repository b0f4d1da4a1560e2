"""Synthetic encoder A/B records with known quadrature distortion and noise (reference data of the encoder tests).

Run from the repository root: ``python tests/references/make_encoder.py``. Each record moves the
scale over 10 signal periods of 4 um at a slowly varying speed, samples
``A = a cos(phi) + A0 + n``, ``B = b sin(phi + T) + B0 + n`` with white Gaussian noise ``n`` of
standard deviation ``noise``, and stores the true position. The parameters of every record are
in ``TRUTH`` (the tests read them from here).
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PERIOD_M = 4e-6
N = 5000
TRUTH = {
    "encoder_mild.csv": {"a": 1.0, "b": 0.9, "phase_rad": 0.05, "offset_a": 0.03, "offset_b": -0.02, "noise": 2e-3},
    "encoder_strong.csv": {"a": 0.8, "b": 1.1, "phase_rad": -0.15, "offset_a": -0.08, "offset_b": 0.05,
                           "noise": 2e-3},
    "encoder_noisy.csv": {"a": 1.0, "b": 0.95, "phase_rad": 0.08, "offset_a": 0.02, "offset_b": 0.04, "noise": 1e-2},
}


def record(p: dict, seed: int) -> str:
    """The CSV text of one record."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, N)
    x = PERIOD_M * 10 * (u + 0.05 * np.sin(2 * np.pi * u))  # 10 periods, not at constant speed
    phi = 2 * np.pi * x / PERIOD_M
    A = p["a"] * np.cos(phi) + p["offset_a"] + p["noise"] * rng.standard_normal(N)
    B = p["b"] * np.sin(phi + p["phase_rad"]) + p["offset_b"] + p["noise"] * rng.standard_normal(N)
    rows = "\n".join(f"{a:.9e},{b:.9e},{xx:.12e}" for a, b, xx in zip(A, B, x, strict=True))
    return "# synthetic quadrature record written by make_encoder.py\na,b,position_m\n" + rows + "\n"


def main() -> None:
    for k, (name, p) in enumerate(TRUTH.items()):
        (HERE / name).write_text(record(p, k), encoding="utf-8")
        print(f"wrote {name}")


if __name__ == "__main__":
    main()
