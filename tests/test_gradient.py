"""Exact gradients of the cost and constraints (nanotune.optimize.gradient) against central differences.

The figures are piecewise smooth: a crossing interpolated in one grid interval, a peak interpolated
around one grid maximum. A difference stencil that straddles the point where the crossing moves to
the next interval (or the maximum to the next grid point) measures two pieces at once. The
reference therefore differentiates the piece the point lies on: the grid interval of every
crossing (of the bandwidth and of the margins) and the grid maximum of every peak are recorded at
the point and held for the stencil
(:class:`Frozen`); "where the figures are smooth" of the issue. The reference is a fourth-order
central difference (Richardson, steps 2h and h, h = 3e-3 in log10 of the weights) of the cost with
the controller's response formed by linear solves (the eigendecomposition the optimiser uses is
accurate to its eigenvector condition, up to 1e-8, which would be noise of that size in J).
Components below 1e-4 of the largest are compared on that floor: the Riccati solutions carry
rounding noise of ~1e-12 in J, i.e. ~1e-10 in a difference quotient with this step.
"""

import numpy as np
import pytest
import scipy.linalg

from nanotune.analysis import crossings, metrics
from nanotune.config import load_config
from nanotune.design import controller as dc
from nanotune.design.riccati import dare_gain_vjp, solve_dare, stein
from nanotune.optimize.cost import PENALTY, CostFunction
from nanotune.optimize.solver import run_start, start_points
from nanotune.pipeline.system import build_system
from nanotune.plant import statespace

from .conftest import PAPER, ROOT

MODAL_COND_MAX = statespace.MODAL_COND_MAX
REL_TOL = 1e-5  # the acceptance, per component (on the point's piece)
FLOOR = 1e-4  # relative to the largest component (rounding noise, see the module docstring)
H = 3e-3


class Frozen:
    """Record the grid interval of each crossing and the grid maximum of each peak of one evaluation, then replay them."""

    def __init__(self, monkeypatch):
        self.seq, self.k, self.replay = [], 0, False
        self.mp = monkeypatch
        for module, name in ((crossings, "_first_fall"), (crossings, "_peak_index"), (metrics, "_crossings")):
            orig = getattr(module, name)
            monkeypatch.setattr(module, name, self._wrap(orig))

    def _wrap(self, orig):
        def f(*args):
            if not self.replay:
                i = orig(*args)
                self.seq.append(i)
                return i
            i = self.seq[self.k % len(self.seq)]
            self.k += 1
            return i
        return f

    def at(self, fun, x):
        """``fun`` on the piece of ``x``, its responses formed by linear solves (no eigendecomposition)."""
        self.mp.setattr(statespace, "MODAL_COND_MAX", 0.0)
        self.seq, self.replay = [], False
        fun(x)
        self.replay = True

        def frozen(z):
            self.k = 0
            return fun(z)
        return frozen

    def release(self):
        self.replay = False
        self.mp.setattr(statespace, "MODAL_COND_MAX", MODAL_COND_MAX)


def _richardson(fun, x, i, h):
    e = np.zeros(x.size)
    e[i] = h
    return (-fun(x + 2 * e) + 8 * fun(x + e) - 8 * fun(x - e) + fun(x - 2 * e)) / (12 * h)


def _check(fz, fun, x, g, h=H):
    piece = fz.at(fun, x)
    fd = np.array([_richardson(piece, x, i, h) for i in range(x.size)])
    fz.release()
    scale = np.maximum(np.abs(fd), FLOOR * np.abs(fd).max())
    rel = np.abs(g - fd) / scale
    assert rel.max() <= REL_TOL, (int(np.argmax(rel)), rel.max())
    return rel.max()


def _points(cf, n=10, seed=0):
    """Table II, nine seeded points around it (0.3 decades rms) and the detuned start of the optimize tests."""
    x0 = cf.space.x0
    rng = np.random.default_rng(seed)
    pts = [x0] + [x0 + rng.normal(0.0, 0.3, x0.size) for _ in range(n - 1)]
    pts.append(x0 + np.where(np.arange(x0.size) % 2 == 0, 1.0, -1.0))
    return [np.clip(p, cf.space.lower, cf.space.upper) for p in pts]


# ----------------------------------------------------------------------------- building blocks


def _random_stable(rng, n, m):
    A = rng.normal(size=(n, n))
    A *= 0.9 / max(abs(np.linalg.eigvals(A)))
    return A, rng.normal(size=(n, m)), rng.normal(size=(1, n))


@pytest.mark.parametrize("modal", [True, False])
def test_freqresp_vjp_matches_the_resolvent_derivative(monkeypatch, modal):
    """Re sum W dH for random directions, with dH = dC R B + C R dA R B + C R dB + dD formed by solves."""
    rng = np.random.default_rng(3)
    n, m, nf = 5, 3, 40
    A, B, C = _random_stable(rng, n, m)
    lam = np.exp(1j * np.linspace(0.01, 3.1, nf))
    W = rng.normal(size=(nf, m)) + 1j * rng.normal(size=(nf, m))
    if not modal:
        monkeypatch.setattr(statespace, "MODAL_COND_MAX", 0.0)  # forces the batched-solve path
    assert (statespace.modal_form(A) is None) == (not modal)
    GA, GB, GC, GD = dc.freqresp_vjp(A, B, C, lam, W, statespace.modal_form(A))
    dA, dB, dC, dD = rng.normal(size=A.shape), rng.normal(size=B.shape), rng.normal(size=C.shape), rng.normal(size=(1, m))
    R = np.linalg.inv(lam[:, None, None] * np.eye(n) - A)
    dH = (dC @ R @ B + C @ R @ dA @ R @ B + C @ R @ dB)[:, 0, :] + dD
    want = float(np.sum(W * dH).real)
    got = float(np.sum(GA * dA) + np.sum(GB * dB) + np.sum(GC * dC) + np.sum(GD * dD))
    assert got == pytest.approx(want, rel=1e-10)


@pytest.mark.parametrize("n", [4, 20])  # the Kronecker form and Bartels-Stewart
def test_stein_solution(n):
    rng = np.random.default_rng(n)
    A, _, _ = _random_stable(rng, n, 1)
    E = rng.normal(size=(n, n))
    X = stein(A, E)
    np.testing.assert_allclose(X, A @ X @ A.T + E, atol=1e-10 * np.abs(X).max())


def test_dare_gain_vjp_against_the_perturbed_riccati_solution():
    """<G_K, dK> for a direction of (Q, R, N) equals the weights' gradient contracted with it."""
    rng = np.random.default_rng(5)
    n, m = 4, 2
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    Q0 = rng.normal(size=(n, n))
    Q = Q0 @ Q0.T + np.eye(n)
    R = np.eye(m) * 2.0
    N = 0.1 * rng.normal(size=(n, m))
    X, K, _ = solve_dare(A, B, Q, R, N)
    G_K = rng.normal(size=K.shape)
    dQ0 = rng.normal(size=(n, n))
    dQ, dR, dN = dQ0 + dQ0.T, np.diag(rng.normal(size=m)), rng.normal(size=(n, m))
    h = 1e-6
    Kp = solve_dare(A, B, Q + h * dQ, R + h * dR, N + h * dN)[1]
    Km = solve_dare(A, B, Q - h * dQ, R - h * dR, N - h * dN)[1]
    want = float(np.sum(G_K * (Kp - Km) / (2 * h)))
    GQ, GR, GN = dare_gain_vjp(A, B, R, X, K, G_K)
    got = float(np.sum(GQ * dQ) + np.sum(GR * dR) + np.sum(GN * dN))
    assert got == pytest.approx(want, rel=1e-7)  # central difference of a DARE solved to 1e-14: ~1e-9
    np.testing.assert_allclose(GQ, GQ.T, atol=1e-12 * np.abs(GQ).max())
    # the adjoint Stein equation is the one of the closed loop
    Acl = A - B @ K
    assert max(abs(scipy.linalg.eigvals(Acl))) < 1.0


# ----------------------------------------------------------------------------- the DEB cost of lqg_i


@pytest.mark.parametrize("estimator", ["predictor", "current"])
def test_deb_cost_gradient_at_ten_points_and_detuned(estimator, monkeypatch):
    fz = Frozen(monkeypatch)
    # 600 points as the other gradient checks (the cost's formulas do not depend on the grid's size; the paper's
    # 2,000 made this check 3x slower)
    cfg = load_config(PAPER, [f"controllers.lqg_i.estimator={estimator}", "analysis.grid.points=600"]).config
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    assert cf.has_gradient
    worst = 0.0
    for x in _points(cf):
        v = cf.evaluate(x, grad=True)
        assert v.ok, v.reason
        worst = max(worst, _check(fz, cf, x, v.grad))
    assert worst <= REL_TOL


def test_gradient_with_the_rms_term_active_and_the_bandwidth_of_s(monkeypatch):
    fz = Frozen(monkeypatch)
    """e2 = rms - limit > 0 (differentiated integrand, trapezoid weights), and f3dB from |S| rising through -3 dB."""
    cfg = load_config(PAPER, ["targets.x_rms_max_m=1.0e-10", "analysis.bandwidth=s",
                              "analysis.grid.points=800"]).config
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    for x in _points(cf, 3, seed=1)[:3]:
        v = cf.evaluate(x, grad=True)
        assert v.terms["e2"] > 0
        _check(fz, cf, x, v.grad)


def test_constraint_jacobian_modulus_disk_and_robust_stability(monkeypatch):
    fz = Frozen(monkeypatch)
    cfg = load_config(PAPER, ["targets.modulus_margin_min=0.5", "targets.disk_margin_min=0.3",
                              "targets.robust={samples: 3, spread: 0.1}", "analysis.grid.points=600"]).config
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    assert cf.constraints.names == ("modulus_margin", "disk_margin", "stability")
    assert cf.has_gradient
    for x in _points(cf, 2, seed=2)[:2]:
        v = cf.evaluate(x, grad=True)
        assert v.jac.shape == (3, x.size)
        for k in range(3):
            # the spectral radius has no grid piece, and eigvals' rounding (an ill-conditioned slow pole near
            # z = 1) is ~1e-14: a larger step for it
            _check(fz, lambda z, k=k: cf.evaluate(z).g[k], x, v.jac[k], h=1e-2 if k == 2 else H)


def test_constraint_jacobian_phase_and_gain_margins(monkeypatch):
    """The smallest phase and gain margins at their interpolated crossings (implicit-function theorem)."""
    fz = Frozen(monkeypatch)
    cfg = load_config(PAPER, ["targets.phase_margin_min_deg=30", "targets.gain_margin_min_db=6",
                              "analysis.grid.points=600"]).config
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    assert cf.constraints.names == ("phase_margin_deg", "gain_margin_db")
    assert cf.has_gradient
    for x in _points(cf, 3, seed=4)[:3]:
        v = cf.evaluate(x, grad=True)
        assert v.jac.shape == (2, x.size)
        for k in range(2):
            _check(fz, lambda z, k=k: cf.evaluate(z).g[k], x, v.jac[k])


def test_unstable_start_has_the_penalty_slope(monkeypatch):
    fz = Frozen(monkeypatch)
    cfg = load_config(PAPER).config
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    bad = [x for x in start_points(cf, 8, 0)[1:] if "unstable" in cf.evaluate(x).reason]
    assert bad, "no unstable Sobol start to test with"
    x = bad[0]
    v = cf.evaluate(x, grad=True)
    assert v.cost > PENALTY
    assert np.linalg.norm(v.grad) > 0
    _check(fz, cf, x, v.grad)


# ----------------------------------------------------------------------------- other kinds, the solver


def test_flatness_gradient_of_a_damping_pi_through_its_response(monkeypatch):
    fz = Frozen(monkeypatch)
    """A generic kind ({value, vary}): the response's central differences contracted with the exact figure weights."""
    cfg = load_config(ROOT / "configs" / "eielsen2011.yaml",
                      ["controllers.optimal.k_i={value: 5.0e+9, vary: true, min: 1.0e+9, max: 3.0e+10}",
                       "controllers.optimal.k_p={value: 1.2e+6, vary: true}", "targets.cost=flatness",
                       "analysis.grid.points=800"]).config
    cf = CostFunction(build_system(cfg), cfg.controllers["optimal"], name="optimal")
    assert cf.has_gradient
    assert not cf.lqg
    x = cf.space.x0
    v = cf.evaluate(x, grad=True)
    assert v.ok
    assert "flatness" in v.terms
    _check(fz, cf, x, v.grad)


def test_the_solver_takes_the_exact_gradient():
    """With jac, a solver iteration costs about one evaluation (SLSQP's line search may add one now and then), not
    1 + 17 finite-difference probes."""
    cfg = load_config(PAPER, ["analysis.grid.points=800"]).config
    cf = CostFunction(build_system(cfg), cfg.controllers["lqg_i"])
    j0 = cf(cf.space.x0)
    exact = run_start(cf, cf.space.x0, max_iter=25)
    fd = run_start(cf, cf.space.x0, max_iter=25, gradient_mode="fd")
    assert exact.value.cost < j0
    assert fd.value.cost < j0
    assert exact.nfev <= 1.5 * exact.nit + 2
    assert fd.nfev >= 10 * fd.nit


def test_unstable_continuous_loop_of_a_generic_kind_has_the_penalty_slope(monkeypatch):
    """The damping PI analysed in continuous time, started unstable: the slope comes from its poles' differences."""
    fz = Frozen(monkeypatch)
    cfg = load_config(ROOT / "configs" / "eielsen2011.yaml",
                      ["controllers.optimal.k_i={value: 1.0e+9, min: 0.0, max: 5.9e+11}",
                       "controllers.optimal.cutoff_hz={value: 1000.0, min: 100.0, max: 20000.0}",
                       "targets.cost=flatness", "analysis.grid.points=400"]).config
    cf = CostFunction(build_system(cfg), cfg.controllers["optimal"], name="optimal")
    assert cf.system.sampled.continuous
    x = cf.space.x0
    v = cf.evaluate(x, grad=True)
    assert "unstable" in v.reason
    assert np.all(np.abs(v.grad) > 0)
    _check(fz, cf, x, v.grad, h=1e-5)  # k_i is varied linearly, as k_i / max: x = 1.7e-3
