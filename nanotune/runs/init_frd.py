"""``nanotune init frd``: a config of a measured plant with a loop-shaping controller to start tuning from.

From the FRFs and a crossover ``F``: an integrator at ``F/5``, a low-pass at ten times ``F`` (below
the Nyquist frequency), a lead centred at ``F`` with the phase the phase-margin target needs on top of
what the plant and the other blocks take there, a notch at each resonance above ``F`` whose peak
would break the gain margin, the modulus margin or the notch-depth target (frequency and width from
the peaks of every file: one notch covers the spread between files), and the gain for ``|L(F)| = 1``
on the files' median. Each choice is explained in a comment of the written config; every parameter
is ``{value, vary: true, min, max}``, so that ``nanotune optimize`` on it is the model-free tuning.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nanotune.analysis.measured import resonance_peaks
from nanotune.config.loader import load_data
from nanotune.config.yamlio import parse_yaml
from nanotune.design.loopshape import BlockDef, LoopShape
from nanotune.errors import ConfigError
from nanotune.io.files import read_text
from nanotune.io.frf import read_frf
from nanotune.pipeline.system import measured_plants


@dataclass(frozen=True)
class FrdStart:
    """What ``init frd`` starts from.

    Attributes
    ----------
    crossover_hz : float
        The crossover asked for, Hz.
    phase_margin_deg, modulus_margin, gain_margin_db, notch_depth_db : float
        The targets (deg, 1, dB, dB).
    position_unit : str
        The plant's position unit (``units.position``).
    Ts : float or None
        Sample time, s (``None``: from ``frf.json`` beside the first FRF, else its comment).
    """

    crossover_hz: float
    phase_margin_deg: float = 35.0
    modulus_margin: float = 0.6
    gain_margin_db: float = 6.0
    notch_depth_db: float = -10.0
    position_unit: str = "m"
    Ts: float | None = None


def _sample_time(files: list[Path], Ts: float | None) -> tuple[float, str]:
    """The sample time and where it came from: ``--ts``, ``frf.json`` beside the first FRF, or its comment."""
    if Ts is not None:
        return float(Ts), "--ts"
    doc = files[0].parent / "frf.json"
    if doc.is_file():
        try:
            fs = json.loads(read_text(doc)).get("fs_hz")
        except (ConfigError, ValueError, AttributeError):
            fs = None
        if isinstance(fs, (int, float)) and not isinstance(fs, bool) and fs > 0:
            return 1.0 / float(fs), f"{doc.name} (fs_hz {float(fs):g})"
    fs = read_frf(files[0]).sample_rate_hz
    if fs:
        return 1.0 / fs, f"the FRF's comment (sampled at {fs:g} Hz)"
    raise ConfigError("the sample time of the measurement is not known: give --ts (s); nanotune frf writes it "
                      "in frf.json and in its CSV's comment (sampled at N Hz)", "--ts")


def _rel(path: Path, folder: Path) -> str:
    try:
        return Path(os.path.relpath(path.resolve(), folder.resolve())).as_posix()
    except ValueError:  # another drive
        return path.resolve().as_posix()


def _wrap_deg(x: float) -> float:
    return (x + 180.0) % 360.0 - 180.0


def _lead(phase_deg: float) -> float:
    """``sqrt(f_p/f_z)`` of a lead of that largest phase (its gain at the centre)."""
    s = np.sin(np.radians(phase_deg))
    return float(np.sqrt((1 + s) / (1 - s)))


def _param(value: float, lo: float, hi: float, digits: int = 4) -> str:
    v = float(np.clip(value, lo, hi))
    return f"{{value: {v:.{digits}g}, vary: true, min: {lo:.{digits}g}, max: {hi:.{digits}g}}}"


def _resonances(mps: list, above_hz: float) -> list[dict]:
    """The files' resonance peaks above ``above_hz``, those within 15 % of each other merged into one."""
    peaks = sorted((p["frequency_hz"], p, i) for i, mp in enumerate(mps)
                   for p in resonance_peaks(mp.f_hz, mp.H, mp.std) if p["frequency_hz"] > above_hz)
    groups: list[list] = []
    for f, p, i in peaks:
        if groups and f <= groups[-1][0][0] * 1.15:
            groups[-1].append((f, p, i))
        else:
            groups.append([(f, p, i)])
    out = []
    for g in groups:
        fs = [x[0] for x in g]
        half = max((x[1]["half_power_hz"][1] - x[1]["half_power_hz"][0]) / (2 * x[0]) for x in g)
        out.append({"f_hz": float(np.sqrt(min(fs) * max(fs))), "f_min": min(fs), "f_max": max(fs), "half": half,
                    "files": sorted({x[2] for x in g}), "lo": min(x[1]["f_lo"] for x in g),
                    "hi": max(x[1]["f_hi"] for x in g)})
    return out


def _loop_at(mps: list, defs: list, Ts: float, f: float) -> np.ndarray:
    """``L(f)`` on each file (those whose band holds ``f``; ``nan`` elsewhere)."""
    C = LoopShape(tuple(defs), Ts).response(np.array([f]))[0]
    out = []
    for mp in mps:
        out.append(C * mp.at(np.array([f]))[0] if mp.f_hz[0] <= f <= mp.f_hz[-1] else np.nan)
    return np.array(out, dtype=complex)


def _window_loop(mps: list, defs: list, Ts: float, lo: float, hi: float) -> np.ndarray:
    """``L`` on every file's lines in ``[lo, hi]``."""
    shape = LoopShape(tuple(defs), Ts)
    out = []
    for mp in mps:
        sel = (mp.f_hz >= lo) & (mp.f_hz <= hi)
        if np.any(sel):
            out.append(shape.response(mp.f_hz[sel]) * mp.H[sel])
    return np.concatenate(out) if out else np.zeros(0, dtype=complex)


def frd_config(files: list[Path], start: FrdStart, out: Path | None = None) -> tuple[str, list[str]]:
    """The text of a config of a measured plant with a loop-shaping controller (module docstring).

    Parameters
    ----------
    files : list of pathlib.Path
        The FRF files (CSV as ``nanotune frf`` writes them).
    start : FrdStart
        The crossover and the targets.
    out : pathlib.Path, optional
        Where the config will be written (its file names are relative to its folder).

    Returns
    -------
    text : str
        The commented YAML.
    notes : list of str
        What the terminal says about the start.

    Raises
    ------
    ConfigError
        Unreadable FRFs, or a crossover outside a file's trusted band.
    """
    folder = (out.parent if out is not None else Path.cwd())
    Ts, ts_from = _sample_time(files, start.Ts)
    names = [_rel(p, folder) for p in files]
    F = float(start.crossover_hz)
    data = {"plant": {"kind": "frd", "files": [str(p.resolve()) for p in files], "measured": "sampled",
                      "integrators": "auto"}, "sampling": {"Ts": Ts}, "units": {"position": start.position_unit},
            "controllers": {"probe": {"kind": "loop_shaping", "blocks": [{"type": "gain", "k": 1.0}]}}}
    cfg = load_data(data, "--frd").config
    fN = 0.5 / Ts
    if not F < 0.5 * fN:
        raise ConfigError(f"a crossover of {F:g} Hz is not below half the Nyquist frequency ({fN:g} Hz)",
                          "--crossover-hz")
    mps = [mp for mp, _ in measured_plants(cfg.model_copy(update={
        "analysis": cfg.analysis.model_copy(update={"grid": cfg.analysis.grid.model_copy(update={
            "f_min_hz": min(0.1, float(read_frf(files[0]).f_hz[0]))})})}))]
    for mp, name in zip(mps, names, strict=True):
        if not mp.f_hz[0] < F < mp.f_hz[-1]:
            raise ConfigError(f"the crossover {F:g} Hz lies outside the trusted band [{mp.f_hz[0]:.4g}, "
                              f"{mp.f_hz[-1]:.4g}] Hz of {Path(name).name!r}", "--crossover-hz")
    notes = [f"sampling.Ts = {Ts:.6g} s, from {ts_from}"]
    ints = {mp.integrators if mp.integrators_known else None for mp in mps}
    m = max((mp.integrators for mp in mps if mp.integrators_known), default=0)
    sign = 1.0 if np.median([mp.low_asymptote()[0].real for mp in mps]) >= 0 else -1.0  # the plant's sign at DC
    fi = F / 5.0 if m else 10.0 * F  # a PI on an integrating plant, integral action over the crossover on a stiff one
    flp = min(10.0 * F, 0.4 * fN)
    notches: list = []
    for _ in range(2):  # the lead for the phase the integrator, the low-pass and the notches leave; then the notches
        blocks, pm0, need, lead_ph = _lead_for(mps, Ts, F, fi, flp, [n for n, _ in notches], start, sign)
        notches = _notches(mps, blocks, Ts, F, start)
    blocks, pm0, need, lead_ph = _lead_for(mps, Ts, F, fi, flp, [n for n, _ in notches], start, sign)
    Pf = np.abs([mp.at(np.array([F]))[0] for mp in mps])
    lines = {
        "gain": f"gain: |L({F:g} Hz)| = 1 on the median of the {len(mps)} FRF(s) (|P| there {np.median(Pf):.3g} "
                f"{start.position_unit}/V){'; negative: the plant has the opposite sign' if sign < 0 else ''}",
        "integrator": (f"integrator at F/5 = {fi:.4g} Hz: no steady-state error, {np.degrees(np.arctan(fi / F)):.1f} "
                       "deg of phase at the crossover") if m else
                      (f"integrator with its corner at 10 x F = {fi:.4g} Hz: integral action over the crossover (the "
                       "plant has no integrator), no steady-state error"),
        "lead_lag": f"lead centred at {F:g} Hz with {lead_ph or 0:.1f} deg: the phase margin {start.phase_margin_deg:g} "
                    f"deg (+5) from the {pm0:.1f} deg the loop has there without it"
                    + (" (clipped to 10 ... 70 deg)" if lead_ph is not None and lead_ph != need else ""),
        "low_pass": f"low-pass at {flp:.4g} Hz (10 x the crossover, at most 0.4 x Nyquist): rolls |L| off beyond "
                    "the resonances and the trusted band",
    }
    if lead_ph is None:
        notes.append(f"no lead: the loop has a phase margin of {pm0:.1f} deg at {F:g} Hz without one")
    text = _text(names, blocks, notches, lines, start, Ts, ts_from, ints, mps, F)
    data, marks = parse_yaml(text, "--out")
    load_data(data, "--out", marks, base=folder)  # the written config is valid (a check, not a result)
    if notches:
        notes.append(f"{len(notches)} notch(es): " + "; ".join(w for _, w in notches))
    return text, notes


def _lead_for(mps, Ts: float, F: float, fi: float, flp: float, notches: list, start: FrdStart, sign: float) -> tuple:
    """Gain, integrator, lead, notches and low-pass: a lead for the phase-margin target, the gain for |L(F)| = 1.

    Returns ``(blocks, pm0, need, lead_deg)``: the blocks, the phase margin without a lead, the lead phase it
    needs (deg) and the one taken (clipped to 10 ... 70 deg; ``None``: no lead, the margin holds without one).
    """
    base = [BlockDef("integrator", {"f_hz": fi}), *notches, BlockDef("low_pass", {"f_hz": flp, "zeta": 0.7})]
    L0 = sign * _loop_at(mps, base, Ts, F)
    ph0 = float(np.degrees(np.angle(np.exp(1j * np.nanmedian(np.unwrap(np.angle(L0)))))))
    pm0 = _wrap_deg(180.0 + ph0)  # the phase margin without a lead
    need = start.phase_margin_deg + 5.0 - pm0
    lead_ph = float(np.clip(need, 10.0, 70.0)) if need > 5.0 else None
    blocks = base[:1] + ([BlockDef("lead_lag", {"f_hz": F, "phase_deg": lead_ph})] if lead_ph else []) + base[1:]
    k = sign / float(np.nanmedian(np.abs(_loop_at(mps, blocks, Ts, F))))
    return [BlockDef("gain", {"k": k}), *blocks], pm0, need, lead_ph


def _notches(mps, blocks, Ts, F, start: FrdStart) -> list[tuple[BlockDef, str]]:
    """A notch for each resonance above ``F`` that breaks the gain or modulus margin or the notch-depth target."""
    out = []
    blocks = [b for b in blocks if b.type != "notch"]
    for r in _resonances(mps, 1.5 * F):
        L = _window_loop(mps, blocks, Ts, r["lo"], r["hi"])
        if L.size == 0:
            continue
        peak_db = float(20 * np.log10(np.max(np.abs(L))))
        mm = float(np.min(np.abs(1 + L)))
        breaks = [w for w, bad in (("the gain margin", peak_db > -start.gain_margin_db),
                                   ("the modulus margin", mm < start.modulus_margin),
                                   (f"the notch target {start.notch_depth_db:g} dB", peak_db > start.notch_depth_db))
                  if bad]
        if not breaks:
            continue
        need = peak_db - start.notch_depth_db + 3.0  # attenuation over the whole spread, dB
        ratio = 10 ** (-need / 20)
        spread = max(r["f_max"] / r["f_hz"] - 1.0, 0.0) + r["half"]
        zp = float(np.clip(max(spread * np.sqrt(max(1 / ratio**2 - 1, 0.0)), 2 * r["half"], 0.05), 0.05, 1.0))
        depth = float(min(need + 10.0, 60.0))
        n = BlockDef("notch", {"f_hz": r["f_hz"], "depth_db": depth, "width_hz": 2 * zp * r["f_hz"]})
        files = ", ".join(f"{x:.4g}" for x in sorted({r['f_min'], r['f_hz'], r['f_max']}))
        out.append((n, f"notch at {r['f_hz']:.4g} Hz (peaks at {files} Hz): without it |L| reaches "
                       f"{peak_db:+.1f} dB there, which breaks {' and '.join(breaks)}; {depth:.0f} dB deep, "
                       f"{2 * zp * r['f_hz']:.3g} Hz wide to cover the spread"))
    return out


def _block_line(d: BlockDef, F: float, fN: float) -> str:
    v = d.values
    if d.type == "gain":
        k = v["k"]
        lo, hi = sorted((k / 4, k * 4), key=abs) if k > 0 else (k * 4, k / 4)
        return f"{{type: gain, k: {_param(k, min(lo, hi), max(lo, hi))}}}"
    if d.type == "integrator":
        fi = v["f_hz"]
        return f"{{type: integrator, f_hz: {_param(fi, fi / 4, min(2.5 * fi, 0.45 * fN))}}}"
    if d.type == "lead_lag":
        return (f"{{type: lead_lag, f_hz: {_param(v['f_hz'], F / 3, 3 * F)}, "
                f"phase_deg: {_param(v['phase_deg'], 5.0, 75.0, 3)}}}")
    if d.type == "notch":
        f, w = v["f_hz"], v["width_hz"]
        return (f"{{type: notch, f_hz: {_param(f, 0.85 * f, 1.15 * f)}, depth_db: {_param(v['depth_db'], 3.0, 80.0, 3)}, "
                f"width_hz: {_param(w, 0.25 * w, min(4 * w, 2.5 * f))}}}")
    return (f"{{type: low_pass, f_hz: {_param(v['f_hz'], 2 * F, 0.45 * fN)}, "
            f"zeta: {_param(v.get('zeta', 0.7), 0.3, 1.2, 3)}}}")


def _text(names, blocks, notches, lines, start: FrdStart, Ts, ts_from, ints, mps, F) -> str:
    fN = 0.5 / Ts
    notch_lines = {id(n): w for n, w in notches}
    files = ", ".join(json.dumps(n) for n in names)
    band = [float(min(mp.f_hz[0] for mp in mps)), float(max(mp.f_hz[-1] for mp in mps))]
    integ = ("estimated from the lowest lines: " + ", ".join(str(i) for i in sorted(ints, key=str))) \
        if None not in ints else "UNKNOWN from the lines: set plant.integrators (a free stage has 2)"
    body = []
    for d in blocks:
        comment = notch_lines.get(id(d)) or lines[d.type]
        body.append(f"      # {comment}\n      - {_block_line(d, F, fN)}")
    return f"""\
# nanotune config of a measured plant, written by `nanotune init frd` (crossover {F:g} Hz).
# Next: nanotune optimize THIS.yaml (the model-free tuning of the controller below on every FRF),
# then nanotune export results/<stem>/tuned.yaml. Reference of every key: docs/configuration.md
plant:
  kind: frd
  files: [{files}]
  measured: sampled            # from the command value to the sampled measurement (hold and delay inside)
  integrators: auto            # {integ}
  open_loop_unstable: 0        # poles outside the unit circle: 0 for a stable (or free) stage
units: {{position: {start.position_unit}}}
sampling: {{Ts: {Ts:.8g}}}         # s, from {ts_from}
noise: []                      # add the sensor's and the DAC's noise (PSDs) for an error budget
controllers:
  loop_shaping:
    kind: loop_shaping         # C = the blocks' product, each discretised by Tustin at its own frequency
    blocks:
{chr(10).join(body)}
analysis:
  grid: {{f_min_hz: {min(0.1, band[0]):.4g}}}
  f1_hz: {max(1.0, band[0]):.4g}                   # Hz, the rms band starts here
  domain: hybrid
targets:                       # every FRF must meet each of them (the worst case over the files)
  f3db_hz: null                # no bandwidth term: the crossover below is the target
  x_rms_max_m: null
  crossover_hz: {{limit: {F:g}, hard: true}}      # Hz, the first fall of |L| through 0 dB, at least this
  phase_margin_min_deg: {start.phase_margin_deg:g}
  modulus_margin_min: {start.modulus_margin:g}         # min |1 + L|: |S| at most {-20 * np.log10(start.modulus_margin):.1f} dB
  gain_margin_min_db: {start.gain_margin_db:g}
  notch_depth_db_max: {start.notch_depth_db:g}       # dB, |L| over every resonance above the crossover
"""
