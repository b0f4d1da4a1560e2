"""Build a :class:`~nanotune.design.controller.DiscreteController` from its spec."""

from __future__ import annotations

import numpy as np

from nanotune.config.schema import (
    CascadeKfSpec,
    CascadeSpec,
    DampingPiSpec,
    LeadLagSpec,
    LqgISpec,
    LqgSpec,
    LqrSpec,
    MixsynSpec,
    PidSpec,
    TransferFunctionControllerSpec,
    param_value,
)
from nanotune.design.cascade import current_controller_tf, design_cascade, discretize_tf, pid_tf
from nanotune.design.controller import DiscreteController, estimator_matrices
from nanotune.design.hinf import HINF_EXTRA, design_mixsyn, hinf_available
from nanotune.design.lqgi import LqgIDesigner, design_lqg_i
from nanotune.design.siso import build_siso
from nanotune.design.statefb import design_lqg, design_lqr
from nanotune.errors import DesignError, NanotuneError
from nanotune.plant.statespace import StateSpace


def lqg_weights(spec: LqgISpec) -> dict:
    """Numeric LQG+I weights ``{"q", "R", "qn", "rn"}`` of a spec (continuous-time)."""
    return {
        "q": np.array([param_value(w) for w in spec.q]),
        "R": param_value(spec.R),
        "qn": np.array([param_value(w) for w in spec.qn]),
        "rn": np.array([param_value(w) for w in spec.rn]),
    }


def missing_dependency(spec) -> str | None:
    """Why a controller cannot be designed on this installation (an optional extra is missing), else ``None``."""
    if isinstance(spec, MixsynSpec) and not hinf_available():
        return HINF_EXTRA
    return None


def build_controller(spec, plant: StateSpace, Ts: float, continuous: bool = False) -> DiscreteController:
    """Design the controller a spec describes, for a plant, and check that it is finite.

    A numerical failure inside a design (an overflow of a huge parameter, a singular matrix, a
    non-finite result) is a :class:`~nanotune.errors.DesignError` naming it, never a traceback.

    Parameters
    ----------
    spec : ControllerSpec
        Controller spec (any kind).
    plant : StateSpace
        Continuous plant, input ``u`` (V), outputs ``[x (m), i (A)]``.
    Ts : float
        Sample time in s.
    continuous : bool
        Design for the continuous domain (a continuous ``C(s)``; not for
        Kalman-filter based kinds).

    Returns
    -------
    DiscreteController
        The sampled (or continuous) controller.

    Raises
    ------
    DesignError
        If a design check fails.
    """
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            ctrl = _design(spec, plant, Ts, continuous)
    except NanotuneError:
        raise
    except (ValueError, OverflowError, FloatingPointError, np.linalg.LinAlgError, ZeroDivisionError) as exc:
        raise DesignError(f"{spec.kind}: the design failed numerically ({' '.join(str(exc).split())}): a parameter "
                          "is out of any usable range") from None
    mats = (ctrl.A, ctrl.By, ctrl.Br, ctrl.C, ctrl.Dy, ctrl.Dr, ctrl.Bu)
    if not all(np.all(np.isfinite(m)) for m in mats):
        raise DesignError(f"{spec.kind}: the designed controller is not finite (a parameter overflows; check the "
                          "magnitudes of its gains and filter coefficients)")
    return ctrl


def _design(spec, plant: StateSpace, Ts: float, continuous: bool) -> DiscreteController:
    """The kind's design (:func:`build_controller` checks it)."""
    ny = plant.C.shape[0]
    if isinstance(spec, (PidSpec, LeadLagSpec, DampingPiSpec, TransferFunctionControllerSpec)):
        return build_siso(spec, ny, None if continuous else Ts)
    if isinstance(spec, MixsynSpec):
        return design_mixsyn(spec, plant, ny, None if continuous else Ts)
    if isinstance(spec, (LqrSpec, LqgSpec)):
        if continuous:
            raise DesignError(f"{spec.kind} is a sampled design: use domain hybrid or discrete")
        return design_lqr(spec, plant, Ts) if isinstance(spec, LqrSpec) else design_lqg(spec, plant, Ts)
    if continuous and isinstance(spec, (LqgISpec, CascadeKfSpec)):
        raise DesignError(f"{spec.kind} is a sampled design (Kalman filter): use domain hybrid or discrete")
    if plant.Ts is not None and isinstance(spec, (LqgISpec, CascadeKfSpec)):
        raise DesignError(f"{spec.kind} needs a continuous plant model (its weights are continuous-time)")
    if isinstance(spec, LqgISpec):
        w = lqg_weights(spec)
        return design_lqg_i(plant, w["q"], w["R"], w["qn"], w["rn"], Ts, spec.estimator)
    if isinstance(spec, (CascadeSpec, CascadeKfSpec)):
        cs, ps, ds = spec.current, spec.position, spec.discretization
        notch = cs.notch
        cur = current_controller_tf(cs.k_i, cs.T_i, notch.omega_n if notch else None,
                                    notch.D if notch else 0.0, notch.xi if notch else 0.0)
        pos = pid_tf(ps.k_p, ps.k_i, ps.k_d, ps.T_t)
        Tsd = None if continuous else Ts
        cur_d = discretize_tf(*cur, Tsd, ds.method, ds.prewarp_hz)
        pos_d = discretize_tf(*pos, Tsd, ds.method, ds.prewarp_hz)
        info = {"current_tf": {"num": cur[0].tolist(), "den": cur[1].tolist()},
                "position_tf": {"num": pos[0].tolist(), "den": pos[1].tolist()},
                "discretization": ds.method}
        if isinstance(spec, CascadeSpec):
            return design_cascade(cur_d, pos_d, Tsd, plant.C.shape[0], kind="cascade", info=info)
        model = LqgIDesigner(plant, Ts)  # its Kalman model (with an input delay, the delayed inputs as states)
        kf = model.kalman(np.array(spec.kalman.qn), np.array(spec.kalman.rn))
        est = estimator_matrices(model.Phi, model.Gam, model.C, kf, spec.kalman.estimator)
        info.update({"L": kf.L, "M": kf.M, "kf_residual": kf.residual, "kf_rho": kf.rho,
                     "estimator": spec.kalman.estimator})
        return design_cascade(cur_d, pos_d, Ts, plant.C.shape[0], estimator=est,
                              C_current=model.C[1:2], kind="cascade_kf", info=info)
    raise DesignError(f"unsupported controller spec {type(spec).__name__}")
