"""Least squares, standard errors and identifiability of a :class:`~nanotune.fit.problem.FitProblem`.

Solver: :func:`scipy.optimize.least_squares` (trust-region reflective) in
log10-parameter space (:class:`~nanotune.params.ParameterSet`) with bounds, ``x_scale="jac"``, tolerances 1e-12; the
given start plus ``starts - 1`` seeded Latin-hypercube starts in the bounds;
the lowest cost is kept.

Identifiability, from the SVD of the column-normalised Jacobian in log
parameters at the solution (central differences, step :data:`JAC_STEP`):

- a singular value below :data:`FLAT_RTOL` times the largest is a *flat
  direction*; it is reported as the combination of log parameters that
  leaves the data unchanged, normalised to a largest entry of 1, e.g.
  ``N : R_m : R_p : G = 0.5 : 1 : 1 : 1`` (scale N by a, the others by a^2);
- standard errors come from the sandwich estimator of weighted least squares,
  ``s^2 (J'J)^+ J' D^2 J (J'J)^+`` with ``J`` the Jacobian of the weighted
  residual, ``D`` the design weights (measurement weight, log emphasis) and
  ``s^2`` the variance of the residual divided by ``D`` (the noise of the data
  after coherence weighting); without design weights this is the usual
  ``s^2 (J'J)^{-1}``. They are given only where ``J'J`` is well conditioned
  (condition number below :data:`COND_MAX`); parameters in a flat direction
  get ``null`` and the reason;
- pairs with ``|correlation| > 0.95`` and parameters at a bound are listed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
from scipy.stats import qmc

from nanotune.fit.problem import FitProblem

FLAT_RTOL = 1e-6
COND_MAX = 1e10
CORR_MAX = 0.95
JAC_STEP = 1e-5 / np.log(10.0)  # in log10 units: a relative step of 1e-5


@dataclass
class FitResult:
    """Outcome of a fit.

    Attributes
    ----------
    model : str
        The model fitted.
    names : list of str
        Parameter names (``T_d`` last when fitted).
    x : numpy.ndarray
        Best parameter vector (log values; the delay scaled).
    values : dict
        Fitted values by name (SI units; ``T_d`` in s).
    stderr : dict
        Standard errors by name, ``None`` where not determined.
    stderr_reason : dict
        Why a standard error is ``None``.
    at_bound : dict
        Whether each parameter ended at a bound.
    cost : float
        ``0.5 * sum(residual^2)`` (weighted).
    nfev : int
        Residual evaluations over all starts.
    success : bool
        The best start converged.
    message : str
        Solver message.
    residual_rms_db, residual_rms_deg : float
        Unweighted rms magnitude error (dB) and phase error (deg) over all points.
    identifiability : dict
        ``singular_values``, ``condition``, ``flat_directions``, ``correlated_pairs``,
        ``at_bound``, ``correlation`` (matrix), ``warnings``.
    starts : list of dict
        Cost per start.
    interrupted : bool
        Ctrl-C stopped the multi-start; the best start so far is kept.
    flags : dict
        Per parameter what is wrong with it (a modal fit's :func:`nanotune.fit.selection.parameter_flags`;
        empty: only ``at_bound`` and ``stderr`` say).
    """

    model: str
    names: list
    x: np.ndarray
    values: dict
    stderr: dict
    stderr_reason: dict
    at_bound: dict
    cost: float
    nfev: int
    success: bool
    message: str
    residual_rms_db: float
    residual_rms_deg: float
    identifiability: dict = field(default_factory=dict)
    starts: list = field(default_factory=list)
    interrupted: bool = False
    flags: dict = field(default_factory=dict)

    @property
    def warnings(self) -> list[str]:
        """Identifiability warnings (flat directions, correlations, bounds)."""
        return list(self.identifiability.get("warnings", []))


def _starts(p: FitProblem, starts: int, seed: int) -> list[np.ndarray]:
    pts = [p.x0]
    if starts > 1:
        u = qmc.LatinHypercube(d=p.x0.size, seed=seed).random(starts - 1)
        pts += list(qmc.scale(u, p.lo, p.hi))
    return pts


def _echelon(N: np.ndarray) -> list[np.ndarray]:
    """A sparse basis of the row space of ``N``: reduced row-echelon form with full pivoting."""
    N = np.array(N, dtype=float)
    k = N.shape[0]
    for r in range(k):
        sub = np.abs(N[r:])
        i, j = np.unravel_index(np.argmax(sub), sub.shape)
        i += r
        N[[r, i]] = N[[i, r]]
        N[r] /= N[r, j]
        for q in range(k):
            if q != r:
                N[q] -= N[q, j] * N[r]
    out = []
    for row in N:
        row = np.where(np.abs(row) > 1e-6 * np.abs(row).max(), row, 0.0)
        out.append(row)
    return out


def _combination(v: np.ndarray, names: list[str]) -> dict:
    k = np.argmax(np.abs(v))
    v = v / v[k]
    keep = [i for i in range(v.size) if abs(v[i]) > 0.05]
    ratio = " : ".join(f"{v[i]:.3g}" for i in keep)
    return {"parameters": [names[i] for i in keep], "log_direction": [float(v[i]) for i in keep],
            "description": f"{' : '.join(names[i] for i in keep)} = {ratio} (in log scale: scaling them by "
                           f"a^({', '.join(f'{v[i]:.3g}' for i in keep)}) leaves the data unchanged)"}


def identifiability(p: FitProblem, x: np.ndarray, J: np.ndarray, resid: np.ndarray) -> tuple[dict, dict, dict, dict]:
    """Standard errors and identifiability at a solution.

    Parameters
    ----------
    p : FitProblem
        The problem.
    x : numpy.ndarray
        Solution.
    J : numpy.ndarray
        Jacobian of the weighted residual at ``x``.
    resid : numpy.ndarray
        Weighted residual at ``x``.

    Returns
    -------
    info : dict
        Identifiability report.
    stderr : dict
        Standard errors (SI units) or ``None``.
    reason : dict
        Why a standard error is ``None``.
    at_bound : dict
        Bound flags.
    """
    names = p.names
    m, n = J.shape
    norms = np.linalg.norm(J, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    Jn = J / norms
    U, sv, Vt = np.linalg.svd(Jn, full_matrices=False)
    smax = sv[0] if sv.size else 1.0
    flat_idx = [i for i in range(sv.size) if sv[i] < FLAT_RTOL * smax]
    # null vectors of the normalised Jacobian, mapped back to log-parameter coordinates and rotated
    # into reduced row-echelon form, so that independent invariances come out as separate combinations
    flats = [_combination(v, names) for v in _echelon(Vt[flat_idx] / norms)] if flat_idx else []
    cond = float(smax / sv[-1]) if sv[-1] > 0 else float("inf")
    d = np.concatenate([p.w_design, p.w_design])
    s2 = float(np.sum((resid / d) ** 2) / max(m - n, 1))
    in_flat = set()
    for fl in flats:
        in_flat.update(fl["parameters"])
    # covariance of the normalised parameters from the well-determined subspace
    keep = sv >= FLAT_RTOL * smax
    P = (Vt[keep].T / sv[keep] ** 2) @ Vt[keep]
    Jd = Jn * d[:, None]
    cov = s2 * (P @ (Jd.T @ Jd) @ P) / np.outer(norms, norms)
    sd = np.sqrt(np.maximum(np.diag(cov), 0))
    corr = cov / np.outer(np.where(sd > 0, sd, 1), np.where(sd > 0, sd, 1))
    well = cond < COND_MAX
    stderr, reason = {}, {}
    at_bound = {nm: side is not None for nm, side in p.space.at_bound(x).items()}
    dv = p.space.dvalue_dx(x)
    for i, nm in enumerate(names):
        if nm in in_flat:
            stderr[nm] = None
            reason[nm] = "in a flat direction: " + "; ".join(f["description"] for f in flats if nm in f["parameters"])
        elif not well and not flats:
            stderr[nm] = None
            reason[nm] = f"Jacobian ill-conditioned (condition {cond:.2e} > {COND_MAX:.0e})"
        else:
            # first-order propagation through value(x) (log10, or linear for the delay)
            stderr[nm] = float(sd[i] * dv[i])
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            if names[i] in in_flat or names[j] in in_flat:
                continue
            if abs(corr[i, j]) > CORR_MAX:
                pairs.append({"a": names[i], "b": names[j], "correlation": float(corr[i, j])})
    warns = [f"flat direction: {f['description']}" for f in flats]
    warns += [f"correlated: {q['a']} and {q['b']} (r = {q['correlation']:.3f})" for q in pairs]
    warns += [f"at a bound: {nm}" for nm, b in at_bound.items() if b]
    info = {"singular_values": sv.tolist(), "condition": cond, "flat_rtol": FLAT_RTOL,
            "flat_directions": flats, "correlated_pairs": pairs,
            "at_bound": [nm for nm, b in at_bound.items() if b],
            "correlation": {"names": names, "matrix": np.where(np.isfinite(corr), corr, 0).tolist()},
            "warnings": warns}
    return info, stderr, reason, at_bound


def jacobian_central(fun, x: np.ndarray, h: float = JAC_STEP) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` at ``x`` with absolute step ``h`` (log units)."""
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.column_stack(cols)


def _values(p: FitProblem, x: np.ndarray) -> dict:
    return p.space.values(x)


def residual_rms(p: FitProblem, x: np.ndarray, model: str | None = None) -> tuple[float, float]:
    """Unweighted rms magnitude (dB) and phase (deg) error of the model against the data."""
    r = np.log(p.model_response(x, model=model) / p.H)
    return (float(np.sqrt(np.mean((20 / np.log(10) * r.real) ** 2))),
            float(np.sqrt(np.mean(np.degrees(r.imag) ** 2))))


class _Tracked:
    """The residual, recording the lowest-cost point evaluated (what a Ctrl-C inside a start keeps) and counting."""

    def __init__(self, residual, every=None) -> None:
        self.residual, self.every = residual, every
        self.x, self.fun, self.cost, self.nfev = None, None, np.inf, 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        r = self.residual(x)
        self.nfev += 1
        c = 0.5 * float(np.dot(r, r))
        if c < self.cost:
            self.x, self.fun, self.cost = np.array(x, dtype=float), r, c
        if self.every is not None and self.nfev % 100 == 0:
            self.every(self.nfev)
        return r


def fit(p: FitProblem, starts: int = 1, seed: int = 0, progress=None, evaluations=None) -> FitResult:
    """Fit the model to the data.

    Parameters
    ----------
    p : FitProblem
        The problem.
    starts : int
        Number of starts (the given one plus Latin-hypercube points).
    seed : int
        Seed of the extra starts.
    progress : callable, optional
        ``progress(done_starts)`` after each start.
    evaluations : callable, optional
        ``evaluations(nfev)`` every 100 residual evaluations of a start (a long start's progress).

    Returns
    -------
    FitResult
        Values, standard errors, identifiability. Ctrl-C keeps the best start so far, or inside
        the first start its best point so far (``interrupted`` set).
    """
    best, nfev, runs, interrupted = None, 0, [], False
    for i, x0 in enumerate(_starts(p, starts, seed)):
        tracked = _Tracked(p.residual, evaluations)
        try:
            tol, per = getattr(p, "solver_tolerance", 1e-12), getattr(p, "nfev_per_parameter", 2000)
            r = scipy.optimize.least_squares(tracked, x0, bounds=(p.lo, p.hi), x_scale="jac", method="trf",
                                             ftol=tol, xtol=tol, gtol=tol, max_nfev=per * (x0.size + 1))
        except KeyboardInterrupt:
            if best is None and tracked.x is None:
                raise
            if best is None or tracked.cost < best.cost:  # the point reached inside the interrupted start
                best = scipy.optimize.OptimizeResult(x=tracked.x, fun=tracked.fun, cost=tracked.cost, success=False,
                                                     message="interrupted", nfev=tracked.nfev)
            nfev += tracked.nfev
            interrupted = True
            break
        nfev += int(r.nfev)
        runs.append({"index": i, "cost": float(r.cost), "success": bool(r.success), "nfev": int(r.nfev)})
        if best is None or r.cost < best.cost:
            best = r
        if progress is not None:
            progress(i + 1)
    # a central-difference Jacobian at the solution: the solver's forward differences are too coarse
    # to tell a flat direction (singular value ~1e-12) from a merely weak one
    J = jacobian_central(p.residual, best.x)
    info, stderr, reason, at_bound = identifiability(p, best.x, J, best.fun)
    db, deg = residual_rms(p, best.x)
    res = FitResult(p.model, p.names, best.x, _values(p, best.x), stderr, reason, at_bound, float(best.cost), nfev,
                    bool(best.success), str(best.message), db, deg, info, runs)
    res.interrupted = interrupted
    return res
