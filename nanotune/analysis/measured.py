"""A measured plant (an FRF, no model) in the sampled loop, and stability by the Nyquist criterion.

What a measured FRF contains decides what the loop adds to it:

- ``measured: sampled`` -- from the target's command value to its sampled measurement: the
  zero-order hold, the computation delay and the anti-aliasing filters are inside. The loop
  uses it as it is: ``P_m = P_x = H`` at ``z = e^{j w Ts}`` (the position is the sampled one), and
  no filter or hold is added (the config may not give filters for it).
- ``measured: continuous`` -- an analyser's FRF of the analogue plant. The sampled loop adds the
  input delay ``delay_s``, the hold ``(1 - e^{-j w Ts})/(j w Ts)`` and the anti-aliasing filters, as
  for a model, in the single-frequency approximation (the aliases of the measurement path, which a
  model's exact discretisation carries, cannot be formed from an FRF).

Stability cannot come from poles. It is the Nyquist criterion on the measured loop: with ``P``
open-loop poles outside the unit circle (declared for the plant, counted for the controller)
and ``m`` on it at ``z = 1`` (integrators of plant and controller), the closed loop has
``Z = P - Delta/(2 pi)`` poles outside, where ``Delta`` is the change of ``arg(1 + L)`` once
around the unit circle, passing ``z = 1`` outside: twice the change over the measured band plus
``-m pi`` for the detour (:func:`nyquist_stability`). The count is exact if the band reaches from
where the integrators dominate to the Nyquist frequency; beyond the last measured point the loop
is unknown, and a loop still large there makes the verdict unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.analysis.loop import PlantResponse

#: beyond the last measured point the loop is assumed to stay below this (else the verdict is unknown)
END_LOOP_GAIN = 0.3


@dataclass(frozen=True)
class MeasuredPlant:
    """A plant known by its FRF only, with what the sampled loop adds to it.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Measured frequencies, Hz (the analysis grid).
    H : numpy.ndarray
        Position per input there (m/V).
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
        Poles of the plant at ``s = 0`` (``z = 1``).
    unstable : int
        Poles of the plant outside the unit circle (right half plane).
    std : numpy.ndarray or None
        Standard deviation of ``H`` per point (m/V), if the measurement gives it.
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

    def response(self, f_hz: np.ndarray) -> PlantResponse:
        """The plant paths at measured frequencies (``f_hz`` must be among them).

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies, Hz (a subset of :attr:`f_hz`).

        Returns
        -------
        PlantResponse
            The paths of :func:`~nanotune.analysis.loop.close_loop`.
        """
        f_hz = np.asarray(f_hz, dtype=float)
        idx = np.searchsorted(self.f_hz, f_hz)
        if np.any(idx >= self.f_hz.size) or not np.allclose(self.f_hz[np.minimum(idx, self.f_hz.size - 1)], f_hz,
                                                            rtol=1e-12, atol=0):
            raise ValueError("a measured plant is known at its measured frequencies only")
        H = self.H[idx]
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


def estimated_integrators(f_hz: np.ndarray, H: np.ndarray) -> int:
    """Integrators of a measured plant from its lowest half decade: ``-slope/20 dB`` per decade, if near a whole number."""
    lf = np.log10(f_hz)
    sel = lf <= lf[0] + 0.5
    if sel.sum() < 3:
        sel = np.arange(f_hz.size) < 3
    slope = np.polyfit(lf[sel], 20 * np.log10(np.abs(H[sel])), 1)[0]
    m = -slope / 20.0
    k = int(round(m))
    return k if 0 <= k <= 3 and abs(m - k) < 0.25 else 0


#: a resonance peak is resolved with at least this many points above its half-power level (-3 dB)
MIN_PEAK_POINTS = 3
#: a local maximum of |H| counts as a resonance peak this far (dB) above the lower of its flanks
PEAK_PROMINENCE_DB = 6.0


#: the prominence of a peak is taken this many standard deviations pessimistic (the peak lower, the flanks higher)
PEAK_SIGMAS = 2.0


def _db(x):
    return 20 * np.log10(np.maximum(x, 1e-300))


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
    mag = _db(np.abs(H))
    out = []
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
        if b - a + 1 < MIN_PEAK_POINTS:
            out.append({"frequency_hz": float(f_hz[i]), "points": int(b - a + 1),
                        "spacing": float(f_hz[i + 1] / f_hz[i] - 1.0)})
    return out


#: a count this far from a whole number of turns means the band misses part of the loop's phase
MAX_RESIDUE = 0.2
#: where the integrators dominate, ``|L|`` exceeds this (the band then starts on the asymptote)
START_LOOP_GAIN = 3.0


def controller_poles(A: np.ndarray, Ts: float | None) -> tuple[int, int]:
    """Poles of a controller outside the stability boundary and on it at ``z = 1`` (``s = 0``).

    Parameters
    ----------
    A : numpy.ndarray
        The controller's state matrix.
    Ts : float or None
        Its sample time, s (``None``: continuous).

    Returns
    -------
    unstable, integrators : int
        Poles with ``|z| > 1`` (``Re s > 0``) and poles at ``z = 1`` (``s = 0``), each to 1e-8.
    """
    if A.size == 0:
        return 0, 0
    p = np.linalg.eigvals(A)
    tol = 1e-8
    if Ts is None:
        at = np.abs(p) < tol
        return int(np.sum((p.real > tol) & ~at)), int(np.sum(at))
    at = np.abs(p - 1.0) < tol
    return int(np.sum((np.abs(p) > 1 + tol) & ~at)), int(np.sum(at))


def nyquist_stability(f_hz: np.ndarray, loop: np.ndarray, plant: MeasuredPlant, ctrl_A: np.ndarray,
                      ctrl_Ts: float | None, f_end_hz: float) -> dict:
    """The closed loop's stability on a measured plant, by the Nyquist criterion (module docstring).

    The measured band is completed at both ends as the criterion needs: below the first point the
    loop is taken on its asymptote (the phase of ``1 + L`` snapped to that of ``c/(j w)^m``, or to
    the real axis without integrators), above the last up to ``f_end_hz`` (the Nyquist frequency, or
    infinity) as small (``1 + L`` back on the positive real axis). Each assumption is checked: a
    loop still larger than :data:`END_LOOP_GAIN` at the last point, or one with integrators not yet
    above :data:`START_LOOP_GAIN` at the first, or a count more than :data:`MAX_RESIDUE` from a whole
    number, gives the verdict ``unknown``, with the reason.

    Parameters
    ----------
    f_hz : numpy.ndarray
        The measured frequencies, increasing, Hz.
    loop : numpy.ndarray
        ``L`` there (negative-feedback form).
    plant : MeasuredPlant
        The plant (its declared unstable poles and integrators).
    ctrl_A : numpy.ndarray
        The controller's state matrix (its poles are counted).
    ctrl_Ts : float or None
        The controller's sample time, s (``None``: continuous).
    f_end_hz : float
        Where the contour ends: the Nyquist frequency (sampled loops) or ``inf``, Hz.

    Returns
    -------
    dict
        ``method`` (``"nyquist"``), ``verdict`` (``stable``, ``unstable`` or ``unknown``),
        ``closed_loop_unstable`` (the count, ``None`` when unknown), ``residue``,
        ``open_loop_unstable`` and ``integrators`` (plant plus controller), ``band_hz`` (the measured
        band), ``loop_at_band_end`` (``|L|`` at the last point) and ``reason``.
    """
    cu, ci = controller_poles(ctrl_A, ctrl_Ts)
    P, m = plant.unstable + cu, plant.integrators + ci
    ph = np.unwrap(np.angle(1.0 + loop))
    quarter = np.pi / 2
    if m:  # 1 + L ~ c/(j w)^m: a multiple of pi/2 of m's parity
        start = quarter * (m % 2 + 2 * np.round((ph[0] / quarter - m % 2) / 2))
    else:  # 1 + L(0) is real
        start = np.pi * np.round(ph[0] / np.pi)
    end = 2 * np.pi * np.round(ph[-1] / (2 * np.pi))
    phase = np.concatenate([[start], ph, [end]])
    delta = 2.0 * (phase[-1] - phase[0]) - m * np.pi
    z = P - delta / (2 * np.pi)
    count, residue = int(round(z)), float(abs(z - round(z)))
    g0, g1 = float(abs(loop[0])), float(abs(loop[-1]))
    reasons = []
    if g1 > END_LOOP_GAIN and f_hz[-1] < f_end_hz * (1 - 1e-3):
        reasons.append(f"|L| is still {g1:.3g} at the last measured point ({f_hz[-1]:.4g} Hz): the loop beyond it is "
                       "unknown (measure up to where |L| < %g, or to the Nyquist frequency)" % END_LOOP_GAIN)
    if m and g0 < START_LOOP_GAIN:
        reasons.append(f"|L| is only {g0:.3g} at the first measured point ({f_hz[0]:.4g} Hz) although the loop has "
                       f"{m} integrator(s): the band does not start where they dominate (measure lower)")
    if residue > MAX_RESIDUE:
        reasons.append(f"the phase of 1 + L over the band gives {z:.2f} closed-loop poles outside, not a whole "
                       "number: the measurement misses part of the loop (too coarse near a crossing?)")
    verdict = "unknown" if reasons else ("stable" if count == 0 else "unstable")
    if not reasons:
        reasons.append(f"{count} closed-loop pole(s) outside the stability boundary (Nyquist: {P} open-loop "
                       f"unstable pole(s) declared or counted, {m} integrator(s))")
    return {"method": "nyquist", "verdict": verdict, "closed_loop_unstable": count if verdict != "unknown" else None,
            "residue": residue, "open_loop_unstable": P, "integrators": m,
            "band_hz": [float(f_hz[0]), float(f_hz[-1])], "loop_at_band_end": g1, "reason": "; ".join(reasons)}


def beyond_band_notes(f_hz: np.ndarray, loop: np.ndarray, crossings: list[dict]) -> dict:
    """Crossings the measurement cannot show: figure name -> why its value is unknown (not absent).

    A loop above 0 dB at the last measured point crosses it somewhere beyond; one below 0 dB at the
    first point with a rising magnitude towards it may cross below. The margin then reported is that
    of the measured crossings only, and this says so.
    """
    out = {}
    g0, g1 = abs(loop[0]), abs(loop[-1])
    if g1 > 1:
        out["phase_margin_deg"] = (f"|L| = {g1:.3g} at the last measured point ({f_hz[-1]:.4g} Hz): a gain crossover "
                                   "beyond the measurement is unknown, not absent")
    elif g0 < 1 and f_hz.size > 1 and abs(loop[1]) < g0:
        out["phase_margin_deg"] = (f"|L| = {g0:.3g} and rising towards the first measured point ({f_hz[0]:.4g} Hz): "
                                   "a gain crossover below the measurement is unknown, not absent")
    if not any(c["type"] == "phase_margin" for c in crossings) and "phase_margin_deg" not in out:
        side = "below" if g1 < 1 else "above"
        out["phase_margin_deg"] = f"no gain crossover: |L| stays {side} 1 over the measured band"
    return out


__all__ = ["END_LOOP_GAIN", "MAX_RESIDUE", "MIN_PEAK_POINTS", "MeasuredPlant", "START_LOOP_GAIN",
           "beyond_band_notes", "coarse_peaks", "controller_poles", "estimated_integrators", "nyquist_stability"]
