"""Exact gradients of the optimiser's cost and constraints (reverse mode).

The chain, from the end:

1. each figure is a function of the loop's responses on the grid; its change is written as
   ``Re sum_f kappa_f dX_f`` for the responses ``X`` it reads (:class:`LoopAdjoint`):
   ``f3dB`` by the implicit-function theorem on the interpolated crossing
   (:func:`~nanotune.analysis.crossings.first_crossing_weights`), ``||T||``, ``||S||`` and the
   margin peaks by the envelope theorem on the interpolated peak
   (:func:`~nanotune.analysis.crossings.peak_weights`), the rms by differentiating the budget's
   integrand (trapezoid weights and spectral lines), ``|S(1 Hz)|`` directly;
2. the loop's responses are rational in the controller's ``G_uy``, ``G_ur``: their
   derivatives give complex weights ``W`` on the controller's frequency response;
3. :func:`~nanotune.design.controller.freqresp_vjp` turns ``W`` into the gradient in the
   controller matrices, through the eigendecomposition the response itself used;
4. for ``lqg_i`` the controller matrices are differentiated through the assembly and both
   Riccati equations (:func:`~nanotune.design.lqgi.lqg_i_weight_gradient`, one adjoint Stein
   equation each); for every other kind through its realisation: central differences of the
   state-space matrices in each parameter (no frequency response, no loop), contracted with
   the gradient of step 3.

Not differentiable, and left to finite differences of the whole cost (the documented
fallback, chosen per run in :func:`~nanotune.optimize.solver.run_start`):

- the ``rc_filter`` cost (a minimax: the solver is Nelder-Mead, no gradient at all);
- a controller whose varied parameters include its repetitive plug-in's;
- a realisation whose state dimension changes with a parameter (that component only).

Piecewise: the figures are smooth between the grid events where the crossing of ``f3dB`` or a
margin moves to another grid interval, the grid maximum of a peak moves to another point, or
the rms passes its limit (``e2 = max(0, rms - limit)``); a gain or phase crossover that appears
or vanishes makes the smallest margin jump. There the gradient is that of the piece on
which the point lies. Every constraint figure has its gradient (:func:`margin_adjoint`, and the
spectral radius). A penalised design (a failed Riccati check) has gradient zero; an unstable
loop the slope of its penalty (the gradient of the closed-loop spectral radius).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from nanotune.analysis import crossings, metrics
from nanotune.analysis.loop import PlantResponse, closed_loop_matrix, padded_inputs
from nanotune.design.controller import DiscreteController, freqresp_vjp

#: ``d(20 log10 |X|) = LN10_DB Re(dX / X)``
LN10_DB = 20.0 / np.log(10.0)


class LoopAdjoint:
    """Accumulate a figure's sensitivity to one closed loop's responses, and map it to the controller's.

    A figure ``phi`` changes by ``Re sum_f kappa_f dX_f``; :meth:`add` records ``kappa`` for
    ``X`` one of ``T``, ``L`` (the loop broken at the plant input) or a noise location's
    sensitivity. :meth:`weights` gives the equivalent weights on ``G_uy`` and ``G_ur``.

    Parameters
    ----------
    pr : PlantResponse
        The plant paths of the loop.
    G_uy, G_ur : numpy.ndarray
        The controller's responses on the grid.
    T, loop : numpy.ndarray
        The loop's ``T`` and ``L`` (from :func:`~nanotune.analysis.loop.close_loop`).
    """

    def __init__(self, pr: PlantResponse, G_uy: np.ndarray, G_ur: np.ndarray, T: np.ndarray,
                 loop: np.ndarray) -> None:
        self.pr, self.G_uy, self.T = pr, padded_inputs(G_uy, pr), T
        self.delta = 1.0 + loop
        nf = pr.f_hz.size
        self.kT = np.zeros(nf, dtype=complex)
        self.kL = np.zeros(nf, dtype=complex)
        self.ks: dict = {}

    def add(self, what: str, idx, kappa) -> None:
        """Record ``Re sum kappa dX[idx]``; ``what`` is ``T``, ``L`` or a location (``reference`` is ``1 - T``)."""
        if what == "T":
            self.kT[idx] += kappa
        elif what == "L":
            self.kL[idx] += kappa
        elif what == "reference":
            self.kT[idx] -= kappa
        else:
            if what not in self.ks:
                self.ks[what] = np.zeros(self.kT.size, dtype=complex)
            self.ks[what][idx] += kappa

    def weights(self, n_inputs: int) -> tuple[np.ndarray, np.ndarray]:
        """Weights ``(W_y, W_r)`` on ``G_uy`` (shape ``(nf, n_inputs)``) and ``G_ur`` (``(nf,)``).

        With ``Delta = 1 - G_uy . P_m``: ``dT = P_x dG_ur / Delta + T (dG_uy . P_m) / Delta``,
        ``dL = -dG_uy . P_m``, and a sensitivity ``s = P_x (G_uy . a) / Delta + b`` moves by
        ``P_x / Delta dG_uy . (a + (G_uy . a) P_m / Delta)``.
        """
        pr, d = self.pr, self.delta
        Wy = (self.kT * self.T / d - self.kL)[:, None] * pr.Pm
        gx = pr.Px / d
        for loc, k in self.ks.items():
            a, _ = pr.entries[loc]
            ua = np.einsum("fi,fi->f", self.G_uy, a)
            Wy += (k * gx)[:, None] * (a + (ua / d)[:, None] * pr.Pm)
        return Wy[:, :n_inputs], self.kT * pr.Px / d

    def add_db(self, what: str, X: np.ndarray, idx, w) -> None:
        """Record a figure that moves by ``w`` per dB of ``|X[idx]|``."""
        self.add(what, idx, LN10_DB * np.asarray(w) / X[idx])

    def add_peak(self, what: str, f: np.ndarray, X: np.ndarray, x_db: np.ndarray, c: float = 1.0) -> float:
        """Record ``c`` times the interpolated peak of ``x_db = 20 log10 |X|`` (dB); returns the peak."""
        pk, _, i, w = crossings.peak_weights(f, x_db)
        idx = slice(i - 1, i + 2) if w.size == 3 else slice(i, i + 1)
        self.add_db(what, X, idx, c * w)
        return pk


def controller_gradient(ctrl: DiscreteController, lam: np.ndarray, Wy: np.ndarray,
                        Wr: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gradient in the controller matrices ``A``, ``[B_y, B_r]``, ``C``, ``[D_y, D_r]`` from response weights.

    A repetitive plug-in multiplies the base law's response by ``1 + Gamma(z)``, which does not
    depend on the base law's matrices: the weights are multiplied by it.

    Parameters
    ----------
    ctrl : DiscreteController
        The controller.
    lam : numpy.ndarray
        Its evaluation points ``z`` (or ``s``) on the grid.
    Wy, Wr : numpy.ndarray
        Weights on ``G_uy`` (per V/m, V/A) and ``G_ur`` (per V/m), from :meth:`LoopAdjoint.weights`.

    Returns
    -------
    G_A, G_B, G_C, G_D : numpy.ndarray
        The figure's gradient in each matrix (figure unit per matrix-entry unit).
    """
    W = np.hstack([Wy, Wr[:, None]])
    if ctrl.plugin is not None:
        W = W * (1.0 + ctrl.plugin.gamma(lam))[:, None]
    B = np.hstack([ctrl.By, ctrl.Br])
    return freqresp_vjp(ctrl.A, B, ctrl.C, lam, W, ctrl.modal)


def radius_gradient(sampled, ctrl: DiscreteController, plant_d) -> tuple[float, tuple]:
    """The closed-loop spectral radius and its gradient in the controller matrices.

    ``d|lam| = Re(conj(lam) w^H dA_cl v / (|lam| w^H v))`` for the dominant eigenvalue with right
    and left eigenvectors ``v``, ``w`` (a complex pair shares one modulus: either serves), mapped
    through the blocks of :func:`~nanotune.analysis.loop.closed_loop_matrix`.

    Parameters
    ----------
    sampled : SampledPlant
        The plant with hold, filters and delays.
    ctrl : DiscreteController
        The sampled controller.
    plant_d : StateSpace
        ``sampled.discrete()``.

    Returns
    -------
    rho : float
        The spectral radius (1).
    gradients : tuple
        ``(G_A, G_B, G_C, G_D)`` as :func:`controller_gradient`.
    """
    Acl = closed_loop_matrix(sampled, ctrl, plant_d)
    ev, wl, vr = scipy.linalg.eig(Acl, left=True, right=True)
    k = int(np.argmax(np.abs(ev)))
    lam, v, w = ev[k], vr[:, k], wl[:, k]
    rho = float(abs(lam))
    c = np.conj(lam) / (rho * (np.conj(w) @ v))
    G = (c * np.conj(w)[:, None] * v[None, :]).real
    d = plant_d
    npl = d.A.shape[0]
    nu = ctrl.By.shape[1]
    Cm, Dm = d.C[1:1 + nu], d.D[1:1 + nu]
    G00, G01, G10, G11 = G[:npl, :npl], G[:npl, npl:], G[npl:, :npl], G[npl:, npl:]
    G_Dy = d.B.T @ G00 @ Cm.T
    G_C = d.B.T @ G01 + Dm.T @ ctrl.By.T @ G11
    G_By = G10 @ Cm.T + G11 @ ctrl.C.T @ Dm.T
    G_B = np.hstack([G_By, np.zeros_like(ctrl.Br)])
    G_D = np.hstack([G_Dy, np.zeros_like(ctrl.Dr)])
    return rho, (G11, G_B, G_C, G_D)


def trapezoid_weights(f: np.ndarray) -> np.ndarray:
    """Weights ``w`` (Hz) with ``sum(w y) = trapezoid(y, f)``.

    Parameters
    ----------
    f : numpy.ndarray
        Frequencies in Hz.

    Returns
    -------
    numpy.ndarray
        One weight per frequency, in Hz.

    Examples
    --------
    >>> trapezoid_weights(np.array([0.0, 1.0, 3.0])).tolist()  # sum(w y) is the trapezoid of y
    [0.5, 1.5, 1.0]
    """
    w = np.zeros(f.size)
    if f.size > 1:
        df = np.diff(f)
        w[:-1] += 0.5 * df
        w[1:] += 0.5 * df
    return w


def margin_adjoint(name: str, f: np.ndarray, adj: LoopAdjoint, loop: np.ndarray, c: float = 1.0) -> float:
    """Record ``c`` times a margin figure of a loop; returns the figure.

    ``modulus_margin = 10^(-p/20)`` with ``p`` the peak of ``|1/(1 + L)|`` in dB, and the disk margin
    ``alpha = 2 10^(-p/20)`` with ``p`` that of ``|(1 - L)/(1 + L)|`` (as
    :func:`~nanotune.analysis.metrics.margin_figures`); ``d(10^(-p/20)) = -10^(-p/20) dp / LN10_DB``.
    ``phase_margin_deg`` and ``gain_margin_db``: see :func:`_crossing_margin`.

    Parameters
    ----------
    name : str
        ``modulus_margin`` (1), ``disk_margin`` (1), ``phase_margin_deg`` (deg) or ``gain_margin_db`` (dB).
    f : numpy.ndarray
        Frequencies in Hz.
    adj : LoopAdjoint
        Where the sensitivity is recorded.
    loop : numpy.ndarray
        The loop gain ``L`` on ``f``.
    c : float
        Factor of the recorded figure (the constraint's ``1/limit``).

    Returns
    -------
    float
        The figure, in its unit.
    """
    if name in ("phase_margin_deg", "gain_margin_db"):
        return _crossing_margin(name, adj, loop, c)
    with np.errstate(all="ignore"):
        if name == "modulus_margin":
            X = metrics.modulus_curve(loop)
            scale, dXdL = 1.0, -X * X
        else:
            X = metrics.disk_curve(loop)
            scale, dXdL = 2.0, -2.0 / (1.0 + loop) ** 2
    pk, _, i, w = crossings.peak_weights(f, crossings.db(X))
    val = scale * 10 ** (-pk / 20)
    idx = slice(i - 1, i + 2) if w.size == 3 else slice(i, i + 1)
    # d val = -val/LN10_DB * sum w_k d dB|X_k| = -val * sum w_k Re(dX_k / X_k)
    adj.add("L", idx, -c * val * np.asarray(w) * dXdL[idx] / X[idx])
    return val


def _crossing_margin(name: str, adj: LoopAdjoint, loop: np.ndarray, c: float) -> float:
    """The smallest phase margin (deg) or gain margin (dB) over the crossings, and its gradient.

    At the crossing that sets it, interpolated in grid interval ``i`` with
    ``t = y_i / (y_i - y_{i+1})`` (``y = log |L|`` for a gain crossover, ``Im L`` for a phase
    crossover), ``L_c = L_i + t (L_{i+1} - L_i)``; ``pm = |180 deg + arg L_c|`` moves by
    ``sign * (180/pi) Im(dL_c / L_c)``, ``gm = |20 log10 |L_c|||`` by ``sign * LN10_DB Re(dL_c / L_c)``, with
    ``dL_c = (1 - t) dL_i + t dL_{i+1} + (L_{i+1} - L_i) dt`` (the implicit-function theorem on the
    interpolated crossing). A crossing that appears or vanishes makes the smallest margin jump; a
    loop without a crossing has the constant of :func:`~nanotune.analysis.metrics.smallest_margins`.
    """
    mag, pm_at, gm_at = metrics.crossing_intervals(loop)
    phase = name == "phase_margin_deg"
    y = mag if phase else loop.imag
    best = None
    for i in pm_at if phase else gm_at:
        y0, y1 = y[i], y[i + 1]
        t = y0 / (y0 - y1) if y0 != y1 else 0.5
        Lc = loop[i] + t * (loop[i + 1] - loop[i])
        if phase:
            m = metrics.signed_phase_margin_deg(Lc)
        else:
            if abs(Lc) < metrics.NEGLIGIBLE_LOOP:
                continue
            m = metrics.signed_gain_margin_db(Lc)
        if best is None or abs(m) < best[0]:
            best = (abs(m), i, t, Lc, m, y0, y1)
    if best is None:
        return metrics.NO_CROSSING_PM_DEG if phase else metrics.NO_CROSSING_GM_DB
    val, i, t, Lc, m, y0, y1 = best
    L0, L1 = loop[i], loop[i + 1]
    sgn = 1.0 if m >= 0 else -1.0
    # d val = Re(k dL_c) with k = sgn (180/pi) (-1j) / L_c (phase) or -sgn LN10_DB / L_c (gain)
    k = sgn * np.degrees(1.0) * -1j / Lc if phase else -sgn * LN10_DB / Lc
    kd = float((k * (L1 - L0)).real)  # the part through dt (real)
    den = (y0 - y1) ** 2
    dt0, dt1 = (-y1 / den, y0 / den) if den > 0 else (0.0, 0.0)
    # dy_j = Re(dL_j / L_j) for log |L|, Re(-1j dL_j) for Im L
    g0 = 1.0 / L0 if phase else -1j
    g1 = 1.0 / L1 if phase else -1j
    adj.add("L", i, c * (k * (1 - t) + kd * dt0 * g0))
    adj.add("L", i + 1, c * (k * t + kd * dt1 * g1))
    return val
