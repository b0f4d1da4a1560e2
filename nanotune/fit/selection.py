"""Which modal model to believe: flags on fitted parameters, the order that does not fit noise, and distortion.

A fitted model is only as good as what the data hold. Per parameter (:func:`parameter_flags`):

- ``at bound``: it ended at a bound of its search (a mode's frequency within a factor 1.5 of its
  start, a gain within three decades): the model wants to go where it may not;
- ``stderr > 100 %``, or ``not determined``: the data do not fix it;
- ``cancelled``: a mode whose part of the response changes no measured line by more than
  :data:`CANCEL_SIGMAS` times the line's uncertainty: its standard deviation, or the fit's residual
  level where that is larger (a distortion the model does not hold), or 5 % of ``|H|`` without
  either. A pole the data cannot tell from the zero next to it, from noise, or from the distortion
  (a peak between the lines that only bends their residual);
- ``unresolved``: a mode whose half-power band ``2 zeta f`` is narrower than half the line spacing
  there: no line falls on its peak, so the lines cannot place it (a "mode" fitted between lines to
  bend their residual -- a distortion's -- has a damping of 1e-4 and a huge standard error);
- ``above Nyquist``: a mode above the Nyquist frequency of a sampled measurement, which cannot
  show one.

``--modes auto`` prefers the lowest BIC among the models without such a mode (or lag): a model whose
added mode is flagged is not preferred over the smaller one (:func:`clean`).

Deterministic distortion (:func:`distortion`): where the residual stays several standard deviations
above the noise the coherence and averages predict, across many lines, the FRF holds something a
linear model of the measured kind does not (a nonlinearity, an unmodelled delay or dynamics); it is
reported, not modelled as more modes.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nanotune.plant.modal import sampled_modal_response

#: a mode whose peak stays within this many standard deviations of the measurement is cancelled
CANCEL_SIGMAS = 5.0
#: ... or, without standard deviations, below this fraction of |H| at its frequency
CANCEL_FRACTION = 0.05
#: distortion: the residual's median over lines is this many standard deviations or more
DISTORTION_SIGMAS = 2.0


def _mode_names(n_modes: int) -> list[str]:
    return [f"mode{i}" for i in range(1, n_modes + 1)]


def parameter_flags(p, r, Ts: float | None = None) -> dict:
    """The flags of every fitted parameter (module docstring): name -> list of flags (empty when none).

    Parameters
    ----------
    p : ModalFit
        The problem (its data and models).
    r : FitResult
        Its solution.
    Ts : float, optional
        Sample time of a sampled measurement, s.

    Returns
    -------
    dict
        ``{name: [flag, ...]}`` for every parameter of ``r``.
    """
    out = {n: [] for n in r.names}
    for n in r.names:
        if r.at_bound.get(n) and not (n == "delay_s" and r.values[n] <= 0.0):  # no delay at all is a model
            out[n].append("at bound")
        se, v = r.stderr.get(n), r.values[n]
        if se is None:
            out[n].append("not determined")
        elif v and abs(se / v) > 1.0:
            out[n].append("stderr > 100 %")
    model = p.models(r.x)[0] if hasattr(p, "models") else None
    if model is None:
        return out
    frf = p.meas[0].frf
    H = p.model_response(r.x, frf.f_hz, np.zeros(frf.f_hz.size, dtype=int))
    level = float(np.median(np.abs(H - frf.H) / np.abs(frf.H)))  # the residual's spread, relative
    floor = np.maximum(frf.std if frf.std is not None else CANCEL_FRACTION * np.abs(frf.H), level * np.abs(frf.H))
    for i, m in enumerate(model.modes, 1):
        if Ts is not None and m.f_hz >= 0.5 / Ts * (1 - 1e-3):
            out[f"mode{i}.f_hz"].append("above Nyquist")
        k = int(np.clip(np.searchsorted(frf.f_hz, m.f_hz), 1, frf.f_hz.size - 1))
        if 2 * m.zeta * m.f_hz < 0.5 * (frf.f_hz[k] - frf.f_hz[k - 1]):
            out[f"mode{i}.zeta"].append("unresolved")
        alone = replace(model, modes=(m,), rigid_gain=None, feedthrough=0.0)  # its part: the terms add
        part = sampled_modal_response(alone, frf.f_hz, Ts) if Ts is not None else alone.response(frf.f_hz)
        if np.max(np.abs(part) / floor) < CANCEL_SIGMAS:
            out[f"mode{i}.gain"].append("cancelled")
    return out


def clean(flags: dict) -> bool:
    """Whether no mode and no lag of a model is flagged (the delay's and the rigid body's flags do not disqualify)."""
    return not any(f for n, f in flags.items() if n.startswith("mode") or n == "lag_hz")


def distortion(p, r) -> dict | None:
    """What the residual holds beyond the measurement's noise, where standard deviations are known.

    Parameters
    ----------
    p : ModalFit
        The problem.
    r : FitResult
        Its solution.

    Returns
    -------
    dict or None
        ``{"median_sigmas", "fraction_above_3_sigma", "lines"}``, or ``None`` without standard
        deviations or when the residual is within :data:`DISTORTION_SIGMAS` of the noise.
    """
    Hm = p.model_response(r.x)
    z = []
    for k, m in enumerate(p.meas):
        if m.frf.std is None:
            continue
        sel = p.which == k
        z.append(np.abs(Hm[sel] - m.frf.H) / np.maximum(m.frf.std, 1e-300))
    if not z:
        return None
    z = np.concatenate(z)
    med = float(np.median(z))
    if med < DISTORTION_SIGMAS:
        return None
    return {"median_sigmas": med, "fraction_above_3_sigma": float(np.mean(z > 3.0)), "lines": int(z.size)}


def departures(p, x: np.ndarray, sigmas: float = 3.0) -> list[dict]:
    """Where the model leaves a measurement's uncertainty: runs of lines with ``|H_model - H| > sigmas std``.

    Parameters
    ----------
    p : ModalFit
        The problem.
    x : numpy.ndarray
        Its solution.
    sigmas : float
        How many standard deviations.

    Returns
    -------
    list of dict
        ``{"file", "band_hz", "points", "worst_sigma"}`` per run of at least three such lines.
    """
    out = []
    Hm = p.model_response(x)
    for k, m in enumerate(p.meas):
        if m.frf.std is None:
            continue
        sel = p.which == k
        z = np.abs(Hm[sel] - m.frf.H) / np.maximum(m.frf.std, 1e-300)
        bad = z > sigmas
        i = 0
        while i < bad.size:
            if not bad[i]:
                i += 1
                continue
            j = i
            while j + 1 < bad.size and bad[j + 1]:
                j += 1
            if j - i + 1 >= 3:
                out.append({"file": m.frf.file, "band_hz": [float(m.frf.f_hz[i]), float(m.frf.f_hz[j])],
                            "points": int(j - i + 1), "worst_sigma": float(z[i:j + 1].max())})
            i = j + 1
    return out


__all__ = ["CANCEL_SIGMAS", "clean", "departures", "distortion", "parameter_flags"]
