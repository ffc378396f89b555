"""The Monte Carlo's consistency metrics: the rotation-consistent velocity error."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bench.montecarlo import rotation_consistent_velocity
from ins import errorstate
from ins.attitude import quat_from_euler, quat_mul

X_HAT = np.r_[0.6, 0.2, 50.0, 3.0, -2.0, 0.1, quat_from_euler(0.02, -0.01, 2.5)]


def _turned(x, alpha):
    """``x`` (10,) turned about the local down axis by ``alpha``: attitude and velocity."""
    out = x.copy()
    r = Rotation.from_rotvec([0.0, 0.0, alpha])  # the oracle for R_D(alpha)
    out[3:6] = r.apply(x[3:6])
    q = r.as_quat()  # scipy is scalar-last
    out[6:10] = quat_mul(np.r_[q[3], q[:3]], x[6:10])
    return out


def test_a_pure_heading_error_leaves_no_rotation_consistent_velocity_error():
    truth = _turned(X_HAT, 0.12)  # the 7 deg of heading the paper IMU drifts by
    e = errorstate.error_between(X_HAT, np.zeros(6), truth, np.zeros(6))
    P = np.eye(15) * 1e-2
    ev, Pv = rotation_consistent_velocity(X_HAT[3:6], truth[3:6], e, P)
    assert np.isclose(e[8], 0.12, atol=1e-12)
    assert np.linalg.norm(e[3:6]) > 0.4  # the additive error: |v| psi_D
    assert np.max(np.abs(ev)) < 1e-12
    # T P T^T: the velocity block plus psi_D's column through (e_D x v_hat)
    g = np.array([-X_HAT[4], X_HAT[3], 0.0])
    assert np.allclose(Pv, 1e-2 * (np.eye(3) + np.outer(g, g)), rtol=1e-12)


def test_the_rotation_consistent_error_is_the_additive_one_to_first_order():
    rng = np.random.default_rng(3)
    for scale in (1e-3, 1e-4):
        truth = _turned(X_HAT, scale * rng.normal())
        truth[3:6] += scale * rng.normal(size=3)
        e = errorstate.error_between(X_HAT, np.zeros(6), truth, np.zeros(6))
        ev, _ = rotation_consistent_velocity(X_HAT[3:6], truth[3:6], e, np.eye(15))
        first = e[3:6] + e[8] * np.array([-X_HAT[4], X_HAT[3], 0.0])
        assert np.linalg.norm(ev - first) < 10 * scale**2 * np.linalg.norm(X_HAT[3:6])


def test_paired_differences_against_the_aid_set_before():
    from bench.montecarlo import paired_differences, summarise

    rng = np.random.default_rng(5)
    a = rng.uniform(1.0, 3.0, 40)
    b = a - 0.2 + rng.normal(0.0, 0.1, 40)  # b is 0.2 m better, seed by seed
    results = [
        {"seed": i, "aids": {"zupt": {"metrics": {"final_error_m": float(x), "twodrms_m": 1.0}},
                             "zupt+nhc": {"metrics": {"final_error_m": float(y),
                                                      "twodrms_m": None}}}}  # fmt: skip
        for i, (x, y) in enumerate(zip(a, b, strict=True))
    ]
    p = paired_differences(results)
    d = b - a
    assert list(p) == ["zupt+nhc"] and p["zupt+nhc"]["against"] == "zupt"
    assert p["zupt+nhc"]["mean"] == pytest.approx(d.mean(), rel=1e-12)
    assert p["zupt+nhc"]["se"] == pytest.approx(d.std(ddof=1) / np.sqrt(40), rel=1e-12)
    assert p["zupt+nhc"]["smaller"] == int(np.sum(d < 0)) and p["zupt+nhc"]["n"] == 40
    assert abs(p["zupt+nhc"]["mean"] + 0.2) < 3 * p["zupt+nhc"]["se"]
    # a metric one aid set lacks leaves no pairs; the summary carries both metrics
    assert paired_differences(results, "twodrms_m")["zupt+nhc"]["n"] == 0
    s = summarise(results)
    assert s["paired"]["final_error_m"] == p


def test_the_fingerprint_changes_with_the_mujoco_version(monkeypatch):
    """A stored seed made on another MuJoCo (or numpy, numba, ...) is not reused."""
    from importlib import metadata

    from bench import montecarlo, versions
    from bench.scenario import load_scenario

    scenario = load_scenario("static-60")
    ours = versions.versions()
    assert ours["mujoco"] == metadata.version("mujoco") != "absent"
    before = montecarlo.fingerprint(scenario)
    assert montecarlo.fingerprint(scenario) == before
    monkeypatch.setattr(versions, "versions", lambda: {**ours, "mujoco": "0.0.0"})
    assert montecarlo.fingerprint(scenario) != before


def test_axis_errors_resolve_each_block_along_the_track_and_the_body_axes():
    from bench.montecarlo import AXIS_SERIES, axis_errors

    rng = np.random.default_rng(11)
    along = np.array([X_HAT[3], X_HAT[4], 0.0]) / np.hypot(X_HAT[3], X_HAT[4])  # estimated
    T = np.array([along, [-along[1], along[0], 0.0], [0.0, 0.0, 1.0]])
    C_bn = Rotation.from_euler("ZYX", [2.5, -0.01, 0.02]).as_matrix().T  # scipy: the oracle
    e = rng.normal(size=9) * 0.1
    sig = rng.uniform(0.05, 0.2, 9)
    P = np.zeros((15, 15))
    # covariances diagonal in the track frame (position, velocity) and the body frame
    for j, R in enumerate((T, T, C_bn)):
        P[3 * j : 3 * j + 3, 3 * j : 3 * j + 3] = R.T @ np.diag(sig[3 * j : 3 * j + 3] ** 2) @ R
    P[9:, 9:] = np.eye(6)
    got = axis_errors(X_HAT, e, P)
    want = np.r_[T @ e[0:3], T @ e[3:6], C_bn @ e[6:9]] ** 2 / sig**2
    assert got == pytest.approx(want, rel=1e-9)
    assert len(AXIS_SERIES) == 9 and AXIS_SERIES[3] == "velocity_along"
    # diagonal in the frame of the axes, they sum to the block's NEES
    for j in range(3):
        sl = slice(3 * j, 3 * j + 3)
        assert got[sl].sum() == pytest.approx(e[sl] @ np.linalg.solve(P[sl, sl], e[sl]), rel=1e-9)
    # slower than MOVING_SPEED_M_S the track is the estimate's heading (2.5 rad)
    slow = X_HAT.copy()
    slow[3:6] = [0.01, -0.02, 0.0]
    head = np.array([np.cos(2.5), np.sin(2.5), 0.0])
    assert axis_errors(slow, e, np.eye(15))[3] == pytest.approx((head @ e[3:6]) ** 2, rel=1e-6)


def test_axis_summary_splits_moving_rest_and_between_epochs():
    from bench.montecarlo import AXIS_SERIES, axis_summary

    t = np.arange(6.0)
    speed = [0.0, 0.0, 1.0, 2.0, 2.0, 0.1]
    runs = []
    for scale in (0.5, 1.5):  # two runs: their average is 1 everywhere but on one axis
        r = {"t": t.tolist(), "speed_m_s": speed}
        for name in AXIS_SERIES:
            r[name] = (np.ones(6) * scale).tolist()
        r["velocity_across"] = [scale * 5.0] * 6
        r["velocity_down"] = [0.0, 0.0, 1.0, 1.0, 1.0, scale * 4.0]  # the one between epoch
        runs.append(r)
    s = axis_summary(runs)
    assert s["epochs"] == {"all": 6, "moving": 3, "rest": 2, "between": 1}
    assert s["position_along"]["mean"] == pytest.approx(1.0)
    # run means 0.5 and 1.5: 1 +- t(0.975, 1) * sd 0.707 / sqrt(2), Student's at one dof
    assert s["position_along"]["mean_interval"] == pytest.approx((1 - 6.3531, 1 + 6.3531), abs=1e-3)
    assert s["velocity_across"]["moving"] == pytest.approx(5.0)
    assert s["velocity_across"]["rest"] == pytest.approx(5.0)
    down = s["velocity_down"]  # the classes' means, weighted by their counts, are the mean
    assert (down["moving"], down["rest"], down["between"]) == pytest.approx((1.0, 0.0, 4.0))
    total = 3 * down["moving"] + 2 * down["rest"] + down["between"]
    assert total == pytest.approx(6 * down["mean"])
    only_moving = [dict(r, speed_m_s=[1.0] * 6) for r in runs]
    assert axis_summary(only_moving)["velocity_down"]["between"] is None
    # 2 runs x 1 dof: the band holds 1 and not 5 (chi2(2)/2 at 97.5 %: 3.69)
    from scipy.stats import chi2

    lo, hi = chi2.ppf([0.025, 0.975], 2) / 2
    assert lo < 1.0 < hi and s["position_along"]["band_fraction"] == 1.0
    assert hi < 5.0 and s["velocity_across"]["band_fraction"] == 0.0
    del runs[1]["attitude_yaw"]  # a run from before the axes were recorded
    assert axis_summary(runs) == {}


def test_the_band_fractions_split_by_speed_partition_the_epochs():
    from scipy.stats import chi2

    from bench.montecarlo import BLOCKS, VELOCITY_RC, summarise

    lo, hi = chi2.ppf([0.025, 0.975], 6) / 2  # 2 runs x 3 dof
    speed = [0.0, 0.0, 0.001, 0.1, 1.0, 2.0, 2.0, 0.5]  # rest 3, between 1, moving 4
    inside, outside = (lo + hi) / 2, hi + 1.0
    velocity = [inside, outside, outside, outside, inside, inside, inside, outside]
    results = []
    for seed in (1, 2):  # the same series on both runs: their average is the series
        nees = {k: [inside] * 8 for k in (*BLOCKS, VELOCITY_RC)}
        nees |= {"velocity": velocity, "t": list(range(8)), "speed_m_s": speed}
        results.append({"seed": seed, "aids": {"zupt": {
            "metrics": {"final_error_m": 1.0}, "nees": nees, "nis": {}}}})  # fmt: skip
    c = summarise(results)["aids"]["zupt"]["consistency"]["velocity"]
    assert c["band_fraction"] == 4 / 8
    assert (c["band_fraction_rest"], c["band_fraction_between"]) == (1 / 3, 0.0)
    assert c["band_fraction_moving"] == 3 / 4
    assert 3 * c["band_fraction_rest"] + c["band_fraction_between"] + 4 * c[
        "band_fraction_moving"
    ] == pytest.approx(8 * c["band_fraction"])
    for r in results:  # results from before the speed was recorded: no split
        del r["aids"]["zupt"]["nees"]["speed_m_s"]
    c = summarise(results)["aids"]["zupt"]["consistency"]["velocity"]
    assert c["band_fraction"] == 4 / 8 and "band_fraction_moving" not in c


def test_the_report_tabulates_the_axes():
    from bench.montecarlo import AXIS_SERIES
    from bench.report import axis_table

    ax = {k: {"mean": 1.0 + i, "moving": None, "rest": 0.5, "between": 2.0, "band_fraction": 0.25}
          for i, k in enumerate(AXIS_SERIES)}  # fmt: skip
    ax["epochs"] = {"all": 10, "moving": 0, "rest": 4, "between": 6}
    lines = axis_table(ax)
    rows = [ln for ln in lines if ln.startswith("| ") and not ln.startswith("| axis")]
    assert [r.split(" | ")[0][2:] for r in rows] == list(AXIS_SERIES)
    assert rows[8] == "| attitude_yaw | 9.00 | - | 0.50 | 2.00 | 0.250 |"  # no moving epoch: "-"
    assert "0 of the 10 epochs" in " ".join(lines) and "the other 6." in " ".join(lines)
    del ax["attitude_yaw"]["between"]  # a summary from before the class was split out
    assert axis_table(ax)[-1] == "| attitude_yaw | 9.00 | - | 0.50 | - | 0.250 |"


def test_the_consistency_table_lists_every_block_and_type_then_the_axes():
    from bench.montecarlo import AXIS_SERIES
    from bench.report import consistency_table

    cons = {"position": {"mean": 3.1, "band_fraction": 0.9321, "band_fraction_moving": 1.0,
                         "band_fraction_rest": 0.5, "band_fraction_between": None},
            "nis_nhc": {"mean": 1.2, "dim": 2, "band_fraction": 0.365,
                        "lag1": {"correlation": -0.3014, "bound": 0.021, "pairs": 8700}},
            "nis_zaru": {"mean": 3.0, "dim": 3, "band_fraction": 0.95}}  # fmt: skip
    ax = {k: {"mean": 1.0, "moving": 1.0, "rest": 1.0, "band_fraction": 1.0} for k in AXIS_SERIES}
    ax["epochs"] = {"all": 3, "moving": 2, "rest": 1}
    lines = consistency_table({"consistency": cons, "consistency_axes": ax}, p=0.99)
    assert lines[1].startswith("99 % chi-square band")
    assert "| position | 3.10 | 0.932 | 1.000 | 0.500 | - | - |" in lines
    assert "| nis_nhc | 1.20 | 0.365 | - | - | - | -0.301 (+-0.021) |" in lines  # no split
    assert "| nis_zaru | 3.00 | 0.950 | - | - | - | - |" in lines  # recorded before lag1
    assert sum(ln.startswith("| attitude_yaw |") for ln in lines) == 1
    assert consistency_table({"median_final_error_m": 1.0}) == []  # a run without --nees


def test_the_components_pool_over_the_seeds_and_get_a_table():
    from bench.montecarlo import component_summary
    from bench.report import consistency_table

    per = [{"components": [{"z2": [8.0, 10], "lag1": [3.0, 10.0, 10.0, 9]},
                           {"z2": [10.0, 10], "lag1": [0.0, 10.0, 10.0, 9]}]},
           {"components": [{"z2": [2.0, 10], "lag1": [1.0, 10.0, 10.0, 9]},
                           {"z2": [10.0, 10], "lag1": [0.0, 10.0, 10.0, 9]}]}]  # fmt: skip
    c = component_summary("nhc", per)
    assert list(c) == ["lateral", "vertical"]
    assert c["lateral"]["z2"] == pytest.approx(0.5) and c["vertical"]["z2"] == pytest.approx(1.0)
    assert c["lateral"]["lag1"]["correlation"] == pytest.approx(4.0 / 20.0)
    assert c["lateral"]["lag1"]["pairs"] == 18
    cons = {"nis_nhc": {"mean": 1.5, "dim": 2, "band_fraction": 0.5, "components": c}}
    lines = consistency_table({"consistency": cons})
    assert "| nis_nhc | lateral | 0.500 | +0.200 (+-0.462) |" in lines
    assert "| nis_nhc | vertical | 1.000 | +0.000 (+-0.462) |" in lines
    assert not any("component" in ln for ln in consistency_table({"consistency": {
        "nis_nhc": {"mean": 1.5, "dim": 2, "band_fraction": 0.5}}}))  # recorded before


@pytest.mark.parametrize("with_speed", [True, False])
def test_the_consistency_figure_is_written_with_or_without_the_speed(tmp_path, with_speed):
    from bench.plot_mc import plot_consistency

    rng = np.random.default_rng(7)
    results = []
    for seed in (1, 2):
        nees = {k: rng.chisquare(3, 8).tolist() for k in ("position", "velocity", "attitude")}
        nees["t"] = list(range(8))
        if with_speed:
            nees["speed_m_s"] = [0.0, 0.0, 0.1, 1.0, 1.0, 0.0, 0.0, 0.0]
        nis = {"nhc": {"t": [2.0, 3.0], "nis": rng.chisquare(2, 2).tolist(), "dim": 2}}
        results.append({"seed": seed, "aids": {"zupt+nhc": {"nees": nees, "nis": nis}}})
    out = plot_consistency(tmp_path / "c.png", results, "zupt+nhc")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_nis_epochs_average_the_runs_at_the_same_time_not_the_kth_update():
    """Two runs update every 0.4 s; run b once more early on (its stop was detected
    sooner). By index its k-th update would pair with run a's (k-1)-th from then on; by
    time every epoch pairs the same stamps. Where one run has no update less than one
    spacing old there is no epoch, and a rejected update (stored negative) counts by its
    size."""
    from bench.montecarlo import nis_epochs

    ta = np.array([10.0, 10.4, 10.8, 11.2, 20.0, 20.4])
    tb = np.r_[9.6, ta]
    a = {"t": ta.tolist(), "nis": (ta * 10).tolist()}
    b = {"t": tb.tolist(), "nis": (-tb * 10).tolist()}
    t, nis = nis_epochs([a, b], per_spacing=4)
    # epochs every 0.1 s from 10.0 to 11.5 and from 20.0 to 20.7: each holds the latest
    # update of both runs, the same one
    want = np.r_[np.arange(10.0, 11.55, 0.1), np.arange(20.0, 20.75, 0.1)]
    np.testing.assert_allclose(t, want, atol=1e-9)
    held = ta[np.searchsorted(ta, want + 1e-9, side="right") - 1]
    np.testing.assert_allclose(nis, held * 10)
    # index alignment would have paired 100 with 96, 104 with 100, ...
    assert not np.allclose(np.abs(b["nis"][: ta.size]), a["nis"])


def test_nis_epochs_leave_out_times_a_run_did_not_update():
    from bench.montecarlo import nis_epochs

    a = {"t": [0.0, 1.0, 2.0, 3.0], "nis": [1.0, 2.0, 3.0, 4.0]}
    b = {"t": [0.0, 1.0, 3.0], "nis": [1.0, 2.0, 4.0]}  # b skipped the update at 2 s
    t, nis = nis_epochs([a, b], per_spacing=1)
    np.testing.assert_allclose(t, [0.0, 1.0, 3.0])
    np.testing.assert_allclose(nis, [1.0, 2.0, 4.0])
    assert nis_epochs([a, {"t": [], "nis": []}])[0].size == 0


def test_the_metrics_of_a_series_are_each_epochs_metrics():
    from bench.montecarlo import axis_errors
    from ins.kalman import normalised_squares

    rng = np.random.default_rng(17)
    m = 7
    x_hat = np.tile(X_HAT, (m, 1))
    x_hat[:, 3:6] += rng.normal(0.0, 1.0, (m, 3))
    x_hat[2, 3:6] = [0.01, 0.02, 0.0]  # slower than MOVING_SPEED_M_S: along the heading
    x_hat[:, 6:10] = [quat_from_euler(*rng.normal(0.0, 0.1, 2), rng.uniform(-3, 3))
                      for _ in range(m)]  # fmt: skip
    e = rng.normal(0.0, 0.1, (m, 15))
    L = rng.normal(size=(m, 15, 15))
    P = L @ np.swapaxes(L, 1, 2) + 0.1 * np.eye(15)
    axes = axis_errors(x_hat, e, P)
    ev, Pv = rotation_consistent_velocity(x_hat[:, 3:6], x_hat[:, 3:6] + 0.1, e, P[:, :9, :9])
    assert axes.shape == (m, 9) and ev.shape == (m, 3) and Pv.shape == (m, 3, 3)
    for k in range(m):
        assert axes[k] == pytest.approx(axis_errors(x_hat[k], e[k], P[k]), rel=1e-12)
        one = rotation_consistent_velocity(x_hat[k, 3:6], x_hat[k, 3:6] + 0.1, e[k], P[k, :9, :9])
        assert ev[k] == pytest.approx(one[0], rel=1e-12, abs=1e-15)
        assert Pv[k] == pytest.approx(one[1], rel=1e-12)
    # the block NEES through a solve, against the explicit inverse
    want = [e[k, 3:6] @ np.linalg.inv(P[k, 3:6, 3:6]) @ e[k, 3:6] for k in range(m)]
    assert normalised_squares(e[:, 3:6], P[:, 3:6, 3:6]) == pytest.approx(want, rel=1e-10)


def _persistent_runs(rng, runs=30, epochs=400, spread=0.3, dof=3):
    """NEES series (runs, epochs) of a consistent filter whose runs keep their own level.

    chi-square noise times a constant factor per run of mean 1 (lognormal), as a run's
    constant errors hold its NEES up or down at every epoch.
    """
    scale = np.exp(spread * rng.standard_normal(runs) - spread**2 / 2)
    return scale[:, None] * rng.chisquare(dof, size=(runs, epochs))


def test_the_mean_interval_is_students_over_the_runs_own_means():
    from scipy.stats import ttest_1samp

    from bench.montecarlo import mean_interval

    per_run = _persistent_runs(np.random.default_rng(11))
    lo, hi = mean_interval(per_run)
    ref = ttest_1samp(per_run.mean(axis=1), 3.0).confidence_interval(0.95)  # the oracle
    assert (lo, hi) == pytest.approx((ref.low, ref.high), rel=1e-12)
    assert lo < per_run.mean() < hi
    assert mean_interval(per_run[:1]) is None  # one run: no spread to measure
    with pytest.raises(ValueError, match="per_run: shape"):
        mean_interval(per_run[0])


def test_the_mean_interval_covers_the_dof_of_a_consistent_filter_at_its_level():
    """Seeded Monte Carlo: 400 sets of 30 runs of a consistent filter, epochs correlated.

    The interval from the runs' own means holds 3 on 0.95 of the sets (binomial sd 0.011);
    one that took the 12,000 epochs as independent would be far too narrow and cover 3 far
    less often, which is why the runs are the unit.
    """
    from bench.montecarlo import mean_interval

    rng = np.random.default_rng(2026)
    hits, naive = 0, 0
    for _ in range(400):
        per_run = _persistent_runs(rng, epochs=100)
        lo, hi = mean_interval(per_run)
        hits += lo <= 3.0 <= hi
        half = 1.96 * per_run.std(ddof=1) / np.sqrt(per_run.size)  # epochs as independent
        naive += abs(per_run.mean() - 3.0) <= half
    assert 0.92 <= hits / 400 <= 0.98
    assert naive / 400 < 0.6


def test_the_summary_gives_every_mean_its_seed_interval_and_the_report_shows_it():
    from bench.montecarlo import BLOCKS, VELOCITY_RC, summarise
    from bench.report import consistency_table

    rng = np.random.default_rng(8)
    results = []
    for seed in range(1, 11):
        k = np.exp(0.4 * rng.standard_normal())  # this run's NEES scale at every epoch
        nees = {b: list(k * rng.chisquare(3, 50)) for b in (*BLOCKS, VELOCITY_RC)}
        nees["t"] = list(range(50))
        nis = {"nhc": {"t": list(np.arange(40) * 0.4), "nis": list(k * rng.chisquare(2, 40)),
                       "dim": 2}}  # fmt: skip
        results.append({"seed": seed, "aids": {"zupt": {
            "metrics": {"final_error_m": 1.0}, "nees": nees, "nis": nis}}})  # fmt: skip
    cons = summarise(results)["aids"]["zupt"]["consistency"]
    for name in (*BLOCKS, VELOCITY_RC, "nis_nhc"):
        lo, hi = cons[name]["mean_interval"]
        assert lo < cons[name]["mean"] < hi, name
        assert hi - lo > 0.2 * cons[name]["mean"], name  # the runs' own levels: wide
    v = cons["velocity"]
    row = next(ln for ln in consistency_table({"consistency": cons}) if ln.startswith("| velocity"))
    ci = v["mean_interval"]
    assert row.startswith(f"| velocity | {v['mean']:.2f} ({ci[0]:.2f}-{ci[1]:.2f}) | ")


def _seed_result(seed, aids, rng, nees=False, distance=100.0):
    """A synthetic seed result as bench.montecarlo.run_mc stores it."""
    out = {"seed": seed, "fingerprint": "f", "aids": {}}
    for a, level in aids.items():
        m = {"final_error_m": float(level + 0.1 * rng.standard_normal()), "twodrms_m": 2.0 * level,
             "drift_pct": 0.5, "distance_m": distance}  # fmt: skip
        entry = {"metrics": m}
        if nees:
            from bench.montecarlo import BLOCKS, VELOCITY_RC

            entry["nees"] = {b: list(level * rng.chisquare(3, 40)) for b in (*BLOCKS, VELOCITY_RC)}
            entry["nees"]["t"] = list(range(40))
            entry["nis"] = {"nhc": {"t": list(np.arange(30) * 0.4), "dim": 2,
                                    "nis": list(level * rng.chisquare(2, 30))}}  # fmt: skip
        out["aids"][a] = entry
    return out


def test_compare_runs_pairs_the_common_seeds_and_aid_sets(tmp_path):
    from bench.montecarlo import compare_runs, summarise

    rng = np.random.default_rng(11)
    base = [_seed_result(s, {"zupt": 2.0, "zupt+nhc": 1.5}, rng, nees=True) for s in range(1, 13)]
    new = [_seed_result(s, {"zupt+nhc": 1.2, "gnss": 0.5}, rng, nees=True, distance=100.0 + (s > 8))
           for s in range(3, 16)]  # fmt: skip
    cmp = compare_runs(base, new)
    seeds = list(range(3, 13))
    assert cmp["seeds"] == seeds and cmp["only_base"] == [1, 2] and cmp["only_new"] == [13, 14, 15]
    assert list(cmp["aids"]) == ["zupt+nhc"]  # the one aid set both ran
    assert cmp["same_drives"] == 6 and cmp["same_results"] == 10  # seeds 3-8 drove alike
    assert cmp["versions_base"] == cmp["versions_new"] == 1
    new[4]["fingerprint"] = "g"  # seed 7 of another version: a rerun stopped half-way
    mixed = compare_runs(base, new)
    assert mixed["versions_new"] == 2 and mixed["same_results"] == 9
    from bench.report import compare_table

    assert any("new's seeds ran with 2 different" in ln for ln in compare_table(mixed))
    assert not any("Warning" in ln for ln in compare_table(cmp))
    fb = np.array([r["aids"]["zupt+nhc"]["metrics"]["final_error_m"] for r in base[2:]])
    fn = np.array([r["aids"]["zupt+nhc"]["metrics"]["final_error_m"] for r in new[:10]])
    e = cmp["aids"]["zupt+nhc"]["final_error_m"]
    d = fn - fb
    assert e["median_base"] == pytest.approx(np.median(fb)) and e["median_new"] == np.median(fn)
    assert e["mean"] == pytest.approx(d.mean(), rel=1e-12) and e["n"] == 10
    assert e["se"] == pytest.approx(d.std(ddof=1) / np.sqrt(10), rel=1e-12)
    assert e["smaller"] == int(np.sum(d < 0)) and e["mean"] < -0.1  # new is 0.3 m better
    assert e["per_seed"] == {"seed": seeds, "base": fb.tolist(), "new": fn.tolist()}
    # the consistency of each side is its own summary over the common seeds
    cons = cmp["aids"]["zupt+nhc"]["consistency"]
    own = summarise([r for r in new if r["seed"] in seeds])["aids"]["zupt+nhc"]["consistency"]
    assert set(cons) == set(own)
    for k in own:
        assert cons[k]["new"] == own[k]["band_fraction"] and cons[k]["mean_new"] == own[k]["mean"]
    assert cons["velocity"]["mean_base"] == pytest.approx(3 * 1.5, rel=0.15)  # 1.5 x chi2(3)
    from bench.plot_mc import plot_compare

    png = plot_compare(tmp_path / "compare.png", cmp)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_runs_refuses_runs_that_share_no_seed_or_aid_set():
    from bench.montecarlo import compare_runs

    rng = np.random.default_rng(2)
    a = [_seed_result(s, {"zupt": 1.0}, rng) for s in (1, 2)]
    with pytest.raises(ValueError, match=r"share no seed: base has seeds 1-2 \(2\), new 5"):
        compare_runs(a, [_seed_result(5, {"zupt": 1.0}, rng)])
    with pytest.raises(ValueError, match="share no aid set: base ran zupt, new nhc"):
        compare_runs(a, [_seed_result(s, {"nhc": 1.0}, rng) for s in (1, 2)])


def test_load_trials_reads_the_seed_files_in_order_and_names_a_bad_one(tmp_path):
    from bench.montecarlo import load_trials, seed_file

    with pytest.raises(ValueError, match="no Monte Carlo results"):
        load_trials(tmp_path)
    rng = np.random.default_rng(3)
    for s in (12, 3):
        f = seed_file(tmp_path, s)
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(json.dumps(_seed_result(s, {"zupt": 1.0}, rng)))
    assert [r["seed"] for r in load_trials(tmp_path)] == [3, 12]
    seed_file(tmp_path, 4).write_text('{"seed": 4}')
    with pytest.raises(ValueError, match="seed-0004.json: not a seed result"):
        load_trials(tmp_path)


def _fake_seed(args):
    """run_mc's worker, faked: seed 2 fails at once, the others take 0.3 s (fork inherits it)."""
    import time

    from bench.montecarlo import SeedFailed

    scenario, seed, aid_sets, nees = args
    (Path(os.environ["FAKE_SEED_DIR"]) / f"ran-{seed}").write_text("")
    if seed == 2:
        raise SeedFailed(seed, "the physics diverged")
    time.sleep(0.3)
    return {"seed": seed, "aids": {a: {"metrics": {"final_error_m": 1.0}} for a in aid_sets}}


def test_a_failed_seed_stops_the_pool_and_keeps_what_finished(tmp_path, monkeypatch):
    """The seeds not yet started are dropped; each seed that finished is written, in any order."""
    import multiprocessing

    from bench import montecarlo as mc
    from bench.scenario import load_scenario

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the fake worker reaches the pool by fork")
    monkeypatch.setenv("FAKE_SEED_DIR", str(tmp_path))
    monkeypatch.setattr(mc, "run_seed", _fake_seed)
    seeds = list(range(1, 41))
    with pytest.raises(mc.SeedFailed, match="seed 2: the physics diverged"):
        mc.run_mc(load_scenario("static-60"), seeds, ["zupt"], tmp_path / "mc", workers=2)
    ran = {int(p.name.split("-")[1]) for p in tmp_path.glob("ran-*")}
    written = {int(p.stem.split("-")[1]) for p in (tmp_path / "mc" / "trials").glob("seed-*.json")}
    assert len(ran) < 15  # the seeds not yet started when seed 2 failed are dropped
    assert written == ran - {2}  # each seed that finished is kept


def _diverged(r, aids, t=120.0):
    """``r`` with aid set ``aids`` diverged at ``t``, as run_seed records it."""
    r["aids"][aids] = {"metrics": {"diverged_at_s": t, "aids": aids, "seed": r["seed"]}}
    return r


def test_a_diverged_aid_set_counts_as_the_largest_error_and_leaves_the_consistency():
    from bench.montecarlo import compare_runs, summarise
    from bench.report import aid_table

    rng = np.random.default_rng(5)
    runs = [_seed_result(s, {"zupt": 2.0, "odo": 1.0}, rng, nees=True) for s in range(1, 8)]
    whole = summarise(runs)["aids"]["odo"]
    for s in (2, 5):
        _diverged(runs[s - 1], "odo", t=100.0 + s)
    summ = summarise(runs)
    odo = summ["aids"]["odo"]
    assert odo["diverged"] == {"seeds": [2, 5], "at_s": [102.0, 105.0], "of": 7}
    kept = [r for r in runs if r["seed"] not in (2, 5)]
    finals = sorted(r["aids"]["odo"]["metrics"]["final_error_m"] for r in kept)
    assert odo["median_final_error_m"] == pytest.approx(finals[3])  # 5 values, 2 infinite: the 4th
    assert odo["median_final_error_m"] > np.median(finals)  # not the median of the rest
    assert summ["paired"]["final_error_m"]["odo"]["n"] == 5  # paired over the seeds that have both
    # the consistency over the five runs that have a record: their own band
    assert odo["consistency"] == summarise(kept)["aids"]["odo"]["consistency"]
    assert odo["consistency"] != whole["consistency"]
    assert aid_table(summ, ("final",))[3].startswith("| odo (diverged on 2 of 7) | ")
    base = json.loads(json.dumps(kept))  # a copy: the seeds below diverge in "new" only
    for s in (1, 3, 4, 6):  # most seeds diverged: no median to give
        _diverged(runs[s - 1], "odo")
    gone = summarise(runs)["aids"]["odo"]
    assert gone["median_final_error_m"] is None and len(gone["diverged"]["seeds"]) == 6
    cmp = compare_runs(base, runs)
    assert cmp["aids"]["odo"]["diverged"] == {"base": 0, "new": 4}  # of the 5 common seeds
    assert cmp["same_drives"] == 5  # the drive is told by an aid set that did not diverge
    first = compare_runs([_diverged(r, "zupt") for r in json.loads(json.dumps(base))], base)
    assert first["same_drives"] == 5  # the first aid set diverged: the next one tells
    assert cmp["aids"]["odo"]["final_error_m"]["n"] == 1  # the one both have


def test_run_seed_records_a_diverged_navigation_as_that_aid_sets_result(monkeypatch):
    from bench import montecarlo as mc
    from bench import trial
    from ins.errors import NavigationDiverged

    def navigate(bench, aids, record_cov=False):
        if aids == "odo":
            raise NavigationDiverged(120.5, aids)
        return "run"

    monkeypatch.setattr(trial, "run_bench", lambda scenario, seed, progress=None: "bench")
    monkeypatch.setattr(trial, "navigate_bench", navigate)
    monkeypatch.setattr(trial, "score_run", lambda bench, run, aids: {"final_error_m": 1.0})
    r = mc.run_seed((None, 3, ("zupt", "odo"), False))
    assert r["aids"]["zupt"]["metrics"] == {"final_error_m": 1.0}
    assert r["aids"]["odo"]["metrics"] == {"diverged_at_s": 120.5, "aids": "odo", "seed": 3}
