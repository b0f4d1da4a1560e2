"""Results folders written atomically and never over a user's files, and provenance.

A command writes everything into a temporary sibling folder, then renames it
into place, so that an interrupted or failed run never leaves a half-written
results folder. Every results folder holds the marker :data:`MARKER`; an
existing path is replaced only when it carries it (or is an empty folder).

A temporary folder belongs to a live run for as long as that run holds the lock on its sibling
``NAME.lock`` (``flock``, released by the kernel when the process ends, whatever ends it): the
clean-up of folders that interrupted runs left (:func:`sweep_stale`) removes only unlocked ones, so
a run that takes longer than any age limit keeps its folder. Replacing a results folder carries the
user's files of the old one over with Ctrl-C and SIGTERM held until it is done; what a killed run
left half-carried (``.NAME.old-PID``) the next run into the same folder carries over or puts back
(:func:`recover`).
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import glob
import importlib.metadata
import json
import os
import platform
import shutil
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import scipy
import yaml

from nanotune import __version__
from nanotune.errors import ConfigError
from nanotune.interrupts import deferred
from nanotune.io.locks import is_locked, lock_file, locked_temp_folder


def to_jsonable(obj):
    """Convert numpy scalars/arrays (and tuples) into JSON-serialisable Python objects."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fiub" and (obj.dtype.kind != "f" or np.all(np.isfinite(obj))):
            return obj.tolist()  # plain numbers already: no walk over each (an excitation's 10^6 lines)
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

    Examples
    --------
    >>> csv_cell("=1+2")  # a cell a spreadsheet would run as a formula is quoted as text
    "'=1+2"
    """
    if not isinstance(value, str) or not value.startswith(FORMULA_START):
        return value
    try:
        float(value)
        return value
    except ValueError:
        return "'" + value


def write_numbers_csv(path: Path, header: list, columns: list, fmt: str = ".12g") -> None:
    """Write columns of numbers as a CSV: the header (cells through :func:`csv_cell`), then one row per sample.

    Numbers need no quoting nor formula escape: the rows are formatted a block at a time (2 million
    rows in about 1.5 s, against 10 s through :func:`write_csv`).

    Parameters
    ----------
    path : pathlib.Path
        Destination.
    header : list of str
        Column names.
    columns : list of numpy.ndarray
        One array per column, all of one length.
    fmt : str
        Format of each number (``format`` spec), e.g. ``.12g`` or ``.8e``.
    """
    cols = [np.asarray(c, dtype=float) for c in columns]
    line = ",".join("{:" + fmt + "}" for _ in cols) + "\n"
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerow([csv_cell(str(h)) for h in header])
        step = 100_000
        for i in range(0, cols[0].size if cols else 0, step):
            fh.write("".join(map(line.format, *(c[i:i + step].tolist() for c in cols))))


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


def write_json(path: Path, obj, indent: int | None = 2) -> None:
    """Write ``obj`` as indented JSON (non-finite floats become ``null``).

    ``indent=None`` writes it on one line, through the json module's C encoder (the indented one is
    Python's own: 5 s for an excitation's 2.7 million numbers, against about 1 s).
    """
    path.write_text(json.dumps(to_jsonable(obj), indent=indent) + "\n", encoding="utf-8")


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
#: a temporary folder without a lock file (a nanotune before the locks, or one where ``flock`` is missing)
#: is taken as left behind after this long, s
STALE_S = 3600.0


#: in a folder of the user's that nanotune writes single files into (``excite --out``): the files it wrote
#: there and their SHA-256, so that it replaces only those, unchanged since
FILES_MARKER = ".nanotune-files"


def _sha256(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def owns(path: Path) -> bool:
    """Whether nanotune wrote ``path`` into its folder, and nobody changed it since (:data:`FILES_MARKER`)."""
    path = Path(path)
    try:
        doc = json.loads((path.parent / FILES_MARKER).read_text(encoding="utf-8"))
        want = doc["files"][path.name]
        return path.is_file() and not path.is_symlink() and _sha256(path) == want
    except (OSError, ValueError, KeyError, TypeError):
        return False


def record_files(folder: Path, names: list[str]) -> None:
    """Add files nanotune just wrote into ``folder`` to its :data:`FILES_MARKER`, with their SHA-256."""
    folder = Path(folder)
    try:
        doc = json.loads((folder / FILES_MARKER).read_text(encoding="utf-8"))
        files = doc["files"] if isinstance(doc.get("files"), dict) else {}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        files = {}
    files.update({n: _sha256(folder / n) for n in names})
    tmp = folder / f"{FILES_MARKER}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps({"nanotune": __version__, "files": files}, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, folder / FILES_MARKER)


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
    cwd = Path(os.path.realpath(Path.cwd()))
    real = Path(os.path.realpath(res))  # os.path: a symlink loop is a path like any other, not a RuntimeError
    if _is_within(cwd, real):
        raise ConfigError(f"{out} is the working directory or one of its parents: give a new folder", "--out")
    for p in protected:
        if _is_within(Path(os.path.realpath(p)), real):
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


def sweep_stale(parent: Path, older_than_s: float = STALE_S, marker: bool = True) -> None:
    """Remove the temporary folders that interrupted runs left in ``parent``.

    A folder whose lock no process holds is left behind; one without a lock file, only when older
    than ``older_than_s``. A folder whose lock is held belongs to a live run and stays, whatever its age.

    Parameters
    ----------
    parent : pathlib.Path
        The folder to clean.
    older_than_s : float
        Age in s after which an unlocked folder without a lock file is left behind.
    marker : bool
        Only folders holding :data:`MARKER` (results folders; a sweep's job folders have none).
    """
    now = time.time()
    for p in Path(parent).glob(".*.tmp-*"):
        try:
            if not p.is_dir() or (marker and not is_results_folder(p)):
                continue
            locked = is_locked(p)
            if locked is None and now - p.stat().st_mtime <= older_than_s or locked:
                continue
            shutil.rmtree(p, ignore_errors=True)
            with contextlib.suppress(OSError):
                lock_file(p).unlink()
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
    # a Ctrl-C or SIGTERM between the folder's creation and the block below would leave it behind:
    # they wait for the creation to end, and then stop the run inside the block that removes it
    with contextlib.ExitStack() as stack:
        with deferred((signal.SIGINT, signal.SIGTERM)) as pending:
            try:
                parent.mkdir(parents=True, exist_ok=True)
                recovered = recover(out)
                sweep_stale(parent)
                tmp = stack.enter_context(locked_temp_folder(parent, f".{out.name[:60]}.tmp-"))
            except OSError as exc:
                raise ConfigError(f"cannot create {out} ({exc.strerror or exc})", "--out") from None
            try:
                os.chmod(tmp, 0o777 & ~_umask())
                write_marker(tmp, command)
            except OSError as exc:
                shutil.rmtree(tmp, ignore_errors=True)
                raise ConfigError(f"cannot create {out} ({exc.strerror or exc})", "--out") from None
        try:
            if pending:
                raise KeyboardInterrupt
            yield tmp
            write_marker(tmp, command, _files(tmp))
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        # moving the results in and the user's files over: a Ctrl-C or SIGTERM waits until both are done
        with deferred((signal.SIGINT, signal.SIGTERM)) as late:
            kept = _replace(out, tmp)
    if notes is not None:
        if recovered:
            notes.append(f"note: recovered {len(recovered)} file(s) of yours that an interrupted run left aside in "
                         f"{out}: " + ", ".join(recovered[:5]) + (" ..." if len(recovered) > 5 else ""))
        if kept:
            notes.append(f"note: kept {len(kept)} file(s) in {out} that nanotune did not write: "
                         + ", ".join(kept[:5]) + (" ..." if len(kept) > 5 else ""))
    if late:
        raise KeyboardInterrupt


def _old_name(out: Path, pid: int) -> Path:
    return out.parent / f".{out.name[:60]}.old-{pid}"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # this process is not inside a replacement while it starts another
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # another user's live process
    return True


def recover(out: Path) -> list[str]:
    """Finish what a killed run left half-done in replacing ``out``: carry the user's files of ``.NAME.old-PID`` over.

    When ``out`` is missing (killed between its two renames) the old folder is put back as it was.
    A folder whose process still lives is another run's, and left alone.

    Parameters
    ----------
    out : pathlib.Path
        The results folder.

    Returns
    -------
    list of str
        The user's files carried over (their names in ``out``).
    """
    out = Path(os.path.abspath(out))
    kept: list[str] = []
    for old in sorted(out.parent.glob(f".{glob.escape(out.name[:60])}.old-*")):
        try:
            pid = int(old.name.rsplit("-", 1)[1])
        except ValueError:
            continue
        if not old.is_dir() or _alive(pid):
            continue
        if not out.exists():
            old.rename(out)
            continue
        moved, lost = _carry_over(old, out)
        kept += moved
        if not lost:
            shutil.rmtree(old, ignore_errors=True)
    return kept


def _replace(out: Path, tmp: Path) -> list[str]:
    """Move ``tmp`` into place of ``out``; carry the user's files of ``out`` over. Returns their new names."""
    old = None
    try:
        if out.exists():
            old = _old_name(out, os.getpid())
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
    kept, lost = _carry_over(old, out)
    if not lost:
        shutil.rmtree(old, ignore_errors=True)
    return kept


def _carry_over(old: Path, out: Path) -> tuple[list[str], bool]:
    """Move the files of ``old`` that its marker does not list as nanotune's into ``out``; their names, and any lost."""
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
    return kept, lost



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
