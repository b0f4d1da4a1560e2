"""The exact gradient of a loop shape's response in its blocks' parameters (:mod:`nanotune.design.loopshape`).

Tustin and continuous blocks: the factors' derivatives in ``w``, ``zeta``, the gain and the prewarp
frequency (analytic), chained to the block's own parameters (``f_hz``, ``depth_db``, ``phase_deg``,
...) by complex-step differentiation of :func:`~nanotune.design.loopshape.make_block` (exact to
rounding: no subtraction). ZOH and matched blocks: central differences of the block's own response
(no loop). The other blocks enter as their product, exactly.
"""

from __future__ import annotations

import numpy as np

from nanotune.design.loopshape import Block, BlockDef, block_response, make_block, s_points, tustin_c

#: relative step of the central differences of a ZOH or matched block's response
FD_STEP = 1e-6
#: step of the complex-step derivative of a block's factors in its parameters
CS_STEP = 1e-30


def _internal(b: Block) -> np.ndarray:
    """The block's internal parameters: gain, each factor's ``w`` and ``zeta``, the prewarp ``w_p``."""
    vals = [b.gain] + [v for fc in b.factors for v in (fc.w, fc.zeta)] + [b.warp_w if b.warp_w is not None else 0.0]
    return np.array(vals, dtype=complex)


def _internal_gradient(b: Block, s: np.ndarray, Ts: float | None) -> np.ndarray:
    """``dC_b/d(internal)`` at ``s`` (rows: gain, ``w_i``, ``zeta_i`` per factor, ``w_p``)."""
    F = [fc.value(s) for fc in b.factors]
    rows = []
    base = np.ones(s.shape, dtype=complex)
    for fc, Fi in zip(b.factors, F, strict=True):
        base = base * Fi if fc.numerator else base / Fi
    rows.append(base)  # d/d gain

    def excluded(i):
        out = np.full(s.shape, complex(b.gain))
        for j, (fc, Fj) in enumerate(zip(b.factors, F, strict=True)):
            if j != i:
                out = out * Fj if fc.numerator else out / Fj
        return out

    d_s = np.zeros(s.shape, dtype=complex)
    for i, (fc, Fi) in enumerate(zip(b.factors, F, strict=True)):
        ex = excluded(i)
        k = ex if fc.numerator else -ex / (Fi * Fi)  # d(F^(+-1))/dF
        rows.append(k * fc.d_w(s))
        rows.append(k * fc.d_zeta(s))
        d_s = d_s + k * fc.d_s(s)
    if Ts is not None and b.warp_w is not None:  # s = j c tan(w Ts/2): ds/dw_p = s (dc/dw_p) / c
        u = b.warp_w * Ts / 2.0
        dc = 1.0 / np.tan(u) - u / np.sin(u) ** 2
        rows.append(d_s * s * dc / tustin_c(b.warp_w, Ts))
    else:
        rows.append(np.zeros(s.shape, dtype=complex))
    return np.array(rows)


def derivatives(defs: tuple, Ts: float | None, f_hz: np.ndarray, wanted: list[tuple[int, str]]) -> list[np.ndarray]:
    """``dC/dv`` of a loop shape's response for each block parameter ``(block index, name)`` of ``wanted``.

    Parameters
    ----------
    defs : tuple of BlockDef
        The blocks.
    Ts : float or None
        Sample time, s.
    f_hz : numpy.ndarray
        Frequencies, Hz.
    wanted : list of (int, str)
        The parameters: a block's index and the name of one of its ``values``.

    Returns
    -------
    list of numpy.ndarray
        One complex array per entry of ``wanted`` (V per error unit, per unit of the parameter).
    """
    f = np.asarray(f_hz, dtype=float)
    blocks = [make_block(d, Ts) for d in defs]
    H = [block_response(b, f, Ts) for b in blocks]
    pre = [np.ones(f.shape, dtype=complex)]
    for h in H:
        pre.append(pre[-1] * h)
    post = [np.ones(f.shape, dtype=complex)]
    for h in reversed(H):
        post.append(post[-1] * h)
    post = post[::-1]  # post[i] = prod_{j >= i} H_j
    out = []
    grads: dict = {}  # dC_b/d(internal) of each block, once
    for i, key in wanted:
        d, b = defs[i], blocks[i]
        others = pre[i] * post[i + 1]
        v = float(d.values[key])
        if Ts is not None and b.method != "tustin":
            h = FD_STEP * max(abs(v), 1e-12)
            hp, hm = (block_response(make_block(_with(d, key, v + e), Ts), f, Ts) for e in (h, -h))
            out.append(others * (hp - hm) / (2 * h))
            continue
        bc = make_block(_with(d, key, v + 1j * CS_STEP), Ts, check=False)
        J = np.imag(_internal(bc)) / CS_STEP  # d(internal)/dv, exact to rounding
        if i not in grads:
            grads[i] = _internal_gradient(b, s_points(b, f, Ts), Ts)
        out.append(others * (J @ grads[i]))
    return out


def _with(d: BlockDef, key: str, v) -> BlockDef:
    return BlockDef(d.type, {**d.values, key: v}, d.order, d.method, d.prewarp, d.num, d.den)


__all__ = ["CS_STEP", "FD_STEP", "derivatives"]
