"""Stability of a loop on a measured plant by the Nyquist criterion, with the contour completed from what is known.

With ``P`` open-loop poles outside the unit circle (declared for the plant, counted for the
controller) and ``m`` on it at ``z = 1`` (integrators of plant and controller), the closed loop has
``Z = P - Delta/(2 pi)`` poles outside, where ``Delta`` is the change of ``arg(1 + L)`` once around
the unit circle, passing ``z = 1`` outside: twice the change from ``w = 0`` to the Nyquist frequency
plus ``-m pi`` for the detour (:func:`nyquist_stability`).

The measurement covers part of that contour; the rest is completed, each completion with a bound on
its error, and the verdict is ``unknown`` (with the reason) only where a bound could change the count:

- below the first trusted line the controller is exact and the plant follows its asymptote
  ``c/(j w)^m`` (flat without integrators), fitted to the lowest decade of lines
  (:meth:`~nanotune.analysis.measured.MeasuredPlant.low_asymptote`, which also bounds its relative
  error ``e``); the phase of ``1 + L`` is computed along it from :data:`LOW_DECADES` decades below
  the band, where the integrators (or the DC gain) fix it. Should ``|1 + L|`` come within ``e |L|``
  of zero there, the completion could encircle ``-1``: unknown;
- above the last trusted line up to the Nyquist frequency the plant's phase is unknown, its
  magnitude bounded by the roll-off of the top decade
  (:meth:`~nanotune.analysis.measured.MeasuredPlant.high_bound`); with the controller exact, a
  bound on ``|L|`` below 1 keeps ``1 + L`` in the right half plane (no encirclement); a bound of
  1 or more: unknown.

A controller pole whose continuous equivalent ``|s| = |ln z|/Ts`` lies a decade and more below the
first line (``z = 1 + 2e-6`` at 4 kHz, as MATLAB's 15 digits print an integrator) acts as an
integrator throughout the band and beyond it down to where the completion ends: it is counted as
one, whichever side of the unit circle its digits put it on, and the verdict says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.plant.statespace import ss_zpk

#: a count this far from a whole number of turns means the band misses part of the loop's phase
MAX_RESIDUE = 0.2
#: a controller pole this many times below the first line's angular frequency (|s|) counts as an integrator
NEAR_INTEGRATOR_DECADES = 1.0
#: the low completion starts this many decades below the first line (or a decade above a near-integrator pole)
LOW_DECADES = 6
#: points of each completion
COMPLETION_POINTS = 400


def controller_poles(A: np.ndarray, Ts: float | None, f_first_hz: float | None = None) -> tuple[int, int, list]:
    """Poles of a controller outside the stability boundary, and its integrators.

    Parameters
    ----------
    A : numpy.ndarray
        The controller's state matrix.
    Ts : float or None
        Its sample time, s (``None``: continuous).
    f_first_hz : float, optional
        The first line of the band: a pole with ``|s|`` a decade and more below ``2 pi f_first`` counts
        as an integrator (without it: poles at ``z = 1`` to 1e-8).

    Returns
    -------
    unstable : int
        Poles with ``|z| > 1`` (``Re s > 0``) that are not integrators.
    integrators : int
        Poles counted as integrators.
    near : list of complex
        The poles counted as integrators that are not exactly at ``z = 1`` (``s = 0``), as ``s`` (rad/s).
    """
    if A.size == 0:
        return 0, 0, []
    p = np.linalg.eigvals(A)
    s = p if Ts is None else np.log(p.astype(complex)) / Ts
    exact = np.abs(p) < 1e-8 if Ts is None else np.abs(p - 1.0) < 1e-8
    near = np.zeros(p.size, dtype=bool)
    if f_first_hz is not None:
        near = np.abs(s) < 2 * np.pi * f_first_hz * 10.0 ** -NEAR_INTEGRATOR_DECADES
    at = exact | near
    outside = (p.real > 1e-8) if Ts is None else (np.abs(p) > 1 + 1e-8)
    return int(np.sum(outside & ~at)), int(np.sum(at)), [complex(x) for x in s[near & ~exact]]


def _loop(ctrl, plant, f: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``L = -G_uy P_m`` (negative-feedback form) of a controller on a plant ``H`` at ``f``."""
    G_uy, _ = ctrl.freqresp(f)
    return -G_uy[:, 0] * plant.paths(f, H).Pm[:, 0]


@dataclass(frozen=True)
class LowCompletion:
    """The loop below the first line: the controller exact, the plant on its asymptote.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies, Hz, increasing, below the first line.
    loop : numpy.ndarray
        The completed loop there.
    error : float
        The plant asymptote's relative error bound.
    problem : str or None
        Why the completion cannot decide (it passes within its error of -1), else ``None``.
    at : callable
        ``at(f_hz) -> L``: the completed loop anywhere below the first line (crossings are refined on it).
    """

    f_hz: np.ndarray
    loop: np.ndarray
    error: float
    problem: str | None
    at: object


def low_completion(plant, ctrl, near: list) -> LowCompletion:
    """The loop below the first line (:class:`LowCompletion`).

    Parameters
    ----------
    plant : MeasuredPlant
        The plant (its band and asymptote).
    ctrl : DiscreteController
        The controller.
    near : list of complex
        The controller's poles counted as integrators (``s``, rad/s): the completion stays a decade above them.

    Returns
    -------
    LowCompletion
        The completion (empty when the band starts at the floor).
    """
    mp = plant.integrators
    c, err, f0 = plant.low_asymptote()

    def H(f):
        jw = 2j * np.pi * np.asarray(f, dtype=float)
        if mp:
            return c / jw ** mp
        ph0 = float(np.angle(c))  # flat: its phase returns linearly to that of a real DC gain
        dc = 0.0 if abs(ph0) < np.pi / 2 else np.pi * np.sign(ph0)
        return np.abs(c) * np.exp(1j * (dc + (ph0 - dc) * np.asarray(f) / f0))

    def at(f):
        return _loop(ctrl, plant, np.asarray(f, dtype=float), H(f))

    floor = max((10 * abs(x) / (2 * np.pi) for x in near), default=0.0)
    f_min = max(f0 * 10.0 ** -LOW_DECADES, floor)
    if f_min >= f0:
        return LowCompletion(np.zeros(0), np.zeros(0, dtype=complex), err, None, at)
    f = np.logspace(np.log10(f_min), np.log10(f0), COMPLETION_POINTS)[:-1]
    L = at(f)
    close = np.abs(1.0 + L) <= err * np.abs(L)
    problem = None
    if np.any(close):
        k = int(np.argmax(close))
        problem = (f"below the first line ({f0:.4g} Hz) the loop, completed with the plant on its asymptote "
                   f"(within {err * 100:.2g} %), passes within that error of -1 near {f[k]:.3g} Hz: measure lower")
    return LowCompletion(f, L, err, problem, at)


def high_bound(plant, ctrl, f_end_hz: float) -> tuple[float, float]:
    """The largest bound on ``|L|`` between the last line and ``f_end_hz``, and where.

    Parameters
    ----------
    plant : MeasuredPlant
        The plant.
    ctrl : DiscreteController
        The controller.
    f_end_hz : float
        Where the contour ends (the Nyquist frequency, or infinity), Hz.

    Returns
    -------
    bound : float
        ``max |C(f)| |H|_bound(f)`` above the last line (0 when the band reaches ``f_end_hz``).
    f_hz : float
        Where it is largest.
    """
    a, slope, f1 = plant.high_bound()
    top = f_end_hz if np.isfinite(f_end_hz) else f1 * 1e4
    if f1 >= top * (1 - 1e-3):
        return 0.0, f1
    f = np.logspace(np.log10(f1), np.log10(top * (1 - 1e-9)), COMPLETION_POINTS)[1:]
    G_uy, _ = ctrl.freqresp(f)
    b = np.abs(G_uy[:, 0]) * a * (f / f1) ** slope
    k = int(np.argmax(b))
    return float(b[k]), float(f[k])


#: points on each lightly damped controller pole or zero pair inside the band, over f_n (1 +- 6 zeta)
FEATURE_POINTS = 60
#: points on each resolved plant peak between its lines (the local second-order model)
PEAK_POINTS = 40


def controller_roots(ctrl) -> np.ndarray:
    """The poles and zeros of a controller's position path ``G_uy[:, 0]`` as ``s`` (rad/s).

    Parameters
    ----------
    ctrl : DiscreteController
        The controller.

    Returns
    -------
    numpy.ndarray
        Complex roots (a discrete controller's mapped by ``s = ln z / Ts``).
    """
    if ctrl.A.size == 0:
        return np.zeros(0, dtype=complex)
    z, p, _ = ss_zpk(ctrl.A, ctrl.By[:, :1], ctrl.C, ctrl.Dy[:1, :1])
    r = np.concatenate([np.asarray(z, dtype=complex), np.asarray(p, dtype=complex)])
    r = r[np.isfinite(r)]
    if ctrl.Ts is not None:
        r = np.log(r[np.abs(r) > 0]) / ctrl.Ts
    return r


def band_grid(plant, ctrl) -> tuple[np.ndarray, list[dict]]:
    """The frequencies a loop on a measured plant is evaluated at: its lines, and between them where it changes fast.

    Around every lightly damped (``zeta < 0.2``) pole or zero pair of the controller inside the band,
    :data:`FEATURE_POINTS` points over ``f_n (1 +- 6 zeta)`` (the controller is exact there, the plant
    interpolated), and over every resolved plant peak :data:`PEAK_POINTS` (its local model).

    Parameters
    ----------
    plant : MeasuredPlant
        The plant.
    ctrl : DiscreteController
        The controller.

    Returns
    -------
    f : numpy.ndarray
        Increasing frequencies, Hz, from the first line to the last.
    narrow : list of dict
        ``{"frequency_hz", "zeta"}`` per controller feature narrower than three lines (its ``2 zeta f_n``
        against the local line spacing).
    """
    f = plant.f_hz
    extra, narrow = [], []
    for r in controller_roots(ctrl):
        w = abs(r)
        if w == 0 or r.imag <= 0:
            continue
        fn, zeta = w / (2 * np.pi), -r.real / w
        if not (f[0] < fn < f[-1]) or abs(zeta) >= 0.2:
            continue
        half = max(6 * abs(zeta), 0.01)
        extra.append(np.geomspace(fn * (1 - min(half, 0.9)), fn * (1 + half), FEATURE_POINTS))
        i = int(np.clip(np.searchsorted(f, fn), 1, f.size - 1))
        spacing = f[i] / f[i - 1] - 1.0
        if 2 * abs(zeta) < 3 * spacing:
            narrow.append({"frequency_hz": float(fn), "zeta": float(zeta)})
    f = plant_grid(plant)
    if extra:
        e = np.concatenate(extra)
        f = np.unique(np.concatenate([f, e[(e > f[0]) & (e < f[-1])]]))
    return f, narrow


def plant_grid(plant) -> np.ndarray:
    """A measured plant's lines and :data:`PEAK_POINTS` points over each resolved peak (its local model), Hz."""
    f = plant.f_hz
    extra = [np.linspace(pk["f_lo"], pk["f_hi"], PEAK_POINTS) for pk in plant._interpolant[2]]
    if not extra:
        return f
    e = np.concatenate(extra)
    return np.unique(np.concatenate([f, e[(e > f[0]) & (e < f[-1])]]))


def nyquist_stability(f_hz: np.ndarray, loop: np.ndarray, plant, ctrl, f_end_hz: float,
                      low: LowCompletion | None = None) -> dict:
    """The closed loop's stability on a measured plant, by the Nyquist criterion (module docstring).

    Parameters
    ----------
    f_hz : numpy.ndarray
        The band's frequencies (lines and points between them), increasing, Hz.
    loop : numpy.ndarray
        ``L`` there (negative-feedback form).
    plant : MeasuredPlant
        The plant (its declared unstable poles, its integrators, its asymptotes).
    ctrl : DiscreteController
        The controller (exact beyond the band; its poles are counted).
    f_end_hz : float
        Where the contour ends: the Nyquist frequency (sampled loops) or ``inf``, Hz.
    low : LowCompletion, optional
        The completion below the band (:func:`low_completion`; made here when not given).

    Returns
    -------
    dict
        ``method`` (``"nyquist"``), ``verdict`` (``stable``, ``unstable`` or ``unknown``),
        ``closed_loop_unstable`` (the count, ``None`` when unknown), ``residue``,
        ``open_loop_unstable`` and ``integrators`` (plant plus controller), ``controller_near_integrators``
        (``s`` of the controller poles counted as integrators, rad/s), ``band_hz`` (the trusted band),
        ``loop_at_band_end`` (``|L|`` at the last point), ``loop_bound_beyond`` (the bound above it),
        ``completion_error`` (the low asymptote's) and ``reason``.
    """
    cu, ci, near = controller_poles(ctrl.A, ctrl.Ts, float(f_hz[0]))
    P, m = plant.unstable + cu, plant.integrators + ci
    reasons = []
    if not plant.integrators_known:
        reasons.append(f"the plant's integrators are unknown ({plant.integrators_from})")
    low = low if low is not None else low_completion(plant, ctrl, near)
    f_lo, err = low.f_hz, low.error
    if low.problem:
        reasons.append(low.problem)
    path = np.concatenate([low.loop, loop])
    ph = np.unwrap(np.angle(1.0 + path))
    quarter = np.pi / 2
    if m:  # 1 + L ~ c/(j w)^m at the completion's low end: a multiple of pi/2 of m's parity
        start = quarter * (m % 2 + 2 * np.round((ph[0] / quarter - m % 2) / 2))
    else:  # 1 + L(0) is real
        start = np.pi * np.round(ph[0] / np.pi)
    if abs(ph[0] - start) > np.pi / 4:
        reasons.append(f"at the low end of the completion ({(f_lo[0] if f_lo.size else f_hz[0]):.3g} Hz) 1 + L is "
                       f"{np.degrees(ph[0] - start):+.0f} deg off its asymptote: the integrators do not dominate there")
    end = 2 * np.pi * np.round(ph[-1] / (2 * np.pi))
    bound, f_bound = high_bound(plant, ctrl, f_end_hz)
    g1 = float(abs(loop[-1]))
    if bound >= 1.0 or (g1 >= 1.0 and f_hz[-1] < f_end_hz * (1 - 1e-3)):
        reasons.append(f"|L| is {g1:.3g} at the last measured point ({f_hz[-1]:.4g} Hz) and its bound beyond it "
                       f"reaches {max(bound, g1):.3g} (near {f_bound:.4g} Hz): the loop beyond the measurement is "
                       "unknown (measure higher, or up to the Nyquist frequency)")
    delta = 2.0 * (end - start) - m * np.pi
    z = P - delta / (2 * np.pi)
    count, residue = int(round(z)), float(abs(z - round(z)))
    if residue > MAX_RESIDUE:
        reasons.append(f"the phase of 1 + L over the band gives {z:.2f} closed-loop poles outside, not a whole "
                       "number: the measurement misses part of the loop")
    elif count < 0:
        reasons.append(f"the phase of 1 + L gives {count} closed-loop poles outside, which is impossible: the plant's "
                       "integrators or unstable poles are not what was declared or read (plant.integrators, "
                       "open_loop_unstable), or its sign is inverted")
    verdict = "unknown" if reasons else ("stable" if count == 0 else "unstable")
    if not reasons:
        reasons.append(f"{count} closed-loop pole(s) outside the stability boundary (Nyquist: {P} open-loop "
                       f"unstable pole(s) declared or counted, {m} integrator(s))")
    if near:
        reasons.append(f"{len(near)} controller pole(s) a decade or more below the band (|s| = "
                       + ", ".join(f"{abs(x):.3g}" for x in near[:3]) + " rad/s) counted as integrator(s)")
    return {"method": "nyquist", "verdict": verdict, "closed_loop_unstable": count if verdict != "unknown" else None,
            "residue": residue, "open_loop_unstable": P, "integrators": m,
            "controller_near_integrators": [abs(x) for x in near],
            "band_hz": [float(f_hz[0]), float(f_hz[-1])], "loop_at_band_end": g1, "loop_bound_beyond": bound,
            "completion_error": err, "reason": "; ".join(reasons)}


__all__ = ["LowCompletion", "MAX_RESIDUE", "band_grid", "controller_poles", "controller_roots", "high_bound", "low_completion",
           "nyquist_stability", "plant_grid"]
