"""A modal plant: rigid body, lightly damped modes, a feedthrough, an actuator lag and a delay.

``P(s) = e^{-s T} L(s) (g_r / s^2 + sum_i g_i w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2) + D)`` with
``L(s) = w_a / (s + w_a)`` (the actuator lag, optional). ``g_i`` is mode ``i``'s static compliance
(m per input unit, signed: a mode whose residue opposes the first one's gives the antiresonance
between them), ``g_r`` the rigid body's acceleration per input (m/(V s^2)).

The realisation keeps what an engineer can weigh: per mode its displacement ``q_i`` (m) and velocity
``v_i`` (m/s), ``q_i'' + 2 zeta_i w_i q_i' + w_i^2 q_i = g_i w_i^2 u_a``; the rigid body's position
and velocity; the lagged input ``u_a`` (V). The position is ``x = x_r + sum q_i + D u_a``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.errors import ModelError
from nanotune.plant.statespace import StateSpace, delay_samples


@dataclass(frozen=True)
class Mode:
    """One mode: natural frequency ``f_hz`` (Hz), damping ``zeta`` (1), static compliance ``gain`` (m/V, signed)."""

    f_hz: float
    zeta: float
    gain: float


@dataclass(frozen=True)
class ModalModel:
    """The parameters of a modal plant (see the module docstring).

    Attributes
    ----------
    modes : tuple of Mode
        The modes, in the order of the states.
    rigid_gain : float or None
        ``g_r`` (m/(V s^2)); ``None``: no rigid body.
    feedthrough : float
        ``D`` (m/V).
    lag_hz : float or None
        Actuator lag cut-off, Hz (``None``: none).
    delay_s : float
        Input delay, s.
    """

    modes: tuple
    rigid_gain: float | None = None
    feedthrough: float = 0.0
    lag_hz: float | None = None
    delay_s: float = 0.0

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """``P(j 2 pi f)`` (m/V) in closed form, the delay included.

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies, Hz (> 0 with a rigid body).

        Returns
        -------
        numpy.ndarray
            The complex response.
        """
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        H = np.full(s.shape, complex(self.feedthrough))
        for m in self.modes:
            w = 2 * np.pi * m.f_hz
            H = H + m.gain * w * w / (s * s + 2 * m.zeta * w * s + w * w)
        if self.rigid_gain is not None:
            H = H + self.rigid_gain / (s * s)
        if self.lag_hz is not None:
            wa = 2 * np.pi * self.lag_hz
            H = H * wa / (s + wa)
        if self.delay_s:
            H = H * np.exp(-s * self.delay_s)
        return H


def state_names(model: ModalModel) -> tuple[str, ...]:
    """The states' names with units, in order (what ``describe`` lists and the weights act on).

    ``rigid.x [m]``, ``rigid.v [m/s]``, then per mode ``mode<i>.q [m]`` (its displacement) and
    ``mode<i>.v [m/s]`` (its velocity), then ``lag.u [V]`` (the lagged input).
    """
    out = []
    if model.rigid_gain is not None:
        out += ["rigid.x [m]", "rigid.v [m/s]"]
    for i in range(1, len(model.modes) + 1):
        out += [f"mode{i}.q [m]", f"mode{i}.v [m/s]"]
    if model.lag_hz is not None:
        out.append("lag.u [V]")
    return tuple(out)


def modal_plant(model: ModalModel) -> StateSpace:
    """The modal plant's state space in the coordinates of the module docstring.

    Parameters
    ----------
    model : ModalModel
        The parameters.

    Returns
    -------
    StateSpace
        Input ``u`` (V), output ``x`` (m), continuous, with the input delay ``delay_s``.

    Raises
    ------
    ModelError
        No mode and no rigid body, a non-positive frequency or damping.
    """
    if not model.modes and model.rigid_gain is None:
        raise ModelError("a modal plant needs at least one mode or a rigid body")
    blocks, inputs, outputs = [], [], []
    if model.rigid_gain is not None:
        blocks.append(np.array([[0.0, 1.0], [0.0, 0.0]]))
        inputs.append([0.0, model.rigid_gain])
        outputs.append([1.0, 0.0])
    for i, m in enumerate(model.modes, 1):
        if not (m.f_hz > 0 and m.zeta > 0):
            raise ModelError(f"mode {i}: expected a positive frequency and damping (got {m.f_hz} Hz, {m.zeta})")
        w = 2 * np.pi * m.f_hz
        blocks.append(np.array([[0.0, 1.0], [-w * w, -2 * m.zeta * w]]))
        inputs.append([0.0, m.gain * w * w])
        outputs.append([1.0, 0.0])
    n = 2 * len(blocks)
    A = np.zeros((n, n))
    b = np.zeros(n)
    c = np.zeros(n)
    for j, (blk, bi, ci) in enumerate(zip(blocks, inputs, outputs, strict=True)):
        A[2 * j:2 * j + 2, 2 * j:2 * j + 2] = blk
        b[2 * j:2 * j + 2] = bi
        c[2 * j:2 * j + 2] = ci
    D = float(model.feedthrough)
    if model.lag_hz is not None:  # u_a' = w_a (u - u_a): the modes are driven by u_a
        wa = 2 * np.pi * model.lag_hz
        A = np.block([[A, b[:, None]], [np.zeros((1, n)), np.array([[-wa]])]])
        b = np.concatenate([np.zeros(n), [wa]])
        c = np.concatenate([c, [D]])
        D = 0.0
    return StateSpace(A, b[:, None], c[None, :], np.array([[D]]), None, state_names(model), ("u [V]",),
                      ("x [m]",), model.delay_s)


def partial_fractions(model: ModalModel) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """``P`` without its delay as ``sum_k r_k/(s - p_k) + a2/s^2 + a1/s + D``.

    A mode ``g w^2/q(s)``, ``q(s) = s^2 + 2 zeta w s + w^2``, has the poles ``p, p*`` and the residue
    ``g w^2/(p - p*)`` at ``p``. With a lag ``w_a/(s + w_a)`` a mode becomes ``c/(s + w_a) + (beta - c
    s)/q(s)`` with ``c = w_a g w^2/q(-w_a)``, ``beta = w^2 (g - c/w_a)``; the rigid body ``g_r w_a/(s^2 (s
    + w_a))`` becomes ``g_r/s^2 - (g_r/w_a)/s + (g_r/w_a)/(s + w_a)``; the feedthrough ``D w_a/(s + w_a)``.
    A damping of exactly one (a double real pole) is moved by 1e-7 to keep the poles distinct.

    Parameters
    ----------
    model : ModalModel
        The plant.

    Returns
    -------
    tuple
        Poles ``p`` (rad/s), residues ``r``, ``a2`` (m/(V s^2)), ``a1`` (m/(V s)) and ``D`` (m/V).
    """
    wa = None if model.lag_hz is None else 2 * np.pi * model.lag_hz
    poles, res = [], []
    a2 = a1 = lag_residue = 0.0
    if model.rigid_gain is not None:
        a2 = float(model.rigid_gain)
        if wa is not None:
            a1, lag_residue = -a2 / wa, a2 / wa
    for m in model.modes:
        w = 2 * np.pi * m.f_hz
        zeta = m.zeta if abs(m.zeta - 1.0) > 1e-7 else 1.0 + 1e-7
        root = w * np.sqrt(complex(zeta * zeta - 1.0))
        p1, p2 = -zeta * w + root, -zeta * w - root
        if wa is None:
            num1 = num2 = m.gain * w * w
        else:
            c = wa * m.gain * w * w / (wa * wa - 2 * zeta * w * wa + w * w)
            beta = w * w * (m.gain - c / wa)
            num1, num2 = beta - c * p1, beta - c * p2
            lag_residue += c
        poles += [p1, p2]
        res += [num1 / (p1 - p2), num2 / (p2 - p1)]
    D = float(model.feedthrough)
    if wa is not None:
        poles.append(complex(-wa))
        res.append(complex(lag_residue + D * wa))
        D = 0.0
    return np.array(poles, dtype=complex), np.array(res, dtype=complex), a2, a1, D


def sampled_modal_response(model: ModalModel, f_hz: np.ndarray, Ts: float) -> np.ndarray:
    """The exact ZOH-sampled response (m/V) of a modal plant with its delay, at ``z = e^{j 2 pi f Ts}``.

    The same as discretising the whole realisation (:func:`nanotune.plant.statespace.zoh_with_delay`)
    and evaluating it, but in closed form on the partial fractions (:func:`partial_fractions`): the
    hold's discretisation of parallel terms is the sum of theirs. With ``delay = (l - m) Ts`` a pole
    ``p`` contributes ``r z^-l (G1 + G2 z)/(z - e^{p Ts})``, ``G2 = (e^{p m Ts} - 1)/p``, ``G1 = e^{p m Ts}
    (e^{p (1 - m) Ts} - 1)/p``; the rigid body's double integrator is held the same way; a feedthrough
    sees ``z^-l``. This is what makes a fit to a sampled measurement fast.

    Parameters
    ----------
    model : ModalModel
        The plant.
    f_hz : numpy.ndarray
        Frequencies, Hz.
    Ts : float
        Sample time, s.

    Returns
    -------
    numpy.ndarray
        The sampled response.
    """
    z = np.exp(2j * np.pi * np.asarray(f_hz, dtype=float) * Ts)
    ell, m = delay_samples(model.delay_s, Ts) if model.delay_s > 0 else (0, 1.0)
    zl = z ** (-float(ell))
    p, r, a2, a1, D = partial_fractions(model)
    H = D * zl
    if p.size:
        def held(t):  # (e^{p t} - 1)/p
            return np.expm1(p * t) / p

        G2 = held(m * Ts) if ell else np.zeros_like(p)
        G1 = np.exp(p * m * Ts) * held((1 - m) * Ts) if ell else held(Ts)
        zc = z[:, None]
        H = H + np.sum(r * zl[:, None] * (G1 + G2 * zc) / (zc - np.exp(p * Ts)), axis=1)
    if a2 or a1:  # x' = v, v' = u, y = a2 x + a1 v: Phi = [[1, Ts], [0, 1]], hold [t^2/2, t]
        t2, t1 = (m * Ts, (1 - m) * Ts) if ell else (0.0, Ts)
        g2 = np.array([t2 * t2 / 2, t2])
        g1 = np.array([t1 * t1 / 2 + t2 * t1, t1])
        g = [zl * (g1[i] + g2[i] * z) if ell else np.full(z.shape, g1[i], dtype=complex) for i in range(2)]
        zm = z - 1.0
        H = H + (a2 * (zm * g[0] + Ts * g[1]) + a1 * zm * g[1]) / (zm * zm)
    return H


__all__ = ["ModalModel", "Mode", "modal_plant", "partial_fractions", "sampled_modal_response", "state_names"]
