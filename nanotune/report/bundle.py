"""The files of a budget run, written into a (temporary) results folder."""

from __future__ import annotations

from pathlib import Path

from nanotune.config.loader import portable_data
from nanotune.io.results import provenance, write_json, write_yaml
from nanotune.report import plots
from nanotune.report.export import budget_json, write_budget_csv


def write_budget_bundle(folder: Path, analyses, system) -> None:
    """Write ``budget.json``, ``budget.csv`` and the three budget plots.

    Parameters
    ----------
    folder : pathlib.Path
        Destination folder (exists).
    analyses : list of Analysis
        Results per controller.
    system : System
        The analysed system.
    """
    write_json(folder / "budget.json", budget_json(analyses, system))
    write_budget_csv(folder / "budget.csv", analyses)
    plots.plot_sensitivities(analyses, system, folder / "sensitivities.png")
    plots.plot_cumulative(analyses, folder / "cumulative_psd.png")
    plots.plot_st(analyses, folder / "sensitivity_complementary.png")


def budget_into(loaded, names: list[str] | None, folder: Path, file: str = "<config>"):
    """Design and analyse the named controllers and write the whole budget run into a folder.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    names : list of str or None
        Controllers (default: all).
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    file : str
        Name of the config for the provenance.

    Returns
    -------
    analyses : list of Analysis
        Results per controller.
    system : System
        The analysed system.
    """
    from nanotune.errors import ConfigError, NanotuneError
    from nanotune.system import analyse_config, build_system

    try:
        system = build_system(loaded.config)
        analyses = analyse_config(system, names)
    except ConfigError:
        raise
    except NanotuneError as exc:
        raise type(exc)(f"{file}: {exc}") from None
    write_budget_bundle(folder, analyses, system)
    write_yaml(folder / "config.resolved.yaml", portable_data(loaded))
    write_json(folder / "provenance.json", provenance(loaded.sha256, file, "budget"))
    return analyses, system


def robust_into(loaded, controller: str | None, samples: int | None, spread: float | None, seed: int,
                parameters: list[str] | None, workers: int, folder: Path, file: str = "<config>",
                progress=None) -> dict:
    """Run the Monte-Carlo robustness check and write ``robust.json``, ``robust_samples.csv`` and histograms.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    controller : str or None
        Controller name (default: the first).
    samples : int or None
        Number of drawn plants (default: ``robust.samples`` or 100).
    spread : float or None
        Relative half-width (default: ``robust.spread`` or 0.15).
    seed : int
        Seed.
    parameters : list of str or None
        Parameters to vary (default: ``robust.parameters`` or all physical ones).
    workers : int
        Processes.
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    file : str
        Name of the config.
    progress : callable, optional
        ``progress(done)``.

    Returns
    -------
    dict
        The ``robust.json`` document.
    """
    from nanotune.config.schema import RobustSpec
    from nanotune.errors import ConfigError
    from nanotune.report.robustplots import plot_histograms
    from nanotune.robust import monte_carlo

    cfg = loaded.config
    rs = cfg.robust or RobustSpec()
    name = controller or next(iter(cfg.controllers))
    if name not in cfg.controllers:
        raise ConfigError(f"unknown controller {name!r} (have: {', '.join(cfg.controllers)})", file, "controllers")
    params = list(parameters or rs.parameters or [])
    have = list(cfg.plant.values())
    for p in params:
        if p not in have:
            raise ConfigError(f"{p!r} is not a parameter of the plant (plant parameters: {', '.join(have)})",
                              "--parameter")
    if not (params or have):
        raise ConfigError(f"the {cfg.plant.kind} plant has no physical parameters to vary (robust needs a "
                          "vca_stage plant)", file, "plant.kind")
    doc = monte_carlo(cfg, name, samples or rs.samples, spread if spread is not None else rs.spread, seed,
                      params or None, workers, progress)
    per = {k: v for k, v in doc.items() if k not in ("draws", "results")}
    write_json(folder / "robust.json", per)
    rows = ["index,stable,spectral_radius,f3db_hz,s_peak_db,t_peak_db,rms_m_total," + ",".join(doc["parameters"])]
    for i, (d, r) in enumerate(zip(doc["draws"], doc["results"])):
        vals = [r.get(k) for k in ("spectral_radius", "f3db_hz", "s_peak_db", "t_peak_db", "rms_m_total")]
        rows.append(",".join([str(i), str(r["stable"]).lower()] + ["" if v is None else f"{v:.8g}" for v in vals]
                             + [f"{d[p]:.8g}" for p in doc["parameters"]]))
    (folder / "robust_samples.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    write_json(folder / "provenance.json", provenance(loaded.sha256, file, "robust"))
    plot_histograms(doc, folder / "robust_histograms.png")
    return per
