"""Coarse alignment: exact on ideal data, consistent sigmas on noisy data, honest refusal."""

import numpy as np
import pytest

from bench.rng import stream
from ins import align, earth
from ins import attitude as att
from ins.imu_model import ImuErrorModel

LAT = np.deg2rad(37.2833)
ALT = 50.0
RATE_HZ = 20.0


def _model(gyro_bias_dph, arw_deg_rth, accel_bias_mg, vrw_ug_rthz):
    t3 = lambda v: (v, v, v)  # noqa: E731
    return ImuErrorModel(
        gyro_noise_density_rad_s_rthz=t3(arw_deg_rth * earth.DEG_TO_RAD / 60.0),
        gyro_bias_turn_on_rad_s=t3(gyro_bias_dph * earth.DPH_TO_RPS),
        gyro_bias_drift_rad_s=t3(0.0),
        gyro_bias_corr_time_s=t3(100.0),
        accel_noise_density_m_s2_rthz=t3(vrw_ug_rthz * 1e-6 * earth.G0),
        accel_bias_turn_on_m_s2=t3(accel_bias_mg * earth.MG_TO_MPS2),
        accel_bias_drift_m_s2=t3(0.0),
        accel_bias_corr_time_s=t3(100.0),
    )


TACTICAL = _model(1.0, 0.1, 1.0, 50.0)  # 1 deg/h, 0.1 deg/rt-h, 1 mg, 50 ug/rt-Hz
PAPER = _model(0.3 * 3600, 1.0, 10.0, 500.0)  # gyro bias 0.3 deg/s (SGN1-100-20 class)


def _ideal(rpy, n=300):
    c_bn = att.dcm_from_euler(*rpy).T
    w = c_bn @ earth.omega_ie_n(LAT)
    f = -c_bn @ earth.gravity_n(LAT, ALT)
    return np.tile(w, (n, 1)), np.tile(f, (n, 1))


def _noisy(rpy, em, n, seed):
    g, f = _ideal(rpy, n)
    rng = stream(seed, "test_align", "imu")
    sg = np.asarray(em.gyro_noise_density_rad_s_rthz) * np.sqrt(RATE_HZ)
    sa = np.asarray(em.accel_noise_density_m_s2_rthz) * np.sqrt(RATE_HZ)
    g = g + rng.normal(0, em.gyro_bias_turn_on_rad_s, 3) + rng.normal(0, 1, (n, 3)) * sg
    f = f + rng.normal(0, em.accel_bias_turn_on_m_s2, 3) + rng.normal(0, 1, (n, 3)) * sa
    return g, f


def test_level_signs():
    # Nose up 10 deg: x reads +g sin(10 deg); right wing down 5 deg: y reads -g sin(5) cos(10).
    g = 9.8
    r, p = np.deg2rad(5.0), np.deg2rad(10.0)
    f = g * np.array([np.sin(p), -np.sin(r) * np.cos(p), -np.cos(r) * np.cos(p)])
    assert align.level(f) == pytest.approx((r, p), abs=1e-15)


def test_ideal_static_record_is_exact_in_every_quadrant():
    rng = stream(1, "test_align", "rpy")
    for _ in range(40):
        rpy = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-np.pi, np.pi)])
        g, f = _ideal(rpy)
        a = align.coarse_align(g, f, LAT, error_model=TACTICAL, rate_hz=RATE_HZ, alt=ALT)
        assert abs(a.roll - rpy[0]) < 1e-6 and abs(a.pitch - rpy[1]) < 1e-6
        assert abs(att.wrap_angle(a.yaw - rpy[2])) < 1e-9
        assert a.usable and a.reason == "" and a.method == "gyrocompass"
        np.testing.assert_allclose(a.q_nb, att.quat_from_euler(*rpy), atol=1e-9)


def test_tactical_monte_carlo_within_predicted_sigma():
    rpy = np.array([0.02, -0.015, 2.0])
    n = int(60 * RATE_HZ)
    errs, sig = [], []
    for seed in range(200):
        g, f = _noisy(rpy, TACTICAL, n, seed)
        a = align.coarse_align(g, f, LAT, error_model=TACTICAL, rate_hz=RATE_HZ, alt=ALT)
        assert a.usable, a.reason
        errs.append(att.wrap_angle(a.rpy - rpy))
        sig.append(a.sigma_rpy)
    errs, sig = np.array(errs), np.array(sig)
    # Predicted: roll/pitch ~ 1 mg / g = 1e-3 rad; yaw ~ 1 deg/h / (15 deg/h cos 37) ~ 5.5 deg.
    assert sig[0, 0] == pytest.approx(1e-3, rel=0.1)
    assert np.rad2deg(sig[0, 2]) == pytest.approx(6.0, rel=0.25)
    assert np.all(np.abs(errs[:5]) < 3 * sig[:5])  # the first seeds, each within 3 sigma
    # Consistency over the whole set: empirical std within 15 % of the prediction.
    np.testing.assert_allclose(errs.std(axis=0), sig.mean(axis=0), rtol=0.15)


def test_paper_grade_gyros_cannot_gyrocompass():
    rpy = np.array([0.01, 0.02, 1.0])
    g, f = _noisy(rpy, PAPER, int(15 * RATE_HZ), seed=5)
    a = align.coarse_align(g, f, LAT, error_model=PAPER, rate_hz=RATE_HZ, alt=ALT)
    assert np.rad2deg(a.sigma_yaw) > 90.0
    assert not a.usable and "gyrocompass" in a.reason and "\n" not in a.reason
    # Levelling still works: 10 mg -> ~1e-2 rad.
    assert a.sigma_roll == pytest.approx(1e-2, rel=0.1)
    assert abs(a.roll - rpy[0]) < 3 * a.sigma_roll and abs(a.pitch - rpy[1]) < 3 * a.sigma_pitch


def test_known_heading():
    rpy = np.array([0.01, 0.02, 1.0])
    g, f = _noisy(rpy, PAPER, int(15 * RATE_HZ), seed=6)
    a = align.align_known_heading(
        f, 1.0, np.deg2rad(2.0), LAT, error_model=PAPER, rate_hz=RATE_HZ, alt=ALT
    )
    assert a.usable and a.method == "known_heading"
    assert a.yaw == 1.0 and a.sigma_yaw == pytest.approx(np.deg2rad(2.0))
    assert abs(a.roll - rpy[0]) < 3 * a.sigma_roll
    with pytest.raises(ValueError, match="sigma"):
        align.align_known_heading(f, 1.0, -1.0, LAT, error_model=PAPER, rate_hz=RATE_HZ)


def test_moving_window_is_not_usable():
    g, f = _ideal(np.array([0.0, 0.0, 0.3]))
    # The magnitude check catches only gross motion: 4 m/s^2 forward changes |f| by 0.8 m/s^2.
    f = f + np.array([4.0, 0.0, 0.0])
    a = align.coarse_align(g, f, LAT, error_model=TACTICAL, rate_hz=RATE_HZ, alt=ALT)
    assert not a.usable and "not static" in a.reason
    g2 = g + np.array([0.0, 0.0, 0.1])  # turning at 0.1 rad/s
    a = align.coarse_align(
        g2, _ideal(np.zeros(3))[1], LAT, error_model=TACTICAL, rate_hz=RATE_HZ, alt=ALT
    )
    assert not a.usable and "rate" in a.reason
    with pytest.raises(ValueError, match="shape"):
        align.coarse_align(g[:, :2], f, LAT, error_model=TACTICAL, rate_hz=RATE_HZ)
    with pytest.raises(ValueError, match="finite"):
        align.coarse_align(g * np.nan, f, LAT, error_model=TACTICAL, rate_hz=RATE_HZ)


def test_a_unit_read_as_another_is_named_and_a_known_heading_checks_the_gyro():
    """A static log's mean off by a unit's factor says so: accelerometer g read as m/s^2
    (|f| = 1.0), a gyro's deg/s read as rad/s. With a known heading the gyro went unchecked
    (such a log navigated 4770 m off on `static-60` without a word); given, it is checked
    as gyrocompassing checks it. A static window in the right units stays usable."""
    rpy = np.array([0.01, 0.02, 1.0])
    g, f = _noisy(rpy, PAPER, int(15 * RATE_HZ), seed=6)

    def known(gyro, accel):
        return align.align_known_heading(accel, 1.0, 0.02, LAT, error_model=PAPER,
                                         rate_hz=RATE_HZ, alt=ALT, gyro=gyro)  # fmt: skip

    assert known(g, f).usable and known(None, f).usable
    a = known(g, f / earth.G0)
    assert not a.usable and a.reason.endswith("static or the accelerometer in g, read as m/s^2?")
    a = known(g, f * earth.G0)
    assert not a.usable and a.reason.endswith("static or the accelerometer in m/s^2, read as g?")
    bias = np.deg2rad([0.5, 0.2, 0.25])  # the paper gyros' rest output, deg/s read as rad/s
    a = known(np.rad2deg(g + bias), f)
    assert not a.usable and a.reason.endswith("not static or the gyro in deg/s, read as rad/s?")
    assert known(None, f).usable  # without the gyro, as before
    spin = align.coarse_align(g + [0.0, 0.0, 10.0], f, LAT, error_model=PAPER, rate_hz=RATE_HZ)
    assert not spin.usable and spin.reason.endswith("not static?")  # no unit fits 10 rad/s
