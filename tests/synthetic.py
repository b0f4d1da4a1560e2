"""Synthetic measurements made as real ones are: recorded time series with drift and sensor noise, then Welch.

The motor-load stage of the measured-verdict and tuning tests: a rigid body (1 kg, ``1/(m s^2)``) with a
lightly damped non-collocated mode (60 Hz, zeta 0.005: the load's resonance, -180 deg more phase and
no antiresonance), 0.75 ms of input delay (3 samples), sampled at 4 kHz. It is excited with white
noise high-passed at 0.5 Hz (an open-loop rigid body driven at DC drifts away), its sampled position
carries a slow thermal drift and white sensor noise, and Welch's H1 with 10,000-sample Hann segments
(0.4 Hz lines) gives the FRF: coherence below 0.7 under 1 Hz (drift, leakage of the rigid body's
large low-frequency motion), above 0.8 from about 1 to 90 Hz with a dip at the unresolved mode, and
below 0.1 above about 170 Hz, where the sensor noise floor is. The truth is the same plant as a
model (``truth_plant``): the exact zero-order-hold discretisation the record was made with.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.signal

from nanotune.io.frf import write_frf
from nanotune.measure.estimate import welch_frf

FS = 4000.0
TS = 1.0 / FS
DELAY_SAMPLES = 3


def plant_tf(f_mode: float = 60.0, zeta: float = 0.005, mass: float = 1.0) -> tuple[list, list]:
    """``(num, den)`` in s of the rigid body with its non-collocated mode (m/N)."""
    w = 2 * np.pi * f_mode
    return [w**2 / mass], list(np.polymul([1.0, 0.0, 0.0], [1.0, 2 * zeta * w, w**2]))


def record(seconds: float = 60.0, seed: int = 0, f_mode: float = 60.0, zeta: float = 0.005, noise: float = 6e-7,
           drift: float = 3e-5, sign: float = 1.0, high_pass_hz: float = 0.5, gain: float = 1.0):
    """The recorded input and sampled position of one open-loop measurement.

    Returns
    -------
    u, y : numpy.ndarray
        Force (N) and position (m) at :data:`FS`.
    """
    rng = np.random.default_rng(seed)
    num, den = plant_tf(f_mode, zeta)
    b, a, _ = scipy.signal.cont2discrete((num, den), TS, method="zoh")
    n = int(seconds * FS)
    u = rng.standard_normal(n)
    if high_pass_hz:
        u = scipy.signal.sosfilt(scipy.signal.butter(2, high_pass_hz / (FS / 2), "high", output="sos"), u)
    ud = np.concatenate([np.zeros(DELAY_SAMPLES), u[:-DELAY_SAMPLES]])
    x = scipy.signal.lfilter(np.ravel(b), a, ud) * gain
    walk = np.cumsum(rng.standard_normal(n)) * drift / np.sqrt(FS)
    walk = scipy.signal.lfilter(*scipy.signal.butter(2, 0.5 / (FS / 2)), walk)
    return u, sign * (x + walk + noise * rng.standard_normal(n))


def measurement(path: Path, nperseg: int = 10_000, **kw) -> Path:
    """Write the Welch H1 FRF (with coherence) of :func:`record` as the CSV ``nanotune frf`` writes."""
    u, y = record(**kw)
    e = welch_frf(u, y, FS, nperseg, "hann", "h1")
    write_frf(Path(path), e.f_hz, e.H, "synthetic motor-load stage", e.coherence, polar=False)
    return Path(path)


def truth_plant(f_mode: float = 60.0, zeta: float = 0.005, sign: float = 1.0) -> dict:
    """The model the record was made with, as a config's ``plant`` (the delay exact: 3 samples)."""
    num, den = plant_tf(f_mode, zeta)
    return {"kind": "transfer_function", "num": [sign * num[0]], "den": [float(d) for d in den],
            "delay_s": DELAY_SAMPLES * TS}
