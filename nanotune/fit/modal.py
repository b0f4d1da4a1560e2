"""A model of any stage from its FRF, with no start values: vector fitting, then least squares.

Start: vector fitting (Gustavsen and Semlyen 1999, the real-valued form with pole relocation
through the zeros of ``sigma``, unstable poles flipped into the left half plane) on the measured
FRF with its delay taken out, for a grid of candidate delays; the best candidate's complex pole
pairs and residues give each mode's frequency, damping and static compliance (the residue's
``s`` part, which a modal model does not have, is dropped). Written here rather than taken from
scikit-rf's ``VectorFitting``, which fits S-parameters of networks and would add a dependency
(and its own conventions for a delay and a rigid body) for the hundred lines it takes.

Refinement: the least squares of :mod:`nanotune.fit.solve` on the log residual (coherence or
per-line-noise weighting, the ``sqrt(delta ln f)`` emphasis) over every mode's frequency,
damping and gain, the rigid-body gain and the delay, with stable poles by construction (the
parameters are positive frequencies and dampings); standard errors and identifiability as for
the grey box. Several FRFs (positions of one stage) share the frequencies, dampings and the delay;
each has its own gains (``mode1.gain@2`` for the second file).

A sampled measurement (from the target's command to its sampled measurement) is fitted through
the exact zero-order-hold discretisation of the model with its delay, which is how the sampled
loop will see the fitted plant: the fitted ``delay_s`` is then the computation and transport
delay alone, not the hold's half sample.

``--modes auto`` fits 1 to ``max_modes`` modes (each with and without an actuator lag unless
``lag`` says) and keeps the model with the lowest Bayesian information criterion ``BIC = m
ln(RSS/m) + k ln m`` (``m`` real residuals, ``k`` parameters, ``RSS`` the noise-weighted
residual); it stops two orders past the lowest BIC, and every candidate is reported.

The rational fit (``--model rational``) starts the same way: :mod:`nanotune.fit.rational`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from nanotune.analysis.loop import SampledPlant
from nanotune.analysis.measured import estimated_integrators
from nanotune.errors import FitError
from nanotune.fit.problem import Measurement, ResponseFit, point_weights
from nanotune.fit.selection import clean, departures, distortion, parameter_flags
from nanotune.fit.solve import FitResult, fit
from nanotune.params import Parameter, ParameterSet
from nanotune.plant.modal import ModalModel, Mode, sampled_modal_response
from nanotune.plant.statespace import freqresp_matrices

#: vector-fitting iterations (pole relocations) per start
VF_ITERATIONS = 12
#: candidate delays of the start: this many from 0 to one period of the highest measured frequency
DELAY_CANDIDATES = 25
#: the refinement's bounds: a mode's frequency within this factor of its start, damping and gains
FREQ_FACTOR, ZETA_RANGE, GAIN_DECADES = 1.5, (1e-4, 2.0), 3.0
#: the most modes ``--modes auto`` tries, and how many orders past the lowest BIC it goes before it stops
MAX_AUTO_MODES, AUTO_PATIENCE = 8, 2
#: a fitted actuator lag starts at this multiple of the highest measured frequency, and stays below LAG_FACTOR times it
LAG_START, LAG_FACTOR = 2.0, 100.0


# ---------------------------------------------------------------- vector fitting

def _basis(s: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """The real-valued partial-fraction basis of vector fitting.

    ``1/(s-a)`` for a real pole, ``1/(s-a) + 1/(s-a*)`` and ``j/(s-a) - j/(s-a*)`` for a pair (``a``
    with positive imaginary part).
    """
    cols = []
    for a in poles:
        if abs(a.imag) < 1e-12 * abs(a):
            cols.append(1.0 / (s - a.real))
        else:
            cols += [1.0 / (s - a) + 1.0 / (s - np.conj(a)), 1j / (s - a) - 1j / (s - np.conj(a))]
    return np.column_stack(cols) if cols else np.zeros((s.size, 0), dtype=complex)


def _lstsq(M: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted real least squares of the complex system ``M x = b`` (columns normalised)."""
    A = np.vstack([(M * w[:, None]).real, (M * w[:, None]).imag])
    rhs = np.concatenate([(b * w).real, (b * w).imag])
    norms = np.linalg.norm(A, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    x = np.linalg.lstsq(A / norms, rhs, rcond=None)[0]
    return x / norms


def _relocate(poles: np.ndarray, ct: np.ndarray) -> np.ndarray:
    """The zeros of ``sigma = 1 + sum ct phi``: eigenvalues of ``A - b ct'`` in the real block form."""
    n = ct.size
    A = np.zeros((n, n))
    b = np.zeros(n)
    k = 0
    for a in poles:
        if abs(a.imag) < 1e-12 * abs(a):
            A[k, k] = a.real
            b[k] = 1.0
            k += 1
        else:
            A[k:k + 2, k:k + 2] = [[a.real, a.imag], [-a.imag, a.real]]
            b[k] = 2.0
            k += 2
    z = np.linalg.eigvals(A - np.outer(b, ct))
    z = np.where(z.real > 0, -np.conj(z), z)  # unstable poles flipped into the left half plane
    z = z[z.imag >= -1e-9 * np.abs(z)]  # one of each pair
    return np.array(sorted(z, key=lambda a: abs(a)), dtype=complex)


def vector_fit(s: np.ndarray, H: np.ndarray, poles: np.ndarray, w: np.ndarray, constant: bool = True,
               rigid: bool = False, iterations: int = VF_ITERATIONS) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Vector fitting of ``H(s) ~ sum r_k/(s - a_k) + d (+ g_r/s^2)``.

    Parameters
    ----------
    s : numpy.ndarray
        ``j 2 pi f`` (rad/s).
    H : numpy.ndarray
        The data.
    poles : numpy.ndarray
        Start poles (one of each pair, positive imaginary part; real ones real).
    w : numpy.ndarray
        Point weights.
    constant : bool
        Fit ``d``.
    rigid : bool
        A rigid-body term ``g_r / s^2`` with its double pole at 0 fixed.
    iterations : int
        Pole relocations.

    Returns
    -------
    poles : numpy.ndarray
        Stable poles (one of each pair).
    residues : numpy.ndarray
        The residue of each (for ``1/(s - a)``, complex for a pair).
    d : float
        The constant.
    rigid_gain : float
        ``g_r`` (0 without ``rigid``).
    """
    w = np.asarray(w, dtype=float) / np.abs(H)  # a relative fit: every decade of |H| counts
    extra = [np.ones_like(s)] * constant + [1.0 / (s * s)] * rigid
    # sigma H has, with a rigid body, a 1/s term (g_r/s^2 times sigma's 1/(s - a) terms): in the relocation's basis
    relocation = extra + [1.0 / s] * rigid
    for _ in range(iterations):
        Phi = _basis(s, poles)
        M = np.column_stack([Phi, *relocation, -H[:, None] * Phi])
        x = _lstsq(M, H, w)
        ct = x[Phi.shape[1] + len(relocation):]
        if not np.all(np.isfinite(ct)):
            break
        new = _relocate(poles, ct)
        if new.size != poles.size:
            break
        poles = new
    Phi = _basis(s, poles)
    x = _lstsq(np.column_stack([Phi, *extra]), H, w)
    res, k = [], 0
    for a in poles:
        if abs(a.imag) < 1e-12 * abs(a):
            res.append(complex(x[k]))
            k += 1
        else:
            res.append(complex(x[k], x[k + 1]))  # c1 phi1 + c2 phi2 = (c1 + j c2)/(s - a) + conj
            k += 2
    d = float(x[k]) if constant else 0.0
    g_r = float(x[k + int(constant)]) if rigid else 0.0
    return poles, np.array(res, dtype=complex), d, g_r


def start_poles(f_min: float, f_max: float, pairs: int, real: int = 0) -> np.ndarray:
    """Vector fitting's start: ``pairs`` lightly damped pairs spaced linearly over the band, ``real`` real poles.

    Linear spacing, as Gustavsen and Semlyen recommend for resonant responses: log-spaced starts
    leave a pair in the lowest decades, where a rigid body or a flat compliance hides it, and the
    relocation does not move it out.
    """
    wn = 2 * np.pi * np.linspace(f_min, f_max, pairs + 1)[1:] if pairs else np.zeros(0)
    out = [complex(-w / 100.0, w) for w in wn]
    out += [complex(-2 * np.pi * f, 0.0) for f in np.logspace(np.log10(f_min), np.log10(f_max), real + 2)[1:-1]]
    return np.array(out, dtype=complex)


def modes_of(poles: np.ndarray, residues: np.ndarray) -> list[Mode]:
    """Each complex pair as a mode: ``f = |a|/2 pi``, ``zeta = -Re a/|a|``, ``gain = -2 Re(r a*)/|a|^2``."""
    out = []
    for a, r in zip(poles, residues, strict=True):
        if abs(a.imag) < 1e-12 * abs(a):
            continue
        w = abs(a)
        g = -2.0 * (r * np.conj(a)).real / (w * w)
        out.append(Mode(w / (2 * np.pi), -a.real / w, g))
    return sorted(out, key=lambda m: m.f_hz)


# ---------------------------------------------------------------- the refinement problems

def zoh(f_hz: np.ndarray, Ts: float) -> np.ndarray:
    """The hold's ``(1 - e^{-j w Ts})/(j w Ts)`` (the single-frequency part of a sampled response)."""
    wT = 2 * np.pi * np.asarray(f_hz, dtype=float) * Ts
    return np.where(wT > 0, (1 - np.exp(-1j * wT)) / (1j * np.where(wT > 0, wT, 1.0)), 1.0)


def sampled_response(plant, f_hz: np.ndarray, Ts: float) -> np.ndarray:
    """A continuous plant's exact ZOH-sampled response at ``f_hz`` (its delay included): what a sampled measurement sees."""
    d = SampledPlant(plant, Ts, (None,), "discrete", plant.delay_s, False).discrete()
    z = np.exp(2j * np.pi * np.asarray(f_hz, dtype=float) * Ts)
    return freqresp_matrices(d.A, d.B, d.C[1:2], d.D[1:2], z)[:, 0, 0]


class ModalFit(ResponseFit):
    """The refinement of a modal model (see the module docstring).

    Parameters
    ----------
    start : ModalModel
        The start (its modes' gain signs are kept).
    gains : list of list
        Per measurement the start gain of every mode (the first measurement's are ``start``'s).
    rigid_gains : list
        Per measurement the start rigid-body gain (``None`` without a rigid body).
    measurements : list of Measurement
        The data.
    Ts : float or None
        Sample time of a sampled measurement, s (``None``: continuous measurements).
    delay_max_s : float
        Upper bound of the delay, s.
    weighting, emphasis : str
        See :func:`nanotune.fit.problem.point_weights`.
    fit_delay : bool
        Fit the delay (else it stays at ``start.delay_s``).
    lag_bounds_hz : tuple, optional
        Fit an actuator lag (``lag_hz``, start ``start.lag_hz``) within these bounds, Hz.
    """

    #: a model with a mode the data do not hold drifts along a flat valley: stop it early (its BIC tells)
    solver_tolerance, nfev_per_parameter = 1e-10, 30

    def __init__(self, start: ModalModel, gains: list, rigid_gains: list, measurements: list[Measurement],
                 Ts: float | None, delay_max_s: float, weighting: str = "auto", emphasis: str = "log",
                 fit_delay: bool = True, lag_bounds_hz: tuple | None = None) -> None:
        params = []
        top = 0.5 / Ts * (1 - 1e-3) if Ts is not None else np.inf  # a sampled measurement shows no mode above Nyquist
        for i, m in enumerate(start.modes, 1):
            f0 = min(m.f_hz, top * (1 - 1e-6))
            params += [Parameter(f"mode{i}.f_hz", f0, True, f0 / FREQ_FACTOR, min(f0 * FREQ_FACTOR, top)),
                       Parameter(f"mode{i}.zeta", float(np.clip(m.zeta, *ZETA_RANGE)), True, *ZETA_RANGE)]
        self.signs = []
        for k, (gk, rk) in enumerate(zip(gains, rigid_gains, strict=True)):
            tag = "" if k == 0 else f"@{k + 1}"
            for i, g in enumerate(gk, 1):
                params.append(gain_parameter(f"mode{i}.gain{tag}", g))
            if rk is not None:
                params.append(gain_parameter(f"rigid.gain{tag}", rk))
            self.signs.append(([float(np.sign(g) or 1.0) for g in gk], None if rk is None else float(np.sign(rk) or 1)))
        if lag_bounds_hz is not None:
            params.append(Parameter("lag_hz", float(np.clip(start.lag_hz, *lag_bounds_hz)), True, *lag_bounds_hz))
        if fit_delay:
            params.append(Parameter("delay_s", float(np.clip(start.delay_s, 0.0, delay_max_s)), True, 0.0,
                                    delay_max_s, log=False))
        self.n_modes = len(start.modes)
        self.rigid = start.rigid_gain is not None
        self.fixed_delay = start.delay_s
        self.Ts = Ts
        super().__init__(ParameterSet(tuple(params)), measurements, "modal", "log", weighting, emphasis)
        self.which = np.concatenate([np.full(m.frf.f_hz.size, k) for k, m in enumerate(measurements)])

    def models(self, x: np.ndarray) -> list[ModalModel]:
        """The modal model of each measurement for a parameter vector."""
        v = self.space.values(x)
        delay = v.get("delay_s", self.fixed_delay)
        out = []
        for k, (sg, sr) in enumerate(self.signs):
            tag = "" if k == 0 else f"@{k + 1}"
            modes = tuple(Mode(v[f"mode{i}.f_hz"], v[f"mode{i}.zeta"], sg[i - 1] * v[f"mode{i}.gain{tag}"])
                          for i in range(1, self.n_modes + 1))
            rg = sr * v[f"rigid.gain{tag}"] if sr is not None else None
            out.append(ModalModel(modes, rg, 0.0, v.get("lag_hz"), delay))
        return out

    def model_response(self, x: np.ndarray, f_hz: np.ndarray | None = None, out: np.ndarray | None = None,
                       model: str | None = None) -> np.ndarray:
        """The model's FRF at the data points (``out``: measurement index per frequency), the hold included for a sampled one."""
        f = self.f if f_hz is None else np.asarray(f_hz, dtype=float)
        which = self.which if out is None else np.asarray(out)
        H = np.zeros(f.size, dtype=complex)
        for k, mdl in enumerate(self.models(x)):
            sel = which == k
            if not sel.any():
                continue
            H[sel] = (sampled_modal_response(mdl, f[sel], self.Ts) if self.Ts is not None
                      else mdl.response(f[sel]))
        return H


def gain_parameter(name: str, g: float) -> Parameter:
    """A gain's magnitude as a log-varied parameter, :data:`GAIN_DECADES` either side of its start (the sign kept apart)."""
    a = max(abs(g), 1e-300)
    return Parameter(name, a, True, a * 10.0 ** -GAIN_DECADES, a * 10.0 ** GAIN_DECADES)


# ---------------------------------------------------------------- modal fit

@dataclass
class ModalFitResult:
    """A modal fit: the refined fit and its models.

    Attributes
    ----------
    fit : FitResult
        Values, standard errors, identifiability, residuals.
    models : list of ModalModel
        The fitted model of each measurement (the first is the plant's).
    problem : ModalFit
        The refinement problem (its data and weights).
    bic : float
        ``m ln(RSS/m) + k ln m`` of the fit.
    departures : list of dict
        Bands where the model leaves the measurement's uncertainty (``std`` column), per file.
    candidates : list of dict
        ``--modes auto``: every order tried (``modes``, ``bic``, ``residual_rms_db``,
        ``residual_rms_deg``, ``flagged``, ``chosen``).
    flags : dict
        Per fitted parameter its flags (:func:`nanotune.fit.selection.parameter_flags`).
    distortion : dict or None
        What the residual holds beyond the noise (:func:`nanotune.fit.selection.distortion`).
    warnings : list of str
        About the choice: no model without a flagged mode, the BIC still falling at the cap.
    """

    fit: FitResult
    models: list
    problem: ModalFit
    bic: float
    departures: list
    candidates: list
    flags: dict
    distortion: dict | None
    warnings: list


def _start(meas: list[Measurement], n_modes: int, rigid: bool, Ts: float | None, w: np.ndarray
           ) -> tuple[ModalModel, list, list]:
    """The vector-fitting start: the best candidate delay's modes (from the first file), each file's gains."""
    f = np.concatenate([m.frf.f_hz for m in meas])
    fmax = float(f.max())
    s0, H0 = 2j * np.pi * meas[0].frf.f_hz, meas[0].frf.H
    if Ts is not None:
        H0 = H0 / zoh(meas[0].frf.f_hz, Ts)
    w0 = w[:meas[0].frf.f_hz.size]
    poles0 = start_poles(float(f.min()), fmax, n_modes)
    best = None
    for tau in np.linspace(0.0, 1.0 / fmax, DELAY_CANDIDATES):
        Hd = H0 * np.exp(s0 * tau)
        poles, res, _, g_r = vector_fit(s0, Hd, poles0, w0, constant=True, rigid=rigid)
        modes = modes_of(poles, res)
        if len(modes) != n_modes:
            continue
        mdl = ModalModel(tuple(modes), g_r if rigid else None, 0.0, None, float(tau))
        err = float(np.sum(np.abs(np.log(mdl.response(meas[0].frf.f_hz) * (zoh(meas[0].frf.f_hz, Ts) if Ts else 1)
                                         / meas[0].frf.H)) ** 2 * w0 ** 2))
        if np.isfinite(err) and (best is None or err < best[0]):
            best = (err, mdl, poles)
    if best is None:
        raise FitError(f"vector fitting found no {n_modes} lightly damped mode(s) in the data: try fewer modes")
    _, mdl, poles = best
    gains, rigid_gains = [], []
    for m in meas:  # each file's gains on the shared poles (a linear fit)
        sk, Hk = 2j * np.pi * m.frf.f_hz, m.frf.H
        if Ts is not None:
            Hk = Hk / zoh(m.frf.f_hz, Ts)
        Hk = Hk * np.exp(sk * mdl.delay_s)
        _, res, _, g_r = vector_fit(sk, Hk, poles, np.ones(sk.size), constant=True, rigid=rigid, iterations=0)
        gains.append([g.gain for g in modes_of(poles, res)])
        rigid_gains.append(g_r if rigid else None)
    return mdl, gains, rigid_gains


def _bic(p: ModalFit, r: FitResult) -> float:
    res = p.residual(r.x) / np.concatenate([p.w_design, p.w_design])
    m, k = res.size, r.x.size
    return float(m * np.log(max(np.sum(res ** 2), 1e-300) / m) + k * np.log(m))


def fit_modal(meas: list[Measurement], n_modes: int | str, rigid: bool | None = None, Ts: float | None = None,
              weighting: str = "auto", emphasis: str = "log", starts: int = 1, seed: int = 0,
              max_modes: int = MAX_AUTO_MODES, lag: bool | None = None, progress=None,
              evaluations=None) -> ModalFitResult:
    """Fit a modal model to measured FRFs (see the module docstring).

    Parameters
    ----------
    meas : list of Measurement
        Position FRFs (m/V) of one stage.
    n_modes : int or "auto"
        Modes to fit, or ``auto``: 1 to ``max_modes`` by the lowest BIC.
    rigid : bool, optional
        A rigid body; ``None``: when the lowest half decade falls at 40 dB/decade.
    Ts : float, optional
        Sample time of sampled measurements, s (``None``: continuous ones).
    weighting, emphasis : str
        Point weights.
    starts : int
        Least-squares starts (the first from vector fitting).
    seed : int
        Seed of the further starts.
    max_modes : int
        The most modes ``auto`` tries.
    lag : bool, optional
        Fit an actuator lag (a first-order pole, ``lag_hz``); ``None``: with ``auto``, the orders
        without and then the chosen one with a lag; at a fixed order both; the lower BIC kept.
    progress : callable, optional
        ``progress(done, total)`` per model tried.
    evaluations : callable, optional
        ``evaluations(nfev)`` during a model's least squares (:func:`~nanotune.fit.solve.fit`).

    Returns
    -------
    ModalFitResult
        The fit (the chosen model's with ``auto``).
    """
    if rigid is None:
        frf0 = meas[0].frf
        rigid = estimated_integrators(frf0.f_hz, frf0.H, frf0.coherence, frf0.std)[0] == 2
    orders = list(range(1, max_modes + 1)) if n_modes == "auto" else [int(n_modes)]
    search = _Search(meas, rigid, Ts, weighting, emphasis, starts, seed, evaluations)
    # the orders first, without a lag (an actuator lag is one real pole: it changes the order's choice
    # little); then the lag on the chosen order -- half the fits of trying both on every order
    total = len(orders) + (1 if lag is None else 0)
    first = [False] if lag is None else [bool(lag)]
    if lag is None and len(orders) == 1:
        first, total = [False, True], 2
    done = 0
    try:
        for n in orders:
            best = search.best()
            if best is not None and n - best[1][0] > AUTO_PATIENCE:
                break  # AUTO_PATIENCE orders past the best without a lower BIC: more modes fit noise
            for with_lag in first:
                search.candidate(n, with_lag, single=len(orders) * len(first) == 1)
                done += 1
                if progress is not None:
                    progress(done, total)
        best = search.best()
        if lag is None and len(orders) > 1 and best is not None:
            search.candidate(best[1][0], True, single=False)
            if progress is not None:
                progress(total, total)
    except KeyboardInterrupt:  # Ctrl-C between models: the best so far, marked interrupted
        if not search.results:
            raise
        search.interrupted = True
    return search.result(n_modes, orders)


class _Search:
    """The candidates of :func:`fit_modal`: each order (and lag) fitted, flagged, and the choice among them."""

    def __init__(self, meas, rigid, Ts, weighting, emphasis, starts, seed, evaluations) -> None:
        self.meas, self.rigid, self.Ts = meas, rigid, Ts
        self.weighting, self.emphasis, self.starts, self.seed, self.evaluations = (weighting, emphasis, starts, seed,
                                                                                   evaluations)
        f_all = np.concatenate([m.frf.f_hz for m in meas])
        self.fmin, self.fmax = float(f_all.min()), float(f_all.max())
        self.w_probe = np.concatenate([point_weights(m.frf, m.weight, weighting, emphasis) for m in meas])
        self.starts_by_order: dict = {}
        self.cands: list = []
        self.results: list = []
        self.interrupted = False

    def candidate(self, n: int, with_lag: bool, single: bool) -> None:
        """Fit ``n`` modes (with a lag) and record it (an order that cannot be fitted is a candidate with its error)."""
        try:
            if n not in self.starts_by_order:
                self.starts_by_order[n] = _start(self.meas, n, self.rigid, self.Ts, self.w_probe)
            start, gains, rgains = self.starts_by_order[n]
            if with_lag:
                start = replace(start, lag_hz=LAG_START * self.fmax)
            p = ModalFit(start, gains, rgains, self.meas, self.Ts, 2.0 / self.fmax, self.weighting, self.emphasis,
                         lag_bounds_hz=(self.fmin, LAG_FACTOR * self.fmax) if with_lag else None)
            r = fit(p, self.starts, self.seed, evaluations=self.evaluations)
        except FitError as exc:
            if single:
                raise
            self.cands.append({"modes": n, "lag": with_lag, "bic": None, "error": str(exc)})
            return
        bic = _bic(p, r)
        flags = parameter_flags(p, r, self.Ts)
        self.cands.append({"modes": n, "lag": with_lag, "bic": bic, "residual_rms_db": r.residual_rms_db,
                           "residual_rms_deg": r.residual_rms_deg,
                           "flagged": sorted(f"{k}: {', '.join(v)}" for k, v in flags.items()
                                             if v and not k.startswith(("delay", "rigid")))})
        self.results.append((bic, (n, with_lag), r, p, flags))
        if r.interrupted:  # Ctrl-C inside the fit: the best model so far, marked
            raise KeyboardInterrupt

    def best(self):
        """The lowest BIC among the models without a flagged mode (else among all); ``None`` before any."""
        good = [t for t in self.results if clean(t[4])]
        return min(good or self.results, key=lambda t: t[0]) if self.results else None

    def result(self, n_modes, orders: list) -> ModalFitResult:
        """The chosen model, with its flags, distortion and the warnings about the choice."""
        if not self.results:
            raise FitError("no model could be fitted: " + "; ".join(c.get("error", "") for c in self.cands))
        warns = []
        if not any(clean(t[4]) for t in self.results):
            warns.append("every model tried has a mode the data do not hold (flagged): the lowest BIC is kept; fewer "
                         "modes, a narrower band or a better measurement")
        bic, key, r, p, flags = self.best()
        if n_modes == "auto" and key[0] == orders[-1] == max(t[1][0] for t in self.results):
            warns.append(f"the BIC still falls at the cap of {orders[-1]} modes: the stage may have more (--modes N)")
        r.interrupted = self.interrupted or any(t[2].interrupted for t in self.results)
        r.flags = flags
        _sign_gains(r, p)
        for c in self.cands:
            c["chosen"] = (c["modes"], c["lag"]) == key
        return ModalFitResult(r, p.models(r.x), p, bic, departures(p, r.x),
                              self.cands if len(self.cands) > 1 else [], flags, distortion(p, r), warns)


def _sign_gains(r: FitResult, p: ModalFit) -> None:
    """The fitted gains with their signs (the refinement varies their magnitudes)."""
    for k, (sg, sr) in enumerate(p.signs):
        tag = "" if k == 0 else f"@{k + 1}"
        for i, sign in enumerate(sg, 1):
            r.values[f"mode{i}.gain{tag}"] *= sign
        if sr is not None:
            r.values[f"rigid.gain{tag}"] *= sr


__all__ = ["MAX_AUTO_MODES", "ModalFit", "ModalFitResult", "fit_modal", "modes_of", "sampled_response",
           "start_poles", "vector_fit", "zoh"]
