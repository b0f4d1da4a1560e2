"""An incremental encoder's quadrature signals and the position error their imperfections leave.

Heydemann's model of the two signals (:mod:`nanotune.encoder.heydemann` fits it):
``A = a cos(phi) + offset_a``, ``B = b sin(phi + phase_rad) + offset_b`` with ``phi = 2 pi x / period``.
The target interpolates ``x = period / (2 pi) atan2(B, A)`` (uncorrected) or, with a fitted model,
inverts it first: ``cos phi = (A - offset_a) / a``, ``sin phi = ((B - offset_b) / b - cos phi
sin(phase_rad)) / cos(phase_rad)`` (corrected). Offsets leave an error at the signal period's first
harmonic, an amplitude mismatch or a quadrature error at its second.
"""

from __future__ import annotations

import numpy as np

#: the model's parameters, in the order of :data:`nanotune.encoder.heydemann.NAMES`
NAMES = ("a", "b", "phase_rad", "offset_a", "offset_b")
#: an ideal encoder
IDEAL = {"a": 1.0, "b": 1.0, "phase_rad": 0.0, "offset_a": 0.0, "offset_b": 0.0}


def quadrature_signals(phi: np.ndarray, v: dict) -> tuple[np.ndarray, np.ndarray]:
    """The signals ``A``, ``B`` at the phases ``phi`` (rad) of a model ``v`` (:data:`NAMES`)."""
    return v["a"] * np.cos(phi) + v["offset_a"], v["b"] * np.sin(phi + v["phase_rad"]) + v["offset_b"]


def corrected_phase(A: np.ndarray, B: np.ndarray, v: dict | None) -> np.ndarray:
    """The phase the target reads from ``A``, ``B`` (rad, in ``(-pi, pi]``): corrected by ``v``, or raw (``None``)."""
    if v is None:
        return np.arctan2(B, A)
    c = (A - v["offset_a"]) / v["a"]
    s = ((B - v["offset_b"]) / v["b"] - c * np.sin(v["phase_rad"])) / np.cos(v["phase_rad"])
    return np.arctan2(s, c)


def interpolation_error(x: np.ndarray, period_m: float, v: dict, correction: dict | None = None) -> np.ndarray:
    """The position error ``x_read - x`` of an encoder with signals ``v``, read raw or corrected.

    Parameters
    ----------
    x : numpy.ndarray
        True positions (position unit).
    period_m : float
        The signal period (position unit).
    v : dict
        The encoder's signal model (:data:`NAMES`).
    correction : dict, optional
        The model the target corrects with (a fit of ``v``); ``None``: uncorrected.

    Returns
    -------
    numpy.ndarray
        The error at each position, position unit (small: the phase difference is wrapped to ``(-pi, pi]``).

    Examples
    --------
    >>> e = interpolation_error(np.array([0.0, 1.0, 2.5]), 4.0, IDEAL)  # an ideal encoder reads exactly
    >>> bool(np.all(np.abs(e) < 1e-12))
    True
    """
    phi = 2 * np.pi * np.asarray(x, dtype=float) / period_m
    read = corrected_phase(*quadrature_signals(phi, v), correction)
    return np.angle(np.exp(1j * (read - phi))) * period_m / (2 * np.pi)


def error_harmonics(period_m: float, v: dict, count: int = 4, correction: dict | None = None,
                    samples: int = 4096) -> np.ndarray:
    """The amplitudes of harmonics ``1 ... count`` of the signal period in :func:`interpolation_error`.

    Parameters
    ----------
    period_m : float
        The signal period.
    v, correction : dict
        As :func:`interpolation_error`.
    count : int
        Harmonics.
    samples : int
        Samples of one period (the DFT).

    Returns
    -------
    numpy.ndarray
        Amplitudes, position unit.
    """
    x = np.arange(samples) / samples * period_m
    E = np.fft.rfft(interpolation_error(x, period_m, v, correction)) / samples
    return 2 * np.abs(E[1:count + 1])


__all__ = ["IDEAL", "NAMES", "corrected_phase", "error_harmonics", "interpolation_error", "quadrature_signals"]
