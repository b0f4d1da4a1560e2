"""The pipeline from a validated config to per-controller results.

``System`` holds everything that does not depend on the controller (plant,
hold and filters, frequency grid, plant response, noise PSDs), computed
once; :func:`analyse` designs nothing and evaluates one controller on it.
This is the one place that chains plant -> design -> analysis -> budget.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from nanotune.analysis import metrics
from nanotune.analysis.grid import make_grid
from nanotune.analysis.loop import (
    ClosedLoop,
    PlantResponse,
    SampledPlant,
    close_loop,
    closed_loop_poles,
    stability_radius,
)
from nanotune.analysis.measured import (
    MeasuredPlant,
    beyond_band_notes,
    coarse_peaks,
    estimated_integrators,
    sign_warning,
    trusted_band,
    trusted_lines,
)
from nanotune.analysis.nyquist import band_grid, controller_poles, low_completion, nyquist_stability
from nanotune.analysis.rc_loop import repetitive_figures
from nanotune.config.schema import Config
from nanotune.config.units import Units, units_of
from nanotune.deb.integrate import Budget, error_budget
from nanotune.design.controller import DiscreteController
from nanotune.errors import ConfigError, ModelError, NanotuneError
from nanotune.kinds import build_controller, build_plant, controller_kind, noise_sources, plant_kind
from nanotune.noise.psd import band_mask
from nanotune.noise.sources import source_psd
from nanotune.pipeline.aliasing import above_nyquist_budget
from nanotune.pipeline.curves import FigureCurves, figure_curves, loop_integrators, point_fn
from nanotune.plant.statespace import StateSpace, ss_zpk

S_FREQ_HZ = 1.0  # |S(j 2 pi 1 Hz)| of Table I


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


@dataclass(frozen=True)
class System:
    """Controller-independent part of an analysis.

    Attributes
    ----------
    config : Config
        The validated config.
    plant : StateSpace
        Continuous plant.
    sampled : SampledPlant
        Plant with hold, filters and sampler.
    f_hz : numpy.ndarray
        Analysis grid in Hz (contains ``f1``, ``f2`` and 1 Hz).
    response : PlantResponse
        Plant paths on the grid.
    sources : tuple of NoiseSource
        Noise sources.
    psd : dict
        Source PSDs on the grid by name (unit^2/Hz).
    f1_hz, f2_hz : float
        rms band in Hz.
    plant_d : StateSpace or None
        ZOH-discretised plant with filters (for closed-loop poles); ``None`` for a measured plant.
    others : tuple of System
        A measured plant of several files: the systems of the second and later files (this one is
        the first's).
    notes : dict
        What the system could not give as asked (a measured plant's rms band clipped to the
        measurement): figure name -> one line, copied into every analysis's notes.

    A measured plant (``plant.kind: frd``) has ``sampled`` a
    :class:`~nanotune.analysis.measured.MeasuredPlant`, ``f_hz`` its measured frequencies in the
    grid's limits, and ``plant`` an empty model with its one output (what a controller needs to know).
    """

    config: Config
    plant: StateSpace
    sampled: SampledPlant
    f_hz: np.ndarray
    response: PlantResponse
    sources: tuple
    psd: dict
    f1_hz: float
    f2_hz: float
    plant_d: StateSpace | None = field(repr=False)
    others: tuple = ()
    notes: dict = field(default_factory=dict)

    @property
    def Ts(self) -> float:
        """Sample time in s."""
        return self.config.sampling.Ts

    @property
    def measured(self) -> bool:
        """The plant is a measured FRF (no model)."""
        return isinstance(self.sampled, MeasuredPlant)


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


#: a measured plant needs at least this many measured points inside the analysis grid's limits
MIN_BAND_POINTS = 10


def measured_plants(cfg: Config, measurement=None) -> list[tuple[MeasuredPlant, dict]]:
    """A measured plant's files as the loop sees them: in the trusted band, with their integrators; and their notes.

    Parameters
    ----------
    cfg : Config
        Validated config with ``plant.kind: frd`` (its ``data`` read by the loader).
    measurement : MeasurementSpec, optional
        Other measurements of the stage instead of the plant (``targets.measured_frf``).

    Returns
    -------
    list of (MeasuredPlant, dict)
        Per file the plant (its lines inside the grid's limits and the trusted band,
        :mod:`nanotune.analysis.measured`) and notes (figure name -> one line: ``band``, ``sign``,
        ``resolution``, ``rms_band_hz``).

    Raises
    ------
    ConfigError
        A sampled FRF with lines above the Nyquist frequency of ``sampling.Ts``, or a file with
        fewer than :data:`MIN_BAND_POINTS` lines in the band.
    """
    fl = cfg.filters
    spec = cfg.plant if measurement is None else measurement
    mps = plant_kind("frd" if measurement is not None else cfg.plant).measurements(
        spec, cfg.sampling.Ts, cfg.analysis.domain, fl.position.cutoff_hz if fl.position else None)
    fN = cfg.f_nyquist_hz
    g = cfg.analysis.grid
    f_lo, f_hi = g.f_min_hz, g.f_max_hz or fN
    sampled_loop = cfg.analysis.domain != "continuous"
    if sampled_loop:
        f_hi = min(f_hi, fN)  # a sampled loop's response above Nyquist is an alias of one below
    out = []
    for mp in mps:
        name = Path(mp.file).name
        above = int(np.sum(mp.f_hz > fN * (1 + 1e-6)))
        if mp.measured == "sampled" and above > 1:
            raise ConfigError(f"{above:,} of its {mp.f_hz.size:,} lines lie above {fN:.4g} Hz, the Nyquist frequency "
                              f"of sampling.Ts = {cfg.sampling.Ts:g} s: a sampled FRF has none there (was it measured at "
                              f"Ts = {0.5 / float(mp.f_hz[-1]):.3g} s?)", mp.file)
        sel = band_mask(mp.f_hz, f_lo, f_hi)
        notes = {}
        if spec.band_hz is not None:
            sel &= band_mask(mp.f_hz, *spec.band_hz)
        else:
            ok = trusted_lines(mp.H, mp.coherence, mp.std, spec.trust_coherence)
            band = trusted_band(mp.f_hz, ok & sel)
            if band is not None:
                inside = np.zeros_like(sel)
                inside[band[0]:band[1] + 1] = True
                left = int(np.sum(sel & ~inside))
                weak = int(np.sum(inside & ~ok))
                sel &= inside
                if left or weak:
                    notes["band"] = (f"{name}: trusted band [{mp.f_hz[band[0]]:.4g}, {mp.f_hz[band[1]]:.4g}] Hz "
                                     f"(coherence >= {spec.trust_coherence:g}): {left:,} line(s) outside it left out "
                                     "of crossings, peaks and the verdict" + (f"; {weak:,} weak line(s) inside kept"
                                                                              if weak else "")
                                     + " (plant.band_hz sets it)")
        f = mp.f_hz[sel]
        if f.size < MIN_BAND_POINTS:
            raise ConfigError(f"{f.size} of its {mp.f_hz.size} points lie inside the analysis grid's limits and the "
                              f"trusted band [{f_lo:g}, {f_hi:g}] Hz: a measured plant needs at least {MIN_BAND_POINTS} "
                              "there (analysis.grid.f_min_hz, f_max_hz, plant.band_hz)", mp.file)

        def cut(x, sel=sel):
            return None if x is None else x[sel]

        mp = replace(mp, f_hz=f, H=mp.H[sel], std=cut(mp.std), coherence=cut(mp.coherence))
        if mp.integrators_from == "auto":
            m, how = estimated_integrators(f, mp.H, mp.coherence, mp.std)
            mp = replace(mp, integrators=m or 0, integrators_known=m is not None, integrators_from=how)
        warn = sign_warning(f, mp.H, mp.integrators, mp.coherence)
        if warn:
            notes["sign"] = f"{name}: {warn}"
        coarse = coarse_peaks(f, mp.H, mp.std)
        if coarse:
            notes["resolution"] = f"{name}: {resolution_note(coarse, mp)}"
        out.append((mp, notes))
    return out


def resolution_note(coarse: list[dict], mp: MeasuredPlant) -> str:
    """What a file's unresolved peaks mean for the figures near them (modelled between the lines, or not)."""
    fitted = [pk for pk in mp._interpolant[2] if pk["between_lines"]]
    named = ", ".join(f"{c['frequency_hz']:.4g} Hz" for c in coarse[:3]) + (f" and {len(coarse) - 3} more"
                                                                           if len(coarse) > 3 else "")
    text = f"the lines do not resolve the peak(s) at {named} (fewer than 3 lines above half power)"
    if len(fitted) < len(coarse):
        return text + ": margins near them are optimistic (measure finer there)"
    fits = ", ".join(f"{pk['frequency_hz']:.4g} Hz, zeta {pk['zeta']:.2g}" for pk in fitted[:3])
    return (text + f": between the lines the plant follows a local second-order fit ({fits}); a windowed "
                   "(Welch) estimate broadens such a peak (its zeta high, its height low): measure finer there to "
                   "confirm the margins near it")


def measured_system(cfg: Config, measurement=None) -> System:
    """The system of a measured plant: its lines in the trusted band, one system per file.

    Parameters
    ----------
    cfg : Config
        Validated config with ``plant.kind: frd`` (its ``data`` read by the loader).
    measurement : MeasurementSpec, optional
        Other measurements of the stage instead of the plant (``targets.measured_frf``).

    Returns
    -------
    System
        The first file's system, the others in :attr:`System.others`. The rms band is the config's,
        inside the trusted band (a note says when it is narrower).
    """
    fN = cfg.f_nyquist_hz
    sources = noise_sources(cfg)
    periodic = cfg.analysis.domain == "hybrid"
    placeholder = StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)),
                             outputs=("x [m]",))
    systems = []
    for mp, notes in measured_plants(cfg, measurement):
        f = mp.f_hz
        f1 = max(cfg.analysis.f1_hz, float(f[0]))
        f2 = min(cfg.analysis.f2_hz or fN, float(f[-1]))
        if f1 > cfg.analysis.f1_hz * (1 + 1e-9) or f2 < (cfg.analysis.f2_hz or fN) * (1 - 1e-9):
            notes["rms_band_hz"] = (f"the rms integrates over [{f1:.4g}, {f2:.4g}] Hz, where {Path(mp.file).name} "
                                    f"is trusted, not over the band asked for [{cfg.analysis.f1_hz:g}, "
                                    f"{cfg.analysis.f2_hz or fN:g}] Hz")
        psd = {s.name: source_psd(s, f, cfg.sampling.Ts, periodic) for s in sources}
        systems.append(System(cfg, placeholder, mp, f, mp.response(f), sources, psd, f1, f2, None, (), notes))
    return replace(systems[0], others=tuple(systems[1:]))


@dataclass(frozen=True)
class Analysis:
    """Everything computed for one controller.

    Attributes
    ----------
    name : str
        Controller name in the config.
    controller : DiscreteController
        The designed controller.
    stable : bool
        All sampled closed-loop poles inside the unit circle.
    spectral_radius : float
        Largest closed-loop pole magnitude (1).
    f3db_hz : float
        First -3 dB fall of ``|T|`` in Hz.
    bandwidth_s_hz : float
        First -3 dB rise of ``|S|`` in Hz.
    bandwidth_definition : str
        ``t`` or ``s``: which of the two :attr:`bandwidth_hz` is.
    t_peak_db, s_peak_db : float
        ``||T||_inf`` and ``||S||_inf`` in dB.
    s_1hz : float
        ``|S(j 2 pi 1 Hz)|`` (1).
    margins : list of dict
        Every crossing of the loop broken at the plant input.
    loop : ClosedLoop
        Closed-loop responses on the grid.
    budget : Budget
        The dynamic error budget of the actual (true position) error.
    budget_control : Budget
        The budget of the control error (what the controller sees; Okyay eq. 9).
    disk_margin : dict
        Balanced disk margin of the loop broken at the plant input: ``alpha``,
        ``gain_margin_db`` ``[low, high]``, ``phase_margin_deg``, ``frequency_hz``.
    modulus_margin : float
        ``1/||S_in||_inf`` of the loop broken at the plant input (1).
    domain : str
        The analysis domain.
    above_nyquist : Budget or None
        Hybrid domain: the continuous error's budget from the Nyquist frequency to
        :data:`ABOVE_NYQUIST_FACTOR` times it (sampled sources periodic there).
    above_nyquist_tail_m : float or None
        An estimate of the rms beyond that limit (m), integrating to infinity the power law through
        the mean PSD of the last two sampling periods; ``None`` when the spectrum does not decay
        faster than ``1/f`` there (a white output disturbance has no finite bound).
    repetitive : dict or None
        A repetitive plug-in's criteria (10) and (15), stability with the delay and design values
        (:func:`nanotune.analysis.rc_loop.repetitive_figures`).
    notes : dict
        Why a figure is undefined (``nan``, reported as ``null``): figure name -> reason
        (:func:`nanotune.analysis.metrics.figure_notes`).
    stability : dict or None
        A measured plant: how stability was decided (:func:`nanotune.analysis.measured.nyquist_stability`;
        ``spectral_radius`` is then ``nan``).
    measurements : dict or None
        A measured plant of several files: each file's analysis by file name (this analysis's figures
        are the worst over them).
    units : Units
        The config's units (:mod:`nanotune.config.units`): what the figures in m (``rms_m``) are in.
    crossover_hz : float
        The open loop's first fall through 0 dB (``|L| = 1``), Hz (``nan`` without one).
    """

    name: str
    controller: DiscreteController
    stable: bool
    spectral_radius: float
    f3db_hz: float
    bandwidth_s_hz: float
    t_peak_db: float
    s_peak_db: float
    s_1hz: float
    margins: list
    loop: ClosedLoop
    budget: Budget
    budget_control: Budget = None
    disk_margin: dict = None
    modulus_margin: float = float("nan")
    bandwidth_definition: str = "t"
    domain: str = "hybrid"
    above_nyquist: Budget | None = None
    above_nyquist_tail_m: float | None = None
    repetitive: dict | None = None
    notes: dict = field(default_factory=dict)
    stability: dict | None = None
    measurements: dict | None = None
    units: Units = field(default_factory=Units)
    crossover_hz: float = float("nan")

    @property
    def results_valid(self) -> bool:
        """Whether the figures are results: a stable loop's, or one whose stability is unknown (not unstable)."""
        return self.stable or (self.stability is not None and self.stability.get("verdict") == "unknown")

    @property
    def bandwidth_label(self) -> str:
        """The header of the bandwidth of :attr:`bandwidth_definition`: ``f3dB |T| [Hz]`` or ``f3dB |S| [Hz]``."""
        return "f3dB |S| [Hz]" if self.bandwidth_definition == "s" else "f3dB [Hz]"

    @property
    def error_kind(self) -> str:
        """``continuous`` (hybrid and continuous domains: the position x(t)) or ``sampled`` (discrete: x[k])."""
        return "sampled" if self.domain == "discrete" else "continuous"

    @property
    def margin_figures(self) -> dict:
        """``modulus_margin``, ``disk_margin`` (alpha), ``phase_margin_deg``, ``gain_margin_db`` (smallest).

        A loop without a gain (phase) crossover has no phase (gain) margin: ``nan``, with the reason in
        :attr:`notes`.
        """
        pm, gm = metrics.smallest_margins(self.margins, missing=float("nan"))
        return {"modulus_margin": self.modulus_margin, "disk_margin": self.disk_margin["alpha"],
                "phase_margin_deg": pm, "gain_margin_db": gm}

    @property
    def bandwidth_hz(self) -> float:
        """The bandwidth the config's ``analysis.bandwidth`` names (Hz)."""
        return self.bandwidth_s_hz if self.bandwidth_definition == "s" else self.f3db_hz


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
        return _analyse_measured(system, ctrl, name)
    f = system.f_hz
    G_uy, G_ur = ctrl.freqresp(f)
    cl = close_loop(system.response, G_uy, G_ur)
    poles = closed_loop_poles(system.sampled, ctrl, system.plant_d)
    rho = stability_radius(poles, system.Ts, system.sampled.continuous)
    at = point_fn(system, ctrl) if refine else None
    fc = figure_curves(system, ctrl, cl) if probes else FigureCurves(f, cl.T, cl.S, cl.loop, slice(0, f.size))
    fx = fc.f_hz
    db = metrics._db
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
    fc_hz = metrics.first_crossing(fx, metrics._db(fc.loop), 0.0, True, (lambda x: float(db(at(x).loop)[0])) if at
                                   else None)
    notes = metrics.figure_notes(fx, t_db, s_db, fc.loop, f3, bs, mg, loop_integrators(system, ctrl) > 0)
    bud, bud_c = _budgets(system, cl, notes)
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
                    units=units_of(system.config), crossover_hz=fc_hz)


def _budgets(system: System, cl: ClosedLoop, notes: dict, psd: dict | None = None) -> tuple[Budget, Budget]:
    """The actual and control error budgets (``psd`` on the loop's grid, default the system's), and their notes."""
    psd = system.psd if psd is None else psd
    bud = error_budget(cl, system.sources, system.f1_hz, system.f2_hz, psd)
    if not system.sources:
        notes["rms_m"] = "the config has no noise source (noise: [...]): there is no error budget"
    elif not bud.rms_m["total"] > 0:
        notes["rms_m"] = ("none of the noise sources reaches this loop's error (a state feedback measures the plant's "
                          "states without noise): an rms of 0 would not be a result")
    notes.update(system.notes)
    return bud, error_budget(cl, system.sources, system.f1_hz, system.f2_hz, psd, control=True)


def measured_loop(system: System, ctrl: DiscreteController):
    """A controller on a measured plant: the loop on its band grid and the Nyquist verdict.

    Parameters
    ----------
    system : System
        A measured system.
    ctrl : DiscreteController
        The controller.

    Returns
    -------
    f : numpy.ndarray
        The band grid, Hz (:func:`~nanotune.analysis.nyquist.band_grid`).
    cl : ClosedLoop
        The loop there.
    stability : dict
        :func:`~nanotune.analysis.nyquist.nyquist_stability`, with ``file``.
    narrow : list of dict
        Controller features narrower than three lines.
    low : LowCompletion
        The loop below the band (:func:`~nanotune.analysis.nyquist.low_completion`).
    """
    mp = system.sampled
    f, narrow = band_grid(mp, ctrl)
    G_uy, G_ur = ctrl.freqresp(f)
    cl = close_loop(mp.response(f), G_uy, G_ur)
    sampled = mp.domain != "continuous"
    low = low_completion(mp, ctrl, controller_poles(ctrl.A, ctrl.Ts, float(f[0]))[2])
    stab = nyquist_stability(f, cl.loop, mp, ctrl, system.config.f_nyquist_hz if sampled else float("inf"), low)
    stab["file"] = mp.file
    return f, cl, stab, narrow, low


def _analyse_measured(system: System, ctrl: DiscreteController, name: str) -> Analysis:
    """:func:`analyse` on a measured plant: on its trusted band, stability by the completed Nyquist criterion.

    The loop is evaluated at the lines and between them where the controller or a resolved plant peak
    changes faster than the lines (:func:`~nanotune.analysis.nyquist.band_grid`); every crossing is
    refined there by root finding on the controller times the interpolated plant. The figures are
    reported whatever the verdict but ``unstable`` (``unknown`` keeps them, with its reason).
    """
    if ctrl.plugin is not None:
        raise ModelError("a repetitive plug-in's stability needs a plant model (its delay line's roots), not a "
                         "measured FRF: fit a model with `nanotune fit --model modal`")
    mp = system.sampled
    f, cl, stab, narrow, low = measured_loop(system, ctrl)

    def loop_at(ff):
        G, _ = ctrl.freqresp(ff)
        return -G[:, 0] * mp.response(ff).Pm[:, 0]

    lf = metrics.loop_figures(f, cl.T, cl.S)
    mg = metrics.margins(f, cl.loop, loop_at)
    if low.f_hz.size:  # below the band, on the completion: the gain crossover a loop rising towards DC has there
        # (its phase crossings are not: the asymptote's phase is known to its error only, and a loop running
        # along -180 deg there, a rigid body's, would cross it back and forth in that error)
        below = [m for m in metrics.margins(low.f_hz, low.loop, low.at)
                 if m["frequency_hz"] < f[0] and m["type"] == "phase_margin"]
        mg = [{**m, "extrapolated": True} for m in below] + mg
    noisy = []
    if mp.std is not None:  # a phase crossing where |L| is within the measurement's noise is none
        G_lines, _ = ctrl.freqresp(mp.f_hz)
        loop_std = np.abs(G_lines[:, 0]) * mp.std
        noisy = [m for m in mg if m["type"] == "gain_margin"
                 and abs(loop_at(np.array([m["frequency_hz"]]))[0]) < 2.0 * np.interp(m["frequency_hz"], mp.f_hz,
                                                                                        loop_std)]
        mg = [m for m in mg if m not in noisy]
    notes = metrics.figure_notes(f, lf["t_db"], lf["s_db"], cl.loop, lf["f3db_hz"], lf["bandwidth_s_hz"], mg,
                                 stab["integrators"] > 0)
    if noisy:
        notes["margins"] = (f"{len(noisy)} phase crossing(s) where |L| is within two standard deviations of the "
                            f"measurement's noise (from {noisy[0]['frequency_hz']:.4g} Hz) left out")
    if narrow:
        named = ", ".join(f"{c['frequency_hz']:.4g} Hz (zeta {c['zeta']:.3g})" for c in narrow[:3])
        notes["controller_resolution"] = (f"the controller's pole or zero pair(s) at {named}"
                                          + (f" and {len(narrow) - 3} more" if len(narrow) > 3 else "")
                                          + " are narrower than three lines: the loop there is the exact controller "
                                            "times the plant interpolated between lines")
    integrating = stab["integrators"] > 0
    notes.update(beyond_band_notes(f, cl.loop, mg, integrating))
    s1 = abs(metrics.value_at(f, cl.S, S_FREQ_HZ)) if f[0] <= S_FREQ_HZ <= f[-1] else float("nan")
    if not np.isfinite(s1):
        notes["s_1hz"] = f"1 Hz lies outside the trusted band [{f[0]:.4g}, {f[-1]:.4g}] Hz"
    psd = {s.name: source_psd(s, f, system.Ts, system.sampled.domain == "hybrid") for s in system.sources}
    bud, bud_c = _budgets(system, cl, notes, psd)
    stable = stab["verdict"] == "stable"
    if not stable:
        notes["stable"] = stab["reason"]
    fx, Lx = (np.concatenate([low.f_hz, f]), np.concatenate([low.loop, cl.loop])) if low.f_hz.size else (f, cl.loop)

    def loop_any(ff):  # the completion below the band, the band (lines and between them) in it
        ff = np.atleast_1d(np.asarray(ff, dtype=float))
        out = np.empty(ff.shape, dtype=complex)
        below = ff < f[0]
        if np.any(below):
            out[below] = low.at(ff[below])
        if np.any(~below):
            out[~below] = loop_at(np.minimum(ff[~below], f[-1]))
        return out

    fc_hz = metrics.first_crossing(fx, metrics._db(Lx), 0.0, True, lambda x: float(metrics._db(loop_any(x))[0]))
    return Analysis(name, ctrl, stable, float("nan"), lf["f3db_hz"], lf["bandwidth_s_hz"], lf["t_peak_db"],
                    lf["s_peak_db"], s1, mg, cl, bud, bud_c, metrics.disk_margin(fx, Lx, loop_any),
                    metrics.modulus_margin(fx, Lx, loop_any), system.config.analysis.bandwidth, system.sampled.domain,
                    None, None, None, notes, stab, units=units_of(system.config), crossover_hz=fc_hz)


#: how the worst case over measurements takes each figure: the smallest or the largest
_WORST = {"f3db_hz": min, "bandwidth_s_hz": min, "t_peak_db": max, "s_peak_db": max, "s_1hz": max,
          "modulus_margin": min, "crossover_hz": min}


def worst_case(analyses: list[Analysis]) -> Analysis:
    """The worst case over one controller's analyses on several measurements of a plant.

    Each figure is the worst over the measurements (the smallest bandwidth and margin, the largest
    peak), the margins are every measurement's crossings (each with its ``file``), the stability is
    the worst verdict, and the loop curves and the budget are those of the measurement with the
    largest total rms. Each measurement's own analysis is in :attr:`Analysis.measurements`.
    """
    if len(analyses) == 1:
        return analyses[0]
    files = [Path(a_.stability["file"]).name for a_ in analyses]
    totals = np.nan_to_num([a_.budget.rms_m.get("total", 0.0) for a_ in analyses], nan=-1.0)
    base = analyses[int(np.argmax(totals))]
    upd = {k: fn(getattr(a_, k) for a_ in analyses) for k, fn in _WORST.items()}
    upd = {k: (v if all(np.isfinite(getattr(a_, k)) for a_ in analyses) else float("nan")) for k, v in upd.items()}
    margins = sorted(({**c, "file": fl} for a_, fl in zip(analyses, files, strict=True) for c in a_.margins),
                     key=lambda c: c["frequency_hz"])
    disk = min((a_.disk_margin for a_ in analyses), key=lambda d: d["alpha"])
    order = {"unstable": 0, "unknown": 1, "stable": 2}
    stab = min((a_.stability for a_ in analyses), key=lambda st: order[st["verdict"]])
    notes = {}
    for a_, fl in zip(analyses, files, strict=True):
        for k, v in a_.notes.items():
            notes[k] = f"{notes[k]}; {fl}: {v}" if k in notes else f"{fl}: {v}"
    return replace(base, stable=all(a_.stable for a_ in analyses), margins=margins, disk_margin=disk,
                   stability=stab, notes=notes, measurements=dict(zip(files, analyses, strict=True)), **upd)


#: a measured FRF more than this factor from the model it is compared with (median over its lines) is in
#: another unit; a median phase difference beyond this (deg) is the opposite sign
CONTRADICTION_FACTOR, CONTRADICTION_DEG = 10.0, 135.0


def measurement_contradictions(model: System, measured: System) -> list[str]:
    """Lines for each measured FRF whose scale or sign contradicts the model it is compared with.

    The median over the lines of ``H_measured / H_model`` (both as the loop sees them: the hold, delays
    and filters inside): a magnitude more than :data:`CONTRADICTION_FACTOR` off is another unit (an FRF
    in µm against a model in m is 1e6 off), a phase beyond :data:`CONTRADICTION_DEG` the opposite sign
    (a load-side sensor recorded inverted).

    Parameters
    ----------
    model : System
        The model's system.
    measured : System
        A measured system (its :attr:`System.others` too).

    Returns
    -------
    list of str
        ``warning:`` lines (none when the two agree in scale and sign).
    """
    out = []
    for s in (measured, *measured.others):
        f = s.f_hz
        line = contradiction(s.sampled.response(f).Pm[:, 0], model.sampled.response(f).Pm[:, 0],
                             Path(s.sampled.file).name)
        out += [line] if line else []
    return out


def contradiction(H_measured: np.ndarray, H_model: np.ndarray, name: str) -> str | None:
    """A ``warning:`` line when a measured response is in another unit or sign than the model's (else ``None``).

    Parameters
    ----------
    H_measured, H_model : numpy.ndarray
        The two responses at the same frequencies.
    name : str
        The measurement's name for the line.

    Returns
    -------
    str or None
        The line.
    """
    Hm, H0 = np.asarray(H_measured), np.asarray(H_model)
    ok = np.isfinite(Hm) & np.isfinite(H0) & (np.abs(Hm) > 0) & (np.abs(H0) > 0)
    if not np.any(ok):
        return None
    r = Hm[ok] / H0[ok]
    mag = float(np.median(np.log10(np.abs(r))))
    phase = float(np.degrees(np.angle(np.sum(r / np.abs(r)))))
    if abs(mag) > np.log10(CONTRADICTION_FACTOR):
        return (f"warning: {name} is {10 ** mag:.3g} times the model (median over its {int(ok.sum())} lines): "
                "in another unit (an FRF in um against a model in m is 1e6)?")
    if abs(phase) > CONTRADICTION_DEG:
        return (f"warning: {name} has the opposite sign of the model (its phase {phase:+.0f} deg from the "
                "model's): a sensor recorded inverted? plant.sign: -1 on the measurement turns it")
    return None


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
