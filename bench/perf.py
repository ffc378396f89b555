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


def run(out: Path, quick: bool = False) -> dict[str, Any]:
    """Run every benchmark and write ``out`` (JSON) atomically."""
    from bench.versions import versions

    result: dict[str, Any] = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), **versions()},
        "quick": quick,
        "drive": drive_rate(quick),
        "trial": trial_rate(quick),
        "strapdown": strapdown_rate(50_000 if quick else 200_000),
        "filter": filter_rate(quick),
        "targets": {"trial_vs_floor": 0.8, "filter_samples_per_s": 100_000},
    }
    write_json(out, result)
    return result
