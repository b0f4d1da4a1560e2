"""The LQG+I weights as a :class:`~nanotune.params.ParameterSet` (log10 decision variables).

The 18 weights ``q`` (8), ``R``, ``qn`` (7), ``rn`` (2) are all positive and
span some 20 decades, so the optimiser varies their base-10 logarithms.
A weight given as a plain number is varied within
``DEFAULT_DECADES["weight"]`` decades either side of its start;
``{value, vary, min, max}`` sets this explicitly. ``R`` is held fixed by
default: the LQR gain depends on ``Q/R`` only (and the Kalman gain on
``Qn/Rn`` only), so varying every weight leaves a flat direction; give
``R: {value: 1, vary: true}`` to vary it anyway.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nanotune.config.schema import LqgISpec, Weight
from nanotune.params import ParameterSet, make_parameter

GROUPS = ("q", "R", "qn", "rn")


@dataclass(frozen=True)
class WeightSpace(ParameterSet):
    """The LQG+I weights: names ``q[0]`` ... ``rn[1]``, grouped.

    Attributes
    ----------
    sizes : dict
        Number of entries per group (``q``, ``R``, ``qn``, ``rn``).
    """

    sizes: dict = field(default_factory=dict)

    def split(self, w: np.ndarray) -> dict:
        """``{"q": array, "R": float, "qn": array, "rn": array}`` from all weights."""
        out, k = {}, 0
        for g in GROUPS:
            n = self.sizes[g]
            out[g] = float(w[k]) if g == "R" else np.array(w[k:k + n])
            k += n
        return out

    def weights(self, x: np.ndarray) -> dict:
        """Weights by group for a decision vector."""
        return self.split(self.full(x))


def param_space(spec: LqgISpec, where: str = "controller") -> WeightSpace:
    """Build the weight space of an ``lqg_i`` spec.

    Parameters
    ----------
    spec : LqgISpec
        The controller spec (plain values or ``{value, vary, min, max}``).
    where : str
        Key path of the controller, for messages.

    Returns
    -------
    WeightSpace
        Every weight with its bounds; ``R`` fixed unless written with ``vary: true``.
    """
    params, sizes = [], {}
    for g in GROUPS:
        entries = (spec.R,) if g == "R" else getattr(spec, g)
        sizes[g] = len(entries)
        for i, e in enumerate(entries):
            name = "R" if g == "R" else f"{g}[{i}]"
            key = f"{where}.{g}" if g == "R" else f"{where}.{g}.{i}"
            if isinstance(e, Weight):
                params.append(make_parameter(name, e.value, e.vary, e.min, e.max, "weight", key))
            else:
                params.append(make_parameter(name, float(e), g != "R", kind="weight", where=key))
    return WeightSpace(tuple(params), sizes)


def weights_spec(spec, weights: dict):
    """An ``lqg_i`` spec with new numeric weights (``{value, ...}`` entries keep their shape)."""
    def put(old, v):
        return old.model_copy(update={"value": float(v)}) if hasattr(old, "model_copy") else float(v)

    return spec.model_copy(update={
        "q": tuple(put(o, v) for o, v in zip(spec.q, weights["q"], strict=True)), "R": put(spec.R, weights["R"]),
        "qn": tuple(put(o, v) for o, v in zip(spec.qn, weights["qn"], strict=True)),
        "rn": tuple(put(o, v) for o, v in zip(spec.rn, weights["rn"], strict=True))})
