"""The kind registry: per controller kind and per plant kind its spec, the core function that builds it, its traits.

This is the one place that dispatches on a kind. Everything above the numerical core asks it
(:func:`controller_kind`, :func:`plant_kind`) for a kind's builder and traits instead of testing
kinds; everything below it (plant, noise, design, analysis, budget) takes arrays and small core
dataclasses, never a config spec. A new kind is one :class:`ControllerKind` (or
:class:`PlantKind`) entry -- :func:`register_controller_kind` also adds its spec to the config's
union -- plus its core function.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass

from nanotune.config.base import RootError
from nanotune.config.model import register_config_check, register_controller_spec, register_plant_spec
from nanotune.errors import ModelError


@dataclass(frozen=True)
class ControllerKind:
    """A controller kind.

    Attributes
    ----------
    kind : str
        The ``kind:`` of the spec.
    spec : type
        Its spec class.
    build : callable
        ``build(spec, plant, Ts, continuous) -> DiscreteController``: translates the spec into the
        core design function's arguments and designs (``continuous``: the continuous domain).
    sampled_only : bool
        It has no continuous form (a Kalman filter, a discrete Riccati design).
    measures_states : bool
        The loop measures the plant's states for it (a state feedback).
    needs_model : bool
        Its design needs a parametric plant model (not a measured FRF).
    needs_continuous_model : bool
        Its weights are continuous-time: a plant given in ``z`` will not do.
    tuning : str
        How ``optimize`` tunes it: ``"lqg_weights"`` (the 18 weights of Table I) or ``"params"``
        (its ``{value, vary}`` parameters).
    state_weights : bool
        Its weights act on the design model's states (``describe`` lists them).
    missing : callable
        ``missing() -> str | None``: why it cannot be designed on this installation (an optional
        extra), else ``None``.
    exportable : bool
        ``export`` can write it.
    measurement_filter_hz : callable
        ``measurement_filter_hz(spec) -> float | None``: the cut-off of a second-order Butterworth
        the controller puts on the measurement (the damping PI's ``W_r``), for a tracking run.
    gradient : callable or None
        ``gradient(spec, names, f_hz, Ts) -> list of arrays``: the exact ``dC/dv`` of a single-loop
        controller's response ``C`` (``u = C e``) at ``f_hz`` for each parameter path of ``names``
        (``Ts`` ``None``: continuous); ``None``: ``optimize`` takes central differences of its realisation.
    tracking_time : callable or None
        ``tracking_time(spec, Ts) -> float``: its anti-windup tracking time, s (``None``: 20 samples,
        :func:`nanotune.kinds.tracking_time`).
    needs_current : bool
        It measures the plant's current too (a cascade's inner loop): a plant with one output will not do.
    check : callable or None
        ``check(name, spec, cfg)``: the kind's own checks of a whole config (vector lengths against the
        plant's states, ...), raising :class:`~nanotune.config.base.RootError`; run on every config.
    """

    kind: str
    spec: type
    build: Callable
    sampled_only: bool = False
    measures_states: bool = False
    needs_model: bool = False
    needs_continuous_model: bool = False
    tuning: str = "params"
    state_weights: bool = False
    missing: Callable[[], str | None] = lambda: None
    exportable: bool = True
    measurement_filter_hz: Callable = lambda spec: None
    gradient: Callable | None = None
    tracking_time: Callable | None = None
    needs_current: bool = False
    check: Callable | None = None


@dataclass(frozen=True)
class PlantKind:
    """A plant kind.

    Attributes
    ----------
    kind : str
        The ``kind:`` of the spec.
    spec : type
        Its spec class.
    build : callable
        ``build(spec) -> StateSpace``: the model (``None`` for a kind without one).
    parameters : callable
        ``parameters(spec) -> dict``: the parameters a robustness check varies, name -> nominal value.
    with_values : callable
        ``with_values(spec, values) -> spec``: the plant with some of them changed.
    has_model : bool
        It has a parametric model (a measured FRF has none).
    measurements : callable or None
        A kind without a model: ``measurements(spec, Ts, domain, filter_hz) -> list[MeasuredPlant]``,
        its measured FRFs as the loop sees them.
    """

    kind: str
    spec: type
    build: Callable
    parameters: Callable
    with_values: Callable
    has_model: bool = True
    measurements: Callable | None = None


_CONTROLLERS: dict[str, ControllerKind] = {}
_PLANTS: dict[str, PlantKind] = {}


def register_controller_kind(entry: ControllerKind) -> None:
    """Register a controller kind (and add its spec to the config's ``controllers`` union)."""
    _CONTROLLERS[entry.kind] = entry
    register_controller_spec(entry.spec)


def register_plant_kind(entry: PlantKind) -> None:
    """Register a plant kind (and add its spec to the config's ``plant`` union)."""
    _PLANTS[entry.kind] = entry
    register_plant_spec(entry.spec)


def controller_kind(spec) -> ControllerKind:
    """The registered kind of a controller spec (or of a kind name)."""
    key = spec if isinstance(spec, str) else getattr(spec, "kind", None)
    try:
        return _CONTROLLERS[key]
    except KeyError:
        raise ModelError(f"unsupported controller kind {key!r}") from None


def plant_kind(spec) -> PlantKind:
    """The registered kind of a plant spec (or of a kind name)."""
    key = spec if isinstance(spec, str) else getattr(spec, "kind", None)
    try:
        return _PLANTS[key]
    except KeyError:
        raise ModelError(f"unsupported plant kind {key!r}") from None


def registered_controller_kinds() -> dict[str, ControllerKind]:
    """Every registered controller kind, by name."""
    return dict(_CONTROLLERS)


def _model_for_every_controller(cfg) -> None:
    """A controller designed on a model needs a plant that has one (config check, see :func:`register_config_check`)."""
    pk = _PLANTS.get(getattr(cfg.plant, "kind", None))
    if pk is None or pk.has_model:
        return
    for name, spec in cfg.controllers.items():
        ck = _CONTROLLERS.get(spec.kind)
        if ck is not None and ck.needs_model:
            free = ", ".join(k for k, c in _CONTROLLERS.items() if not c.needs_model)
            raise RootError(f"controllers.{name}.kind", f"{spec.kind} is designed on a plant model and plant.kind "
                                                        f"{cfg.plant.kind} is a measurement: fit a model with `nanotune "
                                                        f"fit --model modal` (or use {free})")


def _kind_checks(cfg) -> None:
    """Each controller against what its kind needs: a current output, the sampled domain, its own checks."""
    for name, spec in cfg.controllers.items():
        ck = _CONTROLLERS.get(spec.kind)
        if ck is None:
            continue
        if ck.needs_current and cfg.plant.n_outputs < 2:
            raise RootError(f"controllers.{name}.kind", f"{spec.kind} needs a plant with a current output")
        if ck.sampled_only and cfg.analysis.domain == "continuous":
            raise RootError(f"controllers.{name}.kind", f"{spec.kind} is a sampled design: analyse it in the hybrid "
                                                        "or discrete domain (analysis.domain)")
        if ck.needs_continuous_model and getattr(cfg.plant, "Ts", None) is not None:
            raise RootError(f"controllers.{name}.kind", f"{spec.kind}'s weights are continuous-time: it needs a "
                                                        "continuous plant model (plant.Ts given)")
        if ck.check is not None:
            ck.check(name, spec, cfg)


def _close_names(name: str, have: list[str]) -> str:
    hint = difflib.get_close_matches(name, have, n=1, cutoff=0.4)
    return f" (did you mean {hint[0]!r}?)" if hint else f" (plant parameters: {', '.join(have)})"


def _check_parameter_names(cfg) -> None:
    """``robust.parameters``, ``targets.robust.parameters`` and ``fit.parameters`` name parameters of the plant's kind."""
    pk = _PLANTS.get(getattr(cfg.plant, "kind", None))
    try:
        have = list(pk.parameters(cfg.plant)) if pk is not None else []
    except ModelError:  # a measured plant (or a discrete model) has none to vary
        have = []
    rt = cfg.targets.robust
    for i, name in enumerate((rt.parameters or ()) if rt is not None else ()):
        if name not in have:
            raise RootError(f"targets.robust.parameters.{i}", f"{name!r} is not a parameter of the plant"
                            + _close_names(name, have))
    if cfg.robust is not None:
        for i, name in enumerate(cfg.robust.parameters or ()):
            if name not in have:
                raise RootError(f"robust.parameters.{i}", f"{name!r} is not a parameter of the plant"
                                + _close_names(name, have))
    if cfg.fit is not None:
        for name in cfg.fit.parameters:
            if name not in have:
                raise RootError(f"fit.parameters.{name}", "not a parameter of the plant" + _close_names(name, have))


register_config_check(_model_for_every_controller)
register_config_check(_check_parameter_names)
register_config_check(_kind_checks)

__all__ = ["ControllerKind", "PlantKind", "controller_kind", "plant_kind", "registered_controller_kinds",
           "register_controller_kind", "register_plant_kind"]
