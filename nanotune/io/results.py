"""Results folders written atomically, and provenance.

A command writes everything into a temporary sibling folder, then renames it
into place (replacing an older folder of the same name), so that an
interrupted or failed run never leaves a half-written results folder.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import platform
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import yaml


def to_jsonable(obj):
    """Convert numpy scalars/arrays (and tuples) into JSON-serialisable Python objects."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, complex):
        return {"re": obj.real, "im": obj.imag}
    return obj


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as indented JSON (non-finite floats become ``null``)."""
    path.write_text(json.dumps(to_jsonable(obj), indent=2) + "\n", encoding="utf-8")


class _Dumper(yaml.SafeDumper):
    """Lists of numbers in flow style (``[1.0, 2.0]``), everything else in block style."""


def _repr_list_simple(dumper: yaml.SafeDumper, data: list):
    flat = bool(data) and all(isinstance(x, (int, float, bool)) or x is None for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat)


_Dumper.add_representer(list, _repr_list_simple)


def write_yaml(path: Path, data) -> None:
    """Write a mapping as YAML, keys in their given order, numeric lists in flow style."""
    path.write_text(yaml.dump(to_jsonable(data), Dumper=_Dumper, sort_keys=False, width=120), encoding="utf-8")


@contextlib.contextmanager
def atomic_folder(out: Path) -> Iterator[Path]:
    """Yield a temporary folder that replaces ``out`` when the block succeeds.

    Parameters
    ----------
    out : pathlib.Path
        Final results folder.

    Yields
    ------
    pathlib.Path
        Temporary folder to write into (same parent as ``out``).
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        shutil.rmtree(old, ignore_errors=True)
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def provenance(config_sha256: str, config_path: str | None, command: str) -> dict:
    """Versions and inputs of a run.

    Parameters
    ----------
    config_sha256 : str
        SHA-256 of the resolved config.
    config_path : str or None
        The config file.
    command : str
        The nanotune command.

    Returns
    -------
    dict
        ``nanotune``, ``python``, ``numpy``, ``scipy``, ``control`` versions,
        the config hash and path, the command and the UTC time.
    """
    import scipy

    import nanotune

    try:
        import control
        control_version = control.__version__
    except ImportError:  # pragma: no cover
        control_version = None
    return {
        "nanotune": nanotune.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "control": control_version,
        "platform": platform.platform(),
        "command": command,
        "config": config_path,
        "config_sha256": config_sha256,
        "time_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
