"""Trials: a pure function of (scenario, seed) that drives, senses, navigates and scores.

``run_trial`` returns a :class:`TrialResult` and, given an output directory, writes the
stable, documented trial outputs:

================  =============================================================
``config.toml``   the fully resolved scenario
``truth.csv``     ground truth at 20 Hz (columns: :data:`bench.truth.CSV_COLUMNS`)
``imu.csv``       the emitted IMU samples; ``imu_counts.csv`` raw A/D counts;
                  ``imu.json`` what a reader needs to interpret them
``nav.csv``       the INS solution, same columns and units as ``truth.csv``
``metrics.json``  the scores (:mod:`ins.scoring`), the alignment/calibration summary and,
                  with aids, what each aid's updates did (``updates``)
``track.png``     the driven path over the planned course; ``imu_raw.png`` the raw samples;
                  with aids ``updates.png``, each aid's summed heading and position changes
================  =============================================================

Nothing global is left behind, and config and results are plain data, so trials run in
worker processes unchanged.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bench.config import dumps_toml, param, to_dict
from bench.rng import stream
from bench.scenario import Scenario
from bench.truth import truth_track
from ins import attitude, earth, scoring
from ins.atomic import write_json, write_text


@dataclass(frozen=True)
class TrialResult:
    """What a trial produced: metrics (plain data) and, in memory, the big arrays."""

    metrics: dict[str, Any]
    paths: dict[str, str] = field(default_factory=dict)
    truth: Any = None
    samples: Any = None
    nav: Any = None


def _progress(label: str, progress: Any) -> Any:
    if progress is not None:
        return progress
    from bench.progress import Progress

    return Progress(label)


def run_drive(scenario: Scenario, seed: int, out: Path | None, progress: Any = None) -> Any:
    """Drive ``scenario`` and, with ``out``, write truth.csv, config.toml and track.png."""
    from bench import sim

    truth = sim.simulate(scenario, seed, progress=_progress("drive", progress))
    if out is not None:
        _write_drive_outputs(scenario, truth, Path(out), figures=True)
    return truth


def _write_drive_outputs(
    scenario: Scenario, truth: Any, out: Path, figures: bool
) -> dict[str, str]:
    from bench import truth as truth_mod
    from bench.course import Course

    out.mkdir(parents=True, exist_ok=True)
    paths = {"config": str(write_text(out / "config.toml", dumps_toml(to_dict(scenario))))}
    t20 = truth_mod.decimate(truth, scenario.sim.truth_rate_hz)
    paths["truth"] = str(truth_mod.write_truth_csv(out / "truth.csv", t20))
    if figures:
        from bench.plot_track import plot_track

        paths["track"] = str(plot_track(out / "track.png", truth, Course(scenario.course)))
    return paths


def initial_conditions(scenario: Scenario, truth: Any, t_start: float, seed: int) -> Any:
    """Return what the INS is told at the start: surveyed position and heading (and truth)."""
    from ins.pipeline import InitialConditions

    k = int(round(t_start / truth.dt))
    # The survey of the start (position, heading of the car on the first leg) has errors of
    # the stated sigmas, drawn from their own seeded streams: what the INS is told is off.
    sigma = scenario.nav.start_sigma_m
    d_ned = stream(seed, "survey", "position").normal(0.0, sigma, 3) if sigma > 0 else np.zeros(3)
    lat, lon, alt = earth.lla_from_ned(*truth.lla[k], d_ned)
    sigma_yaw = float(np.deg2rad(scenario.nav.heading_sigma_deg))
    d_yaw = stream(seed, "survey", "heading").normal(0.0, sigma_yaw)
    yaw = float(attitude.wrap_angle(truth.rpy[k, 2] + d_yaw))
    return InitialConditions(
        lat=float(lat),
        lon=float(lon),
        alt=float(alt),
        yaw=yaw,
        sigma_yaw=sigma_yaw,
        sigma_pos_m=sigma,
        q_nb=truth.q_nb[k].copy(),
        v_n=truth.v_n[k].copy(),
    )


def nav_options(scenario: Scenario, profile: Any) -> Any:
    """Return the pipeline options of the scenario's ``[nav]`` section."""
    from ins.pipeline import parse_options

    nav = scenario.nav
    align = "truth" if (nav.align == "truth" or nav.yaw == "truth") else nav.align
    yaw = "known" if nav.yaw == "heading" else "gyrocompass"
    return parse_options(
        align, nav.calibrate, nav.aids, nav.vertical, yaw,
        imu_delay_s(profile, scenario.sim.timestep_s), nav.prefilter, prefix="nav.",
    )


@dataclass(frozen=True)
class BenchRun:
    """The physics and sensor side of a trial: truth, IMU samples and aiding measurements."""

    scenario: Scenario
    seed: int
    truth: Any
    samples: Any
    profile: Any
    error_model: Any
    aux: dict[str, Any]


def run_bench(scenario: Scenario, seed: int, progress: Any = None) -> BenchRun:
    """Drive the scenario and emit its IMU, odometer and GNSS measurements."""
    from bench import inertial, sim
    from bench.sensors import chain as chain_mod

    truth = sim.simulate(scenario, seed, progress=_progress("trial", progress))
    chain = chain_mod.chain_for(scenario.sensor, seed, truth.dt)
    samples = chain.process(inertial.true_imu(truth))
    aux = aiding_data(scenario, truth, seed, chain.profile)
    if scenario.nav.error_model:  # the filter told another IMU than it gets
        from bench.sensors.profile import load_profile

        em = load_profile(scenario.nav.error_model).error_model(truth.dt)
    else:
        em = chain.error_model()
    return BenchRun(scenario, seed, truth, samples, chain.profile, em, aux)


def navigate_bench(bench: BenchRun, aids: str | None = None, record_cov: bool = False) -> Any:
    """Run the INS of the scenario's ``[nav]`` section (``aids`` overrides its aid set)."""
    from ins import pipeline

    scenario = bench.scenario
    if aids is not None:
        from bench.config import from_dict

        scenario = from_dict(
            Scenario, {**to_dict(scenario), "nav": {**to_dict(scenario.nav), "aids": aids}}
        )
    samples = bench.samples
    opts = nav_options(scenario, bench.profile)
    t_first = samples.t[0] if samples.kind == "point" else samples.t[0] - 1.0 / samples.rate_hz
    t_start = float(t_first + (0.0 if opts.align_given else max(opts.align_s, opts.calibrate_s)))
    aux = _used(bench.aux, opts.aids)
    if record_cov:
        aux["record_cov"] = True
    return pipeline.navigate(
        samples.t,
        samples.gyro,
        samples.accel,
        kind=samples.kind,
        rate_hz=samples.rate_hz,
        init=initial_conditions(scenario, bench.truth, t_start, bench.seed),
        error_model=bench.error_model,
        options=opts,
        aux=aux,
    )


def _filter_metrics(extras: dict[str, Any]) -> dict[str, Any]:
    """Return what the aided filter adds to metrics.json (empty without aids).

    ``updates`` (per measurement type: counts, mean NIS, and how far its updates moved the
    heading and the position; ``ins.aids.InnovationLog.summary``) and, when it estimates
    them, ``estimated_scale_factors``, ``estimated_aid_params`` and ``estimated_gnss_error``.
    """
    keys = ("updates", "estimated_scale_factors", "estimated_aid_params", "estimated_gnss_error")
    return {k: extras[k] for k in keys if k in extras}


def score_run(bench: BenchRun, run: Any, aids: str) -> dict[str, Any]:
    """Metrics of a navigation run against the bench's truth (the truth.csv rate)."""
    from bench import truth as truth_mod

    t20 = truth_mod.decimate(bench.truth, bench.scenario.sim.truth_rate_hz)
    metrics = scoring.score(truth_track(t20), run.solution, t_start=run.t_start)
    metrics.update(run.summary())
    metrics.update({k: v for k, v in run.extras.items() if k.endswith("_m") or k.endswith("_deg")})
    metrics.update(_filter_metrics(run.extras))
    metrics["scenario"] = bench.scenario.name
    metrics["seed"] = bench.seed
    metrics["sensor_profile"] = bench.profile.name
    metrics["aids"] = aids
    return metrics


def run_trial(
    scenario: Scenario,
    seed: int,
    out: Path | None = None,
    *,
    figures: bool = True,
    progress: Any = None,
) -> TrialResult:
    """Drive, emit IMU samples, navigate and score one (scenario, seed).

    With ``out``, its files there; those of :data:`TRIAL_FILES` that this run does not write
    are removed (:func:`remove_stale`).
    """
    from bench import imu_log

    scenario.check_navigation_windows()
    bench = run_bench(scenario, seed, progress)
    if progress is None:  # the command line's: the bar is done, the navigation may compile
        from bench.progress import compile_notice

        compile_notice("navigate", scenario.nav.aids)
    run = navigate_bench(bench)
    metrics = score_run(bench, run, scenario.nav.aids)
    paths: dict[str, str] = {}
    if out is not None:
        from ins import io as ins_io

        out = Path(out)
        truth, samples = bench.truth, bench.samples
        paths.update(_write_drive_outputs(scenario, truth, out, figures))
        written = imu_log.write_imu(out, samples, bench.profile, truth.site_lla)
        paths.update({k: str(v) for k, v in written.items()})
        paths["nav"] = str(ins_io.write_nav_csv(out / "nav.csv", run.solution, truth.site_lla))
        _write_aiding_logs(out, bench.aux, paths)
        _add_vehicle_meta(
            out / "imu.json",
            bench.aux["aid_config"],
            imu_delay_s(bench.profile, bench.scenario.sim.timestep_s),
            truth.lla[0],
        )
        # The same log at full precision, with the same metadata, for ins.io.read_imu_npz.
        log = dataclasses.replace(
            ins_io.read_imu_log(out), t=samples.t, gyro=samples.gyro, accel=samples.accel
        )
        paths["imu_npz"] = str(ins_io.write_imu_npz(out / "imu.npz", log))
        _write_filter_outputs(out, run, paths)
        paths["metrics"] = str(write_json(out / "metrics.json", metrics))
        if figures:
            from bench.plot_imu import plot_raw_imu

            paths["imu_raw"] = str(plot_raw_imu(out / "imu_raw.png", samples))
            if "result" in run.extras:
                paths["updates"] = str(
                    write_updates_figure(out / "updates.png", run, truth.t, truth.rpy[:, 2])
                )
        remove_stale(out, TRIAL_FILES, paths)
    return TrialResult(metrics, paths, bench.truth, bench.samples, run)


#: Every file a trial may write in its folder, and ``insbench nav``. A run removes those of
#: its own that it did not write this time but an earlier run into the same folder did (an
#: unaided run: no nav_sigma.csv; a digital IMU: no imu_counts.csv; --no-figures): they
#: would sit beside files of another run. Nothing else in the folder is touched.
TRIAL_FILES = (
    "config.toml", "truth.csv", "track.png", "imu.csv", "imu_counts.csv", "imu.json",
    "imu.npz", "nav.csv", "odometer.csv", "gnss.csv", "mark.csv", "nav_sigma.csv",
    "innovations.csv", "metrics.json", "imu_raw.png", "updates.png",
)  # fmt: skip
NAV_FILES = ("nav.csv", "nav_sigma.csv", "innovations.csv", "metrics.json", "updates.png")


def remove_stale(out: Path, names: Sequence[str], paths: dict[str, str]) -> list[str]:
    """Delete the files ``names`` in ``out`` that are not among ``paths``; return them."""
    written = {Path(p).resolve() for p in paths.values()}
    stale = [n for n in names if (out / n).is_file() and (out / n).resolve() not in written]
    for n in stale:
        (out / n).unlink()
    return stale


def write_updates_figure(path: Path, run: Any, t_ref: Any = None, yaw_ref: Any = None) -> Path:
    """Write updates.png: each aid's summed heading and position changes.

    The filter's heading 1-sigma shaded; with a reference heading (the truth: ``t_ref``,
    ``yaw_ref`` rad), the solution's heading error beside them.
    """
    from bench.plot_updates import heading_error, plot_updates
    from ins.errorstate import PSI

    sol, res = run.solution, run.extras["result"]
    err = None if t_ref is None else (sol.t, heading_error(sol, t_ref, yaw_ref))
    return plot_updates(path, res.innovations, err, (sol.t, res.sigma[:, PSI + 2]))


def imu_delay_s(profile: Any, dt_physics: float = 0.0) -> tuple[float, ...]:
    """Low-frequency group delay (s) of each channel: gyro x, y, z, accelerometer x, y, z.

    The sensor's own bandwidth and, for point samples, the hardware low-pass. For an
    analog prototype ``H(s) = b0 / A(s)`` the delay at DC is ``a1 / a0``: the paper's
    2nd-order Butterworth at 5 Hz delays by ``sqrt(2) / (2 pi 5 Hz) = 45 ms``, a
    single-pole 10 Hz gyro by ``1 / (2 pi 10 Hz) = 16 ms``. The chain filters the
    physics step's interval means held over each step ``dt_physics``, which adds half a
    step (1 ms at 2 ms). Interval-mean samples are not delayed (their low-pass is the
    mean over the interval, stamped at its end). The aiding sensors are not filtered, so
    these are the lags of the IMU behind them.
    """
    from scipy.signal import butter

    def delay(order: int, f_hz: float) -> float:
        _, a = butter(order, 2.0 * np.pi * f_hz, analog=True)
        return float(a[-2] / a[-1])

    if profile.output.kind != "point":
        return (0.0,) * 6
    flt = profile.filter
    hw = (delay(flt.order, flt.cutoff_hz) if flt.enabled else 0.0) + 0.5 * dt_physics
    out = []
    for sec in ("gyro", "accel"):
        ch = getattr(profile, sec).channel()
        for i in range(3):
            own = ch.bandwidth_order and delay(ch.bandwidth_order, float(ch.bandwidth_hz[i]))
            out.append(hw + float(own))
    return tuple(out)


def aiding_data(scenario: Scenario, truth: Any, seed: int, profile: Any) -> dict[str, Any]:
    """Measurements the bench emits besides the IMU: every aid's, and the aids' settings."""
    from bench import odometer
    from ins.aids import AidConfig

    nav = scenario.nav
    aux: dict[str, Any] = {
        # The IMU channels are advanced by their delays in the pipeline (NavOptions).
        # The sigmas and spacings of the ZUPT and the NHC are the scenario's (nav.*); the
        # reasons for their defaults follow.
        # ZUPT: the car settles on its springs after it stops. Its horizontal speed at the
        # 20 Hz stamps (seeds 1-30, from the truth's stop) is 0.22 mm/s rms where the
        # detector first fires (0.75-1 s), 0.14 mm/s at 1-1.5 s and 0.05-0.06 mm/s once
        # settled; so the sigma per axis is 0.035 mm/s with 0.15 mm/s at the stop's first
        # ZUPT, decaying over 0.55 s (nav.zupt_settle_*; with the constant 0.1 mm/s before,
        # the velocity at rest was in its band on 0.653 / 0.672 of the epochs, seeds 1-30 /
        # 31-60, and is on 0.740 / 0.775; the final errors the same, paired +0.003 +- 0.002
        # and -0.001 +- 0.002 m; results/findings.md, "The ZUPT sigma of a settling car").
        # Before the settling term: where the detector fires the car stands to 0.1 mm/s rms
        # (at the 20 Hz stamps, seeds 1-3), every 8th sample (0.4 s): at every 4th (0.2 s)
        # the innovations were correlated (lag 1: +0.176, white within 0.016; the standing
        # INS drifts smoothly), every 8th they are white. The accelerometer noise at rest
        # is the samples' (1 s windows) as a density (ins.aids.rest_accel_noise). Taken as
        # one sample's variance instead, it was 0.45 of the density on z, and only a sigma
        # four times the car's (0.4 mm/s) brought the ZUPT NIS to 3, with the velocity at
        # rest below its band just after every ZUPT (triangle-3-stops, 30 seeds, in band at
        # rest 0.54 against 0.63 now).
        # NHC: applied every 0.4 s, longer than the rear contact's bounce (0.021 m/s rms,
        # correlated over 0.15 s) and slip residual are correlated, so each update is
        # nearly independent. Vertical: the bounce grows with
        # speed, 0.0055 + 0.006 |v_x| m/s (constraint_stats' nhc_vertical_fit_m_s, seeds
        # 1-3: a 0.0042-0.0067, b 0.0055-0.0062); lateral 0.007 m/s, above the
        # contact's 0.0006 m/s, because it also carries IMU errors the filter does not
        # model. Measured on triangle-3-stops (60 seeds), with the gyro scale factor and
        # misalignment of the lever term as consider columns: 0.015 / 0.010 / 0.007 m/s
        # gave zupt+nhc+odo a median final error of 1.47 / 1.41 / 1.38 m (NHC NIS 1.05 /
        # 1.11 / 1.18 of 2); below 0.007 the zupt+nhc run turns overconfident (0.005:
        # position NEES in band 0.75, final error 2.37 m on seeds 1-30).
        # NHC where the wheels stand (the odometer's zero runs) and the detector has not yet
        # called the stop (its centred window: 0.7-1 s after it) or has ended it before the
        # car moves: off by default. At 1 mm/s lateral (the body rocking on its springs, 1.1
        # mm/s rms across at the IMU in the first half second, seeds 1-10) instead of the
        # moving 7 mm/s, zupt+nhc+odo's velocity at rest gains on four seed sets (seeds
        # 1-30: .740 -> .784) for a paired final error of +0.007 +- 0.005 m over 120 seeds,
        # but its 30-seed median (1.247 m) falls behind zupt+nhc's (1.242 m), which the
        # suite's ordering test refuses (results/findings.md, "The NHC where the wheels
        # stand").
        # The NHC slip: the rear contact's lateral velocity per omega_z v_x
        # (constraint_stats fits -0.011 s); the odometer slip: the driven rear wheels'
        # extra speed per forward acceleration against the IMU's velocity path, with the
        # half physics step that MuJoCo's wheel angles run ahead of it (odometer.slip_fit:
        # 2.5-3.2 ms on seeds 1-10, median 2.9 ms).
        "aid_config": AidConfig(
            nhc_lever_b=tuple(odometer.REAR_CONTACT_LEVER_B),
            zupt_sigma_m_s=nav.zupt_sigma_m_s,
            zupt_interval_s=nav.zupt_interval_s,
            zupt_settle_sigma_m_s=nav.zupt_settle_sigma_m_s,
            zupt_settle_tau_s=nav.zupt_settle_tau_s,
            detector_window_s=nav.detector_window_s,
            rest_noise_window_s=1.0,
            nhc_sigma_m_s=nav.nhc_sigma_m_s,
            nhc_sigma_per_speed=nav.nhc_sigma_per_speed,
            nhc_sigma_per_rate=nav.nhc_sigma_per_rate,
            nhc_interval_s=nav.nhc_interval_s,
            nhc_stopped_sigma_m_s=nav.nhc_stopped_sigma_m_s,
            nhc_slip_s=-0.011,
            odo_slip_s=0.0029,
            estimate_scale_factors=nav.estimate_scale_factors,
            estimate_aid_params=nav.estimate_aid_params,
            second_order=nav.second_order,
            # With odometer_noise = "ticks": the rear wheels' speed less the rear axle's,
            # beyond the slip (seeds 1-10, interval means above 0.3 m/s): 1.6 + 0.8 |v|
            # mm/s rms, correlated as a damped oscillation (the bounce: 2.05 Hz, damping
            # 0.65; lag 0.05 s 0.81, 0.1 s 0.56, 0.2 s 0.10), here a Gauss-Markov error
            # with the low-frequency density of its first lobe (tau 0.11 s).
            odo_noise=nav.odometer_noise,
            odo_roll_sigma=(0.0016, 0.0008),
            odo_roll_tau_s=0.11,
        )
    }
    from bench import gnss

    # Odometer, GNSS and the start mark's passes are always emitted (the first two from
    # their own seeded streams, the mark from the truth alone), so that one drive can be
    # navigated with any aid set (a trial's folder, insbench mc's aid sets); only the
    # requested ones are used.
    aux["odometer"] = odometer.emit(truth, seed, scenario.odometer)
    aux["gnss"] = gnss.emit(truth, seed, scenario.gnss)
    aux["mark"] = gnss.emit_mark(truth, t_from=scenario.drive.standstill_s)
    return aux


def _used(aux: dict[str, Any], aids: str) -> dict[str, Any]:
    from ins.aids import parse_aids

    names = parse_aids(aids)
    keep = {"aid_config", "mark"} | ({"odometer"} if "odo" in names else set())
    return {k: v for k, v in aux.items() if k in keep or (k == "gnss" and "gnss" in names)}


def _write_aiding_logs(out: Path, aux: dict[str, Any], paths: dict[str, str]) -> None:
    from ins import aids as aids_mod

    aids_mod.write_odometer_csv(out / "odometer.csv", aux["odometer"])
    aids_mod.write_gnss_csv(out / "gnss.csv", aux["gnss"])
    aids_mod.write_mark_csv(out / "mark.csv", aux["mark"])
    paths["odometer"] = str(out / "odometer.csv")
    paths["gnss"] = str(out / "gnss.csv")
    paths["mark"] = str(out / "mark.csv")


def _delay_arg(text: str) -> list[float]:
    """``--imu-delay-s``: one number or six comma-separated numbers (s)."""
    from ins.pipeline import channel_delays

    try:
        return list(channel_delays([float(v) for v in str(text).split(",")]))
    except ValueError:
        raise ValueError(
            f"--imu-delay-s = {text!r}: expected one number >= 0 or six comma-separated "
            "(gyro x,y,z, accel x,y,z)"
        ) from None


def _add_vehicle_meta(path: Path, cfg: Any, delay_s: Any, lla0: Any) -> None:
    """Record in imu.json the samples' group delay, the IMU's surveyed start and the NHC arm."""
    import json

    meta = json.loads(path.read_text())
    meta["group_delay_s"] = list(delay_s)
    meta["initial_position"] = {
        "lat_deg": float(np.rad2deg(lla0[0])),
        "lon_deg": float(np.rad2deg(lla0[1])),
        "alt_m": float(lla0[2]),
        "note": "the IMU at the start mark (surveyed), the default initial position of nav",
    }
    from ins.aids import vehicle_block

    meta["vehicle"] = vehicle_block(cfg)
    write_json(path, meta)


def _write_filter_outputs(out: Path, run: Any, paths: dict[str, str]) -> None:
    writer = run.extras.get("writer")
    if writer is not None:
        paths.update({k: str(v) for k, v in writer(out).items()})


def _check_initial_flags(args: Any) -> None:
    """Check the ``insbench nav`` initial-condition flags, in the flags' own units.

    The position in the ranges of a log spec's ``[site]`` (:class:`LogSite`).
    """
    import math

    from bench.config import ConfigError, from_dict

    flags = {"lat_deg": "--init-lat-deg", "lon_deg": "--init-lon-deg", "alt_m": "--init-alt-m"}
    given = {k: getattr(args, "init_" + k) for k in flags if getattr(args, "init_" + k) is not None}
    try:
        from_dict(LogSite, given)
    except ConfigError as exc:
        raise ConfigError(flags[exc.key], exc.value, exc.expected) from None
    yaw, sigma = args.init_yaw_deg, args.init_yaw_sigma_deg
    if yaw is not None and not math.isfinite(yaw):
        raise ConfigError("--init-yaw-deg", yaw, "a finite number (deg)")
    if not (math.isfinite(sigma) and 0.0 <= sigma <= 180.0):
        raise ConfigError("--init-yaw-sigma-deg", sigma, "a number >= 0 and <= 180 (deg)")


def run_nav_cli(args: argparse.Namespace) -> dict[str, Any]:
    """``insbench nav``: run the INS on a log file and, with ``--truth``, score it."""
    from ins import io as ins_io
    from ins import pipeline

    gap = getattr(args, "max_gap_s", 0.0)
    if not (np.isfinite(gap) and gap >= 0):
        raise ValueError(f"--max-gap-s = {gap!r}: expected a number >= 0 (s)")
    tol = getattr(args, "rate_tol", None)
    tol = ins_io.RATE_TOL if tol is None else tol
    if not (0 < tol < 0.5):
        raise ValueError(f"--rate-tol = {tol!r}: expected a fraction in (0, 0.5)")
    log = (
        read_log_spec(args.imu, args.log_spec, gap, tol)
        if args.log_spec
        else ins_io.read_imu_log(args.imu, gap, tol)
    )
    _check_initial_flags(args)
    # the truth before the run: a bad --truth ends it before the navigation, not after
    truth = None if args.truth is None else ins_io.read_trajectory_csv(args.truth, truth=True)
    start = log.meta.get("initial_position") or {}
    lat0 = np.deg2rad(start["lat_deg"]) if "lat_deg" in start else log.lat
    lon0 = np.deg2rad(start["lon_deg"]) if "lon_deg" in start else log.lon
    alt0 = start.get("alt_m", log.alt)
    lat = np.deg2rad(args.init_lat_deg) if args.init_lat_deg is not None else lat0
    lon = np.deg2rad(args.init_lon_deg) if args.init_lon_deg is not None else lon0
    alt = args.init_alt_m if args.init_alt_m is not None else alt0
    if lat is None or lon is None or alt is None:
        raise ValueError(
            "initial position: the log does not state its site; "
            "give --init-lat-deg, --init-lon-deg, --init-alt-m"
        )
    if log.error_model is None:
        raise ValueError(
            f"{args.imu}: the log has no error_model (imu.json); it is needed for alignment sigmas"
        )
    yaw = None if args.init_yaw_deg is None else float(np.deg2rad(args.init_yaw_deg))
    if yaw is not None and not -np.pi < yaw <= np.pi:  # 720 deg is north, as 0 is
        yaw = float(attitude.wrap_angle(yaw))
    init = pipeline.InitialConditions(
        lat=float(lat),
        lon=float(lon),
        alt=float(alt),
        yaw=yaw,
        sigma_yaw=float(np.deg2rad(args.init_yaw_sigma_deg)),
    )
    opts = pipeline.parse_options(
        args.align,
        args.calibrate,
        args.aids,
        args.vertical,
        "gyrocompass" if yaw is None else "known",
        _delay_arg(args.imu_delay_s)
        if args.imu_delay_s is not None
        else log.meta.get("group_delay_s", 0.0),
        prefix="--",
    )
    if opts.align_given:
        raise ValueError("--align truth: not available for a log; use static:SECONDS")
    aux = _aux_from_files(Path(args.imu).parent, opts.aids)
    from ins.aids import AidConfig, aid_config_from_vehicle, second_order_weights

    vehicle = log.meta.get("vehicle", {})
    if vehicle:
        aux["aid_config"] = aid_config_from_vehicle(vehicle, f"{args.imu}: imu.json vehicle")
    if getattr(args, "second_order", None) is not None:
        second_order_weights(args.second_order, "--second-order")
        aux["aid_config"] = dataclasses.replace(
            aux.get("aid_config", AidConfig()), second_order=args.second_order
        )
    from bench.progress import compile_notice

    compile_notice("navigate", args.aids)
    run = pipeline.navigate(
        log.t,
        log.gyro,
        log.accel,
        kind=log.kind,
        rate_hz=log.rate_hz,
        init=init,
        error_model=log.error_model,
        options=opts,
        aux=aux,
        filled=log.filled,
    )
    out = Path(args.out)
    # north/east/down relative to the log's site (as in truth.csv), else to the start.
    site = (log.lat, log.lon, log.alt)
    origin = np.array(site if None not in site else (lat, lon, alt), dtype=float)
    paths = {"nav": str(ins_io.write_nav_csv(out / "nav.csv", run.solution, origin))}
    _write_filter_outputs(out, run, paths)
    # Without truth, metrics.json holds what the run says of itself: the alignment, the
    # calibration, the filter's own 2drms and each aid's NIS and whiteness, the only checks
    # of consistency a real log allows. --truth adds the scores.
    metrics: dict[str, Any] = run.summary()
    if gap > 0:  # what --max-gap-s put back
        metrics["filled_samples"] = ins_io.gap_summary(log.t, log.filled)
    if truth is not None:
        metrics = {**scoring.score(truth, run.solution, t_start=run.t_start), **metrics}
    metrics.update({k: v for k, v in run.extras.items() if k.endswith("_m")})
    metrics.update(_filter_metrics(run.extras))
    paths["metrics"] = str(write_json(out / "metrics.json", metrics))
    if "result" in run.extras:
        ref = (None, None) if truth is None else (truth.t, truth.rpy[:, 2])
        paths["updates"] = str(write_updates_figure(out / "updates.png", run, *ref))
    remove_stale(out, NAV_FILES, paths)
    return metrics


@dataclass(frozen=True)
class LogSite:
    """A foreign log's ``[site]`` (the log spec's): where its IMU starts, anywhere on Earth."""

    lat_deg: float = param(0.0, "geodetic latitude", unit="deg", ge=-89.0, le=89.0)
    lon_deg: float = param(0.0, "longitude", unit="deg", ge=-180.0, le=180.0)
    alt_m: float = param(0.0, "ellipsoidal height", unit="m", ge=-1e3, le=1e5)


def read_log_spec(
    imu_path: str, spec_path: str, max_gap_s: float = 0.0, rate_tol: float | None = None
) -> Any:
    """Read a foreign IMU CSV described by a log-spec TOML (columns, units, kind, site, errors).

    ``max_gap_s``: the longest run of dropped samples to bridge, s; ``rate_tol``: each
    interval's relative tolerance (``ins.io.read_csv_log``; None: ``ins.io.RATE_TOL``).

    ::

        sample_kind = "point"          # or "interval_mean"
        rate_hz = 100.0                # optional: inferred from the stamps when absent
        error_model = "bmi088"         # a shipped sensor profile, or an [error_model] table
        [site]                         # optional: else give --init-lat-deg ...
        lat_deg = 37.2833
        lon_deg = 127.0443
        alt_m = 50.0
        [columns]                      # ins.io.ColumnMap: names, units and axis signs
        t = "time_ms"
        gyro = ["wx", "wy", "wz"]
        accel = ["ax", "ay", "az"]
        time_unit = "ms"
        gyro_unit = "deg/s"
        accel_unit = "g"
        gyro_sign = [1, -1, -1]        # e.g. a FLU sensor read as FRD
        accel_sign = [1, -1, -1]
        [vehicle]                      # optional: the NHC's point and the aids' settings
        nhc_lever_b_m = [-1.0, 0.0, 0.5]   # IMU to the rear axle's ground contact, FRD, m

    ``[vehicle]`` takes the keys of a bench log's ``imu.json`` vehicle block
    (``ins.aids.VEHICLE_KEYS`` and ``nhc_lever_b_m``); without it the NHC holds the IMU's
    own point (``ins.aids.AidConfig``'s defaults).
    """
    from bench.config import ConfigError, from_dict, load_toml
    from ins import io as ins_io
    from ins.aids import aid_config_from_vehicle
    from ins.imu_model import ImuErrorModel

    spec = load_toml(spec_path)
    known = {"sample_kind", "rate_hz", "error_model", "site", "columns", "vehicle"}
    for k in spec:
        if k not in known:
            raise ConfigError(k, spec[k], f"a log-spec key: {', '.join(sorted(known))}")
    if "sample_kind" not in spec:
        raise ConfigError("sample_kind", None, "interval_mean or point")
    cols = dict(spec.get("columns", {}))
    fields = [f.name for f in dataclasses.fields(ins_io.ColumnMap)]
    for k in cols:
        if k not in fields:
            raise ConfigError(f"columns.{k}", cols[k], f"a key of [columns]: {', '.join(fields)}")
    for k in ("gyro", "accel", "gyro_sign", "accel_sign"):
        if k in cols:
            cols[k] = tuple(cols[k])
    columns = ins_io.ColumnMap(**cols)
    em_spec = spec.get("error_model")
    if isinstance(em_spec, str):
        from bench.sensors.profile import load_profile, profile_names, profile_path

        if profile_path(em_spec) is None:
            raise ConfigError("error_model", em_spec, "one of " + ", ".join(profile_names())
                              + ", a profile's TOML path or an [error_model] table")  # fmt: skip
        em = load_profile(em_spec).error_model()
    elif isinstance(em_spec, dict):
        em = ImuErrorModel.from_dict(em_spec)
    else:
        raise ConfigError("error_model", em_spec, "a sensor profile name or an [error_model] table")
    site = spec.get("site")
    lla = None
    if site is not None:
        # validated as every config table is; no key defaults (a log's site is its own)
        for k in ("lat_deg", "lon_deg", "alt_m"):
            if isinstance(site, dict) and k not in site:
                raise ConfigError(f"site.{k}", None, "a number (the log's site has no default)")
        where = from_dict(LogSite, site, "site.")
        lla = (np.deg2rad(where.lat_deg), np.deg2rad(where.lon_deg), where.alt_m)
    vehicle = spec.get("vehicle", {})
    if not isinstance(vehicle, dict):
        raise ConfigError("vehicle", vehicle, "a [vehicle] table")
    aid_config_from_vehicle(vehicle, f"{spec_path}: vehicle")  # each key checked, here
    log = ins_io.read_csv_log(
        imu_path,
        columns,
        kind=spec["sample_kind"],
        rate_hz=spec.get("rate_hz"),
        site_lla=lla,
        error_model=em,
        max_gap_s=max_gap_s,
        rate_tol=ins_io.RATE_TOL if rate_tol is None else rate_tol,
    )
    return dataclasses.replace(log, meta={**log.meta, "vehicle": vehicle}) if vehicle else log


def _aux_from_files(folder: Path, aids: str) -> dict[str, Any]:
    """Odometer, GNSS and mark logs beside the IMU log, for the aids that need them."""
    from ins import aids as aids_mod

    names = aids_mod.parse_aids(aids)
    aux: dict[str, Any] = {}
    for aid, key, name, read in (
        ("odo", "odometer", "odometer.csv", aids_mod.read_odometer_csv),
        ("gnss", "gnss", "gnss.csv", aids_mod.read_gnss_csv),
        ("mark", "mark", "mark.csv", aids_mod.read_mark_csv),
    ):
        if aid in names:
            path = folder / name
            if not path.is_file():
                raise FileNotFoundError(f"aid {aid!r} needs {name} beside the log ({path})")
            aux[key] = read(path)
    return aux
