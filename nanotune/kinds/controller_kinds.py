"""The controller kinds: each spec translated into its core design function's arguments, and its traits.

Every builder has the signature ``build(spec, plant, Ts, continuous) -> DiscreteController``
(:class:`~nanotune.kinds.registry.ControllerKind`); the registry checks the result
(:func:`nanotune.kinds.build_controller`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from nanotune.config.base import RootError
from nanotune.config.schema import (
    CascadeKfSpec,
    CascadeSpec,
    DampingPiSpec,
    LeadLagSpec,
    LoopShapingSpec,
    LqgISpec,
    LqgSpec,
    LqrSpec,
    MixsynSpec,
    PidSpec,
    StateSpaceControllerSpec,
    TransferFunctionControllerSpec,
    WeightShapeSpec,
    WeightTfSpec,
    param_value,
)
from nanotune.design.cascade import current_controller_tf, design_cascade, discretize_ss, discretize_tf, pid_tf
from nanotune.design.controller import DiscreteController, estimator_matrices
from nanotune.design.hinf import HINF_EXTRA, MixsynDesign, design_mixsyn, hinf_available, shape_weight
from nanotune.design.loopshape import BlockDef, LoopShape
from nanotune.design.lqgi import LqgIDesigner, design_lqg_i
from nanotune.design.repetitive import RepetitiveDesign, UncertaintyWeight, build_plugin
from nanotune.design.shapegrad import derivatives
from nanotune.design.siso import damping_pi_tf, lead_lag_tf, siso_controller, siso_design, with_plugin
from nanotune.design.statefb import KalmanWeights, LqrWeights, design_lqg, design_lqr
from nanotune.errors import DesignError
from nanotune.kinds.registry import ControllerKind, register_controller_kind
from nanotune.plant.realize import roots_array
from nanotune.plant.statespace import StateSpace


def lqg_weights(spec: LqgISpec) -> dict:
    """Numeric LQG+I weights ``{"q", "R", "qn", "rn"}`` of a spec (continuous-time)."""
    return {
        "q": np.array([param_value(w) for w in spec.q]),
        "R": param_value(spec.R),
        "qn": np.array([param_value(w) for w in spec.qn]),
        "rn": np.array([param_value(w) for w in spec.rn]),
    }


def _lengths(name: str, checks: tuple, n: int) -> None:
    """Each ``(key, vector, wanted, why)`` of a controller's weights has its length (a ``RootError`` if not)."""
    if n == 0:  # a measured plant: no state vectors (a model-based kind on it is refused by the kind registry)
        return
    for key, vec, want, why in checks:
        if len(vec) != want:
            raise RootError(f"controllers.{name}.{key}", f"expected {want} values {why} (got {len(vec)})")


def _lqg_i_check(name: str, spec: LqgISpec, cfg) -> None:
    n, ny = cfg.plant.n_states, cfg.plant.n_outputs
    states = f"for a {n}-state plant"
    _lengths(name, (("q", spec.q, n + 1, states + " plus the integrator"), ("qn", spec.qn, n, states),
                    ("rn", spec.rn, ny, f"(one per measured output of the plant, {ny})")), n)


def _cascade_kf_check(name: str, spec: CascadeKfSpec, cfg) -> None:
    n, ny = cfg.plant.n_states, cfg.plant.n_outputs
    _lengths(name, (("kalman.qn", spec.kalman.qn, n, f"for a {n}-state plant"),
                    ("kalman.rn", spec.kalman.rn, ny, f"(one per measured output of the plant, {ny})")), n)


# ---------------------------------------------------------------- LQG+I, cascade

def _lqg_i(spec: LqgISpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    w = lqg_weights(spec)
    return design_lqg_i(plant, w["q"], w["R"], w["qn"], w["rn"], Ts, spec.estimator)


def _cascade_parts(spec, Ts: float | None) -> tuple:
    """The discretised current and position controllers of a cascade and their report."""
    cs, ps, ds = spec.current, spec.position, spec.discretization
    notch = cs.notch
    cur = current_controller_tf(cs.k_i, cs.T_i, notch.omega_n if notch else None,
                                notch.D if notch else 0.0, notch.xi if notch else 0.0)
    pos = pid_tf(ps.k_p, ps.k_i, ps.k_d, ps.T_t)
    info = {"current_tf": {"num": cur[0].tolist(), "den": cur[1].tolist()},
            "position_tf": {"num": pos[0].tolist(), "den": pos[1].tolist()}, "discretization": ds.method}
    return discretize_tf(*cur, Ts, ds.method, ds.prewarp_hz), discretize_tf(*pos, Ts, ds.method, ds.prewarp_hz), info


def _cascade(spec: CascadeSpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    Tsd = None if continuous else Ts
    cur_d, pos_d, info = _cascade_parts(spec, Tsd)
    return design_cascade(cur_d, pos_d, Tsd, plant.C.shape[0], kind="cascade", info=info)


def _cascade_kf(spec: CascadeKfSpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    cur_d, pos_d, info = _cascade_parts(spec, Ts)
    model = LqgIDesigner(plant, Ts)  # its Kalman model (with an input delay, the delayed inputs as states)
    kf = model.kalman(np.array(spec.kalman.qn), np.array(spec.kalman.rn))
    est = estimator_matrices(model.Phi, model.Gam, model.C, kf, spec.kalman.estimator)
    info.update({"L": kf.L, "M": kf.M, "kf_residual": kf.residual, "kf_rho": kf.rho,
                 "estimator": spec.kalman.estimator})
    return design_cascade(cur_d, pos_d, Ts, plant.C.shape[0], estimator=est, C_current=model.C[1:2],
                          kind="cascade_kf", info=info)


# ---------------------------------------------------------------- single loops

def repetitive_design(rc) -> RepetitiveDesign | None:
    """The core form of a ``repetitive`` block (``None`` without one)."""
    if rc is None:
        return None
    unc = rc.uncertainty
    w_g = None
    if unc is not None:
        w_g = UncertaintyWeight(tuple(tuple(r) for r in unc.table) if unc.table is not None else None,
                                (tuple(unc.tf.num), tuple(unc.tf.den)) if unc.tf is not None else None)
    return RepetitiveDesign(rc.period, rc.q.order, rc.q.cutoff_hz, rc.w_t.order, param_value(rc.w_t.cutoff_hz),
                            param_value(rc.w_t.k_t), None if rc.delta_s == "auto" else float(rc.delta_s),
                            rc.reference.shape, rc.reference.smooth, w_g)


def _pid_tf(spec: PidSpec) -> tuple[np.ndarray, np.ndarray]:
    v = param_value
    if v(spec.T_f) <= 0:
        raise DesignError("pid needs T_f > 0")
    return pid_tf(v(spec.k_p), v(spec.k_i), v(spec.k_d), v(spec.T_f))


def _lead_lag_tf(spec: LeadLagSpec) -> tuple[np.ndarray, np.ndarray]:
    v = param_value
    lead = (v(spec.lead.T), v(spec.lead.D)) if spec.lead else None
    lag = (v(spec.lag.T), v(spec.lag.D)) if spec.lag else None
    if lead and not 0 < lead[1] < 1:
        raise DesignError(f"a lead section needs 0 < D < 1 (got {lead[1]})")
    if lag and not lag[1] > 1:
        raise DesignError(f"a lag section needs D > 1 (got {lag[1]})")
    if any(s and s[0] <= 0 for s in (lead, lag)):
        raise DesignError("lead/lag time constants must be positive")
    return lead_lag_tf(v(spec.K_p), lead, lag)


def _damping_pi_tf(spec: DampingPiSpec) -> tuple[np.ndarray, np.ndarray]:
    v = param_value
    if v(spec.cutoff_hz) <= 0:
        raise DesignError("damping_pi needs cutoff_hz > 0")
    return damping_pi_tf(v(spec.k_p), v(spec.k_i), v(spec.cutoff_hz))


def _given_tf(spec: TransferFunctionControllerSpec) -> tuple[np.ndarray, np.ndarray]:
    if spec.num is not None:
        return np.array(spec.num, dtype=float), np.array(spec.den, dtype=float)
    z, p = roots_array(spec.zeros), roots_array(spec.poles)
    g = spec.gain if spec.gain is not None else 1.0
    return g * np.real(np.poly(z)) if z.size else np.array([g]), np.real(np.poly(p))


def _siso(tf):
    """The builder of a single-loop kind whose ``C`` is ``tf(spec) -> (num, den)`` (in ``z`` when ``spec.Ts`` is set)."""
    def build(spec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
        Tsd = None if continuous else Ts
        num, den = tf(spec)
        z_domain = getattr(spec, "Ts", None) is not None
        if z_domain and Tsd is not None and abs(spec.Ts - Tsd) > 1e-12 * Tsd:
            raise DesignError(f"the controller's Ts ({spec.Ts} s) differs from sampling.Ts ({Tsd} s)")
        d = spec.discretization
        ctrl = siso_design(num, den, plant.C.shape[0], Tsd, spec.kind, d.method, d.prewarp_hz, z_domain)
        rc = repetitive_design(getattr(spec, "repetitive", None))
        return with_plugin(ctrl, build_plugin(rc, Tsd) if rc is not None else None)
    return build


def _matrix(rows, shape: tuple) -> np.ndarray:
    return np.array(rows, dtype=float).reshape(shape) if rows else np.zeros(shape)


def _given_ss(spec: StateSpaceControllerSpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    n, m = len(spec.A), len(spec.D[0])
    A, B, C, D = _matrix(spec.A, (n, n)), _matrix(spec.B, (n, m)), _matrix(spec.C, (1, n)), _matrix(spec.D, (1, m))
    Tsd = None if continuous else Ts
    if spec.Ts is not None:
        if Tsd is None:
            raise DesignError("a given discrete controller (Ts) cannot be analysed in the continuous domain")
        if abs(spec.Ts - Tsd) > 1e-12 * Tsd:
            raise DesignError(f"the controller's Ts ({spec.Ts} s) differs from sampling.Ts ({Tsd} s)")
    elif n and Tsd is not None:
        A, B, C, D = discretize_ss((A, B, C, D), Tsd, spec.discretization.method, spec.discretization.prewarp_hz)
    ny = plant.C.shape[0]
    info = {"given": "state_space", "inputs": spec.inputs}
    if spec.inputs == "error":
        ctrl = siso_controller((A, B, C, D), ny, spec.kind, Tsd, info)
    else:
        k = m - 1
        if k > ny:
            raise DesignError(f"the controller takes {k} measurements, the plant has {ny} output(s)")
        pad = np.zeros((n, ny - k)), np.zeros((1, ny - k))
        ctrl = DiscreteController(A, np.hstack([B[:, 1:], pad[0]]), B[:, :1], C, np.hstack([D[:, 1:], pad[1]]),
                                  D[:, :1], np.zeros((n, 1)), Tsd, spec.kind, info)
    if spec.Bu is not None:
        ctrl = dataclasses.replace(ctrl, Bu=np.array(spec.Bu, dtype=float).reshape(n, 1))
    return ctrl


# ---------------------------------------------------------------- loop shaping

#: the keys of a block spec that are not its tunable parameters
_BLOCK_OPTIONS = ("type", "method", "prewarp_hz", "order", "num", "den")


def block_defs(spec: LoopShapingSpec) -> tuple[BlockDef, ...]:
    """The core form of a ``loop_shaping`` spec's blocks (values of ``{value, ...}`` parameters, methods filled in)."""
    out = []
    for b in spec.blocks:
        vals = {k: param_value(getattr(b, k)) for k in type(b).model_fields
                if k not in _BLOCK_OPTIONS and getattr(b, k) is not None}
        out.append(BlockDef(b.type, vals, getattr(b, "order", 2), b.method or spec.discretization.method,
                            b.prewarp_hz, tuple(getattr(b, "num", ())), tuple(getattr(b, "den", ()))))
    return tuple(out)


def _loop_shaping(spec: LoopShapingSpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    Tsd = None if continuous else Ts
    shape = LoopShape(block_defs(spec), Tsd)  # kept: export writes its sections, describe its blocks
    return siso_controller(shape.realization(), plant.C.shape[0], spec.kind, Tsd, {"loop_shape": shape})


def _block_path(name: str, n: int) -> tuple[int, str]:
    head, i, key = (name.split(".") + ["", ""])[:3]
    if head != "blocks" or not i.isdigit() or int(i) >= n or not key:
        raise DesignError(f"{name} is not a block parameter (blocks.N.NAME)")
    return int(i), key


def _loop_shaping_gradient(spec: LoopShapingSpec, names, f_hz, Ts) -> list[np.ndarray]:
    """``dC/dv`` of a loop-shaping controller for each ``blocks.N.NAME`` of ``names`` (exact; :mod:`.loopshape`)."""
    defs = block_defs(spec)
    return derivatives(defs, Ts, f_hz, [_block_path(n, len(defs)) for n in names])


def _pid_tracking(spec, Ts: float) -> float:
    """Astrom and Hagglund's tracking time ``sqrt(T_i T_d)``, s (``T_i = k_p/k_i``, ``T_d = k_d/k_p``).

    ``T_i`` without a derivative; 20 samples without a proportional and an integral gain (pure integral).
    """
    kp, ki = param_value(spec.k_p), param_value(spec.k_i)
    kd = param_value(getattr(spec, "k_d", 0.0))
    if kp > 0 and ki > 0:
        Ti = kp / ki
        return float(np.sqrt(Ti * kd / kp) if kd > 0 else Ti)
    return 20 * Ts


def _loop_shaping_tracking(spec: LoopShapingSpec, Ts: float) -> float:
    """The anti-windup tracking time: the first integrator's ``1/(2 pi f_i)`` (its ``T_i``), else 20 samples."""
    for d in block_defs(spec):
        if d.type == "integrator":
            return 1.0 / (2 * np.pi * d.values["f_hz"])
    return 20 * Ts


# ---------------------------------------------------------------- state space, H-infinity

def _array(w) -> np.ndarray:
    """A diagonal (numbers or ``{value, ...}``) or a full matrix of a spec as an array."""
    if w and isinstance(w[0], tuple):
        return np.array(w, dtype=float)
    return np.array([param_value(v) for v in w], dtype=float)


def lqr_weights(spec) -> LqrWeights:
    """The core form of an ``lqr``/``lqg`` spec's LQR."""
    return LqrWeights(_array(spec.Q), param_value(spec.R), None if spec.N is None else np.array(spec.N, dtype=float),
                      None if spec.integrator is None else param_value(spec.integrator), spec.precompensator,
                      spec.model.order, spec.weights)


def _lqr(spec: LqrSpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    return design_lqr(lqr_weights(spec), plant, Ts)


def _lqg(spec: LqgSpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    V = spec.V if isinstance(spec.V, tuple) else (spec.V,)
    kw = KalmanWeights(_array(spec.W), np.array([param_value(v) for v in V]),
                       None if spec.G is None else np.array(spec.G, dtype=float),
                       None if spec.noise_cross is None else np.array(spec.noise_cross, dtype=float), spec.estimator)
    return design_lqg(lqr_weights(spec), kw, plant, Ts)


def weight_tf(w) -> tuple[np.ndarray, np.ndarray]:
    """A weight spec (shape, transfer function or constant) as ``(num, den)`` in s."""
    if isinstance(w, WeightShapeSpec):
        return shape_weight(w.dc_gain_db, w.hf_gain_db, w.crossover_rad_s)
    if isinstance(w, WeightTfSpec):
        return np.array(w.num, dtype=float), np.array(w.den, dtype=float)
    return np.array([float(w)]), np.array([1.0])


def mixsyn_design(spec: MixsynSpec) -> MixsynDesign:
    """The core form of a ``mixsyn`` spec."""
    w1 = weight_tf(spec.W1)
    w3 = (w1[1], w1[0]) if spec.W3 == "inverse_W1" else weight_tf(spec.W3) if spec.W3 is not None else None
    return MixsynDesign(w1, weight_tf(spec.W2) if spec.W2 is not None else None, w3, spec.synthesis,
                        spec.gamma_tolerance, spec.order, spec.model.order, spec.discretization.method,
                        spec.discretization.prewarp_hz)


def _mixsyn(spec: MixsynSpec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    ctrl = design_mixsyn(mixsyn_design(spec), plant, plant.C.shape[0], None if continuous else Ts)
    rc = repetitive_design(spec.repetitive)
    Tsd = None if continuous else Ts
    return with_plugin(ctrl, build_plugin(rc, Tsd) if rc is not None else None)


for _entry in (
    ControllerKind("lqg_i", LqgISpec, _lqg_i, sampled_only=True, needs_model=True, needs_continuous_model=True,
                   tuning="lqg_weights", check=_lqg_i_check),
    ControllerKind("cascade", CascadeSpec, _cascade, needs_current=True),
    ControllerKind("cascade_kf", CascadeKfSpec, _cascade_kf, sampled_only=True, needs_model=True,
                   needs_continuous_model=True, needs_current=True, check=_cascade_kf_check),
    ControllerKind("pid", PidSpec, _siso(_pid_tf), tracking_time=_pid_tracking),
    ControllerKind("lead_lag", LeadLagSpec, _siso(_lead_lag_tf)),
    ControllerKind("damping_pi", DampingPiSpec, _siso(_damping_pi_tf), tracking_time=_pid_tracking,
                   measurement_filter_hz=lambda spec: param_value(spec.cutoff_hz)),
    ControllerKind("transfer_function", TransferFunctionControllerSpec, _siso(_given_tf)),
    ControllerKind("state_space", StateSpaceControllerSpec, _given_ss),
    ControllerKind("lqr", LqrSpec, _lqr, sampled_only=True, measures_states=True, needs_model=True,
                   state_weights=True),
    ControllerKind("lqg", LqgSpec, _lqg, sampled_only=True, needs_model=True, state_weights=True),
    ControllerKind("loop_shaping", LoopShapingSpec, _loop_shaping, gradient=_loop_shaping_gradient,
                   tracking_time=_loop_shaping_tracking),
    ControllerKind("mixsyn", MixsynSpec, _mixsyn, needs_model=True,
                   missing=lambda: None if hinf_available() else HINF_EXTRA),
):
    register_controller_kind(_entry)
