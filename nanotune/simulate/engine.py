"""Simulation of the sampled loop with the continuous plant propagated exactly between samples.

The plant with its anti-aliasing filters is continuous; over one sample time
``Ts`` it is propagated exactly under the zero-order hold (matrix
exponential). The controller runs its discrete recursion, with the applied
(saturated at ``+-V_s``) control value fed to its estimator (``Bu`` of
:class:`~nanotune.design.controller.DiscreteController`), as on the target.

Noise sources become signals with their configured one-sided PSD (seeded):

- a ``white`` source with ``aliasing`` on a filtered sensor is continuous
  white noise (two-sided intensity ``N0/2``) driving the filter; its exact
  discrete covariance over ``Ts`` comes from Van Loan's integral, so the
  aliasing of eq. (23) happens physically rather than by the factor;
- a ``white`` ``input_voltage`` source is continuous white noise at the plant input;
- every other source is a band-limited signal at the sample rate (white:
  Gaussian with variance ``N0 f_s/2``; tables: spectral shaping by inverse
  FFT with Gaussian coefficients), the same band ``[0, f_N]`` the budget
  integrates. Into a filter it is held over the interval that ends at its
  sample, so that at sample ``k`` the measurement and the position error see
  the same value.

Per-source runs use linearity: one state column per source (that source
alone) plus one with every source, all advanced in the same loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from nanotune.analysis.loop import SampledPlant
from nanotune.design.controller import DiscreteController
from nanotune.design.riccati import process_noise_integral
from nanotune.errors import ModelError
from nanotune.noise.sources import NoiseSource
from nanotune.plant.statespace import modal_form, zoh_matrices


@dataclass(frozen=True)
class SimPlant:
    """The augmented plant (plant + filters) discretised over one sample time.

    Attributes
    ----------
    Phi, Gu : numpy.ndarray
        State transition and control input (ZOH).
    Cm : numpy.ndarray
        Sampled measurements ``[x_meas, i_meas]``, shape ``(2, n)``.
    Cx : numpy.ndarray
        True position, shape ``(1, n)``.
    columns : dict
        Per location: ``(b, d, e)`` = continuous input column, direct
        measurement feedthrough (2,), direct true-error feedthrough.
    A : numpy.ndarray
        Continuous matrix (for noise covariances).
    Ts : float
        Sample time in s.
    """

    Phi: np.ndarray
    Gu: np.ndarray
    Cm: np.ndarray
    Cx: np.ndarray
    columns: dict
    A: np.ndarray
    Ts: float


def sim_plant(sp: SampledPlant) -> SimPlant:
    """Discretise the augmented plant and describe where each noise location enters.

    Parameters
    ----------
    sp : SampledPlant
        Plant with filters and sample time.

    Returns
    -------
    SimPlant
        The discrete plant for simulation.
    """
    aug = sp.augmented()
    n = aug.A.shape[0]
    P = sp.plant
    Phi, Gu = zoh_matrices(aug.A, aug.B, sp.Ts)
    cols = {}
    # filter state index per channel (x, i), or None
    idx, j = [], P.n
    for fc in sp.filter_hz:
        idx.append(j if fc is not None else None)
        j += fc is not None
    wc = [2 * np.pi * fc if fc is not None else 0.0 for fc in sp.filter_hz]

    nu = sp.n_inputs  # the measured outputs, then the states when a state feedback measures them

    def sensor(ch: int, into_error: float) -> tuple:
        b = np.zeros(n)
        d = np.zeros(nu)
        if idx[ch] is None:
            d[ch] = 1.0
        else:
            b[idx[ch]] = wc[ch]
        return b, d, into_error

    ny = len(sp.filter_hz)
    cols["output_disturbance"] = sensor(0, 1.0)
    cols["position_sensor"] = sensor(0, 0.0)
    if ny > 1:
        cols["current_sensor"] = sensor(1, 0.0)
    cols["input_voltage"] = (aug.B[:, 0].copy(), np.zeros(nu), 0.0)
    return SimPlant(Phi, Gu, aug.C[1:], aug.C[:1], cols, aug.A, sp.Ts)


def shaped_noise(psd_fn, n: int, fs: float, rng: np.random.Generator) -> np.ndarray:
    """A Gaussian sequence with a given one-sided PSD, by inverse FFT.

    Parameters
    ----------
    psd_fn : callable
        ``psd_fn(f_hz) -> PSD`` in unit^2/Hz.
    n : int
        Number of samples.
    fs : float
        Sample rate in Hz.
    rng : numpy.random.Generator
        Random source.

    Returns
    -------
    numpy.ndarray
        Samples (unit), one-sided PSD ``psd_fn`` on ``(0, fs/2)``.
    """
    m = n + (n % 2)
    f = np.fft.rfftfreq(m, 1 / fs)
    S = np.zeros(f.size)
    S[1:-1] = psd_fn(f[1:-1])
    df = fs / m
    X = (m / 2) * np.sqrt(S * df) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    return np.fft.irfft(X, m)[:n]


def _generator(plant: SimPlant, ctrl: DiscreteController, src: NoiseSource, cols: tuple, steps: int,
               aliasing: dict, rng: np.random.Generator, fine, K: int, By: np.ndarray, du: np.ndarray,
               de: np.ndarray) -> list:
    """The noise generators of one source column (``du``, ``de`` get its direct terms in place)."""
    Ts = plant.Ts
    fs = 1 / Ts
    n, nc = plant.Phi.shape[0], ctrl.n
    b, dmeas, derr = plant.columns[src.location]
    white = src.psd.white is not None and not src.lines
    cont = white and (src.location == "input_voltage" or (aliasing.get(src.name) and np.any(b)))
    if cont and K > 1 and src.location == "input_voltage":
        # continuous white noise into the plant, drawn per sub-interval: the position between samples
        # sees the partial sums, the next sample their exact sum
        full, partial = _sub_interval_noise(plant, fine, K, np.outer(b, b) * src.psd.white / 2)
        return [(cols, "fine", np.random.default_rng(rng.integers(2**63)), (full, partial))]
    if cont:
        # continuous white noise: exact covariance of its effect over one sample (Van Loan)
        Lq = _sqrtm_psd(process_noise_integral(plant.A, np.outer(b, b) * src.psd.white / 2, Ts))
        Lq = Lq[:, np.linalg.norm(Lq, axis=0) > 1e-9 * np.linalg.norm(Lq)]
        return [(cols, "cont", rng.standard_normal((steps, Lq.shape[1])), Lq)]
    if src.lines:  # a periodic error: its harmonics as sinusoids with random phases
        t = np.arange(steps) * Ts
        seq = sum(amp * np.sin(2 * np.pi * fl * t + rng.uniform(0, 2 * np.pi)) for fl, amp in src.lines)
    elif white:
        seq = rng.standard_normal(steps) * np.sqrt(src.psd.white * src.psd.factor * fs / 2)
    else:
        seq = shaped_noise(src.psd, steps, fs, rng)
    Gb = zoh_matrices(plant.A, b[:, None], Ts)[1][:, 0] if np.any(b) else np.zeros(n)
    # a sampled signal: through a filter it is held over the interval *ending* at its sample, so
    # that the filtered measurement at sample k sees seq[k], the same value the error adds
    ahead = np.append(seq[1:], seq[-1])
    out = [(cols, "held", ahead, np.concatenate([Gb, np.zeros(nc)]))]
    if np.any(dmeas):
        out.append((cols, "held", seq, np.concatenate([np.zeros(n), By @ dmeas])))
    du[:, list(cols)] += (seq * float(ctrl.Dy[0] @ dmeas))[:, None]
    de[:, list(cols)] += (seq * derr)[:, None]
    return out


def _chunk_inputs(gens: list, k0: int, k1: int, n: int, nc: int, ncol: int, r: np.ndarray, br: np.ndarray,
                  K: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The state increments of samples ``k0 ... k1 - 1`` per column, and the intra-sample position noise."""
    W = np.zeros((k1 - k0, n + nc, ncol))
    W += (r[k0:k1, None] * br[None, :])[:, :, None]
    P_in = np.zeros((k1 - k0, K, ncol)) if K > 1 else None
    for cols, kind, data, mat in gens:
        inc = np.zeros((k1 - k0, n + nc))
        if kind == "fine":
            full, partial = mat
            xi = data.standard_normal((k1 - k0, K, full.shape[2]))  # the sub-interval draws of this chunk
            inc[:, :n] = np.einsum("tjm,jnm->tn", xi, full)
            part = np.einsum("tim,jim->tj", xi, partial)
            for c in cols:
                P_in[:, :, c] += part
        elif kind == "cont":
            inc[:, :n] = data[k0:k1] @ mat.T
        else:
            inc = data[k0:k1, None] * mat[None, :]
        for c in cols:
            W[:, :, c] += inc
    return W, P_in


def _sqrtm_psd(Q: np.ndarray) -> np.ndarray:
    w, V = scipy.linalg.eigh(0.5 * (Q + Q.T))
    return V * np.sqrt(np.clip(w, 0, None))


@dataclass
class SimRun:
    """Signals of one simulation.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times in s.
    e : numpy.ndarray
        Position error (or position for a step run) per column, m, shape ``(K, S)``.
    u : numpy.ndarray
        Control value per column, V, shape ``(K, S)``.
    saturated : numpy.ndarray
        Whether each column hit ``+-V_s``.
    e_fine : numpy.ndarray or None
        With oversampling ``K``: the position error at ``K`` instants per sample period
        (``t_k + j Ts/K``), shape ``(K steps, S)``, m.
    """

    t: np.ndarray
    e: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    e_fine: np.ndarray | None = None


def simulate(plant: SimPlant, ctrl: DiscreteController, steps: int, V_s: float, ref: np.ndarray | None = None,
             sources: tuple[NoiseSource, ...] = (), aliasing: dict | None = None, seed: int = 0,
             progress=None, realizations: int = 1, store_u: bool = True, oversample: int = 1,
             exact: bool = False) -> SimRun:
    """Run the sampled loop.

    Parameters
    ----------
    plant : SimPlant
        Discretised plant.
    ctrl : DiscreteController
        The controller.
    steps : int
        Number of samples.
    V_s : float
        Saturation of the control value in V.
    ref : numpy.ndarray, optional
        Reference per sample in m (step runs).
    sources : tuple of NoiseSource
        Noise sources; one column each plus a column with all of them.
    aliasing : dict, optional
        Source name -> ``True`` where a white source is continuous white noise
        behind a filter (physical aliasing).
    seed : int
        Seed of the noise.
    progress : callable, optional
        ``progress(done_steps)`` now and then.
    realizations : int
        Independent noise realisations run side by side (more columns cost
        almost nothing in the loop); column ``r * (len(sources) + 1) + j``
        is source ``j`` (the last: all sources) of realisation ``r``.
    store_u : bool
        Keep the control values of every sample (else only the last).
    oversample : int
        ``K > 1`` also records the continuous position error at ``K`` instants per sample period:
        the plant is propagated exactly from each sample over ``j Ts/K`` under the held control
        value; continuous white input noise is generated per sub-interval (its full-step effect is
        their exact sum), sampled signals are held over the interval.
    exact : bool
        Run the per-sample loop throughout. By default the loop -- linear until ``u`` first reaches
        ``+-V_s`` -- is run as modal first-order filters (``scipy.signal.lfilter`` over all columns
        at once) up to the first saturated sample, and per sample from there on; the two agree to
        rounding (a closed loop whose modes are too ill-conditioned for it runs per sample).

    Returns
    -------
    SimRun
        Errors and control values per column.
    """
    aliasing = aliasing or {}
    Ts = plant.Ts
    n, nc = plant.Phi.shape[0], ctrl.n
    per = len(sources) + 1 if sources else 1
    R = max(int(realizations), 1) if sources else 1
    ncol = per * R
    rng = np.random.default_rng(seed)
    ctrl = ctrl.with_inputs(plant.Cm.shape[0])
    # combined state [plant; controller]; the controller runs xi+ = A xi + By y + Br r + Bu (sat(u) - u), the
    # law of controller.json (forming A - Bu C instead loses digits to a large back-calculation gain)
    M = np.block([[plant.Phi, np.zeros((n, nc))], [ctrl.By @ plant.Cm, ctrl.A]])
    bu = np.concatenate([plant.Gu[:, 0], np.zeros(nc)])
    bw = np.concatenate([np.zeros(n), ctrl.Bu[:, 0]])
    windup = bool(np.any(ctrl.Bu))
    cu = np.concatenate([(ctrl.Dy @ plant.Cm)[0], ctrl.C[0]])
    ce = np.concatenate([plant.Cx[0], np.zeros(nc)])
    r = np.zeros(steps) if ref is None else np.asarray(ref, dtype=float)
    K = max(int(oversample), 1)
    fine = _fine(plant, K) if K > 1 else None
    du = np.zeros((steps, ncol))
    de = np.zeros((steps, ncol))
    du += (ctrl.Dr[0, 0] * r)[:, None]
    for src in sources:
        if src.location not in plant.columns:
            raise ModelError(f"noise source {src.name!r}: location {src.location} cannot be simulated "
                             "(a reference enters through the reference input)")
    gens = []  # per source column: (columns, kind, data, matrix)
    for rr in range(R):
        tot = rr * per + per - 1
        for j, src in enumerate(sources):
            gens += _generator(plant, ctrl, src, (rr * per + j, tot), steps, aliasing, rng, fine, K, ctrl.By, du, de)
    e_fine = np.empty((steps * K, ncol), dtype=np.float32) if K > 1 else None
    S = np.zeros((n + nc, ncol))
    e = np.empty((steps, ncol))
    u_out = np.empty((steps if store_u else 1, ncol))
    sat = np.zeros(ncol, dtype=bool)
    br = np.concatenate([np.zeros(n), ctrl.Br[:, 0]])
    CH = 8192 if exact else 2048
    modal = None if exact else _ModalLoop.of(M + np.outer(bu, cu))
    for k0 in range(0, steps, CH):
        k1 = min(k0 + CH, steps)
        W, P_in = _chunk_inputs(gens, k0, k1, n, nc, ncol, r, br, K)
        start = 0
        if modal is not None:  # linear until the first saturated sample: the whole chunk by modal filtering
            Z = modal.modes(S, W + bu[None, :, None] * du[k0:k1, None, :])  # (n + nc, L + 1, ncol)
            uk = modal.project(cu[None, :], Z[:, :-1])[0] + du[k0:k1]
            over = np.abs(uk) > V_s
            start = int(np.argmax(over.any(axis=1))) if over.any() else k1 - k0
            ks = slice(k0, k0 + start)
            e[ks] = modal.project(ce[None, :], Z[:, :start])[0] + de[ks]
            if start:
                u_out[ks if store_u else slice(0, 1)] = uk[:start] if store_u else uk[start - 1:start]
            if K > 1 and start:
                kk = np.arange(k0, k0 + start)
                dk = de[kk][:, None, :] + fine.frac[None, :, None] * (de[np.minimum(kk + 1, steps - 1)]
                                                                      - de[kk])[:, None, :]
                px = np.hstack([fine.PX, np.zeros((K, nc))])
                ef = (modal.project(px, Z[:, :start]).transpose(1, 0, 2) + fine.GX[None, :, None] * uk[:start, None, :]
                      + dk + P_in[:start])
                e_fine[k0 * K:(k0 + start) * K] = ef.reshape(start * K, ncol)
            S = modal.project(np.eye(n + nc), Z[:, start:start + 1])[:, 0, :]
            if start < k1 - k0:
                modal = None  # saturated: the exact loop from this sample on
        for i in range(start, k1 - k0):
            k = k0 + i
            u = cu @ S + du[k]
            ua = np.clip(u, -V_s, V_s)
            if (ua != u).any():
                sat |= ua != u
            e[k] = ce @ S + de[k]
            if K > 1:
                # the error's direct terms (an output disturbance) interpolated linearly between samples
                dk = de[k] + np.outer(fine.frac, de[min(k + 1, steps - 1)] - de[k])
                e_fine[k * K:(k + 1) * K] = fine.PX @ S[:n] + np.outer(fine.GX, ua) + dk + P_in[i]
            u_out[k if store_u else 0] = ua
            S = M @ S + np.outer(bu, ua) + W[i]
            if windup:
                S += np.outer(bw, ua - u)
        if progress is not None:
            progress(k1)
    return SimRun(np.arange(steps) * Ts, e, u_out, sat, e_fine)


@dataclass(frozen=True)
class _ModalLoop:
    """The unsaturated loop ``S+ = A S + g`` in modal coordinates: one first-order IIR filter per mode.

    ``A = D Ab D^-1`` with ``D`` the power-of-two balancing diagonal (the states are in m, A, V...),
    ``Ab = V diag(lam) V^-1``; ``z = V^-1 D^-1 S``.
    """

    lam: np.ndarray
    V: np.ndarray
    inv: tuple  # (real, imaginary) parts of V^-1 D^-1
    d: np.ndarray

    #: above this eigenvector condition (of the balanced matrix, 1-norm product as
    #: :func:`~nanotune.plant.statespace.modal_form` measures it) the modal path is not used: its rounding,
    #: about the condition number times 1e-16, stays below 1e-9 of the signals
    MAX_CONDITION = 1e6

    @classmethod
    def of(cls, A: np.ndarray) -> _ModalLoop | None:
        """The modal form of ``A``, or ``None`` where it is not well conditioned (or ``A`` is empty)."""
        if not np.all(np.isfinite(A)):
            return None
        m = modal_form(A, cls.MAX_CONDITION)
        if m is None:
            return None
        Vinv = m.Vinv / m.scale[None, :]  # z = V^-1 D^-1 S
        return cls(m.ev, m.V, (np.ascontiguousarray(Vinv.real), np.ascontiguousarray(Vinv.imag)), m.scale)

    def modes(self, S0: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Modal states ``z_0 ... z_L`` (``(N, L + 1, C)``) of ``S_{k+1} = A S_k + g_k``.

        ``S0``: ``(N, C)``; ``g``: ``(L, N, C)``.
        """
        import scipy.signal

        L, N, C = g.shape
        Pr, Pi = self.inv  # the real and imaginary parts of V^-1 D^-1: two real products, no complex copy of g
        z0 = Pr @ S0 + 1j * (Pi @ S0)
        gb = np.ascontiguousarray(g.transpose(1, 0, 2)).reshape(N, L * C)
        h = (Pr @ gb + 1j * (Pi @ gb)).reshape(N, L, C)
        Z = np.empty((N, L + 1, C), dtype=complex)
        Z[:, 0] = z0
        for i, lam in enumerate(self.lam):
            Z[i, 1:] = scipy.signal.lfilter([1.0], [1.0, -lam], h[i], axis=0, zi=(lam * z0[i])[None, :])[0]
        return Z

    def project(self, R: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """``R S_k`` for the modal states ``Z`` (``(N', T, C)``) and rows ``R`` (``(m, N)``): ``(m, T, C)``, real."""
        W = (R * self.d[None, :]) @ self.V
        N, T, C = Z.shape
        return (W @ Z.reshape(N, T * C)).real.reshape(R.shape[0], T, C)


@dataclass(frozen=True)
class _Fine:
    """Matrices of the intra-sample propagation over ``K`` sub-intervals of ``h = Ts/K``.

    Attributes
    ----------
    PX : numpy.ndarray
        ``(K, n)``: position at ``t_k + j h`` per plant state at ``t_k``.
    GX : numpy.ndarray
        ``(K,)``: position at ``t_k + j h`` per held control value.
    pows : list of numpy.ndarray
        ``Phi_h^j`` for ``j = 0 ... K``.
    frac : numpy.ndarray
        ``j / K``: linear interpolation weights of signals defined at the samples.
    """

    PX: np.ndarray
    GX: np.ndarray
    pows: list
    frac: np.ndarray


def _fine(plant: SimPlant, K: int) -> _Fine:
    n = plant.A.shape[0]
    h = plant.Ts / K
    bu = plant.columns["input_voltage"][0][:, None]
    cx = plant.Cx[0]
    Ph, _ = zoh_matrices(plant.A, bu, h)
    pows = [np.eye(n)]
    for _ in range(K):
        pows.append(Ph @ pows[-1])
    PX = np.array([cx @ pows[j] for j in range(K)])
    GX = np.array([cx @ zoh_matrices(plant.A, bu, j * h)[1][:, 0] if j else 0.0 for j in range(K)])
    return _Fine(PX, GX, pows, np.arange(K) / K)


def _sub_interval_noise(plant: SimPlant, fine: _Fine, K: int, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sub-interval matrices of continuous white noise of intensity ``Q``.

    Returns its full-step state effect per sub-interval draw ``(K, n, m)`` and its position effect at
    ``t_k + j h`` per draw of sub-interval ``i < j`` ``(K, K, m)``.
    """
    Lh = _sqrtm_psd(process_noise_integral(plant.A, Q, plant.Ts / K))
    Lh = Lh[:, np.linalg.norm(Lh, axis=0) > 1e-9 * np.linalg.norm(Lh)]
    cx = plant.Cx[0]
    full = np.array([fine.pows[K - 1 - j] @ Lh for j in range(K)])
    partial = np.zeros((K, K, Lh.shape[1]))
    for j in range(K):
        for i in range(j):
            partial[j, i] = cx @ fine.pows[j - 1 - i] @ Lh
    return full, partial
