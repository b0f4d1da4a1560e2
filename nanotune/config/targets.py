"""The analysis, its grid and the optimisation's targets."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, model_validator

from nanotune.config.base import NonNegativeFloat, PathError, PositiveFloat, PositiveInt, Spec, _integer, _number
from nanotune.config.plant import MeasurementSpec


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


def _measurement_files(v):
    """``measured_frf: [FILE, ...]`` is short for ``{files: [FILE, ...]}`` (a string for one file)."""
    if isinstance(v, str):
        return {"file": v}
    if isinstance(v, (list, tuple)):
        return {"files": list(v)}
    return v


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
    f3db_hz: PositiveFloat | None = Field(700.0, description="bandwidth target f3dB_d, Hz (null: no bandwidth term "
                                                             "e1, as for a loop tuned to crossover_hz)")
    crossover_hz: PositiveFloat | None = Field(
        None, description="target of the open loop's 0 dB crossing (its first fall through |L| = 1), Hz: a cost term "
                          "((f_c - target)/w_crossover_hz)^2; {limit, hard: true}: a constraint f_c >= limit on every "
                          "plant and measured file")
    crossover_hard: bool = Field(False, description="set by crossover_hz: {limit, hard: true}: a constraint, not a "
                                                    "cost term")
    w_crossover_hz: PositiveFloat | None = Field(None, description="normalisation of the crossover term, Hz (default "
                                                                   "10 % of crossover_hz)")
    notch_depth_db_max: Annotated[float, BeforeValidator(_number), Field(le=40)] | None = Field(
        None, description="constraint: |L| at most this (dB, e.g. -10) over every resonance peak of the plant above "
                          "the crossover (crossover_hz, else the start's), on the model and every measured file")
    x_rms_max_m: PositiveFloat | None = Field(
        1e-9, description="rms error limit, in the position unit (default 1 nm for a plant in a length unit, none "
                          "for an angle: give one); {limit, hard: true}: a constraint of the solver instead of the "
                          "cost term e2")
    x_rms_hard: bool = Field(False, description="set by x_rms_max_m: {limit, hard: true}: the rms must hold the "
                                                "limit (an interior-point constraint), not only weigh in the cost")
    w1: PositiveFloat = Field(10.0, description="normalisation of e1 = f3dB - f3dB_d, Hz")
    w2: PositiveFloat | None = Field(
        1e-9, description="normalisation of e2 = max(0, x_rms - x_rms_max), in the position unit (default 1 nm "
                          "in it; the limit itself for an angle)")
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
    measured_frf: Annotated[MeasurementSpec, BeforeValidator(_measurement_files)] | None = Field(
        None, description="the constraints also on measured FRFs of the stage: [FILE, ...] (sampled measurements), "
                          "or {files, measured, ...} as a frd plant; the design is stable on each (Nyquist)")

    @property
    def constrained(self) -> bool:
        """Whether any constraint is set."""
        return self.x_rms_hard or self.crossover_hard or any(
            v is not None for v in (self.modulus_margin_min, self.disk_margin_min, self.phase_margin_min_deg,
                                    self.gain_margin_min_db, self.robust, self.measured_frf, self.notch_depth_db_max))

    @model_validator(mode="before")
    @classmethod
    def _hard_limit(cls, data):
        """``x_rms_max_m: {limit, hard}`` -> ``x_rms_max_m`` and ``x_rms_hard`` (``crossover_hz`` likewise)."""
        for key, flag, unit in (("x_rms_max_m", "x_rms_hard", "m"), ("crossover_hz", "crossover_hard", "Hz")):
            if isinstance(data, dict) and isinstance(data.get(key), dict):
                d = data[key]
                if "limit" not in d or set(d) - {"limit", "hard"}:
                    raise PathError(key, f"expected a number ({unit}) or {{limit: {unit}, hard: true|false}}")
                data = {**data, key: d["limit"], flag: d.get("hard", False)}
        return data

    @property
    def crossover_weight(self) -> float | None:
        """``w_crossover_hz``, by default 10 % of ``crossover_hz`` (``None`` without a crossover target)."""
        if self.crossover_hz is None:
            return None
        return self.w_crossover_hz if self.w_crossover_hz is not None else 0.1 * self.crossover_hz

    @property
    def rms_weight(self) -> float | None:
        """``w2``, or the rms limit itself where neither default applies (an angle with a limit given)."""
        return self.w2 if self.w2 is not None else self.x_rms_max_m

    @model_validator(mode="after")
    def _band(self) -> TargetsSpec:
        if self.x_rms_hard and self.x_rms_max_m is None:
            raise PathError("x_rms_max_m", "a hard rms limit needs its value")
        if self.crossover_hard and self.crossover_hz is None:
            raise PathError("crossover_hz", "a hard crossover limit needs its value")
        if self.flatness_band_hz is not None and not self.flatness_band_hz[0] < self.flatness_band_hz[1]:
            raise PathError("flatness_band_hz", "expected [f_lo, f_hi] with f_lo < f_hi")
        return self
