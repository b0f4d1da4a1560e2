"""Margin and robustness constraints of ``optimize``: hard constraints of the interior-point solver.

Each constraint of ``targets`` is ``c(x) = (value(x) - limit) / limit >= 0`` with the value read
from the loop broken at the plant input (:mod:`nanotune.analysis.metrics`):

- ``modulus_margin_min``: ``min_f |1 + L|``, its minimum interpolated between grid points
  (parabolic in log f through the grid minimum), so that it is continuous in the parameters;
- ``disk_margin_min``: the symmetric disk margin ``alpha``, interpolated the same way;
- ``phase_margin_min_deg`` and ``gain_margin_min_db``: the smallest margin over every
  crossing, the crossings interpolated linearly in log f. These jump where a crossing
  appears or vanishes.

The margins are taken on the grid and on the probes beyond it that the reported figures use
(:func:`nanotune.pipeline.system.probe_frequencies`): a crossover below ``analysis.grid.f_min_hz`` is
constrained too. Every one has an exact Jacobian (:mod:`nanotune.optimize.gradient`), that of the
worst loop on the grid; when the worst figure lies among the probes, the slope is still the grid's
(zero without a crossing there): its value decides feasibility, and the solver is steered only by
the grid's part.

With ``targets.robust`` the same figures, and closed-loop stability (``1 - rho >= 0`` with
``rho`` the spectral radius), must hold on ``samples`` plants drawn as ``nanotune robust`` draws
them (:func:`nanotune.kinds.draw_plants`), fixed for the whole run; each constraint value is the worst
over the nominal and the drawn plants. The five-term cost is unchanged.

With ``targets.x_rms_max_m: {limit, hard: true}`` the budget's total rms is a constraint too,
``(limit - rms)/limit >= 0``, with its exact slope (the adjoint of the budget integral that the
cost's ``e2`` term uses).

With ``targets.measured_frf`` the margin constraints also hold on each measured FRF of the stage
(the design is on the model; each value is the worst over model, drawn plants and measurements),
and ``measured_stability`` (``+1`` when the Nyquist criterion finds the loop stable on every
measurement, else ``-1``) must hold. The measured loops are known at their measured points only:
their margins are read there, and a constraint's slope stays the model's (the solver is steered
by the model, the measurements decide feasibility); a modulus-margin limit keeps the Nyquist
count from changing along the way.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nanotune.analysis import metrics
from nanotune.analysis.loop import close_loop, closed_loop_poles, stability_radius
from nanotune.config.schema import TargetsSpec
from nanotune.kinds import draw_plants, plant_parameters, plant_with_values
from nanotune.optimize import shaping
from nanotune.pipeline.curves import probe_frequencies, resonance_windows
from nanotune.pipeline.motion import noise_rms
from nanotune.pipeline.system import System, analyse, build_system, measured_loop, measured_system, plant_variant

#: config key of each constraint -> the margin figure it bounds
LIMITS = {"modulus_margin_min": "modulus_margin", "disk_margin_min": "disk_margin",
          "phase_margin_min_deg": "phase_margin_deg", "gain_margin_min_db": "gain_margin_db"}
#: a violated constraint's value for a design that fails or a drawn plant that is unstable
FAILED = -1.0
#: the solver aims this far (relative) inside each limit: interior-point iterates hover on the boundary of
#: the constraint they aim at, and a point counts as feasible when it meets the limit itself
AIM = 1e-3


class ConstraintSet:
    """The constraints of ``targets`` on a system (and its drawn plants).

    Parameters
    ----------
    system : System
        The nominal system.
    targets : TargetsSpec
        Limits and the robust draw.
    above_hz : float
        The resonances above this frequency are those of ``notch_depth_db_max`` (Hz; default
        ``targets.crossover_hz``, else all).
    """

    def __init__(self, system: System, targets: TargetsSpec, above_hz: float | None = None) -> None:
        self.system = system
        self.limits = {LIMITS[k]: float(getattr(targets, k)) for k in LIMITS if getattr(targets, k) is not None}
        self.variants, self.specs = [], []
        rt = targets.robust
        if rt is not None:
            cfg = system.config
            names = list(rt.parameters or plant_parameters(cfg.plant))
            self.specs = [plant_with_values(cfg.plant, d)
                          for d in draw_plants(cfg.plant, names, rt.spread, rt.samples, rt.seed)]
            self.variants = [plant_variant(system, spec) for spec in self.specs]
        self.measured = []
        if targets.measured_frf is not None:
            m = measured_system(system.config, targets.measured_frf)
            self.measured = [m, *m.others]
        self.rms_limit = float(targets.x_rms_max_m) if targets.x_rms_hard else None
        self.shape_limits = {}
        if targets.crossover_hard:
            self.shape_limits["crossover_hz"] = float(targets.crossover_hz)
        above = above_hz if above_hz is not None else targets.crossover_hz or 0.0
        self.windows = {}
        if targets.notch_depth_db_max is not None:
            self.shape_limits["notch_depth_db"] = float(targets.notch_depth_db_max)
            self.windows = {id(s): resonance_windows(s, above) for s in (system, *self.measured)}
        self._notch_idx = shaping.window_indices(system.f_hz, self.windows.get(id(system), []))
        self.names = (tuple(self.limits) + tuple(self.shape_limits) + (("stability",) if self.variants else ())
                      + (("measured_stability",) if self.measured else ())
                      + (("x_rms_max_m",) if self.rms_limit is not None else ()))
        lo, hi = probe_frequencies(system)
        self.probe_f = np.concatenate([lo, hi])
        self._k = lo.size
        self._probe_responses = ([system.sampled.response(self.probe_f)] + [v.sampled.response(self.probe_f)
                                                                            for v in self.variants]) \
            if self.limits else []

    def probe_loops(self, ctrl) -> list[np.ndarray]:
        """The loop gain at the probes beyond the grid: nominal first, then each drawn plant (empty without limits)."""
        if not self._probe_responses:
            return []
        G_uy, G_ur = ctrl.freqresp(self.probe_f)
        return [close_loop(pr, G_uy, G_ur, (), control=False).loop for pr in self._probe_responses]

    def _extended(self, loop: np.ndarray, probe: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        f = self.system.f_hz
        if probe is None:
            return f, loop
        k = self._k
        return (np.concatenate([self.probe_f[:k], f, self.probe_f[k:]]),
                np.concatenate([probe[:k], loop, probe[k:]]))

    @property
    def active(self) -> bool:
        """Whether there is any constraint."""
        return bool(self.names)

    def drawn_loops(self, ctrl, G_uy: np.ndarray, G_ur: np.ndarray) -> list[tuple]:
        """The controller on each drawn plant: ``(variant, closed loop, spectral radius)``.

        Parameters
        ----------
        ctrl : DiscreteController
            The controller (designed on the nominal plant).
        G_uy, G_ur : numpy.ndarray
            Its frequency responses on the grid.

        Returns
        -------
        list of tuple
            One per drawn plant (empty without ``targets.robust``); the loop is
            :class:`~nanotune.analysis.loop.ClosedLoop`, the radius in 1.
        """
        out = []
        for v in self.variants:
            rho = stability_radius(closed_loop_poles(v.sampled, ctrl, v.plant_d), self.system.Ts, v.sampled.continuous)
            out.append((v, close_loop(v.response, G_uy, G_ur, (), control=False), rho))
        return out

    def measured_loops(self, ctrl) -> list[tuple]:
        """The controller on each measured FRF: ``(f, loop, stable)`` (empty without ``targets.measured_frf``).

        The loop is that of the analysis (:func:`~nanotune.pipeline.system.measured_loop`: its lines and the points
        between them where the controller changes fast), stable by the completed Nyquist criterion.
        """
        out = []
        for m in self.measured:
            f, cl, stab, _, _ = measured_loop(m, ctrl)
            out.append((f, cl.loop, stab["verdict"] == "stable"))
        return out

    def figures(self, loop: np.ndarray, drawn: list[tuple], probes: list[np.ndarray] | None = None,
                measured: list[tuple] | None = None) -> dict:
        """Margin figures, worst over the nominal loop and every drawn plant; ``stability`` is ``1 - rho``.

        Parameters
        ----------
        loop : numpy.ndarray
            The nominal loop broken at the plant input.
        drawn : list of tuple
            :meth:`drawn_loops` of the controller.
        probes : list of numpy.ndarray, optional
            :meth:`probe_loops` of the controller: the loops beyond the grid.
        measured : list of tuple, optional
            :meth:`measured_loops` of the controller.

        Returns
        -------
        dict
            ``modulus_margin``, ``disk_margin``, ``phase_margin_deg``, ``gain_margin_db``; with drawn
            plants ``stability`` (``1 - max rho``); with measurements ``measured_stability`` (``+-1``).
        """
        probes = probes or []
        worst = metrics.margin_figures(*self._extended(loop, probes[0] if probes else None))
        for j, (_, cl, _) in enumerate(drawn):
            for k, val in metrics.margin_figures(*self._extended(cl.loop, probes[j + 1] if probes else None)).items():
                worst[k] = min(worst[k], val)
        if self.variants:
            worst["stability"] = 1.0 - max(rho for _, _, rho in drawn)
        if self.shape_limits:
            f = self.system.f_hz
            worst["crossover_hz"] = min([shaping.crossover_hz(f, loop)] + [shaping.crossover_hz(f, c.loop)
                                                                           for _, c, _ in drawn], key=shaping.nan_low)
            worst["notch_depth_db"] = shaping.add_notch_depth(None, f, loop, self._notch_idx)
        if self.measured:
            for m, (fm, mloop, _) in zip(self.measured, measured or (), strict=False):
                for k, val in metrics.margin_figures(fm, mloop).items():
                    worst[k] = min(worst[k], val)
                if self.shape_limits:
                    worst["crossover_hz"] = min(worst["crossover_hz"], shaping.crossover_hz(fm, mloop), key=shaping.nan_low)
                    idx = shaping.window_indices(fm, self.windows.get(id(m), []))
                    worst["notch_depth_db"] = max(worst["notch_depth_db"], shaping.add_notch_depth(None, fm, mloop, idx))
            worst["measured_stability"] = 1.0 if measured and all(ok for _, _, ok in measured) else -1.0
        return worst

    def residuals(self, figures: dict | None) -> np.ndarray:
        """``c >= 0`` per constraint: ``(value - limit)/limit - AIM``; :data:`FAILED` for a failed design."""
        if figures is None:
            return np.full(len(self.names), FAILED)
        out = [(figures[k] - lim) / lim - AIM for k, lim in self.limits.items()]
        out += [shape_residual(k, figures[k], lim) for k, lim in self.shape_limits.items()]
        if self.variants:
            out.append(figures["stability"] * 100.0 - AIM)
        if self.measured:
            out.append(figures["measured_stability"] - AIM)
        if self.rms_limit is not None:  # the cost's rms (m), put into the figures by the cost function
            out.append((self.rms_limit - figures["rms_m"]) / self.rms_limit - AIM)
        return np.nan_to_num(np.array(out, dtype=float), nan=FAILED, neginf=FAILED, posinf=1e6)

    @staticmethod
    def violation(g: np.ndarray) -> float:
        """The largest violation of a limit itself (0 when every limit holds; the aim :data:`AIM` is slack)."""
        return float(max(0.0, -float(np.min(g)) - AIM)) if g.size else 0.0


#: the notch-depth residual's scale, dB: (limit - value)/NOTCH_SCALE_DB
NOTCH_SCALE_DB = 10.0


def shape_residual(name: str, value: float, limit: float) -> float:
    """``c >= 0`` of a loop-shaping constraint: ``(f_c - limit)/limit`` or ``(limit - |L|_dB)/NOTCH_SCALE_DB``, less AIM."""
    if name == "crossover_hz":
        return (value - limit) / limit - AIM
    return (limit - value) / NOTCH_SCALE_DB - AIM


def _limit_figures(a) -> dict:
    """The margin figures a limit is checked on.

    A loop without a gain (phase) crossover meets any phase (gain) margin limit (the finite constants of
    :func:`~nanotune.analysis.metrics.smallest_margins`), where a report says null.
    """
    pm, gm = metrics.smallest_margins(a.margins)
    return {**a.margin_figures, "phase_margin_deg": pm, "gain_margin_db": gm}


def shape_targets(system: System, tuned, targets: TargetsSpec, cs: ConstraintSet, measured: list) -> list[dict]:
    """The ``crossover_hz`` and ``notch_depth_db_max`` targets of :func:`target_report` (worst over every plant).

    Parameters
    ----------
    system : System
        The nominal system.
    tuned : Analysis
        The tuned controller's analysis (a measured plant's: the worst case, each file in ``measurements``).
    targets : TargetsSpec
        The targets.
    cs : ConstraintSet
        The run's constraints (the resonance windows of each plant).
    measured : list of Analysis
        The analyses on ``targets.measured_frf``'s files.

    Returns
    -------
    list of dict
        ``{"name", "value", "limit", "met", ...}``: ``crossover_hz`` (the smallest crossover; a soft target
        met within ``tolerance``, a hard one at or above its limit), ``notch_depth_db_max`` (the largest
        ``|L|`` over the resonances, dB, with ``resonances_hz``).
    """
    out = []
    files = list((tuned.measurements or {}).values()) or [tuned]
    pairs = [(a, s) for a, s in zip(files, (system, *system.others), strict=False)] + list(zip(measured, cs.measured,
                                                                                                strict=True))
    if targets.crossover_hz is not None:
        v = min((a.crossover_hz if a.results_valid else float("nan") for a, _ in pairs), key=shaping.nan_low)
        lim = float(targets.crossover_hz)
        if targets.crossover_hard:
            out.append({"name": "crossover_hz", "value": v, "limit": lim, "hard": True,
                        "met": bool(np.isfinite(v) and v >= lim)})
        else:
            tol = targets.crossover_weight
            out.append({"name": "crossover_hz", "value": v, "limit": lim, "tolerance": tol, "hard": False,
                        "met": bool(np.isfinite(v) and abs(v - lim) <= tol)})
    if targets.notch_depth_db_max is not None:
        worst, where = float("-inf"), []
        above = targets.crossover_hz or 0.0
        for a, s in pairs:
            wins = cs.windows.get(id(s)) if id(s) in cs.windows else resonance_windows(s, above)
            f = a.loop.f_hz
            v = shaping.add_notch_depth(None, f, a.loop.loop, shaping.window_indices(f, wins)) if a.results_valid \
                else float("inf")
            worst = max(worst, v)
            where += [0.5 * (lo + hi) for lo, hi in wins]
        out.append({"name": "notch_depth_db_max", "value": worst, "limit": float(targets.notch_depth_db_max),
                    "resonances_hz": sorted(set(round(x, 6) for x in where)),
                    "met": bool(np.isfinite(worst) and worst <= targets.notch_depth_db_max) or worst == float("-inf")})
    return out


def cfg_bandwidth(system) -> str:
    """The bandwidth the analysis uses, by name: ``|T| -3 dB`` or ``|S| -3 dB``."""
    return "|S| -3 dB" if system.config.analysis.bandwidth == "s" else "|T| -3 dB"


def target_report(system: System, ctrl, tuned, targets: TargetsSpec, cs: ConstraintSet) -> list[dict]:
    """Every target of an optimisation with its value, limit and whether it is met.

    The figures are those of the refined analysis (as ``nanotune budget`` reports them); robust
    constraints take the worst over the nominal and every drawn plant, each analysed on its own.

    Parameters
    ----------
    system : System
        The nominal system.
    ctrl : DiscreteController
        The tuned controller.
    tuned : Analysis
        Its analysis on the nominal system.
    targets : TargetsSpec
        The targets.
    cs : ConstraintSet
        The constraints (and drawn plants) of the run.

    Returns
    -------
    list of dict
        ``{"name", "value", "limit", "met"}``: ``f3db_hz`` (met within ``f3db_tol_hz``, default 1 %) and
        ``x_rms_max_m`` for the DEB cost, then each constraint (``..._min`` limits, :func:`shape_targets`),
        ``robust_stability`` (the largest spectral radius over the drawn plants, limit 1), ``measured_stability``
        (``targets.measured_frf``) and, for a measured plant, ``nyquist_stability`` (every file, with its figures).
    """
    out = []
    if targets.cost == "deb" and targets.f3db_hz is not None:
        tol = targets.f3db_tol_hz if targets.f3db_tol_hz is not None else 0.01 * targets.f3db_hz
        f3 = tuned.bandwidth_hz
        out.append({"name": "f3db_hz", "value": f3, "limit": targets.f3db_hz, "tolerance": tol,
                    "definition": cfg_bandwidth(system),
                    "met": bool(tuned.stable and np.isfinite(f3) and abs(f3 - targets.f3db_hz) <= tol)})
    if targets.cost == "deb":
        if targets.x_rms_max_m is not None:  # an angle's plant without a limit has no rms target
            rms = noise_rms(tuned.budget)  # the noise at rest, as the cost weighs it (a move has its own row)
            out.append({"name": "x_rms_max_m", "value": rms, "limit": targets.x_rms_max_m,
                        "met": bool(tuned.stable and rms <= targets.x_rms_max_m), "hard": bool(targets.x_rms_hard)})
    worst = _limit_figures(tuned) if tuned.stable else {k: float("nan") for k in LIMITS.values()}
    rho = tuned.spectral_radius
    cfg = system.config
    for spec in cs.specs:
        a = analyse(build_system(cfg.model_copy(update={"plant": spec})), ctrl)
        rho = max(rho, a.spectral_radius)
        for k, v in (_limit_figures(a).items() if a.stable else ((k, float("nan")) for k in worst)):
            worst[k] = min(worst[k], v) if np.isfinite(v) else float("nan")
    per_file = {}
    measured = [analyse(m, ctrl) for m in cs.measured]
    for m, a in zip(cs.measured, measured, strict=True):
        per_file[Path(m.sampled.file).name] = {"stable": a.stable, "verdict": a.stability["verdict"],
                                               **{k: v for k, v in _limit_figures(a).items()}}
        for k, v in (_limit_figures(a).items() if a.stable else ((k, float("nan")) for k in worst)):
            worst[k] = min(worst[k], v) if np.isfinite(v) else float("nan")
    for key, fig in LIMITS.items():
        lim = getattr(targets, key)
        if lim is not None:
            v = worst[fig]
            out.append({"name": key, "value": v, "limit": float(lim), "met": bool(np.isfinite(v) and v >= lim)})
    out += shape_targets(system, tuned, targets, cs, measured)
    if cs.specs:
        out.append({"name": "robust_stability", "value": rho, "limit": 1.0, "met": bool(rho < 1.0),
                    "samples": len(cs.specs)})
    if cs.measured:
        ok = all(d["stable"] for d in per_file.values())
        out.append({"name": "measured_stability", "value": ok, "limit": True, "met": ok, "files": per_file})
    if system.measured:  # tuned on the measurement itself: stable by the Nyquist criterion on every file
        files = tuned.measurements or {Path(tuned.stability["file"]).name: tuned}
        per = {n: {"stable": a.stable, "verdict": a.stability["verdict"], **_limit_figures(a)} for n, a in files.items()}
        ok = all(d["stable"] for d in per.values())
        out.append({"name": "nyquist_stability", "value": ok, "limit": True, "met": ok, "files": per})
    return out
