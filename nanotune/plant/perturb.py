"""The parameters of a plant that a robustness check varies, for every plant kind.

- ``vca_stage``: the physical parameters (all given values but the supply ``V_s``), varied as given.
- ``transfer_function`` and single-output ``state_space`` (continuous): the gain ``gain`` of
  ``k prod(s - z)/prod(s - p)`` and, for each pole and zero, its frequency ``pole3.f_hz`` (Hz,
  ``|r|/2 pi``) and, for a complex pair, its damping ``pole3.zeta`` (``-Re r/|r|``); a drawn plant
  is rebuilt from the varied values as a ``transfer_function`` in zeros/poles/gain form (state
  space is converted through its zeros, poles and gain).

:func:`nominal` gives the names and nominal values, :func:`with_values` a plant spec with some
of them changed.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.signal

from nanotune.config.schema import StateSpacePlantSpec, TransferFunctionPlantSpec, VcaStageSpec
from nanotune.errors import ModelError
from nanotune.plant.realize import roots_array, zpk_sections


def _zpk(spec) -> tuple[np.ndarray, np.ndarray, float]:
    if isinstance(spec, StateSpacePlantSpec):
        if len(spec.C) != 1:
            raise ModelError("robust variation of a state-space plant needs a single (position) output")
        D = spec.D if spec.D is not None else ((0.0,),)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            z, p, k = scipy.signal.ss2zpk(np.array(spec.A), np.array(spec.B), np.array(spec.C), np.array(D))
        return np.asarray(z)[np.isfinite(z)], np.asarray(p), float(k)
    if spec.sections is not None:
        z, p, k = [], [], spec.gain if spec.gain is not None else 1.0
        for sec in spec.sections:
            num, den = np.trim_zeros(np.array(sec.num), "f"), np.trim_zeros(np.array(sec.den), "f")
            z += list(np.roots(num))
            p += list(np.roots(den))
            k *= num[0] / den[0]
        return np.array(z, dtype=complex), np.array(p, dtype=complex), float(k)
    if spec.poles is not None:
        return roots_array(spec.zeros), roots_array(spec.poles), float(spec.gain if spec.gain is not None else 1.0)
    num, den = np.trim_zeros(np.array(spec.num), "f"), np.trim_zeros(np.array(spec.den), "f")
    return np.roots(num), np.roots(den), float(num[0] / den[0])


def _roots(prefix: str, roots: np.ndarray) -> dict:
    out, k = {}, 0
    for r in sorted(roots, key=lambda r: (abs(r), r.imag)):
        if r.imag < -1e-12 * max(abs(r), 1.0):
            continue  # the conjugate of a pair already listed
        w = abs(r)
        out[f"{prefix}{k}.f_hz"] = w / (2 * np.pi)
        if abs(r.imag) > 1e-12 * max(w, 1.0):
            out[f"{prefix}{k}.zeta"] = -r.real / w
        elif w > 0:
            out[f"{prefix}{k}.sign"] = float(np.sign(r.real))
        k += 1
    return out


def _all(spec) -> dict:
    if isinstance(spec, VcaStageSpec):
        return {k: v for k, v in spec.values().items() if k != "V_s"}
    if getattr(spec, "Ts", None) is not None:
        raise ModelError("robust variation needs a continuous plant model (plant.Ts is set)")
    z, p, k = _zpk(spec)
    return {"gain": k, **_roots("pole", p), **_roots("zero", z)}


def nominal(spec) -> dict:
    """The varied parameters of a plant and their nominal values.

    Parameters
    ----------
    spec : VcaStageSpec or TransferFunctionPlantSpec or StateSpacePlantSpec
        The plant.

    Returns
    -------
    dict
        Name -> value (SI: Hz for frequencies, 1 for dampings and gains in the plant's unit).
    """
    return {k: v for k, v in _all(spec).items() if not k.endswith(".sign")}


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


def with_values(spec, values: dict):
    """The plant spec with some varied parameters changed (see the module docstring).

    Parameters
    ----------
    spec : VcaStageSpec or TransferFunctionPlantSpec or StateSpacePlantSpec
        The nominal plant.
    values : dict
        New values by name (the others stay nominal).

    Returns
    -------
    VcaStageSpec or TransferFunctionPlantSpec
        The drawn plant.
    """
    if isinstance(spec, VcaStageSpec):
        return spec.model_copy(update=values)
    full = {**_all(spec), **values}
    poles, zeros = _rebuild(full, "pole"), _rebuild(full, "zero")
    zpk_sections(roots_array(zeros), roots_array(poles), full["gain"])  # checks the pairing
    return TransferFunctionPlantSpec(kind="transfer_function", zeros=tuple(map(_root, zeros)),
                                     poles=tuple(map(_root, poles)), gain=full["gain"],
                                     delay_s=getattr(spec, "delay_s", 0.0), V_s=getattr(spec, "V_s", None))


def _root(r):
    return tuple(r) if isinstance(r, list) else r


def draw(spec, names: list[str], spread: float, samples: int, seed: int) -> list[dict]:
    """Draw parameter sets uniformly within ``+-spread`` of nominal (seeded).

    Parameters
    ----------
    spec : PlantSpec
        The nominal plant.
    names : list of str
        Parameters to vary (names of :func:`nominal`).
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
    nom = nominal(spec)
    unknown = [n for n in names if n not in nom]
    if unknown:
        raise ModelError(f"{unknown[0]!r} is not a varied parameter of the plant (have: {', '.join(nom)})")
    rng = np.random.default_rng(seed)
    u = rng.uniform(-spread, spread, size=(samples, len(names)))
    return [{n: float(nom[n] * (1 + u[i, j])) for j, n in enumerate(names)} for i in range(samples)]
