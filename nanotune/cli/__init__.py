"""The ``nanotune`` command line, the only package that prints, picks the matplotlib backend and exits.

:mod:`.app` holds the Typer app, its one-line errors and running a command into its folder,
:mod:`.display` the progress displays, :mod:`.commands` one function per command.
"""

from nanotune.cli import commands as _commands  # noqa: F401 - registers the commands on the app
from nanotune.cli.app import app, main

__all__ = ["app", "main"]
