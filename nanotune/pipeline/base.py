"""The pipeline's two result types: the controller-independent :class:`System` and one controller's :class:`Analysis`.

Shared by the model path (:mod:`nanotune.pipeline.system`) and the measured-plant path
(:mod:`nanotune.pipeline.measured`), with the budgets both compute the same way (:func:`budgets`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nanotune.analysis import metrics
from nanotune.analysis.loop import ClosedLoop, PlantResponse, SampledPlant
from nanotune.analysis.measured import MeasuredPlant
from nanotune.config.schema import Config
from nanotune.config.units import Units
from nanotune.deb.integrate import Budget, error_budget
from nanotune.design.controller import DiscreteController
from nanotune.plant.statespace import StateSpace

S_FREQ_HZ = 1.0  # |S(j 2 pi 1 Hz)| of Table I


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
    tracking : dict or None
        The config's move through this loop (:func:`nanotune.pipeline.motion.move_tracking`); ``None``
        without one.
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
    tracking: dict | None = None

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


def budgets(system: System, cl: ClosedLoop, notes: dict, psd: dict | None = None) -> tuple[Budget, Budget]:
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



__all__ = ["Analysis", "S_FREQ_HZ", "System", "budgets"]
