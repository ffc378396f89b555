import numpy as np
import pytest

from ins import attitude
from ins import errorstate as es
from ins import measurements as ms
from ins import strapdown as sd

STEPS = np.r_[[300.0] * 3, [1e-3] * 3, [1e-5] * 3, [1e-4] * 3, [1e-6] * 3]


def _nominal(seed):
    rng = np.random.default_rng(seed)
    q = attitude.quat_from_euler(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi))
    x = sd.initial_state(
        rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), rng.uniform(-100, 2000), rng.normal(0, 5, 3), q
    )
    bias = np.r_[rng.normal(0, 0.05, 3), rng.normal(0, 0.01, 3)]
    return x, bias, rng.normal(0, 0.3, 3)


MEASUREMENTS = [
    ms.Velocity(0.02),
    ms.Zaru(1e-3),
    ms.Nhc(0.05, lever_b=(-1.2, 0.1, 0.4)),
    ms.Odometer(sigma=0.05, lever_b=(-1.2, 0.0, 0.4)),
    ms.Position(sigma=(2.0, 2.0, 4.0), lever_b=(0.8, -0.6, -2.5)),
]


def _five_point(residual, steps):
    """Jacobian (m, 15) of ``residual(dx)`` by five-point central differences, step per state."""
    cols = []
    for j in range(15):
        d = np.zeros(15)
        d[j] = steps[j]
        r = [residual(k * d) for k in (-2, -1, 1, 2)]
        cols.append((r[0] - 8 * r[1] + 8 * r[2] - r[3]) / (12 * steps[j]))
    return np.column_stack(cols)


def _residual(meas, x, bias, w, dx, z):
    xt, bt = es.corrected(x, bias, dx)
    h_hat, h_true = meas.h(x, bias, w), meas.h(xt, bt, w)
    if isinstance(meas, ms.Position):
        return ms.position_residual_ned(x, h_hat, h_true)
    return h_hat - h_true


@pytest.mark.parametrize("meas", MEASUREMENTS, ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("seed", range(2))
def test_H_matches_finite_differences_of_the_nonlinear_model(meas, seed):
    x, bias, w = _nominal(seed)
    z = meas.h(x, bias, w) + 0.01  # an arbitrary measured value
    y, H, R = meas.evaluate(x, bias, w, z)
    if isinstance(meas, ms.Position):
        assert np.allclose(
            y, ms.position_residual_ned(x, meas.h(x, bias, w), z), rtol=1e-9, atol=1e-6
        )
    elif isinstance(meas, ms.Zaru):
        assert np.allclose(y, meas.h(x, bias, w) - w, rtol=1e-12, atol=1e-15)
    else:
        assert np.allclose(y, meas.h(x, bias, w) - z, rtol=1e-12, atol=1e-15)
    # Five-point central differences; lla positions carry ~1e-9 m of rounding, so the
    # position fix gets larger attitude steps.
    steps = STEPS.copy()
    if isinstance(meas, ms.Position):
        steps[6:9] = 1e-3
    Hfd = _five_point(lambda dx: _residual(meas, x, bias, w, dx, z), steps)
    for c in range(5):
        a, b = H[:, 3 * c : 3 * c + 3], Hfd[:, 3 * c : 3 * c + 3]
        scale = np.abs(b).max()
        if scale < 1e-12:
            assert np.abs(a).max() < 1e-12, (c, a)
        else:
            assert np.abs(a - b).max() <= 1e-6 * scale, (c, a, b)
    assert np.allclose(np.diag(R), np.broadcast_to(np.asarray(meas.sigma, float) ** 2, (len(y),)))


def test_zupt_is_the_papers_velocity_measurement():
    x, bias, w = _nominal(0)
    y, H, R = ms.Velocity(0.01).evaluate(x, bias, w)
    assert np.array_equal(H[:, 3:6], np.eye(3)) and np.count_nonzero(H) == 3
    assert np.array_equal(y, x[3:6])


@pytest.mark.parametrize("seed", range(3))
def test_zupt_H_is_the_jacobian_of_the_velocity_in_the_estimates_heading(seed):
    # The zupt aid's ZUPT: h = R_D(-psi_D) v_n, the true velocity turned by the heading
    # error (zero at a standstill, like v_n). Its H is that model's Jacobian, and it leaves
    # the filter's heading mode N (dv = e_D x v^, psi = -e_D; ins.errorstate) unobserved.
    x, bias, w = _nominal(seed)
    y, H, R = ms.Zupt(0.01).evaluate(x, bias, w)
    assert np.array_equal(y, x[3:6])

    def residual(dx):
        xt, _ = es.corrected(x, bias, dx)
        a = -dx[8]
        turn = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0, 0, 1]])
        return x[3:6] - turn @ xt[3:6]

    Hfd = _five_point(residual, STEPS)
    assert np.abs(H - Hfd).max() <= 1e-6 * np.abs(Hfd).max()
    e_d = np.array([0.0, 0.0, 1.0])
    N = np.r_[np.cross(e_d, [1.0, 2.0, 0.0]), np.cross(e_d, x[3:6]), -e_d, np.zeros(6)]
    assert np.abs(H @ N).max() < 1e-12
    _, H_paper, _ = ms.Velocity(0.01).evaluate(x, bias, w)
    assert np.abs(H_paper @ N).max() > 1.0  # [0 I 0] sees the heading mode
    x0 = x.copy()
    x0[3:6] = 0.0  # at a standstill's own velocity the two are the same
    H_still = ms.Zupt(0.01).evaluate(x0, bias, w)[1]
    assert np.array_equal(H_still, ms.Velocity(0.01).evaluate(x0, bias, w)[1])


def test_bad_lever_arm_is_named():
    with pytest.raises(ValueError, match="lever_b"):
        ms.Position(lever_b=(1.0, 2.0)).evaluate(*_nominal(0), z=(0.0, 0.0, 0.0))


def test_lever_arm_gyro_noise_is_the_covariance_of_omega_cross_l():
    lever = np.array([-1.0, 0.2, 0.5])
    sg = np.array([2e-3, 3e-3, 4e-3])
    rng = np.random.default_rng(5)
    dw = rng.normal(size=(200_000, 3)) * sg
    v = np.cross(dw, lever)
    for rows in (np.array([1, 2]), np.array([0])):
        R = np.zeros((rows.size, rows.size))
        ms.add_lever_gyro_noise(R, rows, lever, sg)
        # Analytic: d(w x l) = -[l x] dw; and the sample covariance as a check of the sign.
        S = -attitude.skew(lever)[rows]
        assert np.allclose(R, S @ np.diag(sg**2) @ S.T, rtol=1e-12)
        emp = np.cov(v[:, rows].T).reshape(R.shape)
        assert np.allclose(R, emp, rtol=0.02, atol=0.02 * R.max())


def _hessian_from_kernel(meas, x):
    """The kernel's M (k, 15, 15) of every row, read back through ``tr(M P) / 2`` with
    ``P = (e_a e_b^T + e_b e_a^T) / 2`` for every pair of states."""
    M = np.zeros((len(meas.rows), 15, 15))
    for a in range(15):
        for b in range(a + 1):
            P = np.zeros((15, 15))
            P[a, b] += 0.5
            P[b, a] += 0.5
            dy, _ = meas.second_order(x, P, var_w=0.0)
            M[:, a, b] = M[:, b, a] = -2.0 * dy
    return M


@pytest.mark.parametrize("meas", MEASUREMENTS[2:4], ids=("Nhc", "Odometer"))
@pytest.mark.parametrize("seed", range(2))
def test_body_velocity_second_order_is_the_hessian_of_the_nonlinear_model(meas, seed):
    # y = H dx + dx^T M dx / 2 + O(3) for the exact model (es.corrected: C_true =
    # exp([psi x]) C, v_true = v - dv): the kernel's M against second central differences
    # of it over all 15 states (only the dv, psi block is nonzero).
    x, bias, w = _nominal(seed)
    z = meas.h(x, bias, w)
    steps = np.r_[[1.0] * 3, [1e-3] * 3, [1e-3] * 3, [1e-4] * 3, [1e-4] * 3]
    Mfd_rows = np.zeros((len(meas.rows), 15, 15))  # every row from one residual per point
    for a in range(15):
        for b in range(15):
            ea, eb = np.eye(15)[a] * steps[a], np.eye(15)[b] * steps[b]
            f = [_residual(meas, x, bias, w, sa * ea + sb * eb, z)
                 for sa, sb in ((1, 1), (1, -1), (-1, 1), (-1, -1))]  # fmt: skip
            Mfd_rows[:, a, b] = (f[0] - f[1] - f[2] + f[3]) / (4 * steps[a] * steps[b])
    for r, (M, Mfd) in enumerate(zip(_hessian_from_kernel(meas, x), Mfd_rows, strict=True)):
        scale = np.abs(Mfd).max()
        assert scale > 1.0  # a speed of metres per second: the heading's curvature
        assert np.abs(M - Mfd).max() <= 1e-5 * scale, (r, np.abs(M - Mfd).max())
        outside = np.ones((15, 15), bool)
        outside[3:9, 3:9] = False
        assert not M[outside].any()


def test_second_order_mean_and_variance_are_those_of_the_exact_model():
    # Independent oracle: draw dx ~ N(0, P) for a car at 3 m/s with a 30 mrad heading sigma
    # and the lateral velocity error the NHC ties to it, and evaluate the exact model
    # batchwise with scipy's Rotation. The kernel's mean tr(M P) / 2 and covariance
    # tr(M_r P M_s P) / 2 are those of y - H dx (to the third order, a few per cent).
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    q = attitude.quat_from_euler(0.02, -0.03, 1.1)
    C = attitude.dcm_from_quat(q)
    v_n = C @ np.array([3.0, 0.05, 0.01])
    x = sd.initial_state(0.6, 0.2, 50.0, v_n, q)
    P = np.diag(np.r_[[1.0] * 3, [0.02**2] * 3, 0.002**2, 0.002**2, 0.03**2, [1e-4] * 6])
    lat = C @ np.array([0.0, 1.0, 0.0])  # dv = -v psi_z along the body's right (+ noise)
    P[3:6, 3:6] += 9.0 * 0.03**2 * np.outer(lat, lat)
    P[3:6, 8] = P[8, 3:6] = -3.0 * 0.03**2 * lat
    meas = ms.BodyVelocity((0, 1, 2), 0.05, (0.0, 0.0, 0.0))
    dy, dR = meas.second_order(x, P)
    _, H, _ = meas.evaluate(x, np.zeros(6), np.zeros(3))
    dx = rng.multivariate_normal(np.zeros(15), P, size=200_000)
    C_true = Rotation.from_rotvec(dx[:, 6:9]).as_matrix() @ C
    v_true = v_n - dx[:, 3:6]
    y = (C.T @ v_n)[None, :] - np.einsum("nji,nj->ni", C_true, v_true)
    rest = y - dx @ H.T
    assert np.abs(rest.mean(0) + dy).max() <= 0.03 * np.abs(dy).max()
    assert abs(rest[:, 0].mean() + dy[0]) <= 0.03 * abs(dy[0])  # forward: -v sigma^2 / 2
    assert dy[0] == pytest.approx(0.5 * 3.0 * 0.03**2, rel=0.05)
    assert np.allclose(np.cov(rest.T), dR, rtol=0.08, atol=0.03 * dR[0, 0])


@pytest.mark.parametrize("share, mixed", [(1.0, False), (0.5, False), (0.0, False), (0.5, True)])
def test_the_arc_mean_is_that_of_a_velocity_turned_with_the_heading(share, mixed):
    # Independent oracle (scipy's Rotation): a car at 3 m/s with a 30 mrad heading sigma
    # whose velocity the INS turned by `share` of the heading error (mixed: all of one part
    # of it, `share` of its variance, none of the rest), as the first acceleration turns it
    # with the start's heading error. The body velocity's mean innovation, over the draws,
    # against the kernel's prediction from the additive error's covariance (the filter's
    # P): with the arc, exact for every share; the tangent's mean (`mean`) only where the
    # velocity is not turned at all. Turned in full, the body velocity is exact, and the
    # tangent's mean is that of an attitude turned alone with the sign reversed.
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(11)
    q = attitude.quat_from_euler(0.02, -0.03, 1.1)
    C = attitude.dcm_from_quat(q)
    v_n = C @ np.array([3.0, 0.0, 0.0])
    x = sd.initial_state(0.6, 0.2, 50.0, v_n, q)
    n, sig = 400_000, 0.03
    psi = np.zeros((n, 3))
    psi[:, :2] = rng.normal(0.0, 0.002, (n, 2))  # the tilt, which the velocity does not share
    if mixed:
        shared = rng.normal(0.0, sig * np.sqrt(share), n)
        psi[:, 2] = shared + rng.normal(0.0, sig * np.sqrt(1.0 - share), n)
    else:
        shared = share * rng.normal(0.0, sig, n)
        psi[:, 2] = shared / share if share else rng.normal(0.0, sig, n)
    turn = np.zeros((n, 3))
    turn[:, 2] = shared
    v_true = Rotation.from_rotvec(turn).apply(v_n)
    C_true = Rotation.from_rotvec(psi).as_matrix() @ C
    y = (C.T @ v_n)[None, :] - np.einsum("nji,nj->ni", C_true, v_true)  # predicted - true
    P = np.diag(np.r_[[1.0] * 3, [0.0] * 3, [0.0] * 3, [1e-4] * 6])
    P[3:9, 3:9] = np.cov(np.c_[v_n - v_true, psi].T)  # the additive error's covariance
    meas = ms.BodyVelocity((0, 1, 2), 0.05, (0.0, 0.0, 0.0))
    dy_arc, _ = meas.second_order(x, P, var_w=0.0, arc_w=1.0)
    dy_mean, _ = meas.second_order(x, P, var_w=0.0)
    left = 1.0 - share if mixed else (1.0 - share) ** 2  # E[(psi - phi)^2] / sigma^2
    expected = 0.5 * 3.0 * left * sig**2
    assert y[:, 0].mean() == pytest.approx(expected, abs=2e-5)  # the draws: v (psi - phi)^2 / 2
    assert abs(y[:, 0].mean() + dy_arc[0]) <= 2e-5 + 0.03 * expected
    se = y.std(0) / np.sqrt(n)  # across and down: first order, zero mean, wide spread
    assert np.all(np.abs(y.mean(0) + dy_arc)[1:] <= 4.0 * se[1:])
    if share == 0.0:
        assert np.allclose(dy_mean, dy_arc)  # nothing turned: no arc
    if share == 1.0:
        assert dy_mean[0] == pytest.approx(0.5 * 3.0 * sig**2, rel=0.05)  # the turned-off sign
        assert abs(dy_arc[0]) < 0.03 * abs(dy_mean[0])


def test_velocity_second_order_covariance_is_that_of_the_exact_rotation():
    # Where the body velocity is held, v_true = exp([psi x]) v^ (C_true = exp([psi x]) C).
    # Independent oracle: draw psi ~ N(0, P_psi), turn v^ with scipy's Rotation, take the
    # linear part -psi x v^ out of v^ - v_true: the rest's covariance is the kernel's.
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(11)
    v = np.array([2.0, -1.5, 0.3])
    L = np.array([[0.02, 0.0, 0.0], [0.01, 0.03, 0.0], [-0.02, 0.01, 0.1]])
    P_psi = L @ L.T  # correlated tilt and heading errors
    psi = rng.multivariate_normal(np.zeros(3), P_psi, size=400_000)
    q = v - Rotation.from_rotvec(psi).apply(v) + np.cross(psi, v)
    Q = ms.velocity_second_order_covariance(v, P_psi)
    np.testing.assert_allclose(Q, Q.T)
    assert np.all(np.linalg.eigvalsh(Q) >= -1e-15)
    assert np.abs(np.cov(q.T) - Q).max() <= 0.03 * np.abs(Q).max()
    # a heading error alone: v^2 sigma^4 / 2 along the track, nothing across it or down
    s2 = 0.1**2
    Q = ms.velocity_second_order_covariance([3.0, 4.0, 0.0], np.diag([0.0, 0.0, s2]))
    a = np.array([0.6, 0.8, 0.0])
    np.testing.assert_allclose(Q, 25.0 * s2**2 / 2 * np.outer(a, a), atol=1e-15)
    assert np.abs(ms.velocity_second_order_covariance(np.zeros(3), P_psi)).max() == 0.0


def test_velocity_second_order_covariance_over_a_series_is_the_kernels_at_each_epoch():
    # The numpy form (a whole series, leading axes broadcast) against the filter's numba
    # kernel, one epoch at a time.
    rng = np.random.default_rng(5)
    v = rng.normal(scale=3.0, size=(4, 6, 3))
    L = rng.normal(scale=0.05, size=(4, 6, 3, 3))
    P = L @ np.swapaxes(L, -1, -2)
    Q = ms.velocity_second_order_covariance(v, P)
    assert Q.shape == (4, 6, 3, 3)
    for i in np.ndindex(4, 6):
        out = np.empty((3, 3))
        ms.velocity_second_order_cov(v[i], P[i], 1.0, out)
        np.testing.assert_allclose(Q[i], out, rtol=1e-12, atol=1e-18)
    # one covariance for every velocity broadcasts
    np.testing.assert_allclose(ms.velocity_second_order_covariance(v[0], P[0, 0])[2],
                               ms.velocity_second_order_covariance(v[0, 2], P[0, 0]))
    with pytest.raises(ValueError, match="expected"):
        ms.velocity_second_order_covariance(np.zeros(2), np.eye(3))
