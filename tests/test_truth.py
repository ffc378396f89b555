"""Truth: frame conversions of MuJoCo's site sensors, decimation, truth.csv."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bench.driver import CORNER_STOP, DRIVING, SETTLING, STANDSTILL
from bench.truth import CSV_COLUMNS, PER_SAMPLE, decimate, make_truth, write_truth_csv
from ins import earth

N = 200
DT = 0.002
SITE = np.array([math.radians(37.2833), math.radians(127.0443), 50.0])


@pytest.fixture(scope="module")
def synthetic():
    rng = np.random.default_rng(3)
    rot_ws = Rotation.random(N, random_state=4)
    xyzw = rot_ws.as_quat()
    q_ws = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    arrays = dict(
        imu_pos_w=rng.normal(0, 20, (N, 3)),
        imu_quat_w=q_ws,
        imu_linvel_w=rng.normal(0, 3, (N, 3)),
        imu_angvel_w=rng.normal(0, 0.5, (N, 3)),
        gyro=rng.normal(0, 0.5, (N, 3)),
        accel=rng.normal(0, 9.8, (N, 3)),
        wheel_angle=rng.normal(0, 10, (N, 4)),
        wheel_rate=rng.normal(0, 10, (N, 4)),
        steer_angle=rng.normal(0, 0.2, (N, 2)),
        phase=rng.integers(0, 4, N).astype(np.int8),
    )
    return rot_ws, arrays, make_truth(DT, SITE, 9.8, **arrays)


def test_truth_is_ned_of_the_enu_world(synthetic):
    rot_ws, a, tr = synthetic
    c_nw = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    assert np.allclose(tr.pos_n, a["imu_pos_w"] @ c_nw.T, atol=1e-12)
    assert np.allclose(tr.v_n, a["imu_linvel_w"] @ c_nw.T, atol=1e-12)
    c_nb = np.einsum("ij,njk->nik", c_nw, rot_ws.as_matrix())
    xyzw = Rotation.from_matrix(c_nb).as_quat()
    q_ref = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    same = np.minimum(np.abs(tr.q_nb - q_ref).max(1), np.abs(tr.q_nb + q_ref).max(1))
    assert same.max() < 1e-12
    # Body rate: the world angular velocity resolved in the site axes.
    assert np.allclose(tr.omega_nb_b, rot_ws.inv().apply(a["imu_angvel_w"]), atol=1e-12)
    ypr = Rotation.from_matrix(c_nb).as_euler("ZYX")
    assert np.allclose(tr.rpy, ypr[:, ::-1], atol=1e-9)


def test_truth_time_lla_and_pass_through_fields(synthetic):
    _, a, tr = synthetic
    assert len(tr) == N and tr.dt == DT
    assert np.array_equal(tr.t, np.arange(N) * DT)
    back = earth.ned_from_lla(*SITE, tr.lla)
    assert np.allclose(back, tr.pos_n, atol=1e-6)
    assert np.allclose(tr.lla[:, 2], SITE[2] - tr.pos_n[:, 2], atol=1e-9)
    assert np.array_equal(tr.gyro_mj_b, a["gyro"]) and np.array_equal(tr.accel_mj_b, a["accel"])
    assert np.array_equal(tr.wheel_angle, a["wheel_angle"])
    assert np.array_equal(tr.site_lla, SITE) and tr.g_mujoco == 9.8


def test_phase_masks(synthetic):
    _, a, tr = synthetic
    ph = a["phase"]
    assert np.array_equal(tr.at_rest, (ph == STANDSTILL) | (ph == CORNER_STOP))
    assert not np.any(tr.at_rest & ((ph == DRIVING) | (ph == SETTLING)))
    assert np.array_equal(tr.phase_mask("settling"), ph == SETTLING)
    with pytest.raises(ValueError, match="phase"):
        tr.phase_mask("parked")


def test_decimate_takes_every_kth_sample_from_zero(synthetic):
    _, _, tr = synthetic
    t20 = decimate(tr, 20.0)
    k = 25
    assert t20.dt == pytest.approx(k * DT)
    assert len(t20) == len(range(0, N, k)) and t20.t[0] == 0.0
    assert np.allclose(t20.t, np.arange(len(t20)) * 0.05)
    for name in PER_SAMPLE:
        assert np.array_equal(getattr(t20, name), getattr(tr, name)[::k])
    assert np.array_equal(t20.site_lla, tr.site_lla)
    with pytest.raises(ValueError, match="rate_hz"):
        decimate(tr, 30.0)
    with pytest.raises(ValueError, match="rate_hz"):
        decimate(tr, 0.0)


def test_truth_csv_columns_units_and_precision(synthetic, tmp_path):
    _, _, tr = synthetic
    t20 = decimate(tr, 20.0)
    path = tmp_path / "out" / "truth.csv"
    assert write_truth_csv(path, t20) == path
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS)
    assert len(lines) == len(t20) + 1
    first = lines[1].split(",")
    assert len(first[1].split(".")[1]) == 10 and len(first[10].split(".")[1]) == 5
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.allclose(rows[:, 0], t20.t, atol=1e-4)
    assert np.allclose(rows[:, 1:3], np.degrees(t20.lla[:, :2]), atol=1e-10)
    assert np.allclose(rows[:, 3], t20.lla[:, 2], atol=1e-5)
    assert np.allclose(rows[:, 4:7], t20.v_n, atol=1e-5)
    assert np.allclose(rows[:, 7:10], np.degrees(t20.rpy), atol=1e-6)
    assert np.allclose(rows[:, 10:13], t20.pos_n, atol=1e-5)
    # Atomic: nothing but the file is left; rewriting replaces it.
    write_truth_csv(path, decimate(tr, 50.0))
    assert [p.name for p in path.parent.iterdir()] == ["truth.csv"]
    assert len(path.read_text().splitlines()) == len(decimate(tr, 50.0)) + 1


def test_steps_per_sample_is_the_whole_number_of_physics_steps_or_zero():
    """One rule for the truth's, the sensor's and the scenario's rates."""
    from bench.config import steps_per_sample

    assert steps_per_sample(20.0, 0.002) == 25 and steps_per_sample(500.0, 0.002) == 1
    assert steps_per_sample(20.0, 0.01) == 5
    for rate, dt in ((7.0, 0.002), (20.0, 0.003), (1000.0, 0.002), (30.0, 0.002)):
        assert steps_per_sample(rate, dt) == 0
