"""The IMU error model: validation, and the offset an undithered quantiser holds at rest."""

import numpy as np
import pytest

from ins.imu_model import ImuErrorModel

Z3 = (0.0, 0.0, 0.0)


def _model(q, sample_sigma):
    return ImuErrorModel(
        Z3, Z3, Z3, (300.0,) * 3, Z3, Z3, Z3, (300.0,) * 3,
        accel_sample_sigma_m_s2=tuple(sample_sigma), accel_quantisation_m_s2=tuple(q),
        gyro_sample_sigma_rad_s=(1e-3,) * 3,
    )  # fmt: skip


def _monte_carlo_offset_sigma(q, s, rng, levels=64, draws=1_000_000):
    """Std over constant inputs (a grid over one count) of the mean rounding error under
    Gaussian input noise s, each level's mean over ``draws`` noise samples."""
    x = (np.arange(levels) + 0.5) / levels * q
    err = np.empty(levels)
    for i, xi in enumerate(x):
        noise = rng.normal(0.0, s, draws) if s > 0 else np.zeros(1)
        err[i] = np.mean(np.round((xi + noise) / q) * q) - xi
    return float(np.sqrt(np.mean(err**2)))


@pytest.mark.parametrize("counts", [0.0, 0.15, 0.3])
def test_rest_offset_matches_a_monte_carlo_quantiser(counts):
    q = 0.024
    s = counts * q
    m = _model((q, q, q), np.sqrt(s**2 + q**2 / 12.0) * np.ones(3))
    gyro, accel = m.rest_offset_sigmas(0.05)
    mc = _monte_carlo_offset_sigma(q, s, np.random.default_rng(1))
    assert accel == pytest.approx((mc,) * 3, rel=0.02)
    assert gyro == (0.0, 0.0, 0.0)  # not quantised
    if counts == 0.0:
        assert accel[0] == pytest.approx(q / np.sqrt(12.0), rel=1e-3)


def test_a_dithered_quantiser_holds_no_offset():
    # Input noise of one count: the rounding averages out (0.0015 q^2/12 at half a count).
    q = 0.01
    m = _model((q, q, q), np.full(3, np.sqrt(q**2 + q**2 / 12.0)))
    assert m.rest_offset_sigmas(0.05)[1][0] < 1e-6 * q


def test_quantisation_keys_round_trip_and_are_validated():
    m = _model((0.02, 0.02, 0.03), (0.01, 0.01, 0.01))
    assert ImuErrorModel.from_dict(m.to_dict()) == m
    with pytest.raises(ValueError, match="accel_quantisation_m_s2"):
        _model((-0.1, 0.0, 0.0), (0.01, 0.01, 0.01))


def test_a_mapping_that_lacks_keys_or_numbers_is_refused_by_name():
    # A log spec's [error_model] table with one key was a TypeError traceback.
    full = _model((0.02, 0.02, 0.03), (0.01, 0.01, 0.01)).to_dict()
    part = {k: full[k] for k in ("gyro_noise_density_rad_s_rthz", "accel_bias_drift_m_s2")}
    with pytest.raises(ValueError, match=r"missing gyro_bias_turn_on_rad_s, .*accel_bias_corr"):
        ImuErrorModel.from_dict(part)
    with pytest.raises(ValueError, match=r"gyro_noise_density_rad_s_rthz = 0.001: expected 3"):
        ImuErrorModel.from_dict({**full, "gyro_noise_density_rad_s_rthz": 1e-3})
    with pytest.raises(ValueError, match="error_model.warp: unknown key"):
        ImuErrorModel.from_dict({**full, "warp": [1, 2, 3]})
