"""The sampled controller as one discrete state-space object.

Every controller kind is assembled into::

    xi[k+1] = A xi[k] + By y[k] + Br r[k]
    u[k]    = C xi[k] + Dy y[k] + Dr r[k]

with ``y = [x_meas, i_meas]`` (m, A), the reference ``r = x_d`` (m) and the
control voltage ``u = u_pwm`` (V). ``G_uy(z) = C (zI - A)^{-1} By + Dy`` and
``G_ur(z)`` likewise are the paper's eq. (22). The sign is that of the paper:
``u = K [...]`` (positive feedback form; a stabilising ``G_uy`` is negative
at low frequency).

Estimators enter through :func:`estimator_matrices` and
:func:`with_estimator`: a core law ``u = f(xi, x_hat, y, r)`` is closed with
the Kalman filter ``x_hat`` so that LQG+I and CC+KF share one assembly.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from nanotune.design.riccati import KalmanDesign
from nanotune.plant.statespace import Modal, freqresp_matrices, modal_form


@dataclass(frozen=True)
class DiscreteController:
    """A sampled two-input (position, current) controller with a reference input.

    Attributes
    ----------
    A : numpy.ndarray
        Controller state matrix, shape ``(n, n)``.
    By : numpy.ndarray
        Measurement input matrix, shape ``(n, 2)`` (per m, per A).
    Br : numpy.ndarray
        Reference input matrix, shape ``(n, 1)`` (per m).
    C : numpy.ndarray
        Output row, shape ``(1, n)`` (V per state unit).
    Dy : numpy.ndarray
        Feedthrough from the measurements, shape ``(1, 2)`` (V/m, V/A).
    Dr : numpy.ndarray
        Feedthrough from the reference, shape ``(1, 1)`` (V/m).
    Bu : numpy.ndarray
        How the *applied* control value enters the state, shape ``(n, 1)``
        (the ``Gamma u`` of an estimator). ``A``, ``By``, ``Br`` already contain
        ``Bu`` times the output equation, which is exact while ``u`` is not
        saturated; a simulation with saturation runs
        ``xi+ = (A - Bu C) xi + (By - Bu Dy) y + (Br - Bu Dr) r + Bu sat(u)``.
    Ts : float or None
        Sample time in s; ``None`` for a continuous controller (continuous domain).
    kind : str
        Controller kind (``lqg_i``, ``cascade``, ...).
    info : dict
        Design quantities for export (gains, Riccati residuals, ...).
    plugin : RepetitivePlugin or None
        A plug-in repetitive controller on the error (:mod:`nanotune.design.repetitive`): the
        frequency response is then ``(1 + Gamma)`` times that of ``A, By, ...`` (the base law).
    """

    A: np.ndarray
    By: np.ndarray
    Br: np.ndarray
    C: np.ndarray
    Dy: np.ndarray
    Dr: np.ndarray
    Bu: np.ndarray
    Ts: float | None
    kind: str
    info: dict = field(default_factory=dict, compare=False)
    plugin: object = field(default=None, compare=False)

    @property
    def n(self) -> int:
        """Number of controller states."""
        return self.A.shape[0]

    @property
    def error_feedback(self) -> bool:
        """The controller sees only the error ``r - x_meas`` (one degree of freedom): ``G_ur = -G_uy`` of the position."""
        return bool(np.array_equal(self.Br, -self.By[:, :1]) and np.array_equal(self.Dr, -self.Dy[:, :1]))

    def with_inputs(self, n_inputs: int) -> DiscreteController:
        """The same controller taking ``n_inputs`` measured signals, the extra ones unused.

        A loop whose plant also measures its states (for a state feedback) offers every
        controller ``[y_meas, x]``; a controller of the measured outputs ignores the rest.
        """
        extra = n_inputs - self.By.shape[1]
        if extra < 0:
            raise ValueError(f"the controller uses {self.By.shape[1]} signals, the loop offers {n_inputs}")
        if extra == 0:
            return self
        def pad(M):
            return (np.hstack([M, np.zeros((M.shape[0], extra))]))
        return DiscreteController(self.A, pad(self.By), self.Br, self.C, pad(self.Dy), self.Dr, self.Bu, self.Ts,
                                  self.kind, self.info, self.plugin)

    def points(self, f_hz: np.ndarray) -> np.ndarray:
        """Evaluation points of ``f_hz``: ``z = exp(j 2 pi f Ts)``, or ``s = j 2 pi f`` if continuous."""
        w = 2 * np.pi * np.asarray(f_hz, dtype=float)
        return np.exp(1j * w * self.Ts) if self.Ts is not None else 1j * w

    def freqresp(self, f_hz: np.ndarray, lam: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate ``G_uy`` and ``G_ur`` at ``z = exp(j 2 pi f Ts)`` (at ``s = j 2 pi f`` if continuous).

        Parameters
        ----------
        f_hz : numpy.ndarray
            Frequencies in Hz, shape ``(nf,)``.
        lam : numpy.ndarray, optional
            The evaluation points ``z`` (or ``s``) of ``f_hz``, when precomputed.

        Returns
        -------
        G_uy : numpy.ndarray
            Shape ``(nf, ny)``: V/m (and V/A).
        G_ur : numpy.ndarray
            Shape ``(nf,)``: V/m.
        """
        z = lam if lam is not None else self.points(f_hz)
        B = np.hstack([self.By, self.Br])
        D = np.hstack([self.Dy, self.Dr])
        m = self.modal
        H = (freqresp_eig(self.A, B, self.C, D, z, m) if m is not None else
             freqresp_matrices(self.A, B, self.C, D, z))[:, 0, :]
        if self.plugin is not None:  # u = C (1 + Gamma) eps
            H = H * (1.0 + self.plugin.gamma(z))[:, None]
        ny = self.By.shape[1]
        return H[:, :ny], H[:, ny]

    @functools.cached_property
    def modal(self) -> Modal | None:
        """:func:`modal_form` of ``A`` (computed once; ``None`` without states or when badly conditioned)."""
        return modal_form(self.A)

    @property
    def base(self) -> DiscreteController:
        """The controller without its plug-in (itself when it has none)."""
        if self.plugin is None:
            return self
        return DiscreteController(self.A, self.By, self.Br, self.C, self.Dy, self.Dr, self.Bu, self.Ts, self.kind,
                                  self.info)


def freqresp_eig(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 lam: np.ndarray, modal: Modal | None = None) -> np.ndarray:
    """``C (lam I - A)^{-1} B + D`` through one eigendecomposition of ``A``.

    ``A`` is balanced by a diagonal similarity first; the evaluation falls
    back to batched linear solves when the eigenvectors are still badly
    conditioned (a nearly defective ``A``).

    Parameters
    ----------
    A, B, C, D : numpy.ndarray
        System matrices.
    lam : numpy.ndarray
        Complex evaluation points, shape ``(nf,)``.
    modal : Modal, optional
        :func:`modal_form` of ``A``, when already computed.

    Returns
    -------
    numpy.ndarray
        Shape ``(nf, n_outputs, n_inputs)``.
    """
    if A.shape[0] == 0:
        return freqresp_matrices(A, B, C, D, lam)
    m = modal if modal is not None else modal_form(A)
    if m is None:
        return freqresp_matrices(A, B, C, D, lam)
    CV = (C * m.scale[None, :]) @ m.V
    VB = m.Vinv @ (B / m.scale[:, None])
    inv = 1.0 / (lam[:, None] - m.ev[None, :])
    # partial fractions: H[f, i, j] = sum_n inv[f, n] (CV[i, n] VB[n, j])
    H = np.stack([inv @ (CV[i][:, None] * VB) for i in range(C.shape[0])], axis=1)
    return H + D[None]


def freqresp_vjp(A: np.ndarray, B: np.ndarray, C: np.ndarray, lam: np.ndarray, W: np.ndarray,
                 modal: Modal | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gradients of ``Re sum_{f,j} W[f, j] H_j(lam_f)`` with respect to real ``A``, ``B``, ``C``, ``D``.

    ``H(lam) = C (lam I - A)^-1 B + D`` of a one-output system. With ``R = (lam I - A)^-1``,
    ``dH = dC R B + C R dA R B + C R dB + dD``; through the eigendecomposition ``R = V diag(1/(lam - ev)) V^-1``
    the sums over the grid collapse into two ``(n, nf) @ (nf, n)`` products, so the gradient of a
    real figure of the response costs about as much as the response itself (reverse mode).
    Without a usable eigendecomposition the resolvents are formed by batched solves.

    Parameters
    ----------
    A, B, C : numpy.ndarray
        System matrices, shapes ``(n, n)``, ``(n, m)``, ``(1, n)``.
    lam : numpy.ndarray
        Evaluation points, shape ``(nf,)``.
    W : numpy.ndarray
        Complex weights, shape ``(nf, m)``: the figure changes by ``Re sum W dH``.
    modal : Modal or None
        :func:`modal_form` of ``A`` (the one the response used); ``None``: the resolvents by solves.

    Returns
    -------
    G_A, G_B, G_C, G_D : numpy.ndarray
        Real gradients, shaped like ``A``, ``B``, ``C`` and ``D`` (``(1, m)``).
    """
    n = A.shape[0]
    G_D = W.sum(axis=0).real[None, :]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, W.shape[1])), np.zeros((1, 0)), G_D
    m = modal
    if m is None:  # the response was formed by solves: so are the resolvents
        R = np.linalg.inv(lam[:, None, None] * np.eye(n) - A[None])  # (nf, n, n)
        X = R @ B  # (nf, n, m)
        Y = C[0] @ R  # (nf, n)
        G_C = np.einsum("fj,fkj->k", W, X).real[None, :]
        G_B = np.einsum("fj,fk->kj", W, Y).real
        G_A = np.einsum("fj,fk,flj->kl", W, Y, X).real
        return G_A, G_B, G_C, G_D
    Vf = m.V * m.scale[:, None]
    Vinvf = m.Vinv / m.scale[None, :]
    CV = (C @ Vf)[0]  # (n,)
    VB = Vinvf @ B  # (n, m)
    inv = 1.0 / (lam[:, None] - m.ev[None, :])  # (nf, n)
    O1 = inv.T @ W  # (n, m): sum_f inv[f, n] W[f, j]
    Z = inv.T @ (inv * (W @ VB.T))  # (n, n): sum_f inv[f, n] inv[f, k] sum_j W[f, j] VB[k, j]
    G_C = (Vf @ (VB * O1).sum(axis=1)).real[None, :]
    G_B = (Vinvf.T @ (CV[:, None] * O1)).real
    G_A = (Vinvf.T @ (CV[:, None] * Z) @ Vf.T).real
    return G_A, G_B, G_C, G_D


@dataclass(frozen=True)
class EstimatorMatrices:
    """A Kalman filter written as ``eta+ = Ae eta + Bey y + Beu u``, ``x_hat = Ce eta + Dey y``.

    Attributes
    ----------
    Ae, Bey, Beu, Ce, Dey : numpy.ndarray
        Estimator matrices; ``x_hat`` is the state estimate the law uses.
    form : str
        ``predictor`` (eq. 15) or ``current``.
    """

    Ae: np.ndarray
    Bey: np.ndarray
    Beu: np.ndarray
    Ce: np.ndarray
    Dey: np.ndarray
    form: str


def estimator_matrices(Phi: np.ndarray, Gamma: np.ndarray, C: np.ndarray, kf: KalmanDesign,
                       form: str = "predictor") -> EstimatorMatrices:
    """Write the Kalman filter of eq. (15) (or its current form) as a state-space block.

    Parameters
    ----------
    Phi, Gamma, C : numpy.ndarray
        Discrete plant model used by the filter.
    kf : KalmanDesign
        Kalman gains.
    form : {"predictor", "current"}
        ``predictor``: the law uses ``x[k|k-1]`` (eq. 15); ``current``: it
        uses ``x[k|k] = x[k|k-1] + M (y[k] - C x[k|k-1])``.

    Returns
    -------
    EstimatorMatrices
        The estimator block.
    """
    n = Phi.shape[0]
    if form == "predictor":
        return EstimatorMatrices(Phi - kf.L @ C, kf.L, Gamma, np.eye(n), np.zeros((n, C.shape[0])), form)
    if form == "current":
        # the prediction x[k+1|k] runs as in the predictor form (L = Phi M without a noise cross
        # covariance); the law uses x[k|k] = (I - M C) x[k|k-1] + M y[k]
        return EstimatorMatrices(Phi - kf.L @ C, kf.L, Gamma, np.eye(n) - kf.M @ C, kf.M, form)
    raise ValueError(f"unknown estimator form {form!r}")


def with_estimator(A: np.ndarray, By: np.ndarray, Bh: np.ndarray, Br: np.ndarray,
                   C: np.ndarray, Dy: np.ndarray, Dh: np.ndarray, Dr: np.ndarray,
                   est: EstimatorMatrices) -> tuple[np.ndarray, ...]:
    """Close a core law ``u = C xi + Dy y + Dh x_hat + Dr r`` with an estimator.

    Parameters
    ----------
    A, By, Bh, Br : numpy.ndarray
        Core-law state update ``xi+ = A xi + By y + Bh x_hat + Br r``.
    C, Dy, Dh, Dr : numpy.ndarray
        Core-law output.
    est : EstimatorMatrices
        The Kalman filter producing ``x_hat`` from ``y`` and ``u``.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, By, Br, C, Dy, Dr, Bu)`` of the combined controller with states
        ``[xi, eta]``.
    """
    nx, ne = A.shape[0], est.Ae.shape[0]
    # x_hat = Ce eta + Dey y  ->  u = C xi + Dh Ce eta + (Dy + Dh Dey) y + Dr r
    Cu = np.hstack([C, Dh @ est.Ce])
    Dyu = Dy + Dh @ est.Dey
    Acl = np.zeros((nx + ne, nx + ne))
    Acl[:nx, :nx] = A
    Acl[:nx, nx:] = Bh @ est.Ce
    Acl[nx:, nx:] = est.Ae
    Acl[nx:, :] += est.Beu @ Cu
    Bycl = np.vstack([By + Bh @ est.Dey, est.Bey + est.Beu @ Dyu])
    Brcl = np.vstack([Br, est.Beu @ Dr])
    Bu = np.vstack([np.zeros((nx, est.Beu.shape[1])), est.Beu])
    return Acl, Bycl, Brcl, Cu, Dyu, Dr, Bu


#: a controller pole counts as an integrator (or unstable) from this modulus on
MARGINAL = 1.0 - 1e-9


def with_anti_windup(ctrl: DiscreteController, T_t: float) -> DiscreteController:
    """Observer-form anti-windup: while ``u`` saturates, each integrator's pole moves to ``e^{-Ts/T_t}``.

    The saturated law is ``xi+ = (A - Bu C) xi + ... + Bu sat(u)`` (:class:`DiscreteController`);
    with ``Bu = 0`` an integrator winds up. ``Bu`` is chosen so that ``A - Bu C`` has every real
    pole of ``A`` with ``|z| >= 1`` moved to ``e^{-Ts/T_t}`` and the others unchanged -- a rank-one
    shift per pole along its right eigenvector ``v`` (Brauer): ``Bu += gamma v``, ``gamma = (lambda -
    mu) / (C v)``. This is back-calculation with tracking time ``T_t`` (Astrom and Hagglund) for any
    realisation; below the limit nothing changes. A pole ``C`` does not see, a complex marginal pair
    (a resonant internal model), a controller that already has ``Bu`` (an estimator's) or a
    continuous one is left as it is.

    Parameters
    ----------
    ctrl : DiscreteController
        The controller.
    T_t : float
        Tracking time, s (``> 0``).

    Returns
    -------
    DiscreteController
        The controller with ``Bu`` set and ``info["anti_windup"]`` (``method``, ``T_t_s``,
        ``moved_poles``); unchanged when there is nothing to do.
    """
    if ctrl.Ts is None or ctrl.plugin is not None or np.any(ctrl.Bu) or ctrl.A.shape[0] == 0:
        return ctrl
    mu = float(np.exp(-ctrl.Ts / T_t))
    A = ctrl.A.astype(float).copy()
    C = ctrl.C.astype(float)
    K = np.zeros((A.shape[0], 1))
    moved = []
    for _ in range(A.shape[0]):
        lam, V = np.linalg.eig(A - K @ C)
        cand = [i for i in range(lam.size) if abs(lam[i].imag) < 1e-12 and lam[i].real >= MARGINAL]
        if not cand:
            break
        i = cand[0]
        v = V[:, i].real[:, None]
        cv = float((C @ v)[0, 0])
        if abs(cv) < 1e-12 * np.linalg.norm(C) * np.linalg.norm(v):
            break  # the output does not see this pole: no anti-windup for it
        K = K + (lam[i].real - mu) / cv * v
        moved.append(float(lam[i].real))
    if not moved:
        return ctrl
    info = {**ctrl.info, "anti_windup": {"method": "observer form (back-calculation): while saturated, "
                                                   "A - Bu C has each integrator pole at exp(-Ts/T_t)",
                                         "T_t_s": float(T_t), "moved_poles": moved, "to": mu}}
    return DiscreteController(ctrl.A, ctrl.By, ctrl.Br, ctrl.C, ctrl.Dy, ctrl.Dr, K, ctrl.Ts, ctrl.kind, info,
                              ctrl.plugin)
