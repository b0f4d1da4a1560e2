"""The sweep file: base config, command and its options, grid and/or cases, requirements.

::

    base: ../pechgraber2024.yaml          # relative to the sweep file
    command: budget                       # budget | optimize | fit | simulate | robust
    options: {controller: [lqg_i]}        # that command's options
    grid:                                 # Cartesian product of dotted key paths -> values
      plant.m: [0.04, 0.047, 0.055]
    cases:                                # and/or explicit cases (each combined with every grid point)
      - {plant.k: 4100.0}
      - {plant.k: 4500.0, plant.d: 9.5}
    require:                              # thresholds on the job's result JSON, by dotted path
      controllers.lqg_i.f3db_hz: {min: 650}
      controllers.lqg_i.rms_m.total: {max: 1.0e-9}
    best: {key: controllers.lqg_i.f3db_hz, goal: max}   # optional: the best job meeting every requirement
    gate: true                            # false: failed requirements select jobs but do not fail the sweep
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from nanotune.runs.commands import COMMANDS, SWEEPABLE


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Threshold(_Spec):
    """A requirement on a result value: ``min`` and/or ``max`` (``min <= max``)."""

    min: float | None = None
    max: float | None = None

    @model_validator(mode="after")
    def _some(self) -> Threshold:
        if self.min is None and self.max is None:
            raise ValueError("give min and/or max")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"min must not exceed max (got min={self.min}, max={self.max})")
        return self


class Best(_Spec):
    """Which job is best: the largest (or smallest) value at ``key`` among the jobs meeting every requirement."""

    key: str = Field(min_length=1)
    goal: Literal["max", "min"] = "max"


class SweepSpec(_Spec):
    """A whole sweep file."""

    base: str = Field(min_length=1)
    command: Literal[SWEEPABLE]  # the command table's commands that take a config
    options: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    cases: list[dict[str, Any]] = Field(default_factory=list)
    require: dict[str, Threshold] = Field(default_factory=dict)
    best: Best | None = None
    gate: bool = True
    retries: int = Field(2, ge=0, le=10)

    @model_validator(mode="after")
    def _check(self) -> SweepSpec:
        for k, v in self.grid.items():
            if not v:
                raise ValueError(f"grid entry {k!r} has no values")
        return self

    def parsed_options(self) -> BaseModel:
        """The options validated for the command."""
        return COMMANDS[self.command].options.model_validate(self.options)

    @property
    def result_file(self) -> str:
        """The main result document of the command's jobs."""
        return COMMANDS[self.command].result_file

    def job_count(self) -> int:
        """Number of jobs, computed without expanding the grid."""
        return math.prod(len(v) for v in self.grid.values()) * max(len(self.cases), 1)

    def combinations(self) -> list[dict[str, Any]]:
        """The jobs' overrides: the grid's Cartesian product, each combined with every case."""
        keys = list(self.grid)
        points = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*(self.grid[k] for k in keys))] or [{}]
        cases = self.cases or [{}]
        return [{**p, **c} for p in points for c in cases]


def require_problem(command: str, path: str, controllers: list[str]) -> str | None:
    """Why a requirement path cannot name a value of the command's result, or ``None`` if it can."""
    import difflib

    parts = path.split(".")
    keys = COMMANDS[command].result_keys
    if COMMANDS[command].per_controller:
        if len(parts) < 3 or parts[0] != "controllers":
            return "expected controllers.NAME.KEY"
        if parts[1] not in controllers:
            return f"unknown controller {parts[1]!r} (have: {', '.join(controllers)})"
        key = parts[2]
    else:
        key = parts[0]
    if key not in keys:
        hint = difflib.get_close_matches(key, keys, n=1, cutoff=0.5)
        return f"unknown result key {key!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
    return None


def best_job(rows: list[dict], best: Best | None) -> dict | None:
    """The best of the jobs that ran and met every requirement (``None`` without ``best`` or such a job).

    Parameters
    ----------
    rows : list of dict
        Summary rows; each carries the ``best`` key's value among its ``metrics``.
    best : Best or None
        The selection.

    Returns
    -------
    dict or None
        ``{"job", "key", "goal", "value", "overrides"}``.
    """
    if best is None:
        return None
    cand = [(r["metrics"].get(best.key), r) for r in rows if r.get("status") == "ok"]
    cand = [(v, r) for v, r in cand if isinstance(v, (int, float)) and math.isfinite(v)]
    if not cand:
        return None
    v, r = (max if best.goal == "max" else min)(cand, key=lambda c: c[0])
    return {"job": r["job"], "key": best.key, "goal": best.goal, "value": v, "overrides": r.get("overrides", {})}


def get_path(doc: Any, path: str) -> Any:
    """The value at a dotted path of a JSON document (``KeyError`` if absent)."""
    node = doc
    for part in path.split("."):
        if isinstance(node, list):
            node = node[int(part)]
        else:
            node = node[part]
    return node


__all__ = ["Best", "SweepSpec", "Threshold", "best_job", "get_path"]
