"""Write the SYNTHETIC measured FRFs of ``configs/measured_stage.yaml``: a piezo flexure stage, as measured.

The stage stands in for a user's own: a piezo-driven flexure with its amplifier, known to
nanotune only through measurements. The "truth" behind them (never read by the config) is

- the analogue plant, position per DAC volt: two modes and the amplifier's pole,
  ``G(s) = [k1 w1^2/(s^2 + 2 z1 w1 s + w1^2) + k2 w2^2/(s^2 + 2 z2 w2 s + w2^2)] * wa/(s + wa)``
  with ``k1 = 1.0 um/V``, ``f1 = 780 Hz``, ``z1 = 0.012``; ``k2 = -0.06 um/V``, ``f2 = 2.9 kHz``,
  ``z2 = 0.02``; ``fa = 6 kHz`` (the unloaded stage), and ``f1 = 690 Hz``, ``f2 = 2.75 kHz`` with
  a payload (the loaded stage);
- the real-time target: 20 kHz sampling, a zero-order hold on the DAC and one sample of
  computation delay between the measurement and the command it leads to;
- a capacitive sensor with 0.2 nm rms white noise on the sampled position.

The experiment is the one ``docs/measure.md`` walks through: ``nanotune excite multisine`` with
Schroeder phases on 400 log-spaced lines per decade from 0.5 Hz to 9.9 kHz (lines 0.6 % apart,
so that the first mode's half-power band, 2.4 % wide, holds four), the amplitude shaped to rise
12-fold from 300 Hz to 9.9 kHz where the stage rolls off (``--shape``), a 2 s period, 6 periods
of 0.4 V peak (the first dropped as the transient); the target records ``u`` and the
sampled position ``x``; ``nanotune frf`` averages the periods. The FRFs are therefore from the
command value to the sampled measurement -- ``measured: sampled``: hold and delay inside.

Run from the repository root: ``python configs/data/make_measured_stage.py``
(``--signals DIR`` also writes the recorded time series, ``measured_stage_<load>_signals.csv``, for
``nanotune frf DIR/measured_stage_unloaded_signals.csv --input u --output x --period-s 2``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import scipy.signal

from nanotune.io.frf import write_frf
from nanotune.measure.estimate import periodic_frf
from nanotune.measure.excitation import multisine

HERE = Path(__file__).parent
FS_HZ = 20_000.0
PERIOD_S, PERIODS, AMPLITUDE_V = 2.0, 6, 0.4
F_MIN_HZ, F_MAX_HZ, PER_DECADE = 0.5, 9_900.0, 400
#: more energy where the stage rolls off (``nanotune excite --shape``): gain 1 up to 300 Hz, 12 at 9.9 kHz
SHAPE = np.array([[300.0, 1.0], [3_000.0, 5.0], [9_900.0, 12.0]])
NOISE_M = 0.2e-9
SEED = 2026
STAGES = {"unloaded": (780.0, 2_900.0), "loaded": (690.0, 2_750.0)}


def analogue_plant(f1_hz: float, f2_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """``G(s)`` (m/V) of the module docstring as ``(num, den)``."""
    w1, w2, wa = 2 * np.pi * f1_hz, 2 * np.pi * f2_hz, 2 * np.pi * 6_000.0
    k1, k2, z1, z2 = 1.0e-6, -0.06e-6, 0.012, 0.02
    d1, d2 = [1.0, 2 * z1 * w1, w1**2], [1.0, 2 * z2 * w2, w2**2]
    modes = np.polyadd(np.polymul([k1 * w1**2], d2), np.polymul([k2 * w2**2], d1))
    return np.polymul(modes, [wa]), np.polymul(np.polymul(d1, d2), [1.0, wa])


def record(f1_hz: float, f2_hz: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The experiment: time (s), command ``u`` (V) and sampled position ``x`` (m, with sensor noise)."""
    ex = multisine(F_MIN_HZ, F_MAX_HZ, FS_HZ, PERIOD_S, PERIODS, AMPLITUDE_V, "schroeder", "log", PER_DECADE,
                   shape=SHAPE)
    num, den = analogue_plant(f1_hz, f2_hz)
    bd, ad, _ = scipy.signal.cont2discrete((num, den), 1.0 / FS_HZ, method="zoh")
    delayed = np.concatenate([[0.0], ex.u[:-1]])  # one sample of computation delay
    x = scipy.signal.lfilter(np.ravel(bd), ad, delayed)
    x += np.random.default_rng(seed).standard_normal(x.size) * NOISE_M
    return ex.t_s, ex.u, x


def main() -> None:
    """Write ``measured_stage_unloaded.csv`` and ``measured_stage_loaded.csv`` (and the signals with --signals)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--signals", type=Path, help="also write the recorded time series into this folder")
    args = ap.parse_args()
    n = int(round(PERIOD_S * FS_HZ))
    for j, (load, (f1, f2)) in enumerate(STAGES.items()):
        t, u, x = record(f1, f2, SEED + j)
        est = periodic_frf(u, x, FS_HZ, n, skip=1)
        out = HERE / f"measured_stage_{load}.csv"
        write_frf(out, est.f_hz, est.H,
                  f"SYNTHETIC measured FRF of a piezo flexure stage ({load}), x per u [m/V], sampled at "
                  f"{FS_HZ:g} Hz (hold and one sample of delay inside): configs/data/make_measured_stage.py",
                  coherence=est.coherence, std=est.std, polar=False)
        print(f"wrote {out} ({est.f_hz.size} lines, {est.f_hz[0]:g} to {est.f_hz[-1]:g} Hz)")
        if args.signals is not None:
            args.signals.mkdir(parents=True, exist_ok=True)
            sig = args.signals / f"measured_stage_{load}_signals.csv"
            np.savetxt(sig, np.column_stack([t, u, x]), delimiter=",", header="time_s,u,x", comments="",
                       fmt="%.10g")
            print(f"wrote {sig}")


if __name__ == "__main__":
    main()
