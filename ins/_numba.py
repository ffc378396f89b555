"""numba, with its cache pointed at :func:`ins.numba_cache_dir`: the kernels import it here.

``from ins._numba import numba`` instead of ``import numba``, so that the cache is keyed
before any kernel is declared, and only where one is (``import ins`` stays light).
"""

import os
import shutil
import time

import numba
from numba.core import config

from ins import numba_cache_dir

#: how long a numba cache of other sources is kept beside the current one, s
_NUMBA_CACHE_KEEP_S = 86400.0


def _key_numba_cache() -> None:
    """Point numba's cache at :func:`ins.numba_cache_dir` (before any kernel is declared)."""
    if getattr(config, "CACHE_DIR", ""):  # NUMBA_CACHE_DIR: the user's
        return
    path = numba_cache_dir()
    setattr(config, "CACHE_DIR", str(path))  # noqa: B010 (numba's config is untyped)
    try:  # the caches of other sources, unused for a day
        path.mkdir(parents=True, exist_ok=True)
        os.utime(path)  # used now
        for old in path.parent.glob("numba-*"):
            if old != path and time.time() - old.stat().st_mtime > _NUMBA_CACHE_KEEP_S:
                shutil.rmtree(old, ignore_errors=True)
    except OSError:
        pass


_key_numba_cache()

__all__ = ["numba"]
