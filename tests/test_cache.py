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


def test_stale_cache_directories_are_pruned(tmp_path):
    from quadtrack._cache import STALE_DAYS, prune_stale

    root = tmp_path / "numba"
    for name, age_days in (("old", STALE_DAYS + 1), ("recent", 1), ("current", STALE_DAYS + 5)):
        d = root / name
        d.mkdir(parents=True)
        t = os.path.getmtime(d) - age_days * 86400
        os.utime(d, (t, t))
    removed = prune_stale(root, keep="current")
    assert removed == ["old"]
    assert sorted(p.name for p in root.iterdir()) == ["current", "recent"]
