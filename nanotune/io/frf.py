"""Reading measured frequency responses (FRF) from CSV-like text files.

Accepted layouts (detected automatically):

- a header row naming the columns; comment lines start with ``#``, ``!``,
  ``*`` or ``%``; delimiter comma, semicolon, tab or whitespace; decimal
  commas where the delimiter is a semicolon;
- frequency: ``frequency_hz``, ``freq`` or ``f``, with an optional unit in
  the header (``f [kHz]``, ``freq (MHz)``, ``frequency_rad_s``, ``w [rad/s]``);
  Hz unless stated;
- response: ``magnitude_db`` (or ``mag_db``, ``db``) or a linear
  ``magnitude`` (``mag``, ``abs``), with ``phase_deg`` (``phase``, degrees
  unless the header says ``rad``) or ``phase_rad``; or ``real``/``imag``
  (``re``/``im``);
- optional ``coherence`` (``coh``), between 0 and 1, and ``std`` (``sigma``): the standard deviation
  of the complex response at each point (a periodic measurement's, from the spread over periods).

Every problem is a :class:`~nanotune.errors.FitError` naming ``FILE:LINE`` and the column, never quoting
the file's text.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from nanotune.errors import FitError
from nanotune.frd import Frf
from nanotune.io.csv_tables import COMMENT, detect_delimiter, split_row
from nanotune.io.files import read_text

_UNITS = {"hz": 1.0, "khz": 1e3, "mhz": 1e6, "ghz": 1e9, "rad/s": 1 / (2 * np.pi), "rad_s": 1 / (2 * np.pi),
          "rads": 1 / (2 * np.pi), "rad": 1 / (2 * np.pi)}


def _norm(name: str) -> tuple[str, str]:
    """Split a header cell into a normalised name and a unit (lower case)."""
    h = name.strip().strip('"').strip("'").lower()
    unit = ""
    m = re.match(r"^(.*?)\s*[\[(](.*?)[\])]\s*$", h)
    if m:
        h, unit = m.group(1).strip(), m.group(2).strip()
    h = re.sub(r"[\s\-]+", "_", h)
    for suffix in ("_hz", "_khz", "_mhz", "_rad_s", "_rads", "_db", "_deg", "_rad"):
        if h.endswith(suffix) and not unit:
            unit = suffix[1:].replace("_s", "/s") if suffix == "_rad_s" else suffix[1:]
            h = h[: -len(suffix)]
            break
    return h, unit


_FREQ = {"frequency", "freq", "f", "w", "omega"}
_MAG = {"magnitude", "mag", "abs", "amplitude", "gain"}
_DB = {"db"}
_PHASE = {"phase", "phi", "ph", "arg", "angle"}
_RE = {"real", "re"}
_IM = {"imag", "im", "imaginary"}
_COH = {"coherence", "coh", "gamma2"}


def _role(name: str, unit: str) -> str | None:
    if name in _FREQ:
        return "freq"
    if name in _MAG and unit == "db" or name in _DB or name in ("mag_db", "magnitude_db"):
        return "mag_db"
    if name in _MAG:
        return "mag"
    if name in _PHASE:
        return "phase"
    if name in _RE:
        return "real"
    if name in _IM:
        return "imag"
    if name in _COH:
        return "coherence"
    if name in ("std", "sigma", "stderr"):
        return "std"
    return None


MAX_POINTS = 100_000


def _header_cells(head: str, delim: str | None) -> list[str]:
    cells = split_row(head, delim)
    if delim is not None:
        return cells
    # whitespace-separated header: a unit in brackets belongs to the name before it ("f [kHz]")
    merged: list[str] = []
    for c in cells:
        if merged and re.fullmatch(r"[\[(].*[\])]", c):
            merged[-1] += f" {c}"
        else:
            merged.append(c)
    return merged


def _roles(cells: list[str], file: str, head_line: int) -> tuple[dict, bool]:
    """Column roles of a header (frequency, magnitude/phase or real/imag, coherence); ``polar`` or not."""
    roles: dict[str, tuple[int, str]] = {}
    for j, c in enumerate(cells):
        name, unit = _norm(c)
        r = _role(name, unit)
        if r is None:
            continue
        if r in roles:
            raise FitError(f"{file}:{head_line}: columns {roles[r][0] + 1} and {j + 1} of the header both name the {r}")
        roles[r] = (j, unit)
    if "freq" not in roles:
        raise FitError(f"{file}:{head_line}: no frequency column in the header's {len(cells)} cells (expected "
                       "frequency_hz, freq or f)")
    polar = ("mag_db" in roles or "mag" in roles) and "phase" in roles
    if not (polar or ("real" in roles and "imag" in roles)):
        raise FitError(f"{file}:{head_line}: expected magnitude_db or magnitude with phase_deg/phase_rad, or real and "
                       "imag columns in the header")
    fu = roles["freq"][1]
    if fu and fu not in _UNITS:
        raise FitError(f"{file}:{head_line}: unknown frequency unit in column {roles['freq'][0] + 1} (expected Hz, kHz, "
                       "MHz or rad/s)")
    return roles, polar


def _rows(rows: list, ncol: int, delim: str | None, file: str) -> tuple[np.ndarray, list[int]]:
    decimal_comma = delim == ";"
    data, lines = [], []
    for ln, line in rows:
        vals = split_row(line, delim)
        if len(vals) != ncol:
            raise FitError(f"{file}:{ln}: expected {ncol} columns as in the header, got {len(vals)}")
        try:
            nums = [float(v.replace(",", ".") if decimal_comma else v) for v in vals]
        except ValueError:
            bad = next(j for j, v in enumerate(vals) if not _isnum(v, decimal_comma))
            raise FitError(f"{file}:{ln}: column {bad + 1} is not a number") from None
        if not all(np.isfinite(nums)):
            raise FitError(f"{file}:{ln}: NaN or infinite value")
        data.append(nums)
        lines.append(ln)
    if not data:
        raise FitError(f"{file}: no data rows after the header")
    return np.array(data), lines


def _check_frequencies(f: np.ndarray, lines: list[int], file: str) -> None:
    bad = np.nonzero(f <= 0)[0]
    if bad.size:
        raise FitError(f"{file}:{lines[bad[0]]}: non-positive frequency {f[bad[0]]:g}")
    d = np.diff(f)
    bad = np.nonzero(d <= 0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        what = "duplicate frequency" if d[k - 1] == 0 else "frequencies not sorted"
        detail = f"{f[k]:g}" if d[k - 1] == 0 else f"({f[k]:g} after {f[k - 1]:g})"
        raise FitError(f"{file}:{lines[k]}: {what} {detail}")


def _response(arr: np.ndarray, roles: dict, polar: bool, cells: list[str], lines: list[int], file: str) -> np.ndarray:
    if not polar:
        return arr[:, roles["real"][0]] + 1j * arr[:, roles["imag"][0]]
    if "mag_db" in roles:
        mag = 10 ** (arr[:, roles["mag_db"][0]] / 20)
    else:
        mag = arr[:, roles["mag"][0]]
        if np.any(mag < 0):
            raise FitError(f"{file}:{lines[int(np.argmax(mag < 0))]}: negative linear magnitude")
    pj, pu = roles["phase"]
    ph = arr[:, pj]
    rad = pu.startswith("rad") or _norm(cells[pj])[0].endswith("rad")
    return mag * np.exp(1j * (ph if rad else np.radians(ph)))


def read_frf(path: str | Path) -> Frf:
    """Read an FRF file.

    Parameters
    ----------
    path : str or pathlib.Path
        The file (at most :data:`MAX_POINTS` data rows).

    Returns
    -------
    Frf
        Frequencies (Hz), complex response, coherence.

    Raises
    ------
    FitError
        With ``FILE:LINE`` for every malformed input.
    """
    path = Path(path)
    file = str(path)
    text = read_text(path, error=FitError)
    rows = [(i, ln.strip()) for i, ln in enumerate(text.splitlines(), start=1)
            if ln.strip() and not ln.strip().startswith(COMMENT)]
    comments = [ln for ln in text.splitlines()[:5] if ln.strip().startswith(COMMENT)]
    averaged = [int(m.group(1)) for ln in comments for m in [re.search(r"\b(\d{1,7}) averages\b", ln)] if m]
    rates = [float(m.group(1)) for ln in comments
             for m in [re.search(r"\bsampled at (\d+(?:\.\d+)?(?:[eE][+]?\d+)?) Hz\b", ln)] if m]
    if not rows:
        raise FitError(f"{file}: empty file (expected a header row and data rows)")
    if len(rows) - 1 > MAX_POINTS:
        raise FitError(f"{file}: {len(rows) - 1:,} data rows, more than {MAX_POINTS:,}: decimate the FRF or keep "
                       "the band of interest")
    head_line, head = rows[0]
    delim = detect_delimiter([head])
    cells = _header_cells(head, delim)
    roles, polar = _roles(cells, file, head_line)
    fu = roles["freq"][1]
    fscale = _UNITS.get(fu, 1.0)
    if not fu and _norm(cells[roles["freq"][0]])[0] in ("w", "omega"):
        fscale = 1 / (2 * np.pi)
    arr, lines = _rows(rows[1:], len(cells), delim, file)
    f = arr[:, roles["freq"][0]] * fscale
    _check_frequencies(f, lines, file)
    H = _response(arr, roles, polar, cells, lines, file)
    if not np.any(np.abs(H) > 0):
        raise FitError(f"{file}: the response is zero at every frequency")
    coh = None
    if "coherence" in roles:
        coh = arr[:, roles["coherence"][0]]
        if np.any((coh < 0) | (coh > 1)):
            k = int(np.argmax((coh < 0) | (coh > 1)))
            raise FitError(f"{file}:{lines[k]}: coherence must lie in [0, 1] (got {coh[k]:g})")
    std = None
    if "std" in roles:
        std = arr[:, roles["std"][0]]
        if np.any(std < 0):
            k = int(np.argmax(std < 0))
            raise FitError(f"{file}:{lines[k]}: std must be >= 0 (got {std[k]:g})")
    frf = Frf(f, H, coh, file, std, rates[0] if rates and 0 < rates[0] < 1e12 else None)
    return frf.with_averages(averaged[0]) if averaged else frf  # "(N averages)" in its comment: nanotune frf's


def _isnum(v: str, decimal_comma: bool) -> bool:
    try:
        float(v.replace(",", ".") if decimal_comma else v)
        return True
    except ValueError:
        return False


#: what a comment line of a written FRF may hold; anything else becomes ``_``
_SAFE_COMMENT = re.compile(r"[^A-Za-z0-9 .:()%/+_-]")


def write_frf(path: Path, f_hz: np.ndarray, H: np.ndarray, header_comment: str = "",
              coherence: np.ndarray | None = None, std: np.ndarray | None = None, polar: bool = True) -> None:
    """Write an FRF as ``frequency_hz,magnitude_db,phase_deg`` (or ``real,imag``) ``[,coherence][,std]``.

    Parameters
    ----------
    path : pathlib.Path
        Destination.
    f_hz : numpy.ndarray
        Frequencies in Hz.
    H : numpy.ndarray
        Complex response.
    header_comment : str
        Comment lines (without the ``#``); characters a spreadsheet could read as a cell's start
        (a comma, a quote, ``=``) become ``_``.
    coherence : numpy.ndarray, optional
        Coherence per point.
    std : numpy.ndarray, optional
        Standard deviation of ``H`` per point.
    polar : bool
        Magnitude (dB) and phase (deg), else real and imaginary parts.
    """
    if polar:
        cols, names = [f_hz, 20 * np.log10(np.abs(H)), np.degrees(np.angle(H))], ["frequency_hz", "magnitude_db",
                                                                                   "phase_deg"]
    else:
        cols, names = [f_hz, H.real, H.imag], ["frequency_hz", "real", "imag"]
    if coherence is not None:
        cols.append(coherence)
        names.append("coherence")
    if std is not None:
        cols.append(std)
        names.append("std")
    # a comment line is still cells to a spreadsheet: nothing in it may start a cell (a comma, a quote)
    lines = [f"# {_SAFE_COMMENT.sub('_', c)}" for c in header_comment.splitlines() if c] + [",".join(names)]
    lines += [",".join(f"{v:.10e}" for v in row) for row in zip(*cols, strict=True)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
