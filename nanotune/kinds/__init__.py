"""The kind registry above the numerical core (:mod:`.registry`), its entries and what every layer above asks of it.

:func:`build_plant` and :func:`build_controller` build any registered kind; the traits of a
kind (:func:`controller_kind`) replace tests on the kind elsewhere; :func:`plant_parameters`,
:func:`plant_with_values` and :func:`draw_plants` vary a plant for robustness checks;
:func:`noise_sources` turns the config's noise specs into PSD models.
"""

from __future__ import annotations

import numpy as np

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
    if continuous and kind.sampled_only:
        raise DesignError(f"{spec.kind} is a sampled design: use domain hybrid or discrete")
    if kind.needs_continuous_model and plant.Ts is not None:
        raise DesignError(f"{spec.kind} needs a continuous plant model (its weights are continuous-time)")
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

    The kind's own rule (:attr:`~nanotune.kinds.registry.ControllerKind.tracking_time`: Astrom and
    Hagglund's for a PID, the integrator's corner for a loop shape), else 20 samples; never below two.
    """
    own = controller_kind(spec).tracking_time
    return float(max(own(spec, Ts) if own is not None else 20 * Ts, 2 * Ts))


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
