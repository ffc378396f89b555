"""Errors of a navigation run that are not bad input (the CLI's exit code 1).

Import-free, so that a command line can name them without loading the filter.
"""

from __future__ import annotations

#: The filter's heading 1-sigma (deg) beyond which :class:`NavigationDiverged` names it as
#: the likely cause: at 20 deg ``1 - cos`` is 6 % of the speed, a term the linear error
#: model leaves out (the heading's second order takes out its mean only).
SMALL_HEADING_SIGMA_DEG = 20.0


class NavigationDiverged(RuntimeError):
    """The navigation solution stopped being finite: names the first such time and the aids.

    ``heading_sigma_deg``: the filter's heading 1-sigma over the 10 s before (median), where
    known. Above :data:`SMALL_HEADING_SIGMA_DEG` the message names it: the aids did not
    observe the heading, and its error outgrew the small angles of the error model (a
    1000 m triangle on the paper's gyros: 41 deg at 914 s with zupt+nhc+odo).
    """

    def __init__(self, time_s: float, aids: str, heading_sigma_deg: float | None = None):
        self.time_s, self.aids, self.heading_sigma_deg = time_s, aids, heading_sigma_deg
        large = heading_sigma_deg is not None and heading_sigma_deg > SMALL_HEADING_SIGMA_DEG
        why = (
            f"; the filter's heading sigma had grown to {heading_sigma_deg:.0f} deg, beyond the "
            "small angles of its error model (these aids do not observe the heading; gnss "
            "does)"
            if large
            else ""
        )
        super().__init__(
            f"navigation diverged at t = {time_s:.3f} s (aids {aids}): the solution is no "
            f"longer finite{why}; check the log's samples, its IMU error model, and that the "
            "aids hold every velocity axis (odo alone leaves the lateral one free)"
        )

    def __reduce__(self):  # noqa: ANN204 - across a process pool
        return type(self), (self.time_s, self.aids, self.heading_sigma_deg)
