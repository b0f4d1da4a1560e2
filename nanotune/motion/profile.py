"""Time-optimal rest-to-rest setpoints: jerk-limited (third order) and snap-limited (fourth order).

A profile is its highest derivative (jerk, or snap), piecewise constant between switch times
(:class:`MoveProfile`); position and the lower derivatives follow by exact Taylor steps, the second
half as the mirror of the first (the profiles are antisymmetric about their middle).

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
  separations hold there. With a cruise the acceleration phase is a third-order rest-to-rest move
  of the velocity (limits ``a, j, s``), where the boxes are the optimum as above. Where the snap
  limit alone binds, the optimum is bang-bang, snap ``+s, -s, +s, -s`` with switches at
  ``T (1/2 -+ sqrt(2)/4)`` and ``T/2``, ``T = (384 D / s)^(1/4)`` (:func:`bang_bang_snap`), no chain
  of boxes; where snap and jerk bind, snap bang-bang with jerk plateaus at ``+-j``
  (:func:`jerk_plateau_snap`). The planner takes the shortest of the three that keeps every limit.
  Against a time-discretised linear programme (300 steps, bisection on the time) on random limit
  sets every profile came out within the programme's resolution (-0.7 to +0.03 %); other mixed
  regimes without a cruise are not proven optimal.

Limits are never exceeded (the peaks, exact from the segments, are at most the limits up to
rounding), and the position after the move is ``D`` exactly.
"""

from __future__ import annotations

import functools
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
    """A rest-to-rest profile: its highest derivative, piecewise constant between switch times.

    Attributes
    ----------
    limits : MoveLimits
        The move.
    switches_s : tuple of float
        ``0 ... T``: where the highest derivative (jerk, or snap) changes, s.
    levels : tuple of float
        Its value from each switch to the next (the last, after ``T``: 0), position unit per s^n.
    boxes_s : tuple of float or None
        ``T_1 >= ... >= T_n`` of the chain of moving averages the profile is (``None``: a bang-bang snap
        profile, which is none).
    shape : str
        ``boxes`` or ``bang-bang``.
    """

    limits: MoveLimits
    switches_s: tuple
    levels: tuple
    boxes_s: tuple | None = None
    shape: str = "boxes"

    @classmethod
    def from_boxes(cls, limits: MoveLimits, boxes_s: tuple) -> MoveProfile:
        """The chain of moving averages ``D (H * b_1 * ... * b_n)`` (see the module)."""
        switches, levels = _box_segments(tuple(float(x) for x in boxes_s), limits.distance_m)
        return cls(limits, tuple(float(x) for x in switches), tuple(float(x) for x in levels),
                   tuple(float(x) for x in boxes_s), "boxes")

    @property
    def order(self) -> int:
        """The highest derivative's order (3: jerk, 4: snap)."""
        return self.limits.order

    @property
    def duration_s(self) -> float:
        """The move time ``T``, s."""
        return float(self.switches_s[-1])

    @functools.cached_property
    def _states(self) -> np.ndarray:
        """``(x, x', ..., x^(n-1))`` at each switch, by exact Taylor steps (the first half is what is used)."""
        return _propagate(np.asarray(self.switches_s), np.asarray(self.levels), self.order)

    @functools.cached_property
    def peaks(self) -> tuple[float, ...]:
        """The peak magnitude of each derivative, velocity first (exact: at the switches and the next one's zeros)."""
        sw, lv, st, n = np.asarray(self.switches_s), np.asarray(self.levels), self._states, self.order
        half = self.duration_s / 2
        out = []
        for m in range(1, n):
            best = 0.0
            for i in range(sw.size - 1):
                if sw[i] >= half * (1 + 1e-12):
                    break  # the profile is antisymmetric: the first half holds every magnitude
                d = min(sw[i + 1], half) - sw[i]
                coef = _poly(st[i], lv[i], n, m)  # x^(m)(tau), ascending powers of tau
                taus = [0.0, d] + [float(r.real) for r in np.roots(np.polyder(coef[::-1]))
                                   if abs(r.imag) <= 1e-12 * max(d, 1e-300) and 0.0 < r.real < d]
                best = max(best, max(abs(np.polyval(coef[::-1], tau)) for tau in taus))
            out.append(float(best))
        out.append(float(np.max(np.abs(lv))))
        return tuple(out)

    @property
    def switch_times_s(self) -> tuple[float, ...]:
        """Where the highest derivative changes, s."""
        return tuple(float(x) for x in self.switches_s)

    @property
    def phases_s(self) -> tuple[float, ...]:
        """The durations between switch times (the profile's segments), s."""
        t = self.switch_times_s
        return tuple(b - a for a, b in zip(t, t[1:], strict=False) if b - a > 1e-15 * self.duration_s)

    def constant_velocity_s(self) -> tuple[float, float] | None:
        """The interval of constant (peak) velocity around the middle, s, or ``None`` without one."""
        sw = np.asarray(self.switches_s)
        i = int(np.searchsorted(sw, self.duration_s / 2, side="right") - 1)
        if i + 1 >= sw.size or self.levels[i] != 0.0 or sw[i + 1] - sw[i] <= 1e-12 * self.duration_s:
            return None
        accel = self._states[i][2:]  # acceleration and jerk (and snap's level 0) at the segment's start
        if np.any(np.abs(accel) > 1e-9 * np.asarray(self.peaks[1:len(accel) + 1])):
            return None
        return float(sw[i]), float(sw[i + 1])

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
        return _evaluate(np.asarray(self.switches_s), np.asarray(self.levels), self._states, self.order,
                         self.limits.distance_m, t_s)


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
    n = len(boxes_s)
    if float(sum(boxes_s)) <= 0.0:
        out = np.zeros((n + 1, np.atleast_1d(t_s).size))
        out[0] = distance_m
        return out
    sw, lv = _box_segments(tuple(boxes_s), distance_m)
    return _evaluate(sw, lv, _propagate(sw, lv, n), n, distance_m, t_s)


def _poly(state: np.ndarray, level: float, n: int, m: int) -> np.ndarray:
    """Ascending coefficients in ``tau`` of ``x^(m)`` on a segment from its start state and level."""
    c = np.zeros(n - m + 1)
    for q in range(m, n):
        c[q - m] = state[q] / math.factorial(q - m)
    c[n - m] = level / math.factorial(n - m)
    return c


def _propagate(switches: np.ndarray, levels: np.ndarray, n: int) -> np.ndarray:
    """The state ``(x, x', ..., x^(n-1))`` at each switch, from rest at 0."""
    states = np.zeros((switches.size, n))
    for i in range(switches.size - 1):
        d = switches[i + 1] - switches[i]
        full = np.r_[states[i], levels[i]]
        states[i + 1] = [sum(full[q] * d ** (q - m) / math.factorial(q - m) for q in range(m, n + 1)) for m in range(n)]
    return states


def _evaluate(switches: np.ndarray, levels: np.ndarray, states: np.ndarray, n: int, distance_m: float,
              t_s: np.ndarray) -> np.ndarray:
    """Position and derivatives at ``t_s`` from the segments (Taylor steps from each segment's start)."""
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    total = float(switches[-1])
    out = np.zeros((n + 1, t.size))
    if total <= 0.0:
        out[0] = distance_m
        return out
    # the profile is antisymmetric about its middle, x(t) = D - x(T - t): the second half is the mirror of
    # the first, so that the Taylor steps never run longer than half the move and the end is exact
    mirror = t > total / 2
    tm = np.where(mirror, total - t, t)
    seg = np.clip(np.searchsorted(switches, tm, side="right") - 1, 0, switches.size - 1)
    tau = tm - switches[seg]
    for m in range(n + 1):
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


def _box_segments(boxes_s: tuple, distance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The switch times of a chain of moving averages and its highest derivative after each."""
    n = len(boxes_s)
    shifts = [(-1.0 if k % 2 else 1.0, sum(boxes_s[i] for i in sub))
              for k in range(n + 1) for sub in combinations(range(n), k)]
    switches = _switch_times(boxes_s)
    # the level per segment taken at the segment's middle, so that rounding of the switch times never
    # half-switches a sample on a switch
    mids = np.r_[(switches[:-1] + switches[1:]) / 2, switches[-1] + 1.0]
    scale = distance_m / math.prod(boxes_s)
    return switches, scale * np.array([sum(sg for sg, sh in shifts if sh <= m_) for m_ in mids])


def bang_bang_snap(limits: MoveLimits) -> MoveProfile:
    """The minimum-time move under the snap limit alone: snap ``+s, -s, +s, -s``.

    Switches at ``T (1/2 -+ sqrt(2)/4)`` and ``T/2``, ``T = (384 D / s)^(1/4)`` (the rest-to-rest
    conditions of a fourth-order chain with odd symmetry). The time-optimal profile wherever its
    velocity, acceleration and jerk stay within their limits.

    Parameters
    ----------
    limits : MoveLimits
        A snap-limited move.

    Returns
    -------
    MoveProfile
        ``shape`` ``bang-bang``.

    Examples
    --------
    >>> p = bang_bang_snap(MoveLimits(1.0, 1e9, 1e9, 1e9, 384.0))
    >>> round(p.duration_s, 12), round(float(p.evaluate([1.0])[0, 0]), 12)
    (1.0, 1.0)
    """
    D, S = limits.distance_m, limits.s_max
    T = (384.0 * abs(D) / S) ** 0.25
    t1 = T * (2.0 - math.sqrt(2.0)) / 4.0
    sg = math.copysign(S, D)
    return MoveProfile(limits, (0.0, t1, T / 2, T - t1, T), (sg, -sg, sg, -sg, 0.0), None, "bang-bang")


def _plateau_profile(limits: MoveLimits, tau1: float) -> MoveProfile:
    """Snap ``+s`` to the jerk limit, a jerk plateau ``tau1``, through ``-j`` (plateau ``2 tau1 + j/s``) and back."""
    S, J = limits.s_max, limits.j_max
    r = J / S
    tau2 = 2.0 * tau1 + r  # the acceleration returns to 0: the +j areas equal the -j area
    d = [r, tau1, 2 * r, tau2, 2 * r, tau1, r]
    sw = np.r_[0.0, np.cumsum(d)]
    sg = math.copysign(S, limits.distance_m)
    return MoveProfile(limits, tuple(float(x) for x in sw), (sg, 0.0, -sg, 0.0, sg, 0.0, -sg, 0.0), None,
                       "bang-bang")


def jerk_plateau_snap(limits: MoveLimits) -> MoveProfile | None:
    """The minimum-time move under the snap and jerk limits alone: snap bang-bang with jerk plateaus at ``+-j``.

    Snap ``+s, 0, -s, 0, +s, 0, -s``: the jerk rises to ``j``, holds it ``tau_1``, falls to ``-j``,
    holds it ``2 tau_1 + j/s`` (so that the acceleration ends at 0), and mirrors; ``tau_1`` sets the
    distance (found by bisection to rounding). ``None`` where the snap limit alone does not reach the
    jerk limit (:func:`bang_bang_snap` is then the move).

    Parameters
    ----------
    limits : MoveLimits
        A snap-limited move.

    Returns
    -------
    MoveProfile or None
        ``shape`` ``bang-bang``.
    """
    D = abs(limits.distance_m)

    def reach(tau1: float) -> float:
        p = _plateau_profile(limits, tau1)
        return abs(float(p.evaluate([p.duration_s / 2])[0, 0])) * 2.0 - D  # x(T/2) = D/2 by symmetry

    if reach(0.0) > 0.0:
        return None
    hi = max(limits.j_max / limits.s_max, 1e-300)
    while reach(hi) < 0.0:
        hi *= 2.0
    tau1 = scipy.optimize.brentq(reach, 0.0, hi, xtol=1e-15 * hi, rtol=1e-15, maxiter=500)
    return _plateau_profile(limits, tau1)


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
        return MoveProfile(limits, (0.0,), (0.0,), (0.0,) * limits.order)
    if limits.order == 3:
        return MoveProfile.from_boxes(limits, _third_order(D, *limits.limits))
    best = MoveProfile.from_boxes(limits, _fourth_order(D, limits.limits))
    for cand in (bang_bang_snap(limits), jerk_plateau_snap(limits)):  # the snap (and jerk) limits alone
        if cand is not None and cand.duration_s < best.duration_s and all(
                p <= L * (1 + 1e-12) for p, L in zip(cand.peaks, limits.limits, strict=True)):
            best = cand
    return best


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


__all__ = ["DERIVATIVES", "MoveLimits", "MoveProfile", "bang_bang_snap", "evaluate", "jerk_plateau_snap", "plan_move",
           "sample_move"]
