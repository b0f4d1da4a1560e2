"""Between the samples: the plant's propagation over sub-intervals of a sample time, and noise that enters there.

``simulate --oversample K`` reads the continuous position ``K`` times per sample: the states advance
by ``Phi_h^j`` over ``j`` sub-intervals of ``h = Ts/K`` (:class:`Fine`, :func:`fine_propagation`,
with an input delay's fraction of a sample), and continuous white noise is drawn per sub-interval
with its exact covariance (:func:`sub_interval_noise`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from nanotune.design.riccati import process_noise_integral
from nanotune.plant.statespace import zoh_matrices


def sqrtm_psd(Q: np.ndarray) -> np.ndarray:
    """A square root ``L`` with ``L L' = Q`` of a positive semidefinite matrix (its negative eigenvalues clipped)."""
    w, V = scipy.linalg.eigh(0.5 * (Q + Q.T))
    return V * np.sqrt(np.clip(w, 0, None))


@dataclass(frozen=True)
class Fine:
    """Matrices of the intra-sample propagation over ``K`` sub-intervals of ``h = Ts/K``.

    Attributes
    ----------
    PX : numpy.ndarray
        ``(K, n)``: position at ``t_k + j h`` per plant state at ``t_k``.
    GX : numpy.ndarray
        ``(K,)``: position at ``t_k + j h`` per held control value.
    pows : list of numpy.ndarray
        ``Phi_h^j`` for ``j = 0 ... K``.
    frac : numpy.ndarray
        ``j / K``: linear interpolation weights of signals defined at the samples.
    """

    PX: np.ndarray
    GX: np.ndarray
    pows: list
    frac: np.ndarray


def fine_propagation(plant, K: int) -> Fine:
    """The intra-sample propagation of a plant over ``K`` sub-intervals of ``Ts/K`` (:class:`Fine`)."""
    N = plant.A.shape[0]
    h = plant.Ts / K
    bu = plant.columns["input_voltage"][0][:, None]
    cx = plant.Cx[0]
    Ph, _ = zoh_matrices(plant.A, bu, h)
    pows = [np.eye(N)]
    for _ in range(K):
        pows.append(Ph @ pows[-1])
    PX = np.array([cx @ pows[j] for j in range(K)])

    def gamma(t: float) -> np.ndarray:  # the states' response to an input held over [0, t)
        return zoh_matrices(plant.A, bu, t)[1][:, 0] if t > 0 else np.zeros(N)

    if plant.delay is None:
        GX = np.array([cx @ gamma(j * h) for j in range(K)])
        return Fine(PX, GX, pows, np.arange(K) / K)
    # delayed: u[k-l] acts over [0, a), then u[k-l+1] (a delay state, or with l = 1 the held value itself)
    ell, m = plant.delay
    a = (1 - m) * plant.Ts
    first = N - ell  # the state u[k-l]
    GX = np.zeros(K)
    for j in range(K):
        s = j * h
        s1 = min(s, a)
        PX[j, first] += cx @ scipy.linalg.expm(plant.A * (s - s1)) @ gamma(s1)
        if s > a:
            if ell >= 2:
                PX[j, first + 1] += cx @ gamma(s - a)
            else:
                GX[j] = cx @ gamma(s - a)
    return Fine(PX, GX, pows, np.arange(K) / K)


def sub_interval_noise(plant, fine: Fine, K: int, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sub-interval matrices of continuous white noise of intensity ``Q``.

    Returns its full-step state effect per sub-interval draw ``(K, n, m)`` and its position effect at
    ``t_k + j h`` per draw of sub-interval ``i < j`` ``(K, K, m)``.
    """
    Lh = sqrtm_psd(process_noise_integral(plant.A, Q, plant.Ts / K))
    Lh = Lh[:, np.linalg.norm(Lh, axis=0) > 1e-9 * np.linalg.norm(Lh)]
    cx = plant.Cx[0]
    full = np.array([fine.pows[K - 1 - j] @ Lh for j in range(K)])
    partial = np.zeros((K, K, Lh.shape[1]))
    for j in range(K):
        for i in range(j):
            partial[j, i] = cx @ fine.pows[j - 1 - i] @ Lh
    return full, partial


def output_rows(cu: np.ndarray, ce: np.ndarray, n: int, fine: Fine | None, direct: bool) -> np.ndarray:
    """The output rows over ``[S; du]`` (``direct``: ``[S; du; de; de of the next sample]``).

    The control value ``cu S + du``, the error ``ce S (+ de)`` and, with ``fine``, the position at the
    ``K`` instants of the sample period: the states' response, the held control value's and the direct
    error interpolated linearly between samples. The linear path holds ``u = cu S + du``; the exact
    loop passes ``cu = 0`` and the clipped value in place of ``du``.
    """
    N = cu.size
    K = fine.frac.size if fine is not None else 0
    rows = np.zeros((2 + K, N + (3 if direct else 1)))
    rows[0, :N], rows[0, N] = cu, 1.0
    rows[1, :N] = ce
    if direct:
        rows[1, N + 1] = 1.0
    if fine is not None:
        rows[2:, :n] = fine.PX
        rows[2:, :N] += np.outer(fine.GX, cu)
        rows[2:, N] = fine.GX
        if direct:
            rows[2:, N + 1], rows[2:, N + 2] = 1 - fine.frac, fine.frac
    return rows


def with_sums(e_fine: np.ndarray, spread: np.ndarray, m: int) -> np.ndarray:
    """The record between samples of every column from that of the sources' columns, its first ``m`` rows formed."""
    full = np.empty((e_fine.shape[0], spread.shape[1]), dtype=e_fine.dtype)
    np.matmul(e_fine[:m], spread.astype(e_fine.dtype), out=full[:m])
    return full


__all__ = ["Fine", "fine_propagation", "output_rows", "sqrtm_psd", "sub_interval_noise", "with_sums"]
