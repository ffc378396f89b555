"""Aid sets and the whole filter: noiseless runs, convergence, seeded Monte Carlo consistency."""

import csv
import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from ins import aids, attitude, earth
from ins import errorstate as es
from ins import measurements as ms
from ins import strapdown as sd
from ins.imu_model import ImuErrorModel
from ins.kalman import normalised_squares

DT = 0.05
LAT, LON, ALT = np.radians(37.2833), np.radians(127.0443), 50.0
YAW0 = np.radians(20.0)
ODO_LEVER = np.array([-1.5, 0.0, 0.5])
GNSS_LEVER = np.array([0.2, 0.0, -1.0])

MODEL = ImuErrorModel(
    gyro_noise_density_rad_s_rthz=(5e-4,) * 3,
    gyro_bias_turn_on_rad_s=(0.0,) * 3,
    gyro_bias_drift_rad_s=(1e-3,) * 3,
    gyro_bias_corr_time_s=(2000.0,) * 3,
    accel_noise_density_m_s2_rthz=(2e-3,) * 3,
    accel_bias_turn_on_m_s2=(0.02,) * 3,
    accel_bias_drift_m_s2=(0.0,) * 3,
    accel_bias_corr_time_s=(300.0,) * 3,
)


# --- a car-like synthetic drive whose truth is the strapdown solution of its true samples ---


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x - np.sin(2 * np.pi * x) / (2 * np.pi), (1.0 - np.cos(2 * np.pi * x))


def _profile(t):
    """Speed u, its rate, yaw rate r (and yaw via quadrature later) of the designed drive."""
    u = np.zeros_like(t)
    du = np.zeros_like(t)
    r = np.zeros_like(t)
    for a, b, v0, v1 in [(20, 24, 0, 4), (60, 64, 4, 0), (74, 78, 0, 3), (88, 92, 3, 0)]:
        s, ds = _smoothstep((t - a) / (b - a))
        inside = (t >= a) & (t <= b)
        u = (
            np.where(inside, v0 + (v1 - v0) * s, np.where(t > b, v1, u))
            if v1
            else np.where(inside, v0 * (1 - s), np.where(t > b, 0.0, u))
        )
        du = np.where(inside, (v1 - v0) * ds / (b - a), du)
    for a, b, ang in [(34, 40, 120.0), (48, 54, -90.0), (80, 86, 60.0)]:
        _, ds = _smoothstep((t - a) / (b - a))
        inside = (t >= a) & (t <= b)
        r = np.where(inside, np.radians(ang) * ds / (b - a), r)
    return u, du, r


def _yaw_table(t_end, profile):
    """Fine grid (tf, yaw) of the drive's yaw by trapezoid quadrature of its yaw rate."""
    tf = np.linspace(0.0, t_end, int(800 * t_end) + 1)
    _, _, rf = profile(tf)
    return tf, YAW0 + np.r_[0.0, np.cumsum(0.5 * (rf[1:] + rf[:-1]) * np.diff(tf))]


def _true_rates(tk, profile, table):
    """Instantaneous true gyro and accelerometer readings (m, 3) at times ``tk`` (m,)."""
    wie = earth.omega_ie_n(LAT)
    g = earth.gravity_n(LAT, ALT)
    m_, n_ = earth.radii(LAT)
    u, du, r = profile(tk)
    yaw = np.interp(tk, *table)
    c, s = np.cos(yaw), np.sin(yaw)
    v = np.stack([u * c, u * s, 0 * u], -1)
    vdot = np.stack([du * c - u * r * s, du * s + u * r * c, 0 * u], -1)
    wen = np.stack(
        [v[:, 1] / (n_ + ALT), -v[:, 0] / (m_ + ALT), -v[:, 1] * np.tan(LAT) / (n_ + ALT)], -1
    )
    Cbn = np.transpose(attitude.dcm_from_euler(0 * yaw, 0 * yaw, yaw), (0, 2, 1))
    gyro = np.einsum("kij,kj->ki", Cbn, wie + wen) + np.stack([0 * r, 0 * r, r], -1)
    accel = np.einsum("kij,kj->ki", Cbn, vdot + np.cross(2 * wie + wen, v) - g)
    return gyro, accel


def _true_samples(n, profile=_profile):
    """Interval-mean true IMU samples (n, 3) of the designed drive (Gauss-Legendre, 4 nodes)."""
    nodes, weights = np.polynomial.legendre.leggauss(4)
    table = _yaw_table(n * DT, profile)
    gyro = np.zeros((n, 3))
    accel = np.zeros((n, 3))
    for node, w in zip(nodes, weights, strict=True):
        tk = (np.arange(n) + 0.5 + 0.5 * node) * DT
        gk, ak = _true_rates(tk, profile, table)
        gyro += 0.5 * w * gk
        accel += 0.5 * w * ak
    return gyro, accel


@pytest.fixture(scope="module")
def drive():
    n = 2000  # 100 s
    t = np.arange(1, n + 1) * DT
    gyro, accel = _true_samples(n)
    q0 = attitude.quat_from_euler(0.0, 0.0, YAW0)
    truth = sd.integrate(t, gyro, accel, LAT, LON, ALT, [0, 0, 0], q0, t0=0.0, vertical="free")
    u, _, r = _profile(t)
    still = (u == 0) & (r == 0)
    C = attitude.dcm_from_quat(truth.q_nb[1:])
    v_b = np.einsum("kji,kj->ki", C, truth.v_n[1:])
    assert np.abs(v_b[:, 1:]).max() < 2e-3  # the truth is car-like: NHC holds to 2 mm/s
    assert np.abs(v_b[still]).max() < 1e-3
    return t, gyro, accel, truth, still


def _measurements(truth, gyro, still, rng, sig, profile=_profile, nhc_lever=(0.0, 0.0, 0.0)):
    """Measurement values of the truth with the filter's own noise model.

    Lever-arm terms use the true rate at each stamp (``gyro`` holds interval means).
    """
    n = still.size
    states = truth.states[1:]
    C = attitude.dcm_from_quat(truth.q_nb[1:])
    v_b = np.einsum("kji,kj->ki", C, truth.v_n[1:])
    t = truth.t[1:]
    rate = _true_rates(t, profile, _yaw_table(t[-1] + DT, profile))[0]
    odo_noise = rng.normal(0, sig["odo"], n)
    odo = v_b[:, 0] + np.cross(rate, ODO_LEVER)[:, 0] + odo_noise
    k_gnss = np.arange(19, n, 20)  # 1 Hz
    ant = earth.lla_from_ned(
        states[k_gnss, 0],
        states[k_gnss, 1],
        states[k_gnss, 2],
        np.einsum("kij,j->ki", C[k_gnss], GNSS_LEVER)
        + rng.normal(0, sig["gnss"], (k_gnss.size, 3)),
    )
    return dict(
        vel=truth.v_n[1:] + rng.normal(0, sig["zupt"], (n, 3)),
        odo=odo,
        odo_noise=odo_noise,
        k_gnss=k_gnss,
        gnss=ant,
        nhc=(v_b + np.cross(rate, nhc_lever))[:, 1:] + rng.normal(0, sig["nhc"], (n, 2)),
    )


SIG = dict(zupt=0.01, nhc=0.02, odo=0.03, gnss=np.array([1.0, 1.0, 2.0]))
SIG0 = es.InitialSigmas.from_model(MODEL, np.radians([0.5, 0.5, 2.0]), pos_m=0.5, vel_m_s=0.02)


def _schedule(still, meas, n, sig=SIG):
    s = ms.Schedule(
        n,
        vel_flag=still,
        vel_z=meas["vel"],
        vel_sigma=np.full((n, 3), sig["zupt"]),
        zaru_flag=still,
        zaru_sigma=np.asarray(MODEL.gyro_noise_density_rad_s_rthz) / np.sqrt(DT),
        nhc_flag=~still,
        nhc_z=meas["nhc"],
        nhc_sigma=(sig["nhc"],) * 2,
        odo_flag=~still,
        odo_z=meas["odo"],
        odo_sigma=np.full(n, sig["odo"]),
        odo_lever=ODO_LEVER,
        gnss_lever=GNSS_LEVER,
    )
    s.gnss_flag[meas["k_gnss"]] = True
    s.gnss_lla[meas["k_gnss"]] = meas["gnss"]
    s.gnss_sigma[:] = sig["gnss"]
    return s


def _run_once(drive, seed, tweak=None):
    """One seeded run on the filter's own IMU model; ``tweak(schedule, meas, rng)`` may
    change the schedule (its measurements) before the run."""
    t, gyro_true, accel_true, truth, still = drive
    n = t.size
    rng = np.random.default_rng(seed)
    noise = es.FilterNoise.from_error_model(MODEL)
    P0 = SIG0.covariance(YAW0)
    # IMU errors drawn from the filter's own model.
    b_a = rng.normal(0, np.sqrt(np.diag(P0)[9:12]))
    phi = np.exp(-DT / noise.tau_g)
    bg = np.empty((n + 1, 3))
    bg[0] = rng.normal(0, np.sqrt(np.diag(P0)[12:15]))
    for k in range(n):
        bg[k + 1] = phi * bg[k] + np.sqrt(noise.var_bg * (1 - phi**2)) * rng.normal(size=3)
    b_g = 0.5 * (bg[1:] + bg[:-1])
    gyro = gyro_true + b_g + rng.normal(0, 1, (n, 3)) * np.sqrt(noise.q_g / DT)
    accel = accel_true + b_a + rng.normal(0, 1, (n, 3)) * np.sqrt(noise.q_a / DT)
    meas = _measurements(truth, gyro_true, still, rng, SIG)
    schedule = _schedule(still, meas, n)
    if tweak is not None:
        tweak(schedule, meas, rng)
    dx0 = np.r_[rng.multivariate_normal(np.zeros(9), P0[:9, :9]), np.zeros(6)]
    x0, _ = es.corrected(truth.states[0], np.zeros(6), -dx0)
    flt = es.ErrorStateFilter(x0, P0, noise, t0=0.0, vertical="free")
    out = flt.run(t, gyro, accel, schedule, record_cov=True)
    err = es.error_between(
        out.x, out.bias, truth.states[1:], np.column_stack([np.tile(b_a, (n, 1)), bg[1:]])
    )
    return out, err


@pytest.fixture(scope="module")
def monte_carlo(drive):
    return [_run_once(drive, seed) for seed in range(12)]


def _band(dof, runs, p=0.95):
    return chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * runs) / runs


def _nees_band_fraction(runs, block):
    """Share of epochs whose run-averaged NEES of ``block`` is in the band, and its mean."""
    nees = []
    for out, err in runs:
        e = err[:, block]
        Pb = out.P[:, block, block]
        nees.append(normalised_squares(e, Pb))
    avg = np.mean(nees, axis=0)
    lo, hi = _band(block.stop - block.start, len(runs))
    return np.mean((avg >= lo) & (avg <= hi)), avg.mean()


@pytest.mark.parametrize(
    "block", [slice(0, 3), slice(3, 6), slice(6, 9)], ids=["pos", "vel", "att"]
)
def test_monte_carlo_nees_lies_in_the_chi_square_band(monte_carlo, block):
    frac, mean = _nees_band_fraction(monte_carlo, block)
    assert frac >= 0.9, (frac, mean)


def _nis_of(runs, name):
    """The NIS (runs, updates) of one measurement type over ``_run_once`` results."""
    code = ms.TYPE_NAMES.index(name)
    return np.array([out.upd_nis[out.upd_type == code] for out, _ in runs])


def _whiteness(runs, name):
    """The whiteness test of one type's innovations, pooled over the runs (99.9 %)."""
    logs = [aids.InnovationLog(o.upd_t, o.upd_type, o.upd_y, o.upd_sigma, o.upd_nis,
                               o.upd_change) for o, _ in runs]  # fmt: skip
    return aids.lag1_correlation([log.lag1_sums(name) for log in logs], p=0.999)


@pytest.mark.parametrize("name", ["velocity", "zaru", "nhc", "odometer", "gnss"])
def test_monte_carlo_nis_of_every_measurement_type(monte_carlo, name):
    code = ms.TYPE_NAMES.index(name)
    nis = _nis_of(monte_carlo, name)
    dim = np.sum(np.isfinite(monte_carlo[0][0].upd_y[monte_carlo[0][0].upd_type == code][0]))
    assert nis.shape[1] > 10 and np.all(nis >= 0)
    lo, hi = _band(dim, nis.shape[0])
    avg = nis.mean(axis=0)
    assert np.mean((avg >= lo) & (avg <= hi)) >= 0.9, (name, avg.mean())
    assert aids.nis_band_fraction(nis.T, dim, runs=nis.shape[0]) == np.mean(
        (avg >= lo) & (avg <= hi)
    )


@pytest.mark.parametrize("name", ["velocity", "zaru", "nhc", "odometer", "gnss"])
def test_monte_carlo_innovations_of_every_measurement_type_are_white(monte_carlo, name):
    # A consistent filter's innovations are white (the NIS tests their size only): their
    # lag-1 correlation, pooled over the runs, lies within its limit (99.9 %, 3.29 / sqrt(n),
    # for five types; measured: |rho| 0.06-1.24 of the 95 % limit, the GNSS the largest).
    w = _whiteness(monte_carlo, name)
    assert w["pairs"] > 100
    assert abs(w["correlation"]) < w["bound"], (name, w)


# --- the odometer's tick rounding and rolling error (AidConfig.odo_noise = "ticks") ---

TICK_M = 0.002  #: one encoder tick of distance: 1 tick a sample at 0.04 m/s
ROLL = (0.005, 0.0, 0.3)  #: a rolling error of 5 mm/s, correlated over 0.3 s


def _encoder(noise, roll_data=False, roll_model=False):
    """A schedule tweak: odometer speeds as differences of a rounded distance.

    The distance is the trapezoid of the odometer point's true speed at the stamps (what
    an interval-mean odometer's filter model predicts); each reading's rounding is drawn
    uniform over ``TICK_M``, independent of the others (the model's own: a real encoder's
    are, where the distance between readings varies by a tick or more), so each speed is
    the difference of two. ``roll_data`` adds a Gauss-Markov rolling error (``ROLL``) to
    the speeds, ``roll_model`` tells the filter about it. ``noise`` is the filter's model:
    ``white`` (sigma the speed's one-sample rounding) or ``ticks``.
    """

    def tweak(s, meas, rng):
        speed = meas["odo"] - meas["odo_noise"]
        dist = np.cumsum(0.5 * (speed + np.r_[0.0, speed[:-1]]) * DT)  # the car starts still
        counted = dist + rng.uniform(-0.5, 0.5, dist.size) * TICK_M
        s.odo_z[:] = np.diff(np.r_[rng.uniform(-0.5, 0.5) * TICK_M, counted]) / DT
        if roll_data:
            sig, _, tau = ROLL
            phi = np.exp(-DT / tau)
            r = np.empty(speed.size)
            r[0] = rng.normal(0, sig)
            for k in range(1, r.size):
                r[k] = phi * r[k - 1] + np.sqrt(1 - phi**2) * sig * rng.normal()
            s.odo_z[:] += r
        s.odo_mean[:] = 1.0
        # the gyro noise that the lever term (0.5 m up) carries: 1.1 mm/s, the size of
        # the speed's information once the rounding is known
        s.gyro_sigma[:] = aids.gyro_sample_sigma(MODEL, DT)
        s.odo_sigma[:] = np.sqrt(2.0 / 12.0) * TICK_M / DT
        if noise == "ticks":
            s.odo_tick[:] = TICK_M / np.sqrt(12.0)
            s.odo_dt[:] = DT
            s.odo_chain[1:] = s.odo_flag[:-1]
            if roll_model:
                s.odo_roll[:] = ROLL
        elif roll_model:
            s.odo_sigma[:] = np.hypot(s.odo_sigma, ROLL[0])

    return tweak


@pytest.fixture(scope="module")
def encoder_mc(drive):
    variants = {
        "white": _encoder("white"),
        "ticks": _encoder("ticks"),
        "roll": _encoder("ticks", roll_data=True, roll_model=True),
        "roll_unmodelled": _encoder("ticks", roll_data=True),
    }
    return {k: [_run_once(drive, seed, f) for seed in range(12)] for k, f in variants.items()}


def _odometer_nis_band(runs):
    nis = _nis_of(runs, "odometer")
    return aids.nis_band_fraction(nis.T, 1, runs=nis.shape[0]), nis.mean()


def test_an_encoder_s_speeds_are_differenced_rounding_which_the_tick_model_carries(
    encoder_mc, drive
):
    # Each speed is the difference of two roundings, the one at the end of an interval the
    # start of the next: as white noise its innovations alternate (lag-1 near -0.5); with
    # the roundings as estimated states they are white and the NIS and NEES in their bands.
    white = _whiteness(encoder_mc["white"], "odometer")
    assert white["correlation"] < -0.3, white
    ticks = _whiteness(encoder_mc["ticks"], "odometer")
    assert abs(ticks["correlation"]) < ticks["bound"], ticks
    frac, mean = _odometer_nis_band(encoder_mc["ticks"])
    assert frac >= 0.9, (frac, mean)
    for block in (slice(0, 3), slice(3, 6), slice(6, 9)):
        frac, mean = _nees_band_fraction(encoder_mc["ticks"], block)
        assert frac >= 0.9, (block, frac, mean)
    # The rounding, known to a tick over any time, holds the speed: the sigma of the
    # velocity along the car while moving falls well below the white model's, and the
    # error with it (the white model's NEES along the car is 0.4 of 1: its sigma is too
    # large).
    moving = ~drive[4]
    C = attitude.dcm_from_quat(drive[3].q_nb[1:])[moving]
    sig = {}
    for name in ("white", "ticks"):
        var = [np.einsum("ki,kij,kj->k", C[:, :, 0], o.P[moving, 3:6, 3:6], C[:, :, 0])
               for o, _ in encoder_mc[name]]  # fmt: skip
        sig[name] = float(np.sqrt(np.median(var)))
    assert sig["ticks"] < 0.7 * sig["white"], sig


def test_a_rolling_error_is_carried_as_a_gauss_markov_error(encoder_mc):
    # A correlated rolling error in the speeds: modelled, the innovations stay white and
    # their NIS in band; left out, they are correlated and too large.
    frac, mean = _odometer_nis_band(encoder_mc["roll"])
    assert frac >= 0.9, (frac, mean)
    w = _whiteness(encoder_mc["roll"], "odometer")
    assert abs(w["correlation"]) < w["bound"], w
    frac, mean = _nees_band_fraction(encoder_mc["roll"], slice(3, 6))
    assert frac >= 0.9, (frac, mean)
    w = _whiteness(encoder_mc["roll_unmodelled"], "odometer")
    assert w["correlation"] > w["bound"], w
    frac, mean = _odometer_nis_band(encoder_mc["roll_unmodelled"])
    assert mean > 1.5, (frac, mean)


GNSS_CORR = (np.array([1.0, 1.0, 2.0]), 20.0)  #: a receiver's slow error: sigma N, E, D m, tau s


def _correlated_gnss(modelled):
    """A schedule tweak: the fixes carry a Gauss-Markov error (``GNSS_CORR``) on top of their
    white noise; ``modelled`` tells the filter of it (``Schedule.gnss_corr``), else it is
    told only of the fixes' total sigma."""

    def tweak(s, meas, rng):
        sig, tau = GNSS_CORR
        k = meas["k_gnss"]
        phi = np.exp(-np.diff(k * DT, prepend=0.0) / tau)
        e = np.empty((k.size, 3))
        e[0] = rng.normal(0, sig)
        for j in range(1, k.size):
            e[j] = phi[j] * e[j - 1] + np.sqrt(1 - phi[j] ** 2) * sig * rng.normal(size=3)
        g = meas["gnss"]
        s.gnss_lla[k] = earth.lla_from_ned(g[:, 0], g[:, 1], g[:, 2], e)
        s.gnss_sigma[:] = np.hypot(SIG["gnss"], sig)
        if modelled:
            s.gnss_corr[:] = np.r_[sig, tau]

    return tweak


@pytest.fixture(scope="module")
def gnss_mc(drive):
    return {
        m: [_run_once(drive, seed, _correlated_gnss(m)) for seed in range(12)]
        for m in (True, False)
    }


def test_a_gnss_error_common_to_neighbouring_fixes_is_estimated(gnss_mc):
    # Fixes whose errors share a slow part (multipath, atmosphere): told of it, the filter
    # estimates it (ins.consider.GNSS_ERR), and the position NEES, the GNSS NIS and the
    # whiteness of its innovations hold; told only of each fix's total sigma, it takes the
    # fixes as independent and claims a position their common error does not allow.
    for block in (slice(0, 3), slice(3, 6), slice(6, 9)):
        frac, mean = _nees_band_fraction(gnss_mc[True], block)
        assert frac >= 0.9, (block, frac, mean)
    nis = _nis_of(gnss_mc[True], "gnss")
    assert aids.nis_band_fraction(nis.T, 3, runs=nis.shape[0]) >= 0.9, nis.mean()
    w = _whiteness(gnss_mc[True], "gnss")
    assert abs(w["correlation"]) < w["bound"], w
    frac, mean = _nees_band_fraction(gnss_mc[False], slice(0, 3))
    assert frac < 0.5 and mean > 6.0, (frac, mean)
    w = _whiteness(gnss_mc[False], "gnss")
    assert w["correlation"] > w["bound"], w


def test_the_gnss_error_carried_fix_to_fix_equals_one_carried_every_sample(drive):
    # The kernel carries the fixes' Gauss-Markov error from one fix to the next in one step;
    # the same run with a fix of no weight (sigma 1e9 m) at every other sample carries it
    # step by step, and ends where the one-step run does.
    def dense(s, meas, rng):
        _correlated_gnss(True)(s, meas, rng)
        extra = np.zeros(s.n, bool)
        extra[1::2] = ~s.gnss_flag[1::2]
        s.gnss_flag[extra] = True
        s.gnss_lla[extra] = s.gnss_lla[meas["k_gnss"][0]]
        s.gnss_sigma[extra] = 1e9

    one, _ = _run_once(drive, 3, _correlated_gnss(True))
    many, _ = _run_once(drive, 3, dense)
    assert (many.upd_type == ms.GNSS).sum() == 10 * (one.upd_type == ms.GNSS).sum()
    scale = np.r_[np.full(2, 6.4e6), 1.0, np.ones(7)]
    assert np.allclose(many.x * scale, one.x * scale, rtol=0, atol=1e-6)
    assert np.allclose(many.sigma, one.sigma, rtol=1e-6, atol=1e-12)
    g = slice(es.GNSS_ERR, es.GNSS_ERR + 3)
    assert np.allclose(many.c_hat[g], one.c_hat[g], rtol=0, atol=1e-6)
    assert np.allclose(many.c_sigma[g], one.c_sigma[g], rtol=1e-6)


def _standing(n):
    """Stamps (n,), true interval-mean samples (n, 3) and the truth of a car standing still."""
    t = np.arange(1, n + 1) * DT
    g_true, a_true = _true_samples(n, profile=lambda tk: (0.0 * tk, 0.0 * tk, 0.0 * tk))
    q0 = attitude.quat_from_euler(0.0, 0.0, YAW0)
    return t, g_true, a_true, sd.integrate(t, g_true, a_true, LAT, LON, ALT, [0, 0, 0], q0, t0=0.0)


def _standstill_runs(runs=32, n=1200, every=16, sigma_zupt=1e-4):
    """Seeded runs of a car standing still, its IMU errors the filter's model.

    MODEL with a quieter accelerometer, so that the tilt's random walk drives the velocity.

    Interval-mean samples, a ZARU at every sample, a tight ZUPT every ``every``-th; returns
    each run's ZUPT innovations normalised by their sigma, (m, 3) north, east, down.
    """
    t, g_true, a_true, truth = _standing(n)
    model = dataclasses.replace(MODEL, accel_noise_density_m_s2_rthz=(3e-4,) * 3)
    noise = es.FilterNoise.from_error_model(model)
    sig_g = np.sqrt(noise.q_g / DT)  # one interval mean's gyro noise
    P0 = SIG0.covariance(YAW0)
    zupt = np.zeros(n, bool)
    zupt[every - 1 :: every] = True
    out = []
    for seed in range(runs):
        rng = np.random.default_rng(500 + seed)
        b_g = rng.normal(0, np.sqrt(np.diag(P0)[12:15]))
        b_a = rng.normal(0, np.sqrt(np.diag(P0)[9:12]))
        gyro = g_true + b_g + rng.normal(0, 1, (n, 3)) * sig_g
        accel = a_true + b_a + rng.normal(0, 1, (n, 3)) * np.sqrt(noise.q_a / DT)
        dx0 = np.r_[rng.multivariate_normal(np.zeros(9), P0[:9, :9]), np.zeros(6)]
        x0, _ = es.corrected(truth.states[0], np.zeros(6), -dx0)
        s = ms.Schedule(
            n, vel_flag=zupt, vel_z=truth.v_n[1:] + rng.normal(0, sigma_zupt, (n, 3)),
            vel_sigma=np.full((n, 3), sigma_zupt), zaru_flag=np.ones(n, bool),
            zaru_sigma=sig_g, gyro_sigma=sig_g,
        )  # fmt: skip
        flt = es.ErrorStateFilter(x0, P0, noise, t0=0.0, vertical="free")
        res = flt.run(t, gyro, accel, s)
        sel = res.upd_type == ms.TYPE_NAMES.index("velocity")
        out.append(res.upd_y[sel] / res.upd_sigma[sel])
    return out


def test_a_zaru_carries_its_noise_s_covariance_with_the_attitude():
    # A ZARU measures the gyro sample that the attitude has just integrated: its noise is
    # the tilt's last increment. Taken as independent (the covariance zeroed), the filter
    # predicts more horizontal velocity drift between two tight ZUPTs than the standing
    # INS has: here (ZUPTs from the third on) y^2/S north / east / down 0.89 / 0.92 / 1.06
    # against a band of 0.91-1.09; with it (ins.errorstate.filter_loop, cx_zaru) 1.05 /
    # 1.07 / 1.06, and white (lag-1 -0.02 / -0.00 / +0.02 within 0.07).
    runs = _standstill_runs()
    z = np.vstack([r[2:] for r in runs])
    m = z.shape[0]
    lo, hi = chi2.ppf([0.001, 0.999], m) / m
    assert np.all((np.mean(z**2, axis=0) > lo) & (np.mean(z**2, axis=0) < hi)), np.mean(z**2, 0)
    pairs = np.vstack([np.stack([r[2:-1], r[3:]], axis=1) for r in runs])  # (p, 2, 3)
    rho = np.sum(pairs[:, 0] * pairs[:, 1], axis=0) / np.sum(pairs[:, 0] ** 2, axis=0)
    assert np.all(np.abs(rho) < 3.29 / np.sqrt(pairs.shape[0])), rho


@pytest.mark.parametrize("kind", ["interval_mean", "point"])
def test_a_zaru_whose_sample_noise_exceeds_the_density_keeps_the_covariance_positive(kind):
    # A gyro sample sigma above N / sqrt(dt) (noise aliased from above the sample rate, or
    # a log's model that says so) is more noise than the attitude's process noise gave it.
    # The ZARU's covariance with the attitude must not claim more than that: taken in
    # full, the joint covariance was indefinite and the tilt variances went negative
    # within the first standstill (to -4e-5 rad^2 at twice the sigma; the bench's paper
    # chain with the density halved went to NaN on every seed).
    n = 1200
    t, g_true, a_true, truth = _standing(n)
    noise = es.FilterNoise.from_error_model(MODEL)
    P0 = SIG0.covariance(YAW0)
    zupt = np.zeros(n, bool)
    zupt[15::16] = True
    for factor in (1.0, 2.0, 3.0):
        sig_g = factor * np.sqrt(noise.q_g / DT)
        rng = np.random.default_rng(7)
        gyro = g_true + rng.normal(0, 1, (n, 3)) * sig_g
        accel = a_true + rng.normal(0, 1, (n, 3)) * np.sqrt(noise.q_a / DT)
        s = ms.Schedule(
            n, vel_flag=zupt, vel_z=truth.v_n[1:], vel_sigma=np.full((n, 3), 1e-3),
            zaru_flag=np.ones(n, bool), zaru_sigma=sig_g, gyro_sigma=sig_g,
        )  # fmt: skip
        flt = es.ErrorStateFilter(truth.states[0], P0, noise, t0=0.0, kind=kind)
        res = flt.run(t, gyro, accel, s, record_cov=True)
        assert np.isfinite(res.x).all() and np.isfinite(res.P).all(), factor
        lowest = min(np.linalg.eigvalsh(p)[0] / np.linalg.eigvalsh(p)[-1] for p in res.P)
        assert lowest > -1e-12, (factor, lowest)


def _noisy_standing(seed, n=300):
    """``(rng, t, gyro, accel, truth)``: a car standing still, its samples with white noise."""
    rng = np.random.default_rng(seed)
    t, g_true, a_true, truth = _standing(n)
    return rng, t, g_true + rng.normal(0, 2e-3, (n, 3)), a_true + rng.normal(0, 1e-2, (n, 3)), truth


@pytest.mark.parametrize("odo", ["white", "ticks"])
@pytest.mark.parametrize("kind", ["interval_mean", "point"])
def test_a_run_in_chunks_is_the_run_in_one(kind, odo):
    # The filter keeps what crosses a chunk (the last gyro samples, a point sample's ZARU,
    # which comes two samples late, the odometer's last speed and tick rounding) in its own
    # memory: any chunking, the same bits.
    rng, t, gyro, accel, truth = _noisy_standing(3)
    n = t.size
    still = np.ones(n, bool)
    still[100:140] = False  # ZARUs stop and start again
    s = ms.Schedule(
        n, vel_flag=still & (np.arange(n) % 8 == 7), vel_z=np.zeros((n, 3)),
        vel_sigma=np.full((n, 3), 1e-3), zaru_flag=still, zaru_sigma=np.full(3, 2e-3),
        gyro_sigma=np.full(3, 2e-3), odo_flag=~still, odo_z=rng.normal(0, 0.01, n),
        odo_sigma=np.full(n, 0.01), odo_mean=1.0, odo_lever=ODO_LEVER,
    )  # fmt: skip
    if odo == "ticks":
        s.odo_tick[:] = 0.002
        s.odo_dt[:] = DT
        s.odo_chain[1:] = s.odo_flag[:-1]
        s.odo_roll[:] = (0.003, 0.001, 0.2)
    noise = es.FilterNoise.from_error_model(MODEL)

    def new():
        return es.ErrorStateFilter(
            truth.states[0], SIG0.covariance(YAW0), noise, t0=0.0, kind=kind
        )

    whole = new().run(t, gyro, accel, s, record_cov=True)
    f = new()
    parts = [f.run(t[a:b], gyro[a:b], accel[a:b], s.slice(a, b), record_cov=True)
             for a, b in ((0, 7), (7, 8), (8, 101), (101, 150), (150, n))]  # fmt: skip
    assert np.array_equal(np.vstack([p.x for p in parts]), whole.x)
    assert np.array_equal(np.vstack([p.P for p in parts]), whole.P)
    zaru = ms.TYPE_NAMES.index("zaru")
    assert np.array_equal(np.concatenate([p.upd_t for p in parts]), whole.upd_t)
    assert np.array_equal(np.concatenate([p.upd_y for p in parts]), whole.upd_y, equal_nan=True)
    if kind == "point":  # two late: the first at the third sample, and two after a run ends
        k = np.flatnonzero(whole.upd_type == zaru)
        assert np.isclose(whole.upd_t[k[0]], t[2]) and np.any(np.isclose(whole.upd_t[k], t[101]))


def test_a_gnss_error_first_scheduled_mid_stream_is_the_run_in_one():
    # The GNSS error's columns are added by the first chunk that schedules it; until its
    # first fix they hold their prior and touch nothing, so a stream whose earlier chunks
    # never name it ends with the bits of the run in one.
    rng, t, gyro, accel, truth = _noisy_standing(4)
    n = t.size
    fixes = np.zeros(n, bool)
    fixes[159::20] = True
    lla = earth.lla_from_ned(*truth.states[0, :3], rng.normal(0, 1.0, (n, 3)))
    s = ms.Schedule(
        n, vel_flag=np.arange(n) % 8 == 7, vel_z=np.zeros((n, 3)),
        vel_sigma=np.full((n, 3), 1e-3), gnss_flag=fixes, gnss_lla=lla,
        gnss_sigma=np.full((n, 3), 1.5), gnss_lever=GNSS_LEVER, gnss_corr=(1.0, 1.0, 1.0, 30.0),
    )  # fmt: skip
    noise = es.FilterNoise.from_error_model(MODEL)

    def new():
        return es.ErrorStateFilter(truth.states[0], SIG0.covariance(YAW0), noise, t0=0.0)

    whole = new().run(t, gyro, accel, s, record_cov=True)
    f = new()
    parts = []
    for a, b in ((0, 50), (50, 150), (150, n)):
        part = s.slice(a, b)
        if b <= 150:
            part.gnss_corr = np.zeros(4)  # not named before the fixes start
        parts.append(f.run(t[a:b], gyro[a:b], accel[a:b], part, record_cov=True))
        assert f.pxc.shape[1] == (es.GNSS_ERR + 3 if b > 150 else es.GNSS_ERR)
    assert np.array_equal(np.vstack([p.x for p in parts]), whole.x)
    assert np.array_equal(np.vstack([p.P for p in parts]), whole.P)
    assert np.array_equal(parts[-1].c_hat, whole.c_hat) and whole.c_hat[es.GNSS_ERR:].any()
    assert parts[0].c_hat.size == parts[0].c_sigma.size == es.N_CONSIDER


def _odometer_log(y, t=None, nis=None):
    u = len(y)
    t = np.arange(u) * 0.05 if t is None else t
    yy = np.full((u, 3), np.nan)
    yy[:, 0] = y
    sig = np.full((u, 3), np.nan)
    sig[:, 0] = 2.0
    code = ms.TYPE_NAMES.index("odometer")
    nis = (yy[:, 0] / 2.0) ** 2 if nis is None else nis
    return aids.InnovationLog(t, np.full(u, code), yy, sig, nis, np.zeros((u, 15)))


def test_the_whiteness_test_tells_white_innovations_from_differenced_ones():
    rng = np.random.default_rng(5)
    e = rng.normal(0.0, 2.0, 20_001)
    white = aids.lag1_correlation(_odometer_log(e[1:]).lag1_sums("odometer"))
    assert white["pairs"] == 19_999 and abs(white["correlation"]) < white["bound"]
    # the quantisation of an encoder: each speed error is the difference of two roundings
    diffd = aids.lag1_correlation(_odometer_log(np.diff(e)).lag1_sums("odometer"))
    assert diffd["correlation"] == pytest.approx(-0.5, abs=0.02)
    assert white["bound"] == pytest.approx(1.96 / np.sqrt(19_999), rel=1e-3)


def test_the_whiteness_test_pairs_neighbours_only_and_pools_runs():
    y = np.array([1.0, 2.0, -1.0, 3.0, 0.5, -2.0])
    t = np.array([0.0, 0.2, 0.4, 5.0, 5.2, 5.4])  # a gap between two runs of updates
    num, a, b, n = _odometer_log(y, t).lag1_sums("odometer")
    # pairs (1, 2), (2, -1), (3, 0.5), (0.5, -2) of y, z = y / 2
    assert n == 4 and num == pytest.approx((2 - 2 + 1.5 - 1) / 4)
    assert a == pytest.approx((1 + 4 + 9 + 0.25) / 4) and b == pytest.approx((4 + 1 + 0.25 + 4) / 4)
    nis = (y / 2.0) ** 2
    nis[1] = -nis[1]  # rejected by the gate: its two pairs are left out
    assert _odometer_log(y, t, nis).lag1_sums("odometer")[3] == 2
    pooled = aids.lag1_correlation([(1.0, 4.0, 4.0, 10), (-3.0, 4.0, 4.0, 10)])
    assert pooled["correlation"] == pytest.approx(-2.0 / 8.0) and pooled["pairs"] == 20
    assert aids.lag1_correlation((0.0, 0.0, 0.0, 0))["correlation"] is None
    assert _odometer_log(y[:1], t[:1]).lag1_sums("odometer") == (0.0, 0.0, 0.0, 0)


def test_each_component_has_its_own_size_and_whiteness_which_pooling_hides():
    # an NHC log: the lateral component an AR(1) of lag-1 0.6 and twice its predicted
    # sigma, the vertical white and of its predicted size (the bench's NHC, pooled: +0.15)
    rng = np.random.default_rng(11)
    u, rho = 20_000, 0.6
    lat = np.empty(u)
    lat[0] = rng.normal()
    for k in range(1, u):
        lat[k] = rho * lat[k - 1] + np.sqrt(1 - rho * rho) * rng.normal()
    y = np.full((u, 3), np.nan)
    y[:, 0], y[:, 1] = 2.0 * lat, rng.normal(0.0, 1.0, u)
    sig = np.full((u, 3), np.nan)
    sig[:, :2] = 1.0
    nis = y[:, 0] ** 2 + y[:, 1] ** 2
    nis[7] = -nis[7]  # rejected: left out of both
    code = ms.TYPE_NAMES.index("nhc")
    log = aids.InnovationLog(np.arange(u) * 0.4, np.full(u, code), y, sig, nis, np.zeros((u, 15)))
    assert ms.TYPE_COMPONENTS[code] == ("lateral", "vertical")
    (s_lat, n_lat), (s_ver, n_ver) = log.component_sums("nhc")
    assert n_lat == n_ver == u - 1
    assert s_lat / n_lat == pytest.approx(4.0, rel=0.05)
    assert s_ver / n_ver == pytest.approx(1.0, rel=0.05)
    w_lat = aids.lag1_correlation(log.lag1_sums("nhc", 0))
    w_ver = aids.lag1_correlation(log.lag1_sums("nhc", 1))
    assert w_lat["correlation"] == pytest.approx(rho, abs=0.03)
    assert abs(w_ver["correlation"]) < w_ver["bound"]
    pooled = log.lag1_sums("nhc")
    parts = np.add(log.lag1_sums("nhc", 0), log.lag1_sums("nhc", 1))
    assert np.allclose(pooled, parts) and pooled[3] == 2 * (u - 3)  # two pairs per rejected
    # pooled, the lateral's weight (4x the variance) still shows, but the vertical's
    # whiteness and the lateral's size are gone from the one number
    assert 0.3 < aids.lag1_correlation(pooled)["correlation"] < rho
    # metrics.json's updates carry the same, per component
    summ = log.summary()["nhc"]["components"]
    assert summ["lateral"]["mean_z2"] == pytest.approx(s_lat / n_lat)
    assert summ["lateral"]["lag1_correlation"] == pytest.approx(w_lat["correlation"])
    assert summ["vertical"]["lag1_bound"] == pytest.approx(w_ver["bound"])
    assert "components" not in _odometer_log(lat).summary()["odometer"]


def test_a_noiseless_run_has_zero_error_and_converges_from_an_offset(drive):
    t, gyro, accel, truth, still = drive
    n = t.size
    zero = dict(zupt=0.0, nhc=0.0, odo=0.0, gnss=np.zeros(3))
    meas = _measurements(truth, gyro, still, np.random.default_rng(0), zero)
    sched = _schedule(still, meas, n)
    P0 = SIG0.covariance(YAW0)
    noise = es.FilterNoise.from_error_model(MODEL)
    exact = es.ErrorStateFilter(truth.states[0], P0, noise, t0=0.0, vertical="free").run(
        t, gyro, accel, sched
    )
    err = es.error_between(exact.x, exact.bias, truth.states[1:], np.zeros((n, 6)))
    # (The true samples at the stops carry the Earth rate of the design latitude, not of the
    # truth's: ZARU sees a 1e-9 rad/s mismatch, hence "zero" at these levels.)
    assert np.abs(err[:, :3]).max() < 1e-6 and np.abs(err[:, 3:6]).max() < 1e-7
    assert np.abs(err[:, 6:9]).max() < 1e-7
    assert np.abs(exact.upd_y[np.isfinite(exact.upd_y)]).max() < 1e-6
    # From a 3-sigma offset, perfect measurements trusted as such pull the state to the truth.
    dx0 = 3.0 * np.sqrt(np.diag(P0))
    dx0[9:] = 0.0
    x0, _ = es.corrected(truth.states[0], np.zeros(6), -dx0)
    tight = dict(zupt=1e-3, nhc=1e-3, odo=1e-3, gnss=np.full(3, 0.01))
    sched = _schedule(still, meas, n, tight)
    out = es.ErrorStateFilter(x0, P0, noise, t0=0.0, vertical="free").run(t, gyro, accel, sched)
    err = es.error_between(out.x, out.bias, truth.states[1:], np.zeros((n, 6)))
    assert np.abs(err[-1, :3]).max() < 0.05
    assert np.abs(err[-1, 3:6]).max() < 0.01
    assert np.degrees(np.abs(err[-1, 6:9]).max()) < 0.05


# --- aid-set parsing and wiring -------------------------------------------------------------


def test_an_aid_config_refuses_bad_numbers_by_name():
    assert aids.AidConfig(nhc_slip_s=-0.011, nhc_lever_b=(-1.0, 0.0, 0.5)).nhc_slip_s == -0.011
    for kw, match in [
        ({"zupt_sigma_m_s": -1.0}, "zupt_sigma_m_s = -1.0: expected numbers >= 0"),
        ({"nhc_interval_s": float("nan")}, "nhc_interval_s = nan: expected finite numbers"),
        ({"nhc_sigma_m_s": (0.01, 0.02, 0.03)}, "nhc_sigma_m_s .*: expected 2 numbers"),
        ({"zupt_interval_s": "0.4"}, "zupt_interval_s = '0.4': expected finite numbers"),
        ({"odo_noise": 3.0}, "odo_noise = 3.0: expected a str"),
        ({"odo_interval_mean": 1}, "odo_interval_mean = 1: expected a bool"),
    ]:
        with pytest.raises(ValueError, match=match):
            aids.AidConfig(**kw)


def test_parse_aids():
    assert aids.parse_aids("none") == frozenset()
    assert aids.parse_aids("zupt+nhc+odo") == {"zupt", "nhc", "odo"}
    assert aids.parse_aids(" Paper ") == {"paper"}
    with pytest.raises(ValueError, match="unknown aid 'lidar'"):
        aids.parse_aids("zupt+lidar")
    with pytest.raises(ValueError, match="unknown aids 'a', 'b'"):
        aids.parse_aids("a+b")
    with pytest.raises(ValueError, match="unknown aid 'none'"):
        aids.parse_aids("none+zupt")
    with pytest.raises(ValueError, match="'zupt' named twice; expected each aid once"):
        aids.parse_aids("zupt+nhc+ZUPT")
    with pytest.raises(ValueError, match="expected none"):
        aids.parse_aids("")


def test_parse_scale_factors():
    assert aids.parse_scale_factors("none") == []
    assert aids.parse_scale_factors("gz+AX+ay") == [3, 10, 11]  # consider indices
    for bad in ("gz+gz", "gq", "", "none+gz"):
        with pytest.raises(ValueError, match="estimate_scale_factors = .*expected none"):
            aids.parse_scale_factors(bad)
    with pytest.raises(ValueError, match="estimate = 0: expected consider indices"):
        es.ErrorStateFilter(np.zeros(10), np.eye(15), None, t0=0.0, estimate=[0])


def test_a_scenario_names_a_bad_estimated_scale_factor():
    from bench.config import ConfigError
    from bench.scenario import load_scenario

    s = load_scenario("triangle-3-stops", ["nav.estimate_scale_factors=gz+ax+ay"])
    assert s.nav.estimate_scale_factors == "gz+ax+ay"
    with pytest.raises(ConfigError, match="nav.estimate_scale_factors = 'gq': expected none"):
        load_scenario("triangle-3-stops", ["nav.estimate_scale_factors=gq"])
    with pytest.raises(ConfigError, match="nav.aids = 'zupt\\+lidar': expected none"):
        load_scenario("triangle-3-stops", ["nav.aids=zupt+lidar"])
    s = load_scenario("triangle-3-stops", ["nav.estimate_aid_params=nhc_x+nhc_slip"])
    assert s.nav.estimate_aid_params == "nhc_x+nhc_slip"
    with pytest.raises(ConfigError, match="nav.estimate_aid_params = 'nhc_y': expected none"):
        load_scenario("triangle-3-stops", ["nav.estimate_aid_params=nhc_y"])
    assert load_scenario("triangle-3-stops", ["nav.second_order=full"]).nav.second_order == "full"
    with pytest.raises(ConfigError, match="nav.second_order = 'some'"):
        load_scenario("triangle-3-stops", ["nav.second_order=some"])


def test_second_order_names_set_the_schedules_weights():
    t = np.arange(40) * 0.05
    gyro, accel = np.zeros((40, 3)), np.tile([0.0, 0.0, -9.81], (40, 1))
    named = (("off", [0, 0, 0]), ("mean", [1, 0, 0]), ("full", [1, 1, 0]), ("arc", [1, 0, 1]))
    for name, weights in named:
        cfg = aids.AidConfig(second_order=name)
        s, _ = aids.build_schedule("nhc", t, gyro, accel, MODEL, config=cfg)
        assert s.second_order.tolist() == weights
    assert aids.AidConfig().second_order == "mean"
    expected = "second_order = 'yes': expected one of off, mean, full, arc"
    with pytest.raises(ValueError, match=expected):
        aids.build_schedule("nhc", t, gyro, accel, MODEL, config=aids.AidConfig(second_order="yes"))


def test_zupts_and_zarus_are_spaced_within_each_standstill(drive):
    t, gyro, accel, truth, still = drive
    spaced = aids.AidConfig(zupt_interval_s=4 * DT)
    s, _ = aids.build_schedule("zupt+nhc", t, gyro, accel, MODEL, standstill=still, config=spaced)
    # the 4th, 8th, ... sample of every standstill; the ZARU at every one; no NHC there
    pos = np.zeros(still.size, int)
    for k in range(still.size):
        pos[k] = (pos[k - 1] + 1 if k and still[k - 1] else 1) if still[k] else 0
    assert still.sum() > 100 and np.array_equal(s.vel_flag, still & (pos % 4 == 0))
    assert np.array_equal(s.zaru_flag, still) and not (s.nhc_flag & still).any()
    assert np.array_equal(s.nhc_flag, ~still)
    with pytest.raises(ValueError, match="zupt_interval_s = -0.1: expected"):
        aids.build_schedule(
            "zupt", t, gyro, accel, MODEL, standstill=still,
            config=aids.AidConfig(zupt_interval_s=-0.1),
        )  # fmt: skip
    # the ZARU on its own spacing, the ZUPT at every sample
    zaru3 = aids.AidConfig(zaru_interval_s=3 * DT)
    s, _ = aids.build_schedule("zupt", t, gyro, accel, MODEL, standstill=still, config=zaru3)
    assert np.array_equal(s.zaru_flag, still & (pos % 3 == 0))
    assert np.array_equal(s.vel_flag, still)
    with pytest.raises(ValueError, match="zaru_interval_s = nan: expected"):
        aids.build_schedule(
            "zupt", t, gyro, accel, MODEL, standstill=still,
            config=aids.AidConfig(zaru_interval_s=float("nan")),
        )  # fmt: skip


def test_the_settling_zupt_sigma_decays_from_each_stops_start():
    # Analytic: a log that starts at rest (taken as settled), drives, stops twice.
    t = np.arange(60) * 0.05
    still = np.zeros(60, bool)
    still[:10] = still[20:35] = still[45:] = True
    s0, s1, tau = 1e-4, 3e-4, 0.4
    cfg = aids.AidConfig(zupt_sigma_m_s=s0, zupt_settle_sigma_m_s=s1, zupt_settle_tau_s=tau)
    sig = aids.zupt_sigmas(t, still, cfg)
    expect = np.full(60, s0)
    for a, b in ((20, 35), (45, 60)):
        expect[a:b] = np.hypot(s0, s1 * np.exp(-(t[a:b] - t[a]) / tau))
    np.testing.assert_allclose(sig, expect, rtol=1e-12)
    assert sig[20] == pytest.approx(np.hypot(s0, s1)) and sig[0] == s0
    # off by default: the constant sigma, as the schedule's ZUPTs carry it
    plain = aids.zupt_sigmas(t, still, aids.AidConfig(zupt_sigma_m_s=s0))
    assert np.all(plain == s0) and aids.AidConfig().zupt_settle_sigma_m_s == 0.0
    rng = np.random.default_rng(0)
    gyro, accel = rng.normal(0, 1e-3, (60, 3)), np.tile([0.0, 0.0, -9.81], (60, 1))
    sch, _ = aids.build_schedule("zupt", t, gyro, accel, MODEL, standstill=still, config=cfg)
    np.testing.assert_array_equal(sch.vel_sigma, np.repeat(sig[:, None], 3, axis=1))
    with pytest.raises(ValueError, match="zupt_settle_tau_s = 0.0: expected a decay time > 0"):
        aids.AidConfig(zupt_settle_sigma_m_s=s1, zupt_settle_tau_s=0.0)
    with pytest.raises(ValueError, match="zupt_settle_sigma_m_s = -1.0: expected numbers >= 0"):
        aids.AidConfig(zupt_settle_sigma_m_s=-1.0)


def test_the_nhc_takes_its_stopped_sigma_where_the_wheels_stand_off_a_standstill():
    # Analytic: 80 samples at 20 Hz; the wheels read zero over readings 20-59 (zero_runs of
    # 3 marks 21-58), the detector calls samples 30-49. The stopped sigma goes to the
    # marked readings off the standstill, 21-29 and 50-58, and nowhere else.
    n = 80
    t = np.arange(n) * 0.05
    still = np.zeros(n, bool)
    still[30:50] = True
    speed = np.full(n, 1.0)
    speed[20:60] = 0.0
    odo = aids.OdometerData(t=t, speed=speed, sigma=0.01)
    rng = np.random.default_rng(1)
    gyro, accel = rng.normal(0, 1e-3, (n, 3)), np.tile([0.0, 0.0, -9.81], (n, 1))
    cfg = aids.AidConfig(nhc_stopped_sigma_m_s=1e-3)
    s, _ = aids.build_schedule("zupt+nhc+odo", t, gyro, accel, MODEL, standstill=still,
                               odometer=odo, config=cfg)  # fmt: skip
    expect = np.zeros(n)
    expect[21:30] = expect[50:59] = 1e-3
    np.testing.assert_array_equal(s.nhc_lat_sigma, expect)
    for off in (aids.AidConfig(), cfg):  # off by default; without the NHC, nothing to set
        aids_set = "zupt+nhc+odo" if off is not cfg else "zupt+odo"
        s0, _ = aids.build_schedule(aids_set, t, gyro, accel, MODEL, standstill=still,
                                    odometer=odo, config=off)  # fmt: skip
        assert not s0.nhc_lat_sigma.any()
    # a sample holds its latest reading for one reading interval: a 10 Hz odometer marks
    # both samples of its interval, and an outage after the last reading marks nothing
    mark = aids.wheels_standing(t, t[20:60:2], np.ones(20, bool))
    np.testing.assert_array_equal(np.flatnonzero(mark), np.arange(20, 60))
    lone = aids.wheels_standing(t, t[[20]], [True])  # one reading: its own sample only
    np.testing.assert_array_equal(np.flatnonzero(lone), [20])
    assert not aids.wheels_standing(t, t[20:60], np.zeros(40, bool)).any()  # turning wheels
    with pytest.raises(ValueError, match="nhc_stopped_sigma_m_s = -0.001: expected numbers >= 0"):
        aids.AidConfig(nhc_stopped_sigma_m_s=-1e-3)


def test_rest_noise_is_the_accelerometer_samples_own_variance():
    rng = np.random.default_rng(3)
    n, sd_x = 4000, 0.004
    acc = np.zeros((n, 3))
    acc[:, 0] = rng.normal(0.0, sd_x, n)  # dithered: its own noise
    acc[:, 1] = 0.25  # a held A/D code: none, the floor of 1 % of the model's
    acc[:, 2] = rng.normal(0.0, 1.0, n)  # far above the model: capped at the model's
    q = aids.rest_accel_noise(acc, DT, 10.0, MODEL)
    q_model = 2e-3**2
    dof = 200  # 201 samples a window
    lo, hi = chi2.ppf([1e-6, 1 - 1e-6], dof) / dof
    inner = q[100:-100, 0]  # (the windows at the ends repeat the end samples)
    assert np.all((inner > lo * sd_x**2 * DT) & (inner < hi * sd_x**2 * DT))
    assert np.allclose(q[:, 1], 0.01 * q_model) and np.allclose(q[:, 2], q_model)
    # only at the standstills, with the option on
    still = np.zeros(n, bool)
    still[1000:2000] = True
    t = np.arange(1, n + 1) * DT
    gyro = np.zeros((n, 3))
    cfg = aids.AidConfig(rest_noise_window_s=10.0)
    s, _ = aids.build_schedule("zupt", t, gyro, acc, MODEL, standstill=still, config=cfg)
    assert np.allclose(s.still_q_a[still], q[still], rtol=1e-9) and not s.still_q_a[~still].any()
    s0, _ = aids.build_schedule("zupt", t, gyro, acc, MODEL, standstill=still)
    assert not s0.still_q_a.any()


def test_rest_noise_is_the_density_that_the_velocity_integrates():
    """A channel advanced by its delay: one sample's variance falls, the density does not.

    White noise interpolated at 0.37 of a sample has ``(1 - a)^2 + a^2`` = 0.53 of its
    variance in one sample; its density, the variance of long sums over their length, is
    the raw noise's. The rest noise must be that density (the velocity integrates it), and
    the model of the advanced samples (``interpolated_noise``) says how the two relate.
    """
    from ins.pipeline import advance_channels, interpolated_noise

    rng = np.random.default_rng(11)
    n, sd = 20000, 0.004
    t = np.arange(1, n + 1) * DT
    raw = rng.normal(0.0, sd, (n, 3))
    delays = (0.0,) * 3 + (0.0, 0.15 * DT, 0.37 * DT)
    _, adv = advance_channels(t, np.zeros((n, 3)), raw, delays)
    # a model twice as noisy as the samples, so that its cap leaves every window alone
    model = dataclasses.replace(MODEL, accel_noise_density_m_s2_rthz=(2 * sd * np.sqrt(DT),) * 3)
    model_adv = interpolated_noise(model, delays, t)
    q = aids.rest_accel_noise(adv, DT, 10.0, model_adv)[200:-200]
    # the oracle: the variance of 20-sample sums of the advanced samples, per sample
    sums = adv[: n // 20 * 20].reshape(-1, 20, 3).sum(axis=1)
    density = sums.var(axis=0) / 20 * DT
    np.testing.assert_allclose(q.mean(axis=0), density, rtol=0.15)  # 1000 sums: se 4.5 %
    np.testing.assert_allclose(q.mean(axis=0), sd**2 * DT, rtol=0.03)
    # taken as one sample's variance, z reads about half of it
    one = aids.rest_accel_noise(adv, DT, 10.0, model)[200:-200].mean(axis=0)
    a = np.array([0.0, 0.15, 0.37])
    np.testing.assert_allclose(one / (sd**2 * DT), (1 - a) ** 2 + a**2, rtol=0.03)


def test_rest_noise_leaves_out_the_samples_put_back_for_dropped_ones():
    """Over the real samples only: the variance of what was measured, not of the chord."""
    rng = np.random.default_rng(5)
    n, sd = 2000, 0.004
    acc = rng.normal(0.0, sd, (n, 3))
    missing = rng.random(n) < 0.3
    acc[missing] = 0.0  # what interpolation would have: no noise
    q = aids.rest_accel_noise(acc, DT, 10.0, MODEL, missing=missing)
    a = np.where(missing[:, None], np.nan, acc)
    for i in (300, 1000, 1700):  # the oracle: numpy's variance of the window's real samples
        want = np.nanvar(a[i - 100 : i + 101], axis=0) * DT
        np.testing.assert_allclose(q[i], want, rtol=1e-9)
    lo, hi = chi2.ppf([1e-6, 1 - 1e-6], 140) / 140  # about 141 real samples a window
    assert np.all((q[100:-100] > lo * sd**2 * DT) & (q[100:-100] < hi * sd**2 * DT))
    # Counted with them, the noise reads 0.7 of itself: the rest too quiet.
    assert np.mean(aids.rest_accel_noise(acc, DT, 10.0, MODEL)[100:-100]) < 0.8 * sd**2 * DT


def test_schedule_wiring(drive):
    t, gyro, accel, truth, still = drive
    n = t.size
    odo = aids.OdometerData(t=t[::2] + 0.01, speed=np.arange(n // 2) + 1.0, sigma=0.1)
    s, used = aids.build_schedule(
        "paper+odo", t, gyro, accel, MODEL, standstill=still, odometer=odo
    )
    assert np.array_equal(s.vel_flag, still) and not s.zaru_flag.any() and not s.nhc_flag.any()
    assert s.zupt_oc[0] == 0.0  # the paper's H = [0 I 0]; zupt's is constrained (below)
    assert np.array_equal(np.flatnonzero(s.odo_flag), np.arange(0, n, 2))
    assert np.array_equal(s.odo_z[::2], np.arange(n // 2) + 1.0)
    # A zero reading at a standstill is left to the ZUPT; a zero reading on the move is not,
    # unless it lies amid zero readings (odo_zero_run, default 3: it and both neighbours).
    zero = aids.OdometerData(t=t + 0.01, speed=np.zeros(n), sigma=0.1)
    keep = aids.AidConfig(odo_zero_run=0)
    s0, _ = aids.build_schedule(
        "zupt+odo", t, gyro, accel, MODEL, standstill=still, odometer=zero, config=keep
    )
    assert still.any() and np.array_equal(s0.odo_flag, ~still)
    assert s0.zupt_oc[0] == 1.0
    s0, _ = aids.build_schedule("zupt+odo", t, gyro, accel, MODEL, standstill=still, odometer=zero)
    assert not s0.odo_flag.any()
    alone = np.ones(n)
    alone[n // 2 :: 4] = 0.0  # isolated zero readings on the move are kept
    alone[:3] = 0.0  # a run of three: the middle one goes, and the first (before the log)
    odo0 = aids.OdometerData(t=t + 0.01, speed=alone, sigma=0.1)
    moving = np.zeros(n, bool)
    s0, _ = aids.build_schedule("zupt+odo", t, gyro, accel, MODEL, standstill=moving, odometer=odo0)
    assert np.array_equal(np.flatnonzero(~s0.odo_flag), [0, 1])
    # Without a ZUPT in the set nothing else says the standing car stands: the odometer's
    # zero readings stay, at a standstill and amid zeros, and the NHC holds there too.
    for name in ("odo", "nhc+odo"):
        s0, _ = aids.build_schedule(name, t, gyro, accel, MODEL, standstill=still, odometer=zero)
        assert s0.odo_flag.all(), name
    s0, _ = aids.build_schedule("nhc+odo", t, gyro, accel, MODEL, standstill=still, odometer=zero)
    s1, _ = aids.build_schedule("zupt+nhc", t, gyro, accel, MODEL, standstill=still)
    assert s0.nhc_flag[still].all() and not s1.nhc_flag[still].any() and s1.nhc_flag[~still].all()
    late = aids.AidConfig(imu_delay_s=DT)  # an IMU one sample behind: odometer applied later
    s2, _ = aids.build_schedule("odo", t, gyro, accel, MODEL, odometer=odo, config=late)
    assert np.array_equal(np.flatnonzero(s2.odo_flag), np.arange(1, n, 2))
    assert s2.odo_mean[0] == 1.0
    assert s2.odo_slip[0] == 0.0  # off unless the vehicle's slip is given
    slip = aids.AidConfig(odo_slip_s=0.002, nhc_slip_s=-0.01)
    s3, _ = aids.build_schedule("nhc+odo", t, gyro, accel, MODEL, odometer=odo, config=slip)
    assert s3.odo_slip[0] == 0.002 and s3.nhc_slip[0] == -0.01
    s, _ = aids.build_schedule("zupt+nhc", t, gyro, accel, MODEL, standstill=still)
    assert np.array_equal(s.zaru_flag, still) and np.array_equal(s.nhc_flag, ~still)
    # NHC updates 4 samples apart, never at a standstill; a negative interval is an error.
    spaced = aids.AidConfig(nhc_interval_s=4 * DT)
    s4, _ = aids.build_schedule("zupt+nhc", t, gyro, accel, MODEL, standstill=still, config=spaced)
    assert np.array_equal(
        np.flatnonzero(s4.nhc_flag), np.flatnonzero(~still & (np.arange(n) % 4 == 0))
    )
    with pytest.raises(ValueError, match="nhc_interval_s = -1.0: expected"):
        aids.build_schedule(
            "nhc", t, gyro, accel, MODEL, config=aids.AidConfig(nhc_interval_s=-1.0)
        )
    bounce = aids.AidConfig(nhc_sigma_m_s=(0.01, 0.005), nhc_sigma_per_speed=(0.0, 0.006))
    s5, _ = aids.build_schedule("nhc", t, gyro, accel, MODEL, config=bounce)
    assert s5.nhc_sigma.tolist() == [0.01, 0.005] and s5.nhc_sigma_speed.tolist() == [0.0, 0.006]
    with pytest.raises(ValueError, match=r"nhc_sigma_per_speed = \(0.0, -0.1\): expected"):
        aids.build_schedule(
            "nhc", t, gyro, accel, MODEL, config=aids.AidConfig(nhc_sigma_per_speed=(0.0, -0.1))
        )
    with pytest.raises(ValueError, match="'gnss' needs gnss"):
        aids.build_schedule("gnss", t, gyro, accel, MODEL)
    # An undithered accelerometer A/D: its rest offset changes where the car starts or
    # stops, for any aid set (the detector runs for it); without quantisation, never.
    assert not s.rest_change.any() and not s.rest_var.any()
    adc = dataclasses.replace(MODEL, accel_quantisation_m_s2=(0.024,) * 3)
    for name in ("zupt", "nhc"):
        s6, found = aids.build_schedule(name, t, gyro, accel, adc, standstill=still)
        edges = np.r_[not still[0], still[1:] != still[:-1]]
        assert np.array_equal(found, still) and np.array_equal(s6.rest_change, edges)
        assert edges.sum() >= 4  # the drive starts and stops twice
        acc_sigma = np.array(adc.rest_offset_sigmas(DT)[1])
        np.testing.assert_allclose(s6.rest_var, np.r_[acc_sigma**2, 0.0, 0.0, 0.0])
    # The detector finds the designed stops on perfect samples plus the model's noise.
    rng = np.random.default_rng(1)
    noisy_g = gyro + rng.normal(0, 5e-4 / np.sqrt(DT), gyro.shape)
    noisy_a = (
        accel
        + rng.normal(0, 2e-3 / np.sqrt(DT), accel.shape)
        + rng.normal(0, 0.05, accel.shape) * ~still[:, None]
    )
    _, found = aids.build_schedule("zupt", t, noisy_g, noisy_a, MODEL)
    assert np.mean(found == still) > 0.97 and not np.any(found & ~still)


def test_run_nav_outputs(drive, tmp_path):
    t, gyro, accel, truth, still = drive
    res = aids.run_nav(
        t,
        gyro,
        accel,
        kind="interval_mean",
        t0=0.0,
        x0=truth.states[0],
        sigmas=SIG0,
        model=MODEL,
        aids="zupt+nhc",
        vertical="free",
        standstill=still,
    )
    assert len(res.solution) == t.size + 1 and res.solution.t[0] == 0.0
    # Perfect samples; only the truth's 2 mm/s departure from the constraints moves it.
    pos = earth.ned_from_lla(
        LAT, LON, ALT, np.column_stack([res.solution.lat, res.solution.lon, res.solution.alt])
    )
    pos_true = earth.ned_from_lla(LAT, LON, ALT, truth.states[:, :3])
    assert np.abs(pos - pos_true).max() < 0.02
    assert res.predicted_twodrms_m() == pytest.approx(2 * np.hypot(*res.sigma[-1, :2]))
    assert res.predicted_twodrms_m(0.0, 10.0) < res.predicted_twodrms_m(50.0, 60.0)
    res.write_nav_sigma_csv(tmp_path / "nav_sigma.csv")
    res.innovations.write_csv(tmp_path / "innovations.csv")
    rows = list(csv.reader(open(tmp_path / "nav_sigma.csv")))
    assert rows[0][:4] == ["t_s", "sigma_dr_n_m", "sigma_dr_e_m", "sigma_dr_d_m"]
    assert "sigma_psi_d_deg" in rows[0] and "sigma_bg_z_deg_h" in rows[0]
    assert len(rows) == t.size + 2
    inn = list(csv.DictReader(open(tmp_path / "innovations.csv")))
    assert {r["type"] for r in inn} == {"velocity", "zaru", "nhc"}
    assert len(inn) == res.innovations.t.size
    # The summary adds up the logged changes: only the NHC turns the heading.
    summary = res.innovations.summary()
    for name, u in summary.items():
        yaw = [float(r["d_rot_d_deg"]) for r in inn if r["type"] == name]
        assert u["count"] == len(yaw) and u["rejected"] == 0
        assert u["heading_change_deg"] == pytest.approx(sum(yaw), rel=1e-4, abs=1e-9)
        assert u["heading_change_abs_deg"] == pytest.approx(sum(map(abs, yaw)), rel=1e-4)
    assert summary["nhc"]["heading_change_abs_deg"] > 0.0
    assert summary["velocity"]["heading_change_abs_deg"] == 0.0
    assert summary["zaru"]["heading_change_abs_deg"] == 0.0


def test_aiding_logs_round_trip(tmp_path):
    odo = aids.OdometerData(
        np.arange(5) * 0.05, np.linspace(0, 2, 5), np.full(5, 0.03), (-1.0, 0.0, 0.2),
        scale_sigma=0.0035, tick_sigma_m=3.75e-4,
    )
    aids.write_odometer_csv(tmp_path / "odometer.csv", odo)
    back = aids.read_odometer_csv(tmp_path / "odometer.csv")
    assert np.allclose(back.speed, odo.speed) and back.lever_b == odo.lever_b
    assert back.scale_sigma == 0.0035 and back.tick_sigma_m == 3.75e-4
    lla = np.column_stack([np.full(3, LAT), np.full(3, LON), [50.0, 51.0, 52.0]])
    fx = aids.GnssData(
        np.arange(3.0), lla, (1.0, 1.0, 2.0), (0.0, 0.0, -0.9), corr_sigma_m=(0.7, 0.7, 1.5),
        corr_time_s=60.0,
    )
    aids.write_gnss_csv(tmp_path / "gnss.csv", fx)
    back = aids.read_gnss_csv(tmp_path / "gnss.csv")
    assert back.corr_sigma_m == (0.7, 0.7, 1.5) and back.corr_time_s == 60.0
    assert np.allclose(
        earth.ned_from_lla(LAT, LON, 50.0, back.lla),
        earth.ned_from_lla(LAT, LON, 50.0, lla),
        atol=2e-3,
    )
    assert np.allclose(back.sigma, [[1.0, 1.0, 2.0]] * 3)
    mark = aids.MarkData(np.array([15.0, 84.59]), np.array([LAT, LON, 50.5]), (0.1, 0.1, 0.05),
                         (-1.0, 0.0, 0.3))  # fmt: skip
    for m in (mark, dataclasses.replace(mark, t=np.zeros(0))):  # a run that never passes it
        aids.write_mark_csv(tmp_path / "mark.csv", m)
        back = aids.read_mark_csv(tmp_path / "mark.csv")
        assert np.array_equal(back.t, m.t) and back.lever_b == m.lever_b
        assert np.allclose(back.lla, m.lla, rtol=0, atol=1e-12) and back.sigma == m.sigma
    (tmp_path / "bad.csv").write_text("# lever_b_m = [0, 0, 0]; sigma_ned_m = [0.1, 0.1, 0]\nt_s\n")
    with pytest.raises(ValueError, match="lla_deg_deg_m"):
        aids.read_mark_csv(tmp_path / "bad.csv")


@pytest.mark.parametrize(
    "row, message",
    [
        ("0.10,abc,0.01", r"odometer.csv: column speed_m_s has 'abc' at line 4: expected a number"),
        ("0.10,nan,0.01", r"odometer.csv: column speed_m_s is not finite \(nan\) at line 4"),
        ("0.10,1.0,-0.01", r"column sigma_m_s is -0.01 at line 4: expected a sigma > 0"),
        ("0.10,1.0,0", r"odometer.csv: column sigma_m_s is 0 at line 4: expected a sigma > 0"),
        ("0.10,1.0", r"odometer.csv: line 4 has 2 fields, the header 3"),
    ],
)
def test_a_bad_row_of_an_aiding_log_is_named_by_its_column_and_line(tmp_path, row, message):
    """The aids' logs are read as the IMU log is (``ins.io.read_table``); np.loadtxt took
    a NaN speed into the filter and said ``row 2, column 1`` of the rest."""
    path = tmp_path / "odometer.csv"
    path.write_text(f"# lever_b_m = [-1, 0, 0.2]\nt_s,speed_m_s,sigma_m_s\n0.05,1.0,0.01\n{row}\n")
    with pytest.raises(ValueError, match=message):
        aids.read_odometer_csv(path)


def test_an_aiding_log_is_read_by_its_column_names(tmp_path):
    path = tmp_path / "gnss.csv"
    path.write_text("# lever_b_m = [0, 0, -0.9]\n"
                    "sigma_d_m,t_s,lon_deg,lat_deg,alt_m,sigma_e_m,sigma_n_m,note\n"
                    "2,1.0,139,35,50,1.5,1,7\n")  # fmt: skip
    fx = aids.read_gnss_csv(path)
    assert fx.t.tolist() == [1.0] and np.allclose(fx.sigma, [[1.0, 1.5, 2.0]])
    assert np.allclose(fx.lla, [[np.radians(35.0), np.radians(139.0), 50.0]])
    path.write_text("# lever_b_m = [0, 0, -0.9]\nt_s,lat_deg,lon_deg,alt_m,sigma_n_m,sigma_e_m,"
                    "sigma_d_m\n1,35,139,50,1,-1,2\n")  # fmt: skip
    with pytest.raises(ValueError, match=r"column sigma_e_m is -1 at line 3: expected a sigma > 0"):
        aids.read_gnss_csv(path)
    # Saved by a Windows tool: a byte-order mark before its first line, CRLF line ends.
    text = "# lever_b_m = [0, 0, -0.9]; corr_time_s = 60\nt_s,lat_deg,lon_deg,alt_m,sigma_n_m,"
    text += "sigma_e_m,sigma_d_m\n1,35,139,50,1,1.5,2\n"
    path.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    fx = aids.read_gnss_csv(path)
    assert fx.lever_b == (0.0, 0.0, -0.9) and np.allclose(fx.sigma, [[1.0, 1.5, 2.0]])
    path.write_bytes(text.replace("139", "139\xb0").encode("latin-1"))
    with pytest.raises(ValueError, match=r"gnss.csv: byte 0xb0 at line 3 is not UTF-8"):
        aids.read_gnss_csv(path)


def test_a_gnss_log_names_its_correlated_error_and_the_schedule_takes_it(tmp_path):
    rows = "t_s,lat_deg,lon_deg,alt_m,sigma_n_m,sigma_e_m,sigma_d_m\n1.0,35,139,50,1,1,2\n"
    path = tmp_path / "gnss.csv"
    path.write_text("# lever_b_m = [0, 0, -0.9]\n" + rows)  # an older log: independent fixes
    old = aids.read_gnss_csv(path)
    assert old.corr_sigma_m == (0.0, 0.0, 0.0) and old.corr_time_s == 0.0
    for bad in ("corr_sigma_ned_m = [1, -1, 2]; corr_time_s = 60", "corr_time_s = -5"):
        path.write_text(f"# lever_b_m = [0, 0, -0.9]; {bad}\n" + rows)
        with pytest.raises(ValueError, match="corr_time_s = .*expected 3 numbers >= 0"):
            aids.read_gnss_csv(path)
    n = 100
    t = np.arange(1, n + 1) * DT
    gyro, accel = _true_samples(n)
    fx = aids.GnssData(t[19::20], np.tile([LAT, LON, ALT], (5, 1)), (1.2, 1.2, 2.5),
                       corr_sigma_m=(1.0, 1.0, 2.0), corr_time_s=60.0)  # fmt: skip
    s, _ = aids.build_schedule("gnss", t, gyro, accel, MODEL, gnss=fx)
    assert np.array_equal(s.gnss_corr, [1.0, 1.0, 2.0, 60.0]) and s.gnss_flag.sum() == 5
    with pytest.raises(ValueError, match=r"t = 1\.000 s has sigma \[1\.2, 1\.2, 1\.5\] m, below"):
        aids.build_schedule(
            "gnss", t, gyro, accel, MODEL, gnss=dataclasses.replace(fx, sigma=(1.2, 1.2, 1.5))
        )
    s, _ = aids.build_schedule(
        "gnss", t, gyro, accel, MODEL, gnss=dataclasses.replace(fx, corr_time_s=0.0)
    )
    assert not s.gnss_corr.any()


def test_levelled_initial_covariance_ties_tilt_to_the_accelerometer_bias():
    sig = aids.initial_sigmas(MODEL, np.radians([0.3, 0.3, 3.0]), calibrated_s=15.0)
    P = sig.covariance(YAW0, levelled=True)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    C = attitude.dcm_from_euler(0.0, 0.0, YAW0)
    g = earth.G0
    # The levelled tilt cancels the horizontal bias in the velocity error rate: what is left
    # is the tilt's own share, g^2 (sigma_tilt^2 - (sigma_ba / g)^2).
    sb = np.hypot(MODEL.accel_bias_turn_on_m_s2[0], MODEL.accel_bias_drift_m_s2[0])
    for row, sign in ((0, 1.0), (1, -1.0)):
        a = np.zeros(15)
        a[9:12] = C[row]
        a[7 - row] = sign * g
        assert a @ P @ a == pytest.approx(g**2 * np.radians(0.3) ** 2 - sb**2, rel=1e-6)
    assert np.sqrt(P[14, 14]) < MODEL.gyro_bias_drift_rad_s[2]  # calibrated gyro bias


@pytest.mark.parametrize("roll, pitch", [(0.0, 0.0), (0.05, -0.03)])
def test_levelled_initial_covariance_is_that_of_levelling_and_calibrating(roll, pitch):
    """A Monte Carlo of the static start itself is the oracle for P0's tilt and bias blocks.

    Draws of the accelerometer bias; the window's mean specific force gives roll and pitch
    (``ins.align.level``); the calibration takes the rest of the mean, less gravity as that
    attitude projects it, as the bias (``ins.calibrate.calibrate_static``: along the
    estimated vertical). The tilt error and the bias left over are linear in the draw, and
    their sample covariance must be ``InitialSigmas.covariance(levelled=True)``'s at the
    estimated attitude. On a tilted IMU (3 and 1.7 deg) the bias left along the body z
    axis is the horizontal biases times the tilt, which a covariance built for a level IMU
    (the calibrated z sigma on the body z axis) does not hold.
    """
    from ins.align import level

    rng = np.random.default_rng(20261224)
    # sb small enough that the levelling's second order (sb^2 / g on the body z bias left)
    # stays below the 1 % floor of the comparison; the tilt's first order (0.05 sb) above it
    g, yaw, sb, n = earth.G0, 0.7, 0.01, 20000
    C_true = attitude.dcm_from_euler(roll, pitch, yaw)
    f_true = C_true.T @ np.array([0.0, 0.0, -g])
    psi, left = np.empty((n, 3)), np.empty((n, 3))
    for k, b in enumerate(sb * rng.standard_normal((n, 3))):
        r, p = level(f_true + b)
        C = attitude.dcm_from_euler(r, p, yaw)
        left[k] = b - (f_true + b - C.T @ np.array([0.0, 0.0, -g]))  # bias less calibration
        E = np.eye(3) - C @ C_true.T  # C = (I - [psi x]) C_true
        psi[k] = [E[2, 1], E[0, 2], E[1, 0]]
    x = np.hstack([psi[:, :2], left])
    sample = x.T @ x / n
    # the calibrated vertical sigma of a noise-free window: 0 (floored here, as by
    # initial_sigmas' 1 % of the drift)
    sig = es.InitialSigmas(0.01, 0.01, (sb / g, sb / g, 0.01), (sb, sb, 1e-6), 1e-3)
    P = sig.covariance(yaw, levelled=True, g=g, roll_pitch=(roll, pitch))
    idx = [6, 7, 9, 10, 11]
    model = P[np.ix_(idx, idx)]
    # Monte Carlo error of a covariance over 20000 draws: 1.4 %; each variable's scale
    # floored at 1 % of its size (the tilt's 1e-10 rad^2 floor, the second order)
    d = np.diag(sample) + (0.01 * sb * np.array([1 / g, 1 / g, 1, 1, 1])) ** 2
    assert np.max(np.abs(model - sample) / np.sqrt(np.outer(d, d))) < 0.05
    if roll or pitch:  # the body z bias left is the tilt's share of the horizontal ones
        assert np.sqrt(sample[4, 4]) > 0.02 * sb
        assert model[4, 4] == pytest.approx(sample[4, 4], rel=0.05)


def test_drift_since_the_window_mean_matches_gauss_markov_paths():
    """The bias a static window measures is its mean; navigation starts at the window's end.

    Exact discrete first-order Gauss-Markov paths (stationary start, seeded), against the
    closed form for a short and a long window, and its short-window limit ``q T / 3``.
    """
    rng = np.random.default_rng(20261220)
    sigma, tau, dt, n_paths = 2.0, 30.0, 0.05, 4000
    for T in (3.0, 60.0):
        n = int(round(T / dt)) + 1
        phi = np.exp(-dt / tau)
        b = np.empty((n_paths, n))
        b[:, 0] = sigma * rng.standard_normal(n_paths)
        w = sigma * np.sqrt(1 - phi**2) * rng.standard_normal((n_paths, n - 1))
        for k in range(1, n):
            b[:, k] = phi * b[:, k - 1] + w[:, k - 1]
        # the window mean of the continuous path, by the trapezoid over the samples
        mean = (b[:, 1:] + b[:, :-1]).sum(axis=1) * dt / 2 / T
        d = b[:, -1] - mean
        want = float(aids.drift_since_window_mean(sigma, tau, T))
        # the sample variance of n_paths normal draws: chi-square with n_paths - 1 dof
        lo, hi = chi2.ppf([0.0005, 0.9995], n_paths - 1) / (n_paths - 1)
        assert lo * want < d.var(ddof=1) < hi * want
    x = 1e-4  # short window: the random walk's q T / 3 with q = 2 sigma^2 / tau
    assert aids.drift_since_window_mean(1.0, 1.0, x) == pytest.approx(2 * x / 3, rel=1e-3)
    assert aids.drift_since_window_mean(1.0, 1.0, 1e-3) == pytest.approx(
        aids.drift_since_window_mean(1.0, 1.0, 1.0000001e-3), rel=1e-6
    )  # the series and the closed form meet


def test_a_calibrated_bias_keeps_its_drift_over_the_window():
    T = 15.0
    sig = aids.initial_sigmas(MODEL, np.radians([0.3, 0.3, 3.0]), calibrated_s=T)
    g = np.asarray(MODEL.gyro_bias_drift_rad_s)
    walk = aids.drift_since_window_mean(g, np.asarray(MODEL.gyro_bias_corr_time_s), T)
    white = np.asarray(MODEL.gyro_noise_density_rad_s_rthz) ** 2 / T
    assert np.allclose(np.asarray(sig.gyro_bias_rad_s) ** 2, white + walk, rtol=1e-12)
    assert np.all(walk > 0)
    a = aids.initial_sigmas(MODEL, np.radians([0.3, 0.3, 3.0]), calibrated_s=T).accel_bias_m_s2
    az = MODEL.accel_noise_density_m_s2_rthz[2] ** 2 / T + aids.drift_since_window_mean(
        MODEL.accel_bias_drift_m_s2[2], MODEL.accel_bias_corr_time_s[2], T
    )
    assert a[2] ** 2 == pytest.approx(float(az), rel=1e-12)


def test_schedule_carries_the_consider_and_noise_terms(drive):
    t, gyro, accel, truth, still = drive
    odo = aids.OdometerData(t=t, speed=np.ones(t.size), sigma=0.01, scale_sigma=0.004)
    cfg = aids.AidConfig(nhc_slip_s=-0.01)
    s, _ = aids.build_schedule(
        "zupt+nhc+odo", t, gyro, accel, MODEL, standstill=still, odometer=odo, config=cfg
    )
    assert s.odo_scale[0] == 0.004 and s.nhc_slip[0] == -0.01
    # Without a per-sample sigma in the model the gyro sample noise is N / sqrt(dt) ...
    n_rt = np.asarray(MODEL.gyro_noise_density_rad_s_rthz) / np.sqrt(DT)
    assert np.allclose(s.gyro_sigma, n_rt)
    assert np.allclose(s.zaru_sigma, np.hypot(n_rt, cfg.zaru_extra_rad_s))
    # ... and the model's when it has one (a low-passed point sample).
    m2 = dataclasses.replace(MODEL, gyro_sample_sigma_rad_s=(1e-3, 2e-3, 3e-3))
    assert np.allclose(aids.gyro_sample_sigma(m2, DT), [1e-3, 2e-3, 3e-3])
    m3 = dataclasses.replace(m2, accel_sample_sigma_m_s2=(0.0, 5e-3, 0.0))
    g, a = m3.sample_sigmas(DT)
    assert g == (1e-3, 2e-3, 3e-3)
    assert np.allclose(a, [MODEL.accel_noise_density_m_s2_rthz[0] / np.sqrt(DT), 5e-3,
                           MODEL.accel_noise_density_m_s2_rthz[2] / np.sqrt(DT)])  # fmt: skip


# --- stops in the corners: the heading stays consistent (the heading-frame reset) -----------

CORNER_K = 1.0 / 6.0  # 1/m: the bench course's 6 m corner radius
CORNER_LEVER = np.array([-1.0, 0.0, 0.5])  # IMU to the rear contact, as on the bench car
CORNER_SF = 0.01  # gyro scale-factor error, 1 sigma (the paper profile's)
CORNER_EASE_S = 3.0  # s: the curvature eases in and out (a yaw acceleration below 0.3 rad/s^2)


def _corner_segments():
    """(t0, t1, v0, v1, turning): start, then 4 corners of decelerate-turn, stop, turn out."""
    seg = [(20.0, 24.0, 0.0, 3.0, False)]
    tc = 24.0
    for _ in range(4):
        seg += [(tc, tc + 8, 3.0, 3.0, False), (tc + 8, tc + 12, 3.0, 0.0, True),
                (tc + 15, tc + 19, 0.0, 3.0, True)]  # fmt: skip
        tc += 19
    seg += [(tc, tc + 8, 3.0, 3.0, False), (tc + 8, tc + 12, 3.0, 0.0, False)]
    return seg, tc + 22


def _corner_profile(t):
    """Speed u, its rate and yaw rate of a car that stops in the middle of every corner.

    The curvature eases in over the first second of a corner's braking half and out over
    the last second of its accelerating half, so the yaw rate is smooth.
    """
    u, du, kappa = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    for a, b, v0, v1, turning in _corner_segments()[0]:
        inside = (t >= a) & (t < b)
        s, ds = _smoothstep((t - a) / (b - a))
        u = np.where(inside, v0 + (v1 - v0) * s, u)
        du = np.where(inside, (v1 - v0) * ds / (b - a), du)
        if turning:
            ease = _smoothstep((t - a if v1 == 0 else b - t) / CORNER_EASE_S)[0]
            kappa = np.where(inside, CORNER_K * ease, kappa)
    return u, du, -kappa * u


def _corner_drive():
    """The corner-stop drive: samples n, stamps t, true interval means, truth, standstills."""
    n = int(_corner_segments()[1] / DT)
    t = np.arange(1, n + 1) * DT
    gyro_true, accel_true = _true_samples(n, _corner_profile)
    q0 = attitude.quat_from_euler(0.0, 0.0, YAW0)
    truth = sd.integrate(t, gyro_true, accel_true, LAT, LON, ALT, [0, 0, 0], q0, t0=0.0,
                         vertical="free")  # fmt: skip
    return n, t, gyro_true, accel_true, truth, _corner_profile(t)[0] == 0


def _corner_runs(
    body_aids=True, estimate=(), seeds=range(12), lever_rate="true", noisy=True, aid_truth=None,
    nhc=True, odo_scale=0.0, odo_sigma=None,
):
    """Seeded runs of the corner-stop drive; ``body_aids=False``: ZUPT and ZARU only.

    ``estimate``: consider indices the filter estimates (ErrorStateFilter); each run is
    ``(out, err)``, with ``estimate`` also the true gyro scale errors (3,).
    ``lever_rate``: the rate in the NHC truth's lever term ``omega x l``: ``"true"`` the true
    rate at the stamp (what a car does), ``"filter"`` the filter's own prediction of it from
    the interval means, ``1.5 w_k - 0.5 w_(k-1)`` (then the NHC is model-matched too).
    ``noisy=False``: no sensor, measurement or initial errors and no scale errors (the
    filter's model is unchanged). ``aid_truth``: the aid-model parameters of the truth,
    ``{"nhc_x": m, "nhc_slip": s, "odo_y": m, "odo_turn": s}`` (the filter assumes zero),
    and ``aid_sigma`` their priors for the estimated ones (``estimate`` indices 19-22).
    ``nhc=False``: no NHC. ``odo_scale``: 1-sigma relative scale error of the odometer,
    drawn per run into its truth and considered by the filter; ``odo_sigma`` its white
    noise (m/s; default SIG's).
    """
    n, t, gyro_true, accel_true, truth, still = _corner_drive()
    model = dataclasses.replace(MODEL, gyro_scale_factor_ppm=(CORNER_SF * 1e6,) * 3)
    noise = es.FilterNoise.from_error_model(model)
    sig = dict(SIG, nhc=0.003)  # a tight constraint: what exposes false heading information
    if odo_sigma is not None:
        sig["odo"] = odo_sigma
    runs = []
    for seed in seeds:
        rng = np.random.default_rng(100 + seed)
        P0 = SIG0.covariance(YAW0)
        k = 1.0 if noisy else 0.0
        b_a = k * rng.normal(0, np.sqrt(np.diag(P0)[9:12]))
        b_g = k * rng.normal(0, np.sqrt(np.diag(P0)[12:15]))
        scale = 1.0 + k * rng.normal(0, CORNER_SF, 3)
        gyro = gyro_true * scale + b_g + k * rng.normal(0, 1, (n, 3)) * np.sqrt(noise.q_g / DT)
        accel = accel_true + b_a + k * rng.normal(0, 1, (n, 3)) * np.sqrt(noise.q_a / DT)
        msig = sig if noisy else {key: 0.0 * v for key, v in sig.items()}
        if lever_rate == "true":
            meas = _measurements(truth, gyro_true, still, rng, msig, _corner_profile, CORNER_LEVER)
        else:
            meas = _measurements(truth, gyro_true, still, rng, msig, _corner_profile)
            w_end = np.vstack([gyro_true[:1], 1.5 * gyro_true[1:] - 0.5 * gyro_true[:-1]])
            meas["nhc"] = meas["nhc"] + np.cross(w_end, CORNER_LEVER)[:, 1:]
        if aid_truth:
            _add_aid_truth(meas, truth, gyro_true, aid_truth)
        if odo_scale:
            # the wheels' radius error scales the speed, not the noise
            c_odo = k * rng.normal(0, odo_scale)
            meas["odo"] = meas["odo"] + c_odo * (meas["odo"] - meas["odo_noise"])
        dx0 = k * np.r_[rng.multivariate_normal(np.zeros(9), P0[:9, :9]), np.zeros(6)]
        x0, _ = es.corrected(truth.states[0], np.zeros(6), -dx0)
        sch = _schedule(still, meas, n, sig)
        sch.gnss_flag[:] = False
        sch.nhc_lever = CORNER_LEVER
        if aid_truth:
            sch.nhc_param_sigma = np.array(aid_truth["aid_sigma"][:2])
            sch.odo_param_sigma = np.array(aid_truth["aid_sigma"][2:])
        sch.odo_scale = np.array([odo_scale])
        if not body_aids:
            sch.nhc_flag[:] = False
            sch.odo_flag[:] = False
        if not nhc:
            sch.nhc_flag[:] = False
        out = es.ErrorStateFilter(x0, P0, noise, t0=0.0, vertical="free", estimate=estimate).run(
            t, gyro, accel, sch, record_cov=True
        )
        # The gyro bias is a slow Gauss-Markov drift in the model; here a constant: its
        # truth stays b_g (the NEES below covers position, velocity and attitude only).
        err = es.error_between(out.x, out.bias, truth.states[1:], np.tile(np.r_[b_a, b_g], (n, 1)))
        runs.append((out, err, scale - 1.0) if estimate else (out, err))
    return runs


def _add_aid_truth(meas, truth, gyro_true, p):
    """Move the NHC and odometer truth by the aid-model parameters ``p`` (see _corner_runs).

    Each term takes the filter's own rate model: the lever terms the extrapolated interval
    means, the slip and turn terms the sample itself.
    """
    w = np.vstack([gyro_true[:1], 1.5 * gyro_true[1:] - 0.5 * gyro_true[:-1]])
    wz = gyro_true[:, 2]
    C = attitude.dcm_from_quat(truth.q_nb[1:])
    vx = np.einsum("kji,kj->ki", C, truth.v_n[1:])[:, 0]
    # the NHC point p["nhc_x"] further forward: + w x (dx, 0, 0) = (0, w_z dx, -w_y dx)
    meas["nhc"] = meas["nhc"] + np.column_stack([w[:, 2], -w[:, 1]]) * p["nhc_x"]
    # the NHC says the point's constraint velocity; the truth's point slips p["nhc_slip"]
    # w_z v_x beyond the filter's model, so the constraint it should say is that less
    meas["nhc"][:, 0] -= p["nhc_slip"] * wz * vx
    # the odometer point p["odo_y"] further right: + (w x (0, dy, 0))_x = -w_z dy
    meas["odo"] = meas["odo"] - w[:, 2] * p["odo_y"] + p["odo_turn"] * wz * vx


@pytest.fixture(scope="module")
def corner_mc():
    return _corner_runs()


@pytest.fixture(scope="module")
def corner_zupt_only():
    return _corner_runs(body_aids=False)


@pytest.mark.parametrize("block", [slice(0, 3), slice(3, 6), slice(6, 9), slice(8, 9)],
                         ids=["pos", "vel", "att", "yaw"])  # fmt: skip
def test_stops_in_the_corners_keep_the_nees_in_the_chi_square_band(corner_mc, block):
    # Measured: mean NEES 3.7 / 2.9 / 2.9 / 0.6 (pos, vel, att, yaw), in band 1.00, 0.94,
    # 1.00, 1.00. Without the heading-frame reset (errorstate.reset_frame): 6.7 / 5.4 / 5.9
    # / 3.4, in band 0.31-0.50. With the lever-arm consider columns built from the lever
    # term's own rate (consider.lever_consider_columns): 7.6 / 4.6 / 5.2 / 1.6.
    frac, mean = _nees_band_fraction(corner_mc, block)
    assert frac >= 0.9, (frac, mean)


ZUPT_ONLY_POSITION = pytest.mark.xfail(
    strict=True,
    reason="the velocity rows of the heading-frame reset at the stops (see the test)",
)


@pytest.mark.parametrize(
    "block",
    [pytest.param(slice(0, 3), marks=ZUPT_ONLY_POSITION), slice(3, 6), slice(6, 9), slice(8, 9)],
    ids=["pos", "vel", "att", "yaw"],
)
def test_stops_in_the_corners_with_zupt_alone_keep_the_nees_in_the_chi_square_band(
    corner_zupt_only, block
):
    # The same drive with ZUPT and ZARU only. Measured: mean NEES 5.06 / 2.64 / 2.90 / 0.78
    # (pos, vel, att, yaw), in band 0.60, 0.96, 1.00, 1.00. Without the velocity rows of
    # consider.reset_frame at the standstill updates the position passes (3.50, in band
    # 1.00; median final error 2.59 m against 2.72 m). The reset's velocity rows assume the
    # heading enters the velocity error as psi x v^, as it does when the NHC or the
    # odometer holds the velocity to the body axes (the same drive with the NHC and no
    # odometer needs them: position NEES 4.28 without, 3.78 with). Unaided between stops,
    # the heading enters as the integral of f x psi. On the bench, though, dropping them
    # takes ZUPT alone from 1.62 to 3.41 m median final error on triangle-3-stops (seeds
    # 1-30; position NEES in band 0.39 -> 0.85): not understood yet, so not changed. The
    # gap needs the bench's gyro scale factor (with it and the misalignment off: 1.45 against
    # 1.60 m), but a 3 % scale factor here does not reproduce it (the reset still costs:
    # 5.34 against 3.97 m).
    frac, mean = _nees_band_fraction(corner_zupt_only, block)
    assert frac >= 0.9, (frac, mean)


@pytest.mark.parametrize("body_aids", [True, False], ids=["all", "zupt"])
def test_an_estimated_gyro_z_scale_factor_is_learnt_in_the_corners(body_aids):
    # The corner-stop drive (gyro scale errors 1 % per axis) with the filter estimating the
    # z one (consider index 3) instead of only considering it. With the NHC and the
    # odometer the turns teach it: the sigma ends below half the 1 % prior and the error
    # below half the scale errors drawn (measured: sigma 0.34 %, error rms 0.52 % against
    # 1.18 %). The stops alone hardly do (sigma 0.89-0.93 %), and there the estimate's
    # error over its sigma is a standard normal over the 12 seeds (sum of squares 22.9).
    runs = _corner_runs(body_aids, estimate=(3,))
    err = np.array([out.c_hat[3] - s[2] for out, _, s in runs])
    true = np.array([s[2] for _, _, s in runs])
    sig = np.array([out.c_sigma[3] for out, _, _ in runs])
    assert all(np.count_nonzero(out.c_hat) == 1 for out, _, _ in runs)  # only it moves
    if body_aids:
        assert np.all(sig < 0.5 * CORNER_SF), sig
        assert np.sqrt(np.mean(err**2)) < 0.5 * np.sqrt(np.mean(true**2)), (err, true)
    else:
        assert np.all(sig < CORNER_SF), sig
        z = err / sig
        assert chi2.ppf(0.005, z.size) < np.sum(z**2) < chi2.ppf(0.995, z.size), (z, sig)
    frac, mean = _nees_band_fraction([r[:2] for r in runs], slice(6, 9))
    assert frac >= 0.9, (frac, mean)


def _gz_z(runs):
    """The estimated gyro z scale factor's error over its sigma, per run."""
    return np.array([(out.c_hat[3] - s[2]) / out.c_sigma[3] for out, _, s in runs])


@pytest.mark.xfail(strict=True, reason="a tight NHC biases the estimated scale factor (test)")
def test_the_nhc_leaves_the_estimated_gyro_z_scale_factor_unbiased():
    # 48 seeds of the corner-stop drive with the NHC and the odometer: the estimate's error
    # over its sigma should average zero (within 3 standard errors, 0.43). Measured: +0.63
    # (rms 1.32); with the stops alone +0.35 (rms 1.14). About half of it is the lever
    # term's rate: this NHC truth carries the true rate at the stamp, which the filter
    # predicts from the interval means (next two tests); with the NHC truth from the
    # filter's own rate model it is +0.30 (+0.18 with the NHC alone). Most of the rest is
    # the consider propagation's columns, built from the step's own rate and force, whose
    # noise the innovations carry too: from the sample two back, +0.25 here and -0.02 on
    # the matched drive, but that lag costs the bmi088 grade 0.38 m on triangle-3-stops
    # (ins.errorstate, "Consider propagation"), so it is not in the filter. With a 1 %
    # accelerometer scale factor in the filter's model as well (none in the data; an
    # experiment outside the suite, 48 seeds): +1.36, and +0.94 with the matched lever rate.
    # This is why the bench does not estimate scale factors by default
    # (results/findings.md, "Estimated scale factors").
    z = _gz_z(_corner_runs(True, estimate=(3,), seeds=range(48)))
    assert abs(z.mean()) < 3.0 / np.sqrt(z.size), (z.mean(), np.sqrt(np.mean(z**2)))


def test_a_lever_rate_residual_far_below_the_nhc_sigma_moves_the_estimated_scale_factor():
    # Noise-free samples of the corner-stop drive, no scale errors, the true initial state.
    # With the NHC truth from the filter's own lever-rate model the innovations are zero
    # and the gz estimate stays at zero. With the true rate at the stamp the extrapolation
    # 1.5 w_k - 0.5 w_(k-1) misses it by about -w'' dt^2 / 3, and at the 1 m lever arm that
    # leaves lateral innovations of 0.05 mm/s rms, 1/60 of the NHC sigma (3 mm/s); yet they
    # move the estimate by +0.11 %, a third of its sigma (0.34 %; measured). The NHC reads a
    # turn-shaped lateral residual as a scale-factor error: on the bench the analog chain
    # leaves about 1 mm/s of one (results/findings.md, "Ordering, zupt against zupt+nhc").
    (matched, _, s0), = _corner_runs(True, (3,), [0], lever_rate="filter", noisy=False)
    (true_rate, _, _), = _corner_runs(True, (3,), [0], lever_rate="true", noisy=False)
    assert not np.any(s0)
    assert abs(matched.c_hat[3]) < 1e-7, matched.c_hat[3]  # against 1.1e-3 below
    nhc = matched.upd_type == 2
    assert nhc.sum() > 1000 and np.nanmax(np.abs(matched.upd_y[nhc])) < 1e-6
    nhc = true_rate.upd_type == 2
    lateral_rms = np.sqrt(np.mean(true_rate.upd_y[nhc, 0] ** 2))
    assert lateral_rms < 0.05 * 0.003, lateral_rms
    assert true_rate.c_hat[3] / true_rate.c_sigma[3] > 0.2, true_rate.c_hat[3]


def test_with_the_filters_lever_rate_the_nhc_leaves_the_gz_estimate_unbiased():
    # The xfail above with the NHC truth's lever term from the filter's own rate model, so
    # that the drive matches the model: measured +0.30 (rms 1.20) with the NHC and the
    # odometer (+0.18 with the NHC alone), inside 3 standard errors.
    z = _gz_z(_corner_runs(True, estimate=(3,), seeds=range(48), lever_rate="filter"))
    assert abs(z.mean()) < 3.0 / np.sqrt(z.size), (z.mean(), np.sqrt(np.mean(z**2)))


def test_the_odometer_scale_consider_leaves_the_position_unbiased():
    # The corner drive with ZUPT and a noisy odometer (0.1 m/s) whose scale error, 3 %
    # 1 sigma, is drawn into the truth and considered by the filter (24 seeds). The
    # position error's mean over the seeds, north and east at a quarter, half, three
    # quarters and the end of the run, in standard errors: measured within 2.4. With the
    # scale's column built from the measured speed instead of the predicted one, whose
    # noise the innovation carries too (errors in variables), every update pushes the
    # state along the scale's cross-covariance: -8.6 north at half-time, +6.2 east at
    # the end (checked).
    runs = _corner_runs(seeds=range(24), nhc=False, odo_scale=0.03, odo_sigma=0.1)
    err = np.array([e[:, :2] for _, e in runs])
    n = err.shape[1]
    at = err[:, [n // 4, n // 2, 3 * n // 4, n - 1]]
    z = at.mean(axis=0) / (at.std(axis=0, ddof=1) / np.sqrt(len(runs)))
    assert np.abs(z).max() < 3.5, np.round(z, 2)


AID_TRUTH = {"nhc_x": 0.02, "nhc_slip": -0.004, "odo_y": 0.004, "odo_turn": 0.008,
             "aid_sigma": (0.03, 0.005, 0.01, 0.01)}  # fmt: skip


def test_the_aid_model_parameters_are_learnt_in_the_corners():
    # The corner drive with the NHC point 2 cm further forward than the filter assumes, a
    # slip coefficient 4 ms below its model, the odometer point 4 mm to the right and a turn
    # coefficient of 8 ms, all four estimated with gz from their priors (3 cm, 5 ms, 1 cm,
    # 10 ms). Measured, 12 seeds: errors over sigma within 2.8 (means -0.88 / +0.10 /
    # -0.78 / -0.50), sigmas 9.9 mm, 3.2 ms, 9.2 mm, 7.1 ms. The NHC point is learnt only
    # as far as the gz scale factor lets it: in the lever term they are one (s l_x + dx)
    # w_z. Noise-free the estimates end 0.8 mm, 1.2 ms, 5.1 mm and 4.8 ms off. With the NHC
    # slip column's sign flipped the noise-free slip estimate goes the wrong way (checked).
    from ins.aids import AID_PARAMS

    names = ("nhc_x", "nhc_slip", "odo_y", "odo_turn")
    idx = [AID_PARAMS[k] for k in names]
    true = np.array([AID_TRUTH[k] for k in names])
    prior = np.array(AID_TRUTH["aid_sigma"])
    runs = _corner_runs(True, estimate=(3, *idx), seeds=range(12), lever_rate="filter",
                        aid_truth=AID_TRUTH)  # fmt: skip
    for out, _, _ in runs:
        z = (out.c_hat[idx] - true) / out.c_sigma[idx]
        assert np.all(np.abs(z) < 3.0), (out.c_hat[idx], out.c_sigma[idx])
        assert np.all(out.c_sigma[idx] < prior), out.c_sigma[idx]
        assert out.c_sigma[idx[0]] < 0.5 * prior[0] and out.c_sigma[idx[1]] < 0.7 * prior[1]
    (clean, _, _), = _corner_runs(True, (3, *idx), [0], lever_rate="filter", noisy=False,
                                  aid_truth=AID_TRUTH)  # fmt: skip
    assert np.all(np.abs(clean.c_hat[idx] - true) < clean.c_sigma[idx]), clean.c_hat[idx]
    assert abs(clean.c_hat[idx[0]] - true[0]) < 0.1 * true[0]
    assert 0.5 * true[1] > clean.c_hat[idx[1]] > 1.5 * true[1]  # (negative)


def test_aid_model_parameters_off_leave_the_filter_as_it_was(drive):
    # Priors set but nothing estimated: the schedule carries zero priors and the run is
    # bit-identical to the default configuration's.
    t, gyro, accel, truth, still = drive
    odo = aids.OdometerData(t=t, speed=np.ones(t.size), sigma=0.01)
    base, _ = aids.build_schedule("zupt+nhc+odo", t, gyro, accel, MODEL, standstill=still,
                                  odometer=odo)  # fmt: skip
    cfg = aids.AidConfig(nhc_param_sigma=(0.05, 0.01), odo_param_sigma=(0.02, 0.02))
    s, _ = aids.build_schedule("zupt+nhc+odo", t, gyro, accel, MODEL, standstill=still,
                               odometer=odo, config=cfg)  # fmt: skip
    assert not np.any(s.nhc_param_sigma) and not np.any(s.odo_param_sigma)
    est = dataclasses.replace(cfg, estimate_aid_params="nhc_x+odo_turn")
    s2, _ = aids.build_schedule("zupt+nhc+odo", t, gyro, accel, MODEL, standstill=still,
                                odometer=odo, config=est)  # fmt: skip
    assert np.array_equal(s2.nhc_param_sigma, [0.05, 0.0])
    assert np.array_equal(s2.odo_param_sigma, [0.0, 0.02])
    no_prior = dataclasses.replace(est, nhc_param_sigma=(0.0, 0.01))
    with pytest.raises(ValueError, match="nhc_param_sigma"):
        aids.build_schedule("zupt+nhc", t, gyro, accel, MODEL, standstill=still, config=no_prior)
    with pytest.raises(ValueError, match="estimate_aid_params"):
        aids.parse_aid_params("nhc_x+nhc_z")


def test_the_consider_covariance_carries_the_error_each_parameter_causes():
    """Schmidt's contract: ``pxc Pcc^-1 c`` is the error that consider parameters ``c`` cause.

    The corner-stop drive with ZUPT, ZARU and the odometer at its lever arm, noiseless but
    for the gyro scale factors and misalignments, which the filter considers (1 % and 5
    mrad) and never estimates. The filter is linear in them to first order, with gains
    that do not depend on the data, so at every epoch its error must be ``pxc`` over ``Pcc``
    times the drawn parameters: through the propagation, the masked updates at the stops,
    the odometer's lever columns and the heading-frame reset. A missing or misplaced term
    breaks the match; a wrong sigma alone does not (``Pcc`` divides it out). Measured:
    slopes 1.006 / 1.001 / 0.992, residuals 0.7 / 0.5 / 0.8 %.

    With the NHC as well the match is looser, and measured so: slopes 1.15-1.26, residuals
    15-24 %. Two approximations, each measured by removing it: the lever columns take the
    rate of two samples back (ins.consider.lever_consider_columns; with the lever term's
    own rate the scale factors match to 0.5 %), and the velocity rows of the consider
    propagation miss the half step over which the attitude error grows within a step
    (``dv += dt/2 [f x] G_psi``; with it the misalignments match to 5 %). Neither moves
    the bench: with the half step, triangle-3-stops (seeds 1-30) ends at 1.203 m against
    1.222 m for zupt+nhc+odo, with every NEES and NIS within 0.01.
    """
    n, t, gyro_true, accel_true, truth, still = _corner_drive()
    model = dataclasses.replace(
        MODEL, gyro_scale_factor_ppm=(CORNER_SF * 1e6,) * 3, gyro_misalignment_rad=(5e-3,) * 3
    )
    noise = es.FilterNoise.from_error_model(model)
    zero = {key: 0.0 * v for key, v in SIG.items()}
    meas = _measurements(truth, gyro_true, still, np.random.default_rng(0), zero, _corner_profile)
    sch = _schedule(still, meas, n)
    sch.gnss_flag[:] = False
    sch.nhc_flag[:] = False
    pairs = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
    rng = np.random.default_rng(7)
    c = np.zeros(10)
    c[1:4] = rng.normal(0.0, CORNER_SF, 3)
    c[4:10] = rng.normal(0.0, 5e-3, 6)
    M = np.eye(3) + np.diag(c[1:4])
    for q, (i, j) in enumerate(pairs):
        M[i, j] = c[4 + q]
    runs = []
    for gyro in (gyro_true, gyro_true @ M.T):
        f = es.ErrorStateFilter(truth.states[0], SIG0.covariance(YAW0), noise, t0=0.0,
                                vertical="free")  # fmt: skip
        k, err, pred = 20, [], []
        for a in range(0, n, k):
            out = f.run(t[a : a + k], gyro[a : a + k], accel_true[a : a + k], sch.slice(a, a + k))
            x_true = truth.states[a + k]
            err.append(es.error_between(out.x[-1], out.bias[-1], x_true, np.zeros(6))[:9])
            pred.append(f.pxc[:9, 1:10] @ (c[1:10] / np.diag(f.Pcc)[1:10]))
        runs.append((np.array(err), np.array(pred)))
    (e0, _), (e1, p1) = runs
    assert np.abs(e0).max() < 1e-3  # without the parameters: next to no error
    moving = ~still[np.arange(k - 1, n, k)]
    for sl, name in ((slice(0, 3), "position"), (slice(3, 6), "velocity"), (slice(6, 9), "att")):
        a, p = (e1 - e0)[moving, sl].ravel(), p1[moving, sl].ravel()
        assert np.sqrt(np.mean(a**2)) > 100 * np.abs(e0[:, sl]).max(), name  # a real effect
        slope = (p @ a) / (p @ p)
        resid = np.sqrt(np.mean((a - p) ** 2) / np.mean(a**2))
        assert abs(slope - 1.0) < 0.03 and resid < 0.03, (name, slope, resid)


def _misheaded_runs(drive, n_seeds, heading, variants, yaw_sigma=0.2, record_cov=False):
    """Filter outputs per seed on the drive with a heading error that nothing observes.

    Perfect IMU, NHC and odometer (3 mm/s), no GNSS, the heading's prior sigma
    ``yaw_sigma``. Seed s draws its measurement noise from ``default_rng(300 + s)``, then
    its heading error ``heading(s, rng)``. ``variants`` maps a key of each run's dict to
    ``(second_order, report)``: the second order's name (``ins.aids.SECOND_ORDER``) and
    the filter's ``report_second_order``.
    """
    t, gyro, accel, truth, still = drive
    noise = es.FilterNoise.from_error_model(MODEL)
    sig = dict(SIG, nhc=0.003, odo=0.003)
    P0 = SIG0.covariance(YAW0)
    P0[8, 8] = yaw_sigma**2
    runs = []
    for seed in range(n_seeds):
        rng = np.random.default_rng(300 + seed)
        sch = _schedule(still, _measurements(truth, gyro, still, rng, sig), t.size, sig)
        sch.gnss_flag[:] = False
        dx0 = np.zeros(15)
        dx0[8] = heading(seed, rng)
        x0, _ = es.corrected(truth.states[0], np.zeros(6), -dx0)
        run = {}
        for key, (order, report) in variants.items():
            sch.second_order = aids.second_order_weights(order)
            flt = es.ErrorStateFilter(
                x0, P0, noise, t0=0.0, vertical="free", report_second_order=report
            )
            run[key] = flt.run(t, gyro, accel, sch, record_cov=record_cov)
        runs.append(run)
    return runs


def _quantile_headings(n_seeds, yaw_sigma=0.2):
    """Heading errors at the normal quantiles ``yaw_sigma * Phi^-1((s + 0.5) / n_seeds)``.

    Their fourth moment, which the along-track error's variance is, is then no draw.
    """
    from scipy.stats import norm

    return lambda seed, rng: yaw_sigma * norm.ppf((seed + 0.5) / n_seeds)


#: the second order's mean on, the arc in the reported covariance or not
_ARC = {True: ("mean", True), False: ("mean", False)}


def test_the_second_order_mean_centres_the_speed_along_a_misheaded_track(drive):
    # A heading error psi that nothing observes (perfect IMU, NHC and odometer, no GNSS):
    # the linear filter holds the odometer's speed along its own track, so its additive
    # velocity error there is v (1 - cos psi) > 0 on every seed, v sigma^2 / 2 on average.
    # With the second-order mean (ins.measurements.body_velocity_second_order) the estimate
    # is the mean of the true velocity, v (1 - sigma^2 / 2): centred over the seeds.
    t, truth = drive[0], drive[3]
    yaw_sigma = 0.2
    moving = (t > 30.0) & (t < 58.0)  # 4 m/s, after the first corner and through the second
    runs = _misheaded_runs(  # each seed's data and heading error, navigated both ways
        drive, 24, lambda seed, rng: rng.normal(0.0, yaw_sigma),
        {"off": ("off", True), "mean": ("mean", True)}, yaw_sigma,
    )  # fmt: skip
    along = {name: [] for name in ("off", "mean")}
    for run in runs:
        for name, errs in along.items():
            v_hat = run[name].x[moving, 3:5]
            track = v_hat / np.linalg.norm(v_hat, axis=1, keepdims=True)
            e = v_hat - truth.states[1:][moving, 3:5]
            errs.append(np.mean(np.sum(e * track, axis=1)))
    along = {name: np.array(errs) for name, errs in along.items()}
    expected = 0.5 * 4.0 * yaw_sigma**2  # 0.08 m/s
    assert np.all(along["off"] > 0.0)
    assert along["off"].mean() == pytest.approx(expected, rel=0.2)  # measured: 0.079
    assert abs(along["mean"].mean()) < 0.15 * expected, along["mean"].mean()  # 0.006


def test_the_reported_velocity_covariance_adds_the_second_order_and_nothing_else(drive):
    # The filter's own P (its gains) stays linear: the estimates are the same bit for bit,
    # and the reported covariance differs only in its velocity block, by the second
    # order's covariance of the reported attitude covariance and velocity.
    (run,) = _misheaded_runs(drive, 1, _quantile_headings(1), _ARC, record_cov=True)
    on, off = run[True], run[False]
    assert on.velocity_second_order and not off.velocity_second_order
    np.testing.assert_array_equal(on.x, off.x)
    np.testing.assert_array_equal(on.upd_nis, off.upd_nis)
    d = on.P - off.P
    d[:, 3:6, 3:6] = 0.0
    assert np.abs(d).max() == 0.0
    Q = np.array([ms.velocity_second_order_covariance(x[3:6], P[6:9, 6:9])
                  for x, P in zip(on.x, on.P, strict=True)])  # fmt: skip
    np.testing.assert_allclose(on.P[:, 3:6, 3:6], off.P[:, 3:6, 3:6] + Q, rtol=1e-12, atol=0)
    assert Q[:, 0, 0].max() > 10 * off.P[:, 3, 3].min()  # a real effect at 4 m/s, 0.2 rad
    np.testing.assert_allclose(on.sigma**2, np.diagonal(on.P, axis1=1, axis2=2), rtol=1e-12)
    # Nothing holds the body velocity without the NHC and the odometer: no second order.
    t, gyro, accel, truth, still = drive
    sch = _schedule(still, _measurements(truth, gyro, still, np.random.default_rng(1), SIG),
                    t.size, SIG)  # fmt: skip
    sch.nhc_flag[:] = sch.odo_flag[:] = sch.gnss_flag[:] = False
    sch.second_order = aids.second_order_weights("mean")
    noise = es.FilterNoise.from_error_model(MODEL)
    out = es.ErrorStateFilter(truth.states[0], SIG0.covariance(YAW0), noise, t0=0.0,
                              vertical="free").run(t, gyro, accel, sch)  # fmt: skip
    assert not out.velocity_second_order


def test_the_reported_covariance_holds_the_along_track_error_of_a_misheaded_car(drive):
    # With the second order's mean taken out the estimate is the mean of a velocity on an
    # arc, v (cos psi - E cos psi) along the estimated track: its variance, v^2 sigma^4 / 2,
    # is no part of the linear covariance, which the odometer holds to a few mm/s. Over
    # 32 quantiles of the heading error (0.2 rad, 4 m/s) the reported covariance holds the
    # along-track error (measured: 0.94 of it on average), the linear does not (5350).
    t = drive[0]
    moving = (t > 30.0) & (t < 58.0)
    ratio = {True: [], False: []}
    truth = drive[3]
    for run in _misheaded_runs(drive, 32, _quantile_headings(32), _ARC, record_cov=True):
        for r, out in run.items():
            v = out.x[moving, 3:6]
            a = v / np.linalg.norm(v, axis=1, keepdims=True)
            e = np.sum((v - truth.states[1:][moving, 3:6]) * a, axis=1)
            p = np.einsum("ki,kij,kj->k", a, out.P[moving, 3:6, 3:6], a)
            ratio[r].append(np.mean(e**2 / p))
    assert 0.7 < np.mean(ratio[True]) < 1.3, np.mean(ratio[True])
    assert np.mean(ratio[False]) > 100.0, np.mean(ratio[False])


def test_zero_runs_marks_zero_readings_amid_zero_readings():
    z = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, -0.2, 0.0]
    assert aids.zero_runs(z, 3).tolist() == [1, 0, 0, 0, 1, 0, 0, 0]
    assert aids.zero_runs(z, 1).tolist() == [x == 0.0 for x in z]
    assert not aids.zero_runs(z, 5).any()
    assert aids.zero_runs([0, 0, 0, 0, 0, 1], 5).tolist() == [1, 1, 1, 0, 0, 0]
    assert not aids.zero_runs(z, 0).any() and aids.zero_runs([], 3).shape == (0,)
    for bad in (2, -1, 1.5, True):
        with pytest.raises(ValueError, match=f"odo_zero_run = {bad!r}: expected 0 or an odd"):
            aids.zero_runs(z, bad)


def test_the_tick_model_chains_each_reading_to_the_applied_one_before_it():
    # A speed's rounding is shared with the reading before it only where that one is
    # applied too: readings left out (a zero amid zeros, a standstill's zeros) break the
    # chain, and the next takes a fresh rounding.
    n = 40
    t = np.arange(1, n + 1) * DT
    accel = np.tile([0.0, 0.0, -9.8], (n, 1)) + np.random.default_rng(0).normal(0, 1e-3, (n, 3))
    speed = np.full(n, 1.0)
    speed[10:15] = 0.0  # 11-13: zeros amid zeros, left out
    still = np.zeros(n, bool)
    still[25:30] = True
    speed[25:30] = 0.0  # zeros at a standstill, left out
    odo = aids.OdometerData(t, speed, np.full(n, 0.01), tick_sigma_m=4e-4)
    cfg = aids.AidConfig(odo_noise="ticks", odo_roll_sigma=(0.002, 0.001), odo_roll_tau_s=0.1)
    s, _ = aids.build_schedule("zupt+odo", t, np.zeros((n, 3)), accel, MODEL, standstill=still,
                               odometer=odo, config=cfg)  # fmt: skip
    applied = np.flatnonzero(s.odo_flag)
    assert not s.odo_flag[11:14].any() and not s.odo_flag[25:30].any()
    chained = s.odo_chain[applied] > 0
    assert chained.tolist() == [k - 1 in set(applied) for k in applied]
    assert not s.odo_chain[[0, 14, 30]].any() and s.odo_chain[[1, 10, 15, 31]].all()
    assert np.allclose(s.odo_dt[applied], DT) and s.odo_tick[0] == 4e-4
    assert s.odo_roll.tolist() == [0.002, 0.001, 0.1]
    white, _ = aids.build_schedule("zupt+odo", t, np.zeros((n, 3)), accel, MODEL, standstill=still,
                                   odometer=odo)  # fmt: skip
    assert white.odo_tick[0] == 0.0 and not white.odo_roll.any()
    with pytest.raises(ValueError, match="odo_noise = 'ticks': the odometer data has no tick"):
        aids.build_schedule("zupt+odo", t, np.zeros((n, 3)), accel, MODEL, standstill=still,
                            odometer=dataclasses.replace(odo, tick_sigma_m=0.0), config=cfg)
    with pytest.raises(ValueError, match="odo_noise = 'dots': expected one of white, ticks"):
        aids.build_schedule("zupt+odo", t, np.zeros((n, 3)), accel, MODEL, standstill=still,
                            odometer=odo, config=aids.AidConfig(odo_noise="dots"))


def test_latest_within_holds_each_event_for_its_hold_and_no_longer():
    t = np.arange(10.0)
    i, fresh = aids.latest_within(t, [2.0, 5.0], hold=2.0, tol=1e-9)
    assert i.tolist() == [0, 0, 0, 0, 0, 1, 1, 1, 1, 1]
    # before the first event: none; events hold 2 s (not 2 s itself); a gap: none
    assert fresh.tolist() == [False, False, True, True, False, True, True, False, False, False]
    _, at_once = aids.latest_within(t, [2.0 + 1e-12], hold=0.0, tol=1e-9)
    assert at_once.tolist() == [t_ == 2.0 for t_ in t]  # within tol after a time: at it


def test_a_vehicle_block_round_trips_through_json():
    """``imu.json``'s vehicle block: what a trial writes is the AidConfig read back."""
    import json

    from ins.aids import AidConfig, aid_config_from_vehicle, vehicle_block

    cfg = AidConfig(nhc_lever_b=(-1.2, 0.1, 0.4), zupt_sigma_m_s=2e-4, nhc_sigma_m_s=(0.01, 0.02),
                    second_order="arc", odo_noise="white", estimate_aid_params="nhc_x")  # fmt: skip
    back = aid_config_from_vehicle(json.loads(json.dumps(vehicle_block(cfg))))
    assert back == cfg
    assert aid_config_from_vehicle({}) == AidConfig()
    with pytest.raises(ValueError, match=r"^log: vehicle\.bogus: unknown; expected one of "):
        aid_config_from_vehicle({"bogus": 1}, "log: vehicle")
    with pytest.raises(ValueError, match=r"^vehicle: zupt_sigma_m_s = -1\.0"):
        aid_config_from_vehicle({"zupt_sigma_m_s": -1})
