"""H-infinity mixed-sensitivity synthesis (Antoniak et al., Sec. II-F; MATLAB ``mixsyn``).

``K`` minimises ``gamma = ||[W1 S; W2 K S; W3 T]||_inf`` over the loop
``u = K (x_d - x)`` of the design model (the plant's position path,
optionally reduced by balanced truncation), ``S = 1/(1 + G K)``,
``T = G K S``. The synthesis is python-control's ``mixsyn``: its ``augw`` plant
(:func:`augmented_plant`, built here) and SLICOT's SB10AD through slycot, an optional extra. The
controller is the central one at ``gamma = (1 + gamma_tolerance) gamma_opt``:
at the optimum itself a pole of ``K`` escapes towards infinity.

- ``synthesis: sampled`` (default in the sampled domains): on the
  ZOH-discretised model mapped to the w-plane by the inverse bilinear
  transform ``z = (1 + s Ts/2)/(1 - s Ts/2)``. The H-infinity norm is
  invariant under that map, so ``gamma`` is that of the sampled loop (hold
  included) and ``K(w)`` maps back to ``K(z)`` by Tustin exactly; the weights
  are read at the w-plane frequency ``(2/Ts) tan(w Ts/2)``.
- ``synthesis: continuous``: on ``G(s)``; ``K(s)`` is discretised by
  ``discretization`` (the hold's delay is then not part of the design).

``order`` reduces ``K`` by balanced truncation (``balred``) before it is discretised.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

import numpy as np

from nanotune.design.cascade import discretize_ss
from nanotune.design.controller import DiscreteController
from nanotune.design.siso import siso_controller
from nanotune.design.statefb import design_model
from nanotune.errors import DesignError
from nanotune.plant.reduce import balanced_truncation
from nanotune.plant.statespace import StateSpace, balance

HINF_EXTRA = 'mixsyn needs slycot: pip install "nanotune[hinf]"'


@dataclass(frozen=True)
class MixsynDesign:
    """A mixed-sensitivity synthesis (see the module docstring).

    Attributes
    ----------
    W1 : tuple
        ``(num, den)`` in s of the weight on S.
    W2, W3 : tuple or None
        Those on K S and on T (``None``: none).
    synthesis : {"sampled", "continuous"} or None
        Where it is synthesised (``None``: sampled in a sampled domain).
    gamma_tolerance : float
        The central controller at ``(1 + tolerance) gamma_opt``.
    order : int or None
        Reduce the controller to this order.
    model_order : int or None
        Balanced truncation of the plant first.
    discretization : {"tustin", "zoh"}
        Discretisation of ``K(s)`` (continuous synthesis).
    prewarp_hz : float or None
        Tustin prewarp frequency, Hz.
    """

    W1: tuple
    W2: tuple | None = None
    W3: tuple | None = None
    synthesis: str | None = None
    gamma_tolerance: float = 0.01
    order: int | None = None
    model_order: int | None = None
    discretization: str = "tustin"
    prewarp_hz: float | None = None


def hinf_available() -> bool:
    """Whether the synthesis backend (slycot) is installed."""
    return importlib.util.find_spec("slycot") is not None


def shape_weight(dc_gain_db: float, hf_gain_db: float, crossover_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    """First-order weight ``(h s + d w0)/(s + w0)`` with ``|W(j crossover)| = 1``.

    Parameters
    ----------
    dc_gain_db, hf_gain_db : float
        Gains at DC and at high frequency, dB (on opposite sides of 0 dB).
    crossover_rad_s : float
        Frequency of 0 dB, rad/s.

    Returns
    -------
    num, den : numpy.ndarray
        Coefficients in s, highest power first.
    """
    d, h = 10 ** (dc_gain_db / 20), 10 ** (hf_gain_db / 20)
    if (d - 1) * (h - 1) >= 0:
        raise DesignError("a weight's DC and high-frequency gains must lie on opposite sides of 0 dB")
    # |W(jw)|^2 = (h^2 w^2 + d^2 w0^2)/(w^2 + w0^2) = 1 at w = crossover
    w0 = crossover_rad_s * np.sqrt((1 - h * h) / (d * d - 1))
    return np.array([h, d * w0]), np.array([1.0, w0])


def w_plane(Phi: np.ndarray, Gamma: np.ndarray, C: np.ndarray, D: np.ndarray,
            Ts: float) -> tuple[np.ndarray, ...]:
    """The continuous system whose Tustin discretisation at ``Ts`` is the given discrete one.

    With ``M = I + Phi``: ``A = (2/Ts) M^-1 (Phi - I)``, ``B = M^-1 Gamma``,
    ``C_w = (4/Ts) C M^-1``, ``D_w = D - C M^-1 Gamma``, so that
    ``H_w((2/Ts)(z - 1)/(z + 1)) = H(z)`` exactly.

    Parameters
    ----------
    Phi, Gamma, C, D : numpy.ndarray
        Discrete system.
    Ts : float
        Sample time in s.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, C, D)`` in the w-plane.
    """
    n = Phi.shape[0]
    M = np.eye(n) + Phi
    if np.min(np.abs(np.linalg.eigvals(M))) < 1e-12:
        raise DesignError("the sampled model has a pole at z = -1: no w-plane equivalent")
    MiG = np.linalg.solve(M, Gamma)
    CMi = np.linalg.solve(M.T, C.T).T
    return (2.0 / Ts) * np.linalg.solve(M, Phi - np.eye(n)), MiG, (4.0 / Ts) * CMi, D - C @ MiG


def _slicot_message(exc: Exception) -> str:
    """One line from a SLICOT failure (its multi-line matrix pictures squeezed), with the usual cause."""
    text = " ".join(w for w in str(exc).replace("::", " ").split() if w) or type(exc).__name__
    return (f"{text.rstrip(';')} (H-infinity synthesis needs a plant without poles or zeros on the imaginary "
            "axis, e.g. no pure integrator, and W2 > 0 at high frequency)")


def _weight_ss(slycot, w: tuple) -> tuple[np.ndarray, ...]:
    """A weight ``(num, den)`` as ``(A, B, C, D)``: SLICOT's TD04AD, as python-control's ``tf2ss`` with slycot.

    Not :func:`~nanotune.plant.statespace.tf_to_ss`: with its controllable canonical form SB10AD's gamma
    search stops early (see :func:`augmented_plant`).
    """
    num = np.atleast_1d(np.asarray(w[0], dtype=float))
    den = np.atleast_1d(np.asarray(w[1], dtype=float))
    if den.size == 1:  # a constant: no states
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[num[-1] / den[0]]])
    num = np.concatenate([np.zeros(den.size - num.size), num])
    n, A, B, C, D = slycot.td04ad("C", 1, 1, np.array([den.size - 1]), den.reshape(1, -1), num.reshape(1, 1, -1),
                                  tol=0)
    return A[:n, :n], B[:n, :1], C[:1, :n], np.asarray(D, dtype=float).reshape(1, 1)


def augmented_plant(slycot, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                    weights: tuple) -> tuple[np.ndarray, ...]:
    """The mixed-sensitivity plant of a SISO ``G``, as python-control's ``augw(G, W1, W2, W3)`` builds it.

    Inputs ``[w, u]``, outputs ``[z1, z2, z3, v]``: ``v = e = w - G u``, ``z1 = W1 e``, ``z2 = W2 u``,
    ``z3 = W3 G u`` (a ``None`` weight has no output); states ``[x_W1, x_W2, x_W3, x_G]``, the weights
    realised by TD04AD. Built here, without python-control (2-3 s of import, most of it
    :mod:`scipy.signal`): SB10AD's gamma search depends on the realisation (a controllable
    canonical one of the weights, balanced, stopped at gamma 1.0 on the XY stage instead of 0.962),
    and this one's gamma agrees with ``augw``'s to 1.3e-7 there.

    Parameters
    ----------
    slycot : module
        The slycot module.
    A, B, C, D : numpy.ndarray
        ``G`` (one input, one output).
    weights : tuple
        ``(W1, W2, W3)``, each ``(num, den)`` highest power first, or ``None`` (not W1).

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, C, D)`` in SB10AD's layout (the last input and output: the control, the measurement).
    """
    n = A.shape[0]
    C, D = C[:1], D[:1, :1]
    one, zero = np.ones((1, 1)), np.zeros((1, 1))
    # what each weight filters, as a map of [x_G, w, u]: e, u, G u
    feeds = (np.hstack([-C, one, -D]), np.hstack([np.zeros((1, n)), zero, one]), np.hstack([C, zero, D]))
    blocks = [(f, _weight_ss(slycot, w)) for f, w in zip(feeds, weights, strict=True) if w is not None]
    nx = sum(b[1][0].shape[0] for b in blocks)
    N = nx + n
    Aa, Ba, rows = np.zeros((N, N)), np.zeros((N, 2)), []
    k = 0
    for f, (Aw, Bw, Cw, Dw) in blocks:
        m = Aw.shape[0]
        Aa[k:k + m, k:k + m], Aa[k:k + m, nx:], Ba[k:k + m] = Aw, Bw @ f[:, :n], Bw @ f[:, n:]
        row = np.zeros((1, N + 2))
        row[:, k:k + m], row[:, nx:N], row[:, N:] = Cw, Dw @ f[:, :n], Dw @ f[:, n:]
        rows.append(row)
        k += m
    Aa[nx:, nx:], Ba[nx:, 1:] = A, B[:, :1]
    v = np.zeros((1, N + 2))
    v[:, nx:N], v[:, N:] = -C, np.hstack([one, -D])
    CD = np.vstack([*rows, v])
    return Aa, Ba, CD[:, :N], CD[:, N:]


#: the first upper bound of SLICOT's search for the optimal gamma (raised a hundredfold while it fails)
GAMMA_START = 10.0


def _gamma_opt(slycot, n: int, m: int, p: int, P) -> float:
    """SLICOT's optimal gamma (SB10AD's bisection, then scanning) from :data:`GAMMA_START` up.

    SB10AD searches down from the gamma it is given; python-control's ``hinfsyn`` gives it 1e100, which
    took 15x as long on the XY stage's 14-state plant (3.4 s against 0.23 s, the same gamma to 4e-7).
    A start below the optimum fails at once (INFO 6, not admissible) and is raised a hundredfold; any
    failure is retried so, and only one at 1e100 (where ``hinfsyn`` starts) is reported.
    """
    g0 = GAMMA_START
    while True:
        try:
            return float(slycot.sb10ad(n, m, p, 1, 1, g0, *P)[0])
        except (ValueError, ArithmeticError, np.linalg.LinAlgError, slycot.exceptions.SlycotError):
            if g0 >= 1e100:
                raise
            g0 = min(g0 * 100.0, 1e100)


def synthesize(spec: MixsynDesign, plant: StateSpace, Ts: float | None = None):
    """Run the synthesis on the design model.

    Parameters
    ----------
    spec : MixsynDesign
        The synthesis.
    plant : StateSpace
        Plant (position output first), input V.
    Ts : float or None
        Sample time in s of a sampled synthesis (the result is then in the w-plane).

    Returns
    -------
    K : tuple of numpy.ndarray
        ``(A, B, C, D)`` of ``K(s)`` in V/m, reduced when ``order`` is set.
    info : dict
        ``gamma`` (1), ``full_order``, ``order``, the weights.
    """
    try:
        import slycot
        import slycot.exceptions
    except ImportError:
        raise DesignError(HINF_EXTRA) from None
    pos = StateSpace(plant.A, plant.B, plant.C[:1], plant.D[:1], plant.Ts, delay_s=plant.delay_s)
    if Ts is not None:  # the sampled model carries the input delay as states
        m = design_model(pos, Ts, spec.model_order)
        A, B, C, D = w_plane(m.Phi, m.Gamma, m.C, pos.D, Ts)
    else:
        if plant.Ts is not None:
            raise DesignError("synthesis: continuous needs a continuous plant model")
        if plant.delay_s > 0:
            raise DesignError("synthesis: continuous cannot include the plant's input delay (a pure delay has no "
                              "finite-order model): use synthesis: sampled, which carries it exactly")
        A, B, C, D = pos.A, pos.B, pos.C, pos.D
        if spec.model_order is not None and spec.model_order < plant.n:
            red = balanced_truncation(A, B, C, D, spec.model_order)
            A, B, C, D = red.A, red.B, red.C, red.D
    # SLICOT's synthesis is sensitive to the scaling of the states: balance them (a similarity, exact)
    A, sc = balance(A)
    B, C = B / sc[:, None], C * sc[None, :]
    w1, w2, w3 = spec.W1, spec.W2, spec.W3
    P = augmented_plant(slycot, A, B, C, D, (w1, w2, w3))
    n, m, p = P[0].shape[0], P[1].shape[1], P[2].shape[0]
    try:
        gamma_opt = _gamma_opt(slycot, n, m, p, P)
        # the optimal controller has a pole escaping to infinity: take the central controller at a
        # slightly larger gamma (MATLAB's hinfsyn stops its bisection about as far from the optimum)
        gamma = gamma_opt * (1.0 + spec.gamma_tolerance)
        out = slycot.sb10ad(n, m, p, 1, 1, gamma, *P, job=4) if spec.gamma_tolerance > 0 else \
            slycot.sb10ad(n, m, p, 1, 1, 1e100, *P)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError, slycot.exceptions.SlycotError) as exc:
        raise DesignError(f"mixsyn failed: {_slicot_message(exc)}") from None
    Kss = tuple(np.asarray(x, dtype=float) for x in out[1:5])
    full = Kss[0].shape[0]
    if spec.order is not None and spec.order < full:
        import control  # its balred keeps an unstable part of K (SLICOT's AB09MD); 2-3 s of import

        try:
            Kr = control.balred(control.ss(*Kss), spec.order, method="truncate")
        except Exception as exc:
            raise DesignError(f"reducing the controller to order {spec.order} failed: "
                              f"{str(exc).splitlines()[0]}") from None
        Kss = (np.asarray(Kr.A), np.asarray(Kr.B), np.asarray(Kr.C), np.asarray(Kr.D))
    info = {"gamma": float(gamma), "gamma_opt": gamma_opt, "full_order": int(full), "order": int(Kss[0].shape[0]),
            "design_order": int(A.shape[0]),
            "W1": [w1[0].tolist(), w1[1].tolist()],
            "W2": [w2[0].tolist(), w2[1].tolist()] if w2 is not None else None,
            "W3": [np.asarray(w3[0]).tolist(), np.asarray(w3[1]).tolist()] if w3 is not None else None}
    return Kss, info


def design_mixsyn(spec: MixsynDesign, plant: StateSpace, ny: int, Ts: float | None) -> DiscreteController:
    """The synthesised controller on the position error, discretised (or continuous).

    Parameters
    ----------
    spec : MixsynDesign
        The synthesis.
    plant : StateSpace
        Continuous plant.
    ny : int
        Measured outputs of the plant (the controller uses the first).
    Ts : float or None
        Sample time in s; ``None`` in the continuous domain.

    Returns
    -------
    DiscreteController
        The controller; ``info["gamma"]`` is the achieved H-infinity norm.
    """
    mode = spec.synthesis or ("continuous" if Ts is None else "sampled")
    if mode == "sampled" and Ts is None:
        raise DesignError("synthesis: sampled needs a sampled domain (hybrid or discrete)")
    K, info = synthesize(spec, plant, Ts if mode == "sampled" else None)
    if mode == "sampled":
        ss = discretize_ss(K, Ts, "tustin", None)  # the exact inverse of the w-plane map
        info["discretization"] = "tustin (w-plane)"
    else:
        ss = discretize_ss(K, Ts, spec.discretization, spec.prewarp_hz)
        info["discretization"] = spec.discretization if Ts else "continuous"
    info["synthesis"] = mode
    return siso_controller(ss, ny, "mixsyn", Ts, info)


__all__ = ["HINF_EXTRA", "MixsynDesign", "design_mixsyn", "hinf_available", "shape_weight", "synthesize", "w_plane"]
