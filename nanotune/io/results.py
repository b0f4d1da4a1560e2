"""Results folders written atomically and never over a user's files, and provenance.

A command writes everything into a temporary sibling folder, then renames it
into place, so that an interrupted or failed run never leaves a half-written
results folder. Every results folder holds the marker :data:`MARKER`; an
existing path is replaced only when it carries it (or is an empty folder).
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import importlib.metadata
import json
import os
import platform
import shutil
import signal
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import scipy
import yaml

from nanotune import __version__
from nanotune.errors import ConfigError
from nanotune.interrupts import deferred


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


#: a spreadsheet reads a text cell that starts with one of these as a formula (OWASP, CSV injection)
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def csv_cell(value):
    """A CSV cell that no spreadsheet runs: a text starting like a formula gets a leading ``'`` (OWASP).

    Numbers, and texts that are numbers (``-1.5e-9``), are left as they are, so that scripts
    reading the CSV still see them; every other cell is text data.
    """
    if not isinstance(value, str) or not value.startswith(FORMULA_START):
        return value
    try:
        float(value)
        return value
    except ValueError:
        return "'" + value


def write_csv(path: Path, header: list, rows) -> None:
    """Write a CSV file (header, then rows), every cell through :func:`csv_cell`."""
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([csv_cell(str(h)) for h in header])
        for row in rows:
            w.writerow([csv_cell(v) for v in row])


def path_component(name: str) -> str:
    """A folder or file name from a controller or source name.

    Config names are checked (no separator, NUL or control character); a leading dot becomes ``_``
    so that the result is never hidden, ``.`` or ``..``.
    """
    out = name.strip()
    return "_" + out[1:] if out.startswith(".") else out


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


MARKER = ".nanotune-results"
STALE_S = 3600.0


def is_results_folder(path: Path) -> bool:
    """Whether ``path`` is a folder nanotune created: it holds the marker file :data:`MARKER`.

    Only the marker counts: a user's folder that happens to hold a ``provenance.json`` naming
    nanotune (copied from a run, say) is the user's.
    """
    return (Path(path) / MARKER).is_file()


def marker_files(path: Path) -> set[str] | None:
    """The files (relative POSIX paths) the marker of a results folder lists as nanotune's.

    ``None`` for a marker of an earlier nanotune that lists none (or an unreadable one).
    """
    try:
        doc = json.loads((Path(path) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = doc.get("files") if isinstance(doc, dict) else None
    return {str(f) for f in files} if isinstance(files, list) else None


def _files(folder: Path) -> list[str]:
    """Every file below ``folder`` (relative POSIX paths), the marker excepted, sorted."""
    out = []
    for p in sorted(Path(folder).rglob("*")):
        if p.is_file() or p.is_symlink():
            rel = p.relative_to(folder).as_posix()
            if rel != MARKER:
                out.append(rel)
    return out


def _is_within(child: Path, parent: Path) -> bool:
    try:
        child.relative_to(parent)
        return True
    except ValueError:
        return False


def check_replaceable(out: Path, protected: tuple = ()) -> None:
    """Refuse a results path nanotune must not replace.

    A path may be written when it does not exist, is an empty folder, or is a
    results folder nanotune created (:data:`MARKER`). Never: a file, a folder
    with anything else in it, the working directory or one of its ancestors, or
    a folder holding one of the ``protected`` paths (the config).

    Parameters
    ----------
    out : pathlib.Path
        The results folder.
    protected : tuple of pathlib.Path
        Paths that must stay untouched (inputs of the run).

    Raises
    ------
    ConfigError
        Naming ``--out`` and why.
    """
    if not str(out).strip():
        raise ConfigError("expected a folder name (got an empty path)", "--out")
    res = Path(os.path.abspath(out))
    cwd = Path.cwd().resolve()
    real = res.resolve()
    if _is_within(cwd, real):
        raise ConfigError(f"{out} is the working directory or one of its parents: give a new folder", "--out")
    for p in protected:
        if _is_within(Path(p).resolve(), real):
            raise ConfigError(f"{out} holds the input {p}: give a new folder", "--out")
    if res.is_symlink() or (res.exists() and not res.is_dir()):
        raise ConfigError(f"{out} exists and is not a folder: nanotune replaces only results folders it created",
                          "--out")
    if res.is_dir() and not is_results_folder(res) and any(res.iterdir()):
        raise ConfigError(f"{out} is a folder nanotune did not create (no {MARKER} in it; a results folder of "
                          "a nanotune before 0.1 has none either): give a new or empty folder", "--out")


def _umask() -> int:
    old = os.umask(0o022)
    os.umask(old)
    return old


def sweep_stale(parent: Path, older_than_s: float = STALE_S) -> None:
    """Remove temporary results folders that an interrupted run left in ``parent`` (marker, older than an hour)."""
    now = time.time()
    for p in Path(parent).glob(".*.tmp-*"):
        try:
            if p.is_dir() and is_results_folder(p) and now - p.stat().st_mtime > older_than_s:
                shutil.rmtree(p, ignore_errors=True)
        except OSError:
            continue


def write_marker(folder: Path, command: str, files: list[str] | None = None) -> None:
    """The marker file that makes ``folder`` a nanotune results folder, listing the files nanotune wrote."""
    doc = {"command": command, "nanotune": __version__, "files": list(files or [])}
    (Path(folder) / MARKER).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


@contextlib.contextmanager
def results_folder(out: Path, command: str, protected: tuple = (), notes: list | None = None) -> Iterator[Path]:
    """Yield a temporary folder that replaces ``out`` when the block succeeds.

    ``out`` is checked first (:func:`check_replaceable`). The temporary folder
    is a sibling of ``out`` holding the marker, with the permissions of the
    umask; on any exception (Ctrl-C, SIGTERM turned into ``KeyboardInterrupt``
    or ``SystemExit`` by the CLI, a full disk) it is removed and ``out`` is left
    as it was. On success the marker lists every file the run wrote, and only the
    files the previous run's marker listed are replaced: a file the user added to
    the folder is moved into the new one (as ``NAME.yours`` if the run wrote one of
    the same name), with a line in ``notes``.

    Parameters
    ----------
    out : pathlib.Path
        Final results folder.
    command : str
        The nanotune command (written into the marker).
    protected : tuple of pathlib.Path
        Inputs the folder must not contain.
    notes : list, optional
        Receives one line about the user's files that were kept.

    Yields
    ------
    pathlib.Path
        Temporary folder to write into.

    Raises
    ------
    ConfigError
        A path that may not be replaced or cannot be created.
    """
    out = Path(out)
    check_replaceable(out, protected)
    parent = Path(os.path.abspath(out)).parent
    made: list[Path] = []
    # a Ctrl-C or SIGTERM between the folder's creation and the block below would leave it behind:
    # they wait for the creation to end, and then stop the run inside the block that removes it
    with deferred((signal.SIGINT, signal.SIGTERM)) as pending:
        try:
            parent.mkdir(parents=True, exist_ok=True)
            sweep_stale(parent)
            made.append(Path(tempfile.mkdtemp(prefix=f".{out.name[:60]}.tmp-", dir=parent)))
            os.chmod(made[0], 0o777 & ~_umask())
            write_marker(made[0], command)
        except OSError as exc:
            for d in made:
                shutil.rmtree(d, ignore_errors=True)
            raise ConfigError(f"cannot create {out} ({exc.strerror or exc})", "--out") from None
    tmp = made[0]
    try:
        if pending:
            raise KeyboardInterrupt
        yield tmp
        write_marker(tmp, command, _files(tmp))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    kept = _replace(out, tmp)
    if kept and notes is not None:
        notes.append(f"note: kept {len(kept)} file(s) in {out} that nanotune did not write: "
                     + ", ".join(kept[:5]) + (" ..." if len(kept) > 5 else ""))


def _replace(out: Path, tmp: Path) -> list[str]:
    """Move ``tmp`` into place of ``out``; carry the user's files of ``out`` over. Returns their new names."""
    old = None
    try:
        if out.exists():
            old = out.parent / f".{out.name[:60]}.old-{os.getpid()}"
            shutil.rmtree(old, ignore_errors=True)
            out.rename(old)
        tmp.rename(out)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and old.exists() and not out.exists():
            old.rename(out)
        raise ConfigError(f"cannot move the results into {out} ({exc.strerror or exc})", "--out") from None
    if old is None:
        return []
    ours = marker_files(old)
    kept, lost = [], False
    for rel in _files(old):
        if ours is not None and rel in ours:
            continue  # nanotune's own output of the previous run: replaced
        dst = out / rel
        if dst.exists() or dst.is_symlink():
            dst = dst.with_name(dst.name + ".yours")
        try:
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(old / rel, dst)
            kept.append(dst.relative_to(out).as_posix())
        except OSError:
            lost = True
    if not lost:
        shutil.rmtree(old, ignore_errors=True)
    return kept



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
    control_version = importlib.metadata.version("control")
    return {
        "nanotune": __version__,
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
