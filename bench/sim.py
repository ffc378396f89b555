"""Driving the car around the lawn in MuJoCo, recorded at every physics step.

Physics settings (``models/lawn.xml``; step from ``SimConfig.timestep_s``, 2 ms default):
``implicitfast`` integrates the stiff suspension dampers, steering servos and actuator
velocity terms implicitly (Euler would need a much smaller step for the 200 N m s/rad steering
damping; RK4 is 4x the cost and not implicit); Newton solver; elliptic friction cones with
``impratio`` 10 so that the tyres grip without creeping. The ground is a height field
(:mod:`bench.surface`) or, for zero roughness, an exact plane (a flat height field would
add spurious sideways contacts at its cell edges). Gravity is the WGS-84 normal gravity at the
site (:func:`ins.earth.gravity`).

Recording: between control updates MuJoCo runs in C through ``mujoco.rollout`` with
constant ``ctrl`` (passed as its ``control``), writing the post-step states and the
sensordata straight into preallocated arrays; ``qacc_warmstart`` is carried from chunk to
chunk, so the record is bit-identical to a plain ``mj_step`` loop. Rollout's state rows are
post-step states and its sensordata rows are computed at the start of each step, so truth
sample k (state at ``t = k * dt``) takes its sensors from row k of step k. The MuJoCo data
is therefore always one step ahead of the last recorded sample.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import mujoco
import mujoco.rollout
import numpy as np

import models
from bench import surface
from bench.car import WHEELS, Car
from bench.config import BenchFailure
from bench.course import Course
from bench.driver import Driver, SpeedProfile
from bench.scenario import Scenario
from bench.truth import Truth, decimate, make_truth, truth_track
from ins import earth, scoring

#: Simulated settling of the parked car on its suspension before t = 0, s.
SETTLE_S = 8.0
#: Name of the keyframe holding the settled start state.
SETTLED_KEY = "settled"
#: A dof speed above this (m/s or rad/s) means the simulation blew up.
MAX_DOF_SPEED = 1.0e3
_FULL = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
_CTRL = int(mujoco.mjtState.mjSTATE_CTRL)


class SimulationDiverged(BenchFailure):
    """The physics went unstable: names the body and the simulated time."""

    def __init__(self, body: str, time_s: float, detail: str):
        self.body, self.time_s, self.detail = body, time_s, detail
        super().__init__(f"simulation diverged at t = {time_s:.3f} s in body '{body}': {detail}")

    def __reduce__(self):  # noqa: ANN204 - across a process pool (insbench mc)
        return type(self), (self.body, self.time_s, self.detail)


class DriveFailed(BenchFailure):
    """The car did not drive its course: the driven distance is far short of the plan."""

    def __init__(self, driven_m: float, planned_m: float):
        self.driven_m, self.planned_m = driven_m, planned_m
        super().__init__(
            f"the car drove {driven_m:.2f} m of the planned {planned_m:.2f} m (MuJoCo "
            f"{mujoco.__version__}); a car that stands still usually means that the driver's "
            "commands did not reach the physics"
        )

    def __reduce__(self):  # noqa: ANN204 - across a process pool (insbench mc)
        return type(self), (self.driven_m, self.planned_m)


#: a drive that covers less than this share of its planned distance has failed (the IMU's
#: path is longer than the plan on tight corners, 8 % on 2 m ones, never shorter by much:
#: triangle-3 drives 285.62 m of 286.04 m)
MIN_DRIVEN_SHARE = 0.5


def driven_distance(truth: Truth, rate_hz: float) -> float:
    """Horizontal distance the IMU drove, m, at ``rate_hz`` (metrics.json's ``distance_m``)."""
    return float(scoring.truth_distance(truth_track(decimate(truth, rate_hz))))


def check_driven(truth: Truth, planned_m: float, *, rate_hz: float) -> float:
    """Driven horizontal distance of the IMU, m: metrics.json's ``distance_m``.

    ``ins.scoring.truth_distance`` of the truth at ``rate_hz`` (the scenario's truth.csv
    rate, as the trial scores it). Raises :class:`DriveFailed` if it is short of
    ``MIN_DRIVEN_SHARE`` of ``planned_m``.

    A car that stands still while the driver commands it to go (as on MuJoCo 4.1+ with a
    rollout that was given no ``control``) would otherwise give a run that looks perfect.
    """
    driven = driven_distance(truth, rate_hz)
    if planned_m > 1.0 and driven < MIN_DRIVEN_SHARE * planned_m:
        raise DriveFailed(driven, planned_m)
    return driven


def site_gravity(scenario: Scenario) -> float:
    """WGS-84 normal gravity at the start mark, m/s^2."""
    return float(earth.gravity(math.radians(scenario.site.lat_deg), scenario.site.alt_m))


def _configure_spec(
    spec: mujoco.MjSpec, scenario: Scenario, course: Course, ground: surface.Ground
) -> None:
    spec.option.timestep = scenario.sim.timestep_s
    spec.option.gravity = [0.0, 0.0, -site_gravity(scenario)]
    geom = spec.geom("ground")
    geom.pos = [ground.center_x, ground.center_y, ground.z_offset]
    if scenario.surface.roughness_m > 0.0:
        hf = spec.hfield("ground")
        hf.nrow, hf.ncol = ground.heights.shape
        hf.size = list(ground.hfield_size)
        hf.userdata = ground.hfield_data()
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_PLANE
        geom.hfieldname = ""
        geom.size = [ground.half_x, ground.half_y, 1.0]
        spec.delete(spec.hfield("ground"))
    # Visual lawn, course line, start mark and overview camera for this course.
    outline = course.outline(-2.0)[:: max(1, int(round(3.0 / course.ds)))]
    verts = [np.column_stack([outline, np.full(len(outline), z)]) for z in (0.0, 0.02)]
    spec.mesh("lawn").uservert = np.concatenate(verts).ravel().tolist()
    for i, (x, y, half, heading) in enumerate(course.line_marks()):
        mark = spec.geom(f"course_{i}")
        mark.pos = [x, y, 0.03]
        mark.size = [half, 0.06, 0.004]
        mark.alt.euler = [0.0, 0.0, heading]
    spec.geom("start_mark").alt.euler = [0.0, 0.0, course.start_heading]
    cx, cy = course.xy.mean(axis=0)
    spec.camera("overview").pos = [cx, cy, 70.0]


def build_model(scenario: Scenario, seed: int) -> mujoco.MjModel:
    """Build the lawn and car for ``scenario``, the car parked and settled on the start mark.

    The settled state is the keyframe :data:`SETTLED_KEY` (``mj_resetDataKeyframe``); the
    holding brake is on.
    """
    course = Course(scenario.course)
    ground = surface.make_ground(scenario.surface, *surface.ground_box(course.xy), seed)
    spec = mujoco.MjSpec.from_file(str(models.LAWN_XML))
    _configure_spec(spec, scenario, course, ground)
    spec.add_key(name=SETTLED_KEY)
    model = spec.compile()
    car = Car(model)
    car.set_lags(model, scenario.driver.steer_timeconst_s, scenario.driver.drive_timeconst_s)
    _settle(model, car, course, ground)
    return model


def _settle(model: mujoco.MjModel, car: Car, course: Course, ground: surface.Ground) -> None:
    """Park the car on the start mark, let it settle with the brake on, store it as the keyframe.

    (Not as ``qpos0``: MuJoCo measures hinge and slide joints from ``qpos0``.)
    """
    data = mujoco.MjData(model)
    h = course.start_heading
    c, s = math.cos(h), math.sin(h)
    heights = []
    for w in WHEELS:
        bx, by, _ = model.body(f"{w}_knuckle_mount").pos - car.imu_offset
        heights.append(ground.height_at(c * bx - s * by, s * bx + c * by))
    # Wheel centres one radius above the mean ground under them (springs near equilibrium).
    car.place(data, 0.0, 0.0, car.wheel_radius + float(np.mean(heights)), h)
    car.set_brake(model, 1.0)
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=int(round(SETTLE_S / model.opt.timestep)))
    _check_warnings(model, data)
    key = model.key(SETTLED_KEY).id
    model.key_time[key] = 0.0
    model.key_qpos[key] = data.qpos
    model.key_qvel[key] = data.qvel
    model.key_act[key] = data.act
    model.key_ctrl[key] = data.ctrl


def _check_warnings(model: mujoco.MjModel, data: mujoco.MjData, t0: float = 0.0) -> None:
    """Raise :class:`SimulationDiverged` for any MuJoCo warning (at or after time ``t0``)."""
    for i, w in enumerate(data.warning):
        if w.number > 0:
            kind = mujoco.mjtWarning(i).name
            body = "world"
            if (
                kind in ("mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS")
                and 0 <= w.lastinfo < model.nv
            ):
                body = model.body(model.dof_bodyid[w.lastinfo]).name
            raise SimulationDiverged(
                body, max(t0, float(data.time)), f"MuJoCo warning {kind} (info {w.lastinfo})"
            )


class DriveSim:
    """The closed-loop drive, advanced in chunks with its state kept.

    After construction sample 0 (t = 0) is recorded; ``advance(d)`` records the samples up to
    ``t + d``. The driver runs at ``DriverConfig.control_rate_hz`` (its period rounded to
    whole physics steps). ``driver`` may be any object with ``update(t, VehicleState) ->
    Command`` (e.g. a navigation-in-the-loop driver).
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        model: mujoco.MjModel | None = None,
        driver: Driver | None = None,
    ):
        self.scenario, self.seed = scenario, seed
        self.model = model if model is not None else build_model(scenario, seed)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(SETTLED_KEY).id)
        self.car = Car(self.model)
        self.course = Course(scenario.course)
        self.profile = SpeedProfile(self.course, scenario.drive)
        self.driver = (
            driver
            if driver is not None
            else Driver(self.course, self.profile, scenario.driver, self.car)
        )
        self.dt = float(self.model.opt.timestep)
        self.control_every = max(1, int(round(1.0 / (scenario.driver.control_rate_hz * self.dt))))
        self.duration = self.profile.duration
        m = self.model
        self._models, self._datas = [m], [self.data]
        self._rollout = mujoco.rollout.Rollout(nthread=0)
        self._warm = np.zeros((1, m.nv))
        # The controls of one chunk, passed to rollout explicitly: rollout sets ctrl from its
        # ``control`` argument at every step, and without one MuJoCo 4.1+ steps with zeros
        # (4.0 kept ``data.ctrl``).
        self._ctrl = np.zeros((1, self.control_every, m.nu))
        self._n = 0
        self._cap = 0
        self._state = np.empty((1, self.car.nstate))
        mujoco.mj_getState(m, self.data, self._state[0], _FULL)
        self._grow(int(round(self.duration / self.dt)) + 1)
        self._phase_now = 0
        self.commands: list[tuple[int, float, float, float, float]] = []
        self.advance_steps(1)

    # --- recording ------------------------------------------------------------------------
    def _grow(self, cap: int) -> None:
        if cap <= self._cap:
            return
        m = self.model
        state = np.empty((cap + 1, self.car.nstate))
        state[: self._n + 1] = self._state[: self._n + 1]
        sens = np.empty((cap, m.nsensordata))
        phase = np.zeros(cap, dtype=np.int8)
        if self._cap:
            sens[: self._n] = self._sens[: self._n]
            phase[: self._n] = self._phase[: self._n]
        self._state, self._sens, self._phase, self._cap = state, sens, phase, cap

    def _control(self, k: int) -> None:
        cmd = self.driver.update(k * self.dt, self.car.vehicle_state(self.data))
        self.car.set_controls(self.data, cmd.steer_left, cmd.steer_right, cmd.drive)
        self.car.set_brake(self.model, cmd.brake)
        self._phase_now = cmd.phase
        self.commands.append((k, cmd.steer_left, cmd.steer_right, cmd.drive, cmd.brake))

    def advance_steps(self, nstep: int) -> None:
        """Take ``nstep`` physics steps (recording each), running the driver on its schedule."""
        if nstep < 0:
            raise ValueError(f"nstep = {nstep}: expected >= 0")
        start, target = self._n, self._n + nstep
        if target > self._cap:
            self._grow(max(target, 2 * self._cap))
        data, every = self.data, self.control_every
        while self._n < target:
            k = self._n
            if k % every == 0:
                self._control(k)
            n = min(every - k % every, target - k)
            self._warm[0] = data.qacc_warmstart
            self._ctrl[0, :n] = data.ctrl
            self._rollout.rollout(
                self._models,
                self._datas,
                self._state[k : k + 1],
                self._ctrl[:, :n],
                control_spec=_CTRL,
                skip_checks=True,
                nstep=n,
                initial_warmstart=self._warm,
                state=self._state[None, k + 1 : k + 1 + n],
                sensordata=self._sens[None, k : k + n],
            )
            self._phase[k : k + n] = self._phase_now
            self._n = k + n
            if abs(data.time - self._n * self.dt) > 0.5 * self.dt:
                # rollout stops stepping at a MuJoCo warning (and MuJoCo may reset the data).
                _check_warnings(self.model, data, k * self.dt)
                raise SimulationDiverged("world", self._n * self.dt, "MuJoCo stopped stepping")
        self._check_speeds(start)

    def _check_speeds(self, start: int) -> None:
        qvel = self.car.dof_velocities(self._state[start + 1 : self._n + 1])
        if qvel.size and not np.abs(qvel).max() < MAX_DOF_SPEED:
            bad = ~(np.abs(qvel) < MAX_DOF_SPEED)
            row, dof = np.argwhere(bad)[0]
            body = self.model.body(self.model.dof_bodyid[dof]).name
            raise SimulationDiverged(
                body, (start + 1 + row) * self.dt, f"dof {dof} speed {qvel[row, dof]:.3g}"
            )

    def advance(self, duration_s: float) -> None:
        """Record the next ``duration_s`` seconds (rounded to whole physics steps)."""
        if not duration_s >= 0.0:
            raise ValueError(f"duration_s = {duration_s!r}: expected a number >= 0")
        self.advance_steps(int(round(duration_s / self.dt)))

    # --- results --------------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        """Number of recorded samples (t = 0 .. (n - 1) dt)."""
        return self._n

    @property
    def time(self) -> float:
        """Time of the last recorded sample, s."""
        return (self._n - 1) * self.dt

    @property
    def done(self) -> bool:
        """Whether the planned scenario has been recorded to its end."""
        return self.time >= self.duration - 0.5 * self.dt

    def states(self) -> np.ndarray:
        """Return the recorded full-physics states ``(n, nstate)``, row k at t = k dt (a view)."""
        return self._state[: self._n]

    def sensordata(self) -> np.ndarray:
        """Return the recorded sensordata ``(n, nsensordata)``, row k at t = k dt (a view)."""
        return self._sens[: self._n]

    def truth(self) -> Truth:
        """Ground truth of the recorded samples."""
        sd = self._sens[: self._n]
        car = self.car
        cols = car.sensor
        site = self.scenario.site
        return make_truth(
            self.dt,
            np.array([math.radians(site.lat_deg), math.radians(site.lon_deg), site.alt_m]),
            float(np.linalg.norm(self.model.opt.gravity)),
            imu_pos_w=sd[:, cols("imu_pos")],
            imu_quat_w=sd[:, cols("imu_quat")],
            imu_linvel_w=sd[:, cols("imu_linvel")],
            imu_angvel_w=sd[:, cols("imu_angvel")],
            gyro=sd[:, cols("imu_gyro")],
            accel=sd[:, cols("imu_accel")],
            wheel_angle=sd[:, car.sensor_columns(tuple(f"{w}_wheel_angle" for w in WHEELS))],
            wheel_rate=sd[:, car.sensor_columns(tuple(f"{w}_wheel_rate" for w in WHEELS))],
            steer_angle=sd[:, car.sensor_columns(("fl_steer_angle", "fr_steer_angle"))],
            phase=self._phase[: self._n],
        )


def simulate(
    scenario: Scenario, seed: int, progress: Callable[[float], None] | None = None
) -> Truth:
    """Run the whole scenario (its duration from the speed profile) and return its truth."""
    sim = DriveSim(scenario, seed)
    total = int(round(sim.duration / sim.dt)) + 1
    chunk = max(1, int(round(1.0 / sim.dt)))
    while sim.n_samples < total:
        sim.advance_steps(min(chunk, total - sim.n_samples))
        if progress is not None:
            progress(sim.n_samples / total)
    truth = sim.truth()
    check_driven(truth, float(sim.profile.s[-1]), rate_hz=scenario.sim.truth_rate_hz)
    return truth


def measure_speed(scenario: Scenario, seed: int) -> dict[str, float]:
    """Time simulating ``scenario`` against the bare ``mj_step`` floor (same model and steps).

    The floor replays the recorded commands open loop with ``mj_step(nstep=...)`` per control
    interval, i.e. the same trajectory with no Python in between; ``replay_identical`` says
    whether it reproduced the recorded final state bit for bit. ``floor_fraction`` (floor
    time / simulation time, goal >= 0.8) uses process CPU time, which other processes on a
    shared machine disturb less than wall time; the ``*_wall_s`` entries are wall times.
    """
    t0 = time.perf_counter()
    model = build_model(scenario, seed)
    t1, c1 = time.perf_counter(), time.process_time()
    sim = DriveSim(scenario, seed, model=model)
    total = int(round(sim.duration / sim.dt)) + 1
    sim.advance_steps(total - sim.n_samples)
    t2, c2 = time.perf_counter(), time.process_time()
    sim.truth()
    t3 = time.perf_counter()
    # Floor: same model and command sequence, plain mj_step.
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(SETTLED_KEY).id)
    car = Car(model)
    ends = [k for k, *_ in sim.commands[1:]] + [total]
    t4, c4 = time.perf_counter(), time.process_time()
    for (k, sl, sr, drive, brake), end in zip(sim.commands, ends, strict=True):
        car.set_controls(data, sl, sr, drive)
        car.set_brake(model, brake)
        mujoco.mj_step(model, data, nstep=end - k)
    t5, c5 = time.perf_counter(), time.process_time()
    final = np.empty(car.nstate)
    mujoco.mj_getState(model, data, final, _FULL)
    sim_s = total * sim.dt
    cpu, floor_cpu = c2 - c1, c5 - c4
    return {
        "steps": float(total),
        "sim_time_s": sim_s,
        "build_s": t1 - t0,
        "wall_s": t2 - t1,
        "cpu_s": cpu,
        "truth_s": t3 - t2,
        "rtf": sim_s / cpu,
        "us_per_step": cpu / total * 1e6,
        "floor_wall_s": t5 - t4,
        "floor_cpu_s": floor_cpu,
        "floor_rtf": sim_s / floor_cpu,
        "floor_us_per_step": floor_cpu / total * 1e6,
        "floor_fraction": floor_cpu / cpu,
        "python_us_per_control": (cpu - floor_cpu) / len(sim.commands) * 1e6,
        "replay_identical": float(np.array_equal(final, sim._state[total])),
    }
