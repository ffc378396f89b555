"""IMU log and trajectory I/O: the bench's own files, user CSVs, and one clear error per defect."""

import json

import numpy as np
import pytest

from bench.imu_log import write_imu
from bench.rng import stream
from bench.sensors.chain import ImuSamples
from bench.sensors.profile import load_profile
from ins import earth
from ins import io as insio
from ins import strapdown as sd
from ins.imu_model import ImuErrorModel

SITE = (np.deg2rad(37.2833), np.deg2rad(127.0443), 50.0)
HEADER = "t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z"


def _samples(n=200, rate=20.0):
    rng = stream(2, "test_io", "samples")
    t = np.arange(n) / rate
    return t, rng.normal(0, 0.01, (n, 3)), rng.normal(0, 0.1, (n, 3)) + [0, 0, -9.8]


def _write_csv(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def test_reads_what_the_bench_writes(tmp_path):
    t, g, a = _samples()
    profile = load_profile("paper")
    write_imu(tmp_path, ImuSamples(t, g, a, None, "point", 20.0, 0.002), profile, SITE)
    log = insio.read_imu_csv(tmp_path / "imu.csv")
    np.testing.assert_allclose(log.t, t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(log.gyro, g, rtol=1e-9)
    np.testing.assert_allclose(log.accel, a, rtol=1e-9)
    assert log.kind == "point" and log.rate_hz == 20.0 and log.profile == profile.name
    assert (log.lat, log.lon, log.alt) == pytest.approx(SITE, rel=1e-12)
    assert isinstance(log.error_model, ImuErrorModel)
    assert insio.read_imu_log(tmp_path).t.shape == t.shape  # the directory works too
    # NPZ round trip.
    npz = insio.write_imu_npz(tmp_path / "log.npz", log)
    back = insio.read_imu_log(npz)
    np.testing.assert_array_equal(back.gyro, log.gyro)
    assert back.kind == log.kind and back.error_model == log.error_model and back.lat == log.lat
    assert len(log.window(1.0, 2.0)) == 21


def test_user_csv_with_units_and_sign_flips(tmp_path):
    t, g, a = _samples()
    # A FLU sensor logging ms, deg/s and g, with its own column names in a shuffled order.
    rows = np.column_stack([a[:, 0] / earth.G0, t * 1e3, np.rad2deg(g), -a[:, 1:] / earth.G0])
    p = _write_csv(tmp_path / "x.csv", "ax,time_ms,wx,wy,wz,ay,az", rows)
    cm = insio.ColumnMap(
        t="time_ms",
        gyro=("wx", "wy", "wz"),
        accel=("ax", "ay", "az"),
        time_unit="ms",
        gyro_unit="deg/s",
        accel_unit="g",
        accel_sign=(1, -1, -1),
    )
    log = insio.read_csv_log(p, cm, kind="interval_mean")
    np.testing.assert_allclose(log.t, t, atol=1e-12)
    np.testing.assert_allclose(log.gyro, g, atol=1e-15)
    np.testing.assert_allclose(log.accel, a, atol=1e-12)
    assert log.rate_hz == pytest.approx(20.0) and log.error_model is None
    dph = insio.read_csv_log(
        _write_csv(tmp_path / "h.csv", HEADER, np.column_stack([t, g * 3600, a])),
        insio.ColumnMap(gyro_unit="deg/h"),
        kind="point",
        rate_hz=20.0,
    )
    np.testing.assert_allclose(dph.gyro, np.deg2rad(g), rtol=1e-12)


@pytest.fixture
def good_rows():
    t, g, a = _samples(50)
    return np.column_stack([t, g, a])


@pytest.mark.parametrize(
    "edit, header, match",
    [
        (lambda r: r, "t,gyro_x,gyro_y,accel_x,accel_y,accel_z,extra", "missing column 'gyro_z'"),
        (
            lambda r: r.__setitem__((7, 3), np.nan),
            HEADER,
            "column gyro_z is not finite .* at line 9",
        ),
        (
            lambda r: r.__setitem__((7, 5), np.inf),
            HEADER,
            "column accel_y is not finite .* at line 9",
        ),
        (lambda r: r.__setitem__((10, 0), r[8, 0]), HEADER, "time goes backwards at line 12"),
        (
            lambda r: r.__setitem__((10, 0), r[9, 0]),
            HEADER,
            "duplicate time stamp .* line 11 and line 12",
        ),
        (lambda r: r.__setitem__((20, 0), r[20, 0] + 0.02), HEADER, "sampling interval"),
    ],
)
def test_malformed_logs_get_one_clear_error(tmp_path, good_rows, edit, header, match):
    rows = good_rows.copy()
    edit(rows)
    p = _write_csv(tmp_path / "imu.csv", header, rows)
    (tmp_path / "imu.json").write_text(
        json.dumps({"sample_kind": "interval_mean", "rate_hz": 20.0})
    )
    with pytest.raises(insio.LogError, match=match) as exc:
        insio.read_imu_csv(p)
    assert "\n" not in str(exc.value) and isinstance(exc.value, ValueError)


def test_a_log_may_open_with_comment_lines_and_errors_count_them(tmp_path, good_rows):
    """Loggers often write a few "# ..." lines before the header: they are skipped, and an
    error's line number is still the file's own line."""
    plain = insio.read_csv_log(_write_csv(tmp_path / "a.csv", HEADER, good_rows), kind="point")
    noted = _write_csv(tmp_path / "b.csv", "# logger 1.2\n# site: lawn\n" + HEADER, good_rows)
    log = insio.read_csv_log(noted, kind="point")
    np.testing.assert_array_equal(log.gyro, plain.gyro)
    rows = good_rows.astype(object)
    rows[4, 2] = "abc"  # the 5th data row: line 6 after the header, 8 after two notes
    bad = _write_csv(tmp_path / "c.csv", "# logger 1.2\n# site: lawn\n" + HEADER, rows)
    with pytest.raises(insio.LogError, match="column gyro_y has 'abc' at line 8"):
        insio.read_csv_log(bad, kind="point")
    with pytest.raises(insio.LogError, match="empty file, expected a header row"):
        insio.read_csv_log(_write_csv(tmp_path / "d.csv", "# only a note", []), kind="point")


def test_a_windows_log_reads_and_a_non_utf8_one_is_named(tmp_path, good_rows):
    """Windows tools write CSVs with a byte-order mark and CRLF line ends: the same
    samples. A file in another encoding (a Latin-1 degree sign in a note) is one error
    that names the file and the line of the byte, not a bare codec message."""
    plain = insio.read_csv_log(_write_csv(tmp_path / "a.csv", HEADER, good_rows), kind="point")
    text = (tmp_path / "a.csv").read_text()
    win = tmp_path / "w.csv"
    win.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    log = insio.read_csv_log(win, kind="point")
    np.testing.assert_array_equal(log.t, plain.t)
    np.testing.assert_array_equal(log.gyro, plain.gyro)
    np.testing.assert_array_equal(log.accel, plain.accel)
    latin = tmp_path / "l.csv"
    latin.write_bytes(b"# logger\n# temperature 25 \xb0C\n" + text.encode())
    with pytest.raises(insio.LogError, match=r"l\.csv: byte 0xb0 at line 2 is not UTF-8"):
        insio.read_csv_log(latin, kind="point")
    meta = json.dumps({"sample_kind": "point", "rate_hz": 20.0}).encode()
    (tmp_path / "imu.json").write_bytes(b"\xef\xbb\xbf" + meta)
    (tmp_path / "imu.csv").write_bytes(win.read_bytes())
    assert insio.read_imu_csv(tmp_path / "imu.csv").kind == "point"


def test_unknown_units_kind_and_other_defects(tmp_path, good_rows):
    p = _write_csv(tmp_path / "imu.csv", HEADER, good_rows)
    with pytest.raises(insio.LogError, match="gyro unit 'rpm'"):
        insio.ColumnMap(gyro_unit="rpm")
    with pytest.raises(insio.LogError, match="accel unit 'ft/s'"):
        insio.ColumnMap(accel_unit="ft/s")
    with pytest.raises(insio.LogError, match="time unit 'min'"):
        insio.ColumnMap(time_unit="min")
    (tmp_path / "imu.json").write_text(
        json.dumps({"sample_kind": "interval_mean", "units": {"gyro": "rpm"}})
    )
    with pytest.raises(insio.LogError, match="gyro unit 'rpm'"):
        insio.read_imu_csv(p)
    with pytest.raises(insio.LogError, match="sample kind 'mean'"):
        insio.read_csv_log(p, kind="mean")
    with pytest.raises(insio.LogError, match="rate_hz = 100: expected the log's rate, 20 Hz"):
        insio.read_csv_log(p, kind="point", rate_hz=100.0)
    rows = good_rows.astype(object)
    rows[4, 2] = "abc"
    with pytest.raises(insio.LogError, match="column gyro_y has 'abc' at line 6"):
        insio.read_csv_log(_write_csv(tmp_path / "b.csv", HEADER, rows), kind="point")
    (tmp_path / "imu.json").unlink()
    with pytest.raises(insio.LogError, match="no imu.json"):
        insio.read_imu_csv(p)
    with pytest.raises(insio.LogError, match="no such file"):  # not "no imu.json"
        insio.read_imu_csv(tmp_path / "missing" / "imu.csv")
    with pytest.raises(insio.LogError, match="no data rows"):
        insio.read_csv_log(_write_csv(tmp_path / "e.csv", HEADER, []), kind="point")


def _nav_solution(n):
    """A 20 Hz solution of ``n`` samples moving and turning; also its NED (m) and rpy (rad)."""
    from ins import attitude

    t = np.arange(n) * 0.05
    ned = np.column_stack([3 * t, -2 * t, 0.1 * np.sin(t)])
    lla = earth.lla_from_ned(*SITE, ned)
    rpy = np.column_stack([0.01 * t, -0.02 * t, np.linspace(-3, 3, n)])
    q = attitude.quat_from_euler(*rpy.T)
    v = np.tile([3.0, -2.0, 0.0], (n, 1))
    return sd.NavSolution(t, lla[:, 0], lla[:, 1], lla[:, 2], v, q), ned, rpy


def test_nav_csv_round_trip_matches_truth_format(tmp_path):
    from bench.truth import CSV_COLUMNS

    assert tuple(CSV_COLUMNS) == insio.TRAJECTORY_COLUMNS
    nav, ned, rpy = _nav_solution(100)
    t, lla = nav.t, np.column_stack([nav.lat, nav.lon, nav.alt])
    path = insio.write_nav_csv(tmp_path / "nav.csv", nav, SITE)
    assert path.read_text().splitlines()[:2] == [
        insio.NAV_CSV_MARK, ",".join(insio.TRAJECTORY_COLUMNS)
    ]  # fmt: skip
    assert not list(tmp_path.glob(".*tmp"))  # atomic: no temp file left
    tr = insio.read_trajectory_csv(path)
    np.testing.assert_allclose(tr.t, t, atol=1e-9)
    np.testing.assert_allclose(tr.lat, lla[:, 0], atol=1e-10 * np.pi / 180)
    np.testing.assert_allclose(tr.ned, ned, atol=1e-5)
    np.testing.assert_allclose(tr.rpy, rpy, atol=1e-6 * np.pi / 180)
    np.testing.assert_allclose(tr.v_n[:, 0], 3.0)
    text = path.read_text().splitlines()
    text[5], text[6] = text[6], text[5]
    (tmp_path / "bad.csv").write_text("\n".join(text) + "\n")
    with pytest.raises(insio.LogError, match="backwards at line 7"):  # the mark is line 1
        insio.read_trajectory_csv(tmp_path / "bad.csv")


def test_a_trajectory_of_the_earlier_column_names_reads_the_same_and_nav_is_no_truth(tmp_path):
    """truth.csv and nav.csv of before the names carried their units (``t, lat, ...``) read
    as today's; a nav.csv (its first line the mark) is refused where a truth is wanted, a
    truth.csv or a plain trajectory is not."""
    path = insio.write_nav_csv(tmp_path / "nav.csv", _nav_solution(50)[0], SITE)
    lines = path.read_text().splitlines()
    assert lines[0] == insio.NAV_CSV_MARK
    old = tmp_path / "old.csv"  # as an earlier insbench wrote truth.csv
    old.write_text("\n".join([",".join(insio.LEGACY_TRAJECTORY_COLUMNS), *lines[2:]]) + "\n")
    a, b = insio.read_trajectory_csv(path), insio.read_trajectory_csv(old, truth=True)
    for name in ("t", "lat", "lon", "alt", "v_n", "rpy", "ned"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    with pytest.raises(insio.LogError, match="a navigation solution .nav.csv., not a truth"):
        insio.read_trajectory_csv(path, truth=True)
    plain = tmp_path / "plain.csv"  # a header only: another tool's truth
    plain.write_text("\n".join(lines[1:]) + "\n")
    np.testing.assert_array_equal(insio.read_trajectory_csv(plain, truth=True).ned, a.ned)
    mixed = tmp_path / "mixed.csv"  # neither set of names: the error names today's
    mixed.write_text("\n".join([lines[1].replace("yaw_deg", "yaw"), *lines[2:]]) + "\n")
    with pytest.raises(insio.LogError, match="missing column 'yaw_deg'"):
        insio.read_trajectory_csv(mixed)
    bad = tmp_path / "bad_old.csv"  # an old file's own error is its own, not "missing"
    nan_alt = lines[4].replace(lines[4].split(",")[3], "nan", 1)
    bad.write_text("\n".join([",".join(insio.LEGACY_TRAJECTORY_COLUMNS), *lines[2:4], nan_alt]))
    with pytest.raises(insio.LogError, match="column alt is not finite"):
        insio.read_trajectory_csv(bad)


def _gapped(drop, n=200, rate=20.0):
    """The test samples with the samples at indices ``drop`` taken out (a logger's drops)."""
    t, g, a = _samples(n, rate)
    keep = np.setdiff1d(np.arange(n), drop)
    return (t, g, a), keep


def test_dropped_samples_are_refused_by_default_and_named(tmp_path):
    (t, g, a), keep = _gapped([50, 51, 52])
    p = _write_csv(tmp_path / "imu.csv", HEADER, np.column_stack([t, g, a])[keep])
    (tmp_path / "imu.json").write_text(json.dumps({"sample_kind": "point", "rate_hz": 20.0}))
    with pytest.raises(insio.LogError, match=r"before line 52 .*3 samples dropped .*--max-gap-s"):
        insio.read_imu_csv(p)
    with pytest.raises(insio.LogError, match=r"3 samples dropped before line 52 \(0.15 s\): lon"):
        insio.read_imu_csv(p, max_gap_s=0.1)
    # An interval that is no whole number of sampling intervals is jitter, not a drop.
    rows = np.column_stack([t, g, a])
    rows[60, 0] += 0.5 / 20.0
    _write_csv(tmp_path / "imu.csv", HEADER, rows)
    with pytest.raises(insio.LogError, match="gap, jitter or wrong rate"):
        insio.read_imu_csv(p, max_gap_s=1.0)
    with pytest.raises(insio.LogError, match="max_gap_s = -1.*expected a number >= 0"):
        insio.validate_time(t, "x", 20.0, max_gap_s=-1.0)


def test_bridged_samples_are_the_chord_and_marked(tmp_path):
    """Put-back stamps are the lost ones; values are the straight line between neighbours."""
    drop = [10, 40, 41, 42, 43, 120]
    (t, g, a), keep = _gapped(drop)
    # A signal linear in time is put back exactly; a quadratic one misses by its chord.
    a[:, 0] = 0.3 * t
    a[:, 1] = t**2
    p = _write_csv(tmp_path / "imu.csv", HEADER, np.column_stack([t, g, a])[keep])
    (tmp_path / "imu.json").write_text(json.dumps({"sample_kind": "point", "rate_hz": 20.0}))
    log = insio.read_imu_csv(p, max_gap_s=0.2)
    np.testing.assert_allclose(log.t, t, atol=1e-12)
    np.testing.assert_array_equal(np.flatnonzero(log.filled), drop)
    real = ~log.filled
    np.testing.assert_allclose(log.gyro[real], g[keep], rtol=1e-12)  # the read samples as read
    np.testing.assert_allclose(log.accel[:, 0], a[:, 0], atol=1e-12)
    # x = t^2 through t0 and t0 + m dt, at t0 + j dt: the chord is above by j (m - j) dt^2
    dt = 0.05
    for k, j, m in ((10, 1, 2), (40, 1, 5), (42, 3, 5), (120, 1, 2)):
        assert log.accel[k, 1] - a[k, 1] == pytest.approx(j * (m - j) * dt**2, rel=1e-9)
    assert insio.gap_summary(log.t, log.filled) == {
        "samples": 6, "gaps": 3, "longest_s": pytest.approx(0.2)
    }  # fmt: skip
    assert np.flatnonzero(log.window(1.0, 3.0).filled).tolist() == [20, 21, 22, 23]  # 40-43
    # A log without drops reads the same with or without max_gap_s, and marks nothing.
    p2 = _write_csv(tmp_path / "imu.csv", HEADER, np.column_stack([t, g, a]))
    whole = insio.read_imu_csv(p2, max_gap_s=0.2)
    assert whole.filled is None
    np.testing.assert_array_equal(whole.accel, insio.read_imu_csv(p2).accel)
    # NPZ logs bridge alike.
    npz = insio.write_imu_npz(tmp_path / "log.npz", insio.read_imu_csv(p2).window(0.0, 10.0))
    with np.load(npz) as z:
        data = {k: z[k] for k in z.files}
    k = np.setdiff1d(np.arange(t.size), drop)
    np.savez(tmp_path / "gap.npz", t=data["t"][k], gyro=data["gyro"][k], accel=data["accel"][k],
             meta=data["meta"])  # fmt: skip
    back = insio.read_imu_log(tmp_path / "gap.npz", max_gap_s=0.2)
    np.testing.assert_array_equal(np.flatnonzero(back.filled), drop)
    np.testing.assert_allclose(back.accel[:, 0], a[:, 0], atol=1e-9)


def test_a_bridged_log_keeps_its_mark_through_npz(tmp_path):
    """Written and read back, put-back samples stay marked, and a second bridging keeps them."""
    drop = [10, 40, 41]
    (t, g, a), keep = _gapped(drop)
    p = _write_csv(tmp_path / "imu.csv", HEADER, np.column_stack([t, g, a])[keep])
    (tmp_path / "imu.json").write_text(json.dumps({"sample_kind": "point", "rate_hz": 20.0}))
    log = insio.read_imu_csv(p, max_gap_s=0.2)
    back = insio.read_imu_log(insio.write_imu_npz(tmp_path / "b.npz", log))
    np.testing.assert_array_equal(back.filled, log.filled)
    np.testing.assert_array_equal(back.accel, log.accel)
    with np.load(tmp_path / "b.npz") as z:
        data = {k: z[k] for k in z.files}
    k = np.setdiff1d(np.arange(t.size), [100])  # one more lost, after the first bridging
    np.savez(tmp_path / "c.npz", **{n: data[n][k] for n in ("t", "gyro", "accel", "filled")},
             meta=data["meta"])  # fmt: skip
    again = insio.read_imu_log(tmp_path / "c.npz", max_gap_s=0.2)
    np.testing.assert_array_equal(np.flatnonzero(again.filled), [10, 40, 41, 100])
    np.savez(tmp_path / "d.npz", **{n: data[n] for n in ("t", "gyro", "accel")},
             filled=data["filled"].astype(int), meta=data["meta"])  # fmt: skip
    with pytest.raises(insio.LogError, match="array 'filled' has dtype int64 .* expected bool"):
        insio.read_imu_log(tmp_path / "d.npz")


def test_stamps_that_jitter_need_a_wider_rate_tol(tmp_path):
    """A logger's stamps may jitter while the IMU samples evenly: refused at the default 5 %,
    read at a tolerance that covers them, with drops still found and bridged."""
    t, g, a = _samples()
    rng = np.random.default_rng(9)
    ts = t + rng.uniform(-0.004, 0.004, t.size)  # +-8 % of an interval each side, at most
    ts[0] = t[0]
    keep = np.setdiff1d(np.arange(t.size), [70, 71])
    p = _write_csv(tmp_path / "imu.csv", HEADER, np.column_stack([ts, g, a])[keep])
    (tmp_path / "imu.json").write_text(json.dumps({"sample_kind": "point", "rate_hz": 20.0}))
    with pytest.raises(insio.LogError, match="by more than 5% .*--rate-tol, widens"):
        insio.read_imu_csv(p, max_gap_s=0.2)
    log = insio.read_imu_csv(p, max_gap_s=0.2, rate_tol=0.2)
    assert log.rate_hz == 20.0 and np.flatnonzero(log.filled).tolist() == [70, 71]
    np.testing.assert_array_equal(log.t[~log.filled], ts[keep])
    with pytest.raises(insio.LogError, match=r"rate_tol = 0.5: expected a fraction in \(0, 0.5\)"):
        insio.read_imu_csv(p, rate_tol=0.5)


def test_the_readme_documents_the_trajectory_columns_as_written():
    """The README's table of trial outputs lists truth.csv's columns; they are the code's."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    (row,) = [ln for ln in readme.splitlines() if ln.startswith("| `truth.csv` |")]
    listed = row.split("`")[3]  # the first backticked span after the file's name
    assert tuple(c.strip() for c in listed.split(",")) == insio.TRAJECTORY_COLUMNS
    (nav_row,) = [ln for ln in readme.splitlines() if ln.startswith("| `nav.csv` |")]
    assert f"`{insio.NAV_CSV_MARK}`" in nav_row



def test_a_file_that_is_no_npz_archive_is_named_as_such(tmp_path):
    """Text or a broken zip named .npz ended in zipfile's BadZipFile traceback, or in
    numpy's advice about pickled data (np.load tries a non-zip file as a pickle)."""
    t, g, a = _samples()
    good = insio.write_imu_npz(
        tmp_path / "good.npz", insio.ImuLog(t, g, a, "point", 20.0)
    )
    assert insio.read_imu_log(good).kind == "point"
    for name, data in (("text.npz", b"hello"), ("zip.npz", b"PK\x03\x04garbage")):
        (tmp_path / name).write_bytes(data)
        with pytest.raises(insio.LogError, match=rf"{name}: not an NPZ archive"):
            insio.read_imu_log(tmp_path / name)
    np.savez(tmp_path / "part.npz", t=t, gyro=g, meta=np.array("{}"))
    with pytest.raises(insio.LogError, match=r"part\.npz: missing array 'accel'"):
        insio.read_imu_log(tmp_path / "part.npz")


def test_a_stated_rate_that_most_intervals_miss_is_named_as_the_rate(tmp_path, good_rows):
    """``rate_hz = 100`` on a 20 Hz log was reported at its first interval as '4 samples
    dropped': a gap, where the stated rate (or the stamps' unit) is what is wrong."""
    p = _write_csv(tmp_path / "a.csv", HEADER, good_rows)
    with pytest.raises(insio.LogError, match=r"a\.csv: rate_hz = 100: expected the log's rate, "
                       r"20 Hz from its median interval 0\.05 s \(or the stamps in another unit\)"):
        insio.read_csv_log(p, kind="point", rate_hz=100.0)
    gap = good_rows[np.r_[0:20, 24:50]]  # four samples lost: the rate is right, the log is not
    with pytest.raises(insio.LogError, match=r"4 samples dropped"):
        insio.read_csv_log(_write_csv(tmp_path / "g.csv", HEADER, gap), kind="point", rate_hz=20.0)
