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
import scipy.optimize

Fn = Callable[[np.ndarray], np.ndarray]
NEGLIGIBLE_LOOP = 1e-8  # |L| below -160 dB: a phase "crossing" there carries no margin


def _db(x: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.maximum(np.abs(x), 1e-300))


def _sign_changes(y: np.ndarray) -> np.ndarray:
    s = np.signbit(y)
    return np.nonzero(s[1:] != s[:-1])[0]


def _interp_root(f: np.ndarray, y: np.ndarray, i: int) -> float:
    lf0, lf1 = np.log(f[i]), np.log(f[i + 1])
    y0, y1 = y[i], y[i + 1]
    t = y0 / (y0 - y1) if y0 != y1 else 0.5
    return float(np.exp(lf0 + t * (lf1 - lf0)))


def _refine_root(g: Callable[[float], float], f: np.ndarray, i: int) -> float:
    try:
        return float(scipy.optimize.brentq(lambda lf: g(np.exp(lf)), np.log(f[i]), np.log(f[i + 1]),
                                           xtol=1e-10, rtol=1e-12))
    except ValueError:
        return float("nan")


def first_crossing(f: np.ndarray, y_db: np.ndarray, level_db: float, falling: bool,
                   fn: Callable[[float], float] | None = None) -> float:
    """First frequency where ``y_db`` crosses ``level_db`` in the given direction.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB on ``f``.
    level_db : float
        Level in dB.
    falling : bool
        ``True``: first fall below the level; ``False``: first rise above it.
    fn : callable, optional
        ``fn(f_hz) -> magnitude in dB`` at one frequency, for refinement.

    Returns
    -------
    float
        Crossing frequency in Hz (interpolated), ``nan`` if there is none.

    Examples
    --------
    >>> f = np.array([1.0, 10.0, 100.0])
    >>> float(first_crossing(f, np.array([20.0, 0.0, -20.0]), -10.0, falling=True))  # linear in log f and dB
    31.622776601683803
    """
    fc, i, _ = first_crossing_weights(f, y_db, level_db, falling)
    if fn is not None and i >= 0:
        sign = 1.0 if falling else -1.0
        lr = _refine_root(lambda x: sign * (fn(x) - level_db), f, i)
        if np.isfinite(lr):
            return float(np.exp(lr))
    return fc


def _peak_index(y: np.ndarray) -> int:
    """The grid maximum of a curve (the piece of the interpolated peak)."""
    return int(np.argmax(y))


def _first_fall(d: np.ndarray) -> int:
    """Index ``i`` of the first fall of ``d`` through zero (``d[i] >= 0 > d[i+1]``), ``-1`` if none."""
    idx = np.nonzero((d[:-1] >= 0) & (d[1:] < 0))[0]
    return int(idx[0]) if idx.size else -1


def first_crossing_weights(f: np.ndarray, y_db: np.ndarray, level_db: float,
                           falling: bool) -> tuple[float, int, np.ndarray]:
    """The interpolated crossing of :func:`first_crossing` and its derivative with respect to ``y_db``.

    The crossing ``f_c = exp(log f_i + t (log f_{i+1} - log f_i))`` with ``t = d_i / (d_i - d_{i+1})``
    moves with the two grid values either side of it (the implicit-function theorem on the
    interpolant): ``d f_c = w_0 dy_i + w_1 dy_{i+1}``.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB on ``f``.
    level_db : float
        Level in dB.
    falling : bool
        As :func:`first_crossing`.

    Returns
    -------
    f_c : float
        The crossing in Hz (``nan`` if none).
    i : int
        Its grid interval (``-1`` if none).
    w : numpy.ndarray
        ``(w_0, w_1)`` in Hz per dB.
    """
    sign = 1.0 if falling else -1.0
    d = sign * (y_db - level_db)
    i = _first_fall(d)
    if i < 0:
        return float("nan"), -1, np.zeros(2)
    fc = _interp_root(f, d, i)
    d0, d1 = d[i], d[i + 1]
    span = np.log(f[i + 1]) - np.log(f[i])
    den = (d0 - d1) ** 2
    w = sign * fc * span * np.array([-d1, d0]) / den if den > 0 else np.zeros(2)
    return fc, i, w


def peak_db(f: np.ndarray, y_db: np.ndarray, fn: Callable[[float], float] | None = None) -> tuple[float, float]:
    """Peak of a magnitude curve, interpolated between grid points.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB.
    fn : callable, optional
        ``fn(f_hz) -> dB`` for a refinement by bounded maximisation.

    Returns
    -------
    peak_db : float
        Peak value in dB.
    f_peak_hz : float
        Its frequency in Hz.

    Examples
    --------
    >>> peak_db(np.array([1.0, 2.0, 4.0]), np.array([0.0, 3.0, 0.0]))  # the vertex of the parabola in log f
    (3.0, 2.0)
    """
    pk, fp, i, w = peak_weights(f, y_db)
    if fn is not None and w.size == 3:
        x = np.log(f[i - 1:i + 2])
        r = scipy.optimize.minimize_scalar(lambda lf: -fn(np.exp(lf)), bounds=(x[0], x[2]),
                                           method="bounded", options={"xatol": 1e-9})
        if r.success and -r.fun >= pk - 1e-9:
            return float(-r.fun), float(np.exp(r.x))
    return pk, fp


def peak_weights(f: np.ndarray, y_db: np.ndarray) -> tuple[float, float, int, np.ndarray]:
    """The interpolated peak of :func:`peak_db` and its derivative with respect to ``y_db``.

    The peak is the vertex of the parabola (in ``log f``) through the grid maximum and its two
    neighbours. By the envelope theorem its value moves with the three grid values as the
    parabola's Lagrange basis at the vertex: ``d peak = sum_k l_k(x_v) dy_{i-1+k}``. A peak at
    the grid's end (or without a concave parabola) is the grid value itself.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.
    y_db : numpy.ndarray
        Magnitude in dB.

    Returns
    -------
    peak_db : float
        Peak value in dB.
    f_peak_hz : float
        Its frequency in Hz.
    i : int
        The grid maximum.
    w : numpy.ndarray
        ``d peak / d y_db[i-1:i+2]`` (three entries), or ``[1.0]`` for ``y_db[i]`` alone.
    """
    i = _peak_index(y_db)
    x = np.log(f[max(i - 1, 0):i + 2])
    if 0 < i < f.size - 1 and np.all(np.diff(x) > 0) and np.all(np.isfinite(y_db[i - 1:i + 2])):
        y = y_db[i - 1:i + 2]
        # parabola through three points (non-uniform spacing)
        d1 = (y[1] - y[0]) / (x[1] - x[0])
        d2 = (y[2] - y[1]) / (x[2] - x[1])
        a = (d2 - d1) / (x[2] - x[0])
        if a < 0:
            b = d1 - a * (x[0] + x[1])
            xv = -b / (2 * a)
            if x[0] <= xv <= x[2]:
                yv = y[1] + a * (xv - x[1]) ** 2 + (b + 2 * a * x[1]) * (xv - x[1])
                if yv >= y[1]:
                    w = np.array([(xv - x[1]) * (xv - x[2]) / ((x[0] - x[1]) * (x[0] - x[2])),
                                  (xv - x[0]) * (xv - x[2]) / ((x[1] - x[0]) * (x[1] - x[2])),
                                  (xv - x[0]) * (xv - x[1]) / ((x[2] - x[0]) * (x[2] - x[1]))])
                    return float(yv), float(np.exp(xv)), i, w
                return float(y[1]), float(np.exp(xv)), i, np.array([0.0, 1.0, 0.0])
    return float(y_db[i]), float(f[i]), i, np.ones(1)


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
            lr = _refine_root(lambda x: float(np.log(abs(single(x)))), f, int(i))
            fc = float(np.exp(lr)) if np.isfinite(lr) else float("nan")
        if not np.isfinite(fc):
            fc = _interp_root(f, mag, int(i))
        Lc = single(fc) if single is not None else _interp_complex(f, loop, int(i), fc)
        out.append({"type": "phase_margin", "frequency_hz": fc, "margin_deg": signed_phase_margin_deg(Lc)})
    im = loop.imag
    for i in gm_at:
        fc = float("nan")
        if single is not None:
            lr = _refine_root(lambda x: float(single(x).imag), f, i)
            fc = float(np.exp(lr)) if np.isfinite(lr) else float("nan")
        if not np.isfinite(fc):
            fc = _interp_root(f, im, i)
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
    pm_at = [int(i) for i in _sign_changes(mag)]
    gm_at = [int(i) for i in _sign_changes(loop.imag) if loop.real[i] < 0 and loop.real[i + 1] < 0]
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
    return float(-_db(np.array([Lc]))[0])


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
        y = _db(disk_curve(loop))
        g = (lambda x: float(_db(disk_curve(fn(np.array([x]))))[0])) if fn else None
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
    y = _db(modulus_curve(loop))
    g = (lambda x: float(_db(modulus_curve(fn(np.array([x]))))[0])) if fn else None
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
    t_db, s_db = _db(T), _db(S)
    return {"f3db_hz": first_crossing(f, t_db, -3.0, falling=True, fn=fT),
            "bandwidth_s_hz": first_crossing(f, s_db, -3.0, falling=False, fn=fS),
            "t_peak_db": peak_db(f, t_db, fT)[0], "s_peak_db": peak_db(f, s_db, fS)[0], "t_db": t_db, "s_db": s_db}
