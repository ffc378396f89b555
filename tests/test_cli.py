"""The command line: outputs of trial and nav, and one-line errors with exit code 2."""

import csv
import io
import json
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest

from bench.cli import main
from bench.config import load_toml


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *args], capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def static_trial(tmp_path_factory):
    out = tmp_path_factory.mktemp("trial")
    rc = main(
        ["trial", "--scenario", "static-60", "--seed", "3", "--out", str(out), "--no-figures"]
    )
    assert rc == 0
    return out


def test_trial_writes_the_documented_outputs(static_trial):
    for name in (
        "config.toml",
        "truth.csv",
        "imu.csv",
        "imu_counts.csv",
        "imu.json",
        "imu.npz",
        "odometer.csv",
        "gnss.csv",
        "nav.csv",
        "metrics.json",
    ):
        assert (static_trial / name).is_file(), name
    m = json.loads((static_trial / "metrics.json").read_text())
    for key in (
        "twodrms_m",
        "cep_m",
        "r95_m",
        "final_error_m",
        "max_error_m",
        "distance_m",
        "drift_pct",
    ):
        assert key in m
    truth_cols = (static_trial / "truth.csv").read_text().splitlines()[0]
    mark, nav_cols = (static_trial / "nav.csv").read_text().splitlines()[:2]
    assert truth_cols == nav_cols == (  # degrees at the edge, and the names say so
        "t_s,lat_deg,lon_deg,alt_m,v_n_m_s,v_e_m_s,v_d_m_s,roll_deg,pitch_deg,yaw_deg,"
        "north_m,east_m,down_m"
    )
    assert mark == "# insbench nav.csv: a navigation solution, not a truth"
    assert (static_trial / "imu.csv").read_text().splitlines()[0] == (
        "t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z"
    )


def _trial_init(trial_dir):
    """The nav flags that tell the INS what the trial's INS was told at the start."""
    m = json.loads((trial_dir / "metrics.json").read_text())
    i = m["initial"]
    return [
        "--init-lat-deg",
        repr(i["lat_deg"]),
        "--init-lon-deg",
        repr(i["lon_deg"]),
        "--init-alt-m",
        repr(i["alt_m"]),
        "--init-yaw-deg",
        repr(i["yaw_deg"]),
        "--init-yaw-sigma-deg",
        repr(i["sigma_yaw_deg"]),
        "--aids",
        m["aids"],
    ]


def test_nav_on_the_trial_log_reproduces_the_trial(static_trial, tmp_path):
    """ins runs on the log file as it ran in memory: same errors, CSV rounding aside."""
    rc = main(
        [
            "nav",
            str(static_trial / "imu.csv"),
            "--out",
            str(tmp_path),
            "--truth",
            str(static_trial / "truth.csv"),
            *_trial_init(static_trial),
        ]
    )
    assert rc == 0
    a = json.loads((static_trial / "metrics.json").read_text())
    b = json.loads((tmp_path / "metrics.json").read_text())
    assert b["alignment"]["method"] == "known_heading"
    assert b["final_error_m"] == pytest.approx(a["final_error_m"], rel=1e-3, abs=1e-3)
    assert b["twodrms_m"] == pytest.approx(a["twodrms_m"], rel=1e-3, abs=1e-3)


def test_nav_refuses_a_nav_csv_as_its_truth_before_it_navigates(static_trial, tmp_path, capsys):
    """Scored against a navigation solution (its own, say) a run would read 0 m: exit 2, one
    line, before the navigation, so nothing is written."""
    out = tmp_path / "o"
    args = ["nav", str(static_trial / "imu.csv"), "--out", str(out), *_trial_init(static_trial)]
    assert main([*args, "--truth", str(static_trial / "nav.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a navigation solution (nav.csv), not a truth" in err
    assert not out.exists()


def _trial_and_nav(tmp_path, trial_args, nav_args=()):
    """Run a trial into ``tmp_path/trial``, then ``insbench nav`` on its log with its truth
    into ``tmp_path/nav``; return the trial's folder and both metrics.json."""
    trial_dir = tmp_path / "trial"
    assert main(["trial", *trial_args, "--out", str(trial_dir), "--no-figures"]) == 0
    nav = ["nav", str(trial_dir / "imu.csv"), "--out", str(tmp_path / "nav"), *nav_args]
    assert main([*nav, "--truth", str(trial_dir / "truth.csv"), *_trial_init(trial_dir)]) == 0
    a = json.loads((trial_dir / "metrics.json").read_text())
    b = json.loads((tmp_path / "nav" / "metrics.json").read_text())
    return trial_dir, a, b


def test_nav_says_over_which_times_it_scored_a_shorter_truth(static_trial, tmp_path, capsys):
    lines = (static_trial / "truth.csv").read_text().splitlines()
    short = tmp_path / "truth.csv"
    short.write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    t_last = float(lines[len(lines) // 2 - 1].split(",")[0])
    nav = ["nav", str(static_trial / "imu.csv"), "--out", str(tmp_path / "o"), "--truth",
           str(short), *_trial_init(static_trial)]  # fmt: skip
    assert main(nav) == 0
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["t_end_s"] <= t_last + 1e-9 and m["t_end_s"] > t_last - 0.1
    err = capsys.readouterr().err
    assert f"scored over t = {m['t_start_s']:.2f} .. {m['t_end_s']:.2f} s" in err, err


def test_nav_on_a_gnss_trial_reads_the_fixes_slow_error_from_gnss_csv(tmp_path):
    """gnss.csv names the receiver's slow error: nav estimates it as the trial did."""
    args = ["--scenario", "static-60", "--seed", "3", "--aids", "zupt+gnss"]
    trial_dir, a, b = _trial_and_nav(tmp_path, args)
    first = (trial_dir / "gnss.csv").read_text().splitlines()[0]
    assert "corr_sigma_ned_m = [1.0, 1.0, 2.0]; corr_time_s = 60.0" in first, first
    assert b["final_error_m"] == pytest.approx(a["final_error_m"], rel=1e-3, abs=1e-3)
    ga, gb = a["estimated_gnss_error"], b["estimated_gnss_error"]
    assert gb["sigma_ned_m"] == pytest.approx(ga["sigma_ned_m"], rel=1e-3)
    assert gb["estimate_ned_m"] == pytest.approx(ga["estimate_ned_m"], abs=1e-2)


def test_nav_on_the_trial_log_estimates_what_the_trial_estimated(tmp_path):
    """imu.json carries nav.estimate_scale_factors: both metrics.json report the estimate.

    Both also carry the updates' summary, which adds up innovations.csv.
    """
    args = ["--scenario", "static-60", "--seed", "3", "--set", "nav.estimate_scale_factors=gz"]
    trial_dir, ma, mb = _trial_and_nav(tmp_path, [*args, "--aids", "zupt"])
    a, b = ma["estimated_scale_factors"], mb["estimated_scale_factors"]
    assert list(a) == list(b) == ["gz"]
    assert b["gz"]["sigma_ppm"] == pytest.approx(a["gz"]["sigma_ppm"], rel=1e-3)
    assert b["gz"]["estimate_ppm"] == pytest.approx(a["gz"]["estimate_ppm"], abs=1e-3 * 1e4)
    assert (tmp_path / "nav" / "updates.png").is_file()  # the nav path draws the updates
    assert not (trial_dir / "updates.png").exists()  # --no-figures
    ua, ub = ma["updates"], mb["updates"]
    rows = list(csv.DictReader(open(trial_dir / "innovations.csv")))
    assert set(ua) == set(ub) == {"velocity", "zaru"}
    for name, u in ua.items():
        mine = [r for r in rows if r["type"] == name]
        assert u["count"] == ub[name]["count"] == len(mine) > 100
        assert u["mean_nis"] == pytest.approx(np.mean([float(r["nis"]) for r in mine]), rel=1e-5)
        # whiteness: the lag-1 correlation of y / sigma over neighbouring updates, from the CSV
        tt = np.array([float(r["t_s"]) for r in mine])
        z = np.array([[float(r[f"y{i}"]) / float(r[f"sigma{i}"]) for i in (1, 2, 3)] for r in mine])
        pair = np.isclose(np.diff(tt), np.median(np.diff(tt)), rtol=0.25, atol=0)
        a, b = z[:-1][pair], z[1:][pair]
        rho = np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b))
        assert u["lag1_correlation"] == pytest.approx(rho, abs=1e-4)
        assert u["lag1_correlation"] == pytest.approx(ub[name]["lag1_correlation"], abs=1e-4)
        assert u["lag1_bound"] == pytest.approx(1.96 / np.sqrt(a.size), rel=1e-3)
        moves = [np.hypot(float(r["d_north_m"]), float(r["d_east_m"])) for r in mine]
        assert u["position_change_m"] == pytest.approx(sum(moves), rel=1e-4) and sum(moves) > 0
        # at a standstill the yaw gain is masked: the stops never turn the heading
        assert u["heading_change_abs_deg"] == 0.0
        assert all(float(r["d_rot_d_deg"]) == 0.0 for r in mine)
    # Without --truth, a real log's case: metrics.json holds what the filter says of itself
    # (the same updates, NIS and whiteness, its own 2drms), and no score.
    alone = tmp_path / "alone"
    nav = ["nav", str(trial_dir / "imu.csv"), "--out", str(alone)]
    assert main([*nav, *_trial_init(trial_dir)]) == 0
    m = json.loads((alone / "metrics.json").read_text())
    assert m["updates"] == ub
    assert m["predicted_twodrms_m"] > 0
    assert m["estimated_scale_factors"] == json.loads(
        (tmp_path / "nav" / "metrics.json").read_text()
    )["estimated_scale_factors"]
    assert not {"twodrms_m", "final_error_m", "drift_pct"} & set(m)


def test_nav_without_heading_gyrocompasses_and_reports_it_unusable(
    static_trial, tmp_path, capsys
):
    rc = main(
        [
            "nav",
            str(static_trial / "imu.csv"),
            "--out",
            str(tmp_path),
            "--truth",
            str(static_trial / "truth.csv"),
        ]
    )
    assert rc == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["alignment"]["method"] == "gyrocompass"
    assert m["alignment"]["usable"] is False
    assert m["alignment"]["sigma_yaw_deg"] > 90.0
    warn = [x for x in capsys.readouterr().err.splitlines() if "warning" in x]
    assert len(warn) == 1  # on the terminal too, not only in metrics.json
    assert "gyrocompass alignment is unusable" in warn[0] and "--init-yaw-deg" in warn[0]


def test_a_gyro_in_deg_s_read_as_rad_s_is_named_under_a_known_heading(
    static_trial, tmp_path, capsys
):
    """Under ``--init-yaw-deg`` the gyro was not checked: a log in deg/s read as rad/s
    navigated 4770 m off without a word. Now its alignment is unusable, naming the unit; the
    warning and the aided error no longer advise the known yaw that was given."""
    tab = np.loadtxt(static_trial / "imu.csv", delimiter=",", skiprows=1)
    tab[:, 1:4] = np.rad2deg(tab[:, 1:4])
    np.savetxt(tmp_path / "log.csv", tab, delimiter=",", comments="", fmt="%.9g",
               header="t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z")  # fmt: skip
    (tmp_path / "spec.toml").write_text(
        'sample_kind = "point"\nerror_model = "paper"\n'
        "[site]\nlat_deg = 37.2833\nlon_deg = 127.0443\nalt_m = 50.0\n"
    )
    args = ["nav", str(tmp_path / "log.csv"), "--log-spec", str(tmp_path / "spec.toml"),
            "--init-yaw-deg", "0"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    (warn,) = [x for x in capsys.readouterr().err.splitlines() if "warning" in x]
    assert "known_heading alignment is unusable" in warn
    assert warn.endswith("not static or the gyro in deg/s, read as rad/s?): the solution says "
                         "little about the IMU")  # fmt: skip
    assert main([*args, "--aids", "zupt", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "read as rad/s?); expected a log that starts at rest, in the units its reader was " \
        "told" in err and "--init-yaw-deg" not in err


def test_aided_nav_after_unusable_gyrocompass_is_refused(static_trial, tmp_path, capsys):
    # Gyrocompassing the paper's gyros gives a yaw sigma of thousands of degrees: an aided
    # (linearised) filter started there goes to NaN. The CLI refuses, naming the way out.
    args = ["nav", str(static_trial / "imu.csv"), "--out", str(tmp_path), "--aids", "zupt"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "unusable" in err and "--init-yaw-deg" in err
    assert not (tmp_path / "nav.csv").exists()
    assert main([*args, "--init-yaw-deg", "0"]) == 0
    assert (tmp_path / "nav.csv").exists()
    assert "warning" not in capsys.readouterr().err  # a known yaw: nothing to warn of
    import ins

    assert ins.kernels_cached()  # the filter loop just ran: numba's cache file names match


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_cold_numba_cache_is_announced_on_a_terminal_only(tmp_path, monkeypatch):
    """The aided filter compiles for about a minute on a first run; a terminal is told so,
    after the drive's bar, instead of a silent wait. Not where it is cached, nor for a free
    inertial run (no filter loop), nor in CI logs."""
    import ins
    from bench.progress import compile_notice

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CI", raising=False)
    assert not ins.kernels_cached()
    term = _Terminal()
    assert compile_notice("navigate", "zupt+nhc", term)
    assert term.getvalue().startswith("navigate") and "compiling" in term.getvalue()
    for aids, stream in (("none", _Terminal()), ("zupt", io.StringIO())):
        assert not compile_notice("navigate", aids, stream)
        assert stream.getvalue() == ""
    monkeypatch.setenv("CI", "true")
    assert not compile_notice("navigate", "zupt", term := _Terminal()) and not term.getvalue()
    monkeypatch.delenv("CI")
    (tmp_path / "ins_0123").mkdir()
    (tmp_path / "ins_0123" / "errorstate.filter_loop-1234.py311.nbi").touch()
    assert ins.kernels_cached()
    assert not compile_notice("navigate", "zupt", term := _Terminal()) and not term.getvalue()


@pytest.mark.parametrize(
    "args, needle",
    [
        (["drive", "--scenario", "no-such-scenario"], "scenario"),
        (["drive", "--set", "drive.no_such_key=1"], "drive.no_such_key"),
        (["drive", "--set", "drive.cruise_speed_mps=-4"], "drive.cruise_speed_mps"),
        (["trial", "--sensor", "no-such-profile"], "profile"),
        (["drive", "--seed", "-1"], "seed"),
        (["figures", "--seed", "-1"], "--seed = -1: expected a non-negative integer"),
        (["drive", "--set", "nonsense"], "--set"),
        (["report", "--ordering-seeds", "-3"], "--ordering-seeds"),
        (["report", "--seeds", "0"], "--seeds"),
        (["mc", "--workers", "0"], "--workers"),
        (["mc", "--aids", ","], "--aids"),
        (["mc", "--aids", "zupt,zupt"], "--aids"),
        (["mc", "--aids", "zupt+nhc,nhc+zupt"], "distinct aid sets"),
        (["mc", "--aids", "zupt,warp"], "unknown aid 'warp'"),
        (["mc", "--aids", "none", "--nees"],
         "--nees with --aids = 'none': expected an aid set that runs the filter"),
        (["render", "--t", "10", "--t", "500"], "--t 500: after the end of the drive (124.43 s)"),
        (["render", "--t", "nan"], "times = [nan]: expected distinct non-negative finite times"),
        (["render", "--t", "3", "--t", "3"], "times = [3.0, 3.0]: expected distinct"),
        (["figures", "--allan-s", "nan"], "--allan-s = nan: expected a number > 0 and <= 36000"),
        (["figures", "--allan-s", "inf"], "--allan-s = inf: expected a number > 0 and <= 36000"),
        (["figures", "--allan-s", "1e12"], "a static run holds its 500 Hz sensor chain in memory"),
        (["drive", "--set", 'nav.align="static:0"'], "nav.align = 'static:0': expected"),
        (["trial", "--set", 'nav.calibrate="static"'], "nav.calibrate = 'static': expected"),
        (["trial", "--set", "nav.prefilter=true", "--set", 'nav.calibrate="none"'],
         "nav.prefilter = True: expected a calibration window"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(args, needle, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args, line",
    [
        (["trial", "static-60"],
         "insbench trial: error: unrecognized arguments: static-60 "
         "(a scenario is given as --scenario static-60)"),
        (["mc", "my.toml", "--seeds", "2"],
         "insbench mc: error: unrecognized arguments: my.toml "
         "(a scenario is given as --scenario my.toml)"),
        (["trial", "--scenario", "static-60", "extra"],
         "insbench trial: error: unrecognized arguments: extra"),
        (["trial", "static-60", "triangle-3"],
         "insbench trial: error: unrecognized arguments: static-60 triangle-3"),
        (["nav", "a.npz", "b.npz", "--out", "x"],
         "insbench nav: error: unrecognized arguments: b.npz"),
        (["perf", "--no-such"], "insbench perf: error: unrecognized arguments: --no-such"),
        (["scenarios", "static-60"],
         "insbench scenarios: error: unrecognized arguments: static-60"),
        (["report", "--seed", "5"],  # an abbreviation of --seeds that argparse took as it
         "insbench report: error: unrecognized arguments: --seed 5"),
        (["trial", "--scen", "static-60"],
         "insbench trial: error: unrecognized arguments: --scen static-60 "
         "(a scenario is given as --scenario static-60)"),
    ],
)
def test_a_stray_argument_is_its_commands_error(args, line, capsys):
    """Argparse's own report is the top parser's (``insbench: error``) whatever the command;
    here it names the command, and a bare scenario says which flag takes it."""
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
    assert capsys.readouterr().err == line + "\n"


@pytest.mark.parametrize("command", ["report", "mc"])
def test_an_output_that_cannot_be_written_fails_before_the_work(tmp_path, capsys, command):
    """A directory where report.md (summary.json) should go: one line and exit 2 at once,
    not a traceback after the whole Monte Carlo (a stop lost an 18-minute report so)."""
    name = {"report": "report.md", "mc": "summary.json"}[command]
    (tmp_path / name).mkdir()
    assert main([command, "--seeds", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert name in err and "is a directory" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "mc").exists() and not (tmp_path / "trials").exists()
    (tmp_path / name).rmdir()
    (tmp_path / "trials").write_text("")  # a file where a directory should be
    if command == "mc":
        assert main([command, "--seeds", "1", "--out", str(tmp_path)]) == 2
        assert "is a file" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["drive", "trial", "nav", "render", "figures"])
def test_an_output_folder_that_is_a_file_fails_before_the_work(tmp_path, capsys, command):
    """--out naming a file (or a folder inside one): one line and exit 2 at once; it was a
    FileExistsError traceback after the drive, the trial or the navigation had run."""
    (tmp_path / "f").write_text("")
    log = ["--init-yaw-deg", "0", str(tmp_path / "no-log.csv")] if command == "nav" else []
    for out in (tmp_path / "f", tmp_path / "f" / "sub"):
        assert main([command, *log, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "f: is a file; expected a directory" in err and err.count("\n") == 1, err


def test_check_writable_accepts_new_paths_and_names_the_bad_one(tmp_path):
    from ins.atomic import check_writable

    check_writable(tmp_path / "a" / "b" / "new.json", tmp_path / "x.md")  # creatable: fine
    (tmp_path / "f").write_text("")
    with pytest.raises(ValueError, match="f: is a file"):
        check_writable(tmp_path / "f" / "out.json")
    with pytest.raises(ValueError, match="is a directory"):
        check_writable(tmp_path)
    assert not list(tmp_path.rglob(".probe.*"))  # the probes leave nothing behind


def test_check_writable_refuses_a_folder_that_takes_no_file_whatever_its_mode_says(
    tmp_path, monkeypatch
):
    """A read-only mount or /proc passes os.access for root: the check makes a file."""
    import tempfile

    from ins.atomic import check_writable

    def refuse(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with pytest.raises(ValueError, match=r"cannot create a file there \(Read-only file system\)"):
        check_writable(tmp_path / "new" / "metrics.json")
    assert not (tmp_path / "new").exists()  # nothing made


def test_perf_refuses_an_unwritable_out_before_the_benchmarks(tmp_path, capsys):
    from bench.cli import main

    (tmp_path / "f").write_text("")
    assert main(["perf", "--quick", "--out", str(tmp_path / "f" / "perf.json")]) == 2
    err = capsys.readouterr().err
    assert "f: is a file; expected a directory" in err and err.count("\n") == 1, err


def test_malformed_toml_is_one_line_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[drive\nlaps = 3\n')
    p = run_cli("drive", "--scenario", str(bad), "--out", str(tmp_path / "o"))
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert "bad.toml" in p.stderr


def test_a_scenario_saved_with_a_byte_order_mark_loads_and_latin1_is_named(tmp_path):
    """Windows editors may save a scenario with a UTF-8 byte-order mark (tomllib refuses
    one as an invalid statement); a Latin-1 byte is a ConfigError naming it, not a codec
    traceback."""
    from bench.config import ConfigError, load_toml
    from bench.scenario import load_scenario

    text = 'name = "mine"\n# a lawn at 25 \u00b0C\n[drive]\nlaps = 1\n'
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_toml(bom) == {"name": "mine", "drive": {"laps": 1}}
    assert load_scenario(bom).drive.laps == 1
    latin = tmp_path / "latin.toml"
    latin.write_bytes(text.encode("latin-1"))
    with pytest.raises(ConfigError, match=r"expected UTF-8 text \(byte 0xb0 at line 2 is not\)"):
        load_toml(latin)


def _corrupt(src, dst, edit):
    dst.mkdir()
    shutil.copy(src / "imu.json", dst / "imu.json")
    lines = (src / "imu.csv").read_text().splitlines()
    (dst / "imu.csv").write_text("\n".join(edit(lines)) + "\n")
    return dst / "imu.csv"


@pytest.mark.parametrize(
    "name, edit, needle",
    [
        ("missing-column", lambda ls: [",".join(r.split(",")[:-1]) for r in ls], "accel_z"),
        (
            "nan",
            lambda ls: ls[:5] + [ls[5].replace(ls[5].split(",")[2], "nan", 1)] + ls[6:],
            "finite",
        ),
        ("backwards", lambda ls: ls[:5] + [ls[6], ls[5]] + ls[7:], "backwards"),
        ("duplicate", lambda ls: ls[:6] + [ls[5]] + ls[6:], "duplicate"),
    ],
)
def test_malformed_logs_get_one_error_and_exit_2(static_trial, tmp_path, name, edit, needle):
    path = _corrupt(static_trial, tmp_path / name, edit)
    p = run_cli("nav", str(path), "--out", str(tmp_path / "out"))
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    assert needle in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_unknown_units_in_the_log_metadata(static_trial, tmp_path):
    d = tmp_path / "units"
    d.mkdir()
    shutil.copy(static_trial / "imu.csv", d / "imu.csv")
    meta = json.loads((static_trial / "imu.json").read_text())
    meta["units"]["gyro"] = "furlongs/fortnight"
    (d / "imu.json").write_text(json.dumps(meta))
    p = run_cli("nav", str(d / "imu.csv"), "--out", str(tmp_path / "out"))
    assert p.returncode == 2
    assert "furlongs" in p.stderr
    assert "Traceback" not in p.stderr


def test_sensors_name_prints_the_shipped_profile_to_start_ones_own(tmp_path, capsys):
    """``insbench sensors NAME`` prints the shipped TOML (its datasheet and chosen marks
    with it); saved and renamed, it loads as a profile of its own with the same values."""
    from pathlib import Path

    import bench
    from bench.sensors.profile import load_profile

    shipped = Path(bench.__file__).parent / "profiles" / "bmi088.toml"
    assert main(["sensors", "bmi088"]) == 0
    text = capsys.readouterr().out
    assert text == shipped.read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text(text.replace('name = "bmi088"', 'name = "mine"'))
    assert load_profile(mine).name == "mine"
    assert load_profile(mine).error_model() == load_profile("bmi088").error_model()
    assert main(["sensors", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("insbench sensors: error: name = 'nosuch': expected a shipped profile")


def test_a_reader_that_closes_the_pipe_ends_the_command_quietly():
    """``insbench sensors | head -1`` ended in a BrokenPipeError traceback. Now exit 141
    (128 + SIGPIPE, as a shell tool ends) and nothing on stderr."""
    import os

    r, w = os.pipe()
    os.close(r)  # the reader is gone before the first line
    try:
        p = subprocess.run([sys.executable, "-m", "bench.cli", "sensors"], stdout=w,
                           stderr=subprocess.PIPE, text=True, timeout=120)  # fmt: skip
    finally:
        os.close(w)
    assert p.returncode == 141 and p.stderr == "", p.stderr


@pytest.mark.parametrize("command, folder", [("scenarios", "scenarios"), ("sensors", "profiles")])
def test_listing_names_every_shipped_file_with_its_description(command, folder, capsys):
    """``insbench scenarios`` and ``insbench sensors``: a line a shipped TOML, its name (what
    ``--scenario`` / ``--sensor`` take) and its description, read here from the files."""
    import tomllib
    from pathlib import Path

    import bench

    files = sorted((Path(bench.__file__).parent / folder).glob("*.toml"), key=lambda f: f.stem)
    assert len(files) >= 3
    assert main([command]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(files)
    for line, f in zip(lines, files, strict=True):
        name, description = line.split(maxsplit=1)
        assert name == f.stem
        assert description == tomllib.loads(f.read_text())["description"]


def _readme_commands() -> list[str]:
    """Every ``insbench`` command line of the README's code blocks, continuations joined,
    without a shell's redirection or pipe after it."""
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "README.md").read_text()
    lines = []
    for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, flags=re.S | re.M):
        for line in block.replace("\\\n", " ").splitlines():
            if line.startswith("insbench "):
                command = line.split(" # ")[0]
                lines.append(command.split(" > ")[0].split(" | ")[0].strip())  # no redirection
    return lines


@pytest.mark.parametrize("line", _readme_commands())
def test_every_readme_command_parses_and_its_settings_exist(line):
    """Each command the README shows is one the parser takes as it stands, and its scenario
    and ``--set`` keys load: a renamed flag or key breaks here, not in a user's shell."""
    import shlex

    from bench.cli import _parse, build_parser
    from bench.scenario import load_scenario

    args = _parse(build_parser(), shlex.split(line)[1:])
    if hasattr(args, "scenario"):
        load_scenario(args.scenario, args.sets)


def test_the_readme_shows_commands():
    commands = {c.split()[1] for c in _readme_commands()}
    assert {"trial", "drive", "nav", "mc", "compare", "report", "sensors"} <= commands


def test_every_flag_the_readmes_prose_names_is_its_commands(capsys):
    """The inline ``insbench CMD --flag ...`` spans of the README, which may hold
    placeholders (``--seed N``): each flag is in that command's ``--help``."""
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "README.md").read_text()
    spans = re.findall(r"`(insbench [a-z]+[^`]*)`", text)
    flags: dict[str, set[str]] = {}
    for span in spans:
        words = span.split()
        flags.setdefault(words[1], set()).update(w for w in words[2:] if w.startswith("--"))
    assert sum(map(len, flags.values())) >= 5
    for command, named in flags.items():
        with pytest.raises(SystemExit):
            main([command, "--help"])
        usage = capsys.readouterr().out
        for flag in named:
            assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", usage), (command, flag)


def test_config_prints_the_resolved_scenario(capsys):
    assert main(["config", "--scenario", "triangle-3-stops", "--set", "surface.roughness_m=0"]) == 0
    out = capsys.readouterr().out
    assert "roughness_m = 0.0" in out
    assert "corner_stop_s = 3.0" in out


def test_same_seed_same_bytes_through_the_cli(tmp_path):
    for d in ("a", "b"):
        assert (
            main(
                [
                    "trial",
                    "--scenario",
                    "static-60",
                    "--seed",
                    "5",
                    "--out",
                    str(tmp_path / d),
                    "--no-figures",
                    "--set",
                    "drive.final_standstill_s=5",
                ]
            )
            == 0
        )
    for name in ("truth.csv", "imu.csv", "nav.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    nav = np.loadtxt(tmp_path / "a" / "nav.csv", delimiter=",", skiprows=2)
    assert np.all(np.isfinite(nav))


def test_nav_reads_a_foreign_csv_through_a_log_spec(static_trial, tmp_path):
    """A log in ms, deg/s and g, FLU axes, renamed columns: same result as the bench's own log."""
    tab = np.loadtxt(static_trial / "imu.csv", delimiter=",", skiprows=1)
    flu = np.array([1.0, -1.0, -1.0])
    foreign = np.column_stack(
        [tab[:, 0] * 1000.0, np.rad2deg(tab[:, 1:4]) * flu, tab[:, 4:7] / 9.80665 * flu]
    )
    np.savetxt(
        tmp_path / "log.csv",
        foreign,
        delimiter=";",
        fmt="%.12g",
        comments="",
        header="time_ms;wx;wy;wz;ax;ay;az",
    )
    (tmp_path / "spec.toml").write_text(
        'sample_kind = "point"\nrate_hz = 20.0\nerror_model = "paper"\n'
        "[site]\nlat_deg = 37.2833\nlon_deg = 127.0443\nalt_m = 50.0\n"
        '[columns]\nt = "time_ms"\ngyro = ["wx", "wy", "wz"]\naccel = ["ax", "ay", "az"]\n'
        'time_unit = "ms"\ngyro_unit = "deg/s"\naccel_unit = "g"\ndelimiter = ";"\n'
        "gyro_sign = [1, -1, -1]\naccel_sign = [1, -1, -1]\n"
    )
    meta = json.loads((static_trial / "imu.json").read_text())
    start = meta["initial_position"]
    args = [
        "--init-yaw-deg",
        "0",
        "--imu-delay-s",
        ",".join(str(d) for d in meta["group_delay_s"]),
        "--init-lat-deg",
        str(start["lat_deg"]),
        "--init-lon-deg",
        str(start["lon_deg"]),
        "--init-alt-m",
        str(start["alt_m"]),
    ]
    assert (
        main(
            [
                "nav",
                str(tmp_path / "log.csv"),
                "--log-spec",
                str(tmp_path / "spec.toml"),
                "--out",
                str(tmp_path / "a"),
                "--truth",
                str(static_trial / "truth.csv"),
                *args,
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "nav",
                str(static_trial / "imu.csv"),
                "--out",
                str(tmp_path / "b"),
                "--truth",
                str(static_trial / "truth.csv"),
                *args,
            ]
        )
        == 0
    )
    a = json.loads((tmp_path / "a" / "metrics.json").read_text())
    b = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert a["final_error_m"] == pytest.approx(b["final_error_m"], rel=1e-6, abs=1e-6)


def test_a_run_into_an_earlier_runs_folder_leaves_none_of_its_files_behind(tmp_path):
    """An unaided trial into an aided one's folder kept its nav_sigma.csv, innovations.csv
    and updates.png, which then sat beside a nav.csv they do not describe; --no-figures kept
    the old PNGs. ``insbench nav`` into a trial's folder removes only its own stale outputs:
    the trial's log and truth, its input, stay. A file of the user's is never touched."""
    from bench.trial import TRIAL_FILES

    out = tmp_path / "run"
    base = ["--scenario", "static-60", "--seed", "3", "--out", str(out)]
    assert main(["trial", *base, "--aids", "zupt"]) == 0
    (out / "notes.txt").write_text("mine")
    assert {"nav_sigma.csv", "innovations.csv", "updates.png", "track.png"} <= {
        f.name for f in out.iterdir()
    }
    assert main(["trial", *base, "--aids", "none", "--no-figures"]) == 0
    left = {f.name for f in out.iterdir()}
    assert left == {"config.toml", "truth.csv", "imu.csv", "imu_counts.csv", "imu.json",
                    "imu.npz", "nav.csv", "odometer.csv", "gnss.csv", "mark.csv",
                    "metrics.json", "notes.txt"}  # fmt: skip
    assert left - {"notes.txt"} <= set(TRIAL_FILES)
    nav = ["nav", str(out / "imu.csv"), "--init-yaw-deg", "0", "--out", str(out)]
    assert main([*nav, "--aids", "zupt"]) == 0
    assert {"nav_sigma.csv", "innovations.csv", "updates.png"} <= {f.name for f in out.iterdir()}
    assert main(nav) == 0
    assert {f.name for f in out.iterdir()} == left


def test_a_log_specs_vehicle_table_sets_the_aids_as_imu_json_does(static_trial, tmp_path, capsys):
    """A foreign log had no way to give the NHC's point or the aids' settings: the NHC held
    the IMU's own point with AidConfig's defaults. ``[vehicle]`` takes imu.json's vehicle
    block: with the bench log's own, the foreign copy navigates to the byte as the bench log
    does; without it, not (the ZUPT sigma at rest differs); a misspelt key is named."""
    meta = json.loads((static_trial / "imu.json").read_text())
    start = meta["initial_position"]
    common = ["--aids", "zupt+nhc", "--init-yaw-deg", "0", "--imu-delay-s", "0",
              "--init-lat-deg", str(start["lat_deg"]), "--init-lon-deg", str(start["lon_deg"]),
              "--init-alt-m", str(start["alt_m"])]  # fmt: skip
    shutil.copy(static_trial / "imu.csv", tmp_path / "log.csv")
    site = "".join(f"{k} = {meta['site'][k]!r}\n" for k in ("lat_deg", "lon_deg", "alt_m"))
    base = f'sample_kind = "point"\nerror_model = "paper"\n[site]\n{site}'  # nav.csv's origin
    vehicle = "".join(f"{k} = {json.dumps(v)}\n" for k, v in meta["vehicle"].items())
    runs = {"bench": [str(static_trial / "imu.csv")]}
    for name, text in (("with", base + "[vehicle]\n" + vehicle), ("without", base)):
        (tmp_path / f"{name}.toml").write_text(text)
        runs[name] = [str(tmp_path / "log.csv"), "--log-spec", str(tmp_path / f"{name}.toml")]
    for name, log in runs.items():
        assert main(["nav", *log, *common, "--out", str(tmp_path / name)]) == 0
    nav = {n: (tmp_path / n / "nav.csv").read_bytes() for n in runs}
    assert nav["with"] == nav["bench"] and nav["without"] != nav["bench"]
    (tmp_path / "bad.toml").write_text(base + "[vehicle]\nnhc_lever_m = [-1, 0, 0.5]\n")
    bad = [str(tmp_path / "log.csv"), "--log-spec", str(tmp_path / "bad.toml")]
    capsys.readouterr()
    assert main(["nav", *bad, *common, "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    line = f"{tmp_path / 'bad.toml'}: vehicle.nhc_lever_m: unknown; expected one of nhc_lever_b_m"
    assert line in err
    assert err.count("\n") == 1 and not (tmp_path / "bad").exists()


def test_the_readmes_log_spec_reads_a_log_as_it_describes(static_trial, tmp_path):
    """The README's log-spec example, as it stands, on a log written as it says (ms, deg/s,
    g, FLU axes, its column names): the bench log's own solution."""
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "README.md").read_text()
    (spec,) = re.findall(r"^```toml\n(.*?)^```", text, flags=re.S | re.M)
    tab = np.loadtxt(static_trial / "imu.csv", delimiter=",", skiprows=1)
    flu = np.array([1.0, -1.0, -1.0])
    foreign = np.column_stack(
        [tab[:, 0] * 1000.0, np.rad2deg(tab[:, 1:4]) * flu, tab[:, 4:7] / 9.80665 * flu]
    )
    np.savetxt(tmp_path / "log.csv", foreign, delimiter=",", fmt="%.12g", comments="",
               header="time_ms,wx,wy,wz,ax,ay,az")  # fmt: skip
    # the spec says 100 Hz and the BMI088's model; this log is 20 Hz and the paper IMU's
    spec = spec.replace("rate_hz = 100.0", "rate_hz = 20.0").replace('"bmi088"', '"paper"')
    (tmp_path / "spec.toml").write_text(spec)
    start = json.loads((static_trial / "imu.json").read_text())["initial_position"]
    common = ["--init-yaw-deg", "0", "--init-alt-m", str(start["alt_m"]),
              "--init-lat-deg", str(start["lat_deg"]), "--init-lon-deg", str(start["lon_deg"]),
              "--imu-delay-s", "0"]  # fmt: skip
    a, b = tmp_path / "a", tmp_path / "b"
    log = [str(tmp_path / "log.csv"), "--log-spec", str(tmp_path / "spec.toml")]
    assert main(["nav", *log, "--out", str(a), *common]) == 0
    assert main(["nav", str(static_trial / "imu.csv"), "--out", str(b), *common]) == 0
    na = np.loadtxt(a / "nav.csv", delimiter=",", skiprows=2)
    nb = np.loadtxt(b / "nav.csv", delimiter=",", skiprows=2)
    assert na.shape == nb.shape
    assert np.allclose(na[:, 10:13], nb[:, 10:13], atol=1e-6)  # north, east, down, m


def test_the_readmes_python_example_is_insbench_nav(static_trial, tmp_path, capsys):
    """The README's script, run on a trial's folder, prints what ``insbench nav`` with the
    options it names prints (the vehicle block, the delays and the start mark included)."""
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "README.md").read_text()
    (code,) = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert code.count('"runs/t1/') == 2
    exec(compile(code.replace('"runs/t1/', f'"{static_trial}/'), "README.md", "exec"), {})
    script = capsys.readouterr().out.strip()
    args = ["nav", str(static_trial / "imu.npz"), "--aids", "zupt+nhc", "--init-yaw-deg", "0",
            "--truth", str(static_trial / "truth.csv"), "--out", str(tmp_path / "n")]  # fmt: skip
    assert main(args) == 0
    m = json.loads((tmp_path / "n" / "metrics.json").read_text())
    assert script == f"2drms {m['twodrms_m']:.3f} m, final {m['final_error_m']:.3f} m"


def test_bad_log_spec_is_a_one_line_error(static_trial, tmp_path, capsys):
    (tmp_path / "spec.toml").write_text('sample_kind = "point"\nerror_model = "paper"\nbogus = 1\n')
    assert (
        main(
            [
                "nav",
                str(static_trial / "imu.csv"),
                "--log-spec",
                str(tmp_path / "spec.toml"),
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    assert "bogus" in capsys.readouterr().err


@pytest.mark.parametrize(
    "spec, line",
    [
        ('error_model = "nosuch"\n',
         "error_model = 'nosuch': expected one of bmi088, hg4930, ideal, paper, paper-matched, "
         "a profile's TOML path or an [error_model] table"),
        ('error_model = "paper"\n[columns]\nt = "t_s"\ncolour = 3\n',
         "columns.colour = 3: expected a key of [columns]: t, gyro, accel, time_unit, gyro_unit, "
         "accel_unit, gyro_sign, accel_sign, delimiter"),
    ],
)
def test_a_log_spec_names_its_own_bad_key(tmp_path, capsys, spec, line):
    """Its error model was refused as ``sensor.profile`` (a scenario's key), and an unknown
    [columns] key as the whole table and a Python TypeError."""
    (tmp_path / "log.csv").write_text("t_s,gx,gy,gz,ax,ay,az\n0.05,0,0,0,0,0,-9.8\n")
    (tmp_path / "spec.toml").write_text('sample_kind = "point"\n' + spec)
    out = tmp_path / "o"
    log = [str(tmp_path / "log.csv"), "--log-spec", str(tmp_path / "spec.toml")]
    assert main(["nav", *log, "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"insbench nav: error: {line}\n"


#: static-60 cut to 25 s at rest (15 s + 10 s): these tests are about the folder, not the drift
SHORT = ["--set", "drive.final_standstill_s=10"]


def test_mc_resumes_with_a_new_aid_set_and_over_a_spoilt_seed_file(tmp_path):
    """Resumed --nees with an aid set the stored seeds lack (a KeyError traceback), or over a
    seed file that is not a result: those seeds are run again, the others reused."""
    base = ["mc", "--scenario", "static-60", "--seeds", "2", "--nees", "--workers", "1", *SHORT]
    out = ["--out", str(tmp_path)]
    assert main([*base, "--aids", "zupt", *out]) == 0
    one, two = tmp_path / "trials" / "seed-0001.json", tmp_path / "trials" / "seed-0002.json"
    assert main([*base, "--aids", "zupt,paper", *out]) == 0
    assert set(json.loads(one.read_text())["aids"]) == {"zupt", "paper"}
    stamp = two.stat().st_mtime_ns
    one.write_text("{not json")
    assert main([*base, "--aids", "zupt,paper", *out]) == 0
    assert set(json.loads(one.read_text())["aids"]) == {"zupt", "paper"}
    assert two.stat().st_mtime_ns == stamp  # reused


def test_mc_into_a_folder_of_another_configuration_is_refused_or_replaced(tmp_path, capsys):
    """A folder is one configuration's: a rerun with other settings would leave seeds of
    both in it (compare reads every seed file), so it is exit 2 naming the key, unless
    --replace, which deletes the old run's seeds, also those this run does not redo."""
    base = ["mc", "--scenario", "static-60", "--aids", "zupt", "--workers", "1", *SHORT]
    out = ["--out", str(tmp_path)]
    assert main([*base, "--seeds", "2", *out]) == 0
    capsys.readouterr()
    two = tmp_path / "trials" / "seed-0002.json"
    stamp = two.stat().st_mtime_ns
    other = [*base, "--seeds", "1", "--set", "sensor.profile='hg4930'", *out]
    assert main(other) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sensor.profile = 'paper' there, 'hg4930' here" in err
    assert "--replace" in err and two.stat().st_mtime_ns == stamp  # nothing touched
    assert load_toml(tmp_path / "config.toml")["sensor"]["profile"] == "paper"
    # the same configuration, another seed range: resumed, not refused
    assert main([*base, "--seeds", "1", "--seed", "2", *out]) == 0
    assert two.stat().st_mtime_ns == stamp
    assert main([*other, "--replace"]) == 0
    assert sorted(f.name for f in (tmp_path / "trials").iterdir()) == ["seed-0001.json"]
    assert load_toml(tmp_path / "config.toml")["sensor"]["profile"] == "hg4930"
    assert main(other) == 0  # now the folder's own configuration


def test_mc_writes_a_summary_and_resumes(tmp_path):
    args = [
        "mc",
        "--seeds",
        "2",
        "--aids",
        "zupt,zupt+nhc",
        "--set",
        "drive.laps=1",
        "--out",
        str(tmp_path),
        "--workers",
        "1",
    ]
    assert main(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["aids"]) == {"zupt", "zupt+nhc"}
    assert summary["seeds"] == [1, 2]
    seed_file = tmp_path / "trials" / "seed-0001.json"
    stamp = seed_file.stat().st_mtime_ns
    assert main(args) == 0  # resumes: the finished seeds are not run again
    assert seed_file.stat().st_mtime_ns == stamp
    text = (tmp_path / "summary.md").read_text()
    assert text.count("| zupt | ") == 1 + 2 and text.count("| zupt+nhc | ") == 1 + 3
    # what the seeds ran with, resolved: the override is there
    assert load_toml(tmp_path / "config.toml")["drive"]["laps"] == 1
    upd = summary["aids"]["zupt+nhc"]["updates"]
    assert upd["nhc"]["median_heading_change_abs_deg"] > 0.0  # the NHC turns the heading
    assert summary["aids"]["zupt"]["updates"]["velocity"]["heading_change_deg_rms"] == 0.0
    # A seed stored by other code or another scenario is run again, not reused.
    r = json.loads(seed_file.read_text())
    r["fingerprint"] = "stale"
    seed_file.write_text(json.dumps(r))
    assert main(args) == 0
    assert json.loads(seed_file.read_text())["fingerprint"] != "stale"


def test_the_npz_log_navigates_like_the_csv(static_trial, tmp_path):
    for name in ("imu.csv", "imu.npz"):
        assert (
            main(
                [
                    "nav",
                    str(static_trial / name),
                    "--out",
                    str(tmp_path / name),
                    "--truth",
                    str(static_trial / "truth.csv"),
                    "--init-yaw-deg",
                    "0",
                ]
            )
            == 0
        )
    a = json.loads((tmp_path / "imu.csv" / "metrics.json").read_text())
    b = json.loads((tmp_path / "imu.npz" / "metrics.json").read_text())
    assert b["final_error_m"] == pytest.approx(a["final_error_m"], rel=1e-4, abs=1e-4)


@pytest.mark.parametrize("flag, value", [("--align", "static:0"), ("--calibrate", "static:x")])
def test_a_bad_window_of_nav_names_its_flag(static_trial, tmp_path, capsys, flag, value):
    args = ["nav", str(static_trial / "imu.csv"), flag, value, "--init-yaw-deg", "0",
            "--out", str(tmp_path / "o")]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"{flag} = '{value}': expected static:SECONDS" in err and err.count("\n") == 1


@pytest.mark.parametrize("delay", ["0.1,0.2", "-0.01", "fast"])
def test_bad_imu_delay_is_a_one_line_error(static_trial, tmp_path, capsys, delay):
    args = ["nav", str(static_trial / "imu.csv"), "--imu-delay-s", delay, "--init-yaw-deg", "0",
            "--out", str(tmp_path / "o")]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--imu-delay-s" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "flags, line",
    [
        (["--init-lat-deg", "100"], "--init-lat-deg = 100: expected a number >= -89 and <= 89"),
        (["--init-lat-deg", "nan"], "--init-lat-deg = nan: expected a finite number"),
        (["--init-lon-deg", "500"], "--init-lon-deg = 500: expected a number >= -180 and <= 180"),
        (["--init-alt-m=-1e7"], "--init-alt-m = -1e+07: expected a number >= -1000 and <= 100000"),
        (["--init-yaw-deg", "inf"], "--init-yaw-deg = inf: expected a finite number (deg)"),
        (["--init-yaw-deg", "0", "--init-yaw-sigma-deg", "-1"],
         "--init-yaw-sigma-deg = -1: expected a number >= 0 and <= 180 (deg)"),
        (["--init-yaw-deg", "0", "--init-yaw-sigma-deg", "1e9"],
         "--init-yaw-sigma-deg = 1e+09: expected a number >= 0 and <= 180 (deg)"),
    ],
)
def test_bad_initial_conditions_are_refused_in_the_flags_units(
    static_trial, tmp_path, capsys, flags, line
):
    """Latitude 100 deg navigated (NED has no such point), and a negative yaw sigma was
    refused in radians, under an inner name (``sigma_yaw = -0.01745...``). The position's
    ranges are a log spec's ``[site]``'s."""
    out = tmp_path / "o"
    assert main(["nav", str(static_trial / "imu.csv"), *flags, "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"insbench nav: error: {line}\n"
    assert not out.exists()


def test_a_heading_past_a_turn_is_the_same_heading(static_trial, tmp_path):
    """``--init-yaw-deg 720`` was refused by the pipeline's check in radians; a heading of
    two turns is north, and navigates as 0 does, to the byte."""
    for deg in ("0", "720"):
        assert main(["nav", str(static_trial / "imu.csv"), "--init-yaw-deg", deg,
                     "--out", str(tmp_path / deg)]) == 0  # fmt: skip
    assert (tmp_path / "0" / "nav.csv").read_bytes() == (tmp_path / "720" / "nav.csv").read_bytes()


def test_a_failed_seed_of_a_pooled_mc_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    """A seed's failure crosses the process pool (it was a BrokenProcessPool traceback: the
    failures did not unpickle) and names the seed."""
    from bench.car import Car

    monkeypatch.setattr(Car, "set_controls", lambda self, data, sl, sr, drive: None)  # forked
    short = ["course.side_m=20", "course.corner_radius_m=2", "drive.laps=1"]
    sets = [x for s in short for x in ("--set", s)]
    args = ["mc", "--scenario", "triangle-3", *sets, "--seeds", "2", "--workers", "2"]
    assert main([*args, "--aids", "zupt", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("insbench mc: failed: seed ") and "the car drove" in err, err
    assert len(err.strip().splitlines()) == 1


def test_bad_input_found_in_a_pooled_worker_is_one_line_and_exit_2(
    tmp_path, monkeypatch, capsys
):
    """A ConfigError raised in a worker (here by a patched car; a sensor profile's rate
    against the scenario's step is checked there) crossed the pool as a BrokenProcessPool
    traceback: it did not unpickle."""
    from bench.car import Car
    from bench.config import ConfigError

    def bad(self, data, sl, sr, drive):  # noqa: ANN001, ANN202 - forked into the workers
        raise ConfigError("sensor.output.rate_hz", 21.0, "a divisor of the physics rate")

    monkeypatch.setattr(Car, "set_controls", bad)
    short = ["course.side_m=20", "course.corner_radius_m=2", "drive.laps=1"]
    sets = [x for s in short for x in ("--set", s)]
    args = ["mc", "--scenario", "triangle-3", *sets, "--seeds", "2", "--workers", "2"]
    assert main([*args, "--aids", "zupt", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == (
        "insbench mc: error: sensor.output.rate_hz = 21: expected a divisor of the physics "
        "rate\n"
    )


@pytest.mark.parametrize(
    "flag, line",
    [
        (["--sensor", "no-such"], "sensor.profile = 'no-such': expected one of "),
        (["--set", 'sensor.profile="no-such"'], "sensor.profile = 'no-such': expected one of "),
        (["--set", "sim.truth_rate_hz=7"],
         "sim.truth_rate_hz = 7: expected an integer divisor of the physics rate 500 Hz "
         "(sim.timestep_s = 0.002)"),
        (["--set", "sensor.temperature_c=80"],
         "sensor.temperature_c = 80: expected within the paper profile's operating range -10 to "
         "60 degC"),
        (["--set", "sensor.temperature_rise_c=40"],
         "sensor.temperature_rise_c = 40: expected a rise that keeps temperature_c + rise = 65 "
         "degC within the paper profile's operating range -10 to 60 degC"),
        (["--sensor", "{tmp}/p30.toml"],
         "sim.timestep_s = 0.002: expected a step that suits the p30 profile (output.rate_hz = "
         "30: expected an integer divisor of the physics rate 500 Hz)"),
    ],
)
def test_a_bad_profile_or_rate_is_refused_on_load(flag, line, tmp_path, capsys):
    """Before, the scenario's sensor profile and its rates were checked in the trial, half-way
    (the truth's rate as ``rate_hz = 7``, without its key); ``mc`` over two seeds then ended
    in a worker, as a traceback. A temperature outside the profile's operating range, where
    its temperature coefficient says nothing, ended in the alignment (as not static)."""
    (tmp_path / "p30.toml").write_text('name = "p30"\n[output]\nrate_hz = 30\n')
    flag = [f.format(tmp=tmp_path) for f in flag]
    for command in (["config"], ["mc", "--seeds", "2", "--out", str(tmp_path / "mc")]):
        assert main([*command, *flag]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"insbench {command[0]}: error: {line}"), err
        assert len(err.splitlines()) == 1
    assert not (tmp_path / "mc").exists()


@pytest.mark.parametrize(
    "sets, line",
    [
        (["drive.standstill_s=1e9"],
         "drive.standstill_s = 1e+09: expected a drive of at most 14400 s (7.2e+06 physics "
         "steps of sim.timestep_s = 0.002 s, each kept in memory, about 0.9 kB a step); this "
         "one plans 1e+09 s or more"),
        (["drive.corner_stop_s=1e7"], "drive.corner_stop_s = 1e+07: expected a drive of at most"),
        (["course.side_m=1000", "drive.laps=100"],
         "drive.laps = 100: expected a drive of at most 14400 s"),
        (["drive.final_standstill_s=4000", "sim.timestep_s=0.0005"],
         "drive.final_standstill_s = 4000: expected a drive of at most 3600 s (7.2e+06 physics "
         "steps of sim.timestep_s = 0.0005 s"),
        (["surface.resolution_m=1e-5"],
         "surface.resolution_m = 1e-05: expected a spacing that gives at most 2e+08 "
         "height-field cells; on this course (40 m sides) it gives 4721536 x 4464098 = 2.11e+13"),
        (["surface.correlation_m=1e6"], "surface.correlation_m = 1e+06: expected a number > 0"),
    ],
)
def test_a_drive_or_ground_too_large_to_hold_is_refused_on_load(sets, line, capsys):
    """These ended in numpy's allocation errors (745 GiB for the speed profile of a 1e9 s
    standstill, 153 TiB for a 10 um height field) or ran for hours; now one line on load."""
    flags = [a for kv in sets for a in ("--set", kv)]
    assert main(["config", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"insbench config: error: {line}") and err.count("\n") == 1, err


@pytest.mark.parametrize(
    "sets, line",
    [
        (["odometer.rate_hz=1000"],
         "odometer.rate_hz = 1000: expected an integer divisor of the physics rate 500 Hz "
         "(sim.timestep_s = 0.002)"),
        (["odometer.rate_hz=7"], "odometer.rate_hz = 7: expected an integer divisor"),
        (['odometer.wheels=["RL","RL"]'],
         "odometer.wheels = ['RL', 'RL']: expected distinct names from FL, FR, RL, RR"),
        (['odometer.wheels=["XX"]'], "odometer.wheels = ['XX']: expected distinct names"),
        (["odometer.wheels=[]"], "odometer.wheels = []: expected distinct names"),
        (["gnss.lever_b=[1e9,0,0]"],
         "gnss.lever_b = [1000000000.0, 0.0, 0.0]: expected a point on the car: each component "
         "within +-10 m of the IMU (body FRD)"),
        (["odometer.lever_b=[0,-11,0]"], "odometer.lever_b = [0.0, -11.0, 0.0]: expected a point"),
        (["gnss.sigma_white_m=[1,0,1]", "gnss.sigma_corr_m=[0,0,0]"],
         "gnss.sigma_white_m = [1.0, 0.0, 1.0]: expected a sigma > 0 on every axis with "
         "sigma_corr_m = [0.0, 0.0, 0.0] (a near-perfect receiver: 1e-3)"),
    ],
)
def test_an_aids_sensor_setting_that_a_trial_cannot_honour_is_refused_on_load(sets, line, capsys):
    """Each was taken: an odometer at 1000 Hz on the 500 Hz step read zero on every other
    sample and twice the speed on the rest; a wheel named twice counted twice; an unknown
    wheel was refused only in the trial; a GNSS of zero sigma wrote a gnss.csv that
    ``insbench nav`` refuses (its sigma must be > 0)."""
    flags = [a for kv in sets for a in ("--set", kv)]
    assert main(["config", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"insbench config: error: {line}") and err.count("\n") == 1, err


def test_the_largest_shipped_sizes_still_load():
    """The limits leave room for what the bench documents: a 1000 m course at the default
    0.1 m grid (8.8e7 cells) and a standstill of most of the 4 h."""
    from bench import surface
    from bench.course import Course
    from bench.scenario import MAX_GROUND_CELLS, load_scenario

    big = load_scenario("triangle-3", ["course.side_m=1000", "drive.laps=2"])
    nrow, ncol = surface.grid_shape(0.1, surface.ground_box(Course(big.course).xy)[1])
    assert 8e7 < nrow * ncol < MAX_GROUND_CELLS
    assert load_scenario("static-60", ["drive.standstill_s=14000"]).drive.standstill_s == 14000


def test_a_rest_that_ends_within_its_static_window_is_refused_before_the_drive(tmp_path, capsys):
    """A drive at rest (no laps) no longer than the static window was driven, then failed:
    ``truth has 1 samples`` for a drive of 0 s (no key named), or the pipeline's 'the log
    ends within its static window'. Now one line on the key to lengthen, before the drive."""
    cases = [
        (["drive.final_standstill_s=0"], "15 s"),
        (["drive.laps=0", "drive.standstill_s=0", "drive.final_standstill_s=0"], "0 s"),
    ]
    for sets, rest in cases:
        flags = [a for kv in sets for a in ("--set", kv)]
        for command in ("trial", "mc"):
            out = tmp_path / command
            assert main([command, "--scenario", "static-60", *flags, "--out", str(out)]) == 2
            assert capsys.readouterr().err == (
                f"insbench {command}: error: drive.final_standstill_s = 0: expected a rest that "
                "goes on after the static window (15 s, nav.align and nav.calibrate), with samples "
                f"to navigate (drive.standstill_s + final_standstill_s = {rest})\n"
            )
            assert not out.exists()
    ok = ["--scenario", "static-60", "--set", "drive.final_standstill_s=0"]
    assert main(["drive", *ok, "--out", str(tmp_path / "d")]) == 0  # a drive alone may


def test_a_static_window_past_the_start_standstill_is_refused_where_it_navigates(
    tmp_path, capsys
):
    """``drive.standstill_s = 5`` under the default 15 s windows aligned and calibrated on
    the car driving off (1375 m of 2drms). A drive alone may start sooner."""
    line = ("nav.align = 'static:15': expected a static window within the start's standstill "
            "(drive.standstill_s = 5 s): the car drives off after it\n")  # fmt: skip
    short = ["--set", "drive.standstill_s=5"]
    for command in ("trial", "mc"):
        out = tmp_path / command
        assert main([command, *short, "--out", str(out)]) == 2
        assert capsys.readouterr().err == f"insbench {command}: error: {line}"
        assert not out.exists()
    calibrate = ["--set", 'nav.align="static:5"', "--set", 'nav.calibrate="static:6"']
    assert main(["trial", *short, *calibrate, "--out", str(tmp_path / "c")]) == 2
    assert "nav.calibrate = 'static:6': expected a static window" in capsys.readouterr().err
    assert main(["config", *short]) == 0
    from bench.scenario import load_scenario

    five = ["drive.standstill_s=5", 'nav.align="static:5"', 'nav.calibrate="static:5"']
    load_scenario("triangle-3", five).check_navigation_windows()
    load_scenario("static-60", ["drive.standstill_s=5"]).check_navigation_windows()  # no laps


def test_the_failures_cross_a_process_boundary():
    import pickle

    from bench.config import ConfigError
    from bench.montecarlo import SeedFailed
    from bench.sim import DriveFailed, SimulationDiverged
    from ins.errors import NavigationDiverged
    from ins.io import LogError

    failures = (
        SimulationDiverged("chassis", 12.5, "nan in qacc"), DriveFailed(0.2, 51.8),
        NavigationDiverged(49.9, "zupt"), NavigationDiverged(913.8, "nhc", 41.2),
        SeedFailed(7, "navigation diverged"),
        ConfigError("drive.laps", 0, "an integer >= 1"), LogError("imu.csv: line 3: NaN"),
    )  # fmt: skip
    for exc in failures:
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc) and vars(back) == vars(exc)


def test_a_failed_drive_is_one_line_and_exit_1(tmp_path, monkeypatch, capsys):
    from bench.car import Car

    monkeypatch.setattr(Car, "set_controls", lambda self, data, sl, sr, drive: None)
    short = ["course.side_m=20", "course.corner_radius_m=2", "drive.laps=1"]
    sets = [x for s in short for x in ("--set", s)]
    assert main(["drive", "--scenario", "triangle-3", *sets, "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "the car drove" in err and "planned" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "truth.csv").exists()


def test_nav_takes_the_second_order_from_imu_json_or_the_flag(
    static_trial, tmp_path, monkeypatch, capsys
):
    """imu.json's vehicle block carries nav.second_order; --second-order overrides it."""
    from ins import pipeline

    meta = json.loads((static_trial / "imu.json").read_text())
    assert meta["vehicle"]["second_order"] == "mean"
    seen = []
    navigate = pipeline.navigate

    def spy(*a, **kw):
        seen.append(kw["aux"]["aid_config"].second_order)
        return navigate(*a, **kw)

    monkeypatch.setattr(pipeline, "navigate", spy)
    base = ["nav", str(static_trial / "imu.csv"), *_trial_init(static_trial)]
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--out", str(tmp_path / "b"), "--second-order", "full"]) == 0
    assert seen == ["mean", "full"]
    capsys.readouterr()  # each run's one line
    assert main([*base, "--out", str(tmp_path / "c"), "--second-order", "maybe"]) == 2
    err = capsys.readouterr().err
    assert "--second-order" in err and "maybe" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("column", [1, 4], ids=["gyro_x", "accel_x"])
def test_a_navigation_that_diverges_is_exit_1_and_writes_nothing(
    static_trial, tmp_path, capsys, column
):
    # a corrupt sample (a reading of 1e300, finite, so the reader takes it)
    def glitch(lines):
        row = lines[1001].split(",")  # line 0 is the header: the sample at t = 50 s
        row[column] = "1e300"
        return lines[:1001] + [",".join(row)] + lines[1002:]

    log = _corrupt(static_trial, tmp_path / "log", glitch)
    out = tmp_path / "nav"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # and no numpy overflow on the way
        rc = main(["nav", str(log), "--out", str(out), "--init-yaw-deg", "0", "--aids", "zupt"])
    assert rc == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "insbench nav: failed: navigation diverged at t = 49.9"
    ), err
    assert not (out / "nav.csv").exists()


def test_nav_on_a_trial_log_takes_the_mark_passes_beside_it(tmp_path):
    """mark.csv beside the log: insbench nav applies the start mark as the trial did."""
    args = ["--scenario", "triangle-3", "--seed", "2", "--aids", "zupt+mark"]
    _, a, b = _trial_and_nav(tmp_path, [*args, "--set", "drive.laps=2"], ["--aids", "zupt+mark"])
    # the start, and the pass between the laps
    assert a["updates"]["mark"]["count"] == b["updates"]["mark"]["count"] >= 2
    assert b["final_error_m"] == pytest.approx(a["final_error_m"], rel=1e-3, abs=1e-3)


def test_an_aid_whose_log_is_missing_is_named(static_trial, tmp_path, capsys):
    log = _corrupt(static_trial, tmp_path / "alone", lambda lines: lines)  # no odometer.csv
    args = ["nav", str(log), "--out", str(tmp_path / "n"), "--init-yaw-deg", "0"]
    assert main([*args, "--aids", "zupt+odo"]) == 2
    err = capsys.readouterr().err
    assert "aid 'odo' needs odometer.csv beside the log" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "site, needle",
    [
        ("lon_deg = 127.0\nalt_m = 50.0", "site.lat_deg = None: expected a number"),
        ('lat_deg = 37.0\nlon_deg = 127.0\nalt_m = "high"', "site.alt_m = 'high'"),
        ("lat_deg = 37.0\nlon_deg = 190.0\nalt_m = 50.0", "site.lon_deg = 190: expected"),
        ("lat_deg = 37.0\nlon_deg = 127.0\nalt_m = 5.0\nheight = 3", "site.height = 3"),
        ("lat_deg = 37.0\nlon_deg = 127.0", "site.alt_m = None"),
    ],
)
def test_a_log_spec_site_is_checked_key_by_key(static_trial, tmp_path, capsys, site, needle):
    # a [site] without lat_deg was a KeyError traceback, a text alt_m a bare float() error
    (tmp_path / "spec.toml").write_text(
        f'sample_kind = "point"\nerror_model = "paper"\n[site]\n{site}\n'
        '[columns]\nt = "t"\ngyro = ["gyro_x", "gyro_y", "gyro_z"]\n'
        'accel = ["accel_x", "accel_y", "accel_z"]\n'
    )
    args = ["nav", str(static_trial / "imu.csv"), "--log-spec", str(tmp_path / "spec.toml")]
    assert main([*args, "--out", str(tmp_path / "o"), "--init-yaw-deg", "0"]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda m: m.update(rate_hz="fast"), "rate_hz = 'fast': expected a number > 0"),
        (lambda m: m["vehicle"].update(bogus=1), "imu.json vehicle.bogus: unknown"),
        (lambda m: m["vehicle"].update(zupt_sigma_m_s=-1), "vehicle: zupt_sigma_m_s = -1.0"),
        (lambda m: m["vehicle"].update(nhc_sigma_m_s=[1, 2, 3]), "expected 2 numbers"),
    ],
)
def test_a_bad_imu_json_is_one_line_naming_the_key(static_trial, tmp_path, capsys, edit, needle):
    # a text rate_hz was a TypeError traceback; the vehicle block's keys and values went unread
    meta = json.loads((static_trial / "imu.json").read_text())
    edit(meta)
    (tmp_path / "imu.json").write_text(json.dumps(meta))
    shutil.copy(static_trial / "imu.csv", tmp_path / "imu.csv")
    args = ["nav", str(tmp_path / "imu.csv"), "--out", str(tmp_path / "o"), "--init-yaw-deg", "0"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err


def test_a_static_trial_prints_no_drift_per_distance(tmp_path, capsys):
    args = ["trial", "--scenario", "static-60", "--seed", "2", "--no-figures"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert line.startswith("static-60 seed 2: 2drms ") and line.endswith(f"drift - -> {tmp_path}")
    assert json.loads((tmp_path / "metrics.json").read_text())["drift_pct"] is None


def test_nav_bridges_dropped_samples_when_asked(static_trial, tmp_path, capsys):
    """A log that lost samples is refused, naming the flag; with --max-gap-s it is navigated
    over the put-back samples, nearly as the whole log is, and the same up to the first gap."""
    lines = (static_trial / "imu.csv").read_text().splitlines()
    t = np.array([float(r.split(",")[0]) for r in lines[1:]])
    gaps = ((20.0, 1), (30.0, 4), (45.0, 2))  # (t, samples lost)
    drop = {int(np.searchsorted(t, s)) + j for s, m in gaps for j in range(m)}
    gapped = _corrupt(static_trial, tmp_path / "gapped", lambda ls: [ls[0]] + [
        r for k, r in enumerate(ls[1:]) if k not in drop
    ])  # fmt: skip
    for f in ("odometer.csv", "gnss.csv"):
        shutil.copy(static_trial / f, tmp_path / "gapped" / f)
    p = run_cli("nav", str(gapped), "--out", str(tmp_path / "refused"), *_trial_init(static_trial))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert "1 sample dropped (max_gap_s, --max-gap-s" in p.stderr
    truth = ["--truth", str(static_trial / "truth.csv"), *_trial_init(static_trial)]
    whole = ["nav", str(static_trial / "imu.csv"), "--out", str(tmp_path / "whole")]
    assert main([*whole, *truth]) == 0
    capsys.readouterr()
    bridged = ["nav", str(gapped), "--out", str(tmp_path / "bridged"), "--max-gap-s", "0.2"]
    rc = main([*bridged, *truth])
    assert rc == 0
    assert "(7 dropped samples bridged in 3 gaps, the longest 0.2 s)" in capsys.readouterr().err
    a = json.loads((tmp_path / "whole" / "metrics.json").read_text())
    b = json.loads((tmp_path / "bridged" / "metrics.json").read_text())
    assert b["filled_samples"] == {"samples": 7, "gaps": 3, "longest_s": pytest.approx(0.2)}
    assert b["twodrms_m"] == pytest.approx(a["twodrms_m"], abs=0.01)
    assert b["final_error_m"] == pytest.approx(a["final_error_m"], abs=0.01)
    # Up to half a detector window before the first gap the two runs are one.
    na = (tmp_path / "whole" / "nav.csv").read_text().splitlines()
    nb = (tmp_path / "bridged" / "nav.csv").read_text().splitlines()
    assert len(na) == len(nb)
    k = [i for i, r in enumerate(na[2:]) if float(r.split(",")[0]) < 19.4]  # after the mark
    assert k and na[: k[-1] + 3] == nb[: k[-1] + 3]  # and the header
    assert na != nb
    p = run_cli("nav", str(gapped), "--out", str(tmp_path / "bad"), "--max-gap-s", "-1")
    assert p.returncode == 2 and "--max-gap-s = -1.0: expected a number >= 0" in p.stderr
    p = run_cli("nav", str(gapped), "--out", str(tmp_path / "bad"), "--rate-tol", "0.6")
    assert p.returncode == 2 and "--rate-tol = 0.6: expected a fraction in (0, 0.5)" in p.stderr


@pytest.mark.parametrize(
    "cmd",
    [[], ["drive"], ["trial"], ["nav"], ["mc"], ["compare"], ["report"], ["perf"], ["figures"]],
)
def test_help_is_plain_text(cmd, capsys):
    """What a person reads in --help carries no reST markup from the docstrings."""
    with pytest.raises(SystemExit) as exc:
        main([*cmd, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: insbench" in out
    for mark in ("``", ":func:", ":class:", ":mod:", ":attr:"):
        assert mark not in out, mark


def _mc_folder(path, seeds, final, sigma):
    """A folder as insbench mc leaves it: seed files (zupt+nhc) and config.toml."""
    from bench.config import dumps_toml
    from bench.montecarlo import seed_file

    for s in seeds:
        f = seed_file(path, s)
        f.parent.mkdir(parents=True, exist_ok=True)
        m = {"final_error_m": final + 0.01 * s, "twodrms_m": 2 * final, "distance_m": 90.0}
        f.write_text(json.dumps({"seed": s, "aids": {"zupt+nhc": {"metrics": m}}}))
    cfg = {"name": "triangle-3-stops", "nav": {"aids": "paper", "nhc_sigma_m_s": sigma}}
    (path / "config.toml").write_text(dumps_toml(cfg))


def test_compare_pairs_two_mc_folders_and_names_the_keys_that_differ(tmp_path, capsys):
    a, b, out = tmp_path / "a", tmp_path / "b", tmp_path / "cmp"
    _mc_folder(a, range(1, 6), 1.5, [0.007, 0.0055])
    _mc_folder(b, range(1, 4), 1.2, [0.001, 0.0055])
    assert main(["compare", str(a), str(b), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Seeds compared: 3 (1-3); the same drive on 3 of them" in text
    assert "Only in base, left out: seeds [4, 5]." in text
    assert "| zupt+nhc | final error, m | 1.520 | 1.220 | -0.300 +- 0.000 (3/3) |" in text
    assert "- `nav.nhc_sigma_m_s`: [0.007, 0.0055] -> [0.001, 0.0055]" in text
    assert "nav.aids" not in text  # the same in both
    cmp = json.loads((out / "compare.json").read_text())
    assert cmp["seeds"] == [1, 2, 3] and cmp["aids"]["zupt+nhc"]["final_error_m"]["n"] == 3
    assert cmp["config_diff"] == [
        {"key": "nav.nhc_sigma_m_s", "base": [0.007, 0.0055], "new": [0.001, 0.0055]}
    ]
    assert (out / "compare.md").read_text().endswith(text)
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same folder twice: no key differs
    assert main(["compare", str(a), str(a)]) == 0
    assert "The two configurations are the same." in capsys.readouterr().out


def test_compare_refuses_a_folder_without_results_or_seeds_in_common(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    _mc_folder(a, (1, 2), 1.0, [0.007, 0.0055])
    _mc_folder(b, (7,), 1.0, [0.007, 0.0055])
    assert main(["compare", str(a), str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none: no Monte Carlo results" in err
    assert main(["compare", str(a), str(b)]) == 2
    assert "share no seed: base has seeds 1-2 (2), new 7" in capsys.readouterr().err


def test_nav_on_a_csv_without_imu_json_points_at_log_spec(tmp_path, capsys):
    from bench.cli import main

    (tmp_path / "mylog.csv").write_text("t,gx\n0,1\n")
    assert main(["nav", str(tmp_path / "mylog.csv"), "--out", str(tmp_path / "n")]) == 2
    err = capsys.readouterr().err
    assert "no imu.json beside it" in err and "--log-spec" in err and err.count("\n") == 1, err


def test_drive_writes_its_outputs_and_says_how_far_the_car_went(tmp_path, capsys):
    """``insbench drive``: truth.csv, config.toml and track.png, and one line with the
    duration, the distance driven (the same as the trial's ``distance_m``: here summed
    independently from truth.csv's north/east columns) and the top speed."""
    sets = ["--set", "drive.laps=1"]
    assert main(["drive", "--scenario", "triangle-3", *sets, "--out", str(tmp_path)]) == 0
    for name in ("truth.csv", "config.toml", "track.png"):
        assert (tmp_path / name).is_file(), name
    line = capsys.readouterr().err.strip()
    assert "\n" not in line and line.startswith("triangle-3 seed 1: ")
    rows = np.genfromtxt(tmp_path / "truth.csv", delimiter=",", names=True)
    dist = float(np.sum(np.hypot(np.diff(rows["north_m"]), np.diff(rows["east_m"]))))
    said = float(line.split(" s, ")[1].split(" m driven")[0])
    assert said == pytest.approx(dist, abs=0.05)  # print rounding, and a flat lawn's height
    from bench.course import Course
    from bench.scenario import load_scenario

    lap = Course(load_scenario("triangle-3").course).lap_length  # 40 m sides, 6 m fillets
    assert said == pytest.approx(lap, rel=0.02)  # one lap, as planned
    top = float(line.split("top speed ")[1].split(" m/s")[0])
    assert top == pytest.approx(np.hypot(rows["v_n_m_s"], rows["v_e_m_s"]).max(), abs=0.01)
    assert top == pytest.approx(4.0, abs=0.2)  # the scenario's cruise speed
