"""``insbench figures``: regenerate the figures in ``results/`` from seeded runs.

=====================  ===========================================================
``track.png``          the driven path of ``triangle-3`` over the planned course
``imu_raw.png``        the raw 20 Hz gyro and accelerometer samples of that run
                       (the paper's Fig. 3), ``paper`` profile
``allan_paper.png``    Allan deviation per axis of a long static ``paper`` run
                       beside the profile's error model
``allan_hg4930.png``   the same for the tactical-grade profile
``prefilter_fig4.png`` the yaw gyro before and after the pre-filter, with the
                       integrated angle of every corner (the paper's Fig. 4)
``updates.png``        what each aid's updates did to the heading and the position on
                       ``triangle-3-stops`` with ``zupt+nhc+odo``, beside the heading
                       error and the filter's heading 1-sigma
=====================  ===========================================================
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def static_samples(profile_name: str, duration_s: float, seed: int, dt: float = 0.002) -> Any:
    """Return the samples of a level IMU at rest at the default site (no MuJoCo needed)."""
    from bench import inertial
    from bench.scenario import SiteConfig
    from bench.sensors import chain, profile

    site = SiteConfig()
    lla = np.array([np.deg2rad(site.lat_deg), np.deg2rad(site.lon_deg), site.alt_m])
    prof = profile.load_profile(profile_name, dt)
    true = inertial.static_imu(lla, np.array([1.0, 0.0, 0.0, 0.0]), duration_s, dt)
    return prof, chain.run_chain(prof, true, seed)


def make_figures(
    out: Path, seed: int = 1, allan_s: float = 3600.0, progress: Any = None
) -> dict[str, str]:
    """Write every figure of the module docstring into ``out``; returns their paths.

    ``progress`` (fraction in [0, 1]) is called as each run behind a figure ends, weighted
    by its cost: a drive's simulated seconds, a static Allan run's over 50 (measured: 8-10 s
    for each drive and its navigation, 2.4-3.3 s for each static hour).
    """
    from bench import trial
    from bench.plot_imu import plot_allan
    from bench.progress import stages
    from bench.scenario import load_scenario

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, str] = {}
    tick = stages(progress, [124.4, 133.6, allan_s / 50, allan_s / 50, 124.4])  # see above
    r = trial.run_trial(
        load_scenario("triangle-3"), seed, None, figures=False, progress=lambda f: None
    )
    from bench.course import Course
    from bench.plot_imu import plot_raw_imu
    from bench.plot_track import plot_track

    tick()
    s = load_scenario("triangle-3")
    paths["track"] = str(plot_track(out / "track.png", r.truth, Course(s.course)))
    paths["imu_raw"] = str(
        plot_raw_imu(
            out / "imu_raw.png",
            r.samples,
            title="triangle-3, paper profile: raw 20 Hz samples (cf. Fig. 3)",
        )
    )
    stops = trial.run_trial(
        load_scenario("triangle-3-stops", ["nav.aids=zupt+nhc+odo"]), seed, None,
        figures=False, progress=lambda f: None,
    )  # fmt: skip
    paths["updates"] = str(
        trial.write_updates_figure(
            out / "updates.png", stops.nav, stops.truth.t, stops.truth.rpy[:, 2]
        )
    )
    tick()
    for name in ("paper", "hg4930"):
        prof, samples = static_samples(name, allan_s, seed)
        paths[f"allan_{name}"] = str(plot_allan(out / f"allan_{name}.png", samples, prof))
        tick()
    from ins.prefilter import plot_prefilter_effect

    fx = prefilter_effect(seed)
    paths["prefilter"] = str(
        plot_prefilter_effect(out / "prefilter_fig4.png", fx["t"], fx["raw"], fx["compensated"])
    )
    tick()
    return paths


def prefilter_effect(seed: int = 1, scenario: str = "triangle-3") -> dict[str, Any]:
    """Run the paper's Fig. 4 experiment: the yaw gyro before and after the pre-filter.

    The warm-up model of the z gyro is fitted (LM, eq. 1) on the 15 s standstill, and the
    pre-filter (eq. 9-12) runs over the whole record with that bias model. Returns the
    stamps, raw and compensated yaw rates (rad/s, NED yaw rate ~ body z rate for a level
    car) and the integrated angle of every corner, raw and compensated (deg).
    """
    from bench import trial
    from bench.scenario import load_scenario
    from ins import calibrate, prefilter

    s = load_scenario(scenario)
    bench = trial.run_bench(s, seed, progress=lambda f: None)
    smp = bench.samples
    t = smp.t
    dt = 1.0 / smp.rate_hz
    w = t <= s.drive.standstill_s
    lat = float(bench.truth.site_lla[0])
    fit = calibrate.fit_axes(
        t[w], smp.gyro[w] - _earth_rate_b(bench, lat), unresolved="constant"
    ).fits[2]
    res = prefilter.prefilter_from_fit(
        smp.gyro[:, 2], dt, fit, bench.error_model, "gyro", 2, t0_on=float(t[0])
    )
    raw, comp = smp.gyro[:, 2], res.compensated
    segs = prefilter.turn_segments(np.rad2deg(comp), 10.0, 2.0)
    return {
        "t": t,
        "raw": raw,
        "compensated": comp,
        "corners_raw_deg": prefilter.segment_integrals(dt, np.rad2deg(raw), segs),
        "corners_compensated_deg": prefilter.segment_integrals(dt, np.rad2deg(comp), segs),
    }


def _earth_rate_b(bench: Any, lat: float) -> np.ndarray:
    """Earth rate in body axes at the start (the standstill's true gyro signal)."""
    from ins import attitude, earth

    return attitude.quat_rotate(attitude.quat_conj(bench.truth.q_nb[0]), earth.omega_ie_n(lat))
