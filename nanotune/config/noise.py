"""Noise specs: sources, their PSD forms, anti-aliasing filters and the sampling."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BeforeValidator, ConfigDict, Field, model_validator

from nanotune.config.base import (
    MAX_PSD,
    NonNegativeFloat,
    PathError,
    PositiveFloat,
    PositiveInt,
    PsdLevel,
    Real,
    Spec,
    _number,
)


class SamplingSpec(Spec):
    """``sampling``: the controller's sample time."""

    Ts: PositiveFloat = Field(description="sample time of the controller, s")


class FilterSpec(Spec):
    """A first-order anti-aliasing low-pass."""

    cutoff_hz: PositiveFloat = Field(description="cut-off frequency, Hz")


class FiltersSpec(Spec):
    """``filters``: anti-aliasing low-passes on the current and position measurements (``null``: none)."""

    current: FilterSpec | None = Field(None, description="low-pass on the current measurement")
    position: FilterSpec | None = Field(None, description="low-pass on the position measurement")


class AliasingSpec(Spec):
    """``aliasing``: multiply the PSD by ``k_alias = pi cutoff_hz Ts`` (eq. 23)."""

    cutoff_hz: PositiveFloat = Field(description="cut-off of the sensor's first-order filter, Hz")


class TableFileSpec(Spec):
    """A PSD table in a CSV file with two columns, frequency (Hz) and PSD (unit^2/Hz)."""

    file: str = Field(description="CSV file, relative to the config")
    points: tuple[tuple[PositiveFloat, PsdLevel], ...] | None = Field(
        None, description="filled in by the loader from the file: [[f_hz, psd], ...]")


class QuantizationSpec(Spec):
    """Uniform quantisation: white ``lsb^2/12`` over ``0 ... f_N``."""

    lsb: Annotated[float, BeforeValidator(_number), Field(gt=0, le=1e50)] = Field(
        description="quantisation step, in the unit of the location (V for input_voltage)")


class TimeSeriesSpec(Spec):
    """A PSD estimated (Welch) from a sampled signal in a CSV file.

    The Hann window's noise-power bandwidth is corrected (scipy's
    ``scaling="density"``), so the PSD integrates to the signal's variance.
    """

    file: str = Field(description="CSV file, relative to the config")
    column: Union[str, int] = Field(1, description="name or 0-based index of the signal column (unit of the location)")
    sample_rate_hz: PositiveFloat | None = Field(None, description="sample rate, Hz (or give time_column)")
    time_column: Union[str, int, None] = Field(None, description="name or index of a uniformly spaced time column, s")
    nperseg: PositiveInt | None = Field(None, description="Welch segment length (default: the record in 8 segments)")
    detrend: Literal["constant", "linear"] = Field("constant", description="detrending per segment")
    samples: tuple[Real, ...] | None = Field(None, description="filled in by the loader: the signal")
    rate_hz: PositiveFloat | None = Field(None, description="filled in by the loader: the sample rate, Hz")

    @model_validator(mode="after")
    def _rate(self) -> TimeSeriesSpec:
        if (self.sample_rate_hz is None) == (self.time_column is None):
            raise ValueError("give sample_rate_hz or time_column")
        return self


class QuadratureSpec(Spec):
    """An encoder's quadrature signals in Heydemann's model (the ``encoder.json`` of ``nanotune encoder fit``).

    ``A = a cos(phi) + offset_a``, ``B = b sin(phi + phase_rad) + offset_b``, ``phi = 2 pi x / period_m``:
    the error the target reads follows from them (:mod:`nanotune.measure.quadrature`), and
    ``simulate --encoder-correction`` corrects them as the target would.
    """

    a: PositiveFloat = Field(1.0, description="amplitude of A (signal unit)")
    b: PositiveFloat = Field(1.0, description="amplitude of B")
    phase_rad: Annotated[float, BeforeValidator(_number), Field(gt=-1.5, lt=1.5)] = Field(
        0.0, description="quadrature error between the signals, rad")
    offset_a: Real = Field(0.0, description="offset of A")
    offset_b: Real = Field(0.0, description="offset of B")


class PeriodicSpec(Spec):
    """A periodic position error (an encoder's interpolation error) at a constant feedrate: spectral lines.

    The harmonic ``h`` of the signal period is a sinusoid of amplitude ``harmonics_m[h-1]`` at
    ``h feedrate_m_s / period_m`` Hz (3 mm/s over 4 um: 750 Hz). Give the amplitudes, the encoder's
    ``signals`` (they set the amplitudes, and let ``simulate`` correct them), or ``from`` an
    ``encoder.json`` of ``nanotune encoder fit`` (``corrected`` picks the amplitudes after or before
    correction). In ``simulate --reference move`` the error is a function of the position, not of time.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True)

    feedrate_m_s: PositiveFloat = Field(description="scan speed, m/s")
    period_m: PositiveFloat = Field(description="signal period of the scale, m")
    harmonics_m: tuple[Annotated[float, BeforeValidator(_number), Field(ge=0, le=1e50)], ...] | None = Field(
        None, min_length=1, max_length=10_000, description="amplitude of harmonic 1, 2, ... of the signal period, m")
    signals: QuadratureSpec | None = Field(None, description="the encoder's A/B signals (instead of harmonics_m)")
    from_file: str | None = Field(None, alias="from", description="an encoder.json to take the amplitudes from "
                                                                  "(relative to the config)")
    corrected: bool = Field(True, description="with from: the amplitudes after (true) or before correction")

    @model_validator(mode="after")
    def _one(self) -> PeriodicSpec:
        if (self.harmonics_m is None) == (self.signals is None):
            raise ValueError("give harmonics_m or signals (or from: an encoder.json), not both")
        return self

    def lines(self, amplitudes: tuple | None = None) -> tuple:
        """``((f_hz, amplitude_m), ...)`` of the harmonics (``amplitudes``: of the signals, computed by the caller)."""
        f1 = self.feedrate_m_s / self.period_m
        amps = self.harmonics_m if amplitudes is None else amplitudes
        return tuple(((h + 1) * f1, a) for h, a in enumerate(amps) if a > 0)


LOCATION_NAMES = ("output_disturbance", "position_sensor", "current_sensor", "input_voltage", "reference")


class NoiseSpec(Spec):
    """A noise source: ``name``, ``location`` and a one-sided PSD (one of ``white``, ``table``, ``quantization``, ``timeseries``).

    Units by location: ``current_sensor`` A^2/Hz; ``position_sensor``,
    ``output_disturbance`` and ``reference`` m^2/Hz; ``input_voltage`` V^2/Hz
    (the table of :mod:`nanotune.noise.locations`).
    """

    name: str = Field(min_length=1, description="name in reports")
    location: Literal[LOCATION_NAMES] = Field(description="where it enters the loop")
    white: PsdLevel | None = Field(None, description=f"white PSD level, unit^2/Hz (at most {MAX_PSD:g})")
    table: Union[Annotated[tuple[tuple[PositiveFloat, PsdLevel], ...], Field(min_length=2, max_length=100_000)],
                 TableFileSpec] | None = Field(None, description="[[f_hz, psd], ...] (log-log interpolated, end "
                                                                 "values held) or {file: CSV}")
    quantization: QuantizationSpec | None = Field(None, description="quantisation noise {lsb}")
    timeseries: TimeSeriesSpec | None = Field(None, description="Welch PSD of a recorded signal")
    periodic: PeriodicSpec | None = Field(None, description="spectral lines of a periodic error (position_sensor)")
    band_hz: tuple[NonNegativeFloat, PositiveFloat] | None = Field(
        None, description="[f_lo, f_hi] in Hz outside which the PSD is zero")
    aliasing: AliasingSpec | None = Field(None, description="multiply by k_alias of eq. (23)")
    description: str | None = Field(None, description="free text (where the numbers come from)")

    @model_validator(mode="after")
    def _one_psd(self) -> NoiseSpec:
        given = [x is not None for x in (self.white, self.table, self.quantization, self.timeseries, self.periodic)]
        if sum(given) != 1:
            raise ValueError("give exactly one of white, table, quantization, timeseries or periodic")
        if self.periodic is not None and self.location != "position_sensor":
            raise PathError("location", "a periodic source is a position-sensor error: location position_sensor")
        pts = self.table_points()
        if pts is not None:
            fs = [p[0] for p in pts]
            if len(fs) < 2 or any(b <= a for a, b in zip(fs, fs[1:], strict=False)):
                raise ValueError("table frequencies must be at least two, strictly increasing")
        if self.band_hz is not None and not self.band_hz[0] < self.band_hz[1]:
            raise ValueError("band_hz must be [f_lo, f_hi] with 0 <= f_lo < f_hi")
        return self

    def table_points(self) -> tuple | None:
        """The tabulated PSD as ``((f_hz, psd), ...)``, else ``None`` (time series: see :mod:`nanotune.noise`)."""
        if self.table is None:
            return None
        if isinstance(self.table, TableFileSpec):
            return self.table.points
        return self.table
