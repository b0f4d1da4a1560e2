"""Write the SYNTHETIC external-disturbance PSD ``dext_synthetic.csv``.

The paper measures d_ext and shows it only as a plot, so nanotune ships a
documented stand-in: floor displacement with a constant-velocity spectrum,
``S_floor(f) = S0 (1 Hz / f)^2`` m^2/Hz, transmitted to the mover through the
flexure, ``H(s) = (d s + k)/(m s^2 + d s + k)`` (resonance at
``sqrt(k/m)/2 pi`` = 47 Hz for the Table II values), so that
``d_ext = |H|^2 S_floor``. ``S0`` is chosen so that the Table II LQG+I
controller totals 0.6 nm rms over the config's band (the paper's figure),
with the current-sensor noise included.

Run from the repository root: ``python configs/data/make_dext_synthetic.py``.
"""

from pathlib import Path

import numpy as np
import yaml

from nanotune.config import load_config
from nanotune.pipeline.system import analyse_config, build_system

HERE = Path(__file__).parent
TARGET_RMS_M = 0.6e-9


def shape(f_hz: np.ndarray, m: float, k: float, d: float) -> np.ndarray:
    """Unscaled PSD shape (S0 = 1 m^2/Hz at 1 Hz)."""
    s = 2j * np.pi * f_hz
    H = (d * s + k) / (m * s**2 + d * s + k)
    return np.abs(H) ** 2 * (1.0 / f_hz) ** 2


def main() -> None:
    """Write the table, unscaled first, then scaled to the 0.6 nm target."""
    cfg_path = HERE.parent / "pechgraber2024.yaml"
    f = np.logspace(-1, np.log10(25e3), 241)
    out = HERE / "dext_synthetic.csv"
    plant = yaml.safe_load(cfg_path.read_text())["plant"]
    m, k, d = (float(plant[x]) for x in ("m", "k", "d"))
    base = shape(f, m, k, d)
    np.savetxt(out, np.column_stack([f, base]), delimiter=",", header="frequency_hz,psd_m2_per_hz",
               comments="", fmt="%.6e")
    res = {a.name: a for a in analyse_config(build_system(load_config(cfg_path).config), ["lqg_i"])}
    rms = res["lqg_i"].budget.rms_m
    scale = (TARGET_RMS_M**2 - rms["current_sensor"] ** 2) / rms["external"] ** 2
    header = ("# SYNTHETIC d_ext: |(d s + k)/(m s^2 + d s + k)|^2 * S0 * (1 Hz/f)^2, "
              f"S0 = {scale:.4e} m^2/Hz, m={m}, k={k}, d={d}\n"
              "# written by configs/data/make_dext_synthetic.py; scaled to 0.6 nm rms for lqg_i (Table II)\n"
              "frequency_hz,psd_m2_per_hz")
    np.savetxt(out, np.column_stack([f, base * scale]), delimiter=",", header=header, comments="", fmt="%.6e")
    print(f"S0 = {scale:.4e} m^2/Hz written to {out}")


if __name__ == "__main__":
    main()
