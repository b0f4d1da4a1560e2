"""The building blocks of every spec: finite numbers, frozen models, ``{value, vary, min, max}`` parameters.

Units are SI throughout and given per field (``Field(description=...)``, from which
``docs/configuration.md`` is generated). Unknown keys are rejected; every number must be finite
(``allow_inf_nan=False``) and a number, not a boolean or a string.
"""

from __future__ import annotations

import math
from typing import Annotated, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator


def _number(v):
    """Refuse booleans and strings where a number is expected (YAML ``true`` is not 1)."""
    if isinstance(v, bool):
        raise ValueError(f"expected a number (got {v!r})")
    if isinstance(v, str):
        raise ValueError(f"expected a number (got the string {v!r})")
    return v


def _integer(v):
    """Refuse booleans, strings and non-integral numbers where an integer is expected."""
    v = _number(v)
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


Real = Annotated[float, BeforeValidator(_number)]
PositiveFloat = Annotated[float, BeforeValidator(_number), Field(gt=0)]
NonNegativeFloat = Annotated[float, BeforeValidator(_number), Field(ge=0)]
PositiveInt = Annotated[int, BeforeValidator(_integer), Field(gt=0)]
#: the largest PSD level accepted (unit^2/Hz): no physical noise comes near it, and beyond about 1e150 the
#: squares and integrals of the budget overflow
MAX_PSD = 1e100


def _psd_level(v):
    """A PSD level: a positive number up to :data:`MAX_PSD`."""
    v = _number(v)
    if isinstance(v, (int, float)) and math.isfinite(v) and v > MAX_PSD:
        raise ValueError(f"a PSD of {v:g} unit^2/Hz is beyond any noise (at most {MAX_PSD:g}; check the unit)")
    return v


PsdLevel = Annotated[float, BeforeValidator(_psd_level), Field(gt=0)]


class Spec(BaseModel):
    """Base of every spec: frozen, unknown keys forbidden, numbers finite."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Param(Spec):
    """A tunable scalar in lmfit's shape ``{value, vary, min, max}`` (bounds may be 0)."""

    value: Real = Field(description="start (or fixed) value, in the parameter's unit")
    vary: bool = Field(True, description="whether optimize/fit varies it")
    min: Real | None = Field(None, description="lower bound (default: two decades below a positive value)")
    max: Real | None = Field(None, description="upper bound (default: two decades above a positive value)")

    @model_validator(mode="after")
    def _bounds(self) -> Param:
        if self.min is not None and self.max is not None and not self.min < self.max:
            raise ValueError(f"min must be below max (got min={self.min}, max={self.max})")
        v = self.value
        if v is not None and (self.min is not None and v < self.min or self.max is not None and v > self.max):
            raise ValueError(f"value {v} lies outside [min, max]")
        return self


class Weight(Param):
    """A positive tunable weight ``{value, vary, min, max}`` (varied in log10)."""

    value: PositiveFloat = Field(description="start (or fixed) value of the weight")
    min: PositiveFloat | None = Field(None, description="lower bound (default: four decades below the value)")
    max: PositiveFloat | None = Field(None, description="upper bound (default: four decades above the value)")


WeightValue = Union[PositiveFloat, Weight]


def param_value(p) -> float:
    """The numeric value of a plain or ``{value, ...}`` parameter or weight."""
    return float(p.value) if isinstance(p, Param) else float(p)


ParamValue = Union[Real, Param]
DiagEntry = Union[NonNegativeFloat, Weight]
Matrix = tuple[tuple[Real, ...], ...]


class PathError(ValueError):
    """A validation error that knows its key path (raised inside validators).

    ``path`` is relative to the mapping being validated, or from the document's
    root with ``absolute=True`` (the checks of the whole :class:`Config`).
    """

    def __init__(self, path: str, message: str, absolute: bool = False) -> None:
        self.path = path
        self.message = message
        super().__init__(f"@{'/' if absolute else ''}{path}@ {message}")


class RootError(PathError):
    """A :class:`PathError` whose path starts at the document's root."""

    def __init__(self, path: str, message: str) -> None:
        super().__init__(path, message, absolute=True)
