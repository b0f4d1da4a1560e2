"""The defaults and descriptions of every command's options: plain data, no pydantic.

The command line reads its flags' defaults and help from here (``nanotune --help`` then imports
no validation library); :mod:`nanotune.runs.options` builds its typed, bounded models from the same
entries, so each default and each description is written once.
"""

from __future__ import annotations

from typing import Any, NamedTuple

#: the default of an option that has none (pydantic's required marker)
REQUIRED = ...


class Flag(NamedTuple):
    """One option: its default (:data:`REQUIRED` for none) and its description (units included)."""

    default: Any
    description: str


FLAGS: dict[str, dict[str, Flag]] = {
    "budget": {
        "controller": Flag(None, "controller names (default: all)"),
        "strict": Flag(False, "an unstable (or stability-unknown) controller fails the run (exit 1)"),
    },
    "optimize": {
        "controller": Flag(None, "controller to tune (default: the first lqg_i, else the first with varied "
                                 "parameters)"),
        "starts": Flag(1, "starts (the config's plus Sobol points)"),
        "seed": Flag(0, "random seed (0 ... 2^32 - 1)"),
        "workers": Flag(1, "parallel processes"),
        "max_iter": Flag(500, "iteration limit per start"),
        "strict": Flag(False, "an unmet target fails the run (exit 1)"),
        "gradient": Flag("exact", "exact: the cost's exact gradient where it has one; fd: finite differences "
                                  "throughout"),
        "scheduler": Flag(None, "Dask scheduler address for the starts (the command line's default: "
                                "$DASK_SCHEDULER_ADDRESS; the local pool if unset)"),
    },
    "fit": {
        "current": Flag(None, "FRF CSV of u_pwm -> i_vca (replaces fit.measurements)"),
        "position": Flag(None, "FRF CSV(s) of u -> x (replace fit.measurements; several: one stage, shared poles)"),
        "model": Flag(None, "model (default: fit.model); modal or rational for any stage"),
        "modes": Flag("auto", "modal: the number of modes, or auto (1 to 8 by the lowest BIC)"),
        "rigid_body": Flag(None, "modal: a rigid-body term (default: when the FRF falls at 40 dB/decade at its low "
                                 "end)"),
        "lag": Flag(None, "modal: an actuator lag (a first-order pole, fitted; default: with and without, the lower "
                          "BIC kept)"),
        "poles": Flag(None, "rational: the number of poles"),
        "zeros": Flag(None, "rational: the number of zeros"),
        "measured": Flag(None, "what the FRFs contain (default: the config's frd plant's, else continuous): sampled "
                               "ones are fitted through the exact hold and sampling at sampling.Ts"),
        "starts": Flag(1, "starts"),
        "seed": Flag(0, "random seed (0 ... 2^32 - 1)"),
        "strict": Flag(False, "an identifiability warning fails the run (exit 1)"),
        "band_hz": Flag(None, "LO HI: the band every FRF is fitted in, Hz (default: each one's trusted band, from its "
                              "coherence and std)"),
    },
    "simulate": {
        "controller": Flag(None, "controller names (default: all)"),
        "duration": Flag(5.0, "noise record per realisation, s"),
        "realizations": Flag(12, "independent noise realisations"),
        "step_m": Flag(1e-08, "reference step, m (non-zero)"),
        "seed": Flag(0, "random seed (0 ... 2^32 - 1)"),
        "oversample": Flag(8, "instants per sample period at which the continuous position error is recorded"),
        "step_window": Flag(None, "length of the step run after the step, s (default: 20 / closed-loop bandwidth)"),
        "reference": Flag(None, "track a periodic reference instead of the step and noise runs: triangle (modified, "
                                "Eielsen et al. Sec. IV-B), sine, a CSV file of one period (time or phase, value), or move: the "
                                "config's reference move with its feedforward and every noise source"),
        "f_p": Flag(None, "its fundamental frequency, Hz (default: the repetitive controller's)"),
        "encoder_correction": Flag(None, "with --reference move: an encoder.json of nanotune encoder fit; the "
                                         "periodic sources' signals are corrected with it, as the target would"),
        "amplitude": Flag(1e-06, "its amplitude, m"),
        "smooth": Flag(0.1, "triangle: fraction of each period replaced by an interpolating polynomial"),
        "periods": Flag(30, "periods to simulate (the last is the steady state)"),
    },
    "robust": {
        "controller": Flag(None, "controller (default: the first)"),
        "samples": Flag(None, "drawn plants (default: robust.samples or 100)"),
        "spread": Flag(None, "relative half-width (default 0.15)"),
        "parameters": Flag(None, "plant parameters to vary (default: all physical ones)"),
        "seed": Flag(0, "random seed (0 ... 2^32 - 1)"),
        "workers": Flag(1, "parallel processes"),
        "scheduler": Flag(None, "Dask scheduler address for the draws (the command line's default: "
                                "$DASK_SCHEDULER_ADDRESS; the local pool if unset)"),
        "min_stable": Flag(0.95, "below this stable fraction the run fails (exit 1)"),
        "frd": Flag(None, "measured FRF files of the stage: the nominal controller on each, side by side (instead of "
                          "drawn plants)"),
        "frd_measured": Flag("sampled", "what the --frd files contain: sampled (hold, delays and filters inside) or "
                                        "continuous (an analyser's FRF of the analogue plant)"),
        "frd_integrators": Flag("auto", "the --frd files' integrators (poles at s = 0): a whole number, or auto (from "
                                        "the slope of their lowest coherent decade)"),
        "frd_sign": Flag(1, "-1 turns --frd files recorded with the opposite sign"),
    },
    "export": {
        "controller": Flag(None, "controller names (default: all)"),
        "precision": Flag("double", "the C code's scalar type, nanotune_NAME_real"),
        "check": Flag(False, "compile the C and compare it with nanotune's controller"),
    },
    "excite": {
        "kind": Flag("multisine", "multisine, chirp or noise"),
        "f_min_hz": Flag(REQUIRED, "lowest excited frequency, Hz"),
        "f_max_hz": Flag(REQUIRED, "highest excited frequency, Hz (below Nyquist)"),
        "fs_hz": Flag(REQUIRED, "sample rate of the target, Hz"),
        "period_s": Flag(1.0, "period, s (a whole number of samples; lines every 1/period_s Hz); noise: record = "
                              "period_s x periods"),
        "periods": Flag(10, "periods in the record (the first is the transient frf drops)"),
        "amplitude": Flag(1.0, "peak of the signal, in the input's unit (V; 1e-12 to 1e12)"),
        "phases": Flag("schroeder", "multisine phases: schroeder, minimized (schroeder and clipping) or random"),
        "spacing": Flag("linear", "multisine lines: every line of the band or log-spaced"),
        "lines_per_decade": Flag(50, "log spacing: lines per decade"),
        "shape": Flag(None, "CSV of frequency_hz, gain: relative amplitude against frequency"),
        "seed": Flag(0, "random seed (0 ... 2^32 - 1)"),
    },
    "trajectory": {
        "distance_m": Flag(REQUIRED, "distance of the move, in the plant's position unit (signed)"),
        "v_max": Flag(REQUIRED, "velocity limit, position unit per s"),
        "a_max": Flag(REQUIRED, "acceleration limit, per s^2"),
        "j_max": Flag(REQUIRED, "jerk limit, per s^3"),
        "s_max": Flag(None, "snap limit, per s^4: a fourth-order (snap-limited) profile (default: third order)"),
        "ts": Flag(REQUIRED, "sample time of the profile, s (the controller's Ts)"),
        "dwell_s": Flag(0.0, "time at rest after the move, s"),
    },
    "frf": {
        "input": Flag(REQUIRED, "the input signal (CSV column, or .mat var / var:k)"),
        "output": Flag((), "output signal(s); several share the input"),
        "fs_hz": Flag(None, "sample rate, Hz (default: from the time_s column)"),
        "time": Flag(None, "the time column or variable (default time_s)"),
        "period_s": Flag(None, "period of a periodic excitation, s: average whole periods (else Welch's H1/H2)"),
        "skip_periods": Flag(1, "leading periods dropped (transient)"),
        "nperseg": Flag(None, "Welch segment length (default: the record in 4 segments; --like matlab: 8 segments)"),
        "window": Flag(None, "Welch window: hann, hamming, blackman, ... (periodic, as scipy's), NAME-symmetric (as "
                             "MATLAB's hann(N)), or any scipy.signal.get_window name (default hann; --like matlab: "
                             "hamming-symmetric)"),
        "estimator": Flag("h1", "h1 (unbiased by output noise) or h2 (by input noise)"),
        "noverlap": Flag(None, "Welch segment overlap, samples (default: half a segment)"),
        "detrend": Flag(None, "each segment's trend removed: none, constant (its mean) or linear (default constant; "
                              "--like matlab: none)"),
        "nfft": Flag(None, "FFT length, samples, at least the segment (default: the segment; --like matlab: "
                           "max(256, the next power of 2))"),
        "like": Flag(None, "matlab: tfestimate's and mscohere's defaults exactly (symmetric Hamming window, no "
                           "detrending, 8 segments overlapping by half, nfft max(256, 2^nextpow2))"),
    },
}


__all__ = ["FLAGS", "REQUIRED", "Flag"]
