"""The kind registry above the numerical core (:mod:`.registry`), its entries and what every layer above asks of it.

:func:`build_plant` and :func:`build_controller` build any registered kind; the traits of a
kind (:func:`controller_kind`) replace tests on the kind elsewhere; :func:`plant_parameters`,
:func:`plant_with_values` and :func:`draw_plants` vary a plant for robustness checks;
:func:`noise_sources` turns the config's noise specs into PSD models.
"""

from __future__ import annotations

import numpy as np

from nanotune.config.base import param_value
from nanotune.design.controller import with_anti_windup
from nanotune.errors import DesignError, NanotuneError
from nanotune.kinds import controller_kinds as _controllers  # noqa: F401 - registers the controller kinds
from nanotune.kinds import plant_kinds as _plants  # noqa: F401 - registers the plant kinds
from nanotune.kinds.controller_kinds import lqg_weights, repetitive_design
from nanotune.kinds.noise_sources import noise_sources, psd_model, psd_points
from nanotune.kinds.registry import (
    ControllerKind,
    PlantKind,
    controller_kind,
    plant_kind,
    register_controller_kind,
    register_plant_kind,
    registered_controller_kinds,
)
from nanotune.plant import perturb
from nanotune.plant.statespace import StateSpace


def build_plant(spec) -> StateSpace:
    """The model of a plant spec (any registered kind).

    Parameters
    ----------
    spec : PlantSpec
        Plant spec.

    Returns
    -------
    StateSpace
        Input ``u`` (V), outputs ``[x (m), i (A)]`` or ``[x (m)]``; discrete when the spec gives ``Ts``.
    """
    return plant_kind(spec).build(spec)


def build_controller(spec, plant: StateSpace, Ts: float, continuous: bool = False):
    """Design the controller a spec describes, for a plant, and check that it is finite.

    A numerical failure inside a design (an overflow of a huge parameter, a singular matrix, a
    non-finite result) is a :class:`~nanotune.errors.DesignError` naming it, never a traceback.

    Parameters
    ----------
    spec : ControllerSpec
        Controller spec (any registered kind).
    plant : StateSpace
        Plant, input ``u`` (V), outputs ``[x (m), i (A)]`` or ``[x (m)]``.
    Ts : float
        Sample time in s.
    continuous : bool
        Design for the continuous domain (a continuous ``C(s)``; not for sampled-only kinds).

    Returns
    -------
    DiscreteController
        The sampled (or continuous) controller.

    Raises
    ------
    DesignError
        If a design check fails.
    """
    kind = controller_kind(spec)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            ctrl = kind.build(spec, plant, Ts, continuous)
    except NanotuneError:
        raise
    except (ValueError, OverflowError, FloatingPointError, np.linalg.LinAlgError, ZeroDivisionError) as exc:
        raise DesignError(f"{spec.kind}: the design failed numerically ({' '.join(str(exc).split())}): a parameter "
                          "is out of any usable range") from None
    mats = (ctrl.A, ctrl.By, ctrl.Br, ctrl.C, ctrl.Dy, ctrl.Dr, ctrl.Bu)
    if not all(np.all(np.isfinite(m)) for m in mats):
        raise DesignError(f"{spec.kind}: the designed controller is not finite (a parameter overflows; check the "
                          "magnitudes of its gains and filter coefficients)")
    if not continuous:
        ctrl = with_anti_windup(ctrl, tracking_time(spec, Ts))
    return ctrl


def tracking_time(spec, Ts: float) -> float:
    """The anti-windup tracking time ``T_t`` (s) of a controller (:func:`nanotune.design.controller.with_anti_windup`).

    Astrom and Hagglund's rule for a PID, ``T_t = sqrt(T_i T_d)`` (``T_t = T_i`` without a
    derivative), ``T_i = k_p/k_i``, ``T_d = k_d/k_p``; 20 samples where there is no such gain (a pure
    integral controller, a transfer function); never below two samples.
    """
    def gain(k):
        v = getattr(spec, k, None)
        return float(param_value(v)) if v is not None else 0.0

    own = controller_kind(spec).tracking_time
    if own is not None:
        return float(max(own(spec, Ts), 2 * Ts))
    kp, ki, kd = gain("k_p"), gain("k_i"), gain("k_d")
    if kp > 0 and ki > 0:
        Ti = kp / ki
        T = np.sqrt(Ti * kd / kp) if kd > 0 else Ti
    else:
        T = 20 * Ts
    return float(max(T, 2 * Ts))


def missing_dependency(spec) -> str | None:
    """Why a controller cannot be designed on this installation (an optional extra is missing), else ``None``."""
    return controller_kind(spec).missing()


def plant_parameters(spec) -> dict:
    """The parameters of a plant that a robustness check varies, name -> nominal value (SI, Hz, 1)."""
    return plant_kind(spec).parameters(spec)


def plant_with_values(spec, values: dict):
    """The plant spec with some of its varied parameters changed (:func:`plant_parameters` names them)."""
    return plant_kind(spec).with_values(spec, values)


def draw_plants(spec, names: list[str], spread: float, samples: int, seed: int) -> list[dict]:
    """Parameter sets drawn uniformly within ``+-spread`` of nominal (seeded; :func:`nanotune.plant.perturb.draw`)."""
    return perturb.draw(plant_parameters(spec), names, spread, samples, seed)


__all__ = ["ControllerKind", "PlantKind", "build_controller", "build_plant", "controller_kind",
           "draw_plants", "lqg_weights", "missing_dependency", "noise_sources", "plant_kind",
           "plant_parameters", "plant_with_values", "psd_model", "psd_points", "register_controller_kind",
           "register_plant_kind", "registered_controller_kinds", "repetitive_design"]
