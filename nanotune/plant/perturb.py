"""Named plant parameters a robustness check varies, in array form (the kinds say which a plant has).

A plant given by zeros, poles and gain is varied through ``gain`` and, for each pole and zero,
its frequency ``pole3.f_hz`` (Hz, ``|r|/2 pi``) and, for a complex pair, its damping ``pole3.zeta``
(``-Re r/|r|``); :func:`zpk_parameters` names them, :func:`zpk_from_parameters` rebuilds the
roots from (changed) values, and :func:`draw` draws values uniformly around nominal.
"""

from __future__ import annotations

import numpy as np

from nanotune.errors import ModelError


def _roots(prefix: str, roots: np.ndarray) -> dict:
    out, k = {}, 0
    for r in sorted(roots, key=lambda r: (abs(r), r.imag)):
        if r.imag < -1e-12 * max(abs(r), 1.0):
            continue  # the conjugate of a pair already listed
        w = abs(r)
        out[f"{prefix}{k}.f_hz"] = w / (2 * np.pi)
        if abs(r.imag) > 1e-12 * max(w, 1.0):
            out[f"{prefix}{k}.zeta"] = -r.real / w
        else:  # a real root; one at the origin (an integrator) has sign 0 and stays there
            out[f"{prefix}{k}.sign"] = float(np.sign(r.real))
        k += 1
    return out


def zpk_parameters(zeros: np.ndarray, poles: np.ndarray, gain: float) -> dict:
    """``gain`` and every pole's and zero's ``.f_hz`` and ``.zeta`` (a real root: ``.sign``, not varied).

    Parameters
    ----------
    zeros, poles : numpy.ndarray
        Complex roots in rad/s (conjugate pairs complete).
    gain : float
        ``k`` of ``k prod(s - z)/prod(s - p)``.

    Returns
    -------
    dict
        Name -> value (Hz, 1).
    """
    return {"gain": float(gain), **_roots("pole", np.asarray(poles, dtype=complex)),
            **_roots("zero", np.asarray(zeros, dtype=complex))}


def _rebuild(values: dict, prefix: str) -> list:
    out, k = [], 0
    while f"{prefix}{k}.f_hz" in values:
        w = 2 * np.pi * values[f"{prefix}{k}.f_hz"]
        zeta = values.get(f"{prefix}{k}.zeta")
        if zeta is None:
            out.append(float(values[f"{prefix}{k}.sign"] * w))
        else:
            zeta = float(np.clip(zeta, -0.999999, 0.999999))
            out += [[-zeta * w, w * np.sqrt(1 - zeta**2)], [-zeta * w, -w * np.sqrt(1 - zeta**2)]]
        k += 1
    return out


def zpk_from_parameters(values: dict) -> tuple[list, list, float]:
    """Zeros, poles (numbers or ``[re, im]``) and gain from :func:`zpk_parameters`' names."""
    return _rebuild(values, "zero"), _rebuild(values, "pole"), float(values["gain"])


def draw(nominal: dict, names: list[str], spread: float, samples: int, seed: int) -> list[dict]:
    """Draw parameter sets uniformly within ``+-spread`` of nominal (seeded).

    Parameters
    ----------
    nominal : dict
        Name -> nominal value (the plant kind's varied parameters).
    names : list of str
        Parameters to vary.
    spread : float
        Relative half-width (1), e.g. 0.15.
    samples : int
        Number of draws.
    seed : int
        Seed.

    Returns
    -------
    list of dict
        ``{name: value}`` per sample.
    """
    unknown = [n for n in names if n not in nominal]
    if unknown:
        raise ModelError(f"{unknown[0]!r} is not a varied parameter of the plant (have: {', '.join(nominal)})")
    rng = np.random.default_rng(seed)
    u = rng.uniform(-spread, spread, size=(samples, len(names)))
    return [{n: float(nominal[n] * (1 + u[i, j])) for j, n in enumerate(names)} for i in range(samples)]
