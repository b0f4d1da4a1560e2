"""The plant kinds: each spec translated into its core model, and the parameters a robustness check varies.

- ``vca_stage``: :func:`nanotune.plant.vca.vca_plant` of the physical parameters; varied: every
  given physical value but the supply ``V_s``, as given.
- ``transfer_function``: the section realisation (:func:`nanotune.plant.realize.tf_plant`) of the
  polynomials, the zeros/poles/gain or the sections; ``state_space``: the matrices as written
  (:func:`nanotune.plant.realize.ss_plant`). Both (continuous, single output) vary the gain ``gain`` of
  ``k prod(s - z)/prod(s - p)`` and each pole's and zero's frequency and damping
  (:mod:`nanotune.plant.perturb`); a drawn plant is rebuilt as a ``transfer_function`` in
  zeros/poles/gain form (state space through its zeros, poles and gain).
- ``modal``: :func:`nanotune.plant.modal.modal_plant` of its modes; varied: each mode's ``f_hz``,
  ``zeta``, ``gain`` and the rigid-body gain (``mode1.f_hz``, ..., ``rigid.gain``).
- ``frd``: no model; its measurements (:func:`_frd_measurements`) are
  :class:`~nanotune.analysis.measured.MeasuredPlant` objects, and nothing is varied (a
  measurement's spread is what several ``files`` show).
"""

from __future__ import annotations

import warnings

import numpy as np

from nanotune.analysis.measured import MeasuredPlant
from nanotune.config.schema import (
    FrdPlantSpec,
    ModalPlantSpec,
    StateSpacePlantSpec,
    TransferFunctionPlantSpec,
    VcaStageSpec,
)
from nanotune.errors import ModelError
from nanotune.frd import Frf
from nanotune.kinds.registry import PlantKind, register_plant_kind
from nanotune.plant.modal import ModalModel, Mode, modal_plant
from nanotune.plant.perturb import zpk_from_parameters, zpk_parameters
from nanotune.plant.realize import polynomial_sections, roots_array, ss_plant, tf_plant, zpk_sections
from nanotune.plant.statespace import ss_zpk
from nanotune.plant.vca import vca_plant


def _vca(spec: VcaStageSpec):
    return vca_plant(spec.values(), spec.model, spec.amplifier)


def _vca_parameters(spec: VcaStageSpec) -> dict:
    return {k: v for k, v in spec.values().items() if k != "V_s"}


def _tf_sections(spec: TransferFunctionPlantSpec) -> tuple[list, float]:
    if spec.sections is not None:
        return ([(np.array(s.num, dtype=float), np.array(s.den, dtype=float)) for s in spec.sections],
                spec.gain if spec.gain is not None else 1.0)
    if spec.poles is not None:
        return zpk_sections(roots_array(spec.zeros), roots_array(spec.poles), spec.gain if spec.gain is not None else 1.0)
    return polynomial_sections(spec.num, spec.den)


def _tf(spec: TransferFunctionPlantSpec):
    secs, gain = _tf_sections(spec)
    return tf_plant(secs, gain, spec.Ts, spec.delay_s)


def _ss(spec: StateSpacePlantSpec):
    return ss_plant(spec.A, spec.B, spec.C, spec.D, spec.Ts, spec.delay_s, spec.states)


def _continuous(spec) -> None:
    if getattr(spec, "Ts", None) is not None:
        raise ModelError("robust variation needs a continuous plant model (plant.Ts is set)")


def _ss_zpk(spec: StateSpacePlantSpec) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros, poles and gain of a single-output continuous state-space spec."""
    _continuous(spec)
    if len(spec.C) != 1:
        raise ModelError("robust variation of a state-space plant needs a single (position) output")
    D = spec.D if spec.D is not None else ((0.0,),)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        z, p, k = ss_zpk(np.array(spec.A), np.array(spec.B), np.array(spec.C), np.array(D))
    return np.asarray(z)[np.isfinite(z)], np.asarray(p), float(k)


def _tf_zpk(spec: TransferFunctionPlantSpec) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros, poles and gain of a continuous transfer-function spec."""
    _continuous(spec)
    if spec.sections is not None:
        z, p, k = [], [], spec.gain if spec.gain is not None else 1.0
        for sec in spec.sections:
            num, den = np.trim_zeros(np.array(sec.num), "f"), np.trim_zeros(np.array(sec.den), "f")
            z += list(np.roots(num))
            p += list(np.roots(den))
            k *= num[0] / den[0]
        return np.array(z, dtype=complex), np.array(p, dtype=complex), float(k)
    if spec.poles is not None:
        return roots_array(spec.zeros), roots_array(spec.poles), float(spec.gain if spec.gain is not None else 1.0)
    num, den = np.trim_zeros(np.array(spec.num), "f"), np.trim_zeros(np.array(spec.den), "f")
    return np.roots(num), np.roots(den), float(num[0] / den[0])


def _root(r):
    return tuple(r) if isinstance(r, list) else r


def _varied(zpk):
    """``parameters`` and ``with_values`` of a plant varied through its zeros, poles and gain."""
    def parameters(spec) -> dict:
        # a real root's side and a root at the origin (an integrator) are structure, not values to vary
        return {k: v for k, v in zpk_parameters(*zpk(spec)).items() if not k.endswith(".sign") and v != 0}

    def with_values(spec, values: dict) -> TransferFunctionPlantSpec:
        zeros, poles, gain = zpk_from_parameters({**zpk_parameters(*zpk(spec)), **values})
        zpk_sections(roots_array(zeros), roots_array(poles), gain)  # checks the pairing
        return TransferFunctionPlantSpec(kind="transfer_function", zeros=tuple(map(_root, zeros)),
                                         poles=tuple(map(_root, poles)), gain=gain,
                                         delay_s=getattr(spec, "delay_s", 0.0), V_s=getattr(spec, "V_s", None))
    return parameters, with_values


def modal_model(spec: ModalPlantSpec) -> ModalModel:
    """The core form of a ``modal`` spec."""
    return ModalModel(tuple(Mode(m.f_hz, m.zeta, m.gain) for m in spec.modes),
                      spec.rigid_body.gain if spec.rigid_body is not None else None, spec.feedthrough, spec.lag_hz,
                      spec.delay_s)


def _modal_with_values(spec: ModalPlantSpec, values: dict) -> ModalPlantSpec:
    modes = [m.model_copy(update={k: values[f"mode{i}.{k}"] for k in ("f_hz", "zeta", "gain")
                                  if f"mode{i}.{k}" in values}) for i, m in enumerate(spec.modes, 1)]
    rb = spec.rigid_body
    if rb is not None and "rigid.gain" in values:
        rb = rb.model_copy(update={"gain": values["rigid.gain"]})
    return spec.model_copy(update={"modes": tuple(modes), "rigid_body": rb})


def _no_model(spec: FrdPlantSpec):
    raise ModelError("a measured plant (kind: frd) has no model: fit one with `nanotune fit --model modal`")


def _not_varied(spec: FrdPlantSpec, values: dict | None = None):
    raise ModelError("a measured plant (kind: frd) has no parameters to vary: check the controller on several "
                     "measurements (plant.files, or robust --frd FILE...)")


def _frd_measurements(spec: FrdPlantSpec, Ts: float, domain: str, filter_hz: float | None) -> list[MeasuredPlant]:
    """One :class:`MeasuredPlant` per file of a measured plant (``plant.data``, read by the loader).

    Parameters
    ----------
    spec : FrdPlantSpec
        The plant.
    Ts : float
        Sample time, s.
    domain : str
        The analysis domain.
    filter_hz : float or None
        The position measurement's anti-aliasing filter cut-off, Hz (a continuous measurement only).

    Returns
    -------
    list of MeasuredPlant
        In the order of the files.
    """
    if not spec.data:
        raise ModelError("the measured plant's FRF was not read (plant.data is empty)")
    out = []
    for i, d in enumerate(spec.data):
        frf = Frf.from_data(d)
        k = spec.factor(i)  # plant.gain and plant.sign: a unit factor, an inverted sensor
        std = None if frf.std is None else frf.std * abs(k)
        # the integrators are read from the trusted band's lines (pipeline.system.measured_system)
        m, how = (0, "auto") if spec.integrators == "auto" else (int(spec.integrators), "declared")
        out.append(MeasuredPlant(frf.f_hz, frf.H * k, Ts, spec.measured, domain, spec.delay_s, (filter_hz,), d.file,
                                 m, spec.open_loop_unstable, std, frf.coherence, True, how))
    return out


for _entry in (
    PlantKind("vca_stage", VcaStageSpec, _vca, _vca_parameters, lambda spec, values: spec.model_copy(update=values)),
    PlantKind("transfer_function", TransferFunctionPlantSpec, _tf, *_varied(_tf_zpk)),
    PlantKind("state_space", StateSpacePlantSpec, _ss, *_varied(_ss_zpk)),
    PlantKind("modal", ModalPlantSpec, lambda spec: modal_plant(modal_model(spec)), lambda spec: spec.values(),
              _modal_with_values),
    PlantKind("frd", FrdPlantSpec, _no_model, _not_varied, _not_varied, has_model=False,
              measurements=_frd_measurements),
):
    register_plant_kind(_entry)
