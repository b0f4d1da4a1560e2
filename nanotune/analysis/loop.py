"""The sampled loop in the frequency domain (Pechgraber et al., eq. 19-24 and Fig. 4).

Conventions owned here:

- The plant seen by the discrete controller includes the hold (seed-facts 6).
  ``domain="hybrid"`` (default): the controller at ``z = e^{j w Ts}``, the plant
  at ``s = j w`` times the zero-order-hold response ``(1 - e^{-j w Ts})/(j w Ts)``.
  ``domain="discrete"``: the ZOH-discretised plant (with the anti-aliasing
  filters) at ``z``.
- Measurements ``y_m = [F_x (x + n_x), F_i (i + n_i)]`` with first-order
  anti-aliasing filters ``F = 1/(1 + s/w_c)``; ``u = G_uy y_m + G_ur x_d``.
- Noise locations and their entry points: ``output_disturbance`` (d_ext, added
  to the position), ``position_sensor`` (n_x), ``current_sensor`` (n_i, eq. 24),
  ``input_voltage`` (added to ``u_pwm`` after the hold).
- ``T = x / x_d``, ``S = x / d_ext`` (as in the paper's cost, Table I); the
  loop broken at the plant input is ``L = -G_uy P_m`` (negative-feedback form).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.design.controller import DiscreteController
from nanotune.plant.statespace import StateSpace, freqresp, freqresp_matrices, zoh_matrices

LOCATIONS = ("output_disturbance", "position_sensor", "current_sensor", "input_voltage")


@dataclass(frozen=True)
class SampledPlant:
    """A continuous plant ``u -> [x, i]`` with its hold, filters and sampler.

    Attributes
    ----------
    plant : StateSpace
        Continuous plant, input ``u`` (V), outputs ``[x (m), i (A)]``.
    Ts : float
        Sample time in s.
    filter_hz : tuple
        Cut-off frequencies in Hz of the first-order anti-aliasing filters on
        ``(x, i)``; ``None`` for no filter.
    domain : str
        ``hybrid`` or ``discrete`` (see module docstring).
    """

    plant: StateSpace
    Ts: float
    filter_hz: tuple[float | None, float | None]
    domain: str = "hybrid"

    def filters(self, f_hz: np.ndarray) -> np.ndarray:
        """Anti-aliasing filter responses, shape ``(nf, 2)`` (1)."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        cols = [np.ones_like(s) if fc is None else 1.0 / (1.0 + s / (2 * np.pi * fc)) for fc in self.filter_hz]
        return np.stack(cols, axis=1)

    def augmented(self) -> StateSpace:
        """Continuous plant with the filter states; outputs ``[x, x_meas, i_meas]``."""
        P = self.plant
        n = P.n
        fl = [fc for fc in self.filter_hz if fc is not None]
        nf = len(fl)
        A = np.zeros((n + nf, n + nf))
        A[:n, :n] = P.A
        B = np.vstack([P.B, np.zeros((nf, 1))])
        C = np.zeros((3, n + nf))
        C[0, :n] = P.C[0]
        j = n
        for row, fc in enumerate(self.filter_hz):
            if fc is None:
                C[1 + row, :n] = P.C[row]
            else:
                wc = 2 * np.pi * fc
                A[j, :n] = wc * P.C[row]
                A[j, j] = -wc
                C[1 + row, j] = 1.0
                j += 1
        return StateSpace(A, B, C, np.zeros((3, 1)))

    def discrete(self) -> StateSpace:
        """ZOH discretisation of :meth:`augmented` (used for closed-loop poles)."""
        aug = self.augmented()
        Phi, Gam = zoh_matrices(aug.A, aug.B, self.Ts)
        return StateSpace(Phi, Gam, aug.C, aug.D, self.Ts)

    def response(self, f_hz: np.ndarray) -> PlantResponse:
        """Evaluate every plant path needed by :func:`close_loop`.

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies in Hz.

        Returns
        -------
        PlantResponse
            The plant paths on the grid.
        """
        f_hz = np.asarray(f_hz, dtype=float)
        G = freqresp(self.plant, f_hz)[:, :, 0]
        F = self.filters(f_hz)
        if self.domain == "hybrid":
            wT = 2 * np.pi * f_hz * self.Ts
            zoh = np.where(wT > 0, (1 - np.exp(-1j * wT)) / (1j * np.where(wT > 0, wT, 1.0)), 1.0)
            Px = G[:, 0] * zoh
            Pm = F * G * zoh[:, None]
        elif self.domain == "discrete":
            d = self.discrete()
            z = np.exp(2j * np.pi * f_hz * self.Ts)
            H = freqresp_matrices(d.A, d.B, d.C, d.D, z)[:, :, 0]
            Px, Pm = H[:, 0], H[:, 1:]
        else:
            raise ValueError(f"unknown domain {self.domain!r}")
        return PlantResponse(f_hz, G, F, Px, Pm)


@dataclass(frozen=True)
class PlantResponse:
    """Plant paths on a frequency grid.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies in Hz.
    G : numpy.ndarray
        Continuous ``[G_xu, G_iu]`` (m/V, A/V), shape ``(nf, 2)``.
    F : numpy.ndarray
        Anti-aliasing filters on ``[x, i]`` (1), shape ``(nf, 2)``.
    Px : numpy.ndarray
        True position per sampled control value, through the hold (m/V).
    Pm : numpy.ndarray
        Measurements per sampled control value (m/V, A/V), shape ``(nf, 2)``.
    """

    f_hz: np.ndarray
    G: np.ndarray
    F: np.ndarray
    Px: np.ndarray
    Pm: np.ndarray

    def select(self, idx) -> PlantResponse:
        """The response at a subset of the frequencies."""
        return PlantResponse(self.f_hz[idx], self.G[idx], self.F[idx], self.Px[idx], self.Pm[idx])


@dataclass(frozen=True)
class ClosedLoop:
    """Closed-loop responses on a frequency grid.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies in Hz.
    T : numpy.ndarray
        ``x / x_d`` (1).
    S : numpy.ndarray
        ``x / d_ext`` (1).
    loop : numpy.ndarray
        Loop gain broken at the plant input, ``L = -G_uy P_m`` (1).
    sens : dict
        Error sensitivity of each noise location: position per unit of the
        source (1 for output disturbance and position sensor, m/A for the
        current sensor, m/V for the input voltage).
    """

    f_hz: np.ndarray
    T: np.ndarray
    S: np.ndarray
    loop: np.ndarray
    sens: dict


def close_loop(pr: PlantResponse, G_uy: np.ndarray, G_ur: np.ndarray) -> ClosedLoop:
    """Close the loop of Fig. 4 for every frequency at once.

    Parameters
    ----------
    pr : PlantResponse
        Plant paths.
    G_uy : numpy.ndarray
        Controller from measurements, shape ``(nf, 2)`` (V/m, V/A).
    G_ur : numpy.ndarray
        Controller from the reference, shape ``(nf,)`` (V/m).

    Returns
    -------
    ClosedLoop
        T, S, loop gain and the error sensitivities of every location.
    """
    Lp = np.einsum("fi,fi->f", G_uy, pr.Pm)
    delta = 1.0 - Lp
    T = pr.Px * G_ur / delta
    # a source enters the measurements as `a` and the position as `b`: x = Px Guy.a/delta + b
    gx = pr.Px / delta
    Fx, Fi = pr.F[:, 0], pr.F[:, 1]
    s_pos = gx * G_uy[:, 0] * Fx
    S = 1.0 + s_pos
    sens = {
        "output_disturbance": S,
        "position_sensor": s_pos,
        "current_sensor": gx * G_uy[:, 1] * Fi,
        "input_voltage": gx * (G_uy[:, 0] * Fx * pr.G[:, 0] + G_uy[:, 1] * Fi * pr.G[:, 1]) + pr.G[:, 0],
    }
    return ClosedLoop(pr.f_hz, T, S, -Lp, sens)


def controller_loop(sp: SampledPlant, ctrl: DiscreteController, f_hz: np.ndarray,
                    pr: PlantResponse | None = None) -> ClosedLoop:
    """Closed loop of a sampled plant and a controller on a grid.

    Parameters
    ----------
    sp : SampledPlant
        The plant with hold and filters.
    ctrl : DiscreteController
        The controller.
    f_hz : numpy.ndarray
        Frequencies in Hz.
    pr : PlantResponse, optional
        Precomputed plant response on ``f_hz`` (saves time in loops).

    Returns
    -------
    ClosedLoop
        The closed-loop responses.
    """
    if pr is None:
        pr = sp.response(f_hz)
    G_uy, G_ur = ctrl.freqresp(f_hz)
    return close_loop(pr, G_uy, G_ur)


def closed_loop_poles(sp: SampledPlant, ctrl: DiscreteController, plant_d: StateSpace | None = None) -> np.ndarray:
    """Poles of the sampled closed loop (ZOH plant with filters, discrete controller).

    Parameters
    ----------
    sp : SampledPlant
        The plant with hold and filters.
    ctrl : DiscreteController
        The controller.
    plant_d : StateSpace, optional
        Precomputed ``sp.discrete()``.

    Returns
    -------
    numpy.ndarray
        Closed-loop eigenvalues in the z-plane; stable iff all ``|z| < 1``.
    """
    d = plant_d if plant_d is not None else sp.discrete()
    Cm = d.C[1:]
    Acl = np.block([
        [d.A + d.B @ ctrl.Dy @ Cm, d.B @ ctrl.C],
        [ctrl.By @ Cm, ctrl.A],
    ])
    return np.linalg.eigvals(Acl)
