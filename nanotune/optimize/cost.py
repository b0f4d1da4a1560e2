"""The five-term DEB cost of Table I, ``J = sum_k (e_k / w_k)^2`` (eq. 28-30).

- ``e1 = f3dB - f3dB_d`` (Hz), ``f3dB`` interpolated between grid points
  (linear in log f and dB), so that ``J`` is continuous in the weights: read
  off the grid, ``f3dB`` would be a staircase with zero gradient;
- ``e2 = max(0, x_rms - x_rms_max)`` (m), the budget's total rms (eq. 27);
- ``e3 = ||T||_inf`` (dB) and ``e4 = ||S||_inf`` (dB), parabolic peak interpolation;
- ``e5 = |S(j 2 pi 1 Hz)|`` (1), 1 Hz is a grid point.

A design that fails (Riccati check, non-finite figure) gets the finite
penalty :data:`PENALTY` and is counted; an unstable loop gets that penalty
times ``1 + UNSTABLE_SLOPE (rho - 1)`` (capped at ten times), with ``rho``
the closed-loop spectral radius, so that a start in the unstable region
still has a gradient pointing back to stability.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nanotune.analysis import metrics
from nanotune.analysis.loop import close_loop, closed_loop_poles, stability_radius
from nanotune.analysis.repetitive import unstable_roots
from nanotune.budget.deb import band_mask, line_steps
from nanotune.config.schema import LqgISpec, TargetsSpec
from nanotune.design.build import build_controller
from nanotune.design.lqgi import LqgIDesigner
from nanotune.design.repetitive import w_t_inverse
from nanotune.errors import DesignError
from nanotune.optimize.constraints import ConstraintSet
from nanotune.optimize.generic import generic_space, rc_filter_space, with_values
from nanotune.optimize.params import param_space, weights_spec
from nanotune.system import S_FREQ_HZ, System

PENALTY = 1.0e6
UNSTABLE_SLOPE = 1.0e3  # penalty growth per unit of spectral radius above 1
TERMS = ("e1", "e2", "e3", "e4", "e5")


@dataclass(frozen=True)
class CostValue:
    """One evaluation of the cost.

    Attributes
    ----------
    cost : float
        ``J`` (1), or :data:`PENALTY` for a failed design.
    terms : dict
        ``e1`` (Hz), ``e2`` (m), ``e3`` (dB), ``e4`` (dB), ``e5`` (1), or
        ``flatness`` (sqrt(Hz)); empty when failed.
    f3db_hz, rms_m, t_peak_db, s_peak_db, s_1hz : float
        The figures behind the terms (``f3db_hz`` is the bandwidth of
        ``analysis.bandwidth``).
    ok : bool
        ``False`` for a failed design.
    reason : str
        Why it failed.
    margins : dict
        Margin figures of the nominal loop (worst over the drawn plants when constrained robustly):
        ``modulus_margin``, ``disk_margin``, ``phase_margin_deg``, ``gain_margin_db`` (and ``stability``).
    g : numpy.ndarray
        Constraint residuals (``>= 0`` when feasible; empty without constraints).
    """

    cost: float
    terms: dict
    f3db_hz: float
    rms_m: float
    t_peak_db: float
    s_peak_db: float
    s_1hz: float
    ok: bool
    reason: str = ""
    margins: dict = field(default_factory=dict)
    g: np.ndarray = field(default_factory=lambda: np.zeros(0))
    loop: np.ndarray | None = field(default=None, repr=False)

    @property
    def violation(self) -> float:
        """The largest constraint violation (0 when feasible)."""
        return ConstraintSet.violation(self.g)

    def rank(self) -> tuple:
        """Order of preference: feasible before infeasible, then by cost (feasible) or violation (infeasible)."""
        v = self.violation
        return (v > 0, v if v > 0 else self.cost)


def cost_from_figures(f3db_hz: float, rms_m: float, t_peak_db: float, s_peak_db: float, s_1hz: float,
                      t: TargetsSpec) -> tuple[float, dict]:
    """Table I terms and ``J`` from the closed-loop figures.

    Parameters
    ----------
    f3db_hz : float
        Bandwidth in Hz.
    rms_m : float
        Total rms position error in m.
    t_peak_db, s_peak_db : float
        ``||T||_inf`` and ``||S||_inf`` in dB.
    s_1hz : float
        ``|S(j 2 pi 1 Hz)|``.
    t : TargetsSpec
        Targets and normalisation weights.

    Returns
    -------
    cost : float
        ``J``.
    terms : dict
        ``e1`` ... ``e5``.
    """
    e = {"e1": f3db_hz - t.f3db_hz, "e2": max(0.0, rms_m - t.x_rms_max_m), "e3": t_peak_db,
         "e4": s_peak_db, "e5": s_1hz}
    w = (t.w1, t.w2, t.w3, t.w4, t.w5)
    try:
        J = float(sum((e[k] / wk) ** 2 for k, wk in zip(TERMS, w, strict=True)))
    except OverflowError:  # an extreme weight (w1 = 1e-300): a non-finite cost, never a success
        J = float("inf")
    return J, e


class CostFunction:
    """``J(x)`` for the decision variables ``x`` of one controller on a system.

    For ``lqg_i``, ``x`` is the log10 of the varied weights
    (:mod:`nanotune.optimize.params`) and the fast designer is used; for every
    other kind, the varied ``{value, vary, min, max}`` parameters
    (:mod:`nanotune.optimize.generic`).

    The cost is ``targets.cost``: ``deb`` (Table I) or ``flatness``
    (Eielsen eq. 22, ``||1 - |T|||_2`` over ``targets.flatness_band_hz`` with
    the linear frequency measure: ``sqrt(int (1 - |T|)^2 df)`` in sqrt(Hz)).

    Parameters
    ----------
    system : System
        Controller-independent part of the analysis.
    spec : Spec
        The controller being tuned.
    targets : TargetsSpec, optional
        Targets and weights (default: the config's ``targets``).
    """

    def __init__(self, system: System, spec, targets: TargetsSpec | None = None, name: str = "") -> None:
        self.system = system
        self.spec = spec
        self.targets = targets or system.config.targets
        self.lqg = isinstance(spec, LqgISpec)
        if self.lqg:
            if system.sampled.continuous:
                raise DesignError("lqg_i is a sampled design: use domain hybrid or discrete")
            self.space = param_space(spec)
            self.designer = LqgIDesigner(system.plant, system.Ts)
        elif self.targets.cost == "rc_filter":
            self.space = rc_filter_space(spec, f"controllers.{name}" if name else "controller")
        else:
            self.space = generic_space(spec, f"controllers.{name}" if name else "controller")
        f = system.f_hz
        self._band = band_mask(f, system.f1_hz, system.f2_hz)
        self._fb = f[self._band]
        self._i1 = int(np.argmin(np.abs(f - S_FREQ_HZ)))
        self._psd = {s.name: system.psd[s.name][self._band] for s in system.sources}
        band = self.targets.flatness_band_hz or (f[0], f[-1])
        self._flat = band_mask(f, band[0], band[1])
        self._lam = None
        self._locations = tuple({src.location for src in system.sources})
        self.constraints = ConstraintSet(system, self.targets)
        self._t_bar = None
        self.nfev = 0
        self.nfail = 0

    def tuned_spec(self, x: np.ndarray):
        """The controller spec with the values of ``x`` written in."""
        if self.lqg:
            return weights_spec(self.spec, self.space.weights(x))
        return with_values(self.spec, self.space.values(x))

    def controller(self, x: np.ndarray):
        """The designed controller for decision variables ``x``."""
        if self.lqg:
            w = self.space.weights(x)
            return self.designer.design(w["q"], w["R"], w["qn"], w["rn"], self.spec.estimator)
        s = self.system
        return build_controller(self.tuned_spec(x), s.plant, s.Ts, s.sampled.continuous)

    def evaluate(self, x: np.ndarray) -> CostValue:
        """Evaluate design, loop, budget and terms.

        Parameters
        ----------
        x : numpy.ndarray
            log10 of the varied weights.

        Returns
        -------
        CostValue
            The cost and its figures (penalised if the design fails).
        """
        self.nfev += 1
        s = self.system
        try:
            if not np.all(np.isfinite(x)):
                raise DesignError("non-finite weights")
            ctrl = self.controller(x)
            poles = closed_loop_poles(s.sampled, ctrl, s.plant_d)
            rho = stability_radius(poles, s.Ts, s.sampled.continuous)
            if not rho < 1.0:
                # finite, and sloped towards stability so that the solver can walk back out
                pen = PENALTY * (1.0 + min(UNSTABLE_SLOPE * (rho - 1.0), 9.0))
                return self._failed(f"closed loop unstable (spectral radius {rho:.6f})", pen)
            if ctrl.plugin is not None and self.targets.cost != "rc_filter":
                # the poles above are the base loop's: the repetitive loop adds its own roots
                bad, _ = unstable_roots(s.sampled, ctrl)
                if bad:
                    return self._failed(f"repetitive loop unstable ({bad} roots)", PENALTY * (1.0 + min(bad, 9)))
            if self._lam is None:
                self._lam = ctrl.points(s.f_hz)
            G_uy, G_ur = ctrl.freqresp(s.f_hz, self._lam)
            cl = close_loop(s.response, G_uy, G_ur, self._locations, control=False)
            t_db = metrics._db(cl.T)
            s_db = metrics._db(cl.S)
            if s.config.analysis.bandwidth == "s":
                f3 = metrics.first_crossing(s.f_hz, s_db, -3.0, falling=False)
            else:
                f3 = metrics.first_crossing(s.f_hz, t_db, -3.0, falling=True)
            tp, _ = metrics.peak_db(s.f_hz, t_db)
            sp, _ = metrics.peak_db(s.f_hz, s_db)
            s1 = float(np.abs(cl.S[self._i1]))
            tot = np.zeros(self._fb.size)
            lines = 0.0
            for src in s.sources:
                mag = np.abs(cl.sens[src.location][self._band])
                tot += mag**2 * self._psd[src.name]
                if src.lines:
                    lines += float(line_steps(self._fb, mag, src.lines)[-1])
            rms = float(np.sqrt(np.trapezoid(tot, self._fb) + lines))
            if self.targets.cost == "flatness":
                fl = float(np.sqrt(np.trapezoid((1 - np.abs(cl.T[self._flat])) ** 2, s.f_hz[self._flat])))
                J, terms = fl, {"flatness": fl}
            elif self.targets.cost == "rc_filter":
                jt = self._rc_filter_cost(ctrl, x)
                J, terms = jt, {"rc_filter": jt}
            else:
                J, terms = cost_from_figures(f3, rms, tp, sp, s1, self.targets)
            if not np.isfinite(J):
                raise DesignError("non-finite cost (no -3 dB crossing on the grid?)")
            if self.constraints.active:
                mg = self.constraints.figures(ctrl, G_uy, G_ur, cl.loop)
                return CostValue(J, terms, f3, rms, tp, sp, s1, True, "", mg, self.constraints.residuals(mg), cl.loop)
            # without constraints the margins are computed only for the iterates reported (margins_of)
            return CostValue(J, terms, f3, rms, tp, sp, s1, True, "", {}, np.zeros(0), cl.loop)
        except (DesignError, np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
            return self._failed(str(exc))

    def _rc_filter_cost(self, ctrl, x: np.ndarray) -> float:
        """Eielsen eq. (24): ``||1 - W_T^-1 T_bar||_inf`` with ``T_bar`` of the loop without the RC."""
        s = self.system
        if self._t_bar is None:  # the base loop does not change: only W_T varies
            G_uy, G_ur = ctrl.base.freqresp(s.f_hz)
            L = close_loop(s.response, G_uy, G_ur, (), control=False).loop
            self._t_bar = L / (1.0 + L)
        rc = self.tuned_spec(x).repetitive
        return float(np.max(np.abs(1.0 - w_t_inverse(rc, s.f_hz) * self._t_bar)))

    def _failed(self, reason: str, cost: float = PENALTY) -> CostValue:
        self.nfail += 1
        nan = float("nan")
        g = self.constraints.residuals(None) if self.constraints.active else np.zeros(0)
        return CostValue(cost, {}, nan, nan, nan, nan, nan, False, reason, {}, g)

    def __call__(self, x: np.ndarray) -> float:
        """``J(x)``."""
        return self.evaluate(x).cost

    def margins_of(self, v: CostValue) -> dict:
        """The margin figures of an evaluation (computed here when the constraints did not need them)."""
        if v.margins or v.loop is None:
            return v.margins
        return metrics.margin_figures(self.system.f_hz, v.loop)

    def limits(self) -> dict:
        """The constraint limits by figure name (``stability``: ``1 - rho >= 0``)."""
        return dict(self.constraints.limits)
