"""What a command computed, and the one function that writes it: compute, then write.

Each command ``X(loaded, options, progress=None) -> CommandResult`` computes only; its result holds
the main document (:meth:`CommandResult.to_dict`, the one definition of that JSON file), its status
and messages, its typed parts, the other files it writes (:class:`Artifact`), its figures
(:class:`FigureSpec`: a plotting function and its arguments, drawn on :func:`write_result` or on
demand by :meth:`CommandResult.figure`) and its terminal tables. :func:`write_result` writes all of
that into a folder (the caller makes it atomic). The CLI and sweeps compute then write; the Python
API computes only, and writes when given ``out``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from nanotune.config.units import Units
from nanotune.io.results import to_jsonable, write_json
from nanotune.report.drawing import Figures
from nanotune.runs.common import with_schema, write_provenance


@dataclass(frozen=True)
class Artifact:
    """A file of a result beside its main document.

    Attributes
    ----------
    name : str
        Its path inside the results folder (``NAME/controller.json``: sub-folders are made).
    write : callable
        ``write(path)`` writes it.
    """

    name: str
    write: Callable[[Path], None]


@dataclass(frozen=True)
class FigureSpec:
    """A figure of a result: ``module:function`` applied to ``args`` gives a ``matplotlib`` figure.

    Attributes
    ----------
    name : str
        Its file name (``sensitivities.png``).
    function : str
        ``"module:function"`` of the plot (imported when drawn: a run that draws nothing imports no matplotlib).
    args : tuple
        Its arguments (the result's objects).
    dpi : int or None
        Its resolution (default: the figures' :data:`~nanotune.report.drawing.DPI`).
    """

    name: str
    function: str
    args: tuple = ()
    dpi: int | None = None

    def draw(self):
        """The figure (a ``matplotlib.figure.Figure``)."""
        module, func = self.function.split(":")
        return getattr(importlib.import_module(module), func)(*self.args)


@dataclass(frozen=True)
class CommandResult:
    """What one command computed.

    Attributes
    ----------
    command : str
        The command.
    document : dict
        Its main JSON document, ``schema_version`` first (non-finite numbers as computed; :meth:`to_dict`
        gives the JSON types).
    result_file : str or None
        That document's file name (``budget.json``), ``None`` for a command without one.
    status : str
        ``ok``, ``failed`` (a target or ``--strict`` check not met) or ``interrupted``.
    messages : tuple of str
        Warnings and unmet targets, one line each.
    data : object
        The typed parts (:class:`~nanotune.runs.common.BudgetData`, ...).
    artifacts : tuple of Artifact
        The other files.
    figures : tuple of FigureSpec
        The figures.
    tables : callable
        ``tables(result) -> list`` of the rich tables the terminal shows (``None``: none).
    loaded : LoadedConfig or None
        The config, for ``provenance.json`` and ``config.resolved.yaml``.
    resolved : bool
        Write ``config.resolved.yaml`` too.
    units : Units
        The config's units (how the tables show the figures).
    indent : int or None
        The main document's JSON indent (``None``: one line, for a document of many numbers).
    """

    command: str
    document: dict
    result_file: str | None
    status: str = "ok"
    messages: tuple = ()
    data: object = field(default=None, repr=False)
    artifacts: tuple = field(default=(), repr=False)
    figures: tuple = field(default=(), repr=False)
    tables: Callable | None = field(default=None, repr=False)
    loaded: object = field(default=None, repr=False)
    resolved: bool = True
    units: Units = field(default_factory=Units)
    indent: int | None = 2

    @property
    def doc(self) -> dict:
        """The main document (as :attr:`document`)."""
        return self.document

    @property
    def result(self) -> object:
        """The typed parts (as :attr:`data`)."""
        return self.data

    def to_dict(self) -> dict:
        """The main document as written (JSON types: non-finite numbers are ``None``)."""
        return to_jsonable(self.document)

    def figure(self, name: str):
        """The figure ``name`` (its file name, ``sensitivities.png``), drawn now.

        Raises
        ------
        KeyError
            The result has no such figure.
        """
        for f in self.figures:
            if f.name == name:
                return f.draw()
        raise KeyError(f"{self.command} has no figure {name!r} (it has: {', '.join(f.name for f in self.figures)})")

    def terminal_tables(self) -> list:
        """The rich tables the terminal shows for this result."""
        return list(self.tables(self)) if self.tables is not None else []


def make_result(command: str, document: dict, result_file: str | None, **kw) -> CommandResult:
    """A :class:`CommandResult` with ``schema_version`` put first in its document."""
    return CommandResult(command, with_schema(document), result_file, **kw)


def write_result(result: CommandResult, folder: Path, figs: Figures | None = None) -> CommandResult:
    """Write a result into a folder: its document, its other files, its figures, its provenance.

    Parameters
    ----------
    result : CommandResult
        The result.
    folder : pathlib.Path
        The destination (exists; the caller makes it atomic).
    figs : Figures, optional
        Where the figures go, to be drawn by the caller (default: drawn here, half in the background
        process where one runs).

    Returns
    -------
    CommandResult
        The result (for chaining).
    """
    if result.result_file is not None:
        write_json(folder / result.result_file, result.document, result.indent)
    for a in result.artifacts:
        path = folder / a.name
        path.parent.mkdir(parents=True, exist_ok=True)
        a.write(path)
    own = figs is None
    figs = Figures() if own else figs
    for f in result.figures:
        figs.add(f.function, folder / f.name, *f.args, **({"dpi": f.dpi} if f.dpi else {}))
    if own:
        figs.draw()
    if result.loaded is not None:
        write_provenance(folder, result.loaded, result.command, resolved=result.resolved)
    return result


__all__ = ["Artifact", "CommandResult", "FigureSpec", "make_result", "write_result"]
