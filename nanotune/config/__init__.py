"""Configuration: YAML -> frozen, typed specs (pydantic v2), with file/line-aware errors.

``Config`` and ``load_config`` are imported on first use (PEP 562): the command-line options import
the value types of :mod:`nanotune.config.base` alone, and ``nanotune --help`` need not load the
whole schema and numpy.
"""

from __future__ import annotations

import importlib

_LAZY = {"Config": "nanotune.config.schema", "load_config": "nanotune.config.loader"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Config", "load_config"]
