"""Typed, frozen configuration specs (pure data: no file access, no model building).

Units are SI throughout and given per field (``Field(description=...)``, from
which ``docs/configuration.md`` is generated). Unknown keys are rejected;
every number must be finite (``allow_inf_nan=False``) and a number, not a
boolean or a string. A library user can build these objects in Python and run
the whole pipeline without a YAML file.
"""

from __future__ import annotations

import difflib
import math
from typing import Annotated, Literal, Union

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



#: per-side output-filter component -> its one-sided equivalent (Pechgraber et al., Sec. II;
#: the conversion factors live in :mod:`nanotune.plant.vca`)
PER_SIDE_EQUIVALENT = {"L1": "L_eq", "R_L1": "R_L_eq", "C1": "C_eq", "R_C1": "R_C_eq", "C_s1": "C_s_eq",
                       "R_s1": "R_s_eq"}


class VcaStageSpec(Spec):
    """``plant.kind: vca_stage`` -- switched amplifier, VCA with eddy currents, flexure.

    Output-filter components are given either per side (``L1`` H, ``R_L1`` Ohm,
    ``C1`` F, ``R_C1`` Ohm, ``C_s1`` F, ``R_s1`` Ohm; converted with
    ``L' = 2 L1, R'_L = 2 R_L1, C' = C1/2, R'_C = 2 R_C1, C'_s = C_s1/2,
    R'_s = R_s1``) or as the one-sided equivalents (``L_eq`` ... ``R_s_eq``).
    """

    kind: Literal["vca_stage"]
    model: Literal["eddy_current", "constant_inductance", "vca_only"] = Field(
        "eddy_current", description="eddy_current (7 states), constant_inductance (6) or vca_only (4: coil and "
                                    "mechanics, driven by the coil voltage)")
    amplifier: Literal["switched", "linear"] = Field(
        "switched", description="switched: PWM amplifier with its LC output filter (the filter keys); linear: the "
                                "coil driven directly by the amplifier voltage (no filter states)")
    L1: PositiveFloat | None = Field(None, description="filter inductance per side, H (L' = 2 L1)")
    R_L1: PositiveFloat | None = Field(None, description="inductor resistance per side, Ohm (R'_L = 2 R_L1)")
    C1: PositiveFloat | None = Field(None, description="filter capacitance per side, F (C' = C1/2)")
    R_C1: PositiveFloat | None = Field(None, description="capacitor resistance per side, Ohm (R'_C = 2 R_C1)")
    C_s1: PositiveFloat | None = Field(None, description="snubber capacitance per side, F (C'_s = C_s1/2)")
    R_s1: PositiveFloat | None = Field(None, description="snubber resistance, Ohm (R'_s = R_s1)")
    L_eq: PositiveFloat | None = Field(None, description="one-sided equivalent filter inductance L', H")
    R_L_eq: PositiveFloat | None = Field(None, description="one-sided equivalent inductor resistance R'_L, Ohm")
    C_eq: PositiveFloat | None = Field(None, description="one-sided equivalent filter capacitance C', F")
    R_C_eq: PositiveFloat | None = Field(None, description="one-sided equivalent capacitor resistance R'_C, Ohm")
    C_s_eq: PositiveFloat | None = Field(None, description="one-sided equivalent snubber capacitance C'_s, F")
    R_s_eq: PositiveFloat | None = Field(None, description="one-sided equivalent snubber resistance R'_s, Ohm")
    R_vca: PositiveFloat = Field(description="coil resistance, Ohm")
    G: PositiveFloat | None = Field(None, description="eddy-current magnetic inductance, 1/Ohm (eddy_current)")
    N: PositiveFloat | None = Field(None, description="coil windings, 1 (or L_vca for constant_inductance)")
    R_p: PositiveFloat | None = Field(None, description="parallel reluctance, 1/H (eddy_current)")
    R_m: PositiveFloat | None = Field(None, description="main reluctance, 1/H (or L_vca for constant_inductance)")
    L_vca: PositiveFloat | None = Field(None, description="coil inductance, H (constant_inductance: instead of "
                                                          "N and R_m, L_vca = N^2/R_m)")
    k_m: PositiveFloat = Field(description="motor constant, N/A")
    m: PositiveFloat = Field(description="mover mass, kg")
    k: PositiveFloat = Field(description="flexure stiffness, N/m")
    d: PositiveFloat = Field(description="damping, N s/m")
    V_s: PositiveFloat = Field(description="supply voltage (the actuator limit), V")

    @model_validator(mode="after")
    def _one_of_each(self) -> VcaStageSpec:
        if self.amplifier == "switched" and self.model != "vca_only":
            for side, eq in PER_SIDE_EQUIVALENT.items():
                a, b = getattr(self, side), getattr(self, eq)
                if a is None and b is None:
                    raise ValueError(f"give {side} (per side) or {eq} (one-sided equivalent)")
                if a is not None and b is not None:
                    raise ValueError(f"give either {side} or {eq}, not both")
        if self.model == "constant_inductance":
            if self.L_vca is not None and (self.N is not None or self.R_m is not None):
                raise ValueError("give L_vca, or N and R_m (L_vca = N^2/R_m), not both")
            need = [] if self.L_vca is not None else [k for k in ("N", "R_m") if getattr(self, k) is None]
        else:
            if self.L_vca is not None:
                raise PathError("L_vca", f"the {self.model} model needs N, R_m, G and R_p (L_vca is for "
                                         "constant_inductance)")
            need = [k for k in ("G", "N", "R_p", "R_m") if getattr(self, k) is None]
        if need:
            alt = " (or L_vca)" if self.model == "constant_inductance" else ""
            raise ValueError(f"missing {', '.join(need)}{alt} (needed by model {self.model})")
        return self

    @property
    def n_states(self) -> int:
        """Order of the plant model."""
        if self.model == "vca_only":
            return 4
        filt = 3 if self.amplifier == "switched" else 0
        return {"eddy_current": 4, "constant_inductance": 3}[self.model] + filt

    @property
    def n_outputs(self) -> int:
        """Measured outputs (position and coil current)."""
        return 2

    def values(self) -> dict:
        """The physical parameters given (per-side or equivalent names), SI units."""
        return {k: v for k, v in self.model_dump().items() if k not in ("kind", "model", "amplifier") and v is not None}


def _degree(coefficients) -> int:
    """Degree of a polynomial given highest power first (leading zeros ignored)."""
    c = list(coefficients)
    while c and c[0] == 0:
        c.pop(0)
    return max(len(c) - 1, 0)


class SectionSpec(Spec):
    """A first- or second-order factor ``num(s)/den(s)`` (coefficients, highest power first)."""

    num: Annotated[tuple[Real, ...], Field(min_length=1, max_length=3,
                                           description="numerator coefficients, highest power of s first")]
    den: Annotated[tuple[Real, ...], Field(min_length=1, max_length=3,
                                           description="denominator coefficients, highest power of s first")]


Root = Union[Real, Annotated[tuple[Real, Real], Field(description="[real, imag]")]]


class TransferFunctionForm(Spec):
    """The ways of writing a transfer function: ``num``/``den`` or ``zeros``/``poles``/``gain``; ``Ts`` for ``z``."""

    num: tuple[Real, ...] | None = Field(None, description="numerator coefficients, highest power first")
    den: tuple[Real, ...] | None = Field(None, description="denominator coefficients, highest power first")
    zeros: tuple[Root, ...] | None = Field(None, description="zeros in rad/s (a number or [re, im]; complex ones "
                                                             "in conjugate pairs)")
    poles: tuple[Root, ...] | None = Field(None, description="poles in rad/s (a number or [re, im])")
    gain: Real | None = Field(None, description="gain k of k prod(s - z)/prod(s - p), or of the sections")
    Ts: PositiveFloat | None = Field(None, description="sample time in s: the transfer function is in z")


class TransferFunctionPlantSpec(TransferFunctionForm):
    """``plant.kind: transfer_function`` -- a SISO plant from the actuator input to the position (m per input unit).

    Give exactly one of: ``num`` and ``den`` (highest power first); ``poles``
    (and ``zeros``, each a number or ``[re, im]``) with ``gain``; or
    ``sections`` (first- and second-order factors) with an overall ``gain``.
    ``Ts`` (s) makes it a discrete plant in ``z`` (already including its hold);
    ``delay_s`` (s) is an input delay; ``V_s`` the actuator limit (V).
    High orders are realised section by section, never through the expanded polynomial.
    """

    kind: Literal["transfer_function"]
    sections: tuple[SectionSpec, ...] | None = Field(None, min_length=1,
                                                     description="first- and second-order factors in s")
    delay_s: NonNegativeFloat = Field(0.0, description="input delay, s")
    V_s: PositiveFloat | None = Field(None, description="actuator limit, in the plant's input unit (V)")

    @model_validator(mode="after")
    def _one_form(self) -> TransferFunctionPlantSpec:
        forms = [self.num is not None or self.den is not None, self.poles is not None or self.zeros is not None,
                 self.sections is not None]
        if sum(forms) != 1:
            raise ValueError("give exactly one of num/den, zeros/poles/gain or sections")
        if forms[0] and (self.num is None or self.den is None):
            raise ValueError("give both num and den")
        if forms[1] and self.poles is None:
            raise ValueError("give poles (and zeros) with gain")
        if forms[0]:
            if not self.den or not any(self.den):
                raise PathError("den", "the denominator is zero (or empty): expected coefficients, highest power first")
            if not self.num or not any(self.num):
                raise PathError("num", "the numerator is zero (or empty): the plant would have no gain")
        if self.gain == 0:
            raise PathError("gain", "a zero gain: the plant would have no gain")
        if forms[2] and any(not any(sec.den) for sec in self.sections):
            raise PathError("sections", "a section with a zero denominator")
        if forms[2] and any(not any(sec.num) for sec in self.sections):
            raise PathError("sections", "a section with a zero numerator: the plant would have no gain")
        return self

    def values(self) -> dict:
        """Physical parameters (none for a transfer function)."""
        return {}

    @property
    def n_outputs(self) -> int:
        """Measured outputs (the position)."""
        return 1

    @property
    def n_states(self) -> int:
        """Order of the realisation (the denominator degree; no realisation is built)."""
        if self.sections is not None:
            return sum(_degree(sec.den) for sec in self.sections)
        if self.poles is not None:
            return len(self.poles)
        return _degree(self.den)


class StateSpacePlantSpec(Spec):
    """``plant.kind: state_space`` -- ``A, B, C, D`` (SI units), used exactly as written.

    Output 0 is the position, an optional output 1 the actuator current.
    ``Ts`` (s) for a discrete plant, ``delay_s``, ``V_s`` as for ``transfer_function``.
    The states are the user's: weights (``Q``, ``W``, ``q``, ``qn``) and state-feedback gains act on
    them in their order and units; balancing is internal and never changes them.
    """

    kind: Literal["state_space"]
    A: tuple[tuple[Real, ...], ...] = Field(description="state matrix, n x n (1/s)")
    B: tuple[tuple[Real, ...], ...] = Field(description="input matrix, n x 1")
    C: tuple[tuple[Real, ...], ...] = Field(description="output matrix, 1 x n (position, m) or 2 x n (and current, A)")
    D: tuple[tuple[Real, ...], ...] | None = Field(None, description="feedthrough, 1 x 1 or 2 x 1 (default 0)")
    Ts: PositiveFloat | None = Field(None, description="sample time in s for a discrete plant")
    delay_s: NonNegativeFloat = Field(0.0, description="input delay, s")
    V_s: PositiveFloat | None = Field(None, description="actuator limit, in the plant's input unit (V)")
    states: tuple[Annotated[str, Field(min_length=1, max_length=80)], ...] | None = Field(
        None, description="names of the states with units, e.g. [\"x [m]\", \"v [m/s]\"] (default x1 ... xn): the "
                          "weights and a state feedback's gains act on these states, as written")

    @model_validator(mode="after")
    def _shapes(self) -> StateSpacePlantSpec:
        n = len(self.A)
        if n == 0 or any(len(r) != n for r in self.A):
            raise ValueError("A must be square and non-empty")
        if self.states is not None and len(self.states) != n:
            raise PathError("states", f"expected {n} names, one per state (got {len(self.states)})")
        for i, st in enumerate(self.states or ()):
            if any(ord(ch) < 32 or ord(ch) == 127 for ch in st):
                raise PathError(f"states.{i}", f"a name must not hold a NUL or another control character (got {st!r})")
        if len(self.B) != n or any(len(r) != 1 for r in self.B):
            raise ValueError(f"B must be {n} x 1 (one input)")
        if not 1 <= len(self.C) <= 2 or any(len(r) != n for r in self.C):
            raise ValueError(f"C must be 1 x {n} or 2 x {n}")
        if self.D is not None and (len(self.D) != len(self.C) or any(len(r) != 1 for r in self.D)):
            raise ValueError(f"D must be {len(self.C)} x 1")
        if not any(v for r in self.B for v in r):
            raise PathError("B", "the input matrix is zero: the input reaches no state")
        if not any(v for v in self.C[0]) and not (self.D and self.D[0][0]):
            raise PathError("C", "the position output (row 0 of C) is zero")
        return self

    def values(self) -> dict:
        """Physical parameters (none for a state-space model)."""
        return {}

    @property
    def n_outputs(self) -> int:
        """Measured outputs."""
        return len(self.C)

    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.A)


PlantSpec = Annotated[Union[VcaStageSpec, TransferFunctionPlantSpec, StateSpacePlantSpec], Field(discriminator="kind")]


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


class PeriodicSpec(Spec):
    """A periodic position error (an encoder's interpolation error) at a constant feedrate: spectral lines.

    The harmonic ``h`` of the signal period is a sinusoid of amplitude ``harmonics_m[h-1]`` at
    ``h feedrate_m_s / period_m`` Hz (3 mm/s over 4 um: 750 Hz). Give the amplitudes, or ``from``
    an ``encoder.json`` of ``nanotune encoder fit`` (``corrected`` picks the amplitudes after or
    before correction).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True)

    feedrate_m_s: PositiveFloat = Field(description="scan speed, m/s")
    period_m: PositiveFloat = Field(description="signal period of the scale, m")
    harmonics_m: tuple[Annotated[float, BeforeValidator(_number), Field(ge=0, le=1e50)], ...] | None = Field(
        None, min_length=1, max_length=10_000, description="amplitude of harmonic 1, 2, ... of the signal period, m")
    from_file: str | None = Field(None, alias="from", description="an encoder.json to take the amplitudes from "
                                                                  "(relative to the config)")
    corrected: bool = Field(True, description="with from: the amplitudes after (true) or before correction")

    @model_validator(mode="after")
    def _one(self) -> PeriodicSpec:
        if self.harmonics_m is None:
            raise ValueError("give harmonics_m, or from: an encoder.json")
        return self

    def lines(self) -> tuple:
        """``((f_hz, amplitude_m), ...)`` of the harmonics."""
        f1 = self.feedrate_m_s / self.period_m
        return tuple(((h + 1) * f1, a) for h, a in enumerate(self.harmonics_m) if a > 0)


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


class LqgISpec(Spec):
    """``kind: lqg_i`` -- LQR with integrator + Kalman filter, continuous-time weights (Table II).

    The state order of ``q`` and ``qn`` is the plant's (for the eddy-current
    VCA stage ``[x_dot, x, i_L', u_c', u_cs', dPhi_e/dt, Phi_e]``, then the
    integrator ``z_I`` in ``q``; ``nanotune describe`` lists it). Each entry is
    a number or ``{value, vary, min, max}`` for ``optimize``.
    """

    kind: Literal["lqg_i"]
    q: tuple[WeightValue, ...] = Field(description="diagonal of Q: one per plant state (1/state unit^2 s), then "
                                                   "the integrator z_I (1/(m s)^2 s)")
    R: WeightValue = Field(1.0, description="input weight, 1/V^2 s (held fixed unless {vary: true})")
    qn: tuple[WeightValue, ...] = Field(description="process-noise intensity per plant state, state unit^2/s")
    rn: Annotated[tuple[WeightValue, ...], Field(min_length=1, max_length=2)] = Field(
        description="measurement-noise intensities of [x, i], m^2 s and A^2 s (Rd = Rn/Ts)")
    estimator: Literal["predictor", "current"] = Field("predictor", description="predictor (eq. 15) or current form")


class NotchSpec(Spec):
    """Notch of eq. (17b)."""

    omega_n: PositiveFloat = Field(description="notch frequency, rad/s")
    D: PositiveFloat = Field(description="depth, 1")
    xi: PositiveFloat = Field(description="damping, 1")


class CurrentPISpec(Spec):
    """Current controller ``C_c = k_i (1 + s T_i)/s * notch`` (eq. 17)."""

    k_i: PositiveFloat = Field(description="integral gain, V/(A s)")
    T_i: PositiveFloat = Field(description="lead time constant, s")
    notch: NotchSpec | None = Field(None, description="optional notch")


class PositionPIDSpec(Spec):
    """Position PID ``k_p + k_i/s + k_d s/(1 + s T_t)`` (eq. 18), output a current set-point in A."""

    k_p: NonNegativeFloat = Field(description="proportional gain, A/m")
    k_i: NonNegativeFloat = Field(description="integral gain, A/(m s)")
    k_d: NonNegativeFloat = Field(description="derivative gain, A s/m")
    T_t: PositiveFloat = Field(description="derivative filter time constant, s")

    @model_validator(mode="after")
    def _some_gain(self) -> PositionPIDSpec:
        if self.k_p == 0 and self.k_i == 0 and self.k_d == 0:
            raise ValueError("all gains are zero: the position loop would be open")
        return self


class DiscretizationSpec(Spec):
    """How a continuous controller is discretised."""

    method: Literal["tustin", "zoh"] = Field("tustin", description="tustin (bilinear) or zoh")
    prewarp_hz: PositiveFloat | None = Field(None, description="Tustin prewarping frequency, Hz")


class KalmanSpec(Spec):
    """Kalman filter weights (continuous, ``kalmd`` semantics) and estimator form."""

    qn: tuple[PositiveFloat, ...] = Field(description="process-noise intensity per plant state, state unit^2/s")
    rn: tuple[PositiveFloat, PositiveFloat] = Field(description="measurement-noise intensities of [x, i], m^2 s, A^2 s")
    estimator: Literal["predictor", "current"] = Field("predictor", description="predictor or current form")


class CascadeSpec(Spec):
    """``kind: cascade`` -- current PI + notch inside a position PID (CC)."""

    kind: Literal["cascade"]
    current: CurrentPISpec = Field(description="inner current loop")
    position: PositionPIDSpec = Field(description="outer position loop")
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation of both")


class CascadeKfSpec(Spec):
    """``kind: cascade_kf`` -- the cascade fed with the Kalman filter's current estimate (CC+KF)."""

    kind: Literal["cascade_kf"]
    current: CurrentPISpec = Field(description="inner current loop")
    position: PositionPIDSpec = Field(description="outer position loop")
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation of both")
    kalman: KalmanSpec = Field(description="the Kalman filter whose current estimate the inner loop uses")


ParamValue = Union[Real, Param]


class WeightTfSpec(Spec):
    """A weight as a proper transfer function in s."""

    num: tuple[Real, ...] = Field(min_length=1, description="numerator coefficients, highest power first")
    den: tuple[Real, ...] = Field(min_length=1, description="denominator coefficients, highest power first")

    @model_validator(mode="after")
    def _proper(self) -> WeightTfSpec:
        if not any(self.den):
            raise PathError("den", "the denominator is zero")
        if _degree(self.num) > _degree(self.den):
            raise ValueError("an improper weight: the numerator's degree exceeds the denominator's")
        return self


class ButterworthSpec(Spec):
    """A unity-gain Butterworth low-pass of the given order."""

    order: Annotated[int, BeforeValidator(_integer), Field(ge=1, le=12)] = Field(6, description="order (1 ... 12)")
    cutoff_hz: PositiveFloat = Field(description="cut-off frequency, Hz")


class WtSpec(Spec):
    """``W_T``: a Butterworth all-pole filter whose inverse shapes ``R = W_T^-1 Q`` (Eielsen eq. 11).

    Convention (the paper's): ``k_t`` is the DC gain of ``W_T^-1``, so
    ``W_T^-1 = k_t / B(s)`` with ``B`` the unity-gain Butterworth at ``cutoff_hz``
    (the paper's optimum ``k_T 0.43`` is ``W_T`` with DC gain 2.34).
    """

    order: Annotated[int, BeforeValidator(_integer), Field(ge=1, le=12)] = Field(6, description="order (<= q.order)")
    k_t: ParamValue = Field(description="DC gain of W_T^-1 (1); a number or {value, vary, min, max}")
    cutoff_hz: ParamValue = Field(description="cut-off of W_T, Hz; a number or {value, vary, min, max}")


class UncertaintySpec(Spec):
    """A multiplicative plant-uncertainty weight ``w_G`` (Eielsen eq. 13-15): ``|w_G|`` as a table or a ``tf``."""

    table: tuple[tuple[PositiveFloat, NonNegativeFloat], ...] | None = Field(
        None, description="[[f_hz, |w_G|], ...] (log-log interpolation, end values held)")
    tf: WeightTfSpec | None = Field(None, description="w_G(s) as {num, den}")

    @model_validator(mode="after")
    def _one(self) -> UncertaintySpec:
        if (self.table is None) == (self.tf is None):
            raise ValueError("give table or tf")
        if self.table is not None:
            fs = [f for f, _ in self.table]
            if len(fs) < 2 or any(b <= a for a, b in zip(fs, fs[1:], strict=False)):
                raise PathError("table", "expected at least two rows with strictly increasing frequencies")
        return self


class ReferenceShapeSpec(Spec):
    """The periodic reference ``delta_s: auto`` is tuned for (Eielsen eq. 27)."""

    shape: Literal["triangle", "sine"] = Field("triangle", description="triangle (modified, Sec. IV-B) or sine")
    smooth: Annotated[float, BeforeValidator(_number), Field(ge=0, lt=1)] = Field(
        0.1, description="fraction of each period of the triangle replaced by an interpolating polynomial")


class RepetitiveSpec(Spec):
    """``repetitive``: a plug-in repetitive controller on the error (Eielsen et al. eq. 5, 11).

    ``Gamma = R e^{-Tp~ s} / (1 - Q e^{-Tp~ s})``, ``R = W_T^-1 Q``, ``Tp~ = Tp - delta``; the
    controller becomes ``C (1 + Gamma)``. Sampled: the delay is ``N0`` samples and a first-order
    Thiran all-pass for the fraction (unit gain, exact DC group delay), ``Q`` and ``R`` by Tustin.
    """

    period_s: PositiveFloat | None = Field(None, description="period Tp of the reference, s")
    f_p_hz: PositiveFloat | None = Field(None, description="or its fundamental frequency, Hz")
    q: ButterworthSpec = Field(description="Q: unity-gain Butterworth low-pass (order, cutoff_hz)")
    w_t: WtSpec = Field(description="W_T (order, k_t, cutoff_hz)")
    delta_s: Union[NonNegativeFloat, Literal["auto"]] = Field(
        "auto", description="delta of Tp~ = Tp - delta, s; auto: minimise J(delta) of eq. (27) for the reference")
    reference: ReferenceShapeSpec = Field(ReferenceShapeSpec(), description="the reference delta auto is tuned for")
    uncertainty: UncertaintySpec | None = Field(None, description="w_G for the robust criterion (15)")

    @model_validator(mode="after")
    def _period(self) -> RepetitiveSpec:
        if (self.period_s is None) == (self.f_p_hz is None):
            raise ValueError("give period_s or f_p_hz")
        if self.w_t.order > self.q.order:
            raise PathError("w_t.order", f"R = W_T^-1 Q must be proper: w_t.order <= q.order ({self.q.order})")
        if self.delta_s != "auto" and self.delta_s >= self.period:
            raise PathError("delta_s", f"expected delta below the period ({self.period} s)")
        return self

    @property
    def period(self) -> float:
        """``Tp`` in s."""
        return float(self.period_s) if self.period_s is not None else 1.0 / float(self.f_p_hz)


class PidSpec(Spec):
    """``kind: pid`` -- ``k_p + k_i/s + k_d s/(1 + s T_f)`` on the position error."""

    kind: Literal["pid"]
    k_p: ParamValue = Field(0.0, description="proportional gain, V/m")
    k_i: ParamValue = Field(0.0, description="integral gain, V/(m s)")
    k_d: ParamValue = Field(0.0, description="derivative gain, V s/m")
    T_f: ParamValue = Field(1e-4, description="derivative filter time constant, s")
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation")
    repetitive: RepetitiveSpec | None = Field(None, description="a plug-in repetitive controller on the error")

    @model_validator(mode="after")
    def _some_gain(self) -> PidSpec:
        if all(param_value(getattr(self, k)) == 0 for k in ("k_p", "k_i", "k_d")):
            raise ValueError("all gains are zero: the loop would be open")
        if param_value(self.T_f) <= 0:
            raise PathError("T_f", "expected a positive filter time constant")
        return self


class LeadLagStageSpec(Spec):
    """One section ``(T s + 1)/(D T s + 1)``: a lead for ``0 < D < 1``, a lag for ``D > 1``."""

    T: ParamValue = Field(description="time constant, s")
    D: ParamValue = Field(description="pole/zero ratio, 1")


class LeadLagSpec(Spec):
    """``kind: lead_lag`` -- Okyay et al. eq. (7): ``K_p (T_a s + 1)/(D_a T_a s + 1) (T_d s + 1)/(D_d T_d s + 1)``."""

    kind: Literal["lead_lag"]
    K_p: ParamValue = Field(description="gain, V/m")
    lead: LeadLagStageSpec | None = Field(None, description="lead section (0 < D < 1)")
    lag: LeadLagStageSpec | None = Field(None, description="lag section (D > 1)")
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation")
    repetitive: RepetitiveSpec | None = Field(None, description="a plug-in repetitive controller on the error")

    @model_validator(mode="after")
    def _nonzero(self) -> LeadLagSpec:
        if param_value(self.K_p) == 0:
            raise PathError("K_p", "a zero gain opens the loop")
        return self


class DampingPiSpec(Spec):
    """``kind: damping_pi`` -- Eielsen et al. eq. (16)-(18): ``W(s) (k_p s + k_i)/s W(s)``.

    ``W = w_c^2/(s^2 + sqrt(2) w_c s + w_c^2)`` (second-order Butterworth, the
    anti-aliasing and reconstruction filters with a common cut-off).
    """

    kind: Literal["damping_pi"]
    k_p: ParamValue = Field(description="proportional (damping) gain, V/m")
    k_i: ParamValue = Field(description="integral gain, V/(m s)")
    cutoff_hz: ParamValue = Field(description="cut-off of the Butterworth filters W_a = W_r, Hz")
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation")
    repetitive: RepetitiveSpec | None = Field(None, description="a plug-in repetitive controller on the error")


class TransferFunctionControllerSpec(TransferFunctionForm):
    """``kind: transfer_function`` -- a given controller on the position error (V/m).

    ``C(s)`` as ``num``/``den`` or ``zeros``/``poles``/``gain``, discretised by
    ``discretization``; or, with ``Ts`` (s), a given ``C(z)``.
    """

    kind: Literal["transfer_function"]
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation of C(s)")
    repetitive: RepetitiveSpec | None = Field(None, description="a plug-in repetitive controller on the error")

    @model_validator(mode="after")
    def _one_form(self) -> TransferFunctionControllerSpec:
        a = self.num is not None and self.den is not None
        b = self.poles is not None
        if a == b:
            raise ValueError("give num and den, or poles (with zeros and gain)")
        if a and not any(self.num):
            raise PathError("num", "a zero numerator is no controller")
        if a and not any(self.den):
            raise PathError("den", "the denominator is zero")
        if b and self.gain == 0:
            raise PathError("gain", "a zero gain is no controller")
        return self


DiagEntry = Union[NonNegativeFloat, Weight]
Matrix = tuple[tuple[Real, ...], ...]


class ModelReductionSpec(Spec):
    """The design model: the plant's realisation, or its balanced truncation to ``order`` states."""

    order: PositiveInt | None = Field(None, description="balanced truncation of the (stable) plant to this many "
                                                        "states before the design; none: the plant's realisation")


class StateFeedbackSpec(Spec):
    """Weights common to ``lqr`` and ``lqg``: a discrete LQR on the ZOH-discretised design model.

    The states are those of the design model: the plant's own states as written (a ``state_space``
    plant's ``x``, the section states of a ``transfer_function``, each mode's displacement and
    velocity of a ``modal`` plant), in the order ``nanotune describe`` lists, or with
    ``model.order`` the balanced states ordered by Hankel singular value (largest first). An input
    delay adds the past inputs ``u[k-l] ... u[k-1]`` as further states of the design model (MATLAB's
    ``absorbDelay``); ``Q``, ``N`` and ``W`` are given on the plant's states and carry no weight on
    them (a full ``n + l`` matrix weighs them too).
    ``weights: continuous`` reads ``Q``, ``R``, ``N`` as the weights of ``int x'Qx + 2x'Nu + u'Ru dt``
    (MATLAB ``lqrd``) and ``W``, ``V`` as continuous intensities (MATLAB ``kalmd``: ``Wd = int e^{At} G W
    G' e^{A't} dt``, ``Vd = V/Ts``); ``discrete`` (default) as MATLAB ``dlqr``/``dlqe``.
    """

    weights: Literal["discrete", "continuous"] = Field(
        "discrete", description="discrete (dlqr/dlqe) or continuous (lqrd/kalmd) weights; continuous needs a "
                                "continuous plant")
    Q: Union[tuple[DiagEntry, ...], Matrix] = Field(
        description="state weight of sum x'Qx + 2x'Nu + u'Ru: its diagonal (one entry per design-model state, "
                    "each a number >= 0 or {value, vary, min, max}) or the full symmetric matrix")
    R: WeightValue = Field(description="input weight, 1/V^2 (a number or {value, vary, min, max})")
    N: tuple[Real, ...] | None = Field(
        None, description="cross weight of 2 x'Nu (MATLAB dlqr's N), one entry per design-model state, V^-1 per "
                          "state unit; [Q, N; N', R] must be positive semidefinite")
    integrator: WeightValue | None = Field(
        None, description="weight on an integrator state z[k+1] = z[k] + Ts (x_d - x_meas), 1/(m s)^2; "
                          "the reference then enters through the steady state (as lqg_i), not through N")
    precompensator: Union[Literal["dc"], Real] = Field(
        "dc", description="reference gain N of u = -K x + N x_d (V/m): dc = unit DC gain of the design "
                          "model's closed loop, or a number (ignored with integrator)")
    model: ModelReductionSpec = Field(ModelReductionSpec(), description="the design model")


class LqrSpec(StateFeedbackSpec):
    """``kind: lqr`` -- discrete state feedback ``u = -K x + N x_d`` with every plant state measured.

    For analysis (the LQR row of Antoniak et al., Table I): the loop
    measures the plant's states exactly, without noise or filters, at the
    sampling instants. Its sensitivity ``S`` to an output disturbance is 1
    (nothing measures the position); the loop broken at the plant input,
    its margins and ``1/(1 + L)`` are the figures of a state feedback.
    """

    kind: Literal["lqr"]


class LqgSpec(StateFeedbackSpec):
    """``kind: lqg`` -- discrete LQR plus a Kalman filter on the measured outputs, on any plant.

    The filter's model is ``x[k+1] = Phi x + Gamma u + w``, ``y = C x + v``
    with ``cov(w) = W`` (per state of the design model) and ``cov(v) = V``
    (per measured output: the position, m^2, and a measured current, A^2).
    """

    kind: Literal["lqg"]
    W: Union[tuple[DiagEntry, ...], Matrix] = Field(
        description="process-noise covariance: its diagonal (one entry per design-model state, or per column of G) "
                    "or the full matrix")
    V: Union[WeightValue, tuple[WeightValue, ...]] = Field(
        description="measurement-noise covariance per measured output (m^2, A^2)")
    G: Matrix | None = Field(
        None, description="process-noise input matrix of x[k+1] = Phi x + Gamma u + G w (MATLAB dlqe's G), design-model "
                          "states x noise inputs; default the identity (noise on every state)")
    noise_cross: Matrix | None = Field(
        None, description="cross covariance E[w v'] of process and measurement noise (MATLAB kalman's N), noise "
                          "inputs x measured outputs; discrete weights only")
    estimator: Literal["predictor", "current"] = Field("predictor", description="predictor or current form")


class WeightShapeSpec(Spec):
    """A first-order weight through three points (as MATLAB ``makeweight``).

    ``W(s) = (h s + d w0)/(s + w0)``, ``d`` and ``h`` the DC and high-frequency
    gains, ``w0`` such that ``|W(j crossover)| = 1``; ``d`` and ``h`` lie on
    opposite sides of 0 dB.
    """

    dc_gain_db: Real = Field(description="gain at DC, dB")
    hf_gain_db: Real = Field(description="gain at high frequency, dB")
    crossover_rad_s: PositiveFloat = Field(description="frequency of 0 dB, rad/s")

    @model_validator(mode="after")
    def _sides(self) -> WeightShapeSpec:
        if self.dc_gain_db * self.hf_gain_db >= 0:
            raise ValueError("dc_gain_db and hf_gain_db must lie on opposite sides of 0 dB")
        return self


WeightFn = Union[WeightShapeSpec, WeightTfSpec, PositiveFloat]


class MixsynSpec(Spec):
    """``kind: mixsyn`` -- H-infinity mixed-sensitivity synthesis on the position error.

    Minimises ``gamma = ||[W1 S; W2 K S; W3 T]||_inf`` (python-control ``mixsyn``,
    needs slycot: ``pip install "nanotune[hinf]"``) on the continuous plant's
    position path (the design model), then discretises ``K(s)``; ``order``
    reduces ``K`` by balanced truncation first. Each weight is a transfer
    function, a first-order shape or a constant; W2 and W3 may be omitted.
    """

    kind: Literal["mixsyn"]
    W1: WeightFn = Field(description="weight on S (performance)")
    W2: WeightFn | None = Field(None, description="weight on K S (control effort)")
    W3: Union[WeightFn, Literal["inverse_W1"]] | None = Field(
        None, description="weight on T (robustness); inverse_W1 for W1^-1 as Antoniak et al.")
    synthesis: Literal["sampled", "continuous"] | None = Field(
        None, description="sampled: on the ZOH-discretised model in the w-plane (gamma of the sampled loop; the "
                          "default in the hybrid and discrete domains); continuous: on G(s), then discretised")
    gamma_tolerance: Annotated[float, BeforeValidator(_number), Field(ge=0, le=1)] = Field(
        0.01, description="the central controller at gamma = (1 + tolerance) gamma_opt (0: the optimum, where a "
                          "controller pole escapes towards infinity)")
    order: PositiveInt | None = Field(None, description="reduce the controller to this order (balanced truncation)")
    model: ModelReductionSpec = Field(ModelReductionSpec(), description="the design model")
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation of K(s) "
                                               "(synthesis: continuous; a sampled one maps back by Tustin)")
    repetitive: RepetitiveSpec | None = Field(None, description="a plug-in repetitive controller on the error")


ControllerSpec = Annotated[Union[LqgISpec, CascadeSpec, CascadeKfSpec, PidSpec, LeadLagSpec, DampingPiSpec,
                                 TransferFunctionControllerSpec, LqrSpec, LqgSpec, MixsynSpec],
                           Field(discriminator="kind")]


class GridSpec(Spec):
    """Frequency grid of the analysis (log-spaced, refined at resonances)."""

    f_min_hz: PositiveFloat = Field(0.1, description="lowest frequency, Hz")
    f_max_hz: PositiveFloat | None = Field(None, description="highest frequency, Hz (default: Nyquist)")
    points: Annotated[int, BeforeValidator(_integer), Field(ge=50, le=200000)] = Field(
        2000, description="log-spaced points (50 ... 200000)")


class AnalysisSpec(Spec):
    """``analysis``: grid, rms band, domain and bandwidth definition."""

    grid: GridSpec = Field(GridSpec(), description="frequency grid")
    f1_hz: PositiveFloat = Field(1.0, description="lower limit of the rms band, Hz")
    f2_hz: PositiveFloat | None = Field(None, description="upper limit of the rms band, Hz (default: Nyquist)")
    domain: Literal["hybrid", "discrete", "continuous"] = Field(
        "hybrid", description="hybrid (plant at s with the hold, controller at z), discrete (ZOH plant at z) or "
                              "continuous (C(s), no hold)")
    bandwidth: Literal["t", "s"] = Field(
        "t", description="t: first -3 dB fall of |T| (main paper); s: first -3 dB rise of |S| (XY-stage and "
                         "damping-PI papers); the one the cost's e1 uses")


class RobustTargetSpec(Spec):
    """``targets.robust``: the constraints must also hold on plants drawn as ``nanotune robust`` draws them."""

    samples: PositiveInt = Field(8, description="drawn plants, fixed for the whole run")
    spread: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=1)] = Field(
        0.1, description="relative half-width of the uniform draw, 1")
    parameters: tuple[str, ...] | None = Field(None, description="plant parameters to vary (default: all physical "
                                                                 "ones; for transfer-function plants the gain and "
                                                                 "each pole/zero frequency and damping)")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="seed of the draw")


class TargetsSpec(Spec):
    """``targets``: the cost ``optimize`` minimises, the targets it must meet and its constraints.

    ``cost: deb`` (default) is Table I, ``J = sum_k (e_k/w_k)^2``; ``cost:
    flatness`` is Eielsen eq. (22), ``||1 - |T|||_2`` over ``flatness_band_hz``;
    ``cost: rc_filter`` is Eielsen eq. (24), ``J_T = ||1 - W_T^-1 T||_inf`` of a
    repetitive controller's ``w_t`` (``k_t`` and ``cutoff_hz`` vary; the loop
    without the RC is fixed).
    The constraints (all optional) are hard constraints of the interior-point
    solver, evaluated with the loop broken at the plant input; with ``robust``
    they hold on the nominal plant and on every drawn plant.
    """

    cost: Literal["deb", "flatness", "rc_filter"] = Field(
        "deb", description="deb (Table I), flatness (Eielsen eq. 22) or rc_filter (Eielsen eq. 24: "
                           "||1 - W_T^-1 T||_inf over repetitive.w_t, the loop without the RC fixed)")
    flatness_band_hz: tuple[NonNegativeFloat, PositiveFloat] | None = Field(
        None, description="[f_lo, f_hi] of the flatness cost, Hz (default: the whole grid)")
    f3db_hz: PositiveFloat = Field(700.0, description="bandwidth target f3dB_d, Hz")
    x_rms_max_m: PositiveFloat = Field(1e-9, description="rms error limit, m")
    w1: PositiveFloat = Field(10.0, description="normalisation of e1 = f3dB - f3dB_d, Hz")
    w2: PositiveFloat = Field(1e-9, description="normalisation of e2 = max(0, x_rms - x_rms_max), m")
    w3: PositiveFloat = Field(1.0, description="normalisation of e3 = ||T||inf, dB")
    w4: PositiveFloat = Field(2.0, description="normalisation of e4 = ||S||inf, dB")
    w5: PositiveFloat = Field(5e-3, description="normalisation of e5 = |S(j 2 pi 1 Hz)|, 1")
    f3db_tol_hz: PositiveFloat | None = Field(None, description="the f3dB target is met within this, Hz "
                                                                "(default: 1 % of f3db_hz)")
    modulus_margin_min: Annotated[float, BeforeValidator(_number), Field(gt=0, le=1)] | None = Field(
        None, description="constraint: min over frequency of |1 + L| (budget.json modulus_margin), 1")
    disk_margin_min: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=2)] | None = Field(
        None, description="constraint: symmetric disk margin alpha (budget.json disk_margin.alpha), 1")
    phase_margin_min_deg: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=180)] | None = Field(
        None, description="constraint: the smallest phase margin over all gain crossings, deg")
    gain_margin_min_db: PositiveFloat | None = Field(
        None, description="constraint: the smallest gain margin over all phase crossings, dB")
    robust: RobustTargetSpec | None = Field(None, description="the constraints also on drawn plants")

    @property
    def constrained(self) -> bool:
        """Whether any constraint is set."""
        return any(v is not None for v in (self.modulus_margin_min, self.disk_margin_min,
                                           self.phase_margin_min_deg, self.gain_margin_min_db, self.robust))

    @model_validator(mode="after")
    def _band(self) -> TargetsSpec:
        if self.flatness_band_hz is not None and not self.flatness_band_hz[0] < self.flatness_band_hz[1]:
            raise PathError("flatness_band_hz", "expected [f_lo, f_hi] with f_lo < f_hi")
        return self


class FitMeasurementSpec(Spec):
    """A measured FRF for ``fit``."""

    file: str = Field(description="FRF CSV file, relative to the config")
    transfer: Literal["u_pwm->i_vca", "u_pwm->x"] = Field(
        description="u_pwm->i_vca (A/V) or u_pwm->x (m/V); for the vca_only model the input is the coil voltage")
    f_min_hz: PositiveFloat | None = Field(None, description="lowest frequency used, Hz")
    f_max_hz: PositiveFloat | None = Field(None, description="highest frequency used, Hz")
    weight: PositiveFloat = Field(1.0, description="weight of this measurement, 1")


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
    weighting: Literal["none", "coherence"] = Field("none", description="none, or coherence (needs that column)")
    emphasis: Literal["log", "none"] = Field(
        "log", description="log: weight points by sqrt(delta log f) so that dense linear grids do not dominate")
    delay: DelaySpec | None = Field(None, description="an optional fitted delay")


class RobustSpec(Spec):
    """``robust``: Monte-Carlo plant variation of the ``nanotune robust`` command."""

    parameters: tuple[str, ...] | None = Field(None, description="plant parameter names (default: all but V_s)")
    spread: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=1)] = Field(
        0.15, description="relative half-width of the uniform draw, 1")
    samples: PositiveInt = Field(100, description="number of drawn plants")


MAX_CONTROLLERS = 64
#: the most input-delay samples a plant may have (each is a state of the sampled loop)
MAX_DELAY_SAMPLES = 400


class Config(Spec):
    """A whole nanotune configuration."""

    plant: PlantSpec = Field(description="the plant (kind: vca_stage, transfer_function or state_space)")
    sampling: SamplingSpec = Field(description="the controller's sampling")
    filters: FiltersSpec = Field(FiltersSpec(), description="anti-aliasing filters")
    noise: tuple[NoiseSpec, ...] = Field((), description="uncorrelated noise sources")
    controllers: dict[str, ControllerSpec] = Field(min_length=1, max_length=MAX_CONTROLLERS,
                                                   description=f"controllers by name (at most {MAX_CONTROLLERS})")
    analysis: AnalysisSpec = Field(AnalysisSpec(), description="frequency-domain analysis")
    targets: TargetsSpec = Field(TargetsSpec(), description="the optimisation targets and cost")
    fit: FitSpec | None = Field(None, description="the FRF fit of `nanotune fit`")
    robust: RobustSpec | None = Field(None, description="defaults of `nanotune robust`")

    @model_validator(mode="after")
    def _consistent(self) -> Config:
        _check_parameter_names(self)
        _check_outputs(self)
        _check_vector_lengths(self)
        _check_noise_names(self)
        _check_bands(self)
        _check_delay(self)
        return self

    @property
    def f_nyquist_hz(self) -> float:
        """Nyquist frequency ``1/(2 Ts)`` in Hz."""
        return 0.5 / self.sampling.Ts


def _close_names(name: str, have: list[str]) -> str:
    hint = difflib.get_close_matches(name, have, n=1, cutoff=0.4)
    return f" (did you mean {hint[0]!r}?)" if hint else f" (plant parameters: {', '.join(have)})"


def _check_parameter_names(cfg: Config) -> None:
    have = list(cfg.plant.values())
    rt = cfg.targets.robust
    for i, name in enumerate((rt.parameters or ()) if rt is not None and have else ()):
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


def _check_outputs(cfg: Config) -> None:
    if cfg.plant.n_outputs < 2:
        for i, src in enumerate(cfg.noise):
            if src.location == "current_sensor":
                raise RootError(f"noise.{i}.location", "the plant has no current output for a current_sensor source")
        if cfg.filters.current is not None:
            raise RootError("filters.current", "the plant has no current output to filter")
        for name, c in cfg.controllers.items():
            if isinstance(c, (CascadeSpec, CascadeKfSpec)):
                raise RootError(f"controllers.{name}.kind", f"{c.kind} needs a plant with a current output")
    if getattr(cfg.plant, "Ts", None) is not None and (cfg.filters.current or cfg.filters.position):
        raise RootError("filters", "a discrete plant (plant.Ts) already contains its filters: give none")


def _check_vector_lengths(cfg: Config) -> None:
    n, ny = cfg.plant.n_states, cfg.plant.n_outputs
    states = f"for a {n}-state plant"
    outputs = f"(one per measured output of the plant, {ny})"
    for name, c in cfg.controllers.items():
        if isinstance(c, LqgISpec):
            checks = (("q", c.q, n + 1, states + " plus the integrator"), ("qn", c.qn, n, states),
                      ("rn", c.rn, ny, outputs))
        elif isinstance(c, CascadeKfSpec):
            checks = (("kalman.qn", c.kalman.qn, n, states), ("kalman.rn", c.kalman.rn, ny, outputs))
        else:
            checks = ()
        for key, vec, want, why in checks:
            if len(vec) != want:
                raise RootError(f"controllers.{name}.{key}", f"expected {want} values {why} (got {len(vec)})")


#: at most this many characters in a controller or noise-source name
MAX_NAME = 80


def name_problem(name: str) -> str | None:
    """Why a controller or noise-source name is refused (``None`` when it is fine).

    Names are data: they become folder names, C identifiers, comments and CSV headers (each of
    them sanitised or escaped there), but a NUL, a control character or a path separator in a name
    is a mistake, and ``.``/``..`` would be a path of its own.
    """
    if not name.strip():
        return "a name must not be empty"
    if len(name) > MAX_NAME:
        return f"a name has at most {MAX_NAME} characters (got {len(name)})"
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in name):
        return f"a name must not hold a NUL or another control character (got {name!r})"
    if "/" in name or "\\" in name:
        return f"a name must not hold a path separator (got {name!r})"
    if name.strip() in (".", ".."):
        return f"{name!r} is not a name"
    return None


def _check_noise_names(cfg: Config) -> None:
    names = [s.name for s in cfg.noise]
    dup = {x for x in names if names.count(x) > 1}
    if dup:
        raise RootError("noise", f"noise source names must be unique (repeated: {', '.join(sorted(dup))})")
    for i, n in enumerate(names):
        if (why := name_problem(n)) is not None:
            raise RootError(f"noise.{i}.name", why)
    for n in cfg.controllers:
        if (why := name_problem(n)) is not None:
            raise RootError("controllers", why)


def _check_delay(cfg: Config) -> None:
    delay = getattr(cfg.plant, "delay_s", 0.0)
    n = delay / cfg.sampling.Ts
    if n > MAX_DELAY_SAMPLES:
        raise RootError("plant.delay_s", f"a delay of {delay:g} s is {n:,.0f} samples; at most {MAX_DELAY_SAMPLES} "
                                         "are supported (each is a state of the sampled loop)")


def _check_bands(cfg: Config) -> None:
    fN = cfg.f_nyquist_hz
    g = cfg.analysis.grid
    fmax = g.f_max_hz or fN
    if not g.f_min_hz < fmax:
        raise RootError("analysis.grid", f"f_min_hz must be below f_max_hz ({fmax} Hz)")
    f2 = cfg.analysis.f2_hz or fN
    if cfg.analysis.domain == "discrete" and f2 > fN * (1 + 1e-12):
        raise RootError("analysis.f2_hz", f"the discrete domain ends at the Nyquist frequency ({fN:g} Hz)")
    if not cfg.analysis.f1_hz < f2:
        raise RootError("analysis", f"f1_hz must be below f2_hz ({f2} Hz)")
    if not (g.f_min_hz <= cfg.analysis.f1_hz and f2 <= fmax * (1 + 1e-12)):
        raise RootError("analysis", f"the rms band [{cfg.analysis.f1_hz:g}, {f2:g}] Hz must lie inside the "
                                    f"grid [{g.f_min_hz:g}, {fmax:g}] Hz")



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
