"""Tuning the named scalar parameters of any controller kind.

Every entry of a controller spec written as ``{value, vary, min, max}``
(:class:`~nanotune.config.schema.Param`) with ``vary: true`` is a decision
variable of a :class:`~nanotune.params.ParameterSet`; plain numbers stay
fixed. A parameter whose lower bound is positive (or absent) is varied as its
log10; one with ``min: 0`` is varied linearly, scaled by its ``max``.
"""

from __future__ import annotations

import numpy as np

from nanotune.config.schema import Param, Spec, param_value
from nanotune.errors import ConfigError
from nanotune.kinds import controller_kind
from nanotune.params import ParameterSet, make_parameter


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
        elif isinstance(v, tuple):  # a diagonal of weights (NAME.0, NAME.1, ...) or a list of blocks (NAME.0.KEY)
            for i, e in enumerate(v):
                if isinstance(e, Param):
                    out.append((f"{path}.{i}", e))
                elif isinstance(e, Spec):
                    out += find_params(e, f"{path}.{i}.")
    return out


def generic_space(spec, where: str = "controller") -> ParameterSet:
    """Build the parameter set of a controller spec's varied ``Param`` entries.

    Parameters
    ----------
    spec : Spec
        The controller spec.
    where : str
        Key path of the controller, for messages.

    Returns
    -------
    ParameterSet
        The varied parameters (default bounds: ``DEFAULT_DECADES["parameter"]``).

    Raises
    ------
    ConfigError
        No varied parameter, or a linear one without ``max``.
    """
    params = [make_parameter(path, p.value, True, p.min, p.max, "parameter", f"{where}.{path}")
              for path, p in find_params(spec) if p.vary]
    if not params:
        raise ConfigError("no parameter to tune: write the ones to vary as {value, vary: true, min, max}", None,
                          where)
    return ParameterSet(tuple(params))


#: default bounds of the rc_filter cost's W_T parameters when none is marked vary: a factor of 10 each way
RC_FILTER_RANGE = 10.0


def rc_filter_space(spec, where: str = "controller") -> ParameterSet:
    """The ``repetitive.w_t`` parameters the ``rc_filter`` cost (Eielsen eq. 24) varies.

    Those written as ``{value, vary: true, ...}``; when none is, ``k_t`` and ``cutoff_hz`` both,
    within a factor of :data:`RC_FILTER_RANGE` of their values. Other parameters stay fixed: the
    cost is defined for a given loop.

    Parameters
    ----------
    spec : Spec
        The controller spec (with ``repetitive``).
    where : str
        Key path of the controller, for messages.

    Returns
    -------
    ParameterSet
        The varied ``repetitive.w_t.*`` parameters.
    """
    rc = getattr(spec, "repetitive", None)
    if rc is None:
        raise ConfigError("targets.cost rc_filter tunes a repetitive controller's w_t: this controller has no "
                          "repetitive block", None, where)
    prefix = "repetitive.w_t."
    marked = [(path, p) for path, p in find_params(rc.w_t, prefix) if p.vary]
    if marked:
        params = [make_parameter(path, p.value, True, p.min, p.max, "parameter", f"{where}.{path}")
                  for path, p in marked]
    else:
        params = []
        for key in ("k_t", "cutoff_hz"):
            v = param_value(getattr(rc.w_t, key))
            params.append(make_parameter(prefix + key, v, True, v / RC_FILTER_RANGE, v * RC_FILTER_RANGE,
                                         "parameter", f"{where}.{prefix}{key}"))
    return ParameterSet(tuple(params))


def with_values(spec, values: dict):
    """A copy of a spec with new values for the given ``Param`` paths (their shape kept).

    A path is ``NAME`` (a parameter), ``NAME.KEY...`` (inside a nested spec), ``NAME.I`` (an entry of a
    diagonal) or ``NAME.I.KEY`` (a parameter of the ``I``-th spec of a list, a loop shape's block).
    """
    nested: dict = {}
    for path, v in values.items():
        head, _, rest = path.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = v
        else:
            nested[head] = v
    upd = {}
    for head, v in nested.items():
        cur = getattr(spec, head)
        if isinstance(cur, tuple) and isinstance(v, dict):
            per: dict = {}
            for rest, val in v.items():
                i, _, key = rest.partition(".")
                per.setdefault(int(i), {})[key] = val
            upd[head] = tuple(_entry(e, per[i]) if i in per else e for i, e in enumerate(cur))
        elif isinstance(v, dict):
            upd[head] = with_values(cur, v)
        else:
            upd[head] = _with_value(cur, v)
    return spec.model_copy(update=upd)


def _entry(e, v: dict):
    """An entry of a tuple with new values: a spec's parameters (``{KEY: value}``), or the entry itself (``{"": value}``)."""
    return with_values(e, v) if isinstance(e, Spec) and not isinstance(e, Param) else _with_value(e, v[""])


def _with_value(cur, v):
    """A parameter (or plain number) with a new value, its shape kept."""
    return cur.model_copy(update={"value": float(v)}) if isinstance(cur, Param) else float(v)


def exact_response_derivatives(spec, space: ParameterSet, x: np.ndarray, f_hz: np.ndarray, Ts: float | None,
                               n_inputs: int) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """``(dG_uy/dx_i, dG_ur/dx_i)`` of a single-loop controller whose kind gives its exact gradient.

    ``u = C e`` with ``e = r - y_0``: ``G_uy = [-C, 0, ...]`` and ``G_ur = C``, so both follow from
    ``dC/dv`` (:attr:`~nanotune.kinds.registry.ControllerKind.gradient`) times ``dv/dx``.

    Parameters
    ----------
    spec : Spec
        The controller spec (its start values; ``x`` is written in).
    space : ParameterSet
        The varied parameters.
    x : numpy.ndarray
        Decision vector.
    f_hz : numpy.ndarray
        Frequencies, Hz.
    Ts : float or None
        Sample time, s (``None``: continuous).
    n_inputs : int
        Columns of ``G_uy`` (the signals the loop offers).

    Returns
    -------
    list of tuple or None
        One pair per entry of ``x``; ``None`` when the kind has no exact gradient (or a plug-in).
    """
    grad = controller_kind(spec).gradient
    if grad is None or getattr(spec, "repetitive", None) is not None:
        return None
    dC = grad(with_values(spec, space.values(x)), space.names, f_hz, Ts)
    out = []
    for d, k in zip(dC, space.dvalue_dx(x), strict=True):
        dy = np.zeros((np.size(f_hz), n_inputs), dtype=complex)
        dy[:, 0] = -d * k
        out.append((dy, d * k))
    return out
