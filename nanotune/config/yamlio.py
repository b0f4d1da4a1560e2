"""YAML documents read safely, with the line and column of every key.

- The YAML 1.2 core schema: ``true``/``false`` are the only booleans (no
  ``yes``/``no``/``on``/``off``), no sexagesimal numbers (``1:30`` is a
  string), ``1e-9`` is a number, no timestamps, no merge keys (``<<``).
- Control characters other than tab, newline and carriage return are refused
  with their line and column, written as they are or as an escape in a quoted string.
- Nesting deeper than :data:`MAX_DEPTH`, recursive aliases and documents whose
  aliases expand to more than :data:`MAX_VALUES` values ("billion laughs")
  are refused before anything is built from them.
- Duplicate keys are refused.

Every failure is a :class:`~nanotune.errors.ConfigError` with file, line and
column.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from nanotune.errors import ConfigError
from nanotune.io.files import MAX_CONFIG_BYTES, read_text

MAX_DEPTH = 64
MAX_VALUES = 1_000_000


class CoreLoader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.2 core schema's implicit types."""


CoreLoader.yaml_implicit_resolvers = {}
for _tag, _regexp, _first in (
        ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
        ("tag:yaml.org,2002:int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", "-+0123456789"),
        ("tag:yaml.org,2002:float", r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                                    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$", "-+0123456789."),
        ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""])):
    CoreLoader.add_implicit_resolver(_tag, re.compile(_regexp), list(_first))


#: an integer literal with more digits than this is no number of any config (floats end near 1e308)
MAX_INT_DIGITS = 309


def _core_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    v = loader.construct_scalar(node)
    if len(v.lstrip("+-")) > MAX_INT_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f"an integer of {len(v.lstrip('+-')):,} digits: too large for any number "
                        f"(at most {MAX_INT_DIGITS} digits)", node.start_mark)
    if v.startswith("0o"):
        return int(v[2:], 8)
    return int(v, 16) if v.startswith("0x") else int(v, 10)


CoreLoader.add_constructor("tag:yaml.org,2002:int", _core_int)


class Marks:
    """Line/column of every key path, from the YAML node tree."""

    def __init__(self) -> None:
        self.pos: dict[tuple, tuple[str, int | None, int | None]] = {}

    def get(self, path: tuple) -> tuple[str | None, int | None, int | None]:
        """``(file, line, column)`` of a key path or its nearest ancestor (``None`` where unknown)."""
        p = tuple(path)
        while p:
            if p in self.pos:
                return self.pos[p]
            p = p[:-1]
        return (None, None, None)

    def shifted(self, prefix: str) -> Marks:
        """The marks below ``prefix`` with that prefix removed (for a sub-document)."""
        out = Marks()
        for k, v in self.pos.items():
            if k and k[0] == prefix:
                out.pos[k[1:]] = v
        out.pos[()] = self.pos.get((prefix,), (None, None, None))
        return out


class _Builder:
    """Plain data from a node tree, counting values and refusing recursion."""

    def __init__(self, loader: yaml.SafeLoader, file: str, marks: Marks) -> None:
        self.loader, self.file, self.marks = loader, file, marks
        self.count = 0
        self.active: set[int] = set()

    def _error(self, msg: str, node: yaml.Node, path: tuple) -> ConfigError:
        return ConfigError(msg, self.file, ".".join(map(str, path)) or None, node.start_mark.line + 1,
                           node.start_mark.column + 1)

    def build(self, node: yaml.Node, path: tuple = ()) -> Any:
        self.count += 1
        if self.count > MAX_VALUES:
            raise self._error(f"the document expands to more than {MAX_VALUES:,} values (aliases?)", node, path)
        if len(path) > MAX_DEPTH:
            raise self._error(f"nested deeper than {MAX_DEPTH} levels", node, path)
        if isinstance(node, yaml.ScalarNode):
            value = self.loader.construct_object(node, deep=True)
            if isinstance(value, str) and (m := _CONTROL.search(value)):  # an escape: "\e[2J", "\x07"
                what = "a NUL" if m.group() == "\0" else f"control character U+{ord(m.group()):04X}"
                raise self._error(f"{what} (written as an escape) is not allowed in a string", node, path)
            return value
        if id(node) in self.active:
            raise self._error("a recursive alias (an anchor used inside itself)", node, path)
        self.active.add(id(node))
        try:
            return self._mapping(node, path) if isinstance(node, yaml.MappingNode) else self._sequence(node, path)
        finally:
            self.active.discard(id(node))

    def _sequence(self, node: yaml.SequenceNode, path: tuple) -> list:
        items = []
        for i, item in enumerate(node.value):
            self.marks.pos.setdefault(path + (i,), (self.file, item.start_mark.line + 1, item.start_mark.column + 1))
            items.append(self.build(item, path + (i,)))
        return items

    def _mapping(self, node: yaml.MappingNode, path: tuple) -> dict:
        out: dict = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise self._error("keys must be plain names", knode, path)
            key = str(self.build(knode, path))
            kpath = path + (key,)
            if key == "<<" and knode.tag.endswith(":str"):
                raise self._error("YAML merge keys (<<) are not supported: write the keys out", knode, path)
            if key in out:
                first = self.marks.pos.get(kpath)
                where = f" (first at line {first[1]})" if first else ""
                raise self._error(f"duplicate key{where}", knode, kpath)
            self.marks.pos[kpath] = (self.file, knode.start_mark.line + 1, knode.start_mark.column + 1)
            out[key] = self.build(vnode, kpath)
        return out


_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x84\x86-\x9f\ud800-\udfff\ufffe\uffff]")


def _check_characters(text: str, file: str) -> None:
    m = _CONTROL.search(text)
    if m:
        line = text.count("\n", 0, m.start()) + 1
        col = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
        raise ConfigError(f"control character U+{ord(m.group()):04X} is not allowed in a YAML file", file, None,
                          line, col)


def parse_yaml(text: str, file: str) -> tuple[Any, Marks]:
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
    marks : Marks
        Line and column of each key path.

    Raises
    ------
    ConfigError
        Malformed YAML, an empty document, control characters, excessive nesting or
        aliases, duplicate or merge keys.
    """
    _check_characters(text, file)
    marks = Marks()
    try:
        loader = CoreLoader(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML: {' '.join(str(exc).split())}", file) from None
    try:
        node = loader.get_single_node()
        if node is None:
            raise ConfigError("empty file: expected a YAML mapping", file, None, 1, 1)
        data = _Builder(loader, file, marks).build(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = (exc.problem or exc.context or "malformed YAML").replace("\n", " ")
        ours = isinstance(exc, yaml.constructor.ConstructorError) and what.startswith("an integer of")
        raise ConfigError(what if ours else f"malformed YAML: {what}", file, None,
                          mark.line + 1 if mark else None, mark.column + 1 if mark else None) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML: {' '.join(str(exc).split())}", file) from None
    except RecursionError:
        raise ConfigError(f"nested too deeply (more than {MAX_DEPTH} levels are not supported)", file) from None
    finally:
        loader.dispose()
    return data, marks


def parse_value(raw: str, origin: str, key: str) -> Any:
    """One YAML value (a ``--set`` right-hand side) with the same schema and limits as a file."""
    try:
        data, _ = parse_yaml(raw, origin)
    except ConfigError as exc:
        raise ConfigError(f"VALUE is not valid YAML ({exc.message})", origin, key) from None
    return data


def read_yaml_mapping(path: Path) -> tuple[dict, Marks]:
    """Read a YAML file whose top level is a mapping, with key marks.

    Parameters
    ----------
    path : pathlib.Path
        The file (a regular file of at most ``MAX_CONFIG_BYTES``).

    Returns
    -------
    data : dict
        The mapping.
    marks : Marks
        Line and column of each key path.

    Raises
    ------
    ConfigError
        Missing, unreadable, oversized, empty or malformed file, or a top level that is not a mapping.
    """
    file = str(path)
    text = read_text(path, MAX_CONFIG_BYTES, encoding="utf-8")
    if not text.strip():
        raise ConfigError("empty file: expected a YAML mapping", file, None, 1, 1)
    data, marks = parse_yaml(text, file)
    if not isinstance(data, dict):
        raise ConfigError(f"expected a YAML mapping at the top level (got {type(data).__name__})", file, None, 1, 1)
    return data, marks
