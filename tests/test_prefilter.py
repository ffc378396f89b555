import numpy as np
import pytest

from ins import prefilter as pf

DT = 0.05
WARM = pf.WarmupBias(c1=0.020, c2=0.010, tau_s=40.0)  # rad/s, rad/s, s
NOISE_RTHZ = 0.002  # rad/s/sqrt(Hz)


def _triangle_yaw_rate(laps=3, standstill=15.0, straight=8.0, corner=4.0):
    """True yaw rate (rad/s) of three laps of a triangle: 120 deg raised-cosine corners."""
    parts = [np.zeros(int(standstill / DT))]
    tc = np.arange(int(corner / DT)) * DT + DT / 2
    amp = 2.0 * np.radians(120.0) / corner
    bump = amp * 0.5 * (1.0 - np.cos(2.0 * np.pi * tc / corner))
    for _ in range(3 * laps):
        parts += [np.zeros(int(straight / DT)), bump]
    parts.append(np.zeros(int(straight / DT)))
    return np.concatenate(parts)


@pytest.fixture(scope="module")
def triangle():
    rate = _triangle_yaw_rate()
    t = np.arange(rate.size) * DT
    rng = np.random.default_rng(42)
    z = rate + WARM.at(t) + rng.normal(0.0, NOISE_RTHZ / np.sqrt(DT), rate.size)
    tun = pf.PrefilterTuning(r=NOISE_RTHZ**2 / DT, q_s=1.0, q_e=0.0, sigma_e0=1e-4, order=1)
    return t, rate, z, tun, pf.prefilter(z, DT, WARM, tun)


def test_the_bias_state_follows_the_warmup_curve_exactly_without_measurements():
    tun = pf.PrefilterTuning(r=1e-4, q_s=1.0, q_e=0.0, sigma_e0=1e-4)
    f = pf.Prefilter(WARM, tun, DT)
    e = f.x[-1]
    es = [e]
    for _ in range(400):
        e = (f.phi @ np.r_[0.0, 0.0, e] + f.gu)[-1]
        es.append(e)
    assert np.allclose(es, WARM.at(np.arange(401) * DT), rtol=0, atol=1e-15)
    F, B, G, Q, H = pf.model_matrices(WARM, tun)
    assert F[-1, -1] == -1.0 / WARM.tau_s and B[-1] == 1.0 / WARM.tau_s
    assert np.array_equal(H, [[1.0, 0.0, 1.0]])


def test_corners_come_out_at_120_degrees_after_compensation(triangle):
    t, rate, z, tun, res = triangle
    segs = pf.turn_segments(np.degrees(res.s), 10.0, 2.0)
    assert len(segs) == 9
    filt = np.degrees(pf.segment_integrals(DT, res.compensated, segs))
    raw = np.degrees(pf.segment_integrals(DT, z, segs))
    assert np.all(np.abs(filt - 120.0) < 1.0), filt
    assert np.all(np.abs(raw - 120.0) > 3.0), raw
    # Three laps: the integrated heading closes on 1080 deg after compensation only.
    assert abs(np.degrees(res.compensated.sum() * DT) - 1080.0) < 3.0
    assert np.degrees(z.sum() * DT) - 1080.0 > 50.0


def test_bias_estimate_is_consistent_with_its_sigma(triangle):
    t, rate, z, tun, res = triangle
    err = (res.bias - WARM.at(t)) / res.sigma_bias
    assert np.mean(np.abs(err) < 3.0) > 0.95
    assert np.all(res.sigma_bias <= tun.sigma_e0 * 1.0001)


def test_chunks_give_the_same_result_as_one_run(triangle):
    t, rate, z, tun, res = triangle
    f = pf.Prefilter(WARM, tun, DT)
    parts = [f.run(z[:100]), f.run(z[100:101]), f.run(z[101:])]
    assert np.allclose(np.concatenate([p.s for p in parts]), res.s, rtol=0, atol=1e-12)


def test_tuning_from_error_model_and_bad_input():
    from ins.imu_model import ImuErrorModel

    m = ImuErrorModel(
        gyro_noise_density_rad_s_rthz=(0.001, 0.002, 0.003),
        gyro_bias_turn_on_rad_s=(0.01,) * 3,
        gyro_bias_drift_rad_s=(0.001,) * 3,
        gyro_bias_corr_time_s=(100.0,) * 3,
        accel_noise_density_m_s2_rthz=(0.01,) * 3,
        accel_bias_turn_on_m_s2=(0.1,) * 3,
        accel_bias_drift_m_s2=(0.01,) * 3,
        accel_bias_corr_time_s=(200.0,) * 3,
    )
    tun = pf.tuning_from_error_model(m, "gyro", 2, DT, sigma_e0=1e-3)
    assert tun.r == pytest.approx(0.003**2 / DT)
    assert tun.q_e == pytest.approx(2 * 0.001**2 / 100.0)
    with pytest.raises(ValueError, match="sensor"):
        pf.tuning_from_error_model(m, "mag", 0, DT, sigma_e0=1e-3)
    from ins.calibrate import fit_warmup

    t = np.arange(0, 300, 0.5)
    fit = fit_warmup(t, WARM.at(t))
    assert pf.WarmupBias.from_fit(fit).at(100.0) == pytest.approx(WARM.at(100.0), rel=1e-6)
    with pytest.raises(ValueError, match="tau_s"):
        pf.WarmupBias(1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="order"):
        pf.PrefilterTuning(1.0, 1.0, 0.0, 1.0, order=5)


def test_plot_writes_a_png(tmp_path, triangle):
    t, rate, z, tun, res = triangle
    out = pf.plot_prefilter_effect(tmp_path / "fig4.png", t, z, res.compensated)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_missing_samples_are_predicted_through_not_measured(triangle):
    """A sample put back for a dropped one is no measurement: what it holds changes nothing,
    the state's sigma grows over a run of them, and without any the run is as before."""
    t, _, z, tun, whole = triangle
    missing = np.zeros(z.size, bool)
    missing[[400, 401, 402, 403, 404, 900, 1500]] = True
    a = pf.prefilter(z, DT, WARM, tun, missing=missing)
    garbage = np.where(missing, 1e3, z)
    b = pf.prefilter(garbage, DT, WARM, tun, missing=missing)
    np.testing.assert_array_equal(a.bias, b.bias)
    np.testing.assert_array_equal(a.s, b.s)
    np.testing.assert_array_equal(a.compensated[missing], z[missing] - a.bias[missing])
    assert np.all(np.diff(a.sigma_s[399:405]) > 0)  # predicted only: the sigma grows
    assert a.sigma_s[404] > 1.5 * whole.sigma_s[404]
    np.testing.assert_array_equal(a.bias[:400], whole.bias[:400])  # before the first: one run
    none = pf.prefilter(z, DT, WARM, tun, missing=np.zeros(z.size, bool))
    np.testing.assert_array_equal(none.compensated, whole.compensated)
