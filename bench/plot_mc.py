"""Figures of Monte Carlo runs: average NEES and NIS against their chi-square bands."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2


def _band(dof: int, runs: int, p: float = 0.95) -> tuple[float, float]:
    lo, hi = chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * runs) / runs
    return float(lo), float(hi)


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

    runs = [r["aids"][aids] for r in results]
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
