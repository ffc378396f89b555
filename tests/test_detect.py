import numpy as np
import pytest

from ins import attitude, detect, earth
from ins.imu_model import ImuErrorModel

DT = 0.05
MODEL = ImuErrorModel(
    gyro_noise_density_rad_s_rthz=(2e-3,) * 3,
    gyro_bias_turn_on_rad_s=(0.01,) * 3,
    gyro_bias_drift_rad_s=(1e-3,) * 3,
    gyro_bias_corr_time_s=(300.0,) * 3,
    accel_noise_density_m_s2_rthz=(2e-3,) * 3,
    accel_bias_turn_on_m_s2=(0.03,) * 3,
    accel_bias_drift_m_s2=(3e-3,) * 3,
    accel_bias_corr_time_s=(300.0,) * 3,
)


def _record(seed, moving):
    """Samples of a tilted IMU with bias; ``moving`` (n,) adds car vibration and motion."""
    rng = np.random.default_rng(seed)
    n = moving.size
    lat = np.radians(37.0)
    C = attitude.dcm_from_euler(0.02, -0.03, 1.0)
    g = earth.gravity_n(lat, 50.0)
    gyro = C.T @ earth.omega_ie_n(lat) + np.array([0.01, -0.005, 0.008])
    accel = -C.T @ g + np.array([0.02, -0.01, 0.03])
    gyro = np.tile(gyro, (n, 1)) + rng.normal(0, 2e-3 / np.sqrt(DT), (n, 3))
    accel = np.tile(accel, (n, 1)) + rng.normal(0, 2e-3 / np.sqrt(DT), (n, 3))
    # Driving: road and drive-line vibration (a few times the sensor noise), slow manoeuvres.
    t = np.arange(n) * DT
    vib_g = 0.01 * np.sin(2 * np.pi * 3.7 * t)[:, None] + rng.normal(0, 0.02, (n, 3))
    vib_a = 0.05 * np.sin(2 * np.pi * 4.3 * t)[:, None] + rng.normal(0, 0.08, (n, 3))
    gyro[moving] += vib_g[moving]
    accel[moving] += vib_a[moving]
    return gyro, accel, earth.gravity(lat, 50.0)


@pytest.fixture(scope="module")
def det():
    return detect.StandstillDetector.from_error_model(MODEL, DT)


def test_thresholds_come_from_the_error_model(det):
    assert det.sigma_gyro == pytest.approx((2e-3 / np.sqrt(DT),) * 3)
    assert det.window(DT) == 20


def test_static_record_is_detected_still_and_the_false_alarm_rate_holds(det):
    n = 4000
    gyro, accel, g = _record(0, np.zeros(n, bool))
    T, _ = det.statistic(gyro, accel, DT)
    w = det.window(DT)
    # Under H0 the statistic is chi-square with 6 (W - 1) dof: mean 6 (W - 1).
    assert np.nanmean(T) == pytest.approx(6 * (w - 1), rel=0.05)
    mask = det.detect(gyro, accel, DT, g)
    inner = mask[w:-w]
    assert inner.mean() > 0.99


def test_moving_with_vibration_is_never_still(det):
    gyro, accel, g = _record(1, np.ones(3000, bool))
    assert det.detect(gyro, accel, DT, g).sum() == 0


def test_stops_are_found_with_their_edges():
    det = detect.StandstillDetector.from_error_model(MODEL, DT, window_s=0.5)
    moving = np.ones(2400, bool)
    stops = [(0, 300), (900, 1100), (1800, 2400)]
    for a, b in stops:
        moving[a:b] = False
    gyro, accel, g = _record(2, moving)
    found = detect.runs(det.detect(gyro, accel, DT, g))
    assert len(found) == 3
    h = det.window(DT) // 2 + 1
    for (a, b), (fa, fb) in zip(stops, found, strict=True):
        assert a <= fa <= a + h or (a == 0 and fa <= h)
        assert b - h <= fb <= b or (b == 2400 and fb >= b - h)


def test_smooth_hard_braking_fails_the_gravity_test():
    det = detect.StandstillDetector.from_error_model(MODEL, DT)
    n = 600
    gyro, accel, g = _record(3, np.zeros(n, bool))
    assert det.detect(gyro, accel, DT, g).sum() > 0.9 * n
    accel[:, 0] += 3.0  # a vibration-free 3 m/s^2 deceleration: |f| exceeds g by 0.46 m/s^2
    assert det.detect(gyro, accel, DT, g).sum() == 0


def test_bad_config_is_named():
    with pytest.raises(ValueError, match="sigma_gyro"):
        detect.StandstillDetector((0.0, 1.0, 1.0), (1.0, 1.0, 1.0))
    assert detect.drop_short_runs([1, 1, 0, 1, 1, 1, 0, 1], 3).tolist() == [0, 0, 0, 1, 1, 1, 0, 0]


@pytest.mark.parametrize("spike", [1e9, 1e300, np.inf])
def test_a_corrupt_sample_spoils_its_own_block_of_windows_only(det, spike):
    # Windowed sums from running sums are exact only to the running sums' rounding: one
    # huge sample spoiled the windows of the whole record (a 1e9 one halved the standstill
    # found before it in static-60). Block by block, it spoils its block's windows only.
    n = 20_000
    moving = np.zeros(n, bool)
    moving[12_000:13_000] = True
    gyro, accel, g = _record(4, moving)
    clean = det.detect(gyro, accel, DT, g)
    k = 9_000
    accel[k, 0] = spike
    with np.errstate(all="raise"):  # quietly: no overflow warning escapes
        dirty = det.detect(gyro, accel, DT, g)
    w, block = det.window(DT), det.BLOCK
    a, b = (k // block) * block - w, (k // block + 1) * block + w
    far = np.ones(n, bool)
    far[max(a, 0) : b] = False
    assert far.sum() > n // 2
    assert clean[far].sum() > 0.8 * far.sum() - 1_000  # still, but for the drive
    assert np.array_equal(dirty[far], clean[far])
    assert not dirty[k - w // 2 : k + w // 2].any()  # the windows holding it: moving


def test_a_window_is_tested_on_its_real_samples():
    """Samples marked missing (put back for dropped ones) are no measurement: each window's
    statistic runs over its real samples, chi-square with 6 (N - 1) dof for N of them, and a
    window of fewer than half real samples is no evidence."""
    det = detect.StandstillDetector.from_error_model(MODEL, DT)
    n = 4000
    gyro, accel, g = _record(3, np.zeros(n, bool))
    rng = np.random.default_rng(4)
    missing = rng.random(n) < 0.2
    missing[2000:2015] = True  # 15 of a window of 20 lost
    w = det.window(DT)
    # What interpolation would put there has no noise; the test must not see it.
    gyro[missing], accel[missing] = gyro.mean(axis=0), accel.mean(axis=0)
    T, _ = det.statistic(gyro, accel, DT, missing=missing)
    cnt = det.counts(DT, missing)
    ok = np.isfinite(T)
    assert np.all(cnt[ok] >= w / 2) and not ok[2007]
    assert np.mean(T[ok]) == pytest.approx(np.mean(6 * (cnt[ok] - 1)), rel=0.03)
    # Over all samples, the constant ones counted, it reads below its 6 (W - 1): too still.
    T_all, _ = det.statistic(gyro, accel, DT)
    assert np.nanmean(T_all) < 0.85 * 6 * (w - 1)
    mask = det.detect(gyro, accel, DT, g, missing=missing)
    assert mask[w:1990].mean() > 0.99 and mask[2030:-w].mean() > 0.99


def test_bridged_samples_are_no_evidence_of_a_standstill(det):
    """Interpolated samples have no noise: over a long bridged gap in motion the variance test
    alone calls the car still. The aids' schedule tests each window on its real samples: the
    gap is not a standstill, and the true standstill is found as without the gaps."""
    from ins import aids
    from ins import io as insio

    n = 2000
    moving = np.ones(n, bool)
    moving[400:700] = False
    gyro, accel, g = _record(7, moving)
    t = np.arange(n) * DT
    drop = np.r_[1000:1060, 540:543]  # 3 s lost while driving, 3 samples in the standstill
    keep = np.setdiff1d(np.arange(n), drop)
    tb, v, filled = insio.bridge_gaps(t[keep], np.hstack([gyro, accel])[keep], 1 / DT)
    np.testing.assert_array_equal(np.flatnonzero(filled), np.sort(drop))
    gb, ab = v[:, :3], v[:, 3:]
    w = det.window(DT)
    assert det.detect(gb, ab, DT, g)[1000:1060].any()  # the chord passes for a car at rest
    _, still = aids.build_schedule("zupt", tb, gb, ab, MODEL, g=g, filled=filled)
    assert not still[980:1080].any()
    assert still[420:680].all()  # the 3 lost samples leave the standstill whole
    full = det.detect(gyro, accel, DT, g)
    away = np.ones(n, bool)
    for k in drop:
        away[max(k - w, 0) : k + w] = False
    np.testing.assert_array_equal(still[away], full[away])
