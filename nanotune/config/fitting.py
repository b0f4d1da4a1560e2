"""The specs of ``nanotune fit`` (measurements, parameters, delay) and of ``nanotune robust``."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, model_validator

from nanotune.config.base import NonNegativeFloat, PathError, PositiveFloat, PositiveInt, Spec, Weight, _number
from nanotune.config.plant import FrdDataSpec


class FitMeasurementSpec(Spec):
    """A measured FRF for ``fit``."""

    file: str = Field(description="FRF CSV file, relative to the config")
    transfer: Literal["u_pwm->i_vca", "u_pwm->x"] = Field(
        description="u_pwm->i_vca (A/V) or u_pwm->x (m/V); for the vca_only model the input is the coil voltage")
    f_min_hz: PositiveFloat | None = Field(None, description="lowest frequency used, Hz")
    f_max_hz: PositiveFloat | None = Field(None, description="highest frequency used, Hz")
    weight: PositiveFloat = Field(1.0, description="weight of this measurement, 1")
    data: FrdDataSpec | None = Field(None, description="filled in by the loader from file (not written by hand)")


class FitParamSpec(Weight):
    """A plant parameter in the fit, lmfit's shape: start ``value`` (default: the plant's), ``vary``, bounds."""

    value: PositiveFloat | None = Field(None, description="start value (default: the plant's), parameter unit")


class DelaySpec(Spec):
    """An FRF delay ``exp(-s T_d)``."""

    value: NonNegativeFloat = Field(0.0, description="start (or fixed) delay, s")
    vary: bool = Field(True, description="whether it is fitted")
    min: NonNegativeFloat = Field(0.0, description="lower bound, s")
    max: PositiveFloat = Field(1e-3, description="upper bound, s")

    @model_validator(mode="after")
    def _inside(self) -> DelaySpec:
        if not self.min < self.max:
            raise ValueError(f"min must be below max (got min={self.min}, max={self.max})")
        if not self.min <= self.value <= self.max:
            raise PathError("value", f"expected a delay inside [min, max] = [{self.min}, {self.max}] s")
        return self


class FitSpec(Spec):
    """``fit``: FRF measurements, the parameters to identify and how."""

    model: Literal["eddy_current", "constant_inductance", "vca_only", "both"] = Field(
        "eddy_current", description="model to fit; both: eddy_current and constant_inductance side by side")
    measurements: tuple[FitMeasurementSpec, ...] = Field((), description="FRF files (or --current/--position)")
    parameters: dict[str, FitParamSpec] = Field(default_factory=dict, description="plant parameters to fit")
    residual: Literal["log", "relative", "absolute"] = Field(
        "log", description="log (log-magnitude and phase error), relative or absolute")
    weighting: Literal["none", "coherence", "noise", "auto"] = Field(
        "none", description="none, coherence (needs that column), noise (|H|/std: needs a std column) or auto "
                            "(noise, else coherence, else none; the modal and rational fits' default)")
    emphasis: Literal["log", "none"] = Field(
        "log", description="log: weight points by sqrt(delta log f) so that dense linear grids do not dominate")
    delay: DelaySpec | None = Field(None, description="an optional fitted delay")
    band_hz: tuple[PositiveFloat, PositiveFloat] | None = Field(
        None, description="[f_lo, f_hi] of every measurement fitted, Hz (default: each one's trusted band, from its "
                          "coherence and std; a measurement's f_min_hz/f_max_hz narrow it)")
    trust_coherence: Annotated[float, Field(ge=0, le=1)] = Field(
        0.5, description="lines with a lower coherence are noise: outside the trusted band the fit uses")
    averages: PositiveInt | None = Field(
        None, description="the Welch averages of FRFs that have a coherence but no std column (MATLAB's "
                          "tfestimate): each line's std from them (Bendat and Piersol), for weights, standard "
                          "errors and departures")

    @model_validator(mode="after")
    def _band(self) -> FitSpec:
        if self.band_hz is not None and not self.band_hz[0] < self.band_hz[1]:
            raise PathError("band_hz", "expected [f_lo, f_hi] with f_lo < f_hi")
        return self


class RobustSpec(Spec):
    """``robust``: Monte-Carlo plant variation of the ``nanotune robust`` command."""

    parameters: tuple[str, ...] | None = Field(None, description="plant parameter names (default: all but V_s)")
    spread: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=1)] = Field(
        0.15, description="relative half-width of the uniform draw, 1")
    samples: PositiveInt = Field(100, description="number of drawn plants")
