"""YAML -> :class:`~nanotune.config.schema.Config`, with errors that name file, key path and line.

PyYAML's node marks give the line and column of every key; duplicate keys
are rejected; ``--set key.path=VALUE`` overrides are parsed as YAML and
validated exactly like the file. Every failure is a
:class:`~nanotune.errors.ConfigError` whose one-line form is
``FILE:LINE:COL: key.path: what was expected (got X)``.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ValidationError

from nanotune.config import schema
from nanotune.errors import ConfigError
from nanotune.io.tables import read_psd_table

SET_FILE = "--set"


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
    """

    config: schema.Config
    data: dict
    path: Path | None
    sha256: str


class _Marks:
    """Line/column of every key path, from the YAML node tree."""

    def __init__(self) -> None:
        self.pos: dict[tuple, tuple[str, int, int]] = {}

    def get(self, path: tuple) -> tuple[str | None, int | None, int | None]:
        p = tuple(path)
        while p:
            if p in self.pos:
                return self.pos[p]
            p = p[:-1]
        return (None, None, None)


def _construct(node: yaml.Node, loader: yaml.SafeLoader, file: str, marks: _Marks, path: tuple) -> Any:
    if isinstance(node, yaml.MappingNode):
        out: dict = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise ConfigError("keys must be plain names", file, ".".join(map(str, path)) or None,
                                  knode.start_mark.line + 1, knode.start_mark.column + 1)
            key = loader.construct_object(knode)
            key = str(key)
            kpath = path + (key,)
            if key in out:
                first = marks.pos.get(kpath)
                where = f" (first at line {first[1]})" if first else ""
                raise ConfigError(f"duplicate key{where}", file, ".".join(map(str, kpath)),
                                  knode.start_mark.line + 1, knode.start_mark.column + 1)
            marks.pos[kpath] = (file, knode.start_mark.line + 1, knode.start_mark.column + 1)
            out[key] = _construct(vnode, loader, file, marks, kpath)
        return out
    if isinstance(node, yaml.SequenceNode):
        items = []
        for i, item in enumerate(node.value):
            marks.pos[path + (i,)] = (file, item.start_mark.line + 1, item.start_mark.column + 1)
            items.append(_construct(item, loader, file, marks, path + (i,)))
        return items
    return loader.construct_object(node, deep=True)


def parse_yaml(text: str, file: str) -> tuple[Any, _Marks]:
    """Parse YAML text into plain data and key marks.

    Parameters
    ----------
    text : str
        YAML document.
    file : str
        Name used in error messages.

    Returns
    -------
    data : object
        The document.
    marks : _Marks
        Line and column of each key path.

    Raises
    ------
    ConfigError
        Malformed YAML, an empty document or duplicate keys.
    """
    marks = _Marks()
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise ConfigError("empty file: expected a YAML mapping", file, None, 1, 1)
        data = _construct(node, loader, file, marks, ())
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = exc.problem or exc.context or "malformed YAML"
        raise ConfigError(f"malformed YAML: {what}", file, None,
                          mark.line + 1 if mark else None, mark.column + 1 if mark else None) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML: {exc}", file) from None
    finally:
        loader.dispose()
    return data, marks


def _split_path(key: str) -> list:
    parts = []
    for p in key.split("."):
        if not p:
            raise ConfigError("empty component in key path", SET_FILE, key)
        parts.append(int(p) if re.fullmatch(r"-?\d+", p) else p)
    return parts


def apply_override(data: dict, assignment: str, marks: _Marks | None = None) -> None:
    """Apply one ``key.path=VALUE`` override in place (VALUE parsed as YAML).

    Parameters
    ----------
    data : dict
        The raw config mapping.
    assignment : str
        ``key.path=VALUE``.
    marks : _Marks, optional
        Marks to record the override's origin in.

    Raises
    ------
    ConfigError
        A malformed assignment or a path that does not lead anywhere.
    """
    if "=" not in assignment:
        raise ConfigError(f"expected key.path=VALUE (got {assignment!r})", SET_FILE)
    key, raw = assignment.split("=", 1)
    key = key.strip()
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise ConfigError(f"VALUE is not valid YAML ({exc})", SET_FILE, key) from None
    set_path(data, key, value, marks)


def set_path(data: dict, key: str, value: Any, marks: _Marks | None = None, origin: str = SET_FILE) -> None:
    """Set the value at a dotted key path in place, creating mappings on the way.

    Lists are indexed by position (``noise.0.white``) or, for lists of
    mappings with a ``name``, by name (``noise.current_sensor.white``).

    Parameters
    ----------
    data : dict
        The raw config mapping.
    key : str
        Dotted key path.
    value : object
        The new value (plain data).
    marks : _Marks, optional
        Marks to record the origin in.
    origin : str
        Name of the origin for error messages (``--set``, a sweep file, ...).

    Raises
    ------
    ConfigError
        A path that does not lead anywhere.
    """
    parts = _split_path(key)
    node: Any = data
    resolved: list = []
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if isinstance(p, str):
                idx = next((j for j, it in enumerate(node) if isinstance(it, dict) and it.get("name") == p), None)
                if idx is None:
                    names = [it.get("name") for it in node if isinstance(it, dict)]
                    raise ConfigError(f"no list entry named {p!r} (have: {', '.join(map(str, names))})",
                                      origin, ".".join(map(str, resolved + [p])))
                p = idx
            if not -len(node) <= p < len(node):
                raise ConfigError(f"index {p} out of range (list has {len(node)} entries)", origin,
                                  ".".join(map(str, resolved + [p])))
            p = p % len(node)
        elif isinstance(node, dict):
            if not last and p not in node:
                node[p] = {}
        else:
            raise ConfigError("cannot set a key inside a scalar value", origin, ".".join(map(str, resolved)))
        resolved.append(p)
        if last:
            node[p] = value
        else:
            node = node[p]
    if marks is not None:
        marks.pos[tuple(resolved)] = (origin, None, None)


def _expected_keys(model: type[BaseModel] | None) -> list[str]:
    return list(model.model_fields) if model is not None else []


def _model_at(loc: tuple, data: Any, root: type[BaseModel] = schema.Config) -> type[BaseModel] | None:
    """The spec class that validates the mapping at ``loc`` (for 'did you mean')."""
    import typing

    ann: Any = root
    node = data
    for part in loc:
        model = _resolve_model(ann, node)
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            node = None
        if model is not None:
            field = model.model_fields.get(part) if isinstance(part, str) else None
            if field is None:
                return None
            ann = field.annotation
            continue
        origin, args = typing.get_origin(ann), typing.get_args(ann)
        while origin is typing.Annotated:
            ann = args[0]
            origin, args = typing.get_origin(ann), typing.get_args(ann)
        if origin is dict:
            ann = args[1]
        elif origin is tuple and args:
            ann = args[0]
        elif origin in (typing.Union, __import__("types").UnionType):
            # Optional[...] or a plain union: take the container member
            cont = [a for a in args if typing.get_origin(a) in (tuple, dict, typing.Annotated)]
            if not cont:
                return None
            ann = typing.get_args(cont[0])[0] if typing.get_origin(cont[0]) is tuple else cont[0]
        else:
            return None
    return _resolve_model(ann, node)


def _resolve_model(annotation: Any, node: Any) -> Any:
    """The spec class an annotation stands for (picking a union member by ``kind``)."""
    import types
    import typing

    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return _resolve_model(args[0], node)
    if origin in (typing.Union, types.UnionType):
        models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        if isinstance(node, dict) and "kind" in node:
            for m in models:
                kind = m.model_fields.get("kind")
                if kind is not None and node["kind"] in typing.get_args(kind.annotation):
                    return m
        return models[0] if len(models) == 1 else None
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    return None


def _data_path(loc: tuple, data: Any) -> tuple:
    """Drop pydantic's union-tag and class-name components from an error location."""
    out = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and not part[:1].isupper() and \
                part not in ("function-after", "function-before") and "[" not in part and \
                all(part != str(v) for v in node.values() if isinstance(v, str)):
            out.append(part)
            node = None
        else:
            continue
    return tuple(out)


def _describe(err: dict, data: Any, path: tuple, root: type[BaseModel] = schema.Config) -> tuple[str, tuple]:
    t = err["type"]
    inp = err.get("input")
    got = f" (got {inp!r})" if not isinstance(inp, (dict, list)) else ""
    ctx = err.get("ctx") or {}
    if t == "missing":
        return "required key is missing", path
    if t == "extra_forbidden":
        parent = tuple(x for x in path[:-1])
        model = _model_at(parent, data, root)
        keys = _expected_keys(model)
        hint = difflib.get_close_matches(str(path[-1]), keys, n=1, cutoff=0.4)
        msg = "unknown key"
        if hint:
            msg += f" (did you mean {hint[0]!r}?)"
        elif keys:
            msg += f" (expected one of: {', '.join(keys)})"
        return msg, path
    if t == "union_tag_invalid":
        return f"unknown kind {ctx.get('tag')!r} (expected one of: {ctx.get('expected_tags')})", path + ("kind",)
    if t == "union_tag_not_found":
        return f"missing 'kind' (expected one of the kinds: {ctx.get('expected_tags', '')})".replace(" ()", ""), path
    if t in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return f"expected a value {err['msg'].replace('Input should be ', '')}{got}", path
    if t in ("too_short", "too_long"):
        n = len(inp) if isinstance(inp, (list, tuple, dict)) else "?"
        return f"{err['msg'].replace('Input should be', 'expected').replace('Value should have', 'expected')} (got {n})", path
    if t == "literal_error":
        return f"expected one of {ctx.get('expected')}{got}", path
    if t in ("float_parsing", "float_type", "int_parsing", "int_type", "int_from_float"):
        return f"expected a number{got}", path
    if t in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping{got}", path
    if t in ("tuple_type", "list_type"):
        return f"expected a list{got}", path
    if t in ("string_type",):
        return f"expected a string{got}", path
    if t in ("bool_parsing", "bool_type"):
        return f"expected true or false{got}", path
    if t == "value_error":
        msg = err["msg"].removeprefix("Value error, ")
        m = re.match(r"@([^@]*)@ (.*)", msg)
        if m:
            return m.group(2), tuple(_split_path(m.group(1)))
        return msg, path
    return f"{err['msg']}{got}", path


def validation_error(exc: ValidationError, data: Any, marks: _Marks, file: str,
                     root: type[BaseModel] = schema.Config) -> ConfigError:
    """Turn the most telling pydantic error into a :class:`ConfigError` with file, line and key path."""
    errs = exc.errors(include_url=False)
    # an unknown key usually explains a missing one beside it (a typo): report it first
    rank = {"extra_forbidden": 0, "union_tag_invalid": 1, "union_tag_not_found": 1, "missing": 3}
    err = min(errs, key=lambda e: rank.get(e["type"], 2))
    path = _data_path(tuple(err["loc"]), data)
    msg, path = _describe(err, data, path, root)
    f, line, col = marks.get(path)
    key = ".".join(map(str, path)) or None
    more = f" [+{len(errs) - 1} more]" if len(errs) > 1 else ""
    return ConfigError(msg + more, f or file, key, line, col)


def _column(names: list[str], cols: list, key, file: str, what: str):
    if isinstance(key, int) and not isinstance(key, bool):
        if not 0 <= key < len(cols):
            raise ConfigError(f"{what} {key} out of range (the file has {len(cols)} columns)", file)
        return cols[key]
    if key not in names:
        raise ConfigError(f"no column {key!r} (columns: {', '.join(names)})", file)
    return cols[names.index(key)]


def _resolve_timeseries(src: dict, i: int, base: Path, marks: _Marks, file: str) -> None:
    from nanotune.io.tables import read_columns
    from nanotune.noise.psd import welch

    ts = src["timeseries"]
    fname = ts.get("file")
    if not isinstance(fname, str):
        return
    p = Path(fname)
    if not p.is_absolute():
        p = base / p
    try:
        names, cols, _ = read_columns(p)
        x = np.asarray(_column(names, cols, ts.get("column", 1), str(p), "column"), dtype=float)
        if ts.get("time_column") is not None:
            t = np.asarray(_column(names, cols, ts["time_column"], str(p), "time_column"), dtype=float)
            dt = np.diff(t)
            if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
                raise ConfigError("the time column must be strictly increasing and uniformly spaced", str(p))
            fs = 1.0 / dt.mean()
        else:
            fs = float(ts["sample_rate_hz"])
    except ConfigError as exc:
        if exc.file is None:
            _, line, col = marks.get(("noise", i, "timeseries", "file"))
            raise ConfigError(exc.message, file, f"noise.{i}.timeseries.file", line, col) from None
        raise
    f, P = welch(x, fs, ts.get("nperseg"), ts.get("detrend", "constant"))
    ts["points"] = [[float(a), float(b)] for a, b in zip(f, P)]


def _resolve_tables(data: Any, base: Path, marks: _Marks, file: str) -> None:
    noise = data.get("noise") if isinstance(data, dict) else None
    if not isinstance(noise, list):
        return
    for i, src in enumerate(noise):
        if isinstance(src, dict) and isinstance(src.get("timeseries"), dict) and "file" in src["timeseries"]:
            _resolve_timeseries(src, i, base, marks, file)
        if isinstance(src, dict) and isinstance(src.get("table"), dict) and "file" in src["table"]:
            fname = src["table"]["file"]
            if not isinstance(fname, str):
                continue
            p = Path(fname)
            if not p.is_absolute():
                p = base / p
            try:
                pts = read_psd_table(p)
            except ConfigError as exc:
                if exc.file is None:
                    _, line, col = marks.get(("noise", i, "table", "file"))
                    raise ConfigError(exc.message, file, f"noise.{i}.table.file", line, col) from None
                raise
            src["table"]["points"] = [list(x) for x in pts]


def portable_data(loaded: LoadedConfig) -> dict:
    """The resolved mapping with PSD table files inlined, loadable from any folder.

    Parameters
    ----------
    loaded : LoadedConfig
        A validated config.

    Returns
    -------
    dict
        A copy of ``loaded.data`` whose ``noise[*].table`` entries hold the
        points read from their files.
    """
    data = copy.deepcopy(loaded.data)
    for i, src in enumerate(data.get("noise") or []):
        if isinstance(src, dict) and isinstance(src.get("table"), dict):
            pts = loaded.config.noise[i].table_points()
            src["table"] = [list(p) for p in pts]
            note = f"table inlined from {loaded.config.noise[i].table.file}"
            src["description"] = f"{src['description']} ({note})" if src.get("description") else note
        elif isinstance(src, dict) and isinstance(src.get("timeseries"), dict):
            ts = loaded.config.noise[i].timeseries
            pts = [list(p) for p in ts.points if p[1] > 0]
            del src["timeseries"]
            src["table"] = pts
            note = f"Welch PSD of {ts.file} inlined"
            src["description"] = f"{src['description']} ({note})" if src.get("description") else note
    return data


def canonical_sha256(data: Any) -> str:
    """SHA-256 of a mapping's canonical YAML dump (sorted keys; numpy scalars as plain numbers)."""
    from nanotune.io.results import to_jsonable

    return hashlib.sha256(yaml.safe_dump(to_jsonable(data), sort_keys=True).encode()).hexdigest()


def load_data(data: dict, file: str = "<config>", marks: _Marks | None = None,
              base: Path | None = None, path: Path | None = None) -> LoadedConfig:
    """Validate an already parsed config mapping.

    Parameters
    ----------
    data : dict
        Raw mapping (modified: table files are read into ``points``).
    file : str
        Name for error messages.
    marks : _Marks, optional
        Key positions.
    base : pathlib.Path, optional
        Folder relative paths are resolved against.
    path : pathlib.Path, optional
        The config file.

    Returns
    -------
    LoadedConfig
        The validated config.
    """
    marks = marks or _Marks()
    if not isinstance(data, dict):
        raise ConfigError(f"expected a YAML mapping at the top level (got {type(data).__name__})", file, None, 1, 1)
    resolved = copy.deepcopy(data)
    _resolve_tables(data, base or Path.cwd(), marks, file)
    try:
        cfg = schema.Config.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, data, marks, file) from None
    except schema.PathError as exc:  # pragma: no cover - pydantic wraps these
        f, line, col = marks.get(tuple(_split_path(exc.path)))
        raise ConfigError(exc.message, f or file, exc.path, line, col) from None
    return LoadedConfig(cfg, resolved, path, canonical_sha256(resolved))


def read_yaml_mapping(path: Path) -> tuple[dict, _Marks]:
    """Read a YAML file whose top level is a mapping, with key marks.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    data : dict
        The mapping.
    marks : _Marks
        Line and column of each key path.

    Raises
    ------
    ConfigError
        Missing, unreadable, empty or malformed file, or a top level that is not a mapping.
    """
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the file ({exc.__class__.__name__}: {exc})", file) from None
    if not text.strip():
        raise ConfigError("empty file: expected a YAML mapping", file, None, 1, 1)
    data, marks = parse_yaml(text, file)
    if not isinstance(data, dict):
        raise ConfigError(f"expected a YAML mapping at the top level (got {type(data).__name__})", file, None, 1, 1)
    return data, marks


def load_config(path: str | Path, overrides: tuple[str, ...] | list[str] = ()) -> LoadedConfig:
    """Read, override and validate a config file.

    Parameters
    ----------
    path : str or pathlib.Path
        YAML config file.
    overrides : sequence of str
        ``key.path=VALUE`` assignments applied in order.

    Returns
    -------
    LoadedConfig
        The validated config.

    Raises
    ------
    ConfigError
        Unreadable or invalid input, with file, line and key path.
    """
    path = Path(path)
    file = str(path)
    data, marks = read_yaml_mapping(path)
    for a in overrides:
        apply_override(data, a, marks)
    return load_data(data, file, marks, path.parent, path)
