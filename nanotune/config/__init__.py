"""Configuration: YAML -> frozen, typed specs (pydantic v2), with file/line-aware errors."""

from nanotune.config.loader import load_config
from nanotune.config.schema import Config

__all__ = ["Config", "load_config"]
