"""``nanotune budget``: design and analyse controllers, write the budget files and figures."""

from __future__ import annotations

from pathlib import Path

from nanotune.errors import ConfigError, NanotuneError
from nanotune.report import plots
from nanotune.report.export import budget_json, write_budget_csv
from nanotune.report.figures import save_figure
from nanotune.runs.common import Outcome, Progress, select_controllers, write_document, write_provenance
from nanotune.runs.options import BudgetOptions
from nanotune.system import analyse_config, build_system

FILES = ("budget.json", "budget.csv", "sensitivities.png", "cumulative_psd.png", "sensitivity_complementary.png",
         "config.resolved.yaml", "provenance.json")


def write_budget_files(folder: Path, analyses, system) -> dict:
    """Write ``budget.json``, ``budget.csv`` and the three budget figures.

    Parameters
    ----------
    folder : pathlib.Path
        Destination folder (exists).
    analyses : list of Analysis
        Results per controller.
    system : System
        The analysed system.

    Returns
    -------
    dict
        The ``budget.json`` document.
    """
    doc = write_document(folder, "budget.json", budget_json(analyses, system))
    write_budget_csv(folder / "budget.csv", analyses)
    save_figure(plots.plot_sensitivities(analyses, system), folder / "sensitivities.png")
    save_figure(plots.plot_cumulative(analyses), folder / "cumulative_psd.png")
    save_figure(plots.plot_st(analyses), folder / "sensitivity_complementary.png")
    return doc


def analyse_named(loaded, names: list[str] | None):
    """Build the system and analyse the named controllers; a model or design error names the config.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    names : list of str or None
        Controllers (default: all).

    Returns
    -------
    analyses : list of Analysis
        Per controller.
    system : System
        The analysed system.
    """
    try:
        system = build_system(loaded.config)
        return analyse_config(system, names), system
    except ConfigError:
        raise
    except NanotuneError as exc:
        raise type(exc)(f"{loaded.file}: {exc}") from None


def budget_into(loaded, options: BudgetOptions, folder: Path, *, progress: Progress | None = None) -> Outcome:
    """Run ``budget`` into a folder.

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : BudgetOptions
        Controllers.
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    progress : callable, optional
        Progress reports.

    Returns
    -------
    Outcome
        ``doc`` is ``budget.json``; ``result`` is ``(analyses, system)``.
    """
    names = select_controllers(loaded.config, options.controller, loaded.file)
    if progress:
        progress("budget", 0, len(names))
    analyses, system = analyse_named(loaded, names)
    doc = write_budget_files(folder, analyses, system)
    write_provenance(folder, loaded, "budget")
    if progress:
        progress("budget", len(names), len(names))
    return Outcome("budget", doc, "ok", tuple(budget_warnings(analyses)), (analyses, system))


def budget_warnings(analyses) -> list[str]:
    """One line per controller that is unstable (its figures are not a result)."""
    return [f"{a.name}: closed loop UNSTABLE (spectral radius {a.spectral_radius:.6f}): its figures are null"
            for a in analyses if not a.stable]
