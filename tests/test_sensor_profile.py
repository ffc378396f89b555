"""bench.sensors.profile: TOML profiles, validation errors that name the key, the error model."""

import math

import numpy as np
import pytest

from bench.config import ConfigError, load_toml
from bench.sensors import stages
from bench.sensors.profile import (
    GM_ALLAN_PEAK,
    PROFILE_DIR,
    load_profile,
    model_adev,
    profile_from_dict,
    profile_names,
    replace,
)
from ins.earth import DPH_TO_RPS, DPS_TO_RPS, G0, MG_TO_MPS2
from ins.imu_model import ImuErrorModel


def test_shipped_profiles_load_and_map_to_an_error_model():
    names = profile_names()
    assert {"paper", "ideal", "bmi088", "hg4930"} <= set(names)
    for name in names:
        p = load_profile(name, dt=0.002)
        assert p.name == name and p.check_rate(0.002) == 25
        em = p.error_model(0.002)
        assert isinstance(em, ImuErrorModel)
        assert ImuErrorModel.from_dict(em.to_dict()) == em
    assert load_profile(PROFILE_DIR / "paper.toml") == load_profile("paper")


def test_paper_profile_values_in_si():
    p = load_profile("paper")
    g, a = p.gyro.channel(), p.accel.channel()
    np.testing.assert_allclose(g.range, 100 * DPS_TO_RPS)  # Table 1
    np.testing.assert_allclose(g.scale_factor_v, 0.020 / DPS_TO_RPS)  # 20 mV/(deg/s)
    np.testing.assert_allclose(g.bias_offset, 1.0 * DPS_TO_RPS)
    np.testing.assert_allclose(
        g.bias_temp_coeff, 3.0 * DPS_TO_RPS / 35.0
    )  # +-3 deg/s over -10..60 degC
    np.testing.assert_allclose(g.noise_rms, 0.2 * DPS_TO_RPS)
    np.testing.assert_allclose(g.warmup_c1, 0.0036 * DPS_TO_RPS)
    np.testing.assert_allclose(g.warmup_tau, 67.1)
    np.testing.assert_allclose(a.range, 2 * G0)
    np.testing.assert_allclose(a.scale_factor_v, 1.0 / G0)  # 1 V/g
    np.testing.assert_allclose(a.offset, [0, 0, G0])  # z compensated for 1 g
    np.testing.assert_allclose(a.bandwidth_hz, [30, 30, 7])
    np.testing.assert_allclose(a.vibration_per_g, np.array([2, 2, 15]) * MG_TO_MPS2)
    assert p.adc.bits == 12 and p.adc.range_v == (-5.0, 5.0) and p.adc.lsb_v == 10 / 4096
    assert p.filter.order == 2 and p.output.kind == "point" and p.output.rate_hz == 20.0
    # The analog outputs of the full range fit the A/D range.
    for ch in (g, a):
        lo, hi = ch.null_v - ch.scale_factor_v * ch.range, ch.null_v + ch.scale_factor_v * ch.range
        assert np.all(lo > p.adc.range_v[0]) and np.all(hi < p.adc.range_v[1])


def test_paper_error_model():
    p = load_profile("paper")
    dt = 0.002
    em = p.error_model(dt)
    g = p.gyro.channel()
    # White density from the in-band rms through the 10 Hz sensor pole, plus A/D quantisation.
    sig_d = 0.2 * DPS_TO_RPS / math.sqrt(stages.noise_gain2(stages.butter_sos(1, 10.0, dt)))
    q = p.adc.lsb_v / g.scale_factor_v[0]
    n_exp = math.sqrt(sig_d**2 * dt + q**2 / 12 / 20.0)
    assert em.gyro_noise_density_rad_s_rthz[0] == pytest.approx(n_exp, rel=1e-12)
    assert em.gyro_bias_turn_on_rad_s[0] == pytest.approx(DPS_TO_RPS / math.sqrt(3))  # uniform +-1
    assert em.gyro_bias_drift_rad_s == pytest.approx((0.3 * DPS_TO_RPS,) * 3)
    assert em.gyro_bias_corr_time_s == (300.0, 300.0, 300.0)
    assert em.accel_bias_turn_on_m_s2[2] == pytest.approx(10 * MG_TO_MPS2 / math.sqrt(3))
    assert em.accel_scale_factor_ppm == (1e4, 1e4, 1e4)
    assert em.gyro_quantisation_rad_s[0] == pytest.approx(q, rel=1e-12)
    # Without the A/D: just the sensor's white noise.
    em2 = replace(p, adc={"enabled": False}).error_model(dt)
    assert em2.gyro_noise_density_rad_s_rthz[0] == pytest.approx(sig_d * math.sqrt(dt), rel=1e-12)
    assert em2.gyro_quantisation_rad_s == (0.0, 0.0, 0.0)


def test_datasheet_densities_and_bias_instability():
    p = load_profile("hg4930")
    em = p.error_model()
    # ARW 0.04 deg/sqrt(h) -> N = 0.04/60 deg/s/sqrt(Hz).
    assert em.gyro_noise_density_rad_s_rthz[0] == pytest.approx(0.04 / 60 * DPS_TO_RPS, rel=1e-4)
    # VRW 0.03 m/s/sqrt(h) -> 0.03/60 m/s^2/sqrt(Hz).
    assert em.accel_noise_density_m_s2_rthz[0] == pytest.approx(0.03 / 60, rel=1e-3)
    # Bias instability: the Gauss-Markov drift's Allan-deviation peak is the datasheet value.
    assert em.gyro_bias_drift_rad_s[0] == pytest.approx(0.25 * DPH_TO_RPS / GM_ALLAN_PEAK)
    no_white = ImuErrorModel.from_dict({**em.to_dict(), "gyro_noise_density_rad_s_rthz": [0, 0, 0]})
    taus = np.logspace(1, 5, 4001)
    peak = model_adev(no_white, taus)[0][:, 0].max()
    assert peak == pytest.approx(0.25 * DPH_TO_RPS, rel=1e-4)
    assert load_profile("bmi088").error_model().gyro_noise_density_rad_s_rthz[1] == pytest.approx(
        0.014 * DPS_TO_RPS, rel=1e-3
    )


def test_ideal_profile_has_no_errors():
    p = load_profile("ideal")
    em = p.error_model()
    for k, v in em.to_dict().items():
        if not k.endswith("corr_time_s"):
            assert v == [0.0, 0.0, 0.0], k
    assert p.output.kind == "interval_mean" and not p.adc.enabled and not p.filter.enabled


def test_scalar_broadcasts_to_three_axes():
    p = profile_from_dict({"gyro": {"range_dps": 100, "bandwidth_hz": [10, 20, 30]}})
    assert p.gyro.range_dps == (100.0, 100.0, 100.0)
    assert p.gyro.bandwidth_hz == (10.0, 20.0, 30.0)


def _paper():
    return load_toml(PROFILE_DIR / "paper.toml")


def _with(data, section, key, value):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    d[section][key] = value
    return d


@pytest.mark.parametrize(
    "section, key, value, expected",
    [
        (
            "gyro",
            "noise_rms_dps",
            -0.2,
            "gyro.noise_rms_dps = (-0.2, -0.2, -0.2): expected a number >= 0",
        ),
        ("accel", "noise_rms_mg", [1.0, -1.0, 1.0], "accel.noise_rms_mg"),
        ("gyro", "range_dps", 0.0, "gyro.range_dps = (0.0, 0.0, 0.0): expected a number > 0"),
        ("accel", "range_g", [2.0, 0.0, 2.0], "accel.range_g"),
        ("adc", "bits", 0, "adc.bits = 0: expected a number >= 1"),
        ("adc", "range_v", [5.0, -5.0], "adc.range_v"),
        ("filter", "cutoff_hz", -1.0, "filter.cutoff_hz = -1: expected a number > 0"),
        ("output", "kind", "average", "output.kind = 'average': expected one of"),
        ("gyro", "rate_noise", 1.0, "gyro.rate_noise = 1: expected a known key"),
        ("gyro", "noise_density_dps_rthz", 0.01, "gyro.noise_density_dps_rthz"),
        ("gyro", "bias_temp_coeff_dps_per_c", 0.1, "gyro.bias_over_temperature_dps"),
        ("gyro", "range_dps", "big", "gyro.range_dps = 'big': expected a list"),
        ("gyro", "range_dps", [1.0, "big", 2.0], "gyro.range_dps[1] = 'big': expected a number"),
        (
            "accel",
            "bandwidth_hz",
            [30.0, 30.0],
            "accel.bandwidth_hz = [30.0, 30.0]: expected a list of 3",
        ),
        (
            "gyro",
            "reference_temperature_c",
            90.0,
            "gyro.reference_temperature_c = 90: expected within",
        ),
    ],
)
def test_bad_values_name_the_key(section, key, value, expected):
    with pytest.raises(ConfigError) as err:
        profile_from_dict(_with(_paper(), section, key, value))
    assert expected in str(err.value)


def test_cross_section_and_rate_checks():
    with pytest.raises(
        ConfigError, match="output.kind = 'interval_mean': expected 'point' when adc.enabled"
    ):
        profile_from_dict(_with(_paper(), "output", "kind", "interval_mean"))
    p = profile_from_dict(_with(_paper(), "filter", "cutoff_hz", 300.0))
    with pytest.raises(
        ConfigError, match=r"filter.cutoff_hz = 300: expected < 250 Hz, the Nyquist"
    ):
        p.check_rate(0.002)
    p.check_rate(0.001)  # fine at 1 kHz physics
    p = profile_from_dict(_with(_paper(), "gyro", "bandwidth_hz", 260.0))
    with pytest.raises(ConfigError, match=r"gyro.bandwidth_hz = 260: expected < 250 Hz"):
        p.check_rate(0.002)
    p = profile_from_dict(_with(_paper(), "output", "rate_hz", 30.0))
    with pytest.raises(
        ConfigError,
        match="output.rate_hz = 30: expected an integer divisor of the physics rate 500 Hz",
    ):
        p.check_rate(0.002)
    with pytest.raises(ConfigError, match="sensor.profile = 'nope': expected one of"):
        load_profile("nope")


def test_load_profile_checks_the_rate_when_given_dt(tmp_path):
    text = (PROFILE_DIR / "paper.toml").read_text().replace("cutoff_hz = 5.0", "cutoff_hz = 400.0")
    f = tmp_path / "fast.toml"
    f.write_text(text)
    assert load_profile(f).filter.cutoff_hz == 400.0
    with pytest.raises(ConfigError, match="filter.cutoff_hz = 400"):
        load_profile(f, dt=0.002)


def test_the_matched_profile_is_the_paper_error_model_and_nothing_else():
    """``paper-matched`` feeds the filter exactly what it models: the paper's error terms."""
    paper, matched = load_profile("paper"), load_profile("paper-matched")
    a, b = paper.error_model(0.002), matched.error_model(0.002)
    for k in (
        "gyro_noise_density_rad_s_rthz", "gyro_bias_turn_on_rad_s", "gyro_bias_drift_rad_s",
        "gyro_bias_corr_time_s", "accel_noise_density_m_s2_rthz", "accel_bias_turn_on_m_s2",
        "accel_bias_drift_m_s2", "accel_bias_corr_time_s", "gyro_scale_factor_ppm",
        "accel_scale_factor_ppm", "gyro_misalignment_rad", "accel_misalignment_rad",
    ):  # fmt: skip
        np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=1e-9, err_msg=k)
    assert b.gyro_quantisation_rad_s == b.accel_quantisation_m_s2 == (0.0, 0.0, 0.0)
    # interval means of white noise: the sample sigma is the density times sqrt(rate)
    np.testing.assert_allclose(
        b.accel_sample_sigma_m_s2, np.asarray(a.accel_noise_density_m_s2_rthz) * np.sqrt(20.0)
    )
    assert matched.output.kind == "interval_mean"
    assert not matched.filter.enabled and not matched.adc.enabled
    for ch in (matched.gyro.channel(), matched.accel.channel()):
        assert ch.bandwidth_order == 0
        assert not np.any(ch.nonlinearity) and not np.any(ch.vibration_per_g)
        assert not np.any(ch.warmup_c1) and not np.any(ch.warmup_c2)
        assert not np.any(ch.bias_temp_coeff)
