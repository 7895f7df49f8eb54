"""Where numba keeps compiled code, keyed by the package's own source.

numba's ``cache=True`` invalidates a cached function when *its own* file changes,
not when a function it calls from another file does, so an edited controller could
silently run stale machine code. We therefore point numba at a cache directory
named after a hash of every source file of the package: any edit selects a fresh
directory. ``NUMBA_CACHE_DIR`` (or ``QUADTRACK_NUMBA_CACHE``) set by the user wins.
Directories of older source versions unused for :data:`STALE_DAYS` days are removed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from pathlib import Path

STALE_DAYS = 14  #: remove cache directories of other source versions unused this long


def source_hash() -> str:
    """SHA-1 over the package's .py files (paths and contents)."""
    root = Path(__file__).parent
    h = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def prune_stale(root: Path, keep: str, days: float = STALE_DAYS) -> list[str]:
    """Remove sibling cache directories (other source versions) unused for ``days`` days."""
    removed = []
    limit = time.time() - days * 86400.0
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for d in entries:
        try:
            if d.is_dir() and d.name != keep and d.stat().st_mtime < limit:
                shutil.rmtree(d, ignore_errors=True)
                removed.append(d.name)
        except OSError:
            continue
    return removed


def configure_numba_cache() -> str | None:
    """Set numba's cache directory before any quadtrack function is compiled."""
    user = os.environ.get("QUADTRACK_NUMBA_CACHE") or os.environ.get("NUMBA_CACHE_DIR")
    if user:
        path = user
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
        path = str(base / "quadtrack" / "numba" / source_hash())
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
        os.utime(path)  # mark as in use
    except OSError:
        return None  # unwritable: numba falls back to its default locations
    if not user:
        prune_stale(Path(path).parent, keep=Path(path).name)
    import numba

    numba.config.CACHE_DIR = path
    return path
