"""What a plant is: its states in order (the order of the LQG weights), inputs, outputs, poles, zeros, DC gains."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from nanotune.plant.statespace import StateSpace, ss_zpk

ZERO_RANGE = 1e3


def unit_of(name: str) -> str:
    """The unit of a state or signal named ``"x [m]"`` (or ``"u[k-1] [V: a description]"``)."""
    if "[" not in name or not name.rstrip().endswith("]"):
        return "state unit"
    return name[name.rindex("[", 0, name.rindex("]")) + 1:name.rindex("]")].split(":")[0].strip()


@dataclass(frozen=True)
class Root:
    """A pole or zero: its value (1/s, or z for a discrete plant), frequency (Hz) and damping (1)."""

    value: complex
    f_hz: float
    zeta: float


@dataclass(frozen=True)
class PlantDescription:
    """A plant's structure.

    Attributes
    ----------
    states, inputs, outputs : tuple of str
        Names with units, in order (the states in the order ``q`` and ``qn`` weigh them).
    poles : tuple of Root
        Open-loop poles (one of each conjugate pair).
    zeros : tuple of tuple of Root
        Zeros of each output's transfer from the input.
    dc_gains : tuple of float
        Steady-state gain of each output per input unit (``inf`` with a pole at the origin).
    discrete : bool
        Whether the plant is given in ``z``.
    """

    states: tuple
    inputs: tuple
    outputs: tuple
    poles: tuple
    zeros: tuple
    dc_gains: tuple
    discrete: bool

    def weights(self, ny: int) -> list[tuple[str, str, str]]:
        """``(key, what it weighs, unit)`` for every entry of ``q``, ``qn`` and ``rn`` of an ``lqg_i``."""
        out = [(f"q[{i}]", f"state {s}", f"1/({unit_of(s)})^2 per 1/V^2 of R") for i, s in enumerate(self.states)]
        out.append((f"q[{len(self.states)}]", "integrator z_I = int (x_d - x) dt [m s]", "1/(m s)^2 per 1/V^2 of R"))
        out += [(f"qn[{i}]", f"process noise on {s}", f"({unit_of(s)})^2/s") for i, s in enumerate(self.states)]
        meas = ("x_meas [m]", "i_meas [A]")[:ny]
        out += [(f"rn[{i}]", f"measurement noise on {m}", f"{unit_of(m)}^2 s") for i, m in enumerate(meas)]
        return out


def _roots(r: np.ndarray, Ts: float | None) -> tuple:
    out = []
    for v in sorted(np.asarray(r, dtype=complex), key=lambda v: (abs(v), v.imag)):
        if v.imag < -1e-12 * max(abs(v), 1.0):
            continue
        s = np.log(v) / Ts if Ts is not None and v != 0 else v
        w = abs(s)
        out.append(Root(complex(v), float(w / (2 * np.pi)), float(-s.real / w) if w > 0 else 1.0))
    return tuple(out)


def describe(plant: StateSpace) -> PlantDescription:
    """The description of a plant model.

    Parameters
    ----------
    plant : StateSpace
        The model (continuous or discrete).

    Returns
    -------
    PlantDescription
        States, ports, poles, zeros and DC gains.
    """
    n = plant.n
    states = plant.states or tuple(f"s{i} [state of the section realisation]" for i in range(n))
    inputs = plant.inputs or ("u [input unit]",)
    outputs = plant.outputs or tuple(f"y{i}" for i in range(plant.C.shape[0]))
    zeros, dc = [], []
    poles = np.linalg.eigvals(plant.A)
    # zeros more than 1e3 times faster than the fastest pole are numerical images of zeros at infinity
    far = ZERO_RANGE * max(float(np.max(np.abs(poles))) if poles.size else 1.0, 1.0)
    for k in range(plant.C.shape[0]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            z, _, _ = ss_zpk(plant.A, plant.B[:, :1], plant.C[k:k + 1], plant.D[k:k + 1, :1])
        z = np.asarray(z)
        z = z[np.isfinite(z)]
        zeros.append(_roots(z if plant.Ts is not None else z[np.abs(z) <= far], plant.Ts))
        M = (np.eye(n) - plant.A) if plant.Ts is not None else -plant.A
        try:
            if np.linalg.cond(M) > 1e14:
                raise np.linalg.LinAlgError
            dc.append(float((plant.C[k] @ np.linalg.solve(M, plant.B[:, 0])) + plant.D[k, 0]))
        except np.linalg.LinAlgError:
            dc.append(float("inf"))
    return PlantDescription(states, inputs, outputs, _roots(poles, plant.Ts), tuple(zeros),
                            tuple(dc), plant.Ts is not None)
