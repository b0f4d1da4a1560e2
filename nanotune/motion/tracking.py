"""The tracking error of a move through the sampled loop, and the feedforward from the model.

The move is run there and back (``0 -> D``, dwell, ``D -> 0``, dwell): a periodic setpoint, whose
error is exact in the periodic steady state by the DFT, bin by bin, ``E = (1 - T)(R - P_x U_ff)``:
``1 - T`` the reference's error sensitivity of the loop, ``P_x`` the plant's position per control
value (through the hold) and ``U_ff`` the DFT of the feedforward ``u_ff[k] = sum_m k_m r^(m)(k Ts)``
made of the setpoint's sampled derivatives (as the target computes it). The feedback acts on the
deviation from the feedforward's model response (``r - x_ff``, ``y - y_ff``), so this holds for every
controller; with error feedback it is plain ``u = u_ff + C (r - y)`` and ``E = S (1 - P F) R``, the
feedforward literature's form. When the dwell is long
enough for the loop to settle, the outward half is the error of a single move.

``auto`` gains are the Taylor coefficients at ``s = 0`` of the inverse of the plant's position
response, with the zero-order hold (``sT / (1 - e^{-sT})``) and the input delay (``e^{s tau}``):
``1 / P(s) = c_0 + c_1 s + c_2 s^2 + ...``; ``k_m = c_m`` makes ``P F = 1`` to that order. For a
rigid body ``K / (s (s + d))``: ``c_1 = d / K`` (velocity), ``c_2 = 1 / K`` (acceleration); a mode
of frequency ``w`` adds ``c_4 = 1 / (K w^2)`` (snap: its static compliance).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nanotune.errors import ModelError
from nanotune.motion.profile import MoveProfile, sample_move


def _series_inverse(b: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` coefficients of ``1 / b(s)`` (``b`` ascending, ``b[0] != 0``)."""
    c = np.zeros(n)
    for k in range(n):
        acc = 1.0 if k == 0 else 0.0
        acc -= sum(b[i] * c[k - i] for i in range(1, min(k, b.size - 1) + 1))
        c[k] = acc / b[0]
    return c


def _series_product(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    return np.convolve(a[:n], b[:n])[:n]


def inverse_series(num: np.ndarray, den: np.ndarray, order: int = 4, delay_s: float = 0.0,
                   hold_Ts: float | None = None) -> np.ndarray:
    """Taylor coefficients ``c_0 ... c_order`` of ``1 / P(s)`` at ``s = 0``.

    Parameters
    ----------
    num, den : numpy.ndarray
        ``P(s) = num(s) / den(s)``, coefficients in descending powers (as :func:`scipy.signal.ss2tf`).
    order : int
        The highest power kept.
    delay_s : float
        Input delay ``tau`` of the plant, s (its inverse ``e^{s tau}``).
    hold_Ts : float, optional
        Sample time of the zero-order hold the control value passes, s.

    Returns
    -------
    numpy.ndarray
        ``c_0 ... c_order`` (input unit per position unit per s^k).

    Raises
    ------
    ModelError
        The plant has a zero at ``s = 0`` (its inverse has no series there).

    Examples
    --------
    >>> c = inverse_series(np.array([2.0]), np.array([1.0, 3.0, 0.0]))  # 2 / (s (s + 3))
    >>> [round(float(x), 12) for x in c]
    [0.0, 1.5, 0.5, 0.0, 0.0]
    """
    n = order + 1
    a = np.trim_zeros(np.asarray(den, dtype=float), "f")[::-1]
    b = np.trim_zeros(np.asarray(num, dtype=float), "f")[::-1]
    scale = np.max(np.abs(b)) if b.size else 0.0
    if b.size == 0 or abs(b[0]) <= 1e-12 * scale:
        raise ModelError("the plant has a zero at s = 0: its inverse has no feedforward series (give the gains)")
    c = _series_product(np.r_[a, np.zeros(n)], _series_inverse(np.r_[b, np.zeros(n)], n), n)
    if delay_s:
        c = _series_product(c, np.array([delay_s**k / math.factorial(k) for k in range(n)]), n)
    if hold_Ts:
        zoh = np.array([(-hold_Ts) ** k / math.factorial(k + 1) for k in range(n)])  # (1 - e^{-sT}) / (sT)
        c = _series_product(c, _series_inverse(zoh, n), n)
    return c


@dataclass(frozen=True)
class MoveRun:
    """A move there and back, sampled, with its feedforward.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times of the whole period, s.
    r : numpy.ndarray
        The setpoint, position unit.
    derivatives : numpy.ndarray
        ``(n + 1, len(t))``: the setpoint, its velocity, acceleration, ...
    u_ff : numpy.ndarray
        The feedforward per sample, input unit.
    half : int
        Samples of the outward half (move and dwell).
    profile : MoveProfile
        The move.
    """

    t: np.ndarray
    r: np.ndarray
    derivatives: np.ndarray
    u_ff: np.ndarray
    half: int
    profile: MoveProfile

    def windows(self) -> dict:
        """Masks of the outward half: the move ``[0, T_move]`` and its constant velocity (``None``: none)."""
        t = self.t[:self.half]
        cv = self.profile.constant_velocity_s()
        return {"move": t <= self.profile.duration_s,
                "constant_velocity": (t >= cv[0]) & (t <= cv[1]) if cv else None}


def move_run(profile: MoveProfile, Ts: float, dwell_s: float, gains: dict[int, float]) -> MoveRun:
    """The move there and back at ``Ts`` with the feedforward ``sum_m gains[m] r^(m)``.

    Parameters
    ----------
    profile : MoveProfile
        The move.
    Ts : float
        Sample time, s.
    dwell_s : float
        Rest after each way, s.
    gains : dict
        Derivative order (0 position, 1 velocity ... 4 snap) -> gain (input unit per position unit per s^m).

    Returns
    -------
    MoveRun
        The sampled period.
    """
    t1, x = sample_move(profile, Ts, dwell_s)
    n = x.shape[0] - 1
    for m in gains:
        if m > n and gains[m]:
            raise ModelError("a snap feedforward needs a snap-limited move (s_max): a jerk-limited one has no snap")
    D = profile.limits.distance_m
    r = np.r_[x[0], D - x[0]]
    der = np.vstack([r, np.hstack([x[1:], -x[1:]])])  # the setpoint, then its derivatives
    u = np.zeros(r.size)
    for m, g in gains.items():
        if g and m <= n:
            u += g * der[m]
    return MoveRun(np.arange(r.size) * Ts, r, der, u, t1.size, profile)


def periodic_error(run: MoveRun, paths: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                   u_ff: np.ndarray | None = None) -> np.ndarray:
    """The position error ``r - x`` of the periodic move, at the samples (DFT, see the module).

    Parameters
    ----------
    run : MoveRun
        The sampled move.
    paths : callable
        ``paths(f_hz) -> (1 - T, P_x)`` of the loop at those frequencies.
    u_ff : numpy.ndarray, optional
        Another feedforward sequence than the run's (per sample, input unit).

    Returns
    -------
    numpy.ndarray
        The error per sample over the whole period, position unit.
    """
    N = run.r.size
    Ts = run.t[1] - run.t[0]
    f = np.fft.rfftfreq(N, Ts)
    f_eval = f.copy()
    f_eval[0] = f[1] * 1e-6  # the DC limit (an integrating loop is singular at 0)
    one_minus_T, gx = paths(f_eval)
    E = one_minus_T * (np.fft.rfft(run.r) - gx * np.fft.rfft(run.u_ff if u_ff is None else u_ff))
    return np.fft.irfft(E, N)


def error_figures(run: MoveRun, e: np.ndarray) -> dict:
    """Peak and rms of the error over the move and over its constant velocity (outward half).

    Parameters
    ----------
    run : MoveRun
        The move.
    e : numpy.ndarray
        Error per sample of the period (or at least of the outward half), position unit.

    Returns
    -------
    dict
        ``{peak_m, rms_m, constant_velocity: {peak_m, rms_m} or None, move_time_s}``.
    """
    w = run.windows()

    def stats(mask):
        x = e[:run.half][mask]
        return {"peak_m": float(np.max(np.abs(x))), "rms_m": float(np.sqrt(np.mean(x**2)))} if x.size else None

    cv = stats(w["constant_velocity"]) if w["constant_velocity"] is not None else None
    return {**stats(w["move"]), "constant_velocity": cv, "move_time_s": run.profile.duration_s}


def error_spectrum(run: MoveRun, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The move's error as a cumulative mean square against frequency.

    The periodogram of the outward half's move window, scaled so that its integral is the mean
    square over the move: the tracking error's "cumulative PSD" beside the noise's.

    Returns
    -------
    f_hz, cumulative : numpy.ndarray
        Frequencies (Hz) and the cumulative mean square up to each (position unit^2).
    """
    x = e[:run.half][run.windows()["move"]]
    Ts = run.t[1] - run.t[0]
    X = np.fft.rfft(x)
    p = np.abs(X) ** 2 / x.size**2
    p[1:] *= 2.0
    if x.size % 2 == 0:
        p[-1] /= 2.0
    return np.fft.rfftfreq(x.size, Ts), np.cumsum(p)


def least_squares_gains(run: MoveRun, paths, vary: dict[int, tuple[float, float]], fixed: dict[int, float]
                        ) -> dict[int, float]:
    """The feedforward gains that minimise the rms error over the move (the error is linear in them).

    Parameters
    ----------
    run : MoveRun
        The move (its feedforward is ignored).
    paths : callable
        As :func:`periodic_error`.
    vary : dict
        Order -> ``(min, max)`` of each varied gain.
    fixed : dict
        Order -> value of the others.

    Returns
    -------
    dict
        Order -> gain, the varied ones at the bounded least-squares optimum.
    """
    import scipy.optimize

    n = run.derivatives.shape[0]
    mask = run.windows()["move"]

    def err(u):
        return periodic_error(run, paths, u)[:run.half][mask]

    base = sum((g * run.derivatives[m] for m, g in fixed.items() if g and m < n), np.zeros(run.r.size))
    e0 = err(base)
    orders = sorted(vary)
    # the error is e0 + sum_m g_m c_m, c_m the error a unit gain on derivative m adds
    cols = np.column_stack([err(base + run.derivatives[m]) - e0 for m in orders])
    scale = np.maximum(np.linalg.norm(cols, axis=0), 1e-300)
    lb = np.array([vary[m][0] for m in orders]) * scale
    ub = np.array([vary[m][1] for m in orders]) * scale
    sol = scipy.optimize.lsq_linear(cols / scale, -e0, bounds=(lb, ub))
    return {**fixed, **{m: float(g / s) for m, g, s in zip(orders, sol.x, scale, strict=True)}}


__all__ = ["MoveRun", "error_figures", "error_spectrum", "inverse_series", "least_squares_gains", "move_run",
           "periodic_error"]
