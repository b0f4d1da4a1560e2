"""Monte-Carlo robustness: the nominal controller on randomly drawn plants (Pechgraber et al., Sec. V-A).

The controller is designed once on the nominal plant. Each sample draws the
chosen plant parameters independently and uniformly within ``+-spread`` of
nominal (seeded), and the *nominal* controller is evaluated on the drawn
plant: stability from the sampled closed-loop poles, f3dB, ``||S||_inf`` and
the total rms of the budget. Percentiles are over the stable samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats

from nanotune.config.schema import Config
from nanotune.design.controller import DiscreteController
from nanotune.errors import ModelError
from nanotune.kinds import build_controller, draw_plants, plant_parameters, plant_with_values
from nanotune.parallel.cluster import run_tasks
from nanotune.parallel.pool import in_order, kill, process_pool
from nanotune.pipeline.system import analyse, build_system

PERCENTILES = (5, 50, 95)
FIGURES = ("f3db_hz", "s_peak_db", "t_peak_db", "rms_m_total")
#: the keys of robust.json: drawn plants (:meth:`RobustResult.summary`), or measured FRFs (``mode: measured``)
ROBUST_KEYS = ("schema_version", "controller", "samples", "samples_requested", "spread", "seed", "parameters",
               "stable_fraction", *FIGURES, "worst", "drivers", "nominal", "interrupted", "mode", "measured",
               "measured_contains", "stability")


@dataclass(frozen=True)
class RobustResult:
    """A Monte-Carlo robustness run.

    Attributes
    ----------
    controller : str
        Controller name.
    samples : int
        Drawn plants.
    spread : float
        Relative half-width of the uniform draw (1).
    seed : int
        Seed of the draws.
    parameters : tuple of str
        Varied plant parameters.
    stable_fraction : float
        Fraction of the drawn plants with a stable closed loop (1).
    percentiles : dict
        Per figure (``f3db_hz`` Hz, ``s_peak_db`` dB, ``t_peak_db`` dB,
        ``rms_m_total`` m): ``p5``, ``p50``, ``p95``, ``min``, ``max``, ``mean``
        over the stable samples.
    worst : dict
        The least stable sample: ``index``, ``spectral_radius``, ``parameters``, ``relative``.
    draws : tuple of dict
        Drawn parameter values per sample (SI).
    results : tuple of dict
        Per sample: ``stable``, ``spectral_radius`` and the figures.
    nominal : dict
        The same figures on the nominal plant.
    interrupted : bool
        Ctrl-C (or SIGTERM) stopped the run: ``samples`` counts the draws evaluated before it.
    """

    controller: str
    samples: int
    spread: float
    seed: int
    parameters: tuple
    stable_fraction: float
    percentiles: dict
    worst: dict
    draws: tuple
    results: tuple
    nominal: dict = None
    interrupted: bool = False

    def drivers(self) -> list[dict]:
        """The parameters ranked by how strongly they drive instability.

        Spearman's rank correlation between each drawn value and the closed-loop spectral radius
        over all samples (a positive value: a larger parameter, a less stable loop), largest
        ``|correlation|`` first.
        """
        rho = np.array([r["spectral_radius"] for r in self.results], dtype=float)
        rho = np.where(np.isfinite(rho), rho, np.nanmax(np.where(np.isfinite(rho), rho, np.nan)) + 1.0
                       if np.any(np.isfinite(rho)) else 1.0)
        out = []
        for p in self.parameters:
            v = np.array([d[p] for d in self.draws], dtype=float)
            c = scipy.stats.spearmanr(v, rho).statistic if np.ptp(v) > 0 and np.ptp(rho) > 0 else 0.0
            out.append({"parameter": p, "rank_correlation": float(c) if np.isfinite(c) else 0.0})
        return sorted(out, key=lambda d: -abs(d["rank_correlation"]))

    def summary(self) -> dict:
        """The ``robust.json`` document (without the per-sample lists)."""
        return {"controller": self.controller, "samples": self.samples, "spread": self.spread, "seed": self.seed,
                "parameters": list(self.parameters), "stable_fraction": self.stable_fraction,
                **self.percentiles, "worst": self.worst, "drivers": self.drivers(), "nominal": self.nominal,
                "interrupted": self.interrupted}


def default_parameters(cfg: Config) -> list[str]:
    """The plant parameters varied by default (:func:`nanotune.kinds.plant_parameters`)."""
    return list(plant_parameters(cfg.plant))


def draw(cfg: Config, names: list[str], spread: float, samples: int, seed: int) -> list[dict]:
    """Draw plant parameter sets uniformly within ``+-spread`` of nominal (:func:`nanotune.kinds.draw_plants`)."""
    return draw_plants(cfg.plant, names, spread, samples, seed)


def evaluate(cfg: Config, ctrl: DiscreteController, drawn: dict) -> dict:
    """The nominal controller on one drawn plant.

    Parameters
    ----------
    cfg : Config
        Nominal config.
    ctrl : DiscreteController
        Controller designed on the nominal plant.
    drawn : dict
        Drawn parameter values.

    Returns
    -------
    dict
        ``stable``, ``spectral_radius``, ``f3db_hz``, ``s_peak_db``, ``t_peak_db``, ``rms_m_total``.
    """
    try:
        c = cfg.model_copy(update={"plant": plant_with_values(cfg.plant, drawn)})
        a = analyse(build_system(c), ctrl, refine=False, above_nyquist=False)  # robust reports no such figure
    except (ModelError, ValueError, np.linalg.LinAlgError) as exc:
        return {"stable": False, "spectral_radius": float("inf"), "error": str(exc)}
    return {"stable": a.stable, "spectral_radius": a.spectral_radius, "f3db_hz": a.f3db_hz,
            "s_peak_db": a.s_peak_db, "t_peak_db": a.t_peak_db, "rms_m_total": a.budget.rms_m["total"]}


def _chunk(args) -> list[dict]:
    cfg, ctrl, draws = args
    return [evaluate(cfg, ctrl, d) for d in draws]


def percentiles(values: list[float]) -> dict:
    """``{"p5", "p50", "p95", "min", "max", "mean"}`` of finite values (``None`` when there are none)."""
    v = np.array([x for x in values if x is not None and np.isfinite(x)])
    if v.size == 0:
        return {f"p{p}": None for p in PERCENTILES} | {"min": None, "max": None, "mean": None}
    out = {f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES}
    out.update({"min": float(v.min()), "max": float(v.max()), "mean": float(v.mean())})
    return out


def monte_carlo(cfg: Config, name: str, samples: int, spread: float, seed: int = 0,
                names: list[str] | None = None, workers: int = 1, progress=None, scheduler=None) -> RobustResult:
    """Run the Monte-Carlo check.

    Parameters
    ----------
    cfg : Config
        Nominal config.
    name : str
        Controller name.
    samples : int
        Number of drawn plants.
    spread : float
        Relative half-width of the uniform draw.
    seed : int
        Seed.
    names : list of str, optional
        Parameters to vary (default: :func:`default_parameters`).
    workers : int
        Processes.
    progress : callable, optional
        ``progress(done)`` after each chunk.
    scheduler : str or distributed.Client, optional
        Evaluate the chunks of draws as tasks on this Dask cluster (:mod:`nanotune.parallel.cluster`); the
        same draws, so the same results, as the local pool.

    Returns
    -------
    RobustResult
        Fractions, percentiles, the worst sample and every draw.
    """
    names = list(names or default_parameters(cfg))
    nominal = build_system(cfg)
    ctrl = build_controller(cfg.controllers[name], nominal.plant, nominal.Ts, nominal.sampled.continuous)
    draws = draw(cfg, names, spread, samples, seed)
    chunks = [draws[i:i + 10] for i in range(0, len(draws), 10)]
    results: list[dict] = []
    interrupted = False
    if scheduler is not None:
        state = {"n": 0}

        def done(i, res):
            state["n"] += len(res)
            if progress:
                progress(state["n"])

        got, interrupted = run_tasks(scheduler, _chunk, [((cfg, ctrl, ch),) for ch in chunks], "nanotune-robust", done)
        for i in range(len(chunks)):  # the draws in order, up to the first chunk that did not finish
            if i not in got:
                break
            results += got[i]
    elif workers <= 1:
        try:
            for ch in chunks:
                results += _chunk((cfg, ctrl, ch))
                if progress:
                    progress(len(results))
        except KeyboardInterrupt:
            interrupted = True
    else:
        pool = process_pool(workers)
        try:
            for res in in_order(pool, _chunk, [(cfg, ctrl, ch) for ch in chunks]):
                results += res
                if progress:
                    progress(len(results))
        except KeyboardInterrupt:  # the workers ignore it: stop them, keep the draws in order so far
            interrupted = True
            kill(pool)
        finally:
            pool.shutdown(wait=not interrupted, cancel_futures=True)
    if interrupted and not results:
        raise KeyboardInterrupt
    samples = len(results)
    draws = draws[:samples]
    stable = [r for r in results if r["stable"]]
    worst = int(np.argmax([r["spectral_radius"] for r in results]))
    nominal = plant_parameters(cfg.plant)
    return RobustResult(
        name, samples, spread, seed, tuple(names), len(stable) / samples,
        {k: percentiles([r[k] for r in stable]) for k in FIGURES},
        {"index": worst, "spectral_radius": results[worst]["spectral_radius"], "parameters": draws[worst],
         "relative": {n: draws[worst][n] / nominal[n] - 1 if nominal[n] else 0.0 for n in names}},
        tuple(draws), tuple(results), evaluate(cfg, ctrl, {}), interrupted)
