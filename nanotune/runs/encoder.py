"""``nanotune encoder fit``: Heydemann fit of A/B samples, corrected phase, periodic error, figures.

Input: a CSV (the table reader's conventions) with columns ``a`` and ``b`` and optionally
``position_m`` (the true position, e.g. from a reference interferometer) or ``time_s``. With
``position_m`` the periodic error before and after correction is measured against it; without,
the error before correction is measured against the corrected phase (and after correction it is
unknown: ``null``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nanotune.encoder.heydemann import HARMONICS, MIN_SAMPLES, fit, harmonics, naive_phase
from nanotune.errors import ConfigError
from nanotune.io.csv_tables import read_columns
from nanotune.report.terminal import encoder_tables
from nanotune.runs.result import Artifact, CommandResult, FigureSpec, make_result, write_result

MODEL = "A' = a cos(phi) + offset_a, B' = b sin(phi + phase_rad) + offset_b, phi = 2 pi x / period_m"


def read_signals(path: Path) -> dict:
    """The columns ``a``, ``b`` (and ``position_m`` or ``time_s``) of a signals CSV as arrays."""
    names, cols, _ = read_columns(path, min_rows=MIN_SAMPLES, what="a quadrature record")
    low = [n.lower() for n in names]
    out = {}
    for key in ("a", "b", "position_m", "time_s"):
        if key in low:
            out[key] = np.asarray(cols[low.index(key)], dtype=float)
    if "a" not in out or "b" not in out:
        raise ConfigError(f"expected columns a and b (the header has {len(names)} columns, not those two)", str(path))
    return out


def encoder_into(signals: Path, period_m: float, folder: Path) -> CommandResult:
    """:func:`encoder`, written into ``folder`` (:func:`~nanotune.runs.result.write_result`)."""
    return write_result(encoder(signals, period_m), folder)


def encoder(signals: Path, period_m: float) -> CommandResult:
    """``encoder fit`` (computes): ``encoder.json``, ``corrected.csv``, ``lissajous.png``, ``periodic_error.png``.

    Parameters
    ----------
    signals : pathlib.Path
        The CSV of A/B samples.
    period_m : float
        Signal period of the scale in m (4 µm in Okyay et al.).

    Returns
    -------
    CommandResult
        ``encoder.json``; ``data`` the fit.
    """
    if not (np.isfinite(period_m) and period_m > 0):
        raise ConfigError(f"expected a positive signal period in m (got {period_m})", "--period-m")
    s = read_signals(Path(signals))
    A, B = s["a"], s["b"]
    f = fit(A, B, str(signals))
    phi = f.phase(A, B)
    x_corr = phi / (2 * np.pi) * period_m
    x_raw = naive_phase(A, B) / (2 * np.pi) * period_m
    truth = s.get("position_m")
    ref = truth if truth is not None else x_corr
    before = x_raw - ref
    after = x_corr - truth if truth is not None else None
    ph_ref = 2 * np.pi * ref / period_m
    span = float(np.ptp(phi))
    whole = span >= 2 * np.pi * (1 - 1e-9)
    msgs = []
    if whole:
        hb = harmonics(ph_ref, before - before.mean()).tolist()
        ha = harmonics(ph_ref, after - after.mean()).tolist() if after is not None else None
    else:  # harmonics of the signal period need at least one period of it
        hb = ha = None
        msgs.append(f"warning: the record covers {np.degrees(span):.0f} deg of the signal period, less than one "
                    "period: the ellipse is fitted, the periodic error has no harmonics (null)")
    doc = {"model": MODEL, "period_m": period_m, "samples": f.samples,
           **{k: {"value": f.values[k], "stderr": f.stderr[k]} for k in f.values},
           "residual_rms": f.residual_rms, "reference": "position_m" if truth is not None else "corrected phase",
           "phase_span_deg": float(np.degrees(span)), "covers_period": whole,
           "harmonics": list(range(1, HARMONICS + 1)), "harmonics_before_m": hb, "harmonics_after_m": ha}
    rows = "\n".join(f"{p:.12e},{x:.12e}" for p, x in zip(phi, x_corr, strict=True))
    E = "nanotune.report.encoderplots:"
    return make_result("encoder", doc, "encoder.json", messages=tuple(msgs), data=f,
                       tables=lambda r: encoder_tables(r.document, str(signals)),
                       artifacts=(Artifact("corrected.csv", lambda path: path.write_text(
                           "phase_rad,position_m\n" + rows + "\n", encoding="utf-8")),),
                       figures=(FigureSpec("lissajous.png", E + "plot_lissajous", (A, B, f)),
                                FigureSpec("periodic_error.png", E + "plot_periodic_error",
                                           (ref - ref[0], before, after))))
