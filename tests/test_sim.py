"""DriveSim: rollout recording, sample timing, chunking, determinism, rest, divergence."""

import math

import mujoco
import numpy as np
import pytest

from bench import sim
from bench.car import Car
from bench.scenario import load_scenario
from bench.truth import decimate, write_truth_csv
from ins import earth

#: A short drive: a small triangle, one lap, short rests (about 25 s simulated).
SHORT = [
    "course.side_m=20",
    "course.corner_radius_m=2",
    "drive.laps=1",
    "drive.standstill_s=1",
    "drive.final_standstill_s=1",
]


@pytest.fixture(scope="module")
def short():
    return load_scenario("triangle-3", SHORT)


@pytest.fixture(scope="module")
def started():
    """A DriveSim 1.6 s into a drive that starts moving at 0.2 s."""
    scenario = load_scenario("triangle-3", ["drive.standstill_s=0.2"])
    s = sim.DriveSim(scenario, 7)
    s.advance(1.6)
    return s


def test_rollout_record_is_bit_identical_to_an_mj_step_loop(started):
    s = started
    m, n = s.model, s.n_samples
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(sim.SETTLED_KEY).id)
    car = Car(m)
    commands = {k: c for k, *c in s.commands}
    state = np.empty((n, car.nstate))
    sens = np.empty((n, m.nsensordata))
    for k in range(n):
        mujoco.mj_getState(m, d, state[k], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        if k in commands:
            sl, sr, drive, brake = commands[k]
            car.set_controls(d, sl, sr, drive)
            car.set_brake(m, brake)
        mujoco.mj_step(m, d)
        sens[k] = d.sensordata
    assert np.abs(s.states()[:, car.state_qvel :]).max() > 0.1  # it is moving
    assert np.array_equal(state, s.states())
    assert np.array_equal(sens, s.sensordata())


def test_sample_k_is_the_state_at_k_dt(started):
    s = started
    m = s.model
    car = Car(m)
    d = mujoco.MjData(m)
    pos, vel = car.sensor("imu_pos"), car.sensor("imu_linvel")
    for k in (0, 1, 157, s.n_samples - 1):
        row = s.states()[k]
        assert row[0] == pytest.approx(k * s.dt, abs=1e-9)
        mujoco.mj_setState(m, d, row, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_forward(m, d)
        assert np.allclose(d.site_xpos[car.imu_site], s.sensordata()[k, pos], atol=1e-12, rtol=0)
        assert np.allclose(d.sensordata[vel], s.sensordata()[k, vel], atol=1e-12, rtol=0)


def test_advancing_in_chunks_records_the_same_drive(started):
    scenario = started.scenario
    s = sim.DriveSim(scenario, 7)
    for _ in range(32):
        s.advance(0.05)  # 20 Hz, not a multiple of the 50 Hz control period
    assert s.n_samples == started.n_samples
    assert s.time == pytest.approx(1.6)
    assert np.array_equal(s.sensordata(), started.sensordata())
    assert np.array_equal(s.truth().phase, started.truth().phase)


def test_same_seed_gives_identical_truth_csv_and_other_seed_differs(short, tmp_path):
    fractions = []
    a = sim.simulate(short, 11, progress=fractions.append)
    b = sim.simulate(short, 11)
    c = sim.simulate(short, 12)
    # Whole scenario: from t = 0 to its planned duration, at every physics step.
    duration = sim.DriveSim(short, 11, model=sim.build_model(short, 11)).duration
    assert len(a) == int(round(duration / a.dt)) + 1 and a.t[-1] == pytest.approx(duration)
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    paths = [
        write_truth_csv(tmp_path / f"{i}.csv", decimate(t, 20.0)) for i, t in enumerate((a, b, c))
    ]
    blobs = [p.read_bytes() for p in paths]
    assert blobs[0] == blobs[1]
    assert blobs[0] != blobs[2]


def test_imu_at_rest_on_flat_ground_reads_gravity_and_no_rotation():
    scenario = load_scenario("static-60", ["surface.roughness_m=0", "drive.final_standstill_s=1"])
    truth = sim.simulate(scenario, 5)
    g = earth.gravity(math.radians(scenario.site.lat_deg), scenario.site.alt_m)
    assert truth.g_mujoco == pytest.approx(g, abs=1e-12)
    f = truth.accel_mj_b
    assert np.abs(np.linalg.norm(f, axis=1) - g).max() < 1e-4
    assert np.all(f[:, 2] < -0.999 * g)  # pointing up: -z of the FRD body
    assert np.abs(truth.gyro_mj_b).max() < 1e-6
    # The seed only shapes the ground: on flat ground every seed gives the same truth.
    other = sim.simulate(scenario, 6)
    assert np.array_equal(truth.accel_mj_b, other.accel_mj_b)


def test_unstable_physics_raises_simulation_diverged(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the cwd
    scenario = load_scenario("static-60", ["drive.final_standstill_s=1"])
    m = sim.build_model(scenario, 1)
    s = sim.DriveSim(scenario, 1, model=m)
    for w in ("fl", "fr", "rl", "rr"):
        m.jnt_stiffness[m.joint(f"{w}_suspension").id] = 1e12
    with pytest.raises(sim.SimulationDiverged) as exc:
        s.advance(2.0)
    names = {m.body(i).name for i in range(m.nbody)}
    assert exc.value.body in names
    assert 0.0 < exc.value.time_s <= 2.0 + s.dt


def test_measure_speed_replays_the_drive_bit_for_bit(short):
    r = sim.measure_speed(short, 2)
    assert r["replay_identical"] == 1.0
    assert r["steps"] * 0.002 == pytest.approx(r["sim_time_s"])
    assert r["rtf"] > 0 and r["floor_rtf"] > 0 and r["floor_fraction"] > 0


def test_a_drive_covers_its_planned_distance(short):
    truth = sim.simulate(short, 1)
    planned = float(sim.SpeedProfile(sim.Course(short.course), short.drive).s[-1])
    driven = sim.check_driven(truth, planned, rate_hz=short.sim.truth_rate_hz)
    # on 2 m corners the IMU's path runs a little longer than the plan (56.05 m of 51.78)
    assert planned < driven < 1.15 * planned


def test_a_car_whose_commands_never_reach_it_fails_the_run(short, monkeypatch):
    """As on MuJoCo 4.1+ with a rollout given no control: the car stands, the run must fail."""
    monkeypatch.setattr(Car, "set_controls", lambda self, data, sl, sr, drive: None)
    with pytest.raises(sim.DriveFailed) as exc:
        sim.simulate(short, 1)
    assert exc.value.driven_m < 0.1 * exc.value.planned_m
    assert exc.value.planned_m > 40.0
