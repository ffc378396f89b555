"""The 15-state error-state model of the navigation filter (paper eq. 16-19).

Error state ``dx`` (15,), all small:

=========  =====  ====================================================================
dr         0:3    position error, NED metres: ``[(lat^ - lat)(M^+h^), (lon^ - lon)(N^+h^)
                  cos lat^, -(h^ - h)]`` (estimate minus truth, radii at the estimate)
dv         3:6    velocity error ``v^_n - v_n``, m/s
psi        6:9    misalignment, rad: ``C^_nb = exp(-[psi x]) C_nb`` (Titterton's phi-angle
                  form; C^ is the computed attitude in the computed frame)
db_a       9:12   residual accelerometer bias ``b_a - b^_a``, m/s^2 (random constant)
db_g       12:15  residual gyro bias ``b_g - b^_g``, rad/s (first-order Gauss-Markov)
=========  =====  ====================================================================

Continuous model ``d(dx)/dt = F dx + G w``, the exact linearisation of the mechanization of
:mod:`ins.strapdown` (checked against finite differences in the tests). With
``T = diag(M+h, (N+h) cos lat, -1)`` (``dr = T dp`` for ``dp = (dlat, dlon, dh)``), ``P_p``
the partials of the position rates, ``W_ie``/``W_en`` those of the Earth and transport
rates w.r.t. (lat, lon, h) and ``W_v`` those of the transport rate w.r.t. velocity:

    F_rr = dT/dt T^-1 + T P_p T^-1      F_rv = I
    F_vr = ([v x](2 W_ie + W_en) + e_D dg/dp) T^-1
    F_vv = [v x] W_v - [(2 omega_ie + omega_en) x]
    F_vpsi = [f_n x]      F_vba = C_nb
    F_psir = (W_ie + W_en) T^-1      F_psiv = W_v      F_psipsi = -[omega_in x]
    F_psibg = -C_nb       F_bg = -diag(1/tau_g)

The paper's eq. 18 keeps only ``F_rv``, ``F_vpsi``, ``F_vba``, ``F_psibg`` and the bias
terms; added here: the Earth-rate and transport-rate terms (Coriolis in ``F_vv``, the
``-[omega_in x]`` rotation of the misalignment, ``F_psir``, ``F_psiv``), the gravity
gradient ``dg/dh`` (and ``dg/dlat``) in ``F_vr`` and the curvature terms of ``F_rr``.
Vertical channel: ``damped`` adds ``-k1`` to ``F[2, 2]`` and ``-k2`` to ``F[5, 2]`` (the
loop of :mod:`ins.strapdown`), and the reference height's error ``c`` (down) as a consider
parameter (:data:`ins.consider.VREF`): ``d dr_D/dt = dv_D - k1 (dr_D - c)``, ``d dv_D/dt =
... - k2 (dr_D - c)`` on flat ground. By default the reference is the start's height, so
``c`` is the start's height error, correlated with the state as ``P0``'s row says; without
it the loop's damping took the height variance to nothing over a few time constants while
the error kept the survey's (:func:`_reference_height_propagate`);
``hold`` pins the vertical position and velocity errors at small fixed variances
(``hold_sigma``): the flat-ground assumption the held channel makes.

Noise ``w`` (spectral densities from :class:`ins.imu_model.ImuErrorModel`): accelerometer
white noise enters ``dv`` through ``C_nb``, gyro white noise ``psi`` through ``-C_nb``; the
accelerometer bias is a random constant made a slow random walk of density
``2 sigma_d^2 / tau_d`` (the short-term growth of its Gauss-Markov drift); the gyro bias is
Gauss-Markov with steady-state ``sigma_d`` and correlation time ``tau_g`` per axis.

Discretisation per sample (``dt``): ``Phi = I + F dt`` for the navigation rows, exactly
``exp(-dt/tau_g)`` for the gyro bias, ``Qd = G Q G^T dt`` (exact ``sigma_d^2 (1 - Phi^2)``
for the gyro bias), propagated block-sparsely (F is 96 of 225 entries).

Consider parameters and the heading-frame reset: :mod:`ins.consider` (every update is a
Schmidt update with a gain mask; after every correction the heading coupling moves with the
estimate).

Closed loop (after every update): ``lat -= dr_N/(M+h)``, ``lon -= dr_E/((N+h) cos lat)``,
``h += dr_D``, ``v -= dv``, ``q_nb <- q(psi) * q_nb``, ``b^ += db``; then ``dx = 0``.

Heading mode. A yaw rotation of the whole solution, ``dv = e_D x v^``, ``psi = -e_D``
(``N``, with ``dr = e_D x r^``), is unobservable for every aid but GNSS and the mark (and,
negligibly, through the Earth rate): each body-velocity H has ``H N = 0`` exactly, so has
the ``zupt`` aid's ZUPT (:func:`ins.measurements.zupt_model`, the observability
constraint; the paper's ``[0 I 0]`` has ``H N = e_D x v^``), and
:func:`ins.consider.reset_frame` carries N through the corrections. The propagation must
carry it too, ``Phi N_k = N_k+1``, which needs ``F_vpsi = [f_n x]`` with the specific
force that moved ``v^`` over the step. The filter loop therefore takes ``f_n`` from the
step itself (:data:`ins.strapdown.MEM_DV_N`), not ``C_nb f_b`` at the step's start
(:func:`fill_F`, which is the exact Jacobian at that point and what the tests check):
within a 20 Hz interval a corner turns the car by up to 0.4 deg, and that difference alone
leaked heading information into every step. Measured on ``triangle-3-stops`` (30 seeds,
zupt+nhc+odo): with ``C_nb f_b`` the heading sigma stopped at 4.4 deg while the error grew
to 7.9 deg rms (yaw NEES 3.2 of 1 at the end); with the step's f_n the sigma grows to 7.6
deg over an error of 6.4 deg, and the position NEES went from 3.5 to 2.8 (75 to 100 % of
the epochs in the 95 % band).

Rest offset. An A/D whose input noise is well below one count (the paper's accelerometers:
0.15 counts) has a mean output at a standstill off the true value by a constant of up to half
a count (one code held where the rest value sits mid-code, a smaller offset near a code
edge, where the noise still toggles it). It is new at every standstill (the new rest sits
elsewhere in its code) and gone while the car moves (vibration then dithers the
converter). The schedule flags where the detected standstills begin and end
(``rest_change``; the log starts at one) and the loop keeps which it is in (``lever_mem``).
Leaving the alignment's standstill, whose offsets the levelling and the calibration took
into the bias and ``P0``, adds their variance
(:meth:`ins.imu_model.ImuErrorModel.rest_offset_sigmas`) to the bias covariance: a change
of the samples' error that nothing before told from the bias. At every later standstill the
offsets are fresh parameters (:data:`ins.consider.REST_OFF`, estimated while the car
stands) that act there only: ``d dv/dt += C e_a``, ``d psi/dt -= C e_g``
(:func:`_rest_offset_propagate`), a ZARU reads ``e_g``, and the samples are compensated by
their estimates. The bias keeps what the drive taught it. Measured on ``triangle-3-stops``
(zupt+nhc+odo, the share of the epochs in the 95 % band, seeds 1-30 / 31-60 / 61-90 /
91-120): with the offsets' variance added to the bias at every start and stop instead, the
bias forgot at each start what it had learnt, and the velocity was in band on 0.750 / 0.793
/ 0.810 / 0.813 of the epochs, the attitude on 1.000 / 0.978 / 0.820 / 0.676, the position
on 0.954 / 0.990 / 0.969 / 0.931; with the offsets as parameters 0.771 / 0.855 / 0.802 /
0.844, 0.995 / 0.993 / 0.965 / 0.894 and 0.982 / 0.989 / 0.968 / 0.962 (median final error
1.180 / 1.161 / 1.433 / 1.210 -> 1.197 / 1.126 / 1.425 / 1.254 m). Without any rest offset
in the model the attitude leaves its band (0.216 on seeds 1-30: roll 2.39 of 1). Before
that, the tilt NEES was 1.4 times its dimension with the A/D and 1.0 without it.

Lever arms (NHC, odometer): ``omega x l`` uses the rate at the state's time, the point
sample itself, or for interval means ``1.5 w_k - 0.5 w_(k-1)``. The gyro scale-factor and
misalignment errors this term carries are consider columns of the update
(:func:`ins.consider.lever_consider_columns`), built from the rate of two samples back: with
the lever term's own rate the gain multiplies that rate's noise by itself, and the heading
drifts one way (measured on the corner-stop drive of tests/test_aids.py, 12 seeds: the
final heading 3-7 deg off on every seed and the position NEES 7.6; with the lagged rate the
NEES means are 3.7 / 2.9 / 2.9, position / velocity / attitude, against 3.9 / 3.0 / 3.1
without the columns). On ``triangle-3-stops`` (30 seeds) the columns took the median final
error of zupt+nhc from 2.19 to 2.07 m and of zupt+nhc+odo from 1.60 to 1.47 m.

Consider propagation: the scale-factor and misalignment columns grow with the step's own
rate and dynamic specific force (:func:`ins.consider.consider_propagate`), whose noise the
coming innovations also carry: an errors-in-variables bias, as for the lever columns. It is
measured and left in place. On the corner-stop drive of tests/test_aids.py (interval means;
48 seeds, NHC and odometer, gz estimated, the NHC truth from the filter's lever-rate model)
the estimate's error over its sigma averages +0.30; with the columns built from the
previous sample -0.23, from two samples back -0.02. But the lag costs the bmi088 grade's
zupt+nhc+odo on ``triangle-3-stops`` (30 seeds, paired): +0.20 m (se 0.05) one sample
back, +0.38 m (se 0.09) two back; on the paper profile one sample back moves no final error
beyond its standard error (60 seeds: zupt+nhc -0.024 m, se 0.020).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ins import attitude, earth
from ins._numba import numba
from ins.consider import (
    GNSS_ERR,
    N_CONSIDER,
    NHC_POINT,
    NHC_SLIP,
    ODO_POINT,
    ODO_ROLL,
    ODO_TICK,
    ODO_TICK_NEXT,
    ODO_TURN,
    REST_OFF,
    VREF,
    consider_propagate,
    consider_variances,
    lever_consider_columns,
    reset_frame,
    schmidt_update,
)
from ins.imu_model import ImuErrorModel
from ins.kalman import sparse_left_mul
from ins.measurements import (
    BA,
    BG,
    DR,
    DV,
    GNSS,
    MARK,
    N_STATES,
    NHC,
    ODOMETER,
    PSI,
    VELOCITY,
    ZARU,
    Schedule,
    add_lever_gyro_noise,
    body_velocity_model,
    body_velocity_second_order,
    dcm_jit,
    position_model,
    velocity_model,
    velocity_second_order_cov,
    zaru_model,
    zupt_model,
)  # fmt: skip
from ins.strapdown import (
    KIND_POINT,
    KINDS,
    MEM_DV_N,
    VERTICAL_MODES,
    gravity_jit,
    new_memory,
    radii_jit,
    step,
    vertical_gains,
)

Array = NDArray[np.float64]

__all__ = [
    "DR", "DV", "PSI", "BA", "BG", "N_STATES", "N_CONSIDER", "STATE_LABELS", "CHANGE_LABELS",
    "consider_propagate", "consider_variances", "lever_consider_columns", "reset_frame",
    "schmidt_update",
]  # fmt: skip

#: Column labels of the error state with units, as in nav_sigma.csv.
STATE_LABELS = (
    "dr_n_m", "dr_e_m", "dr_d_m", "dv_n_m_s", "dv_e_m_s", "dv_d_m_s",
    "psi_n_rad", "psi_e_rad", "psi_d_rad",
    "ba_x_m_s2", "ba_y_m_s2", "ba_z_m_s2", "bg_x_rad_s", "bg_y_rad_s", "bg_z_rad_s",
)  # fmt: skip

_A, _E2, _RATE, _GE = earth.A, earth.E2, earth.RATE, earth.GE
_K, _F, _M = earth.K_SOMIGLIANA, earth.F, earth.M_RATIO


@numba.njit(cache=True)
def gravity_partials(lat: float, h: float) -> tuple[float, float]:
    """``(dg/dlat, dg/dh)`` of :func:`ins.strapdown.gravity_jit`, (m/s^2)/rad and 1/s^2."""
    s, c = math.sin(lat), math.cos(lat)
    s2 = s * s
    w2 = 1.0 - _E2 * s2
    g0 = _GE * (1.0 + _K * s2) / math.sqrt(w2)
    dg0 = _GE * (_K / math.sqrt(w2) + (1.0 + _K * s2) * 0.5 * _E2 / (w2 * math.sqrt(w2)))
    corr = 1.0 - 2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) * h + 3.0 / _A**2 * h * h
    dcorr_ds2 = 4.0 * _F * h / _A
    dcorr_dh = -2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) + 6.0 * h / _A**2
    return 2.0 * s * c * (dg0 * corr + g0 * dcorr_ds2), g0 * dcorr_dh


@numba.njit(cache=True, inline="always")
def fill_f_vpsi(F, fn0, fn1, fn2):
    """Write ``F_vpsi = [f_n x]`` into F (15, 15) for the n-frame specific force f_n."""
    F[DV + 0, PSI + 1] = -fn2
    F[DV + 0, PSI + 2] = fn1
    F[DV + 1, PSI + 0] = fn2
    F[DV + 1, PSI + 2] = -fn0
    F[DV + 2, PSI + 0] = -fn1
    F[DV + 2, PSI + 1] = fn0


@numba.njit(cache=True)
def fill_F(F, x, C, f_b, tau_g, vertical, k1, k2):  # noqa: C901
    """Write the continuous F (15, 15) at nominal state ``x`` (10,), ``C`` = C_nb (3, 3).

    ``f_b`` (3,) compensated specific force (m/s^2), ``tau_g`` (3,) gyro-bias correlation
    times (s), ``vertical`` 0/1/2 and the damping gains ``k1``, ``k2``.
    """
    F[:, :] = 0.0
    lat, h = x[0], x[2]
    vn, ve, vd = x[3], x[4], x[5]
    s, c = math.sin(lat), math.cos(lat)
    tn = s / c
    w = math.sqrt(1.0 - _E2 * s * s)
    m_, n_ = radii_jit(lat)
    m_lat = 3.0 * _A * (1.0 - _E2) * _E2 * s * c / w**5
    n_lat = _A * _E2 * s * c / w**3
    rm, rn = m_ + h, n_ + h
    lat_dot = vn / rm
    h_dot = -vd
    tinv = (1.0 / rm, 1.0 / (rn * c), -1.0)
    # F_rr = dT/dt T^-1 + T P_p T^-1 (P_p has lat and h columns only).
    F[0, 0] = (m_lat * lat_dot + h_dot) / rm + rm * (-vn * m_lat / rm**2) * tinv[0]
    F[0, 2] = rm * (-vn / rm**2) * tinv[2]
    tdot1 = (n_lat * lat_dot + h_dot) * c - rn * s * lat_dot
    F[1, 1] = tdot1 / (rn * c)
    F[1, 0] = rn * c * (-ve * (n_lat * c - rn * s) / (rn * c) ** 2) * tinv[0]
    F[1, 2] = rn * c * (-ve / (rn * rn * c)) * tinv[2]
    for i in range(3):
        F[DR + i, DV + i] = 1.0
    # Earth and transport rates and their partials (columns: lat, h; none depend on lon).
    wie = (_RATE * c, 0.0, -_RATE * s)
    wie_lat = (-_RATE * s, 0.0, -_RATE * c)
    wen = (ve / rn, -vn / rm, -ve * tn / rn)
    wen_lat = (-ve * n_lat / rn**2, vn * m_lat / rm**2, -ve * (rn / (c * c) - tn * n_lat) / rn**2)
    wen_h = (-ve / rn**2, vn / rm**2, ve * tn / rn**2)
    g_lat, g_h = gravity_partials(lat, h)
    for i in range(3):
        # psi rows: d(omega_in) / d dr = (W_ie + W_en) T^-1
        F[PSI + i, DR + 0] = (wie_lat[i] + wen_lat[i]) * tinv[0]
        F[PSI + i, DR + 2] = wen_h[i] * tinv[2]
    # W_v: d omega_en / d v
    F[PSI + 0, DV + 1] = 1.0 / rn
    F[PSI + 1, DV + 0] = -1.0 / rm
    F[PSI + 2, DV + 1] = -tn / rn
    # v rows: [v x] (2 W_ie + W_en) T^-1 + e_D dg/dp T^-1
    a0, a1, a2 = (
        2.0 * wie_lat[0] + wen_lat[0],
        2.0 * wie_lat[1] + wen_lat[1],
        2.0 * wie_lat[2] + wen_lat[2],
    )
    F[DV + 0, DR + 0] = (ve * a2 - vd * a1) * tinv[0]
    F[DV + 1, DR + 0] = (vd * a0 - vn * a2) * tinv[0]
    F[DV + 2, DR + 0] = (vn * a1 - ve * a0 + g_lat) * tinv[0]
    a0, a1, a2 = wen_h
    F[DV + 0, DR + 2] = (ve * a2 - vd * a1) * tinv[2]
    F[DV + 1, DR + 2] = (vd * a0 - vn * a2) * tinv[2]
    F[DV + 2, DR + 2] = (vn * a1 - ve * a0 + g_h) * tinv[2]
    # F_vv = [v x] W_v - [(2 omega_ie + omega_en) x]
    for i in range(3):
        for j in range(3):
            s_ = 0.0
            # ([v x] W_v)[i, j] = sum_k [v x][i, k] W_v[k, j]
            for k in range(3):
                s_ += _vx(vn, ve, vd, i, k) * F[PSI + k, DV + j]
            F[DV + i, DV + j] = s_
    o0, o1, o2 = 2.0 * wie[0] + wen[0], 2.0 * wie[1] + wen[1], 2.0 * wie[2] + wen[2]
    F[DV + 0, DV + 1] += o2
    F[DV + 0, DV + 2] += -o1
    F[DV + 1, DV + 0] += -o2
    F[DV + 1, DV + 2] += o0
    F[DV + 2, DV + 0] += o1
    F[DV + 2, DV + 1] += -o0
    # F_vpsi = [f_n x], F_vba = C, F_psibg = -C
    fn0 = C[0, 0] * f_b[0] + C[0, 1] * f_b[1] + C[0, 2] * f_b[2]
    fn1 = C[1, 0] * f_b[0] + C[1, 1] * f_b[1] + C[1, 2] * f_b[2]
    fn2 = C[2, 0] * f_b[0] + C[2, 1] * f_b[1] + C[2, 2] * f_b[2]
    fill_f_vpsi(F, fn0, fn1, fn2)
    # F_psipsi = -[omega_in x]
    i0, i1, i2 = wie[0] + wen[0], wie[1] + wen[1], wie[2] + wen[2]
    F[PSI + 0, PSI + 1] = i2
    F[PSI + 0, PSI + 2] = -i1
    F[PSI + 1, PSI + 0] = -i2
    F[PSI + 1, PSI + 2] = i0
    F[PSI + 2, PSI + 0] = i1
    F[PSI + 2, PSI + 1] = -i0
    for i in range(3):
        for j in range(3):
            F[DV + i, BA + j] = C[i, j]
            F[PSI + i, BG + j] = -C[i, j]
        F[BG + i, BG + i] = -1.0 / tau_g[i]
    if vertical == 1:
        F[DR + 2, DR + 2] -= k1
        F[DV + 2, DR + 2] -= k2


@numba.njit(cache=True, inline="always")
def _vx(v0, v1, v2, i, k):
    """Entry (i, k) of [v x]."""
    if i == 0:
        return 0.0 if k == 0 else (-v2 if k == 1 else v1)
    if i == 1:
        return v2 if k == 0 else (0.0 if k == 1 else -v0)
    return -v1 if k == 0 else (v0 if k == 1 else 0.0)


#: Column ranges [lo, hi) of the non-zero entries of Phi per row (two ranges per row).
_PATTERN = np.array(
    [[0, 6, 0, 0]] * 3 + [[0, 12, 0, 0]] * 3 + [[0, 9, 12, 15]] * 3
    + [[9 + i, 10 + i, 0, 0] for i in range(3)] + [[12 + i, 13 + i, 0, 0] for i in range(3)],
    dtype=np.int64,
)  # fmt: skip


@numba.njit(cache=True)
def propagate_covariance(P, F, C, dt, q_a, q_g, q_ba, tau_g, var_bg, pattern, A):
    """``P <- Phi P Phi^T + Qd`` in place, block-sparse; see the module docstring.

    ``q_a``, ``q_g`` (3,) white-noise densities^2 of accelerometer ((m/s^2)^2/Hz) and gyro
    ((rad/s)^2/Hz) per body axis, ``q_ba`` (3,) accelerometer-bias random-walk density^2,
    ``tau_g`` (3,) s and ``var_bg`` (3,) (rad/s)^2 the gyro-bias Gauss-Markov parameters.
    ``A`` (15, 15) is scratch. ``F`` is turned into Phi.
    """
    n = N_STATES
    for i in range(12):
        for j in range(n):
            F[i, j] *= dt
        F[i, i] += 1.0
    for i in range(3):
        F[BG + i, BG + i] = math.exp(-dt / tau_g[i])
    sparse_left_mul(F, P, pattern, A)  # A = Phi P
    # P = A Phi^T (upper triangle, mirrored)
    for j in range(n):
        lo1, hi1, lo2, hi2 = pattern[j, 0], pattern[j, 1], pattern[j, 2], pattern[j, 3]
        for i in range(j + 1):
            s = 0.0
            for k in range(lo1, hi1):
                s += A[i, k] * F[j, k]
            for k in range(lo2, hi2):
                s += A[i, k] * F[j, k]
            P[i, j] = s
            P[j, i] = s
    # Qd: C diag(q) C^T dt for dv and psi, diagonal bias terms.
    for i in range(3):
        for j in range(i, 3):
            sa = 0.0
            sg = 0.0
            for k in range(3):
                sa += C[i, k] * q_a[k] * C[j, k]
                sg += C[i, k] * q_g[k] * C[j, k]
            P[DV + i, DV + j] += sa * dt
            P[PSI + i, PSI + j] += sg * dt
            if j != i:
                P[DV + j, DV + i] += sa * dt
                P[PSI + j, PSI + i] += sg * dt
        P[BA + i, BA + i] += q_ba[i] * dt
        phi = F[BG + i, BG + i]
        P[BG + i, BG + i] += var_bg[i] * (1.0 - phi * phi)


@numba.njit(cache=True)
def correct(x, bias, dx, vertical):
    """Closed-loop correction of ``x`` (10,) and ``bias`` (6,) by ``dx`` (15,); zeroes dx."""
    lat, h = x[0], x[2]
    rm, rn = radii_jit(lat)
    x[0] = lat - dx[0] / (rm + h)
    x[1] -= dx[1] / ((rn + h) * math.cos(lat))
    if vertical != 2:
        x[2] = h + dx[2]
        x[5] -= dx[5]
    x[3] -= dx[3]
    x[4] -= dx[4]
    # q <- q(psi) * q
    p0, p1, p2 = dx[6], dx[7], dx[8]
    ang = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    k = 0.5 - ang * ang / 48.0 if ang < 1e-4 else math.sin(0.5 * ang) / ang
    a0, a1, a2, a3 = math.cos(0.5 * ang), k * p0, k * p1, k * p2
    b0, b1, b2, b3 = x[6], x[7], x[8], x[9]
    q0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    q1 = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    q2 = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    q3 = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
    nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    x[6], x[7], x[8], x[9] = q0 / nq, q1 / nq, q2 / nq, q3 / nq
    for i in range(6):
        bias[i] += dx[9 + i]
    dx[:] = 0.0


def continuous_F(
    x: ArrayLike,
    f_b: ArrayLike,
    tau_g: ArrayLike,
    vertical: int = 0,
    k1: float = 0.0,
    k2: float = 0.0,
) -> Array:
    """F (15, 15) at nominal ``x`` (10,) with compensated specific force ``f_b`` (3,) m/s^2."""
    x = np.ascontiguousarray(x, dtype=float)
    C = np.empty((3, 3))
    dcm_jit(x, C)
    F = np.empty((N_STATES, N_STATES))
    fill_F(F, x, C, np.asarray(f_b, float), np.asarray(tau_g, float), vertical, k1, k2)
    return F


def corrected(
    x: ArrayLike, bias: ArrayLike, dx: ArrayLike, vertical: int = 0
) -> tuple[Array, Array]:
    """Return ``x`` (10,) and ``bias`` (6,) corrected by ``dx`` (15,): the truth they imply."""
    x2 = np.array(x, dtype=float)
    b2 = np.array(bias, dtype=float)
    correct(x2, b2, np.array(dx, dtype=float), vertical)
    return x2, b2


def error_between(x_hat: ArrayLike, bias_hat: ArrayLike, x: ArrayLike, bias: ArrayLike) -> Array:
    """Error state (..., 15) of an estimate relative to a truth (inverse of :func:`corrected`).

    ``x_hat``, ``x`` (..., 10) and ``bias_hat``, ``bias`` (..., 6), with leading axes for a
    series of epochs.
    """
    xh = np.asarray(x_hat, float)
    xt = np.asarray(x, float)
    m, n = earth.radii(xh[..., 0])
    dx = np.empty(xh.shape[:-1] + (N_STATES,))
    dx[..., 0] = (xh[..., 0] - xt[..., 0]) * (m + xh[..., 2])
    dx[..., 1] = (xh[..., 1] - xt[..., 1]) * (n + xh[..., 2]) * np.cos(xh[..., 0])
    dx[..., 2] = -(xh[..., 2] - xt[..., 2])
    dx[..., 3:6] = xh[..., 3:6] - xt[..., 3:6]
    dx[..., 6:9] = attitude.rotvec_from_quat(
        attitude.quat_mul(xt[..., 6:10], attitude.quat_conj(xh[..., 6:10]))
    )
    dx[..., 9:15] = np.asarray(bias, float) - np.asarray(bias_hat, float)
    return dx


#: Consider parameters the filter may estimate (``ErrorStateFilter(estimate=...)``): the
#: gyro and accelerometer scale factors and misalignments (1-18), which
#: :func:`compensate_rate` and :func:`compensate_force` apply, and the aid-model
#: parameters (19-22, ins.consider), which the NHC and odometer models apply.
ESTIMABLE = frozenset(range(1, 23))


# --- the filter loop -----------------------------------------------------------------------


#: Sign taking a correction ``dx`` to the change it makes to the estimate
#: (:func:`correct`): position and velocity move by ``-dx``, the attitude turns by ``+psi``
#: (a rotation of the nav frame), the bias estimates grow by ``+db``.
CHANGE_SIGN = np.r_[-np.ones(6), np.ones(9)]
#: Column labels of that change, SI units and radians (innovations.csv: degrees).
CHANGE_LABELS = (
    "d_north_m", "d_east_m", "d_down_m", "d_v_n_m_s", "d_v_e_m_s", "d_v_d_m_s",
    "d_rot_n_rad", "d_rot_e_rad", "d_rot_d_rad",
    "d_ba_x_m_s2", "d_ba_y_m_s2", "d_ba_z_m_s2", "d_bg_x_rad_s", "d_bg_y_rad_s", "d_bg_z_rad_s",
)  # fmt: skip


@numba.njit(cache=True)
def applied_change(dx, vertical, change):
    """Set ``change`` (15,) to what :func:`correct` does with ``dx`` to the estimate.

    NED position (m) and velocity (m/s) moves, the nav-frame rotation of the attitude (rad;
    ``d_rot_d`` is the heading's change) and the bias estimates' changes; a held vertical
    channel (``vertical`` 2) does not move.
    """
    for i in range(N_STATES):
        change[i] = CHANGE_SIGN[i] * dx[i]
    if vertical == 2:
        change[2] = change[5] = 0.0


@numba.njit(cache=True)
def _update_c(
    P, pxc, Pcc, x, bias, c_hat, dx, dc, y, H, hc, R, S, gate, vertical, save, keep, est, change,
    cxv,
):
    """One gated Schmidt update (:func:`schmidt_update`) and closed-loop correction; NIS.

    ``save`` holds scratch copies (P, pxc, Pcc) to restore when the gate rejects. The
    estimated parameters' corrections go into ``c_hat``. ``change`` (15,) receives what the
    correction did to the estimate (:func:`applied_change`; zero when rejected). ``cxv``
    (15, m): the error state's covariance with the measurement noise.
    """
    m = y.shape[0]
    change[:] = 0.0
    P_save, pxc_save, Pcc_save = save
    P_save[:, :] = P
    pxc_save[:, :] = pxc
    if Pcc_save.shape[0]:
        Pcc_save[:, :] = Pcc
    dx[:] = 0.0
    dc[:] = 0.0
    nis = schmidt_update(dx, dc, P, pxc, Pcc, y, H, hc, R, S, keep, est, cxv)
    if nis < 0.0 or nis > gate[m]:
        P[:, :] = P_save
        pxc[:, :] = pxc_save
        if Pcc_save.shape[0]:
            Pcc[:, :] = Pcc_save
        dx[:] = 0.0
        return -1.0 if nis < 0.0 else -nis
    reset_frame(P, pxc, dx)
    applied_change(dx, vertical, change)
    correct(x, bias, dx, vertical)
    for c in range(dc.shape[0]):
        c_hat[c] += dc[c]
    return nis


@numba.njit(cache=True)
def _fresh_parameter(pxc, Pcc, c_hat, c, var):
    """Make parameter ``c`` a new one, independent of everything: estimate 0, variance ``var``."""
    c_hat[c] = 0.0
    for i in range(pxc.shape[0]):
        pxc[i, c] = 0.0
    for i in range(Pcc.shape[0]):
        Pcc[c, i] = Pcc[i, c] = 0.0
    Pcc[c, c] = var


#: rows and columns of the rest offsets' pass (:func:`_rest_offset_propagate`): dv, psi;
#: the accelerometer's, the gyro's offsets
_REST_ROWS = np.array([DV, DV + 1, DV + 2, PSI, PSI + 1, PSI + 2], dtype=np.int64)
_REST_COLS = np.arange(REST_OFF, REST_OFF + 6, dtype=np.int64)
#: of the reference height's (:func:`_reference_height_propagate`): dr_D, dv_D; VREF
_VREF_ROWS = np.array([DR + 2, DV + 2], dtype=np.int64)
_VREF_COLS = np.array([VREF], dtype=np.int64)


@numba.njit(cache=True)
def _parameter_pass(P, pxc, Pcc, rows, cols, Gb, GP):
    """Add parameters' columns to one step: ``Gb`` (k, m), rows ``rows`` (k,) of the state.

    ``G = d x / d c`` over the step is zero but for ``G[rows, cols] = Gb``. Run after
    :func:`ins.consider.consider_propagate` (the passes compose: no ``Phi`` between them),
    this is the augmented step ``[[I, G], [0, I]]``: ``P += A G^T + G A^T + G Pcc G^T``
    with ``A = pxc``, then ``pxc += G Pcc``. ``GP`` (k, nc) scratch.
    """
    n = P.shape[0]
    nc = pxc.shape[1]
    k, m = rows.size, cols.size
    for r in range(k):  # GP = G Pcc
        for c in range(nc):
            s = 0.0
            for e in range(m):
                s += Gb[r, e] * Pcc[cols[e], c]
            GP[r, c] = s
    for r in range(k):
        row = rows[r]
        for i in range(n):
            s = 0.0
            for e in range(m):
                s += pxc[i, cols[e]] * Gb[r, e]
            P[i, row] += s
            P[row, i] += s
    for r in range(k):
        for q in range(k):
            s = 0.0
            for e in range(m):
                s += GP[r, cols[e]] * Gb[q, e]
            P[rows[r], rows[q]] += s
    for r in range(k):
        for c in range(nc):
            pxc[rows[r], c] += GP[r, c]


@numba.njit(cache=True)
def _rest_offset_propagate(P, pxc, Pcc, C, dt, Gb, GP):
    """Carry the rest offsets (ins.consider.REST_OFF) through a standstill step.

    The samples' error there is bias plus offset: ``d dv/dt += C e_a``, ``d psi/dt -= C
    e_g``; ``Gb`` (6, 6) their columns over the step (dv rows, then psi rows), ``GP``
    (6, nc) scratch (:func:`_parameter_pass`: no other parameter is correlated with a
    fresh offset, so the offsets' columns of ``pxc`` still hold ``Phi pxc``).
    """
    Gb[:, :] = 0.0
    for r in range(3):
        for i in range(3):
            Gb[r, i] = C[r, i] * dt
            Gb[3 + r, 3 + i] = -C[r, i] * dt
    _parameter_pass(P, pxc, Pcc, _REST_ROWS, _REST_COLS, Gb, GP)


@numba.njit(cache=True)
def _column_propagate(Phi, pxc, c, pattern, col):
    """``pxc[:, c] <- Phi pxc[:, c]``, for a step whose only consider parameter is ``c``.

    ``Phi`` sparse (:func:`ins.kalman.sparse_left_mul`), ``col`` (15, 1) scratch.
    """
    sparse_left_mul(Phi, pxc[:, c : c + 1], pattern, col)
    for i in range(pxc.shape[0]):
        pxc[i, c] = col[i, 0]


@numba.njit(cache=True)
def _reference_height_propagate(P, pxc, Pcc, g_r, g_v, Gb, GP):
    """Carry the damped channel's reference-height error (ins.consider.VREF) through a step.

    The loop pulls the height to its reference, ``d dr_D/dt = dv_D - k1 (dr_D - c)``, ``d
    dv_D/dt = ... - k2 (dr_D - c)``: the column of ``c`` over the step has ``g_r = k1 dt``
    in the down-position row and ``g_v = k2 dt`` in the down-velocity row
    (:func:`_parameter_pass`; ``Gb`` (2, 1) and ``GP`` (2, nc) scratch).
    """
    Gb[0, 0] = g_r
    Gb[1, 0] = g_v
    _parameter_pass(P, pxc, Pcc, _VREF_ROWS, _VREF_COLS, Gb, GP)


@numba.njit(cache=True)
def _half_step_noise(C, q_a, q_g, dt, H, cxv, R):
    """Set ``cxv`` (15, 1) and add to ``R`` (1, 1) the noise ``-H w / 2`` of a measurement.

    ``w`` the step's process noise on the velocity and attitude errors, covariance
    ``C diag(q) C^T dt`` (the accelerometers' ``q_a``, the gyros' ``q_g``), which the state
    holds: ``cov(dx, v) = -Q H^T / 2``, ``var(v) = H Q H^T / 4``.
    """
    for i in range(N_STATES):
        cxv[i, 0] = 0.0
    hqh = 0.0
    for base, q in ((DV, q_a), (PSI, q_g)):
        for i in range(3):
            s = 0.0
            for j in range(3):
                qij = 0.0
                for m in range(3):
                    qij += C[i, m] * q[m] * C[j, m]
                s += qij * dt * H[0, base + j]
            cxv[base + i, 0] = -0.5 * s
            hqh += H[0, base + i] * s
    R[0, 0] += 0.25 * hqh


@numba.njit(cache=True)
def _gauss_markov_parameter(pxc, Pcc, c_hat, c, r, var):
    """Carry parameter ``c``, a first-order Gauss-Markov error, over ``r`` = dt / tau.

    ``c <- phi c + w``, ``phi = exp(-r)``, ``var(w) = var (1 - phi^2)`` (``var`` the
    stationary variance): its estimate and covariances shrink by ``phi``.
    """
    phi = math.exp(-r)
    c_hat[c] *= phi
    for i in range(pxc.shape[0]):
        pxc[i, c] *= phi
    for i in range(Pcc.shape[0]):
        if i != c:
            Pcc[c, i] *= phi
            Pcc[i, c] *= phi
    Pcc[c, c] = phi * phi * Pcc[c, c] + var * (1.0 - phi * phi)


@numba.njit(cache=True)
def _move_parameter(pxc, Pcc, c_hat, src, dst):
    """Parameter ``dst`` becomes ``src`` (estimate, covariances), ``src`` is emptied."""
    c_hat[dst] = c_hat[src]
    for i in range(pxc.shape[0]):
        pxc[i, dst] = pxc[i, src]
    for i in range(Pcc.shape[0]):
        Pcc[dst, i] = Pcc[src, i]
        Pcc[i, dst] = Pcc[i, src]
    Pcc[dst, dst] = Pcc[src, src]
    _fresh_parameter(pxc, Pcc, c_hat, src, 0.0)


@numba.njit(cache=True, inline="always")
def _forward_speed(C, x):
    """Return the body-x velocity ``(C_nb^T v_n)_x`` (``C`` 3x3, ``x`` the state)."""
    return C[0, 0] * x[3] + C[1, 0] * x[4] + C[2, 0] * x[5]


@numba.njit(cache=True, inline="always")
def _rate_less_estimates(u0, u1, u2, c_hat, w):
    """Set ``w = (I - E^) u`` for a bias-free rate ``u``; ``E^`` from ``c_hat`` 1-9."""
    w[0] = u0 - c_hat[1] * u0 - c_hat[4] * u1 - c_hat[5] * u2
    w[1] = u1 - c_hat[6] * u0 - c_hat[2] * u1 - c_hat[7] * u2
    w[2] = u2 - c_hat[8] * u0 - c_hat[9] * u1 - c_hat[3] * u2


@numba.njit(cache=True, inline="always")
def compensate_rate(gyro_k, bias, c_hat, w):
    """Set ``w = (I - E^)(omega_m - b^_g)``, the rate less the estimated gyro errors.

    ``E^`` holds the estimated scale factors and misalignments, ``c_hat`` (N_CONSIDER,)
    1-9 (:data:`N_CONSIDER`); zero where they are only considered.
    """
    _rate_less_estimates(gyro_k[0] - bias[3], gyro_k[1] - bias[4], gyro_k[2] - bias[5], c_hat, w)


@numba.njit(cache=True, inline="always")
def compensate_force(fd, c_hat, f):
    """Set ``f -= E^_a fd``, the estimated accelerometer errors on the dynamic force ``fd``.

    ``E^_a`` holds the estimated scale factors and misalignments, ``c_hat`` 10-18.
    """
    f[0] -= c_hat[10] * fd[0] + c_hat[13] * fd[1] + c_hat[14] * fd[2]
    f[1] -= c_hat[15] * fd[0] + c_hat[11] * fd[1] + c_hat[16] * fd[2]
    f[2] -= c_hat[17] * fd[0] + c_hat[18] * fd[1] + c_hat[12] * fd[2]


@numba.njit(cache=True)
def _log(k, code, y, S, nis, change, n_log, log_k, log_type, log_y, log_s, log_nis, log_dx):
    if n_log >= log_k.shape[0]:
        return n_log
    log_k[n_log] = k
    log_dx[n_log, :] = change
    log_type[n_log] = code
    for i in range(3):
        if i < y.shape[0]:
            log_y[n_log, i] = y[i]
            log_s[n_log, i] = math.sqrt(S[i, i])
        else:
            log_y[n_log, i] = np.nan
            log_s[n_log, i] = np.nan
    log_nis[n_log] = nis
    return n_log + 1


@numba.njit(cache=True)
def filter_loop(  # noqa: C901 - one pass over the samples, all aids inline
    x, mem, bias, P, pxc, Pcc, est, c_hat, t_prev, t, gyro, accel, kind, vertical, h_ref, k1, k2,
    q_a, q_g, q_ba, tau_g, var_bg, hold_var,
    vel_flag, vel_z, vel_sigma, zupt_oc, still_q_a, zaru_flag, zaru_sigma, rest_change,
    rest_var,
    nhc_flag, nhc_z, nhc_lat_sigma, nhc_sigma, nhc_sigma_speed, nhc_sigma_rate, nhc_lever, nhc_slip,
    gyro_sigma,
    odo_flag, odo_z, odo_sigma, odo_lever, odo_mean, odo_scale, odo_slip, odo_dt, odo_chain,
    odo_tick, odo_roll, second_order,
    gnss_flag, gnss_lla,
    gnss_sigma,
    gnss_lever, gnss_corr,
    mark_flag, mark_lla, mark_sigma, mark_lever, gate, lever_mem, so_cov,
    out_x, out_bias, out_sig, out_P, log_k, log_type, log_y, log_s, log_nis, log_dx,
):  # fmt: skip
    """Run the closed-loop error-state filter over a block of samples, in place.

    State ``x`` (10,), strapdown memory ``mem`` (MEM_SIZE,), bias estimates ``bias`` (6,),
    covariance ``P`` (15, 15) are updated. ``t`` (n,), ``gyro``/``accel`` (n, 3) raw
    samples; the schedule arrays as :class:`ins.measurements.Schedule`. Row k of
    ``out_x`` (n, 10), ``out_bias`` (n, 6), ``out_sig`` (n, 15) holds the state after
    sample k and its updates, ``out_P`` (n, 15, 15) its covariance (or pass a (0, 15, 15)
    array to skip it). With ``so_cov`` > 0 the reported velocity block (``out_sig``,
    ``out_P``; never the filter's own ``P``) adds ``so_cov`` times the covariance of the
    velocity error's second order in the attitude error
    (:func:`ins.measurements.velocity_second_order_cov`). Log rows: sample index in the
    block, type code, innovation (3, NaN-padded), its sigma, NIS (negative: rejected by the
    gate), the change the update made to the estimate (15, :func:`applied_change`).
    A ZARU carries its noise's covariance with the attitude error (the gyro sample's noise
    is the tilt's last increment); a point sample's ZARU is applied two samples late, when
    the three-sample rule has integrated all of that sample, and logged at that sample.
    Returns the number of log rows written.
    """
    F = np.zeros((N_STATES, N_STATES))
    A = np.empty((N_STATES, N_STATES))
    P_save = np.empty((N_STATES, N_STATES))
    C = np.empty((3, 3))
    dx = np.zeros(N_STATES)
    change = np.zeros(N_STATES)  # what an update did to the estimate (log_dx)
    w = np.empty(3)
    f = np.empty(3)
    y3, H3, R3, S3 = np.empty(3), np.empty((3, N_STATES)), np.empty((3, 3)), np.empty((3, 3))
    y2, H2, R2, S2 = np.empty(2), np.empty((2, N_STATES)), np.empty((2, 2)), np.empty((2, 2))
    y1, H1, R1, S1 = np.empty(1), np.empty((1, N_STATES)), np.empty((1, 1)), np.empty((1, 1))
    # covariance of the error state with an update's noise: zero but for the ZARU's
    cx1, cx2, cx3 = np.zeros((N_STATES, 1)), np.zeros((N_STATES, 2)), np.zeros((N_STATES, 3))
    cx_zaru = np.zeros((N_STATES, 3))
    g_old = np.zeros(3)
    fd = np.empty(3)
    lev_nhc = np.zeros(3)
    lev_odo = np.zeros(3)
    # The odometer's tick rounding (ins.consider.ODO_TICK): estimated, and correlated with
    # the state once an update has used it, so the consider block must be propagated.
    tick_var = odo_tick[0] * odo_tick[0]
    roll_tau = odo_roll[2]
    consider = tick_var > 0.0 or roll_tau > 0.0
    for c in range(Pcc.shape[0]):
        if Pcc[c, c] > 0.0 and c != VREF:
            consider = True
    # the damped channel's reference height (ins.consider.VREF): alone, its one column is
    # propagated without the whole block (bench_speed's log: 341 k samples/s, not 141 k)
    vref = vertical == 1 and Pcc[VREF, VREF] > 0.0
    vref_col = np.empty((N_STATES, 1))
    keep_all = np.ones(N_STATES)  # gain mask of schmidt_update: every state estimated
    # At a standstill nothing observes the heading: a ZUPT or ZARU gain on the yaw only
    # feeds on correlations that unmodelled errors built up; zeroed (a Schmidt update).
    # Kept with the observability-constrained ZUPT (zupt_oc): without it, on
    # triangle-3-stops (paper, seeds 1-30) the stops turned the heading by 20-30 deg in
    # total over a run (median, ZARU; zupt alone's ZUPTs 16 deg more), and a tight ZUPT
    # sigma (0.15 mm/s) turned seed 3's by 30 deg at one stop and diverged at the next.
    keep_still = np.ones(N_STATES)
    keep_still[PSI + 2] = 0.0
    nc = pxc.shape[1]
    est_gyro = est_acc = est_any = False  # estimated gyro (1-9), accelerometer (10-18), any
    for c in range(nc):
        if est[c] != 0.0:
            est_gyro = est_gyro or c < 10
            est_acc = est_acc or 10 <= c < 19
            est_any = True
    A_c = np.empty((N_STATES, nc))
    # Pcc changes only when a parameter is estimated: save it (for the gate) only then.
    save = (P_save, np.empty_like(pxc), np.empty((nc if est_any else 0, nc)))
    dc = np.zeros(nc)
    hc3, hc2 = np.zeros((3, nc)), np.zeros((2, nc))
    hc_odo = np.zeros((1, nc))
    hc_gnss = np.zeros((3, nc))
    rest_cols = nc >= REST_OFF + 6  # the A/D's rest offsets as consider parameters
    hc_zaru = np.zeros((3, nc))
    if rest_cols:
        consider = True
        for i in range(3):
            hc_zaru[i, REST_OFF + 3 + i] = -1.0  # a ZARU reads the gyro's rest offset
    G_r = np.zeros((6, 6))
    GP_r = np.zeros((6, nc))
    G_v = np.zeros((2, 1))
    GP_v = np.zeros((2, nc))
    gnss_tau = gnss_corr[3]  # the fixes' correlated error (ins.consider.GNSS_ERR), 0: none
    if gnss_tau > 0.0:  # a fix reads it whole: z = ... + e
        for i in range(3):
            hc_gnss[i, GNSS_ERR + i] = -1.0
    rows_nhc = np.array([1, 2])
    rows_odo = np.array([0])
    q_a_k = np.empty(3)  # this step's accelerometer density^2 (still_q_a at a standstill)
    z1 = np.empty(1)
    z2 = np.empty(2)
    s1 = np.empty(1)
    s2 = np.empty(2)
    n_log = 0
    fwd_prev = lever_mem[10]  # forward speed at the odometer point after the previous sample
    # Lever-arm terms omega x l need the rate at the state's time: a point sample is that
    # rate; an interval mean is the rate half a sample earlier, so extrapolate it to the
    # interval's end, w(t_k) = 1.5 w_k - 0.5 w_(k-1) (its white noise grows by sqrt(2.5)).
    # The consider columns of those terms (lever_consider_columns) take the rate of two
    # samples back, whose noise is independent of the innovation's (lever_mem[4:7]).
    wlev = np.empty(3)
    wjac = np.empty(3)
    wtmp = np.empty(3)
    lever_sigma = gyro_sigma.copy()
    wodo = np.empty(3)  # the odometer interval's mean rate (the tick model)
    odo_rate_sigma = gyro_sigma.copy() * (1.0 if kind != KIND_POINT else math.sqrt(0.5))
    v_so = np.empty(3)
    P_so = np.empty((3, 3))
    Q_so = np.zeros((3, 3))
    if kind != KIND_POINT:
        lever_sigma *= math.sqrt(2.5)
    for k in range(t.shape[0]):
        dt = t[k] - t_prev
        # The ZARU's noise is the gyro sample's, which the attitude integrates: a point
        # sample through the next two steps (the three-sample rule), an interval mean in
        # its own. So a point sample's ZARU waits until the step two samples on, when the
        # attitude holds all of it, and then carries that covariance (cx_zaru).
        zaru_old = lever_mem[8] > 0.0 and lever_mem[3] > 1.0
        for i in range(3):
            g_old[i] = lever_mem[4 + i]  # the gyro sample two back
        lever_mem[8] = lever_mem[7]
        lever_mem[7] = 1.0 if zaru_flag[k] else 0.0
        for i in range(3):
            if kind == KIND_POINT or lever_mem[3] == 0.0:
                wlev[i] = gyro[k, i]
            else:
                wlev[i] = 1.5 * gyro[k, i] - 0.5 * lever_mem[i]
            wjac[i] = (lever_mem[4 + i] if lever_mem[3] > 1.0 else wlev[i]) - bias[3 + i]
            lever_mem[4 + i] = lever_mem[i]
            lever_mem[i] = gyro[k, i]
        lever_mem[3] = min(lever_mem[3] + 1.0, 2.0)
        if est_gyro:
            # The lever terms take the rate less the estimated scale factors too (wlev is
            # raw: the measurement models subtract the bias; wjac is bias-free).
            compensate_rate(wlev, bias, c_hat, wtmp)
            for i in range(3):
                wlev[i] = wtmp[i] + bias[3 + i]
            _rate_less_estimates(wjac[0], wjac[1], wjac[2], c_hat, wjac)
        compensate_rate(gyro[k], bias, c_hat, w)
        for i in range(3):
            f[i] = accel[k, i] - bias[i]
        # at a later standstill (lever_mem[13] is 1): the samples less its offsets, which
        # act in the propagation below
        offsets_act = rest_cols and 0.0 < lever_mem[13] < 1.5
        if offsets_act:
            for i in range(3):
                f[i] -= c_hat[REST_OFF + i]
                w[i] -= c_hat[REST_OFF + 3 + i]
        dcm_jit(x, C)
        # Scale factors and misalignments act on the specific force less the gravity it
        # reads at rest (that part is a constant bias, absorbed by the levelling and the
        # bias state): fd, the dynamic specific force. Estimated ones are compensated.
        g = gravity_jit(x[0], x[2])
        for i in range(3):
            fd[i] = f[i] + C[2, i] * g
        if est_acc:
            compensate_force(fd, c_hat, f)
            for i in range(3):
                fd[i] = f[i] + C[2, i] * g
        fill_F(F, x, C, f, tau_g, vertical, k1, k2)
        if step(x, mem, w, f, dt, kind, vertical, h_ref, k1, k2):
            # F_vpsi = [f_n x] with the specific force the step actually applied (module
            # docstring, "Heading mode"): C_nb f_b at the step's start misses the turn
            # within the interval.
            fill_f_vpsi(F, mem[MEM_DV_N] / dt, mem[MEM_DV_N + 1] / dt, mem[MEM_DV_N + 2] / dt)
            for i in range(3):
                s_qa = still_q_a[k, i]
                q_a_k[i] = s_qa if 0.0 < s_qa < q_a[i] else q_a[i]
            propagate_covariance(P, F, C, dt, q_a_k, q_g, q_ba, tau_g, var_bg, _PATTERN, A)
            if vertical == 2:
                for j in range(N_STATES):
                    P[2, j] = P[j, 2] = P[5, j] = P[j, 5] = 0.0
                P[2, 2] = hold_var[0]
                P[5, 5] = hold_var[1]
                for c in range(nc):
                    pxc[2, c] = pxc[5, c] = 0.0
            if consider:
                consider_propagate(P, F, pxc, Pcc, C, w, fd, dt, _PATTERN, A_c)
                if offsets_act:
                    _rest_offset_propagate(P, pxc, Pcc, C, dt, G_r, GP_r)
            elif vref:
                _column_propagate(F, pxc, VREF, _PATTERN, vref_col)
            if vref:
                _reference_height_propagate(P, pxc, Pcc, k1 * dt, k2 * dt, G_v, GP_v)
            if roll_tau > 0.0:
                v_x = abs(_forward_speed(C, x))
                sig = odo_roll[0] + odo_roll[1] * v_x
                _gauss_markov_parameter(pxc, Pcc, c_hat, ODO_ROLL, dt / roll_tau, sig * sig)
        t_prev = t[k]
        if rest_change[k]:
            if rest_cols and lever_mem[13] < 1.5:
                if lever_mem[13] > 0.0:  # the car starts: the offsets stop acting
                    lever_mem[13] = 0.0
                else:  # it stops: new offsets
                    lever_mem[13] = 1.0
                    for i in range(6):
                        _fresh_parameter(pxc, Pcc, c_hat, REST_OFF + i, rest_var[i])
            else:  # no offset parameters, or the car leaves the alignment's standstill,
                # whose offsets the levelling put into the bias (and P0): a change of it
                lever_mem[13] = 0.0
                for i in range(6):
                    P[BA + i, BA + i] += rest_var[i]
        if vel_flag[k]:
            if zupt_oc[0] > 0.0:
                zupt_model(x, vel_z[k], vel_sigma[k], y3, H3, R3)
            else:
                velocity_model(x, vel_z[k], vel_sigma[k], y3, H3, R3)
            nis = _update_c(
                P, pxc, Pcc, x, bias, c_hat, dx, dc, y3, H3, hc3, R3, S3, gate, vertical, save,
                keep_still, est, change, cx3,
            )
            n_log = _log(
                k, VELOCITY, y3, S3, nis, change, n_log, log_k, log_type, log_y, log_s,
                log_nis, log_dx,
            )
        do_zaru = zaru_old if kind == KIND_POINT else zaru_flag[k]
        if do_zaru or nhc_flag[k] or odo_flag[k] or gnss_flag[k] or mark_flag[k]:
            dcm_jit(x, C)
        if do_zaru:
            zaru_model(x, C, bias, g_old if kind == KIND_POINT else gyro[k], zaru_sigma, y3, H3, R3)
            if rest_cols:
                for i in range(3):
                    y3[i] += c_hat[REST_OFF + 3 + i]
            # cov(psi, v): the sample's noise n turned the attitude by -C n dt, and the
            # ZARU's noise is -n (y = b^ + omega_ie - omega_m). The attitude holds no more
            # of it than the step's process noise gave it, q_g dt: a sample sigma above the
            # density's N / sqrt(dt) (noise aliased from above the sample rate, or a model
            # that says so) would make the joint covariance indefinite and P diverge.
            for j in range(3):
                s_n = gyro_sigma[j]
                if s_n * s_n * dt > q_g[j] * (1.0 + 1e-9):  # not where equal but for rounding
                    s_n = math.sqrt(q_g[j] / dt)
                for i in range(3):
                    cx_zaru[PSI + i, j] = dt * C[i, j] * s_n * s_n
            nis = _update_c(
                P, pxc, Pcc, x, bias, c_hat, dx, dc, y3, H3, hc_zaru, R3, S3, gate, vertical, save,
                keep_still, est, change, cx_zaru,
            )
            n_log = _log(
                k, ZARU, y3, S3, nis, change, n_log, log_k, log_type, log_y, log_s,
                log_nis, log_dx,
            )
            dcm_jit(x, C)
        if nhc_flag[k]:
            v_x = _forward_speed(C, x)
            # Tyre slip: the NHC point moves sideways by slip * omega_z * v_x.
            z2[0] = nhc_z[k, 0] + (nhc_slip[0] + c_hat[NHC_SLIP]) * w[2] * v_x
            z2[1] = nhc_z[k, 1]
            for i in range(2):
                s2[i] = nhc_sigma[i] + nhc_sigma_speed[i] * abs(v_x)
                if nhc_sigma_rate[i] > 0.0:  # roll (lateral), pitch (vertical) on the springs
                    rock = nhc_sigma_rate[i] * w[i]
                    s2[i] = math.sqrt(s2[i] * s2[i] + rock * rock)
            if nhc_lat_sigma[k] > 0.0:  # the wheels stand: no slip, the body's rocking
                s2[0] = nhc_lat_sigma[k]
            lev_nhc[0] = nhc_lever[0] + c_hat[NHC_POINT]
            lev_nhc[1] = nhc_lever[1]
            lev_nhc[2] = nhc_lever[2]
            body_velocity_model(x, C, bias, wlev, lev_nhc, rows_nhc, z2, s2, y2, H2, R2)
            add_lever_gyro_noise(R2, rows_nhc, lev_nhc, lever_sigma)
            body_velocity_second_order(
                x, C, P, rows_nhc, y2, R2, second_order[0], second_order[1], second_order[2]
            )
            lever_consider_columns(H2, wjac, hc2)
            # the NHC point's model (ins.consider, "Aid-model parameters")
            hc2[0, NHC_POINT] = -wjac[2]
            hc2[1, NHC_POINT] = wjac[1]
            hc2[0, NHC_SLIP] = wjac[2] * v_x
            nis = _update_c(
                P, pxc, Pcc, x, bias, c_hat, dx, dc, y2, H2, hc2, R2, S2, gate, vertical, save,
                keep_all, est, change, cx2,
            )
            n_log = _log(
                k, NHC, y2, S2, nis, change, n_log, log_k, log_type, log_y, log_s,
                log_nis, log_dx,
            )
            dcm_jit(x, C)
        if odo_flag[k]:
            z1[0] = odo_z[k]
            s1[0] = odo_sigma[k]
            lev_odo[0] = odo_lever[0]
            lev_odo[1] = odo_lever[1] + c_hat[ODO_POINT]
            lev_odo[2] = odo_lever[2]
            if tick_var > 0.0:
                # The speed is the mean over the interval, so is its lever term: the
                # interval's mean rate (an interval-mean sample, whose noise the attitude
                # has just integrated: carried below; a point sample's mean with the one
                # before).
                for i in range(3):
                    g1 = lever_mem[4 + i] if lever_mem[3] > 1.0 else gyro[k, i]
                    wodo[i] = gyro[k, i] if kind != KIND_POINT else 0.5 * (gyro[k, i] + g1)
                if est_gyro:
                    compensate_rate(wodo, bias, c_hat, wtmp)
                    for i in range(3):
                        wodo[i] = wtmp[i] + bias[3 + i]
                w_odo, sig_odo = wodo, odo_rate_sigma
            else:
                w_odo, sig_odo = wlev, lever_sigma
            body_velocity_model(x, C, bias, w_odo, lev_odo, rows_odo, z1, s1, y1, H1, R1)
            add_lever_gyro_noise(R1, rows_odo, lev_odo, sig_odo)
            fwd_now = y1[0] + z1[0]
            if tick_var > 0.0:
                body_now = _forward_speed(C, x)
                if not math.isnan(lever_mem[11]):
                    y1[0] = 0.5 * (body_now + lever_mem[11]) + (fwd_now - body_now) - z1[0]
                    y1[0] += odo_slip[0] * (body_now - lever_mem[11]) / dt
            elif not math.isnan(fwd_prev):
                if odo_mean[0] > 0.0:
                    # The speed is the interval mean: predict it by the mean of the end speeds.
                    y1[0] = 0.5 * (fwd_now + fwd_prev) - z1[0]
                # Wheel slip: the driven wheels read slip * a_x more than the car moves.
                y1[0] += odo_slip[0] * (fwd_now - fwd_prev) / dt
            y1[0] += c_hat[ODO_TURN] * w[2] * fwd_now
            body_velocity_second_order(
                x, C, P, rows_odo, y1, R1, second_order[0], second_order[1], second_order[2]
            )
            # The speed carries the odometer scale error: y = ... - c h (consider param 0),
            # with h the predicted speed. Not the measured one: its noise is the
            # innovation's too, and a column that carries it pushes the state along the
            # scale's cross-covariance at every update (errors in variables; results/findings.md,
            # "The odometer's scale column").
            hc_odo[0, 0] = -(y1[0] + z1[0])
            lever_consider_columns(H1, wjac, hc_odo)
            hc_odo[0, ODO_POINT] = wjac[2]  # the odometer point's model, likewise
            hc_odo[0, ODO_TURN] = -wjac[2] * fwd_now
            if tick_var > 0.0:
                # The speed is (distance + e_k - e_prev) / T: e_prev is the previous
                # reading's rounding if that was applied (lever_mem[9]), else a fresh one;
                # e_k is fresh. The white part of the speed's sigma is what the two and the
                # rolling error (a Gauss-Markov state, its 1-sigma sig_roll) leave of it.
                T = odo_dt[k]
                if not (odo_chain[k] > 0.0 and lever_mem[9] > 0.0):
                    _fresh_parameter(pxc, Pcc, c_hat, ODO_TICK, tick_var)
                _fresh_parameter(pxc, Pcc, c_hat, ODO_TICK_NEXT, tick_var)
                y1[0] += (c_hat[ODO_TICK_NEXT] - c_hat[ODO_TICK]) / T
                hc_odo[0, ODO_TICK] = 1.0 / T
                hc_odo[0, ODO_TICK_NEXT] = -1.0 / T
                white = odo_sigma[k] * odo_sigma[k] - 2.0 * tick_var / (T * T)
                if not math.isnan(lever_mem[11]):
                    # The interval mean's earlier end speed is the state before this step,
                    # which lacks the step's process noise w (cov Qd: C q C^T dt for dv and
                    # psi): y = H dx - H w / 2, noise correlated with the state.
                    _half_step_noise(C, q_a_k, q_g, dt, H1, cx1, R1)
                    # and its error is dx - F dx dt before the noise: H (I - F dt / 2)
                    for j in range(N_STATES):
                        hf = 0.0
                        for i in range(N_STATES):
                            hf += H1[0, i] * F[i, j]
                        A[0, j] = hf
                    for j in range(N_STATES):
                        H1[0, j] -= 0.5 * dt * A[0, j]
                if kind != KIND_POINT:
                    # the lever term's rate noise n turned the attitude by -C n dt
                    for i in range(3):
                        cx1[PSI + i, 0] -= dt * (
                            C[i, 1] * odo_rate_sigma[1] ** 2 * lev_odo[2]
                            - C[i, 2] * odo_rate_sigma[2] ** 2 * lev_odo[1]
                        )
                if roll_tau > 0.0:  # the wheels' speed less the car's: z = ... + roll
                    y1[0] += c_hat[ODO_ROLL]
                    hc_odo[0, ODO_ROLL] = -1.0
                    sig_roll = odo_roll[0] + odo_roll[1] * abs(fwd_now)
                    white -= sig_roll * sig_roll
                R1[0, 0] += max(white, 0.0) - odo_sigma[k] * odo_sigma[k]
            nis = _update_c(
                P, pxc, Pcc, x, bias, c_hat, dx, dc, y1, H1, hc_odo, R1, S1, gate, vertical, save,
                keep_all, est, change, cx1,
            )
            if tick_var > 0.0:
                cx1[:, :] = 0.0
                lever_mem[9] = 1.0 if nis >= 0.0 else 0.0
                if nis >= 0.0:  # this reading's rounding is the next one's e_prev
                    _move_parameter(pxc, Pcc, c_hat, ODO_TICK_NEXT, ODO_TICK)
            n_log = _log(
                k, ODOMETER, y1, S1, nis, change, n_log, log_k, log_type, log_y, log_s,
                log_nis, log_dx,
            )
            dcm_jit(x, C)
        if gnss_flag[k]:
            position_model(x, C, gnss_lever, gnss_lla[k], gnss_sigma[k], y3, H3, R3)
            if gnss_tau > 0.0:
                # The fix carries the receiver's correlated error: z = ... + e, e a
                # Gauss-Markov state carried here from the last fix in one exact step (the
                # updates between scale its column as the steps would: they are linear in
                # it, and none reads its variance), and R keeps the white part of sigma.
                if not math.isnan(lever_mem[12]):
                    r = (t[k] - lever_mem[12]) / gnss_tau
                    for i in range(3):
                        _gauss_markov_parameter(
                            pxc, Pcc, c_hat, GNSS_ERR + i, r, gnss_corr[i] * gnss_corr[i]
                        )
                lever_mem[12] = t[k]
                for i in range(3):
                    y3[i] += c_hat[GNSS_ERR + i]
                    R3[i, i] = max(R3[i, i] - gnss_corr[i] * gnss_corr[i], 0.0)
            nis = _update_c(
                P, pxc, Pcc, x, bias, c_hat, dx, dc, y3, H3, hc_gnss, R3, S3, gate, vertical,
                save, keep_all, est, change, cx3,
            )
            n_log = _log(
                k, GNSS, y3, S3, nis, change, n_log, log_k, log_type, log_y, log_s,
                log_nis, log_dx,
            )
            dcm_jit(x, C)
        if mark_flag[k]:
            position_model(x, C, mark_lever, mark_lla, mark_sigma, y3, H3, R3)
            nis = _update_c(
                P, pxc, Pcc, x, bias, c_hat, dx, dc, y3, H3, hc3, R3, S3, gate, vertical, save,
                keep_all, est, change, cx3,
            )
            n_log = _log(
                k, MARK, y3, S3, nis, change, n_log, log_k, log_type, log_y, log_s,
                log_nis, log_dx,
            )
        if tick_var > 0.0:  # the forward speed at the odometer point less its lever term
            dcm_jit(x, C)
            lever_mem[11] = _forward_speed(C, x)
        elif odo_mean[0] > 0.0 or odo_slip[0] != 0.0:  # the white model's, with it
            dcm_jit(x, C)
            w1, w2 = wlev[1] - bias[4], wlev[2] - bias[5]
            fwd_prev = _forward_speed(C, x)
            fwd_prev += w1 * odo_lever[2] - w2 * (odo_lever[1] + c_hat[ODO_POINT])
        out_x[k, :] = x
        out_bias[k, :] = bias
        if so_cov > 0.0:
            for i in range(3):
                v_so[i] = x[3 + i]
                for j in range(3):
                    P_so[i, j] = P[PSI + i, PSI + j]
            velocity_second_order_cov(v_so, P_so, so_cov, Q_so)
        for i in range(N_STATES):
            out_sig[k, i] = math.sqrt(max(P[i, i], 0.0))
        for i in range(3):
            out_sig[k, DV + i] = math.sqrt(max(P[DV + i, DV + i] + Q_so[i, i], 0.0))
        if out_P.shape[0] > k:
            out_P[k, :, :] = P
            for i in range(3):
                for j in range(3):
                    out_P[k, DV + i, DV + j] += Q_so[i, j]
    lever_mem[10] = fwd_prev
    return n_log


# --- the streaming filter ------------------------------------------------------------------


#: Least white-noise densities (accelerometer m/s^2/sqrt(Hz), gyro rad/s/sqrt(Hz)) the
#: filter assumes: perfect 20 Hz samples of a MuJoCo drive integrate to 0.2-0.4 m in 80 s
#: (the integration residual, ~1e-4 m/s^2 sustained); 5e-5 rad/s/sqrt(Hz) is 0.17 deg/sqrt(h).
MECHANIZATION_FLOOR = (5e-4, 5e-5)


@dataclass(frozen=True)
class FilterNoise:
    """Process-noise parameters of the filter, per body axis (3,), from an ImuErrorModel."""

    q_a: Array  #: accelerometer white-noise density^2, (m/s^2)^2/Hz
    q_g: Array  #: gyro white-noise density^2, (rad/s)^2/Hz
    q_ba: Array  #: accelerometer-bias random-walk density^2, (m/s^2)^2/s
    tau_g: Array  #: gyro-bias correlation time, s
    var_bg: Array  #: gyro-bias Gauss-Markov steady-state variance, (rad/s)^2
    #: 1-sigma gyro scale-factor error (fraction) and misalignment (rad), accelerometer
    #: likewise, per body axis: consider noise (:func:`coherent_growth`), 0 = off.
    sf_g: Array = field(default_factory=lambda: np.zeros(3))
    mis_g: Array = field(default_factory=lambda: np.zeros(3))
    sf_a: Array = field(default_factory=lambda: np.zeros(3))
    mis_a: Array = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_error_model(
        cls, model: ImuErrorModel, floor: tuple[float, float] = MECHANIZATION_FLOOR
    ) -> FilterNoise:
        """Densities from the model's noise, drift and correlation times (module docstring).

        ``floor`` (accelerometer m/s^2/sqrt(Hz), gyro rad/s/sqrt(Hz)) bounds the white-noise
        densities from below: the mechanization's own error on perfect samples, so that
        an error-free model (an ideal IMU) does not make the filter certain.
        """
        f = np.asarray
        return cls(
            q_a=np.maximum(f(model.accel_noise_density_m_s2_rthz), floor[0]) ** 2,
            q_g=np.maximum(f(model.gyro_noise_density_rad_s_rthz), floor[1]) ** 2,
            q_ba=2.0 * f(model.accel_bias_drift_m_s2) ** 2 / f(model.accel_bias_corr_time_s),
            tau_g=f(model.gyro_bias_corr_time_s, dtype=float),
            var_bg=f(model.gyro_bias_drift_rad_s) ** 2,
            sf_g=f(model.gyro_scale_factor_ppm) * 1e-6,
            mis_g=f(model.gyro_misalignment_rad, dtype=float),
            sf_a=f(model.accel_scale_factor_ppm) * 1e-6,
            mis_a=f(model.accel_misalignment_rad, dtype=float),
        )


@dataclass(frozen=True)
class InitialSigmas:
    """1-sigma of the initial error state, each (3,).

    NED position (m), velocity (m/s), attitude (rad, roll/pitch/yaw), residual
    accelerometer (m/s^2) and gyro (rad/s) bias.
    """

    pos_m: ArrayLike
    vel_m_s: ArrayLike
    rpy_rad: ArrayLike
    accel_bias_m_s2: ArrayLike
    gyro_bias_rad_s: ArrayLike

    @classmethod
    def from_model(
        cls,
        model: ImuErrorModel,
        rpy_rad: ArrayLike,
        pos_m: ArrayLike = 0.01,
        vel_m_s: ArrayLike = 0.01,
    ) -> InitialSigmas:
        """Bias sigmas from the model (turn-on and drift combined), attitude from an alignment."""
        return cls(
            pos_m, vel_m_s, rpy_rad,
            np.hypot(model.accel_bias_turn_on_m_s2, model.accel_bias_drift_m_s2),
            np.hypot(model.gyro_bias_turn_on_rad_s, model.gyro_bias_drift_rad_s),
        )  # fmt: skip

    def covariance(
        self,
        yaw: float,
        levelled: bool = False,
        g: float = earth.G0,
        roll_pitch: tuple[float, float] = (0.0, 0.0),
    ) -> Array:
        """P0 (15, 15); roll/pitch sigmas are turned into north/east tilt by ``yaw``.

        ``levelled``: the attitude came from levelling on the same accelerometers, so the
        tilt absorbed the horizontal accelerometer bias and ``g psi_E = -(C db_a)_N``,
        ``g psi_N = (C db_a)_E`` hold at the start, with ``C`` the estimated attitude
        (``roll_pitch``, rad, and ``yaw``). The tilt is then that bias term plus an
        independent part whose variance is the given tilt variance less the bias share
        (floor 1e-10 rad^2). The accelerometer-bias sigmas are then those of the bias along
        the level axes of the estimated attitude (forward, right, down): a static
        calibration measures the bias along the estimated vertical (``ins.aids.
        initial_sigmas``), so what it leaves is ``(C db_a)_D``'s, not the body z axis's.
        On a tilted IMU the body z bias also carries the horizontal biases times the tilt
        (8 mrad of estimated roll times 57 mm/s^2: 0.5 mm/s^2, against a calibrated 0.8),
        and a filter told the body z bias instead reads the vertical ZUPTs as information
        on the horizontal biases, and through the levelling on the tilt, that the
        calibration has already used (measured: ``static-60``, ``paper-matched``, 30 seeds,
        the roll's ``e^2 / sigma^2`` 1.91 of 1).
        """
        v = [
            np.broadcast_to(np.asarray(a, float), (3,))
            for a in (
                self.pos_m,
                self.vel_m_s,
                self.rpy_rad,
                self.accel_bias_m_s2,
                self.gyro_bias_rad_s,
            )
        ]
        if any(np.any(~np.isfinite(a)) or np.any(a < 0) for a in v):
            raise ValueError(f"InitialSigmas {self}: expected finite numbers >= 0")
        P = np.diag(np.concatenate(v) ** 2)
        c, s = np.cos(yaw), np.sin(yaw)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        P[PSI : PSI + 3, PSI : PSI + 3] = Rz @ P[PSI : PSI + 3, PSI : PSI + 3] @ Rz.T
        if levelled:
            # The bias sigmas along the level axes of the estimated attitude: db_a = T^T d
            # with T = C_nb less its yaw (body to level-heading) and d ~ diag(sigmas^2).
            C = attitude.dcm_from_euler(float(roll_pitch[0]), float(roll_pitch[1]), yaw)
            T = Rz.T @ C
            Pb = T.T @ P[BA : BA + 3, BA : BA + 3] @ T
            P[BA : BA + 3, BA : BA + 3] = Pb
            # psi_NE = L db_a + e with L = [[0, 1/g, 0], [-1/g, 0, 0]] C.
            L = np.zeros((3, 3))
            L[0, :] = C[1, :] / g
            L[1, :] = -C[0, :] / g
            share = L @ Pb @ L.T
            tilt = P[PSI : PSI + 3, PSI : PSI + 3].copy()
            indep = np.diag(np.maximum(np.diag(tilt) - np.diag(share), 1e-10))
            indep[2, 2] = tilt[2, 2]
            P[PSI : PSI + 3, PSI : PSI + 3] = share + indep
            P[PSI : PSI + 3, BA : BA + 3] = L @ Pb
            P[BA : BA + 3, PSI : PSI + 3] = (L @ Pb).T
        return P


@dataclass(frozen=True)
class FilterChunk:
    """Rows of one :meth:`ErrorStateFilter.run` call (n samples, u updates)."""

    t: Array  #: (n,) s
    x: Array  #: (n, 10) nav state after each sample and its updates (strapdown layout)
    bias: Array  #: (n, 6) bias estimates [b_a m/s^2, b_g rad/s]
    #: (n, 15) 1-sigma of the error state (STATE_LABELS); the velocity's with its second
    #: order where ``velocity_second_order`` (ErrorStateFilter, "Reported covariance")
    sigma: Array
    upd_t: Array  #: (u,) s
    upd_type: NDArray[np.int64]  #: (u,) measurement type code (ins.measurements.TYPE_NAMES)
    upd_y: Array  #: (u, 3) innovation h(x^) - z, NaN-padded (NED m for positions)
    upd_sigma: Array  #: (u, 3) sqrt(diag S)
    upd_nis: Array  #: (u,) NIS; negative when the gate rejected the update
    #: (u, 15) what each update did to the estimate (CHANGE_LABELS; zero when rejected)
    upd_change: Array
    P: Array | None = None  #: (n, 15, 15) covariance per row when recorded (as sigma)
    #: consider parameters after the block (:data:`N_CONSIDER`): estimates (zero where
    #: only considered) and 1-sigma
    c_hat: Array = field(default_factory=lambda: np.zeros(N_CONSIDER))
    c_sigma: Array = field(default_factory=lambda: np.zeros(N_CONSIDER))
    #: the velocity block of sigma and P adds the second order's covariance
    velocity_second_order: bool = False


class ErrorStateFilter:
    """Closed-loop 15-state filter on a stream of IMU samples (paper eq. 16-19).

    ``x0`` (10,) initial state (:func:`ins.strapdown.initial_state`) at stamp ``t0`` (for
    ``point`` samples: the first sample's stamp), ``P0`` (15, 15) (see
    :meth:`InitialSigmas.covariance`), ``bias0`` (6,) initial bias estimates subtracted from
    the samples, ``noise`` from :meth:`FilterNoise.from_error_model`. ``h_ref`` (m, default
    the start's height) is the reference of the ``damped`` and ``hold`` vertical channels;
    the damped one's error (module docstring, "Vertical channel") is independent of 1-sigma
    ``h_ref_sigma`` (m; 0: exact) where given, else the start's height error for a
    reference at the start's height, else none. ``hold_sigma`` (m,
    m/s) is the assumed flatness of the ``hold`` vertical channel. Call :meth:`run` on
    consecutive blocks of samples; the state is kept between calls.

    Reported covariance. Once the NHC or the odometer holds the body velocity and their
    second order is on (``Schedule.second_order``: its mean weight), the velocity block
    that :meth:`run` reports adds the covariance of the velocity error's second order in
    the attitude error (:func:`ins.measurements.velocity_second_order_cov`): the estimate
    is then the mean of a velocity that lies on an arc about it, and the reported
    covariance is that arc's. The filter's own ``P``, from which its gains come, stays
    the linear one: no aid observes the arc (the odometer measures the speed, not its
    direction), so a variance put into ``P`` would be taken out by the next odometer
    update. ``report_second_order=False`` reports the linear covariance throughout.
    """

    def __init__(
        self,
        x0: ArrayLike,
        P0: ArrayLike,
        noise: FilterNoise,
        *,
        t0: float,
        bias0: ArrayLike = (0.0,) * 6,
        kind: str = "interval_mean",
        vertical: str = "free",
        h_ref: float | None = None,
        h_ref_sigma: float | None = None,
        vertical_tau_s: float = 10.0,
        hold_sigma: tuple[float, float] = (0.05, 0.05),
        estimate: ArrayLike = (),
        report_second_order: bool = True,
    ):
        if kind not in KINDS:
            raise ValueError(f"kind = {kind!r}: expected one of {', '.join(KINDS)}")
        if vertical not in VERTICAL_MODES:
            raise ValueError(
                f"vertical = {vertical!r}: expected one of {', '.join(VERTICAL_MODES)}"
            )
        self.x = np.array(x0, dtype=float).reshape(10)
        self.P = np.array(P0, dtype=float).reshape(N_STATES, N_STATES)
        if not np.allclose(self.P, self.P.T) or np.any(np.linalg.eigvalsh(self.P) < 0):
            raise ValueError("P0: expected a symmetric positive semi-definite (15, 15) matrix")
        self.bias = np.array(bias0, dtype=float).reshape(6)
        self.noise = noise
        self.kind, self.vertical = KINDS[kind], VERTICAL_MODES[vertical]
        self.h_ref = float(self.x[2] if h_ref is None else h_ref)
        self.k1, self.k2 = vertical_gains(vertical_tau_s, lat=self.x[0], alt=self.x[2])
        self.hold_var = np.asarray(hold_sigma, dtype=float) ** 2
        self.mem = new_memory()
        #: covariance of the error state with the consider parameters (N_CONSIDER; the
        #: GNSS error's three columns are added by the first :meth:`run` that schedules it:
        #: the consider loops run over every column, and without them the other runs keep
        #: 10-15 % more samples/s)
        self.pxc = np.zeros((N_STATES, GNSS_ERR))
        #: the damped channel's reference-height error (ins.consider.VREF): a reference at
        #: the start's height has the start's height error (P0's, and correlated as it is);
        #: ``h_ref_sigma`` gives an independent one, and another reference without it is
        #: taken as exact
        if h_ref_sigma is not None and not h_ref_sigma >= 0.0:
            raise ValueError(f"h_ref_sigma = {h_ref_sigma}: expected >= 0 m or None")
        self.h_ref_var = 0.0
        if self.vertical == VERTICAL_MODES["damped"]:
            if h_ref_sigma is not None:
                self.h_ref_var = float(h_ref_sigma) ** 2
            elif self.h_ref == self.x[2]:
                self.h_ref_var = float(self.P[DR + 2, DR + 2])
                self.pxc[:, VREF] = self.P[:, DR + 2]
        #: covariance of the consider parameters (set on the first :meth:`run`), the mask
        #: of those that are estimated (:data:`ESTIMABLE`) and their estimates
        self.Pcc: Array | None = None
        self.est = np.zeros(GNSS_ERR)
        for c in np.asarray(estimate, dtype=np.int64).reshape(-1):
            if c not in ESTIMABLE:
                raise ValueError(
                    f"estimate = {c}: expected consider indices from {sorted(ESTIMABLE)}"
                )
            self.est[c] = 1.0
        self.c_hat = np.zeros(GNSS_ERR)
        self.t = float(t0)
        self.n_seen = 0
        #: filter_loop's memory across chunks: the previous raw gyro sample (0:3), how many
        #: samples were seen (3: 0, 1, 2 = two or more), the raw sample before that (4:7),
        #: for the lever-arm terms and a point sample's ZARU, and the last two samples' ZARU
        #: flags (7, 8: that ZARU comes two samples late), whether the last odometer update
        #: was applied (9: its tick rounding, ins.consider.ODO_TICK, is the next one's), the
        #: forward speed at the odometer point after the previous sample (10; 11: less its
        #: lever term, the tick model's; NaN before the first), the time of the last GNSS
        #: fix whose correlated error was carried (12; NaN before the first)
        self.lever_mem = np.zeros(14)
        self.lever_mem[10:13] = np.nan
        self.lever_mem[13] = 2.0  # 13: at the alignment's standstill (2), at a later one (1)
        #: whether an NHC or odometer update was scheduled yet (the reported covariance)
        self.body_aided = False
        self.report_second_order = bool(report_second_order)

    def _widen(self, nc: int) -> None:
        """Give the consider block ``nc`` columns (new ones: zero, not estimated)."""
        k0 = self.pxc.shape[1]
        if nc <= k0:
            return
        assert self.Pcc is not None
        self.pxc = np.hstack([self.pxc, np.zeros((N_STATES, nc - k0))])
        Pcc = np.zeros((nc, nc))
        Pcc[:k0, :k0] = self.Pcc
        self.Pcc = Pcc
        self.est = np.r_[self.est, np.zeros(nc - k0)]
        self.c_hat = np.r_[self.c_hat, np.zeros(nc - k0)]

    def run(
        self,
        t: ArrayLike,
        gyro: ArrayLike,
        accel: ArrayLike,
        schedule: Schedule,
        record_cov: bool = False,
    ) -> FilterChunk:
        """Process samples ``t`` (n,), raw ``gyro`` (n, 3) rad/s, ``accel`` (n, 3) m/s^2.

        ``record_cov`` keeps the full covariance of every row in ``FilterChunk.P``.
        """  # fmt: skip
        t = np.ascontiguousarray(t, dtype=float).reshape(-1)
        gyro = np.ascontiguousarray(gyro, dtype=float).reshape(-1, 3)
        accel = np.ascontiguousarray(accel, dtype=float).reshape(-1, 3)
        n = t.size
        if gyro.shape[0] != n or accel.shape[0] != n or schedule.n != n:
            raise ValueError(
                f"run: t has {n} rows, gyro {gyro.shape[0]}, accel {accel.shape[0]}, "
                f"schedule {schedule.n}: expected equal"
            )
        first_point = self.kind == KINDS["point"] and self.mem[13] == 0.0
        d = np.diff(np.r_[self.t, t])
        if np.any(d[1:] <= 0) or (d.size and (d[0] < 0 if first_point else d[0] <= 0)):
            raise ValueError("run: time stamps must increase strictly from t0")
        # log rows: the scheduled updates, and the previous chunk's last two ZARUs, which
        # a point sample's ZARU applies two samples late (filter_loop)
        m = schedule.count() + 2
        out_x, out_b, out_s = np.empty((n, 10)), np.empty((n, 6)), np.empty((n, N_STATES))
        out_P = np.empty((n if record_cov else 0, N_STATES, N_STATES))
        lk, lt = np.empty(m, np.int64), np.empty(m, np.int64)
        ly, ls, ln = np.empty((m, 3)), np.empty((m, 3)), np.empty(m)
        ld = np.empty((m, N_STATES))
        nz = self.noise
        if self.Pcc is None:
            self.Pcc = np.diag(consider_variances(nz, 0.0)[:GNSS_ERR])
            self.Pcc[NHC_POINT, NHC_POINT] = float(schedule.nhc_param_sigma[0]) ** 2
            self.Pcc[NHC_SLIP, NHC_SLIP] = float(schedule.nhc_param_sigma[1]) ** 2
            self.Pcc[ODO_POINT, ODO_POINT] = float(schedule.odo_param_sigma[0]) ** 2
            self.Pcc[ODO_TURN, ODO_TURN] = float(schedule.odo_param_sigma[1]) ** 2
            self.Pcc[VREF, VREF] = self.h_ref_var
        self.Pcc[0, 0] = float(schedule.odo_scale[0]) ** 2  # this block's odometer
        if float(schedule.odo_tick[0]) > 0.0:  # its tick rounding: the augmented state
            self.est[ODO_TICK] = self.est[ODO_TICK_NEXT] = 1.0
        if float(schedule.odo_roll[2]) > 0.0:  # its rolling-radius error, likewise
            self.est[ODO_ROLL] = 1.0
        gs = slice(GNSS_ERR, GNSS_ERR + 3)
        if float(schedule.gnss_corr[3]) > 0.0 and (
            self.pxc.shape[1] == GNSS_ERR or self.est[GNSS_ERR] == 0.0
        ):
            # the fixes' correlated error: its columns, estimated from its stationary prior
            self._widen(GNSS_ERR + 3)
            self.Pcc[gs, gs] = np.diag(np.asarray(schedule.gnss_corr[:3], float) ** 2)
            self.est[gs] = 1.0
        if np.any(np.asarray(schedule.rest_var) > 0.0) and self.pxc.shape[1] < N_CONSIDER:
            # the A/D's rest offsets: estimated while the car stands, none yet (the
            # alignment's standstill has its offsets in the bias; filter_loop)
            self._widen(N_CONSIDER)
            self.est[REST_OFF : REST_OFF + 6] = 1.0
        self.body_aided = self.body_aided or bool(
            np.any(schedule.nhc_flag) or np.any(schedule.odo_flag)
        )
        so_cov = (
            float(schedule.second_order[0])
            if self.body_aided and self.report_second_order
            else 0.0
        )
        u = filter_loop(  # type: ignore[call-arg]  # numba dispatcher: no signature for mypy
            self.x, self.mem, self.bias, self.P, self.pxc, self.Pcc, self.est, self.c_hat,
            self.t, t, gyro, accel,
            self.kind, self.vertical,
            self.h_ref, self.k1, self.k2, nz.q_a, nz.q_g, nz.q_ba, nz.tau_g, nz.var_bg,
            self.hold_var, *schedule.arrays(), self.lever_mem, so_cov,
            out_x, out_b, out_s, out_P, lk, lt, ly, ls, ln, ld,
        )  # fmt: skip
        if n:
            self.t = float(t[-1])
        self.n_seen += n
        P = out_P if record_cov else None
        pad = N_CONSIDER - self.c_hat.size  # the GNSS error's columns, when never scheduled
        return FilterChunk(
            t, out_x, out_b, out_s, t[lk[:u]], lt[:u], ly[:u], ls[:u], ln[:u], ld[:u], P,
            np.r_[self.c_hat, np.zeros(pad)],
            np.r_[np.sqrt(np.maximum(np.diag(self.Pcc), 0.0)), np.zeros(pad)], so_cov > 0.0,
        )  # fmt: skip


def bench_speed(n: int = 200_000, repeats: int = 3) -> dict[str, float]:
    """Filter throughput, samples/s on one core (best of ``repeats``), for ``insbench perf``.

    A synthetic 20 Hz log of ``n`` samples: ``"propagate"`` runs strapdown and the full
    covariance propagation at every sample with no update; ``"nhc+odo"`` adds an NHC and
    an odometer update at every sample; ``"nhc+odo_ticks"`` takes the odometer's tick
    rounding and rolling error as states (``AidConfig.odo_noise = "ticks"``, the bench's).
    The first call compiles (or loads) the kernel.
    """
    import time

    from ins.strapdown import initial_state

    dt = 0.05
    t = np.arange(1, n + 1) * dt
    gyro = np.tile([0.001, -0.002, 0.01], (n, 1))
    accel = np.tile([0.1, 0.05, -9.79], (n, 1))
    noise = FilterNoise(
        np.full(3, 1e-6), np.full(3, 1e-8), np.zeros(3), np.full(3, 300.0), np.full(3, 1e-8)
    )
    x0 = initial_state(0.65, 2.2, 50.0, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    P0 = np.diag(np.r_[np.full(6, 1e-2), np.full(3, 1e-4), np.full(3, 1e-4), np.full(3, 1e-6)])
    cases = {
        "propagate": Schedule(n),
        "nhc+odo": Schedule(n, nhc_flag=np.ones(n, bool), odo_flag=np.ones(n, bool),
                            odo_z=np.zeros(n), odo_sigma=np.full(n, 0.05)),
    }  # fmt: skip
    cases["nhc+odo_ticks"] = Schedule(
        n, nhc_flag=np.ones(n, bool), odo_flag=np.ones(n, bool), odo_z=np.zeros(n),
        odo_sigma=np.full(n, 0.05), odo_mean=np.ones(1), odo_tick=np.full(1, 3.76e-4),
        odo_dt=np.full(n, dt), odo_chain=np.r_[0.0, np.ones(n - 1)],
        odo_roll=np.array([0.0016, 0.0008, 0.11]),
    )  # fmt: skip
    ErrorStateFilter(x0, P0, noise, t0=0.0).run(
        t[:10], gyro[:10], accel[:10], cases["nhc+odo"].slice(0, 10)
    )
    out = {}
    for name, sched in cases.items():
        best = np.inf
        for _ in range(repeats):
            flt = ErrorStateFilter(x0, P0, noise, t0=0.0, vertical="damped")
            t1 = time.perf_counter()
            flt.run(t, gyro, accel, sched)
            best = min(best, time.perf_counter() - t1)
        out[f"{name}_samples_per_s"] = n / best
    return out
