"""Realisations of transfer-function plants that stay well conditioned at high order.

A plant given by polynomials, by zeros/poles/gain or by second-order factors
is realised as a *series connection of first- and second-order sections*,
never through the expanded polynomial: the 11th-order XY-stage plant of
Antoniak et al. has coefficients up to 1e34 in polynomial form, and a
companion realisation of it is numerically useless. Each second-order
section ``(b2 s^2 + b1 s + b0)/(s^2 + a1 s + w^2)`` is realised in the scaled
form ``A = [[0, w], [-w, -a1]]``, ``B = [0, 1]'`` (entries of the order of
its own frequency: a time rescaling per section); the overall gain is spread
evenly over the sections, and the whole system is balanced by a diagonal
similarity (powers of two). Poles and zeros are paired by frequency.
"""

from __future__ import annotations

import numpy as np

from nanotune.errors import DesignError, ModelError
from nanotune.plant import statespace
from nanotune.plant.statespace import StateSpace


def _pairs(roots: np.ndarray) -> list[np.ndarray]:
    """Group roots into conjugate pairs and real singles, sorted by magnitude."""
    roots = np.asarray(roots, dtype=complex)
    cplx = sorted([r for r in roots if r.imag > 1e-12 * max(abs(r), 1.0)], key=abs)
    real = sorted([r.real for r in roots if abs(r.imag) <= 1e-12 * max(abs(r), 1.0)], key=abs)
    neg = [r for r in roots if r.imag < -1e-12 * max(abs(r), 1.0)]
    if len(neg) != len(cplx):
        raise ModelError("complex poles or zeros must come in conjugate pairs")
    groups = [np.array([r, np.conj(r)]) for r in cplx]
    groups += [np.array([r]) for r in real]
    return sorted(groups, key=lambda g: float(np.min(np.abs(g))))


def _section(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, ...]:
    """Scaled realisation of one section with ``deg den`` in {1, 2} and ``deg num <= deg den``."""
    num = np.real_if_close(np.atleast_1d(num)).astype(float)
    den = np.real_if_close(np.atleast_1d(den)).astype(float)
    num, den = num / den[0], den / den[0]
    if den.size == 2:  # (b1 s + b0)/(s + a0)
        b = np.concatenate([np.zeros(2 - num.size), num])
        a0 = den[1]
        scale = max(abs(a0), 1.0)
        return (np.array([[-a0]]), np.array([[scale]]), np.array([[(b[1] - b[0] * a0) / scale]]),
                np.array([[b[0]]]))
    b = np.concatenate([np.zeros(3 - num.size), num])
    a1, a0 = den[1], den[2]
    if a1 * a1 < 4 * a0:  # complex pair: scaled form, entries of the order of the section's frequency
        w = np.sqrt(a0)
        A = np.array([[0.0, w], [-w, -a1]])
        B = np.array([[0.0], [w]])
        # C (sI - A)^-1 B = (c1 w^2 + c2 w s) / (s^2 + a1 s + w^2)
        c2 = (b[1] - b[0] * a1) / w
        c1 = (b[2] - b[0] * a0) / (w * w)
        return A, B, np.array([[c1, c2]]), np.array([[b[0]]])
    # real roots: partial fractions (distinct) or a Jordan block (repeated)
    r = np.sort(np.real(np.roots(den)))
    rem = np.polysub(b, b[0] * den)[1:]  # numerator of the strictly proper part, degree <= 1
    if abs(r[0] - r[1]) > 1e-9 * max(abs(r).max(), 1.0):
        res = [np.polyval(rem, ri) / (ri - rj) for ri, rj in ((r[0], r[1]), (r[1], r[0]))]
        sc = [max(abs(ri), 1.0) for ri in r]
        return (np.diag(r), np.array([[sc[0]], [sc[1]]]), np.array([[res[0] / sc[0], res[1] / sc[1]]]),
                np.array([[b[0]]]))
    p0 = r[0]
    # rem(s)/(s - p)^2 = c1/(s - p)^2 + c2/(s - p) with c2 = rem[0], c1 = rem(p)
    A = np.array([[p0, 1.0], [0.0, p0]])
    return A, np.array([[0.0], [1.0]]), np.array([[np.polyval(rem, p0), rem[0]]]), np.array([[b[0]]])


def series(first: tuple, second: tuple) -> tuple[np.ndarray, ...]:
    """Series connection ``second * first`` of two SISO state-space blocks ``(A, B, C, D)``."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def sections_to_ss(sections: list[tuple[np.ndarray, np.ndarray]], gain: float,
                   balance: bool = True) -> tuple[np.ndarray, ...]:
    """Realise ``gain * prod(num_i/den_i)`` section by section, then balance.

    Parameters
    ----------
    sections : list of (num, den)
        Polynomial coefficients (highest power first) of each section,
        ``deg den`` in {0, 1, 2}, ``deg num <= deg den``.
    gain : float
        Overall gain.
    balance : bool
        Balance the result by a diagonal similarity (a controller's internal realisation); a plant
        keeps the section states of :func:`section_state_names` (the coordinates its weights use).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, C, D)``, balanced unless ``balance`` is false.

    Examples
    --------
    >>> A, B, C, D = sections_to_ss([([1.0], [1.0, 1.0])], 3.0)  # 3/(s + 1)
    >>> A.tolist(), (C @ B).item(), D.item()
    ([[-1.0]], 3.0, 0.0)
    """
    blocks = []
    const = float(gain)
    for num, den in _proper_sections(sections):
        if num.size == 0:
            const = 0.0
            continue
        if den.size == 1:
            const *= num[0] / den[0] if num.size == 1 else 0.0
            continue
        blocks.append(_section(num, den))
    if not blocks:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[const]])
    g = abs(const) ** (1.0 / len(blocks)) if const != 0 else 0.0
    sys = None
    for i, (A, B, C, D) in enumerate(blocks):
        s = g * (np.sign(const) if i == 0 else 1.0)
        blk = (A, B, C * s, D * s)
        sys = blk if sys is None else series(sys, blk)
    A, B, C, D = sys
    if not balance:
        return A, B, C, D
    A, sc = statespace.balance(A)
    return A, B / sc[:, None], C * sc[None, :], D


def _proper_sections(sections) -> list[tuple[np.ndarray, np.ndarray]]:
    """Sections with leading zeros trimmed, checked (a zero denominator, an improper section)."""
    out = []
    for num, den in sections:
        num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
        if den.size == 0:
            raise ModelError("a section has a zero denominator")
        if num.size > den.size:
            raise ModelError(f"improper section: numerator degree {num.size - 1} > denominator degree {den.size - 1}")
        out.append((num, den))
    return out


def section_state_names(sections) -> tuple[str, ...]:
    """Names of the states of a section realisation (:func:`sections_to_ss` with ``balance=False``), in order.

    A complex pole pair ``w^2/(s^2 + a1 s + w^2)`` has the states ``x`` (the section's input through its
    poles at unit DC gain) and ``x'/w`` (its rate over the pair's frequency, the same unit); a real pole
    ``p`` one state (its input through ``|p|/(s - p)``, or ``1/(s - p)`` for ``|p| < 1``); two real poles
    in one section two such states. Section ``k`` is driven by the output of section ``k - 1`` (the first
    by the plant's input; the overall gain is spread evenly over the sections).

    Parameters
    ----------
    sections : list of (num, den)
        As :func:`sections_to_ss`.

    Returns
    -------
    tuple of str
        One name per state, with the section's pole frequency.
    """
    names = []
    k = 0
    for num, den in _proper_sections(sections):
        if num.size == 0 or den.size == 1:
            continue
        k += 1
        roots = np.roots(den)
        f = float(np.max(np.abs(roots))) / (2 * np.pi)
        if den.size == 3 and den[1] ** 2 < 4 * den[0] * den[2]:
            names += [f"s{k}.x [section {k}: pole pair {f:.4g} Hz, its filtered input]",
                      f"s{k}.v [section {k}: pole pair {f:.4g} Hz, rate / omega_n]"]
        else:
            for j, r in enumerate(sorted(np.real(roots))):
                names.append(f"s{k}.{'ab'[j] if den.size == 3 else 'x'} [section {k}: real pole "
                             f"{abs(r) / (2 * np.pi):.4g} Hz, its filtered input]")
    return tuple(names)


def zpk_sections(zeros, poles, gain: float) -> tuple[list, float]:
    """Pair zeros with poles by frequency into first- and second-order sections.

    Complex pole pairs make second-order sections, real poles first-order
    ones; each complex zero pair joins the complex pole pair nearest in
    frequency, each real zero the nearest section with room (two real poles
    are merged into one section when a complex zero pair needs the room).

    Parameters
    ----------
    zeros, poles : array_like
        Complex zeros and poles.
    gain : float
        Gain ``k`` of ``k prod(s - z)/prod(s - p)``.

    Returns
    -------
    sections : list of (num, den)
        Sections with real coefficients.
    gain : float
        The gain.

    Examples
    --------
    >>> secs, k = zpk_sections([], [-1.0, -2.0], 2.0)  # two real poles: two first-order sections
    >>> [(num.tolist(), den.tolist()) for num, den in secs], k
    ([([1.0], [1.0, 1.0]), ([1.0], [1.0, 2.0])], 2.0)
    """
    pz, pp = _pairs(np.atleast_1d(zeros)), _pairs(np.atleast_1d(poles))
    if sum(g.size for g in pz) > sum(g.size for g in pp):
        raise ModelError("improper plant: more zeros than poles")
    secs = [{"p": list(g), "z": []} for g in pp]

    def freq(g):
        return float(np.min(np.abs(g)))

    for zg in sorted([g for g in pz if g.size == 2], key=freq):
        cands = [s for s in secs if len(s["p"]) == 2 and not s["z"]]
        if not cands:
            reals = sorted([s for s in secs if len(s["p"]) == 1 and not s["z"]], key=lambda s: abs(s["p"][0]))
            if len(reals) < 2:
                raise ModelError("cannot pair the zeros with the poles")
            a, b = reals[0], reals[1]
            secs.remove(b)
            a["p"] += b["p"]
            cands = [a]
        best = min(cands, key=lambda s: abs(freq(np.array(s["p"])) - freq(zg)))
        best["z"] = list(zg)
    for z in sorted([g[0] for g in pz if g.size == 1], key=abs):
        room = [s for s in secs if len(s["z"]) < len(s["p"])]
        best = min(room, key=lambda s: abs(freq(np.array(s["p"])) - abs(z)))
        best["z"].append(z)
    return [(np.real(np.poly(s["z"])) if s["z"] else np.array([1.0]), np.real(np.poly(s["p"]))) for s in secs], \
        float(gain)


def tf_realization(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, ...]:
    """Well-conditioned ``(A, B, C, D)`` of a proper SISO ``num/den`` (via zeros, poles and sections)."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise DesignError("controller denominator is zero")
    if num.size > den.size:
        raise DesignError("improper controller: numerator degree above denominator degree")
    if num.size == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
    secs, k = zpk_sections(np.roots(num), np.roots(den), num[0] / den[0])
    return sections_to_ss(secs, k)


def roots_array(roots) -> np.ndarray:
    """Complex array of zeros or poles given as numbers or ``[re, im]`` pairs."""
    return np.array([complex(*q) if isinstance(q, (list, tuple)) else complex(q) for q in (roots or ())],
                    dtype=complex)


def tf_plant(sections: list, gain: float, Ts: float | None = None, delay_s: float = 0.0) -> StateSpace:
    """State space of a transfer-function plant (one output: the position) from its sections.

    Parameters
    ----------
    sections : list of (num, den)
        First- and second-order factors in ``s`` (or ``z``), highest power first (:func:`zpk_sections`
        pairs zeros and poles into them).
    gain : float
        Overall gain.
    Ts : float, optional
        Sample time in s of a plant in ``z``.
    delay_s : float
        Input delay in s.

    Returns
    -------
    StateSpace
        The section realisation (the states :func:`section_state_names` names; unbalanced: the
        coordinates weights use), continuous or discrete with ``Ts``.
    """
    A, B, C, D = sections_to_ss(sections, gain, balance=False)
    return StateSpace(A, B, C, D, Ts, states=section_state_names(sections), inputs=("u [V]",), outputs=("x [m]",),
                      delay_s=delay_s)


def polynomial_sections(num, den) -> tuple[list, float]:
    """The sections and gain of ``num/den`` (coefficients, highest power first), through its zeros and poles."""
    num = np.trim_zeros(np.array(num, dtype=float), "f")
    den = np.trim_zeros(np.array(den, dtype=float), "f")
    if num.size > den.size:
        raise ModelError("improper plant: numerator degree above denominator degree")
    return zpk_sections(np.roots(num), np.roots(den), num[0] / den[0])


def ss_plant(A, B, C, D=None, Ts: float | None = None, delay_s: float = 0.0,
             states: tuple | None = None) -> StateSpace:
    """State space of a plant given as matrices, exactly as written (output 0 the position).

    The states are the user's own (``states`` names them, default ``x1 ... xn``): weights and
    state-feedback gains act on them. Every numerical step that needs a balanced model (frequency
    responses, Riccati equations, eigenvectors) balances internally and transforms back.

    Parameters
    ----------
    A, B, C, D : array_like
        The matrices (SI units); ``D`` defaults to zero.
    Ts : float, optional
        Sample time in s of a discrete plant.
    delay_s : float
        Input delay in s.
    states : tuple of str, optional
        Names of the states with units.

    Returns
    -------
    StateSpace
        The plant.
    """
    A = np.array(A, dtype=float)
    B = np.array(B, dtype=float).reshape(A.shape[0], -1)
    C = np.array(C, dtype=float).reshape(-1, A.shape[0])
    D = np.array(D, dtype=float).reshape(C.shape[0], B.shape[1]) if D is not None \
        else np.zeros((C.shape[0], B.shape[1]))
    names = tuple(states) if states else tuple(f"x{i + 1} [state {i + 1} of A as written]" for i in range(A.shape[0]))
    outputs = ("x [m]", "i [A]")[:C.shape[0]]
    return StateSpace(A, B, C, D, Ts, states=names, inputs=("u [V]",), outputs=outputs, delay_s=delay_s)
