"""The versions of what a bench result depends on besides its own code.

MuJoCo's physics changes between releases (4.1 changed how ``mujoco.rollout`` treats a
missing ``control``; the step itself differs in its last digits), and numba, numpy and
scipy can move the last digits of the filter. A seed reproduces its bytes only on the same
versions, so the Monte Carlo fingerprint, ``results/perf.json`` and ``results/report.json``
record them.
"""

from __future__ import annotations

import platform
from importlib import metadata

#: distributions whose version is part of a result's provenance
PACKAGES = ("mujoco", "numpy", "scipy", "numba")


def versions() -> dict[str, str]:
    """``{"python": ..., "mujoco": ..., ...}`` of this interpreter (``"absent"`` if missing)."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out
