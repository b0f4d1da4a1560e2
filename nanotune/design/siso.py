"""Single-loop controllers on the position error: PID, lead-lag, damping PI, a given C(s) or C(z).

Each is a transfer function ``C`` acting on ``e = x_d - x_meas``:
``u = C e``, i.e. ``G_uy = [-C, 0, ...]`` and ``G_ur = C`` in the sign of
:mod:`nanotune.design.controller`. Continuous ``C(s)`` are realised section
by section (:mod:`nanotune.plant.realize`) and then discretised (Tustin,
Tustin with prewarp, or ZOH), or kept continuous in the continuous domain.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from nanotune.design.cascade import discretize_ss
from nanotune.design.controller import DiscreteController
from nanotune.errors import DesignError
from nanotune.plant.realize import tf_realization


def lead_lag_tf(K_p: float, lead: tuple | None, lag: tuple | None) -> tuple[np.ndarray, np.ndarray]:
    """``K_p prod (T s + 1)/(D T s + 1)`` over the given ``(T, D)`` sections (Okyay eq. 7).

    Examples
    --------
    >>> num, den = lead_lag_tf(2.0, (1e-2, 0.1), None)  # 2 (0.01 s + 1)/(0.001 s + 1)
    >>> num.tolist(), den.tolist()
    ([0.02, 2.0], [0.001, 1.0])
    """
    num, den = np.array([float(K_p)]), np.array([1.0])
    for sec in (lead, lag):
        if sec is not None:
            T, D = sec
            num = np.polymul(num, [T, 1.0])
            den = np.polymul(den, [D * T, 1.0])
    return num, den


def damping_pi_tf(k_p: float, k_i: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """``W (k_p s + k_i)/s W`` with second-order Butterworth ``W`` at ``cutoff_hz`` (Eielsen eq. 16-18)."""
    wc = 2 * np.pi * cutoff_hz
    W = np.array([1.0, np.sqrt(2) * wc, wc * wc])
    num = np.array([k_p, k_i]) * wc ** 4
    den = np.polymul(np.polymul(W, W), [1.0, 0.0])
    return num, den


def siso_controller(ss: tuple, ny: int, kind: str, Ts: float | None, info: dict | None = None) -> DiscreteController:
    """Wrap ``u = C (x_d - y_0)`` as a controller of the loop.

    Parameters
    ----------
    ss : tuple of numpy.ndarray
        ``(A, B, C, D)`` of ``C`` (discrete at ``Ts``, or continuous when ``Ts`` is ``None``).
    ny : int
        Number of measured outputs of the plant (the controller uses the first).
    kind : str
        Controller kind, for reports.
    Ts : float or None
        Sample time in s.
    info : dict, optional
        Design information to keep.

    Returns
    -------
    DiscreteController
        The controller.
    """
    A, B, C, D = ss
    n = A.shape[0]
    e1 = np.zeros((1, ny))
    e1[0, 0] = 1.0
    return DiscreteController(A, -B @ e1, B.reshape(n, 1), C.reshape(1, n), -D.reshape(1, 1) @ e1,
                              D.reshape(1, 1), np.zeros((n, 1)), Ts, kind, info or {})


def siso_design(num, den, ny: int, Ts: float | None, kind: str, discretization: str = "tustin",
                prewarp_hz: float | None = None, z_domain: bool = False) -> DiscreteController:
    """A single-loop controller ``u = C (x_d - y_0)`` from ``C`` as a transfer function.

    Parameters
    ----------
    num, den : array_like
        ``C`` in ``s`` (or in ``z`` with ``z_domain``), highest power first.
    ny : int
        Plant outputs (the controller uses the first).
    Ts : float or None
        Sample time in s; ``None`` in the continuous domain (``C(s)`` kept continuous).
    kind : str
        Controller kind, for reports.
    discretization : {"tustin", "zoh"}
        How ``C(s)`` is discretised.
    prewarp_hz : float, optional
        Tustin prewarp frequency in Hz.
    z_domain : bool
        ``C`` is already in ``z`` at ``Ts``.

    Returns
    -------
    DiscreteController
        The controller.
    """
    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    if z_domain:
        if Ts is None:
            raise DesignError("a given C(z) cannot be analysed in the continuous domain")
        return siso_controller(tf_realization(num, den), ny, kind, Ts, {"num_z": num, "den_z": den})
    ss = discretize_ss(tf_realization(num, den), Ts, discretization, prewarp_hz)
    return siso_controller(ss, ny, kind, Ts, {"num_s": num, "den_s": den,
                                              "discretization": discretization if Ts else "continuous"})


def with_plugin(ctrl: DiscreteController, plugin) -> DiscreteController:
    """A single-loop controller with a repetitive plug-in (:func:`~nanotune.design.repetitive.build_plugin`)."""
    if plugin is None:
        return ctrl
    return dataclasses.replace(ctrl, plugin=plugin, info={**ctrl.info, "repetitive": plugin.info})
