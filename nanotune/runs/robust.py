"""``nanotune robust``: the nominal controller on plants drawn within +-spread; files and histograms."""

from __future__ import annotations

from pathlib import Path

from nanotune.config.schema import RobustSpec
from nanotune.errors import ConfigError, ModelError
from nanotune.io.results import write_csv
from nanotune.kinds import plant_parameters
from nanotune.report.figures import save_figure
from nanotune.report.robustplots import plot_histograms
from nanotune.robust.montecarlo import FIGURES, monte_carlo
from nanotune.runs.common import Outcome, Progress, select_one, write_document, write_provenance
from nanotune.runs.options import RobustOptions


def _parameters(cfg, options: RobustOptions, rs: RobustSpec, file: str) -> list[str] | None:
    params = list(options.parameters or rs.parameters or [])
    try:
        have = list(plant_parameters(cfg.plant))
    except ModelError as exc:
        raise ConfigError(str(exc), file, "plant") from None
    for p in params:
        if p not in have:
            raise ConfigError(f"{p!r} is not a varied parameter of the plant (have: {', '.join(have)})",
                              "--parameter")
    return params or None


def write_samples_csv(path: Path, r) -> None:
    """``robust_samples.csv``: one row per drawn plant (figures, then the drawn values)."""
    header = ["index", "stable", "spectral_radius", *FIGURES, *r.parameters]
    rows = []
    for i, (d, x) in enumerate(zip(r.draws, r.results, strict=True)):
        vals = [x.get(k) for k in ("spectral_radius", *FIGURES)]
        rows.append([str(i), str(x["stable"]).lower()] + ["" if v is None else f"{v:.8g}" for v in vals]
                    + [f"{d[p]:.8g}" for p in r.parameters])
    write_csv(path, header, rows)


def robust_into(loaded, options: RobustOptions, folder: Path, *, progress: Progress | None = None) -> Outcome:
    """Run ``robust`` into a folder: ``robust.json``, ``robust_samples.csv``, ``robust_histograms.png``.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : RobustOptions
        Controller, samples, spread, parameters, seed, workers.
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    progress : callable, optional
        ``progress("robust", done, total)``.

    Returns
    -------
    Outcome
        ``doc`` is ``robust.json``; ``result`` the :class:`~nanotune.robust.montecarlo.RobustResult`.
    """
    cfg = loaded.config
    rs = cfg.robust or RobustSpec()
    name = select_one(cfg, options.controller, loaded.file)
    params = _parameters(cfg, options, rs, loaded.file)
    samples = options.samples or rs.samples
    report = (lambda n: progress("robust", n, samples)) if progress else None
    r = monte_carlo(cfg, name, samples, options.spread if options.spread is not None else rs.spread, options.seed,
                    params, options.workers, report, scheduler=options.scheduler)
    doc = write_document(folder, "robust.json", r.summary() | {"samples_requested": samples})
    write_samples_csv(folder / "robust_samples.csv", r)
    write_provenance(folder, loaded, "robust", resolved=False)
    save_figure(plot_histograms(r), folder / "robust_histograms.png")
    if r.interrupted:
        return Outcome("robust", doc, "interrupted", (f"interrupted after {r.samples} of {samples} draws",), r)
    if r.stable_fraction < options.min_stable:
        top = ", ".join(f"{d['parameter']} ({d['rank_correlation']:+.2f})" for d in r.drivers()[:3])
        return Outcome("robust", doc, "failed", (f"UNMET stable fraction {r.stable_fraction * 100:.1f} % < "
                                                 f"{options.min_stable * 100:g} % (--min-stable); instability "
                                                 f"driven most by: {top}",), r)
    return Outcome("robust", doc, "ok", (), r)
