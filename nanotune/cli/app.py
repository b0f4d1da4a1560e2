"""The ``nanotune`` command line (Typer): the app, its one-line errors, running a command into its folder.

This is the only module that prints, picks the matplotlib backend and exits.
Each command loads the config, builds its typed options
(:mod:`nanotune.runs.options`), runs into an atomic results folder and renders
the outcome; the outcome's status maps to the exit code (``ok`` 0, ``failed``
1, ``interrupted`` 130). Bad input gives one line
``error: FILE:LINE:COL: key.path: what was expected (got X)`` on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import gc
import os
import signal
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from nanotune import __version__
from nanotune.cli.console import console, err_console
from nanotune.cli.display import RichProgress
from nanotune.errors import NanotuneError
from nanotune.parallel.threads import collect_less, keep_freed_memory, pin_blas

EXIT = {"ok": 0, "failed": 1, "interrupted": 130}

app = typer.Typer(add_completion=True, no_args_is_help=True, rich_markup_mode=None, pretty_exceptions_enable=False,
                  help="Tune nanopositioning controllers and prove their rms error, source by source.")

ConfigArg = Annotated[Path, typer.Argument(help="YAML config file.", show_default=False)]
SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="Override key.path=VALUE (YAML value); repeatable.")]
CtrlOpt = Annotated[Optional[list[str]], typer.Option("--controller", help="Controller name; repeatable (default all).")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Random seed (>= 0).")]
SchedulerOpt = Annotated[Optional[str], typer.Option(
    "--scheduler", help="Dask scheduler address (default: $DASK_SCHEDULER_ADDRESS; local pool if unset).")]


def _out(default: str):
    return Annotated[Optional[Path], typer.Option("--out", help=f"Results folder (default {default}).")]


def _version(value: bool) -> None:
    if value:
        console.print(f"nanotune {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="Print the version and exit.")] = False) -> None:
    """nanotune: controller tuning and dynamic error budgets for nanopositioning stages."""


def _error(msg: str) -> None:
    err_console.print(f"error: {' '.join(str(msg).split())}", markup=False)


def guarded(fn):
    """Run a command: nanotune errors and OS errors become one line and exit 2, Ctrl-C exit 130."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except NanotuneError as exc:
            _error(exc)
            raise typer.Exit(2) from None
        except OSError as exc:
            _error(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(130) from None
    return wrapper


def make_options(command: str, **values):
    """The typed options of a command from its flags (a bad value names its ``--flag``)."""
    from nanotune.runs.commands import COMMANDS
    from nanotune.runs.options import build_options

    return build_options(COMMANDS[command].options, values, lambda f: f"--{f.replace('_', '-')}")


def _run(command: str, config: Path, set_: list[str] | None, out: Path | None, options, display=None):
    """Load, run into an atomic results folder, return the outcome and the folder."""
    from nanotune.config import load_config
    from nanotune.config.units import units_of
    from nanotune.runs.commands import COMMANDS
    from nanotune.runs.common import input_files

    cmd = COMMANDS[command]
    loaded = load_config(config, set_ or [])
    _check_names(loaded, options)  # before any live display: a typo is one line at once
    dest = Path(out) if out is not None else cmd.default_out(config)
    display = display or RichProgress()
    if hasattr(display, "configure"):  # the live table's headers follow the config (its bandwidth, its unit)
        display.configure(loaded.config)

    def run(tmp: Path):
        with display as progress:
            return cmd.run(loaded, options, tmp, progress=progress)

    outcome = run_into(dest, command, input_files(loaded, options), run)
    return dataclasses.replace(outcome, units=units_of(loaded.config)), dest


def run_into(dest: Path, command: str, protected: tuple, make):
    """``make(tmp)`` into an atomic results folder with its report.html; the folder's notes join the messages."""
    from nanotune.io.results import results_folder
    from nanotune.report.html import write_report

    notes: list[str] = []
    with results_folder(dest, command, protected=protected, notes=notes) as tmp:
        outcome = make(tmp)
        write_report(tmp, command, outcome.doc, outcome.messages)
    return dataclasses.replace(outcome, messages=outcome.messages + tuple(notes))


def _check_names(loaded, options) -> None:
    """Refuse an unknown ``--controller`` name before the run starts (the run itself would, later)."""
    from nanotune.runs.common import select_controllers

    names = getattr(options, "controller", None)
    if names:
        select_controllers(loaded.config, [names] if isinstance(names, str) else list(names), loaded.file)


def _finish(outcome, dest: Path) -> None:
    for t in (outcome.terminal_tables() if hasattr(outcome, "terminal_tables") else ()):
        console.print(t)
    for m in outcome.messages:
        style = "red" if m.startswith(("UNMET", "DISAGREE")) or "UNSTABLE" in m else "yellow"
        console.print(m, style=style, markup=False)
    console.print(f"results written to {dest}/", markup=False)
    if outcome.status == "interrupted":
        console.print('interrupted: the best result so far is written, marked "interrupted": true', style="yellow")
    raise typer.Exit(EXIT[outcome.status])


def _terminate(signum, frame):
    raise KeyboardInterrupt


def main() -> None:
    """Console-script entry point: one-line usage errors, SIGTERM handled like Ctrl-C (results folders cleaned)."""
    import warnings

    if "matplotlib" in sys.modules:  # the figures are files: Agg, without importing matplotlib for --help
        sys.modules["matplotlib"].use("Agg")
    else:
        os.environ["MPLBACKEND"] = "Agg"
    pin_blas()  # small matrices: a second BLAS thread gains nothing and, under load, costs up to 1000x
    collect_less()
    keep_freed_memory()  # arrays of a few MB freed and allocated again: the same pages, not fresh ones each time
    # at the interpreter's exit (after the results are in place), not when main returns to a caller that goes on:
    # the final collection would walk every object of the imports again, 0.15-0.2 s of a budget's 2.2 s
    atexit.register(gc.freeze)
    # numerical warnings are the library's business (tests treat nanotune's own as errors); a user sees results
    # or a one-line error, not warnings printed before it
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        if _draws_figures(sys.argv[1:]):  # inside: a Ctrl-C while it starts is this try's "interrupted"
            from nanotune.report import background

            background.start()  # it imports matplotlib while this process loads and designs
        code = app(prog_name="nanotune", standalone_mode=False)
    except KeyboardInterrupt:
        err_console.print("interrupted", markup=False)
        code = 130
    except Exception as exc:  # noqa: BLE001 - click's exceptions (Typer may vendor its own click): by interface
        code = _click_exit(exc)
    finally:
        if "nanotune.report.background" in sys.modules:
            sys.modules["nanotune.report.background"].stop()  # an error must not wait for its imports
    sys.exit(code if isinstance(code, int) else 0)


#: the commands whose figures are drawn half in a background process (:mod:`nanotune.report.background`);
#: simulate too since its runs hold the GIL between numpy calls and its designs run on one core (the process
#: imports beside them, then draws two of the three figures): ``--duration 1`` 3.16-3.55 s (median 3.42) against
#: 3.30-3.91 s (3.74), 5 runs each; the default run 8.8-9.3 s against 9.7-9.9 s (2026-12-18 night, alternating;
#: before, when the runs were slower, it had been neutral).
#: optimize (9 figures, drawn together): 3.1-3.4 s -> 2.7-2.8 s for one start on the paper config, 5.8-6.0 s
#: -> 4.6-4.7 s for 4 starts on 2 workers (2026-12-18, back to back)
BACKGROUND_FIGURES = ("budget", "optimize", "simulate")


def _draws_figures(argv: list[str]) -> bool:
    """Whether the command line runs a command of :data:`BACKGROUND_FIGURES` (not its help)."""
    words = [a for a in argv if not a.startswith("-")]
    return bool(words) and words[0] in BACKGROUND_FIGURES and not {"--help", "-h"} & set(argv)


def _click_exit(exc: Exception) -> int:
    """The exit status of a command-line parsing exception (re-raised when it is none)."""
    name = type(exc).__name__
    if name == "NoArgsIsHelpError":  # "nanotune" alone: the help
        console.print(exc.format_message(), markup=False)
        return 0
    if name == "Abort":
        err_console.print("interrupted", markup=False)
        return 130
    if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):  # a usage error: one line
        _error(exc.format_message())
        return 2
    raise exc


if __name__ == "__main__":  # pragma: no cover
    main()


def flag(command: str, name: str, option: str | None = None, help: str | None = None):
    """A Typer option whose help is the option's description in :data:`nanotune.runs.flags.FLAGS` (written once).

    Parameters
    ----------
    command : str
        The command (a key of ``FLAGS``).
    name : str
        Its option (the field of its options model).
    option : str, optional
        The flag (default ``--name`` with dashes).
    help : str, optional
        A help text of the command line's own (default: the option's description).

    Returns
    -------
    typer.models.OptionInfo
        The option.
    """
    from nanotune.runs.flags import FLAGS

    text = help or FLAGS[command][name].description.rstrip(".") + "."
    return typer.Option(option or f"--{name.replace('_', '-')}", help=text[0].upper() + text[1:])


def default(command: str, name: str):
    """The default of a command's option (:data:`nanotune.runs.flags.FLAGS`, written once)."""
    from nanotune.runs.flags import FLAGS

    return FLAGS[command][name].default
