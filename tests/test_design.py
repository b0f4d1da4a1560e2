"""lqrd / kalmd equivalents against independent constructions."""

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from nanotune.design.riccati import dlqr_cross, kalmd, lqrd, process_noise_integral, van_loan_cost
from nanotune.errors import DesignError


def _quad_matrix(fun, T, n=4001):
    t = np.linspace(0.0, T, n)
    vals = np.array([fun(x) for x in t])
    return scipy.integrate.simpson(vals, x=t, axis=0)


@pytest.fixture
def plant3():
    A = np.array([[0.0, 1.0, 0.0], [-40.0, -2.0, 5.0], [0.0, -3.0, -50.0]])
    B = np.array([[0.0], [0.0], [20.0]])
    return A, B


def test_van_loan_cost_against_quadrature(plant3):
    A, B = plant3
    Q = np.diag([3.0, 0.5, 0.1])
    R = np.array([[0.2]])
    T = 0.05
    Phi, Gam, Qd, Rd, Nd = van_loan_cost(A, B, Q, R, T)

    def integrand(t):
        E = scipy.linalg.expm(A * t)
        # x(t) = E x0 + Gt u0 with Gt = int_0^t e^{A s} ds B
        M = np.zeros((4, 4))
        M[:3, :3] = A
        M[:3, 3:] = B
        Gt = scipy.linalg.expm(M * t)[:3, 3:]
        F = np.hstack([E, Gt])
        W = F.T @ Q @ F
        W[3:, 3:] += R
        return W

    W = _quad_matrix(integrand, T)
    np.testing.assert_allclose(Qd, W[:3, :3], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(Nd, W[:3, 3:], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(Rd, W[3:, 3:], rtol=1e-8)
    np.testing.assert_allclose(Phi, scipy.linalg.expm(A * T), rtol=1e-12)


def test_scalar_lqrd_closed_form():
    a, b, q, r, T = -3.0, 2.0, 5.0, 0.7, 0.1
    Phi, Gam, Qd, Rd, Nd = van_loan_cost(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]), T)
    e = np.exp(a * T)
    g = b * (e - 1) / a
    assert Phi[0, 0] == pytest.approx(e)
    assert Gam[0, 0] == pytest.approx(g)
    assert Qd[0, 0] == pytest.approx(q * (e**2 - 1) / (2 * a))
    # int_0^T e^{a t} (b/a)(e^{a t}-1) dt * q
    assert Nd[0, 0] == pytest.approx(q * b / a * ((e**2 - 1) / (2 * a) - (e - 1) / a))
    assert Rd[0, 0] == pytest.approx(r * T + q * (b / a) ** 2 * ((e**2 - 1) / (2 * a) - 2 * (e - 1) / a + T))


def test_dlqr_cross_against_python_control(plant3):
    A, B = plant3
    Phi, Gam, Qd, Rd, Nd = van_loan_cost(A, B, np.diag([3.0, 0.5, 0.1]), np.array([[0.2]]), 0.05)
    K, P, res, rho = dlqr_cross(Phi, Gam, Qd, Rd, Nd)
    Kc, Pc, _ = control.dlqr(Phi, Gam, Qd, Rd, Nd)
    np.testing.assert_allclose(K, Kc, rtol=1e-8)
    np.testing.assert_allclose(P, Pc, rtol=1e-8)
    assert res < 1e-10
    assert rho < 1


def test_lqrd_scalar_riccati():
    """Scalar discrete Riccati with cross term: check the fixed point directly."""
    d = lqrd(np.array([[0.5]]), np.array([[1.0]]), np.array([[2.0]]), np.array([[0.1]]), 0.2)
    p, f, g = d.P[0, 0], d.Phi[0, 0], d.Gamma[0, 0]
    q, r, n = d.Qd[0, 0], d.Rd[0, 0], d.Nd[0, 0]
    assert f * p * f - p - (f * p * g + n) ** 2 / (r + g * p * g) + q == pytest.approx(0, abs=1e-10 * p)
    assert d.K[0, 0] == pytest.approx((g * p * f + n) / (r + g * p * g))


def test_process_noise_integral_against_quadrature(plant3):
    A, _ = plant3
    Qn = np.diag([1.0, 4.0, 0.3])
    T = 0.05
    Qd = process_noise_integral(A, Qn, T)
    W = _quad_matrix(lambda t: scipy.linalg.expm(A * t) @ Qn @ scipy.linalg.expm(A * t).T, T)
    np.testing.assert_allclose(Qd, W, rtol=1e-8, atol=1e-12)


def test_scalar_kalmd_closed_form():
    """Scalar kalmd: Qd = qn (e^{2aT}-1)/(2a), Rd = rn/T, P from the scalar DARE."""
    a, c, qn, rn, T = -2.0, 1.0, 3.0, 0.01, 0.05
    kf = kalmd(np.array([[a]]), np.array([[c]]), np.array([[qn]]), np.array([[rn]]), T)
    f = np.exp(a * T)
    qd = qn * (f**2 - 1) / (2 * a)
    rd = rn / T
    assert kf.Qd[0, 0] == pytest.approx(qd)
    assert kf.Rd[0, 0] == pytest.approx(rd)
    # P = f^2 P - f^2 P^2 c^2/(c^2 P + rd) + qd  -> quadratic in P
    # c^2 P^2 + (rd - f^2 rd - qd c^2) P - qd rd = 0
    A2, B2, C2 = c**2, rd - f**2 * rd - qd * c**2, -qd * rd
    p = (-B2 + np.sqrt(B2**2 - 4 * A2 * C2)) / (2 * A2)
    assert kf.P[0, 0] == pytest.approx(p, rel=1e-10)
    assert kf.M[0, 0] == pytest.approx(p * c / (c**2 * p + rd))
    assert kf.L[0, 0] == pytest.approx(f * p * c / (c**2 * p + rd))


def test_unstabilisable_design_raises():
    """An unstable mode the input cannot reach has no stabilising Riccati solution."""
    A = np.array([[1.0, 0.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(DesignError):
        lqrd(A, B, np.eye(2), np.eye(1), 0.01)


def test_fast_designer_matches_reference_design(paper_cfg):
    """The precomputed-basis LQG+I designer equals lqrd/kalmd computed from scratch."""
    from nanotune.design.lqgi import LqgIDesigner
    from nanotune.pipeline.system import build_plant

    plant = build_plant(paper_cfg.plant)
    Ts = paper_cfg.sampling.Ts
    spec = paper_cfg.controllers["lqg_i"]
    q = np.array(spec.q, dtype=float)
    qn, rn = np.array(spec.qn, dtype=float), np.array(spec.rn, dtype=float)
    d = LqgIDesigner(plant, Ts)
    n = plant.n
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = plant.A
    Aa[n, :n] = -plant.C[0]
    Ba = np.vstack([plant.B, [[0.0]]])
    ref = lqrd(Aa, Ba, np.diag(q), np.array([[1.0]]), Ts)
    fast = d.lqr(q, 1.0)
    np.testing.assert_allclose(fast.K, ref.K, rtol=1e-7)
    kref = kalmd(plant.A, plant.C, np.diag(qn), np.diag(rn), Ts)
    kfast = d.kalman(qn, rn)
    np.testing.assert_allclose(kfast.L, kref.L, rtol=1e-7, atol=1e-12 * np.abs(kref.L).max())


def test_doubling_dare_matches_schur(plant3):
    from nanotune.design.riccati import dare_sda

    A, B = plant3
    Phi, Gam, Qd, Rd, Nd = van_loan_cost(A, B, np.diag([3.0, 0.5, 0.1]), np.array([[0.2]]), 0.05)
    X = dare_sda(Phi, Gam, Qd, Rd, Nd)
    np.testing.assert_allclose(X, scipy.linalg.solve_discrete_are(Phi, Gam, Qd, Rd, s=Nd), rtol=1e-9)


def test_estimator_forms(paper_cfg):
    """Predictor (eq. 15): u[k] depends on y up to k-1 only (no feedthrough); current form: on y[k] (M gain)."""
    from nanotune.kinds import build_controller
    from nanotune.pipeline.system import analyse, build_plant, build_system

    plant = build_plant(paper_cfg.plant)
    Ts = paper_cfg.sampling.Ts
    pred = build_controller(paper_cfg.controllers["lqg_i"], plant, Ts)
    cur = build_controller(paper_cfg.controllers["lqg_i"].model_copy(update={"estimator": "current"}), plant, Ts)
    assert np.all(pred.Dy == 0)
    # current form: Dy = K_z M
    np.testing.assert_allclose(cur.Dy[0], cur.info["K_z"] @ cur.info["M"], rtol=1e-12)
    assert np.any(cur.Dy != 0)
    s = build_system(paper_cfg, 600)
    assert analyse(s, cur).stable
