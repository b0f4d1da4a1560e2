"""Tuning the named scalar parameters of any controller kind.

Every entry of a controller spec written as ``{value, vary, min, max}``
(:class:`~nanotune.config.schema.Param`) with ``vary: true`` is a decision
variable; plain numbers stay fixed. A parameter whose lower bound is
positive (or absent) is varied as its log10 (default bounds two decades
either side of the start); one with ``min: 0`` is varied linearly, scaled
by its ``max`` (which it then needs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.config.schema import Param, Spec
from nanotune.errors import ConfigError

DEFAULT_DECADES = 2.0


def find_params(spec, prefix: str = "") -> list[tuple[str, Param]]:
    """Dotted paths and values of the ``Param`` entries of a spec (nested specs included)."""
    out = []
    for name in type(spec).model_fields:
        v = getattr(spec, name)
        path = f"{prefix}{name}"
        if isinstance(v, Param):
            out.append((path, v))
        elif isinstance(v, Spec):
            out += find_params(v, path + ".")
    return out


@dataclass(frozen=True)
class GenericSpace:
    """The varied scalar parameters of a controller spec.

    Attributes
    ----------
    names : tuple of str
        Dotted paths of the varied parameters (e.g. ``k_i``, ``lead.T``).
    start : numpy.ndarray
        Start values.
    log : numpy.ndarray
        Whether each is varied as log10 (else linearly, scaled by ``scale``).
    scale : numpy.ndarray
        Linear scale of the linear ones.
    lower, upper : numpy.ndarray
        Bounds in decision-variable coordinates.
    """

    names: tuple
    start: np.ndarray
    log: np.ndarray
    scale: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def x0(self) -> np.ndarray:
        """Start in decision-variable coordinates."""
        return self.to_x(self.start)

    def to_x(self, values: np.ndarray) -> np.ndarray:
        """Decision variables of parameter values."""
        v = np.asarray(values, dtype=float)
        return np.where(self.log, np.log10(np.where(self.log, v, 1.0)), v / self.scale)

    def values(self, x: np.ndarray) -> dict:
        """Parameter values by path for decision variables ``x``."""
        x = np.asarray(x, dtype=float)
        v = np.where(self.log, 10.0 ** x, x * self.scale)
        return dict(zip(self.names, (float(a) for a in v)))


def generic_space(spec, where: str = "controller") -> GenericSpace:
    """Build the space of a controller spec's varied ``Param`` entries.

    Parameters
    ----------
    spec : Spec
        The controller spec.
    where : str
        Key path of the controller, for messages.

    Returns
    -------
    GenericSpace
        The space.

    Raises
    ------
    ConfigError
        No varied parameter, or a linear one without ``max``.
    """
    names, start, log, scale, lo, hi = [], [], [], [], [], []
    for path, p in find_params(spec):
        if not p.vary:
            continue
        v = p.value
        if p.min is not None and p.min <= 0:
            if p.max is None:
                raise ConfigError("a parameter with min <= 0 is varied linearly and needs a max", None,
                                  f"{where}.{path}")
            names.append(path)
            start.append(v)
            log.append(False)
            scale.append(p.max)
            lo.append(p.min / p.max)
            hi.append(1.0)
        else:
            if v <= 0:
                raise ConfigError("a log-varied parameter needs a positive value (or min: 0 and a max)", None,
                                  f"{where}.{path}")
            names.append(path)
            start.append(v)
            log.append(True)
            scale.append(1.0)
            lo.append(np.log10(p.min if p.min is not None else v * 10 ** -DEFAULT_DECADES))
            hi.append(np.log10(p.max if p.max is not None else v * 10 ** DEFAULT_DECADES))
    if not names:
        raise ConfigError("no parameter to tune: write the ones to vary as {value, vary: true, min, max}", None,
                          where)
    return GenericSpace(tuple(names), np.array(start), np.array(log), np.array(scale), np.array(lo), np.array(hi))


def with_values(spec, values: dict):
    """A copy of a spec with new values for the given ``Param`` paths (their shape kept)."""
    nested: dict = {}
    for path, v in values.items():
        head, _, rest = path.partition(".")
        nested.setdefault(head, {})
        if rest:
            nested[head][rest] = v
        else:
            nested[head] = v
    upd = {}
    for head, v in nested.items():
        cur = getattr(spec, head)
        if isinstance(v, dict):
            upd[head] = with_values(cur, v)
        else:
            upd[head] = cur.model_copy(update={"value": float(v)}) if isinstance(cur, Param) else float(v)
    return spec.model_copy(update=upd)
