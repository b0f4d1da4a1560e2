"""``nanotune budget``: design and analyse controllers, write the budget files and figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nanotune.config.units import POSITION_UNITS, Units, units_of
from nanotune.errors import ConfigError, NanotuneError
from nanotune.pipeline.motion import MOVE_SOURCE
from nanotune.pipeline.system import analyse_config, build_system
from nanotune.report.terminal import budget_table, margins_table
from nanotune.runs.budgetdoc import budget_json, unstable_reason, write_budget_csv
from nanotune.runs.common import BudgetData, Progress, select_controllers
from nanotune.runs.options import BudgetOptions
from nanotune.runs.result import Artifact, CommandResult, FigureSpec, make_result, write_result


def budget_figures(analyses, system) -> list[FigureSpec]:
    """The budget's figures of some analyses (``budget``'s, and the tuned design's of ``optimize``).

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.
    system : System
        The analysed system.

    Returns
    -------
    list of FigureSpec
        Sensitivities, cumulative PSDs, |S| and |T|, a repetitive plug-in's criteria, and for the loops whose
        figures are results the loop's Bode and Nyquist plots and the error PSD.
    """
    P = "nanotune.report.plots:"
    out = [FigureSpec("sensitivities.png", P + "plot_sensitivities", (analyses, system)),
           FigureSpec("cumulative_psd.png", P + "plot_cumulative", (analyses,)),
           FigureSpec("sensitivity_complementary.png", P + "plot_st", (analyses,))]
    if any(a.repetitive is not None for a in analyses):
        out.append(FigureSpec("repetitive_criteria.png", P + "plot_repetitive",
                              ([a for a in analyses if a.repetitive is not None],)))
    stable = [a for a in analyses if a.results_valid]  # an unknown verdict keeps its figures
    if stable:
        out += [FigureSpec("loop_bode.png", P + "plot_loop_bode", (stable,)),
                FigureSpec("nyquist.png", P + "plot_nyquist", (stable,)),
                FigureSpec("error_psd.png", P + "plot_error_psd", (stable,))]
    return out


def budget_artifacts(analyses) -> list[Artifact]:
    """``budget.csv``: the cumulative position-error PSD per controller and source."""
    return [Artifact("budget.csv", lambda path: write_budget_csv(path, analyses))]


def _budget_tables(result) -> list:
    d = result.data
    names = [s.name for s in d.system.sources]
    if any(a.tracking is not None for a in d.analyses):
        names.append(MOVE_SOURCE)
    return [budget_table(list(d.analyses), names), margins_table(list(d.analyses))]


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


def budget(loaded, options: BudgetOptions, progress: Progress | None = None) -> CommandResult:
    """``budget``: design and analyse the controllers (computes; :func:`~nanotune.runs.result.write_result` writes).

    Parameters
    ----------
    loaded : LoadedConfig
        The validated config.
    options : BudgetOptions
        Controllers, ``strict``.
    progress : callable, optional
        Progress reports.

    Returns
    -------
    CommandResult
        ``budget.json``, ``budget.csv``, the figures; ``data`` a :class:`~nanotune.runs.common.BudgetData`.
    """
    notes: list[str] = []
    names = select_controllers(loaded.config, options.controller, loaded.file, notes)
    if progress:
        progress("budget", 0, len(names))
    analyses, system = analyse_named(loaded, names)
    if progress:
        progress("budget", len(names), len(names))
    status = "failed" if options.strict and any(not a.stable for a in analyses) else "ok"
    units = units_of(loaded.config)
    if loaded.config.reference is not None and system.measured:
        notes.append("warning: reference: the move's tracking error needs a plant model (a measured plant is known at "
                     "its lines only): left out; fit one with `nanotune fit --model modal`")
    return make_result("budget", budget_json(analyses, system), "budget.json", status=status,
                       messages=tuple(notes + budget_warnings(analyses, units)),
                       data=BudgetData(tuple(analyses), system), artifacts=tuple(budget_artifacts(analyses)),
                       figures=tuple(budget_figures(analyses, system)), tables=_budget_tables, loaded=loaded,
                       units=units)


def budget_into(loaded, options: BudgetOptions, folder: Path, *, progress: Progress | None = None) -> CommandResult:
    """:func:`budget`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(budget(loaded, options, progress), folder)


#: below these a controller gets a warning line: modulus margin (1), phase margin (deg), gain margin (dB)
WARN_MODULUS, WARN_PHASE_DEG, WARN_GAIN_DB = 0.3, 20.0, 3.0


def margin_warnings(analyses) -> list[str]:
    """A line per controller whose smallest margins are dangerously small, or whose f3dB the feedforward sets."""
    out = []
    for a in analyses:
        if not a.results_valid:
            continue
        m = a.margin_figures
        low = [f"modulus margin {m['modulus_margin']:.3f} < {WARN_MODULUS}"] if m["modulus_margin"] < WARN_MODULUS else []
        if m["phase_margin_deg"] < WARN_PHASE_DEG:
            low.append(f"phase margin {m['phase_margin_deg']:.1f} deg < {WARN_PHASE_DEG:g} deg")
        if m["gain_margin_db"] < WARN_GAIN_DB:
            low.append(f"gain margin {m['gain_margin_db']:.2f} dB < {WARN_GAIN_DB:g} dB")
        if low:
            out.append(f"warning: {a.name}: " + ", ".join(low))
        if a.f3db_hz > 3 * a.bandwidth_s_hz and not a.controller.error_feedback:
            out.append(f"note: {a.name}: the |T| bandwidth ({a.f3db_hz:.0f} Hz) is more than 3x the |S| bandwidth "
                       f"({a.bandwidth_s_hz:.0f} Hz): the reference feedforward, not the feedback, sets f3dB")
    return out


#: the continuous error above the Nyquist frequency gets a warning above this fraction of the in-band total
WARN_ABOVE_NYQUIST = 0.05


def above_nyquist_warnings(analyses) -> list[str]:
    """A line per controller whose continuous error above Nyquist exceeds 5 % of the in-band total."""
    out = []
    for a in analyses:
        if a.stable and a.above_nyquist is not None:
            above, inband = a.above_nyquist.rms_m["total"], a.budget.rms_m["total"]
            if inband > 0 and above > WARN_ABOVE_NYQUIST * inband:
                out.append(f"warning: {a.name}: the continuous error above the Nyquist frequency is "
                           f"{above * 1e9:.4g} nm rms, {above / inband * 100:.0f} % of the in-band total "
                           f"(rms_above_nyquist_m)")
    return out


def repetitive_notes(analyses) -> list[str]:
    """A line per repetitive plug-in: criterion (10) (and (15)), the delay, and how stability was decided."""
    out = []
    for a in analyses:
        r = a.repetitive
        if r is None:
            continue
        line = (f"{a.name}: repetitive Tp {r['period_s']:.6g} s, delta {r['delta_s']:.7g} s"
                + (f" ({r['delay_samples']} + {r['fractional_delay_samples']:.4f} samples)" if "delay_samples" in r
                   else "")
                + f"; ||Q - T R|| = {r['criterion_nominal']:.3f} at {r['criterion_nominal_f_hz']:.0f} Hz"
                + (" < 1" if r["criterion_nominal"] < 1 else " >= 1 (criterion (10) fails)"))
        if "criterion_robust" in r:
            line += f"; robust (15) {r['criterion_robust']:.3f}" + (" < 1" if r["criterion_robust"] < 1 else " >= 1")
        roots = r["unstable_roots"]
        line += "; stable" if r["stable"] else f"; UNSTABLE ({roots} roots outside)"
        out.append(("note: " if r["stable"] else "warning: ") + line + f" ({r['stability_method']})")
    return out


#: an rms error above this (m) is no nanopositioning result: the noise amplitudes or their units are off
IMPLAUSIBLE_RMS_M = 1e-3
#: one source above this many times the others together (root sum square) looks like a unit slip (an rms
#: typed where a PSD belongs, or a PSD in nm^2/Hz where m^2/Hz is read)
DOMINANT_FACTOR = 1000.0


def noise_warnings(analyses, units: Units | None = None) -> list[str]:
    """A line per controller without an rms, per implausibly large rms, and per source that looks like a unit slip.

    Parameters
    ----------
    analyses : list of Analysis
        The controllers.
    units : Units, optional
        The config's units (the stage's range, and the unit the PSDs are read in).

    Returns
    -------
    list of str
        The lines.
    """
    units = units or Units()
    out = []
    for a in analyses:
        if not a.results_valid:
            continue
        if "rms_m" in a.notes:
            out.append(f"note: {a.name}: no rms: {a.notes['rms_m']}")
            continue
        rms = {k: v for k, v in a.budget.rms_m.items() if k not in ("total", MOVE_SOURCE)}  # the move is no PSD
        total = a.budget.rms_m["total"]
        big = max(rms, key=rms.get) if rms else None
        si = total * POSITION_UNITS[units.position][1]
        if units.quantity == "length" and si > IMPLAUSIBLE_RMS_M:
            out.append(f"warning: {a.name}: an rms error of {si:.3g} m is implausible for a nanopositioning stage "
                       f"(most from {big!r}): check the noise amplitudes and their units (PSDs in {units.psd})")
        if units.range is not None and big is not None and rms[big] > units.range:
            out.append(f"warning: {a.name}: {big!r} alone gives {rms[big]:.3g} {units.symbol} rms, more than the "
                       f"stage's range of {units.range:g} {units.symbol}: its PSD is read in {units.psd} (an rms "
                       "typed for a PSD?)")
        others = float(np.sqrt(sum(v**2 for k, v in rms.items() if k != big))) if big is not None else 0.0
        if big is not None and len(rms) > 1 and others > 0 and rms[big] > DOMINANT_FACTOR * others:
            out.append(f"warning: {a.name}: {big!r} gives {rms[big] / others:.3g}x the error of all other sources "
                       f"together ({rms[big] * units.small_scale:.4g} {units.small} rms): check that its PSD is in "
                       f"{units.psd}, not an rms or another unit")
    return out


def measured_notes(analyses) -> list[str]:
    """A line per controller on a measured plant: how stability was decided, and what the band could not show."""
    out = []
    for a in analyses:
        if a.stability is None or not a.results_valid:
            continue
        st = a.stability
        if a.stable:
            near = st.get("controller_near_integrators") or []
            out.append(f"note: {a.name}: stable by the Nyquist criterion on the measured FRF over "
                       f"[{st['band_hz'][0]:.4g}, {st['band_hz'][1]:.4g}] Hz ({st['open_loop_unstable']} open-loop "
                       f"unstable pole(s), {st['integrators']} integrator(s)"
                       + (f", {len(near)} of them controller poles just off z = 1" if near else "") + ")")
        out += [f"note: {a.name}: {k}: {a.notes[k]}" for k in ("phase_margin_deg", "rms_band_hz") if k in a.notes
                and ("unknown" in a.notes[k] or k == "rms_band_hz")]
        if "controller_resolution" in a.notes:
            out.append(f"warning: {a.name}: {a.notes['controller_resolution']}")
    # the measurement's own notes (one per file, shared by its controllers): each once
    each = [m for a in analyses for m in ((a.measurements or {}).values() or [a])]
    for key, kind in (("band", "note"), ("sign", "warning"), ("resolution", "warning")):
        for text in sorted({m.notes[key] for m in each if key in m.notes}):
            out.append(f"{kind}: {text}")
    return out


def budget_warnings(analyses, units: Units | None = None) -> list[str]:
    """Lines for unstable controllers (their figures are not results), small margins and content above Nyquist."""
    return ([f"{a.name}: {unstable_reason(a, loud=True)}: "
             + ("its figures are those of the measured band" if a.results_valid else "its figures are null")
             for a in analyses if not a.stable]
            + measured_notes(analyses) + margin_warnings(analyses) + above_nyquist_warnings(analyses)
            + repetitive_notes(analyses) + noise_warnings(analyses, units))
