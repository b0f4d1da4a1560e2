"""Excitation signals for measuring a stage's frequency response: multisine, periodic chirp, band noise.

- Multisine (Pintelon and Schoukens, *System Identification*, ch. 2): ``u(t) = sum_k A_k cos(2 pi k f0 t
  + phi_k)`` on the lines ``k f0`` of the period ``1/f0``, whole periods only, so that the DFT of one
  period sees each line in one bin (no leakage, no window). Schroeder's phases (:func:`schroeder_phases`;
  for ``K`` consecutive lines of a flat spectrum ``phi_k = -pi k (k - 1)/K``) give a crest factor of
  about 1.4 to 1.7; random phases (uniform in ``[0, 2 pi)``, seeded) about 3 to 4. Lines are every
  line in the band (``linear``) or a log-spaced subset of them (``log``: as many lines per decade).
- Periodic chirp: a linear frequency sweep from ``f_min`` to ``f_max`` over one period, repeated.
- Band noise: Gaussian noise with its spectrum cut to ``[f_min, f_max]`` (a random-amplitude,
  random-phase multisine on every line of the record), seeded.

Each is scaled to the requested peak amplitude. An amplitude shape (a gain against frequency,
log-log interpolated) multiplies the line amplitudes before that: more energy where a compliance
plant rolls off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.errors import ConfigError

#: at most this many samples in one excitation record
MAX_SAMPLES = 20_000_000


@dataclass(frozen=True)
class Excitation:
    """An excitation record.

    Attributes
    ----------
    kind : str
        ``multisine``, ``chirp`` or ``noise``.
    t_s : numpy.ndarray
        Sample times, s.
    u : numpy.ndarray
        The signal (the amplitude's unit, e.g. V).
    fs_hz : float
        Sample rate, Hz.
    period_s : float
        Length of one period, s (the record for band noise).
    periods : int
        Periods in the record.
    lines_hz : numpy.ndarray
        Excited frequencies, Hz (multisine: its lines; chirp and noise: every line of the band).
    amplitudes : numpy.ndarray
        Amplitude of each line after scaling (multisine), else empty.
    phases_rad : numpy.ndarray
        Phase of each line (multisine), else empty.
    phase_rule : str
        ``schroeder``, ``random`` or ``-``.
    seed : int or None
        Seed of the random parts.
    """

    kind: str
    t_s: np.ndarray
    u: np.ndarray
    fs_hz: float
    period_s: float
    periods: int
    lines_hz: np.ndarray
    amplitudes: np.ndarray
    phases_rad: np.ndarray
    phase_rule: str
    seed: int | None

    @property
    def rms(self) -> float:
        """Rms of the signal (its unit)."""
        return float(np.sqrt(np.mean(self.u ** 2)))

    @property
    def peak(self) -> float:
        """Largest ``|u|`` (its unit)."""
        return float(np.max(np.abs(self.u)))

    @property
    def crest_factor(self) -> float:
        """``max|u| / rms(u)`` (1)."""
        return self.peak / self.rms


def period_samples(period_s: float, fs_hz: float, what: str = "--period-s") -> int:
    """Samples per period; the period must hold a whole number of samples (to 1e-9)."""
    n = period_s * fs_hz
    k = int(round(n))
    if k < 4 or abs(n - k) > 1e-9 * max(n, 1.0):
        raise ConfigError(f"a period of {period_s:g} s at {fs_hz:g} Hz is {n:.6g} samples: expected a whole number "
                          "(at least 4)", what)
    return k


def line_indices(f_min: float, f_max: float, f0: float, n: int, spacing: str, per_decade: int) -> np.ndarray:
    """The DFT bins ``k`` (``f = k f0``) excited in ``[f_min, f_max]`` below Nyquist.

    Parameters
    ----------
    f_min, f_max : float
        Band, Hz.
    f0 : float
        Line spacing (1/period), Hz.
    n : int
        Samples per period (bins below ``n/2``).
    spacing : {"linear", "log"}
        Every line, or about ``per_decade`` log-spaced lines per decade (unique bins).
    per_decade : int
        Lines per decade for ``log``.

    Returns
    -------
    numpy.ndarray
        Increasing bin indices.
    """
    k_lo = max(int(np.ceil(f_min / f0 - 1e-9)), 1)
    k_hi = min(int(np.floor(f_max / f0 + 1e-9)), (n - 1) // 2)
    if k_hi < k_lo:
        raise ConfigError(f"no line of the period (spacing {f0:g} Hz) lies in [{f_min:g}, {f_max:g}] Hz below "
                          "Nyquist: lengthen the period or widen the band", "--f-min-hz")
    if spacing == "linear":
        return np.arange(k_lo, k_hi + 1)
    decades = np.log10(k_hi / k_lo) if k_hi > k_lo else 0.0
    m = max(int(np.ceil(decades * per_decade)) + 1, 2)
    return np.unique(np.round(np.logspace(np.log10(k_lo), np.log10(k_hi), m)).astype(int))


def shaped(lines_hz: np.ndarray, shape: np.ndarray | None) -> np.ndarray:
    """Relative line amplitudes: 1, or a gain table ``[[f_hz, gain], ...]`` interpolated log-log (ends held).

    Only the ratios of the gains count (the signal is scaled to its peak afterwards): they are taken
    relative to the largest, so that gains near the ends of floating point (1e308) make no overflow.
    """
    if shape is None:
        return np.ones(lines_hz.size)
    f, g = np.asarray(shape[:, 0], dtype=float), np.asarray(shape[:, 1], dtype=float)
    lf = np.log(np.clip(lines_hz, f[0], f[-1]))
    lg = np.log(g) - np.log(g).max()
    return np.exp(np.interp(lf, np.log(f), lg))


def schroeder_phases(k: np.ndarray, amplitudes: np.ndarray) -> np.ndarray:
    """Schroeder's phases for lines ``k`` (bins) with the given amplitudes (Schroeder 1970).

    ``phi_i = -2 pi sum_{j < i} (k_i - k_j) p_j`` with the power fractions ``p_j = A_j^2 / sum A^2``:
    a sweep that spends on each line the time its power asks for. For ``K`` consecutive lines of
    equal amplitude it is ``-pi i (i - 1)/K`` (``i = 1 ... K``).

    Parameters
    ----------
    k : numpy.ndarray
        Increasing line numbers (bins).
    amplitudes : numpy.ndarray
        Their amplitudes.

    Returns
    -------
    numpy.ndarray
        Phases in rad.
    """
    k = np.asarray(k, dtype=float)
    p = np.asarray(amplitudes, dtype=float) ** 2
    p = p / p.sum()
    # sum_{j<i} (k_i - k_j) p_j = k_i P_i - Q_i with P_i = sum_{j<i} p_j, Q_i = sum_{j<i} k_j p_j
    P = np.concatenate([[0.0], np.cumsum(p)[:-1]])
    Q = np.concatenate([[0.0], np.cumsum(k * p)[:-1]])
    return -2 * np.pi * (k * P - Q)


#: clipping iterations of :func:`minimized_phases`, and the clipping levels (fractions of the peak) they step through
CREST_ITERATIONS = 200
CLIP_LEVELS = (0.8, 0.7, 0.6, 0.5)
#: the most samples x iterations of the clipping (each a pair of FFTs): a 20-million-sample period gets 10
#: iterations instead of 200 (about 15 s instead of 6 min)
CREST_WORK = 2e8


def minimized_phases(k: np.ndarray, amplitudes: np.ndarray, n: int, iterations: int = CREST_ITERATIONS) -> np.ndarray:
    """Phases of a low crest factor: Schroeder's, then iterative clipping (Van der Ouderaa et al. 1988).

    Each iteration clips one period at a fraction of its peak (stepping through :data:`CLIP_LEVELS`,
    deeper as it goes), keeps the phases of the clipped signal at the lines and restores their
    amplitudes; the best crest factor seen is kept. Useful on sparse (log-spaced)
    lines, where Schroeder's formula alone leaves a crest factor near a random multisine's.

    Parameters
    ----------
    k : numpy.ndarray
        Line numbers (bins).
    amplitudes : numpy.ndarray
        Their amplitudes.
    n : int
        Samples per period.
    iterations : int
        Clipping iterations (at most :data:`CREST_WORK` / samples, at least 10).

    Returns
    -------
    numpy.ndarray
        Phases in rad.
    """
    phi = schroeder_phases(k, amplitudes)
    best, best_cf = phi, np.inf
    # the signal is band-limited to its highest line: 8 samples per period of that line show its peaks, and
    # the phases are the same on any finer grid (the FFTs are of that length, not of the whole period)
    n = int(min(n, max(8 * (int(np.max(k)) + 1), 1024)))
    iterations = int(min(iterations, max(10, CREST_WORK // n)))
    X = np.zeros(n // 2 + 1, dtype=complex)
    for it in range(iterations + 1):
        X[:] = 0
        X[k] = 0.5 * n * amplitudes * np.exp(1j * phi)
        x = np.fft.irfft(X, n)
        peak = np.max(np.abs(x))
        cf = peak / np.sqrt(np.mean(x ** 2))
        if cf < best_cf:
            best, best_cf = phi, cf
        c = CLIP_LEVELS[min(it * len(CLIP_LEVELS) // max(iterations, 1), len(CLIP_LEVELS) - 1)] * peak
        phi = np.angle(np.fft.rfft(np.clip(x, -c, c))[k])
    return best


def _check_record(fs_hz: float, n: int, periods: int) -> None:
    if n * periods > MAX_SAMPLES:
        raise ConfigError(f"{n * periods:,} samples: at most {MAX_SAMPLES:,} (shorten the period or take fewer)",
                          "--periods")


def multisine(f_min: float, f_max: float, fs_hz: float, period_s: float, periods: int = 1, amplitude: float = 1.0,
              phases: str = "schroeder", spacing: str = "linear", per_decade: int = 50, seed: int = 0,
              shape: np.ndarray | None = None) -> Excitation:
    """A periodic multisine on the period's lines (see the module docstring).

    Parameters
    ----------
    f_min, f_max : float
        Band, Hz.
    fs_hz : float
        Sample rate, Hz.
    period_s : float
        Period, s (a whole number of samples); its lines are ``k / period_s``.
    periods : int
        Periods in the record.
    amplitude : float
        Peak of the signal (its unit).
    phases : {"schroeder", "minimized", "random"}
        Phase rule (``minimized``: :func:`minimized_phases`).
    spacing : {"linear", "log"}
        Every line of the band, or ``per_decade`` log-spaced ones per decade.
    per_decade : int
        Lines per decade for ``log``.
    seed : int
        Seed of random phases.
    shape : numpy.ndarray, optional
        ``[[f_hz, gain], ...]``: relative amplitude against frequency.

    Returns
    -------
    Excitation
        The record.
    """
    n = period_samples(period_s, fs_hz)
    _check_record(fs_hz, n, periods)
    f0 = fs_hz / n
    k = line_indices(f_min, f_max, f0, n, spacing, per_decade)
    K = k.size
    amp = shaped(k * f0, shape)
    if phases == "schroeder":
        phi = schroeder_phases(k, amp)
    elif phases == "minimized":
        phi = minimized_phases(k, amp, n)
    elif phases == "random":
        phi = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, K)
    else:
        raise ConfigError(f"unknown phase rule {phases!r} (expected schroeder, minimized or random)", "--phases")
    # one period by the inverse DFT: the lines exactly on their bins
    X = np.zeros(n // 2 + 1, dtype=complex)
    X[k] = 0.5 * n * amp * np.exp(1j * phi)
    one = np.fft.irfft(X, n)
    scale = amplitude / np.max(np.abs(one))
    u = np.tile(one * scale, periods)
    t = np.arange(u.size) / fs_hz
    return Excitation("multisine", t, u, fs_hz, n / fs_hz, periods, k * f0, amp * scale, np.mod(phi, 2 * np.pi),
                      phases, seed if phases == "random" else None)


def chirp(f_min: float, f_max: float, fs_hz: float, period_s: float, periods: int = 1,
          amplitude: float = 1.0) -> Excitation:
    """A periodic linear chirp from ``f_min`` to ``f_max`` over each period, peak ``amplitude``.

    Parameters
    ----------
    f_min, f_max : float
        Sweep, Hz.
    fs_hz : float
        Sample rate, Hz.
    period_s : float
        Period, s (a whole number of samples).
    periods : int
        Periods in the record.
    amplitude : float
        Peak of the signal.

    Returns
    -------
    Excitation
        The record (``lines_hz``: the period's lines in the sweep).
    """
    n = period_samples(period_s, fs_hz)
    _check_record(fs_hz, n, periods)
    T = n / fs_hz
    t1 = np.arange(n) / fs_hz
    phase = 2 * np.pi * (f_min * t1 + 0.5 * (f_max - f_min) / T * t1 ** 2)
    one = amplitude * np.sin(phase)
    u = np.tile(one, periods)
    k = line_indices(f_min, f_max, 1.0 / T, n, "linear", 1)
    return Excitation("chirp", np.arange(u.size) / fs_hz, u, fs_hz, T, periods, k / T, np.zeros(0), np.zeros(0),
                      "-", None)


def band_noise(f_min: float, f_max: float, fs_hz: float, duration_s: float, amplitude: float = 1.0,
               seed: int = 0, shape: np.ndarray | None = None) -> Excitation:
    """Gaussian noise with its spectrum cut to ``[f_min, f_max]`` (and shaped), peak ``amplitude``, seeded.

    Parameters
    ----------
    f_min, f_max : float
        Band, Hz.
    fs_hz : float
        Sample rate, Hz.
    duration_s : float
        Record length, s.
    amplitude : float
        Peak of the signal.
    seed : int
        Seed.
    shape : numpy.ndarray, optional
        Relative amplitude against frequency.

    Returns
    -------
    Excitation
        The record.
    """
    n = int(round(duration_s * fs_hz))
    if n < 16:
        raise ConfigError(f"a record of {duration_s:g} s at {fs_hz:g} Hz has {n} samples (at least 16)", "--period-s")
    _check_record(fs_hz, n, 1)
    rng = np.random.default_rng(seed)
    X = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    band = (f >= f_min) & (f <= f_max)
    if not band.any():
        raise ConfigError(f"no frequency of the record lies in [{f_min:g}, {f_max:g}] Hz", "--f-min-hz")
    X = np.where(band, X, 0.0) * shaped(np.where(f > 0, f, f_min), shape)
    u = np.fft.irfft(X, n)
    u *= amplitude / np.max(np.abs(u))
    return Excitation("noise", np.arange(n) / fs_hz, u, fs_hz, n / fs_hz, 1, f[band], np.zeros(0), np.zeros(0), "-",
                      seed)


__all__ = ["Excitation", "band_noise", "chirp", "line_indices", "minimized_phases", "multisine", "period_samples",
           "schroeder_phases", "shaped"]
