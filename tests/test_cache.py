"""The numba cache directory follows the package source (no stale machine code)."""

from __future__ import annotations

import os
import subprocess
import sys

import quadtrack
from quadtrack._cache import source_hash


def test_cache_dir_is_keyed_by_source_hash():
    if not (os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("QUADTRACK_NUMBA_CACHE")):
        assert quadtrack.NUMBA_CACHE_DIR.endswith(source_hash())
    assert source_hash() == source_hash()


def test_user_cache_dir_wins(tmp_path):
    env = {**os.environ, "QUADTRACK_NUMBA_CACHE": str(tmp_path / "c")}
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run([sys.executable, "-c", "import quadtrack, numba; "
                          "print(quadtrack.NUMBA_CACHE_DIR); print(numba.config.CACHE_DIR)"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(tmp_path / "c")] * 2
