"""Plug-in repetitive control (Eielsen et al., Sec. III-A, E, F).

The repetitive controller (RC) acts on the error ``eps`` the single-loop
controller ``C`` sees and adds ``w = Gamma eps`` to it, so the controller
becomes ``C (1 + Gamma)`` with (eq. 5, 11)::

    Gamma = R D / (1 - Q D),   R = W_T^-1 Q,   D = e^{-Tp~ s},   Tp~ = Tp - delta.

``Q`` is a unity-gain Butterworth low-pass; ``W_T^-1 = k_t / B_T(s)`` with
``B_T`` the unity-gain Butterworth at ``w_t.cutoff_hz`` (``k_t``: the DC gain
of ``W_T^-1``, the paper's convention). In the continuous domain ``D`` is the
exact delay of eq. (5). In a sampled loop ``Q`` and ``R`` are discretised by
Tustin and ``Tp~/Ts = N0 + d`` (``N0`` whole samples, ``0.5 <= d < 1.5``) is
realised as ``z^-N0`` times the first-order Thiran all-pass
``(a + z^-1)/(1 + a z^-1)``, ``a = (1 - d)/(1 + d)``: unit gain at every
frequency and exactly ``d`` samples of group delay at DC.

``delta_s: auto`` minimises eq. (27): in steady state the suppression of a
periodic reference ``r = sum_k c_k e^{j k w_p t}`` leaves
``r(t) - (Q r)(t + delta)``, whose squared L2 norm over a period is
``Tp sum_k |c_k|^2 |1 - Q(j k w_p) e^{j k w_p delta}|^2`` (Parseval).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from nanotune.design.cascade import discretize_ss
from nanotune.design.controller import freqresp_eig
from nanotune.errors import DesignError
from nanotune.plant.realize import tf_realization

#: Fourier coefficients kept of a periodic reference (harmonics)
HARMONICS = 4096


def butterworth(order: int, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Unity-gain analog Butterworth low-pass ``(num, den)`` in s."""
    import scipy.signal  # here: its import takes 2 s, and only a repetitive controller's filter needs it

    return scipy.signal.butter(int(order), 2 * np.pi * float(cutoff_hz), analog=True)


@dataclass(frozen=True)
class UncertaintyWeight:
    """A multiplicative plant-uncertainty weight ``w_G`` (Eielsen eq. 13-15): a table of ``|w_G|`` or ``w_G(s)``.

    Attributes
    ----------
    table : tuple or None
        ``((f_hz, |w_G|), ...)`` (log-log interpolated, end values held).
    tf : tuple or None
        ``(num, den)`` of ``w_G(s)``.
    """

    table: tuple | None = None
    tf: tuple | None = None


@dataclass(frozen=True)
class RepetitiveDesign:
    """A plug-in repetitive controller (see the module docstring).

    Attributes
    ----------
    period_s : float
        ``Tp``, s.
    q_order : int
        Order of the Butterworth ``Q``.
    q_cutoff_hz : float
        Its cut-off, Hz.
    wt_order : int
        Order of ``W_T`` (at most ``q_order``).
    wt_cutoff_hz : float
        Cut-off of ``W_T``, Hz.
    k_t : float
        DC gain of ``W_T^-1`` (1).
    delta_s : float or None
        ``delta`` of ``Tp~ = Tp - delta``, s; ``None``: minimise eq. (27) for the reference.
    shape : {"triangle", "sine"}
        The reference ``delta`` is tuned for.
    smooth : float
        Its smoothing (triangle).
    uncertainty : UncertaintyWeight or None
        ``w_G`` of the robust criterion (15).
    """

    period_s: float
    q_order: int
    q_cutoff_hz: float
    wt_order: int
    wt_cutoff_hz: float
    k_t: float
    delta_s: float | None = None
    shape: str = "triangle"
    smooth: float = 0.1
    uncertainty: UncertaintyWeight | None = None


def rc_filters(spec: RepetitiveDesign) -> tuple[tuple, tuple]:
    """``Q(s)`` and ``R(s) = W_T^-1 Q`` as ``(num, den)`` in s.

    Parameters
    ----------
    spec : RepetitiveDesign
        The repetitive controller.

    Returns
    -------
    Q, R : tuple of numpy.ndarray
        Numerators and denominators (highest power first).
    """
    qn, qd = butterworth(spec.q_order, spec.q_cutoff_hz)
    k_t, f_t = spec.k_t, spec.wt_cutoff_hz
    if not (k_t > 0 and f_t > 0):
        raise DesignError("repetitive.w_t needs k_t > 0 and cutoff_hz > 0")
    tn, td = butterworth(spec.wt_order, f_t)  # B_T = tn/td, tn = w_T^n
    return (qn, qd), (k_t * np.polymul(td, qn) / tn[-1], qd)


def triangle_at(phase: np.ndarray, smooth: float = 0.1) -> np.ndarray:
    """The modified triangle of Eielsen et al. Sec. IV-B at ``phase`` in ``[0, 1)`` (periods), peak 1.

    The triangle ``1 - 4 |t - 1/2|`` with ``smooth`` of each period (half at each corner) replaced by
    the even quartic ``c0 + c2 tau^2 + c4 tau^4`` that matches the straight segments' value, slope
    and (zero) curvature at both ends of the window; scaled so that its maximum is 1.
    """
    t = np.asarray(phase, dtype=float)
    r = 1.0 - 4.0 * np.abs(t - 0.5)
    if smooth > 0:
        h, a = smooth / 4.0, 4.0  # half-width of each corner window (periods), slope of the segments
        c4, c2, c0 = a / (8 * h ** 3), -3 * a / (4 * h), 1.0 - 3 * a * h / 8
        for t0, sign in ((0.5, 1.0), (0.0, -1.0), (1.0, -1.0)):
            m = np.abs(t - t0) <= h
            tau = t[m] - t0
            r[m] = sign * (c0 + c2 * tau ** 2 + c4 * tau ** 4)
        r = r / c0
    return r


def triangle(n: int, smooth: float = 0.1) -> np.ndarray:
    """One period of :func:`triangle_at`, ``n`` uniform samples."""
    return triangle_at(np.arange(n) / n, smooth)


def w_t_inverse(spec: RepetitiveDesign, f_hz: np.ndarray) -> np.ndarray:
    """``W_T^-1(j 2 pi f) = k_t / B_T`` on a grid (1; a polynomial: it grows as ``f^order``)."""
    tn, td = butterworth(spec.wt_order, spec.wt_cutoff_hz)
    return spec.k_t * np.polyval(td, 2j * np.pi * np.asarray(f_hz)) / tn[-1]


def reference_period(shape: str, n: int, smooth: float = 0.1) -> np.ndarray:
    """One period of a unit-amplitude reference (``triangle`` or ``sine``), ``n`` samples."""
    if shape == "sine":
        return np.sin(2 * np.pi * np.arange(n) / n)
    if shape == "triangle":
        return triangle(n, smooth)
    raise DesignError(f"unknown reference shape {shape!r} (expected triangle or sine)")


def _j_delta(c2: np.ndarray, w: np.ndarray, Qw: np.ndarray, delta: float) -> float:
    return float(np.sum(c2 * np.abs(1.0 - Qw * np.exp(1j * w * delta)) ** 2))


def optimal_delta(q: tuple, period_s: float, samples: np.ndarray) -> float:
    """``delta`` minimising eq. (27) for one period of a reference.

    Parameters
    ----------
    q : tuple of numpy.ndarray
        ``Q(s)`` as ``(num, den)``.
    period_s : float
        ``Tp`` in s.
    samples : numpy.ndarray
        One period of the reference, uniformly sampled (any unit).

    Returns
    -------
    float
        ``delta`` in s, in ``(0, Tp)``.
    """
    c = np.fft.rfft(np.asarray(samples, dtype=float))[:HARMONICS] / len(samples)
    k = np.arange(c.size)
    w = 2 * np.pi * k / period_s
    Qw = np.polyval(q[0], 1j * w) / np.polyval(q[1], 1j * w)
    c2 = np.abs(c) ** 2
    c2[0] = 0.0  # the mean passes Q exactly (unity DC gain) whatever delta
    tau = group_delay_dc(q)
    # J is smooth and has its minimum near Q's DC group delay: bracket it, then refine
    hi = min(4.0 * tau, 0.999 * period_s)
    grid = np.linspace(1e-3 * tau, hi, 400)
    vals = [_j_delta(c2, w, Qw, d) for d in grid]
    i = int(np.argmin(vals))
    lo_b, hi_b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = scipy.optimize.minimize_scalar(lambda d: _j_delta(c2, w, Qw, d), bounds=(lo_b, hi_b), method="bounded",
                                         options={"xatol": 1e-15 * period_s + 1e-16})
    return float(res.x)


def group_delay_dc(tf: tuple) -> float:
    """DC group delay ``-d arg H / d w`` at ``w = 0`` of ``num/den`` (s): ``den'(0)/den(0) - num'(0)/num(0)``."""
    num, den = np.asarray(tf[0], dtype=float), np.asarray(tf[1], dtype=float)
    d = lambda p: (p[-2] / p[-1]) if p.size > 1 else 0.0  # noqa: E731
    return float(d(den) - d(num))


@dataclass(frozen=True)
class RepetitivePlugin:
    """A repetitive controller ready for the loop.

    Attributes
    ----------
    period_s, delta_s : float
        ``Tp`` and ``delta`` in s.
    q, r : tuple
        Continuous ``Q(s)`` and ``R(s)`` as ``(num, den)``.
    Ts : float or None
        Sample time in s; ``None`` in the continuous domain.
    q_ss, r_ss : tuple
        Discrete ``(A, B, C, D)`` of ``Q`` and ``R`` (Tustin), sampled only.
    n_delay : int
        Whole samples ``N0`` of the delay (sampled only).
    allpass : float
        Thiran coefficient ``a`` of the fractional part (sampled only).
    info : dict
        For reports.
    uncertainty : UncertaintyWeight or None
        ``w_G`` of the robust criterion (15).
    """

    period_s: float
    delta_s: float
    q: tuple
    r: tuple
    Ts: float | None
    q_ss: tuple = ()
    r_ss: tuple = ()
    n_delay: int = 0
    allpass: float = 0.0
    info: dict = field(default_factory=dict, compare=False)
    uncertainty: object = field(default=None, compare=False)

    def delay(self, lam: np.ndarray) -> np.ndarray:
        """``D`` at the points ``lam`` (``s`` continuous, ``z`` sampled)."""
        if self.Ts is None:
            return np.exp(-lam * (self.period_s - self.delta_s))
        zi = 1.0 / lam
        return zi ** self.n_delay * (self.allpass + zi) / (1.0 + self.allpass * zi)

    def filters(self, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Q`` and ``R`` at ``lam`` (the discretised ones in a sampled loop)."""
        if self.Ts is None:
            ev = lambda tf: np.polyval(tf[0], lam) / np.polyval(tf[1], lam)  # noqa: E731
            return ev(self.q), ev(self.r)
        return (freqresp_eig(*self.q_ss, lam)[:, 0, 0], freqresp_eig(*self.r_ss, lam)[:, 0, 0])

    def gamma(self, lam: np.ndarray) -> np.ndarray:
        """``Gamma = R D/(1 - Q D)`` at ``lam``."""
        Q, R = self.filters(lam)
        D = self.delay(lam)
        return R * D / (1.0 - Q * D)

    def state_space(self) -> tuple[np.ndarray, ...]:
        """``(A, B, C, D)`` from ``eps`` to ``eps + w`` (sampled): delay line, all-pass, ``Q``, ``R``.

        States ``[m[k-1], ..., m[k-N0], x_a, x_Q, x_R]`` with ``m = eps + Q y_d`` entering the delay
        line and ``y_d`` the all-pass output.
        """
        N = self.n_delay
        a = self.allpass
        Aq, Bq, Cq, Dq = self.q_ss
        Ar, Br, Cr, Dr = self.r_ss
        nq, nr = Aq.shape[0], Ar.shape[0]
        n = N + 1 + nq + nr
        iq, ir = N + 1, N + 1 + nq
        cd = np.zeros(n)  # y_d = (1 - a^2) x_a + a m[k-N0]
        cd[N - 1] = a
        cd[N] = 1.0 - a * a
        A = np.zeros((n, n))
        A[0] = float(Dq[0, 0]) * cd
        A[0, iq:ir] += Cq[0]
        for i in range(1, N):
            A[i, i - 1] = 1.0
        A[N, N] = -a
        A[N, N - 1] += 1.0
        A[iq:ir] = np.outer(Bq[:, 0], cd)
        A[iq:ir, iq:ir] += Aq
        A[ir:] = np.outer(Br[:, 0], cd)
        A[ir:, ir:] += Ar
        B = np.zeros((n, 1))
        B[0, 0] = 1.0
        C = (float(Dr[0, 0]) * cd)[None, :]
        C[0, ir:] += Cr[0]
        return A, B, C, np.ones((1, 1))


@functools.lru_cache(maxsize=256)
def _auto_delta(order: int, cutoff_hz: float, period_s: float, shape: str, smooth: float) -> float:
    """``delta`` of eq. (27) for a configured reference shape (cached: tuning rebuilds the plug-in often)."""
    return optimal_delta(butterworth(order, cutoff_hz), period_s, reference_period(shape, 8192, smooth))


def build_plugin(spec: RepetitiveDesign, Ts: float | None, samples: np.ndarray | None = None) -> RepetitivePlugin:
    """The repetitive controller, for a sampled (``Ts``) or continuous (``None``) loop.

    Parameters
    ----------
    spec : RepetitiveDesign
        The repetitive controller.
    Ts : float or None
        Sample time in s.
    samples : numpy.ndarray, optional
        One period of the reference ``delta_s = None`` is tuned for (default: ``spec.shape``).

    Returns
    -------
    RepetitivePlugin
        The plug-in.
    """
    q, r = rc_filters(spec)
    Tp = spec.period_s
    if spec.delta_s is None:
        if samples is None:
            delta = _auto_delta(spec.q_order, spec.q_cutoff_hz, Tp, spec.shape, spec.smooth)
        else:
            delta = optimal_delta(q, Tp, samples)
    else:
        delta = float(spec.delta_s)
    info = {"period_s": Tp, "f_p_hz": 1.0 / Tp, "delta_s": delta, "delta_auto": spec.delta_s is None,
            "q_group_delay_s": group_delay_dc(q), "k_t": spec.k_t,
            "w_t_cutoff_hz": spec.wt_cutoff_hz, "q_cutoff_hz": spec.q_cutoff_hz}
    if Ts is None:
        return RepetitivePlugin(Tp, delta, q, r, None, info=info, uncertainty=spec.uncertainty)
    D = (Tp - delta) / Ts
    N0 = int(math.floor(D - 0.5))
    if N0 < 1:
        raise DesignError(f"the repetitive delay (Tp - delta = {Tp - delta:.3g} s) is shorter than two samples")
    d = D - N0
    a = (1.0 - d) / (1.0 + d)
    q_ss = discretize_ss(tf_realization(*q), Ts, "tustin")
    r_ss = discretize_ss(tf_realization(*r), Ts, "tustin")
    info.update({"delay_samples": N0, "fractional_delay_samples": d, "thiran_a": a})
    return RepetitivePlugin(Tp, delta, q, r, Ts, q_ss, r_ss, N0, a, info, spec.uncertainty)


def criteria(plugin: RepetitivePlugin, lam: np.ndarray, T_bar: np.ndarray, S_bar: np.ndarray,
             w_g: np.ndarray | None = None) -> dict:
    """The stability criteria (10) and (15) on a grid.

    Parameters
    ----------
    plugin : RepetitivePlugin
        The RC.
    lam : numpy.ndarray
        Evaluation points.
    T_bar, S_bar : numpy.ndarray
        Complementary and sensitivity function of the loop without the RC (what the RC sees).
    w_g : numpy.ndarray, optional
        ``|w_G|`` on the grid (multiplicative plant uncertainty).

    Returns
    -------
    dict
        ``nominal`` = ``|Q - T R|``, and with ``w_g`` ``robust`` = ``|Q - T R| + |T w_T R|`` with
        ``|w_T| = |S w_G|`` (eq. 14), both arrays; eq. (10)/(15) hold where they are below 1.
    """
    Q, R = plugin.filters(lam)
    out = {"nominal": np.abs(Q - T_bar * R)}
    if w_g is not None:
        out["robust"] = out["nominal"] + np.abs(T_bar * R) * np.abs(S_bar) * w_g
    return out


__all__ = ["RepetitiveDesign", "RepetitivePlugin", "UncertaintyWeight", "build_plugin", "butterworth", "criteria",
           "group_delay_dc", "optimal_delta", "rc_filters", "reference_period", "triangle", "triangle_at", "w_t_inverse"]
