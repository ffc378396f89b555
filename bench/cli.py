"""The ``insbench`` command line.

Every command that takes a scenario also takes ``--set section.key=value`` (repeatable).
Bad input gets one line on stderr and exit code 2, never a traceback. Angles on the command
line are in degrees, and the flag says so.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bench.config import BenchFailure, ConfigError
from ins.errors import NavigationDiverged

EXIT_USAGE = 2
EXIT_FAILURE = 1  #: a run that could not give a valid result (bench.config.BenchFailure)
EXIT_BROKEN_PIPE = 141  #: stdout's reader closed the pipe (128 + SIGPIPE)
ALLAN_MAX_S = 36000.0  #: longest static Allan run of insbench figures, s (10 h, about 5.5 GB)


class UsageError(Exception):
    """A user error: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """One-line errors; no abbreviated flags (``report --seed 5`` was ``--seeds 5``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        """Argparse errors as one line and exit 2."""
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def _parse(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse, with an argument that no option takes reported by its own sub-command.

    Argparse reports those as ``insbench: error``, from the top parser, whatever the
    command. Here they are the command's, and a bare scenario name or TOML path, the likely
    slip (``insbench trial static-60``), says which flag takes it.
    """
    args, extra = parser.parse_known_args(argv)
    if not extra:
        return args
    from bench.scenario import scenario_names

    sub: argparse.ArgumentParser = args.parser
    message = f"unrecognized arguments: {' '.join(extra)}"
    bare = [a for a in extra if not a.startswith("-")]
    if hasattr(args, "scenario") and len(bare) == 1 and (
        bare[0] in scenario_names() or bare[0].endswith(".toml")
    ):
        message += f" (a scenario is given as --scenario {bare[0]})"
    sub.error(message)
    raise AssertionError("unreachable")  # error() exits


def _add_scenario_args(
    p: argparse.ArgumentParser, default: str = "triangle-3", seed: str = "run seed"
) -> None:
    p.add_argument(
        "--scenario",
        default=default,
        help="shipped scenario name or TOML path (default: %(default)s)",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a configuration value (repeatable), e.g. --set surface.roughness_m=0",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=1,
        help=f"{seed}, a non-negative integer (default: %(default)s)",
    )


def _add_sensor_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--sensor",
        default=None,
        help="sensor profile name (insbench sensors) or TOML path (default: the scenario's)",
    )


def _sensor_set(args: argparse.Namespace) -> None:
    """``--sensor NAME`` as the ``--set sensor.profile`` it stands for, after the others."""
    if args.sensor is not None:
        args.sets = [*args.sets, f"sensor.profile={_toml_str(args.sensor)}"]


def _add_nav_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--align",
        default="static:15",
        help="alignment: static:SECONDS or truth (default: %(default)s)",
    )
    p.add_argument(
        "--calibrate",
        default="static:15",
        help="bias calibration: static:SECONDS or none (default: %(default)s)",
    )
    p.add_argument(
        "--aids",
        default="none",
        help="aid set: none, paper, zupt, nhc, odo, gnss, mark or a+b (default: %(default)s)",
    )
    p.add_argument(
        "--vertical",
        default="damped",
        choices=("free", "damped", "hold"),
        help="vertical channel (default: %(default)s)",
    )


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of every sub-command."""
    first = (__doc__ or "").splitlines()[0]
    parser = _Parser(prog="insbench", description=first.replace("``", ""))
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("drive", help="drive a scenario: truth.csv, config.toml, track.png")
    _add_scenario_args(p)
    p.add_argument("--out", default="runs/drive", help="output directory (default: %(default)s)")
    p.set_defaults(func=_cmd_drive)

    p = sub.add_parser("trial", help="drive, emit IMU samples, navigate and score")
    _add_scenario_args(p)
    _add_sensor_arg(p)
    p.add_argument("--out", default="runs/trial", help="output directory (default: %(default)s)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--aids", default=None, help="aid set (default: the scenario's nav.aids)")
    p.set_defaults(func=_cmd_trial)

    p = sub.add_parser("nav", help="run the INS on an IMU log (imu.csv or NPZ)")
    p.add_argument("imu", help="IMU log: imu.csv (with imu.json beside it) or .npz")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--truth", default=None, help="truth.csv to score against (adds the scores to metrics.json)"
    )
    for flag, what in (("lat-deg", "latitude, deg"), ("lon-deg", "longitude, deg"),
                       ("alt-m", "height, m")):  # fmt: skip
        p.add_argument(
            f"--init-{flag}",
            f"--init-{flag.split('-')[0]}",
            dest=f"init_{flag.replace('-', '_')}",
            type=float,
            default=None,
            help=f"initial {what} (default: the log's initial_position, else its site)",
        )
    p.add_argument(
        "--init-yaw-deg",
        "--init-yaw",
        dest="init_yaw_deg",
        type=float,
        default=None,
        help="known initial heading, deg clockwise from north (default: gyrocompassing)",
    )
    p.add_argument(
        "--init-yaw-sigma-deg",
        type=float,
        default=1.0,
        help="1 sigma of --init-yaw-deg, deg (default: %(default)s)",
    )
    p.add_argument(
        "--log-spec",
        default=None,
        help="TOML describing a foreign CSV: columns, units, sample kind, site, error model",
    )
    p.add_argument(
        "--max-gap-s",
        type=float,
        default=0.0,
        help="bridge runs of dropped samples up to this long, s: their stamps are put back "
        "and their values interpolated (default: %(default)s, a gap is refused)",
    )
    p.add_argument(
        "--rate-tol",
        type=float,
        default=None,
        help="relative tolerance of each sampling interval, below 0.5, for stamps that "
        "jitter while the IMU samples evenly (default: 0.05)",
    )
    p.add_argument(
        "--imu-delay-s",
        default=None,
        help="group delay of the samples, s: one number, or six for gyro x,y,z and accel x,y,z "
        "(default: imu.json's group_delay_s, else 0)",
    )
    p.add_argument(
        "--second-order",
        default=None,
        help="the NHC's and the odometer's second-order terms in the heading error: off, mean, "
        "full or arc (default: imu.json's vehicle block, else mean)",
    )
    _add_nav_args(p)
    p.set_defaults(func=_cmd_nav)

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser("sensors", help="list the shipped sensor profiles (--sensor NAME)")
    p.add_argument(
        "name", nargs="?", default=None,
        help="print this shipped profile's TOML, with its sources, to start one of your own "
        "(insbench sensors bmi088 > mine.toml; --sensor mine.toml)",
    )  # fmt: skip
    p.set_defaults(func=_cmd_sensors)

    p = sub.add_parser("config", help="print a scenario's fully resolved configuration as TOML")
    _add_scenario_args(p)
    _add_sensor_arg(p)
    p.set_defaults(func=_cmd_config)

    p = sub.add_parser("figures", help="regenerate the figures in results/ from seeded runs")
    p.add_argument("--out", default="results", help="output directory (default: %(default)s)")
    p.add_argument("--seed", type=int, default=1, help="run seed (default: %(default)s)")
    p.add_argument(
        "--allan-s", type=float, default=3600.0,
        help="length of the static Allan runs, s (default: %(default)s)",
    )
    p.set_defaults(func=_cmd_figures)

    p = sub.add_parser("render", help="headless PNG frames of a drive from the scene's cameras")
    _add_scenario_args(p)
    p.add_argument(
        "--t",
        dest="times",
        type=float,
        action="append",
        default=None,
        help="time of a frame, s (repeatable; default: 0 and 30)",
    )
    p.add_argument("--camera", default="overview", help="overview or chase (default: %(default)s)")
    p.add_argument("--out", default="runs/frames", help="output directory (default: %(default)s)")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("report", help="Monte Carlo tables of results/report.md (aids x grades)")
    p.add_argument("--seeds", type=int, default=10, help="seeds per table (default: %(default)s)")
    p.add_argument(
        "--consistency-seeds", type=int, default=0,
        help="NEES/NIS seeds (default: %(default)s, skip; results/report.md has 30)",
    )  # fmt: skip
    p.add_argument(
        "--ordering-seeds", type=int, default=0,
        help="seeds of the aid-set ordering with paired differences (default: %(default)s, "
        "skip; results/report.md has 200)",
    )  # fmt: skip
    p.add_argument("--out", default="results", help="output directory (default: %(default)s)")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser(
        "mc",
        help="Monte Carlo: seeds x aid sets, medians and NEES/NIS consistency",
        description="Run seeds of a scenario with several aid sets on all cores. Each seed "
        "is driven and sensed once and navigated with every aid set; its result is written "
        "to OUT/trials as it finishes, and a rerun resumes from there. summary.json and "
        "summary.md hold the medians, the paired differences and, with --nees, the "
        "consistency. A navigation that diverges is that aid set's result on that seed.",
    )
    _add_scenario_args(p, default="triangle-3-stops", seed="first seed (then SEED+1, ...)")
    _add_sensor_arg(p)
    p.add_argument("--seeds", type=int, default=10, help="number of seeds (default: %(default)s)")
    p.add_argument(
        "--aids",
        default="none,zupt,zupt+nhc,zupt+nhc+odo",
        help="comma-separated aid sets (default: %(default)s)",
    )
    p.add_argument("--nees", action="store_true", help="also record NEES/NIS and plot them")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument(
        "--out", default="runs/mc", help="output directory (resumable; default: %(default)s)"
    )
    p.add_argument(
        "--replace",
        action="store_true",
        help="delete the seeds that --out holds from another configuration (else: exit 2)",
    )
    p.set_defaults(func=_cmd_mc)

    p = sub.add_parser(
        "compare",
        help="two insbench mc runs seed by seed: what a change of settings or code buys",
        description="Pair two Monte Carlo folders (insbench mc --out) over the seeds and aid "
        "sets both hold: each aid set's medians and its seed-by-seed difference (new less "
        "base), the consistency band fractions where both ran --nees, and the configuration "
        "keys that differ.",
    )
    p.add_argument("base", help="the reference run's folder")
    p.add_argument("new", help="the changed run's folder")
    p.add_argument(
        "--out", default=None, help="also write compare.json, compare.md and compare.png here"
    )
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser(
        "perf", help="benchmarks: real-time factor, filter samples/s -> results/perf.json"
    )
    p.add_argument("--out", default="results/perf.json", help="output JSON (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="shorter runs (for smoke tests)")
    p.set_defaults(func=_cmd_perf)
    for command in sub.choices.values():
        command.set_defaults(parser=command)  # _parse reports a stray argument as its own
    return parser


def _scenario(args: argparse.Namespace, navigates: bool = False):  # noqa: ANN202
    """Load ``--scenario`` with its ``--set``s; for a command that ``navigates``, check that."""
    from bench.scenario import load_scenario

    if args.seed < 0:
        raise UsageError(f"--seed = {args.seed}: expected a non-negative integer")
    scenario = load_scenario(args.scenario, args.sets)
    if navigates:
        scenario.check_navigation_windows()
    return scenario


def _cmd_drive(args: argparse.Namespace) -> int:
    import numpy as np

    from bench import trial
    from bench.sim import driven_distance

    scenario = _scenario(args)
    truth = trial.run_drive(scenario, args.seed, _out_dir(args, "truth.csv"))
    speed = np.hypot(truth.v_n[:, 0], truth.v_n[:, 1])
    sys.stderr.write(
        f"{scenario.name} seed {args.seed}: {truth.t[-1]:.2f} s, "
        f"{driven_distance(truth, scenario.sim.truth_rate_hz):.2f} m driven, "
        f"top speed {speed.max():.2f} m/s -> {args.out}\n"
    )
    return 0


def _cmd_trial(args: argparse.Namespace) -> int:
    from bench import trial

    _sensor_set(args)
    if args.aids is not None:
        args.sets = [*args.sets, f"nav.aids={_toml_str(args.aids)}"]
    scenario = _scenario(args, navigates=True)
    out = _out_dir(args, "metrics.json")
    result = trial.run_trial(scenario, args.seed, out, figures=not args.no_figures)
    m = result.metrics
    # no drift per distance for a car that did not move (static-60)
    drift = "-" if m["drift_pct"] is None else f"{m['drift_pct']:.2f} %"
    sys.stderr.write(
        f"{scenario.name} seed {args.seed}: 2drms {m['twodrms_m']:.3f} m, "
        f"final {m['final_error_m']:.3f} m, drift {drift} -> {args.out}\n"
    )
    _warn_alignment("trial", m, '--set nav.yaw=\'"heading"\'')
    return 0


def _warn_alignment(command: str, metrics: dict[str, Any], remedy: str) -> None:
    """One stderr line where the navigation ran on an alignment it calls unusable.

    Only ``aids = none`` gets that far (an aided filter refuses it): its yaw is then a guess,
    and the run's errors say little about the IMU.
    """
    a = metrics.get("alignment") or {}
    if a.get("usable", True):
        return
    method = a.get("method", "?")
    tail = (  # a known heading's yaw is given: what is off is the window, or a unit
        "the solution says little about the IMU" if method == "known_heading"
        else f"its yaw is a guess; give a known yaw ({remedy})"
    )  # fmt: skip
    sys.stderr.write(
        f"insbench {command}: warning: the {method} alignment is unusable "
        f"({a.get('reason', '')}): {tail}\n"
    )


def _cmd_nav(args: argparse.Namespace) -> int:
    from bench import trial

    _out_dir(args, "nav.csv")
    m = trial.run_nav_cli(args)
    gaps = m.get("filled_samples", {})
    n, k = gaps.get("samples", 0), gaps.get("gaps", 0)
    bridged = (
        f" ({n} dropped sample{'s' * (n != 1)} bridged in {k} gap{'s' * (k != 1)}, the"
        f" longest {gaps['longest_s']:.3g} s)"
        if n
        else ""
    )
    if "twodrms_m" in m:  # scored against --truth: over the time both cover
        sys.stderr.write(
            f"{args.imu}{bridged}: 2drms {m['twodrms_m']:.3f} m, final {m['final_error_m']:.3f}"
            f" m, scored over t = {m['t_start_s']:.2f} .. {m['t_end_s']:.2f} s -> {args.out}\n"
        )
    else:
        sys.stderr.write(f"{args.imu}{bridged} -> {args.out}\n")
    _warn_alignment("nav", m, "--init-yaw-deg")
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from bench.scenario import load_scenario, scenario_names

    for name in scenario_names():
        sys.stdout.write(f"{name:<20} {load_scenario(name).description}\n")
    return 0


def _cmd_sensors(args: argparse.Namespace) -> int:
    from bench.sensors.profile import PROFILE_DIR, load_profile, profile_names

    if args.name is not None:
        if args.name not in profile_names():
            raise ConfigError(
                "name", args.name, f"a shipped profile: {', '.join(profile_names())}"
            )
        sys.stdout.write((PROFILE_DIR / f"{args.name}.toml").read_text(encoding="utf-8"))
        return 0
    for name in profile_names():
        sys.stdout.write(f"{name:<20} {load_profile(name).description}\n")
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    from bench.config import dumps_toml, to_dict

    _sensor_set(args)
    sys.stdout.write(dumps_toml(to_dict(_scenario(args))))
    return 0


def _cmd_figures(args: argparse.Namespace) -> int:
    from bench import figures
    from bench.progress import Progress

    if not 0 < args.allan_s <= ALLAN_MAX_S:  # NaN fails it too
        raise UsageError(
            f"--allan-s = {args.allan_s}: expected a number > 0 and <= {ALLAN_MAX_S:g} (s; a "
            "static run holds its 500 Hz sensor chain in memory, about 0.55 GB an hour)"
        )
    if args.seed < 0:  # here, before make_figures makes the folder
        raise UsageError(f"--seed = {args.seed}: expected a non-negative integer")
    out = _out_dir(args, "track.png")
    bar = Progress("figures")
    for name, path in figures.make_figures(out, args.seed, args.allan_s, bar).items():
        sys.stderr.write(f"{name}: {path}\n")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from bench.render import render_frames

    out = _out_dir(args, "frame.png")
    times = args.times or [0.0, 30.0]
    for path in render_frames(_scenario(args), args.seed, times, out, args.camera):
        sys.stderr.write(f"{path}\n")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from bench import report

    if args.seeds < 1:
        raise UsageError(f"--seeds = {args.seeds}: expected an integer >= 1")
    for flag, v in (("--consistency-seeds", args.consistency_seeds),
                    ("--ordering-seeds", args.ordering_seeds)):  # fmt: skip
        if v < 0:
            raise UsageError(f"{flag} = {v}: expected an integer >= 0 (0: skip)")
    report.make_report(Path(args.out), args.seeds, args.consistency_seeds, args.ordering_seeds)
    sys.stderr.write(f"{Path(args.out) / 'report.md'}\n")
    return 0


def _cmd_mc(args: argparse.Namespace) -> int:
    from bench import montecarlo
    from bench.progress import Progress, compile_notice
    from ins.aids import parse_aids
    from ins.atomic import check_writable, write_json, write_text

    if args.seeds < 1:
        raise UsageError(f"--seeds = {args.seeds}: expected an integer >= 1")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers = {args.workers}: expected an integer >= 1")
    aid_sets = [a.strip() for a in args.aids.split(",") if a.strip()]
    if not aid_sets or len({parse_aids(a) for a in aid_sets}) != len(aid_sets):
        raise UsageError(
            f"--aids = {args.aids!r}: expected a comma-separated list of distinct aid sets"
        )
    if args.nees and not any(parse_aids(a) for a in aid_sets):
        raise UsageError(
            f"--nees with --aids = {args.aids!r}: expected an aid set that runs the filter "
            "(none has no covariance to test)"
        )
    _sensor_set(args)
    scenario = _scenario(args, navigates=True)
    out = Path(args.out)
    seeds = list(range(args.seed, args.seed + args.seeds))
    check_writable(
        out / "summary.json", out / "summary.md", out / "config.toml",
        montecarlo.seed_file(out, seeds[0]),
    )  # fmt: skip
    compile_notice("mc", next((a for a in aid_sets if parse_aids(a)), "none"))  # workers compile
    try:
        results = montecarlo.run_mc(
            scenario,
            seeds,
            aid_sets,
            out,
            workers=args.workers,
            nees=args.nees,
            progress=Progress("mc"),
            replace=args.replace,
        )
    except montecarlo.OtherConfiguration as exc:
        raise UsageError(
            f"--out = {str(out)!r} holds seeds run with another configuration ({exc.detail}): "
            "expected a new folder, or --replace to delete them"
        ) from None
    summary = montecarlo.summarise(results)
    summary["scenario"] = scenario.name
    write_json(out / "summary.json", summary)
    from bench.report import aid_table, consistency_table, updates_table

    lines = aid_table(summary, ("twodrms", "final", "drift"))
    lines += ["", "(last column, seed by seed: mean +- standard error (seeds smaller/seeds))"]
    if any("updates" in v for v in summary["aids"].values()):
        lines += ["", "What each aid's updates did:", "", *updates_table(summary["aids"])]
    for a, summ in summary["aids"].items():
        table = consistency_table(summ)
        if table:
            lines += ["", f"Consistency of `{a}`:", "", *table]
    title = f"{scenario.name}, {scenario.sensor.profile} profile: medians over {len(seeds)} seeds"
    write_text(out / "summary.md", title + "\n\n" + "\n".join(lines) + "\n")
    if args.nees:
        from bench.plot_mc import plot_consistency_figures

        plot_consistency_figures(out, results, summary, aid_sets)
    sys.stdout.write("\n".join(lines) + "\n")
    for a, summ in summary["aids"].items():
        if "diverged" in summ:  # a result, not a failure: said where it cannot be missed
            d = summ["diverged"]
            pairs = zip(d["seeds"][:3], d["at_s"][:3], strict=True)
            first = ", ".join(f"seed {s} at {t:.2f} s" for s, t in pairs)
            sys.stderr.write(
                f"insbench mc: {a}: the navigation diverged on {len(d['seeds'])} of {d['of']} "
                f"seeds ({first}{', ...' if len(d['seeds']) > 3 else ''})\n"
            )
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from bench import montecarlo
    from bench.config import flat_diff, load_toml
    from bench.report import compare_table
    from ins.atomic import check_writable, write_json, write_text

    out = Path(args.out) if args.out else None
    if out is not None:
        check_writable(out / "compare.json", out / "compare.md", out / "compare.png")
    base, new = montecarlo.load_trials(args.base), montecarlo.load_trials(args.new)
    cmp = montecarlo.compare_runs(base, new)
    configs = [Path(d) / "config.toml" for d in (args.base, args.new)]
    if all(c.is_file() for c in configs):
        diff = flat_diff(load_toml(configs[0]), load_toml(configs[1]))
        cmp["config_diff"] = [{"key": k, "base": a, "new": b} for k, a, b in diff]
    text = "\n".join(compare_table(cmp)).rstrip() + "\n"
    if out is not None:
        from bench.plot_mc import plot_compare

        write_json(out / "compare.json", cmp)
        write_text(out / "compare.md", f"{args.base} -> {args.new}\n\n" + text)
        plot_compare(out / "compare.png", cmp)
    sys.stdout.write(text)
    return 0


def _cmd_perf(args: argparse.Namespace) -> int:
    from bench import perf
    from bench.progress import Progress
    from ins.atomic import check_writable

    check_writable(args.out)  # before minutes of benchmarks
    result = perf.run(Path(args.out), quick=args.quick, progress=Progress("perf"))
    sys.stderr.write(f"{perf.summary_line(result)} -> {args.out}\n")
    return 0


def _out_dir(args: argparse.Namespace, first: str) -> Path:
    """``--out`` as the folder a command fills, refused before the work if it cannot be one.

    ``first``: a file the command writes there (a file in the folder's place, a folder in
    the file's, or a read-only parent would otherwise fail only at the end).
    """
    from ins.atomic import check_writable

    out = Path(args.out)
    check_writable(out / first)
    return out


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``insbench`` console script."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    args = _parse(build_parser(), argv)
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return rc
    except BrokenPipeError:
        # The reader went away (insbench sensors | head -2): no traceback, and none at exit
        # either (stdout onto /dev/null); 141 = 128 + SIGPIPE, as a shell tool ends.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    # bad input, and an output path that cannot be written (a directory in a file's place)
    except (ConfigError, UsageError, ValueError, FileNotFoundError, IsADirectoryError,
            NotADirectoryError, PermissionError) as exc:  # fmt: skip
        sys.stderr.write(f"insbench {args.command}: error: {exc}\n")
        return EXIT_USAGE
    except (BenchFailure, NavigationDiverged) as exc:
        sys.stderr.write(f"insbench {args.command}: failed: {exc}\n")
        return EXIT_FAILURE
    except KeyboardInterrupt:
        sys.stderr.write("insbench: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
