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

from nanotune.analysis import crossings, metrics
from nanotune.analysis.loop import close_loop, closed_loop_poles, stability_radius
from nanotune.analysis.rc_loop import unstable_roots
from nanotune.config.schema import TargetsSpec
from nanotune.deb.integrate import line_indices, line_steps
from nanotune.design.lqgi import LqgIDesigner, lqg_i_weight_gradient
from nanotune.design.repetitive import w_t_inverse
from nanotune.errors import DesignError
from nanotune.kinds import build_controller, controller_kind, repetitive_design
from nanotune.noise.psd import band_mask
from nanotune.optimize import gradient, shaping
from nanotune.optimize.constraints import NOTCH_SCALE_DB, ConstraintSet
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
                      t: TargetsSpec, crossover_hz: float = float("nan")) -> tuple[float, dict]:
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
    crossover_hz : float
        The open loop's 0 dB crossing, Hz (its term ``e_crossover = f_c - crossover_hz`` when the
        targets set a soft crossover target).

    Returns
    -------
    cost : float
        ``J``.
    terms : dict
        ``e1`` ... ``e5`` (``e1`` is 0 without a bandwidth target), and ``e_crossover`` with a crossover target.

    Examples
    --------
    >>> from nanotune.config.schema import TargetsSpec
    >>> J, terms = cost_from_figures(710.0, 0.5e-9, 1.0, 2.0, 5e-3, TargetsSpec())  # each term at its weight
    >>> J, terms["e1"]
    (4.0, 10.0)
    """
    # no rms target (a plant in an angle without one): e2 is 0 and weighs nothing
    e2 = 0.0 if t.x_rms_max_m is None else max(0.0, rms_m - t.x_rms_max_m)
    e1 = 0.0 if t.f3db_hz is None else f3db_hz - t.f3db_hz
    e = {"e1": e1, "e2": e2, "e3": t_peak_db, "e4": s_peak_db, "e5": s_1hz}
    w = term_weights(t)
    if "e_crossover" in w:
        e["e_crossover"] = crossover_hz - t.crossover_hz
    try:
        J = float(sum((e[k] / wk) ** 2 for k, wk in w.items()))
    except OverflowError:  # an extreme weight (w1 = 1e-300): a non-finite cost, never a success
        J = float("inf")
    return J, e


def soft_crossover(t: TargetsSpec) -> bool:
    """Whether the targets' crossover is a cost term (not a hard constraint)."""
    return t.crossover_hz is not None and not t.crossover_hard


def term_weights(t: TargetsSpec) -> dict:
    """The normalisation of each cost term by name (``e1`` ... ``e5``, ``e_crossover``)."""
    w = dict(zip(TERMS, (t.w1, t.rms_weight or 1.0, t.w3, t.w4, t.w5), strict=True))
    if soft_crossover(t):
        w["e_crossover"] = t.crossover_weight
    return w


def _finite(a: np.ndarray) -> np.ndarray:
    """A gradient with its non-finite entries (a figure at a degenerate point, e.g. |S| = 0) set to zero."""
    return np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)


@dataclass(frozen=True)
class RmsBand:
    """The budget integral of a cost on its grid: the rms band, its points' PSDs and trapezoid weights.

    Attributes
    ----------
    mask : numpy.ndarray
        The grid points inside the rms band.
    f_hz : numpy.ndarray
        Those frequencies, Hz.
    psd : dict
        Each source's PSD there (unit^2/Hz).
    weights : numpy.ndarray
        Trapezoid weights on ``f_hz``, Hz.
    """

    mask: np.ndarray
    f_hz: np.ndarray
    psd: dict
    weights: np.ndarray

    @classmethod
    def on(cls, f_hz: np.ndarray, f1_hz: float, f2_hz: float, sources, psd: dict) -> RmsBand:
        """The band ``[f1, f2]`` of a grid ``f_hz`` with the sources' PSDs on the grid."""
        m = band_mask(f_hz, f1_hz, f2_hz)
        fb = f_hz[m]
        return cls(m, fb, {src.name: psd[src.name][m] for src in sources}, gradient.trapezoid_weights(fb))

    def rms(self, sources, cl) -> float:
        """The total rms of the loop's error over the band (the budget's, eq. 27), in the position unit."""
        tot = np.zeros(self.f_hz.size)
        lines = 0.0
        for src in sources:
            mag = np.abs(cl.sens[src.location][self.mask])
            tot += mag**2 * self.psd[src.name]
            if src.lines:
                lines += float(line_steps(self.f_hz, mag, src.lines)[-1])
        return float(np.sqrt(np.trapezoid(tot, self.f_hz) + lines))

    def add_rms(self, adj, sources, cl, k2: float) -> None:
        """Add ``k2 d(rms^2)/2`` of the budget integral to a loop adjoint (``k2 = 1/rms``: ``d rms``)."""
        band = np.nonzero(self.mask)[0]
        for src in sources:
            sv = cl.sens[src.location][self.mask]
            adj.add(src.location, band, k2 * self.weights * self.psd[src.name] * np.conj(sv))
            for j, amp in line_indices(self.f_hz, src.lines):
                adj.add(src.location, band[j], k2 * 0.5 * amp**2 * np.conj(sv[j]))


def deb_figures(f_hz: np.ndarray, cl, t: TargetsSpec, bandwidth: str, i1: int, sources, rb: RmsBand) -> tuple:
    """The DEB cost of a loop on a grid: ``(J, terms, f3db_hz, rms, t_peak_db, s_peak_db, s_1hz, lf)``.

    ``lf`` is :func:`~nanotune.analysis.metrics.loop_figures` (its ``t_db``, ``s_db`` feed :func:`add_deb_terms`);
    ``i1`` is the grid index of ``|S(1 Hz)|``.
    """
    lf = metrics.loop_figures(f_hz, cl.T, cl.S)  # the figures of analyse(..., refine=False, probes=False)
    f3 = lf["bandwidth_s_hz"] if bandwidth == "s" else lf["f3db_hz"]
    s1 = float(np.abs(cl.S[i1]))
    rms = rb.rms(sources, cl)
    J, terms = cost_from_figures(f3, rms, lf["t_peak_db"], lf["s_peak_db"], s1, t, shaping.crossover_hz(f_hz, cl.loop))
    return J, terms, f3, rms, lf["t_peak_db"], lf["s_peak_db"], s1, lf


def add_deb_terms(adj, t: TargetsSpec, f_hz: np.ndarray, cl, lf: dict, terms: dict, bandwidth: str, i1: int,
                  rms: float, sources, rb: RmsBand, scale: float = 1.0) -> None:
    """Record ``scale`` times ``dJ`` of the DEB cost (Table I, and the crossover term) in a loop adjoint.

    Parameters
    ----------
    adj : LoopAdjoint
        The loop's adjoint.
    t : TargetsSpec
        Targets and weights.
    f_hz : numpy.ndarray
        The grid, Hz.
    cl : ClosedLoop
        The loop there.
    lf : dict
        Its :func:`~nanotune.analysis.metrics.loop_figures`.
    terms : dict
        The cost's terms (:func:`cost_from_figures`).
    bandwidth : {"t", "s"}
        Which bandwidth ``e1`` reads.
    i1 : int
        Grid index of ``|S(1 Hz)|``.
    rms : float
        The loop's total rms.
    sources : tuple
        The noise sources.
    rb : RmsBand
        The budget integral.
    scale : float
        Factor of the recorded slope (``1/n`` for a mean over ``n`` loops).
    """
    c = {k: scale * 2.0 * terms[k] / wk**2 for k, wk in term_weights(t).items()}
    if "e_crossover" in c:
        shaping.add_crossover(adj, f_hz, cl.loop, c["e_crossover"])
    # e1: the interpolated -3 dB crossing of |T| (or |S|)
    X, x_db, what, falling = (cl.S, lf["s_db"], "output_disturbance", False) if bandwidth == "s" \
        else (cl.T, lf["t_db"], "T", True)
    _, i, w = crossings.first_crossing_weights(f_hz, x_db, -3.0, falling)
    if i >= 0:
        adj.add_db(what, X, slice(i, i + 2), c["e1"] * w)
    adj.add_peak("T", f_hz, cl.T, lf["t_db"], c["e3"])
    adj.add_peak("output_disturbance", f_hz, cl.S, lf["s_db"], c["e4"])
    S1 = cl.S[i1]
    adj.add("output_disturbance", i1, c["e5"] * np.conj(S1) / abs(S1))
    if terms["e2"] > 0:  # e2 = rms - limit above the limit: d rms = d(rms^2) / (2 rms)
        rb.add_rms(adj, sources, cl, c["e2"] / rms)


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
        self._rb = RmsBand.on(f, system.f1_hz, system.f2_hz, system.sources, system.psd)
        self._i1 = int(np.argmin(np.abs(f - S_FREQ_HZ)))
        band = self.targets.flatness_band_hz or (f[0], f[-1])
        self._flat = band_mask(f, band[0], band[1])
        self._lam = None
        self._locations = tuple({src.location for src in system.sources})
        self._fd: tuple = (None, None, None)
        self._exact: tuple = (None, None)
        self.constraints = ConstraintSet(system, self.targets, self._start_crossover())
        self._t_bar = None
        self._tw_flat = gradient.trapezoid_weights(f[self._flat])
        self.nfev = 0
        self.nfail = 0

    def _start_crossover(self) -> float | None:
        """The start design's crossover (Hz; the resonances above it are the notch targets), when needed."""
        t = self.targets
        if t.notch_depth_db_max is None or t.crossover_hz is not None:
            return None
        try:
            G_uy, G_ur = self.controller(self.space.x0).freqresp(self.system.f_hz)
        except (DesignError, np.linalg.LinAlgError, ValueError):
            return None
        fc = shaping.crossover_hz(self.system.f_hz, close_loop(self.system.response, G_uy, G_ur, (), control=False).loop)
        return fc if np.isfinite(fc) else None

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
            J, terms, f3, rms, tp, sp, s1, lf = deb_figures(s.f_hz, cl, self.targets, s.config.analysis.bandwidth,
                                                            self._i1, s.sources, self._rb)
            if self.targets.cost == "flatness":
                fl = float(np.sqrt(np.trapezoid((1 - np.abs(cl.T[self._flat])) ** 2, s.f_hz[self._flat])))
                J, terms = fl, {"flatness": fl}
            elif self.targets.cost == "rc_filter":
                jt = self._rc_filter_cost(ctrl, x)
                J, terms = jt, {"rc_filter": jt}
            if not np.isfinite(J):
                raise DesignError("non-finite cost (no -3 dB crossing on the grid?)")
            dJ = _finite(self._cost_gradient(x, ctrl, cl, G_uy, G_ur, terms, rms, lf)) if grad else None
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

    def _cost_gradient(self, x, ctrl, cl, G_uy, G_ur, terms: dict, rms: float, lf: dict) -> np.ndarray:
        """``dJ/dx`` of the DEB or flatness cost (:mod:`nanotune.optimize.gradient`); ``lf``: the loop's figures."""
        s, t = self.system, self.targets
        adj = gradient.LoopAdjoint(s.response, G_uy, G_ur, cl.T, cl.loop)
        if t.cost == "flatness":
            fl = terms["flatness"]
            T = cl.T[self._flat]
            aT = np.abs(T)
            if fl > 0:
                adj.add("T", self._flat, -self._tw_flat * (1 - aT) * np.conj(T) / np.maximum(aT, 1e-300) / fl)
        else:
            add_deb_terms(adj, t, s.f_hz, cl, lf, terms, s.config.analysis.bandwidth, self._i1, rms, s.sources,
                          self._rb)
        return self._response_rows(x, ctrl, [adj.weights(ctrl.By.shape[1])])[0]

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
        for name, lim in cs.shape_limits.items():
            if name == "crossover_hz":  # the smallest over nominal and drawn: that loop's slope
                pr, T, L = min(loops, key=lambda lp: shaping.nan_low(shaping.crossover_hz(s.f_hz, lp[2])))
                adj = gradient.LoopAdjoint(pr, G_uy, G_ur, T, L)
                shaping.add_crossover(adj, s.f_hz, L, 1.0 / lim)
            else:  # the nominal loop's resonances: (limit - peak)/scale
                adj = gradient.LoopAdjoint(s.response, G_uy, G_ur, cl.T, cl.loop)
                shaping.add_notch_depth(adj, s.f_hz, cl.loop, cs._notch_idx, -1.0 / NOTCH_SCALE_DB)
            rows.append(adj.weights(nu))
        out = self._response_rows(x, ctrl, rows) if rows else np.zeros((0, x.size))
        if drawn:
            v = max(drawn, key=lambda d: d[2])[0]
            out = np.vstack([out, -100.0 * self._radius_rows(x, ctrl, [(v.sampled, v.plant_d)])])
        if cs.measured:  # a verdict, not a smooth figure: no slope (the modulus margin keeps it)
            out = np.vstack([out, np.zeros((1, x.size))])
        if cs.rms_limit is not None:  # (limit - rms)/limit: the slope is -d rms/dx / limit
            adj = gradient.LoopAdjoint(s.response, G_uy, G_ur, cl.T, cl.loop)
            self._rb.add_rms(adj, s.sources, cl, 1.0 / rms)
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
