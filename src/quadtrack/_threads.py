"""Let numba use its TBB threading layer for batches (work stealing: no core idles).

With the OpenMP layer a ``prange`` batch splits the runs statically between the
threads; on this 2-vCPU VM one core then sat idle for up to 27 % of a batch whenever
the other was slowed by its host (measured from /proc/stat; batch 91–113 runs/s).
TBB's work stealing keeps both busy (cpu/wall 1.98–1.99, 100–122 runs/s).

The ``tbb`` wheel (a dependency) installs ``libtbb.so.12`` into ``<prefix>/lib``,
which is not on the dynamic loader's path, so numba's TBB layer fails to import and
numba silently falls back to OpenMP. :func:`preload_tbb` loads the library by path
first; numba's layer then finds it by its soname. Nothing happens if the library is
absent or if the user chose a threading layer other than TBB (``NUMBA_THREADING_LAYER``).
"""

from __future__ import annotations

import ctypes
import os
import sys
from pathlib import Path

_NAMES = ("libtbb.so.12", "libtbb.12.dylib")


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity where the OS tells it, else all)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def switched_off(variable: str) -> bool:
    """Whether the environment switch ``variable`` (on by default) is set to 0, false, no
    or off (any case): ``QUADTRACK_PREFETCH``, ``QUADTRACK_FIGURE_WORKER``."""
    return os.environ.get(variable, "1").strip().lower() in ("0", "false", "no", "off")


def fork_child(body) -> int:
    """Fork a child that runs ``body()`` (its return value the exit code; 1 if it raises)
    and leaves at once, with no atexit handlers and none of the parent's buffered output
    (flushed before the fork, or the child would write it a second time); returns the
    child's pid in the parent. Call it only where :func:`may_fork` allows."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            code = body()
        except BaseException:  # said by the exit code: the caller does the work itself
            pass
        finally:
            os._exit(code)
    return pid


def may_fork() -> bool:
    """Whether this process may fork a child that goes on running Python: POSIX ``fork``, a
    second CPU, no other Python thread and numba's threading layer not started (a child
    inherits only the calling thread, so locks other threads hold would stay held in it)."""
    import threading

    if not hasattr(os, "fork") or threading.active_count() != 1:
        return False
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    return usable_cpus() > 1 and not getattr(parallel, "_is_initialized", False)


def preload_tbb() -> Path | None:
    """Load the TBB shared library from the environment's prefix; return its path."""
    if os.environ.get("NUMBA_THREADING_LAYER", "default").lower() not in ("default", "tbb",
                                                                          "safe", "threadsafe"):
        return None
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        for name in _NAMES:
            path = Path(prefix, "lib", name)
            if path.exists():
                try:
                    ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
                except OSError:
                    return None
                return path
    return None
