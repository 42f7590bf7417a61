"""Where numba keeps the compiled kernels.

numba's on-disk cache checks only the source file that defines a function, so
a kernel compiled with another module's function inlined (``_shooting`` calls
``_kernel``; ``_newton`` calls both) would be loaded stale after that other
module changed.  The cache directory is therefore keyed by the sources of all
compiled modules together; the directories of older sources in the package's
own ``__pycache__`` are removed.  ``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import time
from pathlib import Path

import numba

__all__ = ["COMPILED_MODULES", "configure_cache", "compiled_marker"]

STALE_AGE = 3600.0  # s: cache directories of older sources are removed after this long unused

COMPILED_MODULES = ("_kernel.py", "_series.py", "_shooting.py", "_newton.py", "_continuation.py", "_post.py")


@functools.cache
def _source_tag() -> str:
    """``numba-`` and a digest of the compiled modules' sources."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for name in COMPILED_MODULES:
        path = here / name
        if path.exists():
            digest.update(path.read_bytes())
    return f"numba-{digest.hexdigest()[:12]}"


def compiled_marker() -> Path | None:
    """The file that says that every kernel of these sources is in numba's cache (written by
    :func:`solver.warm_up` after compiling them; None without a cache directory)."""
    base = getattr(numba.config, "CACHE_DIR", "") or os.environ.get("NUMBA_CACHE_DIR", "")
    if not base:
        return None
    return Path(base) / f".cmech-compiled-{_source_tag()}"


def configure_cache() -> str | None:
    """Point numba's cache at a directory named after the compiled sources; returns it."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    here = Path(__file__).resolve().parent
    tag = _source_tag()
    for base in (here / "__pycache__", Path.home() / ".cache" / "cmech"):
        target = base / tag
        try:
            target.mkdir(parents=True, exist_ok=True)
            probe = target / ".writable"
            probe.touch()
        except OSError:
            continue
        numba.config.CACHE_DIR = str(target)  # type: ignore[attr-defined]
        if base == here / "__pycache__":
            _remove_stale(base, tag)
        return str(target)
    return None



def _remove_stale(base: Path, keep: str, min_age: float = STALE_AGE) -> None:
    """Delete the kernels compiled from other versions of the sources in this checkout's own cache
    (never in the shared one under ``~/.cache``, which other checkouts may be using), once they
    are ``min_age`` seconds old (a process started before the sources changed may still use them)."""
    now = time.time()
    for old in base.glob("numba-*"):
        try:
            if old.name != keep and old.is_dir() and now - old.stat().st_mtime > min_age:
                shutil.rmtree(old, ignore_errors=True)
        except OSError:
            continue


configure_cache()
