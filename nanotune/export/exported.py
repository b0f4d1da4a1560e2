"""The exported controller: ``controller.json`` contents, second-order sections, ``.mat``, python-control objects.

The controller is ``x[k+1] = A x[k] + B w[k]``, ``u[k] = C x[k] + D w[k]`` with ``w = [r, y...]``:
``r`` the position reference (m) and ``y`` the measurements as the controller uses them
(``x_meas`` in m and ``i_meas`` in A for the VCA stage; ``x_meas`` for single-loop plants),
valid while ``|u| < u_limit``. At the limit the applied value ``sat(u)`` replaces ``u`` in the
state update through ``Bu``: ``x[k+1] = A x + B w + Bu (sat(u) - u)`` -- exactly what
``nanotune simulate`` does. For ``lqg_i`` and ``cascade_kf`` ``Bu`` is the estimator's input
matrix (anti-windup through the estimator); for a controller with integrators (PID, PI, cascade,
an integrating transfer function) ``Bu`` is the observer-form back-calculation of
:func:`nanotune.design.controller.with_anti_windup`; ``controller.json`` ``anti_windup`` says which.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import numpy as np
import scipy.io

from nanotune.analysis.rc_loop import composite
from nanotune.design.controller import DiscreteController
from nanotune.design.loopshape import describe_block
from nanotune.design.repetitive import RepetitivePlugin
from nanotune.errors import DesignError
from nanotune.export.realization import Realization, well_conditioned
from nanotune.plant.statespace import ss_zpk

MEASUREMENTS = (("x_meas", "m"), ("i_meas", "A"))


def c_identifier(name: str) -> str:
    """A C identifier from a controller key (other characters become ``_``; a leading digit gets ``c_``)."""
    ident = re.sub(r"\W", "_", name, flags=re.ASCII)
    return f"c_{ident}" if not ident or ident[0].isdigit() else ident


@dataclass(frozen=True)
class ExportedController:
    """A controller ready for a real-time target.

    Attributes
    ----------
    name : str
        Controller key in the config.
    kind : str
        Controller kind.
    Ts : float
        Sample time in s.
    inputs, input_units : tuple of str
        ``r`` then the measurements, with units.
    u_limit : float or None
        ``|u|`` limit (the plant's ``V_s``), ``None`` for none.
    realization : Realization
        The exported matrices.
    sos : dict or None
        For single-measurement controllers: ``{"r": sos, "y": sos}`` (scipy's layout, rows
        ``[b0, b1, b2, 1, a1, a2]``) of ``u/r`` and ``u/y``.
    repetitive : dict or None
        A repetitive plug-in in front of the law above: ``n_delay`` (samples), ``allpass`` (the
        Thiran coefficient), ``q`` and ``r`` (:class:`Realization` of ``Q`` and ``R``), ``period_s``,
        ``delta_s``; the realisation and ``sos`` are then those of the base law.
    c_name : str
        The C identifier, when the export chose one (unique among the exported controllers).
    anti_windup : str or dict
        How the state runs at the limit: ``"estimator"`` (``Bu`` is the estimator's input matrix),
        the observer-form back-calculation of :func:`nanotune.design.controller.with_anti_windup`
        (``method``, ``T_t_s``, ``moved_poles``, ``to``), or ``"none"`` (no integrator to wind up).
    feedforward : dict or None
        The feedforward from the setpoint's derivatives: ``gains`` (``k_0 ... k_4`` on ``r``, its velocity,
        acceleration, jerk and snap) and its model response ``A``, ``B``, ``C`` (the sampled plant, outputs
        the position then the measurements): the feedback runs on ``r - x_ff`` and ``y - y_ff``.
    blocks : list of dict or None
        A loop-shaping controller's blocks as its config writes them (``controller.json`` ``blocks``, which
        ``kind: loop_shaping`` with ``file:`` reads back) and, per block, its frequency, zeros and poles
        in Hz and its discretisation (``block_details``); ``sos`` are then the blocks' own sections.
    """

    name: str
    kind: str
    Ts: float
    inputs: tuple
    input_units: tuple
    u_limit: float | None
    realization: Realization
    sos: dict | None
    repetitive: dict | None = None
    c_name: str = ""
    anti_windup: object = "none"
    blocks: list | None = None
    block_details: list | None = None
    feedforward: dict | None = None

    @property
    def ident(self) -> str:
        """The C identifier of its functions and types (``c_name``, else from the name: other characters ``_``)."""
        return self.c_name or c_identifier(self.name)

    @property
    def nx(self) -> int:
        """Number of states."""
        return self.realization.A.shape[0]

    @property
    def ny(self) -> int:
        """Number of measurements."""
        return len(self.inputs) - 1

    def to_json(self) -> dict:
        """The ``controller.json`` document (keys are an interface)."""
        r = self.realization
        out = {"name": self.name, "kind": self.kind, "Ts": self.Ts, "inputs": list(self.inputs),
               "outputs": ["u"], "input_units": list(self.input_units), "output_units": ["V"],
               "law": "x[k+1] = A x[k] + B w[k] + Bu (sat(u[k]) - u[k]); u[k] = C x[k] + D w[k]; "
                      "w = [r, y...]; sat clips at +-u_limit",
               "A": r.A, "B": r.B, "C": r.C, "D": r.D, "Bu": r.Bu[:, 0], "u_limit": self.u_limit,
               "realization": r.kind, "condition_number": r.condition_number, "anti_windup": self.anti_windup}
        if self.sos is not None:
            out["sos"] = self.sos
        if self.feedforward is not None:
            ff = self.feedforward
            out["feedforward"] = {
                "law": "d = [r, v, a, j, s] of the setpoint; u_ff = gains . d; x_ff = C[0] z, y_ff = C[1:] z; "
                       "z <- A z + B u_ff; the law above runs on r - x_ff, y - y_ff and adds u_ff before sat",
                "gains": dict(zip(("position", "velocity", "acceleration", "jerk", "snap"), ff["gains"], strict=True)),
                "A": ff["A"], "B": ff["B"], "C": ff["C"]}
        if self.blocks is not None:
            out["blocks"] = self.blocks
            out["block_details"] = self.block_details
        if self.repetitive is not None:
            rc = self.repetitive
            out["repetitive"] = {
                "law": "eps = r - y[0]; y_d = (1 - a^2) x_a + a m[k-N0]; x_a <- -a x_a + m[k-N0]; "
                       "m[k] = eps + Q y_d; w = R y_d; the law above runs on r = eps + w, y = 0",
                "n_delay": rc["n_delay"], "allpass": rc["allpass"], "period_s": rc["period_s"],
                "delta_s": rc["delta_s"],
                **{k: {"A": rc[k].A, "B": rc[k].B, "C": rc[k].C, "D": rc[k].D} for k in ("q", "r")}}
        return out

    def write_mat(self, path) -> None:
        """``controller.mat`` (scipy.io) with ``A``, ``B``, ``C``, ``D``, ``Bu``, ``Ts``, ``u_limit`` for MATLAB/Simulink."""
        r = self.realization
        data = {"A": r.A, "B": r.B, "C": r.C, "D": r.D, "Bu": r.Bu, "Ts": self.Ts,
                "u_limit": np.inf if self.u_limit is None else self.u_limit,
                "inputs": np.array(self.inputs, dtype=object)}
        if self.sos is not None:  # u/r and u/y as MATLAB's sos matrices (rows [b0 b1 b2 1 a1 a2])
            data.update({"sos_r": np.array(self.sos["r"]), "sos_y": np.array(self.sos["y"])})
        if self.repetitive is not None:
            rc = self.repetitive
            data.update({"rc_n_delay": rc["n_delay"], "rc_allpass": rc["allpass"], "rc_period_s": rc["period_s"],
                         **{f"rc_{k}_{m}": getattr(rc[k], m) for k in ("q", "r") for m in "ABCD"}})
        scipy.io.savemat(path, data)


def _sos(A, B, C, D) -> np.ndarray:
    import scipy.signal  # here: its import takes 2 s, and only the second-order sections need it

    z, p, k = ss_zpk(A, B, C, D)
    return scipy.signal.zpk2sos(z[np.isfinite(z)], p, k)


def with_feedforward(exp: ExportedController, gains: dict[int, float], plant_d) -> ExportedController:
    """The export with a feedforward: gains by derivative order and the sampled plant as its model response.

    Parameters
    ----------
    exp : ExportedController
        The controller.
    gains : dict
        Derivative order (0 position ... 4 snap) -> gain (input unit per position unit per s^order).
    plant_d : StateSpace
        The sampled plant with its filters, outputs ``[x, y_meas...]``.

    Returns
    -------
    ExportedController
        With :attr:`ExportedController.feedforward` set.
    """
    if exp.repetitive is not None:
        raise DesignError("a feedforward beside a repetitive plug-in is not exported (its reference is periodic)")
    g = [float(gains.get(m, 0.0)) for m in range(5)]
    ny = exp.ny
    return dataclasses.replace(exp, feedforward={"gains": g, "A": np.asarray(plant_d.A, dtype=float),
                                                 "B": np.asarray(plant_d.B[:, 0], dtype=float),
                                                 "C": np.asarray(plant_d.C[:1 + ny], dtype=float)})


def export_controller(name: str, ctrl: DiscreteController, u_limit: float | None) -> ExportedController:
    """The exported form of a designed discrete controller.

    Parameters
    ----------
    name : str
        Controller key.
    ctrl : DiscreteController
        A sampled controller (``Ts`` set).
    u_limit : float or None
        ``|u|`` limit in V.

    Returns
    -------
    ExportedController
        Well-conditioned realisation and, for one measurement, second-order sections.
    """
    if ctrl.Ts is None:
        raise DesignError("only a sampled controller can be exported")
    ny = ctrl.By.shape[1]
    B = np.hstack([ctrl.Br, ctrl.By])
    D = np.hstack([ctrl.Dr, ctrl.Dy])
    real = well_conditioned(ctrl.A, B, ctrl.C, D, ctrl.Bu)
    sos, blocks, details = None, None, None
    shape = ctrl.info.get("loop_shape")
    if shape is not None:  # a loop shape: its blocks' own sections (u = C (r - y))
        rows = shape.sos()
        neg = rows.copy()
        neg[0, :3] *= -1.0
        sos = {"r": rows.tolist(), "y": neg.tolist()}  # u/y of the position measurement
        blocks = [block_spec(d) for d in shape.defs]
        details = [describe_block(d, shape.Ts) for d in shape.defs]
    elif ny == 1:
        sos = {"r": _sos(ctrl.A, ctrl.Br, ctrl.C, ctrl.Dr).tolist(), "y": _sos(ctrl.A, ctrl.By, ctrl.C, ctrl.Dy).tolist()}
    rc = None
    if ctrl.plugin is not None:
        p = ctrl.plugin
        none = np.zeros((0, 1))
        rc = {"n_delay": p.n_delay, "allpass": p.allpass, "period_s": p.period_s, "delta_s": p.delta_s,
              **{k: well_conditioned(m[0], m[1], m[2], m[3], none if m[0].shape[0] == 0 else
                                     np.zeros((m[0].shape[0], 1))) for k, m in (("q", p.q_ss), ("r", p.r_ss))}}
    n_meas = int(ctrl.info.get("n_measured", ny))  # a state feedback's further inputs are the plant's states
    names = tuple(ctrl.info.get("state_names") or ())
    meas = MEASUREMENTS[:n_meas] + tuple(_name_and_unit(names[k] if k < len(names) else f"x{k + 1}")
                                         for k in range(ny - n_meas))
    aw = ctrl.info.get("anti_windup") or ("estimator" if np.any(ctrl.Bu) else "none")
    return ExportedController(name, ctrl.kind, float(ctrl.Ts), ("r", *(m[0] for m in meas)),
                              ("m", *(m[1] for m in meas)), u_limit, real, sos, rc, anti_windup=aw, blocks=blocks,
                              block_details=details)


def block_spec(d) -> dict:
    """A loop shape's block as a config writes it (``type``, its parameters, ``method``, ``prewarp_hz``)."""
    out = {"type": d.type, **{k: float(v) for k, v in d.values.items()}, "method": d.method,
           "prewarp_hz": d.prewarp if isinstance(d.prewarp, str) else float(d.prewarp)}
    if d.type == "low_pass":
        out["order"] = int(d.order)
    if d.type == "transfer_function":
        out.update(num=[float(c) for c in d.num], den=[float(c) for c in d.den])
    return out


def _name_and_unit(state: str) -> tuple[str, str]:
    """``("x", "m")`` of a state named ``"x [m]"`` (the plant's own names, as ``describe`` lists them)."""
    if "[" in state and state.rstrip().endswith("]"):
        name, unit = state.split("[", 1)
        return name.strip() or state, unit.rstrip()[:-1].strip() or "state unit"
    return state.strip(), "state unit"


def as_discrete_controller(exp: ExportedController, dtype=np.float64) -> DiscreteController:
    """The exported realisation with its coefficients rounded as the C code stores them.

    In single precision the C code stores ``A - I`` (incremental form), in double ``A``.
    """
    r = exp.realization
    A, B, C, D, Bu = _rounded(r, dtype)
    plugin = None
    if exp.repetitive is not None:  # the repetitive block as the C code stores it
        rc = exp.repetitive
        qs, rs = (_rounded(rc[k], dtype)[:4] for k in ("q", "r"))
        a = float(np.asarray(rc["allpass"], dtype=dtype))
        plugin = RepetitivePlugin(rc["period_s"], rc["delta_s"], (), (), exp.Ts, qs, rs, rc["n_delay"], a)
    return DiscreteController(A, B[:, 1:], B[:, :1], C, D[:, 1:], D[:, :1], Bu, exp.Ts, exp.kind, plugin=plugin)


def _rounded(r: Realization, dtype) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D, Bu)`` rounded to ``dtype`` (``A - I`` in single precision, as the C code stores it)."""
    n = r.A.shape[0]
    B, C, D, Bu = (np.asarray(m, dtype=dtype).astype(float) for m in (r.B, r.C, r.D, r.Bu))
    if np.dtype(dtype) == np.float32:
        A = np.eye(n) + (r.A - np.eye(n)).astype(np.float32).astype(float)
    else:
        A = np.asarray(r.A, dtype=dtype).astype(float)
    return A, B, C, D, Bu


def control_statespace(exp: ExportedController):
    """The exported controller as a python-control ``StateSpace`` (``dt = Ts``, named inputs and output).

    Parameters
    ----------
    exp : ExportedController
        The controller.

    Returns
    -------
    control.StateSpace
        Inputs ``r``, ``x_meas`` (and ``i_meas``), output ``u``.
    """
    import control

    if exp.repetitive is not None:  # one state-space law with the plug-in's delay states
        c = composite(as_discrete_controller(exp))
        return control.ss(c.A, np.hstack([c.Br, c.By]), c.C, np.hstack([c.Dr, c.Dy]), exp.Ts,
                          inputs=list(exp.inputs), outputs=["u"], name=exp.name)
    r = exp.realization
    return control.ss(r.A, r.B, r.C, r.D, exp.Ts, inputs=list(exp.inputs), outputs=["u"], name=exp.name)
