"""The config's noise sources as the core's PSD models (the one place that reads a noise spec).

Each PSD form of ``noise[*]`` -- ``white``, ``table``, ``quantization``, ``timeseries`` (its
samples and rate, read by the loader, estimated by Welch: :func:`nanotune.noise.psd.welch`),
``periodic`` (spectral lines) -- becomes a :class:`~nanotune.noise.sources.NoiseSource`.
"""

from __future__ import annotations

import numpy as np

from nanotune.config.schema import Config, NoiseSpec
from nanotune.measure.quadrature import error_harmonics
from nanotune.noise.psd import PsdModel, aliasing_factor, quantisation_psd, welch
from nanotune.noise.sources import NoiseSource, sampled_lines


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

    def lines(n) -> tuple:
        if n.periodic is None:
            return ()
        out = n.periodic.lines(periodic_amplitudes(n.periodic))
        return sampled_lines(out, cfg.sampling.Ts) if sampled else out

    return tuple(NoiseSource(n.name, n.location, psd_model(n, cfg.sampling.Ts), lines(n)) for n in cfg.noise)


#: harmonics of the signal period an encoder's signals are expanded in
SIGNAL_HARMONICS = 8


def periodic_amplitudes(spec) -> tuple:
    """The harmonic amplitudes of a periodic source: given, or those of its encoder signals (position unit)."""
    if spec.signals is None:
        return tuple(spec.harmonics_m)
    amps = error_harmonics(spec.period_m, spec.signals.model_dump(), SIGNAL_HARMONICS)
    return tuple(float(a) if a > 1e-6 * amps.max() else 0.0 for a in amps)


__all__ = ["noise_sources", "periodic_amplitudes", "psd_model", "psd_points"]
