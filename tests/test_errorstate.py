"""The error-state model: F against the nonlinear error dynamics, covariance propagation."""

import numpy as np
import pytest

from ins import attitude, earth, kalman
from ins import errorstate as es
from ins import measurements as ms
from ins import strapdown as sd

# --- an independent, complex-step friendly copy of the nonlinear model -------------------


def _radii(lat):
    w = np.sqrt(1.0 - earth.E2 * np.sin(lat) ** 2)
    return earth.A * (1.0 - earth.E2) / w**3, earth.A / w


def _gravity(lat, h):
    s2 = np.sin(lat) ** 2
    g0 = earth.GE * (1.0 + earth.K_SOMIGLIANA * s2) / np.sqrt(1.0 - earth.E2 * s2)
    return g0 * (
        1.0
        - 2.0 / earth.A * (1.0 + earth.F + earth.M_RATIO - 2.0 * earth.F * s2) * h
        + 3.0 / earth.A**2 * h * h
    )


def _qmul(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def _dcm(q):
    w, x, y, z = q
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def _rates(lat, h, v):
    m, n = _radii(lat)
    wie = earth.RATE * np.array([np.cos(lat), 0.0 * lat, -np.sin(lat)])
    wen = np.array([v[1] / (n + h), -v[0] / (m + h), -v[1] * np.tan(lat) / (n + h)])
    return wie, wen


def _xdot(x, b, f_m, w_m, tau_g, loop=None):
    """Continuous mechanization + bias dynamics; ``loop = (k1, k2, h_ref)``: damped channel."""
    lat, h, v, q = x[0], x[2], x[3:6], x[6:10]
    m, n = _radii(lat)
    wie, wen = _rates(lat, h, v)
    C = _dcm(q)
    f = f_m - b[:3]
    w = w_m - b[3:]
    vdot = C @ f + np.array([0.0, 0.0, 1.0]) * _gravity(lat, h) - np.cross(2 * wie + wen, v)
    hdot = -v[2]
    if loop is not None:
        k1, k2, h_ref = loop
        hdot = hdot - k1 * (h - h_ref)
        vdot = vdot + np.array([0.0, 0.0, k2 * (h - h_ref)])
    qdot = 0.5 * _qmul(q, np.r_[0.0, w]) - 0.5 * _qmul(np.r_[0.0, wie + wen], q)
    xdot = np.r_[v[0] / (m + h), v[1] / ((n + h) * np.cos(lat)), hdot, vdot, qdot]
    return xdot, np.r_[np.zeros(3), -b[3:] / tau_g]


def _error(xh, bh, x, b):
    """Error state of the module docstring (complex-step friendly rotation vector)."""
    m, n = _radii(xh[0])
    dr = [
        (xh[0] - x[0]) * (m + xh[2]),
        (xh[1] - x[1]) * (n + xh[2]) * np.cos(xh[0]),
        -(xh[2] - x[2]),
    ]
    qe = _qmul(x[6:10], xh[6:10] * np.array([1, -1, -1, -1]))
    u = (qe[1:] @ qe[1:]) / qe[0] ** 2
    psi = 2.0 * qe[1:] / qe[0] * (1.0 - u / 3.0 + u * u / 5.0 - u**3 / 7.0)
    return np.r_[dr, xh[3:6] - x[3:6], psi, b - bh]


def _error_rate(xh, bh, dx, f_m, w_m, tau_g, damped=None):
    """d(dx)/dt of the nonlinear model at error dx, by complex step in time."""
    x, b = es.corrected(xh, bh, dx)
    loop = None if damped is None else (damped[0], damped[1], x[2])  # true height = reference
    xhd, bhd = _xdot(xh, bh, f_m, w_m, tau_g, loop)
    xd, bd = _xdot(x, b, f_m, w_m, tau_g)
    eps = 1e-20
    e = _error(xh + 1j * eps * xhd, bh + 1j * eps * bhd, x + 1j * eps * xd, b + 1j * eps * bd)
    return e.imag / eps


STEPS = np.r_[[300.0] * 3, [1e-3] * 3, [1e-4] * 3, [1e-4] * 3, [1e-5] * 3]


def _nominal(seed):
    rng = np.random.default_rng(seed)
    q = attitude.quat_from_euler(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi))
    x = sd.initial_state(
        rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), rng.uniform(-100, 2000), rng.normal(0, 10, 3), q
    )
    bias = np.r_[rng.normal(0, 0.05, 3), rng.normal(0, 0.01, 3)]
    f_m = np.array([0.5, -0.3, -9.8]) + rng.normal(0, 1, 3)
    w_m = rng.normal(0, 0.05, 3)
    tau = rng.uniform(50, 500, 3)
    return x, bias, f_m, w_m, tau


def _fd_F(x, bias, f_m, w_m, tau, damped=None):
    cols = []
    for j in range(15):
        d = np.zeros(15)
        d[j] = STEPS[j]
        cols.append(
            (
                _error_rate(x, bias, d, f_m, w_m, tau, damped)
                - _error_rate(x, bias, -d, f_m, w_m, tau, damped)
            )
            / (2 * STEPS[j])
        )
    return np.array(cols).T


def _assert_blocks_close(F, Ffd, rtol=1e-6):
    for r in range(5):
        for c in range(5):
            a = F[3 * r : 3 * r + 3, 3 * c : 3 * c + 3]
            b = Ffd[3 * r : 3 * r + 3, 3 * c : 3 * c + 3]
            scale = np.abs(b).max()
            if scale < 1e-13:  # a zero block of the model
                assert np.abs(a).max() < 1e-13, (r, c, a)
                continue
            assert np.abs(a - b).max() <= rtol * scale, (r, c, a, b)


@pytest.mark.parametrize("seed", range(3))
def test_F_matches_finite_differences_of_the_nonlinear_error_dynamics(seed):
    x, bias, f_m, w_m, tau = _nominal(seed)
    # The nonlinear error dynamics vanish at zero error.
    assert np.abs(_error_rate(x, bias, np.zeros(15), f_m, w_m, tau)).max() < 1e-14
    F = es.continuous_F(x, f_m - bias[:3], tau)
    _assert_blocks_close(F, _fd_F(x, bias, f_m, w_m, tau))


def test_F_of_the_damped_vertical_channel():
    x, bias, f_m, w_m, tau = _nominal(5)
    k1, k2 = sd.vertical_gains(10.0, lat=x[0], alt=x[2])
    F = es.continuous_F(x, f_m - bias[:3], tau, vertical=1, k1=k1, k2=k2)
    _assert_blocks_close(F, _fd_F(x, bias, f_m, w_m, tau, damped=(k1, k2)))
    # The height error loop: e'' + k1 e' + e / tau^2 = 0.
    assert F[5, 2] == pytest.approx(-1.0 / 10.0**2, rel=1e-6)


def test_gravity_partials_match_the_earth_model():
    for lat, h in [(0.3, 0.0), (-1.1, 3000.0)]:
        glat, gh = es.gravity_partials(lat, h)
        assert glat == pytest.approx(
            float(earth.gravity(lat + 1e-6, h) - earth.gravity(lat - 1e-6, h)) / 2e-6, rel=1e-6
        )
        assert gh == pytest.approx(
            float(earth.gravity(lat, h + 1.0) - earth.gravity(lat, h - 1.0)) / 2.0, rel=1e-8
        )


def test_correction_inverts_the_error_definition():
    x, bias, *_ = _nominal(1)
    dx = np.r_[
        3.0, -2.0, 1.5, 0.1, -0.2, 0.05, 0.01, -0.02, 0.03, 1e-3, 2e-3, -1e-3, 1e-4, -2e-4, 3e-4
    ]
    xt, bt = es.corrected(x, bias, dx)
    assert np.allclose(es.error_between(x, bias, xt, bt), dx, rtol=1e-9, atol=1e-12)


def test_error_between_a_series_is_each_epochs_error():
    x, bias, *_ = _nominal(1)
    rng = np.random.default_rng(4)
    dxs = rng.normal(size=(6, 15)) * np.r_[3.0 * np.ones(3), 0.2 * np.ones(3), 0.05 * np.ones(3),
                                           1e-3 * np.ones(3), 1e-4 * np.ones(3)]  # fmt: skip
    truths = [es.corrected(x, bias, d) for d in dxs]
    xt = np.array([t[0] for t in truths])
    bt = np.array([t[1] for t in truths])
    got = es.error_between(np.tile(x, (6, 1)), np.tile(bias, (6, 1)), xt, bt)
    assert got.shape == (6, 15)
    for k in range(6):
        assert np.array_equal(got[k], es.error_between(x, bias, xt[k], bt[k]))
    assert np.allclose(got, dxs, rtol=1e-9, atol=1e-12)


def test_sparse_propagation_equals_the_dense_product():
    x, bias, f_m, w_m, tau = _nominal(2)
    rng = np.random.default_rng(0)
    A = rng.normal(size=(15, 15))
    P = A @ A.T
    F = es.continuous_F(x, f_m - bias[:3], tau)
    dt = 0.05
    C = attitude.dcm_from_quat(x[6:10])
    q_a, q_g, q_ba, var_bg = np.full(3, 1e-4), np.full(3, 1e-6), np.full(3, 1e-9), np.full(3, 1e-6)
    phi = np.eye(15) + F * dt
    phi[12:, 12:] = np.diag(np.exp(-dt / tau))
    # The pattern covers every non-zero of Phi.
    mask = np.zeros((15, 15), bool)
    for i, (a, b, c, d) in enumerate(es._PATTERN):
        mask[i, a:b] = True
        mask[i, c:d] = True
    assert not np.any(phi[~mask])
    G = np.zeros((15, 12))
    G[3:6, 0:3] = C
    G[6:9, 3:6] = -C
    G[9:12, 6:9] = np.eye(3)
    Qc = np.diag(np.r_[q_a, q_g, q_ba, np.zeros(3)])
    qd = G @ Qc @ G.T * dt
    qd[12:, 12:] = np.diag(var_bg * (1 - np.exp(-2 * dt / tau)))
    _, expected = kalman.predict(np.zeros(15), P, phi, qd)
    P2 = P.copy()
    es.propagate_covariance(
        P2, F.copy(), C, dt, q_a, q_g, q_ba, tau, var_bg, es._PATTERN, np.empty((15, 15))
    )
    assert np.allclose(P2, expected, rtol=1e-12, atol=1e-12)
    assert np.array_equal(P2, P2.T)


# --- Schmidt consider parameters --------------------------------------------------------------


def _spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_schmidt_update_without_consider_block_is_the_joseph_update(m):
    rng = np.random.default_rng(m)
    P = _spd(rng, 15) * 1e-3
    H, y, R = rng.normal(size=(m, 15)), rng.normal(size=m), _spd(rng, m) * 1e-2
    dx1, P1, S1 = np.zeros(15), P.copy(), np.empty((m, m))
    nis1 = kalman.joseph_update_inplace(dx1, P1, y, H, R, S1)
    nc = es.N_CONSIDER
    dx2, P2, S2, pxc = np.zeros(15), P.copy(), np.empty((m, m)), np.zeros((15, nc))
    dc, est = np.zeros(nc), np.zeros(nc)
    nis2 = es.schmidt_update(
        dx2, dc, P2, pxc, np.eye(nc), y, H, np.zeros((m, nc)), R, S2, np.ones(15), est,
        np.zeros((15, m)),
    )
    assert nis2 == pytest.approx(nis1, rel=1e-10)
    assert np.allclose(dx2, dx1, rtol=1e-9, atol=1e-14)
    assert np.allclose(P2, P1, rtol=1e-9, atol=1e-14)
    assert not pxc.any()


@pytest.mark.parametrize("m", [1, 2, 3])
def test_schmidt_update_with_noise_correlated_to_the_state_is_the_augmented_update(m):
    # Oracle: the measurement noise v as states of their own, cov(x, v) = cxv, measured
    # exactly (y = H x + v): S = H P H^T + H cxv + cxv^T H^T + R, K = (P H^T + cxv) S^-1.
    rng = np.random.default_rng(40 + m)
    Pa = _spd(rng, 15 + m) * 1e-3
    P, cxv, R = Pa[:15, :15].copy(), Pa[:15, 15:].copy(), Pa[15:, 15:].copy()
    H, y = rng.normal(size=(m, 15)), rng.normal(size=m)
    Ha = np.hstack([H, np.eye(m)])
    S = Ha @ Pa @ Ha.T
    K = Pa @ Ha.T @ np.linalg.inv(S)
    Pa_new = Pa - K @ S @ K.T
    nc = es.N_CONSIDER
    dx, dc, S_out, pxc = np.zeros(15), np.zeros(nc), np.empty((m, m)), np.zeros((15, nc))
    nis = es.schmidt_update(
        dx, dc, P, pxc, np.eye(nc), y, H, np.zeros((m, nc)), R, S_out, np.ones(15),
        np.zeros(nc), cxv,
    )  # fmt: skip
    assert nis == pytest.approx(float(y @ np.linalg.solve(S, y)), rel=1e-9)
    assert np.allclose(S_out, S, rtol=1e-10)
    assert np.allclose(dx, (K @ y)[:15], rtol=1e-9, atol=1e-15)
    assert np.allclose(P, Pa_new[:15, :15], rtol=1e-8, atol=1e-15)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("estimated", [(), (3,), (3, 10, 11)])
def test_schmidt_update_is_the_augmented_update_with_the_gains_masked(m, estimated):
    # Consider parameters (none estimated) keep their estimates and covariance; estimated
    # ones take the augmented gain. Pcc is then a full matrix (estimates correlate them).
    rng = np.random.default_rng(10 + m + 7 * len(estimated))
    nc = es.N_CONSIDER
    Pa = _spd(rng, 15 + nc) * 1e-3
    if not estimated:  # nothing updates the parameters: they stay independent
        Pa[15:, 15:] = np.diag(np.diag(Pa)[15:])
    P, pxc, Pcc = Pa[:15, :15].copy(), Pa[:15, 15:].copy(), Pa[15:, 15:].copy()
    H, hc = rng.normal(size=(m, 15)), rng.normal(size=(m, nc))
    y, R = rng.normal(size=m), _spd(rng, m) * 1e-2
    keep = np.ones(15)
    keep[8] = 0.0
    est = np.zeros(nc)
    est[list(estimated)] = 1.0
    # Oracle: the full augmented gain, the rows of the masked state and of the parameters
    # not estimated zeroed, in the Joseph form (valid for any gain).
    Ha = np.hstack([H, hc])
    S = Ha @ Pa @ Ha.T + R
    K = Pa @ Ha.T @ np.linalg.inv(S)
    K[15:][est == 0.0] = 0.0
    K[8] = 0.0
    A = np.eye(15 + nc) - K @ Ha
    Pa_new = A @ Pa @ A.T + K @ R @ K.T
    dx, dc, S_out = np.zeros(15), np.zeros(nc), np.empty((m, m))
    nis = es.schmidt_update(dx, dc, P, pxc, Pcc, y, H, hc, R, S_out, keep, est, np.zeros((15, m)))
    assert nis == pytest.approx(float(y @ np.linalg.solve(S, y)), rel=1e-9)
    assert np.allclose(S_out, S, rtol=1e-10)
    assert np.allclose(dx, (K @ y)[:15], rtol=1e-9, atol=1e-15)
    assert np.allclose(dc, (K @ y)[15:], rtol=1e-9, atol=1e-15)
    assert np.allclose(P, Pa_new[:15, :15], rtol=1e-8, atol=1e-15)
    assert np.allclose(pxc, Pa_new[:15, 15:], rtol=1e-8, atol=1e-15)
    assert np.allclose(Pcc, Pa_new[15:, 15:], rtol=1e-8, atol=1e-15)
    if not estimated:
        assert np.array_equal(Pcc, Pa[15:, 15:]) and not dc.any()


@pytest.mark.parametrize("rows", [[0], [1, 2], [0, 1, 2]])
def test_lever_consider_columns_are_the_derivative_of_the_lever_term(rows):
    # The measured rate carries dw_i = s_i w_i + m_ij w_j; the prediction moves by
    # (dw x l). Central differences of the measurement model in each parameter.
    x, bias, _, w_m, _ = _nominal(4)
    C = attitude.dcm_from_quat(x[6:10])
    lever = np.array([-1.1, 0.2, 0.6])
    rows = np.array(rows)
    k, nc = rows.size, es.N_CONSIDER
    w = w_m - bias[3:] + np.array([0.1, -0.2, 0.6])  # a turn
    z, sig = np.zeros(k), np.full(k, 0.01)

    def predict(dw):
        y, H, R = np.empty(k), np.empty((k, 15)), np.empty((k, k))
        ms.body_velocity_model(x, C, bias, w + bias[3:] + dw, lever, rows, z, sig, y, H, R)
        return y, H

    _, H = predict(np.zeros(3))
    hc = np.zeros((k, nc))
    es.lever_consider_columns(H, w, hc)
    pairs = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
    h = 1e-4
    for c in range(nc):
        S = np.zeros((3, 3))
        if 1 <= c <= 3:
            S[c - 1, c - 1] = 1.0
        elif 4 <= c <= 9:
            S[pairs[c - 4]] = 1.0
        fd = (predict(h * S @ w)[0] - predict(-h * S @ w)[0]) / (2 * h)
        assert np.allclose(hc[:, c], fd, rtol=1e-6, atol=1e-12), c
    assert np.any(hc[:, 1:10])


def _assert_augmented_propagation(Pa, phi, G, P, pxc, Pcc):
    """``P``, ``pxc`` (and the unchanged ``Pcc``) are the blocks of ``Phi_a Pa Phi_a^T``.

    ``Pa`` (15 + nc, 15 + nc) the augmented covariance before the step, ``Phi_a = [[phi,
    G], [0, I]]`` (constant parameters).
    """
    nc = Pa.shape[0] - 15
    Phi_a = np.block([[phi, G], [np.zeros((nc, 15)), np.eye(nc)]])
    expected = Phi_a @ Pa @ Phi_a.T
    assert np.allclose(P, expected[:15, :15], rtol=1e-10, atol=1e-16)
    assert np.allclose(pxc, expected[:15, 15:], rtol=1e-10, atol=1e-16)
    np.testing.assert_array_equal(Pcc, Pa[15:, 15:])


def test_consider_propagation_is_the_augmented_propagation():
    x, bias, f_m, w_m, tau = _nominal(3)
    rng = np.random.default_rng(3)
    nc = es.N_CONSIDER
    dt = 0.05
    C = attitude.dcm_from_quat(x[6:10])
    F = es.continuous_F(x, f_m - bias[:3], tau)
    phi = np.eye(15) + F * dt
    phi[12:, 12:] = np.diag(np.exp(-dt / tau))
    Pa = _spd(rng, 15 + nc) * 1e-4  # Pcc full: estimated parameters correlate
    Pcc = Pa[15:, 15:].copy()
    w, fd = rng.normal(0, 0.3, 3), rng.normal(0, 1.0, 3)
    # Independent G: psi' = -C dw, dv' = C df, dw_i = s_i w_i + m_ij w_j (same for df).
    pairs = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
    G = np.zeros((15, nc))
    for i in range(3):
        G[6:9, 1 + i] = -C[:, i] * w[i] * dt
        G[3:6, 10 + i] = C[:, i] * fd[i] * dt
    for q, (i, j) in enumerate(pairs):
        G[6:9, 4 + q] = -C[:, i] * w[j] * dt
        G[3:6, 13 + q] = C[:, i] * fd[j] * dt
    P = phi @ Pa[:15, :15] @ phi.T  # what propagate_covariance leaves (no Qd here)
    pxc = Pa[:15, 15:].copy()
    es.consider_propagate(P, phi.copy(), pxc, Pcc, C, w, fd, dt, es._PATTERN, np.empty((15, nc)))
    _assert_augmented_propagation(Pa, phi, G, P, pxc, Pcc)


def test_a_gyro_scale_factor_error_grows_the_heading_sigma_with_the_turned_angle():
    # A level IMU turning at a constant 0.3 rad/s for 60 s with a 1 % z scale-factor error
    # and (almost) no noise: the heading sigma is 1 % of the turned angle, 0.18 rad.
    from ins.imu_model import ImuErrorModel

    z3 = (0.0, 0.0, 0.0)
    model = ImuErrorModel(
        (1e-9,) * 3, z3, z3, (300.0,) * 3, (1e-9,) * 3, z3, z3, (300.0,) * 3,
        gyro_scale_factor_ppm=(0.0, 0.0, 1e4),
    )  # fmt: skip
    noise = es.FilterNoise.from_error_model(model, floor=(1e-9, 1e-9))
    x0, g = _level_start()
    n, dt, rate = 1200, 0.05, 0.3
    t = np.arange(1, n + 1) * dt
    gyro = np.tile([0.0, 0.0, rate], (n, 1))
    accel = np.tile([0.0, 0.0, -g], (n, 1))
    flt = es.ErrorStateFilter(x0, np.diag(np.full(15, 1e-12)), noise, t0=0.0, vertical="hold")
    out = flt.run(t, gyro, accel, es.Schedule(n))
    assert out.sigma[-1, 8] == pytest.approx(0.01 * rate * n * dt, rel=0.02)
    assert out.sigma[-1, 6] < 1e-3 and out.sigma[-1, 7] < 1e-3


def _level_start(v_n=(0.0, 0.0, 0.0)):
    """A level IMU heading north at 0.6 rad, 0.2 rad, 10 m with velocity ``v_n``; its g."""
    x0 = sd.initial_state(0.6, 0.2, 10.0, list(v_n), [1.0, 0.0, 0.0, 0.0])
    return x0, float(earth.gravity(0.6, 10.0))


def _quiet_noise(accel_density=1e-9):
    """Filter noise of an IMU with next to no errors (white accelerometer noise as given)."""
    from ins.imu_model import ImuErrorModel

    z3 = (0.0, 0.0, 0.0)
    model = ImuErrorModel(
        (1e-9,) * 3, z3, z3, (300.0,) * 3, (accel_density,) * 3, z3, z3, (300.0,) * 3
    )
    return es.FilterNoise.from_error_model(model, floor=(1e-9, 1e-9))


def test_a_rest_offset_change_adds_its_variance_to_the_bias():
    noise = _quiet_noise()
    x0, g = _level_start()
    n = 10
    t = np.arange(1, n + 1) * 0.05
    var = np.array([1e-5, 2e-5, 3e-5, 1e-8, 2e-8, 3e-8])
    change = np.zeros(n, bool)
    change[4] = True
    sigmas = []
    for sched in (es.Schedule(n), es.Schedule(n, rest_change=change, rest_var=var)):
        flt = es.ErrorStateFilter(x0, np.diag(np.full(15, 1e-12)), noise, t0=0.0)
        out = flt.run(t, np.zeros((n, 3)), np.tile([0.0, 0.0, -g], (n, 1)), sched)
        sigmas.append(out.sigma[:, 9:15] ** 2)
    np.testing.assert_allclose(sigmas[1][:4], sigmas[0][:4], rtol=1e-12)
    np.testing.assert_allclose(sigmas[1][4] - sigmas[0][4], var, rtol=1e-9)
    # then it stays (accelerometer: random constant) or decays (gyro: Gauss-Markov, 300 s)
    np.testing.assert_allclose(sigmas[1][4:, :3] - sigmas[0][4:, :3], np.tile(var[:3], (6, 1)))
    decay = np.exp(-2 * 0.05 * np.arange(6) / 300.0)[:, None]
    np.testing.assert_allclose(sigmas[1][4:, 3:] - sigmas[0][4:, 3:], decay * var[3:], rtol=1e-6)


def test_a_standstills_accelerometer_noise_replaces_the_models_in_the_propagation():
    # A level car at rest, no updates, next to no gyro noise and a tiny P: the velocity
    # variance grows by q_a dt per step, by the schedule's still_q_a where that is set and
    # smaller than the filter's own (a larger one is not taken).
    noise = _quiet_noise(accel_density=2e-3)
    x0, g = _level_start()
    n, dt = 40, 0.05
    t = np.arange(1, n + 1) * dt
    q_a = noise.q_a
    still_q = np.zeros((n, 3))
    still_q[10:30] = q_a / 4.0  # samples 10-29: a quarter of the model's
    still_q[10:30, 2] = 4.0 * q_a[2]  # down: larger than the model's, not taken
    growth = []
    for q in (np.zeros((n, 3)), still_q):
        flt = es.ErrorStateFilter(x0, np.diag(np.full(15, 1e-14)), noise, t0=0.0, vertical="free")
        f_b = np.tile([0.0, 0.0, -g], (n, 1))
        out = flt.run(t, np.zeros((n, 3)), f_b, es.Schedule(n, still_q_a=q))
        growth.append(np.diff(out.sigma[:, 3:6] ** 2, axis=0))  # row j: the step to sample j+1
    np.testing.assert_allclose(growth[0][5:35], np.tile(q_a * dt, (30, 1)), rtol=1e-4)
    expect = np.tile(q_a * dt, (n - 1, 1))
    expect[9:29, :2] /= 4.0
    np.testing.assert_allclose(growth[1][5:35], expect[5:35], rtol=1e-4)  # free vertical: 1e-5


@pytest.mark.parametrize("speed", [0.0, 2.0, 4.0])
def test_nhc_sigma_grows_with_the_forward_speed(speed):
    # A level car driving straight at a constant speed, next to no noise and a tiny P: the
    # NHC's innovation sigma is its R, nhc_sigma + nhc_sigma_speed |v_x| per row.
    noise = _quiet_noise()
    x0, g = _level_start([speed, 0.0, 0.0])
    n = 20
    t = np.arange(1, n + 1) * 0.05
    sched = es.Schedule(
        n, nhc_flag=np.ones(n, bool), nhc_sigma=(0.01, 0.005), nhc_sigma_speed=(0.002, 0.006)
    )
    flt = es.ErrorStateFilter(x0, np.diag(np.full(15, 1e-14)), noise, t0=0.0, vertical="free")
    out = flt.run(t, np.zeros((n, 3)), np.tile([0.0, 0.0, -g], (n, 1)), sched)
    np.testing.assert_allclose(out.upd_sigma[:, 0], 0.01 + 0.002 * speed, rtol=1e-3)
    np.testing.assert_allclose(out.upd_sigma[:, 1], 0.005 + 0.006 * speed, rtol=1e-3)


def test_propagation_carries_the_heading_mode_and_gains_no_heading_information():
    # A car on a constant circle (4 m/s, 0.3 rad/s) with next to no noise. A yaw rotation
    # of the whole solution, N = (dv = e_D x v^, psi = -e_D), is unobservable: the
    # information along it, N^T P^-1 N (dr marginalised), must not grow in propagation
    # (Phi N_k = N_k+1). Only the Earth and transport rates may add a trace (measured 9e-6
    # per step). With F_vpsi from C_nb f_b at the step's start, it grew 2.2e-4 per step:
    # a 20 Hz interval turns the car by 0.86 deg here.
    noise = _quiet_noise()
    u, rate, n, dt = 4.0, 0.3, 400, 0.05
    x0, g = _level_start([u, 0.0, 0.0])
    t = np.arange(1, n + 1) * dt
    gyro = np.tile([0.0, 0.0, rate], (n, 1))
    accel = np.tile([0.0, u * rate, -g], (n, 1))
    P0 = np.diag(np.r_[np.full(3, 1e-4), np.full(3, 1e-6), 1e-8, 1e-8, 4e-4, np.full(6, 1e-12)])
    flt = es.ErrorStateFilter(x0, P0, noise, t0=0.0, vertical="hold")
    out = flt.run(t, gyro, accel, es.Schedule(n), record_cov=True)
    e_d = np.array([0.0, 0.0, 1.0])
    info = np.empty(n)
    for k in range(n):
        N = np.r_[np.cross(e_d, out.x[k, 3:6]), -e_d, np.zeros(6)]
        info[k] = N @ np.linalg.solve(out.P[k][3:, 3:], N)
    assert np.max(info[1:] / info[:-1]) < 1.0 + 3e-5
    assert info[-1] / info[0] < 1.002  # 400 steps, nearly a full turn


# --- heading-frame reset ---------------------------------------------------------------------


def test_reset_frame_is_the_congruence_with_the_reset_jacobian():
    rng = np.random.default_rng(7)
    nc = es.N_CONSIDER
    Pa = _spd(rng, 15 + nc) * 1e-3
    P, pxc = Pa[:15, :15].copy(), Pa[:15, 15:].copy()
    dmove = rng.normal(size=6)
    G = np.eye(15)
    e_d = np.array([0.0, 0.0, 1.0])
    G[0:3, 8] = np.cross(dmove[0:3], e_d)  # dr <- dr + (d_r x e_D) psi_D
    G[3:6, 8] = np.cross(dmove[3:6], e_d)  # dv <- dv + (d_v x e_D) psi_D
    P1, pxc1 = P.copy(), pxc.copy()
    es.reset_frame(P1, pxc1, np.r_[-dmove, np.zeros(9)])  # the correction dx moves by -dx
    assert np.allclose(P1, G @ P @ G.T, rtol=1e-12, atol=1e-15)
    assert np.allclose(pxc1, G @ pxc, rtol=1e-12, atol=1e-15)


def test_reset_frame_keeps_a_rotated_velocity_error_rotation_consistent():
    # A pure heading error psi_D of a rotated estimate (v^ = exp(-[psi x]) v) has
    # dv = [v x] psi; after the estimate moves to v + d, the same heading error means
    # dv = [(v + d) x] psi: the reset maps the covariance of the first into the second.
    v, d, s = np.array([3.0, 1.0, 0.0]), np.array([-0.4, 0.2, 0.0]), 0.1
    J = np.zeros(15)
    J[8] = 1.0
    J[3:6] = np.cross(v, [0.0, 0.0, 1.0])
    P = np.outer(J, J) * s**2
    es.reset_frame(P, np.zeros((15, es.N_CONSIDER)), np.r_[np.zeros(3), -d, np.zeros(9)])
    J2 = J.copy()
    J2[3:6] = np.cross(v + d, [0.0, 0.0, 1.0])
    assert np.allclose(P, np.outer(J2, J2) * s**2, atol=1e-15)


def _turning_run(schedule_of, n=40):
    """A car on a 4 m/s, 0.3 rad/s circle with a loose P0; ``schedule_of(n)`` its updates."""
    from ins.imu_model import ImuErrorModel

    z3 = (0.0, 0.0, 0.0)
    model = ImuErrorModel(
        (2e-3,) * 3, z3, z3, (300.0,) * 3, (1e-4,) * 3, z3, z3, (300.0,) * 3,
        gyro_scale_factor_ppm=(0.0, 0.0, 1e4),
    )  # fmt: skip
    noise = es.FilterNoise.from_error_model(model)
    speed, rate = 4.0, 0.3
    x0, g = _level_start([speed, 0.0, 0.0])
    t = np.arange(1, n + 1) * 0.05
    gyro = np.tile([0.0, 0.0, rate], (n, 1))
    accel = np.tile([0.0, speed * rate, -g], (n, 1))
    P0 = np.diag(np.r_[np.full(3, 1.0), np.full(3, 0.1), np.full(3, 0.05),
                       np.full(3, 0.01), np.full(3, 1e-3)] ** 2)  # fmt: skip
    flt = es.ErrorStateFilter(x0, P0, noise, t0=0.0, vertical="free")
    return flt.run(t, gyro, accel, schedule_of(n))


def _every_update(n, without=None):
    """NHC, odometer, GNSS, ZUPT and ZARU updates at samples 10-30, biased measurements."""
    flags = {name: np.zeros(n, bool) for name in ("nhc", "odo", "gnss", "vel", "zaru")}
    at = {"nhc": (10, 21), "odo": (14, 25), "gnss": (18,), "vel": (28,), "zaru": (30,)}
    for name, ks in at.items():
        flags[name][list(ks)] = True
    if without is not None:
        flags[without[0]][without[1]] = False
    lla = np.tile([0.6 + 2.0 / 6.4e6, 0.2, 11.0], (n, 1))
    return es.Schedule(
        n,
        nhc_flag=flags["nhc"], nhc_z=np.tile([0.05, -0.02], (n, 1)), nhc_sigma=(0.02, 0.02),
        nhc_lever=(-1.0, 0.0, 0.5),
        odo_flag=flags["odo"], odo_z=np.full(n, 4.1), odo_sigma=np.full(n, 0.03),
        gnss_flag=flags["gnss"], gnss_lla=lla, gnss_sigma=np.full((n, 3), 1.0),
        vel_flag=flags["vel"], vel_z=np.zeros((n, 3)), vel_sigma=np.full((n, 3), 0.01),
        zaru_flag=flags["zaru"], zaru_sigma=(1e-3, 1e-3, 1e-3),
    )  # fmt: skip


@pytest.mark.parametrize(
    "name, k", [("nhc", 10), ("nhc", 21), ("odo", 14), ("gnss", 18), ("vel", 28), ("zaru", 30)]
)
def test_the_logged_change_is_what_the_update_did_to_the_estimate(name, k):
    # Oracle: the same run without that one update. After sample k the two estimates differ
    # by exactly the change the update logged (its only update at that sample).
    full = _turning_run(_every_update)
    less = _turning_run(lambda n: _every_update(n, without=(name, k)))
    row = int(np.flatnonzero(full.upd_t == full.t[k])[0])
    assert np.sum(full.upd_t == full.t[k]) == 1
    change = full.upd_change[row]
    assert np.all(np.abs(change) > 0) or name in ("vel", "zaru")
    diff = es.error_between(full.x[k], full.bias[k], less.x[k], less.bias[k])
    diff[6:] *= -1.0  # error_between: psi = rotvec(q_less q_full^-1), db = b_less - b_full
    # (positions: latitude and longitude resolve 1e-9 m in double precision)
    np.testing.assert_allclose(change[:3], diff[:3], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(change[3:], diff[3:], rtol=1e-6, atol=1e-14)
    # ZUPT and ZARU never turn the heading: their yaw gain is masked at a standstill.
    if name in ("vel", "zaru"):
        assert change[8] == 0.0 and np.any(change[:6] != 0.0)


def test_a_rejected_update_logs_no_change():
    import dataclasses

    out = _turning_run(
        lambda n: dataclasses.replace(_every_update(n), gate=(np.inf, 1e-6, 1e-6, 1e-6))
    )
    assert np.all(out.upd_nis < 0)
    assert not np.any(out.upd_change)


def _error_matrix(c, first):
    """Return E of the consider layout (ins.consider.N_CONSIDER) from ``c`` (19,).

    Scale factors on the diagonal at ``first`` .. ``first + 2``, misalignments m_ij at
    ``first + 3`` .. for the pairs (0,1), (0,2), (1,0), (1,2), (2,0), (2,1).
    """
    E = np.diag(c[first : first + 3])
    for p, (i, j) in enumerate([(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]):
        E[i, j] = c[first + 3 + p]
    return E


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_compensation_undoes_the_estimated_sensor_errors_to_first_order(seed):
    # A sensor reading (I + E) u + b: the compensated rate and force are (I - E)(reading
    # - b), within |E|^2 |u| of the true u, and exactly (I - E)(reading - b).
    rng = np.random.default_rng(seed)
    c = np.r_[0.0, rng.normal(0.0, 1e-2, 18)]
    Eg, Ea = _error_matrix(c, 1), _error_matrix(c, 10)
    bias = rng.normal(0.0, 0.05, 6)
    omega = rng.normal(0.0, 0.5, 3)
    w = np.empty(3)
    es.compensate_rate((np.eye(3) + Eg) @ omega + bias[3:], bias, c, w)
    np.testing.assert_allclose(w, (np.eye(3) - Eg) @ ((np.eye(3) + Eg) @ omega), rtol=1e-12)
    assert np.linalg.norm(w - omega) <= 2 * np.linalg.norm(Eg, 2) ** 2 * np.linalg.norm(omega)
    # The accelerometer: E acts on the dynamic force fd (gravity's rest reading excluded).
    fd = rng.normal(0.0, 2.0, 3)
    g_rest = np.array([0.0, 0.0, -9.8])
    f = g_rest + (np.eye(3) + Ea) @ fd
    out = f.copy()
    es.compensate_force(f - g_rest, c, out)
    bound = 2 * np.linalg.norm(Ea, 2) ** 2 * np.linalg.norm(fd)
    assert np.linalg.norm(out - (g_rest + fd)) <= bound
    np.testing.assert_allclose(out, f - Ea @ (f - g_rest), rtol=1e-12)


def test_rest_offset_propagation_is_the_augmented_propagation():
    # At a standstill the samples carry the A/D's rest offsets (consider.REST_OFF): d dv/dt
    # += C e_a, d psi/dt -= C e_g. After consider_propagate, the pass is Phi_a P_a Phi_a^T
    # of the augmented covariance with Phi_a = [[I, G], [0, I]], G their columns.
    from ins.consider import REST_OFF

    x, _, _, _, _ = _nominal(2)
    rng = np.random.default_rng(4)
    nc = es.N_CONSIDER
    dt = 0.05
    C = attitude.dcm_from_quat(x[6:10])
    Pa = _spd(rng, 15 + nc) * 1e-4
    G = np.zeros((15, nc))
    for i in range(3):
        G[3:6, REST_OFF + i] = C[:, i] * dt
        G[6:9, REST_OFF + 3 + i] = -C[:, i] * dt
    P, pxc, Pcc = Pa[:15, :15].copy(), Pa[:15, 15:].copy(), Pa[15:, 15:].copy()
    es._rest_offset_propagate(P, pxc, Pcc, C, dt, np.empty((6, 6)), np.empty((6, nc)))
    _assert_augmented_propagation(Pa, np.eye(15), G, P, pxc, Pcc)


def test_rest_offsets_act_only_while_the_car_stands():
    # A level IMU, next to no noise and a tiny P. The log starts at the alignment's
    # standstill, whose offsets the levelling took into the bias: leaving it (sample 4)
    # adds their variance to the bias, as one change of it. At a later standstill (samples
    # 10-19) fresh offsets of variance var act on the samples: the velocity variance grows
    # by var (m dt)^2 after m steps, the attitude's by var_g (m dt)^2; once the car moves
    # again (sample 20) they stop acting, and what they did stays.
    noise = _quiet_noise()
    x0, g = _level_start()
    n, dt = 30, 0.05
    t = np.arange(1, n + 1) * dt
    var = np.array([1e-5, 2e-5, 3e-5, 1e-8, 2e-8, 3e-8])
    out = []
    for changes in ((4,), (4, 10, 20)):
        change = np.zeros(n, bool)
        change[list(changes)] = True
        flt = es.ErrorStateFilter(x0, np.diag(np.full(15, 1e-14)), noise, t0=0.0, vertical="hold")
        sched = es.Schedule(n, rest_change=change, rest_var=var)
        run = flt.run(t, np.zeros((n, 3)), np.tile([0.0, 0.0, -g], (n, 1)), sched)
        out.append((run.sigma**2, run.c_sigma**2))
    (s_one, _), (s_stop, c_sig) = out
    from ins.consider import REST_OFF

    np.testing.assert_allclose(c_sig[REST_OFF : REST_OFF + 6], var)  # the stop's fresh ones
    np.testing.assert_allclose(s_stop[:11], s_one[:11], rtol=1e-9, atol=1e-20)
    m = np.arange(1, 11)[:, None]
    dv = s_stop[11:21, 3:5] - s_one[11:21, 3:5]  # horizontal velocity (the vertical is held)
    np.testing.assert_allclose(dv, var[:2] * (m * dt) ** 2, rtol=0.02)
    dpsi = s_stop[11:21, 6:9] - s_one[11:21, 6:9]
    np.testing.assert_allclose(dpsi, var[3:] * (m * dt) ** 2, rtol=0.02)
    # moving again: no more growth from them
    still = np.tile(dpsi[-1], (9, 1))
    np.testing.assert_allclose(s_stop[21:, 6:9] - s_one[21:, 6:9], still, rtol=0.02)


def test_reference_height_propagation_is_the_augmented_propagation():
    # The damped loop pulls the height to its reference: d dr_D/dt = dv_D - k1 (dr_D - c),
    # d dv_D/dt = ... - k2 (dr_D - c), with c the reference's error (consider.VREF). Its
    # pass is Phi_a P_a Phi_a^T with Phi_a = [[I, G], [0, I]], G's column c: k1 dt in the
    # down-position row, k2 dt in the down-velocity row.
    from ins.consider import VREF

    rng = np.random.default_rng(5)
    nc = es.N_CONSIDER
    dt, k1, k2 = 0.05, 0.14, 0.01
    Pa = _spd(rng, 15 + nc) * 1e-4  # Pcc full: estimated parameters correlate
    G = np.zeros((15, nc))
    G[2, VREF], G[5, VREF] = k1 * dt, k2 * dt
    P, pxc, Pcc = Pa[:15, :15].copy(), Pa[:15, 15:].copy(), Pa[15:, 15:].copy()
    es._reference_height_propagate(
        P, pxc, Pcc, k1 * dt, k2 * dt, np.empty((2, 1)), np.empty((2, nc))
    )
    _assert_augmented_propagation(Pa, np.eye(15), G, P, pxc, Pcc)


@pytest.mark.parametrize(
    "h_ref, h_ref_sigma, expected",
    [(None, None, 1e-4), (None, 0.0, 0.0), (None, 0.02, 4e-4), (10.5, None, 0.0)],
)
def test_a_damped_channel_ends_at_its_reference_error(h_ref, h_ref_sigma, expected):
    # A standing IMU without errors, the start height off by 1 cm (1 sigma). The damped
    # loop pulls the height to its reference and, after ten time constants, holds it there:
    # the height error is then the reference's. By default the reference is the start's
    # height, so the error stays the start's (variance 1e-4 throughout, a fixed point of
    # the loop: dr_D = c, dv_D = 0; the model taking the reference as exact had 1e-4 decay
    # to nothing in this case); an exact reference takes it to zero; an independent
    # one of 2 cm, to its 4e-4; a reference elsewhere, given without a sigma, is exact.
    noise = _quiet_noise()
    x0, g = _level_start()
    n, dt = 3000, 0.05  # 150 s: the loop's 10 s time constant fifteen times over
    t = np.arange(1, n + 1) * dt
    P0 = np.diag(np.full(15, 1e-14))
    P0[2, 2] = 1e-4
    flt = es.ErrorStateFilter(
        x0, P0, noise, t0=0.0, vertical="damped", h_ref=h_ref, h_ref_sigma=h_ref_sigma
    )
    out = flt.run(t, np.zeros((n, 3)), np.tile([0.0, 0.0, -g], (n, 1)), es.Schedule(n))
    var_h = out.sigma[:, 2] ** 2
    assert abs(var_h[-1] - expected) <= 1e-3 * max(expected, 1e-4)
    if expected == 1e-4:  # the fixed point: the height's variance never moves
        np.testing.assert_allclose(var_h, 1e-4, rtol=1e-3)  # the quiet noise's growth
        assert np.all(out.sigma[:, 5] < 1e-4)  # (the old model: 4.6e-4 m/s at its peak)
    else:  # the loop's transient: the start error is damped, the reference's taken up
        assert var_h.min() < min(expected, 1e-4) or expected == 0.0


def test_a_negative_reference_height_sigma_is_refused():
    noise = _quiet_noise()
    x0, _ = _level_start()
    with pytest.raises(ValueError, match="h_ref_sigma = -1"):
        es.ErrorStateFilter(
            x0, np.eye(15) * 1e-6, noise, t0=0.0, vertical="damped", h_ref_sigma=-1.0
        )


def test_the_reference_height_alone_propagates_as_the_whole_consider_block():
    # Without other consider parameters the filter carries the reference height's column
    # alone (errorstate.filter_loop, vref); with a negligible gyro scale factor it takes
    # the whole block's path. A turning, accelerating log: the two must agree.
    import dataclasses

    noise = _quiet_noise(accel_density=1e-3)
    x0, g = _level_start([1.0, 0.5, 0.0])
    n, dt = 400, 0.05
    t = np.arange(1, n + 1) * dt
    gyro = np.tile([0.01, -0.02, 0.2], (n, 1))
    accel = np.tile([0.3, 0.1, -g], (n, 1))
    P0 = np.diag(np.r_[np.full(6, 1e-2), np.full(3, 1e-4), np.full(3, 1e-4), np.full(3, 1e-6)])
    s = es.Schedule(n, vel_flag=(np.arange(n) % 40 == 39), vel_sigma=np.full((n, 3), 0.05))
    out = []
    for nz in (noise, dataclasses.replace(noise, sf_g=np.full(3, 1e-30))):
        flt = es.ErrorStateFilter(x0, P0, nz, t0=0.0, vertical="damped")
        out.append(flt.run(t, gyro, accel, s, record_cov=True))
    np.testing.assert_allclose(out[0].P, out[1].P, rtol=1e-9, atol=1e-18)
    np.testing.assert_array_equal(out[0].x, out[1].x)
    assert out[0].sigma[-1, 2] > 0.5 * np.sqrt(P0[2, 2])  # the reference's error is held
