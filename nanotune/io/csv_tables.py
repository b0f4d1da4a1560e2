"""Reading small numeric tables (PSD tables) from CSV files.

Delimiter (comma, semicolon, tab or whitespace) is detected; lines starting
with ``#``, ``!``, ``*`` or ``%`` are comments; a first non-numeric row is a
header. Errors name ``FILE:LINE`` and the column, and never quote the file's text (a config may name
any file: its lines must not reach an error message).
"""

from __future__ import annotations

import re
from pathlib import Path

from nanotune.errors import ConfigError
from nanotune.io.files import read_text

COMMENT = ("#", "!", "*", "%")


def split_row(line: str, delimiter: str | None) -> list[str]:
    """Split one row by the detected delimiter (``None``: whitespace)."""
    if delimiter is None:
        return line.split()
    return [c.strip() for c in line.split(delimiter)]


def detect_delimiter(lines: list[str]) -> str | None:
    r"""Detect the delimiter of data lines: ``;``, ``\\t``, ``,`` or whitespace (``None``)."""
    sample = "\n".join(lines[:20])
    for d in (";", "\t", ","):
        if d in sample:
            return d
    return None


def content_lines(path: Path) -> list[tuple[int, str]]:
    """Non-empty, non-comment lines with their 1-based line numbers.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    list of (int, str)
        Line number and text.
    """
    text = read_text(path)
    out = []
    for i, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s and not s.startswith(COMMENT):
            out.append((i, s))
    return out


def _is_number(cell: str, decimal_comma: bool) -> bool:
    try:
        parse_number(cell, decimal_comma)
        return True
    except ValueError:
        return False


def parse_number(cell: str, decimal_comma: bool = False) -> float:
    """Parse a numeric cell (``ValueError`` if it is not a finite number)."""
    c = cell.strip()
    if decimal_comma:
        c = c.replace(",", ".")
    v = float(c)
    if v != v or v in (float("inf"), float("-inf")):
        raise ValueError("not finite")
    return v


#: the most rows a PSD table may have (a measured PSD decimated to this is far finer than any grid)
MAX_PSD_ROWS = 100_000
#: the largest PSD value accepted (unit^2/Hz; the schema's ``MAX_PSD``)
MAX_PSD_VALUE = 1e100


def read_psd_table(path: Path) -> list[tuple[float, float]]:
    """Read a two-column PSD table: frequency in Hz, PSD in unit^2/Hz.

    At most :data:`MAX_PSD_ROWS` rows and PSD values up to :data:`MAX_PSD_VALUE`.

    Parameters
    ----------
    path : pathlib.Path
        CSV file.

    Returns
    -------
    list of (float, float)
        ``(f_hz, psd)`` rows, frequencies strictly increasing and positive.

    Raises
    ------
    ConfigError
        With ``FILE:LINE`` for a bad cell, ragged row, or bad frequencies.
    """
    file = str(path)
    names, cols, lines = read_columns(path, min_rows=2, what="a PSD table", max_rows=MAX_PSD_ROWS)
    if len(cols) != 2:
        raise ConfigError(f"expected 2 columns (frequency_hz, psd), got {len(cols)}", file, None, lines[0])
    out: list[tuple[float, float]] = []
    for ln, f, p in zip(lines, *cols, strict=True):
        if f <= 0 or p <= 0:
            raise ConfigError(f"frequency and PSD must be positive (got {f}, {p})", file, None, ln)
        if p > MAX_PSD_VALUE:
            raise ConfigError(f"a PSD of {p:g} unit^2/Hz is beyond any noise (at most {MAX_PSD_VALUE:g}; check the "
                              "unit)", file, None, ln)
        if out and f <= out[-1][0]:
            raise ConfigError(f"frequencies must be strictly increasing ({f} after {out[-1][0]})", file, None, ln)
        out.append((f, p))
    return out


def read_columns(path: Path, min_rows: int = 16, what: str = "a time series",
                 max_rows: int | None = None) -> tuple[list[str], list[list[float]], list[int]]:
    """Read a numeric table with an optional header row.

    Parameters
    ----------
    path : pathlib.Path
        CSV file (delimiter detected; decimal commas with semicolons).
    min_rows : int
        Fewest data rows accepted.
    what : str
        What the table is, for messages.
    max_rows : int, optional
        Most data rows accepted (checked before any is parsed).

    Returns
    -------
    names : list of str
        Column names (``"0"``, ``"1"``, ... without a header).
    columns : list of list of float
        The columns.
    lines : list of int
        Line number of each row.

    Raises
    ------
    ConfigError
        With ``FILE:LINE`` for a bad cell or a ragged row.
    """
    rows = content_lines(path)
    file = str(path)
    if not rows:
        raise ConfigError("empty file: expected rows of numbers", file)
    delim = detect_delimiter([r[1] for r in rows])
    dec = delim == ";"
    first = split_row(rows[0][1], delim)
    header = any(re.search(r"[A-Za-z_]", c) and not re.fullmatch(r"[-+0-9.,eE]+", c) for c in first)
    names = [c.strip() for c in first] if header else [str(i) for i in range(len(first))]
    n_data = len(rows) - (1 if header else 0)
    if max_rows is not None and n_data > max_rows:
        raise ConfigError(f"{what} has {n_data:,} rows, more than {max_rows:,}: decimate it", file)
    data, lines = [], []
    for ln, line in rows[1 if header else 0:]:
        cells = split_row(line, delim)
        if len(cells) != len(names):
            raise ConfigError(f"expected {len(names)} columns, got {len(cells)}", file, None, ln)
        try:
            data.append([parse_number(c, dec) for c in cells])
        except ValueError:
            k = next(j for j, c in enumerate(cells) if not _is_number(c, dec))
            raise ConfigError(f"column {k + 1} is not a finite number", file, None, ln) from None
        lines.append(ln)
    if len(data) < min_rows:
        raise ConfigError(f"{what} needs at least {min_rows} rows (got {len(data)})", file)
    cols = [list(c) for c in zip(*data, strict=True)]
    return names, cols, lines
