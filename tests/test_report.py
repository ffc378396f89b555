"""Smoke tests of the report and perf commands (their numbers are measured, not asserted)."""

import json

from bench.cli import main


def test_report_writes_every_table(tmp_path, monkeypatch):
    from bench import progress

    ended = []  # each Monte Carlo's bar, by label, where it reached the end
    monkeypatch.setattr(
        progress.Progress, "__call__", lambda self, f: f == 1.0 and ended.append(self.label)
    )
    assert main(["report", "--seeds", "1", "--ordering-seeds", "2", "--out", str(tmp_path)]) == 0
    assert ended == ["static-60", "triangle-3-stops", "grade-bmi088", "grade-hg4930", "ordering"]
    text = (tmp_path / "report.md").read_text()
    for heading in ("static 60 s case", "Aid sets on", "do to the heading", "by sensor grade",
                    "Ordering over 2 seeds"):  # fmt: skip
        assert heading in text
    data = json.loads((tmp_path / "report.json").read_text())
    assert set(data["grades"]) == {"paper", "bmi088", "hg4930"}
    static = data["static-60"]["aids"]["zupt"]["median_twodrms_m"]
    assert static < 0.1  # the paper's static case with ZUPT, one seed
    upd = data["triangle-3-stops"]["aids"]["zupt+nhc+odo"]["updates"]
    assert set(upd) == {"velocity", "zaru", "nhc", "odometer"}
    assert upd["velocity"]["heading_change_deg_rms"] == 0.0  # the stops never turn it
    assert upd["odometer"]["median_position_change_m"] > 0.0
    assert "updates" not in data["triangle-3-stops"]["aids"]["none"]  # no filter, no updates
    paired = data["ordering"]["paired"]["final_error_m"]
    assert list(paired) == ["zupt", "zupt+nhc", "zupt+nhc+odo"] and paired["zupt"]["n"] == 2
    assert paired["zupt"]["smaller"] == 2  # free inertial is kilometres off on every seed


def test_perf_quick_writes_the_benchmarks(tmp_path, capsys):
    out = tmp_path / "perf.json"
    assert main(["perf", "--quick", "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    line = capsys.readouterr().err.strip()  # the headline numbers, as the file has them
    assert "\n" not in line and line.endswith(f"-> {out}")
    assert f"drive {d['drive']['rtf']:.1f}x real time" in line
    assert f"filter {d['filter']['propagate_samples_per_s'] / 1e3:.0f} k samples/s" in line
    assert d["drive"]["replay_identical"] == 1.0
    for key in ("drive", "trial", "strapdown", "filter"):
        assert key in d
    assert d["filter"]["propagate_samples_per_s"] > 0


def test_a_paired_difference_of_one_seed_has_no_spread():
    """One seed has no standard error: the cell printed ``+- nan``."""
    from bench.report import paired_cell

    cell = paired_cell({"mean": -0.28, "se": 0.22, "smaller": 33, "n": 60})
    assert cell == "-0.280 +- 0.220 (33/60)"
    for se in (float("nan"), None):  # before and after JSON (NaN is written as null)
        assert paired_cell({"mean": -4.963, "se": se, "smaller": 1, "n": 1}) == "-4.963 (1/1)"
    assert paired_cell(None) == "-" and paired_cell({"n": 0}) == "-"
