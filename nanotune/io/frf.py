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
- optional ``coherence`` (``coh``), between 0 and 1.

Every problem is a :class:`~nanotune.errors.FitError` naming ``FILE:LINE``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nanotune.errors import FitError
from nanotune.io.files import read_text
from nanotune.io.tables import COMMENT, detect_delimiter, split_row

_UNITS = {"hz": 1.0, "khz": 1e3, "mhz": 1e6, "ghz": 1e9, "rad/s": 1 / (2 * np.pi), "rad_s": 1 / (2 * np.pi),
          "rads": 1 / (2 * np.pi), "rad": 1 / (2 * np.pi)}


@dataclass(frozen=True)
class Frf:
    """A measured frequency response.

    Attributes
    ----------
    f_hz : numpy.ndarray
        Frequencies in Hz, strictly increasing.
    H : numpy.ndarray
        Complex response (unit of the transfer, e.g. A/V).
    coherence : numpy.ndarray or None
        Coherence (1), if measured.
    file : str
        Source file.
    """

    f_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray | None
    file: str

    def band(self, f_min: float | None, f_max: float | None) -> Frf:
        """The points inside ``[f_min, f_max]`` (Hz)."""
        m = np.ones(self.f_hz.size, dtype=bool)
        if f_min is not None:
            m &= self.f_hz >= f_min
        if f_max is not None:
            m &= self.f_hz <= f_max
        coh = self.coherence[m] if self.coherence is not None else None
        return Frf(self.f_hz[m], self.H[m], coh, self.file)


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
    return None


def read_frf(path: str | Path) -> Frf:
    """Read an FRF file.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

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
    if not rows:
        raise FitError(f"{file}: empty file (expected a header row and data rows)")
    head_line, head = rows[0]
    delim = detect_delimiter([head])

    def split(line: str) -> list[str]:
        return split_row(line, delim)

    cells = split(head)
    if delim is None:
        # whitespace-separated header: a unit in brackets belongs to the name before it ("f [kHz]")
        merged: list[str] = []
        for c in cells:
            if merged and re.fullmatch(r"[\[(].*[\])]", c):
                merged[-1] += f" {c}"
            else:
                merged.append(c)
        cells = merged
    roles: dict[str, tuple[int, str]] = {}
    for j, c in enumerate(cells):
        name, unit = _norm(c)
        r = _role(name, unit)
        if r is None:
            continue
        if r in roles:
            raise FitError(f"{file}:{head_line}: column {c!r} duplicates {cells[roles[r][0]]!r}")
        roles[r] = (j, unit)
    if "freq" not in roles:
        raise FitError(f"{file}:{head_line}: no frequency column (expected frequency_hz, freq or f) in header {cells}")
    polar = ("mag_db" in roles or "mag" in roles) and "phase" in roles
    cart = "real" in roles and "imag" in roles
    if not (polar or cart):
        raise FitError(f"{file}:{head_line}: expected magnitude_db or magnitude with phase_deg/phase_rad, or real and "
                       f"imag columns (got {cells})")
    fu = roles["freq"][1]
    if fu and fu not in _UNITS:
        raise FitError(f"{file}:{head_line}: unknown frequency unit {fu!r} (expected Hz, kHz, MHz or rad/s)")
    fscale = _UNITS.get(fu, 1.0)
    if not fu and _norm(cells[roles["freq"][0]])[0] in ("w", "omega"):
        fscale = 1 / (2 * np.pi)
    decimal_comma = delim == ";"
    data = []
    for ln, line in rows[1:]:
        vals = split(line)
        if len(vals) != len(cells):
            raise FitError(f"{file}:{ln}: expected {len(cells)} columns as in the header, got {len(vals)}")
        try:
            nums = [float(v.replace(",", ".") if decimal_comma else v) for v in vals]
        except ValueError:
            bad = next(v for v in vals if not _isnum(v, decimal_comma))
            raise FitError(f"{file}:{ln}: non-numeric cell {bad!r}") from None
        if not all(np.isfinite(nums)):
            raise FitError(f"{file}:{ln}: NaN or infinite value")
        data.append((ln, nums))
    if not data:
        raise FitError(f"{file}: no data rows after the header")
    arr = np.array([d[1] for d in data])
    lines = [d[0] for d in data]
    f = arr[:, roles["freq"][0]] * fscale
    for k in range(f.size):
        if f[k] <= 0:
            raise FitError(f"{file}:{lines[k]}: non-positive frequency {f[k]:g}")
        if k and f[k] == f[k - 1]:
            raise FitError(f"{file}:{lines[k]}: duplicate frequency {f[k]:g}")
        if k and f[k] < f[k - 1]:
            raise FitError(f"{file}:{lines[k]}: frequencies not sorted ({f[k]:g} after {f[k - 1]:g})")
    if polar:
        if "mag_db" in roles:
            mag = 10 ** (arr[:, roles["mag_db"][0]] / 20)
        else:
            mag = arr[:, roles["mag"][0]]
            if np.any(mag < 0):
                k = int(np.argmax(mag < 0))
                raise FitError(f"{file}:{lines[k]}: negative linear magnitude")
        pj, pu = roles["phase"]
        name = _norm(cells[pj])[0]
        ph = arr[:, pj]
        rad = pu.startswith("rad") or name.endswith("rad")
        H = mag * np.exp(1j * (ph if rad else np.radians(ph)))
    else:
        H = arr[:, roles["real"][0]] + 1j * arr[:, roles["imag"][0]]
    coh = None
    if "coherence" in roles:
        coh = arr[:, roles["coherence"][0]]
        if np.any((coh < 0) | (coh > 1)):
            k = int(np.argmax((coh < 0) | (coh > 1)))
            raise FitError(f"{file}:{lines[k]}: coherence must lie in [0, 1] (got {coh[k]:g})")
    return Frf(f, H, coh, file)


def _isnum(v: str, decimal_comma: bool) -> bool:
    try:
        float(v.replace(",", ".") if decimal_comma else v)
        return True
    except ValueError:
        return False


def write_frf(path: Path, f_hz: np.ndarray, H: np.ndarray, header_comment: str = "",
              coherence: np.ndarray | None = None) -> None:
    """Write an FRF as ``frequency_hz,magnitude_db,phase_deg[,coherence]``.

    Parameters
    ----------
    path : pathlib.Path
        Destination.
    f_hz : numpy.ndarray
        Frequencies in Hz.
    H : numpy.ndarray
        Complex response.
    header_comment : str
        Comment lines (without the ``#``).
    coherence : numpy.ndarray, optional
        Coherence per point.
    """
    cols = [f_hz, 20 * np.log10(np.abs(H)), np.degrees(np.angle(H))]
    names = ["frequency_hz", "magnitude_db", "phase_deg"]
    if coherence is not None:
        cols.append(coherence)
        names.append("coherence")
    lines = [f"# {c}" for c in header_comment.splitlines() if c] + [",".join(names)]
    lines += [",".join(f"{v:.10e}" for v in row) for row in zip(*cols)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
