"""Errors of a navigation run that are not bad input (the CLI's exit code 1).

Import-free, so that a command line can name them without loading the filter.
"""

from __future__ import annotations


class NavigationDiverged(RuntimeError):
    """The navigation solution stopped being finite: names the first such time and the aids."""

    def __init__(self, time_s: float, aids: str):
        self.time_s, self.aids = time_s, aids
        super().__init__(
            f"navigation diverged at t = {time_s:.3f} s (aids {aids}): the solution is no "
            "longer finite; check the log's samples, its IMU error model, and that the aids "
            "hold every velocity axis (odo alone leaves the lateral one free)"
        )

    def __reduce__(self):  # noqa: ANN204 - across a process pool
        return type(self), (self.time_s, self.aids)
