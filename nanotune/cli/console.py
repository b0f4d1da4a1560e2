"""The two consoles of the command line: results on stdout, errors and progress lines on stderr."""

from __future__ import annotations

import sys

from rich.console import Console

console = Console(width=None if sys.stdout.isatty() else 140, highlight=False)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)
