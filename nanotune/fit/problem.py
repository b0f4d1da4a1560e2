"""The fit problem: model FRFs as functions of log parameters, and the residual.

Parameters are a :class:`~nanotune.params.ParameterSet`: varied as base-10
logarithms (all are positive and span many decades); an optional delay
``T_d`` (s) enters as ``exp(-s T_d)`` and is varied linearly, scaled by its
upper bound.

Residuals (stacked real and imaginary parts, per point):

- ``log`` (default): ``log(H_model / H_meas)`` = (log-magnitude error in
  nepers, phase error in rad);
- ``relative``: ``(H_model - H_meas) / |H_meas|``;
- ``absolute``: ``H_model - H_meas`` (unit of the transfer).

Point weights: the measurement's ``weight``; ``sqrt(gamma^2 / (1 - gamma^2))``
for coherence weighting (the FRF's signal-to-noise amplitude), ``|H| / std`` for noise weighting
(a periodic measurement's per-line standard deviation; ``auto``: noise where there is a ``std``
column, else coherence where there is one, else none); and for
``emphasis: log`` ``sqrt(delta ln f / mean delta ln f)`` so that a linear FFT
grid does not let its top decade dominate. The measurement weight and the
emphasis are *design* weights (they shape the objective); the coherence
weight is a *noise* weight. The standard errors use the sandwich estimator
for that split (:mod:`nanotune.fit.solve`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.config.schema import FitSpec
from nanotune.errors import FitError, ModelError
from nanotune.frd import Frf
from nanotune.params import Parameter, ParameterSet, make_parameter
from nanotune.plant.statespace import freqresp_matrices
from nanotune.plant.vca import equivalent_parameters, vca_stage

DELAY = "T_d"
AMPLIFIER = {"L1", "R_L1", "C1", "R_C1", "C_s1", "R_s1", "L_eq", "R_L_eq", "C_eq", "R_C_eq", "C_s_eq", "R_s_eq"}
NOT_IN_MODEL = {"constant_inductance": {"G", "R_p"}, "vca_only": AMPLIFIER | {"V_s"}, "eddy_current": set()}
OUTPUT = {"u_pwm->x": 0, "u_pwm->i_vca": 1}
UNITS = {"u_pwm->x": "m/V", "u_pwm->i_vca": "A/V"}


@dataclass(frozen=True)
class Measurement:
    """One FRF with its transfer and weight.

    Attributes
    ----------
    frf : Frf
        The data (inside its band).
    transfer : str
        ``u_pwm->i_vca`` or ``u_pwm->x``.
    weight : float
        Relative weight (1).
    """

    frf: Frf
    transfer: str
    weight: float = 1.0


def point_weights(frf: Frf, weight: float, weighting: str, emphasis: str) -> np.ndarray:
    """Per-point residual weights (see the module docstring).

    Parameters
    ----------
    frf : Frf
        The data.
    weight : float
        Measurement weight.
    weighting : {"none", "coherence", "noise", "auto"}
        Noise weighting (see the module docstring).
    emphasis : {"log", "none"}
        Log-frequency emphasis.

    Returns
    -------
    numpy.ndarray
        Weights, one per frequency point.
    """
    w = np.full(frf.f_hz.size, float(weight))
    if weighting == "auto":  # the per-line noise where measured, else the coherence, else none
        weighting = "noise" if frf.std is not None else "coherence" if frf.coherence is not None else "none"
    if weighting == "coherence" and frf.coherence is None:
        raise FitError(f"{frf.file}: weighting: coherence needs a coherence column in the FRF file")
    if weighting == "noise" and frf.std is None:
        raise FitError(f"{frf.file}: weighting: noise needs a std column in the FRF file (nanotune frf --period-s "
                       "writes one)")
    if weighting == "noise":  # the log residual's noise is std/|H| per line
        snr = np.abs(frf.H) / np.maximum(frf.std, 1e-300 * np.abs(frf.H).max())
        w *= snr / np.median(snr)
    if weighting == "coherence":
        g = np.clip(frf.coherence, 1e-6, 1 - 1e-9)
        snr = np.sqrt(g / (1 - g))
        w *= snr / np.median(snr)
    if emphasis == "log" and frf.f_hz.size > 1:
        lf = np.log(frf.f_hz)
        edges = np.concatenate([[lf[0]], 0.5 * (lf[1:] + lf[:-1]), [lf[-1]]])
        d = np.diff(edges)
        w *= np.sqrt(d / d.mean())
    return w


class ResponseFit:
    """Data, parameters and the weighted residual of a fit of a model's FRF to measured ones.

    Subclasses give :meth:`model_response`; everything else -- the stacked data, the point weights,
    the residual, the parameter vector -- is shared by the grey-box (:class:`FitProblem`) and the
    modal and rational fits (:mod:`nanotune.fit.modal`), and :func:`nanotune.fit.solve.fit` solves
    any of them.

    Parameters
    ----------
    params : ParameterSet
        The varied parameters.
    measurements : list of Measurement
        The data.
    model : str
        The model's name (reports).
    residual : str
        ``log``, ``relative`` or ``absolute``.
    weighting, emphasis : str
        See :func:`point_weights`.
    """

    #: the solver's ``ftol``, ``xtol`` and ``gtol``, and its evaluations per parameter (:func:`nanotune.fit.solve.fit`)
    solver_tolerance, nfev_per_parameter = 1e-12, 2000

    def __init__(self, params: ParameterSet, measurements: list[Measurement], model: str, residual: str = "log",
                 weighting: str = "none", emphasis: str = "log") -> None:
        self.space = params
        self.model = model
        self.residual_kind = residual
        self.meas = measurements
        if not measurements:
            raise FitError("no FRF measurements to fit (give --current/--position or fit.measurements)")
        self.f = np.concatenate([m.frf.f_hz for m in measurements])
        self.s = 2j * np.pi * self.f
        self.H = np.concatenate([m.frf.H for m in measurements])
        # design weights (measurement weight, log emphasis) and noise weights (coherence) kept apart: the
        # standard errors assume the residual divided by the design weights has one common variance
        self.w_design = np.concatenate([point_weights(m.frf, m.weight, "none", emphasis) for m in measurements])
        self.w = np.concatenate([point_weights(m.frf, m.weight, weighting, emphasis) for m in measurements])
        self.x0, self.lo, self.hi = params.x0, params.lower, params.upper
        n_par = self.x0.size
        if 2 * self.f.size <= n_par:
            raise FitError(f"{self.f.size} FRF points (x2 for real and imaginary parts) cannot determine "
                           f"{n_par} parameters")

    @property
    def names(self) -> list[str]:
        """Names of the entries of the parameter vector."""
        return list(self.space.names)

    def model_response(self, x: np.ndarray, f_hz: np.ndarray | None = None, out: np.ndarray | None = None,
                       model: str | None = None) -> np.ndarray:
        """The model's FRF at the data points (or at ``f_hz`` for rows ``out``); see the subclasses."""
        raise NotImplementedError

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Weighted residual vector (real and imaginary parts stacked)."""
        try:
            Hm = self.model_response(x)
        except (ModelError, np.linalg.LinAlgError, ValueError):
            return np.full(2 * self.f.size, 1e3)
        if self.residual_kind == "log":
            with np.errstate(all="ignore"):
                r = np.log(Hm / self.H)
        elif self.residual_kind == "relative":
            r = (Hm - self.H) / np.abs(self.H)
        else:
            r = Hm - self.H
        r = r * self.w
        out = np.concatenate([r.real, r.imag])
        return np.where(np.isfinite(out), out, 1e3)


class FitProblem(ResponseFit):
    """Model, parameters and data of one fit of the voice-coil stage.

    Parameters
    ----------
    plant_values : dict
        All plant parameters (per-side or equivalent names), SI units; the
        fixed ones keep these values.
    params : ParameterSet
        The varied plant parameters (log10) and, last, an optional delay ``T_d``
        in s (linear, scaled by its maximum).
    measurements : list of Measurement
        The data.
    model : str
        ``eddy_current``, ``constant_inductance`` or ``vca_only``.
    residual : str
        ``log``, ``relative`` or ``absolute``.
    weighting, emphasis : str
        See :func:`point_weights`.
    delay_s : float
        The (fixed) delay in s when ``T_d`` is not varied.
    """

    def __init__(self, plant_values: dict, params: ParameterSet, measurements: list[Measurement],
                 model: str = "eddy_current", residual: str = "log", weighting: str = "none", emphasis: str = "log",
                 delay_s: float = 0.0) -> None:
        self.values = dict(plant_values)
        self.varied = [n for n in params.names if n != DELAY]
        self.fixed_delay_s = float(delay_s)
        self.fit_delay = DELAY in params.names
        super().__init__(params, measurements, model, residual, weighting, emphasis)
        self.out = np.concatenate([np.full(m.frf.f_hz.size, OUTPUT[m.transfer]) for m in measurements])

    def params(self, x: np.ndarray) -> dict:
        """All plant values for a parameter vector."""
        vals = dict(self.values)
        vals.update({n: v for n, v in self.space.values(x).items() if n != DELAY})
        return vals

    def delay_s(self, x: np.ndarray) -> float:
        """The delay in s for a parameter vector."""
        if self.fit_delay:
            return self.space.values(x)[DELAY]
        return self.fixed_delay_s

    def model_response(self, x: np.ndarray, f_hz: np.ndarray | None = None, out: np.ndarray | None = None,
                       model: str | None = None) -> np.ndarray:
        """Model FRF at the data points (or at ``f_hz`` for output rows ``out``).

        Parameters
        ----------
        x : numpy.ndarray
            Parameter vector.
        f_hz : numpy.ndarray, optional
            Frequencies in Hz (default: the data's).
        out : numpy.ndarray, optional
            Output index per frequency (0: x, 1: i_vca).
        model : str, optional
            Model override.

        Returns
        -------
        numpy.ndarray
            Complex response.
        """
        s = self.s if f_hz is None else 2j * np.pi * np.asarray(f_hz, dtype=float)
        out = self.out if out is None else out
        P = vca_stage(equivalent_parameters(self.params(x)), model or self.model)
        # one batched solve for the whole data set; both outputs come from the same solve
        X = freqresp_matrices(P.A, P.B, np.eye(P.n), np.zeros((P.n, 1)), s)[:, :, 0]
        H = np.einsum("fn,fn->f", P.C[out], X)
        Td = self.delay_s(x)
        if Td:
            H = H * np.exp(-s * Td)
        return H


def build_problem(cfg, meas: list[Measurement], model: str) -> FitProblem:
    """The fit problem of a config for one model.

    Parameters
    ----------
    cfg : Config
        Validated config with a ``fit`` section (or none: nothing varied).
    meas : list of Measurement
        The data.
    model : str
        ``eddy_current``, ``constant_inductance`` or ``vca_only``.

    Returns
    -------
    FitProblem
        Parameters varied are those of ``fit.parameters`` with ``vary`` that exist in the model.
    """
    fs = cfg.fit or FitSpec()
    values = cfg.plant.values()
    params = []
    for name, ps in fs.parameters.items():
        if not ps.vary or name in NOT_IN_MODEL[model]:
            if ps.value is not None:
                values[name] = ps.value
            continue
        v = ps.value if ps.value is not None else values[name]
        params.append(make_parameter(name, v, True, ps.min, ps.max, "parameter", f"fit.parameters.{name}"))
    d = fs.delay
    if d is not None and d.vary:
        params.append(Parameter(DELAY, d.value, True, d.min, d.max, log=False))
    if not params:
        raise FitError("nothing to fit: no parameter of fit.parameters is varied")
    return FitProblem(values, ParameterSet(tuple(params)), meas, model, fs.residual, fs.weighting, fs.emphasis,
                      d.value if d is not None else 0.0)
