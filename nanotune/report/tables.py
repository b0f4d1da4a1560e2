"""Rich tables for the terminal, from result objects only."""

from __future__ import annotations

from rich.table import Table


def budget_table(analyses, source_names: list[str]) -> Table:
    """One row per controller: stability, figures, rms per source and total in nm.

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.
    source_names : list of str
        Noise source names (columns).

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title="Dynamic error budget")
    for col in ("controller", "stable", "f3dB [Hz]", "‖T‖∞ [dB]", "‖S‖∞ [dB]", "|S(1 Hz)|"):
        t.add_column(col, justify="right" if col != "controller" else "left")
    for n in source_names:
        t.add_column(f"{n} [nm]", justify="right")
    t.add_column("total [nm]", justify="right", style="bold")
    for a in analyses:
        r = a.budget.rms_m
        t.add_row(a.name, "yes" if a.stable else "[red]NO[/red]", f"{a.f3db_hz:.1f}", f"{a.t_peak_db:.2f}",
                  f"{a.s_peak_db:.2f}", f"{a.s_1hz:.2e}", *[f"{r[n] * 1e9:.3f}" for n in source_names],
                  f"{r['total'] * 1e9:.3f}")
    return t


def margins_table(analyses) -> Table:
    """Every crossing of every controller's loop broken at the plant input.

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title="Margins at every crossing (loop broken at the plant input)")
    for col in ("controller", "type", "frequency [Hz]", "margin"):
        t.add_column(col)
    for a in analyses:
        for m in a.margins:
            val = f"{m['margin_deg']:.1f} deg" if m["type"] == "phase_margin" else f"{m['margin_db']:.2f} dB"
            t.add_row(a.name, m["type"].replace("_", " "), f"{m['frequency_hz']:.1f}", val)
    return t
