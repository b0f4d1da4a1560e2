"""YAML -> :class:`~nanotune.config.schema.Config`, with errors that name file, key path and line.

The pieces: :mod:`~nanotune.config.yamlio` reads the document (YAML 1.2
core schema, marks, limits), :mod:`~nanotune.config.overrides` applies
``--set`` assignments, :mod:`~nanotune.config.resolve` reads the data files a
config names, and :mod:`~nanotune.config.messages` turns validation errors
into one line ``FILE:LINE:COL: key.path: what was expected (got X)``.
"""

from __future__ import annotations

import copy
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from nanotune.config import schema
from nanotune.config.messages import validation_error
from nanotune.config.overrides import apply_override
from nanotune.config.resolve import resolve_files
from nanotune.config.yamlio import Marks, read_yaml_mapping
from nanotune.errors import ConfigError
from nanotune.io.results import to_jsonable


@dataclass(frozen=True)
class LoadedConfig:
    """A validated config with where it came from.

    Attributes
    ----------
    config : Config
        The validated spec.
    data : dict
        The raw mapping after ``--set`` overrides (what ``config.resolved.yaml`` holds).
    path : pathlib.Path or None
        The config file.
    sha256 : str
        SHA-256 of the resolved mapping (canonical YAML dump).
    base : pathlib.Path or None
        The folder its relative file names are relative to (the config's own; ``None``: the
        working directory).
    """

    config: schema.Config
    data: dict
    path: Path | None
    sha256: str
    base: Path | None = None

    @property
    def file(self) -> str:
        """The config's name for messages (its path, or ``<config>``)."""
        return str(self.path) if self.path is not None else "<config>"


def canonical_sha256(data: Any) -> str:
    """SHA-256 of a mapping's canonical YAML dump (sorted keys; numpy scalars as plain numbers)."""
    return hashlib.sha256(yaml.safe_dump(to_jsonable(data), sort_keys=True).encode()).hexdigest()


def load_data(data: dict, file: str = "<config>", marks: Marks | None = None,
              base: Path | None = None, path: Path | None = None) -> LoadedConfig:
    """Validate an already parsed config mapping.

    Parameters
    ----------
    data : dict
        Raw mapping (modified: data files are read into it).
    file : str
        Name for error messages.
    marks : Marks, optional
        Key positions.
    base : pathlib.Path, optional
        Folder relative paths are resolved against.
    path : pathlib.Path, optional
        The config file.

    Returns
    -------
    LoadedConfig
        The validated config.

    Examples
    --------
    >>> cfg = load_data({"plant": {"kind": "transfer_function", "num": [1.0], "den": [1.0, 0.0, 0.0]},
    ...                  "sampling": {"Ts": 1e-4}, "controllers": {"c": {"kind": "pid", "k_p": 1.0}}}).config
    >>> cfg.plant.kind, cfg.f_nyquist_hz
    ('transfer_function', 5000.0)
    """
    marks = marks or Marks()
    if not isinstance(data, dict):
        raise ConfigError(f"expected a YAML mapping at the top level (got {type(data).__name__})", file, None, 1, 1)
    resolved = copy.deepcopy(data)
    resolve_files(data, base or Path.cwd(), marks, file)
    try:
        cfg = schema.Config.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, data, marks, file) from None
    return LoadedConfig(cfg, resolved, path, canonical_sha256(resolved), base)


def load_config(path, overrides: tuple[str, ...] | list[str] | str = ()) -> LoadedConfig:
    """Read, override and validate a config file (or a mapping of one).

    Parameters
    ----------
    path : str, pathlib.Path or dict
        YAML config file, or the mapping such a file holds (its file names relative to the
        working directory).
    overrides : sequence of str, or str
        ``key.path=VALUE`` assignments applied in order (one may be given as a string).

    Returns
    -------
    LoadedConfig
        The validated config.

    Raises
    ------
    ConfigError
        Unreadable or invalid input, with file, line and key path.
    """
    if isinstance(overrides, str):
        overrides = [overrides]
    if not isinstance(overrides, (list, tuple)) or not all(isinstance(a, str) for a in overrides):
        raise ConfigError("expected key.path=VALUE strings", "--set")
    if isinstance(path, dict):
        data, marks, name, base, path = copy.deepcopy(path), Marks(), "<config>", None, None
    elif isinstance(path, (str, os.PathLike)):
        path = Path(path)
        data, marks = read_yaml_mapping(path)
        name, base = str(path), path.parent
    else:
        raise ConfigError(f"expected a config file name or a mapping (got {type(path).__name__})")
    for a in overrides:
        apply_override(data, a, marks)
    return load_data(data, name, marks, base, path)
