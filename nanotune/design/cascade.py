"""Cascade control: current PI + notch (eq. 17) inside a position PID (eq. 18).

``C_c(s) = k_I,c (1 + s T_I)/s * (s^2 + 2 D xi w_n s + w_n^2)/(s^2 + 2 xi w_n s + w_n^2)``
and ``C_p(s) = k_p + k_I,p/s + k_d s/(1 + s T_t)`` are given in continuous
time (Table II) and discretised (Tustin by default). ``CC`` feeds back the
measured current, ``CC+KF`` the Kalman filter's estimate ``C_2 x_hat``
(Fig. 3); the position is always the measured one.
"""

from __future__ import annotations

import numpy as np

from nanotune.design.controller import DiscreteController, EstimatorMatrices, with_estimator
from nanotune.errors import DesignError
from nanotune.plant.statespace import bilinear, tf_to_ss, zoh_matrices


def discretize_tf(num: np.ndarray, den: np.ndarray, Ts: float, method: str = "tustin",
                  prewarp_hz: float | None = None) -> tuple[np.ndarray, ...]:
    """Discretise a SISO ``C(s) = num/den`` into discrete state space.

    Parameters
    ----------
    num, den : numpy.ndarray
        Polynomial coefficients in ``s``, highest power first.
    Ts : float or None
        Sample time in s; ``None`` keeps it continuous (continuous domain).
    method : {"tustin", "zoh"}
        Discretisation; ``tustin`` with ``prewarp_hz`` matches the response
        exactly at that frequency.
    prewarp_hz : float, optional
        Prewarp frequency in Hz (Tustin only).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, C, D)`` of the discrete controller.
    """
    A, B, C, D = tf_to_ss(num, den)
    return discretize_ss((A, B, C, D), Ts, method, prewarp_hz)


def discretize_ss(ss: tuple, Ts: float | None, method: str = "tustin", prewarp_hz: float | None = None) -> tuple:
    """Discretise a continuous SISO ``(A, B, C, D)``; ``Ts = None`` returns it unchanged (continuous domain).

    Parameters
    ----------
    ss : tuple of numpy.ndarray
        Continuous ``(A, B, C, D)``.
    Ts : float or None
        Sample time in s.
    method : {"tustin", "zoh"}
        Discretisation.
    prewarp_hz : float, optional
        Tustin prewarp frequency in Hz.

    Returns
    -------
    tuple of numpy.ndarray
        Discrete (or the continuous) ``(A, B, C, D)``.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in ss)
    if A.size == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), D.reshape(1, 1)
    if Ts is None:
        return A, B, C, D
    if method == "tustin":
        T = Ts
        if prewarp_hz:
            w0 = 2 * np.pi * prewarp_hz
            if w0 * Ts / 2 >= np.pi / 2:
                raise DesignError(f"prewarp frequency {prewarp_hz} Hz is not below the Nyquist frequency")
            T = 2 * np.tan(w0 * Ts / 2) / w0
        Ad, Bd, Cd, Dd = bilinear(A, B, C, D, T)
    elif method == "zoh":
        Ad, Bd = zoh_matrices(A, B, Ts)
        Cd, Dd = C, D
    else:
        raise DesignError(f"unknown discretisation {method!r} (expected tustin or zoh)")
    return Ad, Bd, Cd, Dd


def current_controller_tf(k_i: float, T_i: float, omega_n: float | None, D: float, xi: float):
    """Numerator and denominator of ``C_c(s) = C_PI(s) C_n(s)`` (eq. 17), V/A.

    Parameters
    ----------
    k_i : float
        Integral gain ``k_I,c`` in V/(A s).
    T_i : float
        PI zero time constant in s.
    omega_n : float or None
        Notch frequency in rad/s; ``None`` for no notch.
    D, xi : float
        Notch depth and damping (1).

    Returns
    -------
    num, den : numpy.ndarray
        Polynomial coefficients in ``s``.
    """
    num = k_i * np.array([T_i, 1.0])
    den = np.array([1.0, 0.0])
    if omega_n:
        num = np.polymul(num, [1.0, 2 * D * xi * omega_n, omega_n**2])
        den = np.polymul(den, [1.0, 2 * xi * omega_n, omega_n**2])
    return num, den


def pid_tf(k_p: float, k_i: float, k_d: float, T_t: float):
    """Numerator and denominator of ``k_p + k_i/s + k_d s/(1 + s T_t)`` (eq. 18).

    Parameters
    ----------
    k_p : float
        Proportional gain (output unit per input unit).
    k_i : float
        Integral gain (per s).
    k_d : float
        Derivative gain (s).
    T_t : float
        Derivative filter time constant in s (> 0).

    Returns
    -------
    num, den : numpy.ndarray
        Polynomial coefficients in ``s``. Only the terms with a non-zero gain are realised: a PID
        without integral action has no pole at ``s = 0`` (a hidden integrator would sit on the unit
        circle), one without derivative action no filter pole.
    """
    den_i = np.array([1.0, 0.0]) if k_i else np.array([1.0])
    den_d = np.array([T_t, 1.0]) if k_d else np.array([1.0])
    den = np.polymul(den_i, den_d)
    num = k_p * den
    if k_i:
        num = np.polyadd(num, k_i * den_d)
    if k_d:
        num = np.polyadd(num, k_d * np.polymul(np.array([1.0, 0.0]), den_i))
    return np.atleast_1d(num), den


def design_cascade(current: tuple, position: tuple, Ts: float, n_plant_out: int = 2,
                   estimator: EstimatorMatrices | None = None, C_current: np.ndarray | None = None,
                   kind: str = "cascade", info: dict | None = None) -> DiscreteController:
    """Assemble the discrete cascade controller.

    Parameters
    ----------
    current, position : tuple
        Discrete ``(A, B, C, D)`` of ``C_c`` (V/A) and ``C_p`` (A/m).
    Ts : float
        Sample time in s.
    n_plant_out : int
        Number of measured outputs (``[x, i]``: 2).
    estimator : EstimatorMatrices, optional
        Kalman filter for CC+KF; the current fed back is then ``C_current x_hat``.
    C_current : numpy.ndarray, optional
        Output row of the current in the plant state (CC+KF).
    kind : str
        Name of the kind, for reports.
    info : dict, optional
        Extra design information to keep.

    Returns
    -------
    DiscreteController
        ``u = C_c (C_p (x_d - x_meas) - i)``.
    """
    Ap, Bp, Cp, Dp = position
    Ac, Bc, Cc, Dc = current
    n_p, n_c = Ap.shape[0], Ac.shape[0]
    e1 = np.zeros((1, n_plant_out))
    e1[0, 0] = 1.0
    e2 = np.zeros((1, n_plant_out))
    e2[0, 1] = 1.0
    A = np.block([[Ap, np.zeros((n_p, n_c))], [Bc @ Cp, Ac]])
    Br = np.vstack([Bp, Bc @ Dp])
    C = np.hstack([Dc @ Cp, Cc])
    Dr = Dc @ Dp
    By = np.vstack([-Bp @ e1, -Bc @ Dp @ e1])
    Dy = -Dc @ Dp @ e1
    if estimator is None:
        By = By - np.vstack([np.zeros((n_p, n_plant_out)), Bc @ e2])
        Dy = Dy - Dc @ e2
        parts = (A, By, Br, C, Dy, Dr, np.zeros((A.shape[0], 1)))
    else:
        C_current = np.atleast_2d(C_current)
        Bh = np.vstack([np.zeros((n_p, C_current.shape[1])), -Bc @ C_current])
        Dh = -Dc @ C_current
        parts = with_estimator(A, By, Bh, Br, C, Dy, Dh, Dr, estimator)
    return DiscreteController(*parts, Ts=Ts, kind=kind, info=info or {})
