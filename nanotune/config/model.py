"""The whole configuration: :class:`Config` and the checks across its parts."""

from __future__ import annotations

from pydantic import Field, model_validator

from nanotune.config.base import RootError, Spec
from nanotune.config.controllers import CONTROLLER_SPECS, ControllerSpec, controller_union
from nanotune.config.fitting import FitSpec, RobustSpec
from nanotune.config.motion import FeedforwardSpec, MoveSpec
from nanotune.config.noise import FiltersSpec, NoiseSpec, SamplingSpec
from nanotune.config.plant import PLANT_SPECS, PlantSpec, plant_union
from nanotune.config.targets import AnalysisSpec, TargetsSpec
from nanotune.config.units import POSITION_UNITS, UnitsSpec

MAX_CONTROLLERS = 64
#: the most input-delay samples a plant may have (each is a state of the sampled loop)
MAX_DELAY_SAMPLES = 400


class Config(Spec):
    """A whole nanotune configuration."""

    plant: PlantSpec = Field(description="the plant (kind: vca_stage, transfer_function, state_space, modal or frd)")
    sampling: SamplingSpec = Field(description="the controller's sampling")
    filters: FiltersSpec = Field(FiltersSpec(), description="anti-aliasing filters")
    noise: tuple[NoiseSpec, ...] = Field((), description="uncorrelated noise sources")
    controllers: dict[str, ControllerSpec] = Field(min_length=1, max_length=MAX_CONTROLLERS,
                                                   description=f"controllers by name (at most {MAX_CONTROLLERS})")
    analysis: AnalysisSpec = Field(AnalysisSpec(), description="frequency-domain analysis")
    targets: TargetsSpec = Field(TargetsSpec(), description="the optimisation targets and cost")
    fit: FitSpec | None = Field(None, description="the FRF fit of `nanotune fit`")
    robust: RobustSpec | None = Field(None, description="defaults of `nanotune robust`")
    units: UnitsSpec = Field(UnitsSpec(), description="the position and input units the config is written in")
    reference: MoveSpec | None = Field(None, description="a move as the reference: its tracking error in the budget "
                                                         "and in simulate --reference move")
    feedforward: FeedforwardSpec | None = Field(None, description="feedforward from the move's derivatives")

    @model_validator(mode="before")
    @classmethod
    def _rms_defaults(cls, data):
        """The cost's rms target and its normalisation default to 1 nm in the position unit, for a length only."""
        if not isinstance(data, dict):
            return data
        units = data.get("units") if isinstance(data.get("units"), dict) else {}
        quantity, factor = POSITION_UNITS.get(units.get("position", "m"), ("length", 1.0))
        targets = data.get("targets", {})
        if not isinstance(targets, dict):
            return data
        fill = {}
        if "x_rms_max_m" not in targets:
            fill["x_rms_max_m"] = 1e-9 / factor if quantity == "length" else None
        if "w2" not in targets:
            fill["w2"] = 1e-9 / factor if quantity == "length" else None
        return {**data, "targets": {**targets, **fill}} if fill else data

    @model_validator(mode="after")
    def _consistent(self) -> Config:
        _check_outputs(self)
        _check_noise_names(self)
        _check_bands(self)
        _check_delay(self)
        _check_measured(self)
        _check_modal(self)
        _check_move(self)
        for check in CONFIG_CHECKS:
            check(self)
        return self

    @property
    def f_nyquist_hz(self) -> float:
        """Nyquist frequency ``1/(2 Ts)`` in Hz."""
        return 0.5 / self.sampling.Ts


#: checks across the config that need to know more than the schema: ``check(cfg)`` raises a
#: :class:`~nanotune.config.base.RootError`; the kind registry adds its own (:func:`register_config_check`)
CONFIG_CHECKS: list = []


def register_config_check(check) -> None:
    """Run ``check(cfg)`` on every config validated from now on (it raises a ``RootError`` on a problem)."""
    if check not in CONFIG_CHECKS:
        CONFIG_CHECKS.append(check)


def register_controller_spec(spec: type) -> None:
    """Add a controller kind's spec to the ``controllers`` union (a kind defined outside nanotune, a test's toy kind).

    Parameters
    ----------
    spec : type
        A :class:`~nanotune.config.base.Spec` subclass with a ``kind: Literal["..."]`` field.
    """
    if spec not in CONTROLLER_SPECS:
        CONTROLLER_SPECS.append(spec)
        Config.model_fields["controllers"].annotation = dict[str, controller_union()]
        Config.model_rebuild(force=True)


def register_plant_spec(spec: type) -> None:
    """Add a plant kind's spec to the ``plant`` union (see :func:`register_controller_spec`)."""
    if spec not in PLANT_SPECS:
        PLANT_SPECS.append(spec)
        Config.model_fields["plant"].annotation = plant_union()
        Config.model_rebuild(force=True)


def _check_outputs(cfg: Config) -> None:
    if cfg.plant.n_outputs < 2:
        for i, src in enumerate(cfg.noise):
            if src.location == "current_sensor":
                raise RootError(f"noise.{i}.location", "the plant has no current output for a current_sensor source")
        if cfg.filters.current is not None:
            raise RootError("filters.current", "the plant has no current output to filter")
    if getattr(cfg.plant, "Ts", None) is not None and (cfg.filters.current or cfg.filters.position):
        raise RootError("filters", "a discrete plant (plant.Ts) already contains its filters: give none")


#: at most this many characters in a controller or noise-source name
MAX_NAME = 80


def name_problem(name: str) -> str | None:
    """Why a controller or noise-source name is refused (``None`` when it is fine).

    Names are data: they become folder names, C identifiers, comments and CSV headers (each of
    them sanitised or escaped there), but a NUL, a control character or a path separator in a name
    is a mistake, and ``.``/``..`` would be a path of its own.
    """
    if not name.strip():
        return "a name must not be empty"
    if len(name) > MAX_NAME:
        return f"a name has at most {MAX_NAME} characters (got {len(name)})"
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in name):
        return f"a name must not hold a NUL or another control character (got {name!r})"
    if "/" in name or "\\" in name:
        return f"a name must not hold a path separator (got {name!r})"
    if name.strip() in (".", ".."):
        return f"{name!r} is not a name"
    return None


def _check_noise_names(cfg: Config) -> None:
    names = [s.name for s in cfg.noise]
    dup = {x for x in names if names.count(x) > 1}
    if dup:
        raise RootError("noise", f"noise source names must be unique (repeated: {', '.join(sorted(dup))})")
    for i, n in enumerate(names):
        if (why := name_problem(n)) is not None:
            raise RootError(f"noise.{i}.name", why)
        if n == "move" and cfg.reference is not None:
            raise RootError(f"noise.{i}.name", "'move' names the budget's row of the reference move: rename the source")
    for n in cfg.controllers:
        if (why := name_problem(n)) is not None:
            raise RootError("controllers", why)


def _check_move(cfg: Config) -> None:
    ff = cfg.feedforward
    if ff is None or ff.snap in (0, 0.0) or (cfg.reference is not None and cfg.reference.s_max is not None):
        return
    raise RootError("feedforward.snap", "a snap feedforward needs a snap-limited move: reference: {kind: move, ..., "
                                        "s_max} (a jerk-limited one has no snap)")


def _check_delay(cfg: Config) -> None:
    delay = getattr(cfg.plant, "delay_s", 0.0)
    n = delay / cfg.sampling.Ts
    if n > MAX_DELAY_SAMPLES:
        raise RootError("plant.delay_s", f"a delay of {delay:g} s is {n:,.0f} samples; at most {MAX_DELAY_SAMPLES} "
                                         "are supported (each is a state of the sampled loop)")


def _check_measured(cfg: Config) -> None:
    """A sampled measurement already holds the hold, the delays and the filters: none may be added twice."""
    mf = cfg.targets.measured_frf
    if mf is not None and mf.measured == "sampled" and cfg.analysis.domain == "continuous":
        raise RootError("targets.measured_frf.measured", "a sampled measurement (hold and delays inside) cannot "
                                                         "hold a continuous-domain design: analyse in the hybrid "
                                                         "or discrete domain, or give measured: continuous")
    if getattr(cfg.plant, "kind", None) != "frd" or cfg.plant.measured != "sampled":
        return
    for key in ("position", "current"):
        if getattr(cfg.filters, key) is not None:
            raise RootError(f"filters.{key}", "plant.measured is sampled: the measured FRF already contains the "
                                              "anti-aliasing filters (give none, or measured: continuous for an "
                                              "analyser's FRF of the analogue plant)")
    if cfg.analysis.domain == "continuous":
        raise RootError("analysis.domain", "plant.measured is sampled (hold and delays inside): analyse it in the "
                                           "hybrid or discrete domain")


def _check_modal(cfg: Config) -> None:
    """A modal plant's feedthrough without a lag is a direct term the sampled loop cannot hold."""
    p = cfg.plant
    if getattr(p, "kind", None) == "modal" and p.feedthrough and p.lag_hz is None and cfg.analysis.domain != "continuous":
        raise RootError("plant.feedthrough", "a sampled loop needs a strictly proper plant: a feedthrough needs "
                                             "lag_hz (the actuator lag makes it dynamic), or give feedthrough: 0, or "
                                             "analyse in the continuous domain")


def _check_bands(cfg: Config) -> None:
    fN = cfg.f_nyquist_hz
    g = cfg.analysis.grid
    fmax = g.f_max_hz or fN
    if not g.f_min_hz < fmax:
        raise RootError("analysis.grid", f"f_min_hz must be below f_max_hz ({fmax} Hz)")
    f2 = cfg.analysis.f2_hz or fN
    if cfg.analysis.domain == "discrete" and f2 > fN * (1 + 1e-12):
        raise RootError("analysis.f2_hz", f"the discrete domain ends at the Nyquist frequency ({fN:g} Hz)")
    if not cfg.analysis.f1_hz < f2:
        raise RootError("analysis", f"f1_hz must be below f2_hz ({f2} Hz)")
    if not (g.f_min_hz <= cfg.analysis.f1_hz and f2 <= fmax * (1 + 1e-12)):
        raise RootError("analysis", f"the rms band [{cfg.analysis.f1_hz:g}, {f2:g}] Hz must lie inside the "
                                    f"grid [{g.f_min_hz:g}, {fmax:g}] Hz")
