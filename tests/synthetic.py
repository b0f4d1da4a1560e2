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
    """``(num, den)`` in s of the rigid body with its non-collocated mode (m/N).

    Two masses coupled by a spring and a damper, driven on one and measured on the other: with the
    coupling's damping proportional to its stiffness this is exactly the modal form
    ``1/(M s^2) - (1/(M w^2)) w^2/(s^2 + 2 zeta w s + w^2) = (2 zeta w s + w^2) / (M s^2 (s^2 + 2 zeta w s + w^2))``
    (a rigid body and a mode of the opposite sign: no antiresonance).
    """
    w = 2 * np.pi * f_mode
    return [2 * zeta * w / mass, w**2 / mass], list(np.polymul([1.0, 0.0, 0.0], [1.0, 2 * zeta * w, w**2]))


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
    write_frf(Path(path), e.f_hz, e.H, f"synthetic motor-load stage ({e.averages} averages) sampled at {FS:g} Hz",
              e.coherence, e.std, polar=False)
    return Path(path)


def truth_plant(f_mode: float = 60.0, zeta: float = 0.005, sign: float = 1.0) -> dict:
    """The model the record was made with, as a config's ``plant`` (the delay exact: 3 samples)."""
    num, den = plant_tf(f_mode, zeta)
    return {"kind": "transfer_function", "num": [float(sign * x) for x in num], "den": [float(d) for d in den],
            "delay_s": DELAY_SAMPLES * TS}


def sampled_response(f_hz: np.ndarray, f_mode: float = 60.0, zeta: float = 0.005) -> np.ndarray:
    """The motor-load stage's exact sampled response (ZOH, 3 samples of delay) at ``f_hz``, m/N."""
    num, den = plant_tf(f_mode, zeta)
    b, a, _ = scipy.signal.cont2discrete((num, den), TS, method="zoh")
    z = np.exp(2j * np.pi * np.asarray(f_hz, dtype=float) * TS)
    return np.polyval(np.ravel(b), z) / np.polyval(a, z) * z ** (-DELAY_SAMPLES)


def periodic_measurement(path: Path, f_mode: float = 60.0, seed: int = 0, noise: float = 0.01, periods: int = 10,
                         df_hz: float = 0.4, f_max_hz: float = 400.0, floor_hz: float = 150.0,
                         drift_hz: float = 0.8) -> Path:
    """The FRF a periodic multisine measurement in closed loop gives of the stage, written as ``nanotune frf`` does.

    A periodic excitation measured over whole periods has no leakage: each line samples the stage's
    response exactly, and its error is the noise averaged over ``periods`` periods. Here that error is
    complex Gaussian, ``noise`` (1 %) of ``|H|`` in the band, growing below ``drift_hz`` as ``1/f^2``
    (the thermal drift's spectrum) and above the sensor's noise floor (a constant level, ``noise``
    times ``|H(floor_hz)|``, against ``|H|`` falling as ``1/f^2`` and faster beyond the mode); the
    coherence is Bendat and Piersol's ``1/(1 + 2 P r^2)`` of that relative error ``r`` over ``P``
    periods (so that it falls at both ends as a measurement's does), the std column ``r |H|``.
    """
    rng = np.random.default_rng(seed)
    f = np.arange(df_hz, f_max_hz + df_hz / 2, df_hz)
    H = sampled_response(f, f_mode)
    floor = noise * np.abs(sampled_response(np.array([floor_hz]), f_mode))[0]
    sd = np.hypot(noise * np.abs(H) * (1.0 + (drift_hz / f) ** 2), floor)
    Hm = H + sd * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    r = sd / np.abs(H)
    write_frf(Path(path), f, Hm, f"synthetic motor-load stage, periodic ({periods} averages) sampled at {FS:g} Hz",
              1.0 / (1.0 + 2 * periods * r**2), sd, polar=False)
    return Path(path)


#: the two-mode piezo stage of the nonlinearity test: (f_hz, zeta, static compliance m/V), sampled at 20 kHz
PIEZO_MODES = ((420.0, 0.02, 1.0e-6), (1800.0, 0.03, -8.0e-8))
PIEZO_FS = 20_000.0


def piezo_tf(modes=PIEZO_MODES) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` in s of ``sum g w^2/(s^2 + 2 zeta w s + w^2)``."""
    num, den = np.zeros(1), np.ones(1)
    for f, z, g in modes:
        w = 2 * np.pi * f
        d = np.array([1.0, 2 * z * w, w**2])
        num = np.polyadd(np.polymul(num, d), np.polymul([g * w**2], den))
        den = np.polymul(den, d)
    return num, den


def piezo_record(periods: int = 8, period_s: float = 0.5, quadratic: float = 0.01, noise: float = 0.3e-9,
                 seed: int = 0, amplitude: float = 2.0):
    """A periodic multisine (20 Hz to 5 kHz, log lines) through the piezo stage, its position with a quadratic term.

    ``quadratic`` is the rms of the quadratic term ``c x^2`` against the rms of ``x`` (0.01: a 1 %
    nonlinearity, small for a piezo); ``noise`` the sensor's white noise, m rms.

    Returns
    -------
    u, y : numpy.ndarray
        Drive (V) and measured position (m) at :data:`PIEZO_FS`, whole periods.
    """
    from nanotune.measure.excitation import multisine

    ex = multisine(20.0, 5000.0, PIEZO_FS, period_s, periods, amplitude, "schroeder", "log", 60)
    num, den = piezo_tf()
    b, a, _ = scipy.signal.cont2discrete((num, den), 1 / PIEZO_FS, method="zoh")
    u = ex.u
    x = scipy.signal.lfilter(np.ravel(b), a, np.concatenate([[0.0], u[:-1]]))  # one sample of computation delay
    sq = x**2 - np.mean(x**2)
    c = quadratic * np.std(x) / np.std(sq) if quadratic else 0.0
    rng = np.random.default_rng(seed)
    return u, x + c * sq + noise * rng.standard_normal(x.size)
