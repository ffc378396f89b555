"""ins: strapdown inertial navigation for low-cost IMUs, on any IMU log.

This package never imports ``mujoco`` or ``bench``: it consumes IMU samples as a
real IMU log provides them. The conventions below hold everywhere in ``ins`` and
``bench``; they are written here once.

Frames
------
i   Earth-centred inertial.
e   Earth-centred Earth-fixed (WGS-84).
n   Local navigation frame, North-East-Down (NED), at the current position.
b   Body frame, Forward-Right-Down (FRD): x forward, y right, z down.

Names
-----
A vector ``x`` resolved in frame ``a`` is ``x_a`` (``v_n``, ``f_b``). An angular
rate of frame ``b`` relative to frame ``a`` resolved in frame ``c`` is
``omega_ab_c`` (``omega_ib_b``, ``omega_ie_n``, ``omega_en_n``). ``C_ab`` is the
direction cosine matrix that takes a vector from frame ``b`` to frame ``a``:
``x_a = C_ab @ x_b``; so ``C_nb`` is body to navigation. ``q_ab`` is the same
rotation as a unit quaternion, scalar first ``[w, x, y, z]`` (as in MuJoCo), with
``x_a = q_ab * x_b * conj(q_ab)``.

Euler angles are roll, pitch, yaw in the 3-2-1 (z-y-x) sequence:
``C_nb = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

Units
-----
SI and radians inside the code: m, s, m/s, m/s^2, rad, rad/s. Latitude and
longitude are radians inside (``lat``, ``lon``); degrees appear only at the
CSV/CLI/plot edge, and the name says so (``lat_deg``, ``--init-yaw-deg``).
Array shapes are documented as ``(n, 3)``; a trailing axis of 3 or 4 holds the
vector or quaternion components.

IMU samples
-----------
Gyros measure ``omega_ib_b`` (rad/s) and accelerometers the specific force
``f_b = a - g`` (m/s^2): a level IMU at rest reads about ``(0, 0, -9.8)``.
A log declares its sample kind: ``interval_mean`` (the mean over the interval
that ends at the stamp, as an integrating IMU reports) or ``point`` (the value
at the stamp, as an A/D chain samples it).
"""

__all__ = ["__version__", "kernels_cached", "numba_cache_dir"]
__version__ = "0.1.0"

import os as _os
from pathlib import Path as _Path


def _kernel_sources(here: _Path) -> list[_Path]:
    """Return the sources that numba's compiled code of ``ins`` depends on, sorted.

    The modules that declare kernels (they import :mod:`ins._numba`) and, transitively, the
    ``ins`` modules they import: a kernel reads only its own module's globals, which come
    from there. An edit anywhere else (``aids``, ``pipeline``, ``io``, ``scoring``, ...)
    leaves the compiled code valid. One that imports the package itself (``import ins``)
    may reach any module: then every source.
    """
    import re

    imports = re.compile(
        r"^[ \t]*(?:from ins import \(([^)]*)\)|from ins import ([\w, \t]+)"
        r"|from ins\.(\w+) import|import ins\.(\w+))",
        re.M,
    )
    files = {f.stem: f for f in here.glob("*.py")}
    text = {n: f.read_text(encoding="utf-8") for n, f in files.items()}
    todo = [n for n, t in text.items() if re.search(r"^[ \t]*from ins\._numba import", t, re.M)]
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name in seen or name not in files:
            continue
        seen.add(name)
        if re.search(r"^[ \t]*import ins\b(?!\.)", text[name], re.M):  # ins.x.y: any of them
            return sorted(files.values())
        for m in imports.finditer(text[name]):
            names = m.group(1) or m.group(2)
            todo += re.findall(r"\w+", names) if names else [m.group(3) or m.group(4)]
    return sorted(files[n] for n in seen)


def numba_cache_dir(root: _Path | None = None) -> _Path:
    """Return where the numba kernels of ``ins``'s current sources keep their compiled code.

    numba's cache checks only the stamp of the file that holds a kernel, not of the files
    that hold the kernels it calls: edit ``ins/measurements.py`` and the filter loop of
    ``ins/errorstate.py`` goes on running the old measurement code from its cache,
    silently. So the cache lives in a folder named by a hash of the sources that the
    kernels depend on (:func:`_kernel_sources`; ``__pycache__/numba-<hash>`` beside them, or
    ``~/.cache/insbench`` where the package cannot be written): other sources, another
    folder. A ``NUMBA_CACHE_DIR`` that the user sets wins. The kernels' modules import
    numba through :mod:`ins._numba`, which points it there; ``import ins`` alone loads no
    numba.
    """
    import hashlib

    here = _Path(__file__).resolve().parent if root is None else root
    h = hashlib.sha256()
    for f in _kernel_sources(here):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    name = f"numba-{h.hexdigest()[:16]}"
    base = here / "__pycache__"
    if not _os.access(base if base.is_dir() else here, _os.W_OK):
        base = _Path.home() / ".cache" / "insbench"
    return base / name


def kernels_cached(kernel: str = "errorstate.filter_loop") -> bool:
    """Whether numba's cache holds compiled code of ``kernel`` (``module.function``).

    Where it does not, the first call compiles it: the aided filter's loop takes about a
    minute on the first run after an install or an edit of ``ins``. With the default cache
    (:func:`numba_cache_dir`) the answer is for the current sources; under a
    ``NUMBA_CACHE_DIR`` that the user sets, for some sources (numba checks the stamps).
    Loads no numba.
    """
    root = _os.environ.get("NUMBA_CACHE_DIR") or numba_cache_dir()
    return any(_Path(root).rglob(f"{kernel}-*.nbi"))
