"""Time-optimal rest-to-rest setpoints: jerk-limited (third order) and snap-limited (fourth order).

A rest-to-rest move of distance ``D`` is the step ``D H(t)`` filtered by a chain of moving averages
of lengths ``T_1 >= T_2 >= ... >= T_n`` (Biagiotti & Melchiorri's FIR construction):
``x(t) = D (H * b_1 * ... * b_n)(t)``, ``b_T = (H(t) - H(t - T)) / T``. Its ``m``-th derivative is
``D / (T_1 ... T_{m-1})`` times the ``m - 1`` differences ``g(t) - g(t - T_k)`` of the chain's rest, so
when every box is at least as long as the sum of the shorter ones (``T_k >= T_{k+1} + ... + T_n``:
the positive and negative lobes of each derivative never overlap) the peak of the ``m``-th derivative
is exactly ``D / (T_1 ... T_m)``. The move lasts ``T_1 + ... + T_n``; the highest derivative (jerk,
or snap) is piecewise constant at ``0`` or ``+-D / (T_1 ... T_n)`` and the profile is a closed form
(:func:`evaluate`): a sum of ``2^n`` shifted powers of ``t``.

The box lengths minimise ``T_1 + ... + T_n`` subject to ``D / (T_1 ... T_m) <= L_m`` (``L`` = v, a,
j, s) and the separation above:

- third order, closed form: ``T = (D/v, v/a, a/j)`` where every limit is reached; ``a`` not reached
  (``a^2 > v j``): ``T_2 = T_3 = sqrt(v / j)``; ``v`` not reached: the peak velocity ``v'`` solves
  ``D / v' = T_2(v') + T_3`` (``v'^2 / a + v' a / j = D``, or ``v' = (D^2 j / 4)^(1/3)`` with ``a``
  not reached either). These are the classical seven-segment time-optimal profiles; ruckig (MIT),
  which plans third-order profiles from any state, gives the same move times (a test compares them).
  It is not a dependency: it refuses snap limits, and the rest-to-rest case is a closed form.
- fourth order: the same problem with four boxes, a geometric programme (convex in ``log T``) solved
  to 1e-12 from the all-limits start ``(D/v, v/a, a/j, j/s)``, which is the optimum whenever the
  separations hold there.

Limits are never exceeded: the peaks are those products (up to rounding), and the position after
the move is ``D`` exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np
import scipy.optimize

from nanotune.errors import ModelError

#: names of the derivatives, position first (the columns of trajectory.csv)
DERIVATIVES = ("position_m", "velocity_m_s", "acceleration_m_s2", "jerk_m_s3", "snap_m_s4")


@dataclass(frozen=True)
class MoveLimits:
    """A rest-to-rest move and its limits.

    Attributes
    ----------
    distance_m : float
        Signed distance, m (the units of the plant's position).
    v_max, a_max, j_max : float
        Velocity (m/s), acceleration (m/s^2) and jerk (m/s^3) limits, positive.
    s_max : float or None
        Snap limit, m/s^4: a fourth-order profile; ``None``: third order.
    """

    distance_m: float
    v_max: float
    a_max: float
    j_max: float
    s_max: float | None = None

    def __post_init__(self) -> None:
        lims = [self.v_max, self.a_max, self.j_max] + ([self.s_max] if self.s_max is not None else [])
        if not all(math.isfinite(x) and x > 0 for x in lims) or not math.isfinite(self.distance_m):
            raise ModelError("a move needs a finite distance and positive, finite limits")

    @property
    def limits(self) -> tuple[float, ...]:
        """``(v, a, j[, s])``."""
        return (self.v_max, self.a_max, self.j_max) + ((self.s_max,) if self.s_max is not None else ())

    @property
    def order(self) -> int:
        """3 (jerk-limited) or 4 (snap-limited)."""
        return len(self.limits)


@dataclass(frozen=True)
class MoveProfile:
    """A time-optimal rest-to-rest profile as a chain of moving averages.

    Attributes
    ----------
    limits : MoveLimits
        The move.
    boxes_s : tuple of float
        ``T_1 >= ... >= T_n``, s.
    """

    limits: MoveLimits
    boxes_s: tuple

    @property
    def duration_s(self) -> float:
        """The move time ``T_1 + ... + T_n``, s."""
        return float(sum(self.boxes_s))

    @property
    def peaks(self) -> tuple[float, ...]:
        """The peak magnitude of each derivative, velocity first: ``|D| / (T_1 ... T_m)``."""
        out, p = [], abs(self.limits.distance_m)
        for T in self.boxes_s:
            p /= T
            out.append(p)
        return tuple(out)

    @property
    def switch_times_s(self) -> tuple[float, ...]:
        """Where the highest derivative changes: every sum of a subset of the boxes, sorted, s."""
        return tuple(float(x) for x in _switch_times(self.boxes_s))

    @property
    def phases_s(self) -> tuple[float, ...]:
        """The durations between switch times (the profile's segments, zero-length ones dropped), s."""
        t = self.switch_times_s
        return tuple(b - a for a, b in zip(t, t[1:], strict=False) if b - a > 1e-15 * self.duration_s)

    def constant_velocity_s(self) -> tuple[float, float] | None:
        """The interval of constant (peak) velocity ``[T_2 + ... + T_n, T_1]``, s, or ``None`` without one."""
        rest = sum(self.boxes_s[1:])
        T1 = self.boxes_s[0]
        return (float(rest), float(T1)) if T1 - rest > 1e-12 * self.duration_s else None

    def evaluate(self, t_s: np.ndarray) -> np.ndarray:
        """Position and its derivatives at the times ``t_s``.

        Parameters
        ----------
        t_s : numpy.ndarray
            Times, s (before 0: at rest at 0; after the move: at rest at the distance).

        Returns
        -------
        numpy.ndarray
            Shape ``(n + 1, len(t_s))``: position (m), velocity (m/s), acceleration, jerk (and snap for
            a fourth-order profile) in m/s^k.
        """
        return evaluate(self.boxes_s, self.limits.distance_m, t_s)


def evaluate(boxes_s: tuple, distance_m: float, t_s: np.ndarray) -> np.ndarray:
    """``D (H * b_1 * ... * b_n)`` and its ``n`` derivatives at ``t_s`` (closed form, see the module).

    Parameters
    ----------
    boxes_s : tuple of float
        Box lengths, s.
    distance_m : float
        Signed distance, m.
    t_s : numpy.ndarray
        Times, s.

    Returns
    -------
    numpy.ndarray
        ``(n + 1, len(t_s))``, position first (m, m/s, m/s^2, ...).

    Examples
    --------
    >>> x = evaluate((2.0, 1.0), 1.0, np.array([0.0, 1.5, 3.0]))  # a trapezoidal velocity, 1 m in 3 s
    >>> [round(float(v), 12) for v in x[0]], float(x[1, 1])
    ([0.0, 0.5, 1.0], 0.5)
    """
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    n = len(boxes_s)
    total = float(sum(boxes_s))
    out = np.zeros((n + 1, t.size))
    if total <= 0.0:
        out[0] = distance_m
        return out
    switches, states, levels = _segments(boxes_s, distance_m)
    # the profile is antisymmetric about its middle, x(t) = D - x(T - t): the second half is the mirror of
    # the first, so that the Taylor steps never run longer than half the move and the end is exact
    mirror = t > total / 2
    tm = np.where(mirror, total - t, t)
    seg = np.clip(np.searchsorted(switches, tm, side="right") - 1, 0, switches.size - 1)
    tau = tm - switches[seg]
    for m in range(n + 1):  # Taylor from the segment's start: stable, no cancellation of large powers
        acc = levels[seg] * tau ** (n - m) / math.factorial(n - m)
        for q in range(m, n):
            acc = acc + states[seg, q] * tau ** (q - m) / math.factorial(q - m)
        out[m] = np.where(mirror, (distance_m - acc) if m == 0 else acc * (-1.0) ** (m + 1), acc)
    done = t >= total
    out[0, done] = distance_m
    out[1:, done] = 0.0
    out[:, t <= 0] = 0.0
    return out


def _switch_times(boxes_s: tuple) -> np.ndarray:
    """Every sum of a subset of the boxes, sorted, those within 1e-12 of the move time of each other merged."""
    n = len(boxes_s)
    sums = np.sort([sum(c) for k in range(n + 1) for c in combinations(boxes_s, k)])
    tol = 1e-12 * max(float(sum(boxes_s)), 1e-300)
    keep = np.r_[True, np.diff(sums) > tol]
    return sums[keep]


def _segments(boxes_s: tuple, distance_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The switch times, the state ``(x, x', ..., x^(n-1))`` at each and the highest derivative after it."""
    n = len(boxes_s)
    shifts = [(-1.0 if k % 2 else 1.0, sum(boxes_s[i] for i in sub))
              for k in range(n + 1) for sub in combinations(range(n), k)]
    switches = _switch_times(boxes_s)
    # the highest derivative is piecewise constant: its level per segment, taken at the segment's middle so
    # that rounding of the switch times never half-switches a sample on a switch
    mids = np.r_[(switches[:-1] + switches[1:]) / 2, switches[-1] + 1.0]
    scale = distance_m / math.prod(boxes_s)
    levels = scale * np.array([sum(sg for sg, sh in shifts if sh <= m_) for m_ in mids])
    states = np.zeros((switches.size, n))
    for i in range(switches.size - 1):
        d = switches[i + 1] - switches[i]
        full = np.r_[states[i], levels[i]]
        states[i + 1] = [sum(full[q] * d ** (q - m) / math.factorial(q - m) for q in range(m, n + 1)) for m in range(n)]
    return switches, states, levels


def _third_order(D: float, v: float, a: float, j: float) -> tuple[float, float, float]:
    """The classical time-optimal jerk-limited boxes (see the module)."""
    def inner(vp: float) -> tuple[float, float]:
        if a * a > vp * j:  # a is not reached at this peak velocity
            T = math.sqrt(vp / j)
            return T, T
        return vp / a, a / j

    T2, T3 = inner(v)
    if D / v >= T2 + T3:
        return D / v, T2, T3
    vp = (-(a * a / j) + math.sqrt((a * a / j) ** 2 + 4.0 * D * a)) / 2.0  # a reached: v'^2 / a + v' a / j = D
    if a * a > vp * j:  # a is not reached either: D / v' = 2 sqrt(v' / j)
        vp = (D * D * j / 4.0) ** (1.0 / 3.0)
    T2, T3 = inner(vp)
    return D / vp, T2, T3


def _separations_hold(T: np.ndarray, rtol: float = 1e-12) -> bool:
    return all(T[k] >= T[k + 1:].sum() * (1 - rtol) for k in range(T.size - 1))


def _fourth_order(D: float, lims: tuple) -> tuple:
    """The four boxes: the all-limits start if its separations hold, else the geometric programme's optimum."""
    ratios = [D, *lims]
    start = np.array([ratios[k] / ratios[k + 1] for k in range(4)])
    if _separations_hold(start):
        return tuple(float(x) for x in start)
    logc = np.log([D / L for L in lims])  # sum_{i<=m} y_i >= log(D / L_m)

    cons = [{"type": "ineq", "fun": (lambda y, m=m: np.sum(y[:m + 1]) - logc[m]),
             "jac": (lambda y, m=m: np.r_[np.ones(m + 1), np.zeros(3 - m)])} for m in range(4)]
    cons += [{"type": "ineq", "fun": (lambda y, k=k: y[k] - np.log(np.sum(np.exp(y[k + 1:])))),
              "jac": (lambda y, k=k: _sep_jac(y, k))} for k in range(3)]
    T0 = start.copy()  # a feasible start: each box at least its all-limits length and the sum of the shorter ones
    for k in range(2, -1, -1):
        T0[k] = max(T0[k], T0[k + 1:].sum())
    r = scipy.optimize.minimize(lambda y: np.sum(np.exp(y)), np.log(T0), jac=lambda y: np.exp(y), method="SLSQP",
                                constraints=cons, options={"ftol": 1e-16, "maxiter": 1000})
    T = np.exp(r.x) if _feasible(r.x, logc) and np.sum(np.exp(r.x)) <= T0.sum() else T0
    # polish onto the active constraints: scale so that the binding product limits hold exactly
    for m in range(4):
        need = math.exp(logc[m]) / math.prod(T[:m + 1])
        if need > 1.0:
            T[m] *= need
    return tuple(float(x) for x in T)


def _sep_jac(y: np.ndarray, k: int) -> np.ndarray:
    e = np.exp(y[k + 1:])
    g = np.zeros(y.size)
    g[k] = 1.0
    g[k + 1:] = -e / e.sum()
    return g


def _feasible(y: np.ndarray, logc: np.ndarray) -> bool:
    return bool(np.all(np.cumsum(y) >= logc - 1e-9) and _separations_hold(np.exp(y), 1e-9))


def plan_move(limits: MoveLimits) -> MoveProfile:
    """The time-optimal rest-to-rest profile of a move.

    Parameters
    ----------
    limits : MoveLimits
        Distance and limits (``s_max`` set: fourth order).

    Returns
    -------
    MoveProfile
        The boxes ``T_1 >= ... >= T_n``; a zero distance gives a zero-length move.

    Examples
    --------
    >>> p = plan_move(MoveLimits(1.0, v_max=0.5, a_max=1.0, j_max=4.0))  # every limit reached
    >>> [round(T, 12) for T in p.boxes_s], round(p.duration_s, 12)
    ([2.0, 0.5, 0.25], 2.75)
    """
    D = abs(limits.distance_m)
    if D == 0.0:
        return MoveProfile(limits, (0.0,) * limits.order)
    if limits.order == 3:
        return MoveProfile(limits, _third_order(D, *limits.limits))
    return MoveProfile(limits, _fourth_order(D, limits.limits))


def sample_move(profile: MoveProfile, Ts: float, dwell_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The profile at the sample instants ``k Ts`` from 0 to the end of the move plus ``dwell_s``.

    Parameters
    ----------
    profile : MoveProfile
        The move.
    Ts : float
        Sample time, s.
    dwell_s : float
        Time at rest after the move, s.

    Returns
    -------
    t, x : numpy.ndarray
        Times (s) and :meth:`MoveProfile.evaluate` at them.
    """
    if not (math.isfinite(Ts) and Ts > 0):
        raise ModelError("the sample time of a move must be positive")
    steps = int(math.ceil((profile.duration_s + max(dwell_s, 0.0)) / Ts - 1e-9)) + 1
    t = np.arange(steps) * Ts
    return t, profile.evaluate(t)


__all__ = ["DERIVATIVES", "MoveLimits", "MoveProfile", "evaluate", "plan_move", "sample_move"]
