"""Recorded signals for ``nanotune frf``: a CSV with a header, or a MATLAB ``.mat`` (v5/v7).

CSV: the table reader's conventions (:mod:`nanotune.io.csv_tables`); a column is named by its
header. ``.mat``: a variable by name, ``var`` (a vector), ``var:k`` (column ``k`` counted from 0, as
in Python) or MATLAB's own ``var(:,k)`` (column ``k`` counted from 1) of a 2-D variable, samples along
its longer axis; scipy reads v5 and v7 files (v7.3 is HDF5: save with ``-v7``). Only the variables
named are read, after their sizes in the file's headers are checked (at most
:data:`MAX_SIGNAL_SAMPLES` samples, :data:`MAX_MAT_VALUES` numbers per variable): a small file that
would decompress to gigabytes is refused before it is. The sample rate comes from ``--fs-hz`` or a
time column (``time_s`` in a CSV, or any vector given as ``--time``), which must be uniform.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from nanotune.errors import ConfigError
from nanotune.io.csv_tables import read_columns
from nanotune.io.files import MAX_DATA_BYTES

#: at most this many samples per signal
MAX_SIGNAL_SAMPLES = 20_000_000
#: at most this many numbers in a ``.mat`` variable that is read (a matrix of several signals)
MAX_MAT_VALUES = 4 * MAX_SIGNAL_SAMPLES

_MATLAB_COLUMN = re.compile(r"^(\w+)\(\s*:\s*,\s*(\d+)\s*\)$")


def _mat_ref(ref: str) -> tuple[str, str]:
    """``(variable, column)`` of ``var``, ``var:k`` (0-based) or ``var(:,k)`` (MATLAB, 1-based) as ``var:k-1``."""
    m = _MATLAB_COLUMN.match(ref.strip())
    if m:
        k = int(m.group(2))
        if k < 1:
            raise ConfigError(f"{ref!r}: MATLAB counts columns from 1", "--input")
        return m.group(1), str(k - 1)
    name, _, col = ref.partition(":")
    return name, col


def _mat_signal(data: dict, ref: str, file: str) -> np.ndarray:
    name, col = _mat_ref(ref)
    if name not in data:
        have = sum(not k.startswith("__") for k in data)
        raise ConfigError(f"no variable {name!r} among its {have} variables (names are case-sensitive; MATLAB's "
                          "whos -file lists them)", file)
    arr = np.asarray(data[name])
    if not np.issubdtype(arr.dtype, np.number):
        raise ConfigError(f"variable {name!r} is not numeric", file)
    arr = arr.astype(float)
    if arr.ndim == 2 and arr.shape[0] < arr.shape[1]:
        arr = arr.T
    if col:
        try:
            k = int(col)
        except ValueError:
            raise ConfigError(f"{ref!r}: expected var:k with a column number k", file) from None
        if arr.ndim != 2 or not 0 <= k < arr.shape[1]:
            raise ConfigError(f"{ref!r}: {name!r} has {arr.shape[1] if arr.ndim == 2 else 1} column(s)", file)
        return arr[:, k]
    if arr.ndim == 2 and arr.shape[1] == 1:
        return arr[:, 0]
    if arr.ndim != 1:
        raise ConfigError(f"{name!r} has shape {arr.shape}: name a column as {name}:k", file)
    return arr


def _read_mat(path: Path, names: list[str], time: str | None) -> tuple[dict, np.ndarray | None]:
    import scipy.io

    file = str(path)
    try:
        heads = {name: shape for name, shape, _ in scipy.io.whosmat(str(path))}
        time = time or ("time_s" if "time_s" in heads else None)  # as in a CSV: time_s when present
        wanted = sorted({_mat_ref(n)[0] for n in [*names, *([time] if time else [])]} & set(heads))
        for v in wanted:
            numel = int(np.prod(heads[v], dtype=np.int64)) if heads[v] else 0
            if numel > MAX_MAT_VALUES or max(heads[v] or (0,)) > MAX_SIGNAL_SAMPLES:
                raise ConfigError(f"variable {v!r} holds {numel:,} numbers (shape {heads[v]}): at most "
                                  f"{MAX_SIGNAL_SAMPLES:,} samples per signal; decimate or cut the record", file)
        data = scipy.io.loadmat(str(path), variable_names=wanted) if wanted else {}
    except ConfigError:
        raise
    except MemoryError:
        raise ConfigError("too large to read", file) from None
    except Exception as exc:  # noqa: BLE001 - scipy's MatReadError and the decoders' own errors: a corrupt file
        raise ConfigError(f"not a readable MATLAB v5/v7 file ({type(exc).__name__}; save v7.3 files with -v7)",
                          file) from None
    data.update({k: None for k in heads if k not in data})  # named in the file, not read: counted in messages
    return {n: _mat_signal(data, n, file) for n in names}, (_mat_signal(data, time, file) if time else None)


def _read_csv(path: Path, names: list[str], time: str | None) -> tuple[dict, np.ndarray | None]:
    file = str(path)
    cols_names, cols, _ = read_columns(path, min_rows=16, what="a signal record", max_rows=MAX_SIGNAL_SAMPLES)
    low = {c.strip().lower(): i for i, c in enumerate(cols_names)}
    sig = {}
    for n in names:
        if n.lower() not in low:
            raise ConfigError(f"no column {n!r} among the header's {len(cols_names)} columns (matched without case)",
                              file)
        sig[n] = np.asarray(cols[low[n.lower()]], dtype=float)
    tname = time or ("time_s" if "time_s" in low else None)
    if time and time.lower() not in low:
        raise ConfigError(f"no time column {time!r} among the header's {len(cols_names)} columns (matched without "
                          "case)", file)
    return sig, (np.asarray(cols[low[tname.lower()]], dtype=float) if tname else None)


def read_signals(path: Path, names: list[str], fs_hz: float | None = None, time: str | None = None) -> tuple[dict, float]:
    """Named signals of a CSV or ``.mat`` file and their sample rate.

    Parameters
    ----------
    path : pathlib.Path
        The file (``.mat`` by its suffix, else CSV).
    names : list of str
        Signals to read (CSV column names; ``.mat`` ``var`` or ``var:k``).
    fs_hz : float, optional
        Sample rate, Hz (else from the time column).
    time : str, optional
        The time column or variable (default ``time_s`` when present).

    Returns
    -------
    signals : dict
        Name -> samples.
    fs_hz : float
        Sample rate, Hz.

    Raises
    ------
    ConfigError
        A missing signal, NaN samples, unequal lengths, a non-uniform time base, no sample rate.
    """
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise ConfigError("a symbolic link that leads to no file (a loop, or a missing target)" if path.is_symlink()
                          else "no such file", file)
    if path.stat().st_size > MAX_DATA_BYTES * 8:
        raise ConfigError(f"larger than {MAX_DATA_BYTES * 8 // 2**20} MiB", file)
    sig, t = (_read_mat if path.suffix.lower() == ".mat" else _read_csv)(path, names, time)
    lengths = {len(v) for v in sig.values()}
    if len(lengths) != 1:
        raise ConfigError(f"the signals have different lengths ({sorted(lengths)})", file)
    for n, v in sig.items():
        if not np.all(np.isfinite(v)):
            k = int(np.argmax(~np.isfinite(v)))
            raise ConfigError(f"signal {n!r} has a NaN or infinite sample (sample {k})", file)
        if v.size < 16:
            raise ConfigError(f"signal {n!r} has {v.size} samples (at least 16)", file)
    if fs_hz is None:
        if t is None:
            raise ConfigError("no sample rate: give --fs-hz or a time_s column (variable)", file)
        dt = np.diff(t)
        if t.size != next(iter(lengths)) or not np.all(dt > 0) or np.ptp(dt) > 1e-6 * np.mean(dt):
            raise ConfigError("the time column must be strictly increasing and uniformly spaced (or give --fs-hz)",
                              file)
        fs_hz = float(1.0 / np.mean(dt))
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ConfigError(f"expected a positive sample rate (got {fs_hz})", "--fs-hz")
    return sig, float(fs_hz)


__all__ = ["MAX_SIGNAL_SAMPLES", "read_signals"]
