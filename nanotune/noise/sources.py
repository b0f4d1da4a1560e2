"""Noise sources as PSD models at loop locations, their spectra on a grid and their spectral lines.

The config's sources become :class:`NoiseSource` objects in :mod:`nanotune.kinds.noise_sources` (the
spec of each PSD form translated there); this module knows only models and arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.noise.psd import PsdModel


@dataclass(frozen=True)
class NoiseSource:
    """A named noise source at a loop location.

    Attributes
    ----------
    name : str
        Name used in reports.
    location : str
        One of :data:`nanotune.noise.locations.LOCATIONS`.
    psd : PsdModel
        One-sided PSD of the source (unit^2/Hz, see :mod:`nanotune.noise.locations`).
    lines : tuple
        Spectral lines ``((f_hz, amplitude), ...)`` of a periodic source (its PSD is zero).
    """

    name: str
    location: str
    psd: PsdModel
    lines: tuple = ()


#: locations whose source enters through the sampler (or is itself a sampled signal): above the Nyquist
#: frequency its spectrum is periodic, the image of the band [0, f_N]
SAMPLED_LOCATIONS = ("position_sensor", "current_sensor", "input_voltage", "reference")


def folded(f_hz: np.ndarray, Ts: float) -> np.ndarray:
    """Frequencies folded into ``[0, f_N]``: ``|((f + f_N) mod f_s) - f_N|`` (Hz)."""
    fs = 1.0 / Ts
    return np.abs(np.mod(np.asarray(f_hz, dtype=float) + fs / 2, fs) - fs / 2)


def source_psd(src: NoiseSource, f_hz: np.ndarray, Ts: float, periodic: bool) -> np.ndarray:
    """A source's PSD on a grid (unit^2/Hz); with ``periodic``, sampled sources repeat above Nyquist.

    Parameters
    ----------
    src : NoiseSource
        The source.
    f_hz : numpy.ndarray
        Frequencies in Hz (possibly above the Nyquist frequency).
    Ts : float
        Sample time in s.
    periodic : bool
        Whether the analysis is hybrid: a sampled signal (:data:`SAMPLED_LOCATIONS`) has a periodic
        spectrum; an output disturbance is continuous and is evaluated as it is.

    Returns
    -------
    numpy.ndarray
        One-sided PSD.
    """
    if periodic and src.location in SAMPLED_LOCATIONS:
        return src.psd(folded(f_hz, Ts))
    return src.psd(f_hz)


def sampled_lines(lines: tuple, Ts: float) -> tuple:
    """Spectral lines of a sampled sensor error as the controller sees them: folded into ``[0, f_N]``.

    A position-sensor error is measured at the sampling instants: a harmonic above the Nyquist
    frequency reaches the loop at its alias ``|((f + f_N) mod f_s) - f_N|`` with its amplitude (a
    real sampled sensor does not drop it); lines that fold onto one frequency add in power
    (independent phases). A line folding to DC lies outside every rms band.

    Parameters
    ----------
    lines : tuple
        ``((f_hz, amplitude), ...)``.
    Ts : float
        Sample time in s.

    Returns
    -------
    tuple
        The folded lines.
    """
    out = []
    for f, a in lines:
        fa = float(folded(np.array([f]), Ts)[0])
        out.append((fa if fa > 0 else 0.0, a))
    return tuple(out)
