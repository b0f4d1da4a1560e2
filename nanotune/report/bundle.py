"""The files of a budget run, written into a (temporary) results folder."""

from __future__ import annotations

from pathlib import Path

from nanotune.io.results import write_json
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
