"""A measured plant (``plant.kind: frd``) through the pipeline: its files as the loop sees them, the loop on them.

Each file is cut to the analysis grid's limits and its trusted band, its integrators read where the
config says ``auto`` (:func:`measured_plants`); a system per file (:func:`measured_system`); a
controller on it, stable by the completed Nyquist criterion (:func:`measured_loop`,
:func:`analyse_measured`); the worst case over the files (:func:`worst_case`); and the checks of a
measurement against a model (:func:`measurement_contradictions`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from nanotune.analysis import crossings, metrics
from nanotune.analysis.loop import (
    close_loop,
)
from nanotune.analysis.measured import (
    MeasuredPlant,
    beyond_band_notes,
    coarse_peaks,
    estimated_integrators,
    sign_warning,
)
from nanotune.analysis.nyquist import band_grid, controller_poles, low_completion, nyquist_stability
from nanotune.config.schema import Config
from nanotune.config.units import units_of
from nanotune.design.controller import DiscreteController
from nanotune.errors import ConfigError, ModelError
from nanotune.frd import trusted_band, trusted_lines
from nanotune.kinds import noise_sources, plant_kind
from nanotune.noise.psd import band_mask
from nanotune.noise.sources import source_psd
from nanotune.pipeline.base import S_FREQ_HZ, Analysis, System, budgets
from nanotune.plant.statespace import StateSpace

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


def analyse_measured(system: System, ctrl: DiscreteController, name: str) -> Analysis:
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
    bud, bud_c = budgets(system, cl, notes, psd)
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

    fc_hz = crossings.first_crossing(fx, crossings.db(Lx), 0.0, True, lambda x: float(crossings.db(loop_any(x))[0]))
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



__all__ = ["MIN_BAND_POINTS", "analyse_measured", "contradiction", "measured_loop", "measured_plants", "measured_system",
           "measurement_contradictions", "resolution_note", "worst_case"]
