r"""The two consoles of the command line: results on stdout, errors and progress lines on stderr.

A table wider than the console (a budget with many sources at 80 columns) is printed transposed --
its columns as rows, one column per record -- when it has few rows, so that no cell is cut to
``sta…``. A piped console is as wide as ``$COLUMNS`` says, 80 columns without it.

Nothing reaches the terminal raw: every text printed (a name from a config, a column from a CSV
header, a message quoting either) has its control characters -- an escape sequence that would clear
the screen or retitle the window, a carriage return that overwrites the line, a bidirectional
override that reorders it -- shown as its escape, ``\xNN`` or ``\uNNNN`` (:func:`nanotune.io.text.clean`).
"""

from __future__ import annotations

import os
import sys

from rich.console import Console
from rich.measure import Measurement
from rich.segment import Segment
from rich.table import Table

from nanotune.io.text import clean


class _Clean:
    """A renderable whose text segments are :func:`clean` (rich's own control segments pass)."""

    def __init__(self, renderable) -> None:
        self.renderable = renderable

    def __rich_console__(self, console, options):
        for seg in console.render(self.renderable, options):
            yield seg if seg.control else Segment(clean(seg.text), seg.style)


def _cleaned(objects) -> list:
    return [clean(o) if isinstance(o, str) else _Clean(o) if hasattr(o, "__rich_console__") else o for o in objects]


class SafeConsole(Console):
    """A console that prints nothing raw (:func:`clean`); a line of text is one line (the terminal wraps it)."""

    def print(self, *objects, **kwargs) -> None:  # noqa: D102 - rich's print
        if objects and all(isinstance(o, str) for o in objects):
            kwargs.setdefault("soft_wrap", True)  # a message stays one line in a log, for grep
        super().print(*_cleaned(objects), **kwargs)

#: the most records a too-wide table may have to be transposed (more would make it wider still)
TRANSPOSE_MAX_ROWS = 8


def transposed(t: Table) -> Table:
    """``t`` with its columns as rows: the first column's cells become the headers.

    Parameters
    ----------
    t : rich.table.Table
        A table whose first column names each record.

    Returns
    -------
    rich.table.Table
        The transposed table, same title and caption.
    """
    cols = t.columns
    out = Table(title=t.title, caption=t.caption)
    out.add_column(str(cols[0].header), justify="left")
    for cell in cols[0]._cells:
        out.add_column(cell if isinstance(cell, str) else str(cell), justify="right")
    for c in cols[1:]:
        out.add_row(c.header, *c._cells)
    return out


class FittingConsole(SafeConsole):
    """A console that transposes a table too wide for it (see the module docstring)."""

    def print(self, *objects, **kwargs) -> None:  # noqa: D102 - rich's print
        fitted = []
        for o in objects:
            if isinstance(o, Table) and o.columns and o.row_count <= TRANSPOSE_MAX_ROWS:
                if Measurement.get(self, self.options.update(max_width=10_000), o).maximum > self.width:
                    o = transposed(o)
            fitted.append(o)
        super().print(*fitted, **kwargs)


def piped_width(default: int = 80) -> int:
    """The width of output that is not a terminal: ``$COLUMNS`` when it is a whole number (20 to 1000), else 80."""
    try:
        w = int(os.environ.get("COLUMNS", ""))
    except ValueError:
        return default
    return w if 20 <= w <= 1000 else default


console = FittingConsole(width=None if sys.stdout.isatty() else piped_width(), highlight=False)
err_console = SafeConsole(stderr=True, highlight=False, soft_wrap=True)
