"""NED mechanization: stationary drift, Schuler oscillation, analytic dynamic trajectory."""

import numba
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import least_squares

from bench.rng import stream
from ins import attitude as att
from ins import earth
from ins import strapdown as sd

LAT = np.deg2rad(37.2833)
LON = np.deg2rad(127.0443)
ALT = 50.0
DT = 0.05
RPY0 = np.array([0.03, -0.02, 0.5])


def _static(n, bias_n=(0.0, 0.0, 0.0), rpy=RPY0):
    """Exact interval-mean samples of an IMU at rest at the site (constant, so mean = value)."""
    q = att.quat_from_euler(*rpy)
    c_bn = att.dcm_from_quat(q).T
    w = c_bn @ earth.omega_ie_n(LAT)
    f = -c_bn @ earth.gravity_n(LAT, ALT) + c_bn @ np.asarray(bias_n)
    t = np.arange(1, n + 1) * DT
    return t, np.tile(w, (n, 1)), np.tile(f, (n, 1)), q


def _ned(sol):
    return earth.ned_from_lla(LAT, LON, ALT, np.column_stack([sol.lat, sol.lon, sol.alt]))


def test_jit_earth_matches_numpy():
    for lat in (-1.2, 0.0, LAT, 1.5):
        np.testing.assert_allclose(sd.radii_jit(lat), earth.radii(lat), rtol=1e-15)
        assert sd.gravity_jit(lat, 123.0) == pytest.approx(
            float(earth.gravity(lat, 123.0)), rel=1e-15
        )


@pytest.mark.parametrize("vertical", ["damped", "hold"])
def test_stationary_one_hour_drift(vertical):
    t, g, f, q = _static(72_000)
    sol = sd.integrate(t, g, f, LAT, LON, ALT, np.zeros(3), q, t0=0.0, vertical=vertical)
    assert len(sol) == 72_001 and sol.t[0] == 0.0 and sol.t[-1] == pytest.approx(3600.0)
    ned = _ned(sol)
    assert np.max(np.hypot(ned[:, 0], ned[:, 1])) <= 0.01
    assert np.max(np.abs(ned[:, 2])) <= 0.01
    assert np.max(np.abs(att.wrap_angle(sol.rpy - RPY0))) < 1e-9


def _schuler_fit(t, ned):
    """Fit the Schuler + Foucault solution x = A [1 - e^{-i wz t}(cos w' t + i wz/w' sin w' t)]."""
    z = ned[:, 0] + 1j * ned[:, 1]

    def res(p):
        amp, ws, wz = p
        wp = np.sqrt(ws**2 + wz**2)
        d = amp * (1 - np.exp(-1j * wz * t) * (np.cos(wp * t) + 1j * wz / wp * np.sin(wp * t))) - z
        return np.r_[d.real, d.imag]

    r = least_squares(res, [5000.0, 1.2e-3, 0.0], x_scale=[1e3, 1e-4, 1e-5])
    return r.x, np.sqrt(np.mean(r.fun**2))


def test_schuler_oscillation_from_a_north_accelerometer_bias():
    b = 1.0 * earth.MG_TO_MPS2
    t, g, f, q = _static(216_000, bias_n=(b, 0.0, 0.0))
    sol = sd.integrate(t, g, f, LAT, LON, ALT, np.zeros(3), q, t0=0.0, vertical="hold")
    (amp, ws, wz), rms = _schuler_fit(sol.t, _ned(sol))
    ws_ref = earth.schuler_rate(LAT, ALT)
    period_min = 2 * np.pi / ws / 60
    assert period_min == pytest.approx(84.4, rel=0.02)
    assert period_min == pytest.approx(2 * np.pi / ws_ref / 60, rel=0.02)
    assert amp == pytest.approx(b / ws_ref**2, rel=0.02)  # ~6.4 km
    assert abs(wz) == pytest.approx(earth.RATE * np.sin(LAT), rel=0.05)  # Foucault rotation
    assert rms < 0.01 * amp


def test_free_vertical_channel_diverges_and_damped_converges():
    # 1 m initial height error at rest. Linearised: h' = -v_D, v_D' = (dg/dh) dh - 2 W cos(lat) v_E,
    # v_E' = 2 W cos(lat) v_D + 2 W sin(lat) v_N, v_N' = -2 W sin(lat) v_E (gravity gradient and
    # Coriolis): h grows like cosh(t / 570 s). The Schuler tilt loop driven by the small v_E
    # (1e-3 m/s) adds 3e-4 relative after 30 min.
    t, g, f, q = _static(36_000)
    dgdh = float(earth.gravity(LAT, ALT + 1) - earth.gravity(LAT, ALT - 1)) / 2
    wc, ws = 2 * earth.RATE * np.cos(LAT), 2 * earth.RATE * np.sin(LAT)
    a = np.array([[0, 0, 0, -1], [0, 0, -ws, 0], [0, ws, 0, wc], [dgdh, 0, -wc, 0]])
    free = sd.integrate(t, g, f, LAT, LON, ALT + 1.0, np.zeros(3), q, t0=0.0, vertical="free")
    lin = np.array([(expm(a * tk) @ [1.0, 0, 0, 0])[0] for tk in free.t[::1000]])
    assert lin[-1] > 10
    np.testing.assert_allclose(free.alt[::1000] - ALT, lin, rtol=1e-3)
    tau = 20.0
    damped = sd.integrate(
        t,
        g,
        f,
        LAT,
        LON,
        ALT + 1.0,
        np.zeros(3),
        q,
        t0=0.0,
        vertical="damped",
        h_ref=ALT,
        vertical_tau_s=tau,
    )
    # e'' + (sqrt2/tau) e' + e/tau^2 = 0, e(0) = 1, e'(0) = -k1 (the loop acts on h at once).
    w0, zeta = 1 / tau, np.sqrt(0.5)
    wd = w0 * np.sqrt(1 - zeta**2)
    k1 = 2 * zeta * w0
    c2 = (-k1 + zeta * w0) / wd
    ts = damped.t
    e = np.exp(-zeta * w0 * ts) * (np.cos(wd * ts) + c2 * np.sin(wd * ts))
    np.testing.assert_allclose(damped.alt - ALT, e, atol=2e-3)
    hold = sd.integrate(
        t[:100], g[:100], f[:100], LAT, LON, ALT + 1.0, [0, 0, 0.3], q, t0=0.0, vertical="hold"
    )
    np.testing.assert_array_equal(hold.alt[1:], ALT + 1.0)
    np.testing.assert_array_equal(hold.v_n[1:, 2], 0.0)


# --- analytic dynamic trajectory -------------------------------------------------------------
RADIUS, SPEED = 15.0, 5.0
W = SPEED / RADIUS
M0, N0 = earth.radii(LAT)


def _env(t):
    # Wobbles ramp in smoothly, as from rest, so no integrator start-up offset is excited.
    return 1 - np.exp(-((t / 5.0) ** 2))


def _ned_true(t):
    return np.stack(
        [RADIUS * np.sin(W * t), RADIUS * (1 - np.cos(W * t)), -0.2 * _env(t) * np.sin(0.7 * t)], -1
    )


def _d5(fun, t, h=1e-3):
    return (fun(t - 2 * h) - 8 * fun(t - h) + 8 * fun(t + h) - fun(t + 2 * h)) / (12 * h)


def _lla_true(t):
    return earth.lla_from_ned(LAT, LON, ALT, _ned_true(t))


def _v_true(t):
    # v_N = (M + h) lat', v_E = (N + h) cos(lat) lon', v_D = -h' on the ellipsoid.
    p, d = _lla_true(t), _d5(_ned_true, t)
    m, n = earth.radii(p[..., 0])
    return np.stack(
        [
            (m + p[..., 2]) * d[..., 0] / (M0 + ALT),
            (n + p[..., 2]) * np.cos(p[..., 0]) * d[..., 1] / ((N0 + ALT) * np.cos(LAT)),
            d[..., 2],
        ],
        -1,
    )


def _q_true(t):
    e = _env(t)
    return att.quat_from_euler(
        0.05 * e * np.sin(3 * t),
        0.03 * e * np.sin(2.3 * t + 0.4),
        W * t + 0.3 + 0.02 * e * np.sin(5 * t),
    )


def _imu_true(t):
    """Exact omega_ib_b and f_b at times t (...): inverse mechanization of the trajectory."""
    p, v, q = _lla_true(t), _v_true(t), _q_true(t)
    q_dot = _d5(lambda s: _q_true(s) * np.sign(np.sum(_q_true(s) * q, -1, keepdims=True)), t)
    w_nb_b = 2 * att.quat_mul(att.quat_conj(q), q_dot)[..., 1:]
    w_ie, w_en = earth.omega_ie_n(p[..., 0]), earth.omega_en_n(p[..., 0], p[..., 2], v)
    f_n = _d5(_v_true, t) + np.cross(2 * w_ie + w_en, v) - earth.gravity_n(p[..., 0], p[..., 2])
    qc = att.quat_conj(q)
    return w_nb_b + att.quat_rotate(qc, w_ie + w_en), att.quat_rotate(qc, f_n)


def _samples(dt, duration):
    tj = np.arange(int(round(duration / dt)) + 1) * dt
    x, w = np.polynomial.legendre.leggauss(6)
    tt = 0.5 * (tj[:-1, None] + tj[1:, None]) + 0.5 * dt * x  # Gauss nodes in each interval
    g, f = _imu_true(tt)
    mean = {"gyro": np.einsum("k,nkc->nc", w / 2, g), "accel": np.einsum("k,nkc->nc", w / 2, f)}
    gp, fp = _imu_true(tj)
    return tj, mean, {"gyro": gp, "accel": fp}


def _errors(tj, sol):
    assert np.allclose(sol.t, tj)
    e = _ned(sol) - _ned_true(tj)
    q = _q_true(tj)
    ea = att.rotvec_from_quat(att.quat_mul(att.quat_conj(q), sol.q_nb))
    ev = np.linalg.norm(sol.v_n - _v_true(tj), axis=1)
    return (
        np.max(np.hypot(e[:, 0], e[:, 1])),
        np.max(np.abs(e[:, 2])),
        np.max(np.linalg.norm(ea, axis=1)),
        np.max(ev),
    )


def _run(tj, s, kind):
    p, v, q = _lla_true(0.0), _v_true(0.0), _q_true(0.0)
    t = tj[1:] if kind == "interval_mean" else tj
    return sd.integrate(t, s["gyro"], s["accel"], *p, v, q, t0=0.0, kind=kind)


@pytest.fixture(scope="module")
def dyn():
    return {dt: _samples(dt, 120.0) for dt in (0.1, 0.05)}


def test_dynamic_circle_interval_mean(dyn):
    tj, mean, _ = dyn[0.05]
    horiz, vert, ang, vel = _errors(tj, _run(tj, mean, "interval_mean"))
    # measured 0.7 mm, 1.6 mm, 1.1e-6 rad, 3.6e-5 m/s over 120 s
    assert horiz < 5e-3 and vert < 1e-2 and ang < 1e-5 and vel < 2e-4
    # Third-order convergence of attitude and velocity: halving dt divides the error by ~8 (a
    # missing coning, sculling or rotation term would leave first or second order). The
    # trapezoidal position step has a second-order but bounded error, (W dt)^2/12 R ~ 0.4 mm.
    _, v2, a2, vel2 = _errors(dyn[0.1][0], _run(dyn[0.1][0], dyn[0.1][1], "interval_mean"))
    assert v2 / vert > 5.5 and a2 / ang > 5.5 and vel2 / vel > 5.5


def test_dynamic_circle_point_and_the_kinds_differ(dyn):
    tj, mean, point = dyn[0.05]
    horiz, vert, ang, vel = _errors(tj, _run(tj, point, "point"))
    # measured 1 cm, 1.5 mm, 1.5e-5 rad, 2.3e-4 m/s over 120 s
    assert horiz < 0.05 and vert < 0.01 and ang < 1e-4 and vel < 1e-3
    h2, _, a2, vel2 = _errors(dyn[0.1][0], _run(dyn[0.1][0], dyn[0.1][2], "point"))
    assert h2 / horiz > 5.5 and a2 / ang > 5.5 and vel2 / vel > 5.5
    # Point samples read as interval means are half a sample late: far worse.
    wrong = sd.integrate(
        tj[1:],
        point["gyro"][1:],
        point["accel"][1:],
        *_lla_true(0.0),
        _v_true(0.0),
        _q_true(0.0),
        t0=0.0,
    )
    assert _errors(tj, wrong)[2] > 30 * ang


def test_streaming_equals_whole_log(dyn):
    tj, mean, point = dyn[0.05]
    p, v, q = _lla_true(0.0), _v_true(0.0), _q_true(0.0)
    rng = stream(3, "test_strapdown", "blocks")
    for kind, s in (("interval_mean", mean), ("point", point)):
        t = tj[1:] if kind == "interval_mean" else tj
        for vertical in ("free", "damped"):
            whole = sd.integrate(
                t, s["gyro"], s["accel"], *p, v, q, t0=0.0, kind=kind, vertical=vertical
            )
            strm = sd.Strapdown(*p, v, q, t0=0.0, kind=kind, vertical=vertical)
            j = 0
            while j < len(t):
                if rng.random() < 0.3:
                    strm.push(t[j], s["gyro"][j], s["accel"][j])
                    j += 1
                else:
                    k = j + int(rng.integers(1, 200))
                    strm.push_block(t[j:k], s["gyro"][j:k], s["accel"][j:k])
                    j = k
            got = strm.solution()
            np.testing.assert_array_equal(got.t, whole.t)
            np.testing.assert_array_equal(got.states, whole.states)  # bitwise
            np.testing.assert_array_equal(strm.state, whole.states[-1])


@numba.njit(cache=True)
def _user_loop(x, mem, t, gyro, accel, out):
    # How a numba filter loop drives the kernel between its covariance steps.
    t_prev = 0.0
    for j in range(t.shape[0]):
        sd.step(
            x,
            mem,
            gyro[j],
            accel[j],
            t[j] - t_prev,
            sd.KIND_INTERVAL_MEAN,
            sd.VERTICAL_FREE,
            0.0,
            0.0,
            0.0,
        )
        out[j] = x
        t_prev = t[j]


def test_kernel_callable_from_numba(dyn):
    tj, mean, _ = dyn[0.1]
    p, v, q = _lla_true(0.0), _v_true(0.0), _q_true(0.0)
    x = sd.initial_state(*p, v, q)
    out = np.empty((len(tj) - 1, sd.STATE_SIZE))
    _user_loop(x, sd.new_memory(), tj[1:], mean["gyro"], mean["accel"], out)
    whole = sd.integrate(tj[1:], mean["gyro"], mean["accel"], *p, v, q, t0=0.0)
    np.testing.assert_array_equal(out, whole.states[1:])
    assert sd.step.py_func is not None  # a plain numba dispatcher


def test_input_checks():
    t, g, f, q = _static(10)
    with pytest.raises(ValueError, match="kind"):
        sd.integrate(t, g, f, LAT, LON, ALT, np.zeros(3), q, kind="mean")
    with pytest.raises(ValueError, match="vertical"):
        sd.integrate(t, g, f, LAT, LON, ALT, np.zeros(3), q, vertical="baro")
    with pytest.raises(ValueError, match="increase"):
        sd.integrate(t[::-1], g, f, LAT, LON, ALT, np.zeros(3), q)
    with pytest.raises(ValueError, match="finite"):
        sd.integrate(t, g * np.nan, f, LAT, LON, ALT, np.zeros(3), q)
    with pytest.raises(ValueError, match="t0"):
        sd.Strapdown(LAT, LON, ALT, np.zeros(3), q)
    sol = sd.integrate(t, g, f, LAT, LON, ALT, np.zeros(3), q)
    assert sol.t[0] == pytest.approx(0.0) and len(sol) == 11
    sol = sd.integrate(t, g, f, LAT, LON, ALT, np.zeros(3), q, kind="point")
    assert sol.t[0] == t[0] and len(sol) == 10
    assert sol.rpy.shape == (10, 3)


def test_step_exports_its_specific_force_increment():
    # A level IMU turning at a constant rate r about z with a constant body specific force:
    # the n-frame increment over one interval is the integral of R_z(r t) f_b (analytic).
    # The step's memory holds it (mem[MEM_DV_N:+3]), and it is what moved v_n besides
    # gravity and Coriolis (the filter's F_vpsi uses it, ins.errorstate "Heading mode").
    r, dt = 0.5, DT
    f_b = np.array([1.0, 2.0, -9.8])
    x = sd.initial_state(LAT, LON, ALT, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    mem = sd.new_memory()
    v0 = x[3:6].copy()
    assert sd.step(x, mem, np.array([0.0, 0.0, r]), f_b, dt, sd.KIND_INTERVAL_MEAN,
                   sd.VERTICAL_FREE, 0.0, 0.0, 0.0)  # fmt: skip
    s, c = np.sin(r * dt), np.cos(r * dt)
    integral = np.array([[s, c - 1.0, 0.0], [1.0 - c, s, 0.0], [0.0, 0.0, r * dt]]) / r
    dv_n = mem[sd.MEM_DV_N : sd.MEM_DV_N + 3]
    np.testing.assert_allclose(dv_n, integral @ f_b, rtol=0, atol=2e-6)  # Earth rate: 1e-6
    g = float(earth.gravity(LAT, ALT))
    np.testing.assert_allclose(x[3:6] - v0 - dv_n, [0.0, 0.0, g * dt], rtol=0, atol=1e-6)
