"""The two consoles of the command line: results on stdout, errors and progress lines on stderr.

A table wider than the console (a budget with many sources at 80 columns) is printed transposed --
its columns as rows, one column per record -- when it has few rows, so that no cell is cut to
``sta…``; a piped console is 140 columns wide.
"""

from __future__ import annotations

import sys

from rich.console import Console
from rich.measure import Measurement
from rich.table import Table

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


class FittingConsole(Console):
    """A console that transposes a table too wide for it (see the module docstring)."""

    def print(self, *objects, **kwargs) -> None:  # noqa: D102 - rich's print
        fitted = []
        for o in objects:
            if isinstance(o, Table) and o.columns and o.row_count <= TRANSPOSE_MAX_ROWS:
                if Measurement.get(self, self.options.update(max_width=10_000), o).maximum > self.width:
                    o = transposed(o)
            fitted.append(o)
        super().print(*fitted, **kwargs)


console = FittingConsole(width=None if sys.stdout.isatty() else 140, highlight=False)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)
