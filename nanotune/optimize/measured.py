"""Tuning on a measured plant: the cost and the constraints on the measured points of every file, no model.

The plant is data, so the loop's derivative is the controller's: ``dL/dtheta = P dC/dtheta`` at
every measured point, with ``dC/dtheta`` exact where the controller kind gives it (a loop shape's
blocks, :mod:`nanotune.design.loopshape`) and central differences of the controller's response
otherwise (no loop, no plant).

- The grid of each file is its trusted lines, the points over each resolved peak (the plant's
  local model there, :func:`~nanotune.analysis.nyquist.plant_grid`) and 1 Hz (``|S(1 Hz)|``): fixed
  for the run, so that every figure is continuous in the parameters.
- The cost is the mean over the files of the DEB cost (Table I, with ``crossover_hz`` as a term when it
  is a soft target); its gradient the mean of theirs.
- Every constraint holds on every file: one row per file and limit (margins, modulus and disk margin,
  ``crossover_hz`` hard, ``notch_depth_db_max`` over that file's resonances, a hard rms limit), each
  with its exact slope; and ``nyquist_stability``, ``+1`` when the completed Nyquist criterion
  (:func:`~nanotune.pipeline.system.measured_loop`) finds the loop stable on every file, else ``-1`` (a
  verdict, no slope: the modulus-margin limit keeps the count from changing along the way).

The reported figures are those of the full analysis (``analyse``: lines and the controller's own
features, every crossing refined), on each file; they may differ from the grid's in the last digits.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nanotune.analysis import metrics
from nanotune.analysis.loop import PlantResponse, close_loop
from nanotune.analysis.nyquist import plant_grid
from nanotune.config.schema import TargetsSpec
from nanotune.errors import ConfigError, DesignError
from nanotune.kinds import build_controller, controller_kind
from nanotune.noise.sources import source_psd
from nanotune.optimize import gradient, shaping
from nanotune.optimize.constraints import AIM, FAILED, LIMITS, NOTCH_SCALE_DB, ConstraintSet, shape_residual
from nanotune.optimize.cost import FD_STEP, PENALTY, CostFunction, CostValue, RmsBand, _finite, add_deb_terms, deb_figures
from nanotune.optimize.generic import exact_response_derivatives, generic_space, with_values
from nanotune.pipeline.curves import resonance_windows
from nanotune.pipeline.system import S_FREQ_HZ, System, measured_loop


@dataclass(frozen=True)
class MeasuredFile:
    """One measured file as the cost sees it.

    Attributes
    ----------
    system : System
        The file's measured system.
    name : str
        Its file name.
    f_hz : numpy.ndarray
        Its grid (lines and resolved peaks), Hz.
    response : PlantResponse
        The plant there.
    rb : RmsBand
        The budget integral there.
    i1 : int
        The grid index of ``|S(1 Hz)|`` (the point nearest 1 Hz).
    notch : list of numpy.ndarray
        Grid indices of its resonance windows (``notch_depth_db_max``).
    windows : list of (float, float)
        Those windows, Hz.
    where : slice
        Its points in the concatenated grid of every file.
    """

    system: System
    name: str
    f_hz: np.ndarray
    response: PlantResponse
    rb: RmsBand
    i1: int
    notch: list
    windows: list
    where: slice


class MeasuredConstraints:
    """The constraints of a tuning on a measured plant: every limit on every file, and the Nyquist verdict.

    It offers what the solver and the reports read of a :class:`~nanotune.optimize.constraints.ConstraintSet`
    (``limits``, ``shape_limits``, ``windows``, ``names``, ``active``, ``specs``, ``measured``).

    Parameters
    ----------
    targets : TargetsSpec
        The limits.
    files : list of MeasuredFile
        The measured files.
    """

    def __init__(self, targets: TargetsSpec, files: list[MeasuredFile]) -> None:
        self.limits = {LIMITS[k]: float(getattr(targets, k)) for k in LIMITS if getattr(targets, k) is not None}
        self.shape_limits = {}
        if targets.crossover_hard:
            self.shape_limits["crossover_hz"] = float(targets.crossover_hz)
        if targets.notch_depth_db_max is not None:
            self.shape_limits["notch_depth_db"] = float(targets.notch_depth_db_max)
        self.rms_limit = float(targets.x_rms_max_m) if targets.x_rms_hard else None
        self.windows = {id(fl.system): fl.windows for fl in files}
        self.specs, self.measured, self.variants = [], [], []
        self.per_file = tuple(self.limits) + tuple(self.shape_limits) + (("x_rms_max_m",) if self.rms_limit else ())
        self.names = tuple(f"{k} ({fl.name})" for fl in files for k in self.per_file) + ("nyquist_stability",)
        self.active = True

    def residuals(self, figures: list[dict] | None, stable: bool = False) -> np.ndarray:
        """``c >= 0`` per constraint (:data:`~nanotune.optimize.constraints.FAILED` for a failed design).

        Parameters
        ----------
        figures : list of dict or None
            Per file its margin figures (``modulus_margin``, ..., ``crossover_hz``, ``notch_depth_db``, ``rms_m``).
        stable : bool
            Stable by the Nyquist criterion on every file.

        Returns
        -------
        numpy.ndarray
            One value per name.
        """
        if figures is None:
            return np.full(len(self.names), FAILED)
        out = []
        for mg in figures:
            out += [(mg[k] - lim) / lim - AIM for k, lim in self.limits.items()]
            out += [shape_residual(k, mg[k], lim) for k, lim in self.shape_limits.items()]
            if self.rms_limit is not None:
                out.append((self.rms_limit - mg["rms_m"]) / self.rms_limit - AIM)
        out.append((1.0 if stable else -1.0) - AIM)
        return np.nan_to_num(np.array(out, dtype=float), nan=FAILED, neginf=FAILED, posinf=1e6)

    violation = staticmethod(ConstraintSet.violation)


class MeasuredCost:
    """``J(x)`` of a controller's ``{value, vary}`` parameters on a measured plant (module docstring).

    The interface of :class:`~nanotune.optimize.cost.CostFunction` (``space``, ``evaluate``,
    ``controller``, ``tuned_spec``, ``constraints``, ``limits``, ``margins_of``).

    Parameters
    ----------
    system : System
        A measured system (its other files in :attr:`System.others`).
    spec : Spec
        The controller being tuned.
    targets : TargetsSpec, optional
        Targets and weights (default: the config's).
    name : str
        The controller's name, for messages.
    """

    lqg = False

    def __init__(self, system: System, spec, targets: TargetsSpec | None = None, name: str = "") -> None:
        where = f"controllers.{name}" if name else "controller"
        self.system, self.spec = system, spec
        self.targets = targets or system.config.targets
        if controller_kind(spec).tuning != "params":
            raise ConfigError(f"{spec.kind} is designed on a plant model: on a measured plant optimize tunes a "
                              "controller's {value, vary} parameters (loop_shaping, pid, lead_lag, ...)", None, where)
        if self.targets.cost != "deb":
            raise ConfigError(f"on a measured plant optimize minimises the DEB cost (got {self.targets.cost}): "
                              "cost: deb", None, "targets.cost")
        self.space = generic_space(spec, where)
        if any(n.startswith("repetitive.") for n in self.space.names) or getattr(spec, "repetitive", None):
            raise ConfigError("a repetitive plug-in needs a plant model (its delay line's roots), not a measured FRF",
                              None, f"{where}.repetitive")
        self.Ts = None if system.sampled.continuous else system.Ts
        self._locations = tuple({src.location for src in system.sources})
        self.nfev = self.nfail = 0
        self._fd: tuple = (None, None)
        self.files = self._files(self._above())
        self.f_all = np.concatenate([fl.f_hz for fl in self.files])
        self.constraints = MeasuredConstraints(self.targets, self.files)

    # ------------------------------------------------------------ set-up

    def _above(self) -> float:
        """Where the resonances of ``notch_depth_db_max`` start: the crossover target, else the start's (Hz)."""
        t = self.targets
        if t.notch_depth_db_max is None or t.crossover_hz is not None:
            return float(t.crossover_hz or 0.0)
        try:
            ctrl = self.controller(self.space.x0)
        except DesignError:
            return 0.0
        fcs = []
        for s in (self.system, *self.system.others):
            f = s.f_hz
            G_uy, G_ur = ctrl.freqresp(f)
            fcs.append(shaping.crossover_hz(f, close_loop(s.sampled.response(f), G_uy, G_ur, (), control=False).loop))
        fc = np.nanmax(fcs) if np.any(np.isfinite(fcs)) else 0.0
        return float(fc)

    def _files(self, above: float) -> list[MeasuredFile]:
        out, start = [], 0
        cfg = self.system.config
        for s in (self.system, *self.system.others):
            mp = s.sampled
            f = plant_grid(mp)
            if f[0] < S_FREQ_HZ < f[-1] and not np.any(np.abs(f - S_FREQ_HZ) <= 1e-12):
                f = np.sort(np.append(f, S_FREQ_HZ))  # |S(1 Hz)| of Table I at 1 Hz, the plant interpolated there
            psd = {src.name: source_psd(src, f, cfg.sampling.Ts, mp.domain == "hybrid") for src in s.sources}
            wins = resonance_windows(s, above)
            out.append(MeasuredFile(s, Path(mp.file).name, f, mp.response(f), RmsBand.on(f, s.f1_hz, s.f2_hz,
                                                                                          s.sources, psd),
                                    int(np.argmin(np.abs(f - S_FREQ_HZ))), shaping.window_indices(f, wins), wins,
                                    slice(start, start + f.size)))
            start += f.size
        return out

    # ------------------------------------------------------------ the controller

    def tuned_spec(self, x: np.ndarray):
        """The controller spec with the values of ``x`` written in."""
        return with_values(self.spec, self.space.values(x))

    def controller(self, x: np.ndarray):
        """The controller for decision variables ``x``."""
        s = self.system
        return build_controller(self.tuned_spec(x), s.plant, s.Ts, s.sampled.continuous)

    has_gradient = True

    def limits(self) -> dict:
        """The constraint limits by figure name."""
        return {**self.constraints.limits, **self.constraints.shape_limits}

    def margins_of(self, v: CostValue) -> dict:
        """The margin figures of an evaluation (the worst over the files)."""
        return v.margins

    def __call__(self, x: np.ndarray) -> float:
        """``J(x)``."""
        return self.evaluate(x).cost

    # ------------------------------------------------------------ evaluation

    def evaluate(self, x: np.ndarray, grad: bool = False) -> CostValue:
        """The cost, its figures (the worst over the files) and the constraints; with ``grad`` their slopes.

        Parameters
        ----------
        x : numpy.ndarray
            Decision variables.
        grad : bool
            Also ``dJ/dx`` and ``dg/dx``.

        Returns
        -------
        CostValue
            The evaluation (penalised when the design fails).
        """
        self.nfev += 1
        try:
            if not np.all(np.isfinite(x)):
                raise DesignError("non-finite parameters")
            ctrl = self.controller(x)
            if ctrl.plugin is not None:
                raise DesignError("a repetitive plug-in needs a plant model")
            G_uy, G_ur = ctrl.freqresp(self.f_all)
            per = [self._file(fl, G_uy[fl.where], G_ur[fl.where]) for fl in self.files]
            stable = all(measured_loop(fl.system, ctrl)[2]["verdict"] == "stable" for fl in self.files)
            J = float(np.mean([p["J"] for p in per]))
            if not np.isfinite(J):
                raise DesignError("non-finite cost (no crossing on a file's lines?)")
            g = self.constraints.residuals([p["mg"] for p in per], stable)
            dJ = jac = None
            if grad:
                dJ, jac = self._gradients(x, ctrl, G_uy, G_ur, per)
            return self._value(J, per, stable, g, dJ, jac)
        except (DesignError, np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
            return self._failed(str(exc), np.zeros(np.size(x)) if grad else None)

    def _file(self, fl: MeasuredFile, gy: np.ndarray, gr: np.ndarray) -> dict:
        """One file's loop, cost and constraint figures."""
        cl = close_loop(fl.response, gy, gr, self._locations, control=False)
        J, terms, f3, rms, tp, sp, s1, lf = deb_figures(fl.f_hz, cl, self.targets,
                                                        self.system.config.analysis.bandwidth, fl.i1,
                                                        fl.system.sources, fl.rb)
        mg = metrics.margin_figures(fl.f_hz, cl.loop)
        mg.update(crossover_hz=shaping.crossover_hz(fl.f_hz, cl.loop), rms_m=rms,
                  notch_depth_db=shaping.add_notch_depth(None, fl.f_hz, cl.loop, fl.notch))
        return {"cl": cl, "J": J, "terms": terms, "f3": f3, "rms": rms, "tp": tp, "sp": sp, "s1": s1, "lf": lf,
                "mg": mg, "gy": gy, "gr": gr}

    def _value(self, J: float, per: list[dict], stable: bool, g, dJ, jac) -> CostValue:
        k = int(np.argmax([p["J"] for p in per]))
        worst = {}
        for key in ("modulus_margin", "disk_margin", "phase_margin_deg", "gain_margin_db", "crossover_hz"):
            worst[key] = min((p["mg"][key] for p in per), key=shaping.nan_low)
        worst["notch_depth_db"] = max(p["mg"]["notch_depth_db"] for p in per)
        worst["nyquist_stability"] = 1.0 if stable else -1.0
        return CostValue(J, per[k]["terms"], min(p["f3"] for p in per), max(p["rms"] for p in per),
                         max(p["tp"] for p in per), max(p["sp"] for p in per), max(p["s1"] for p in per), True, "",
                         worst, g, per[k]["cl"].loop, dJ, jac)

    def _failed(self, reason: str, grad: np.ndarray | None) -> CostValue:
        self.nfail += 1
        nan = float("nan")
        g = self.constraints.residuals(None)
        jac = np.zeros((g.size, grad.size)) if grad is not None else None
        return CostValue(PENALTY, {}, nan, nan, nan, nan, nan, False, reason, {}, g, None, grad, jac)

    # ------------------------------------------------------------ gradients

    def _gradients(self, x, ctrl, G_uy, G_ur, per: list[dict]) -> tuple[np.ndarray, np.ndarray]:
        """``dJ/dx`` and ``dg/dx``: adjoints per file on its points, contracted with ``dG/dx`` on all of them."""
        t, cs = self.targets, self.constraints
        n = len(self.files)
        bw = self.system.config.analysis.bandwidth
        cost_row = []
        rows = []
        for j, (fl, p) in enumerate(zip(self.files, per, strict=True)):
            cl = p["cl"]
            adj = gradient.LoopAdjoint(fl.response, p["gy"], p["gr"], cl.T, cl.loop)
            add_deb_terms(adj, t, fl.f_hz, cl, p["lf"], p["terms"], bw, fl.i1, p["rms"], fl.system.sources, fl.rb,
                          1.0 / n)
            cost_row.append((j, adj))
            for name in cs.per_file:
                a = gradient.LoopAdjoint(fl.response, p["gy"], p["gr"], cl.T, cl.loop)
                if name in cs.limits:
                    gradient.margin_adjoint(name, fl.f_hz, a, cl.loop, 1.0 / cs.limits[name])
                elif name == "crossover_hz":
                    shaping.add_crossover(a, fl.f_hz, cl.loop, 1.0 / cs.shape_limits[name])
                elif name == "notch_depth_db":
                    shaping.add_notch_depth(a, fl.f_hz, cl.loop, fl.notch, -1.0 / NOTCH_SCALE_DB)
                else:  # a hard rms limit: (limit - rms)/limit
                    fl.rb.add_rms(a, fl.system.sources, cl, -1.0 / (p["rms"] * cs.rms_limit))
                rows.append([(j, a)])
        out = self._contract(x, ctrl, [cost_row] + rows)
        jac = np.vstack([out[1:], np.zeros((1, x.size))])  # the Nyquist verdict has no slope
        return _finite(out[0]), _finite(jac)

    def _contract(self, x, ctrl, rows: list[list[tuple]]) -> np.ndarray:
        """``Re sum W dG/dx`` of each row's adjoints (a row: ``[(file index, LoopAdjoint), ...]``)."""
        ny = ctrl.By.shape[1]
        dG = self._derivatives(x, ny)
        nf = self.f_all.size
        Wy, Wr = np.zeros((len(rows), nf, ny), dtype=complex), np.zeros((len(rows), nf), dtype=complex)
        for r, row in enumerate(rows):
            for j, adj in row:
                wy, wr = adj.weights(ny)
                Wy[r, self.files[j].where] += wy
                Wr[r, self.files[j].where] += wr
        DY, DR = np.array([d[0] for d in dG]), np.array([d[1] for d in dG])
        return (Wy.reshape(len(rows), -1) @ DY.reshape(len(dG), -1).T + Wr @ DR.T).real

    def _derivatives(self, x, ny: int) -> list:
        """``(dG_uy/dx_i, dG_ur/dx_i)`` on every file's points: exact, else central differences of the response."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._fd[0] == key:
            return self._fd[1]
        out = exact_response_derivatives(self.spec, self.space, x, self.f_all, self.Ts, ny)
        if out is None:
            out = []
            for i in range(x.size):
                h = FD_STEP * max(1.0, abs(float(x[i])))
                e = np.zeros(x.size)
                e[i] = h
                (yp, rp), (ym, rm) = (self.controller(x + s * e).with_inputs(ny).freqresp(self.f_all) for s in (1, -1))
                out.append(((yp - ym) / (2 * h), (rp - rm) / (2 * h)))
        self._fd = (key, out)
        return out


def cost_function(system: System, spec, targets: TargetsSpec | None = None, name: str = ""):
    """The cost of tuning ``spec`` on a system: :class:`MeasuredCost` on a measured plant, else ``CostFunction``.

    Parameters
    ----------
    system : System
        The system.
    spec : Spec
        The controller.
    targets : TargetsSpec, optional
        Targets (default: the config's).
    name : str
        The controller's name, for messages.

    Returns
    -------
    CostFunction or MeasuredCost
        The cost.
    """
    return (MeasuredCost if system.measured else CostFunction)(system, spec, targets, name)


__all__ = ["MeasuredConstraints", "MeasuredCost", "MeasuredFile", "cost_function"]
