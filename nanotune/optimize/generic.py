"""Tuning the named scalar parameters of any controller kind.

Every entry of a controller spec written as ``{value, vary, min, max}``
(:class:`~nanotune.config.schema.Param`) with ``vary: true`` is a decision
variable of a :class:`~nanotune.params.ParameterSet`; plain numbers stay
fixed. A parameter whose lower bound is positive (or absent) is varied as its
log10; one with ``min: 0`` is varied linearly, scaled by its ``max``.
"""

from __future__ import annotations

from nanotune.config.schema import Param, Spec, param_value
from nanotune.errors import ConfigError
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
        elif isinstance(v, tuple):  # a diagonal of weights: entries NAME.0, NAME.1, ...
            out += [(f"{path}.{i}", e) for i, e in enumerate(v) if isinstance(e, Param)]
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
        if isinstance(cur, tuple) and isinstance(v, dict):
            upd[head] = tuple(_with_value(e, v[str(i)]) if str(i) in v else e for i, e in enumerate(cur))
        elif isinstance(v, dict):
            upd[head] = with_values(cur, v)
        else:
            upd[head] = _with_value(cur, v)
    return spec.model_copy(update=upd)


def _with_value(cur, v):
    """A parameter (or plain number) with a new value, its shape kept."""
    return cur.model_copy(update={"value": float(v)}) if isinstance(cur, Param) else float(v)
