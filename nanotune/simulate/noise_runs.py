"""One controller's time-domain runs: a reference step and seeded noise realisations, against its budget."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nanotune.noise.psd import band_mask
from nanotune.simulate.engine import SimPlant, SimRun, simulate
from nanotune.simulate.signal_stats import rms_uncertainty, step_figures, welch_psd

TRANSIENT_S = 0.2
STEP_AT_S = 1e-3
STEP_WINDOW_S = 20e-3
#: the default step window: this many closed-loop time constants 1/(2 pi f_bw), at least STEP_WINDOW_S
STEP_WINDOW_BANDWIDTHS = 20.0


def step_window(bandwidth_hz: float) -> float:
    """The default window of the step run in s: ``20 / bandwidth`` (at least 20 ms)."""
    if not (np.isfinite(bandwidth_hz) and bandwidth_hz > 0):
        return STEP_WINDOW_S
    return max(STEP_WINDOW_S, STEP_WINDOW_BANDWIDTHS / bandwidth_hz)


@dataclass(frozen=True)
class ControllerSimulation:
    """Step and noise simulation of one controller.

    Attributes
    ----------
    name : str
        Controller name.
    step : SimRun
        The step run.
    t_step : float
        Time of the step in s.
    figures : dict
        Step figures (rise, overshoot, settling in s and %, ``u_peak_v``).
    noise_total : numpy.ndarray
        Total position error of the first realisation after the transient, m.
    psd : dict
        Per source and ``total``: ``(f_hz, psd)`` of the simulated error (m^2/Hz, mean over realisations).
    rms_sim_m : dict
        Simulated rms of the *sampled* error (at the sampling instants) per source and total over the
        budget band, m.
    rms_deb_m : dict
        The sampled (discrete-domain) budget of the same band, m.
    rms_sim_rel_uncertainty : dict
        Relative 1-sigma statistical uncertainty of each simulated sampled rms (1).
    rms_sim_continuous_m, rms_deb_continuous_m : dict
        With oversampling: the simulated *continuous* error (the position between samples) and the
        hybrid budget of the same band, m; empty without oversampling.
    rms_sim_continuous_rel_uncertainty : dict
        Relative 1-sigma statistical uncertainty of each simulated continuous rms (1).
    saturated_step, saturated_noise : bool
        Whether the control value hit ``+-V_s``.
    analysis : Analysis
        The frequency-domain analysis of the controller.
    """

    name: str
    step: SimRun
    t_step: float
    figures: dict
    noise_total: np.ndarray
    psd: dict
    rms_sim_m: dict
    rms_deb_m: dict
    rms_sim_rel_uncertainty: dict
    saturated_step: bool
    saturated_noise: bool
    analysis: object
    rms_sim_continuous_m: dict
    rms_deb_continuous_m: dict
    rms_sim_continuous_rel_uncertainty: dict

    def disagreements(self, tolerance: float = 0.02, sigmas: float = 3.0) -> list[str]:
        """Like-for-like pairs that differ by more than ``sigmas`` of the simulation's uncertainty plus ``tolerance``."""
        out = []
        for kind, sim, deb, unc in (("sampled", self.rms_sim_m, self.rms_deb_m, self.rms_sim_rel_uncertainty),
                                    ("continuous", self.rms_sim_continuous_m, self.rms_deb_continuous_m,
                                     self.rms_sim_continuous_rel_uncertainty)):
            for src, v in sim.items():
                d = deb.get(src)
                if d and abs(v / d - 1) > sigmas * unc[src] + tolerance:
                    out.append(f"{self.name}: {src}: simulated {kind} rms {v * 1e9:.4g} nm differs from the {kind} "
                               f"budget {d * 1e9:.4g} nm by {(v / d - 1) * 100:+.1f} %")
        return out


def _rms_per_source(e: np.ndarray, names: list[str], realizations: int, fs: float, f1: float, f2: float,
                    band_only: bool = False, mix: np.ndarray | None = None):
    """Rms, its relative uncertainty and the mean PSD per source (``band_only``: the PSD inside the band only).

    ``mix``: the columns are those of ``e @ mix`` (a record kept without its sum columns, see
    :attr:`nanotune.simulate.engine.SimRun.spread`).
    """
    per = len(names)
    sim_rms, unc, psd = {}, {}, {}
    f, P_all = welch_psd(e, fs, f1, (f1, f2) if band_only else None, mix)  # every column in one call
    m = band_mask(f, f1, f2)
    ms_all = np.trapezoid(P_all[m], f[m], axis=0)  # every column's mean square in the band, m^2
    for j, nm in enumerate(names):
        cols = slice(j, realizations * per, per)  # the source's column of each realisation
        ms = ms_all[cols]
        P = P_all[:, cols].mean(axis=1)
        sim_rms[nm] = float(np.sqrt(np.mean(ms)))  # the band rms of the mean PSD (the integral is linear)
        # independent realisations: relative standard uncertainty of the rms
        if realizations > 1:
            unc[nm] = float(0.5 * np.std(ms, ddof=1) / np.mean(ms) / np.sqrt(realizations)) if np.mean(ms) else 0.0
        else:
            unc[nm] = rms_uncertainty((e[:, j] if mix is None else e @ mix[:, j].astype(e.dtype)).astype(float))
        psd[nm] = (f, P)
    return sim_rms, unc, psd


@dataclass(frozen=True)
class ControllerRuns:
    """One controller's step run and noise run, before their statistics (:func:`controller_statistics`).

    Attributes
    ----------
    name : str
        Controller name.
    step : SimRun
        The step run.
    t_step : float
        Time of the step in s.
    noise : SimRun
        The noise run, its first ``TRANSIENT_S`` included.
    analysis : Analysis
        The frequency-domain analysis of the controller.
    sampled_budget : dict or None
        The sampled budget per source, m (``None``: ``analysis``'s own).
    """

    name: str
    step: SimRun
    t_step: float
    noise: SimRun
    analysis: object
    sampled_budget: dict | None


def controller_runs(system, plant: SimPlant, ctrl, analysis, name: str, duration: float, step_m: float,
                    seed: int, realizations: int, V_s: float, progress=None, oversample: int = 1,
                    sampled_budget: dict | None = None, window_s: float | None = None) -> ControllerRuns:
    """Simulate a step and noise realisations of one controller (their statistics: :func:`controller_statistics`).

    Parameters
    ----------
    system : System
        The analysed system (sources, band, sample time, aliasing flags).
    plant : SimPlant
        The plant for simulation.
    ctrl : DiscreteController
        The controller.
    analysis : Analysis
        Its frequency-domain analysis (the budget to compare with).
    name : str
        Controller name.
    duration : float
        Steady-state noise record per realisation in s (after a discarded 0.2 s transient).
    step_m : float
        Reference step in m.
    seed : int
        Noise seed.
    realizations : int
        Independent noise realisations (run side by side).
    V_s : float
        Actuator limit in V (``inf`` for none).
    progress : callable, optional
        ``progress(done_steps, total_steps)``.
    oversample : int
        Instants per sample period at which the continuous error is recorded (1: none).
    sampled_budget : dict, optional
        The sampled (discrete-domain) budget per source, m (default: ``analysis``'s own).
    window_s : float, optional
        Length of the step run after the step in s (default: :func:`step_window` of the bandwidth).

    Returns
    -------
    ControllerRuns
        The two runs.
    """
    Ts = system.Ts
    alias = {n.name: n.aliasing is not None for n in system.config.noise}
    k_tr = int(round(TRANSIENT_S / Ts))
    K = k_tr + int(round(duration / Ts))
    k_step = int(round(STEP_AT_S / Ts))
    bw = analysis.bandwidth_hz if np.isfinite(analysis.bandwidth_hz) else analysis.f3db_hz  # |S| may never rise
    window = window_s if window_s is not None else step_window(bw)
    K_step = k_step + int(round(window / Ts))
    ref = np.zeros(K_step)
    ref[k_step:] = step_m
    st = simulate(plant, ctrl, K_step, V_s, ref=ref)
    if progress:
        progress(K_step, K + K_step)
    nz = simulate(plant, ctrl, K, V_s, sources=system.sources, aliasing=alias, seed=seed,
                  progress=(lambda k: progress(K_step + k, K + K_step)) if progress else None,
                  realizations=realizations, store_u=False, oversample=oversample)
    return ControllerRuns(name, st, k_step * Ts, nz, analysis, sampled_budget)


def controller_statistics(system, runs: ControllerRuns, realizations: int, oversample: int,
                          step_m: float) -> ControllerSimulation:
    """The figures, PSDs and rms of :func:`controller_runs`' runs against the budgets.

    Parameters
    ----------
    system : System
        The analysed system (sources, band, sample time).
    runs : ControllerRuns
        The runs.
    realizations : int
        Noise realisations in the noise run.
    oversample : int
        Its instants per sample period (1: none).
    step_m : float
        The reference step in m.

    Returns
    -------
    ControllerSimulation
        Figures, simulated and predicted rms.
    """
    Ts = system.Ts
    k_tr = int(round(TRANSIENT_S / Ts))
    st, nz, analysis = runs.step, runs.noise, runs.analysis
    e = nz.e[k_tr:]
    names = [s.name for s in system.sources] + ["total"]
    # linear to the end: the sums' PSD from the sources' transforms (a third fewer columns transformed)
    e_src = e[:, list(nz.sources)] if nz.spread is not None else e
    sim_rms, unc, psd = _rms_per_source(e_src, names, realizations, 1 / Ts, system.f1_hz, system.f2_hz,
                                        mix=nz.spread)
    sim_c, unc_c, deb_c = {}, {}, {}
    if nz.e_fine is not None:
        ef = nz.e_fine[k_tr * oversample:]  # float32: welch transforms it in its own precision
        # its PSD is not kept: the band's lines only (of 2M-point records, an eighth of them at 8-fold)
        sim_c, unc_c, _ = _rms_per_source(ef, names, realizations, oversample / Ts, system.f1_hz, system.f2_hz,
                                          band_only=True, mix=nz.spread)
        deb_c = dict(analysis.budget.rms_m)
    fig = step_figures(st.t, st.e[:, 0], st.u[:, 0], runs.t_step, step_m)
    deb = dict(runs.sampled_budget) if runs.sampled_budget is not None else dict(analysis.budget.rms_m)
    total = e[:, len(names) - 1].copy()  # not a view: the record is freed after this
    return ControllerSimulation(runs.name, st, runs.t_step, fig, total, psd, sim_rms, deb, unc,
                                bool(st.saturated.any()), bool(nz.saturated.any()), analysis, sim_c, deb_c, unc_c)
