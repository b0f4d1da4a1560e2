"""``nanotune excite`` and ``nanotune frf``: an excitation signal for the target, and FRFs from its recording.

``excite`` writes ``time_s,u`` and ``excite.json`` (lines, amplitudes, phases, crest factor, rms,
seed); ``frf`` writes per output ``frf_<output>.csv`` (``frequency_hz, real, imag, coherence`` and,
periodic, ``std``: the format ``fit`` and ``plant: {kind: frd}`` read), ``frf.json`` and ``frf.png``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from nanotune.errors import ConfigError
from nanotune.frd import trusted_band, trusted_lines
from nanotune.io.csv_tables import read_columns
from nanotune.io.frf import write_frf
from nanotune.io.results import FILES_MARKER, write_numbers_csv
from nanotune.io.signals import read_signals
from nanotune.measure.estimate import periodic_frf, welch_frf, welch_settings
from nanotune.measure.excitation import band_noise, chirp, multisine, period_samples
from nanotune.report.terminal import frf_table
from nanotune.runs.common import check_csv_out
from nanotune.runs.options import ExciteOptions, FrfOptions
from nanotune.runs.result import Artifact, CommandResult, FigureSpec, make_result, write_result


def _shape(path: str | None) -> np.ndarray | None:
    if path is None:
        return None
    names, cols, lines = read_columns(Path(path), min_rows=2, what="an amplitude shape")
    if len(cols) != 2:
        raise ConfigError(f"expected 2 columns (frequency_hz, gain), got {len(cols)}", path)
    f, g = np.asarray(cols[0]), np.asarray(cols[1])
    if np.any(f <= 0) or np.any(np.diff(f) <= 0) or np.any(g <= 0):
        raise ConfigError("expected positive, strictly increasing frequencies and positive gains", path)
    span_db = 20 * (np.log10(g.max()) - np.log10(g.min()))
    if span_db > 20 * np.log10(MAX_SHAPE_RANGE):
        raise ConfigError(f"the gains span {span_db:.0f} dB: at most {20 * np.log10(MAX_SHAPE_RANGE):.0f} dB (no "
                          "excitation spans more)", path)
    return np.column_stack([f, g])


#: the largest ratio of an amplitude shape's gains (120 dB)
MAX_SHAPE_RANGE = 1e6


def excite_into(options: ExciteOptions, folder: Path, name: str = "excite.csv", doc_name: str = "excite.json"
                ) -> CommandResult:
    """:func:`excite`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(excite(options, name, doc_name), folder)


def excite(options: ExciteOptions, name: str = "excite.csv", doc_name: str = "excite.json") -> CommandResult:
    """``excite`` (computes): ``NAME`` (``time_s,u``) and its description ``DOC_NAME``.

    Parameters
    ----------
    options : ExciteOptions
        The signal.
    name : str
        The CSV's file name.
    doc_name : str
        The description's file name (:func:`excite_json_name`).

    Returns
    -------
    CommandResult
        ``excite.json``; ``data`` the :class:`~nanotune.measure.excitation.Excitation`.
    """
    o = options
    if not o.f_min_hz < o.f_max_hz:
        raise ConfigError(f"expected f_min_hz < f_max_hz (got {o.f_min_hz:g}, {o.f_max_hz:g})", "--f-min-hz")
    if o.f_max_hz > 0.5 * o.fs_hz:
        raise ConfigError(f"f_max_hz {o.f_max_hz:g} is above the Nyquist frequency {0.5 * o.fs_hz:g} Hz", "--f-max-hz")
    shape = _shape(o.shape)
    if o.kind == "multisine":
        ex = multisine(o.f_min_hz, o.f_max_hz, o.fs_hz, o.period_s, o.periods, o.amplitude, o.phases, o.spacing,
                       o.lines_per_decade, o.seed, shape)
    elif o.kind == "chirp":
        ex = chirp(o.f_min_hz, o.f_max_hz, o.fs_hz, o.period_s, o.periods, o.amplitude)
    else:
        ex = band_noise(o.f_min_hz, o.f_max_hz, o.fs_hz, o.period_s * o.periods, o.amplitude, o.seed, shape)
    if not np.all(np.isfinite(ex.u)) or not ex.peak > 0:
        raise ConfigError("the excitation came out as NaN, infinite or zero (check --amplitude and --shape)",
                          "--amplitude")
    doc = {"kind": ex.kind, "file": name, "fs_hz": ex.fs_hz, "period_s": ex.period_s, "periods": ex.periods,
           "samples": int(ex.u.size), "samples_per_period": int(round(ex.period_s * ex.fs_hz)),
           "band_hz": [o.f_min_hz, o.f_max_hz], "lines": int(ex.lines_hz.size), "lines_hz": ex.lines_hz,
           "amplitudes": ex.amplitudes, "phases_rad": ex.phases_rad, "phase_rule": ex.phase_rule,
           "spacing": o.spacing if ex.kind == "multisine" else "linear", "shape": o.shape, "seed": ex.seed,
           "peak": ex.peak, "rms": ex.rms, "crest_factor": ex.crest_factor, "nanotune": "excite"}
    # many lines: on one line, through the C encoder (an indented million-line document takes seconds)
    return make_result("excite", doc, doc_name, data=ex, indent=2 if ex.lines_hz.size <= 10_000 else None,
                       artifacts=(Artifact(name, lambda path: write_numbers_csv(path, ["time_s", "u"],
                                                                                [ex.t_s, ex.u])),))


def _file_name(signal: str, taken: set) -> str:
    """``frf_<signal>.csv``, unique among ``taken`` (compared without case, as on macOS and Windows); added to it."""
    stem = "frf_" + (re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9._-]", "_", signal)).strip("._")[:100] or "output")
    name, k = f"{stem}.csv", 1
    while name.lower() in taken:
        k += 1
        name = f"{stem}_{k}.csv"
    taken.add(name.lower())
    return name


def frf_into(signals: Path, options: FrfOptions, folder: Path) -> CommandResult:
    """:func:`frf`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(frf(signals, options), folder)


def frf(signals: Path, options: FrfOptions) -> CommandResult:
    """``frf`` (computes): per output ``frf_<output>.csv``, and ``frf.json``, ``frf.png``.

    Parameters
    ----------
    signals : pathlib.Path
        The recorded signals (CSV or ``.mat``).
    options : FrfOptions
        Signal names and the estimator.

    Returns
    -------
    CommandResult
        ``frf.json``; ``data`` the estimates by output.
    """
    o = options
    if not o.output:
        raise ConfigError("give at least one --output", "--output")
    sig, fs = read_signals(Path(signals), [o.input, *o.output], o.fs_hz, o.time)
    u = sig[o.input]
    ws = None if o.period_s is not None else welch_settings(u.size, o.nperseg, o.window, o.noverlap, o.detrend,
                                                           o.nfft, o.like)
    est, outputs, msgs, taken, files = {}, {}, [], {"frf.json", "frf.png"}, []
    for name in dict.fromkeys(o.output):  # each output once
        y = sig[name]
        if o.period_s is not None:
            e = periodic_frf(u, y, fs, period_samples(o.period_s, fs), o.skip_periods)
        else:
            e = welch_frf(u, y, fs, estimator=o.estimator, settings=ws)
        if e.f_hz.size < 10:
            raise ConfigError(f"only {e.f_hz.size} excited frequencies: an FRF needs at least 10 (a longer period, "
                              "more lines, or a longer record)", str(signals))
        fname = _file_name(name, taken)
        # the comment names no signal nor file (they are data: frf.json holds them, as JSON strings)
        comment = f"nanotune frf ({e.method}) of {e.averages} averages sampled at {fs:.12g} Hz: see frf.json"
        files.append(Artifact(fname, lambda path, e=e, c=comment: write_frf(path, e.f_hz, e.H, c, e.coherence, e.std,
                                                                            polar=False)))
        est[name] = e
        low = float(np.mean(e.coherence < 0.8))
        if low > 0.1:
            msgs.append(f"warning: {name}: coherence below 0.8 at {low * 100:.0f} % of the frequencies: noise or a "
                        "nonlinearity there (raise the excitation where the plant is small, or average more)")
        band = trusted_band(e.f_hz, trusted_lines(e.H, e.coherence, e.std))
        outputs[name] = {"file": fname, "method": e.method, "averages": e.averages, "points": int(e.f_hz.size),
                         "band_hz": [float(e.f_hz[0]), float(e.f_hz[-1])],
                         "trusted_band_hz": None if band is None else [float(e.f_hz[band[0]]), float(e.f_hz[band[1]])],
                         "coherence_median": float(np.median(e.coherence)),
                         "coherence_min": float(np.min(e.coherence)),
                         "std_rel_median": float(np.median(e.std / np.abs(e.H))) if e.std is not None else None}
    doc = {"signals": str(signals), "input": o.input, "fs_hz": fs,
           "samples": int(u.size), "period_s": o.period_s, "skip_periods": o.skip_periods if o.period_s else None,
           "estimator": "periodic" if o.period_s else o.estimator, "nperseg": ws.nperseg if ws else None,
           "window": ws.window_name if ws else None, "noverlap": ws.noverlap if ws else None,
           "detrend": ws.detrend if ws else None, "nfft": ws.nfft if ws else None, "like": o.like,
           "outputs": outputs}
    return make_result("frf", doc, "frf.json", messages=tuple(msgs), data=est, artifacts=tuple(files),
                       tables=lambda r: [frf_table(r.document)],
                       figures=(FigureSpec("frf.png", "nanotune.report.measureplots:plot_frf", (est, o.input)),))


def _excite_doc(path: Path) -> dict | None:
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("nanotune") == "excite" else None


def excite_json_name(csv: Path) -> str:
    """The name of the description of an excitation CSV.

    ``excite.json`` beside it, unless that file describes another CSV of the folder: then
    ``<stem>.excite.json``, so that a second excitation in one folder never replaces the first's.
    """
    csv = Path(csv)
    own = csv.parent / f"{csv.stem}.excite.json"
    if own.exists():
        return own.name
    doc = _excite_doc(csv.parent / "excite.json")
    taken = (csv.parent / "excite.json").exists() and (doc is None or doc.get("file") != csv.name)
    return own.name if taken else "excite.json"


def read_excite(path: Path) -> dict | None:
    """The description (``excite.json``) of an excitation CSV, if nanotune wrote it for that CSV (``None`` otherwise)."""
    doc = _excite_doc(Path(path).parent / excite_json_name(path))
    return doc if doc is not None and doc.get("file", Path(path).name) == Path(path).name else None


def check_excite_out(dest: Path) -> str:
    """Refuse an ``excite --out`` that would replace a file nanotune did not write; the description's name.

    The CSV and its description may be replaced only when nanotune wrote them: listed in the folder's
    :data:`~nanotune.io.results.FILES_MARKER` with the content they had then (or, written by an earlier
    nanotune, described by an ``excite.json`` that names the CSV).

    Parameters
    ----------
    dest : pathlib.Path
        The CSV to write.

    Returns
    -------
    str
        The file name of its description.

    Raises
    ------
    ConfigError
        A ``--out`` that is not a ``.csv``, is a folder, or would replace a user's file.
    """
    name = excite_json_name(dest)
    # an excitation written before the marker existed: its excite.json names the CSV
    legacy = not (dest.parent / FILES_MARKER).exists() and read_excite(dest) is not None
    check_csv_out(dest, "excite", (dest.parent / name,), legacy)
    return name


__all__ = ["check_excite_out", "excite_into", "excite_json_name", "frf_into", "read_excite"]
