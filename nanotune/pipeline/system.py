"""The pipeline from a validated config to per-controller results.

``System`` holds everything that does not depend on the controller (plant,
hold and filters, frequency grid, plant response, noise PSDs), computed
once; :func:`analyse` designs nothing and evaluates one controller on it.
This is the one place that chains plant -> design -> analysis -> budget.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from nanotune.analysis import crossings, metrics
from nanotune.analysis.grid import make_grid
from nanotune.analysis.loop import (
    PlantResponse,
    SampledPlant,
    close_loop,
    closed_loop_poles,
    stability_radius,
)
from nanotune.analysis.rc_loop import repetitive_figures
from nanotune.config.schema import Config
from nanotune.config.units import units_of
from nanotune.design.controller import DiscreteController
from nanotune.errors import ModelError, NanotuneError
from nanotune.kinds import build_controller, build_plant, controller_kind, noise_sources, plant_kind
from nanotune.noise.sources import source_psd
from nanotune.pipeline.aliasing import above_nyquist_budget
from nanotune.pipeline.base import S_FREQ_HZ, Analysis, System, budgets
from nanotune.pipeline.curves import FigureCurves, figure_curves, loop_integrators, point_fn
from nanotune.pipeline.measured import (
    MIN_BAND_POINTS,
    analyse_measured,
    contradiction,
    measured_loop,
    measured_plants,
    measured_system,
    measurement_contradictions,
    resolution_note,
    worst_case,
)
from nanotune.pipeline.motion import move_tracking, with_move
from nanotune.plant.statespace import StateSpace, ss_zpk


def resonance_points(plant: StateSpace, f_min: float, f_max: float, zeta_max: float = 0.05,
                     per: int = 60) -> np.ndarray:
    """Extra grid frequencies (Hz) around the lightly damped poles and zeros of a plant.

    Around each mode with damping ``zeta < zeta_max`` inside the grid,
    ``per`` log-spaced points span ``f_n (1 +- 6 zeta)`` (at least +-1 %), so
    that no peak or 0 dB crossing near a resonance falls between grid points.
    """
    roots = [np.linalg.eigvals(plant.A)] if plant.n else []
    try:
        if plant.n and plant.C.shape[0] >= 1:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                z = ss_zpk(plant.A, plant.B[:, :1], plant.C[:1], plant.D[:1, :1])[0]
            roots.append(np.asarray(z)[np.isfinite(z)])
    except (ValueError, np.linalg.LinAlgError):
        pass
    out = []
    for r in np.concatenate(roots) if roots else []:
        if plant.Ts is not None:
            if r == 0:
                continue
            r = np.log(complex(r)) / plant.Ts
        wn = abs(r)
        if wn == 0 or not np.isfinite(wn):
            continue
        zeta = -r.real / wn
        fn = wn / (2 * np.pi)
        if abs(zeta) < zeta_max and f_min < fn < f_max and r.imag > 0:
            half = max(6 * abs(zeta), 0.01)
            out.append(np.logspace(np.log10(fn * (1 - half)), np.log10(fn * (1 + half)), per))
    return np.concatenate(out) if out else np.zeros(0)


def sampled_plant(cfg: Config, spec, plant: StateSpace | None = None) -> SampledPlant:
    """A plant spec with the config's hold, filters, domain and delay.

    Parameters
    ----------
    cfg : Config
        The config (sampling, filters, domain).
    spec : PlantSpec
        The plant (the config's own, or a drawn variant of it).
    plant : StateSpace, optional
        Its model, when already built.

    Returns
    -------
    SampledPlant
        The plant seen by the sampled controller.
    """
    plant = plant if plant is not None else build_plant(spec)
    fl = cfg.filters
    filt = (fl.position.cutoff_hz if fl.position else None, fl.current.cutoff_hz if fl.current else None)
    states = any(controller_kind(c).measures_states for c in cfg.controllers.values())  # a state feedback
    return SampledPlant(plant, cfg.sampling.Ts, filt[:plant.C.shape[0]], cfg.analysis.domain, plant.delay_s, states)


@dataclass(frozen=True)
class PlantVariant:
    """A drawn plant evaluated on the nominal system's grid (for robust constraints).

    Attributes
    ----------
    sampled : SampledPlant
        The drawn plant with hold and filters.
    response : PlantResponse
        Its paths on the nominal grid.
    plant_d : StateSpace
        Its sampled model (closed-loop poles).
    """

    sampled: SampledPlant
    response: PlantResponse
    plant_d: StateSpace


def plant_variant(system: System, spec) -> PlantVariant:
    """A drawn plant spec as a :class:`PlantVariant` on ``system``'s grid."""
    sp = sampled_plant(system.config, spec)
    return PlantVariant(sp, sp.response(system.f_hz), sp.discrete())


def build_system(cfg: Config, points: int | None = None) -> System:
    """Build the controller-independent part of the analysis.

    Parameters
    ----------
    cfg : Config
        Validated config.
    points : int, optional
        Override of the grid's point count.

    Returns
    -------
    System
        Plant, grid and noise, evaluated once.
    """
    if not plant_kind(cfg.plant).has_model:
        return measured_system(cfg)
    plant = build_plant(cfg.plant)
    sp = sampled_plant(cfg, cfg.plant, plant)
    fN = cfg.f_nyquist_hz
    g = cfg.analysis.grid
    f1 = cfg.analysis.f1_hz
    f2 = cfg.analysis.f2_hz or fN
    fmax = g.f_max_hz or fN
    sources = noise_sources(cfg)
    lines = [fl for s in sources for fl, _ in s.lines]  # spectral lines: exact grid points
    f = make_grid(g.f_min_hz, fmax, points or g.points,
                  (f1, f2, S_FREQ_HZ, *resonance_points(plant, g.f_min_hz, fmax), *lines))
    periodic = cfg.analysis.domain == "hybrid"
    psd = {s.name: source_psd(s, f, cfg.sampling.Ts, periodic) for s in sources}
    return System(cfg, plant, sp, f, sp.response(f), sources, psd, f1, f2, sp.discrete())


def require_model(system: System, what: str) -> None:
    """Refuse a measured plant where a plant model is needed (a simulation, a tuning, a time-domain check).

    Parameters
    ----------
    system : System
        The system.
    what : str
        What needs the model, for the message (``"simulate"``, ...).

    Raises
    ------
    ModelError
        The plant is a measured FRF.
    """
    if system.measured:
        raise ModelError(f"{what} needs a plant model and plant.kind {system.config.plant.kind} is a measured FRF: "
                         "fit a model with `nanotune fit --model modal` (budget, compare and robust --frd run on "
                         "the measurement itself)")


def analyse(system: System, ctrl: DiscreteController, name: str = "", refine: bool = True,
            above_nyquist: bool = True, probes: bool = True) -> Analysis:
    """Evaluate one controller: stability, S, T, margins, figures and budgets.

    Parameters
    ----------
    system : System
        Controller-independent part.
    ctrl : DiscreteController
        The controller.
    name : str
        Name for reports.
    refine : bool
        Refine crossings and peaks by evaluating between grid points
        (exact to ~1e-9 relative); otherwise interpolate on the grid.
    above_nyquist : bool
        In the hybrid domain, also the budget above the Nyquist frequency (a second frequency
        evaluation of the loop; callers that do not report it skip it).
    probes : bool
        Look for crossings and peaks beyond the grid too (:func:`figure_curves`); without, the
        figures are those of the grid alone, as the cost's.

    Returns
    -------
    Analysis
        The results.
    """
    if system.measured:
        return analyse_measured(system, ctrl, name)
    f = system.f_hz
    G_uy, G_ur = ctrl.freqresp(f)
    cl = close_loop(system.response, G_uy, G_ur)
    poles = closed_loop_poles(system.sampled, ctrl, system.plant_d)
    rho = stability_radius(poles, system.Ts, system.sampled.continuous)
    at = point_fn(system, ctrl) if refine else None
    fc = figure_curves(system, ctrl, cl) if probes else FigureCurves(f, cl.T, cl.S, cl.loop, slice(0, f.size))
    fx = fc.f_hz
    db = crossings.db
    fT = (lambda x: float(db(at(x).T)[0])) if at else None
    fS = (lambda x: float(db(at(x).S)[0])) if at else None
    lf = metrics.loop_figures(fx, fc.T, fc.S, fT, fS)
    f3, bs, tp, spk, t_db, s_db = (lf[k] for k in ("f3db_hz", "bandwidth_s_hz", "t_peak_db", "s_peak_db", "t_db",
                                                   "s_db"))
    s1 = abs(metrics.value_at(f, cl.S, S_FREQ_HZ))
    fL = (lambda x: at(x).loop) if at else None
    mg = metrics.margins(fx, fc.loop, fL)
    mg += metrics.asymptotic_crossings(fx, fc.loop)
    for m in mg:  # a crossover of an integrating loop below floating point's reach: from its expansion
        if m["frequency_hz"] < fc.extrapolated_below_hz:
            m["extrapolated"] = True
    if system.sampled.domain != "continuous":
        mg = metrics.nyquist_end(mg, system.config.f_nyquist_hz, at(np.array([system.config.f_nyquist_hz])).loop[0]
                                 if at else fc.loop[-1])
    dm = metrics.disk_margin(fx, fc.loop, fL)
    mm = metrics.modulus_margin(fx, fc.loop, fL)
    fc_hz = crossings.first_crossing(fx, crossings.db(fc.loop), 0.0, True, (lambda x: float(db(at(x).loop)[0])) if at
                                   else None)
    notes = metrics.figure_notes(fx, t_db, s_db, fc.loop, f3, bs, mg, loop_integrators(system, ctrl) > 0)
    bud, bud_c = budgets(system, cl, notes)
    tracking = move_tracking(system, ctrl)
    bud = with_move(bud, tracking)
    hybrid = above_nyquist and system.sampled.domain == "hybrid"
    above, tail = above_nyquist_budget(system, ctrl) if hybrid else (None, None)
    rc = None
    stable = bool(rho < 1.0)
    if ctrl.plugin is not None:  # the poles above are the base loop's; the RC adds its own roots
        rc = repetitive_figures(system.sampled, ctrl, f, system.response, system.plant_d)
        stable = stable and rc["stable"]
        rho = max(rho, rc.get("spectral_radius", rho))
    return Analysis(name, ctrl, stable, rho, f3, bs, tp, spk, s1, mg, cl, bud, bud_c, dm, mm,
                    system.config.analysis.bandwidth, system.sampled.domain, above, tail, rc, notes,
                    units=units_of(system.config), crossover_hz=fc_hz, tracking=tracking)


def analyse_files(system: System, ctrl: DiscreteController, name: str = "") -> Analysis:
    """:func:`analyse` on every file of a measured plant, as their :func:`worst_case` (one analysis on a model)."""
    return worst_case([analyse(s, ctrl, name) for s in (system, *system.others)])


def analyse_config(system: System, names: list[str] | None = None) -> list[Analysis]:
    """Design and analyse the named controllers of the config (all by default).

    Parameters
    ----------
    system : System
        Controller-independent part.
    names : list of str, optional
        Controller names; ``None`` for all.

    Returns
    -------
    list of Analysis
        One per controller, in config order.
    """
    cfg = system.config
    names = names or list(cfg.controllers)
    out = []
    for n in names:
        try:
            ctrl = build_controller(cfg.controllers[n], system.plant, system.Ts, system.sampled.continuous)
            out.append(analyse_files(system, ctrl, n))
        except NanotuneError as exc:
            raise type(exc)(f"controllers.{n}: {exc}") from None
    return out

__all__ = ["MIN_BAND_POINTS", "S_FREQ_HZ", "Analysis", "PlantVariant", "System", "analyse", "analyse_config",
           "analyse_files", "analyse_measured", "build_system", "contradiction", "measured_loop", "measured_plants",
           "measured_system", "measurement_contradictions", "plant_variant", "require_model", "resolution_note",
           "resonance_points", "sampled_plant", "worst_case"]
