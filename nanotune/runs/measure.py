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
from nanotune.io.csv_tables import read_columns
from nanotune.io.frf import write_frf
from nanotune.io.results import write_csv
from nanotune.io.signals import read_signals
from nanotune.measure.estimate import periodic_frf, welch_frf
from nanotune.measure.excitation import band_noise, chirp, multisine, period_samples
from nanotune.report.drawing import Figures
from nanotune.runs.common import Outcome, write_document
from nanotune.runs.options import ExciteOptions, FrfOptions


def _shape(path: str | None) -> np.ndarray | None:
    if path is None:
        return None
    names, cols, lines = read_columns(Path(path), min_rows=2, what="an amplitude shape")
    if len(cols) != 2:
        raise ConfigError(f"expected 2 columns (frequency_hz, gain), got {len(cols)}", path)
    f, g = np.asarray(cols[0]), np.asarray(cols[1])
    if np.any(f <= 0) or np.any(np.diff(f) <= 0) or np.any(g <= 0):
        raise ConfigError("expected positive, strictly increasing frequencies and positive gains", path)
    return np.column_stack([f, g])


def excite_into(options: ExciteOptions, folder: Path, name: str = "excite.csv") -> Outcome:
    """Run ``excite`` into a folder: ``NAME`` (``time_s,u``) and ``excite.json``.

    Parameters
    ----------
    options : ExciteOptions
        The signal.
    folder : pathlib.Path
        Destination (the caller makes it atomic).
    name : str
        The CSV's file name.

    Returns
    -------
    Outcome
        ``doc`` is ``excite.json``; ``result`` the :class:`~nanotune.measure.excitation.Excitation`.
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
    write_csv(folder / name, ["time_s", "u"], ([f"{t:.12g}", f"{u:.12g}"] for t, u in zip(ex.t_s, ex.u, strict=True)))
    doc = {"kind": ex.kind, "file": name, "fs_hz": ex.fs_hz, "period_s": ex.period_s, "periods": ex.periods,
           "samples": int(ex.u.size), "samples_per_period": int(round(ex.period_s * ex.fs_hz)),
           "band_hz": [o.f_min_hz, o.f_max_hz], "lines": int(ex.lines_hz.size), "lines_hz": ex.lines_hz.tolist(),
           "amplitudes": ex.amplitudes.tolist(), "phases_rad": ex.phases_rad.tolist(), "phase_rule": ex.phase_rule,
           "spacing": o.spacing if ex.kind == "multisine" else "linear", "shape": o.shape, "seed": ex.seed,
           "peak": ex.peak, "rms": ex.rms, "crest_factor": ex.crest_factor, "nanotune": "excite"}
    doc = write_document(folder, "excite.json", doc)
    return Outcome("excite", doc, "ok", (), ex)


def _file_name(signal: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", signal).lstrip(".") or "output"


def frf_into(signals: Path, options: FrfOptions, folder: Path) -> Outcome:
    """Run ``frf`` into a folder: per output ``frf_<output>.csv``, and ``frf.json``, ``frf.png``.

    Parameters
    ----------
    signals : pathlib.Path
        The recorded signals (CSV or ``.mat``).
    options : FrfOptions
        Signal names and the estimator.
    folder : pathlib.Path
        Destination (the caller makes it atomic).

    Returns
    -------
    Outcome
        ``doc`` is ``frf.json``; ``result`` the estimates by output.
    """
    o = options
    if not o.output:
        raise ConfigError("give at least one --output", "--output")
    sig, fs = read_signals(Path(signals), [o.input, *o.output], o.fs_hz, o.time)
    u = sig[o.input]
    est, outputs, msgs = {}, {}, []
    for name in o.output:
        y = sig[name]
        if o.period_s is not None:
            e = periodic_frf(u, y, fs, period_samples(o.period_s, fs), o.skip_periods)
        else:
            e = welch_frf(u, y, fs, o.nperseg, o.window, o.estimator)
        if e.f_hz.size < 10:
            raise ConfigError(f"only {e.f_hz.size} excited frequencies: an FRF needs at least 10 (a longer period, "
                              "more lines, or a longer record)", str(signals))
        fname = f"frf_{_file_name(name)}.csv"
        write_frf(folder / fname, e.f_hz, e.H, f"nanotune frf: {name} per {o.input} ({e.method}, {e.averages} "
                                               f"averages) from {Path(signals).name}", e.coherence, e.std, polar=False)
        est[name] = e
        low = float(np.mean(e.coherence < 0.8))
        if low > 0.1:
            msgs.append(f"warning: {name}: coherence below 0.8 at {low * 100:.0f} % of the frequencies: noise or a "
                        "nonlinearity there (raise the excitation where the plant is small, or average more)")
        outputs[name] = {"file": fname, "method": e.method, "averages": e.averages, "points": int(e.f_hz.size),
                         "band_hz": [float(e.f_hz[0]), float(e.f_hz[-1])],
                         "coherence_median": float(np.median(e.coherence)),
                         "coherence_min": float(np.min(e.coherence)),
                         "std_rel_median": float(np.median(e.std / np.abs(e.H))) if e.std is not None else None}
    doc = write_document(folder, "frf.json", {"signals": str(signals), "input": o.input, "fs_hz": fs,
                                              "samples": int(u.size), "period_s": o.period_s,
                                              "skip_periods": o.skip_periods if o.period_s else None,
                                              "estimator": "periodic" if o.period_s else o.estimator,
                                              "nperseg": o.nperseg, "window": o.window, "outputs": outputs})
    figs = Figures()
    figs.add("nanotune.report.measureplots:plot_frf", folder / "frf.png", est, o.input)
    figs.draw()
    return Outcome("frf", doc, "ok", tuple(msgs), est)


def read_excite(path: Path) -> dict | None:
    """The ``excite.json`` beside an excitation CSV, if nanotune wrote it (``None`` otherwise)."""
    try:
        doc = json.loads((Path(path).parent / "excite.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("nanotune") == "excite" else None


__all__ = ["excite_into", "frf_into", "read_excite"]
