"""Where numba keeps compiled code, keyed by the package's own source.

numba's ``cache=True`` invalidates a cached function when *its own* file changes,
not when a function it calls from another file does, so an edited controller could
silently run stale machine code. We therefore point numba at a cache directory
named after a hash of every source file of the package: any edit selects a fresh
directory. ``NUMBA_CACHE_DIR`` (or ``QUADTRACK_NUMBA_CACHE``) set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def source_hash() -> str:
    """SHA-1 over the package's .py files (paths and contents)."""
    root = Path(__file__).parent
    h = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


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
    except OSError:
        return None  # unwritable: numba falls back to its default locations
    import numba

    numba.config.CACHE_DIR = path
    return path
