"""The switched-amplifier + voice-coil-actuator + flexure model (Pechgraber et al., Sec. II).

The state-space model (paper eq. 4-9) is *derived in code from the circuit
equations*, not copied from the printed matrices: the printed entry
``A22[1, 0] = R'_L/(C'(R'_C+R'_s))`` is an extraction error; Kirchhoff at the
filter node gives ``R'_s/(C'(R'_C+R'_s))`` (see the module tests).

States ``[x_dot, x, i_L', u_c', u_cs', dPhi_e/dt, Phi_e]`` (m/s, m, A, V, V,
Wb/s, Wb); input ``u_pwm`` (V); outputs ``[x, i_vca]`` (m, A).

Circuit (one-sided equivalent, Fig. 2)::

    L' di_L/dt  = u - R'_L i_L - u_n
    C' du_c/dt  = (u_n - u_c)/R'_C
    C'_s du_cs/dt = (u_n - u_cs)/R'_s
    u_n = (R'_C R'_s (i_L - i_vca) + R'_s u_c + R'_C u_cs)/(R'_C + R'_s)
    u_n = R_vca i_vca + N dPhi/dt + k_m x_dot                (2b, 3b)
    N i_vca = G dPhi_e/dt + R_m Phi,   Phi = Phi_e + G dPhi_e/dt / R_p   (2a, 2c)
    m x_ddot = k_m i_vca - k x - d x_dot                      (3a)

The ``constant_inductance`` variant replaces the magnetic network by a
constant ``L_vca = N^2/R_m`` (states ``[x_dot, x, i_L', u_c', u_cs', i_vca]``),
the comparison model of the paper's Fig. 7.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from nanotune.errors import ModelError
from nanotune.plant.statespace import StateSpace

STATES = ("x_dot [m/s]", "x [m]", "i_L [A]", "u_c [V]", "u_cs [V]", "dPhi_e/dt [Wb/s]", "Phi_e [Wb]")


@dataclass(frozen=True)
class VcaParameters:
    """Equivalent one-sided parameters of the amplifier + VCA stage (SI units).

    Attributes
    ----------
    L, R_L : float
        Output-filter inductance ``L' = 2 L1`` (H) and its series resistance (Ohm).
    C, R_C : float
        Output-filter capacitance ``C' = C1/2`` (F) and its series resistance (Ohm).
    C_s, R_s : float
        Snubber capacitance ``C'_s = C_s1/2`` (F) and resistance ``R'_s = R_s1`` (Ohm).
    R_vca : float
        Coil copper resistance (Ohm).
    G : float
        Magnetic "inductance" of the eddy currents (1/Ohm).
    N : float
        Coil windings (1).
    R_p, R_m : float
        Parallel and main reluctance (1/H).
    k_m : float
        Motor constant (N/A = V s/m).
    m : float
        Mover mass (kg).
    k : float
        Flexure stiffness (N/m).
    d : float
        Damping (N s/m).
    V_s : float
        Supply voltage (V), the saturation of ``u_pwm``.
    """

    L: float
    R_L: float
    C: float
    R_C: float
    C_s: float
    R_s: float
    R_vca: float
    G: float
    N: float
    R_p: float
    R_m: float
    k_m: float
    m: float
    k: float
    d: float
    V_s: float

    def replace(self, **changes: float) -> VcaParameters:
        """Return a copy with some parameters changed (same units)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return VcaParameters(**values)


#: per-side value -> one-sided equivalent by series connection: L' = 2 L1, R'_L = 2 R_L1, C' = C1/2,
#: R'_C = 2 R_C1, C'_s = C_s1/2, R'_s = R_s1 (the paper gives L', C', C'_s, R'_s; the parasitic
#: resistances follow from the series connection of the two sides)
SERIES_FACTOR = {"L1": 2.0, "R_L1": 2.0, "C1": 0.5, "R_C1": 2.0, "C_s1": 0.5, "R_s1": 1.0}
#: per-side output-filter component -> the name of its one-sided equivalent
PER_SIDE_EQUIVALENT = {"L1": "L_eq", "R_L1": "R_L_eq", "C1": "C_eq", "R_C1": "R_C_eq", "C_s1": "C_s_eq",
                       "R_s1": "R_s_eq"}
OTHER = ("R_vca", "G", "N", "R_p", "R_m", "k_m", "m", "k", "d", "V_s")
#: the value of a parameter a model does not use (the output filter of a linear amplifier, G and R_p of the
#: constant-inductance model): positive, so that the parameter set stays valid, and never read
UNUSED = 1.0


def equivalent_parameters(values: dict) -> VcaParameters:
    """One-sided equivalent parameters from per-side or equivalent values.

    Parameters
    ----------
    values : dict
        ``L1`` or ``L_eq``, ... (one of each pair of :data:`PER_SIDE_EQUIVALENT`) and the VCA and
        mechanical parameters, SI units.

    Returns
    -------
    VcaParameters
        Per-side values converted by :data:`SERIES_FACTOR`; the rest unchanged.
    """
    eq = {}
    for side, name in PER_SIDE_EQUIVALENT.items():
        v = values.get(name)
        if v is None and values.get(side) is None:
            eq[name[:-3]] = UNUSED  # a linear amplifier has no output filter
        else:
            eq[name[:-3]] = float(v) if v is not None else float(values[side]) * SERIES_FACTOR[side]
    rest = {k: float(values[k]) if values.get(k) is not None else UNUSED for k in OTHER}
    if values.get("L_vca") is not None:  # constant inductance given directly: N = 1, R_m = 1/L_vca
        rest["N"], rest["R_m"] = 1.0, 1.0 / float(values["L_vca"])
    return VcaParameters(**eq, **rest)


def vca_plant(values: dict, model: str = "eddy_current", amplifier: str = "switched") -> StateSpace:
    """The VCA stage of given parameters (see :func:`vca_stage`; ``amplifier: linear`` drops the filter).

    Parameters
    ----------
    values : dict
        Per-side or equivalent parameters, SI units (:func:`equivalent_parameters`).
    model : {"eddy_current", "constant_inductance", "vca_only"}
        The magnetic model.
    amplifier : {"switched", "linear"}
        ``linear``: the coil driven directly by the amplifier voltage (no filter states).

    Returns
    -------
    StateSpace
        Input ``u_pwm`` (V); outputs ``[x (m), i_vca (A)]``.
    """
    p = equivalent_parameters(values)
    if amplifier == "linear":
        _check(p)
        return _vca_only(p) if model in ("eddy_current", "vca_only") else _const_l_linear(p)
    return vca_stage(p, model)


def _check(p: VcaParameters) -> None:
    for f in fields(p):
        v = getattr(p, f.name)
        if not np.isfinite(v) or v <= 0:
            raise ModelError(f"vca_stage parameter {f.name} must be positive and finite (got {v})")


def vca_stage(p: VcaParameters, model: str = "eddy_current") -> StateSpace:
    """Build the continuous state-space model of the VCA stage.

    Parameters
    ----------
    p : VcaParameters
        Equivalent one-sided parameters (SI units).
    model : {"eddy_current", "constant_inductance", "vca_only"}
        ``eddy_current`` is the 7-state model of the paper (eq. 4-9);
        ``constant_inductance`` the 6-state comparison model with
        ``L_vca = N^2 / R_m``; ``vca_only`` the voltage-driven VCA with its
        eddy-current magnetics and the mechanics but without the amplifier's
        output filter (4 states ``[x_dot, x, dPhi_e/dt, Phi_e]``, input the
        coil voltage), for a plain coil-impedance measurement.

    Returns
    -------
    StateSpace
        Input ``u_pwm`` (V); outputs ``[x (m), i_vca (A)]``.
    """
    _check(p)
    if model == "eddy_current":
        return _eddy(p)
    if model == "constant_inductance":
        return _const_l(p)
    if model == "vca_only":
        return _vca_only(p)
    raise ModelError(f"unknown vca model {model!r} (expected eddy_current, constant_inductance or vca_only)")


def _node_voltage(p: VcaParameters, n: int, iL: int, uc: int, ucs: int, i_vca: np.ndarray) -> np.ndarray:
    """Row vector of the filter-node voltage ``u_n`` as a function of the states."""
    rs = p.R_C + p.R_s
    u_n = np.zeros(n)
    u_n[iL] += p.R_C * p.R_s / rs
    u_n -= p.R_C * p.R_s / rs * i_vca
    u_n[uc] += p.R_s / rs
    u_n[ucs] += p.R_C / rs
    return u_n


def _filter_rows(p: VcaParameters, A: np.ndarray, b: np.ndarray, u_n: np.ndarray) -> None:
    """Fill the rows of the LC output filter and snubber (states 2, 3, 4)."""
    A[2] = -u_n / p.L
    A[2, 2] -= p.R_L / p.L
    b[2, 0] = 1.0 / p.L
    A[3] = u_n / (p.R_C * p.C)
    A[3, 3] -= 1.0 / (p.R_C * p.C)
    A[4] = u_n / (p.R_s * p.C_s)
    A[4, 4] -= 1.0 / (p.R_s * p.C_s)


def _current_row(p: VcaParameters, n: int, iw: int, iphi: int) -> np.ndarray:
    """``i_vca`` as a row of the states ``dPhi_e/dt`` (index ``iw``) and ``Phi_e`` (``iphi``), eq. (2a), (2c)."""
    c_i = np.zeros(n)
    c_i[iw] = p.G * (p.R_m + p.R_p) / (p.N * p.R_p)
    c_i[iphi] = p.R_m / p.N
    return c_i


def _mechanics_rows(p: VcaParameters, A: np.ndarray, c_i: np.ndarray) -> None:
    """``m x'' = k_m i_vca - k x - d x'`` (3a) in rows 0 (velocity) and 1 (position)."""
    A[0] = p.k_m * c_i / p.m
    A[0, 0] -= p.d / p.m
    A[0, 1] -= p.k / p.m
    A[1, 0] = 1.0


def _magnetic_rows(p: VcaParameters, A: np.ndarray, drive: np.ndarray, c_i: np.ndarray, iw: int, iphi: int) -> float:
    """Rows of the eddy-current flux: ``u = R_vca i + N (w + G w'/R_p) + k_m v`` (2b, 3b) solved for ``w'``.

    ``drive`` is the row of the coil voltage in the states; returns the factor
    ``R_p/(N G)`` by which an input voltage enters ``w'``.
    """
    g = p.R_p / (p.N * p.G)
    A[iw] = g * (drive - p.R_vca * c_i)
    A[iw, iw] -= g * p.N
    A[iw, 0] -= g * p.k_m
    A[iphi, iw] = 1.0
    return g


def _eddy(p: VcaParameters) -> StateSpace:
    n = 7
    c_i = _current_row(p, n, 5, 6)
    u_n = _node_voltage(p, n, 2, 3, 4, c_i)
    A = np.zeros((n, n))
    b = np.zeros((n, 1))
    _mechanics_rows(p, A, c_i)
    _filter_rows(p, A, b, u_n)
    _magnetic_rows(p, A, u_n, c_i, 5, 6)
    C = np.zeros((2, n))
    C[0, 1] = 1.0
    C[1] = c_i
    return StateSpace(A, b, C, np.zeros((2, 1)), None, STATES, ("u_pwm [V]",), ("x [m]", "i_vca [A]"))


def _const_l(p: VcaParameters) -> StateSpace:
    n = 6
    L_vca = p.N**2 / p.R_m
    c_i = np.zeros(n)
    c_i[5] = 1.0
    u_n = _node_voltage(p, n, 2, 3, 4, c_i)
    A = np.zeros((n, n))
    b = np.zeros((n, 1))
    _mechanics_rows(p, A, c_i)
    _filter_rows(p, A, b, u_n)
    # L_vca di/dt = u_n - R_vca i - k_m v
    A[5] = u_n / L_vca
    A[5, 5] -= p.R_vca / L_vca
    A[5, 0] -= p.k_m / L_vca
    C = np.zeros((2, n))
    C[0, 1] = 1.0
    C[1, 5] = 1.0
    states = STATES[:5] + ("i_vca [A]",)
    return StateSpace(A, b, C, np.zeros((2, 1)), None, states, ("u_pwm [V]",), ("x [m]", "i_vca [A]"))


def _vca_only(p: VcaParameters) -> StateSpace:
    n = 4
    c_i = _current_row(p, n, 2, 3)
    A = np.zeros((n, n))
    b = np.zeros((n, 1))
    _mechanics_rows(p, A, c_i)
    b[2, 0] = _magnetic_rows(p, A, np.zeros(n), c_i, 2, 3)
    C = np.zeros((2, n))
    C[0, 1] = 1.0
    C[1] = c_i
    states = (STATES[0], STATES[1], STATES[5], STATES[6])
    return StateSpace(A, b, C, np.zeros((2, 1)), None, states, ("u_vca [V]",), ("x [m]", "i_vca [A]"))


def _const_l_linear(p: VcaParameters) -> StateSpace:
    """The coil with constant inductance driven directly by a linear amplifier: states ``[x_dot, x, i_vca]``."""
    L_vca = p.N**2 / p.R_m
    A = np.zeros((3, 3))
    b = np.zeros((3, 1))
    c_i = np.array([0.0, 0.0, 1.0])
    _mechanics_rows(p, A, c_i)
    A[2, 2] = -p.R_vca / L_vca
    A[2, 0] = -p.k_m / L_vca
    b[2, 0] = 1.0 / L_vca
    C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return StateSpace(A, b, C, np.zeros((2, 1)), None, (STATES[0], STATES[1], "i_vca [A]"), ("u_vca [V]",),
                      ("x [m]", "i_vca [A]"))


def steady_state_eq10(p: VcaParameters) -> tuple[np.ndarray, float]:
    """Closed-form steady state of paper eq. (10a), (10b).

    Parameters
    ----------
    p : VcaParameters
        Plant parameters.

    Returns
    -------
    X : numpy.ndarray
        State per metre of set-point (eq. 10a).
    U : float
        Voltage per metre of set-point (eq. 10b), V/m.
    """
    r = p.k / p.k_m
    X = np.array([0.0, 1.0, r, p.R_vca * r, p.R_vca * r, 0.0, p.N * r / p.R_m])
    U = r * (p.R_L + p.R_vca)
    return X, U
