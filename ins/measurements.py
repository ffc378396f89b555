"""Aiding measurements of the 15-state error-state filter: models, Jacobians, noise.

Every measurement has a nonlinear model ``h(x)`` that predicts it from a navigation state
(``x`` (10,) in the :mod:`ins.strapdown` layout), the sensor-bias estimates ``bias`` (6,)
``[b_a (m/s^2), b_g (rad/s)]`` and, where needed, the raw gyro sample ``omega_m`` (3,)
rad/s. The filter forms the innovation ``y = h(x_hat) - z`` (predicted minus measured,
in the units of the measurement, position residuals in NED metres) and its Jacobian
``H`` with ``y = H dx + noise`` for the error state ``dx`` of :mod:`ins.errorstate`
(columns ``dr 0:3, dv 3:6, psi 6:9, db_a 9:12, db_g 12:15``).

Models (C = C_nb, l a body-frame lever arm from the IMU to the sensor point, m):

velocity    h = v_n (3); ZUPT is z = 0 while the car stands still. H = [0 I 0 0 0]
            (the paper's velocity measurement).
ZUPT        the same h and z, with the heading column that makes ``H N = 0`` for the
            filter's heading mode N (:func:`zupt_model`, ``ins.errorstate``, "Heading
            mode"): the observability constraint of Huang, Mourikis and Roumeliotis
            (OC-EKF, 2010). The ``zupt`` aid's; ``paper`` keeps the plain H.
ZARU        h = C^T omega_ie_n(lat) + b_g (3): a standing car's gyros read Earth rate
            plus bias; z = omega_m. Observes the gyro biases (and, weakly, the tilt).
NHC         h = rows (y, z) of C^T v_n + (omega_m - b_g) x l (2); z = 0: no lateral or
            vertical velocity at the contact point. The Earth and transport rates in the
            lever-arm term (< 1e-4 m/s) are left out of the model.
odometer    h = row x of the same body velocity (1); z = forward speed from the wheels.
            Both can take their second-order terms in the heading error into the update
            (:func:`body_velocity_second_order`; ``ins.aids.SECOND_ORDER``).
position    h = lla of the point at l (3), z = a GNSS fix or the surveyed start mark;
            residual mapped to NED metres with the radii at the estimate.

The ``*_model`` functions are numba kernels that write ``y``, ``H`` (m, 15) and ``R``
(m, m) into caller arrays; the classes below wrap them (and a plain numpy ``h``) for
offline use and tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ins import attitude, earth
from ins._numba import numba
from ins.strapdown import radii_jit

Array = NDArray[np.float64]

#: Error-state column offsets (the layout of :mod:`ins.errorstate`).
DR, DV, PSI, BA, BG = 0, 3, 6, 9, 12
N_STATES = 15
#: Measurement type codes, as logged in the innovation log.
VELOCITY, ZARU, NHC, ODOMETER, GNSS, MARK = 0, 1, 2, 3, 4, 5
TYPE_NAMES = ("velocity", "zaru", "nhc", "odometer", "gnss", "mark")
TYPE_UNITS = ("m/s", "rad/s", "m/s", "m/s", "m", "m")
#: what each component of a type's innovation is: the velocity (ZUPT) and the position fixes
#: in NED, the ZARU about the body axes, the NHC across the car and down (body)
TYPE_COMPONENTS = (
    ("north", "east", "down"), ("x", "y", "z"), ("lateral", "vertical"), ("forward",),
    ("north", "east", "down"), ("north", "east", "down"),
)


@numba.njit(cache=True)
def dcm_jit(x: Array, C: Array) -> None:
    """``C_nb`` (3, 3) of the quaternion ``x[6:10]``, written into ``C``."""
    w, a, b, c = x[6], x[7], x[8], x[9]
    C[0, 0] = w * w + a * a - b * b - c * c
    C[0, 1] = 2.0 * (a * b - w * c)
    C[0, 2] = 2.0 * (a * c + w * b)
    C[1, 0] = 2.0 * (a * b + w * c)
    C[1, 1] = w * w - a * a + b * b - c * c
    C[1, 2] = 2.0 * (b * c - w * a)
    C[2, 0] = 2.0 * (a * c - w * b)
    C[2, 1] = 2.0 * (b * c + w * a)
    C[2, 2] = w * w - a * a - b * b + c * c


@numba.njit(cache=True)
def _skew_into(v0, v1, v2, M, r0, c0, scale):
    """Add ``scale [v x]`` into ``M[r0:r0+3, c0:c0+3]``."""
    M[r0 + 0, c0 + 1] += -scale * v2
    M[r0 + 0, c0 + 2] += scale * v1
    M[r0 + 1, c0 + 0] += scale * v2
    M[r0 + 1, c0 + 2] += -scale * v0
    M[r0 + 2, c0 + 0] += -scale * v1
    M[r0 + 2, c0 + 1] += scale * v0


@numba.njit(cache=True)
def velocity_model(x, z, sigma, y, H, R):
    """Velocity measurement ``z`` (3,) m/s NED with 1-sigma ``sigma`` (3,)."""
    H[:, :] = 0.0
    R[:, :] = 0.0
    for i in range(3):
        y[i] = x[3 + i] - z[i]
        H[i, DV + i] = 1.0
        R[i, i] = sigma[i] * sigma[i]


@numba.njit(cache=True)
def zupt_model(x, z, sigma, y, H, R):
    """:func:`velocity_model` with the heading column that makes ``H N = 0``.

    The filter carries the unobservable rotation of its whole solution about the vertical,
    ``N``: ``dv = e_D x v^``, ``psi_D = -1`` (with ``dr = e_D x r^``; ``ins.errorstate``,
    "Heading mode"). ``[0 I 0]`` sees it as ``H N = e_D x v^``: at a standstill ``v^`` is
    the velocity error itself, so a ZUPT would read heading information out of its own
    velocity error. Its column ``psi_D`` is therefore ``e_D x v^ = (-v_E, v_N, 0)`` (the
    observability-constrained EKF: Huang, Mourikis and Roumeliotis, "Observability-based
    rules for designing consistent EKF SLAM estimators", IJRR 2010). Every other column is
    the Jacobian of ``h = v_n``, and at the truth's own velocity (zero) the extra column
    vanishes. Measured on ``triangle-3-stops`` (paper profile, seeds 1-30): median final
    error zupt 1.83 -> 2.09, zupt+nhc 1.92 -> 1.55, zupt+nhc+odo 1.50 -> 1.14 m, the zupt
    position NEES in band on 41 -> 95 % of the epochs (results/findings.md, "An
    observability-constrained ZUPT").
    """
    velocity_model(x, z, sigma, y, H, R)
    H[0, PSI + 2] = -x[4]
    H[1, PSI + 2] = x[3]


@numba.njit(cache=True)
def zaru_model(x, C, bias, omega_m, sigma, y, H, R):
    """Zero angular rate: ``z = omega_m`` (3,) rad/s, 1-sigma ``sigma`` (3,)."""
    H[:, :] = 0.0
    R[:, :] = 0.0
    lat, h = x[0], x[2]
    rm, _ = radii_jit(lat)
    w0, w2 = earth.RATE * np.cos(lat), -earth.RATE * np.sin(lat)
    d0, d2 = -earth.RATE * np.sin(lat), -earth.RATE * np.cos(lat)  # d omega_ie / d lat
    for i in range(3):
        # (C^T omega_ie)_i = C[0, i] w0 + C[2, i] w2
        y[i] = C[0, i] * w0 + C[2, i] * w2 + bias[3 + i] - omega_m[i]
        # psi: -C^T [omega_ie x]; row i of C^T [w x] is (C[:, i] x ... ) written out.
        # [w x] = [[0, -w2, 0], [w2, 0, -w0], [0, w0, 0]] for w = (w0, 0, w2).
        H[i, PSI + 0] = -(C[1, i] * w2)
        H[i, PSI + 1] = -(-C[0, i] * w2 + C[2, i] * w0)
        H[i, PSI + 2] = -(-C[1, i] * w0)
        H[i, DR + 0] = (C[0, i] * d0 + C[2, i] * d2) / (rm + h)
        H[i, BG + i] = -1.0
        R[i, i] = sigma[i] * sigma[i]


@numba.njit(cache=True)
def body_velocity_model(x, C, bias, omega_m, lever, rows, z, sigma, y, H, R):
    """Measure selected ``rows`` (k,) of the body velocity at ``lever`` (3,) m: NHC, odometer.

    ``z`` (k,) m/s measured, ``sigma`` (k,) 1-sigma; ``y`` (k,), ``H`` (k, 15), ``R`` (k, k).
    """
    H[:, :] = 0.0
    R[:, :] = 0.0
    vn, ve, vd = x[3], x[4], x[5]
    w0, w1, w2 = omega_m[0] - bias[3], omega_m[1] - bias[4], omega_m[2] - bias[5]
    l0, l1, l2 = lever[0], lever[1], lever[2]
    wl = (w1 * l2 - w2 * l1, w2 * l0 - w0 * l2, w0 * l1 - w1 * l0)
    for r in range(rows.shape[0]):
        i = rows[r]
        c0, c1, c2 = C[0, i], C[1, i], C[2, i]  # row i of C^T
        y[r] = c0 * vn + c1 * ve + c2 * vd + wl[i] - z[r]
        H[r, DV + 0] = c0
        H[r, DV + 1] = c1
        H[r, DV + 2] = c2
        # -row_i(C^T) [v x]  =  -(c x v)... written as  (v x c)
        H[r, PSI + 0] = ve * c2 - vd * c1
        H[r, PSI + 1] = vd * c0 - vn * c2
        H[r, PSI + 2] = vn * c1 - ve * c0
        # -row_i([l x])
        if i == 0:
            H[r, BG + 1] = l2
            H[r, BG + 2] = -l1
        elif i == 1:
            H[r, BG + 0] = -l2
            H[r, BG + 2] = l0
        else:
            H[r, BG + 0] = l1
            H[r, BG + 1] = -l0
        R[r, r] = sigma[r] * sigma[r]


@numba.njit(cache=True)
def body_velocity_second_order(x, C, P, rows, y, R, mean_w, var_w, arc_w=0.0):
    """Take the second-order terms of body-velocity ``rows`` (k,) into ``y`` (k,) and ``R``.

    In the error state (``C_true = exp([psi x]) C``, ``v_true = v_n - dv``) the row ``c``
    (column i of C) of :func:`body_velocity_model` is ``y = H dx + dx6^T M dx6 / 2 +
    O(3)``, ``dx6 = [dv, psi]``: the second-order part is ``-c^T [psi x] dv - c^T [psi
    x]^2 v_n / 2``, so ``M = [[0, [c x]^T], [[c x], (c.v) I - (c v^T + v c^T) / 2]]``.
    Forward, with the lateral error ``dv = -v psi_z`` that the NHC makes, it is ``-v
    psi_z^2 / 2``: a heading error shortens the speed along the estimated track by ``v (1 -
    cos psi)``, which the linear H misses. Gelb's truncated second-order filter (Applied
    Optimal Estimation, 1974, 6.1) for the prior covariance ``P`` (15, 15): ``mean_w``
    times the expected value ``tr(M P) / 2`` is taken out of the innovation, ``var_w``
    times its covariance ``tr(M_r P M_s P) / 2`` (Gaussian ``dx``) is added to ``R``.
    Both weights zero (``off``): nothing is done.

    ``arc_w`` (1: on) takes the velocity error across the track as a turn of the velocity
    (an arc), not as a step off it (a tangent). Which it is, the additive ``dv`` cannot
    say: a heading error that the velocity shares (the start's: the first acceleration
    turns the velocity with the attitude) leaves the body velocity exact, ``c_true^T v_true
    = c^T v_n``, while ``tr(M P) / 2`` reads it as the tangent's and takes out ``-v sigma^2 /
    2``. On the arc the true velocity is shorter along the track by ``phi^2 v_h / 2``, with
    ``phi = w^T dv / |w|^2`` the turn and ``w = v_n x e_d`` the horizontal normal; its mean,
    ``E[phi^2] c^T v_h / 2``, is taken out too (``E[phi^2]`` at most the heading's variance:
    a turn by more is no heading error's, and at a crawl ``dv / v`` is no small angle).
    Exact to the second order for a velocity turned by any share of the heading error, or
    by all of part of it (tests/test_measurements.py).
    """
    if mean_w == 0.0 and var_w == 0.0:
        return
    k = rows.shape[0]
    M = np.zeros((k, 6, 6))
    for r in range(k):
        i = rows[r]
        c0, c1, c2 = C[0, i], C[1, i], C[2, i]
        cv = c0 * x[3] + c1 * x[4] + c2 * x[5]
        # psi rows, dv columns: [c x]; dv rows, psi columns: its transpose
        M[r, 3, 1], M[r, 3, 2] = -c2, c1
        M[r, 4, 0], M[r, 4, 2] = c2, -c0
        M[r, 5, 0], M[r, 5, 1] = -c1, c0
        c = (c0, c1, c2)
        for a in range(3):
            for b in range(3):
                M[r, b, 3 + a] = M[r, 3 + a, b]
                M[r, 3 + a, 3 + b] = -0.5 * (c[a] * x[3 + b] + x[3 + a] * c[b])
            M[r, 3 + a, 3 + a] += cv
    P6 = np.ascontiguousarray(P[DV : PSI + 3, DV : PSI + 3])
    MP = np.empty((k, 6, 6))
    for r in range(k):
        MP[r] = M[r] @ P6
        y[r] -= mean_w * 0.5 * np.trace(MP[r])
    if arc_w > 0.0:
        w0, w1 = x[4], -x[3]  # v_n x e_d: where a turn of the velocity moves it
        ww = w0 * w0 + w1 * w1
        if ww > 1e-6:  # E[phi^2], phi = w^T dv / |w|^2
            phi2 = w0 * w0 * P[DV, DV] + 2.0 * w0 * w1 * P[DV, DV + 1] + w1 * w1 * P[DV + 1, DV + 1]
            # at most the heading's own variance: a turn by more than the heading error is
            # no heading's (and at a crawl, dv / v is no small angle)
            phi2 = min(phi2 / (ww * ww), P[PSI + 2, PSI + 2])
            for r in range(k):
                i = rows[r]
                y[r] -= arc_w * 0.5 * phi2 * (C[0, i] * x[3] + C[1, i] * x[4])
    if var_w > 0.0:
        for r in range(k):
            for s in range(r + 1):
                v = var_w * 0.5 * np.trace(MP[r] @ MP[s])
                R[r, s] += v
                if s != r:
                    R[s, r] += v


@numba.njit(cache=True)
def velocity_second_order_cov(v, P_psi, w, out):
    """``w`` times the covariance (3, 3) of the velocity error's second order, into ``out``.

    ``v`` (3,) the estimated ``v_n``, ``P_psi`` (3, 3) the attitude error's covariance.
    Where the NHC and the odometer hold the body velocity, ``C^T v^ = C_true^T v_true``,
    the true velocity is the estimate turned by the attitude error, ``v_true = exp([psi
    x]) v^`` (``C_true = exp([psi x]) C``), so the error is ``dv = v^ - v_true = -[psi x]
    v^ - [psi x]^2 v^ / 2 + O(3)``. The linear covariance carries the first term (through
    ``P_vpsi``). The second is ``q_i = psi^T A_i psi / 2`` with ``A_i = v_i I - (e_i v^T + v
    e_i^T) / 2``; its mean ``tr(A_i P_psi) / 2`` is what the ``mean`` second order of the
    NHC and the odometer takes out of the estimate (:func:`body_velocity_second_order`),
    and for a Gaussian psi its covariance is ``tr(A_i P_psi A_j P_psi) / 2`` (Isserlis),
    uncorrelated with the linear part (odd moments vanish). For a heading error alone it is
    ``v^2 sigma_psi^4 / 2`` along the track: 21 mm/s at 3 m/s with 0.1 rad of heading
    sigma, where the odometer holds the speed to a few mm/s. It is the heading's banana:
    the true velocity lies on an arc about the estimate, not on the tangent the linear
    covariance spans.
    """
    A = np.empty((3, 3, 3))
    for i in range(3):
        for a in range(3):
            for b in range(3):
                A[i, a, b] = -0.5 * ((v[b] if a == i else 0.0) + (v[a] if b == i else 0.0))
            A[i, a, a] += v[i]
    AP = np.empty((3, 3, 3))
    for i in range(3):
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += A[i, a, c] * P_psi[c, b]
                AP[i, a, b] = s
    for i in range(3):
        for j in range(i + 1):
            s = 0.0
            for a in range(3):
                for b in range(3):
                    s += AP[i, a, b] * AP[j, b, a]
            out[i, j] = out[j, i] = 0.5 * w * s


def velocity_second_order_covariance(v_n: ArrayLike, P_psi: ArrayLike) -> Array:
    """Covariance (..., 3, 3) of the velocity error's second order, over leading axes.

    ``v_n`` (..., 3), ``P_psi`` (..., 3, 3), broadcast against each other: the
    ``tr(A_i P A_j P) / 2`` of :func:`velocity_second_order_cov` (the filter's per-sample
    kernel), for a whole series at once in numpy.
    """
    v = np.asarray(v_n, dtype=float)
    P = np.asarray(P_psi, dtype=float)
    if v.shape[-1:] != (3,) or P.shape[-2:] != (3, 3):
        raise ValueError(
            f"velocity_second_order_covariance: v_n {v.shape} and P_psi {P.shape}, "
            "expected (..., 3) and (..., 3, 3)"
        )
    eye = np.eye(3)
    # A[..., i, a, b] = v_i delta_ab - (delta_ai v_b + v_a delta_bi) / 2
    A = v[..., :, None, None] * eye - 0.5 * (
        eye[:, :, None] * v[..., None, None, :] + v[..., None, :, None] * eye[:, None, :]
    )
    AP = np.einsum("...iac,...cb->...iab", A, P)
    return 0.5 * np.einsum("...iab,...jba->...ij", AP, AP)


@numba.njit(cache=True)
def add_lever_gyro_noise(R, rows, lever, sigma_g):
    """Add the gyro sample noise carried by the lever-arm term ``omega x l`` to ``R`` (k, k).

    ``(dw x l)_i`` for body rows ``rows`` (k,), ``sigma_g`` (3,) rad/s the white noise of
    one gyro sample per axis: ``R += S Sigma_w S^T`` with ``S = -[l x]`` restricted to rows.
    """
    l0, l1, l2 = lever[0], lever[1], lever[2]
    S = np.array([[0.0, l2, -l1], [-l2, 0.0, l0], [l1, -l0, 0.0]])
    for a in range(rows.shape[0]):
        for b in range(rows.shape[0]):
            s = 0.0
            for k in range(3):
                s += S[rows[a], k] * sigma_g[k] ** 2 * S[rows[b], k]
            R[a, b] += s


@numba.njit(cache=True)
def position_model(x, C, lever, z_lla, sigma, y, H, R):
    """Position fix ``z_lla`` (3,) (rad, rad, m) of the point at ``lever``; ``sigma`` (3,) m NED."""
    H[:, :] = 0.0
    R[:, :] = 0.0
    lat, h = x[0], x[2]
    rm, rn = radii_jit(lat)
    rm += h
    rn += h
    cl = np.empty(3)
    for i in range(3):
        cl[i] = C[i, 0] * lever[0] + C[i, 1] * lever[1] + C[i, 2] * lever[2]
    y[0] = (x[0] + cl[0] / rm - z_lla[0]) * rm
    y[1] = (x[1] + cl[1] / (rn * np.cos(lat)) - z_lla[1]) * rn * np.cos(lat)
    y[2] = -(x[2] - cl[2] - z_lla[2])
    for i in range(3):
        H[i, DR + i] = 1.0
        R[i, i] = sigma[i] * sigma[i]
    _skew_into(cl[0], cl[1], cl[2], H, 0, PSI, 1.0)


# --- numpy wrappers: one small object per measurement -------------------------------------


def _buffers(m: int) -> tuple[Array, Array, Array]:
    return np.empty(m), np.empty((m, N_STATES)), np.empty((m, m))


def _dcm(x: Array) -> Array:
    C = np.empty((3, 3))
    dcm_jit(np.ascontiguousarray(x, dtype=float), C)
    return C


def _vec3(v: ArrayLike, name: str) -> Array:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.repeat(a, 3)
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} = {v!r}: expected 1 or 3 finite numbers")
    return a


@dataclass(frozen=True)
class Velocity:
    """NED velocity measurement (ZUPT with ``z = 0``); sigma (3,) m/s."""

    sigma: ArrayLike = 0.01
    code = VELOCITY

    def h(self, x: Array, bias: Array, omega_m: Array) -> Array:
        """Predicted v_n (3,)."""
        return np.asarray(x[3:6], dtype=float)

    def evaluate(self, x: Array, bias: Array, omega_m: Array, z: ArrayLike = (0.0, 0.0, 0.0)):
        """Innovation y (3,), H (3, 15), R (3, 3)."""
        y, H, R = _buffers(3)
        velocity_model(np.asarray(x, float), _vec3(z, "z"), _vec3(self.sigma, "sigma"), y, H, R)
        return y, H, R


@dataclass(frozen=True)
class Zupt(Velocity):
    """Observability-constrained ZUPT (:func:`zupt_model`); sigma (3,) m/s.

    Its nonlinear model is the true velocity turned into the estimate's heading,
    ``h = R_D(-psi_D) v_n`` (``psi_D`` the heading component of the error state, ``R_D(a)``
    the turn by ``a`` about the down axis): zero whenever the car stands, whatever the
    heading error, like ``v_n`` itself. At the estimate it predicts ``v_n`` (:meth:`h`, as
    :class:`Velocity`); :func:`zupt_model`'s H is that model's exact Jacobian (tests).
    """

    def evaluate(self, x: Array, bias: Array, omega_m: Array, z: ArrayLike = (0.0, 0.0, 0.0)):
        """Innovation y (3,), H (3, 15), R (3, 3)."""
        y, H, R = _buffers(3)
        zupt_model(np.asarray(x, float), _vec3(z, "z"), _vec3(self.sigma, "sigma"), y, H, R)
        return y, H, R


@dataclass(frozen=True)
class Zaru:
    """Zero angular-rate update at standstill; sigma (3,) rad/s per sample."""

    sigma: ArrayLike = 1e-3
    code = ZARU

    def h(self, x: Array, bias: Array, omega_m: Array) -> Array:
        """Predicted gyro output at rest (3,) rad/s."""
        C = attitude.dcm_from_quat(x[6:10])
        return C.T @ earth.omega_ie_n(x[0]) + np.asarray(bias[3:6])

    def evaluate(self, x: Array, bias: Array, omega_m: Array, z: ArrayLike | None = None):
        """Innovation y (3,), H (3, 15), R (3, 3); z is the gyro sample ``omega_m``."""
        y, H, R = _buffers(3)
        x = np.asarray(x, float)
        zaru_model(
            x,
            _dcm(x),
            np.asarray(bias, float),
            np.asarray(omega_m, float),
            _vec3(self.sigma, "sigma"),
            y,
            H,
            R,
        )
        return y, H, R


@dataclass(frozen=True)
class BodyVelocity:
    """Body-frame velocity rows at a lever arm: NHC (rows 1, 2) or odometer (row 0)."""

    rows: tuple[int, ...] = (1, 2)
    sigma: ArrayLike = 0.05
    lever_b: ArrayLike = field(default=(0.0, 0.0, 0.0))
    code = NHC

    def h(self, x: Array, bias: Array, omega_m: Array) -> Array:
        """Predicted body velocity rows (k,) m/s."""
        C = attitude.dcm_from_quat(x[6:10])
        w = np.asarray(omega_m) - np.asarray(bias[3:6])
        return (C.T @ x[3:6] + np.cross(w, _vec3(self.lever_b, "lever_b")))[list(self.rows)]

    def evaluate(self, x: Array, bias: Array, omega_m: Array, z: ArrayLike | None = None):
        """Innovation y (k,), H (k, 15), R (k, k)."""
        k = len(self.rows)
        rows = np.asarray(self.rows, dtype=np.int64)
        zz = np.zeros(k) if z is None else np.asarray(z, float).reshape(k)
        sig = np.broadcast_to(np.asarray(self.sigma, float), (k,)).copy()
        y, H, R = _buffers(k)
        x = np.asarray(x, float)
        body_velocity_model(
            x,
            _dcm(x),
            np.asarray(bias, float),
            np.asarray(omega_m, float),
            _vec3(self.lever_b, "lever_b"),
            rows,
            zz,
            sig,
            y,
            H,
            R,
        )
        return y, H, R

    def second_order(
        self, x: Array, P: ArrayLike, mean_w: float = 1.0, var_w: float = 1.0, arc_w: float = 0.0
    ):
        """Return ``(dy (k,), dR (k, k))``: the second-order change to y and R for prior ``P``.

        ``P`` (15, 15); :func:`body_velocity_second_order` with the weights given.
        """
        k = len(self.rows)
        y, R = np.zeros(k), np.zeros((k, k))
        x = np.asarray(x, float)
        P = np.ascontiguousarray(P, dtype=float)
        rows = np.asarray(self.rows, dtype=np.int64)
        body_velocity_second_order(
            x, _dcm(x), P, rows, y, R, float(mean_w), float(var_w), float(arc_w)
        )
        return y, R


def Nhc(sigma: ArrayLike = 0.05, lever_b: ArrayLike = (0.0, 0.0, 0.0)) -> BodyVelocity:  # noqa: N802
    """Non-holonomic constraint: zero lateral and vertical velocity at ``lever_b``."""
    return BodyVelocity((1, 2), sigma, lever_b)


@dataclass(frozen=True)
class Odometer(BodyVelocity):
    """Forward speed at the rear axle (``lever_b``); sigma m/s."""

    rows: tuple[int, ...] = (0,)
    sigma: ArrayLike = 0.05
    code = ODOMETER


@dataclass(frozen=True)
class Position:
    """Position fix (GNSS antenna or surveyed mark) of the point at ``lever_b``; sigma (3,) m."""

    sigma: ArrayLike = 2.0
    lever_b: ArrayLike = field(default=(0.0, 0.0, 0.0))
    code = GNSS

    def h(self, x: Array, bias: Array, omega_m: Array) -> Array:
        """Predicted lla (3,) of the point."""
        C = attitude.dcm_from_quat(x[6:10])
        return earth.lla_from_ned(x[0], x[1], x[2], C @ _vec3(self.lever_b, "lever_b"))

    def evaluate(self, x: Array, bias: Array, omega_m: Array, z: ArrayLike = (0.0, 0.0, 0.0)):
        """Innovation y (3,) NED m, H (3, 15), R (3, 3); z the measured lla."""
        y, H, R = _buffers(3)
        x = np.asarray(x, float)
        position_model(
            x,
            _dcm(x),
            _vec3(self.lever_b, "lever_b"),
            np.asarray(z, float),
            _vec3(self.sigma, "sigma"),
            y,
            H,
            R,
        )
        return y, H, R


def position_residual_ned(x: Array, h_lla: Array, z_lla: Array) -> Array:
    """``h - z`` of two lla points (3,) in NED metres with the radii at ``x`` (numpy)."""
    m, n = earth.radii(x[0])
    d = np.asarray(h_lla, float) - np.asarray(z_lla, float)
    return np.array([d[0] * (m + x[2]), d[1] * (n + x[2]) * np.cos(x[0]), -d[2]])


# --- the per-sample schedule the filter loop consumes -------------------------------------


#: Default of the Schedule arrays that ``__post_init__`` fills in (typed as arrays).
_FILLED: Any = None

@dataclass
class Schedule:
    """Measurements prepared for the filter loop, one row per IMU sample (n samples).

    A flag ``*_flag[k]`` applies that measurement after sample k; ``rest_change[k]`` marks
    where the car starts or stops after sample k (the log starts at a standstill), where
    the offset an undithered A/D holds at rest changes, of variances ``rest_var`` (6,)
    (accelerometer then gyro, (m/s^2)^2 and (rad/s)^2;
    :meth:`ins.imu_model.ImuErrorModel.rest_offset_sigmas`; ins.errorstate, "Rest
    offset"): each flag toggles the standstill state the filter keeps from one run to the
    next, so a stream's schedules are slices of one log's (:meth:`slice`). Per-sample
    values:
    ``vel_z`` (n, 3) m/s and ``vel_sigma`` (n, 3) (ZUPT: zeros and the ZUPT sigma),
    ``still_q_a`` (n, 3) the accelerometer white-noise density^2 ((m/s^2)^2/Hz) of the step
    that ends at sample k where it is > 0 (the samples' own at a standstill:
    ``ins.aids.rest_accel_noise``; the filter takes the smaller of it and its own), 0: the
    filter's own;
    ``zupt_oc`` (1,) > 0 when the velocity measurement is the observability-constrained ZUPT
    (:func:`zupt_model`; zero: the paper's ``H = [0 I 0]``),
    ``nhc_z`` (n, 2) m/s the body lateral and vertical velocity (zeros: the constraint),
    ``nhc_lat_sigma`` (n,) m/s the lateral NHC sigma where > 0 (the wheels stand off a
    detected standstill: ``ins.aids.AidConfig.nhc_stopped_sigma_m_s``), else the moving one,
    ``odo_z``/``odo_sigma`` (n,) m/s, ``gnss_lla`` (n, 3) rad, rad, m and ``gnss_sigma``
    (n, 3) m NED. Constant per type: ``zaru_sigma`` (3,) rad/s, ``nhc_sigma`` (2,) m/s
    and ``nhc_sigma_speed`` (2,) its growth per m/s of forward speed, ``nhc_sigma_rate`` (2,)
    m its growth with the body's roll (lateral row) and pitch (vertical row) rate, added in
    quadrature (``sqrt((a + b |v_x|)^2 + (c omega)^2)``; the car rolling and pitching on its
    springs moves the body point over its contact),
    lever arms (3,) m body FRD, ``odo_mean`` (1,) > 0 when the speed is the mean over the
    sample interval (predicted as the mean of the interval's end speeds), ``nhc_slip`` (1,) s the
    lateral slip of the NHC point per lateral acceleration (``v_y = slip * omega_z * v_x``
    is the expected lateral velocity), ``nhc_param_sigma`` (2,) and ``odo_param_sigma`` (2,)
    the priors of the estimated aid-model parameters (zero: not modelled; ins.consider),
    ``gyro_sigma`` (3,) rad/s the white noise of one
    gyro sample (it reaches NHC and odometer through their lever arms), ``odo_scale`` (1,)
    the 1-sigma relative scale error of the odometer (consider noise on the position),
    ``odo_slip`` (1,) s the driven wheels' longitudinal slip per forward acceleration (the
    odometer reads ``v_x + slip * a_x``), ``odo_tick`` (1,) m the 1-sigma rounding of the
    odometer's distance at one reading (0: its speeds' noise is white; ins.consider.ODO_TICK)
    with ``odo_dt`` (n,) s each reading's interval and ``odo_chain`` (n,) 1 where the
    previous reading is scheduled too (its rounding is this one's), ``odo_roll`` (3,) the
    odometer's rolling-radius error, a Gauss-Markov error of 1-sigma ``a + b |v_x|`` m/s and
    correlation time s (a, b, tau; tau 0: none; ins.consider.ODO_ROLL), ``second_order``
    (2,) the weights of the NHC's and the odometer's second-order mean and variance
    (:func:`body_velocity_second_order`; zeros: the linear model), ``gnss_corr`` (4,) the
    fixes' correlated error, a first-order Gauss-Markov error per axis of 1-sigma N, E, D m
    (part of ``gnss_sigma``) and correlation time s (tau 0: none, the fixes are white;
    ins.consider.GNSS_ERR), ``mark_lla``
    (3,), ``mark_sigma`` (3,) m. ``gate`` (4,) rejects an update whose NIS exceeds
    ``gate[dim]`` (inf: never).
    """

    n: int
    vel_flag: Array = _FILLED
    vel_z: Array = _FILLED
    vel_sigma: Array = _FILLED
    zupt_oc: Array = _FILLED
    still_q_a: Array = _FILLED
    zaru_flag: Array = _FILLED
    zaru_sigma: Array = _FILLED
    rest_change: Array = _FILLED
    rest_var: Array = _FILLED
    nhc_flag: Array = _FILLED
    nhc_z: Array = _FILLED
    nhc_lat_sigma: Array = _FILLED
    nhc_sigma: Array = _FILLED
    nhc_sigma_speed: Array = _FILLED
    nhc_sigma_rate: Array = _FILLED
    nhc_lever: Array = _FILLED
    nhc_slip: Array = _FILLED
    nhc_param_sigma: Array = _FILLED
    odo_param_sigma: Array = _FILLED
    gyro_sigma: Array = _FILLED
    odo_flag: Array = _FILLED
    odo_z: Array = _FILLED
    odo_sigma: Array = _FILLED
    odo_lever: Array = _FILLED
    odo_mean: Array = _FILLED
    odo_scale: Array = _FILLED
    odo_slip: Array = _FILLED
    odo_dt: Array = _FILLED
    odo_chain: Array = _FILLED
    odo_tick: Array = _FILLED
    odo_roll: Array = _FILLED
    second_order: Array = _FILLED
    gnss_flag: Array = _FILLED
    gnss_lla: Array = _FILLED
    gnss_sigma: Array = _FILLED
    gnss_lever: Array = _FILLED
    gnss_corr: Array = _FILLED
    mark_flag: Array = _FILLED
    mark_lla: Array = _FILLED
    mark_sigma: Array = _FILLED
    mark_lever: Array = _FILLED
    gate: Array = _FILLED

    _PER_SAMPLE = {
        "vel_flag": (), "vel_z": (3,), "vel_sigma": (3,), "still_q_a": (3,), "zaru_flag": (),
        "rest_change": (),
        "nhc_flag": (), "nhc_z": (2,), "nhc_lat_sigma": (),
        "odo_flag": (), "odo_z": (), "odo_sigma": (), "odo_dt": (), "odo_chain": (),
        "gnss_flag": (), "gnss_lla": (3,),
        "gnss_sigma": (3,), "mark_flag": (),
    }  # fmt: skip
    _CONSTANT = {
        "zupt_oc": (1, 0.0), "zaru_sigma": (3, 1e-3), "rest_var": (6, 0.0),
        "nhc_sigma": (2, 0.05),
        "nhc_sigma_speed": (2, 0.0), "nhc_sigma_rate": (2, 0.0), "nhc_lever": (3, 0.0),
        "nhc_slip": (1, 0.0), "nhc_param_sigma": (2, 0.0), "odo_param_sigma": (2, 0.0),
        "gyro_sigma": (3, 0.0),
        "odo_lever": (3, 0.0), "odo_mean": (1, 0.0), "odo_scale": (1, 0.0),
        "odo_slip": (1, 0.0), "odo_tick": (1, 0.0), "odo_roll": (3, 0.0), "second_order": (3, 0.0),
        "gnss_lever": (3, 0.0), "gnss_corr": (4, 0.0), "mark_lla": (3, 0.0),
        "mark_sigma": (3, 0.05), "mark_lever": (3, 0.0), "gate": (4, np.inf),
    }  # fmt: skip

    def __post_init__(self) -> None:
        n = int(self.n)
        if n < 0:
            raise ValueError(f"Schedule.n = {self.n!r}: expected a count >= 0")
        for name, shape in self._PER_SAMPLE.items():
            v = getattr(self, name)
            flag = name.endswith("_flag") or name == "rest_change"
            if v is None:
                v = np.zeros((n, *shape), dtype=np.bool_ if flag else float)
            v = np.ascontiguousarray(v, dtype=np.bool_ if flag else float)
            if v.shape != (n, *shape):
                raise ValueError(f"Schedule.{name}: shape {v.shape}, expected {(n, *shape)}")
            setattr(self, name, v)
        for name, (size, default) in self._CONSTANT.items():
            v = getattr(self, name)
            v = (
                np.full(size, default)
                if v is None
                else np.ascontiguousarray(v, dtype=float).reshape(-1)
            )
            if v.size == 1 and size > 1:
                v = np.full(size, float(v[0]))
            if v.shape != (size,):
                raise ValueError(f"Schedule.{name}: {size} numbers expected, got {v.shape}")
            setattr(self, name, v)
        self.n = n

    def slice(self, a: int, b: int) -> Schedule:
        """Return the rows ``a:b`` (constants shared)."""
        kw = {k: getattr(self, k)[a:b] for k in self._PER_SAMPLE}
        kw.update({k: getattr(self, k) for k in self._CONSTANT})
        return Schedule(n=len(range(self.n)[a:b]), **kw)

    def count(self) -> int:
        """Count the scheduled updates (an upper bound on the innovation-log rows)."""
        return int(sum(getattr(self, k).sum() for k in self._PER_SAMPLE if k.endswith("_flag")))

    def arrays(self) -> tuple:
        """Return the arrays in the order of the filter kernel's arguments."""
        return (
            self.vel_flag, self.vel_z, self.vel_sigma, self.zupt_oc, self.still_q_a,
            self.zaru_flag, self.zaru_sigma, self.rest_change, self.rest_var,
            self.nhc_flag, self.nhc_z, self.nhc_lat_sigma, self.nhc_sigma, self.nhc_sigma_speed,
            self.nhc_sigma_rate, self.nhc_lever, self.nhc_slip,
            self.gyro_sigma, self.odo_flag, self.odo_z,
            self.odo_sigma, self.odo_lever, self.odo_mean, self.odo_scale, self.odo_slip,
            self.odo_dt, self.odo_chain, self.odo_tick, self.odo_roll, self.second_order,
            self.gnss_flag,
            self.gnss_lla, self.gnss_sigma, self.gnss_lever, self.gnss_corr, self.mark_flag,
            self.mark_lla,
            self.mark_sigma,
            self.mark_lever, self.gate,
        )  # fmt: skip
