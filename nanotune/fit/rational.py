"""A rational model of any stage from its FRF (``fit --model rational --poles P --zeros Z``).

It starts as the modal fit does (:mod:`nanotune.fit.modal`: vector fitting on the FRF with its delay
taken out) with ``P`` poles, keeps the ``Z`` zeros of the vector-fitting numerator nearest the
origin, and refines poles and zeros as (frequency, damping) pairs or real roots, the gain and the
delay: a ``transfer_function`` plant in zeros/poles/gain form.
"""

from __future__ import annotations

import numpy as np

from nanotune.errors import FitError
from nanotune.fit.modal import (
    DELAY_CANDIDATES,
    ZETA_RANGE,
    gain_parameter,
    sampled_response,
    start_poles,
    vector_fit,
    zoh,
)
from nanotune.fit.problem import Measurement, ResponseFit, point_weights
from nanotune.fit.solve import fit
from nanotune.params import Parameter, ParameterSet
from nanotune.plant.realize import tf_plant, zpk_sections


class RationalFit(ResponseFit):
    """The refinement of a rational model ``k prod(s - z)/prod(s - p) e^{-s T}`` (module docstring).

    Complex roots are (frequency, damping) pairs, real ones their frequency with a fixed sign; poles
    are stable by construction (positive damping, negative real roots); zeros keep the half plane
    of their start (a non-minimum-phase zero stays one).
    """

    solver_tolerance, nfev_per_parameter = 1e-10, 30

    def __init__(self, zeros: np.ndarray, poles: np.ndarray, gain: float, delay_s: float,
                 measurements: list[Measurement], Ts: float | None, delay_max_s: float, weighting: str = "auto",
                 emphasis: str = "log") -> None:
        params, self.layout = [], []
        for kind, roots in (("zero", zeros), ("pole", poles)):
            for i, a in enumerate(roots, 1):
                w = abs(a)
                if abs(a.imag) > 1e-9 * w:
                    zeta = -a.real / w
                    sgn = 1.0 if zeta >= 0 or kind == "pole" else -1.0
                    params += [Parameter(f"{kind}{i}.f_hz", w / (2 * np.pi), True, w / (2 * np.pi) / 3,
                                         w / (2 * np.pi) * 3),
                               Parameter(f"{kind}{i}.zeta", float(np.clip(abs(zeta), *ZETA_RANGE)), True, *ZETA_RANGE)]
                    self.layout.append((kind, i, "pair", sgn))
                else:
                    sgn = -1.0 if a.real <= 0 or kind == "pole" else 1.0
                    params.append(Parameter(f"{kind}{i}.f_hz", w / (2 * np.pi), True, w / (2 * np.pi) / 3,
                                            w / (2 * np.pi) * 3))
                    self.layout.append((kind, i, "real", sgn))
        params.append(gain_parameter("gain", gain))
        self.gain_sign = float(np.sign(gain) or 1.0)
        params.append(Parameter("delay_s", float(np.clip(delay_s, 0.0, delay_max_s)), True, 0.0, delay_max_s, log=False))
        self.Ts = Ts
        super().__init__(ParameterSet(tuple(params)), measurements, "rational", "log", weighting, emphasis)

    def roots(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Zeros and poles (rad/s, both of each pair), gain and delay for a parameter vector."""
        v = self.space.values(x)
        out = {"zero": [], "pole": []}
        for kind, i, form, sgn in self.layout:
            w = 2 * np.pi * v[f"{kind}{i}.f_hz"]
            if form == "pair":
                zeta = sgn * v[f"{kind}{i}.zeta"]
                re, im = -zeta * w, w * np.sqrt(max(1 - zeta * zeta, 0.0))
                out[kind] += [complex(re, im), complex(re, -im)]
            else:
                out[kind].append(complex(sgn * w, 0.0))
        return (np.array(out["zero"], dtype=complex), np.array(out["pole"], dtype=complex),
                self.gain_sign * v["gain"], v["delay_s"])

    def model_response(self, x: np.ndarray, f_hz: np.ndarray | None = None, out: np.ndarray | None = None,
                       model: str | None = None) -> np.ndarray:
        """The model's FRF (the hold and the exact sampling included for a sampled measurement)."""
        f = self.f if f_hz is None else np.asarray(f_hz, dtype=float)
        z, p, k, tau = self.roots(x)
        if self.Ts is not None:
            secs, g = zpk_sections(z, p, k)
            return sampled_response(tf_plant(secs, g, None, tau), f, self.Ts)
        s = 2j * np.pi * f
        H = k * np.ones(f.size, dtype=complex)
        for r in z:
            H = H * (s - r)
        for r in p:
            H = H / (s - r)
        return H * np.exp(-s * tau)


def fit_rational(meas: list[Measurement], n_poles: int, n_zeros: int, Ts: float | None = None,
                 weighting: str = "auto", emphasis: str = "log", starts: int = 1, seed: int = 0, evaluations=None):
    """Fit ``k prod(s - z)/prod(s - p) e^{-s T}`` with ``n_zeros`` zeros and ``n_poles`` poles (module docstring).

    Parameters
    ----------
    meas : list of Measurement
        The FRF (the first measurement is fitted).
    n_poles, n_zeros : int
        Orders, ``n_zeros <= n_poles``.
    Ts : float, optional
        Sample time of a sampled measurement, s.
    weighting, emphasis : str
        Point weights.
    starts, seed : int
        Least-squares starts and their seed.
    evaluations : callable, optional
        ``evaluations(nfev)`` during the least squares (:func:`~nanotune.fit.solve.fit`).

    Returns
    -------
    tuple
        ``(FitResult, RationalFit)``.
    """
    if not 0 <= n_zeros <= n_poles:
        raise FitError(f"expected 0 <= zeros <= poles (got {n_zeros} zeros, {n_poles} poles)")
    if Ts is not None and n_zeros == n_poles:
        raise FitError(f"a sampled loop needs a strictly proper plant: expected fewer zeros than poles "
                       f"(got {n_zeros} of each)")
    m0 = meas[0]
    f, H = m0.frf.f_hz, m0.frf.H
    s = 2j * np.pi * f
    Hs = H / zoh(f, Ts) if Ts is not None else H
    delay_max = 2.0 / float(f.max())
    w0 = point_weights(m0.frf, m0.weight, weighting, emphasis)
    best = None
    for tau in np.linspace(0.0, 1.0 / float(f.max()), DELAY_CANDIDATES):
        Hd = Hs * np.exp(s * tau)
        poles, res, d, _ = vector_fit(s, Hd, start_poles(f.min(), f.max(), n_poles // 2, n_poles % 2), w0,
                                      constant=n_zeros == n_poles)
        full_p = np.concatenate([[a, np.conj(a)] if abs(a.imag) > 1e-12 * abs(a) else [a] for a in poles])
        if full_p.size != n_poles:
            continue
        num = _numerator(poles, res, d)
        zeros = np.roots(num) if num.size > 1 else np.zeros(0, dtype=complex)
        zeros = np.array(sorted(zeros, key=abs)[:n_zeros], dtype=complex)
        zeros = _conjugate_closed(zeros)
        k = _matchinggain_parameter(s, Hd, zeros, full_p)
        Hm = k * np.prod(s[:, None] - zeros[None, :], axis=1) / np.prod(s[:, None] - full_p[None, :], axis=1)
        err = float(np.sum(np.abs(np.log(Hm / Hd)) ** 2 * w0 ** 2))
        if np.isfinite(err) and (best is None or err < best[0]):
            best = (err, zeros, full_p, k, tau)
    if best is None:
        raise FitError(f"vector fitting found no model of {n_poles} poles and {n_zeros} zeros")
    _, zeros, full_p, k, tau = best
    p = RationalFit(_one_of_each(zeros), _one_of_each(full_p), k, tau, [m0], Ts, delay_max, weighting, emphasis)
    r = fit(p, starts, seed, evaluations=evaluations)
    r.values["gain"] *= p.gain_sign
    return r, p


def _numerator(poles: np.ndarray, res: np.ndarray, d: float) -> np.ndarray:
    """The numerator polynomial of ``sum r/(s-a) + conj + d`` over the common denominator."""
    full = [(a, r) for a, r in zip(poles, res, strict=True)]
    terms = []
    for a, r in full:
        if abs(a.imag) > 1e-12 * abs(a):
            terms += [(a, r), (np.conj(a), np.conj(r))]
        else:
            terms.append((a.real + 0j, r.real + 0j))
    den_roots = [a for a, _ in terms]
    num = np.array([d + 0j]) * np.poly(den_roots) if d else np.zeros(len(den_roots) + 1, dtype=complex)
    for j, (_, r) in enumerate(terms):
        others = den_roots[:j] + den_roots[j + 1:]
        num = np.polyadd(num, r * np.poly(others))
    num = np.real_if_close(num, tol=1e6).real
    return np.trim_zeros(num, "f")


def _conjugate_closed(z: np.ndarray) -> np.ndarray:
    """Make a chosen set of roots closed under conjugation (a lone member of a pair becomes real)."""
    out = []
    for r in z:
        if abs(r.imag) > 1e-9 * abs(r) and not any(abs(q - np.conj(r)) < 1e-6 * abs(r) for q in z):
            out.append(complex(r.real, 0.0))
        else:
            out.append(r)
    return np.array(out, dtype=complex)


def _one_of_each(roots: np.ndarray) -> np.ndarray:
    """Real roots and the positive-imaginary member of each pair."""
    return np.array([r for r in roots if r.imag >= -1e-9 * abs(r)], dtype=complex)


def _matchinggain_parameter(s: np.ndarray, H: np.ndarray, zeros: np.ndarray, poles: np.ndarray) -> float:
    """The real gain that best matches ``H`` in log magnitude for the given roots."""
    shape = np.prod(s[:, None] - zeros[None, :], axis=1) / np.prod(s[:, None] - poles[None, :], axis=1)
    ratio = H / shape
    return float(np.sign(np.median(ratio.real)) or 1.0) * float(np.exp(np.median(np.log(np.abs(ratio)))))



__all__ = ["RationalFit", "fit_rational"]
