"""The navigation pipeline on bench trials: the mechanization agrees with the bench's truth."""

import dataclasses

import numpy as np
import pytest

from bench import trial
from bench.config import ConfigError
from bench.scenario import load_scenario


@pytest.fixture(scope="module")
def ideal_smooth():
    s = load_scenario(
        "triangle-3",
        [
            "sensor.profile=ideal",
            "surface.roughness_m=0",
            "nav.align=truth",
            "nav.calibrate=none",
            "nav.vertical=free",
            "nav.aids=none",
            "nav.start_sigma_m=0",
        ],
    )
    return trial.run_trial(s, 1, None, figures=False)


def test_ideal_free_inertial_from_truth_reproduces_the_triangle(ideal_smooth):
    """Issue 4: ideal profile, triangle-3, zero roughness, free inertial from truth."""
    m = ideal_smooth.metrics
    assert m["distance_m"] > 250.0  # three laps were driven
    assert m["max_error_m"] <= 0.05
    for ax in ("roll", "pitch", "yaw"):
        assert m[f"{ax}_max_deg"] <= 0.01


def test_ideal_run_scores_the_whole_run(ideal_smooth):
    m = ideal_smooth.metrics
    truth = ideal_smooth.truth
    assert m["t_start_s"] == 0.0
    assert m["t_end_s"] == pytest.approx(truth.t[-1], abs=0.05)


def test_paper_profile_free_inertial_drifts_badly():
    """The paper's dynamic run 'drifted badly': free inertial with its sensors is hopeless."""
    r = trial.run_trial(load_scenario("triangle-3", ["nav.aids=none"]), 1, None, figures=False)
    m = r.metrics
    assert m["alignment"]["method"] == "known_heading"
    assert m["final_error_m"] > 10.0
    # And the alignment's predicted tilt sigma is consistent with the actual tilt error
    # at the start of navigation (within 4 sigma).
    k = int(round(m["t_nav_start_s"] / r.truth.dt))
    true_rpy = np.rad2deg(r.truth.rpy[k])
    a = m["alignment"]
    assert abs(a["roll_deg"] - true_rpy[0]) < 4 * a["sigma_roll_deg"]
    assert abs(a["pitch_deg"] - true_rpy[1]) < 4 * a["sigma_pitch_deg"]


def test_prefilter_option_navigates_like_the_calibration_it_refines():
    """With the pre-filter the bias estimate follows the calibrated curve: a similar result."""
    base = load_scenario("triangle-3-stops", ["nav.aids=zupt+nhc", "drive.laps=1"])
    bench = trial.run_bench(base, 4, progress=lambda f: None)
    plain = trial.score_run(bench, trial.navigate_bench(bench), "zupt+nhc")
    pf = load_scenario(
        "triangle-3-stops", ["nav.aids=zupt+nhc", "drive.laps=1", "nav.prefilter=true"]
    )
    run = trial.navigate_bench(
        trial.BenchRun(
            pf, 4, bench.truth, bench.samples, bench.profile, bench.error_model, bench.aux
        )
    )
    m = trial.score_run(bench, run, "zupt+nhc")
    assert m["final_error_m"] < 3.0 * plain["final_error_m"] + 0.5
    assert m["twodrms_m"] < 3.0 * plain["twodrms_m"] + 0.5


LAP = ["nav.aids=zupt+nhc+odo", "drive.laps=1"]


@pytest.fixture(scope="module")
def lap_bench():
    """One lap of triangle-3-stops, seed 2, navigated with zupt+nhc+odo."""
    return trial.run_bench(load_scenario("triangle-3-stops", LAP), 2, progress=lambda f: None)


@pytest.fixture(scope="module")
def lap_run(lap_bench):
    """The one-lap bench navigated with the scenario's defaults."""
    return trial.navigate_bench(lap_bench)


def _renavigated(bench, sets):
    """The bench's drive and samples navigated with the scenario of ``LAP + sets``."""
    sc = load_scenario("triangle-3-stops", [*LAP, *sets])
    aux = dict(bench.aux)
    aux["aid_config"] = trial.aiding_data(sc, bench.truth, 2, bench.profile)["aid_config"]
    b = trial.BenchRun(sc, 2, bench.truth, bench.samples, bench.profile, bench.error_model, aux)
    return b, trial.navigate_bench(b)


def _truth_speed(bench, t):
    """The truth's horizontal speed (m/s) at the times ``t``."""
    tr = bench.truth
    return np.interp(t, tr.t, np.hypot(tr.v_n[:, 0], tr.v_n[:, 1]))


def test_estimated_scale_factors_reach_the_metrics(lap_bench, lap_run):
    """nav.estimate_scale_factors: the estimate and its sigma land in metrics.json's dict."""
    from bench.sensors import chain as chain_mod

    bench = lap_bench
    plain = trial.score_run(bench, lap_run, "zupt+nhc+odo")
    assert "estimated_scale_factors" not in plain
    est_bench, run = _renavigated(bench, ["nav.estimate_scale_factors=gz"])
    assert est_bench.aux["aid_config"] == dataclasses.replace(
        bench.aux["aid_config"], estimate_scale_factors="gz"
    )
    est = est_bench.scenario
    m = trial.score_run(bench, run, "zupt+nhc+odo")
    gz = m["estimated_scale_factors"]["gz"]
    assert list(m["estimated_scale_factors"]) == ["gz"]
    true = chain_mod.chain_for(est.sensor, 2, bench.truth.dt).gyro.scale_error[2] * 1e6
    assert 0 < gz["sigma_ppm"] < 1e4  # below the profile's 1 % prior
    assert abs(gz["estimate_ppm"] - true) < 3 * gz["sigma_ppm"], (gz, true)


def test_the_scenarios_aid_sigmas_reach_the_filter(lap_bench, lap_run):
    """nav.zupt_sigma_m_s, nav.nhc_sigma_m_s, ...: the trial's AidConfig, and the innovations.

    The defaults are the bench's measured ones. A tighter NHC or ZUPT sigma is a smaller R:
    each update's predicted innovation variance ``S = H P H^T + R`` falls with it.
    """
    cfg = lap_bench.aux["aid_config"]
    nav = lap_bench.scenario.nav
    assert (cfg.zupt_sigma_m_s, cfg.zupt_interval_s) == (nav.zupt_sigma_m_s, nav.zupt_interval_s)
    assert (cfg.nhc_sigma_m_s, cfg.nhc_sigma_per_speed, cfg.nhc_interval_s) == (
        (0.007, 0.0055), (0.0, 0.006), 0.4
    )
    base = lap_bench, lap_run
    tight = _renavigated(lap_bench, ["nav.nhc_sigma_m_s=[0.001, 0.003]", "nav.zupt_sigma_m_s=1e-5"])
    assert tight[0].aux["aid_config"] == dataclasses.replace(
        cfg, nhc_sigma_m_s=(0.001, 0.003), zupt_sigma_m_s=1e-5
    )
    spaced = _renavigated(lap_bench, ["nav.nhc_interval_s=0.8", "nav.zupt_interval_s=0.8"])
    counts = []
    for (_, run), r_lateral in ((base, 0.007), (tight, 0.001)):
        inn = run.extras["result"].innovations
        nhc, zupt = inn.of("nhc"), inn.of("velocity")
        counts.append((nhc.t.size, zupt.t.size))
        assert np.all(nhc.sigma[nhc.nis >= 0, 0] >= r_lateral * (1 - 1e-9))  # S >= R
    tight_inn = tight[1].extras["result"].innovations
    base_inn = base[1].extras["result"].innovations
    assert np.median(tight_inn.of("nhc").sigma[:, 0]) < 0.007  # below the base run's R
    assert np.median(tight_inn.of("velocity").sigma) < np.median(base_inn.of("velocity").sigma)
    assert counts[0] == counts[1]
    inn = spaced[1].extras["result"].innovations
    n_nhc, n_zupt = inn.of("nhc").t.size, inn.of("velocity").t.size
    assert 0.4 * counts[0][0] < n_nhc < 0.6 * counts[0][0]
    assert 0.4 * counts[0][1] < n_zupt < 0.6 * counts[0][1]


def test_the_nhc_sigma_grows_in_quadrature_with_the_rocking_rate(lap_bench, lap_run):
    """nav.nhc_sigma_per_rate: each NHC row's R gains ``(c omega)^2``, roll lateral, pitch vertical.

    Up to the first NHC update the runs are the same, so its predicted innovation variance
    ``S = H P H^T + R`` differs by R alone: by ``(c omega_y)^2`` in the vertical row, four
    times that for twice ``c``, and not at all in the lateral row when only the vertical
    rate term is on.
    """
    assert lap_bench.aux["aid_config"].nhc_sigma_per_rate == (0.0, 0.0)  # off by default
    runs = [lap_run]
    for c in (1.1, 2.2):
        bench, run = _renavigated(lap_bench, [f"nav.nhc_sigma_per_rate=[0.0, {c}]"])
        assert bench.aux["aid_config"].nhc_sigma_per_rate == (0.0, c)
        runs.append(run)
    sigmas = [run.extras["result"].innovations.of("nhc").sigma[0, :2] for run in runs]
    (lat0, v0), (lat1, v1), (lat2, v2) = sigmas
    assert lat0 == lat1 == lat2
    d1, d2 = v1**2 - v0**2, v2**2 - v0**2
    assert d1 > 0.0 and d2 == pytest.approx(4.0 * d1, rel=1e-9)
    assert np.sqrt(d1) / 1.1 < 0.2  # a pitch rate, rad/s, of a car pulling away
    with pytest.raises(ConfigError, match="nav.nhc_sigma_per_rate"):
        load_scenario("triangle-3-stops", ["nav.nhc_sigma_per_rate=[0.0, -1.0]"])


def test_the_zupt_sigma_of_a_settling_car_decays_from_the_stops_start(lap_bench, lap_run):
    """nav.zupt_settle_sigma_m_s: a stop's ZUPTs gain ``(s1 exp(-age / tau))^2`` in R.

    On by default (the bench car's settling). Up to the first ZUPT of the first stop the
    runs with and without it are the same, so that update's predicted innovation variance
    ``S = H P H^T + R`` differs by the settling term alone, at the age the detector's
    standstill gives it (the log starts on the move; a standstill under way at its start:
    tests/test_aids.py).
    """
    cfg = lap_bench.aux["aid_config"]
    nav = lap_bench.scenario.nav
    s1, tau = nav.zupt_settle_sigma_m_s, nav.zupt_settle_tau_s
    assert (cfg.zupt_settle_sigma_m_s, cfg.zupt_settle_tau_s) == (s1, tau) == (1.5e-4, 0.55)
    bench, off = _renavigated(lap_bench, ["nav.zupt_settle_sigma_m_s=0"])
    assert bench.aux["aid_config"] == dataclasses.replace(cfg, zupt_settle_sigma_m_s=0.0)
    res0, res1 = off.extras["result"], lap_run.extras["result"]
    z0, z1 = res0.innovations.of("velocity"), res1.innovations.of("velocity")
    np.testing.assert_array_equal(z0.t, z1.t)  # the same ZUPTs
    t, still = res0.solution.t, res0.standstill
    began = np.flatnonzero(still[1:] & ~still[:-1]) + 1
    assert began.size >= 1, "the lap has a stop after its start"
    t_stop = t[began[0]]
    first = np.flatnonzero(z0.t >= t_stop - 1e-9)[0]
    assert first == 0  # the log starts on the move: this stop's is the first ZUPT
    age = z0.t[first] - t_stop
    assert 0.0 <= age < 1.0
    grown = z1.sigma[first] ** 2 - z0.sigma[first] ** 2
    np.testing.assert_allclose(grown, (s1 * np.exp(-age / tau)) ** 2, rtol=1e-9)
    with pytest.raises(ConfigError, match="nav.zupt_settle_tau_s"):
        load_scenario("triangle-3-stops", ["nav.zupt_settle_tau_s=0"])


def test_the_nhc_where_the_wheels_stand_takes_the_stopped_lateral_sigma(lap_bench, lap_run):
    """nav.nhc_stopped_sigma_m_s: where the odometer's zero runs say the wheels stand and the
    detector has not called a standstill, the NHC's lateral R is the stopped sigma's.

    Off by default (results/findings.md, "The NHC where the wheels stand"). The runs with
    and without it are the same up to the first such update, so there its lateral ``S = H P
    H^T + R`` differs by ``0.001^2 - 0.007^2`` (the moving sigma has no speed term
    laterally) and its vertical not at all; they come where the car stands, one within a
    stop's first second, before the detector's first ZUPT of that stop.
    """
    cfg = lap_bench.aux["aid_config"]
    assert cfg.nhc_stopped_sigma_m_s == lap_bench.scenario.nav.nhc_stopped_sigma_m_s == 0.0
    bench, on = _renavigated(lap_bench, ["nav.nhc_stopped_sigma_m_s=0.001"])
    assert bench.aux["aid_config"] == dataclasses.replace(cfg, nhc_stopped_sigma_m_s=0.001)
    n0, n1 = (r.extras["result"].innovations.of("nhc") for r in (lap_run, on))
    np.testing.assert_array_equal(n0.t, n1.t)  # the same updates, at the same samples
    differ = np.flatnonzero(n0.sigma[:, 0] != n1.sigma[:, 0])
    assert differ.size >= 1, "the lap has standing wheels off a detected standstill"
    k = differ[0]
    np.testing.assert_array_equal(n0.y[:k], n1.y[:k])  # identical up to it
    grown = n1.sigma[k, 0] ** 2 - n0.sigma[k, 0] ** 2
    np.testing.assert_allclose(grown, 0.001**2 - 0.007**2, rtol=1e-9)
    assert n1.sigma[k, 1] == n0.sigma[k, 1]
    # S >= R, so a lateral S below the moving 7 mm/s is a stopped update's. Those lie only
    # where the car stands: the log's start (the detector's window has ended the standstill
    # before the wheels turn) and each stop's first second, before its first ZUPT.
    stopped = n1.t[(n1.nis >= 0) & (n1.sigma[:, 0] < 0.007)]
    assert stopped.size >= 2 and stopped[0] >= n1.t[k]
    assert np.all(_truth_speed(lap_bench, stopped) < 0.05)
    zupts = on.extras["result"].innovations.of("velocity").t
    ahead = [zupts[zupts > tk][:1] - tk for tk in stopped]
    assert any(a.size and 0.0 < a[0] < 1.0 for a in ahead), "no stop's first second"
    with pytest.raises(ConfigError, match="nav.nhc_stopped_sigma_m_s"):
        load_scenario("triangle-3-stops", ["nav.nhc_stopped_sigma_m_s=-0.001"])


def test_a_shorter_detector_window_calls_each_stop_sooner_and_its_end_later(lap_bench, lap_run):
    """nav.detector_window_s: the centred window's half-width is how far inside each stop
    the detected standstill begins and ends; a 0.5 s window instead of 1 s moves both edges
    out by about 0.25 s, at every stop, and the schedule's ZUPTs follow."""
    cfg = lap_bench.aux["aid_config"]
    assert cfg.detector_window_s == lap_bench.scenario.nav.detector_window_s == 1.0
    bench, run = _renavigated(lap_bench, ["nav.detector_window_s=0.5"])
    assert bench.aux["aid_config"] == dataclasses.replace(cfg, detector_window_s=0.5)
    edges = []
    for r in (lap_run.extras["result"], run.extras["result"]):
        t, st = r.solution.t, r.standstill
        edges.append((t[np.flatnonzero(st[1:] & ~st[:-1]) + 1],
                      t[np.flatnonzero(~st[1:] & st[:-1]) + 1]))  # fmt: skip
    (b1, e1), (b05, e05) = edges
    assert b1.size == b05.size >= 3 and e1.size == e05.size
    assert np.all((b1 - b05 > 0.1) & (b1 - b05 < 0.4)), b1 - b05
    assert np.all((e05 - e1 > 0.1) & (e05 - e1 < 0.4)), e05 - e1
    z1 = lap_run.extras["result"].innovations.of("velocity")
    z05 = run.extras["result"].innovations.of("velocity")
    assert z05.t[0] < z1.t[0] and z05.t.size > z1.t.size
    with pytest.raises(ConfigError, match="nav.detector_window_s"):
        load_scenario("triangle-3-stops", ["nav.detector_window_s=0"])


def test_estimated_aid_params_reach_the_metrics(lap_bench):
    """nav.estimate_aid_params: the NHC point's estimate, in metres, and its sigma in metrics."""
    sets = ["nav.aids=zupt+nhc", "nav.estimate_aid_params=nhc_x+nhc_slip"]
    bench, run = _renavigated(lap_bench, sets)
    assert bench.aux["aid_config"].estimate_aid_params == "nhc_x+nhc_slip"
    m = trial.score_run(bench, run, "zupt+nhc")
    p = m["estimated_aid_params"]
    assert list(p) == ["nhc_x", "nhc_slip"]
    prior = bench.aux["aid_config"].nhc_param_sigma
    assert 0 < p["nhc_x"]["sigma_m"] < prior[0] and 0 < p["nhc_slip"]["sigma_s"] < prior[1]
    assert abs(p["nhc_x"]["estimate_m"]) < 3 * prior[0]
    assert "estimated_scale_factors" not in m


def test_the_gnss_slow_error_estimate_reaches_the_metrics():
    """A GNSS log that names its slow error: its estimate and sigma at the end, in metrics."""
    sc = load_scenario("triangle-3-stops", ["drive.laps=1"])
    bench = trial.run_bench(sc, 2, progress=lambda f: None)
    m = trial.score_run(bench, trial.navigate_bench(bench, "zupt+gnss"), "zupt+gnss")
    g = m["estimated_gnss_error"]
    prior = np.asarray(sc.gnss.sigma_corr_m)
    assert np.all(np.asarray(g["sigma_ned_m"]) > 0.0) and np.all(g["sigma_ned_m"] < prior)
    assert np.all(np.abs(g["estimate_ned_m"]) < 3 * prior)
    white = dataclasses.replace(bench.aux["gnss"], corr_time_s=0.0)
    bench = dataclasses.replace(bench, aux={**bench.aux, "gnss": white})
    m = trial.score_run(bench, trial.navigate_bench(bench, "zupt+gnss"), "zupt+gnss")
    assert "estimated_gnss_error" not in m


def test_one_drive_navigates_with_the_mark_whatever_aids_its_scenario_names():
    """insbench mc navigates every aid set on one drive: the mark's passes come with it."""
    sc = load_scenario("triangle-3-stops", ["drive.laps=1"])  # nav.aids = "paper"
    bench = trial.run_bench(sc, 2, progress=lambda f: None)
    run = trial.navigate_bench(bench, "zupt+mark")
    m = trial.score_run(bench, run, "zupt+mark")
    passes = bench.aux["mark"].t
    # one lap: the car leaves the mark as the navigation starts and ends on it
    assert passes.size == 2 and passes[0] == run.t_start and passes[1] == bench.truth.t[-1]
    assert m["updates"]["mark"]["count"] == 1 and m["updates"]["mark"]["rejected"] == 0


def _small_model():
    """A quiet IMU error model for the synthetic logs at rest below."""
    from ins.imu_model import ImuErrorModel

    return ImuErrorModel(
        gyro_noise_density_rad_s_rthz=(5e-4,) * 3, gyro_bias_turn_on_rad_s=(1e-3,) * 3,
        gyro_bias_drift_rad_s=(1e-3,) * 3, gyro_bias_corr_time_s=(300.0,) * 3,
        accel_noise_density_m_s2_rthz=(2e-3,) * 3, accel_bias_turn_on_m_s2=(0.02,) * 3,
        accel_bias_drift_m_s2=(0.0,) * 3, accel_bias_corr_time_s=(300.0,) * 3,
    )  # fmt: skip


@pytest.mark.parametrize("aids", ["none", "zupt"])
def test_a_log_that_ends_within_its_static_window_is_refused(aids):
    from ins.pipeline import InitialConditions, navigate, parse_options

    model = _small_model()
    t = np.arange(100) * 0.05  # 5 s, at rest
    gyro, accel = np.zeros((100, 3)), np.tile([0.0, 0.0, -9.8], (100, 1))
    init = InitialConditions(0.65, 2.2, 50.0, yaw=0.0)
    opts = parse_options("static:15", "static:15", aids, "damped", "known")
    kw = dict(kind="point", rate_hz=20.0, init=init, error_model=model)
    with pytest.raises(ValueError, match=r"ends 4\.95 s after its start.*align 15 s"):
        navigate(t, gyro, accel, options=opts, **kw)
    short = parse_options("static:2", "none", aids, "damped", "known")
    assert navigate(t, gyro, accel, options=short, **kw).solution.t[0] == pytest.approx(2.0)


def test_prefilter_needs_a_calibration():
    from ins.pipeline import parse_options

    with pytest.raises(ValueError, match="calibration"):
        parse_options("static:15", "none", "none", "damped", "known", prefilter=True)


# --- per-channel group delays --------------------------------------------------------------


def test_advance_channels_removes_each_channels_delay():
    from ins.pipeline import advance_channels

    t = np.arange(400) * 0.05
    delays = (0.061, 0.061, 0.061, 0.050, 0.050, 0.068)
    f = 0.3  # Hz, vehicle motion
    true = np.column_stack([np.sin(2 * np.pi * f * t + c) for c in range(6)])
    lagged = np.column_stack(
        [np.sin(2 * np.pi * f * (t - d) + c) for c, d in enumerate(delays)]
    )
    g, a = advance_channels(t, lagged[:, :3], lagged[:, 3:], delays)
    inner = slice(0, -3)  # the last samples hold the final value
    err = np.abs(np.hstack([g, a]) - true)[inner]
    assert err.max() < 2e-3  # linear interpolation at 20 Hz of a 0.3 Hz sine
    assert np.abs(lagged - true)[inner].max() > 0.1  # the delay itself is far larger


def test_channel_delays_take_one_number_or_six():
    from ins.pipeline import channel_delays

    assert channel_delays(0.045) == (0.045,) * 6
    assert channel_delays([0.1, 0.1, 0.1, 0.0, 0.0, 0.2])[5] == 0.2
    for bad in ([0.1, 0.2], -0.01, [np.nan] * 6):
        with pytest.raises(ValueError, match="imu_delay_s"):
            channel_delays(bad)


def test_paper_profile_delays_add_the_sensor_bandwidth_to_the_butterworth():
    from bench.sensors.profile import load_profile

    d = trial.imu_delay_s(load_profile("paper"), 0.002)
    # 2nd-order Butterworth at 5 Hz, 45 ms, plus half the 2 ms step the chain holds
    butter = np.sqrt(2) / (2 * np.pi * 5.0) + 0.001
    gyro = 1 / (2 * np.pi * 10.0)  # single pole at the 10 Hz gyro bandwidth
    accel = [1 / (2 * np.pi * f) for f in (30.0, 30.0, 7.0)]
    assert np.allclose(d, [butter + gyro] * 3 + [butter + a for a in accel], rtol=1e-9)
    assert trial.imu_delay_s(load_profile("ideal"), 0.002) == (0.0,) * 6  # interval means


def test_a_solution_that_stops_being_finite_names_the_time_it_did():
    from ins.errors import NavigationDiverged
    from ins.pipeline import require_finite
    from ins.strapdown import NavSolution

    n = 6
    t = 10.0 + 0.05 * np.arange(n)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    sol = NavSolution(t, np.full(n, 0.65), np.full(n, 2.2), np.full(n, 50.0), np.zeros((n, 3)), q)
    require_finite(sol, "zupt")  # finite: nothing happens
    sol.v_n[4:, 1] = np.inf
    sol.q_nb[3:, 2] = np.nan
    with pytest.raises(NavigationDiverged, match=r"t = 10\.150 s \(aids zupt\)") as exc:
        require_finite(sol, "zupt")
    assert exc.value.time_s == t[3]
    assert "heading sigma" not in str(exc.value) and exc.value.heading_sigma_deg is None


def test_a_divergence_names_a_heading_sigma_beyond_small_angles():
    """The median of the filter's heading sigma over the 10 s before the first non-finite
    row (the non-finite rows after it left out), named as the likely cause above 20 deg."""
    from ins.errors import NavigationDiverged
    from ins.pipeline import require_finite
    from ins.strapdown import NavSolution

    n = 400  # 20 s at 20 Hz
    t = 900.0 + 0.05 * np.arange(n)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    sol = NavSolution(t, np.full(n, 0.65), np.full(n, 2.2), np.full(n, 50.0), np.zeros((n, 3)), q)
    sol.v_n[300:, 0] = np.nan  # from t = 915 s
    for sigma_deg, named in ((41.0, True), (12.0, False)):
        heading = np.radians(np.full(n, sigma_deg))
        heading[:100] = np.radians(90.0)  # more than 10 s before: not counted
        heading[250:] = np.radians(1e6)  # the blow-up's last 2.5 s: outliers the median drops
        heading[300:] = np.nan
        with pytest.raises(NavigationDiverged) as exc:
            require_finite(sol, "zupt+nhc+odo", heading)
        assert exc.value.time_s == t[300]
        assert exc.value.heading_sigma_deg == pytest.approx(sigma_deg)
        message = str(exc.value)
        assert (f"heading sigma had grown to {sigma_deg:.0f} deg" in message) is named
        assert message.startswith("navigation diverged at t = 915.000 s (aids zupt+nhc+odo)")


def test_samples_put_back_for_dropped_ones_are_no_evidence_at_the_start():
    """The alignment, the calibration and the pre-filter take measurements only: what a
    put-back sample holds changes none of them (the garbage here would, if counted)."""
    from ins import align as align_mod
    from ins.pipeline import InitialConditions, navigate, parse_options

    model = _small_model()
    rng = np.random.default_rng(8)
    n = 600  # 30 s at rest, slightly tilted
    t = np.arange(n) * 0.05
    gyro = rng.normal(0.0, 5e-4 / np.sqrt(0.05), (n, 3)) + 1e-3
    accel = rng.normal(0.0, 2e-3 / np.sqrt(0.05), (n, 3)) + [0.1, -0.05, -9.79]
    filled = np.zeros(n, bool)
    filled[[30, 31, 32, 100, 250, 251, 400]] = True
    init = InitialConditions(0.65, 2.2, 50.0, yaw=0.3)
    opts = parse_options("static:15", "static:15", "none", "damped", "known", prefilter=True)
    kw = dict(kind="point", rate_hz=20.0, init=init, error_model=model, options=opts)

    def run(junk, mark=True):
        g, a = gyro.copy(), accel.copy()
        g[filled], a[filled] = junk, -junk
        return navigate(t, g, a, filled=filled if mark else None, **kw)

    r1, r2 = run(0.3), run(-2.0)
    np.testing.assert_array_equal(r1.alignment.rpy, r2.alignment.rpy)
    # The pre-filter too: until the navigation reaches a put-back sample (t = 20 s; it
    # coasts over their values), the two runs are one.
    k = r1.solution.t < 20.0 - 1e-9
    assert k.sum() == 100
    np.testing.assert_array_equal(r1.solution.v_n[k], r2.solution.v_n[k])
    w = (t <= 15.0 + 1e-9) & ~filled
    oracle = align_mod.align_known_heading(
        accel[w], 0.3, init.sigma_yaw, init.lat, error_model=model, rate_hz=20.0, alt=init.alt
    )
    np.testing.assert_allclose(r1.alignment.rpy, oracle.rpy, rtol=0, atol=1e-15)
    counted = run(0.3, mark=False)
    assert np.abs(counted.alignment.rpy - r1.alignment.rpy).max() > 1e-4


def test_the_filter_may_be_told_another_imu_than_it_gets():
    """nav.error_model: the samples stay the sensor's own, the filter assumes the named
    profile's error model (the study of a filter tuned for another grade)."""
    from bench.sensors.profile import load_profile

    ideal = ["sensor.profile=ideal"]
    own = trial.run_bench(load_scenario("static-60", ideal), 3, progress=lambda f: None)
    told_sc = load_scenario("static-60", [*ideal, "nav.error_model=paper-matched"])
    told = trial.run_bench(told_sc, 3, progress=lambda f: None)
    assert np.array_equal(own.samples.gyro, told.samples.gyro)
    assert np.array_equal(own.samples.accel, told.samples.accel)
    assert told.error_model == load_profile("paper-matched").error_model(told.truth.dt)
    assert own.error_model == load_profile("ideal").error_model(own.truth.dt)
    runs = [trial.navigate_bench(b, "zupt") for b in (own, told)]
    # the same exact samples, a noisier model: the filter claims a wider gyro bias (its
    # sigma at the end; the paper gyro's drifts), the error stays as small
    s_own, s_told = (r.extras["result"].sigma[-1, 12:15] for r in runs)
    assert np.all(s_told > 10 * s_own)
    assert trial.score_run(told, runs[1], "zupt")["twodrms_m"] < 0.05
    expected = "nav.error_model = 'bogus': expected '' \\(the sensor's own\\), one of bmi088"
    with pytest.raises(ConfigError, match=expected):
        load_scenario("static-60", ["nav.error_model=bogus"])


def test_navigate_refuses_a_scripts_bad_arrays_by_name():
    """What a script may pass that no reader of ins.io would: each refused before the run,
    naming the array and the sample, not as a numpy error or a divergence at 25 s."""
    from ins.pipeline import InitialConditions, check_inputs

    n = 400
    t = 0.05 * np.arange(1, n + 1)
    gyro, accel = np.zeros((n, 3)), np.tile([0.0, 0.0, -9.8], (n, 1))
    init = InitialConditions(lat=np.radians(37.28), lon=np.radians(127.04), alt=50.0)
    ok = check_inputs(t, gyro, accel, "point", 20.0, init)
    assert all(isinstance(a, np.ndarray) and a.dtype == float for a in ok)
    bad_gyro = gyro.copy()
    bad_gyro[250, 2] = np.inf
    backwards = t.copy()
    backwards[7] = backwards[6]
    base = {"t": t, "gyro": gyro, "accel": accel, "kind": "point", "rate_hz": 20.0, "init": init}
    cases = [
        ({"gyro": gyro[:, :2]}, r"gyro has shape \(400, 2\): expected \(400, 3\)"),
        ({"accel": accel[:-1]}, r"accel has shape \(399, 3\): expected \(400, 3\)"),
        ({"gyro": bad_gyro}, r"gyro is not finite at sample 250 \(t = 12\.55 s\)"),
        ({"kind": "ticks"}, r"kind = 'ticks': expected one of"),
        ({"t": backwards}, r"t: duplicate time stamp t = 0\.35 s at sample 6 and sample 7"),
        ({"rate_hz": 100.0}, r"rate_hz = 100\.0: expected the log's rate, 20 Hz"),
        ({"init": InitialConditions(lat=37.28, lon=2.2, alt=50.0)},
         r"init\.lat = 37\.28: expected radians"),
        ({"init": InitialConditions(lat=0.65, lon=127.0, alt=50.0)},
         r"init\.lon = 127\.0: expected radians"),
        ({"init": InitialConditions(lat=0.65, lon=2.2, alt=50.0, yaw=90.0)},
         r"init\.yaw = 90\.0: expected radians, \|yaw\| <= 6\.28319 \(degrees\? np\.radians\)"),
        ({"init": InitialConditions(lat=0.65, lon=2.2, alt=50.0, sigma_yaw=-0.1)},
         r"init\.sigma_yaw = -0\.1: expected radians in \[0, pi\]"),
        ({"init": InitialConditions(lat=0.65, lon=2.2, alt=50.0, sigma_pos_m=np.nan)},
         r"init\.sigma_pos_m = nan: expected a number >= 0 \(m\)"),
        ({"init": InitialConditions(lat=0.65, lon=2.2, alt=50.0, v_n=np.zeros(2))},
         r"init\.v_n = .*: expected 3 finite numbers"),
        ({"init": InitialConditions(lat=0.65, lon=2.2, alt=50.0, q_nb=np.array([1.0, 0, 0, 0.1]))},
         r"init\.q_nb = .*: expected a unit quaternion \[w, x, y, z\] \(norm 1\.00498756\)"),
    ]  # fmt: skip
    for change, message in cases:
        with pytest.raises(ValueError, match=message):
            check_inputs(**{**base, **change})


def test_navigate_refuses_an_aux_it_would_ignore_or_misread():
    """A misspelt ``aux`` key was ignored (the run went on without the aid's data, or
    without its settings); a wrong type ended in an AttributeError inside the filter. The
    aid's missing data is named by the key and the reader that gives it."""
    from ins import pipeline
    from ins.aids import AidConfig, OdometerData

    n = 600
    t = 0.05 * np.arange(1, n + 1)
    gyro, accel = np.zeros((n, 3)), np.tile([0.0, 0.0, -9.8], (n, 1))
    init = pipeline.InitialConditions(lat=np.radians(37.28), lon=np.radians(127.04), alt=50.0,
                                      yaw=0.0, sigma_yaw=0.01)  # fmt: skip
    model = _small_model()

    def nav(aids, aux):
        options = pipeline.parse_options(align="static:15", calibrate="none", aids=aids,
                                         vertical="damped", yaw="known")  # fmt: skip
        return pipeline.navigate(t, gyro, accel, kind="point", rate_hz=20.0, init=init,
                                 error_model=model, options=options, aux=aux)  # fmt: skip

    cases = [
        ("zupt", {"aid_confg": AidConfig()},
         r"aux\['aid_confg'\]: expected a key of aid_config, odometer, gnss, mark, record_cov"),
        ("zupt+odo", {"odometer": 3},
         r"aux\['odometer'\] is of type int: expected ins\.aids\.OdometerData"),
        ("zupt", {"record_cov": 1}, r"aux\['record_cov'\] = 1: expected True or False"),
        ("zupt+odo", {},
         r"'odo' needs odometer measurements, none were given \(navigate's aux\['odometer'\], "
         r"as ins\.aids\.read_odometer_csv reads them\)"),
    ]  # fmt: skip
    for aids, aux, message in cases:
        with pytest.raises(ValueError, match=message):
            nav(aids, aux)
    still = OdometerData(t, np.zeros(n), np.full(n, 0.01), (-1.0, 0.0, 0.2))
    run = nav("zupt+odo", {"odometer": still, "record_cov": np.True_})
    assert np.all(np.isfinite(run.solution.lat))


def test_a_static_window_of_too_few_samples_is_refused_by_its_rate():
    """A log stamped in ms read as s (0.02 Hz) ended in the calibration's 'warm-up fit: 1
    samples: expected at least 4'. Now the window's sample count is named, with the rate."""
    from ins import pipeline

    n = 400
    gyro, accel = np.zeros((n, 3)), np.tile([0.0, 0.0, -9.8], (n, 1))
    init = pipeline.InitialConditions(lat=0.65, lon=2.2, alt=50.0, yaw=0.0)
    options = pipeline.parse_options(align="static:15", calibrate="static:15", aids="none",
                                      vertical="damped", yaw="known")  # fmt: skip
    t_ms = 50.0 * np.arange(1, n + 1)  # ms, as s
    with pytest.raises(ValueError, match=r"the static window \(15 s: align 15 s, calibrate 15 s\)"
                       r" holds 1 sample at the log's 0\.02 Hz: expected at least 4 \(the stamps "
                       r"in another unit than s\?\)"):
        pipeline.navigate(t_ms, gyro, accel, kind="point", rate_hz=0.02, init=init,
                          error_model=_small_model(), options=options)  # fmt: skip
    short = pipeline.parse_options(align="static:0.1", calibrate="none", aids="none",
                                   vertical="damped", yaw="known")  # fmt: skip
    with pytest.raises(ValueError, match=r"holds 3 samples at the log's 20 Hz: expected at least "
                       r"4 \(a longer window\)"):
        pipeline.navigate(t_ms / 1000.0, gyro, accel, kind="point", rate_hz=20.0, init=init,
                          error_model=_small_model(), options=short)  # fmt: skip
