"""Typed, frozen configuration specs (pure data, no file access).

Units are SI throughout and given per field. Unknown keys are rejected.
A library user can build these objects in Python and run the whole pipeline
without a YAML file.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt, model_validator

from nanotune.plant.vca import VcaParameters


class Spec(BaseModel):
    """Base of every spec: frozen, unknown keys forbidden."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Param(Spec):
    """A tunable scalar in lmfit's shape ``{value, vary, min, max}`` (bounds may be 0)."""

    value: float
    vary: bool = True
    min: float | None = None
    max: float | None = None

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

    value: PositiveFloat
    min: PositiveFloat | None = None
    max: PositiveFloat | None = None


WeightValue = Union[PositiveFloat, Weight]


def param_value(p) -> float:
    """The numeric value of a plain or ``{value, ...}`` parameter or weight."""
    return float(p.value) if isinstance(p, Param) else float(p)



_EQUIV = (("L1", "L_eq", 2.0), ("R_L1", "R_L_eq", 2.0), ("C1", "C_eq", 0.5),
          ("R_C1", "R_C_eq", 2.0), ("C_s1", "C_s_eq", 0.5), ("R_s1", "R_s_eq", 1.0))


class VcaStageSpec(Spec):
    """``plant.kind: vca_stage`` -- switched amplifier, VCA with eddy currents, flexure.

    Output-filter components are given either per side (``L1`` H, ``R_L1`` Ohm,
    ``C1`` F, ``R_C1`` Ohm, ``C_s1`` F, ``R_s1`` Ohm; converted with
    ``L' = 2 L1, R'_L = 2 R_L1, C' = C1/2, R'_C = 2 R_C1, C'_s = C_s1/2,
    R'_s = R_s1``) or as the one-sided equivalents (``L_eq`` ... ``R_s_eq``).
    """

    kind: Literal["vca_stage"]
    model: Literal["eddy_current", "constant_inductance", "vca_only"] = "eddy_current"
    L1: PositiveFloat | None = None
    R_L1: PositiveFloat | None = None
    C1: PositiveFloat | None = None
    R_C1: PositiveFloat | None = None
    C_s1: PositiveFloat | None = None
    R_s1: PositiveFloat | None = None
    L_eq: PositiveFloat | None = None
    R_L_eq: PositiveFloat | None = None
    C_eq: PositiveFloat | None = None
    R_C_eq: PositiveFloat | None = None
    C_s_eq: PositiveFloat | None = None
    R_s_eq: PositiveFloat | None = None
    R_vca: PositiveFloat = Field(description="coil resistance, Ohm")
    G: PositiveFloat = Field(description="eddy-current magnetic inductance, 1/Ohm")
    N: PositiveFloat = Field(description="coil windings, 1")
    R_p: PositiveFloat = Field(description="parallel reluctance, 1/H")
    R_m: PositiveFloat = Field(description="main reluctance, 1/H")
    k_m: PositiveFloat = Field(description="motor constant, N/A")
    m: PositiveFloat = Field(description="mover mass, kg")
    k: PositiveFloat = Field(description="flexure stiffness, N/m")
    d: PositiveFloat = Field(description="damping, N s/m")
    V_s: PositiveFloat = Field(description="supply voltage, V")

    @model_validator(mode="after")
    def _one_of_each(self) -> VcaStageSpec:
        for side, eq, _ in _EQUIV:
            a, b = getattr(self, side), getattr(self, eq)
            if a is None and b is None:
                raise ValueError(f"give {side} (per side) or {eq} (one-sided equivalent)")
            if a is not None and b is not None:
                raise ValueError(f"give either {side} or {eq}, not both")
        return self

    @property
    def n_states(self) -> int:
        """Order of the plant model."""
        return {"eddy_current": 7, "constant_inductance": 6, "vca_only": 4}[self.model]

    @property
    def n_outputs(self) -> int:
        """Measured outputs (position and coil current)."""
        return 2

    def values(self) -> dict:
        """The physical parameters given (per-side or equivalent names), SI units."""
        return {k: v for k, v in self.model_dump().items() if k not in ("kind", "model") and v is not None}

    def equivalent(self) -> VcaParameters:
        """One-sided equivalent parameters (seed-facts 2)."""
        return equivalent_parameters(self.values())


def equivalent_parameters(values: dict) -> VcaParameters:
    """One-sided equivalent parameters from per-side or equivalent values (seed-facts 2).

    Parameters
    ----------
    values : dict
        ``L1`` or ``L_eq``, ... (one of each pair) and the VCA and mechanical
        parameters, SI units.

    Returns
    -------
    VcaParameters
        ``L' = 2 L1``, ``R'_L = 2 R_L1``, ``C' = C1/2``, ``R'_C = 2 R_C1``,
        ``C'_s = C_s1/2``, ``R'_s = R_s1``; the rest unchanged.
    """
    eq = {}
    for side, name, factor in _EQUIV:
        v = values.get(name)
        eq[name[:-3]] = float(v) if v is not None else float(values[side]) * factor
    rest = {k: float(values[k]) for k in ("R_vca", "G", "N", "R_p", "R_m", "k_m", "m", "k", "d", "V_s")}
    return VcaParameters(**eq, **rest)


class SectionSpec(Spec):
    """A first- or second-order factor ``num(s)/den(s)`` (coefficients, highest power first)."""

    num: Annotated[tuple[float, ...], Field(min_length=1, max_length=3)]
    den: Annotated[tuple[float, ...], Field(min_length=1, max_length=3)]


Root = Union[float, Annotated[tuple[float, float], Field(description="[real, imag]")]]


class TransferFunctionForm(Spec):
    """The ways of writing a transfer function: ``num``/``den`` or ``zeros``/``poles``/``gain``; ``Ts`` for ``z``."""

    num: tuple[float, ...] | None = None
    den: tuple[float, ...] | None = None
    zeros: tuple[Root, ...] | None = None
    poles: tuple[Root, ...] | None = None
    gain: float | None = None
    Ts: PositiveFloat | None = None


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
    sections: tuple[SectionSpec, ...] | None = None
    delay_s: float = Field(0.0, ge=0)
    V_s: PositiveFloat | None = None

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
        """Order of the realisation."""
        from nanotune.plant.realize import tf_plant

        return tf_plant(self).n


class StateSpacePlantSpec(Spec):
    """``plant.kind: state_space`` -- ``A, B, C, D`` (SI units).

    Output 0 is the position, an optional output 1 the actuator current.
    ``Ts`` (s) for a discrete plant, ``delay_s``, ``V_s`` as for ``transfer_function``.
    """

    kind: Literal["state_space"]
    A: tuple[tuple[float, ...], ...]
    B: tuple[tuple[float, ...], ...]
    C: tuple[tuple[float, ...], ...]
    D: tuple[tuple[float, ...], ...] | None = None
    Ts: PositiveFloat | None = None
    delay_s: float = Field(0.0, ge=0)
    V_s: PositiveFloat | None = None

    @model_validator(mode="after")
    def _shapes(self) -> StateSpacePlantSpec:
        n = len(self.A)
        if n == 0 or any(len(r) != n for r in self.A):
            raise ValueError("A must be square and non-empty")
        if len(self.B) != n or any(len(r) != 1 for r in self.B):
            raise ValueError(f"B must be {n} x 1 (one input)")
        if not 1 <= len(self.C) <= 2 or any(len(r) != n for r in self.C):
            raise ValueError(f"C must be 1 x {n} or 2 x {n}")
        if self.D is not None and (len(self.D) != len(self.C) or any(len(r) != 1 for r in self.D)):
            raise ValueError(f"D must be {len(self.C)} x 1")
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
    """``sampling``: ``Ts`` sample time of the controller in s."""

    Ts: PositiveFloat


class FilterSpec(Spec):
    """A first-order anti-aliasing low-pass, ``cutoff_hz`` in Hz."""

    cutoff_hz: PositiveFloat


class FiltersSpec(Spec):
    """``filters``: anti-aliasing low-passes on the current and position measurements (``null``: none)."""

    current: FilterSpec | None = None
    position: FilterSpec | None = None


class AliasingSpec(Spec):
    """``aliasing``: multiply the PSD by ``k_alias = pi cutoff_hz Ts`` (eq. 23)."""

    cutoff_hz: PositiveFloat


class TableFileSpec(Spec):
    """A PSD table in a CSV file with two columns, frequency (Hz) and PSD (unit^2/Hz)."""

    file: str
    points: tuple[tuple[PositiveFloat, PositiveFloat], ...] | None = None


class QuantizationSpec(Spec):
    """Uniform quantisation of step ``lsb`` (unit of the location): white ``lsb^2/12`` over ``0 ... f_N``."""

    lsb: PositiveFloat


class TimeSeriesSpec(Spec):
    """A PSD estimated (Welch) from a sampled signal in a CSV file.

    ``file`` (relative to the config), ``column`` (name or 0-based index of
    the signal, in the unit of the location), ``sample_rate_hz`` or
    ``time_column``; ``nperseg`` (default: the record in 8 segments),
    ``detrend`` (``constant`` or ``linear``). The Hann window's noise-power
    bandwidth is corrected (scipy's ``scaling="density"``), so the PSD
    integrates to the signal's variance.
    """

    file: str
    column: Union[str, int] = 1
    sample_rate_hz: PositiveFloat | None = None
    time_column: Union[str, int, None] = None
    nperseg: PositiveInt | None = None
    detrend: Literal["constant", "linear"] = "constant"
    points: tuple[tuple[PositiveFloat, float], ...] | None = None

    @model_validator(mode="after")
    def _rate(self) -> TimeSeriesSpec:
        if (self.sample_rate_hz is None) == (self.time_column is None):
            raise ValueError("give sample_rate_hz or time_column")
        return self


class NoiseSpec(Spec):
    """A noise source: ``name``, ``location`` and a one-sided PSD.

    The PSD is one of ``white`` (unit^2/Hz), ``table`` (``[[f, psd], ...]`` or
    ``{file: CSV}``), ``quantization`` (``{lsb}``) or ``timeseries`` (Welch of
    a CSV record); ``band_hz: [f_lo, f_hi]`` makes it zero outside that band
    (e.g. an encoder's white noise up to 10 kHz); ``aliasing`` multiplies by
    eq. (23). Units by location: ``current_sensor`` A^2/Hz,
    ``position_sensor``, ``output_disturbance`` and ``reference`` m^2/Hz,
    ``input_voltage`` V^2/Hz.
    """

    name: str = Field(min_length=1)
    location: Literal["current_sensor", "position_sensor", "output_disturbance", "input_voltage", "reference"]
    white: PositiveFloat | None = None
    table: Union[Annotated[tuple[tuple[PositiveFloat, PositiveFloat], ...], Field(min_length=2)],
                 TableFileSpec] | None = None
    quantization: QuantizationSpec | None = None
    timeseries: TimeSeriesSpec | None = None
    band_hz: tuple[float, float] | None = None
    aliasing: AliasingSpec | None = None
    description: str | None = None

    @model_validator(mode="after")
    def _one_psd(self) -> NoiseSpec:
        given = [x is not None for x in (self.white, self.table, self.quantization, self.timeseries)]
        if sum(given) != 1:
            raise ValueError("give exactly one of white, table, quantization or timeseries")
        pts = self.table_points()
        if pts is not None and self.table is not None:
            fs = [p[0] for p in pts]
            if len(fs) < 2 or any(b <= a for a, b in zip(fs, fs[1:])):
                raise ValueError("table frequencies must be at least two, strictly increasing")
        if self.band_hz is not None and not 0 <= self.band_hz[0] < self.band_hz[1]:
            raise ValueError("band_hz must be [f_lo, f_hi] with 0 <= f_lo < f_hi")
        return self

    def table_points(self) -> tuple | None:
        """The tabulated PSD as ``((f_hz, psd), ...)`` (tables and time series), else ``None``."""
        if self.timeseries is not None:
            return self.timeseries.points
        if self.table is None:
            return None
        if isinstance(self.table, TableFileSpec):
            return self.table.points
        return self.table


class LqgISpec(Spec):
    """``kind: lqg_i`` -- LQR with integrator + Kalman filter, continuous-time weights (Table II).

    ``q``: diagonal of Q, one entry per plant state plus the integrator
    (8 for the eddy-current VCA stage); ``R``: input weight (1/V^2);
    ``qn``: diagonal of the process-noise intensity (one per plant state);
    ``rn``: measurement-noise intensities of ``[x, i]`` (m^2 s, A^2 s).
    Each entry is a number or ``{value, vary, min, max}`` for ``optimize``.
    """

    kind: Literal["lqg_i"]
    q: tuple[WeightValue, ...]
    R: WeightValue = 1.0
    qn: tuple[WeightValue, ...]
    rn: Annotated[tuple[WeightValue, ...], Field(min_length=1, max_length=2)]
    estimator: Literal["predictor", "current"] = "predictor"


class NotchSpec(Spec):
    """Notch of eq. (17b): ``omega_n`` rad/s, depth ``D`` (1), damping ``xi`` (1)."""

    omega_n: PositiveFloat
    D: PositiveFloat
    xi: PositiveFloat


class CurrentPISpec(Spec):
    """Current controller ``C_c = k_i (1 + s T_i)/s * notch`` (eq. 17): ``k_i`` V/(A s), ``T_i`` s."""

    k_i: PositiveFloat
    T_i: PositiveFloat
    notch: NotchSpec | None = None


class PositionPIDSpec(Spec):
    """Position PID ``k_p + k_i/s + k_d s/(1 + s T_t)`` (eq. 18): A/m, A/(m s), A s/m, s."""

    k_p: float = Field(ge=0)
    k_i: float = Field(ge=0)
    k_d: float = Field(ge=0)
    T_t: PositiveFloat


class DiscretizationSpec(Spec):
    """How a continuous controller is discretised: ``tustin`` (optionally ``prewarp_hz``) or ``zoh``."""

    method: Literal["tustin", "zoh"] = "tustin"
    prewarp_hz: PositiveFloat | None = None


class KalmanSpec(Spec):
    """Kalman filter weights (continuous, ``kalmd`` semantics) and estimator form."""

    qn: tuple[PositiveFloat, ...]
    rn: Annotated[tuple[PositiveFloat, PositiveFloat], Field()]
    estimator: Literal["predictor", "current"] = "predictor"


class CascadeSpec(Spec):
    """``kind: cascade`` -- current PI + notch inside a position PID (CC)."""

    kind: Literal["cascade"]
    current: CurrentPISpec
    position: PositionPIDSpec
    discretization: DiscretizationSpec = DiscretizationSpec()


class CascadeKfSpec(Spec):
    """``kind: cascade_kf`` -- the cascade fed with the Kalman filter's current estimate (CC+KF)."""

    kind: Literal["cascade_kf"]
    current: CurrentPISpec
    position: PositionPIDSpec
    discretization: DiscretizationSpec = DiscretizationSpec()
    kalman: KalmanSpec


ParamValue = Union[float, Param]


class PidSpec(Spec):
    """``kind: pid`` -- ``k_p + k_i/s + k_d s/(1 + s T_f)`` on the position error (V/m, V/(m s), V s/m, s)."""

    kind: Literal["pid"]
    k_p: ParamValue = 0.0
    k_i: ParamValue = 0.0
    k_d: ParamValue = 0.0
    T_f: ParamValue = 1e-4
    discretization: DiscretizationSpec = DiscretizationSpec()


class LeadLagStageSpec(Spec):
    """One section ``(T s + 1)/(D T s + 1)``: a lead for ``0 < D < 1``, a lag for ``D > 1`` (T in s)."""

    T: ParamValue
    D: ParamValue


class LeadLagSpec(Spec):
    """``kind: lead_lag`` -- Okyay et al. eq. (7): ``K_p (T_a s + 1)/(D_a T_a s + 1) (T_d s + 1)/(D_d T_d s + 1)``.

    ``K_p`` in V/m; ``lead`` (``0 < D < 1``) and ``lag`` (``D > 1``) sections, either optional.
    """

    kind: Literal["lead_lag"]
    K_p: ParamValue
    lead: LeadLagStageSpec | None = None
    lag: LeadLagStageSpec | None = None
    discretization: DiscretizationSpec = DiscretizationSpec()


class DampingPiSpec(Spec):
    """``kind: damping_pi`` -- Eielsen et al. eq. (16)-(18): ``W(s) (k_p s + k_i)/s W(s)``.

    ``W = w_c^2/(s^2 + sqrt(2) w_c s + w_c^2)`` (second-order Butterworth, the
    anti-aliasing and reconstruction filters with a common cut-off
    ``cutoff_hz``); ``k_p`` in V/m, ``k_i`` in V/(m s).
    """

    kind: Literal["damping_pi"]
    k_p: ParamValue
    k_i: ParamValue
    cutoff_hz: ParamValue
    discretization: DiscretizationSpec = DiscretizationSpec()


class TransferFunctionControllerSpec(TransferFunctionForm):
    """``kind: transfer_function`` -- a given controller on the position error.

    ``C(s)`` as ``num``/``den`` or ``zeros``/``poles``/``gain``, discretised by
    ``discretization``; or, with ``Ts`` (s), a given ``C(z)``.
    """

    kind: Literal["transfer_function"]
    discretization: DiscretizationSpec = DiscretizationSpec()

    @model_validator(mode="after")
    def _one_form(self) -> TransferFunctionControllerSpec:
        a = self.num is not None and self.den is not None
        b = self.poles is not None
        if a == b:
            raise ValueError("give num and den, or poles (with zeros and gain)")
        return self


ControllerSpec = Annotated[Union[LqgISpec, CascadeSpec, CascadeKfSpec, PidSpec, LeadLagSpec, DampingPiSpec,
                                 TransferFunctionControllerSpec], Field(discriminator="kind")]


class GridSpec(Spec):
    """Frequency grid: ``f_min_hz``, ``f_max_hz`` (default: Nyquist) in Hz, ``points`` log-spaced."""

    f_min_hz: PositiveFloat = 0.1
    f_max_hz: PositiveFloat | None = None
    points: Annotated[int, Field(ge=50, le=200000)] = 2000


class AnalysisSpec(Spec):
    """``analysis``: grid, rms band ``f1_hz``-``f2_hz`` (default 1 Hz to Nyquist), domain, bandwidth definition.

    ``bandwidth``: ``t`` (first -3 dB fall of ``|T|``, the main paper) or ``s``
    (first -3 dB rise of ``|S|``, the XY-stage and damping-PI papers) -- the
    one the cost's ``e1`` uses.
    """

    grid: GridSpec = GridSpec()
    f1_hz: PositiveFloat = 1.0
    f2_hz: PositiveFloat | None = None
    domain: Literal["hybrid", "discrete", "continuous"] = "hybrid"
    bandwidth: Literal["t", "s"] = "t"


class TargetsSpec(Spec):
    """``targets``: the cost ``optimize`` minimises.

    ``cost: deb`` (default) is Table I with ``f3db_hz`` (Hz), ``x_rms_max_m``
    (m) and weights ``w1``-``w5``; ``cost: flatness`` is Eielsen eq. (22),
    ``||1 - |T|||_2`` over ``flatness_band_hz`` (default: the whole grid).
    """

    cost: Literal["deb", "flatness"] = "deb"
    flatness_band_hz: tuple[float, float] | None = None
    f3db_hz: PositiveFloat = 700.0
    x_rms_max_m: PositiveFloat = 1e-9
    w1: PositiveFloat = 10.0
    w2: PositiveFloat = 1e-9
    w3: PositiveFloat = 1.0
    w4: PositiveFloat = 2.0
    w5: PositiveFloat = 5e-3


class FitMeasurementSpec(Spec):
    """A measured FRF: ``file`` (CSV, relative to the config), ``transfer``, band (Hz), ``weight`` (1).

    ``transfer``: ``u_pwm->i_vca`` (A/V) or ``u_pwm->x`` (m/V); for the
    ``vca_only`` model the input is the coil voltage.
    """

    file: str
    transfer: Literal["u_pwm->i_vca", "u_pwm->x"]
    f_min_hz: PositiveFloat | None = None
    f_max_hz: PositiveFloat | None = None
    weight: PositiveFloat = 1.0


class FitParamSpec(Weight):
    """A plant parameter in the fit, lmfit's shape: start ``value`` (default: the plant's), ``vary``, bounds."""

    value: PositiveFloat | None = None


class DelaySpec(Spec):
    """An FRF delay ``exp(-s T_d)``: ``value``, ``min``, ``max`` in s, ``vary``."""

    value: float = Field(0.0, ge=0)
    vary: bool = True
    min: float = Field(0.0, ge=0)
    max: PositiveFloat = 1e-3


class FitSpec(Spec):
    """``fit``: FRF measurements, the parameters to identify and how.

    ``model``: ``eddy_current``, ``constant_inductance``, ``vca_only`` or ``both``
    (eddy-current and constant-inductance); ``residual``: ``log`` (log-magnitude
    and phase error, default), ``relative`` or ``absolute``; ``weighting``:
    ``none`` or ``coherence``; ``emphasis``: ``log`` (weight each point by
    ``sqrt(delta log f)`` so that dense linear grids do not let the top decade
    dominate) or ``none``; ``delay``: an optional fitted delay.
    """

    model: Literal["eddy_current", "constant_inductance", "vca_only", "both"] = "eddy_current"
    measurements: tuple[FitMeasurementSpec, ...] = ()
    parameters: dict[str, FitParamSpec] = Field(default_factory=dict)
    residual: Literal["log", "relative", "absolute"] = "log"
    weighting: Literal["none", "coherence"] = "none"
    emphasis: Literal["log", "none"] = "log"
    delay: DelaySpec | None = None


class RobustSpec(Spec):
    """``robust``: Monte-Carlo plant variation of the ``nanotune robust`` command.

    ``parameters`` (plant names; default all but ``V_s``), ``spread`` (relative
    half-width of the uniform draw, 1), ``samples``.
    """

    parameters: tuple[str, ...] | None = None
    spread: float = Field(0.15, gt=0, lt=1)
    samples: PositiveInt = 100


class Config(Spec):
    """A whole nanotune configuration."""

    plant: PlantSpec
    sampling: SamplingSpec
    filters: FiltersSpec = FiltersSpec()
    noise: tuple[NoiseSpec, ...] = ()
    controllers: dict[str, ControllerSpec] = Field(min_length=1)
    analysis: AnalysisSpec = AnalysisSpec()
    targets: TargetsSpec = TargetsSpec()
    fit: FitSpec | None = None
    robust: RobustSpec | None = None

    @model_validator(mode="after")
    def _consistent(self) -> Config:
        if self.robust is not None and self.robust.parameters:
            have = list(self.plant.values())
            for i, name in enumerate(self.robust.parameters):
                if name not in have:
                    raise PathError(f"robust.parameters.{i}", f"{name!r} is not a parameter of the plant "
                                                              f"(plant parameters: {', '.join(have)})")
        if self.fit is not None:
            have = list(self.plant.values())
            for name in self.fit.parameters:
                if name not in have:
                    import difflib

                    hint = difflib.get_close_matches(name, have, n=1, cutoff=0.4)
                    extra = f" (did you mean {hint[0]!r}?)" if hint else f" (plant parameters: {', '.join(have)})"
                    raise PathError(f"fit.parameters.{name}", "not a parameter of the plant" + extra)
        ny = self.plant.n_outputs
        if ny < 2:
            for i, src in enumerate(self.noise):
                if src.location == "current_sensor":
                    raise PathError(f"noise.{i}.location", "the plant has no current output for a current_sensor source")
            if self.filters.current is not None:
                raise PathError("filters.current", "the plant has no current output to filter")
            for name, c in self.controllers.items():
                if isinstance(c, (LqgISpec, CascadeSpec, CascadeKfSpec)) and not isinstance(c, LqgISpec):
                    raise PathError(f"controllers.{name}.kind", f"{c.kind} needs a plant with a current output")
        if getattr(self.plant, "Ts", None) is not None and (self.filters.current or self.filters.position):
            raise PathError("filters", "a discrete plant (plant.Ts) already contains its filters: give none")
        n = self.plant.n_states
        for name, c in self.controllers.items():
            states = f"for a {n}-state plant"
            outputs = f"(one per measured output of the plant, {ny})"
            if isinstance(c, LqgISpec):
                checks = (("q", c.q, n + 1, states), ("qn", c.qn, n, states), ("rn", c.rn, ny, outputs))
            elif isinstance(c, CascadeKfSpec):
                checks = (("kalman.qn", c.kalman.qn, n, states), ("kalman.rn", c.kalman.rn, ny, outputs))
            else:
                checks = ()
            for key, vec, want, why in checks:
                if len(vec) != want:
                    raise PathError(f"controllers.{name}.{key}", f"expected {want} values {why} (got {len(vec)})")
        names = [s.name for s in self.noise]
        dup = {x for x in names if names.count(x) > 1}
        if dup:
            raise PathError("noise", f"noise source names must be unique (repeated: {', '.join(sorted(dup))})")
        fN = 0.5 / self.sampling.Ts
        g = self.analysis.grid
        fmax = g.f_max_hz or fN
        if not g.f_min_hz < fmax:
            raise PathError("analysis.grid", f"f_min_hz must be below f_max_hz ({fmax} Hz)")
        f2 = self.analysis.f2_hz or fN
        if not self.analysis.f1_hz < f2:
            raise PathError("analysis", f"f1_hz must be below f2_hz ({f2} Hz)")
        if not (g.f_min_hz <= self.analysis.f1_hz and f2 <= fmax * (1 + 1e-12)):
            raise PathError("analysis", f"the rms band [{self.analysis.f1_hz}, {f2}] Hz must lie inside the grid "
                                        f"[{g.f_min_hz}, {fmax}] Hz")
        return self

    @property
    def f_nyquist_hz(self) -> float:
        """Nyquist frequency ``1/(2 Ts)`` in Hz."""
        return 0.5 / self.sampling.Ts


class PathError(ValueError):
    """A validation error that knows its key path (raised inside validators)."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(f"@{path}@ {message}")
