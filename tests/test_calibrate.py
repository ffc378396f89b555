"""LM warm-up calibration: recovery within the reported standard errors, short records, signals."""

import numpy as np
import pytest

from bench.rng import stream
from ins import attitude as att
from ins import calibrate as cal
from ins import earth

RATE_HZ = 20.0
LAT = np.deg2rad(37.2833)


def _record(seed, c1, c2, tau, sigma, duration):
    t = np.arange(1, int(duration * RATE_HZ) + 1) / RATE_HZ
    e = cal.warmup(t, c1, c2, tau) + stream(seed, "test_calibrate", "noise").normal(
        0, sigma, len(t)
    )
    return t, e


def test_recovers_parameters_within_three_standard_errors():
    # Gyro-like warm-up: 0.5 deg/s rise with tau = 120 s over a 10-minute record, 12-bit-ish noise.
    c1, c2, tau, sigma = np.deg2rad(0.5), np.deg2rad(-0.3), 120.0, np.deg2rad(0.1)
    z = []
    for seed in range(20):
        t, e = _record(seed, c1, c2, tau, sigma, 600.0)
        f = cal.fit_warmup(t, e)
        assert f.resolved and f.n == len(t)
        assert f.rms == pytest.approx(sigma, rel=0.05)
        z.append([(f.c1 - c1) / f.se_c1, (f.c2 - c2) / f.se_c2, (f.tau - tau) / f.se_tau])
    z = np.array(z)
    assert np.all(np.abs(z) < 3.0)
    # The standard errors are honest, not just large: normalised errors have ~unit spread.
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.4


def test_short_record_reports_large_errors_instead_of_failing():
    # 15 s of a tau = 300 s warm-up: only the slope C1/tau is seen.
    t, e = _record(1, np.deg2rad(0.5), 0.0, 300.0, np.deg2rad(0.1), 15.0)
    f = cal.fit_warmup(t, e)
    assert not f.resolved and f.se_tau > f.tau
    assert np.isfinite(f.rms) and f.rms == pytest.approx(np.deg2rad(0.1), rel=0.1)
    comp = cal.fit_axes(t, np.column_stack([e, e, e]), t0=0.0, unresolved="constant")
    assert comp.fits[0].c1 == 0.0 and comp.fits[0].c2 == pytest.approx(e.mean())
    np.testing.assert_allclose(comp.bias([0.0, 1e4])[:, 0], e.mean())
    # No warm-up at all: tau undetermined, C2 still found.
    t, e = _record(2, 0.0, 0.01, 100.0, 1e-3, 60.0)
    f = cal.fit_warmup(t, e)
    assert not f.resolved
    assert abs(f(t).mean() - 0.01) < 3 * 1e-3 / np.sqrt(len(t))
    # A noiseless exact record: recovered to solver precision.
    t = np.arange(1, 2001) / RATE_HZ
    f = cal.fit_warmup(t, cal.warmup(t, 0.02, 0.01, 30.0))
    assert (f.c1, f.c2, f.tau) == pytest.approx((0.02, 0.01, 30.0), rel=1e-7)


def test_a_record_without_warm_up_fits_without_warnings():
    # 15 s of a flat, A/D-quantised bias: the LM steps once tried a ln tau whose exp
    # overflowed, and a RuntimeWarning reached the user's terminal (seen on the bench's
    # seed 78). tau = inf is the model's flat limit: the fit stays unresolved, silently.
    import warnings

    t = np.arange(301) / RATE_HZ
    q = 0.00162213
    e = np.round((0.0098 + 0.0018 * np.random.default_rng(140).standard_normal(t.size)) / q) * q
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f = cal.fit_warmup(t, e)
    assert not f.resolved and np.isfinite(f.rms)
    assert abs(f(t).mean() - e.mean()) < 3 * e.std() / np.sqrt(t.size)


def test_calibrate_static_removes_gravity_and_earth_rate_then_compensates():
    rpy = np.array([0.02, -0.01, 0.7])
    c_bn = att.dcm_from_euler(*rpy).T
    t = np.arange(1, 6001) / RATE_HZ
    rng = stream(4, "test_calibrate", "static")
    gb = np.column_stack([cal.warmup(t, 0.01 * (k + 1), -0.002, 50.0 + 20 * k) for k in range(3)])
    ab = np.column_stack([cal.warmup(t, 0.05, 0.02 * (k - 1), 80.0) for k in range(3)])
    gyro = c_bn @ earth.omega_ie_n(LAT) + gb + rng.normal(0, 1e-3, (len(t), 3))
    accel = -c_bn @ earth.gravity_n(LAT, 50.0) + ab + rng.normal(0, 5e-3, (len(t), 3))
    c = cal.calibrate_static(
        t, gyro, accel, lat=LAT, alt=50.0, roll=rpy[0], pitch=rpy[1], yaw=rpy[2], t0=0.0
    )
    for k in range(3):
        assert abs(c.gyro.fits[k].tau - (50.0 + 20 * k)) < 3 * c.gyro.fits[k].se_tau
        assert abs(c.accel.fits[k].c2 - 0.02 * (k - 1)) < 3 * c.accel.fits[k].se_c2
    g2, a2 = c.apply(t, gyro, accel)
    np.testing.assert_allclose(g2.mean(0), c_bn @ earth.omega_ie_n(LAT), atol=1e-4)
    np.testing.assert_allclose(a2.mean(0), -c_bn @ earth.gravity_n(LAT, 50.0), atol=1e-3)
    assert c.gyro.bias(t).shape == (len(t), 3)
    np.testing.assert_array_equal(c.gyro.apply(t, gyro), c.gyro(t, gyro))


def test_input_checks():
    with pytest.raises(ValueError, match="at least 4"):
        cal.fit_warmup([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        cal.fit_warmup(np.arange(10.0), np.r_[np.nan, np.zeros(9)])
    with pytest.raises(ValueError, match="shape"):
        cal.fit_axes(np.arange(10.0), np.zeros((10, 2)))
