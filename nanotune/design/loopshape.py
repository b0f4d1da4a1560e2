"""Loop-shaping controllers: a product of blocks, each discretised on its own.

``C = prod_b C_b`` in the order written, every block a gain times first- and second-order factors
in ``x = s/w`` (:class:`Factor`): ``x`` (a root at ``s = 0``), ``x + 1`` and ``x^2 + 2 zeta x + 1``,
in the numerator or the denominator. The blocks engineers use (:func:`make_block`):

- ``gain`` ``k``;
- ``integrator`` ``(s + 2 pi f_i)/s``: unit gain above its corner ``f_i``, an integrator below;
- ``lead_lag`` ``(s/w_z + 1)/(s/w_p + 1)`` (unit DC gain), given by ``f_zero_hz`` and ``f_pole_hz``
  or by its centre ``f_hz = sqrt(f_z f_p)`` and its largest phase ``phase_deg`` (``sin phi =
  (a - 1)/(a + 1)``, ``a = f_p/f_z``; a negative phase is a lag);
- ``notch`` and ``second_order`` ``(x_z^2 + 2 zeta_z x_z + 1)/(x_p^2 + 2 zeta_p x_p + 1)`` (unit DC
  gain; a notch of ``depth_db`` has ``zeta_z = zeta_p 10^(-depth/20)``, of ``width_hz`` ``zeta_p =
  width/(2 f_p)``, its -3 dB width when deep; ``f_z != f_p`` skews it);
- ``low_pass`` of order 1 or 2 (``zeta``);
- ``transfer_function``: any proper ``num/den`` in ``s``.

Each block is discretised on its own: Tustin prewarped at its own frequency (the response of the
block at ``f`` is then exactly its continuous response at the warped frequency
``s = j c tan(w Ts/2)``, ``c = w_p / tan(w_p Ts/2)``, equal at ``w_p``), plain Tustin, ZOH (the block's
continuous realisation sampled through a hold) or matched (poles and zeros ``z = e^{s Ts}``, zeros at
infinity to ``z = -1``, the gain matched at DC, else at the Nyquist frequency, else at the block's
frequency). A Tustin integrator's pole is ``z = 1`` exactly.

Realisation: section by section in ``delta = z - 1`` (:func:`realize`): each block's poles and zeros
as ``z - 1`` (computed from ``s`` directly: ``2 r/(c - r)`` for Tustin, ``expm1(r Ts)`` matched), the
sections realised in the scaled forms of :mod:`nanotune.plant.realize`, and ``A = I + A_delta``:
a pole at ``1 - 3e-5`` keeps its offset to full relative precision (also when ``export`` stores
``A - I`` in single precision).

Gradients: :mod:`nanotune.design.shapegrad`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nanotune.design.cascade import discretize_ss
from nanotune.errors import DesignError
from nanotune.plant.realize import sections_to_ss, series, zpk_sections
from nanotune.plant.statespace import balance, ss_zpk

#: the block types, in the order the docs list them
BLOCK_TYPES = ("gain", "integrator", "lead_lag", "notch", "second_order", "low_pass", "transfer_function")


@dataclass(frozen=True)
class Factor:
    """One factor ``F`` of a block, in ``x = s/w``.

    Attributes
    ----------
    order : int
        0: ``x``; 1: ``x + 1``; 2: ``x^2 + 2 zeta x + 1``.
    w : float
        Its frequency, rad/s (negative for a root in the right half plane).
    zeta : float
        Damping of a second-order factor, 1.
    numerator : bool
        In the numerator (zeros) or the denominator (poles).
    """

    order: int
    w: complex
    zeta: complex = 0.0
    numerator: bool = True

    def value(self, s: np.ndarray) -> np.ndarray:
        """``F(s)``."""
        x = s / self.w
        return x if self.order == 0 else x + 1.0 if self.order == 1 else x * x + 2.0 * self.zeta * x + 1.0

    def d_w(self, s: np.ndarray) -> np.ndarray:
        """``dF/dw``."""
        x = s / self.w
        return -(2.0 * x * x + 2.0 * self.zeta * x) / self.w if self.order == 2 else -x / self.w

    def d_zeta(self, s: np.ndarray) -> np.ndarray:
        """``dF/dzeta``."""
        return 2.0 * s / self.w if self.order == 2 else np.zeros_like(s)

    def d_s(self, s: np.ndarray) -> np.ndarray:
        """``dF/ds``."""
        return (2.0 * s / self.w + 2.0 * self.zeta) / self.w if self.order == 2 else np.full_like(s, 1.0 / self.w)

    def roots(self) -> np.ndarray:
        """Its roots in ``s``, rad/s."""
        if self.order == 0:
            return np.zeros(1, dtype=complex)
        if self.order == 1:
            return np.array([-self.w], dtype=complex)
        d = np.sqrt(complex(self.zeta) ** 2 - 1.0)
        return np.array([self.w * (-self.zeta + d), self.w * (-self.zeta - d)], dtype=complex)

    @property
    def zpk_gain(self) -> complex:
        """``g`` with ``F = g prod (s - r)``: ``1/w^order`` (``1/w`` for ``x``)."""
        return 1.0 / self.w ** max(self.order, 1)


@dataclass(frozen=True)
class BlockDef:
    """A block as written: its type, its parameters and how it is discretised.

    Attributes
    ----------
    type : str
        One of :data:`BLOCK_TYPES`.
    values : dict
        Its parameters by name (Hz, 1, dB, deg; the tunable ones).
    order : int
        A low-pass's order (1 or 2).
    method : str
        ``tustin``, ``zoh`` or ``matched``.
    prewarp : str or float
        ``"block"`` (at the block's frequency), ``"none"`` (plain bilinear) or a frequency in Hz.
    num, den : tuple
        A ``transfer_function`` block's coefficients in ``s``, highest power first.
    """

    type: str
    values: dict = field(default_factory=dict)
    order: int = 2
    method: str = "tustin"
    prewarp: object = "block"
    num: tuple = ()
    den: tuple = ()


@dataclass(frozen=True)
class Block:
    """A block ready to evaluate: ``gain * prod F^(+-1)``.

    Attributes
    ----------
    type : str
        Its type.
    gain : float
        The gain in front of the factors.
    factors : tuple of Factor
        Its factors.
    f_hz : float
        Its frequency (the default prewarp, and where ``describe`` places it), Hz; 0 for a gain.
    method : str
        How it is discretised.
    warp_w : float or None
        The Tustin prewarp frequency, rad/s (``None``: plain bilinear).
    """

    type: str
    gain: complex
    factors: tuple
    f_hz: float
    method: str = "tustin"
    warp_w: complex | None = None


def _w(f_hz):
    return 2.0 * np.pi * f_hz


def _need(values: dict, keys: tuple, what: str) -> list:
    missing = [k for k in keys if k not in values]
    if missing:
        raise DesignError(f"{what} block needs {', '.join(missing)}")
    return [values[k] for k in keys]


def _notch_values(v: dict) -> tuple:
    """``(f_z, zeta_z, f_p, zeta_p)`` of a notch from its frequency, depth and width (or dampings)."""
    if "f_hz" in v:
        fz = fp = v["f_hz"]
    else:
        fz, fp = _need(v, ("f_zero_hz", "f_pole_hz"), "a skewed notch")
    zp = v["zeta_pole"] if "zeta_pole" in v else _need(v, ("width_hz",), "a notch")[0] / (2.0 * fp)
    zz = v["zeta_zero"] if "zeta_zero" in v else zp * 10.0 ** (-_need(v, ("depth_db",), "a notch")[0] / 20.0)
    return fz, zz, fp, zp


def _lead_values(v: dict) -> tuple:
    """``(f_z, f_p)`` of a lead or lag from its corners or its centre and phase."""
    if "f_zero_hz" in v or "f_pole_hz" in v:
        return tuple(_need(v, ("f_zero_hz", "f_pole_hz"), "a lead_lag"))
    f, ph = _need(v, ("f_hz", "phase_deg"), "a lead_lag")
    s = np.sin(ph * np.pi / 180.0)
    a = np.sqrt((1.0 + s) / (1.0 - s))  # sqrt(f_p / f_z)
    return f / a, f * a


def _tf_factors(num, den) -> tuple[complex, list]:
    """Gain and factors of ``num/den`` in ``s``."""
    num = np.trim_zeros(np.asarray(num, dtype=float), "f")
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    if num.size == 0 or den.size == 0:
        raise DesignError("a transfer_function block needs a nonzero numerator and denominator")
    if num.size > den.size:
        raise DesignError("a transfer_function block must be proper (numerator degree <= denominator degree)")
    gain = num[0] / den[0]
    factors = []
    for roots, is_num in ((np.roots(num), True), (np.roots(den), False)):
        for r in roots:
            if abs(r.imag) > 1e-12 * max(abs(r), 1.0):
                if r.imag > 0:
                    w = abs(r)
                    factors.append(Factor(2, w, -r.real / w, is_num))
            elif r.real == 0:
                factors.append(Factor(0, 1.0, 0.0, is_num))
            else:
                factors.append(Factor(1, -r.real, 0.0, is_num))
    for fc in factors:  # F = g prod (s - r): the gain in front of the factors
        gain = gain / fc.zpk_gain if fc.numerator else gain * fc.zpk_gain
    return gain, factors


def _factors(d: BlockDef) -> tuple[complex, list, float]:
    """Gain, factors and frequency (Hz) of a block definition (complex values pass through)."""
    v, t = d.values, d.type
    if t == "gain":
        return _need(v, ("k",), "a gain")[0], [], 0.0
    if t == "integrator":
        f = _need(v, ("f_hz",), "an integrator")[0]
        return 1.0, [Factor(1, _w(f), 0.0, True), Factor(0, _w(f), 0.0, False)], f
    if t == "lead_lag":
        fz, fp = _lead_values(v)
        return 1.0, [Factor(1, _w(fz), 0.0, True), Factor(1, _w(fp), 0.0, False)], np.sqrt(fz * fp)
    if t in ("notch", "second_order"):
        fz, zz, fp, zp = _notch_values(v) if t == "notch" else _need(
            v, ("f_zero_hz", "zeta_zero", "f_pole_hz", "zeta_pole"), "a second_order")
        return 1.0, [Factor(2, _w(fz), zz, True), Factor(2, _w(fp), zp, False)], fz if t == "notch" else fp
    if t == "low_pass":
        f = _need(v, ("f_hz",), "a low_pass")[0]
        if d.order == 1:
            return 1.0, [Factor(1, _w(f), 0.0, False)], f
        return 1.0, [Factor(2, _w(f), v.get("zeta", np.sqrt(0.5)), False)], f
    if t == "transfer_function":
        g, fs = _tf_factors(d.num, d.den)
        return g, fs, 0.0
    raise DesignError(f"unknown block type {t!r} (expected one of: {', '.join(BLOCK_TYPES)})")


def _check(d: BlockDef, gain, factors: list) -> None:
    """Refuse a block whose values make no controller (real values only)."""
    if d.type == "gain" and gain == 0:
        raise DesignError("a gain block of 0 opens the loop")
    if d.type == "transfer_function":
        return
    for fc in factors:
        if not (np.isfinite(fc.w) and fc.w > 0):
            raise DesignError(f"a {d.type} block needs positive frequencies")
        if fc.order == 2 and not (np.isfinite(fc.zeta) and (fc.zeta > 0 or fc.numerator and fc.zeta >= 0)):
            raise DesignError(f"a {d.type} block needs damping >= 0 at its zeros and > 0 at its poles")
    if d.type == "lead_lag" and abs(factors[0].w - factors[1].w) <= 1e-12 * factors[1].w:
        raise DesignError("a lead_lag block with f_zero = f_pole is no lead nor lag")
    if d.type == "lead_lag" and "phase_deg" in d.values and not -90 < d.values["phase_deg"] < 90:
        raise DesignError("a lead_lag block's phase_deg lies strictly between -90 and 90")


def make_block(d: BlockDef, Ts: float | None, check: bool = True) -> Block:
    """The evaluable form of a block definition.

    Parameters
    ----------
    d : BlockDef
        The block.
    Ts : float or None
        Sample time, s (``None``: continuous, no discretisation).
    check : bool
        Refuse invalid values (off for the complex-step derivative, whose values are complex).

    Returns
    -------
    Block
        Its gain, factors and discretisation.

    Raises
    ------
    DesignError
        Values that make no controller, or a prewarp frequency not below the Nyquist frequency.
    """
    gain, factors, f_hz = _factors(d)
    if check:
        _check(d, gain, factors)
    warp = None
    if Ts is not None and d.method == "tustin" and d.prewarp != "none":
        fw = f_hz if d.prewarp == "block" else d.prewarp
        if fw:
            if check and not np.real(fw) * Ts < 0.5:
                raise DesignError(f"a {d.type} block prewarped at {np.real(fw):.6g} Hz: not below the Nyquist "
                                  f"frequency {0.5 / Ts:.6g} Hz (prewarp: none, or a lower prewarp_hz)")
            warp = _w(fw)
    return Block(d.type, gain, tuple(factors), f_hz, d.method, warp)


def tustin_c(warp_w, Ts: float):
    """Tustin's ``c`` of ``s = c (z - 1)/(z + 1)``: ``w_p / tan(w_p Ts/2)``, or ``2/Ts``."""
    return 2.0 / Ts if warp_w is None else warp_w / np.tan(warp_w * Ts / 2.0)


def s_points(b: Block, f_hz: np.ndarray, Ts: float | None) -> np.ndarray:
    """The ``s`` at which a continuous or Tustin block's continuous form gives its response at ``f_hz``."""
    w = _w(np.asarray(f_hz, dtype=float))
    if Ts is None:
        return 1j * w
    return 1j * tustin_c(b.warp_w, Ts) * np.tan(w * Ts / 2.0)


def _analog(b: Block, s: np.ndarray) -> np.ndarray:
    out = np.full(s.shape, complex(b.gain))
    for fc in b.factors:
        out = out * fc.value(s) if fc.numerator else out / fc.value(s)
    return out


def digital_zpk(b: Block, Ts: float) -> tuple[np.ndarray, np.ndarray, float]:
    """A sampled block as ``K prod (delta - d_z)/prod (delta - d_p)`` in ``delta = z - 1``.

    Parameters
    ----------
    b : Block
        The block.
    Ts : float
        Sample time, s.

    Returns
    -------
    dz, dp : numpy.ndarray
        Zeros and poles as ``z - 1``.
    K : float
        The gain.
    """
    zs = [r for fc in b.factors if fc.numerator for r in fc.roots()]
    ps = [r for fc in b.factors if not fc.numerator for r in fc.roots()]
    G = complex(b.gain)
    for fc in b.factors:
        G = G * fc.zpk_gain if fc.numerator else G / fc.zpk_gain
    extra = [-2.0] * (len(ps) - len(zs))  # zeros at infinity: z = -1
    if b.method == "zoh":
        return _zoh_zpk(b, zs, ps, G, Ts)
    if b.method == "tustin":
        c = tustin_c(b.warp_w, Ts)
        dz = np.array([2 * r / (c - r) for r in zs] + extra, dtype=complex)
        dp = np.array([2 * r / (c - r) for r in ps], dtype=complex)
        K = G * np.prod([c - r for r in zs]) / np.prod([c - r for r in ps])
        return dz, dp, float(np.real(K))
    dz = np.array([np.expm1(r * Ts) for r in zs] + extra, dtype=complex)
    dp = np.array([np.expm1(r * Ts) for r in ps], dtype=complex)
    return dz, dp, _matched_gain(b, dz, dp, Ts)


def _matched_gain(b: Block, dz: np.ndarray, dp: np.ndarray, Ts: float) -> float:
    """The matched block's gain: its response matched at DC, else at the Nyquist frequency, else at its frequency."""
    def unit(delta):
        return np.prod(delta - dz) / np.prod(delta - dp)

    wb = _w(np.real(b.f_hz) or 0.25 / Ts)
    with np.errstate(all="ignore"):
        points = ((_analog(b, np.zeros(1, dtype=complex))[0], unit(0.0), True),
                  (_at_infinity(b), unit(-2.0), True),
                  (_analog(b, np.array([1j * wb]))[0], unit(np.expm1(1j * wb * Ts)), False))
    for h, u, real in points:
        if np.isfinite(h) and np.isfinite(u) and abs(h) > 0 and abs(u) > 0:
            k = h / u
            return float(k.real) if real else float(np.sign(k.real) * abs(k))
    raise DesignError(f"a matched {b.type} block has no frequency to match its gain at")


def _at_infinity(b: Block) -> complex:
    """A block's response as ``s -> infinity`` (``inf`` or 0 when not biproper)."""
    deg = sum(fc.order or 1 for fc in b.factors if fc.numerator) - sum(fc.order or 1 for fc in b.factors
                                                                       if not fc.numerator)
    if deg != 0:
        return complex(np.inf) if deg > 0 else 0j
    lead = complex(b.gain)
    for fc in b.factors:
        g = 1.0 / fc.w ** (fc.order or 1)
        lead = lead * g if fc.numerator else lead / g
    return lead


def _continuous_ss(b: Block) -> tuple:
    """The block's continuous section realisation ``(A, B, C, D)``."""
    zs = [r for fc in b.factors if fc.numerator for r in fc.roots()]
    ps = [r for fc in b.factors if not fc.numerator for r in fc.roots()]
    G = complex(b.gain)
    for fc in b.factors:
        G = G * fc.zpk_gain if fc.numerator else G / fc.zpk_gain
    secs, k = zpk_sections(np.array(zs, dtype=complex), np.array(ps, dtype=complex), float(np.real(G)))
    return sections_to_ss(secs, k, balance=False)


def _zoh_zpk(b: Block, zs, ps, G, Ts: float) -> tuple[np.ndarray, np.ndarray, float]:
    """A ZOH block's zeros and poles as ``z - 1`` (the poles exactly ``expm1(p Ts)``)."""
    A, B, C, D = discretize_ss(_continuous_ss(b), Ts, "zoh")
    if A.shape[0] == 0:
        return np.zeros(0, dtype=complex), np.zeros(0, dtype=complex), float(D[0, 0])
    z, _, k = ss_zpk(A - np.eye(A.shape[0]), B, C, D)  # in delta: C (delta I - (A - I))^-1 B + D
    return z, np.array([np.expm1(p * Ts) for p in ps], dtype=complex), k


def block_response(b: Block, f_hz: np.ndarray, Ts: float | None) -> np.ndarray:
    """A block's response at ``f_hz`` (``z = e^{j 2 pi f Ts}``, or ``s = j 2 pi f`` when continuous).

    Parameters
    ----------
    b : Block
        The block.
    f_hz : numpy.ndarray
        Frequencies, Hz.
    Ts : float or None
        Sample time, s.

    Returns
    -------
    numpy.ndarray
        Complex response (the block's unit).

    Examples
    --------
    >>> b = make_block(BlockDef("notch", {"f_hz": 60.0, "depth_db": 20.0, "width_hz": 10.0}), 1 / 4000)
    >>> round(float(abs(block_response(b, np.array([60.0]), 1 / 4000)[0])), 12)  # Tustin prewarped at 60 Hz: -20 dB there
    0.1
    """
    f = np.asarray(f_hz, dtype=float)
    if Ts is None or b.method == "tustin":
        return _analog(b, s_points(b, f, Ts))
    dz, dp, K = digital_zpk(b, Ts)
    delta = np.expm1(1j * _w(f) * Ts)
    out = np.full(f.shape, complex(K))
    for r in dz:
        out = out * (delta - r)
    for r in dp:
        out = out / (delta - r)
    return out


@dataclass(frozen=True)
class LoopShape:
    """A controller of blocks ``C = prod_b C_b`` on the error.

    Attributes
    ----------
    defs : tuple of BlockDef
        The blocks as written.
    Ts : float or None
        Sample time, s (``None``: continuous).
    """

    defs: tuple
    Ts: float | None

    @property
    def blocks(self) -> list[Block]:
        """The evaluable blocks (checked)."""
        return [make_block(d, self.Ts) for d in self.defs]

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """``C`` at ``f_hz`` (V per error unit), the product of the blocks' responses.

        Examples
        --------
        >>> shape = LoopShape((BlockDef("gain", {"k": 2.0}), BlockDef("integrator", {"f_hz": 1.0})), 1 / 4000)
        >>> np.round(np.abs(shape.response(np.array([100.0]))), 6).tolist()  # 2 |(s + 2 pi)/s| at 100 Hz
        [2.0001]
        """
        out = np.ones(np.shape(f_hz), dtype=complex)
        for b in self.blocks:
            out = out * block_response(b, f_hz, self.Ts)
        return out

    def realization(self) -> tuple[np.ndarray, ...]:
        """``(A, B, C, D)`` of ``C``: sections in ``delta = z - 1`` (module docstring), balanced."""
        sys = None
        for b in self.blocks:
            if self.Ts is None:
                blk = _continuous_ss(b)
            else:
                dz, dp, K = digital_zpk(b, self.Ts)
                secs, k = zpk_sections(dz, dp, K)
                blk = sections_to_ss(secs, k, balance=False)
            sys = blk if sys is None else series(sys, blk)
        A, B, C, D = sys
        if A.shape[0]:
            A, sc = balance(A)
            B, C = B / sc[:, None], C * sc[None, :]
            if self.Ts is not None:
                A = A + np.eye(A.shape[0])
        return A, B, C, D

    def sos(self) -> np.ndarray:
        """Second-order sections in ``z^-1`` (scipy's layout: rows ``[b0, b1, b2, 1, a1, a2]``), one or more per block.

        Returns
        -------
        numpy.ndarray
            Shape ``(n_sections, 6)``; their product is ``C(z)``.
        """
        if self.Ts is None:
            raise DesignError("a continuous controller has no sampled sections")
        rows = []
        for b in self.blocks:
            dz, dp, K = digital_zpk(b, self.Ts)
            secs, k = zpk_sections(dz, dp, K)
            if not secs:
                rows.append([k, 0.0, 0.0, 1.0, 0.0, 0.0])
                continue
            for i, (num, den) in enumerate(secs):
                rows.append(_z_row(num * (k if i == 0 else 1.0), den))
        return np.array(rows, dtype=float)


def _z_row(num_d: np.ndarray, den_d: np.ndarray) -> list:
    """A section in ``delta`` (coefficients, highest power first) as a row ``[b0, b1, b2, 1, a1, a2]`` in ``z^-1``."""
    def in_z(p):  # p(delta) with delta = z - 1, as coefficients in z (highest power first)
        out = np.zeros(1)
        for c in p:
            out = np.polyadd(np.polymul(out, [1.0, -1.0]), [c])
        return out

    bz, az = in_z(np.atleast_1d(num_d)), in_z(np.atleast_1d(den_d))
    n = az.size - 1
    b = np.concatenate([np.zeros(n - (bz.size - 1)), bz]) / az[0]
    a = az / az[0]
    return list(np.concatenate([b, np.zeros(3 - b.size)])) + list(np.concatenate([a, np.zeros(3 - a.size)]))


def describe_block(d: BlockDef, Ts: float | None) -> dict:
    """A block as ``describe`` and ``controller.json`` list it: type, parameters, frequency (Hz), discretisation.

    Parameters
    ----------
    d : BlockDef
        The block.
    Ts : float or None
        Sample time, s.

    Returns
    -------
    dict
        ``type``, ``parameters`` (as written), ``f_hz``, the continuous ``zeros_hz``/``poles_hz`` as
        ``[f_hz, zeta]`` (``zeta`` ``None`` for a real root, ``f_hz`` 0 for one at ``s = 0``), ``discretization``.
    """
    b = make_block(d, Ts)
    zp = {"zeros": [], "poles": []}
    for fc in b.factors:
        zp["zeros" if fc.numerator else "poles"].append(
            [0.0 if fc.order == 0 else float(abs(np.real(fc.w))) / (2 * np.pi),
             float(np.real(fc.zeta)) if fc.order == 2 else None])
    how = "continuous" if Ts is None else d.method
    if not b.factors:
        how = "static"
    elif Ts is not None and d.method == "tustin":
        how += (f" prewarped at {np.real(b.warp_w) / (2 * np.pi):.6g} Hz" if b.warp_w is not None else " (no prewarp)")
    return {"type": d.type, "parameters": {k: float(v) for k, v in d.values.items()}, "f_hz": float(np.real(b.f_hz)),
            "gain": float(np.real(b.gain)), "zeros_hz": zp["zeros"], "poles_hz": zp["poles"], "discretization": how,
            **({"order": d.order} if d.type == "low_pass" else {})}


__all__ = ["BLOCK_TYPES", "Block", "BlockDef", "Factor", "LoopShape", "block_response", "describe_block",
           "digital_zpk", "make_block", "s_points", "tustin_c"]
