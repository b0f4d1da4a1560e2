"""Running the optimisation: SLSQP then trust-constr per start, multi-start on a process pool or a Dask cluster.

Solver, in the decision variables of a :class:`~nanotune.params.ParameterSet` (log10 for positive
parameters), with bounds, the constraints, and the cost's exact gradient
(:mod:`nanotune.optimize.gradient`; finite differences where there is none), in two phases:

1. :func:`scipy.optimize.minimize` with ``method="SLSQP"``: a dense quasi-Newton QP per step. On the
   paper's 17-weight problem it reached J 0.6311 from 14 of 16 Sobol starts (trust-constr alone: 2),
   at about half the time per start.
2. ``method="trust-constr"`` (its interior-point path for the constraints) from phase 1's best
   point, with a BFGS Hessian approximation (damped updates with the exact gradient: skipped
   updates across a crossing's kink left the trust radius collapsing on a zero step). It walks out of
   an unstable or infeasible start where SLSQP's line search stops at once, and certifies the end
   point.

Besides ``--max-iter`` (both phases together), each phase stops when its best cost has improved by
less than :data:`STALL_RTOL` (relative) over :data:`STALL_ITERS` accepted iterations (a rejected
step, which leaves the point where it was, does not count): the DEB cost has a long flat tail where
a solver creeps at no visible benefit. It also ends when the solver has rejected :data:`REJECTED_ITERS`
steps in a row (a point it cannot leave, such as one a Nyquist verdict makes infeasible).

Ctrl-C (SIGINT) and SIGTERM stop every start at its next iteration; each
returns its best point so far, marked ``interrupted``.
"""

from __future__ import annotations

import hashlib
import signal
import threading
import time
import warnings
from collections import OrderedDict
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from queue import Empty

import numpy as np
import scipy.optimize
from scipy.stats import qmc

from nanotune.config.schema import Config
from nanotune.optimize.cost import CostFunction, CostValue
from nanotune.optimize.measured import cost_function
from nanotune.parallel.cluster import run_tasks
from nanotune.parallel.pool import process_pool, queue_and_event
from nanotune.pipeline.system import System, build_system

STALL_ITERS = 20
STALL_RTOL = 1e-3
#: a start ends when the solver has rejected this many steps in a row (trust-constr shrinking its region on a
#: point whose constraint violation has no slope, a Nyquist verdict)
REJECTED_ITERS = 40
#: SLSQP's relative tolerance on the cost between iterations (phase 1)
SLSQP_FTOL = 1e-10


@dataclass
class StartResult:
    """Outcome of one start.

    Attributes
    ----------
    index : int
        Start number (0 is the config's weights).
    x0, x : numpy.ndarray
        Start and best decision vectors.
    value : CostValue
        Cost and figures at ``x``.
    nit, nfev, nfail : int
        Iterations, cost evaluations, failed designs.
    success : bool
        The solver or the stall rule ended the start normally.
    message : str
        Why it stopped.
    interrupted : bool
        Stopped by Ctrl-C / SIGTERM.
    elapsed_s : float
        Wall time in s.
    gradient : str
        ``exact`` (:mod:`nanotune.optimize.gradient`), ``finite-difference`` or ``none`` (Nelder-Mead).
    history : list of dict
        Per iteration: ``nit``, ``cost``, ``e1`` ... ``e5``, ``f3db_hz``, ``rms_m``.
    """

    index: int
    x0: np.ndarray
    x: np.ndarray
    value: CostValue
    nit: int = 0
    nfev: int = 0
    nfail: int = 0
    success: bool = False
    message: str = ""
    interrupted: bool = False
    elapsed_s: float = 0.0
    gradient: str = ""
    history: list = field(default_factory=list)


class _Cached:
    """Memoise the last evaluations so that the iteration callback and the gradient cost nothing extra.

    Every point is first clipped into the parameters' bounds: scipy's SLSQP (1.17) steps outside them in
    its line search (a gain bounded by 0.5 evaluated, and kept as the best point, at 0.57), and a value
    beyond a user's bound is never evaluated nor reported.
    """

    def __init__(self, cf: CostFunction, size: int = 64, grad: bool = False) -> None:
        self.cf = cf
        self.size = size
        self.grad = grad
        self.cache: OrderedDict = OrderedDict()
        self.lower, self.upper = cf.space.lower, cf.space.upper

    def clip(self, x: np.ndarray) -> np.ndarray:
        """``x`` within the bounds."""
        return np.clip(np.asarray(x, dtype=float), self.lower, self.upper)

    def value(self, x: np.ndarray) -> CostValue:
        x = self.clip(x)
        key = x.tobytes()
        v = self.cache.get(key)
        if v is None:
            v = self.cf.evaluate(x, grad=self.grad)
            self.cache[key] = v
            if len(self.cache) > self.size:
                self.cache.popitem(last=False)
        return v

    def __call__(self, x: np.ndarray) -> float:
        return self.value(x).cost

    def jac(self, x: np.ndarray) -> np.ndarray:
        """``dJ/dx`` (exact: :mod:`nanotune.optimize.gradient`)."""
        return self.value(x).grad

    def cons_jac(self, x: np.ndarray) -> np.ndarray:
        """``dg/dx`` of the constraints."""
        return self.value(x).jac


def run_start(cf: CostFunction, x0: np.ndarray, index: int = 0, max_iter: int = 500,
              report=None, should_stop=None, gradient_mode: str = "exact") -> StartResult:
    """Minimise the cost from one start.

    Parameters
    ----------
    cf : CostFunction
        The cost.
    x0 : numpy.ndarray
        Start decision vector (clipped into the bounds).
    index : int
        Start number, for reports.
    max_iter : int
        Iteration limit.
    report : callable, optional
        ``report(index, nit, CostValue, margins)`` after every iteration (the best point so far).
    should_stop : callable, optional
        Returns ``True`` to stop at the next iteration (interruption).
    gradient_mode : {"exact", "fd"}
        ``exact``: the cost's exact gradient (and the constraints' where every one is smooth)
        when :attr:`CostFunction.has_gradient`; ``fd``: finite differences throughout (the
        fallback, and the way to compare).

    Returns
    -------
    StartResult
        Best point and history.
    """
    lo, hi = cf.space.lower, cf.space.upper
    x0 = np.clip(np.asarray(x0, dtype=float), lo, hi)
    exact = cf.has_gradient and gradient_mode != "fd"
    f = _Cached(cf, grad=exact)
    t0 = time.perf_counter()
    nfev0, nfail0 = cf.nfev, cf.nfail
    best = {"x": x0.copy(), "v": f.value(x0)}
    res = StartResult(index, x0, x0.copy(), best["v"])
    bests: list[tuple] = []
    state = {"stalled": False, "stop": False, "x_last": None}

    def accept(xk) -> bool:
        """Record an iterate; ``True`` to stop (interruption, or a stalled cost)."""
        xk = f.clip(xk)
        v = f.value(xk)
        # feasible before infeasible; among feasible points the lowest cost, else the least violation
        if v.rank() < best["v"].rank():
            best["x"], best["v"] = xk.copy(), v
        nit = len(res.history) + 1
        res.history.append({"nit": nit, "cost": v.cost, **v.terms, "f3db_hz": v.f3db_hz, "rms_m": v.rms_m,
                            **cf.margins_of(v), "violation": v.violation})
        if not bests or not np.array_equal(xk, state["x_last"]):  # a rejected step (x unchanged) is no iteration
            bests.append(best["v"].rank())
            state["rejected"] = 0
        else:
            state["rejected"] = state.get("rejected", 0) + 1
        state["x_last"] = xk
        if report is not None:
            report(index, nit, best["v"], cf.margins_of(best["v"]))
        if should_stop is not None and should_stop():
            state["stop"] = True
            return True
        if state.get("rejected", 0) >= REJECTED_ITERS:  # the solver rejects every step: it has nowhere to go
            state["stalled"] = state["stuck"] = True
            return True
        if smooth and len(bests) > STALL_ITERS:
            (inf0, s0), (inf1, s1) = bests[-STALL_ITERS - 1], bests[-1]
            if inf0 == inf1 and s0 - s1 < STALL_RTOL * abs(s1):
                state["stalled"] = True
                return True
        return False

    smooth = cf.targets.cost != "rc_filter" or cf.constraints.active
    try:
        r = _minimize(cf, f, x0, exact, smooth, int(max_iter), accept, lambda: best["x"], state, bests)
        res.nit = int(r.nit)
        if state["stop"]:
            res.interrupted = True
            res.message = "interrupted"
        elif state.get("stuck"):
            res.success = best["v"].violation == 0
            res.message = f"the solver rejected {REJECTED_ITERS} steps in a row (no step improves the point)"
        elif state["stalled"]:
            res.success = True
            res.message = (f"{'cost' if best['v'].violation == 0 else 'constraint violation'} improved by less than "
                           f"{STALL_RTOL:g} (relative) over {STALL_ITERS} iterations")
        else:
            res.success = bool(r.success) or r.status in (1, 2, 3)
            res.message = str(r.message)
    except KeyboardInterrupt:
        res.interrupted = True
        res.message = "interrupted"
        res.nit = len(res.history)
    res.x, res.value = best["x"], best["v"]
    res.gradient = ("exact" if exact else "finite-difference") if smooth else "none"
    res.nfev = cf.nfev - nfev0
    res.nfail = cf.nfail - nfail0
    res.elapsed_s = time.perf_counter() - t0
    return res


def _minimize(cf: CostFunction, f: _Cached, x0: np.ndarray, exact: bool, smooth: bool, max_iter: int, accept,
              best_x, state: dict, bests: list) -> scipy.optimize.OptimizeResult:
    """The solver phases of one start; ``accept(x) -> stop`` records every iterate.

    Smooth costs: SLSQP (phase 1), then trust-constr's interior point from phase 1's best point
    (``best_x()``; phase 2). A minimax cost (``rc_filter``): Nelder-Mead.
    """
    lo, hi = cf.space.lower, cf.space.upper
    bounds = scipy.optimize.Bounds(lo, hi)
    jac = f.jac if exact else "2-point"
    constraints = ()
    if cf.constraints.active:
        cj = f.cons_jac if exact else "2-point"
        constraints = (scipy.optimize.NonlinearConstraint(lambda x: f.value(x).g, 0.0, np.inf, jac=cj),)

    def raising_callback(intermediate_result):  # SLSQP and Nelder-Mead stop on StopIteration
        if accept(intermediate_result.x):
            raise StopIteration

    def returning_callback(intermediate_result):  # trust-constr stops when the callback returns True
        return accept(intermediate_result.x)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if not smooth:  # a minimax cost (rc_filter): its gradient jumps between peaks; a simplex needs none
            return scipy.optimize.minimize(
                f, x0, method="Nelder-Mead", bounds=bounds, callback=raising_callback,
                options={"maxiter": max_iter, "xatol": 1e-7, "fatol": 1e-10})
        # phase 1, SLSQP: a dense quasi-Newton QP per step, the fastest descent on this problem
        r1 = scipy.optimize.minimize(f, x0, method="SLSQP", jac=jac, bounds=bounds, constraints=constraints,
                                     callback=raising_callback, options={"maxiter": max_iter, "ftol": SLSQP_FTOL})
        left = max_iter - int(r1.nit)
        if state["stop"] or left <= 0:  # interrupted, or --max-iter spent by phase 1
            return r1
        # phase 2, trust-constr's interior point from phase 1's best: it walks out of unstable or
        # infeasible regions where SLSQP's line search stops, and certifies the end point
        # the stall window goes on from phase 1 where its best point is feasible (a flat tail there is
        # not walked again for STALL_ITERS iterations: the same J from all 16 starts of the paper config,
        # a sixth fewer evaluations); an infeasible or unstable one starts phase 2 afresh
        if f.value(best_x()).violation > 0 or not bests:
            bests.clear()
        state["stalled"] = state["stuck"] = False
        state["rejected"] = 0
        r = scipy.optimize.minimize(
            f, best_x(), method="trust-constr", jac=jac, bounds=bounds, constraints=constraints,
            hess=scipy.optimize.BFGS(exception_strategy="damp_update") if exact else scipy.optimize.BFGS(),
            callback=returning_callback,
            # dense Jacobians: at these sizes scipy's sparse projections cost a fifth of a start
            options={"maxiter": left, "gtol": 1e-8, "xtol": 1e-8, "verbose": 0,
                     "sparse_jacobian": False})
        r.nit = int(r1.nit) + int(r.nit)
        return r


def start_points(cf: CostFunction, starts: int, seed: int) -> list[np.ndarray]:
    """The config's start plus ``starts - 1`` scrambled Sobol points in the log10 bounds.

    Parameters
    ----------
    cf : CostFunction
        Gives the parameter space.
    starts : int
        Total number of starts.
    seed : int
        Seed of the Sobol sequence.

    Returns
    -------
    list of numpy.ndarray
        log10 start vectors.
    """
    sp = cf.space
    pts = [sp.x0]
    if starts > 1:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            u = qmc.Sobol(d=sp.x0.size, scramble=True, seed=seed).random(starts - 1)
        pts += list(qmc.scale(u, sp.lower, sp.upper))
    return pts


# ---------------------------------------------------------------- process pool

_WORKER: dict = {}


def _init_worker(stop_event, queue) -> None:
    _WORKER["stop"] = stop_event
    _WORKER["queue"] = queue


_LOCAL = threading.local()


def _cost_function(cfg: Config, name: str, points: int | None) -> CostFunction:
    """The cost of a start in a worker (a pool process or a Dask thread), built once per config.

    The config arrives unpickled for every task, so it is recognised by its content.
    """
    key = (hashlib.sha256(cfg.model_dump_json().encode()).hexdigest(), name, points)
    if getattr(_LOCAL, "key", None) != key:
        _LOCAL.cf, _LOCAL.key = cost_function(build_system(cfg, points), cfg.controllers[name], name=name), key
    return _LOCAL.cf


def _run_in_worker(cfg: Config, name: str, x0: np.ndarray, index: int, max_iter: int,
                   points: int | None, gradient_mode: str = "exact") -> StartResult:
    """One start in a pool process: progress through the queue, the stop event of Ctrl-C."""
    q, stop = _WORKER["queue"], _WORKER["stop"]

    def report(i, nit, v, margins):
        q.put((i, nit, v.cost, v.f3db_hz, v.rms_m, margins))

    return run_start(_cost_function(cfg, name, points), x0, index, max_iter, report, stop.is_set, gradient_mode)


def _run_on_cluster(cfg: Config, name: str, x0: np.ndarray, index: int, max_iter: int,
                    points: int | None, gradient_mode: str = "exact") -> StartResult:
    """One start as a Dask task."""
    return run_start(_cost_function(cfg, name, points), x0, index, max_iter, gradient_mode=gradient_mode)


def run_multistart(system: System, name: str, starts: int = 1, seed: int = 0, workers: int = 1,
                   max_iter: int = 500, report=None, points: int | None = None,
                   scheduler=None, gradient_mode: str = "exact") -> tuple[list[StartResult], bool]:
    """Run every start, in parallel on ``workers`` processes (or on a Dask cluster), and keep them all.

    Parameters
    ----------
    system : System
        Controller-independent part (built from the config).
    name : str
        Name of the ``lqg_i`` controller to tune.
    starts : int
        Number of starts (the config's plus ``starts - 1`` Sobol points).
    seed : int
        Seed of the Sobol points.
    workers : int
        Processes; 1 runs in this process.
    max_iter : int
        Iteration limit per start.
    report : callable, optional
        ``report(index, nit, cost, f3db_hz, rms_m, margins)`` on progress.
    points : int, optional
        Grid-point override the workers must use (as the system was built).
    scheduler : str or distributed.Client, optional
        Run the starts as tasks on this Dask cluster (:mod:`nanotune.parallel.cluster`); the same starts,
        so the same results, as the local pool. A start reports when it has finished, and an
        interruption keeps the finished starts.
    gradient_mode : {"exact", "fd"}
        As :func:`run_start`.

    Returns
    -------
    results : list of StartResult
        One per start, in start order.
    interrupted : bool
        Whether Ctrl-C or SIGTERM stopped the run.
    """
    cf = cost_function(system, system.config.controllers[name], name=name)
    x0s = start_points(cf, starts, seed)
    old_term = signal.getsignal(signal.SIGTERM)

    def _term(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, _term)
    except ValueError:  # not the main thread
        old_term = None
    try:
        args = [(system.config, name, x0, i, max_iter, points, gradient_mode) for i, x0 in enumerate(x0s)]
        if scheduler is not None:
            def done(i, r):
                if report:
                    report(i, r.nit, r.value.cost, r.value.f3db_hz, r.value.rms_m, cf.margins_of(r.value))

            got, interrupted = run_tasks(scheduler, _run_on_cluster, args, "nanotune-optimize", done)
            return [got[i] for i in sorted(got)], interrupted
        if workers <= 1 or len(x0s) == 1:
            return _serial(cf, x0s, max_iter, report, gradient_mode)
        return _pool(args, workers, report)
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _serial(cf: CostFunction, x0s: list, max_iter: int, report, gradient_mode: str) -> tuple[list[StartResult], bool]:
    """The starts one after the other in this process (an interruption ends the run after its start)."""
    out = []
    for i, x0 in enumerate(x0s):
        r = run_start(cf, x0, i, max_iter,
                      (lambda i_, n_, v, m: report(i_, n_, v.cost, v.f3db_hz, v.rms_m, m)) if report else None,
                      gradient_mode=gradient_mode)
        out.append(r)
        if r.interrupted:
            return out, True
    return out, False


def _pool(args: list[tuple], workers: int, report) -> tuple[list[StartResult], bool]:
    """The starts on a local process pool, progress through a queue, Ctrl-C through a shared event."""
    interrupted = False
    queue, stop_event = queue_and_event()
    results: dict[int, StartResult] = {}

    def drain():
        while True:
            try:
                msg = queue.get_nowait()
            except Empty:
                return
            if report:
                report(*msg)

    with process_pool(workers, _init_worker, (stop_event, queue)) as pool:
        futs = {pool.submit(_run_in_worker, *a): a[3] for a in args}
        pending = set(futs)
        while pending:
            try:
                done, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                for fu in done:
                    if not fu.cancelled():
                        results[futs[fu]] = fu.result()
                drain()
            except KeyboardInterrupt:  # the workers ignore it: they stop at their next iteration
                interrupted = True
                stop_event.set()
                for fu in pending:
                    fu.cancel()
    drain()
    return [results[i] for i in sorted(results)], interrupted or any(r.interrupted for r in results.values())


def best_of(results: list[StartResult]) -> StartResult:
    """The best start: feasible before infeasible, then the lowest cost (or violation), the lowest index on ties."""
    return min(results, key=lambda r: (*r.value.rank(), r.index))
