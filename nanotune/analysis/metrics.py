"""Scalar closed-loop figures and margin definitions (the one module that owns them).

- ``f3db_hz`` / ``bandwidth_t_hz``: first frequency where ``|T|`` falls through
  -3 dB (Pechgraber et al., Table I ``f_3dB``).
- ``bandwidth_s_hz``: first frequency where ``|S|`` rises through -3 dB (the
  definition of the XY-stage and damping-PI papers).
- ``t_peak_db``, ``s_peak_db``: ``||T||_inf``, ``||S||_inf`` in dB.
- Margins of the loop broken at the plant input, ``L = -G_uy P_m``: a phase
  margin ``180 deg + arg L`` (wrapped to (-180, 180]) at *every* gain
  crossover ``|L| = 1`` and a gain margin ``-20 log10 |L|`` at *every* phase
  crossover ``arg L = -180 deg``, sorted by frequency (like MATLAB's
  ``allmargin``), never a single "minimum over crossings". Phase crossings
  where ``|L|`` is negligible (below -160 dB) are not margins and are left out.
- Disk margin (balanced, skew 0) and modulus margin ``1/||S_in||_inf`` of the
  same loop.

Crossings and peaks are interpolated between grid points (linear in
``log f`` for crossings, parabolic for peaks), so that they are continuous
functions of the design parameters; when a callback evaluating the
response at arbitrary frequencies is given, they are refined by root
finding (``brentq``) and bounded scalar minimisation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from nanotune.analysis.crossings import db, first_crossing, interp_root, peak_db, refine_root, sign_changes

Fn = Callable[[np.ndarray], np.ndarray]
NEGLIGIBLE_LOOP = 1e-8  # |L| below -160 dB: a phase "crossing" there carries no margin


def margins(f: np.ndarray, loop: np.ndarray, fn: Fn | None = None) -> list[dict]:
    """Every gain and phase crossover of a loop gain, with its margin.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    loop : numpy.ndarray
        Loop gain ``L(j 2 pi f)`` in negative-feedback form (1).
    fn : callable, optional
        ``fn(f_hz_array) -> L`` for refinement by root finding.

    Returns
    -------
    list of dict
        ``{"type": "phase_margin", "frequency_hz", "margin_deg"}`` at every
        gain crossover and ``{"type": "gain_margin", "frequency_hz",
        "margin_db"}`` at every phase crossover, sorted by frequency.

    Examples
    --------
    >>> f = np.logspace(0, 3, 2000)
    >>> s = 2j * np.pi * f
    >>> m = margins(f, 1e4 / (s * (s + 100)))  # an integrator and a pole at 100 rad/s: one gain crossover
    >>> [(c["type"], round(c["frequency_hz"], 3), round(c["margin_deg"], 2)) for c in m]
    [('phase_margin', 12.512, 51.83)]
    """
    out = []
    mag, pm_at, gm_at = crossing_intervals(loop)
    single = (lambda x: fn(np.array([x]))[0]) if fn is not None else None
    for i in pm_at:
        fc = float("nan")
        if single is not None:
            lr = refine_root(lambda x: float(np.log(abs(single(x)))), f, int(i))
            fc = float(np.exp(lr)) if np.isfinite(lr) else float("nan")
        if not np.isfinite(fc):
            fc = interp_root(f, mag, int(i))
        Lc = single(fc) if single is not None else _interp_complex(f, loop, int(i), fc)
        out.append({"type": "phase_margin", "frequency_hz": fc, "margin_deg": signed_phase_margin_deg(Lc)})
    im = loop.imag
    for i in gm_at:
        fc = float("nan")
        if single is not None:
            lr = refine_root(lambda x: float(single(x).imag), f, i)
            fc = float(np.exp(lr)) if np.isfinite(lr) else float("nan")
        if not np.isfinite(fc):
            fc = interp_root(f, im, i)
        Lc = single(fc) if single is not None else _interp_complex(f, loop, i, fc)
        if abs(Lc) < NEGLIGIBLE_LOOP:
            continue  # the loop passes through ~0 (e.g. a Tustin zero at Nyquist): no crossing of -1's ray
        out.append({"type": "gain_margin", "frequency_hz": fc, "margin_db": signed_gain_margin_db(Lc)})
    out.sort(key=lambda d: d["frequency_hz"])
    return out


#: a phase crossing this close to the Nyquist frequency (relative) is the contour's end, reported once at it
NYQUIST_END_RTOL = 1e-4


def nyquist_end(crossings: list[dict], f_nyquist_hz: float, L_nyquist: complex) -> list[dict]:
    """The phase crossing at the Nyquist frequency, one way for every sampled loop.

    A sampled loop is real at the Nyquist frequency: where it is negative (and not negligible) the
    contour ends on the negative real axis, a phase crossover with its gain margin. It is reported
    exactly there, whether or not the grid's last interval happened to bracket it; a crossing the grid
    found within :data:`NYQUIST_END_RTOL` of it is that one.

    Parameters
    ----------
    crossings : list of dict
        :func:`margins` of the loop.
    f_nyquist_hz : float
        The Nyquist frequency, Hz.
    L_nyquist : complex
        The loop there.

    Returns
    -------
    list of dict
        The crossings, sorted by frequency.
    """
    out = [c for c in crossings
           if not (c["type"] == "gain_margin" and c["frequency_hz"] >= f_nyquist_hz * (1 - NYQUIST_END_RTOL))]
    L = complex(L_nyquist)
    if L.real < 0 and abs(L.imag) <= 1e-6 * abs(L) and abs(L) >= NEGLIGIBLE_LOOP:
        out.append({"type": "gain_margin", "frequency_hz": float(f_nyquist_hz), "margin_db": signed_gain_margin_db(L)})
    return sorted(out, key=lambda c: c["frequency_hz"])


def crossing_intervals(loop: np.ndarray) -> tuple[np.ndarray, list[int], list[int]]:
    """``log |L|`` and the grid intervals of the gain crossovers and of the phase crossovers on the negative real axis.

    The gain crossovers are the sign changes of ``log |L|``; the phase crossovers those of
    ``Im L`` with ``Re L < 0`` at both ends (:func:`margins`).
    """
    mag = np.log(np.maximum(np.abs(loop), 1e-300))
    pm_at, gm_at = _crossings(mag, loop)
    return mag, pm_at, gm_at


def _crossings(mag: np.ndarray, loop: np.ndarray) -> tuple[list[int], list[int]]:
    """The intervals of :func:`crossing_intervals` (the pieces of the interpolated margins)."""
    pm_at = [int(i) for i in sign_changes(mag)]
    gm_at = [int(i) for i in sign_changes(loop.imag) if loop.real[i] < 0 and loop.real[i + 1] < 0]
    return pm_at, gm_at


def signed_phase_margin_deg(Lc: complex) -> float:
    """The phase margin of a gain crossover ``L_c`` (``|L_c| = 1``): ``180 deg + arg L_c`` wrapped to (-180, 180].

    Examples
    --------
    >>> round(signed_phase_margin_deg(np.exp(-1j * np.radians(140.0))), 9)  # L at -140 deg
    40.0
    """
    pm = float(np.degrees(np.angle(Lc))) + 180.0
    pm = (pm + 180.0) % 360.0 - 180.0
    return 180.0 if pm == -180.0 else pm


def signed_gain_margin_db(Lc: complex) -> float:
    """The gain margin of a phase crossover ``L_c`` (on the negative real axis): ``-20 log10 |L_c|`` in dB."""
    return float(-db(np.array([Lc]))[0])


def modulus_curve(loop: np.ndarray) -> np.ndarray:
    """``1/(1 + L)``, whose peak is the inverse of the modulus margin."""
    return 1.0 / (1.0 + loop)


def disk_curve(loop: np.ndarray) -> np.ndarray:
    """``(1 - L)/(1 + L)``, whose peak ``p`` gives the balanced disk margin ``alpha = 2 / p``."""
    return (1.0 - loop) / (1.0 + loop)


def _interp_complex(f: np.ndarray, y: np.ndarray, i: int, fc: float) -> complex:
    t = (np.log(fc) - np.log(f[i])) / (np.log(f[i + 1]) - np.log(f[i]))
    return complex(y[i] + t * (y[i + 1] - y[i]))


def value_at(f: np.ndarray, y: np.ndarray, f0: float) -> complex:
    """Value of a response at ``f0`` (Hz): exact if on the grid, else log-f interpolation."""
    j = np.searchsorted(f, f0)
    if j < f.size and np.isclose(f[j], f0, rtol=1e-12):
        return complex(y[j])
    j = int(np.clip(j - 1, 0, f.size - 2))
    return _interp_complex(f, y, j, f0)


def disk_margin(f: np.ndarray, loop: np.ndarray, fn: Fn | None = None) -> dict:
    """Balanced (skew 0) disk margin of a loop gain.

    ``alpha = 2 / ||(1 - L)/(1 + L)||_inf``: the loop stays stable for every
    simultaneous gain and phase change in the disk of that size, i.e. gains in
    ``[(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)]`` and phases
    within ``+-2 atan(alpha/2)`` (Seiler, Packard and Gahinet, 2020).

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    loop : numpy.ndarray
        Loop gain (negative-feedback form).
    fn : callable, optional
        ``fn(f_hz_array) -> L`` for refining the peak.

    Returns
    -------
    dict
        ``alpha`` (1), ``gain_margin_db`` ``[low, high]``, ``phase_margin_deg``, ``frequency_hz``.
    """
    with np.errstate(all="ignore"):
        y = db(disk_curve(loop))
        g = (lambda x: float(db(disk_curve(fn(np.array([x]))))[0])) if fn else None
    pk, fp = peak_db(f, y, g)
    alpha = 2.0 / 10 ** (pk / 20)
    if alpha < 2:
        gm = [20 * np.log10((1 - alpha / 2) / (1 + alpha / 2)), 20 * np.log10((1 + alpha / 2) / (1 - alpha / 2))]
    else:
        gm = [float("-inf"), float("inf")]
    return {"alpha": float(alpha), "gain_margin_db": [float(x) for x in gm],
            "phase_margin_deg": float(np.degrees(2 * np.arctan(alpha / 2))), "frequency_hz": float(fp)}


def modulus_margin(f: np.ndarray, loop: np.ndarray, fn: Fn | None = None) -> float:
    """Modulus margin ``1/||1/(1 + L)||_inf``: the shortest distance of ``L`` to -1 (1).

    Examples
    --------
    >>> f = np.logspace(0, 3, 2000)
    >>> s = 2j * np.pi * f
    >>> round(modulus_margin(f, 1e4 / (s * (s + 100))), 4)  # min |1 + L|
    0.6813
    """
    y = db(modulus_curve(loop))
    g = (lambda x: float(db(modulus_curve(fn(np.array([x]))))[0])) if fn else None
    pk, _ = peak_db(f, y, g)
    return float(10 ** (-pk / 20))


#: the phase margin of a loop that never crosses |L| = 1 and the gain margin of one that never crosses -180 deg
NO_CROSSING_PM_DEG = 180.0
NO_CROSSING_GM_DB = 100.0


def smallest_margins(crossings: list[dict], missing: float | None = None) -> tuple[float, float]:
    """The smallest phase margin (deg) and gain margin (dB) over every crossing of :func:`margins`.

    The phase margin of a crossing is its angular distance from -1, ``|180 deg + arg L|``
    (wrapped to [0, 180]): a crossing near ``L = +1`` is 170 deg away from the critical point,
    not -170 deg. Likewise the gain margin of a phase crossover is its distance ``|20 log10 |L||``
    in dB: a crossover where ``|L| > 1`` (a conditionally stable loop at low frequency) tolerates a
    gain *reduction* of that much. Each crossing's signed margin is in :func:`margins`. A loop without a gain
    crossover has :data:`NO_CROSSING_PM_DEG`, one without a phase crossover
    :data:`NO_CROSSING_GM_DB` (finite, so that a constraint on it stays finite), unless ``missing`` is given
    (a report's ``nan``: the figure does not exist).
    """
    pm = [abs(m["margin_deg"]) for m in crossings if m["type"] == "phase_margin"]
    gm = [abs(m["margin_db"]) for m in crossings if m["type"] == "gain_margin"]
    no_pm = NO_CROSSING_PM_DEG if missing is None else missing
    no_gm = NO_CROSSING_GM_DB if missing is None else missing
    return (min(pm) if pm else no_pm), (min(gm) if gm else no_gm)


#: a loop whose log-magnitude slope stays within this of constant over the last probed decade is asymptotic there
ASYMPTOTE_SLOPE_TOL = 0.05
#: ... and whose phase moves less than this (deg)
ASYMPTOTE_PHASE_TOL_DEG = 2.0


def _asymptote(f: np.ndarray, loop: np.ndarray, end: int) -> tuple[float, float] | None:
    """``(slope, |L|)`` of ``log |L|`` in ``log f`` over the last decade at one end (``0`` low, ``-1`` high).

    ``None`` unless the loop is asymptotic there (a constant slope and phase over two half-decades).
    """
    lf = np.log10(f)
    sel = lf <= lf[0] + 1.0 if end == 0 else lf >= lf[-1] - 1.0
    idx = np.nonzero(sel)[0]
    if idx.size < 4:
        return None
    mag = np.log10(np.maximum(np.abs(loop[idx]), 1e-300))
    ph = np.unwrap(np.angle(loop[idx]))
    half = idx.size // 2
    s1 = (mag[half] - mag[0]) / (lf[idx[half]] - lf[idx[0]])
    s2 = (mag[-1] - mag[half]) / (lf[idx[-1]] - lf[idx[half]])
    if abs(s1 - s2) > ASYMPTOTE_SLOPE_TOL or np.degrees(np.ptp(ph)) > ASYMPTOTE_PHASE_TOL_DEG:
        return None
    k = 0 if end == 0 else -1
    return float(s1 if end == 0 else s2), float(abs(loop[idx[k]]))


def asymptotic_crossings(f: np.ndarray, loop: np.ndarray) -> list[dict]:
    """Gain crossovers beyond the probed frequencies, from the loop's asymptote (``extrapolated: true``).

    Below the lowest frequency a loop with ``|L| < 1`` whose magnitude still rises towards DC along a
    settled asymptote ``|L| = |L_0| (f/f_0)^s`` (``s < 0``, constant phase) crosses 0 dB at
    ``f_c = f_0 |L_0|^(-1/s)`` with the phase of ``L_0``; likewise above the highest frequency for a loop
    with ``|L| > 1`` falling along its asymptote.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz (the figures' frequencies, probes included).
    loop : numpy.ndarray
        Loop gain there (negative-feedback form).

    Returns
    -------
    list of dict
        Zero, one or two ``phase_margin`` entries as :func:`margins`, with ``extrapolated: true``.
    """
    out = []
    for end, below in ((0, True), (-1, False)):
        a = _asymptote(f, loop, end)
        if a is None:
            continue
        slope, m0 = a
        if below and m0 < 1 and slope < -ASYMPTOTE_SLOPE_TOL or not below and m0 > 1 and slope < -ASYMPTOTE_SLOPE_TOL:
            fc = float(f[end] * m0 ** (-1.0 / slope))
            out.append({"type": "phase_margin", "frequency_hz": fc, "margin_deg": signed_phase_margin_deg(
                loop[end] / abs(loop[end])), "extrapolated": True})
    return out


def figure_notes(f: np.ndarray, t_db: np.ndarray, s_db: np.ndarray, loop: np.ndarray, f3db_hz: float,
                 bandwidth_s_hz: float, crossings: list[dict], integrating: bool = False) -> dict:
    """Why a bandwidth or a margin does not exist: figure name -> one line, for each one that is ``nan``.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz searched (the grid with the probes beyond it).
    t_db, s_db : numpy.ndarray
        ``|T|``, ``|S|`` in dB there.
    loop : numpy.ndarray
        The loop gain there.
    f3db_hz, bandwidth_s_hz : float
        The bandwidths found (``nan`` if none).
    crossings : list of dict
        :func:`margins` (and :func:`asymptotic_crossings`).
    integrating : bool
        The loop has integrators (``|L|`` grows without bound towards DC): no note then calls its
        crossover absent or its DC gain finite.

    Returns
    -------
    dict
        Keys among ``f3db_hz``, ``bandwidth_s_hz``, ``phase_margin_deg``, ``gain_margin_db``.
    """
    span = f"{f[0]:.3g} to {f[-1]:.4g} Hz"
    out = {}
    if not np.isfinite(f3db_hz):
        if integrating and t_db[0] < -3.0:  # an integrating loop's |T| is 0 dB at DC: it falls below the probes
            out["f3db_hz"] = f"|T| falls through -3 dB below {f[0]:.3g} Hz (an integrating loop's |T| is 0 dB at DC)"
        else:
            out["f3db_hz"] = (f"|T| is below -3 dB at every frequency from {span} (its DC gain is {t_db[0]:.3g} dB)"
                              if t_db[0] < -3.0 else f"|T| does not fall through -3 dB from {span}")
    if not np.isfinite(bandwidth_s_hz):
        out["bandwidth_s_hz"] = (f"|S| is above -3 dB at every frequency from {span}" if s_db[0] > -3.0
                                 else f"|S| does not rise through -3 dB from {span}")
    mag = np.abs(loop)
    if not any(c["type"] == "phase_margin" for c in crossings):
        side = "below" if np.all(mag < 1) else "above" if np.all(mag > 1) else "on both sides of"
        out["phase_margin_deg"] = f"no gain crossover: |L| stays {side} 1 from {span}"
        if integrating and mag[0] < 1:  # an integrator's |L| grows without bound: it crosses, below the probes
            out["phase_margin_deg"] = (f"the gain crossover lies below {f[0]:.3g} Hz, where the integrating loop's "
                                       f"|L| is still {mag[0]:.3g}: it is not found")
    if not any(c["type"] == "gain_margin" for c in crossings):
        out["gain_margin_db"] = f"no phase crossover: arg L does not reach -180 deg where |L| > -160 dB, from {span}"
    return out


def margin_figures(f: np.ndarray, loop: np.ndarray, fn: Fn | None = None) -> dict:
    """The four margin figures of a loop broken at the plant input.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    loop : numpy.ndarray
        Loop gain (negative-feedback form).
    fn : callable, optional
        ``fn(f_hz_array) -> L`` for refinement between grid points.

    Returns
    -------
    dict
        ``modulus_margin`` (1), ``disk_margin`` (alpha, 1), ``phase_margin_deg`` and
        ``gain_margin_db`` (the smallest over all crossings, deg and dB).
    """
    with np.errstate(all="ignore"):
        pm, gm = smallest_margins(margins(f, loop, fn))
        return {"modulus_margin": modulus_margin(f, loop, fn), "disk_margin": disk_margin(f, loop, fn)["alpha"],
                "phase_margin_deg": pm, "gain_margin_db": gm}


def loop_figures(f: np.ndarray, T: np.ndarray, S: np.ndarray, fT: Callable[[float], float] | None = None,
                 fS: Callable[[float], float] | None = None) -> dict:
    """The closed-loop figures of Table I from ``T`` and ``S``: the one definition every path uses.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    T, S : numpy.ndarray
        Complementary sensitivity and sensitivity there (1).
    fT, fS : callable, optional
        ``f(f_hz) -> dB`` of ``|T|`` and ``|S|`` at one frequency, for refinement between points.

    Returns
    -------
    dict
        ``f3db_hz`` (first fall of ``|T|`` through -3 dB), ``bandwidth_s_hz`` (first rise of ``|S|``
        through -3 dB), ``t_peak_db``, ``s_peak_db`` (``||T||_inf``, ``||S||_inf``), and ``t_db``,
        ``s_db`` (the curves in dB, for gradients).
    """
    t_db, s_db = db(T), db(S)
    return {"f3db_hz": first_crossing(f, t_db, -3.0, falling=True, fn=fT),
            "bandwidth_s_hz": first_crossing(f, s_db, -3.0, falling=False, fn=fS),
            "t_peak_db": peak_db(f, t_db, fT)[0], "s_peak_db": peak_db(f, s_db, fS)[0], "t_db": t_db, "s_db": s_db}
