"""Figures of Monte Carlo runs: average NEES and NIS against their chi-square bands."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2


def _band(dof: int, runs: int, p: float = 0.95) -> tuple[float, float]:
    lo, hi = chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * runs) / runs
    return float(lo), float(hi)


def plot_consistency_figures(
    folder: Path, results: list[dict[str, Any]], summary: dict[str, Any], aid_sets: Any
) -> list[Path]:
    """Plot ``consistency_<aid set>.png`` in ``folder`` for each aided set with a NEES record.

    That is where ``summary["aids"][a]`` has a "consistency" (some seed did not diverge).
    Returns the figures' paths.
    """
    return [
        plot_consistency(folder / f"consistency_{a}.png", results, a)
        for a in aid_sets
        if a != "none" and "consistency" in summary["aids"][a]
    ]


def plot_consistency(path: str | Path, results: list[dict[str, Any]], aids: str) -> Path:
    """Run-averaged NEES (position, velocity, attitude) and NIS per type over time, with bands.

    Grey spans mark the epochs at rest on every run (``bench.montecarlo.speed_regimes``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, NullFormatter

    from bench.montecarlo import nis_epochs, speed_regimes
    from ins import detect
    from ins.atomic import atomic_write

    runs = [r["aids"][aids] for r in results if "nees" in r["aids"][aids]]  # not diverged
    if not runs:
        raise ValueError(f"{aids}: no run with a NEES record (each diverged?)")
    n = min(len(r["nees"]["t"]) for r in runs)
    t = np.asarray(runs[0]["nees"]["t"][:n])
    nis_names = sorted(set().union(*(r.get("nis", {}).keys() for r in runs)))
    fig = Figure(figsize=(10, 2.2 * (3 + len(nis_names))))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3 + len(nis_names), 1, sharex=True)
    regimes = speed_regimes([r["nees"] for r in runs], n)
    if regimes is not None:
        for j, (a, b) in enumerate(detect.runs(regimes["rest"])):
            end = t[min(b, n - 1)]  # to the next epoch: a one-epoch rest has a width too
            for ax in axes:
                ax.axvspan(t[a], end, color="0.85", lw=0, label="at rest" if j == 0 else None)
    blocks = ("position", "velocity", "attitude")
    for i, (ax, block) in enumerate(zip(axes[:3], blocks, strict=True)):
        avg = np.mean([r["nees"][block][:n] for r in runs], axis=0)
        lo, hi = _band(3, len(runs))
        ax.semilogy(t, avg, lw=0.7, label="average over the seeds" if i == 0 else None)
        ax.axhspan(lo, hi, color="tab:green", alpha=0.2, label="95 % band" if i == 0 else None)
        ax.set_ylabel(f"NEES, {block}")
    for ax, name in zip(axes[3:], nis_names, strict=True):
        per = [r["nis"][name] for r in runs if name in r.get("nis", {})]
        t_ep, avg = nis_epochs(per)
        lo, hi = _band(per[0]["dim"], len(per))
        ax.semilogy(t_ep, avg, ".", ms=2)
        ax.axhspan(lo, hi, color="tab:green", alpha=0.2)
        ax.set_ylabel(f"NIS, {name}")
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for ax in axes:  # plain numbers on the log axes (4 and 0.5, not 4 x 10^0)
        lo, hi = ax.get_ylim()
        ax.yaxis.set_major_formatter(plain)
        ax.yaxis.set_minor_formatter(plain if hi < 20 * lo else NullFormatter())
    axes[-1].set_xlabel("time, s")
    inch = 1 / fig.get_figheight()  # one inch in figure coordinates
    fig.suptitle(f"{aids}: consistency over {len(runs)} seeds", y=1 - 0.1 * inch, va="top")
    # one legend between the title and the panels, where it hides no data
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=3, fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, 1 - 0.4 * inch))
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 * inch))
    return Path(atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=100), mode="wb"))


def plot_compare(path: str | Path, cmp: dict[str, Any]) -> Path:
    """Two Monte Carlo runs seed by seed (``bench.montecarlo.compare_runs``).

    Top row, a panel per aid set: each seed's final error in the new run against the base
    run's, with the line of no change (below it, the new run is closer). Bottom, where
    both runs recorded NEES/NIS: each quantity's share of epochs in the 95 % band, base
    beside new, with the 0.9 of the epochs that the consistency criterion asks for.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ins.atomic import atomic_write

    aids = [a for a, e in cmp["aids"].items() if "final_error_m" in e]
    cons = [(a, e["consistency"]) for a, e in cmp["aids"].items() if e.get("consistency")]
    ncol = max(len(aids), 1)
    fig = Figure(figsize=(max(4.0 * ncol, 8.0), 4.0 + (3.6 if cons else 0.0)))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2 if cons else 1, ncol)
    for j, a in enumerate(aids):
        e = cmp["aids"][a]["final_error_m"]
        ax = fig.add_subplot(grid[0, j])
        xb, xn = np.asarray(e["per_seed"]["base"]), np.asarray(e["per_seed"]["new"])
        top = 1.05 * float(max(xb.max(), xn.max(), 1e-9))
        ax.plot([0, top], [0, top], color="0.5", lw=0.8)
        ax.plot(xb, xn, "o", ms=4, alpha=0.8)
        ax.set_xlim(0, top)
        ax.set_ylim(0, top)
        ax.set_aspect("equal")
        ax.set_xlabel("final error, base, m")
        ax.set_ylabel("final error, new, m")
        se = "" if e["se"] != e["se"] else f" +- {e['se']:.3f}"
        ax.set_title(f"{a}: new less base {e['mean']:+.3f}{se} m\n"
                     f"closer on {e['smaller']} of {e['n']} seeds", fontsize=9)  # fmt: skip
    if cons:
        ax = fig.add_subplot(grid[1, :])
        labels = [f"{a}\n{k}" for a, c in cons for k in c]
        base = [c[k]["base"] for _, c in cons for k in c]
        new = [c[k]["new"] for _, c in cons for k in c]
        x = np.arange(len(labels))
        ax.bar(x - 0.2, [np.nan if v is None else v for v in base], 0.4, label="base")
        ax.bar(x + 0.2, [np.nan if v is None else v for v in new], 0.4, label="new")
        ax.axhline(0.9, color="k", lw=0.8, ls="--", label="0.9")
        ax.set_xticks(x, labels, rotation=90, fontsize=7)
        ax.set_ylim(0, 1)
        ax.set_ylabel("epochs in the 95 % band")
        ax.legend(fontsize=8, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    fig.suptitle(f"{len(cmp['seeds'])} seeds, the same drive on {cmp['same_drives']}")
    fig.tight_layout()
    return Path(atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=100), mode="wb"))
