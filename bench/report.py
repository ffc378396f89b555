"""``insbench report``: the measured tables of ``results/report.md``, from seeded Monte Carlo.

Tables (medians over the seeds; every run is reproducible from its seed):

1. the paper's static case (``static-60``): 2drms by aid set, beside the paper's 2.3 m;
2. aid sets on ``triangle-3-stops`` with the ``paper`` profile: 2drms, final error, drift %;
3. what each aid's updates do to the heading and the position (``metrics.json`` ``updates``);
4. which aid buys how much for which grade: final error by sensor profile and aid set;
5. consistency of ``zupt+nhc+odo`` (NEES/NIS band fractions), when asked for.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ins.atomic import write_json, write_text

PAPER_STATIC_TWODRMS_M = 2.3  #: the paper's static 60 s result, 2drms (m)
AID_SETS = ("none", "paper", "zupt", "zupt+nhc", "zupt+nhc+odo", "zupt+nhc+odo+gnss")
PROFILES = ("paper", "bmi088", "hg4930")


def _mc(
    name: str, seeds: int, aids: tuple[str, ...], sets: list[str], out: Path, nees: bool = False
) -> Any:
    from bench import montecarlo
    from bench.progress import Progress
    from bench.scenario import load_scenario

    scenario = load_scenario(name, sets)
    seed_list = list(range(1, seeds + 1))  # its own folder: a changed default replaces it
    bar = Progress(out.name)  # a bar per Monte Carlo on a terminal: the report takes minutes
    results = montecarlo.run_mc(
        scenario, seed_list, aids, out, nees=nees, replace=True, progress=bar
    )
    summary = montecarlo.summarise(results)
    if nees:
        from bench.plot_mc import plot_consistency_figures

        figs = plot_consistency_figures(out.parent.parent, results, summary, aids)
        if figs:
            summary["figures"] = [f.name for f in figs]  # beside report.md, named relative to it
    return summary


def _fmt(v: Any, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def consistency_table(summ: dict[str, Any], p: float = 0.95) -> list[str]:
    """Markdown lines of one aid set's NEES/NIS summary (``summarise()["aids"][a]``).

    The blocks' and measurement types' means and band fractions (the blocks' also split by
    the true speed, ``bench.montecarlo.speed_regimes``, where the runs recorded it; the
    types' also their innovations' lag-1 correlation, where recorded), then the per-axis
    table; empty when the runs recorded no NEES.
    """
    from bench.montecarlo import MEAN_LEVEL as level
    from bench.montecarlo import REGIMES

    c = summ.get("consistency")
    if not c:
        return []
    lines = [
        "The share of epochs whose seed-averaged NEES/NIS lies in the two-sided",
        f"{100 * p:g} % chi-square band; of the NEES also the share of the moving epochs,",
        "of those at rest and of those between (starting and stopping), as in the axes below;",
        "of the NIS also the lag-1 correlation of the normalised innovations, pooled over the",
        f"seeds, and its {100 * p:g} % limit for white ones (ins.aids.lag1_correlation). A NIS",
        "epoch is a time at which every seed has a fresh update of the type",
        "(bench.montecarlo.nis_epochs), so each average is over the seeds at the same time.",
        f"In brackets: the mean's {100 * level:g} % interval over the seeds, from each seed's own",
        "mean (bench.montecarlo.mean_interval): one that excludes the expected value says the",
        "filter's covariance is off beyond the draw of these seeds.",
        "",
        "| quantity | mean (expected: dof; seed interval) | epochs inside the band | moving "
        "| at rest | between "
        "| lag-1 correlation (white: within) |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, v in c.items():
        split = " | ".join(_fmt(v.get(f"band_fraction_{r}"), 3) for r in REGIMES)
        w = v.get("lag1") or {}
        white = "-" if w.get("correlation") is None else (
            f"{w['correlation']:+.3f} (+-{w['bound']:.3f})"
        )
        lines.append(
            f"| {k} | {_mean(v)} | {_fmt(v['band_fraction'], 3)} | {split} | {white} |"
        )
    comp = [(k, v["components"]) for k, v in c.items() if v.get("components")]
    if comp:
        lines += ["", *component_table(comp)]
    ax = summ.get("consistency_axes")
    if ax:
        lines += ["", *axis_table(ax)]
    return lines


def _mean(v: dict[str, Any]) -> str:
    """Format a mean NEES/NIS with its seed interval where recorded: ``2.56 (2.31-2.81)``."""
    ci = v.get("mean_interval")
    m = _fmt(v.get("mean"), 2)
    return m if not ci else f"{m} ({ci[0]:.2f}-{ci[1]:.2f})"


def component_table(comp: list[tuple[str, dict[str, Any]]]) -> list[str]:
    """Markdown lines of the NIS types' components (``bench.montecarlo.component_summary``)."""
    lines = [
        "Per component of each NIS type of more than one: `(y / sigma)^2` over every update",
        "of every seed (1 expected; below 1: the filter predicts more than it sees) and the",
        "lag-1 correlation, as above but of that component alone (pooled, the components can",
        "hide each other).",
        "",
        "| type | component | `(y / sigma)^2` | lag-1 correlation (white: within) |",
        "|---|---|---|---|",
    ]
    for k, parts in comp:
        for name, v in parts.items():
            w = v.get("lag1") or {}
            white = "-" if w.get("correlation") is None else (
                f"{w['correlation']:+.3f} (+-{w['bound']:.3f})"
            )
            lines.append(f"| {k} | {name} | {_fmt(v['z2'], 3)} | {white} |")
    return lines


def axis_table(ax: dict[str, Any]) -> list[str]:
    """Markdown lines of a per-axis consistency summary (``bench.montecarlo.axis_summary``)."""
    from bench.montecarlo import AXIS_SERIES, MOVING_SPEED_M_S, REGIMES, REST_SPEED_M_S

    ep = ax["epochs"]
    lines = [
        "Per axis, `e^2 / sigma^2` (1 expected; above 1: the filter claims too much):",
        "position and velocity along the estimated track, across it and down, the attitude",
        f"about the body axes. Moving: {ep['moving']} of the {ep['all']} epochs, true speed",
        f"from {MOVING_SPEED_M_S:g} m/s on every seed; at rest: {ep['rest']}, below",
        f"{REST_SPEED_M_S * 1e3:g} mm/s on every seed; between (starting, stopping): the other "
        f"{ep['all'] - ep['moving'] - ep['rest']}.",
        "",
        "| axis | all epochs (seed interval) | moving | at rest | between "
        "| epochs inside the band (1 dof) |",
        "|---|---|---|---|---|---|",
    ]
    for k in AXIS_SERIES:
        v = ax[k]
        split = " | ".join(_fmt(v.get(r), 2) for r in REGIMES)  # as consistency_table's
        lines.append(f"| {k} | {_mean(v)} | {split} | {_fmt(v['band_fraction'], 3)} |")
    return lines


def paired_cell(p: dict[str, Any] | None) -> str:
    """``bench.montecarlo.paired_differences`` entry as ``-0.28 +- 0.22 (33/60)``; ``-`` if none."""
    if not p or not p.get("n"):
        return "-"
    se = p.get("se")  # none from one seed (nan before JSON: "+- nan")
    spread = f" +- {se:.3f}" if se is not None and se == se else ""
    return f"{p['mean']:+.3f}{spread} ({p['smaller']}/{p['n']})"


#: columns of :func:`aid_table`: header and the key of ``bench.montecarlo.summarise``
AID_COLUMNS = {
    "twodrms": ("2drms, m", "median_twodrms_m"),
    "final": ("final error, m", "median_final_error_m"),
    "drift": ("drift, %", "median_drift_pct"),
    "predicted": ("filter's own 2drms, m", "median_predicted_twodrms_m"),
}


def aid_table(summary: dict[str, Any], columns: tuple[str, ...]) -> list[str]:
    """Markdown lines: a row per aid set of ``summarise(...)`` with the columns named.

    ``columns`` are :data:`AID_COLUMNS` keys; the last column is the final error less the
    row above's, paired (:func:`paired_cell`).
    """
    paired = summary["paired"]["final_error_m"]
    heads = [AID_COLUMNS[c][0] for c in columns]
    lines = [
        "| aid set | " + " | ".join(heads) + " | final error less the row above's, m |",
        "|---|" + "---|" * (len(columns) + 1),
    ]
    for a, v in summary["aids"].items():
        cells = [_fmt(v.get(AID_COLUMNS[c][1])) for c in columns]
        lines.append(f"| {diverged_label(a, v)} | " + " | ".join(cells)
                     + f" | {paired_cell(paired.get(a))} |")  # fmt: skip
    return lines


def diverged_label(aids: str, summ: dict[str, Any]) -> str:
    """Return an aid set's row label, with on how many seeds its navigation diverged, if any.

    Its medians count those seeds as the largest errors (``-`` where they are the median);
    its paired differences leave them out.
    """
    d = summ.get("diverged")
    return f"{aids} (diverged on {len(d['seeds'])} of {d['of']})" if d else aids


#: row labels of :func:`compare_table`, by ``bench.montecarlo.COMPARED`` key
COMPARE_LABELS = {"final_error_m": "final error, m", "twodrms_m": "2drms, m",
                  "drift_pct": "drift, %"}  # fmt: skip


def compare_table(cmp: dict[str, Any]) -> list[str]:
    """Markdown lines of ``bench.montecarlo.compare_runs``: what the new run changed.

    A line on the seeds and drives compared, a row per aid set and metric (both medians and
    the paired difference, :func:`paired_cell`), then, where both runs recorded NEES/NIS,
    a row per aid set and quantity with its band fraction and mean on either side, and the
    configuration keys that differ (``config_diff``, where both folders had their
    ``config.toml``).
    """
    n = len(cmp["seeds"])
    lines = [
        f"Seeds compared: {n} ({cmp['seeds'][0]}-{cmp['seeds'][-1]}); the same drive on "
        f"{cmp['same_drives']} of them, the same scenario and code on {cmp['same_results']}."
    ]
    for side in ("base", "new"):
        if cmp[f"only_{side}"]:
            lines.append(f"Only in {side}, left out: seeds {cmp[f'only_{side}']}.")
        if cmp.get(f"versions_{side}", 1) > 1:
            lines.append(
                f"Warning: {side}'s seeds ran with {cmp[f'versions_{side}']} different scenarios "
                "or code versions (a rerun with other settings, stopped before it ended?)."
            )
    lines += [
        "",
        "| aid set | metric | median, base | median, new | new less base, seed by seed "
        "(mean +- standard error (seeds smaller/seeds)) |",
        "|---|---|---|---|---|",
    ]
    lines[1:1] = [
        f"{a}: the navigation diverged on {e['diverged']['base']} seeds in base, "
        f"{e['diverged']['new']} in new; the rows below leave those seeds out."
        for a, e in cmp["aids"].items()
        if "diverged" in e
    ]
    for a, e in cmp["aids"].items():
        for key, label in COMPARE_LABELS.items():
            if key in e:
                v = e[key]
                lines.append(
                    f"| {a} | {label} | {_fmt(v['median_base'])} | {_fmt(v['median_new'])} "
                    f"| {paired_cell(v)} |"
                )
    rows = [(a, k, v) for a, e in cmp["aids"].items() for k, v in e.get("consistency", {}).items()]
    if rows:
        lines += [
            "",
            "Consistency: the share of epochs in the 95 % band (the mean NEES/NIS), as in "
            "insbench mc's summary.",
            "",
            "| aid set | quantity | base | new |",
            "|---|---|---|---|",
        ]
        for a, k, v in rows:
            lines.append(
                f"| {a} | {k} | {_fmt(v['base'])} ({_fmt(v['mean_base'], 2)}) "
                f"| {_fmt(v['new'])} ({_fmt(v['mean_new'], 2)}) |"
            )
    diff = cmp.get("config_diff")
    if diff is None:
        lines += ["", "(a folder lacks config.toml, which insbench mc writes there: "
                  "the configurations are not compared)"]  # fmt: skip
    else:
        lines += ["", "Configuration keys that differ (base -> new):" if diff
                  else "The two configurations are the same.", ""]  # fmt: skip
        lines += [f"- `{d['key']}`: {d['base']!r} -> {d['new']!r}" for d in diff]
    return lines


def updates_table(aids: dict[str, Any]) -> list[str]:
    """Markdown lines: per aid set and aid, what its updates did over the seeds.

    ``aids`` is ``bench.montecarlo.summarise(...)["aids"]`` (its ``updates`` blocks).
    """
    lines = [
        "Net heading change (mean and rms over the seeds), the median of its summed",
        "magnitudes and of the summed horizontal position moves (metrics.json `updates`).",
        "",
        "| aid set | aid | net heading change, deg | summed \\|change\\|, deg "
        "| position moves, m |",
        "|---|---|---|---|---|",
    ]
    for a, v in aids.items():
        for name, u in v.get("updates", {}).items():
            lines.append(
                f"| {a} | {name} | {u['heading_change_deg_mean']:+.2f} "
                f"(rms {u['heading_change_deg_rms']:.2f}) | "
                f"{_fmt(u['median_heading_change_abs_deg'], 1)} | "
                f"{_fmt(u['median_position_change_m'], 1)} |"
            )
    return lines


#: the issue's ordering: each aid set should end closer to the mark than the one before
ORDERING_AIDS = ("none", "zupt", "zupt+nhc", "zupt+nhc+odo")


def make_report(
    out: Path, seeds: int = 10, consistency_seeds: int = 0, ordering_seeds: int = 0
) -> dict[str, Any]:
    """Run the Monte Carlo sets, write ``out/report.md`` and ``out/report.json``.

    ``ordering_seeds`` > 0 adds the ordering of :data:`ORDERING_AIDS` over that many seeds
    with the paired differences (a 10-seed median cannot resolve it: see the section).
    """
    from bench.versions import versions
    from ins.atomic import check_writable

    out = Path(out)
    check_writable(out / "report.md", out / "report.json")
    work = out / "mc"
    ver = versions()
    data: dict[str, Any] = {"seeds": seeds, "versions": ver}
    lines = [
        "# insbench: measured results",
        "",
        f"Medians over seeds 1..{seeds}; regenerate with `insbench report --seeds {seeds}"
        + (f" --consistency-seeds {consistency_seeds}" if consistency_seeds else "")
        + (f" --ordering-seeds {ordering_seeds}" if ordering_seeds else "")
        + "`.",
        "Made with " + ", ".join(f"{k} {v}" for k, v in ver.items())
        + ": a seed reproduces its numbers bit for bit on these versions.",
        "",
    ]
    static = _mc("static-60", seeds, ("none", "paper", "zupt"), [], work / "static-60")
    data["static-60"] = static
    lines += [
        "## The paper's static 60 s case (`static-60`, `paper` profile)",
        "",
        "| aid set | 2drms, m | final error, m | paper's 2drms, m |",
        "|---|---|---|---|",
    ]
    for a, v in static["aids"].items():
        lines.append(
            f"| {a} | {_fmt(v['median_twodrms_m'])} | {_fmt(v['median_final_error_m'])} | "
            f"{PAPER_STATIC_TWODRMS_M} |"
        )
    tri = _mc("triangle-3-stops", seeds, AID_SETS, [], work / "triangle-3-stops")
    data["triangle-3-stops"] = tri
    lines += [
        "",
        "## Aid sets on `triangle-3-stops`, `paper` profile",
        "",
        *aid_table(tri, ("twodrms", "final", "drift", "predicted")),
    ]
    lines += [
        "",
        "The last column pairs the seeds: the mean and standard error of each seed's final",
        "error less the row above's, and on how many seeds it is smaller. A median over a few",
        "seeds orders two aid sets either way when they differ by less than that spread.",
    ]
    lines += [
        "",
        "## What each aid's updates do to the heading (`triangle-3-stops`, `paper` profile)",
        "",
        *updates_table(tri["aids"]),
    ]
    grades: dict[str, Any] = {}
    for prof in PROFILES:
        grades[prof] = (
            tri
            if prof == "paper"
            else _mc(
                "triangle-3-stops",
                seeds,
                AID_SETS,
                [f"sensor.profile={prof}"],
                work / f"grade-{prof}",
            )
        )
    data["grades"] = grades
    lines += [
        "",
        "## Which aid buys how much, by sensor grade (`triangle-3-stops`, final error, m)",
        "",
        "| aid set | " + " | ".join(PROFILES) + " |",
        "|---|" + "---|" * len(PROFILES),
    ]
    for a in AID_SETS:
        row = [_fmt(grades[p]["aids"][a]["median_final_error_m"]) for p in PROFILES]
        lines.append(f"| {a} | " + " | ".join(row) + " |")
    if consistency_seeds:
        cons = _mc(
            "triangle-3-stops",
            consistency_seeds,
            ("zupt+nhc+odo",),
            [],
            work / "consistency",
            nees=True,
        )
        data["consistency"] = cons
        lines += [
            "",
            f"## Consistency of `zupt+nhc+odo` over {consistency_seeds} seeds",
            "",
            "`paper` profile on `triangle-3-stops`.",
            "",
            *consistency_table(cons["aids"]["zupt+nhc+odo"]),
            "",
            "![NEES and NIS against their bands](consistency_zupt+nhc+odo.png)",
        ]
    if ordering_seeds:
        ordr = _mc("triangle-3-stops", ordering_seeds, ORDERING_AIDS, [], work / "ordering")
        data["ordering"] = ordr
        lines += [
            "",
            f"## Ordering over {ordering_seeds} seeds (`triangle-3-stops`, `paper` profile)",
            "",
            *aid_table(ordr, ("twodrms", "final")),
        ]
        lines += [
            "",
            "Medians over seeds 1..N and, seed by seed, the mean and standard error of each",
            "final error less the row above's (seeds smaller / seeds). The seeds' final errors",
            "spread far more than the aid sets differ, so a median over ten of them orders",
            "them either way.",
        ]
    write_json(out / "report.json", data)
    write_text(out / "report.md", "\n".join(lines) + "\n")
    return data
