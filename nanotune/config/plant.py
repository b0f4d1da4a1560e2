"""Plant specs: ``vca_stage``, ``transfer_function``, ``state_space`` (and the registry the plant union is built from)."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BeforeValidator, Field, model_validator

from nanotune.config.base import NonNegativeFloat, PathError, PositiveFloat, Real, Spec, _number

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


class ModeSpec(Spec):
    """One mode of a ``modal`` plant."""

    f_hz: PositiveFloat = Field(description="natural frequency, Hz")
    zeta: Annotated[float, BeforeValidator(_number), Field(gt=0, le=5)] = Field(description="damping ratio, 1")
    gain: Real = Field(description="static compliance g (m per input unit, signed): the mode adds g w^2/(s^2 + "
                                   "2 zeta w s + w^2)")

    @model_validator(mode="after")
    def _nonzero(self) -> ModeSpec:
        if self.gain == 0:
            raise PathError("gain", "a mode of zero gain is not in the response: leave it out")
        return self


class RigidBodySpec(Spec):
    """The rigid-body term ``g_r / s^2`` of a ``modal`` plant."""

    gain: Real = Field(description="acceleration per input, m/(V s^2) (signed)")

    @model_validator(mode="after")
    def _nonzero(self) -> RigidBodySpec:
        if self.gain == 0:
            raise PathError("gain", "a zero rigid-body gain: give rigid_body: null instead")
        return self


#: at most this many modes in a modal plant
MAX_MODES = 40


class ModalPlantSpec(Spec):
    """``plant.kind: modal`` -- a stage as engineers describe it: its modes, a rigid body, a delay.

    ``P(s) = e^{-s delay_s} L(s) (rigid/s^2 + sum_i gain_i w_i^2/(s^2 + 2 zeta_i w_i s + w_i^2) +
    feedthrough)`` with the optional actuator lag ``L(s) = w_a/(s + w_a)``, ``w_a = 2 pi lag_hz``.
    Its states are each mode's displacement (m) and velocity (m/s) -- the rigid body's first, the
    lagged input (V) last -- as ``nanotune describe`` lists them, so that weights name what they
    weigh. ``nanotune fit --model modal`` writes one.
    """

    kind: Literal["modal"]
    modes: tuple[ModeSpec, ...] = Field((), max_length=MAX_MODES, description="the modes (f_hz, zeta, gain)")
    rigid_body: RigidBodySpec | None = Field(None, description="a rigid-body term rigid/s^2 (null: none)")
    feedthrough: Real = Field(0.0, description="a direct term, m per input unit")
    lag_hz: PositiveFloat | None = Field(None, description="an actuator lag w_a/(s + w_a), its cut-off in Hz")
    delay_s: NonNegativeFloat = Field(0.0, description="input delay, s")
    V_s: PositiveFloat | None = Field(None, description="actuator limit, in the plant's input unit (V)")

    @model_validator(mode="after")
    def _something(self) -> ModalPlantSpec:
        if not self.modes and self.rigid_body is None:
            raise PathError("modes", "a modal plant needs at least one mode or a rigid body")
        return self

    def values(self) -> dict:
        """The physical parameters a robustness check varies: each mode's ``f_hz``, ``zeta``, ``gain`` and the rigid gain."""
        out = {}
        for i, m in enumerate(self.modes, 1):
            out.update({f"mode{i}.f_hz": m.f_hz, f"mode{i}.zeta": m.zeta, f"mode{i}.gain": m.gain})
        if self.rigid_body is not None:
            out["rigid.gain"] = self.rigid_body.gain
        return out

    @property
    def n_outputs(self) -> int:
        """Measured outputs (the position)."""
        return 1

    @property
    def n_states(self) -> int:
        """Two per mode and for the rigid body, one for the lag."""
        return 2 * len(self.modes) + (2 if self.rigid_body is not None else 0) + (1 if self.lag_hz else 0)


class FrdDataSpec(Spec):
    """One measured FRF, filled in by the loader from its file: frequencies (Hz) and the complex response."""

    file: str = Field(description="the file it was read from")
    f_hz: tuple[PositiveFloat, ...] = Field(description="frequencies, Hz")
    real: tuple[Real, ...] = Field(description="real part, m per input unit")
    imag: tuple[Real, ...] = Field(description="imaginary part")
    coherence: tuple[Real, ...] | None = Field(None, description="coherence per point, if measured")
    std: tuple[Real, ...] | None = Field(None, description="standard deviation of the response per point, if known")

    @model_validator(mode="after")
    def _consistent(self) -> FrdDataSpec:
        n = len(self.f_hz)
        for key in ("real", "imag", "coherence", "std"):
            v = getattr(self, key)
            if v is not None and len(v) != n:
                raise PathError(key, f"expected {n} values, one per frequency (got {len(v)})")
        if len(set(self.f_hz)) != n:
            raise PathError("f_hz", "a frequency appears twice")
        if n < 10:
            raise PathError("f_hz", f"{n} points: a measured plant needs at least 10")
        if self.coherence is not None and not all(0.0 <= c <= 1.0 for c in self.coherence):
            raise PathError("coherence", "expected values in [0, 1]")
        if self.std is not None and any(s < 0 for s in self.std):
            raise PathError("std", "expected values >= 0")
        return self


class MeasurementSpec(Spec):
    """Measured FRFs of one stage (position per input, m/V) and what they contain.

    A measured plant's, or the measurements ``optimize`` holds a model's design to (``targets.measured_frf``).

    ``file`` (or ``files``: several measurements of one stage, e.g. positions or loads; the figures
    are the worst over them) in the format ``nanotune frf`` writes and ``fit`` reads, relative to the
    config. ``measured`` says what the FRF contains (``sampled``: from the target's command to its
    sampled measurement, hold, delays and filters inside; ``continuous``: an analyser's FRF of the
    analogue plant, to which the loop adds hold, ``delay_s`` and filters). Stability is the Nyquist
    criterion with ``open_loop_unstable`` poles declared.
    """

    file: str | None = Field(None, description="the FRF file (relative to the config)")
    files: tuple[str, ...] | None = Field(None, min_length=1, max_length=32,
                                          description="several FRF files of one stage (the worst case over them)")
    measured: Literal["sampled", "continuous"] = Field(
        "sampled", description="sampled: from the command value to the sampled measurement (hold, delays and "
                               "filters inside); continuous: the analogue plant (the loop adds them)")
    open_loop_unstable: Annotated[int, Field(ge=0, le=20)] = Field(
        0, description="poles of the plant outside the unit circle (right half plane), for the Nyquist criterion")
    integrators: Union[Annotated[int, Field(ge=0, le=4)], Literal["auto"]] = Field(
        "auto", description="poles of the plant at s = 0 (auto: from the slope of the lowest decade of lines with "
                            "coherence >= 0.8; undetermined makes the verdict unknown)")
    delay_s: NonNegativeFloat = Field(0.0, description="an input delay the measurement does not contain (continuous), s")
    gain: Union[Real, tuple[Real, ...]] = Field(
        1.0, description="multiplies each measured FRF: a unit factor (1e-6 for an FRF in um against a config in m), "
                         "or one per file")
    sign: Union[Literal[1, -1], tuple[Literal[1, -1], ...]] = Field(
        1, description="-1 turns a measurement recorded with the opposite sign (a load-side encoder); one per file")
    band_hz: tuple[PositiveFloat, PositiveFloat] | None = Field(
        None, description="[f_lo, f_hi] the measurement is trusted in, Hz (default: from coherence and std)")
    trust_coherence: Annotated[float, Field(ge=0, le=1)] = Field(
        0.5, description="lines with a lower coherence are noise: outside the trusted band")
    data: tuple[FrdDataSpec, ...] | None = Field(
        None, min_length=1, max_length=32,
        description="the measurements: filled in by the loader from the files, or given inline (no file needed)")

    def factor(self, i: int) -> float:
        """The gain times the sign of the ``i``-th measurement."""
        def pick(v):
            return v[i] if isinstance(v, tuple) else v
        return float(pick(self.gain)) * float(pick(self.sign))

    @model_validator(mode="after")
    def _one(self) -> MeasurementSpec:
        n = len(self.paths) if (self.file or self.files or self.data) else 0
        for key in ("gain", "sign"):
            v = getattr(self, key)
            if isinstance(v, tuple) and len(v) != n:
                raise PathError(key, f"expected one value per measurement ({n}), or one for all (got {len(v)})")
        if isinstance(self.gain, tuple) and any(g == 0 for g in self.gain) or self.gain == 0:
            raise PathError("gain", "a gain of zero removes the measurement")
        if self.band_hz is not None and not self.band_hz[0] < self.band_hz[1]:
            raise PathError("band_hz", "expected [f_lo, f_hi] with f_lo < f_hi")
        if self.file is not None and self.files is not None:
            raise ValueError("give file or files, not both")
        if self.file is None and self.files is None and self.data is None:
            raise ValueError("give file or files (or the measurements inline as data)")
        if self.delay_s and self.measured == "sampled":
            raise PathError("delay_s", "a sampled measurement already contains the loop's delays: delay_s is for "
                                       "measured: continuous")
        return self

    @property
    def paths(self) -> tuple[str, ...]:
        """The FRF files (the names of inline data's measurements)."""
        if self.file is not None:
            return (self.file,)
        return tuple(self.files) if self.files is not None else tuple(d.file for d in self.data)


class FrdPlantSpec(MeasurementSpec):
    """``plant.kind: frd`` -- a measured plant: its FRF (position per input, m/V), no model.

    The analysis runs on the measured points in ``[analysis.grid.f_min_hz, f_max_hz]``:
    sensitivities, margins at every crossing, modulus and disk margins, f3dB and each source's
    budget, for every controller that needs no model; the fields are those of a measurement
    (:class:`MeasurementSpec`).
    """

    kind: Literal["frd"]
    V_s: PositiveFloat | None = Field(None, description="actuator limit, in the plant's input unit (V)")

    def values(self) -> dict:
        """Physical parameters (none for a measured plant)."""
        return {}

    @property
    def n_outputs(self) -> int:
        """Measured outputs (the position)."""
        return 1

    @property
    def n_states(self) -> int:
        """A measured plant has no states."""
        return 0


#: the spec class of each plant kind; the ``plant`` union of :class:`~nanotune.config.model.Config` is built from
#: it (:func:`nanotune.config.model.register_plant_spec` adds a kind and rebuilds the union)
PLANT_SPECS: list[type] = [VcaStageSpec, TransferFunctionPlantSpec, StateSpacePlantSpec, ModalPlantSpec, FrdPlantSpec]


def measured_plant_kinds() -> tuple[str, ...]:
    """The plant kinds that are measurements (their spec a :class:`MeasurementSpec`: files read into ``data``)."""
    return tuple(a for spec in PLANT_SPECS if issubclass(spec, MeasurementSpec)
                 for a in getattr(spec.model_fields["kind"].annotation, "__args__", ()))


def plant_union():
    """The discriminated union (on ``kind``) of every registered plant spec."""
    return Annotated[Union[tuple(PLANT_SPECS)], Field(discriminator="kind")]


PlantSpec = plant_union()
