"""The sampled loop in the frequency domain (Pechgraber et al., eq. 19-24 and Fig. 4).

Conventions owned here:

- The plant seen by the discrete controller includes the hold (without it the bandwidth
  comes out some 5 % low).
  ``domain="hybrid"`` (default): the *continuous* error of the sampled loop. The loop closes
  through the samples -- the controller at ``z = e^{j w Ts}`` and the exact ZOH-discretised
  measurement path ``Pd_m(z)`` (filters and delay states included, with its aliases) -- and the
  true position is the continuous plant at ``s = j w`` times the zero-order-hold response
  ``(1 - e^{-j w Ts})/(j w Ts)``. Evaluating the measurement path continuously at the same
  frequency (the single-frequency approximation) instead put the continuous error of a design
  that amplifies noise near Nyquist 12 % below its true value (and its sampled one).
  ``domain="discrete"``: the ZOH-discretised plant (with the anti-aliasing
  filters) at ``z``. ``domain="continuous"``: a continuous controller
  ``C(s)`` and the plant at ``s = j w``, no hold (for designs analysed in
  continuous time, e.g. the damping PI of Eielsen et al.). A plant given in
  ``z`` (``Ts`` set) is evaluated at ``z`` in every sampled domain.
- Measurements ``y_m = [F_x (x + n_x), F_i (i + n_i)]`` (one entry for a
  position-only plant) with first-order anti-aliasing filters
  ``F = 1/(1 + s/w_c)``; ``u = G_uy y_m + G_ur x_d``.
- Noise locations and their entry points: ``output_disturbance`` (d_ext, added
  to the position), ``position_sensor`` (n_x), ``current_sensor`` (n_i, eq. 24),
  ``input_voltage`` (added to the actuator input after the hold: an input
  disturbance), ``reference`` (the set-point signal itself).
- ``T = x / x_d``, ``S = x / d_ext`` (as in the paper's cost, Table I); the
  loop broken at the plant input is ``L = -G_uy P_m`` (negative-feedback form).
- Two errors per source (Okyay et al., eq. 9-10): the *actual* error ``a``,
  the true position error (``x`` for a noise source, ``x_d - x`` for the
  reference), and the *control* error ``e``, what the controller sees
  (``F_x (x + n_x)``, or ``x_d - y_m``). Sensor noise reaches ``a`` through
  ``T`` and ``e`` through ``S``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from nanotune.design.controller import DiscreteController
from nanotune.errors import ModelError
from nanotune.noise.locations import LOCATIONS
from nanotune.plant.statespace import (
    StateSpace,
    delay_states,
    freqresp,
    freqresp_matrices,
    zoh_matrices,
    zoh_with_delay,
)

DOMAINS = ("hybrid", "discrete", "continuous")


@dataclass(frozen=True)
class SampledPlant:
    """A plant ``u -> [x, i]`` (or ``u -> x``) with its hold, filters and sampler.

    Attributes
    ----------
    plant : StateSpace
        Plant, input ``u`` (V), outputs ``[x (m), i (A)]`` or ``[x (m)]``;
        continuous, or discrete when ``plant.Ts`` is set.
    Ts : float
        Sample time in s.
    filter_hz : tuple
        Cut-off frequencies in Hz of the first-order anti-aliasing filters
        per output; ``None`` for no filter.
    domain : str
        ``hybrid``, ``discrete`` or ``continuous`` (see module docstring).
    delay_s : float
        Input delay of the plant in s.
    state_outputs : bool
        The plant's states are measured as well (exactly, at the sampling
        instants, after the measured outputs): the inputs of a state feedback
        (``kind: lqr``). A controller with fewer inputs uses the first ones.
    """

    plant: StateSpace
    Ts: float
    filter_hz: tuple
    domain: str = "hybrid"
    delay_s: float = 0.0
    state_outputs: bool = False

    def __post_init__(self) -> None:
        if len(self.filter_hz) != self.plant.C.shape[0]:
            raise ModelError(f"{len(self.filter_hz)} filters for {self.plant.C.shape[0]} plant outputs")
        if self.domain not in DOMAINS:
            raise ModelError(f"unknown domain {self.domain!r}")
        if self.plant.Ts is not None:
            if abs(self.plant.Ts - self.Ts) > 1e-12 * self.Ts:
                raise ModelError(f"the plant's Ts ({self.plant.Ts} s) differs from sampling.Ts ({self.Ts} s)")
            if any(fc is not None for fc in self.filter_hz):
                raise ModelError("a discrete plant already contains its filters: give none")
            if self.domain == "continuous":
                raise ModelError("a discrete plant cannot be analysed in the continuous domain")

    @property
    def ny(self) -> int:
        """Number of measured outputs."""
        return self.plant.C.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of signals a controller may use: the measured outputs, then the states if measured."""
        return self.ny + (self.plant.n if self.state_outputs else 0)

    def _state_rows(self, n_total: int) -> tuple[np.ndarray, np.ndarray]:
        """Output rows ``[I_n, 0]`` measuring the plant's states in a model with ``n_total`` states."""
        n = self.plant.n if self.state_outputs else 0
        return np.eye(n, n_total), np.zeros((n, 1))

    @property
    def continuous(self) -> bool:
        """Whether the loop is analysed in continuous time."""
        return self.domain == "continuous"

    def filters(self, f_hz: np.ndarray) -> np.ndarray:
        """Anti-aliasing filter responses, shape ``(nf, ny)`` (1)."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        cols = [np.ones_like(s) if fc is None else 1.0 / (1.0 + s / (2 * np.pi * fc)) for fc in self.filter_hz]
        return np.stack(cols, axis=1)

    def augmented(self) -> StateSpace:
        """Continuous plant with the filter states; outputs ``[x, y_meas...]``."""
        P = self.plant
        if P.Ts is not None:
            raise ModelError("a discrete plant has no continuous augmentation")
        n, ny = P.n, self.ny
        nf = sum(fc is not None for fc in self.filter_hz)
        A = np.zeros((n + nf, n + nf))
        A[:n, :n] = P.A
        B = np.vstack([P.B, np.zeros((nf, 1))])
        C = np.zeros((1 + ny, n + nf))
        D = np.zeros((1 + ny, 1))
        Cs, Ds = self._state_rows(n + nf)
        C[0, :n] = P.C[0]
        D[0] = P.D[0]
        j = n
        for row, fc in enumerate(self.filter_hz):
            if fc is None:
                C[1 + row, :n] = P.C[row]
                D[1 + row] = P.D[row]
            else:
                wc = 2 * np.pi * fc
                A[j, :n] = wc * P.C[row]
                B[j] += wc * P.D[row]
                A[j, j] = -wc
                C[1 + row, j] = 1.0
                j += 1
        return StateSpace(A, B, np.vstack([C, Cs]), np.vstack([D, Ds]))

    def discrete(self) -> StateSpace:
        """The sampled plant (ZOH, filters, delay states) with outputs ``[x, y_meas...]``.

        In the continuous domain, the continuous augmented plant (``Ts = None``). Computed once.
        """
        return self._discrete

    @functools.cached_property
    def _discrete(self) -> StateSpace:
        P = self.plant
        if P.Ts is not None:
            Cs, Ds = self._state_rows(P.n)
            C = np.vstack([P.C[:1], P.C, Cs])
            D = np.vstack([P.D[:1], P.D, Ds])
            if self.delay_s:
                ell = int(round(self.delay_s / self.Ts))
                if abs(ell * self.Ts - self.delay_s) > 1e-9 * self.Ts:
                    raise ModelError("the delay of a discrete plant must be a whole number of samples")
                return delay_states(StateSpace(P.A, P.B, C, D, self.Ts), ell)
            return StateSpace(P.A, P.B, C, D, self.Ts)
        aug = self.augmented()
        if self.continuous:
            if self.delay_s:
                raise ModelError("an input delay is not supported in the continuous domain (use hybrid)")
            return aug
        if aug.D.any():
            raise ModelError("a sampled plant must be strictly proper")
        if self.delay_s:
            Phi, Gam, ell = zoh_with_delay(aug.A, aug.B, self.Ts, self.delay_s)
            C = np.hstack([aug.C, np.zeros((aug.C.shape[0], ell))])
            return StateSpace(Phi, Gam, C, aug.D, self.Ts)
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
        w = 2 * np.pi * f_hz
        P = self.plant
        G = freqresp(P, f_hz)[:, :, 0]
        F = self.filters(f_hz)
        if self.state_outputs:
            # the states' responses, unfiltered
            G = np.hstack([G, freqresp(StateSpace(P.A, P.B, np.eye(P.n), np.zeros((P.n, 1)), P.Ts), f_hz)[:, :, 0]])
            F = np.hstack([F, np.ones((F.shape[0], P.n))])
        if self.delay_s:
            G = G * np.exp(-1j * w * self.delay_s)[:, None]
        if self.plant.Ts is not None:
            Px, Pm = G[:, 0], G
        elif self.domain == "hybrid":
            wT = w * self.Ts
            zoh = np.where(wT > 0, (1 - np.exp(-1j * wT)) / (1j * np.where(wT > 0, wT, 1.0)), 1.0)
            Px = G[:, 0] * zoh
            # the loop closes through the samples: the exact ZOH-discretised measurement path (with its
            # aliases), not the continuous one at the same frequency
            d = self.discrete()
            Pm = freqresp_matrices(d.A, d.B, d.C[1:], d.D[1:], np.exp(1j * wT))[:, :, 0]
        elif self.domain == "continuous":
            Px, Pm = G[:, 0], F * G
        else:
            d = self.discrete()
            z = np.exp(1j * w * self.Ts)
            H = freqresp_matrices(d.A, d.B, d.C, d.D, z)[:, :, 0]
            Px, Pm = H[:, 0], H[:, 1:]
        return PlantResponse(f_hz, G, F, Px, Pm, self.ny)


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
    n_meas : int or None
        Measured outputs among the columns (the rest are measured states); all when ``None``.
    """

    f_hz: np.ndarray
    G: np.ndarray
    F: np.ndarray
    Px: np.ndarray
    Pm: np.ndarray
    n_meas: int | None = None

    @functools.cached_property
    def entries(self) -> dict:
        """:func:`source_entries` of this response (computed once)."""
        return source_entries(self)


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
        Error sensitivity of each noise location to the *actual* error:
        position per unit of the source (1 for output disturbance, position
        sensor and reference, m/A for the current sensor, m/V for the input
        voltage).
    sens_control : dict
        The same to the *control* error (what the controller sees).
    """

    f_hz: np.ndarray
    T: np.ndarray
    S: np.ndarray
    loop: np.ndarray
    sens: dict
    sens_control: dict = None


def source_entries(pr: PlantResponse) -> dict:
    """How each noise location enters the loop: ``{location: (a, b)}``.

    A source enters the measurements as ``a`` (shape ``(nf, ny)``) and the position as ``b``:
    ``u = G_uy . a / (1 - G_uy . P_m)``, ``x = P_x u + b``, ``y_meas = P_m0 u + a_0``. The
    reference is not among them (it enters through ``G_ur``).
    """
    Fx = pr.F[:, 0]
    ny = pr.G.shape[1]
    on_x = np.stack([Fx] + [np.zeros_like(Fx)] * (ny - 1), 1)
    zero = np.zeros_like(Fx)
    entries = {
        "output_disturbance": (on_x, 1.0),
        "position_sensor": (on_x, zero),
        "input_voltage": (pr.F * pr.G, pr.G[:, 0]),
    }
    if (pr.n_meas or ny) > 1:
        entries["current_sensor"] = (np.stack([zero, pr.F[:, 1]] + [zero] * (ny - 2), 1), zero)
    return entries


def padded_inputs(G_uy: np.ndarray, pr: PlantResponse) -> np.ndarray:
    """``G_uy`` with a zero column for every measured signal the controller does not use (it uses the first ones)."""
    extra = pr.Pm.shape[1] - G_uy.shape[1]
    if extra <= 0:
        return G_uy
    return np.hstack([G_uy, np.zeros((G_uy.shape[0], extra), dtype=G_uy.dtype)])


def close_loop(pr: PlantResponse, G_uy: np.ndarray, G_ur: np.ndarray, locations: tuple | None = None,
               control: bool = True) -> ClosedLoop:
    """Close the loop of Fig. 4 for every frequency at once.

    Parameters
    ----------
    pr : PlantResponse
        Plant paths.
    G_uy : numpy.ndarray
        Controller from measurements, shape ``(nf, ny)`` (V/m, V/A).
    G_ur : numpy.ndarray
        Controller from the reference, shape ``(nf,)`` (V/m).
    locations : tuple of str, optional
        Only these locations' sensitivities (``S`` and ``T`` always); all by default.
    control : bool
        Also the control-error sensitivities.

    Returns
    -------
    ClosedLoop
        T, S, loop gain and the error sensitivities of the locations.
    """
    G_uy = padded_inputs(G_uy, pr)
    Lp = np.einsum("fi,fi->f", G_uy, pr.Pm)
    delta = 1.0 - Lp
    T = pr.Px * G_ur / delta
    gx = pr.Px / delta
    gm = pr.Pm[:, 0] / delta
    sens, ctrl_err = {}, {}
    want = set(locations) | {"output_disturbance"} if locations is not None else set(LOCATIONS)
    for loc, (a, b) in pr.entries.items():
        if loc not in want:
            continue
        ua = np.einsum("fi,fi->f", G_uy, a)
        sens[loc] = gx * ua + b
        if control:
            ctrl_err[loc] = gm * ua + a[:, 0]
    sens["reference"] = 1.0 - T
    if control:
        ctrl_err["reference"] = 1.0 - gm * G_ur
    S = sens["output_disturbance"]
    return ClosedLoop(pr.f_hz, T, S, -Lp, sens, ctrl_err)


def closed_loop_poles(sp: SampledPlant, ctrl: DiscreteController, plant_d: StateSpace | None = None) -> np.ndarray:
    """Poles of the sampled closed loop (ZOH plant with filters, discrete controller).

    Parameters
    ----------
    sp : SampledPlant
        The plant with hold and filters.
    ctrl : DiscreteController
        The controller (continuous, ``Ts = None``, in the continuous domain).
    plant_d : StateSpace, optional
        Precomputed ``sp.discrete()``.

    Returns
    -------
    numpy.ndarray
        Closed-loop eigenvalues: in the z-plane (stable iff all ``|z| < 1``), or
        in the s-plane for the continuous domain (stable iff all ``Re s < 0``).
    """
    return np.linalg.eigvals(closed_loop_matrix(sp, ctrl, plant_d))


def closed_loop_matrix(sp: SampledPlant, ctrl: DiscreteController, plant_d: StateSpace | None = None) -> np.ndarray:
    """State matrix of the sampled closed loop, states ``[plant (with filters and delays), controller]``.

    ``[[A_p + B_p D_y C_m, B_p C], [B_y C_m, A + B_y D_m C]]`` with the plant's measured outputs
    ``C_m, D_m``; arguments as :func:`closed_loop_poles`.
    """
    d = plant_d if plant_d is not None else sp.discrete()
    if (ctrl.Ts is None) != (d.Ts is None):
        raise ModelError("a continuous controller needs the continuous domain, a sampled one a sampled domain")
    nu = ctrl.By.shape[1]
    Cm, Dm = d.C[1:1 + nu], d.D[1:1 + nu]
    if np.any(Dm) and np.any(ctrl.Dy):
        raise ModelError("algebraic loop: plant and controller both have feedthrough")
    return np.block([
        [d.A + d.B @ ctrl.Dy @ Cm, d.B @ ctrl.C],
        [ctrl.By @ Cm, ctrl.A + ctrl.By @ Dm @ ctrl.C],
    ])


def stability_radius(poles: np.ndarray, Ts: float, continuous: bool) -> float:
    """Largest closed-loop pole magnitude in the z-plane (1); below 1 iff stable.

    Continuous poles are mapped by ``z = exp(s Ts)`` so that one number serves both.
    """
    if poles.size == 0:
        return 0.0
    if continuous:
        return float(np.exp(np.max(poles.real) * Ts))
    return float(np.max(np.abs(poles)))
