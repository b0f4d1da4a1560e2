"""One-sided PSD models: white, tabulated (log-log interpolated), aliasing factor (eq. 23)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def aliasing_factor(cutoff_hz: float, Ts: float) -> float:
    """``k_alias = pi f_c Ts`` of eq. (23): noise folded in by sampling behind a first-order filter.

    Parameters
    ----------
    cutoff_hz : float
        Cut-off of the first-order anti-aliasing filter in Hz.
    Ts : float
        Sample time in s.

    Returns
    -------
    float
        Factor on the PSD (1); ``2 pi`` for 100 kHz at 20 us.
    """
    return float(np.pi * cutoff_hz * Ts)


def quantisation_psd(lsb: float, f_nyquist_hz: float) -> float:
    """White PSD of uniform quantisation: ``LSB^2 / 12`` spread over ``0 ... f_N``.

    Parameters
    ----------
    lsb : float
        Quantisation step in the signal's unit.
    f_nyquist_hz : float
        Nyquist frequency in Hz.

    Returns
    -------
    float
        One-sided PSD in unit^2/Hz.
    """
    return float(lsb**2 / 12.0 / f_nyquist_hz)


@dataclass(frozen=True)
class PsdModel:
    """A one-sided PSD: white level or a log-log interpolated table, times a factor.

    Attributes
    ----------
    white : float or None
        Constant level in unit^2/Hz.
    table_f_hz, table_psd : numpy.ndarray or None
        Frequencies (Hz) and PSD values (unit^2/Hz) of a table; outside the
        table the end values are held.
    factor : float
        Multiplier (e.g. the aliasing factor of eq. 23).
    band_hz : tuple or None
        ``(f_lo, f_hi)`` in Hz outside which the PSD is zero.
    """

    white: float | None = None
    table_f_hz: np.ndarray | None = None
    table_psd: np.ndarray | None = None
    factor: float = 1.0
    band_hz: tuple | None = None

    def beyond_table(self, f_hz: np.ndarray) -> np.ndarray:
        """The PSD without extrapolation: zero above the last tabulated frequency (unit^2/Hz)."""
        out = self(f_hz)
        if self.table_f_hz is not None:
            out = np.where(np.asarray(f_hz) <= self.table_f_hz[-1] * (1 + 1e-12), out, 0.0)
        return out

    def __call__(self, f_hz: np.ndarray) -> np.ndarray:
        """Evaluate the PSD in unit^2/Hz at ``f_hz`` (Hz)."""
        f_hz = np.asarray(f_hz, dtype=float)
        if self.white is not None:
            out = np.full(f_hz.shape, self.white * self.factor)
        else:
            # log-log interpolation; a table with zeros (a Welch estimate) is interpolated linearly
            if np.all(self.table_psd > 0):
                # below the table the first value is held (also at f = 0, where a folded spectrum can land)
                lf = np.log(np.maximum(f_hz, self.table_f_hz[0]))
                out = self.factor * np.exp(np.interp(lf, np.log(self.table_f_hz), np.log(self.table_psd)))
            else:
                out = self.factor * np.interp(f_hz, self.table_f_hz, self.table_psd)
        if self.band_hz is not None:
            out = np.where((f_hz >= self.band_hz[0]) & (f_hz <= self.band_hz[1]), out, 0.0)
        return out


def _add_power(P: np.ndarray, F: np.ndarray) -> None:
    """``P += |F|^2``, the squares in double."""
    P += np.square(F.real, dtype=float)
    P += np.square(F.imag, dtype=float)


def band_mask(f_hz: np.ndarray, f1: float, f2: float) -> np.ndarray:
    """Boolean mask of the grid points inside ``[f1, f2]`` (Hz), its edges included to 1e-12 relative."""
    return (f_hz >= f1 * (1 - 1e-12)) & (f_hz <= f2 * (1 + 1e-12))


def welch(x: np.ndarray, fs: float, nperseg: int | None = None, detrend: str = "constant",
          axis: int = -1, band_hz: tuple[float, float] | None = None,
          mix: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """One-sided Welch PSD of a record, Hann window, 50 % overlap, density scaling.

    ``scaling="density"`` divides by the window's noise-power bandwidth, so
    that ``int P df`` equals the record's variance (the window correction).
    The estimate is ``scipy.signal.welch``'s (periodic Hann window, segments
    starting every ``nperseg - nperseg // 2`` samples, the tail that fills no
    segment dropped, mean over segments), computed here per segment and block
    of columns: no padded copy of the record, and a ``float32`` record (the
    simulated error between samples) is transformed in single precision, its
    own precision, with the mean removed and the powers summed in double.

    Parameters
    ----------
    x : numpy.ndarray
        Samples (unit).
    fs : float
        Sample rate in Hz.
    nperseg : int, optional
        Segment length (default: the record in 8 segments).
    detrend : {"constant", "linear"}
        Detrending per segment.
    axis : int
        The time axis of a 2-D ``x`` (``0``: one record per column, all in one call).
    band_hz : tuple of float, optional
        ``(f1, f2)`` in Hz: only the frequencies in ``[f1, f2]`` (as
        :func:`band_mask` takes them) and their PSD are kept (a long record's
        band rms without the powers of every line).
    mix : numpy.ndarray, optional
        ``(C, D)``: the PSD of the records ``x @ mix`` (a 2-D ``x``, ``axis=0``) without forming them:
        the detrending, the window and the transform are linear, so each segment's transforms of
        ``x`` are combined by ``mix`` (in ``x``'s precision) before their powers are taken.

    Returns
    -------
    f, P : numpy.ndarray
        Frequencies in Hz (without 0) and PSD in unit^2/Hz (for ``axis=0`` one column per record).
    """
    import scipy.fft

    x = np.asarray(x)
    if x.dtype != np.float32:
        x = x.astype(float, copy=False)
    if mix is not None and (x.ndim != 2 or axis not in (0, -2) or mix.shape[0] != x.shape[1]):
        raise ValueError(f"mix {np.shape(mix)} needs a 2-D record with its columns as rows, time on axis 0")
    X = np.moveaxis(x, axis, 0)
    shape = X.shape[1:] if mix is None else (mix.shape[1],)
    X = X.reshape(X.shape[0], -1)
    size = X.shape[0]
    n = min(nperseg or max(16, size // 8), size)
    step = n - n // 2
    starts = range(0, size - n + 1, step)
    w = (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)).astype(X.dtype)
    t = (np.arange(n) - (n - 1) / 2) / n if detrend == "linear" else None
    idx = np.arange(1, n // 2 + 1)  # the lines kept: every one but 0, or those in the band (contiguous)
    if band_hz is not None:
        idx = idx[band_mask(idx * fs / n, *band_hz)]
    lo, hi = (int(idx[0]), int(idx[-1]) + 1) if idx.size else (1, 1)
    C = X.shape[1]
    P = np.zeros((hi - lo, C if mix is None else mix.shape[1]))
    # columns per transform: about 32 MB of segment (and as much of spectrum); 4 columns of a 2M-point float32
    # record transform in the time of 8 together, and the two buffers were 256 MB of the peak
    block = max(1, int(2 ** 25 // max(n * X.dtype.itemsize, 1)))
    buf = np.empty((n, min(block, C)), dtype=X.dtype)  # one segment's block, reused
    cdt = np.result_type(X.dtype, np.complex64)
    F_all = np.empty((hi - lo, C), dtype=cdt) if mix is not None else None  # a segment's lines, to mix
    # each segment's column means in one pass over all columns (a block's columns are strided)
    means = [X[k:k + n].mean(axis=0, dtype=float) for k in starts]
    for k, mean_all in zip(starts, means, strict=True):
        for c0 in range(0, C, block):
            cols = slice(c0, min(c0 + block, C))
            b = buf[:, :cols.stop - c0]
            seg = X[k:k + n, cols]
            mean = mean_all[cols]
            if t is not None:  # the least-squares line through the segment
                slope = (t @ seg.astype(float)) / (t @ t)
                np.subtract(seg, (mean[None, :] + t[:, None] * slope[None, :]).astype(X.dtype), out=b)
            else:
                np.subtract(seg, mean.astype(X.dtype)[None, :], out=b)
            b *= w[:, None]
            F = scipy.fft.rfft(b, axis=0)[lo:hi]
            if F_all is None:
                _add_power(P[:, cols], F)
            else:
                F_all[:, cols] = F
        if F_all is not None:
            _add_power(P, F_all @ mix.astype(cdt))
    P *= 1.0 / (fs * float(np.sum(w.astype(float) ** 2)) * len(starts))
    P[:max(0, min(hi, n - n // 2) - lo)] *= 2.0  # one-sided: every line but DC and (even n) Nyquist twice
    f = np.arange(lo, hi) * fs / n
    P = P.reshape((hi - lo,) + shape)
    return f, (P if axis == 0 else np.moveaxis(P, 0, axis))
