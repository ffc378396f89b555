import numpy as np
import pytest

from bench import odometer as od

DT = 0.002
R = 0.30


def _wheels(v, seconds=30.0):
    t = np.arange(int(seconds / DT) + 1) * DT
    theta = np.cumsum(np.r_[0.0, v(t[1:]) * DT]) / R
    return t, np.column_stack([theta] * 4)


def test_speed_is_measured_within_quantisation():
    cfg = od.OdometerConfig(radius_error_rel=0.0)
    t, ang = _wheels(lambda t: 3.0 + np.sin(0.5 * t), 60.0)
    out = od.odometer_samples(t, ang, R, cfg, seed=3)
    assert np.allclose(out.t, np.arange(1, out.t.size + 1) / 20.0)
    k = np.round(out.t / DT).astype(int)
    true_mean = (ang[k, 0] - ang[k - 25, 0]) * R / 0.05
    err = out.speed - true_mean
    lsb = 2 * np.pi * R / (cfg.ticks_per_rev * 0.05)
    assert np.abs(err).max() <= lsb + 1e-9
    # Quantisation noise of the two-wheel mean: its predicted sigma within 25 %.
    assert np.std(err) == pytest.approx(od.speed_sigma(cfg, R, 0.0), rel=0.25)
    # Differences of one cumulative count: the distance error stays below one tick.
    assert abs(np.sum(out.speed) * 0.05 - ang[-1, 0] * R) < 2 * np.pi * R / cfg.ticks_per_rev


def test_radius_error_is_a_seeded_scale_factor():
    cfg = od.OdometerConfig(radius_error_rel=0.01)
    t, ang = _wheels(lambda t: 2.0 + np.sin(0.3 * t))
    a = od.odometer_samples(t, ang, R, cfg, seed=7)
    b = od.odometer_samples(t, ang, R, cfg, seed=7)
    c = od.odometer_samples(t, ang, R, cfg, seed=8)
    assert np.array_equal(a.speed, b.speed) and not np.array_equal(a.speed, c.speed)
    true_mean = np.interp(a.t - 0.025, t, 2.0 + np.sin(0.3 * t))
    ratio = np.sum(a.speed) / np.sum(true_mean)
    assert ratio - 1 == pytest.approx(np.mean(a.radius_error), abs=2e-4)
    assert np.all(a.sigma >= od.speed_sigma(cfg, R, 0.0))


def test_bad_input_is_named():
    t, ang = _wheels(lambda t: np.ones_like(t), 1.0)
    with pytest.raises(ValueError, match="wheels"):
        od.odometer_samples(t, ang, R, od.OdometerConfig(wheels=("XX",)), 0)
    with pytest.raises(ValueError, match="wheel_angle"):
        od.odometer_samples(t, ang[:, :3], R, od.OdometerConfig(), 0)


def test_sigma_is_the_white_part_and_the_scale_error_is_separate():
    cfg = od.OdometerConfig(radius_error_rel=0.005)
    s = od.speed_sigma(cfg, R, np.array([0.0, 1.0, -4.0]))
    # quantisation, and the rolling radius's fluctuation per m/s; not the scale error
    np.testing.assert_allclose(s, np.hypot(s[0], od.SIGMA_PER_SPEED * np.array([0, 1, 4])))
    # Two wheels with independent radius errors: the mean's scale error is e / sqrt(2).
    assert od.scale_sigma(cfg) == pytest.approx(0.005 / np.sqrt(2))
    t, ang = _wheels(lambda t: 2.0 + 0.0 * t, 5.0)
    truth = type("T", (), {"t": t, "wheel_angle": ang})()
    assert od.emit(truth, 1, cfg).scale_sigma == pytest.approx(od.scale_sigma(cfg))


def test_equivalent_white_sigma_of_a_first_order_process():
    # AR(1) x_k = a x_{k-1} + e: low-frequency density s^2 (1 + a) / (1 - a) dt.
    rng = np.random.default_rng(2)
    a, n = 0.8, 400_000
    from scipy.signal import lfilter

    x = lfilter([1.0], [1.0, -a], rng.normal(size=n))
    s = np.std(x)
    assert od.equivalent_white_sigma(x, 0.05, max_lag_s=50.0) == pytest.approx(
        s * np.sqrt((1 + a) / (1 - a)), rel=0.05
    )
    w = rng.normal(size=n)
    assert od.equivalent_white_sigma(w, 0.05) == pytest.approx(np.std(w), rel=0.02)


def test_constraint_stats_fit_the_lateral_slip_per_omega_z_v_x():
    from types import SimpleNamespace

    from ins import attitude

    # A level car at 3 m/s turning at a slowly varying rate whose rear contact slides
    # sideways by slip * omega_z * v_x: the fit gives slip back, and nothing remains.
    dt, n, slip = 0.002, 50_000, -0.011
    t = np.arange(n) * dt
    wz = 0.4 * np.sin(2 * np.pi * t / 20.0)
    yaw = np.cumsum(wz) * dt
    lever = np.array(od.REAR_CONTACT_LEVER_B)
    v_b = np.column_stack([np.full(n, 3.0), slip * wz * 3.0 - wz * lever[0], np.zeros(n)])
    q = attitude.quat_from_euler(0 * yaw, 0 * yaw, yaw)
    C = attitude.dcm_from_quat(q)
    truth = SimpleNamespace(
        dt=dt, q_nb=q, v_n=np.einsum("nij,nj->ni", C, v_b),
        omega_nb_b=np.column_stack([0 * wz, 0 * wz, wz]),
    )  # fmt: skip
    stats = od.constraint_stats(truth, lever_b=tuple(lever))
    assert stats["nhc_slip_s"] == pytest.approx(slip, rel=1e-6)
    assert stats["nhc_lateral_after_slip_rms_m_s"] < 1e-9
    assert stats["nhc_lateral_rms_m_s"] > 5e-3


def test_slip_fit_recovers_the_slip_per_forward_acceleration():
    from types import SimpleNamespace

    # A straight run with speed changes; the wheels turn slip * a faster than the car.
    slip = 0.0035
    t = np.arange(int(40 / DT) + 1) * DT
    v = 2.0 + 1.5 * np.sin(2 * np.pi * t / 10.0)
    a = np.gradient(v, DT)
    x = np.cumsum(np.r_[0.0, v[1:] * DT])
    w = v + slip * a
    n = t.size
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    truth = SimpleNamespace(dt=DT, q_nb=q, v_n=np.column_stack([v, 0 * v, 0 * v]),
                            omega_nb_b=np.zeros((n, 3)))  # fmt: skip
    cfg = od.OdometerConfig(ticks_per_rev=100_000, radius_error_rel=0.0)
    # The fit's reference is the speed's piecewise-linear path through the states (the
    # IMU's): wheels that follow it read the slip alone; wheels that advance with each
    # step's new speed, as MuJoCo's positions do, read half a step of a_x more.
    for theta, expected in ((np.r_[0.0, np.cumsum(0.5 * (w[1:] + w[:-1]) * DT)] / R, slip),
                            (np.r_[0.0, np.cumsum(w[1:] * DT)] / R, slip + DT / 2)):  # fmt: skip
        s = od.odometer_samples(t, np.column_stack([theta] * 4), R, cfg, seed=1)
        fit = od.slip_fit(s.t, s.speed, truth)
        assert fit["slip_s"] == pytest.approx(expected, rel=0.02)
        assert abs(fit["scale_error"]) < 1e-3 and fit["rms_m_s"] < 2e-3
    assert DT / 2 > 0.1 * slip  # the two differ by more than the tolerance
    assert x[-1] > 60  # the run covers ground


def test_each_reading_rounds_the_distance_by_the_tick_sigma():
    # The speeds are differences of one rounded distance: counted up, they miss the true
    # distance by the last reading's rounding less the first's (a constant), tick_sigma
    # about their mean, and neighbouring speed errors share one rounding (lag-1 -1/2).
    cfg = od.OdometerConfig(radius_error_rel=0.0)
    t, ang = _wheels(lambda t: 3.0 + np.sin(0.5 * t), 120.0)
    # the rear wheels turn apart (a car's turns), so their roundings are independent
    ang[:, 3] *= 1.0 + 0.02 * np.sin(0.1 * t)
    out = od.odometer_samples(t, ang, R, cfg, seed=5)
    ang = np.column_stack([ang[:, 2:].mean(axis=1)] * 4)  # the averaged wheel
    k = np.round(out.t / DT).astype(int)
    missed = np.cumsum(out.speed) * 0.05 - (ang[k, 0] - ang[k[0] - 25, 0]) * R
    sig = od.tick_sigma(cfg, R)
    assert sig == pytest.approx(2 * np.pi * R / cfg.ticks_per_rev / np.sqrt(24.0))
    assert np.std(missed) == pytest.approx(sig, rel=0.1)
    err = out.speed - (ang[k, 0] - ang[k - 25, 0]) * R / 0.05
    assert np.corrcoef(err[1:], err[:-1])[0, 1] == pytest.approx(-0.5, abs=0.05)
    # the speed's white sigma is the same rounding, seen in one speed
    assert od.speed_sigma(cfg, R, 0.0) == pytest.approx(np.sqrt(2.0) * sig / 0.05)
    truth = type("T", (), {"t": t, "wheel_angle": ang})()
    assert od.emit(truth, 1, cfg).tick_sigma_m == pytest.approx(sig)
