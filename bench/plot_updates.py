"""What each aid did to the solution: its updates' heading and position changes over time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ins import errorstate as es
from ins.atomic import atomic_write

#: labels of the measurement types in the legend (ins.measurements.TYPE_NAMES)
LABELS = {"velocity": "ZUPT", "zaru": "ZARU", "nhc": "NHC", "odometer": "odometer",
          "gnss": "GNSS", "mark": "start mark"}  # fmt: skip


def heading_error(solution: Any, t_ref: ArrayLike, yaw_ref: ArrayLike) -> np.ndarray:
    """Return the solution's heading minus a reference's (rad, wrapped), at ``solution.t``.

    ``t_ref`` (m,) s and ``yaw_ref`` (m,) rad (e.g. the truth), interpolated unwrapped.
    """
    from ins.attitude import euler_from_quat

    ref = np.interp(solution.t, np.asarray(t_ref, float), np.unwrap(np.asarray(yaw_ref, float)))
    return np.angle(np.exp(1j * (euler_from_quat(solution.q_nb)[:, 2] - ref)))


def plot_updates(
    path: str | Path,
    log: Any,
    yaw_error: tuple[ArrayLike, ArrayLike] | None = None,
    yaw_sigma: tuple[ArrayLike, ArrayLike] | None = None,
) -> Path:
    """Save a PNG of the summed heading and position changes per aid type, atomically.

    ``log`` an :class:`ins.aids.InnovationLog`; ``yaw_error`` optional ``(t, err)``, the
    solution's heading minus the truth's (rad, :func:`heading_error`), drawn beside the
    changes: an aid whose summed change follows the error's negative is correcting it; one
    that runs away from it is pushing the heading. ``yaw_sigma`` optional ``(t, sigma)``,
    the filter's heading 1-sigma (rad), shaded about zero.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 6.5), dpi=110)
    ax_h, ax_p = fig.subplots(2, 1, sharex=True)
    for name, u in log.summary().items():
        part = log.of(name)
        yaw = np.degrees(np.cumsum(part.change[:, es.PSI + 2]))
        moved = np.cumsum(np.hypot(part.change[:, 0], part.change[:, 1]))
        label = f"{LABELS.get(name, name)} ({u['count']} updates)"
        ax_h.step(part.t, yaw, where="post", lw=1.1, label=label)
        ax_p.step(part.t, moved, where="post", lw=1.1, label=label)
    if yaw_sigma is not None:
        ts, sig = (np.asarray(a, float) for a in yaw_sigma)
        ax_h.fill_between(ts, -np.degrees(sig), np.degrees(sig), color="0.85", lw=0,
                          label="filter's heading 1-sigma", zorder=0)  # fmt: skip
    if yaw_error is not None:
        te, err = (np.asarray(a, float) for a in yaw_error)
        ax_h.plot(te, np.degrees(err), "k--", lw=0.9, label="heading error (estimate - truth)")
    ax_h.set_ylabel("summed heading change, deg")
    ax_h.set_title("What each aid's updates did to the solution")
    ax_p.set_ylabel("summed horizontal position moves, m")
    ax_p.set_xlabel("t, s")
    for ax in (ax_h, ax_p):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png"), mode="wb")
