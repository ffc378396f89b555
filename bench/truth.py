"""Ground truth of a drive at the physics rate (contract: notes/TRUTH_CONTRACT.md).

Sample k is the discrete MuJoCo state at ``t[k] = k * dt`` (the state before step k+1),
of the car's ``imu`` site (body FRD). NED quantities are relative to the start mark and
converted from MuJoCo's ENU world only through :mod:`bench.frames`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from bench import frames
from bench.config import steps_per_sample
from bench.driver import CORNER_STOP, PHASES, STANDSTILL
from ins import attitude, earth
from ins.atomic import atomic_write
from ins.io import TRAJECTORY_COLUMNS, TRAJECTORY_FORMATS, TRAJECTORY_UNITS

Array = NDArray[np.float64]

#: truth.csv columns, units and formats: those of nav.csv (:mod:`ins.io`), so the two compare.
CSV_COLUMNS = TRAJECTORY_COLUMNS
CSV_UNITS = TRAJECTORY_UNITS
_CSV_FORMATS = TRAJECTORY_FORMATS


@dataclass(frozen=True)
class Truth:
    """Ground truth of the IMU site, N samples at ``t = k * dt``.

    Per sample (leading axis N): ``t`` s; ``pos_n`` (N, 3) m NED from the start mark;
    ``v_n`` (N, 3) m/s; ``q_nb`` (N, 4) [w, x, y, z] body FRD -> NED; ``omega_nb_b`` (N, 3)
    rad/s, body rate relative to the flat world in body axes; ``gyro_mj_b`` / ``accel_mj_b``
    (N, 3) MuJoCo's ``gyro`` (rad/s) and ``accelerometer`` (specific force, m/s^2) at the
    site; ``wheel_angle`` / ``wheel_rate`` (N, 4) rad, rad/s, wheels FL, FR, RL, RR;
    ``steer_angle`` (N, 2) rad, front-left and front-right steer hinges (+ left);
    ``phase`` (N,) int8 codes into :data:`bench.driver.PHASES`; ``lla`` (N, 3) lat (rad),
    lon (rad), alt (m). Constants: ``dt`` s; ``site_lla`` (3,) of the start mark;
    ``g_mujoco`` m/s^2, MuJoCo's gravity magnitude.
    """

    dt: float
    t: Array
    pos_n: Array
    v_n: Array
    q_nb: Array
    omega_nb_b: Array
    gyro_mj_b: Array
    accel_mj_b: Array
    wheel_angle: Array
    wheel_rate: Array
    steer_angle: Array
    phase: NDArray[np.int8]
    lla: Array
    site_lla: Array
    g_mujoco: float

    def __len__(self) -> int:
        return len(self.t)

    @property
    def rpy(self) -> Array:
        """Roll, pitch, yaw (rad), shape (N, 3), from ``q_nb`` (3-2-1)."""
        return attitude.euler_from_quat(self.q_nb)

    @property
    def at_rest(self) -> NDArray[np.bool_]:
        """Samples planned at rest and settled (standstill or corner stop), shape (N,)."""
        return (self.phase == STANDSTILL) | (self.phase == CORNER_STOP)

    def phase_mask(self, name: str) -> NDArray[np.bool_]:
        """Return the mask of samples in the phase ``name`` (one of :data:`bench.driver.PHASES`)."""
        if name not in PHASES:
            raise ValueError(f"phase = {name!r}: expected one of {', '.join(PHASES)}")
        return self.phase == PHASES.index(name)


#: Fields with one row per sample (everything decimate slices).
PER_SAMPLE = tuple(
    f.name for f in dataclasses.fields(Truth) if f.name not in ("dt", "site_lla", "g_mujoco")
)


def make_truth(
    dt: float,
    site_lla: Array,
    g_mujoco: float,
    *,
    imu_pos_w: Array,
    imu_quat_w: Array,
    imu_linvel_w: Array,
    imu_angvel_w: Array,
    gyro: Array,
    accel: Array,
    wheel_angle: Array,
    wheel_rate: Array,
    steer_angle: Array,
    phase: NDArray[np.int8],
) -> Truth:
    """Truth from MuJoCo's world-frame (ENU) site sensors ``(N, 3)``/``(N, 4)`` and the rest."""
    n = len(imu_pos_w)
    q_nb = frames.q_nb_from_world(imu_quat_w)
    pos_n = frames.ned_from_world(imu_pos_w)
    # Site angular velocity resolved in the site (body) axes: q_ws^-1 omega_w.
    omega_b = attitude.quat_rotate(attitude.quat_conj(imu_quat_w), imu_angvel_w)
    site = np.asarray(site_lla, dtype=float)
    return Truth(
        dt=float(dt),
        t=np.arange(n) * dt,
        pos_n=pos_n,
        v_n=frames.ned_from_world(imu_linvel_w),
        q_nb=q_nb,
        omega_nb_b=omega_b,
        gyro_mj_b=np.array(gyro, dtype=float),
        accel_mj_b=np.array(accel, dtype=float),
        wheel_angle=np.array(wheel_angle, dtype=float),
        wheel_rate=np.array(wheel_rate, dtype=float),
        steer_angle=np.array(steer_angle, dtype=float),
        phase=np.asarray(phase, dtype=np.int8),
        lla=earth.lla_from_ned(site[0], site[1], site[2], pos_n),
        site_lla=site,
        g_mujoco=float(g_mujoco),
    )


def decimate(truth: Truth, rate_hz: float) -> Truth:
    """Every k-th sample, ``k = round(1 / (rate_hz * dt))``, t = 0 included."""
    if not rate_hz > 0.0:
        raise ValueError(f"rate_hz = {rate_hz!r}: expected a number > 0")
    k = steps_per_sample(rate_hz, truth.dt)
    if not k:
        raise ValueError(
            f"rate_hz = {rate_hz:g}: expected a divisor of the physics rate {1.0 / truth.dt:g} Hz"
        )
    sliced = {name: getattr(truth, name)[::k] for name in PER_SAMPLE}
    return dataclasses.replace(truth, dt=k * truth.dt, **sliced)


def truth_track(truth: Truth) -> dict[str, Array]:
    """Return the view of a :class:`Truth` that :mod:`ins.scoring` takes."""
    return {
        "t": truth.t,
        "lat": truth.lla[:, 0],
        "lon": truth.lla[:, 1],
        "alt": truth.lla[:, 2],
        "q_nb": truth.q_nb,
    }


def csv_table(truth: Truth) -> Array:
    """Return the truth.csv rows ``(N, 13)`` in CSV units (:data:`CSV_UNITS`)."""
    rad_to_deg = earth.RAD_TO_DEG
    return np.column_stack(
        [
            truth.t,
            truth.lla[:, 0] * rad_to_deg,
            truth.lla[:, 1] * rad_to_deg,
            truth.lla[:, 2],
            truth.v_n,
            truth.rpy * rad_to_deg,
            truth.pos_n,
        ]
    )


def write_truth_csv(path: str | Path, truth: Truth) -> Path:
    """Write truth.csv (header :data:`CSV_COLUMNS`) atomically (:func:`ins.atomic.atomic_write`)."""
    table = csv_table(truth)
    header = ",".join(CSV_COLUMNS)
    return atomic_write(
        path,
        lambda fh: np.savetxt(
            fh, table, fmt=_CSV_FORMATS, delimiter=",", header=header, comments=""
        ),
    )
