"""Monte Carlo: many seeds of one scenario, several aid sets, on a local process pool.

Each seed is driven and sensed once (:func:`bench.trial.run_bench`); every aid set then
navigates the same samples, so aid sets are compared on identical physics and sensor
errors. A seed's result is written atomically to ``DIR/trials/seed-NNNN.json`` as soon as
it is done, and a rerun skips seeds already there (resume after a kill) when their
:func:`fingerprint` (scenario, profile file, code) matches; otherwise they are run again.
A failed seed or Ctrl-C stops the run promptly: the seeds not yet started are dropped, and
those that finish meanwhile are written before the error goes on.

Consistency: with ``nees=True`` each trial also returns, per aid set, the normalised
estimation error squared of the position, velocity and attitude blocks at every scored
epoch, ``e_k^T P_k^-1 e_k`` with the truth error ``e_k`` and the filter's covariance
``P_k``, and the NIS of every measurement. Averaged over N seeds, N * NEES is chi-square
with 3N degrees of freedom for a consistent filter; :func:`band_fraction` gives the share
of epochs inside the two-sided 95 % band. The NIS tests the innovations' size; their
lag-1 correlation, pooled over the seeds (``ins.aids.lag1_correlation``), tests their
whiteness.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2
from scipy.stats import t as student_t

from bench.config import BenchFailure
from ins.atomic import write_json
from ins.errors import NavigationDiverged

BLOCKS = {"position": slice(0, 3), "velocity": slice(3, 6), "attitude": slice(6, 9)}
#: a diagnostic beside the blocks: the velocity NEES in rotation-consistent coordinates
#: (:func:`rotation_consistent_velocity`)
VELOCITY_RC = "velocity_rotation_consistent"
#: diagnostics per axis, ``e_i^2 / P_ii`` (1 dof; :func:`axis_errors`): position and
#: velocity along the estimated track, across it (to the right) and down; attitude about
#: the estimate's body axes
AXES = {
    "position": ("along", "across", "down"),
    "velocity": ("along", "across", "down"),
    "attitude": ("roll", "pitch", "yaw"),
}
AXIS_SERIES = tuple(f"{b}_{a}" for b, names in AXES.items() for a in names)
#: true horizontal speed below which an epoch counts as at rest (per-axis split), m/s
REST_SPEED_M_S = 0.005
#: horizontal speed from which the track frame follows the estimated velocity (slower:
#: the estimated heading), and the true one from which an epoch counts as moving, m/s
MOVING_SPEED_M_S = 0.3


def truth_at(truth: Any, t: np.ndarray) -> np.ndarray:
    """Truth navigation state (m, 10) [lat, lon, h, v_n, q_nb] at stamps ``t`` (m,) s.

    Linear interpolation between the physics-rate samples (``truth.t = k dt``), the
    quaternion normalised after interpolating (sign-aligned): the nav stamps carry the
    anti-alias group delay and fall between physics samples.
    """
    t = np.asarray(t, float)
    u = t / truth.dt
    k0 = np.clip(np.floor(u).astype(int), 0, len(truth.t) - 2)
    a = np.clip(u - k0, 0.0, 1.0)[:, None]
    k1 = k0 + 1
    lla = truth.lla[k0] * (1 - a) + truth.lla[k1] * a
    v = truth.v_n[k0] * (1 - a) + truth.v_n[k1] * a
    q0, q1 = truth.q_nb[k0], truth.q_nb[k1]
    q1 = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0, -q1, q1)
    q = q0 * (1 - a) + q1 * a
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.hstack([lla, v, q])


def rotation_consistent_velocity(
    v_hat_n: np.ndarray, v_n: np.ndarray, e: np.ndarray, P: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity error (..., 3) and its covariance (..., 3, 3) with the heading error taken out.

    ``e`` (..., >= 9) and ``P`` (..., n, n) the filter's error
    (``ins.errorstate.error_between``: additive ``v_hat - v``, attitude error psi with
    ``C_true = R(psi) C_hat``) and covariance; leading axes are epochs.
    Returns ``v_hat - R_D(-psi_D) v``, the truth's velocity turned into the estimate's
    heading, and ``T P T^T`` with ``T = I + (e_D x v_hat)`` in the psi_D column, its first
    order. The two differ from the additive error only at second order: by ``v psi_D^2/2``
    along the track, which is 0.03 m/s after the paper IMU's 7 deg of heading drift. The
    filter's heading-frame reset keeps its covariance in these coordinates
    (``ins.errorstate.reset_frame``). ``P`` is the linear covariance: without the second
    order that the filter's reported velocity covariance may add
    (``ins.aids.NavResult.velocity_second_order``), which this error takes out.
    """
    from ins.attitude import dcm_from_rotvec

    v_hat_n = np.asarray(v_hat_n, float)
    e = np.asarray(e, float)
    P = np.asarray(P, float)
    psi_d = np.zeros(e.shape[:-1] + (3,))
    psi_d[..., 2] = -e[..., 8]
    turned = np.einsum("...ij,...j->...i", dcm_from_rotvec(psi_d), np.asarray(v_n, float))
    T = np.zeros(e.shape[:-1] + (3, P.shape[-1]))
    T[..., :, 3:6] = np.eye(3)
    T[..., 0, 8], T[..., 1, 8] = -v_hat_n[..., 1], v_hat_n[..., 0]
    return v_hat_n - turned, T @ P @ np.swapaxes(T, -1, -2)


def axis_errors(x_hat: np.ndarray, e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Normalised squared errors ``e_i^2 / P_ii`` (..., 9) per axis, in :data:`AXIS_SERIES` order.

    ``x_hat`` (..., 10) the estimate, ``e`` and ``P`` its error
    (``ins.errorstate.error_between``) and covariance (>= 9); leading axes are epochs.
    Position and velocity are resolved along the estimated track
    (the estimate's horizontal velocity, or its heading below :data:`MOVING_SPEED_M_S`),
    across it and down: the axes the filter's covariance lies along, narrow along the
    track where the odometer holds the speed, long across it where the heading is
    unobserved. (Along the true track instead, a heading error tilts the long axis into
    it and hides an error along it.) The attitude error is resolved about the estimate's
    body axes, ``C_bn psi``. A consistent filter gives 1 on average on every axis; the
    blocks' NEES hide an axis that is off when another is off the other way.
    """
    from ins.attitude import dcm_from_quat

    x_hat = np.asarray(x_hat, float)
    e = np.asarray(e, float)
    P = np.asarray(P, float)
    C = dcm_from_quat(x_hat[..., 6:10])
    vh = np.zeros(x_hat.shape[:-1] + (3,))
    vh[..., :2] = x_hat[..., 3:5]
    heading = np.zeros_like(vh)
    heading[..., :2] = C[..., :2, 0]
    moving = np.hypot(vh[..., 0], vh[..., 1]) >= MOVING_SPEED_M_S
    a = np.where(moving[..., None], vh, heading)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    T = np.zeros(vh.shape[:-1] + (3, 3))
    T[..., 0, :] = a
    T[..., 1, 0], T[..., 1, 1] = -a[..., 1], a[..., 0]
    T[..., 2, 2] = 1.0
    out = np.empty(x_hat.shape[:-1] + (9,))
    blocks = ((slice(0, 3), T), (slice(3, 6), T), (slice(6, 9), np.swapaxes(C, -1, -2)))
    for j, (sl, R) in enumerate(blocks):
        ej = np.einsum("...ij,...j->...i", R, e[..., sl])
        var = np.einsum("...ij,...jk,...ik->...i", R, P[..., sl, sl], R)
        out[..., 3 * j : 3 * j + 3] = ej**2 / var
    return out


def nees_series(bench: Any, run: Any, stride: int = 1) -> dict[str, np.ndarray]:
    """Per-epoch NEES of the position, velocity and attitude blocks (epochs ``stride`` apart).

    Also the diagnostic :data:`VELOCITY_RC` (:func:`rotation_consistent_velocity`), the
    per-axis :data:`AXIS_SERIES` (:func:`axis_errors`) and ``speed_m_s``, the true
    horizontal speed. All epochs at once.
    """
    from ins import errorstate
    from ins.kalman import normalised_squares
    from ins.measurements import velocity_second_order_covariance

    res = run.extras["result"]
    if res.P is None:
        raise ValueError("nees_series: the run kept no covariance (record_cov)")
    sol = res.solution
    idx = np.flatnonzero(sol.t >= run.t_start - 1e-9)[::stride]
    x_truth = truth_at(bench.truth, sol.t[idx])
    x_hat = sol.states[idx]
    P = res.P[idx]
    zeros = np.zeros((len(idx), 6))
    e = errorstate.error_between(x_hat, zeros, x_truth, zeros)
    out = {name: normalised_squares(e[:, sl], P[:, sl, sl]) for name, sl in BLOCKS.items()}
    P9 = P[:, :9, :9]
    if res.velocity_second_order:
        P9 = P9.copy()
        P9[:, 3:6, 3:6] -= velocity_second_order_covariance(x_hat[:, 3:6], P9[:, 6:9, 6:9])
    ev, Pv = rotation_consistent_velocity(x_hat[:, 3:6], x_truth[:, 3:6], e, P9)
    out[VELOCITY_RC] = normalised_squares(ev, Pv)
    axes = axis_errors(x_hat, e, P)
    for k, name in enumerate(AXIS_SERIES):
        out[name] = axes[:, k]
    out["speed_m_s"] = np.hypot(x_truth[:, 3], x_truth[:, 4])
    out["t"] = sol.t[idx]
    return out


def fingerprint(scenario: Any) -> str:
    """Short hash of what a seed's result depends on: the scenario, the code, the libraries.

    The scenario as TOML, the sensor profile's file, the sources of ``ins``, ``bench`` and
    ``models``, and the versions of Python, MuJoCo, numpy, scipy and numba
    (:func:`bench.versions.versions`): a resumed run reuses a stored seed only when all of
    them are unchanged.
    """
    import hashlib

    from bench.config import dumps_toml, to_dict
    from bench.sensors.profile import profile_path
    from bench.versions import versions

    h = hashlib.sha256(dumps_toml(to_dict(scenario)).encode())
    h.update(json.dumps(versions(), sort_keys=True).encode())
    prof = profile_path(scenario.sensor.profile)
    if prof is not None:
        h.update(prof.read_bytes())
    root = Path(__file__).resolve().parents[1]
    for pkg in ("ins", "bench", "models"):
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix in (".py", ".xml", ".toml"):
                h.update(f.relative_to(root).as_posix().encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


class SeedFailed(BenchFailure):
    """One seed of a Monte Carlo could not give a valid result: names the seed (and aid set)."""

    def __init__(self, seed: int, detail: str):
        self.seed, self.detail = seed, detail
        super().__init__(f"seed {seed}: {detail}")

    def __reduce__(self):  # noqa: ANN204 - across the process pool
        return type(self), (self.seed, self.detail)


#: the metrics key of a navigation that diverged (:func:`run_seed`): the time, s
DIVERGED = "diverged_at_s"


def run_seed(args: tuple[Any, int, Sequence[str], bool]) -> dict[str, Any]:
    """One seed: drive and sense once, navigate with every aid set; plain-data result.

    A failure of the drive raises :class:`SeedFailed`, naming the seed. A navigation that
    diverges (``ins.errors.NavigationDiverged``) is that aid set's result: its metrics hold
    only ``diverged_at_s``, and :func:`summarise` counts it (:data:`DIVERGED`).
    """
    from bench import trial

    scenario, seed, aid_sets, nees = args
    try:
        bench = trial.run_bench(scenario, seed, progress=lambda f: None)
    except BenchFailure as exc:
        raise SeedFailed(seed, str(exc)) from exc
    out: dict[str, Any] = {"seed": seed, "aids": {}}
    for aids in aid_sets:
        try:
            run = trial.navigate_bench(bench, aids, record_cov=nees and aids != "none")
        except NavigationDiverged as exc:  # a result of that aid set, not a failed seed
            out["aids"][aids] = {"metrics": {DIVERGED: exc.time_s, "aids": aids, "seed": seed}}
            continue
        entry: dict[str, Any] = {"metrics": trial.score_run(bench, run, aids)}
        if nees and aids != "none":
            series = nees_series(bench, run, stride=2)
            entry["nees"] = {k: v.tolist() for k, v in series.items()}
            inn = run.extras["result"].innovations
            entry["nis"] = {}
            for name, u in inn.summary().items():
                sel = inn.of(name)
                entry["nis"][name] = {"t": sel.t.tolist(), "nis": sel.nis.tolist(),
                                      "dim": u["dim"], "lag1": list(inn.lag1_sums(name))}
                if u["dim"] > 1:  # each component's size and whiteness
                    entry["nis"][name]["components"] = [
                        {"z2": list(z2), "lag1": list(inn.lag1_sums(name, i))}
                        for i, z2 in enumerate(inn.component_sums(name))
                    ]
        out["aids"][aids] = entry
    return out


def seed_file(out: str | Path, seed: int) -> Path:
    """Where :func:`run_mc` keeps one seed's result under ``out``: ``trials/seed-NNNN.json``."""
    return Path(out) / "trials" / f"seed-{seed:04d}.json"


class OtherConfiguration(ValueError):
    """:func:`run_mc`'s folder holds seeds of another configuration (``detail``: the keys)."""

    def __init__(self, out: Path | str, detail: str) -> None:
        self.out, self.detail = Path(out), detail
        super().__init__(
            f"{out} holds seeds run with another configuration ({detail}): "
            "expected a new folder, or replace=True to delete them"
        )


def _other_configuration(out: Path, text: str) -> str:
    """Say what differs from ``text`` in ``out/config.toml`` where seeds ran with it ('' if none).

    Empty when the folder has no seed file or no ``config.toml`` (a folder of an older
    insbench: its seeds' fingerprints still keep another scenario's results from reuse).
    """
    import tomllib

    from bench.config import flat_diff

    path = out / "config.toml"
    if not path.is_file() or not any((out / "trials").glob("seed-*.json")):
        return ""
    old = path.read_text()
    if old == text:
        return ""
    try:
        diff = flat_diff(tomllib.loads(old), tomllib.loads(text))
    except tomllib.TOMLDecodeError:
        return f"{path} is not TOML"
    shown = ", ".join(f"{k} = {a!r} there, {b!r} here" for k, a, b in diff[:3])
    more = f" and {len(diff) - 3} more" if len(diff) > 3 else ""
    return shown + more  # '' where only the writing differs (an older insbench's TOML)


def clear_run(out: Path) -> None:
    """Delete what :func:`run_mc` and ``insbench mc`` write in ``out``; nothing else."""
    for f in (
        [*(out / "trials").glob("seed-*.json"), *out.glob("consistency_*.png")]
        + [out / n for n in ("config.toml", "summary.json", "summary.md")]
    ):
        f.unlink(missing_ok=True)


def run_mc(
    scenario: Any,
    seeds: Sequence[int],
    aid_sets: Sequence[str],
    out: Path | None = None,
    *,
    workers: int | None = None,
    nees: bool = False,
    progress: Callable[[float], None] | None = None,
    replace: bool = False,
) -> list[dict[str, Any]]:
    """Run ``seeds`` of ``scenario`` with every aid set; results in seed order.

    With ``out``: each seed's result in :func:`seed_file` as it finishes, and the resolved
    scenario the seeds ran with in ``out/config.toml`` (which ``insbench compare`` diffs).
    A folder is one configuration's: where ``out`` holds seeds run with another one (its
    ``config.toml`` differs), :class:`OtherConfiguration` names the keys that differ, unless
    ``replace``, which first deletes what that run left there (:func:`clear_run`). Seeds of
    the same configuration are reused where their code and libraries are unchanged too.
    """
    scenario.check_navigation_windows()
    done: dict[int, dict[str, Any]] = {}
    todo = list(seeds)
    stamp = fingerprint(scenario)
    if out is not None:
        from bench.config import dumps_toml, to_dict
        from ins.atomic import write_text

        text = dumps_toml(to_dict(scenario))
        stale = _other_configuration(Path(out), text)
        if stale:
            if not replace:
                raise OtherConfiguration(out, stale)
            clear_run(Path(out))
        (Path(out) / "trials").mkdir(parents=True, exist_ok=True)
        write_text(Path(out) / "config.toml", text)  # what the seeds ran with
        for s in list(todo):
            f = seed_file(out, s)
            if f.is_file():
                try:
                    r = json.loads(f.read_text())
                    stored = r["aids"]
                except (ValueError, KeyError, TypeError):
                    continue  # not a seed result (written over by hand?): run it again
                if r.get("fingerprint") != stamp or not set(aid_sets) <= set(stored):
                    continue  # another scenario or version, or an aid set it lacks
                if not nees or all("nees" in stored[a] for a in aid_sets if a != "none"):
                    done[s] = r
                    todo.remove(s)
    workers = workers or min(len(todo), os.cpu_count() or 1) or 1
    jobs = [(scenario, s, tuple(aid_sets), nees) for s in todo]
    total = len(seeds)
    if progress:
        progress(len(done) / total)

    def keep(r: dict[str, Any]) -> None:
        r["fingerprint"] = stamp
        done[r["seed"]] = r
        if out is not None:
            write_json(seed_file(out, r["seed"]), r)
        if progress:
            progress(len(done) / total)

    if workers == 1 or len(jobs) < 2:
        for job in jobs:
            keep(run_seed(job))
        return [done[s] for s in seeds]
    with ProcessPoolExecutor(workers) as pool:
        futures = [pool.submit(run_seed, job) for job in jobs]
        try:
            for f in as_completed(futures):  # each seed kept as it finishes, in any order
                keep(f.result())
        except BaseException:
            # A failed seed or Ctrl-C: the seeds not yet started are dropped, and those
            # under way finish (a terminal's Ctrl-C interrupts them too); what finished is
            # kept before the error goes on, so a rerun resumes from there.
            pool.shutdown(wait=True, cancel_futures=True)
            for f in futures:
                if f.done() and not f.cancelled() and f.exception() is None:
                    r = f.result()
                    if r["seed"] not in done:
                        keep(r)
            raise
    return [done[s] for s in seeds]


def band_fraction(values: np.ndarray, dof: int, runs: int, p: float = 0.95) -> float:
    """Share of epochs whose run-averaged NEES/NIS (rows: epochs) lies in the two-sided band."""
    lo, hi = chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * runs) / runs
    v = np.asarray(values, float)
    return float(np.mean((v >= lo) & (v <= hi)))


#: coverage of the mean NEES/NIS's interval over the seeds (:func:`mean_interval`)
MEAN_LEVEL = 0.95


def mean_interval(per_run: np.ndarray, level: float = MEAN_LEVEL) -> tuple[float, float] | None:
    """Student-t interval (lo, hi) of the mean NEES/NIS from each run's own mean (runs, epochs).

    The runs are independent draws (one seed each) and the epochs of one run are not: a
    run's constant errors (scale factors, misalignments, the heading's first draw) keep its
    NEES high or low at every epoch. So the mean's uncertainty is that of the mean of the
    runs' own means, ``t(level, runs - 1) s / sqrt(runs)`` with their standard deviation
    ``s``: an interval that excludes the degrees of freedom says the filter's covariance is
    off beyond the draw of these seeds; one that holds them, that another draw could sit on
    either side. (A bootstrap of the band fraction itself is biased low: each resample's
    average scatters about the observed one as that scatters about the truth, twice the
    variance against the band.) None for fewer than two runs.
    """
    v = np.asarray(per_run, float)
    if v.ndim != 2 or v.shape[1] < 1:
        raise ValueError(f"per_run: shape {v.shape}, expected (runs, epochs), epochs >= 1")
    runs = v.shape[0]
    if runs < 2:
        return None
    m = v.mean(axis=1)
    half = float(student_t.ppf(0.5 + level / 2.0, runs - 1) * m.std(ddof=1) / np.sqrt(runs))
    return float(m.mean()) - half, float(m.mean()) + half


def nis_epochs(
    per: Sequence[dict[str, Any]], per_spacing: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Run-averaged NIS of one measurement type at common epochs: times (e,) s, NIS (e,).

    ``per``: one entry per run, ``{"t": [...], "nis": [...]}`` (a rejected update's NIS is
    stored negative; its size counts). The epochs lie on a grid ``per_spacing`` to the
    type's update spacing (the median gap between consecutive updates, pooled over the
    runs), from the first update to one spacing after the last. At each, every run
    contributes its latest update if that is less than one spacing old; an epoch where
    some run has none (it has not stopped yet, say) is left out. So an average is over the
    runs at the same time, as the NEES is. The k-th update of each run instead would pair
    the first update of one run's stop with the last of another's wherever their counts
    differ, and a trend within the stops would average away.
    """
    grid, vals = nis_epoch_values(per, per_spacing)
    return grid, vals.mean(axis=0) if vals.size else np.zeros(0)


def nis_epoch_values(
    per: Sequence[dict[str, Any]], per_spacing: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`nis_epochs` before the average: times (e,) s and each run's NIS (runs, e)."""
    from ins.aids import latest_within
    ts = [np.asarray(x["t"], float) for x in per]
    if not ts or any(t.size == 0 for t in ts):
        return np.zeros(0), np.zeros((len(ts), 0))
    gaps = np.concatenate([np.diff(t) for t in ts])
    gaps = gaps[gaps > 0]
    width = float(np.median(gaps)) if gaps.size else 1.0
    t0, t1 = min(float(t[0]) for t in ts), max(float(t[-1]) for t in ts)
    step = width / per_spacing
    grid = t0 + np.arange(int(np.ceil((t1 - t0 + width) / step - 1e-6))) * step
    vals = np.empty((len(ts), grid.size))
    ok = np.ones(grid.size, bool)
    tol = 1e-6 * width  # stamps on the grid count as at it
    for i, (t, x) in enumerate(zip(ts, per, strict=True)):
        jc, fresh = latest_within(grid, t, width, tol)
        ok &= fresh
        vals[i] = np.abs(np.asarray(x["nis"], float))[jc]
    return grid[ok], vals[:, ok]


#: names of :func:`speed_regimes`' epoch classes
REGIMES = ("moving", "rest", "between")


def speed_regimes(nees: list[dict[str, Any]], n: int) -> dict[str, np.ndarray] | None:
    """Masks (n,) of the first ``n`` epochs by the runs' true speed (``speed_m_s``).

    ``moving``: from :data:`MOVING_SPEED_M_S` on every run; ``rest``: below
    :data:`REST_SPEED_M_S` on every run; ``between``: the others (starting, stopping, or
    runs that disagree). They partition the epochs. None when a run lacks the speed
    (results from before it was recorded).
    """
    if not nees or any("speed_m_s" not in r for r in nees):
        return None
    speed = np.array([r["speed_m_s"][:n] for r in nees])
    moving = np.all(speed >= MOVING_SPEED_M_S, axis=0)
    rest = np.all(speed < REST_SPEED_M_S, axis=0)
    return {"moving": moving, "rest": rest, "between": ~(moving | rest)}


def axis_summary(nees: list[dict[str, Any]], p: float = 0.95) -> dict[str, Any]:
    """Per axis (:data:`AXIS_SERIES`) over the runs' ``nees`` series: where the error lies.

    For each axis the mean of the run-averaged ``e^2 / P`` over all epochs (with its
    interval over the runs, :func:`mean_interval`) and over each of :func:`speed_regimes`'
    classes (``moving``, ``rest``, ``between``: None where a class has no epoch), each 1 for
    a consistent filter, and the share of epochs inside the
    two-sided band (1 dof). Empty when a run lacks them (results from before they were
    recorded).
    """
    if not nees or any(any(k not in r for k in AXIS_SERIES) for r in nees):
        return {}
    n = min(len(r["t"]) for r in nees)
    regimes = speed_regimes(nees, n)
    if regimes is None:
        return {}

    def mean(v: np.ndarray, m: np.ndarray) -> float | None:
        return float(np.mean(v[m])) if m.any() else None

    out: dict[str, Any] = {}
    for name in AXIS_SERIES:
        per_run = np.array([r[name][:n] for r in nees])
        avg = per_run.mean(axis=0)
        out[name] = {
            "mean": float(np.mean(avg)),
            "mean_interval": mean_interval(per_run),
            **{r: mean(avg, regimes[r]) for r in REGIMES},
            "band_fraction": band_fraction(avg, 1, len(nees), p),
        }
    out["epochs"] = {"all": n, **{r: int(regimes[r].sum()) for r in REGIMES}}
    return out


def _updates_summary(per_seed: list[Any]) -> dict[str, Any]:
    """Over the seeds, per aid type: what its updates did (``metrics.json``'s ``updates``).

    The net heading change's mean and rms over the seeds (deg), the medians of its summed
    magnitudes (deg), of the summed horizontal position moves (m) and of the mean NIS.
    """
    if not per_seed or any(u is None for u in per_seed):
        return {}
    out: dict[str, Any] = {}
    for name in per_seed[0]:
        rows = [u[name] for u in per_seed if name in u]
        net = np.array([r["heading_change_deg"] for r in rows])
        out[name] = {
            "heading_change_deg_mean": float(net.mean()),
            "heading_change_deg_rms": float(np.sqrt(np.mean(net**2))),
            "median_heading_change_abs_deg": float(
                np.median([r["heading_change_abs_deg"] for r in rows])
            ),
            "median_position_change_m": float(np.median([r["position_change_m"] for r in rows])),
            "median_mean_nis": float(np.median([r["mean_nis"] for r in rows])),
        }
    return out


def paired_differences(
    results: list[dict[str, Any]], key: str = "final_error_m"
) -> dict[str, dict[str, Any]]:
    """Each aid set (after the first, in run order) against the one before it, seed by seed.

    Per aid set: ``against`` (the previous aid set), the mean and standard error of the
    metric ``key`` less the previous one's over the seeds that have both, how many of them
    it is smaller on, and their count ``n``. A median over a few seeds can order two aid
    sets either way when they differ by less than the spread (the 10 seeds' medians of
    zupt and zupt+nhc did); the paired difference says how sure the order is.
    """
    if not results:
        return {}
    names = list(results[0]["aids"])
    out: dict[str, dict[str, Any]] = {}
    for prev, cur in zip(names, names[1:], strict=False):
        d = np.array(
            [
                r["aids"][cur]["metrics"][key] - r["aids"][prev]["metrics"][key]
                for r in results
                if r["aids"][cur]["metrics"].get(key) is not None
                and r["aids"][prev]["metrics"].get(key) is not None
            ],
            dtype=float,
        )
        out[cur] = {"against": prev, **paired_stats(d)}
    return out


def paired_stats(d: np.ndarray) -> dict[str, Any]:
    """Seed-by-seed differences ``d`` (n,): their mean, standard error, how many are < 0, n."""
    n = int(d.size)
    return {
        "mean": float(d.mean()) if n else float("nan"),
        "se": float(d.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan"),
        "smaller": int(np.sum(d < 0)),
        "n": n,
    }


def component_summary(name: str, per: list[dict[str, Any]], p: float = 0.95) -> dict[str, Any]:
    """Per component of a NIS type, pooled over the runs' ``components`` records.

    For each component (``ins.measurements.TYPE_COMPONENTS``): ``z2``, the mean of ``(y /
    sigma)^2`` over every accepted update of every run (1 expected), and ``lag1``, its
    whiteness test (``ins.aids.lag1_correlation``).
    """
    from ins.aids import lag1_correlation
    from ins.measurements import TYPE_COMPONENTS, TYPE_NAMES

    names = TYPE_COMPONENTS[TYPE_NAMES.index(name)]
    out: dict[str, Any] = {}
    for i, comp in enumerate(names[: len(per[0]["components"])]):
        s = sum(x["components"][i]["z2"][0] for x in per)
        n = sum(x["components"][i]["z2"][1] for x in per)
        out[comp] = {
            "z2": s / n if n else None,
            "lag1": lag1_correlation([x["components"][i]["lag1"] for x in per], p),
        }
    return out


#: the error metrics whose median counts a diverged navigation as the largest error
ERROR_METRICS = ("twodrms_m", "final_error_m", "drift_pct", "max_error_m")


def _median(ms: list[dict[str, Any]], key: str) -> float | None:
    """Median of ``key`` over the seeds' metrics; a diverged seed is the largest error.

    Some seed must have the key (:func:`summarise` asks only for those). None where the
    median falls on diverged seeds (more than half of them diverged). The filter's own
    figures leave diverged seeds out.
    """
    worst = key in ERROR_METRICS
    v = [m[key] if m.get(key) is not None else np.inf for m in ms
         if m.get(key) is not None or (worst and DIVERGED in m)]  # fmt: skip
    med = float(np.median(v))
    return med if np.isfinite(med) else None


def _consistency(runs: list[dict[str, Any]], p: float) -> dict[str, Any]:
    """NEES/NIS summary of one aid set over its runs' entries (``{"nees", "nis"}`` each)."""
    from ins.aids import lag1_correlation

    n = min(len(r["nees"]["t"]) for r in runs)
    regimes = speed_regimes([r["nees"] for r in runs], n) or {}
    cons: dict[str, Any] = {}
    for block in (*BLOCKS, VELOCITY_RC):
        per_run = np.array([r["nees"][block][:n] for r in runs])
        avg = per_run.mean(axis=0)
        cons[block] = {"mean": float(np.mean(avg)),
                       "band_fraction": band_fraction(avg, 3, len(runs), p),
                       "mean_interval": mean_interval(per_run)}  # fmt: skip
        for name, m in regimes.items():  # the same share, epochs split by speed
            cons[block][f"band_fraction_{name}"] = (
                band_fraction(avg[m], 3, len(runs), p) if m.any() else None
            )
    nis_runs = [r["nis"] for r in runs]
    for name in nis_runs[0]:
        per = [x[name] for x in nis_runs if name in x]
        _, per_run = nis_epoch_values(per)
        vals = per_run.mean(axis=0) if per_run.size else np.zeros(0)
        dim = per[0]["dim"]
        cons[f"nis_{name}"] = {
            "mean": float(np.mean(vals)) if vals.size else None, "dim": dim,
            "epochs": int(vals.size),
            "band_fraction": band_fraction(vals, dim, len(per), p) if vals.size else None,
            "mean_interval": mean_interval(per_run) if vals.size else None,
        }  # fmt: skip
        if all("lag1" in x for x in per):  # whiteness, pooled over the seeds
            cons[f"nis_{name}"]["lag1"] = lag1_correlation([x["lag1"] for x in per], p)
        if all("components" in x for x in per):
            cons[f"nis_{name}"]["components"] = component_summary(name, per, p)
    return cons


def summarise(results: list[dict[str, Any]], p: float = 0.95) -> dict[str, Any]:
    """Medians of the metrics per aid set and, where recorded, NEES/NIS band fractions.

    An aid set that diverged on some seeds (:func:`run_seed`) has ``diverged``: those seeds,
    their times and the count of seeds ``of``. Its error medians count them as the largest
    errors (:func:`_median`); its paired differences and its consistency leave them out.

    Each NIS entry also holds ``lag1``, its innovations' whiteness test pooled over the
    seeds (``ins.aids.lag1_correlation``), where the runs recorded it, and for a type of more
    than one component ``components`` (:func:`component_summary`).

    Each mean of the blocks and the NIS types comes with ``mean_interval``, its interval
    over the seeds (:func:`mean_interval`).

    ``paired`` holds :func:`paired_differences` of the final error and of the 2drms.
    """
    keys = ("twodrms_m", "final_error_m", "drift_pct", "predicted_twodrms_m", "max_error_m")
    out: dict[str, Any] = {"seeds": [r["seed"] for r in results], "aids": {}}
    for aids in results[0]["aids"]:
        every = [r["aids"][aids]["metrics"] for r in results]
        summ: dict[str, Any] = {
            f"median_{k}": _median(every, k)
            for k in keys
            if any(m.get(k) is not None for m in every)
        }
        gone = {r["seed"]: m[DIVERGED] for r, m in zip(results, every, strict=True)
                if DIVERGED in m}  # fmt: skip
        if gone:
            summ["diverged"] = {"seeds": list(gone), "at_s": list(gone.values()),
                                "of": len(results)}  # fmt: skip
        runs = [r["aids"][aids] for r in results if DIVERGED not in r["aids"][aids]["metrics"]]
        upd = _updates_summary([e["metrics"].get("updates") for e in runs])
        if upd:
            summ["updates"] = upd
        if runs and "nees" in runs[0]:
            summ["consistency"] = _consistency(runs, p)
            axes = axis_summary([e["nees"] for e in runs], p)
            if axes:
                summ["consistency_axes"] = axes
        out["aids"][aids] = summ
    out["paired"] = {k: paired_differences(results, k) for k in ("final_error_m", "twodrms_m")}
    return out


#: the metrics :func:`compare_runs` pairs seed by seed
COMPARED = ("final_error_m", "twodrms_m", "drift_pct")


def load_trials(out: str | Path) -> list[dict[str, Any]]:
    """Load the seed results that :func:`run_mc` left under ``out`` (:func:`seed_file`), by seed.

    ValueError, naming the folder, if it holds none, and naming the file if one is not a
    seed result.
    """
    d = Path(out) / "trials"
    files = sorted(d.glob("seed-*.json")) if d.is_dir() else []
    if not files:
        raise ValueError(
            f"{out}: no Monte Carlo results; expected {d}/seed-NNNN.json (insbench mc --out)"
        )
    results = []
    for f in files:
        try:
            r = json.loads(f.read_text())
            ok = isinstance(r["seed"], int) and isinstance(r["aids"], dict)
        except (ValueError, KeyError, TypeError):
            ok = False
        if not ok:
            raise ValueError(f"{f}: not a seed result of insbench mc")
        results.append(r)
    return sorted(results, key=lambda r: r["seed"])


def _seed_span(seeds: Sequence[int]) -> str:
    s = sorted(seeds)
    return f"{s[0]}-{s[-1]} ({len(s)})" if len(s) > 1 else str(s[0])


def compare_runs(
    base: list[dict[str, Any]], new: list[dict[str, Any]], p: float = 0.95
) -> dict[str, Any]:
    """Two Monte Carlo runs (:func:`load_trials`) seed by seed: what a change buys.

    Over the seeds both runs hold and the aid sets both ran (in ``base``'s order): each
    metric of :data:`COMPARED` as both medians and the paired difference ``new - base``
    (:func:`paired_stats`: a change smaller than the seeds' spread still shows here; the
    seeds' own values in ``per_seed``), and,
    where both recorded NEES/NIS, each block's and measurement type's band fraction and
    mean on either side (:func:`summarise`). ``same_drives`` counts the seeds whose drive
    is the same in both (equal distance driven: a change of the filter or the aids keeps
    it; one of the car, the course or the seed does not), ``same_results`` those whose
    stored results are of the same scenario and code (:func:`fingerprint`), an aid set's
    ``diverged`` how many seeds its navigation diverged on in either run (where any did;
    its paired rows leave them out), and
    ``versions_base`` / ``versions_new`` how many fingerprints each run's seeds carry (more
    than one: a folder rerun with other settings and stopped before it ended). ValueError when
    the runs share no seed or no aid set.
    """
    sb = {r["seed"]: r for r in base}
    sn = {r["seed"]: r for r in new}
    seeds = sorted(set(sb) & set(sn))
    if not seeds:
        raise ValueError(
            f"the runs share no seed: base has seeds {_seed_span(list(sb))}, "
            f"new {_seed_span(list(sn))}"
        )
    aids = [a for a in sb[seeds[0]]["aids"] if all(a in sb[s]["aids"] and a in sn[s]["aids"]
                                                   for s in seeds)]  # fmt: skip
    if not aids:
        raise ValueError(
            f"the runs share no aid set: base ran {', '.join(sb[seeds[0]]['aids'])}, "
            f"new {', '.join(sn[seeds[0]]['aids'])}"
        )

    def keep(runs: dict[int, dict[str, Any]]) -> list[dict[str, Any]]:
        return [{"seed": s, "aids": {a: runs[s]["aids"][a] for a in aids}} for s in seeds]

    summ_b, summ_n = summarise(keep(sb), p)["aids"], summarise(keep(sn), p)["aids"]
    def distance(r: dict[str, Any]) -> float | None:  # any aid set's (one may have diverged)
        return next((e["metrics"]["distance_m"] for e in r["aids"].values()
                     if e["metrics"].get("distance_m") is not None), None)  # fmt: skip

    dist = [(distance(sb[s]), distance(sn[s])) for s in seeds]
    out: dict[str, Any] = {
        "seeds": seeds,
        "only_base": sorted(set(sb) - set(sn)),
        "only_new": sorted(set(sn) - set(sb)),
        "same_drives": sum(a is not None and a == b for a, b in dist),
        "same_results": sum(
            sb[s].get("fingerprint") is not None
            and sb[s].get("fingerprint") == sn[s].get("fingerprint")
            for s in seeds
        ),
        # more than one: a folder rerun with other settings and stopped before its end
        "versions_base": len({sb[s].get("fingerprint") for s in seeds}),
        "versions_new": len({sn[s].get("fingerprint") for s in seeds}),
        "aids": {},
    }
    for a in aids:
        entry: dict[str, Any] = {}
        for key in COMPARED:
            pairs = [
                (s, sb[s]["aids"][a]["metrics"].get(key), sn[s]["aids"][a]["metrics"].get(key))
                for s in seeds
            ]
            pairs = [(s, x, y) for s, x, y in pairs if x is not None and y is not None]
            if not pairs:
                continue
            xb, xn = np.array([(x, y) for _, x, y in pairs], dtype=float).T
            entry[key] = {
                "median_base": float(np.median(xb)),
                "median_new": float(np.median(xn)),
                **paired_stats(xn - xb),
                "per_seed": {"seed": [s for s, _, _ in pairs], "base": xb.tolist(),
                             "new": xn.tolist()},  # fmt: skip
            }
        cb, cn = summ_b[a].get("consistency"), summ_n[a].get("consistency")
        if cb and cn:
            entry["consistency"] = {
                k: {"base": cb[k]["band_fraction"], "new": cn[k]["band_fraction"],
                    "mean_base": cb[k]["mean"], "mean_new": cn[k]["mean"]}
                for k in cb
                if k in cn
            }  # fmt: skip
        gone = {side: len(summ[a]["diverged"]["seeds"])
                for side, summ in (("base", summ_b), ("new", summ_n)) if "diverged" in summ[a]}
        if gone:  # the paired rows leave these seeds out
            entry["diverged"] = {"base": gone.get("base", 0), "new": gone.get("new", 0)}
        out["aids"][a] = entry
    return out
