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
from nanotune.plant.statespace import modal_form, transformation_condition, zoh_matrices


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
               aliasing: dict, rng: np.random.Generator, fine, K: int, du: np.ndarray, de: np.ndarray,
               cache: dict) -> list:
    """The noise generators ``(kind, data, matrix)`` of one source column.

    ``du``, ``de`` get its direct terms in place; ``cache`` keeps the source's matrices for its other
    realisations.
    """
    Ts = plant.Ts
    fs = 1 / Ts
    n, nc = plant.Phi.shape[0], ctrl.n
    b, dmeas, derr = plant.columns[src.location]
    white = src.psd.white is not None and not src.lines
    cont = white and (src.location == "input_voltage" or (aliasing.get(src.name) and np.any(b)))
    if cont and K > 1 and src.location == "input_voltage":
        # continuous white noise into the plant, drawn per sub-interval: the position between samples
        # sees the partial sums, the next sample their exact sum
        if "fine" not in cache:
            cache["fine"] = _sub_interval_noise(plant, fine, K, np.outer(b, b) * src.psd.white / 2)
        return [("fine", np.random.default_rng(rng.integers(2**63)), cache["fine"])]
    if cont:
        # continuous white noise: exact covariance of its effect over one sample (Van Loan)
        if "cont" not in cache:
            Lq = _sqrtm_psd(process_noise_integral(plant.A, np.outer(b, b) * src.psd.white / 2, Ts))
            cache["cont"] = Lq[:, np.linalg.norm(Lq, axis=0) > 1e-9 * np.linalg.norm(Lq)]
        Lq = cache["cont"]
        return [("cont", rng.standard_normal((steps, Lq.shape[1])), Lq)]
    if src.lines:  # a periodic error: its harmonics as sinusoids with random phases
        t = np.arange(steps) * Ts
        seq = sum(amp * np.sin(2 * np.pi * fl * t + rng.uniform(0, 2 * np.pi)) for fl, amp in src.lines)
    elif white:
        seq = rng.standard_normal(steps) * np.sqrt(src.psd.white * src.psd.factor * fs / 2)
    else:
        seq = shaped_noise(src.psd, steps, fs, rng)
    if "held" not in cache:
        Gb = zoh_matrices(plant.A, b[:, None], Ts)[1][:, 0] if np.any(b) else np.zeros(n)
        cache["held"] = (np.concatenate([Gb, np.zeros(nc)]), np.concatenate([np.zeros(n), ctrl.By @ dmeas]))
    into_plant, into_ctrl = cache["held"]
    # a sampled signal: through a filter it is held over the interval *ending* at its sample, so
    # that the filtered measurement at sample k sees seq[k], the same value the error adds
    out = [("held", np.append(seq[1:], seq[-1]), into_plant)]
    if np.any(dmeas):
        out.append(("held", seq, into_ctrl))
    du[:, list(cols)] += (seq * float(ctrl.Dy[0] @ dmeas))[:, None]
    de[:, list(cols)] += (seq * derr)[:, None]
    return out


def _generators(plant: SimPlant, ctrl: DiscreteController, sources: tuple, R: int, steps: int, aliasing: dict,
                rng: np.random.Generator, fine, K: int, du: np.ndarray, de: np.ndarray) -> list:
    """The noise generators of ``R`` realisations of every source, one group per source and generator.

    A group is ``(kind, matrix, columns, data)``: per realisation its columns (the source's own and the
    sum's) and its data; the draws are in the order realisation, then source.
    """
    for src in sources:
        if src.location not in plant.columns:
            raise ModelError(f"noise source {src.name!r}: location {src.location} cannot be simulated "
                             "(a reference enters through the reference input)")
    per = len(sources) + 1
    groups: dict = {}
    caches = [{} for _ in sources]
    for rr in range(R):
        tot = rr * per + per - 1
        for j, src in enumerate(sources):
            cols = (rr * per + j, tot)
            for g, (kind, data, mat) in enumerate(_generator(plant, ctrl, src, cols, steps, aliasing, rng, fine, K,
                                                             du, de, caches[j])):
                entry = groups.setdefault((j, g), (kind, mat, [], []))
                entry[2].append(cols)
                entry[3].append(data)
    return list(groups.values())


def _chunk_terms(groups: list, k0: int, k1: int, n: int, nc: int, ncol: int, K: int) -> tuple[list, np.ndarray | None]:
    """The inputs of samples ``k0 ... k1 - 1`` as low-rank terms, and the intra-sample position noise.

    A term ``(columns, U, B)`` adds ``B @ U[r, i]`` to the state increment of sample ``k0 + i`` of the
    columns ``columns[r]`` (``U``: ``(R, k1 - k0, q)``, ``B``: ``(n + nc, q)``): a source enters through
    a few fixed directions, so the modal path transforms ``B`` once instead of every sample's increment.
    """
    L = k1 - k0
    terms = []
    P_in = np.zeros((L, K, ncol)) if K > 1 else None
    for kind, mat, cols, data in groups:
        if kind == "fine":
            full, partial = mat
            xi = np.stack([g.standard_normal((L, K, full.shape[2])) for g in data])  # this chunk's sub-interval draws
            B = np.zeros((n + nc, K * full.shape[2]))
            B[:n] = full.transpose(1, 0, 2).reshape(n, -1)
            terms.append((cols, xi.reshape(len(data), L, -1), B))
            part = np.einsum("rtim,jim->rtj", xi, partial)
            for r, cc in enumerate(cols):
                for c in cc:
                    P_in[:, :, c] += part[r]
        elif kind == "cont":
            B = np.zeros((n + nc, mat.shape[1]))
            B[:n] = mat
            terms.append((cols, np.stack([d[k0:k1] for d in data]), B))
        else:
            terms.append((cols, np.stack([d[k0:k1] for d in data])[:, :, None], mat[:, None]))
    return terms, P_in


def _increments(terms: list, L: int, N: int, ncol: int) -> np.ndarray:
    """The state increments ``(L, N, ncol)`` of the terms of :func:`_chunk_terms` (the per-sample loop)."""
    W = np.zeros((L, N, ncol))
    for cols, U, B in terms:
        inc = U @ B.T  # (R, L, N)
        for r, cc in enumerate(cols):
            for c in cc:
                W[:, :, c] += inc[r]
    return W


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
    gens = _generators(plant, ctrl, sources, R, steps, aliasing, rng, fine, K, du, de)
    e_fine = np.empty((steps * K, ncol), dtype=np.float32) if K > 1 else None
    S = np.zeros((n + nc, ncol))
    e = np.empty((steps, ncol))
    u_out = np.empty((steps if store_u else 1, ncol))
    sat = np.zeros(ncol, dtype=bool)
    br = np.concatenate([np.zeros(n), ctrl.Br[:, 0]])
    CH = 8192 if exact else 2048
    modal = None if exact else _ModalLoop.of(M + np.outer(bu, cu))
    everything = tuple(range(ncol))
    # the rows the modal path reads: the control value, the error and, oversampled, the position between samples
    rows = np.vstack([cu, ce] + ([np.hstack([fine.PX, np.zeros((K, nc))])] if K > 1 else []))
    own, spread = _own_columns(ncol, per if sources and not np.any(r) else 0)
    pos = {c: i for i, c in enumerate(own)}  # a column's place among those the modal path runs
    for k0 in range(0, steps, CH):
        k1 = min(k0 + CH, steps)
        terms, P_in = _chunk_terms(gens, k0, k1, n, nc, ncol, K)
        if np.any(r[k0:k1]):
            terms.append(([everything], r[None, k0:k1, None], br[:, None]))
        start = 0
        if modal is not None:  # linear until the first saturated sample: the whole chunk by modal filtering
            mine = [([tuple(pos[c] for c in cc if c in pos) for cc in cols], U, B) for cols, U, B in terms]
            Z = modal.modes(S[:, own], mine, bu, du[k0:k1, own])  # (modes, own columns, L + 1)
            Y = modal.project(rows, Z, k1 - k0) @ spread
            uk = Y[0] + du[k0:k1]
            over = np.abs(uk) > V_s
            start = int(np.argmax(over.any(axis=1))) if over.any() else k1 - k0
            ks = slice(k0, k0 + start)
            e[ks] = Y[1, :start] + de[ks]
            if start:
                u_out[ks if store_u else slice(0, 1)] = uk[:start] if store_u else uk[start - 1:start]
            if K > 1:
                e_fine[k0 * K:(k0 + start) * K] = _between_samples(fine, Y[2:, :start], uk[:start], de, k0,
                                                                   P_in[:start])
            S = modal.state(Z[:, :, start]) @ spread
            if start < k1 - k0:
                modal = None  # saturated: the exact loop from this sample on
        W = _increments(terms, k1 - k0, n + nc, ncol) if start < k1 - k0 else None
        for i in range(start, k1 - k0):
            k = k0 + i
            u = cu @ S + du[k]
            ua = np.clip(u, -V_s, V_s)
            if (ua != u).any():
                sat |= ua != u
            e[k] = ce @ S + de[k]
            if K > 1:
                e_fine[k * K:(k + 1) * K] = _between_samples(fine, (fine.PX @ S[:n])[:, None, :], ua[None, :], de,
                                                             k, P_in[i:i + 1])
            u_out[k if store_u else 0] = ua
            S = M @ S + bu[:, None] * ua[None, :] + W[i]
            if windup:
                S += bw[:, None] * (ua - u)[None, :]
        if progress is not None:
            progress(k1)
    return SimRun(np.arange(steps) * Ts, e, u_out, sat, e_fine)


def _own_columns(ncol: int, per: int) -> tuple[list, np.ndarray]:
    """The columns the linear path runs and the matrix that spreads them over all columns.

    With ``per`` columns per realisation (its sources, then their sum) the last of each is the sum of
    the others wherever the loop is linear and no reference enters; ``per = 0``: every column is run.
    """
    own = [c for c in range(ncol) if per < 2 or c % per != per - 1]
    spread = np.zeros((len(own), ncol))
    for i, c in enumerate(own):
        spread[i, c] = 1.0
        if per >= 2:
            spread[i, c - c % per + per - 1] = 1.0
    return own, spread


def _between_samples(fine: _Fine, X: np.ndarray, ua: np.ndarray, de: np.ndarray, k0: int,
                     P_in: np.ndarray) -> np.ndarray:
    """The position error at the ``K`` instants of samples ``k0 ... k0 + T - 1``, ``(T K, C)``.

    ``X``: ``(K, T, C)`` the free response of the states at those instants; ``ua``: ``(T, C)`` the held
    control values; the error's direct terms (an output disturbance) are interpolated linearly between
    samples; ``P_in``: ``(T, K, C)`` the intra-sample input noise.
    """
    T, C = ua.shape
    ef = X.transpose(1, 0, 2) + fine.GX[None, :, None] * ua[:, None, :] + P_in
    kk = np.arange(k0, k0 + T)
    nxt = np.minimum(kk + 1, de.shape[0] - 1)
    d0, d1 = de[kk], de[nxt]
    if np.any(d0) or np.any(d1):
        ef += d0[:, None, :]
        ef += fine.frac[None, :, None] * (d1 - d0)[:, None, :]
    return ef.reshape(T * fine.frac.size, C)


@dataclass(frozen=True)
class _ModalLoop:
    """The unsaturated loop ``S+ = A S + g`` in (block) modal coordinates: first-order IIR filters.

    ``A = D Ab D^-1`` with ``D`` the power-of-two balancing diagonal (the states are in m, A, V...) and
    ``Ab G = G blkdiag(T, diag(lam))``, ``z = G^-1 D^-1 S``. Where ``Ab``'s eigenvectors are well conditioned
    ``G`` holds them and the block ``T`` is empty; otherwise the worst-conditioned eigenvalues (closed
    under conjugation) are taken out as one block: its columns of ``G`` are an orthonormal basis of their
    invariant subspace (Schur vectors), ``T`` upper triangular, and its modes are filtered by back
    substitution (each filter's input adds the modes below it). Of a conjugate pair of eigenvalues only
    the one with positive imaginary part is filtered (the other is its conjugate): ``R S = Re(R D G_w z)``
    with the pair's column of ``G_w`` doubled.
    """

    lam: np.ndarray  # the filters' poles: the block's diagonal, then the kept eigenvalues
    T: np.ndarray  # the block's strictly upper part, (m, m)
    G: np.ndarray  # D G_w over the kept modes, (N, modes)
    Ginv: np.ndarray  # the kept rows of G^-1 D^-1, (modes, N)

    #: above this eigenvector condition (of the balanced transformation, 1-norm product as
    #: :func:`~nanotune.plant.statespace.modal_form` measures it) a block is split off, and where no block
    #: brings it below, the per-sample loop is used: its rounding, about the condition number times 1e-16,
    #: stays below 1e-9 of the signals
    MAX_CONDITION = 1e4

    @classmethod
    def of(cls, A: np.ndarray) -> _ModalLoop | None:
        """The block modal form of ``A``, or ``None`` where it is not well conditioned (or ``A`` is empty)."""
        if not np.all(np.isfinite(A)):
            return None
        m = modal_form(A, np.inf)
        if m is None:
            return None
        N = A.shape[0]
        if transformation_condition(m.V, m.Vinv) <= cls.MAX_CONDITION:
            return cls._assemble(m.ev, m.V, m.scale, np.ones(N, dtype=bool), np.zeros((N, 0)), np.zeros((0, 0)))
        Ab = A * m.scale[None, :] / m.scale[:, None]
        worst = np.argsort(-np.linalg.norm(m.Vinv, axis=1))  # eigenvalue condition (unit eigenvectors)
        for k in range(1, N):
            block = set(worst[:k].tolist())
            block |= {i + 1 for i in block if m.ev[i].imag > 0} | {i - 1 for i in block if m.ev[i].imag < 0}
            if len(block) >= N:
                break
            good = np.ones(N, dtype=bool)
            good[list(block)] = False

            def select(re, im, good=good):
                return not good[np.argmin(np.abs(m.ev - (re + 1j * im)))]

            Tr, Qr, sdim = scipy.linalg.schur(Ab, output="real", sort=select)
            if sdim != N - good.sum():
                continue
            loop = cls._assemble(m.ev, m.V, m.scale, good, Qr[:, :sdim], Tr[:sdim, :sdim])
            if loop is not None:
                return loop
        return None

    @classmethod
    def _assemble(cls, ev: np.ndarray, V: np.ndarray, d: np.ndarray, good: np.ndarray, Q: np.ndarray,
                  Tq: np.ndarray) -> _ModalLoop | None:
        """The loop from one real basis, or ``None`` where its condition exceeds :attr:`MAX_CONDITION`.

        The basis: the block's Schur vectors ``Q`` (quasi-triangular ``Tq``), then the eigenvectors of the
        ``good`` eigenvalues, a conjugate pair's as its real and imaginary parts. Everything derives from
        the inverse of that real matrix, so that the two modes of a pair are exact conjugates (only one
        is filtered) and the reconstruction is the real basis' own.
        """
        cols, poles = [Q], []
        for i in np.flatnonzero(good):
            if ev[i].imag > 0:
                cols += [V[:, i:i + 1].real, V[:, i:i + 1].imag]
                poles.append(ev[i])
            elif ev[i].imag == 0:
                cols.append(V[:, i:i + 1].real)
                poles.append(ev[i])
        Gr = np.hstack(cols)
        try:
            Gi = np.linalg.inv(Gr)
        except np.linalg.LinAlgError:
            return None
        if Gr.shape[1] != Gr.shape[0] or transformation_condition(Gr, Gi) > cls.MAX_CONDITION:
            return None
        mb = Q.shape[1]
        T, U = scipy.linalg.rsf2csf(Tq, np.eye(mb)) if mb else (np.zeros((0, 0)), np.zeros((0, 0)))
        lam, G, rows = list(np.diag(T)), [Q @ U], [U.conj().T @ Gi[:mb]]
        j = mb
        for p in poles:
            lam.append(p)
            if p.imag > 0:  # z = (r_a - i r_b) g / 2 of the pair a + i b; S gets 2 Re((a + i b) z)
                G.append(Gr[:, j:j + 1] + 1j * Gr[:, j + 1:j + 2])
                rows.append(Gi[j:j + 1] - 1j * Gi[j + 1:j + 2])
                j += 2
            else:
                G.append(Gr[:, j:j + 1].astype(complex))
                rows.append(Gi[j:j + 1].astype(complex))
                j += 1
        return cls(np.array(lam, dtype=complex), np.triu(T, 1), np.hstack(G) * d[:, None],
                   np.vstack(rows) / d[None, :])

    def modes(self, S0: np.ndarray, terms: list, bu: np.ndarray, du: np.ndarray) -> np.ndarray:
        """Modal states ``z_0 ... z_L`` (``(modes, C, L + 1)``, time last) of ``S_{k+1} = A S_k + g_k``.

        ``S0``: ``(N, C)``; ``g_k`` is the sum over the terms ``(columns, U, B)`` of :func:`_chunk_terms`
        (``B @ U[r, k]`` into the columns ``columns[r]``) plus ``bu du[k]`` (``du``: ``(L, C)``).
        """
        import scipy.signal

        L, C = du.shape
        n_modes = self.lam.size
        if np.any(du):
            h = (self.Ginv @ bu)[:, None, None] * du.T[None, :, :]
        else:
            h = np.zeros((n_modes, C, L), dtype=complex)
        for cols, U, B in terms:
            hb = (self.Ginv @ B) @ U.transpose(0, 2, 1)  # (R, modes, L)
            for r, cc in enumerate(cols):
                for c in cc:
                    h[:, c, :] += hb[r]
        z0 = self.Ginv @ S0
        Z = np.empty((n_modes, C, L + 1), dtype=complex)
        Z[:, :, 0] = z0
        m = self.T.shape[0]
        for i in range(n_modes - 1, -1, -1):
            lam = self.lam[i]
            x = h[i]
            if i < m - 1:  # inside the block: the modes below it drive this one (over Z's contiguous rows)
                x = x + (self.T[i, i + 1:m] @ Z[i + 1:m].reshape(m - i - 1, -1)).reshape(C, L + 1)[:, :-1]
            Z[i, :, 1:] = scipy.signal.lfilter([1.0], [1.0, -lam], x, axis=-1, zi=(lam * z0[i])[:, None])[0]
        return Z

    def project(self, R: np.ndarray, Z: np.ndarray, T: int | None = None) -> np.ndarray:
        """``R S_k`` for the modal states ``Z`` (``(modes, C, T')``) and rows ``R`` (``(m, N)``): ``(m, T, C)``, real.

        ``T``: the first ``T`` instants only (``Z`` itself is transformed whole, without a copy).
        """
        N, C, Tz = Z.shape
        Y = ((R @ self.G) @ Z.reshape(N, C * Tz)).real.reshape(R.shape[0], C, Tz).transpose(0, 2, 1)
        return Y if T is None else Y[:, :T]

    def state(self, z: np.ndarray) -> np.ndarray:
        """The state ``S`` (``(N, C)``) of the modal states ``z`` (``(modes, C)``)."""
        return (self.G @ z).real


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
