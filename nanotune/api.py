"""The Python API for notebooks and scripts: every command as a function returning a typed result.

::

    import nanotune as nt
    r = nt.budget("configs/pechgraber2024.yaml")
    r.to_dict()["controllers"]["lqg_i"]["rms_m"]["total"]   # the CLI's budget.json, as a dict
    r.plot_cumulative()                                       # a matplotlib Figure

Each function loads the config (``set`` holds ``--set`` overrides), computes the command through
the command table (:mod:`nanotune.runs.commands`) with its options as keyword arguments, and
returns a :class:`Result` whose :meth:`~Result.to_dict` is the JSON document the command line
writes. Without ``out`` nothing is written (the figures are drawn only when a ``plot_*`` method asks
for them); with it, the files are written there as the command line writes them (atomically,
replacing only a nanotune folder).
Errors are the library's own (:class:`~nanotune.errors.ConfigError` is a ``ValueError``, ...).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from nanotune.config import load_config
from nanotune.errors import ConfigError
from nanotune.io.results import results_folder, to_jsonable
from nanotune.report import plots
from nanotune.report.figures import plain_texts
from nanotune.runs.commands import COMMANDS
from nanotune.runs.common import input_files
from nanotune.runs.options import build_options
from nanotune.runs.result import write_result


@dataclass(frozen=True)
class Result:
    """What a command produced.

    Attributes
    ----------
    command : str
        The command.
    doc : dict
        Its result document (with ``schema_version``).
    status : str
        ``ok``, ``failed`` (a target or ``--strict`` check not met) or ``interrupted``.
    messages : tuple of str
        Warnings and unmet targets, one line each.
    data : object
        The command's typed result objects (:mod:`nanotune.runs.common`).
    folder : pathlib.Path or None
        Where the files were written (``None``: a temporary folder, gone).
    """

    command: str
    doc: dict
    status: str
    messages: tuple
    data: object = field(repr=False)
    folder: Path | None = None

    def to_dict(self) -> dict:
        """The result document as the command line writes it (JSON types: non-finite numbers are ``None``)."""
        return to_jsonable(self.doc)


class BudgetResult(Result):
    """:class:`Result` of :func:`budget`, with its figures (each a ``matplotlib.figure.Figure``)."""

    @property
    def analyses(self) -> tuple:
        """One :class:`~nanotune.pipeline.system.Analysis` per controller."""
        return self.data.analyses

    def plot_sensitivities(self):
        """Each source's error sensitivity (Fig. 8, top)."""
        return plain_texts(plots.plot_sensitivities(self.data.analyses, self.data.system))

    def plot_cumulative(self):
        """Cumulative position-error PSD per source and controller."""
        return plain_texts(plots.plot_cumulative(self.data.analyses))

    def plot_st(self):
        """|S| and |T| of every controller."""
        return plain_texts(plots.plot_st(self.data.analyses))

    def plot_bode(self):
        """The loop broken at the plant input, with its margins."""
        return plain_texts(plots.plot_loop_bode(self.data.analyses))

    def plot_nyquist(self):
        """The Nyquist plot of the same loop."""
        return plain_texts(plots.plot_nyquist(self.data.analyses))


class OptimizeResult(Result):
    """:class:`Result` of :func:`optimize`."""

    def plot_st(self):
        """|S| and |T| of the start and the tuned design."""
        d = self.data
        return plain_texts(plots.plot_st([a for a in (d.before, d.tuned) if a is not None],
                                         [n for n, a in (("start", d.before), ("tuned", d.tuned)) if a is not None]))

    def plot_bode(self):
        """The tuned design's loop broken at the plant input."""
        return plain_texts(plots.plot_loop_bode([self.data.tuned]))


_TYPES = {"budget": BudgetResult, "optimize": OptimizeResult}


def run(command: str, config, *, set: tuple | list = (), out=None, **options) -> Result:  # noqa: A002
    """Run any command of the table on a config.

    Parameters
    ----------
    command : str
        ``budget``, ``optimize``, ``fit``, ``simulate``, ``robust`` or ``export``.
    config : str, pathlib.Path or dict
        The YAML config (or its mapping).
    set : sequence of str, or str
        ``key.path=VALUE`` overrides (as ``--set``).
    out : str or pathlib.Path, optional
        A results folder to keep the files in (default: none kept).
    **options
        The command's options (:mod:`nanotune.runs.options`), e.g. ``starts=4``.

    Returns
    -------
    Result
        The typed result.

    Raises
    ------
    ConfigError
        An unknown command or option, an invalid value, or a bad config (a ``ValueError``); the
        run's own errors are nanotune's too (:mod:`nanotune.errors`).
    """
    if command not in COMMANDS or not COMMANDS[command].sweepable:
        have = ", ".join(n for n, c in COMMANDS.items() if c.sweepable)
        raise ConfigError(f"unknown command {command!r} (expected one of: {have})", "command")
    cmd = COMMANDS[command]
    loaded = load_config(config, set)
    opts = build_options(cmd.options, options)
    folder = None
    if out is not None:
        if not isinstance(out, (str, os.PathLike)):
            raise ConfigError(f"expected a folder name (got {type(out).__name__})", "out")
        with results_folder(Path(out), command, protected=input_files(loaded, opts)) as tmp:
            result = write_result(cmd.compute(loaded, opts), tmp)
        folder = Path(out)
    else:  # computed only: nothing written
        result = cmd.compute(loaded, opts)
    return _TYPES.get(command, Result)(command, result.document, result.status, result.messages, result.data,
                                       folder)


def budget(config, **kwargs) -> BudgetResult:
    """``nanotune budget`` (:func:`run`; options: ``controller``)."""
    return run("budget", config, **kwargs)


def optimize(config, **kwargs) -> OptimizeResult:
    """``nanotune optimize`` (:func:`run`; options: ``controller``, ``starts``, ``seed``, ``workers``, ``max_iter``, ...)."""
    return run("optimize", config, **kwargs)


def simulate(config, **kwargs) -> Result:
    """``nanotune simulate`` (:func:`run`; options: ``controller``, ``duration``, ``realizations``, ``seed``, ...)."""
    return run("simulate", config, **kwargs)


def robust(config, **kwargs) -> Result:
    """``nanotune robust`` (:func:`run`; options: ``controller``, ``samples``, ``spread``, ``seed``, ...)."""
    return run("robust", config, **kwargs)


def fit(config, **kwargs) -> Result:
    """``nanotune fit`` (:func:`run`; options: ``current``, ``position``, ``model``, ...)."""
    return run("fit", config, **kwargs)


def export(config, **kwargs) -> Result:
    """``nanotune export`` (:func:`run`; options: ``controller``, ``precision``, ``check``); give ``out`` to keep the code."""
    return run("export", config, **kwargs)


def trajectory(**options) -> Result:
    """``nanotune trajectory`` computed (nothing written): a time-optimal move sampled at ``ts``.

    Parameters
    ----------
    **options
        ``distance_m``, ``v_max``, ``a_max``, ``j_max``, ``ts`` and optionally ``s_max`` (a snap-limited
        profile) and ``dwell_s`` (:class:`~nanotune.runs.options.TrajectoryOptions`; lengths in the plant's
        position unit, times in s).

    Returns
    -------
    Result
        ``to_dict()`` is ``trajectory.json``; ``data`` the :class:`~nanotune.motion.profile.MoveProfile`
        (``data.evaluate(t)``: position and derivatives at any times).

    Examples
    --------
    >>> r = trajectory(distance_m=0.015, v_max=3e-3, a_max=3e-3, j_max=12e-3, ts=1e-3)
    >>> r.doc["move_time_s"], r.doc["constant_velocity_s"]
    (6.25, [1.25, 5.0])
    """
    result = COMMANDS["trajectory"].compute(build_options(COMMANDS["trajectory"].options, options))
    return Result("trajectory", result.document, result.status, result.messages, result.data, None)


__all__ = ["BudgetResult", "OptimizeResult", "Result", "budget", "export", "fit", "load_config", "optimize", "robust",
           "run", "simulate", "trajectory"]
