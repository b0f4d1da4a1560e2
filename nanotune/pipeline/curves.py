"""The loop beyond the analysis grid: probes below and above it where figures look for crossings and peaks.

And the closed loop at arbitrary frequencies (refinements): :func:`point_fn`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from nanotune.analysis.loop import ClosedLoop, close_loop
from nanotune.analysis.measured import resonance_peaks
from nanotune.analysis.nyquist import controller_poles
from nanotune.design.controller import DiscreteController


def point_fn(system, ctrl: DiscreteController):
    """Closed loop at arbitrary frequencies (for refinements)."""
    def at(f_hz: np.ndarray) -> ClosedLoop:
        f_hz = np.atleast_1d(np.asarray(f_hz, dtype=float))
        G_uy, G_ur = ctrl.freqresp(f_hz)
        return close_loop(system.sampled.response(f_hz), G_uy, G_ur)
    return at


#: decades below the grid's first frequency where the loop is probed for crossings, and points per decade
LOW_DECADES, PROBES_PER_DECADE = 6, 8
#: decades above the grid's last frequency probed in the continuous domain (sampled domains: up to Nyquist)
HIGH_DECADES = 3


@dataclass(frozen=True)
class FigureCurves:
    """``T``, ``S`` and the loop gain on the figures' frequencies: the grid and the probes beyond it.

    Margins, bandwidths and peaks are found wherever they are: the loop is evaluated below the
    grid (:data:`LOW_DECADES` decades, :data:`PROBES_PER_DECADE` points each) and above it up to the
    Nyquist frequency (a sampled loop's responses repeat beyond it) or :data:`HIGH_DECADES` decades
    (continuous domain), and every crossing and peak there is bracketed and refined like one on the
    grid. The budget integrates on the grid alone.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies in Hz (the probes below, the grid, the probes above).
    T, S, loop : numpy.ndarray
        Closed-loop responses there (1).
    grid : slice
        Where the grid lies in the arrays.
    extrapolated_below_hz : float
        Below this the curves are the integrating loop's asymptotic expansion (0: exact throughout).
    """

    f_hz: np.ndarray
    T: np.ndarray
    S: np.ndarray
    loop: np.ndarray
    grid: slice
    extrapolated_below_hz: float = 0.0


def probe_frequencies(system) -> tuple[np.ndarray, np.ndarray]:
    """The frequencies (Hz) below and above the grid where the figures look for crossings and peaks.

    Below: :data:`LOW_DECADES` decades at :data:`PROBES_PER_DECADE` points each. Above: up to the
    Nyquist frequency in a sampled domain (the responses repeat beyond it), :data:`HIGH_DECADES`
    decades in the continuous one; none when the grid reaches that far.

    Parameters
    ----------
    system : System
        The system (its grid and domain).

    Returns
    -------
    low, high : numpy.ndarray
        Ascending frequencies in Hz.
    """
    f = system.f_hz
    lo = np.logspace(np.log10(f[0]) - LOW_DECADES, np.log10(f[0]), LOW_DECADES * PROBES_PER_DECADE + 1)[:-1]
    top = f[-1] * 10.0 ** HIGH_DECADES if system.sampled.continuous else system.config.f_nyquist_hz * (1 - 1e-6)
    n_hi = int(np.ceil(np.log10(top / f[-1]) * PROBES_PER_DECADE)) if top > f[-1] * (1 + 1e-9) else 0
    hi = np.logspace(np.log10(f[-1]), np.log10(top), n_hi + 1)[1:] if n_hi else np.zeros(0)
    return lo, hi


def figure_curves(system, ctrl: DiscreteController, cl: ClosedLoop) -> FigureCurves:
    """The closed loop on the grid extended by probes below and above it (see :class:`FigureCurves`).

    Parameters
    ----------
    system : System
        Controller-independent part.
    ctrl : DiscreteController
        The controller.
    cl : ClosedLoop
        The closed loop on the grid.

    Returns
    -------
    FigureCurves
        The curves.
    """
    f = system.f_hz
    lo, hi = probe_frequencies(system)
    at = point_fn(system, ctrl)
    ext = at(np.concatenate([lo, hi]))
    k = lo.size
    deep = _deep_probes(system, ctrl, at, lo, ext.loop[:k]) if lo.size else None
    exact_from = 0.0
    if deep is not None:  # an integrating loop still below 0 dB at the lowest probe: further down
        f_deep, d, exact_from = deep
        lo = np.concatenate([f_deep, lo])
        ext = _Curves(*(np.concatenate([getattr(d, x), getattr(ext, x)]) for x in ("T", "S", "loop")))
        k = lo.size

    def cat(a, b):
        return np.concatenate([b[:k], a, b[k:]])

    return FigureCurves(np.concatenate([lo, f, hi]), cat(cl.T, ext.T), cat(cl.S, ext.S), cat(cl.loop, ext.loop),
                        slice(k, k + f.size), exact_from)


#: an integrating loop is probed further down, by decades, until |L| reaches this (its crossover and f3dB found)
DEEP_LOOP_GAIN = 10.0
#: ... but not below w Ts = this (a sampled controller's z = e^{jwTs} is then 1 to rounding), nor 30 decades
DEEP_MIN_WT = 1e-9


def loop_integrators(system, ctrl: DiscreteController) -> int:
    """Poles at ``s = 0`` (``z = 1``) of the plant and the controller together: where ``|L|`` grows without bound."""
    P = system.plant
    m = 0
    if P.n:
        lam = np.linalg.eigvals(P.A)
        m += int(np.sum(np.abs(lam - 1.0) < 1e-9)) if P.Ts is not None else int(np.sum(np.abs(lam) < 1e-9))
    return m + controller_poles(ctrl.A, ctrl.Ts)[1]


def _deep_probes(system, ctrl, at, lo: np.ndarray, L_lo: np.ndarray):
    """Probes below the low probes for an integrating loop whose ``|L|`` is still below :data:`DEEP_LOOP_GAIN`.

    Evaluated exactly down to ``w Ts = DEEP_MIN_WT``; below that the loop's Laurent expansion
    ``L = sum_k a_k (j w)^(k - m)`` (``m`` integrators), fitted to the lowest exact points, carries it on
    until ``|L|`` reaches :data:`DEEP_LOOP_GAIN`, with ``S = 1/(1 + L)`` and ``T = L/(1 + L)`` (the
    integrators set both there). ``None`` for a loop without integrators, or one already above it.

    Returns
    -------
    tuple or None
        ``(f, curves, f_exact)``: the frequencies, the curves, and the lowest exactly evaluated one (Hz).
    """
    m = loop_integrators(system, ctrl)
    if abs(L_lo[0]) >= DEEP_LOOP_GAIN or m == 0:
        return None
    f_min = lo[0] * 1e-30 if system.sampled.continuous else max(lo[0] * 1e-30, DEEP_MIN_WT / (2 * np.pi * system.Ts))
    out_f, out = [], []
    top = lo[0]
    while top > f_min * (1 + 1e-9) and (not out or abs(out[0].loop[0]) < DEEP_LOOP_GAIN):
        f = np.logspace(np.log10(max(top / 10.0, f_min)), np.log10(top), PROBES_PER_DECADE + 1)[:-1]
        c = at(f)
        out_f.insert(0, f)
        out.insert(0, _Curves(c.T, c.S, c.loop))
        top = f[0]
    f_exact = top
    if not out or abs(out[0].loop[0]) < DEEP_LOOP_GAIN:  # beyond floating point's reach: the expansion
        f0 = out_f[0] if out_f else lo
        L0 = out[0].loop if out else L_lo
        pts = np.unique(np.concatenate([f0[:1], f0[np.searchsorted(f0, f0[0] * 4.0):][:1],
                                        f0[np.searchsorted(f0, f0[0] * 16.0):][:1]]))[: m + 1]
        if pts.size == m + 1:
            jw = 2j * np.pi * pts
            Lp = L0[np.searchsorted(f0, pts)]
            a = np.linalg.solve(np.vander(jw, m + 1, increasing=True), Lp * jw ** m)
            f = np.logspace(np.log10(f0[0]) - 60, np.log10(f0[0]), 60 * PROBES_PER_DECADE + 1)[:-1]
            jwf = 2j * np.pi * f
            L = np.polyval(a[::-1], jwf) / jwf ** m
            keep = np.abs(L) <= DEEP_LOOP_GAIN * 10
            keep[np.argmax(keep):] = True  # from the first within reach upwards
            f, L = f[keep], L[keep]
            out_f.insert(0, f)
            out.insert(0, _Curves(L / (1 + L), 1 / (1 + L), L))
    if not out_f:
        return None
    return (np.concatenate(out_f), _Curves(*(np.concatenate([getattr(c, x) for c in out]) for x in ("T", "S", "loop"))),
            f_exact)


class _Curves(NamedTuple):
    """``T``, ``S`` and the loop at some frequencies."""

    T: np.ndarray
    S: np.ndarray
    loop: np.ndarray


#: a plant pole pair below this damping is a resonance (its window: f_n (1 +- max(6 zeta, 1 %)))
RESONANCE_ZETA = 0.05


def resonance_windows(system, above_hz: float) -> list[tuple[float, float]]:
    """The frequency windows of the plant's resonances above ``above_hz``, Hz.

    A model's lightly damped pole pairs (``zeta <`` :data:`RESONANCE_ZETA`), each over
    ``f_n (1 +- max(6 zeta, 0.01))``; a measured plant's peaks
    (:func:`~nanotune.analysis.measured.resonance_peaks`), each over its half-power lines and two more
    each side.

    Parameters
    ----------
    system : System
        The system (a model's, or one measured file's).
    above_hz : float
        Only resonances above this frequency, Hz (the crossover: a notch below it is no target).

    Returns
    -------
    list of (float, float)
        ``(f_lo, f_hi)`` per resonance, Hz.
    """
    if system.measured:
        mp = system.sampled
        return [(p["f_lo"], p["f_hi"]) for p in resonance_peaks(mp.f_hz, mp.H, mp.std) if p["frequency_hz"] > above_hz]
    plant = system.plant
    out = []
    for r in (np.linalg.eigvals(plant.A) if plant.n else ()):
        if plant.Ts is not None:
            if r == 0:
                continue
            r = np.log(complex(r)) / plant.Ts
        wn = abs(r)
        if wn == 0 or r.imag <= 0:
            continue
        zeta, fn = -r.real / wn, wn / (2 * np.pi)
        if abs(zeta) < RESONANCE_ZETA and fn > above_hz:
            h = max(6 * abs(zeta), 0.01)
            out.append((fn * (1 - h), fn * (1 + h)))
    return out
