"""``kind: loop_shaping``: a controller as a product of blocks (gain, integrator, lead/lag, notches, low-pass).

Every parameter is a number or ``{value, vary, min, max}`` for ``optimize``; frequencies in Hz.
The blocks multiply in the order written; each is discretised on its own
(:mod:`nanotune.design.loopshape`).
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BeforeValidator, Field, model_validator

from nanotune.config.base import ParamValue, PathError, PositiveFloat, Real, Spec, _integer, param_value

#: at most this many blocks in one controller
MAX_BLOCKS = 40

Method = Literal["tustin", "zoh", "matched"]


class _BlockSpec(Spec):
    """What every block has: how it is discretised."""

    method: Method | None = Field(None, description="tustin, zoh or matched (default: the controller's "
                                                    "discretization.method)")
    prewarp_hz: Union[PositiveFloat, Literal["block", "none"]] = Field(
        "block", description="Tustin prewarp: block (at the block's own frequency), none (plain bilinear) or a "
                             "frequency in Hz")

    def _positive(self, *keys: str) -> None:
        for k in keys:
            v = getattr(self, k)
            if v is not None and not param_value(v) > 0:
                raise PathError(k, f"expected a positive value (got {param_value(v):g})")


class GainBlockSpec(_BlockSpec):
    """``gain``: ``k`` (the controller's output unit per position unit, V/m; negative for a plant of opposite sign)."""

    type: Literal["gain"]
    k: ParamValue = Field(description="gain, V per position unit (signed)")

    @model_validator(mode="after")
    def _nonzero(self) -> GainBlockSpec:
        if param_value(self.k) == 0:
            raise PathError("k", "a gain of 0 opens the loop")
        return self


class IntegratorBlockSpec(_BlockSpec):
    """``integrator``: ``(s + 2 pi f_hz)/s`` -- unit gain above its corner, an integrator below."""

    type: Literal["integrator"]
    f_hz: ParamValue = Field(description="corner frequency, Hz")

    @model_validator(mode="after")
    def _values(self) -> IntegratorBlockSpec:
        self._positive("f_hz")
        return self


class LeadLagBlockSpec(_BlockSpec):
    """``lead_lag``: ``(s/w_z + 1)/(s/w_p + 1)`` (unit DC gain): ``f_zero_hz`` and ``f_pole_hz``, or ``f_hz`` and ``phase_deg``.

    A lead has ``f_zero < f_pole`` (``phase_deg > 0``), a lag ``f_zero > f_pole``. ``f_hz = sqrt(f_zero
    f_pole)`` is where its phase is largest, ``sin(phase) = (a - 1)/(a + 1)`` with ``a = f_pole/f_zero``.
    """

    type: Literal["lead_lag"]
    f_zero_hz: ParamValue | None = Field(None, description="zero, Hz")
    f_pole_hz: ParamValue | None = Field(None, description="pole, Hz")
    f_hz: ParamValue | None = Field(None, description="or: its centre (largest phase), Hz")
    phase_deg: ParamValue | None = Field(None, description="and its phase there, deg (-90 ... 90; negative: a lag)")

    @model_validator(mode="after")
    def _form(self) -> LeadLagBlockSpec:
        corners = self.f_zero_hz is not None and self.f_pole_hz is not None
        centre = self.f_hz is not None and self.phase_deg is not None
        any_corner = self.f_zero_hz is not None or self.f_pole_hz is not None
        any_centre = self.f_hz is not None or self.phase_deg is not None
        if not (corners and not any_centre or centre and not any_corner):
            raise ValueError("give f_zero_hz and f_pole_hz, or f_hz and phase_deg")
        self._positive("f_zero_hz", "f_pole_hz", "f_hz")
        if centre and not (-90 < param_value(self.phase_deg) < 90 and param_value(self.phase_deg) != 0):
            raise PathError("phase_deg", "expected a phase between -90 and 90 deg, not 0")
        if corners and param_value(self.f_zero_hz) == param_value(self.f_pole_hz):
            raise PathError("f_pole_hz", "f_zero_hz = f_pole_hz is no lead nor lag")
        return self


class NotchBlockSpec(_BlockSpec):
    """``notch``: zeros and poles at ``f_hz`` (or ``f_zero_hz``, ``f_pole_hz``: skewed), unit DC gain.

    ``(x_z^2 + 2 zeta_z x_z + 1)/(x_p^2 + 2 zeta_p x_p + 1)``, ``x = s/(2 pi f)``: ``depth_db`` is the
    attenuation at the notch (``zeta_z = zeta_p 10^(-depth/20)``), ``width_hz`` its -3 dB width when deep
    (``zeta_p = width/(2 f_p)``); or ``zeta_zero`` and ``zeta_pole`` directly.
    """

    type: Literal["notch"]
    f_hz: ParamValue | None = Field(None, description="notch frequency, Hz")
    f_zero_hz: ParamValue | None = Field(None, description="or: the zeros' frequency, Hz (with f_pole_hz: skewed)")
    f_pole_hz: ParamValue | None = Field(None, description="the poles' frequency, Hz")
    depth_db: ParamValue | None = Field(None, description="attenuation at the notch, dB (positive: 20 is -20 dB)")
    zeta_zero: ParamValue | None = Field(None, description="or: the zeros' damping, 1 (0: infinitely deep)")
    width_hz: ParamValue | None = Field(None, description="-3 dB width, Hz")
    zeta_pole: ParamValue | None = Field(None, description="or: the poles' damping, 1")

    @model_validator(mode="after")
    def _form(self) -> NotchBlockSpec:
        if (self.f_hz is None) == (self.f_zero_hz is None or self.f_pole_hz is None) or \
                (self.f_hz is not None and (self.f_zero_hz is not None or self.f_pole_hz is not None)):
            raise ValueError("give f_hz, or f_zero_hz and f_pole_hz (a skewed notch)")
        for a, b in (("depth_db", "zeta_zero"), ("width_hz", "zeta_pole")):
            if (getattr(self, a) is None) == (getattr(self, b) is None):
                raise ValueError(f"give {a} or {b}")
        self._positive("f_hz", "f_zero_hz", "f_pole_hz", "depth_db", "width_hz", "zeta_pole")
        if self.zeta_zero is not None and param_value(self.zeta_zero) < 0:
            raise PathError("zeta_zero", "expected a damping >= 0")
        return self


class SecondOrderBlockSpec(_BlockSpec):
    """``second_order``: ``(x_z^2 + 2 zeta_z x_z + 1)/(x_p^2 + 2 zeta_p x_p + 1)`` with its own zeros and poles."""

    type: Literal["second_order"]
    f_zero_hz: ParamValue = Field(description="zeros, Hz")
    zeta_zero: ParamValue = Field(description="their damping, 1 (>= 0)")
    f_pole_hz: ParamValue = Field(description="poles, Hz")
    zeta_pole: ParamValue = Field(description="their damping, 1 (> 0)")

    @model_validator(mode="after")
    def _values(self) -> SecondOrderBlockSpec:
        self._positive("f_zero_hz", "f_pole_hz", "zeta_pole")
        if param_value(self.zeta_zero) < 0:
            raise PathError("zeta_zero", "expected a damping >= 0")
        return self


class LowPassBlockSpec(_BlockSpec):
    """``low_pass``: ``1/(s/w + 1)`` (order 1) or ``1/(x^2 + 2 zeta x + 1)`` (order 2), ``x = s/(2 pi f_hz)``."""

    type: Literal["low_pass"]
    f_hz: ParamValue = Field(description="cut-off, Hz")
    order: Annotated[int, BeforeValidator(_integer), Field(ge=1, le=2)] = Field(2, description="1 or 2")
    zeta: ParamValue = Field(0.7071067811865476, description="damping of order 2, 1 (0.707: Butterworth)")

    @model_validator(mode="after")
    def _values(self) -> LowPassBlockSpec:
        self._positive("f_hz", "zeta")
        return self


class TransferFunctionBlockSpec(_BlockSpec):
    """``transfer_function``: a proper ``num/den`` in ``s`` (coefficients, highest power first; not tuned)."""

    type: Literal["transfer_function"]
    num: tuple[Real, ...] = Field(min_length=1, description="numerator coefficients in s, highest power first")
    den: tuple[Real, ...] = Field(min_length=1, description="denominator coefficients in s, highest power first")
    prewarp_hz: Union[PositiveFloat, Literal["block", "none"]] = Field(
        "none", description="Tustin prewarp frequency, Hz, or none (it has no frequency of its own)")

    @model_validator(mode="after")
    def _proper(self) -> TransferFunctionBlockSpec:
        if not any(self.num):
            raise PathError("num", "a zero numerator is no controller")
        if not any(self.den):
            raise PathError("den", "the denominator is zero")
        if len(self.num) - next(i for i, c in enumerate(self.num) if c) > len(self.den) - next(
                i for i, c in enumerate(self.den) if c):
            raise PathError("num", "improper: the numerator's degree exceeds the denominator's")
        if self.prewarp_hz == "block":
            raise PathError("prewarp_hz", "a transfer_function block has no frequency of its own: none or a frequency")
        return self


BlockSpec = Annotated[Union[GainBlockSpec, IntegratorBlockSpec, LeadLagBlockSpec, NotchBlockSpec,
                            SecondOrderBlockSpec, LowPassBlockSpec, TransferFunctionBlockSpec],
                      Field(discriminator="type")]


class LoopShapingDiscretizationSpec(Spec):
    """How the blocks are discretised unless a block says otherwise."""

    method: Method = Field("tustin", description="tustin (each block prewarped at its own frequency), zoh or matched")


class LoopShapingSpec(Spec):
    """``kind: loop_shaping`` -- ``C = prod blocks`` on the position error, each block discretised on its own.

    The blocks (``type:``) are ``gain``, ``integrator``, ``lead_lag``, ``notch``, ``second_order``,
    ``low_pass`` and ``transfer_function``, multiplied in the order written; every parameter a number or
    ``{value, vary, min, max}``. ``file`` reads them from a YAML or JSON file holding ``blocks: [...]``
    (a ``controller.json`` of ``nanotune export`` of a loop-shaping controller holds them). It needs no
    plant model: ``optimize`` tunes it on a measured plant (``plant.kind: frd``).
    """

    kind: Literal["loop_shaping"]
    blocks: Annotated[tuple[BlockSpec, ...], Field(min_length=1, max_length=MAX_BLOCKS)] | None = Field(
        None, description="the blocks, in order: each {type: gain | integrator | lead_lag | notch | second_order | "
                          "low_pass | transfer_function, ...}")
    file: str | None = Field(None, description="a YAML or JSON file with blocks: [...] (instead of blocks)")
    discretization: LoopShapingDiscretizationSpec = Field(LoopShapingDiscretizationSpec(),
                                                         description="default discretisation of the blocks")

    @model_validator(mode="after")
    def _some(self) -> LoopShapingSpec:
        if self.blocks is None:
            raise ValueError("give blocks, or file: a YAML or JSON file with blocks")
        return self


__all__ = ["BlockSpec", "GainBlockSpec", "IntegratorBlockSpec", "LeadLagBlockSpec", "LoopShapingSpec",
           "LowPassBlockSpec", "NotchBlockSpec", "SecondOrderBlockSpec", "TransferFunctionBlockSpec"]
