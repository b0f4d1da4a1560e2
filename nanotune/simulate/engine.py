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

from nanotune.analysis.loop import SampledPlant
from nanotune.design.controller import DiscreteController
from nanotune.design.riccati import process_noise_integral
from nanotune.errors import ModelError
from nanotune.noise.sources import NoiseSource
from nanotune.plant.statespace import delay_samples, zoh_matrices, zoh_with_delay
from nanotune.simulate.fine import fine_propagation, output_rows, sqrtm_psd, sub_interval_noise, with_sums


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
        Continuous matrix (for noise covariances); zero rows and columns for the delay states.
    Ts : float
        Sample time in s.
    delay : tuple or None
        With an input delay ``(l - m) Ts``: ``(l, m)``. The states end with the delayed control values
        ``u[k-l] ... u[k-1]`` (:func:`nanotune.plant.statespace.zoh_with_delay`); over a sample period
        ``u[k-l]`` acts for its first ``(1 - m) Ts``, ``u[k-l+1]`` for the rest. The noise sources enter
        undelayed: they are independent of the loop, and a delayed stationary signal has the same statistics.
    """

    Phi: np.ndarray
    Gu: np.ndarray
    Cm: np.ndarray
    Cx: np.ndarray
    columns: dict
    A: np.ndarray
    Ts: float
    delay: tuple | None = None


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
    if sp.delay_s and delay_samples(sp.delay_s, sp.Ts)[0]:  # the control value through the delay: its past
        Phi, Gu, ell = zoh_with_delay(aug.A, aug.B, sp.Ts, sp.delay_s)  # values become states after the plant's
        delay = delay_samples(sp.delay_s, sp.Ts)
    else:
        (Phi, Gu), ell, delay = zoh_matrices(aug.A, aug.B, sp.Ts), 0, None
    N = n + ell
    cols = {}
    # filter state index per channel (x, i), or None
    idx, j = [], P.n
    for fc in sp.filter_hz:
        idx.append(j if fc is not None else None)
        j += fc is not None
    wc = [2 * np.pi * fc if fc is not None else 0.0 for fc in sp.filter_hz]

    nu = sp.n_inputs  # the measured outputs, then the states when a state feedback measures them

    def sensor(ch: int, into_error: float) -> tuple:
        b = np.zeros(N)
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
    cols["input_voltage"] = (np.concatenate([aug.B[:, 0], np.zeros(ell)]), np.zeros(nu), 0.0)
    C = np.hstack([aug.C, np.zeros((aug.C.shape[0], ell))])
    A = np.zeros((N, N))
    A[:n, :n] = aug.A
    return SimPlant(Phi, Gu, C[1:], C[:1], cols, A, sp.Ts, delay)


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


def _generator(plant: SimPlant, ctrl: DiscreteController, src: NoiseSource, steps: int,
               aliasing: dict, rng: np.random.Generator, fine, K: int, cache: dict) -> tuple[list, tuple | None]:
    """The noise generators ``(kind, data, matrix)`` of one source column, and its direct terms.

    The direct terms of a sampled signal ``seq``: ``(seq, into u, into the error)``, its factors into the
    control value and the position error (``None``: none); ``cache`` keeps the source's matrices for its
    other realisations.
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
            cache["fine"] = sub_interval_noise(plant, fine, K, np.outer(b, b) * src.psd.white / 2)
        return [("fine", np.random.default_rng(rng.integers(2**63)), cache["fine"])], None
    if cont:
        # continuous white noise: exact covariance of its effect over one sample (Van Loan)
        if "cont" not in cache:
            Lq = sqrtm_psd(process_noise_integral(plant.A, np.outer(b, b) * src.psd.white / 2, Ts))
            cache["cont"] = Lq[:, np.linalg.norm(Lq, axis=0) > 1e-9 * np.linalg.norm(Lq)]
        Lq = cache["cont"]
        return [("cont", rng.standard_normal((steps, Lq.shape[1])), Lq)], None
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
    return out, (seq, float(ctrl.Dy[0] @ dmeas), float(derr))


def _generators(plant: SimPlant, ctrl: DiscreteController, sources: tuple, R: int, steps: int, aliasing: dict,
                rng: np.random.Generator, fine, K: int, ref_u: np.ndarray) -> tuple[list, _DirectTerms]:
    """The noise generators of ``R`` realisations of every source, one group per source and generator.

    A group is ``(kind, matrix, columns, data)``: per realisation its columns (the source's own and the
    sum's) and its data; the draws are in the order realisation, then source. Also the sources' direct
    terms into the control value and the error, with the reference's ``ref_u`` (per sample, V).
    """
    for src in sources:
        if src.location not in plant.columns:
            raise ModelError(f"noise source {src.name!r}: location {src.location} cannot be simulated "
                             "(a reference enters through the reference input)")
    per = len(sources) + 1
    groups: dict = {}
    caches = [{} for _ in sources]
    direct: dict = {}  # source -> its sequences (one per realisation) and factors
    for rr in range(R):
        tot = rr * per + per - 1
        for j, src in enumerate(sources):
            cols = (rr * per + j, tot)
            gens, terms = _generator(plant, ctrl, src, steps, aliasing, rng, fine, K, caches[j])
            for g, (kind, data, mat) in enumerate(gens):
                entry = groups.setdefault((j, g), (kind, mat, [], []))
                entry[2].append(cols)
                entry[3].append(data)
            if terms is not None:
                direct.setdefault(j, ([], terms[1:]))[0].append(terms[0])
    seqs = [(np.stack(sq, axis=1), j, *factors) for j, (sq, factors) in direct.items() if any(factors)]
    return list(groups.values()), _DirectTerms(seqs, per, per * R, ref_u)


@dataclass(frozen=True)
class _DirectTerms:
    """The sampled signals' direct terms into the control value and the position error, a chunk at a time.

    Attributes
    ----------
    seqs : list
        Per source ``(seq, j, into u, into e)``: its sequences ``(steps, R)`` (one per realisation),
        its column in each realisation and its factors (V and m per unit).
    per : int
        Columns per realisation (the sources, then their sum).
    ncol : int
        Columns in all.
    ref_u : numpy.ndarray
        The reference's term into the control value per sample, V.
    """

    seqs: list
    per: int
    ncol: int
    ref_u: np.ndarray

    @property
    def into_error(self) -> bool:
        """Whether any source enters the error directly (an output disturbance)."""
        return any(fe for *_, fe in self.seqs)

    def chunk(self, k0: int, k1: int) -> tuple[np.ndarray, np.ndarray]:
        """The direct terms of samples ``k0 ... k1 - 1``: ``du`` ``(k1 - k0, ncol)`` in V, ``de`` in m.

        ``de`` is ``(k1 - k0 + 1, ncol)``: also the next sample's (the last sample's successor is itself).
        """
        L, steps, per = k1 - k0, self.ref_u.size, self.per
        du = np.empty((L, self.ncol))
        du[:] = self.ref_u[k0:k1, None]
        de = np.zeros((L + 1, self.ncol))
        nxt = np.r_[k0:k1, min(k1, steps - 1)]
        for seq, j, fu, fe in self.seqs:  # a source's realisations at once, into its columns and the sums'
            for into, rows, factor in ((du, slice(k0, k1), fu), (de, nxt, fe)):
                if factor:
                    inc = seq[rows] * factor
                    into[:, j::per] += inc
                    into[:, per - 1::per] += inc
        return du, de


def _chunk_terms(groups: list, k0: int, k1: int, n: int, nc: int, ncol: int, K: int,
                 fine_index: dict | None = None) -> tuple[list, np.ndarray | None]:
    """The inputs of samples ``k0 ... k1 - 1`` as low-rank terms, and the intra-sample position noise.

    A term ``(columns, U, B)`` adds ``B @ U[r, i]`` to the state increment of sample ``k0 + i`` of the
    columns ``columns[r]`` (``U``: ``(R, k1 - k0, q)``, ``B``: ``(n + nc, q)``): a source enters through
    a few fixed directions (``B``), drawn per sample (``U``). The intra-sample noise ``(k1 - k0, K, C)``
    is that of every column, or with ``fine_index`` (column -> place) of those columns only; ``None``
    without oversampling or without a continuous white input source.
    """
    L = k1 - k0
    terms = []
    fine_noise = K > 1 and any(kind == "fine" for kind, *_ in groups)  # else no intra-sample noise: None
    P_in = np.zeros((L, K, ncol if fine_index is None else len(fine_index))) if fine_noise else None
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
                    if fine_index is None:
                        P_in[:, :, c] += part[r]
                    elif c in fine_index:
                        P_in[:, :, fine_index[c]] += part[r]
        elif kind == "cont":
            B = np.zeros((n + nc, mat.shape[1]))
            B[:n] = mat
            terms.append((cols, np.stack([d[k0:k1] for d in data]), B))
        else:
            terms.append((cols, np.stack([d[k0:k1] for d in data])[:, :, None], mat[:, None]))
    return terms, P_in


def _increments(terms: list, L: int, N: int, ncol: int, out: np.ndarray | None = None) -> np.ndarray:
    """The state increments ``(L, N, ncol)`` of the terms of :func:`_chunk_terms`, added to ``out`` if given.

    Sample ``i``'s ``(N, ncol)`` is ``W[i]``, contiguous for the recursion. A term's realisations go in
    at once per place in their column tuples (the source's column, the sum's), as a strided slice
    where the columns are evenly spaced.
    """
    W = np.zeros((L, N, ncol)) if out is None else out
    for cols, U, B in terms:
        R, _, q = U.shape
        inc = (U.reshape(R * L, q) @ B.T).reshape(R, L, N)  # one 2-D product (a batched one is slower)
        for place in range(max(map(len, cols), default=0)):
            rs = [r for r, cc in enumerate(cols) if len(cc) > place]
            part = inc if len(rs) == R else inc[rs]
            W[:, :, _columns([cols[r][place] for r in rs])] += part.transpose(1, 2, 0)
    return W


def _columns(cs: list):
    """``cs`` as a slice where evenly spaced and increasing (basic indexing), else as the list."""
    step = cs[1] - cs[0] if len(cs) > 1 else 1
    if step > 0 and all(b - a == step for a, b in zip(cs, cs[1:], strict=False)):
        return slice(cs[0], cs[-1] + 1, step)
    return cs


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
        (``t_k + j Ts/K``), shape ``(K steps, S)``, m; with ``spread`` the columns ``sources`` only.
    spread : numpy.ndarray or None
        Set when the loop stayed linear with noise sources and no reference: each realisation's sum
        column is the sum of its sources' columns (``sources``), every column is ``X[:, sources] @
        spread`` of a record ``X``, and ``e_fine`` holds the ``sources`` columns only (every column's
        record: :meth:`fine_record`).
    sources : tuple of int
        With ``spread``: the sources' columns (all but each realisation's sum).
    """

    t: np.ndarray
    e: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    e_fine: np.ndarray | None = None
    spread: np.ndarray | None = None
    sources: tuple = ()

    def fine_record(self) -> np.ndarray | None:
        """The position error between samples of every column, shape ``(K steps, S)``, m (``None``: not oversampled)."""
        if self.e_fine is None or self.spread is None:
            return self.e_fine
        return self.e_fine @ self.spread.astype(self.e_fine.dtype)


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
        ``+-V_s`` -- runs as the closed-loop recursion alone, a chunk of samples at a time over every
        column (the outputs, the saturation check and the position between samples then at once
        for the chunk), up to the first saturated sample, and per sample from there on; the two
        agree to rounding.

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
    fine = fine_propagation(plant, K) if K > 1 else None
    gens, direct_terms = _generators(plant, ctrl, sources, R, steps, aliasing, rng, fine, K, ctrl.Dr[0, 0] * r)
    S = np.zeros((n + nc, ncol))
    e = np.empty((steps, ncol))
    u_out = np.empty((steps if store_u else 1, ncol))
    sat = np.zeros(ncol, dtype=bool)
    br = np.concatenate([np.zeros(n), ctrl.Br[:, 0]])
    CH = 8192 if exact else 2048
    Acl = M + np.outer(bu, cu)  # the loop while nothing saturates
    linear = not exact and bool(np.all(np.isfinite(Acl)))
    everything = tuple(range(ncol))
    # the rows the linear path reads, of the states and of the sample's direct terms [du; de; de of the next
    # sample] (the last two with an output disturbance only): the control value, the error and, oversampled,
    # the position between samples (the held u = cu S + du, the direct error interpolated linearly)
    direct = direct_terms.into_error
    rows = output_rows(cu, ce, n, fine, direct)
    # the exact loop's position between samples: the same rows over [S; the held (clipped) value; de; de+]
    fine_rows = output_rows(np.zeros_like(cu), ce, n, fine, direct)[2:] if K > 1 else None
    own, spread = _own_columns(ncol, per if sources and not np.any(r) else 0)
    pos = {c: i for i, c in enumerate(own)}  # a column's place among those the linear path runs
    spreads = len(own) < ncol
    # while the loop is linear the record between samples keeps the columns the linear path runs (a sum
    # column is the sum of its sources there); the first saturated sample forms the sums and keeps all
    sums = K > 1 and linear and spreads
    e_fine = np.empty((steps * K, len(own) if sums else ncol), dtype=np.float32) if K > 1 else None
    work: dict = {}
    for k0 in range(0, steps, CH):
        k1 = min(k0 + CH, steps)
        terms, P_in = _chunk_terms(gens, k0, k1, n, nc, ncol, K, pos if sums else None)
        du, de = direct_terms.chunk(k0, k1)  # the chunk's samples (de: and the next one)
        if np.any(r[k0:k1]):
            terms.append(([everything], r[None, k0:k1, None], br[:, None]))
        start = 0
        if linear:  # linear until the first saturated sample: the chunk's states first, its outputs at once
            mine = [([tuple(pos[c] for c in cc if c in pos) for cc in cols], U, B) for cols, U, B in terms]
            X = _linear_states(Acl, S[:, own], mine, bu, du[:, own], work, _direct_terms(du, de, own, direct))
            Y = rows @ X[:-1]  # (L, rows, the columns run)
            ue = Y[:, :2] @ spread if spreads else Y[:, :2]  # (L, 2, columns)
            uk = ue[:, 0]
            over = np.abs(uk) > V_s
            start = int(np.argmax(over.any(axis=1))) if over.any() else k1 - k0
            ks = slice(k0, k0 + start)
            e[ks] = ue[:start, 1]
            if start:
                u_out[ks if store_u else slice(0, 1)] = uk[:start] if store_u else uk[start - 1:start]
            if K > 1:  # the position between samples: the rows' response and the intra-sample noise
                into = e_fine[k0 * K:(k0 + start) * K].reshape(start, K, -1)
                if P_in is None:
                    np.copyto(into, Y[:start, 2:], casting="same_kind")
                else:
                    np.add(Y[:start, 2:], P_in[:start], out=into)
            S = X[start, :n + nc] @ spread
            if start < k1 - k0:
                linear = False  # saturated: the exact loop from this sample on
                if sums:  # every column's record from here on
                    e_fine = with_sums(e_fine, spread, (k0 + start) * K)
                    P_in = P_in @ spread if P_in is not None else None
                    sums = False
        W = _increments(terms, k1 - k0, n + nc, ncol) if start < k1 - k0 else None
        for i in range(start, k1 - k0):
            k = k0 + i
            u = cu @ S + du[i]
            ua = np.clip(u, -V_s, V_s)
            if (ua != u).any():
                sat |= ua != u
            e[k] = ce @ S + de[i]
            if K > 1:
                ef = fine_rows @ np.vstack([S, _direct_terms(ua[None, :], de[i:i + 2], slice(None), direct)[0]])
                if P_in is not None:
                    ef += P_in[i]
                e_fine[k * K:(k + 1) * K] = ef
            u_out[k if store_u else 0] = ua
            S = M @ S + bu[:, None] * ua[None, :] + W[i]
            if windup:
                S += bw[:, None] * (ua - u)[None, :]
        if progress is not None:
            progress(k1)
    kept = linear and spreads  # linear to the end: the sum columns are the sums (the record between samples: sums)
    return SimRun(np.arange(steps) * Ts, e, u_out, sat, e_fine, spread if kept else None, tuple(own) if kept else ())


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


def _linear_states(A: np.ndarray, S0: np.ndarray, terms: list, bu: np.ndarray, du: np.ndarray,
                   work: dict, extra: np.ndarray) -> np.ndarray:
    """States ``S_0 ... S_L`` of ``S_{k+1} = A S_k + g_k`` from ``S0`` (``(N, C)``), each with extra rows below.

    The per-sample loop's own arithmetic while nothing saturates (``A``: the closed loop), two numpy
    calls per sample over every column at once. ``g_k`` is ``bu du[k]`` (``du``: ``(L, C)``) plus the
    terms of :func:`_chunk_terms` (``B @ U[r, k]`` into the columns ``columns[r]``). Returns
    ``(L + 1, N + E, C)``: sample ``k``'s states, then its ``extra[k]`` (``(L, E, C)``; the last
    sample's are not set), so that one product forms any outputs. ``work`` keeps the work arrays from
    one chunk to the next: the result is one of them, valid until the next call.
    """
    L, C = du.shape
    N = A.shape[0]
    E = extra.shape[1]
    if work.get("g") is None or work["g"].shape[0] < L or work["x"].shape[1] != N + E:
        work["g"], work["x"] = np.empty((L, N, C)), np.empty((L + 1, N + E, C))
    g = work["g"][:L]
    np.multiply(bu[None, :, None], du[:, None, :], out=g)
    _increments(terms, L, N, C, out=g)
    X = work["x"][:L + 1]
    X[:L, N:] = extra
    X[0, :N] = S0
    for k in range(L):
        x = X[k + 1, :N]
        np.matmul(A, X[k, :N], out=x)
        x += g[k]
    return X


def _direct_terms(du: np.ndarray, de: np.ndarray, cols: list, direct: bool) -> np.ndarray:
    """``(L, E, C)``: per sample ``du``, with ``direct`` also ``de`` and the next sample's (``de``: ``(L + 1, C)``)."""
    parts = [du[:, cols]]
    if direct:
        parts += [de[:-1, cols], de[1:, cols]]
    return np.stack(parts, axis=1)
