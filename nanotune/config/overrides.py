"""``--set key.path=VALUE`` overrides and dotted-path assignment (also used by sweeps).

VALUE is parsed as YAML with the same schema and limits as a config file. A
list is indexed by position (``noise.0.white``, no negative indices) or, for
lists of mappings with a ``name``, by name (``noise.current_sensor.white``).
Errors name the override itself: ``--set plant.m=abc: ...``.
"""

from __future__ import annotations

import re
from typing import Any

from nanotune.config.yamlio import Marks, parse_value
from nanotune.errors import ConfigError

SET_FILE = "--set"


def split_path(key: str, origin: str = SET_FILE) -> list:
    """Components of a dotted key path (digits are list indices)."""
    parts = []
    for p in key.split("."):
        if not p:
            raise ConfigError("empty component in key path", origin, key or None)
        if re.fullmatch(r"-\d+", p):
            raise ConfigError(f"negative list index {p} (give the position from 0, or the entry's name)", origin, key)
        parts.append(int(p) if re.fullmatch(r"\d+", p) else p)
    return parts


def apply_override(data: dict, assignment: str, marks: Marks | None = None) -> None:
    """Apply one ``key.path=VALUE`` override in place (VALUE parsed as YAML).

    Parameters
    ----------
    data : dict
        The raw config mapping.
    assignment : str
        ``key.path=VALUE``.
    marks : Marks, optional
        Marks to record the override's origin in.

    Raises
    ------
    ConfigError
        A malformed assignment or a path that does not lead anywhere.
    """
    origin = f"{SET_FILE} {assignment}"
    if "=" not in assignment:
        raise ConfigError("expected key.path=VALUE", origin)
    key, raw = assignment.split("=", 1)
    key = key.strip()
    value = parse_value(raw, origin, key) if raw.strip() else None
    set_path(data, key, value, marks, origin)


def set_path(data: dict, key: str, value: Any, marks: Marks | None = None, origin: str = SET_FILE) -> None:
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
    marks : Marks, optional
        Marks to record the origin in.
    origin : str
        Name of the origin for error messages (``--set``, a sweep file, ...).

    Raises
    ------
    ConfigError
        A path that does not lead anywhere.
    """
    parts = split_path(key, origin)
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
            if not p < len(node):
                raise ConfigError(f"index {p} out of range (list has {len(node)} entries)", origin,
                                  ".".join(map(str, resolved + [p])))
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
