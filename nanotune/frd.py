"""The one frequency-response type: what a file holds, what an estimator returns, what a measured plant and a fit take.

:class:`Frf` -- frequencies, the complex response, coherence and standard deviation per line where
known, where it came from (a file, an estimator and its averages, the sample rate) -- and which of its
lines carry loop information, its trusted band (:func:`trusted_lines`, :func:`trusted_band`). At the
bottom of the layers (numpy only): ``io`` reads files into it, ``measure`` estimates it, ``analysis``,
``fit`` and the reports take it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: lines with a coherence below this are noise: outside the trusted band (settable: plant.trust_coherence)
TRUST_COHERENCE = 0.5
#: the trusted band starts and ends with a run of this many trusted lines
TRUST_RUN = 5


@dataclass(frozen=True)
class Frf:
    """A measured frequency response.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies in Hz, strictly increasing.
    H : numpy.ndarray
        Complex response (unit of the transfer, e.g. A/V).
    coherence : numpy.ndarray or None
        Coherence (1), if measured.
    file : str
        Source file.
    std : numpy.ndarray or None
        Standard deviation of ``H`` per point (its unit), if known.
    sample_rate_hz : float or None
        The sample rate of the measurement, Hz, when known (an estimate's; a file's when its comment
        says it, ``sampled at N Hz``, as ``nanotune frf`` writes it).
    method : str or None
        How it was estimated: ``periodic``, ``h1`` or ``h2`` (``None``: read from a file).
    averages : int or None
        Periods (periodic) or Welch segments averaged, where known.
    """

    f_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray | None
    file: str = ""
    std: np.ndarray | None = None
    sample_rate_hz: float | None = None
    method: str | None = None
    averages: int | None = None

    def trusted(self, threshold: float = TRUST_COHERENCE) -> np.ndarray:
        """:func:`trusted_lines` of this FRF: coherence at least ``threshold``, ``|H|`` beyond two std."""
        return trusted_lines(self.H, self.coherence, self.std, threshold)

    def trusted_band(self, threshold: float = TRUST_COHERENCE) -> tuple[float, float] | None:
        """Its trusted band, Hz (:func:`trusted_band` of :meth:`trusted`), ``None`` without one."""
        idx = trusted_band(self.f_hz, self.trusted(threshold))
        return None if idx is None else (float(self.f_hz[idx[0]]), float(self.f_hz[idx[1]]))

    def with_averages(self, n: int) -> Frf:
        """The FRF with Bendat and Piersol's std from its coherence and ``n`` averages, where it has none.

        ``std/|H| = sqrt((1 - coh)/(2 n coh))`` (a Welch H1 estimate of ``n`` segments); unchanged
        without a coherence or with a std of its own.
        """
        if self.std is not None or self.coherence is None or n < 1:
            return self
        c = np.clip(self.coherence, 1e-12, 1.0)
        return replace(self, std=np.abs(self.H) * np.sqrt((1 - c) / (2 * n * c)), averages=n)

    @classmethod
    def from_data(cls, d) -> Frf:
        """The FRF of a config's inlined measurement (``f_hz``, ``real``, ``imag``, ``coherence``, ``std``, ``file``).

        Sorted by frequency (a file is sorted when read; data written into a config by hand need not be).
        """
        f = np.asarray(d.f_hz, dtype=float)
        order = np.argsort(f)
        H = (np.asarray(d.real, dtype=float) + 1j * np.asarray(d.imag, dtype=float))[order]

        def column(v):
            return None if v is None else np.asarray(v, dtype=float)[order]

        return cls(f[order], H, column(d.coherence), d.file, column(d.std))

    def band(self, f_min: float | None, f_max: float | None) -> Frf:
        """The points inside ``[f_min, f_max]`` (Hz)."""
        m = np.ones(self.f_hz.size, dtype=bool)
        if f_min is not None:
            m &= self.f_hz >= f_min
        if f_max is not None:
            m &= self.f_hz <= f_max
        coh = self.coherence[m] if self.coherence is not None else None
        return replace(self, f_hz=self.f_hz[m], H=self.H[m], coherence=coh,
                       std=self.std[m] if self.std is not None else None)


def trusted_lines(H: np.ndarray, coherence: np.ndarray | None, std: np.ndarray | None,
                  threshold: float = TRUST_COHERENCE) -> np.ndarray:
    """Which lines carry loop information: coherence at least ``threshold`` and ``|H|`` beyond two standard deviations.

    Parameters
    ----------
    H : numpy.ndarray
        The FRF.
    coherence, std : numpy.ndarray or None
        Its coherence and standard deviation per line, where known.
    threshold : float
        The coherence limit (1).

    Returns
    -------
    numpy.ndarray
        A boolean mask.
    """
    ok = np.ones(H.size, dtype=bool)
    if coherence is not None:
        ok &= np.asarray(coherence) >= threshold
    if std is not None:
        ok &= np.abs(H) > 2.0 * np.asarray(std)
    return ok


def trusted_band(f_hz: np.ndarray, ok: np.ndarray, run: int = TRUST_RUN) -> tuple[int, int] | None:
    """Indices ``(first, last)`` of the trusted band: from the first to the last run of ``run`` trusted lines.

    Parameters
    ----------
    f_hz : numpy.ndarray
        The lines, Hz.
    ok : numpy.ndarray
        :func:`trusted_lines`.
    run : int
        The length of a run of trusted lines that opens and closes the band.

    Returns
    -------
    tuple of int or None
        The band's first and last index, ``None`` when no run is that long.

    Examples
    --------
    >>> ok = np.array([0, 1, 1, 1, 1, 1, 1, 0, 0, 0], dtype=bool)
    >>> trusted_band(np.arange(10.0), ok, run=3)  # the first and the last line of the longest trusted run
    (1, 6)
    """
    n = ok.size
    run = min(run, n)
    if run == 0:
        return None
    c = np.concatenate([[0], np.cumsum(ok.astype(int))])
    full = np.nonzero(c[run:] - c[:-run] == run)[0]  # windows [i, i + run) all trusted
    if full.size == 0:
        return None
    return int(full[0]), int(full[-1] + run - 1)


__all__ = ["Frf", "TRUST_COHERENCE", "TRUST_RUN", "trusted_band", "trusted_lines"]
