"""Noise sources of a config as PSD models: white, table, quantisation, Welch estimate of a record.

A time series (``noise[*].timeseries``) reaches this layer as its samples and
sample rate (the loader reads the file); its PSD is the one-sided Welch
estimate of :func:`nanotune.noise.psd.welch`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.config.schema import Config, NoiseSpec
from nanotune.noise.psd import PsdModel, aliasing_factor, quantisation_psd, welch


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


def psd_points(spec: NoiseSpec) -> np.ndarray | None:
    """The tabulated PSD of a source as an ``(n, 2)`` array ``[f_hz, psd]``, or ``None`` for a level.

    Parameters
    ----------
    spec : NoiseSpec
        The source; a time series needs its ``samples`` and ``rate_hz``.

    Returns
    -------
    numpy.ndarray or None
        Frequencies in Hz and one-sided PSD in unit^2/Hz (a time series: its Welch estimate).
    """
    ts = spec.timeseries
    if ts is not None:
        f, P = welch(np.asarray(ts.samples, dtype=float), ts.rate_hz, ts.nperseg, ts.detrend)
        return np.column_stack([f, P])
    pts = spec.table_points()
    return None if pts is None else np.asarray(pts, dtype=float)


def psd_model(spec: NoiseSpec, Ts: float) -> PsdModel:
    """The PSD model of a source (aliasing factor and band applied).

    Parameters
    ----------
    spec : NoiseSpec
        The source.
    Ts : float
        Sample time in s (quantisation spreads over ``0 ... 1/(2 Ts)``; eq. 23 uses it).

    Returns
    -------
    PsdModel
        The one-sided PSD in unit^2/Hz.
    """
    factor = aliasing_factor(spec.aliasing.cutoff_hz, Ts) if spec.aliasing else 1.0
    band = tuple(spec.band_hz) if spec.band_hz else None
    if spec.quantization is not None:
        return PsdModel(white=quantisation_psd(spec.quantization.lsb, 0.5 / Ts), factor=factor, band_hz=band)
    if spec.white is not None:
        return PsdModel(white=spec.white, factor=factor, band_hz=band)
    if spec.periodic is not None:
        return PsdModel(white=0.0)
    arr = psd_points(spec)
    return PsdModel(table_f_hz=arr[:, 0], table_psd=arr[:, 1], factor=factor, band_hz=band)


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


def noise_sources(cfg: Config) -> tuple[NoiseSource, ...]:
    """The config's noise sources as PSD models.

    Parameters
    ----------
    cfg : Config
        Validated config.

    Returns
    -------
    tuple of NoiseSource
        In config order.
    """
    sampled = cfg.analysis.domain != "continuous"
    return tuple(NoiseSource(n.name, n.location, psd_model(n, cfg.sampling.Ts),
                             sampled_lines(n.periodic.lines(), cfg.sampling.Ts) if n.periodic is not None and sampled
                             else n.periodic.lines() if n.periodic is not None else ()) for n in cfg.noise)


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
