"""The VCA-stage model against the paper's printed equations (with the corrected A22[1,0] entry)."""

import numpy as np
import pytest

from nanotune.plant.statespace import freqresp, steady_state
from nanotune.plant.vca import steady_state_eq10, vca_stage


def printed_matrices(p):
    """Eq. (4)-(9) as printed, except A22[1,0] = R'_s/(C'(R'_C+R'_s)) (Kirchhoff at the
    filter node; the printed R'_L is an extraction error)."""
    L, RL, C, RC, Cs, Rs = p.L, p.R_L, p.C, p.R_C, p.C_s, p.R_s
    Rv, G, N, Rp, Rm, km, m, k, d = p.R_vca, p.G, p.N, p.R_p, p.R_m, p.k_m, p.m, p.k, p.d
    S = RC + Rs
    A11 = [[-d / m, -k / m], [1, 0]]
    A22 = [[((-Rs - RL) * RC - Rs * RL) / (L * S), -Rs / (S * L), -RC / (S * L)],
           [Rs / (C * S), -1 / (C * S), 1 / (C * S)],
           [RC / (Cs * S), 1 / (Cs * S), -1 / (Cs * S)]]
    a1 = -((Rv + Rs) * RC + Rv * Rs) * (Rm + Rp) / (N**2 * S) - Rp / G
    a2 = -Rm * ((Rv + Rs) * RC + Rv * Rs) * Rp / (G * N**2 * S)
    A33 = [[a1, a2], [1, 0]]
    A13 = [[G * km * (Rm + Rp) / (Rp * N * m), Rm * km / (N * m)], [0, 0]]
    A31 = [[-Rp * km / (N * G), 0], [0, 0]]
    A23 = [[G * Rs * RC * (Rm + Rp) / (N * Rp * S * L), RC * Rs * Rm / (N * S * L)],
           [-G * Rs * (Rm + Rp) / (C * N * Rp * S), -Rs * Rm / (C * N * S)],
           [-G * RC * (Rm + Rp) / (N * Rp * S * Cs), -RC * Rm / (Cs * N * S)]]
    A32 = [[Rs * RC * Rp / (N * G * S), Rs * Rp / (N * G * S), RC * Rp / (N * G * S)], [0, 0, 0]]
    Z = np.zeros
    A = np.block([[np.array(A11), Z((2, 3)), np.array(A13)],
                  [Z((3, 2)), np.array(A22), np.array(A23)],
                  [np.array(A31), np.array(A32), np.array(A33)]])
    b = np.array([0, 0, 1 / L, 0, 0, 0, 0.0])[:, None]
    Cm = np.array([[0, 1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, G * (Rm + Rp) / (N * Rp), Rm / N]])
    return A, b, Cm


def test_model_matches_printed_equations(paper_params):
    P = vca_stage(paper_params)
    A, b, C = printed_matrices(paper_params)
    # entries differ by ~15 orders of magnitude: compare each entry relative to itself
    scale = np.maximum(np.abs(A), 1e-300)
    assert np.max(np.abs(P.A - A) / scale) < 1e-12
    np.testing.assert_allclose(P.B, b, rtol=1e-14)
    np.testing.assert_allclose(P.C, C, rtol=1e-14)


def test_printed_a22_entry_is_wrong(paper_params):
    """The printed R'_L/(C'(R'_C+R'_s)) differs from the derived R'_s/(...): the derivation wins."""
    p = paper_params
    P = vca_stage(p)
    printed = p.R_L / (p.C * (p.R_C + p.R_s))
    assert P.A[3, 2] == pytest.approx(p.R_s / (p.C * (p.R_C + p.R_s)), rel=1e-14)
    assert abs(P.A[3, 2] - printed) / P.A[3, 2] > 0.5


def test_steady_state_eq10(paper_params):
    """A X + b U = 0 holds exactly for (10a), (10b) with R_L = R'_L."""
    P = vca_stage(paper_params)
    X, U = steady_state_eq10(paper_params)
    res = P.A @ X + P.B[:, 0] * U
    # relative to the size of the individual terms
    terms = np.abs(P.A) @ np.abs(X) + np.abs(P.B[:, 0] * U)
    assert np.all(np.abs(res) <= 1e-12 * terms)
    Xs, Us = steady_state(P.A, P.B, P.C[0])
    np.testing.assert_allclose(Xs, X, rtol=1e-9, atol=1e-12 * np.max(np.abs(X)))
    assert Us == pytest.approx(U, rel=1e-12)


@pytest.mark.parametrize("model", ["eddy_current", "constant_inductance"])
def test_dc_current_gain(paper_params, model):
    """G_iu(0) = 1/(R'_L + R_vca) (the capacitors carry no DC current)."""
    P = vca_stage(paper_params, model)
    H = freqresp(P, np.array([1e-6]))
    assert H[0, 1, 0].real == pytest.approx(1 / (paper_params.R_L + paper_params.R_vca), rel=1e-6)
    # DC position gain k_m / (k (R_L + R_vca))
    assert H[0, 0, 0].real == pytest.approx(paper_params.k_m / (paper_params.k * (paper_params.R_L + paper_params.R_vca)),
                                            rel=1e-6)


def test_constant_inductance_matches_eddy_at_low_frequency(paper_params):
    """Without eddy currents the VCA inductance is N^2/R_m: both models agree well below the eddy corner."""
    f = np.array([5.0, 20.0])
    He = freqresp(vca_stage(paper_params), f)[:, 1, 0]
    Hc = freqresp(vca_stage(paper_params, "constant_inductance"), f)[:, 1, 0]
    np.testing.assert_allclose(Hc, He, rtol=2e-3)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_lti_conversions_match_scipy_signal(n):
    """ss_zpk, tf_to_ss and bilinear reproduce scipy.signal's ss2zpk, tf2ss and cont2discrete (bilinear).

    They replace scipy.signal on the first command's path (its import takes 2 s); the same algorithms,
    so the results agree to rounding (1e-10 relative on random systems).
    """
    import warnings

    import scipy.signal

    from nanotune.plant.statespace import bilinear, ss_zpk, tf_to_ss

    rng = np.random.default_rng(n)
    A, B, C = rng.normal(size=(n, n)), rng.normal(size=(n, 2)), rng.normal(size=(2, n))
    for D in (rng.normal(size=(2, 2)), np.zeros((2, 2))):  # proper and strictly proper
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            z0, p0, k0 = scipy.signal.ss2zpk(A, B, C[:1], D[:1])
        z, p, k = ss_zpk(A, B, C, D)
        np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(z0), rtol=1e-8)
        np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(p0), rtol=1e-10)
        assert k == pytest.approx(k0, rel=1e-10)
    num, den = rng.normal(size=n), np.r_[2.0, rng.normal(size=n)]
    for got, ref in zip(tf_to_ss(num, den), scipy.signal.tf2ss(num, den), strict=True):
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15)
    sys = tf_to_ss(num, den)
    for got, ref in zip(bilinear(*sys, 1e-3), scipy.signal.cont2discrete(sys, 1e-3, method="bilinear")[:4],
                        strict=True):
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15)


def test_ss_zpk_closed_form():
    """(s + 3) / ((s + 1)(s + 2)) in controllable form: zero -3, poles -1, -2, gain 1."""
    from nanotune.plant.statespace import ss_zpk, tf_to_ss

    z, p, k = ss_zpk(*tf_to_ss([1.0, 3.0], [1.0, 3.0, 2.0]))
    np.testing.assert_allclose(z, [-3.0], rtol=1e-14)
    np.testing.assert_allclose(np.sort(p.real), [-2.0, -1.0], rtol=1e-14)
    assert k == pytest.approx(1.0, rel=1e-14)


def test_ss_zpk_of_a_static_gain():
    from nanotune.plant.statespace import ss_zpk

    z, p, k = ss_zpk(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[0.05]]))
    assert z.size == 0
    assert p.size == 0
    assert k == 0.05
