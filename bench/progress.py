"""A progress bar on a terminal; silence in CI logs and pipes."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from itertools import accumulate
from typing import TextIO


class Progress:
    """Call with a fraction in [0, 1]; draws on stderr only when it is a terminal and not in CI."""

    def __init__(self, label: str, stream: TextIO | None = None, enabled: bool | None = None):
        self.label = label
        self.stream = stream or sys.stderr
        if enabled is None:
            enabled = self.stream.isatty() and not os.environ.get("CI")
        self.enabled = enabled
        self._t0 = time.perf_counter()
        self._last = -1

    def __call__(self, fraction: float) -> None:
        """Redraw the bar at ``fraction`` (throttled to whole per-cent steps)."""
        if not self.enabled:
            return
        pct = int(max(0.0, min(1.0, fraction)) * 100)
        if pct == self._last:
            return
        self._last = pct
        width = 30
        fill = pct * width // 100
        elapsed = time.perf_counter() - self._t0
        self.stream.write(
            f"\r{self.label:<12} [{'#' * fill}{'.' * (width - fill)}] {pct:3d}% {elapsed:6.1f}s"
        )
        if pct >= 100:
            self.stream.write("\n")
        self.stream.flush()

    def note(self, text: str) -> None:
        """One line ``label  text`` where the bar would draw (a terminal, not CI)."""
        if self.enabled:
            self.stream.write(f"{self.label:<12} {text}\n")
            self.stream.flush()

    def close(self) -> None:
        """Finish the line."""
        if self.enabled and self._last < 100:
            self(1.0)


def compile_notice(label: str, aids: str, stream: TextIO | None = None) -> bool:
    """Say on a terminal that an aided navigation is about to compile its numba kernels.

    Only where ``aids`` names an aid (``none`` runs the strapdown alone, a few seconds of
    compiling) and :func:`ins.kernels_cached` finds no compiled filter loop. Whether it said
    so.
    """
    from ins import kernels_cached
    from ins.aids import parse_aids

    if not parse_aids(aids) or kernels_cached():
        return False
    p = Progress(label, stream)
    p.note(
        "compiling the filter's numba kernels: about a minute, once after an install or an"
        " edit of ins/"
    )
    return p.enabled


def stages(
    progress: Callable[[float], None] | None, weights: Sequence[float]
) -> Callable[[], None]:
    """Return a tick for work done in stages of the given weights (their measured cost).

    Each call says the next stage has ended: ``progress`` gets the share of the summed
    weights done so far, 1.0 at the last. A no-op where ``progress`` is None.
    """
    if progress is None:
        return lambda: None
    ends = iter([w / sum(weights) for w in accumulate(weights)])
    return lambda: progress(next(ends))
