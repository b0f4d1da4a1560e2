"""Typed options of every command: the one contract shared by the CLI and sweep files.

Each model is frozen, rejects unknown keys and bounds every number (seeds are
non-negative, durations and sample counts capped so that no run asks for
more memory than the machine has).
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator

from nanotune.config.base import NonNegativeFloat, PositiveFloat, PositiveInt, Real
from nanotune.errors import ConfigError
from nanotune.runs.flags import FLAGS


def _one_or_many(v):
    """One name (a string) where several may be given: a tuple of one."""
    return (v,) if isinstance(v, str) else v


Seed = Annotated[int, Field(ge=0, le=2**32 - 1)]
#: names of which one or several may be given (``controller="lqg_i"`` or ``controller=["lqg_i", "cc"]``)
Strings = Annotated[tuple[str, ...], BeforeValidator(_one_or_many)]
Names = Strings | None

#: the largest simulated record (realisations x duration), s of loop time
MAX_SIMULATED_S = 3600.0
#: the most modes and poles a fit takes: 12 modes on 1,800 lines took 36 s, 16 modes 125 s
#: (2026-12-22); a longer fit shows its evaluations and a Ctrl-C keeps its best point so far
MAX_FIT_MODES = 12
MAX_FIT_POLES = 24


def _flag(command: str, name: str):
    """The field of option ``name`` of ``command``: its default and description from :data:`FLAGS`."""
    f = FLAGS[command][name]
    return Field(f.default, description=f.description)


class Options(BaseModel):
    """Base of the option models: frozen, unknown keys forbidden, finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class BudgetOptions(Options):
    """``nanotune budget``."""

    controller: Names = _flag("budget", "controller")
    strict: bool = _flag("budget", "strict")


class OptimizeOptions(Options):
    """``nanotune optimize``."""

    controller: str | None = _flag("optimize", "controller")
    starts: Annotated[int, Field(ge=1, le=1024)] = _flag("optimize", "starts")
    seed: Seed = _flag("optimize", "seed")
    workers: Annotated[int, Field(ge=1, le=256)] = _flag("optimize", "workers")
    max_iter: Annotated[int, Field(ge=1, le=100_000)] = _flag("optimize", "max_iter")
    strict: bool = _flag("optimize", "strict")
    gradient: Literal["exact", "fd"] = _flag("optimize", "gradient")
    scheduler: str | None = _flag("optimize", "scheduler")


class FitOptions(Options):
    """``nanotune fit``."""

    current: str | None = _flag("fit", "current")
    position: Names = _flag("fit", "position")
    model: Literal["eddy_current", "constant_inductance", "vca_only", "both", "modal", "rational"] | None = _flag("fit", "model")
    modes: Union[Annotated[int, Field(ge=1, le=MAX_FIT_MODES)], Literal["auto"]] = _flag("fit", "modes")
    rigid_body: bool | None = _flag("fit", "rigid_body")
    lag: bool | None = _flag("fit", "lag")
    poles: Annotated[int, Field(ge=1, le=MAX_FIT_POLES)] | None = _flag("fit", "poles")
    zeros: Annotated[int, Field(ge=0, le=MAX_FIT_POLES)] | None = _flag("fit", "zeros")
    measured: Literal["sampled", "continuous"] | None = _flag("fit", "measured")
    starts: Annotated[int, Field(ge=1, le=1024)] = _flag("fit", "starts")
    seed: Seed = _flag("fit", "seed")
    strict: bool = _flag("fit", "strict")
    band_hz: tuple[PositiveFloat, PositiveFloat] | None = _flag("fit", "band_hz")

    @model_validator(mode="after")
    def _band(self) -> FitOptions:
        if self.band_hz is not None and not self.band_hz[0] < self.band_hz[1]:
            raise ValueError("band_hz: expected LO < HI")
        return self


class SimulateOptions(Options):
    """``nanotune simulate``."""

    controller: Names = _flag("simulate", "controller")
    duration: Annotated[float, Field(ge=0.01, le=MAX_SIMULATED_S)] = _flag("simulate", "duration")
    realizations: Annotated[int, Field(ge=1, le=1000)] = _flag("simulate", "realizations")
    step_m: Real = _flag("simulate", "step_m")
    seed: Seed = _flag("simulate", "seed")
    oversample: Annotated[int, Field(ge=1, le=64)] = _flag("simulate", "oversample")
    step_window: Annotated[float, Field(gt=0, le=60.0)] | None = _flag("simulate", "step_window")
    reference: str | None = _flag("simulate", "reference")
    f_p: Annotated[float, Field(gt=0)] | None = _flag("simulate", "f_p")
    encoder_correction: str | None = _flag("simulate", "encoder_correction")
    amplitude: Annotated[float, Field(gt=0)] = _flag("simulate", "amplitude")
    smooth: Annotated[float, Field(ge=0, lt=1)] = _flag("simulate", "smooth")
    periods: Annotated[int, Field(ge=2, le=10000)] = _flag("simulate", "periods")

    @model_validator(mode="after")
    def _bounded(self) -> SimulateOptions:
        if self.step_m == 0:
            raise ValueError("step_m must be non-zero")
        if self.encoder_correction is not None and self.reference != "move":
            raise ValueError("encoder_correction corrects the encoder during a move: it needs reference move")
        if self.duration * self.realizations > MAX_SIMULATED_S:
            raise ValueError(f"duration x realizations must be at most {MAX_SIMULATED_S:g} s of loop time")
        return self


class RobustOptions(Options):
    """``nanotune robust``."""

    controller: str | None = _flag("robust", "controller")
    samples: PositiveInt | None = _flag("robust", "samples")
    spread: Annotated[float, Field(gt=0, lt=1)] | None = _flag("robust", "spread")
    parameters: Names = _flag("robust", "parameters")
    seed: Seed = _flag("robust", "seed")
    workers: Annotated[int, Field(ge=1, le=256)] = _flag("robust", "workers")
    scheduler: str | None = _flag("robust", "scheduler")
    min_stable: Annotated[float, Field(ge=0, le=1)] = _flag("robust", "min_stable")
    frd: Names = _flag("robust", "frd")
    frd_measured: Literal["sampled", "continuous"] = _flag("robust", "frd_measured")
    frd_integrators: Union[Annotated[int, Field(ge=0, le=4)], Literal["auto"]] = _flag("robust", "frd_integrators")
    frd_sign: Literal[1, -1] = _flag("robust", "frd_sign")


class ExportOptions(Options):
    """``nanotune export``."""

    controller: Names = _flag("export", "controller")
    precision: Literal["double", "float"] = _flag("export", "precision")
    check: bool = _flag("export", "check")


class ExciteOptions(Options):
    """``nanotune excite``."""

    kind: Literal["multisine", "chirp", "noise"] = _flag("excite", "kind")
    f_min_hz: PositiveFloat = _flag("excite", "f_min_hz")
    f_max_hz: PositiveFloat = _flag("excite", "f_max_hz")
    fs_hz: PositiveFloat = _flag("excite", "fs_hz")
    period_s: Annotated[float, Field(gt=0, le=3600)] = _flag("excite", "period_s")
    periods: Annotated[int, Field(ge=1, le=100_000)] = _flag("excite", "periods")
    amplitude: Annotated[float, Field(ge=1e-12, le=1e12)] = _flag("excite", "amplitude")
    phases: Literal["schroeder", "minimized", "random"] = _flag("excite", "phases")
    spacing: Literal["linear", "log"] = _flag("excite", "spacing")
    lines_per_decade: Annotated[int, Field(ge=2, le=100_000)] = _flag("excite", "lines_per_decade")
    shape: str | None = _flag("excite", "shape")
    seed: Seed = _flag("excite", "seed")


class TrajectoryOptions(Options):
    """``nanotune trajectory``."""

    distance_m: Annotated[float, Field(ge=-1e6, le=1e6)] = _flag("trajectory", "distance_m")
    v_max: PositiveFloat = _flag("trajectory", "v_max")
    a_max: PositiveFloat = _flag("trajectory", "a_max")
    j_max: PositiveFloat = _flag("trajectory", "j_max")
    s_max: PositiveFloat | None = _flag("trajectory", "s_max")
    ts: Annotated[float, Field(ge=1e-9, le=10.0)] = _flag("trajectory", "ts")
    dwell_s: Annotated[float, Field(ge=0, le=3600)] = _flag("trajectory", "dwell_s")


class FrfOptions(Options):
    """``nanotune frf``."""

    input: str = _flag("frf", "input")
    output: Strings = _flag("frf", "output")
    fs_hz: PositiveFloat | None = _flag("frf", "fs_hz")
    time: str | None = _flag("frf", "time")
    period_s: PositiveFloat | None = _flag("frf", "period_s")
    skip_periods: Annotated[int, Field(ge=0, le=1000)] = _flag("frf", "skip_periods")
    nperseg: Annotated[int, Field(ge=16)] | None = _flag("frf", "nperseg")
    window: str | None = _flag("frf", "window")
    estimator: Literal["h1", "h2"] = _flag("frf", "estimator")
    noverlap: Annotated[int, Field(ge=0)] | None = _flag("frf", "noverlap")
    detrend: Literal["none", "constant", "linear"] | None = _flag("frf", "detrend")
    nfft: Annotated[int, Field(ge=16)] | None = _flag("frf", "nfft")
    like: Literal["matlab"] | None = _flag("frf", "like")


def build_options(model: type[Options], values: dict, where=lambda field: field) -> Options:
    """Validated options of a command; a bad value is a :class:`~nanotune.errors.ConfigError` naming its option.

    Parameters
    ----------
    model : type
        The options model (:class:`BudgetOptions`, ...).
    values : dict
        Option values by field name (``None``: the default).
    where : callable
        ``where(field) -> str``: how the message names an option (``--max-iter`` on the command
        line, ``max_iter`` in the Python API).

    Returns
    -------
    Options
        The options.

    Raises
    ------
    ConfigError
        The first invalid or unknown option, with what was expected.
    """
    try:
        return model(**{k: v for k, v in values.items() if v is not None})
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        name = where(str(e["loc"][0])) if e["loc"] else "options"
        msg = e["msg"].removeprefix("Value error, ")
        bound = {"greater_than_equal": ("ge", "at least"), "less_than_equal": ("le", "at most"),
                 "greater_than": ("gt", "more than"), "less_than": ("lt", "less than")}.get(e["type"])
        if bound and isinstance((e.get("ctx") or {}).get(bound[0]), (int, float)):
            msg = f"expected {bound[1]} {e['ctx'][bound[0]]:g}"
            if isinstance(e.get("input"), (int, float)):
                msg += f" (got {e['input']:g})"
        if e["type"] == "extra_forbidden":
            msg = f"unknown option (expected one of: {', '.join(where(f) for f in model.model_fields)})"
        raise ConfigError(msg, name) from None


__all__ = ["build_options", "BudgetOptions", "TrajectoryOptions",
           "ExciteOptions", "FrfOptions", "ExportOptions", "FitOptions", "NonNegativeFloat", "OptimizeOptions",
           "PositiveFloat", "RobustOptions", "SimulateOptions"]
