"""Write the synthetic FRF reference data of the fit tests.

The "true" stage is Table II of Pechgraber et al. (amplifier components and
N as printed) with the fitted parameters set to the values in ``TRUE`` below
(deliberately not the Table II values). Each FRF is the exact model response
times ``(1 + eps)``, with ``eps`` complex Gaussian of rms 0.5 % (real and
imaginary parts each 0.5 %/sqrt(2)), seeded.

- ``frf_current.csv``: ``u_pwm -> i_vca`` (A/V) on a linear FFT-like grid,
  5 Hz to 20 kHz in 5 Hz steps, as ``frequency_hz,magnitude_db,phase_deg,coherence``.
- ``frf_position.csv``: ``u_pwm -> x`` (m/V) on a log grid, 5 Hz to 5 kHz,
  400 points, as ``freq [kHz];real;imag`` with decimal commas (a second
  format the reader must understand).

Run from the repository root: ``python tests/references/make_frf.py``.
"""

from pathlib import Path

import numpy as np

from nanotune.plant.statespace import freqresp
from nanotune.plant.vca import equivalent_parameters, vca_stage

HERE = Path(__file__).parent
NOISE = 0.005
SEED = 20241213

AMPLIFIER = {"L1": 22.5e-6, "R_L1": 0.07, "C1": 15.0e-6, "R_C1": 0.01, "C_s1": 21.0e-6, "R_s1": 1.35,
             "N": 243.0, "V_s": 16.0}
TRUE = {"R_vca": 5.52, "G": 2.10e3, "R_m": 3.30e7, "R_p": 1.15e8, "k_m": 12.40, "m": 0.0495, "k": 4.30e3,
        "d": 9.20}


def response(f_hz: np.ndarray, out: int) -> np.ndarray:
    """Exact model FRF of the true stage (out 0: x, 1: i_vca)."""
    P = vca_stage(equivalent_parameters({**AMPLIFIER, **TRUE}))
    return freqresp(P, f_hz)[:, out, 0]


def noisy(H: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``H (1 + eps)`` with 0.5 % rms complex noise."""
    eps = (rng.normal(size=H.size) + 1j * rng.normal(size=H.size)) * NOISE / np.sqrt(2)
    return H * (1 + eps)


def main() -> None:
    """Write both CSV files."""
    rng = np.random.default_rng(SEED)
    f = np.arange(5.0, 20000.0 + 1, 5.0)
    H = noisy(response(f, 1), rng)
    coh = np.full(f.size, 0.995)
    lines = ["# synthetic u_pwm -> i_vca [A/V], 0.5 % complex noise, written by make_frf.py",
             "# true: " + ", ".join(f"{k}={v:g}" for k, v in TRUE.items()),
             "frequency_hz,magnitude_db,phase_deg,coherence"]
    lines += [f"{a:.6f},{b:.10f},{c:.10f},{d:.4f}" for a, b, c, d in
              zip(f, 20 * np.log10(np.abs(H)), np.degrees(np.angle(H)), coh, strict=True)]
    (HERE / "frf_current.csv").write_text("\n".join(lines) + "\n")

    f = np.logspace(np.log10(5.0), np.log10(5000.0), 400)
    H = noisy(response(f, 0), rng)
    lines = ["% synthetic u_pwm -> x [m/V], 0.5 % complex noise, written by make_frf.py",
             "freq [kHz];real;imag"]
    lines += [f"{a / 1e3:.9e};{b:.10e};{c:.10e}".replace(".", ",") for a, b, c in zip(f, H.real, H.imag, strict=True)]
    (HERE / "frf_position.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
