"""Exception hierarchy of nanotune.

Every exception derives from a built-in so that library users can catch it
without importing nanotune (``except ValueError`` catches a ``ConfigError``).
Only :mod:`nanotune.cli` turns them into one-line messages and exit codes.
"""

from __future__ import annotations


class NanotuneError(Exception):
    """Base class of every error nanotune raises on purpose."""


class ConfigError(NanotuneError, ValueError):
    """A configuration file (or ``--set`` override) is invalid.

    Parameters
    ----------
    message : str
        What was expected, and what was found.
    file : str, optional
        Path of the offending file (or ``"--set"`` for an override).
    key_path : str, optional
        Dotted key path inside the document, e.g. ``plant.m``.
    line, column : int, optional
        1-based position in the file, where known.
    """

    def __init__(self, message: str, file: str | None = None, key_path: str | None = None,
                 line: int | None = None, column: int | None = None) -> None:
        self.message = message
        self.file = file
        self.key_path = key_path
        self.line = line
        self.column = column
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """Return ``FILE:LINE:COL: key.path: message`` with the known parts."""
        loc = self.file or "<config>"
        if self.line is not None:
            loc += f":{self.line}"
            if self.column is not None:
                loc += f":{self.column}"
        parts = [loc]
        if self.key_path:
            parts.append(self.key_path)
        parts.append(self.message)
        return ": ".join(parts)


class ModelError(NanotuneError, ValueError):
    """A plant model cannot be built from the given parameters."""


class DesignError(NanotuneError, ArithmeticError):
    """A controller design failed a check (Riccati residual, stability, ...)."""


class FitError(NanotuneError, ValueError):
    """A frequency-response fit cannot be set up or run."""
