"""What every run shares: controller selection, outcomes, progress, the provenance files."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from nanotune.config.resolve import file_references
from nanotune.errors import ConfigError
from nanotune.io.results import owns, provenance, write_json, write_yaml
from nanotune.kinds import missing_dependency
from nanotune.pipeline.portable import portable_data

#: ``progress(task, done, total=None, **info)``: a run reports its progress through this callable
Progress = Callable[..., None]

#: version of the layout of every JSON document nanotune writes
SCHEMA_VERSION = 1


def select_controllers(cfg, names, file: str, notes: list | None = None) -> list[str]:
    """The controllers to run: the given names (validated, in order, once each), else all that can be designed.

    Parameters
    ----------
    cfg : Config
        Validated config.
    names : sequence of str or None
        ``--controller`` names.
    file : str
        The config's name for messages.
    notes : list, optional
        Without names, a controller whose kind needs a missing optional extra (``mixsyn``: slycot) is
        left out (a line saying so is appended here); a named one still fails when it is designed, and
        so do all when none is left.

    Returns
    -------
    list of str
        Controller names.

    Raises
    ------
    ConfigError
        An unknown name (the config's controllers are listed).
    """
    if not names:
        missing = {n: missing_dependency(spec) for n, spec in cfg.controllers.items()}
        out = [n for n, why in missing.items() if why is None]
        if not out:  # nothing left: the design error names the missing extra
            return list(cfg.controllers)
        if notes is not None:
            notes += [f"note: controllers.{n} left out: {why} (--controller {n} makes this an error)"
                      for n, why in missing.items() if why is not None]
        return out
    for n in names:
        if n not in cfg.controllers:
            raise ConfigError(f"unknown controller {n!r} (have: {', '.join(cfg.controllers)})", file, "controllers")
    return list(dict.fromkeys(names))


#: the options that name input files (``simulate --reference`` names one unless it is a built-in shape)
FILE_OPTIONS = ("current", "position", "frd", "reference", "encoder_correction")


def input_files(loaded, options=None) -> tuple[Path, ...]:
    """Every file a run reads: the config, the files it names, and the files its options name.

    A results folder that holds one of them is never replaced (it would delete the run's own input).

    Parameters
    ----------
    loaded : LoadedConfig
        The config.
    options : object, optional
        The command's options.

    Returns
    -------
    tuple of pathlib.Path
        The files.
    """
    out = [loaded.path] if loaded.path is not None else []
    base = loaded.base if loaded.base is not None else Path.cwd()
    for container, key in file_references(loaded.data):
        p = Path(container[key])
        out.append(p if p.is_absolute() else base / p)
    for name in FILE_OPTIONS:
        v = getattr(options, name, None)
        out += [Path(x) for x in ([v] if isinstance(v, str) else v or ())]
    return tuple(out)


def check_csv_out(dest: Path, command: str, beside: tuple = (), legacy: bool = False) -> None:
    """Refuse an ``--out FILE.csv`` that is no ``.csv``, is a folder, or would replace a file nanotune did not write.

    Parameters
    ----------
    dest : pathlib.Path
        The CSV to write.
    command : str
        The command writing it (named in the message).
    beside : tuple of pathlib.Path
        The files written beside it (its description, its plot).
    legacy : bool
        The files may be replaced without the folder's record (written before it existed).

    Raises
    ------
    ConfigError
        At ``--out``, with what is wrong.
    """
    if dest.suffix.lower() != ".csv":
        raise ConfigError(f"expected a .csv file (got {dest})", "--out")
    if dest.is_dir():
        raise ConfigError(f"{dest} is a folder: give the CSV to write", "--out")
    for f in (dest, *beside):
        if (f.exists() or f.is_symlink()) and not (owns(f) or legacy):
            raise ConfigError(f"{f} exists and was not written by nanotune {command} (or was changed since): give "
                              "another --out", "--out")


def select_one(cfg, name: str | None, file: str) -> str:
    """One controller: ``name`` (validated) or the config's first."""
    return select_controllers(cfg, [name], file)[0] if name else next(iter(cfg.controllers))


@dataclass(frozen=True)
class BudgetData:
    """``budget``'s result objects: the analyses (one per controller) and the system they share."""

    analyses: tuple
    system: object


@dataclass(frozen=True)
class OptimizeData:
    """``optimize``'s result objects.

    The tuned analysis, the start's (``None`` if it failed), the start's cost, the cost evaluations and
    the wall time (s).
    """

    tuned: object
    before: object
    start_cost: float
    nfev: int
    elapsed_s: float


@dataclass(frozen=True)
class SimulateData:
    """``simulate``'s result objects: the runs per controller and the (hybrid) system they were checked on."""

    runs: dict
    system: object


def with_schema(doc: dict) -> dict:
    """A JSON document with ``schema_version`` first."""
    return {"schema_version": SCHEMA_VERSION, **doc}


def write_document(folder: Path, name: str, doc: dict, indent: int | None = 2) -> dict:
    """Write ``doc`` (with ``schema_version``) as ``folder/name`` and return what was written (``indent``: :func:`write_json`)."""
    out = with_schema(doc)
    write_json(folder / name, out, indent)
    return out


def write_provenance(folder: Path, loaded, command: str, resolved: bool = True) -> None:
    """``provenance.json`` and (optionally) ``config.resolved.yaml`` of a run."""
    if resolved:
        write_yaml(folder / "config.resolved.yaml", portable_data(loaded, folder))
    write_document(folder, "provenance.json", provenance(loaded.sha256, loaded.file, command))
