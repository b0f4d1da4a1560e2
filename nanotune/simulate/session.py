"""The ``nanotune simulate`` run: step and noise runs per controller, results folder, table."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from nanotune.config import load_config
from nanotune.design.build import build_controller
from nanotune.io.results import atomic_folder, provenance, write_json
from nanotune.simulate.engine import sim_plant, simulate
from nanotune.simulate.metrics import band_rms, rms_uncertainty, step_figures, welch_psd
from nanotune.system import analyse, build_system

TRANSIENT_S = 0.2


def run_simulate(config: Path, controllers: list[str] | None, duration: float, step_m: float, seed: int,
                 overrides: list[str], out: Path | None, console: Console, realizations: int = 12) -> int:
    """Run ``nanotune simulate`` and write its results folder.

    Parameters
    ----------
    config : pathlib.Path
        Config file.
    controllers : list of str or None
        Controller names (default: all).
    duration : float
        Steady-state noise record of each realisation in s (after a
        discarded transient of 0.2 s).
    step_m : float
        Reference step in m.
    seed : int
        Noise seed.
    overrides : list of str
        ``--set`` assignments.
    out : pathlib.Path or None
        Results folder (default ``results/<stem>_simulate/``).
    console : rich.console.Console
        Where to print.
    realizations : int
        Independent noise realisations per controller (run side by side).

    Returns
    -------
    int
        0, or 130 if interrupted (finished controllers are written).
    """
    from nanotune.cli import check_names, out_dir
    from nanotune.report import simplots

    loaded = load_config(config, overrides)
    cfg = loaded.config
    names = check_names(cfg, controllers, str(config))
    system = build_system(cfg)
    sp = sim_plant(system.sampled)
    Ts, fs = system.Ts, 1 / system.Ts
    V_s = cfg.plant.V_s if cfg.plant.V_s is not None else float("inf")
    if system.sampled.continuous:
        from nanotune.errors import ConfigError

        raise ConfigError("simulate runs the sampled controller: use analysis.domain hybrid or discrete",
                          str(config), "analysis.domain")
    if system.plant.Ts is not None:
        from nanotune.errors import ConfigError

        raise ConfigError("simulate needs a continuous plant model (it propagates the plant between samples)",
                          str(config), "plant.Ts")
    alias = {n.name: n.aliasing is not None for n in cfg.noise}
    k_tr = int(round(TRANSIENT_S / Ts))
    K = k_tr + int(round(duration / Ts))
    k_step = int(round(1e-3 / Ts))
    K_step = k_step + int(round(20e-3 / Ts))
    res, runs, interrupted = {}, {}, False
    t0 = time.perf_counter()
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                  TimeRemainingColumn(), console=console) as prog:
        try:
            for name in names:
                task = prog.add_task(f"{name}: step + noise, {realizations} x {duration:g} s", total=K + K_step)
                ctrl = build_controller(cfg.controllers[name], system.plant, Ts)
                a = analyse(system, ctrl, name)
                ref = np.zeros(K_step)
                ref[k_step:] = step_m
                st = simulate(sp, ctrl, K_step, V_s, ref=ref)
                prog.update(task, completed=K_step)
                nz = simulate(sp, ctrl, K, V_s, sources=system.sources, aliasing=alias, seed=seed,
                              progress=lambda k, task=task: prog.update(task, completed=K_step + k),
                              realizations=realizations, store_u=False)
                e = nz.e[k_tr:]
                srcs = [s.name for s in system.sources] + ["total"]
                per = len(srcs)
                sim_rms, unc, psd = {}, {}, {}
                for j, nm in enumerate(srcs):
                    Ps, ms = [], []
                    for rr in range(realizations):
                        f, P = welch_psd(e[:, rr * per + j], fs, system.f1_hz)
                        Ps.append(P)
                        ms.append(band_rms(f, P, system.f1_hz, system.f2_hz) ** 2)
                    P = np.mean(Ps, axis=0)
                    sim_rms[nm] = band_rms(f, P, system.f1_hz, system.f2_hz)
                    # independent realisations: relative standard uncertainty of the rms
                    unc[nm] = (float(0.5 * np.std(ms, ddof=1) / np.mean(ms) / np.sqrt(realizations))
                               if realizations > 1 else rms_uncertainty(e[:, j]))
                    psd[nm] = (f, P)
                fig = step_figures(st.t, st.e[:, 0], st.u[:, 0], k_step * Ts, step_m)
                res[name] = {**fig, "saturated": bool(st.saturated.any() or nz.saturated.any()),
                             "saturated_step": bool(st.saturated.any()), "saturated_noise": bool(nz.saturated.any()),
                             "rms_sim_m": sim_rms, "rms_deb_m": dict(a.budget.rms_m), "rms_sim_rel_uncertainty": unc,
                             "duration_s": duration, "realizations": realizations,
                             "effective_duration_s": duration * realizations, "step_m": step_m}
                runs[name] = {"step": st, "noise": e[:, per - 1:per], "psd": psd, "analysis": a, "t_step": k_step * Ts}
        except KeyboardInterrupt:
            interrupted = True
    if not res:
        console.print("[red]interrupted before any controller finished[/red]")
        return 130
    dest = out_dir(config, out, "_simulate")
    doc = {"controllers": res, "band_hz": [system.f1_hz, system.f2_hz], "seed": seed, "Ts": Ts,
           "transient_discarded_s": TRANSIENT_S, "interrupted": interrupted,
           "elapsed_s": time.perf_counter() - t0}
    with atomic_folder(dest) as tmp:
        write_json(tmp / "simulate.json", doc)
        write_json(tmp / "provenance.json", provenance(loaded.sha256, str(config), "simulate"))
        simplots.plot_steps(runs, Ts, tmp / "step_response.png")
        simplots.plot_histograms(runs, Ts, tmp / "position_histogram.png")
        simplots.plot_sim_vs_budget(runs, system, tmp / "cumulative_sim_vs_budget.png")
    t = Table(title="simulated against predicted rms [nm] over "
                    f"[{system.f1_hz:g}, {system.f2_hz:g}] Hz" + (" — INTERRUPTED" if interrupted else ""))
    for c in ("controller", "source", "simulated", "budget", "diff", "± (1σ stat.)"):
        t.add_column(c, justify="left" if c in ("controller", "source") else "right")
    for name, r in res.items():
        for src, v in r["rms_sim_m"].items():
            d = r["rms_deb_m"][src]
            t.add_row(name, src, f"{v * 1e9:.4f}", f"{d * 1e9:.4f}", f"{(v / d - 1) * 100:+.1f} %",
                      f"{r['rms_sim_rel_uncertainty'][src] * 100:.1f} %")
    console.print(t)
    s = Table(title=f"step of {step_m * 1e9:g} nm")
    for c in ("controller", "rise 10-90 % [ms]", "overshoot [%]", "settling 2 % [ms]", "u peak [V]", "saturated"):
        s.add_column(c, justify="right")
    for name, r in res.items():
        s.add_row(name, f"{r['rise_time_s'] * 1e3:.3f}", f"{r['overshoot_pct']:.1f}", f"{r['settling_time_s'] * 1e3:.2f}",
                  f"{r['u_peak_v']:.2f}", "yes" if r["saturated"] else "no")
    console.print(s)
    console.print(f"results written to {dest}/")
    return 130 if interrupted else 0
