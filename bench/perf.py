"""``insbench perf``: the benchmarks, written to ``results/perf.json``.

Speed is measured here, never in timed tests. Each figure is the best of a few repeats
on one core (numba compiled first; MuJoCo single-threaded):

``drive``       wall time and real-time factor of simulating ``triangle-3``, beside the bare
                ``mj_step`` floor on the same model for the same steps (same process);
``trial``       the whole trial (drive, sensor chain, navigation, scoring, no files);
``strapdown``   mechanization samples/s (whole-log numba loop);
``filter``      the 15-state error-state filter, covariance propagated at every sample.
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from ins.atomic import write_json


def _best(fn: Any, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def strapdown_rate(n: int = 200_000, repeats: int = 3) -> dict[str, float]:
    """Samples/s of :func:`ins.strapdown.integrate` on a static 20 Hz log."""
    from ins import earth, strapdown

    lat = np.deg2rad(37.2833)
    t = (np.arange(n) + 1) / 20.0
    gyro = np.tile(earth.omega_ie_n(lat), (n, 1))
    accel = np.tile(-earth.gravity_n(lat, 50.0), (n, 1))

    def go() -> None:
        strapdown.integrate(t, gyro, accel, lat, 0.0, 50.0, np.zeros(3), [1.0, 0, 0, 0], t0=0.0)

    go()
    return {"samples": n, "samples_per_s": n / _best(go, repeats)}


def drive_rate(quick: bool) -> dict[str, Any]:
    """Real-time factor of the drive against the bare mj_step floor."""
    from bench import sim
    from bench.scenario import load_scenario

    sets = ["drive.laps=1"] if quick else []
    return sim.measure_speed(load_scenario("triangle-3", sets), 1)


def trial_rate(quick: bool) -> dict[str, float]:
    """Wall time and real-time factor of a whole in-memory trial."""
    from bench import trial
    from bench.scenario import load_scenario

    s = load_scenario("triangle-3", ["drive.laps=1"] if quick else [])
    t0 = time.perf_counter()
    r = trial.run_trial(s, 1, None, figures=False, progress=lambda f: None)
    wall = time.perf_counter() - t0
    sim_s = float(r.truth.t[-1])
    return {"wall_s": wall, "sim_s": sim_s, "real_time_factor": sim_s / wall}


def filter_rate(quick: bool) -> dict[str, Any]:
    """Samples/s of the 15-state filter with covariance propagation at every sample."""
    from ins import errorstate

    return dict(errorstate.bench_speed(n=50_000 if quick else 200_000))


def run(out: Path, quick: bool = False, progress: Any = None) -> dict[str, Any]:
    """Run every benchmark and write ``out`` (JSON) atomically.

    ``progress`` (fraction in [0, 1]) is called as each benchmark ends, weighted by its
    measured share of the run (drive 14 s, trial 6 s, strapdown 0.3 s, filter 32 s).
    """
    from bench.progress import stages
    from bench.versions import versions

    benches = (
        ("drive", lambda: drive_rate(quick), 14.0),
        ("trial", lambda: trial_rate(quick), 6.0),
        ("strapdown", lambda: strapdown_rate(50_000 if quick else 200_000), 0.3),
        ("filter", lambda: filter_rate(quick), 32.0),
    )
    tick = stages(progress, [w for *_, w in benches])
    result: dict[str, Any] = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), **versions()},
        "quick": quick,
    }
    for name, bench, _ in benches:
        result[name] = bench()
        tick()
    result["targets"] = {"trial_vs_floor": 0.8, "filter_samples_per_s": 100_000}
    write_json(out, result)
    return result


def summary_line(result: dict[str, Any]) -> str:
    """One line of the headline numbers of :func:`run`'s result."""
    d, f = result["drive"], result["filter"]
    return (
        f"drive {d['rtf']:.1f}x real time ({d['floor_fraction']:.2f} of the bare mj_step "
        f"floor's {d['floor_rtf']:.1f}x), trial {result['trial']['real_time_factor']:.1f}x, "
        f"strapdown {result['strapdown']['samples_per_s'] / 1e6:.2f} M samples/s, filter "
        f"{f['propagate_samples_per_s'] / 1e3:.0f} k samples/s "
        f"({f['nhc+odo_samples_per_s'] / 1e3:.0f} k with an NHC and an odometer)"
    )
