"""Files a config refers to, read into its data: PSD tables and recorded signals.

``noise[*].table: {file}`` gains ``points`` (``[[f_hz, psd], ...]``);
``noise[*].timeseries: {file, column, ...}`` gains ``samples`` and
``rate_hz`` (the PSD estimate itself belongs to :mod:`nanotune.noise`);
``noise[*].periodic: {from: encoder.json}`` gains ``harmonics_m``;
``plant: {kind: frd, file(s)}``, ``targets.measured_frf`` and ``fit.measurements[*]`` gain ``data`` (the
measured FRFs, read once here: an unreadable one is named with its key path);
``controllers.*: {kind: state_space, file: controller.json}`` gains the exported matrices,
``controllers.*: {kind: loop_shaping, file: blocks.yaml}`` its ``blocks`` (a YAML or JSON file with
``blocks: [...]``, as ``export`` writes them in ``controller.json``).
Relative paths are relative to the config's folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from nanotune.config.plant import measured_plant_kinds
from nanotune.config.yamlio import Marks, parse_yaml
from nanotune.errors import ConfigError, FitError
from nanotune.io.csv_tables import read_columns, read_psd_table
from nanotune.io.files import read_text
from nanotune.io.frf import read_frf

#: a measured plant needs at least this many points (in its file; the analysis band may hold fewer)
MIN_FRD_POINTS = 10


def _column(names: list[str], cols: list, key, file: str, what: str):
    if isinstance(key, int) and not isinstance(key, bool):
        if not 0 <= key < len(cols):
            raise ConfigError(f"{what} {key} out of range (the file has {len(cols)} columns)", file)
        return cols[key]
    if key not in names:
        raise ConfigError(f"no column {key!r} among the header's {len(names)} columns", file)
    return cols[names.index(key)]


def _path(base: Path, fname: str) -> Path:
    p = Path(fname)
    return p if p.is_absolute() else base / p


def _located(exc: ConfigError, marks: Marks, file: str, key: tuple) -> ConfigError:
    """A data-file error without a file of its own, placed at the config key that names the file."""
    if exc.file is not None:
        return exc
    _, line, col = marks.get(key)
    return ConfigError(exc.message, file, ".".join(map(str, key)), line, col)


def _timeseries(ts: dict, base: Path) -> None:
    p = _path(base, ts["file"])
    names, cols, _ = read_columns(p)
    ts["samples"] = _column(names, cols, ts.get("column", 1), str(p), "column")
    if ts.get("time_column") is not None:
        t = np.asarray(_column(names, cols, ts["time_column"], str(p), "time_column"), dtype=float)
        dt = np.diff(t)
        if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
            raise ConfigError("the time column must be strictly increasing and uniformly spaced", str(p))
        ts["rate_hz"] = float(1.0 / dt.mean())
    elif isinstance(ts.get("sample_rate_hz"), (int, float)):
        ts["rate_hz"] = ts["sample_rate_hz"]


def _periodic(per: dict, base: Path) -> None:
    p = _path(base, per["from"])
    try:
        doc = json.loads(read_text(p))
    except ValueError:
        raise ConfigError("not a JSON document (expected the encoder.json of nanotune encoder fit)", str(p)) from None
    key = "harmonics_after_m" if per.get("corrected", True) else "harmonics_before_m"
    amps = doc.get(key) if isinstance(doc, dict) else None
    if not isinstance(amps, list) or not amps:
        raise ConfigError(f"no {key} in it (an encoder fit without position_m has no corrected amplitudes, one of "
                          "less than a signal period none at all)", str(p))
    per["harmonics_m"] = amps


def _frd(plant: dict, base: Path, marks: Marks, file: str, at: tuple = ("plant",)) -> None:
    """A measurement's FRF files (a measured plant's, or ``targets.measured_frf``) into its ``data``."""
    if isinstance(plant.get("file"), str):
        names = [((*at, "file"), plant["file"])]
    else:
        names = [((*at, "files", i), f) for i, f in enumerate(plant.get("files") or []) if isinstance(f, str)]
    plant["data"] = [_frd_data(_path(base, fname), marks, file, key) for key, fname in names]


def _frd_data(p: Path, marks: Marks, file: str, key: tuple) -> dict:
    """One FRF file as a measurement's ``data`` entry; an unreadable file is named with the config key naming it."""
    try:
        frf = read_frf(p)
    except FitError as exc:
        raise _located(ConfigError(" ".join(str(exc).split())), marks, file, key) from None
    except ConfigError as exc:
        raise _located(exc, marks, file, key) from None
    if frf.f_hz.size < MIN_FRD_POINTS:
        raise ConfigError(f"{frf.f_hz.size} points: a measured FRF needs at least {MIN_FRD_POINTS}", str(p))
    return {"file": str(p), "f_hz": frf.f_hz.tolist(), "real": frf.H.real.tolist(), "imag": frf.H.imag.tolist(),
            "coherence": frf.coherence.tolist() if frf.coherence is not None else None,
            "std": frf.std.tolist() if frf.std is not None else None}


#: what a ``controller.json`` of ``nanotune export`` gives a ``state_space`` controller
_EXPORTED_KEYS = ("A", "B", "C", "D", "Bu", "Ts")


def _exported_controller(ctrl: dict, base: Path, marks: Marks, file: str, key: tuple) -> None:
    """A ``state_space`` controller's ``file`` (export's ``controller.json``) into its matrices."""
    given = [k for k in ("A", "B", "C", "D") if k in ctrl]
    if given:
        _, line, col = marks.get(key)
        raise ConfigError(f"give file or the matrices, not both (also given: {', '.join(given)})", file,
                          ".".join(map(str, key)), line, col)
    p = _path(base, ctrl["file"])
    try:
        doc = json.loads(read_text(p))
    except ValueError:
        doc = None
    except ConfigError as exc:
        raise _located(exc, marks, file, key) from None
    if not isinstance(doc, dict) or not all(k in doc for k in ("A", "B", "C", "D", "Ts")):
        raise ConfigError("not a controller.json of nanotune export (expected a JSON object with A, B, C, D and Ts)",
                          str(p))
    if doc.get("repetitive") is not None:
        raise ConfigError("its repetitive plug-in is not read back: give the base controller here and the plug-in "
                          "as a repetitive block of a pid, lead_lag or transfer_function", str(p))
    n = len(doc["A"]) if isinstance(doc["A"], list) else 0
    for k in _EXPORTED_KEYS:
        v = doc.get(k)
        if k in ("A", "B", "C", "D") and isinstance(v, list) and n == 0:
            v = []
        if v is not None:
            ctrl[k] = v


def _blocks_file(ctrl: dict, base: Path, marks: Marks, file: str, key: tuple) -> None:
    """A ``loop_shaping`` controller's ``file`` (YAML or JSON with ``blocks: [...]``) into its ``blocks``."""
    if "blocks" in ctrl:
        _, line, col = marks.get(key)
        raise ConfigError("give file or blocks, not both", file, ".".join(map(str, key)), line, col)
    p = _path(base, ctrl["file"])
    try:
        doc, _ = parse_yaml(read_text(p), str(p))  # JSON is YAML
    except ConfigError as exc:
        raise _located(exc, marks, file, key) from None
    blocks = doc.get("blocks") if isinstance(doc, dict) else None
    if not isinstance(blocks, list) or not blocks:
        raise ConfigError("expected a mapping with blocks: [...] (a list of {type: ..., ...}), as nanotune export "
                          "writes in controller.json", str(p))
    ctrl["blocks"] = blocks


def read_measurements(paths: list[str], base: Path, where: str) -> list[dict]:
    """FRF files named outside a config (``robust --frd``) as a measurement's ``data`` entries.

    Parameters
    ----------
    paths : list of str
        The files (relative to ``base``).
    base : pathlib.Path
        Their folder.
    where : str
        The option naming them, for messages.

    Returns
    -------
    list of dict
        ``{"file", "f_hz", "real", "imag", "coherence"}`` per file.
    """
    m = {"files": list(paths)}
    marks = Marks()
    try:
        _frd(m, base, marks, where, ())
    except ConfigError as exc:
        raise ConfigError(exc.message, exc.file if exc.file not in (None, where) else where) from None
    return m["data"]


def file_references(data: Any) -> list[tuple[Any, Any]]:
    """Every place a raw config mapping names a file: ``(container, key)`` with ``container[key]`` the name.

    The keys :func:`resolve_files` reads: ``plant.file(s)`` of a measured plant,
    ``targets.measured_frf`` (a name, a list, or ``{file(s)}``), ``controllers.*.file`` of a
    ``state_space`` or ``loop_shaping`` controller, ``fit.measurements[*].file`` and ``noise[*]``'s ``table.file``,
    ``timeseries.file`` and ``periodic.from``.

    Parameters
    ----------
    data : dict
        The raw mapping.

    Returns
    -------
    list of tuple
        ``(container, key)`` pairs whose value is a file name (a string).
    """
    out: list[tuple[Any, Any]] = []
    if not isinstance(data, dict):
        return out
    plant = data.get("plant")
    if isinstance(plant, dict) and plant.get("kind") in measured_plant_kinds():
        _files_of(plant, out)
    targets = data.get("targets")
    if isinstance(targets, dict):
        mf = targets.get("measured_frf")
        if isinstance(mf, list):
            _names(mf, range(len(mf)), out)
        elif isinstance(mf, dict):
            _files_of(mf, out)
        else:
            _names(targets, ["measured_frf"], out)
    ctrls = data.get("controllers")
    for c in (ctrls.values() if isinstance(ctrls, dict) else ()):
        if isinstance(c, dict) and c.get("kind") in ("state_space", "loop_shaping"):
            _names(c, ["file"], out)
    fit = data.get("fit")
    for m in (fit.get("measurements") or [] if isinstance(fit, dict) else []):
        _names(m, ["file"], out)
    for src in (data.get("noise") if isinstance(data.get("noise"), list) else []):
        if isinstance(src, dict):
            for part, key in (("table", "file"), ("timeseries", "file"), ("periodic", "from")):
                _names(src.get(part), [key], out)
    return out


def _names(container, keys, out: list) -> None:
    """Append ``(container, key)`` for each key whose value is a string."""
    for key in keys:
        if isinstance(container, (dict, list)) and _has(container, key) and isinstance(container[key], str):
            out.append((container, key))


def _files_of(m: dict, out: list) -> None:
    """A measurement's ``file`` and ``files``."""
    _names(m, ["file"], out)
    if isinstance(m.get("files"), list):
        _names(m["files"], range(len(m["files"])), out)


def _has(container, key) -> bool:
    if isinstance(container, dict):
        return key in container
    return isinstance(key, int) and 0 <= key < len(container)  # a list holds names at its indices only


def resolve_files(data: Any, base: Path, marks: Marks, file: str) -> None:
    """Read the PSD tables and recorded signals a config names into its data, in place.

    Parameters
    ----------
    data : dict
        The raw config mapping (modified).
    base : pathlib.Path
        Folder relative paths are resolved against.
    marks : Marks
        Key positions, for messages.
    file : str
        The config's name, for messages.

    Raises
    ------
    ConfigError
        An unreadable or malformed data file, named with the config key that refers to it.
    """
    if not isinstance(data, dict):
        return
    _measurement_files(data, base, marks, file)
    ctrls = data.get("controllers")
    for name, c in (ctrls.items() if isinstance(ctrls, dict) else ()):
        if isinstance(c, dict) and c.get("kind") == "state_space" and isinstance(c.get("file"), str):
            _exported_controller(c, base, marks, file, ("controllers", name, "file"))
        if isinstance(c, dict) and c.get("kind") == "loop_shaping" and isinstance(c.get("file"), str):
            _blocks_file(c, base, marks, file, ("controllers", name, "file"))
    _noise_files(data, base, marks, file)


def _measurement_files(data: dict, base: Path, marks: Marks, file: str) -> None:
    """The measured FRFs a config names (a measured plant's, ``targets.measured_frf``, ``fit.measurements``)."""
    plant = data.get("plant")
    if isinstance(plant, dict) and plant.get("kind") in measured_plant_kinds() and plant.get("data") is None:
        _frd(plant, base, marks, file)
    targets = data.get("targets")
    mf = targets.get("measured_frf") if isinstance(targets, dict) else None
    if isinstance(mf, (str, list)):
        mf = targets["measured_frf"] = {"file": mf} if isinstance(mf, str) else {"files": mf}
    if isinstance(mf, dict) and mf.get("data") is None:
        _frd(mf, base, marks, file, ("targets", "measured_frf"))
    fit = data.get("fit")
    for i, m in enumerate((fit.get("measurements") or []) if isinstance(fit, dict) else []):
        if isinstance(m, dict) and isinstance(m.get("file"), str) and m.get("data") is None:
            m["data"] = _frd_data(_path(base, m["file"]), marks, file, ("fit", "measurements", i, "file"))


def _noise_files(data: dict, base: Path, marks: Marks, file: str) -> None:
    """The PSD tables, recorded signals and encoder harmonics the noise sources name."""
    noise = data.get("noise")
    if not isinstance(noise, list):
        return
    for i, src in enumerate(noise):
        if not isinstance(src, dict):
            continue
        ts, tab, per = src.get("timeseries"), src.get("table"), src.get("periodic")
        try:
            if isinstance(per, dict) and isinstance(per.get("from"), str):
                key = ("noise", i, "periodic", "from")
                _periodic(per, base)
            if isinstance(ts, dict) and isinstance(ts.get("file"), str):
                key = ("noise", i, "timeseries", "file")
                _timeseries(ts, base)
            if isinstance(tab, dict) and isinstance(tab.get("file"), str):
                key = ("noise", i, "table", "file")
                tab["points"] = [list(x) for x in read_psd_table(_path(base, tab["file"]))]
        except ConfigError as exc:
            raise _located(exc, marks, file, key) from None
