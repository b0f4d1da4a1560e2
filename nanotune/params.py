"""One parameter set for everything that is tuned or fitted (lmfit's shape).

A :class:`Parameter` is ``name, value, vary, min, max`` and a scale: a
positive parameter is varied as its base-10 logarithm (weights and physical
values span decades), one whose ``min`` is zero or negative linearly, scaled
by ``max`` (``x = value / max``). A :class:`ParameterSet` maps the varied
parameters to the decision vector ``x`` of an optimiser and back.

Default bounds are defined here once, by kind of parameter
(:data:`DEFAULT_DECADES`): a value given without bounds may move that many
decades either side of its start.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from nanotune.errors import ConfigError

#: decades either side of the start for a parameter given without bounds, by kind:
#: ``weight`` (LQG+I and Kalman weights, 20 decades in all), ``parameter`` (controller
#: parameters and physical plant values in ``fit``)
DEFAULT_DECADES = {"weight": 4.0, "parameter": 2.0}
#: a varied parameter within this fraction of its decision variable's span from a bound ends at it
AT_BOUND_REL = 1e-6


@dataclass(frozen=True)
class Parameter:
    """A scalar that may be varied.

    Attributes
    ----------
    name : str
        Name or dotted path (``q[0]``, ``lead.T``, ``R_vca``).
    value : float
        Start (or fixed) value, in the parameter's unit.
    vary : bool
        Whether the optimiser varies it.
    min, max : float
        Bounds in the parameter's unit.
    log : bool
        Varied as ``log10(value)`` (positive bounds) or linearly as ``value / max``.
    """

    name: str
    value: float
    vary: bool
    min: float
    max: float
    log: bool = True

    def to_x(self, value: float) -> float:
        """Decision variable of a value (1)."""
        return float(np.log10(value)) if self.log else float(value) / self.max

    def from_x(self, x: float) -> float:
        """Value of a decision variable, in the parameter's unit."""
        return float(10.0 ** x) if self.log else float(x) * self.max

    def dvalue_dx(self, x: float) -> float:
        """Derivative of the value with respect to its decision variable (unit)."""
        return float(np.log(10.0) * 10.0 ** x) if self.log else float(self.max)


def make_parameter(name: str, value: float, vary: bool = True, min: float | None = None,
                   max: float | None = None, kind: str = "parameter", where: str | None = None) -> Parameter:
    """A :class:`Parameter` with the default bounds filled in.

    Parameters
    ----------
    name : str
        Name or path.
    value : float
        Start value.
    vary : bool
        Whether it is varied.
    min, max : float, optional
        Bounds; absent ones are :data:`DEFAULT_DECADES` of ``kind`` from the start
        (a parameter with ``min <= 0`` is linear and needs ``max``).
    kind : str
        ``weight`` or ``parameter`` (a key of :data:`DEFAULT_DECADES`).
    where : str, optional
        Key path for messages.

    Returns
    -------
    Parameter
        The parameter.

    Raises
    ------
    ConfigError
        Bounds that cannot hold the value, or a linear parameter without ``max``.

    Examples
    --------
    >>> make_parameter("k", 2.0)  # two decades either side by default, varied as log10
    Parameter(name='k', value=2.0, vary=True, min=0.02, max=200.0, log=True)
    """
    value = float(value)
    where = where or name
    if min is not None and min <= 0:
        if max is None or max <= 0:
            raise ConfigError("a parameter with min <= 0 is varied linearly and needs a positive max", None, where)
        return Parameter(name, value, vary, float(min), float(max), log=False)
    if value <= 0:
        raise ConfigError("a log-varied parameter needs a positive value (or min: 0 and a max)", None, where)
    d = DEFAULT_DECADES[kind]
    lo = float(min) if min is not None else value * 10.0 ** -d
    hi = float(max) if max is not None else value * 10.0 ** d
    if not lo < hi:
        raise ConfigError(f"min must be below max (got min={lo:g}, max={hi:g})", None, where)
    return Parameter(name, value, vary, lo, hi, log=True)


@dataclass(frozen=True)
class ParameterSet:
    """Named parameters and the decision vector of their varied ones.

    Attributes
    ----------
    parameters : tuple of Parameter
        Every parameter, fixed ones included, in order.
    """

    parameters: tuple

    @classmethod
    def of(cls, params: Iterable[Parameter]) -> ParameterSet:
        """A set from parameters (order kept)."""
        return cls(tuple(params))

    @property
    def all_names(self) -> tuple:
        """Names of every parameter."""
        return tuple(p.name for p in self.parameters)

    @property
    def varied(self) -> tuple:
        """The varied parameters."""
        return tuple(p for p in self.parameters if p.vary)

    @property
    def names(self) -> tuple:
        """Names of the varied parameters (the entries of ``x``)."""
        return tuple(p.name for p in self.varied)

    @property
    def vary(self) -> np.ndarray:
        """Boolean mask of the varied parameters among all."""
        return np.array([p.vary for p in self.parameters], dtype=bool)

    @property
    def start(self) -> np.ndarray:
        """Start values of the varied parameters."""
        return np.array([p.value for p in self.varied], dtype=float)

    @property
    def values_all(self) -> np.ndarray:
        """Start (or fixed) values of every parameter."""
        return np.array([p.value for p in self.parameters], dtype=float)

    @property
    def x0(self) -> np.ndarray:
        """Decision vector of the start, clipped into the bounds."""
        return np.clip(self.to_x(self.start), self.lower, self.upper)

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds of ``x``."""
        return np.array([p.to_x(p.min) for p in self.varied], dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds of ``x``."""
        return np.array([p.to_x(p.max) for p in self.varied], dtype=float)

    @property
    def log(self) -> np.ndarray:
        """Whether each varied parameter is log-varied."""
        return np.array([p.log for p in self.varied], dtype=bool)

    @property
    def scale(self) -> np.ndarray:
        """Scale of each varied parameter's linear decision variable (its ``max``; 1 for log ones)."""
        return np.array([1.0 if p.log else p.max for p in self.varied], dtype=float)

    def to_x(self, values: np.ndarray) -> np.ndarray:
        """Decision vector of values of the varied parameters (vectorised)."""
        v = np.asarray(values, dtype=float)
        log = self.log
        return np.where(log, np.log10(np.where(log, v, 1.0)), v / self.scale)

    def from_x(self, x: np.ndarray) -> np.ndarray:
        """Values of the varied parameters for a decision vector (vectorised: one power for all).

        Clipped into ``[min, max]``: ``10^(log10 0.3)`` is ``0.29999999999999993``, and a value written out
        must lie within the bounds it is read back with.

        Examples
        --------
        >>> ps = ParameterSet((make_parameter("k", 2.0), make_parameter("T", 1e-3, min=0.0, max=1e-2)))
        >>> ps.from_x(ps.x0).tolist()  # log10 of k, T scaled by its max
        [2.0, 0.001]
        """
        x = np.asarray(x, dtype=float)
        v = np.where(self.log, 10.0 ** x, x * self.scale)
        varied = self.varied
        return np.clip(v, [p.min for p in varied], [p.max for p in varied])

    def values(self, x: np.ndarray) -> dict:
        """``{name: value}`` of the varied parameters for a decision vector."""
        return dict(zip(self.names, (float(v) for v in self.from_x(x)), strict=True))

    def full(self, x: np.ndarray) -> np.ndarray:
        """Values of every parameter (fixed ones at their value) for a decision vector."""
        w = self.values_all
        w[self.vary] = self.from_x(x)
        return w

    def at_bound(self, x: np.ndarray, rel: float = AT_BOUND_REL) -> dict:
        """Which varied parameters end at a bound: within ``rel`` of their decision variable's span from it.

        The one rule of ``optimize`` (``optimize.json`` ``at_bound``) and ``fit`` (its ``at_bound`` flags).

        Parameters
        ----------
        x : numpy.ndarray
            Decision vector.
        rel : float
            Tolerance, a fraction of each parameter's span (in its decision variable: log10 or linear).

        Returns
        -------
        dict
            ``{name: "lower" | "upper" | None}`` per varied parameter.

        Examples
        --------
        >>> ps = ParameterSet((make_parameter("k", 2.0), make_parameter("T", 1e-3, min=0.0, max=1e-2)))
        >>> ps.at_bound(np.array([np.log10(200.0), 0.0]))  # k at its max (log10), T at its min (linear)
        {'k': 'upper', 'T': 'lower'}
        """
        lo, hi = self.lower, self.upper
        span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        out = {}
        for n, xi, a, b, d in zip(self.names, np.asarray(x, dtype=float), lo, hi, span, strict=True):
            out[n] = "lower" if np.isfinite(a) and xi - a <= rel * d else "upper" if np.isfinite(b) and b - xi <= rel * d \
                else None
        return out

    def dvalue_dx(self, x: np.ndarray) -> np.ndarray:
        """Derivative of each varied value with respect to its decision variable."""
        return np.array([p.dvalue_dx(v) for p, v in zip(self.varied, np.asarray(x, dtype=float), strict=True)])
