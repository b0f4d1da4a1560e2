"""pydantic validation errors as one-line :class:`~nanotune.errors.ConfigError` messages.

The most telling error is reported with its file, line and key path; missing
keys are named all at once (``plant: missing G, R_p``); an unknown key gets a
did-you-mean; a missing ``kind`` lists the kinds.
"""

from __future__ import annotations

import difflib
import re
import types
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from nanotune.config import schema
from nanotune.config.overrides import split_path
from nanotune.config.yamlio import Marks
from nanotune.errors import ConfigError


def _expected_keys(model: type[BaseModel] | None) -> list[str]:
    return list(model.model_fields) if model is not None else []


def _model_at(loc: tuple, data: Any, root: type[BaseModel] = schema.Config) -> type[BaseModel] | None:
    """The spec class that validates the mapping at ``loc`` (for 'did you mean')."""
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
        elif origin in (typing.Union, types.UnionType):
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


_SIMPLE = {
    ("float_parsing", "float_type", "int_parsing", "int_type"): "expected a number",
    ("int_from_float",): "expected a whole number",
    ("finite_number",): "expected a finite number",
    ("dict_type", "model_type", "model_attributes_type"): "expected a mapping",
    ("tuple_type", "list_type"): "expected a list",
    ("string_type",): "expected a string",
    ("bool_parsing", "bool_type"): "expected true or false",
}
_SIMPLE_BY_TYPE = {t: msg for types_, msg in _SIMPLE.items() for t in types_}


def _unknown_key(path: tuple, data: Any, root: type[BaseModel]) -> str:
    keys = _expected_keys(_model_at(tuple(path[:-1]), data, root))
    hint = difflib.get_close_matches(str(path[-1]), keys, n=1, cutoff=0.4)
    if hint:
        return f"unknown key (did you mean {hint[0]!r}?)"
    return f"unknown key (expected one of: {', '.join(keys)})" if keys else "unknown key"


def _kinds(ctx: dict) -> str:
    return ", ".join(re.findall(r"'([^']+)'", str(ctx.get("expected_tags", ""))))


def _value_error(err: dict, path: tuple) -> tuple[str, tuple]:
    msg = err["msg"].removeprefix("Value error, ")
    m = re.match(r"@(/?)([^@]*)@ (.*)", msg)
    if m:
        # "@/a.b@": a path from the document's root; "@a.b@": relative to the validated mapping
        rel = tuple(split_path(m.group(2)))
        return m.group(3), rel if m.group(1) else path + rel
    return msg, path


def _describe(err: dict, data: Any, path: tuple, root: type[BaseModel] = schema.Config) -> tuple[str, tuple]:
    t = err["type"]
    inp = err.get("input")
    got = f" (got {inp!r})" if not isinstance(inp, (dict, list)) else ""
    ctx = err.get("ctx") or {}
    if t in _SIMPLE_BY_TYPE:
        return _SIMPLE_BY_TYPE[t] + got, path
    if t == "missing":
        return f"missing {path[-1]}" if path else "required key is missing", path[:-1]
    if t == "extra_forbidden":
        return _unknown_key(path, data, root), path
    tag = str(ctx.get("discriminator", "'kind'")).strip("'\"")  # kind of a plant or controller, type of a block
    if t == "union_tag_invalid":
        return f"unknown {tag} {ctx.get('tag')!r} (expected one of: {_kinds(ctx)})", path + (tag,)
    if t == "union_tag_not_found":
        return f"missing {tag!r} (one of: {_kinds(ctx)})", path
    if t in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return f"expected a value {err['msg'].replace('Input should be ', '')}{got}", path
    if t in ("too_short", "too_long"):
        n = len(inp) if isinstance(inp, (list, tuple, dict)) else "?"
        return f"{err['msg'].replace('Input should be', 'expected').replace('Value should have', 'expected')} (got {n})", path
    if t == "literal_error":
        return f"expected one of {ctx.get('expected')}{got}", path
    if t == "value_error":
        return _value_error(err, path)
    return f"{err['msg']}{got}", path


def _error_path(err: dict, data: Any) -> tuple:
    """The data path of an error; a missing key is always the last component of its location."""
    loc = tuple(err["loc"])
    if err["type"] == "missing" and loc:
        return _data_path(loc[:-1], data) + (loc[-1],)
    return _data_path(loc, data)


def validation_error(exc: ValidationError, data: Any, marks: Marks, file: str,
                     root: type[BaseModel] = schema.Config) -> ConfigError:
    """Turn the most telling pydantic error into a :class:`ConfigError` with file, line and key path.

    Parameters
    ----------
    exc : pydantic.ValidationError
        The error.
    data : object
        The validated data (for key paths and did-you-mean).
    marks : Marks
        Key positions.
    file : str
        The file's name.
    root : type
        The spec class that validated ``data``.

    Returns
    -------
    ConfigError
        One line; every missing key of the same mapping is named at once.
    """
    errs = exc.errors(include_url=False)
    # an unknown key usually explains a missing one beside it (a typo): report it first
    rank = {"extra_forbidden": 0, "union_tag_invalid": 1, "union_tag_not_found": 1, "missing": 3}
    err = min(errs, key=lambda e: rank.get(e["type"], 2))
    path = _error_path(err, data)
    msg, where = _describe(err, data, path, root)
    if err["type"] == "missing":
        paths = [_error_path(e, data) for e in errs if e["type"] == "missing"]
        names = list(dict.fromkeys(str(p[-1]) for p in paths if p and p[:-1] == where))
        msg = "missing " + ", ".join(names)
    f, line, col = marks.get(where)
    key = ".".join(map(str, where)) or None
    shown = len(names) if err["type"] == "missing" else 1
    more = f" [+{len(errs) - shown} more]" if len(errs) > shown else ""
    return ConfigError(msg + more, f or file, key, line, col)
