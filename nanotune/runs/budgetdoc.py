"""The budget's machine-readable documents: ``budget.json`` and ``budget.csv`` (their keys and columns are an interface)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from nanotune.config.units import units_of
from nanotune.io.results import write_numbers_csv
from nanotune.pipeline.motion import tracking_document

#: the keys of a controller's entry in ``budget.json`` (``repetitive`` and ``reason`` where they apply)
CONTROLLER_KEYS = ("kind", "stable", "spectral_radius", "f3db_hz", "bandwidth_t_hz", "bandwidth_s_hz", "t_peak_db",
                   "s_peak_db", "s_1hz", "rms_m", "rms_control_error_m", "margins", "disk_margin", "modulus_margin",
                   "phase_margin_deg", "gain_margin_db", "s_input_peak_db", "bandwidth_hz", "bandwidth_definition",
                   "error_kind", "rms_above_nyquist_m", "rms_above_nyquist_tail_m", "above_nyquist_band_hz", "notes",
                   "repetitive", "reason", "stability", "measurements", "crossover_hz", "tracking")

#: the figures of each measurement in a controller's ``measurements`` (a measured plant of several files)
MEASUREMENT_KEYS = ("stable", "f3db_hz", "bandwidth_s_hz", "t_peak_db", "s_peak_db", "s_1hz", "rms_m", "margins",
                    "disk_margin", "modulus_margin", "phase_margin_deg", "gain_margin_db", "crossover_hz", "stability",
                    "notes")


def analysis_json(a) -> dict:
    """The ``budget.json`` entry of one controller.

    Parameters
    ----------
    a : Analysis
        Result of one controller.

    Returns
    -------
    dict
        ``stable``, ``f3db_hz``, ``bandwidth_t_hz``, ``bandwidth_s_hz``,
        ``t_peak_db``, ``s_peak_db``, ``s_1hz``, ``rms_m`` (actual error, per
        source and ``total``, m), ``rms_control_error_m`` (control error),
        ``margins``, ``disk_margin``, ``modulus_margin``, ``phase_margin_deg`` and
        ``gain_margin_db`` (smallest over the crossings), ``crossover_hz`` (the first fall of ``|L|`` through
        0 dB), ``s_input_peak_db``
        (``||1/(1 + L)||_inf`` at the plant input), ``spectral_radius``, ``kind``; ``notes``: why a
        figure that is ``null`` does not exist (figure name -> reason).
    """
    doc = {
        "kind": a.controller.kind,
        "stable": a.stable,
        "spectral_radius": a.spectral_radius,
        "f3db_hz": a.f3db_hz,
        "bandwidth_t_hz": a.f3db_hz,
        "bandwidth_s_hz": a.bandwidth_s_hz,
        "t_peak_db": a.t_peak_db,
        "s_peak_db": a.s_peak_db,
        "s_1hz": a.s_1hz,
        "rms_m": dict(a.budget.rms_m),
        "rms_control_error_m": dict(a.budget_control.rms_m) if a.budget_control is not None else None,
        "margins": a.margins,
        "disk_margin": a.disk_margin,
        "modulus_margin": a.modulus_margin,
        # the smallest |PM| and |GM| over every crossing, and ||1/(1 + L)||_inf at the plant input
        "phase_margin_deg": a.margin_figures["phase_margin_deg"],
        "gain_margin_db": a.margin_figures["gain_margin_db"],
        "s_input_peak_db": (-20.0 * math.log10(a.modulus_margin)
                            if a.modulus_margin > 0 and math.isfinite(a.modulus_margin) else None),
        "bandwidth_hz": a.bandwidth_hz,
        "bandwidth_definition": a.bandwidth_definition,
        "crossover_hz": a.crossover_hz if math.isfinite(a.crossover_hz) else None,
        "error_kind": a.error_kind,
        "rms_above_nyquist_m": dict(a.above_nyquist.rms_m) if a.above_nyquist is not None else None,
        "rms_above_nyquist_tail_m": a.above_nyquist_tail_m,
        "above_nyquist_band_hz": ([float(a.above_nyquist.f_hz[0]), float(a.above_nyquist.f_hz[-1])]
                                  if a.above_nyquist is not None else None),
    }
    doc["notes"] = dict(a.notes)
    if "rms_m" in a.notes:  # no source, or none that reaches the error: no rms, not 0 nm
        doc["rms_m"] = {k: None for k in doc["rms_m"]} | {"total": None}
        doc["rms_control_error_m"] = {k: None for k in (doc["rms_control_error_m"] or {})} | {"total": None}
    if a.tracking is not None:  # the config's move: its tracking error over the move and its constant velocity
        doc["tracking"] = tracking_document(a.tracking) if a.results_valid else None
    if a.repetitive is not None:  # the plug-in's criteria (10)/(15), stability with the delay, design values
        doc["repetitive"] = {k: v for k, v in a.repetitive.items() if k != "curves"}
    if a.stability is not None:  # a measured plant: the Nyquist criterion's verdict, what it assumed
        doc["stability"] = dict(a.stability)
    if a.measurements is not None:  # several measurements: each one's figures (the above are the worst)
        doc["measurements"] = {f: {k: v for k, v in analysis_json(m).items() if k in MEASUREMENT_KEYS}
                               for f, m in a.measurements.items()}
    if not a.stable:
        doc["reason"] = unstable_reason(a)
    if not a.results_valid:
        # an unstable loop has no bandwidth, peaks, margins or rms: null, with the reason (an unknown verdict keeps
        # the figures of the measured band)
        for k in ("f3db_hz", "bandwidth_t_hz", "bandwidth_s_hz", "t_peak_db", "s_peak_db", "s_1hz", "disk_margin",
                  "modulus_margin", "bandwidth_hz", "phase_margin_deg", "gain_margin_db", "s_input_peak_db",
                  "crossover_hz"):
            doc[k] = None
        doc["rms_m"] = {k: None for k in doc["rms_m"]}
        doc["rms_control_error_m"] = {k: None for k in (doc["rms_control_error_m"] or {})}
        doc["rms_above_nyquist_m"] = None
        doc["rms_above_nyquist_tail_m"] = None
        doc["margins"] = []
    return doc


def unstable_reason(a, loud: bool = False) -> str:
    """Why an analysis is not stable, in one line (its spectral radius, or the Nyquist verdict on a measurement).

    ``loud`` writes the verdict in capitals, as the terminal's warnings do (``budget.json`` keeps it lower case).
    """
    unstable = "UNSTABLE" if loud else "unstable"
    if a.stability is not None:
        v = a.stability["verdict"]
        return (f"closed loop {'stability UNKNOWN' if v == 'unknown' else unstable} (Nyquist): "
                f"{a.stability['reason']}")
    return f"closed loop {unstable} (spectral radius {a.spectral_radius:.6f})"


def budget_json(analyses, system) -> dict:
    """The whole ``budget.json`` document.

    Parameters
    ----------
    analyses : list of Analysis
        Results per controller.
    system : System
        The analysed system.

    Returns
    -------
    dict
        ``{"controllers": {NAME: ...}, "band_hz": [f1, f2], "sources": {...}, "domain": ...}``.
    """
    u = units_of(system.config)
    return {
        "controllers": {a.name: analysis_json(a) for a in analyses},
        "band_hz": [system.f1_hz, system.f2_hz],
        "domain": system.sampled.domain,
        "bandwidth_definition": system.config.analysis.bandwidth,
        "sources": {s.name: {"location": s.location} for s in system.sources},
        # the keys keep their SI suffix; a plant written in another unit (rad, um) has its figures in that unit
        "units": {"rms_m": u.position, "f3db_hz": "Hz", "t_peak_db": "dB", "s_peak_db": "dB", "s_1hz": "1",
                  "position": u.position, "input": u.input},
    }


def write_budget_csv(path: Path, analyses) -> None:
    """Cumulative position-error PSD (m^2) per controller and source against frequency (Hz).

    Parameters
    ----------
    path : pathlib.Path
        CSV file; columns ``frequency_hz`` and ``CONTROLLER.SOURCE`` (m^2).
    analyses : list of Analysis
        Results per controller (sharing one grid).
    """
    cols = ["frequency_hz"]
    f = analyses[0].budget.f_hz
    data = [f]
    for a in analyses:
        fa = a.budget.f_hz
        same = fa.shape == f.shape and np.allclose(fa, f, rtol=1e-12)
        for name, c in a.budget.cumulative.items():
            cols.append(f"{a.name}.{name}")
            # measured plants of several files: a controller's worst file may have other frequencies
            data.append(c if same else np.interp(f, fa, c))
    write_numbers_csv(path, cols, data, ".8e")
