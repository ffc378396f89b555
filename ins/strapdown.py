"""NED strapdown mechanization with Earth rate, transport rate, Coriolis and normal gravity.

Paper eq. 13-15 (attitude, velocity, position in the local NED frame), in the
two-speed-free form of Savage, *Strapdown Analytics* (2000), ch. 7 and 19, for IMU
samples of rate ``omega_ib_b`` (rad/s) and specific force ``f_b`` (m/s^2), FRD body.

Sample kinds (see :mod:`ins`):

``interval_mean``
    sample j is the mean over (t_{j-1}, t_j]: increments ``dtheta = omega dt``,
    ``dv = f dt``; coning ``(1/12) dtheta_prev x dtheta`` and sculling
    ``(1/12)(dtheta_prev x dv + dv_prev x dtheta)`` (rates linear over two intervals).
``point``
    sample j is the value at t_j. Increments over [t_{j-1}, t_j] integrate the quadratic
    through the last three samples, ``dt (5 x_j + 8 x_{j-1} - x_{j-2}) / 12`` (third
    order; the trapezoid ``dt (x_j + x_{j-1}) / 2`` for the first interval), with the
    coning ``(1/12)(w_{j-1} dt) x (w_j dt)`` and sculling
    ``(1/12)((w_{j-1} dt) x (f_j dt) + (f_{j-1} dt) x (w_j dt))`` of rates linear inside
    the interval (exact for linear rates). Uniform stamps are assumed for the three-sample
    formula (each step uses its own dt).

One step from t_k to t_{k+1} = t_k + dt (state at t_k, increments over the interval):

1. rotation vector ``phi = dtheta + coning``; body velocity increment with the rotation
   compensation exact for constant rate and force, ``dv + (1 - cos a)/a^2 dtheta x dv +
   (a - sin a)/a^3 dtheta x (dtheta x dv)`` (``a = |dtheta|``; 1/2 and 1/6 for small a),
   plus sculling;
2. mid-interval latitude, height and velocity from a predictor pass (the step is
   computed once with start values, then again with the mean of start and predicted
   end); no extrapolation from earlier steps, so closed-loop corrections applied to
   the state between steps are never extrapolated;
3. ``zeta = (omega_ie_n + omega_en_n) dt`` at mid interval; velocity (eq. 14)
   ``v += (I - 0.5 [zeta x]) C_nb dv_b + (g_n - (2 omega_ie_n + omega_en_n) x v) dt``;
4. position (eq. 15) with the trapezoid of the velocities and mid-interval radii;
5. attitude (eq. 13) ``q_nb <- q(-zeta) * q_nb * q(phi)``, normalised (sign kept
   continuous, not forced to w >= 0).

Attitude and velocity errors are third order in dt (tests/test_strapdown.py). An
integrator start-up offset (first step without memory) is excited only if the log starts
in motion; a log that starts at rest has none.

Vertical channel (the free channel is unstable with time constant ~ sqrt(R / 2g) = 570 s):

``free``    (code 0) plain integration;
``damped``  (code 1) second-order loop to a reference height ``h_ref``:
            ``h' = -v_D - k1 (h - h_ref)``, ``v_D' = ... + k2 (h - h_ref)``; with
            ``k1 = 2 zeta_v / tau``, ``k2 = 1 / tau^2 - dg/dh`` the height error obeys
            ``e'' + k1 e' + e / tau^2 = 0`` (the gravity feedback is cancelled), see
            :func:`vertical_gains`; default tau = 10 s, zeta_v = 1/sqrt(2);
``hold``    (code 2) ``h = h_ref`` and ``v_D = 0`` throughout.

The numba kernel :func:`step` works in place on

* state ``x`` (10,) float64: ``[lat, lon, alt, v_N, v_E, v_D, q_w, q_x, q_y, q_z]``
  (rad, rad, m, m/s, ``q_nb`` scalar first) - indices ``LAT`` ... ``QZ``;
* memory ``mem`` (24,) float64, zeros at start (:func:`new_memory`):
  ``mem[0:3]`` previous dtheta (rad), ``mem[3:6]`` previous dv (m/s),
  ``mem[6:9]`` previous gyro sample (rad/s), ``mem[9:12]`` previous accel sample
  (m/s^2), ``mem[12]`` = 1 once a previous increment exists, ``mem[13]`` = 1 once a
  previous point sample exists, ``mem[14:17]``/``mem[17:20]`` the gyro/accel sample
  before that, ``mem[20]`` = 1 once it exists, ``mem[21:24]`` the last step's
  specific-force velocity increment in the n frame (m/s; what the step added to ``v_n``
  besides gravity, Coriolis and the vertical damping). Zero ``mem[12]`` to drop the
  coning/sculling memory (e.g. after a gap); zero ``mem[13]`` to restart a
  point-sample stream (the next sample then only starts it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ins import attitude, earth
from ins._numba import numba

Array = NDArray[np.float64]

#: State vector indices.
LAT, LON, ALT, VN, VE, VD, QW, QX, QY, QZ = range(10)
STATE_SIZE = 10
#: Memory layout (see the module docstring).
MEM_DTHETA, MEM_DV, MEM_GYRO, MEM_ACCEL, MEM_HAVE_INC, MEM_HAVE_SAMPLE = 0, 3, 6, 9, 12, 13
MEM_GYRO2, MEM_ACCEL2, MEM_HAVE_SAMPLE2, MEM_DV_N = 14, 17, 20, 21
MEM_SIZE = 24
#: Sample kinds.
KIND_INTERVAL_MEAN, KIND_POINT = 0, 1
KINDS = {"interval_mean": KIND_INTERVAL_MEAN, "point": KIND_POINT}
#: Vertical channel modes.
VERTICAL_FREE, VERTICAL_DAMPED, VERTICAL_HOLD = 0, 1, 2
VERTICAL_MODES = {"free": VERTICAL_FREE, "damped": VERTICAL_DAMPED, "hold": VERTICAL_HOLD}

_A, _E2, _RATE, _GE, _K, _F, _M = (
    earth.A,
    earth.E2,
    earth.RATE,
    earth.GE,
    earth.K_SOMIGLIANA,
    earth.F,
    earth.M_RATIO,
)


@numba.njit(cache=True)
def radii_jit(lat: float) -> tuple[float, float]:
    """Return the meridian and transverse radii (m) as :func:`ins.earth.radii`, for numba code."""
    s = np.sin(lat)
    w = np.sqrt(1.0 - _E2 * s * s)
    return _A * (1.0 - _E2) / (w * w * w), _A / w


@numba.njit(cache=True)
def gravity_jit(lat: float, alt: float) -> float:
    """Return normal gravity (m/s^2) as :func:`ins.earth.gravity` does, for numba code."""
    s2 = np.sin(lat) ** 2
    g0 = _GE * (1.0 + _K * s2) / np.sqrt(1.0 - _E2 * s2)
    return g0 * (1.0 - 2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) * alt + 3.0 / _A**2 * alt * alt)


@numba.njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True)
def _rotvec_quat(p0, p1, p2):
    ang = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    if ang < 1e-4:
        k = 0.5 - ang * ang / 48.0
    else:
        k = np.sin(0.5 * ang) / ang
    return np.cos(0.5 * ang), k * p0, k * p1, k * p2


@numba.njit(cache=True)
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@numba.njit(cache=True)
def step(x, mem, omega_ib_b, f_b, dt, kind, vertical, h_ref, k1, k2):  # noqa: C901
    """Advance state ``x`` (10,) in place by one IMU sample; numba kernel.

    ``omega_ib_b`` (3,) rad/s and ``f_b`` (3,) m/s^2 are the sample stamped at the end
    of the step, ``dt`` (s) the interval since the previous stamp, ``kind`` 0
    (interval_mean) or 1 (point), ``vertical`` 0/1/2 (free/damped/hold), ``h_ref`` (m)
    the reference height, ``k1`` (1/s), ``k2`` (1/s^2) the damping gains (ignored unless
    damped). ``mem`` (24,) is updated. Returns False (and only stores the sample) for the
    first point sample, which starts the stream; True when ``x`` was advanced.
    """
    w0, w1, w2 = omega_ib_b[0], omega_ib_b[1], omega_ib_b[2]
    a0, a1, a2 = f_b[0], f_b[1], f_b[2]
    if kind == 1:
        if mem[13] == 0.0:
            mem[6], mem[7], mem[8], mem[9], mem[10], mem[11] = w0, w1, w2, a0, a1, a2
            mem[13] = 1.0
            mem[20] = 0.0
            return False
        p0, p1, p2 = mem[6] * dt, mem[7] * dt, mem[8] * dt  # previous rate * dt
        q0, q1, q2 = mem[9] * dt, mem[10] * dt, mem[11] * dt  # previous force * dt
        c0, c1, c2 = w0 * dt, w1 * dt, w2 * dt
        e0, e1, e2 = a0 * dt, a1 * dt, a2 * dt
        if mem[20] != 0.0:
            # Quadratic through the last three samples (Adams-Moulton 3): (5 x1 + 8 x0 - x_-1)/12.
            th0 = (5.0 * c0 + 8.0 * p0 - mem[14] * dt) / 12.0
            th1 = (5.0 * c1 + 8.0 * p1 - mem[15] * dt) / 12.0
            th2 = (5.0 * c2 + 8.0 * p2 - mem[16] * dt) / 12.0
            dv0 = (5.0 * e0 + 8.0 * q0 - mem[17] * dt) / 12.0
            dv1 = (5.0 * e1 + 8.0 * q1 - mem[18] * dt) / 12.0
            dv2 = (5.0 * e2 + 8.0 * q2 - mem[19] * dt) / 12.0
        else:
            th0, th1, th2 = 0.5 * (p0 + c0), 0.5 * (p1 + c1), 0.5 * (p2 + c2)
            dv0, dv1, dv2 = 0.5 * (q0 + e0), 0.5 * (q1 + e1), 0.5 * (q2 + e2)
        co0, co1, co2 = _cross(p0, p1, p2, c0, c1, c2)
        s0, s1, s2 = _cross(p0, p1, p2, e0, e1, e2)
        u0, u1, u2 = _cross(q0, q1, q2, c0, c1, c2)
        mem[14:20] = mem[6:12]
        mem[20] = 1.0
        mem[6], mem[7], mem[8], mem[9], mem[10], mem[11] = w0, w1, w2, a0, a1, a2
    else:
        th0, th1, th2 = w0 * dt, w1 * dt, w2 * dt
        dv0, dv1, dv2 = a0 * dt, a1 * dt, a2 * dt
        if mem[12] != 0.0:
            co0, co1, co2 = _cross(mem[0], mem[1], mem[2], th0, th1, th2)
            s0, s1, s2 = _cross(mem[0], mem[1], mem[2], dv0, dv1, dv2)
            u0, u1, u2 = _cross(mem[3], mem[4], mem[5], th0, th1, th2)
        else:
            co0 = co1 = co2 = s0 = s1 = s2 = u0 = u1 = u2 = 0.0
    mem[0], mem[1], mem[2], mem[3], mem[4], mem[5] = th0, th1, th2, dv0, dv1, dv2
    mem[12] = 1.0
    # Rotation vector with coning; body velocity increment with rotation and sculling.
    ph0, ph1, ph2 = th0 + co0 / 12.0, th1 + co1 / 12.0, th2 + co2 / 12.0
    # Rotation compensation, exact for a constant rate and force over the interval:
    # dv + (1 - cos a)/a^2 dtheta x dv + (a - sin a)/a^3 dtheta x (dtheta x dv), a = |dtheta|.
    a2 = th0 * th0 + th1 * th1 + th2 * th2
    if a2 < 1e-6:
        g1, g2 = 0.5 - a2 / 24.0, 1.0 / 6.0 - a2 / 120.0
    else:
        a = np.sqrt(a2)
        g1, g2 = (1.0 - np.cos(a)) / a2, (a - np.sin(a)) / (a2 * a)
    r0, r1, r2 = _cross(th0, th1, th2, dv0, dv1, dv2)
    rr0, rr1, rr2 = _cross(th0, th1, th2, r0, r1, r2)
    b0 = dv0 + g1 * r0 + g2 * rr0 + (s0 + u0) / 12.0
    b1 = dv1 + g1 * r1 + g2 * rr1 + (s1 + u1) / 12.0
    b2 = dv2 + g1 * r2 + g2 * rr2 + (s2 + u2) / 12.0
    # C_nb(k) dv_b via the quaternion.
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    t0, t1, t2 = _cross(qx, qy, qz, b0, b1, b2)
    t0, t1, t2 = 2.0 * t0, 2.0 * t1, 2.0 * t2
    v0, v1, v2 = _cross(qx, qy, qz, t0, t1, t2)
    n0, n1, n2 = b0 + qw * t0 + v0, b1 + qw * t1 + v1, b2 + qw * t2 + v2

    lat, lon = x[0], x[1]
    if vertical == 2:
        x[2] = h_ref
        x[5] = 0.0
    h = x[2]
    vn, ve, vd = x[3], x[4], x[5]
    err = h - h_ref if vertical == 1 else 0.0
    lat_m, h_m, vn_m, ve_m, vd_m = lat, h, vn, ve, vd
    z0 = z1 = z2 = 0.0
    rm = rn = 0.0
    nvn = nve = nvd = 0.0
    for _ in range(2):
        rm, rn = radii_jit(lat_m)
        rm += h_m
        rn += h_m
        g = gravity_jit(lat_m, h_m)
        slat, clat = np.sin(lat_m), np.cos(lat_m)
        wie0, wie2 = _RATE * clat, -_RATE * slat
        wen0, wen1, wen2 = ve_m / rn, -vn_m / rm, -ve_m * slat / (clat * rn)
        z0, z1, z2 = (wie0 + wen0) * dt, wen1 * dt, (wie2 + wen2) * dt
        h0, h1, h2 = _cross(z0, z1, z2, n0, n1, n2)
        c0, c1, c2 = _cross(2.0 * wie0 + wen0, wen1, 2.0 * wie2 + wen2, vn_m, ve_m, vd_m)
        nvn = vn + n0 - 0.5 * h0 - c0 * dt
        nve = ve + n1 - 0.5 * h1 - c1 * dt
        nvd = vd + n2 - 0.5 * h2 + (g - c2) * dt
        if vertical == 1:
            nvd += k2 * err * dt
        elif vertical == 2:
            nvd = 0.0
        vn_m, ve_m, vd_m = 0.5 * (vn + nvn), 0.5 * (ve + nve), 0.5 * (vd + nvd)
        lat_m = lat + 0.5 * dt * vn_m / rm
        h_m = h - 0.5 * dt * vd_m
        if vertical == 1:
            h_m -= 0.5 * dt * k1 * err
        elif vertical == 2:
            h_m = h_ref
    # Position with the trapezoid of the velocities (vn_m ... are the means).
    x[0] = lat + dt * vn_m / rm
    x[1] = lon + dt * ve_m / (rn * np.cos(lat_m))
    if vertical == 1:
        x[2] = h - dt * (vd_m + k1 * err)
    elif vertical == 2:
        x[2] = h_ref
    else:
        x[2] = h - dt * vd_m
    x[3], x[4], x[5] = nvn, nve, nvd
    mem[21], mem[22], mem[23] = n0 - 0.5 * h0, n1 - 0.5 * h1, n2 - 0.5 * h2
    # Attitude: q(-zeta) * q_nb * q(phi).
    e0_, e1_, e2_, e3_ = _rotvec_quat(-z0, -z1, -z2)
    f0_, f1_, f2_, f3_ = _rotvec_quat(ph0, ph1, ph2)
    m0, m1, m2, m3 = _qmul(qw, qx, qy, qz, f0_, f1_, f2_, f3_)
    m0, m1, m2, m3 = _qmul(e0_, e1_, e2_, e3_, m0, m1, m2, m3)
    nq = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2 + m3 * m3)
    x[6], x[7], x[8], x[9] = m0 / nq, m1 / nq, m2 / nq, m3 / nq
    return True


@numba.njit(cache=True)
def run(x, mem, t_prev, t, gyro, accel, kind, vertical, h_ref, k1, k2, out):
    """Integrate a block of samples in place; numba whole-log loop.

    ``x`` (10,) and ``mem`` (24,) as for :func:`step`; ``t_prev`` the stamp of the state
    (or of the previous sample); ``t`` (n,), ``gyro``/``accel`` (n, 3); ``h_ref`` (n,)
    the reference height per sample; ``out`` (n, 10) receives the state after every
    advancing step. Returns the number of rows written.
    """
    m = 0
    for j in range(t.shape[0]):
        if step(x, mem, gyro[j], accel[j], t[j] - t_prev, kind, vertical, h_ref[j], k1, k2):
            out[m, :] = x
            m += 1
        t_prev = t[j]
    return m


def new_memory() -> Array:
    """Zeroed kernel memory, shape (24,)."""
    return np.zeros(MEM_SIZE)


def initial_state(lat: float, lon: float, alt: float, v_n: ArrayLike, q_nb: ArrayLike) -> Array:
    """State vector (10,) from position (rad, rad, m), ``v_n`` (3,) m/s and ``q_nb`` (4,)."""
    v = np.asarray(v_n, dtype=float).reshape(3)
    q = np.asarray(q_nb, dtype=float).reshape(4)
    if not np.all(np.isfinite(np.r_[lat, lon, alt, v, q])):
        raise ValueError("initial state: expected finite lat, lon, alt, v_n, q_nb")
    return np.r_[float(lat), float(lon), float(alt), v, q / np.linalg.norm(q)]


def vertical_gains(tau_s: float, zeta: float = np.sqrt(0.5), lat: float = 0.0, alt: float = 0.0):
    """Gains (k1 1/s, k2 1/s^2) of the damped vertical loop with time constant ``tau_s``.

    ``k1 = 2 zeta / tau``, ``k2 = 1 / tau^2 - dg/dh``: the height error then has natural
    frequency 1/tau and damping ``zeta``; ``dg/dh`` (~ -3.09e-6 s^-2) cancels the
    gravity feedback that makes the free channel diverge.
    """
    if not (tau_s > 0 and zeta > 0):
        raise ValueError(f"vertical loop: tau_s = {tau_s}, zeta = {zeta}: expected numbers > 0")
    dgdh = float(earth.gravity(lat, alt + 1.0) - earth.gravity(lat, alt - 1.0)) / 2.0
    return 2.0 * zeta / tau_s, 1.0 / tau_s**2 - dgdh


@dataclass(frozen=True)
class NavSolution:
    """Navigation solution, one row per stamp.

    ``t`` (m,) s, ``lat``/``lon`` (m,) rad, ``alt`` (m,) m, ``v_n`` (m, 3) m/s NED,
    ``q_nb`` (m, 4) body FRD -> NED, scalar first.
    """

    t: Array
    lat: Array
    lon: Array
    alt: Array
    v_n: Array
    q_nb: Array

    @classmethod
    def from_states(cls, t: ArrayLike, x: ArrayLike) -> NavSolution:
        """From stamps (m,) and state rows (m, 10)."""
        x = np.asarray(x, dtype=float)
        return cls(
            np.asarray(t, dtype=float),
            x[:, 0].copy(),
            x[:, 1].copy(),
            x[:, 2].copy(),
            x[:, 3:6].copy(),
            x[:, 6:10].copy(),
        )

    @property
    def rpy(self) -> Array:
        """Roll, pitch, yaw (m, 3), rad."""
        return attitude.euler_from_quat(self.q_nb)

    @property
    def states(self) -> Array:
        """State rows (m, 10) in the kernel layout."""
        return np.column_stack([self.lat, self.lon, self.alt, self.v_n, self.q_nb])

    def __len__(self) -> int:
        return len(self.t)


def _codes(kind: str, vertical: str) -> tuple[int, int]:
    if kind not in KINDS:
        raise ValueError(f"kind = {kind!r}: expected one of {', '.join(KINDS)}")
    if vertical not in VERTICAL_MODES:
        raise ValueError(f"vertical = {vertical!r}: expected one of {', '.join(VERTICAL_MODES)}")
    return KINDS[kind], VERTICAL_MODES[vertical]


def _check_block(t: ArrayLike, gyro: ArrayLike, accel: ArrayLike, t_prev: float | None):
    t = np.ascontiguousarray(t, dtype=float).reshape(-1)
    gyro = np.ascontiguousarray(gyro, dtype=float).reshape(-1, 3)
    accel = np.ascontiguousarray(accel, dtype=float).reshape(-1, 3)
    if not (len(gyro) == len(accel) == len(t)):
        raise ValueError(
            f"samples: t has {len(t)} rows, gyro {len(gyro)}, accel {len(accel)}: expected equal"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(gyro)) and np.all(np.isfinite(accel))):
        raise ValueError("samples: expected finite t, gyro, accel")
    d = np.diff(t if t_prev is None else np.r_[t_prev, t])
    if np.any(d <= 0):
        raise ValueError("samples: time stamps must increase strictly")
    return t, gyro, accel


class Strapdown:
    """Streaming mechanization: push one sample or a block at a time.

    ``t0`` is the stamp of the initial state: required for ``interval_mean`` (the first
    sample covers (t0, t_1]); for ``point`` the first sample must be stamped ``t0``
    (default: its stamp) and only starts the stream. ``h_ref`` (m, default the initial
    height) is the reference of the damped/hold vertical modes; it may be reassigned
    between pushes. ``record=False`` keeps only the current state.
    """

    def __init__(
        self,
        lat: float,
        lon: float,
        alt: float,
        v_n: ArrayLike,
        q_nb: ArrayLike,
        *,
        t0: float | None = None,
        kind: str = "interval_mean",
        vertical: str = "free",
        h_ref: float | None = None,
        vertical_tau_s: float = 10.0,
        vertical_zeta: float = np.sqrt(0.5),
        record: bool = True,
    ) -> None:
        self.kind_code, self.vertical_code = _codes(kind, vertical)
        self.kind, self.vertical = kind, vertical
        if t0 is None and self.kind_code == KIND_INTERVAL_MEAN:
            raise ValueError("t0: required for interval_mean samples (stamp of the initial state)")
        self.x = initial_state(lat, lon, alt, v_n, q_nb)
        self.mem = new_memory()
        self.h_ref = float(alt if h_ref is None else h_ref)
        self.k1, self.k2 = vertical_gains(vertical_tau_s, vertical_zeta, lat, alt)
        self._t0 = t0
        self._t = t0
        self._record = record
        self._rows: list[Array] = []
        self._stamps: list[Array] = []
        if t0 is not None:
            self._rows.append(self.x[None].copy())
            self._stamps.append(np.array([float(t0)]))

    @property
    def t(self) -> float | None:
        """Stamp of the current state, s (None before the first point sample)."""
        return self._t

    @property
    def state(self) -> Array:
        """Copy of the current state (10,)."""
        return self.x.copy()

    def push(self, t: float, omega_ib_b: ArrayLike, f_b: ArrayLike) -> Array:
        """Process one sample stamped ``t``; returns the current state (10,)."""
        self.push_block(
            np.array([t], dtype=float), np.reshape(omega_ib_b, (1, 3)), np.reshape(f_b, (1, 3))
        )
        return self.state

    def push_block(self, t: ArrayLike, gyro: ArrayLike, accel: ArrayLike) -> NavSolution:
        """Process samples ``t`` (n,), ``gyro`` (n, 3), ``accel`` (n, 3); returns the new rows."""
        started = self.mem[MEM_HAVE_SAMPLE] != 0.0 or self.kind_code == KIND_INTERVAL_MEAN
        ts, gs, acs = _check_block(t, gyro, accel, self._t if started else None)
        if len(ts) == 0:
            return NavSolution.from_states(np.zeros(0), np.zeros((0, STATE_SIZE)))
        t_prev = self._t if started else ts[0]
        if not started:
            if self._t0 is not None and ts[0] != self._t0:
                raise ValueError(f"point samples: first stamp {ts[0]} != t0 = {self._t0}")
            if self._t0 is None:
                self._rows.append(self.x[None].copy())
                self._stamps.append(ts[:1].copy())
        out = np.empty((len(ts), STATE_SIZE))
        h_ref = np.full(len(ts), self.h_ref)
        m = run(
            self.x,
            self.mem,
            t_prev,
            ts,
            gs,
            acs,
            self.kind_code,
            self.vertical_code,
            h_ref,
            self.k1,
            self.k2,
            out,
        )
        stamps = ts[len(ts) - m :]
        self._t = float(ts[-1])
        if self._record:
            self._rows.append(out[:m])
            self._stamps.append(stamps)
        return NavSolution.from_states(stamps, out[:m])

    def solution(self) -> NavSolution:
        """All recorded rows, the initial state first."""
        if not self._rows:
            return NavSolution.from_states(np.zeros(0), np.zeros((0, STATE_SIZE)))
        return NavSolution.from_states(np.concatenate(self._stamps), np.concatenate(self._rows))


def integrate(
    t: ArrayLike,
    gyro: ArrayLike,
    accel: ArrayLike,
    lat: float,
    lon: float,
    alt: float,
    v_n: ArrayLike,
    q_nb: ArrayLike,
    *,
    t0: float | None = None,
    kind: str = "interval_mean",
    vertical: str = "free",
    h_ref: float | ArrayLike | None = None,
    vertical_tau_s: float = 10.0,
    vertical_zeta: float = np.sqrt(0.5),
) -> NavSolution:
    """Integrate a whole log from an initial state; returns every row.

    ``t`` (n,) s, ``gyro`` (n, 3) ``omega_ib_b`` rad/s, ``accel`` (n, 3) ``f_b`` m/s^2.
    ``interval_mean``: the initial state is at ``t0`` (default ``t[0] - (t[1] - t[0])``)
    and the result has n + 1 rows; ``point``: at ``t[0]``, n rows. ``h_ref`` (m) is a
    scalar or one value per sample (default: ``alt``). Bitwise equal to pushing the
    same samples through :class:`Strapdown` in any blocks (with scalar ``h_ref``).
    """
    k, v = _codes(kind, vertical)
    ts, gs, acs = _check_block(t, gyro, accel, None)
    if k == KIND_INTERVAL_MEAN:
        if t0 is None:
            if len(ts) < 2:
                raise ValueError("t0: required for a single interval_mean sample")
            t0 = float(ts[0] - (ts[1] - ts[0]))
        if not t0 < ts[0]:
            raise ValueError(f"t0 = {t0}: expected < first stamp {ts[0]}")
        t_prev = float(t0)
    else:
        if t0 is not None and t0 != ts[0]:
            raise ValueError(f"point samples: t0 = {t0} != first stamp {ts[0]}")
        t0 = t_prev = float(ts[0])
    x = initial_state(lat, lon, alt, v_n, q_nb)
    href = np.ascontiguousarray(
        np.broadcast_to(np.asarray(alt if h_ref is None else h_ref, dtype=float), ts.shape)
    )
    k1, k2 = vertical_gains(vertical_tau_s, vertical_zeta, lat, alt)
    out = np.empty((len(ts) + 1, STATE_SIZE))
    out[0] = x
    m = run(x, new_memory(), t_prev, ts, gs, acs, k, v, href, k1, k2, out[1:])
    stamps = np.r_[t0, ts[len(ts) - m :]]
    return NavSolution.from_states(stamps, out[: m + 1])
