"""Parameter vector <-> LQG+I weights, in log10 space.

The 18 weights ``q`` (8), ``R``, ``qn`` (7), ``rn`` (2) are all positive and
span some 20 decades, so the optimiser varies their base-10 logarithms.
A weight given as a plain number is varied within 4 decades either side of
its start; ``{value, vary, min, max}`` sets this explicitly. ``R`` is held
fixed by default: the LQR gain depends on ``Q/R`` only (and the Kalman gain
on ``Qn/Rn`` only), so varying every weight leaves a flat direction; give
``R: {value: 1, vary: true}`` to vary it anyway.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.config.schema import LqgISpec, Weight

DEFAULT_DECADES = 4.0
GROUPS = (("q", None), ("R", 1), ("qn", None), ("rn", None))


@dataclass(frozen=True)
class ParamSpace:
    """The varied weights and their log10 bounds.

    Attributes
    ----------
    names : tuple of str
        ``q[0]`` ... ``rn[1]`` for all 18 weights.
    values : numpy.ndarray
        Start values of all weights.
    vary : numpy.ndarray
        Boolean mask of the varied weights.
    lower, upper : numpy.ndarray
        log10 bounds of the varied weights.
    sizes : dict
        Number of entries per group (``q``, ``R``, ``qn``, ``rn``).
    """

    names: tuple
    values: np.ndarray
    vary: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    sizes: dict

    @property
    def x0(self) -> np.ndarray:
        """log10 of the start values of the varied weights."""
        return np.log10(self.values[self.vary])

    def full(self, x: np.ndarray) -> np.ndarray:
        """All weights for a vector of varied log10 weights."""
        w = self.values.copy()
        w[self.vary] = 10.0 ** np.asarray(x, dtype=float)
        return w

    def split(self, w: np.ndarray) -> dict:
        """``{"q": array, "R": float, "qn": array, "rn": array}`` from all weights."""
        out, k = {}, 0
        for g, _ in GROUPS:
            n = self.sizes[g]
            out[g] = float(w[k]) if g == "R" else np.array(w[k:k + n])
            k += n
        return out

    def weights(self, x: np.ndarray) -> dict:
        """Weights by group for a vector of varied log10 weights."""
        return self.split(self.full(x))


def param_space(spec: LqgISpec) -> ParamSpace:
    """Build the parameter space of an ``lqg_i`` spec.

    Parameters
    ----------
    spec : LqgISpec
        The controller spec (plain values or ``{value, vary, min, max}``).

    Returns
    -------
    ParamSpace
        Names, start values, mask and log10 bounds.
    """
    names, vals, vary, lo, hi, sizes = [], [], [], [], [], {}
    for g, _ in GROUPS:
        entries = (spec.R,) if g == "R" else getattr(spec, g)
        sizes[g] = len(entries)
        for i, e in enumerate(entries):
            names.append("R" if g == "R" else f"{g}[{i}]")
            if isinstance(e, Weight):
                v, var = e.value, e.vary
                lo_v = e.min if e.min is not None else v * 10 ** -DEFAULT_DECADES
                hi_v = e.max if e.max is not None else v * 10 ** DEFAULT_DECADES
            else:
                v, var = float(e), g != "R"
                lo_v, hi_v = v * 10 ** -DEFAULT_DECADES, v * 10 ** DEFAULT_DECADES
            vals.append(float(v))
            vary.append(bool(var))
            lo.append(np.log10(lo_v))
            hi.append(np.log10(hi_v))
    vary_a = np.array(vary)
    return ParamSpace(tuple(names), np.array(vals), vary_a, np.array(lo)[vary_a], np.array(hi)[vary_a], sizes)
