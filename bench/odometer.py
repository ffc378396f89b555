"""Rear-wheel encoder odometer: MuJoCo wheel angles to 20 Hz forward-speed samples.

Stages, each a pure function of the truth and a seeded stream:

1. encoder: ``ticks(t) = floor((theta(t) + phi) N / 2 pi)`` with ``N`` ticks per
   revolution and a random mounting phase ``phi`` per wheel (wheel spin hinges are
   positive rolling forward, ``models/car.xml``);
2. sampling at ``T_j = j / rate_hz`` (the IMU stamps), the tick difference over
   ``(T_{j-1}, T_j]``;
3. speed ``2 pi dticks / N * r_assumed / (T_j - T_{j-1})`` per wheel, averaged over the
   rear wheels; ``r_assumed = r (1 + e)`` with a per-run, per-wheel relative radius
   error ``e ~ N(0, radius_error_rel^2)`` (tyre pressure, load, wear).

The sample is the mean speed over the interval ending at its stamp. Its white part is the
quantisation, ``sqrt(1/12) 2 pi r / (N dt)`` for the mean of two wheels (each difference
of two uniform roundings has variance 1/6 tick^2), and the fluctuation of the rolling
radius with the bounce, :data:`SIGMA_PER_SPEED` times the speed; the radius error is a
scale factor the 15-state filter does not estimate: it is not white, so
:func:`speed_sigma` leaves it out and :func:`scale_sigma` gives it separately
(``OdometerData.scale_sigma``), for the filter's consider noise on the position. Wheel
slip of the driven rear wheels is in the truth, not in this model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bench.config import ConfigError, check_lever, param
from bench.rng import stream

Array = NDArray[np.float64]

WHEELS = ("FL", "FR", "RL", "RR")
#: Geometry of models/car.xml (chassis x fwd, y left, z up; imu site at (-0.25, 0, 0.2),
#: rear wheel centres at (-1.25, +-0.75, 0), wheel radius 0.30 m), in body FRD from the IMU:
#: the rear-axle centre (odometer point) and its ground contact (non-holonomic point), m.
REAR_AXLE_LEVER_B = (-1.0, 0.0, 0.2)
REAR_CONTACT_LEVER_B = (-1.0, 0.0, 0.5)
WHEEL_RADIUS_M = 0.30


@dataclass(frozen=True)
class OdometerConfig:
    """The encoder odometer."""

    ticks_per_rev: int = param(
        1024, "encoder ticks per wheel revolution (chosen: incremental encoder)", ge=1
    )
    rate_hz: float = param(20.0, "output rate (the IMU rate)", unit="Hz", gt=0.0)
    radius_error_rel: float = param(
        0.005, "1-sigma relative error of the assumed wheel radius", ge=0.0, lt=0.5
    )
    wheels: tuple[str, ...] = param(("RL", "RR"), "wheels averaged (rear: the paper's car)")
    lever_b: tuple[float, float, float] = param(
        REAR_AXLE_LEVER_B, "IMU to the midpoint of the averaged wheel centres, body FRD", unit="m"
    )

    def validate(self) -> None:
        """Check the wheels (known, each once) and the lever arm, on load."""
        w = self.wheels
        if not w or any(x not in WHEELS for x in w) or len(set(w)) != len(w):
            raise ConfigError(
                "odometer.wheels", list(w), f"distinct names from {', '.join(WHEELS)}"
            )
        check_lever("odometer.lever_b", self.lever_b)


@dataclass(frozen=True)
class OdometerSamples:
    """Speed samples: ``t`` (m,) s, ``speed`` (m,) m/s, ``sigma`` (m,) m/s, ``ticks`` (m, k)."""

    t: Array
    speed: Array
    sigma: Array
    ticks: NDArray[np.int64]
    radius_error: Array  #: (k,) relative radius error of each used wheel (the truth of it)
    lever_b: tuple[float, float, float]


#: 1-sigma speed noise per m/s of speed beyond the ticks: the bench car's rolling radius
#: fluctuates with the bounce (slip_fit's ``sigma_per_speed``, seeds 1-10: 0.0006-0.0018,
#: median 0.0012).
SIGMA_PER_SPEED = 0.0012


def speed_sigma(config: OdometerConfig, wheel_radius_m: float, speed: ArrayLike) -> Array:
    """1-sigma (m/s) of the white part of a speed sample, per sample.

    The tick quantisation, and :data:`SIGMA_PER_SPEED` times the measured speed.
    """
    dt = 1.0 / config.rate_hz
    k = len(config.wheels)
    q = 2.0 * np.pi * wheel_radius_m / (config.ticks_per_rev * dt) * np.sqrt(1.0 / 6.0 / k)
    return np.hypot(q, SIGMA_PER_SPEED * np.abs(np.asarray(speed, float)))


def scale_sigma(config: OdometerConfig) -> float:
    """1-sigma relative scale error of the averaged speed: ``e / sqrt(k)`` for k wheels."""
    return config.radius_error_rel / np.sqrt(len(config.wheels))


def tick_sigma(config: OdometerConfig, wheel_radius_m: float) -> float:
    """1-sigma (m) of the wheel-averaged distance's rounding at one reading.

    One tick is ``2 pi r / N`` of distance and its rounding is uniform (variance 1/12
    tick^2), averaged over k wheels: ``2 pi r / (N sqrt(12 k))``. A speed's quantisation is
    the difference of two of them over the interval (:func:`speed_sigma`'s
    ``sqrt(2) tick_sigma / T``).
    """
    k = len(config.wheels)
    return float(2.0 * np.pi * wheel_radius_m / config.ticks_per_rev / np.sqrt(12.0 * k))


def odometer_samples(
    t: ArrayLike, wheel_angle: ArrayLike, wheel_radius_m: float, config: OdometerConfig, seed: int
) -> OdometerSamples:
    """Compute encoder speeds from physics-rate ``t`` (N,) s and ``wheel_angle`` (N, 4) rad."""
    t = np.asarray(t, float)
    ang = np.asarray(wheel_angle, float)
    if ang.shape != (t.size, 4):
        raise ValueError(f"wheel_angle: shape {ang.shape}, expected ({t.size}, 4) (FL, FR, RL, RR)")
    config.validate()  # built in code, not loaded: its wheels and lever arm unchecked
    if not wheel_radius_m > 0:
        raise ValueError(f"wheel_radius_m = {wheel_radius_m!r}: expected a number > 0")
    cols = [WHEELS.index(w) for w in config.wheels]
    phase = np.array(
        [stream(seed, "odometer", "phase", w).uniform(0.0, 2 * np.pi) for w in config.wheels]
    )
    err = np.array(
        [
            stream(seed, "odometer", "radius", w).normal(0.0, config.radius_error_rel)
            for w in config.wheels
        ]
    )
    dt_phys = float(np.median(np.diff(t)))
    period = 1.0 / config.rate_hz
    j = np.arange(0, int(np.floor((t[-1] - t[0]) / period + 1e-9)) + 1)
    stamps = t[0] + j * period
    k = np.clip(np.round((stamps - t[0]) / dt_phys).astype(np.int64), 0, t.size - 1)
    ticks = np.floor((ang[k][:, cols] + phase) * config.ticks_per_rev / (2 * np.pi)).astype(
        np.int64
    )
    dticks = np.diff(ticks, axis=0)
    dtheta = dticks * (2 * np.pi / config.ticks_per_rev)
    speed = np.mean(dtheta * wheel_radius_m * (1.0 + err), axis=1) / np.diff(stamps)
    return OdometerSamples(
        stamps[1:],
        speed,
        speed_sigma(config, wheel_radius_m, speed),
        ticks[1:],
        err,
        tuple(config.lever_b),
    )


def equivalent_white_sigma(x: ArrayLike, dt: float, max_lag_s: float = 5.0) -> float:
    """Std of the white noise at step ``dt`` that acts on a filter like the coloured ``x``.

    A stationary error with std ``s`` and autocorrelation ``rho_k`` has the low-frequency
    density ``s^2 (1 + 2 sum rho_k) dt``; white samples at ``dt`` with that density have
    ``sigma = s sqrt(1 + 2 sum_k rho_k)`` (sum up to the first negative lag, ``max_lag_s``).
    ``x`` (n,) samples at ``dt`` (s); its mean is kept in ``s`` (a bias counts as error).
    """
    x = np.asarray(x, float)
    if x.size == 0:
        return float("nan")
    s2 = float(np.mean(x * x))
    if s2 == 0.0:
        return 0.0
    xc = x - x.mean()
    v = float(np.mean(xc * xc)) or 1.0
    acc = 0.0
    for k in range(1, min(int(max_lag_s / dt), x.size - 1)):
        rho = float(np.mean(xc[:-k] * xc[k:])) / v
        if rho <= 0.0:
            break
        acc += rho
    return float(np.sqrt(s2 * (1.0 + 2.0 * acc)))


def constraint_stats(truth, rate_hz: float = 20.0, lever_b=REAR_CONTACT_LEVER_B) -> dict:
    """Measure what the car really does at its constraints (a :class:`bench.truth.Truth`).

    At ``rate_hz`` samples: the standstill velocity of the IMU (sway; per NED axis, m/s)
    and the lateral and vertical velocity of the NHC point ``lever_b`` while driving
    (tyre slip, bounce), each as rms and as :func:`equivalent_white_sigma` (the ZUPT/NHC
    measurement sigma of a filter that applies them at every sample); and the lateral slip
    per ``omega_z v_x`` (s), least squares, with the rms it leaves; and
    ``nhc_vertical_fit_m_s`` (a, b): the vertical rms as ``a + b speed`` (bounce).
    """
    from ins.attitude import dcm_from_quat

    step = max(1, int(round(1.0 / (rate_hz * truth.dt))))
    dt = step * truth.dt
    C = dcm_from_quat(truth.q_nb[::step])
    v_n = truth.v_n[::step]
    v_b = np.einsum("nji,nj->ni", C, v_n) + np.cross(truth.omega_nb_b[::step], lever_b)
    speed = np.linalg.norm(v_n, axis=1)
    still, moving = speed < 0.01, speed > 0.1
    out = {"dt_s": dt}
    out["still_rms_m_s"] = (
        np.sqrt(np.mean(v_n[still] ** 2, axis=0)).tolist() if still.any() else [np.nan] * 3
    )
    out["still_white_m_s"] = [equivalent_white_sigma(v_n[still, i], dt) for i in range(3)]
    for i, name in ((1, "lateral"), (2, "vertical")):
        out[f"nhc_{name}_rms_m_s"] = float(np.sqrt(np.mean(v_b[moving, i] ** 2)))
        out[f"nhc_{name}_white_m_s"] = equivalent_white_sigma(v_b[moving, i], dt)
    # Bounce grows with speed: the vertical rms per 0.5 m/s speed bin, fitted by a + b
    # speed (weighted by the bin counts; the filter's nhc_sigma_m_s[1], nhc_sigma_per_speed[1]).
    edges = np.arange(0.0, float(speed.max()) + 0.5, 0.5)
    rows = []
    for lo in edges:
        w = moving & (speed >= lo) & (speed < lo + 0.5)
        if w.sum() >= 10:
            rows.append((w.sum(), speed[w].mean(), np.sqrt(np.mean(v_b[w, 2] ** 2))))
    if len(rows) >= 2:
        cnt, sp, rms = (np.array(c) for c in zip(*rows, strict=True))
        A = np.column_stack([np.ones_like(sp), sp]) * np.sqrt(cnt)[:, None]
        coef, *_ = np.linalg.lstsq(A, rms * np.sqrt(cnt), rcond=None)
        out["nhc_vertical_fit_m_s"] = [float(coef[0]), float(coef[1])]
    else:
        out["nhc_vertical_fit_m_s"] = [float("nan"), float("nan")]
    # Tyre slip: the lateral velocity of the NHC point per omega_z v_x (least squares; the
    # filter's nhc_slip_s), and what remains of it.
    x = truth.omega_nb_b[::step, 2] * np.einsum("nji,nj->ni", C, v_n)[:, 0]
    lat = v_b[moving, 1]
    slip = float(np.dot(x[moving], lat) / max(np.dot(x[moving], x[moving]), 1e-12))
    out["nhc_slip_s"] = slip
    out["nhc_lateral_after_slip_rms_m_s"] = float(np.sqrt(np.mean((lat - slip * x[moving]) ** 2)))
    return out


def slip_fit(t_odo: ArrayLike, speed: ArrayLike, truth, lever_b=REAR_AXLE_LEVER_B) -> dict:
    """Least-squares ``speed = (1 + e) v_x + slip a_x + c`` of odometer samples on the truth.

    ``t_odo``/``speed`` (m,) the odometer's interval-mean speeds; ``v_x`` the true interval
    mean forward speed of the point ``lever_b`` and ``a_x`` its rate, over samples moving
    faster than 0.5 m/s. Returns the scale error ``e``, the slip per forward acceleration
    (s, the filter's ``odo_slip_s``), the offset and the rms left, and that rms split as
    ``white_m_s^2 + (sigma_per_speed v_x)^2`` (the tick quantisation, and the rolling
    radius's fluctuation with the bounce: :data:`SIGMA_PER_SPEED`).

    ``v_x`` is the mean of the piecewise-linear speed through the recorded states: the
    velocity path that the IMU truth describes (:mod:`bench.inertial`), so the INS's
    too, and what the filter's odometer model predicts from. The wheel angles, like every
    MuJoCo position, advance with each step's new velocity: half a physics step (1 ms at
    2 ms) ahead of that path, which is ``a_x dt / 2`` more speed. The slip fitted here
    holds it (seeds 1-10: 2.5-3.2 ms, median 2.9 ms; seeds 1-5 against the wheels' own
    discrete path: 1.5-2.1 ms).
    """
    from ins.attitude import dcm_from_quat

    t_odo, speed = np.asarray(t_odo, float), np.asarray(speed, float)
    C = dcm_from_quat(truth.q_nb)
    fwd = np.einsum("nji,nj->ni", C, truth.v_n)[:, 0] + np.cross(truth.omega_nb_b, lever_b)[:, 0]
    cs = np.r_[0.0, np.cumsum(0.5 * (fwd[1:] + fwd[:-1]))]  # trapezoid, state 0 to j
    k = np.round(t_odo / truth.dt).astype(int)
    step = max(1, int(round(float(np.median(np.diff(t_odo))) / truth.dt)))
    # the mean speed from state k - step to state k
    ok = (k - step >= 0) & (k < cs.size)
    vm = (cs[k[ok]] - cs[k[ok] - step]) / step
    a = np.gradient(vm, step * truth.dt)
    z = speed[ok]
    mov = vm > 0.5
    A = np.column_stack([vm[mov], a[mov], np.ones(mov.sum())])
    coef, *_ = np.linalg.lstsq(A, z[mov], rcond=None)
    res = z[mov] - A @ coef
    rms = float(np.sqrt(np.mean(res**2)))
    # What is left grows with speed: res^2 = s0^2 + (c v)^2, least squares on v^2.
    B = np.column_stack([np.ones(mov.sum()), vm[mov] ** 2])
    (s0_2, c2), *_ = np.linalg.lstsq(B, res**2, rcond=None)
    return {"scale_error": float(coef[0] - 1.0), "slip_s": float(coef[1]),
            "offset_m_s": float(coef[2]), "rms_m_s": rms,
            "white_m_s": float(np.sqrt(max(s0_2, 0.0))),
            "sigma_per_speed": float(np.sqrt(max(c2, 0.0)))}  # fmt: skip


def emit(
    truth, seed: int, config: OdometerConfig | None = None, wheel_radius_m: float = WHEEL_RADIUS_M
):
    """Odometer measurements of a :class:`bench.truth.Truth` as :class:`ins.aids.OdometerData`."""
    from ins.aids import OdometerData

    cfg = OdometerConfig() if config is None else config
    s = odometer_samples(truth.t, truth.wheel_angle, wheel_radius_m, cfg, seed)
    return OdometerData(
        s.t, s.speed, s.sigma, s.lever_b, scale_sigma=scale_sigma(cfg),
        tick_sigma_m=tick_sigma(cfg, wheel_radius_m),
    )
