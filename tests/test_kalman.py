import numpy as np
import pytest
import scipy.linalg

from ins import kalman


def _random_model(rng, n=5, m=3):
    F = rng.normal(size=(n, n)) * 0.5
    G = rng.normal(size=(n, m))
    A = rng.normal(size=(m, m))
    Q = A @ A.T + 0.1 * np.eye(m)
    return F, G, Q


def _spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + 0.5 * np.eye(n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_van_loan_matches_expm_and_the_qd_integral(seed):
    rng = np.random.default_rng(seed)
    F, G, Q = _random_model(rng)
    dt = 0.3
    phi, qd = kalman.van_loan(F, G, Q, dt)
    assert np.allclose(phi, scipy.linalg.expm(F * dt), rtol=1e-12, atol=1e-12)
    # Independent oracle: the integral by Gauss-Legendre quadrature of expm(F s) GQG^T expm(F s)^T.
    s, w = np.polynomial.legendre.leggauss(20)
    s = 0.5 * dt * (s + 1.0)
    w = 0.5 * dt * w
    M = G @ Q @ G.T
    ex = [scipy.linalg.expm(F * si) for si in s]
    integral = sum(wi * e @ M @ e.T for e, wi in zip(ex, w, strict=True))
    assert np.allclose(qd, integral, rtol=1e-10, atol=1e-12)
    assert np.array_equal(qd, qd.T)
    # Qd satisfies the Lyapunov identity F Qd + Qd F^T = Phi M Phi^T - M.
    assert np.allclose(F @ qd + qd @ F.T, phi @ M @ phi.T - M, atol=1e-10)


def test_series_converges_to_van_loan_with_the_documented_order():
    rng = np.random.default_rng(3)
    F, G, Q = _random_model(rng)
    dt = 0.01
    phi, qd = kalman.van_loan(F, G, Q, dt)
    errs = []
    for order in (1, 2, 3):
        p, q = kalman.discretize_series(F, G, Q, dt, order=order)
        errs.append(np.abs(p - phi).max())
        # The truncation error of order k is O(dt^(k+1)).
        assert np.abs(p - phi).max() < 2.0 * np.abs(F).max() ** (order + 1) * dt ** (order + 1)
        assert np.abs(q - qd).max() < 50.0 * dt ** (order + 1)
    assert errs[0] > errs[1] > errs[2]
    with pytest.raises(ValueError, match="order"):
        kalman.discretize_series(F, G, Q, dt, order=0)


@pytest.mark.parametrize("seed", range(4))
def test_joseph_update_equals_the_standard_form(seed):
    rng = np.random.default_rng(seed)
    n, m = 6, 1 + seed % 3
    P = _spd(rng, n)
    R = _spd(rng, m)
    H = rng.normal(size=(m, n))
    x = rng.normal(size=n)
    z = rng.normal(size=m)
    res = kalman.update(x, P, z, H, R)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    y = z - H @ x
    assert np.allclose(res.innovation, y)
    assert np.allclose(res.S, S)
    assert np.allclose(res.x, x + K @ y)
    assert np.allclose(res.P, (np.eye(n) - K @ H) @ P, rtol=1e-9, atol=1e-11)
    assert np.array_equal(res.P, res.P.T)
    assert res.nis == pytest.approx(float(y @ np.linalg.solve(S, y)))
    # The numba kernel gives the same numbers.
    dx = x.copy()
    P2 = P.copy()
    S2 = np.empty((m, m))
    nis = kalman.joseph_update_inplace(dx, P2, y.copy(), H, R, S2)
    assert nis == pytest.approx(res.nis, rel=1e-10)
    assert np.allclose(dx, res.x, rtol=1e-10)
    assert np.allclose(P2, res.P, rtol=1e-9, atol=1e-12)
    assert np.array_equal(P2, P2.T)
    assert np.allclose(S2, S)


def test_joseph_kernel_refuses_a_non_spd_innovation_covariance():
    P = np.eye(3)
    H = np.zeros((1, 3))
    R = np.array([[-1.0]])
    dx = np.zeros(3)
    assert kalman.joseph_update_inplace(dx, P, np.array([1.0]), H, R, np.empty((1, 1))) == -1.0
    assert np.array_equal(P, np.eye(3))
    with pytest.raises(ValueError, match="positive definite"):
        kalman.update(np.zeros(3), P, [1.0], H, R)


def test_predict_keeps_p_symmetric():
    rng = np.random.default_rng(7)
    F, G, Q = _random_model(rng)
    phi, qd = kalman.van_loan(F, G, Q, 0.1)
    P = _spd(rng, 5)
    x, P2 = kalman.predict(np.ones(5), P, phi, qd)
    assert np.array_equal(P2, P2.T)
    assert np.allclose(x, phi @ np.ones(5))
    assert np.allclose(P2, phi @ P @ phi.T + qd)


def test_normalised_squares_of_a_batch_are_each_epochs_and_chi_square():
    rng = np.random.default_rng(23)
    k, shape = 4, (5, 3)
    L = rng.normal(size=shape + (k, k))
    P = L @ np.swapaxes(L, -1, -2) + 0.05 * np.eye(k)
    e = rng.normal(size=shape + (k,))
    got = kalman.normalised_squares(e, P)
    assert got.shape == shape
    for i in np.ndindex(*shape):
        cho = scipy.linalg.cho_factor(P[i])
        assert got[i] == pytest.approx(e[i] @ scipy.linalg.cho_solve(cho, e[i]), rel=1e-10)
    # errors drawn from N(0, P) give chi-square(k): mean k, variance 2k
    n = 20000
    C = np.linalg.cholesky(P[0, 0])
    draws = rng.normal(size=(n, k)) @ C.T
    d = kalman.normalised_squares(draws, np.broadcast_to(P[0, 0], (n, k, k)))
    assert d.mean() == pytest.approx(k, abs=4 * np.sqrt(2 * k / n))
    assert d.var() == pytest.approx(2 * k, rel=0.1)
    # one innovation: the NIS that update() reports
    H, R = rng.normal(size=(2, k)), np.diag([0.3, 0.2])
    out = kalman.update(np.zeros(k), P[0, 0], [0.4, -0.7], H, R)
    assert kalman.normalised_squares(out.innovation, out.S) == pytest.approx(out.nis, rel=1e-10)


def test_normalised_squares_refuses_mismatched_shapes():
    with pytest.raises(ValueError, match=r"e \(3,\) and P \(2, 2\)"):
        kalman.normalised_squares(np.zeros(3), np.eye(2))
