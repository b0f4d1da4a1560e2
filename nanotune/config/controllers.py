"""Controller specs, one per kind (and the registry the controller union is built from)."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BeforeValidator, Field, model_validator

from nanotune.config.base import (
    DiagEntry,
    Matrix,
    NonNegativeFloat,
    ParamValue,
    PathError,
    PositiveFloat,
    PositiveInt,
    Real,
    Spec,
    WeightValue,
    _integer,
    _number,
    param_value,
)
from nanotune.config.loopshaping import LoopShapingSpec
from nanotune.config.plant import TransferFunctionForm, _degree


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



#: at most this many states in a given state-space controller
MAX_GIVEN_STATES = 400


class StateSpaceControllerSpec(Spec):
    """``kind: state_space`` -- a controller designed elsewhere: its matrices, or a ``controller.json`` of ``export``.

    ``x' = A x + B w, u = C x + D w`` (with ``Ts``, s: ``x[k+1] = A x[k] + B w[k]``) with the inputs
    ``w = [r, y_1, ...]`` -- the reference (m), then the measurements (m, A), as ``export`` writes
    them -- or, with ``inputs: error``, the one input ``e = r - y_1`` (m). ``file`` reads ``A``,
    ``B``, ``C``, ``D``, ``Bu`` and ``Ts`` from a ``controller.json`` (relative to the config). A
    continuous one (no ``Ts``) is discretised by ``discretization``. It needs no plant model: it
    also runs on a measured plant (``plant.kind: frd``).
    """

    kind: Literal["state_space"]
    file: str | None = Field(None, description="a controller.json written by nanotune export (instead of A, B, C, D)")
    A: Matrix | None = Field(None, description="state matrix, n x n (n = 0: a static gain, A: [])")
    B: Matrix | None = Field(None, description="input matrix, n x m (m inputs: r and the measurements, or e)")
    C: Matrix | None = Field(None, description="output row, 1 x n (V per state unit)")
    D: Matrix | None = Field(None, description="feedthrough, 1 x m (V/m, V/A)")
    Bu: tuple[Real, ...] | None = Field(None, description="how the applied (saturated) output enters the state, n "
                                                          "(export's anti-windup; default 0)")
    Ts: PositiveFloat | None = Field(None, description="sample time in s of a discrete controller (must equal "
                                                       "sampling.Ts)")
    inputs: Literal["reference_and_measurements", "error"] = Field(
        "reference_and_measurements", description="reference_and_measurements: w = [r, y_1, ...] (export's form); "
                                                  "error: w = e = r - y_1")
    discretization: DiscretizationSpec = Field(DiscretizationSpec(), description="discretisation of a continuous one")

    @model_validator(mode="after")
    def _shapes(self) -> StateSpaceControllerSpec:
        if any(getattr(self, k) is None for k in "BCD") or self.A is None:
            raise ValueError("give A, B, C and D, or file: a controller.json of nanotune export")
        n = len(self.A)
        if n > MAX_GIVEN_STATES:
            raise PathError("A", f"at most {MAX_GIVEN_STATES} states (got {n})")
        if any(len(r) != n for r in self.A):
            raise PathError("A", f"expected a square matrix ({n} rows of {n})")
        m = len(self.D[0]) if self.D else 0
        if len(self.D) != 1 or m == 0:
            raise PathError("D", "expected one row (the one output u) of at least one input")
        if self.inputs == "error" and m != 1:
            raise PathError("D", f"inputs: error has one input (got {m} columns)")
        if self.inputs != "error" and m < 2:
            raise PathError("D", f"inputs {self.inputs} are the reference and at least one measurement: expected 2 "
                                 f"or more columns (got {m}; inputs: error for a controller of e = r - y)")
        if len(self.B) != n or any(len(r) != m for r in self.B):
            raise PathError("B", f"expected {n} x {m} (states x inputs)")
        if len(self.C) != 1 or len(self.C[0]) != n:
            raise PathError("C", f"expected 1 x {n}")
        if self.Bu is not None and len(self.Bu) != n:
            raise PathError("Bu", f"expected {n} values, one per state")
        return self

    @property
    def n_measurements(self) -> int:
        """The measurements the controller takes."""
        return 1 if self.inputs == "error" else len(self.D[0]) - 1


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


#: the spec class of each controller kind; the ``controllers`` union of :class:`~nanotune.config.model.Config`
#: is built from it (:func:`nanotune.config.model.register_controller_spec` adds a kind and rebuilds the union)
CONTROLLER_SPECS: list[type] = [LqgISpec, CascadeSpec, CascadeKfSpec, PidSpec, LeadLagSpec, DampingPiSpec,
                                TransferFunctionControllerSpec, StateSpaceControllerSpec, LqrSpec, LqgSpec, MixsynSpec,
                                LoopShapingSpec]


def controller_union():
    """The discriminated union (on ``kind``) of every registered controller spec."""
    return Annotated[Union[tuple(CONTROLLER_SPECS)], Field(discriminator="kind")]


ControllerSpec = controller_union()
