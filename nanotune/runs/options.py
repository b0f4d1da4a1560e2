"""Typed options of every command: the one contract shared by the CLI and sweep files.

Each model is frozen, rejects unknown keys and bounds every number (seeds are
non-negative, durations and sample counts capped so that no run asks for
more memory than the machine has).
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

from nanotune.config.base import NonNegativeFloat, PositiveFloat, PositiveInt, Real

Seed = Annotated[int, Field(ge=0, le=2**32 - 1, description="random seed (0 ... 2^32 - 1)")]
Names = tuple[str, ...] | None

#: the largest simulated record (realisations x duration), s of loop time
MAX_SIMULATED_S = 3600.0


class Options(BaseModel):
    """Base of the option models: frozen, unknown keys forbidden, finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class BudgetOptions(Options):
    """``nanotune budget``."""

    controller: Names = Field(None, description="controller names (default: all)")
    strict: bool = Field(False, description="an unstable (or stability-unknown) controller fails the run (exit 1)")


class OptimizeOptions(Options):
    """``nanotune optimize``."""

    controller: str | None = Field(None, description="controller to tune (default: the first lqg_i, else the first "
                                                      "with varied parameters)")
    starts: Annotated[int, Field(ge=1, le=1024)] = Field(1, description="starts (the config's plus Sobol points)")
    seed: Seed = 0
    workers: Annotated[int, Field(ge=1, le=256)] = Field(1, description="parallel processes")
    max_iter: Annotated[int, Field(ge=1, le=100_000)] = Field(500, description="iteration limit per start")
    strict: bool = Field(False, description="an unmet target fails the run (exit 1)")
    gradient: Literal["exact", "fd"] = Field("exact", description="exact: the cost's exact gradient where it has one; "
                                                                  "fd: finite differences throughout")
    scheduler: str | None = Field(None, description="Dask scheduler address for the starts (the command line's "
                                                    "default: $DASK_SCHEDULER_ADDRESS; the local pool if unset)")


class FitOptions(Options):
    """``nanotune fit``."""

    current: str | None = Field(None, description="FRF CSV of u_pwm -> i_vca (replaces fit.measurements)")
    position: tuple[str, ...] | None = Field(
        None, description="FRF CSV(s) of u -> x (replace fit.measurements; several: one stage, shared poles)")
    model: Literal["eddy_current", "constant_inductance", "vca_only", "both", "modal", "rational"] | None = Field(
        None, description="model (default: fit.model); modal or rational for any stage")
    modes: Union[Annotated[int, Field(ge=1, le=40)], Literal["auto"]] = Field(
        "auto", description="modal: the number of modes, or auto (1 to 8 by the lowest BIC)")
    rigid_body: bool | None = Field(None, description="modal: a rigid-body term (default: when the FRF falls at "
                                                       "40 dB/decade at its low end)")
    lag: bool | None = Field(None, description="modal: an actuator lag (a first-order pole, fitted; default: with "
                                               "and without, the lower BIC kept)")
    poles: Annotated[int, Field(ge=1, le=40)] | None = Field(None, description="rational: the number of poles")
    zeros: Annotated[int, Field(ge=0, le=40)] | None = Field(None, description="rational: the number of zeros")
    measured: Literal["sampled", "continuous"] | None = Field(
        None, description="what the FRFs contain (default: the config's frd plant's, else continuous): sampled "
                          "ones are fitted through the exact hold and sampling at sampling.Ts")
    starts: Annotated[int, Field(ge=1, le=1024)] = Field(1, description="starts")
    seed: Seed = 0
    strict: bool = Field(False, description="an identifiability warning fails the run (exit 1)")


class SimulateOptions(Options):
    """``nanotune simulate``."""

    controller: Names = Field(None, description="controller names (default: all)")
    duration: Annotated[float, Field(ge=0.01, le=MAX_SIMULATED_S)] = Field(
        5.0, description="noise record per realisation, s")
    realizations: Annotated[int, Field(ge=1, le=1000)] = Field(12, description="independent noise realisations")
    step_m: Real = Field(10e-9, description="reference step, m (non-zero)")
    seed: Seed = 0
    oversample: Annotated[int, Field(ge=1, le=64)] = Field(
        8, description="instants per sample period at which the continuous position error is recorded")
    step_window: Annotated[float, Field(gt=0, le=60.0)] | None = Field(
        None, description="length of the step run after the step, s (default: 20 / closed-loop bandwidth)")
    reference: str | None = Field(
        None, description="track a periodic reference instead of the step and noise runs: triangle (modified, "
                          "Eielsen et al. Sec. IV-B), sine, or a CSV file of one period (time or phase, value)")
    f_p: Annotated[float, Field(gt=0)] | None = Field(
        None, description="its fundamental frequency, Hz (default: the repetitive controller's)")
    amplitude: Annotated[float, Field(gt=0)] = Field(1e-6, description="its amplitude, m")
    smooth: Annotated[float, Field(ge=0, lt=1)] = Field(
        0.1, description="triangle: fraction of each period replaced by an interpolating polynomial")
    periods: Annotated[int, Field(ge=2, le=10000)] = Field(30, description="periods to simulate (the last is "
                                                                            "the steady state)")

    @model_validator(mode="after")
    def _bounded(self) -> SimulateOptions:
        if self.step_m == 0:
            raise ValueError("step_m must be non-zero")
        if self.duration * self.realizations > MAX_SIMULATED_S:
            raise ValueError(f"duration x realizations must be at most {MAX_SIMULATED_S:g} s of loop time")
        return self


class RobustOptions(Options):
    """``nanotune robust``."""

    controller: str | None = Field(None, description="controller (default: the first)")
    samples: PositiveInt | None = Field(None, description="drawn plants (default: robust.samples or 100)")
    spread: Annotated[float, Field(gt=0, lt=1)] | None = Field(None, description="relative half-width (default 0.15)")
    parameters: Names = Field(None, description="plant parameters to vary (default: all physical ones)")
    seed: Seed = 0
    workers: Annotated[int, Field(ge=1, le=256)] = Field(1, description="parallel processes")
    scheduler: str | None = Field(None, description="Dask scheduler address for the draws (the command line's "
                                                    "default: $DASK_SCHEDULER_ADDRESS; the local pool if unset)")
    min_stable: Annotated[float, Field(ge=0, le=1)] = Field(
        0.95, description="below this stable fraction the run fails (exit 1)")
    frd: tuple[str, ...] | None = Field(None, description="measured FRF files of the stage: the nominal controller "
                                                          "on each, side by side (instead of drawn plants)")
    frd_measured: Literal["sampled", "continuous"] = Field(
        "sampled", description="what the --frd files contain: sampled (hold, delays and filters inside) or "
                               "continuous (an analyser's FRF of the analogue plant)")


class ExportOptions(Options):
    """``nanotune export``."""

    controller: Names = Field(None, description="controller names (default: all)")
    precision: Literal["double", "float"] = Field("double", description="the C code's scalar type, nanotune_NAME_real")
    check: bool = Field(False, description="compile the C and compare it with nanotune's controller")


class ExciteOptions(Options):
    """``nanotune excite``."""

    kind: Literal["multisine", "chirp", "noise"] = Field("multisine", description="multisine, chirp or noise")
    f_min_hz: PositiveFloat = Field(description="lowest excited frequency, Hz")
    f_max_hz: PositiveFloat = Field(description="highest excited frequency, Hz (below Nyquist)")
    fs_hz: PositiveFloat = Field(description="sample rate of the target, Hz")
    period_s: Annotated[float, Field(gt=0, le=3600)] = Field(
        1.0, description="period, s (a whole number of samples; lines every 1/period_s Hz); noise: record = "
                         "period_s x periods")
    periods: Annotated[int, Field(ge=1, le=100_000)] = Field(
        10, description="periods in the record (the first is the transient frf drops)")
    amplitude: PositiveFloat = Field(1.0, description="peak of the signal, in the input's unit (V)")
    phases: Literal["schroeder", "minimized", "random"] = Field(
        "schroeder", description="multisine phases: schroeder, minimized (schroeder and clipping) or random")
    spacing: Literal["linear", "log"] = Field("linear", description="multisine lines: every line of the band or "
                                                                    "log-spaced")
    lines_per_decade: Annotated[int, Field(ge=2, le=100_000)] = Field(
        50, description="log spacing: lines per decade")
    shape: str | None = Field(None, description="CSV of frequency_hz, gain: relative amplitude against frequency")
    seed: Seed = 0


class FrfOptions(Options):
    """``nanotune frf``."""

    input: str = Field(description="the input signal (CSV column, or .mat var / var:k)")
    output: tuple[str, ...] = Field((), description="output signal(s); several share the input")
    fs_hz: PositiveFloat | None = Field(None, description="sample rate, Hz (default: from the time_s column)")
    time: str | None = Field(None, description="the time column or variable (default time_s)")
    period_s: PositiveFloat | None = Field(
        None, description="period of a periodic excitation, s: average whole periods (else Welch's H1/H2)")
    skip_periods: Annotated[int, Field(ge=0, le=1000)] = Field(1, description="leading periods dropped (transient)")
    nperseg: Annotated[int, Field(ge=16)] | None = Field(None, description="Welch segment length (default: the "
                                                                            "record in 4 segments)")
    window: str = Field("hann", description="Welch window (scipy.signal.get_window)")
    estimator: Literal["h1", "h2"] = Field("h1", description="h1 (unbiased by output noise) or h2 (by input noise)")


__all__ = ["BudgetOptions", "ExciteOptions", "FrfOptions", "ExportOptions", "FitOptions", "NonNegativeFloat", "OptimizeOptions",
           "PositiveFloat", "RobustOptions", "SimulateOptions"]
