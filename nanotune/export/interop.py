"""python-control interoperability: the sampled plant as a ``StateSpace``, a plant config from any LTI object."""

from __future__ import annotations

import numpy as np

from nanotune.pipeline.system import System


def plant_statespace(system: System):
    """The plant seen by the sampled controller as a python-control ``StateSpace``.

    Parameters
    ----------
    system : System
        The analysed system (a sampled domain).

    Returns
    -------
    control.StateSpace
        ZOH-discretised plant with its anti-aliasing filters and delay states, ``dt = Ts``; input
        ``u`` (V), outputs ``x`` (the true position, m) and the measurements ``x_meas`` (m) and,
        for the VCA stage, ``i_meas`` (A).
    """
    import control

    d = system.plant_d
    outs = ["x", "x_meas", "i_meas"][: 1 + system.sampled.ny]
    outs += [f"state{k}" for k in range(d.C.shape[0] - len(outs))]  # measured states (a state feedback)
    return control.ss(d.A, d.B, d.C, d.D, d.Ts if d.Ts is not None else 0, inputs=["u"], outputs=outs,
                      name="plant")


def plant_config(lti, V_s: float | None = None) -> dict:
    """A ``plant`` config mapping (``kind: state_space``) from a python-control LTI object.

    Parameters
    ----------
    lti : control.LTI
        A single-input plant (``StateSpace`` or ``TransferFunction``); output 0 the position in m,
        an optional output 1 the actuator current in A. Discrete when ``dt`` is set.
    V_s : float, optional
        Actuator limit in V.

    Returns
    -------
    dict
        ``{"kind": "state_space", "A", "B", "C", "D"[, "Ts"][, "V_s"]}``, ready for a config's ``plant``.
    """
    import control

    ss = control.ss(lti)
    if ss.ninputs != 1 or ss.noutputs not in (1, 2):
        raise ValueError(f"expected one input and one or two outputs (got {ss.ninputs} and {ss.noutputs})")
    out = {"kind": "state_space", **{k: np.asarray(getattr(ss, k), dtype=float).tolist() for k in "ABCD"}}
    if ss.dt not in (0, None, True):
        out["Ts"] = float(ss.dt)
    if V_s is not None:
        out["V_s"] = float(V_s)
    return out
