"""The figures: the paper's Fig. 4 experiment (pre-filter) and the figure command."""

import numpy as np
import pytest

from bench import figures


@pytest.fixture(scope="module")
def fig4():
    return figures.prefilter_effect(seed=2)


def test_every_corner_comes_out_at_about_120_deg_after_the_prefilter(fig4):
    corners = -fig4["corners_compensated_deg"]  # counter-clockwise: left turns, negative yaw rate
    assert len(corners) == 9  # three laps of a triangle
    # The remaining spread is the gyro scale-factor error (1 %, i.e. 1.2 deg a corner).
    assert np.all(np.abs(corners - 120.0) < 4.0)


def test_the_prefilter_removes_the_bias_from_the_integrated_yaw(fig4):
    dt = np.median(np.diff(fig4["t"]))
    moving = fig4["t"] > 15.0
    total_raw = np.rad2deg(np.sum(fig4["raw"][moving]) * dt)
    total_comp = np.rad2deg(np.sum(fig4["compensated"][moving]) * dt)
    # Three laps turn the car by exactly -1080 deg; the raw gyro adds its bias times ~100 s.
    assert abs(total_comp + 1080.0) < 0.03 * 1080.0
    assert abs(total_comp + 1080.0) < abs(total_raw + 1080.0)


def test_figures_command_writes_every_png(tmp_path, monkeypatch):
    from bench import progress
    from bench.cli import main

    seen = []
    monkeypatch.setattr(progress.Progress, "__call__", lambda self, f: seen.append(f))
    assert main(["figures", "--out", str(tmp_path), "--allan-s", "120"]) == 0
    for name in ("track", "imu_raw", "allan_paper", "allan_hg4930", "prefilter_fig4", "updates"):
        png = tmp_path / f"{name}.png"
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    # a bar that rises to the end (30 s of silence before it on a terminal)
    assert len(seen) == 5 and seen == sorted(seen) and seen[0] > 0 and seen[-1] == 1.0


def test_plot_updates_draws_each_aid_and_the_heading_error(tmp_path):
    from bench.plot_updates import plot_updates
    from ins.aids import InnovationLog

    u = 40
    change = np.zeros((u, 15))
    change[:, 8] = np.radians(0.1)
    change[:, 0] = 0.01
    kinds = np.r_[np.zeros(20, np.int64), np.full(20, 2)]  # velocity, nhc
    log = InnovationLog(np.arange(u) * 0.5, kinds, np.zeros((u, 3)), np.ones((u, 3)),
                        np.ones(u), change)  # fmt: skip
    t = np.arange(u) * 0.5
    path = plot_updates(tmp_path / "updates.png", log, (t, np.zeros(u)), (t, np.full(u, 0.01)))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_heading_error_wraps_across_north_south():
    from types import SimpleNamespace

    from bench.plot_updates import heading_error
    from ins.attitude import quat_from_rotvec

    yaw = np.radians([179.0, -179.0, 10.0])
    sol = SimpleNamespace(t=np.array([0.0, 1.0, 2.0]),
                          q_nb=quat_from_rotvec(np.outer(yaw, [0.0, 0.0, 1.0])))  # fmt: skip
    # headings either side of +-180 deg compare across the wrap, not the long way round
    err = heading_error(sol, [0.0, 1.0, 2.0], np.radians([-179.0, 179.0, 8.0]))
    np.testing.assert_allclose(np.degrees(err), [-2.0, 2.0, 2.0], atol=1e-9)
