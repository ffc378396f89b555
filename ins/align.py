"""Coarse alignment from a static window: levelling (paper eq. 2-4) and gyrocompassing (eq. 5-7).

At rest the accelerometers read ``f_b = -C_bn g_n`` and the gyros ``omega_ib_b = C_bn
omega_ie_n``. Averaging a static window gives roll and pitch from the specific force and,
after levelling the averaged rate, yaw from the horizontal Earth rate. Every angle comes
with its 1-sigma uncertainty predicted from the sensor error model (bias, noise, scale
factor) by first-order propagation, evaluated at the *nominal* signals (gravity and the
Earth rate), not at the measured ones, so a bias-dominated gyro cannot make the
prediction look good.

Gyrocompassing needs the gyro error well below the horizontal Earth rate
``RATE cos(lat)`` (0.0033 deg/s at 37 N). With low-cost gyros (bias 0.3-1 deg/s) the
predicted yaw sigma is hundreds of times larger than 90 deg: such an alignment is
returned with ``usable = False`` and the reason; use :func:`align_known_heading` instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ins import attitude, earth
from ins.imu_model import ImuErrorModel

Array = NDArray[np.float64]

#: Default limit on the predicted yaw sigma above which gyrocompassing is declared unusable.
MAX_SIGMA_YAW = np.deg2rad(20.0)
#: A standing vehicle's own mean rotation over a static window that the static check allows
#: beyond the Earth rate and the gyro's errors, rad/s (0.01 deg/s): a car settles on its
#: springs (an error-free gyro read 0.0045 deg/s over the bench car's first 15 s, the
#: Earth rate there being 0.0042).
STANDING_RATE = np.deg2rad(0.01)


@dataclass(frozen=True)
class Alignment:
    """Initial attitude with 1-sigma uncertainties, rad (3-2-1 Euler, ``C_nb``).

    ``sigma_yaw`` is the linearised prediction; values above ~60 deg mean the heading is
    uninformative (a heading uniform on the circle has a standard deviation of 104 deg).
    ``usable`` is False, with a one-line ``reason``, when the window is not static or the
    heading cannot be determined; ``method`` is ``"gyrocompass"`` or ``"known_heading"``.
    """

    roll: float
    pitch: float
    yaw: float
    sigma_roll: float
    sigma_pitch: float
    sigma_yaw: float
    usable: bool
    reason: str
    method: str

    @property
    def rpy(self) -> Array:
        """(roll, pitch, yaw), rad, shape (3,)."""
        return np.array([self.roll, self.pitch, self.yaw])

    @property
    def sigma_rpy(self) -> Array:
        """1-sigma (roll, pitch, yaw), rad, shape (3,)."""
        return np.array([self.sigma_roll, self.sigma_pitch, self.sigma_yaw])

    @property
    def q_nb(self) -> Array:
        """Attitude quaternion body FRD -> NED, shape (4,)."""
        return attitude.quat_from_euler(self.roll, self.pitch, self.yaw)

    @property
    def C_nb(self) -> Array:  # noqa: N802  (frame-named, as in the conventions)
        """Direction cosine matrix body FRD -> NED, shape (3, 3)."""
        return attitude.dcm_from_euler(self.roll, self.pitch, self.yaw)


def level(f_b: ArrayLike) -> tuple[float, float]:
    """Roll and pitch (rad) from the mean specific force ``f_b`` (3,) m/s^2 at rest.

    Paper eq. 2-4 in the physically right form for FRD with ``f = -g`` at rest:
    ``roll = atan2(-f_y, -f_z)``, ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))``. (Eq. 4 as
    printed has ``f_x`` where ``f_y`` belongs.)
    """
    fx, fy, fz = np.asarray(f_b, dtype=float).reshape(3)
    return float(np.arctan2(-fy, -fz)), float(np.arctan2(fx, np.hypot(fy, fz)))


def gyrocompass(omega_ib_b: ArrayLike, roll: float, pitch: float) -> float:
    """Yaw (rad) from the mean rate ``omega_ib_b`` (3,) rad/s at rest (paper eq. 5-7).

    The rate is levelled, ``w_l = Ry(pitch) Rx(roll) omega_ib_b``; at rest ``w_l =
    RATE (cos(lat) cos(yaw), -cos(lat) sin(yaw), -sin(lat))`` so ``yaw = atan2(-w_ly, w_lx)``.
    """
    w = np.asarray(omega_ib_b, dtype=float).reshape(3)
    w_l = attitude.dcm_from_euler(roll, pitch, 0.0) @ w
    return float(np.arctan2(-w_l[1], w_l[0]))


def _angles(p: Array) -> Array:
    """(roll, pitch, yaw) from the stacked means (omega_ib_b, f_b), shape (6,)."""
    r, pt = level(p[3:])
    return np.array([r, pt, gyrocompass(p[:3], r, pt)])


def window_sigmas(
    error_model: ImuErrorModel, duration_s: float, omega_ib_b: ArrayLike, f_b: ArrayLike
) -> tuple[Array, Array]:
    """1-sigma errors of the window means of gyro (rad/s) and accelerometer (m/s^2), (3,) each.

    Per axis: turn-on bias and bias drift (both constant over a short window), white noise
    averaged over the window (``density / sqrt(duration)``), scale factor on the nominal
    signal ``omega_ib_b``/``f_b``.
    """
    em = error_model
    dur = float(duration_s)
    g = np.asarray(em.gyro_bias_turn_on_rad_s) ** 2 + np.asarray(em.gyro_bias_drift_rad_s) ** 2
    g = g + np.asarray(em.gyro_noise_density_rad_s_rthz) ** 2 / dur
    g = g + (np.asarray(em.gyro_scale_factor_ppm) * 1e-6 * np.asarray(omega_ib_b)) ** 2
    a = np.asarray(em.accel_bias_turn_on_m_s2) ** 2 + np.asarray(em.accel_bias_drift_m_s2) ** 2
    a = a + np.asarray(em.accel_noise_density_m_s2_rthz) ** 2 / dur
    a = a + (np.asarray(em.accel_scale_factor_ppm) * 1e-6 * np.asarray(f_b)) ** 2
    return np.sqrt(g), np.sqrt(a)


def _predicted_sigmas(
    rpy: Array, lat: float, alt: float, error_model: ImuErrorModel, duration_s: float
) -> Array:
    """Linearised 1-sigma (roll, pitch, yaw) at the nominal static signals of attitude ``rpy``."""
    c_bn = attitude.dcm_from_euler(*rpy).T
    w0 = c_bn @ earth.omega_ie_n(lat)
    f0 = -c_bn @ earth.gravity_n(lat, alt)
    sg, sa = window_sigmas(error_model, duration_s, w0, f0)
    p0 = np.r_[w0, f0]
    h = np.r_[np.full(3, 1e-4 * earth.RATE), np.full(3, 1e-6 * earth.G0)]
    jac = np.empty((3, 6))
    for k in range(6):
        dp = np.zeros(6)
        dp[k] = h[k]
        jac[:, k] = attitude.wrap_angle(_angles(p0 + dp) - _angles(p0 - dp)) / (2 * h[k])
    cov = jac @ np.diag(np.r_[sg, sa] ** 2) @ jac.T
    return np.sqrt(np.diag(cov))


def _window(
    gyro: ArrayLike | None, accel: ArrayLike, rate_hz: float
) -> tuple[Array | None, Array, float]:
    accel = np.asarray(accel, dtype=float)
    if accel.ndim != 2 or accel.shape[1] != 3 or len(accel) < 1:
        raise ValueError(
            f"alignment window: accel has shape {accel.shape}: expected (n, 3), n >= 1"
        )
    if not rate_hz > 0:
        raise ValueError(f"alignment: rate_hz = {rate_hz}: expected a number > 0")
    if gyro is not None:
        gyro = np.asarray(gyro, dtype=float)
        if gyro.shape != accel.shape:
            raise ValueError(
                f"alignment window: gyro shape {gyro.shape} != accel shape {accel.shape}"
            )
        if not np.all(np.isfinite(gyro)):
            raise ValueError("alignment window: gyro samples are not all finite")
    if not np.all(np.isfinite(accel)):
        raise ValueError("alignment window: accel samples are not all finite")
    return gyro, accel, len(accel) / float(rate_hz)


def _static_check(
    f_mean: Array, w_mean: Array | None, lat: float, alt: float, sg: Array, sa: Array
) -> str:
    """Return "" if the window means look static, else the reason (gross motion only).

    ``|mean f|`` must match gravity within 5 sigma + 2 % and ``|mean omega|`` must not
    exceed the Earth rate by more than 5 sigma + :data:`STANDING_RATE`; a horizontal
    acceleration ``a`` changes ``|f|`` only by ``a^2 / 2g``, so this is a sanity check, not a
    motion detector.
    """
    g = float(earth.gravity(lat, alt))
    fn = float(np.linalg.norm(f_mean))
    tol_f = 5.0 * float(np.linalg.norm(sa)) + 0.02 * g
    if abs(fn - g) > tol_f:
        # A log's unit read as another's leaves a static mean off by exactly that factor.
        unit = ""
        if abs(fn * earth.G0 - g) <= tol_f:
            unit = " or the accelerometer in g, read as m/s^2?"
        elif abs(fn / earth.G0 - g) <= tol_f:
            unit = " or the accelerometer in m/s^2, read as g?"
        return (
            f"mean specific force {fn:.4f} m/s^2 differs from gravity {g:.4f} m/s^2"
            f" by more than {tol_f:.3g}: not static{unit or '?'}"
        )
    if w_mean is not None:
        wn = float(np.linalg.norm(w_mean))
        tol_w = earth.RATE + 5.0 * float(np.linalg.norm(sg)) + STANDING_RATE
        if wn > tol_w:
            unit = " or the gyro in deg/s, read as rad/s?" if np.deg2rad(wn) <= tol_w else "?"
            return (
                f"mean rate {np.rad2deg(wn):.4g} deg/s exceeds Earth rate + 5 sigma +"
                f" {np.rad2deg(STANDING_RATE):g} deg/s ({np.rad2deg(tol_w):.3g} deg/s): not"
                f" static{unit}"
            )
    return ""


def coarse_align(
    gyro: ArrayLike,
    accel: ArrayLike,
    lat: float,
    *,
    error_model: ImuErrorModel,
    rate_hz: float,
    alt: float = 0.0,
    max_sigma_yaw: float = MAX_SIGMA_YAW,
) -> Alignment:
    """Level and gyrocompass on a static window ``gyro``/``accel`` (n, 3) sampled at ``rate_hz``.

    ``lat`` (rad), ``alt`` (m) of the site. ``usable`` is False if the window is not static
    or the predicted ``sigma_yaw`` exceeds ``max_sigma_yaw`` (rad, default 20 deg, about where
    a linearised error-state filter stops coping with the initial heading error).
    """
    g_arr, a_arr, dur = _window(gyro, accel, rate_hz)
    if g_arr is None:
        raise ValueError("alignment window: gyro samples required for gyrocompassing")
    w_mean, f_mean = g_arr.mean(axis=0), a_arr.mean(axis=0)
    roll, pitch = level(f_mean)
    yaw = gyrocompass(w_mean, roll, pitch)
    s_r, s_p, s_y = _predicted_sigmas(np.array([roll, pitch, yaw]), lat, alt, error_model, dur)
    sg, sa = window_sigmas(error_model, dur, np.zeros(3), f_mean)
    reason = _static_check(f_mean, w_mean, lat, alt, sg, sa)
    if not reason and s_y > max_sigma_yaw:
        h_rate = earth.RATE * np.cos(lat) / earth.DPH_TO_RPS
        reason = (
            f"gyrocompassing: predicted yaw sigma {np.rad2deg(s_y):.3g} deg"
            f" > {np.rad2deg(max_sigma_yaw):.3g} deg (gyro error"
            f" {np.max(sg) / earth.DPH_TO_RPS:.3g} deg/h vs horizontal Earth rate"
            f" {h_rate:.3g} deg/h)"
        )
    return Alignment(
        float(roll),
        float(pitch),
        float(yaw),
        float(s_r),
        float(s_p),
        float(s_y),
        not reason,
        reason,
        "gyrocompass",
    )


def align_known_heading(
    accel: ArrayLike,
    yaw: float,
    sigma_yaw: float,
    lat: float,
    *,
    error_model: ImuErrorModel,
    rate_hz: float,
    alt: float = 0.0,
    gyro: ArrayLike | None = None,
) -> Alignment:
    """Level on a static window ``accel`` (n, 3) and take the yaw (rad) given with ``sigma_yaw``.

    For example the surveyed direction of the first leg, when gyrocompassing is unusable.
    With the window's ``gyro`` (n, 3), its mean rate is checked too, as gyrocompassing
    checks it (a gyro in deg/s read as rad/s navigated 4770 m off on a static log).
    """
    if not (np.isfinite(yaw) and sigma_yaw >= 0):
        raise ValueError(
            f"known heading: yaw = {yaw}, sigma_yaw = {sigma_yaw}: expected finite, sigma >= 0"
        )
    g_arr, a_arr, dur = _window(gyro, accel, rate_hz)
    f_mean = a_arr.mean(axis=0)
    roll, pitch = level(f_mean)
    s_r, s_p, _ = _predicted_sigmas(np.array([roll, pitch, yaw]), lat, alt, error_model, dur)
    sg, sa = window_sigmas(error_model, dur, np.zeros(3), f_mean)
    w_mean = None if g_arr is None else g_arr.mean(axis=0)
    reason = _static_check(f_mean, w_mean, lat, alt, sg, sa)
    yaw = float(attitude.wrap_angle(yaw))
    return Alignment(
        float(roll),
        float(pitch),
        yaw,
        float(s_r),
        float(s_p),
        float(sigma_yaw),
        not reason,
        reason,
        "known_heading",
    )
