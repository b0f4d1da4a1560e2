"""A move through the sampled loop in the time domain: feedforward, noise, and an encoder error of the position.

The plant is the exact ZOH discretisation with its filters (outputs ``[x, y_meas...]``), the
controller runs its recursion at ``Ts`` with the applied (limited) control value fed back through
``Bu``. The feedforward ``u_ff`` is added to the control value and its model response (the same
sampled plant driven by ``u_ff`` alone: ``x_ff``, ``y_ff``) is taken from the controller's inputs, so
that the feedback acts on the deviation from it (:mod:`nanotune.motion.tracking`).

Noise enters as sampled sequences: ``position_sensor`` and ``current_sensor`` sources on the
measurements, ``input_voltage`` sources on the control value (held), ``output_disturbance`` on the
position. A periodic encoder error is a function of the *position*,
``e(x) = sum_k a_k sin(2 pi k x / period + phi_k)``: during the move it sweeps through ``k v / period``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nanotune.design.controller import DiscreteController
from nanotune.errors import ModelError
from nanotune.measure.quadrature import interpolation_error
from nanotune.plant.statespace import StateSpace


@dataclass(frozen=True)
class EncoderError:
    """A periodic position-measurement error as a function of the position.

    Attributes
    ----------
    period_m : float
        The scale's signal period, position unit.
    harmonics : int
        Harmonics of the period it holds (reported).
    error : callable
        ``error(x)``: the error at the position(s) ``x`` (position unit).
    """

    period_m: float
    harmonics: int
    error: Callable

    def __call__(self, x: float | np.ndarray) -> float | np.ndarray:
        """``e(x)`` at the position(s) ``x``."""
        return self.error(x)


def harmonic_error(period_m: float, amplitudes_m: tuple, phases_rad: tuple) -> EncoderError:
    """``e(x) = sum_k a_k sin(2 pi k x / period + phi_k)``."""
    def e(x):
        k = 2 * np.pi * np.asarray(x) / period_m
        return sum(a * np.sin((h + 1) * k + p) for h, (a, p) in enumerate(zip(amplitudes_m, phases_rad, strict=True)))
    return EncoderError(period_m, len(amplitudes_m), e)


def signal_error(period_m: float, signals: dict, correction: dict | None, harmonics: int) -> EncoderError:
    """The error of an encoder's quadrature signals read raw or corrected (:mod:`nanotune.measure.quadrature`)."""
    return EncoderError(period_m, harmonics, lambda x: interpolation_error(x, period_m, signals, correction))


@dataclass(frozen=True)
class MoveSimulation:
    """The signals of one controller's move.

    Attributes
    ----------
    x : numpy.ndarray
        True position per sample.
    y : numpy.ndarray
        The measurements the controller read (noise and encoder error included), ``(steps, ny)``.
    u : numpy.ndarray
        Applied control value per sample (feedforward included).
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray


def simulate_move(plant_d: StateSpace, ctrl: DiscreteController, r: np.ndarray, u_ff: np.ndarray, u_lim: float,
                  noise_y: np.ndarray | None = None, noise_u: np.ndarray | None = None,
                  noise_x: np.ndarray | None = None, encoder: Callable | None = None) -> MoveSimulation:
    """Step the loop through a move sample by sample.

    Parameters
    ----------
    plant_d : StateSpace
        The sampled plant with filters, outputs ``[x, y_meas...]``.
    ctrl : DiscreteController
        The controller (no repetitive plug-in).
    r : numpy.ndarray
        The setpoint per sample.
    u_ff : numpy.ndarray
        The feedforward per sample, input unit.
    u_lim : float
        ``|u|`` limit (``inf``: none).
    noise_y, noise_u, noise_x : numpy.ndarray, optional
        Sequences added to the measurements ``(steps, ny)``, the control value and the true position.
    encoder : callable, optional
        ``e(x)``: the position measurement's error as a function of the (disturbed) position.

    Returns
    -------
    MoveSimulation
        Position, measurements and applied control value per sample.
    """
    if ctrl.plugin is not None:
        raise ModelError("a move with a repetitive plug-in is not simulated (its reference is periodic: --reference "
                         "triangle|sine)")
    Phi, Gam = plant_d.A, plant_d.B[:, 0]
    cx = plant_d.C[0]
    ny = ctrl.By.shape[1]
    Cm = plant_d.C[1:1 + ny]
    steps = r.size
    zeros = np.zeros(steps)
    noise_y = np.zeros((steps, ny)) if noise_y is None else noise_y
    noise_u = zeros if noise_u is None else noise_u
    noise_x = zeros if noise_x is None else noise_x
    xp = np.zeros(Phi.shape[0])  # the plant
    xf = np.zeros(Phi.shape[0])  # the feedforward's model response
    xc = np.zeros(ctrl.n)
    xs, us, ys = np.zeros(steps), np.zeros(steps), np.zeros((steps, ny))
    A, By, Br, C, Dy, Dr, Bu = ctrl.A, ctrl.By, ctrl.Br[:, 0], ctrl.C[0], ctrl.Dy[0], float(ctrl.Dr[0, 0]), ctrl.Bu[:, 0]
    for k in range(steps):
        x = cx @ xp + noise_x[k]
        y = Cm @ xp + noise_y[k]
        y[0] += noise_x[k]
        if encoder is not None:
            y[0] += encoder(x)
        dy = y - Cm @ xf  # the deviation from the feedforward's model response
        dr = r[k] - cx @ xf
        u = float(C @ xc + Dy @ dy + Dr * dr) + u_ff[k]
        ua = min(max(u, -u_lim), u_lim)
        xc = A @ xc + By @ dy + Br * dr + Bu * (ua - u)  # the limit's excess, as anti-windup
        xs[k], ys[k], us[k] = x, y, ua
        xp = Phi @ xp + Gam * (ua + noise_u[k])  # input noise after the hold: the controller does not know it
        xf = Phi @ xf + Gam * u_ff[k]
    return MoveSimulation(xs, ys, us)


def harmonic_amplitudes(t: np.ndarray, e: np.ndarray, f_hz: list[float]) -> list[float]:
    """The amplitude of ``e`` at each frequency (a DFT at that frequency over the record, Hann-windowed).

    Parameters
    ----------
    t : numpy.ndarray
        Times, s (evenly spaced).
    e : numpy.ndarray
        The signal.
    f_hz : list of float
        Frequencies, Hz.

    Returns
    -------
    list of float
        Amplitudes, the signal's unit (a sinusoid of amplitude ``a`` at ``f`` gives ``a``).
    """
    w = np.hanning(t.size)
    w /= w.sum()
    x = (e - np.mean(e)) * w
    return [float(2 * abs(np.sum(x * np.exp(-2j * np.pi * f * t)))) for f in f_hz]


__all__ = ["EncoderError", "MoveSimulation", "harmonic_amplitudes", "harmonic_error", "signal_error", "simulate_move"]
