"""The five-term DEB cost of Table I, ``J = sum_k (e_k / w_k)^2`` (eq. 28-30).

- ``e1 = f3dB - f3dB_d`` (Hz), ``f3dB`` interpolated between grid points
  (linear in log f and dB), so that ``J`` is continuous in the weights: read
  off the grid, ``f3dB`` would be a staircase with zero gradient;
- ``e2 = max(0, x_rms - x_rms_max)`` (m), the budget's total rms (eq. 27);
- ``e3 = ||T||_inf`` (dB) and ``e4 = ||S||_inf`` (dB), parabolic peak interpolation;
- ``e5 = |S(j 2 pi 1 Hz)|`` (1), 1 Hz is a grid point.

A design that fails (Riccati check, non-finite figure) gets the finite
penalty :data:`PENALTY` and is counted; an unstable loop gets that penalty
times ``1 + log(1 + UNSTABLE_SLOPE (rho - 1))``, with ``rho`` the closed-loop
spectral radius, so that a start in the unstable region, however deep, still
has a gradient pointing back to stability.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nanotune.analysis import metrics
from nanotune.analysis.loop import close_loop, closed_loop_poles, stability_radius
from nanotune.analysis.rc_loop import unstable_roots
from nanotune.config.schema import TargetsSpec
from nanotune.deb.integrate import line_indices, line_steps
from nanotune.design.lqgi import LqgIDesigner, lqg_i_weight_gradient
from nanotune.design.repetitive import w_t_inverse
from nanotune.errors import DesignError
from nanotune.kinds import build_controller, controller_kind, repetitive_design
from nanotune.noise.psd import band_mask
from nanotune.optimize import gradient
from nanotune.optimize.constraints import ConstraintSet
from nanotune.optimize.generic import exact_response_derivatives, generic_space, rc_filter_space, with_values
from nanotune.optimize.weights import param_space, weights_spec
from nanotune.pipeline.system import S_FREQ_HZ, System

PENALTY = 1.0e6
UNSTABLE_SLOPE = 1.0e3  # penalty growth per unit of spectral radius above 1
TERMS = ("e1", "e2", "e3", "e4", "e5")
#: relative step of the central differences of a controller's response (decision units)
FD_STEP = 1e-6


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
    grad : numpy.ndarray or None
        ``dJ/dx`` (:mod:`nanotune.optimize.gradient`) when asked for.
    jac : numpy.ndarray or None
        ``dg/dx``, shape ``(len(g), x.size)``, when asked for and every constraint is smooth.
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
    grad: np.ndarray | None = field(default=None, repr=False)
    jac: np.ndarray | None = field(default=None, repr=False)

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
    # no rms target (a plant in an angle without one): e2 is 0 and weighs nothing
    e2 = 0.0 if t.x_rms_max_m is None else max(0.0, rms_m - t.x_rms_max_m)
    e = {"e1": f3db_hz - t.f3db_hz, "e2": e2, "e3": t_peak_db, "e4": s_peak_db, "e5": s_1hz}
    w = (t.w1, t.rms_weight or 1.0, t.w3, t.w4, t.w5)
    try:
        J = float(sum((e[k] / wk) ** 2 for k, wk in zip(TERMS, w, strict=True)))
    except OverflowError:  # an extreme weight (w1 = 1e-300): a non-finite cost, never a success
        J = float("inf")
    return J, e


def _finite(a: np.ndarray) -> np.ndarray:
    """A gradient with its non-finite entries (a figure at a degenerate point, e.g. |S| = 0) set to zero."""
    return np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)


class CostFunction:
    """``J(x)`` for the decision variables ``x`` of one controller on a system.

    For ``lqg_i``, ``x`` is the log10 of the varied weights
    (:mod:`nanotune.optimize.weights`) and the fast designer is used; for every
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
        self.lqg = controller_kind(spec).tuning == "lqg_weights"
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
        self._tw_band = gradient.trapezoid_weights(self._fb)
        self._tw_flat = gradient.trapezoid_weights(f[self._flat])
        self._fd: tuple = (None, None, None)
        self._exact: tuple = (None, None)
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

    @property
    def has_gradient(self) -> bool:
        """Whether :meth:`evaluate` can give ``dJ/dx`` (see :mod:`nanotune.optimize.gradient` for when not)."""
        if self.targets.cost == "rc_filter":
            return False
        if self.lqg:  # the current form's gradient goes through M = Phi^-1 L: not with delay states (Phi singular)
            return not (self.designer.ell and self.spec.estimator == "current")
        return not any(n.startswith("repetitive.") for n in self.space.names)

    def evaluate(self, x: np.ndarray, grad: bool = False) -> CostValue:
        """Evaluate design, loop, budget and terms.

        Parameters
        ----------
        x : numpy.ndarray
            log10 of the varied weights.
        grad : bool
            Also ``dJ/dx`` and, with constraints, ``dg/dx``; requires :attr:`has_gradient`.

        Returns
        -------
        CostValue
            The cost and its figures (penalised if the design fails).
        """
        self.nfev += 1
        s = self.system
        grad = grad and self.has_gradient
        try:
            if not np.all(np.isfinite(x)):
                raise DesignError("non-finite weights")
            ctrl = self.controller(x)
            poles = closed_loop_poles(s.sampled, ctrl, s.plant_d)
            rho = stability_radius(poles, s.Ts, s.sampled.continuous)
            if not rho < 1.0:
                return self._unstable(x, ctrl, rho, grad)
            if ctrl.plugin is not None and self.targets.cost != "rc_filter":
                # the poles above are the base loop's: the repetitive loop adds its own roots
                bad, _ = unstable_roots(s.sampled, ctrl)
                if bad:
                    return self._failed(f"repetitive loop unstable ({bad} roots)", PENALTY * (1.0 + min(bad, 9)),
                                        np.zeros(x.size) if grad else None)
            if self._lam is None:
                self._lam = ctrl.points(s.f_hz)
            G_uy, G_ur = ctrl.freqresp(s.f_hz, self._lam)
            cl = close_loop(s.response, G_uy, G_ur, self._locations, control=False)
            lf = metrics.loop_figures(s.f_hz, cl.T, cl.S)  # the figures of analyse(..., refine=False, probes=False)
            t_db, s_db, tp, sp = lf["t_db"], lf["s_db"], lf["t_peak_db"], lf["s_peak_db"]
            f3 = lf["bandwidth_s_hz"] if s.config.analysis.bandwidth == "s" else lf["f3db_hz"]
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
            dJ = _finite(self._cost_gradient(x, ctrl, cl, G_uy, G_ur, terms, rms, t_db, s_db)) if grad else None
            if self.constraints.active:
                drawn = self.constraints.drawn_loops(ctrl, G_uy, G_ur)
                mg = self.constraints.figures(cl.loop, drawn, self.constraints.probe_loops(ctrl),
                                              self.constraints.measured_loops(ctrl))
                mg["rms_m"] = rms
                gv = self.constraints.residuals(mg)
                jac = None
                if grad:
                    jac = _finite(self._constraint_jacobian(x, ctrl, G_uy, G_ur, cl, drawn, rms))
                return CostValue(J, terms, f3, rms, tp, sp, s1, True, "", mg, gv, cl.loop, dJ, jac)
            # without constraints the margins are computed only for the iterates reported (margins_of)
            return CostValue(J, terms, f3, rms, tp, sp, s1, True, "", {}, np.zeros(0), cl.loop, dJ)
        except (DesignError, np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
            return self._failed(str(exc), grad=np.zeros(np.size(x)) if grad else None)

    def _unstable(self, x, ctrl, rho: float, grad: bool) -> CostValue:
        """The penalty of an unstable loop: finite, and sloped towards stability so that the solver can walk out."""
        s = self.system
        slope = UNSTABLE_SLOPE * (rho - 1.0)
        pen = PENALTY * (1.0 + float(np.log1p(slope)))
        g = None
        if grad:
            dr = self._radius_rows(x, ctrl, [(s.sampled, s.plant_d)])[0]
            g = PENALTY * UNSTABLE_SLOPE / (1.0 + slope) * dr
        return self._failed(f"closed loop unstable (spectral radius {rho:.6f})", pen, g)

    # ------------------------------------------------------------ gradients

    def _cost_gradient(self, x, ctrl, cl, G_uy, G_ur, terms: dict, rms: float, t_db: np.ndarray,
                       s_db: np.ndarray) -> np.ndarray:
        """``dJ/dx`` of the DEB or flatness cost (:mod:`nanotune.optimize.gradient`); ``t_db``, ``s_db``: |T|, |S| in dB."""
        s, t = self.system, self.targets
        f = s.f_hz
        adj = gradient.LoopAdjoint(s.response, G_uy, G_ur, cl.T, cl.loop)
        if t.cost == "flatness":
            fl = terms["flatness"]
            T = cl.T[self._flat]
            aT = np.abs(T)
            if fl > 0:
                adj.add("T", self._flat, -self._tw_flat * (1 - aT) * np.conj(T) / np.maximum(aT, 1e-300) / fl)
        else:
            c = {k: 2.0 * terms[k] / wk**2 for k, wk in zip(TERMS, (t.w1, t.rms_weight or 1.0, t.w3, t.w4, t.w5),
                                                             strict=True)}
            # e1: the interpolated -3 dB crossing of |T| (or |S|)
            X, x_db, what, falling = (cl.S, s_db, "output_disturbance", False) \
                if s.config.analysis.bandwidth == "s" else (cl.T, t_db, "T", True)
            _, i, w = metrics.first_crossing_weights(f, x_db, -3.0, falling)
            adj.add_db(what, X, slice(i, i + 2), c["e1"] * w)
            adj.add_peak("T", f, cl.T, t_db, c["e3"])
            adj.add_peak("output_disturbance", f, cl.S, s_db, c["e4"])
            S1 = cl.S[self._i1]
            adj.add("output_disturbance", self._i1, c["e5"] * np.conj(S1) / abs(S1))
            if terms["e2"] > 0:  # e2 = rms - limit above the limit: d rms = d(rms^2) / (2 rms)
                self._add_rms(adj, cl, c["e2"] / rms)
        return self._response_rows(x, ctrl, [adj.weights(ctrl.By.shape[1])])[0]

    def _add_rms(self, adj, cl, k2: float) -> None:
        """Add ``k2 d(rms^2)/2`` of the budget integral to a loop adjoint (``k2 = 1/rms``: ``d rms``)."""
        band = np.nonzero(self._band)[0]
        for src in self.system.sources:
            sv = cl.sens[src.location][self._band]
            adj.add(src.location, band, k2 * self._tw_band * self._psd[src.name] * np.conj(sv))
            for j, amp in line_indices(self._fb, src.lines):
                adj.add(src.location, band[j], k2 * 0.5 * amp**2 * np.conj(sv[j]))

    def _constraint_jacobian(self, x, ctrl, G_uy, G_ur, cl, drawn: list, rms: float = float("nan")) -> np.ndarray:
        """``dg/dx`` of the constraints: each row that of the worst loop (nominal or drawn, :meth:`drawn_loops`)."""
        s, cs = self.system, self.constraints
        nu = ctrl.By.shape[1]
        loops = [(s.response, cl.T, cl.loop)] + [(v.response, c.T, c.loop) for v, c, _ in drawn]
        rows = []
        for name, lim in cs.limits.items():
            best = None
            for pr, T, L in loops:
                adj = gradient.LoopAdjoint(pr, G_uy, G_ur, T, L)
                val = gradient.margin_adjoint(name, s.f_hz, adj, L, 1.0 / lim)
                if best is None or val < best[0]:
                    best = (val, adj)
            rows.append(best[1].weights(nu))
        out = self._response_rows(x, ctrl, rows) if rows else np.zeros((0, x.size))
        if drawn:
            v = max(drawn, key=lambda d: d[2])[0]
            out = np.vstack([out, -100.0 * self._radius_rows(x, ctrl, [(v.sampled, v.plant_d)])])
        if cs.measured:  # a verdict, not a smooth figure: no slope (the modulus margin keeps it)
            out = np.vstack([out, np.zeros((1, x.size))])
        if cs.rms_limit is not None:  # (limit - rms)/limit: the slope is -d rms/dx / limit
            adj = gradient.LoopAdjoint(s.response, G_uy, G_ur, cl.T, cl.loop)
            self._add_rms(adj, cl, 1.0 / rms)
            out = np.vstack([out, -self._response_rows(x, ctrl, [adj.weights(nu)]) / cs.rms_limit])
        return out

    def _response_rows(self, x, ctrl, weights: list) -> np.ndarray:
        """``Re sum W dH / dx`` for each ``(W_y, W_r)`` of ``weights``: one row each."""
        if self.lqg:
            rows = []
            for Wy, Wr in weights:
                G = gradient.controller_gradient(ctrl, self._lam, Wy, Wr)
                rows.append(self._weights_to_x(x, lqg_i_weight_gradient(self.designer, ctrl, *G)))
            return np.array(rows)
        # any other kind: central differences of its response (no loop, no budget), contracted with W
        dG = self._response_derivatives(x, ctrl.By.shape[1])
        out = np.zeros((len(weights), x.size))
        for r, (Wy, Wr) in enumerate(weights):
            for i, (dy, dr) in enumerate(dG):
                out[r, i] = float(np.sum(Wy * dy[:, :Wy.shape[1]]).real + np.sum(Wr * dr).real)
        return out

    def _radius_rows(self, x, ctrl, plants: list) -> np.ndarray:
        """``d rho / dx`` of the closed loop with each ``(sampled, plant_d)`` of ``plants``."""
        if self.lqg:
            rows = []
            for sampled, plant_d in plants:
                _, G = gradient.radius_gradient(sampled, ctrl, plant_d)
                rows.append(self._weights_to_x(x, lqg_i_weight_gradient(self.designer, ctrl, *G)))
            return np.array(rows)
        pairs = self._perturbed(x)
        out = np.zeros((len(plants), x.size))
        for r, (sampled, plant_d) in enumerate(plants):
            for i, (cp, cm, h) in enumerate(pairs):
                rp, rm = (stability_radius(closed_loop_poles(sampled, c, plant_d), self.system.Ts,
                                           sampled.continuous) for c in (cp, cm))
                out[r, i] = (rp - rm) / (2 * h)
        return out

    def _weights_to_x(self, x, g: dict) -> np.ndarray:
        full = np.concatenate([g["q"], [g["R"]], g["qn"], g["rn"]])
        return full[self.space.vary] * self.space.dvalue_dx(x)

    def _perturbed(self, x) -> list:
        """The controllers at ``x +- h e_i`` (built once per ``x``)."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._fd[0] != key:
            pairs = []
            for i in range(x.size):
                h = FD_STEP * max(1.0, abs(float(x[i])))
                e = np.zeros(x.size)
                e[i] = h
                pairs.append((self.controller(x + e), self.controller(x - e), h))
            self._fd = (key, pairs, None)
        return self._fd[1]

    def _response_derivatives(self, x, n_inputs: int) -> list:
        """``(dG_uy/dx_i, dG_ur/dx_i)``: exact where the kind gives them, else central differences of its response."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._exact[0] == key:
            return self._exact[1]
        s = self.system
        exact = exact_response_derivatives(self.spec, self.space, x, s.f_hz, None if s.sampled.continuous else s.Ts,
                                           n_inputs)
        if exact is not None:
            self._exact = (key, exact)
            return exact
        self._perturbed(x)
        if self._fd[2] is None:
            f = s.f_hz
            out = []
            for cp, cm, h in self._fd[1]:
                (yp, rp), (ym, rm) = cp.freqresp(f, self._lam), cm.freqresp(f, self._lam)
                out.append(((yp - ym) / (2 * h), (rp - rm) / (2 * h)))
            self._fd = (self._fd[0], self._fd[1], out)
        return self._fd[2]

    def _rc_filter_cost(self, ctrl, x: np.ndarray) -> float:
        """Eielsen eq. (24): ``||1 - W_T^-1 T_bar||_inf`` with ``T_bar`` of the loop without the RC."""
        s = self.system
        if self._t_bar is None:  # the base loop does not change: only W_T varies
            G_uy, G_ur = ctrl.base.freqresp(s.f_hz)
            L = close_loop(s.response, G_uy, G_ur, (), control=False).loop
            self._t_bar = L / (1.0 + L)
        rc = self.tuned_spec(x).repetitive
        return float(np.max(np.abs(1.0 - w_t_inverse(repetitive_design(rc), s.f_hz) * self._t_bar)))

    def _failed(self, reason: str, cost: float = PENALTY, grad: np.ndarray | None = None) -> CostValue:
        self.nfail += 1
        nan = float("nan")
        g = self.constraints.residuals(None) if self.constraints.active else np.zeros(0)
        jac = np.zeros((g.size, grad.size)) if grad is not None and g.size else None
        return CostValue(cost, {}, nan, nan, nan, nan, nan, False, reason, {}, g, None, grad, jac)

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
