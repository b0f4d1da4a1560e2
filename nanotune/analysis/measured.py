"""A measured plant (an FRF, no model) in the sampled loop: what it contains, where it can be trusted, and between lines.

What a measured FRF contains decides what the loop adds to it:

- ``measured: sampled`` -- from the target's command value to its sampled measurement: the
  zero-order hold, the computation delay and the anti-aliasing filters are inside. The loop
  uses it as it is: ``P_m = P_x = H`` at ``z = e^{j w Ts}`` (the position is the sampled one), and
  no filter or hold is added (the config may not give filters for it).
- ``measured: continuous`` -- an analyser's FRF of the analogue plant. The sampled loop adds the
  input delay ``delay_s``, the hold ``(1 - e^{-j w Ts})/(j w Ts)`` and the anti-aliasing filters, as
  for a model, in the single-frequency approximation (the aliases of the measurement path, which a
  model's exact discretisation carries, cannot be formed from an FRF).

The trusted band. A line whose coherence is below :data:`TRUST_COHERENCE` (Bendat & Piersol: it
carries no usable loop information), or whose ``|H|`` lies within two standard deviations of zero,
is noise. The trusted band runs from the first to the last run of :data:`TRUST_RUN` trusted lines;
crossings, peaks and the stability verdict use that band only (lines of low coherence inside it are
kept, so that the loop stays one curve, and counted in a note). ``plant.band_hz`` sets it by hand.

Integrators. The count comes from the slope of the lowest decade of the trusted band's lines with
coherence of at least :data:`SLOPE_COHERENCE` (or a standard deviation below a tenth of ``|H|``): a
whole number within 0.25, else undetermined (the verdict is then ``unknown`` and asks for
``plant.integrators``). A rigid body measured with the opposite sign has a phase near 0 deg where
-180 deg belongs: :func:`sign_warning`.

Between lines (:meth:`MeasuredPlant.at`): ``log |H|`` and the unwrapped phase interpolated
(monotone cubic in ``log f``), and at a resolved resonance peak a local second-order model fitted to
the lines around it (a peak's height lies between the lines; the interpolation would cut it).
Outside the band the plant follows its asymptotes (:meth:`MeasuredPlant.low_asymptote`,
:meth:`MeasuredPlant.high_bound`), which complete the Nyquist contour (:mod:`nanotune.analysis.nyquist`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from nanotune.analysis.loop import PlantResponse
from nanotune.frd import TRUST_COHERENCE, trusted_band, trusted_lines

#: the integrator count is read from lines with at least this coherence
SLOPE_COHERENCE = 0.8
#: a resonance peak is resolved with at least this many points above its half-power level (-3 dB)
MIN_PEAK_POINTS = 3
#: a local maximum of |H| counts as a resonance peak this far (dB) above the lower of its flanks
PEAK_PROMINENCE_DB = 6.0
#: the prominence of a peak is taken this many standard deviations pessimistic (the peak lower, the flanks higher)
PEAK_SIGMAS = 2.0


@dataclass(frozen=True)
class MeasuredPlant:
    """A plant known by its FRF only, with what the sampled loop adds to it.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Measured frequencies in the trusted band, Hz (the analysis's lines).
    H : numpy.ndarray
        Position per input there (m/V), the measurement's gain (``plant.gain``, ``sign``) applied.
    Ts : float
        Sample time, s.
    measured : {"sampled", "continuous"}
        What the FRF contains (see the module docstring).
    domain : str
        The analysis domain.
    delay_s : float
        An input delay the measurement does not contain (continuous measurements), s.
    filter_hz : tuple
        Anti-aliasing filter cut-off of the position measurement (continuous measurements), Hz or ``None``.
    file : str
        Where the FRF comes from.
    integrators : int
        Poles of the plant at ``s = 0`` (``z = 1``); see :attr:`integrators_known`.
    unstable : int
        Poles of the plant outside the unit circle (right half plane).
    std : numpy.ndarray or None
        Standard deviation of ``H`` per point (m/V), if the measurement gives it.
    coherence : numpy.ndarray or None
        Coherence per point, if the measurement gives it.
    integrators_known : bool
        ``False`` when the count could not be read from the lines (the verdict is then unknown).
    integrators_from : str
        How the count was found (``declared``, or the slope it was read from), or why it was not.
    """

    f_hz: np.ndarray
    H: np.ndarray
    Ts: float
    measured: str = "sampled"
    domain: str = "hybrid"
    delay_s: float = 0.0
    filter_hz: tuple = (None,)
    file: str = ""
    integrators: int = 0
    unstable: int = 0
    std: np.ndarray | None = None
    coherence: np.ndarray | None = None
    integrators_known: bool = True
    integrators_from: str = "declared"

    ny = 1
    state_outputs = False

    @property
    def continuous(self) -> bool:
        """Whether the loop is analysed in continuous time."""
        return self.domain == "continuous"

    @property
    def n_inputs(self) -> int:
        """Signals a controller may use: the position measurement."""
        return 1

    def paths(self, f_hz: np.ndarray, H: np.ndarray) -> PlantResponse:
        """The plant paths of :func:`~nanotune.analysis.loop.close_loop` for a plant ``H`` at ``f_hz``.

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies, Hz.
        H : numpy.ndarray
            The measured plant there (measured or completed).

        Returns
        -------
        PlantResponse
            With the hold, delay and filters a continuous measurement lacks.
        """
        f_hz = np.asarray(f_hz, dtype=float)
        one = np.ones_like(H)
        if self.measured == "sampled":
            return PlantResponse(f_hz, H[:, None], one[:, None], H, H[:, None], 1)
        w = 2 * np.pi * f_hz
        G = H * np.exp(-1j * w * self.delay_s)
        fc = self.filter_hz[0]
        F = one if fc is None else 1.0 / (1.0 + 1j * f_hz / fc)
        if self.continuous:
            return PlantResponse(f_hz, G[:, None], F[:, None], G, (F * G)[:, None], 1)
        wT = w * self.Ts
        zoh = np.where(wT > 0, (1 - np.exp(-1j * wT)) / (1j * np.where(wT > 0, wT, 1.0)), 1.0)
        return PlantResponse(f_hz, G[:, None], F[:, None], G * zoh, (F * G * zoh)[:, None], 1)

    def response(self, f_hz: np.ndarray) -> PlantResponse:
        """The plant paths at frequencies inside the band (measured lines exact, others between them: :meth:`at`).

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies, Hz, inside ``[f_hz[0], f_hz[-1]]``.

        Returns
        -------
        PlantResponse
            The paths of :func:`~nanotune.analysis.loop.close_loop`.
        """
        f_hz = np.asarray(f_hz, dtype=float)
        return self.paths(f_hz, self.at(f_hz))

    def at(self, f_hz: np.ndarray) -> np.ndarray:
        """``H`` at any frequency of the band: the measured value at a line, the interpolation between lines.

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies, Hz, inside ``[f_hz[0], f_hz[-1]]`` (to 1e-9 relative).

        Returns
        -------
        numpy.ndarray
            The plant there.

        Raises
        ------
        ValueError
            A frequency outside the band.
        """
        f = np.asarray(f_hz, dtype=float)
        lo, hi = self.f_hz[0] * (1 - 1e-9), self.f_hz[-1] * (1 + 1e-9)
        if np.any((f < lo) | (f > hi)):
            raise ValueError("a measured plant is known inside its band only")
        idx = np.clip(np.searchsorted(self.f_hz, f), 0, self.f_hz.size - 1)
        near = np.where(np.abs(self.f_hz[idx] - f) <= 1e-12 * f, idx, -1)
        prev = np.clip(idx - 1, 0, self.f_hz.size - 1)
        near = np.where((near < 0) & (np.abs(self.f_hz[prev] - f) <= 1e-12 * f), prev, near)
        out = np.empty(f.shape, dtype=complex)
        on = near >= 0
        out[on] = self.H[near[on]]
        if np.any(~on):
            out[~on] = self._between(f[~on])
        return out

    @functools.cached_property
    def _interpolant(self):
        from scipy.interpolate import PchipInterpolator  # here: only a plant evaluated between lines needs it

        lf = np.log(self.f_hz)
        mag = np.log(np.maximum(np.abs(self.H), 1e-300))
        ph = np.unwrap(np.angle(self.H))
        return PchipInterpolator(lf, mag), PchipInterpolator(lf, ph), local_peak_models(self.f_hz, self.H, self.std)

    def _between(self, f: np.ndarray) -> np.ndarray:
        mag, ph, peaks = self._interpolant
        lf = np.log(f)
        out = np.exp(mag(lf) + 1j * ph(lf))
        for pk in peaks:  # a resolved peak: its local model (the lines bracket the peak, they do not hold it)
            sel = (f >= pk["f_lo"]) & (f <= pk["f_hi"])
            if np.any(sel):
                out[sel] = pk["model"](f[sel])
        return out

    def low_asymptote(self) -> tuple[complex, float, float]:
        """The plant below its first line: ``H ~ c / (j w)^m``, from the lowest quarter decade of the band's lines.

        Returns
        -------
        c : complex
            The asymptote's constant (``m`` = :attr:`integrators`).
        error : float
            The largest relative deviation of those lines from it, ``|H/(c/(jw)^m) - 1|`` (a bound on the
            completion's error: the plant's other dynamics fade towards DC).
        f_hz : float
            The first line, where the completion joins the measurement.
        """
        f, H = self.f_hz, self.H
        sel = np.log10(f) <= np.log10(f[0]) + 0.25
        sel |= np.arange(f.size) < 3
        jw = 2j * np.pi * f[sel]
        v = H[sel] * jw ** self.integrators
        c = np.exp(np.mean(np.log(np.abs(v)))) * np.exp(1j * np.angle(np.mean(v / np.abs(v))))
        err = float(np.max(np.abs(v / c - 1.0)))
        return complex(c), err, float(f[0])

    def high_bound(self) -> tuple[float, float, float]:
        """A bound on ``|H|`` above the last line: ``|H(f)| <= a (f/f_last)^slope``, from the top decade of lines.

        Returns
        -------
        a : float
            The envelope at the last line (the largest ``|H|`` of the top fifth of a decade).
        slope : float
            Its roll-off, decades of ``|H|`` per decade of frequency (the fitted slope, not steeper than 0).
            Lines on a resonance peak inside the band (:func:`resonance_peaks`) are left out of the slope and
            the envelope: a peak is the plant's behaviour there, not beyond the band.
        f_hz : float
            The last line.
        """
        return self._high_bound

    @functools.cached_property
    def _high_bound(self) -> tuple[float, float, float]:
        f, H = self.f_hz, np.abs(self.H)
        lf = np.log10(f)
        trend = np.ones(f.size, dtype=bool)  # a resonance peak is no trend beyond the band: left out of both
        for pk in resonance_peaks(f, self.H, self.std):
            trend &= ~((f >= pk["f_lo"]) & (f <= pk["f_hi"]) & (f < f[-1]))
        sel = (lf >= lf[-1] - 1.0) & trend
        if sel.sum() < 3:
            sel = np.arange(f.size) >= f.size - 3
        slope = float(np.polyfit(lf[sel], np.log10(np.maximum(H[sel], 1e-300)), 1)[0]) if sel.sum() >= 2 else 0.0
        top = (lf >= lf[-1] - 0.2) & trend
        if not np.any(top):
            top = lf >= lf[-1] - 0.2
        a = float(np.max(H[top] / (f[top] / f[-1]) ** slope))
        return a, min(slope, 0.0), float(f[-1])


def estimated_integrators(f_hz: np.ndarray, H: np.ndarray, coherence: np.ndarray | None = None,
                          std: np.ndarray | None = None) -> tuple[int | None, str]:
    """The plant's integrators from the slope of the lowest decade of coherent lines.

    Parameters
    ----------
    f_hz : numpy.ndarray
        Increasing frequencies, Hz.
    H : numpy.ndarray
        The FRF.
    coherence, std : numpy.ndarray, optional
        Per line: only lines with coherence of at least :data:`SLOPE_COHERENCE` (and a standard
        deviation below a tenth of ``|H|``) count.

    Returns
    -------
    count : int or None
        ``-slope / 20 dB`` per decade when it lies within 0.25 of a whole number from 0 to 4, else
        ``None``.
    how : str
        The slope it was read from, or why there is no count.
    """
    ok = np.ones(f_hz.size, dtype=bool)
    if coherence is not None:
        ok &= np.asarray(coherence) >= SLOPE_COHERENCE
    if std is not None:
        ok &= np.asarray(std) < 0.1 * np.abs(H)
    idx = np.nonzero(ok)[0]
    if idx.size < 3:
        return None, f"fewer than 3 lines with coherence >= {SLOPE_COHERENCE:g} to read the low-frequency slope from"
    lf = np.log10(f_hz[idx])
    first = None
    for span in (1.0, 0.5, 0.25):  # the decade; narrower where a mode's rise bends it (the asymptote is at DC)
        sel = idx[lf <= lf[0] + span]
        if sel.size < 3:
            sel = idx[:3]
        slope = float(np.polyfit(np.log10(f_hz[sel]), 20 * np.log10(np.abs(H[sel])), 1)[0])
        m = -slope / 20.0
        k = int(round(m))
        where = (f"the slope of the lowest coherent {'decade' if span == 1.0 else f'{span:g} decade'} "
                 f"({f_hz[sel[0]]:.3g} to {f_hz[sel[-1]]:.3g} Hz) is {slope:.1f} dB/decade")
        first = first or where
        if 0 <= k <= 4 and abs(m - k) < 0.25:
            return k, where
    return None, first + ", not a whole number of integrators: declare plant.integrators"


def sign_warning(f_hz: np.ndarray, H: np.ndarray, integrators: int, coherence: np.ndarray | None = None) -> str | None:
    """A line when an integrating measurement looks sign-inverted (a rigid body at 0 deg where -180 deg belongs).

    Parameters
    ----------
    f_hz : numpy.ndarray
        Frequencies, Hz.
    H : numpy.ndarray
        The FRF.
    integrators : int
        Its integrators (1 or 2 are checked).
    coherence : numpy.ndarray, optional
        Only lines with coherence of at least :data:`SLOPE_COHERENCE` count.

    Returns
    -------
    str or None
        The warning, or ``None``.
    """
    if integrators not in (1, 2):
        return None
    ok = np.ones(f_hz.size, dtype=bool) if coherence is None else np.asarray(coherence) >= SLOPE_COHERENCE
    idx = np.nonzero(ok)[0][:max(3, int(ok.sum()) // 20)]
    if idx.size == 0:
        return None
    want = -90.0 * integrators
    ph = np.degrees(np.angle(np.mean(H[idx] / np.abs(H[idx]) * np.exp(-1j * np.radians(want)))))
    if abs(ph) > 135.0:
        return (f"at its lowest coherent lines the phase is {want + ph:+.0f} deg where {integrators} integrator(s) "
                f"give {want:.0f} deg: the measurement looks sign-inverted (plant.sign: -1 turns it)")
    return None


def _db(x):
    return 20 * np.log10(np.maximum(x, 1e-300))


def _peaks(f_hz: np.ndarray, H: np.ndarray, std: np.ndarray | None):
    """Each resonance peak: ``(i, lo, hi, a, b)``: the maximum, its flank minima and its half-power span."""
    mag = _db(np.abs(H))
    for i in range(1, mag.size - 1):
        if not (mag[i] >= mag[i - 1] and mag[i] > mag[i + 1]):
            continue
        lo, hi = i, i
        while lo > 0 and mag[lo - 1] <= mag[lo]:
            lo -= 1
        while hi < mag.size - 1 and mag[hi + 1] <= mag[hi]:
            hi += 1
        if std is None:
            prominence = mag[i] - max(mag[lo], mag[hi])
        else:
            a_ = np.abs(H)
            prominence = _db(a_[i] - PEAK_SIGMAS * std[i]) - max(_db(a_[j] + PEAK_SIGMAS * std[j]) for j in (lo, hi))
        if prominence < PEAK_PROMINENCE_DB:
            continue
        a, b = i, i
        while a > lo and mag[a - 1] > mag[i] - 3.0:
            a -= 1
        while b < hi and mag[b + 1] > mag[i] - 3.0:
            b += 1
        yield i, lo, hi, a, b


def coarse_peaks(f_hz: np.ndarray, H: np.ndarray, std: np.ndarray | None = None) -> list[dict]:
    """Resonance peaks of a measured FRF that its frequency lines do not resolve.

    A lightly damped mode's peak is ``1/(2 zeta)`` above its flanks and only ``2 zeta f_n`` wide
    at half power; lines spaced wider than that miss the peak, and every figure near it (a gain
    margin, the modulus margin, ``||S||_inf``) comes out optimistic. A local maximum of ``|H|``
    at least :data:`PEAK_PROMINENCE_DB` above the lower flank minimum counts as a peak; it is
    resolved with :data:`MIN_PEAK_POINTS` points above ``|H_peak|/sqrt 2``.

    Parameters
    ----------
    f_hz : numpy.ndarray
        Increasing frequencies, Hz.
    H : numpy.ndarray
        The FRF there.
    std : numpy.ndarray, optional
        Its standard deviation per point: the prominence is then that of the peak lowered and the
        flanks raised by :data:`PEAK_SIGMAS` of them (a maximum within the noise is no peak).

    Returns
    -------
    list of dict
        ``{"frequency_hz", "points", "spacing"}`` (points above half power, relative line spacing there)
        per unresolved peak.
    """
    return [{"frequency_hz": float(f_hz[i]), "points": int(b - a + 1), "spacing": float(f_hz[i + 1] / f_hz[i] - 1.0)}
            for i, _, _, a, b in _peaks(f_hz, H, std) if b - a + 1 < MIN_PEAK_POINTS]


def resonance_peaks(f_hz: np.ndarray, H: np.ndarray, std: np.ndarray | None = None) -> list[dict]:
    """Every resonance peak of a measured FRF (resolved or not) and the span a loop's level there is read over.

    Parameters
    ----------
    f_hz : numpy.ndarray
        Increasing frequencies, Hz.
    H : numpy.ndarray
        The FRF.
    std : numpy.ndarray, optional
        Its standard deviation per line (a maximum within the noise is no peak).

    Returns
    -------
    list of dict
        ``{"frequency_hz", "f_lo", "f_hi", "half_power_hz"}``: the highest line, the span from two lines below
        its half-power lines to two above, and its half-power lines (Hz).
    """
    n = f_hz.size
    return [{"frequency_hz": float(f_hz[i]), "f_lo": float(f_hz[max(lo, a - 2)]),
             "f_hi": float(f_hz[min(hi, b + 2, n - 1)]), "half_power_hz": [float(f_hz[a]), float(f_hz[b])]}
            for i, lo, hi, a, b in _peaks(f_hz, H, std)]


def local_peak_models(f_hz: np.ndarray, H: np.ndarray, std: np.ndarray | None = None) -> list[dict]:
    """A local second-order model of each resolved peak, for the plant between its lines.

    Around the peak (its half-power lines and two more on each side; for a peak the lines do not
    resolve, fewer than :data:`MIN_PEAK_POINTS` above half power, the three lines either side of its
    highest) ``H`` is fitted by ``(b0 + b1 s + b2 s^2) / (s^2 + a1 s + a0)`` (Levy's linear least
    squares, relative weights): a lightly damped mode is that, times a background that varies slowly
    over the few lines. The complex values place a resonance between two lines that neither holds
    (their phases differ by up to 180 deg across it). The model holds between the lines from the first
    to the last of them; one that misses the lines by more than 15 % rms or one line by more than 35 %
    (a windowed estimate's leakage bends a sharp peak off the second-order shape by 20 to 30 % at its
    highest lines: still far nearer than an interpolation, which misses the peak), or puts its resonance
    outside them, is left out (the lines are interpolated there).

    Parameters
    ----------
    f_hz : numpy.ndarray
        Increasing frequencies, Hz.
    H : numpy.ndarray
        The FRF.
    std : numpy.ndarray, optional
        Its standard deviation per line.

    Returns
    -------
    list of dict
        ``{"f_lo", "f_hi", "model", "frequency_hz", "zeta", "between_lines"}``: the span (Hz),
        ``model(f_hz) -> H``, the fitted resonance (Hz, 1), and whether its peak lies between the lines.
    """
    out = []
    for i, lo, hi, a, b in _peaks(f_hz, H, std):
        between = b - a + 1 < MIN_PEAK_POINTS  # unresolved: the peak lies between the lines
        i0, i1 = (max(lo, i - 3), min(hi, i + 3)) if between else (max(lo, a - 2), min(hi, b + 2))
        if i1 - i0 + 1 < 5:
            continue
        s = 2j * np.pi * f_hz[i0:i1 + 1]
        h = H[i0:i1 + 1]
        sc = 2 * np.pi * f_hz[(a + b) // 2]  # frequencies scaled: a well-conditioned system
        x = s / sc
        # h (x^2 + a1 x + a0) = b0 + b1 x + b2 x^2  ->  [b0 b1 b2 -h -h x] . [.., a0, a1] = h x^2
        M = np.column_stack([np.ones_like(x), x, x**2, -h, -h * x]) / np.abs(h)[:, None]
        rhs = h * x**2 / np.abs(h)
        sol, *_ = np.linalg.lstsq(np.vstack([M.real, M.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)
        b0, b1, b2, a0, a1 = sol
        if not (a0 > 0 and a1 > 0):
            continue  # no stable resonant pair: leave the interpolation

        def model(f, b=(b0, b1, b2), den=(a0, a1), sc=sc):
            xs = 2j * np.pi * np.asarray(f, dtype=float) / sc
            return (b[0] + b[1] * xs + b[2] * xs**2) / (xs**2 + den[1] * xs + den[0])

        fit = model(f_hz[i0:i1 + 1])
        miss = np.abs(fit / h - 1.0)
        if np.sqrt(np.mean(miss**2)) > 0.15 or np.max(miss) > 0.35:
            continue  # the lines are not a resonance of this form: leave the interpolation
        fn, zeta = float(np.sqrt(a0) * sc / (2 * np.pi)), float(a1 / (2 * np.sqrt(a0)))
        if not f_hz[i0] < fn < f_hz[i1]:
            continue  # its resonance is not between these lines
        out.append({"f_lo": float(f_hz[i0]), "f_hi": float(f_hz[i1]), "model": model, "frequency_hz": fn,
                    "zeta": zeta, "between_lines": bool(between)})
    return out


def beyond_band_notes(f_hz: np.ndarray, loop: np.ndarray, crossings: list[dict], integrating: bool = False) -> dict:
    """Crossings the measurement cannot show: figure name -> why its value is unknown (not absent).

    A loop above 0 dB at the last measured point crosses it somewhere beyond; one below 0 dB at the
    first point with a rising magnitude towards it may cross below (an integrating loop always does).
    The margin then reported is that of the measured crossings only, and this says so.
    """
    out = {}
    g0, g1 = abs(loop[0]), abs(loop[-1])
    if g1 > 1:
        out["phase_margin_deg"] = (f"|L| = {g1:.3g} at the last measured point ({f_hz[-1]:.4g} Hz): a gain crossover "
                                   "beyond the measurement is unknown, not absent")
    elif g0 < 1 and (integrating or (f_hz.size > 1 and abs(loop[1]) < g0)):
        out["phase_margin_deg"] = (f"|L| = {g0:.3g} and rising towards the first measured point ({f_hz[0]:.4g} Hz): "
                                   "a gain crossover below the measurement is unknown, not absent")
    if not any(c["type"] == "phase_margin" for c in crossings) and "phase_margin_deg" not in out:
        side = "below" if g1 < 1 else "above"
        out["phase_margin_deg"] = f"no gain crossover: |L| stays {side} 1 over the measured band"
    return out


__all__ = ["MIN_PEAK_POINTS", "MeasuredPlant", "SLOPE_COHERENCE", "TRUST_COHERENCE", "beyond_band_notes",
           "coarse_peaks", "estimated_integrators", "local_peak_models", "sign_warning", "trusted_band",
           "trusted_lines"]
