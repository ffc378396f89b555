"""Atomic file output: write to a temporary file beside the target, then rename over it.

A reader never sees a half-written file, and a killed run leaves the previous file intact.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def atomic_write(path: str | Path, write: Callable[[IO[Any]], object], mode: str = "w") -> Path:
    """Create ``path`` atomically; ``write(fh)`` fills the temporary file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        text_args: dict[str, Any] = {} if "b" in mode else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, mode, **text_args) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def check_writable(*paths: str | Path) -> None:
    """Raise ValueError, naming the path, if any of ``paths`` cannot become a file.

    For long runs, before the work: a directory where the file should go, or a file where
    its directory should be, would otherwise fail only at the end.
    """
    for path in map(Path, paths):
        if path.is_dir():
            raise ValueError(f"{path}: is a directory; expected a file path (remove it)")
        for parent in path.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise ValueError(f"{parent}: is a file; expected a directory for {path}")
                if not os.access(parent, os.W_OK):
                    raise ValueError(f"{parent}: not writable; cannot create {path}")
                _probe(parent, path)
                break


def _probe(folder: Path, path: Path) -> None:
    """Create and delete a file in ``folder``: the permission bits do not tell everything.

    A read-only mount, or a pseudo file system such as /proc, passes ``os.access`` for
    root and refuses the file only when it is made.
    """
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".probe.", suffix=".tmp")
    except OSError as exc:
        raise ValueError(
            f"{folder}: cannot create a file there ({exc.strerror or exc}); cannot create {path}"
        ) from None
    os.close(fd)
    os.unlink(name)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda fh: fh.write(text))


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON atomically (NaN becomes null)."""
    return write_text(path, json.dumps(_clean(data), indent=2, sort_keys=False) + "\n")


def _clean(x: Any) -> Any:
    if isinstance(x, float) and x != x:
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if hasattr(x, "item") and callable(x.item):
        return _clean(x.item())
    return x
